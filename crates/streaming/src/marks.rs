//! A person's marks on a recorder's `<ns>/mark_demo`: START, END and ABORT of a demonstration,
//! from `wgail demo` (one call per process) or a gamepad (`wgail teleop`, many calls).

use std::time::Duration;

use ros2_client::{Client, Node};
use wgail_msgs::{MarkDemo, MarkDemoRequest, MarkDemoResponse};
use wgail_ros::topics::{self, sim as leaf};
use wgail_ros::DdsArgs;

use crate::ClientError;

/// How long the recorder may take to reset the environment and write the event.
const ANSWER_WAIT: Duration = Duration::from_secs(60);

/// A client of one namespace's `<ns>/mark_demo`, on a DDS participant of its own.
pub struct MarkClient {
    node: Node,
    client: Client<MarkDemoRequest, MarkDemoResponse>,
    namespace: String,
    service: String,
}

impl MarkClient {
    pub fn new(dds: &DdsArgs, namespace: &str) -> Result<MarkClient, ClientError> {
        let context = dds.config()?.context()?;
        let mut node = wgail_ros::spinning_node(&context, "/wgail", &format!("marks_{}", std::process::id()))?;
        let service = topics::under(namespace, leaf::MARK_DEMO);
        let client = wgail_ros::client::<MarkDemo>(&mut node, &service)?;
        Ok(MarkClient { node, client, namespace: namespace.to_owned(), service })
    }

    /// Waits up to `wait` for a recorder to serve the marks, then makes one; the recorder's
    /// reason when it refuses.
    pub async fn mark(&self, request: MarkDemoRequest, wait: Duration) -> Result<MarkDemoResponse, ClientError> {
        let service = self.service.clone();
        if !wgail_ros::matched_within(wait, || self.client.wait_for_service(&self.node)).await {
            return Err(ClientError::NoRecorder { service, namespace: self.namespace.clone(), wait });
        }
        let response = tokio::time::timeout(ANSWER_WAIT, self.client.async_call_service(request))
            .await
            .map_err(|_| ClientError::NoAnswer { service: service.clone(), wait: ANSWER_WAIT })?
            .map_err(|e| ClientError::Call { service, message: format!("{e:?}") })?;
        if !response.success {
            return Err(ClientError::MarkRefused(response.message));
        }
        Ok(response)
    }
}

/// One mark from a process that makes only this one, as `wgail demo` does.
pub async fn mark_demo(
    dds: &DdsArgs,
    namespace: &str,
    request: MarkDemoRequest,
    wait: Duration,
) -> Result<MarkDemoResponse, ClientError> {
    MarkClient::new(dds, namespace)?.mark(request, wait).await
}
