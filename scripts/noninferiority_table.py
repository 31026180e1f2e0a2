#!/usr/bin/env python3
"""The non-inferiority table of scripts/noninferiority, from its committed result files: final
return per seed for each arm, the paired difference (fused − libtorch), mean ± sample standard
deviation, and the one-sided 95% lower bound of the mean difference (paired t), as a share of
the libtorch arm's mean. The fused default is non-inferior on a task when that bound lies above
−10%."""

import json
import statistics
import sys
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from paired_stats import one_sided_lower_bound_95  # noqa: E402

MARGIN = -0.10


def main() -> None:
    root = Path(sys.argv[1] if len(sys.argv) > 1 else "results/noninferiority")
    runs = defaultdict(dict)
    for path in sorted(root.glob("*/*.json")):
        r = json.loads(path.read_text())
        runs[r["task"]].setdefault(r["seed"], {})[r["arm"]] = r
    for task, by_seed in sorted(runs.items()):
        paired = {s: arms for s, arms in sorted(by_seed.items()) if {"fused", "libtorch"} <= arms.keys()}
        print(f"### {task}: final return (mean of the last 10 evaluations), 1M env steps\n")
        print("| seed | libtorch | fused | fused − libtorch |")
        print("|---:|---:|---:|---:|")
        for seed, arms in paired.items():
            a, b = arms["libtorch"]["final_return"], arms["fused"]["final_return"]
            print(f"| {seed} | {a:,.1f} | {b:,.1f} | {b - a:+,.1f} |")
        unpaired = sorted(set(by_seed) - set(paired))
        if len(paired) < 2:
            print(f"\n{len(paired)} paired seeds: too few for the test.\n")
            continue
        base = [arms["libtorch"]["final_return"] for arms in paired.values()]
        fused = [arms["fused"]["final_return"] for arms in paired.values()]
        diff = [b - a for a, b in zip(base, fused)]
        n = len(diff)
        mean_diff, sd_diff = statistics.fmean(diff), statistics.stdev(diff)
        bound = one_sided_lower_bound_95(diff)
        base_mean = statistics.fmean(base)
        share = bound / abs(base_mean)
        print(f"| mean ± sd | {base_mean:,.1f} ± {statistics.stdev(base):,.1f} | "
              f"{statistics.fmean(fused):,.1f} ± {statistics.stdev(fused):,.1f} | {mean_diff:+,.1f} ± {sd_diff:,.1f} |")
        verdict = "non-inferior" if share > MARGIN else "NOT shown non-inferior"
        print(f"\n{n} paired seeds; one-sided 95% lower bound of the mean difference (paired t, {n - 1} df): "
              f"{bound:+,.1f}, {share:+.1%} of the libtorch mean: **{verdict}** at the −10% margin.")
        if unpaired:
            print(f"Seeds with one arm only (left out): {unpaired}.")
        print()


if __name__ == "__main__":
    main()
