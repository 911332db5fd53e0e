//! A loopback exchange on 127.0.0.1: two publishers (each on its own thread) and one
//! subscriber, with a forged and a replayed datagram injected into the stream.
//!
//! This is the crate's end-to-end check and its demo (`cargo run --release -p
//! palanquin-proto --example loopback`), and the loopback test runs it with exact counters.
//! All three run in one process, so they share the [`MonotonicClock`] and the measured
//! publish-to-receive latency is a true one-way latency.
//!
//! Injections: a tap socket receives a copy of publisher 1's stream. Once the subscriber has
//! 100 datagrams of publisher 1, the injector resends the tap's copy of the datagram 20
//! sequence numbers behind the newest one received (a replay: refused as `Replayed`), and a
//! copy with one payload bit flipped (a forgery: refused as `BadMac`).

use crate::clock::{Clock, MonotonicClock};
use crate::header::Header;
use crate::key::TeamKey;
use crate::link::{
    Event, Publisher, PublisherCore, PublisherStats, SendPolicy, SocketBuilder, Subscriber,
};
use crate::message::{Kind, Message};
use crate::receive::{Accepted, Order, SenderStats, Verifier, VerifierConfig};
use crate::reject::{RejectCounts, RejectReason};
use crate::seal::Sealer;
use std::net::{SocketAddr, UdpSocket};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Parameters of a loopback run.
#[derive(Clone, Debug)]
pub struct LoopbackConfig {
    /// Publishing rate of each publisher, Hz.
    pub rate_hz: f64,
    /// Datagrams each publisher sends before stopping.
    pub messages_per_publisher: u64,
    /// Inject one forged and one replayed datagram.
    pub inject: bool,
    /// Give up after this long.
    pub timeout: Duration,
    /// Team key.
    pub key: TeamKey,
}

impl Default for LoopbackConfig {
    fn default() -> Self {
        Self {
            rate_hz: 200.0,
            messages_per_publisher: 600,
            inject: true,
            timeout: Duration::from_secs(60),
            key: TeamKey::from_bytes(*b"palanquin loopback demo key....."),
        }
    }
}

/// What a run measured.
#[derive(Clone, Debug)]
pub struct LoopbackReport {
    /// Per publisher: id, counters.
    pub publishers: Vec<(u16, PublisherStats)>,
    /// Per sender as the subscriber counted it.
    pub senders: Vec<(u16, SenderStats)>,
    /// Rejections not charged to a member.
    pub unattributed: RejectCounts,
    /// Newest sequence number accepted per sender.
    pub latest_seq: Vec<(u16, u64)>,
    /// Whether the forged and replayed datagrams were sent.
    pub injected: bool,
    /// Sorted one-way latencies (send stamp to receive), ns.
    pub latencies_ns: Vec<u64>,
    /// Wall time of the run.
    pub elapsed: Duration,
    /// Whether every publisher's datagrams arrived before the timeout.
    pub complete: bool,
}

/// Team id used by the run.
pub const TEAM: u16 = 42;
/// Subscriber's member id.
pub const SUBSCRIBER_ID: u16 = 10;
/// Publisher ids; 1 also sends to the tap.
pub const PUBLISHER_IDS: [u16; 2] = [1, 2];

fn io(what: &'static str) -> impl FnOnce(std::io::Error) -> std::io::Error {
    move |e| std::io::Error::new(e.kind(), format!("loopback {what}: {e}"))
}

/// Records an accepted datagram's latency and, unless it is older than one already accepted,
/// its sequence number as its publisher's newest.
fn take(accepted: &Accepted, latencies: &mut Vec<u64>, newest: &mut [u64; 2]) {
    let env = accepted.header.envelope;
    latencies.push(accepted.received_ns.saturating_sub(env.sent_ns));
    if let Some(i) = PUBLISHER_IDS.iter().position(|&id| id == env.sender)
        && accepted.order != Order::Reordered
    {
        newest[i] = env.seq;
    }
}

