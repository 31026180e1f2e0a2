#!/usr/bin/env python3
"""Eq. 19's two terms at the sweep's checkpoints (RESULTS.md, "Why the weights go backwards").

`collect` opens each finished GAIL-type run of the sweep at three checkpoints (the first
re-estimation at 100k steps, the middle, the end) with the `eq19_terms` example
(`wgail_experiment::eq19`), and keeps one line per checkpoint in OUT: each term's per-pair AUC for the most confident operator against
the rest, each term's spread over the pairs (sample SD), and their per-pair correlation.
Opening a checkpoint changes nothing in the run. `table` prints what the lines say, per run and
per cell, from the committed file alone.

    cargo build --release -p wgail-experiment --example eq19_terms
    python3 scripts/eq19_probe.py collect [RUNS=runs/paper] [OUT=results/paper/eq19_terms.jsonl]
    python3 scripts/eq19_probe.py table [OUT]
"""

import json
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from paired_stats import mean_sd_ci  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "target" / "release" / "examples" / "eq19_terms"
DEFAULT_OUT = ROOT / "results" / "paper" / "eq19_terms.jsonl"
METHODS = ("wgail", "gail", "inverse-d", "2iwil")
STEPS = (100352, 501760, 1001472)  # the checkpoints nearest 100k, 500k and 1M steps


def collect(runs: Path, out: Path):
    if not EXAMPLE.exists():
        sys.exit(f"eq19_probe: {EXAMPLE} is missing; build it: cargo build --release -p wgail-experiment --example eq19_terms")
    done = {(r["run"], r["env_steps"]) for r in read(out)} if out.exists() else set()
    for summary in sorted(runs.glob("*/stage[123]/*-s*/summary.json")):
        run = summary.parent
        figures = json.loads(summary.read_text())
        method = run.name.rsplit("-s", 1)[0]
        if method not in METHODS or figures.get("stopped_early"):
            continue
        name = str(run.relative_to(runs))
        task, stage = run.parent.parent.name, run.parent.name
        bag = ROOT / "runs" / "stages" / task / stage
        for steps in STEPS:
            checkpoint = run / "checkpoints" / f"step-{steps:09d}"
            if (name, steps) in done or not checkpoint.is_dir():
                continue
            printed = subprocess.run(
                [str(EXAMPLE), "--json", str(checkpoint), str(bag)], capture_output=True, text=True, check=True
            ).stdout
            terms = json.loads(printed.splitlines()[-1])
            auc = terms["auc"] or {}
            line = {
                "run": name, "task": task, "stage": stage, "method": method, "env_steps": steps,
                "auc_log_pi": auc.get("log_pi"), "auc_neg_logit_d": auc.get("neg_logit_d"), "auc_log_w": auc.get("log_w"),
                "sd_log_pi": terms["sd_log_pi"], "sd_neg_logit_d": terms["sd_neg_logit_d"],
                "correlation": terms["correlation"],
                "run_final_weight_auc": figures.get("best_operator_auc"), "run_final_x": figures["final_x"],
            }
            with out.open("a") as f:
                f.write(json.dumps(line) + "\n")
            print(f"{name} at {steps}: AUC log π {line['auc_log_pi']}, −logit D {line['auc_neg_logit_d']}", flush=True)


def read(path: Path):
    return [json.loads(line) for line in path.open()]


def cell(values, digits=2):
    values = [v for v in values if v is not None]
    if len(values) < 2:
        return "-" if not values else f"{values[0]:.{digits}f} (1)"
    mean, sd, _ = mean_sd_ci(values)
    return f"{mean:.{digits}f} ± {sd:.{digits}f} ({len(values)})"


def table(path: Path):
    lines = read(path)
    cells = defaultdict(list)
    for line in lines:
        cells[(line["task"], line["stage"], line["method"], line["env_steps"])].append(line)
    print("Means over seeds ± sample SD (seeds); AUC for the most confident operator's pairs against the rest.\n")
    print("| task | stage | method | step | AUC of log π_θ | AUC of −logit D | AUC of log w | SD of log π_θ (nats) | SD of −logit D (nats) | r(log π_θ, −logit D) |")
    print("|---|---|---|---:|---:|---:|---:|---:|---:|---:|")
    for (task, stage, method, steps), rows in sorted(cells.items()):
        figures = [cell([r[k] for r in rows], 3 if k.startswith("auc") else 2) for k in
                   ("auc_log_pi", "auc_neg_logit_d", "auc_log_w", "sd_log_pi", "sd_neg_logit_d", "correlation")]
        print(f"| {task} | {stage} | {method} | {steps // 1000}k | " + " | ".join(figures) + " |")
    # At 100k steps a run of WGAIL, GAIL or w = 1/D is still in its warm-up's state, the same
    # for the three at one seed, so the counts below take WGAIL's runs alone.
    wgail = [line for line in lines if line["method"] == "wgail"]
    first = [r for r in wgail if r["env_steps"] == STEPS[0]]
    last = [r for r in wgail if r["env_steps"] == STEPS[-1]]
    right = lambda rows, key: sum(r[key] is not None and r[key] > 0.5 for r in rows)  # noqa: E731
    print(f"\nWGAIL's runs at their first re-estimation ({STEPS[0] // 1000}k steps): −logit D ranks right (AUC > 0.5) "
          f"in {right(first, 'auc_neg_logit_d')} of {len(first)}, log π_θ in {right(first, 'auc_log_pi')}, log w in "
          f"{right(first, 'auc_log_w')}; the two terms are negatively correlated over the pairs in "
          f"{sum(r['correlation'] < 0 for r in first)} of {len(first)}.")
    grown = [r for r in last if r["sd_log_pi"] > 5 * r["sd_neg_logit_d"]]
    follows = sum(abs(r["auc_log_w"] - r["auc_log_pi"]) < 0.05 for r in last)
    print(f"At the end ({STEPS[-1] // 1000}k steps): log π_θ's SD is more than 5 times −logit D's in {len(grown)} of "
          f"{len(last)}, and log w's AUC is within 0.05 of log π_θ's in {follows} of {len(last)}; the run's weights "
          f"rank right in {right(last, 'run_final_weight_auc')} of {len(last)}.")


def main():
    args = sys.argv[1:]
    if not args or args[0] not in ("collect", "table"):
        sys.exit(__doc__)
    if args[0] == "collect":
        runs = Path(args[1]) if len(args) > 1 else ROOT / "runs" / "paper"
        collect(runs, Path(args[2]) if len(args) > 2 else DEFAULT_OUT)
    else:
        table(Path(args[1]) if len(args) > 1 else DEFAULT_OUT)


if __name__ == "__main__":
    main()
