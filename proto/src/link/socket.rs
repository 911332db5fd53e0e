//! `SocketBuilder`: one place for every UDP socket option palanquin uses.

use socket2::{Domain, Protocol, Socket, Type};
use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::time::Duration;

/// DSCP Expedited Forwarding (RFC 3246), the class for control traffic; Wi-Fi WMM maps it
/// to the voice access category.
pub const DSCP_EF: u8 = 46;

/// A socket option or bind that failed, naming the option and the address.
#[derive(Debug, thiserror::Error)]
#[error("{what} on UDP socket {addr}: {source}")]
pub struct LinkError {
    /// What was being done.
    pub what: &'static str,
    /// The socket's bind address.
    pub addr: SocketAddr,
    /// The OS error.
    #[source]
    pub source: std::io::Error,
}

/// Builds UDP sockets (IPv4 or IPv6, from the bind address's family).
#[derive(Clone, Debug)]
pub struct SocketBuilder {
    bind: SocketAddr,
    reuse_address: bool,
    reuse_port: bool,
    recv_buffer: Option<usize>,
    send_buffer: Option<usize>,
    dscp: Option<u8>,
    join: Vec<IpAddr>,
    multicast_ttl: Option<u32>,
    multicast_loop: Option<bool>,
    interface_v4: Ipv4Addr,
    interface_v6: u32,
    only_v6: Option<bool>,
    read_timeout: Option<Duration>,
}

impl SocketBuilder {
    /// A builder binding to `bind` (port 0 = any free port).
    pub fn new(bind: SocketAddr) -> Self {
        Self {
            bind,
            reuse_address: false,
            reuse_port: false,
            recv_buffer: None,
            send_buffer: None,
            dscp: None,
            join: Vec::new(),
            multicast_ttl: None,
            multicast_loop: None,
            interface_v4: Ipv4Addr::UNSPECIFIED,
            interface_v6: 0,
            only_v6: None,
            read_timeout: None,
        }
    }

    /// SO_REUSEADDR (several receivers of one multicast group on a host).
    pub fn reuse_address(mut self, on: bool) -> Self {
        self.reuse_address = on;
        self
    }

    /// SO_REUSEPORT.
    pub fn reuse_port(mut self, on: bool) -> Self {
        self.reuse_port = on;
        self
    }

    /// SO_RCVBUF request in bytes (Linux doubles it and caps it at `net.core.rmem_max`).
    pub fn recv_buffer(mut self, bytes: usize) -> Self {
        self.recv_buffer = Some(bytes);
        self
    }

    /// SO_SNDBUF request in bytes (capped at `net.core.wmem_max`).
    pub fn send_buffer(mut self, bytes: usize) -> Self {
        self.send_buffer = Some(bytes);
        self
    }

    /// DSCP code point (0-63) marked on outgoing datagrams via IP_TOS / IPV6_TCLASS.
    pub fn dscp(mut self, dscp: u8) -> Self {
        self.dscp = Some(dscp);
        self
    }

    /// Joins multicast `group` (on the configured interface) after binding.
    pub fn join_multicast(mut self, group: IpAddr) -> Self {
        self.join.push(group);
        self
    }

    /// Multicast TTL (IPv4) or hop limit (IPv6) of sent datagrams.
    pub fn multicast_ttl(mut self, ttl: u32) -> Self {
        self.multicast_ttl = Some(ttl);
        self
    }

    /// Whether sent multicast datagrams loop back to this host.
    pub fn multicast_loop(mut self, on: bool) -> Self {
        self.multicast_loop = Some(on);
        self
    }

    /// IPv4 interface address for multicast join and send (default: the kernel's choice).
    pub fn multicast_interface_v4(mut self, addr: Ipv4Addr) -> Self {
        self.interface_v4 = addr;
        self
    }

    /// IPv6 interface index for multicast join and send (0: the kernel's choice).
    pub fn multicast_interface_v6(mut self, index: u32) -> Self {
        self.interface_v6 = index;
        self
    }

