//! Behaviour of `ArmController::step` through the public API: the stiffness law at a displaced
//! pose, force holding with integral action, the safe output, saturation, passive monitoring,
//! setpoint rejection and determinism.
//!
//! Expected values are computed here independently of the code under test: the Jacobian by
//! central differences of the closed-form IK, limb forces by an LU solve of `J^T tau = f`.

use nalgebra::{Matrix3, Vector3};
use palanquin_arm_fw::*;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};

const DT: f64 = 0.002; // 500 Hz

fn paper_k() -> [[f64; 3]; 3] {
    [[350.0, 0.0, 0.0], [0.0, 525.0, 0.0], [0.0, 0.0, 90.0]]
}

/// Jacobian by central differences of the closed-form IK (independent of `jacobian`).
fn fd_jacobian(g: &ArmGeometry, x: &Pose) -> Matrix3<f64> {
    let h = 1e-6;
    Matrix3::from_fn(|i, k| {
        let (mut p, mut m) = (*x, *x);
        p[k] += h;
        m[k] -= h;
        (g.limb_lengths(&p)[i] - g.limb_lengths(&m)[i]) / (2.0 * h)
    })
}

/// Limb forces that produce wrench `f` at pose `x`.
fn tau_for(g: &ArmGeometry, x: &Pose, f: &[f64; 3]) -> [f64; 3] {
    let jt = fd_jacobian(g, x).transpose();
    jt.lu().solve(&Vector3::from(*f)).unwrap().into()
}

/// Sensor readings of an arm whose palm sits at `x` with limb forces `tau`.
fn sensors_at(g: &ArmGeometry, x: &Pose, tau: &[f64; 3]) -> ArmSensors {
    let l = g.limb_lengths(x);
    let d: [f64; 3] = core::array::from_fn(|i| -tau[i] / g.spring_k);
    ArmSensors {
        actuator_pos: core::array::from_fn(|i| l[i] - g.spring_free_length - d[i]),
        spring_deflection: d,
    }
}

fn unfiltered() -> ArmControlConfig {
    ArmControlConfig {
        pose_filter_hz: f64::INFINITY,
        force_filter_hz: f64::INFINITY,
        ..ArmControlConfig::default()
    }
}

fn pcfg(cases: u32, seed: u64) -> Config {
    Config {
        cases,
        rng_seed: RngSeed::Fixed(seed),
        failure_persistence: None,
        ..Config::default()
    }
}

/// Checks the stiffness law at displaced pose `x`: the arm already carries the limb forces the
/// law asks for, so the controller must report `preload + K (x0 - x)` as desired and measured
/// wrench and command the actuators to stay where they are.
fn check_stiffness_law(k: [[f64; 3]; 3], preload: [f64; 3], dx: [f64; 3]) {
    let g = ArmGeometry::testbed();
    let x0 = g.home;
    let x = [x0[0] + dx[0], x0[1] + dx[1], x0[2] + dx[2]];
    let want: [f64; 3] = core::array::from_fn(|r| {
        preload[r] - (k[r][0] * dx[0] + k[r][1] * dx[1] + k[r][2] * dx[2])
    });
    let s = sensors_at(&g, &x, &tau_for(&g, &x, &want));
    let mut c = ArmController::new(g, unfiltered());
    let sp = ArmSetpoint::stiffness(x0, k, preload);
    let (cmd, rep) = c.step(DT, &s, &sp);
    assert_eq!(rep.fault, None, "{:?}", rep.fault);
    assert_eq!(rep.mode, ArmMode::Stiffness);
    let got = rep.desired_wrench.unwrap();
    for r in 0..3 {
        let tol = 1e-6 * (1.0 + want[r].abs());
        assert!((got[r] - want[r]).abs() < tol, "f_d {got:?} vs {want:?}");
        assert!((rep.wrench[r] - want[r]).abs() < tol, "f {:?}", rep.wrench);
        assert!(
            (rep.pose[r] - x[r]).abs() < 1e-9,
            "pose {:?} vs {x:?}",
            rep.pose
        );
        assert!(
            (cmd.actuator_pos[r] - s.actuator_pos[r]).abs() < 1e-9,
            "command {:?} vs measured {:?}",
            cmd.actuator_pos,
            s.actuator_pos
        );
    }
    assert!(!rep.flags.contains(ArmFlags::SATURATED), "{}", rep.flags);
}

