//! What a loop asked the OS for, what it got, and why.
//!
//! [`apply`] runs on the loop thread before its first tick. Each request is
//! tried independently; a refusal is recorded with the errno and a hint that
//! says how to obtain the privilege, and the loop carries on best-effort.
//! The resulting [`RtStatus`] is meant to be printed or logged by the caller:
//! nothing is ever refused silently.

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::config::RtRequest;
use crate::pm_qos::CpuLatencyRequest;
use crate::sys::{self, Errno, Policy};

/// The timer slack every loop asks for, in ns (the minimum the kernel takes).
pub const TIMER_SLACK_NS: u64 = 1;

/// A refusal by the OS.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Denial {
    /// The call that failed.
    pub call: String,
    /// Its error number.
    pub errno: i32,
    /// The error's symbolic name (`EPERM`, ...).
    pub errno_name: String,
    /// The C library's description.
    pub description: String,
    /// How to get the privilege (what limit or capability is missing).
    pub hint: String,
}

impl Denial {
    fn new(err: Errno, hint: String) -> Self {
        Self {
            call: err.call.to_string(),
            errno: err.errno,
            errno_name: err.name().to_string(),
            description: err.description(),
            hint,
        }
    }
}

impl fmt::Display for Denial {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}: {} ({}); {}",
            self.call, self.errno_name, self.description, self.hint
        )
    }
}

/// The outcome of one request.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Grant {
    /// The configuration did not ask for it.
    NotRequested,
    /// The OS did what was asked.
    Granted,
    /// The OS refused; the loop runs without it.
    Denied(Denial),
}

impl Grant {
    /// True when it was asked for and refused.
    pub fn is_denied(&self) -> bool {
        matches!(self, Grant::Denied(_))
    }

    /// The refusal, if any.
    pub fn denial(&self) -> Option<&Denial> {
        match self {
            Grant::Denied(d) => Some(d),
            _ => None,
        }
    }
}

/// What the loop thread actually runs with, read back from the kernel after
/// the requests were made (not assumed from their success).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Observed {
    /// Scheduling policy.
    pub policy: Policy,
    /// Static priority (0 for SCHED_OTHER).
    pub priority: i32,
    /// Timer slack in ns, if it could be read. Linux >= 6.7 reports 0 for
    /// real-time (SCHED_FIFO) threads: their timers get no slack at all.
    pub timer_slack_ns: Option<u64>,
    /// CPUs the thread may run on.
    pub cpus: Vec<usize>,
    /// System-wide `/dev/cpu_dma_latency` target in µs, read back while our
    /// request is held (`None` when not requested or not readable).
    pub cpu_dma_latency_us: Option<i32>,
}

/// What a loop asked for, what it got and why.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RtStatus {
    /// The loop's name.
    pub loop_name: String,
    /// The request as configured.
    pub requested: RtRequest,
    /// Timer slack of [`TIMER_SLACK_NS`] (always requested).
    pub timer_slack: Grant,
    /// SCHED_FIFO.
    pub fifo: Grant,
    /// mlockall.
    pub memory_lock: Grant,
    /// CPU pinning.
    pub cpu: Grant,
    /// `/dev/cpu_dma_latency` hold.
    pub cpu_dma_latency: Grant,
    /// What the thread runs with afterwards.
    pub observed: Observed,
}

impl RtStatus {
    /// True when every request was granted.
    pub fn fully_granted(&self) -> bool {
        self.denials().next().is_none()
    }

