# WGAIL as the paper's reference code runs it (yunke-wang/WGAIL, mujoco/wgail.py): TRPO with its
# settings (configs/trpo.yaml), the plain discriminator with one Adam step per batch of 5,000,
# 1,000 demonstration pairs drawn at random, weights not normalized, re-estimated every 250k
# steps from 250k until 2M, then frozen. Evaluation as there: 3 episodes every 5,000 steps.
#   wgail train --bag runs/stages/Hopper-v5/stage2 --config configs/paper-faithful.yaml --seed 1 --out runs/faithful/…
# For the learner's part alone, the same with configs/trpo-value-fit.yaml's value fit:
#   --set ppo.minibatch_size=64 --set ppo.epochs=5 --set ppo.learning_rate=0.001 --set ppo.normalize_rewards=true
method: wgail
beta: 1.0
normalize_weights: false
demo_pairs: 1000
schedule:
  warmup_steps: 250000
  interval_steps: 250000
  stop_steps: 2000000
discriminator:
  hidden: [100, 100]
  learning_rate: 0.001
  updates_per_round: 1
  batch_size: 5000
  gradient_penalty: 0.0
ppo:
  algorithm: trpo
  trpo:
    max_kl: 0.01
    damping: 0.1
    cg_iterations: 10
    max_backtracks: 10
    accept_ratio: 0.1
  total_steps: 5000000
  num_envs: 8
  steps_per_env: 625
  minibatch_size: 167
  epochs: 1
  learning_rate: 0.0003
  anneal_learning_rate: false
  gamma: 0.995
  gae_lambda: 0.97
  normalize_advantages: true
  normalize_rewards: false
  hidden: [100, 100]
  env_threads: 2
  eval_interval_steps: 5000
  eval_episodes: 3
  final_evaluations: 50
