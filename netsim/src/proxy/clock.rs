//! The daemon's clock: CLOCK_MONOTONIC (via `Instant`) in nanoseconds since start.

use std::time::Instant;

/// Monotonic nanoseconds since the daemon started; the model's time base.
#[derive(Debug, Clone, Copy)]
pub struct Clock {
    start: Instant,
}

impl Clock {
    /// A clock starting now.
    pub fn start() -> Self {
        Self {
            start: Instant::now(),
        }
    }

    /// Nanoseconds since start.
    pub fn now_ns(&self) -> u64 {
        self.start.elapsed().as_nanos() as u64
    }
}
