//! Writing new bags from old ones: `merge` joins bags, `filter` keeps or drops demonstrations
//! (by id, or by their learned weight), `recover` (in `recover.rs`) salvages a crashed one.
//! All three copy messages byte for byte, with their topics, types, QoS and stamps.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use wgail_msgs::{cdr, EpisodeEvent, Observation, RosMessage, StepRecord};

use crate::bag_writer::{BagWriter, SplitPolicy, TopicId};
use crate::mcap_writer::Stamps;
use crate::qos::QosProfile;
use crate::reader::{Bag, BagMessage, ReadMode};
use crate::BagError;

/// Copies `messages` (in log-time order) into the new bag `output`; returns the message count.
pub(crate) fn write_bag(messages: &[BagMessage], output: &Path, warnings: &mut Vec<String>) -> Result<u64, BagError> {
    let mut bag = BagWriter::create(output, SplitPolicy::default())?;
    let mut topics: Vec<(String, String, TopicId)> = Vec::new();
    for message in messages {
        let id = match topics.iter().find(|(t, ty, _)| **t == *message.topic && **ty == *message.type_name) {
            Some((_, _, id)) => *id,
            None => {
                let qos: Vec<QosProfile> = if message.offered_qos.is_empty() {
                    Vec::new()
                } else {
                    serde_saphyr::from_str(&message.offered_qos).unwrap_or_else(|e| {
                        warnings.push(format!("{}: unreadable offered_qos_profiles, left out: {e}", message.topic));
                        Vec::new()
                    })
                };
                let id = bag.add_topic_named(&message.topic, &message.type_name, &qos)?;
                topics.push((message.topic.to_string(), message.type_name.to_string(), id));
                id
            }
        };
        bag.write_serialized(
            id,
            Stamps { log_time: message.log_time, publish_time: message.publish_time },
            &message.data,
        )?;
    }
    Ok(bag.finish()?.message_count)
}

/// Writes one bag holding every message of `inputs`, in log-time order.
pub fn merge(inputs: &[PathBuf], output: &Path) -> Result<u64, BagError> {
    let mut warnings = Vec::new();
    let mut messages = Vec::new();
    for input in inputs {
        messages.extend(Bag::open(input)?.read_messages(ReadMode::Strict, &mut warnings)?);
    }
    messages.sort_by_key(|m| m.log_time);
    write_bag(&messages, output, &mut warnings)
}

/// The demonstration a message belongs to, for the types that name one.
fn demo_of(message: &BagMessage) -> Option<String> {
    let decoded = |type_name: String| -> Option<String> {
        if type_name == StepRecord::type_name() {
            cdr::decode::<StepRecord>(&message.data).ok().map(|m| m.demo_id)
        } else if type_name == EpisodeEvent::type_name() {
            cdr::decode::<EpisodeEvent>(&message.data).ok().map(|m| m.demo_id)
        } else if type_name == Observation::type_name() {
            cdr::decode::<Observation>(&message.data).ok().map(|m| m.demo_id)
        } else {
            None
        }
    };
    decoded(message.type_name.to_string()).filter(|id| !id.is_empty())
}

/// Which demonstrations `filter` keeps.
#[derive(Debug, Clone, PartialEq)]
pub enum Selection {
    Keep(BTreeSet<String>),
    Drop(BTreeSet<String>),
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FilterSummary {
    pub kept: BTreeSet<String>,
    pub dropped: BTreeSet<String>,
    pub messages: u64,
}

/// Writes a new bag with the selected demonstrations. Messages that name no demonstration (the
/// env spec, joint states, commands) are kept as they are.
pub fn filter(input: &Path, output: &Path, selection: &Selection) -> Result<FilterSummary, BagError> {
    let mut warnings = Vec::new();
    let messages = Bag::open(input)?.read_messages(ReadMode::Strict, &mut warnings)?;
    let (mut kept, mut dropped) = (BTreeSet::new(), BTreeSet::new());
    let selected: Vec<BagMessage> = messages
        .into_iter()
        .filter(|m| match demo_of(m) {
            None => true,
            Some(demo) => {
                let keep = match selection {
                    Selection::Keep(ids) => ids.contains(&demo),
                    Selection::Drop(ids) => !ids.contains(&demo),
                };
                if keep {
                    kept.insert(demo)
                } else {
                    dropped.insert(demo)
                };
                keep
            }
        })
        .collect();
    let messages = write_bag(&selected, output, &mut warnings)?;
    Ok(FilterSummary { kept, dropped, messages })
}
