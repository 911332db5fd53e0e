//! Time: the [`Clock`] trait (integer nanoseconds), a monotonic clock, a manual clock for
//! tests and simulation, and the per-sender clock-offset estimator.
//!
//! # Clock offsets and message age
//! Robots' clocks are not synchronised, so a receiver cannot compute a datagram's true age
//! from its `sent_ns`. [`OffsetEstimator`] keeps the windowed minimum of
//! `d = receive_time - send_time` over the last ~10 s of traffic. That minimum estimates
//! `offset + minimum one-way delay`; a datagram's **excess delay** `d - min` is how much later
//! it arrived than the fastest recent datagram, and the verifier refuses datagrams whose
//! excess delay is above a configured maximum age. Limits, stated plainly:
//! - a delay common to *all* traffic (a constantly slow link) is invisible: it is folded into
//!   the offset. Only delay above the recent best is measured.
//! - clock drift between sender and receiver (rate r) biases the estimate by at most
//!   r x window: 100 ppm over 10 s is 1 ms.
//! - the window restarts when a sender reboots (new incarnation: its clock restarted); until
//!   fast traffic arrives, the first datagrams set the baseline, so a burst of delayed
//!   datagrams right after a (re)start is accepted. This errs toward acceptance and is
//!   bounded by the replay window and the MAC.

use std::sync::Arc;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

/// A source of time in integer nanoseconds. Cores take `now` as an argument; IO shells read a
/// `Clock` and pass the reading in.
pub trait Clock: Send + Sync {
    /// Current time, ns, monotonic (never decreases).
    fn now_ns(&self) -> u64;
}

impl<C: Clock + ?Sized> Clock for Arc<C> {
    fn now_ns(&self) -> u64 {
        (**self).now_ns()
    }
}

impl<C: Clock + ?Sized> Clock for &C {
    fn now_ns(&self) -> u64 {
        (**self).now_ns()
    }
}

/// The OS monotonic clock (CLOCK_MONOTONIC via `std::time::Instant`), as ns since the first
/// `MonotonicClock` of this process was created, so every instance in a process agrees and
/// different processes do not (as different machines would not).
#[derive(Clone, Copy, Debug)]
pub struct MonotonicClock {
    origin: Instant,
}

impl MonotonicClock {
    /// The process's monotonic clock.
    pub fn new() -> Self {
        static ORIGIN: OnceLock<Instant> = OnceLock::new();
        Self {
            origin: *ORIGIN.get_or_init(Instant::now),
        }
    }
}

impl Default for MonotonicClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for MonotonicClock {
    fn now_ns(&self) -> u64 {
        // u64 ns lasts 584 years.
        self.origin.elapsed().as_nanos() as u64
    }
}

/// A clock that moves only when told; clones share the same time.
#[derive(Clone, Debug, Default)]
pub struct ManualClock {
    now: Arc<AtomicU64>,
}

impl ManualClock {
    /// A manual clock reading `start_ns`.
    pub fn new(start_ns: u64) -> Self {
        Self {
            now: Arc::new(AtomicU64::new(start_ns)),
        }
    }

    /// Sets the time; ignored if it would go backwards (a `Clock` is monotonic).
    pub fn set(&self, now_ns: u64) {
        self.now.fetch_max(now_ns, Ordering::SeqCst);
    }

    /// Advances the time by `dt_ns`.
    pub fn advance(&self, dt_ns: u64) {
        self.now.fetch_add(dt_ns, Ordering::SeqCst);
    }
}

impl Clock for ManualClock {
    fn now_ns(&self) -> u64 {
        self.now.load(Ordering::SeqCst)
    }
}

/// Number of buckets of the windowed minimum.
const BUCKETS: usize = 8;

/// Windowed minimum of `receive_time - send_time` for one sender (see the module docs).
///
/// The window is `BUCKETS` (8) buckets of `bucket_ns` receive time each: the minimum covers
/// between 7 and 8 buckets of history. Fixed size, no allocation.
#[derive(Clone, Copy, Debug)]
pub struct OffsetEstimator {
    bucket_ns: u64,
    current: Option<u64>,
    mins: [Option<i64>; BUCKETS],
}

impl OffsetEstimator {
    /// Default bucket length: 1.25 s, so the window spans 8.75-10 s.
    pub const DEFAULT_BUCKET_NS: u64 = 1_250_000_000;

