//! UDP link layer: [`SocketBuilder`], the fixed-rate latest-value [`Publisher`], the blocking
//! authenticating [`Subscriber`] on std sockets, and the daemons' side: the [`IoRuntime`] (one
//! tokio current-thread runtime on one IO thread per daemon, its receivers std threads beside
//! it or tasks on it: [`Receivers`]) and [`endpoint`] (bind, send, counters).
//!
//! Thin shells around the IO-free cores ([`PublisherCore`], [`Verifier`](crate::Verifier));
//! socket2 and tokio are implementation details: no tokio type is in this API. Time comes from
//! a [`Clock`](crate::Clock).

pub mod endpoint;
mod io;
mod publisher;
mod socket;
mod subscriber;

pub use io::{ERROR_BACKOFF, IoRuntime, RX_POLL, Receivers};
pub use publisher::{Publisher, PublisherCore, PublisherStats, SendPolicy, Tick};
pub use socket::{DSCP_EF, LinkError, SocketBuilder};
pub use subscriber::{Event, Subscriber, Tap};
