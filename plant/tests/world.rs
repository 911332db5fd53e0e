//! World-level behaviour: determinism, energy in an unforced damped world, config and step
//! validation, obstacles / range / collisions, the watchdog and the drive schedule, the arm
//! drives' fallback, stroke ends and crushing.

mod common;

use common::{Rig, stiffness_setpoint};
use palanquin_arm_fw::ArmCommand;
use palanquin_plant::config::{EffectorConfig, ObstacleConfig, WorldConfig};
use palanquin_plant::paper::{EXP1_ARM_STIFFNESS, EXP6_ARM_STIFFNESS, exp1, exp6};
use palanquin_plant::{Body, DriveCommand, DriveSchedule, Failure, RobotInput, StepError, World};

fn noisy_exp6(seed: u64) -> WorldConfig {
    let mut c = exp6(seed);
    for r in &mut c.robots {
        r.platform.encoders.slip_std = 0.02;
        r.platform.encoders.ticks_per_rev = 2048;
    }
    c.obstacles.push(ObstacleConfig::Circle {
        centre: [5.0, 1.0],
        radius: 0.4,
    });
    c
}

fn run_hash(seed: u64) -> ([u8; 32], [f64; 3]) {
    let mut rig = Rig::new(
        noisy_exp6(seed),
        stiffness_setpoint(EXP6_ARM_STIFFNESS, [0.0, 4.45, 0.0]),
    );
    for i in 0..3 {
        rig.drive[i] = Some([0.1, 0.0, 0.0]);
    }
    rig.run(3.0);
    (
        rig.world.state_hash(),
        rig.world.output().robots[1].odometry.pose,
    )
}

#[test]
fn same_seed_is_bit_identical_and_another_seed_is_not() {
    let (a, pa) = run_hash(42);
    let (b, pb) = run_hash(42);
    assert_eq!(a, b);
    assert_eq!(pa.map(f64::to_bits), pb.map(f64::to_bits));
    let (c, _) = run_hash(43);
    assert_ne!(a, c);
}

#[test]
fn energy_does_not_grow_in_an_unforced_damped_world() {
    // Close the grasp with the controller, then freeze the actuators (no more input), kick the
    // box and watch the mechanical energy.
    let mut rig = Rig::new(
        exp1(2),
        stiffness_setpoint(EXP1_ARM_STIFFNESS, [0.0, 44.0, 0.0]),
    );
    rig.run(1.5);
    let hold = rig.world.output().truth.effectors[1].actuators;
    let inputs = [
        RobotInput::default(),
        RobotInput {
            arm: Some(ArmCommand { actuator_pos: hold }),
            ..Default::default()
        },
    ];
    let dt = rig.world.dt();
    for _ in 0..500 {
        rig.world.step(dt, &inputs).unwrap();
    }
    let settled = rig.world.energy();
    rig.world.set_object_velocity([0.02, 0.01, 0.05]);
    let e0 = rig.world.energy();
    assert!(
        e0 > settled + 1e-4,
        "the kick adds energy: {settled} -> {e0}"
    );
    let mut max = e0;
    for _ in 0..3000 {
        rig.world.step(dt, &inputs).unwrap();
        max = max.max(rig.world.energy());
    }
    let end = rig.world.energy();
    assert!(max <= e0 * 1.02, "energy grew: {e0} -> max {max}");
    assert!(
        end - settled < 0.1 * (e0 - settled),
        "not damped: {settled} {e0} {end}"
    );
    assert!(
        rig.world.failures().is_empty(),
        "{:?}",
        rig.world.failures()
    );
}

#[test]
fn the_default_setups_need_a_single_substep_at_1_khz() {
    for c in [exp1(0), exp6(0)] {
        let s = World::new(c).unwrap().stability();
        assert_eq!(s.substeps, 1, "{s:?}");
        assert!(s.omega_h < 1.0, "{s:?}");
    }
}

