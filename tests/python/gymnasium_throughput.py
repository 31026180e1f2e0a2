"""Gymnasium's own env.step throughput, the Python side of scripts/bench-envs.

  gymnasium_throughput.py [--seconds S] TASK ...

Prints one JSON object per line, like the Rust benchmark. Actions are uniform in the action
space, episodes reset when they end: the same loop as crates/envs/benches/env_steps.rs.
"""

import argparse
import json
import time

import gymnasium as gym
import numpy as np


def single(task, seconds):
    env = gym.make(task, disable_env_checker=True)
    rng = np.random.default_rng(0)
    actions = rng.uniform(env.action_space.low, env.action_space.high, size=(1024, env.action_space.shape[0]))
    env.reset(seed=0)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for action in actions:
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
        steps += len(actions)
    return steps / (time.perf_counter() - start)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("tasks", nargs="+")
    parser.add_argument("--seconds", type=float, default=3.0)
    args = parser.parse_args()
    for task in args.tasks:
        rate = single(task, args.seconds)
        print(json.dumps({"impl": "gymnasium", "task": task, "setup": "1 env", "steps_per_s": round(rate)}), flush=True)


if __name__ == "__main__":
    main()
