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

impl Dataset {
    /// Reads the demonstrations of every bag (a directory or a single `.mcap`).
    pub fn read(bags: &[PathBuf], mode: ReadMode) -> Result<Dataset, BagError> {
        let mut dataset = Dataset::default();
        for path in bags {
            let bag = Bag::open(path)?;
            let messages = bag.read_messages(mode, &mut dataset.warnings)?;
            dataset.add_bag(&bag, &messages, mode)?;
        }
        Ok(dataset)
    }

    pub fn pairs(&self) -> usize {
        self.demonstrations.iter().map(Demonstration::len).sum()
    }

    fn add_bag(&mut self, bag: &Bag, messages: &[BagMessage], mode: ReadMode) -> Result<(), BagError> {
        let mut meta: BTreeMap<String, EventsOfDemo> = BTreeMap::new();
        let mut records: BTreeMap<String, BTreeMap<u64, StepRecord>> = BTreeMap::new();
        let mut unnamed = 0usize;
        let mut observations: Vec<(Observation, u64)> = Vec::new();
        let mut commands: Vec<(usize, Vec<f64>)> = Vec::new();
        let mut unanswering = 0usize;
        let mut unknown: BTreeMap<(String, String), usize> = BTreeMap::new();
        let mut checked = BTreeSet::new();
        for (index, message) in messages.iter().enumerate() {
            if definitions::message_file(&message.type_name).is_err() {
                *unknown.entry((message.topic.to_string(), message.type_name.to_string())).or_default() += 1;
                continue;
            }
            if *message.type_name == *EpisodeEvent::type_name() {
                let event: EpisodeEvent = decode(bag, message, index, &mut checked)?;
                let entry = meta.entry(event.demo_id.clone()).or_insert(EventsOfDemo {
                    operator_name: event.operator_name.clone(),
                    confidence: event.confidence(),
                    ..EventsOfDemo::default()
                });
                entry.aborted |= event.kind == EpisodeEvent::ABORT;
                entry.ended |= event.kind == EpisodeEvent::END || event.kind == EpisodeEvent::ABORT;
            } else if *message.type_name == *StepRecord::type_name() {
                let record: StepRecord = decode(bag, message, index, &mut checked)?;
                if record.demo_id.is_empty() {
                    unnamed += 1;
                } else {
                    if records.is_empty() {
                        (observations, commands) = (Vec::new(), Vec::new());
                    }
                    records.entry(record.demo_id.clone()).or_default().insert(record.step, record);
                }
            } else if *message.type_name == *EnvSpec::type_name() {
                let spec: EnvSpec = decode(bag, message, index, &mut checked)?;
                self.tasks.insert(spec.task);
            } else if *message.type_name == *Observation::type_name() {
                // Observations and commands only serve the fallback pairing of a bag without
                // step records: once one is seen, they are neither decoded nor kept.
                if records.is_empty() {
                    observations.push((decode_observation(bag, message, index, &mut checked)?, message.publish_time));
                }
            } else if *message.type_name == *Float64MultiArray::type_name() && records.is_empty() {
                // Remember which observation was the latest when the command arrived.
                let command: Float64MultiArray = decode(bag, message, index, &mut checked)?;
                if let Some(latest) = observations.len().checked_sub(1) {
                    let (observation, published) = &observations[latest];
                    if observation.terminal || (observation.step == 0 && message.publish_time < *published) {
                        unanswering += 1;
                    } else {
                        commands.push((latest, command.data));
                    }
                }
            }
        }
        if records.is_empty() && !commands.is_empty() {
            let paired = pair_commands_with_observations(&observations, commands, &mut records);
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
        if records.is_empty() && meta.is_empty() {
            return Err(BagError::NoDemonstrations(bag.path.clone()));
        }
        for (demo_id, EventsOfDemo { operator_name: operator, .. }) in &meta {
            if !records.contains_key(demo_id) {
                let error = BagError::DemoWithoutActions { path: bag.path.clone(), demo_id: demo_id.clone() };
                match mode {
                    ReadMode::Strict => return Err(error),
                    ReadMode::Salvage => self.warnings.push(format!("left out: {error} (operator {operator})")),
                }
            }
        }
        for (demo_id, steps) in records {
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
                    steps.len()
                ));
            }
            let EventsOfDemo { operator_name, confidence, aborted, ended } = events;
            let mut demo = Demonstration {
                demo_id: demo_id.clone(),
                operator_name,
                confidence,
                aborted,
                incomplete: !ended,
                source_bag: bag.path.clone(),
                duration_s: 0.0,
                steps: Vec::with_capacity(steps.len()),
                observations: Vec::new(),
                actions: Vec::new(),
            };
            let stamps: Vec<i64> = steps.values().map(|r| r.header.stamp.as_nanos()).collect();
            if let (Some(first), Some(last)) = (stamps.iter().min(), stamps.iter().max()) {
                demo.duration_s = (last - first) as f64 * 1e-9;
            }
            for (step, record) in steps {
                self.check_dim(bag, &demo_id, step, "observation", record.observation.len())?;
                self.check_dim(bag, &demo_id, step, "action", record.action_applied.len())?;
                demo.steps.push(step);
                demo.observations.extend_from_slice(&record.observation);
                demo.actions.extend_from_slice(&record.action_applied);
            }
            self.demonstrations.push(demo);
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

/// Fallback pairing: one pair per observation, whose action is the last command logged after it
/// and before the next observation. Returns the number of pairs made.
fn pair_commands_with_observations(
    observations: &[(Observation, u64)],
    commands: Vec<(usize, Vec<f64>)>,
    records: &mut BTreeMap<String, BTreeMap<u64, StepRecord>>,
) -> usize {
    let mut last_command: BTreeMap<usize, Vec<f64>> = BTreeMap::new();
    for (observation, data) in commands {
        last_command.insert(observation, data);
    }
    let mut paired = 0;
    for (index, action) in last_command {
        let (observation, _) = &observations[index];
        if observation.demo_id.is_empty() {
            continue;
        }
        let record = StepRecord {
            header: observation.header.clone(),
            demo_id: observation.demo_id.clone(),
            step: observation.step,
            observation: observation.values.clone(),
            action_commanded: action.clone(),
            action_applied: action,
            ..Default::default()
        };
        records.entry(record.demo_id.clone()).or_default().insert(record.step, record);
        paired += 1;
    }
    paired
}
