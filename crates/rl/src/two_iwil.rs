//! 2IWIL's confidence (Wu et al., 2019), as the WGAIL reference code's `2iwil.py` runs it: a
//! fraction of the demonstrated pairs is labelled with its demonstration's confidence; a
//! classifier learns from those and from the unlabelled rest by the non-negative
//! semi-supervised confidence risk, and predicts a confidence for every unlabelled pair. The
//! discriminator then weighs each pair by w = c / mean(c) (the paper's c/α).
//!
//! Where this departs from the reference code: its risk reduces each soft-margin loss to a
//! batch mean before multiplying by the confidences, which leaves only the batch's mean
//! confidence in the objective; here each pair's loss is weighed by its own confidence, as the
//! 2IWIL paper's risk is written. Inputs are standardized by the pairs' statistics, as D's are.

use rand::seq::SliceRandom;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use tch::nn::{self, Module, OptimizerConfig};
use tch::{Device, Kind, Tensor};

use crate::gail::Demonstrations;

/// How 2IWIL labels and learns.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TwoIwilConfig {
    /// The share of pairs whose confidence is known (the reference code's `--prior`, which it
    /// reads but never defines; 0.2 here).
    pub labelled_fraction: f64,
    /// The classifier's Adam steps (the reference code's 25,000).
    pub iterations: u64,
}

impl Default for TwoIwilConfig {
    fn default() -> Self {
        TwoIwilConfig { labelled_fraction: 0.2, iterations: 25_000 }
    }
}

/// The classifier of the reference code: two tanh layers of 40 with dropout ½, a small output.
struct Classifier {
    hidden: [nn::Linear; 2],
    output: nn::Linear,
}

impl Classifier {
    fn new(root: &nn::Path, inputs: i64) -> Classifier {
        let layer = |name: &str, from, to| nn::linear(root / name, from, to, Default::default());
        let output = layer("fc3", 40, 1);
        tch::no_grad(|| {
            let _ = output.ws.shallow_clone().g_mul_scalar_(0.1);
            let _ = output.bs.as_ref().map(|b| b.shallow_clone().zero_());
        });
        Classifier { hidden: [layer("fc1", inputs, 40), layer("fc2", 40, 40)], output }
    }

    fn logits(&self, x: &Tensor, train: bool) -> Tensor {
        let x = self.hidden[0].forward(x).tanh().dropout(0.5, train);
        let x = self.hidden[1].forward(&x).tanh().dropout(0.5, train);
        self.output.forward(&x)
    }
}

/// The non-negative semi-supervised confidence risk of one batch: `labelled` logits with their
/// confidences `c`, `unlabelled` logits, and β the unlabelled share of the pairs. Which class
/// the unlabelled pairs lean to follows whether the labelled confidences average above ½.
fn risk(labelled: &Tensor, c: &Tensor, unlabelled: &Tensor, beta: f64, mostly_confident: bool) -> Tensor {
    // Soft-margin losses per pair, log(1 + e^(−y·g)), for y = +1 and y = −1.
    let (as_positive, as_negative) = ((-labelled).softplus(), labelled.softplus());
    let (positive, negative) = if mostly_confident {
        let unlabelled_risk = (-unlabelled).softplus().mean(Kind::Float) * beta;
        let positive = ((c - beta) * &as_positive).mean(Kind::Float) + unlabelled_risk;
        let negative: Tensor = (1.0 - c) * &as_negative;
        (positive, negative.mean(Kind::Float))
    } else {
        let unlabelled_risk = unlabelled.softplus().mean(Kind::Float) * beta;
        let negative = ((1.0 - beta - c) * &as_negative).mean(Kind::Float) + unlabelled_risk;
        ((c * &as_positive).mean(Kind::Float), negative)
    };
    positive.clamp_min(0.0) + negative.clamp_min(0.0)
}

