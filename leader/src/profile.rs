//! Time parameterisation of a path under the whole team's limits.
//!
//! The formation frame moves along the path at speed `v(s)`; every member rides along at its
//! own offset, so the frame's speed is limited by what each member can do where it is:
//! a point at `d = (d_x, d_y)` in the frame (x forward, y left) moves at
//! `v * hypot(1 - kappa d_y, kappa d_x)` on a circle of radius `|1/kappa| * that factor`. The
//! profile is the classic forward-backward pass over the dense path: the speed at each point is
//! capped by every member's speed, centripetal and angular-rate limits, then accelerations
//! (forward) and decelerations (backward) are bounded. Velocity is continuous; acceleration is
//! piecewise constant between samples 5 mm apart.

use crate::path::Path;
use palanquin_formation::pose::Pose2;
use palanquin_formation::trajectory::{Sample, State};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Limits of one member, applied at its point in the formation frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MemberLimits {
    /// The member's tracked point in the formation frame (x forward, y left), m.
    pub point: [f64; 2],
    /// Maximum speed of that point, m/s.
    pub v_max: f64,
    /// Maximum tangential acceleration, m/s^2.
    pub a_max: f64,
    /// Maximum centripetal acceleration, m/s^2.
    pub a_lat_max: f64,
    /// Maximum angular velocity, rad/s.
    pub omega_max: f64,
}

/// Limits of the formation frame itself.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Limits {
    /// Cruise speed of the formation frame, m/s.
    pub v_max: f64,
    /// Acceleration, m/s^2.
    pub a_max: f64,
    /// Deceleration (positive), m/s^2.
    pub d_max: f64,
    /// Angular acceleration of the frame, rad/s^2.
    pub alpha_max: f64,
    /// Every member's limits.
    pub members: Vec<MemberLimits>,
}

/// Why no profile exists.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum ProfileError {
    /// A non-positive or non-finite limit.
    #[error("limit `{0}` must be positive and finite")]
    BadLimit(&'static str),
    /// An empty path.
    #[error("the path is empty")]
    EmptyPath,
}

/// A path with a speed at every point and the time at which it is reached.
#[derive(Clone, Debug, PartialEq)]
pub struct Profile {
    path: Path,
    v: Vec<f64>,
    t: Vec<f64>,
}

impl Profile {
    /// The fastest profile within `limits` that starts at speed `v_start` (clamped to what is
    /// allowed at the start) and ends at rest.
    pub fn new(path: Path, limits: &Limits, v_start: f64) -> Result<Profile, ProfileError> {
        let pos = |x: f64| x.is_finite() && x > 0.0;
        for (name, x) in [
            ("v_max", limits.v_max),
            ("a_max", limits.a_max),
            ("d_max", limits.d_max),
            ("alpha_max", limits.alpha_max),
        ] {
            if !pos(x) {
                return Err(ProfileError::BadLimit(name));
            }
        }
        for m in &limits.members {
            for (name, x) in [
                ("members.v_max", m.v_max),
                ("members.a_max", m.a_max),
                ("members.a_lat_max", m.a_lat_max),
                ("members.omega_max", m.omega_max),
            ] {
                if !pos(x) {
                    return Err(ProfileError::BadLimit(name));
                }
            }
        }
        let pts = path.points();
        if pts.len() < 2 {
            return Err(ProfileError::EmptyPath);
        }
        let n = pts.len();
        // Speed cap and acceleration cap at each point.
        let mut cap = vec![limits.v_max; n];
        let mut acc = vec![limits.a_max.min(limits.d_max); n];
        for (i, p) in pts.iter().enumerate() {
            let k = p.kappa.abs();
            // Angular acceleration: kappa a + v^2 dkappa/ds; give each term half the budget.
            if p.dkappa.abs() > 1e-12 {
                cap[i] = cap[i].min((0.5 * limits.alpha_max / p.dkappa.abs()).sqrt());
            }
            if k > 1e-12 {
                acc[i] = acc[i].min(0.5 * limits.alpha_max / k);
            }
            for m in &limits.members {
                let f = (1.0 - p.kappa * m.point[1]).hypot(p.kappa * m.point[0]);
                if f > 1e-12 {
                    cap[i] = cap[i].min(m.v_max / f);
                    acc[i] = acc[i].min(m.a_max / f);
                }
                if k > 1e-12 {
                    cap[i] = cap[i].min(m.omega_max / k);
                    if f > 1e-12 {
                        cap[i] = cap[i].min((m.a_lat_max / (k * f)).sqrt());
                    }
                }
            }
        }
        let mut v = cap.clone();
        v[0] = v_start.max(0.0).min(cap[0]);
        for i in 1..n {
            let ds = pts[i].s - pts[i - 1].s;
            let a = acc[i - 1].min(limits.a_max);
            v[i] = v[i].min((v[i - 1] * v[i - 1] + 2.0 * a * ds).sqrt());
        }
        v[n - 1] = 0.0;
        for i in (0..n - 1).rev() {
            let ds = pts[i + 1].s - pts[i].s;
            let d = acc[i].min(limits.d_max);
            v[i] = v[i].min((v[i + 1] * v[i + 1] + 2.0 * d * ds).sqrt());
        }
        let mut t = vec![0.0; n];
        for i in 1..n {
            let ds = pts[i].s - pts[i - 1].s;
            let vs = v[i] + v[i - 1];
            // vs > 0 everywhere but where both ends are at rest over a zero-length step.
            t[i] = t[i - 1] + if vs > 0.0 { 2.0 * ds / vs } else { 0.0 };
        }
        Ok(Profile { path, v, t })
    }

