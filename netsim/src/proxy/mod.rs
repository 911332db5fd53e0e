//! The `netsim` daemon: a thin IO shell around [`engine::Engine`].
//!
//! Threads:
//! - **IO** (tokio, current-thread runtime): one task per listen socket and per client
//!   session. A datagram from a client goes through the engine upstream and out of that
//!   client's own session socket to the target; a reply from the target comes back through
//!   the engine downstream and out of the listen socket to the client (NAT-like, so the
//!   target sees one source port per client).
//! - **Release**: sleeps on a condition variable to the earliest release deadline
//!   (CLOCK_MONOTONIC, timer slack minimised) and busy-waits the last `spin_us` before it,
//!   so delays are accurate well below tokio's 1 ms timer granularity. Copies already due at
//!   submit (no delay configured) are sent from the IO thread at once, skipping the wake-up.
//! - **Control** (optional): the HTTP/JSON API of [`api`].
//!
//! Sends use non-blocking std sockets shared with the tokio receivers (dup'ed descriptors);
//! a full socket buffer counts as a send error instead of blocking the release thread.

pub mod api;
pub mod client;
pub mod clock;
pub mod config;
pub mod engine;
pub mod rt;

use crate::pipe::Delivery;
use anyhow::Context;
use clock::Clock;
use config::{ProxyConfig, Way};
use engine::{Engine, RuleStats, Submitted};
use std::collections::HashMap;
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::Duration;

/// Where a copy goes: out of `socket` to `to`.
#[derive(Debug, Clone)]
pub struct Route {
    socket: Arc<UdpSocket>,
    to: SocketAddr,
}

