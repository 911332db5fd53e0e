//! A skipped test is visible in `cargo test`'s normal output and fails in CI: this test binary
//! runs one of its own tests in a child process, without `--nocapture`, as `cargo test` does.

use palanquin_rt::capability::{Capability, skip};
use std::process::{Command, Output};

const CHILD_ENV: &str = "PALANQUIN_RT_SKIP_CHILD";
const CHILD_TEST: &str = "child_that_skips";

/// Skips (only when run by [`run_child`]; otherwise there is nothing to do).
#[test]
fn child_that_skips() {
    if std::env::var_os(CHILD_ENV).is_some() {
        skip(Capability::Ipv6Loopback, "forced by the parent test");
    }
}

fn run_child(ci: Option<&str>) -> Output {
    let mut cmd = Command::new(std::env::current_exe().expect("own path"));
    cmd.args([CHILD_TEST, "--exact", "--test-threads=2"])
        .env(CHILD_ENV, "1")
        .env_remove("PALANQUIN_ALLOW_SKIP")
        .env_remove("RUST_TEST_NOCAPTURE");
    match ci {
        Some(v) => cmd.env("CI", v),
        None => cmd.env_remove("CI"),
    };
    cmd.output().expect("the test binary runs")
}

#[test]
fn a_skip_shows_in_normal_output_and_passes_outside_ci() {
    let o = run_child(None);
    let err = String::from_utf8_lossy(&o.stderr);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}\n{out}\n{err}", o.status);
    assert!(
        err.contains(&format!(
            "SKIPPED {CHILD_TEST}: needs an IPv6 loopback (::1): forced by the parent test"
        )),
        "stdout:\n{out}\nstderr:\n{err}"
    );
    assert!(out.contains("1 passed"), "{out}");
}

#[test]
fn a_skip_of_what_ci_provides_fails_in_ci() {
    let o = run_child(Some("true"));
    let all = String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{all}");
    assert!(all.contains("CI must have an IPv6 loopback (::1)"), "{all}");
    assert!(!all.contains("SKIPPED"), "{all}");
}
