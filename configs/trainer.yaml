# The trainer's defaults (wgail train --config configs/trainer.yaml), every field spelled out.
# A test checks that this file equals TrainerConfig::default(); copy it to change a run.
method: wgail              # wgail | gail | inverse_d | given_confidence | 2iwil | bc
beta: 1.0                  # Eq. 19's β (the reference code's default)
normalize_weights: true    # rescale the weights to mean 1 after each estimation
weight_pooling: pair       # pair (the paper's) | demonstration: each pair its demonstration's mean log-weight
average_estimates: false   # true: weights from the mean of every estimation's log-weights so far
first_estimate_from_d: false # true: WGAIL's first estimate is w = 1/D, then Eq. 19 from the second
schedule:                  # in env steps: w = 1 until warmup, then every interval, until stop
  warmup_steps: 100000
  interval_steps: 100000
  stop_steps: 1000000
demo_pairs: null           # a number: train on a random subset of that many pairs (the reference code's 1000)
two_iwil:                  # 2IWIL (method 2iwil): confidences known for a share of the pairs
  labelled_fraction: 0.2   # the reference code's --prior, which it reads but never defines
  iterations: 25000        # the classifier's Adam steps (the reference code's)
trex:                      # T-REX (method trex): a reward from snippets ranked by confidence
  models: 5                # reward nets in the ensemble (T-REX's MuJoCo runs)
  pairs: 5000              # snippet pairs (D-REX's; T-REX's 10000)
  snippet_steps: 40
  iterations: 3000         # Adam steps per net (D-REX's; T-REX's 10000)
  batch_pairs: 64
  learning_rate: 0.0001
  l2: 0.01                 # weight of the nets' squared parameters in the loss
  hidden: [256, 256]
  validation_fraction: 0.2 # pairs held out to report each net's ranking accuracy
  control_cost_weight: null # PPO's reward is the learned one less this times |a|² (null: the task's own weight)
  standardize_observations: true # by the demonstrations' statistics (false: raw, as the reference codes)
  include_action: false    # the nets see the action too (the WGAIL authors' T-REX baseline does)
  center_rewards: false    # PPO's reward less its running mean over the agent's steps (D-REX's code does)
drex:                      # D-REX (method drex): T-REX on a BC policy's noisy rollouts (BC: bc below)
  noise_levels: [0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6, 0.65, 0.7, 0.75, 0.8, 0.85, 0.9, 0.95]
  episodes_per_level: 5    # each a full episode, ε-greedy: a uniform random action with probability ε
  min_noise_gap: 0.3       # snippet pairs only from levels at least this far apart
  trex:                    # the D-REX code's settings: 3 nets, 50-step snippets
    models: 3
    pairs: 5000
    snippet_steps: 50
    iterations: 3000
    batch_pairs: 64
    learning_rate: 0.0001
    l2: 0.01
    hidden: [256, 256]
    validation_fraction: 0.2
    control_cost_weight: null
    standardize_observations: true
    include_action: false
    center_rewards: true     # as the D-REX code's MuJoCo runs
discriminator:             # D(s, a): tanh MLP on (s, a) scaled by the demonstrations' statistics
  hidden: [100, 100]
  learning_rate: 0.001
  updates_per_round: 4     # discriminator steps per rollout
  batch_size: 1024         # agent and demonstration pairs per step
  gradient_penalty: 10.0   # λ of a WGAN-GP penalty on D, as DAC's (0: the paper's plain D; RESULTS.md)
  fused_cpu_update: true   # D's steps and reward without libtorch on the CPU (false: on libtorch)
ppo:
  task: HalfCheetah-v5
  seed: 1
  total_steps: 1000000
  num_envs: 8
  steps_per_env: 256       # 8 × 256 = 2,048 steps per update
  minibatch_size: 64
  epochs: 10
  learning_rate: 0.0003
  anneal_learning_rate: true
  gamma: 0.99
  gae_lambda: 0.95
  clip_coef: 0.2
  clip_value_loss: true
  entropy_coef: 0.0
  value_coef: 0.5
  max_grad_norm: 0.5
  normalize_advantages: true
  normalize_rewards: true
  hidden: [64, 64]
  adam_epsilon: 0.00001
  env_threads: 2
  choose_env_threads: true # step on 1 of them where the steps measure that faster (a busy machine)
  fused_cpu_update: true   # the PPO update without libtorch on the CPU (false: on libtorch; BENCHMARKS.md)
  eval_interval_steps: 5000 # the paper's evaluation: 3 episodes every 5,000 steps (at the first
  eval_episodes: 3          # round past each multiple), the run's figure the mean of the last 50
  final_evaluations: 50
  early_eval_interval_steps: null # e.g. 50000: before the last 50's window, evaluate only this often (same figure)
bc:                        # behavior cloning (method: bc)
  epochs: 50
  batch_size: 64
  learning_rate: 0.001
  max_grad_norm: 0.5
checkpoint_interval_steps: 100000
publish_period_s: 5.0      # /wgail/demo_weights also goes out at least this often
