//! The operator over loopback DDS, driving a streaming sim node while the recorder records: the
//! bag reads back into the demonstrations the operator gave, whose actions are what its skill
//! and imperfection model give for the recorded observations.

use std::path::{Path, PathBuf};
use std::time::Duration;

use futures::StreamExt;
use wgail_bag::{Bag, Dataset, ReadMode};
use wgail_envs::{Env, Task};
use wgail_msgs::{cdr, EpisodeEvent, Observation, RosMessage, SimStatus, StepRecord};
use wgail_operator_node::{
    DemoOutcome, DemoSummary, ImperfectOperator, Imperfection, ImperfectionArgs, MistakeKind, OperatorArgs,
    OperatorSummary, Progress,
};
use wgail_recorder_node::RecorderArgs;
use wgail_rl::checkpoint::{self, Provenance};
use wgail_rl::config::PpoConfig;
use wgail_rl::learner::OnPolicyLearner;
use wgail_rl::nets::Layout;
use wgail_rl::skill::Skill;
use wgail_ros::topics::{self, sim as leaf};
use wgail_ros::{qos, DdsArgs, DdsConfig};
use wgail_sim_node::{Mode, SimArgs};

const LIMIT: Duration = Duration::from_secs(60);

/// An untrained policy as the skill, its output layer scaled up: as initialized (std 0.01) its
/// mean actions barely change from one observation to the next, so an answer to the wrong
/// observation would not show.
fn untrained_checkpoint(task: Task, seed: u64, dir: &Path) -> PathBuf {
    let ppo =
        OnPolicyLearner::new(PpoConfig { task, seed, num_envs: 1, ..PpoConfig::default() }, wgail_rl::Device::Cpu)
            .unwrap();
    let output_layer = *Layout::of(&ppo.net.arch).policy.last().unwrap();
    tch::no_grad(|| {
        let _ = output_layer.weight(&ppo.net.params).g_mul_scalar_(10.0);
    });
    let path = dir.join(format!("{}-{seed}", task.id()));
    checkpoint::save(&ppo, &path, &Provenance::default(), false).unwrap();
    path
}

/// Checks that every record commands `answers[step]`, the operator's answer to that step's
/// observation, bit for bit, or, where the operator was late, an earlier answer the sim still
/// held, or the sim's zero action when it held none (step 0's answer did not come within the
/// command timeout, or the held one timed out). Returns the late steps.
fn late_steps(records: &[&StepRecord], answers: &[Vec<f64>]) -> Vec<u64> {
    let mut late = Vec::new();
    for (i, record) in records.iter().enumerate() {
        if record.action_commanded != answers[i] {
            let zero_action = record.action_commanded.iter().all(|&a| a == 0.0);
            assert!(
                zero_action || answers[..i].iter().rev().any(|a| *a == record.action_commanded),
                "{} step {}: commanded {:?}, which the operator never chose (its answer: {:?})",
                record.demo_id,
                record.step,
                record.action_commanded,
                answers[i]
            );
            late.push(record.step);
        }
    }
    late
}

fn dds(domain: u16) -> DdsArgs {
    DdsArgs::loopback(domain)
}

fn sim_args(task: Task, namespace: &str, domain: u16, real_time_factor: f64) -> SimArgs {
    SimArgs {
        task,
        mode: Mode::Streaming,
        namespace: namespace.into(),
        num_envs: 1,
        threads: None,
        real_time_factor,
        command_timeout: 1.0, // step 0 waits up to 20 periods for the first answer
        auto_reset: false,
        controller: "effort_controller".into(),
        seed: 0,
        dds: dds(domain),
    }
}

fn operator_args(checkpoint: &Path, namespace: &str, domain: u16, name: &str) -> OperatorArgs {
    OperatorArgs {
        checkpoint: checkpoint.to_owned(),
        namespace: namespace.into(),
        command_topic: None,
        operator_name: name.into(),
        confidence: None,
        imperfection: ImperfectionArgs {
            mean_action: true,
            noise_std: 0.0,
            mistake_prob: 0.0,
            mistake_steps: 10,
            mistake_kind: MistakeKind::Random,
        },
        demos: 1,
        min_pairs: None,
        max_steps: None,
        seed: 0,
        stale_timeout: 5.0,
        discovery_timeout: 15.0,
        wait_for_recorder: false,
        dds: dds(domain),
    }
}

