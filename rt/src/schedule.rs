//! The deadline grid and the missed-deadline policy, without any clock.
//!
//! Deadlines lie on a fixed grid `d_k = start + k * period`, so the loop never
//! drifts. The loop sleeps to its next grid deadline `target`; when it wakes
//! at `woke`:
//! - `woke < target + period`: on time or a little late; the tick serves
//!   `target`, `missed = 0`.
//! - `woke >= target + period` (it woke after the *next* deadline too, e.g.
//!   because the previous callback overran or the thread was preempted): the
//!   `missed = (woke - target) / period` grid deadlines that already passed
//!   are skipped, and the tick serves the latest deadline not after `woke`.
//!   The callback runs once, not `missed + 1` times in a burst: a late
//!   control command is useless, a burst of them is harmful.
//!
//! The wake latency recorded is `woke - target` (lateness against the deadline
//! slept for), the same quantity cyclictest measures, so a preemption of 2.5
//! periods shows as 2.5 periods of latency *and* 2 missed deadlines.

/// What the callback is given each period. Times are CLOCK_MONOTONIC ns.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Tick {
    /// Number of this callback: 0, 1, 2, ... with no gaps.
    pub index: u64,
    /// The grid deadline this tick serves (`start + k * period`).
    pub deadline_ns: u64,
    /// When the thread woke.
    pub woke_ns: u64,
    /// Grid deadlines skipped since the previous tick (0 when on schedule).
    pub missed: u64,
}

/// What the callback tells the loop.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Control {
    /// Keep running.
    Continue,
    /// Stop after this tick.
    Stop,
}

/// One wake-up, classified.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Wake {
    /// The tick to hand to the callback.
    pub tick: Tick,
    /// `woke - target`, ns (0 when woken early, which absolute sleeps never do).
    pub latency_ns: u64,
}

/// The grid of deadlines of one loop.
#[derive(Clone, Debug)]
pub struct Schedule {
    period_ns: u64,
    target_ns: u64,
    index: u64,
}

impl Schedule {
    /// A grid whose first deadline is `first_deadline_ns`. `period_ns` must be
    /// > 0 (the configuration guarantees it; 0 is treated as 1).
    pub fn new(first_deadline_ns: u64, period_ns: u64) -> Self {
        Self {
            period_ns: period_ns.max(1),
            target_ns: first_deadline_ns,
            index: 0,
        }
    }

    /// The deadline to sleep to next.
    pub fn target_ns(&self) -> u64 {
        self.target_ns
    }

    /// The period, ns.
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// Classifies a wake-up at `woke_ns` and advances to the next deadline.
    pub fn on_wake(&mut self, woke_ns: u64) -> Wake {
        let latency_ns = woke_ns.saturating_sub(self.target_ns);
        let missed = latency_ns / self.period_ns;
        let served = self
            .target_ns
            .saturating_add(missed.saturating_mul(self.period_ns));
        let tick = Tick {
            index: self.index,
            deadline_ns: served,
            woke_ns,
            missed,
        };
        self.index += 1;
        self.target_ns = served.saturating_add(self.period_ns);
        Wake { tick, latency_ns }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn on_time_wakes_walk_the_grid() {
        let mut s = Schedule::new(1_000, 100);
        for k in 0..10u64 {
            let target = s.target_ns();
            assert_eq!(target, 1_000 + k * 100);
            let w = s.on_wake(target + 7);
            assert_eq!(w.tick.index, k);
            assert_eq!(w.tick.deadline_ns, target);
            assert_eq!(w.tick.missed, 0);
            assert_eq!(w.latency_ns, 7);
        }
    }

    #[test]
    fn a_late_wake_within_a_period_is_late_not_missed() {
        let mut s = Schedule::new(0, 100);
        let w = s.on_wake(99);
        assert_eq!(
            (w.tick.missed, w.latency_ns, w.tick.deadline_ns),
            (0, 99, 0)
        );
        assert_eq!(s.target_ns(), 100);
    }

    #[test]
    fn waking_after_the_next_deadline_skips_ahead_once() {
        let mut s = Schedule::new(0, 100);
        s.on_wake(0);
        // Target 100; woke at 350: deadlines 100 and 200 passed, serve 300.
        let w = s.on_wake(350);
        assert_eq!(w.tick.index, 1);
        assert_eq!(w.tick.missed, 2);
        assert_eq!(w.tick.deadline_ns, 300);
        assert_eq!(w.latency_ns, 250);
        assert_eq!(s.target_ns(), 400);
        // Back on the grid: consecutive index, no further misses.
        let w = s.on_wake(401);
        assert_eq!(
            (w.tick.index, w.tick.missed, w.tick.deadline_ns),
            (2, 0, 400)
        );
    }

    #[test]
    fn exactly_on_the_next_deadline_counts_as_one_miss() {
        let mut s = Schedule::new(0, 100);
        let w = s.on_wake(100);
        assert_eq!((w.tick.missed, w.tick.deadline_ns), (1, 100));
    }

    #[test]
    fn an_early_wake_has_zero_latency() {
        let mut s = Schedule::new(500, 100);
        let w = s.on_wake(400);
        assert_eq!(
            (w.latency_ns, w.tick.missed, w.tick.deadline_ns),
            (0, 0, 500)
        );
    }

    #[test]
    fn saturates_instead_of_overflowing() {
        let mut s = Schedule::new(u64::MAX - 10, 100);
        let w = s.on_wake(u64::MAX);
        assert_eq!(w.tick.missed, 0);
        assert_eq!(s.target_ns(), u64::MAX);
    }
}
