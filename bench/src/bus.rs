//! Team bus one-way latency: a ping-pong over loopback through proto's link
//! layer, against a bare `std::net::UdpSocket` ping-pong of the same size.
//!
//! Every path has the same shape as a daemon's bus: the pinger sends from a
//! palanquin-rt loop thread (one ping per period, the loop's real-time request
//! applied), and each side has an IO runtime of its own, as a daemon does.
//! - **link** ([`Receivers::Threads`], the daemons' default): the pinger seals
//!   a Plan with a [`Sealer`] and sends it with [`endpoint::send`]; the echo's
//!   [`IoRuntime`] receives on a thread of its own (receive, verify the MAC,
//!   replay window, roster and age with the [`Verifier`], decode) and replies
//!   the same way (seal, send); the pinger's own IO runtime verifies and
//!   decodes the pong. These are the functions the daemons call, with the
//!   daemons' default [`VerifierConfig`] (100 ms age limit).
//! - **link, IO tasks** ([`Receivers::Tasks`], the daemons' `--io tasks`): the
//!   same, each receiver a task of its side's tokio runtime.
//! - **bare**: the same threads with `send_to` / `recv_from` of raw bytes of
//!   exactly the sealed datagram's size, nothing else.
//!
//! One-way latency is half the round trip, measured on the pinger's clock
//! from just before sealing (bare: before `send_to`) to just after the pong
//! is decoded (bare: after `recv_from`). It assumes both directions cost the
//! same, which holds on loopback: both sides run the same code. Each path also
//! reports the pinger loop's own wake latency, measured while that path's
//! receivers run beside it (as a daemon's loop runs beside its IO).
//!
//! The receivers run SCHED_OTHER whatever the loop's request (a daemon's IO
//! thread without `--rt`); under load their wake-up is what dominates the
//! tail, on every path alike. [`with_policy`] runs a case from a SCHED_FIFO
//! thread instead, so that the receivers it starts inherit that policy (Linux
//! threads inherit their creator's), as a daemon's IO thread under `--rt` runs
//! SCHED_FIFO.

use std::net::{Ipv4Addr, SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::Context as _;
use hdrhistogram::Histogram;
use palanquin_proto::link::{IoRuntime, Receivers, SocketBuilder, endpoint};
use palanquin_proto::{
    Accepted, BoundedList, Clock, Kind, MAX_DATAGRAM, Message, MonotonicClock, Plan, Sealer,
    TeamKey, Verifier, VerifierConfig, sizes,
};
use palanquin_rt::stats::time_histogram;
use palanquin_rt::{Control, Distribution, LoopConfig, LoopStats, RtStatus, spawn_loop};
use serde::{Deserialize, Serialize};

/// Team id of the bench's two members.
const TEAM: u16 = 0x0b;
/// Member id of the pinger.
const PING_ID: u16 = 1;
/// Member id of the echo.
const ECHO_ID: u16 = 2;
/// The bench's team key. The MAC's cost does not depend on the key's value,
/// and nothing outside this process ever sees these datagrams.
const KEY: [u8; 32] = [0x5a; 32];
/// How often the bare receiver threads look at the stop flag (the poll of
/// proto's receiver threads).
const POLL: Duration = palanquin_proto::link::RX_POLL;
/// How long to wait for the last pongs after the last ping.
const DRAIN: Duration = Duration::from_millis(500);
/// Bytes of the bare datagram that carry the ping's index and send time.
const BARE_HEADER: usize = 16;

/// One path's results.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BusPath {
    /// Datagram size, bytes.
    pub datagram_bytes: usize,
    /// Pings sent.
    pub sent: u64,
    /// Pongs received (and, on the link path, verified and decoded).
    pub received: u64,
    /// Datagrams the link's verifiers refused, both sides (always 0 for bare).
    pub rejected: u64,
    /// Pings without a pong within the drain time: `sent - received`.
    pub lost: u64,
    /// One-way latency (round trip / 2) of each answered ping, ns.
    pub one_way: Distribution,
    /// Wake latency of the pinger's loop while this path's receivers ran
    /// beside it, ns (empty for the in-process codec cost).
    pub loop_wake: Distribution,
}

