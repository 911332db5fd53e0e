//! Teams beyond the paper's two set-ups in `palanquin sim`, each over 20 seeds (issue 13):
//! four robots carry a 4 m beam through an S-curve (three compliant arms and one fork), a mixed
//! team of four with two passive revolute arms carries a crate through it, eight carry a panel
//! past a post that only the front robot sees (the lead passes to it and back), six carry a
//! round table top by its rim through a turn; and teams of 16 and 64 that march in formation
//! without an object through a turn.
//! Every run is the full team: robot cores, arm firmware, plant physics and sealed datagrams.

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

/// Every active arm's largest deviation from home over the run, m (x_a, y_a).
fn worst_arm_dev(r: &Summary) -> f64 {
    r.robots
        .iter()
        .filter_map(|m| m.arm_dev.as_ref())
        .map(|d| d[0].max.max(d[1].max))
        .fold(0.0, f64::max)
}

/// Every seed carries the object more than `min_m` and completes the task, every compliant arm
/// well inside its +-75 mm stroke all the way and the formation within 0.1 m; the records, in
/// seed order from 1.
fn every_seed_carries(s: &Scenario, min_m: f64) -> Vec<RunRecord> {
    (1..=SEEDS)
        .map(|seed| {
            let rec = run(s, seed);
            let r = &rec.summary;
            assert!(r.success, "seed {seed}: {:?}", r.failure);
            assert_eq!(
                r.stop_reason.as_deref(),
                Some("TaskComplete"),
                "seed {seed}"
            );
            assert!(r.distance_carried_m > min_m, "seed {seed}: {r:?}");
            let dev = worst_arm_dev(r);
            assert!(
                dev < 0.04,
                "seed {seed}: an arm {:.1} mm from home",
                dev * 1e3
            );
            assert!(
                r.formation_err.max < 0.1,
                "seed {seed}: formation error {:.3} m",
                r.formation_err.max
            );
            rec
        })
        .collect()
}

#[test]
fn four_robots_carry_the_beam_through_the_s_curve_in_every_seed() {
    let s = scenario("beam4");
    assert_eq!(s.robot_names().len(), 4);
    for rec in every_seed_carries(&s, 12.0) {
        // Three compliant arms.
        let arms = rec.summary.robots.iter().filter(|m| m.arm_dev.is_some());
        assert_eq!(arms.count(), 3);
    }
}

#[test]
fn eight_robots_carry_the_panel_past_the_hidden_post_handing_the_lead_over_and_back() {
    let s = scenario("panel8");
    assert_eq!(s.robot_names().len(), 8);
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
            r.min_clearance_m.unwrap() > 0.25,
            "seed {seed}: clearance {:?}",
            r.min_clearance_m
        );
        // Every member ends with the task complete: none was judged lost across the lead's
        // passing (a follower's Status goes only to whoever leads).
        let stops: Vec<&str> = rec
            .events
            .iter()
            .filter(|e| e.kind == "stop")
            .map(|e| e.detail.as_str())
            .collect();
        assert_eq!(stops.len(), 8, "seed {seed}: {stops:?}");
        assert!(
            stops.iter().all(|d| d.contains("TaskComplete")),
            "seed {seed}: {stops:?}"
        );
        let dev = worst_arm_dev(r);
        assert!(
            dev < 0.04,
            "seed {seed}: an arm {:.1} mm from home",
            dev * 1e3
        );
    }
}

#[test]
fn a_mixed_team_with_passive_arms_carries_the_crate_through_the_s_curve_in_every_seed() {
    let s = scenario("mixed4");
    let w = s.world(1);
    let passive = w
        .robots
        .iter()
        .filter(|r| {
            matches!(
                r.effector,
                palanquin_plant::config::EffectorConfig::PassiveRevolute(_)
            )
        })
        .count();
    assert_eq!((w.robots.len(), passive), (4, 2));
    every_seed_carries(&s, 12.0);
}

