//! The ROS 2 plumbing every wgail-ros node shares: how a DDS participant is built (and kept on
//! loopback in tests), the QoS of each topic, topic names, and typed topic helpers.
//!
//! Nodes stay thin adapters: the logic lives in ROS-free libraries, and this crate is the only
//! place that knows how ros2-client is set up.

mod args;
mod dds;
pub mod qos;
pub mod raw;
mod security;
pub mod topics;
mod warn;
mod watch;

pub use args::{seconds, DdsArgs};
pub use dds::{DdsConfig, DdsError, Network};
pub use security::{SecurityEnv, Strategy};
pub use warn::RateLimitedWarning;
pub use watch::ParticipantWatch;

use ros2_client::{
    Client, MessageTypeName, Name, Node, Publisher, QosProfile, Server, ServiceMapping, ServiceTypeName, Subscription,
};
use rustdds::Topic;
use std::time::Duration;
use wgail_msgs::{RosMessage, RosService};

/// The log filter nodes start with when `RUST_LOG` is unset. RustDDS logs, at length, every
/// interface it skips (such as `lo`, which has no MULTICAST flag) and every multicast group it
/// cannot leave, so it is silent unless asked: `RUST_LOG=rustdds=warn` shows it.
pub const DEFAULT_LOG_FILTER: &str = "info,rustdds=off,ros2_client=error,mujoco=warn";

/// Logs to stderr, filtered by `RUST_LOG` or else [`DEFAULT_LOG_FILTER`]; in colour only on a
/// terminal, so logs piped to a launcher or a file stay plain text.
pub fn init_logging() {
    use std::io::IsTerminal as _;
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| DEFAULT_LOG_FILTER.into()),
        )
        .with_ansi(std::io::stderr().is_terminal())
        .with_writer(std::io::stderr)
        .init();
}

/// Completes on SIGINT or SIGTERM, so a node can finish what it holds and exit 0.
pub async fn shutdown_signal() {
    use tokio::signal::unix::{signal, SignalKind};
    let mut terminate = signal(SignalKind::terminate()).expect("installing the SIGTERM handler");
    tokio::select! {
        _ = tokio::signal::ctrl_c() => {}
        _ = terminate.recv() => {}
    }
}

/// A shutdown to hand a node's `run` (in place of [`shutdown_signal`]), and the sender that
/// sets it off: how a test or a launcher stops a node it runs in-process.
pub fn shutdown_trigger() -> (tokio::sync::oneshot::Sender<()>, impl std::future::Future<Output = ()>) {
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    (stop, async move {
        let _ = stopped.await;
    })
}

/// A node's options from command-line words, with its binary's defaults for the rest.
pub fn parse_args<A: clap::Args + clap::FromArgMatches>(
    words: impl IntoIterator<Item = impl Into<std::ffi::OsString> + Clone>,
) -> Result<A, clap::Error> {
    let command = A::augment_args(clap::Command::new("node").no_binary_name(true));
    A::from_arg_matches(&command.try_get_matches_from(words)?)
}

/// Splits a topic name such as `/wgail/demo_weights` or `sim0/step_record` into a ROS [`Name`].
pub fn ros_name(topic: &str) -> Result<Name, DdsError> {
    let bad = |reason: &str| DdsError::BadName { name: topic.to_owned(), reason: reason.to_owned() };
    let (namespace, base) = match topic.rsplit_once('/') {
        Some(("", base)) => ("/", base),
        Some((namespace, base)) => (namespace, base),
        None => ("", topic),
    };
    Name::new(namespace, base).map_err(|e| bad(&format!("{e:?}")))
}

/// The one lock under which every topic, reader and writer of this process is made. RustDDS
/// 0.15.1 takes a secured participant's plugin lock and then its participant lock to make a
/// reader or writer, but the other way round to make a topic, so two threads making endpoints
/// at once can hang the participant for good.
pub(crate) fn one_endpoint_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    static ENDPOINTS: std::sync::Mutex<()> = std::sync::Mutex::new(());
    ENDPOINTS.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// Creates the node `<namespace>/<name>` and spins it on the current tokio runtime, which
