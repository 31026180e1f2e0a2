//! Helpers for the integration tests in `tests/tests/`: where the project's Python environment
//! is, and running foreign peers with a bounded lifetime.

pub mod conformance;

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The repository root.
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

/// The Python of the project's environment, which `scripts/setup` installs.
pub fn python() -> PathBuf {
    let python = Path::new(env!("WGAIL_DEPS_DIR")).join("venv/bin/python");
    assert!(python.is_file(), "{} is missing: run scripts/setup", python.display());
    python
}

/// A command running one of the Python peers in `tests/python/`.
pub fn python_peer(script: &str) -> Command {
    let mut command = Command::new(python());
    command.arg(repo_root().join("tests/python").join(script));
    command
}

/// A Python peer in `tests/python/` that uses Cyclone DDS, kept on loopback by
/// `configs/cyclonedds-loopback.xml`.
pub fn cyclone_peer(script: &str) -> Command {
    let config = repo_root().join("configs/cyclonedds-loopback.xml");
    let mut command = python_peer(script);
    command.env("CYCLONEDDS_URI", format!("file://{}", config.display()));
    command
}

/// A child process that is killed when dropped, so a failing test leaves nothing running.
pub struct BoundedChild {
    child: Child,
    what: String,
}

/// What a finished child printed.
#[derive(Debug)]
pub struct Finished {
    pub success: bool,
    pub stdout: String,
    pub stderr: String,
}

impl BoundedChild {
    pub fn spawn(mut command: Command, what: &str) -> Self {
        let child = command
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("could not start {what}: {e}"));
        BoundedChild { child, what: what.to_owned() }
    }

    /// Waits for the child to exit, killing it after `limit`.
    pub fn wait(mut self, limit: Duration) -> Finished {
        let deadline = Instant::now() + limit;
        let status = loop {
            if let Some(status) = self.child.try_wait().expect("try_wait") {
                break status;
            }
            if Instant::now() > deadline {
                let _ = self.child.kill();
                let _ = self.child.wait();
                let stderr = read_all(self.child.stderr.take());
                panic!("{} did not finish within {limit:?}; stderr:\n{stderr}", self.what);
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        Finished {
            success: status.success(),
            stdout: read_all(self.child.stdout.take()),
            stderr: read_all(self.child.stderr.take()),
        }
    }
}

impl Drop for BoundedChild {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

fn read_all(pipe: Option<impl Read>) -> String {
    let mut text = String::new();
    if let Some(mut pipe) = pipe {
        let _ = pipe.read_to_string(&mut text);
    }
    text
}
