//! Bags written and read back: demonstrations, splitting, and every kind of bad bag.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use wgail_bag::qos::{Durability, History, Reliability};
use wgail_bag::{BagError, BagWriter, Dataset, QosProfile, ReadMode, Ros2McapWriter, SplitPolicy, Stamps, TopicId};
use wgail_msgs::sensor_msgs::JointState;
use wgail_msgs::{cdr, EnvSpec, EpisodeEvent, StepRecord};

fn qos() -> [QosProfile; 1] {
    [QosProfile::new(Reliability::Reliable, Durability::Volatile, History::KeepLast, 100)]
}

struct Recording {
    bag: BagWriter,
    events: TopicId,
    records: TopicId,
    clock: u64,
}

impl Recording {
    fn new(dir: &Path, split: SplitPolicy) -> Self {
        let mut bag = BagWriter::create(dir, split).unwrap();
        let spec = bag.add_topic::<EnvSpec>("/sim0/env_spec", &qos()).unwrap();
        let events = bag.add_topic::<EpisodeEvent>("/sim0/episode_events", &qos()).unwrap();
        let records = bag.add_topic::<StepRecord>("/sim0/step_record", &qos()).unwrap();
        bag.write(
            spec,
            Stamps { log_time: 1, publish_time: 1 },
            &EnvSpec { task: "Hopper-v5".into(), ..Default::default() },
        )
        .unwrap();
        Recording { bag, events, records, clock: 10 }
    }

    fn stamps(&mut self) -> Stamps {
        self.clock += 1;
        Stamps { log_time: self.clock, publish_time: self.clock }
    }

    fn event(&mut self, kind: u8, demo_id: &str, operator: &str, confidence: Option<f64>) {
        let event = EpisodeEvent {
            kind,
            demo_id: demo_id.into(),
            operator_name: operator.into(),
            has_confidence: confidence.is_some(),
            confidence: confidence.unwrap_or(0.0),
            ..Default::default()
        };
        let stamps = self.stamps();
        self.bag.write(self.events, stamps, &event).unwrap();
        // The open demonstration's start goes into every later file.
        let carried =
            if kind == EpisodeEvent::START { vec![(stamps, wgail_msgs::cdr::encode(&event).unwrap())] } else { vec![] };
        self.bag.carry(self.events, carried);
    }

    fn steps(&mut self, demo_id: &str, count: u64, obs_dim: usize) {
        for step in 0..count {
            let record = StepRecord {
                demo_id: demo_id.into(),
                step,
                observation: (0..obs_dim)
                    .map(|k| (step * 10 + k as u64) as f64 + ((step * 7919) % 113) as f64 / 113.0)
                    .collect(),
                action_applied: vec![step as f64 * 0.01; 3],
                ..Default::default()
            };
            let stamps = self.stamps();
            self.bag.write(self.records, stamps, &record).unwrap();
        }
    }

    fn demo(&mut self, demo_id: &str, operator: &str, confidence: Option<f64>, steps: u64, end: u8) {
        self.event(EpisodeEvent::START, demo_id, operator, confidence);
        self.steps(demo_id, steps, 11);
        self.event(end, demo_id, operator, confidence);
    }
}

fn two_demo_bag(dir: &Path, split: SplitPolicy) -> PathBuf {
    let path = dir.join("two_demos");
    let mut rec = Recording::new(&path, split);
    rec.demo("ckpt1-00000001", "ckpt1", Some(0.2), 400, EpisodeEvent::END);
    rec.demo("ckpt3-00000002", "ckpt3", None, 300, EpisodeEvent::ABORT);
    rec.bag.finish().unwrap();
    path
}

