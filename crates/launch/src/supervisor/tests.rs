use super::*;
use std::sync::atomic::AtomicBool;
use std::thread;

/// Well above any test's run time: the watchdog kills everything (second interrupt) then.
const WATCHDOG: Duration = Duration::from_secs(10);

/// A child that stops cleanly on SIGINT, saying so.
const STOPPABLE: &str = "trap 'echo got INT; exit 0' INT; echo ready; while true; do sleep 0.05; done";

struct Run {
    outcome: Outcome,
    lines: Vec<(String, String)>,
    elapsed: Duration,
}

impl Run {
    fn launch_lines(&self) -> Vec<&str> {
        self.lines.iter().filter(|(node, _)| node == "launch").map(|(_, line)| line.as_str()).collect()
    }

    fn lines_of(&self, node: &str) -> Vec<&str> {
        self.lines.iter().filter(|(from, _)| from == node).map(|(_, line)| line.as_str()).collect()
    }

    /// Where a line is in the whole output, to check order.
    fn position(&self, node: &str, line: &str) -> usize {
        self.lines
            .iter()
            .position(|(from, text)| from == node && text == line)
            .unwrap_or_else(|| panic!("no line {line:?} from {node} in {:#?}", self.lines))
    }
}

/// A description of `sh -c SCRIPT` nodes: (name, script, extra YAML keys).
fn description(nodes: &[(&str, &str, &str)], run_dir: &Path) -> Description {
    let mut text = String::new();
    for (name, script, extra) in nodes {
        let script = serde_json::to_string(script).unwrap();
        text.push_str(&format!("{name}:\n  executable: sh\n  arguments: [\"-c\", {script}]\n"));
        if !extra.is_empty() {
            text.push_str(&format!("  {extra}\n"));
        }
    }
    Description::parse(&text, Path::new("/cfg/launch.yaml"), run_dir, &[]).unwrap()
}

fn options(grace: Duration) -> Options {
    Options { log_dir: None, grace, search_dirs: Vec::new() }
}

/// Launches with a watchdog, and `interrupt_after` sets interrupts to 1 from another thread.
fn run(description: &Description, options: &Options, interrupt_after: Option<Duration>) -> Run {
    let interrupts = AtomicUsize::new(0);
    let done = AtomicBool::new(false);
    let started = Instant::now();
    let mut lines = Vec::new();
    let outcome = thread::scope(|scope| {
        scope.spawn(|| {
            while !done.load(Ordering::SeqCst) && started.elapsed() < WATCHDOG {
                if interrupt_after.is_some_and(|after| started.elapsed() >= after) {
                    interrupts.fetch_max(1, Ordering::SeqCst);
                }
                thread::sleep(Duration::from_millis(5));
            }
            interrupts.store(2, Ordering::SeqCst);
        });
        let outcome =
            launch(description, options, &interrupts, &mut |node, line| lines.push((node.to_owned(), line.to_owned())));
        done.store(true, Ordering::SeqCst);
        outcome.unwrap()
    });
    let elapsed = started.elapsed();
    assert!(elapsed < Duration::from_secs(8), "took {elapsed:?}: {lines:#?}");
    Run { outcome, lines, elapsed }
}

#[test]
fn start_after_waits_for_a_clean_exit() {
    let dir = tempfile::tempdir().unwrap();
    let nodes = [
        ("b", "test -f ${run_dir}/flag && echo saw flag", "start_after: [a]"),
        ("a", "sleep 0.2; touch ${run_dir}/flag", ""),
    ];
    let run = run(&description(&nodes, dir.path()), &options(Duration::from_secs(2)), None);
    assert_eq!(run.outcome.state("a"), Some(NodeState::Finished));
    assert_eq!(run.outcome.state("b"), Some(NodeState::Finished));
    assert_eq!(run.lines_of("b"), ["saw flag"]);
    assert!(run.position("launch", "a finished") < run.position("b", "saw flag"));
    assert_eq!(run.outcome.exit_code(), 0);
}

#[test]
fn stop_after_sends_sigint_once_the_others_end() {
    let dir = tempfile::tempdir().unwrap();
    let nodes = [("server", STOPPABLE, "stop_after: [client]"), ("client", "sleep 0.3; echo done", "")];
    let run = run(&description(&nodes, dir.path()), &options(Duration::from_secs(2)), None);
    assert_eq!(run.outcome.state("server"), Some(NodeState::Stopped(Exit::Code(0))));
    assert_eq!(run.outcome.state("client"), Some(NodeState::Finished));
    let stopping = run.position("launch", "stopping server (after client)");
    assert!(run.position("launch", "client finished") < stopping);
    assert!(stopping < run.position("server", "got INT"));
    assert!(run.position("server", "got INT") < run.position("launch", "server stopped"));
    assert_eq!(run.outcome.exit_code(), 0);
}

