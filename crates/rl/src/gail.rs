//! Weighted GAIL (Wang et al., ICML 2021, "Learning to Weight Imperfect Demonstrations").
//!
//! ```text
//! Eq. 3   max_D  E_agent[log D(s,a)] + E_demo[w(s,a)·log(1 − D(s,a))]      D high on agent pairs
//! reward  r(s,a) = −log D(s,a) = softplus(−logit)                            ≥ 0
//! Eq. 19  w(s,a) = [(1/D − 1)·π_θ(a|s)]^(1/(β+1))
//!         log w  = (log π_θ(a|s) − logit D(s,a)) / (β+1)                     since 1/D − 1 = e^(−logit)
//! GP      D minimizes −(Eq. 3) + λ·E[(‖∇ logit D(x̂)‖ − 1)²], x̂ between agent and demo pairs
//!         (DAC's penalty, not the paper's; λ = 0 turns it off)
//! ```
//!
//! The weights start at 1 (warm-up), are re-estimated for every demonstrated pair on a schedule
//! counted in env steps, and are frozen after a limit (the paper's early stop: D stops
//! approximating D* as the policy catches up). The same machinery runs the baselines: GAIL
//! (w = 1), the paper's ablation w = 1/D, and 2IWIL-style confidence weights. A checkpoint
//! holds the discriminator and the weights through [`state`].

use std::path::Path;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor};

use crate::adam::Adam;
use crate::checkpoint::CheckpointError;
use crate::inference::to_vec_f32;
use crate::nets::{init_orthogonal, mlp_output, mlp_slots, ActorCritic, LayerSlot};
use crate::normalize::ObservationNormalizer;

pub mod host;
mod state;
use crate::host_mlp::{AdamSettings, OptimizerState};
use crate::learner::OnPolicyLearner;
use crate::reward::RewardSource;
use crate::rollout::Rollout;

/// How demonstration pairs are weighted in the discriminator's demonstration term.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Weighting {
    /// Plain GAIL: w = 1 throughout.
    Unit,
    /// WGAIL, Eq. 19, with its β (the reference code's default is 1).
    Wgail { beta: f64 },
    /// The paper's ablation: w = 1/D, without the policy term.
    InverseDiscriminator,
    /// w = confidence / mean confidence, from every demonstration's given confidence (fixed).
    #[serde(alias = "confidence")]
    GivenConfidence,
    /// 2IWIL: the given confidence of a labelled fraction of the pairs, a classifier's for the
    /// rest ([`crate::two_iwil`]), then w = c / mean(c) (fixed).
    TwoIwil { labelled_fraction: f64, iterations: u64 },
}

/// Which pairs share an estimated weight.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WeightPooling {
    /// Each pair its own, as the paper estimates them.
    #[default]
    Pair,
    /// Each pair its demonstration's mean log-weight: one weight per demonstration, which the
    /// operators' own action noise in log π(a|s) does not scatter (a remedy beyond the paper).
    Demonstration,
}

/// How an estimation's log-weights become the weights.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WeightEstimation {
    /// Rescale the weights to mean 1 (the reference code does not).
    pub normalize: bool,
    /// Whether the log-weights are pooled over each demonstration.
    pub pooling: WeightPooling,
    /// Weights from the mean of every estimation's log-weights so far, not the latest alone
    /// (a remedy beyond the paper).
    pub average_estimates: bool,
    /// WGAIL's first estimate is w = 1/D, without the policy term, and Eq. 19 takes over from
    /// the second (a remedy beyond the paper: at the warm-up's end D alone ranks the operators).
    pub first_from_discriminator: bool,
}

impl WeightEstimation {
    /// Per pair, from the latest estimate, normalized or not.
    pub fn per_pair(normalize: bool) -> Self {
        WeightEstimation {
            normalize,
            pooling: WeightPooling::Pair,
            average_estimates: false,
            first_from_discriminator: false,
        }
    }
}

/// Replaces each pair's log-weight by the mean over its demonstration's pairs.
pub fn pooled_by_demonstration(log_weights: &[f64], demo_of_pair: &[u32]) -> Vec<f64> {
    let demos = demo_of_pair.iter().map(|&d| d as usize + 1).max().unwrap_or(0);
    let (mut sums, mut counts) = (vec![0.0; demos], vec![0usize; demos]);
    for (&log_w, &demo) in log_weights.iter().zip(demo_of_pair) {
        sums[demo as usize] += log_w;
        counts[demo as usize] += 1;
    }
    demo_of_pair.iter().map(|&d| sums[d as usize] / counts[d as usize] as f64).collect()
}

/// Adds the `count`-th estimate to `sum` and returns the mean of the `count` estimates.
pub fn running_mean(sum: &mut Vec<f64>, estimate: &[f64], count: u64) -> Vec<f64> {
    sum.resize(estimate.len(), 0.0);
    sum.iter_mut()
        .zip(estimate)
        .map(|(s, e)| {
            *s += e;
            *s / count as f64
        })
        .collect()
}

/// When the weights are re-estimated, in env steps.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WeightSchedule {
    /// Weights stay 1 until here.
    pub warmup_steps: u64,
    /// Then every this many steps…
    pub interval_steps: u64,
    /// …until here, after which they are frozen.
    pub stop_steps: u64,
}

impl WeightSchedule {
    /// The reference code's schedule: every 50 epochs of 5,000 steps until epoch 400.
    pub const REFERENCE: WeightSchedule =
        WeightSchedule { warmup_steps: 250_000, interval_steps: 250_000, stop_steps: 2_000_000 };

    /// Whether a re-estimation falls in the env-step span `(before, after]`.
    pub fn due(&self, before: u64, after: u64) -> bool {
        if after < self.warmup_steps || before >= self.stop_steps {
            return false;
        }
        let every = self.interval_steps.max(1);
        // Re-estimations happen at warmup, warmup + every, … ≤ stop.
        let index =
            |steps: u64| (steps.min(self.stop_steps) as i128 - self.warmup_steps as i128).div_euclid(every as i128);
        index(after) > index(before)
    }
}

/// Demonstrated (s, a) pairs with the demonstration each belongs to.
#[derive(Debug, Clone, PartialEq)]
pub struct Demonstrations {
    pub observation_dim: usize,
    pub action_dim: usize,
    /// Raw observations, row-major.
    pub observations: Vec<f32>,
    /// Actions as applied (clipped to the bounds), row-major.
    pub actions: Vec<f32>,
    /// For each pair, the index of its demonstration in `demos`.
    pub demo_of_pair: Vec<u32>,
    pub demos: Vec<DemoInfo>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DemoInfo {
    pub demo_id: String,
    pub operator_name: String,
    pub confidence: Option<f64>,
}

impl Demonstrations {
    pub fn len(&self) -> usize {
        self.demo_of_pair.len()
    }

    pub fn is_empty(&self) -> bool {
        self.demo_of_pair.is_empty()
    }

    pub fn observation_tensor(&self, device: Device) -> Tensor {
        Tensor::from_slice(&self.observations).view([-1, self.observation_dim as i64]).to_device(device)
    }

