//! Gains, filter constants and margins of the arm controller, with documented defaults, and the
//! validation of a configuration together with its arm geometry.
//!
//! The paper gives none of these numbers; the defaults are ours, sized for the testbed model
//! ([`ArmGeometry::testbed`]: 5 kN/m springs, 150 mm stroke, 0.15 m/s) and a 500 Hz loop.

use crate::geometry::ArmGeometry;
use crate::kinematics::FkConfig;
use core::fmt;

/// Tuning of [`ArmController`](crate::controller::ArmController).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmControlConfig {
    /// Forward-kinematics iteration and the Jacobian conditioning bound (also used for statics).
    pub fk: FkConfig,
    /// Cutoff (Hz) of the low-pass on measured limb lengths, i.e. on the measured pose.
    /// Default 150 Hz: 9 degrees of lag at the paper's 24 Hz force bandwidth.
    /// `f64::INFINITY` disables it.
    pub pose_filter_hz: f64,
    /// Cutoff (Hz) of the low-pass on measured limb forces (spring deflections).
    /// Default 100 Hz: below the 250 Hz Nyquist rate of a 500 Hz loop, 14 degrees at 24 Hz.
    pub force_filter_hz: f64,
    /// Integral gain (1/s) on the limb-force error in force mode: the limb-force trim grows by
    /// `ki * (tau_d - tau_measured) * dt`. It removes steady errors from spring-rate error,
    /// sensor offsets and actuator tracking error. Default 20 /s (a 3 Hz integral corner, well
    /// below the 24 Hz feed-forward bandwidth).
    pub ki_force: f64,
    /// The same integral gain in stiffness mode. Default 0: eq. (1) is rendered by feed-forward
    /// through the series springs; an integrator would fight the object's motion in transients.
    pub ki_stiffness: f64,
    /// Clamp (N) of each limb's integral trim (anti-windup). Default 30 N.
    pub max_trim: f64,
    /// Commands stay this far (m) inside each stroke end (soft limits). Default 2 mm.
    pub soft_limit_margin: f64,
    /// `NEAR_LIMIT` when a measured actuator is within this distance (m) of a stroke end.
    /// Default 15 mm (10 % of the stroke).
    pub near_limit_margin: f64,
    /// `AT_STROKE_END` when a measured actuator is within this distance (m) of its soft limit,
    /// or beyond it. Default 0.5 mm.
    pub at_limit_tolerance: f64,
    /// A measured actuator position more than this (m) outside the stroke is implausible.
    /// Default 5 mm (encoder offset plus end-stop compliance).
    pub stroke_tolerance: f64,
    /// A measured spring deflection beyond +-this (m) is implausible: the spring's travel.
    /// Default 40 mm (200 N per limb with 5 kN/m springs).
    pub max_deflection: f64,
    /// Steps longer than this (s) are refused (safe hold): the loop has stalled and the
    /// filters and integrator would extrapolate stale data. Default 0.05 s (25 missed cycles).
    pub max_dt: f64,
    /// Largest accepted generalised eigenvalue of the commanded stiffness `K` against the arm's
    /// own spring stiffness `k J^T J` at `x0`. Position-sourced series springs render `K` by
    /// moving the actuators each cycle by `(k J^T J)^-1 K` times the pose error; with a free
    /// palm the discrete loop converges monotonically only while this ratio is below 1 (and is
    /// unstable beyond 2). Default 1.0.
    pub max_stiffness_ratio: f64,
}

impl Default for ArmControlConfig {
    fn default() -> Self {
        ArmControlConfig {
            fk: FkConfig::default(),
            pose_filter_hz: 150.0,
            force_filter_hz: 100.0,
            ki_force: 20.0,
            ki_stiffness: 0.0,
            max_trim: 30.0,
            soft_limit_margin: 0.002,
            near_limit_margin: 0.015,
            at_limit_tolerance: 0.0005,
            stroke_tolerance: 0.005,
            max_deflection: 0.04,
            max_dt: 0.05,
            max_stiffness_ratio: 1.0,
        }
    }
}

/// A configuration or geometry value that cannot work, named by its field.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConfigError {
    /// The field, e.g. `"config.pose_filter_hz"` or `"geometry.stroke"`.
    pub field: &'static str,
    /// What it must satisfy.
    pub requirement: &'static str,
    /// The value found (for arrays, the first offending element).
    pub value: f64,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "invalid {}: must be {} (got {})",
            self.field, self.requirement, self.value
        )
    }
}

impl core::error::Error for ConfigError {}

fn positive(field: &'static str, value: f64) -> Result<(), ConfigError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ConfigError {
            field,
            requirement: "finite and > 0",
            value,
        })
    }
}

fn non_negative(field: &'static str, value: f64) -> Result<(), ConfigError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ConfigError {
            field,
            requirement: "finite and >= 0",
            value,
        })
    }
}

