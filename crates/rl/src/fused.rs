//! The PPO minibatch step on the CPU without libtorch: the loss and gradient of
//! [`crate::ppo_loss`], then the clipping and Adam of [`crate::adam`], on plain `f32` buffers in
//! the [`Layout`] of the flat parameter tensor, with the kernels of [`crate::host_mlp`].
//!
//! For networks this small, libtorch's dispatch of some 90 small ops per minibatch costs more
//! than the arithmetic. The tests check this path against the libtorch one.

use std::ops::Range;

use rand_chacha::ChaCha8Rng;
use tch::Tensor;

use crate::adam::Adam;
use crate::config::PpoConfig;
use crate::host_mlp::{adam_step, backward, forward};
pub use crate::host_mlp::{AdamSettings, OptimizerState};
use crate::inference::to_vec_f32;
use crate::nets::{ActorCritic, Layout, LOG_2PI};
use crate::ppo_loss::{LossCoefficients, Minibatch};
use crate::update::{explained_variance, minibatch_epochs, MinibatchSteps, UpdateStats};

/// One minibatch, rows aligned, as in [`crate::ppo_loss::Minibatch`].
pub struct MinibatchRows<'a> {
    pub observations: &'a [f32],
    pub actions: &'a [f32],
    pub old_log_probs: &'a [f32],
    pub advantages: &'a [f32],
    pub returns: &'a [f32],
    pub old_values: &'a [f32],
}

/// The step's gradient-norm cap, and Adam's constants and learning rate.
#[derive(Debug, Clone, Copy)]
pub struct StepSettings {
    pub max_grad_norm: f64,
    pub adam: AdamSettings,
}

/// What [`crate::ppo_loss::LossTerms`] holds, plus the gradient norm before clipping.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepFigures {
    pub policy_loss: f64,
    pub value_loss: f64,
    pub entropy: f64,
    pub approx_kl: f64,
    pub clip_fraction: f64,
    pub grad_norm: f64,
}

impl std::ops::AddAssign for StepFigures {
    fn add_assign(&mut self, other: StepFigures) {
        self.policy_loss += other.policy_loss;
        self.value_loss += other.value_loss;
        self.entropy += other.entropy;
        self.approx_kl += other.approx_kl;
        self.clip_fraction += other.clip_fraction;
        self.grad_norm += other.grad_norm;
    }
}

/// The PPO step for one [`Layout`]; holds only the gradient buffer between steps.
pub struct FusedPpo {
    layout: Layout,
    observation_dim: usize,
    action_dim: usize,
    grad: Vec<f32>,
}

impl FusedPpo {
    pub fn new(layout: Layout, observation_dim: usize, action_dim: usize) -> FusedPpo {
        let grad = vec![0.0; layout.len as usize];
        FusedPpo { layout, observation_dim, action_dim, grad }
    }

    /// The gradient of the last step, before clipping.
    pub fn gradient(&self) -> &[f32] {
        &self.grad
    }

    /// Loss and gradient of `batch`, then gradient clipping and one Adam step on `state`.
    pub fn step(
        &mut self,
        state: &mut OptimizerState<'_>,
        batch: &MinibatchRows<'_>,
        c: &LossCoefficients,
        s: &StepSettings,
    ) -> StepFigures {
        let mut figures = self.loss_and_gradient(state.params, batch, c);
        let norm = self.grad.iter().map(|&g| f64::from(g) * f64::from(g)).sum::<f64>().sqrt();
        figures.grad_norm = norm;
        let scale = (s.max_grad_norm / (norm + 1e-6)).min(1.0) as f32;
        adam_step(state, &self.grad, scale, &s.adam);
        figures
    }

