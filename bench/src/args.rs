//! The benchmark's command-line flags, shared by `palanquin bench` and the crate's example.

use crate::{BenchOptions, run};
use std::path::PathBuf;

/// The flags of `palanquin bench`.
#[derive(clap::Args, Debug, Clone)]
pub struct BenchArgs {
    /// Seconds of each wake-latency measurement (our loop and cyclictest each;
    /// rounded up to whole seconds when cyclictest runs).
    #[arg(long, default_value_t = 5.0)]
    pub duration: f64,
    /// Loop period and ping interval, µs.
    #[arg(long, default_value_t = 1000)]
    pub period_us: u64,
    /// Also measure under N CPU-bound load workers (0: idle only).
    #[arg(long, default_value_t = 0)]
    pub load: usize,
    /// SCHED_FIFO and locked memory for our loops and cyclictest alike.
    #[arg(long)]
    pub rt: bool,
    /// SCHED_FIFO priority used with --rt.
    #[arg(long, default_value_t = 80)]
    pub priority: u8,
    /// Hold /dev/cpu_dma_latency at 0 µs during the runs (root; both sides).
    #[arg(long)]
    pub pm_qos: bool,
    /// Run the bus receivers SCHED_FIFO at this priority (default:
    /// SCHED_OTHER, as a daemon's IO thread without --rt; under --rt N a
    /// daemon runs it at N-1).
    #[arg(long)]
    pub bus_rx_priority: Option<u8>,
    /// Round trips per bus case (one per period).
    #[arg(long, default_value_t = 5000)]
    pub round_trips: usize,
    /// Alternate ours and the baseline this many times per case and merge.
    #[arg(long, default_value_t = 5)]
    pub rounds: usize,
    /// Largest bus datagram, bytes (a full Plan is 574).
    #[arg(long, default_value_t = palanquin_proto::MAX_DATAGRAM)]
    pub datagram_bytes: usize,
    /// The cyclictest program.
    #[arg(long, default_value = "cyclictest")]
    pub cyclictest: PathBuf,
    /// Skip the cyclictest baseline.
    #[arg(long)]
    pub no_cyclictest: bool,
    /// Also write the report as JSON to this file.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// Runs the benchmark the flags describe and prints its table (and writes its JSON).
pub fn run_from_args(a: &BenchArgs) -> anyhow::Result<()> {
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
        cyclictest: (!a.no_cyclictest).then_some(a.cyclictest.clone()),
    };
    let report = run(&opts, &mut |line| eprintln!("bench: {line}"))?;
    println!("{}", report.table());
    for line in report.summary_lines() {
        println!("{line}");
    }
    if let Some(path) = &a.json {
        std::fs::write(path, report.to_json())
            .map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))?;
        eprintln!("bench: wrote {}", path.display());
    }
    Ok(())
}
