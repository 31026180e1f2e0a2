//! Sims on other hosts: network namespaces joined by veth pairs to a bridge stand in for three
//! machines on a LAN, two running a lockstep sim node each and one the trainer. Discovery is
//! RustDDS's multicast, over the bridge. All traffic stays inside the namespaces the test makes
//! (the bridge too has one of its own), and they are removed when it ends.
//!
//! It needs root (CI runs as root); without it the test says so and skips, except under
//! `CI=true`, where it fails.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Inside the namespaces no other test's traffic can reach, but a domain of its own all the same.
const DOMAIN: &str = "201";
const SUBNET: &str = "10.231.0";

/// The namespaces of one test run, removed (with everything running in them) on drop.
struct Lan {
    prefix: String,
    hosts: Vec<&'static str>,
    nodes: Vec<Child>,
}

fn ip(args: &[&str]) -> Result<(), String> {
    let output = Command::new("ip").args(args).output().map_err(|e| format!("ip {}: {e}", args.join(" ")))?;
    if output.status.success() {
        Ok(())
    } else {
        Err(format!("ip {}: {}", args.join(" "), String::from_utf8_lossy(&output.stderr).trim()))
    }
}

impl Lan {
    /// `hosts` each get a namespace with `eth0` at SUBNET.(i+1), its peer a port of the bridge
    /// in the switch namespace, and a multicast route for DDS discovery.
    fn new(hosts: &[&'static str]) -> Result<Lan, String> {
        let prefix = format!("wgmh{}", std::process::id());
        let lan = Lan { prefix: prefix.clone(), hosts: hosts.to_vec(), nodes: vec![] };
        let switch = lan.namespace("sw");
        ip(&["netns", "add", &switch])?;
        ip(&["-n", &switch, "link", "add", "br0", "type", "bridge", "mcast_snooping", "0"])?;
        ip(&["-n", &switch, "link", "set", "br0", "up"])?;
        for (i, host) in hosts.iter().enumerate() {
            let namespace = lan.namespace(host);
            let port = format!("p{host}");
            ip(&["netns", "add", &namespace])?;
            ip(&["-n", &namespace, "link", "add", "eth0", "type", "veth", "peer", "name", &port, "netns", &switch])?;
            ip(&["-n", &switch, "link", "set", &port, "master", "br0", "up"])?;
            ip(&["-n", &namespace, "addr", "add", &format!("{SUBNET}.{}/24", i + 1), "dev", "eth0"])?;
            ip(&["-n", &namespace, "link", "set", "eth0", "up"])?;
            ip(&["-n", &namespace, "link", "set", "lo", "up"])?;
            ip(&["-n", &namespace, "route", "add", "224.0.0.0/4", "dev", "eth0"])?;
        }
        Ok(lan)
    }

    fn namespace(&self, host: &str) -> String {
        format!("{}-{host}", self.prefix)
    }

    fn address(&self, host: &str) -> String {
        let i = self.hosts.iter().position(|h| *h == host).expect("a host of this LAN");
        format!("{SUBNET}.{}", i + 1)
    }

    /// `binary` (beside `wgail`) with `args`, on `host`, its DDS on that host's `eth0` only.
    fn command(&self, host: &str, binary: &str, args: &[&str]) -> Command {
        let mut command = Command::new("ip");
        command.args(["netns", "exec", &self.namespace(host), "env"]);
        command.arg(format!("WGAIL_DDS_INTERFACES={}", self.address(host)));
        command.arg(Path::new(env!("CARGO_BIN_EXE_wgail")).with_file_name(binary)).args(args);
        command.args(["--domain", DOMAIN]);
        command
    }

    /// A lockstep sim node with `copies` copies of Hopper under `namespace`, on `host`; its
    /// index in `nodes`. `ip netns exec` execs the node, so killing the child kills the node.
    fn start_sim(&mut self, host: &str, namespace: &str, copies: usize) -> usize {
        let copies = copies.to_string();
        let args = ["--task", "Hopper-v5", "--mode", "lockstep", "--namespace", namespace, "--num-envs", &copies];
        let child = self.command(host, "wgail-sim", &args).stdout(Stdio::null()).stderr(Stdio::null()).spawn();
        self.nodes.push(child.expect("run wgail-sim (cargo build --release --workspace builds it)"));
        self.nodes.len() - 1
    }

    fn stop(&mut self, node: usize) {
        let _ = self.nodes[node].kill();
        let _ = self.nodes[node].wait();
    }
}

impl Drop for Lan {
    fn drop(&mut self) {
        for node in 0..self.nodes.len() {
            self.stop(node);
        }
        for host in self.hosts.iter().copied().chain(["sw"]) {
            let _ = ip(&["netns", "del", &self.namespace(host)]);
        }
    }
}

fn demo_bag() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../bags/hopper-good-poor")
}

