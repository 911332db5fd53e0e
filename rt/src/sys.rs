//! Thin, safe wrappers around the Linux calls a real-time loop needs.
//!
//! This is the only module of the crate with `unsafe` code. Every function is a
//! direct call into libc with plain-value arguments; errors come back as
//! [`Errno`] values, never as panics. Nothing here keeps state.
#![allow(unsafe_code)]

use std::fmt;

/// A raw OS error number (`errno`) with the name of the call that returned it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Errno {
    /// The libc function that failed.
    pub call: &'static str,
    /// The error number it reported.
    pub errno: i32,
}

impl Errno {
    /// Symbolic name of the error number (`EPERM`, ...), or `E?` for others.
    pub fn name(&self) -> &'static str {
        errno_name(self.errno)
    }

    /// The C library's description of the error number.
    pub fn description(&self) -> String {
        let text = std::io::Error::from_raw_os_error(self.errno).to_string();
        // std appends " (os error N)"; the name already identifies it.
        match text.find(" (os error") {
            Some(cut) => text[..cut].to_string(),
            None => text,
        }
    }
}

impl fmt::Display for Errno {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {} ({})", self.call, self.name(), self.description())
    }
}

/// Symbolic name of the error numbers these calls can return.
pub fn errno_name(errno: i32) -> &'static str {
    match errno {
        libc::EPERM => "EPERM",
        libc::EINVAL => "EINVAL",
        libc::ENOMEM => "ENOMEM",
        libc::ESRCH => "ESRCH",
        libc::EAGAIN => "EAGAIN",
        libc::EFAULT => "EFAULT",
        libc::EINTR => "EINTR",
        libc::ENOTSUP => "ENOTSUP",
        libc::EACCES => "EACCES",
        libc::ENOENT => "ENOENT",
        _ => "E?",
    }
}

fn last_errno(call: &'static str) -> Errno {
    Errno {
        call,
        errno: std::io::Error::last_os_error().raw_os_error().unwrap_or(0),
    }
}

/// Nanoseconds per second.
const NS_PER_S: u64 = 1_000_000_000;

fn timespec_from_ns(ns: u64) -> libc::timespec {
    libc::timespec {
        // u64 ns / 1e9 fits in i64 (at most ~1.8e10 s).
        tv_sec: (ns / NS_PER_S) as libc::time_t,
        tv_nsec: (ns % NS_PER_S) as libc::c_long,
    }
}

/// The current time on CLOCK_MONOTONIC, in nanoseconds.
pub fn monotonic_now_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec owned by this frame;
    // CLOCK_MONOTONIC is always supported on Linux, so the call cannot fail.
    unsafe {
        libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts);
    }
    // CLOCK_MONOTONIC never goes negative.
    (ts.tv_sec as u64)
        .saturating_mul(NS_PER_S)
        .saturating_add(ts.tv_nsec as u64)
}

/// Sleeps until CLOCK_MONOTONIC reaches `deadline_ns` (an absolute time).
///
/// Returns at once when the deadline has already passed. Interruptions by
/// signals (EINTR) resume the same absolute sleep, so the wake time does not
/// drift.
pub fn sleep_until_ns(deadline_ns: u64) -> Result<(), Errno> {
    let ts = timespec_from_ns(deadline_ns);
    loop {
        // SAFETY: `ts` is a valid timespec; with TIMER_ABSTIME the remainder
        // pointer is unused and may be null.
        let rc = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        match rc {
            0 => return Ok(()),
            libc::EINTR => continue,
            errno => {
                return Err(Errno {
                    call: "clock_nanosleep",
                    errno,
                });
            }
        }
    }
}

/// Sets the calling thread's timer slack (the kernel's allowed lateness for
/// coalescing timers), in nanoseconds.
pub fn set_timer_slack_ns(slack_ns: u64) -> Result<(), Errno> {
    // SAFETY: PR_SET_TIMERSLACK takes one unsigned long by value.
    let rc = unsafe {
        libc::prctl(
            libc::PR_SET_TIMERSLACK,
            slack_ns as libc::c_ulong,
            0 as libc::c_ulong,
            0 as libc::c_ulong,
            0 as libc::c_ulong,
        )
    };
    if rc == -1 {
        Err(last_errno("prctl(PR_SET_TIMERSLACK)"))
    } else {
        Ok(())
    }
}