/// One confidence per pair: its demonstration's where the pair is labelled, the classifier's
/// prediction elsewhere. A demonstration without a confidence counts as 1.
pub fn confidences(demos: &Demonstrations, config: TwoIwilConfig, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let n = demos.len();
    let given: Vec<f64> =
        demos.demo_of_pair.iter().map(|&d| demos.demos[d as usize].confidence.unwrap_or(1.0)).collect();
    let labelled_count = ((config.labelled_fraction * n as f64).round() as usize).clamp(1, n.max(1));
    if n == 0 || labelled_count == n {
        return given;
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.shuffle(rng);
    let (labelled, unlabelled) = order.split_at(labelled_count);

    let pairs = Tensor::cat(&[demos.observation_tensor(Device::Cpu), demos.action_tensor(Device::Cpu)], 1);
    let inputs = (&pairs - pairs.mean_dim(0, true, Kind::Float)) / (pairs.std_dim(0, false, true) + 1e-6);
    let labels = Tensor::from_slice(&labelled.iter().map(|&i| given[i] as f32).collect::<Vec<_>>()).view([-1, 1]);
    let labelled_rows = Tensor::from_slice(&labelled.iter().map(|&i| i as i64).collect::<Vec<_>>());
    let unlabelled_rows = Tensor::from_slice(&unlabelled.iter().map(|&i| i as i64).collect::<Vec<_>>());
    let beta = unlabelled.len() as f64 / n as f64;
    let mostly_confident = labelled.iter().map(|&i| given[i]).sum::<f64>() / labelled_count as f64 > 0.5;

    // The classifier's initial weights and its dropout draw from libtorch's generator.
    tch::manual_seed(rng.random::<i64>());
    let store = nn::VarStore::new(Device::Cpu);
    let classifier = Classifier::new(&store.root(), inputs.size()[1]);
    let mut adam = nn::Adam { amsgrad: true, ..Default::default() }.build(&store, 5e-4).expect("an Adam optimizer");
    let batch = labelled_count.min(128);
    let unlabelled_batch = (batch * unlabelled.len() / labelled_count).max(1);
    for _ in 0..config.iterations {
        let l: Vec<i64> = (0..batch).map(|_| rng.random_range(0..labelled_count) as i64).collect();
        let u: Vec<i64> = (0..unlabelled_batch).map(|_| rng.random_range(0..unlabelled.len()) as i64).collect();
        let (l, u) = (Tensor::from_slice(&l), Tensor::from_slice(&u));
        let x_labelled = inputs.index_select(0, &labelled_rows.index_select(0, &l));
        let x_unlabelled = inputs.index_select(0, &unlabelled_rows.index_select(0, &u));
        let c = labels.index_select(0, &l);
        let objective = risk(
            &classifier.logits(&x_labelled, true),
            &c,
            &classifier.logits(&x_unlabelled, true),
            beta,
            mostly_confident,
        );
        adam.backward_step(&objective);
    }
    let predicted: Vec<f32> =
        tch::no_grad(|| classifier.logits(&inputs, false).sigmoid()).view([-1]).try_into().expect("f32 confidences");
    let mut confidence: Vec<f64> = predicted.into_iter().map(f64::from).collect();
    for &i in labelled {
        confidence[i] = given[i];
    }
    confidence
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;
    use crate::gail::DemoInfo;

    /// Two operators whose pairs sit apart: "good" (confidence 1) near +1, "poor" (0.2) near −1.
    fn two_operators(rng: &mut ChaCha8Rng) -> Demonstrations {
        let (mut observations, mut actions, mut demo_of_pair) = (vec![], vec![], vec![]);
        for (demo, centre) in [(0u32, 1.0f32), (1, -1.0)] {
            for _ in 0..400 {
                observations.extend([centre + rng.random_range(-0.5..0.5), rng.random_range(-1.0..1.0)]);
                actions.push(centre * 0.5 + rng.random_range(-0.2..0.2));
                demo_of_pair.push(demo);
            }
        }
        let info = |name: &str, confidence| DemoInfo { demo_id: name.into(), operator_name: name.into(), confidence };
        Demonstrations {
            observation_dim: 2,
            action_dim: 1,
            observations,
            actions,
            demo_of_pair,
            demos: vec![info("good", Some(1.0)), info("poor", Some(0.2))],
        }
    }

    #[test]
    fn the_classifier_gives_unlabelled_pairs_the_confidence_of_their_labelled_neighbours() {
        let demos = two_operators(&mut ChaCha8Rng::seed_from_u64(1));
        let config = TwoIwilConfig { labelled_fraction: 0.2, iterations: 800 };
        let confidence = confidences(&demos, config, &mut ChaCha8Rng::seed_from_u64(2));
        let given = |pair: usize| if demos.demo_of_pair[pair] == 0 { 1.0 } else { 0.2 };
        let labelled = (0..demos.len()).filter(|&i| confidence[i] == given(i)).count();
        assert!((150..=170).contains(&labelled), "{labelled} pairs kept their given confidence, not about 160");
        let mean_of = |demo: u32| {
            let predicted: Vec<f64> = (0..demos.len())
                .filter(|&i| demos.demo_of_pair[i] == demo && confidence[i] != given(i))
                .map(|i| confidence[i])
                .collect();
            predicted.iter().sum::<f64>() / predicted.len() as f64
        };
        let (good, poor) = (mean_of(0), mean_of(1));
        println!("predicted confidence: good {good:.3}, poor {poor:.3}");
        assert!(good > 0.7 && poor < 0.5 && good - poor > 0.4, "predicted: good {good:.3}, poor {poor:.3}");
        // The same seeds give the same confidences.
        assert_eq!(confidence, confidences(&demos, config, &mut ChaCha8Rng::seed_from_u64(2)));
    }
}
