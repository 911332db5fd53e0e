//! End-to-end runs with tiny durations. They assert counts, the order and
//! sign of the percentiles and that the ratios are computed from the measured
//! values; never timing values (the machine is shared and noisy).

use palanquin_bench::{BenchOptions, BenchReport, Ratios, run};
use palanquin_rt::Distribution;

fn assert_ordered_positive(what: &str, d: &Distribution) {
    assert!(d.count > 0, "{what}: no samples: {d:?}");
    assert!(d.p50_ns > 0, "{what}: zero median: {d:?}");
    assert!(
        d.min_ns <= d.p50_ns
            && d.p50_ns <= d.p90_ns
            && d.p90_ns <= d.p99_ns
            && d.p99_ns <= d.p999_ns
            && d.p999_ns <= d.max_ns,
        "{what}: percentiles out of order: {d:?}"
    );
}

fn tiny(load: usize) -> BenchOptions {
    BenchOptions {
        duration_s: 0.1,
        period_us: 1_000,
        load,
        round_trips: 41,
        rounds: 2,
        cyclictest: None,
        ..BenchOptions::default()
    }
}

fn check_bus(report: &BenchReport, round_trips: u64) {
    for c in &report.conditions {
        for (what, p) in [
            ("link", &c.bus.link),
            ("link io tasks", &c.bus.link_io_tasks),
            ("bare", &c.bus.bare),
        ] {
            assert_eq!(p.sent, round_trips, "{what} {}", c.label());
            assert_eq!(p.received + p.lost, p.sent, "{what}");
            assert_eq!(p.one_way.count, p.received, "{what}");
            assert_eq!(p.datagram_bytes, c.bus.link.datagram_bytes);
            assert_ordered_positive(what, &p.one_way);
            // The pinger loop ran one tick per ping, beside the receivers.
            assert_eq!(p.loop_wake.count, round_trips, "{what}");
            assert_ordered_positive(what, &p.loop_wake);
        }
        assert_eq!(c.bus.bare.rejected, 0);
        assert_eq!(
            c.bus.codec.count,
            palanquin_bench::bus::CODEC_ITERATIONS as u64
        );
        assert_ordered_positive("codec", &c.bus.codec);
        assert_eq!(
            c.bus.ratio,
            Ratios::of(&c.bus.link.one_way, &c.bus.bare.one_way)
        );
        assert_eq!(
            c.bus.ratio.p50,
            Some(c.bus.link.one_way.p50_ns as f64 / c.bus.bare.one_way.p50_ns as f64)
        );
        assert_eq!(
            c.bus.io_ratio,
            Ratios::of(&c.bus.link_io_tasks.one_way, &c.bus.link.one_way)
        );
        assert_eq!(
            c.bus.io_wake_ratio,
            Ratios::of(&c.bus.link_io_tasks.loop_wake, &c.bus.link.loop_wake)
        );
    }
}

#[test]
fn idle_and_loaded_run_without_cyclictest() {
    let opts = tiny(1);
    let mut lines = Vec::new();
    let report = run(&opts, &mut |l| lines.push(l.to_string())).unwrap();
    assert_eq!(report.conditions.len(), 2);
    assert_eq!(report.conditions[0].load, 0);
    assert_eq!(report.conditions[1].load, 1);
    assert_eq!(report.conditions[1].label(), "load 1");
    // Progress before each measurement: 2 conditions x (2 rounds x (1 wake +
    // 3 bus) + 1 codec cost).
    assert_eq!(lines.len(), 2 * (2 * 4 + 1), "{lines:#?}");
    // Both receiver shapes ran in each round, the first of them swapping.
    let tasks: Vec<bool> = lines
        .iter()
        .filter(|l| l.contains("link layer"))
        .map(|l| l.contains("IO-runtime tasks"))
        .collect();
    assert_eq!(
        tasks,
        [false, true, true, false, false, true, true, false],
        "{lines:#?}"
    );
    let ticks = opts.rounds as u64 * opts.wake_round_ticks();
    assert_eq!(ticks, 100);
    for c in &report.conditions {
        let w = &c.wake;
        assert_eq!(w.ours.ticks, ticks, "{}", c.label());
        assert_eq!(w.ours.wake_latency.count, ticks);
        assert_ordered_positive("wake", &w.ours.wake_latency);
        assert!(w.cyclictest.is_none() && w.ratio.is_none());
        assert_eq!(w.cyclictest_error.as_deref(), Some("not run"));
        assert!((w.seconds - 0.1).abs() < 1e-9, "{}", w.seconds);
        assert_eq!(c.bus.link.datagram_bytes, 574, "a full Plan");
        assert_eq!(c.bus.plan_samples, palanquin_proto::MAX_PLAN_SAMPLES);
    }
    check_bus(&report, 41);
    assert!(
        report
            .notes
            .iter()
            .any(|n| n.contains("cyclictest baseline skipped")),
        "{:?}",
        report.notes
    );
    // The JSON carries the same report (integers exactly; serde_json's
    // default float parsing may differ in the last bit, so not the means).
    let back: BenchReport = serde_json::from_str(&report.to_json()).unwrap();
    assert_eq!(back.options, report.options);
    assert_eq!(back.notes, report.notes);
    for (b, c) in back.conditions.iter().zip(&report.conditions) {
        assert_eq!(b.wake.ours.ticks, c.wake.ours.ticks);
        assert_eq!(
            b.wake.ours.wake_latency.p999_ns,
            c.wake.ours.wake_latency.p999_ns
        );
        assert_eq!(b.wake.rt_status, c.wake.rt_status);
        assert_eq!(b.bus.link.sent, c.bus.link.sent);
        assert_eq!(b.bus.bare.one_way.p50_ns, c.bus.bare.one_way.p50_ns);
    }
    let v: serde_json::Value = serde_json::from_str(&report.to_json()).unwrap();
    assert_eq!(v["conditions"][1]["load"], 1);
    assert!(v["conditions"][0]["bus"]["ratio"]["p99"].is_number());
    assert!(v["conditions"][0]["bus"]["io_ratio"]["p99"].is_number());
    assert!(v["conditions"][0]["bus"]["io_wake_ratio"]["p50"].is_number());
    assert!(v["conditions"][0]["wake"]["ratio"].is_null());
    // Per condition: wake (ours, cyclictest), bus (three paths, two ratios,
    // seal+verify), the pinger's wake (two receiver kinds, one ratio).
    let table = report.table();
    assert_eq!(
        table.lines().filter(|l| l.starts_with("load 1")).count(),
        2 + 6 + 3,
        "{table}"
    );
    assert!(table.contains("(none: not run)"), "{table}");
    assert_eq!(report.summary_lines().len(), 2);
}

