//! Per-loop timing statistics: histograms of wake latency, compute time and
//! missed deadlines, plus exact counters.
//!
//! Histograms have 1 ns resolution, 3 significant digits (0.1 % relative
//! error) and saturate at [`HISTOGRAM_MAX_NS`]; exact maxima are kept beside
//! them so a saturated sample is still reported truthfully.

use hdrhistogram::Histogram;

/// Highest value the time histograms resolve (60 s); larger samples are
/// recorded at this value (their exact maximum is kept separately).
pub const HISTOGRAM_MAX_NS: u64 = 60_000_000_000;
/// Highest number of deadlines missed in a row that the histogram resolves.
pub const MISSED_HISTOGRAM_MAX: u64 = 1_000_000_000;
/// Significant digits of every histogram.
pub const SIGNIFICANT_DIGITS: u8 = 3;

/// A time histogram with this crate's bounds (1 ns to 60 s, 3 digits).
pub fn time_histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, HISTOGRAM_MAX_NS, SIGNIFICANT_DIGITS)
        .expect("1 ns..=60 s at 3 digits is a valid hdrhistogram configuration")
}

fn count_histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, MISSED_HISTOGRAM_MAX, SIGNIFICANT_DIGITS)
        .expect("1..=1e9 at 3 digits is a valid hdrhistogram configuration")
}

/// One tick's measurements, as recorded by the loop runner.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TickSample {
    /// `woke - deadline slept for`, ns.
    pub wake_latency_ns: u64,
    /// `end of callback - woke`, ns.
    pub compute_ns: u64,
    /// Deadlines skipped before this tick.
    pub missed: u64,
    /// When the thread woke (CLOCK_MONOTONIC ns).
    pub woke_ns: u64,
}

/// Cumulative timing of one loop.
#[derive(Clone, Debug)]
pub struct LoopStats {
    /// Loop name.
    pub name: String,
    /// Configured period, ns.
    pub period_ns: u64,
    /// Callbacks run.
    pub ticks: u64,
    /// Deadlines skipped in total.
    pub missed: u64,
    /// Ticks that had skipped at least one deadline before them.
    pub overruns: u64,
    /// Wake time of the first tick.
    pub first_woke_ns: Option<u64>,
    /// Wake time of the latest tick.
    pub last_woke_ns: Option<u64>,
    /// Sum of the intervals between consecutive wake-ups, ns.
    pub woke_interval_sum_ns: u64,
    /// Number of those intervals.
    pub woke_intervals: u64,
    /// Exact largest wake latency, ns.
    pub wake_latency_max_ns: u64,
    /// Exact largest compute time, ns.
    pub compute_max_ns: u64,
    /// Wake latency per tick, ns.
    pub wake_latency_ns: Histogram<u64>,
    /// Compute time per tick, ns.
    pub compute_ns: Histogram<u64>,
    /// Deadlines skipped per overrun (one entry per tick with `missed > 0`).
    pub missed_per_overrun: Histogram<u64>,
}

impl LoopStats {
    /// Empty statistics for a loop.
    pub fn new(name: impl Into<String>, period_ns: u64) -> Self {
        Self {
            name: name.into(),
            period_ns,
            ticks: 0,
            missed: 0,
            overruns: 0,
            first_woke_ns: None,
            last_woke_ns: None,
            woke_interval_sum_ns: 0,
            woke_intervals: 0,
            wake_latency_max_ns: 0,
            compute_max_ns: 0,
            wake_latency_ns: time_histogram(),
            compute_ns: time_histogram(),
            missed_per_overrun: count_histogram(),
        }
    }

    /// Records one tick.
    pub fn record(&mut self, s: TickSample) {
        self.ticks += 1;
        self.first_woke_ns.get_or_insert(s.woke_ns);
        if let Some(last) = self.last_woke_ns {
            self.woke_interval_sum_ns = self
                .woke_interval_sum_ns
                .saturating_add(s.woke_ns.saturating_sub(last));
            self.woke_intervals += 1;
        }
        self.last_woke_ns = Some(s.woke_ns);
        self.wake_latency_ns.saturating_record(s.wake_latency_ns);
        self.compute_ns.saturating_record(s.compute_ns);
        self.wake_latency_max_ns = self.wake_latency_max_ns.max(s.wake_latency_ns);
        self.compute_max_ns = self.compute_max_ns.max(s.compute_ns);
        if s.missed > 0 {
            self.missed = self.missed.saturating_add(s.missed);
            self.overruns += 1;
            self.missed_per_overrun.saturating_record(s.missed);
        }
    }

    /// Adds `later`, the continuation of the same run (its first tick follows
    /// `self`'s last), into `self`.
    pub fn merge(&mut self, later: &LoopStats) {
        if let (Some(last), Some(first)) = (self.last_woke_ns, later.first_woke_ns) {
            self.woke_interval_sum_ns = self
                .woke_interval_sum_ns
                .saturating_add(first.saturating_sub(last));
            self.woke_intervals += 1;
        }
        self.merge_run(later);
    }

