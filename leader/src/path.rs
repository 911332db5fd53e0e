//! Smooth geometric paths through waypoints.
//!
//! A path is a sequence of pieces whose curvature varies linearly with arc length: lines
//! (`kappa = 0`), clothoids (`kappa` ramps) and arcs (`kappa` constant). Every corner of the
//! waypoint polyline is replaced by a symmetric clothoid-arc-clothoid turn, so curvature is
//! continuous (G2): a platform's angular velocity never jumps. Straight legs stay exactly
//! straight, which matches the paper's paths (a straight segment, then a turn).
//!
//! Turns are shaped by [`TurnSpec`]: the arc radius (never below `min_radius`) and the clothoid
//! length (the curvature ramp). A corner whose turn is too small for a full ramp becomes a pair
//! of shorter clothoids. A path can start with non-zero curvature (a replan in mid-turn): it
//! first ramps the curvature back to zero.

use palanquin_formation::pose::{Pose2, wrap_angle};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// How corners are rounded.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TurnSpec {
    /// Radius of the arc at the middle of each turn, m. Must respect every member's limits.
    pub radius: f64,
    /// Length of each clothoid that ramps curvature from 0 to `1 / radius`, m.
    pub clothoid_length: f64,
}

/// Why a path could not be built.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum PathError {
    /// A turn spec or start that is not usable.
    #[error("invalid turn spec: {0}")]
    BadSpec(&'static str),
    /// Fewer than one waypoint.
    #[error("a path needs at least one waypoint")]
    NoWaypoints,
    /// Two consecutive points coincide.
    #[error("waypoint {index} coincides with the point before it")]
    Duplicate {
        /// Index of the waypoint.
        index: usize,
    },
    /// A leg too short for the turns at its two ends.
    #[error(
        "leg {index} is {length:.3} m long but its turns need {needed:.3} m: move waypoint {index} \
         or reduce the turn radius / clothoid length"
    )]
    LegTooShort {
        /// Index of the waypoint at the end of the leg.
        index: usize,
        /// Leg length, m.
        length: f64,
        /// Length the turns need, m.
        needed: f64,
    },
    /// A turn of (almost) 180 degrees, which a rounded corner cannot make.
    #[error("waypoint {index} reverses the direction of travel; add an intermediate waypoint")]
    Reversal {
        /// Index of the waypoint.
        index: usize,
    },
}

/// A piece of linearly varying curvature.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Piece {
    len: f64,
    k0: f64,
    k1: f64,
}

/// A point of the path.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PathPoint {
    /// Arc length from the start, m.
    pub s: f64,
    /// Pose (heading = tangent direction).
    pub pose: Pose2,
    /// Curvature, 1/m (positive to the left).
    pub kappa: f64,
    /// Derivative of curvature with respect to arc length, 1/m^2.
    pub dkappa: f64,
}

/// A path, densely sampled at a fixed arc-length spacing.
#[derive(Clone, Debug, PartialEq)]
pub struct Path {
    points: Vec<PathPoint>,
    ds: f64,
}

/// Default sampling step along the path, m.
pub const DEFAULT_DS: f64 = 0.005;

