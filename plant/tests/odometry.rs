//! Odometry against ground truth: exact with zero errors, bounded by the tick size with
//! quantisation, and drifting as the closed-form models predict with radius / wheelbase errors.

use palanquin_plant::config::{
    ActiveArmConfig, EffectorConfig, EncoderConfig, Face, Grasp, ObjectConfig, PlatformConfig, RobotConfig, WallConfig, WorldConfig,
};
use palanquin_plant::{DriveCommand, RobotInput, World};

fn world(platform: PlatformConfig) -> World {
    World::new(WorldConfig {
        seed: 9,
        physics_rate_hz: 1000.0,
        gravity: 9.81,
        robots: vec![RobotConfig {
            name: "R".into(),
            initial_pose: [1.0, -2.0, 0.3],
            platform,
            effector: EffectorConfig::ActiveArm(ActiveArmConfig::default()),
            grasp: Grasp::Face(Face::MinusX),
            range_sensor: None,
        }],
        // A wall far away: no contact.
        object: ObjectConfig::Wall(WallConfig { pose: [100.0, 100.0, 0.0], length: 1.0, friction: 0.5 }),
        contact: Default::default(),
        obstacles: vec![],
    })
    .unwrap()
}

/// Drive `cmd(t)` for `seconds`; return (truth pose, odometry pose) at the end.
fn drive(w: &mut World, seconds: f64, cmd: impl Fn(f64) -> [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let n = (seconds / w.dt()).round() as usize;
    for _ in 0..n {
        let t = w.time();
        let inp = [RobotInput { drive: Some(DriveCommand { velocity: cmd(t), issued_at: t }), ..Default::default() }];
        w.step(w.dt(), &inp).unwrap();
    }
    let o = w.output();
    (o.truth.platforms[0].pose, o.robots[0].odometry.pose)
}

fn wiggle(t: f64) -> [f64; 3] {
    [0.4 * (0.7 * t).cos(), 0.2 * (1.3 * t).sin(), 0.6 * (0.9 * t).sin()]
}

#[test]
fn zero_errors_give_odometry_equal_to_the_truth() {
    for p in [PlatformConfig::labmate(), PlatformConfig::xr4000()] {
        let mut w = world(p);
        let (truth, odo) = drive(&mut w, 20.0, wiggle);
        for k in 0..3 {
            assert!((truth[k] - odo[k]).abs() < 1e-9, "{truth:?} vs {odo:?}");
        }
        assert!((truth[0] - 1.0).hypot(truth[1] + 2.0) > 0.5, "it did move: {truth:?}");
    }
}

#[test]
fn quantised_encoders_stay_within_the_tick_bound() {
    let mut p = PlatformConfig::labmate();
    p.encoders = EncoderConfig { ticks_per_rev: 1024, ..Default::default() };
    let (r, b) = (0.0762, 0.5);
    let tick = core::f64::consts::TAU * r / 1024.0;
    let mut w = world(p);
    let (truth, odo) = drive(&mut w, 10.0, |_| [0.5, 0.0, 0.0]);
    let dist = 5.0;
    // Heading error at most two ticks over the wheelbase (cumulative counts do not drift);
    // lateral error at most that times the distance, plus a tick along track.
    let dth = 2.0 * tick / b;
    assert!((truth[2] - odo[2]).abs() <= dth + 1e-12, "{truth:?} {odo:?}");
    assert!((truth[0] - odo[0]).hypot(truth[1] - odo[1]) <= dist * dth + 2.0 * tick, "{truth:?} {odo:?}");
    assert!(w.output().robots[0].odometry.ticks[0] > 10_000);
}

/// The closed-form odometry of a straight true run of length `d` with per-wheel radius errors
/// and a wheelbase error: each wheel's measured distance is `d_i / (1 + e_i)`, the odometry
/// follows an arc of length `(d_L' + d_R') / 2` turning by `(d_R' - d_L') / b`.
fn arc_end(start: [f64; 3], s: f64, dth: f64) -> [f64; 3] {
    let (a, c) = if dth.abs() < 1e-12 { (s, 0.0) } else { (s * dth.sin() / dth, s * (1.0 - dth.cos()) / dth) };
    let (sn, cs) = start[2].sin_cos();
    [start[0] + cs * a - sn * c, start[1] + sn * a + cs * c, start[2] + dth]
}

#[test]
fn a_wheel_radius_error_drifts_as_the_closed_form_predicts() {
    let e_r = 0.01;
    let mut p = PlatformConfig::labmate();
    p.encoders = EncoderConfig { radius_error: vec![0.0, e_r], ..Default::default() };
    let mut w = world(p);
    let mut errs = vec![];
    for _ in 0..2 {
        // Accelerate, cruise, brake: the truth is a straight line of some length d.
        let start_truth = [1.0, -2.0, 0.3];
        let (truth, odo) = drive(&mut w, 8.0, |_| [0.5, 0.0, 0.0]);
        let d = (truth[0] - start_truth[0]).hypot(truth[1] - start_truth[1]);
        let (dl, dr) = (d, d / (1.0 + e_r));
        let expect = arc_end(start_truth, 0.5 * (dl + dr), (dr - dl) / 0.5);
        for k in 0..3 {
            assert!((odo[k] - expect[k]).abs() < 1e-6, "d {d}: {odo:?} vs {expect:?}");
        }
        errs.push((odo[0] - truth[0]).hypot(odo[1] - truth[1]));
    }
    // Lateral drift grows about quadratically with distance: doubling it quadruples the error.
    let ratio = errs[1] / errs[0];
    assert!(ratio > 3.5 && ratio < 4.5, "{errs:?}");
}

#[test]
fn a_wheelbase_error_scales_the_odometry_turn() {
    let e_b = 0.05;
    let mut p = PlatformConfig::labmate();
    p.encoders = EncoderConfig { base_error: e_b, ..Default::default() };
    let mut w = world(p);
    let (truth, odo) = drive(&mut w, 6.0, |_| [0.3, 0.0, 0.4]);
    let turn = truth[2] - 0.3;
    let odo_turn = odo[2] - 0.3;
    assert!(turn > 1.5, "{turn}");
    assert!((odo_turn - turn * (1.0 + e_b)).abs() < 1e-9, "{odo_turn} vs {}", turn * (1.0 + e_b));
}

#[test]
fn slip_makes_odometry_wander_but_deterministically() {
    let mut p = PlatformConfig::xr4000();
    p.encoders = EncoderConfig { slip_std: 0.05, ..Default::default() };
    let (t1, o1) = drive(&mut world(p.clone()), 10.0, wiggle);
    let (t2, o2) = drive(&mut world(p), 10.0, wiggle);
    assert_eq!((t1, o1), (t2, o2));
    let err = (t1[0] - o1[0]).hypot(t1[1] - o1[1]);
    assert!(err > 1e-4 && err < 0.5, "slip error {err}");
}