#[test]
fn stiffness_law_at_displaced_poses_gives_preload_plus_k_dx() {
    check_stiffness_law(paper_k(), [0.0, 44.0, 0.0], [0.01, -0.02, 0.05]);
    check_stiffness_law(paper_k(), [0.0, 44.0, 0.0], [-0.03, 0.015, -0.1]);
    // A coupled, positive-definite K.
    let coupled = [[400.0, 50.0, -20.0], [50.0, 500.0, 0.0], [-20.0, 0.0, 60.0]];
    check_stiffness_law(coupled, [5.0, 30.0, 1.0], [0.02, 0.01, 0.08]);
}

proptest! {
    #![proptest_config(pcfg(64, 0xa4f1))]

    #[test]
    fn stiffness_law_holds_over_the_workspace(
        dx in (-0.04..0.04f64, -0.04..0.04f64, -0.15..0.15f64),
        fy in 0.0..60.0f64,
    ) {
        check_stiffness_law(paper_k(), [0.0, fy, 0.0], [dx.0, dx.1, dx.2]);
    }
}

/// A palm clamped at pose `x` (a rigid wall) behind position-servoed actuators of finite
/// stiffness `k_servo`: a loaded actuator settles short of its command by `tau / k_servo`,
/// which an open-loop feed-forward cannot know about.
struct ClampedArm {
    g: ArmGeometry,
    l: [f64; 3],
    a: [f64; 3],
    k_servo: f64,
}

impl ClampedArm {
    fn new(g: ArmGeometry, x: &Pose, k_servo: f64) -> Self {
        let l = g.limb_lengths(x);
        ClampedArm {
            g,
            l,
            a: core::array::from_fn(|i| l[i] - g.spring_free_length),
            k_servo,
        }
    }
    fn sensors(&self) -> ArmSensors {
        ArmSensors {
            actuator_pos: self.a,
            spring_deflection: core::array::from_fn(|i| {
                self.l[i] - self.a[i] - self.g.spring_free_length
            }),
        }
    }
    /// Series spring and servo: tau = k (a_cmd - l + L0) * k_s / (k + k_s).
    fn apply(&mut self, cmd: &ArmCommand) {
        let (k, ks) = (self.g.spring_k, self.k_servo);
        for i in 0..3 {
            let tau =
                k * (cmd.actuator_pos[i] - self.l[i] + self.g.spring_free_length) * ks / (k + ks);
            self.a[i] = cmd.actuator_pos[i] - tau / ks;
        }
    }
}

fn run_force_hold(ki: f64, steps: usize) -> ([f64; 3], ArmController) {
    let g = ArmGeometry::testbed();
    let cfg = ArmControlConfig {
        ki_force: ki,
        ..ArmControlConfig::default()
    };
    let mut c = ArmController::new(g, cfg);
    let x = [g.home[0] + 0.01, g.home[1] - 0.01, 0.03];
    let mut arm = ClampedArm::new(g, &x, 20_000.0);
    let sp = ArmSetpoint::force(&g, [0.0, 44.48, 0.0]);
    let mut last = [0.0; 3];
    for _ in 0..steps {
        let (cmd, rep) = c.step(DT, &arm.sensors(), &sp);
        assert_eq!(rep.fault, None);
        arm.apply(&cmd);
        last = rep.wrench;
    }
    (last, c)
}

