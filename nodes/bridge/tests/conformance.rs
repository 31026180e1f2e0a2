//! The sim node's conformance checks, run against the bridge in front of the ros2_control
//! stand-in. Each streaming check passes here; the lockstep ones do not apply to a robot, which
//! moves in real time and cannot be stepped on request or batched over copies:
//!
//! | sim node check | against the bridge |
//! |---|---|
//! | `over_dds::streaming_steps_at_its_rate_takes_commands_and_counts_bad_ones` | [`takes_commands_and_counts_bad_ones`] |
//! | `over_dds::a_flood_of_bad_commands_does_not_stall_the_sim` | [`a_flood_of_bad_commands_does_not_stall_the_bridge`] |
//! | `cyclone_client::a_cyclone_client_commands_the_streaming_sim_and_bad_commands_are_counted` | [`a_cyclone_client_commands_the_bridge_and_bad_commands_are_counted`] |
//! | `over_dds::lockstep_over_ros_is_the_in_process_env_and_survives_bad_requests` | does not apply: lockstep |
//! | `cyclone_client::a_cyclone_client_steps_the_lockstep_sim_and_gets_the_in_process_trajectory` | does not apply: lockstep |
//!
//! The checks clip commands to the bounds and expect nothing else to change them, so the
//! description here lifts the bridge's rate limit (the full range per period), and records the
//! command in effect as applied rather than the stand-in's measured effort, which a command that
//! reaches it after its step would leave at the previous one. The safety rules and the measured
//! efforts have their own tests (`over_dds.rs`).

use std::path::{Path, PathBuf};
use std::time::Duration;

use serde_json::Value;
use tokio::sync::oneshot;
use wgail_bridge_node::BridgeArgs;
use wgail_envs::Task;
use wgail_ros::DdsArgs;
use wgail_sim_node::{Mode, SimArgs};
use wgail_tests::conformance::{self, Subject};
use wgail_tests::{cyclone_peer, BoundedChild};

type Running = (oneshot::Sender<()>, tokio::task::JoinHandle<anyhow::Result<()>>);

/// HalfCheetah's shipped description, with the rate limit lifted and the applied action taken
/// from the commands, written under `dir`.
fn description(dir: &Path) -> PathBuf {
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/robots/halfcheetah.yaml");
    let text = std::fs::read_to_string(shipped)
        .unwrap()
        .replace("safety:\n", "safety:\n  max_change_per_period: 2.0\n")
        .replace("applied_from: effort_state", "applied_from: command");
    assert!(text.contains("max_change_per_period: 2.0") && text.contains("applied_from: command"), "{text}");
    let path = dir.join("halfcheetah.yaml");
    std::fs::write(&path, text).unwrap();
    path
}

/// The stand-in at `real_time_factor` and the bridge in front of it, on `namespace`.
fn start(dir: &Path, domain: u16, namespace: &str, real_time_factor: f64) -> (Running, Running) {
    let dds = DdsArgs::loopback(domain);
    let robot = SimArgs {
        task: Task::HalfCheetah,
        mode: Mode::Ros2Control,
        namespace: "/".into(),
        num_envs: 1,
        threads: None,
        real_time_factor,
        command_timeout: 2.0,
        controller: "effort_controller".into(),
        auto_reset: false,
        seed: 0,
        dds: dds.clone(),
    };
    let bridge = BridgeArgs {
        robot: description(dir),
        namespace: namespace.into(),
        wait_for_robot: 20.0,
        reset_timeout: 10.0,
        dds,
    };
    let (stop_robot, robot_stopped) = oneshot::channel::<()>();
    let robot = tokio::spawn(wgail_sim_node::run(robot, async move { drop(robot_stopped.await) }));
    let (stop_bridge, bridge_stopped) = oneshot::channel::<()>();
    let bridge = tokio::spawn(wgail_bridge_node::run(bridge, async move { drop(bridge_stopped.await) }));
    ((stop_robot, robot), (stop_bridge, bridge))
}

async fn stop((robot, bridge): (Running, Running)) {
    for (stop, task) in [bridge, robot] {
        let _ = stop.send(());
        tokio::time::timeout(Duration::from_secs(30), task).await.expect("the node stops").unwrap().unwrap();
    }
}

fn subject(domain: u16, namespace: &str, real_time_factor: f64) -> Subject {
    Subject {
        domain,
        namespace: namespace.into(),
        task: "HalfCheetah-v5",
        observation_dim: 17,
        action_dim: 6,
        control_period_s: 0.05,
        real_time_factor,
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn takes_commands_and_counts_bad_ones() {
    let dir = tempfile::tempdir().unwrap();
    let nodes = start(dir.path(), 144, "/bridge_test", 20.0);
    conformance::takes_commands_and_counts_bad_ones(&subject(144, "/bridge_test", 20.0)).await;
    stop(nodes).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_flood_of_bad_commands_does_not_stall_the_bridge() {
    let dir = tempfile::tempdir().unwrap();
    let nodes = start(dir.path(), 145, "/bridge_test", 10.0);
    conformance::a_flood_of_bad_commands_does_not_stall_it(&subject(145, "/bridge_test", 10.0)).await;
    stop(nodes).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_cyclone_client_commands_the_bridge_and_bad_commands_are_counted() {
    let (domain, namespace) = (146, "/cyclone_sim");
    let dir = tempfile::tempdir().unwrap();
    let nodes = start(dir.path(), domain, namespace, 20.0);
    let mut client = cyclone_peer("cyclone_sim_client.py");
    client.args(["streaming", "--domain", &domain.to_string(), "--namespace", namespace, "--timeout", "30"]);
    let finished = tokio::task::spawn_blocking(move || {
        BoundedChild::spawn(client, "Cyclone client").wait(Duration::from_secs(45))
    })
    .await
    .unwrap();
    stop(nodes).await;
    assert!(finished.success, "Cyclone client failed:\n{}", finished.stderr);
    let report: Value = serde_json::from_str(finished.stdout.trim()).unwrap();
    assert_eq!(
        (report["spec"]["task"].as_str(), report["spec"]["mode"].as_str()),
        (Some("HalfCheetah-v5"), Some("streaming"))
    );
    let status = &report["status"];
    assert!(status["commands_rejected"].as_u64().unwrap() >= 2, "{status}");
    assert!(report["later_step"].as_u64() > report["applied_step"].as_u64());
}
