//! The loop runner end to end on real threads and clocks. Every assertion is
//! an outcome (counts, indices, exact grid arithmetic), never a latency bound.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, mpsc};
use std::time::{Duration, Instant};

use palanquin_rt::{
    Control, ExitReason, Grant, LoopConfig, LoopError, Policy, RtRequest, SpawnError, Tick,
    TimingReport, spawn_loop, sys,
};

const PERIOD_NS: u64 = 1_000_000;

/// Runs a loop that records its ticks and stops itself after `n` ticks.
fn run_ticks(
    n: u64,
    mut extra: impl FnMut(&Tick) + Send + 'static,
) -> (Vec<Tick>, palanquin_rt::LoopSummary) {
    let (tx, rx) = mpsc::channel();
    let mut ticks = Vec::new();
    let handle = spawn_loop(LoopConfig::new("ticks", PERIOD_NS), move |t| {
        extra(&t);
        ticks.push(t);
        if t.index + 1 == n {
            tx.send(std::mem::take(&mut ticks)).unwrap();
            Control::Stop
        } else {
            Control::Continue
        }
    })
    .unwrap();
    let summary = handle.join().unwrap();
    (rx.recv().unwrap(), summary)
}

/// Invariants that hold for every run, late or not.
fn assert_grid(ticks: &[Tick]) {
    for (i, t) in ticks.iter().enumerate() {
        assert_eq!(t.index, i as u64, "indices are consecutive");
        assert!(t.woke_ns >= t.deadline_ns, "{t:?} woke before its deadline");
        assert!(
            t.woke_ns < t.deadline_ns + PERIOD_NS,
            "{t:?} serves an old deadline"
        );
    }
    for w in ticks.windows(2) {
        assert_eq!(
            w[1].deadline_ns - w[0].deadline_ns,
            PERIOD_NS * (1 + w[1].missed),
            "deadlines lie on the period grid: {:?} -> {:?}",
            w[0],
            w[1]
        );
    }
}

#[test]
fn runs_n_ticks_on_the_grid_and_stops() {
    let (ticks, summary) = run_ticks(60, |_| {});
    assert_eq!(ticks.len(), 60);
    assert_grid(&ticks);
    assert_eq!(summary.exit, ExitReason::CallbackStopped);
    assert_eq!(summary.stats.ticks, 60);
    assert_eq!(summary.stats.wake_latency_ns.len(), 60);
    assert_eq!(summary.stats.compute_ns.len(), 60);
    let missed: u64 = ticks.iter().map(|t| t.missed).sum();
    assert_eq!(summary.stats.missed, missed);
    assert_eq!(summary.stats.first_woke_ns, Some(ticks[0].woke_ns));
    assert_eq!(summary.stats.last_woke_ns, Some(ticks[59].woke_ns));
    let report = TimingReport::from_stats(&summary.stats);
    assert_eq!(report.ticks, 60);
    assert_eq!(report.wake_latency.count, 60);
}

#[test]
fn an_overrun_of_three_periods_is_counted_and_skipped_not_burst() {
    let (ticks, summary) = run_ticks(20, |t| {
        if t.index == 3 {
            std::thread::sleep(Duration::from_nanos(3 * PERIOD_NS));
        }
    });
    assert_grid(&ticks);
    // The callback ended >= 3 periods after deadline 3, so the wake for
    // deadline 4 is >= 2 periods late: at least 2 deadlines are skipped.
    assert!(ticks[4].missed >= 2, "{:?}", ticks[4]);
    assert!(summary.stats.missed >= 2);
    assert!(summary.stats.overruns >= 1);
    assert!(!summary.stats.missed_per_overrun.is_empty());
    // No burst: one callback per served deadline, so the grid advanced by
    // more deadlines than there were callbacks.
    let span = (ticks[19].deadline_ns - ticks[0].deadline_ns) / PERIOD_NS;
    assert_eq!(span, 19 + ticks.iter().map(|t| t.missed).sum::<u64>());
    assert!(summary.stats.wake_latency_max_ns >= 2 * PERIOD_NS);
    assert!(summary.stats.compute_max_ns >= 3 * PERIOD_NS);
}

#[test]
fn stop_from_another_thread_ends_the_loop() {
    let (tx, rx) = mpsc::channel();
    let count = Arc::new(AtomicU64::new(0));
    let c = Arc::clone(&count);
    let handle = spawn_loop(LoopConfig::new("stoppable", PERIOD_NS), move |t| {
        c.fetch_add(1, Ordering::Relaxed);
        if t.index == 5 {
            let _ = tx.send(());
        }
        Control::Continue
    })
    .unwrap();
    rx.recv().unwrap();
    handle.stop();
    let summary = handle.join().unwrap();
    assert_eq!(summary.exit, ExitReason::StopRequested);
    assert!(summary.stats.ticks >= 6);
    assert_eq!(summary.stats.ticks, count.load(Ordering::Relaxed));
}

#[test]
fn dropping_the_handle_stops_and_joins_the_thread() {
    let marker = Arc::new(());
    let m = Arc::clone(&marker);
    let (tx, rx) = mpsc::channel();
    let handle = spawn_loop(LoopConfig::new("dropped", PERIOD_NS), move |_| {
        let _keep = &m;
        let _ = tx.send(());
        Control::Continue
    })
    .unwrap();
    rx.recv().unwrap();
    drop(handle);
    // The closure (and its clone of the marker) is gone once the thread ended.
    assert_eq!(Arc::strong_count(&marker), 1);
}

