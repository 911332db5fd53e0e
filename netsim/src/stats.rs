//! Per-rule, per-direction counters and a delay histogram (hdrhistogram).

use hdrhistogram::Histogram;
use serde::Serialize;

/// Smallest delay the histograms resolve, nanoseconds (1 us).
const HIST_LOW_NS: u64 = 1_000;
/// Largest delay recorded exactly, nanoseconds (60 s); larger values saturate.
const HIST_HIGH_NS: u64 = 60_000_000_000;

/// A latency histogram in nanoseconds with 3 significant digits from 1 us to 60 s.
#[derive(Debug, Clone)]
pub struct DelayHistogram {
    hist: Histogram<u64>,
}

impl Default for DelayHistogram {
    fn default() -> Self {
        Self {
            // Bounds are constants that satisfy hdrhistogram's preconditions.
            hist: Histogram::new_with_bounds(HIST_LOW_NS, HIST_HIGH_NS, 3)
                .unwrap_or_else(|_| unreachable!("constant histogram bounds are valid")),
        }
    }
}

impl DelayHistogram {
    /// Records one value; values below 1 us count in the lowest bucket.
    pub fn record(&mut self, ns: u64) {
        self.hist.saturating_record(ns.max(1));
    }

    /// Number of values recorded.
    pub fn len(&self) -> u64 {
        self.hist.len()
    }

    /// True when nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.hist.is_empty()
    }

    /// Value at quantile `q` in nanoseconds (0 when empty).
    pub fn quantile_ns(&self, q: f64) -> u64 {
        if self.hist.is_empty() {
            0
        } else {
            self.hist.value_at_quantile(q)
        }
    }

    /// A serialisable summary in microseconds.
    pub fn summary(&self) -> HistogramSummary {
        let us = |ns: u64| ns as f64 / 1e3;
        if self.hist.is_empty() {
            return HistogramSummary::default();
        }
        HistogramSummary {
            count: self.hist.len(),
            min_us: us(self.hist.min()),
            mean_us: self.hist.mean() / 1e3,
            p50_us: us(self.hist.value_at_quantile(0.5)),
            p90_us: us(self.hist.value_at_quantile(0.9)),
            p99_us: us(self.hist.value_at_quantile(0.99)),
            p999_us: us(self.hist.value_at_quantile(0.999)),
            max_us: us(self.hist.max()),
        }
    }
}

/// Quantiles of a histogram, microseconds.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct HistogramSummary {
    /// Values recorded.
    pub count: u64,
    /// Minimum.
    pub min_us: f64,
    /// Mean.
    pub mean_us: f64,
    /// Median.
    pub p50_us: f64,
    /// 90th percentile.
    pub p90_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// 99.9th percentile.
    pub p999_us: f64,
    /// Maximum.
    pub max_us: f64,
}

/// What the model decided, counted.
#[derive(Debug, Clone, Default)]
pub struct Counters {
    /// Datagrams submitted.
    pub packets_in: u64,
    /// Copies scheduled for delivery (originals plus duplicates).
    pub copies_out: u64,
    /// Dropped by the loss model.
    pub dropped_loss: u64,
    /// Dropped by a partition phase.
    pub dropped_partition: u64,
    /// Dropped because `limit` packets were already held.
    pub dropped_queue: u64,
    /// Extra copies scheduled by duplication.
    pub duplicated: u64,
    /// Copies sent ahead of the queue by reordering.
    pub reordered: u64,
    /// Copies with one bit flipped.
    pub corrupted: u64,
    /// Scheduled delay (release minus arrival) of every copy.
    pub delay: DelayHistogram,
}

/// Serialisable form of [`Counters`].
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct CountersSummary {
    /// Datagrams submitted.
    pub packets_in: u64,
    /// Copies scheduled for delivery.
    pub copies_out: u64,
    /// All drops.
    pub dropped: u64,
    /// Drops by the loss model.
    pub dropped_loss: u64,
    /// Drops by partitions.
    pub dropped_partition: u64,
    /// Drops at the queue limit.
    pub dropped_queue: u64,
    /// Extra copies from duplication.
    pub duplicated: u64,
    /// Copies sent ahead by reordering.
    pub reordered: u64,
    /// Corrupted copies.
    pub corrupted: u64,
    /// Scheduled delay.
    pub delay: HistogramSummary,
}

impl Counters {
    /// The serialisable summary.
    pub fn summary(&self) -> CountersSummary {
        CountersSummary {
            packets_in: self.packets_in,
            copies_out: self.copies_out,
            dropped: self.dropped_loss + self.dropped_partition + self.dropped_queue,
            dropped_loss: self.dropped_loss,
            dropped_partition: self.dropped_partition,
            dropped_queue: self.dropped_queue,
            duplicated: self.duplicated,
            reordered: self.reordered,
            corrupted: self.corrupted,
            delay: self.delay.summary(),
        }
    }
}
