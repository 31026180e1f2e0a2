//! Logging bad input without flooding: a node that receives a stream of malformed messages
//! says so once a second, with the count it held back.

use std::time::{Duration, Instant};

/// Warns at most once a second, saying how many warnings it held back.
#[derive(Debug, Default)]
pub struct RateLimitedWarning {
    last: Option<Instant>,
    held_back: u64,
}

impl RateLimitedWarning {
    pub fn new() -> Self {
        RateLimitedWarning::default()
    }

    pub fn warn(&mut self, message: impl FnOnce() -> String) {
        if self.last.is_some_and(|at| at.elapsed() < Duration::from_secs(1)) {
            self.held_back += 1;
            return;
        }
        tracing::warn!("{} ({} similar warnings held back)", message(), self.held_back);
        self.last = Some(Instant::now());
        self.held_back = 0;
    }
}