    /// One line for logs: `loop "x": SCHED_FIFO 80 granted, mlockall DENIED
    /// (ENOMEM), cpu not requested; running SCHED_FIFO 80`. The full
    /// explanation (hints) is in the `Display` output.
    pub fn summary_line(&self) -> String {
        let part = |what: String, g: &Grant| match g {
            Grant::NotRequested => format!("{what} not requested"),
            Grant::Granted => format!("{what} granted"),
            Grant::Denied(d) => format!("{what} DENIED ({})", d.errno_name),
        };
        let fifo = match self.requested.fifo_priority {
            Some(p) => format!("SCHED_FIFO {p}"),
            None => "SCHED_FIFO".into(),
        };
        let cpu = match self.requested.cpu {
            Some(c) => format!("cpu {c}"),
            None => "cpu".into(),
        };
        let qos = match self.requested.cpu_dma_latency_us {
            Some(us) => format!("cpu_dma_latency {us} µs"),
            None => "cpu_dma_latency".into(),
        };
        format!(
            "loop {:?}: {}, {}, {}, {}, {}; running {} {}",
            self.loop_name,
            part(
                format!("timer slack {TIMER_SLACK_NS} ns"),
                &self.timer_slack
            ),
            part(fifo, &self.fifo),
            part("mlockall".into(), &self.memory_lock),
            part(cpu, &self.cpu),
            part(qos, &self.cpu_dma_latency),
            self.observed.policy,
            self.observed.priority
        )
    }

    /// Each refused request with its name (`"SCHED_FIFO"`, ...).
    pub fn denials(&self) -> impl Iterator<Item = (&'static str, &Denial)> {
        [
            ("timer slack", &self.timer_slack),
            ("SCHED_FIFO", &self.fifo),
            ("mlockall", &self.memory_lock),
            ("CPU pinning", &self.cpu),
            ("cpu_dma_latency", &self.cpu_dma_latency),
        ]
        .into_iter()
        .filter_map(|(what, grant)| grant.denial().map(|d| (what, d)))
    }
}

fn fmt_cpus(cpus: &[usize]) -> String {
    // Compact ranges: 0-3,6.
    let mut out = String::new();
    let mut i = 0;
    while i < cpus.len() {
        let start = cpus[i];
        let mut end = start;
        while i + 1 < cpus.len() && cpus[i + 1] == end + 1 {
            i += 1;
            end = cpus[i];
        }
        if !out.is_empty() {
            out.push(',');
        }
        if start == end {
            out.push_str(&start.to_string());
        } else {
            out.push_str(&format!("{start}-{end}"));
        }
        i += 1;
    }
    if out.is_empty() { "none".into() } else { out }
}

fn fmt_grant(f: &mut fmt::Formatter<'_>, asked: &str, grant: &Grant) -> fmt::Result {
    match grant {
        Grant::NotRequested => writeln!(f, "  {asked}: not requested"),
        Grant::Granted => writeln!(f, "  {asked}: granted"),
        Grant::Denied(d) => writeln!(f, "  {asked}: DENIED, running without it: {d}"),
    }
}

impl fmt::Display for RtStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let verdict = if self.fully_granted() {
            "all requests granted"
        } else {
            "BEST-EFFORT (some requests denied)"
        };
        writeln!(f, "loop {:?} real-time status: {verdict}", self.loop_name)?;
        fmt_grant(
            f,
            &format!("timer slack {TIMER_SLACK_NS} ns"),
            &self.timer_slack,
        )?;
        let fifo = match self.requested.fifo_priority {
            Some(p) => format!("SCHED_FIFO priority {p}"),
            None => "SCHED_FIFO".into(),
        };
        fmt_grant(f, &fifo, &self.fifo)?;
        fmt_grant(f, "mlockall(MCL_CURRENT|MCL_FUTURE)", &self.memory_lock)?;
        let cpu = match self.requested.cpu {
            Some(c) => format!("pin to CPU {c}"),
            None => "CPU pinning".into(),
        };
        fmt_grant(f, &cpu, &self.cpu)?;
        let qos = match self.requested.cpu_dma_latency_us {
            Some(us) => format!("hold /dev/cpu_dma_latency at {us} µs"),
            None => "/dev/cpu_dma_latency".into(),
        };
        fmt_grant(f, &qos, &self.cpu_dma_latency)?;
        let slack = match self.observed.timer_slack_ns {
            Some(ns) => format!("{ns} ns"),
            None => "unknown".into(),
        };
        write!(
            f,
            "  running as: {} priority {}, timer slack {slack}, CPUs {}",
            self.observed.policy,
            self.observed.priority,
            fmt_cpus(&self.observed.cpus)
        )
    }
}