    /// IPV6_V6ONLY for an IPv6 socket.
    pub fn only_v6(mut self, on: bool) -> Self {
        self.only_v6 = Some(on);
        self
    }

    /// Read timeout of the socket (`None` blocks): a [`Subscriber`](super::Subscriber) polls
    /// with it. (An [`IoRuntime`](super::IoRuntime) receiver makes its socket non-blocking.)
    pub fn read_timeout(mut self, timeout: Option<Duration>) -> Self {
        self.read_timeout = timeout;
        self
    }

    fn build(&self) -> Result<Socket, LinkError> {
        let addr = self.bind;
        let err = |what| move |source| LinkError { what, addr, source };
        let domain = Domain::for_address(addr);
        let s = Socket::new(domain, Type::DGRAM, Some(Protocol::UDP)).map_err(err("socket"))?;
        let v6 = addr.is_ipv6();
        if let (true, Some(on)) = (v6, self.only_v6) {
            s.set_only_v6(on).map_err(err("IPV6_V6ONLY"))?;
        }
        if self.reuse_address {
            s.set_reuse_address(true).map_err(err("SO_REUSEADDR"))?;
        }
        if self.reuse_port {
            s.set_reuse_port(true).map_err(err("SO_REUSEPORT"))?;
        }
        if let Some(n) = self.recv_buffer {
            s.set_recv_buffer_size(n).map_err(err("SO_RCVBUF"))?;
        }
        if let Some(n) = self.send_buffer {
            s.set_send_buffer_size(n).map_err(err("SO_SNDBUF"))?;
        }
        if let Some(dscp) = self.dscp {
            if dscp > 63 {
                return Err(err("DSCP (must be 0-63)")(std::io::Error::from(
                    std::io::ErrorKind::InvalidInput,
                )));
            }
            let tos = u32::from(dscp) << 2;
            if v6 {
                s.set_tclass_v6(tos).map_err(err("IPV6_TCLASS"))?;
            } else {
                s.set_tos_v4(tos).map_err(err("IP_TOS"))?;
            }
        }
        if v6 {
            if let Some(h) = self.multicast_ttl {
                s.set_multicast_hops_v6(h)
                    .map_err(err("IPV6_MULTICAST_HOPS"))?;
            }
            if let Some(on) = self.multicast_loop {
                s.set_multicast_loop_v6(on)
                    .map_err(err("IPV6_MULTICAST_LOOP"))?;
            }
            if self.interface_v6 != 0 {
                s.set_multicast_if_v6(self.interface_v6)
                    .map_err(err("IPV6_MULTICAST_IF"))?;
            }
        } else {
            if let Some(t) = self.multicast_ttl {
                s.set_multicast_ttl_v4(t).map_err(err("IP_MULTICAST_TTL"))?;
            }
            if let Some(on) = self.multicast_loop {
                s.set_multicast_loop_v4(on)
                    .map_err(err("IP_MULTICAST_LOOP"))?;
            }
            if !self.interface_v4.is_unspecified() {
                s.set_multicast_if_v4(&self.interface_v4)
                    .map_err(err("IP_MULTICAST_IF"))?;
            }
        }
        s.bind(&addr.into()).map_err(err("bind"))?;
        for group in &self.join {
            match group {
                IpAddr::V4(g) => s
                    .join_multicast_v4(g, &self.interface_v4)
                    .map_err(err("IP_ADD_MEMBERSHIP"))?,
                IpAddr::V6(g) => s
                    .join_multicast_v6(g, self.interface_v6)
                    .map_err(err("IPV6_JOIN_GROUP"))?,
            }
        }
        s.set_read_timeout(self.read_timeout)
            .map_err(err("SO_RCVTIMEO"))?;
        Ok(s)
    }

