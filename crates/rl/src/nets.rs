//! The actor-critic networks, with every parameter in one flat tensor.
//!
//! One flat tensor makes the optimizer a handful of tensor ops per step instead of a handful
//! per layer, and makes its moments ours to save: tch cannot save an optimizer's state
//! (tch-rs#360).

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor};

use crate::inference::MlpSnapshot;

/// Where one dense layer's weight (`[out, in]`, row-major) and bias sit in the flat tensor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LayerSlot {
    pub offset: i64,
    pub inputs: i64,
    pub outputs: i64,
}

impl LayerSlot {
    pub fn weight(&self, flat: &Tensor) -> Tensor {
        flat.narrow(0, self.offset, self.inputs * self.outputs).view([self.outputs, self.inputs])
    }

    pub fn bias(&self, flat: &Tensor) -> Tensor {
        flat.narrow(0, self.offset + self.inputs * self.outputs, self.outputs)
    }

    pub fn len(&self) -> i64 {
        self.outputs * (self.inputs + 1)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The sizes that fix the parameter layout; saved in checkpoints and checked on load.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Architecture {
    pub observation_dim: usize,
    pub action_dim: usize,
    pub hidden: Vec<usize>,
}

/// The slots of an MLP `inputs → hidden… → outputs` placed from `offset` on, which advances.
pub fn mlp_slots(inputs: usize, hidden: &[usize], outputs: usize, offset: &mut i64) -> Vec<LayerSlot> {
    let sizes: Vec<usize> = std::iter::once(inputs).chain(hidden.iter().copied()).chain([outputs]).collect();
    sizes
        .windows(2)
        .map(|pair| {
            let slot = LayerSlot { offset: *offset, inputs: pair[0] as i64, outputs: pair[1] as i64 };
            *offset += slot.len();
            slot
        })
        .collect()
}

/// The layout of the flat tensor: policy-mean layers, then value layers, then the log-std.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    pub policy: Vec<LayerSlot>,
    pub value: Vec<LayerSlot>,
    pub log_std_offset: i64,
    pub len: i64,
}

impl Layout {
    pub fn of(arch: &Architecture) -> Layout {
        let mut offset = 0;
        let policy = mlp_slots(arch.observation_dim, &arch.hidden, arch.action_dim, &mut offset);
        let value = mlp_slots(arch.observation_dim, &arch.hidden, 1, &mut offset);
        let log_std_offset = offset;
        Layout { policy, value, log_std_offset, len: offset + arch.action_dim as i64 }
    }
}

/// One dense layer as views into a flat tensor (parameters or their gradient). Made once: the
/// views share the flat tensor's storage, so in-place optimizer steps show through them.
struct DenseViews {
    weight: Tensor,
    bias: Tensor,
}

fn dense_views(slots: &[LayerSlot], flat: &Tensor) -> Vec<DenseViews> {
    slots.iter().map(|slot| DenseViews { weight: slot.weight(flat), bias: slot.bias(flat) }).collect()
}

/// What an MLP's backward pass needs from its forward pass: the input and each hidden layer's
/// tanh output.
pub struct MlpTrace {
    input: Tensor,
    hidden: Vec<Tensor>,
}

fn mlp_forward(layers: &[DenseViews], input: &Tensor) -> (Tensor, MlpTrace) {
    let mut hidden = Vec::with_capacity(layers.len() - 1);
    let mut x = input.shallow_clone();
    for (i, layer) in layers.iter().enumerate() {
        let y = layer.bias.addmm(&x, &layer.weight.tr());
        if i + 1 == layers.len() {
            return (y, MlpTrace { input: input.shallow_clone(), hidden });
        }
        x = y.tanh();
        hidden.push(x.shallow_clone());
    }
    unreachable!("an MLP has at least one layer")
}

/// Writes the parameter gradient of `Σ d_output · output` into `gradients`, layer by layer:
/// `dW = dᵀ·x`, `db = Σ d`, then `d ← tanh'(d·W)` for the layer below.
fn mlp_backward(layers: &[DenseViews], gradients: &[DenseViews], trace: &MlpTrace, d_output: Tensor) {
    let mut d = d_output;
    for i in (0..layers.len()).rev() {
        let below = if i == 0 { &trace.input } else { &trace.hidden[i - 1] };
        let _ = d.tr().mm_out(&gradients[i].weight, below);
        let _ = d.sum_intlist_out(&gradients[i].bias, 0, false, Kind::Float);
        if i > 0 {
            d = Tensor::tanh_backward(&d.mm(&layers[i].weight), below);
        }
    }
}

/// A `rows × cols` matrix with orthonormal rows or columns, times `gain`, as
/// `torch.nn.init.orthogonal_` makes it (QR of a Gaussian matrix, signs fixed by R's diagonal),
/// but drawn from `rng`: libtorch's generator is global to the process, so concurrent runs
/// would otherwise disturb each other's initialization.
pub fn orthogonal(rows: i64, cols: i64, gain: f64, rng: &mut ChaCha8Rng) -> Tensor {
    let (tall_rows, tall_cols) = if rows < cols { (cols, rows) } else { (rows, cols) };
    let gaussian: Vec<f64> = (0..tall_rows * tall_cols).map(|_| rng.sample(StandardNormal)).collect();
    let (q, r) = Tensor::linalg_qr(&Tensor::from_slice(&gaussian).view([tall_rows, tall_cols]), "reduced");
    let q = q * r.diagonal(0, 0, 1).sign().unsqueeze(0);
    let q = if rows < cols { q.tr() } else { q };
    (q * gain).to_kind(Kind::Float)
}

/// Orthogonal weights (gain √2 for hidden layers, `output_gain` for the last) and zero biases
/// in `flat`.
pub fn init_orthogonal(slots: &[LayerSlot], flat: &Tensor, output_gain: f64, rng: &mut ChaCha8Rng) {
    tch::no_grad(|| {
        for (i, slot) in slots.iter().enumerate() {
            let gain = if i + 1 == slots.len() { output_gain } else { 2f64.sqrt() };
            slot.weight(flat).copy_(&orthogonal(slot.outputs, slot.inputs, gain, rng).to_device(flat.device()));
            let _ = slot.bias(flat).zero_();
        }
    });
}

/// An MLP's output through fresh views of `flat`, so autograd tracks `flat` (used where the
/// gradient is left to autograd: the discriminator, and tests).
/// The output's derivative along a parameter direction `directions` (views of a flat tensor
/// like the parameters), by forward mode through the trace: `dz = dW·x + db + W·dx`, then
/// `dx ← tanh'(z)·dz` for the layer above. The inputs are held fixed.
fn mlp_jvp(layers: &[DenseViews], directions: &[DenseViews], trace: &MlpTrace) -> Tensor {
    let mut d_below: Option<Tensor> = None;
    for (i, (layer, direction)) in layers.iter().zip(directions).enumerate() {
        let below = if i == 0 { &trace.input } else { &trace.hidden[i - 1] };
        let mut dz = direction.bias.addmm(below, &direction.weight.tr());
        if let Some(d_below) = &d_below {
            dz += d_below.mm(&layer.weight.tr());
        }
        if i + 1 == layers.len() {
            return dz;
        }
        let above = &trace.hidden[i];
        d_below = Some(dz * (1.0 - above.square()));
    }
    unreachable!("an MLP has at least one layer")
}

pub fn mlp_output(slots: &[LayerSlot], flat: &Tensor, input: &Tensor) -> Tensor {
    mlp_forward(&dense_views(slots, flat), input).0
}

pub(crate) const LOG_2PI: f64 = 1.837_877_066_409_345_3;

/// A Gaussian policy with a state-independent log-std, and a value net; both tanh MLPs.
///
/// Gradients are computed by hand ([`ActorCritic::backward`]) rather than by autograd: for
/// networks this small, libtorch's per-node bookkeeping costs more than the arithmetic. A test
/// checks them against autograd.
pub struct ActorCritic {
    pub arch: Architecture,
    pub layout: Layout,
    /// Every parameter, in [`Layout`] order.
    pub params: Tensor,
    /// The gradient of the last [`ActorCritic::backward`], shaped like `params`.
    pub grad: Tensor,
    policy: Vec<DenseViews>,
    value: Vec<DenseViews>,
    log_std: Tensor,
    policy_grad: Vec<DenseViews>,
    value_grad: Vec<DenseViews>,
    log_std_grad: Tensor,
}

/// The forward pass of both networks on one batch, kept for the backward pass.
pub struct Forward {
    pub mean: Tensor,
    pub value: Tensor,
    policy: MlpTrace,
    value_trace: MlpTrace,
}

impl ActorCritic {
    /// CleanRL's initialization: orthogonal weights (gain √2 for hidden layers, 0.01 for the
    /// policy's output so the first actions are near zero, 1 for the value's), zero biases and
    /// a log-std of 0.
    pub fn new(arch: Architecture, device: Device, rng: &mut ChaCha8Rng) -> ActorCritic {
        let layout = Layout::of(&arch);
        let params = Tensor::zeros([layout.len], (Kind::Float, device));
        init_orthogonal(&layout.policy, &params, 0.01, rng);
        init_orthogonal(&layout.value, &params, 1.0, rng);
        let grad = params.zeros_like();
        let log_std_of = |flat: &Tensor| flat.narrow(0, layout.log_std_offset, arch.action_dim as i64);
        ActorCritic {
            policy: dense_views(&layout.policy, &params),
            value: dense_views(&layout.value, &params),
            log_std: log_std_of(&params),
            policy_grad: dense_views(&layout.policy, &grad),
            value_grad: dense_views(&layout.value, &grad),
            log_std_grad: log_std_of(&grad),
            arch,
            layout,
            params,
            grad,
        }
    }