impl Path {
    /// A path from `start` (with curvature `start_kappa`) through `waypoints` to the last one.
    /// The first leg leaves along the start heading: when the first waypoint is not straight
    /// ahead, a corner is placed far enough ahead to turn toward it.
    pub fn through(
        start: Pose2,
        start_kappa: f64,
        waypoints: &[[f64; 2]],
        turn: &TurnSpec,
    ) -> Result<Path, PathError> {
        if !(turn.radius.is_finite() && turn.radius > 0.0) {
            return Err(PathError::BadSpec("radius must be positive"));
        }
        if !(turn.clothoid_length.is_finite() && turn.clothoid_length >= 0.0) {
            return Err(PathError::BadSpec("clothoid_length must be >= 0"));
        }
        if waypoints.is_empty() {
            return Err(PathError::NoWaypoints);
        }
        let kc = 1.0 / turn.radius;
        // Sharpness of the curvature ramp (1/m^2); an instant ramp is approximated by 1 mm.
        let sigma = kc / turn.clothoid_length.max(1e-3);
        let mut pieces = Vec::new();
        let mut pose = start;
        if start_kappa != 0.0 {
            let len = start_kappa.abs() / sigma;
            let p = Piece {
                len,
                k0: start_kappa,
                k1: 0.0,
            };
            pose = integrate_piece(pose, &p, len);
            pieces.push(p);
        }
        // Corner points: optionally a virtual corner straight ahead, then the waypoints.
        let mut pts: Vec<[f64; 2]> = vec![[pose.x, pose.y]];
        let first = waypoints[0];
        let to_first = (first[1] - pose.y).atan2(first[0] - pose.x);
        let dist_first = (first[0] - pose.x).hypot(first[1] - pose.y);
        if dist_first < 1e-9 {
            return Err(PathError::Duplicate { index: 0 });
        }
        if wrap_angle(to_first - pose.theta).abs() > 1e-6 {
            let d = virtual_corner_distance(pose, first, kc, sigma);
            // The corner must stay well short of the waypoint, or the turn cannot be made.
            let ahead =
                (first[0] - pose.x) * pose.theta.cos() + (first[1] - pose.y) * pose.theta.sin();
            if !d.is_finite() || d >= 0.95 * ahead {
                return Err(PathError::LegTooShort {
                    index: 0,
                    length: dist_first,
                    needed: d,
                });
            }
            pts.push([pose.x + d * pose.theta.cos(), pose.y + d * pose.theta.sin()]);
        }
        pts.extend_from_slice(waypoints);
        // Headings of the legs; the first leg follows the start heading exactly.
        let mut headings = Vec::with_capacity(pts.len() - 1);
        for i in 1..pts.len() {
            let (dx, dy) = (pts[i][0] - pts[i - 1][0], pts[i][1] - pts[i - 1][1]);
            if dx.hypot(dy) < 1e-9 {
                return Err(PathError::Duplicate { index: i - 1 });
            }
            headings.push(if i == 1 { pose.theta } else { dy.atan2(dx) });
        }
        // Turn at each interior point.
        let mut turns = Vec::with_capacity(pts.len());
        turns.push(None);
        for i in 1..pts.len() - 1 {
            let delta = wrap_angle(headings[i] - headings[i - 1]);
            if delta.abs() > 3.0 {
                return Err(PathError::Reversal {
                    index: i.saturating_sub(1),
                });
            }
            turns.push(corner(delta, kc, sigma));
        }
        turns.push(None);
        let tangent = |t: &Option<(Vec<Piece>, f64)>| t.as_ref().map_or(0.0, |c| c.1);
        for i in 1..pts.len() {
            let length = (pts[i][0] - pts[i - 1][0]).hypot(pts[i][1] - pts[i - 1][1]);
            let needed = tangent(&turns[i - 1]) + tangent(&turns[i]);
            if length + 1e-9 < needed {
                return Err(PathError::LegTooShort {
                    index: i.saturating_sub(1),
                    length,
                    needed,
                });
            }
            pieces.push(Piece {
                len: (length - needed).max(0.0),
                k0: 0.0,
                k1: 0.0,
            });
            if let Some((corner_pieces, _)) = &turns[i] {
                pieces.extend_from_slice(corner_pieces);
            }
        }
        Ok(Path::sample(start, &pieces, DEFAULT_DS))
    }

    fn sample(start: Pose2, pieces: &[Piece], ds: f64) -> Path {
        let mut points = Vec::new();
        let mut pose = start;
        let mut s0 = 0.0;
        points.push(PathPoint {
            s: 0.0,
            pose,
            kappa: pieces.first().map_or(0.0, |p| p.k0),
            dkappa: pieces
                .first()
                .map_or(0.0, |p| (p.k1 - p.k0) / p.len.max(1e-12)),
        });
        let mut carry = 0.0; // Arc length already walked into the current sample step.
        for p in pieces.iter().filter(|p| p.len > 0.0) {
            let dk = (p.k1 - p.k0) / p.len;
            let mut u = 0.0;
            while u < p.len {
                let step = (ds - carry).min(p.len - u);
                // The rest of the piece from u: same curvature slope.
                let sub = Piece {
                    len: p.len - u,
                    k0: p.k0 + dk * u,
                    k1: p.k1,
                };
                pose = integrate_piece(pose, &sub, step);
                u += step;
                carry += step;
                if carry >= ds - 1e-12 {
                    carry = 0.0;
                    points.push(PathPoint {
                        s: s0 + u,
                        pose,
                        kappa: p.k0 + dk * u,
                        dkappa: dk,
                    });
                }
            }
            s0 += p.len;
        }
        if carry > 0.0 {
            let last = pieces.iter().rev().find(|p| p.len > 0.0);
            points.push(PathPoint {
                s: s0,
                pose,
                kappa: last.map_or(0.0, |p| p.k1),
                dkappa: 0.0,
            });
        }
        Path { points, ds }
    }

