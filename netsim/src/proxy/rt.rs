//! Scheduling knobs of the release thread: minimal timer slack and, on request, SCHED_FIFO.
//!
//! These are the only two system calls std does not wrap; each is one libc call on the
//! calling thread with plain integer arguments, hence the local `unsafe` allowance.
#![allow(unsafe_code)]

/// Sets the calling thread's timer slack to 1 ns (Linux default: 50 us, which would make
/// every sleep up to 50 us late).
pub fn minimise_timer_slack() -> Result<(), String> {
    // SAFETY: prctl(PR_SET_TIMERSLACK, n) takes an integer and touches no memory of ours.
    let rc = unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong, 0, 0, 0) };
    if rc == 0 {
        Ok(())
    } else {
        Err(format!(
            "prctl(PR_SET_TIMERSLACK): {}",
            std::io::Error::last_os_error()
        ))
    }
}

/// Asks for SCHED_FIFO at `priority` (1-99) for the calling thread.
pub fn request_realtime(priority: i32) -> Result<(), String> {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: `param` is a valid, initialised sched_param that outlives the call; pid 0 is
    // the calling thread.
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if rc == 0 {
        Ok(())
    } else {
        Err(format!(
            "SCHED_FIFO priority {priority} refused: {} (needs root or CAP_SYS_NICE and an \
             RLIMIT_RTPRIO allowance); continuing with normal scheduling",
            std::io::Error::last_os_error()
        ))
    }
}
