//! A synthetic run record shaped like the paper's experiment 1 with a handover: robot A
//! (omnidirectional, fork) ahead of robot B (differential drive, active arm) carrying a box
//! along a straight stretch and a left turn, one known and one hidden obstacle, a few events.
//! Deterministic (closed-form signals, no randomness).

#![allow(dead_code)]

pub mod team;

use palanquin_report::record::{
    Event, LinkStats, ObjectSample, ObstacleShape, RobotInfo, RobotMetrics, RobotSample, RunRecord,
    Stat, StopMetrics, Summary, TimingRow,
};

/// Distance between the two platforms along the path, m (the paper's r12).
const R12: f64 = 1.3;
const SPEED: f64 = 0.3;
const STRAIGHT: f64 = 3.0;
const RADIUS: f64 = 2.0;
pub const HOME: [f64; 2] = [0.254, 0.568];
pub const DETAIL_WITH_COMMA_AND_QUOTE: &str = "obstacle at (6.0, 3.0), \"unplanned\"";

/// Pose on the path at arc length `s`: straight along x, then a left arc.
fn curve(s: f64) -> [f64; 3] {
    if s < STRAIGHT {
        [s, 0.0, 0.0]
    } else {
        let a = (s - STRAIGHT) / RADIUS;
        [STRAIGHT + RADIUS * a.sin(), RADIUS * (1.0 - a.cos()), a]
    }
}

fn curvature(s: f64) -> f64 {
    if s < STRAIGHT { 0.0 } else { 1.0 / RADIUS }
}

