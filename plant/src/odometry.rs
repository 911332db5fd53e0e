//! Wheel encoders and dead-reckoning odometry, kept apart from ground truth.
//!
//! The drive's velocity loop turns each wheel at the speed the nominal geometry asks for the
//! drive twist (the private `wheels` module); the encoders count that rotation (quantised to
//! ticks if configured), and the odometry integrates the counted rotation with the same *nominal*
//! geometry and the same SE(2) exponential as the truth. Without quantisation it therefore
//! reports the commanded (limited, lagged) motion to rounding, whatever the true radii,
//! wheelbase or slip: those move the ground truth instead ([`crate::platform`]), which is how
//! real dead reckoning drifts. With zero errors odometry equals the truth to rounding.
//!
//! Closed form, diff drive with right / left radius errors `e_r`, `e_l` and a straight
//! command: odometry shows a straight line of length `d`; the truth follows a circle of
//! curvature `(e_r - e_l) / (b (1 + (e_l + e_r) / 2))` for a length `d (1 + (e_l + e_r) / 2)`,
//! so the lateral error grows as `d^2`. A base error `e_b` alone turns the truth by
//! `1 / (1 + e_b)` of the odometry's turn.

use core::f64::consts::TAU;

use crate::config::PlatformConfig;
use crate::math::{advance_sc, integrate_twist_sc};
use crate::wheels::Wheels;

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

#[derive(Clone, Debug)]
pub(crate) struct Encoders {
    wheels: Wheels,
    inv_r_nom: f64,
    ticks_per_rev: u32,
    /// Accumulated wheel rotation (rad).
    angle: [f64; 3],
    measured: [f64; 3],
    /// sin and cos of the odometry heading.
    sc: [f64; 2],
    /// Updates of `sc` since its last exact evaluation ([`advance_sc`]).
    sc_age: u32,
    pub(crate) out: Odometry,
}

impl Encoders {
    pub(crate) fn new(cfg: &PlatformConfig, pose: [f64; 3]) -> Self {
        let wheels = Wheels::new(cfg);
        Encoders {
            inv_r_nom: 1.0 / wheels.r_nom,
            ticks_per_rev: cfg.encoders.ticks_per_rev,
            angle: [0.0; 3],
            measured: [0.0; 3],
            sc: [pose[2].sin(), pose[2].cos()],
            sc_age: 0,
            out: Odometry {
                pose,
                wheels: wheels.count as u8,
                ..Odometry::default()
            },
            wheels,
        }
    }

    /// Advance by one step in which the velocity loop realised the drive twist `twist` over
    /// `dt` (the wheels turned at its nominal inverse kinematics).
    pub(crate) fn update(&mut self, twist: [f64; 3], dt: f64) {
        let n = self.wheels.count;
        let ground = self.wheels.nominal_ground_speeds(twist);
        let r_nom = self.wheels.r_nom;
        let mut delta = [0.0; 3];
        for i in 0..n {
            self.angle[i] += ground[i] * dt * self.inv_r_nom;
            let m = if self.ticks_per_rev > 0 {
                let t = (self.angle[i] * self.ticks_per_rev as f64 / TAU).floor();
                self.out.ticks[i] = t as i64;
                t * TAU / self.ticks_per_rev as f64
            } else {
                self.angle[i]
            };
            delta[i] = (m - self.measured[i]) * r_nom;
            self.measured[i] = m;
            self.out.wheel_angle[i] = m;
        }
        let body = self.wheels.body_twist(delta, self.wheels.b_nom);
        let inv_dt = 1.0 / dt;
        let v = [body[0] * inv_dt, body[1] * inv_dt, body[2] * inv_dt];
        self.out.velocity = v;
        self.out.pose = integrate_twist_sc(self.out.pose, self.sc[0], self.sc[1], v, dt);
        // Incremental, like the platform's (see there).
        advance_sc(&mut self.sc, &mut self.sc_age, v[2] * dt, self.out.pose[2]);
    }

    pub(crate) fn hash_into(&self, h: &mut blake3::Hasher) {
        for v in self.angle.iter().chain(self.out.pose.iter()) {
            h.update(&v.to_bits().to_le_bytes());
        }
    }
}
