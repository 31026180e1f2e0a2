//! The sim node driven by a Cyclone DDS client (PyPI `cyclonedds`), a middleware nobody here
//! wrote, in both modes, bad and undecodable input included. All on loopback.

use std::time::Duration;

use serde_json::Value;
use tokio::sync::oneshot;
use wgail_envs::{Env, Task};
use wgail_ros::DdsArgs;
use wgail_sim_node::{Mode, SimArgs};
use wgail_tests::{cyclone_peer, BoundedChild};

fn args(mode: Mode, domain: u16) -> SimArgs {
    SimArgs {
        task: Task::HalfCheetah,
        mode,
        namespace: "/cyclone_sim".into(),
        num_envs: 1,
        threads: None,
        real_time_factor: 20.0,
        command_timeout: 0.5,
        auto_reset: false,
        controller: "effort_controller".into(),
        seed: 0,
        dds: DdsArgs::loopback(domain),
    }
}

/// Runs the node while the Cyclone client does its part, then returns the client's JSON report.
async fn drive(mode: Mode, domain: u16) -> Value {
    let (stop, stopped) = oneshot::channel::<()>();
    let node = tokio::spawn(wgail_sim_node::run(args(mode, domain), async move {
        let _ = stopped.await;
    }));
    let mut client = cyclone_peer("cyclone_sim_client.py");
    client.args([mode_name(mode), "--domain", &domain.to_string(), "--namespace", "/cyclone_sim", "--timeout", "30"]);
    let finished = tokio::task::spawn_blocking(move || {
        BoundedChild::spawn(client, "Cyclone sim client").wait(Duration::from_secs(45))
    })
    .await
    .unwrap();
    let _ = stop.send(());
    node.await.unwrap().unwrap();
    assert!(finished.success, "Cyclone client failed:\n{}", finished.stderr);
    serde_json::from_str(finished.stdout.trim()).unwrap_or_else(|e| panic!("bad report ({e}): {}", finished.stdout))
}

fn mode_name(mode: Mode) -> &'static str {
    mode.as_str()
}

fn floats(value: &Value) -> Vec<f64> {
    value.as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_cyclone_client_steps_the_lockstep_sim_and_gets_the_in_process_trajectory() {
    let report = drive(Mode::Lockstep, 73).await;
    let mut env = Env::new(Task::HalfCheetah).unwrap();
    env.reset(Some(3));
    let mut obs = vec![0.0; 17];
    env.observe(&mut obs).unwrap();
    assert_eq!(report["reset"]["success"], true);
    assert_eq!(floats(&report["reset"]["observations"]), obs);
    for (t, step) in report["steps"].as_array().unwrap().iter().enumerate() {
        let info = env.step(&floats(&step["actions"]), &mut obs).unwrap();
        let reply = &step["reply"];
        assert_eq!(reply["success"], true, "step {t}: {}", reply["message"]);
        assert_eq!(floats(&reply["observations"]), obs, "step {t}");
        assert_eq!(floats(&reply["rewards"]), [info.reward], "step {t}");
    }
    assert_eq!(report["bad"]["success"], false);
    assert!(report["bad"]["message"].as_str().unwrap().contains("env index 9 is unknown"));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_cyclone_client_commands_the_streaming_sim_and_bad_commands_are_counted() {
    let report = drive(Mode::Streaming, 74).await;
    assert_eq!(report["spec"]["task"], "HalfCheetah-v5");
    assert_eq!(report["spec"]["mode"], "streaming");
    assert_eq!(floats(&report["spec"]["action_high"]), [1.0; 6]);
    let status = &report["status"];
    // The NaN command and the undecodable one are both rejected, and the sim kept stepping.
    assert!(status["commands_rejected"].as_u64().unwrap() >= 2, "{status}");
    assert!(report["later_step"].as_u64() > report["applied_step"].as_u64());
}
