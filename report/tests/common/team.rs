//! A synthetic run of a team of any size: `n` platforms in a grid formation marching along +x
//! for a given duration at a given record rate, carrying a box or (formation marching) no
//! object. Deterministic (closed-form signals, no randomness), shaped like what `palanquin
//! sim` records: one sample per member per record period, one "stop" event per member at the
//! end, a handover, every directed link counted.
//!
//! Which member is what is fixed, so tests can name them: [`FIRST_LEADER`] leads until 60 % of
//! the run, [`SECOND_LEADER`] after; [`WORST_TRACKING`] has the largest tracking error
//! ([`WORST_TRACKING_M`]); when carrying, [`ACTIVE_ARM`] has the active arm and the others forks.

use palanquin_report::record::{
    Event, LinkStats, ObjectSample, ObstacleShape, RobotInfo, RobotMetrics, RobotSample, RunRecord,
    Stat, StopMetrics, Summary,
};

/// Formation speed, m/s.
pub const SPEED: f64 = 0.3;
/// Grid spacing between neighbouring platforms, m.
pub const SPACING: f64 = 1.2;
/// Plant index of the initial leader.
pub const FIRST_LEADER: usize = 0;
/// Plant index of the member that takes the lead at 60 % of the run (for `n > 5`).
pub const SECOND_LEADER: usize = 5;
/// Plant index of the member with the worst tracking error (for `n > 41`; else the last one).
pub const WORST_TRACKING: usize = 41;
/// Its tracking error's maximum, m.
pub const WORST_TRACKING_M: f64 = 0.0123;
/// Plant index of the member with the active arm when carrying.
pub const ACTIVE_ARM: usize = 1;
/// The active arm's home, arm frame, m.
const HOME: [f64; 2] = [0.254, 0.568];

/// The member name of plant index `i`: R01, R02, ... (two digits up to 99).
pub fn name(i: usize) -> String {
    format!("R{:02}", i + 1)
}

/// Plant index of the member with the worst tracking error in a team of `n`.
pub fn worst_tracking(n: usize) -> usize {
    WORST_TRACKING.min(n - 1)
}

/// Plant index of the second leader in a team of `n`.
pub fn second_leader(n: usize) -> usize {
    SECOND_LEADER.min(n - 1)
}

/// Amplitude of member `i`'s lateral wobble, m: its tracking error's maximum.
fn amplitude(i: usize, n: usize) -> f64 {
    if i == worst_tracking(n) {
        WORST_TRACKING_M
    } else {
        // 2.0 .. 8.0 mm, spread over the team without ties at the top.
        0.002 + 0.0005 * ((i * 7) % 13) as f64
    }
}

/// Formation slot of member `i`: rows behind the leader's row, columns across, m.
fn slot(i: usize, n: usize) -> [f64; 2] {
    let cols = (n as f64).sqrt().ceil() as usize;
    let (r, c) = (i / cols, i % cols);
    [
        -(r as f64) * SPACING,
        (c as f64 - (cols - 1) as f64 / 2.0) * SPACING,
    ]
}