/// The Plan whose sealed datagram is the largest not above `max_bytes`, and
/// that datagram's size. Pure: seals into a local buffer, no IO.
pub fn plan_for_datagram(max_bytes: usize) -> anyhow::Result<(Plan, usize)> {
    let Message::Plan(full) = sizes::largest(Kind::Plan) else {
        anyhow::bail!("proto's largest Plan is not a Plan");
    };
    let mut sealer = Sealer::new(TeamKey::from_bytes(KEY), TEAM, PING_ID, 1);
    let mut buf = [0u8; MAX_DATAGRAM];
    let mut smallest = None;
    // Sizes do not depend on values (fixed-width encoding), only on the count.
    for k in (0..=full.samples.len()).rev() {
        let samples = BoundedList::from_slice(&full.samples.as_slice()[..k])
            .map_err(|e| anyhow::anyhow!("plan of {k} samples: {e}"))?;
        let plan = Plan { samples, ..full };
        let n = sealer
            .seal(0, ECHO_ID, &Message::Plan(plan), &mut buf)
            .map_err(|e| anyhow::anyhow!("sealing a plan of {k} samples: {e}"))?;
        if n <= max_bytes {
            return Ok((plan, n));
        }
        smallest = Some(n);
    }
    anyhow::bail!(
        "bench option `datagram_bytes` = {max_bytes}: the smallest Plan datagram is {} bytes",
        smallest.unwrap_or(0)
    )
}

/// Iterations of [`codec_cost`] per bus case.
pub const CODEC_ITERATIONS: usize = 2_000;

/// CPU cost of the link layer's own work on one datagram, without IO: seal
/// `plan` (encode + MAC) and verify it (header, MAC, window, decode) on this
/// thread, `iterations` times; each sample is one seal + verify, ns. A
/// one-way trip through the link does this once more than a bare one, so
/// `link - bare` one-way latency is expected near this cost; a larger gap is
/// scheduling, not computing.
pub fn codec_cost(plan: Plan, iterations: usize) -> anyhow::Result<PathSamples> {
    let key = TeamKey::from_bytes(KEY);
    let clock = MonotonicClock::new();
    let mut sealer = Sealer::new(key.clone(), TEAM, PING_ID, 1);
    let mut verifier = Verifier::new(key, &VerifierConfig::new(TEAM, ECHO_ID, &[PING_ID]))
        .context("codec-cost verifier")?;
    let mut buf = [0u8; MAX_DATAGRAM];
    let mut samples = PathSamples::default();
    let message = Message::Plan(plan);
    for _ in 0..iterations {
        let t0 = clock.now_ns();
        let n = sealer
            .seal(t0, ECHO_ID, &message, &mut buf)
            .map_err(|e| anyhow::anyhow!("sealing a Plan: {e}"))?;
        let accepted = verifier
            .verify(clock.now_ns(), &buf[..n])
            .map_err(|e| anyhow::anyhow!("verifying our own Plan: {e}"))?;
        let t1 = clock.now_ns();
        std::hint::black_box(&accepted);
        samples.sent += 1;
        // Stored as a "round trip" of twice the cost so one_way is the cost.
        samples.record_round_trip(2 * t1.saturating_sub(t0));
    }
    Ok(samples)
}

/// Runs `case` on a new thread, switched to SCHED_FIFO at `priority` first
/// when one is given, so every thread `case` starts inherits that policy.
/// Returns the case's result and, when the switch was refused, why.
pub fn with_policy<T: Send>(
    priority: Option<u8>,
    case: impl FnOnce() -> anyhow::Result<T> + Send,
) -> anyhow::Result<(T, Option<String>)> {
    std::thread::scope(|scope| {
        let thread = std::thread::Builder::new()
            .name("bench-bus".into())
            .spawn_scoped(scope, move || {
                let refused = priority.and_then(|p| {
                    palanquin_rt::sys::set_fifo(i32::from(p))
                        .err()
                        .map(|e| e.to_string())
                });
                case().map(|t| (t, refused))
            })
            .context("starting the bus case's thread")?;
        thread
            .join()
            .map_err(|_| anyhow::anyhow!("the bus case's thread panicked"))?
    })
}