/// The calling thread's timer slack in nanoseconds.
pub fn timer_slack_ns() -> Result<u64, Errno> {
    // SAFETY: PR_GET_TIMERSLACK takes no pointer arguments; it returns the value.
    let rc = unsafe {
        libc::prctl(
            libc::PR_GET_TIMERSLACK,
            0 as libc::c_ulong,
            0 as libc::c_ulong,
            0 as libc::c_ulong,
            0 as libc::c_ulong,
        )
    };
    if rc < 0 {
        Err(last_errno("prctl(PR_GET_TIMERSLACK)"))
    } else {
        Ok(rc as u64)
    }
}

/// Scheduling policy of a thread, as the kernel reports it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Policy {
    /// SCHED_OTHER, the default time-sharing policy.
    Other,
    /// SCHED_FIFO, fixed-priority real-time.
    Fifo,
    /// SCHED_RR, round-robin real-time.
    RoundRobin,
    /// SCHED_BATCH.
    Batch,
    /// SCHED_IDLE.
    Idle,
    /// Any other value (e.g. SCHED_DEADLINE).
    Unknown(i32),
}

impl fmt::Display for Policy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Policy::Other => f.write_str("SCHED_OTHER"),
            Policy::Fifo => f.write_str("SCHED_FIFO"),
            Policy::RoundRobin => f.write_str("SCHED_RR"),
            Policy::Batch => f.write_str("SCHED_BATCH"),
            Policy::Idle => f.write_str("SCHED_IDLE"),
            Policy::Unknown(n) => write!(f, "policy {n}"),
        }
    }
}

fn policy_from_raw(raw: i32) -> Policy {
    match raw {
        libc::SCHED_OTHER => Policy::Other,
        libc::SCHED_FIFO => Policy::Fifo,
        libc::SCHED_RR => Policy::RoundRobin,
        libc::SCHED_BATCH => Policy::Batch,
        libc::SCHED_IDLE => Policy::Idle,
        other => Policy::Unknown(other),
    }
}

/// The calling thread's scheduling policy and static priority.
pub fn current_scheduling() -> Result<(Policy, i32), Errno> {
    let mut policy: libc::c_int = 0;
    let mut param = libc::sched_param { sched_priority: 0 };
    // SAFETY: both out-pointers are valid and writable; pthread_self() is
    // always a valid handle for the calling thread.
    let rc = unsafe { libc::pthread_getschedparam(libc::pthread_self(), &mut policy, &mut param) };
    if rc != 0 {
        return Err(Errno {
            call: "pthread_getschedparam",
            errno: rc,
        });
    }
    Ok((policy_from_raw(policy), param.sched_priority))
}

/// Every thread of process `pid` with its scheduling, from `/proc/PID/task/*/stat`:
/// `(name, policy, static priority)`, in thread-id order. For tests and tools that check what
/// a daemon's threads really run with.
pub fn process_threads(pid: u32) -> std::io::Result<Vec<(String, Policy, i32)>> {
    let mut tids: Vec<u64> = std::fs::read_dir(format!("/proc/{pid}/task"))?
        .filter_map(|e| e.ok()?.file_name().to_str()?.parse().ok())
        .collect();
    tids.sort_unstable();
    let mut out = Vec::new();
    for tid in tids {
        // A thread may end between the listing and the read.
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/task/{tid}/stat")) else {
            continue;
        };
        let bad = || std::io::Error::other(format!("/proc/{pid}/task/{tid}/stat: {stat:?}"));
        // "tid (name) state ...": the name may hold spaces and parentheses, so split at the
        // last ')'; fields 40 (rt_priority) and 41 (policy) are the 38th and 39th after it.
        let (open, close) = (
            stat.find('(').ok_or_else(bad)?,
            stat.rfind(')').ok_or_else(bad)?,
        );
        let name = stat[open + 1..close].to_string();
        let rest: Vec<&str> = stat[close + 1..].split_whitespace().collect();
        let field = |i: usize| -> std::io::Result<i32> {
            rest.get(i).and_then(|v| v.parse().ok()).ok_or_else(bad)
        };
        out.push((name, policy_from_raw(field(38)?), field(37)?));
    }
    Ok(out)
}

