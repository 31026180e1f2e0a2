//! The RL and WGAIL core on libtorch, with no ROS in it.
//!
//! - [`learner`]: the on-policy learner, updated by [`ppo`], [`fused`] or [`trpo`], on
//!   [`rollout`]s of the vectorized env with a [`reward`] source; [`gail`] is one;
//! - [`host_mlp`]: the CPU kernels that the fused PPO update and the discriminator's
//!   (`gail::host`) share;
//! - [`train`]: the loop around it, with metrics and [`checkpoint`]s that resume exactly;
//! - [`eval`]: the project's one evaluation protocol;
//! - [`policy`]: a trained policy frozen for acting (rollouts, operators, the policy node), and
//!   [`skill`]: one loaded from a checkpoint, checked against a sim's env spec.

pub mod adam;
pub mod bc;
pub mod checkpoint;
pub mod config;
pub mod drex;
pub mod env_threads;
pub mod eval;
pub mod fused;
pub mod gae;
pub mod gail;
pub mod host_mlp;
pub mod inference;
pub mod learner;
pub mod nets;
pub mod normalize;
pub mod policy;
pub mod ppo;
pub mod ppo_loss;
pub mod reward;
pub mod rollout;
pub mod skill;
pub mod train;
pub mod trex;
pub mod trpo;
pub mod two_iwil;
pub mod update;
pub mod vector_env;

pub use tch::Device;

/// Where training runs: the first CUDA device when one is usable, else the CPU.
/// `WGAIL_DEVICE=cpu` forces the CPU.
pub fn training_device() -> Device {
    match std::env::var("WGAIL_DEVICE").as_deref() {
        Ok("cpu") => Device::Cpu,
        _ => Device::cuda_if_available(),
    }
}

/// A one-line description of the libtorch this process runs on.
pub fn torch_summary() -> String {
    let device = training_device();
    format!("libtorch via tch, CUDA available: {}, training device: {device:?}", tch::Cuda::is_available())
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Kind, Tensor};

    #[test]
    fn libtorch_computes_on_the_training_device() {
        let device = training_device();
        let a = Tensor::from_slice(&[1.0f32, 2.0, 3.0, 4.0]).reshape([2, 2]).to_device(device);
        let product = a.matmul(&a).to_device(Device::Cpu).to_kind(Kind::Float);
        assert_eq!(Vec::<f32>::try_from(product.flatten(0, 1)).unwrap(), vec![7.0, 10.0, 15.0, 22.0]);
    }
}
