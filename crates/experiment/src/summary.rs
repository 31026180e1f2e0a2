//! What a finished (or stopped) run reports, also written to `summary.json`: the figures, and
//! how the weights came out per operator.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use wgail_msgs::DemoWeight;
use wgail_rl::gail::Demonstrations;

use crate::config::Method;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub method: Method,
    pub task: String,
    pub seed: u64,
    pub env_steps: u64,
    pub final_return: Option<f64>,
    pub final_x: Option<f64>,
    /// Per operator: demonstrations, pairs, and the mean weight over its pairs.
    pub operators: BTreeMap<String, OperatorWeight>,
    /// ROC AUC of the per-pair weight for "from the most confident operator" against the rest:
    /// how well the weights pick out the best source. For evaluation only; training never reads
    /// the confidence (except `confidence`, the 2IWIL-style baseline). `None` without two classes.
    pub best_operator_auc: Option<f64>,
    pub stopped_early: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OperatorWeight {
    pub demos: usize,
    pub pairs: usize,
    pub mean_weight: f64,
    pub confidence: Option<f64>,
}

/// Each operator's demonstrations, pairs and mean weight over its pairs, from the rows of its
/// demonstrations (as `/wgail/demo_weights` carries them); `confidence_of` gives a
/// demonstration's confidence by its id.
pub fn operator_weights(
    rows: &[DemoWeight],
    confidence_of: impl Fn(&str) -> Option<f64>,
) -> BTreeMap<String, OperatorWeight> {
    let mut operators: BTreeMap<String, OperatorWeight> = BTreeMap::new();
    for row in rows {
        let empty = OperatorWeight { demos: 0, pairs: 0, mean_weight: 0.0, confidence: confidence_of(&row.demo_id) };
        let entry = operators.entry(row.operator_name.clone()).or_insert(empty);
        entry.demos += 1;
        entry.pairs += row.steps as usize;
        entry.mean_weight += row.mean_weight * row.steps as f64;
    }
    for entry in operators.values_mut() {
        entry.mean_weight /= entry.pairs.max(1) as f64;
    }
    operators
}

/// The ROC AUC of `scores` for the positives against the rest (the Mann–Whitney statistic,
/// ties counting one half, infinities ranked as the extremes they are); `None` unless both
/// classes are present, or when a score is NaN, which has no rank.
pub fn roc_auc(scores: &[f64], positive: &[bool]) -> Option<f64> {
    if scores.iter().any(|s| s.is_nan()) {
        return None;
    }
    let mut ranked: Vec<(f64, bool)> = scores.iter().copied().zip(positive.iter().copied()).collect();
    ranked.sort_by(|a, b| a.0.total_cmp(&b.0));
    let positives = ranked.iter().filter(|r| r.1).count() as f64;
    let negatives = ranked.len() as f64 - positives;
    if positives == 0.0 || negatives == 0.0 {
        return None;
    }
    // Sum the (average) ranks of the positives, giving tied scores their mean rank.
    let (mut rank_sum, mut start) = (0.0, 0);
    for group in ranked.chunk_by(|a, b| a.0 == b.0) {
        let end = start + group.len();
        let mean_rank = (start + 1 + end) as f64 / 2.0;
        rank_sum += mean_rank * group.iter().filter(|r| r.1).count() as f64;
        start = end;
    }
    Some((rank_sum - positives * (positives + 1.0) / 2.0) / (positives * negatives))
}

/// [`roc_auc`] of the per-pair weights for the pairs of the most confident operator.
pub fn best_operator_auc(demos: &Demonstrations, weights: &[f64]) -> Option<f64> {
    let best = demos.demos.iter().filter_map(|d| d.confidence).fold(f64::NEG_INFINITY, f64::max);
    let positive: Vec<bool> =
        demos.demo_of_pair.iter().map(|&d| demos.demos[d as usize].confidence == Some(best)).collect();
    roc_auc(weights, &positive)
}

#[cfg(test)]
mod tests {
    use super::roc_auc;

    #[test]
    fn roc_auc_counts_ordered_pairs_and_halves_ties() {
        assert_eq!(roc_auc(&[0.1, 0.2, 0.8, 0.9], &[false, false, true, true]), Some(1.0));
        assert_eq!(roc_auc(&[0.9, 0.8, 0.2, 0.1], &[false, false, true, true]), Some(0.0));
        // Positives {0.5, 0.3}, negatives {0.5, 0.1}: pairs won 1 + 0.5 (tie) + 1 + 0 = 2.5 of 4.
        assert_eq!(roc_auc(&[0.5, 0.3, 0.5, 0.1], &[true, true, false, false]), Some(0.625));
        assert_eq!(roc_auc(&[1.0, 1.0], &[true, true]), None);
    }

    #[test]
    fn roc_auc_is_total_on_nan_and_infinite_weights() {
        let positive = [true, false, true, false];
        assert_eq!(roc_auc(&[f64::NAN, 0.1, 0.2, 0.3], &positive), None, "a NaN weight has no rank");
        assert_eq!(roc_auc(&[f64::NAN; 4], &positive), None);
        assert_eq!(roc_auc(&[f64::INFINITY, 0.1, f64::INFINITY, f64::NEG_INFINITY], &positive), Some(1.0));
        // Positives {∞, 0}, negatives {∞, −∞}: 0.5 (tie at ∞) + 1 + 0 + 1 = 2.5 of 4.
        assert_eq!(roc_auc(&[f64::INFINITY, f64::INFINITY, 0.0, f64::NEG_INFINITY], &positive), Some(0.625));
    }
}
