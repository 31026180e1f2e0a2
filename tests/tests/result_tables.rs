//! The sweep's tables rebuild from committed summaries with one command
//! (`python3 scripts/sweep_table.py results/paper`), with the paper's own figures beside ours.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::{json, Value};

fn repository() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

/// The tables `scripts/sweep_table.py` prints for the summaries under `results`.
fn tables(results: &Path) -> String {
    let output = Command::new("python3")
        .arg(repository().join("scripts/sweep_table.py"))
        .arg(results)
        .output()
        .expect("running python3 scripts/sweep_table.py");
    assert!(output.status.success(), "sweep_table.py failed: {}", String::from_utf8_lossy(&output.stderr));
    String::from_utf8(output.stdout).unwrap()
}

fn write_summary(results: &Path, cell: &str, summary: Value) {
    let dir = results.join(cell);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("summary.json"), summary.to_string()).unwrap();
}

fn summary(method: &str, seed: u64, final_x: f64, operators: &[(&str, f64)]) -> Value {
    let operators: serde_json::Map<String, Value> =
        operators.iter().map(|(name, weight)| (name.to_string(), json!({ "mean_weight": weight }))).collect();
    json!({
        "method": method, "task": "HalfCheetah-v5", "seed": seed, "env_steps": 1_001_472,
        "final_return": final_x * 20.0, "final_x": final_x, "operators": operators,
        "best_operator_auc": 0.75, "stopped_early": false,
    })
}

#[test]
fn every_committed_summary_is_counted_in_its_cell() {
    let results = repository().join("results/paper");
    let mut cells: BTreeMap<(String, String, String), usize> = BTreeMap::new();
    for task in std::fs::read_dir(&results).unwrap().flatten().filter(|e| e.path().is_dir()) {
        for stage in std::fs::read_dir(task.path()).unwrap().flatten().filter(|e| e.path().is_dir()) {
            let stage_name = stage.file_name().to_string_lossy().into_owned();
            if stage_name.starts_with("stage2-ratio") {
                continue; // Figure 2's table, not Table 1's
            }
            for run in std::fs::read_dir(stage.path()).unwrap().flatten() {
                let Ok(text) = std::fs::read_to_string(run.path().join("summary.json")) else { continue };
                let summary: Value = serde_json::from_str(&text).unwrap();
                if summary["stopped_early"] == json!(true) {
                    continue;
                }
                let key = (
                    task.file_name().to_string_lossy().into_owned(),
                    stage_name.clone(),
                    summary["method"].as_str().unwrap().to_owned(),
                );
                *cells.entry(key).or_default() += 1;
            }
        }
    }
    assert!(!cells.is_empty(), "no summaries under {}", results.display());
    let printed = tables(&results);
    for ((task, stage, method), runs) in &cells {
        let row = format!("| {task} | {stage} | {method} | {runs} | ");
        assert!(printed.contains(&row), "no row `{row}` in:\n{printed}");
    }
}