    /// The policy's mean action for normalized observations `[batch, obs_dim]`.
    pub fn mean(&self, observations: &Tensor) -> Tensor {
        mlp_forward(&self.policy, observations).0
    }

    /// Sets every action dimension's log-std to `value` (the initial exploration spread).
    pub fn set_log_std(&self, value: f64) {
        tch::no_grad(|| {
            let _ = self.log_std.shallow_clone().fill_(value);
        });
    }

    pub fn log_std(&self) -> &Tensor {
        &self.log_std
    }

    /// `[batch]` state values.
    pub fn value(&self, observations: &Tensor) -> Tensor {
        mlp_forward(&self.value, observations).0.squeeze_dim(-1)
    }

    /// `log π(a|s)` summed over action dimensions, `[batch]`.
    pub fn log_prob(&self, observations: &Tensor, actions: &Tensor) -> Tensor {
        gaussian_log_prob(&self.mean(observations), &self.log_std, actions)
    }

    /// The entropy of the Gaussian, which does not depend on the state.
    pub fn entropy(&self) -> Tensor {
        (&self.log_std + 0.5 * (1.0 + LOG_2PI)).sum(Kind::Float)
    }

    /// Both networks on one batch, keeping what [`ActorCritic::backward`] needs.
    pub fn forward(&self, observations: &Tensor) -> Forward {
        let (mean, policy) = mlp_forward(&self.policy, observations);
        let (value, value_trace) = mlp_forward(&self.value, observations);
        Forward { mean, value: value.squeeze_dim(-1), policy, value_trace }
    }

