//! Real-time factor of the three-robot board world (Exp. 6, formation driving at 0.2 m/s with
//! the board held) over a long run, as a complement to the criterion bench. Wall-clock based:
//! on a loaded machine run it under `/usr/bin/time -f "%U s user"` and divide the simulated
//! time by the user CPU time instead.
//! Run: `cargo run --release -p palanquin-plant --example realtime [simulated seconds]`

use std::time::Instant;

use palanquin_arm_fw::ArmCommand;
use palanquin_plant::{DriveCommand, RobotInput, World, paper};

fn main() {
    let seconds: f64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(200.0);
    let mut world = World::new(paper::exp6(7)).expect("exp6 config");
    let dt = world.dt();
    let a = world.output().truth.effectors[1].actuators;
    let squeeze = ArmCommand {
        actuator_pos: [a[0] + 0.001, a[1] + 0.001, a[2]],
    };
    let mut inp: Vec<RobotInput> = (0..3)
        .map(|i| RobotInput {
            drive: None,
            arm: (i == 1).then_some(squeeze),
            lift: None,
        })
        .collect();
    let steps = (seconds / dt).round() as u64;
    let start = Instant::now();
    for _ in 0..steps {
        let t = world.time();
        for i in inp.iter_mut() {
            i.drive = Some(DriveCommand {
                velocity: [0.2, 0.0, 0.0],
                issued_at: t,
                timeout: None,
                schedule: Default::default(),
            });
        }
        world.step(dt, &inp).expect("step");
    }
    let wall = start.elapsed().as_secs_f64();
    println!(
        "{steps} steps ({seconds} s simulated) in {wall:.3} s wall: {:.0} ns/step, real-time factor {:.0}x; failures: {}",
        wall / steps as f64 * 1e9,
        seconds / wall,
        world.failures().len()
    );
    for f in world.failures() {
        println!("  {f}");
    }
}
