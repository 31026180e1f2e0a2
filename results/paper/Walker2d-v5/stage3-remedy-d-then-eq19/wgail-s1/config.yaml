method: wgail
beta: 1.0
normalize_weights: true
weight_pooling: pair
average_estimates: false
first_estimate_from_d: true
schedule:
  warmup_steps: 100000
  interval_steps: 100000
  stop_steps: 1000000
two_iwil:
  labelled_fraction: 0.2
  iterations: 25000
trex:
  models: 5
  pairs: 5000
  snippet_steps: 40
  iterations: 3000
  batch_pairs: 64
  learning_rate: 0.0001
  l2: 0.01
  hidden:
  - 256
  - 256
  validation_fraction: 0.2
  control_cost_weight: null
  standardize_observations: true
  include_action: false
  center_rewards: false
drex:
  noise_levels:
  - 0.0
  - 0.05
  - 0.1
  - 0.15
  - 0.2
  - 0.25
  - 0.3
  - 0.35
  - 0.4
  - 0.45
  - 0.5
  - 0.55
  - 0.6
  - 0.65
  - 0.7
  - 0.75
  - 0.8
  - 0.85
  - 0.9
  - 0.95
  episodes_per_level: 5
  min_noise_gap: 0.3
  trex:
    models: 3
    pairs: 5000
    snippet_steps: 50
    iterations: 3000
    batch_pairs: 64
    learning_rate: 0.0001
    l2: 0.01
    hidden:
    - 256
    - 256
    validation_fraction: 0.2
    control_cost_weight: null
    standardize_observations: true
    include_action: false
    center_rewards: true
demo_pairs: null
discriminator:
  hidden:
  - 100
  - 100
  learning_rate: 0.001
  updates_per_round: 4
  batch_size: 1024
  gradient_penalty: 10.0
  fused_cpu_update: true
ppo:
  algorithm: ppo
  trpo:
    max_kl: 0.01
    damping: 0.1
    cg_iterations: 10
    max_backtracks: 10
    accept_ratio: 0.1
  task: Walker2d-v5
  seed: 1
  total_steps: 1000000
  num_envs: 8
  steps_per_env: 256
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
  hidden:
  - 64
  - 64
  log_std_init: 0.0
  adam_epsilon: 0.00001
  env_threads: 1
  choose_env_threads: true
  fused_cpu_update: true
  eval_interval_steps: 5000
  early_eval_interval_steps: 50000
  eval_episodes: 3
  final_evaluations: 50
bc:
  epochs: 50
  batch_size: 64
  learning_rate: 0.001
  max_grad_norm: 0.5
checkpoint_interval_steps: 100000
publish_period_s: 5.0
