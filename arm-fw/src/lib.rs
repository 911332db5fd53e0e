//! palanquin-arm-fw: the control core of the actively compliant arm's firmware (Robot B of
//! Sugar & Kumar 2002): a planar 3-RPR in-parallel arm whose limbs are position-controlled
//! ball-screw actuators in series with linear springs.
//!
//! `#![no_std]`, no allocation, no clock, no IO: everything is a function of its inputs, and
//! [`ArmController::step`] takes the elapsed time `dt` as an argument. The same core runs in the
//! deterministic simulator, in the `arm-fw` daemon and could run on a microcontroller.
//!
//! Layers (Cargo features):
//! - the core (always): the controller, and the firmware's [`runtime`] ([`ArmRuntime`]: its
//!   safe behaviour when robotd or the plant falls silent, the status it reports), both with
//!   time passed in;
//! - `wire`: conversions between the core's types and the wire's messages ([`wire`]);
//! - `serde`: Serialize / Deserialize on [`ArmGeometry`] and [`ArmCounters`];
//! - `daemon` (default): the daemon's configuration and `daemon::run` over a bound socket, the
//!   thin shell the `arm-fw` binary and the in-process tests both run.
//!
//! What it guarantees:
//! - forward kinematics ([`kinematics::forward_kinematics`]) either converges to a finite pose
//!   that reproduces the limb lengths within its tolerance, or returns an [`FkError`];
//! - every step returns finite actuator commands inside the stroke, moving at most
//!   `max_speed * dt` from the previous command (except when a previous command outside the
//!   stroke is brought back inside it);
//! - bad `dt`, implausible sensors, FK failure or a singular Jacobian give the defined safe
//!   output (hold the last valid command), flagged in the report with the reason;
//! - setpoints are validated (finite, `K` symmetric positive semi-definite and renderable,
//!   forces within the springs' travel); a rejected one leaves the previous one in force;
//! - the same inputs give bit-identical outputs.
//!
//! Units are SI throughout (m, rad, N, N m, s). Frames and sign conventions are documented in
//! [`geometry`], [`statics`] and [`controller`].
//!
//! ```
//! use palanquin_arm_fw::*;
//!
//! let g = ArmGeometry::testbed();
//! let mut ctl = ArmController::new(g, ArmControlConfig::default());
//! // Experiment 1 of the paper: K = diag(350 N/m, 525 N/m, 90 N m/rad), Fy = 44 N about home.
//! let k = [[350.0, 0.0, 0.0], [0.0, 525.0, 0.0], [0.0, 0.0, 90.0]];
//! let sp = ArmSetpoint::stiffness(g.home, k, [0.0, 44.0, 0.0]);
//! // Palm at home, springs relaxed.
//! let l = g.limb_lengths(&g.home);
//! let sensors = ArmSensors {
//!     actuator_pos: l.map(|l| l - g.spring_free_length),
//!     spring_deflection: [0.0; 3],
//! };
//! let (cmd, report) = ctl.step(0.002, &sensors, &sp);
//! assert_eq!(report.fault, None);
//! assert_eq!(report.desired_wrench, Some([0.0, 44.0, 0.0]));
//! // Limbs 1 and 2 extend (at most max_speed * dt) to compress their springs and push forward.
//! assert!(cmd.actuator_pos[0] > sensors.actuator_pos[0]);
//! assert!(report.flags.contains(ArmFlags::SPEED_LIMITED));
//! ```
#![no_std]

#[cfg(feature = "std")]
extern crate std;

pub mod config;
pub mod controller;
#[cfg(feature = "daemon")]
pub mod daemon;
pub mod filter;
pub mod flags;
pub mod geometry;
/// The sender ids of the hardware links (proto's one numbering), for the daemon and its tests.
#[cfg(feature = "wire")]
pub use palanquin_proto::ids;
pub mod kinematics;
pub mod plausibility;
pub mod runtime;
pub mod setpoint;
pub mod statics;
pub mod sym3;
#[cfg(feature = "wire")]
pub mod wire;

/// The linear-algebra crate of the public API ([`jacobian`] returns a `nalgebra::Matrix3`).
pub use nalgebra;

pub use config::{ArmControlConfig, ConfigError};
pub use controller::{ArmCommand, ArmController, ArmFault, ArmReport, stiffness_law};
pub use flags::ArmFlags;
pub use geometry::{ArmGeometry, LIMBS, Pose};
pub use kinematics::{FkConfig, FkError, FkSolution, forward_kinematics, jacobian};
pub use plausibility::{ArmSensors, SensorFault};
pub use runtime::{
    ArmCounters, ArmInputs, ArmRuntime, ArmRuntimeConfig, ArmStatus, ArmTick, Received, StepDt,
};
pub use setpoint::{ArmMode, ArmSetpoint, SetpointError, hold_squeeze, validate_stiffness};
pub use statics::{StaticsError, limb_forces_from_wrench, wrench_from_limb_forces};
