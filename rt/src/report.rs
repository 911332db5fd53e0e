//! Summaries of a loop's timing: serialisable numbers and a text table.
//!
//! A [`TimingReport`] has the same shape whether it comes from one of our
//! loops ([`TimingReport::from_stats`]) or from cyclictest
//! ([`crate::cyclictest`]), so the two can be compared line by line
//! ([`Comparison`]).
//!
//! Dependencies run one way: this module reads [`LoopStats`], and
//! [`TimingReport::from_stats`] is the one conversion from it (the
//! statistics know nothing of reports).

use std::fmt::{self, Write as _};

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};

use crate::stats::LoopStats;

/// Percentiles of one histogram, in ns.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Distribution {
    /// Number of samples.
    pub count: u64,
    /// Smallest sample.
    pub min_ns: u64,
    /// Mean.
    pub mean_ns: f64,
    /// Median.
    pub p50_ns: u64,
    /// 90th percentile.
    pub p90_ns: u64,
    /// 99th percentile.
    pub p99_ns: u64,
    /// 99.9th percentile.
    pub p999_ns: u64,
    /// Largest sample.
    pub max_ns: u64,
}

impl Distribution {
    /// Percentiles of `h` (all zero when it is empty). `exact_max_ns`, when
    /// given, replaces the histogram's bucket-rounded maximum.
    pub fn from_histogram(h: &Histogram<u64>, exact_max_ns: Option<u64>) -> Self {
        if h.is_empty() {
            return Self::default();
        }
        let max_ns = exact_max_ns.unwrap_or_else(|| h.max());
        // Bucket rounding can put a percentile a hair above the exact max.
        let q = |q: f64| h.value_at_quantile(q).min(max_ns);
        Self {
            count: h.len(),
            min_ns: h.min(),
            mean_ns: h.mean(),
            p50_ns: q(0.50),
            p90_ns: q(0.90),
            p99_ns: q(0.99),
            p999_ns: q(0.999),
            max_ns,
        }
    }
}

/// Where a report's numbers were measured.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Source {
    /// A palanquin-rt loop.
    Loop,
    /// Debian's cyclictest (rt-tests), the bare-thread floor.
    Cyclictest,
}

impl fmt::Display for Source {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Source::Loop => "loop",
            Source::Cyclictest => "cyclictest",
        })
    }
}

/// Summary of one loop's timing.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TimingReport {
    /// Loop name.
    pub name: String,
    /// Where the numbers come from.
    pub source: Source,
    /// Configured period, ns.
    pub period_ns: u64,
    /// Ticks (callbacks, or cyclictest cycles).
    pub ticks: u64,
    /// Wake latency: woke - deadline slept for.
    pub wake_latency: Distribution,
    /// Compute time: end of callback - woke (`None` for cyclictest).
    pub compute: Option<Distribution>,
    /// Deadlines skipped in total.
    pub missed: u64,
    /// Ticks that skipped at least one deadline.
    pub overruns: u64,
    /// Mean time between wake-ups, ns (`None` when not measured).
    pub achieved_period_mean_ns: Option<f64>,
}

impl TimingReport {
    /// The report of a loop's statistics.
    pub fn from_stats(s: &LoopStats) -> Self {
        Self {
            name: s.name.clone(),
            source: Source::Loop,
            period_ns: s.period_ns,
            ticks: s.ticks,
            wake_latency: Distribution::from_histogram(
                &s.wake_latency_ns,
                Some(s.wake_latency_max_ns),
            ),
            compute: Some(Distribution::from_histogram(
                &s.compute_ns,
                Some(s.compute_max_ns),
            )),
            missed: s.missed,
            overruns: s.overruns,
            achieved_period_mean_ns: s.achieved_period_mean_ns(),
        }
    }

    /// A text table of several reports, times in µs.
    pub fn table(reports: &[&TimingReport]) -> String {
        let mut out = String::new();
        let _ = writeln!(
            out,
            "{:<20} {:<10} {:<8} {:>9} {:>9} {:>9} {:>9} {:>9} {:>10} {:>7} {:>11}",
            "loop",
            "source",
            "metric",
            "count",
            "p50 µs",
            "p90 µs",
            "p99 µs",
            "p99.9 µs",
            "max µs",
            "missed",
            "period µs"
        );
        for r in reports {
            let period = match r.achieved_period_mean_ns {
                Some(ns) => format!("{:.3}", ns / 1e3),
                None => "-".into(),
            };
            row(
                &mut out,
                r,
                "wake",
                &r.wake_latency,
                &r.missed.to_string(),
                &period,
            );
            if let Some(c) = &r.compute {
                row(&mut out, r, "compute", c, "", "");
            }
        }
        out
    }
}

fn us(ns: u64) -> String {
    format!("{:.1}", ns as f64 / 1e3)
}

fn row(
    out: &mut String,
    r: &TimingReport,
    metric: &str,
    d: &Distribution,
    missed: &str,
    period: &str,
) {
    let mut name = r.name.clone();
    if name.chars().count() > 20 {
        name = name.chars().take(19).collect::<String>() + "…";
    }
    let _ = writeln!(
        out,
        "{:<20} {:<10} {:<8} {:>9} {:>9} {:>9} {:>9} {:>9} {:>10} {:>7} {:>11}",
        name,
        r.source.to_string(),
        metric,
        d.count,
        us(d.p50_ns),
        us(d.p90_ns),
        us(d.p99_ns),
        us(d.p999_ns),
        us(d.max_ns),
        missed,
        period
    );
}

