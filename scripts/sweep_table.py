#!/usr/bin/env python3
"""Builds the sweep's tables from its runs' summary.json files (scripts/sweep writes them):
first Table 1 and Stage 3 as the paper lays them out, every cell (those still to run marked);
then the final x-position and return per task, stage and method as mean ± sample standard
deviation over seeds with the 95% confidence interval's half-width; WGAIL against each other
method by a paired t-test over the seeds both have; and for the weighted methods the mean weight per source
checkpoint and the ROC AUC of the weight for "from the best checkpoint in this stage"; then the
ratio study (Figure 2, the stage2-ratio<α> stages): per α, WGAIL's and GAIL's final x, their
paired difference and WGAIL's weight AUC. The paper's own figures (scripts/paper_reference.py)
stand beside ours where it gives one.

With `--into FILE` (RESULTS.md) the tables replace what stands between FILE's two marker
lines instead of going to standard output, so a snapshot can be refreshed in place."""

import contextlib
import datetime
import io
import json
import sys
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from paired_stats import mean_sd_ci, one_sided_lower_bound_95, paired_t  # noqa: E402
import paper_reference as paper  # noqa: E402


RATIO_STAGE = "stage2-ratio"


def spread(values, digits=1, interval=False):
    values = [v for v in values if v is not None]
    if not values:
        return "-"
    mean, sd, half_width = mean_sd_ci(values)
    if len(values) < 2:
        return f"{mean:,.{digits}f} (n=1)"
    ci = f" [95% CI ± {half_width:,.{digits}f}]" if interval else ""
    return f"{mean:,.{digits}f} ± {sd:,.{digits}f}{ci} (n={len(values)})"


def note_mixed(notes: list, label: str, ours: dict, theirs: dict, seeds) -> None:
    """Runs pair by seed, though their bags may be two recordings of the same operators (a fresh
    machine records them again): notes a comparison where some pairs' recordings differ."""
    mixed = sum(ours[k]["recording"] != theirs[k]["recording"] for k in seeds)
    if mixed:
        notes.append(f"{label}: {mixed} of {len(seeds)} pairs")


def print_mixed(notes: list, table: str) -> None:
    if notes:
        print(f"\nPairs of the {table} above whose two runs trained on different recordings of the bags: "
              + "; ".join(notes) + ".")


def figure(value) -> str:
    return "-" if value is None else f"{value:,.2f}"


BEGIN_MARKER = "<!-- sweep_table.py: begin (generated; refresh with --into) -->"
END_MARKER = "<!-- sweep_table.py: end -->"


def replace_between_markers(path: Path, tables: str) -> None:
    text = path.read_text()
    begin, end = text.find(BEGIN_MARKER), text.find(END_MARKER)
    if begin < 0 or end < begin:
        sys.exit(f"sweep_table.py: {path} lacks the marker lines {BEGIN_MARKER!r} and then {END_MARKER!r}")
    head, tail = text[: begin + len(BEGIN_MARKER)], text[end:]
    path.write_text(f"{head}\n\n{tables.strip()}\n\n{tail}")


def main() -> None:
    args = sys.argv[1:]
    if len(args) == 3 and args[1] == "--into":
        tables = io.StringIO()
        with contextlib.redirect_stdout(tables):
            print_tables(Path(args[0]))
        replace_between_markers(Path(args[2]), tables.getvalue())
    elif len(args) == 1 and not args[0].startswith("-"):
        print_tables(Path(args[0]))
    else:
        sys.exit("usage: sweep_table.py RESULTS_DIR [--into FILE]")