    /// Fills [`ActorCritic::grad`] with the gradient of a loss, given the loss's derivatives with
    /// respect to the policy mean `[batch, act]`, the log-std `[act]` and the value `[batch]`.
    pub fn backward(&mut self, forward: &Forward, d_mean: Tensor, d_log_std: &Tensor, d_value: Tensor) {
        self.policy_backward(forward, d_mean, d_log_std);
        self.value_backward(&forward.value_trace, d_value);
    }

    /// Writes the policy's part of [`ActorCritic::grad`] (mean net and log-std); the value net's
    /// part is left as it is.
    pub fn policy_backward(&mut self, forward: &Forward, d_mean: Tensor, d_log_std: &Tensor) {
        mlp_backward(&self.policy, &self.policy_grad, &forward.policy, d_mean);
        self.log_std_grad.copy_(d_log_std);
    }

    /// `[batch]` state values, and what [`ActorCritic::value_backward`] needs: the value net
    /// alone, for fitting it by itself (TRPO).
    pub fn value_forward(&self, observations: &Tensor) -> (Tensor, MlpTrace) {
        let (value, trace) = mlp_forward(&self.value, observations);
        (value.squeeze_dim(-1), trace)
    }

    /// Writes the value net's part of [`ActorCritic::grad`] from `d_value` `[batch]`; the
    /// policy's part is left as it is.
    pub fn value_backward(&mut self, trace: &MlpTrace, d_value: Tensor) {
        mlp_backward(&self.value, &self.value_grad, trace, d_value.unsqueeze(-1));
    }

    /// `Jμ·v`: how the policy mean `[batch, act]` of `forward` changes along `direction`, a
    /// tensor shaped like `params` (only its policy-mean part matters).
    pub fn mean_jvp(&self, forward: &Forward, direction: &Tensor) -> Tensor {
        mlp_jvp(&self.policy, &dense_views(&self.layout.policy, direction), &forward.policy)
    }

