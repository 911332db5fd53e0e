//! Runs the real cyclictest for one second (when installed) and checks the
//! report is complete and ordered. Outcomes only, no latency bounds.

use palanquin_rt::capability::{Capability, skip};
use palanquin_rt::{CyclictestConfig, CyclictestError, Source, run_cyclictest};

#[test]
fn a_one_second_cyclictest_run_gives_a_complete_report() {
    let config = CyclictestConfig::new(1, 1000);
    let report = match run_cyclictest(&config) {
        Ok(r) => r,
        Err(e @ CyclictestError::NotInstalled { .. }) => {
            skip(Capability::Cyclictest, e);
            return;
        }
        Err(e) => panic!("cyclictest failed: {e}"),
    };
    assert_eq!(report.source, Source::Cyclictest);
    assert_eq!(report.period_ns, 1_000_000);
    assert!(report.ticks > 0);
    let w = &report.wake_latency;
    assert_eq!(w.count, report.ticks, "every cycle is in the histogram");
    assert!(w.min_ns <= w.p50_ns && w.p50_ns <= w.p90_ns && w.p90_ns <= w.p99_ns);
    assert!(w.p99_ns <= w.p999_ns && w.p999_ns <= w.max_ns, "{w:?}");
    assert!(report.overruns <= report.ticks && report.missed >= report.overruns);
    assert!(report.compute.is_none());
}
