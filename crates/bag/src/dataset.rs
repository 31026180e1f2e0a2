//! The trainer's dataset: demonstrations as (observation, action) sequences, read from bags.
//!
//! Pairs come from the sim's step records (`wgail_msgs/msg/StepRecord`), ordered by their step
//! index: each record holds the observation the action was chosen from and the action as
//! applied. Episode events (`wgail_msgs/msg/EpisodeEvent`) name each demonstration's operator
//! and optional confidence, and mark aborted ones, which are kept. A demonstration that
//! started but never ended (the recording stopped while it was open) is kept and marked
//! incomplete.
//!
//! **Fallback pairing.** A robot bridge that publishes no step records still gives observations
//! (`wgail_msgs/msg/Observation`) and commands (`std_msgs/msg/Float64MultiArray`). Then each
//! command is paired with the latest observation logged before it; when several commands
//! follow one observation, the last one before the next observation is the pair's action.
//! As a streaming sim does (`msgs/README.md`), a terminal observation takes no command, and a
//! step 0 observation takes none written (publish time) before it was published: those answer
//! an earlier episode, and are left out. This rests on receive times, not on what the robot
//! applied, so it is used only where a bag has no step records, and a warning says so.

use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;

use wgail_msgs::std_msgs::Float64MultiArray;
use wgail_msgs::{cdr, definitions, EnvSpec, EpisodeEvent, Observation, RosMessage, StepRecord};

use crate::reader::{Bag, BagMessage, ReadMode};
use crate::BagError;

/// What a bag's episode events say of one demonstration.
#[derive(Debug, Clone, Default)]
struct EventsOfDemo {
    operator_name: String,
    confidence: Option<f64>,
    aborted: bool,
    /// An END or ABORT was recorded.
    ended: bool,
}

/// One demonstration: one episode of one operator.
#[derive(Debug, Clone, PartialEq)]
pub struct Demonstration {
    pub demo_id: String,
    pub operator_name: String,
    pub confidence: Option<f64>,
    pub aborted: bool,
    /// It has a START but neither END nor ABORT: the recording stopped while it was open.
    pub incomplete: bool,
    pub source_bag: PathBuf,
    /// Sim time from the first pair's stamp to the last's, in seconds.
    pub duration_s: f64,
    /// The step index of each pair, ascending.
    pub steps: Vec<u64>,
    /// Row-major, one observation per pair.
    pub observations: Vec<f64>,
    /// Row-major, one action per pair.
    pub actions: Vec<f64>,
}

impl Demonstration {
    /// Ended with END: neither aborted nor cut off by the end of the recording.
    pub fn is_complete(&self) -> bool {
        !self.aborted && !self.incomplete
    }

    pub fn len(&self) -> usize {
        self.steps.len()
    }

    pub fn is_empty(&self) -> bool {
        self.steps.is_empty()
    }
}

#[derive(Debug, Clone, Default)]
pub struct Dataset {
    pub demonstrations: Vec<Demonstration>,
    pub observation_dim: usize,
    pub action_dim: usize,
    /// The tasks the bags' env specs name (`wgail_msgs/EnvSpec.task`); empty if none recorded one.
    pub tasks: BTreeSet<String>,
    /// What was left out or guessed, in salvage mode or otherwise; never silent.
    pub warnings: Vec<String>,
}

/// One demonstration's pairs as they are read: flat rows in arrival order, put in step order
/// when the bag is done. Nothing else of a step record is kept, so a bag of a million pairs
/// needs little more memory than its arrays.
#[derive(Debug, Default)]
struct ArrivingPairs {
    steps: Vec<u64>,
    stamps: Vec<i64>,
    observations: Vec<f64>,
    actions: Vec<f64>,
}

impl ArrivingPairs {
    fn push(&mut self, step: u64, stamp: i64, observation: &[f64], action: &[f64]) {
        self.steps.push(step);
        self.stamps.push(stamp);
        self.observations.extend_from_slice(observation);
        self.actions.extend_from_slice(action);
    }

    /// The arrival indices in step order; of two pairs with one step, the later one.
    fn in_step_order(&self) -> Vec<usize> {
        let mut order: Vec<usize> = (0..self.steps.len()).collect();
        order.sort_by_key(|&i| (self.steps[i], i));
        let mut kept: Vec<usize> = Vec::with_capacity(order.len());
        for i in order {
            match kept.last_mut() {
                Some(last) if self.steps[*last] == self.steps[i] => *last = i,
                _ => kept.push(i),
            }
        }
        kept
    }
}

