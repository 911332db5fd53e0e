//! Errors of building and stepping a world. Every message names what is wrong and where.

use thiserror::Error;

/// A world description that cannot be simulated.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum ConfigError {
    /// A field is out of range or inconsistent with another one.
    #[error("invalid world config at `{path}`: {reason}")]
    Invalid {
        /// Where, as a path into the config (e.g. `robots[1].platform.max_speed`).
        path: String,
        /// What is wrong.
        reason: String,
    },
}

/// A step request the world refuses (the world's state is unchanged).
#[derive(Clone, Debug, PartialEq, Error)]
pub enum StepError {
    /// `dt` must be finite, positive and at most 0.1 s.
    #[error("invalid step dt = {0} s: must be finite, > 0 and <= 0.1 s")]
    BadDt(f64),
    /// One input per robot is required.
    #[error("expected {expected} robot inputs (one per robot), got {got}")]
    InputCount {
        /// Robots in the world.
        expected: usize,
        /// Inputs given.
        got: usize,
    },
    /// An input value is not finite.
    #[error("robot {robot} input `{field}` is not finite")]
    NotFinite {
        /// Robot index.
        robot: usize,
        /// Which field.
        field: &'static str,
    },
}