#[test]
fn force_mode_holds_f_des_against_a_wall_thanks_to_integral_action() {
    let f_des = [0.0, 44.48, 0.0];
    // 2 s at 500 Hz: the integral corner is ~3 Hz, so this is many time constants.
    let (f, c) = run_force_hold(ArmControlConfig::default().ki_force, 1000);
    assert!((f[1] - f_des[1]).abs() < 0.01 * f_des[1], "Fy {f:?}");
    assert!(f[0].abs() < 0.2 && f[2].abs() < 0.05, "{f:?}");
    assert!(
        c.trim().iter().any(|t| t.abs() > 1.0),
        "trim {:?}",
        c.trim()
    );
    // Without it, the servo's compliance leaves a steady error of k / (k + k_s) = 20 %.
    let (f0, _) = run_force_hold(0.0, 1000);
    assert!(f0[1] < 0.9 * f_des[1], "Fy without integral {f0:?}");
}

#[test]
fn free_palm_in_force_mode_saturates_without_windup() {
    // No contact: the springs stay relaxed whatever the actuators do, so the force error never
    // closes. The actuators must stop at the soft limit and the trim must stay bounded.
    let g = ArmGeometry::testbed();
    let cfg = ArmControlConfig::default();
    let mut c = ArmController::new(g, cfg);
    let sp = ArmSetpoint::force(&g, [0.0, 44.0, 0.0]);
    let mut a = [g.mid_stroke(); 3];
    let mut seen_limit = ArmFlags::empty();
    for _ in 0..1500 {
        let s = ArmSensors {
            actuator_pos: a,
            spring_deflection: [0.0; 3],
        };
        let (cmd, rep) = c.step(DT, &s, &sp);
        seen_limit |= rep.flags;
        for i in 0..3 {
            assert!(cmd.actuator_pos[i] >= g.stroke[0] + cfg.soft_limit_margin - 1e-12);
            assert!(cmd.actuator_pos[i] <= g.stroke[1] - cfg.soft_limit_margin + 1e-12);
            assert!(c.trim()[i].abs() <= cfg.max_trim + 1e-12);
        }
        a = cmd.actuator_pos;
    }
    assert!(seen_limit.contains(ArmFlags::STROKE_LIMITED | ArmFlags::SATURATED));
    assert!(seen_limit.contains(ArmFlags::INTEGRATOR_LIMITED));
    assert!(seen_limit.contains(ArmFlags::AT_STROKE_END | ArmFlags::NEAR_LIMIT));
}

fn home_sensors(g: &ArmGeometry) -> ArmSensors {
    sensors_at(g, &g.home, &[0.0; 3])
}

#[test]
fn implausible_sensors_hold_the_last_valid_command() {
    let g = ArmGeometry::testbed();
    let mut c = ArmController::new(g, ArmControlConfig::default());
    let sp = ArmSetpoint::stiffness(g.home, paper_k(), [0.0, 44.0, 0.0]);
    let (good_cmd, good) = c.step(DT, &home_sensors(&g), &sp);
    assert_eq!(good.fault, None);

    let mut bad = home_sensors(&g);
    bad.spring_deflection[2] = f64::NAN;
    let (cmd, rep) = c.step(DT, &bad, &sp);
    assert_eq!(cmd, good_cmd);
    assert!(
        rep.flags
            .contains(ArmFlags::SAFE_HOLD | ArmFlags::SENSORS_IMPLAUSIBLE)
    );
    assert_eq!(
        rep.fault,
        Some(ArmFault::Sensor(SensorFault::NotFinite {
            quantity: "spring_deflection",
            limb: 2
        }))
    );
    assert_eq!(rep.pose, good.pose);
    assert!(rep.wrench.iter().all(|v| v.is_finite()));

    let mut far = home_sensors(&g);
    far.actuator_pos[0] = g.stroke[1] + 0.05;
    let (cmd, rep) = c.step(DT, &far, &sp);
    assert_eq!(cmd, good_cmd);
    assert!(matches!(
        rep.fault,
        Some(ArmFault::Sensor(SensorFault::ActuatorOutOfStroke {
            limb: 0,
            ..
        }))
    ));

    // Recovery: plausible readings give normal output again.
    let (_, rep) = c.step(DT, &home_sensors(&g), &sp);
    assert_eq!(rep.fault, None);
    assert!(!rep.flags.contains(ArmFlags::SAFE_HOLD));
}

