//! palanquin-follower: the follower role's core.
//!
//! A follower listens to the leader's plan, derives its own reference from the formation frame
//! and its pose relative to the leader, and drives its platform: feed-forward from the reference
//! plus, for a differential drive carrying the compliant arm, the look-ahead correction of
//! PAPER.md eqs. 2-10 (generalised to the arm's home offset: see
//! [`palanquin_formation::drive`]).
//!
//! Plan-loss policy: the newest plan is followed while it covers the present; when packets are
//! lost the follower rides the horizon it already has; when only a stop is left of it, it stops
//! and asks the team to stop ([`Event::HorizonExhausted`]). Every stop is the team's controlled,
//! path-maintaining stop (IEC 60204-1 category 1): the reference slows along the plan with one
//! common time-scaling s(t) = 1 - t / T ([`Follower::stop_at`]), so the formation stays rigid
//! through the stop, in a turn as on a straight.
//!
//! Logic without IO: [`Follower::step`] takes the time and the measurements and returns the drive
//! command; it never reads a clock, opens a socket or sleeps.

pub mod follower;

pub use follower::{
    DEFAULT_STOP_DURATION_S, DiffReference, Event, Follower, FollowerConfig, FollowerInput,
    FollowerOutput, Mode, PlatformKind,
};
