//! What each time-series figure shows, mapped from the record to panels of lines.
//!
//! Units on the plots follow the paper's figures: arm positions in mm and angles in degrees,
//! forces in N and moments in N m, velocities in m/s and rad/s. Angles are unwrapped so a
//! heading passing +-180 degrees stays one continuous line.
//!
//! Each figure draws the members [`Members`] chooses among those it concerns (every member of
//! a small team; at most [`PLOT_MEMBERS`](crate::report::members::PLOT_MEMBERS) of a large
//! one) and returns them with the SVG, so the caption can name them.

use plotters::style::RGBColor;

use super::Drawn;
use super::chart::{Line, NEUTRAL, Panel, time_figure};
use crate::record::{RobotSample, RunRecord};
use crate::report::ReportError;
use crate::report::members::{Members, applies_force};

/// The smallest and largest normal force over a large team's contacts: darker than the
/// muted members' grey, which would vanish against the frame.
const ENVELOPE: RGBColor = RGBColor(150, 150, 150);

const MM: f64 = 1000.0;
const DEG: f64 = 180.0 / std::f64::consts::PI;

/// `(t, f(sample))` for every sample.
fn ts(samples: &[RobotSample], f: impl Fn(&RobotSample) -> f64) -> Vec<(f64, f64)> {
    samples.iter().map(|s| (s.t, f(s))).collect()
}

/// A horizontal reference line over the time span.
fn level(t: (f64, f64), v: f64) -> Vec<(f64, f64)> {
    vec![(t.0, v), (t.1, v)]
}

/// Removes 2 pi jumps between consecutive angles, rad (a non-finite value restarts it).
pub(crate) fn unwrap_angles(points: &mut [(f64, f64)]) {
    let mut offset = 0.0;
    let mut prev: Option<f64> = None;
    for p in points.iter_mut() {
        if !p.1.is_finite() {
            prev = None;
            continue;
        }
        let raw = p.1;
        if let Some(q) = prev {
            let d = raw + offset - q;
            offset -= std::f64::consts::TAU * (d / std::f64::consts::TAU).round();
        }
        p.1 = raw + offset;
        prev = Some(p.1);
    }
}

fn scaled(mut pts: Vec<(f64, f64)>, k: f64) -> Vec<(f64, f64)> {
    pts.iter_mut().for_each(|p| p.1 *= k);
    pts
}

/// The drawn members with the active compliant arm, in the figures' order.
fn active_arms(rec: &RunRecord, m: &Members) -> Vec<usize> {
    m.drawn(rec, |i| rec.robots[i].has_active_arm())
}

/// The panels of each drawn robot laid out: a column per robot for a small team (as the
/// paper's figures), and for a large team's more than three a row per robot, so that each
/// panel keeps a third of the width.
fn layout(per_robot: Vec<Vec<Panel>>, m: &Members) -> (Vec<Panel>, usize) {
    if !m.large || per_robot.len() <= 3 {
        return by_column(per_robot);
    }
    let cols = per_robot.iter().map(Vec::len).max().unwrap_or(1);
    (per_robot.into_iter().flatten().collect(), cols)
}

/// Panels per robot, interleaved so that each robot gets a column and each quantity a row.
fn by_column(per_robot: Vec<Vec<Panel>>) -> (Vec<Panel>, usize) {
    let cols = per_robot.len();
    let rows = per_robot.iter().map(Vec::len).max().unwrap_or(0);
    let mut columns: Vec<std::vec::IntoIter<Panel>> =
        per_robot.into_iter().map(Vec::into_iter).collect();
    let mut out = Vec::with_capacity(rows * cols);
    for _ in 0..rows {
        for c in columns.iter_mut() {
            out.extend(c.next());
        }
    }
    (out, cols)
}

/// A figure function's result: the drawn figure, or `None` when it has nothing to show.
type Figure = Result<Option<Drawn>, ReportError>;