/// The record with `n` samples per series at 20 Hz.
pub fn record(n: usize) -> RunRecord {
    let dt = 0.05;
    let robots = vec![
        RobotInfo {
            id: 1,
            name: "A".into(),
            platform: "omni".into(),
            arm: "fork".into(),
            arm_home: [0.0, 0.0],
        },
        RobotInfo {
            id: 2,
            name: "B".into(),
            platform: "diff".into(),
            arm: "active".into(),
            arm_home: HOME,
        },
    ];
    let mut a = Vec::with_capacity(n);
    let mut b = Vec::with_capacity(n);
    let mut object = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 * dt;
        let s = SPEED * t;
        let pa = curve(s + R12);
        let pb = curve(s);
        let wobble = (0.8 * t).sin();
        let ideal_a = [SPEED, 0.0, SPEED * curvature(s + R12)];
        let ideal_b = [SPEED, 0.0, SPEED * curvature(s)];
        a.push(RobotSample {
            t,
            pose: pa,
            estimate: pa,
            q_ref: [pa[0], pa[1]],
            p_actual: [pa[0] + 0.001 * wobble, pa[1]],
            arm: [0.0; 3],
            wrench: [0.0; 3],
            wrench_desired: [0.0; 3],
            cmd: [ideal_a[0], 0.01 * wobble, ideal_a[2]],
            ideal: ideal_a,
            leader: u8::from(t < 8.0),
            arm_est: [0.0; 3],
            mode: 1,
        });
        let (sb, cb) = pb[2].sin_cos();
        // The arm's home point in the world, in front of and to the right of the platform.
        let q = [
            pb[0] + HOME[0] * sb + HOME[1] * cb,
            pb[1] - HOME[0] * cb + HOME[1] * sb,
        ];
        let arm = [
            HOME[0] + 0.004 * wobble,
            HOME[1] - 0.003 * wobble,
            0.02 * wobble,
        ];
        b.push(RobotSample {
            t,
            pose: pb,
            estimate: pb,
            q_ref: q,
            p_actual: [q[0] + 0.004 * wobble, q[1] - 0.003 * wobble],
            arm,
            wrench: [
                350.0 * (HOME[0] - arm[0]),
                44.0 + 525.0 * (HOME[1] - arm[1]),
                -90.0 * arm[2],
            ],
            wrench_desired: [0.0, 44.0, 0.0],
            cmd: [ideal_b[0] + 0.02 * wobble, 0.0, ideal_b[2] - 0.01 * wobble],
            ideal: ideal_b,
            leader: u8::from(t >= 8.0),
            arm_est: [arm[0] + 0.0005, arm[1], arm[2]],
            mode: 1,
        });
        object.push(ObjectSample {
            t,
            pose: curve(s + R12 / 2.0),
            normal: vec![44.0 - 2.0 * wobble, 44.0 + 2.0 * wobble],
            bending_ratio: 0.1 + 0.05 * wobble.abs(),
        });
    }
    let duration = (n.max(1) - 1) as f64 * dt;
    let planned = vec![
        (0..=200)
            .map(|k| curve(R12 + k as f64 * 0.05))
            .map(|p| [p[0], p[1]])
            .collect(),
        b.iter().step_by(4).map(|s| s.q_ref).collect(),
    ];
    let obstacles = vec![
        ObstacleShape::Circle {
            center: [2.0, -1.0],
            radius: 0.4,
            known: true,
        },
        ObstacleShape::Box {
            center: [5.5, 3.0],
            half_extents: [0.4, 0.25],
            angle: 0.3,
            known: false,
        },
    ];
    let events = vec![
        Event {
            t: 7.5,
            robot: 2,
            kind: "request".into(),
            detail: DETAIL_WITH_COMMA_AND_QUOTE.into(),
        },
        Event {
            t: 8.0,
            robot: 1,
            kind: "handover".into(),
            detail: "lead A -> B, epoch 2".into(),
        },
        Event {
            t: duration,
            robot: 0,
            kind: "stop".into(),
            detail: "goal reached".into(),
        },
    ];
    let st = |max: f64, rms: f64| Stat { max, rms };
    let summary = Summary {
        scenario: "synthetic-exp1".into(),
        seed: 42,
        success: true,
        failure: None,
        failure_time: None,
        stop_reason: Some("goal reached".into()),
        duration_s: duration,
        distance_carried_m: SPEED * duration,
        formation_err: st(0.0123, 0.0045),
        min_clearance_m: Some(0.321),
        handovers_s: vec![8.0],
        robots: vec![
            RobotMetrics {
                id: 1,
                name: "A".into(),
                arm_dev: None,
                force_err: None,
                tracking_err: st(0.001, 0.0007),
                estimate_err: st(0.0021, 0.0011),
                oldest_plan_s: 0.0,
            },
            RobotMetrics {
                id: 2,
                name: "B".into(),
                arm_dev: Some([st(0.004, 0.0028), st(0.003, 0.0021), st(0.02, 0.014)]),
                force_err: Some([st(1.4, 0.99), st(1.575, 1.11), st(1.8, 1.27)]),
                tracking_err: st(0.005, 0.0035),
                estimate_err: st(0.0042, 0.0019),
                oldest_plan_s: 0.06,
            },
        ],
        stops: vec![StopMetrics {
            t: duration - 2.0,
            robot: 1,
            cause: "TaskComplete (member 0)".into(),
            spread_s: 0.02,
            duration_s: Some(1.9),
            formation_err_max_m: 0.0043,
            arm_dev_max: vec![(2, [0.0031, 0.0022, 0.011])],
        }],
        links: vec![
            LinkStats {
                from: 1,
                to: 2,
                sent: 1000,
                lost: 12,
                accepted: 988,
                rejected: 0,
            },
            LinkStats {
                from: 2,
                to: 1,
                sent: 1000,
                lost: 9,
                accepted: 990,
                rejected: 1,
            },
        ],
        phases: Vec::new(),
        wall_s: 0.25,
    };
    RunRecord {
        title: "Experiment 1 <synthetic>: box, stiffness control".into(),
        description: "Two robots carry the box through a left turn.\nSynthetic data for tests."
            .into(),
        robots,
        series: vec![a, b],
        object,
        planned,
        obstacles,
        events,
        summary,
        timing: vec![TimingRow {
            daemon: "robotd-B".into(),
            what: "wake latency".into(),
            period_s: 0.01,
            count: 1000,
            p50_s: 40e-6,
            p99_s: 120e-6,
            p999_s: 300e-6,
            max_s: 900e-6,
            missed: Some(0),
        }],
    }
}

/// A fresh, empty directory under the system temp dir, removed again on drop.
pub struct TempDir(pub std::path::PathBuf);

impl TempDir {
    pub fn new(name: &str) -> TempDir {
        let p = std::env::temp_dir().join(format!(
            "palanquin-report-test-{}-{name}",
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&p);
        TempDir(p)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}