#[test]
fn configs_round_trip_through_toml_and_bad_ones_are_named() {
    let c = exp6(7);
    let text = toml::to_string(&c).unwrap();
    let back: WorldConfig = toml::from_str(&text).unwrap();
    assert_eq!(back, c);
    let unknown = text.replacen("seed = 7", "seed = 7\nsede = 1", 1);
    assert!(
        toml::from_str::<WorldConfig>(&unknown)
            .unwrap_err()
            .to_string()
            .contains("sede")
    );
    // The paper's printed passive stiffness is rejected, naming the field.
    let mut bad = exp1(0);
    if let palanquin_plant::config::EffectorConfig::ForkLift { arm, .. } =
        &mut bad.robots[0].effector
    {
        arm.stiffness = palanquin_plant::paper::EXP1_PASSIVE_PRINTED;
    }
    let e = World::new(bad).unwrap_err().to_string();
    assert!(
        e.contains("robots[0].effector.fork_lift.arm.stiffness")
            && e.contains("not positive definite"),
        "{e}"
    );
    let mut bad = exp1(0);
    bad.robots[1].platform.max_speed = -1.0;
    assert!(
        World::new(bad)
            .unwrap_err()
            .to_string()
            .contains("robots[1].platform.max_speed")
    );
    let mut bad = exp1(0);
    bad.physics_rate_hz = 1.0;
    assert!(
        World::new(bad)
            .unwrap_err()
            .to_string()
            .contains("physics_rate_hz")
    );
    let mut bad = exp1(0);
    bad.robots.clear();
    assert!(
        World::new(bad)
            .unwrap_err()
            .to_string()
            .contains("1..=254 robots")
    );
}

#[test]
fn bad_step_requests_are_refused_and_change_nothing() {
    let mut w = World::new(exp1(1)).unwrap();
    let h = w.state_hash();
    let ok = [RobotInput::default(); 2];
    assert_eq!(w.step(0.0, &ok).unwrap_err(), StepError::BadDt(0.0));
    assert!(matches!(w.step(f64::NAN, &ok), Err(StepError::BadDt(_))));
    assert_eq!(
        w.step(1e-3, &ok[..1]).unwrap_err(),
        StepError::InputCount {
            expected: 2,
            got: 1
        }
    );
    let nan = [
        RobotInput::default(),
        RobotInput {
            arm: Some(ArmCommand {
                actuator_pos: [f64::NAN; 3],
            }),
            ..Default::default()
        },
    ];
    assert_eq!(
        w.step(1e-3, &nan).unwrap_err(),
        StepError::NotFinite {
            robot: 1,
            field: "arm"
        }
    );
    assert_eq!(w.state_hash(), h);
    // A coarse dt is sub-stepped and stays finite.
    w.step(0.02, &ok).unwrap();
    assert!(w.output().truth.object.pose.iter().all(|v| v.is_finite()));
}

#[test]
fn range_sensor_sees_the_obstacle_and_driving_into_it_is_a_collision() {
    let mut c = exp1(4);
    // A circle 2 m ahead of robot A (at x = 1.3, heading +x).
    c.obstacles.push(ObstacleConfig::Circle {
        centre: [3.3, 0.0],
        radius: 0.3,
    });
    c.obstacles.push(ObstacleConfig::Rect {
        centre: [0.0, 5.0],
        size: [1.0, 1.0],
        angle: 0.4,
    });
    let mut w = World::new(c).unwrap();
    let dt = w.dt();
    let mut t = 0.0;
    let mut checked = false;
    for _ in 0..8000 {
        let d = Some(DriveCommand {
            velocity: [0.5, 0.0, 0.0],
            issued_at: t,
            timeout: None,
            schedule: Default::default(),
        });
        let inp = [
            RobotInput {
                drive: d,
                ..Default::default()
            },
            RobotInput {
                drive: d,
                ..Default::default()
            },
        ];
        let o = w.step(dt, &inp).unwrap();
        t = o.time;
        let scan = o.robots[0].range.as_ref().unwrap();
        if scan.fresh && !checked {
            // The middle of 16 beams over 180 degrees straddles the heading; take the nearest.
            let x = o.truth.platforms[0].pose[0];
            let expect = 3.3 - 0.3 - x;
            let best = scan.ranges.iter().cloned().fold(f64::INFINITY, f64::min);
            assert!((best - expect).abs() < 0.08, "range {best} vs {expect}");
            checked = true;
        }
    }
    assert!(checked);
    let hit = w.failures().iter().find(|e| {
        matches!(
            e.failure,
            Failure::Collision {
                body: Body::Platform(0),
                obstacle: 0,
                ..
            }
        )
    });
    let hit = hit.unwrap_or_else(|| panic!("no collision: {:?}", w.failures()));
    assert!(
        hit.failure
            .to_string()
            .contains("platform of robot 0 (A) hit obstacle 0"),
        "{}",
        hit.failure
    );
}

