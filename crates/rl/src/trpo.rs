//! TRPO's policy step (Schulman et al. 2015), as the WGAIL reference code (`trpo.py`) takes it:
//!
//! ```text
//! L(θ)   = mean(exp(log π_θ(a|s) − log π_old(a|s)) · A)       the surrogate
//! g      = ∇L(θ_old)
//! F·v    = mean_s Jμ(s)ᵀ Σ⁻¹ Jμ(s)·v + 2·v_logσ + damping·v    the Fisher of the policy, damped
//! x      = CG(F, g)                                           10 iterations
//! step   = √(2δ / xᵀF·x) · x                                   so that ½·stepᵀF·step = δ
//! θ      = θ_old + 0.5ᵏ·step, for the first k < 10 whose gain in L is positive and over 0.1
//!          of the linear prediction gᵀ·0.5ᵏ·step; else θ_old
//! ```
//!
//! The reference code gets F·v by differentiating the mean KL twice. For a Gaussian policy with
//! a state-independent log-std that Hessian is the closed form above (a test checks the two
//! agree), which costs one forward-mode and one backward pass of the policy net.
//!
//! [`update`] then fits the value net alone, by `epochs` of Adam minibatches on ½(V − R)², as
//! the reference code fits it.

use std::ops::Range;

use rand_chacha::ChaCha8Rng;
use tch::{Kind, Tensor};

use crate::adam::Adam;
use crate::config::{PpoConfig, TrpoConfig};
use crate::nets::ActorCritic;
use crate::ppo_loss::Minibatch;
use crate::update::{explained_variance, index_tensor, minibatch_epochs, MinibatchSteps, UpdateStats};

/// What one policy step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PolicyStep {
    /// The surrogate's gain, `L(θ) − L(θ_old)`.
    pub surrogate_gain: f64,
    /// The mean `KL(π_old ‖ π)` over the rollout's states.
    pub kl: f64,
    /// The share of the full step taken: 0.5ᵏ, or 0 when the line search took none.
    pub step_fraction: f64,
    pub grad_norm: f64,
}

fn dot(a: &Tensor, b: &Tensor) -> f64 {
    (a * b).sum(Kind::Double).double_value(&[])
}

/// Solves `A·x = b` for a symmetric positive definite `A`, given as `apply(v) = A·v`, in at most
/// `iterations` conjugate-gradient steps from `x = 0`.
pub fn conjugate_gradient(mut apply: impl FnMut(&Tensor) -> Tensor, b: &Tensor, iterations: usize) -> Tensor {
    let mut x = b.zeros_like();
    let (mut residual, mut direction) = (b.copy(), b.copy());
    let mut residual_norm = dot(&residual, &residual);
    for _ in 0..iterations {
        if residual_norm < 1e-10 {
            break;
        }
        let a_direction = apply(&direction);
        let alpha = residual_norm / dot(&direction, &a_direction);
        x += &direction * alpha;
        residual -= a_direction * alpha;
        let next_norm = dot(&residual, &residual);
        direction = &residual + direction * (next_norm / residual_norm);
        residual_norm = next_norm;
    }
    x
}

/// The mean over rows of `KL(N(μ₀, σ₀²) ‖ N(μ₁, σ₁²))`, summed over action dimensions.
pub fn gaussian_kl(mean0: &Tensor, log_std0: &Tensor, mean1: &Tensor, log_std1: &Tensor) -> f64 {
    let (variance0, variance1) = ((log_std0 * 2.0).exp(), (log_std1 * 2.0).exp());
    let per_dim = log_std1 - log_std0 + (variance0 + (mean0 - mean1).square()) / (variance1 * 2.0) - 0.5;
    per_dim.sum_dim_intlist(-1, false, Kind::Double).mean(Kind::Double).double_value(&[])
}

/// The Fisher-vector product at the parameters `forward` was taken with: `F·v + damping·v`.
/// `v` is shaped like the parameters and zero on the value net; so is the result, as long as
/// the value net's part of `net.grad` is zero.
fn fisher_vector_product(
    net: &mut ActorCritic,
    forward: &crate::nets::Forward,
    inverse_variance: &Tensor,
    v: &Tensor,
    damping: f64,
) -> Tensor {
    let rows = forward.mean.size()[0] as f64;
    let d_mean = net.mean_jvp(forward, v) * inverse_variance / rows;
    let d_log_std = net.log_std_part(v) * 2.0;
    net.policy_backward(forward, d_mean, &d_log_std);
    &net.grad + v * damping
}