/// The record of `n` members over `duration_s` at `rate_hz`, carrying a box (`carry`) or
/// marching without an object.
pub fn team(n: usize, duration_s: f64, rate_hz: f64, carry: bool) -> RunRecord {
    assert!(n >= 1);
    let dt = 1.0 / rate_hz;
    let samples = (duration_s * rate_hz).round() as usize + 1;
    let handover_t = 0.6 * duration_s;
    let second = second_leader(n);
    let robots: Vec<RobotInfo> = (0..n)
        .map(|i| {
            let active = carry && i == ACTIVE_ARM;
            RobotInfo {
                id: i as u16 + 1,
                name: name(i),
                platform: if i % 3 == 2 { "omni" } else { "diff" }.into(),
                arm: if !carry {
                    "none"
                } else if active {
                    "active"
                } else {
                    "fork"
                }
                .into(),
                arm_home: if active { HOME } else { [0.0, 0.0] },
            }
        })
        .collect();
    let mut series: Vec<Vec<RobotSample>> = vec![Vec::with_capacity(samples); n];
    let mut object = Vec::new();
    for k in 0..samples {
        let t = k as f64 * dt;
        let x0 = SPEED * t;
        for (i, s) in series.iter_mut().enumerate() {
            let off = slot(i, n);
            let a = amplitude(i, n);
            let w = 0.3 + 0.01 * i as f64;
            let wobble = a * (w * t).sin();
            let pose = [x0 + off[0], off[1] + wobble, 0.02 * (w * t).cos()];
            let active = carry && i == ACTIVE_ARM;
            let arm = if active {
                [
                    HOME[0] + 0.004 * (0.8 * t).sin(),
                    HOME[1] - 0.003 * (0.8 * t).sin(),
                    0.02 * (0.8 * t).sin(),
                ]
            } else {
                [0.0; 3]
            };
            let leader = if t < handover_t {
                i == FIRST_LEADER
            } else {
                i == second
            };
            s.push(RobotSample {
                t,
                pose,
                estimate: pose,
                q_ref: [x0 + off[0], off[1]],
                p_actual: [pose[0], pose[1]],
                arm,
                wrench: if active {
                    [
                        350.0 * (HOME[0] - arm[0]),
                        44.0 + 525.0 * (HOME[1] - arm[1]),
                        -90.0 * arm[2],
                    ]
                } else {
                    [0.0; 3]
                },
                wrench_desired: if active { [0.0, 44.0, 0.0] } else { [0.0; 3] },
                cmd: [
                    SPEED + a * w * (w * t).cos(),
                    0.0,
                    -0.02 * w * (w * t).sin(),
                ],
                ideal: [SPEED, 0.0, 0.0],
                leader: u8::from(leader),
                arm_est: arm,
                mode: 1,
            });
        }
        if carry {
            object.push(ObjectSample {
                t,
                pose: [x0 + slot(n - 1, n)[0] / 2.0, 0.0, 0.0],
                normal: (0..n)
                    .map(|i| 44.0 + 2.0 * ((0.5 + 0.01 * i as f64) * t).sin())
                    .collect(),
                bending_ratio: 0.0,
            });
        }
    }
    let duration = (samples - 1) as f64 * dt;
    let planned = (0..n)
        .map(|i| {
            let off = slot(i, n);
            (0..=100)
                .map(|k| [off[0] + SPEED * duration * k as f64 / 100.0, off[1]])
                .collect()
        })
        .collect();
    let mut events = vec![Event {
        t: handover_t,
        robot: second as u16 + 1,
        kind: "handover".into(),
        detail: format!("{} leads epoch 2", name(second)),
    }];
    events.extend((0..n).map(|i| Event {
        t: duration - 2.0 + 0.001 * i as f64,
        robot: i as u16 + 1,
        kind: "stop".into(),
        detail: format!("{} stops: TaskComplete (member 0)", name(i)),
    }));
    let st = |max: f64, rms: f64| Stat { max, rms };
    let metrics = (0..n)
        .map(|i| {
            let a = amplitude(i, n);
            let active = carry && i == ACTIVE_ARM;
            RobotMetrics {
                id: i as u16 + 1,
                name: name(i),
                arm_dev: active.then(|| [st(0.004, 0.0028), st(0.003, 0.0021), st(0.02, 0.014)]),
                force_err: active.then(|| [st(1.4, 0.99), st(1.575, 1.11), st(1.8, 1.27)]),
                tracking_err: st(a, a / std::f64::consts::SQRT_2),
                estimate_err: st(0.5 * a, 0.3 * a),
                oldest_plan_s: 0.02 * (i % 4) as f64,
            }
        })
        .collect();
    let sent = (duration * 50.0) as u64;
    let links = (0..n)
        .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
        .map(|(i, j)| {
            let lost = ((i * 31 + j * 17) % 23) as u64;
            LinkStats {
                from: i as u16 + 1,
                to: j as u16 + 1,
                sent,
                lost,
                accepted: sent - lost,
                rejected: u64::from((i + j) % 11 == 0),
            }
        })
        .collect();
    let summary = Summary {
        scenario: format!("synthetic-team-{n}"),
        seed: 7,
        success: true,
        failure: None,
        failure_time: None,
        stop_reason: Some("TaskComplete".into()),
        duration_s: duration,
        distance_carried_m: SPEED * duration,
        formation_err: st(0.0151, 0.006),
        min_clearance_m: Some(1.5),
        handovers_s: if n > 1 { vec![handover_t] } else { vec![] },
        robots: metrics,
        stops: vec![StopMetrics {
            t: duration - 2.0,
            robot: 1,
            cause: "TaskComplete (member 0)".into(),
            spread_s: 0.06,
            duration_s: Some(1.9),
            formation_err_max_m: 0.004,
            arm_dev_max: if carry {
                vec![(ACTIVE_ARM as u16 + 1, [0.0031, 0.0022, 0.011])]
            } else {
                vec![]
            },
        }],
        links,
        phases: Vec::new(),
        wall_s: 0.0,
    };
    let ahead = SPEED * duration * 0.5;
    RunRecord {
        title: format!("A team of {n}"),
        description: if carry {
            format!("{n} robots carry a box along a straight line. Synthetic data for tests.")
        } else {
            format!("{n} robots march in formation along a straight line. Synthetic data.")
        },
        robots,
        series,
        object,
        planned,
        obstacles: vec![ObstacleShape::Circle {
            center: [ahead, slot(0, n)[1] - 3.0 * SPACING],
            radius: 0.5,
            known: true,
        }],
        events,
        summary,
        timing: vec![],
    }
}
