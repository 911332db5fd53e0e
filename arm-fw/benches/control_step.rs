//! Cost of the arm firmware's per-cycle work: forward kinematics (from the previous pose, as in
//! the loop, and from home) and a full `ArmController::step` in stiffness and force mode.
//!
//! `cargo bench -p palanquin-arm-fw --bench control_step -- --warm-up-time 1 --measurement-time 3`

use criterion::{Criterion, criterion_group, criterion_main};
use palanquin_arm_fw::*;
use std::hint::black_box;

fn sensors(g: &ArmGeometry, x: &Pose) -> ArmSensors {
    let l = g.limb_lengths(x);
    ArmSensors {
        actuator_pos: core::array::from_fn(|i| l[i] - g.spring_free_length + 0.002),
        spring_deflection: [-0.002; 3],
    }
}

fn bench(c: &mut Criterion) {
    let g = ArmGeometry::testbed();
    let cfg = ArmControlConfig::default();
    let x = [g.home[0] + 0.02, g.home[1] - 0.01, 0.05];
    let l = g.limb_lengths(&x);
    let near = [x[0] + 1e-4, x[1] - 1e-4, x[2] + 1e-3];
    c.bench_function("fk_from_previous_pose", |b| {
        b.iter(|| forward_kinematics(&g, black_box(&l), black_box(&near), &cfg.fk))
    });
    c.bench_function("fk_from_home", |b| {
        b.iter(|| forward_kinematics(&g, black_box(&l), black_box(&g.home), &cfg.fk))
    });
    let k = [[350.0, 0.0, 0.0], [0.0, 525.0, 0.0], [0.0, 0.0, 90.0]];
    for (name, sp) in [
        (
            "step_stiffness",
            ArmSetpoint::stiffness(g.home, k, [0.0, 44.0, 0.0]),
        ),
        ("step_force", ArmSetpoint::force(&g, [0.0, 44.48, 0.0])),
    ] {
        // Alternate between two nearby poses so that every step runs a real FK iteration.
        let s = [sensors(&g, &x), sensors(&g, &near)];
        let mut ctl = ArmController::new(g, cfg);
        ctl.step(0.002, &s[0], &sp);
        let mut n = 0usize;
        c.bench_function(name, |b| {
            b.iter(|| {
                n += 1;
                ctl.step(black_box(0.002), black_box(&s[n & 1]), black_box(&sp))
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
