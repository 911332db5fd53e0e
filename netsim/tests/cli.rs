//! The `netsim` binary: `check` errors, and `run` driven by `ctl` as a user would.

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_netsim");

/// A fresh folder of one test (the tests run in parallel), removed on drop, panics included.
struct TempDir(std::path::PathBuf);

impl TempDir {
    fn new(test: &str) -> TempDir {
        let dir = std::env::temp_dir().join(format!("netsim-cli-{}-{test}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        TempDir(dir)
    }

    /// Writes `text` to the file `name` in it.
    fn write(&self, name: &str, text: &str) -> std::path::PathBuf {
        let p = self.0.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

#[test]
fn check_names_file_and_key() {
    let dir = TempDir::new("check");
    let bad = dir.write(
        "bad.toml",
        "seed = 1\n[[links]]\nname = \"bus\"\nlisten = \"127.0.0.1:0\"\ntarget = \"127.0.0.1:9\"\n\
         [[rules]]\nname = \"r\"\nlink = \"bus\"\n[rules.impairment]\nloss = { model = \"random\", p = -0.1 }\n",
    );
    let out = Command::new(BIN).arg("check").arg(&bad).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.toml") && err.contains("rules[0].impairment.loss.p"),
        "{err}"
    );
    let good = dir.write("good.toml", "seed = 1\n");
    let out = Command::new(BIN).arg("check").arg(&good).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

struct Daemon(Child);

impl Drop for Daemon {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn ctl(api: &str, args: &[&str]) -> (bool, String, String) {
    let out = Command::new(BIN)
        .args(["ctl", "--api", api])
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn run_and_control_through_ctl() {
    let dir = TempDir::new("ctl");
    let cfg = dir.write(
        "run.toml",
        "seed = 3\ncontrol = \"127.0.0.1:0\"\n[[links]]\nname = \"bus\"\nlisten = \"127.0.0.1:0\"\n\
         target = \"127.0.0.1:9\"\n",
    );
    let mut child = Command::new(BIN)
        .arg("run")
        .arg(&cfg)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let daemon = Daemon(child);
    let mut api = None;
    let deadline = Instant::now() + Duration::from_secs(20);
    for line in BufReader::new(stdout).lines() {
        let line = line.unwrap();
        if let Some(rest) = line.strip_prefix("netsim: control API on http://") {
            api = Some(rest.trim().to_string());
            break;
        }
        assert!(Instant::now() < deadline, "daemon did not report its API");
    }
    let api = api.expect("control address printed");

    let rule_file = dir.write(
        "rule.toml",
        "name = \"wifi\"\nlink = \"bus\"\n[impairment]\nloss = { model = \"gemodel\", p = 0.01, r = 0.5 }\n",
    );
    let (ok, _, err) = ctl(&api, &["add", rule_file.to_str().unwrap()]);
    assert!(ok, "{err}");
    let (ok, out, _) = ctl(&api, &["list"]);
    assert!(
        ok && out.contains("\"wifi\"") && out.contains("gemodel"),
        "{out}"
    );
    let (ok, _, err) = ctl(
        &api,
        &[
            "update",
            "wifi",
            r#"{"name":"wifi","link":"bus","impairment":{"delay":{"time_ms":5.0}}}"#,
        ],
    );
    assert!(ok, "{err}");
    let (ok, out, _) = ctl(&api, &["get", "wifi"]);
    assert!(
        ok && out.contains("time_ms") && !out.contains("gemodel"),
        "{out}"
    );
    let (ok, out, _) = ctl(&api, &["stats"]);
    assert!(
        ok && out.contains("uptime_s") && out.contains("lateness"),
        "{out}"
    );
    let (ok, _, err) = ctl(&api, &["add", rule_file.to_str().unwrap()]);
    assert!(
        !ok && err.contains("409") && err.contains("already exists"),
        "{err}"
    );
    let (ok, _, _) = ctl(&api, &["remove", "wifi"]);
    assert!(ok);
    let (ok, _, err) = ctl(&api, &["remove", "wifi"]);
    assert!(!ok && err.contains("no rule named `wifi`"), "{err}");
    let (ok, _, err) = ctl(&api, &["add", "{\"name\": 3}"]);
    assert!(!ok && err.contains("rule JSON"), "{err}");
    drop(daemon);
}

#[test]
fn table_converts_netem_dist_files() {
    let dir = TempDir::new("table");
    let f = dir.write("t.dist", "# test table\n -8192 0\n4096 16384\n");
    let out = Command::new(BIN).arg("table").arg(&f).output().unwrap();
    assert!(out.status.success());
    assert_eq!(
        String::from_utf8_lossy(&out.stdout).trim(),
        "table = [-1, 0, 0.5, 2]"
    );
    let bad = dir.write("bad.dist", "1 2\nthree\n");
    let out = Command::new(BIN).arg("table").arg(&bad).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.dist") && err.contains("line 2"), "{err}");
}
