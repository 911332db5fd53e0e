//! The loop runner: a dedicated OS thread per periodic loop.
//!
//! [`spawn_loop`] validates the configuration, starts the thread, waits for it
//! to apply its real-time request and returns a [`LoopHandle`] that already
//! knows the resulting [`RtStatus`]. The thread then sleeps to absolute
//! CLOCK_MONOTONIC deadlines (see [`crate::schedule`] for the grid and the
//! missed-deadline policy), calls the callback once per period and records
//! its timing.
//!
//! Statistics reach other threads without ever blocking the loop: the loop
//! records into its own [`LoopStats`] and, every `stats_interval_ns`, merges
//! them into a shared slot with `try_lock`; if a reader holds the slot, the
//! loop keeps its delta and tries again next tick. On exit the final merge
//! waits for the lock, so [`LoopHandle::join`] returns complete numbers.
//!
//! Stopping: [`LoopHandle::stop`] sets a flag the loop reads before each sleep
//! and after each wake, so it takes effect within one period; dropping the
//! handle stops and joins the thread.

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
    let status = status::apply(&config.name, &config.rt);
    // Allocate before the first tick (and before the caller may lock memory).
    let mut delta = LoopStats::new(config.name.clone(), config.period_ns);
    let publish_every = config.ticks_per_publish();
    if ready.send(status).is_err() {
        // The spawner is gone; nobody will read the results.
        return Ok(ExitReason::StopRequested);
    }
    drop(ready);

    let publish = |delta: &mut LoopStats, blocking: bool| {
        let guard = if blocking {
            Some(lock(&shared))
        } else {
            shared.try_lock().ok()
        };
        if let Some(mut g) = guard {
            g.merge(delta);
            delta.reset();
        }
    };

    let mut schedule = Schedule::new(
        sys::monotonic_now_ns().saturating_add(config.period_ns),
        config.period_ns,
    );
    let mut since_publish = 0u64;
    let exit = loop {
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
                return Err(LoopError::Sleep {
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
        delta.record(TickSample {
            wake_latency_ns: wake.latency_ns,
            compute_ns: end.saturating_sub(woke),
            missed: wake.tick.missed,
            woke_ns: woke,
        });
        match control {
            Ok(Control::Continue) => {}
            Ok(Control::Stop) => break Ok(ExitReason::CallbackStopped),
            Err(payload) => {
                publish(&mut delta, true);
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
            publish(&mut delta, false);
            if delta.ticks == 0 {
                since_publish = 0;
            }
        }
    };
    publish(&mut delta, true);
    exit
}