def print_tables(root: Path) -> None:
    runs, ratios = defaultdict(list), defaultdict(list)
    unfinished = []
    for path in sorted(root.glob("*/stage*/*/summary.json")):
        summary = json.loads(path.read_text())
        if summary.get("stopped_early"):
            unfinished.append(str(path.parent))  # interrupted: the sweep resumes it
            continue
        task, stage, method = path.parts[-4], path.parts[-3], summary["method"]
        summary["history_path"] = path.parent / "weights_history.jsonl"
        provenance = path.parent / "provenance.json"
        summary["provenance"] = json.loads(provenance.read_text()) if provenance.exists() else {"bags": []}
        summary["recording"] = tuple(bag["sha256"] for bag in summary["provenance"]["bags"])
        if stage.startswith(RATIO_STAGE):
            ratios[(task, float(stage[len(RATIO_STAGE):]), method)].append(summary)
        else:
            runs[(task, stage, method)].append(summary)
    print(f"# Sweep results ({root})\n")
    if unfinished:
        print(f"Left out, unfinished: {', '.join(unfinished)}\n")
    print_paper_layout(runs)
    print("| task | stage | method | runs | env steps | final x | the paper's final x (-v2) | final return |")
    print("|---|---|---|---:|---:|---|---:|---|")
    for (task, stage, method), summaries in sorted(runs.items()):
        steps = max(s["env_steps"] for s in summaries)
        print(f"| {task} | {stage} | {method} | {len(summaries)} | {steps:,} | "
              f"{spread([s['final_x'] for s in summaries], 2, True)} | {figure(paper.final_x(task, stage, method))} | "
              f"{spread([s['final_return'] for s in summaries], 1, True)} |")
    print("\nWGAIL against each method, paired by seed (two-sided paired t-test; a tie unless p < 0.05):\n")
    print("| task | stage | method | seeds | final x: WGAIL − method | t | p | the paper's WGAIL − method | final return: WGAIL − method | t | p |")
    print("|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    mixed = []
    for (task, stage, method), summaries in sorted(runs.items()):
        wgail = {s["seed"]: s for s in runs.get((task, stage, "wgail"), [])}
        if method == "wgail" or not wgail:
            continue
        other = {s["seed"]: s for s in summaries}
        seeds = sorted(set(wgail) & set(other))
        if len(seeds) < 2:
            continue  # no paired test on fewer than two seeds
        note_mixed(mixed, f"{task} {stage} {method}", wgail, other, seeds)
        cells = []
        for field in ("final_x", "final_return"):
            diff, t, _, p = paired_t([wgail[k][field] for k in seeds], [other[k][field] for k in seeds])
            cells.append(f"{diff:+,.2f} | {t:.2f} | {p:.3f}")
        theirs, ours = paper.final_x(task, stage, "wgail"), paper.final_x(task, stage, method)
        cells.insert(1, "-" if None in (theirs, ours) else f"{theirs - ours:+,.2f}")
        print(f"| {task} | {stage} | {method} | {len(seeds)} | {' | '.join(cells)} |")
    print_mixed(mixed, "comparisons")
    print("\n| task | stage | method | mean weight per checkpoint | the paper's Table 2 | ROC AUC (best checkpoint vs rest) |")
    print("|---|---|---|---|---|---|")
    for (task, stage, method), summaries in sorted(runs.items()):
        if method in ("gail", "bc"):
            continue
        operators = sorted({op for s in summaries for op in s["operators"]})
        weights = ", ".join(f"{op} {spread([s['operators'][op]['mean_weight'] for s in summaries if op in s['operators']], 3)}"
                            for op in operators)
        theirs = paper.mean_weights(task, stage, method)
        table2 = "-" if theirs is None else ", ".join(f"{op} {w:.3f}" for op, w in theirs.items())
        print(f"| {task} | {stage} | {method} | {weights} | {table2} | {spread([s.get('best_operator_auc') for s in summaries], 3)} |")
    print_weights_over_training(runs)
    if ratios:
        print_ratio_study(ratios)
    print_remedies(runs)
    print_ablations(runs)
    kept = [s for group in (runs, ratios) for summaries in group.values() for s in summaries]
    print_recordings(kept)
    print_cpus(kept)


def print_recordings(summaries) -> None:
    """Which recording of each stage bag the finished runs trained on (a fresh machine records the
    bags again, and a recording need not hash the same), by the SHA-256 in each run's provenance.json."""
    used = defaultdict(lambda: defaultdict(list))
    for summary in summaries:
        for bag in summary["provenance"]["bags"]:
            used[bag["path"]][bag["sha256"]].append(summary["provenance"]["created_unix_s"])
    print("\nThe recordings of the stage bags the kept runs trained on (SHA-256 from each run's provenance.json):\n")
    print("| bag | recording (SHA-256, first 12) | runs | first run started (UTC) |")
    print("|---|---|---:|---|")
    for bag, recordings in sorted(used.items()):
        for sha, started in sorted(recordings.items(), key=lambda item: min(item[1])):
            print(f"| {bag} | {sha[:12]} | {len(started)} | {utc(min(started))} |")


def print_cpus(summaries) -> None:
    """Which CPUs the kept runs ran on: a seed fixes a run on one CPU type only, since libtorch
    picks its kernels by instruction set. Runs made before provenance.json named the CPU say so."""
    used = defaultdict(list)
    for summary in summaries:
        cpu = summary["provenance"].get("cpu")
        key = ("not recorded", "-") if cpu is None else (cpu.get("model") or "unknown", cpu["vector_isa"])
        used[key].append(summary["provenance"].get("created_unix_s", 0))
    print("\nThe CPUs the kept runs ran on (from each run's provenance.json):\n")
    print("| CPU | vector instructions | runs | first run started (UTC) | last run started (UTC) |")
    print("|---|---|---:|---|---|")
    for (model, isa), started in sorted(used.items(), key=lambda item: (min(item[1]), item[0])):
        print(f"| {model} | {isa} | {len(started)} | {utc(min(started))} | {utc(max(started))} |")


def utc(unix_s: float) -> str:
    return datetime.datetime.fromtimestamp(unix_s, datetime.timezone.utc).strftime("%Y-%m-%d %H:%M")


HISTORY_STEPS = (100_000, 500_000, 1_000_000)


def best_operator_ratio(row, operators) -> float:
    """The most confident operator's mean weight over the other operators', each over its pairs."""
    best = max(operators, key=lambda op: operators[op].get("confidence") or 0.0)
    sums = defaultdict(lambda: [0.0, 0])
    for demo in row["demos"]:
        side = sums[demo["operator_name"] == best]
        side[0] += demo["mean_weight"] * demo["steps"]
        side[1] += demo["steps"]
    (rest, rest_pairs), (ours, our_pairs) = sums[False], sums[True]
    return (ours / our_pairs) / (rest / rest_pairs)


def print_weights_over_training(runs) -> None:
    """Per weighted run with its weights history kept: the most confident operator's mean weight
    over the rest's at the estimations nearest 100k, 500k and 1M steps (above 1: the right way)."""
    rows = []
    for (task, stage, method), summaries in sorted(runs.items()):
        for summary in sorted(summaries, key=lambda s: s["seed"]):
            path = summary["history_path"]
            if method in ("gail", "bc", "2iwil") or not path.exists():
                continue
            history = [json.loads(line) for line in path.open()]
            estimated = [row for row in history if row["estimation"] > 0]
            if not estimated:
                continue
            nearest = [min(estimated, key=lambda row: abs(row["env_steps"] - steps)) for steps in HISTORY_STEPS]
            ratios = " | ".join(f"{best_operator_ratio(row, summary['operators']):.2f}" for row in nearest)
            rows.append(f"| {task} | {stage} | {method} | {summary['seed']} | {ratios} | {len(estimated)} |")
    if not rows:
        return
    print("\nThe weights over training: the most confident operator's mean weight over the rest's, at the "
          "estimation nearest each step count (above 1 is the right way round):\n")
    print("| task | stage | method | seed | 100k | 500k | 1M | estimations |")
    print("|---|---|---|---:|---:|---:|---:|---:|")
    print("\n".join(rows))


# The paper's Table 1 layout: its tasks, in its order, and its methods, w = 1/D added.
TABLE1_TASKS = ("Ant-v5", "HalfCheetah-v5", "Walker2d-v5", "Hopper-v5")
TABLE1_METHODS = ("wgail", "gail", "bc", "drex", "trex", "2iwil", "inverse_d")


def print_paper_layout(runs) -> None:
    """Table 1 (Stages 1 and 2) and Stage 3 as the paper lays them out: final x, mean ± sample SD
    (seeds), with the paper's figure after the slash; a cell with no finished run says so."""
    def cell(task, stage, method):
        finals = [s["final_x"] for s in runs.get((task, stage, method), [])]
        ours = "to run" if not finals else spread(finals, 2).replace(" (n=", " (")
        return f"{ours} / {figure(paper.final_x(task, stage, method))}"

    columns = [(task, stage) for task in TABLE1_TASKS for stage in ("stage1", "stage2")]
    print("Table 1, final x: ours, mean ± sample SD (seeds) / the paper's (-v2):\n")
    print("| method | " + " | ".join(f"{task} {stage}" for task, stage in columns) + " |")
    print("|---|" + "---|" * len(columns))
    for method in TABLE1_METHODS:
        print(f"| {method} | " + " | ".join(cell(task, stage, method) for task, stage in columns) + " |")
    print("\nStage 3, final x: ours / the paper's (-v2):\n")
    print("| method | " + " | ".join(TABLE1_TASKS) + " |")
    print("|---|" + "---|" * len(TABLE1_TASKS))
    for method in ("wgail", "gail"):
        print(f"| {method} | " + " | ".join(cell(task, "stage3", method) for task in TABLE1_TASKS) + " |")
    print()


def versus(ours, theirs) -> str:
    """The paired mean difference and its two-sided t-test's p, where there are two pairs or more."""
    if len(ours) < 2 or None in ours + theirs:
        return "-"
    diff, _, _, p = paired_t(ours, theirs)
    return f"{diff:+.3f} ({p:.3f})"


def paired_columns(ours: dict, theirs: dict, fields, digits: int):
    """The seeds both sides ran (runs by seed), and per field "ours | theirs | difference (p)"."""
    seeds = sorted(set(ours) & set(theirs))
    cells = []
    for field in fields:
        a, b = [ours[k][field] for k in seeds], [theirs[k][field] for k in seeds]
        cells.append(f"{spread(a, digits)} | {spread(b, digits)} | {versus(a, b)}")
    return seeds, cells


def variants(runs, kind: str):
    """Each stage<k>-<kind>-<name> cell: its task, method, base stage, name, and runs by seed."""
    for task, stage, method in sorted(key for key in runs if f"-{kind}-" in key[1]):
        base_stage, name = stage.split(f"-{kind}-")
        yield task, method, base_stage, name, {s["seed"]: s for s in runs[(task, stage, method)]}


def print_ablations(runs) -> None:
    """Each ablation's runs (stage<k>-ablation-<name>) against the same method on stage<k>, by seed."""
    ablations = list(variants(runs, "ablation"))
    if not ablations:
        return
    print("\nThe ablations against the same method's runs on the same bags, paired by seed:\n")
    print("| task | method | ablation | seeds | final x: ablation | as run | difference (p) | "
          "final return: ablation | as run | difference (p) |")
    print("|---|---|---|---:|---|---|---:|---|---|---:|")
    mixed = []
    for task, method, base_stage, ablation, ablated in ablations:
        base = {s["seed"]: s for s in runs.get((task, base_stage, method), [])}
        seeds, cells = paired_columns(ablated, base, ("final_x", "final_return"), 2)
        note_mixed(mixed, f"{task} {method} {ablation} ({base_stage})", ablated, base, seeds)
        print(f"| {task} | {method} | {ablation} ({base_stage}) | {len(seeds)} | {' | '.join(cells)} |")
    print_mixed(mixed, "ablations' comparisons")


def print_remedies(runs) -> None:
    """Each remedy's runs (stage<k>-remedy-<name>) against the paper's WGAIL on the same stage, by seed."""
    remedies = list(variants(runs, "remedy"))
    if not remedies:
        return
    print("\nThe remedies for the weights against the paper's WGAIL on the same bags, paired by seed, "
          "and the remedy's final x against GAIL's:\n")
    print("| task | remedy | seeds | weight AUC: remedy | paper's | difference (p) | final x: remedy | paper's | "
          "difference (p) | GAIL's final x | remedy − GAIL (p) |")
    print("|---|---|---:|---|---|---:|---|---|---:|---|---:|")

    mixed = []
    for task, _, base_stage, remedy, remedy_runs in remedies:
        base = {s["seed"]: s for s in runs.get((task, base_stage, "wgail"), [])}
        seeds, cells = paired_columns(remedy_runs, base, ("best_operator_auc", "final_x"), 3)
        note_mixed(mixed, f"{task} {remedy} ({base_stage}) against WGAIL", remedy_runs, base, seeds)
        gail = {s["seed"]: s for s in runs.get((task, base_stage, "gail"), [])}
        both = sorted(set(remedy_runs) & set(gail))
        note_mixed(mixed, f"{task} {remedy} ({base_stage}) against GAIL", remedy_runs, gail, both)
        ours, theirs = [remedy_runs[k]["final_x"] for k in both], [gail[k]["final_x"] for k in both]
        cells.append(f"{spread(theirs, 3)} | {versus(ours, theirs)}")
        print(f"| {task} | {remedy} ({base_stage}) | {len(seeds)} | {' | '.join(cells)} |")
    print_mixed(mixed, "remedies' comparisons")
    print_noninferiority(runs, remedies)


NONINFERIORITY_SEEDS, NONINFERIORITY_MARGIN = 10, -0.10


def print_noninferiority(runs, remedies) -> None:
    """Whether a remedy loses final x against the paper's WGAIL, where they share 10 or more
    seeds: the one-sided 95% lower bound of the paired mean difference, as a share of WGAIL's
    mean, against a margin of −10%."""
    rows = []
    for task, _, base_stage, remedy, remedy_runs in remedies:
        base = {s["seed"]: s["final_x"] for s in runs.get((task, base_stage, "wgail"), [])}
        seeds = sorted(set(remedy_runs) & set(base))
        if len(seeds) < NONINFERIORITY_SEEDS:
            continue
        bound = one_sided_lower_bound_95([remedy_runs[k]["final_x"] - base[k] for k in seeds])
        share = bound / abs(sum(base[k] for k in seeds) / len(seeds))
        verdict = "non-inferior" if share > NONINFERIORITY_MARGIN else "not shown non-inferior"
        rows.append(f"| {task} | {remedy} ({base_stage}) | {len(seeds)} | {bound:+.3f} | {share:+.1%} | {verdict} |")
    if rows:
        print("\nDoes a remedy lose final x against the paper's WGAIL? The one-sided 95% lower bound of the paired "
              f"mean difference, as a share of WGAIL's mean, against a margin of {NONINFERIORITY_MARGIN:.0%}:\n")
        print("| task | remedy | seeds | lower bound | share of WGAIL's mean | at the margin |")
        print("|---|---|---:|---:|---:|---|")
        print("\n".join(rows))


def print_ratio_study(ratios) -> None:
    print("\nFigure 2, the ratio α of optimal pairs in Stage 2 (ckpt3's share; the rest from ckpt1):\n")
    print("| task | α | WGAIL final x | GAIL final x | WGAIL − GAIL (paired) | t | p | WGAIL weight AUC |")
    print("|---|---:|---|---|---:|---:|---:|---|")
    mixed = []
    for task, alpha in sorted({(t, a) for t, a, _ in ratios}):
        wgail = {s["seed"]: s for s in ratios.get((task, alpha, "wgail"), [])}
        gail = {s["seed"]: s for s in ratios.get((task, alpha, "gail"), [])}
        seeds = sorted(set(wgail) & set(gail))
        note_mixed(mixed, f"{task} α = {alpha:g}", wgail, gail, seeds)
        versus = "- | - | -"
        if len(seeds) >= 2:
            diff, t, _, p = paired_t([wgail[k]["final_x"] for k in seeds], [gail[k]["final_x"] for k in seeds])
            versus = f"{diff:+,.2f} (n={len(seeds)}) | {t:.2f} | {p:.3f}"
        aucs = [s.get("best_operator_auc") for s in wgail.values()]
        print(f"| {task} | {alpha:g} | {spread([s['final_x'] for s in wgail.values()], 2)} | "
              f"{spread([s['final_x'] for s in gail.values()], 2)} | {versus} | {spread(aucs, 3)} |")
    print_mixed(mixed, "ratio study")


if __name__ == "__main__":
    main()