    pub fn action_tensor(&self, device: Device) -> Tensor {
        Tensor::from_slice(&self.actions).view([-1, self.action_dim as i64]).to_device(device)
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DiscriminatorConfig {
    pub hidden: Vec<usize>,
    pub learning_rate: f64,
    /// Discriminator steps per rollout, before the rollout's rewards are computed.
    pub updates_per_round: usize,
    /// Agent and demonstration pairs per discriminator step.
    pub batch_size: usize,
    /// λ of a gradient penalty `λ·E[(‖∇ logit D(x̂)‖ − 1)²]` at points x̂ between agent and
    /// demonstration pairs (WGAN-GP, as Kostrikov et al.'s DAC applies it to GAIL), in D's
    /// scaled input space. It keeps D from saturating, so −log D does not vanish on agent
    /// pairs. 0 is the paper's plain D, and the value of a config that leaves it out.
    #[serde(default)]
    pub gradient_penalty: f64,
    /// On the CPU, run D's steps and its reward without libtorch ([`host`]): the same
    /// arithmetic, rounded differently, several times faster. A config that leaves it out
    /// gets libtorch, as configs did before it.
    #[serde(default)]
    pub fused_cpu_update: bool,
}

impl Default for DiscriminatorConfig {
    /// The reference code's 2×100 tanh MLP and Adam at 1e-3; the imitation library's 4 steps
    /// of 1,024-pair batches per round; DAC's gradient penalty of λ = 10; the update off libtorch.
    fn default() -> Self {
        DiscriminatorConfig {
            hidden: vec![100, 100],
            learning_rate: 1e-3,
            updates_per_round: 4,
            batch_size: 1024,
            gradient_penalty: 10.0,
            fused_cpu_update: true,
        }
    }
}

/// Eq. 19 in log space: `log w = (log π(a|s) − logit D(s,a)) / (β + 1)`.
pub fn wgail_log_weights(log_pi: &Tensor, logits: &Tensor, beta: f64) -> Tensor {
    (log_pi - logits) / (beta + 1.0)
}

/// Weights beyond e^±60 would overflow f32 arithmetic downstream; no sensible run gets near.
pub const LOG_WEIGHT_LIMIT: f64 = 60.0;

/// Weights from log-weights clamped to ±[`LOG_WEIGHT_LIMIT`]; with `mean_one`, rescaled to mean 1
/// through log-sum-exp, so no intermediate overflows.
pub fn weights_from_logs(log_weights: &[f64], mean_one: bool) -> Vec<f64> {
    let clamped: Vec<f64> = log_weights.iter().map(|l| l.clamp(-LOG_WEIGHT_LIMIT, LOG_WEIGHT_LIMIT)).collect();
    let log_mean = if mean_one {
        let max = clamped.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        max + (clamped.iter().map(|l| (l - max).exp()).sum::<f64>() / clamped.len() as f64).ln()
    } else {
        0.0
    };
    clamped.iter().map(|l| (l - log_mean).exp()).collect()
}

/// The policy's reward, −log D = softplus(−logit), computed without overflow at any logit.
pub fn gail_reward(logits: &Tensor) -> Tensor {
    (-logits).softplus()
}

/// The negated Eq. 3 objective, which the discriminator minimizes:
/// `−mean_agent log D − mean_demo w·log(1 − D)`, with `log D = logsigmoid(logit)` and
/// `log(1 − D) = logsigmoid(−logit)`. The weight multiplies only the demonstration term.
pub fn weighted_discriminator_loss(agent_logits: &Tensor, demo_logits: &Tensor, demo_weights: &Tensor) -> Tensor {
    let agent_term = agent_logits.log_sigmoid().mean(Kind::Float);
    let demo_term = (demo_weights * (-demo_logits).log_sigmoid()).mean(Kind::Float);
    -(agent_term + demo_term)
}

/// D_ψ(s, a) as a logit: a tanh MLP on `(s, a)` scaled by the demonstrations' statistics, which
/// unlike the policy's running statistics stay fixed, so D's input does not drift.
pub struct Discriminator {
    slots: Vec<LayerSlot>,
    /// Every parameter, tracked by autograd (D's updates are few, so autograd's cost is small).
    pub params: Tensor,
    pub adam: Adam,
    input_mean: Tensor,
    input_inv_std: Tensor,
    observation_dim: usize,
    config: DiscriminatorConfig,
}

/// One discriminator round's figures.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DiscriminatorStats {
    /// The Eq. 3 loss, without the gradient penalty.
    pub loss: f64,
    /// The gradient penalty's term, λ included (0 when it is off).
    pub gradient_penalty: f64,
    /// Fraction of agent pairs with D > ½ and of demonstration pairs with D < ½.
    pub agent_accuracy: f64,
    pub demo_accuracy: f64,
    pub mean_reward: f64,
}

impl Discriminator {
    pub fn new(
        demos: &Demonstrations,
        config: DiscriminatorConfig,
        device: Device,
        rng: &mut ChaCha8Rng,
    ) -> Discriminator {
        let inputs = demos.observation_dim + demos.action_dim;
        let mut offset = 0;
        let slots = mlp_slots(inputs, &config.hidden, 1, &mut offset);
        let params = Tensor::zeros([offset], (Kind::Float, device));
        init_orthogonal(&slots, &params, 1.0, rng);
        let params = params.set_requires_grad(true);
        let adam = Adam::new(&params, 1e-8);
        let pairs = Tensor::cat(&[demos.observation_tensor(Device::Cpu), demos.action_tensor(Device::Cpu)], 1);
        let input_mean = pairs.mean_dim(0, false, Kind::Float).to_device(device);
        let input_inv_std = (pairs.std_dim(0, false, false) + 1e-6).reciprocal().to_device(device);
        let observation_dim = demos.observation_dim;
        Discriminator { slots, params, adam, input_mean, input_inv_std, observation_dim, config }
    }

    pub fn config(&self) -> &DiscriminatorConfig {
        &self.config
    }

    /// Whether steps and rewards run on [`host`] buffers rather than libtorch.
    fn on_host(&self) -> bool {
        self.config.fused_cpu_update && self.params.device() == Device::Cpu
    }

    /// `(s, a)` rows scaled as [`Self::scaled`] scales them, on the host.
    fn scaled_rows(&self, observations: &[f32], actions: &[f32], rows: impl Iterator<Item = usize>) -> Vec<f32> {
        let (mean, inv_std) = (to_vec_f32(&self.input_mean), to_vec_f32(&self.input_inv_std));
        let (od, ad) = (self.observation_dim, mean.len() - self.observation_dim);
        let mut out = Vec::with_capacity(mean.len() * rows.size_hint().0);
        for row in rows {
            let pair = observations[row * od..(row + 1) * od].iter().chain(&actions[row * ad..(row + 1) * ad]);
            out.extend(pair.zip(mean.iter().zip(&inv_std)).map(|(x, (m, s))| (x - m) * s));
        }
        out
    }

