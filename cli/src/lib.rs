//! palanquin-cli: the `palanquin` command's library.
//!
//! - [`scenario`]: the TOML scenario format, validated with errors that name file and key.
//! - [`sim`]: `palanquin sim`, the whole team in one process, lock-step and deterministic,
//!   running the same cores as the daemons with real datagrams over a seeded bus model.
//! - [`bus`]: that bus model.
//! - [`schedule`]: a recording's network schedule (every bus datagram's fate), for what-if runs.
//! - [`whatif`]: `palanquin replay REC --sim`, the recorded team re-run in the simulator with
//!   the recorded network and changed parameters, compared with the original.
//! - [`deploy`]: a team as daemons (files, command lines, hosts, ports).
//! - [`run`]: `palanquin run`, the team as real daemons on loopback, and the same report.
//! - [`metrics`]: every metric of the report, from samples of truth and controller state.
//! - [`compose`]: a team as containers (the container layout and its compose file).
//! - [`containers`]: the containers of `palanquin run --containers`, removed with the run.
//! - [`docker`]: the Docker CLI as the crate uses it.
//! - [`image`]: `palanquin image build`, the team's one image (`FROM scratch`).
//! - [`supervise`]: `palanquin supervise` and `palanquin health`, a host group in a container.
//! - [`watch`]: what a user watches of a run (Foxglove scene, truth, events, controller state)
//!   from the launcher's telemetry; [`live`]: those channels served live (`run --live`).
//! - [`team`]: a scenario's team (world, member configurations, mission), shared by `sim`,
//!   `run` and `export`.
//!
//! Guarantee: the same scenario and seed give the same run record, bit for bit (wall-clock time
//! is excluded from the record).

pub mod bus;
pub mod compose;
pub mod containers;
pub mod deploy;
pub mod docker;
pub mod image;
pub mod live;
pub mod metrics;
pub mod replay;
pub mod run;
pub mod scenario;
pub mod schedule;
pub mod sim;
pub mod supervise;
pub mod team;
pub mod watch;
pub mod whatif;
