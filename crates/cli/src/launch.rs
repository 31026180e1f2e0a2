//! `wgail launch`: brings up the nodes of a launch description (see `configs/demo.yaml` and
//! the `wgail-launch` crate), forwards their output line by line, and brings them down.

use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context as _, Result};
use wgail_launch::{Description, Options};

#[derive(clap::Args)]
pub struct Args {
    /// The launch description: which nodes run, with which parameters (ROS 2 params-YAML style).
    #[arg(default_value = "configs/demo.yaml")]
    file: PathBuf,
    /// The run's directory (${run_dir}): outputs, and logs/<node>.log. By default
    /// runs/<file name>/<UTC time>.
    #[arg(long)]
    run_dir: Option<PathBuf>,
    /// Override a parameter, NODE.KEY=VALUE with VALUE as YAML (NODE may be /** for all):
    /// `-p trainer.steps=4096 -p '/**.domain=7'`. Repeatable.
    #[arg(long = "param", short = 'p', value_name = "NODE.KEY=VALUE")]
    params: Vec<String>,
    /// Seconds a node gets to exit after SIGINT before it is killed.
    #[arg(long, default_value_t = 30.0, value_parser = wgail_ros::seconds)]
    grace: f64,
}

pub fn run(args: Args) -> Result<ExitCode> {
    let run_dir = match args.run_dir {
        Some(dir) => dir,
        None => {
            let stem = args.file.file_stem().map_or("launch".into(), |s| s.to_string_lossy().into_owned());
            PathBuf::from("runs").join(stem).join(chrono::Utc::now().format("%Y%m%d-%H%M%S").to_string())
        }
    };
    let description = Description::load(&args.file, &run_dir, &args.params)?;
    std::fs::create_dir_all(&run_dir).with_context(|| format!("creating the run directory {}", run_dir.display()))?;
    anyhow::ensure!(
        args.grace.is_finite() && args.grace > 0.0,
        "--grace {} must be a positive number of seconds",
        args.grace
    );
    // Node executables are looked up beside this binary first (target/release/ in the tree).
    let own_dir = std::env::current_exe()?.parent().map(PathBuf::from);
    let options = Options {
        log_dir: Some(run_dir.join("logs")),
        grace: Duration::from_secs_f64(args.grace),
        search_dirs: own_dir.into_iter().collect(),
    };

    let interrupts = Arc::new(AtomicUsize::new(0));
    count_signals(interrupts.clone())?;
    println!("[launch] {}: run directory {}", args.file.display(), run_dir.display());
    let stdout = std::io::stdout();
    let outcome = wgail_launch::launch(&description, &options, &interrupts, &mut |node, line| {
        let _ = writeln!(stdout.lock(), "[{node}] {line}");
    })?;
    println!("{outcome}");
    println!("[launch] logs: {}", run_dir.join("logs").display());
    Ok(ExitCode::from(u8::try_from(outcome.exit_code()).unwrap_or(1)))
}

/// Counts SIGINT, SIGTERM and SIGHUP on a thread of their own: the first starts the shutdown, a second
/// kills what still runs.
fn count_signals(interrupts: Arc<AtomicUsize>) -> Result<()> {
    use tokio::signal::unix::{signal, SignalKind};
    let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
    let (mut interrupt, mut terminate, mut hangup) = runtime.block_on(async {
        Ok::<_, std::io::Error>((
            signal(SignalKind::interrupt())?,
            signal(SignalKind::terminate())?,
            signal(SignalKind::hangup())?,
        ))
    })?;
    std::thread::spawn(move || {
        runtime.block_on(async move {
            loop {
                tokio::select! {
                    _ = interrupt.recv() => {}
                    _ = terminate.recv() => {}
                    _ = hangup.recv() => {} // the terminal closed: stop the nodes, do not orphan them
                }
                interrupts.fetch_add(1, Ordering::SeqCst);
            }
        })
    });
    Ok(())
}
