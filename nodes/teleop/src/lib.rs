//! The teleop node: a thin ROS 2 adapter over `wgail_control::teleop`. A person at a gamepad
//! (the `joy` package's `joy_node` publishing `sensor_msgs/Joy`):
//!
//! - marks demonstrations with buttons: each press calls the recorder's `<ns>/mark_demo`
//!   (START with the operator's name, END, ABORT), as `wgail demo` does from a terminal;
//! - moves the robot with axes, where the map gives them: each Joy message becomes one
//!   `std_msgs/Float64MultiArray` on the map's command topic: the bridge's `<ns>/command`, where
//!   its safety rules apply, or a sim's.
//!
//! A malformed Joy message (too few buttons or axes, a non-finite axis) changes nothing, and is
//! warned about once a second at most, with a count.

use std::future::Future;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context as _, Result};
use futures::StreamExt;
use wgail_control::teleop::{Mark, Teleop, TeleopMap};
use wgail_msgs::sensor_msgs::Joy;
use wgail_msgs::std_msgs::Float64MultiArray;
use wgail_msgs::MarkDemoRequest;
use wgail_ros::{qos, DdsArgs, RateLimitedWarning};
use wgail_streaming::MarkClient;

/// Mark demonstrations from a gamepad's buttons and, where the map gives axes, command the robot.
#[derive(Debug, Clone, clap::Args)]
pub struct TeleopArgs {
    /// The gamepad map (YAML; see configs/teleop/).
    #[arg(long, value_name = "FILE")]
    pub map: PathBuf,
    /// The namespace the recorder records (the bridge's or the sim's).
    #[arg(long, default_value = "/robot0")]
    pub namespace: String,
    /// Who demonstrates; each demonstration is named <operator>-<8 hex digits>.
    #[arg(long)]
    pub operator: String,
    /// How good the operator is, in [0, 1] (the confidence baseline reads it).
    #[arg(long)]
    pub confidence: Option<f64>,
    /// Seconds a press waits for a recorder to serve <ns>/mark_demo.
    #[arg(long, default_value_t = 5.0, value_parser = wgail_ros::seconds)]
    pub wait: f64,
    #[command(flatten)]
    pub dds: DdsArgs,
}

/// Runs until `shutdown` completes.
pub async fn run(args: TeleopArgs, shutdown: impl Future<Output = ()>) -> Result<()> {
    if !(args.wait.is_finite() && args.wait > 0.0) {
        anyhow::bail!("--wait {} must be a positive number of seconds", args.wait);
    }
    if args.confidence.is_some_and(|c| !(0.0..=1.0).contains(&c)) {
        anyhow::bail!("--confidence {} must be in [0, 1]", args.confidence.unwrap_or_default());
    }
    let map = TeleopMap::load(&args.map)?;
    let context = args.dds.config()?.context()?;
    let watch = wgail_ros::ParticipantWatch::new(&context);
    let mut node = wgail_ros::spinning_node(&context, "/wgail", "teleop")?;
    let joy = wgail_ros::subscription::<Joy>(&mut node, &map.joy_topic, &qos::sensor_data())?;
    let commands = match &map.command_topic {
        Some(topic) if !map.axes.is_empty() => {
            Some(wgail_ros::publisher::<Float64MultiArray>(&mut node, topic, &qos::reliable_stream(10))?)
        }
        _ => None,
    };
    let marks = MarkClient::new(&args.dds, &args.namespace).context("the client of the recorder's marks")?;
    let (press, mut presses) = tokio::sync::mpsc::unbounded_channel::<Mark>();
    let start = MarkDemoRequest {
        kind: MarkDemoRequest::START,
        operator_name: args.operator.clone(),
        has_confidence: args.confidence.is_some(),
        confidence: args.confidence.unwrap_or(0.0),
        note: String::new(),
    };
    let wait = Duration::from_secs_f64(args.wait);
    // Presses are answered one at a time, in order, without holding up the axes.
    let marking = async move {
        while let Some(mark) = presses.recv().await {
            let (request, done) = match mark {
                Mark::Start => (start.clone(), "started"),
                Mark::End => (MarkDemoRequest { kind: MarkDemoRequest::END, ..Default::default() }, "ended"),
                Mark::Abort => (MarkDemoRequest { kind: MarkDemoRequest::ABORT, ..Default::default() }, "aborted"),
            };
            match marks.mark(request, wait).await {
                Ok(response) => tracing::info!("{done} {}", response.demo_id),
                Err(e) => tracing::warn!("{mark:?} refused: {e}"),
            }
        }
    };
    tracing::info!("reading {} for {} on {}", map.joy_topic, args.operator, args.namespace);
    let mut teleop = Teleop::new(map);
    let mut malformed = RateLimitedWarning::new();
    let reading = async {
        let mut stream = Box::pin(joy.async_stream());
        while let Some(message) = stream.next().await {
            let message = match message {
                Ok((message, _)) => message,
                Err(e) => {
                    let topic = &teleop.map().joy_topic;
                    malformed.warn(|| format!("{topic}: an undecodable Joy message: {e:?}"));
                    continue;
                }
            };
            match teleop.on_joy(&message.axes, &message.buttons) {
                Ok(input) => {
                    for mark in input.marks {
                        let _ = press.send(mark);
                    }
                    if let (Some(action), Some(commands)) = (input.action, &commands) {
                        let _ = commands.async_publish(Float64MultiArray::from_vec(action)).await;
                    }
                }
                Err(problem) => {
                    let topic = &teleop.map().joy_topic;
                    malformed.warn(|| format!("{topic}: a malformed Joy message: {problem}"));
                }
            }
        }
    };
    tokio::select! {
        _ = watch.or_stopped(shutdown) => {}
        _ = reading => {}
        _ = marking => {}
    }
    watch.check()?;
    Ok(())
}
