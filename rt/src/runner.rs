//! The loop runner: a dedicated OS thread per periodic loop.
//!
//! [`spawn_loop`] validates the configuration, starts the thread, waits for it
//! to apply its real-time request and returns a [`LoopHandle`] that already
//! knows the resulting [`RtStatus`]. The thread then sleeps to absolute
//! CLOCK_MONOTONIC deadlines (see [`crate::schedule`] for the grid and the
//! missed-deadline policy), calls the callback once per period and records
//! its timing.
//!
//! Statistics reach other threads without ever blocking the loop: each tick
//! appends its [`TickSample`] to a preallocated buffer and, every
//! `stats_interval_ns`, the loop `try_lock`s the shared [`LoopStats`] and
//! records the buffered samples into it (~25 ns each, so publishing 100 ticks
//! costs a few µs; merging whole histograms would cost ~75 µs). If a reader
//! holds the slot, the loop keeps buffering and tries again next tick; should
//! the buffer fill up, it is folded into a private [`LoopStats`] that is merged
//! at the next successful publish. On exit the final publish waits for the
//! lock, so [`LoopHandle::join`] returns complete numbers.
//!
//! Stopping: [`LoopHandle::stop`] sets a flag the loop reads before each sleep
//! and after each wake, so it takes effect within one period; dropping the
//! handle stops and joins the thread. A callback that never returns therefore
//! blocks `join` and drop: callbacks must be bounded (they are control steps).
//!
//! A panic in the callback is caught, ends the loop and is returned by
//! [`LoopHandle::join`] as [`LoopError::Panicked`] with the statistics so far.

use std::panic::{self, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, mpsc};
use std::thread::{self, JoinHandle};

use crate::config::{ConfigError, LoopConfig};
use crate::schedule::{Control, Schedule, Tick};
use crate::stats::{LoopStats, TickSample};
use crate::status::{self, RtStatus};
use crate::sys;

/// Why a loop could not be started.
#[derive(Debug, thiserror::Error)]
pub enum SpawnError {
    /// The configuration was refused.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The OS could not create the thread.
    #[error("loop {name:?}: cannot start its thread: {source}")]
    Thread {
        /// Loop name.
        name: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// The thread ended before reporting its real-time status.
    #[error("loop {name:?}: its thread died during real-time setup")]
    SetupDied {
        /// Loop name.
        name: String,
    },
}

/// How a loop ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExitReason {
    /// The callback returned [`Control::Stop`].
    CallbackStopped,
    /// [`LoopHandle::stop`] was called (or the handle dropped).
    StopRequested,
}

/// Why a loop ended abnormally.
#[derive(Debug, thiserror::Error)]
pub enum LoopError {
    /// The callback panicked; the statistics up to then are kept.
    #[error("loop {name:?}: callback panicked at tick {tick}: {message}")]
    Panicked {
        /// Loop name.
        name: String,
        /// Index of the tick whose callback panicked.
        tick: u64,
        /// The panic message.
        message: String,
        /// Statistics up to the panic.
        stats: Box<LoopStats>,
    },
    /// `clock_nanosleep` failed (cannot happen with valid deadlines).
    #[error("loop {name:?}: {error}")]
    Sleep {
        /// Loop name.
        name: String,
        /// The OS error.
        error: sys::Errno,
    },
    /// The thread ended without a result (panicked outside the callback).
    #[error("loop {name:?}: its thread ended abnormally")]
    ThreadLost {
        /// Loop name.
        name: String,
    },
}

/// What a finished loop leaves behind.
#[derive(Debug)]
pub struct LoopSummary {
    /// How it ended.
    pub exit: ExitReason,
    /// Its real-time status.
    pub status: RtStatus,
    /// Its complete statistics.
    pub stats: LoopStats,
}

type ThreadResult = Result<ExitReason, LoopError>;

/// Handle to a running loop. Dropping it stops and joins the loop.
#[derive(Debug)]
pub struct LoopHandle {
    name: String,
    stop: Arc<AtomicBool>,
    shared: Arc<Mutex<LoopStats>>,
    status: RtStatus,
    thread: Option<JoinHandle<ThreadResult>>,
}

fn lock(m: &Mutex<LoopStats>) -> MutexGuard<'_, LoopStats> {
    // The loop never panics while holding the lock (merging cannot panic);
    // even so, statistics stay readable after a poisoned lock.
    m.lock().unwrap_or_else(|p| p.into_inner())
}

impl LoopHandle {
    /// The loop's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// What the loop asked for, what it got and why. Print or log it.
    pub fn rt_status(&self) -> &RtStatus {
        &self.status
    }

