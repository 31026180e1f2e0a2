//! A node's side of one streaming namespace: the env spec, observations and step records in;
//! commands and resets out.

use std::time::{Duration, Instant};

use ros2_client::{Client, Context, MessageInfo, Node, Publisher, Subscription};
use tokio::time::timeout;
use wgail_msgs::std_msgs::Float64MultiArray;
use wgail_msgs::{EnvSpec, Observation, Reset, ResetRequest, ResetResponse, SimStatus, StepRecord};
use wgail_ros::topics::{self, sim as leaf};
use wgail_ros::{qos, DdsArgs, DdsError};

#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    #[error(transparent)]
    Dds(#[from] DdsError),
    #[error("no env spec on {topic} within {wait:?}: is a sim running on {namespace}?")]
    NoEnvSpec { topic: String, namespace: String, wait: Duration },
    #[error("the env spec on {topic} is undecodable: {message}")]
    BadEnvSpec { topic: String, message: String },
    #[error("the sim's {service} service did not appear within {wait:?}")]
    NoService { service: String, wait: Duration },
    #[error("nothing subscribed to {topic} within {wait:?}")]
    NoCommandReader { topic: String, wait: Duration },
    #[error("{service} did not answer within {wait:?}")]
    NoAnswer { service: String, wait: Duration },
    #[error("calling {service}: {message}")]
    Call { service: String, message: String },
    #[error("{service} refused the reset: {message}")]
    Refused { service: String, message: String },
    #[error(
        "no recorder answers {service} within {:.0} s: is `wgail record --namespace {namespace}` running?",
        wait.as_secs_f64()
    )]
    NoRecorder { service: String, namespace: String, wait: Duration },
    /// The recorder's reason for refusing a mark, as it gave it.
    #[error("{0}")]
    MarkRefused(String),
    #[error("publishing on {topic}: {message}")]
    Publish { topic: String, message: String },
    #[error(
        "the sim has not matched the readers of {topic} within {wait:?}: {needed} known here, and on {status_topic} \
         {last_seen} (a demonstration's steps would reach no recorder)"
    )]
    Unmatched { topic: String, status_topic: String, needed: usize, last_seen: String, wait: Duration },
}

/// A node's subscriptions, publisher and reset client on one sim namespace.
pub struct StreamingClient {
    pub context: Context,
    pub node: Node,
    pub namespace: String,
    pub env_spec: Subscription<EnvSpec>,
    pub observations: Subscription<Observation>,
    pub records: Subscription<StepRecord>,
    pub commands: Publisher<Float64MultiArray>,
    /// Where the commands go: `<ns>/command`, or a robot's own command topic.
    pub command_topic: String,
    pub reset: Client<ResetRequest, ResetResponse>,
}

impl StreamingClient {
    /// A node named `node_name` under `namespace`, on the DDS domain `dds` says.
    pub fn new(dds: &DdsArgs, namespace: &str, node_name: &str) -> Result<StreamingClient, ClientError> {
        StreamingClient::on(&dds.config()?.context()?, namespace, node_name)
    }

    /// A node named `node_name` under `namespace`, in an existing DDS participant.
    pub fn on(context: &Context, namespace: &str, node_name: &str) -> Result<StreamingClient, ClientError> {
        let context = context.clone();
        let mut node = wgail_ros::spinning_node(&context, namespace, node_name)?;
        let name = |l: &str| topics::under(namespace, l);
        let command_topic = name(leaf::COMMAND);
        Ok(StreamingClient {
            env_spec: wgail_ros::subscription(&mut node, &name(leaf::ENV_SPEC), &qos::latched())?,
            observations: wgail_ros::subscription(&mut node, &name(leaf::OBSERVATION), &qos::reliable_stream(10))?,
            records: wgail_ros::subscription(&mut node, &name(leaf::STEP_RECORD), &qos::reliable_stream(1000))?,
            commands: wgail_ros::publisher(&mut node, &command_topic, &qos::reliable_stream(10))?,
            command_topic,
            reset: wgail_ros::client::<Reset>(&mut node, &name(leaf::RESET))?,
            namespace: namespace.to_owned(),
            context,
            node,
        })
    }

    /// Sends the commands to `topic` instead of `<ns>/command`, as a teleoperation device writes
    /// straight to a robot's forward controller while a robot bridge records what it sees there.
    pub fn commanding_on(mut self, topic: &str) -> Result<StreamingClient, ClientError> {
        self.commands = wgail_ros::publisher(&mut self.node, topic, &qos::reliable_stream(10))?;
        self.command_topic = topic.to_owned();
        Ok(self)
    }

    /// The full name of a leaf of the sim's namespace.
    pub fn name(&self, leaf: &str) -> String {
        topics::under(&self.namespace, leaf)
    }

    /// Readers of `topic` in other participants, as discovery knows them.
    pub fn remote_readers(&self, topic: &str) -> usize {
        remote_readers(&self.context, topic)
    }

    /// Waits for the sim: its env spec, its reset service and its command subscription.
    pub async fn find_sim(&self, wait: Duration) -> Result<EnvSpec, ClientError> {
        let topic = self.name(leaf::ENV_SPEC);
        let (spec, _) = timeout(wait, self.env_spec.async_take())
            .await
            .map_err(|_| ClientError::NoEnvSpec { topic: topic.clone(), namespace: self.namespace.clone(), wait })?
            .map_err(|e| ClientError::BadEnvSpec { topic, message: format!("{e:?}") })?;
        if !wgail_ros::matched_within(wait, || self.reset.wait_for_service(&self.node)).await {
            return Err(ClientError::NoService { service: self.name(leaf::RESET), wait });
        }
        if !wgail_ros::matched_within(wait, || self.commands.wait_for_subscription(&self.node)).await {
            return Err(ClientError::NoCommandReader { topic: self.command_topic.clone(), wait });
        }
        Ok(spec)
    }