/// The figure `plot` of `panels` laid out in `cols` columns, showing `members`.
fn figure(
    plot: &'static str,
    (panels, cols): (Vec<Panel>, usize),
    t: (f64, f64),
    members: Vec<usize>,
) -> Figure {
    time_figure(plot, &panels, cols, t).map(|svg| Some(Drawn { svg, members }))
}

/// Arm pose against home (Fig. 7, 9, 12): x_a, y_a in mm and theta_a in degrees, for each
/// robot with an active arm; home dashed (theta_a home is 0, as in the paper).
/// `None` when no robot has an active arm.
pub(crate) fn arm_pose(rec: &RunRecord, m: &Members, t: (f64, f64)) -> Figure {
    let arms = active_arms(rec, m);
    if arms.is_empty() {
        return Ok(None);
    }
    let per_robot = arms
        .iter()
        .map(|&i| {
            let info = &rec.robots[i];
            let s = &rec.series[i];
            let c = m.color(i);
            let n = &info.name;
            let mut theta = ts(s, |s| s.arm[2]);
            unwrap_angles(&mut theta);
            vec![
                Panel {
                    title: format!("{n}: arm x_a against home"),
                    y_desc: "x_a [mm]".into(),
                    lines: vec![
                        Line::actual(format!("{n} x_a"), c, &ts(s, |s| s.arm[0] * MM)),
                        Line::desired("home".into(), NEUTRAL, &level(t, info.arm_home[0] * MM)),
                    ],
                },
                Panel {
                    title: format!("{n}: arm y_a against home"),
                    y_desc: "y_a [mm]".into(),
                    lines: vec![
                        Line::actual(format!("{n} y_a"), c, &ts(s, |s| s.arm[1] * MM)),
                        Line::desired("home".into(), NEUTRAL, &level(t, info.arm_home[1] * MM)),
                    ],
                },
                Panel {
                    title: format!("{n}: arm orientation θ_a against home"),
                    y_desc: "θ_a [deg]".into(),
                    lines: vec![
                        Line::actual(format!("{n} θ_a"), c, &scaled(theta, DEG)),
                        Line::desired("home".into(), NEUTRAL, &level(t, 0.0)),
                    ],
                },
            ]
        })
        .collect();
    figure("arm pose", layout(per_robot, m), t, arms)
}

/// Forces against desired (Fig. 8): Fx, Fy in N and Mz in N m, desired dashed, for each robot
/// with an active arm or with any nonzero recorded wrench. `None` when there is none, and
/// without an object (a marching formation applies no force to anything).
pub(crate) fn forces(rec: &RunRecord, m: &Members, t: (f64, f64)) -> Figure {
    if rec.object.is_empty() {
        return Ok(None);
    }
    let robots = m.drawn(rec, |i| applies_force(rec, i));
    if robots.is_empty() {
        return Ok(None);
    }
    let names = [("Fx", "Fx [N]"), ("Fy", "Fy [N]"), ("Mz", "Mz [N m]")];
    let per_robot = robots
        .iter()
        .map(|&i| {
            let info = &rec.robots[i];
            let s = &rec.series[i];
            let c = m.color(i);
            let n = &info.name;
            names
                .iter()
                .enumerate()
                .map(|(k, (q, unit))| Panel {
                    title: format!("{n}: {q} applied to the object, against desired"),
                    y_desc: (*unit).into(),
                    lines: vec![
                        Line::actual(format!("{n} {q}"), c, &ts(s, |s| s.wrench[k])),
                        Line::desired(
                            format!("{n} {q} desired"),
                            c,
                            &ts(s, |s| s.wrench_desired[k]),
                        ),
                    ],
                })
                .collect()
        })
        .collect();
    figure("forces", layout(per_robot, m), t, robots)
}