    /// Steps on host copies of the parameters and Adam's moments, which are then copied back.
    fn host_steps(&mut self, steps: &[host::StepRows<'_>]) -> Vec<host::StepValues> {
        let (mut params, mut first_moment, mut second_moment) =
            (to_vec_f32(&self.params), to_vec_f32(&self.adam.first_moment), to_vec_f32(&self.adam.second_moment));
        let mut grad = vec![0.0f32; params.len()];
        let mut state = OptimizerState {
            params: &mut params,
            first_moment: &mut first_moment,
            second_moment: &mut second_moment,
            steps: &mut self.adam.steps,
        };
        let adam = AdamSettings {
            learning_rate: self.config.learning_rate,
            beta1: self.adam.beta1,
            beta2: self.adam.beta2,
            epsilon: self.adam.epsilon,
        };
        let lambda = self.config.gradient_penalty as f32;
        let figures =
            steps.iter().map(|rows| host::step(&self.slots, &mut state, &mut grad, rows, lambda, &adam)).collect();
        let back = |values: &[f32], into: &mut Tensor| {
            tch::no_grad(|| into.copy_(&Tensor::from_slice(values)));
        };
        back(&params, &mut self.params);
        back(&first_moment, &mut self.adam.first_moment);
        back(&second_moment, &mut self.adam.second_moment);
        figures
    }

    /// Logits `[batch]` for raw observations `[batch, obs]` and actions `[batch, act]`.
    pub fn logits(&self, observations: &Tensor, actions: &Tensor) -> Tensor {
        self.logits_of_scaled(&self.scaled(observations, actions))
    }

    /// D's input: `(s, a)` scaled by the demonstrations' mean and standard deviation.
    fn scaled(&self, observations: &Tensor, actions: &Tensor) -> Tensor {
        (Tensor::cat(&[observations, actions], 1) - &self.input_mean) * &self.input_inv_std
    }

    fn logits_of_scaled(&self, input: &Tensor) -> Tensor {
        mlp_output(&self.slots, &self.params, input).squeeze_dim(-1)
    }

    /// `λ·mean((‖∇ logit(x̂)‖ − 1)²)` at `x̂ = ε·demo + (1 − ε)·agent`, row by row, for scaled
    /// inputs `[n, d]` and mixing fractions `ε` `[n, 1]`; differentiable in D's parameters.
    pub fn gradient_penalty(&self, agent: &Tensor, demo: &Tensor, mix: &Tensor) -> Tensor {
        let rest = mix.ones_like() - mix;
        let between = (mix * demo + rest * agent).detach().set_requires_grad(true);
        let logits = self.logits_of_scaled(&between);
        let gradient = Tensor::run_backward(&[logits.sum(Kind::Float)], &[&between], true, true).remove(0);
        let norm = (gradient.square().sum_dim_intlist(-1, false, Kind::Float) + 1e-12).sqrt();
        (norm - 1.0).square().mean(Kind::Float) * self.config.gradient_penalty
    }

    /// One Adam step on Eq. 3 for the given pairs, plus the gradient penalty when `mix` (one
    /// mixing fraction in [0, 1] per row of the smaller batch) is given and λ > 0.
    pub fn step(
        &mut self,
        agent: (&Tensor, &Tensor),
        demo: (&Tensor, &Tensor),
        demo_weights: &Tensor,
        mix: Option<&Tensor>,
    ) -> StepFigures {
        let (agent_input, demo_input) = (self.scaled(agent.0, agent.1), self.scaled(demo.0, demo.1));
        let agent_logits = self.logits_of_scaled(&agent_input);
        let demo_logits = self.logits_of_scaled(&demo_input);
        let loss = weighted_discriminator_loss(&agent_logits, &demo_logits, demo_weights);
        let penalty = match mix {
            Some(mix) if self.config.gradient_penalty > 0.0 => {
                let rows = mix.size()[0];
                self.gradient_penalty(&agent_input.narrow(0, 0, rows), &demo_input.narrow(0, 0, rows), mix)
            }
            _ => Tensor::zeros([], (Kind::Float, loss.device())),
        };
        self.params.zero_grad();
        (&loss + &penalty).backward();
        let grad = self.params.grad();
        self.adam.step(&mut self.params, &grad, self.config.learning_rate);
        let accuracy = |logits: &Tensor, agent: bool| {
            let hits = if agent { logits.gt(0.0) } else { logits.lt(0.0) };
            hits.to_kind(Kind::Float).mean(Kind::Float).detach()
        };
        StepFigures {
            loss: loss.detach(),
            gradient_penalty: penalty.detach(),
            agent_accuracy: accuracy(&agent_logits, true),
            demo_accuracy: accuracy(&demo_logits, false),
        }
    }
}

/// What one discriminator step reports, as scalar tensors (read once per round).
pub struct StepFigures {
    pub loss: Tensor,
    pub gradient_penalty: Tensor,
    pub agent_accuracy: Tensor,
    pub demo_accuracy: Tensor,
}

/// Each demonstration's weight summary: (mean, min, max) over its pairs.
pub fn per_demo_summary(demos: &Demonstrations, weights: &[f64]) -> Vec<(f64, f64, f64)> {
    let mut sums = vec![(0.0, f64::INFINITY, f64::NEG_INFINITY, 0usize); demos.demos.len()];
    for (&demo, &w) in demos.demo_of_pair.iter().zip(weights) {
        let entry = &mut sums[demo as usize];
        entry.0 += w;
        entry.1 = entry.1.min(w);
        entry.2 = entry.2.max(w);
        entry.3 += 1;
    }
    sums.into_iter()
        .map(|(sum, min, max, n)| if n == 0 { (f64::NAN, f64::NAN, f64::NAN) } else { (sum / n as f64, min, max) })
        .collect()
}

/// GAIL as a PPO reward source: each rollout first trains D (Eq. 3 with the current weights),
/// then gets −log D as its reward. Holds the weights and re-estimates them on the schedule.
pub struct WeightedGail {
    pub discriminator: Discriminator,
    pub demos: Demonstrations,
    pub weighting: Weighting,
    pub schedule: WeightSchedule,
    pub estimation: WeightEstimation,
    /// The sum of the estimations' log-weights, for `estimation.average_estimates`.
    log_weight_sum: Vec<f64>,
    /// One weight per demonstrated pair.
    pub weights: Vec<f64>,
    /// How many times the weights were re-estimated.
    pub estimations: u64,
    pub last_stats: DiscriminatorStats,
    pub rng: ChaCha8Rng,
    device: Device,
    demo_observations: Tensor,
    demo_actions: Tensor,
}

impl WeightedGail {
    /// A fresh run's: the fixed weightings' weights are computed here (2IWIL trains its
    /// classifier), the others start at 1.
    pub fn new(
        demos: Demonstrations,
        weighting: Weighting,
        schedule: WeightSchedule,
        estimation: WeightEstimation,
        config: DiscriminatorConfig,
        seed: u64,
        device: Device,
    ) -> WeightedGail {
        let mut gail = WeightedGail::unweighted(demos, weighting, schedule, estimation, config, seed, device);
        let confidence = match weighting {
            Weighting::GivenConfidence => Some(gail.given_confidences()),
            Weighting::TwoIwil { labelled_fraction, iterations } => {
                let config = crate::two_iwil::TwoIwilConfig { labelled_fraction, iterations };
                Some(crate::two_iwil::confidences(&gail.demos, config, &mut gail.rng))
            }
            _ => None,
        };
        if let Some(confidence) = confidence {
            let mean = confidence.iter().sum::<f64>() / confidence.len().max(1) as f64;
            gail.weights = confidence.iter().map(|c| if mean > 0.0 { c / mean } else { 1.0 }).collect();
        }
        gail
    }

