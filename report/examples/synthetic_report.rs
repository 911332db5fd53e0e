//! Writes a report for a synthetic two-robot run (the record the tests use) and prints the
//! terminal table and how long writing took.
//!
//! `cargo run --release -p palanquin-report --example synthetic_report -- [DIR] [SAMPLES]`
//! (defaults: `target/synthetic-report`, 400 samples at 20 Hz).

#[path = "../tests/common/mod.rs"]
mod common;

use std::path::PathBuf;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let dir = PathBuf::from(
        args.next()
            .unwrap_or_else(|| "target/synthetic-report".into()),
    );
    let samples: usize = match args.next() {
        Some(s) => s.parse().map_err(|e| format!("SAMPLES {s:?}: {e}"))?,
        None => 400,
    };
    let rec = common::record(samples);
    let start = Instant::now();
    let written = palanquin_report::report::write_run(&dir, &rec)?;
    let elapsed = start.elapsed();
    print!("{}", palanquin_report::report::terminal_table(&rec.summary));
    let html = std::fs::metadata(dir.join("report.html"))?.len();
    println!(
        "\nwrote {} files to {} in {:.1} ms ({samples} samples per series, report.html {} kB)",
        written.files.len(),
        dir.display(),
        elapsed.as_secs_f64() * 1e3,
        html / 1024
    );
    Ok(())
}