#[test]
fn the_watchdog_stops_a_platform_whose_commands_stop() {
    let cfg = exp1(1);
    let (timeout, stop_s) = (
        cfg.robots[0].platform.watchdog_timeout,
        cfg.robots[0].platform.watchdog_stop_s,
    );
    let mut w = World::new(cfg).unwrap();
    let dt = w.dt();
    let v = 0.3;
    let d = Some(DriveCommand {
        velocity: [v, 0.0, 0.0],
        issued_at: 0.0,
        timeout: None,
        schedule: Default::default(),
    });
    w.step(
        dt,
        &[
            RobotInput {
                drive: d,
                ..Default::default()
            },
            RobotInput::default(),
        ],
    )
    .unwrap();
    // Past the timeout and the whole scaled stop, with a second for the velocity loop's lag.
    let steps = ((timeout + stop_s + 1.0) / dt).ceil() as usize;
    for _ in 0..steps {
        w.step(dt, &[RobotInput::default(); 2]).unwrap();
    }
    let p = w.output().truth.platforms[0];
    assert!(p.braking, "{p:?}");
    assert!(p.twist.iter().all(|c| c.abs() < 1e-3), "not at rest: {p:?}");
    // It drove on until the timeout and then ran down along s(t) = 1 - t / T: at most
    // v (timeout + T / 2), less the lag and the acceleration ramp, never a braking at the limit.
    let moved = p.pose[0] - 1.3;
    let scaled = v * (timeout + stop_s / 2.0);
    assert!(
        moved > 0.6 * scaled && moved < scaled + 0.01,
        "moved {moved} m, scaled stop {scaled} m: {p:?}"
    );
}

#[test]
fn a_silent_computer_s_platform_drives_its_schedule_to_rest() {
    // One command whose schedule turns left ever harder and then slows to rest (the team's
    // stop), then silence: the motor controller follows the schedule, not the last curvature.
    let cfg = exp1(1);
    let timeout = cfg.robots[0].platform.watchdog_timeout;
    let mut w = World::new(cfg).unwrap();
    let dt = w.dt();
    let (v, sdt, n) = (0.2, 0.2, 26);
    // Turn rate 0.01 k rad/s up to 2.8 s, then the stop: speed and turn rate fall as 1 - e / 2.
    let planned = |k: usize| {
        let t = k as f64 * sdt;
        let s = if t < 2.8 {
            1.0
        } else {
            (1.0 - (t - 2.8) / 2.0).max(0.0)
        };
        [v * s, 0.0, 0.05 * t.min(2.8) * s]
    };
    let schedule = DriveSchedule::new(0.0, sdt, (0..n).map(planned));
    let cmd = DriveCommand {
        velocity: planned(0),
        issued_at: 0.0,
        timeout: Some(2.8),
        schedule,
    };
    w.step(
        dt,
        &[
            RobotInput {
                drive: Some(cmd),
                ..Default::default()
            },
            RobotInput::default(),
        ],
    )
    .unwrap();
    let start = w.output().truth.platforms[0].pose;
    let mut turned_at = Vec::new();
    for k in 1..((n as f64 * sdt + 1.0) / dt) as usize {
        w.step(dt, &[RobotInput::default(); 2]).unwrap();
        let t = k as f64 * dt;
        let p = w.output().truth.platforms[0];
        for probe in [1.0, 2.0, 2.6] {
            if (t - probe).abs() < dt / 2.0 {
                turned_at.push((probe, p.twist[2]));
            }
        }
    }
    eprintln!("turn rates (t, rad/s): {turned_at:?}");
    // The turn rate grew as planned (behind by the velocity loop's lag), past the platform's
    // own timeout too: the last command alone would have held 0 rad/s.
    for (t, omega) in &turned_at {
        let want = 0.05 * t;
        assert!(
            (omega - want).abs() < 0.02 && *t > timeout,
            "at {t} s turning at {omega} rad/s, planned {want}"
        );
    }
    let p = w.output().truth.platforms[0];
    assert!(p.twist.iter().all(|c| c.abs() < 1e-3), "at rest: {p:?}");
    // The distance is the schedule's: v 2.8 s on the turn, then v T / 2 in the stop.
    let moved = (p.pose[0] - start[0]).hypot(p.pose[1] - start[1]);
    assert!(
        moved > 0.2 * 3.2 && moved < 0.2 * 3.8 + 0.01,
        "moved {moved} m"
    );
}