/// discovery, services and graph events need.
///
/// One spinning node per context: a participant's match events are taken by whichever of its
/// spinners reads them first, so a second spinner would leave the first node's match waits
/// (`wait_for_service`, …) waiting for matches that were made. A part that needs its own node
/// makes its own context.
pub fn spinning_node(context: &ros2_client::Context, namespace: &str, name: &str) -> Result<Node, DdsError> {
    use rustdds::RTPSEntity as _;
    use std::collections::HashSet;
    use std::sync::{Mutex, OnceLock};
    static SPUN: OnceLock<Mutex<HashSet<rustdds::GUID>>> = OnceLock::new();
    let node_name = ros2_client::NodeName::new(namespace, name)
        .map_err(|e| DdsError::BadName { name: format!("{namespace}/{name}"), reason: format!("{e:?}") })?;
    let participant = context.domain_participant().guid();
    if !SPUN.get_or_init(Default::default).lock().unwrap_or_else(|e| e.into_inner()).insert(participant) {
        return Err(DdsError::SecondSpinner(format!("{namespace}/{name}")));
    }
    let _endpoints = one_endpoint_at_a_time();
    let mut node = context
        .new_node(node_name, ros2_client::NodeOptions::new())
        .map_err(|e| DdsError::create(format!("node {namespace}/{name}"), e))?;
    let spinner = node.spinner().map_err(|e| DdsError::create(format!("spinner of {namespace}/{name}"), e))?;
    let mut spin = Box::pin(spinner.spin());
    // The spinner makes its two readers on its first poll: polled here, under the endpoint lock,
    // rather than later on whichever thread runs the spawned task.
    use std::future::Future as _;
    use std::task::{Context, Poll, Waker};
    match spin.as_mut().poll(&mut Context::from_waker(Waker::noop())) {
        Poll::Pending => drop(tokio::spawn(spin)),
        Poll::Ready(Ok(())) => {}
        Poll::Ready(Err(e)) => return Err(DdsError::create(format!("spinner of {namespace}/{name}"), e)),
    }
    Ok(node)
}

/// The readers one publisher has matched, as ros2-client's match table has them. Its
/// `get_subscription_count` logs an error for a publisher that has never matched a reader, so
/// until one has, a match wait that is ready at once tells that case apart, silently.
#[derive(Debug, Default)]
pub struct MatchedReaders {
    ever_matched: bool,
}

impl MatchedReaders {
    /// The readers `publisher` (made by `node`) has matched now.
    pub fn count<M: serde::Serialize>(
        &mut self,
        publisher: &ros2_client::Publisher<M>,
        node: &ros2_client::Node,
    ) -> usize {
        use futures::FutureExt as _;
        if !self.ever_matched {
            self.ever_matched = publisher.wait_for_subscription(node).now_or_never().is_some();
        }
        if self.ever_matched {
            publisher.get_subscription_count(node)
        } else {
            0
        }
    }
}

/// How often [`matched_within`] re-arms a wait.
const MATCH_RECHECK: Duration = Duration::from_millis(250);

/// Waits up to `within` for one of ros2-client's match waits (`Client::wait_for_service`,
/// `Publisher::wait_for_subscription`, …), made afresh by `wait`, to resolve; true if it did.
/// Those waits hear of matches through a bounded channel of 8 events that drops the rest of a
/// burst (many nodes starting at once), and could then wait forever on a match already made.
/// Each new wait first reads the match table, which is always current, so re-arming one every
/// quarter second finds such a match.
pub async fn matched_within<Wait: std::future::Future<Output = ()>>(
    within: Duration,
    mut wait: impl FnMut() -> Wait,
) -> bool {
    let deadline = tokio::time::Instant::now() + within;
    loop {
        let left = deadline.saturating_duration_since(tokio::time::Instant::now());
        if left.is_zero() {
            return false;
        }
        if tokio::time::timeout(left.min(MATCH_RECHECK), wait()).await.is_ok() {
            return true;
        }
    }
}

