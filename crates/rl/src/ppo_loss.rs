//! The PPO loss of one minibatch and its gradient, by hand. Each line maps to CleanRL's loss:
//!
//! ```text
//! ratio   = exp(log π(a|s) − log π_old(a|s))
//! L_pg    = mean(max(−A·ratio, −A·clip(ratio, 1 ± ε)))
//! L_v     = ½·mean(max((V − R)², (V_old + clip(V − V_old, ±ε) − R)²))   (or ½·mean((V − R)²))
//! L       = L_pg − c_ent·H + c_v·L_v
//! ```
//!
//! and the test below checks the gradient against libtorch's autograd on the same formula.

use tch::{Kind, Tensor};

use crate::nets::{ActorCritic, LOG_2PI};

/// One minibatch, rows aligned: normalized observations, sampled actions, and from the
/// rollout the log-probs, advantages, value targets and values.
pub struct Minibatch {
    pub observations: Tensor,
    pub actions: Tensor,
    pub old_log_probs: Tensor,
    pub advantages: Tensor,
    pub returns: Tensor,
    pub old_values: Tensor,
}

#[derive(Debug, Clone, Copy)]
pub struct LossCoefficients {
    pub clip_coef: f64,
    pub clip_value_loss: bool,
    pub entropy_coef: f64,
    pub value_coef: f64,
    pub normalize_advantages: bool,
}

/// Scalar tensors, left on the device so no step waits for a host copy.
pub struct LossTerms {
    pub policy_loss: Tensor,
    pub value_loss: Tensor,
    pub entropy: Tensor,
    pub approx_kl: Tensor,
    pub clip_fraction: Tensor,
}

/// Computes the loss of `batch` and leaves `∂L/∂params` in `net.grad`.
pub fn loss_and_gradient(net: &mut ActorCritic, batch: &Minibatch, c: &LossCoefficients) -> LossTerms {
    tch::no_grad(|| {
        let rows = batch.observations.size()[0] as f64;
        let forward = net.forward(&batch.observations);
        let std = net.log_std().exp();

        // Policy term.
        let z = (&batch.actions - &forward.mean) / &std;
        let z_squared = z.square();
        let log_probs = (&z_squared * -0.5 - net.log_std()).sum_dim_intlist(-1, false, Kind::Float)
            - 0.5 * LOG_2PI * net.arch.action_dim as f64;
        let log_ratio = &log_probs - &batch.old_log_probs;
        let ratio = log_ratio.exp();
        let advantages = if c.normalize_advantages {
            (&batch.advantages - batch.advantages.mean(Kind::Float)) / (batch.advantages.std(true) + 1e-8)
        } else {
            batch.advantages.shallow_clone()
        };
        let unclipped = -&advantages * &ratio;
        let clipped = -&advantages * ratio.clamp(1.0 - c.clip_coef, 1.0 + c.clip_coef);
        let policy_loss = unclipped.maximum(&clipped).mean(Kind::Float);
        // Where the unclipped term is the max, its gradient flows; elsewhere the ratio is outside
        // the clip range and the clipped term is flat.
        let d_ratio = (-&advantages / rows) * unclipped.ge_tensor(&clipped).to_kind(Kind::Float);
        let d_log_probs = (d_ratio * &ratio).unsqueeze(-1);
        let d_mean = &d_log_probs * &z / &std;
        let d_log_std = (&d_log_probs * (&z_squared - 1.0)).sum_dim_intlist(0, false, Kind::Float) - c.entropy_coef;

        // Value term.
        let error = &forward.value - &batch.returns;
        let (value_loss, d_value) = if c.clip_value_loss {
            let change = &forward.value - &batch.old_values;
            let clipped_error = &batch.old_values + change.clamp(-c.clip_coef, c.clip_coef) - &batch.returns;
            let (plain, capped) = (error.square(), clipped_error.square());
            let loss = plain.maximum(&capped).mean(Kind::Float) * 0.5;
            let inside = change.abs().lt(c.clip_coef).to_kind(Kind::Float);
            let d = error.where_self(&plain.ge_tensor(&capped), &(clipped_error * inside));
            (loss, d * (c.value_coef / rows))
        } else {
            (error.square().mean(Kind::Float) * 0.5, error * (c.value_coef / rows))
        };

        net.backward(&forward, d_mean, &d_log_std, d_value);
        LossTerms {
            policy_loss,
            value_loss,
            entropy: net.entropy(),
            // The low-variance estimator (ratio − 1) − log ratio, as CleanRL.
            approx_kl: ((&ratio - 1.0) - &log_ratio).mean(Kind::Float),
            clip_fraction: (&ratio - 1.0).abs().gt(c.clip_coef).to_kind(Kind::Float).mean(Kind::Float),
        }
    })
}