/// State shared by the threads.
pub(crate) struct Shared {
    engine: Mutex<Engine<Route>>,
    wake: Condvar,
    /// Deadline the release thread is waiting for (`u64::MAX` when idle).
    armed_ns: AtomicU64,
    clock: Clock,
    shutdown: AtomicBool,
    spin_ns: u64,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, Engine<Route>> {
        // A panic elsewhere must not take the proxy down with poisoned-lock panics.
        self.engine.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Sends copies now and records their lateness.
    fn send_batch(&self, batch: Vec<(usize, Way, Delivery<Route>)>) {
        if batch.is_empty() {
            return;
        }
        let mut results = Vec::with_capacity(batch.len());
        for (rule, way, d) in &batch {
            let now = self.clock.now_ns();
            let ok = d.tag.socket.send_to(&d.payload, d.tag.to).is_ok();
            results.push((*rule, *way, now.saturating_sub(d.release_ns), ok));
        }
        let mut g = self.lock();
        for (rule, way, late, ok) in results {
            g.record_send(rule, way, late, ok);
        }
    }

    /// Sends copies flushed by a rule update or removal (they keep no rule to count in).
    fn send_flushed(&self, flushed: Vec<Delivery<Route>>) {
        for d in flushed {
            let _ = d.tag.socket.send_to(&d.payload, d.tag.to);
        }
    }

    /// Handles a received datagram: through the engine, then now or via the release thread.
    #[allow(clippy::too_many_arguments)]
    fn ingest(
        &self,
        link: usize,
        way: Way,
        src: SocketAddr,
        dst: SocketAddr,
        payload: Vec<u8>,
        tag: Route,
    ) {
        let now = self.clock.now_ns();
        let mut g = self.lock();
        match g.submit(now, link, way, src, dst, payload, tag) {
            Submitted::Forward(p, t) => {
                drop(g);
                let _ = t.socket.send_to(&p, t.to);
            }
            Submitted::Handled {
                next_release_ns: Some(t),
                ..
            } => {
                if t <= now {
                    let mut out = Vec::new();
                    g.poll_due(now, &mut out);
                    drop(g);
                    self.send_batch(out);
                } else if t < self.armed_ns.load(Ordering::Acquire) {
                    // Under the lock: the release thread is either waiting (and gets the
                    // notification) or will read the new deadline before it waits.
                    self.armed_ns.store(t, Ordering::Release);
                    self.wake.notify_one();
                }
            }
            Submitted::Handled {
                next_release_ns: None,
                ..
            } => {}
        }
    }
}

/// Options the configuration file does not carry.
#[derive(Debug, Clone, Copy, Default)]
pub struct StartOptions {
    /// Ask for SCHED_FIFO on the release thread (reported, not fatal, when refused).
    pub realtime: bool,
}

/// A running proxy. Dropping it shuts it down.
pub struct Proxy {
    shared: Arc<Shared>,
    links: Vec<(String, SocketAddr)>,
    control: Option<SocketAddr>,
    stop_io: Option<tokio::sync::watch::Sender<bool>>,
    threads: Vec<JoinHandle<()>>,
    /// Warnings from start-up (scheduling requests refused, ...).
    pub warnings: Vec<String>,
}

impl Proxy {
    /// Binds every socket, installs the configured rules (timelines count from now) and
    /// starts the threads.
    pub fn start(cfg: ProxyConfig, opts: StartOptions) -> anyhow::Result<Proxy> {
        cfg.validate()
            .map_err(|e| anyhow::anyhow!("configuration: {e}"))?;
        // Everything that can fail for a user's reason (ports taken, bad rules) happens
        // before any thread starts, so an error leaves nothing running.
        let mut bound = Vec::new();
        let mut listen_socks = Vec::new();
        for l in &cfg.links {
            let s = UdpSocket::bind(l.listen)
                .with_context(|| format!("link `{}`: bind {}", l.name, l.listen))?;
            s.set_nonblocking(true)?;
            let addr = s.local_addr()?;
            bound.push((l.clone(), addr));
            listen_socks.push(Arc::new(s));
        }
        let mut engine = Engine::new(cfg.seed, bound.clone());
        for r in &cfg.rules {
            engine
                .add(r.clone(), 0)
                .map_err(|e| anyhow::anyhow!("rule `{}`: {}", r.name, e.message))?;
        }
        let server = match cfg.control {
            Some(addr) => Some(
                tiny_http::Server::http(addr)
                    .map_err(|e| anyhow::anyhow!("control API: cannot listen on {addr}: {e}"))?,
            ),
            None => None,
        };
        let control = server.as_ref().and_then(|s| s.server_addr().to_ip());
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_io()
            .enable_time()
            .build()
            .context("building the IO runtime")?;
        let shared = Arc::new(Shared {
            engine: Mutex::new(engine),
            wake: Condvar::new(),
            armed_ns: AtomicU64::new(u64::MAX),
            // Time zero of the model (and of the configured rules' timelines) is now.
            clock: Clock::start(),
            shutdown: AtomicBool::new(false),
            spin_ns: cfg.spin_us.saturating_mul(1_000),
        });
        let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
        let mut proxy = Proxy {
            shared: shared.clone(),
            links: bound.iter().map(|(l, a)| (l.name.clone(), *a)).collect(),
            control,
            stop_io: Some(stop_tx),
            threads: Vec::new(),
            warnings: Vec::new(),
        };
        // From here on, an error drops `proxy`, which stops the threads already started.

        // Release thread.
        let (tx_warn, rx_warn) = std::sync::mpsc::channel();
        let sh = shared.clone();
        proxy.threads.push(
            std::thread::Builder::new()
                .name("netsim-release".into())
                .spawn(move || {
                    if let Err(e) = rt::minimise_timer_slack() {
                        let _ = tx_warn.send(e);
                    }
                    if opts.realtime
                        && let Err(e) = rt::request_realtime(50)
                    {
                        let _ = tx_warn.send(e);
                    }
                    drop(tx_warn);
                    release_loop(&sh);
                })
                .context("spawning the release thread")?,
        );
        proxy.warnings.extend(rx_warn.iter());

        // Control API.
        if let Some(server) = server {
            let sh = shared.clone();
            proxy.threads.push(
                std::thread::Builder::new()
                    .name("netsim-control".into())
                    .spawn(move || api::serve(server, sh))
                    .context("spawning the control thread")?,
            );
        }

        // IO thread.
        let io_links: Vec<_> = bound
            .iter()
            .zip(listen_socks)
            .enumerate()
            .map(|(i, ((l, _), s))| (i, l.target, s))
            .collect();
        let idle_ns = (cfg.session_idle_s * 1e9) as u64;
        let max_sessions = cfg.max_sessions;
        let sh = shared.clone();
        proxy.threads.push(
            std::thread::Builder::new()
                .name("netsim-io".into())
                .spawn(move || {
                    runtime.block_on(async move {
                        let mut tasks = Vec::new();
                        for (i, target, sock) in io_links {
                            tasks.push(tokio::spawn(listener(
                                sh.clone(),
                                i,
                                target,
                                sock,
                                idle_ns,
                                max_sessions,
                                stop_rx.clone(),
                            )));
                        }
                        for t in tasks {
                            let _ = t.await;
                        }
                    });
                })
                .context("spawning the IO thread")?,
        );
        Ok(proxy)
    }

