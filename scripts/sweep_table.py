#!/usr/bin/env python3
"""Builds the sweep's tables from its runs' summary.json files (scripts/sweep writes them):
final x-position and return per task, stage and method as mean ± std over seeds, and for the
weighted methods the mean weight per source checkpoint and the ROC AUC of the weight for "from
the best checkpoint in this stage"."""

import json
import statistics
import sys
from collections import defaultdict
from pathlib import Path


def spread(values, digits=1):
    values = [v for v in values if v is not None]
    if not values:
        return "-"
    mean = statistics.fmean(values)
    std = statistics.stdev(values) if len(values) > 1 else 0.0
    return f"{mean:,.{digits}f} ± {std:,.{digits}f} (n={len(values)})"


def main() -> None:
    root = Path(sys.argv[1])
    runs = defaultdict(list)
    unfinished = []
    for path in sorted(root.glob("*/stage*/*/summary.json")):
        summary = json.loads(path.read_text())
        if summary.get("stopped_early"):
            unfinished.append(str(path.parent))  # interrupted: the sweep resumes it
            continue
        task, stage, method = path.parts[-4], path.parts[-3], summary["method"]
        runs[(task, stage, method)].append(summary)
    print(f"# Sweep results ({root})\n")
    if unfinished:
        print(f"Left out, unfinished: {', '.join(unfinished)}\n")
    print("| task | stage | method | runs | env steps | final x | final return |")
    print("|---|---|---|---:|---:|---|---|")
    for (task, stage, method), summaries in sorted(runs.items()):
        steps = max(s["env_steps"] for s in summaries)
        print(f"| {task} | {stage} | {method} | {len(summaries)} | {steps:,} | "
              f"{spread([s['final_x'] for s in summaries])} | {spread([s['final_return'] for s in summaries])} |")
    print("\n| task | stage | method | mean weight per checkpoint | ROC AUC (best checkpoint vs rest) |")
    print("|---|---|---|---|---|")
    for (task, stage, method), summaries in sorted(runs.items()):
        if method in ("gail", "bc"):
            continue
        operators = sorted({op for s in summaries for op in s["operators"]})
        weights = ", ".join(f"{op} {spread([s['operators'][op]['mean_weight'] for s in summaries if op in s['operators']], 3)}"
                            for op in operators)
        print(f"| {task} | {stage} | {method} | {weights} | {spread([s.get('best_operator_auc') for s in summaries], 3)} |")


if __name__ == "__main__":
    main()