    /// Calls `<ns>/reset`; a refusal is an error with the sim's message.
    pub async fn call_reset(&self, request: ResetRequest, wait: Duration) -> Result<ResetResponse, ClientError> {
        let service = self.name(leaf::RESET);
        let response = timeout(wait, self.reset.async_call_service(request))
            .await
            .map_err(|_| ClientError::NoAnswer { service: service.clone(), wait })?
            .map_err(|e| ClientError::Call { service: service.clone(), message: format!("{e:?}") })?;
        if !response.success {
            return Err(ClientError::Refused { service, message: response.message });
        }
        Ok(response)
    }

    /// Resets the sim into an unnamed episode, so it stops adding steps to the episode just
    /// ended (a streaming sim steps whatever comes in). Best effort: a sim that is gone is no harm.
    pub async fn park(&self) {
        if let Err(e) = self.call_reset(ResetRequest::default(), Duration::from_secs(1)).await {
            tracing::warn!("could not park the sim on {}: {e}", self.namespace);
        }
    }

    pub async fn publish_command(&self, action: Vec<f64>) -> Result<(), ClientError> {
        self.commands
            .async_publish(Float64MultiArray::from_vec(action))
            .await
            .map_err(|e| ClientError::Publish { topic: self.command_topic.clone(), message: format!("{e:?}") })
    }

    /// Waits until something in another participant reads `topic`, up to `wait`.
    pub async fn wait_for_reader(&self, topic: &str, wait: Duration) -> bool {
        let started = Instant::now();
        while self.remote_readers(topic) == 0 {
            if started.elapsed() > wait {
                return false;
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        true
    }
}

/// Readers of `topic` in participants other than `context`'s, as discovery knows them.
pub fn remote_readers(context: &Context, topic: &str) -> usize {
    let dds_name = format!("rt{topic}");
    let readers = context.domain_participant().discovered_readers();
    readers.iter().filter(|r| r.subscription_topic_data.topic_name == dds_name).count()
}

/// Waits until the sim's latest status on `status` counts every reader of `<namespace>/step_record`
/// that `context`'s participant knows of, `own` of them its own. Steps reach only the readers
/// matched when they are written, and over SROS2 the sim may match a recorder seconds after a
/// driver found it.
pub async fn wait_for_sim_to_match_readers(
    context: &Context,
    status: &Subscription<SimStatus>,
    namespace: &str,
    own: usize,
    wait: Duration,
) -> Result<(), ClientError> {
    let started = Instant::now();
    let (topic, status_topic) = (topics::under(namespace, leaf::STEP_RECORD), topics::under(namespace, leaf::STATUS));
    let mut last_seen = String::from("no status came");
    let mut latest = None;
    loop {
        // The newest status already here, else the next one: the sim publishes one a second.
        while let Ok(Some((sample, _))) = status.take() {
            latest = Some(sample);
        }
        let next = match latest.take() {
            Some(sample) => Ok(Ok(sample)),
            None => timeout(wait.saturating_sub(started.elapsed()), status.async_take())
                .await
                .map(|taken| taken.map(|(sample, _)| sample)),
        };
        let needed = remote_readers(context, &topic) + own;
        match next {
            Err(_) => return Err(ClientError::Unmatched { topic, status_topic, needed, last_seen, wait }),
            Ok(Ok(sample)) if sample.step_record_readers as usize >= needed => return Ok(()),
            Ok(Ok(sample)) => last_seen = format!("the sim counted {}", sample.step_record_readers),
            Ok(Err(e)) => last_seen = format!("a status was undecodable ({e:?})"),
        }
        if started.elapsed() > wait {
            return Err(ClientError::Unmatched { topic, status_topic, needed, last_seen, wait });
        }
    }
}

/// Why an observation cannot be acted on, or `None` when it can: the wrong length for the
/// policy, or a value that is not finite.
pub fn observation_problem(observation: &Observation, expected_dim: usize, topic: &str) -> Option<String> {
    if observation.values.len() != expected_dim {
        let got = observation.values.len();
        return Some(format!("skipped an observation on {topic} with {got} values; the task has {expected_dim}"));
    }
    let i = observation.values.iter().position(|v| !v.is_finite())?;
    Some(format!("skipped an observation on {topic} whose value [{i}] is {}", observation.values[i]))
}

/// An observation sample as it came off the wire, or the problem with it.
pub fn screen_sample<E: std::fmt::Debug>(
    sample: Result<(Observation, MessageInfo), E>,
    expected_dim: usize,
    topic: &str,
) -> Result<Observation, String> {
    match sample {
        Err(e) => Err(format!("dropped an undecodable observation on {topic}: {e:?}")),
        Ok((observation, _)) => match observation_problem(&observation, expected_dim, topic) {
            Some(problem) => Err(problem),
            None => Ok(observation),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_observation_of_the_wrong_length_or_not_finite_is_named() {
        let observation = |values: Vec<f64>| Observation { values, ..Default::default() };
        assert_eq!(observation_problem(&observation(vec![0.0, 1.0]), 2, "/sim0/observation"), None);
        assert_eq!(
            observation_problem(&observation(vec![0.0]), 2, "/sim0/observation").unwrap(),
            "skipped an observation on /sim0/observation with 1 values; the task has 2"
        );
        assert_eq!(
            observation_problem(&observation(vec![0.0, f64::NAN]), 2, "/sim0/observation").unwrap(),
            "skipped an observation on /sim0/observation whose value [1] is NaN"
        );
    }
}
