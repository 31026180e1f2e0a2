//! How a launch ended, per node and overall, so a caller can print it and pick an exit code.

use std::fmt;
use std::os::unix::process::ExitStatusExt;

/// How a process ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exit {
    Code(i32),
    Signal(i32),
    /// `wait` itself failed, so the status is lost.
    Unknown,
}

/// The final state of one node.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NodeState {
    /// Never started: the launch shut down first, or a start_after node did not exit 0.
    NotStarted,
    /// Exited 0 on its own.
    Finished,
    /// Exited after the launcher's SIGINT with 0, 130 or by SIGINT itself.
    Stopped(Exit),
    /// Exited otherwise: nonzero, or by a signal the launcher did not send.
    Died(Exit),
    /// SIGKILLed by the launcher (grace exceeded or second interrupt).
    Killed,
}

/// One node's line of the outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeOutcome {
    pub name: String,
    /// The resolved program followed by its arguments.
    pub command: Vec<String>,
    pub state: NodeState,
}

/// The whole launch: nodes in file order, whether it was interrupted, and the first failure.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    pub nodes: Vec<NodeOutcome>,
    pub interrupted: bool,
    /// The first node that died or could not start.
    pub failed: Option<String>,
}

impl Outcome {
    /// 1 when a node failed (even if also interrupted: the failure is the news), or had to be
    /// killed in a launch nobody interrupted (its SIGINT cleanup, a bag's end say, did not
    /// happen); 130 when interrupted; 0 when clean.
    pub fn exit_code(&self) -> i32 {
        let killed = self.nodes.iter().any(|node| node.state == NodeState::Killed);
        match (&self.failed, self.interrupted) {
            (Some(_), _) => 1,
            (None, false) if killed => 1,
            (None, true) => 130,
            (None, false) => 0,
        }
    }

    /// The state of the named node, for callers and tests.
    pub fn state(&self, node: &str) -> Option<NodeState> {
        self.nodes.iter().find(|outcome| outcome.name == node).map(|outcome| outcome.state)
    }
}

impl From<std::process::ExitStatus> for Exit {
    fn from(status: std::process::ExitStatus) -> Self {
        match (status.code(), status.signal()) {
            (Some(code), _) => Exit::Code(code),
            (None, Some(signal)) => Exit::Signal(signal),
            (None, None) => Exit::Unknown,
        }
    }
}

/// The usual name of a signal, for messages.
fn signal_name(signal: i32) -> Option<&'static str> {
    Some(match signal {
        libc::SIGHUP => "SIGHUP",
        libc::SIGINT => "SIGINT",
        libc::SIGQUIT => "SIGQUIT",
        libc::SIGILL => "SIGILL",
        libc::SIGTRAP => "SIGTRAP",
        libc::SIGABRT => "SIGABRT",
        libc::SIGBUS => "SIGBUS",
        libc::SIGFPE => "SIGFPE",
        libc::SIGKILL => "SIGKILL",
        libc::SIGUSR1 => "SIGUSR1",
        libc::SIGSEGV => "SIGSEGV",
        libc::SIGUSR2 => "SIGUSR2",
        libc::SIGPIPE => "SIGPIPE",
        libc::SIGALRM => "SIGALRM",
        libc::SIGTERM => "SIGTERM",
        _ => return None,
    })
}

impl fmt::Display for Exit {
    /// "exit status 3" / "killed by signal 9 (SIGKILL)".
    fn fmt(&self, formatter: &mut fmt::Formatter) -> fmt::Result {
        match *self {
            Exit::Code(code) => write!(formatter, "exit status {code}"),
            Exit::Signal(signal) => match signal_name(signal) {
                Some(name) => write!(formatter, "killed by signal {signal} ({name})"),
                None => write!(formatter, "killed by signal {signal}"),
            },
            Exit::Unknown => formatter.write_str("unknown exit status"),
        }
    }
}

impl fmt::Display for NodeState {
    fn fmt(&self, formatter: &mut fmt::Formatter) -> fmt::Result {
        formatter.write_str(match self {
            NodeState::NotStarted => "not started",
            NodeState::Finished => "finished",
            NodeState::Stopped(_) => "stopped",
            NodeState::Died(_) => "died",
            NodeState::Killed => "killed",
        })
    }
}

/// The exit column of the table: "0", "3", "SIGINT", or "-" when the node never ran.
fn exit_column(state: NodeState) -> String {
    let exit = match state {
        NodeState::NotStarted => return "-".into(),
        NodeState::Finished => Exit::Code(0),
        NodeState::Killed => Exit::Signal(libc::SIGKILL),
        NodeState::Stopped(exit) | NodeState::Died(exit) => exit,
    };
    match exit {
        Exit::Code(code) => code.to_string(),
        Exit::Signal(signal) => signal_name(signal).map_or_else(|| format!("signal {signal}"), str::to_owned),
        Exit::Unknown => "?".into(),
    }
}

impl fmt::Display for Outcome {
    /// A short table: node, state, exit status.
    fn fmt(&self, formatter: &mut fmt::Formatter) -> fmt::Result {
        let name_width = self.nodes.iter().map(|node| node.name.len()).chain([4]).max().unwrap_or(4);
        writeln!(formatter, "{:name_width$}  {:11}  exit", "node", "state")?;
        for node in &self.nodes {
            let state = node.state.to_string();
            writeln!(formatter, "{:name_width$}  {state:11}  {}", node.name, exit_column(node.state))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node(name: &str, state: NodeState) -> NodeOutcome {
        NodeOutcome { name: name.into(), command: vec!["sh".into()], state }
    }

    #[test]
    fn table_lists_nodes_states_and_exits() {
        let outcome = Outcome {
            nodes: vec![
                node("sim", NodeState::Stopped(Exit::Signal(libc::SIGINT))),
                node("recorder", NodeState::Finished),
                node("trainer", NodeState::Died(Exit::Code(3))),
                node("policy", NodeState::NotStarted),
                node("x", NodeState::Killed),
            ],
            interrupted: false,
            failed: Some("trainer".into()),
        };
        let expected = "\
node      state        exit
sim       stopped      SIGINT
recorder  finished     0
trainer   died         3
policy    not started  -
x         killed       SIGKILL
";
        assert_eq!(outcome.to_string(), expected);
        assert_eq!(outcome.exit_code(), 1);
    }

    #[test]
    fn exit_messages_name_codes_and_signals() {
        assert_eq!(Exit::Code(3).to_string(), "exit status 3");
        assert_eq!(Exit::Signal(9).to_string(), "killed by signal 9 (SIGKILL)");
        assert_eq!(Exit::Signal(64).to_string(), "killed by signal 64");
    }

    #[test]
    fn exit_code_prefers_failure_then_interrupt() {
        let mut outcome = Outcome { nodes: Vec::new(), interrupted: false, failed: None };
        assert_eq!(outcome.exit_code(), 0);
        outcome.interrupted = true;
        assert_eq!(outcome.exit_code(), 130);
        outcome.failed = Some("a".into());
        assert_eq!(outcome.exit_code(), 1);
    }
}
