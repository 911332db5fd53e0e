//! UDP link layer (std and tokio): [`SocketBuilder`], the fixed-rate latest-value
//! [`Publisher`] and the authenticating [`Subscriber`] / [`AsyncSubscriber`].
//!
//! Thin shells around the IO-free cores ([`PublisherCore`], [`Inbox`](crate::Inbox)); socket2
//! is an implementation detail of the builder. Time comes from a [`Clock`](crate::Clock).

pub mod endpoint;
mod publisher;
mod socket;
mod subscriber;

pub use publisher::{Publisher, PublisherCore, PublisherStats, SendPolicy, Tick};
pub use socket::{DSCP_EF, LinkError, SocketBuilder};
pub use subscriber::{AsyncSubscriber, Event, Subscriber};
