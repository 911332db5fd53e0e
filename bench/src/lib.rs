//! # palanquin-bench
//!
//! `palanquin bench`: the control timing and bus latency of palanquin's
//! daemons, measured against their floors on the same machine in one run.
//!
//! For each condition (idle, then under `load` CPU-bound workers), back to
//! back so the ratios compare like with like:
//! 1. **Wake latency** of the daemons' loop runner ([`palanquin_rt::spawn_loop`]
//!    at `period_us`) against Debian's cyclictest at the same interval,
//!    policy and priority ([`wake`]).
//! 2. **Team bus one-way latency**: a ping-pong over loopback through proto's
//!    link layer (seal, send, receive, verify, decode, reply) against a bare
//!    UDP ping-pong of the same datagram size ([`bus`]); the link twice, with
//!    its receivers on std threads (the daemons' default) and as tasks of the
//!    IO runtime (`--io tasks`), compared in the same run: one-way latency and
//!    the wake latency of the pinger's loop running beside those receivers.
//!
//! Guarantees: every number in a [`BenchReport`] is measured in that run
//! (ratios are computed from the measured distributions, [`compare`]); a
//! missing cyclictest or a refused SCHED_FIFO / mlockall does not fail the
//! run but is said in [`BenchReport::notes`]; background load is
//! deterministic and always stopped ([`load`]); bad options are refused
//! before anything starts, naming the option ([`options`]).
//!
//! ```no_run
//! use palanquin_bench::{BenchOptions, run};
//!
//! let opts = BenchOptions { load: 2, rt_priority: Some(80), ..BenchOptions::default() };
//! let report = run(&opts, &mut |line| eprintln!("{line}"))?;
//! println!("{}", report.table());
//! std::fs::write("bench.json", report.to_json())?;
//! # Ok::<(), anyhow::Error>(())
//! ```

pub mod args;
pub mod bus;
pub mod compare;
pub mod load;
pub mod options;
pub mod report;
pub mod wake;

pub use bus::BusPath;
pub use compare::Ratios;
pub use load::Load;
pub use options::{BenchOptions, OptionError};
pub use report::{BenchReport, BusCase, Condition, Host, WakeCase};

use palanquin_proto::link::Receivers;
use palanquin_rt::{CyclictestError, LoopConfig, RtRequest, RtStatus, TimingReport};

/// Adds `note` unless it is already there.
fn note(notes: &mut Vec<String>, note: String) {
    if !notes.contains(&note) {
        notes.push(note);
    }
}

/// Notes for every real-time request the OS refused.
fn note_denials(notes: &mut Vec<String>, status: &RtStatus) {
    for (what, denial) in status.denials() {
        note(
            notes,
            format!("{what} refused; the bench's loops ran without it: {denial}"),
        );
    }
}

/// A note when the bus receivers could not get SCHED_FIFO.
fn note_rx_refusal(notes: &mut Vec<String>, refused: Option<String>) {
    if let Some(why) = refused {
        note(
            notes,
            format!("bus_rx_priority refused; the bus receivers ran SCHED_OTHER: {why}"),
        );
    }
}

fn host() -> Host {
    Host {
        kernel: std::fs::read_to_string("/proc/sys/kernel/osrelease")
            .map(|s| s.trim().to_string())
            .unwrap_or_else(|e| format!("unknown ({e})")),
        cpus: std::thread::available_parallelism().map_or(0, |n| n.get()),
        euid: palanquin_rt::sys::effective_uid(),
    }
}