/// One TRPO step of the policy on the whole rollout `batch` (its returns and old values are not
/// used). The value net's parameters are left as they are.
pub fn policy_step(
    net: &mut ActorCritic,
    batch: &Minibatch,
    normalize_advantages: bool,
    config: &TrpoConfig,
) -> PolicyStep {
    tch::no_grad(|| {
        let rows = batch.observations.size()[0] as f64;
        let advantages = if normalize_advantages {
            (&batch.advantages - batch.advantages.mean(Kind::Float)) / (batch.advantages.std(true) + 1e-8)
        } else {
            batch.advantages.shallow_clone()
        };
        let surrogate = |net: &ActorCritic| {
            let ratio = (net.log_prob(&batch.observations, &batch.actions) - &batch.old_log_probs).exp();
            (ratio * &advantages).mean(Kind::Double).double_value(&[])
        };
        let forward = net.forward(&batch.observations);
        let old_log_std = net.log_std().copy();
        let std = old_log_std.exp();
        let inverse_variance = (&old_log_std * -2.0).exp();

        // g at θ_old, where the ratio is 1: ∂L/∂μ = A·(a − μ)/σ²/N, ∂L/∂logσ = Σ A·(z² − 1)/N.
        let z = (&batch.actions - &forward.mean) / &std;
        let weights = advantages.unsqueeze(-1) / rows;
        let d_mean = &weights * &z / &std;
        let d_log_std = (&weights * (z.square() - 1.0)).sum_dim_intlist(0, false, Kind::Float);
        // Only the policy's part is written from here on, so the value net's stays zero.
        let _ = net.grad.zero_();
        net.policy_backward(&forward, d_mean, &d_log_std);
        let gradient = net.grad.copy();
        let grad_norm = dot(&gradient, &gradient).sqrt();
        if grad_norm == 0.0 {
            return PolicyStep { surrogate_gain: 0.0, kl: 0.0, step_fraction: 0.0, grad_norm };
        }

        let direction = conjugate_gradient(
            |v| fisher_vector_product(net, &forward, &inverse_variance, v, config.damping),
            &gradient,
            config.cg_iterations,
        );
        let curvature =
            dot(&direction, &fisher_vector_product(net, &forward, &inverse_variance, &direction, config.damping));
        let full_step = direction * (2.0 * config.max_kl / curvature).sqrt();
        let predicted_gain = dot(&gradient, &full_step);

        let old_params = net.params.copy();
        let before = surrogate(net);
        let mut taken = None;
        for halvings in 0..config.max_backtracks {
            let fraction = 0.5f64.powi(halvings as i32);
            net.load_params(&(&old_params + &full_step * fraction));
            let gain = surrogate(net) - before;
            if gain > 0.0 && gain / (predicted_gain * fraction) > config.accept_ratio {
                taken = Some((fraction, gain));
                break;
            }
        }
        let (step_fraction, surrogate_gain) = taken.unwrap_or_else(|| {
            net.load_params(&old_params);
            (0.0, 0.0)
        });
        let kl = gaussian_kl(&forward.mean, &old_log_std, &net.mean(&batch.observations), net.log_std());
        PolicyStep { surrogate_gain, kl, step_fraction, grad_norm }
    })
}

/// The value net's minibatch steps on ½(V − R)². Adam sees zero gradients on the policy's
/// parameters, so it leaves them where the policy step put them.
struct ValueFit<'a> {
    net: &'a mut ActorCritic,
    adam: &'a mut Adam,
    all: &'a Minibatch,
    learning_rate: f64,
    /// The observations and returns in the epoch's order.
    shuffled: [Tensor; 2],
    loss_sum: Tensor,
}

impl MinibatchSteps for ValueFit<'_> {
    fn shuffled(&mut self, order: &[usize]) {
        let index = index_tensor(order, self.all.observations.device());
        self.shuffled = [&self.all.observations, &self.all.returns].map(|t| t.index_select(0, &index));
    }

    fn step(&mut self, rows: Range<usize>) {
        let size = rows.len() as i64;
        let [observations, returns] = self.shuffled.each_ref().map(|t| t.narrow(0, rows.start as i64, size));
        tch::no_grad(|| {
            let (value, trace) = self.net.value_forward(&observations);
            let error = value - &returns;
            self.loss_sum += error.square().mean(Kind::Float) * 0.5;
            self.net.value_backward(&trace, error / size as f64);
        });
        self.adam.step(&mut self.net.params, &self.net.grad, self.learning_rate);
    }
}