fn fmt_limit(limit: Option<u64>) -> String {
    match limit {
        Some(v) => v.to_string(),
        None => "unlimited".into(),
    }
}

/// Explains a SCHED_FIFO refusal.
fn fifo_hint(err: Errno, priority: u8, limits: sys::Limits, euid: u32) -> String {
    match err.errno {
        libc::EPERM if euid == 0 => format!(
            "running as root but without CAP_SYS_NICE, or the cgroup has no real-time \
             budget (cpu.rt_runtime_us = 0): in a container add --cap-add=SYS_NICE \
             (docker) or run privileged; RLIMIT_RTPRIO is {}",
            fmt_limit(limits.rtprio)
        ),
        libc::EPERM => format!(
            "needs root, CAP_SYS_NICE, or RLIMIT_RTPRIO >= {priority} (it is {}; raise \
             it with `ulimit -r {priority}` or an `rtprio` line in \
             /etc/security/limits.conf)",
            fmt_limit(limits.rtprio)
        ),
        libc::EINVAL => format!("priority {priority} is not valid for SCHED_FIFO here"),
        _ => "the kernel refused the scheduling change".into(),
    }
}

/// Explains an mlockall refusal.
fn memlock_hint(err: Errno, limits: sys::Limits) -> String {
    match err.errno {
        libc::ENOMEM => format!(
            "the process needs more than RLIMIT_MEMLOCK = {} bytes locked; raise it \
             (`ulimit -l unlimited`, limits.conf `memlock`) or grant CAP_IPC_LOCK",
            fmt_limit(limits.memlock_bytes)
        ),
        libc::EPERM => format!(
            "needs CAP_IPC_LOCK or a non-zero RLIMIT_MEMLOCK (it is {})",
            fmt_limit(limits.memlock_bytes)
        ),
        _ => "the kernel refused to lock memory".into(),
    }
}

/// Explains a `/dev/cpu_dma_latency` refusal.
fn pm_qos_hint(err: Errno) -> String {
    match err.errno {
        libc::EACCES | libc::EPERM => format!(
            "{} is writable by root only (or grant access with a udev rule); idle CPUs \
             may sleep deeply and wake late",
            crate::pm_qos::CPU_DMA_LATENCY_PATH
        ),
        libc::ENOENT => {
            "this kernel has no PM QoS device (no CONFIG_CPU_IDLE); nothing to hold".into()
        }
        _ => "the kernel refused the PM QoS request".into(),
    }
}

/// Explains an affinity refusal.
fn cpu_hint(err: Errno, cpu: usize, allowed: &[usize]) -> String {
    match err.errno {
        libc::EINVAL => format!(
            "CPU {cpu} is not in this thread's allowed set {} (taskset, cgroup cpuset or \
             container --cpuset-cpus)",
            fmt_cpus(allowed)
        ),
        libc::EPERM => "needs CAP_SYS_NICE to change another thread's affinity".into(),
        _ => "the kernel refused the affinity change".into(),
    }
}

/// Resources a loop holds while it runs (the PM QoS request); dropping it
/// releases them.
#[derive(Debug, Default)]
pub struct RtHold {
    _cpu_latency: Option<CpuLatencyRequest>,
}

