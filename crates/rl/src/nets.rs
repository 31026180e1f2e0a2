//! The actor-critic networks, with every parameter in one flat tensor.
//!
//! One flat tensor makes the optimizer a handful of tensor ops per step instead of a handful
//! per layer (the update step is the cost to beat against SB3), and makes its moments ours to
//! save: tch cannot save an optimizer's state (tch-rs#360).

use serde::{Deserialize, Serialize};
use tch::{nn::init, nn::Init, Device, Kind, Tensor};

use crate::inference::MlpSnapshot;

/// Where one dense layer's weight (`[out, in]`, row-major) and bias sit in the flat tensor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LayerSlot {
    pub offset: i64,
    pub inputs: i64,
    pub outputs: i64,
}

impl LayerSlot {
    fn weight(&self, flat: &Tensor) -> Tensor {
        flat.narrow(0, self.offset, self.inputs * self.outputs).view([self.outputs, self.inputs])
    }

    fn bias(&self, flat: &Tensor) -> Tensor {
        flat.narrow(0, self.offset + self.inputs * self.outputs, self.outputs)
    }

    fn len(&self) -> i64 {
        self.outputs * (self.inputs + 1)
    }
}

/// The sizes that fix the parameter layout; saved in checkpoints and checked on load.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Architecture {
    pub observation_dim: usize,
    pub action_dim: usize,
    pub hidden: Vec<usize>,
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
        let mut mlp = |outputs_last: usize| {
            let sizes: Vec<usize> =
                std::iter::once(arch.observation_dim).chain(arch.hidden.iter().copied()).chain([outputs_last]).collect();
            sizes
                .windows(2)
                .map(|pair| {
                    let slot = LayerSlot { offset, inputs: pair[0] as i64, outputs: pair[1] as i64 };
                    offset += slot.len();
                    slot
                })
                .collect::<Vec<_>>()
        };
        let policy = mlp(arch.action_dim);
        let value = mlp(1);
        let log_std_offset = offset;
        Layout { policy, value, log_std_offset, len: offset + arch.action_dim as i64 }
    }
}

fn mlp_forward(slots: &[LayerSlot], flat: &Tensor, input: &Tensor) -> Tensor {
    let last = slots.len() - 1;
    slots.iter().enumerate().fold(input.shallow_clone(), |x, (i, slot)| {
        let y = x.linear(&slot.weight(flat), Some(slot.bias(flat)));
        if i < last {
            y.tanh()
        } else {
            y
        }
    })
}

const LOG_2PI: f64 = 1.837_877_066_409_345_3;

/// A Gaussian policy with a state-independent log-std, and a value net; both tanh MLPs.
pub struct ActorCritic {
    pub arch: Architecture,
    pub layout: Layout,
    /// Every parameter, with `requires_grad`.
    pub params: Tensor,
}

impl ActorCritic {
    /// CleanRL's initialization: orthogonal weights (gain √2 for hidden layers, 0.01 for the
    /// policy's output so the first actions are near zero, 1 for the value's), zero biases and
    /// a log-std of 0. Draws from libtorch's generator, so seed it first (`tch::manual_seed`).
    pub fn new(arch: Architecture, device: Device) -> ActorCritic {
        let layout = Layout::of(&arch);
        let params = Tensor::zeros([layout.len], (Kind::Float, device));
        let hidden_gain = 2f64.sqrt();
        for (slots, output_gain) in [(&layout.policy, 0.01), (&layout.value, 1.0)] {
            for (i, slot) in slots.iter().enumerate() {
                let gain = if i + 1 == slots.len() { output_gain } else { hidden_gain };
                let weight = init::init(Init::Orthogonal { gain }, &[slot.outputs, slot.inputs], device);
                slot.weight(&params).copy_(&weight);
            }
        }
        let params = params.set_requires_grad(true);
        ActorCritic { arch, layout, params }
    }

    /// The policy's mean action for normalized observations `[batch, obs_dim]`.
    pub fn mean(&self, observations: &Tensor) -> Tensor {
        mlp_forward(&self.layout.policy, &self.params, observations)
    }

    pub fn log_std(&self) -> Tensor {
        self.params.narrow(0, self.layout.log_std_offset, self.arch.action_dim as i64)
    }

    /// `[batch]` state values.
    pub fn value(&self, observations: &Tensor) -> Tensor {
        mlp_forward(&self.layout.value, &self.params, observations).squeeze_dim(-1)
    }

    /// `log π(a|s)` summed over action dimensions, `[batch]`.
    pub fn log_prob(&self, observations: &Tensor, actions: &Tensor) -> Tensor {
        gaussian_log_prob(&self.mean(observations), &self.log_std(), actions)
    }

    /// The entropy of the Gaussian, which does not depend on the state.
    pub fn entropy(&self) -> Tensor {
        (self.log_std() + 0.5 * (1.0 + LOG_2PI)).sum(Kind::Float)
    }

    /// A nalgebra copy of the policy for rollouts and for nodes that only act.
    pub fn policy_snapshot(&self) -> (MlpSnapshot, Vec<f32>) {
        let layers: Vec<(Tensor, Tensor)> =
            self.layout.policy.iter().map(|slot| (slot.weight(&self.params), slot.bias(&self.params))).collect();
        (MlpSnapshot::from_weights(&layers), crate::inference::to_vec_f32(&self.log_std()))
    }

    /// Every parameter, in layout order, for checkpoints.
    pub fn params_to_vec(&self) -> Vec<f32> {
        crate::inference::to_vec_f32(&self.params)
    }

    pub fn load_params(&mut self, values: &[f32]) {
        let source = Tensor::from_slice(values).to_device(self.params.device());
        tch::no_grad(|| self.params.copy_(&source));
    }
}

pub fn gaussian_log_prob(mean: &Tensor, log_std: &Tensor, actions: &Tensor) -> Tensor {
    let z = (actions - mean) / log_std.exp();
    (z.square() * -0.5 - log_std - 0.5 * LOG_2PI).sum_dim_intlist(-1, false, Kind::Float)
}

#[cfg(test)]
mod tests {
    use super::*;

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
        tch::manual_seed(3);
        let net = ActorCritic::new(arch(), Device::Cpu);
        tch::no_grad(|| net.log_std().copy_(&Tensor::from_slice(&[0.3f32, -0.7])));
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
    fn initial_actions_are_near_zero_and_gradients_reach_every_layer() {
        tch::manual_seed(1);
        let mut net = ActorCritic::new(arch(), Device::Cpu);
        let obs = Tensor::randn([16, 5], (Kind::Float, Device::Cpu));
        assert!(net.mean(&obs).abs().max().double_value(&[]) < 0.1);
        let loss = net.value(&obs).sum(Kind::Float) + net.log_prob(&obs, &Tensor::ones([16, 2], (Kind::Float, Device::Cpu))).sum(Kind::Float);
        net.params.zero_grad();
        loss.backward();
        let grad = net.params.grad();
        for slot in net.layout.policy.iter().chain(&net.layout.value) {
            assert!(slot.weight(&grad).abs().sum(Kind::Float).double_value(&[]) > 0.0, "{slot:?} got no gradient");
        }
    }
}