    /// Every weight at 1, whatever the weighting: for a resumed run, whose checkpoint holds the
    /// weights ([`WeightedGail::load_state`]), so 2IWIL's classifier is not trained again.
    pub fn unweighted(
        demos: Demonstrations,
        weighting: Weighting,
        schedule: WeightSchedule,
        estimation: WeightEstimation,
        config: DiscriminatorConfig,
        seed: u64,
        device: Device,
    ) -> WeightedGail {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6a11);
        let discriminator = Discriminator::new(&demos, config, device, &mut rng);
        WeightedGail {
            demo_observations: demos.observation_tensor(device),
            demo_actions: demos.action_tensor(device),
            weights: vec![1.0; demos.len()],
            discriminator,
            demos,
            weighting,
            schedule,
            estimation,
            log_weight_sum: Vec::new(),
            estimations: 0,
            last_stats: DiscriminatorStats::default(),
            rng,
            device,
        }
    }

    /// Each pair's demonstration's confidence (1 where the bag gives none).
    fn given_confidences(&self) -> Vec<f64> {
        self.demos.demo_of_pair.iter().map(|&d| self.demos.demos[d as usize].confidence.unwrap_or(1.0)).collect()
    }

    /// D's logit on every demonstrated pair.
    pub fn demo_logits(&self) -> Tensor {
        in_row_blocks(self.demos.len(), |start, rows| {
            let (observations, actions) =
                (self.demo_observations.narrow(0, start, rows), self.demo_actions.narrow(0, start, rows));
            tch::no_grad(|| self.discriminator.logits(&observations, &actions))
        })
    }

    /// log π_θ(a|s) of every demonstrated pair under `policy`.
    pub fn demo_log_probs(&self, policy: &ActorCritic, normalizer: &ObservationNormalizer) -> Tensor {
        let dim = self.demos.observation_dim;
        in_row_blocks(self.demos.len(), |start, rows| {
            let (first, end) = (start as usize * dim, (start + rows) as usize * dim);
            let raw: Vec<f64> = self.demos.observations[first..end].iter().map(|&x| x as f64).collect();
            let obs = Tensor::from_slice(&normalizer.normalize(&raw)).view([rows, dim as i64]).to_device(self.device);
            tch::no_grad(|| policy.log_prob(&obs, &self.demo_actions.narrow(0, start, rows)))
        })
    }

    /// Log-weights of every demonstrated pair under the current D (and policy, for WGAIL),
    /// before [`weights_from_logs`]; `None` for the fixed weightings.
    pub fn log_weights(&self, policy: &ActorCritic, normalizer: &ObservationNormalizer) -> Option<Vec<f64>> {
        let logits = self.demo_logits();
        let log_w = match self.weighting {
            Weighting::Unit | Weighting::GivenConfidence | Weighting::TwoIwil { .. } => return None,
            Weighting::InverseDiscriminator => (-&logits).softplus(),
            Weighting::Wgail { .. } if self.estimation.first_from_discriminator && self.estimations == 0 => {
                (-&logits).softplus()
            }
            Weighting::Wgail { beta } => wgail_log_weights(&self.demo_log_probs(policy, normalizer), &logits, beta),
        };
        Some(to_vec_f32(&log_w).into_iter().map(f64::from).collect())
    }

    /// Re-estimates the weights (Eq. 19 or the ablation); a no-op for fixed weightings.
    pub fn reestimate(&mut self, policy: &ActorCritic, normalizer: &ObservationNormalizer) {
        let Some(mut log_w) = self.log_weights(policy, normalizer) else { return };
        if self.estimation.pooling == WeightPooling::Demonstration {
            log_w = pooled_by_demonstration(&log_w, &self.demos.demo_of_pair);
        }
        self.estimations += 1;
        if self.estimation.average_estimates {
            log_w = running_mean(&mut self.log_weight_sum, &log_w, self.estimations);
        }
        self.weights = weights_from_logs(&log_w, self.estimation.normalize);
    }
}

/// Rows a weight estimation's passes take at once: over a million Ant pairs in one pass, their
/// inputs and activations took more than a gigabyte.
const ESTIMATION_ROWS: i64 = 65_536;

/// `pass(start, rows)` over `len` rows a block at a time, the results joined in order.
fn in_row_blocks(len: usize, pass: impl Fn(i64, i64) -> Tensor) -> Tensor {
    let len = len as i64;
    let blocks: Vec<Tensor> =
        (0..len).step_by(ESTIMATION_ROWS as usize).map(|start| pass(start, ESTIMATION_ROWS.min(len - start))).collect();
    if blocks.is_empty() {
        return Tensor::zeros([0], (Kind::Float, Device::Cpu));
    }
    Tensor::cat(&blocks, 0)
}

/// The pairs of one discriminator step, drawn with replacement: rows of the rollout, rows of the
/// demonstrations, and the gradient penalty's mixing fractions (for the first agent rows).
struct StepDraw {
    agent: Vec<usize>,
    demo: Vec<usize>,
    mix: Option<Vec<f32>>,
}

impl WeightedGail {
    fn draw(&mut self, rollout_len: usize) -> StepDraw {
        let batch = self.discriminator.config.batch_size;
        let agent_rows = batch.min(rollout_len);
        let agent = (0..agent_rows).map(|_| self.rng.random_range(0..rollout_len)).collect();
        let demo = (0..batch).map(|_| self.rng.random_range(0..self.demos.len())).collect();
        let mix = (self.discriminator.config.gradient_penalty > 0.0)
            .then(|| (0..agent_rows).map(|_| self.rng.random::<f32>()).collect());
        StepDraw { agent, demo, mix }
    }

