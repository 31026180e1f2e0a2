//! `wgail doctor`: checks each native part the stack stands on, on this machine; with
//! `--bridge`, a robot's topics and services against its description instead.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{bail, Context as _, Result};
use wgail_bridge_node::sensors::SensorSubscriptions;
use wgail_control::check::Finding;
use wgail_control::description::{CommandInterface, ResetMethod, RobotDescription};
use wgail_control::sensors::Sensors;
use wgail_msgs::controller_manager_msgs::SwitchController;
use wgail_msgs::sensor_msgs::JointState;
use wgail_msgs::std_msgs::Float64MultiArray;
use wgail_msgs::std_srvs::Trigger;
use wgail_msgs::{std_msgs::Header, DemoWeight, DemoWeights};
use wgail_ros::{qos, topics, DdsArgs, DdsConfig};

#[derive(clap::Args)]
pub struct Args {
    /// DDS domain of the loopback round trip (kept on 127.0.0.1 whatever the network settings),
    /// or of the robot with --bridge.
    #[arg(long, env = "ROS_DOMAIN_ID", default_value_t = 0)]
    domain: u16,
    /// Check a robot against its description (configs/robots/) instead: its joint states' rate,
    /// names and values, a controller on its command topic, and its reset service.
    #[arg(long, value_name = "ROBOT_YAML")]
    bridge: Option<PathBuf>,
    /// With --bridge: keep DDS on 127.0.0.1 (a robot, or the stand-in, on this machine).
    #[arg(long, requires = "bridge")]
    loopback: bool,
    /// With --bridge: seconds to listen to the robot.
    #[arg(long, default_value_t = 3.0, requires = "bridge")]
    listen: f64,
    /// With --bridge: the SROS2 enclave to listen as, when ROS_SECURITY_ENABLE=true.
    #[arg(long, value_name = "PATH", requires = "bridge")]
    enclave: Option<String>,
}

pub fn run(args: Args) -> Result<()> {
    if let Some(robot) = &args.bridge {
        let dds = DdsArgs { domain: Some(args.domain), loopback: args.loopback, enclave: args.enclave.clone() };
        return check_robot(robot, &dds, args.listen);
    }
    type Check = Box<dyn Fn() -> Result<String>>;
    let checks: [(&str, Check); 3] = [
        ("libtorch", Box::new(check_torch)),
        ("MuJoCo", Box::new(check_mujoco)),
        ("DDS", Box::new(move || check_dds(args.domain))),
    ];
    let mut failed = Vec::new();
    for (name, check) in checks {
        match check() {
            Ok(summary) => println!("ok    {name:<9} {summary}"),
            Err(err) => {
                println!("FAIL  {name:<9} {err:#}");
                failed.push(name);
            }
        }
    }
    if !failed.is_empty() {
        bail!("{} check(s) failed: {}", failed.len(), failed.join(", "));
    }
    Ok(())
}

fn check_torch() -> Result<String> {
    use wgail_rl::Device;
    let device = wgail_rl::training_device();
    let a = tch::Tensor::from_slice(&[1.0f32, 2.0, 3.0, 4.0]).reshape([2, 2]).to_device(device);
    let product: Vec<f32> = a.matmul(&a).to_device(Device::Cpu).flatten(0, 1).try_into()?;
    if product != [7.0, 10.0, 15.0, 22.0] {
        bail!("a 2x2 matmul on {device:?} gave {product:?}");
    }
    Ok(wgail_rl::torch_summary())
}

fn check_mujoco() -> Result<String> {
    use wgail_envs::Task;
    let mut loaded = Vec::new();
    for task in Task::ALL {
        let model = wgail_envs::load_model(task)?;
        let mut data = mujoco_rs::wrappers::MjData::new(&model);
        data.step();
        loaded.push(task.id());
    }
    Ok(format!(
        "libmujoco {}, models in {} load and step: {}",
        wgail_envs::mujoco_version(),
        wgail_envs::models_dir()?.display(),
        loaded.join(", ")
    ))
}

/// Publishes a DemoWeights on loopback and takes it back through a subscription.
fn check_dds(domain: u16) -> Result<String> {
    let config = DdsConfig::loopback(domain);
    let runtime = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
    runtime.block_on(async {
        // Two participants, as two nodes of the stack would be.
        let (publishing, subscribing) = (config.context()?, config.context()?);
        let pid = std::process::id();
        let mut publishing_node = wgail_ros::spinning_node(&publishing, "/wgail", &format!("doctor_publisher_{pid}"))?;
        let mut subscribing_node =
            wgail_ros::spinning_node(&subscribing, "/wgail", &format!("doctor_subscriber_{pid}"))?;
        let publisher =
            wgail_ros::publisher::<DemoWeights>(&mut publishing_node, topics::DEMO_WEIGHTS, &qos::demo_weights())?;
        let subscription =
            wgail_ros::subscription::<DemoWeights>(&mut subscribing_node, topics::DEMO_WEIGHTS, &qos::demo_weights())?;
        let sent = DemoWeights {
            header: Header { stamp: wgail_msgs::builtin_interfaces::Time::now(), frame_id: "doctor".into() },
            iteration: 1,
            env_steps: 2,
            beta: 1.0,
            demos: vec![DemoWeight {
                demo_id: "doctor-00000000".into(),
                operator_name: "doctor".into(),
                ..Default::default()
            }],
        };
        let started = Instant::now();
        publisher.async_publish(sent.clone()).await.map_err(|e| anyhow::anyhow!("publish failed: {e:?}"))?;
        let (received, _) = tokio::time::timeout(Duration::from_secs(10), subscription.async_take())
            .await
            .context("no DemoWeights came back over loopback within 10 s")??;
        if received != sent {
            bail!("the DemoWeights that came back differs from the one sent");
        }
        Ok(format!(
            "RustDDS on 127.0.0.1, domain {domain}: {} round trip in {:.1} ms",
            topics::DEMO_WEIGHTS,
            started.elapsed().as_secs_f64() * 1e3
        ))
    })
}

