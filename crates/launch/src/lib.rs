//! Bring-up of a set of node processes from one launch description file, in ROS 2
//! params-YAML style: start order, clean SIGINT shutdown, and a dead node reported with its
//! exit status. Pure std: no ROS, no async runtime.
//!
//! # The launch file
//!
//! ```yaml
//! # Which nodes run, with which parameters. Each top-level key is a node's name.
//! /**:                         # parameters every node gets (a node's own win)
//!   ros__parameters:
//!     domain: 42
//!     loopback: true
//! sim:
//!   executable: wgail-sim
//!   ros__parameters:
//!     namespace: /sim0
//!     task: HalfCheetah-v5
//!     real_time_factor: 20.0
//!   stop_after: [policy]
//! recorder:
//!   executable: wgail-recorder
//!   ros__parameters:
//!     output: ${run_dir}/bag
//!     namespace: [/sim0, /sim1]
//!   stop_after: [operator]
//! operator:
//!   executable: wgail-operator
//!   ros__parameters:
//!     checkpoint: ${config_dir}/../experts/HalfCheetah-v5/ckpt3
//!     demos: 3
//!     mean_action: false
//! trainer:
//!   executable: wgail-trainer
//!   start_after: [recorder]
//!   ros__parameters:
//!     bag: ${run_dir}/bag
//!     out: ${run_dir}/train
//!     set: {schedule.warmup_steps: 40960, ppo.num_envs: 8}
//! policy:
//!   executable: wgail-policy
//!   arguments: []
//!   start_after: [trainer]
//!   ros__parameters:
//!     checkpoint: ${run_dir}/train
//! ```
//!
//! - Each top-level key is a node name, `[A-Za-z0-9_]+`. The file order matters: shutdown
//!   stops nodes in reverse file order, so declare consumers after what they consume.
//! - The special key `/**` holds only `ros__parameters` and `env`, merged under every node's
//!   own; a node's own parameter (or variable) of the same key replaces it whole.
//! - Per node: `executable` (required; a program name, looked up in the caller's search
//!   directories then PATH, or a path if it has a '/'), `arguments` (optional list of strings
//!   put first, e.g. a subcommand), `ros__parameters` (optional map), `env` (optional map of
//!   environment variables for its process, e.g. `ROS_SECURITY_KEYSTORE`), `start_after` (optional
//!   node names: start once all of them have exited with status 0), `stop_after` (optional
//!   node names: send this node SIGINT once all of them have exited, with any status). Any
//!   other key is an error; so are unknown names, a node naming itself, and start_after cycles.
//!   `ros_node: false` marks a plain program (a report, a script) that `/**` does not reach.
//! - Parameters become options after `arguments`, in written order, the `/**` ones not
//!   overridden first. `real_time_factor` becomes `--real-time-factor`. A string or number
//!   gives `--key VALUE` (a float is written in its shortest form that stays a float:
//!   `20.0` → `20.0`, `2.5e-4` → `0.00025`); `true` a bare `--key`; `false` nothing; a list
//!   the option once per item (`--namespace /sim0 --namespace /sim1`); a map of scalars the
//!   option once per entry as `k=v` (`--set schedule.warmup_steps=40960`). Null, and lists or
//!   maps nested inside those, are errors.
//! - Every string (executable, arguments, parameter values, list items, map values) may use
//!   `${run_dir}` (given by the caller) and `${config_dir}` (the launch file's directory,
//!   absolute); any other `${...}` is an error.
//! - Overrides `NODE.KEY=VALUE` (NODE may be `/**`) replace or add a parameter before
//!   translation; VALUE is YAML (`trainer.steps=4096`, `recorder.namespace=[/a, /b]`).
//!   `trainer.set.schedule.warmup_steps=2048` sets entry `schedule.warmup_steps` of map
//!   parameter `set`. `/**` overrides change the shared parameters (so a node's own still
//!   wins); node overrides apply after the merge, so they can set an entry of a shared map.
//!
//! # Running
//!
//! [`launch`] starts every node without `start_after` at once, in file order, each in its own
//! process group with stdin null and its output forwarded line by line (also split at '\r').
//! A node that exits nonzero, or by a signal the launcher did not send, has died: the launch
//! shuts down, sending SIGINT to the running nodes one at a time in reverse file order and
//! SIGKILL to any that outlast the grace period. The caller's first interrupt does the same;
//! a second kills everything at once.

mod description;
mod lines;
mod outcome;
mod resolve;
mod supervisor;
mod yaml;

pub use description::{Description, DescriptionError, Node, Problem, GLOBAL_NODE};
pub use outcome::{Exit, NodeOutcome, NodeState, Outcome};
pub use supervisor::{launch, LaunchError, Options};