    /// Bound listen address of link `name`.
    pub fn link_addr(&self, name: &str) -> Option<SocketAddr> {
        self.links.iter().find(|(n, _)| n == name).map(|(_, a)| *a)
    }

    /// Bound control API address.
    pub fn control_addr(&self) -> Option<SocketAddr> {
        self.control
    }

    /// Links with their counters.
    pub fn links(&self) -> Vec<engine::LinkView> {
        self.shared.lock().links()
    }

    /// Statistics of every rule.
    pub fn stats(&self) -> Vec<RuleStats> {
        self.shared.lock().stats()
    }

    /// Stops every thread and waits for them.
    pub fn shutdown(mut self) {
        self.stop();
    }

    fn stop(&mut self) {
        self.shared.shutdown.store(true, Ordering::SeqCst);
        {
            let _g = self.shared.lock();
            self.shared.wake.notify_all();
        }
        if let Some(tx) = self.stop_io.take() {
            let _ = tx.send(true);
        }
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

impl Drop for Proxy {
    fn drop(&mut self) {
        self.stop();
    }
}

fn release_loop(sh: &Shared) {
    let mut out = Vec::new();
    let mut g = sh.lock();
    while !sh.shutdown.load(Ordering::Relaxed) {
        let now = sh.clock.now_ns();
        g.poll_due(now, &mut out);
        if !out.is_empty() {
            drop(g);
            sh.send_batch(std::mem::take(&mut out));
            g = sh.lock();
            continue;
        }
        let next = g.next_release_ns().unwrap_or(u64::MAX);
        sh.armed_ns.store(next, Ordering::Release);
        if next == u64::MAX {
            // Idle: the timeout only bounds how long a shutdown can go unnoticed.
            g = sh
                .wake
                .wait_timeout(g, Duration::from_millis(200))
                .map_or_else(|e| e.into_inner().0, |r| r.0);
        } else if next > now + sh.spin_ns {
            let nap = Duration::from_nanos(next - now - sh.spin_ns);
            g = sh
                .wake
                .wait_timeout(g, nap)
                .map_or_else(|e| e.into_inner().0, |r| r.0);
        } else {
            // Close to the deadline: release the lock and spin; an earlier deadline set by
            // the IO thread meanwhile ends the spin sooner.
            drop(g);
            while sh.clock.now_ns() < sh.armed_ns.load(Ordering::Acquire) {
                std::hint::spin_loop();
            }
            g = sh.lock();
        }
    }
    sh.armed_ns.store(u64::MAX, Ordering::Release);
}

struct Session {
    route: Route,
    last_seen_ns: Arc<AtomicU64>,
    task: tokio::task::JoinHandle<()>,
}

async fn listener(
    sh: Arc<Shared>,
    link: usize,
    target: SocketAddr,
    sock: Arc<UdpSocket>,
    idle_ns: u64,
    max_sessions: usize,
    mut stop: tokio::sync::watch::Receiver<bool>,
) {
    let rx = match sock.try_clone().and_then(tokio::net::UdpSocket::from_std) {
        Ok(s) => s,
        Err(e) => {
            tracing::error!("link {link}: cannot register the listen socket: {e}");
            return;
        }
    };
    let mut sessions: HashMap<SocketAddr, Session> = HashMap::new();
    let mut buf = vec![0u8; 65_536];
    let mut sweep = tokio::time::interval(Duration::from_millis(500));
    loop {
        tokio::select! {
            r = rx.recv_from(&mut buf) => {
                let (n, client) = match r {
                    Ok(v) => v,
                    Err(e) => {
                        // Transient on UDP; the pause keeps a persistent error from spinning.
                        tracing::debug!("link {link}: recv: {e}");
                        tokio::time::sleep(Duration::from_millis(1)).await;
                        continue;
                    }
                };
                let now = sh.clock.now_ns();
                if !sessions.contains_key(&client) {
                    if sessions.len() >= max_sessions {
                        if let Some(c) = sh.lock().link_counters_mut(link) { c.sessions_refused += 1; }
                        continue;
                    }
                    match open_session(&sh, link, target, client, sock.clone(), stop.clone()) {
                        Ok(s) => { sessions.insert(client, s); }
                        Err(e) => { tracing::warn!("link {link}: session for {client}: {e}"); continue; }
                    }
                    if let Some(c) = sh.lock().link_counters_mut(link) { c.sessions = sessions.len() as u64; }
                }
                let Some(s) = sessions.get(&client) else { continue };
                s.last_seen_ns.store(now, Ordering::Relaxed);
                let route = s.route.clone();
                sh.ingest(link, Way::Upstream, client, target, buf[..n].to_vec(), route);
            }
            _ = sweep.tick() => {
                let now = sh.clock.now_ns();
                sessions.retain(|_, s| {
                    let keep = now.saturating_sub(s.last_seen_ns.load(Ordering::Relaxed)) < idle_ns;
                    if !keep { s.task.abort(); }
                    keep
                });
                if let Some(c) = sh.lock().link_counters_mut(link) { c.sessions = sessions.len() as u64; }
            }
            _ = stop.changed() => break,
        }
    }
    for (_, s) in sessions {
        s.task.abort();
    }
}

fn open_session(
    sh: &Arc<Shared>,
    link: usize,
    target: SocketAddr,
    client: SocketAddr,
    listen: Arc<UdpSocket>,
    mut stop: tokio::sync::watch::Receiver<bool>,
) -> std::io::Result<Session> {
    // Loopback targets get a loopback-only socket; others the unspecified address.
    let ip: std::net::IpAddr = match (target.ip().is_loopback(), target.is_ipv4()) {
        (true, true) => std::net::Ipv4Addr::LOCALHOST.into(),
        (true, false) => std::net::Ipv6Addr::LOCALHOST.into(),
        (false, true) => std::net::Ipv4Addr::UNSPECIFIED.into(),
        (false, false) => std::net::Ipv6Addr::UNSPECIFIED.into(),
    };
    let any = SocketAddr::new(ip, 0);
    let up = UdpSocket::bind(any)?;
    up.set_nonblocking(true)?;
    let rx = tokio::net::UdpSocket::from_std(up.try_clone()?)?;
    let up = Arc::new(up);
    let last_seen_ns = Arc::new(AtomicU64::new(sh.clock.now_ns()));
    let seen = last_seen_ns.clone();
    let back = Route {
        socket: listen,
        to: client,
    };
    let sh2 = sh.clone();
    let task = tokio::spawn(async move {
        let mut buf = vec![0u8; 65_536];
        loop {
            tokio::select! {
                r = rx.recv_from(&mut buf) => {
                    let (n, from) = match r {
                        Ok(v) => v,
                        Err(e) => {
                            tracing::debug!("link {link}: session recv: {e}");
                            tokio::time::sleep(Duration::from_millis(1)).await;
                            continue;
                        }
                    };
                    // Only the target's replies go back to the client.
                    if from != target { continue; }
                    seen.store(sh2.clock.now_ns(), Ordering::Relaxed);
                    sh2.ingest(link, Way::Downstream, target, client, buf[..n].to_vec(), back.clone());
                }
                _ = stop.changed() => break,
            }
        }
    });
    Ok(Session {
        route: Route {
            socket: up,
            to: target,
        },
        last_seen_ns,
        task,
    })
}