    /// A blocking std socket.
    pub fn build_std(&self) -> Result<std::net::UdpSocket, LinkError> {
        Ok(self.build()?.into())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use palanquin_rt::capability::{Capability, skip};

    #[test]
    fn sets_dscp_buffers_and_reports_failures_with_context() {
        let s: Socket = SocketBuilder::new("127.0.0.1:0".parse().unwrap())
            .dscp(DSCP_EF)
            .recv_buffer(1 << 18)
            .send_buffer(1 << 17)
            .reuse_address(true)
            .build()
            .unwrap();
        assert_eq!(s.tos_v4().unwrap(), 46 << 2);
        // Linux reports double the request (bounded by rmem_max); it is at least not tiny.
        assert!(s.recv_buffer_size().unwrap() >= 4096);
        let s6 = SocketBuilder::new("[::1]:0".parse().unwrap())
            .dscp(DSCP_EF)
            .only_v6(true)
            .build();
        if let Ok(s6) = s6 {
            assert_eq!(s6.tclass_v6().unwrap(), 46 << 2);
        }
        let bad = SocketBuilder::new("127.0.0.1:0".parse().unwrap())
            .dscp(64)
            .build_std()
            .unwrap_err();
        assert!(bad.to_string().contains("DSCP"), "{bad}");
        // Binding an address already in use names the address.
        let a = SocketBuilder::new("127.0.0.1:0".parse().unwrap())
            .build_std()
            .unwrap();
        let taken = a.local_addr().unwrap();
        let err = SocketBuilder::new(taken).build_std().unwrap_err();
        assert_eq!(err.what, "bind");
        assert!(err.to_string().contains(&taken.to_string()), "{err}");
    }

    /// Multicast on the loopback interface only: the datagrams never leave the host
    /// (IPv4: joined and sent on interface 127.0.0.1, the `lo` device; IPv6: interface-local
    /// scope ff01::, which never leaves the host, on interface index 1).
    #[test]
    fn multicast_on_loopback_delivers_to_a_joined_socket() {
        let cases: [(IpAddr, SocketBuilder, SocketBuilder); 2] = [
            (
                "239.255.77.1".parse().unwrap(),
                SocketBuilder::new("0.0.0.0:0".parse().unwrap())
                    .multicast_interface_v4(Ipv4Addr::LOCALHOST),
                SocketBuilder::new("127.0.0.1:0".parse().unwrap())
                    .multicast_interface_v4(Ipv4Addr::LOCALHOST),
            ),
            (
                "ff01::7701".parse().unwrap(),
                SocketBuilder::new("[::]:0".parse().unwrap())
                    .only_v6(true)
                    .multicast_interface_v6(1),
                SocketBuilder::new("[::1]:0".parse().unwrap()).multicast_interface_v6(1),
            ),
        ];
        let mut delivered = 0;
        for (group, rx, tx) in cases {
            let rx = rx
                .reuse_address(true)
                .join_multicast(group)
                .read_timeout(Some(Duration::from_secs(5)))
                .build_std();
            let tx = tx.multicast_ttl(1).multicast_loop(true).build_std();
            // A sandbox without multicast on `lo` cannot do this; say so instead of failing.
            let (rx, tx) = match (rx, tx) {
                (Ok(rx), Ok(tx)) => (rx, tx),
                (rx, tx) => {
                    skip(
                        Capability::Other("multicast on lo"),
                        format!("{group}: {:?} {:?}", rx.err(), tx.err()),
                    );
                    continue;
                }
            };
            let port = rx.local_addr().unwrap().port();
            if let Err(e) = tx.send_to(b"hello", SocketAddr::new(group, port)) {
                skip(
                    Capability::Other("multicast on lo"),
                    format!("{group}: send: {e}"),
                );
                continue;
            }
            let mut buf = [0u8; 16];
            let (n, _) = rx.recv_from(&mut buf).unwrap();
            assert_eq!(&buf[..n], b"hello");
            delivered += 1;
        }
        eprintln!("multicast delivered on {delivered} of 2 families");
    }
}
