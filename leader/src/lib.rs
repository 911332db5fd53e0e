//! palanquin-leader: the leader role's core.
//!
//! - [`approach`]: from a dispersed start to the grasp stations (or a gather's formation
//!   stations): every robot's collision-free motion in space-time, prioritised, deterministic.
//! - [`path`]: G2-continuous paths through waypoints (lines, clothoids, arcs).
//! - [`profile`]: the fastest speed profile along a path within every member's limits.
//! - [`route`]: waypoints around known obstacles (grid A*), and swept-footprint clearance.
//! - [`planner`]: the task trajectory: start, replan with continuity, adopt at handover, horizons.
//! - [`handover`]: the leader's side of a handover: requests, grants, the hand-back rule.
//! - [`roster`]: who takes part in the next task (the leader decides, between tasks).
//! - [`phases`]: the whole task's phases as a team state machine (every transition waits for
//!   every member's confirmation).
//!
//! Logic without IO: nothing here reads a clock, opens a socket or sleeps; time is passed in.
pub mod approach;
pub mod handover;
pub mod path;
pub mod phases;
pub mod planner;
pub mod profile;
pub mod roster;
pub mod route;
