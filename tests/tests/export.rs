//! `palanquin export` and the `start.sh` it writes, run as an operator would, with stand-in
//! daemons (small shell scripts that record their command line), so no real team starts:
//! `PALANQUIN_BIN` relative to the caller's directory, a missing or non-executable binary
//! refused before anything starts, and the default output folder under `runs/`.
//! (multihost.rs runs the real daemons from start.sh across network namespaces.)

use palanquin_tests::RunDir;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn exp1() -> PathBuf {
    palanquin_tests::scenario_path("exp1.toml")
}

/// `palanquin export exp1 [--out OUT]` run in `cwd`.
fn export(cwd: &Path, out: Option<&str>) -> Output {
    let mut cmd = Command::new(palanquin_tests::bin("palanquin"));
    cmd.arg("export").arg(exp1()).current_dir(cwd);
    if let Some(o) = out {
        cmd.args(["--out", o]);
    }
    let o = cmd.output().expect("palanquin runs");
    assert!(
        o.status.success(),
        "palanquin export: {}\n{}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// A stand-in daemon in `dir`: writes its arguments to `PROGRAM.ran` in its working
/// directory (start.sh runs it in the deployment's folder) and exits 0.
fn stand_in(dir: &Path, program: &str, mode: u32) {
    std::fs::create_dir_all(dir).expect("bin folder");
    let p = dir.join(program);
    std::fs::write(&p, format!("#!/bin/sh\necho \"$@\" >{program}.ran\n")).expect("stand-in");
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(mode)).expect("mode");
}

/// `./team/start.sh GROUP` from `cwd` with `PALANQUIN_BIN` = `bin` (unset: `None`).
fn start(cwd: &Path, group: &str, bin: Option<&str>) -> Output {
    let mut cmd = Command::new("./team/start.sh");
    cmd.arg(group).current_dir(cwd);
    match bin {
        Some(b) => cmd.env("PALANQUIN_BIN", b),
        None => cmd.env_remove("PALANQUIN_BIN"),
    };
    cmd.output().expect("start.sh runs")
}

fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn a_relative_palanquin_bin_is_taken_from_the_callers_directory() {
    let dir = RunDir::new("export-relative-bin");
    export(&dir.0, Some("team"));
    // The binaries in ./bin of the caller's directory, not of the script's.
    stand_in(&dir.0.join("bin"), "plant", 0o755);
    let o = start(&dir.0, "plant", Some("bin"));
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}\n{err}");
    assert!(out.contains("started plant"), "{out}");
    let ran = std::fs::read_to_string(dir.0.join("team/plant.ran"))
        .unwrap_or_else(|e| panic!("the plant stand-in did not run ({e})\n{out}\n{err}"));
    assert!(
        ran.contains("--world world.toml --config plant.toml"),
        "{ran}"
    );
    // `./bin` and an absolute path work as well.
    let abs = dir.0.join("bin");
    for bin in ["./bin", abs.to_str().expect("utf-8 path")] {
        let o = start(&dir.0, "plant", Some(bin));
        assert_eq!(o.status.code(), Some(0), "{bin}: {:?}", text(&o));
    }
}

#[test]
fn a_missing_or_non_executable_binary_is_named_and_nothing_starts() {
    let dir = RunDir::new("export-missing-bin");
    export(&dir.0, Some("team"));
    let team = dir.0.join("team");
    let logs = || {
        std::fs::read_dir(&team)
            .expect("team folder")
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".log") || n.ends_with(".ran"))
            .collect::<Vec<_>>()
    };

    // No such folder.
    let o = start(&dir.0, "plant", Some("nowhere"));
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{out}\n{err}");
    assert!(
        err.contains("PALANQUIN_BIN=nowhere: no such folder")
            && err.contains(&dir.0.join("nowhere").display().to_string()),
        "{err}"
    );

    // B's group is arm-fw and robotd: robotd is there, arm-fw is not executable.
    stand_in(&dir.0.join("bin"), "robotd", 0o755);
    stand_in(&dir.0.join("bin"), "arm-fw", 0o644);
    let o = start(&dir.0, "B", Some("bin"));
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{out}\n{err}");
    assert!(
        err.contains("bin/arm-fw: no executable file (PALANQUIN_BIN=bin)"),
        "{err}"
    );
    assert!(!out.contains("started"), "{out}");

    // `all` checks every group's programs first: the plant is missing altogether.
    std::fs::set_permissions(
        dir.0.join("bin/arm-fw"),
        std::fs::Permissions::from_mode(0o755),
    )
    .expect("mode");
    let o = start(&dir.0, "all", Some("bin"));
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{out}\n{err}");
    assert!(err.contains("bin/plant: no executable file"), "{err}");
    assert!(!out.contains("started"), "{out}");

    // No PALANQUIN_BIN and nothing on PATH.
    let o = Command::new("./team/start.sh")
        .arg("A")
        .current_dir(&dir.0)
        .env_remove("PALANQUIN_BIN")
        .env("PATH", "/usr/bin:/bin")
        .output()
        .expect("start.sh runs");
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{out}\n{err}");
    assert!(
        err.contains("robotd is not on PATH; set PALANQUIN_BIN"),
        "{err}"
    );
    assert_eq!(logs(), Vec::<String>::new(), "nothing started");
}

#[test]
fn export_writes_under_runs_by_default() {
    let dir = RunDir::new("export-default-out");
    let o = export(&dir.0, None);
    let script = dir.0.join("runs/exp1-export/start.sh");
    assert!(
        script.is_file(),
        "{} missing; palanquin said: {}",
        script.display(),
        String::from_utf8_lossy(&o.stdout)
    );
    let mode = std::fs::metadata(&script)
        .expect("start.sh")
        .permissions()
        .mode();
    assert_eq!(mode & 0o111, 0o111, "start.sh is executable: {mode:o}");
    assert!(dir.0.join("runs/exp1-export/team.key").is_file());
}