#[test]
fn six_robots_carry_the_round_table_top_by_its_rim_through_the_turn_in_every_seed() {
    let s = scenario("table6");
    let w = s.world(1);
    assert_eq!(w.robots.len(), 6);
    assert!(matches!(
        w.object,
        Some(palanquin_plant::config::ObjectConfig::Table(_))
    ));
    for (rec, seed) in every_seed_carries(&s, 10.0).iter().zip(1..) {
        let arms = rec.summary.robots.iter().filter(|m| m.arm_dev.is_some());
        assert_eq!(arms.count(), 6);
        // The top turned with the formation through the 90-degree turn.
        let last = rec.object.last().expect("object samples");
        assert!(
            (last.pose[2] - core::f64::consts::FRAC_PI_2).abs() < 0.1,
            "seed {seed}: the top ends at {:.3} rad",
            last.pose[2]
        );
        // Every palm kept its squeeze on the rim from the first second to the end (the
        // arms' 44 N preload; a palm that lost the rim would read 0).
        for o in rec.object.iter().filter(|o| o.t > 1.0) {
            for (k, n) in o.normal.iter().enumerate() {
                assert!(
                    (30.0..60.0).contains(n),
                    "seed {seed}: {} presses {n:.1} N at {:.2} s",
                    rec.robots[k].name,
                    o.t
                );
            }
        }
    }
}

/// The smallest gap between two platforms' footprints over the run (the plant does not model
/// robot-robot contact: a marching team must keep its members apart by itself), m, with the
/// pair and the time.
fn closest_pair(rec: &RunRecord, radius: &[f64]) -> (f64, usize, usize, f64) {
    let mut worst = (f64::INFINITY, 0, 0, 0.0);
    let samples = rec.series.iter().map(Vec::len).min().unwrap_or(0);
    for k in 0..samples {
        for i in 0..rec.series.len() {
            let a = rec.series[i][k].pose;
            for j in 0..i {
                let b = rec.series[j][k].pose;
                let gap = (a[0] - b[0]).hypot(a[1] - b[1]) - radius[i] - radius[j];
                if gap < worst.0 {
                    worst = (gap, j, i, rec.series[i][k].t);
                }
            }
        }
    }
    worst
}

/// Every seed marches the formation frame more than `min_m` and completes the task, every
/// member within `formation_max_m` of its place and every platform at least 0.2 m clear of
/// every other all the way (their start spacing leaves 0.3 m or more).
fn every_seed_marches(name: &str, members: usize, min_m: f64, formation_max_m: f64) {
    let s = scenario(name);
    let w = s.world(1);
    assert_eq!(w.robots.len(), members);
    assert!(w.object.is_none(), "{name} marches without an object");
    let radius: Vec<f64> = w
        .robots
        .iter()
        .map(|r| r.platform.footprint_radius)
        .collect();
    for seed in 1..=SEEDS {
        let rec = run(&s, seed);
        let r = &rec.summary;
        assert!(r.success, "{name} seed {seed}: {:?}", r.failure);
        assert_eq!(
            r.stop_reason.as_deref(),
            Some("TaskComplete"),
            "{name} seed {seed}"
        );
        assert!(r.distance_carried_m > min_m, "{name} seed {seed}: {r:?}");
        assert!(
            r.formation_err.max < formation_max_m,
            "{name} seed {seed}: formation error {:.3} m",
            r.formation_err.max
        );
        assert!(
            rec.object.is_empty(),
            "{name}: no object, no object samples"
        );
        assert!(rec.robots.iter().all(|m| m.arm == "none"));
        assert!(r.robots.iter().all(|m| m.arm_dev.is_none()));
        let (gap, a, b, t) = closest_pair(&rec, &radius);
        assert!(
            gap > 0.2,
            "{name} seed {seed}: {} and {} {:.3} m apart at {t:.1} s",
            rec.robots[a].name,
            rec.robots[b].name,
            gap
        );
        let stops = rec.events.iter().filter(|e| e.kind == "stop").count();
        assert_eq!(stops, members, "{name} seed {seed}: every member stops");
    }
}

#[test]
fn sixteen_robots_march_in_formation_through_the_turn_in_every_seed() {
    every_seed_marches("march16", 16, 19.0, 0.25);
}

#[test]
fn sixty_four_robots_march_in_formation_through_the_turn_in_every_seed() {
    every_seed_marches("march64", 64, 22.0, 0.4);
}