    /// Asks the loop to stop; it does so within one period. Does not wait.
    pub fn stop(&self) {
        self.stop.store(true, Ordering::Release);
    }

    /// True once the loop thread has ended.
    pub fn is_finished(&self) -> bool {
        self.thread.as_ref().is_none_or(|t| t.is_finished())
    }

    /// A snapshot of the statistics as last published by the loop (at most
    /// `stats_interval_ns` old while it runs; complete once it has ended).
    /// Blocks only this caller, briefly; never the loop.
    pub fn stats(&self) -> LoopStats {
        lock(&self.shared).clone()
    }

    /// Waits for the loop to end (call [`stop`](Self::stop) first, or let the
    /// callback return [`Control::Stop`]) and returns its summary.
    pub fn join(mut self) -> Result<LoopSummary, LoopError> {
        let result = match self.thread.take() {
            Some(t) => t.join().unwrap_or_else(|_| {
                Err(LoopError::ThreadLost {
                    name: self.name.clone(),
                })
            }),
            None => Err(LoopError::ThreadLost {
                name: self.name.clone(),
            }),
        };
        let exit = result?;
        Ok(LoopSummary {
            exit,
            status: self.status.clone(),
            stats: lock(&self.shared).clone(),
        })
    }

    /// Stops the loop, waits for it and reports its timing (`None` if its thread was lost):
    /// how every daemon ends its loop.
    pub fn finish(self) -> Option<crate::TimingReport> {
        self.stop();
        self.join()
            .ok()
            .map(|s| crate::TimingReport::from_stats(&s.stats))
    }
}

impl Drop for LoopHandle {
    fn drop(&mut self) {
        self.stop();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Starts `callback` as a periodic loop on its own thread.
///
/// The first deadline is one period after the thread finished its real-time
/// setup. Returns once the real-time request has been applied, so
/// [`LoopHandle::rt_status`] is final.
pub fn spawn_loop<F>(config: LoopConfig, callback: F) -> Result<LoopHandle, SpawnError>
where
    F: FnMut(Tick) -> Control + Send + 'static,
{
    config.validate()?;
    let stop = Arc::new(AtomicBool::new(false));
    let shared = Arc::new(Mutex::new(LoopStats::new(
        config.name.clone(),
        config.period_ns,
    )));
    let (ready_tx, ready_rx) = mpsc::sync_channel::<RtStatus>(1);
    let name = config.name.clone();
    // Linux limits thread names to 15 bytes; cut on a char boundary.
    let mut thread_name = String::new();
    for c in name.chars() {
        if thread_name.len() + c.len_utf8() > 15 {
            break;
        }
        thread_name.push(c);
    }
    let thread = {
        let stop = Arc::clone(&stop);
        let shared = Arc::clone(&shared);
        thread::Builder::new()
            .name(thread_name)
            .spawn(move || run(config, callback, stop, shared, ready_tx))
            .map_err(|source| SpawnError::Thread {
                name: name.clone(),
                source,
            })?
    };
    match ready_rx.recv() {
        Ok(status) => Ok(LoopHandle {
            name,
            stop,
            shared,
            status,
            thread: Some(thread),
        }),
        Err(_) => {
            let _ = thread.join();
            Err(SpawnError::SetupDied { name })
        }
    }
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "non-string panic payload".into()
    }
}

/// The loop thread's body.
fn run<F>(
    config: LoopConfig,
    mut callback: F,
    stop: Arc<AtomicBool>,
    shared: Arc<Mutex<LoopStats>>,
    ready: mpsc::SyncSender<RtStatus>,
) -> ThreadResult
where
    F: FnMut(Tick) -> Control,
{
    // `_hold` keeps the PM QoS request until the loop thread ends.
    let (status, _hold) = status::apply(&config.name, &config.rt);
    // Allocate before the first tick, so the loop itself never allocates.
    let mut pending = Pending {
        samples: Vec::with_capacity(PENDING_CAPACITY),
        overflow: LoopStats::new(config.name.clone(), config.period_ns),
    };
    let publish_every = config.ticks_per_publish().min(PENDING_CAPACITY as u64);
    if ready.send(status).is_err() {
        // The spawner is gone; nobody will read the results.
        return Ok(ExitReason::StopRequested);
    }
    drop(ready);

    let publish = |pending: &mut Pending, blocking: bool| {
        let guard = if blocking {
            Some(lock(&shared))
        } else {
            shared.try_lock().ok()
        };
        if let Some(mut g) = guard {
            pending.drain_into(&mut g);
        }
    };

    let mut schedule = Schedule::new(
        sys::monotonic_now_ns().saturating_add(config.period_ns),
        config.period_ns,
    );
    let mut since_publish = 0u64;
    let exit = 'ticks: loop {
        if stop.load(Ordering::Acquire) {
            break Ok(ExitReason::StopRequested);
        }
        let target = schedule.target_ns();
        if let Err(error) = sys::sleep_until_ns(target) {
            break Err(LoopError::Sleep {
                name: config.name.clone(),
                error,
            });
        }
        let mut woke = sys::monotonic_now_ns();
        // Absolute sleeps do not return early; if one ever did, the tick is
        // still served at the deadline, not before it.
        while woke < target {
            if let Err(error) = sys::sleep_until_ns(target) {
                break 'ticks Err(LoopError::Sleep {
                    name: config.name.clone(),
                    error,
                });
            }
            woke = sys::monotonic_now_ns();
        }
        if stop.load(Ordering::Acquire) {
            break Ok(ExitReason::StopRequested);
        }
        let wake = schedule.on_wake(woke);
        let control = panic::catch_unwind(AssertUnwindSafe(|| callback(wake.tick)));
        let end = sys::monotonic_now_ns();
        pending.push(TickSample {
            wake_latency_ns: wake.latency_ns,
            compute_ns: end.saturating_sub(woke),
            missed: wake.tick.missed,
            woke_ns: woke,
        });
        match control {
            Ok(Control::Continue) => {}
            Ok(Control::Stop) => break Ok(ExitReason::CallbackStopped),
            Err(payload) => {
                publish(&mut pending, true);
                return Err(LoopError::Panicked {
                    name: config.name.clone(),
                    tick: wake.tick.index,
                    message: panic_message(payload.as_ref()),
                    stats: Box::new(lock(&shared).clone()),
                });
            }
        }
        since_publish += 1;
        if since_publish >= publish_every {
            publish(&mut pending, false);
            if pending.is_empty() {
                since_publish = 0;
            }
        }
    };
    publish(&mut pending, true);
    exit
}

