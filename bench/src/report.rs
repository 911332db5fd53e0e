//! The bench's results: [`BenchReport`] (serde, for JSON) and its terminal
//! table.
//!
//! Ratios are computed only here, in the constructors [`WakeCase::new`] and
//! [`BusCase::new`], from the measured distributions they are given; nothing
//! in a report is a constant.

use std::fmt::Write as _;

use palanquin_rt::{Distribution, RtStatus, TimingReport};
use serde::{Deserialize, Serialize};

use crate::bus::BusPath;
use crate::compare::Ratios;
use crate::options::BenchOptions;

/// The machine the numbers were measured on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Host {
    /// Kernel release (`/proc/sys/kernel/osrelease`).
    pub kernel: String,
    /// CPUs this process may use.
    pub cpus: usize,
    /// Effective user id (0: root, so SCHED_FIFO and PM QoS are allowed).
    pub euid: u32,
}

/// Wake latency of our loop and of cyclictest in one condition.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WakeCase {
    /// Seconds each side ran.
    pub seconds: f64,
    /// Our loop (palanquin-rt `spawn_loop`, empty callback).
    pub ours: TimingReport,
    /// What our loop asked for and got.
    pub rt_status: RtStatus,
    /// cyclictest with the same settings (`None` when it did not run).
    pub cyclictest: Option<TimingReport>,
    /// The cyclictest command line (JSON path elided).
    pub cyclictest_command: Option<String>,
    /// Why cyclictest gave no numbers, when it did not.
    pub cyclictest_error: Option<String>,
    /// `ours / cyclictest` wake latency per percentile.
    pub ratio: Option<Ratios>,
}

impl WakeCase {
    /// A case from its measurements; the ratio is computed from them.
    pub fn new(
        seconds: f64,
        ours: TimingReport,
        rt_status: RtStatus,
        cyclictest: Result<TimingReport, String>,
        cyclictest_command: Option<String>,
    ) -> Self {
        let (cyclictest, cyclictest_error) = match cyclictest {
            Ok(r) => (Some(r), None),
            Err(e) => (None, Some(e)),
        };
        let ratio = cyclictest
            .as_ref()
            .map(|c| Ratios::of(&ours.wake_latency, &c.wake_latency));
        Self {
            seconds,
            ours,
            rt_status,
            cyclictest,
            cyclictest_command,
            cyclictest_error,
            ratio,
        }
    }
}

/// Team bus one-way latency through the link layer (receivers on std threads,
/// and as tasks of the IO runtime) and over bare UDP.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BusCase {
    /// Samples in each Plan sent.
    pub plan_samples: usize,
    /// Time between two pings, µs.
    pub ping_period_us: u64,
    /// Sealed, sent, received, verified and decoded by proto's link layer,
    /// each side's receiver a std thread beside its IO runtime (the daemons'
    /// default).
    pub link: BusPath,
    /// The same with each side's receiver a task of its IO runtime (the
    /// daemons' `--io tasks`).
    pub link_io_tasks: BusPath,
    /// `send_to` / `recv_from` of raw bytes of the same size.
    pub bare: BusPath,
    /// `link / bare` one-way latency per percentile.
    pub ratio: Ratios,
    /// `link_io_tasks / link` one-way latency per percentile: receivers as
    /// tasks against receiver threads (above 1: tasks are slower).
    pub io_ratio: Ratios,
    /// `link_io_tasks / link` wake latency of the pinger's loop, which ran
    /// beside those receivers, per percentile.
    pub io_wake_ratio: Ratios,
    /// CPU cost of one seal + verify of the same Plan in-process (no IO), ns:
    /// what the link adds to a one-way trip by computing.
    pub codec: Distribution,
}

impl BusCase {
    /// A case from its measurements; the ratio is computed from them.
    pub fn new(
        plan_samples: usize,
        ping_period_us: u64,
        link: BusPath,
        link_io_tasks: BusPath,
        bare: BusPath,
        codec: Distribution,
    ) -> Self {
        let ratio = Ratios::of(&link.one_way, &bare.one_way);
        let io_ratio = Ratios::of(&link_io_tasks.one_way, &link.one_way);
        let io_wake_ratio = Ratios::of(&link_io_tasks.loop_wake, &link.loop_wake);
        Self {
            plan_samples,
            ping_period_us,
            link,
            link_io_tasks,
            bare,
            ratio,
            io_ratio,
            io_wake_ratio,
            codec,
        }
    }
}

