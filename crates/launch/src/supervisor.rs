//! Running the nodes: start order, stop_after, output forwarding, and a shutdown that stops
//! consumers before the producers they talk to.

use crate::description::{Description, Node};
use crate::lines::{self, Event};
use crate::outcome::{Exit, NodeOutcome, NodeState, Outcome};
use crate::resolve;
use std::fs::File;
use std::io::Write;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc::{self, Receiver, Sender};
use std::time::{Duration, Instant};
use thiserror::Error;

/// How often children are polled for exit and interrupts are checked.
const POLL: Duration = Duration::from_millis(20);
/// How long to wait for a dead child's pipes to close: a grandchild may hold them open.
const DRAIN_LIMIT: Duration = Duration::from_secs(1);

/// How to run a description.
#[derive(Debug, Clone)]
pub struct Options {
    /// Where `<node>.log` files go (created if missing); `None` for no log files.
    pub log_dir: Option<PathBuf>,
    /// How long a node may take to exit after SIGINT before it is SIGKILLed.
    pub grace: Duration,
    /// Searched in order before PATH for executables without a '/'.
    pub search_dirs: Vec<PathBuf>,
}

/// Why a launch could not begin; nothing has been started when one of these is returned.
#[derive(Debug, Error)]
pub enum LaunchError {
    #[error("node {node}: executable {executable:?} not found (looked in {})", path_list(searched))]
    ExecutableNotFound { node: String, executable: String, searched: Vec<PathBuf> },
    #[error("node {node}: {key} names unknown node {name:?}")]
    UnknownNode { node: String, key: &'static str, name: String },
    #[error("cannot create log directory {}: {source}", path.display())]
    LogDir { path: PathBuf, source: std::io::Error },
    #[error("node {node}: cannot open log file {}: {source}", path.display())]
    LogFile { node: String, path: PathBuf, source: std::io::Error },
}

fn path_list(paths: &[PathBuf]) -> String {
    paths.iter().map(|path| path.display().to_string()).collect::<Vec<_>>().join(", ")
}

/// Runs every node of `description` until none runs and none can start any more.
///
/// `out(node, line)` gets each output line of each node, and the launcher's own reports with
/// node "launch". `interrupts` counts the caller's SIGINTs: 1 starts a shutdown, 2 kills all.
pub fn launch(
    description: &Description,
    options: &Options,
    interrupts: &AtomicUsize,
    out: &mut dyn FnMut(&str, &str),
) -> Result<Outcome, LaunchError> {
    let slots = prepare(description, options)?;
    let (sender, events) = mpsc::channel();
    let supervisor = Supervisor {
        slots,
        grace: options.grace,
        interrupts,
        out,
        events,
        sender,
        shutting_down: false,
        interrupted: false,
        killed_all: false,
        failed: None,
    };
    Ok(supervisor.run())
}

/// One node's bookkeeping during a launch.
struct Slot<'a> {
    node: &'a Node,
    program: PathBuf,
    start_after: Vec<usize>,
    stop_after: Vec<usize>,
    log: Option<Log>,
    phase: Phase,
}

struct Log {
    path: PathBuf,
    file: File,
}

enum Phase {
    Pending,
    Running(Running),
    Done(NodeState),
}

struct Running {
    child: Child,
    /// When the launcher sent SIGINT, which starts the grace period.
    interrupted_at: Option<Instant>,
    killed: bool,
    /// Pipes not yet at end of file; the exit is reported only once both are drained.
    open_pipes: usize,
    /// The exit status once reaped (after which the pid must not be signalled), and when.
    exited: Option<(Exit, Instant)>,
}

