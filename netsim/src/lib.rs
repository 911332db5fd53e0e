//! palanquin-netsim: a seeded, IO-free model of an impaired datagram link, with the exact
//! parameter semantics of Linux netem, and the `netsim` UDP proxy daemon built on it.
//!
//! What it guarantees:
//! - **Pure core.** [`model::DirectionModel`] and [`pipe::Pipe`] take time as an argument
//!   (`submit(now_ns, ..)`, `poll(now_ns)`) and never read a clock, sleep or open a socket,
//!   so `palanquin sim` and the proxy run the same model.
//! - **Seeded.** Every random draw comes from a ChaCha8 stream derived from one seed and the
//!   names of the link/rule, the direction and the impairment ([`seed`]): the same seed and
//!   inputs give bit-identical decisions and the same decision-log hash.
//! - **netem semantics**, documented per module: delay with jitter (uniform, normal, pareto,
//!   paretonormal, custom tables), loss (random/correlated, Gilbert-Elliott, 4-state),
//!   duplication, corruption, reordering with gap, rate with overheads, queue limit; plus a
//!   timeline of partitions, rule changes and loss ramps.
//! - **Correlation that keeps the marginal**: jitter correlation acts on a latent normal
//!   (Gaussian copula, [`dist`]) and correlated events on a two-state chain ([`chance`]).
//! - **Clear errors**: configuration errors name the key path ([`config::ConfigError`]).
//!
//! The [`proxy`] module is the daemon's IO shell (sockets, timer thread, HTTP control API).

pub mod chance;
pub mod config;
pub mod dist;
pub mod loss;
pub mod model;
pub mod network;
pub mod pipe;
pub mod proxy;
pub mod seed;
pub mod stats;

pub use config::{ConfigError, DirectionConfig, Impairment, NetworkConfig};
pub use model::{Decision, DirectionModel, DropReason, Outcome};
pub use network::{LinkDir, Network, Route};
pub use pipe::{Delivery, Pipe};