/// A fallback message: an observation (with its publish time) or a command.
enum Fallback {
    Observation(Observation, u64),
    Command(Vec<f64>, u64),
}

/// What one bag's messages have given so far.
#[derive(Default)]
struct BagReading {
    meta: BTreeMap<String, EventsOfDemo>,
    pairs: BTreeMap<String, ArrivingPairs>,
    unnamed: usize,
    /// Observations and commands by log time, for a bag without step records.
    fallback: Vec<(u64, usize, Fallback)>,
    unknown: BTreeMap<(String, String), usize>,
    checked: BTreeSet<String>,
    index: usize,
}

impl Dataset {
    /// Reads the demonstrations of every bag (a directory or a single `.mcap`), one message at
    /// a time.
    pub fn read(bags: &[PathBuf], mode: ReadMode) -> Result<Dataset, BagError> {
        let mut dataset = Dataset::default();
        for path in bags {
            let bag = Bag::open(path)?;
            let mut reading = BagReading::default();
            let mut warnings = std::mem::take(&mut dataset.warnings);
            let read = bag.for_each_message(mode, &mut warnings, |message| dataset.take(&bag, &mut reading, message));
            dataset.warnings = warnings;
            read?;
            dataset.add_bag(&bag, reading, mode)?;
        }
        Ok(dataset)
    }

    pub fn pairs(&self) -> usize {
        self.demonstrations.iter().map(Demonstration::len).sum()
    }

    /// Takes in one message of `bag`.
    fn take(&mut self, bag: &Bag, reading: &mut BagReading, message: BagMessage) -> Result<(), BagError> {
        let index = reading.index;
        reading.index += 1;
        let checked = &mut reading.checked;
        if definitions::message_file(&message.type_name).is_err() {
            *reading.unknown.entry((message.topic.to_string(), message.type_name.to_string())).or_default() += 1;
        } else if *message.type_name == *EpisodeEvent::type_name() {
            let event: EpisodeEvent = decode(bag, &message, index, checked)?;
            let entry = reading.meta.entry(event.demo_id.clone()).or_insert(EventsOfDemo {
                operator_name: event.operator_name.clone(),
                confidence: event.confidence(),
                ..EventsOfDemo::default()
            });
            entry.aborted |= event.kind == EpisodeEvent::ABORT;
            entry.ended |= event.kind == EpisodeEvent::END || event.kind == EpisodeEvent::ABORT;
        } else if *message.type_name == *StepRecord::type_name() {
            let record: StepRecord = decode(bag, &message, index, checked)?;
            if record.demo_id.is_empty() {
                reading.unnamed += 1;
            } else {
                self.check_dim(bag, &record.demo_id, record.step, "observation", record.observation.len())?;
                self.check_dim(bag, &record.demo_id, record.step, "action", record.action_applied.len())?;
                reading.fallback = Vec::new();
                let stamp = record.header.stamp.as_nanos();
                let pairs = reading.pairs.entry(record.demo_id).or_default();
                pairs.push(record.step, stamp, &record.observation, &record.action_applied);
            }
        } else if *message.type_name == *EnvSpec::type_name() {
            let spec: EnvSpec = decode(bag, &message, index, checked)?;
            self.tasks.insert(spec.task);
        } else if reading.pairs.is_empty() {
            // Observations and commands only serve the fallback pairing of a bag without step
            // records: once one is seen, they are neither decoded nor kept.
            let at = (message.log_time, index);
            if *message.type_name == *Observation::type_name() {
                let observation = decode_observation(bag, &message, index, checked)?;
                reading.fallback.push((at.0, at.1, Fallback::Observation(observation, message.publish_time)));
            } else if *message.type_name == *Float64MultiArray::type_name() {
                let command: Float64MultiArray = decode(bag, &message, index, checked)?;
                reading.fallback.push((at.0, at.1, Fallback::Command(command.data, message.publish_time)));
            }
        }
        Ok(())
    }

