//! The paper's experiments in `palanquin sim`, each over 20 seeds, asserting the outcomes the
//! paper reports (issue 4). Every run is the full team: robot cores, arm firmware, plant
//! physics and sealed datagrams over the seeded bus model.

use palanquin_cli::scenario::{self, Scenario};
use palanquin_cli::sim;
use palanquin_report::record::{RunRecord, Summary};
use std::path::PathBuf;

const SEEDS: u64 = 20;

fn scenario(name: &str) -> Scenario {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(format!("{name}.toml"));
    scenario::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

fn run(s: &Scenario, seed: u64) -> RunRecord {
    sim::run(s, seed, &mut |_| {}).unwrap_or_else(|e| panic!("{}: seed {seed}: {e}", s.title))
}

fn seeds(s: &Scenario) -> Vec<Summary> {
    (1..=SEEDS).map(|seed| run(s, seed).summary).collect()
}

fn failures(runs: &[Summary]) -> Vec<String> {
    runs.iter()
        .filter(|r| !r.success)
        .map(|r| format!("seed {}: {:?}", r.seed, r.failure))
        .collect()
}

/// The compliant arm's robot's metrics (the only one with an active arm in these set-ups).
fn arm(r: &Summary) -> &palanquin_report::record::RobotMetrics {
    r.robots
        .iter()
        .find(|m| m.arm_dev.is_some())
        .expect("a robot with the active arm")
}

/// Fraction of the datagrams the bus model lost, over all runs and links.
fn loss_rate(runs: &[Summary]) -> f64 {
    let (lost, sent) = runs
        .iter()
        .flat_map(|r| &r.links)
        .fold((0u64, 0u64), |(l, s), k| (l + k.lost, s + k.sent));
    lost as f64 / sent as f64
}

fn mean(xs: impl Iterator<Item = f64>) -> f64 {
    let v: Vec<f64> = xs.collect();
    v.iter().sum::<f64>() / v.len() as f64
}

#[test]
fn exp1_every_seed_carries_the_box_and_the_arm_keeps_its_margin() {
    let runs = seeds(&scenario("exp1"));
    assert!(failures(&runs).is_empty(), "{:#?}", failures(&runs));
    for r in &runs {
        let dev = arm(r).arm_dev.unwrap();
        // Workspace: the actuators' stroke is +-75 mm about home; keep well inside it.
        assert!(
            dev[0].max < 0.04 && dev[1].max < 0.04,
            "seed {}: arm {:?}",
            r.seed,
            dev
        );
        assert!(
            dev[2].max < 3f64.to_radians(),
            "seed {}: arm angle {}",
            r.seed,
            dev[2].max
        );
        assert!(r.distance_carried_m > 5.5);
    }
}

#[test]
fn exp2_force_control_trades_the_arm_s_restoring_stiffness_for_the_squeeze() {
    // The paper: in force control the forces are held near desired, but nothing restores the
    // arm's pose. Our model shows the trade-off (see the issue note for why the angle grows
    // less than on the testbed: the platforms are velocity controlled and A's stiff fork sets
    // the box's heading, so the arm's mode changes forces, not the geometry).
    let (s1, s2) = (seeds(&scenario("exp1")), seeds(&scenario("exp2")));
    assert!(failures(&s2).is_empty(), "{:#?}", failures(&s2));
    let squeeze = |runs: &[Summary]| mean(runs.iter().map(|r| arm(r).force_err.unwrap()[1].rms));
    let moment = |runs: &[Summary]| mean(runs.iter().map(|r| arm(r).force_err.unwrap()[2].rms));
    let angle = |runs: &[Summary]| mean(runs.iter().map(|r| arm(r).arm_dev.unwrap()[2].rms));
    assert!(
        squeeze(&s2) < 0.5 * squeeze(&s1),
        "squeeze error: force {} vs stiffness {}",
        squeeze(&s2),
        squeeze(&s1)
    );
    assert!(
        moment(&s2) < 0.5 * moment(&s1),
        "moment error: force {} vs stiffness {}",
        moment(&s2),
        moment(&s1)
    );
    assert!(
        angle(&s2) > 0.9 * angle(&s1),
        "arm angle: force {} vs stiffness {}",
        angle(&s2),
        angle(&s1)
    );
}

#[test]
fn exp3_two_handovers_and_never_two_leaders() {
    let s = scenario("exp3");
    for seed in 1..=SEEDS {
        let rec = run(&s, seed);
        let r = &rec.summary;
        assert!(r.success, "seed {seed}: {:?}", r.failure);
        assert_eq!(
            r.handovers_s.len(),
            2,
            "seed {seed}: handovers at {:?}",
            r.handovers_s
        );
        assert!(
            r.min_clearance_m.unwrap() > 0.2,
            "seed {seed}: clearance {:?}",
            r.min_clearance_m
        );
        // Never two accepted leaders: at every recorded instant exactly one robot leads, except
        // across a handover's few milliseconds when the old one still waits for the new epoch
        // (it publishes nothing the followers accept then: the epoch check drops it).
        let n = rec.series[0].len();
        let two = (0..n)
            .filter(|&k| rec.series.iter().filter(|s| s[k].leader == 1).count() > 1)
            .count();
        assert!(
            two <= 2,
            "seed {seed}: {two} samples with two robots leading"
        );
        let handover_stops = rec
            .events
            .iter()
            .filter(|e| e.kind == "plan_failed")
            .count();
        assert_eq!(handover_stops, 0);
    }
}

#[test]
fn exp4_and_exp5_the_look_ahead_keeps_the_arm_home_despite_a_10_percent_error() {
    let (s4, s5) = (seeds(&scenario("exp4")), seeds(&scenario("exp5")));
    assert!(
        failures(&s4).is_empty() && failures(&s5).is_empty(),
        "{:?} {:?}",
        failures(&s4),
        failures(&s5)
    );
    for r in s4.iter().chain(&s5) {
        let dev = arm(r).arm_dev.unwrap();
        assert!(
            dev[0].max < 0.04 && dev[1].max < 0.04,
            "seed {}: {:?}",
            r.seed,
            dev
        );
    }
}

#[test]
fn exp5_without_look_ahead_fails_or_deviates_several_times_more() {
    let (with, without) = (seeds(&scenario("exp5")), seeds(&scenario("exp5_nola")));
    let dev = |r: &Summary| {
        let d = arm(r).arm_dev.unwrap();
        d[0].max.max(d[1].max)
    };
    for (w, n) in with.iter().zip(&without) {
        assert!(
            !n.success || dev(n) > 3.0 * dev(w),
            "seed {}: without {} vs with {}",
            n.seed,
            dev(n),
            dev(w)
        );
    }
}

#[test]
fn exp1_survives_twenty_percent_loss_on_the_bus() {
    let mut s = scenario("exp1");
    s.bus.loss = 0.2;
    let runs = seeds(&s);
    assert!(failures(&runs).is_empty(), "{:#?}", failures(&runs));
    let rate = loss_rate(&runs);
    assert!((0.18..0.22).contains(&rate), "loss rate {rate}");
    // Followers had to ride their horizon through lost plans.
    assert!(
        runs.iter()
            .any(|r| r.robots.iter().any(|m| m.oldest_plan_s > 0.05))
    );
}

#[test]
fn the_same_seed_gives_an_identical_summary() {
    let s = scenario("exp3");
    let a = serde_json::to_string(&run(&s, 7).summary).unwrap();
    let b = serde_json::to_string(&run(&s, 7).summary).unwrap();
    assert_eq!(a, b);
    let c = serde_json::to_string(&run(&s, 8).summary).unwrap();
    assert_ne!(a, c, "different seeds must differ (slip noise)");
}

#[test]
fn odometry_errors_the_look_ahead_carries_10_m_and_without_it_the_box_falls_within_about_1_m() {
    let (with, without) = (
        seeds(&scenario("odometry")),
        seeds(&scenario("odometry_nola")),
    );
    for (w, n) in with.iter().zip(&without) {
        assert!(
            w.success,
            "seed {}: with look-ahead {:?}",
            w.seed, w.failure
        );
        assert!(
            w.distance_carried_m >= 10.0,
            "seed {}: carried {}",
            w.seed,
            w.distance_carried_m
        );
        assert!(
            !n.success,
            "seed {}: without look-ahead it succeeded",
            n.seed
        );
        assert!(
            n.distance_carried_m < 1.5,
            "seed {}: without look-ahead carried {}",
            n.seed,
            n.distance_carried_m
        );
    }
}

#[test]
fn exp1_survives_twenty_percent_bursty_loss_through_netsims_model() {
    // Gilbert-Elliott loss on both directions of the A-B link: p = 0.125, r = 0.5, every datagram
    // lost in the bad state: loss rate p / (p + r) = 20 %, mean burst 1 / r = 2 datagrams.
    let mut s = scenario("exp1");
    let net = palanquin_netsim::NetworkConfig::from_toml_str(
        r#"
[network]
seed = 11
[[network.links]]
name = "A-B"
a = "A"
b = "B"
[network.links.both.impairment]
delay = { time_ms = 3.0, jitter_ms = 1.0 }
loss = { model = "gemodel", p = 0.125, r = 0.5, one_minus_h = 1.0, one_minus_k = 0.0 }
"#,
    )
    .unwrap();
    s.network = Some(net);
    let runs = seeds(&s);
    assert!(failures(&runs).is_empty(), "{:#?}", failures(&runs));
    let rate = loss_rate(&runs);
    assert!((0.17..0.23).contains(&rate), "loss rate {rate}");
}

#[test]
fn exp6_the_board_is_carried_through_the_turn_in_at_least_95_percent_of_seeds() {
    let runs = seeds(&scenario("exp6"));
    let ok = runs.iter().filter(|r| r.success).count();
    assert!(
        ok * 100 >= 95 * runs.len(),
        "{ok} of {}: {:#?}",
        runs.len(),
        failures(&runs)
    );
    for r in runs.iter().filter(|r| r.success) {
        assert!(
            r.distance_carried_m > 5.0,
            "seed {}: {}",
            r.seed,
            r.distance_carried_m
        );
    }
}

#[test]
fn exp6_survives_twenty_percent_loss_on_the_bus() {
    let mut s = scenario("exp6");
    s.bus.loss = 0.2;
    let runs = seeds(&s);
    let ok = runs.iter().filter(|r| r.success).count();
    assert!(
        ok * 100 >= 95 * runs.len(),
        "{ok} of {}: {:#?}",
        runs.len(),
        failures(&runs)
    );
}

#[test]
fn exp1_carries_the_box_with_clocks_hours_apart_and_drifting_200_ppm() {
    // Each robot's clock: its own offset (hours) and drift; plans carry sender time and every
    // receiver converts them with the offset it estimates from the traffic.
    let mut s = scenario("exp1");
    for (name, offset_s, drift_ppm) in [("A", 3.0 * 3600.0, 200.0), ("B", -2.0 * 3600.0, -200.0)] {
        let m = s.members.iter_mut().find(|m| m.name == name);
        match m {
            Some(m) => {
                m.clock_offset_s = offset_s;
                m.clock_drift_ppm = drift_ppm;
            }
            None => panic!("exp1 has no [[members]] entry for {name}"),
        }
    }
    let runs: Vec<Summary> = (1..=5).map(|seed| run(&s, seed).summary).collect();
    assert!(failures(&runs).is_empty(), "{:#?}", failures(&runs));
    let base: Vec<Summary> = (1..=5)
        .map(|seed| run(&scenario("exp1"), seed).summary)
        .collect();
    for (r, b) in runs.iter().zip(&base) {
        // The carry is as good as with synchronised clocks (within a few millimetres).
        let (d, e) = (
            arm(r).arm_dev.unwrap()[1].max,
            arm(b).arm_dev.unwrap()[1].max,
        );
        assert!((d - e).abs() < 0.005, "seed {}: arm y {d} vs {e}", r.seed);
    }
}
