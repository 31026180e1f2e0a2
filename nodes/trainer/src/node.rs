//! The ROS 2 adapter: runs a [`Trainer`] on a worker thread and publishes its weights on
//! `/wgail/demo_weights` (after each re-estimation and every `publish_period_s`) and its
//! progress on `/wgail/trainer_status`. SIGINT or SIGTERM stops training after the current
//! iteration, with a checkpoint and all outputs written; during T-REX's or D-REX's reward
//! learning, before its next step, keeping the nets it has finished.

use std::future::Future;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context as _, Result};
use wgail_experiment::demos::{self, BagDemonstrations};
use wgail_experiment::layout::WeightsUpdate;
use wgail_experiment::run::{Event, Trainer};
use wgail_experiment::summary::Summary;
use wgail_msgs::{builtin_interfaces::Time, std_msgs::Header, DemoWeights, TrainerStatus};
use wgail_rl::vector_env::VectorEnv;
use wgail_ros::{qos, topics};

use crate::args::TrainerArgs;
use crate::lockstep::LockstepEnv;
use crate::streaming::StreamingEnv;

enum Message {
    Progress(TrainerStatus),
    Weights(WeightsUpdate),
}

pub fn demo_weights_message(update: &WeightsUpdate) -> DemoWeights {
    DemoWeights {
        header: Header { stamp: Time::now(), frame_id: String::new() },
        iteration: update.iteration,
        env_steps: update.env_steps,
        beta: update.beta,
        demos: update.demos.clone(),
    }
}

