//! Real-time scheduling of a daemon's IO thread: the one that runs the socket receivers feeding
//! its loop (palanquin-proto's `link::IoRuntime`).
//!
//! A receiver left at SCHED_OTHER while its loop runs SCHED_FIFO waits behind every normal
//! task on a busy machine: `palanquin bench` measured the bus's one-way p99 under two load
//! workers at 1693 µs with SCHED_OTHER receivers and 88 µs with SCHED_FIFO ones. So under
//! `--rt` a receiver runs SCHED_FIFO **one priority below its loop** (never below 1): the loop
//! still preempts it, so a flood of datagrams cannot hold the loop off its deadline. Nothing
//! process-wide is asked for (the loop already locks memory), and a refusal is said on stderr
//! with the kernel's reason, never silent and never fatal.

use crate::config::RtRequest;
use crate::status::{RtStatus, apply};

/// The request of an IO thread serving a loop that asked for `loop_request`: SCHED_FIFO one
/// below the loop's priority (at least 1), or nothing when the loop asked for no SCHED_FIFO.
pub fn io_request(loop_request: &RtRequest) -> Option<RtRequest> {
    let p = loop_request.fifo_priority?;
    Some(RtRequest {
        fifo_priority: Some(p.saturating_sub(1).max(1)),
        lock_memory: false,
        cpu: None,
        cpu_dma_latency_us: None,
    })
}

/// Applies [`io_request`] to the calling thread; `None` when there was nothing to ask for.
pub fn apply_io(name: &str, loop_request: &RtRequest) -> Option<RtStatus> {
    let request = io_request(loop_request)?;
    Some(apply(name, &request).0)
}

/// The start hook of a daemon's IO threads (`palanquin_proto::link::IoRuntime::start` runs it
/// first on each of them): [`apply_io`], printing `"{daemon}: {status}"` on stderr when something
/// was refused.
pub fn io_thread_setup(
    daemon: &str,
    thread: &str,
    loop_request: &RtRequest,
) -> impl Fn() + Send + Sync + use<> {
    let (daemon, thread, request) = (daemon.to_string(), thread.to_string(), loop_request.clone());
    move || {
        if let Some(status) = apply_io(&thread, &request)
            && !status.fully_granted()
        {
            eprintln!("{daemon}: {}", status.summary_line());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sys::{Policy, current_scheduling};

    #[test]
    fn io_threads_run_one_below_their_loop_and_not_without_one() {
        assert_eq!(io_request(&RtRequest::default()), None);
        let r = io_request(&RtRequest::fifo(80)).expect("a request");
        assert_eq!(r.fifo_priority, Some(79));
        assert!(!r.lock_memory && r.cpu.is_none() && r.cpu_dma_latency_us.is_none());
        assert_eq!(
            io_request(&RtRequest::fifo(1)).unwrap().fifo_priority,
            Some(1)
        );
    }

    #[test]
    fn the_hook_sets_the_policy_of_its_own_thread_only() {
        let before = current_scheduling().expect("scheduling");
        let inside = std::thread::spawn(|| {
            io_thread_setup("test", "rx-test", &RtRequest::fifo(10))();
            current_scheduling().expect("scheduling")
        })
        .join()
        .expect("thread");
        assert_eq!(current_scheduling().expect("scheduling"), before);
        // Granted where the process may use SCHED_FIFO (root here); otherwise refused and
        // the thread keeps its policy. The probe runs on a thread of its own.
        let allowed = std::thread::spawn(|| {
            apply_io("probe", &RtRequest::fifo(10)).is_some_and(|s| s.fully_granted())
        })
        .join()
        .expect("probe");
        if allowed {
            assert_eq!(inside, (Policy::Fifo, 9));
        } else {
            assert_eq!(inside, before);
        }
    }
}
