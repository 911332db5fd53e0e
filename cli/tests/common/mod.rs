//! Shared set-up of the cli's process-level tests: the daemons' binaries, a port block per
//! test, one team at a time, and reading a run's files.
//!
//! The daemons (plant, arm-fw, robotd, netsim) belong to other packages; [`bin_dir`] builds
//! them with the same cargo, target directory and profile as the test (a no-op when they are
//! up to date) and returns the folder that holds them beside `palanquin`.

#![allow(dead_code)] // each test binary uses its own part

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Mutex, MutexGuard, OnceLock};

/// The folder of `palanquin` and, once built, of every daemon.
pub fn bin_dir() -> PathBuf {
    static BUILT: OnceLock<PathBuf> = OnceLock::new();
    BUILT
        .get_or_init(|| {
            let exe = PathBuf::from(env!("CARGO_BIN_EXE_palanquin"));
            let dir = exe.parent().expect("palanquin has a folder").to_path_buf();
            let profile = dir.file_name().and_then(|n| n.to_str()).unwrap_or("debug");
            let target = dir.parent().expect("target folder");
            let mut cmd = Command::new(env!("CARGO"));
            cmd.args([
                "build",
                "-p",
                "palanquin-plant",
                "--bin",
                "plant",
                "-p",
                "palanquin-arm-fw",
                "--bin",
                "arm-fw",
                "-p",
                "palanquin-robot",
                "--bin",
                "robotd",
                "-p",
                "palanquin-netsim",
                "--bin",
                "netsim",
            ])
            .env("CARGO_TARGET_DIR", target);
            match profile {
                "debug" => {}
                "release" => {
                    cmd.arg("--release");
                }
                p => {
                    cmd.args(["--profile", p]);
                }
            }
            let status = cmd.status().expect("cargo runs");
            assert!(status.success(), "building the daemons failed: {status}");
            dir
        })
        .clone()
}

/// One team at a time per test binary: two would share the two cores and the timing.
pub fn turn() -> MutexGuard<'static, ()> {
    static TURN: Mutex<()> = Mutex::new(());
    TURN.lock().unwrap_or_else(|p| p.into_inner())
}

/// A port block (500 ports) for this test process and `slot` (0..8), so parallel test
/// binaries rarely collide: 80 blocks from 20000 to 59999.
pub fn base_port(slot: u16) -> u16 {
    let block = ((std::process::id() % 10) as u16 * 8 + slot % 8) % 80;
    20_000 + block * 500
}

/// A fresh folder for a run, removed on drop unless `PALANQUIN_KEEP_RUN` is set.
pub struct RunDir(pub PathBuf);

impl RunDir {
    pub fn new(tag: &str) -> Self {
        let d = std::env::temp_dir().join(format!("palanquin-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).expect("temp dir");
        RunDir(d)
    }
}

impl Drop for RunDir {
    fn drop(&mut self) {
        if std::env::var_os("PALANQUIN_KEEP_RUN").is_none() {
            let _ = std::fs::remove_dir_all(&self.0);
        } else {
            eprintln!("run kept in {}", self.0.display());
        }
    }
}

/// A JSON file of the run.
pub fn json(dir: &Path, name: &str) -> serde_json::Value {
    let p = dir.join(name);
    let t = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&t).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The last lines of every log in `dir`, for assertion messages.
pub fn logs(dir: &Path) -> String {
    let mut out = String::new();
    let mut names: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|r| r.flatten().map(|e| e.path()).collect())
        .unwrap_or_default();
    names.sort();
    for p in names
        .iter()
        .filter(|p| p.extension().is_some_and(|e| e == "log"))
    {
        let t = std::fs::read_to_string(p).unwrap_or_default();
        let tail: Vec<&str> = t.lines().rev().take(12).collect();
        out += &format!("--- {}\n", p.display());
        for l in tail.into_iter().rev() {
            out += l;
            out.push('\n');
        }
    }
    out
}
