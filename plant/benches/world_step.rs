//! Physics steps per second of the three-robot board world (Exp. 6) on one core, and the
//! resulting real-time factor at 1 kHz. The formation drives straight at 0.2 m/s with the board
//! held (robot B's actuators set 1 mm out on the forward limbs, a squeeze of a few newtons), so
//! every contact is active; a second figure steps as `palanquin sim` does (physics every step,
//! sensors when a loop reads them), the plant's share of a sim step. Run:
//! `cargo bench -p palanquin-plant --bench world_step -- --warm-up-time 1 --measurement-time 3`
//! Real-time factor = 1000 steps per simulated second / measured steps per second... i.e.
//! `(1 ms) / (time per step)`.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use palanquin_arm_fw::ArmCommand;
use palanquin_plant::{DriveCommand, RobotInput, World, paper};

fn bench(c: &mut Criterion) {
    let mut world = World::new(paper::exp6(7)).expect("exp6 config");
    let dt = world.dt();
    let a = world.output().truth.effectors[1].actuators;
    let squeeze = ArmCommand {
        actuator_pos: [a[0] + 0.001, a[1] + 0.001, a[2]],
    };
    let mut inp: Vec<RobotInput> = (0..3)
        .map(|i| RobotInput {
            drive: Some(DriveCommand {
                velocity: [0.2, 0.0, 0.0],
                issued_at: 0.0,
                timeout: None,
                schedule: Default::default(),
            }),
            arm: (i == 1).then_some(squeeze),
            lift: None,
        })
        .collect();
    // Every command fresh at the world's time (the watchdog never trips).
    let stamp = |world: &World, inp: &mut [RobotInput]| {
        for i in inp.iter_mut() {
            if let Some(d) = &mut i.drive {
                d.issued_at = world.time();
            }
        }
    };
    let step = |world: &mut World, inp: &mut [RobotInput]| {
        stamp(world, inp);
        world.step(dt, inp).expect("step");
    };
    // Settle the grasp and lift, and check the board really is carried.
    for _ in 0..2000 {
        step(&mut world, &mut inp);
    }
    assert!(
        world.failures().is_empty(),
        "bench world failed: {:?}",
        world.failures()
    );
    assert_eq!(world.stability().substeps, 1);
    let mut g = c.benchmark_group("plant");
    const STEPS: u64 = 1000;
    g.throughput(Throughput::Elements(STEPS));
    g.bench_function("exp6_board_world_1000_steps", |b| {
        b.iter(|| {
            for _ in 0..STEPS {
                step(&mut world, &mut inp);
            }
        });
    });
    // What `palanquin sim` pays the plant per step: physics every step, the arm's sensors
    // every other step (arm-fw at 500 Hz), odometry every tenth (robotd at 100 Hz). Its
    // inverse bounds the sim's real-time factor from above: 1 ms over this time per step.
    let mut k = 0u64;
    g.bench_function("exp6_as_sim_reads_it_1000_steps", |b| {
        b.iter(|| {
            for _ in 0..STEPS {
                stamp(&world, &mut inp);
                world.step_physics(dt, &inp).expect("step");
                if k.is_multiple_of(2) {
                    std::hint::black_box(world.read_sensors());
                }
                k += 1;
            }
        });
    });
    g.finish();
    assert!(
        !world.output().truth.object.gone,
        "the board fell during the benchmark: {:?}",
        world.failures()
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
