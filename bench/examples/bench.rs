//! Standalone `palanquin bench`: the same flags the cli's subcommand takes.
//!
//! ```text
//! cargo run --release -p palanquin-bench --example bench -- \
//!     [--duration 5] [--period-us 1000] [--load 2] [--rt [--priority 80]] [--pm-qos] [--bus-rx-priority 70] \
//!     [--round-trips 5000] [--rounds 5] [--datagram-bytes 576] [--cyclictest PATH | --no-cyclictest] [--json FILE]
//! ```

use clap::Parser;

#[derive(Parser)]
#[command(
    about = "Control-loop wake latency against cyclictest and team-bus one-way latency against bare UDP, idle and under CPU load"
)]
struct Cli {
    #[command(flatten)]
    args: palanquin_bench::args::BenchArgs,
}

fn main() -> anyhow::Result<()> {
    palanquin_bench::args::run_from_args(&Cli::parse().args)
}
