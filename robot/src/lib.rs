//! palanquin-robot: one robot's brain, without IO.
//!
//! [`core::RobotCore`] is the role state machine that `palanquin sim` steps lock-step and the
//! `robotd` daemon drives from its sockets and its real-time loop: leader or follower of the
//! current leadership epoch, handover on obstacles, team stops, peer supervision, and a
//! sequence of tasks whose roster the leader changes between tasks (Join / Leave). It consumes
//! authenticated datagrams ([`palanquin_proto::Accepted`]) and produces messages to send, drive
//! commands and arm set points.
//!
//! - [`core`]: the state machine and its inputs and outputs.
//! - [`runtime`]: the one runtime around the core (what a tick reads, stale inputs, bus
//!   fan-out, the robot clock, exit at rest), for robotd, `palanquin sim` and the tests.
//! - [`detect`]: obstacles in a range scan that the plan does not clear.
//! - [`notes`]: how a core's notes read in reports (kind, text, outcome).
//! - [`record`]: a tick's inputs and outputs as a recording holds them.
//! - [`replay`]: a recorded robot through a fresh runtime, every output checked.
//! - [`recorder`] (feature `daemon`): robotd's recording thread (`--record`).
//! - [`summary`]: what robotd writes at exit (read back by `palanquin run`).
//! - [`telemetry`]: robotd's controller state on the telemetry channel.
//! - [`wire`]: conversions between the cores' f64 types and the wire's messages.
//! - [`daemon`] (feature `daemon`, on by default): the `robotd` daemon's body, `run(config,
//!   key, bound sockets, options, shutdown) -> Summary`; the only module with sockets, threads
//!   and a clock.
//! - [`config`]: the `robotd` daemon's configuration file (serde forms of the core's
//!   parameters and mission; no IO).
//!
//! Guarantees: time is passed in; the same inputs give the same outputs; no clock, socket or
//! sleep anywhere in this library but [`daemon`] (the IO shell), which is behind the `daemon`
//! feature: without it the crate depends on no IO crate at all.

pub mod ahead;
pub mod config;
pub mod core;
#[cfg(feature = "daemon")]
pub mod daemon;
pub mod detect;
pub mod notes;
pub mod record;
#[cfg(feature = "daemon")]
pub mod recorder;
pub mod replay;
pub mod runtime;
pub mod summary;
pub mod telemetry;
pub mod traffic;
pub mod wire;

pub use core::{Actions, MemberTask, Mission, Note, RobotConfig, RobotCore, Sensors};