/// The trainer's run on the demo's bag, with 4 copies in all: `steps` env steps, the weights
/// re-estimated every 1,024.
fn training(out: &Path, steps: u64) -> Vec<String> {
    let bag = demo_bag();
    let mut args: Vec<String> =
        ["--bag", bag.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"].map(String::from).into();
    args.extend(["--steps".into(), steps.to_string(), "--seed".into(), "3".into()]);
    for set in [
        "ppo.num_envs=4",
        "ppo.steps_per_env=128",
        "schedule.warmup_steps=1024",
        "schedule.interval_steps=1024",
        "checkpoint_interval_steps=1000000000",
    ] {
        args.extend(["--set".into(), set.into()]);
    }
    args
}

fn text(output: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&output.stdout), String::from_utf8_lossy(&output.stderr))
}

/// A checkpoint's learned state: its tensors and the discriminator's, byte for byte.
fn learned(checkpoint: &Path) -> (Vec<u8>, Vec<u8>) {
    let read = |file: &str| std::fs::read(checkpoint.join(file)).unwrap_or_else(|e| panic!("{file}: {e}"));
    (read("tensors.safetensors"), read("gail.safetensors"))
}

fn last_checkpoint(run: &Path) -> PathBuf {
    let mut found: Vec<PathBuf> =
        std::fs::read_dir(run.join("checkpoints")).unwrap().map(|e| e.unwrap().path()).collect();
    found.sort();
    found.pop().unwrap_or_else(|| panic!("{}: no checkpoint", run.display()))
}

/// The mean rollout seconds per training round, from a run's metrics.
fn rollout_seconds(run: &Path) -> f64 {
    let text = std::fs::read_to_string(run.join("metrics.jsonl")).unwrap();
    let rows: Vec<serde_json::Value> = text.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    rows.iter().map(|r| r["rollout_s"].as_f64().unwrap()).sum::<f64>() / rows.len() as f64
}

