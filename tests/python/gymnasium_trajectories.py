"""Records Gymnasium 1.4.0 trajectories for the parity test in tests/tests/gymnasium_parity.rs.

Each episode starts from a stated (qpos, qvel), set with `set_state` after a reset, and applies
a stated action sequence: the Rust environments replay exactly that. Actions reach 1.5x the
control range, so MuJoCo's ctrl clamping and the unclipped control cost are exercised.

  gymnasium_trajectories.py OUT.json [--min-steps 300]
"""

import argparse
import json

import gymnasium as gym
import numpy as np

REWARD_TERMS = {
    "HalfCheetah-v5": ["reward_forward", "reward_ctrl"],
    "Hopper-v5": ["reward_forward", "reward_ctrl", "reward_survive"],
    "Walker2d-v5": ["reward_forward", "reward_ctrl", "reward_survive"],
    "Ant-v5": ["reward_forward", "reward_ctrl", "reward_contact", "reward_survive"],
    "InvertedPendulum-v5": ["reward_survive"],
}
TERMINATING = {"Hopper-v5", "Walker2d-v5", "Ant-v5", "InvertedPendulum-v5"}


def run_episode(env, qpos, qvel, rng, max_steps):
    env.reset(seed=0)
    sim = env.unwrapped
    sim.set_state(qpos, qvel)
    low, high = env.action_space.low, env.action_space.high
    record = {
        "qpos": qpos.tolist(),
        "qvel": qvel.tolist(),
        "initial_observation": sim._get_obs().tolist(),
        "actions": [],
        "steps": [],
    }
    for _ in range(max_steps):
        action = rng.uniform(1.5 * low, 1.5 * high)
        obs, reward, terminated, truncated, info = env.step(action)
        record["actions"].append(action.tolist())
        record["steps"].append({
            "observation": obs.tolist(),
            "reward": float(reward),
            "reward_terms": [float(info[k]) for k in REWARD_TERMS[env.spec.id]],
            "x_position": float(sim.data.qpos[0]),
            "terminated": bool(terminated),
            "truncated": bool(truncated),
        })
        if terminated or truncated:
            break
    return record


def task_episodes(task, min_steps, rng):
    env = gym.make(task, disable_env_checker=True)
    sim = env.unwrapped
    episodes, total, terminated = [], 0, False
    if task == "Ant-v5":
        # Thrown upward: the torso rises past z = 1.0 and the ant turns unhealthy.
        qpos, qvel = sim.init_qpos.copy(), sim.init_qvel.copy()
        qpos[2], qvel[2] = 0.9, 2.5
        episodes.append(run_episode(env, qpos, qvel, rng, 1000))
    if task == "HalfCheetah-v5":
        # One full episode, to the 1000-step truncation.
        env.reset(seed=1)
        episodes.append(run_episode(env, sim.data.qpos.copy(), sim.data.qvel.copy(), rng, 1000))
    for seed in range(2, 200):
        total = sum(len(e["steps"]) for e in episodes)
        terminated = any(e["steps"][-1]["terminated"] for e in episodes)
        if total >= min_steps and (terminated or task not in TERMINATING):
            break
        env.reset(seed=seed)
        episodes.append(run_episode(env, sim.data.qpos.copy(), sim.data.qvel.copy(), rng, 400))
    return episodes


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("out")
    parser.add_argument("--min-steps", type=int, default=300)
    args = parser.parse_args()
    rng = np.random.default_rng(12345)
    result = {task: task_episodes(task, args.min_steps, rng) for task in REWARD_TERMS}
    with open(args.out, "w") as f:
        json.dump(result, f)


if __name__ == "__main__":
    main()
