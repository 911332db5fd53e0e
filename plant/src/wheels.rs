//! Wheel kinematics of the two drives, nominal and true.
//!
//! A drive's velocity loop closes on its wheel encoders: it turns each wheel at the speed
//! that the *nominal* geometry says yields the commanded body twist (inverse kinematics with
//! the nominal radius `r` and base `b`). The platform then moves by the *true* geometry: wheel
//! `i` rolls with radius `r (1 + e_i)` and slips by a random factor `1 + slip_std n_i`
//! (`n_i` standard normal, drawn per wheel and substep), and the body twist follows from the
//! true forward kinematics with base `b (1 + e_b)`. The encoders count the wheels' rotation,
//! so odometry over the nominal geometry reports the commanded motion while the truth drifts
//! ([`crate::odometry`]).
//!
//! Diff drive: wheel ground speeds `v -/+ omega b / 2` (left, right); forward kinematics
//! `v = (g_l + g_r) / 2`, `omega = (g_r - g_l) / b`. Omni: three omni-wheels at angles
//! `alpha_i = 0, 120, 240 deg` on radius `R`, rolling along `(-sin alpha_i, cos alpha_i)`,
//! ground speed `-sin(alpha_i) vx + cos(alpha_i) vy + R omega`; forward kinematics
//! `vx = -2/3 sum sin(alpha_i) g_i`, `vy = 2/3 sum cos(alpha_i) g_i`, `omega = sum g_i / (3 R)`.
//!
//! The true twist is evaluated as the nominal twist (exactly what the nominal inverse and the
//! true forward kinematics give with equal radii: the translation unchanged, the yaw rate
//! scaled by `b / b_true`) plus the true forward kinematics of the wheels' ground-speed
//! *errors* `g_i ((1 + e_i) s_i - 1)`. With every error zero the correction is skipped, so the
//! platform executes the command bit for bit.

use rand::Rng;
use rand_distr::StandardNormal;

use crate::config::{DriveConfig, PlatformConfig};

pub(crate) const OMNI_SIN: [f64; 3] = [0.0, 0.866_025_403_784_438_6, -0.866_025_403_784_438_6];
pub(crate) const OMNI_COS: [f64; 3] = [1.0, -0.5, -0.5];

/// Nominal and true wheel geometry of one platform.
#[derive(Clone, Debug)]
pub(crate) struct Wheels {
    pub(crate) omni: bool,
    /// Wheels in use (2 or 3).
    pub(crate) count: usize,
    /// Nominal wheel radius (m).
    pub(crate) r_nom: f64,
    /// Nominal wheelbase (diff drive) or base radius (omni) (m).
    pub(crate) b_nom: f64,
    /// True base (m).
    b_true: f64,
    /// `b_nom / b_true`, exactly 1 without a base error.
    base_ratio: f64,
    /// True radius over nominal radius per wheel, `1 + e_i`.
    radius_ratio: [f64; 3],
    slip_std: f64,
    /// No radius error and no slip: the wheels roll exactly as commanded.
    rolls_true: bool,
}

impl Wheels {
    pub(crate) fn new(cfg: &PlatformConfig) -> Self {
        let (omni, r_nom, b_nom) = match cfg.drive {
            DriveConfig::DiffDrive {
                wheel_radius,
                wheelbase,
            } => (false, wheel_radius, wheelbase),
            DriveConfig::Omni {
                wheel_radius,
                base_radius,
            } => (true, wheel_radius, base_radius),
        };
        let e = &cfg.encoders;
        let radius_ratio =
            core::array::from_fn(|i| 1.0 + e.radius_error.get(i).copied().unwrap_or(0.0));
        let b_true = b_nom * (1.0 + e.base_error);
        Wheels {
            omni,
            count: if omni { 3 } else { 2 },
            r_nom,
            b_nom,
            b_true,
            base_ratio: 1.0 / (1.0 + e.base_error),
            radius_ratio,
            slip_std: e.slip_std,
            rolls_true: e.slip_std == 0.0 && radius_ratio.iter().all(|&k| k == 1.0),
        }
    }

