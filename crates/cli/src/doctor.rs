//! `wgail doctor`: checks each native part the stack stands on, on this machine.

use std::time::{Duration, Instant};

use anyhow::{bail, Context as _, Result};
use wgail_msgs::{std_msgs::Header, DemoWeight, DemoWeights};
use wgail_ros::{qos, topics, DdsConfig};

#[derive(clap::Args)]
pub struct Args {
    /// DDS domain of the loopback round trip (kept on 127.0.0.1 whatever the network settings).
    #[arg(long, env = "ROS_DOMAIN_ID", default_value_t = 0)]
    domain: u16,
}

pub fn run(args: Args) -> Result<()> {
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
