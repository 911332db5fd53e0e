//! The active arm with the real arm-fw controller in the loop, against a fixed wall:
//! the stiffness law holds in steady state, and stiffness / force step responses settle.

mod common;

use common::{Rig, force_setpoint, stiffness_setpoint};
use palanquin_arm_fw::ArmGeometry;
use palanquin_plant::config::{
    ActiveArmConfig, EffectorConfig, Face, Grasp, ObjectConfig, PlatformConfig, RobotConfig,
    WallConfig, WorldConfig,
};
use palanquin_plant::paper::EXP1_ARM_STIFFNESS;

/// Robot B at the origin facing +x; a wall whose face is `dx` short of the palm's home line.
fn wall_world(dx: f64) -> WorldConfig {
    let home = ArmGeometry::testbed().home;
    WorldConfig {
        seed: 3,
        physics_rate_hz: 1000.0,
        gravity: 9.81,
        robots: vec![RobotConfig {
            name: "B".into(),
            initial_pose: [0.0; 3],
            platform: PlatformConfig::labmate(),
            effector: EffectorConfig::ActiveArm(ActiveArmConfig::default()),
            grasp: Grasp::Face(Face::MinusX),
            range_sensor: None,
            station: None,
        }],
        // The palm's home contact point is at world (y_a, -x_a); the wall's normal faces it.
        object: Some(ObjectConfig::Wall(WallConfig {
            pose: [home[1] - dx, -home[0], core::f64::consts::PI],
            length: 1.0,
            friction: 0.8,
        })),
        contact: Default::default(),
        obstacles: vec![],
        supports: vec![],
    }
}

/// Mean of the truth wrench over `seconds`.
fn mean_wrench(rig: &mut Rig, seconds: f64) -> ([f64; 3], [f64; 3]) {
    let n = (seconds / rig.world.dt()) as usize;
    let (mut w, mut p) = ([0.0; 3], [0.0; 3]);
    for _ in 0..n {
        let o = rig.step();
        for k in 0..3 {
            w[k] += o.truth.effectors[0].wrench[k] / n as f64;
            p[k] += o.truth.effectors[0].palm_pose[k] / n as f64;
        }
    }
    (w, p)
}

#[test]
fn stiffness_control_against_a_wall_settles_at_preload_plus_k_dx() {
    let home = ArmGeometry::testbed().home;
    let preload = [0.0, 44.0, 0.0];
    // Displacements of the desired pose x0 from the wall-constrained pose: y by the wall, x by
    // an offset x0 (held by friction), theta by a rotated x0 (held by the line contact).
    for (dx, x0_off) in [
        (0.01, [0.0, 0.0, 0.0]),
        (0.02, [0.01, 0.0, 0.0]),
        (0.01, [0.0, 0.0, 0.02]),
    ] {
        let mut sp = stiffness_setpoint(EXP1_ARM_STIFFNESS, preload);
        for k in 0..3 {
            sp.x0[k] = home[k] + x0_off[k];
        }
        let mut rig = Rig::new(wall_world(dx), sp);
        rig.run(2.0);
        let (f, x) = mean_wrench(&mut rig, 0.5);
        assert!(
            rig.world.failures().is_empty(),
            "{:?}",
            rig.world.failures()
        );
        for k in 0..3 {
            let expect = preload[k] + EXP1_ARM_STIFFNESS[k][k] * (sp.x0[k] - x[k]);
            // 2 % of the component, with a floor of 2 % of the squeeze (resp. 2 % of 1 N m).
            let tol = 0.02 * expect.abs().max(if k == 2 { 1.0 } else { 44.0 });
            assert!(
                (f[k] - expect).abs() <= tol,
                "dx {dx}, x0 offset {x0_off:?}: component {k}: {} vs {expect} (pose {x:?})",
                f[k]
            );
        }
        // The wall really displaced the palm by about dx (contact compliance: < 2 mm).
        assert!((home[1] - x[1] - dx).abs() < 2e-3, "{x:?}");
    }
}

/// Step `setpoint` from `before` to `after` at t = 1 s; return the Fy history after the step.
fn step_response(
    before: palanquin_arm_fw::ArmSetpoint,
    after: palanquin_arm_fw::ArmSetpoint,
) -> Vec<f64> {
    let mut rig = Rig::new(wall_world(0.005), before);
    rig.run(1.0);
    rig.setpoints[0] = after;
    (0..2000)
        .map(|_| rig.step().truth.effectors[0].wrench[1])
        .collect()
}

fn assert_settled(y: &[f64], target: f64, what: &str) {
    let last = &y[1500..];
    let mean = last.iter().sum::<f64>() / last.len() as f64;
    let peak = y.iter().cloned().fold(f64::MIN, f64::max);
    let spread = last.iter().map(|v| (v - mean).abs()).fold(0.0, f64::max);
    assert!(
        (mean - target).abs() < 0.05 * target,
        "{what}: settled at {mean}, target {target}"
    );
    assert!(peak < target * 1.5, "{what}: overshoot to {peak}");
    assert!(
        spread < 0.05 * target,
        "{what}: still oscillating by {spread}"
    );
    // Reached 90 % of the way within 0.5 s.
    let start = y[0];
    let t90 = y
        .iter()
        .position(|v| (v - start).abs() >= 0.9 * (target - start).abs())
        .expect("never reached 90 %");
    assert!(t90 < 500, "{what}: 90 % after {t90} ms");
}

#[test]
fn stiffness_and_force_step_responses_are_stable_and_settle() {
    let k = EXP1_ARM_STIFFNESS;
    let dy = 0.005 * k[1][1];
    let y = step_response(
        stiffness_setpoint(k, [0.0, 20.0, 0.0]),
        stiffness_setpoint(k, [0.0, 44.0, 0.0]),
    );
    // Steady state 44 + K dy with dy the palm's displacement (about 5 mm minus contact give).
    let target = y[1500..].iter().sum::<f64>() / 500.0;
    assert!(
        target > 44.0 && target < 44.0 + dy,
        "stiffness steady state {target}"
    );
    assert_settled(&y, target, "stiffness");
    let y = step_response(
        force_setpoint([0.0, 20.0, 0.0]),
        force_setpoint([0.0, 44.48, 0.0]),
    );
    assert_settled(&y, 44.48, "force");
}