/// Everything that can fail before a launch: programs, dependency names, log files.
fn prepare<'a>(description: &'a Description, options: &Options) -> Result<Vec<Slot<'a>>, LaunchError> {
    let path_variable = std::env::var_os("PATH");
    let programs = description
        .nodes
        .iter()
        .map(|node| {
            resolve::program(&node.executable, &options.search_dirs, path_variable.as_deref()).map_err(|not_found| {
                LaunchError::ExecutableNotFound {
                    node: node.name.clone(),
                    executable: node.executable.clone(),
                    searched: not_found.searched,
                }
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    if let Some(dir) = &options.log_dir {
        std::fs::create_dir_all(dir).map_err(|source| LaunchError::LogDir { path: dir.clone(), source })?;
    }
    description
        .nodes
        .iter()
        .zip(programs)
        .map(|(node, program)| {
            Ok(Slot {
                node,
                program,
                start_after: indices(description, node, "start_after", &node.start_after)?,
                stop_after: indices(description, node, "stop_after", &node.stop_after)?,
                log: options.log_dir.as_deref().map(|dir| open_log(dir, node)).transpose()?,
                phase: Phase::Pending,
            })
        })
        .collect()
}

fn indices(
    description: &Description,
    node: &Node,
    key: &'static str,
    names: &[String],
) -> Result<Vec<usize>, LaunchError> {
    names
        .iter()
        .map(|name| {
            description.nodes.iter().position(|other| other.name == *name).ok_or_else(|| LaunchError::UnknownNode {
                node: node.name.clone(),
                key,
                name: name.clone(),
            })
        })
        .collect()
}

/// Appends, so a relaunch into the same run directory keeps the earlier lines.
fn open_log(dir: &Path, node: &Node) -> Result<Log, LaunchError> {
    let path = dir.join(format!("{}.log", node.name));
    let file = File::options().create(true).append(true).open(&path).map_err(|source| LaunchError::LogFile {
        node: node.name.clone(),
        path: path.clone(),
        source,
    })?;
    Ok(Log { path, file })
}

/// "20 s" for whole seconds, else "300 ms".
fn duration_text(duration: Duration) -> String {
    if duration.subsec_millis() == 0 && duration.as_secs() > 0 {
        format!("{} s", duration.as_secs())
    } else {
        format!("{} ms", duration.as_millis())
    }
}

/// Signals the child's whole process group, as a terminal Ctrl-C would; only called while
/// the child is unreaped, so its pid (the group id) cannot have been reused.
fn signal(child: &Child, signal: libc::c_int) {
    let Ok(group) = libc::pid_t::try_from(child.id()) else {
        return;
    };
    // SAFETY: kill has no memory effects; a vanished group just yields ESRCH.
    unsafe {
        libc::kill(-group, signal);
    }
}

/// Stopped when the launcher asked (SIGINT) and the node complied: 0, 130 (the shell
/// convention for "interrupted") or death by SIGINT.
fn classify(exit: Exit, running: &Running) -> NodeState {
    let interrupted = running.interrupted_at.is_some();
    match exit {
        Exit::Signal(libc::SIGKILL) if running.killed => NodeState::Killed,
        Exit::Code(0 | 130) | Exit::Signal(libc::SIGINT) if interrupted => NodeState::Stopped(exit),
        Exit::Code(0) => NodeState::Finished,
        _ => NodeState::Died(exit),
    }
}

/// A start_after dependency counts as met only on exit status 0.
fn exited_zero(state: NodeState) -> bool {
    matches!(state, NodeState::Finished | NodeState::Stopped(Exit::Code(0)))
}

enum Readiness {
    Ready,
    Waiting,
    /// This start_after node ended without status 0, so the node can never start.
    Blocked(usize),
}

struct Supervisor<'a, 'o> {
    slots: Vec<Slot<'a>>,
    grace: Duration,
    interrupts: &'a AtomicUsize,
    out: &'o mut dyn FnMut(&str, &str),
    events: Receiver<Event>,
    /// Cloned into each reader thread.
    sender: Sender<Event>,
    shutting_down: bool,
    interrupted: bool,
    killed_all: bool,
    failed: Option<String>,
}

impl Supervisor<'_, '_> {
    fn run(mut self) -> Outcome {
        self.start_ready();
        while self.slots.iter().any(|slot| !matches!(slot.phase, Phase::Done(_))) {
            self.pump_events();
            self.watch_interrupts();
            self.reap();
            self.kill_after_grace();
            if self.shutting_down {
                self.stop_last_running();
            } else {
                self.stop_after();
                self.start_ready();
                self.give_up_on_unreachable();
            }
        }
        self.outcome()
    }

    fn report(&mut self, line: &str) {
        (self.out)("launch", line);
    }

    fn name(&self, index: usize) -> &str {
        &self.slots[index].node.name
    }

    fn names(&self, indices: &[usize]) -> String {
        indices.iter().map(|&index| self.name(index)).collect::<Vec<_>>().join(", ")
    }

    /// Waits up to one poll period for output, then handles what came, bounded in time so a
    /// chatty node cannot starve the exit checks.
    fn pump_events(&mut self) {
        let Ok(first) = self.events.recv_timeout(POLL) else {
            return;
        };
        let deadline = Instant::now() + POLL;
        self.handle(first);
        while Instant::now() < deadline {
            match self.events.try_recv() {
                Ok(event) => self.handle(event),
                Err(_) => return,
            }
        }
    }

    fn handle(&mut self, event: Event) {
        match event {
            Event::Line { node, text } => {
                (self.out)(&self.slots[node].node.name, &text);
                self.log(node, &text);
            }
            Event::Closed { node } => {
                if let Phase::Running(running) = &mut self.slots[node].phase {
                    running.open_pipes -= 1;
                }
            }
        }
    }

    /// A log file that cannot be written is reported once and dropped; the launch goes on.
    fn log(&mut self, index: usize, text: &str) {
        let slot = &mut self.slots[index];
        let Some(log) = &mut slot.log else { return };
        let Err(error) = writeln!(log.file, "{text}") else {
            return;
        };
        let message = format!("cannot write {}: {error}; no more log lines for {}", log.path.display(), slot.node.name);
        slot.log = None;
        self.report(&message);
    }

    fn watch_interrupts(&mut self) {
        let count = self.interrupts.load(Ordering::SeqCst);
        if count >= 1 && !self.interrupted {
            self.interrupted = true;
            self.begin_shutdown("interrupted");
        }
        if count >= 2 && !self.killed_all {
            self.killed_all = true;
            self.kill_all();
        }
    }

    fn kill_all(&mut self) {
        let mut killed = Vec::new();
        for (index, slot) in self.slots.iter_mut().enumerate() {
            if let Phase::Running(running) = &mut slot.phase {
                if running.exited.is_none() {
                    signal(&running.child, libc::SIGKILL);
                    running.killed = true;
                    killed.push(index);
                }
            }
        }
        if !killed.is_empty() {
            let message = format!("second interrupt: killing {}", self.names(&killed));
            self.report(&message);
        }
    }

    /// Notes exits, and ends a node once its exit is known and its output drained.
    fn reap(&mut self) {
        let mut ended = Vec::new();
        for (index, slot) in self.slots.iter_mut().enumerate() {
            let Phase::Running(running) = &mut slot.phase else {
                continue;
            };
            if running.exited.is_none() {
                running.exited = match running.child.try_wait() {
                    Ok(None) => None,
                    Ok(Some(status)) => Some((status.into(), Instant::now())),
                    Err(_) => Some((Exit::Unknown, Instant::now())),
                };
            }
            let Some((exit, exited_at)) = running.exited else {
                continue;
            };
            if running.open_pipes == 0 || exited_at.elapsed() >= DRAIN_LIMIT {
                let state = classify(exit, running);
                slot.phase = Phase::Done(state);
                ended.push((index, state));
            }
        }
        for (index, state) in ended {
            self.report_end(index, state);
        }
    }

    fn report_end(&mut self, index: usize, state: NodeState) {
        let name = self.name(index).to_owned();
        match state {
            NodeState::Finished => self.report(&format!("{name} finished")),
            NodeState::Stopped(_) => self.report(&format!("{name} stopped")),
            NodeState::Died(exit) => {
                self.report(&format!("{name} died: {exit}"));
                self.fail(&name);
                self.begin_shutdown(&format!("{name} died"));
            }
            // Killed is reported when the SIGKILL is sent; NotStarted never ran.
            NodeState::Killed | NodeState::NotStarted => {}
        }
    }

    fn fail(&mut self, name: &str) {
        self.failed.get_or_insert_with(|| name.to_owned());
    }

    fn begin_shutdown(&mut self, reason: &str) {
        if self.shutting_down {
            return;
        }
        self.shutting_down = true;
        self.report(&format!("shutting down: {reason}"));
        for index in 0..self.slots.len() {
            if matches!(self.slots[index].phase, Phase::Pending) {
                self.slots[index].phase = Phase::Done(NodeState::NotStarted);
                let message = format!("{} not started", self.name(index));
                self.report(&message);
            }
        }
    }

    fn kill_after_grace(&mut self) {
        let mut killed = Vec::new();
        for (index, slot) in self.slots.iter_mut().enumerate() {
            let Phase::Running(running) = &mut slot.phase else {
                continue;
            };
            let overdue = running.interrupted_at.is_some_and(|at| at.elapsed() >= self.grace);
            if overdue && !running.killed && running.exited.is_none() {
                signal(&running.child, libc::SIGKILL);
                running.killed = true;
                killed.push(index);
            }
        }
        for index in killed {
            let message = format!("{} did not stop within {}: killed", self.name(index), duration_text(self.grace));
            self.report(&message);
        }
    }

    /// Shutdown goes in reverse file order, one node at a time: consumers are declared after
    /// the sims they talk to, and stop first.
    fn stop_last_running(&mut self) {
        let Some(slot) = self.slots.iter_mut().rev().find(|slot| matches!(slot.phase, Phase::Running(_))) else {
            return;
        };
        let Phase::Running(running) = &mut slot.phase else {
            return;
        };
        if running.interrupted_at.is_none() && running.exited.is_none() {
            signal(&running.child, libc::SIGINT);
            running.interrupted_at = Some(Instant::now());
        }
    }

    fn stop_after(&mut self) {
        for index in 0..self.slots.len() {
            let slot = &self.slots[index];
            let Phase::Running(running) = &slot.phase else {
                continue;
            };
            let all_ended = slot.stop_after.iter().all(|&other| matches!(self.slots[other].phase, Phase::Done(_)));
            if slot.stop_after.is_empty() || !all_ended || running.interrupted_at.is_some() || running.exited.is_some()
            {
                continue;
            }
            signal(&running.child, libc::SIGINT);
            let message = format!("stopping {} (after {})", self.name(index), self.names(&slot.stop_after));
            if let Phase::Running(running) = &mut self.slots[index].phase {
                running.interrupted_at = Some(Instant::now());
            }
            self.report(&message);
        }
    }

    fn readiness(&self, index: usize) -> Readiness {
        let mut readiness = Readiness::Ready;
        for &dependency in &self.slots[index].start_after {
            match self.slots[dependency].phase {
                Phase::Done(state) if exited_zero(state) => {}
                Phase::Done(_) => return Readiness::Blocked(dependency),
                Phase::Pending | Phase::Running(_) => readiness = Readiness::Waiting,
            }
        }
        readiness
    }

    fn start_ready(&mut self) {
        for index in 0..self.slots.len() {
            if self.shutting_down {
                return;
            }
            if !matches!(self.slots[index].phase, Phase::Pending) {
                continue;
            }
            match self.readiness(index) {
                Readiness::Waiting => {}
                Readiness::Ready => self.start(index),
                Readiness::Blocked(dependency) => {
                    let name = self.name(index).to_owned();
                    self.slots[index].phase = Phase::Done(NodeState::NotStarted);
                    self.report(&format!("{name} not started: {} did not exit with status 0", self.name(dependency)));
                    self.fail(&name);
                    self.begin_shutdown(&format!("{name} cannot start"));
                }
            }
        }
    }

    fn start(&mut self, index: usize) {
        let slot = &mut self.slots[index];
        let mut command = Command::new(&slot.program);
        command
            .args(&slot.node.arguments)
            .envs(slot.node.env.iter().map(|(key, value)| (key, value)))
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .process_group(0);
        // SAFETY: prctl and signal are async-signal-safe; between fork and exec they only set
        // the child's death signal and dispositions.
        // A node whose launcher dies without stopping it (SIGKILL, a panic) gets SIGINT then,
        // instead of running on alone in its own process group. And SIGINT, the stop signal,
        // must reach it: a launcher started as a background job (`wgail launch … &` in a
        // script) inherits SIGINT and SIGQUIT ignored, and a shell cannot trap those.
        unsafe {
            command.pre_exec(|| {
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGINT);
                libc::signal(libc::SIGINT, libc::SIG_DFL);
                libc::signal(libc::SIGQUIT, libc::SIG_DFL);
                Ok(())
            });
        }
        let spawned = command.spawn();
        let name = slot.node.name.clone();
        match spawned {
            Ok(mut child) => {
                let mut open_pipes = 0;
                if let Some(stdout) = child.stdout.take() {
                    lines::forward(index, stdout, self.sender.clone());
                    open_pipes += 1;
                }
                if let Some(stderr) = child.stderr.take() {
                    lines::forward(index, stderr, self.sender.clone());
                    open_pipes += 1;
                }
                let message = format!("{name} started (pid {}): {}", child.id(), command_line(slot).join(" "));
                slot.phase =
                    Phase::Running(Running { child, interrupted_at: None, killed: false, open_pipes, exited: None });
                self.report(&message);
            }
            Err(error) => {
                let message = format!("{name} could not start: {}: {error}", slot.program.display());
                slot.phase = Phase::Done(NodeState::NotStarted);
                self.report(&message);
                self.fail(&name);
                self.begin_shutdown(&format!("{name} could not start"));
            }
        }
    }

    /// With nothing running, pending nodes can only wait on each other (a start_after cycle
    /// in a hand-built description): give up on them rather than wait forever.
    fn give_up_on_unreachable(&mut self) {
        if self.slots.iter().any(|slot| matches!(slot.phase, Phase::Running(_))) {
            return;
        }
        for index in 0..self.slots.len() {
            if matches!(self.slots[index].phase, Phase::Pending) {
                let name = self.name(index).to_owned();
                self.slots[index].phase = Phase::Done(NodeState::NotStarted);
                self.report(&format!("{name} not started: its start_after nodes can never all finish"));
                self.fail(&name);
            }
        }
    }

    fn outcome(self) -> Outcome {
        let nodes = self
            .slots
            .iter()
            .map(|slot| NodeOutcome {
                name: slot.node.name.clone(),
                command: command_line(slot),
                state: match slot.phase {
                    Phase::Done(state) => state,
                    Phase::Pending | Phase::Running(_) => NodeState::NotStarted,
                },
            })
            .collect();
        Outcome { nodes, interrupted: self.interrupted, failed: self.failed }
    }
}

fn command_line(slot: &Slot) -> Vec<String> {
    std::iter::once(slot.program.display().to_string()).chain(slot.node.arguments.iter().cloned()).collect()
}

#[cfg(test)]
mod tests;
