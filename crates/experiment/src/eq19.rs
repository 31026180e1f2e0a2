//! Eq. 19's two terms at a trainer checkpoint, to say why the weights rank as they do:
//! `log w = (log π_θ(a|s) − logit D(s,a)) / (β + 1)`. Per pair, per operator, and over all
//! pairs: each term's spread and per-pair AUC, and how the two terms go together.

use serde::Serialize;

use crate::config::Method;
use crate::run::Trainer;
use crate::summary::best_operator_auc;
use crate::{ExperimentError, Result};
use wgail_rl::inference::to_vec_f32;

/// One demonstrated pair's terms.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PairTerms {
    pub operator: String,
    pub demo_id: String,
    /// The pair's place in its demonstration, from 0.
    pub step: usize,
    pub log_pi: f64,
    pub neg_logit_d: f64,
}

/// The means of the terms over one operator's pairs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OperatorTerms {
    pub operator: String,
    pub pairs: usize,
    pub log_pi: f64,
    pub neg_logit_d: f64,
    /// Their sum over β + 1: the mean log-weight before normalization.
    pub log_w: f64,
}

/// The per-pair AUC of each term alone, and of their sum, for the most confident operator's
/// pairs against the rest (where the bags give confidences).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TermAucs {
    pub log_pi: f64,
    pub neg_logit_d: f64,
    pub log_w: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Eq19Terms {
    /// The run's method: only WGAIL's weights come from Eq. 19.
    pub method: String,
    pub beta: f64,
    pub operators: Vec<OperatorTerms>,
    /// Sample standard deviations over the pairs, in nats.
    pub sd_log_pi: f64,
    pub sd_neg_logit_d: f64,
    /// Pearson's correlation of the two terms over the pairs.
    pub correlation: f64,
    pub auc: Option<TermAucs>,
    /// Every pair's terms; left out of the serialized summary for their size.
    #[serde(skip)]
    pub pairs: Vec<PairTerms>,
}

impl Eq19Terms {
    /// The terms under the trainer's current policy and discriminator.
    pub fn of(trainer: &Trainer) -> Result<Eq19Terms> {
        let gail = trainer.gail.as_ref().ok_or_else(|| {
            ExperimentError::Refused(format!(
                "a {} run has no discriminator, so no Eq. 19",
                trainer.config.method.name()
            ))
        })?;
        let learner = &trainer.learner;
        let log_pi = to_f64(&to_vec_f32(&gail.demo_log_probs(&learner.net, &learner.observation_normalizer)));
        let neg_logit_d: Vec<f64> = to_f64(&to_vec_f32(&gail.demo_logits())).iter().map(|l| -l).collect();
        let beta = trainer.config.beta;
        let demos = &gail.demos;

        let mut step_in_demo = vec![0usize; demos.demos.len()];
        let mut pairs = Vec::with_capacity(demos.len());
        for (pair, &demo) in demos.demo_of_pair.iter().enumerate() {
            let info = &demos.demos[demo as usize];
            pairs.push(PairTerms {
                operator: info.operator_name.clone(),
                demo_id: info.demo_id.clone(),
                step: step_in_demo[demo as usize],
                log_pi: log_pi[pair],
                neg_logit_d: neg_logit_d[pair],
            });
            step_in_demo[demo as usize] += 1;
        }

        let mut names: Vec<&str> = pairs.iter().map(|p| p.operator.as_str()).collect();
        names.sort_unstable();
        names.dedup();
        let operators = names
            .iter()
            .map(|&name| {
                let own: Vec<&PairTerms> = pairs.iter().filter(|p| p.operator == name).collect();
                let n = own.len() as f64;
                let log_pi = own.iter().map(|p| p.log_pi).sum::<f64>() / n;
                let neg_logit_d = own.iter().map(|p| p.neg_logit_d).sum::<f64>() / n;
                OperatorTerms {
                    operator: name.to_owned(),
                    pairs: own.len(),
                    log_pi,
                    neg_logit_d,
                    log_w: (log_pi + neg_logit_d) / (beta + 1.0),
                }
            })
            .collect();

        let log_w: Vec<f64> = log_pi.iter().zip(&neg_logit_d).map(|(p, d)| p + d).collect();
        let auc = match (
            best_operator_auc(demos, &log_pi),
            best_operator_auc(demos, &neg_logit_d),
            best_operator_auc(demos, &log_w),
        ) {
            (Some(log_pi), Some(neg_logit_d), Some(log_w)) => Some(TermAucs { log_pi, neg_logit_d, log_w }),
            _ => None,
        };
        Ok(Eq19Terms {
            method: trainer.config.method.name().to_owned(),
            beta,
            operators,
            sd_log_pi: sample_sd(&log_pi),
            sd_neg_logit_d: sample_sd(&neg_logit_d),
            correlation: correlation(&log_pi, &neg_logit_d),
            auc,
            pairs,
        })
    }

