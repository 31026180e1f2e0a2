#!/usr/bin/env python3
"""The imitation library's GAIL training throughput on HalfCheetah, the Python side of the
WGAIL-vs-imitation benchmark (scripts/bench-gail runs both sides in one go).

Run it in the benchmark-only venv that scripts/bench-imitation-setup makes:

    scripts/bench-imitation-setup
    .deps/bench-imitation-venv/bin/python scripts/bench-imitation-gail.py --steps 40960 --json

Setup, the trainer's defaults on our side: HalfCheetah-v4 (gymnasium 0.29.1, which imitation
1.0.1 needs, has no v5; the dynamics are the same model), 8 envs in a DummyVecEnv, SB3 2.2.1 PPO
with n_steps=256 per env (8 x 256 = 2,048 env steps per round), batch_size=64, n_epochs=10,
lr 3e-4, gamma 0.99, GAE lambda 0.95, clip 0.2, ent_coef 0, vf_coef 0.5, max_grad_norm 0.5,
separate [64, 64] tanh pi/vf nets; GAIL with demo_batch_size=1024, n_disc_updates_per_round=4,
a BasicRewardNet on (s, a) with [100, 100] tanh hidden layers and a RunningNorm input layer (our
discriminator's size and activation). All on the CPU with torch.set_num_threads(1).

Demonstrations: --demo-episodes episodes of uniformly random actions (6 by default: 6,000 pairs,
the size of bags/halfcheetah-good-poor, which our side reads). What they hold does not change
the work per step: the discriminator draws demo_batch_size pairs from them either way.

What is timed: only gail.train(total_timesteps=--steps), with a monotonic clock: rollouts
(policy forward passes, env steps, the learned reward), discriminator updates and PPO updates,
which is what our trainer's env steps/s also counts. Construction, the demonstrations' rollouts
and imports are left out. The count is the generator's env steps (gen_algo.num_timesteps).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

NUM_ENVS = 8
N_STEPS = 256


def log(msg: str) -> None:
    print(f"bench-imitation-gail: {msg}", file=sys.stderr, flush=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=40_960, help="env steps to train for; default 40960")
    ap.add_argument("--demo-episodes", type=int, default=6, help="random-action demonstration episodes; default 6")
    ap.add_argument("--seed", type=int, default=0, help="seed of the envs and the model; default 0")
    ap.add_argument("--json", action="store_true", help="print one JSON line with the result at the end")
    args = ap.parse_args()
    if args.steps <= 0 or args.demo_episodes <= 0:
        ap.error("--steps and --demo-episodes must be positive")

    import gymnasium as gym
    import imitation
    import mujoco
    import numpy as np
    import stable_baselines3
    import torch
    from imitation.algorithms.adversarial.gail import GAIL
    from imitation.data import rollout
    from imitation.data.wrappers import RolloutInfoWrapper
    from imitation.rewards.reward_nets import BasicRewardNet
    from imitation.util.networks import RunningNorm
    from imitation.util.util import make_vec_env
    from stable_baselines3 import PPO
    from stable_baselines3.ppo import MlpPolicy

    torch.set_num_threads(1)
    env_id = "HalfCheetah-v4"
    log(f"imitation {imitation.__version__}, stable-baselines3 {stable_baselines3.__version__}, "
        f"gymnasium {gym.__version__}, mujoco {mujoco.__version__}, torch {torch.__version__}")
    rng = np.random.default_rng(args.seed)
    venv = make_vec_env(env_id, rng=rng, n_envs=NUM_ENVS, post_wrappers=[lambda env, _: RolloutInfoWrapper(env)])
    demos = rollout.rollout(None, venv, rollout.make_sample_until(min_episodes=args.demo_episodes), rng=rng)
    pairs = sum(len(t.acts) for t in demos)
    log(f"env {env_id}, {NUM_ENVS} envs in DummyVecEnv; {len(demos)} random demonstrations, {pairs} pairs")

    learner = PPO(
        env=venv,
        policy=MlpPolicy,
        n_steps=N_STEPS,
        batch_size=64,
        n_epochs=10,
        learning_rate=3e-4,
        gamma=0.99,
        gae_lambda=0.95,
        clip_range=0.2,
        ent_coef=0.0,
        vf_coef=0.5,
        max_grad_norm=0.5,
        policy_kwargs=dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=torch.nn.Tanh),
        device="cpu",
        seed=args.seed,
        verbose=0,
    )
    reward_net = BasicRewardNet(
        venv.observation_space,
        venv.action_space,
        normalize_input_layer=RunningNorm,
        hid_sizes=(100, 100),
        activation=torch.nn.Tanh,
    )
    gail = GAIL(
        demonstrations=demos,
        demo_batch_size=1024,
        gen_replay_buffer_capacity=NUM_ENVS * N_STEPS,
        n_disc_updates_per_round=4,
        venv=venv,
        gen_algo=learner,
        reward_net=reward_net,
        allow_variable_horizon=True,
    )

    log(f"training for {args.steps} steps ...")
    t0 = time.perf_counter()
    gail.train(total_timesteps=args.steps)
    wall_s = time.perf_counter() - t0
    steps = int(learner.num_timesteps)
    rate = steps / wall_s
    log(f"{steps} env steps in {wall_s:.1f} s: {rate:,.0f} env steps/s")
    if args.json:
        print(json.dumps({"impl": "imitation", "imitation_version": imitation.__version__,
                          "sb3_version": stable_baselines3.__version__, "env": env_id,
                          "steps": steps, "wall_s": wall_s, "env_steps_per_s": rate}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
