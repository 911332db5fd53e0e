//! A time-parameterised trajectory of the formation's reference frame.
//!
//! The leader samples its plan at a fixed spacing; each sample carries pose and world-frame
//! velocity, and [`Trajectory::at`] interpolates between samples with cubic Hermite polynomials,
//! so position, velocity and heading are continuous across samples (C1). This is what a `Plan`
//! datagram carries, so a follower reconstructs the leader's motion between samples exactly as
//! the leader defined it.

use crate::pose::{Pose2, wrap_angle};
use serde::{Deserialize, Serialize};

/// One sample: the formation frame's pose and its world-frame velocity.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Pose in the world (plan) frame.
    pub pose: Pose2,
    /// World-frame velocity of the frame's origin, m/s.
    pub vel: [f64; 2],
    /// Angular velocity, rad/s.
    pub omega: f64,
}

/// The state of the formation frame at an instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct State {
    /// Pose in the world frame.
    pub pose: Pose2,
    /// World-frame velocity, m/s.
    pub vel: [f64; 2],
    /// Angular velocity, rad/s.
    pub omega: f64,
    /// World-frame acceleration, m/s^2 (from the Hermite polynomial; piecewise continuous).
    pub acc: [f64; 2],
    /// Angular acceleration, rad/s^2 (likewise): a point away from the frame's origin feels it
    /// as a tangential acceleration (a clothoid's entry swings a far member round).
    pub alpha: f64,
}

/// Where a query time falls relative to the trajectory.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Coverage {
    /// Inside the sampled span.
    Inside,
    /// Before the first sample: the first sample is returned.
    Before,
    /// After the last sample: the horizon has run out; the last sample is returned.
    After,
}

/// Samples at a fixed spacing, the first at `t0_ns` (on the producer's clock).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// Time of the first sample, ns.
    pub t0_ns: u64,
    /// Spacing between samples, ns (> 0).
    pub dt_ns: u64,
    /// The samples (at least one).
    pub samples: Vec<Sample>,
}

impl Trajectory {
    /// Time of the last sample, ns.
    pub fn t_end_ns(&self) -> u64 {
        self.t0_ns + self.dt_ns * (self.samples.len().saturating_sub(1) as u64)
    }

    /// The state at `t_ns`, with where `t_ns` falls. Outside the span it holds the end sample
    /// (velocity included: the caller decides what to do when the horizon has run out).
    /// Returns `None` only for an empty trajectory or a zero spacing.
    pub fn at(&self, t_ns: u64) -> Option<(State, Coverage)> {
        let first = self.samples.first()?;
        if self.dt_ns == 0 {
            return None;
        }
        let hold = |s: &Sample| State {
            pose: s.pose,
            vel: s.vel,
            omega: s.omega,
            acc: [0.0; 2],
            alpha: 0.0,
        };
        if t_ns < self.t0_ns {
            return Some((hold(first), Coverage::Before));
        }
        let rel = t_ns - self.t0_ns;
        let i = (rel / self.dt_ns) as usize;
        if i + 1 >= self.samples.len() {
            let last = self.samples.last()?;
            let cov = if t_ns == self.t_end_ns() {
                Coverage::Inside
            } else {
                Coverage::After
            };
            return Some((hold(last), cov));
        }
        let h = self.dt_ns as f64 * 1e-9;
        let u = (rel - i as u64 * self.dt_ns) as f64 / self.dt_ns as f64;
        Some((
            hermite(&self.samples[i], &self.samples[i + 1], h, u),
            Coverage::Inside,
        ))
    }
}

