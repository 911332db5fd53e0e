//! Odometry against ground truth: exact with zero errors, bounded by the tick size with
//! quantisation, and drifting as the closed-form models predict with radius / wheelbase errors.

use palanquin_plant::config::{
    ActiveArmConfig, EffectorConfig, EncoderConfig, Face, Grasp, ObjectConfig, PlatformConfig,
    RobotConfig, WallConfig, WorldConfig,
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
            station: None,
        }],
        // A wall far away: no contact.
        object: Some(ObjectConfig::Wall(WallConfig {
            pose: [100.0, 100.0, 0.0],
            length: 1.0,
            friction: 0.5,
        })),
        contact: Default::default(),
        obstacles: vec![],
        supports: vec![],
    })
    .unwrap()
}

/// Drive `cmd(t)` for `seconds`; return (truth pose, odometry pose) at the end.
fn drive(w: &mut World, seconds: f64, cmd: impl Fn(f64) -> [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let n = (seconds / w.dt()).round() as usize;
    for _ in 0..n {
        let t = w.time();
        let inp = [RobotInput {
            drive: Some(DriveCommand {
                velocity: cmd(t),
                issued_at: t,
                timeout: None,
                schedule: Default::default(),
            }),
            ..Default::default()
        }];
        w.step(w.dt(), &inp).unwrap();
    }
    let o = w.output();
    (o.truth.platforms[0].pose, o.robots[0].odometry.pose)
}

fn wiggle(t: f64) -> [f64; 3] {
    [
        0.4 * (0.7 * t).cos(),
        0.2 * (1.3 * t).sin(),
        0.6 * (0.9 * t).sin(),
    ]
}

#[test]
fn zero_errors_give_odometry_equal_to_the_truth() {
    for p in [PlatformConfig::labmate(), PlatformConfig::xr4000()] {
        let mut w = world(p);
        let (truth, odo) = drive(&mut w, 20.0, wiggle);
        for k in 0..3 {
            assert!((truth[k] - odo[k]).abs() < 1e-9, "{truth:?} vs {odo:?}");
        }
        assert!(
            (truth[0] - 1.0).hypot(truth[1] + 2.0) > 0.5,
            "it did move: {truth:?}"
        );
    }
}

#[test]
fn quantised_encoders_stay_within_the_tick_bound() {
    let mut p = PlatformConfig::labmate();
    p.encoders = EncoderConfig {
        ticks_per_rev: 1024,
        ..Default::default()
    };
    let (r, b) = (0.0762, 0.5);
    let tick = core::f64::consts::TAU * r / 1024.0;
    let mut w = world(p);
    let (truth, odo) = drive(&mut w, 10.0, |_| [0.5, 0.0, 0.0]);
    let dist = 5.0;
    // Heading error at most two ticks over the wheelbase (cumulative counts do not drift);
    // lateral error at most that times the distance, plus a tick along track.
    let dth = 2.0 * tick / b;
    assert!(
        (truth[2] - odo[2]).abs() <= dth + 1e-12,
        "{truth:?} {odo:?}"
    );
    assert!(
        (truth[0] - odo[0]).hypot(truth[1] - odo[1]) <= dist * dth + 2.0 * tick,
        "{truth:?} {odo:?}"
    );
    assert!(w.output().robots[0].odometry.ticks[0] > 10_000);
}

/// End pose of an arc of length `s` turning by `dth` from `start`.
fn arc_end(start: [f64; 3], s: f64, dth: f64) -> [f64; 3] {
    let (a, c) = if dth.abs() < 1e-12 {
        (s, 0.0)
    } else {
        (s * dth.sin() / dth, s * (1.0 - dth.cos()) / dth)
    };
    let (sn, cs) = start[2].sin_cos();
    [
        start[0] + cs * a - sn * c,
        start[1] + sn * a + cs * c,
        start[2] + dth,
    ]
}

/// Actuation follows the wheels: with right / left radius errors `e_r`, `e_l` and a straight
/// command, the odometry shows a straight line of some length `d` while the platform really
/// follows a circle of curvature `(e_r - e_l) / (b (1 + (e_l + e_r) / 2))` (heading rate
/// `(v / b) (e_r - e_l)`) for a length `d (1 + (e_l + e_r) / 2)`, whatever the speed profile.
#[test]
fn a_wheel_radius_error_curves_the_truth_as_the_closed_form_predicts() {
    let (e_l, e_r, b) = (-0.004, 0.006, 0.5);
    let mut p = PlatformConfig::labmate();
    p.encoders = EncoderConfig {
        radius_error: vec![e_l, e_r],
        ..Default::default()
    };
    let start = [1.0, -2.0, 0.3];
    let mut w = world(p);
    let mut lateral = vec![];
    for _ in 0..2 {
        // Accelerate, cruise, brake (8 s at 0.5 m/s): a straight line for the odometry.
        let (truth, odo) = drive(&mut w, 8.0, |_| [0.5, 0.0, 0.0]);
        let d = (odo[0] - start[0]).hypot(odo[1] - start[1]);
        assert!(d > 3.0, "it moved {d} m");
        assert!(
            (odo[2] - start[2]).abs() < 1e-12,
            "odometry heading {}",
            odo[2]
        );
        let along = [start[2].cos(), start[2].sin()];
        let off = (odo[0] - start[0]) * along[1] - (odo[1] - start[1]) * along[0];
        assert!(off.abs() < 1e-9, "odometry leaves the line by {off}");
        let mean = 0.5 * (e_l + e_r);
        let kappa = (e_r - e_l) / (b * (1.0 + mean));
        let s = d * (1.0 + mean);
        let expect = arc_end(start, s, kappa * s);
        for k in 0..3 {
            assert!(
                (truth[k] - expect[k]).abs() < 1e-6,
                "d {d}: {truth:?} vs {expect:?}"
            );
        }
        // The truth turns left (the right wheel is larger), away from the odometry.
        lateral.push((truth[0] - odo[0]) * -along[1] + (truth[1] - odo[1]) * along[0]);
    }
    assert!(lateral[0] > 0.01, "{lateral:?}");
    // Lateral drift grows about quadratically with distance: doubling it quadruples the error.
    let ratio = lateral[1] / lateral[0];
    assert!(ratio > 3.5 && ratio < 4.5, "{lateral:?}");
}

#[test]
fn a_wheelbase_error_scales_the_odometry_turn() {
    let e_b = 0.05;
    let mut p = PlatformConfig::labmate();
    p.encoders = EncoderConfig {
        base_error: e_b,
        ..Default::default()
    };
    let mut w = world(p);
    let (truth, odo) = drive(&mut w, 6.0, |_| [0.3, 0.0, 0.4]);
    let turn = truth[2] - 0.3;
    let odo_turn = odo[2] - 0.3;
    // The wheels turn for the nominal wheelbase: the odometry reports the commanded turn,
    // the platform really turns 1 / (1 + e_b) of it.
    assert!(odo_turn > 1.5, "{odo_turn}");
    assert!(
        (odo_turn - turn * (1.0 + e_b)).abs() < 1e-9,
        "{odo_turn} vs {}",
        turn * (1.0 + e_b)
    );
    let commanded = w.output().robots[0].odometry.velocity;
    assert!((commanded[2] - 0.4).abs() < 1e-9, "{commanded:?}");
    assert!(
        (w.output().truth.platforms[0].twist[2] - 0.4 / (1.0 + e_b)).abs() < 1e-12,
        "{:?}",
        w.output().truth.platforms[0].twist
    );
}

/// The omni base with per-wheel radius errors: the encoders still report the commanded
/// motion; the truth moves by the true forward kinematics of the nominal wheel speeds.
#[test]
fn an_omni_base_with_radius_errors_drifts_while_odometry_follows_the_command() {
    let e = [0.01, -0.01, 0.0];
    let big_r = 0.25;
    let mut p = PlatformConfig::xr4000();
    p.encoders = EncoderConfig {
        radius_error: e.to_vec(),
        ..Default::default()
    };
    let mut w = world(p);
    let (truth, odo) = drive(&mut w, 6.0, |_| [0.0, 0.3, 0.0]);
    // Odometry: pure sideways motion, no turn.
    assert!((odo[2] - 0.3).abs() < 1e-12, "{odo:?}");
    // True twist: wheel i rolls at g_i (1 + e_i) with g_i = cos(alpha_i) vy.
    let alpha = [0.0f64, 120f64.to_radians(), 240f64.to_radians()];
    let g: Vec<f64> = (0..3)
        .map(|i| alpha[i].cos() * 0.3 * (1.0 + e[i]))
        .collect();
    let w_true = g.iter().sum::<f64>() / (3.0 * big_r);
    let tw = w.output().truth.platforms[0].twist;
    assert!((tw[2] - w_true).abs() < 1e-12, "{tw:?} vs omega {w_true}");
    assert!(w_true.abs() > 1e-3, "{w_true}");
    assert!((truth[2] - 0.3).abs() > 0.01, "the truth turned: {truth:?}");
}

#[test]
fn slip_makes_odometry_wander_but_deterministically() {
    let mut p = PlatformConfig::xr4000();
    p.encoders = EncoderConfig {
        slip_std: 0.05,
        ..Default::default()
    };
    let (t1, o1) = drive(&mut world(p.clone()), 10.0, wiggle);
    let (t2, o2) = drive(&mut world(p), 10.0, wiggle);
    assert_eq!((t1, o1), (t2, o2));
    let err = (t1[0] - o1[0]).hypot(t1[1] - o1[1]);
    assert!(err > 1e-4 && err < 0.5, "slip error {err}");
}

/// FNV-1a over the bits of every step's true platform pose and twist and odometry pose.
fn trajectory_fingerprint(platform: PlatformConfig) -> u64 {
    let mut w = world(platform);
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for _ in 0..5000 {
        let t = w.time();
        let inp = [RobotInput {
            drive: Some(DriveCommand {
                velocity: wiggle(t),
                issued_at: t,
                timeout: None,
                schedule: Default::default(),
            }),
            ..Default::default()
        }];
        let o = w.step(w.dt(), &inp).unwrap();
        let p = &o.truth.platforms[0];
        for v in p
            .pose
            .iter()
            .chain(&p.twist)
            .chain(&o.robots[0].odometry.pose)
        {
            for b in v.to_bits().to_le_bytes() {
                h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
            }
        }
    }
    h
}

/// With every error zero the drive executes the limited, lagged command exactly, as it did
/// before actuation went through the wheels: the fingerprints were recorded from the model
/// in which the platform executed its commanded twist directly (odometry errors only
/// corrupting the dead reckoning), and re-pinned once, deliberately, when platform and
/// odometry headings moved from an exact `sin_cos` per step to the incremental rotation
/// (`math::advance_sc`, exact every 256 steps) for speed: that changes the last bits of the
/// poses, not the model, and the zero-error execution stays bit for bit the command's.
#[test]
fn zero_errors_leave_the_trajectories_bit_identical() {
    let diff = trajectory_fingerprint(PlatformConfig::labmate());
    let omni = trajectory_fingerprint(PlatformConfig::xr4000());
    assert_eq!(diff, 0x6987_3957_d149_1e7a, "diff drive: {diff:#018x}");
    assert_eq!(omni, 0x73c1_e217_0f30_1599, "omni: {omni:#018x}");
}
