//! Real-time periodic loops for the palanquin daemons (Linux only).
//!
//! Every control loop of a daemon (plant physics, arm-fw, robotd) runs on its
//! own OS thread started by [`spawn_loop`]. The crate guarantees:
//! - **Absolute deadlines** on CLOCK_MONOTONIC (`clock_nanosleep` with
//!   `TIMER_ABSTIME`) on a fixed grid `start + k * period`: no drift; a late
//!   wake-up skips the deadlines that already passed instead of bursting
//!   ([`schedule`] documents the policy).
//! - **Minimal timer slack** (1 ns) on every loop thread; on request
//!   SCHED_FIFO, `mlockall`, CPU pinning and a `/dev/cpu_dma_latency` hold
//!   ([`pm_qos`]). A refused request never fails the
//!   loop and is never silent: [`RtStatus`] says what was asked, what the
//!   kernel gave and why (errno plus a hint naming the missing limit or
//!   capability).
//! - **Measured timing**: wake latency, compute time and missed deadlines in
//!   hdrhistogram histograms (1 ns to 60 s, 3 significant digits), readable
//!   from any thread without ever blocking the loop; summarised as a
//!   serialisable [`TimingReport`] and compared against Debian's cyclictest
//!   ([`cyclictest`]).
//! - **Latest-value handoff** ([`mod@latest`]): a loop and the daemon's other
//!   threads (its IO thread: palanquin-proto's `link::IoRuntime`, whose
//!   socket receivers publish, raised by [`io_thread_setup`] under `--rt`)
//!   exchange the newest value with its sequence number and age; no side
//!   blocks, nothing queues.
//! - **Test capabilities** ([`capability`]): a test that needs root, cyclictest,
//!   SCHED_FIFO, IPv6 or network namespaces and finds none skips visibly, and
//!   fails in CI.
//!
//! All `unsafe` code (the libc calls) lives in [`sys`].
//!
//! # Example
//!
//! A 1 kHz loop reading the newest command from another thread:
//!
//! ```
//! use palanquin_rt::{
//!     Control, LoopConfig, RtRequest, TimingReport, latest, monotonic_now_ns, spawn_loop,
//! };
//!
//! let (mut cmd_tx, mut cmd_rx) = latest::<[f64; 3]>();
//! cmd_tx.publish([0.1, 0.0, 0.0], monotonic_now_ns()); // e.g. from a receiver thread
//!
//! // With `--rt` a daemon would use `.with_rt(RtRequest::fifo(80))`.
//! let cfg = LoopConfig::new("example", 1_000_000).with_rt(RtRequest::default());
//! let handle = spawn_loop(cfg, move |tick| {
//!     let cmd = cmd_rx.latest().expect("published above");
//!     assert_eq!(cmd.value[0], 0.1);
//!     if tick.index == 9 { Control::Stop } else { Control::Continue }
//! })?;
//! eprintln!("{}", handle.rt_status()); // what was asked, what was got, why
//! let summary = handle.join()?;
//! assert_eq!(summary.stats.ticks, 10);
//! println!("{}", TimingReport::from_stats(&summary.stats));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#[cfg(not(target_os = "linux"))]
compile_error!(
    "palanquin-rt supports Linux only: it needs clock_nanosleep(TIMER_ABSTIME), \
     prctl(PR_SET_TIMERSLACK), SCHED_FIFO and mlockall"
);

pub mod capability;
pub mod config;
pub mod cyclictest;
pub mod io_thread;
pub mod latest;
pub mod pm_qos;
pub mod report;
pub mod runner;
pub mod schedule;
pub mod stats;
pub mod status;
pub mod sys;

pub use config::{ConfigError, LoopConfig, RtRequest};
pub use cyclictest::{
    CyclictestConfig, CyclictestError, CyclictestSamples, run_cyclictest, run_cyclictest_samples,
};
pub use io_thread::{apply_io, io_request, io_thread_setup};
pub use latest::{LatestReader, LatestWriter, Publish, Sample, latest};
pub use report::{Comparison, Distribution, Source, TimingReport};
pub use runner::{ExitReason, LoopError, LoopHandle, LoopSummary, SpawnError, spawn_loop};
pub use schedule::{Control, Tick};
pub use stats::{LoopStats, TickSample};
pub use status::{Denial, Grant, Observed, RtHold, RtStatus};
pub use sys::{Policy, monotonic_now_ns};
