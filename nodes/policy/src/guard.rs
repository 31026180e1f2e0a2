//! What keeps a policy's commands safe, without ROS: every command within the env spec's
//! bounds, and no command at all while observations are stale.

use std::time::{Duration, Instant};

/// A change in the observations' freshness, to be reported once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Freshness {
    /// No observation for `for_` (past the timeout): commanding stops.
    WentStale { for_: Duration },
    /// An observation came again after `after` without one.
    Resumed { after: Duration },
}

#[derive(Debug, Clone)]
pub struct CommandGuard {
    low: Vec<f64>,
    high: Vec<f64>,
    stale_after: Duration,
    /// `None` until the first observation (or episode start): no staleness before then.
    last_observation: Option<Instant>,
    stale: bool,
    /// Commands with at least one value clipped to the bounds.
    pub clipped: u64,
    /// Times the observations went stale.
    pub stale_periods: u64,
}

impl CommandGuard {
    /// A guard for the bounds `low..=high`; staleness counts from the first observation.
    pub fn new(low: &[f64], high: &[f64], stale_after: Duration) -> CommandGuard {
        assert_eq!(low.len(), high.len(), "the bounds' lengths differ");
        CommandGuard {
            low: low.to_vec(),
            high: high.to_vec(),
            stale_after,
            last_observation: None,
            stale: false,
            clipped: 0,
            stale_periods: 0,
        }
    }

    /// The command for an action: each value clamped into its bounds.
    pub fn command(&mut self, action: &[f64]) -> Vec<f64> {
        let command: Vec<f64> =
            action.iter().zip(self.low.iter().zip(&self.high)).map(|(a, (lo, hi))| a.clamp(*lo, *hi)).collect();
        if command != action {
            self.clipped += 1;
        }
        command
    }

    /// An observation came at `now`.
    pub fn observed(&mut self, now: Instant) -> Option<Freshness> {
        let gap = self.last_observation.map_or(Duration::ZERO, |last| now.saturating_duration_since(last));
        self.last_observation = Some(now);
        std::mem::take(&mut self.stale).then_some(Freshness::Resumed { after: gap })
    }

    /// Whether the observations went stale by `now`; reported once per stale period.
    pub fn check(&mut self, now: Instant) -> Option<Freshness> {
        let gap = now.saturating_duration_since(self.last_observation?);
        if self.stale || gap < self.stale_after {
            return None;
        }
        self.stale = true;
        self.stale_periods += 1;
        Some(Freshness::WentStale { for_: gap })
    }

    /// Starts the staleness clock over at `now`, fresh: a new episode began.
    pub fn rearm(&mut self, now: Instant) {
        self.last_observation = Some(now);
        self.stale = false;
    }

    /// Whether commands may go out: not while the observations are stale.
    pub fn may_command(&self) -> bool {
        !self.stale
    }

    /// When the observations go stale if none comes before; `None` before the first one, and
    /// while they are stale already.
    pub fn deadline(&self) -> Option<Instant> {
        self.last_observation.filter(|_| !self.stale).map(|last| last + self.stale_after)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_are_clipped_into_the_bounds_and_counted() {
        let mut guard = CommandGuard::new(&[-1.0, -0.5], &[1.0, 0.5], Duration::from_secs(1));
        assert_eq!(guard.command(&[0.3, -0.2]), [0.3, -0.2]);
        assert_eq!(guard.clipped, 0);
        assert_eq!(guard.command(&[7.0, -3.0]), [1.0, -0.5]);
        assert_eq!(guard.command(&[-1.0, 0.5]), [-1.0, 0.5], "the bounds themselves are allowed");
        assert_eq!(guard.clipped, 1);
    }

    #[test]
    fn stale_observations_stop_commanding_once_until_one_comes_again() {
        let start = Instant::now();
        let timeout = Duration::from_millis(500);
        let mut guard = CommandGuard::new(&[-1.0], &[1.0], timeout);
        assert_eq!(guard.check(start + Duration::from_secs(60)), None, "nothing is stale before the first observation");
        assert_eq!(guard.deadline(), None);
        assert_eq!(guard.observed(start), None);
        assert_eq!(guard.check(start + Duration::from_millis(499)), None);
        assert!(guard.may_command());
        assert_eq!(guard.deadline(), Some(start + timeout));

        let late = start + Duration::from_millis(600);
        assert_eq!(guard.check(late), Some(Freshness::WentStale { for_: Duration::from_millis(600) }));
        assert!(!guard.may_command());
        assert_eq!(guard.deadline(), None, "no deadline while stale");
        assert_eq!(guard.check(late + Duration::from_secs(5)), None, "said once");

        let back = start + Duration::from_secs(2);
        assert_eq!(guard.observed(back), Some(Freshness::Resumed { after: Duration::from_secs(2) }));
        assert!(guard.may_command());
        assert_eq!(guard.observed(back + Duration::from_millis(50)), None);
        assert_eq!(
            guard.check(back + Duration::from_millis(400)),
            None,
            "the clock restarts at the newest observation"
        );
        assert_eq!(guard.stale_periods, 1);
    }
}
