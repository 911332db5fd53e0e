//! Wake latency of a palanquin-rt loop against cyclictest, same settings,
//! one after the other, optionally under CPU load.
//!
//! ```text
//! cargo run --release -p palanquin-rt --example wake_latency -- \
//!     --period-us 1000 --seconds 5 [--rounds 5] [--rt] [--pm-qos] [--priority 80] [--load 2] [--cpu 1] [--json out.json]
//! ```
//! The loop's callback does no work, so the comparison is of the runner
//! itself against a bare cyclictest thread (the floor).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread;

use clap::Parser;
use palanquin_rt::{
    Comparison, Control, CyclictestConfig, CyclictestSamples, LoopConfig, LoopStats, RtRequest,
    TimingReport, run_cyclictest_samples, spawn_loop,
};

#[derive(Parser, Debug)]
#[command(about = "Wake latency of a palanquin-rt loop against cyclictest (rt-tests)")]
struct Args {
    /// Loop period in microseconds.
    #[arg(long, default_value_t = 1000)]
    period_us: u64,
    /// Length of each of the two runs, in seconds (split over --rounds).
    #[arg(long, default_value_t = 5)]
    seconds: u64,
    /// Alternate loop and cyclictest this many times (each run seconds/rounds
    /// long, at least 1 s) and merge the histograms, so a change in background
    /// load hits both sides alike.
    #[arg(long, default_value_t = 1)]
    rounds: u64,
    /// Ask for SCHED_FIFO and locked memory (both runs).
    #[arg(long)]
    rt: bool,
    /// SCHED_FIFO priority used with --rt.
    #[arg(long, default_value_t = 80)]
    priority: u8,
    /// Busy-spinning SCHED_OTHER load threads running during both runs.
    #[arg(long, default_value_t = 0)]
    load: usize,
    /// Hold /dev/cpu_dma_latency at 0 µs (idle CPUs poll instead of sleeping;
    /// root only; both runs). cyclictest does this by default.
    #[arg(long)]
    pm_qos: bool,
    /// Pin the measured thread to this CPU (both runs).
    #[arg(long)]
    cpu: Option<usize>,
    /// Also write both reports and the ratios as JSON to this file.
    #[arg(long)]
    json: Option<std::path::PathBuf>,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let period_ns = args.period_us.saturating_mul(1_000);
    let rt = if args.rt {
        RtRequest {
            cpu: args.cpu,
            ..RtRequest::fifo(args.priority)
        }
    } else {
        RtRequest {
            cpu: args.cpu,
            ..RtRequest::default()
        }
    };
    let rt = RtRequest {
        cpu_dma_latency_us: args.pm_qos.then_some(0),
        ..rt
    };
    let config = LoopConfig::new("wake_latency", period_ns).with_rt(rt);
    config.validate()?;
    let rounds = args.rounds.max(1);
    let round_s = (args.seconds / rounds).max(1);
    let ct_config = CyclictestConfig::matching(&config, round_s)?;
    let ticks = (round_s.saturating_mul(1_000_000_000) / period_ns).max(1);

    let stop_load = Arc::new(AtomicBool::new(false));
    let loads: Vec<_> = (0..args.load)
        .map(|_| {
            let stop = Arc::clone(&stop_load);
            thread::spawn(move || {
                let mut x = 0u64;
                while !stop.load(Ordering::Relaxed) {
                    x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
                }
            })
        })
        .collect();

    println!(
        "period {} µs, {rounds} round(s) of {round_s} s per side ({ticks} ticks each), rt={}, pm_qos={}, load threads {}",
        args.period_us, args.rt, args.pm_qos, args.load
    );
    println!("cyclictest {}", ct_config_args(&ct_config));
    let mut stats: Option<LoopStats> = None;
    let mut samples: Option<CyclictestSamples> = None;
    let mut status = None;
    let mut failure = None;
    for round in 0..rounds {
        let handle = spawn_loop(config.clone(), move |t| {
            if t.index + 1 >= ticks {
                Control::Stop
            } else {
                Control::Continue
            }
        })?;
        if round == 0 {
            println!("{}", handle.rt_status());
        }
        let summary = handle.join()?;
        match &mut stats {
            Some(s) => s.merge_run(&summary.stats),
            None => stats = Some(summary.stats),
        }
        status = Some(summary.status);
        match run_cyclictest_samples(&ct_config) {
            Ok(run) => match &mut samples {
                Some(s) => s.merge(&run),
                None => samples = Some(run),
            },
            Err(e) => {
                failure = Some(e);
                break;
            }
        }
    }
    stop_load.store(true, Ordering::Relaxed);
    for l in loads {
        let _ = l.join();
    }
    let ours = stats
        .as_ref()
        .map(TimingReport::from_stats)
        .ok_or_else(|| anyhow::anyhow!("no loop ran"))?;
    if let Some(e) = failure {
        println!("{}", TimingReport::table(&[&ours]));
        anyhow::bail!("cyclictest: {e}");
    }
    let floor = samples
        .map(|s| s.report())
        .ok_or_else(|| anyhow::anyhow!("no cyclictest ran"))?;
    println!();
    println!("{}", TimingReport::table(&[&ours, &floor]));
    let cmp = Comparison::new(&ours, &floor);
    println!("{cmp}");
    if let Some(path) = args.json {
        let doc = serde_json::json!({
            "settings": {
                "period_us": args.period_us, "seconds": args.seconds, "rt": args.rt,
                "priority": args.priority, "load": args.load, "cpu": args.cpu,
                "pm_qos": args.pm_qos, "rounds": rounds,
            },
            "rt_status": status,
            "loop": ours,
            "cyclictest": floor,
            "ratio": cmp,
        });
        std::fs::write(&path, serde_json::to_string_pretty(&doc)?)
            .map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))?;
        println!("wrote {}", path.display());
    }
    Ok(())
}

fn ct_config_args(c: &CyclictestConfig) -> String {
    c.args(std::path::Path::new("<json>"))
        .iter()
        .map(|a| a.to_string_lossy().into_owned())
        .collect::<Vec<_>>()
        .join(" ")
}