#[test]
fn the_papers_figures_stand_beside_ours() {
    let dir = tempfile::tempdir().unwrap();
    let results = dir.path();
    let stage3 = [("ckpt1", 0.2), ("ckpt2", 0.8), ("ckpt3", 2.0)];
    for seed in 1..=2 {
        write_summary(results, &format!("HalfCheetah-v5/stage3/wgail-s{seed}"), summary("wgail", seed, 150.0, &stage3));
        write_summary(results, &format!("HalfCheetah-v5/stage1/wgail-s{seed}"), summary("wgail", seed, 110.0, &[]));
        let gail = summary("gail", seed, 100.0 + seed as f64, &[]);
        write_summary(results, &format!("HalfCheetah-v5/stage1/gail-s{seed}"), gail);
    }
    let printed = tables(results);
    let row =
        |start: &str| printed.lines().find(|l| l.starts_with(start)).unwrap_or_else(|| panic!("{start}: {printed}"));
    // Table 1 and Stage 3 (Section 5.1.1): the paper's final x of the same cell; the row of the
    // first table comes first, the paired comparison's row of the same cell last.
    assert!(row("| HalfCheetah-v5 | stage1 | wgail | 2 |").contains("| 120.66 |"), "{printed}");
    assert!(row("| HalfCheetah-v5 | stage1 | gail | 2 |").contains("| 102.21 |"), "{printed}");
    assert!(row("| HalfCheetah-v5 | stage3 | wgail | 2 |").contains("| 187.58 |"), "{printed}");
    // The paired comparison: ours (110 against 101 and 102) beside the paper's 120.66 − 102.21.
    let last = |start: &str| printed.lines().rfind(|l| l.starts_with(start)).unwrap();
    let versus = last("| HalfCheetah-v5 | stage1 | gail | 2 |");
    assert!(versus.contains("| +8.50 |") && versus.contains("| +18.45 |"), "{versus}");
    // The paper's layout: every cell of Table 1 and Stage 3, ours / the paper's, the empty ones
    // marked as still to run.
    let grid = row("| wgail | ");
    assert!(grid.starts_with("| wgail | to run / 111.81 | to run / 182.00 | 110.00 ± 0.00 (2) / 120.66 |"), "{grid}");
    let stage3 = last("| wgail | ");
    assert!(stage3.contains("| 150.00 ± 0.00 (2) / 187.58 |") && stage3.contains("to run / 15.56"), "{stage3}");
    // Table 2: the paper's mean weight per checkpoint beside WGAIL's on Stage 3.
    let weights = last("| HalfCheetah-v5 | stage3 | wgail |");
    assert!(
        weights.contains("ckpt3 2.000 ± 0.000 (n=2)") && weights.contains("ckpt1 0.092, ckpt2 0.296, ckpt3 1.163"),
        "{weights}"
    );
}

#[test]
fn the_weights_over_training_compare_the_most_confident_operator_with_the_rest() {
    let dir = tempfile::tempdir().unwrap();
    let mut wgail = summary("wgail", 1, 110.0, &[]);
    wgail["operators"] = json!({
        "good": { "mean_weight": 1.5, "confidence": 0.9 },
        "poor": { "mean_weight": 0.5, "confidence": 0.2 },
    });
    write_summary(dir.path(), "Hopper-v5/stage2/wgail-s1", wgail);
    // Two poor demonstrations of different lengths: the rest's mean weight is over its pairs.
    let row = |steps: u64, estimation: u64, good: f64, poor: [f64; 2]| {
        json!({ "env_steps": steps, "estimation": estimation, "demos": [
            { "operator_name": "good", "steps": 100, "mean_weight": good },
            { "operator_name": "poor", "steps": 300, "mean_weight": poor[0] },
            { "operator_name": "poor", "steps": 100, "mean_weight": poor[1] },
        ]})
        .to_string()
    };
    let history = [
        row(0, 0, 1.0, [1.0, 1.0]),
        row(100_352, 1, 2.0, [1.0, 1.0]),
        row(501_760, 5, 1.0, [1.0, 3.0]),
        row(1_001_472, 10, 0.5, [2.0, 2.0]),
    ];
    std::fs::write(dir.path().join("Hopper-v5/stage2/wgail-s1/weights_history.jsonl"), history.join("\n")).unwrap();
    let printed = tables(dir.path());
    let line = printed
        .lines()
        .find(|l| l.starts_with("| Hopper-v5 | stage2 | wgail | 1 | 2.00"))
        .unwrap_or_else(|| panic!("{printed}"));
    // 2 / 1, then 1 / ((300 + 300) / 400) = 0.67, then 0.5 / 2 = 0.25, over 3 estimations.
    assert_eq!(line, "| Hopper-v5 | stage2 | wgail | 1 | 2.00 | 0.67 | 0.25 | 3 |");
}

