//! A daemon's socket side around its [`IoRuntime`](super::IoRuntime): binding its ports
//! ([`bind`]), the counters its receivers keep ([`RxCounters`]: accepted, rejected, and every
//! rejection by reason, source and sender), and the send the loop thread
//! makes ([`send`]: seal one datagram, send it). The plant, arm-fw and robotd daemons share it.
//!
//! UDP send on a bound socket does not wait for the peer, so the loop thread sends directly (no
//! queue between the loop and the network); receiving waits, so it is a task on the daemon's
//! IO runtime ([`IoRuntime::receive`](super::IoRuntime::receive)), which feeds the loop with
//! latest values.
//!
//! Also here: the checks of the daemons' common flags ([`check_duration`], [`team_key`]), and
//! [`wait_for_end`], the wait of `palanquin run`'s launcher (signals, a time limit and a poll
//! of its children, on the calling thread).

use super::socket::SocketBuilder;
use crate::tally::RejectTally;
use crate::{MAX_DATAGRAM, Message, Reject, Sealer};
use std::io;
use std::net::{SocketAddr, UdpSocket};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

/// Binds `addr` (errors name the port's role); returns the receiving socket and a clone to
/// send from.
pub fn bind(role: &str, addr: SocketAddr) -> io::Result<(UdpSocket, UdpSocket)> {
    let named = |e: &dyn std::fmt::Display| io::Error::other(format!("{role} port {addr}: {e}"));
    let rx = SocketBuilder::new(addr)
        .build_std()
        .map_err(|e| named(&e))?;
    let tx = rx.try_clone().map_err(|e| named(&e))?;
    Ok((rx, tx))
}

/// Counters of one receiver, readable from any thread.
#[derive(Debug, Default)]
pub struct RxCounters {
    /// Datagrams accepted.
    pub accepted: AtomicU64,
    /// Datagrams rejected (bad MAC, replay, wrong sender, ...); by reason, source and sender
    /// in [`RxCounters::tally`].
    pub rejected: AtomicU64,
    /// Our own datagrams heard back where that is expected (a multicast group we send to and
    /// belong to: [`RxCounters::expecting_echoes`]); not rejections.
    pub echoes: AtomicU64,
    echoes_expected: bool,
    tally: Mutex<RejectTally>,
}

impl RxCounters {
    /// Counters of a receiver that hears its own datagrams back (a multicast group member
    /// with loopback on): an own echo is counted in `echoes`, not as a rejection.
    pub fn expecting_echoes() -> Self {
        RxCounters {
            echoes_expected: true,
            ..RxCounters::default()
        }
    }

    /// Counts one rejection of a datagram from `from` (`sender`: the member it is charged to).
    pub fn record_reject(&self, from: SocketAddr, sender: Option<u16>, reject: &Reject) {
        if self.echoes_expected && matches!(reject, Reject::OwnEcho) {
            self.echoes.fetch_add(1, Ordering::Relaxed);
            return;
        }
        self.rejected.fetch_add(1, Ordering::Relaxed);
        self.tally
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .record(from, sender, reject.reason());
    }

    /// A copy of the rejections so far by reason, source address and sender.
    pub fn tally(&self) -> RejectTally {
        self.tally.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }
}

/// Seals `msg` for `dest_id` at `now_ns` and sends it to `to`; false if it could not be sent
/// (the peer not listening yet is normal at start-up; a socket whose clone receives on an
/// [`IoRuntime`](super::IoRuntime) is non-blocking, so a full send buffer is a `false` too, not
/// a wait; the next period sends the newest value).
pub fn send(
    socket: &UdpSocket,
    sealer: &mut Sealer,
    now_ns: u64,
    dest_id: u16,
    msg: &Message,
    to: SocketAddr,
) -> bool {
    let mut buf = [0u8; MAX_DATAGRAM];
    match sealer.seal(now_ns, dest_id, msg, &mut buf) {
        Ok(n) => socket.send_to(&buf[..n], to).is_ok(),
        Err(_) => false,
    }
}

