//! Standalone `palanquin bench`: the same flags the cli's subcommand takes.
//!
//! ```text
//! cargo run --release -p palanquin-bench --example bench -- \
//!     [--duration 5] [--period-us 1000] [--load 2] [--rt [--priority 80]] [--pm-qos] [--bus-rx-priority 70] \
//!     [--round-trips 5000] [--rounds 5] [--datagram-bytes 576] [--cyclictest PATH | --no-cyclictest] [--json FILE]
//! ```

use std::path::PathBuf;

use clap::Parser;
use palanquin_bench::{BenchOptions, run};

#[derive(Parser, Debug)]
#[command(
    about = "Control-loop wake latency against cyclictest and team-bus one-way latency against bare UDP, idle and under CPU load"
)]
struct Args {
    /// Seconds of each wake-latency measurement (our loop and cyclictest each;
    /// rounded up to whole seconds when cyclictest runs).
    #[arg(long, default_value_t = 5.0)]
    duration: f64,
    /// Loop period and ping interval, µs.
    #[arg(long, default_value_t = 1000)]
    period_us: u64,
    /// Also measure under N CPU-bound load workers (0: idle only).
    #[arg(long, default_value_t = 0)]
    load: usize,
    /// SCHED_FIFO and locked memory for our loops and cyclictest alike.
    #[arg(long)]
    rt: bool,
    /// SCHED_FIFO priority used with --rt.
    #[arg(long, default_value_t = 80)]
    priority: u8,
    /// Hold /dev/cpu_dma_latency at 0 µs during the runs (root; both sides).
    #[arg(long)]
    pm_qos: bool,
    /// Run the bus receiver threads SCHED_FIFO at this priority (default:
    /// SCHED_OTHER, as the daemons' receivers run).
    #[arg(long)]
    bus_rx_priority: Option<u8>,
    /// Round trips per bus case (one per period).
    #[arg(long, default_value_t = 5000)]
    round_trips: usize,
    /// Alternate ours and the baseline this many times per case and merge.
    #[arg(long, default_value_t = 5)]
    rounds: usize,
    /// Largest bus datagram, bytes (a full Plan is 574).
    #[arg(long, default_value_t = palanquin_proto::MAX_DATAGRAM)]
    datagram_bytes: usize,
    /// The cyclictest program.
    #[arg(long, default_value = "cyclictest")]
    cyclictest: PathBuf,
    /// Skip the cyclictest baseline.
    #[arg(long)]
    no_cyclictest: bool,
    /// Also write the report as JSON to this file.
    #[arg(long)]
    json: Option<PathBuf>,
}

fn main() -> anyhow::Result<()> {
    let a = Args::parse();
    let opts = BenchOptions {
        duration_s: a.duration,
        period_us: a.period_us,
        load: a.load,
        rt_priority: a.rt.then_some(a.priority),
        cpu_dma_latency_us: a.pm_qos.then_some(0),
        bus_rx_priority: a.bus_rx_priority,
        datagram_bytes: a.datagram_bytes,
        round_trips: a.round_trips,
        rounds: a.rounds,
        cyclictest: (!a.no_cyclictest).then_some(a.cyclictest),
    };
    let report = run(&opts, &mut |line| eprintln!("bench: {line}"))?;
    println!("{}", report.table());
    for line in report.summary_lines() {
        println!("{line}");
    }
    if let Some(path) = a.json {
        std::fs::write(&path, report.to_json())
            .map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))?;
        eprintln!("bench: wrote {}", path.display());
    }
    Ok(())
}