/// One path's raw results, mergeable across rounds.
#[derive(Clone, Debug)]
pub struct PathSamples {
    /// Pings sent.
    pub sent: u64,
    /// Pongs received.
    pub received: u64,
    /// Datagrams refused by the verifiers.
    pub rejected: u64,
    /// One-way latency (round trip / 2), ns.
    pub one_way_ns: Histogram<u64>,
    /// Exact largest one-way latency, ns.
    pub max_ns: u64,
    /// Wake latency of the pinger's loop, ns.
    pub loop_wake_ns: Histogram<u64>,
    /// Exact largest wake latency of the pinger's loop, ns.
    pub loop_wake_max_ns: u64,
}

impl Default for PathSamples {
    fn default() -> Self {
        Self {
            sent: 0,
            received: 0,
            rejected: 0,
            one_way_ns: time_histogram(),
            max_ns: 0,
            loop_wake_ns: time_histogram(),
            loop_wake_max_ns: 0,
        }
    }
}

impl PathSamples {
    /// Records one answered ping from its round-trip time.
    pub fn record_round_trip(&mut self, rtt_ns: u64) {
        let one_way = rtt_ns / 2;
        self.one_way_ns.saturating_record(one_way);
        self.max_ns = self.max_ns.max(one_way);
        self.received += 1;
    }

    /// Records the pinger loop's wake latencies of one round.
    pub fn record_loop(&mut self, stats: &LoopStats) {
        // Same bounds (palanquin-rt's time histogram), saturated values: cannot fail.
        let _ = self.loop_wake_ns.add(&stats.wake_latency_ns);
        self.loop_wake_max_ns = self.loop_wake_max_ns.max(stats.wake_latency_max_ns);
    }

    /// Adds another round of the same path.
    pub fn merge(&mut self, other: &PathSamples) {
        self.sent += other.sent;
        self.received += other.received;
        self.rejected += other.rejected;
        // Same bounds, saturated values: cannot fail.
        let _ = self.one_way_ns.add(&other.one_way_ns);
        self.max_ns = self.max_ns.max(other.max_ns);
        let _ = self.loop_wake_ns.add(&other.loop_wake_ns);
        self.loop_wake_max_ns = self.loop_wake_max_ns.max(other.loop_wake_max_ns);
    }

    /// The summary, for datagrams of `datagram_bytes`.
    pub fn path(&self, datagram_bytes: usize) -> BusPath {
        BusPath {
            datagram_bytes,
            sent: self.sent,
            received: self.received,
            rejected: self.rejected,
            lost: self.sent.saturating_sub(self.received),
            one_way: Distribution::from_histogram(&self.one_way_ns, Some(self.max_ns)),
            loop_wake: Distribution::from_histogram(
                &self.loop_wake_ns,
                Some(self.loop_wake_max_ns),
            ),
        }
    }
}

fn lock(s: &Mutex<PathSamples>) -> MutexGuard<'_, PathSamples> {
    s.lock().unwrap_or_else(|p| p.into_inner())
}

/// Runs the pinger loop: `send(k)` once per period for k in 0..round_trips;
/// returns the number of successful sends, the loop's statistics and its
/// real-time status.
fn ping_loop<F>(
    config: LoopConfig,
    round_trips: u64,
    mut send: F,
) -> anyhow::Result<(u64, LoopStats, RtStatus)>
where
    F: FnMut(u64) -> bool + Send + 'static,
{
    let sent = Arc::new(AtomicU64::new(0));
    let counter = Arc::clone(&sent);
    let handle = spawn_loop(config, move |tick| {
        // Tick indices have no gaps (late wakes skip deadlines, not indices),
        // so exactly `round_trips` pings go out.
        if send(tick.index) {
            counter.fetch_add(1, Ordering::Relaxed);
        }
        if tick.index + 1 >= round_trips {
            Control::Stop
        } else {
            Control::Continue
        }
    })
    .context("starting the bus pinger loop")?;
    let summary = handle.join().context("bus pinger loop")?;
    Ok((sent.load(Ordering::Relaxed), summary.stats, summary.status))
}

