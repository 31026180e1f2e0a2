//! The ROS 2 adapter: one raw subscription per topic, matched to its publishers' QoS.

use std::future::Future;
use std::time::{Duration, Instant};

use anyhow::Result;
use futures::StreamExt;
use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use ros2_client::{Context, QosProfile};
use wgail_bag::qos::{self as bag_qos};
use wgail_bag::{BagWriter, SplitPolicy, Stamps};
use wgail_ros::raw;

use crate::args::RecorderArgs;
use crate::recording::{self, Recorder, RecordingSummary};

/// Subscribes as rosbag2 does: reliable only if every publisher offers it (a reliable reader
/// never matches a best-effort writer), transient-local only if every publisher offers it.
async fn matched_qos(context: &Context, topic: &str, timeout: Duration) -> (bool, bool) {
    let started = Instant::now();
    loop {
        if let Some(offered) = raw::offered_qos(context, topic) {
            return offered;
        }
        if started.elapsed() > timeout {
            tracing::warn!("{topic}: no publisher within {timeout:?}; subscribing reliable and volatile");
            return (true, false);
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

async fn record_topic(
    context: Context,
    index: usize,
    topic: String,
    type_name: String,
    timeout: Duration,
    recorder: Recorder,
) {
    let (reliable, transient_local) = matched_qos(&context, &topic, timeout).await;
    let qos = QosProfile::subscription_default()
        .reliability(if reliable {
            Reliability::Reliable { when_full: WhenFull::DEFAULT }
        } else {
            Reliability::BestEffort
        })
        .durability(if transient_local { Durability::TransientLocal } else { Durability::Volatile })
        .history(History::KeepLast { depth: 10_000 });
    let reader = match raw::raw_reader(&context, &topic, &type_name, &qos) {
        Ok(reader) => reader,
        Err(e) => {
            tracing::error!("{topic}: cannot subscribe: {e}");
            return;
        }
    };
    let recorded_qos = bag_qos::QosProfile::new(
        if reliable { bag_qos::Reliability::Reliable } else { bag_qos::Reliability::BestEffort },
        if transient_local { bag_qos::Durability::TransientLocal } else { bag_qos::Durability::Volatile },
        bag_qos::History::KeepLast,
        10_000,
    );
    recorder.add_topic(index, &topic, &type_name, recorded_qos);
    tracing::info!("recording {topic} ({type_name}, {})", if reliable { "reliable" } else { "best effort" });
    let mut samples = Box::pin(reader.as_async_stream());
    while let Some(sample) = samples.next().await {
        match sample {
            Ok(sample) => {
                let log_time = raw::wall_nanos() as u64;
                let publish_time = sample.source_timestamp().map_or(log_time, raw::timestamp_nanos);
                recorder.offer(index, Stamps { log_time, publish_time }, sample.into_value().0);
            }
            Err(e) => tracing::warn!("{topic}: a sample could not be read: {e:?}"),
        }
    }
}

/// Publishes the counters once a second on `/wgail/recorder_status`, until dropped.
async fn publish_status(context: &Context, recorder: Recorder, bag: String, topics: u32) {
    use std::sync::atomic::Ordering;
    use wgail_msgs::{builtin_interfaces::Time, std_msgs::Header, RecorderStatus};
    let mut node = match wgail_ros::spinning_node(context, "/wgail", "recorder") {
        Ok(node) => node,
        Err(e) => {
            tracing::warn!("no status topic: {e}");
            return std::future::pending().await;
        }
    };
    let publisher = match wgail_ros::publisher::<RecorderStatus>(
        &mut node,
        wgail_ros::topics::RECORDER_STATUS,
        &wgail_ros::qos::reliable_stream(10),
    ) {
        Ok(publisher) => publisher,
        Err(e) => {
            tracing::warn!("no status topic: {e}");
            return std::future::pending().await;
        }
    };
    let mut ticks = tokio::time::interval(Duration::from_secs(1));
    loop {
        ticks.tick().await;
        let counts = recorder.counts();
        let status = RecorderStatus {
            header: Header { stamp: Time::now(), frame_id: String::new() },
            bag: bag.clone(),
            topics,
            messages_received: counts.received.load(Ordering::Relaxed),
            messages_written: counts.written.load(Ordering::Relaxed),
            messages_dropped: counts.dropped.load(Ordering::Relaxed),
        };
        let _ = publisher.async_publish(status).await;
    }
}

/// Records until `shutdown` completes, then finishes the bag and returns the summary.
pub async fn run(args: RecorderArgs, shutdown: impl Future<Output = ()>) -> Result<RecordingSummary> {
    let topics = args.topic_list().map_err(anyhow::Error::msg)?;
    let split = SplitPolicy {
        max_file_bytes: args.max_bag_size,
        max_file_duration_ns: args.max_bag_duration.map(|s| (s * 1e9) as u64),
    };
    let bag = BagWriter::create(&args.output, split)?;
    let context = args.dds.config()?.context()?;
    let writer = recording::start(bag, args.queue_capacity, Duration::from_secs_f64(args.flush_interval));
    let timeout = Duration::from_secs_f64(args.discovery_timeout);
    let tasks: Vec<_> = topics
        .into_iter()
        .enumerate()
        .map(|(index, (topic, type_name))| {
            tokio::spawn(record_topic(context.clone(), index, topic, type_name, timeout, writer.recorder()))
        })
        .collect();
    tracing::info!("recording into {}", args.output.display());
    let status = publish_status(&context, writer.recorder(), args.output.display().to_string(), tasks.len() as u32);
    tokio::pin!(status);
    tokio::select! {
        _ = shutdown => {}
        _ = &mut status => {}
    }
    for task in &tasks {
        task.abort();
    }
    for task in tasks {
        let _ = task.await;
    }
    let summary = tokio::task::spawn_blocking(move || writer.finish()).await??;
    Ok(summary)
}