    fn add_bag(&mut self, bag: &Bag, reading: BagReading, mode: ReadMode) -> Result<(), BagError> {
        let BagReading { meta, mut pairs, unnamed, mut fallback, unknown, .. } = reading;
        if pairs.is_empty() && !fallback.is_empty() {
            fallback.sort_by_key(|(log_time, index, _)| (*log_time, *index));
            let Pairing { answering, paired, unanswering } =
                pair_commands_with_observations(fallback, &mut pairs, self, bag)?;
            if answering > 0 {
                self.warnings.push(format!(
                    "{}: no step records; paired {paired} commands with the latest observation before each (fallback pairing, by receive time)",
                    bag.path.display()
                ));
                if unanswering > 0 {
                    self.warnings.push(format!(
                        "{}: left out {unanswering} commands that answer no observation (after a terminal one, or written before an episode's first)",
                        bag.path.display()
                    ));
                }
            }
        }
        for ((topic, type_name), count) in unknown {
            let error = BagError::UnknownType { path: bag.path.clone(), topic, type_name };
            match mode {
                ReadMode::Strict => return Err(error),
                ReadMode::Salvage => self.warnings.push(format!("left out {count} messages: {error}")),
            }
        }
        if unnamed > 0 {
            self.warnings.push(format!(
                "{}: left out {unnamed} step records that belong to no named demonstration",
                bag.path.display()
            ));
        }
        if pairs.is_empty() && meta.is_empty() {
            return Err(BagError::NoDemonstrations(bag.path.clone()));
        }
        for (demo_id, EventsOfDemo { operator_name: operator, .. }) in &meta {
            if !pairs.contains_key(demo_id) {
                let error = BagError::DemoWithoutActions { path: bag.path.clone(), demo_id: demo_id.clone() };
                match mode {
                    ReadMode::Strict => return Err(error),
                    ReadMode::Salvage => self.warnings.push(format!("left out: {error} (operator {operator})")),
                }
            }
        }
        let (od, ad) = (self.observation_dim, self.action_dim);
        for (demo_id, arriving) in pairs {
            let order = arriving.in_step_order();
            let events = meta.get(&demo_id).cloned().unwrap_or_else(|| {
                self.warnings.push(format!(
                    "{}: demonstration {demo_id} has no episode events; its operator is unknown",
                    bag.path.display()
                ));
                EventsOfDemo { ended: true, ..EventsOfDemo::default() }
            });
            if !events.ended {
                self.warnings.push(format!(
                    "{}: demonstration {demo_id} ({} pairs) never ended: the recording stopped while it was open; marked incomplete",
                    bag.path.display(),
                    order.len()
                ));
            }
            let stamps = order.iter().map(|&i| arriving.stamps[i]);
            let (first, last) = stamps.fold((i64::MAX, i64::MIN), |(lo, hi), t| (lo.min(t), hi.max(t)));
            let EventsOfDemo { operator_name, confidence, aborted, ended } = events;
            self.demonstrations.push(Demonstration {
                demo_id,
                operator_name,
                confidence,
                aborted,
                incomplete: !ended,
                source_bag: bag.path.clone(),
                duration_s: if order.is_empty() { 0.0 } else { (last - first) as f64 * 1e-9 },
                steps: order.iter().map(|&i| arriving.steps[i]).collect(),
                observations: order
                    .iter()
                    .flat_map(|&i| &arriving.observations[i * od..(i + 1) * od])
                    .copied()
                    .collect(),
                actions: order.iter().flat_map(|&i| &arriving.actions[i * ad..(i + 1) * ad]).copied().collect(),
            });
        }
        Ok(())
    }

    fn check_dim(
        &mut self,
        bag: &Bag,
        demo_id: &str,
        step: u64,
        what: &'static str,
        got: usize,
    ) -> Result<(), BagError> {
        let expected = if what == "observation" { &mut self.observation_dim } else { &mut self.action_dim };
        if *expected == 0 {
            *expected = got;
        }
        if *expected == got {
            Ok(())
        } else {
            Err(BagError::DimensionChanged {
                path: bag.path.clone(),
                demo_id: demo_id.into(),
                step,
                what,
                expected: *expected,
                got,
            })
        }
    }
}

/// `wgail_msgs/msg/Observation` as bags recorded before its `terminal` field hold it.
#[derive(serde::Deserialize)]
struct ObservationBeforeTerminal {
    header: wgail_msgs::std_msgs::Header,
    env_index: u32,
    demo_id: String,
    step: u64,
    values: Vec<f64>,
}