#[test]
fn stats_are_readable_while_the_loop_runs() {
    let mut cfg = LoopConfig::new("observed", PERIOD_NS);
    cfg.stats_interval_ns = 2 * PERIOD_NS;
    let handle = spawn_loop(cfg, |_| Control::Continue).unwrap();
    let give_up = Instant::now() + Duration::from_secs(20);
    let mut seen = 0;
    while seen < 10 && Instant::now() < give_up {
        seen = handle.stats().ticks;
        std::thread::sleep(Duration::from_millis(1));
    }
    assert!(seen >= 10, "no published stats after 20 s");
    assert!(!handle.is_finished());
    handle.stop();
    let final_stats = handle.join().unwrap().stats;
    assert!(final_stats.ticks >= seen);
    assert_eq!(final_stats.wake_latency_ns.len(), final_stats.ticks);
}

#[test]
fn a_panicking_callback_is_reported_with_its_tick_and_stats() {
    let handle = spawn_loop(LoopConfig::new("panics", PERIOD_NS), |t| {
        if t.index == 4 {
            panic!("boom at {}", t.index);
        }
        Control::Continue
    })
    .unwrap();
    match handle.join() {
        Err(LoopError::Panicked {
            name,
            tick,
            message,
            stats,
        }) => {
            assert_eq!(name, "panics");
            assert_eq!(tick, 4);
            assert_eq!(message, "boom at 4");
            assert_eq!(stats.ticks, 5);
        }
        other => panic!("expected a panic report, got {other:?}"),
    }
}

#[test]
fn invalid_configuration_is_refused_before_any_thread_starts() {
    let err = spawn_loop(
        LoopConfig::new("bad", PERIOD_NS).with_rt(RtRequest::fifo(0)),
        |_| Control::Stop,
    )
    .unwrap_err();
    assert!(matches!(err, SpawnError::Config(_)), "{err:?}");
    assert!(err.to_string().contains("rt.fifo_priority = 0"), "{err}");
    let err = spawn_loop(LoopConfig::new("zero", 0), |_| Control::Stop).unwrap_err();
    assert!(err.to_string().contains("period_ns = 0"), "{err}");
}

#[test]
fn long_names_are_cut_for_the_os_thread_but_kept_in_reports() {
    let name = "a-rather-long-loop-name-über-15-bytes";
    let (tx, rx) = mpsc::channel();
    let handle = spawn_loop(LoopConfig::new(name, PERIOD_NS), move |_| {
        let _ = tx.send(std::thread::current().name().map(str::to_string));
        Control::Stop
    })
    .unwrap();
    let summary = handle.join().unwrap();
    let os_name = rx.recv().unwrap().unwrap();
    assert!(
        os_name.len() <= 15 && name.starts_with(&os_name),
        "{os_name}"
    );
    assert_eq!(summary.stats.name, name);
    assert_eq!(summary.status.loop_name, name);
}

/// Whatever the privileges, the status must agree with what the kernel says
/// from inside the loop thread, and the loop must run.
#[test]
fn fifo_and_pinning_status_match_the_kernel() {
    let rt = RtRequest {
        fifo_priority: Some(10),
        lock_memory: false,
        cpu: Some(0),
        cpu_dma_latency_us: Some(0),
    };
    let (tx, rx) = mpsc::channel();
    let handle = spawn_loop(
        LoopConfig::new("rtcheck", PERIOD_NS).with_rt(rt),
        move |t| {
            let _ = tx.send((
                sys::current_scheduling().unwrap(),
                sys::current_cpus().unwrap(),
            ));
            if t.index == 2 {
                Control::Stop
            } else {
                Control::Continue
            }
        },
    )
    .unwrap();
    let status = handle.rt_status().clone();
    println!("{status}");
    let summary = handle.join().unwrap();
    assert_eq!(summary.stats.ticks, 3);
    let ((policy, priority), cpus) = rx.recv().unwrap();
    assert_eq!(
        (status.observed.policy, status.observed.priority),
        (policy, priority)
    );
    assert_eq!(status.observed.cpus, cpus);
    assert_eq!(status.timer_slack, Grant::Granted);
    // Linux >= 6.7 gives real-time threads zero slack; others keep our 1 ns.
    let slack = status.observed.timer_slack_ns.unwrap();
    if policy == Policy::Fifo {
        assert!(slack <= 1, "{status}");
    } else {
        assert_eq!(slack, 1, "{status}");
    }
    match &status.fifo {
        Grant::Granted => assert_eq!((policy, priority), (Policy::Fifo, 10)),
        Grant::Denied(d) => {
            assert_eq!(d.errno_name, "EPERM", "{d}");
            assert_eq!(policy, Policy::Other);
        }
        Grant::NotRequested => panic!("FIFO was requested"),
    }
    match &status.cpu_dma_latency {
        Grant::Granted => assert_eq!(status.observed.cpu_dma_latency_us, Some(0)),
        Grant::Denied(d) => assert!(
            ["EACCES", "EPERM", "ENOENT"].contains(&d.errno_name.as_str()),
            "{d}"
        ),
        Grant::NotRequested => panic!("cpu_dma_latency was requested"),
    }
    match &status.cpu {
        Grant::Granted => assert_eq!(cpus, vec![0]),
        Grant::Denied(d) => assert!(!cpus.is_empty(), "{d}"),
        Grant::NotRequested => panic!("pinning was requested"),
    }
}
