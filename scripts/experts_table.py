#!/usr/bin/env python3
"""The skills table of BENCHMARKS.md, from experts.json files (shipped or candidate families).

    python3 scripts/experts_table.py experts/*/experts.json [CANDIDATES_DIR/*/experts.json]

Rows: each skill's 20 sampled episodes (mean ± sample sd of final x and return, the lowest
episode's final x, its share of ckpt3), beside the paper's TRPO expert (Table 1, final x) and CleanRL's PPO (v4 return, 1M steps).
Files picked before the rules (no "picked_by") are skipped.
"""
import json
import os
import statistics
import sys

PAPER_EXPERT_X = {"Ant-v5": 177.93, "HalfCheetah-v5": 195.79, "Walker2d-v5": 24.71, "Hopper-v5": 18.63}
# CleanRL's published PPO returns at 1M steps on the v4 tasks (3 seeds, during training).
CLEANRL_RETURN = {"HalfCheetah-v5": "1,443 ± 46", "Hopper-v5": "2,383 ± 272", "Walker2d-v5": "2,288 ± 572"}

print("| task | family | skill | trained env steps | final x | lowest episode | of ckpt3 | return | paper's expert (final x) | CleanRL PPO (return) |")
print("|---|---|---|---:|---:|---:|---:|---:|---:|---:|")
for path in sys.argv[1:]:
    picks = json.load(open(path))
    if "picked_by" not in picks:
        continue
    shipped = os.path.normpath(path).startswith("experts" + os.sep)
    family = "shipped" if shipped else f"candidate {os.path.basename(os.path.dirname(path))}"
    for skill in picks["skills"]:
        xs, rs = skill["final_x"], skill["returns"]
        best = skill["name"] == "ckpt3"
        paper = PAPER_EXPERT_X.get(picks["task"], "") if best else ""
        cleanrl = CLEANRL_RETURN.get(picks["task"], "") if best else ""
        print(f"| {picks['task']} | {family} | {skill['name']} | {skill['env_steps']:,} "
              f"| {statistics.fmean(xs):.2f} ± {statistics.stdev(xs):.2f} | {min(xs):.2f} "
              f"| {100 * skill['share_of_best_final_x']:.0f}% "
              f"| {statistics.fmean(rs):,.1f} ± {statistics.stdev(rs):,.1f} | {paper} | {cleanrl} |")
