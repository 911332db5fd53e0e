//! `palanquin`: the user's front door.
//!
//! `palanquin sim SCENARIO.toml [--seed N] [--seeds N] [--out DIR]` runs a scenario of the
//! paper in simulation and writes `summary.json`, CSV series and `report.html`.

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use palanquin_cli::{scenario, sim};
use palanquin_report::report;
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "palanquin",
    version,
    about = "Cooperating mobile manipulators after Sugar & Kumar (2002)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario in simulation (one process, lock-step, deterministic).
    Sim {
        /// The scenario file (see scenarios/).
        scenario: PathBuf,
        /// Seed of the run (default: the scenario's `sim.seed`).
        #[arg(long)]
        seed: Option<u64>,
        /// Run this many seeds (seed, seed+1, ...) and print the success rate and the spread of
        /// each metric; each run's files go to OUT/seed-N/.
        #[arg(long, default_value_t = 1)]
        seeds: u64,
        /// Output folder (default: runs/<scenario file stem>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Sim {
            scenario: path,
            seed,
            seeds,
            out,
            quiet,
        } => {
            let scn = scenario::load(&path)?;
            if seeds == 0 {
                bail!("--seeds must be at least 1");
            }
            let stem = path
                .file_stem()
                .map_or("run".into(), |s| s.to_string_lossy().into_owned());
            let out = out.unwrap_or_else(|| PathBuf::from("runs").join(&stem));
            let first = seed.unwrap_or(scn.sim.seed);
            let mut summaries = Vec::new();
            for s in first..first + seeds {
                let bar = if quiet {
                    ProgressBar::hidden()
                } else {
                    let b = ProgressBar::new(1000);
                    b.set_style(
                        ProgressStyle::with_template(
                            "{prefix} [{bar:40}] {percent:>3}% sim time, {elapsed} wall",
                        )
                        .context("progress template")?
                        .progress_chars("=> "),
                    );
                    b.set_prefix(format!("{stem} seed {s}"));
                    b
                };
                let rec = sim::run(&scn, s, &mut |f| bar.set_position((f * 1000.0) as u64))?;
                bar.finish_and_clear();
                let dir = if seeds == 1 {
                    out.clone()
                } else {
                    out.join(format!("seed-{s}"))
                };
                report::write_run(&dir, &rec)
                    .with_context(|| format!("writing the report to {}", dir.display()))?;
                if seeds == 1 {
                    println!("{}", report::terminal_table(&rec.summary));
                    println!(
                        "simulated {:.1} s in {:.2} s of wall time ({:.0}x real time); report: {}",
                        rec.summary.duration_s,
                        rec.summary.wall_s,
                        rec.summary.duration_s / rec.summary.wall_s.max(1e-9),
                        dir.join("report.html").display()
                    );
                }
                summaries.push(rec.summary);
            }
            if seeds > 1 {
                println!("{}", report::seeds_table(&summaries));
                println!("reports: {}/seed-*/report.html", out.display());
            }
            Ok(())
        }
    }
}