    /// The steps on libtorch, one Adam step per draw.
    fn fit_on_libtorch(&mut self, rollout: &Rollout, draws: &[StepDraw]) -> Vec<host::StepValues> {
        let f = |values: &[f32], columns: usize| {
            Tensor::from_slice(values).view([-1, columns as i64]).to_device(self.device)
        };
        let index = |rows: &[usize]| {
            Tensor::from_slice(&rows.iter().map(|&r| r as i64).collect::<Vec<_>>()).to_device(self.device)
        };
        let agent_obs = f(&rollout.raw_observations, rollout.observation_dim);
        let agent_actions = f(&rollout.applied_actions, rollout.action_dim);
        let weights =
            Tensor::from_slice(&self.weights.iter().map(|&w| w as f32).collect::<Vec<_>>()).to_device(self.device);
        draws
            .iter()
            .map(|draw| {
                let (agent_index, demo_index) = (index(&draw.agent), index(&draw.demo));
                let mix = draw.mix.as_ref().map(|mix| f(mix, 1));
                let agent = (agent_obs.index_select(0, &agent_index), agent_actions.index_select(0, &agent_index));
                let demo = (
                    self.demo_observations.index_select(0, &demo_index),
                    self.demo_actions.index_select(0, &demo_index),
                );
                let step = self.discriminator.step(
                    (&agent.0, &agent.1),
                    (&demo.0, &demo.1),
                    &weights.index_select(0, &demo_index),
                    mix.as_ref(),
                );
                host::StepValues {
                    loss: step.loss.double_value(&[]),
                    gradient_penalty: step.gradient_penalty.double_value(&[]),
                    agent_accuracy: step.agent_accuracy.double_value(&[]),
                    demo_accuracy: step.demo_accuracy.double_value(&[]),
                }
            })
            .collect()
    }

    /// The same steps on host buffers ([`host`]).
    fn fit_on_host(&mut self, rollout: &Rollout, draws: &[StepDraw]) -> Vec<host::StepValues> {
        let d = &self.discriminator;
        let gradient_penalty = d.config.gradient_penalty > 0.0;
        let prepared: Vec<_> = draws
            .iter()
            .map(|draw| {
                let agent =
                    d.scaled_rows(&rollout.raw_observations, &rollout.applied_actions, draw.agent.iter().copied());
                let demo = d.scaled_rows(&self.demos.observations, &self.demos.actions, draw.demo.iter().copied());
                let weights: Vec<f32> = draw.demo.iter().map(|&row| self.weights[row] as f32).collect();
                let width = d.input_mean.size()[0] as usize;
                let between = draw
                    .mix
                    .as_ref()
                    .filter(|_| gradient_penalty)
                    .map(|mix| host::between_rows(&agent, &demo, mix, width));
                (agent, demo, weights, between)
            })
            .collect();
        let rows: Vec<host::StepRows<'_>> = prepared
            .iter()
            .map(|(agent, demo, demo_weights, between)| host::StepRows {
                agent,
                demo,
                demo_weights,
                between: between.as_deref(),
            })
            .collect();
        self.discriminator.host_steps(&rows)
    }
}

impl RewardSource for WeightedGail {
    /// `updates_per_round` steps of D on Eq. 3 with the current weights.
    fn fit(&mut self, rollout: &Rollout) {
        let rounds = self.discriminator.config.updates_per_round;
        let draws: Vec<StepDraw> = (0..rounds).map(|_| self.draw(rollout.len())).collect();
        let figures = if self.discriminator.on_host() {
            self.fit_on_host(rollout, &draws)
        } else {
            self.fit_on_libtorch(rollout, &draws)
        };
        let n = rounds.max(1) as f64;
        let mean = |of: fn(&host::StepValues) -> f64| figures.iter().map(of).sum::<f64>() / n;
        self.last_stats = DiscriminatorStats {
            loss: mean(|f| f.loss),
            gradient_penalty: mean(|f| f.gradient_penalty),
            agent_accuracy: mean(|f| f.agent_accuracy),
            demo_accuracy: mean(|f| f.demo_accuracy),
            mean_reward: self.last_stats.mean_reward,
        };
    }

    /// −log D of every transition, under D as [`Self::fit`] left it.
    fn rewards(&mut self, rollout: &Rollout) -> Vec<f64> {
        let d = &self.discriminator;
        let rewards: Vec<f64> = if d.on_host() {
            let rows = d.scaled_rows(&rollout.raw_observations, &rollout.applied_actions, 0..rollout.len());
            let logits = host::logits(&d.slots, &to_vec_f32(&d.params), &rows);
            logits.iter().map(|&l| f64::from(host::softplus(-l))).collect()
        } else {
            let f = |values: &[f32], columns: usize| {
                Tensor::from_slice(values).view([-1, columns as i64]).to_device(self.device)
            };
            let (obs, actions) = (
                f(&rollout.raw_observations, rollout.observation_dim),
                f(&rollout.applied_actions, rollout.action_dim),
            );
            let rewards = tch::no_grad(|| gail_reward(&d.logits(&obs, &actions)));
            to_vec_f32(&rewards).into_iter().map(f64::from).collect()
        };
        self.last_stats.mean_reward = rewards.iter().sum::<f64>() / rewards.len().max(1) as f64;
        rewards
    }

    fn after_update(&mut self, learner: &OnPolicyLearner, steps_before: u64) {
        if self.schedule.due(steps_before, learner.counters.env_steps) {
            self.reestimate(&learner.net, &learner.observation_normalizer);
        }
    }

    fn save(&self, dir: &Path) -> Result<(), CheckpointError> {
        self.save_state(dir)
    }

    fn metrics(&self) -> serde_json::Map<String, serde_json::Value> {
        let s = &self.last_stats;
        let mut row = serde_json::Map::new();
        row.insert("disc_loss".into(), s.loss.into());
        row.insert("disc_gradient_penalty".into(), s.gradient_penalty.into());
        row.insert("disc_agent_accuracy".into(), s.agent_accuracy.into());
        row.insert("disc_demo_accuracy".into(), s.demo_accuracy.into());
        row.insert("gail_reward".into(), s.mean_reward.into());
        row.insert("weight_estimations".into(), self.estimations.into());
        row
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scalar_tensor(values: &[f32]) -> Tensor {
        Tensor::from_slice(values)
    }

    /// A weight estimation's passes, a block of rows at a time, give what one pass over every
    /// pair gives, to the bit, on one libtorch thread as the trainer runs them (with more, the
    /// threads' shares of an elementwise op, and so which elements take its scalar tail, depend
    /// on the tensor's size).
    #[test]
    fn the_estimation_passes_in_blocks_are_one_pass_over_every_pair() {
        tch::set_num_threads(1);
        let (pairs, obs_dim, act_dim) = (2 * ESTIMATION_ROWS as usize + 1_234, 11, 3);
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut values =
            |n: usize, scale: f32| -> Vec<f32> { (0..n).map(|_| (rng.random::<f32>() - 0.4) * scale).collect() };
        let demos = Demonstrations {
            observation_dim: obs_dim,
            action_dim: act_dim,
            observations: values(pairs * obs_dim, 3.0),
            actions: values(pairs * act_dim, 1.0),
            demo_of_pair: vec![0; pairs],
            demos: vec![DemoInfo { demo_id: "d".into(), operator_name: "op".into(), confidence: None }],
        };
        let estimation = WeightEstimation::per_pair(true);
        let gail = WeightedGail::unweighted(
            demos,
            Weighting::Wgail { beta: 1.0 },
            WeightSchedule { warmup_steps: 1, interval_steps: 1, stop_steps: 2 },
            estimation,
            DiscriminatorConfig::default(),
            4,
            Device::Cpu,
        );
        let arch = crate::nets::Architecture { observation_dim: obs_dim, action_dim: act_dim, hidden: vec![64, 64] };
        let policy = ActorCritic::new(arch, Device::Cpu, &mut ChaCha8Rng::seed_from_u64(5));
        let mut normalizer = ObservationNormalizer::new(obs_dim);
        let wide: Vec<f64> = gail.demos.observations.iter().map(|&x| x as f64).collect();
        normalizer.stats.update(&wide[..500 * obs_dim]);

        let whole_logits = tch::no_grad(|| gail.discriminator.logits(&gail.demo_observations, &gail.demo_actions));
        let normalized = Tensor::from_slice(&normalizer.normalize(&wide)).view([-1, obs_dim as i64]);
        let whole_log_probs = tch::no_grad(|| policy.log_prob(&normalized, &gail.demo_actions));
        let bits = |t: &Tensor| to_vec_f32(t).iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&gail.demo_logits()), bits(&whole_logits));
        assert_eq!(bits(&gail.demo_log_probs(&policy, &normalizer)), bits(&whole_log_probs));
    }