    /// Time from the start to rest at the end, s.
    pub fn duration(&self) -> f64 {
        self.t.last().copied().unwrap_or(0.0)
    }

    /// The path being followed.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Speed at each path point, m/s (parallel to `path().points()`).
    pub fn speeds(&self) -> &[f64] {
        &self.v
    }

    /// The state of the formation frame at `t` seconds from the profile's start. Before 0 it is
    /// the start; after the end, at rest at the end.
    pub fn state_at(&self, t: f64) -> State {
        let pts = self.path.points();
        let n = pts.len();
        let t = t.clamp(0.0, self.duration());
        let i = match self.t.binary_search_by(|x| x.total_cmp(&t)) {
            Ok(i) => i.min(n - 2),
            Err(i) => i.saturating_sub(1).min(n - 2),
        };
        let (v0, v1) = (self.v[i], self.v[i + 1]);
        let ds = pts[i + 1].s - pts[i].s;
        let a = if ds > 0.0 {
            (v1 * v1 - v0 * v0) / (2.0 * ds)
        } else {
            0.0
        };
        let tau = (t - self.t[i]).max(0.0);
        // At a segment's end the speed is its end speed exactly (the profile ends at rest,
        // not at a rounding residue of v0 + a tau).
        let speed = if t >= self.t[i + 1] {
            v1
        } else {
            (v0 + a * tau).max(0.0)
        };
        let s = (pts[i].s + v0 * tau + 0.5 * a * tau * tau).min(pts[i + 1].s);
        let p = self.path.at(s);
        let (sn, cs) = p.pose.theta.sin_cos();
        let (at, an) = (a, speed * speed * p.kappa);
        // d(kappa v)/dt = kappa' v^2 + kappa a, kappa' = dkappa/ds over a millimetre of path.
        let ds_k = 1e-3;
        let dkappa = (self.path.at(s + ds_k).kappa - self.path.at((s - ds_k).max(0.0)).kappa)
            / (s + ds_k - (s - ds_k).max(0.0));
        State {
            pose: p.pose,
            vel: [speed * cs, speed * sn],
            omega: p.kappa * speed,
            acc: [at * cs - an * sn, at * sn + an * cs],
            alpha: if speed > 0.0 {
                dkappa * speed * speed + p.kappa * a
            } else {
                0.0
            },
        }
    }

    /// `count` samples every `dt` seconds from `t_start` (profile time), as a plan carries them.
    pub fn samples(&self, t_start: f64, dt: f64, count: usize) -> Vec<Sample> {
        (0..count)
            .map(|k| {
                let s = self.state_at(t_start + k as f64 * dt);
                Sample {
                    pose: s.pose,
                    vel: s.vel,
                    omega: s.omega,
                }
            })
            .collect()
    }

