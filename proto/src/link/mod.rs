//! UDP link layer on std sockets and threads: [`SocketBuilder`], the fixed-rate latest-value
//! [`Publisher`], the authenticating [`Subscriber`], and the daemons' socket side
//! ([`endpoint`]).
//!
//! ([`SocketBuilder::build_tokio`] also hands a socket to a caller's own tokio runtime.)
//! Thin shells around the IO-free cores ([`PublisherCore`], [`Verifier`](crate::Verifier));
//! socket2 is an implementation detail of the builder. Time comes from a
//! [`Clock`](crate::Clock).

pub mod endpoint;
mod publisher;
mod socket;
mod subscriber;

pub use publisher::{Publisher, PublisherCore, PublisherStats, SendPolicy, Tick};
pub use socket::{DSCP_EF, LinkError, SocketBuilder};
pub use subscriber::{Event, Subscriber};