/// Velocities (Fig. 11, 12, 14): commanded (solid) against ideal feed-forward (dashed) forward
/// velocity and angular velocity of every robot, plus the lateral velocity of omnidirectional
/// platforms. `None` without robots.
pub(crate) fn velocities(rec: &RunRecord, m: &Members, t: (f64, f64)) -> Figure {
    let drawn = m.drawn(rec, |_| true);
    if drawn.is_empty() {
        return Ok(None);
    }
    let mut forward = Vec::new();
    let mut lateral = Vec::new();
    let mut angular = Vec::new();
    for &i in &drawn {
        let info = &rec.robots[i];
        let s = &rec.series[i];
        let c = m.color(i);
        let n = &info.name;
        // A large team's legend names each member once (the panel titles say which line is
        // which), so six members' twelve lines keep a legend that fits the panel.
        let pair = |k: usize, sym: &str| {
            let mut ideal = Line::desired(format!("{n} {sym} ideal"), c, &ts(s, |s| s.ideal[k]));
            if m.large {
                ideal.label = None;
            }
            let cmd = if m.large {
                n.to_string()
            } else {
                format!("{n} {sym} cmd")
            };
            [Line::actual(cmd, c, &ts(s, |s| s.cmd[k])), ideal]
        };
        forward.extend(pair(0, "v_x"));
        if info.platform == "omni" {
            lateral.extend(pair(1, "v_y"));
        }
        angular.extend(pair(2, "ω"));
    }
    let mut panels = vec![Panel {
        title: "Forward velocity: commanded against ideal (feed-forward)".into(),
        y_desc: "v_x [m/s]".into(),
        lines: forward,
    }];
    if !lateral.is_empty() {
        panels.push(Panel {
            title: "Lateral velocity of omnidirectional platforms".into(),
            y_desc: "v_y [m/s]".into(),
            lines: lateral,
        });
    }
    panels.push(Panel {
        title: "Angular velocity: commanded against ideal".into(),
        y_desc: "ω [rad/s]".into(),
        lines: angular,
    });
    figure("velocities", (panels, 1), t, drawn)
}

/// P against Q (Fig. 11, 12): the arm tip P = (p1, p2) against the look-ahead reference
/// Q = (z1, z2) over time, and their difference in mm, for each robot with an active arm.
/// `None` when no robot has an active arm.
pub(crate) fn p_vs_q(rec: &RunRecord, m: &Members, t: (f64, f64)) -> Figure {
    let arms = active_arms(rec, m);
    if arms.is_empty() {
        return Ok(None);
    }
    let per_robot = arms
        .iter()
        .map(|&i| {
            let info = &rec.robots[i];
            let s = &rec.series[i];
            let c = m.color(i);
            let n = &info.name;
            vec![
                Panel {
                    title: format!("{n}: p1 (P, solid) against z1 (Q, dashed)"),
                    y_desc: "x [m]".into(),
                    lines: vec![
                        Line::actual(format!("{n} p1"), c, &ts(s, |s| s.p_actual[0])),
                        Line::desired(format!("{n} z1"), NEUTRAL, &ts(s, |s| s.q_ref[0])),
                    ],
                },
                Panel {
                    title: format!("{n}: p2 (P, solid) against z2 (Q, dashed)"),
                    y_desc: "y [m]".into(),
                    lines: vec![
                        Line::actual(format!("{n} p2"), c, &ts(s, |s| s.p_actual[1])),
                        Line::desired(format!("{n} z2"), NEUTRAL, &ts(s, |s| s.q_ref[1])),
                    ],
                },
                Panel {
                    title: format!("{n}: P - Q"),
                    y_desc: "P - Q [mm]".into(),
                    lines: vec![
                        Line::actual(
                            "p1 - z1".into(),
                            c,
                            &ts(s, |s| (s.p_actual[0] - s.q_ref[0]) * MM),
                        ),
                        Line::actual(
                            "p2 - z2".into(),
                            m.second_color(i),
                            &ts(s, |s| (s.p_actual[1] - s.q_ref[1]) * MM),
                        ),
                        Line::actual(
                            "|P - Q|".into(),
                            NEUTRAL,
                            &ts(s, |s| {
                                (s.p_actual[0] - s.q_ref[0]).hypot(s.p_actual[1] - s.q_ref[1]) * MM
                            }),
                        ),
                    ],
                },
            ]
        })
        .collect();
    figure("P against Q", layout(per_robot, m), t, arms)
}