/// Everything measured under one load level.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Condition {
    /// CPU-bound load workers running during the measurements (0: idle).
    pub load: usize,
    /// The system's 1-minute load average just before (other processes
    /// count: "idle" means no load workers of ours, not an idle machine).
    pub loadavg_before: Option<f64>,
    /// Wake latency.
    pub wake: WakeCase,
    /// Bus latency.
    pub bus: BusCase,
}

impl Condition {
    /// `idle` or `load N`.
    pub fn label(&self) -> String {
        if self.load == 0 {
            "idle".into()
        } else {
            format!("load {}", self.load)
        }
    }
}

/// The result of one `palanquin bench` run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BenchReport {
    /// The options it ran with.
    pub options: BenchOptions,
    /// Where it ran.
    pub host: Host,
    /// Idle first, then under load (when `options.load > 0`).
    pub conditions: Vec<Condition>,
    /// What could not be measured as asked and why (missing cyclictest,
    /// refused SCHED_FIFO, lost pings, ...).
    pub notes: Vec<String>,
}

fn us(ns: u64) -> String {
    format!("{:.1}", ns as f64 / 1e3)
}

fn times(r: Option<f64>) -> String {
    match r {
        Some(r) => format!("{r:.2}x"),
        None => "-".into(),
    }
}

fn dist_cells(d: &Distribution) -> [String; 4] {
    [us(d.p50_ns), us(d.p99_ns), us(d.p999_ns), us(d.max_ns)]
}

const HEAD: [&str; 4] = ["p50", "p99", "p99.9", "max"];

impl BenchReport {
    /// The scheduling our loops ran with, as the kernel reported it.
    pub fn policy(&self) -> String {
        match self.conditions.first() {
            Some(c) => {
                let o = &c.wake.rt_status.observed;
                if o.priority > 0 {
                    format!("{} {}", o.policy, o.priority)
                } else {
                    o.policy.to_string()
                }
            }
            None => "-".into(),
        }
    }