#[test]
fn a_death_stops_the_rest_in_reverse_order() {
    let dir = tempfile::tempdir().unwrap();
    let nodes = [
        ("first", STOPPABLE, ""),
        ("second", STOPPABLE, ""),
        ("doomed", "sleep 0.3; echo bye; exit 3", ""),
        ("later", "echo should not run", "start_after: [first]"),
    ];
    let run = run(&description(&nodes, dir.path()), &options(Duration::from_secs(2)), None);
    let outcome = &run.outcome;
    assert_eq!(outcome.state("doomed"), Some(NodeState::Died(Exit::Code(3))));
    assert_eq!(outcome.state("later"), Some(NodeState::NotStarted));
    assert_eq!(outcome.state("first"), Some(NodeState::Stopped(Exit::Code(0))));
    assert_eq!(outcome.state("second"), Some(NodeState::Stopped(Exit::Code(0))));
    assert_eq!(outcome.failed.as_deref(), Some("doomed"));
    assert_eq!(outcome.exit_code(), 1);
    let ends: Vec<&str> = run.launch_lines().into_iter().filter(|line| !line.contains(" started (pid")).collect();
    assert_eq!(
        ends,
        [
            "doomed died: exit status 3",
            "shutting down: doomed died",
            "later not started",
            "second stopped",
            "first stopped"
        ]
    );
    assert!(run.position("doomed", "bye") < run.position("launch", "doomed died: exit status 3"));
    assert!(run.lines_of("later").is_empty());
}

#[test]
fn a_death_by_signal_names_the_signal() {
    let dir = tempfile::tempdir().unwrap();
    let run = run(&description(&[("victim", "kill -9 $$", "")], dir.path()), &options(Duration::from_secs(2)), None);
    assert!(run.launch_lines().contains(&"victim died: killed by signal 9 (SIGKILL)"), "{:?}", run.lines);
    assert_eq!(run.outcome.state("victim"), Some(NodeState::Died(Exit::Signal(libc::SIGKILL))));
}

#[test]
fn an_interrupt_stops_everything_with_130() {
    let dir = tempfile::tempdir().unwrap();
    let nodes = [("a", STOPPABLE, ""), ("b", "while true; do sleep 0.05; done", ""), ("c", "true", "start_after: [b]")];
    let run = run(&description(&nodes, dir.path()), &options(Duration::from_secs(2)), Some(Duration::from_millis(300)));
    let outcome = &run.outcome;
    assert!(outcome.interrupted);
    assert_eq!(outcome.failed, None);
    assert_eq!(outcome.exit_code(), 130);
    assert_eq!(outcome.state("a"), Some(NodeState::Stopped(Exit::Code(0))));
    assert!(matches!(outcome.state("b"), Some(NodeState::Stopped(_))), "{outcome}");
    assert_eq!(outcome.state("c"), Some(NodeState::NotStarted));
    assert!(run.position("launch", "b stopped") < run.position("launch", "a stopped"));
    assert!(run.elapsed < Duration::from_secs(3), "{:?}", run.elapsed);
}

#[test]
fn a_node_ignoring_sigint_is_killed_after_the_grace() {
    let dir = tempfile::tempdir().unwrap();
    let nodes = [("stubborn", "trap '' INT; while true; do sleep 0.05; done", "")];
    let run = run(
        &description(&nodes, dir.path()),
        &options(Duration::from_millis(300)),
        // Late enough that the shell has set its trap on a loaded machine.
        Some(Duration::from_millis(500)),
    );
    assert!(run.launch_lines().contains(&"stubborn did not stop within 300 ms: killed"), "{:?}", run.lines);
    assert_eq!(run.outcome.state("stubborn"), Some(NodeState::Killed));
    assert_eq!(run.outcome.exit_code(), 130);
    assert!(run.elapsed < Duration::from_secs(3), "{:?}", run.elapsed);
}

#[test]
fn a_second_interrupt_kills_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let nodes = [("stubborn", "trap '' INT; while true; do sleep 0.05; done", "")];
    let interrupts = AtomicUsize::new(2);
    let description = description(&nodes, dir.path());
    let started = Instant::now();
    let mut lines = Vec::new();
    let outcome = launch(&description, &options(Duration::from_secs(30)), &interrupts, &mut |node, line| {
        lines.push(format!("{node}: {line}"))
    })
    .unwrap();
    assert!(started.elapsed() < Duration::from_secs(3));
    assert_eq!(outcome.state("stubborn"), Some(NodeState::Killed));
    assert!(lines.contains(&"launch: second interrupt: killing stubborn".to_owned()), "{lines:?}");
}

#[test]
fn the_last_lines_of_a_fast_child_arrive() {
    let dir = tempfile::tempdir().unwrap();
    let script =
        "i=0; while [ $i -lt 300 ]; do echo line $i; i=$((i+1)); done; printf 'half\\rfull\\r\\n'; printf 'tail' >&2";
    let run = run(&description(&[("fast", script, "")], dir.path()), &options(Duration::from_secs(2)), None);
    // stdout and stderr are separate pipes, so only the order within each is defined.
    let stdout: Vec<&str> = run.lines_of("fast").into_iter().filter(|line| *line != "tail").collect();
    let mut expected: Vec<String> = (0..300).map(|i| format!("line {i}")).collect();
    expected.extend(["half".into(), "full".into()]);
    assert_eq!(stdout, expected);
    assert!(run.lines_of("fast").contains(&"tail"));
    assert!(run.position("fast", "tail") < run.position("launch", "fast finished"));
}

