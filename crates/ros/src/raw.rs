//! Raw CDR subscriptions, for the recorder: samples arrive as the bytes on the wire (with their
//! encapsulation header) and the publisher's source timestamp, never decoded.

use std::convert::Infallible;

use ros2_client::Context;
use rustdds::no_key::{Decode, DefaultDecoder, DeserializerAdapter, SimpleDataReader};
use rustdds::{QosPolicies, RepresentationIdentifier, Timestamp, TopicKind};

use crate::DdsError;

/// A sample's serialized bytes, starting with the 4-byte encapsulation header.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawCdr(pub Vec<u8>);

/// Keeps samples as bytes.
pub struct RawCdrAdapter;

#[derive(Clone)]
pub struct RawCdrDecoder;

impl DeserializerAdapter<RawCdr> for RawCdrAdapter {
    type Error = Infallible;
    type Decoded = RawCdr;

    fn supported_encodings() -> &'static [RepresentationIdentifier] {
        &[RepresentationIdentifier::CDR_LE, RepresentationIdentifier::CDR_BE]
    }

    fn transform_decoded(decoded: RawCdr) -> RawCdr {
        decoded
    }
}

impl DefaultDecoder<RawCdr> for RawCdrAdapter {
    type Decoder = RawCdrDecoder;
    const DECODER: RawCdrDecoder = RawCdrDecoder;
}

impl<'de> Decode<'de, RawCdr> for RawCdrDecoder {
    type Error = Infallible;

    fn decode_bytes(self, body: &'de [u8], encoding: RepresentationIdentifier) -> Result<RawCdr, Infallible> {
        // The header RustDDS took off: representation identifier, then two option bytes.
        let kind: u8 = if encoding == RepresentationIdentifier::CDR_LE { 0x01 } else { 0x00 };
        let mut bytes = Vec::with_capacity(body.len() + 4);
        bytes.extend_from_slice(&[0x00, kind, 0x00, 0x00]);
        bytes.extend_from_slice(body);
        Ok(RawCdr(bytes))
    }
}

/// Wall-clock nanoseconds since the epoch: the clock DDS source timestamps are read on.
pub fn wall_nanos() -> i64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default().as_nanos() as i64
}

/// Nanoseconds since the epoch of an RTPS timestamp.
pub fn timestamp_nanos(timestamp: Timestamp) -> u64 {
    let ticks = timestamp.to_ticks();
    let (seconds, fraction) = (ticks >> 32, ticks & 0xffff_ffff);
    seconds * 1_000_000_000 + ((fraction * 1_000_000_000) >> 32)
}

/// The DDS type name of a ROS type name: `pkg/msg/Name` is `pkg::msg::dds_::Name_`.
pub fn dds_type_name(type_name: &str) -> Result<String, DdsError> {
    match type_name.split('/').collect::<Vec<_>>()[..] {
        [package, kind, name] => Ok(format!("{package}::{kind}::dds_::{name}_")),
        _ => Err(DdsError::BadName { name: type_name.to_owned(), reason: "expected pkg/msg/Name".into() }),
    }
}

/// What the publishers of `topic` offer, as rosbag2 adapts to it: reliable only if every
/// publisher is, transient-local only if every publisher is. `None` while none is discovered.
pub fn offered_qos(context: &Context, topic: &str) -> Option<(bool, bool)> {
    let dds_name = format!("rt{topic}");
    let writers: Vec<_> = context
        .domain_participant()
        .discovered_writers()
        .into_iter()
        .filter(|w| w.publication_topic_data.topic_name == dds_name)
        .collect();
    if writers.is_empty() {
        return None;
    }
    let reliable = writers
        .iter()
        .all(|w| matches!(w.publication_topic_data.reliability, Some(rustdds::policy::Reliability::Reliable { .. })));
    let transient_local = writers
        .iter()
        .all(|w| matches!(w.publication_topic_data.durability, Some(rustdds::policy::Durability::TransientLocal)));
    Some((reliable, transient_local))
}

/// A raw reader of `topic`, whose samples have the ROS type `type_name`.
pub fn raw_reader(
    context: &Context,
    topic: &str,
    type_name: &str,
    qos: &ros2_client::QosProfile,
) -> Result<SimpleDataReader<RawCdr, RawCdrAdapter>, DdsError> {
    let policies: QosPolicies = qos.into();
    let _endpoints = crate::one_endpoint_at_a_time();
    let participant = context.domain_participant();
    let dds_topic = participant
        .create_topic(format!("rt{topic}"), dds_type_name(type_name)?, &policies, TopicKind::NoKey)
        .map_err(|e| DdsError::create(format!("topic {topic}"), e))?;
    let subscriber =
        participant.create_subscriber(&policies).map_err(|e| DdsError::create(format!("subscriber for {topic}"), e))?;
    subscriber
        .create_simple_datareader_no_key::<RawCdr, RawCdrAdapter>(&dds_topic, Some(policies))
        .map_err(|e| DdsError::create(format!("raw reader of {topic}"), e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_times_convert() {
        assert_eq!(dds_type_name("wgail_msgs/msg/StepRecord").unwrap(), "wgail_msgs::msg::dds_::StepRecord_");
        assert!(dds_type_name("StepRecord").is_err());
        let wall = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos() as u64;
        assert!(timestamp_nanos(Timestamp::now()).abs_diff(wall) < 1_000_000_000);
    }
}