    /// Ground speed of each wheel's contact (m/s) for body `twist` by the nominal geometry
    /// (the speed the velocity loop turns the wheel at, times the nominal radius).
    pub(crate) fn nominal_ground_speeds(&self, twist: [f64; 3]) -> [f64; 3] {
        if self.omni {
            core::array::from_fn(|i| {
                -OMNI_SIN[i] * twist[0] + OMNI_COS[i] * twist[1] + self.b_nom * twist[2]
            })
        } else {
            let h = 0.5 * self.b_nom * twist[2];
            [twist[0] - h, twist[0] + h, 0.0]
        }
    }

    /// Body twist from wheel ground speeds (or displacements) over a base `b`.
    pub(crate) fn body_twist(&self, g: [f64; 3], b: f64) -> [f64; 3] {
        if self.omni {
            let s = 2.0 / 3.0;
            [
                -s * (OMNI_SIN[0] * g[0] + OMNI_SIN[1] * g[1] + OMNI_SIN[2] * g[2]),
                s * (OMNI_COS[0] * g[0] + OMNI_COS[1] * g[1] + OMNI_COS[2] * g[2]),
                (g[0] + g[1] + g[2]) / (3.0 * b),
            ]
        } else {
            [0.5 * (g[0] + g[1]), 0.0, (g[1] - g[0]) / b]
        }
    }

    /// The body twist the platform really executes when its velocity loop realises the
    /// nominal `twist` on the wheels; draws one slip sample per wheel when slip is on.
    pub(crate) fn execute<R: Rng>(&self, twist: [f64; 3], rng: &mut R) -> [f64; 3] {
        let mut t = [twist[0], twist[1], twist[2] * self.base_ratio];
        if self.rolls_true {
            return t;
        }
        let g = self.nominal_ground_speeds(twist);
        let mut err = [0.0; 3];
        for i in 0..self.count {
            let slip = if self.slip_std > 0.0 {
                1.0 + self.slip_std * rng.sample::<f64, _>(StandardNormal)
            } else {
                1.0
            };
            err[i] = g[i] * (self.radius_ratio[i] * slip - 1.0);
        }
        let d = self.body_twist(err, self.b_true);
        for k in 0..3 {
            t[k] += d[k];
        }
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::EncoderConfig;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn with_errors(mut p: PlatformConfig, radius: Vec<f64>, base: f64) -> Wheels {
        p.encoders = EncoderConfig {
            radius_error: radius,
            base_error: base,
            ..Default::default()
        };
        Wheels::new(&p)
    }

    /// The perturbation form equals the plain composition "nominal inverse kinematics, scale
    /// by the true radii, true forward kinematics".
    #[test]
    fn execute_equals_true_forward_of_nominal_inverse_kinematics() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for (p, e) in [
            (PlatformConfig::labmate(), vec![0.02, -0.01]),
            (PlatformConfig::xr4000(), vec![0.01, -0.02, 0.015]),
        ] {
            let w = with_errors(p, e.clone(), 0.03);
            let tw = [0.4, if w.omni { -0.2 } else { 0.0 }, 0.3];
            let g = w.nominal_ground_speeds(tw);
            let g_true: [f64; 3] =
                core::array::from_fn(|i| g[i] * (1.0 + e.get(i).unwrap_or(&0.0)));
            let want = w.body_twist(g_true, w.b_true);
            let got = w.execute(tw, &mut rng);
            for k in 0..3 {
                assert!((got[k] - want[k]).abs() < 1e-14, "{got:?} vs {want:?}");
            }
            // Nominal round trip.
            let back = w.body_twist(g, w.b_nom);
            for k in 0..3 {
                assert!((back[k] - tw[k]).abs() < 1e-14, "{back:?} vs {tw:?}");
            }
        }
    }

    #[test]
    fn without_errors_the_command_is_executed_bit_for_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for p in [PlatformConfig::labmate(), PlatformConfig::xr4000()] {
            let w = Wheels::new(&p);
            let tw = [0.123_456_789, -0.0, -0.987_654_321];
            assert_eq!(
                w.execute(tw, &mut rng).map(f64::to_bits),
                tw.map(f64::to_bits)
            );
        }
    }
}