#[test]
fn demonstrations_read_back_with_their_operators_across_split_files() {
    let dir = tempfile::tempdir().unwrap();
    let split = SplitPolicy { max_file_bytes: Some(16 * 1024), max_file_duration_ns: None };
    let path = two_demo_bag(dir.path(), split);
    let files = std::fs::read_dir(&path)
        .unwrap()
        .filter(|e| e.as_ref().unwrap().path().extension().is_some_and(|x| x == "mcap"))
        .count();
    assert!(files > 2, "the bag should have split, has {files} file(s)");

    let dataset = Dataset::read(std::slice::from_ref(&path), ReadMode::Strict).unwrap();
    assert_eq!((dataset.observation_dim, dataset.action_dim, dataset.pairs()), (11, 3, 700));
    let [first, second] = &dataset.demonstrations[..] else { panic!("{:?}", dataset.demonstrations.len()) };
    assert_eq!(
        (first.demo_id.as_str(), first.operator_name.as_str(), first.confidence, first.aborted),
        ("ckpt1-00000001", "ckpt1", Some(0.2), false)
    );
    assert_eq!((second.operator_name.as_str(), second.confidence, second.aborted), ("ckpt3", None, true));
    assert_eq!(first.steps, (0..400).collect::<Vec<_>>());
    assert_eq!(&first.observations[11..13], &[10.0 + 7919.0 % 113.0 / 113.0, 11.0 + 7919.0 % 113.0 / 113.0]);
    assert_eq!(first.source_bag, path);
    assert_eq!(dataset.tasks, BTreeSet::from(["Hopper-v5".to_owned()]), "the task the env spec names");
    assert!(dataset.warnings.is_empty(), "{:?}", dataset.warnings);
}

#[test]
fn a_single_mcap_file_is_a_bag_too() {
    let dir = tempfile::tempdir().unwrap();
    let path = two_demo_bag(dir.path(), SplitPolicy::default());
    let dataset = Dataset::read(&[path.join("two_demos_0.mcap")], ReadMode::Strict).unwrap();
    assert_eq!(dataset.demonstrations.len(), 2);
}

#[test]
fn a_recording_never_finished_is_named_with_the_command_that_recovers_it() {
    let dir = tempfile::tempdir().unwrap();
    let path = two_demo_bag(dir.path(), SplitPolicy::default());
    std::fs::remove_file(path.join("metadata.yaml")).unwrap();
    let err = Dataset::read(std::slice::from_ref(&path), ReadMode::Strict).unwrap_err();
    assert!(matches!(&err, BagError::UnfinishedRecording { path: p, mcap_files: 1 } if p == &path), "{err}");
    let message = err.to_string();
    assert!(message.contains("never finished") && message.contains("wgail bag recover"), "{message}");

    // A directory with no .mcap files either is not a bag at all.
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let err = Dataset::read(std::slice::from_ref(&empty), ReadMode::Strict).unwrap_err();
    assert!(matches!(&err, BagError::MissingMetadata(p) if p == &empty), "{err}");
    assert!(err.to_string().contains("no metadata.yaml"));
}

/// A demonstration still open when the recording stopped (a START, pairs, and no END), in a
/// finished bag and in one recovered from a crash: kept, marked incomplete, counted apart.
#[test]
fn a_demonstration_that_never_ended_is_kept_and_marked_incomplete() {
    let dir = tempfile::tempdir().unwrap();
    let write = |path: &Path| {
        let mut rec = Recording::new(path, SplitPolicy::default());
        rec.demo("alice-00000001", "alice", Some(1.0), 50, EpisodeEvent::END);
        rec.event(EpisodeEvent::START, "alice-00000002", "alice", Some(1.0));
        rec.steps("alice-00000002", 30, 11);
        rec
    };
    let finished = dir.path().join("finished");
    write(&finished).bag.finish().unwrap();
    let crashed = dir.path().join("crashed");
    let mut rec = write(&crashed);
    rec.bag.flush().unwrap();
    std::mem::forget(rec); // as a killed recorder leaves it: flushed, never finished
    let recovered = dir.path().join("recovered");
    wgail_bag::recover(&crashed, &recovered).unwrap();

    for path in [finished, recovered] {
        let dataset = Dataset::read(std::slice::from_ref(&path), ReadMode::Strict).unwrap();
        let [ended, open] = &dataset.demonstrations[..] else { panic!("{:?}", dataset.demonstrations) };
        assert!(ended.is_complete() && !ended.incomplete, "{}", path.display());
        assert!(open.incomplete && !open.aborted && !open.is_complete(), "{}", path.display());
        assert_eq!(open.len(), 30);
        assert!(
            dataset.warnings.iter().any(|w| w.contains("alice-00000002 (30 pairs) never ended")),
            "{:?}",
            dataset.warnings
        );
        let summary = wgail_bag::BagSummary::of(&path, ReadMode::Strict).unwrap();
        let alice = &summary.operators["alice"];
        assert_eq!((alice.demonstrations, alice.aborted, alice.incomplete, alice.pairs), (2, 0, 1, 80));
        assert!(summary.to_string().contains("incomplete"), "{summary}");
    }
}