/// Robot B's squeeze (normal force at its palm) in exp1 after its arm-fw falls silent and its
/// platform then pushes 15 mm into the box: (before the push, after it).
fn squeeze_after_a_push(fallback: bool) -> (f64, f64) {
    let mut cfg = exp1(1);
    if !fallback && let EffectorConfig::ActiveArm(a) = &mut cfg.robots[1].effector {
        // Never falls back: the actuators freeze where the last command put them.
        a.command_timeout = 1e9;
    }
    let mut rig = Rig::new(
        cfg,
        stiffness_setpoint(EXP1_ARM_STIFFNESS, [0.0, 44.0, 0.0]),
    );
    rig.run(2.0);
    rig.arm_alive[1] = false;
    rig.run(0.5);
    let before = rig.world.output().truth.contacts[1].normal;
    // B's arm pushes along its forward axis: drive forward 15 mm in 1 s.
    rig.drive[1] = Some([0.015, 0.0, 0.0]);
    rig.run(1.0);
    rig.drive[1] = Some([0.0; 3]);
    rig.run(0.5);
    (before, rig.world.output().truth.contacts[1].normal)
}

#[test]
fn a_silent_arm_firmware_s_drives_hold_the_squeeze_softly() {
    let (before, after) = squeeze_after_a_push(true);
    let (frozen_before, frozen_after) = squeeze_after_a_push(false);
    // Both keep the squeeze they had when the firmware fell silent.
    for b in [before, frozen_before] {
        assert!((b - 44.0).abs() < 6.0, "squeeze {b} N");
    }
    // 15 mm into the box: frozen, the limb springs take it (tens of newtons more); under the
    // drives' fallback the limbs hold their forces (a few newtons of transient at most).
    let (soft, stiff) = (after - before, frozen_after - frozen_before);
    eprintln!(
        "15 mm push: fallback {before:.1} -> {after:.1} N, frozen {frozen_before:.1} -> {frozen_after:.1} N"
    );
    assert!(stiff > 20.0, "frozen: {frozen_before} -> {frozen_after} N");
    assert!(
        soft.abs() < stiff / 4.0,
        "fallback: {before} -> {after} N, frozen {stiff} N"
    );
}

#[test]
fn stroke_ends_and_crushing_are_reported() {
    let mut w = World::new(exp1(1)).unwrap();
    let dt = w.dt();
    let home = w.output().truth.effectors[1].actuators;
    // Push limbs 1 and 2 (the forward ones) 40 mm out: the palm crushes the box against A's fork.
    let push = [
        RobotInput::default(),
        RobotInput {
            arm: Some(ArmCommand {
                actuator_pos: [home[0] + 0.04, home[1] + 0.04, home[2]],
            }),
            ..Default::default()
        },
    ];
    for _ in 0..1000 {
        w.step(dt, &push).unwrap();
    }
    assert!(
        w.failures()
            .iter()
            .any(|e| matches!(e.failure, Failure::Crushed { robot: 1, .. })),
        "{:?}",
        w.failures()
    );
    // Beyond the stroke: the actuator stops at its end, reported once.
    let far = [
        RobotInput::default(),
        RobotInput {
            arm: Some(ArmCommand {
                actuator_pos: [home[0], home[1], 1.0],
            }),
            ..Default::default()
        },
    ];
    for _ in 0..2000 {
        w.step(dt, &far).unwrap();
    }
    let ends: Vec<_> = w
        .failures()
        .iter()
        .filter(|e| matches!(e.failure, Failure::ArmStrokeEnd { actuator: 2, .. }))
        .collect();
    assert_eq!(ends.len(), 1, "{:?}", w.failures());
    assert!(
        ends[0]
            .failure
            .to_string()
            .contains("actuator 2 at its upper stroke end"),
        "{}",
        ends[0].failure
    );
    assert_eq!(w.output().truth.effectors[1].actuators[2], 0.225);
}

