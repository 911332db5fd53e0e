//! Sensor plausibility: what the controller refuses to act on.
//!
//! A reading is implausible when it is NaN or infinite, when an actuator reads more than
//! `stroke_tolerance` outside its stroke, or when a spring reads a deflection beyond its travel
//! (`max_deflection`). Limb lengths that are individually plausible but match no pose in the
//! workspace are caught later, by forward kinematics.

use crate::config::ArmControlConfig;
use crate::geometry::{ArmGeometry, LIMBS};
use core::fmt;

/// Raw sensor readings of one control cycle.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct ArmSensors {
    /// Actuator (ball-screw nut) positions (m), from the motor encoders.
    pub actuator_pos: [f64; LIMBS],
    /// Spring deflections (m): limb length minus actuator position minus spring free length.
    /// Negative is compression.
    pub spring_deflection: [f64; LIMBS],
}

/// Which reading is implausible, and why.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SensorFault {
    /// `quantity[limb]` is NaN or infinite.
    NotFinite {
        /// `"actuator_pos"` or `"spring_deflection"`.
        quantity: &'static str,
        /// The limb.
        limb: usize,
    },
    /// An actuator reads outside its stroke by more than the tolerance.
    ActuatorOutOfStroke {
        /// The limb.
        limb: usize,
        /// The reading (m).
        value: f64,
    },
    /// A spring reads a deflection beyond its travel.
    DeflectionOutOfRange {
        /// The limb.
        limb: usize,
        /// The reading (m).
        value: f64,
    },
}

impl fmt::Display for SensorFault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SensorFault::NotFinite { quantity, limb } => {
                write!(f, "sensor: {quantity}[{limb}] is not finite")
            }
            SensorFault::ActuatorOutOfStroke { limb, value } => {
                write!(
                    f,
                    "sensor: actuator {limb} reads {value:.5} m, outside its stroke"
                )
            }
            SensorFault::DeflectionOutOfRange { limb, value } => write!(
                f,
                "sensor: spring {limb} reads a deflection of {value:.5} m, beyond its travel"
            ),
        }
    }
}

impl core::error::Error for SensorFault {}

/// Checks one cycle's readings; the first implausible one is reported.
pub fn check_sensors(
    geometry: &ArmGeometry,
    config: &ArmControlConfig,
    s: &ArmSensors,
) -> Result<(), SensorFault> {
    for limb in 0..LIMBS {
        let a = s.actuator_pos[limb];
        if !a.is_finite() {
            return Err(SensorFault::NotFinite {
                quantity: "actuator_pos",
                limb,
            });
        }
        let d = s.spring_deflection[limb];
        if !d.is_finite() {
            return Err(SensorFault::NotFinite {
                quantity: "spring_deflection",
                limb,
            });
        }
        let tol = config.stroke_tolerance;
        if a < geometry.stroke[0] - tol || a > geometry.stroke[1] + tol {
            return Err(SensorFault::ActuatorOutOfStroke { limb, value: a });
        }
        if d.abs() > config.max_deflection {
            return Err(SensorFault::DeflectionOutOfRange { limb, value: d });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn good() -> ArmSensors {
        ArmSensors {
            actuator_pos: [0.15; 3],
            spring_deflection: [0.0, -0.01, 0.01],
        }
    }

    #[test]
    fn plausible_readings_pass_and_each_fault_is_named() {
        let g = ArmGeometry::testbed();
        let c = ArmControlConfig::default();
        check_sensors(&g, &c, &good()).unwrap();

        let mut s = good();
        s.spring_deflection[2] = f64::NAN;
        assert_eq!(
            check_sensors(&g, &c, &s),
            Err(SensorFault::NotFinite {
                quantity: "spring_deflection",
                limb: 2
            })
        );
        let mut s = good();
        s.actuator_pos[1] = g.stroke[1] + 2.0 * c.stroke_tolerance;
        assert!(matches!(
            check_sensors(&g, &c, &s),
            Err(SensorFault::ActuatorOutOfStroke { limb: 1, .. })
        ));
        let mut s = good();
        s.actuator_pos[1] = g.stroke[1] + 0.5 * c.stroke_tolerance;
        check_sensors(&g, &c, &s).unwrap();
        let mut s = good();
        s.spring_deflection[0] = -1.5 * c.max_deflection;
        assert!(matches!(
            check_sensors(&g, &c, &s),
            Err(SensorFault::DeflectionOutOfRange { limb: 0, .. })
        ));
    }
}