/// Samples buffered between publications (32 B each; 128 KiB in all).
const PENDING_CAPACITY: usize = 4096;

/// Ticks measured but not yet published.
struct Pending {
    /// Newest samples, in order.
    samples: Vec<TickSample>,
    /// Older samples folded in when `samples` filled up (readers were slow).
    overflow: LoopStats,
}

impl Pending {
    fn push(&mut self, s: TickSample) {
        if self.samples.len() == self.samples.capacity() {
            for old in self.samples.drain(..) {
                self.overflow.record(old);
            }
        }
        self.samples.push(s);
    }

    fn is_empty(&self) -> bool {
        self.samples.is_empty() && self.overflow.ticks == 0
    }

    /// Moves everything into `shared`, oldest first.
    fn drain_into(&mut self, shared: &mut LoopStats) {
        if self.overflow.ticks > 0 {
            shared.merge(&self.overflow);
            self.overflow.reset();
        }
        for s in self.samples.drain(..) {
            shared.record(s);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pending_overflow_keeps_every_sample_in_order() {
        let mut direct = LoopStats::new("p", 1_000);
        let mut shared = LoopStats::new("p", 1_000);
        let mut pending = Pending {
            samples: Vec::with_capacity(8),
            overflow: LoopStats::new("p", 1_000),
        };
        for i in 0..29u64 {
            let s = TickSample {
                wake_latency_ns: i * 11 + 1,
                compute_ns: i + 1,
                missed: i % 5,
                woke_ns: 1_000 * i,
            };
            direct.record(s);
            pending.push(s);
            // Readers keep the slot busy except every 13th tick.
            if i % 13 == 12 {
                pending.drain_into(&mut shared);
                assert!(pending.is_empty());
            }
        }
        pending.drain_into(&mut shared);
        assert_eq!(shared.ticks, direct.ticks);
        assert_eq!(shared.missed, direct.missed);
        assert_eq!(shared.first_woke_ns, direct.first_woke_ns);
        assert_eq!(shared.last_woke_ns, direct.last_woke_ns);
        assert_eq!(shared.woke_intervals, direct.woke_intervals);
        assert_eq!(shared.woke_interval_sum_ns, direct.woke_interval_sum_ns);
        assert_eq!(shared.wake_latency_ns, direct.wake_latency_ns);
        assert_eq!(shared.compute_ns, direct.compute_ns);
        assert_eq!(shared.missed_per_overrun, direct.missed_per_overrun);
        assert!(pending.samples.capacity() == 8, "never reallocates");
    }
}
