//! The authenticating subscriber: receives datagrams on a std socket, runs each through a
//! [`Verifier`] with the clock's receive time, and reports what happened.

use crate::clock::Clock;
use crate::header::{Header, MAX_DATAGRAM};
use crate::receive::{Accepted, SenderStats, Verifier};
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
        /// The authentic member it is charged to, for a reason found after the MAC and roster
        /// checks ([`RejectReason::charged_to_sender`](crate::RejectReason::charged_to_sender)).
        sender: Option<u16>,
        /// Why.
        reject: Reject,
    },
}

/// One byte more than the largest datagram, so an oversize one is seen as oversize rather
/// than silently truncated to a plausible length.
pub(crate) const RECV_BUF: usize = MAX_DATAGRAM + 1;

/// What `datagram` from `from`, received at `now_ns`, is to `verifier`: the one rule both
/// receivers (this blocking one and the daemons' IO runtime) apply.
pub(crate) fn verify_datagram(
    verifier: &mut Verifier,
    now_ns: u64,
    from: SocketAddr,
    datagram: &[u8],
) -> Event {
    match verifier.verify(now_ns, datagram) {
        Ok(accepted) => Event::Accepted { from, accepted },
        Err(reject) => Event::Rejected {
            from,
            sender: reject
                .reason()
                .charged_to_sender()
                .then(|| Header::parse(datagram).ok().map(|h| h.envelope.sender))
                .flatten(),
            reject,
        },
    }
}

/// A receiver's tap: called with every datagram's receive time, source and bytes before it is
/// verified, accepted or not (a recorder's view of what arrived).
pub type Tap = Box<dyn FnMut(u64, SocketAddr, &[u8]) + Send>;

/// Blocking subscriber on a std socket (set a read timeout with
/// [`SocketBuilder::read_timeout`](crate::link::SocketBuilder::read_timeout) to poll).
pub struct Subscriber<C: Clock> {
    socket: std::net::UdpSocket,
    verifier: Verifier,
    clock: C,
    buf: [u8; RECV_BUF],
    tap: Option<Tap>,
}

impl<C: Clock> Subscriber<C> {
    /// A subscriber reading `socket`, verifying with `verifier`, timing with `clock`.
    pub fn new(socket: std::net::UdpSocket, verifier: Verifier, clock: C) -> Self {
        Self {
            socket,
            verifier,
            clock,
            buf: [0; RECV_BUF],
            tap: None,
        }
    }

    /// This subscriber with `tap` seeing every datagram before it is verified.
    pub fn with_tap(mut self, tap: Option<Tap>) -> Self {
        self.tap = tap;
        self
    }

    /// Receives and verifies one datagram; `Ok(None)` if the read timed out.
    pub fn recv(&mut self) -> std::io::Result<Option<Event>> {
        match self.socket.recv_from(&mut self.buf) {
            Ok((n, from)) => {
                let now = self.clock.now_ns();
                if let Some(tap) = &mut self.tap {
                    tap(now, from, &self.buf[..n]);
                }
                Ok(Some(verify_datagram(
                    &mut self.verifier,
                    now,
                    from,
                    &self.buf[..n],
                )))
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

    /// Counters of `sender`.
    pub fn stats(&self, sender: u16) -> Option<&SenderStats> {
        self.verifier.stats(sender)
    }

    /// Rejections not charged to a member.
    pub fn unattributed(&self) -> &RejectCounts {
        self.verifier.unattributed()
    }

    /// The verifier.
    pub fn verifier(&self) -> &Verifier {
        &self.verifier
    }

    /// The verifier, mutably (roster and epoch changes).
    pub fn verifier_mut(&mut self) -> &mut Verifier {
        &mut self.verifier
    }

    /// Current time of the subscriber's clock.
    pub fn now_ns(&self) -> u64 {
        self.clock.now_ns()
    }
}
