//! One robot's approach motion: a sequence of rest-to-rest pieces.
//!
//! Each piece starts and ends at rest: a hold, a turn in place, or a straight drive with the
//! heading fixed. Turns and drives follow a trapezoidal (or triangular) profile, so speed and
//! yaw rate are continuous, accelerations are bounded by the given limits exactly and never
//! change sign more than twice per piece. Turning and driving never overlap, so the limits of
//! one are never shared with the other. Sampling is exact at the ends: after a piece, the pose
//! is its end pose bit for bit (no integration residue), so a plan ends exactly at its goal.

use palanquin_formation::drive::BodyTwist;
use palanquin_formation::pose::{Pose2, wrap_angle};

/// A rest-to-rest trapezoidal profile over a distance (m or rad).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Trapezoid {
    dist: f64,
    peak: f64,
    acc: f64,
    t_acc: f64,
    t_cruise: f64,
}

impl Trapezoid {
    /// The fastest profile over `dist >= 0` within `v_max > 0` and `a_max > 0`.
    pub(crate) fn new(dist: f64, v_max: f64, a_max: f64) -> Trapezoid {
        let dist = dist.max(0.0);
        let (peak, t_cruise) = if dist * a_max >= v_max * v_max {
            (v_max, (dist - v_max * v_max / a_max) / v_max)
        } else {
            ((dist * a_max).sqrt(), 0.0)
        };
        Trapezoid {
            dist,
            peak,
            acc: a_max,
            t_acc: peak / a_max,
            t_cruise,
        }
    }

    pub(crate) fn duration(&self) -> f64 {
        2.0 * self.t_acc + self.t_cruise
    }

    /// Distance covered and speed at `t` from the start (clamped to the profile).
    pub(crate) fn at(&self, t: f64) -> (f64, f64) {
        let total = self.duration();
        if t <= 0.0 {
            (0.0, 0.0)
        } else if t >= total {
            (self.dist, 0.0)
        } else if t < self.t_acc {
            (0.5 * self.acc * t * t, self.acc * t)
        } else if t < self.t_acc + self.t_cruise {
            (
                0.5 * self.acc * self.t_acc * self.t_acc + self.peak * (t - self.t_acc),
                self.peak,
            )
        } else {
            let tau = total - t;
            (
                (self.dist - 0.5 * self.acc * tau * tau).max(0.0),
                self.acc * tau,
            )
        }
    }
}

/// A rest-to-rest piece of motion.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Piece {
    /// At rest for `duration` seconds.
    Hold { pose: Pose2, duration: f64 },
    /// Turn in place from `pose.theta` to `to` (by the shorter way, `delta`).
    Turn {
        pose: Pose2,
        to: f64,
        delta: f64,
        profile: Trapezoid,
    },
    /// Drive straight from `from` to `to` with the heading `heading` held. `body_dir` is the
    /// unit direction of travel in the body frame (exactly `[±1, 0]` for a differential drive).
    Drive {
        from: [f64; 2],
        to: [f64; 2],
        heading: f64,
        body_dir: [f64; 2],
        profile: Trapezoid,
    },
}

impl Piece {
    pub(crate) fn duration(&self) -> f64 {
        match self {
            Piece::Hold { duration, .. } => *duration,
            Piece::Turn { profile, .. } | Piece::Drive { profile, .. } => profile.duration(),
        }
    }

    /// Path length travelled by the footprint's centre (0 for holds and turns).
    pub(crate) fn length(&self) -> f64 {
        match self {
            Piece::Drive { profile, .. } => profile.dist,
            _ => 0.0,
        }
    }

    /// Pose, body twist and distance travelled at `t` from the piece's start.
    fn at(&self, t: f64) -> (Pose2, BodyTwist, f64) {
        match self {
            Piece::Hold { pose, .. } => (*pose, BodyTwist::default(), 0.0),
            Piece::Turn {
                pose,
                to,
                delta,
                profile,
            } => {
                if t >= profile.duration() {
                    return (Pose2::new(pose.x, pose.y, *to), BodyTwist::default(), 0.0);
                }
                let (a, w) = profile.at(t);
                let sgn = delta.signum();
                (
                    Pose2::new(pose.x, pose.y, wrap_angle(pose.theta + sgn * a)),
                    BodyTwist {
                        vx: 0.0,
                        vy: 0.0,
                        omega: sgn * w,
                    },
                    0.0,
                )
            }
            Piece::Drive {
                from,
                to,
                heading,
                body_dir,
                profile,
            } => {
                if t >= profile.duration() {
                    return (
                        Pose2::new(to[0], to[1], *heading),
                        BodyTwist::default(),
                        profile.dist,
                    );
                }
                let (s, v) = profile.at(t);
                let u = if profile.dist > 0.0 {
                    s / profile.dist
                } else {
                    1.0
                };
                (
                    Pose2::new(
                        from[0] + u * (to[0] - from[0]),
                        from[1] + u * (to[1] - from[1]),
                        *heading,
                    ),
                    BodyTwist {
                        vx: v * body_dir[0],
                        vy: v * body_dir[1],
                        omega: 0.0,
                    },
                    s,
                )
            }
        }
    }
}

/// A sequence of pieces with their start times.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Motion {
    start: Pose2,
    pieces: Vec<Piece>,
    /// Start time of each piece, and the end time last.
    times: Vec<f64>,
    /// Distance travelled before each piece.
    dist: Vec<f64>,
}

impl Motion {
    pub(crate) fn new(start: Pose2, pieces: Vec<Piece>) -> Motion {
        let mut times = Vec::with_capacity(pieces.len() + 1);
        let mut dist = Vec::with_capacity(pieces.len() + 1);
        let (mut t, mut s) = (0.0, 0.0);
        for p in &pieces {
            times.push(t);
            dist.push(s);
            t += p.duration();
            s += p.length();
        }
        times.push(t);
        dist.push(s);
        Motion {
            start,
            pieces,
            times,
            dist,
        }
    }