/// Waits until `answered()` reaches `sent` or [`DRAIN`] has passed.
fn drain(sent: u64, answered: impl Fn() -> u64) {
    let start = Instant::now();
    while answered() < sent && start.elapsed() < DRAIN {
        std::thread::sleep(Duration::from_millis(1));
    }
}

fn loopback() -> SocketAddr {
    SocketAddr::from((Ipv4Addr::LOCALHOST, 0))
}

fn join_all(threads: Vec<JoinHandle<()>>) -> anyhow::Result<()> {
    for t in threads {
        t.join()
            .map_err(|_| anyhow::anyhow!("a bus receiver thread panicked"))?;
    }
    Ok(())
}

/// The IO runtimes of one link case, one per side.
struct Sides {
    receivers: Receivers,
    runtimes: Vec<IoRuntime>,
}

impl Sides {
    /// Receives on `socket` as one side (`name`) of the case, on an IO
    /// runtime of its own (thread `{name}-io`; receiver thread `rx-{name}`
    /// unless the receivers are tasks), as a daemon does.
    fn spawn<F>(
        &mut self,
        name: &str,
        socket: UdpSocket,
        verifier: Verifier,
        counters: Arc<endpoint::RxCounters>,
        on_accept: F,
    ) -> anyhow::Result<()>
    where
        F: FnMut(SocketAddr, &Accepted) + Send + 'static,
    {
        let io = IoRuntime::start(&format!("{name}-io"), self.receivers, || {})
            .with_context(|| format!("IO runtime {name}"))?;
        io.receive(
            name,
            socket,
            verifier,
            MonotonicClock::new(),
            counters,
            on_accept,
        )?;
        self.runtimes.push(io);
        Ok(())
    }
}

/// The link-layer ping-pong: `round_trips` Plans of `plan`'s size, one per
/// period of `config`, each side's receiver running as `receivers` says.
pub fn ping_pong_link(
    config: LoopConfig,
    plan: Plan,
    round_trips: u64,
    receivers: Receivers,
) -> anyhow::Result<(PathSamples, RtStatus)> {
    let key = TeamKey::from_bytes(KEY);
    let clock = MonotonicClock::new();
    let samples = Arc::new(Mutex::new(PathSamples::default()));

    let (echo_rx, echo_tx) = endpoint::bind("bench echo", loopback())?;
    let echo_addr = echo_rx.local_addr()?;
    let (ping_rx, ping_tx) = endpoint::bind("bench ping", loopback())?;
    let incarnation = 1;
    let mut sides = Sides {
        receivers,
        runtimes: Vec::new(),
    };

    let echo_counts = Arc::new(endpoint::RxCounters::default());
    let echo_verifier = Verifier::new(key.clone(), &VerifierConfig::new(TEAM, ECHO_ID, &[PING_ID]))
        .context("echo verifier")?;
    let mut echo_sealer = Sealer::new(key.clone(), TEAM, ECHO_ID, incarnation);
    sides.spawn(
        "bench-echo",
        echo_rx,
        echo_verifier,
        Arc::clone(&echo_counts),
        move |from, accepted| {
            // Reply the way a daemon sends: seal the newest value, send it.
            endpoint::send(
                &echo_tx,
                &mut echo_sealer,
                clock.now_ns(),
                PING_ID,
                &accepted.message,
                from,
            );
        },
    )?;

    let ping_counts = Arc::new(endpoint::RxCounters::default());
    let ping_verifier = Verifier::new(key.clone(), &VerifierConfig::new(TEAM, PING_ID, &[ECHO_ID]))
        .context("pinger verifier")?;
    {
        let samples = Arc::clone(&samples);
        sides.spawn(
            "bench-pong",
            ping_rx,
            ping_verifier,
            Arc::clone(&ping_counts),
            move |_, accepted| {
                // Read the clock after verify and decode: they are part of
                // the latency a daemon sees.
                let now = clock.now_ns();
                if let Message::Plan(p) = accepted.message {
                    lock(&samples).record_round_trip(now.saturating_sub(p.t0_ns));
                }
            },
        )?;
    }

    let mut sealer = Sealer::new(key, TEAM, PING_ID, incarnation);
    let run = ping_loop(config, round_trips, move |k| {
        let t0 = clock.now_ns();
        // Copy the whole template and set fields: a `..plan` struct update
        // here captures `plan` field by field, which trips a rustc ICE
        // (broken MIR on the const-generic BoundedList field).
        let mut ping = plan;
        ping.plan_id = k as u32; // identifies the ping in captures
        ping.t0_ns = t0; // times it
        endpoint::send(
            &ping_tx,
            &mut sealer,
            t0,
            ECHO_ID,
            &Message::Plan(ping),
            echo_addr,
        )
    });
    let rejected = || {
        echo_counts.rejected.load(Ordering::Relaxed) + ping_counts.rejected.load(Ordering::Relaxed)
    };
    if let Ok((sent, _, _)) = &run {
        drain(*sent, || lock(&samples).received + rejected());
    }
    sides.runtimes.into_iter().for_each(IoRuntime::stop);
    let (sent, stats, status) = run?;
    let mut s = lock(&samples).clone();
    s.sent = sent;
    s.rejected = rejected();
    s.record_loop(&stats);
    Ok((s, status))
}