#[test]
fn limb_lengths_that_match_no_pose_give_the_safe_output() {
    let g = ArmGeometry::testbed();
    let cfg = ArmControlConfig::default();
    // Each reading is in range, but together they fit no pose in the workspace.
    let s = ArmSensors {
        actuator_pos: [0.08, 0.08, 0.22],
        spring_deflection: [-0.039, -0.039, 0.039],
    };
    let l: [f64; 3] =
        core::array::from_fn(|i| s.actuator_pos[i] + g.spring_free_length + s.spring_deflection[i]);
    assert!(forward_kinematics(&g, &l, &g.home, &cfg.fk).is_err());

    // Unfiltered, so that the very first bad sample reaches FK (with the default low-pass the
    // fault shows once the filtered lengths have moved far enough).
    let mut c = ArmController::new(g, unfiltered());
    let sp = ArmSetpoint::stiffness(g.home, paper_k(), [0.0, 44.0, 0.0]);
    let (good_cmd, _) = c.step(DT, &home_sensors(&g), &sp);
    let (cmd, rep) = c.step(DT, &s, &sp);
    assert_eq!(cmd, good_cmd);
    assert!(
        rep.flags
            .contains(ArmFlags::FK_FAILED | ArmFlags::SAFE_HOLD)
    );
    assert!(
        matches!(rep.fault, Some(ArmFault::Kinematics(_))),
        "{:?}",
        rep.fault
    );
    assert_eq!(rep.desired_wrench, None);

    // Filtered: the hold must come within a few cycles, and stay.
    let mut c = ArmController::new(g, cfg);
    let (good_cmd, _) = c.step(DT, &home_sensors(&g), &sp);
    let mut held_after = None;
    for n in 0..20 {
        let (cmd, rep) = c.step(DT, &s, &sp);
        if rep.flags.contains(ArmFlags::SAFE_HOLD) {
            held_after.get_or_insert(n);
            assert_eq!(
                cmd,
                c.last_command()
                    .map(|a| ArmCommand { actuator_pos: a })
                    .unwrap()
            );
        } else {
            assert!(held_after.is_none(), "left the hold on bad data");
        }
        assert!(
            cmd.actuator_pos
                .iter()
                .zip(good_cmd.actuator_pos)
                .all(|(a, b)| (a - b).abs() <= 20.0 * g.max_speed * DT)
        );
    }
    assert!(held_after.is_some_and(|n| n < 10), "{held_after:?}");
}

#[test]
fn singular_geometry_gives_the_safe_output_from_the_first_step() {
    let mut g = ArmGeometry::testbed();
    g.palm = [[0.0, -0.02]; 3]; // every limb line through one palm point
    let mut c = ArmController::new(g, ArmControlConfig::default());
    let sp = ArmSetpoint::passive(&g);
    let mut s = home_sensors(&g);
    s.actuator_pos[1] = f64::NAN;
    // Before any command: finite measured positions are held, the NaN one at mid-stroke.
    let (cmd, rep) = c.step(DT, &s, &sp);
    assert_eq!(cmd.actuator_pos[0], s.actuator_pos[0]);
    assert_eq!(cmd.actuator_pos[1], g.mid_stroke());
    assert!(rep.flags.contains(ArmFlags::SAFE_HOLD));
    // A slightly displaced palm: the concurrent-limb Jacobian is singular, FK must refuse.
    let mut c = ArmController::new(g, ArmControlConfig::default());
    let s = sensors_at(&g, &[g.home[0] + 0.01, g.home[1], 0.0], &[0.0; 3]);
    let (cmd, rep) = c.step(DT, &s, &sp);
    assert!(
        rep.flags
            .contains(ArmFlags::FK_FAILED | ArmFlags::SAFE_HOLD),
        "{}",
        rep.flags
    );
    assert!(cmd.actuator_pos.iter().all(|a| a.is_finite()));
}