/// Runs the exchange (see the module docs).
pub fn run(config: &LoopbackConfig) -> std::io::Result<LoopbackReport> {
    let clock = MonotonicClock::new();
    let shared_clock: Arc<dyn Clock> = Arc::new(clock);
    let local: SocketAddr = "127.0.0.1:0".parse().expect("literal address");
    let builder = SocketBuilder::new(local)
        .recv_buffer(1 << 20)
        .dscp(crate::link::DSCP_EF)
        .read_timeout(Some(Duration::from_millis(100)));
    let sub_socket = builder.build_std().map_err(std::io::Error::other)?;
    let sub_addr = sub_socket.local_addr()?;
    let tap = builder.build_std().map_err(std::io::Error::other)?;
    let tap_addr = tap.local_addr()?;
    let injector = UdpSocket::bind(local).map_err(io("bind injector"))?;

    let mut vcfg = VerifierConfig::new(TEAM, SUBSCRIBER_ID, &PUBLISHER_IDS);
    // Same-host loopback has no network delay, but a loaded 2-core machine can deschedule the
    // subscriber for a while; the age check is not under test here, so allow 10 s.
    vcfg.max_age_ns = Some(10_000_000_000);
    let verifier = Verifier::new(config.key.clone(), &vcfg).map_err(std::io::Error::other)?;
    let mut sub = Subscriber::new(sub_socket, verifier, clock);

    // Tap: records publisher 1's datagrams by sequence number.
    let taped: Arc<Mutex<Vec<Vec<u8>>>> = Arc::default();
    let tap_done = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let tap_thread = {
        let taped = taped.clone();
        let done = tap_done.clone();
        std::thread::spawn(move || {
            let mut buf = [0u8; crate::MAX_DATAGRAM + 1];
            while !done.load(std::sync::atomic::Ordering::Relaxed) {
                if let Ok((n, _)) = tap.recv_from(&mut buf) {
                    taped
                        .lock()
                        .unwrap_or_else(|p| p.into_inner())
                        .push(buf[..n].to_vec());
                }
            }
        })
    };

    let value = |id: u16| -> Message {
        let mut m = crate::sizes::largest(Kind::Status);
        if let Message::Status(s) = &mut m {
            s.plan_id = u32::from(id);
        }
        m
    };
    let core = |id: u16| {
        PublisherCore::new(
            Sealer::new(config.key.clone(), TEAM, id, 1),
            SendPolicy::RepeatLatest,
            None,
            Some(config.messages_per_publisher),
        )
    };

    let start = Instant::now();
    let publisher = |id: u16, peers: Vec<SocketAddr>| -> std::io::Result<Publisher> {
        let socket = SocketBuilder::new(local)
            .dscp(crate::link::DSCP_EF)
            .build_std()
            .map_err(std::io::Error::other)?;
        let p = Publisher::spawn_thread(
            socket,
            peers,
            config.rate_hz,
            core(id),
            shared_clock.clone(),
        )?;
        p.set(value(id));
        Ok(p)
    };
    let p1 = publisher(PUBLISHER_IDS[0], vec![sub_addr, tap_addr])?;
    let p2 = publisher(PUBLISHER_IDS[1], vec![sub_addr])?;

    let mut latencies = Vec::with_capacity(2 * config.messages_per_publisher as usize);
    // Newest sequence number accepted per publisher (a reordered datagram is older).
    let mut newest = [0u64; 2];

    let mut injected = false;
    let n = config.messages_per_publisher;
    let received =
        |sub: &Subscriber<MonotonicClock>, id: u16| sub.stats(id).map_or(0, |s| s.received);
    let mut complete = false;
    while start.elapsed() < config.timeout {
        if let Some(Event::Accepted { accepted, .. }) = sub.recv()? {
            take(&accepted, &mut latencies, &mut newest);
        }
        if config.inject && !injected && received(&sub, PUBLISHER_IDS[0]) >= 100 {
            let target = newest[0].saturating_sub(20);
            let copy = taped
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .iter()
                .find(|d| Header::parse(d).is_ok_and(|h| h.envelope.seq == target))
                .cloned();
            if let Some(replay) = copy {
                let mut forged = replay.clone();
                forged[crate::HEADER_LEN + 1] ^= 0x01;
                injector.send_to(&replay, sub_addr).map_err(io("inject"))?;
                injector.send_to(&forged, sub_addr).map_err(io("inject"))?;
                injected = true;
            }
        }
        let all_in = PUBLISHER_IDS.iter().all(|&id| received(&sub, id) >= n);
        let injections_seen = !config.inject
            || (injected
                && sub.unattributed().get(RejectReason::BadMac) >= 1
                && sub
                    .stats(PUBLISHER_IDS[0])
                    .is_some_and(|s| s.duplicated() >= 1));
        if all_in && injections_seen {
            complete = true;
            break;
        }
    }
    // Drain anything still in flight (there should be nothing).
    while let Some(ev) = sub.recv()? {
        if let Event::Accepted { accepted, .. } = ev {
            take(&accepted, &mut latencies, &mut newest);
        }
    }
    let elapsed = start.elapsed();
    let s1 = p1.stop();
    let s2 = p2.stop();
    tap_done.store(true, std::sync::atomic::Ordering::Relaxed);
    let _ = tap_thread.join();
    latencies.sort_unstable();
    Ok(LoopbackReport {
        publishers: vec![(PUBLISHER_IDS[0], s1), (PUBLISHER_IDS[1], s2)],
        senders: PUBLISHER_IDS
            .iter()
            .filter_map(|&id| sub.stats(id).map(|s| (id, *s)))
            .collect(),
        unattributed: *sub.unattributed(),
        latest_seq: PUBLISHER_IDS
            .iter()
            .zip(newest)
            .filter(|&(_, seq)| seq > 0)
            .map(|(&id, seq)| (id, seq))
            .collect(),
        injected,
        latencies_ns: latencies,
        elapsed,
        complete,
    })
}

