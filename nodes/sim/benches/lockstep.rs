//! Lockstep over ROS 2: env steps/s and round-trip latency, one copy per request and batched,
//! with the sim node stepping a request's copies on one thread and on two, beside the in-process
//! env in the same run; 8 copies as two requests of 4 kept in flight; then the same unsecured and
//! under SROS2 (governance as `wgail security` writes it). Node and client share this machine,
//! on loopback.
//!
//!   cargo bench -p wgail-sim-node --bench lockstep -- [--seconds S]

use std::path::Path;
use std::time::{Duration, Instant};

use tokio::sync::oneshot;
use wgail_envs::{Task, VecEnv};
use wgail_msgs::{Reset, ResetRequest, Step, StepRequest};
use wgail_ros::topics::{self, sim as leaf};
use wgail_ros::{DdsArgs, DdsConfig};
use wgail_sim_node::{Mode, SimArgs};

const DOMAIN: u16 = 90;

/// The enclave both sides use under SROS2: all allowed, as `create-enclave` without a policy.
const ENCLAVE: &str = "/wgail/bench";

/// Steps/s and round trip; with `keystore`, the node and the client authenticate with it. The
/// copies go in `groups` requests at once, one client each, each group stepping on as soon as
/// its own reply is back (the most that keeping several requests in flight could give).
async fn over_ros(
    task: Task,
    copies: u32,
    threads: usize,
    groups: usize,
    seconds: f64,
    keystore: Option<&Path>,
) -> (f64, f64) {
    let mut args = SimArgs {
        task,
        mode: Mode::Lockstep,
        namespace: format!("/bench{copies}x{threads}x{groups}"),
        num_envs: copies,
        threads: Some(threads),
        real_time_factor: 1.0,
        command_timeout: 0.5,
        auto_reset: false,
        controller: "effort_controller".into(),
        seed: 0,
        dds: DdsArgs::loopback(DOMAIN),
    };
    let mut client_dds = DdsConfig::loopback(DOMAIN);
    if let Some(keystore) = keystore {
        args.dds.enclave = Some(ENCLAVE.into());
        args.namespace.push_str("_sros2");
        client_dds = client_dds.secured(wgail_security::enclave_dir(keystore, ENCLAVE).unwrap());
    }
    let namespace = args.namespace.clone();
    let (stop, stopped) = oneshot::channel::<()>();
    let node_task = tokio::spawn(wgail_sim_node::run(args, async move {
        let _ = stopped.await;
    }));
    let context = client_dds.context().unwrap();
    let mut node = wgail_ros::spinning_node(&context, "/bench", &format!("client{copies}x{threads}")).unwrap();
    let mut clients = Vec::new();
    for _ in 0..groups {
        let reset = wgail_ros::client::<Reset>(&mut node, &topics::under(&namespace, leaf::RESET)).unwrap();
        let step = wgail_ros::client::<Step>(&mut node, &topics::under(&namespace, leaf::STEP)).unwrap();
        reset.wait_for_service(&node).await;
        step.wait_for_service(&node).await;
        clients.push((reset, step));
    }
    let act_dim = VecEnv::new(task, 1, 1).unwrap().spec().action_dim();
    let per_group = copies as usize / groups;
    let start = Instant::now();
    let loops = clients.iter().enumerate().map(|(g, (reset, step))| {
        let env_indices: Vec<u32> = (g * per_group..(g + 1) * per_group).map(|i| i as u32).collect();
        let request = StepRequest { env_indices: env_indices.clone(), actions: vec![0.0; per_group * act_dim] };
        let reset_request = ResetRequest { env_indices, ..Default::default() };
        async move {
            let mut round_trips = 0u64;
            while start.elapsed() < Duration::from_secs_f64(seconds) {
                reset.async_call_service(reset_request.clone()).await.unwrap();
                for _ in 0..100 {
                    let response = step.async_call_service(request.clone()).await.unwrap();
                    assert!(response.success, "{}", response.message);
                    round_trips += 1;
                }
            }
            round_trips
        }
    });
    let round_trips: Vec<u64> = futures::future::join_all(loops).await;
    let elapsed = start.elapsed().as_secs_f64();
    let _ = stop.send(());
    node_task.await.unwrap().unwrap();
    let steps: u64 = round_trips.iter().map(|&trips| trips * per_group as u64).sum();
    (steps as f64 / elapsed, elapsed / round_trips[0] as f64 * 1e6)
}

fn in_process(task: Task, copies: usize, threads: usize, seconds: f64) -> f64 {
    let mut env = VecEnv::new(task, copies, threads).unwrap();
    let actions = vec![0.0; copies * env.spec().action_dim()];
    env.reset(Some(0));
    let (start, mut steps) = (Instant::now(), 0u64);
    while start.elapsed() < Duration::from_secs_f64(seconds) {
        for _ in 0..100 {
            env.step(&actions).unwrap();
        }
        steps += 100 * copies as u64;
    }
    steps as f64 / start.elapsed().as_secs_f64()
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() {
    let args: Vec<String> = std::env::args().collect();
    let seconds = args.iter().position(|a| a == "--seconds").map_or(3.0, |i| args[i + 1].parse().unwrap());
    let task = Task::HalfCheetah;
    println!("| setup | env steps/s | round trip (µs) |");
    println!("|---|---:|---:|");
    println!("| in-process VecEnv, 1 copy | {:.0} | - |", in_process(task, 1, 1, seconds));
    println!("| in-process VecEnv, 8 copies, 1 thread | {:.0} | - |", in_process(task, 8, 1, seconds));
    println!("| in-process VecEnv, 8 copies, 2 threads | {:.0} | - |", in_process(task, 8, 2, seconds));
    for (copies, threads) in [(1, 1), (8, 1), (8, 2), (32, 1), (32, 2)] {
        let (steps_per_s, round_trip_us) = over_ros(task, copies, threads, 1, seconds, None).await;
        println!(
            "| lockstep over ROS 2, {copies} {} per request, {threads} {} | {steps_per_s:.0} | {round_trip_us:.0} |",
            if copies == 1 { "copy" } else { "copies" },
            if threads == 1 { "sim thread" } else { "sim threads" }
        );
    }

    let (steps_per_s, round_trip_us) = over_ros(task, 8, 2, 2, seconds, None).await;
    println!(
        "| lockstep over ROS 2, 8 copies as 2 requests of 4 in flight, 2 sim threads | {steps_per_s:.0} | {round_trip_us:.0} |"
    );

    // SROS2: the sim node reads its security settings from the environment, as every node does.
    let keystore_dir = tempfile::tempdir().unwrap();
    let keystore = wgail_security::Keystore::create(keystore_dir.path(), DOMAIN).unwrap();
    let validity = wgail_security::Validity::days_from_now(1);
    keystore.create_enclave(&wgail_security::allow_all(ENCLAVE), DOMAIN, &validity).unwrap();
    std::env::set_var("ROS_SECURITY_STRATEGY", "Enforce");
    std::env::set_var("ROS_SECURITY_KEYSTORE", keystore_dir.path());
    for copies in [1, 8] {
        for secured in [false, true] {
            std::env::set_var("ROS_SECURITY_ENABLE", secured.to_string());
            let keystore = secured.then_some(keystore_dir.path());
            let (steps_per_s, round_trip_us) = over_ros(task, copies, 1, 1, seconds, keystore).await;
            println!(
                "| lockstep over ROS 2, {copies} {} per request, 1 sim thread, {} | {steps_per_s:.0} | {round_trip_us:.0} |",
                if copies == 1 { "copy" } else { "copies" },
                if secured { "SROS2" } else { "unsecured" }
            );
        }
    }
}