/// Whether this process may run threads at SCHED_FIFO (root, CAP_SYS_NICE or an RLIMIT_RTPRIO
/// grant), probed on a short-lived thread of its own.
pub fn may_use_fifo() -> bool {
    std::thread::spawn(|| set_fifo(1).is_ok())
        .join()
        .unwrap_or(false)
}

/// Waits up to `timeout` until process `pid` has a thread called `name` with scheduling
/// `want` (threads raise themselves once started); returns what that thread last showed
/// (`None`: no thread of that name). Of several threads of one name (a daemon's main thread
/// bears the binary's name, like its loop may), one with `want` wins, else one not at
/// SCHED_OTHER, else the first.
pub fn await_thread_scheduling(
    pid: u32,
    name: &str,
    want: (Policy, i32),
    timeout: std::time::Duration,
) -> Option<(Policy, i32)> {
    let end = std::time::Instant::now() + timeout;
    loop {
        let named: Vec<(Policy, i32)> = process_threads(pid)
            .unwrap_or_default()
            .into_iter()
            .filter(|t| t.0 == name)
            .map(|t| (t.1, t.2))
            .collect();
        let seen = named
            .iter()
            .find(|&&p| p == want)
            .or_else(|| named.iter().find(|p| p.0 != Policy::Other))
            .or(named.first())
            .copied();
        if seen == Some(want) || std::time::Instant::now() >= end {
            return seen;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// Switches the calling thread to SCHED_FIFO at `priority`.
pub fn set_fifo(priority: i32) -> Result<(), Errno> {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: `param` is a valid sched_param; pthread_self() is valid.
    let rc = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    if rc != 0 {
        return Err(Errno {
            call: "pthread_setschedparam(SCHED_FIFO)",
            errno: rc,
        });
    }
    Ok(())
}

/// The valid SCHED_FIFO priority range on this system (usually 1..=99).
pub fn fifo_priority_range() -> (i32, i32) {
    // SAFETY: plain integer calls without pointers.
    let (min, max) = unsafe {
        (
            libc::sched_get_priority_min(libc::SCHED_FIFO),
            libc::sched_get_priority_max(libc::SCHED_FIFO),
        )
    };
    // Linux documents 1..=99; fall back to that should the calls ever fail.
    if min < 0 || max < min {
        (1, 99)
    } else {
        (min, max)
    }
}

/// Locks all current and future pages of the process into RAM.
pub fn lock_all_memory() -> Result<(), Errno> {
    // SAFETY: mlockall takes flags by value.
    let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
    if rc != 0 {
        Err(last_errno("mlockall(MCL_CURRENT|MCL_FUTURE)"))
    } else {
        Ok(())
    }
}

/// Largest CPU index a `cpu_set_t` can hold, plus one.
pub fn cpu_set_size() -> usize {
    libc::CPU_SETSIZE as usize
}

/// Pins the calling thread to the single CPU `cpu`.
pub fn pin_to_cpu(cpu: usize) -> Result<(), Errno> {
    if cpu >= cpu_set_size() {
        return Err(Errno {
            call: "sched_setaffinity",
            errno: libc::EINVAL,
        });
    }
    // SAFETY: cpu_set_t is plain data for which all-zero is the empty set;
    // `cpu` was checked to be below CPU_SETSIZE so CPU_SET stays in bounds;
    // pid 0 means the calling thread and the size is that of `set`.
    let rc = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_ZERO(&mut set);
        libc::CPU_SET(cpu, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
    };
    if rc != 0 {
        Err(last_errno("sched_setaffinity"))
    } else {
        Ok(())
    }
}

/// The CPUs the calling thread may run on.
pub fn current_cpus() -> Result<Vec<usize>, Errno> {
    // SAFETY: `set` is a valid, writable cpu_set_t of the size passed; the
    // CPU_ISSET reads stay below CPU_SETSIZE.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        let rc = libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set);
        if rc != 0 {
            return Err(last_errno("sched_getaffinity"));
        }
        Ok((0..cpu_set_size())
            .filter(|&cpu| libc::CPU_ISSET(cpu, &set))
            .collect())
    }
}

/// Soft resource limits relevant to real-time requests.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limits {
    /// RLIMIT_RTPRIO: highest SCHED_FIFO priority an unprivileged thread may
    /// take (`None` = unlimited).
    pub rtprio: Option<u64>,
    /// RLIMIT_MEMLOCK in bytes (`None` = unlimited).
    pub memlock_bytes: Option<u64>,
}

fn soft_limit(resource: libc::__rlimit_resource_t) -> Option<u64> {
    let mut lim = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: `lim` is a valid, writable rlimit.
    let rc = unsafe { libc::getrlimit(resource, &mut lim) };
    if rc != 0 || lim.rlim_cur == libc::RLIM_INFINITY {
        None
    } else {
        Some(lim.rlim_cur)
    }
}

/// The calling process's soft RLIMIT_RTPRIO and RLIMIT_MEMLOCK.
pub fn limits() -> Limits {
    Limits {
        rtprio: soft_limit(libc::RLIMIT_RTPRIO),
        memlock_bytes: soft_limit(libc::RLIMIT_MEMLOCK),
    }
}

/// The effective user id of the process (0 = root).
pub fn effective_uid() -> u32 {
    // SAFETY: geteuid has no arguments and cannot fail.
    unsafe { libc::geteuid() }
}

/// The number of CPUs configured in the system.
pub fn configured_cpus() -> usize {
    // SAFETY: sysconf takes an integer by value.
    let n = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_CONF) };
    if n < 1 { 1 } else { n as usize }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monotonic_clock_never_goes_back() {
        let mut prev = monotonic_now_ns();
        for _ in 0..10_000 {
            let now = monotonic_now_ns();
            assert!(now >= prev);
            prev = now;
        }
    }

    #[test]
    fn sleep_until_a_past_deadline_returns_at_once_and_future_one_waits() {
        let now = monotonic_now_ns();
        sleep_until_ns(now.saturating_sub(1_000_000)).unwrap();
        let target = monotonic_now_ns() + 2_000_000;
        sleep_until_ns(target).unwrap();
        // An absolute sleep never returns before its deadline.
        assert!(monotonic_now_ns() >= target);
    }

    #[test]
    fn process_threads_finds_a_named_thread_with_its_policy() {
        let (tx, rx) = std::sync::mpsc::channel();
        let (done_tx, done_rx) = std::sync::mpsc::channel::<()>();
        let t = std::thread::Builder::new()
            .name("p (x) y".into())
            .spawn(move || {
                // SCHED_FIFO where allowed (root), else the policy it has.
                let _ = set_fifo(3);
                tx.send(current_scheduling().unwrap()).unwrap();
                done_rx.recv().unwrap();
            })
            .unwrap();
        let own = rx.recv().unwrap();
        let threads = process_threads(std::process::id()).unwrap();
        done_tx.send(()).unwrap();
        t.join().unwrap();
        let found: Vec<_> = threads.iter().filter(|t| t.0 == "p (x) y").collect();
        assert_eq!(found.len(), 1, "{threads:?}");
        assert_eq!((found[0].1, found[0].2), own);
        assert!(threads.len() >= 2);
    }

    #[test]
    fn timer_slack_round_trips_on_this_thread() {
        std::thread::spawn(|| {
            set_timer_slack_ns(1).unwrap();
            assert_eq!(timer_slack_ns().unwrap(), 1);
            set_timer_slack_ns(50_000).unwrap();
            assert_eq!(timer_slack_ns().unwrap(), 50_000);
        })
        .join()
        .unwrap();
    }

    #[test]
    fn errno_formatting_names_the_call_and_the_error() {
        let e = Errno {
            call: "mlockall",
            errno: libc::EPERM,
        };
        let text = e.to_string();
        assert!(text.starts_with("mlockall: EPERM ("), "{text}");
        assert!(!text.contains("os error"), "{text}");
    }

    #[test]
    fn pinning_out_of_range_is_einval_and_affinity_reads_back() {
        let err = pin_to_cpu(cpu_set_size()).unwrap_err();
        assert_eq!(err.errno, libc::EINVAL);
        let cpus = current_cpus().unwrap();
        assert!(!cpus.is_empty());
        assert!(
            cpus.iter()
                .all(|&c| c < configured_cpus().max(cpu_set_size()))
        );
    }

    #[test]
    fn fifo_range_is_sane() {
        let (min, max) = fifo_priority_range();
        assert!(min >= 1 && max >= min && max <= 99, "{min}..={max}");
    }
}
