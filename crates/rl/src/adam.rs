//! Adam on one flat parameter tensor, with moments we own so a checkpoint can hold them.
//! The arithmetic is PyTorch's `torch.optim.Adam` (non-fused, no weight decay, no amsgrad).

use tch::{Kind, Tensor};

pub struct Adam {
    pub beta1: f64,
    pub beta2: f64,
    pub epsilon: f64,
    /// First and second moment estimates, shaped like the parameters.
    pub first_moment: Tensor,
    pub second_moment: Tensor,
    /// Steps taken, for the bias corrections.
    pub steps: u64,
}

impl Adam {
    pub fn new(params: &Tensor, epsilon: f64) -> Adam {
        Adam {
            beta1: 0.9,
            beta2: 0.999,
            epsilon,
            first_moment: params.zeros_like().detach(),
            second_moment: params.zeros_like().detach(),
            steps: 0,
        }
    }

    /// One step on `params` from `grad`.
    pub fn step(&mut self, params: &mut Tensor, grad: &Tensor, learning_rate: f64) {
        self.steps += 1;
        let bias_correction1 = 1.0 - self.beta1.powi(self.steps as i32);
        let bias_correction2_sqrt = (1.0 - self.beta2.powi(self.steps as i32)).sqrt();
        tch::no_grad(|| {
            let _ = self.first_moment.lerp_(grad, 1.0 - self.beta1);
            let _ = self.second_moment.lerp_(&grad.square(), 1.0 - self.beta2);
            let denominator = self.second_moment.sqrt() / bias_correction2_sqrt + self.epsilon;
            let _ = params.g_sub_(&(&self.first_moment / denominator * (learning_rate / bias_correction1)));
        });
    }
}

/// Scales the gradient so its global L2 norm is at most `max_norm`, as
/// `torch.nn.utils.clip_grad_norm_`; returns the norm before clipping. No host sync is needed.
pub fn clip_grad_norm(grad: &mut Tensor, max_norm: f64) -> Tensor {
    let norm = grad.norm();
    let scale = (max_norm / (&norm + 1e-6)).clamp_max(1.0);
    tch::no_grad(|| {
        let _ = grad.g_mul_(&scale);
    });
    norm.to_kind(Kind::Float)
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{nn, nn::OptimizerConfig, Device};

    #[test]
    fn matches_libtorchs_adam_step_for_step() {
        let start = Tensor::from_slice(&[0.5f32, -1.5, 2.0, 0.0]);
        let target = Tensor::from_slice(&[1.0f32, 1.0, -1.0, 3.0]);
        let loss_of =
            |p: &Tensor| (p - &target).square().sum(Kind::Float) + p.pow_tensor_scalar(4).sum(Kind::Float) * 0.1;

        let mut ours = start.copy().set_requires_grad(true);
        let mut adam = Adam::new(&ours, 1e-5);

        let vs = nn::VarStore::new(Device::Cpu);
        let mut theirs = vs.root().var_copy("p", &start);
        let mut reference = nn::Adam::default().eps(1e-5).build(&vs, 3e-2).unwrap();

        for _ in 0..50 {
            ours.zero_grad();
            loss_of(&ours).backward();
            let grad = ours.grad();
            adam.step(&mut ours, &grad, 3e-2);
            reference.zero_grad();
            loss_of(&theirs).backward();
            reference.step();
        }
        let difference = (&ours - &theirs).abs().max().double_value(&[]);
        assert!(difference < 1e-6, "our Adam drifted from libtorch's by {difference}");
        theirs.zero_grad();
    }

    #[test]
    fn clipping_caps_the_global_norm_and_leaves_small_gradients_alone() {
        let params = Tensor::from_slice(&[3.0f32, 4.0]).set_requires_grad(true);
        (&params * &params * 0.5).sum(Kind::Float).backward(); // gradient = params, norm 5
        let mut grad = params.grad();
        let norm = clip_grad_norm(&mut grad, 0.5);
        assert!((norm.double_value(&[]) - 5.0).abs() < 1e-6);
        assert!((params.grad().norm().double_value(&[]) - 0.5).abs() < 1e-5, "clipped in place");
        let norm = clip_grad_norm(&mut grad, 10.0);
        assert!((norm.double_value(&[]) - 0.5).abs() < 1e-5, "a small gradient is unchanged");
    }
}
