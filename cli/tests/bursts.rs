//! Ride-through of loss bursts (issue 12), in `palanquin sim`: Gilbert-Elliott loss on every
//! team-bus link and direction, mean bursts of 10 and 25 datagrams (0.2 s and 0.5 s at 50 Hz) at
//! 15 % and 30 % average loss, 20 seeds each. A member rides a silence on the plan horizon it
//! holds and the team stops (together, along the path) only when a stop is due then; so the
//! object is never dropped, and at 15 % with bursts of 10 both experiments complete in at least
//! 95 % of the seeds.

use palanquin_cli::scenario::{self, Scenario};
use palanquin_cli::sim;
use std::path::PathBuf;

const SEEDS: u64 = 20;

/// `name` with Gilbert-Elliott loss of `average` and mean burst `burst` datagrams on every link
/// between `robots`, both directions: loss rate p / (p + r), mean burst 1 / r.
fn with_bursts(name: &str, robots: &[&str], average: f64, burst: f64) -> Scenario {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(format!("{name}.toml"));
    let mut text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{e}"));
    assert!(!text.contains("[network]"), "{name} has its own [network]");
    let r = 1.0 / burst;
    let p = average * r / (1.0 - average);
    text += "\n[network]\nseed = 5\n";
    for (i, a) in robots.iter().enumerate() {
        for b in &robots[i + 1..] {
            text += &format!(
                "[[network.links]]\nname = \"{a}-{b}\"\na = \"{a}\"\nb = \"{b}\"\n\
                 [network.links.both.impairment]\n\
                 delay = {{ time_ms = 3.0, jitter_ms = 1.0 }}\n\
                 loss = {{ model = \"gemodel\", p = {p}, r = {r}, one_minus_h = 1.0, \
                 one_minus_k = 0.0 }}\n"
            );
        }
    }
    scenario::parse(&text, &path).unwrap_or_else(|e| panic!("{e}"))
}

struct Outcome {
    completed: usize,
    dropped: Vec<String>,
    loss: f64,
}

fn outcome(name: &str, robots: &[&str], average: f64, burst: f64) -> Outcome {
    let scn = with_bursts(name, robots, average, burst);
    let (mut completed, mut dropped) = (0, Vec::new());
    let (mut lost, mut sent) = (0u64, 0u64);
    for seed in 1..=SEEDS {
        let rec = sim::run(&scn, seed, &mut |_| {}).unwrap_or_else(|e| panic!("{e}"));
        for l in &rec.summary.links {
            lost += l.lost;
            sent += l.sent;
        }
        if let Some(e) = rec.events.iter().find(|e| e.kind == "failure") {
            dropped.push(format!("seed {seed}: {} at {:.2} s", e.detail, e.t));
        } else if rec.summary.success {
            completed += 1;
        }
    }
    eprintln!(
        "{name}, {:.0} % loss in bursts of {burst}: {completed} of {SEEDS} completed, {} dropped \
         (measured loss {:.1} %)",
        average * 100.0,
        dropped.len(),
        lost as f64 / sent.max(1) as f64 * 100.0
    );
    Outcome {
        completed,
        dropped,
        loss: lost as f64 / sent.max(1) as f64,
    }
}

fn sweep(name: &str, robots: &[&str]) {
    for (average, burst) in [(0.15, 10.0), (0.30, 10.0), (0.15, 25.0), (0.30, 25.0)] {
        let o = outcome(name, robots, average, burst);
        assert!(
            (o.loss - average).abs() < 0.4 * average,
            "{name}: measured loss {} for {average}",
            o.loss
        );
        assert!(
            o.dropped.is_empty(),
            "{name}, {average} in bursts of {burst}: {:#?}",
            o.dropped
        );
        if (average, burst) == (0.15, 10.0) {
            assert!(
                o.completed * 100 >= 95 * SEEDS as usize,
                "{name}: {} of {SEEDS} completed at 15 % in bursts of 10",
                o.completed
            );
        }
    }
}

#[test]
fn exp1_rides_through_loss_bursts_and_never_drops_the_box() {
    sweep("exp1", &["A", "B"]);
}

#[test]
fn exp6_rides_through_loss_bursts_and_never_drops_the_board() {
    sweep("exp6", &["A", "B", "C"]);
}
