//! What recording costs a run, and how fast a recording replays (issue 15).
//!
//! exp1 runs as real daemons on loopback `ROUNDS` times without and `ROUNDS` times with
//! `--record`, alternating (off, on, off, on, ...) so both see the same neighbours on a shared
//! machine. For each it reads every robotd's loop timing from `run.json`: wake latency and
//! compute p99 (the worse of the two robots), deadlines missed, and the robotd's CPU; the table
//! gives the medians over the rounds and their ratio with recording against without. It also
//! gives the recording's size per recorded second and the replay's speed: recorded seconds per
//! wall second of `palanquin replay` on each recording (release build).
//!
//! ```text
//! cargo build --release --workspace --bins      # the daemons, beside the bench
//! cargo bench -p palanquin-cli --bench record_cost [-- ROUNDS]
//! ```
//!
//! Timing is only meaningful on an otherwise quiet machine: run nothing heavy beside it.

mod common;

use palanquin_cli::run::{self, RunOptions};
use palanquin_cli::{replay, scenario};
use std::path::PathBuf;
use std::time::Instant;

/// Above the ephemeral range and the process tests' blocks (20000 + 500 k, k < 80).
const BASE_PORT: u16 = 62_000;

#[derive(Clone, Copy, Debug, Default)]
struct Sample {
    wake_p99_us: f64,
    compute_p99_us: f64,
    missed: u64,
    cpu_s: f64,
    plant_s: f64,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn main() -> anyhow::Result<()> {
    let rounds: usize = std::env::args()
        .skip(1)
        .find(|a| !a.starts_with('-'))
        .map_or(Ok(3), |a| a.parse())?;
    let bins = common::bin_dir();
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
    let path = root.join("exp1.toml");
    let scn = scenario::load(&path)?;
    let mut off = Vec::new();
    let mut on = Vec::new();
    let mut sizes = Vec::new();
    let mut replays = Vec::new();
    for round in 0..2 * rounds {
        let record = round % 2 == 1;
        let dir = std::env::temp_dir().join(format!("palanquin-record-cost-{round}"));
        let _ = std::fs::remove_dir_all(&dir);
        let opts = RunOptions {
            out: dir.clone(),
            seed: scn.sim.seed,
            via_netsim: false,
            rt: None,
            load: 0,
            base_port: BASE_PORT,
            bin_dir: Some(bins.clone()),
            multicast: None,
            containers: None,
            record,
            scenario_file: Some(path.clone()),
            live: None,
        };
        let r = run::run(&scn, &opts, &mut |_| {})?;
        let robotd = |what: &str| {
            r.file
                .timing
                .iter()
                .filter(|t| t.daemon.starts_with("robotd-") && t.what == what)
                .map(|t| (t.p99_s * 1e6, t.missed.unwrap_or(0)))
                .fold((0.0f64, 0u64), |(p, m), (q, n)| (p.max(q), m + n))
        };
        let (wake, missed) = robotd("wake latency");
        let (compute, _) = robotd("compute");
        let cpu_s = r
            .file
            .processes
            .iter()
            .filter(|p| p.name.starts_with("robotd-"))
            .filter_map(|p| p.cpu_s)
            .sum();
        let s = Sample {
            wake_p99_us: wake,
            compute_p99_us: compute,
            missed,
            cpu_s,
            plant_s: r.record.summary.duration_s,
        };
        println!(
            "round {round} record {record}: robotd wake p99 {wake:.0} us, compute p99 {compute:.0} us, missed {missed}, robotd CPU {cpu_s:.2} s over {:.1} s",
            s.plant_s
        );
        if record {
            let file = dir.join(run::RECORDING);
            let bytes = std::fs::metadata(&file)?.len();
            sizes.push(bytes as f64 / s.plant_s);
            let t = Instant::now();
            let (rec, done) = replay::run(&file, None, None)?;
            let wall = t.elapsed().as_secs_f64();
            anyhow::ensure!(
                done.iter().all(|d| d.result.is_ok()),
                "the replay diverged:\n{}",
                replay::report(&rec, &done)
            );
            let recorded_s = rec
                .messages()
                .last()
                .map_or(0, |m| m.t_ns)
                .saturating_sub(replay::origin_ns(&rec)) as f64
                * 1e-9;
            replays.push(recorded_s / wall);
            on.push(s);
        } else {
            off.push(s);
        }
    }
    let col = |v: &[Sample], f: fn(&Sample) -> f64| median(v.iter().map(f).collect());
    println!("\nexp1 as daemons, {rounds} rounds each, medians (robotd: the worse of A and B)");
    println!(
        "{:<28} {:>12} {:>12} {:>8}",
        "", "no record", "record", "ratio"
    );
    type Row = (&'static str, fn(&Sample) -> f64);
    let rows: [Row; 4] = [
        ("robotd wake p99, us", |s| s.wake_p99_us),
        ("robotd compute p99, us", |s| s.compute_p99_us),
        ("robotd missed deadlines", |s| s.missed as f64),
        ("robotd CPU per plant s, ms", |s| 1e3 * s.cpu_s / s.plant_s),
    ];
    for (name, f) in rows {
        let (a, b) = (col(&off, f), col(&on, f));
        let ratio = if a > 0.0 {
            format!("{:.2}", b / a)
        } else {
            "-".to_string()
        };
        println!("{name:<28} {a:>12.1} {b:>12.1} {ratio:>8}");
    }
    println!(
        "recording: {:.0} kB per recorded second; replay {:.0} recorded s per wall s",
        median(sizes) / 1e3,
        median(replays)
    );
    Ok(())
}
