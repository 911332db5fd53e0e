//! `palanquin run` as the team grows (issue 13): N = 8, 16, 32 and 64 robots march a short
//! straight course as real daemons on loopback (N robotd and the plant: no object, no arms, so
//! no arm-fw; unicast fan-out, no netsim), and in the same run cyclictest measures the floor at
//! each loop's period (the robotd's and the plant's) with the daemons' policy and priority.
//!
//! For every N it prints, per kind of daemon: CPU used (from `run.json`'s `cpu_s`, over the
//! run's wall time), every loop's wake latency (the worst daemon of the kind by p99, and the
//! median one) against cyclictest's, and deadlines missed; then the team bus's datagrams per
//! second (per member and in total, from the summary's links over the plant time). A summary
//! table with one row per N ends the output, with the goal: 64 robotd and the plant on 2 cores,
//! no missed robotd deadline, robotd wake p99 at most 2x cyclictest's. Missed deadlines are
//! counted alike for both (a wake more than k periods late skips k deadlines).
//!
//! Each run also reports the whole machine's busy share from `/proc/stat` against what the team
//! used, with the hypervisor's steal time: on a shared VM the floor moves with the neighbours,
//! which is why cyclictest runs in the same run and not before or after it.
//!
//! With SCHED_FIFO allowed (root, CAP_SYS_NICE or RLIMIT_RTPRIO) every daemon runs with
//! `--rt 80` (`palanquin run --rt`'s default: SCHED_FIFO 80 and mlockall) and cyclictest at the
//! same; otherwise, or with `--no-rt`, everything runs SCHED_OTHER. The header says which.
//!
//! cyclictest starts once every daemon runs, for the whole seconds of plant time the same
//! scenario takes in `palanquin sim` (measured first, in-process), so it ends before the team
//! does; the header gives its window against the run's.
//!
//! ```text
//! cargo build --release --workspace --bins      # the daemons, beside the bench
//! cargo bench -p palanquin-cli --bench run_scale [-- [--no-rt] N...]
//! ```
//!
//! Timing is only meaningful on an otherwise quiet machine: run nothing heavy beside it.

mod common;

use palanquin_cli::run::{self, Progress, RunOptions, RunResult};
use palanquin_cli::{sim, team};
use palanquin_report::record::TimingRow;
use palanquin_rt::{CyclictestError, CyclictestSamples, LoopConfig, RtRequest, TimingReport};
use std::path::Path;
use std::thread::JoinHandle;
use std::time::Instant;

/// The course: 4 m straight ahead; success after 3.5 m (about 18 s of plant time).
const COURSE: &[[f64; 2]] = &[[4.0, 0.0]];
const MIN_DISTANCE_M: f64 = 3.5;
/// `palanquin run --rt`'s default priority.
const RT_PRIORITY: u8 = 80;
/// Above the ephemeral range and the process tests' blocks (20000 + 500 k, k < 80).
const BASE_PORT: u16 = 61_000;
const SEED: u64 = 1;

/// One cyclictest running beside the team: its command line and its result.
type Floor = JoinHandle<(String, Result<CyclictestSamples, CyclictestError>)>;

/// Starts cyclictest at `period_ns` for `seconds`, with the daemons' policy and priority.
fn start_floor(period_ns: u64, rt: Option<u8>, seconds: u64) -> Floor {
    let mut config = LoopConfig::new("cyclictest", period_ns);
    if let Some(p) = rt {
        config = config.with_rt(RtRequest::fifo(p));
    }
    std::thread::spawn(move || {
        palanquin_bench::wake::measure_cyclictest(&config, seconds, Path::new("cyclictest"))
    })
}

/// A daemon kind's figures in one run.
struct Kind {
    label: String,
    /// Every daemon's wake latency row.
    wake: Vec<TimingRow>,
    /// Every daemon's CPU time, s (those read).
    cpu_s: Vec<f64>,
    /// Daemons of the kind.
    count: usize,
    /// cyclictest at the kind's period, or why there is none.
    floor: Result<TimingReport, String>,
}

impl Kind {
    /// Wake rows sorted by p99: (worst, median).
    fn worst_and_median(&self) -> Option<(&TimingRow, &TimingRow)> {
        let mut v: Vec<&TimingRow> = self.wake.iter().collect();
        v.sort_by(|a, b| a.p99_s.total_cmp(&b.p99_s));
        Some((*v.last()?, v[v.len() / 2]))
    }

