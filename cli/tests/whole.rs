//! The whole task in `palanquin sim` (issue 14), each scenario over 20 seeds: experiment 1 from
//! a dispersed start to the box released at the goal; experiment 6 (three robots, the flexible
//! board, A's fork under its centre) likewise; sixteen robots that gather from a
//! scattered start, march through a turn and disperse; experiment 1 aborted during the lift
//! and during the carry. Asserted in every seed: every phase reached in order by every member
//! (the abort's tail after the phase it left), no member entering a phase before every member
//! confirmed the one before (release only after every member confirmed lower), nothing dropped,
//! the squeeze's peak in the grasp within 10 % of the preload, and the object resting on a
//! support at the end.

use palanquin_cli::scenario::{self, Scenario};
use palanquin_cli::sim;
use palanquin_report::record::{Event, RunRecord};
use palanquin_robot::core::{Phase, TaskKind};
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

fn phase_of(name: &str) -> Phase {
    let all = [
        Phase::Gather,
        Phase::Approach,
        Phase::Grasp,
        Phase::Lift,
        Phase::Carry,
        Phase::Lower,
        Phase::Release,
        Phase::Retreat,
        Phase::March,
        Phase::Disperse,
        Phase::Done,
    ];
    *all.iter()
        .find(|p| p.name() == name)
        .unwrap_or_else(|| panic!("no phase {name}"))
}

/// A member's id, its `(time, phase)` entries and its `(time, phase)` confirmations.
type Lived = (u16, Vec<(f64, Phase)>, Vec<(f64, Phase)>);

/// Each member's entries and confirmations.
fn lived(rec: &RunRecord) -> Vec<Lived> {
    rec.robots
        .iter()
        .map(|r| {
            let of = |kind: &str| -> Vec<(f64, Phase)> {
                rec.events
                    .iter()
                    .filter(|e: &&Event| e.robot == r.id && e.kind == kind)
                    .map(|e| (e.t, phase_of(&e.detail)))
                    .collect()
            };
            (r.id, of("phase"), of("phase_done"))
        })
        .collect()
}

/// The phase guarantee over the whole run, from the record's events: every member lives
/// `expected` in order; each entry into a phase by any member comes after every member
/// confirmed the phase before it (in `expected`), except the jump an abort makes from the
/// phase it left (that phase was not finished).
fn check_phases(rec: &RunRecord, seed: u64, expected: &[Phase], abort_from: Option<Phase>) {
    let members = lived(rec);
    for (id, entries, _) in &members {
        let seq: Vec<Phase> = entries.iter().map(|e| e.1).collect();
        assert_eq!(seq, expected, "seed {seed}: member {id} lived {seq:?}");
    }
    for (id, entries, _) in &members {
        for (k, &(t, p)) in entries.iter().enumerate().skip(1) {
            let before = entries[k - 1].1;
            if Some(before) == abort_from {
                continue;
            }
            for (other, _, done) in &members {
                let confirmed = done.iter().any(|&(td, q)| q == before && td <= t + 1e-9);
                assert!(
                    confirmed,
                    "seed {seed}: member {id} entered {p:?} at {t:.3} s before member {other} \
                     confirmed {before:?}"
                );
            }
        }
    }
}

fn no_failure(rec: &RunRecord, seed: u64) {
    let failures: Vec<&Event> = rec.events.iter().filter(|e| e.kind == "failure").collect();
    assert!(failures.is_empty(), "seed {seed}: {failures:?}");
    assert!(
        rec.summary.success,
        "seed {seed}: {:?}",
        rec.summary.failure
    );
}

/// The grasp's squeeze peak against the active arm's preload (44 N in exp1).
fn grasp_within_preload(rec: &RunRecord, seed: u64, preload: f64) {
    let g = rec
        .summary
        .phases
        .iter()
        .find(|p| p.phase == "grasp")
        .unwrap_or_else(|| panic!("seed {seed}: no grasp phase"));
    let peak = g.squeeze_max_n.expect("a squeeze in the grasp");
    assert!(
        (peak - preload).abs() <= 0.1 * preload,
        "seed {seed}: the squeeze peaked at {peak:.1} N in the grasp, preload {preload} N"
    );
}

#[test]
fn experiment_1_from_a_dispersed_start_to_the_box_released_at_the_goal_in_every_seed() {
    let s = scenario("exp1_whole");
    for seed in 1..=SEEDS {
        let rec = run(&s, seed);
        no_failure(&rec, seed);
        check_phases(&rec, seed, TaskKind::Carry.sequence(), None);
        grasp_within_preload(&rec, seed, 44.0);
        let r = &rec.summary;
        assert!(r.distance_carried_m > 5.5, "seed {seed}: {r:?}");
        // The arm stays well inside its stroke through the carry; the formation holds.
        for m in &r.robots {
            if let Some(d) = &m.arm_dev {
                assert!(
                    d[0].max.max(d[1].max) < 0.04,
                    "seed {seed}: {} {d:?}",
                    m.name
                );
            }
        }
        assert!(
            r.formation_err.max < 0.1,
            "seed {seed}: {:?}",
            r.formation_err
        );
    }
}

#[test]
fn experiment_6_from_a_dispersed_start_to_the_board_set_down_at_the_goal_in_every_seed() {
    let s = scenario("exp6_whole");
    for seed in 1..=SEEDS {
        let rec = run(&s, seed);
        no_failure(&rec, seed);
        check_phases(&rec, seed, TaskKind::Carry.sequence(), None);
        grasp_within_preload(&rec, seed, 4.45);
        let r = &rec.summary;
        assert!(r.distance_carried_m > 5.0, "seed {seed}: {r:?}");
    }
}

#[test]
fn sixteen_robots_gather_from_a_scattered_start_march_and_disperse_in_every_seed() {
    let s = scenario("march16_whole");
    for seed in 1..=SEEDS {
        let rec = run(&s, seed);
        no_failure(&rec, seed);
        check_phases(&rec, seed, TaskKind::March.sequence(), None);
        let r = &rec.summary;
        assert!(r.distance_carried_m > 18.0, "seed {seed}: {r:?}");
        assert!(
            r.formation_err.max < 0.2,
            "seed {seed}: {:?}",
            r.formation_err
        );
    }
}

/// An abort by the operator: the team puts the box down on what is under it and lets go.
fn every_seed_aborts_safely(name: &str, from: Phase) {
    let s = scenario(name);
    let seq = TaskKind::Carry.sequence();
    let k = seq.iter().position(|p| *p == from).unwrap();
    let tail = TaskKind::Carry.abort_to(from);
    let j = seq.iter().position(|p| *p == tail).unwrap();
    let expected: Vec<Phase> = seq[..=k].iter().chain(&seq[j..]).copied().collect();
    for seed in 1..=SEEDS {
        let rec = run(&s, seed);
        no_failure(&rec, seed);
        let aborts: Vec<&Event> = rec.events.iter().filter(|e| e.kind == "abort").collect();
        assert_eq!(aborts.len(), 1, "seed {seed}: {aborts:?}");
        assert!(
            aborts[0].detail.ends_with(from.name()),
            "seed {seed}: {aborts:?}"
        );
        check_phases(&rec, seed, &expected, Some(from));
    }
}

#[test]
fn an_abort_during_the_lift_puts_the_box_back_and_lets_go_in_every_seed() {
    every_seed_aborts_safely("exp1_abort_lift", Phase::Lift);
}

#[test]
fn an_abort_during_the_carry_stops_puts_the_box_down_and_lets_go_in_every_seed() {
    every_seed_aborts_safely("exp1_abort_carry", Phase::Carry);
}