    /// Total arc length, m.
    pub fn length(&self) -> f64 {
        self.points.last().map_or(0.0, |p| p.s)
    }

    /// The dense samples (first at s = 0, last at the end).
    pub fn points(&self) -> &[PathPoint] {
        &self.points
    }

    /// The point at arc length `s` (clamped to the path), interpolated between samples.
    pub fn at(&self, s: f64) -> PathPoint {
        let s = s.clamp(0.0, self.length());
        let i = ((s / self.ds) as usize).min(self.points.len().saturating_sub(2));
        let (a, b) = (
            self.points[i],
            self.points[(i + 1).min(self.points.len() - 1)],
        );
        let span = b.s - a.s;
        let u = if span > 0.0 {
            ((s - a.s) / span).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let lerp = |x: f64, y: f64| x + (y - x) * u;
        PathPoint {
            s,
            pose: Pose2::new(
                lerp(a.pose.x, b.pose.x),
                lerp(a.pose.y, b.pose.y),
                wrap_angle(a.pose.theta + u * wrap_angle(b.pose.theta - a.pose.theta)),
            ),
            kappa: lerp(a.kappa, b.kappa),
            dkappa: b.dkappa,
        }
    }
}

/// Walks `len` along a piece starting at `pose` with the piece's `k0` (exact heading, position
/// by Simpson's rule on sub-steps of at most 5 mm).
fn integrate_piece(mut pose: Pose2, p: &Piece, len: f64) -> Pose2 {
    let dk = if p.len > 0.0 {
        (p.k1 - p.k0) / p.len
    } else {
        0.0
    };
    let n = (len / 0.005).ceil().max(1.0) as usize;
    let h = len / n as f64;
    let mut k = p.k0;
    for _ in 0..n {
        let th0 = pose.theta;
        let th = |u: f64| th0 + k * u + 0.5 * dk * u * u;
        let (tm, t1) = (th(0.5 * h), th(h));
        pose.x += h / 6.0 * (th0.cos() + 4.0 * tm.cos() + t1.cos());
        pose.y += h / 6.0 * (th0.sin() + 4.0 * tm.sin() + t1.sin());
        pose.theta = t1;
        k += dk * h;
    }
    pose.theta = wrap_angle(pose.theta);
    pose
}

/// The pieces of a symmetric turn by `delta` and its tangent length (corner to curve start).
fn corner(delta: f64, kc: f64, sigma: f64) -> Option<(Vec<Piece>, f64)> {
    if delta.abs() < 1e-9 {
        return None;
    }
    let sgn = delta.signum();
    let lc = kc / sigma;
    let pieces = if delta.abs() >= kc * lc {
        let arc = (delta.abs() - kc * lc) / kc;
        vec![
            Piece {
                len: lc,
                k0: 0.0,
                k1: sgn * kc,
            },
            Piece {
                len: arc,
                k0: sgn * kc,
                k1: sgn * kc,
            },
            Piece {
                len: lc,
                k0: sgn * kc,
                k1: 0.0,
            },
        ]
    } else {
        // Two clothoids alone: heading change sigma * l^2.
        let l = (delta.abs() / sigma).sqrt();
        let kp = sgn * sigma * l;
        vec![
            Piece {
                len: l,
                k0: 0.0,
                k1: kp,
            },
            Piece {
                len: l,
                k0: kp,
                k1: 0.0,
            },
        ]
    };
    let mut pose = Pose2::default();
    for p in &pieces {
        pose = integrate_piece(pose, p, p.len);
    }
    // Symmetric corner: start at the origin heading 0, corner at (T, 0), end at T + T e^{i delta}.
    let t = pose.y / delta.sin();
    Some((pieces, t))
}

/// How far ahead of `pose` to place a virtual corner that turns toward `target`.
fn virtual_corner_distance(pose: Pose2, target: [f64; 2], kc: f64, sigma: f64) -> f64 {
    let mut d = 0.0;
    let reach = (target[0] - pose.x).hypot(target[1] - pose.y);
    for _ in 0..50 {
        if d > reach {
            // Diverging: the waypoint is too close to the side for this turn.
            return f64::INFINITY;
        }
        let c = [pose.x + d * pose.theta.cos(), pose.y + d * pose.theta.sin()];
        let dir = (target[1] - c[1]).atan2(target[0] - c[0]);
        let t = corner(wrap_angle(dir - pose.theta), kc, sigma).map_or(0.0, |c| c.1);
        if (t - d).abs() < 1e-7 {
            break;
        }
        d = t;
    }
    // A hair of straight line so that the leg check never fails on rounding.
    d + 1e-4
}

#[cfg(test)]
mod tests {
    use super::*;