    #[test]
    fn eq_19_matches_a_hand_computed_case() {
        // D = 0.2 (logit = ln(0.25)), π(a|s) = 0.5, β = 1:
        // w = [(1/0.2 − 1)·0.5]^(1/2) = (4·0.5)^(1/2) = √2.
        let log_w = wgail_log_weights(&scalar_tensor(&[0.5f32.ln()]), &scalar_tensor(&[0.25f32.ln()]), 1.0);
        let w = log_w.exp().double_value(&[0]);
        assert!((w - 2f64.sqrt()).abs() < 1e-6, "{w}");
        // β = 0: w = (1/D − 1)·π = 2; β = 3: w = 2^(1/4).
        assert!(
            (wgail_log_weights(&scalar_tensor(&[0.5f32.ln()]), &scalar_tensor(&[0.25f32.ln()]), 0.0)
                .exp()
                .double_value(&[0])
                - 2.0)
                .abs()
                < 1e-6
        );
        assert!(
            (wgail_log_weights(&scalar_tensor(&[0.5f32.ln()]), &scalar_tensor(&[0.25f32.ln()]), 3.0)
                .exp()
                .double_value(&[0])
                - 2f64.powf(0.25))
            .abs()
                < 1e-6
        );
    }

    #[test]
    fn weights_from_logs_have_mean_1_without_overflow_and_are_clamped() {
        let weights = weights_from_logs(&[0.0, 2f64.ln(), 800.0, -800.0], true);
        assert!(weights.iter().all(|w| w.is_finite()), "{weights:?}");
        assert!((weights.iter().sum::<f64>() / 4.0 - 1.0).abs() < 1e-12, "mean 1: {weights:?}");
        assert!((weights[1] / weights[0] - 2.0).abs() < 1e-12, "ratios kept below the limit");
        assert!(
            (weights[2] / weights[0] - LOG_WEIGHT_LIMIT.exp()).abs() / LOG_WEIGHT_LIMIT.exp() < 1e-12,
            "clamped at e^60"
        );
        let raw = weights_from_logs(&[0.0, 1.0, -100.0], false);
        assert_eq!(raw, vec![1.0, 1f64.exp(), (-LOG_WEIGHT_LIMIT).exp()]);
        assert_eq!(weights_from_logs(&[3.0; 5], true), vec![1.0; 5]);
    }

    #[test]
    fn pooled_log_weights_are_each_demonstrations_mean() {
        // Pairs of demonstrations 1, 0, 1, 2, 0, in no order.
        let pooled = pooled_by_demonstration(&[1.0, -2.0, 3.0, 0.5, 4.0], &[1, 0, 1, 2, 0]);
        assert_eq!(pooled, [2.0, 1.0, 2.0, 0.5, 1.0]);
        assert!(pooled_by_demonstration(&[], &[]).is_empty());
    }

    #[test]
    fn a_first_estimate_from_d_is_early_ds_and_eq_19_takes_over_after_it() {
        let (pairs, obs_dim, act_dim) = (300, 5, 2);
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut values = |n: usize| -> Vec<f32> { (0..n).map(|_| rng.random::<f32>() - 0.5).collect() };
        let demos = Demonstrations {
            observation_dim: obs_dim,
            action_dim: act_dim,
            observations: values(pairs * obs_dim),
            actions: values(pairs * act_dim),
            demo_of_pair: (0..pairs as u32).map(|row| row % 3).collect(),
            demos: (0..3)
                .map(|d| DemoInfo { demo_id: format!("d{d}"), operator_name: "op".into(), confidence: None })
                .collect(),
        };
        let gail = |weighting, first_from_discriminator| {
            WeightedGail::unweighted(
                demos.clone(),
                weighting,
                WeightSchedule { warmup_steps: 1, interval_steps: 1, stop_steps: 2 },
                WeightEstimation { first_from_discriminator, ..WeightEstimation::per_pair(true) },
                DiscriminatorConfig::default(),
                4,
                Device::Cpu,
            )
        };
        let arch = crate::nets::Architecture { observation_dim: obs_dim, action_dim: act_dim, hidden: vec![16] };
        let policy = ActorCritic::new(arch, Device::Cpu, &mut ChaCha8Rng::seed_from_u64(5));
        let normalizer = ObservationNormalizer::new(obs_dim);
        let estimate = |mut gail: WeightedGail, times: usize| {
            for _ in 0..times {
                gail.reestimate(&policy, &normalizer);
            }
            gail.weights
        };
        let wgail = Weighting::Wgail { beta: 1.0 };
        let (early_d, eq19) =
            (estimate(gail(Weighting::InverseDiscriminator, false), 1), estimate(gail(wgail, false), 1));
        assert_ne!(early_d, eq19, "the two estimates must differ for the test to tell them apart");
        assert_eq!(estimate(gail(wgail, true), 1), early_d);
        assert_eq!(estimate(gail(wgail, true), 2), eq19);
    }

    #[test]
    fn averaged_log_weights_are_the_mean_of_every_estimate_so_far() {
        let mut sum = Vec::new();
        assert_eq!(running_mean(&mut sum, &[1.0, -3.0], 1), [1.0, -3.0]);
        assert_eq!(running_mean(&mut sum, &[3.0, 0.0], 2), [2.0, -1.5]);
        assert_eq!(running_mean(&mut sum, &[-1.0, 6.0], 3), [1.0, 1.0]);
    }

    #[test]
    fn the_weighted_loss_weights_only_the_demonstration_term() {
        // Agent logits 0 (D = ½) and 2; demo logits −1 and 1 with weights 3 and 0.
        let agent = scalar_tensor(&[0.0, 2.0]);
        let demo = scalar_tensor(&[-1.0, 1.0]);
        let weights = scalar_tensor(&[3.0, 0.0]);
        let sigmoid = |x: f64| 1.0 / (1.0 + (-x).exp());
        let agent_term = (sigmoid(0.0).ln() + sigmoid(2.0).ln()) / 2.0;
        let demo_term = (3.0 * (1.0 - sigmoid(-1.0)).ln() + 0.0 * (1.0 - sigmoid(1.0)).ln()) / 2.0;
        let expected = -(agent_term + demo_term);
        let got = weighted_discriminator_loss(&agent, &demo, &weights).double_value(&[]);
        assert!((got - expected).abs() < 1e-6, "{got} vs {expected}");
        // Unit weights give the plain GAIL (BCE) loss.
        let ones = scalar_tensor(&[1.0, 1.0]);
        let bce = -(agent_term + ((1.0 - sigmoid(-1.0)).ln() + (1.0 - sigmoid(1.0)).ln()) / 2.0);
        assert!((weighted_discriminator_loss(&agent, &demo, &ones).double_value(&[]) - bce).abs() < 1e-6);
    }