#[test]
fn a_truncated_file_is_an_error_or_salvaged_on_request() {
    let dir = tempfile::tempdir().unwrap();
    let split = SplitPolicy { max_file_bytes: Some(64 * 1024), max_file_duration_ns: None };
    let path = two_demo_bag(dir.path(), split);
    let file = path.join("two_demos_0.mcap");
    let bytes = std::fs::read(&file).unwrap();
    std::fs::write(&file, &bytes[..bytes.len() * 6 / 10]).unwrap();

    let err = Dataset::read(std::slice::from_ref(&path), ReadMode::Strict).unwrap_err();
    assert!(matches!(&err, BagError::Corrupt { path: p, .. } if p == &file), "{err}");
    assert!(err.to_string().contains("two_demos_0.mcap: not a valid MCAP file"), "{err}");

    let salvaged = Dataset::read(&[path], ReadMode::Salvage).unwrap();
    assert!(salvaged.pairs() > 0 && salvaged.pairs() < 700, "{}", salvaged.pairs());
    assert!(salvaged.warnings.iter().any(|w| w.contains("two_demos_0.mcap: read")), "{:?}", salvaged.warnings);
}

#[test]
fn a_foreign_schema_for_a_known_type_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("foreign.mcap");
    let mut writer = Ros2McapWriter::new(std::io::BufWriter::new(std::fs::File::create(&file).unwrap())).unwrap();
    let channel = writer
        .add_channel_raw("/sim0/step_record", "wgail_msgs/msg/StepRecord", "float64 x\n", &BTreeMap::new())
        .unwrap();
    writer
        .write_serialized(channel, Stamps { log_time: 1, publish_time: 1 }, &[0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0])
        .unwrap();
    writer.finish().unwrap();
    let err = Dataset::read(&[file], ReadMode::Strict).unwrap_err();
    assert!(
        err.to_string()
            .contains("topic /sim0/step_record has type wgail_msgs/msg/StepRecord with a schema that differs"),
        "{err}"
    );
}

#[test]
fn a_bag_of_other_types_holds_no_demonstrations() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("joints");
    let mut bag = BagWriter::create(&path, SplitPolicy::default()).unwrap();
    let topic = bag.add_topic::<JointState>("/joint_states", &qos()).unwrap();
    bag.write(topic, Stamps { log_time: 1, publish_time: 1 }, &JointState::default()).unwrap();
    bag.finish().unwrap();
    let err = Dataset::read(&[path], ReadMode::Strict).unwrap_err();
    assert!(err.to_string().contains("holds no demonstrations"), "{err}");
}

#[test]
fn a_demonstration_without_actions_is_an_error_or_left_out_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("empty_demo");
    let mut rec = Recording::new(&path, SplitPolicy::default());
    rec.demo("ckpt1-00000001", "ckpt1", None, 5, EpisodeEvent::END);
    rec.event(EpisodeEvent::START, "ckpt2-00000002", "ckpt2", None);
    rec.event(EpisodeEvent::ABORT, "ckpt2-00000002", "ckpt2", None);
    rec.bag.finish().unwrap();
    let err = Dataset::read(std::slice::from_ref(&path), ReadMode::Strict).unwrap_err();
    assert!(err.to_string().contains("demonstration ckpt2-00000002 has no actions"), "{err}");
    let salvaged = Dataset::read(&[path], ReadMode::Salvage).unwrap();
    assert_eq!(salvaged.demonstrations.len(), 1);
    assert!(salvaged.warnings.iter().any(|w| w.contains("ckpt2-00000002")));
}