#[test]
fn retracting_the_arm_loses_the_contact_and_hits_the_stroke_end() {
    let mut w = World::new(exp1(8)).unwrap();
    let dt = w.dt();
    let home = w.output().truth.effectors[1].actuators;
    let cmd = |a: [f64; 3]| {
        [
            RobotInput::default(),
            RobotInput {
                arm: Some(ArmCommand { actuator_pos: a }),
                ..Default::default()
            },
        ]
    };
    // Squeeze by extending the forward limbs, and lift.
    let squeeze = cmd([home[0] + 0.008, home[1] + 0.008, home[2]]);
    for _ in 0..1500 {
        w.step(dt, &squeeze).unwrap();
    }
    assert!(w.failures().is_empty(), "{:?}", w.failures());
    let n = w.output().truth.contacts[1].normal;
    assert!(n > 30.0, "squeeze {n}");
    // Retract every actuator to the lower stroke end at full speed.
    let retract = cmd([0.0; 3]);
    for _ in 0..1000 {
        w.step(dt, &retract).unwrap();
    }
    let f = w.failures();
    assert!(
        f.iter().any(|e| matches!(
            e.failure,
            Failure::ArmStrokeEnd {
                robot: 1,
                end: palanquin_plant::StrokeEnd::Min,
                ..
            }
        )),
        "{f:?}"
    );
    let drop = f
        .iter()
        .find(|e| matches!(e.failure, Failure::Dropped { .. }))
        .unwrap_or_else(|| panic!("{f:?}"));
    assert!(
        matches!(
            drop.failure,
            Failure::Dropped {
                cause: palanquin_plant::DropCause::ContactLost { .. },
                ..
            }
        ),
        "{drop}"
    );
    assert!(drop.failure.to_string().contains("contact lost"), "{drop}");
}

#[test]
fn a_box_turned_against_the_palms_is_dropped_for_its_tilt() {
    let mut rig = Rig::new(
        exp1(8),
        stiffness_setpoint(EXP1_ARM_STIFFNESS, [0.0, 44.0, 0.0]),
    );
    rig.run(1.5);
    let p = rig.world.output().truth.object.pose;
    // Turn the box by 0.2 rad (beyond the 0.15 rad a line contact holds), pulled back so its
    // corners just touch.
    rig.world.set_object_pose([p[0], p[1], 0.2]);
    rig.run(0.2);
    let f = rig.world.failures();
    let drop = f
        .iter()
        .find(|e| matches!(e.failure, Failure::Dropped { .. }))
        .unwrap_or_else(|| panic!("{f:?}"));
    match drop.failure {
        Failure::Dropped {
            cause: palanquin_plant::DropCause::Tilted { angle, limit },
            ..
        } => assert!(angle.abs() > limit),
        ref other => panic!("{other:?}"),
    }
    assert!(
        drop.failure.to_string().contains("palm-to-face angle"),
        "{drop}"
    );
}

mod prop {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        #[test]
        fn arbitrary_inputs_never_produce_non_finite_state(
            cmds in proptest::collection::vec((-3.0f64..3.0, -3.0f64..3.0, -3.0f64..3.0, 0.0f64..0.3, 0.0f64..0.3, 0.0f64..0.3, 0.0f64..1.2), 1..12),
        ) {
            let mut w = World::new(exp6(1)).unwrap();
            let dt = w.dt();
            for (vx, vy, om, a0, a1, a2, lift) in cmds {
                for _ in 0..50 {
                    let t = w.time();
                    let d = Some(DriveCommand { velocity: [vx, vy, om], issued_at: t, timeout: None, schedule: Default::default() });
                    let inp = [
                        RobotInput { drive: d, ..Default::default() },
                        RobotInput { drive: d, arm: Some(ArmCommand { actuator_pos: [a0, a1, a2] }), ..Default::default() },
                        RobotInput { drive: d, lift: Some(lift), ..Default::default() },
                    ];
                    let o = w.step(dt, &inp).unwrap();
                    let t = &o.truth;
                    prop_assert!(t.object.pose.iter().chain(t.object.velocity.iter()).all(|v| v.is_finite()));
                    for e in &t.effectors {
                        prop_assert!(e.palm_world.iter().chain(e.wrench.iter()).all(|v| v.is_finite()));
                        prop_assert!(e.actuators.iter().all(|a| (0.075..=0.225).contains(a) || *a == 0.0));
                    }
                    prop_assert!(o.robots.iter().all(|r| r.odometry.pose.iter().all(|v| v.is_finite())));
                }
            }
        }
    }
}
