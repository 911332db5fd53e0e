//! A daemon's IO runtime: one OS thread running a tokio current-thread runtime (the binaries'
//! signals and `--duration` deadline are tasks on it), and the daemon's socket receivers, in
//! one of two shapes ([`Receivers`]): a blocking std thread per socket beside it (the default),
//! or a task per socket on it. The control loop is on neither: it runs on its own real-time
//! thread (palanquin-rt), which the receivers feed with latest values and which sends its
//! datagrams itself (DESIGN.md, Timing: no control loop on tokio timers).
//!
//! Why two shapes, and why threads by default: `palanquin bench` measures both in one run. As
//! tasks the receivers cost two more system calls per datagram (`epoll_wait`, and the `recvfrom`
//! that finds the socket empty): a few µs of one-way latency at the median (1.1-1.2x on a 2 vCPU
//! VM), within 1.3x at p99 when the IO thread runs SCHED_FIFO (`--rt`), but 1.7-2.6x at p99 when
//! it runs SCHED_OTHER on CPUs kept busy by other work. So the threads stay the default and
//! [`Receivers::Tasks`] is there to choose (the daemons' `--io tasks`) and to measure again.
//!
//! What it guarantees:
//! - **Threads named, raised before they serve.** [`IoRuntime::start`] starts the IO thread
//!   under the given name and runs the caller's start hook on it first; each receiver thread
//!   (`rx-{name}`) runs the same hook first too (a daemon under `--rt` passes palanquin-rt's
//!   `io_thread_setup`: SCHED_FIFO one priority below its loop). tokio starts no other thread:
//!   nothing here uses its blocking pool (no `spawn_blocking`, no file or DNS IO).
//! - **One receive rule in both shapes.** [`IoRuntime::receive`] serves a bound socket: each
//!   datagram is timed with the receiver's clock just after it is read, verified by the
//!   [`Verifier`], counted in [`RxCounters`] (accepted, or rejected by reason and source), and an accepted one is
//!   handed to the handler in arrival order (on the socket's own thread, or on the IO thread). A
//!   receive error is not counted: the receiver pauses [`ERROR_BACKOFF`] and serves on.
//! - **Stop.** [`IoRuntime::stop`] (or dropping the runtime) wakes the IO thread through a
//!   oneshot channel, no polling: it leaves `block_on` and drops the runtime, and with it every
//!   task at its current await point, never inside a handler. A receiver thread sees its stop
//!   flag within [`RX_POLL`] (its socket's read timeout). `stop` returns once every thread has
//!   ended, so every handler (and what it owns) has been dropped by then.
//! - **Tasks:** a flood on one socket cannot starve the others (each datagram spends tokio's
//!   cooperative budget, so a busy task yields every 128 datagrams), and a socket given to a
//!   task is non-blocking, and so are its clones (one file description): a loop thread sending
//!   from a clone gets `WouldBlock` instead of waiting on a full send buffer, and the next period
//!   sends the newest value. **Threads:** the socket stays blocking, with the [`RX_POLL`] read
//!   timeout.

use super::endpoint::RxCounters;
use super::subscriber::{Event, RECV_BUF, Subscriber, Tap, verify_datagram};
use crate::{Accepted, Clock, Verifier};
use std::io;
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;
use tokio::io::Interest;
use tokio::io::unix::AsyncFd;
use tokio::runtime::Handle;
use tokio::sync::oneshot;

/// How long a receiver pauses after a receive error before reading again, so a persistent
/// error cannot spin its thread.
pub const ERROR_BACKOFF: Duration = Duration::from_millis(50);

/// How often a receiver thread ([`Receivers::Threads`]) looks at its stop flag when nothing
/// arrives: its socket's read timeout.
pub const RX_POLL: Duration = Duration::from_millis(50);

/// Where a daemon's socket receivers run (see the module docs for the measurements).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Receivers {
    /// One blocking std thread per socket, `rx-{name}`, beside the IO thread.
    #[default]
    Threads,
    /// One task per socket on the IO thread's tokio runtime.
    Tasks,
}

impl std::str::FromStr for Receivers {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "threads" => Ok(Receivers::Threads),
            "tasks" => Ok(Receivers::Tasks),
            other => Err(format!("{other:?}: must be `threads` or `tasks`")),
        }
    }
}

