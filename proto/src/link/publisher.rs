//! Fixed-rate, latest-value publisher: [`PublisherCore`] decides (no IO), [`Publisher`] runs it
//! on a thread that sleeps to absolute deadlines and sends to its peers.
//!
//! Latest-value slot: [`Publisher::set`] replaces whatever value was there; at each tick the
//! core seals the current value with a fresh sequence number and timestamp. Nothing queues, so
//! a slow tick never sends old data later. With [`SendPolicy::RepeatLatest`] (the team bus,
//! where the paper re-broadcasts at a fixed rate) the value is re-sent every tick until
//! replaced or until it is older than `stale_after_ns`; with [`SendPolicy::Once`] each value
//! is sent at one tick only (events such as Handover).

use crate::clock::Clock;
use crate::header::BROADCAST;
use crate::message::Message;
use crate::seal::Sealer;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// Whether a value is sent at every tick or once.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SendPolicy {
    /// Re-send the newest value at every tick (fresh seq and timestamp each time).
    RepeatLatest,
    /// Send each value at the next tick only.
    Once,
}

/// Counters of a publisher.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PublisherStats {
    /// Ticks run.
    pub ticks: u64,
    /// Datagrams sealed (one per tick with a value; sent to every peer).
    pub sealed: u64,
    /// Datagrams handed to the kernel, counted per peer.
    pub sent: u64,
    /// Sends the kernel refused, counted per peer.
    pub send_errors: u64,
    /// Ticks with no value set (or, with `Once`, nothing new).
    pub skipped_no_value: u64,
    /// Ticks whose value was older than `stale_after_ns`.
    pub skipped_stale: u64,
    /// Values that could not be encoded (e.g. NaN); they are dropped.
    pub encode_errors: u64,
    /// Ticks skipped because the runner woke more than a period late.
    pub missed_ticks: u64,
}

/// What a tick produced.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Tick {
    /// A datagram of this many bytes is in the buffer: send it to every peer.
    Send(usize),
    /// Nothing to send.
    NoValue,
    /// The value is stale.
    Stale,
    /// The value could not be encoded and was dropped.
    EncodeError,
    /// The send limit was reached.
    Done,
}

#[derive(Clone, Copy, Debug)]
struct Value {
    destination: u16,
    message: Message,
    set_ns: u64,
    sent: bool,
}

/// The publisher's decisions, without IO or clock.
#[derive(Clone, Debug)]
pub struct PublisherCore {
    sealer: Sealer,
    policy: SendPolicy,
    stale_after_ns: Option<u64>,
    limit: Option<u64>,
    value: Option<Value>,
    stats: PublisherStats,
}

impl PublisherCore {
    /// A core sealing with `sealer`. `stale_after_ns`: stop sending a value this long after it
    /// was set (`None`: never). `limit`: stop after this many sealed datagrams (`None`: never).
    pub fn new(
        sealer: Sealer,
        policy: SendPolicy,
        stale_after_ns: Option<u64>,
        limit: Option<u64>,
    ) -> Self {
        Self {
            sealer,
            policy,
            stale_after_ns,
            limit,
            value: None,
            stats: PublisherStats::default(),
        }
    }

    /// Replaces the value (latest-value slot) at time `now_ns`.
    pub fn set(&mut self, now_ns: u64, destination: u16, message: Message) {
        self.value = Some(Value {
            destination,
            message,
            set_ns: now_ns,
            sent: false,
        });
    }

    /// Removes the value.
    pub fn clear(&mut self) {
        self.value = None;
    }

    /// The sealer (to change the epoch).
    pub fn sealer_mut(&mut self) -> &mut Sealer {
        &mut self.sealer
    }

    /// Counters.
    pub fn stats(&self) -> PublisherStats {
        self.stats
    }

    /// Whether the send limit was reached.
    pub fn done(&self) -> bool {
        self.limit.is_some_and(|l| self.stats.sealed >= l)
    }