    /// The loss of `batch` at `params`, leaving `∂L/∂params` in the gradient buffer. The policy
    /// and the value net are independent, so their halves run side by side on [`update_pool`].
    pub fn loss_and_gradient(
        &mut self,
        params: &[f32],
        batch: &MinibatchRows<'_>,
        c: &LossCoefficients,
    ) -> StepFigures {
        let (od, ad) = (self.observation_dim, self.action_dim);
        let rows = batch.observations.len() / od;
        assert_eq!(batch.observations.len(), rows * od, "observations are not whole rows");
        assert_eq!(batch.actions.len(), rows * ad, "actions do not match the observations' rows");
        let layout = &self.layout;
        // The flat layout is policy layers, value layers, log-std: three disjoint gradient parts.
        let (policy_grad, rest) = self.grad.split_at_mut(layout.value[0].offset as usize);
        let (value_grad, log_std_grad) = rest.split_at_mut((layout.log_std_offset - layout.value[0].offset) as usize);
        let (policy, value_loss) = update_pool().install(|| {
            rayon::join(
                || policy_term(layout, params, batch, c, policy_grad, log_std_grad, rows, ad),
                || value_term(layout, params, batch, c, value_grad, rows),
            )
        });
        StepFigures { value_loss, ..policy }
    }
}

/// Two threads for the policy and value halves of a minibatch step (one, on a single core).
fn update_pool() -> &'static rayon::ThreadPool {
    static POOL: std::sync::OnceLock<rayon::ThreadPool> = std::sync::OnceLock::new();
    POOL.get_or_init(|| {
        let threads = std::thread::available_parallelism().map_or(1, |n| n.get().min(2));
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("fused-update-{i}"))
            .build()
            .expect("building the update thread pool")
    })
}

/// The clipped surrogate and the entropy bonus: their figures, and their gradient in the policy
/// layers (`grad`, from the first policy slot on) and the log-std (`log_std_grad`).
#[allow(clippy::too_many_arguments)]
fn policy_term(
    layout: &Layout,
    params: &[f32],
    batch: &MinibatchRows<'_>,
    c: &LossCoefficients,
    grad: &mut [f32],
    log_std_grad: &mut [f32],
    rows: usize,
    ad: usize,
) -> StepFigures {
    let n = rows as f32;
    let log_std = &params[layout.log_std_offset as usize..][..ad];
    let std: Vec<f32> = log_std.iter().map(|l| l.exp()).collect();
    let policy = forward(&layout.policy, params, batch.observations, rows);
    let (mean, a) = (policy.output(), batch.actions);
    let mut z = vec![0.0f32; rows * ad];
    let mut log_ratio = vec![0.0f32; rows];
    for r in 0..rows {
        let mut log_prob = -0.5 * (LOG_2PI as f32) * ad as f32;
        for d in 0..ad {
            let zi = (a[r * ad + d] - mean[r * ad + d]) / std[d];
            z[r * ad + d] = zi;
            log_prob += -0.5 * zi * zi - log_std[d];
        }
        log_ratio[r] = log_prob - batch.old_log_probs[r];
    }
    let ratio: Vec<f32> = log_ratio.iter().map(|l| l.exp()).collect();
    let advantages = normalized(batch.advantages, c.normalize_advantages);
    let (low, high) = ((1.0 - c.clip_coef) as f32, (1.0 + c.clip_coef) as f32);
    let mut policy_loss = 0.0f64;
    let mut d_mean = vec![0.0f32; rows * ad];
    let mut d_log_std: Vec<f32> = vec![-(c.entropy_coef as f32); ad];
    for r in 0..rows {
        let unclipped = -advantages[r] * ratio[r];
        let clipped = -advantages[r] * ratio[r].clamp(low, high);
        policy_loss += f64::from(unclipped.max(clipped));
        // Where the unclipped term is the max its gradient flows; elsewhere the term is flat.
        if unclipped >= clipped {
            let d_log_prob = -advantages[r] / n * ratio[r];
            for d in 0..ad {
                let zi = z[r * ad + d];
                d_mean[r * ad + d] = d_log_prob * zi / std[d];
                d_log_std[d] += d_log_prob * (zi * zi - 1.0);
            }
        }
    }
    backward(&layout.policy, params, grad, &policy, d_mean, &[], false);
    log_std_grad[..ad].copy_from_slice(&d_log_std);

    let entropy: f64 = log_std.iter().map(|&l| f64::from(l) + 0.5 * (1.0 + LOG_2PI)).sum();
    let approx_kl = ratio.iter().zip(&log_ratio).map(|(&q, &l)| f64::from((q - 1.0) - l)).sum::<f64>() / rows as f64;
    let clipped = ratio.iter().filter(|&&q| (q - 1.0).abs() > c.clip_coef as f32).count();
    StepFigures {
        policy_loss: policy_loss / rows as f64,
        value_loss: 0.0,
        entropy,
        approx_kl,
        clip_fraction: clipped as f64 / rows as f64,
        grad_norm: 0.0,
    }
}