    fn missed(&self) -> (u64, u64) {
        let m = self.wake.iter().map(|r| r.missed.unwrap_or(0));
        (m.clone().sum(), m.max().unwrap_or(0))
    }

    fn cpu_sum_s(&self) -> f64 {
        self.cpu_s.iter().sum()
    }

    /// p99 ours / cyclictest's for the worst and the median daemon.
    fn ratios(&self) -> Option<(f64, f64)> {
        let (w, m) = self.worst_and_median()?;
        let f = self.floor.as_ref().ok()?.wake_latency.p99_ns as f64 * 1e-9;
        (f > 0.0).then(|| (w.p99_s / f, m.p99_s / f))
    }
}

fn us(s: f64) -> String {
    format!("{:.0}", s * 1e6)
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("-".into(), |v| format!("{v:.digits$}"))
}

/// The machine's CPU time so far, `/proc/stat`'s `cpu` line in clock ticks: user, nice,
/// system, idle, iowait, irq, softirq, steal.
fn machine_ticks() -> Option<[u64; 8]> {
    let text = std::fs::read_to_string("/proc/stat").ok()?;
    let f: Vec<u64> = text
        .lines()
        .next()?
        .strip_prefix("cpu ")?
        .split_whitespace()
        .take(8)
        .map(|x| x.parse().ok())
        .collect::<Option<_>>()?;
    f.try_into().ok()
}

/// The machine's use between two readings: busy % of all cores, and its parts.
fn machine_use(a: [u64; 8], b: [u64; 8]) -> (f64, String) {
    let d: Vec<f64> = a
        .iter()
        .zip(b)
        .map(|(a, b)| b.saturating_sub(*a) as f64)
        .collect();
    let all = d.iter().sum::<f64>().max(1.0);
    let pct = |v: f64| 100.0 * v / all;
    let busy = d[0] + d[1] + d[2] + d[5] + d[6] + d[7];
    let parts = format!(
        "user {:.0} %, system {:.0} %, irq and softirq {:.0} %, steal {:.0} %",
        pct(d[0] + d[1]),
        pct(d[2]),
        pct(d[5] + d[6]),
        pct(d[7])
    );
    (pct(busy), parts)
}

/// UDP datagrams the kernel dropped so far because a socket's receive buffer was full
/// (`/proc/net/snmp`, `Udp: RcvbufErrors`; machine-wide).
fn rcvbuf_errors() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/net/snmp").ok()?;
    let mut udp = text.lines().filter(|l| l.starts_with("Udp: "));
    let (names, values) = (udp.next()?, udp.next()?);
    let at = names.split_whitespace().position(|n| n == "RcvbufErrors")?;
    values.split_whitespace().nth(at)?.parse().ok()
}

/// Daemons whose log shows a refused real-time request.
fn denied(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| e.path().extension().is_some_and(|x| x == "log"))
        .filter(|e| {
            std::fs::read_to_string(e.path()).is_ok_and(|t| t.lines().any(|l| l.contains("DENIED")))
        })
        .map(|e| {
            e.file_name()
                .to_string_lossy()
                .trim_end_matches(".log")
                .to_string()
        })
        .collect();
    v.sort();
    v
}

fn main() {
    // `cargo bench` passes `--bench`; numbers pick team sizes.
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut sizes: Vec<usize> = args.iter().filter_map(|a| a.parse().ok()).collect();
    if sizes.is_empty() {
        sizes = vec![8, 16, 32, 64];
    }
    let bins = common::bin_dir();
    let missing: Vec<&str> = ["plant", "robotd"]
        .into_iter()
        .filter(|p| !bins.join(p).is_file())
        .collect();
    if !missing.is_empty() {
        eprintln!(
            "run_scale: {} not found in {}: build the daemons first with\n    \
             cargo build --release --workspace --bins\n(with the same CARGO_TARGET_DIR as this \
             bench)",
            missing.join(" and "),
            bins.display()
        );
        std::process::exit(2);
    }
    let rt = (!args.iter().any(|a| a == "--no-rt") && palanquin_rt::sys::may_use_fifo())
        .then_some(RT_PRIORITY);
    let policy = match rt {
        Some(p) => {
            format!("every daemon and cyclictest at SCHED_FIFO {p} with mlockall (--rt {p})")
        }
        None => "every daemon and cyclictest at SCHED_OTHER (no --rt)".into(),
    };
    let cores = palanquin_rt::sys::configured_cpus();
    println!(
        "`palanquin run` at scale: {policy}; {cores} CPUs; daemons from {}\n",
        bins.display()
    );

    let mut summary = Vec::new();
    for n in sizes {
        match one(n, rt, &bins, cores) {
            Ok(row) => summary.push(row),
            Err(e) => {
                println!("N = {n}: {e:#}\n");
                summary.push(format!("| {n} | error: {e} | | | | | | | | | |"));
            }
        }
    }
    println!("#### Summary\n");
    println!(
        "| N | run | CPU % of one core: robotd sum / plant / collector | busy % of {cores} cores: \
         ours / machine | robotd wake p99 µs, worst (median) / cyclictest | ratio | plant wake \
         p99 µs / cyclictest | ratio | missed: robotd / plant | bus datagrams/s | goal |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    for line in summary {
        println!("{line}");
    }
}