/// A perturbed network (so the output layers are not near zero) and a minibatch whose old
/// log-probs sit ±0.5 from the current ones, so many ratios fall outside 1 ± 0.2.
#[cfg(test)]
pub(crate) fn clipping_case(seed: i64) -> (ActorCritic, Minibatch) {
    use crate::nets::Architecture;
    use tch::Device;
    tch::manual_seed(seed);
    let arch = Architecture { observation_dim: 6, action_dim: 3, hidden: vec![16, 16] };
    let mut net = ActorCritic::new(arch, Device::Cpu, &mut rand::SeedableRng::seed_from_u64(seed as u64));
    let moved = &net.params + Tensor::randn([net.layout.len], (Kind::Float, Device::Cpu)) * 0.3;
    net.load_params(&moved);
    let (rows, f) = (64, (Kind::Float, Device::Cpu));
    let observations = Tensor::randn([rows, 6], f);
    let actions = Tensor::randn([rows, 3], f);
    let current = tch::no_grad(|| net.log_prob(&observations, &actions));
    let old_values = tch::no_grad(|| net.value(&observations)) + Tensor::randn([rows], f) * 0.3;
    let batch = Minibatch {
        old_log_probs: &current + Tensor::randn([rows], f) * 0.5,
        advantages: Tensor::randn([rows], f),
        returns: Tensor::randn([rows], f),
        old_values,
        observations,
        actions,
    };
    (net, batch)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nets::gaussian_log_prob;

    /// CleanRL's loss, written with autograd in mind, as the reference.
    fn reference_loss(mean: &Tensor, log_std: &Tensor, value: &Tensor, b: &Minibatch, c: &LossCoefficients) -> Tensor {
        let log_ratio = gaussian_log_prob(mean, log_std, &b.actions) - &b.old_log_probs;
        let ratio = log_ratio.exp();
        let adv = (&b.advantages - b.advantages.mean(Kind::Float)) / (b.advantages.std(true) + 1e-8);
        let pg =
            (-&adv * &ratio).maximum(&(-&adv * ratio.clamp(1.0 - c.clip_coef, 1.0 + c.clip_coef))).mean(Kind::Float);
        let v_clipped = &b.old_values + (value - &b.old_values).clamp(-c.clip_coef, c.clip_coef);
        let v_loss = (value - &b.returns).square().maximum(&(v_clipped - &b.returns).square()).mean(Kind::Float) * 0.5;
        let entropy = (log_std + 0.5 * (1.0 + LOG_2PI)).sum(Kind::Float);
        pg - entropy * c.entropy_coef + v_loss * c.value_coef
    }

    #[test]
    fn the_hand_gradient_matches_autograd_with_clipping_active() {
        let (mut net, batch) = clipping_case(11);
        let c = LossCoefficients {
            clip_coef: 0.2,
            clip_value_loss: true,
            entropy_coef: 0.01,
            value_coef: 0.5,
            normalize_advantages: true,
        };

        let terms = loss_and_gradient(&mut net, &batch, &c);
        let (mean, value, log_std, leaf) = net.autograd_copy(&batch.observations);
        let loss = reference_loss(&mean, &log_std, &value, &batch, &c);
        loss.backward();
        let expected_loss = loss.double_value(&[]);
        let ours = terms.policy_loss.double_value(&[]) - 0.01 * terms.entropy.double_value(&[])
            + 0.5 * terms.value_loss.double_value(&[]);
        assert!((ours - expected_loss).abs() < 1e-5, "loss {ours} vs {expected_loss}");
        let clip_fraction = terms.clip_fraction.double_value(&[]);
        assert!(clip_fraction > 0.2, "the test should exercise the clipped branch ({clip_fraction})");
        let difference = (&net.grad - leaf.grad()).abs().max().double_value(&[]);
        let scale = leaf.grad().abs().max().double_value(&[]);
        assert!(difference < 1e-5 * scale.max(1.0), "gradient differs from autograd by {difference} (max {scale})");
    }
}