/// The object: normal force at each robot's contact, its heading, and (for a board with any
/// nonzero value) the bending ratio against the break limit 1. `None` without object samples.
/// A large team's contacts are its drawn members' and, muted, the smallest and largest normal
/// force over all contacts at each instant.
pub(crate) fn object(rec: &RunRecord, m: &Members, t: (f64, f64)) -> Figure {
    if rec.object.is_empty() {
        return Ok(None);
    }
    let drawn = m.drawn(rec, |_| true);
    let normal_of = |k: usize| -> Vec<(f64, f64)> {
        rec.object
            .iter()
            .map(|o| (o.t, o.normal.get(k).copied().unwrap_or(0.0)))
            .collect()
    };
    let mut normal: Vec<Line> = drawn
        .iter()
        .map(|&k| {
            Line::actual(
                format!("{} normal force", rec.robots[k].name),
                m.color(k),
                &normal_of(k),
            )
        })
        .collect();
    if m.large {
        let contacts = rec.robots.len();
        let envelope = |pick: fn(f64, f64) -> f64| -> Vec<(f64, f64)> {
            rec.object
                .iter()
                .map(|o| {
                    let v = o.normal[..o.normal.len().min(contacts)]
                        .iter()
                        .copied()
                        .filter(|v| v.is_finite())
                        .reduce(pick);
                    (o.t, v.unwrap_or(f64::NAN))
                })
                .collect()
        };
        normal.push(Line {
            width: 1,
            ..Line::actual(
                format!("smallest of all {contacts} contacts"),
                ENVELOPE,
                &envelope(f64::min),
            )
        });
        normal.push(Line {
            width: 1,
            ..Line::actual(
                format!("largest of all {contacts} contacts"),
                ENVELOPE,
                &envelope(f64::max),
            )
        });
    }
    let mut phi: Vec<(f64, f64)> = rec.object.iter().map(|o| (o.t, o.pose[2])).collect();
    unwrap_angles(&mut phi);
    let mut panels = vec![
        Panel {
            title: "Contact normal force per robot".into(),
            y_desc: "normal force [N]".into(),
            lines: normal,
        },
        Panel {
            title: "Object heading".into(),
            y_desc: "φ [deg]".into(),
            lines: vec![Line::actual("object φ".into(), NEUTRAL, &scaled(phi, DEG))],
        },
    ];
    if rec.object.iter().any(|o| o.bending_ratio != 0.0) {
        let pts: Vec<(f64, f64)> = rec.object.iter().map(|o| (o.t, o.bending_ratio)).collect();
        panels.push(Panel {
            title: "Board bending: largest stress over the break limit".into(),
            y_desc: "bending ratio [-]".into(),
            lines: vec![
                Line::actual("bending ratio".into(), NEUTRAL, &pts),
                Line::desired("break limit".into(), RGBColor(200, 30, 30), &level(t, 1.0)),
            ],
        });
    }
    figure("object", (panels, 1), t, drawn)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unwrap_removes_full_turn_jumps() {
        let mut p = vec![(0.0, 3.0), (1.0, -3.1), (2.0, -2.9), (3.0, 3.1)];
        unwrap_angles(&mut p);
        let tau = std::f64::consts::TAU;
        assert!((p[1].1 - (-3.1 + tau)).abs() < 1e-12);
        assert!((p[2].1 - (-2.9 + tau)).abs() < 1e-12);
        assert!((p[3].1 - 3.1).abs() < 1e-12, "{}", p[3].1);
    }

    #[test]
    fn by_column_interleaves_rows() {
        let p = |s: &str| Panel {
            title: s.into(),
            y_desc: String::new(),
            lines: vec![],
        };
        let (v, cols) = by_column(vec![vec![p("a1"), p("a2")], vec![p("b1"), p("b2")]]);
        assert_eq!(cols, 2);
        let titles: Vec<&str> = v.iter().map(|p| p.title.as_str()).collect();
        assert_eq!(titles, ["a1", "b1", "a2", "b2"]);
    }
}