#[test]
fn pairs_across_two_recordings_of_the_bags_and_the_cpus_of_the_runs_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let provenance = |cell: &str, sha: &str, started: u64| {
        let bags = json!([{ "path": "runs/stages/Hopper-v5/stage1", "sha256": sha }]);
        let mut text = json!({ "bags": bags, "created_unix_s": started });
        // GAIL's runs name the CPU they ran on; the others predate that field.
        if cell.contains("/gail-") {
            text["cpu"] = json!({ "model": "AMD EPYC (family 26, model 2)", "vector_isa": "avx512" });
        }
        std::fs::write(dir.path().join(cell).join("provenance.json"), text.to_string()).unwrap();
    };
    let first = "a".repeat(64);
    for seed in 1..=3u64 {
        for (method, final_x) in [("wgail", 110.0 + seed as f64), ("gail", 100.0)] {
            let cell = format!("Hopper-v5/stage1/{method}-s{seed}");
            write_summary(dir.path(), &cell, summary(method, seed, final_x, &[]));
            // GAIL's seed 3 trained on a second recording.
            let sha = if method == "gail" && seed == 3 { "b".repeat(64) } else { first.clone() };
            provenance(&cell, &sha, 1_798_070_400 + seed + if method == "gail" { 60 } else { 0 });
        }
    }
    let printed = tables(dir.path());
    let versus = printed
        .lines()
        .rfind(|l| l.starts_with("| Hopper-v5 | stage1 | gail |"))
        .unwrap_or_else(|| panic!("{printed}"));
    // Paired by seed, all three: 111, 112 and 113 against 100.
    assert!(versus.starts_with("| Hopper-v5 | stage1 | gail | 3 | +12.00 |"), "{versus}");
    assert!(printed.contains("different recordings of the bags: Hopper-v5 stage1 gail: 1 of 3 pairs."), "{printed}");
    let recordings: Vec<&str> = printed.lines().filter(|l| l.starts_with("| runs/stages/Hopper-v5/stage1 |")).collect();
    assert_eq!(
        recordings,
        [
            "| runs/stages/Hopper-v5/stage1 | aaaaaaaaaaaa | 5 | 2026-12-24 00:00 |",
            "| runs/stages/Hopper-v5/stage1 | bbbbbbbbbbbb | 1 | 2026-12-24 00:01 |"
        ],
        "{printed}"
    );
    let cpus: Vec<&str> =
        printed.lines().filter(|l| l.starts_with("| not recorded |") || l.starts_with("| AMD")).collect();
    assert_eq!(
        cpus,
        [
            "| not recorded | - | 3 | 2026-12-24 00:00 | 2026-12-24 00:00 |",
            "| AMD EPYC (family 26, model 2) | avx512 | 3 | 2026-12-24 00:01 | 2026-12-24 00:01 |"
        ],
        "{printed}"
    );
}

#[test]
fn a_remedy_with_ten_paired_seeds_is_judged_against_a_ten_percent_margin() {
    let dir = tempfile::tempdir().unwrap();
    // WGAIL at 100 + k; one remedy 2 below it in each seed (non-inferior), another 15 below.
    for seed in 1..=10u64 {
        let base = 100.0 + seed as f64;
        write_summary(dir.path(), &format!("Hopper-v5/stage2/wgail-s{seed}"), summary("wgail", seed, base, &[]));
        let near = summary("inverse_d", seed, base - 2.0 + 0.1 * (seed % 3) as f64, &[]);
        write_summary(dir.path(), &format!("Hopper-v5/stage2-remedy-near/inverse-d-s{seed}"), near);
        let far = summary("inverse_d", seed, base - 15.0, &[]);
        write_summary(dir.path(), &format!("Hopper-v5/stage2-remedy-far/inverse-d-s{seed}"), far);
    }
    let printed = tables(dir.path());
    let row = |remedy: &str| {
        printed
            .lines()
            .rfind(|l| l.starts_with(&format!("| Hopper-v5 | {remedy} (stage2) | 10 |")))
            .unwrap_or_else(|| panic!("{remedy}: {printed}"))
            .to_owned()
    };
    assert!(row("near").ends_with("| non-inferior |"), "{}", row("near"));
    // A constant difference of −15 has no spread: the bound is −15, 14% of WGAIL's mean 105.5.
    assert!(row("far").ends_with("| -15.000 | -14.2% | not shown non-inferior |"), "{}", row("far"));
}

