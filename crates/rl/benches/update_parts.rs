//! The cost of one PPO minibatch step (batch 64, HalfCheetah's sizes, 64×64 tanh MLPs), with our
//! hand-written gradient beside the same loss through libtorch's autograd and its Adam, in one
//! run, and the fused step without libtorch. `cargo bench -p wgail-rl --bench update_parts`

use std::time::Instant;

use tch::nn::{Module, OptimizerConfig};
use tch::{nn, Device, Kind, Tensor};
use wgail_rl::adam::{clip_grad_norm, Adam};
use wgail_rl::config::PpoConfig;
use wgail_rl::fused::{AdamSettings, FusedPpo, MinibatchRows, OptimizerState, StepSettings};
use wgail_rl::nets::{gaussian_log_prob, ActorCritic, Architecture};
use wgail_rl::ppo_loss::{loss_and_gradient, Minibatch};

fn time(label: &str, iterations: u32, mut f: impl FnMut()) -> f64 {
    for _ in 0..iterations / 10 {
        f();
    }
    let start = Instant::now();
    for _ in 0..iterations {
        f();
    }
    let micros = start.elapsed().as_secs_f64() * 1e6 / iterations as f64;
    println!("{label:<58} {micros:>8.1} µs");
    micros
}

fn mlp(root: nn::Path, sizes: &[i64]) -> nn::Sequential {
    let mut seq = nn::seq();
    for (i, pair) in sizes.windows(2).enumerate() {
        seq = seq.add(nn::linear(&root / i, pair[0], pair[1], Default::default()));
        if i + 2 < sizes.len() {
            seq = seq.add_fn(|x| x.tanh());
        }
    }
    seq
}

fn main() {
    tch::set_num_threads(1);
    tch::manual_seed(0);
    let (obs_dim, act_dim, rows) = (17, 6, 64);
    let f = (Kind::Float, Device::Cpu);
    let batch = Minibatch {
        observations: Tensor::randn([rows, obs_dim], f),
        actions: Tensor::randn([rows, act_dim], f),
        old_log_probs: Tensor::randn([rows], f) - 8.0,
        advantages: Tensor::randn([rows], f),
        returns: Tensor::randn([rows], f),
        old_values: Tensor::randn([rows], f),
    };
    let coefficients = PpoConfig::default().loss_coefficients();
    let iterations = 3000;

    let mut net = ActorCritic::new(
        Architecture { observation_dim: obs_dim as usize, action_dim: act_dim as usize, hidden: vec![64, 64] },
        Device::Cpu,
        &mut rand::SeedableRng::seed_from_u64(0),
    );
    let mut adam = Adam::new(&net.params, 1e-5);
    let ours = time("hand gradient: loss + backward + clip + Adam", iterations, || {
        loss_and_gradient(&mut net, &batch, &coefficients);
        let _ = clip_grad_norm(&mut net.grad, 0.5);
        adam.step(&mut net.params, &net.grad, 1e-4);
    });

    time("  of which: forward of both networks", iterations, || {
        let _ = net.forward(&batch.observations);
    });
    time("  of which: loss and gradient", iterations, || {
        loss_and_gradient(&mut net, &batch, &coefficients);
    });
    time("  of which: gradient clipping", iterations, || {
        let _ = clip_grad_norm(&mut net.grad, 0.5);
    });
    time("  of which: Adam", iterations, || adam.step(&mut net.params, &net.grad, 1e-4));

    let vs = nn::VarStore::new(Device::Cpu);
    let policy = mlp(vs.root() / "pi", &[obs_dim, 64, 64, act_dim]);
    let value = mlp(vs.root() / "v", &[obs_dim, 64, 64, 1]);
    let log_std = vs.root().zeros("log_std", &[act_dim]);
    let mut optimizer = nn::Adam::default().eps(1e-5).build(&vs, 1e-4).unwrap();
    let autograd = time("autograd: same loss + backward + clip + libtorch Adam", iterations, || {
        let log_ratio =
            gaussian_log_prob(&policy.forward(&batch.observations), &log_std, &batch.actions) - &batch.old_log_probs;
        let ratio = log_ratio.exp();
        let adv = (&batch.advantages - batch.advantages.mean(Kind::Float)) / (batch.advantages.std(true) + 1e-8);
        let pg = (-&adv * &ratio).maximum(&(-&adv * ratio.clamp(0.8, 1.2))).mean(Kind::Float);
        let v = value.forward(&batch.observations).squeeze_dim(-1);
        let v_clipped = &batch.old_values + (&v - &batch.old_values).clamp(-0.2, 0.2);
        let v_loss =
            (&v - &batch.returns).square().maximum(&(v_clipped - &batch.returns).square()).mean(Kind::Float) * 0.5;
        let loss = pg + v_loss * 0.5;
        optimizer.zero_grad();
        loss.backward();
        optimizer.clip_grad_norm(0.5);
        optimizer.step();
    });
    println!("hand gradient speed-up: {:.2}x", autograd / ours);

    // The same step on host buffers, without libtorch.
    let host = wgail_rl::fused::host_rows(&batch);
    let rows_of = MinibatchRows {
        observations: &host[0],
        actions: &host[1],
        old_log_probs: &host[2],
        advantages: &host[3],
        returns: &host[4],
        old_values: &host[5],
    };
    let mut fused = FusedPpo::new(net.layout.clone(), obs_dim as usize, act_dim as usize);
    let (mut params, mut first_moment, mut second_moment, mut steps) =
        (net.params_to_vec(), vec![0.0; net.layout.len as usize], vec![0.0; net.layout.len as usize], 0);
    let adam = AdamSettings { learning_rate: 1e-4, beta1: 0.9, beta2: 0.999, epsilon: 1e-5 };
    let settings = StepSettings { max_grad_norm: 0.5, adam };
    let fused_step = time("fused (no libtorch): loss + backward + clip + Adam", iterations, || {
        let mut state = OptimizerState {
            params: &mut params,
            first_moment: &mut first_moment,
            second_moment: &mut second_moment,
            steps: &mut steps,
        };
        fused.step(&mut state, &rows_of, &coefficients, &settings);
    });
    time("  of which: loss and gradient", iterations, || {
        fused.loss_and_gradient(&params, &rows_of, &coefficients);
    });
    println!("fused speed-up over the hand gradient on libtorch: {:.2}x", ours / fused_step);

    // Rollouts act on one observation at a time.
    let (snapshot, _) = net.policy_snapshot();
    let observation: Vec<f32> = (0..obs_dim).map(|i| (i as f32 * 0.37).sin()).collect();
    let rollout_nalgebra = time("rollout inference, 1 observation: nalgebra copy", 20_000, || {
        std::hint::black_box(snapshot.forward(std::hint::black_box(&observation)));
    });
    let single = Tensor::from_slice(&observation).view([1, obs_dim]);
    let rollout_tch = time("rollout inference, 1 observation: libtorch", 20_000, || {
        let _ = std::hint::black_box(net.mean(&single));
    });
    println!("nalgebra inference speed-up: {:.1}x", rollout_tch / rollout_nalgebra);
}