#[test]
fn bad_dt_is_refused() {
    let g = ArmGeometry::testbed();
    let mut c = ArmController::new(g, ArmControlConfig::default());
    let sp = ArmSetpoint::stiffness(g.home, paper_k(), [0.0, 44.0, 0.0]);
    let (good, _) = c.step(DT, &home_sensors(&g), &sp);
    for dt in [0.0, -DT, f64::NAN, f64::INFINITY, 1.0] {
        let (cmd, rep) = c.step(dt, &home_sensors(&g), &sp);
        assert_eq!(cmd, good, "dt {dt}");
        assert!(rep.flags.contains(ArmFlags::BAD_DT | ArmFlags::SAFE_HOLD));
        assert!(matches!(rep.fault, Some(ArmFault::BadDt { .. })));
    }
}

#[test]
fn large_setpoint_change_is_rate_limited_to_actuator_speed() {
    let g = ArmGeometry::testbed();
    let mut c = ArmController::new(g, unfiltered());
    let s = home_sensors(&g);
    // Ask for 60 N forward: limbs 1 and 2 must extend by about 6 mm, 20 times one step's
    // 0.3 mm.
    let sp = ArmSetpoint::stiffness(g.home, paper_k(), [0.0, 60.0, 0.0]);
    let (cmd, rep) = c.step(DT, &s, &sp);
    assert!(
        rep.flags
            .contains(ArmFlags::SPEED_LIMITED | ArmFlags::SATURATED)
    );
    let max_step = g.max_speed * DT;
    for i in 0..3 {
        assert!((cmd.actuator_pos[i] - s.actuator_pos[i]).abs() <= max_step + 1e-15);
    }
    assert!((cmd.actuator_pos[0] - s.actuator_pos[0] - max_step).abs() < 1e-12);
}

#[test]
fn passive_mode_holds_positions_and_reports() {
    let g = ArmGeometry::testbed();
    let mut c = ArmController::new(g, unfiltered());
    let stiff = ArmSetpoint::stiffness(g.home, paper_k(), [0.0, 20.0, 0.0]);
    let mut s = home_sensors(&g);
    let mut last = [0.0; 3];
    for _ in 0..20 {
        let (cmd, _) = c.step(DT, &s, &stiff);
        s.actuator_pos = cmd.actuator_pos; // ideal actuators
        last = cmd.actuator_pos;
    }
    // The object now pushes the palm: deflections appear. Passive must not react.
    let passive = ArmSetpoint::passive(&g);
    let x = [g.home[0] + 0.005, g.home[1] - 0.004, 0.02];
    let l = g.limb_lengths(&x);
    let pushed = ArmSensors {
        actuator_pos: last,
        spring_deflection: core::array::from_fn(|i| l[i] - last[i] - g.spring_free_length),
    };
    for _ in 0..10 {
        let (cmd, rep) = c.step(DT, &pushed, &passive);
        assert_eq!(cmd.actuator_pos, last);
        assert_eq!(rep.mode, ArmMode::Passive);
        assert_eq!(rep.desired_wrench, None);
        for (got, want) in rep.pose.iter().zip(x) {
            assert!((got - want).abs() < 1e-9, "{:?}", rep.pose);
        }
        // The wrench report is the springs' force mapped through J^T.
        let tau: [f64; 3] = core::array::from_fn(|i| -g.spring_k * pushed.spring_deflection[i]);
        let f = fd_jacobian(&g, &x).transpose() * Vector3::from(tau);
        for k in 0..3 {
            assert!(
                (rep.wrench[k] - f[k]).abs() < 1e-6,
                "{:?} vs {f:?}",
                rep.wrench
            );
        }
    }
}