/// The 1-minute load average (`/proc/loadavg`), to show how idle "idle" was.
fn loadavg_1min() -> Option<f64> {
    std::fs::read_to_string("/proc/loadavg")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// Merges `more` into `acc` (the first round initialises it).
fn merge_into<T>(acc: &mut Option<T>, more: T, merge: impl FnOnce(&mut T, &T)) {
    match acc {
        Some(a) => merge(a, &more),
        None => *acc = Some(more),
    }
}

/// Runs every case of `opts`, calling `progress` with a line before each
/// measurement. Blocks for about `(1 + (load > 0)) * (2 * wake seconds +
/// 3 * round_trips * period)`.
pub fn run(opts: &BenchOptions, progress: &mut dyn FnMut(&str)) -> anyhow::Result<BenchReport> {
    opts.validate()?;
    let (plan, datagram_bytes) = bus::plan_for_datagram(opts.datagram_bytes)?;
    let rt = RtRequest {
        fifo_priority: opts.rt_priority,
        lock_memory: opts.rt_priority.is_some(),
        cpu: None,
        cpu_dma_latency_us: opts.cpu_dma_latency_us,
    };
    let wake_config = LoopConfig::new("bench-wake", opts.period_ns()).with_rt(rt.clone());
    let ping_config = LoopConfig::new("bench-ping", opts.period_ns()).with_rt(rt);
    wake_config.validate()?;
    let round_seconds = opts.wake_round_seconds();
    let ticks = opts.wake_round_ticks();
    let rounds = opts.rounds;
    let mut notes = Vec::new();
    let mut cyclictest = opts.cyclictest.clone();
    if cyclictest.is_none() {
        note(
            &mut notes,
            "cyclictest baseline skipped (not requested)".into(),
        );
    }
    let mut conditions = Vec::new();
    let loads = std::iter::once(0).chain((opts.load > 0).then_some(opts.load));
    for load in loads {
        let label = if load == 0 {
            "idle".to_string()
        } else {
            format!("load {load}")
        };
        let loadavg_before = loadavg_1min();
        let _load = load::Load::start(load)?;

        // Wake latency: ours and cyclictest alternately, `rounds` times. A
        // failing cyclictest is not retried in this condition, and its
        // earlier rounds are dropped: a partial baseline is not like with like.
        let mut ours = None;
        let mut status = None;
        let mut floor: Option<palanquin_rt::CyclictestSamples> = None;
        let mut floor_error = None;
        let mut command = None;
        let mut program = cyclictest.clone();
        for round in 1..=rounds {
            progress(&format!(
                "{label}: wake latency, round {round}/{rounds}: palanquin-rt loop, {round_seconds} s at {} µs",
                opts.period_us
            ));
            let (stats, s) = wake::measure_loop(wake_config.clone(), ticks)?;
            note_denials(&mut notes, &s);
            merge_into(&mut ours, stats, |a, b| a.merge_run(b));
            if let Some(path) = &program {
                progress(&format!(
                    "{label}: wake latency, round {round}/{rounds}: cyclictest, {round_seconds} s"
                ));
                let granted = wake::as_granted(&wake_config, &s);
                if granted != wake_config {
                    note(
                        &mut notes,
                        "cyclictest ran with only what our loop was granted (refused requests dropped), to compare like with like".into(),
                    );
                }
                let (cmd, result) = wake::measure_cyclictest(&granted, round_seconds as u64, path);
                command = Some(cmd);
                match result {
                    Ok(samples) => merge_into(&mut floor, samples, |a, b| a.merge(b)),
                    Err(e) => {
                        note(
                            &mut notes,
                            format!("cyclictest gave no numbers ({label}): {e}"),
                        );
                        if matches!(e, CyclictestError::NotInstalled { .. }) {
                            // It will not appear later in the run either.
                            cyclictest = None;
                        }
                        floor_error = Some(e.to_string());
                        floor = None;
                        program = None;
                    }
                }
            }
            status = Some(s);
        }
        let (Some(ours), Some(status)) = (ours, status) else {
            anyhow::bail!("no wake-latency round ran");
        };
        let floor = match (floor, floor_error) {
            (Some(f), None) => Ok(f.report()),
            (_, Some(e)) => Err(e),
            (None, None) => Err("not run".to_string()),
        };
        let wake = WakeCase::new(
            round_seconds * rounds as f64,
            TimingReport::from_stats(&ours),
            status,
            floor,
            command,
        );

        // Bus: the link with each receiver kind, and bare, alternately,
        // `rounds` times; the two receiver kinds swap order every round so
        // neither always runs first.
        let mut link = bus::PathSamples::default();
        let mut link_tasks = bus::PathSamples::default();
        let mut bare = bus::PathSamples::default();
        for round in 0..rounds {
            let n = opts.round_trips_in(round);
            let kinds = if round % 2 == 0 {
                [Receivers::Threads, Receivers::Tasks]
            } else {
                [Receivers::Tasks, Receivers::Threads]
            };
            for kind in kinds {
                let what = match kind {
                    Receivers::Threads => "link layer, receivers on std threads",
                    Receivers::Tasks => "link layer, receivers as IO-runtime tasks",
                };
                progress(&format!(
                    "{label}: team bus, round {}/{rounds}: {what}, {n} round trips of {datagram_bytes} B",
                    round + 1
                ));
                let ((l, s), refused) = bus::with_policy(opts.bus_rx_priority, || {
                    bus::ping_pong_link(ping_config.clone(), plan, n, kind)
                })?;
                note_denials(&mut notes, &s);
                note_rx_refusal(&mut notes, refused);
                match kind {
                    Receivers::Threads => link.merge(&l),
                    Receivers::Tasks => link_tasks.merge(&l),
                }
            }
            progress(&format!(
                "{label}: team bus, round {}/{rounds}: bare UDP, {n} round trips of {datagram_bytes} B",
                round + 1
            ));
            let ((b, s), refused) = bus::with_policy(opts.bus_rx_priority, || {
                bus::ping_pong_bare(ping_config.clone(), datagram_bytes, n)
            })?;
            note_denials(&mut notes, &s);
            note_rx_refusal(&mut notes, refused);
            bare.merge(&b);
        }
        let (link, link_tasks, bare) = (
            link.path(datagram_bytes),
            link_tasks.path(datagram_bytes),
            bare.path(datagram_bytes),
        );
        for (path, p) in [
            ("link (receiver threads)", &link),
            ("link (IO-runtime tasks)", &link_tasks),
            ("bare UDP", &bare),
        ] {
            if p.lost > 0 {
                note(
                    &mut notes,
                    format!(
                        "{label}: {} of {} pings on the {path} path got no pong ({} refused by the verifiers)",
                        p.lost, p.sent, p.rejected
                    ),
                );
            }
        }
        progress(&format!(
            "{label}: team bus, seal + verify cost in-process, {} iterations",
            bus::CODEC_ITERATIONS
        ));
        let codec = bus::codec_cost(plan, bus::CODEC_ITERATIONS)?.path(datagram_bytes);
        let bus = BusCase::new(
            plan.samples.len(),
            opts.period_us,
            link,
            link_tasks,
            bare,
            codec.one_way,
        );
        conditions.push(Condition {
            load,
            loadavg_before,
            wake,
            bus,
        });
    }
    Ok(BenchReport {
        options: opts.clone(),
        host: host(),
        conditions,
        notes,
    })
}
