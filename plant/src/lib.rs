//! palanquin-plant: the physical world of palanquin (Sugar & Kumar, IEEE T-RA 2002) as logic
//! without IO. A [`World`] is built from a serde-deserialisable [`WorldConfig`] and stepped with
//! `step(dt, &inputs)` (1 kHz by default); it never reads a clock, opens a socket or sleeps.
//!
//! What it simulates: velocity-controlled platforms (differential drive and omnidirectional,
//! with limits, lag and a motor watchdog), wheel-encoder odometry with seeded errors, robot B's
//! active compliant arm (ball-screw actuators in series with springs, exact planar kinematics,
//! a light palm with its own dynamics), stiff effectors (robot C's passive revolute arm, robot
//! A's fork-lift) with positive-definite in-plane compliance, the rigid box and the flexible
//! board held by palm-like line contacts and the round table top held at its rim by point
//! contacts, all with friction that carries their weight, obstacles, range sensors and the
//! failures of a carrying task. An object may start resting on [`support`]s (stands, the
//! ground) that carry what the grasps do not, until effectors' vertical axes lift it.
//!
//! Worlds are files: [`world_file`] reads a world as a person writes it (hardware by name,
//! start poses, the point of the object each robot holds) and resolves it into a checked
//! [`WorldConfig`]; [`paper`] gives the repository's files of the paper's set-ups.
//!
//! What it guarantees:
//! - the same config (seed included) and inputs give bit-identical trajectories
//!   ([`World::state_hash`]);
//! - a config is validated before use; errors name the field and the problem; a bad step
//!   request returns an error and leaves the world unchanged;
//! - each physics substep stays inside the stability limit of its integrator (see
//!   [`world`]'s docs and [`World::stability`]);
//! - sensors (odometry, arm, joints, range) are kept apart from ground truth.
//!
//! Frames (PAPER.md): world `(x, y, theta)`, theta the heading; body twists `(vx, vy, omega)`
//! with x forward, y left; the arm frame of a platform has **y along the heading and x to the
//! right**, so an arm-frame point `(xa, ya)` is at world `p + R(theta) (ya, -xa)`.
//! Units are SI throughout.
//!
//! Features: `daemon` (default) adds [`daemon`], the `plant` daemon's configuration and its
//! `run` over bound sockets (the one place in the crate with sockets and a clock: the world
//! never does IO), and the `plant` binary. Without it the crate depends on no networking.

pub mod board;
pub mod config;
mod contact;
#[cfg(feature = "daemon")]
pub mod daemon;
mod effector;
pub mod error;
pub mod failure;
pub mod math;
mod object;
pub mod obstacle;
pub mod odometry;
pub mod paper;
pub mod platform;
pub mod range;
pub mod support;
pub mod telemetry;
mod wheels;
pub mod world;
pub mod world_file;

pub use board::BoardState;
pub use config::WorldConfig;
pub use error::{ConfigError, StepError};
pub use failure::{BoardBreak, Body, DropCause, Failure, FailureEvent, StrokeEnd};
pub use odometry::Odometry;
pub use platform::{DriveCommand, DriveSchedule};
pub use range::RangeScan;
pub use world::{
    ContactTruth, EffectorTruth, GroundTruth, JointSensors, ObjectTruth, PlatformTruth, RobotInput,
    RobotOutput, Stability, StepOutput, VerticalSensors, World,
};