/// A std socket on loopback with the bare receivers' poll timeout, plus a
/// clone to send from (the pair `endpoint::bind` gives, with the timeout).
fn bare_socket(role: &str) -> anyhow::Result<(UdpSocket, UdpSocket)> {
    let rx = SocketBuilder::new(loopback())
        .read_timeout(Some(POLL))
        .build_std()
        .with_context(|| format!("bare {role} socket"))?;
    let tx = rx
        .try_clone()
        .with_context(|| format!("bare {role} socket clone"))?;
    Ok((rx, tx))
}

/// Calls `on_datagram` for every datagram `socket` receives until `stop`.
fn spawn_bare_receiver<F>(
    name: &str,
    socket: UdpSocket,
    stop: Arc<AtomicBool>,
    mut on_datagram: F,
) -> anyhow::Result<JoinHandle<()>>
where
    F: FnMut(&[u8], SocketAddr) + Send + 'static,
{
    std::thread::Builder::new()
        .name(name.chars().take(15).collect())
        .spawn(move || {
            let mut buf = [0u8; MAX_DATAGRAM + 1];
            while !stop.load(Ordering::Relaxed) {
                if let Ok((n, from)) = socket.recv_from(&mut buf) {
                    on_datagram(&buf[..n], from);
                }
            }
        })
        .with_context(|| format!("bare receiver thread {name}"))
}

