//! Behavior cloning, the baseline that ignores the environment: maximum likelihood of the
//! demonstrated actions under the Gaussian policy, `min −mean log π(a|s)`, with the policy's
//! observation statistics set from the demonstrations.

use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use tch::{Kind, Tensor};

use crate::adam::{clip_grad_norm, Adam};
use crate::gail::Demonstrations;
use crate::nets::ActorCritic;
use crate::normalize::ObservationNormalizer;

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BcConfig {
    pub epochs: usize,
    pub batch_size: usize,
    pub learning_rate: f64,
    pub max_grad_norm: f64,
}

impl Default for BcConfig {
    fn default() -> Self {
        BcConfig { epochs: 50, batch_size: 64, learning_rate: 1e-3, max_grad_norm: 0.5 }
    }
}

/// Trains the policy part of `net` on `demos`; returns the mean negative log-likelihood of
/// each epoch. The value net is left alone.
pub fn behavior_cloning(
    net: &mut ActorCritic,
    normalizer: &mut ObservationNormalizer,
    demos: &Demonstrations,
    config: &BcConfig,
    rng: &mut ChaCha8Rng,
) -> Vec<f64> {
    let raw: Vec<f64> = demos.observations.iter().map(|&x| x as f64).collect();
    normalizer.stats = crate::normalize::RunningMeanStd::new(demos.observation_dim);
    normalizer.stats.update(&raw);
    let device = net.params.device();
    let observations =
        Tensor::from_slice(&normalizer.normalize(&raw)).view([-1, demos.observation_dim as i64]).to_device(device);
    let actions = demos.action_tensor(device);
    let mut adam = Adam::new(&net.params, 1e-8);
    let mut order: Vec<i64> = (0..demos.len() as i64).collect();
    let mut losses = Vec::with_capacity(config.epochs);
    for _ in 0..config.epochs {
        order.shuffle(rng);
        let index = Tensor::from_slice(&order).to_device(device);
        let (obs, act) = (observations.index_select(0, &index), actions.index_select(0, &index));
        let mut total = Tensor::zeros([], (Kind::Float, device));
        let mut batches = 0;
        for start in (0..demos.len()).step_by(config.batch_size) {
            let size = config.batch_size.min(demos.len() - start) as i64;
            let (o, a) = (obs.narrow(0, start as i64, size), act.narrow(0, start as i64, size));
            tch::no_grad(|| {
                let forward = net.forward(&o);
                let std = net.log_std().exp();
                let z = (&a - &forward.mean) / &std;
                let nll = -crate::nets::gaussian_log_prob(&forward.mean, net.log_std(), &a).mean(Kind::Float);
                // ∂(−mean log π)/∂μ = −z/σ / B and ∂/∂log σ = (1 − z²) summed / B.
                let rows = size as f64;
                let d_mean = -(&z / &std) / rows;
                let d_log_std = (-(z.square() - 1.0)).sum_dim_intlist(0, false, Kind::Float) / rows;
                net.backward(&forward, d_mean, &d_log_std, forward.value.zeros_like());
                let _ = clip_grad_norm(&mut net.grad, config.max_grad_norm);
                adam.step(&mut net.params, &net.grad, config.learning_rate);
                total += nll;
            });
            batches += 1;
        }
        losses.push(total.double_value(&[]) / batches as f64);
    }
    losses
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gail::DemoInfo;
    use crate::nets::Architecture;
    use rand::SeedableRng;

    #[test]
    fn cloning_recovers_a_linear_expert() {
        // The expert's action is a fixed linear map of the state; BC should fit it closely.
        tch::set_num_threads(1);
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let states = Tensor::randn([2000, 3], (Kind::Float, tch::Device::Cpu)) * 2.0 + 1.0;
        let map = Tensor::from_slice(&[0.5f32, -0.3, 0.2, 0.1, 0.4, -0.2]).view([3, 2]);
        let actions = states.mm(&map).tanh();
        let demos = Demonstrations {
            observation_dim: 3,
            action_dim: 2,
            observations: Vec::<f32>::try_from(states.flatten(0, -1)).unwrap(),
            actions: Vec::<f32>::try_from(actions.flatten(0, -1)).unwrap(),
            demo_of_pair: vec![0; 2000],
            demos: vec![DemoInfo { demo_id: "a".into(), operator_name: "expert".into(), confidence: None }],
        };
        let mut net = ActorCritic::new(
            Architecture { observation_dim: 3, action_dim: 2, hidden: vec![32, 32] },
            tch::Device::Cpu,
            &mut rng,
        );
        let mut normalizer = ObservationNormalizer::new(3);
        let losses = behavior_cloning(
            &mut net,
            &mut normalizer,
            &demos,
            &BcConfig { epochs: 30, ..BcConfig::default() },
            &mut rng,
        );
        assert!(losses.last().unwrap() < &(losses[0] - 1.0), "NLL did not fall: {losses:?}");
        let raw: Vec<f64> = demos.observations.iter().map(|&x| x as f64).collect();
        let obs = Tensor::from_slice(&normalizer.normalize(&raw)).view([-1, 3]);
        let error = (net.mean(&obs) - &actions).abs().mean(Kind::Float).double_value(&[]);
        assert!(error < 0.05, "mean action error {error}");
    }
}