    #[test]
    fn log_space_stays_finite_for_extreme_logits_and_tiny_densities() {
        let logits = scalar_tensor(&[-1e4, -100.0, 0.0, 100.0, 1e4]);
        let log_pi = scalar_tensor(&[-1e6, -1e3, 0.0, 20.0, -1e6]);
        for beta in [0.0, 1.0, 10.0] {
            let log_w = wgail_log_weights(&log_pi, &logits, beta);
            assert!(bool::try_from(log_w.isfinite().all()).unwrap(), "log w not finite for β={beta}");
        }
        let reward = gail_reward(&logits);
        assert!(bool::try_from(reward.isfinite().all()).unwrap());
        assert!(
            reward.double_value(&[4]) < 1e-6 && (reward.double_value(&[0]) - 1e4).abs() < 1.0,
            "−log D = softplus(−logit)"
        );
        let loss = weighted_discriminator_loss(&logits, &logits, &Tensor::ones([5], (Kind::Float, Device::Cpu)));
        assert!(loss.double_value(&[]).is_finite());
    }

    #[test]
    fn the_schedule_warms_up_repeats_and_stops() {
        let s = WeightSchedule { warmup_steps: 100, interval_steps: 50, stop_steps: 200 };
        let due: Vec<u64> = (1..=300).filter(|&t| s.due(t - 1, t)).collect();
        assert_eq!(due, vec![100, 150, 200]);
        // Coarse steps (one rollout of 64) still hit each point once.
        let coarse: Vec<u64> = (1..=5).map(|i| i * 64).filter(|&t| s.due(t - 64, t)).collect();
        assert_eq!(coarse, vec![128, 192, 256]);
        assert!(!WeightSchedule { warmup_steps: 0, interval_steps: 10, stop_steps: 0 }.due(0, 5));
    }

    fn two_pairs() -> Demonstrations {
        Demonstrations {
            observation_dim: 2,
            action_dim: 1,
            observations: vec![0.0, 1.0, 2.0, -1.0],
            actions: vec![0.5, -0.5],
            demo_of_pair: vec![0, 0],
            demos: vec![DemoInfo { demo_id: "d".into(), operator_name: "op".into(), confidence: None }],
        }
    }

    #[test]
    fn the_gradient_penalty_of_a_linear_d_is_lambda_times_the_squared_distance_of_its_norm_from_1() {
        // With no hidden layer, logit = w·x + b everywhere, so ∇ = w at every x̂ and the
        // penalty is λ(‖w‖ − 1)² whatever the points and their mixing.
        let config = DiscriminatorConfig { hidden: vec![], gradient_penalty: 10.0, ..DiscriminatorConfig::default() };
        let mut d = Discriminator::new(&two_pairs(), config, Device::Cpu, &mut ChaCha8Rng::seed_from_u64(3));
        // Orthogonal initialization gives ‖w‖ = 1 exactly, where the penalty is 0; move off it.
        tch::no_grad(|| d.params.copy_(&Tensor::from_slice(&[0.6f32, -1.2, 2.0, 0.1])));
        let w: Vec<f32> = to_vec_f32(&d.params.detach().narrow(0, 0, 3));
        let norm = w.iter().map(|v| v * v).sum::<f32>().sqrt() as f64;
        let agent = Tensor::from_slice(&[0.3f32, -2.0, 1.0, 4.0, 0.0, -1.0]).view([2, 3]);
        let demo = Tensor::from_slice(&[1.0f32, 1.0, 1.0, -3.0, 2.0, 0.5]).view([2, 3]);
        let mix = Tensor::from_slice(&[0.25f32, 0.9]).view([2, 1]);
        let penalty = d.gradient_penalty(&agent, &demo, &mix);
        assert!(
            (penalty.double_value(&[]) - 10.0 * (norm - 1.0).powi(2)).abs() < 1e-4,
            "{penalty:?} against ‖w‖ = {norm}"
        );

        // And it is a loss in D's parameters: its gradient is λ·2(‖w‖ − 1)·w/‖w‖ on w.
        penalty.backward();
        let grad = to_vec_f32(&d.params.grad().narrow(0, 0, 3));
        for (g, v) in grad.iter().zip(&w) {
            let expected = 10.0 * 2.0 * (norm - 1.0) * f64::from(*v) / norm;
            assert!((f64::from(*g) - expected).abs() < 1e-3, "{grad:?} against {expected}");
        }
    }

    #[test]
    fn a_config_from_before_the_penalty_gets_none() {
        let old: DiscriminatorConfig = serde_json::from_str(
            r#"{"hidden":[100,100],"learning_rate":0.001,"updates_per_round":4,"batch_size":1024}"#,
        )
        .unwrap();
        assert_eq!(old.gradient_penalty, 0.0);
        assert_eq!(DiscriminatorConfig::default().gradient_penalty, 10.0);
    }

    #[test]
    fn without_lambda_a_step_is_plain_eq_3() {
        let demos = two_pairs();
        let (obs, act) = (demos.observation_tensor(Device::Cpu), demos.action_tensor(Device::Cpu));
        let weights = Tensor::ones([2], (Kind::Float, Device::Cpu));
        let mix = Tensor::from_slice(&[0.5f32, 0.5]).view([2, 1]);
        let plain_config = DiscriminatorConfig { gradient_penalty: 0.0, ..DiscriminatorConfig::default() };
        let mut plain = Discriminator::new(&demos, plain_config, Device::Cpu, &mut ChaCha8Rng::seed_from_u64(1));
        let mut penalized = Discriminator::new(
            &demos,
            DiscriminatorConfig { gradient_penalty: 10.0, ..DiscriminatorConfig::default() },
            Device::Cpu,
            &mut ChaCha8Rng::seed_from_u64(1),
        );
        let agent = (&obs.flip([0]), &act.flip([0]));
        let a = plain.step(agent, (&obs, &act), &weights, Some(&mix));
        let b = penalized.step(agent, (&obs, &act), &weights, Some(&mix));
        assert_eq!(a.gradient_penalty.double_value(&[]), 0.0, "λ = 0 adds nothing");
        assert_eq!(a.loss.double_value(&[]), b.loss.double_value(&[]), "the same D before its step");
        assert!(b.gradient_penalty.double_value(&[]) > 0.0);
        assert!(
            !plain.params.detach().allclose(&penalized.params.detach(), 1e-7, 1e-9, false),
            "the penalty moves D differently"
        );
    }