    /// Adds a separate run (e.g. another round of a benchmark) into `self`:
    /// the gap between the runs is not counted as a period.
    pub fn merge_run(&mut self, later: &LoopStats) {
        if later.ticks == 0 {
            return;
        }
        self.woke_interval_sum_ns = self
            .woke_interval_sum_ns
            .saturating_add(later.woke_interval_sum_ns);
        self.woke_intervals += later.woke_intervals;
        self.ticks += later.ticks;
        self.missed = self.missed.saturating_add(later.missed);
        self.overruns += later.overruns;
        if self.first_woke_ns.is_none() {
            self.first_woke_ns = later.first_woke_ns;
        }
        if later.last_woke_ns.is_some() {
            self.last_woke_ns = later.last_woke_ns;
        }
        self.wake_latency_max_ns = self.wake_latency_max_ns.max(later.wake_latency_max_ns);
        self.compute_max_ns = self.compute_max_ns.max(later.compute_max_ns);
        // Same bounds on both sides and every value was saturated into range,
        // so adding cannot fail.
        let _ = self.wake_latency_ns.add(&later.wake_latency_ns);
        let _ = self.compute_ns.add(&later.compute_ns);
        let _ = self.missed_per_overrun.add(&later.missed_per_overrun);
    }

    /// Empties the statistics, keeping name, period and allocations.
    pub fn reset(&mut self) {
        self.ticks = 0;
        self.missed = 0;
        self.overruns = 0;
        self.first_woke_ns = None;
        self.last_woke_ns = None;
        self.woke_interval_sum_ns = 0;
        self.woke_intervals = 0;
        self.wake_latency_max_ns = 0;
        self.compute_max_ns = 0;
        self.wake_latency_ns.reset();
        self.compute_ns.reset();
        self.missed_per_overrun.reset();
    }

    /// Mean time between consecutive wake-ups, ns (`None` before two ticks).
    pub fn achieved_period_mean_ns(&self) -> Option<f64> {
        (self.woke_intervals > 0)
            .then(|| self.woke_interval_sum_ns as f64 / self.woke_intervals as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(lat: u64, compute: u64, missed: u64, woke: u64) -> TickSample {
        TickSample {
            wake_latency_ns: lat,
            compute_ns: compute,
            missed,
            woke_ns: woke,
        }
    }

    #[test]
    fn records_counts_misses_and_period() {
        let mut s = LoopStats::new("t", 1_000);
        s.record(sample(10, 5, 0, 1_000));
        s.record(sample(20, 5, 3, 5_000));
        s.record(sample(30, 5, 0, 6_000));
        assert_eq!(s.ticks, 3);
        assert_eq!(s.missed, 3);
        assert_eq!(s.overruns, 1);
        assert_eq!(s.missed_per_overrun.len(), 1);
        assert_eq!(s.wake_latency_max_ns, 30);
        assert_eq!(s.achieved_period_mean_ns(), Some(2_500.0));
    }

    #[test]
    fn merging_deltas_equals_recording_everything_in_one() {
        let samples: Vec<_> = (0..500u64)
            .map(|i| {
                sample(
                    i * 37 % 1_000 + 1,
                    i % 13 + 1,
                    u64::from(i % 50 == 0),
                    i * 1_000,
                )
            })
            .collect();
        let mut whole = LoopStats::new("w", 1_000);
        let mut merged = LoopStats::new("w", 1_000);
        let mut delta = LoopStats::new("w", 1_000);
        for (i, s) in samples.iter().enumerate() {
            whole.record(*s);
            delta.record(*s);
            if i % 77 == 0 {
                merged.merge(&delta);
                delta.reset();
            }
        }
        merged.merge(&delta);
        assert_eq!(merged.ticks, whole.ticks);
        assert_eq!(merged.missed, whole.missed);
        assert_eq!(merged.overruns, whole.overruns);
        assert_eq!(merged.first_woke_ns, whole.first_woke_ns);
        assert_eq!(merged.last_woke_ns, whole.last_woke_ns);
        assert_eq!(merged.woke_intervals, whole.woke_intervals);
        assert_eq!(merged.woke_interval_sum_ns, whole.woke_interval_sum_ns);
        assert_eq!(merged.wake_latency_ns, whole.wake_latency_ns);
        assert_eq!(merged.compute_ns, whole.compute_ns);
        assert_eq!(merged.missed_per_overrun, whole.missed_per_overrun);
    }

    #[test]
    fn separate_runs_do_not_count_the_gap_as_a_period() {
        let mut a = LoopStats::new("r", 1_000);
        let mut b = LoopStats::new("r", 1_000);
        for i in 0..10 {
            a.record(sample(1, 1, 0, i * 1_000));
            b.record(sample(1, 1, 0, 1_000_000 + i * 1_000));
        }
        let mut runs = a.clone();
        runs.merge_run(&b);
        assert_eq!(runs.ticks, 20);
        assert_eq!(runs.woke_intervals, 18);
        assert_eq!(runs.achieved_period_mean_ns(), Some(1_000.0));
        let mut continued = a;
        continued.merge(&b);
        assert_eq!(continued.woke_intervals, 19);
        assert!(continued.achieved_period_mean_ns().unwrap() > 50_000.0);
    }

    #[test]
    fn huge_samples_saturate_but_keep_exact_max() {
        let mut s = LoopStats::new("h", 1_000);
        s.record(sample(HISTOGRAM_MAX_NS * 2, 1, 0, 0));
        assert_eq!(s.wake_latency_max_ns, HISTOGRAM_MAX_NS * 2);
        assert_eq!(s.wake_latency_ns.len(), 1);
        assert!(s.wake_latency_ns.max() >= HISTOGRAM_MAX_NS);
    }
}