    const TURN: TurnSpec = TurnSpec {
        radius: 1.5,
        clothoid_length: 0.6,
    };

    fn check_continuity(p: &Path) {
        for w in p.points().windows(2) {
            let ds = w[1].s - w[0].s;
            assert!(ds > 0.0 && ds <= DEFAULT_DS + 1e-9, "uneven sampling {ds}");
            let moved = w[0].pose.distance(&w[1].pose);
            assert!((moved - ds).abs() < 1e-4, "position jump {moved} over {ds}");
            let dth = wrap_angle(w[1].pose.theta - w[0].pose.theta);
            assert!(
                (dth - 0.5 * (w[0].kappa + w[1].kappa) * ds).abs() < 1e-4,
                "heading jump"
            );
            assert!(
                (w[1].kappa - w[0].kappa).abs() <= ds / (TURN.radius * TURN.clothoid_length) + 1e-6,
                "curvature jump {} -> {}",
                w[0].kappa,
                w[1].kappa
            );
        }
    }

    #[test]
    fn straight_then_left_turn_is_g2_and_ends_at_the_goal() {
        let p = Path::through(Pose2::default(), 0.0, &[[3.0, 0.0], [3.0, 3.0]], &TURN).unwrap();
        check_continuity(&p);
        let end = p.points().last().unwrap();
        assert!(
            (end.pose.x - 3.0).abs() < 1e-3 && (end.pose.y - 3.0).abs() < 1e-3,
            "{:?}",
            end.pose
        );
        assert!((end.pose.theta - std::f64::consts::FRAC_PI_2).abs() < 1e-4);
        // The first metre is exactly straight.
        assert!(p.at(1.0).pose.y.abs() < 1e-12 && p.at(1.0).kappa == 0.0);
        // The tightest curvature is the arc's.
        let kmax = p.points().iter().map(|q| q.kappa.abs()).fold(0.0, f64::max);
        assert!((kmax - 1.0 / TURN.radius).abs() < 1e-9);
    }

    #[test]
    fn a_waypoint_off_the_heading_gets_a_virtual_corner() {
        let p = Path::through(Pose2::new(0.0, 0.0, 0.0), 0.0, &[[4.0, 2.0]], &TURN).unwrap();
        check_continuity(&p);
        let end = p.points().last().unwrap();
        assert!((end.pose.x - 4.0).abs() < 1e-3 && (end.pose.y - 2.0).abs() < 1e-3);
        // Leaves along the start heading, with zero curvature (no jump in angular velocity).
        assert_eq!(p.points()[0].kappa, 0.0);
        assert!(p.at(0.02).pose.theta.abs() < 1e-3);
    }

    #[test]
    fn a_replan_in_mid_turn_starts_with_the_current_curvature() {
        let k = 0.5;
        let p = Path::through(Pose2::new(1.0, 1.0, 0.3), k, &[[5.0, 4.0]], &TURN).unwrap();
        assert!((p.points()[0].kappa - k).abs() < 1e-12);
        check_continuity(&p);
    }

    #[test]
    fn small_turns_use_a_clothoid_pair() {
        let p = Path::through(Pose2::default(), 0.0, &[[3.0, 0.0], [6.0, 0.3]], &TURN).unwrap();
        check_continuity(&p);
        let kmax = p.points().iter().map(|q| q.kappa.abs()).fold(0.0, f64::max);
        assert!(kmax < 1.0 / TURN.radius);
    }

    #[test]
    fn bad_requests_are_named() {
        let e = Path::through(Pose2::default(), 0.0, &[[0.5, 0.0], [0.5, 0.5]], &TURN).unwrap_err();
        assert!(matches!(e, PathError::LegTooShort { .. }), "{e}");
        assert!(e.to_string().contains("leg"));
        let e = Path::through(Pose2::default(), 0.0, &[[3.0, 0.0], [0.0, 0.0]], &TURN).unwrap_err();
        assert!(matches!(e, PathError::Reversal { .. }));
        assert_eq!(
            Path::through(Pose2::default(), 0.0, &[], &TURN).unwrap_err(),
            PathError::NoWaypoints
        );
        let bad = TurnSpec {
            radius: -1.0,
            clothoid_length: 0.1,
        };
        assert!(matches!(
            Path::through(Pose2::default(), 0.0, &[[1.0, 0.0]], &bad),
            Err(PathError::BadSpec(_))
        ));
    }
}