/// Waits up to `within` until this participant has discovered the reply reader of the client
/// that sent `request` to `service`, and a moment more for the two to match: a reply written
/// before they match is never delivered, which a client that has just started would otherwise
/// risk. True if it was discovered.
pub async fn requester_discovered(
    context: &ros2_client::Context,
    service: &str,
    request: &ros2_client::RmwRequestId,
    within: Duration,
) -> bool {
    const MATCH_GRACE: Duration = Duration::from_millis(100);
    let reply_topic = format!("rr{service}Reply");
    let prefix = &request.writer_gid.as_bytes()[..12];
    let discovered = || {
        context.domain_participant().discovered_readers().iter().any(|reader| {
            reader.subscription_topic_data.topic_name == reply_topic
                && reader.reader_proxy.remote_reader_guid.prefix.as_ref() == prefix
        })
    };
    if discovered() {
        return true;
    }
    let deadline = tokio::time::Instant::now() + within;
    while tokio::time::Instant::now() < deadline {
        tokio::time::sleep(Duration::from_millis(20)).await;
        if discovered() {
            tokio::time::sleep(MATCH_GRACE).await;
            return true;
        }
    }
    false
}

/// The ROS 2 type name of a message type, as ros2-client wants it.
pub fn message_type_name<T: RosMessage>() -> MessageTypeName {
    MessageTypeName::new(T::PACKAGE, T::NAME)
}

/// Creates the topic `name` for message type `T`.
pub fn topic<T: RosMessage>(node: &Node, name: &str, qos: &QosProfile) -> Result<Topic, DdsError> {
    let _endpoints = one_endpoint_at_a_time();
    topic_held::<T>(node, name, qos)
}

/// [`topic`], for a caller that holds the endpoint lock.
fn topic_held<T: RosMessage>(node: &Node, name: &str, qos: &QosProfile) -> Result<Topic, DdsError> {
    node.create_topic(&ros_name(name)?, message_type_name::<T>(), qos)
        .map_err(|e| DdsError::create(format!("topic {name}"), e))
}

/// Creates a publisher of `T` on `name` with the given QoS.
pub fn publisher<T: RosMessage>(node: &mut Node, name: &str, qos: &QosProfile) -> Result<Publisher<T>, DdsError> {
    let _endpoints = one_endpoint_at_a_time();
    let topic = topic_held::<T>(node, name, qos)?;
    node.create_publisher(&topic, Some(qos.clone())).map_err(|e| DdsError::create(format!("publisher on {name}"), e))
}

/// Creates a subscription to `T` on `name` with the given QoS.
pub fn subscription<T: RosMessage>(node: &mut Node, name: &str, qos: &QosProfile) -> Result<Subscription<T>, DdsError> {
    let _endpoints = one_endpoint_at_a_time();
    let topic = topic_held::<T>(node, name, qos)?;
    node.create_subscription(&topic, Some(qos.clone()))
        .map_err(|e| DdsError::create(format!("subscription to {name}"), e))
}

/// How requests and replies are matched on the wire: rmw_cyclonedds' convention, which the
/// test suite checks against a Cyclone DDS peer.
pub const SERVICE_MAPPING: ServiceMapping = ServiceMapping::Cyclone;

fn service_type_name<S: RosService>() -> ServiceTypeName {
    ServiceTypeName::new(S::PACKAGE, S::NAME)
}

/// Creates a server of service `S` on `name`.
pub fn server<S: RosService>(node: &mut Node, name: &str) -> Result<Server<S::Request, S::Response>, DdsError>
where
    S::Request: ros2_client::Message,
    S::Response: ros2_client::Message,
{
    let qos = qos::services();
    let _endpoints = one_endpoint_at_a_time();
    node.create_server(SERVICE_MAPPING, &ros_name(name)?, &service_type_name::<S>(), qos.clone(), qos)
        .map_err(|e| DdsError::create(format!("server of {name}"), e))
}

