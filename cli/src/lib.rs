//! palanquin-cli: the `palanquin` command's library.
//!
//! - [`scenario`]: the TOML scenario format, validated with errors that name file and key.
//! - [`sim`]: `palanquin sim`, the whole team in one process, lock-step and deterministic,
//!   running the same cores as the daemons with real datagrams over a seeded bus model.
//! - [`bus`]: that bus model.
//! - [`deploy`]: a team as daemons (files, command lines, hosts, ports).
//! - [`run`]: `palanquin run`, the team as real daemons on loopback, and the same report.
//! - [`metrics`]: every metric of the report, from samples of truth and controller state.
//! - [`team`]: a scenario's team (world, member configurations, mission), shared by `sim`,
//!   `run` and `export`.
//!
//! Guarantee: the same scenario and seed give the same run record, bit for bit (wall-clock time
//! is excluded from the record).

pub mod bus;
pub mod deploy;
pub mod metrics;
pub mod run;
pub mod scenario;
pub mod sim;
pub mod team;