    /// The end pose.
    pub fn end(&self) -> Pose2 {
        self.path
            .points()
            .last()
            .map(|p| p.pose)
            .unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::path::TurnSpec;

    fn limits() -> Limits {
        Limits {
            v_max: 0.4,
            a_max: 0.3,
            d_max: 0.3,
            alpha_max: 1.0,
            members: vec![
                MemberLimits {
                    point: [0.0, 0.0],
                    v_max: 0.6,
                    a_max: 0.5,
                    a_lat_max: 0.5,
                    omega_max: 1.0,
                },
                MemberLimits {
                    point: [-1.3, 0.0],
                    v_max: 0.45,
                    a_max: 0.4,
                    a_lat_max: 0.3,
                    omega_max: 0.6,
                },
            ],
        }
    }

    fn profile() -> Profile {
        let path = Path::through(
            Pose2::default(),
            0.0,
            &[[3.0, 0.0], [3.0, 3.0]],
            &TurnSpec {
                radius: 1.2,
                clothoid_length: 0.5,
            },
        )
        .unwrap();
        Profile::new(path, &limits(), 0.0).unwrap()
    }

    #[test]
    fn every_member_stays_inside_its_limits() {
        let p = profile();
        let lim = limits();
        let dt = 0.002;
        let mut prev: Option<State> = None;
        let mut t = 0.0;
        while t <= p.duration() {
            let s = p.state_at(t);
            let speed = s.vel[0].hypot(s.vel[1]);
            assert!(speed <= lim.v_max + 1e-9);
            for m in &lim.members {
                let pm = palanquin_formation::member::rigid_point(&s, m.point);
                let vm = pm.vel[0].hypot(pm.vel[1]);
                assert!(
                    vm <= m.v_max * 1.001,
                    "member at {:?}: {vm} > {}",
                    m.point,
                    m.v_max
                );
                assert!(s.omega.abs() <= m.omega_max * 1.001);
            }
            if let Some(q) = prev {
                let a = (s.vel[0].hypot(s.vel[1]) - q.vel[0].hypot(q.vel[1])) / dt;
                assert!(a.abs() <= lim.a_max * 1.05, "accel {a} at {t}");
                let alpha = (s.omega - q.omega) / dt;
                assert!(alpha.abs() <= lim.alpha_max * 1.05, "alpha {alpha} at {t}");
            }
            prev = Some(s);
            t += dt;
        }
        let end = p.state_at(p.duration() + 1.0);
        assert_eq!(end.vel, [0.0, 0.0]);
        assert!((end.pose.x - 3.0).abs() < 1e-3 && (end.pose.y - 3.0).abs() < 1e-3);
    }

    #[test]
    fn the_profile_reaches_cruise_on_the_straight_and_slows_in_the_turn() {
        let p = profile();
        let straight = p.state_at(1.5).vel[0];
        assert!((straight - 0.4).abs() < 1e-6, "cruise {straight}");
        let min_turn = p
            .speeds()
            .iter()
            .zip(p.path().points())
            .filter(|(_, q)| q.kappa.abs() > 0.8)
            .map(|(v, _)| *v)
            .fold(f64::INFINITY, f64::min);
        assert!(min_turn < 0.4, "no slow-down in the turn: {min_turn}");
    }

    #[test]
    fn positions_integrate_the_velocities() {
        let p = profile();
        let (mut x, mut y) = (0.0, 0.0);
        let dt = 0.001;
        let steps = (p.duration() / dt) as usize;
        for k in 0..steps {
            let s = p.state_at((k as f64 + 0.5) * dt);
            x += s.vel[0] * dt;
            y += s.vel[1] * dt;
        }
        let e = p.state_at(steps as f64 * dt);
        assert!(
            (x - e.pose.x).abs() < 5e-3 && (y - e.pose.y).abs() < 5e-3,
            "{x},{y} vs {:?}",
            e.pose
        );
    }

    #[test]
    fn bad_limits_are_named() {
        let mut l = limits();
        l.members[1].omega_max = 0.0;
        let path = Path::through(
            Pose2::default(),
            0.0,
            &[[1.0, 0.0]],
            &TurnSpec {
                radius: 1.0,
                clothoid_length: 0.2,
            },
        )
        .unwrap();
        assert_eq!(
            Profile::new(path, &l, 0.0).unwrap_err(),
            ProfileError::BadLimit("members.omega_max")
        );
    }
}
