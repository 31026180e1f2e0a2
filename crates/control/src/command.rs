//! The documented rules for commands from outside: what is rejected, what is clipped, and what
//! is applied when no fresh command came.
//!
//! - A command of the wrong length, or with a NaN or infinite value, is **rejected**: it is
//!   ignored and counted, and the previous command holds.
//! - A value outside the action bounds is **clipped** to them, and the command counted as clipped.
//!   The step record keeps both: the command as received and the action as applied.
//! - A command is held for at most the timeout (sim time); after that the **zero action** is
//!   applied and the step counted as a timeout.
//! - **Step 0** waits for its command: it is taken with the first command written after the
//!   episode began, or with the zero action once the command timeout has passed in control
//!   periods. A command carries no header, so a late answer to the previous episode is told
//!   apart by its DDS source timestamp: one written before the episode began is counted as late
//!   and ignored, at step 0 or later ([`EpisodeCommands`]).

use wgail_msgs::SimStatus;

/// Why a command or an action row was not taken.
#[derive(Debug, Clone, PartialEq)]
pub enum Rejection {
    WrongLength { expected: usize, got: usize },
    NotFinite { index: usize, value: f64 },
}

impl std::fmt::Display for Rejection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Rejection::WrongLength { expected, got } => write!(f, "{got} values, the action has {expected}"),
            Rejection::NotFinite { index, value } => write!(f, "value [{index}] is {value}, not a finite number"),
        }
    }
}

/// The action bounds of an environment, and the clipping rule.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionBounds {
    pub low: Vec<f64>,
    pub high: Vec<f64>,
}

impl ActionBounds {
    pub fn dim(&self) -> usize {
        self.low.len()
    }

    /// Checks `action` and writes it, clipped to the bounds, into `applied`. Returns whether any
    /// value was clipped.
    pub fn admit(&self, action: &[f64], applied: &mut Vec<f64>) -> Result<bool, Rejection> {
        if action.len() != self.dim() {
            return Err(Rejection::WrongLength { expected: self.dim(), got: action.len() });
        }
        if let Some(index) = action.iter().position(|a| !a.is_finite()) {
            return Err(Rejection::NotFinite { index, value: action[index] });
        }
        applied.clear();
        let mut clipped = false;
        for ((a, low), high) in action.iter().zip(&self.low).zip(&self.high) {
            let c = a.clamp(*low, *high);
            clipped |= c != *a;
            applied.push(c);
        }
        Ok(clipped)
    }
}

/// The command a streaming sim holds between steps.
#[derive(Debug, Clone)]
pub struct CommandHold {
    bounds: ActionBounds,
    timeout_s: f64,
    commanded: Vec<f64>,
    applied: Vec<f64>,
    received_at: Option<f64>,
    zero: Vec<f64>,
}

impl CommandHold {
    pub fn new(bounds: ActionBounds, timeout_s: f64) -> Self {
        let zero = vec![0.0; bounds.dim()];
        CommandHold { bounds, timeout_s, commanded: Vec::new(), applied: Vec::new(), received_at: None, zero }
    }

    /// Takes a command received at sim time `now`.
    pub fn offer(&mut self, command: &[f64], now: f64, status: &mut SimStatus) -> Result<(), Rejection> {
        status.commands_received += 1;
        let mut applied = Vec::with_capacity(self.bounds.dim());
        match self.bounds.admit(command, &mut applied) {
            Ok(clipped) => {
                status.commands_clipped += u64::from(clipped);
                self.commanded.clear();
                self.commanded.extend_from_slice(command);
                self.applied = applied;
                self.received_at = Some(now);
                Ok(())
            }
            Err(rejection) => {
                status.commands_rejected += 1;
                Err(rejection)
            }
        }
    }

    /// Whether a command came since the last [`CommandHold::clear`].
    pub fn holds_command(&self) -> bool {
        self.received_at.is_some()
    }

    /// Forgets the held command, as at the start of an episode.
    pub fn clear(&mut self) {
        self.received_at = None;
    }

    /// The (commanded, applied) action for a step at sim time `now`: the held command while it
    /// is fresh, else the zero action, counted as a timeout.
    pub fn action_at(&self, now: f64, status: &mut SimStatus) -> (&[f64], &[f64]) {
        match self.received_at {
            Some(at) if now - at <= self.timeout_s => (&self.commanded, &self.applied),
            _ => {
                status.command_timeouts += 1;
                (&self.zero, &self.zero)
            }
        }
    }
}

/// Wall-clock nanoseconds since the Unix epoch, the unit of DDS source timestamps.
pub type WallNanos = i64;