/// Applies `request` to the calling thread and reports the outcome; keep the
/// returned [`RtHold`] alive for as long as the loop runs.
///
/// Order: timer slack, CPU pinning, PM QoS, memory lock, then SCHED_FIFO last
/// so the page faulting of `mlockall` does not run at real-time priority.
pub fn apply(loop_name: &str, request: &RtRequest) -> (RtStatus, RtHold) {
    let limits = sys::limits();
    let euid = sys::effective_uid();
    let timer_slack = match sys::set_timer_slack_ns(TIMER_SLACK_NS) {
        Ok(()) => Grant::Granted,
        Err(e) => Grant::Denied(Denial::new(
            e,
            "the kernel refused PR_SET_TIMERSLACK; wakes may be up to 50 µs late".into(),
        )),
    };
    let allowed_before = sys::current_cpus().unwrap_or_default();
    let cpu = match request.cpu {
        None => Grant::NotRequested,
        Some(c) => match sys::pin_to_cpu(c) {
            Ok(()) => Grant::Granted,
            Err(e) => Grant::Denied(Denial::new(e, cpu_hint(e, c, &allowed_before))),
        },
    };
    let mut qos_target = None;
    let mut hold = RtHold::default();
    let cpu_dma_latency = match request.cpu_dma_latency_us {
        None => Grant::NotRequested,
        // Out-of-range values are refused by validation; clamp defensively.
        Some(us) => match CpuLatencyRequest::hold(i32::try_from(us).unwrap_or(i32::MAX)) {
            Ok(mut held) => {
                qos_target = held.current_target_us();
                hold._cpu_latency = Some(held);
                Grant::Granted
            }
            Err(e) => Grant::Denied(Denial::new(e, pm_qos_hint(e))),
        },
    };
    let memory_lock = if request.lock_memory {
        match sys::lock_all_memory() {
            Ok(()) => Grant::Granted,
            Err(e) => Grant::Denied(Denial::new(e, memlock_hint(e, limits))),
        }
    } else {
        Grant::NotRequested
    };
    let fifo = match request.fifo_priority {
        None => Grant::NotRequested,
        Some(p) => match sys::set_fifo(i32::from(p)) {
            Ok(()) => Grant::Granted,
            Err(e) => Grant::Denied(Denial::new(e, fifo_hint(e, p, limits, euid))),
        },
    };
    let (policy, priority) = sys::current_scheduling().unwrap_or((Policy::Unknown(-1), -1));
    let status = RtStatus {
        loop_name: loop_name.to_string(),
        requested: request.clone(),
        timer_slack,
        fifo,
        memory_lock,
        cpu,
        cpu_dma_latency,
        observed: Observed {
            policy,
            priority,
            timer_slack_ns: sys::timer_slack_ns().ok(),
            cpus: sys::current_cpus().unwrap_or_default(),
            cpu_dma_latency_us: qos_target,
        },
    };
    (status, hold)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn denied_status() -> RtStatus {
        let eperm = Errno {
            call: "pthread_setschedparam(SCHED_FIFO)",
            errno: libc::EPERM,
        };
        let limits = sys::Limits {
            rtprio: Some(0),
            memlock_bytes: Some(65_536),
        };
        let eacces = Errno {
            call: "open(/dev/cpu_dma_latency)",
            errno: libc::EACCES,
        };
        let enomem = Errno {
            call: "mlockall(MCL_CURRENT|MCL_FUTURE)",
            errno: libc::ENOMEM,
        };
        RtStatus {
            loop_name: "arm-fw".into(),
            requested: RtRequest::fifo(80),
            timer_slack: Grant::Granted,
            fifo: Grant::Denied(Denial::new(eperm, fifo_hint(eperm, 80, limits, 1000))),
            memory_lock: Grant::Denied(Denial::new(enomem, memlock_hint(enomem, limits))),
            cpu: Grant::NotRequested,
            cpu_dma_latency: Grant::Denied(Denial::new(eacces, pm_qos_hint(eacces))),
            observed: Observed {
                policy: Policy::Other,
                priority: 0,
                timer_slack_ns: Some(1),
                cpus: vec![0, 1, 2, 3, 6],
                cpu_dma_latency_us: None,
            },
        }
    }

    #[test]
    fn denied_status_says_what_was_asked_what_was_got_and_why() {
        let s = denied_status();
        assert!(!s.fully_granted());
        let names: Vec<_> = s.denials().map(|(w, _)| w).collect();
        assert_eq!(names, ["SCHED_FIFO", "mlockall", "cpu_dma_latency"]);
        let text = s.to_string();
        assert!(text.contains("BEST-EFFORT"), "{text}");
        assert!(text.contains("SCHED_FIFO priority 80: DENIED"), "{text}");
        assert!(text.contains("EPERM (Operation not permitted)"), "{text}");
        assert!(text.contains("RLIMIT_RTPRIO >= 80 (it is 0"), "{text}");
        assert!(text.contains("ENOMEM"), "{text}");
        assert!(text.contains("RLIMIT_MEMLOCK = 65536 bytes"), "{text}");
        assert!(text.contains("CPU pinning: not requested"), "{text}");
        assert!(text.contains("/dev/cpu_dma_latency: DENIED"), "{text}");
        assert!(text.contains("EACCES (Permission denied)"), "{text}");
        assert!(
            text.contains("running as: SCHED_OTHER priority 0, timer slack 1 ns, CPUs 0-3,6"),
            "{text}"
        );
    }

    #[test]
    fn summary_line_is_one_line_with_every_request() {
        let line = denied_status().summary_line();
        assert!(!line.contains('\n'), "{line}");
        assert_eq!(
            line,
            "loop \"arm-fw\": timer slack 1 ns granted, SCHED_FIFO 80 DENIED (EPERM), \
             mlockall DENIED (ENOMEM), cpu not requested, cpu_dma_latency DENIED (EACCES); \
             running SCHED_OTHER 0"
        );
    }

    #[test]
    fn root_without_capability_gets_a_container_hint() {
        let eperm = Errno {
            call: "pthread_setschedparam(SCHED_FIFO)",
            errno: libc::EPERM,
        };
        let hint = fifo_hint(
            eperm,
            50,
            sys::Limits {
                rtprio: None,
                memlock_bytes: None,
            },
            0,
        );
        assert!(hint.contains("CAP_SYS_NICE"), "{hint}");
        assert!(hint.contains("--cap-add=SYS_NICE"), "{hint}");
        assert!(hint.contains("unlimited"), "{hint}");
    }

    #[test]
    fn status_serialises_for_telemetry() {
        let json = serde_json::to_string(&denied_status()).unwrap();
        assert!(json.contains("\"errno_name\":\"EPERM\""), "{json}");
        let back: RtStatus = serde_json::from_str(&json).unwrap();
        assert_eq!(back, denied_status());
    }

    #[test]
    fn cpu_ranges_are_compact() {
        assert_eq!(fmt_cpus(&[]), "none");
        assert_eq!(fmt_cpus(&[0]), "0");
        assert_eq!(fmt_cpus(&[0, 1, 2, 5, 7, 8]), "0-2,5,7-8");
    }

    #[test]
    fn applying_no_request_grants_timer_slack_and_touches_nothing_else() {
        std::thread::spawn(|| {
            let before = sys::current_scheduling().unwrap();
            let (s, _hold) = apply("plain", &RtRequest::default());
            assert_eq!(s.timer_slack, Grant::Granted);
            assert_eq!(s.observed.timer_slack_ns, Some(TIMER_SLACK_NS));
            assert_eq!(s.fifo, Grant::NotRequested);
            assert_eq!(s.memory_lock, Grant::NotRequested);
            assert_eq!(s.cpu, Grant::NotRequested);
            assert_eq!(s.cpu_dma_latency, Grant::NotRequested);
            assert_eq!((s.observed.policy, s.observed.priority), before);
            assert!(s.fully_granted());
        })
        .join()
        .unwrap();
    }
}
