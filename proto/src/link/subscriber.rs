//! Authenticating subscribers: receive datagrams, run them through an [`Inbox`] (verifier +
//! latest-value store) with the clock's receive time, report what happened.

use crate::clock::Clock;
use crate::message::Kind;
use crate::receive::{Accepted, Inbox, Latest, SenderStats, Verifier};
use crate::reject::{Reject, RejectCounts};
use std::net::SocketAddr;

/// What one received datagram turned out to be.
#[derive(Clone, Copy, Debug, PartialEq)]
#[allow(clippy::large_enum_variant)] // returned by value once per datagram; no heap on receive
pub enum Event {
    /// Authenticated and accepted.
    Accepted {
        /// Source address.
        from: SocketAddr,
        /// The datagram.
        accepted: Accepted,
    },
    /// Refused (and counted).
    Rejected {
        /// Source address.
        from: SocketAddr,
        /// Why.
        reject: Reject,
    },
}

/// One byte more than the largest datagram, so an oversize one is seen as oversize rather
/// than silently truncated to a plausible length.
const RECV_BUF: usize = crate::MAX_DATAGRAM + 1;

fn process(inbox: &mut Inbox, now_ns: u64, bytes: &[u8], from: SocketAddr) -> Event {
    match inbox.handle(now_ns, bytes) {
        Ok(accepted) => Event::Accepted { from, accepted },
        Err(reject) => Event::Rejected { from, reject },
    }
}

macro_rules! accessors {
    () => {
        /// Newest `kind` from `sender`.
        pub fn latest(&self, sender: u16, kind: Kind) -> Option<&Latest> {
            self.inbox.latest.get(sender, kind)
        }

        /// Counters of `sender`.
        pub fn stats(&self, sender: u16) -> Option<&SenderStats> {
            self.inbox.verifier.stats(sender)
        }

        /// Rejections not charged to a member.
        pub fn unattributed(&self) -> &RejectCounts {
            self.inbox.verifier.unattributed()
        }

        /// The inbox (verifier and store).
        pub fn inbox(&self) -> &Inbox {
            &self.inbox
        }

        /// The inbox, mutably (roster and epoch changes).
        pub fn inbox_mut(&mut self) -> &mut Inbox {
            &mut self.inbox
        }

        /// Current time of the subscriber's clock.
        pub fn now_ns(&self) -> u64 {
            self.clock.now_ns()
        }
    };
}

/// Blocking subscriber on a std socket (set a read timeout with
/// [`SocketBuilder::read_timeout`](crate::link::SocketBuilder::read_timeout) to poll).
pub struct Subscriber<C: Clock> {
    socket: std::net::UdpSocket,
    inbox: Inbox,
    clock: C,
    buf: [u8; RECV_BUF],
}

impl<C: Clock> Subscriber<C> {
    /// A subscriber reading `socket`, verifying with `verifier`, timing with `clock`.
    pub fn new(socket: std::net::UdpSocket, verifier: Verifier, clock: C) -> Self {
        Self {
            socket,
            inbox: Inbox::new(verifier),
            clock,
            buf: [0; RECV_BUF],
        }
    }

    /// Receives and handles one datagram; `Ok(None)` if the read timed out.
    pub fn recv(&mut self) -> std::io::Result<Option<Event>> {
        match self.socket.recv_from(&mut self.buf) {
            Ok((n, from)) => {
                let now = self.clock.now_ns();
                Ok(Some(process(&mut self.inbox, now, &self.buf[..n], from)))
            }
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                Ok(None)
            }
            Err(e) => Err(e),
        }
    }

    /// The socket's local address.
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    accessors!();
}

/// Subscriber on a tokio socket.
pub struct AsyncSubscriber<C: Clock> {
    socket: tokio::net::UdpSocket,
    inbox: Inbox,
    clock: C,
    buf: [u8; RECV_BUF],
}

impl<C: Clock> AsyncSubscriber<C> {
    /// A subscriber reading `socket`, verifying with `verifier`, timing with `clock`.
    pub fn new(socket: tokio::net::UdpSocket, verifier: Verifier, clock: C) -> Self {
        Self {
            socket,
            inbox: Inbox::new(verifier),
            clock,
            buf: [0; RECV_BUF],
        }
    }

    /// Receives and handles one datagram.
    pub async fn recv(&mut self) -> std::io::Result<Event> {
        let (n, from) = self.socket.recv_from(&mut self.buf).await?;
        let now = self.clock.now_ns();
        Ok(process(&mut self.inbox, now, &self.buf[..n], from))
    }

    /// The socket's local address.
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    accessors!();
}
