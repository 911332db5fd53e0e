//! A daemon killed at any instant of experiments 1 and 6 (issue 12), in `palanquin sim` with
//! `[[faults]]`: each robot's robotd, each active arm's arm-fw, and both at once (a robot's
//! computer cut from everything, as when its host's link goes down), at every second of exp1
//! and every other second of exp6, two seeds each. Never a drop or a broken board: the team
//! stops with the object held (a member rides the dead one's silence to the instant its motor
//! controller, playing the dead robot's last drive schedule, stops it with the team's
//! time-scaling; a dead arm-fw's drives hold the squeeze softly), or, killed on the last plan,
//! the rest finish and the dead robot's platform drives its plan to rest.

use palanquin_cli::scenario::{self, FaultProcess, Scenario};
use palanquin_cli::sim;
use std::path::PathBuf;

const SEEDS: u64 = 2;

/// `name` with `processes` of `robot` killed at `at` s.
fn with_kill(name: &str, robot: &str, processes: &[FaultProcess], at: f64) -> Scenario {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(format!("{name}.toml"));
    let mut text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{e}"));
    for p in processes {
        let process = match p {
            FaultProcess::Robotd => "robotd",
            FaultProcess::ArmFw => "arm-fw",
        };
        text +=
            &format!("\n[[faults]]\nat_s = {at}\nrobot = \"{robot}\"\nprocess = \"{process}\"\n");
    }
    scenario::parse(&text, &path).unwrap_or_else(|e| panic!("{e}"))
}

/// Kills of `processes` of `robot` at `from`, `from + step`, ... up to `until`: the runs that
/// failed physically or did not stop as the test asks, and (stopped held, finished by the
/// rest) counts.
fn sweep(
    name: &str,
    robot: &str,
    processes: &[FaultProcess],
    (from, step, until): (f64, f64, f64),
) -> (Vec<String>, usize, usize) {
    let mut bad = Vec::new();
    let (mut held, mut finished) = (0, 0);
    let mut worst_arm = 0.0f64;
    let mut at = from;
    while at <= until + 1e-9 {
        let scn = with_kill(name, robot, processes, at);
        for seed in 1..=SEEDS {
            let ctx = format!("{name}: {processes:?} of {robot} killed at {at} s, seed {seed}");
            let rec = sim::run(&scn, seed, &mut |_| {}).unwrap_or_else(|e| panic!("{ctx}: {e}"));
            let s = &rec.summary;
            if let Some(e) = rec.events.iter().find(|e| e.kind == "failure") {
                bad.push(format!("{ctx}: {} at {:.2} s", e.detail, e.t));
                continue;
            }
            // Every run ends with every platform at rest, long before the scenario's limit.
            if s.duration_s >= scn.sim.duration_s - 1.0 {
                bad.push(format!("{ctx}: never came to rest ({:.1} s)", s.duration_s));
                continue;
            }
            let why = s.failure.clone().unwrap_or_default();
            match s.stops.first() {
                Some(st) if !st.cause.starts_with("TaskComplete") => {
                    let cause_ok = ["PeerLost", "PlanHorizonExhausted", "LinkDown"]
                        .iter()
                        .any(|c| st.cause.starts_with(c));
                    if !cause_ok || st.duration_s.is_none() {
                        bad.push(format!("{ctx}: stop {st:?}"));
                        continue;
                    }
                    for (_, d) in &st.arm_dev_max {
                        worst_arm = worst_arm.max(d[0].max(d[1]));
                    }
                    held += 1;
                }
                // Killed after its part was over (the task complete), or on the last plan.
                _ if s.success || why.contains("ended by signal 9") => finished += 1,
                _ => bad.push(format!(
                    "{ctx}: neither stopped nor finished by the rest: {why}"
                )),
            }
        }
        at += step;
    }
    eprintln!(
        "{name}, {processes:?} of {robot}: {held} stopped held, {finished} finished by the rest, \
         {} bad; worst arm deviation in a stop {:.1} mm",
        bad.len(),
        worst_arm * 1e3
    );
    (bad, held, finished)
}

fn assert_sweep(name: &str, robot: &str, processes: &[FaultProcess], range: (f64, f64, f64)) {
    let (bad, held, finished) = sweep(name, robot, processes, range);
    assert!(bad.is_empty(), "{} runs: {bad:#?}", bad.len());
    // The kill falls before the last plan in most runs: the team must have stopped.
    assert!(held > 3 * finished, "{held} stopped, {finished} finished");
}

const EXP1: (f64, f64, f64) = (0.5, 1.0, 21.5);
const EXP6: (f64, f64, f64) = (1.0, 2.0, 37.0);
const ROBOTD: &[FaultProcess] = &[FaultProcess::Robotd];
const ARM_FW: &[FaultProcess] = &[FaultProcess::ArmFw];
const BOTH: &[FaultProcess] = &[FaultProcess::Robotd, FaultProcess::ArmFw];

#[test]
fn exp1_the_leader_s_robotd_killed_at_any_instant() {
    assert_sweep("exp1", "A", ROBOTD, EXP1);
}

#[test]
fn exp1_the_follower_s_robotd_arm_fw_or_both_killed_at_any_instant() {
    for p in [ROBOTD, ARM_FW, BOTH] {
        assert_sweep("exp1", "B", p, EXP1);
    }
}

#[test]
fn exp6_the_leader_c_s_robotd_killed_at_any_instant() {
    assert_sweep("exp6", "C", ROBOTD, EXP6);
}

#[test]
fn exp6_a_s_robotd_killed_at_any_instant() {
    assert_sweep("exp6", "A", ROBOTD, EXP6);
}

#[test]
fn exp6_b_s_robotd_arm_fw_or_both_killed_at_any_instant() {
    for p in [ROBOTD, ARM_FW, BOTH] {
        assert_sweep("exp6", "B", p, EXP6);
    }
}

#[test]
fn an_arm_fw_kill_on_a_robot_without_an_active_arm_is_refused_by_name() {
    let scn = with_kill("exp1", "A", ARM_FW, 3.0);
    let e = sim::run(&scn, 1, &mut |_| {}).expect_err("A has a fork, no arm-fw");
    let msg = e.to_string();
    assert!(msg.contains("robot A") && msg.contains("arm-fw"), "{msg}");
}