#[test]
fn indefinite_stiffness_is_rejected_and_the_old_setpoint_stays() {
    let g = ArmGeometry::testbed();
    let mut c = ArmController::new(g, unfiltered());
    let s = sensors_at(&g, &[g.home[0] + 0.01, g.home[1], 0.0], &[0.0; 3]);
    // Never accepted anything: passive.
    let bad = ArmSetpoint::stiffness(
        g.home,
        [
            [20000.0, 0.0, -14000.0],
            [0.0, 35000.0, 0.0],
            [-14000.0, 0.0, 6500.0],
        ],
        [0.0; 3],
    );
    let (_, rep) = c.step(DT, &s, &bad);
    assert_eq!(rep.mode, ArmMode::Passive);
    assert!(rep.flags.contains(ArmFlags::SETPOINT_REJECTED));
    assert!(matches!(
        rep.setpoint_error,
        Some(SetpointError::Indefinite {
            axes: "x-theta",
            ..
        })
    ));

    let good = ArmSetpoint::stiffness(g.home, paper_k(), [0.0, 44.0, 0.0]);
    let (_, first) = c.step(DT, &s, &good);
    assert_eq!(first.mode, ArmMode::Stiffness);
    let (_, rep) = c.step(DT, &s, &bad);
    assert_eq!(rep.mode, ArmMode::Stiffness);
    assert!(rep.flags.contains(ArmFlags::SETPOINT_REJECTED));
    assert_eq!(rep.desired_wrench, first.desired_wrench);
    assert_eq!(c.setpoint(), Some(&good));
}

#[test]
fn near_limit_and_stroke_end_flags() {
    let g = ArmGeometry::testbed();
    let cfg = ArmControlConfig::default();
    let mut c = ArmController::new(g, cfg);
    let sp = ArmSetpoint::passive(&g);
    let (_, rep) = c.step(DT, &home_sensors(&g), &sp);
    assert!(
        !rep.flags
            .intersects(ArmFlags::NEAR_LIMIT | ArmFlags::AT_STROKE_END)
    );

    // Pose shifted so that limb 3's actuator is near, then at, its short end.
    for (a3, near, end) in [
        (g.stroke[0] + 0.5 * cfg.near_limit_margin, true, false),
        (g.stroke[0] + cfg.soft_limit_margin, true, true),
    ] {
        let mut c = ArmController::new(g, cfg);
        let mut s = home_sensors(&g);
        let shift = s.actuator_pos[2] - a3;
        s.actuator_pos[2] = a3;
        s.spring_deflection[2] += shift; // same limb length: the palm has not moved
        let (_, rep) = c.step(DT, &s, &sp);
        assert_eq!(
            rep.flags.contains(ArmFlags::NEAR_LIMIT),
            near,
            "{}",
            rep.flags
        );
        assert_eq!(
            rep.flags.contains(ArmFlags::AT_STROKE_END),
            end,
            "{}",
            rep.flags
        );
    }
}

/// One cycle's inputs for the random-sequence property test.
#[derive(Clone, Debug)]
struct Cycle {
    dt: f64,
    pose: [f64; 3],
    tau: [f64; 3],
    corrupt: Option<(usize, f64)>,
    sp: u8,
    f: [f64; 3],
}

fn cycle() -> impl Strategy<Value = Cycle> {
    (
        prop_oneof![20 => 0.0005..0.02f64, 1 => Just(f64::NAN), 1 => Just(0.0), 1 => Just(0.2)],
        (-0.05..0.05f64, -0.05..0.05f64, -0.3..0.3f64),
        prop::array::uniform3(-150.0..150.0f64),
        prop::option::weighted(0.1, (0..6usize, prop_oneof![Just(f64::NAN), -1.0..1.0f64])),
        0..4u8,
        (-50.0..50.0f64, 0.0..80.0f64, -5.0..5.0f64),
    )
        .prop_map(|(dt, p, tau, corrupt, sp, f)| Cycle {
            dt,
            pose: [p.0, p.1, p.2],
            tau,
            corrupt,
            sp,
            f: [f.0, f.1, f.2],
        })
}

fn inputs(g: &ArmGeometry, c: &Cycle) -> (ArmSensors, ArmSetpoint) {
    let h = g.home;
    let x = [h[0] + c.pose[0], h[1] + c.pose[1], h[2] + c.pose[2]];
    let mut s = sensors_at(g, &x, &c.tau);
    if let Some((i, v)) = c.corrupt {
        if i < 3 {
            s.actuator_pos[i] = v;
        } else {
            s.spring_deflection[i - 3] = v;
        }
    }
    let sp = match c.sp {
        0 => ArmSetpoint::passive(g),
        1 => ArmSetpoint::force(g, c.f),
        2 => ArmSetpoint::stiffness(h, paper_k(), c.f),
        // Indefinite: must be rejected every time.
        _ => ArmSetpoint::stiffness(h, [[1.0, 0.0, 5.0], [0.0, 1.0, 0.0], [5.0, 0.0, 1.0]], c.f),
    };
    (s, sp)
}

