//! Whether a participant's DDS threads still run. RustDDS 0.15.1 ends a participant's event-loop
//! and discovery threads when their poll returns EINTR, which Linux does after the process is
//! stopped and continued (SIGSTOP or Ctrl-Z, then SIGCONT or `fg`). The participant is then
//! deaf and mute, and making an entity on it deadlocks, so a node watches its participant's
//! threads and stops with an error that says so.

use std::collections::{BTreeSet, HashMap};
use std::future::Future;
use std::sync::{Mutex, MutexGuard, OnceLock};
use std::time::Duration;

use ros2_client::Context;
use rustdds::{RTPSEntity as _, GUID};

use crate::DdsError;

/// The thread-name prefix RustDDS gives its participants' threads ("RustDDS Participant 0 event
/// loop", "RustDDS discovery thread"), as Linux keeps it: the first 15 bytes.
const THREAD_PREFIX: &str = "RustDDS ";

/// How often a watch looks at its threads.
const CHECK_PERIOD: Duration = Duration::from_millis(250);

/// The watch of each participant built here, by GUID.
fn registry() -> MutexGuard<'static, HashMap<GUID, ParticipantWatch>> {
    static REGISTRY: OnceLock<Mutex<HashMap<GUID, ParticipantWatch>>> = OnceLock::new();
    REGISTRY.get_or_init(Default::default).lock().unwrap_or_else(|e| e.into_inner())
}

/// The thread ids of this process's RustDDS threads.
fn rustdds_threads() -> BTreeSet<u32> {
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else { return BTreeSet::new() };
    tasks
        .flatten()
        .filter_map(|task| {
            let tid = task.file_name().to_str()?.parse().ok()?;
            let name = std::fs::read_to_string(task.path().join("comm")).ok()?;
            name.starts_with(THREAD_PREFIX).then_some(tid)
        })
        .collect()
}

/// Builds a participant with `build` and records the threads it started, which are the RustDDS
/// threads that were not there before. Builds are serialized so that two at once cannot take
/// each other's threads.
pub(crate) fn build_recorded<P: rustdds::RTPSEntity, E>(
    domain_id: u16,
    build: impl FnOnce() -> Result<P, E>,
) -> Result<P, E> {
    static BUILDING: Mutex<()> = Mutex::new(());
    let _one_at_a_time = BUILDING.lock().unwrap_or_else(|e| e.into_inner());
    let before = rustdds_threads();
    let participant = build()?;
    let threads = rustdds_threads().difference(&before).copied().collect();
    registry().insert(participant.guid(), ParticipantWatch { threads, domain_id });
    Ok(participant)
}

/// Watches the DDS threads of one context's participant.
#[derive(Clone, Default)]
pub struct ParticipantWatch {
    threads: Vec<u32>,
    domain_id: u16,
}

impl ParticipantWatch {
    /// A watch over `context`'s participant; one not built by [`crate::DdsConfig::context`]
    /// (or on a system without `/proc`) has no recorded threads and always counts as running.
    pub fn new(context: &Context) -> Self {
        registry().get(&context.domain_participant().guid()).cloned().unwrap_or_default()
    }

    /// Whether every thread the participant started is still running.
    pub fn running(&self) -> bool {
        let alive = rustdds_threads();
        self.threads.iter().all(|tid| alive.contains(tid))
    }

    /// An error once the participant's threads have ended, `Ok` while they run.
    pub fn check(&self) -> Result<(), DdsError> {
        if self.running() {
            Ok(())
        } else {
            Err(DdsError::ParticipantStopped { domain_id: self.domain_id })
        }
    }

    /// Completes, with the error that says so, when the participant's threads have ended.
    pub async fn stopped(&self) -> DdsError {
        let mut ticks = tokio::time::interval(CHECK_PERIOD);
        while self.running() {
            ticks.tick().await;
        }
        DdsError::ParticipantStopped { domain_id: self.domain_id }
    }

    /// Completes when `shutdown` does or when the participant stops, whichever is first; a node
    /// passes this as its shutdown and calls [`ParticipantWatch::check`] once it has stopped.
    pub async fn or_stopped(&self, shutdown: impl Future<Output = ()>) {
        tokio::select! {
            _ = shutdown => {}
            _ = self.stopped() => {
                tracing::error!("the DDS participant in domain {} has stopped; shutting down", self.domain_id);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::DdsConfig;

    #[test]
    fn a_new_participant_records_its_threads_and_they_run() {
        let context = DdsConfig::loopback(206).context().unwrap();
        let watch = ParticipantWatch::new(&context);
        // The event loop and discovery.
        assert_eq!(watch.threads.len(), 2, "{:?}", watch.threads);
        assert!(watch.running());
        watch.check().unwrap();
    }

    #[test]
    fn a_watch_whose_threads_are_gone_reports_the_participant_stopped() {
        let watch = ParticipantWatch { threads: vec![u32::MAX], domain_id: 206 };
        let message = watch.check().unwrap_err().to_string();
        assert!(message.contains("domain 206") && message.contains("SIGSTOP"), "{message}");
    }
}
