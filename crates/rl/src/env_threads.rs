//! Whether the in-process env steps its copies on its threads or in the training thread, picked
//! from the steps' own times. A second thread helps on an idle machine and slows a busy one
//! (another run beside this one on the same cores), or one where handing work to a thread is
//! dear. The results do not depend on the choice, only the speed.

use std::time::Instant;

use wgail_envs::{EnvSpec, VecEnv, VecEnvSnapshot, VecStep};

use crate::vector_env::{StepError, VectorEnv};

/// The first probe starts after this many vector steps, past the first steps' warm-up.
const FIRST_PROBE: u64 = 16;
/// A probe starts every this many vector steps after the first, so that the choice follows the
/// machine's load (32 rollouts of the trainer's 256 steps per copy).
pub const STEPS_PER_PROBE: u64 = 8192;
/// A probe's vector steps, in blocks that alternate between the modes so that a change of load
/// during the probe weighs on both. Each mode's median step time decides.
const PROBE_STEPS: u64 = 256;
const BLOCK: u64 = 8;

#[derive(Debug, Clone)]
pub struct ThreadChoice {
    steps: u64,
    /// The current probe's step times in seconds, serial then parallel.
    samples: [Vec<f64>; 2],
    parallel: bool,
}

impl Default for ThreadChoice {
    fn default() -> Self {
        ThreadChoice { steps: 0, samples: [vec![], vec![]], parallel: true }
    }
}

/// Whether probe step `k` goes on the env's threads.
fn parallel_in_probe(k: u64) -> bool {
    (k / BLOCK).is_multiple_of(2)
}

fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

impl ThreadChoice {
    /// Where the next step stands in a probe: `None` outside one.
    fn probe_slot(&self) -> Option<u64> {
        let k = self.steps.checked_sub(FIRST_PROBE)? % STEPS_PER_PROBE;
        (k < PROBE_STEPS).then_some(k)
    }

    /// Whether the next step goes on the env's threads.
    pub fn next_parallel(&self) -> bool {
        self.probe_slot().map_or(self.parallel, parallel_in_probe)
    }

    /// The mode chosen at the last probe's end (parallel before the first).
    pub fn parallel(&self) -> bool {
        self.parallel
    }

    /// Takes the time of the step just taken, in the mode [`Self::next_parallel`] gave. At a
    /// probe's end, returns its median step times, serial then parallel.
    pub fn record(&mut self, seconds: f64) -> Option<[f64; 2]> {
        let mut probed = None;
        if let Some(k) = self.probe_slot() {
            self.samples[usize::from(parallel_in_probe(k))].push(seconds);
            if k == PROBE_STEPS - 1 {
                let medians = self.samples.each_mut().map(|s| median(s));
                self.parallel = medians[1] <= medians[0];
                self.samples = [vec![], vec![]];
                probed = Some(medians);
            }
        }
        self.steps += 1;
        probed
    }
}

/// The in-process env, stepping on its threads or in the caller's as [`ThreadChoice`] picks.
pub struct ChoosingEnv {
    env: VecEnv,
    choice: ThreadChoice,
}

impl ChoosingEnv {
    pub fn new(env: VecEnv) -> Self {
        ChoosingEnv { env, choice: ThreadChoice::default() }
    }
}

impl VectorEnv for ChoosingEnv {
    fn spec(&self) -> &EnvSpec {
        self.env.spec()
    }

    fn num_envs(&self) -> usize {
        self.env.num_envs()
    }

    fn reset(&mut self, seed: Option<u64>) -> Result<&[f64], StepError> {
        Ok(self.env.reset(seed))
    }

    fn observations(&self) -> &[f64] {
        self.env.observations()
    }

    fn step(&mut self, actions: &[f64]) -> Result<&VecStep, StepError> {
        self.env.set_parallel(self.choice.next_parallel());
        let started = Instant::now();
        self.env.step(actions)?;
        if let Some([serial, parallel]) = self.choice.record(started.elapsed().as_secs_f64()) {
            log::debug!(
                "a vector step took {:.0} µs in the training thread and {:.0} µs on {} threads (medians); stepping {}",
                serial * 1e6,
                parallel * 1e6,
                self.env.threads(),
                if self.choice.parallel() { "on the threads" } else { "in the training thread" }
            );
        }
        Ok(self.env.last_step())
    }

    fn snapshot(&self) -> Option<VecEnvSnapshot> {
        Some(self.env.snapshot())
    }

    fn restore(&mut self, snapshot: &VecEnvSnapshot) -> Result<(), StepError> {
        Ok(self.env.restore(snapshot)?)
    }

    fn chosen_threads(&self) -> Option<usize> {
        Some(if self.choice.parallel() { self.env.threads() } else { 1 })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Takes `steps` steps whose time is `parallel_s` or `serial_s`; returns the modes used.
    fn modes(steps: u64, parallel_s: impl Fn(u64) -> f64, serial_s: impl Fn(u64) -> f64) -> Vec<bool> {
        let mut choice = ThreadChoice::default();
        (0..steps)
            .map(|i| {
                let parallel = choice.next_parallel();
                choice.record(if parallel { parallel_s(i) } else { serial_s(i) });
                parallel
            })
            .collect()
    }

    const AFTER_FIRST: std::ops::Range<usize> =
        (FIRST_PROBE + PROBE_STEPS) as usize..(FIRST_PROBE + STEPS_PER_PROBE) as usize;

    #[test]
    fn the_faster_mode_is_kept_between_probes() {
        let slower_parallel = modes(9000, |_| 2.0, |_| 1.0);
        // Parallel until the probe, which alternates in blocks; then serial until the next probe.
        assert!(slower_parallel[..FIRST_PROBE as usize].iter().all(|&p| p));
        let probe = &slower_parallel[FIRST_PROBE as usize..(FIRST_PROBE + 2 * BLOCK) as usize];
        assert_eq!(probe, [[true; BLOCK as usize], [false; BLOCK as usize]].concat());
        assert!(slower_parallel[AFTER_FIRST].iter().all(|&p| !p));
        let faster_parallel = modes(9000, |_| 1.0, |_| 2.0);
        assert!(faster_parallel[AFTER_FIRST].iter().all(|&p| p));
    }

    #[test]
    fn disturbed_steps_do_not_turn_the_choice() {
        // Parallel is faster, but a third of its probe steps were slowed by something else.
        let modes = modes(1000, |i| if i % 3 == 0 { 9.0 } else { 1.0 }, |_| 2.0);
        assert!(modes[AFTER_FIRST.start..].iter().all(|&p| p));
    }

    #[test]
    fn a_change_of_load_is_followed_at_the_next_probe() {
        // Parallel is faster for the first 1,000 steps, slower after (another run has started).
        let modes = modes(20_000, |i| if i < 1000 { 1.0 } else { 3.0 }, |_| 2.0);
        assert!(modes[AFTER_FIRST].iter().all(|&p| p));
        let second = (FIRST_PROBE + STEPS_PER_PROBE + PROBE_STEPS) as usize;
        assert!(modes[second..(FIRST_PROBE + 2 * STEPS_PER_PROBE) as usize].iter().all(|&p| !p));
    }
}