    /// The log-std part of a tensor shaped like `params`.
    pub fn log_std_part(&self, flat: &Tensor) -> Tensor {
        flat.narrow(0, self.layout.log_std_offset, self.arch.action_dim as i64)
    }

    /// The forward pass on a copy of the parameters that tracks gradients: (mean, value,
    /// log-std, the copy). For checking the hand-written gradients against autograd.
    #[cfg(test)]
    pub(crate) fn autograd_copy(&self, observations: &Tensor) -> (Tensor, Tensor, Tensor, Tensor) {
        let leaf = self.params.copy().set_requires_grad(true);
        let (mean, _) = mlp_forward(&dense_views(&self.layout.policy, &leaf), observations);
        let (value, _) = mlp_forward(&dense_views(&self.layout.value, &leaf), observations);
        let log_std = leaf.narrow(0, self.layout.log_std_offset, self.arch.action_dim as i64);
        (mean, value.squeeze_dim(-1), log_std, leaf)
    }

    /// A nalgebra copy of the policy for rollouts and for nodes that only act.
    pub fn policy_snapshot(&self) -> (MlpSnapshot, Vec<f32>) {
        let layers: Vec<(Tensor, Tensor)> =
            self.policy.iter().map(|layer| (layer.weight.shallow_clone(), layer.bias.shallow_clone())).collect();
        (MlpSnapshot::from_weights(&layers), crate::inference::to_vec_f32(&self.log_std))
    }

    /// Every parameter, in layout order, for checkpoints.
    pub fn params_to_vec(&self) -> Vec<f32> {
        crate::inference::to_vec_f32(&self.params)
    }

