//! `palanquin supervise` and `palanquin health` outside any container: a robot's group of two
//! stand-in daemons (shell scripts named `arm-fw` and `robotd` that print what the real ones
//! print when their loop runs), so the supervisor's rules are tested where no Docker Engine
//! is: the group is healthy only once both have said they run, it ends with its robotd and
//! exits with robotd's status, the arm-fw is stopped then, SIGTERM reaches robotd first, and
//! the state file says all of it.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const READY: &str = "loop \\\"x\\\": timer slack 1 ns granted; running SCHED_OTHER 0";

fn palanquin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_palanquin"))
}

/// The test's folder, removed on drop.
struct Root(PathBuf);

impl Drop for Root {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A team folder with `daemons.json` for group B and a bin folder with the stand-ins:
/// arm-fw runs until SIGTERM (exit 0 then); robotd runs `robotd_s` seconds and exits 3, or
/// exits 1 at once on SIGTERM.
fn site(tag: &str, robotd_s: u32) -> (Root, PathBuf, PathBuf) {
    let root =
        std::env::temp_dir().join(format!("palanquin-supervise-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let (dir, bin) = (root.join("team"), root.join("bin"));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::create_dir_all(&bin).unwrap();
    let script = |name: &str, body: String| {
        let p = bin.join(name);
        std::fs::write(&p, format!("#!/bin/sh\n{body}")).unwrap();
        let mut perm = std::fs::metadata(&p).unwrap().permissions();
        std::os::unix::fs::PermissionsExt::set_mode(&mut perm, 0o755);
        std::fs::set_permissions(&p, perm).unwrap();
    };
    script(
        "arm-fw",
        format!("trap 'exit 0' TERM\necho \"{READY}\" >&2\nwhile :; do sleep 0.1; done\n"),
    );
    script(
        "robotd",
        format!(
            "trap 'echo got TERM; exit 1' TERM\nsleep 0.5\necho \"{READY}\" >&2\n\
             n=0\nwhile [ $n -lt {} ]; do sleep 0.1; n=$((n+1)); done\nexit 3\n",
            robotd_s * 10
        ),
    );
    let daemons = r#"[
      {"name": "plant", "group": "plant", "program": "plant", "args": [], "member": null},
      {"name": "arm-fw-B", "group": "B", "program": "arm-fw", "args": ["--config", "arm-fw-B.toml"], "member": null},
      {"name": "robotd-B", "group": "B", "program": "robotd", "args": [], "member": 2}
    ]"#;
    std::fs::write(dir.join("daemons.json"), daemons).unwrap();
    (Root(root), dir, bin)
}

fn supervise(dir: &Path, bin: &Path) -> Child {
    palanquin()
        .args(["supervise", "B", "--dir"])
        .arg(dir)
        .arg("--bin-dir")
        .arg(bin)
        .stderr(Stdio::null())
        .spawn()
        .expect("palanquin supervise runs")
}

fn healthy(dir: &Path) -> bool {
    palanquin()
        .args(["health", "B", "--dir"])
        .arg(dir)
        .stderr(Stdio::null())
        .status()
        .expect("palanquin health runs")
        .success()
}

fn state(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("B.state.json")).unwrap()).unwrap()
}

fn wait(child: &mut Child, limit: Duration) -> Option<i32> {
    let t = Instant::now();
    while t.elapsed() < limit {
        if let Some(s) = child.try_wait().unwrap() {
            return s.code();
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let _ = child.kill();
    None
}

#[test]
fn the_group_is_healthy_once_both_say_they_run_and_ends_with_its_robotd() {
    let (_root, dir, bin) = site("end", 2);
    let mut sup = supervise(&dir, &bin);
    let t = Instant::now();
    let mut seen_unhealthy = false;
    while !healthy(&dir) {
        seen_unhealthy = true;
        assert!(t.elapsed() < Duration::from_secs(10), "never healthy");
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(seen_unhealthy, "robotd says it runs only after 0.5 s");
    assert_eq!(
        wait(&mut sup, Duration::from_secs(20)),
        Some(3),
        "robotd's status"
    );
    assert!(!healthy(&dir), "an ended group is not healthy");
    let s = state(&dir);
    assert_eq!(s["ended"], true);
    assert_eq!(s["daemons"][1]["name"], "robotd-B");
    assert_eq!(s["daemons"][1]["code"], 3);
    assert_eq!(s["daemons"][1]["stopped_by_supervisor"], false);
    // The arm-fw, stopped with its robotd, exited 0 on SIGTERM.
    assert_eq!(s["daemons"][0]["code"], 0);
    assert_eq!(s["daemons"][0]["stopped_by_supervisor"], true);
    assert!(
        std::fs::read_to_string(dir.join("arm-fw-B.log"))
            .unwrap()
            .contains("running")
    );
    // The plant is another group's.
    assert_eq!(s["daemons"].as_array().unwrap().len(), 2);
}

#[test]
fn sigterm_goes_to_robotd_first_and_the_supervisor_exits_with_its_status() {
    let (_root, dir, bin) = site("term", 60);
    let mut sup = supervise(&dir, &bin);
    let t = Instant::now();
    while !healthy(&dir) {
        assert!(t.elapsed() < Duration::from_secs(10), "never healthy");
        std::thread::sleep(Duration::from_millis(50));
    }
    let _ = Command::new("kill")
        .args(["-TERM", &sup.id().to_string()])
        .status();
    assert_eq!(
        wait(&mut sup, Duration::from_secs(20)),
        Some(1),
        "robotd's status"
    );
    let s = state(&dir);
    assert_eq!(s["daemons"][1]["code"], 1);
    assert_eq!(s["daemons"][1]["stopped_by_supervisor"], true);
    assert!(
        std::fs::read_to_string(dir.join("robotd-B.log"))
            .unwrap()
            .contains("got TERM")
    );
}

#[test]
fn a_group_that_is_not_there_is_named_with_the_groups_that_are() {
    let (_root, dir, bin) = site("none", 1);
    let o = palanquin()
        .args(["supervise", "C", "--dir"])
        .arg(&dir)
        .arg("--bin-dir")
        .arg(&bin)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("no group `C`") && e.contains("plant, B"), "{e}");
    let o = palanquin()
        .args(["health", "B", "--dir"])
        .arg(&dir)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no state yet"));
}
