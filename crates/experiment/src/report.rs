//! The run's plots, from its files (so `wgail report RUN` can redraw them any time):
//! the learning curve, each demonstration's weight over training, and the weights per operator.

use std::collections::BTreeMap;
use std::path::Path;

use wgail_plot::{write_bar_plot, write_line_plot, Band, LinePlot, Series};
use wgail_rl::train::{read_metrics, METRICS_FILE};

use crate::error::Result;
use crate::layout::{read_history, REPORT_DIR};

/// `learning_curve.png` in `out_dir` from `run/metrics.jsonl`; none yet for a run stopped
/// before its first finished episode or evaluation.
pub fn learning_curve(run: &Path, out_dir: &Path, title: &str) -> Result<()> {
    let rows = read_metrics(&run.join(METRICS_FILE))?;
    let series = [
        Series {
            label: "train episode return".into(),
            points: rows.iter().filter_map(|r| Some((r.env_steps as f64, r.episode_return?))).collect(),
        },
        Series {
            label: "eval return (mean action)".into(),
            points: rows.iter().filter_map(|r| Some((r.env_steps as f64, r.eval_return?))).collect(),
        },
    ];
    if series.iter().all(|s| s.points.iter().all(|(_, y)| !y.is_finite())) {
        log::info!("no learning curve yet: {} has no finished episode or evaluation", run.join(METRICS_FILE).display());
        return Ok(());
    }
    let plot =
        LinePlot { title, x_label: "env steps", y_label: "episode return (env reward)", series: &series, bands: &[] };
    write_line_plot(&out_dir.join("learning_curve.png"), &plot)?;
    Ok(())
}

/// Every plot of a trainer run, into `run/report/`.
pub fn write(run: &Path) -> Result<()> {
    let out = run.join(REPORT_DIR);
    if run.join(METRICS_FILE).exists() {
        learning_curve(run, &out, &format!("learning curve: {}", run.display()))?;
    }
    let history = read_history(run)?;
    let Some(last) = history.last() else { return Ok(()) };

    // One line per demonstration.
    let mut per_demo: BTreeMap<(String, String), Vec<(f64, f64)>> = BTreeMap::new();
    for update in &history {
        for row in &update.demos {
            per_demo
                .entry((row.operator_name.clone(), row.demo_id.clone()))
                .or_default()
                .push((update.env_steps as f64, row.mean_weight));
        }
    }
    let series: Vec<Series> = per_demo.into_iter().map(|((_, id), points)| Series { label: id, points }).collect();
    let plot = LinePlot {
        title: "mean weight of each demonstration",
        x_label: "env steps",
        y_label: "mean weight",
        series: &series,
        bands: &[],
    };
    write_line_plot(&out.join("weights_by_demo.png"), &plot)?;

    // One line per operator (the mean of its demonstrations), with their spread as a band.
    let mut per_operator: BTreeMap<String, Vec<(f64, f64, f64, f64)>> = BTreeMap::new();
    for update in &history {
        let mut groups: BTreeMap<&str, Vec<f64>> = BTreeMap::new();
        for row in &update.demos {
            groups.entry(&row.operator_name).or_default().push(row.mean_weight);
        }
        for (operator, weights) in groups {
            let mean = weights.iter().sum::<f64>() / weights.len() as f64;
            let (lo, hi) =
                weights.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &w| (lo.min(w), hi.max(w)));
            per_operator.entry(operator.to_owned()).or_default().push((update.env_steps as f64, mean, lo, hi));
        }
    }
    let series: Vec<Series> = per_operator
        .iter()
        .map(|(op, p)| Series { label: op.clone(), points: p.iter().map(|&(x, m, _, _)| (x, m)).collect() })
        .collect();
    let bands: Vec<Band> = per_operator
        .iter()
        .map(|(op, p)| Band {
            label: format!("{op}: demonstrations' range"),
            points: p.iter().map(|&(x, _, lo, hi)| (x, lo, hi)).collect(),
        })
        .collect();
    let plot = LinePlot {
        title: "mean weight per operator",
        x_label: "env steps",
        y_label: "mean weight",
        series: &series,
        bands: &bands,
    };
    write_line_plot(&out.join("weights_by_operator.png"), &plot)?;

    let mut final_by_operator: BTreeMap<&str, (f64, f64)> = BTreeMap::new();
    for row in &last.demos {
        let entry = final_by_operator.entry(&row.operator_name).or_default();
        entry.0 += row.mean_weight * row.steps as f64;
        entry.1 += row.steps as f64;
    }
    let bars: Vec<(String, f64)> =
        final_by_operator.into_iter().map(|(op, (sum, n))| (op.to_owned(), sum / n.max(1.0))).collect();
    write_bar_plot(
        &out.join("final_weights.png"),
        &format!("mean weight per operator at {} env steps", last.env_steps),
        "mean weight",
        &bars,
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_stopped_before_any_episode_ended_has_no_learning_curve_yet() {
        let run = tempfile::tempdir().unwrap();
        let row = r#"{"env_steps":2048,"update":1,"episodes":0,"episode_return":null,"episode_final_x":null,"eval_return":null,"eval_final_x":null,"policy_loss":0.0,"value_loss":1.0,"entropy":8.0,"approx_kl":0.0,"clip_fraction":0.1,"grad_norm":1.0,"explained_variance":0.0,"learning_rate":0.0003,"steps_per_s":5000.0,"rollout_s":0.1,"update_s":0.3}"#;
        std::fs::write(run.path().join(METRICS_FILE), format!("{row}\n")).unwrap();
        learning_curve(run.path(), &run.path().join(REPORT_DIR), "t").unwrap();
        assert!(!run.path().join(REPORT_DIR).join("learning_curve.png").exists());
    }
}