#[test]
fn a_missing_cyclictest_is_reported_not_fatal() {
    let opts = BenchOptions {
        duration_s: 2.0,
        rounds: 2,
        round_trips: 6,
        cyclictest: Some("/nonexistent/palanquin-bench/cyclictest".into()),
        ..tiny(0)
    };
    let report = run(&opts, &mut |_| {}).unwrap();
    let w = &report.conditions[0].wake;
    // Our loop still ran every round (1 s each: cyclictest's whole seconds).
    assert_eq!(w.ours.ticks, 2_000);
    assert_eq!(w.seconds, 2.0);
    assert!(w.cyclictest.is_none() && w.ratio.is_none());
    let err = w.cyclictest_error.as_deref().unwrap();
    assert!(err.contains("rt-tests"), "{err}");
    assert!(
        report.notes.iter().any(|n| n.contains("rt-tests")),
        "{:?}",
        report.notes
    );
    check_bus(&report, 6);
}

#[test]
fn cyclictest_baseline_when_installed() {
    let opts = BenchOptions {
        duration_s: 1.0,
        rounds: 1,
        round_trips: 5,
        cyclictest: Some("cyclictest".into()),
        ..tiny(0)
    };
    let report = run(&opts, &mut |_| {}).unwrap();
    let w = &report.conditions[0].wake;
    match &w.cyclictest {
        None => {
            // Not installed here (or refused): the report must say why.
            let err = w.cyclictest_error.as_deref().unwrap();
            assert!(report.notes.iter().any(|n| n.contains("cyclictest")));
            palanquin_rt::capability::skip(
                palanquin_rt::capability::Capability::Cyclictest,
                format!("the baseline is not checked: {err}"),
            );
        }
        Some(ct) => {
            assert!(ct.ticks > 0);
            assert_ordered_positive("cyclictest", &ct.wake_latency);
            assert_eq!(
                w.ratio,
                Some(Ratios::of(&w.ours.wake_latency, &ct.wake_latency))
            );
            assert!(w.cyclictest_command.as_deref().unwrap().contains("-i 1000"));
            assert_eq!(w.ours.ticks, 1_000);
        }
    }
}

#[test]
fn real_time_bus_receivers_when_permitted() {
    let opts = BenchOptions {
        bus_rx_priority: Some(10),
        duration_s: 0.02,
        rounds: 1,
        round_trips: 7,
        ..tiny(0)
    };
    let report = run(&opts, &mut |_| {}).unwrap();
    check_bus(&report, 7);
    let refused = report
        .notes
        .iter()
        .any(|n| n.starts_with("bus_rx_priority refused"));
    let fifo_allowed = std::thread::spawn(|| palanquin_rt::sys::set_fifo(10).is_ok())
        .join()
        .unwrap();
    assert_eq!(refused, !fifo_allowed, "{:?}", report.notes);
    assert!(report.table().contains("receivers SCHED_FIFO 10"));
}

#[test]
fn bad_options_are_refused_before_anything_runs() {
    let mut ran = false;
    let err = run(
        &BenchOptions {
            period_us: 0,
            ..tiny(0)
        },
        &mut |_| ran = true,
    )
    .unwrap_err();
    assert!(err.to_string().contains("period_us"), "{err}");
    assert!(!ran);
    let err = run(
        &BenchOptions {
            datagram_bytes: 20,
            ..tiny(0)
        },
        &mut |_| {},
    )
    .unwrap_err();
    assert!(err.to_string().contains("datagram_bytes"), "{err}");
}