impl std::fmt::Display for Receivers {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Receivers::Threads => "threads",
            Receivers::Tasks => "tasks",
        })
    }
}

/// The start hook every thread of an [`IoRuntime`] runs first.
type Hook = Arc<dyn Fn() + Send + Sync>;

/// The daemon's IO thread, its tokio runtime and its receivers; dropping it stops them all
/// (see the module docs).
pub struct IoRuntime {
    name: String,
    receivers: Receivers,
    handle: Handle,
    on_start: Hook,
    stop: Option<oneshot::Sender<()>>,
    thread: Option<JoinHandle<()>>,
    rx_stop: Arc<AtomicBool>,
    rx_threads: Mutex<Vec<JoinHandle<()>>>,
}

impl std::fmt::Debug for IoRuntime {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("IoRuntime")
            .field("name", &self.name)
            .field("receivers", &self.receivers)
            .finish_non_exhaustive()
    }
}

impl IoRuntime {
    /// Starts the IO thread `name` (Linux keeps 15 bytes of it), its receivers to run as
    /// `receivers` says; `on_start` runs first on it and on every receiver thread. Errors: the
    /// runtime or the thread cannot be created.
    pub fn start<S>(name: &str, receivers: Receivers, on_start: S) -> io::Result<Self>
    where
        S: Fn() + Send + Sync + 'static,
    {
        // Built here so that an error reaches the caller; it runs on the IO thread only.
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_io()
            .enable_time()
            .build()
            .map_err(|e| io::Error::other(format!("IO runtime {name}: {e}")))?;
        let handle = runtime.handle().clone();
        let on_start: Hook = Arc::new(on_start);
        let (stop, stopped) = oneshot::channel::<()>();
        let hook = Arc::clone(&on_start);
        let thread = std::thread::Builder::new()
            .name(name.chars().take(15).collect())
            .spawn(move || {
                hook();
                // A send or a dropped sender both end the wait.
                let _ = runtime.block_on(stopped);
                // Dropping the runtime drops every task, on this thread.
                drop(runtime);
            })
            .map_err(|e| io::Error::other(format!("IO thread {name}: {e}")))?;
        Ok(Self {
            name: name.to_string(),
            receivers,
            handle,
            on_start,
            stop: Some(stop),
            thread: Some(thread),
            rx_stop: Arc::default(),
            rx_threads: Mutex::default(),
        })
    }

    /// The IO thread's name as given to [`IoRuntime::start`].
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Where this runtime's receivers run.
    pub fn receivers(&self) -> Receivers {
        self.receivers
    }

    /// Receives on `socket` (`name` names its thread, `rx-{name}`, and its errors) until the
    /// runtime stops: verifies every datagram with `verifier` at `clock`'s time, counts it in
    /// `counters`, and calls `on_accept(from, accepted)` for each accepted one. Errors: the
    /// socket cannot be set up (read timeout; non-blocking and registered with the runtime) or
    /// its thread cannot be started.
    pub fn receive<C, F>(
        &self,
        name: &str,
        socket: UdpSocket,
        verifier: Verifier,
        clock: C,
        counters: Arc<RxCounters>,
        on_accept: F,
    ) -> io::Result<()>
    where
        C: Clock + 'static,
        F: FnMut(SocketAddr, &Accepted) + Send + 'static,
    {
        self.receive_tapped(name, socket, verifier, clock, counters, None, on_accept)
    }