/// Decodes an observation of today's schema, or of the one before `terminal` (read as false).
fn decode_observation(
    bag: &Bag,
    message: &BagMessage,
    index: usize,
    checked: &mut BTreeSet<String>,
) -> Result<Observation, BagError> {
    if checked.contains(&*message.topic) {
        return decode(bag, message, index, checked);
    }
    let earlier_key = format!("{}\u{0}before terminal", message.topic);
    if !checked.contains(&earlier_key) {
        let schema = definitions::schema_text(&Observation::type_name())?;
        let earlier = schema.lines().filter(|l| !l.starts_with("bool terminal")).collect::<Vec<_>>().join("\n");
        if message.schema_text.trim_end() == earlier {
            checked.insert(earlier_key.clone());
        }
    }
    if !checked.contains(&earlier_key) {
        return decode(bag, message, index, checked);
    }
    let old: ObservationBeforeTerminal = cdr::decode(&message.data).map_err(|e| BagError::BadMessage {
        path: bag.path.clone(),
        topic: message.topic.to_string(),
        type_name: message.type_name.to_string(),
        index,
        message: e.to_string(),
    })?;
    let ObservationBeforeTerminal { header, env_index, demo_id, step, values } = old;
    Ok(Observation { header, env_index, demo_id, step, values, terminal: false })
}

/// Decodes a message whose schema must be wgail-msgs' own; each topic's schema is compared once.
fn decode<T: RosMessage>(
    bag: &Bag,
    message: &BagMessage,
    index: usize,
    checked: &mut BTreeSet<String>,
) -> Result<T, BagError> {
    if !checked.contains(&*message.topic) {
        if message.schema_text.trim_end() != definitions::schema_text(&T::type_name())? {
            return Err(BagError::SchemaMismatch {
                path: bag.path.clone(),
                topic: message.topic.to_string(),
                type_name: message.type_name.to_string(),
            });
        }
        checked.insert(message.topic.to_string());
    }
    cdr::decode(&message.data).map_err(|e| BagError::BadMessage {
        path: bag.path.clone(),
        topic: message.topic.to_string(),
        type_name: message.type_name.to_string(),
        index,
        message: e.to_string(),
    })
}

/// Fallback pairing, over the observations and commands in log-time order: one pair per
/// observation, whose action is the last command logged after it and before the next
/// observation. A command after a terminal observation, or written before a step 0 observation
/// was published, answers none.
fn pair_commands_with_observations(
    fallback: Vec<(u64, usize, Fallback)>,
    pairs: &mut BTreeMap<String, ArrivingPairs>,
    dataset: &mut Dataset,
    bag: &Bag,
) -> Result<Pairing, BagError> {
    let mut observations: Vec<(Observation, u64)> = Vec::new();
    let mut last_command: BTreeMap<usize, Vec<f64>> = BTreeMap::new();
    let (mut answering, mut unanswering) = (0, 0);
    for (_, _, message) in fallback {
        match message {
            Fallback::Observation(observation, published) => observations.push((observation, published)),
            Fallback::Command(data, written) => match observations.last() {
                Some((observation, published))
                    if observation.terminal || (observation.step == 0 && written < *published) =>
                {
                    unanswering += 1;
                }
                Some(_) => {
                    answering += 1;
                    last_command.insert(observations.len() - 1, data);
                }
                None => {}
            },
        }
    }
    let mut paired = 0;
    for (index, action) in last_command {
        let (observation, _) = &observations[index];
        if observation.demo_id.is_empty() {
            continue;
        }
        dataset.check_dim(bag, &observation.demo_id, observation.step, "observation", observation.values.len())?;
        dataset.check_dim(bag, &observation.demo_id, observation.step, "action", action.len())?;
        let stamp = observation.header.stamp.as_nanos();
        pairs.entry(observation.demo_id.clone()).or_default().push(
            observation.step,
            stamp,
            &observation.values,
            &action,
        );
        paired += 1;
    }
    Ok(Pairing { answering, paired, unanswering })
}

/// What the fallback pairing did with a bag's commands.
struct Pairing {
    /// Commands that answer an observation, and the pairs they made (the last of each).
    answering: usize,
    paired: usize,
    /// Commands after a terminal observation, or written before an episode's first.
    unanswering: usize,
}
