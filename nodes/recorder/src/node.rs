//! The ROS 2 adapter: one raw subscription per topic, matched to its publishers' QoS.

use std::future::Future;
use std::time::{Duration, Instant};

use anyhow::{Context as _, Result};
use futures::StreamExt;
use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use ros2_client::{Context, QosProfile};
use wgail_bag::qos::{self as bag_qos};
use wgail_bag::{BagWriter, SplitPolicy, Stamps};
use wgail_ros::raw;

use rand::RngExt;
use wgail_msgs::{
    cdr, EpisodeEvent, MarkDemo, MarkDemoRequest, MarkDemoResponse, Reset, ResetRequest, RosMessage, SimStatus,
};
use wgail_ros::topics::{self, sim as leaf};
use wgail_ros::{qos, DdsArgs};

use crate::args::RecorderArgs;
use crate::marks::Marks;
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

/// How long a mark waits for the environment's reset, and for the event to reach the disk.
const MARK_WAIT: Duration = Duration::from_secs(30);

/// Serves `<ns>/mark_demo`: a person's START, END and ABORT, each answered once its event is in
/// the bag (topic `events_index` of the recording).
/// It has a participant of its own: the status node spins the recorder's.
async fn serve_marks(dds: DdsArgs, namespace: String, events_index: usize, recorder: Recorder) {
    let name = |l: &str| topics::under(&namespace, l);
    let served = (|| {
        let context = dds.config()?.context()?;
        let mut node = wgail_ros::spinning_node(&context, &namespace, "recorder_marks")?;
        let server = wgail_ros::server::<MarkDemo>(&mut node, &name(leaf::MARK_DEMO))?;
        let reset = wgail_ros::client::<Reset>(&mut node, &name(leaf::RESET))?;
        let status = wgail_ros::subscription::<SimStatus>(&mut node, &name(leaf::STATUS), &qos::reliable_stream(10))?;
        anyhow::Ok((context, node, server, reset, status))
    })();
    let (context, node, server, reset, status) = match served {
        Ok(served) => served,
        Err(e) => return tracing::warn!("{}: not served: {e:#}", name(leaf::MARK_DEMO)),
    };
    let events_topic = (
        name(leaf::EPISODE_EVENTS),
        EpisodeEvent::type_name().to_owned(),
        bag_qos::QosProfile::new(
            bag_qos::Reliability::Reliable,
            bag_qos::Durability::Volatile,
            bag_qos::History::KeepLast,
            100,
        ),
    );
    let call_reset = async |request: ResetRequest| -> Result<(), String> {
        let service = name(leaf::RESET);
        if !wgail_ros::matched_within(MARK_WAIT, || reset.wait_for_service(&node)).await {
            return Err(format!("no environment serves {service}"));
        }
        let response = tokio::time::timeout(MARK_WAIT, reset.async_call_service(request))
            .await
            .map_err(|_| format!("{service} did not answer within {MARK_WAIT:?}"))?
            .map_err(|e| format!("{service}: {e:?}"))?;
        if response.success {
            Ok(())
        } else {
            Err(format!("{service} refused: {}", response.message))
        }
    };
    let write = async |event: &EpisodeEvent| -> Result<(), String> {
        let payload = cdr::encode(event).map_err(|e| e.to_string())?;
        let now = raw::wall_nanos() as u64;
        let written =
            recorder.mark(events_index, events_topic.clone(), Stamps { log_time: now, publish_time: now }, payload);
        tokio::task::spawn_blocking(move || written.recv_timeout(MARK_WAIT))
            .await
            .map_err(|e| e.to_string())?
            .map_err(|_| "the bag writer did not write the event in time".to_owned())?
            .map_err(|e| format!("writing the event: {e}"))
    };
    let mut marks = Marks::default();
    let mut requests = Box::pin(server.receive_request_stream());
    while let Some(request) = requests.next().await {
        let Ok((id, request)) =
            request.inspect_err(|e| tracing::warn!("an undecodable request to {}: {e:?}", name(leaf::MARK_DEMO)))
        else {
            continue;
        };
        let tag: u32 = rand::rng().random();
        let outcome = match request.kind {
            MarkDemoRequest::START => match marks.check_start(&request, tag) {
                Ok(demo_id) => {
                    // The recording's reader of the step records is in the other participant.
                    let started = match wgail_streaming::wait_for_sim_to_match_readers(
                        &context, &status, &namespace, 0, MARK_WAIT,
                    )
                    .await
                    {
                        Ok(()) => {
                            call_reset(ResetRequest { demo_ids: vec![demo_id.clone()], ..Default::default() }).await
                        }
                        Err(unmatched) => Err(unmatched.to_string()),
                    };
                    match started {
                        Ok(()) => {
                            let event = marks.started(&request, demo_id.clone());
                            let written = write(&event).await;
                            if written.is_err() {
                                marks.abandon();
                            }
                            written.map(|()| demo_id)
                        }
                        Err(problem) => Err(format!("could not start {demo_id}: {problem}")),
                    }
                }
                Err(problem) => Err(problem),
            },
            MarkDemoRequest::END | MarkDemoRequest::ABORT => match marks.close(&request) {
                Ok(event) => {
                    // Parked first, so that no step after the mark is stamped with its id.
                    if let Err(problem) = call_reset(ResetRequest::default()).await {
                        tracing::warn!("could not park the environment after {}: {problem}", event.demo_id);
                    }
                    write(&event).await.map(|()| event.demo_id)
                }
                Err(problem) => Err(problem),
            },
            other => Err(format!("kind {other}: a mark is START (0), END (1) or ABORT (2)")),
        };
        let response = match outcome {
            Ok(demo_id) => {
                tracing::info!("{} {demo_id}", ["started", "ended", "aborted"][usize::from(request.kind)]);
                MarkDemoResponse { success: true, message: String::new(), demo_id }
            }
            Err(message) => {
                tracing::warn!("refused a mark: {message}");
                let open = marks.open().map(|o| o.demo_id.clone()).unwrap_or_default();
                MarkDemoResponse { success: false, message, demo_id: open }
            }
        };
        // `wgail demo` is a process that has just started: the reply waits until it is heard.
        if !wgail_ros::requester_discovered(&context, &name(leaf::MARK_DEMO), &id, Duration::from_secs(5)).await {
            tracing::warn!("the client of a mark went away before its answer (demonstration '{}')", response.demo_id);
        }
        let _ = server.async_send_response(id, response).await;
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
    let watch = wgail_ros::ParticipantWatch::new(&context);
    let writer = recording::start(bag, args.queue_capacity, Duration::from_secs_f64(args.flush_interval));
    let timeout = Duration::from_secs_f64(args.discovery_timeout);
    let topic_names: Vec<String> = topics.iter().map(|(topic, _)| topic.clone()).collect();
    let topics_count = topic_names.len();
    let tasks: Vec<_> = topics
        .into_iter()
        .enumerate()
        .map(|(index, (topic, type_name))| {
            tokio::spawn(record_topic(context.clone(), index, topic, type_name, timeout, writer.recorder()))
        })
        .collect();
    let events_index =
        (0..topics_count).find(|&i| topic_names[i] == topics::under(&args.namespace, leaf::EPISODE_EVENTS));
    let marks = events_index
        .map(|index| tokio::spawn(serve_marks(args.dds.clone(), args.namespace.clone(), index, writer.recorder())));
    tracing::info!("recording into {}", args.output.display());
    let status = publish_status(&context, writer.recorder(), args.output.display().to_string(), tasks.len() as u32);
    tokio::pin!(status);
    tokio::select! {
        _ = watch.or_stopped(shutdown) => {}
        _ = &mut status => {}
    }
    for task in tasks.iter().chain(&marks) {
        task.abort();
    }
    if let Some(marks) = marks {
        let _ = marks.await;
    }
    for task in tasks {
        let _ = task.await;
    }
    let summary = tokio::task::spawn_blocking(move || writer.finish()).await??;
    watch.check().with_context(|| {
        format!("the bag {} was finished, with the {} messages written", args.output.display(), summary.written)
    })?;
    Ok(summary)
}