/// The bare UDP ping-pong: `round_trips` datagrams of `datagram_bytes` bytes,
/// one per period of `config`.
pub fn ping_pong_bare(
    config: LoopConfig,
    datagram_bytes: usize,
    round_trips: u64,
) -> anyhow::Result<(PathSamples, RtStatus)> {
    anyhow::ensure!(
        (BARE_HEADER..=MAX_DATAGRAM).contains(&datagram_bytes),
        "bare datagram of {datagram_bytes} bytes: must be {BARE_HEADER}..={MAX_DATAGRAM}"
    );
    let clock = MonotonicClock::new();
    let stop = Arc::new(AtomicBool::new(false));
    let samples = Arc::new(Mutex::new(PathSamples::default()));
    let (echo_rx, echo_tx) = bare_socket("echo")?;
    let echo_addr = echo_rx.local_addr()?;
    let (ping_rx, ping_tx) = bare_socket("ping")?;
    let mut threads = vec![spawn_bare_receiver(
        "bench-bare-echo",
        echo_rx,
        Arc::clone(&stop),
        move |bytes, from| {
            let _ = echo_tx.send_to(bytes, from);
        },
    )?];
    {
        let samples = Arc::clone(&samples);
        threads.push(spawn_bare_receiver(
            "bench-bare-pong",
            ping_rx,
            Arc::clone(&stop),
            move |bytes, _| {
                let now = clock.now_ns();
                if let Some(t0) = bytes
                    .get(8..BARE_HEADER)
                    .and_then(|b| b.try_into().ok())
                    .map(u64::from_le_bytes)
                {
                    lock(&samples).record_round_trip(now.saturating_sub(t0));
                }
            },
        )?);
    }
    let mut buf = vec![0u8; datagram_bytes];
    let run = ping_loop(config, round_trips, move |k| {
        let t0 = clock.now_ns();
        buf[..8].copy_from_slice(&k.to_le_bytes());
        buf[8..BARE_HEADER].copy_from_slice(&t0.to_le_bytes());
        ping_tx.send_to(&buf, echo_addr).is_ok()
    });
    if let Ok((sent, _, _)) = &run {
        drain(*sent, || lock(&samples).received);
    }
    stop.store(true, Ordering::Relaxed);
    join_all(threads)?;
    let (sent, stats, status) = run?;
    let mut s = lock(&samples).clone();
    s.sent = sent;
    s.record_loop(&stats);
    Ok((s, status))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_size_is_a_full_plan() {
        let (plan, n) = plan_for_datagram(MAX_DATAGRAM).unwrap();
        assert_eq!(plan.samples.len(), palanquin_proto::MAX_PLAN_SAMPLES);
        assert!(n <= MAX_DATAGRAM);
    }

    #[test]
    fn a_smaller_size_drops_samples_and_never_exceeds_the_request() {
        let (full, n_full) = plan_for_datagram(MAX_DATAGRAM).unwrap();
        let (one_less, n) = plan_for_datagram(n_full - 1).unwrap();
        assert_eq!(one_less.samples.len(), full.samples.len() - 1);
        assert!(n < n_full);
        let (_, n_exact) = plan_for_datagram(n).unwrap();
        assert_eq!(n_exact, n, "an exact size is met exactly");
    }

    #[test]
    fn a_size_below_the_empty_plan_is_refused_by_name() {
        let err = plan_for_datagram(10).unwrap_err().to_string();
        assert!(err.contains("datagram_bytes"), "{err}");
    }

    #[test]
    fn codec_cost_counts_every_iteration() {
        let (plan, _) = plan_for_datagram(MAX_DATAGRAM).unwrap();
        let c = codec_cost(plan, 50).unwrap();
        assert_eq!((c.sent, c.received), (50, 50));
        assert_eq!(c.one_way_ns.len(), 50);
        assert!(c.max_ns > 0);
    }

    #[test]
    fn one_way_is_half_the_round_trip() {
        let mut s = PathSamples::default();
        s.record_round_trip(10_000);
        s.record_round_trip(31);
        assert_eq!(s.max_ns, 5_000);
        assert_eq!(s.received, 2);
        assert_eq!(s.one_way_ns.len(), 2);
        assert_eq!(s.one_way_ns.min(), 15);
    }

    #[test]
    fn merged_rounds_add_counts_and_keep_the_larger_max() {
        let mut a = PathSamples {
            sent: 3,
            ..PathSamples::default()
        };
        a.record_round_trip(2_000);
        a.record_round_trip(4_000);
        let mut b = PathSamples {
            sent: 2,
            rejected: 1,
            ..PathSamples::default()
        };
        b.record_round_trip(9_000);
        a.merge(&b);
        let p = a.path(574);
        assert_eq!((p.sent, p.received, p.rejected, p.lost), (5, 3, 1, 2));
        assert_eq!(p.one_way.count, 3);
        assert_eq!(p.one_way.max_ns, 4_500);
        assert_eq!(p.datagram_bytes, 574);
    }
}
