//! Stops that keep the formation (issue 12), in `palanquin sim` over the whole run: a 3 s cut of
//! every team-bus link starting at every 0.5 s of experiment 1 and of experiment 6, 5 seeds
//! each. The cut outlasts the ride-through (2.8 s with the default 4 s horizon and 2 s stop):
//! every member then stops when its horizon has only the stop left, or on a peer's Stop, along
//! its own path with the team's one time-scaling; the object must never be dropped, whether the
//! cut starts on a straight or in the tightest part of a turn. (Before the common time-scaling
//! every cut in a turn dropped the object: exp1 48 of 111 runs, exp6 120 of 207.)

use palanquin_cli::scenario::{self, Scenario};
use palanquin_cli::sim;
use std::path::PathBuf;

const SEEDS: u64 = 5;
const CUT_S: f64 = 3.0;

fn scenario_text(name: &str) -> (PathBuf, String) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(format!("{name}.toml"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{e}"));
    (path, text)
}

/// `name` with every link between `robots` cut (partitioned both ways) for `CUT_S` from `at`.
fn with_cut(name: &str, robots: &[&str], at: f64) -> Scenario {
    let (path, mut text) = scenario_text(name);
    assert!(!text.contains("[network]"), "{name} has its own [network]");
    text += "\n[network]\nseed = 3\n";
    for (i, a) in robots.iter().enumerate() {
        for b in &robots[i + 1..] {
            text += &format!(
                "[[network.links]]\nname = \"{a}-{b}\"\na = \"{a}\"\nb = \"{b}\"\n\
                 [[network.links.both.timeline]]\nat_s = {at}\nduration_s = {CUT_S}\n\
                 partition = true\n"
            );
        }
    }
    scenario::parse(&text, &path).unwrap_or_else(|e| panic!("{e}"))
}

/// Cut starts from 0 to `until` s every 0.5 s, `SEEDS` seeds each: (start, seed, outcome) of
/// every run whose object was dropped, and how many runs stopped with it held.
fn sweep(name: &str, robots: &[&str], until: f64, formation_m: f64) -> (Vec<String>, usize, usize) {
    let mut dropped = Vec::new();
    let (mut held, mut runs) = (0, 0);
    // Worst over the stops: spread s, time to rest s, formation error m, arm deviation m.
    let mut worst = [0.0f64; 4];
    for k in 0..=((until / 0.5) as u32) {
        let at = f64::from(k) * 0.5;
        let scn = with_cut(name, robots, at);
        for seed in 1..=SEEDS {
            let rec = sim::run(&scn, seed, &mut |_| {}).unwrap_or_else(|e| panic!("{e}"));
            runs += 1;
            let drop = rec.events.iter().find(|e| e.kind == "failure");
            match drop {
                Some(e) => dropped.push(format!(
                    "cut at {at} s, seed {seed}: {} at {:.2} s",
                    e.detail, e.t
                )),
                None if !rec.summary.success => {
                    held += 1;
                    let ctx = format!("{name}, cut at {at} s, seed {seed}");
                    check_stop(&rec.summary, formation_m, &ctx);
                    let st = &rec.summary.stops[0];
                    worst[0] = worst[0].max(st.spread_s);
                    worst[1] = worst[1].max(st.duration_s.unwrap_or(0.0));
                    worst[2] = worst[2].max(st.formation_err_max_m);
                    for (_, d) in &st.arm_dev_max {
                        worst[3] = worst[3].max(d[0].max(d[1]));
                    }
                }
                None => {}
            }
        }
    }
    eprintln!(
        "{name}: {runs} runs, {held} stopped with the object held, {} dropped; worst stop: \
         spread {:.0} ms, to rest {:.2} s, formation error {:.1} mm, arm deviation {:.1} mm",
        dropped.len(),
        worst[0] * 1e3,
        worst[1],
        worst[2] * 1e3,
        worst[3] * 1e3
    );
    (dropped, held, runs)
}

/// The metrics of a stop caused by the cut: it names the silence, the members stopped
/// together (one Stop apart at most), the team came to rest in about T = 2 s (plus the velocity
/// loop's lag), the formation error stayed under `formation_m` (the scenario's own in an
/// undisturbed run, plus a margin: 9 mm in exp1; 0.18 m in exp6, whose flexible board and
/// passive joint let C's platform wander) and the active arm within 4 cm of home (measured
/// worst: 4 mm in exp1, 30 mm in exp6).
fn check_stop(s: &palanquin_report::record::Summary, formation_m: f64, ctx: &str) {
    let stop = s
        .stops
        .first()
        .unwrap_or_else(|| panic!("{ctx}: no stop recorded"));
    assert!(
        stop.cause.starts_with("PeerLost") || stop.cause.starts_with("PlanHorizonExhausted"),
        "{ctx}: {stop:?}"
    );
    assert!(stop.spread_s <= 0.25, "{ctx}: {stop:?}");
    let d = stop
        .duration_s
        .unwrap_or_else(|| panic!("{ctx}: never at rest: {stop:?}"));
    assert!((1.5..3.0).contains(&d), "{ctx}: {stop:?}");
    assert!(stop.formation_err_max_m < formation_m, "{ctx}: {stop:?}");
    for (_, dev) in &stop.arm_dev_max {
        assert!(dev[0] < 0.04 && dev[1] < 0.04, "{ctx}: {stop:?}");
    }
}

#[test]
fn a_three_second_bus_cut_at_any_instant_of_exp1_never_drops_the_box() {
    // The task takes about 22 s; a cut from 21.5 s on still finds the team moving.
    let (dropped, held, runs) = sweep("exp1", &["A", "B"], 21.5, 0.03);
    assert!(
        dropped.is_empty(),
        "{} of {runs}: {dropped:#?}",
        dropped.len()
    );
    // A 3 s cut outlasts the 2.8 s ride-through: the team stops (no resume yet) unless the cut
    // falls before the start or at the end (measured: 175 of 220 held, the rest completed).
    assert!(held * 10 >= runs * 7, "{held} of {runs} stopped held");
}

#[test]
fn a_three_second_bus_cut_at_any_instant_of_exp6_never_drops_the_board() {
    let (dropped, held, runs) = sweep("exp6", &["A", "B", "C"], 36.5, 0.25);
    assert!(
        dropped.is_empty(),
        "{} of {runs}: {dropped:#?}",
        dropped.len()
    );
    // Measured: 330 of 370 held, the rest completed.
    assert!(held * 10 >= runs * 7, "{held} of {runs} stopped held");
}