    /// [`receive`](Self::receive), with `tap` called with every datagram (its receive time,
    /// source and bytes) before it is verified, on the receiver's thread or task.
    #[allow(clippy::too_many_arguments)]
    pub fn receive_tapped<C, F>(
        &self,
        name: &str,
        socket: UdpSocket,
        verifier: Verifier,
        clock: C,
        counters: Arc<RxCounters>,
        tap: Option<Tap>,
        on_accept: F,
    ) -> io::Result<()>
    where
        C: Clock + 'static,
        F: FnMut(SocketAddr, &Accepted) + Send + 'static,
    {
        let named = |e: io::Error| io::Error::other(format!("{name} receiver: {e}"));
        match self.receivers {
            Receivers::Tasks => self
                .receive_task(socket, verifier, clock, counters, tap, on_accept)
                .map_err(named),
            Receivers::Threads => {
                let thread = self
                    .receive_thread(name, socket, verifier, clock, counters, tap, on_accept)
                    .map_err(named)?;
                self.rx_threads
                    .lock()
                    .unwrap_or_else(|p| p.into_inner())
                    .push(thread);
                Ok(())
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn receive_thread<C, F>(
        &self,
        name: &str,
        socket: UdpSocket,
        verifier: Verifier,
        clock: C,
        counters: Arc<RxCounters>,
        tap: Option<Tap>,
        mut on_accept: F,
    ) -> io::Result<JoinHandle<()>>
    where
        C: Clock + 'static,
        F: FnMut(SocketAddr, &Accepted) + Send + 'static,
    {
        // Blocking recv; the timeout lets the thread see its stop flag.
        socket.set_read_timeout(Some(RX_POLL))?;
        let mut sub = Subscriber::new(socket, verifier, clock).with_tap(tap);
        let hook = Arc::clone(&self.on_start);
        let stop = Arc::clone(&self.rx_stop);
        let thread_name: String = format!("rx-{name}").chars().take(15).collect();
        std::thread::Builder::new()
            .name(thread_name)
            .spawn(move || {
                hook();
                while !stop.load(Ordering::Relaxed) {
                    match sub.recv() {
                        Ok(Some(Event::Accepted { from, accepted })) => {
                            counters.accepted.fetch_add(1, Ordering::Relaxed);
                            on_accept(from, &accepted);
                        }
                        Ok(Some(Event::Rejected {
                            from,
                            sender,
                            reject,
                        })) => counters.record_reject(from, sender, &reject),
                        Ok(None) => {}
                        Err(_) => std::thread::sleep(ERROR_BACKOFF),
                    }
                }
            })
    }

    fn receive_task<C, F>(
        &self,
        socket: UdpSocket,
        mut verifier: Verifier,
        clock: C,
        counters: Arc<RxCounters>,
        mut tap: Option<Tap>,
        mut on_accept: F,
    ) -> io::Result<()>
    where
        C: Clock + 'static,
        F: FnMut(SocketAddr, &Accepted) + Send + 'static,
    {
        socket.set_nonblocking(true)?;
        let socket = {
            // Registration needs the runtime's IO driver; entering its context is enough.
            let _context = self.handle.enter();
            register_readable(socket)?
        };
        self.handle.spawn(async move {
            let mut buf = [0u8; RECV_BUF];
            loop {
                let received = match socket.readable().await {
                    // Read until the socket says WouldBlock (which clears the readiness): the
                    // next datagram is announced by the next readiness event only.
                    Ok(mut ready) => match ready.try_io(|s| s.get_ref().recv_from(&mut buf)) {
                        Ok(result) => result,
                        Err(_would_block) => continue,
                    },
                    Err(e) => Err(e),
                };
                match received {
                    Ok((n, from)) => {
                        let now = clock.now_ns();
                        if let Some(tap) = &mut tap {
                            tap(now, from, &buf[..n]);
                        }
                        match verify_datagram(&mut verifier, now, from, &buf[..n]) {
                            Event::Accepted { from, accepted } => {
                                counters.accepted.fetch_add(1, Ordering::Relaxed);
                                on_accept(from, &accepted);
                            }
                            Event::Rejected {
                                from,
                                sender,
                                reject,
                            } => counters.record_reject(from, sender, &reject),
                        }
                    }
                    Err(_) => tokio::time::sleep(ERROR_BACKOFF).await,
                }
                // A readiness already set does not yield; the budget does, every 128 datagrams,
                // so a flooded socket cannot starve the runtime's other tasks.
                tokio::task::coop::consume_budget().await;
            }
        });
        Ok(())
    }

    /// A daemon binary's end: sets `shutdown` on SIGINT or SIGTERM, or once `duration` seconds
    /// have passed, from a task on this runtime. The handlers are installed before this returns,
    /// so from then on a signal ends the daemon through its shutdown flag instead of killing it.
    /// (Library callers of a daemon's `run`, tests among them, never call this: their process
    /// keeps its own signal handling.) Errors: a `duration` that is not a finite non-negative
    /// number of seconds, or handlers that cannot be installed.
    pub fn shutdown_on_signals(
        &self,
        duration: Option<f64>,
        shutdown: Arc<AtomicBool>,
    ) -> io::Result<()> {
        use tokio::signal::unix::{SignalKind, signal};
        let after = duration
            .map(Duration::try_from_secs_f64)
            .transpose()
            .map_err(|e| {
                io::Error::new(
                    io::ErrorKind::InvalidInput,
                    format!("duration {duration:?}: {e}"),
                )
            })?;
        let (mut interrupt, mut terminate) = {
            let _context = self.handle.enter();
            (
                signal(SignalKind::interrupt())?,
                signal(SignalKind::terminate())?,
            )
        };
        self.handle.spawn(async move {
            let deadline = async {
                match after {
                    Some(d) => tokio::time::sleep(d).await,
                    None => std::future::pending().await,
                }
            };
            tokio::select! {
                _ = interrupt.recv() => {}
                _ = terminate.recv() => {}
                _ = deadline => {}
            }
            shutdown.store(true, Ordering::Relaxed);
        });
        Ok(())
    }

    /// Stops every receiver and task and ends the IO thread; returns once every thread has
    /// ended.
    pub fn stop(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        self.rx_stop.store(true, Ordering::Relaxed);
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
        let me = std::thread::current().id();
        let threads =
            std::mem::take(&mut *self.rx_threads.lock().unwrap_or_else(|p| p.into_inner()));
        // A handler that dropped its own runtime cannot wait for its own thread.
        for t in threads.into_iter().chain(self.thread.take()) {
            if t.thread().id() != me {
                let _ = t.join();
            }
        }
    }
}

/// `socket` registered with the current runtime for readability only. tokio's `UdpSocket`
/// would also register writability; the loop's sends from a clone share the registration (one
/// file description), so every sent datagram's freed buffer would wake the IO thread for nothing
/// (measured with strace: two `epoll_wait` per received datagram instead of one).
#[allow(unsafe_code)]
fn register_readable(socket: UdpSocket) -> io::Result<AsyncFd<UdpSocket>> {
    // SAFETY: the AsyncFd owns `socket`, so its descriptor stays open and names the same file
    // description until the AsyncFd is dropped (which deregisters it before closing it), and
    // std's UdpSocket returns that same descriptor from every `as_raw_fd`.
    unsafe { AsyncFd::register_with_interest(socket, Interest::READABLE) }.map_err(io::Error::from)
}

impl Drop for IoRuntime {
    fn drop(&mut self) {
        self.shutdown();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Message, RejectReason, Sealer, TeamKey, VerifierConfig, message as m};
    use palanquin_rt::capability::{Capability, skip};
    use std::sync::mpsc;
    use std::time::Instant;

    const TEAM: u16 = 4;
    const ME: u16 = 3;
    const PEER: u16 = 2;
    /// Far above anything a working receiver needs: only a broken one waits this long.
    const PATIENCE: Duration = Duration::from_secs(5);

    fn key() -> TeamKey {
        TeamKey::from_bytes([0x42; 32])
    }

    fn verifier() -> Verifier {
        Verifier::new(key(), &VerifierConfig::new(TEAM, ME, &[PEER])).unwrap()
    }

    fn bound() -> (UdpSocket, SocketAddr) {
        let s = UdpSocket::bind("127.0.0.1:0").unwrap();
        let a = s.local_addr().unwrap();
        (s, a)
    }

    fn sealed(sealer: &mut Sealer, member: u16) -> Vec<u8> {
        let mut buf = [0u8; crate::MAX_DATAGRAM];
        let msg: Message = m::Leave { member }.into();
        let n = sealer
            .seal(crate::MonotonicClock::new().now_ns(), ME, &msg, &mut buf)
            .unwrap();
        buf[..n].to_vec()
    }

    /// What a handler saw: the message's member field and the thread it ran on.
    type Seen = (u16, Option<String>, Option<(palanquin_rt::Policy, i32)>);

    fn handler(tx: mpsc::Sender<Seen>) -> impl FnMut(SocketAddr, &Accepted) + Send + 'static {
        move |_, a| {
            if let Message::Leave(l) = a.message {
                let t = std::thread::current();
                let sched = palanquin_rt::sys::current_scheduling().ok();
                let _ = tx.send((l.member, t.name().map(str::to_string), sched));
            }
        }
    }

    fn wait_for(what: &str, done: impl Fn() -> bool) {
        let end = Instant::now() + PATIENCE;
        while !done() {
            assert!(Instant::now() < end, "{what}: not within {PATIENCE:?}");
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// The thread a handler of socket `socket` runs on, in each shape.
    fn handler_thread(shape: Receivers, io: &str, socket: &str) -> String {
        match shape {
            Receivers::Threads => format!("rx-{socket}"),
            Receivers::Tasks => io.to_string(),
        }
    }

    #[test]
    fn receives_verifies_counts_rejects_and_stops_in_both_shapes() {
        for shape in [Receivers::Threads, Receivers::Tasks] {
            let io = IoRuntime::start("test-io", shape, || {}).unwrap();
            assert_eq!((io.name(), io.receivers()), ("test-io", shape));
            let (a, a_addr) = bound();
            let (b, b_addr) = bound();
            let counts_a = Arc::new(RxCounters::default());
            let counts_b = Arc::new(RxCounters::default());
            let (tx, seen) = mpsc::channel();
            let clock = crate::MonotonicClock::new();
            io.receive(
                "a",
                a,
                verifier(),
                clock,
                counts_a.clone(),
                handler(tx.clone()),
            )
            .unwrap();
            io.receive("b", b, verifier(), clock, counts_b.clone(), handler(tx))
                .unwrap();

            let out = UdpSocket::bind("127.0.0.1:0").unwrap();
            let mut sealer = Sealer::new(key(), TEAM, PEER, 1);
            // Two sockets: each hands its accepted datagram on, on its receiver's thread.
            out.send_to(&sealed(&mut sealer, 11), a_addr).unwrap();
            out.send_to(&sealed(&mut sealer, 12), b_addr).unwrap();
            let mut got = [
                seen.recv_timeout(PATIENCE).unwrap(),
                seen.recv_timeout(PATIENCE).unwrap(),
            ];
            got.sort_by_key(|s| s.0);
            assert_eq!((got[0].0, got[1].0), (11, 12), "{shape}");
            assert_eq!(got[0].1, Some(handler_thread(shape, "test-io", "a")));
            assert_eq!(got[1].1, Some(handler_thread(shape, "test-io", "b")));

            // Refused and counted, never handed on: garbage, a replay, a stranger's key, a
            // sender not in the roster.
            let good = sealed(&mut sealer, 13);
            out.send_to(&good, a_addr).unwrap();
            out.send_to(&good, a_addr).unwrap();
            out.send_to(b"not a datagram", a_addr).unwrap();
            let mut stranger = Sealer::new(TeamKey::from_bytes([1; 32]), TEAM, PEER, 1);
            out.send_to(&sealed(&mut stranger, 14), a_addr).unwrap();
            let mut outsider = Sealer::new(key(), TEAM, 9, 1);
            out.send_to(&sealed(&mut outsider, 15), a_addr).unwrap();
            wait_for("four rejects on a", || {
                counts_a.rejected.load(Ordering::Relaxed) == 4
            });
            assert_eq!(seen.recv_timeout(PATIENCE).unwrap().0, 13);
            assert_eq!(counts_a.accepted.load(Ordering::Relaxed), 2);
            assert_eq!(counts_b.accepted.load(Ordering::Relaxed), 1);
            assert_eq!(counts_b.rejected.load(Ordering::Relaxed), 0);
            // By reason and source; only the replay is charged to the (authentic) peer.
            let tally = counts_a.tally();
            let out_addr = out.local_addr().unwrap();
            for (reason, n) in [
                (RejectReason::Replayed, 1),
                (RejectReason::BadLength, 1),
                (RejectReason::BadMac, 1),
                (RejectReason::UnknownSender, 1),
            ] {
                assert_eq!(tally.by_reason().get(reason), n, "{shape}: {reason}");
            }
            assert_eq!(
                tally.sources().collect::<Vec<_>>(),
                [(out_addr, tally.by_reason())],
                "{shape}"
            );
            assert_eq!(tally.sender(PEER).total(), 1, "{shape}");
            assert_eq!(tally.sender(9).total(), 0, "{shape}");
            assert_eq!(counts_b.tally().by_reason().total(), 0);

            // The stop reaches idle receivers (tasks at once, threads within their poll); by
            // its return every handler is dropped.
            let t0 = Instant::now();
            io.stop();
            let took = t0.elapsed();
            assert!(took < Duration::from_secs(1), "{shape}: stop took {took:?}");
            assert_eq!(
                seen.recv_timeout(Duration::ZERO),
                Err(mpsc::RecvTimeoutError::Disconnected),
                "{shape}: every handler is dropped when stop returns"
            );
        }
    }

    #[test]
    fn shapes_parse_from_their_names() {
        for shape in [Receivers::Threads, Receivers::Tasks] {
            assert_eq!(shape.to_string().parse::<Receivers>(), Ok(shape));
        }
        assert_eq!(Receivers::default(), Receivers::Threads);
        let e = "fibres".parse::<Receivers>().unwrap_err();
        assert!(e.contains("threads") && e.contains("tasks"), "{e}");
    }

    #[test]
    fn under_rt_every_io_thread_runs_sched_fifo_one_below_the_loop() {
        if !palanquin_rt::sys::may_use_fifo() {
            skip(
                Capability::SchedFifo,
                "SCHED_FIFO not allowed here (run as root to test the IO threads under --rt)",
            );
            return;
        }
        let fifo9 = Some((palanquin_rt::Policy::Fifo, 9));
        let before = palanquin_rt::sys::current_scheduling().unwrap();
        for shape in [Receivers::Threads, Receivers::Tasks] {
            let hook =
                palanquin_rt::io_thread_setup("test", "rt-io", &palanquin_rt::RtRequest::fifo(10));
            let io = IoRuntime::start("rt-io", shape, hook).unwrap();
            let (s, addr) = bound();
            let (tx, seen) = mpsc::channel();
            let counts = Arc::new(RxCounters::default());
            let clock = crate::MonotonicClock::new();
            io.receive("rt", s, verifier(), clock, counts, handler(tx))
                .unwrap();
            let out = UdpSocket::bind("127.0.0.1:0").unwrap();
            let mut sealer = Sealer::new(key(), TEAM, PEER, 1);
            out.send_to(&sealed(&mut sealer, 31), addr).unwrap();
            let (_, name, sched) = seen.recv_timeout(PATIENCE).unwrap();
            assert_eq!(name, Some(handler_thread(shape, "rt-io", "rt")));
            assert_eq!(sched, fifo9, "{shape}: the receiver");
            // The IO thread itself (signals, tasks) too. It names and raises itself when it
            // first runs, which on a loaded machine may be after a receiver thread has run.
            let deadline = Instant::now() + PATIENCE;
            let io_thread = loop {
                let threads = palanquin_rt::sys::process_threads(std::process::id()).unwrap();
                let t = threads.iter().find(|t| t.0 == "rt-io").map(|t| (t.1, t.2));
                if t == fifo9 || Instant::now() > deadline {
                    break t;
                }
                std::thread::sleep(Duration::from_millis(5));
            };
            assert_eq!(io_thread, fifo9, "{shape}: the IO thread");
            io.stop();
        }
        // Only the IO threads were raised.
        assert_eq!(palanquin_rt::sys::current_scheduling().unwrap(), before);
    }

    #[test]
    fn the_duration_and_sigterm_set_the_shutdown_flag() {
        let io = IoRuntime::start("test-sig-io", Receivers::Tasks, || {}).unwrap();
        let err = io
            .shutdown_on_signals(Some(-1.0), Arc::new(AtomicBool::new(false)))
            .unwrap_err();
        assert!(err.to_string().contains("duration"), "{err}");

        let timed = Arc::new(AtomicBool::new(false));
        io.shutdown_on_signals(Some(0.05), timed.clone()).unwrap();
        wait_for("the duration's end", || timed.load(Ordering::Relaxed));

        // Installed before the call returns: this SIGTERM sets the flag instead of ending the
        // test process.
        let signalled = Arc::new(AtomicBool::new(false));
        io.shutdown_on_signals(None, signalled.clone()).unwrap();
        let status = std::process::Command::new("kill")
            .args(["-TERM", &std::process::id().to_string()])
            .status()
            .expect("kill(1)");
        assert!(status.success());
        wait_for("SIGTERM", || signalled.load(Ordering::Relaxed));
        io.stop();
    }
}