#[test]
fn a_child_closing_its_output_early_is_fine() {
    let dir = tempfile::tempdir().unwrap();
    let nodes = [("quiet", "echo early; exec >&- 2>&-; sleep 0.2", "")];
    let run = run(&description(&nodes, dir.path()), &options(Duration::from_secs(2)), None);
    assert_eq!(run.outcome.state("quiet"), Some(NodeState::Finished));
    assert_eq!(run.lines_of("quiet"), ["early"]);
}

#[test]
fn log_files_hold_each_nodes_lines() {
    let dir = tempfile::tempdir().unwrap();
    let log_dir = dir.path().join("logs/nested");
    let nodes = [("a", "echo one; echo two >&2", ""), ("b", "echo three", "")];
    let options = Options { log_dir: Some(log_dir.clone()), ..options(Duration::from_secs(2)) };
    run(&description(&nodes, dir.path()), &options, None);
    let a_log = std::fs::read_to_string(log_dir.join("a.log")).unwrap();
    assert!(a_log.contains("one\n") && a_log.contains("two\n"), "{a_log:?}");
    assert_eq!(std::fs::read_to_string(log_dir.join("b.log")).unwrap(), "three\n");
}

#[test]
fn a_missing_executable_starts_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let text = format!(
        "a:\n  executable: sh\n  arguments: [-c, 'touch {}/flag']\nb:\n  executable: no-such-program-wgail\n",
        dir.path().display()
    );
    let description = Description::parse(&text, Path::new("/cfg/launch.yaml"), dir.path(), &[]).unwrap();
    let options = Options { search_dirs: vec![PathBuf::from("/nowhere")], ..options(Duration::from_secs(1)) };
    let error = launch(&description, &options, &AtomicUsize::new(0), &mut |_, _| {}).unwrap_err();
    let message = error.to_string();
    assert!(
        message.starts_with("node b: executable \"no-such-program-wgail\" not found (looked in /nowhere, "),
        "{message}"
    );
    thread::sleep(Duration::from_millis(100));
    assert!(!dir.path().join("flag").exists());
}

#[test]
fn the_outcome_records_resolved_command_lines() {
    let dir = tempfile::tempdir().unwrap();
    let run = run(&description(&[("a", "exit 0", "")], dir.path()), &options(Duration::from_secs(1)), None);
    let command = &run.outcome.nodes[0].command;
    assert!(Path::new(&command[0]).is_absolute() && command[0].ends_with("/sh"), "{command:?}");
    assert_eq!(&command[1..], ["-c", "exit 0"]);
    assert!(run.outcome.to_string().contains("a     finished     0"), "{}", run.outcome);
}

#[test]
fn a_node_killed_on_a_planned_stop_fails_the_launch() {
    let dir = tempfile::tempdir().unwrap();
    let nodes = [
        // Late enough that the other shell has set its trap when the SIGINT comes.
        ("quick", "sleep 0.3; exit 0", ""),
        ("stubborn", "trap '' INT; while true; do sleep 0.05; done", "stop_after: [quick]"),
    ];
    let run = run(&description(&nodes, dir.path()), &options(Duration::from_millis(300)), None);
    assert_eq!(run.outcome.state("stubborn"), Some(NodeState::Killed));
    assert_eq!(run.outcome.exit_code(), 1, "its SIGINT cleanup did not happen: {}", run.outcome);
}

#[test]
fn a_launcher_that_inherited_sigint_ignored_still_stops_its_nodes_cleanly() {
    // As when started as a background job of a script. Process-wide, which is harmless to
    // the other tests: every child gets the default disposition back.
    // SAFETY: setting a signal's disposition; nothing here relies on a SIGINT handler.
    let previous = unsafe { libc::signal(libc::SIGINT, libc::SIG_IGN) };
    let dir = tempfile::tempdir().unwrap();
    let nodes = [("server", STOPPABLE, "stop_after: [client]"), ("client", "sleep 0.3", "")];
    let run = run(&description(&nodes, dir.path()), &options(Duration::from_secs(2)), None);
    // SAFETY: as above.
    unsafe { libc::signal(libc::SIGINT, previous) };
    assert_eq!(run.outcome.state("server"), Some(NodeState::Stopped(Exit::Code(0))), "{}", run.outcome);
    assert!(run.position("server", "got INT") < run.position("launch", "server stopped"));
}

#[test]
fn a_nodes_env_reaches_its_process() {
    let dir = tempfile::tempdir().unwrap();
    let nodes =
        [("a", "echo \"keystore=$ROS_SECURITY_KEYSTORE\"", "env: {ROS_SECURITY_KEYSTORE: \"${run_dir}/keys\"}")];
    let run = run(&description(&nodes, dir.path()), &options(Duration::from_secs(2)), None);
    assert_eq!(run.lines_of("a"), [format!("keystore={}/keys", dir.path().display())]);
    assert_eq!(run.outcome.exit_code(), 0);
}