/// The messages on a subscription until `wait` after `started`; undecodable ones are printed.
async fn listen_to<T: serde::de::DeserializeOwned + 'static>(
    subscription: &ros2_client::Subscription<T>,
    topic: &str,
    started: Instant,
    wait: Duration,
) -> Vec<T> {
    let mut samples = Vec::new();
    while let Some(left) = wait.checked_sub(started.elapsed()) {
        match tokio::time::timeout(left, subscription.async_take()).await {
            Ok(Ok((message, _))) => samples.push(message),
            Ok(Err(e)) => println!("FAIL  an undecodable message on {topic}: {e:?}"),
            Err(_) => break,
        }
    }
    samples
}

/// Listens to a robot for `listen` seconds and prints what it shows against its description.
fn check_robot(path: &Path, dds: &DdsArgs, listen: f64) -> Result<()> {
    if !(listen.is_finite() && listen > 0.0) {
        bail!("--listen {listen} must be a positive number of seconds");
    }
    let description = RobotDescription::load(path)?;
    let action = &description.action;
    let interface = match action.interface {
        CommandInterface::Position => "position",
        CommandInterface::Velocity => "velocity",
        CommandInterface::Effort => "effort",
    };
    println!(
        "robot {}: {} at {} Hz; joint states on {}; {interface} commands on {}",
        path.display(),
        description.task,
        description.control_rate_hz,
        description.joint_states_topic,
        action.command_topic
    );
    let context = dds.config()?.context()?;
    let runtime = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
    let findings = runtime.block_on(async {
        let mut node = wgail_ros::spinning_node(&context, "/wgail", &format!("doctor_{}", std::process::id()))?;
        let joint_states = wgail_ros::subscription::<JointState>(
            &mut node,
            &description.joint_states_topic,
            &qos::reliable_stream(100),
        )?;
        // Never written to: it only asks whether a controller reads the command topic.
        let commands =
            wgail_ros::publisher::<Float64MultiArray>(&mut node, &action.command_topic, &qos::reliable_stream(10))?;
        let parts = &description.observation;
        let SensorSubscriptions { odometry, imu, wrenches, wrench_topics } =
            SensorSubscriptions::subscribe(&mut node, parts)?;
        let wait = Duration::from_secs_f64(listen);
        let started = Instant::now();
        let (samples, odometry_samples, imu_samples, wrench_samples) = tokio::join!(
            listen_to(&joint_states, &description.joint_states_topic, started, wait),
            async {
                match &odometry {
                    Some(s) => listen_to(s, "odometry", started, wait).await,
                    None => Vec::new(),
                }
            },
            async {
                match &imu {
                    Some(s) => listen_to(s, "imu", started, wait).await,
                    None => Vec::new(),
                }
            },
            futures::future::join_all(wrenches.iter().zip(&wrench_topics).map(|(s, t)| listen_to(s, t, started, wait))),
        );
        let mut findings = wgail_control::check::joint_states(&description, &samples, listen);
        let timeout_s = description.joint_state_timeout_s();
        let mut sensors = Sensors::new(parts);
        if let Some(part) = &parts.odometry {
            let bad = odometry_samples.iter().find_map(|m| sensors.odometry(m, 0.0).err()).map(|e| e.to_string());
            findings.push(wgail_control::check::sensor(&part.topic, odometry_samples.len(), bad, listen, timeout_s));
        }
        if let Some(part) = &parts.imu {
            let bad = imu_samples.iter().find_map(|m| sensors.imu(m, 0.0).err()).map(|e| e.to_string());
            findings.push(wgail_control::check::sensor(&part.topic, imu_samples.len(), bad, listen, timeout_s));
        }
        for (topic, samples) in wrench_topics.iter().zip(&wrench_samples) {
            let bad = samples.iter().find_map(|m| sensors.wrench(topic, m, 0.0).err()).map(|e| e.to_string());
            findings.push(wgail_control::check::sensor(topic, samples.len(), bad, listen, timeout_s));
        }
        let topic = &action.command_topic;
        findings.push(if wgail_ros::matched_within(wait, || commands.wait_for_subscription(&node)).await {
            Finding { ok: true, what: format!("a controller subscribes to {topic}") }
        } else {
            Finding { ok: false, what: format!("nothing subscribes to {topic}: is the forward controller active?") }
        });
        let service = |name: &str, found: bool| Finding {
            ok: found,
            what: if found { format!("the reset service {name} is there") } else { format!("no reset service {name}") },
        };
        findings.push(match &description.reset {
            ResetMethod::Trigger(name) => {
                let client = wgail_ros::client::<Trigger>(&mut node, name)?;
                service(name, wgail_ros::matched_within(wait, || client.wait_for_service(&node)).await)
            }
            ResetMethod::SwitchController(switch) => {
                let client = wgail_ros::client::<SwitchController>(&mut node, &switch.service)?;
                service(&switch.service, wgail_ros::matched_within(wait, || client.wait_for_service(&node)).await)
            }
            ResetMethod::Manual => {
                Finding { ok: true, what: "reset: manual, the operator confirms the start pose".into() }
            }
        });
        anyhow::Ok(findings)
    })?;
    let failed = findings.iter().filter(|f| !f.ok).count();
    for finding in &findings {
        println!("{}  {}", if finding.ok { "ok  " } else { "FAIL" }, finding.what);
    }
    if failed > 0 {
        bail!("{failed} check(s) of the robot failed");
    }
    Ok(())
}
