//! A daemon's socket side, on std sockets and threads: one blocking receiver thread per bound
//! port that verifies every datagram ([`Subscriber`]) and hands accepted ones to a callback
//! (which publishes the newest value to the control loop's thread); a sender that seals and
//! sends one datagram. The plant, arm-fw and robotd daemons share it.
//!
//! UDP send on a bound socket does not wait for the peer, so the loop thread sends directly
//! (no queue between the loop and the network); receiving blocks, so it has its own thread.
//!
//! tokio has one job here: [`wait_for_end`] builds a current-thread runtime on the caller's
//! (main) thread to wait for SIGINT or SIGTERM (`tokio::signal`), the `--duration` deadline
//! and the poll timer at once. No datagram and no control loop ever runs on it.

use super::socket::SocketBuilder;
use super::subscriber::{Event, Subscriber};
use crate::{Accepted, Clock, MAX_DATAGRAM, Message, Sealer, Verifier};
use std::io;
use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

/// How often a receiver thread looks at the stop flag when nothing arrives.
const POLL: Duration = Duration::from_millis(50);

/// Binds `addr` (errors name the port's role); returns the receiving socket and a clone to
/// send from.
pub fn bind(role: &str, addr: SocketAddr) -> io::Result<(UdpSocket, UdpSocket)> {
    let named = |e: &dyn std::fmt::Display| io::Error::other(format!("{role} port {addr}: {e}"));
    let rx = SocketBuilder::new(addr)
        .read_timeout(Some(POLL))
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
    /// Datagrams rejected (bad MAC, replay, wrong sender, ...).
    pub rejected: AtomicU64,
}

/// Starts a receiver thread on `socket` until `stop` is set.
pub fn spawn_receiver<C, F>(
    name: &str,
    socket: UdpSocket,
    verifier: Verifier,
    clock: C,
    stop: Arc<AtomicBool>,
    counters: Arc<RxCounters>,
    on_accept: F,
) -> io::Result<JoinHandle<()>>
where
    C: Clock + Send + 'static,
    F: FnMut(SocketAddr, &Accepted) + Send + 'static,
{
    spawn_receiver_with(
        name,
        socket,
        verifier,
        clock,
        stop,
        counters,
        || {},
        on_accept,
    )
}

/// [`spawn_receiver`], running `on_start` first on the new thread (a daemon under `--rt`
/// raises the thread's scheduling there: palanquin-rt's `io_thread_setup`).
#[allow(clippy::too_many_arguments)]
pub fn spawn_receiver_with<C, S, F>(
    name: &str,
    socket: UdpSocket,
    verifier: Verifier,
    clock: C,
    stop: Arc<AtomicBool>,
    counters: Arc<RxCounters>,
    on_start: S,
    mut on_accept: F,
) -> io::Result<JoinHandle<()>>
where
    C: Clock + Send + 'static,
    S: FnOnce() + Send + 'static,
    F: FnMut(SocketAddr, &Accepted) + Send + 'static,
{
    let mut sub = Subscriber::new(socket, verifier, clock);
    let thread_name = format!("rx-{name}");
    std::thread::Builder::new()
        .name(thread_name.chars().take(15).collect())
        .spawn(move || {
            on_start();
            while !stop.load(Ordering::Relaxed) {
                match sub.recv() {
                    Ok(Some(Event::Accepted { from, accepted })) => {
                        counters.accepted.fetch_add(1, Ordering::Relaxed);
                        on_accept(from, &accepted);
                    }
                    Ok(Some(Event::Rejected { .. })) => {
                        counters.rejected.fetch_add(1, Ordering::Relaxed);
                    }
                    Ok(None) => {}
                    // ICMP port-unreachable from an earlier send and the like: keep serving.
                    Err(_) => std::thread::sleep(POLL),
                }
            }
        })
        .map_err(|e| io::Error::other(format!("receiver thread {name}: {e}")))
}

/// Seals `msg` for `dest_id` at `now_ns` and sends it to `to`; false if it could not be sent
/// (the peer not listening yet is normal at start-up; the next period sends the newest value).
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

/// Blocks until SIGINT, SIGTERM, `duration` seconds, or `finished()` (checked every `poll`):
/// the daemons' main thread, while their loops run on their own threads. Runs a tokio
/// current-thread runtime on the calling thread for the signals and timers, and drops it
/// before returning.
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