impl fmt::Display for TimingReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&TimingReport::table(&[self]))
    }
}

/// Wake-latency ratios of a loop against a reference (usually cyclictest):
/// `ours / reference`; above 1 means our loop wakes later.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    /// Median ratio.
    pub p50: f64,
    /// 99th percentile ratio.
    pub p99: f64,
    /// Maximum ratio.
    pub max: f64,
}

impl Comparison {
    /// Ratios of `ours` against `reference`. A zero reference value (an empty
    /// histogram) gives `f64::NAN` for that ratio, never a division panic.
    pub fn new(ours: &TimingReport, reference: &TimingReport) -> Self {
        let ratio = |a: u64, b: u64| {
            if b == 0 {
                f64::NAN
            } else {
                a as f64 / b as f64
            }
        };
        let (a, b) = (&ours.wake_latency, &reference.wake_latency);
        Self {
            p50: ratio(a.p50_ns, b.p50_ns),
            p99: ratio(a.p99_ns, b.p99_ns),
            max: ratio(a.max_ns, b.max_ns),
        }
    }
}

impl fmt::Display for Comparison {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "wake latency ratio (loop / reference): p50 {:.2}x, p99 {:.2}x, max {:.2}x",
            self.p50, self.p99, self.max
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stats::TickSample;

    /// Latencies 1..=1000 µs, compute 10 µs, one tick with 2 misses.
    fn known_stats() -> LoopStats {
        let mut s = LoopStats::new("known", 1_000_000);
        for i in 1..=1000u64 {
            s.record(TickSample {
                wake_latency_ns: i * 1_000,
                compute_ns: 10_000,
                missed: if i == 500 { 2 } else { 0 },
                woke_ns: i * 1_000_000,
            });
        }
        s
    }

    fn close(actual: u64, expected: u64) -> bool {
        // 3 significant digits: within 0.1 % (+1 ns of rounding).
        actual.abs_diff(expected) <= expected / 1000 + 1
    }

    #[test]
    fn report_of_a_known_histogram() {
        let r = TimingReport::from_stats(&known_stats());
        let w = &r.wake_latency;
        assert_eq!(w.count, 1000);
        assert!(close(w.min_ns, 1_000), "{w:?}");
        assert!(close(w.p50_ns, 500_000), "{w:?}");
        assert!(close(w.p90_ns, 900_000), "{w:?}");
        assert!(close(w.p99_ns, 990_000), "{w:?}");
        assert!(close(w.p999_ns, 999_000), "{w:?}");
        assert_eq!(w.max_ns, 1_000_000);
        assert!((w.mean_ns - 500_500.0).abs() < 500.0, "{w:?}");
        let c = r.compute.as_ref().unwrap();
        assert!(close(c.p50_ns, 10_000) && c.max_ns == 10_000, "{c:?}");
        assert_eq!((r.missed, r.overruns, r.ticks), (2, 1, 1000));
        assert_eq!(r.achieved_period_mean_ns, Some(1_000_000.0));
    }

    #[test]
    fn table_lists_every_metric_in_microseconds() {
        let r = TimingReport::from_stats(&known_stats());
        let t = TimingReport::table(&[&r]);
        let lines: Vec<_> = t.lines().collect();
        assert_eq!(lines.len(), 3, "{t}");
        assert!(lines[0].contains("p99.9 µs"), "{t}");
        assert!(lines[1].starts_with("known"), "{t}");
        assert!(lines[1].contains(" wake "), "{t}");
        assert!(lines[1].contains("1000.0"), "{t}"); // max 1 ms in µs
        assert!(lines[1].contains("1000.000"), "{t}"); // period in µs
        assert!(lines[2].contains(" compute "), "{t}");
        assert!(lines[2].contains("10.0"), "{t}");
    }

    #[test]
    fn empty_stats_give_zeros_not_panics() {
        let r = TimingReport::from_stats(&LoopStats::new("empty", 1_000));
        assert_eq!(r.wake_latency, Distribution::default());
        assert_eq!(r.achieved_period_mean_ns, None);
        let c = Comparison::new(&r, &r);
        assert!(c.p50.is_nan() && c.max.is_nan());
        let table = TimingReport::table(&[&r]);
        let wake = table.lines().nth(1).unwrap();
        assert!(wake.ends_with(" -"), "{table}");
    }

    #[test]
    fn comparison_divides_ours_by_reference() {
        let ours = TimingReport::from_stats(&known_stats());
        let mut floor = ours.clone();
        floor.wake_latency.p50_ns = ours.wake_latency.p50_ns / 2;
        floor.wake_latency.p99_ns = ours.wake_latency.p99_ns * 2;
        let c = Comparison::new(&ours, &floor);
        assert!((c.p50 - 2.0).abs() < 0.01, "{c:?}");
        assert!((c.p99 - 0.5).abs() < 0.01, "{c:?}");
        assert!((c.max - 1.0).abs() < 1e-12, "{c:?}");
        assert!(c.to_string().contains("p50 2.00x"), "{c}");
    }

    #[test]
    fn report_serialises_with_lowercase_source() {
        let r = TimingReport::from_stats(&known_stats());
        let v = serde_json::to_value(&r).unwrap();
        assert_eq!(v["source"], "loop");
        assert_eq!(v["wake_latency"]["count"], 1000);
        let back: TimingReport = serde_json::from_value(v).unwrap();
        assert_eq!(back, r);
    }
}
