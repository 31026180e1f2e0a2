"""The paper's own figures, for the sweep's tables to print beside ours: Wang et al., "Learning to
Weight Imperfect Demonstrations", ICML 2021 (the full text is in shared/seeds/).

Its tasks are the -v2 versions, with its own TRPO experts and demonstrations and five seeds, so
its figures give the direction to compare with, not values to match.
"""

# Table 1: "Performance of the learned agent, measured by the final x-position of the agent's
# body. The final x-position of WGAIL, GAIL and 2IWIL is calculated by the average of the last 50
# evaluations." Per method and task: (Stage 1, Stage 2). The paper stars four cells (Walker2d
# Stage 1 GAIL, BC and 2IWIL, Hopper Stage 2 2IWIL): the cells where a baseline is above WGAIL.
TABLE1 = {
    "wgail": {"Ant": (111.81, 182.00), "HalfCheetah": (120.66, 190.17), "Walker2d": (5.29, 18.11), "Hopper": (12.08, 14.54)},
    "gail": {"Ant": (84.50, 113.58), "HalfCheetah": (102.21, 85.33), "Walker2d": (6.66, 10.80), "Hopper": (10.06, 11.81)},
    "bc": {"Ant": (91.49, 135.75), "HalfCheetah": (99.2, 118.15), "Walker2d": (7.61, 12.22), "Hopper": (0.53, 0.95)},
    "drex": {"Ant": (48.63, 63.43), "HalfCheetah": (28.73, 84.57), "Walker2d": (3.10, 9.61), "Hopper": (2.59, 2.17)},
    "trex": {"Ant": (65.08, 9.25), "HalfCheetah": (95.57, 32.70), "Walker2d": (-0.12, -0.46), "Hopper": (5.70, 1.14)},
    "2iwil": {"Ant": (89.03, 130.14), "HalfCheetah": (101.43, 85.94), "Walker2d": (7.63, 11.66), "Hopper": (11.02, 17.54)},
}

# Section 5.1.1, the ablation: "we use w = 1/D_ψ for comparison and we have 82.54 (Stage 1) and
# 155.85 (Stage 2) in Ant-v2 task."
INVERSE_D = {"Ant": (82.54, 155.85)}

# Section 5.1.1, "Multiple Demonstrators" (Stage 3): "We have 172.62 (WGAIL) v.s. 122.96 (GAIL) on
# Ant-v2, 187.58 (WGAIL) v.s. 111.63 (GAIL) on HalfCheetah-v2, 14.43 (WGAIL) v.s. 7.16 (GAIL) on
# Walker2d-v2 and 15.56 (WGAIL) v.s. 14.29 (GAIL) on Hopper-v2."
STAGE3 = {
    "wgail": {"Ant": 172.62, "HalfCheetah": 187.58, "Walker2d": 14.43, "Hopper": 15.56},
    "gail": {"Ant": 122.96, "HalfCheetah": 111.63, "Walker2d": 7.16, "Hopper": 14.29},
}

# Table 2: "The average weight for demonstrations sampled from checkpoint 1-3" (WGAIL, Stage 3).
TABLE2 = {"Ant": {"ckpt1": 0.007, "ckpt2": 0.141, "ckpt3": 0.587}, "HalfCheetah": {"ckpt1": 0.092, "ckpt2": 0.296, "ckpt3": 1.163}}


def _task(task: str) -> str:
    """The paper's task name for one of ours: HalfCheetah-v5 -> HalfCheetah."""
    return task.split("-")[0]


def final_x(task: str, stage: str, method: str):
    """The paper's final x for our cell (task e.g. Hopper-v5, stage e.g. stage2, method as a
    summary names it, e.g. inverse_d), or None."""
    name = _task(task)
    if stage == "stage3":
        return STAGE3.get(method, {}).get(name)
    if stage not in ("stage1", "stage2"):
        return None
    table = INVERSE_D if method in ("inverse-d", "inverse_d") else TABLE1.get(method, {})
    pair = table.get(name)
    return None if pair is None else pair[int(stage[-1]) - 1]


def mean_weights(task: str, stage: str, method: str):
    """The paper's Table 2 (mean weight per checkpoint) for our cell, or None."""
    if stage != "stage3" or method != "wgail":
        return None
    return TABLE2.get(_task(task))