fn step_records(bag: &Path) -> Vec<StepRecord> {
    let messages = Bag::open(bag).unwrap().read_messages(ReadMode::Strict, &mut Vec::new()).unwrap();
    messages
        .iter()
        .filter(|m| *m.type_name == *StepRecord::type_name())
        .map(|m| cdr::decode::<StepRecord>(&m.data).unwrap())
        .collect()
}

fn events(bag: &Path) -> Vec<EpisodeEvent> {
    let messages = Bag::open(bag).unwrap().read_messages(ReadMode::Strict, &mut Vec::new()).unwrap();
    messages
        .iter()
        .filter(|m| *m.type_name == *EpisodeEvent::type_name())
        .map(|m| cdr::decode::<EpisodeEvent>(&m.data).unwrap())
        .collect()
}

/// The latest status for which `until` holds.
/// A stand-in for the recorder the operators wait for: a participant of its own with a
/// recorder's two subscriptions. It takes every episode event as it comes, in a task of its own
/// (RustDDS 0.15.1 drops the samples a reader has not taken yet when their writer leaves).
/// Dropping it takes it off the domain.
struct StandInRecorder {
    events: futures::channel::mpsc::UnboundedReceiver<EpisodeEvent>,
    reader: tokio::task::AbortHandle,
    _records: ros2_client::Subscription<StepRecord>,
    _node: ros2_client::Node,
    _context: ros2_client::Context,
}

impl StandInRecorder {
    fn new(ns: &str, domain: u16) -> StandInRecorder {
        StandInRecorder::reading_records_with(ns, domain, &qos::reliable_stream(1000))
    }

    /// A stand-in whose reader of the step records asks for `records_qos`.
    fn reading_records_with(ns: &str, domain: u16, records_qos: &ros2_client::QosProfile) -> StandInRecorder {
        let context = DdsConfig::loopback(domain).context().unwrap();
        let mut node = wgail_ros::spinning_node(&context, &format!("{ns}_recorder"), "recorder").unwrap();
        let subscription = wgail_ros::subscription::<EpisodeEvent>(
            &mut node,
            &topics::under(ns, leaf::EPISODE_EVENTS),
            &qos::reliable_stream(100),
        )
        .unwrap();
        let records =
            wgail_ros::subscription::<StepRecord>(&mut node, &topics::under(ns, leaf::STEP_RECORD), records_qos)
                .unwrap();
        let (sender, events) = futures::channel::mpsc::unbounded();
        let reader = tokio::spawn(async move {
            while let Ok((sample, _)) = subscription.async_take().await {
                if sender.unbounded_send(sample).is_err() {
                    break;
                }
            }
        });
        StandInRecorder { events, reader: reader.abort_handle(), _records: records, _node: node, _context: context }
    }
}

impl Drop for StandInRecorder {
    fn drop(&mut self) {
        self.reader.abort();
    }
}

/// Keeping up: a step is late only where a stall of the machine delayed an answer by a whole
/// period, so a quarter of the steps leaves room for a loaded machine (BENCHMARKS.md, the
/// operator's keep-up table), while an operator that does not keep up is late nearly every step.
fn kept_up(demo: &DemoSummary) -> bool {
    demo.late_steps * 4 <= demo.steps
}