#[test]
fn an_ablation_pairs_with_the_same_methods_runs_on_its_base_stage() {
    let dir = tempfile::tempdir().unwrap();
    // T-REX at 10·k on stage1; its ablation 3.5 and 4 higher in seeds 1 and 2, and no seed 3.
    for seed in 1..=3u64 {
        let base = 10.0 * seed as f64;
        write_summary(dir.path(), &format!("HalfCheetah-v5/stage1/trex-s{seed}"), summary("trex", seed, base, &[]));
        if seed < 3 {
            let ablated = summary("trex", seed, base + 3.0 + 0.5 * seed as f64, &[]);
            write_summary(dir.path(), &format!("HalfCheetah-v5/stage1-ablation-no-cost/trex-s{seed}"), ablated);
        }
    }
    let printed = tables(dir.path());
    let row = printed
        .lines()
        .find(|l| l.starts_with("| HalfCheetah-v5 | trex | no-cost (stage1) |"))
        .unwrap_or_else(|| panic!("no ablation row: {printed}"));
    // Seeds 1 and 2: 13.5 and 24 against 10 and 20, so +3.75 final x and 20 times that in return.
    assert!(
        row.starts_with(
            "| HalfCheetah-v5 | trex | no-cost (stage1) | 2 | 18.75 ± 7.42 (n=2) | 15.00 ± 7.07 (n=2) | +3.750 ("
        ),
        "{row}"
    );
    assert!(row.contains("| +75.000 ("), "{row}");
}

#[test]
fn the_tables_refresh_in_place_between_their_markers_and_nowhere_else() {
    let dir = tempfile::tempdir().unwrap();
    let results = dir.path().join("results");
    write_summary(&results, "HalfCheetah-v5/stage1/wgail-s1", summary("wgail", 1, 110.0, &[]));
    let begin = "<!-- sweep_table.py: begin (generated; refresh with --into) -->";
    let end = "<!-- sweep_table.py: end -->";
    let file = dir.path().join("RESULTS.md");
    let before = "# Results\n\nProse the tool must keep.\n\n";
    let after = "\n## After the tables\n\nMore prose.\n";
    std::fs::write(&file, format!("{before}{begin}\nstale tables\n{end}{after}")).unwrap();
    let refresh = || {
        Command::new("python3")
            .arg(repository().join("scripts/sweep_table.py"))
            .arg(&results)
            .arg("--into")
            .arg(&file)
            .output()
            .unwrap()
    };
    assert!(refresh().status.success());
    let once = std::fs::read_to_string(&file).unwrap();
    assert!(refresh().status.success());
    assert_eq!(std::fs::read_to_string(&file).unwrap(), once, "a second refresh changes nothing");
    assert!(once.starts_with(&format!("{before}{begin}\n")) && once.ends_with(&format!("{end}{after}")));
    assert!(!once.contains("stale tables"));
    assert!(once.contains(tables(&results).trim()), "the refreshed tables are the printed ones");

    let unmarked = dir.path().join("NOTES.md");
    std::fs::write(&unmarked, "no markers here\n").unwrap();
    let output = Command::new("python3")
        .arg(repository().join("scripts/sweep_table.py"))
        .arg(&results)
        .arg("--into")
        .arg(&unmarked)
        .output()
        .unwrap();
    assert!(!output.status.success());
    assert!(String::from_utf8_lossy(&output.stderr).contains("lacks the marker lines"));
    assert_eq!(std::fs::read_to_string(&unmarked).unwrap(), "no markers here\n", "an unmarked file is left alone");
}
