# Ant-v5's expert settings (scripts/train-experts Ant-v5); the other tasks use CleanRL's
# defaults. With those, Ant earned less at 2M steps than a standing ant (BENCHMARKS.md): 32
# minibatches of 64 per update moved the policy by a median KL of 0.14. Here 16 env copies give
# 4,096 steps per update in 8 minibatches of 512 (median KL 0.017), over 10M steps.
task: Ant-v5
seed: 1
total_steps: 10000000
num_envs: 16
steps_per_env: 256        # 16 × 256 = 4,096 steps per update
minibatch_size: 512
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
log_std_init: -2.0        # the shipped family (2026-12-21); at 0 and −1 its sampled episodes fell (BENCHMARKS.md)
fused_cpu_update: true    # 10M steps in about an hour on 2 cores (BENCHMARKS.md)
eval_interval_steps: 40960
eval_episodes: 5
