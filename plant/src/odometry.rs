//! Wheel encoders and dead-reckoning odometry, kept apart from ground truth.
//!
//! The true wheels turn with the platform's true motion over the *true* geometry
//! (radius `r (1 + e_i)`, base `b (1 + e_b)`), scaled per step by a random slip factor
//! `1 + slip_std n`; the encoders count that rotation (quantised to ticks if configured); the
//! odometry integrates the counted rotation with the *nominal* geometry, using the same SE(2)
//! exponential as the truth. With zero errors and no quantisation it equals the truth to
//! rounding.
//!
//! Diff drive: wheel ground speeds `v -/+ omega b / 2` (left, right). Omni: three omni-wheels
//! at angles `alpha_i = 0, 120, 240 deg` on radius `R`, rolling along `(-sin alpha_i, cos alpha_i)`,
//! ground speed `-sin(alpha_i) vx + cos(alpha_i) vy + R omega`.

use core::f64::consts::TAU;

use rand::Rng;
use rand_distr::StandardNormal;

use crate::config::{DriveConfig, PlatformConfig};
use crate::math::integrate_twist_sc;

/// What the platform's odometry reports each step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Odometry {
    /// Dead-reckoned pose `(x, y, theta)` (m, m, rad) in the world frame, from the start pose.
    pub pose: [f64; 3],
    /// Estimated body twist over the last step `(vx, vy, omega)`.
    pub velocity: [f64; 3],
    /// Cumulative encoder ticks per wheel (0 when quantisation is off). Only the first
    /// `wheels` entries are used (diff drive: left, right).
    pub ticks: [i64; 3],
    /// Measured cumulative wheel angles (rad), quantised to ticks when configured.
    pub wheel_angle: [f64; 3],
    /// Number of wheels in use (2 or 3).
    pub wheels: u8,
}

const OMNI_SIN: [f64; 3] = [0.0, 0.866_025_403_784_438_6, -0.866_025_403_784_438_6];
const OMNI_COS: [f64; 3] = [1.0, -0.5, -0.5];

#[derive(Clone, Debug)]
pub(crate) struct Encoders {
    omni: bool,
    r_nom: f64,
    b_nom: f64,
    /// Reciprocal of the true wheel radii (1/m).
    inv_r_true: [f64; 3],
    b_true: f64,
    ticks_per_rev: u32,
    slip_std: f64,
    /// True accumulated wheel rotation (rad).
    angle: [f64; 3],
    measured: [f64; 3],
    /// sin and cos of the odometry heading.
    sc: [f64; 2],
    pub(crate) out: Odometry,
}

impl Encoders {
    pub(crate) fn new(cfg: &PlatformConfig, pose: [f64; 3]) -> Self {
        let (omni, r_nom, b_nom) = match cfg.drive {
            DriveConfig::DiffDrive { wheel_radius, wheelbase } => (false, wheel_radius, wheelbase),
            DriveConfig::Omni { wheel_radius, base_radius } => (true, wheel_radius, base_radius),
        };
        let e = &cfg.encoders;
        let inv_r_true = core::array::from_fn(|i| 1.0 / (r_nom * (1.0 + e.radius_error.get(i).copied().unwrap_or(0.0))));
        Encoders {
            omni,
            r_nom,
            b_nom,
            inv_r_true,
            b_true: b_nom * (1.0 + e.base_error),
            ticks_per_rev: e.ticks_per_rev,
            slip_std: e.slip_std,
            angle: [0.0; 3],
            measured: [0.0; 3],
            sc: [pose[2].sin(), pose[2].cos()],
            out: Odometry { pose, wheels: if omni { 3 } else { 2 }, ..Odometry::default() },
        }
    }

    /// Advance by one step in which the platform executed `twist` (true body twist) over `dt`.
    pub(crate) fn update<R: Rng>(&mut self, twist: [f64; 3], dt: f64, rng: &mut R) {
        let n = self.out.wheels as usize;
        let ground: [f64; 3] = if self.omni {
            core::array::from_fn(|i| -OMNI_SIN[i] * twist[0] + OMNI_COS[i] * twist[1] + self.b_true * twist[2])
        } else {
            let h = 0.5 * self.b_true * twist[2];
            [twist[0] - h, twist[0] + h, 0.0]
        };
        let mut delta = [0.0; 3];
        for i in 0..n {
            let slip = if self.slip_std > 0.0 {
                1.0 + self.slip_std * rng.sample::<f64, _>(StandardNormal)
            } else {
                1.0
            };
            self.angle[i] += ground[i] * dt * self.inv_r_true[i] * slip;
            let m = if self.ticks_per_rev > 0 {
                let t = (self.angle[i] * self.ticks_per_rev as f64 / TAU).floor();
                self.out.ticks[i] = t as i64;
                t * TAU / self.ticks_per_rev as f64
            } else {
                self.angle[i]
            };
            delta[i] = (m - self.measured[i]) * self.r_nom;
            self.measured[i] = m;
            self.out.wheel_angle[i] = m;
        }
        let body = if self.omni {
            let s = 2.0 / 3.0;
            [
                -s * (OMNI_SIN[0] * delta[0] + OMNI_SIN[1] * delta[1] + OMNI_SIN[2] * delta[2]),
                s * (OMNI_COS[0] * delta[0] + OMNI_COS[1] * delta[1] + OMNI_COS[2] * delta[2]),
                (delta[0] + delta[1] + delta[2]) / (3.0 * self.b_nom),
            ]
        } else {
            [0.5 * (delta[0] + delta[1]), 0.0, (delta[1] - delta[0]) / self.b_nom]
        };
        let inv_dt = 1.0 / dt;
        let v = [body[0] * inv_dt, body[1] * inv_dt, body[2] * inv_dt];
        self.out.velocity = v;
        self.out.pose = integrate_twist_sc(self.out.pose, self.sc[0], self.sc[1], v, dt);
        let (s, c) = self.out.pose[2].sin_cos();
        self.sc = [s, c];
    }

    pub(crate) fn hash_into(&self, h: &mut blake3::Hasher) {
        for v in self.angle.iter().chain(self.out.pose.iter()) {
            h.update(&v.to_bits().to_le_bytes());
        }
    }
}
