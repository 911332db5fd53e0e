//! palanquin-tests: the one harness of the process-level tests (tests/ beside this file):
//! where the daemons' binaries are, a port block per test, one team at a time, a run folder
//! removed on drop, and reading a run's files.
//!
//! The binaries (`palanquin`, `plant`, `arm-fw`, `robotd`, `netsim`) belong to other packages
//! of the workspace. Nothing here builds them: `cargo test --workspace` builds every package's
//! binaries (each has integration tests) before it runs a test, into the target folder of the
//! test binaries, and [`bin_dir`] finds them there. A test run alone (`cargo test -p
//! palanquin-tests`) is told plainly to build them first.

use palanquin_cli::run::RunResult;
use palanquin_cli::scenario::{self, Scenario};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard, OnceLock};

/// Every binary a process test may start.
pub const BINARIES: [&str; 5] = ["palanquin", "plant", "arm-fw", "robotd", "netsim"];

/// The folder of the workspace's binaries of this build (profile and target folder of the
/// running test). Panics naming the missing binaries and the command that builds them.
pub fn bin_dir() -> PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let exe = std::env::current_exe().expect("the test binary's path");
        // target/<profile>/deps/<test>-<hash>: the binaries are in target/<profile>.
        let dir = exe
            .parent()
            .and_then(Path::parent)
            .expect("a test binary lives in target/<profile>/deps")
            .to_path_buf();
        let missing: Vec<&str> = BINARIES
            .iter()
            .copied()
            .filter(|b| !dir.join(b).is_file())
            .collect();
        assert!(
            missing.is_empty(),
            "{} missing in {}: build the workspace's binaries first \
             (`cargo test --workspace` does, or `cargo build --workspace --bins` with this \
             profile)",
            missing.join(", "),
            dir.display()
        );
        dir
    })
    .clone()
}

/// The path of binary `name` of this build.
pub fn bin(name: &str) -> PathBuf {
    bin_dir().join(name)
}

/// A scenario file of the repository's scenarios/ folder.
pub fn scenario_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(name)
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
    /// `palanquin-TAG-PID` in the temp folder, empty.
    pub fn new(tag: &str) -> Self {
        let d = std::env::temp_dir().join(format!("palanquin-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).expect("temp dir");
        RunDir(d)
    }

    /// The folder.
    pub fn path(&self) -> &Path {
        &self.0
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

/// A scenario of the repository by file name.
pub fn load(name: &str) -> Scenario {
    scenario::load(&scenario_path(name)).expect("scenario loads")
}

/// A daemon's exit code in a run, if it exited by itself.
pub fn exit_code(r: &RunResult, name: &str) -> Option<i32> {
    r.file
        .processes
        .iter()
        .find(|p| p.name == name)
        .and_then(|p| p.code)
}

/// The signal that ended a daemon in a run, if one did.
pub fn exit_signal(r: &RunResult, name: &str) -> Option<i32> {
    r.file
        .processes
        .iter()
        .find(|p| p.name == name)
        .and_then(|p| p.signal)
}

/// The plant saw no physical failure: the object was held throughout.
pub fn assert_held(dir: &Path, ctx: &str) {
    let f = json(dir, "plant.json")["failures"].clone();
    assert_eq!(
        f.as_array().map(Vec::len),
        Some(0),
        "the object was held: {f}\n{ctx}"
    );
}

/// Every robotd of `names` stopped (exit 1, not complete) for one of `reasons`; returns their
/// reasons.
pub fn assert_stopped(
    r: &RunResult,
    dir: &Path,
    names: &[&str],
    reasons: &[&str],
    ctx: &str,
) -> Vec<String> {
    names
        .iter()
        .map(|name| {
            assert_eq!(
                exit_code(r, &format!("robotd-{name}")),
                Some(1),
                "{name}\n{ctx}"
            );
            let j = json(dir, &format!("robotd-{name}.json"));
            let why = j["stop_reason"].as_str().unwrap_or("").to_string();
            assert!(reasons.contains(&why.as_str()), "robotd {name}: {j}\n{ctx}");
            eprintln!("robotd-{name}: {why} (member {})", j["stop_member"]);
            why
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn port_blocks_fit_below_the_ephemeral_range_and_do_not_overlap_per_process() {
        let blocks: Vec<u16> = (0..8).map(base_port).collect();
        for (i, b) in blocks.iter().enumerate() {
            assert!(*b >= 20_000 && u32::from(*b) + 500 <= 60_000, "{b}");
            assert!(
                blocks[i + 1..].iter().all(|o| o.abs_diff(*b) >= 500),
                "{blocks:?}"
            );
        }
    }

    #[test]
    fn a_run_dir_is_removed_on_drop() {
        let p = {
            let d = RunDir::new("harness-self-test");
            std::fs::write(d.path().join("x"), "1").unwrap();
            d.path().to_path_buf()
        };
        if std::env::var_os("PALANQUIN_KEEP_RUN").is_none() {
            assert!(!p.exists());
        }
    }
}