/// The (clipped) value loss, with its gradient in the value layers (`grad`, from the first
/// value slot on).
fn value_term(
    layout: &Layout,
    params: &[f32],
    batch: &MinibatchRows<'_>,
    c: &LossCoefficients,
    grad: &mut [f32],
    rows: usize,
) -> f64 {
    let n = rows as f32;
    let value = forward(&layout.value, params, batch.observations, rows);
    let v = value.output();
    let value_coef = c.value_coef as f32;
    let mut value_loss = 0.0f64;
    let mut d_value = vec![0.0f32; rows];
    for r in 0..rows {
        let error = v[r] - batch.returns[r];
        if c.clip_value_loss {
            let change = v[r] - batch.old_values[r];
            let clipped_error =
                batch.old_values[r] + change.clamp(-c.clip_coef as f32, c.clip_coef as f32) - batch.returns[r];
            let (plain, capped) = (error * error, clipped_error * clipped_error);
            value_loss += 0.5 * f64::from(plain.max(capped));
            let inside = if change.abs() < c.clip_coef as f32 { 1.0 } else { 0.0 };
            d_value[r] = if plain >= capped { error } else { clipped_error * inside } * value_coef / n;
        } else {
            value_loss += 0.5 * f64::from(error * error);
            d_value[r] = error * value_coef / n;
        }
    }
    backward(&layout.value, params, grad, &value, d_value, &[], false);
    value_loss / rows as f64
}

/// `(x − mean)/(std + 1e-8)` with the unbiased std, as the libtorch path; or `x` itself.
fn normalized(x: &[f32], normalize: bool) -> Vec<f32> {
    if !normalize {
        return x.to_vec();
    }
    let n = x.len() as f64;
    let mean = x.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
    let var = x.iter().map(|&v| (f64::from(v) - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    let denominator = var.sqrt() + 1e-8;
    x.iter().map(|&v| ((f64::from(v) - mean) / denominator) as f32).collect()
}

/// A minibatch's tensors as host rows, in [`MinibatchRows`] order.
pub fn host_rows(batch: &Minibatch) -> [Vec<f32>; 6] {
    let Minibatch { observations, actions, old_log_probs, advantages, returns, old_values } = batch;
    [observations, actions, old_log_probs, advantages, returns, old_values].map(to_vec_f32)
}

/// The minibatch steps of [`update`], on host copies of the rollout and of the optimizer state.
struct HostSteps<'a> {
    fused: FusedPpo,
    state: OptimizerState<'a>,
    coefficients: LossCoefficients,
    settings: StepSettings,
    /// observations, actions, old log-probs, advantages, returns, old values: rows of these widths.
    host: [Vec<f32>; 6],
    columns: [usize; 6],
    /// `host` in the epoch's order.
    shuffled: [Vec<f32>; 6],
    sums: StepFigures,
}

impl MinibatchSteps for HostSteps<'_> {
    fn shuffled(&mut self, order: &[usize]) {
        for ((into, from), &width) in self.shuffled.iter_mut().zip(&self.host).zip(&self.columns) {
            into.clear();
            into.extend(order.iter().flat_map(|&row| &from[row * width..(row + 1) * width]));
        }
    }

    fn step(&mut self, rows: Range<usize>) {
        let [observations, actions, old_log_probs, advantages, returns, old_values] =
            std::array::from_fn(|i| &self.shuffled[i][rows.start * self.columns[i]..rows.end * self.columns[i]]);
        let batch = MinibatchRows { observations, actions, old_log_probs, advantages, returns, old_values };
        self.sums += self.fused.step(&mut self.state, &batch, &self.coefficients, &self.settings);
    }
}

