//! What the launch tests share: one whole stack at a time, and a `wgail launch` run bounded
//! in time with its output gathered.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use futures::StreamExt;
use wgail_msgs::DemoWeights;
use wgail_ros::{qos, topics, DdsConfig};

/// One whole stack at a time: each is about nine processes, and two cores.
static ONE_STACK_AT_A_TIME: Mutex<()> = Mutex::new(());

pub fn one_stack_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    ONE_STACK_AT_A_TIME.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The trainer's part of a small launch: 8,192 steps, re-estimating the weights every 2,048.
pub fn small_training() -> Vec<String> {
    [
        "trainer.steps=8192",
        "trainer.set.schedule.warmup_steps=2048",
        "trainer.set.schedule.interval_steps=2048",
        "trainer.set.schedule.stop_steps=8192",
        "trainer.set.checkpoint_interval_steps=4096",
        "trainer.publish_period=0.5",
    ]
    .map(String::from)
    .into()
}

/// Every `/wgail/demo_weights` message on the domain, as a participant configured by `dds`
/// receives them, gathered on a thread of its own.
/// The node is `/wgail/weights_watch`, as `wgail weights` names its own, so the demo's policy
/// grants it under the `/wgail/weights` enclave.
pub fn gather_weights(dds: DdsConfig) -> Arc<Mutex<Vec<DemoWeights>>> {
    gather(dds, ("/wgail", "weights_watch"), topics::DEMO_WEIGHTS, qos::demo_weights(), Duration::from_secs(300))
}

/// Every `T` on `topic` that the node `(namespace, name)` of a participant configured by `dds`
/// receives within `for_at_most` (bounded: each test is over well within it), gathered on a
/// thread of its own. Returns once the subscription exists.
pub fn gather<T>(
    dds: DdsConfig,
    (namespace, name): (&'static str, &'static str),
    topic: &'static str,
    qos: ros2_client::QosProfile,
    for_at_most: Duration,
) -> Arc<Mutex<Vec<T>>>
where
    T: wgail_msgs::RosMessage + ros2_client::Message + Send + 'static,
{
    let gathered = Arc::new(Mutex::new(Vec::new()));
    let sink = gathered.clone();
    let (listening, up) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let runtime = tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build().unwrap();
        runtime.block_on(async move {
            let context = dds.context().unwrap();
            let mut node = wgail_ros::spinning_node(&context, namespace, name).unwrap();
            let subscription = wgail_ros::subscription::<T>(&mut node, topic, &qos).unwrap();
            listening.send(()).unwrap();
            let mut stream = Box::pin(subscription.async_stream());
            let deadline = tokio::time::Instant::now() + for_at_most;
            while let Ok(Some(sample)) = tokio::time::timeout_at(deadline, stream.next()).await {
                if let Ok((message, _)) = sample {
                    sink.lock().unwrap().push(message);
                }
            }
        });
    });
    up.recv_timeout(Duration::from_secs(30))
        .unwrap_or_else(|_| panic!("no subscription to {topic} (see its panic above)"));
    gathered
}

/// The small demo's parameters, on `domain`.
pub fn small_demo(domain: u16) -> Vec<String> {
    let mut params: Vec<String> = vec![
        format!("/**.domain={domain}"),
        "good_operator.demos=1".into(),
        "poor_operator.demos=1".into(),
        "good_operator.max_steps=400".into(),
        "poor_operator.max_steps=400".into(),
        "policy.episodes=1".into(),
    ];
    params.extend(small_training());
    params
}

/// `wgail launch configs/demo.yaml` into `run_dir`, with `-p` overrides.
pub fn launch_command(run_dir: &Path, params: &[String]) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_wgail"));
    command.current_dir(repo_root()).args(["launch", "configs/demo.yaml", "--run-dir"]).arg(run_dir);
    command.args(params.iter().flat_map(|p| ["-p", p.as_str()]));
    command
}

/// Every node of the demo but the summary finished, or was stopped, with status 0.
pub fn assert_demo_nodes_ended_cleanly(stdout: &str) {
    for node in ["sim", "recorder", "good_operator", "poor_operator", "train_sim", "trainer", "weights", "policy"] {
        assert!(
            stdout.lines().any(|l| l.starts_with(&format!("{node} "))
                && (l.contains("finished") || l.contains("stopped"))
                && l.trim_end().ends_with(" 0")),
            "{node} did not end cleanly:\n{stdout}"
        );
    }
}

pub struct TextOutput {
    pub status: std::process::ExitStatus,
    pub stdout: String,
}

/// A running `wgail launch` whose output is gathered as it comes.
pub struct Launcher {
    child: std::process::Child,
    reader: std::thread::JoinHandle<String>,
}

impl Launcher {
    pub fn spawn(mut command: Command) -> Launcher {
        let mut child = command.stdout(Stdio::piped()).stderr(Stdio::null()).spawn().expect("run wgail launch");
        let mut stdout = child.stdout.take().unwrap();
        let reader = std::thread::spawn(move || {
            let mut text = String::new();
            let _ = std::io::Read::read_to_string(&mut stdout, &mut text);
            text
        });
        Launcher { child, reader }
    }

    pub fn has_exited(&mut self) -> bool {
        self.child.try_wait().unwrap().is_some()
    }

    pub fn interrupt(&self) {
        // SAFETY: kill(2) on the launcher's own pid, which this test spawned and has not reaped.
        assert_eq!(unsafe { libc::kill(self.child.id() as i32, libc::SIGINT) }, 0);
    }

    /// The exit and the output, after at most `limit` (then the launcher is interrupted twice,
    /// which kills what still runs, and the output tells where it stood).
    pub fn finish(mut self, limit: Duration) -> TextOutput {
        let started = Instant::now();
        let status = loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                break status;
            }
            if started.elapsed() > limit {
                self.interrupt();
                std::thread::sleep(Duration::from_millis(200));
                self.interrupt();
                break self.child.wait().unwrap();
            }
            std::thread::sleep(Duration::from_millis(50));
        };
        TextOutput { status, stdout: self.reader.join().unwrap() }
    }
}