proptest! {
    #![proptest_config(pcfg(128, 0x5a7))]

    #[test]
    fn commands_always_respect_stroke_and_speed_and_are_deterministic(
        cycles in prop::collection::vec(cycle(), 1..80)
    ) {
        let g = ArmGeometry::testbed();
        let cfg = ArmControlConfig::default();
        let mut a = ArmController::new(g, cfg);
        let mut b = ArmController::new(g, cfg);
        let mut prev: Option<[f64; 3]> = None;
        for c in &cycles {
            let (s, sp) = inputs(&g, c);
            let (cmd, rep) = a.step(c.dt, &s, &sp);
            let (cmd_b, rep_b) = b.step(c.dt, &s, &sp);
            // Bit-identical: compare the bit patterns, NaN-safe.
            for i in 0..3 {
                prop_assert_eq!(cmd.actuator_pos[i].to_bits(), cmd_b.actuator_pos[i].to_bits());
                prop_assert_eq!(rep.pose[i].to_bits(), rep_b.pose[i].to_bits());
                prop_assert_eq!(rep.wrench[i].to_bits(), rep_b.wrench[i].to_bits());
            }
            prop_assert_eq!(rep.flags, rep_b.flags);

            prop_assert!(cmd.actuator_pos.iter().all(|v| v.is_finite()));
            prop_assert!(rep.pose.iter().chain(rep.wrench.iter()).all(|v| v.is_finite()));
            for i in 0..3 {
                prop_assert!(cmd.actuator_pos[i] >= g.stroke[0] && cmd.actuator_pos[i] <= g.stroke[1]);
            }
            if c.sp == 3 {
                prop_assert!(rep.flags.contains(ArmFlags::SETPOINT_REJECTED));
            }
            if let Some(p) = prev {
                if rep.flags.contains(ArmFlags::SAFE_HOLD) {
                    prop_assert_eq!(cmd.actuator_pos, p);
                } else {
                    for (now, before) in cmd.actuator_pos.iter().zip(p) {
                        let inside = before >= g.stroke[0] && before <= g.stroke[1];
                        if inside {
                            prop_assert!((now - before).abs()
                                <= g.max_speed * c.dt * (1.0 + 1e-12),
                                "moved {} in {} s", now - before, c.dt);
                        }
                    }
                }
            }
            prev = Some(cmd.actuator_pos);
        }
    }
}

#[test]
fn free_palm_in_stiffness_mode_returns_to_x0() {
    // No object: the light palm relaxes the springs at once, so each cycle the palm moves to
    // where the commanded actuators put it. Eq. (1) with zero preload then drives it to x0,
    // with the default filters in the loop.
    let g = ArmGeometry::testbed();
    let mut c = ArmController::new(g, ArmControlConfig::default());
    let sp = ArmSetpoint::stiffness(g.home, paper_k(), [0.0; 3]);
    let x = [g.home[0] + 0.02, g.home[1] - 0.015, 0.1];
    let l = g.limb_lengths(&x);
    let mut a: [f64; 3] = core::array::from_fn(|i| l[i] - g.spring_free_length);
    let mut err = f64::INFINITY;
    for _ in 0..500 {
        let s = ArmSensors {
            actuator_pos: a,
            spring_deflection: [0.0; 3],
        };
        let (cmd, rep) = c.step(DT, &s, &sp);
        assert_eq!(rep.fault, None);
        a = cmd.actuator_pos;
        err = (0..3)
            .map(|k| (rep.pose[k] - g.home[k]).abs())
            .fold(0.0, f64::max);
    }
    assert!(err < 1e-6, "pose error {err} after 1 s");
}
