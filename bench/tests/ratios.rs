//! Reports built from known samples: the ratios are the arithmetic of the
//! measured distributions they are given.

use palanquin_bench::bus::PathSamples;
use palanquin_bench::wake::measure_loop;
use palanquin_bench::{BenchOptions, BenchReport, BusCase, Condition, Host, WakeCase};
use palanquin_rt::{LoopConfig, LoopStats, TickSample, TimingReport};

/// Wake latencies `scale * 1..=1000` ns.
fn stats(scale: u64) -> LoopStats {
    let mut s = LoopStats::new("known", 1_000_000);
    for i in 1..=1000u64 {
        s.record(TickSample {
            wake_latency_ns: scale * i,
            compute_ns: 100,
            missed: 0,
            woke_ns: i * 1_000_000,
        });
    }
    s
}

fn close(actual: f64, expected: f64) -> bool {
    // hdrhistogram keeps 3 significant digits: both sides within 0.1 %.
    (actual - expected).abs() <= expected * 0.003
}

fn known_report() -> BenchReport {
    let (_, status) = measure_loop(LoopConfig::new("status", 1_000_000), 1).unwrap();
    let ours = TimingReport::from_stats(&stats(3_000));
    let mut floor = TimingReport::from_stats(&stats(1_000));
    floor.source = palanquin_rt::Source::Cyclictest;
    let wake = WakeCase::new(1.0, ours, status, Ok(floor), Some("cyclictest ...".into()));
    let mut link = PathSamples::default();
    let mut link_tasks = PathSamples::default();
    let mut bare = PathSamples::default();
    for i in 1..=100u64 {
        link.sent += 1;
        link_tasks.sent += 1;
        bare.sent += 1;
        link.record_round_trip(2 * 5_000 * i); // one-way 5 µs * i
        link_tasks.record_round_trip(2 * 6_250 * i); // one-way 6.25 µs * i
        bare.record_round_trip(2 * 2_000 * i); // one-way 2 µs * i
    }
    link.sent += 1; // one ping lost on the link path
    link.record_loop(&stats(4)); // the pinger's wake beside each receiver shape
    link_tasks.record_loop(&stats(6));
    let codec = bare.path(574).one_way;
    let bus = BusCase::new(
        21,
        1_000,
        link.path(574),
        link_tasks.path(574),
        bare.path(574),
        codec,
    );
    BenchReport {
        options: BenchOptions::default(),
        host: Host {
            kernel: "test".into(),
            cpus: 2,
            euid: 0,
        },
        conditions: vec![Condition {
            load: 0,
            loadavg_before: None,
            wake,
            bus,
        }],
        notes: vec!["a note".into()],
    }
}

#[test]
fn wake_ratio_is_ours_over_cyclictest_per_percentile() {
    let r = known_report();
    let w = &r.conditions[0].wake;
    let ratio = w.ratio.unwrap();
    for (got, ours, floor) in [
        (
            ratio.p50,
            w.ours.wake_latency.p50_ns,
            w.cyclictest.as_ref().unwrap().wake_latency.p50_ns,
        ),
        (
            ratio.p99,
            w.ours.wake_latency.p99_ns,
            w.cyclictest.as_ref().unwrap().wake_latency.p99_ns,
        ),
        (
            ratio.p999,
            w.ours.wake_latency.p999_ns,
            w.cyclictest.as_ref().unwrap().wake_latency.p999_ns,
        ),
        (
            ratio.max,
            w.ours.wake_latency.max_ns,
            w.cyclictest.as_ref().unwrap().wake_latency.max_ns,
        ),
    ] {
        assert_eq!(got, Some(ours as f64 / floor as f64));
        assert!(close(got.unwrap(), 3.0), "{got:?}");
    }
    assert_eq!(ratio.max, Some(3.0), "exact maxima: 3 ms / 1 ms");
}

#[test]
fn bus_ratio_is_link_over_bare_per_percentile() {
    let r = known_report();
    let b = &r.conditions[0].bus;
    assert_eq!(b.link.one_way.max_ns, 500_000);
    assert_eq!(b.bare.one_way.max_ns, 200_000);
    assert_eq!((b.link.sent, b.link.received, b.link.lost), (101, 100, 1));
    for got in b.ratio.as_array() {
        assert!(close(got.unwrap(), 2.5), "{:?}", b.ratio);
    }
    assert_eq!(b.ratio.max, Some(2.5));
}

#[test]
fn io_ratios_are_tasks_over_threads_per_percentile() {
    let r = known_report();
    let b = &r.conditions[0].bus;
    for got in b.io_ratio.as_array() {
        assert!(close(got.unwrap(), 1.25), "{:?}", b.io_ratio);
    }
    assert_eq!(b.io_ratio.max, Some(1.25), "exact maxima: 625 µs / 500 µs");
    for got in b.io_wake_ratio.as_array() {
        assert!(close(got.unwrap(), 1.5), "{:?}", b.io_wake_ratio);
    }
    assert_eq!(b.link.loop_wake.count, 1000);
    assert_eq!(b.link.loop_wake.max_ns, 4_000);
    assert_eq!(b.link_io_tasks.loop_wake.max_ns, 6_000);
    // The bare path ran no loop statistics in: nothing to compare.
    assert_eq!(b.bare.loop_wake.count, 0);
}

#[test]
fn table_and_summary_show_the_computed_ratios() {
    let r = known_report();
    let t = r.table();
    let wake_ratio = t
        .lines()
        .find(|l| l.starts_with("idle") && l.contains("ratio") && l.contains("3.00x"))
        .unwrap_or_else(|| panic!("{t}"));
    assert_eq!(wake_ratio.matches('x').count(), 4, "{wake_ratio}");
    assert!(t.contains("2.50x"), "{t}");
    assert!(t.contains("574-byte datagrams"), "{t}");
    assert!(t.contains("note: a note"), "{t}");
    assert!(t.contains("1.25x") && t.contains("1.50x"), "{t}");
    let s = &r.summary_lines()[0];
    assert!(s.contains("p50 3.00x") && s.contains("p50 2.50x"), "{s}");
    assert!(
        s.contains("IO tasks vs threads: bus one-way p50 1.25x"),
        "{s}"
    );
    assert!(s.contains("loop wake beside them p50 1.50x"), "{s}");
}

#[test]
fn without_a_baseline_there_is_no_wake_ratio() {
    let (_, status) = measure_loop(LoopConfig::new("status", 1_000_000), 1).unwrap();
    let w = WakeCase::new(
        1.0,
        TimingReport::from_stats(&stats(1)),
        status,
        Err("missing".into()),
        None,
    );
    assert!(w.ratio.is_none() && w.cyclictest.is_none());
    assert_eq!(w.cyclictest_error.as_deref(), Some("missing"));
}