    /// Overwrites the parameters in place (the views stay valid).
    pub fn load_params(&mut self, values: &Tensor) {
        self.params.copy_(&values.view([-1]).to_device(self.params.device()));
    }
}

pub fn gaussian_log_prob(mean: &Tensor, log_std: &Tensor, actions: &Tensor) -> Tensor {
    let z = (actions - mean) / log_std.exp();
    (z.square() * -0.5 - log_std - 0.5 * LOG_2PI).sum_dim_intlist(-1, false, Kind::Float)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rng(seed: u64) -> ChaCha8Rng {
        rand::SeedableRng::seed_from_u64(seed)
    }

    #[test]
    fn orthogonal_init_has_orthonormal_rows_or_columns_and_a_seed_fixes_it() {
        for (rows, cols) in [(64, 17), (6, 64), (64, 64)] {
            let w = orthogonal(rows, cols, 2.0, &mut rng(5)).to_kind(Kind::Double);
            let gram = if rows >= cols { w.tr().mm(&w) } else { w.mm(&w.tr()) };
            let identity = Tensor::eye(rows.min(cols), (Kind::Double, Device::Cpu)) * 4.0;
            let error = (gram - identity).abs().max().double_value(&[]);
            assert!(error < 1e-5, "{rows}x{cols}: not orthogonal ({error})");
        }
        let a = orthogonal(8, 4, 1.0, &mut rng(9));
        assert!(a.equal(&orthogonal(8, 4, 1.0, &mut rng(9))));
        assert!(!a.equal(&orthogonal(8, 4, 1.0, &mut rng(10))));
    }

    fn arch() -> Architecture {
        Architecture { observation_dim: 5, action_dim: 2, hidden: vec![8, 8] }
    }

    #[test]
    fn the_layout_covers_every_parameter_once() {
        let layout = Layout::of(&arch());
        let expected = (5 * 8 + 8) + (8 * 8 + 8) + (8 * 2 + 2) + (5 * 8 + 8) + (8 * 8 + 8) + (8 + 1) + 2;
        assert_eq!(layout.len, expected);
        assert_eq!(layout.value[0].offset, layout.policy[2].offset + 18);
    }

    #[test]
    fn log_prob_matches_the_closed_form_and_the_snapshot_matches_the_mean() {
        let mut net = ActorCritic::new(arch(), Device::Cpu, &mut rng(3));
        net.log_std.copy_(&Tensor::from_slice(&[0.3f32, -0.7]));
        let obs = Tensor::from_slice(&[0.1f32, -0.2, 0.3, 0.4, -0.5]).view([1, 5]);
        let action = Tensor::from_slice(&[0.5f32, -1.0]).view([1, 2]);
        let mean: Vec<f32> = crate::inference::to_vec_f32(&net.mean(&obs));
        let expected: f64 = [(0.5, mean[0], 0.3f64), (-1.0, mean[1], -0.7)]
            .iter()
            .map(|&(a, m, s)| -0.5 * ((a - m as f64) / s.exp()).powi(2) - s - 0.5 * LOG_2PI)
            .sum();
        let got = net.log_prob(&obs, &action).double_value(&[0]);
        assert!((got - expected).abs() < 1e-5, "{got} vs {expected}");

        let (snapshot, log_std) = net.policy_snapshot();
        let fast = snapshot.forward(&[0.1, -0.2, 0.3, 0.4, -0.5]);
        assert!((fast[0] - mean[0]).abs() < 1e-6 && (fast[1] - mean[1]).abs() < 1e-6);
        assert_eq!(log_std, vec![0.3, -0.7]);
    }

    #[test]
    fn initial_actions_are_near_zero_and_the_hand_gradient_matches_autograd() {
        let mut net = ActorCritic::new(arch(), Device::Cpu, &mut rng(1));
        tch::no_grad(|| net.log_std.copy_(&Tensor::from_slice(&[0.2f32, -0.4])));
        let obs = Tensor::randn([16, 5], (Kind::Float, Device::Cpu));
        assert!(net.mean(&obs).abs().max().double_value(&[]) < 0.1);

        // A loss touching every output: Σ c·mean + Σ log_std² + Σ value³.
        let c = Tensor::randn([16, 2], (Kind::Float, Device::Cpu));
        let (mean, value, log_std, leaf) = net.autograd_copy(&obs);
        let loss = (&mean * &c).sum(Kind::Float)
            + log_std.square().sum(Kind::Float)
            + value.pow_tensor_scalar(3).sum(Kind::Float);
        loss.backward();
        let expected = leaf.grad();

        let forward = tch::no_grad(|| net.forward(&obs));
        let d_value = forward.value.square() * 3.0;
        let d_log_std = net.log_std() * 2.0;
        tch::no_grad(|| net.backward(&forward, c, &d_log_std, d_value));
        let difference = (&net.grad - &expected).abs().max().double_value(&[]);
        assert!(difference < 1e-5, "hand gradient differs from autograd by {difference}");
    }

    #[test]
    fn the_mean_jvp_is_the_adjoint_of_the_checked_backward_pass() {
        // ⟨u, J·v⟩ = ⟨Jᵀ·u, v⟩ for every u and v, and the backward pass gives Jᵀ·u.
        let mut net = ActorCritic::new(arch(), Device::Cpu, &mut rng(2));
        let moved = &net.params + Tensor::randn([net.layout.len], (Kind::Float, Device::Cpu)) * 0.3;
        net.load_params(&moved);
        let obs = Tensor::randn([32, 5], (Kind::Float, Device::Cpu));
        let forward = tch::no_grad(|| net.forward(&obs));
        let (u, v) = (
            Tensor::randn([32, 2], (Kind::Float, Device::Cpu)),
            Tensor::randn([net.layout.len], (Kind::Float, Device::Cpu)),
        );
        let jv = tch::no_grad(|| net.mean_jvp(&forward, &v));
        tch::no_grad(|| {
            net.backward(
                &forward,
                u.shallow_clone(),
                &Tensor::zeros([2], (Kind::Float, Device::Cpu)),
                Tensor::zeros([32], (Kind::Float, Device::Cpu)),
            )
        });
        let (left, right) =
            ((&u * &jv).sum(Kind::Double).double_value(&[]), (&net.grad * &v).sum(Kind::Double).double_value(&[]));
        assert!((left - right).abs() < 1e-4 * left.abs().max(1.0), "⟨u, Jv⟩ = {left}, ⟨Jᵀu, v⟩ = {right}");
        // And against a finite difference of the mean itself.
        let step = 1e-3;
        let ahead = tch::no_grad(|| {
            let mut shifted = ActorCritic::new(arch(), Device::Cpu, &mut rng(2));
            shifted.load_params(&(&net.params + &v * step));
            shifted.mean(&obs)
        });
        let difference = ((ahead - &forward.mean) / step - &jv).abs().max().double_value(&[]);
        assert!(
            difference < 2e-2 * jv.abs().max().double_value(&[]),
            "the JVP is {difference} from a finite difference"
        );
    }
}