/// Trains until the budget or `shutdown`, publishing as it goes; returns the run's summary.
/// `on_progress` sees every iteration (the CLI draws its progress bar with it).
pub async fn run(
    args: TrainerArgs,
    shutdown: impl Future<Output = ()>,
    on_progress: impl FnMut(&TrainerStatus) + Send + 'static,
) -> Result<(Summary, PathBuf)> {
    let dds = args.dds.config()?;
    let context = dds.context()?;
    let watch = wgail_ros::ParticipantWatch::new(&context);
    let shutdown = watch.or_stopped(shutdown);
    // Made before the long set-up (bags, reward learning): a participant that stops meanwhile
    // would deadlock RustDDS when asked for a new writer.
    let mut node = wgail_ros::spinning_node(&context, "/wgail", "trainer")?;
    let weights_publisher = wgail_ros::publisher::<DemoWeights>(&mut node, topics::DEMO_WEIGHTS, &qos::demo_weights())?;
    let status_publisher =
        wgail_ros::publisher::<TrainerStatus>(&mut node, topics::TRAINER_STATUS, &qos::reliable_stream(10))?;
    let checkpoint = args.resume.as_deref().map(wgail_rl::train::resolve_checkpoint).transpose()?;
    enum Start {
        Resume(PathBuf),
        New(PathBuf, Box<BagDemonstrations>),
    }
    // A new run reads its bags here, once: the task they were recorded on chooses the env.
    let (mut config, start) = match checkpoint {
        Some(checkpoint) => (wgail_experiment::layout::saved_config(&checkpoint)?, Start::Resume(checkpoint)),
        None => {
            let out = args.out.clone().context("--out names the run directory (or --resume an old one)")?;
            let mut config = args.trainer_config()?;
            let bags = args.bags.clone();
            let data = tokio::task::spawn_blocking(move || demos::load(&bags))
                .await
                .context("reading the bags panicked")??;
            let (task, note) = demos::task_for_bags(config.ppo.task, args.names_task()?, &data.tasks)?;
            if let Some(note) = note {
                tracing::info!("{note}");
            }
            config.ppo.task = task;
            (config, Start::New(out, Box::new(data)))
        }
    };
    let discovery = Duration::from_secs_f64(args.discovery_timeout);
    let mut streaming_counters = None;
    let env: Option<Box<dyn VectorEnv>> = if args.sims.is_empty() {
        None
    } else if args.streaming {
        let env = StreamingEnv::connect(&dds, &args.sims, config.ppo.task, discovery).await?;
        streaming_counters = Some(env.counters.clone());
        Some(Box::new(env))
    } else {
        let env = LockstepEnv::connect(&dds.context()?, &args.sims, config.ppo.task, discovery).await?;
        Some(Box::new(env.with_reply_timeout(Duration::from_secs_f64(args.reply_timeout))))
    };
    if let Some(env) = &env {
        config.ppo.num_envs = env.num_envs();
    }
    // Off the runtime's threads: a lockstep env blocks on its service calls, from the first reset.
    let bags = args.bags.clone();
    let stop = Arc::new(AtomicBool::new(false));
    let setup_stop = stop.clone();
    let setup = tokio::task::spawn_blocking(move || match start {
        Start::Resume(checkpoint) => Trainer::resume(&checkpoint, &bags, args.steps, env),
        Start::New(out, data) => Trainer::on_demonstrations_until(config, *data, &out, env, &setup_stop),
    });
    tokio::pin!(setup);
    tokio::pin!(shutdown);
    let mut shutting_down = false;
    // A stop asked for during the set-up ends T-REX's and D-REX's reward learning early.
    let trainer = loop {
        tokio::select! {
            result = &mut setup => break result.context("the trainer's set-up panicked")??,
            _ = &mut shutdown, if !shutting_down => {
                tracing::info!("stopping; a reward being learned keeps the nets it has finished");
                stop.store(true, Ordering::SeqCst);
                shutting_down = true;
            }
        }
    };
    let run_dir = trainer.run_dir.clone();
    let publish_period = Duration::from_secs_f64(trainer.config.publish_period_s.max(0.1));

    let (sender, mut receiver) = tokio::sync::mpsc::unbounded_channel();
    let worker_stop = stop.clone();
    let mut on_progress = on_progress;
    let worker = tokio::task::spawn_blocking(move || {
        tch::set_num_threads(1);
        let mut trainer = trainer;
        trainer.run(worker_stop, |event| {
            // A closed channel means the node is going down; training still finishes cleanly.
            let _ = match event {
                Event::Progress(p) => {
                    on_progress(p);
                    sender.send(Message::Progress(p.clone()))
                }
                Event::Weights(w) => sender.send(Message::Weights(w.clone())),
            };
        })
    });
    tokio::pin!(worker);

    let mut latest: Option<DemoWeights> = None;
    let mut period = tokio::time::interval(publish_period);
    let summary = loop {
        tokio::select! {
            result = &mut worker => break result.context("the training thread panicked")??,
            _ = &mut shutdown, if !shutting_down => {
                tracing::info!("stopping after the current iteration; a checkpoint follows");
                stop.store(true, Ordering::SeqCst);
                shutting_down = true;
            }
            Some(message) = receiver.recv() => match message {
                Message::Weights(update) => {
                    let message = demo_weights_message(&update);
                    publish(&weights_publisher, message.clone()).await;
                    latest = Some(message);
                }
                Message::Progress(status) => {
                    publish(&status_publisher, TrainerStatus { header: Header { stamp: Time::now(), frame_id: String::new() }, ..status }).await
                }
            },
            _ = period.tick() => if let Some(message) = &latest {
                publish(&weights_publisher, DemoWeights { header: Header { stamp: Time::now(), frame_id: String::new() }, ..message.clone() }).await;
            },
        }
    };
    // What the worker sent last (the final weights) goes out before the node closes.
    while let Ok(message) = receiver.try_recv() {
        if let Message::Weights(update) = message {
            publish(&weights_publisher, demo_weights_message(&update)).await;
        }
    }
    if let Some(counters) = streaming_counters {
        let load = |c: &std::sync::atomic::AtomicU64| c.load(Ordering::Relaxed);
        tracing::info!(
            "streaming rollouts: {} steps, {} of them late, {} episodes cut to resync",
            load(&counters.steps),
            load(&counters.late),
            load(&counters.resyncs)
        );
    }
    watch.check().with_context(|| {
        format!("training stopped with a checkpoint; go on with `wgail train --resume {}`", run_dir.display())
    })?;
    Ok((summary, run_dir))
}

async fn publish<T: wgail_msgs::RosMessage + Clone>(publisher: &ros2_client::Publisher<T>, message: T) {
    if let Err(e) = publisher.async_publish(message).await {
        tracing::warn!("publishing failed: {e:?}");
    }
}
