//! The link layer's demo: a loopback exchange between two publishers and a subscriber, with a
//! forged and a replayed datagram injected, and the counters as a table. (The daemons use the
//! same verifier and sealer through `link::endpoint`; `palanquin run` is the project's main
//! job.)
//!
//! `cargo run --release -p palanquin-proto --example loopback -- [MESSAGES] [RATE_HZ]`
//! (defaults: 600 datagrams per publisher at 200 Hz, about 3 s).

use palanquin_proto::loopback::{self, LoopbackConfig};
use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut config = LoopbackConfig::default();
    if let Some(n) = args.first() {
        match n.parse::<u64>() {
            Ok(n) if n >= 200 => config.messages_per_publisher = n,
            _ => {
                eprintln!(
                    "MESSAGES must be an integer >= 200 (injection starts after 100), got {n:?}"
                );
                return ExitCode::from(2);
            }
        }
    }
    if let Some(r) = args.get(1) {
        match r.parse::<f64>() {
            Ok(r) if r.is_finite() && r > 0.0 && r <= 10_000.0 => config.rate_hz = r,
            _ => {
                eprintln!("RATE_HZ must be a number in (0, 10000], got {r:?}");
                return ExitCode::from(2);
            }
        }
    }
    println!(
        "palanquin-proto loopback: 2 publishers x {} datagrams at {} Hz -> 1 subscriber on 127.0.0.1",
        config.messages_per_publisher, config.rate_hz
    );
    match loopback::run(&config) {
        Ok(report) => {
            print!("{}", report.table());
            if report.complete {
                ExitCode::SUCCESS
            } else {
                eprintln!("incomplete: not every datagram arrived before the timeout");
                ExitCode::FAILURE
            }
        }
        Err(e) => {
            eprintln!("loopback failed: {e}");
            ExitCode::FAILURE
        }
    }
}
