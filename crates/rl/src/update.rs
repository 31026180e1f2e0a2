//! What the policy updates share: the epochs of shuffled minibatches that PPO (on libtorch or
//! [`crate::fused`]) and TRPO's value fit run over a rollout, and the figures an update reports.

use std::ops::Range;

use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use tch::Tensor;

/// Means over an update's minibatches.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct UpdateStats {
    pub policy_loss: f64,
    pub value_loss: f64,
    pub entropy: f64,
    pub approx_kl: f64,
    pub clip_fraction: f64,
    pub grad_norm: f64,
    pub explained_variance: f64,
    pub learning_rate: f64,
    /// TRPO only: the share of the full step its line search took (0: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub step_fraction: Option<f64>,
}

/// An optimizer that steps on minibatches of a rollout's rows.
pub(crate) trait MinibatchSteps {
    /// A new epoch: the rollout's rows in the order `order`, which the steps then slice.
    fn shuffled(&mut self, order: &[usize]);
    /// One step on the rows `rows` of the epoch's order.
    fn step(&mut self, rows: Range<usize>);
}

/// `epochs` passes over `batch` rows, each in a fresh random order cut into minibatches of
/// `minibatch_size` rows (the last one shorter); returns the number of steps taken.
pub(crate) fn minibatch_epochs(
    optimizer: &mut impl MinibatchSteps,
    batch: usize,
    minibatch_size: usize,
    epochs: usize,
    rng: &mut ChaCha8Rng,
) -> usize {
    let minibatch = minibatch_size.min(batch);
    let mut order: Vec<usize> = (0..batch).collect();
    let mut steps = 0;
    for _ in 0..epochs {
        order.shuffle(rng);
        optimizer.shuffled(&order);
        for start in (0..batch).step_by(minibatch) {
            optimizer.step(start..(start + minibatch).min(batch));
            steps += 1;
        }
    }
    steps
}

/// An epoch's row order as a libtorch index.
pub(crate) fn index_tensor(order: &[usize], device: tch::Device) -> Tensor {
    Tensor::from_slice(&order.iter().map(|&row| row as i64).collect::<Vec<_>>()).to_device(device)
}

/// `1 − Var(R − V)/Var(R)`, NaN where the returns do not vary.
pub(crate) fn explained_variance(returns: &Tensor, values: &Tensor) -> f64 {
    let residual_var = (returns - values).var(false).double_value(&[]);
    let returns_var = returns.var(false).double_value(&[]);
    if returns_var == 0.0 {
        f64::NAN
    } else {
        1.0 - residual_var / returns_var
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[derive(Default)]
    struct Recorder {
        epochs: Vec<Vec<usize>>,
        minibatches: Vec<Range<usize>>,
    }

    impl MinibatchSteps for Recorder {
        fn shuffled(&mut self, order: &[usize]) {
            self.epochs.push(order.to_vec());
        }
        fn step(&mut self, rows: Range<usize>) {
            self.minibatches.push(rows);
        }
    }

    #[test]
    fn every_epoch_visits_every_row_once_in_minibatches_with_a_short_last_one() {
        let mut recorder = Recorder::default();
        let steps = minibatch_epochs(&mut recorder, 10, 4, 3, &mut ChaCha8Rng::seed_from_u64(1));
        assert_eq!(steps, 9);
        assert_eq!(recorder.minibatches[..3], [0..4, 4..8, 8..10]);
        for order in &recorder.epochs {
            let mut sorted = order.clone();
            sorted.sort();
            assert_eq!(sorted, (0..10).collect::<Vec<_>>());
        }
        assert_ne!(recorder.epochs[0], recorder.epochs[1], "each epoch shuffles afresh");
    }
}