/// TRPO's update: the policy step on the whole rollout `all`, then the value fit.
pub fn update(
    net: &mut ActorCritic,
    adam: &mut Adam,
    rng: &mut ChaCha8Rng,
    all: &Minibatch,
    config: &PpoConfig,
    learning_rate: f64,
) -> UpdateStats {
    let step = policy_step(net, all, config.normalize_advantages, &config.trpo);
    let batch = all.observations.size()[0] as usize;
    let _ = net.grad.zero_();
    let loss_sum = Tensor::zeros([], (Kind::Float, all.observations.device()));
    let mut fit = ValueFit { net, adam, all, learning_rate, shuffled: [Tensor::new(), Tensor::new()], loss_sum };
    let minibatches = minibatch_epochs(&mut fit, batch, config.minibatch_size, config.epochs, rng);
    UpdateStats {
        policy_loss: -step.surrogate_gain,
        value_loss: fit.loss_sum.double_value(&[]) / minibatches.max(1) as f64,
        entropy: fit.net.entropy().double_value(&[]),
        approx_kl: step.kl,
        clip_fraction: 0.0,
        grad_norm: step.grad_norm,
        explained_variance: explained_variance(&all.returns, &all.old_values),
        learning_rate,
        step_fraction: Some(step.step_fraction),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nets::Architecture;
    use tch::Device;

    fn net(seed: u64) -> ActorCritic {
        tch::manual_seed(seed as i64);
        let arch = Architecture { observation_dim: 6, action_dim: 3, hidden: vec![16, 16] };
        let mut net = ActorCritic::new(arch, Device::Cpu, &mut rand::SeedableRng::seed_from_u64(seed));
        let moved = &net.params + Tensor::randn([net.layout.len], (Kind::Float, Device::Cpu)) * 0.3;
        net.load_params(&moved);
        net
    }

    #[test]
    fn conjugate_gradient_solves_a_positive_definite_system() {
        let m = Tensor::randn([8, 8], (Kind::Double, Device::Cpu));
        let a = m.mm(&m.tr()) + Tensor::eye(8, (Kind::Double, Device::Cpu));
        let b = Tensor::randn([8], (Kind::Double, Device::Cpu));
        let x = conjugate_gradient(|v| a.mv(v), &b, 8);
        let error = (a.mv(&x) - &b).abs().max().double_value(&[]);
        assert!(error < 1e-6, "A·x misses b by {error}");
    }

    /// The reference code's F·v: the gradient of ⟨∇KL, v⟩, with the KL's own mean and log-std
    /// held at the current values, by libtorch's double backward.
    fn fisher_by_double_backward(net: &ActorCritic, observations: &Tensor, v: &Tensor, damping: f64) -> Tensor {
        let (mean, _, log_std, leaf) = net.autograd_copy(observations);
        let (mean0, log_std0) = (mean.detach(), log_std.detach());
        let kl = (&log_std - &log_std0
            + ((&log_std0 * 2.0).exp() + (&mean0 - &mean).square()) / ((&log_std * 2.0).exp() * 2.0)
            - 0.5)
            .sum_dim_intlist(-1, false, Kind::Float)
            .mean(Kind::Float);
        let gradient = Tensor::run_backward(&[kl], &[&leaf], true, true).remove(0);
        let along = (gradient * v).sum(Kind::Float);
        Tensor::run_backward(&[along], &[&leaf], false, false).remove(0) + v * damping
    }

    #[test]
    fn the_closed_form_fisher_product_is_the_kl_hessian_the_reference_code_uses() {
        let mut net = net(3);
        let observations = Tensor::randn([64, 6], (Kind::Float, Device::Cpu));
        // A direction on the policy only, as every CG iterate is.
        let value_start = net.layout.value[0].offset;
        let v = Tensor::randn([net.layout.len], (Kind::Float, Device::Cpu));
        let _ = v.narrow(0, value_start, net.layout.log_std_offset - value_start).zero_();
        let expected = fisher_by_double_backward(&net, &observations, &v, 0.1);
        let ours = tch::no_grad(|| {
            let forward = net.forward(&observations);
            let inverse_variance = (net.log_std() * -2.0).exp();
            fisher_vector_product(&mut net, &forward, &inverse_variance, &v, 0.1)
        });
        let difference = (&ours - &expected).abs().max().double_value(&[]);
        let scale = expected.abs().max().double_value(&[]);
        assert!(difference < 1e-4 * scale, "closed form and double backward differ by {difference} (scale {scale})");
    }

    #[test]
    fn a_step_raises_the_surrogate_within_the_kl_bound() {
        let mut net = net(5);
        let (rows, f) = (256, (Kind::Float, Device::Cpu));
        let observations = Tensor::randn([rows, 6], f);
        let actions = tch::no_grad(|| net.mean(&observations)) + Tensor::randn([rows, 3], f);
        let old_log_probs = tch::no_grad(|| net.log_prob(&observations, &actions));
        let batch = Minibatch {
            // Advantages that favour some actions, so there is something to gain.
            advantages: actions.narrow(1, 0, 1).squeeze_dim(1) - actions.narrow(1, 2, 1).squeeze_dim(1),
            returns: Tensor::zeros([rows], f),
            old_values: Tensor::zeros([rows], f),
            observations,
            actions,
            old_log_probs,
        };
        let value_before = net.params.narrow(0, net.layout.value[0].offset, 10).copy();
        let config = TrpoConfig::default();
        let step = policy_step(&mut net, &batch, true, &config);
        assert!(step.step_fraction > 0.0 && step.surrogate_gain > 0.0, "{step:?}");
        assert!(
            step.kl > 0.0 && step.kl < 1.5 * config.max_kl,
            "the step's KL {} is far past δ = {}",
            step.kl,
            config.max_kl
        );
        assert!(net.params.narrow(0, net.layout.value[0].offset, 10).equal(&value_before), "the value net moved");
    }
}