/// One episode's commands as an environment takes them: the held command, late answers to the
/// previous episode, and step 0's wait.
#[derive(Debug, Clone)]
pub struct EpisodeCommands {
    hold: CommandHold,
    /// The command timeout in whole control periods, for step 0's wait.
    timeout_periods: u32,
    /// While step 0 waits for its command: the control periods it has waited.
    step_0_waited: Option<u32>,
    /// When the episode began (None before the first): commands written earlier are late.
    began_at: Option<WallNanos>,
}

impl EpisodeCommands {
    pub fn new(bounds: ActionBounds, timeout_s: f64, control_period_s: f64) -> Self {
        // Rounding off float dust: 0.2 s at 0.04 s per period is 5 periods.
        let timeout_periods = (timeout_s / control_period_s - 1e-9).ceil().max(0.0) as u32;
        EpisodeCommands {
            hold: CommandHold::new(bounds, timeout_s),
            timeout_periods,
            step_0_waited: Some(0),
            began_at: None,
        }
    }

    /// A command written at `written_at` (its source timestamp, if known), received at time `now`
    /// (the clock the timeout is measured on).
    pub fn offer(
        &mut self,
        values: &[f64],
        written_at: Option<WallNanos>,
        now: f64,
        status: &mut SimStatus,
    ) -> Result<(), Rejection> {
        if let (Some(began), Some(written)) = (self.began_at, written_at) {
            if written < began {
                status.commands_received += 1;
                status.commands_late += 1;
                return Ok(());
            }
        }
        self.hold.offer(values, now, status)
    }

    /// Starts an episode at wall time `now`: the held command is forgotten and step 0 waits.
    pub fn begin(&mut self, now: WallNanos) {
        self.hold.clear();
        self.step_0_waited = Some(0);
        self.began_at = Some(now);
    }

    /// Whether the next step may be taken at this control period. While step 0 waits for its
    /// command this is false, and the period is counted toward the timeout.
    pub fn ready(&mut self) -> bool {
        if let Some(waited) = &mut self.step_0_waited {
            if !(self.hold.holds_command() || *waited >= self.timeout_periods) {
                *waited += 1;
                return false;
            }
            self.step_0_waited = None;
        }
        true
    }

    /// The (commanded, applied) action at time `now`; see [`CommandHold::action_at`].
    pub fn action_at(&self, now: f64, status: &mut SimStatus) -> (&[f64], &[f64]) {
        self.hold.action_at(now, status)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bounds() -> ActionBounds {
        ActionBounds { low: vec![-1.0, -0.5], high: vec![1.0, 0.5] }
    }

    #[test]
    fn clips_out_of_bounds_values_and_rejects_bad_commands() {
        let mut applied = Vec::new();
        assert_eq!(bounds().admit(&[0.5, 0.25], &mut applied), Ok(false));
        assert_eq!(applied, [0.5, 0.25]);
        assert_eq!(bounds().admit(&[3.0, -0.75], &mut applied), Ok(true));
        assert_eq!(applied, [1.0, -0.5]);
        assert_eq!(bounds().admit(&[0.0], &mut applied), Err(Rejection::WrongLength { expected: 2, got: 1 }));
        let err = bounds().admit(&[0.0, f64::INFINITY], &mut applied).unwrap_err();
        assert_eq!(err.to_string(), "value [1] is inf, not a finite number");
    }

    #[test]
    fn holds_a_command_until_the_timeout_then_applies_zero() {
        let mut status = SimStatus::default();
        let mut hold = CommandHold::new(bounds(), 0.1);
        assert_eq!(hold.action_at(0.0, &mut status).1, [0.0, 0.0], "no command yet");
        hold.offer(&[2.0, 0.1], 0.0, &mut status).unwrap();
        assert!(hold.offer(&[f64::NAN, 0.0], 0.01, &mut status).is_err());
        let (commanded, applied) = hold.action_at(0.05, &mut status);
        assert_eq!((commanded, applied), (&[2.0, 0.1][..], &[1.0, 0.1][..]), "the rejected command changed nothing");
        assert_eq!(hold.action_at(0.2, &mut status).1, [0.0, 0.0], "stale");
        hold.offer(&[0.5, 0.5], 0.3, &mut status).unwrap();
        hold.clear();
        assert_eq!(hold.action_at(0.3, &mut status).1, [0.0, 0.0], "cleared at reset");
        assert_eq!(
            status,
            SimStatus {
                commands_received: 3,
                commands_rejected: 1,
                commands_clipped: 1,
                command_timeouts: 3,
                ..Default::default()
            }
        );
    }
}
