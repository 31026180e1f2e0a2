//! SROS2 through the real binaries, on loopback: a keystore made by `wgail security` from
//! `configs/security/demo-policy.xml`, the demo's nodes under `ROS_SECURITY_STRATEGY=Enforce`,
//! and what a participant without credentials, or outside its permissions, can do (nothing).

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use futures::StreamExt;
use wgail_msgs::std_msgs::Header;
use wgail_msgs::{DemoWeights, Step, StepRecord, StepRequest};
use wgail_ros::{qos, topics, DdsConfig};
use wgail_streaming::StreamingClient;

#[allow(dead_code)] // not every launch test uses every helper
mod support;

use support::{
    assert_demo_nodes_ended_cleanly, gather, gather_weights, launch_command, one_stack_at_a_time, repo_root, small_demo,
};

const DEMO_DOMAIN: u16 = 194;
const INTRUDER_DOMAIN: u16 = 195;
const PERMISSIONS_DOMAIN: u16 = 197;
const CREDENTIALS_DOMAIN: u16 = 198;

fn wgail(args: &[&str]) -> std::process::Output {
    let output = Command::new(env!("CARGO_BIN_EXE_wgail")).current_dir(repo_root()).args(args).output().unwrap();
    assert!(output.status.success(), "wgail {args:?}: {}", String::from_utf8_lossy(&output.stderr));
    output
}

/// A keystore for `domain` with every enclave of the demo's policy, made by the CLI.
fn demo_keystore(dir: &Path, domain: u16) -> PathBuf {
    let keystore = dir.join("keystore");
    let (keystore_arg, domain_arg) = (keystore.to_str().unwrap(), domain.to_string());
    wgail(&["security", "create-keystore", keystore_arg, "--domain", &domain_arg]);
    let policy = "configs/security/demo-policy.xml";
    wgail(&["security", "create-enclaves", keystore_arg, "--policy", policy, "--domain", &domain_arg]);
    keystore
}

fn enforced(command: &mut Command, keystore: &Path) {
    command
        .env("ROS_SECURITY_ENABLE", "true")
        .env("ROS_SECURITY_STRATEGY", "Enforce")
        .env("ROS_SECURITY_KEYSTORE", keystore);
}

fn enclave(keystore: &Path, name: &str) -> PathBuf {
    keystore.join("enclaves").join(name.trim_start_matches('/'))
}

/// A node binary that is killed when the test ends, however it ends.
struct Node(Child);