    /// Runs one tick at `now_ns`, sealing into `out` if there is something to send.
    pub fn tick(&mut self, now_ns: u64, out: &mut [u8]) -> Tick {
        if self.done() {
            return Tick::Done;
        }
        self.stats.ticks += 1;
        let Some(v) = self.value.as_mut() else {
            self.stats.skipped_no_value += 1;
            return Tick::NoValue;
        };
        if self.policy == SendPolicy::Once && v.sent {
            self.stats.skipped_no_value += 1;
            return Tick::NoValue;
        }
        if let Some(limit) = self.stale_after_ns
            && now_ns.saturating_sub(v.set_ns) > limit
        {
            self.stats.skipped_stale += 1;
            return Tick::Stale;
        }
        match self.sealer.seal(now_ns, v.destination, &v.message, out) {
            Ok(n) => {
                v.sent = true;
                self.stats.sealed += 1;
                Tick::Send(n)
            }
            Err(_) => {
                self.value = None;
                self.stats.encode_errors += 1;
                Tick::EncodeError
            }
        }
    }

    /// Records the outcome of sending one datagram to one peer.
    pub fn record_send(&mut self, ok: bool) {
        if ok {
            self.stats.sent += 1;
        } else {
            self.stats.send_errors += 1;
        }
    }

    fn record_missed(&mut self, n: u64) {
        self.stats.missed_ticks += n;
    }
}

struct Shared {
    core: Mutex<PublisherCore>,
    stop: AtomicBool,
    clock: Arc<dyn Clock>,
}

impl Shared {
    fn core(&self) -> MutexGuard<'_, PublisherCore> {
        // A panic while holding the lock cannot leave the core inconsistent (plain counters
        // and a value slot), so a poisoned lock is still usable.
        self.core.lock().unwrap_or_else(|p| p.into_inner())
    }
}

/// A running publisher thread and the handle to feed it.
pub struct Publisher {
    shared: Arc<Shared>,
    thread: Option<std::thread::JoinHandle<()>>,
}

fn period_of(rate_hz: f64) -> std::io::Result<Duration> {
    if !(rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= 100_000.0) {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("publisher rate_hz must be in (0, 100000], got {rate_hz}"),
        ));
    }
    Ok(Duration::from_secs_f64(1.0 / rate_hz))
}

impl Publisher {
    /// Runs `core` at `rate_hz` on a dedicated thread that sleeps to absolute deadlines,
    /// sending each datagram to every address of `peers` (unicast fan-out, or one multicast
    /// group address).
    pub fn spawn_thread(
        socket: std::net::UdpSocket,
        peers: Vec<SocketAddr>,
        rate_hz: f64,
        core: PublisherCore,
        clock: Arc<dyn Clock>,
    ) -> std::io::Result<Self> {
        let period = period_of(rate_hz)?;
        let shared = Arc::new(Shared {
            core: Mutex::new(core),
            stop: AtomicBool::new(false),
            clock,
        });
        let s = shared.clone();
        let thread = std::thread::Builder::new()
            .name("palanquin-pub".into())
            .spawn(move || {
                let mut buf = [0u8; crate::MAX_DATAGRAM];
                let mut next = Instant::now();
                while !s.stop.load(Ordering::Relaxed) {
                    if !run_tick(&s, &mut buf, |d, p| socket.send_to(d, p).is_ok(), &peers) {
                        break;
                    }
                    next += period;
                    let now = Instant::now();
                    if now > next + period {
                        // Woke more than a period late: skip the missed ticks rather than
                        // bursting to catch up.
                        let behind = (now - next).as_nanos() / period.as_nanos().max(1);
                        s.core().record_missed(behind as u64);
                        next += period * behind as u32;
                    }
                    if let Some(d) = next.checked_duration_since(Instant::now()) {
                        std::thread::sleep(d);
                    }
                }
            })?;
        Ok(Self {
            shared,
            thread: Some(thread),
        })
    }

    /// Sets the value broadcast to the team.
    pub fn set(&self, message: impl Into<Message>) {
        self.set_to(BROADCAST, message);
    }

    /// Sets the value addressed to `destination`.
    pub fn set_to(&self, destination: u16, message: impl Into<Message>) {
        let now = self.shared.clock.now_ns();
        self.shared.core().set(now, destination, message.into());
    }

    /// Removes the value (ticks then count as `skipped_no_value`).
    pub fn clear(&self) {
        self.shared.core().clear();
    }

    /// Sets the epoch stamped on later datagrams.
    pub fn set_epoch(&self, epoch: u32) {
        self.shared.core().sealer_mut().set_epoch(epoch);
    }