    /// The figures as a table per operator, then the per-pair AUCs, spreads and correlation.
    pub fn table(&self) -> String {
        let mut out = format!("Eq. 19's terms (β = {}), means over each operator's pairs:\n", self.beta);
        out += "| operator | pairs | log π_θ(a|s) | −logit D(s,a) | log w = (sum)/(β+1) |\n|---|---:|---:|---:|---:|\n";
        for op in &self.operators {
            out += &format!(
                "| {} | {} | {:.2} | {:.2} | {:.2} |\n",
                op.operator, op.pairs, op.log_pi, op.neg_logit_d, op.log_w
            );
        }
        match self.auc {
            Some(auc) => {
                out += &format!(
                    "per-pair AUC for the most confident operator against the rest: log π_θ alone {:.3}, \
                     −logit D alone {:.3}, log w {:.3}\n",
                    auc.log_pi, auc.neg_logit_d, auc.log_w
                )
            }
            None => out += "per-pair AUC: n/a (the bags give no confidences)\n",
        }
        out += &format!(
            "spread over the pairs (SD): log π_θ {:.2}, −logit D {:.2} nats; correlation {:.2}\n",
            self.sd_log_pi, self.sd_neg_logit_d, self.correlation
        );
        out
    }

    /// What the figures mean, in plain words: which term the weights follow.
    pub fn reading(&self) -> String {
        let ratio = self.sd_log_pi / self.sd_neg_logit_d;
        if self.method != Method::Wgail.name() {
            format!(
                "this {} run's weights do not come from Eq. 19; the terms say what WGAIL's would follow here \
                 (log π_θ varies {ratio:.1} times as much as −logit D over the pairs)",
                self.method
            )
        } else if ratio > 5.0 {
            format!(
                "log π_θ varies {ratio:.0} times as much as −logit D over the pairs, so the weights order the pairs by \
                 how likely the agent is to take them: they favour whichever operator the agent already imitates"
            )
        } else if ratio < 0.2 {
            format!(
                "−logit D varies {:.0} times as much as log π_θ over the pairs, so the weights order the pairs by how \
                 unlike the agent's D finds them",
                1.0 / ratio
            )
        } else {
            format!("the two terms vary alike over the pairs (log π_θ {ratio:.1} times −logit D), so both order the weights")
        }
    }
}

fn to_f64(values: &[f32]) -> Vec<f64> {
    values.iter().map(|&v| f64::from(v)).collect()
}

fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len() as f64
}

fn sample_sd(values: &[f64]) -> f64 {
    let m = mean(values);
    (values.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (values.len() as f64 - 1.0)).sqrt()
}

fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let (ma, mb) = (mean(a), mean(b));
    let covariance: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let spread = |v: &[f64], m: f64| v.iter().map(|x| (x - m).powi(2)).sum::<f64>().sqrt();
    covariance / (spread(a, ma) * spread(b, mb))
}

#[cfg(test)]
mod tests {
    use super::{correlation, sample_sd};

    #[test]
    fn spread_and_correlation_are_the_textbook_ones() {
        assert!((sample_sd(&[1.0, 2.0, 3.0, 4.0]) - 1.290_994_448_735_805_6).abs() < 1e-12);
        assert!((correlation(&[1.0, 2.0, 3.0], &[2.0, 4.0, 6.5]) - 0.997_948_715_788_673_3).abs() < 1e-12);
        assert!((correlation(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]) + 1.0).abs() < 1e-12);
    }
}
