//! What the launch tests share: one whole stack at a time, and a `wgail launch` run bounded
//! in time with its output gathered.

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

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
