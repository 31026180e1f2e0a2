#!/usr/bin/env python3
"""Stable-Baselines3 PPO training throughput on HalfCheetah, the Python side of the
Rust-PPO-vs-SB3 benchmark.

Run it in the benchmark-only venv that scripts/bench-sb3-setup makes:

    scripts/bench-sb3-setup
    .deps/bench-sb3-venv/bin/python scripts/bench-sb3-ppo.py --steps 100000 --json

Setup: HalfCheetah-v5 (v4 if the installed gymnasium has no v5; the id used is printed), 8 envs
in a DummyVecEnv (make_vec_env, SB3's default: the envs step one after another in this process),
VecNormalize on observations and rewards, PPO with n_steps=256 per env (8 x 256 = 2,048 env steps
per update), batch_size=64, n_epochs=10, lr 3e-4, gamma 0.99, GAE lambda 0.95, clip 0.2,
ent_coef 0, vf_coef 0.5, max_grad_norm 0.5, MlpPolicy with separate pi/vf nets [64, 64] and tanh,
on the CPU with torch.set_num_threads(--torch-threads) (default 1).

What is timed, and why: only the call to model.learn(total_timesteps=--steps), with a monotonic
clock. That is the whole training loop, rollout collection (policy forward passes, env steps,
VecNormalize) plus the PPO updates (10 epochs of minibatch gradient steps per 2,048 steps), which
is what the Rust PPO's env steps/s also counts. Left out of the time: importing, building the envs
and the model (one-off costs that do not grow with training length), and a short warm-up that
steps the raw envs with random actions and runs one policy forward pass, so that first-call costs
(MuJoCo and torch lazy initialisation, page faults) are not charged to the first rollout. The
warm-up steps the envs before VecNormalize wraps them, so its running statistics start clean, and
learn() resets the envs itself. PPO always collects whole rollouts, so the steps counted are
--steps rounded up to a multiple of 2,048 (model.num_timesteps after learn()); env_steps_per_s is
that count divided by the timed seconds.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

NUM_ENVS = 8
N_STEPS = 256
WARMUP_STEPS = 64  # vector steps of the raw envs (8 x 64 env steps) before timing


def log(msg: str) -> None:
    print(f"bench-sb3-ppo: {msg}", file=sys.stderr, flush=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=100_000,
                    help="env steps to train for (rounded up to a multiple of 2,048); default 100000")
    ap.add_argument("--seed", type=int, default=0, help="seed of the envs and the model; default 0")
    ap.add_argument("--torch-threads", type=int, default=1,
                    help="torch.set_num_threads for the policy and the updates; default 1")
    ap.add_argument("--json", action="store_true", help="print one JSON line with the result at the end")
    args = ap.parse_args()
    if args.steps <= 0:
        ap.error("--steps must be positive")
    if args.torch_threads <= 0:
        ap.error("--torch-threads must be positive")

    import gymnasium as gym
    import mujoco
    import numpy as np
    import stable_baselines3
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    torch.set_num_threads(args.torch_threads)
    env_id = "HalfCheetah-v5" if "HalfCheetah-v5" in gym.envs.registry else "HalfCheetah-v4"
    log(f"stable-baselines3 {stable_baselines3.__version__}, gymnasium {gym.__version__}, "
        f"mujoco {mujoco.__version__}, torch {torch.__version__} ({torch.get_num_threads()} thread(s))")
    log(f"env {env_id}, {NUM_ENVS} envs in DummyVecEnv, n_steps {N_STEPS} "
        f"({NUM_ENVS * N_STEPS} env steps per update), seed {args.seed}")

    # Construction: not timed.
    raw_env = make_vec_env(env_id, n_envs=NUM_ENVS, seed=args.seed, vec_env_cls=DummyVecEnv)

    # Warm-up of the raw envs (before VecNormalize, so its statistics are not touched): not timed.
    raw_env.reset()
    rng = np.random.default_rng(args.seed)
    low, high = raw_env.action_space.low, raw_env.action_space.high
    for _ in range(WARMUP_STEPS):
        raw_env.step(rng.uniform(low, high, size=(NUM_ENVS, *low.shape)).astype(np.float32))

    gamma = 0.99
    env = VecNormalize(raw_env, norm_obs=True, norm_reward=True, gamma=gamma)
    model = PPO(
        "MlpPolicy",
        env,
        n_steps=N_STEPS,
        batch_size=64,
        n_epochs=10,
        learning_rate=3e-4,
        gamma=gamma,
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
    # One deterministic policy forward pass (warms torch up; draws no random numbers): not timed.
    obs = env.observation_space.sample()[None].repeat(NUM_ENVS, axis=0)
    model.predict(obs, deterministic=True)

    updates = math.ceil(args.steps / (NUM_ENVS * N_STEPS))
    log(f"training for {args.steps} steps ({updates} updates) ...")
    t0 = time.perf_counter()
    model.learn(total_timesteps=args.steps, progress_bar=False)
    wall_s = time.perf_counter() - t0

    steps = int(model.num_timesteps)
    rate = steps / wall_s
    env.close()
    log(f"{steps} env steps in {wall_s:.2f} s: {rate:,.0f} env steps/s")
    if args.json:
        print(json.dumps({
            "impl": "sb3",
            "sb3_version": stable_baselines3.__version__,
            "gymnasium_version": gym.__version__,
            "env_id": env_id,
            "num_envs": NUM_ENVS,
            "n_steps": N_STEPS,
            "steps": steps,
            "wall_s": round(wall_s, 3),
            "env_steps_per_s": round(rate, 1),
            "mujoco_version": mujoco.__version__,
            "torch_version": torch.__version__,
            "torch_threads": args.torch_threads,
            "seed": args.seed,
        }), flush=True)
    else:
        print(f"sb3 PPO {env_id}: {steps} env steps in {wall_s:.2f} s = {rate:,.0f} env steps/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