async fn status_where(status: &ros2_client::Subscription<SimStatus>, until: impl Fn(&SimStatus) -> bool) -> SimStatus {
    let mut stream = Box::pin(status.async_stream());
    loop {
        let (s, _) = tokio::time::timeout(LIMIT, stream.next()).await.expect("no sim status").unwrap().unwrap();
        if until(&s) {
            return s;
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn recorded_demonstrations_follow_the_skill_and_the_imperfection_model() {
    let domain = 100;
    let ns = "/op_test";
    let task = Task::HalfCheetah;
    let dir = tempfile::tempdir().unwrap();
    let checkpoint = untrained_checkpoint(task, 3, dir.path());
    let skill = Skill::load(&checkpoint).unwrap();
    let bag = dir.path().join("bag");

    let (stop_sim, sim_stopped) = wgail_ros::shutdown_trigger();
    // 5x real time: a 10 ms budget per answer, which a loaded 2-core machine mostly holds (at
    // 10x, stalls while other tests ran made a step limit overrun; the bench `keep_up` measures
    // faster factors).
    let sim_task = tokio::spawn(wgail_sim_node::run(sim_args(task, ns, domain, 5.0), sim_stopped));
    let recorder = RecorderArgs {
        output: bag.clone(),
        namespace: ns.into(),
        topics: vec![],
        max_bag_size: None,
        max_bag_duration: None,
        flush_interval: 0.2,
        discovery_timeout: 5.0,
        queue_capacity: 100_000,
        dds: dds(domain),
    };
    let (stop_recorder, recorder_stopped) = wgail_ros::shutdown_trigger();
    let recorder_task = tokio::spawn(wgail_recorder_node::run(recorder, recorder_stopped));

    let context = DdsConfig::loopback(domain).context().unwrap();
    let mut node = wgail_ros::spinning_node(&context, "/op_test_client", "client").unwrap();
    let status =
        wgail_ros::subscription::<SimStatus>(&mut node, &topics::under(ns, leaf::STATUS), &qos::reliable_stream(10))
            .unwrap();
    let bad_observations = wgail_ros::publisher::<Observation>(
        &mut node,
        &topics::under(ns, leaf::OBSERVATION),
        &qos::reliable_stream(10),
    )
    .unwrap();

    // The sim's first, unnamed episode runs 1000 steps of the zero action, then waits: every
    // one of them is a timeout, and after it the counts show only what the operator caused.
    let idle = status_where(&status, |s| s.steps >= 1000).await;
    assert_eq!((idle.steps, idle.command_timeouts), (1000, 1000), "{idle:?}");

    // A perfect operator: two whole episodes, while bad observations come in beside the sim's.
    let mut exact = operator_args(&checkpoint, ns, domain, "exact");
    (exact.demos, exact.seed, exact.confidence, exact.wait_for_recorder) = (2, 7, Some(0.8), true);
    let operator = tokio::spawn(wgail_operator_node::run(exact, std::future::pending()));
    let mut sent_bad = 0;
    while !operator.is_finished() {
        let values = if sent_bad % 2 == 0 { vec![0.0; 3] } else { vec![f64::NAN; 17] };
        let _ = bad_observations.async_publish(Observation { values, ..Default::default() }).await;
        sent_bad += 1;
        tokio::time::sleep(Duration::from_millis(25)).await;
    }
    let exact: OperatorSummary = operator.await.unwrap().unwrap();
    println!("{exact}");
    assert_eq!(exact.demos.len(), 2);
    for demo in &exact.demos {
        assert_eq!((demo.outcome.clone(), demo.steps), (Some(DemoOutcome::Truncated), 1000), "{demo:?}");
        assert_eq!(
            demo.commands + demo.superseded_observations,
            1000,
            "every step is answered or superseded: {demo:?}"
        );
        assert_eq!((demo.overrun_steps, demo.mistake_steps), (0, 0), "{demo:?}");
        assert!(kept_up(demo), "the operator fell behind: {demo:?}");
    }
    assert_eq!(exact.demos.iter().map(|d| d.seed).collect::<Vec<_>>(), [7, 8]);
    assert!(
        exact.bad_observations > 0 && exact.bad_observations <= sent_bad,
        "{} of {sent_bad} bad observations counted",
        exact.bad_observations
    );

    // The sim's counters over the operator's 2,000 steps: nothing rejected, nothing clipped; its
    // timeouts are checked against the bag below.
    let after = status_where(&status, |s| s.steps >= 3000).await;
    assert_eq!(after.steps, 3000, "{after:?}");
    let timeouts = after.command_timeouts - idle.command_timeouts;
    assert_eq!((after.commands_rejected, after.commands_clipped, after.requests_rejected), (0, 0, 0), "{after:?}");

    // An imperfect operator, cut at 150 steps: the sim must stop there (it is reset at once).
    let model =
        Imperfection { noise_std: 0.1, mistake_prob: 0.05, mistake_steps: 5, mistake_kind: MistakeKind::Either };
    let mut shaky = operator_args(&checkpoint, ns, domain, "shaky");
    (shaky.seed, shaky.confidence, shaky.max_steps) = (11, Some(0.3), Some(150));
    (
        shaky.imperfection.noise_std,
        shaky.imperfection.mistake_prob,
        shaky.imperfection.mistake_steps,
        shaky.imperfection.mistake_kind,
    ) = (model.noise_std, model.mistake_prob, model.mistake_steps, model.mistake_kind);
    let shaky = wgail_operator_node::run(shaky, std::future::pending()).await.unwrap();
    println!("{shaky}");
    let cut = &shaky.demos[0];
    assert_eq!((cut.outcome.clone(), cut.steps, cut.overrun_steps), (Some(DemoOutcome::StepLimit), 150, 0), "{cut:?}");
    assert!(kept_up(cut), "the operator fell behind: {cut:?}");
    assert!(cut.mistake_steps > 0, "seed 11 makes mistakes: {cut:?}");

    tokio::time::sleep(Duration::from_millis(500)).await;
    let _ = stop_recorder.send(());
    let recording = recorder_task.await.unwrap().unwrap();
    assert_eq!(recording.dropped, 0);
    let _ = stop_sim.send(());
    sim_task.await.unwrap().unwrap();

    // The bag holds the three demonstrations, named, with their confidence and every step.
    let dataset = Dataset::read(std::slice::from_ref(&bag), ReadMode::Strict).unwrap();
    let summaries = exact.demos.iter().map(|d| ("exact", Some(0.8), d)).chain([("shaky", Some(0.3), cut)]);
    let mut expected_ids = Vec::new();
    for (operator, confidence, summary) in summaries {
        let demo =
            dataset.demonstrations.iter().find(|d| d.demo_id == summary.demo_id).expect("a demonstration is missing");
        assert_eq!((demo.operator_name.as_str(), demo.confidence, demo.aborted), (operator, confidence, false));
        assert_eq!(
            demo.steps,
            (0..summary.steps).collect::<Vec<_>>(),
            "{} lacks steps or has extra ones",
            demo.demo_id
        );
        assert!(
            demo.demo_id.starts_with(&format!("{operator}-")) && demo.demo_id.len() == operator.len() + 9,
            "{}",
            demo.demo_id
        );
        expected_ids.push(demo.demo_id.clone());
    }
    assert_eq!(dataset.demonstrations.len(), 3);
    let starts: Vec<(String, String)> =
        events(&bag).into_iter().filter(|e| e.kind == EpisodeEvent::START).map(|e| (e.demo_id, e.note)).collect();
    let seeds = [7, 8, 11];
    assert_eq!(
        starts,
        expected_ids.iter().zip(seeds).map(|(id, seed)| (id.clone(), format!("seed {seed}"))).collect::<Vec<_>>()
    );

    // The perfect operator commanded the skill's mean action for each recorded observation
    // (exactly, as the f64 values cross DDS bit for bit), and the episodes start from their seeds.
    let records = step_records(&bag);
    for ((id, seed), summary) in expected_ids.iter().zip(seeds).zip(&exact.demos) {
        let mine: Vec<&StepRecord> = records.iter().filter(|r| &r.demo_id == id).collect();
        let mut env = Env::new(task).unwrap();
        env.reset(Some(seed));
        let mut first = vec![0.0; 17];
        env.observe(&mut first).unwrap();
        assert_eq!(mine[0].observation, first, "{id} did not start from seed {seed}");
        let answers: Vec<Vec<f64>> = mine.iter().map(|r| skill.intended_action(&r.observation)).collect();
        assert_eq!(mine[0].action_commanded, answers[0], "{id}: step 0 waits for the answer to its observation");
        let late = late_steps(&mine, &answers);
        assert_eq!(
            late.len() as u64,
            summary.late_steps,
            "{id}: the bag's late steps {late:?}, the operator's summary {summary:?}"
        );
        assert!(mine.iter().all(|r| r.action_applied == r.action_commanded), "in bounds, so applied unclipped");
        let moves = answers.windows(2).filter(|w| w[0] != w[1]).count();
        assert!(moves > 990, "the skill's answers should change with the observation: {moves} of 999 did");
    }
    // A timeout is a step the sim took with its zero action, holding no fresh command: step 0
    // when its answer did not come within the command timeout, and any step after a stall longer
    // than the timeout. The skill never answers exactly zero.
    let zero_steps = records
        .iter()
        .filter(|r| expected_ids[..2].contains(&r.demo_id) && r.action_commanded.iter().all(|&a| a == 0.0))
        .count();
    assert_eq!(
        timeouts, zero_steps as u64,
        "the sim's timeouts while the operator drove, against the bag's zero-action steps"
    );
    // The imperfect one is the model replayed from its seed over the recorded observations.
    let spec = Env::new(task).unwrap().spec().clone();
    let mut hand = ImperfectOperator::new(model, &spec.action_low, &spec.action_high, 11).unwrap();
    let mine: Vec<&StepRecord> = records.iter().filter(|r| r.demo_id == expected_ids[2]).collect();
    let answers: Vec<Vec<f64>> = mine.iter().map(|r| hand.act(&skill.intended_action(&r.observation)).values).collect();
    let late = late_steps(&mine, &answers);
    assert_eq!(late.len() as u64, cut.late_steps, "the bag's late steps {late:?}, the operator's summary {cut:?}");
    let departures = mine.iter().zip(&answers).filter(|(r, a)| skill.intended_action(&r.observation) != **a).count();
    assert!(departures > 140, "noise changes nearly every action: {departures} of 150 did");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_checkpoint_for_another_task_is_refused_before_anything_is_sent() {
    let domain = 101;
    let ns = "/op_wrong";
    let dir = tempfile::tempdir().unwrap();
    let cheetah = untrained_checkpoint(Task::HalfCheetah, 1, dir.path());
    let (stop_sim, sim_stopped) = wgail_ros::shutdown_trigger();
    let sim_task = tokio::spawn(wgail_sim_node::run(sim_args(Task::InvertedPendulum, ns, domain, 20.0), sim_stopped));
    let context = DdsConfig::loopback(domain).context().unwrap();
    let mut node = wgail_ros::spinning_node(&context, "/op_wrong_client", "client").unwrap();
    let status =
        wgail_ros::subscription::<SimStatus>(&mut node, &topics::under(ns, leaf::STATUS), &qos::reliable_stream(10))
            .unwrap();

    let err = wgail_operator_node::run(operator_args(&cheetah, ns, domain, "wrong"), std::future::pending())
        .await
        .unwrap_err();
    let message = format!("{err:#}");
    assert!(
        message.ends_with("holds a policy for HalfCheetah-v5, but the sim on /op_wrong serves InvertedPendulum-v5"),
        "{message}"
    );
    let later = status_where(&status, |s| s.steps > 0).await;
    assert_eq!((later.commands_received, later.requests_rejected, later.episodes), (0, 0, 1), "{later:?}");
    drop(stop_sim);
    sim_task.await.unwrap().unwrap();
}

/// A demonstration stops early with ABORT and a note: when the operator is shut down, and when
/// observations stop coming because the sim went away.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_shutdown_or_a_silent_sim_aborts_the_demonstration_with_a_note() {
    let domain = 102;
    let ns = "/op_abort";
    let dir = tempfile::tempdir().unwrap();
    let checkpoint = untrained_checkpoint(Task::HalfCheetah, 2, dir.path());
    let (stop_sim, sim_stopped) = wgail_ros::shutdown_trigger();
    let sim_task = tokio::spawn(wgail_sim_node::run(sim_args(Task::HalfCheetah, ns, domain, 20.0), sim_stopped));
    // Read on all along: the first operator leaves before the test reads its events.
    let mut recorder = StandInRecorder::new(ns, domain);

    // Shut down after 50 steps, through the shutdown future.
    let (stop_operator, operator_stopped) = wgail_ros::shutdown_trigger();
    let mut stop_operator = Some(stop_operator);
    let mut args = operator_args(&checkpoint, ns, domain, "quitter");
    (args.demos, args.wait_for_recorder) = (3, true);
    let summary = wgail_operator_node::run_with_progress(args, operator_stopped, &mut |progress| {
        if let Progress::Acted { step: 50.., .. } = progress {
            if let Some(stop) = stop_operator.take() {
                let _ = stop.send(());
            }
        }
    })
    .await
    .unwrap();
    assert_eq!(summary.demos.len(), 1, "no demonstration starts after the shutdown");
    assert_eq!(summary.demos[0].outcome, Some(DemoOutcome::Aborted("the operator was shut down".into())));
    assert!((50..1000).contains(&summary.demos[0].steps), "{:?}", summary.demos[0]);

    // Observations stop: the sim is stopped mid-demonstration.
    let mut args = operator_args(&checkpoint, ns, domain, "stranded");
    (args.stale_timeout, args.wait_for_recorder) = (1.0, true);
    let operator = tokio::spawn(wgail_operator_node::run(args, std::future::pending()));
    let mut kinds = Vec::new();
    let stranded_abort = loop {
        let event = tokio::time::timeout(LIMIT, recorder.events.next()).await.expect("no episode events").unwrap();
        kinds.push((event.operator_name.clone(), event.kind));
        if event.operator_name == "stranded" && event.kind == EpisodeEvent::START {
            tokio::time::sleep(Duration::from_millis(300)).await;
            let _ = stop_sim.send(());
            sim_task.await.unwrap().unwrap();
            break tokio::time::timeout(LIMIT, recorder.events.next()).await.expect("no abort").unwrap();
        }
    };
    assert_eq!(
        kinds,
        [
            ("quitter".to_owned(), EpisodeEvent::START),
            ("quitter".to_owned(), EpisodeEvent::ABORT),
            ("stranded".to_owned(), EpisodeEvent::START)
        ]
    );
    assert_eq!((stranded_abort.kind, stranded_abort.note.as_str()), (EpisodeEvent::ABORT, "no observation for 1 s"));
    let stranded = operator.await.unwrap().unwrap();
    assert_eq!(stranded.demos[0].outcome, Some(DemoOutcome::Aborted("no observation for 1 s".into())));
    assert!(stranded.demos[0].steps > 0);
}

/// An operator that waited for a recorder stops, and says why, once no recorder listens any
/// more: demonstrations given after that would go unrecorded.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_operator_stops_when_the_recorder_it_waited_for_goes_away() {
    let domain = 103;
    let ns = "/op_orphan";
    let dir = tempfile::tempdir().unwrap();
    let checkpoint = untrained_checkpoint(Task::HalfCheetah, 3, dir.path());
    let (stop_sim, sim_stopped) = wgail_ros::shutdown_trigger();
    let sim_task = tokio::spawn(wgail_sim_node::run(sim_args(Task::HalfCheetah, ns, domain, 20.0), sim_stopped));

    let mut recorder = StandInRecorder::new(ns, domain);

    let mut args = operator_args(&checkpoint, ns, domain, "orphan");
    (args.demos, args.wait_for_recorder) = (20, true);
    let operator = tokio::spawn(wgail_operator_node::run(args, std::future::pending()));
    let first = tokio::time::timeout(LIMIT, recorder.events.next()).await.expect("no episode event").unwrap();
    assert_eq!((first.operator_name.as_str(), first.kind), ("orphan", EpisodeEvent::START));
    tokio::time::sleep(Duration::from_millis(300)).await;
    drop(recorder);

    let err = tokio::time::timeout(LIMIT, operator)
        .await
        .expect("the operator went on without its recorder")
        .unwrap()
        .unwrap_err()
        .to_string();
    assert!(err.contains("the recorder went away: nothing subscribes to /op_orphan/episode_events"), "{err}");
    assert!(err.contains("demonstration ") && err.contains(" of 20"), "{err}");
    let _ = stop_sim.send(());
    sim_task.await.unwrap().unwrap();
}

/// Steps reach only the readers the sim has matched when they are written, and the sim may match
/// a recorder after the operator found it (seconds later over SROS2). An operator that waits for
/// a recorder starts once the sim's status counts every reader of the step records it knows of.
/// Here the sim never can (a transient-local reader of its volatile step records), so no
/// demonstration starts, and the error says why.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_operator_starts_only_once_the_sim_has_matched_the_recorder() {
    let domain = 106;
    let ns = "/op_unmatched";
    let dir = tempfile::tempdir().unwrap();
    let checkpoint = untrained_checkpoint(Task::HalfCheetah, 4, dir.path());
    let (stop_sim, sim_stopped) = wgail_ros::shutdown_trigger();
    let sim_task = tokio::spawn(wgail_sim_node::run(sim_args(Task::HalfCheetah, ns, domain, 20.0), sim_stopped));
    let mut recorder = StandInRecorder::reading_records_with(ns, domain, &qos::latched());

    let mut args = operator_args(&checkpoint, ns, domain, "unheard");
    (args.wait_for_recorder, args.discovery_timeout) = (true, 10.0);
    let err = tokio::time::timeout(LIMIT, wgail_operator_node::run(args, std::future::pending()))
        .await
        .expect("the operator neither started nor gave up")
        .unwrap_err()
        .to_string();
    assert!(err.contains("the sim has not matched the readers of /op_unmatched/step_record within "), "{err}");
    assert!(err.contains("2 known here") && err.contains("on /op_unmatched/status the sim counted "), "{err}");
    assert!(recorder.events.try_recv().is_err(), "no episode event went out");

    let node_context = DdsConfig::loopback(domain).context().unwrap();
    let mut node = wgail_ros::spinning_node(&node_context, "/op_unmatched_check", "check").unwrap();
    let status =
        wgail_ros::subscription::<SimStatus>(&mut node, &topics::under(ns, leaf::STATUS), &qos::reliable_stream(10))
            .unwrap();
    let status = status_where(&status, |_| true).await;
    assert_eq!((status.episodes, status.commands_received), (1, 0), "the sim was not driven: {status:?}");
    let _ = stop_sim.send(());
    sim_task.await.unwrap().unwrap();
}