/// [`crate::ppo::update`] on host buffers: the same minibatches in the same order, and the
/// parameters and Adam's moments copied back at the end.
pub fn update(
    net: &mut ActorCritic,
    adam: &mut Adam,
    rng: &mut ChaCha8Rng,
    all: &Minibatch,
    config: &PpoConfig,
    learning_rate: f64,
) -> UpdateStats {
    let (od, ad) = (net.arch.observation_dim, net.arch.action_dim);
    let host = host_rows(all);
    let batch = host[2].len();
    let settings = StepSettings {
        max_grad_norm: config.max_grad_norm,
        adam: AdamSettings { learning_rate, beta1: adam.beta1, beta2: adam.beta2, epsilon: adam.epsilon },
    };
    let (mut params, mut first_moment, mut second_moment) =
        (to_vec_f32(&net.params), to_vec_f32(&adam.first_moment), to_vec_f32(&adam.second_moment));
    let mut steps = HostSteps {
        fused: FusedPpo::new(net.layout.clone(), od, ad),
        state: OptimizerState {
            params: &mut params,
            first_moment: &mut first_moment,
            second_moment: &mut second_moment,
            steps: &mut adam.steps,
        },
        coefficients: config.loss_coefficients(),
        settings,
        host,
        columns: [od, ad, 1, 1, 1, 1],
        shuffled: Default::default(),
        sums: StepFigures::default(),
    };
    let minibatches = minibatch_epochs(&mut steps, batch, config.minibatch_size, config.epochs, rng);
    let sums = steps.sums;
    let device = net.params.device();
    let back = |values: &[f32], into: &mut Tensor| {
        tch::no_grad(|| into.copy_(&Tensor::from_slice(values).to_device(device)));
    };
    back(&params, &mut net.params);
    back(&first_moment, &mut adam.first_moment);
    back(&second_moment, &mut adam.second_moment);
    let mean = |sum: f64| sum / minibatches as f64;
    UpdateStats {
        policy_loss: mean(sums.policy_loss),
        value_loss: mean(sums.value_loss),
        entropy: mean(sums.entropy),
        approx_kl: mean(sums.approx_kl),
        clip_fraction: mean(sums.clip_fraction),
        grad_norm: mean(sums.grad_norm),
        explained_variance: explained_variance(&all.returns, &all.old_values),
        learning_rate,
        step_fraction: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::adam::{clip_grad_norm, Adam};
    use crate::inference::to_vec_f32;
    use crate::ppo_loss::{clipping_case as case, loss_and_gradient};

    fn rows(h: &[Vec<f32>; 6]) -> MinibatchRows<'_> {
        MinibatchRows {
            observations: &h[0],
            actions: &h[1],
            old_log_probs: &h[2],
            advantages: &h[3],
            returns: &h[4],
            old_values: &h[5],
        }
    }

    fn coefficients(clip_value_loss: bool, normalize_advantages: bool) -> LossCoefficients {
        LossCoefficients { clip_coef: 0.2, clip_value_loss, entropy_coef: 0.01, value_coef: 0.5, normalize_advantages }
    }

    #[test]
    fn the_loss_and_gradient_match_the_libtorch_path() {
        for (seed, clip_value_loss, normalize) in [(3, true, true), (4, false, false)] {
            let (mut net, batch) = case(seed);
            let c = coefficients(clip_value_loss, normalize);
            let terms = loss_and_gradient(&mut net, &batch, &c);
            let expected = to_vec_f32(&net.grad);
            let mut fused = FusedPpo::new(net.layout.clone(), 6, 3);
            let data = host_rows(&batch);
            let figures = fused.loss_and_gradient(&net.params_to_vec(), &rows(&data), &c);

            let scale = expected.iter().fold(0.0f32, |m, g| m.max(g.abs()));
            let difference = expected.iter().zip(fused.gradient()).fold(0.0f32, |m, (e, g)| m.max((e - g).abs()));
            assert!(
                difference < 1e-5 * scale.max(1.0),
                "seed {seed}: the gradient differs by {difference} (max {scale})"
            );
            for (name, ours, theirs) in [
                ("policy loss", figures.policy_loss, terms.policy_loss.double_value(&[])),
                ("value loss", figures.value_loss, terms.value_loss.double_value(&[])),
                ("entropy", figures.entropy, terms.entropy.double_value(&[])),
                ("approx kl", figures.approx_kl, terms.approx_kl.double_value(&[])),
                ("clip fraction", figures.clip_fraction, terms.clip_fraction.double_value(&[])),
            ] {
                assert!((ours - theirs).abs() < 1e-5 * theirs.abs().max(1.0), "seed {seed}: {name} {ours} vs {theirs}");
            }
            assert!(figures.clip_fraction > 0.2, "the clipped branch should be taken ({})", figures.clip_fraction);
        }
    }

    #[test]
    fn a_step_clips_and_moves_like_the_libtorch_adam() {
        let (mut net, batch) = case(5);
        let c = coefficients(true, true);
        let (max_grad_norm, learning_rate) = (0.5, 3e-4);
        let mut adam = Adam::new(&net.params, 1e-5);
        let data = host_rows(&batch);
        let mut fused = FusedPpo::new(net.layout.clone(), 6, 3);
        let (mut params, mut m, mut v, mut steps) =
            (net.params_to_vec(), vec![0.0; net.layout.len as usize], vec![0.0; net.layout.len as usize], 0);
        let settings = StepSettings {
            max_grad_norm,
            adam: AdamSettings { learning_rate, beta1: adam.beta1, beta2: adam.beta2, epsilon: adam.epsilon },
        };
        for _ in 0..3 {
            let _ = loss_and_gradient(&mut net, &batch, &c);
            let norm = clip_grad_norm(&mut net.grad, max_grad_norm).double_value(&[]);
            adam.step(&mut net.params, &net.grad, learning_rate);
            let mut state =
                OptimizerState { params: &mut params, first_moment: &mut m, second_moment: &mut v, steps: &mut steps };
            let figures = fused.step(&mut state, &rows(&data), &c, &settings);
            assert!(
                norm > max_grad_norm && (figures.grad_norm - norm).abs() < 1e-5 * norm,
                "norm {} vs {norm}",
                figures.grad_norm
            );
        }
        assert_eq!((steps, adam.steps), (3, 3));
        let expected = net.params_to_vec();
        let moved = expected.iter().zip(&case(5).0.params_to_vec()).fold(0.0f32, |d, (a, b)| d.max((a - b).abs()));
        let difference = expected.iter().zip(&params).fold(0.0f32, |d, (a, b)| d.max((a - b).abs()));
        assert!(difference < 1e-3 * moved, "the parameters differ by {difference}, having moved by up to {moved}");
        let moments = to_vec_f32(&adam.first_moment).iter().zip(&m).fold(0.0f32, |d, (a, b)| d.max((a - b).abs()));
        assert!(moments < 1e-6, "the first moments differ by {moments}");
    }
}
