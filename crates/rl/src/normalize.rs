//! Running statistics for observation and reward normalization, saved with the policy because
//! a policy trained on normalized inputs is meaningless without them.

use serde::{Deserialize, Serialize};

/// Mean and variance over everything seen so far (Chan et al.'s parallel update, as SB3's
/// `RunningMeanStd`), per dimension, in f64 so long runs do not drift.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunningMeanStd {
    pub mean: Vec<f64>,
    pub var: Vec<f64>,
    /// Starts at a tiny value, as SB3's, so the first update is not a division by zero.
    pub count: f64,
}

impl RunningMeanStd {
    pub fn new(dim: usize) -> Self {
        RunningMeanStd { mean: vec![0.0; dim], var: vec![1.0; dim], count: 1e-4 }
    }

    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Folds in a batch of rows (row-major, `rows × dim`).
    pub fn update(&mut self, batch: &[f64]) {
        let dim = self.dim();
        assert_eq!(batch.len() % dim, 0, "batch is not a whole number of rows");
        let rows = (batch.len() / dim) as f64;
        if rows == 0.0 {
            return;
        }
        for d in 0..dim {
            let column = batch.iter().skip(d).step_by(dim);
            let batch_mean = column.clone().sum::<f64>() / rows;
            let batch_var = column.map(|x| (x - batch_mean).powi(2)).sum::<f64>() / rows;
            let delta = batch_mean - self.mean[d];
            let total = self.count + rows;
            self.mean[d] += delta * rows / total;
            let m2 = self.var[d] * self.count + batch_var * rows + delta * delta * self.count * rows / total;
            self.var[d] = m2 / total;
        }
        self.count += rows;
    }
}

/// Observation normalization: `clip((x − mean) / sqrt(var + ε), ±clip)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObservationNormalizer {
    pub stats: RunningMeanStd,
    pub clip: f64,
    pub epsilon: f64,
}

impl ObservationNormalizer {
    pub fn new(dim: usize) -> Self {
        ObservationNormalizer { stats: RunningMeanStd::new(dim), clip: 10.0, epsilon: 1e-8 }
    }

    /// Normalizes rows of `raw` into `out`, which has the same length.
    pub fn normalize_into(&self, raw: &[f64], out: &mut [f32]) {
        let dim = self.stats.dim();
        for (i, (x, o)) in raw.iter().zip(out.iter_mut()).enumerate() {
            let d = i % dim;
            let z = (x - self.stats.mean[d]) / (self.stats.var[d] + self.epsilon).sqrt();
            *o = z.clamp(-self.clip, self.clip) as f32;
        }
    }

    pub fn normalize(&self, raw: &[f64]) -> Vec<f32> {
        let mut out = vec![0.0; raw.len()];
        self.normalize_into(raw, &mut out);
        out
    }
}

/// Reward scaling as SB3's `VecNormalize` and Gymnasium's `NormalizeReward`: divide by the
/// standard deviation of the discounted return, then clip. The mean is not subtracted, so the
/// sign of a reward (alive bonus, −log D ≥ 0) is kept.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RewardNormalizer {
    pub return_stats: RunningMeanStd,
    /// The running discounted return of each env copy.
    pub returns: Vec<f64>,
    pub gamma: f64,
    pub clip: f64,
    pub epsilon: f64,
}

impl RewardNormalizer {
    pub fn new(num_envs: usize, gamma: f64) -> Self {
        RewardNormalizer {
            return_stats: RunningMeanStd::new(1),
            returns: vec![0.0; num_envs],
            gamma,
            clip: 10.0,
            epsilon: 1e-8,
        }
    }

    /// Scales one vector step's rewards in place; `dones[i]` ends copy `i`'s running return.
    pub fn normalize_step(&mut self, rewards: &mut [f64], dones: &[bool]) {
        for (ret, r) in self.returns.iter_mut().zip(rewards.iter()) {
            *ret = *ret * self.gamma + r;
        }
        self.return_stats.update(&self.returns);
        let scale = (self.return_stats.var[0] + self.epsilon).sqrt();
        for r in rewards.iter_mut() {
            *r = (*r / scale).clamp(-self.clip, self.clip);
        }
        for (ret, &done) in self.returns.iter_mut().zip(dones) {
            if done {
                *ret = 0.0;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn batched_updates_match_the_statistics_of_all_rows() {
        let rows: Vec<f64> = (0..300).map(|i| ((i * 37 % 101) as f64).sin() * 3.0 + (i % 2) as f64).collect();
        let mut stats = RunningMeanStd::new(3);
        for chunk in rows.chunks(3 * 7) {
            stats.update(chunk);
        }
        for d in 0..3 {
            let column: Vec<f64> = rows.iter().skip(d).step_by(3).copied().collect();
            let n = column.len() as f64;
            let mean = column.iter().sum::<f64>() / n;
            let var = column.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
            // The 1e-4 prior count pulls the estimate by about 1e-4 / n.
            assert!((stats.mean[d] - mean).abs() < 1e-5, "mean {} vs {mean}", stats.mean[d]);
            assert!((stats.var[d] - var).abs() < 1e-4 * var.max(1.0), "var {} vs {var}", stats.var[d]);
        }
        assert!((stats.count - 100.0).abs() < 1e-3);
    }

    #[test]
    fn normalized_observations_have_zero_mean_unit_variance_and_are_clipped() {
        let mut normalizer = ObservationNormalizer::new(2);
        let rows: Vec<f64> = (0..1000).flat_map(|i| [i as f64, 5.0 + (i % 2) as f64 * 2.0]).collect();
        normalizer.stats.update(&rows);
        let z = normalizer.normalize(&rows);
        let mean0 = z.iter().step_by(2).map(|&v| v as f64).sum::<f64>() / 1000.0;
        let var1 = z.iter().skip(1).step_by(2).map(|&v| (v as f64).powi(2)).sum::<f64>() / 1000.0;
        assert!(mean0.abs() < 1e-3 && (var1 - 1.0).abs() < 1e-3, "{mean0} {var1}");
        assert_eq!(normalizer.normalize(&[1e9, -1e9]), vec![10.0, -10.0]);
    }

    #[test]
    fn reward_scaling_divides_by_the_return_std_and_resets_on_done() {
        let mut normalizer = RewardNormalizer::new(1, 0.5);
        let mut rewards = [2.0];
        normalizer.normalize_step(&mut rewards, &[false]);
        assert_eq!(normalizer.returns, vec![2.0]);
        let mut rewards = [2.0];
        normalizer.normalize_step(&mut rewards, &[true]);
        // Returns seen: 2, then 2·0.5 + 2 = 3; their variance is 0.25 (the prior count is negligible).
        let expected = 2.0 / (normalizer.return_stats.var[0] + 1e-8).sqrt();
        assert!((normalizer.return_stats.var[0] - 0.25).abs() < 1e-3);
        assert!((rewards[0] - expected).abs() < 1e-12);
        assert_eq!(normalizer.returns, vec![0.0], "done resets the running return");
    }
}