impl Drop for Node {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn sim_node(keystore: &Path, domain: u16, enclave: &str, mode: &str, namespace: &str) -> Node {
    let mut command = Command::new(repo_root().join("target/release/wgail-sim"));
    command.args(["--domain", &domain.to_string(), "--loopback", "--enclave", enclave, "--task", "Hopper-v5"]);
    command.args(["--mode", mode, "--namespace", namespace]).stdout(Stdio::null()).stderr(Stdio::null());
    enforced(&mut command, keystore);
    Node(command.spawn().expect("run wgail-sim (cargo build --release --workspace builds it)"))
}

#[test]
fn the_demo_runs_secured_and_an_unauthenticated_listener_reads_nothing() {
    let _stack = one_stack_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let keystore = demo_keystore(dir.path(), DEMO_DOMAIN);
    let loopback = DdsConfig::loopback(DEMO_DOMAIN);
    let weights = gather_weights(loopback.clone().secured(enclave(&keystore, "/wgail/weights")));
    let stolen_weights = gather_weights(loopback.clone());
    let stolen_records = gather::<StepRecord>(
        loopback,
        ("/sim0", "intruder"),
        "/sim0/step_record",
        qos::reliable_stream(1000),
        Duration::from_secs(300),
    );

    let run_dir = dir.path().join("demo");
    let mut command = launch_command(&run_dir, &small_demo(DEMO_DOMAIN));
    enforced(&mut command, &keystore);
    let output = support::Launcher::spawn(command).finish(Duration::from_secs(300));
    let stdout = &output.stdout;
    assert_demo_nodes_ended_cleanly(stdout);
    assert!(stdout.contains("[summary] policy node: "), "{stdout}");

    let weights = weights.lock().unwrap().clone();
    let last = weights.last().unwrap_or_else(|| panic!("the secured listener got no weights:\n{stdout}"));
    let mut named: Vec<&str> = last.demos.iter().map(|d| d.operator_name.as_str()).collect();
    named.sort();
    assert_eq!(named, ["good", "poor"]);
    assert_eq!(stolen_weights.lock().unwrap().len(), 0, "an unauthenticated participant read the weights");
    assert_eq!(stolen_records.lock().unwrap().len(), 0, "an unauthenticated participant read the step records");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_unauthenticated_participant_can_neither_command_nor_step_nor_forge() {
    let dir = tempfile::tempdir().unwrap();
    let keystore = demo_keystore(dir.path(), INTRUDER_DOMAIN);
    let _sim = sim_node(&keystore, INTRUDER_DOMAIN, "/wgail/sim", "streaming", "/sim0");
    let _train_sim = sim_node(&keystore, INTRUDER_DOMAIN, "/wgail/train_sim", "lockstep", "/train0");
    let loopback = DdsConfig::loopback(INTRUDER_DOMAIN);

    // An operator with its credentials starts an episode and watches the step records.
    let operator_context = loopback.clone().secured(enclave(&keystore, "/wgail/operator")).context().unwrap();
    let operator = StreamingClient::on(&operator_context, "/sim0", "wgail_operator").unwrap();
    let spec = operator.find_sim(Duration::from_secs(30)).await.expect("the secured operator finds the sim");
    let weights = gather::<DemoWeights>(
        loopback.clone().secured(enclave(&keystore, "/wgail/weights")),
        ("/wgail", "weights_watch"),
        topics::DEMO_WEIGHTS,
        qos::demo_weights(),
        Duration::from_secs(60),
    );
    // The trainer, with its credentials: the one that may publish weights and step /train0.
    let trainer_context = loopback.clone().secured(enclave(&keystore, "/wgail/trainer")).context().unwrap();
    let mut trainer = wgail_ros::spinning_node(&trainer_context, "/wgail", "trainer").unwrap();
    let trainer_weights =
        wgail_ros::publisher::<DemoWeights>(&mut trainer, topics::DEMO_WEIGHTS, &qos::demo_weights()).unwrap();
    let trainer_steps = wgail_ros::client::<Step>(&mut trainer, "/train0/step").unwrap();

    // The intruder, without credentials, on the same domain and interface.
    let intruder_context = loopback.clone().context().unwrap();
    let intruder = StreamingClient::on(&intruder_context, "/sim0", "intruder").unwrap();
    let forger_context = loopback.context().unwrap();
    let mut intruder_node = wgail_ros::spinning_node(&forger_context, "/", "forger").unwrap();
    let forger =
        wgail_ros::publisher::<DemoWeights>(&mut intruder_node, topics::DEMO_WEIGHTS, &qos::demo_weights()).unwrap();
    let stepper = wgail_ros::client::<Step>(&mut intruder_node, "/train0/step").unwrap();

    operator.call_reset(Default::default(), Duration::from_secs(15)).await.expect("the operator's reset is answered");
    let intruder_action = vec![0.777; spec.action_names.len()];
    let started = Instant::now();
    let mut records = Vec::new();
    let mut records_stream = Box::pin(operator.records.async_stream());
    while started.elapsed() < Duration::from_secs(10) {
        intruder.publish_command(intruder_action.clone()).await.unwrap();
        let forged = DemoWeights { header: Header::default(), iteration: 999, env_steps: 1, beta: 1.0, demos: vec![] };
        forger.async_publish(forged).await.unwrap();
        while let Ok(Some(Ok((record, _)))) =
            tokio::time::timeout(Duration::from_millis(20), records_stream.next()).await
        {
            records.push(record);
        }
    }
    assert!(records.len() > 20, "the sim stepped for the operator: {} step records", records.len());
    assert!(
        records.iter().all(|r| r.action_commanded != intruder_action && r.action_applied != intruder_action),
        "the sim took the intruder's command"
    );
    let request = StepRequest { env_indices: vec![0], actions: intruder_action };
    let call = stepper.async_call_service(request.clone());
    assert!(
        tokio::time::timeout(Duration::from_secs(3), call).await.is_err(),
        "the lockstep sim answered the intruder"
    );
    assert!(intruder.find_sim(Duration::from_secs(1)).await.is_err(), "the intruder found the sim");

    // The trainer is answered and heard, so the silence above is the intruder's alone.
    assert!(wgail_ros::matched_within(Duration::from_secs(20), || trainer_steps.wait_for_service(&trainer)).await);
    let answer = tokio::time::timeout(Duration::from_secs(15), trainer_steps.async_call_service(request)).await;
    assert!(matches!(answer, Ok(Ok(_))), "the lockstep sim did not answer the trainer: {answer:?}");
    let genuine = DemoWeights { header: Header::default(), iteration: 1, env_steps: 1, beta: 1.0, demos: vec![] };
    let deadline = Instant::now() + Duration::from_secs(20);
    while weights.lock().unwrap().is_empty() && Instant::now() < deadline {
        trainer_weights.async_publish(genuine.clone()).await.unwrap();
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    let heard: Vec<u64> = weights.lock().unwrap().iter().map(|w| w.iteration).collect();
    assert!(!heard.is_empty() && heard.iter().all(|&i| i == 1), "the weights listener heard {heard:?} (999: forged)");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_operator_may_not_publish_the_weights() {
    let dir = tempfile::tempdir().unwrap();
    let keystore = demo_keystore(dir.path(), PERMISSIONS_DOMAIN);
    let dds = DdsConfig::loopback(PERMISSIONS_DOMAIN).secured(enclave(&keystore, "/wgail/operator"));
    let context = dds.context().unwrap();
    let mut node = wgail_ros::spinning_node(&context, "/sim0", "wgail_operator").unwrap();
    let err = wgail_ros::publisher::<DemoWeights>(&mut node, topics::DEMO_WEIGHTS, &qos::demo_weights())
        .err()
        .expect("the operator's permissions refuse a /wgail/demo_weights publisher");
    assert!(err.to_string().contains("not allowed by security"), "{err}");
    // What it is granted, it gets.
    wgail_ros::publisher::<wgail_msgs::std_msgs::Float64MultiArray>(
        &mut node,
        "/sim0/command",
        &qos::reliable_stream(10),
    )
    .unwrap();
}

/// `wgail-sim` under Enforce with `keystore`, its exit status and stderr (it must exit at start).
fn start_sim(keystore: &Path, enclave: &str, strategy: &str) -> (Option<i32>, String) {
    let mut command = Command::new(repo_root().join("target/release/wgail-sim"));
    command.args([
        "--domain",
        &CREDENTIALS_DOMAIN.to_string(),
        "--loopback",
        "--enclave",
        enclave,
        "--task",
        "Hopper-v5",
    ]);
    command.args(["--mode", "streaming", "--namespace", "/creds"]).stdout(Stdio::null()).stderr(Stdio::piped());
    enforced(&mut command, keystore);
    command.env("ROS_SECURITY_STRATEGY", strategy).env("RUST_LOG", "warn");
    let mut child = command.spawn().unwrap();
    let started = Instant::now();
    while child.try_wait().unwrap().is_none() && started.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(50));
    }
    let _ = child.kill();
    let output = child.wait_with_output().unwrap();
    (output.status.code(), String::from_utf8_lossy(&output.stderr).into_owned())
}

#[test]
fn bad_credentials_are_refused_at_start_each_with_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let keystore = demo_keystore(dir.path(), CREDENTIALS_DOMAIN);
    let other = demo_keystore(&dir.path().join("other"), CREDENTIALS_DOMAIN);
    let refused = |enclave: &str, expected: &str| {
        let (status, stderr) = start_sim(&keystore, enclave, "Enforce");
        assert_eq!(status, Some(1), "{enclave}: {stderr}");
        assert!(stderr.contains(expected), "{enclave}: expected {expected:?} in:\n{stderr}");
    };

    // A permissions file changed after it was signed.
    let sim = enclave(&keystore, "/wgail/sim");
    let signed = std::fs::read_to_string(sim.join("permissions.p7s")).unwrap();
    std::fs::write(sim.join("permissions.p7s"), signed.replace("rt/sim0/command", "rt/sim0/anything")).unwrap();
    refused("/wgail/sim", "permissions.p7s is not signed by the permissions CA");

    // A certificate from another keystore's CA.
    let policy = enclave(&keystore, "/wgail/policy");
    for file in ["cert.pem", "key.pem"] {
        std::fs::copy(enclave(&other, "/wgail/policy").join(file), policy.join(file)).unwrap();
    }
    refused("/wgail/policy", "cert.pem was not issued by the identity CA");

    // An expired identity: made to last 0 days, so it ends as it is made.
    let keystore_arg = keystore.to_str().unwrap();
    wgail(&["security", "create-enclave", keystore_arg, "/wgail/expired", "--days", "0"]);
    std::thread::sleep(Duration::from_millis(1100));
    refused("/wgail/expired", "cert.pem expired on");

    // No such enclave, and no enclave at all.
    refused("/wgail/nobody", "enclave /wgail/nobody in keystore");
    refused("/wgail/nobody", "has no identity_ca.cert.pem");

    // Permissive runs without credentials, unsecured, and says so.
    let (status, stderr) = start_sim(&keystore, "/wgail/nobody", "Permissive");
    assert_eq!(status, None, "Permissive kept running (killed after 5 s): {stderr}");
    assert!(stderr.contains("running unsecured, as ROS_SECURITY_STRATEGY is not Enforce"), "{stderr}");
}
