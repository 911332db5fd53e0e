//! A real-time request without the privilege is reported, not fatal.
//!
//! As root the test re-runs itself in a child process as user `nobody`
//! (std's `CommandExt::uid/gid`, which also drops supplementary groups), so
//! the privilege is dropped safely: only the throw-away child loses it. As an
//! ordinary user it checks in-process.

use std::os::unix::fs::PermissionsExt;
use std::os::unix::process::CommandExt;
use std::process::Command;

use palanquin_rt::capability::{Capability, skip};
use palanquin_rt::{Control, Grant, LoopConfig, Policy, RtRequest, spawn_loop, sys};

const CHILD_ENV: &str = "PALANQUIN_RT_UNPRIVILEGED_CHILD";
const TEST_NAME: &str = "unprivileged_rt_request_reports_the_refusal_and_keeps_running";
const NOBODY: u32 = 65_534;
const PRIORITY: u8 = 20;

/// The check itself, for a process without CAP_SYS_NICE / CAP_IPC_LOCK.
fn check_unprivileged() {
    let limits = sys::limits();
    let cfg = LoopConfig::new("unpriv", 1_000_000)
        .with_rt(RtRequest::fifo(PRIORITY).with_cpu_dma_latency(0));
    let handle = spawn_loop(cfg, |t| {
        if t.index == 9 {
            Control::Stop
        } else {
            Control::Continue
        }
    })
    .expect("an unprivileged RT request must not fail the spawn");
    let status = handle.rt_status().clone();
    println!("{status}");
    let summary = handle.join().expect("the loop must run best-effort");
    assert_eq!(summary.stats.ticks, 10, "the loop kept running");

    let rtprio_allows = limits.rtprio.is_none_or(|r| r >= u64::from(PRIORITY));
    if rtprio_allows {
        assert_eq!(
            status.fifo,
            Grant::Granted,
            "RLIMIT_RTPRIO allows it: {status}"
        );
    } else {
        let d = status
            .fifo
            .denial()
            .unwrap_or_else(|| panic!("FIFO must be refused: {status}"));
        assert_eq!(d.errno_name, "EPERM", "{d}");
        assert!(
            d.hint.contains(&format!("RLIMIT_RTPRIO >= {PRIORITY}")),
            "{d}"
        );
        assert_eq!(status.observed.policy, Policy::Other);
        assert!(status.to_string().contains("DENIED"), "{status}");
        println!("palanquin-rt child: fifo denied {}", d.errno_name);
    }
    match &status.memory_lock {
        Grant::Granted => {}
        Grant::Denied(d) => {
            assert!(["ENOMEM", "EPERM"].contains(&d.errno_name.as_str()), "{d}");
            assert!(d.hint.contains("RLIMIT_MEMLOCK"), "{d}");
        }
        Grant::NotRequested => panic!("memory lock was requested"),
    }
    // /dev/cpu_dma_latency is root-only (0600) wherever it exists.
    match &status.cpu_dma_latency {
        Grant::Denied(d) => {
            assert!(["EACCES", "ENOENT"].contains(&d.errno_name.as_str()), "{d}");
        }
        other => panic!("an unprivileged PM QoS hold must be refused, got {other:?}"),
    }
    assert!(!status.fully_granted());
}

#[test]
fn unprivileged_rt_request_reports_the_refusal_and_keeps_running() {
    if std::env::var_os(CHILD_ENV).is_some() {
        assert_eq!(sys::effective_uid(), NOBODY, "child must run as nobody");
        check_unprivileged();
        return;
    }
    if sys::effective_uid() != 0 {
        check_unprivileged();
        return;
    }
    // A copy in the temp dir, so `nobody` can run it even when the build
    // tree sits under a directory only root may enter (e.g. /root).
    let exe = std::env::temp_dir().join(format!("palanquin-rt-privileges-{}", std::process::id()));
    std::fs::copy(std::env::current_exe().unwrap(), &exe).unwrap();
    std::fs::set_permissions(&exe, std::fs::Permissions::from_mode(0o755)).unwrap();
    let out = Command::new(&exe)
        .args([TEST_NAME, "--exact", "--nocapture", "--test-threads=1"])
        .env(CHILD_ENV, "1")
        .current_dir("/")
        .uid(NOBODY)
        .gid(NOBODY)
        .output();
    let _ = std::fs::remove_file(&exe);
    let out = match out {
        Ok(o) => o,
        Err(e) => {
            // e.g. the temp dir is mounted noexec on this machine.
            skip(
                Capability::Other("a copy of the test run as uid nobody from the temp dir"),
                format!("cannot run {exe:?} as uid {NOBODY}: {e}"),
            );
            return;
        }
    };
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "child failed:\n{stdout}\n{stderr}");
    assert!(stdout.contains("1 passed"), "child ran no test:\n{stdout}");
    // As root our RLIMIT_RTPRIO is inherited; it is 0 unless configured.
    if sys::limits().rtprio == Some(0) {
        assert!(
            stdout.contains("palanquin-rt child: fifo denied EPERM"),
            "child did not see EPERM:\n{stdout}"
        );
    }
    println!("{stdout}");
}