    /// Counters so far.
    pub fn stats(&self) -> PublisherStats {
        self.shared.core().stats()
    }

    /// Whether the send limit was reached.
    pub fn is_done(&self) -> bool {
        self.shared.core().done()
    }

    /// Stops the runner and returns the final counters.
    pub fn stop(mut self) -> PublisherStats {
        self.halt();
        self.stats()
    }

    fn halt(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Publisher {
    fn drop(&mut self) {
        self.halt();
    }
}

/// One tick of the runner; returns false when the limit is reached.
fn run_tick(
    s: &Shared,
    buf: &mut [u8; crate::MAX_DATAGRAM],
    mut send: impl FnMut(&[u8], SocketAddr) -> bool,
    peers: &[SocketAddr],
) -> bool {
    let now = s.clock.now_ns();
    let tick = s.core().tick(now, buf);
    match tick {
        Tick::Send(n) => {
            for &p in peers {
                let ok = send(&buf[..n], p);
                s.core().record_send(ok);
            }
            true
        }
        Tick::Done => false,
        Tick::NoValue | Tick::Stale | Tick::EncodeError => true,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::key::TeamKey;
    use crate::message::{Leave, Stop, StopReason};

    fn core(policy: SendPolicy, stale: Option<u64>, limit: Option<u64>) -> PublisherCore {
        let sealer = Sealer::new(TeamKey::from_bytes([1; 32]), 7, 1, 1);
        PublisherCore::new(sealer, policy, stale, limit)
    }

    #[test]
    fn repeats_latest_value_with_fresh_seq_and_never_queues() {
        let key = TeamKey::from_bytes([1; 32]);
        let mut c = core(SendPolicy::RepeatLatest, Some(1_000), None);
        let mut buf = [0u8; crate::MAX_DATAGRAM];
        assert_eq!(c.tick(0, &mut buf), Tick::NoValue);
        c.set(10, BROADCAST, Leave { member: 1 }.into());
        c.set(11, BROADCAST, Leave { member: 2 }.into());
        for (i, now) in [20u64, 30, 40].into_iter().enumerate() {
            let Tick::Send(n) = c.tick(now, &mut buf) else {
                panic!("expected a datagram")
            };
            let (h, m) = crate::decode(&buf[..n], &key).unwrap();
            // Only the newest value is ever sent.
            assert_eq!(m, Leave { member: 2 }.into());
            assert_eq!(h.envelope.seq, i as u64 + 1);
            assert_eq!(h.envelope.sent_ns, now);
        }
        // Older than stale_after: not sent.
        assert_eq!(c.tick(2_000, &mut buf), Tick::Stale);
        let s = c.stats();
        assert_eq!(
            (s.ticks, s.sealed, s.skipped_no_value, s.skipped_stale),
            (5, 3, 1, 1)
        );
    }

    #[test]
    fn once_policy_limit_and_encode_errors() {
        let mut c = core(SendPolicy::Once, None, Some(2));
        let mut buf = [0u8; crate::MAX_DATAGRAM];
        let stop = Stop {
            reason: StopReason::Operator,
            detail: 0,
            member: 0,
        };
        c.set(0, BROADCAST, stop.into());
        assert!(matches!(c.tick(1, &mut buf), Tick::Send(_)));
        assert_eq!(c.tick(2, &mut buf), Tick::NoValue);
        let mut bad = crate::sizes::largest(crate::Kind::DriveCmd);
        if let Message::DriveCmd(d) = &mut bad {
            d.twist.vx = f32::NAN;
        }
        c.set(3, BROADCAST, bad);
        assert_eq!(c.tick(4, &mut buf), Tick::EncodeError);
        assert_eq!(c.tick(5, &mut buf), Tick::NoValue);
        c.set(6, BROADCAST, stop.into());
        assert!(matches!(c.tick(7, &mut buf), Tick::Send(_)));
        assert!(c.done());
        assert_eq!(c.tick(8, &mut buf), Tick::Done);
        assert_eq!(c.stats().encode_errors, 1);
        assert_eq!(c.stats().sealed, 2);
        assert!(period_of(0.0).is_err() && period_of(f64::NAN).is_err());
    }
}