impl LoopbackReport {
    /// Latency percentile `p` in [0, 1], ns.
    pub fn latency_percentile(&self, p: f64) -> Option<u64> {
        let n = self.latencies_ns.len();
        if n == 0 {
            return None;
        }
        let i = ((n - 1) as f64 * p.clamp(0.0, 1.0)).round() as usize;
        Some(self.latencies_ns[i])
    }

    /// The counters as a plain-text table.
    pub fn table(&self) -> String {
        use std::fmt::Write;
        let mut t = String::new();
        let _ = writeln!(t, "publishers");
        let _ = writeln!(
            t,
            "  {:>4} {:>7} {:>7} {:>7} {:>11} {:>8}",
            "id", "ticks", "sealed", "sent", "send_errors", "missed"
        );
        for (id, s) in &self.publishers {
            let _ = writeln!(
                t,
                "  {:>4} {:>7} {:>7} {:>7} {:>11} {:>8}",
                id, s.ticks, s.sealed, s.sent, s.send_errors, s.missed_ticks
            );
        }
        let _ = writeln!(t, "subscriber, per sender");
        let _ = writeln!(
            t,
            "  {:>4} {:>9} {:>6} {:>10} {:>10} {:>9} {:>8}",
            "id", "received", "lost", "duplicated", "reordered", "rejected", "newest"
        );
        for (id, s) in &self.senders {
            let newest = self
                .latest_seq
                .iter()
                .find(|(i, _)| i == id)
                .map_or(0, |&(_, q)| q);
            let _ = writeln!(
                t,
                "  {:>4} {:>9} {:>6} {:>10} {:>10} {:>9} {:>8}",
                id,
                s.received,
                s.lost,
                s.duplicated(),
                s.reordered,
                s.rejected.total(),
                newest
            );
            for (r, n) in s.rejected.iter_nonzero() {
                let _ = writeln!(t, "       rejected {r}: {n}");
            }
        }
        let _ = writeln!(t, "subscriber, not attributable to a member");
        if self.unattributed.total() == 0 {
            let _ = writeln!(t, "       none");
        }
        for (r, n) in self.unattributed.iter_nonzero() {
            let _ = writeln!(t, "       rejected {r}: {n}");
        }
        if let (Some(p50), Some(p99), Some(max)) = (
            self.latency_percentile(0.5),
            self.latency_percentile(0.99),
            self.latency_percentile(1.0),
        ) {
            let _ = writeln!(
                t,
                "one-way latency (seal to verified): p50 {:.1} us, p99 {:.1} us, max {:.1} us over {} datagrams",
                p50 as f64 / 1e3,
                p99 as f64 / 1e3,
                max as f64 / 1e3,
                self.latencies_ns.len()
            );
        }
        let _ = writeln!(
            t,
            "elapsed {:.2} s, injected forged+replayed: {}, complete: {}",
            self.elapsed.as_secs_f64(),
            if self.injected { "yes" } else { "no" },
            self.complete
        );
        t
    }
}