/// Starts a long training run on `host` over both sims, waits until its first round is
/// written, breaks sim b's host with `fault`, and returns the trainer's output and how long
/// after the fault it exited.
fn train_through_a_fault(lan: &mut Lan, out: &Path, fault: impl FnOnce(&mut Lan)) -> (Output, Duration) {
    let mut args = training(out, 10_000_000);
    args.extend(["--sim", "/sim_a", "--sim", "/sim_b"].map(String::from));
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let mut trainer =
        lan.command("t", "wgail-trainer", &args).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    let started = Instant::now();
    while !out.join("metrics.jsonl").exists() || std::fs::read_to_string(out.join("metrics.jsonl")).unwrap().is_empty()
    {
        assert!(started.elapsed() < Duration::from_secs(120), "the trainer wrote no round within 120 s");
        assert!(trainer.try_wait().unwrap().is_none(), "the trainer exited before its first round");
        std::thread::sleep(Duration::from_millis(100));
    }
    fault(lan);
    let faulted = Instant::now();
    while trainer.try_wait().unwrap().is_none() {
        if faulted.elapsed() > Duration::from_secs(60) {
            let _ = trainer.kill();
            panic!("the trainer still ran 60 s after sim b's host went");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let exited = faulted.elapsed();
    (trainer.wait_with_output().unwrap(), exited)
}

fn assert_stopped_with_a_checkpoint(output: &Output, exited: Duration, out: &Path, fault: &str) {
    let text = text(output);
    println!("{fault}: the trainer exited {:.1} s after the fault:\n{text}", exited.as_secs_f64());
    assert!(!output.status.success(), "{fault}: the trainer exited with success:\n{text}");
    // A step or, where a copy's episode had just ended, its reset.
    let unanswered = ["step", "reset"].map(|what| format!("sim /sim_b: no reply to {what} within 6.0 s"));
    assert!(unanswered.iter().any(|u| text.contains(u)), "{fault}: {text}");
    let checkpoint = last_checkpoint(out);
    assert!(text.contains(&format!("saved in {}", checkpoint.display())), "{fault}: {text}");
    assert!(checkpoint.join("state.json").exists() && checkpoint.join("gail.safetensors").exists());
    // The reply timeout (6 s) and the checkpoint's writing, with room for a loaded machine.
    assert!(exited < Duration::from_secs(10), "{fault}: the trainer took {exited:?} to stop");
}

#[test]
fn training_over_sims_on_other_hosts_equals_in_process_and_stops_cleanly_when_a_host_goes() {
    let mut lan = match Lan::new(&["a", "b", "t"]) {
        Ok(lan) => lan,
        Err(why) if std::env::var("CI").as_deref() != Ok("true") => {
            println!("skipped: network namespaces could not be made ({why}); run as root");
            return;
        }
        Err(why) => panic!("network namespaces could not be made under CI=true: {why}"),
    };
    let dir = tempfile::tempdir().unwrap();
    lan.start_sim("a", "/sim_a", 3);
    let sim_b = lan.start_sim("b", "/sim_b", 1);
    lan.start_sim("b", "/sim_c", 4);

    // In process, on the trainer's host, and over the two sims: the same training, bit for bit.
    let in_process = dir.path().join("in_process");
    let args = training(&in_process, 4096);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let output = lan.command("t", "wgail-trainer", &args).output().unwrap();
    assert!(output.status.success(), "in process:\n{}", text(&output));
    let mut rollouts = vec![("in process", rollout_seconds(&in_process))];
    for (label, sims) in [("over 1 sim host", &["/sim_c"][..]), ("over 2 sim hosts", &["/sim_a", "/sim_b"][..])] {
        let over_lan = dir.path().join(label.replace(' ', "_"));
        let mut args = training(&over_lan, 4096);
        args.extend(sims.iter().flat_map(|sim| ["--sim".to_owned(), sim.to_string()]));
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let output = lan.command("t", "wgail-trainer", &args).output().unwrap();
        assert!(output.status.success(), "{label}:\n{}", text(&output));
        assert_eq!(last_checkpoint(&over_lan).file_name(), last_checkpoint(&in_process).file_name());
        assert!(
            learned(&last_checkpoint(&over_lan)) == learned(&last_checkpoint(&in_process)),
            "the policy or the discriminator differs between rollouts {label} and in process"
        );
        rollouts.push((label, rollout_seconds(&over_lan)));
    }
    let rollouts: Vec<String> = rollouts.iter().map(|(label, s)| format!("{:.1} ms {label}", 1000.0 * s)).collect();
    println!("rollout per round of 512 steps (128 vector steps): {}", rollouts.join(", "));

    // Sim b's host dies (SIGKILL), then, with sim b back, its link goes down.
    let killed = dir.path().join("killed");
    let (output, exited) = train_through_a_fault(&mut lan, &killed, |lan| lan.stop(sim_b));
    assert_stopped_with_a_checkpoint(&output, exited, &killed, "SIGKILL");

    // With sim b back, the run resumes from that checkpoint, on new episodes.
    lan.start_sim("b", "/sim_b", 1);
    let checkpoint = last_checkpoint(&killed);
    let bag = demo_bag();
    let resume =
        ["--resume", checkpoint.to_str().unwrap(), "--bag", bag.to_str().unwrap(), "--steps", "1536", "--quiet"];
    let output =
        lan.command("t", "wgail-trainer", &resume).args(["--sim", "/sim_a", "--sim", "/sim_b"]).output().unwrap();
    assert!(output.status.success(), "resuming after the fault:\n{}", text(&output));
    assert_eq!(last_checkpoint(&killed).file_name().unwrap(), "step-000001536");

    let unplugged = dir.path().join("unplugged");
    let switch = lan.namespace("sw");
    let (output, exited) = train_through_a_fault(&mut lan, &unplugged, |_| {
        ip(&["-n", &switch, "link", "set", "pb", "down"]).unwrap();
    });
    assert_stopped_with_a_checkpoint(&output, exited, &unplugged, "link down");
}