    /// A small D on 5 + 2 inputs, with agent (12) and demonstration (16) pairs, demonstration
    /// weights and mixing fractions, as host rows.
    struct HostCase {
        d: Discriminator,
        agent: (Vec<f32>, Vec<f32>),
        demo: (Vec<f32>, Vec<f32>),
        weights: Vec<f32>,
        mix: Vec<f32>,
    }

    fn host_case(hidden: Vec<usize>, seed: u64) -> HostCase {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut values =
            |n: usize, scale: f32| -> Vec<f32> { (0..n).map(|_| (rng.random::<f32>() - 0.4) * scale).collect() };
        let demos = Demonstrations {
            observation_dim: 5,
            action_dim: 2,
            observations: values(40 * 5, 3.0),
            actions: values(40 * 2, 2.0),
            demo_of_pair: vec![0; 40],
            demos: vec![DemoInfo { demo_id: "d".into(), operator_name: "op".into(), confidence: None }],
        };
        let (agent, demo) = ((values(12 * 5, 4.0), values(12 * 2, 2.0)), (values(16 * 5, 3.0), values(16 * 2, 2.0)));
        let weights = values(16, 2.0).iter().map(|w| w.abs() + 0.1).collect();
        let mix = values(12, 1.0).iter().map(|m| (m + 0.4).clamp(0.0, 1.0)).collect();
        let config = DiscriminatorConfig { hidden, gradient_penalty: 10.0, ..DiscriminatorConfig::default() };
        let mut d = Discriminator::new(&demos, config, Device::Cpu, &mut ChaCha8Rng::seed_from_u64(seed + 1));
        // Off the orthogonal initialization, where a linear D's penalty is 0.
        tch::no_grad(|| {
            let _ = d.params.g_mul_scalar_(1.5);
        });
        HostCase { d, agent, demo, weights, mix }
    }

    impl HostCase {
        fn tensors(&self) -> [Tensor; 6] {
            let t = |v: &[f32], c: i64| Tensor::from_slice(v).view([-1, c]);
            [
                t(&self.agent.0, 5),
                t(&self.agent.1, 2),
                t(&self.demo.0, 5),
                t(&self.demo.1, 2),
                t(&self.weights, 1).squeeze_dim(1),
                t(&self.mix, 1),
            ]
        }

        /// The host rows of one step: scaled pairs, weights and the penalty's points.
        fn rows(&self) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
            let agent = self.d.scaled_rows(&self.agent.0, &self.agent.1, 0..12);
            let demo = self.d.scaled_rows(&self.demo.0, &self.demo.1, 0..16);
            let between = host::between_rows(&agent, &demo, &self.mix, 7);
            (agent, demo, between)
        }
    }

    #[test]
    fn the_host_loss_penalty_and_gradient_match_libtorchs_autograd() {
        for (hidden, seed) in [(vec![8, 6], 11), (vec![10], 12), (vec![], 13), (vec![100, 100], 14)] {
            let mut case = host_case(hidden.clone(), seed);
            let [ao, aa, dobs, da, w, mix] = case.tensors();
            case.d.params.zero_grad();
            let d = &case.d;
            let (agent_input, demo_input) = (d.scaled(&ao, &aa), d.scaled(&dobs, &da));
            let loss =
                weighted_discriminator_loss(&d.logits_of_scaled(&agent_input), &d.logits_of_scaled(&demo_input), &w);
            let penalty = d.gradient_penalty(&agent_input, &demo_input.narrow(0, 0, 12), &mix);
            (&loss + &penalty).backward();
            let expected = to_vec_f32(&d.params.grad());

            let (agent, demo, between) = case.rows();
            let rows =
                host::StepRows { agent: &agent, demo: &demo, demo_weights: &case.weights, between: Some(&between) };
            let mut grad = vec![f32::NAN; expected.len()];
            let figures = host::loss_and_gradient(&d.slots, &to_vec_f32(&d.params), &mut grad, &rows, 10.0);

            let scale = expected.iter().fold(0.0f32, |m, g| m.max(g.abs()));
            let difference = expected.iter().zip(&grad).fold(0.0f32, |m, (e, g)| m.max((e - g).abs()));
            assert!(
                difference < 1e-5 * scale.max(1.0),
                "{hidden:?}: the gradient differs by {difference} (max {scale})"
            );
            for (name, ours, theirs) in [
                ("loss", figures.loss, loss.double_value(&[])),
                ("penalty", figures.gradient_penalty, penalty.double_value(&[])),
            ] {
                assert!((ours - theirs).abs() < 1e-5 * theirs.abs().max(1.0), "{hidden:?}: {name} {ours} vs {theirs}");
            }
            assert!(figures.gradient_penalty > 1e-3, "{hidden:?}: the penalty should be active");
        }
    }

    #[test]
    fn host_steps_move_d_like_libtorch_steps() {
        let mut reference = host_case(vec![16, 16], 21);
        let mut host = host_case(vec![16, 16], 21);
        let start = to_vec_f32(&host.d.params);
        let [ao, aa, dobs, da, w, mix] = reference.tensors();
        let (agent, demo, between) = host.rows();
        for _ in 0..3 {
            let step = reference.d.step((&ao, &aa), (&dobs, &da), &w, Some(&mix));
            let rows =
                host::StepRows { agent: &agent, demo: &demo, demo_weights: &host.weights, between: Some(&between) };
            let figures = host.d.host_steps(&[rows])[0];
            let accuracy = (step.agent_accuracy.double_value(&[]), step.demo_accuracy.double_value(&[]));
            assert!((figures.agent_accuracy - accuracy.0).abs() + (figures.demo_accuracy - accuracy.1).abs() < 1e-6);
        }
        assert_eq!((host.d.adam.steps, reference.d.adam.steps), (3, 3));
        let (ours, theirs) = (to_vec_f32(&host.d.params), to_vec_f32(&reference.d.params));
        let moved = theirs.iter().zip(&start).fold(0.0f32, |m, (a, b)| m.max((a - b).abs()));
        let difference = theirs.iter().zip(&ours).fold(0.0f32, |m, (a, b)| m.max((a - b).abs()));
        assert!(
            moved > 1e-3 && difference < 1e-3 * moved,
            "the parameters differ by {difference}, having moved by {moved}"
        );
        let rows = reference.d.scaled(&ao, &aa);
        let logits = to_vec_f32(&tch::no_grad(|| reference.d.logits_of_scaled(&rows)));
        let host_logits = host::logits(&host.d.slots, &ours, &agent);
        let worst = logits.iter().zip(&host_logits).fold(0.0f32, |m, (a, b)| m.max((a - b).abs()));
        assert!(worst < 1e-4, "the logits differ by {worst}");
        for x in [-100.0f32, -3.0, 0.0, 2.5, 100.0] {
            let expected = gail_reward(&Tensor::from_slice(&[-x])).double_value(&[0]);
            assert!((f64::from(host::softplus(x)) - expected).abs() < 1e-6, "softplus({x})");
        }
    }
}
