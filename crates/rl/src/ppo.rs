//! PPO's update on libtorch (Schulman et al. 2017; CleanRL's `ppo_continuous_action.py`):
//! `epochs` passes of Adam over shuffled minibatches of the clipped-surrogate loss
//! ([`crate::ppo_loss`]), with the gradient norm clipped before each step.

use std::ops::Range;

use rand_chacha::ChaCha8Rng;
use tch::{Kind, Tensor};

use crate::adam::{clip_grad_norm, Adam};
use crate::config::PpoConfig;
use crate::nets::ActorCritic;
use crate::ppo_loss::{loss_and_gradient, LossCoefficients, Minibatch};
use crate::update::{explained_variance, index_tensor, minibatch_epochs, MinibatchSteps, UpdateStats};

/// The minibatch steps, with the sums of their figures kept on the device (read once, at the end).
struct ClippedSurrogate<'a> {
    net: &'a mut ActorCritic,
    adam: &'a mut Adam,
    all: &'a Minibatch,
    coefficients: LossCoefficients,
    max_grad_norm: f64,
    learning_rate: f64,
    /// The rollout gathered in the epoch's order: minibatches are then contiguous slices.
    shuffled: [Tensor; 6],
    /// policy loss, value loss, entropy, approximate KL, clip fraction, gradient norm.
    sums: [Tensor; 6],
}

impl MinibatchSteps for ClippedSurrogate<'_> {
    fn shuffled(&mut self, order: &[usize]) {
        let Minibatch { observations, actions, old_log_probs, advantages, returns, old_values } = self.all;
        let index = index_tensor(order, observations.device());
        self.shuffled =
            [observations, actions, old_log_probs, advantages, returns, old_values].map(|t| t.index_select(0, &index));
    }

    fn step(&mut self, rows: Range<usize>) {
        let [observations, actions, old_log_probs, advantages, returns, old_values] =
            self.shuffled.each_ref().map(|t| t.narrow(0, rows.start as i64, rows.len() as i64));
        let batch = Minibatch { observations, actions, old_log_probs, advantages, returns, old_values };
        let terms = loss_and_gradient(self.net, &batch, &self.coefficients);
        let grad_norm = clip_grad_norm(&mut self.net.grad, self.max_grad_norm);
        self.adam.step(&mut self.net.params, &self.net.grad, self.learning_rate);
        let figures =
            [terms.policy_loss, terms.value_loss, terms.entropy, terms.approx_kl, terms.clip_fraction, grad_norm];
        for (sum, figure) in self.sums.iter_mut().zip(figures) {
            *sum += figure;
        }
    }
}

/// One PPO update of `net` on the whole rollout `all`.
pub fn update(
    net: &mut ActorCritic,
    adam: &mut Adam,
    rng: &mut ChaCha8Rng,
    all: &Minibatch,
    config: &PpoConfig,
    learning_rate: f64,
) -> UpdateStats {
    let device = all.observations.device();
    let batch = all.observations.size()[0] as usize;
    let mut surrogate = ClippedSurrogate {
        net,
        adam,
        all,
        coefficients: config.loss_coefficients(),
        max_grad_norm: config.max_grad_norm,
        learning_rate,
        shuffled: std::array::from_fn(|_| Tensor::new()),
        sums: std::array::from_fn(|_| Tensor::zeros([], (Kind::Float, device))),
    };
    let minibatches = minibatch_epochs(&mut surrogate, batch, config.minibatch_size, config.epochs, rng);
    let [policy_loss, value_loss, entropy, approx_kl, clip_fraction, grad_norm] =
        surrogate.sums.map(|sum| sum.double_value(&[]) / minibatches as f64);
    UpdateStats {
        policy_loss,
        value_loss,
        entropy,
        approx_kl,
        clip_fraction,
        grad_norm,
        explained_variance: explained_variance(&all.returns, &all.old_values),
        learning_rate,
        step_fraction: None,
    }
}