/// [`send`], with `sealed` seeing the sealed bytes before they go (a recorder's copy); returns
/// whether the socket took them. A message that does not seal is neither seen nor sent.
#[allow(clippy::too_many_arguments)]
pub fn send_seen(
    socket: &UdpSocket,
    sealer: &mut Sealer,
    now_ns: u64,
    dest_id: u16,
    msg: &Message,
    to: SocketAddr,
    sealed: impl FnOnce(&[u8]),
) -> bool {
    let mut buf = [0u8; MAX_DATAGRAM];
    match sealer.seal(now_ns, dest_id, msg, &mut buf) {
        Ok(n) => {
            sealed(&buf[..n]);
            socket.send_to(&buf[..n], to).is_ok()
        }
        Err(_) => false,
    }
}

/// Blocks until SIGINT, SIGTERM, `duration` seconds, or `finished()` (checked every `poll`):
/// `palanquin run`'s launcher, whose `finished` looks at its child processes from the calling
/// thread. Runs a tokio current-thread runtime on the calling thread for the signals and
/// timers, and drops it before returning. (The daemons end through
/// [`IoRuntime::shutdown_on_signals`](super::IoRuntime::shutdown_on_signals) on their IO
/// runtime instead.)
pub fn wait_for_end(
    poll: Duration,
    duration: Option<f64>,
    finished: impl Fn() -> bool,
) -> io::Result<()> {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    rt.block_on(async {
        let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())?;
        let deadline = duration.map(|d| tokio::time::Instant::now() + Duration::from_secs_f64(d));
        let mut tick = tokio::time::interval(poll);
        loop {
            tokio::select! {
                _ = tokio::signal::ctrl_c() => break,
                _ = term.recv() => break,
                _ = tick.tick() => {
                    if finished() || deadline.is_some_and(|d| tokio::time::Instant::now() >= d) {
                        break;
                    }
                }
            }
        }
        Ok(())
    })
}

/// A daemon's `--duration`, if given, is a positive finite number of seconds; the error says
/// what is wrong with it.
pub fn check_duration(duration: Option<f64>) -> Result<(), String> {
    match duration {
        Some(d) if !(d.is_finite() && d > 0.0) => Err(format!(
            "--duration {d}: must be a positive number of seconds"
        )),
        _ => Ok(()),
    }
}

/// The team key of a daemon: the `--key` file if given, else the configuration's `key_file`
/// (relative to the configuration `config`); errors name the key file.
pub fn team_key(
    config: &std::path::Path,
    key_file: &std::path::Path,
    flag: Option<&std::path::Path>,
) -> Result<crate::TeamKey, String> {
    let path = flag.map_or_else(|| relative_to(config, key_file), |k| k.to_path_buf());
    crate::TeamKey::load(&path).map_err(|e| format!("{}: {e}", path.display()))
}

/// `p` relative to the directory of the configuration `file` unless `p` is absolute (key files
/// named in a daemon's configuration).
pub fn relative_to(file: &std::path::Path, p: &std::path::Path) -> std::path::PathBuf {
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        file.parent().unwrap_or(std::path::Path::new(".")).join(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_and_key_files_are_checked_with_errors_that_name_them() {
        assert!(check_duration(None).is_ok());
        assert!(check_duration(Some(1.5)).is_ok());
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let e = check_duration(Some(bad)).unwrap_err();
            assert!(e.starts_with("--duration"), "{e}");
        }
        let e = team_key(
            std::path::Path::new("/nonexistent/robotd.toml"),
            std::path::Path::new("team.key"),
            None,
        )
        .unwrap_err();
        assert!(
            e.contains("/nonexistent/team.key"),
            "relative to the config: {e}"
        );
        let e = team_key(
            std::path::Path::new("/nonexistent/robotd.toml"),
            std::path::Path::new("team.key"),
            Some(std::path::Path::new("/elsewhere/k")),
        )
        .unwrap_err();
        assert!(e.contains("/elsewhere/k"), "--key wins: {e}");
    }
}