fn cutoff(field: &'static str, value: f64) -> Result<(), ConfigError> {
    if value > 0.0 && !value.is_nan() {
        Ok(())
    } else {
        Err(ConfigError {
            field,
            requirement: "> 0 Hz (or infinity to disable)",
            value,
        })
    }
}

/// Checks that the geometry is physical: finite points, positive spring rate and free length,
/// a stroke with `min < max`, a positive speed limit.
pub fn validate_geometry(g: &ArmGeometry) -> Result<(), ConfigError> {
    for p in g.base.iter().chain(g.palm.iter()) {
        for v in p {
            if !v.is_finite() {
                return Err(ConfigError {
                    field: "geometry.base/palm",
                    requirement: "finite",
                    value: *v,
                });
            }
        }
    }
    for v in g.home {
        if !v.is_finite() {
            return Err(ConfigError {
                field: "geometry.home",
                requirement: "finite",
                value: v,
            });
        }
    }
    positive("geometry.spring_k", g.spring_k)?;
    positive("geometry.spring_free_length", g.spring_free_length)?;
    positive("geometry.max_speed", g.max_speed)?;
    non_negative("geometry.stroke[0]", g.stroke[0])?;
    if !(g.stroke[1].is_finite() && g.stroke[1] > g.stroke[0]) {
        return Err(ConfigError {
            field: "geometry.stroke[1]",
            requirement: "finite and > stroke[0]",
            value: g.stroke[1],
        });
    }
    Ok(())
}

impl ArmControlConfig {
    /// Checks every field, and that the margins fit inside `geometry`'s stroke.
    pub fn validate(&self, geometry: &ArmGeometry) -> Result<(), ConfigError> {
        validate_geometry(geometry)?;
        let fk = &self.fk;
        positive("config.fk.tolerance", fk.tolerance)?;
        if fk.max_iterations == 0 {
            return Err(ConfigError {
                field: "config.fk.max_iterations",
                requirement: ">= 1",
                value: 0.0,
            });
        }
        if fk.max_growth_steps == 0 {
            return Err(ConfigError {
                field: "config.fk.max_growth_steps",
                requirement: ">= 1",
                value: 0.0,
            });
        }
        positive("config.fk.length_scale", fk.length_scale)?;
        if !(fk.max_condition >= 1.0 && fk.max_condition.is_finite()) {
            return Err(ConfigError {
                field: "config.fk.max_condition",
                requirement: "finite and >= 1",
                value: fk.max_condition,
            });
        }
        positive("config.fk.max_step_translation", fk.max_step_translation)?;
        positive("config.fk.max_step_rotation", fk.max_step_rotation)?;
        positive("config.fk.max_offset", fk.max_offset)?;
        positive("config.fk.max_angle", fk.max_angle)?;
        cutoff("config.pose_filter_hz", self.pose_filter_hz)?;
        cutoff("config.force_filter_hz", self.force_filter_hz)?;
        non_negative("config.ki_force", self.ki_force)?;
        non_negative("config.ki_stiffness", self.ki_stiffness)?;
        non_negative("config.max_trim", self.max_trim)?;
        non_negative("config.soft_limit_margin", self.soft_limit_margin)?;
        non_negative("config.near_limit_margin", self.near_limit_margin)?;
        non_negative("config.at_limit_tolerance", self.at_limit_tolerance)?;
        non_negative("config.stroke_tolerance", self.stroke_tolerance)?;
        positive("config.max_deflection", self.max_deflection)?;
        positive("config.max_dt", self.max_dt)?;
        positive("config.max_stiffness_ratio", self.max_stiffness_ratio)?;
        let stroke = geometry.stroke[1] - geometry.stroke[0];
        if 2.0 * self.soft_limit_margin >= stroke {
            return Err(ConfigError {
                field: "config.soft_limit_margin",
                requirement: "less than half the stroke",
                value: self.soft_limit_margin,
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use std::string::ToString;

    #[test]
    fn defaults_are_valid_for_the_testbed() {
        ArmControlConfig::default()
            .validate(&ArmGeometry::testbed())
            .unwrap();
    }

    #[test]
    fn bad_values_are_named() {
        let g = ArmGeometry::testbed();
        let c = ArmControlConfig {
            pose_filter_hz: -1.0,
            ..ArmControlConfig::default()
        };
        let e = c.validate(&g).unwrap_err();
        assert_eq!(e.field, "config.pose_filter_hz");
        assert!(e.to_string().contains("pose_filter_hz"));

        let mut g2 = g;
        g2.stroke = [0.2, 0.1];
        let e = ArmControlConfig::default().validate(&g2).unwrap_err();
        assert_eq!(e.field, "geometry.stroke[1]");

        let c = ArmControlConfig {
            soft_limit_margin: 0.1,
            ..ArmControlConfig::default()
        };
        assert_eq!(
            c.validate(&g).unwrap_err().field,
            "config.soft_limit_margin"
        );
        let c = ArmControlConfig {
            pose_filter_hz: f64::INFINITY,
            ..ArmControlConfig::default()
        };
        c.validate(&g).unwrap();
    }
}
