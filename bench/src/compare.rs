//! Ratios of our measurement against its baseline, percentile by percentile.
//!
//! Pure arithmetic on two [`Distribution`]s measured in the same run: a ratio
//! is `ours / baseline` (above 1: we are slower than the floor). A baseline
//! value of zero (an empty or sub-resolution histogram) gives no ratio
//! (`None`, `null` in JSON) instead of infinity.

use palanquin_rt::Distribution;
use serde::{Deserialize, Serialize};

/// `ours / baseline` for each reported percentile.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Ratios {
    /// Median.
    pub p50: Option<f64>,
    /// 99th percentile.
    pub p99: Option<f64>,
    /// 99.9th percentile.
    pub p999: Option<f64>,
    /// Maximum.
    pub max: Option<f64>,
}

/// `a / b`, or `None` when `b` is zero.
pub fn ratio(a: u64, b: u64) -> Option<f64> {
    (b != 0).then(|| a as f64 / b as f64)
}

impl Ratios {
    /// The ratios of `ours` against `baseline`.
    pub fn of(ours: &Distribution, baseline: &Distribution) -> Self {
        Self {
            p50: ratio(ours.p50_ns, baseline.p50_ns),
            p99: ratio(ours.p99_ns, baseline.p99_ns),
            p999: ratio(ours.p999_ns, baseline.p999_ns),
            max: ratio(ours.max_ns, baseline.max_ns),
        }
    }

    /// The four ratios in table order (p50, p99, p99.9, max).
    pub fn as_array(&self) -> [Option<f64>; 4] {
        [self.p50, self.p99, self.p999, self.max]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dist(p50: u64, p99: u64, p999: u64, max: u64) -> Distribution {
        Distribution {
            count: 10,
            min_ns: 1,
            mean_ns: p50 as f64,
            p50_ns: p50,
            p90_ns: p50,
            p99_ns: p99,
            p999_ns: p999,
            max_ns: max,
        }
    }

    #[test]
    fn each_ratio_divides_the_same_percentile() {
        let r = Ratios::of(&dist(30, 80, 90, 1000), &dist(10, 40, 180, 250));
        assert_eq!(r.p50, Some(3.0));
        assert_eq!(r.p99, Some(2.0));
        assert_eq!(r.p999, Some(0.5));
        assert_eq!(r.max, Some(4.0));
        assert_eq!(r.as_array(), [Some(3.0), Some(2.0), Some(0.5), Some(4.0)]);
    }

    #[test]
    fn a_zero_baseline_gives_no_ratio() {
        let r = Ratios::of(&dist(5, 5, 5, 5), &Distribution::default());
        assert_eq!(r, Ratios::default());
        assert_eq!(ratio(0, 7), Some(0.0));
    }
}
