//! What `palanquin sim` costs per simulated second as the team grows, against the plant alone
//! at the same team (issue 13): carrying, exp1 (2 robots), exp6 (3), beam4 (4), table6 (6),
//! panel8 (8); marching without an object, a formation of 2, 4, 8, 16, 32 and 64
//! (`common::march_scenario`, march64's course and speeds), with the ratio of each to the 8
//! that march. The sim runs
//! every robot core, every arm-fw core at 500 Hz, the sealed bus and the plant at 1 kHz; the
//! plant alone steps the same world at 1 kHz with the sensors read as the sim reads them (the
//! arm's every other step, odometry every tenth), every platform commanded to stand and every
//! active arm squeezing (every contact loaded). Each figure is the
//! median of five runs, measured in the same process one after the other, so the ratios
//! (sim / plant, per member) are what to compare across machines.
//!
//! `cargo bench -p palanquin-cli --bench team_cost`

mod common;

use palanquin_arm_fw::ArmCommand;
use palanquin_cli::scenario::Scenario;
use palanquin_cli::{scenario, sim};
use palanquin_plant::config::EffectorConfig;
use palanquin_plant::{DriveCommand, RobotInput, World};
use std::path::PathBuf;
use std::time::Instant;

const RUNS: usize = 5;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    // `cargo bench` passes `--bench`; a filter argument picks scenarios by name.
    let filter: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .collect();
    let picked = |name: &str| filter.is_empty() || filter.iter().any(|f| name.contains(f.as_str()));
    println!(
        "| scenario | members | sim, ms per simulated s | plant alone, ms per simulated s | sim / plant | sim per member, ms per simulated s |"
    );
    println!("|---|---|---|---|---|---|");
    for name in ["exp1", "exp6", "beam4", "table6", "panel8"] {
        if !picked(name) {
            continue;
        }
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../scenarios")
            .join(format!("{name}.toml"));
        let scn = scenario::load(&path).expect("the scenario loads");
        let (s, p) = cost(&scn);
        row(name, scn.robot_names().len(), s, p);
    }
    let dir = std::env::temp_dir().join(format!("palanquin-team-cost-{}", std::process::id()));
    let mut eight = None;
    let mut ratios = Vec::new();
    for n in [2, 4, 8, 16, 32, 64] {
        let name = format!("march{n}");
        if !picked(&name) {
            continue;
        }
        let scn = common::march_scenario(&dir, n, &[[13.0, 0.0], [13.0, 14.0]], 20.0);
        let (s, p) = cost(&scn);
        row(&name, n, s, p);
        if n == 8 {
            eight = Some(s);
        }
        ratios.push((n, s));
    }
    let _ = std::fs::remove_dir_all(&dir);
    if let Some(e) = eight {
        let r: Vec<String> = ratios
            .iter()
            .map(|(n, s)| format!("{n}: {:.2}", s / e))
            .collect();
        println!(
            "\nmarching sim cost against the 8 that march: {}",
            r.join(", ")
        );
    }
}

fn row(name: &str, n: usize, s: f64, p: f64) {
    println!(
        "| {name} | {n} | {s:.2} | {p:.2} | {:.1} | {:.2} |",
        s / p,
        s / n as f64
    );
}

/// Median ms of wall time per simulated second: the sim, and the plant alone.
fn cost(scn: &Scenario) -> (f64, f64) {
    let sim_ms: Vec<f64> = (1..=RUNS as u64)
        .map(|seed| {
            let t = Instant::now();
            let rec = sim::run(scn, seed, &mut |_| {}).expect("the scenario runs");
            1e3 * t.elapsed().as_secs_f64() / rec.summary.duration_s
        })
        .collect();
    let plant_ms: Vec<f64> = (1..=RUNS as u64)
        .map(|seed| {
            let mut world = World::new(scn.world(seed)).expect("the world builds");
            let dt = world.dt();
            // Every platform commanded to stand (fresh commands: no watchdog braking) and
            // every active arm 1 mm out on its forward limbs (a squeeze): every contact
            // is loaded, as while the team carries.
            let mut inputs: Vec<RobotInput> = world
                .output()
                .truth
                .effectors
                .iter()
                .zip(&world.config().robots)
                .map(|(e, r)| RobotInput {
                    drive: Some(DriveCommand {
                        velocity: [0.0; 3],
                        issued_at: 0.0,
                        timeout: None,
                        schedule: Default::default(),
                    }),
                    arm: matches!(r.effector, EffectorConfig::ActiveArm(_)).then_some(ArmCommand {
                        actuator_pos: [
                            e.actuators[0] + 0.001,
                            e.actuators[1] + 0.001,
                            e.actuators[2],
                        ],
                    }),
                    lift: None,
                })
                .collect();
            let steps = (10.0 / dt).round() as u64;
            let t = Instant::now();
            for k in 0..steps {
                let now = world.time();
                for i in &mut inputs {
                    if let Some(d) = &mut i.drive {
                        d.issued_at = now;
                    }
                }
                world.step_physics(dt, &inputs).expect("step");
                if k.is_multiple_of(2) {
                    std::hint::black_box(world.read_sensors());
                }
                if k.is_multiple_of(10) {
                    std::hint::black_box(world.read_truth());
                }
            }
            1e3 * t.elapsed().as_secs_f64() / (steps as f64 * dt)
        })
        .collect();
    (median(sim_ms), median(plant_ms))
}