    /// An empty estimator with buckets of `bucket_ns` (clamped to at least 1 ns).
    pub fn new(bucket_ns: u64) -> Self {
        Self {
            bucket_ns: bucket_ns.max(1),
            current: None,
            mins: [None; BUCKETS],
        }
    }

    /// Adds the sample of a datagram sent at sender time `sent_ns` and received at local time
    /// `recv_ns`; returns its excess delay in ns (0 for the fastest datagram of the window).
    pub fn observe(&mut self, recv_ns: u64, sent_ns: u64) -> u64 {
        let d = recv_ns.wrapping_sub(sent_ns) as i64;
        let b = recv_ns / self.bucket_ns;
        match self.current {
            Some(c) if b > c => {
                let steps = (b - c).min(BUCKETS as u64);
                for k in 1..=steps {
                    self.mins[((c + k) % BUCKETS as u64) as usize] = None;
                }
                self.current = Some(b);
            }
            Some(_) => {}
            None => self.current = Some(b),
        }
        let slot = &mut self.mins[(self.current.unwrap_or(b) % BUCKETS as u64) as usize];
        *slot = Some(slot.map_or(d, |m| m.min(d)));
        self.excess_delay(recv_ns, sent_ns).unwrap_or(0)
    }

    /// Estimated `offset + minimum delay` in ns (local time minus sender time), if any sample.
    pub fn offset_ns(&self) -> Option<i64> {
        self.mins.iter().flatten().copied().min()
    }

    /// Excess delay of a datagram over the window's fastest one, without recording it.
    pub fn excess_delay(&self, recv_ns: u64, sent_ns: u64) -> Option<u64> {
        let d = recv_ns.wrapping_sub(sent_ns) as i64;
        self.offset_ns().map(|m| d.saturating_sub(m).max(0) as u64)
    }

    /// A sender time converted to local time with the current estimate (so `now - local` is
    /// the estimated age above the minimum delay).
    pub fn to_local(&self, sent_ns: u64) -> Option<u64> {
        self.offset_ns().map(|m| sent_ns.wrapping_add(m as u64))
    }

    /// Forgets all samples (the sender's clock restarted).
    pub fn reset(&mut self) {
        *self = Self::new(self.bucket_ns);
    }
}

impl Default for OffsetEstimator {
    fn default() -> Self {
        Self::new(Self::DEFAULT_BUCKET_NS)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn estimates_offset_plus_min_delay_and_excess() {
        // Sender clock is 5 s behind local; delays 2-4 ms; one datagram late by 50 ms.
        let mut est = OffsetEstimator::default();
        let offset = 5_000 * MS;
        for i in 0..100u64 {
            let sent = 1_000 * MS + i * 20 * MS;
            let delay = 2 * MS + (i % 3) * MS;
            est.observe(sent + offset + delay, sent);
        }
        assert_eq!(est.offset_ns(), Some((offset + 2 * MS) as i64));
        let sent = 3_100 * MS;
        assert_eq!(
            est.excess_delay(sent + offset + 52 * MS, sent),
            Some(50 * MS)
        );
        assert_eq!(est.to_local(sent), Some(sent + offset + 2 * MS));
    }

    #[test]
    fn old_minimum_ages_out_of_the_window() {
        let mut est = OffsetEstimator::new(1_000 * MS);
        est.observe(10 * MS, 9 * MS); // d = 1 ms, at local 0.01 s
        for i in 1..=20u64 {
            let recv = i * 1_000 * MS;
            est.observe(recv, recv - 7 * MS);
        }
        // The 1 ms sample is more than 8 buckets old now.
        assert_eq!(est.offset_ns(), Some((7 * MS) as i64));
        // Negative offsets (sender clock ahead) are fine.
        let mut est = OffsetEstimator::default();
        est.observe(1_000, 900_000);
        assert_eq!(est.offset_ns(), Some(1_000 - 900_000));
        est.reset();
        assert_eq!(est.offset_ns(), None);
    }

    #[test]
    fn manual_clock_is_shared_and_monotonic() {
        let c = ManualClock::new(5);
        let d = c.clone();
        c.advance(10);
        assert_eq!(d.now_ns(), 15);
        d.set(3);
        assert_eq!(c.now_ns(), 15);
        d.set(100);
        assert_eq!(c.now_ns(), 100);
        let m = MonotonicClock::new();
        let a = m.now_ns();
        assert!(MonotonicClock::new().now_ns() >= a);
    }
}