/// Runs a team of `n` once and prints its tables; returns its summary row.
fn one(n: usize, rt: Option<u8>, bins: &Path, cores: usize) -> anyhow::Result<String> {
    let dir = std::env::temp_dir().join(format!("palanquin-run-scale-{n}"));
    let _ = std::fs::remove_dir_all(&dir);
    let scn = common::march_scenario(&dir, n, COURSE, MIN_DISTANCE_M);
    let t = team::build(&scn, SEED)?;
    let robotd_ns = (1e9 / scn.sim.control_rate_hz).round() as u64;
    let plant_ns = (1e9 / t.world.physics_rate_hz).round() as u64;
    let leader = t.leader + 1;
    // How long the task takes, for cyclictest's window.
    let sim_s = sim::run(&scn, SEED, &mut |_| {})?.summary.duration_s;
    let window_s = (sim_s.floor() as u64).saturating_sub(1).max(1);

    let opts = RunOptions {
        out: dir.join("run"),
        seed: SEED,
        via_netsim: false,
        rt,
        load: 0,
        base_port: BASE_PORT,
        bin_dir: Some(bins.to_path_buf()),
        multicast: None,
        containers: None,
        record: false,
        scenario_file: None,
    };
    let mut floors: Option<(Instant, Floor, Floor)> = None;
    let self_cpu0 = run::cpu_seconds(std::process::id());
    let machine0 = machine_ticks();
    let rcvbuf0 = rcvbuf_errors();
    let wall = Instant::now();
    // The first progress call comes once every daemon has been started.
    let result = run::run(&scn, &opts, &mut |_: &Progress| {
        if floors.is_none() {
            floors = Some((
                Instant::now(),
                start_floor(robotd_ns, rt, window_s),
                start_floor(plant_ns, rt, window_s),
            ));
        }
    });
    let run_end = Instant::now();
    // The whole machine's busy share over the run, to tell other load apart from ours.
    let machine = machine0
        .zip(machine_ticks())
        .map(|(a, b)| machine_use(a, b));
    let machine_pct = machine.as_ref().map(|m| m.0);
    let rcvbuf = rcvbuf_errors()
        .zip(rcvbuf0)
        .map(|(b, a)| b.saturating_sub(a));
    let wall_s = run_end.duration_since(wall).as_secs_f64();
    let collector_cpu_s = run::cpu_seconds(std::process::id())
        .zip(self_cpu0)
        .map(|(b, a)| b - a);
    let (floor_started, floor_robotd, floor_plant) = match floors {
        Some((at, r, p)) => {
            let join = |h: Floor| {
                let (cmd, r) = h.join().expect("cyclictest thread");
                r.map(|s| s.report())
                    .map_err(|e| e.to_string())
                    .map(|r| (cmd, r))
            };
            (Some(at), join(r), join(p))
        }
        None => (None, Err("not started".into()), Err("not started".into())),
    };
    let RunResult { record, file } = result?;
    let s = &record.summary;

    let kind = |label: String, is: &dyn Fn(&str) -> bool, floor| {
        let mut k = Kind {
            label,
            wake: file
                .timing
                .iter()
                .filter(|r| r.what == "wake latency" && is(&r.daemon))
                .cloned()
                .collect(),
            cpu_s: file
                .processes
                .iter()
                .filter(|p| is(&p.name))
                .filter_map(|p| p.cpu_s)
                .collect(),
            count: file.processes.iter().filter(|p| is(&p.name)).count(),
            floor,
        };
        k.wake.sort_by(|a, b| a.daemon.cmp(&b.daemon));
        k
    };
    let ms = |ns: u64| ns as f64 * 1e-6;
    let plant = kind(
        format!("plant ({} ms)", ms(plant_ns)),
        &|d| d == "plant",
        floor_plant
            .as_ref()
            .map(|(_, r)| r.clone())
            .map_err(Clone::clone),
    );
    let robotd = kind(
        format!("robotd ({} ms)", ms(robotd_ns)),
        &|d| d.starts_with("robotd"),
        floor_robotd
            .as_ref()
            .map(|(_, r)| r.clone())
            .map_err(Clone::clone),
    );

    let denials = denied(&opts.out);
    let rt_line = match (rt, denials.is_empty()) {
        (None, _) => "SCHED_OTHER".to_string(),
        (Some(p), true) => format!("SCHED_FIFO {p} + mlockall, granted to every daemon"),
        (Some(p), false) => format!(
            "SCHED_FIFO {p} + mlockall, REFUSED to {} ({})",
            denials.len(),
            denials.join(", ")
        ),
    };
    let outcome = if s.success {
        format!("success ({})", s.stop_reason.as_deref().unwrap_or("-"))
    } else {
        format!(
            "FAILED: {} ({})",
            s.failure.as_deref().unwrap_or("no failure named"),
            s.stop_reason.as_deref().unwrap_or("no stop")
        )
    };
    println!(
        "#### N = {n}: {n} robotd + plant, {outcome}, ended by {}; {:.1} s plant time in {:.1} s \
         wall; {rt_line}; logs and run.json in {}",
        file.ended_by,
        s.duration_s,
        wall_s,
        opts.out.display()
    );
    match &floor_robotd {
        Ok((cmd, _)) => println!(
            "cyclictest beside it for {window_s} s from {:.1} s into the run, which went on \
             {:.1} s after it (the task takes {sim_s:.1} s in `palanquin sim`): `{cmd}`, and \
             the same at -i {} for the plant",
            floor_started.map_or(0.0, |at| at.duration_since(wall).as_secs_f64()),
            floor_started.map_or(0.0, |at| run_end.duration_since(at).as_secs_f64()),
            plant_ns / 1_000
        ),
        Err(e) => println!("cyclictest: NONE ({e}); the rest of the table stands"),
    }
    println!();
    println!(
        "| daemons | count | CPU % of one core: sum | per daemon | wake p50 / p99 / max µs: \
         worst daemon | median daemon | cyclictest p50 / p99 / max µs | p99 / cyclictest: worst \
         | median | deadlines missed: sum (ticks run) | worst daemon | cyclictest (cycles run) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for k in [&plant, &robotd] {
        let (w, m) = match k.worst_and_median() {
            Some((w, m)) => (
                format!(
                    "{} / {} / {} ({})",
                    us(w.p50_s),
                    us(w.p99_s),
                    us(w.max_s),
                    w.daemon
                ),
                format!("{} / {} / {}", us(m.p50_s), us(m.p99_s), us(m.max_s)),
            ),
            None => ("-".into(), "-".into()),
        };
        let (f, f_missed) = match &k.floor {
            Ok(f) => (
                format!(
                    "{} / {} / {}",
                    us(f.wake_latency.p50_ns as f64 * 1e-9),
                    us(f.wake_latency.p99_ns as f64 * 1e-9),
                    us(f.wake_latency.max_ns as f64 * 1e-9)
                ),
                format!("{} ({})", f.missed, f.ticks),
            ),
            Err(_) => ("none".into(), "-".into()),
        };
        let ticks: u64 = k.wake.iter().map(|r| r.count).sum();
        let r = k.ratios();
        let (missed, worst) = k.missed();
        let cpu = 100.0 * k.cpu_sum_s() / wall_s;
        println!(
            "| {} | {} | {:.1} | {:.1} | {w} | {m} | {f} | {} | {} | {missed} ({ticks}) | \
             {worst} | {f_missed} |",
            k.label,
            k.count,
            cpu,
            cpu / k.cpu_s.len().max(1) as f64,
            opt(r.map(|r| r.0), 2),
            opt(r.map(|r| r.1), 2),
        );
    }
    let collector_pct = collector_cpu_s.map(|c| 100.0 * c / wall_s);
    println!(
        "| palanquin run (collector, this process) | 1 | {} | {} | | | | | | | | |",
        opt(collector_pct, 1),
        opt(collector_pct, 1)
    );
    println!();

    // The team bus: every member's datagrams to every other, over the plant time.
    let per_s = |c: u64| c as f64 / s.duration_s.max(1e-9);
    let member = |id: usize| {
        let id = id as u16;
        let sent: u64 = s
            .links
            .iter()
            .filter(|l| l.from == id)
            .map(|l| l.sent)
            .sum();
        let got: u64 = s
            .links
            .iter()
            .filter(|l| l.to == id)
            .map(|l| l.accepted)
            .sum();
        (per_s(sent), per_s(got))
    };
    let followers: Vec<(f64, f64)> = (1..=n).filter(|&i| i != leader).map(member).collect();
    let mean = |f: fn(&(f64, f64)) -> f64| {
        followers.iter().map(f).sum::<f64>() / followers.len().max(1) as f64
    };
    let (lead_tx, lead_rx) = member(leader);
    let total_sent: u64 = s.links.iter().map(|l| l.sent).sum();
    let total_got: u64 = s.links.iter().map(|l| l.accepted).sum();
    let total_lost: u64 = s.links.iter().map(|l| l.lost).sum();
    println!("| team bus, datagrams/s | follower (mean) | leader | total |");
    println!("|---|---|---|---|");
    println!(
        "| sent | {:.1} | {lead_tx:.1} | {:.1} |",
        mean(|m| m.0),
        per_s(total_sent)
    );
    println!(
        "| accepted | {:.1} | {lead_rx:.1} | {:.1} |",
        mean(|m| m.1),
        per_s(total_got)
    );
    println!(
        "| lost | | | {:.1} ({total_lost} in all; meanwhile the kernel dropped {} UDP datagrams \
         on full receive buffers, machine-wide) |",
        per_s(total_lost),
        rcvbuf.map_or("?".into(), |r| r.to_string())
    );
    println!();

    let all_cpu = robotd.cpu_sum_s() + plant.cpu_sum_s() + collector_cpu_s.unwrap_or(0.0);
    let ours_pct = 100.0 * all_cpu / wall_s / cores as f64;
    println!(
        "The machine was {} % busy (of {cores} cores) during the run ({}); the team and the \
         collector used {ours_pct:.0} % (their user and system time).\n",
        opt(machine_pct, 0),
        machine.as_ref().map_or("-", |m| m.1.as_str())
    );
    let (rd_missed, _) = robotd.missed();
    let (pl_missed, _) = plant.missed();
    let ratio_r = robotd.ratios();
    let ratio_p = plant.ratios();
    let floor_p99 = |k: &Kind| match &k.floor {
        Ok(f) => us(f.wake_latency.p99_ns as f64 * 1e-9),
        Err(_) => "none".into(),
    };
    let (rd_w, rd_m) = robotd
        .worst_and_median()
        .map_or(("-".into(), "-".into()), |(w, m)| {
            (us(w.p99_s), us(m.p99_s))
        });
    let pl_w = plant
        .worst_and_median()
        .map_or("-".into(), |(w, _)| us(w.p99_s));
    let goal = match ratio_r {
        _ if rd_missed > 0 => format!("no: {rd_missed} robotd deadlines missed"),
        Some((r, _)) if r <= 2.0 => "yes".into(),
        Some((r, _)) => format!("no: p99 {r:.1}x"),
        None => "unknown (no cyclictest)".into(),
    };
    Ok(format!(
        "| {n} | {} | {:.1} / {:.1} / {} | {ours_pct:.0} / {} | {rd_w} ({rd_m}) / {} | {} \
         | {pl_w} / {} | {} | {rd_missed} / {pl_missed} | {:.0} | {goal} |",
        if s.success { "success" } else { "FAILED" },
        100.0 * robotd.cpu_sum_s() / wall_s,
        100.0 * plant.cpu_sum_s() / wall_s,
        opt(collector_pct, 1),
        opt(machine_pct, 0),
        floor_p99(&robotd),
        opt(ratio_r.map(|r| r.0), 2),
        floor_p99(&plant),
        opt(ratio_p.map(|r| r.0), 2),
        per_s(total_sent),
    ))
}