    pub(crate) fn duration(&self) -> f64 {
        self.times.last().copied().unwrap_or(0.0)
    }

    /// The pose it starts from.
    pub(crate) fn start(&self) -> Pose2 {
        self.start
    }

    /// Start time of the last drive (the final stretch, when there is one).
    pub(crate) fn last_drive_start(&self) -> Option<f64> {
        self.pieces
            .iter()
            .rposition(|p| matches!(p, Piece::Drive { .. }))
            .map(|i| self.times[i])
    }

    pub(crate) fn pieces(&self) -> &[Piece] {
        &self.pieces
    }

    /// Start time of piece `i`.
    #[cfg(test)]
    pub(crate) fn piece_start(&self, i: usize) -> f64 {
        self.times[i]
    }

    /// Position and distance travelled so far at `t` (as [`Motion::at`]).
    pub(crate) fn position(&self, t: f64) -> ([f64; 2], f64) {
        let (p, _, s) = self.at(t);
        ([p.x, p.y], s)
    }

    /// Pose, body twist and the distance travelled so far at `t` (before 0: the start at
    /// rest; after the end: the end at rest).
    pub(crate) fn at(&self, t: f64) -> (Pose2, BodyTwist, f64) {
        if self.pieces.is_empty() || t <= 0.0 {
            return (self.start, BodyTwist::default(), 0.0);
        }
        let n = self.pieces.len();
        if t >= self.duration() {
            // Exactly the end (the last piece's own clock may lag by a rounding).
            let (pose, twist, s) = self.pieces[n - 1].at(f64::INFINITY);
            return (pose, twist, self.dist[n - 1] + s);
        }
        // The last piece that has started (pieces are few: a linear scan is cheapest).
        let mut i = 0;
        while i + 1 < self.pieces.len() && self.times[i + 1] <= t {
            i += 1;
        }
        let (pose, twist, s) = self.pieces[i].at(t - self.times[i]);
        (pose, twist, self.dist[i] + s)
    }
}

/// A turn in place from `pose.theta` to `to`, or nothing when already there.
pub(crate) fn turn(pose: Pose2, to: f64, w_max: f64, alpha_max: f64) -> Option<Piece> {
    let delta = wrap_angle(to - pose.theta);
    (delta != 0.0).then(|| Piece::Turn {
        pose,
        to,
        delta,
        profile: Trapezoid::new(delta.abs(), w_max, alpha_max),
    })
}

/// A straight drive with the heading held; `body_dir` as in [`Piece::Drive`].
pub(crate) fn drive(
    from: [f64; 2],
    to: [f64; 2],
    heading: f64,
    body_dir: [f64; 2],
    v_max: f64,
    a_max: f64,
) -> Piece {
    let len = (to[0] - from[0]).hypot(to[1] - from[1]);
    Piece::Drive {
        from,
        to,
        heading,
        body_dir,
        profile: Trapezoid::new(len, v_max, a_max),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trapezoid_reaches_cruise_or_stays_triangular_and_covers_its_distance() {
        let long = Trapezoid::new(2.0, 0.5, 0.25);
        assert!((long.duration() - (2.0 * 2.0 + 2.0)).abs() < 1e-12);
        assert_eq!(long.at(3.0), (0.5 + 0.5, 0.5));
        assert_eq!(long.at(long.duration()), (2.0, 0.0));
        let short = Trapezoid::new(0.04, 0.5, 1.0);
        assert!((short.peak - 0.2).abs() < 1e-12);
        let (s, v) = short.at(0.2);
        assert!((s - 0.02).abs() < 1e-12 && (v - 0.2).abs() < 1e-12);
        // Speed continuous and acceleration bounded everywhere.
        for p in [long, short] {
            let dt = 1e-3;
            let mut prev = p.at(0.0);
            let mut t = dt;
            while t < p.duration() + 0.01 {
                let cur = p.at(t);
                assert!((cur.1 - prev.1).abs() <= p.acc * dt * (1.0 + 1e-9) + 1e-12);
                assert!(cur.0 >= prev.0 - 1e-15 && cur.1 <= p.peak + 1e-12);
                prev = cur;
                t += dt;
            }
        }
        assert_eq!(Trapezoid::new(0.0, 1.0, 1.0).duration(), 0.0);
    }

    #[test]
    fn a_motion_ends_exactly_at_its_last_pose_and_turns_the_short_way() {
        let start = Pose2::new(1.0, 2.0, 3.0);
        let t = turn(start, -3.0, 1.0, 2.0).unwrap();
        let Piece::Turn { delta, .. } = t else {
            panic!()
        };
        assert!(delta > 0.0 && delta < 0.3, "{delta}");
        let d = drive([1.0, 2.0], [4.0, 6.0], -3.0, [-1.0, 0.0], 0.7, 0.5);
        let m = Motion::new(start, vec![t, d]);
        let (end, tw, s) = m.at(m.duration() + 5.0);
        assert_eq!(end, Pose2::new(4.0, 6.0, -3.0));
        assert_eq!(tw, BodyTwist::default());
        assert!((s - 5.0).abs() < 1e-12);
        assert_eq!(m.at(-1.0).0, start);
        // Mid-drive the twist is along the given body direction only.
        let (_, tw, _) = m.at(m.piece_start(1) + 1.0);
        assert!(tw.vx < 0.0 && tw.vy == 0.0 && tw.omega == 0.0);
        assert!(turn(start, 3.0, 1.0, 1.0).is_none());
    }
}