#[test]
fn an_observation_dimension_that_changes_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("dims");
    let mut rec = Recording::new(&path, SplitPolicy::default());
    rec.demo("ckpt1-00000001", "ckpt1", None, 5, EpisodeEvent::END);
    rec.event(EpisodeEvent::START, "ckpt1-00000002", "ckpt1", None);
    rec.steps("ckpt1-00000002", 3, 12);
    rec.bag.finish().unwrap();
    let err = Dataset::read(&[path], ReadMode::Strict).unwrap_err();
    assert!(
        err.to_string()
            .ends_with("demonstration ckpt1-00000002 step 0: observation has 12 values, earlier ones had 11"),
        "{err}"
    );
}

#[test]
fn an_existing_bag_is_never_overwritten() {
    let dir = tempfile::tempdir().unwrap();
    let path = two_demo_bag(dir.path(), SplitPolicy::default());
    let err = BagWriter::create(&path, SplitPolicy::default()).err().unwrap();
    assert!(err.to_string().contains("already exists and is not empty"), "{err}");
}

#[test]
fn merge_joins_bags_and_filter_keeps_or_drops_demonstrations() {
    use wgail_bag::weights::{BagRef, DatasetRef, PairWeight, WeightsFile};
    use wgail_bag::{filter, merge, Selection};

    let dir = tempfile::tempdir().unwrap();
    let first = two_demo_bag(dir.path(), SplitPolicy::default());
    let second = dir.path().join("third_demo");
    let mut rec = Recording::new(&second, SplitPolicy::default());
    rec.demo("ckpt2-00000003", "ckpt2", None, 50, EpisodeEvent::END);
    rec.bag.finish().unwrap();

    let merged = dir.path().join("merged");
    merge(&[first, second], &merged).unwrap();
    let dataset = Dataset::read(std::slice::from_ref(&merged), ReadMode::Strict).unwrap();
    let ids: Vec<&str> = dataset.demonstrations.iter().map(|d| d.demo_id.as_str()).collect();
    assert_eq!(ids, ["ckpt1-00000001", "ckpt2-00000003", "ckpt3-00000002"]);
    assert_eq!(dataset.pairs(), 750);

    let dropped = dir.path().join("dropped");
    let summary = filter(&merged, &dropped, &Selection::Drop(["ckpt1-00000001".to_string()].into())).unwrap();
    assert_eq!(summary.dropped.len(), 1);
    let left = Dataset::read(&[dropped], ReadMode::Strict).unwrap();
    assert_eq!(left.demonstrations.len(), 2);
    assert!(left.demonstrations.iter().all(|d| d.demo_id != "ckpt1-00000001"));

    // By learned weight: the weights file the trainer writes, filtered by mean weight.
    let weights = WeightsFile {
        dataset: DatasetRef {
            bags: vec![BagRef { path: "merged".into(), sha256: wgail_bag::weights::bag_sha256(&merged).unwrap() }],
            run: "test".into(),
        },
        pairs: [("ckpt1-00000001", 0.2), ("ckpt2-00000003", 0.9), ("ckpt3-00000002", 1.7)]
            .iter()
            .flat_map(|(id, w)| {
                (0..3).map(move |step| PairWeight {
                    demo_id: id.to_string(),
                    operator_name: String::new(),
                    bag: "merged".into(),
                    step,
                    weight: *w,
                })
            })
            .collect(),
    };
    let weights_path = dir.path().join("weights.jsonl");
    weights.write(&weights_path).unwrap();
    let read_back = WeightsFile::read(&weights_path).unwrap();
    assert_eq!(read_back, weights);
    let keep: std::collections::BTreeSet<String> =
        read_back.mean_weights().into_iter().filter(|(_, w)| *w >= 0.5).map(|(id, _)| id).collect();
    let curated = dir.path().join("curated");
    filter(&merged, &curated, &Selection::Keep(keep)).unwrap();
    let curated = Dataset::read(&[curated], ReadMode::Strict).unwrap();
    let ids: Vec<&str> = curated.demonstrations.iter().map(|d| d.demo_id.as_str()).collect();
    assert_eq!(ids, ["ckpt2-00000003", "ckpt3-00000002"]);

    std::fs::write(&weights_path, "{\"dataset\": {\"bags\": [], \"run\": \"x\"}}\n{\"demo_id\": 3}\n").unwrap();
    let err = WeightsFile::read(&weights_path).unwrap_err();
    assert!(err.to_string().contains("weights.jsonl, line 2: "), "{err}");
}

