//! A trained policy, frozen for acting: what rollouts, evaluation, operators and the policy
//! node run. It needs no libtorch at run time beyond loading.

use nalgebra::DVector;
use rand::{Rng, RngExt};
use rand_distr::StandardNormal;

use crate::inference::MlpSnapshot;
use crate::normalize::ObservationNormalizer;

#[derive(Debug, Clone, PartialEq)]
pub struct PolicySnapshot {
    pub mean: MlpSnapshot,
    pub log_std: Vec<f32>,
    pub normalizer: ObservationNormalizer,
    pub action_low: Vec<f64>,
    pub action_high: Vec<f64>,
}

impl PolicySnapshot {
    pub fn observation_dim(&self) -> usize {
        self.mean.input_dim()
    }

    pub fn action_dim(&self) -> usize {
        self.mean.output_dim()
    }

    fn mean_of_normalized(&self, normalized: &[f32]) -> DVector<f32> {
        self.mean.forward(normalized)
    }

    /// The Gaussian's mean for a raw observation, unclipped.
    pub fn mean(&self, observation: &[f64]) -> Vec<f64> {
        self.mean_of_normalized(&self.normalizer.normalize(observation)).iter().map(|&m| m as f64).collect()
    }

    /// The Gaussian's standard deviation, per action dimension (state-independent).
    pub fn std(&self) -> Vec<f64> {
        self.log_std.iter().map(|&s| (s as f64).exp()).collect()
    }

    /// The deterministic action for a raw observation, clipped to the action bounds.
    pub fn mean_action(&self, observation: &[f64]) -> Vec<f64> {
        let mean = self.mean_of_normalized(&self.normalizer.normalize(observation));
        self.clip(mean.iter().map(|&m| m as f64))
    }

    /// A draw of the Gaussian for a raw observation, clipped to the action bounds: how the
    /// operators act by default.
    pub fn sampled_action<R: Rng>(&self, observation: &[f64], rng: &mut R) -> Vec<f64> {
        let mut sample = vec![0.0f32; self.action_dim()];
        self.sample_normalized(&self.normalizer.normalize(observation), rng, &mut sample);
        self.clip(sample.iter().map(|&a| a as f64))
    }

    /// A sample `mean + std·ε` for an already normalized observation, unclipped (the log-prob
    /// is of this sample); the caller clips it for the env with [`PolicySnapshot::clip`].
    pub fn sample_normalized<R: Rng>(&self, normalized: &[f32], rng: &mut R, out: &mut [f32]) {
        let mean = self.mean_of_normalized(normalized);
        for ((o, m), log_std) in out.iter_mut().zip(mean.iter()).zip(&self.log_std) {
            let noise: f32 = rng.sample(StandardNormal);
            *o = m + log_std.exp() * noise;
        }
    }

    /// [`PolicySnapshot::clip`] into a buffer: rollouts call it every env step.
    pub fn clip_into(&self, action: &[f32], out: &mut [f64]) {
        for ((o, &a), (lo, hi)) in out.iter_mut().zip(action).zip(self.action_low.iter().zip(&self.action_high)) {
            *o = (a as f64).clamp(*lo, *hi);
        }
    }

    pub fn clip(&self, action: impl Iterator<Item = f64>) -> Vec<f64> {
        action.zip(self.action_low.iter().zip(&self.action_high)).map(|(a, (lo, hi))| a.clamp(*lo, *hi)).collect()
    }
}
