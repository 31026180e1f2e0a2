# HalfCheetah-v5's expert settings (scripts/train-experts HalfCheetah-v5): rl-baselines3-zoo's
# tuned PPO for HalfCheetah (hyperparams/ppo.yml), with tanh layers where the zoo has ReLU.
# With CleanRL's defaults the experts flipped onto the back or stood still, episode by episode,
# and the best reached a final x of 114 (BENCHMARKS.md). A small initial spread (log-std −2)
# and many small steps on each rollout learn an upright gait.
task: HalfCheetah-v5
seed: 1
total_steps: 1000000
num_envs: 1
steps_per_env: 512
minibatch_size: 64
epochs: 20
learning_rate: 0.000020633
anneal_learning_rate: false
gamma: 0.98
gae_lambda: 0.92
clip_coef: 0.1
clip_value_loss: false
entropy_coef: 0.000401762
value_coef: 0.58096
max_grad_norm: 0.8
normalize_advantages: true
normalize_rewards: true
hidden: [256, 256]
log_std_init: -2.0
adam_epsilon: 0.00001
env_threads: 1
fused_cpu_update: true
eval_interval_steps: 20480
eval_episodes: 5
