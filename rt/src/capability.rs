//! Tests that need something of the machine (root, cyclictest, SCHED_FIFO, IPv6 loopback,
//! network namespaces) and do not find it: one place that decides whether that is a skip or
//! a failure, and says so where a reader of `cargo test` sees it.
//!
//! - **Visible**: libtest captures `print!`/`eprint!` of passing tests (shown only with
//!   `--nocapture`), so a skip reported with `eprintln!` looks like a pass. [`skip`] writes
//!   its line straight to the process's stderr (`io::stderr().write_all`, which the capture
//!   does not intercept): `SKIPPED <test>: needs <capability>: <reason>` appears in the
//!   normal output of `cargo test`.
//! - **Not silent in CI**: where the environment variable `CI` is set (to anything but
//!   `""`, `0` or `false`; `.ci/run` sets it), a capability that CI provides ([`Capability::
//!   ci_provides`]: CI runs as root with cyclictest and iproute2 installed and a Docker
//!   Engine started) is required, and [`skip`] panics with `CI must have <capability>:
//!   <reason>` instead. A CI machine that truly lacks one (say a container without IPv6)
//!   lists its key in `PALANQUIN_ALLOW_SKIP` (comma-separated, e.g. `ipv6,netns`) and the
//!   test skips visibly again.
//!
//! ```no_run
//! use palanquin_rt::capability::{Capability, skip};
//! if !palanquin_rt::sys::may_use_fifo() {
//!     skip(Capability::SchedFifo, "run as root to test --rt");
//!     return;
//! }
//! ```

use std::fmt;
use std::io::Write as _;

/// What a test may need of the machine.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Capability {
    /// Effective uid 0.
    Root,
    /// Debian's cyclictest (package rt-tests) on PATH.
    Cyclictest,
    /// Threads at SCHED_FIFO (root, CAP_SYS_NICE or RLIMIT_RTPRIO).
    SchedFifo,
    /// A socket on `[::1]`.
    Ipv6Loopback,
    /// `ip netns add` (iproute2, CAP_SYS_ADMIN).
    NetworkNamespaces,
    /// A Docker Engine that answers (`docker version`), for the container tests.
    Docker,
    /// Anything else, never required in CI (e.g. multicast on `lo`); the text names it.
    Other(&'static str),
}

impl Capability {
    /// The key of `PALANQUIN_ALLOW_SKIP`.
    pub fn key(self) -> &'static str {
        match self {
            Capability::Root => "root",
            Capability::Cyclictest => "cyclictest",
            Capability::SchedFifo => "sched-fifo",
            Capability::Ipv6Loopback => "ipv6",
            Capability::NetworkNamespaces => "netns",
            Capability::Docker => "docker",
            Capability::Other(_) => "other",
        }
    }

    /// Whether the CI machine provides it (`.ci/run`: root, rt-tests and iproute2 installed,
    /// the Docker Engine started; as root, SCHED_FIFO and namespaces; an IPv6 loopback).
    pub fn ci_provides(self) -> bool {
        !matches!(self, Capability::Other(_))
    }
}

impl fmt::Display for Capability {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Capability::Root => "root",
            Capability::Cyclictest => "cyclictest (apt-get install rt-tests)",
            Capability::SchedFifo => "SCHED_FIFO",
            Capability::Ipv6Loopback => "an IPv6 loopback (::1)",
            Capability::NetworkNamespaces => "network namespaces (ip netns)",
            Capability::Docker => "a Docker Engine (docker version)",
            Capability::Other(what) => what,
        })
    }
}

/// What [`skip`] does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Skip, with a visible line.
    Skip,
    /// Fail the test: CI must have it.
    Fail,
}

/// Whether `CI` (the variable's value) means "running in CI".
fn is_ci(ci: Option<&str>) -> bool {
    ci.is_some_and(|v| {
        let v = v.trim();
        !(v.is_empty() || v == "0" || v.eq_ignore_ascii_case("false"))
    })
}

/// The decision for `cap` given the values of `CI` and `PALANQUIN_ALLOW_SKIP`.
pub fn verdict(cap: Capability, ci: Option<&str>, allow_skip: Option<&str>) -> Verdict {
    let allowed = allow_skip.is_some_and(|list| {
        list.split(',')
            .any(|k| k.trim().eq_ignore_ascii_case(cap.key()))
    });
    if is_ci(ci) && cap.ci_provides() && !allowed {
        Verdict::Fail
    } else {
        Verdict::Skip
    }
}

/// The name of the running test (libtest names each test's thread after it).
fn test_name() -> String {
    match std::thread::current().name() {
        Some(n) if n != "main" => n.to_string(),
        _ => "a test".to_string(),
    }
}

/// The line [`skip`] prints.
pub fn skip_line(test: &str, cap: Capability, reason: &dyn fmt::Display) -> String {
    format!("SKIPPED {test}: needs {cap}: {reason}\n")
}

/// Reports that the running test cannot run here for want of `cap` (see the module docs):
/// in CI, for a capability CI provides, panics; elsewhere writes the skip line to stderr past
/// libtest's capture and returns (the caller then returns from the test).
pub fn skip(cap: Capability, reason: impl fmt::Display) {
    let ci = std::env::var("CI").ok();
    let allow = std::env::var("PALANQUIN_ALLOW_SKIP").ok();
    match verdict(cap, ci.as_deref(), allow.as_deref()) {
        Verdict::Fail => panic!(
            "CI must have {cap}: {reason} (CI={}; list `{}` in PALANQUIN_ALLOW_SKIP to skip)",
            ci.as_deref().unwrap_or_default(),
            cap.key()
        ),
        Verdict::Skip => {
            let line = skip_line(&test_name(), cap, &reason);
            // One write of the whole line, so parallel tests do not interleave within it.
            let _ = std::io::stderr().lock().write_all(line.as_bytes());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ci_requires_what_ci_provides_and_nothing_else() {
        for cap in [
            Capability::Root,
            Capability::Cyclictest,
            Capability::SchedFifo,
            Capability::Ipv6Loopback,
            Capability::NetworkNamespaces,
            Capability::Docker,
        ] {
            assert_eq!(verdict(cap, Some("true"), None), Verdict::Fail, "{cap}");
            assert_eq!(verdict(cap, Some("1"), Some("")), Verdict::Fail, "{cap}");
            assert_eq!(verdict(cap, None, None), Verdict::Skip, "{cap}");
        }
        let other = Capability::Other("multicast on lo");
        assert_eq!(verdict(other, Some("true"), None), Verdict::Skip);
    }

    #[test]
    fn ci_false_or_empty_is_not_ci() {
        for v in ["", "0", "false", "FALSE", " false "] {
            assert_eq!(
                verdict(Capability::Root, Some(v), None),
                Verdict::Skip,
                "CI={v:?}"
            );
        }
    }

    #[test]
    fn allow_skip_lists_keys() {
        let v = |allow| verdict(Capability::Ipv6Loopback, Some("true"), Some(allow));
        assert_eq!(v("ipv6"), Verdict::Skip);
        assert_eq!(v("netns, IPV6"), Verdict::Skip);
        assert_eq!(v("netns,root"), Verdict::Fail);
        assert_eq!(v("ipv"), Verdict::Fail, "whole keys only");
    }

    #[test]
    fn the_skip_line_names_test_capability_and_reason() {
        let l = skip_line("t::x", Capability::Cyclictest, &"not on PATH");
        assert_eq!(
            l,
            "SKIPPED t::x: needs cyclictest (apt-get install rt-tests): not on PATH\n"
        );
    }
}