    /// The JSON document (pretty-printed).
    pub fn to_json(&self) -> String {
        // Plain data with string keys: serialising cannot fail.
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// One line per condition with the ratios, for a README or a log.
    pub fn summary_lines(&self) -> Vec<String> {
        self.conditions
            .iter()
            .map(|c| {
                let wake = match &c.wake.ratio {
                    Some(r) => format!(
                        "wake latency vs cyclictest p50 {} p99 {} p99.9 {}",
                        times(r.p50),
                        times(r.p99),
                        times(r.p999)
                    ),
                    None => "wake latency: no cyclictest baseline".into(),
                };
                let (r, io, w) = (&c.bus.ratio, &c.bus.io_ratio, &c.bus.io_wake_ratio);
                format!(
                    "{}, {}: {wake}; bus one-way vs bare UDP p50 {} p99 {} p99.9 {}; \
                     receivers as IO tasks vs threads: bus one-way p50 {} p99 {} p99.9 {}, \
                     loop wake beside them p50 {} p99 {} p99.9 {}",
                    c.label(),
                    self.policy(),
                    times(r.p50),
                    times(r.p99),
                    times(r.p999),
                    times(io.p50),
                    times(io.p99),
                    times(io.p999),
                    times(w.p50),
                    times(w.p99),
                    times(w.p999)
                )
            })
            .collect()
    }

    /// The terminal table: both cases per condition, times in µs, the
    /// ratios, and the notes.
    pub fn table(&self) -> String {
        let mut out = String::new();
        let o = &self.options;
        let bytes = self
            .conditions
            .first()
            .map_or(0, |c| c.bus.link.datagram_bytes);
        let _ = writeln!(
            out,
            "palanquin bench: kernel {}, {} CPUs, period {} µs, {}",
            self.host.kernel,
            self.host.cpus,
            o.period_us,
            self.policy()
        );
        let background: Vec<String> = self
            .conditions
            .iter()
            .map(|c| match c.loadavg_before {
                Some(l) => format!("{} (1-min load average before: {l:.2})", c.label()),
                None => c.label(),
            })
            .collect();
        let _ = writeln!(
            out,
            "conditions: {}; {} round(s) per case, ours and baseline alternating",
            background.join(", "),
            o.rounds
        );
        let _ = writeln!(out);
        let _ = writeln!(out, "Wake latency (woke - deadline), µs");
        let _ = writeln!(
            out,
            "{:<10} {:<14} {:>8} {:>8} {:>8} {:>8} {:>9} {:>7}",
            "condition", "source", "count", HEAD[0], HEAD[1], HEAD[2], HEAD[3], "missed"
        );
        for c in &self.conditions {
            let label = c.label();
            let w = &c.wake;
            let mut row = |source: &str, r: &TimingReport| {
                let [a, b, d, m] = dist_cells(&r.wake_latency);
                let _ = writeln!(
                    out,
                    "{label:<10} {source:<14} {:>8} {a:>8} {b:>8} {d:>8} {m:>9} {:>7}",
                    r.ticks, r.missed
                );
            };
            row("palanquin-rt", &w.ours);
            match &w.cyclictest {
                Some(ct) => row("cyclictest", ct),
                None => {
                    let why = w.cyclictest_error.as_deref().unwrap_or("not run");
                    let why: String = why.chars().take(60).collect();
                    let _ = writeln!(out, "{label:<10} {:<14} (none: {why})", "cyclictest");
                }
            }
            if let Some(r) = &w.ratio {
                let [a, b, d, m] = r.as_array().map(times);
                let _ = writeln!(
                    out,
                    "{label:<10} {:<14} {:>8} {a:>8} {b:>8} {d:>8} {m:>9}",
                    "ratio", ""
                );
            }
        }
        let _ = writeln!(out);
        let period = self
            .conditions
            .first()
            .map_or(o.period_us, |c| c.bus.ping_period_us);
        let receivers = match o.bus_rx_priority {
            Some(p) => format!("SCHED_FIFO {p}"),
            None => "SCHED_OTHER".into(),
        };
        let _ = writeln!(
            out,
            "Team bus one-way latency (round trip / 2), µs, {bytes}-byte datagrams, one ping per {period} µs, receivers {receivers}"
        );
        let _ = writeln!(
            out,
            "{:<10} {:<14} {:>8} {:>8} {:>8} {:>8} {:>9} {:>7}",
            "condition", "path", "pongs", HEAD[0], HEAD[1], HEAD[2], HEAD[3], "lost"
        );
        for c in &self.conditions {
            let label = c.label();
            for (path, p) in [
                ("link, rx thr", &c.bus.link),
                ("link, IO task", &c.bus.link_io_tasks),
                ("bare UDP", &c.bus.bare),
            ] {
                let [a, b, d, m] = dist_cells(&p.one_way);
                let _ = writeln!(
                    out,
                    "{label:<10} {path:<14} {:>8} {a:>8} {b:>8} {d:>8} {m:>9} {:>7}",
                    p.received, p.lost
                );
            }
            for (what, r) in [("ratio", &c.bus.ratio), ("tasks/threads", &c.bus.io_ratio)] {
                let [a, b, d, m] = r.as_array().map(times);
                let _ = writeln!(
                    out,
                    "{label:<10} {what:<14} {:>8} {a:>8} {b:>8} {d:>8} {m:>9}",
                    ""
                );
            }
            let [a, b, d, m] = dist_cells(&c.bus.codec);
            let _ = writeln!(
                out,
                "{label:<10} {:<14} {:>8} {a:>8} {b:>8} {d:>8} {m:>9}",
                "seal+verify", c.bus.codec.count
            );
        }
        let _ = writeln!(out);
        let _ = writeln!(
            out,
            "Pinger loop wake latency during the bus case (the loop beside its receivers), µs"
        );
        let _ = writeln!(
            out,
            "{:<10} {:<14} {:>8} {:>8} {:>8} {:>8} {:>9}",
            "condition", "receivers", "ticks", HEAD[0], HEAD[1], HEAD[2], HEAD[3]
        );
        for c in &self.conditions {
            let label = c.label();
            for (path, p) in [("threads", &c.bus.link), ("IO tasks", &c.bus.link_io_tasks)] {
                let [a, b, d, m] = dist_cells(&p.loop_wake);
                let _ = writeln!(
                    out,
                    "{label:<10} {path:<14} {:>8} {a:>8} {b:>8} {d:>8} {m:>9}",
                    p.loop_wake.count
                );
            }
            let [a, b, d, m] = c.bus.io_wake_ratio.as_array().map(times);
            let _ = writeln!(
                out,
                "{label:<10} {:<14} {:>8} {a:>8} {b:>8} {d:>8} {m:>9}",
                "tasks/threads", ""
            );
        }
        let _ = writeln!(out);
        let _ = writeln!(
            out,
            "ratio = ours / baseline (above 1: slower than the floor). cyclictest truncates to whole µs."
        );
        let _ = writeln!(
            out,
            "tasks/threads = receivers as IO-runtime tasks (--io tasks) / on std threads (the daemons' default), same run."
        );
        let _ = writeln!(
            out,
            "seal+verify = CPU time of one seal + verify of the same Plan in-process, no IO: the link's share of a one-way trip."
        );
        for n in &self.notes {
            let _ = writeln!(out, "note: {n}");
        }
        out
    }
}