/// Cubic Hermite interpolation between `a` and `b`, `h` seconds apart, at fraction `u`.
fn hermite(a: &Sample, b: &Sample, h: f64, u: f64) -> State {
    let (u2, u3) = (u * u, u * u * u);
    let (h00, h10, h01, h11) = (
        2.0 * u3 - 3.0 * u2 + 1.0,
        u3 - 2.0 * u2 + u,
        -2.0 * u3 + 3.0 * u2,
        u3 - u2,
    );
    // Derivatives with respect to u; divide by h for time derivatives.
    let (d00, d10, d01, d11) = (
        6.0 * u2 - 6.0 * u,
        3.0 * u2 - 4.0 * u + 1.0,
        -6.0 * u2 + 6.0 * u,
        3.0 * u2 - 2.0 * u,
    );
    let (s00, s10, s01, s11) = (
        12.0 * u - 6.0,
        6.0 * u - 4.0,
        -12.0 * u + 6.0,
        6.0 * u - 2.0,
    );
    let th_b = a.pose.theta + wrap_angle(b.pose.theta - a.pose.theta);
    let p = |pa: f64, va: f64, pb: f64, vb: f64| {
        (
            h00 * pa + h10 * h * va + h01 * pb + h11 * h * vb,
            (d00 * pa + d10 * h * va + d01 * pb + d11 * h * vb) / h,
            (s00 * pa + s10 * h * va + s01 * pb + s11 * h * vb) / (h * h),
        )
    };
    let (x, vx, ax) = p(a.pose.x, a.vel[0], b.pose.x, b.vel[0]);
    let (y, vy, ay) = p(a.pose.y, a.vel[1], b.pose.y, b.vel[1]);
    let (th, om, alpha) = p(a.pose.theta, a.omega, th_b, b.omega);
    State {
        pose: Pose2::new(x, y, wrap_angle(th)),
        vel: [vx, vy],
        omega: om,
        acc: [ax, ay],
        alpha,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn circle(r: f64, w: f64, dt: f64, n: usize) -> Trajectory {
        let samples = (0..n)
            .map(|k| {
                let t = k as f64 * dt;
                let th = w * t;
                Sample {
                    pose: Pose2::new(r * th.sin(), r * (1.0 - th.cos()), wrap_angle(th)),
                    vel: [r * w * th.cos(), r * w * th.sin()],
                    omega: w,
                }
            })
            .collect();
        Trajectory {
            t0_ns: 1_000_000_000,
            dt_ns: (dt * 1e9) as u64,
            samples,
        }
    }

    #[test]
    fn interpolates_a_circle_between_samples_to_sub_millimetre() {
        let (r, w, dt) = (2.0, 0.4, 0.1);
        let tr = circle(r, w, dt, 30);
        for k in 0..280 {
            let t = k as f64 * 0.01 + 0.0037;
            let (s, cov) = tr.at(1_000_000_000 + (t * 1e9) as u64).unwrap();
            assert_eq!(cov, Coverage::Inside);
            let th = w * t;
            assert!((s.pose.x - r * th.sin()).abs() < 1e-5, "x at {t}");
            assert!((s.pose.y - r * (1.0 - th.cos())).abs() < 1e-5, "y at {t}");
            assert!(wrap_angle(s.pose.theta - th).abs() < 1e-6, "theta at {t}");
            assert!((s.vel[0] - r * w * th.cos()).abs() < 1e-3);
            let a = (s.acc[0].powi(2) + s.acc[1].powi(2)).sqrt();
            assert!((a - r * w * w).abs() < 0.02, "centripetal {a}");
        }
    }

    #[test]
    fn the_angular_acceleration_of_a_turn_that_tightens_is_interpolated() {
        // theta = c t^3 / 3: omega = c t^2, alpha = 2 c t, sampled every 0.2 s.
        let c = 0.05;
        let samples = (0..20)
            .map(|k| {
                let t = k as f64 * 0.2;
                Sample {
                    pose: Pose2::new(0.0, 0.0, c * t * t * t / 3.0),
                    vel: [0.0; 2],
                    omega: c * t * t,
                }
            })
            .collect();
        let tr = Trajectory {
            t0_ns: 0,
            dt_ns: 200_000_000,
            samples,
        };
        for k in 1..300 {
            let t = k as f64 * 0.0123;
            let (s, _) = tr.at((t * 1e9) as u64).unwrap();
            assert!(
                (s.alpha - 2.0 * c * t).abs() < 0.01,
                "alpha at {t}: {}",
                s.alpha
            );
        }
    }

    #[test]
    fn reports_when_the_horizon_has_run_out() {
        let tr = circle(1.0, 0.1, 0.1, 5);
        assert_eq!(tr.at(0).unwrap().1, Coverage::Before);
        assert_eq!(tr.at(tr.t_end_ns()).unwrap().1, Coverage::Inside);
        let (s, cov) = tr.at(tr.t_end_ns() + 1).unwrap();
        assert_eq!(cov, Coverage::After);
        assert_eq!(s.pose, tr.samples[4].pose);
        let empty = Trajectory {
            t0_ns: 0,
            dt_ns: 1,
            samples: vec![],
        };
        assert!(empty.at(0).is_none());
    }

    #[test]
    fn heading_interpolation_crosses_pi_the_short_way() {
        let s = |th: f64| Sample {
            pose: Pose2::new(0.0, 0.0, th),
            vel: [0.0; 2],
            omega: 0.0,
        };
        let tr = Trajectory {
            t0_ns: 0,
            dt_ns: 100,
            samples: vec![s(3.1), s(-3.1)],
        };
        let (mid, _) = tr.at(50).unwrap();
        assert!(
            mid.pose.theta.abs() > 3.1,
            "went the long way: {}",
            mid.pose.theta
        );
    }
}