/// Creates a client of service `S` on `name`.
pub fn client<S: RosService>(node: &mut Node, name: &str) -> Result<Client<S::Request, S::Response>, DdsError>
where
    S::Request: ros2_client::Message,
    S::Response: ros2_client::Message,
{
    let qos = qos::services();
    let _endpoints = one_endpoint_at_a_time();
    node.create_client(SERVICE_MAPPING, &ros_name(name)?, &service_type_name::<S>(), qos.clone(), qos)
        .map_err(|e| DdsError::create(format!("client of {name}"), e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn a_match_the_first_wait_missed_is_found_by_a_fresh_one() {
        // Like a ros2-client wait whose event was dropped: only a wait made after the match
        // (the third) sees it.
        let mut made = 0;
        let found = matched_within(Duration::from_secs(5), || {
            made += 1;
            let sees_the_match = made >= 3;
            async move {
                if !sees_the_match {
                    std::future::pending::<()>().await;
                }
            }
        })
        .await;
        assert!(found);
        assert_eq!(made, 3);
    }

    #[tokio::test]
    async fn no_match_is_false_at_the_deadline() {
        let started = tokio::time::Instant::now();
        assert!(!matched_within(Duration::from_millis(600), std::future::pending::<()>).await);
        assert!(started.elapsed() >= Duration::from_millis(600));
    }

    /// The count is zero before any reader, follows readers in other participants as they come
    /// and go, and (unlike ros2-client's own before a first match) is always a plain number.
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn matched_readers_follow_the_readers_that_come_and_go() {
        use wgail_msgs::std_msgs::Float64MultiArray;
        let domain = 107;
        let context = DdsConfig::loopback(domain).context().unwrap();
        let mut node = spinning_node(&context, "/matched", "writer").unwrap();
        let publisher =
            publisher::<Float64MultiArray>(&mut node, "/matched/values", &qos::reliable_stream(10)).unwrap();
        let mut readers = MatchedReaders::default();
        assert_eq!(readers.count(&publisher, &node), 0);
        let count_becomes = async |readers: &mut MatchedReaders, n: usize| {
            let deadline = std::time::Instant::now() + Duration::from_secs(30);
            while readers.count(&publisher, &node) != n {
                assert!(std::time::Instant::now() < deadline, "the count never became {n}");
                tokio::time::sleep(Duration::from_millis(50)).await;
            }
        };
        let reader_context = DdsConfig::loopback(domain).context().unwrap();
        let mut reader_node = spinning_node(&reader_context, "/matched", "reader").unwrap();
        let reader =
            subscription::<Float64MultiArray>(&mut reader_node, "/matched/values", &qos::reliable_stream(10)).unwrap();
        count_becomes(&mut readers, 1).await;
        drop((reader, reader_node, reader_context));
        count_becomes(&mut readers, 0).await;
    }

    #[tokio::test]
    async fn a_context_spins_one_node() {
        let context = DdsConfig::loopback(150).context().unwrap();
        let _first = spinning_node(&context, "/one_spinner", "first").unwrap();
        let Err(second) = spinning_node(&context, "/one_spinner", "second") else { panic!("a second spinner") };
        assert!(
            second.to_string().starts_with("node /one_spinner/second: its context already spins a node"),
            "{second}"
        );
        let elsewhere = DdsConfig::loopback(150).context().unwrap();
        spinning_node(&elsewhere, "/one_spinner", "second").unwrap();
    }

    #[test]
    fn options_parse_with_the_defaults() {
        let dds: DdsArgs = parse_args(["--domain", "7", "--loopback"]).unwrap();
        assert!(dds.loopback && dds.domain == Some(7));
        assert!(parse_args::<DdsArgs>([""; 0]).unwrap().domain.is_none());
        assert!(parse_args::<DdsArgs>(["--domian", "7"]).unwrap_err().to_string().contains("--domian"));
    }

    #[test]
    fn topic_names_split_into_namespace_and_base() {
        assert_eq!(ros_name("/wgail/demo_weights").unwrap(), Name::new("/wgail", "demo_weights").unwrap());
        assert_eq!(ros_name("/clock").unwrap(), Name::new("/", "clock").unwrap());
        assert_eq!(ros_name("sim0/step_record").unwrap(), Name::new("sim0", "step_record").unwrap());
        let err = ros_name("/wgail/").unwrap_err();
        assert!(err.to_string().contains("'/wgail/'"), "{err}");
    }

    #[test]
    fn type_names_follow_ros2_conventions() {
        let name = message_type_name::<wgail_msgs::DemoWeights>();
        assert_eq!(name.dds_msg_type(), "wgail_msgs::msg::dds_::DemoWeights_");
    }
}