/// A bridge that publishes no step records: commands pair with the latest observation before
/// them, and a warning says the fallback was used.
#[test]
fn without_step_records_commands_pair_with_the_latest_observation() {
    use wgail_msgs::std_msgs::Float64MultiArray;
    use wgail_msgs::Observation;

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bridge");
    let mut bag = BagWriter::create(&path, SplitPolicy::default()).unwrap();
    let events = bag.add_topic::<EpisodeEvent>("/robot/episode_events", &qos()).unwrap();
    let observations = bag.add_topic::<Observation>("/robot/observation", &qos()).unwrap();
    let commands = bag.add_topic::<Float64MultiArray>("/robot/command", &qos()).unwrap();
    let mut t = 0;
    let mut at = || {
        t += 10;
        Stamps { log_time: t, publish_time: t }
    };
    let start = EpisodeEvent {
        kind: EpisodeEvent::START,
        demo_id: "arm-00000001".into(),
        operator_name: "alice".into(),
        ..Default::default()
    };
    bag.write(events, at(), &start).unwrap();
    bag.write(commands, at(), &Float64MultiArray::from_vec(vec![9.0])).unwrap(); // before any observation: no pair
    for step in 0..3u64 {
        let observation =
            Observation { demo_id: "arm-00000001".into(), step, values: vec![step as f64, 1.0], ..Default::default() };
        bag.write(observations, at(), &observation).unwrap();
        if step == 0 {
            // A late answer to an earlier episode: written before step 0's observation went out.
            let mut late = at();
            late.publish_time = late.log_time - 15;
            bag.write(commands, late, &Float64MultiArray::from_vec(vec![-7.0])).unwrap();
        }
        bag.write(commands, at(), &Float64MultiArray::from_vec(vec![step as f64 * 10.0])).unwrap();
        bag.write(commands, at(), &Float64MultiArray::from_vec(vec![step as f64 * 10.0 + 1.0])).unwrap();
    }
    let terminal = Observation {
        demo_id: "arm-00000001".into(),
        step: 3,
        values: vec![3.0, 1.0],
        terminal: true,
        ..Default::default()
    };
    bag.write(observations, at(), &terminal).unwrap();
    bag.write(commands, at(), &Float64MultiArray::from_vec(vec![30.0])).unwrap(); // answers nothing
    bag.finish().unwrap();

    let dataset = Dataset::read(&[path], ReadMode::Strict).unwrap();
    let demo = &dataset.demonstrations[0];
    assert_eq!((demo.operator_name.as_str(), demo.steps.clone()), ("alice", vec![0, 1, 2]));
    assert_eq!(demo.observations, [0.0, 1.0, 1.0, 1.0, 2.0, 1.0]);
    assert_eq!(demo.actions, [1.0, 11.0, 21.0], "the last command before the next observation");
    assert!(dataset.warnings.iter().any(|w| w.contains("fallback pairing")), "{:?}", dataset.warnings);
    assert!(
        dataset.warnings.iter().any(|w| w.contains("left out 2 commands that answer no observation")),
        "{:?}",
        dataset.warnings
    );
}

#[test]
fn a_type_wgail_msgs_does_not_define_is_an_error_unless_salvaging() {
    let dir = tempfile::tempdir().unwrap();
    // A camera topic beside one step record.
    let file = dir.path().join("foreign.mcap");
    let mut writer = Ros2McapWriter::new(std::io::BufWriter::new(std::fs::File::create(&file).unwrap())).unwrap();
    let channel =
        writer.add_channel_raw("/camera/image", "sensor_msgs/msg/Image", "uint32 height\n", &BTreeMap::new()).unwrap();
    writer.write_serialized(channel, Stamps { log_time: 1, publish_time: 1 }, &[0, 1, 0, 0, 1, 0, 0, 0]).unwrap();
    let records = writer.add_channel::<StepRecord>("/sim0/step_record", &BTreeMap::new()).unwrap();
    writer
        .write(
            records,
            Stamps { log_time: 2, publish_time: 2 },
            &StepRecord {
                demo_id: "x-00000001".into(),
                observation: vec![0.0; 11],
                action_applied: vec![0.0; 3],
                ..Default::default()
            },
        )
        .unwrap();
    writer.finish().unwrap();
    let err = Dataset::read(std::slice::from_ref(&file), ReadMode::Strict).unwrap_err();
    assert!(
        err.to_string()
            .contains("topic /camera/image has type 'sensor_msgs/msg/Image', which wgail-msgs does not define"),
        "{err}"
    );
    let salvaged = Dataset::read(&[file], ReadMode::Salvage).unwrap();
    assert_eq!(salvaged.pairs(), 1);
    assert!(salvaged.warnings.iter().any(|w| w.contains("left out 1 messages")), "{:?}", salvaged.warnings);
}

#[test]
fn recovering_a_directory_without_mcap_files_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let err = wgail_bag::recover(dir.path(), &dir.path().join("out")).unwrap_err();
    assert!(err.to_string().ends_with("holds no .mcap files to recover"), "{err}");
}

#[test]
fn observations_recorded_before_the_terminal_field_still_read() {
    use wgail_msgs::std_msgs::Float64MultiArray;
    #[derive(serde::Serialize)]
    struct ObservationBeforeTerminal {
        header: wgail_msgs::std_msgs::Header,
        env_index: u32,
        demo_id: String,
        step: u64,
        values: Vec<f64>,
    }
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("older.mcap");
    let mut writer = Ros2McapWriter::new(std::io::BufWriter::new(std::fs::File::create(&file).unwrap())).unwrap();
    let schema = wgail_msgs::definitions::schema_text("wgail_msgs/msg/Observation").unwrap();
    let earlier: Vec<&str> = schema.lines().filter(|l| !l.starts_with("bool terminal")).collect();
    assert_eq!(earlier.len() + 1, schema.lines().count(), "today's schema has the terminal line");
    let channel = writer
        .add_channel_raw("/robot/observation", "wgail_msgs/msg/Observation", &earlier.join("\n"), &BTreeMap::new())
        .unwrap();
    let commands = writer.add_channel::<Float64MultiArray>("/robot/command", &BTreeMap::new()).unwrap();
    for step in 0..2u64 {
        let observation = ObservationBeforeTerminal {
            header: Default::default(),
            env_index: 0,
            demo_id: "arm-00000002".into(),
            step,
            values: vec![step as f64],
        };
        let t = 10 * step + 1;
        writer
            .write_serialized(channel, Stamps { log_time: t, publish_time: t }, &cdr::encode(&observation).unwrap())
            .unwrap();
        let stamps = Stamps { log_time: t + 1, publish_time: t + 1 };
        writer.write(commands, stamps, &Float64MultiArray::from_vec(vec![step as f64 + 0.5])).unwrap();
    }
    writer.finish().unwrap();
    let dataset = Dataset::read(&[file], ReadMode::Strict).unwrap();
    let demo = &dataset.demonstrations[0];
    assert_eq!((demo.steps.clone(), demo.actions.clone()), (vec![0, 1], vec![0.5, 1.5]));
}
