//! What `palanquin sim` tells its caller: exit 0 only when every run succeeded, 1 when one did
//! not (as `run`), 2 on an error; an error names the file and the key once; a failure summary
//! over seeds groups the seeds by reason.

use std::path::PathBuf;
use std::process::{Command, Output};

fn scenario(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(name)
}

fn sim(args: &[&std::ffi::OsStr]) -> Output {
    let out = std::env::temp_dir().join(format!("palanquin-exit-codes-{}", std::process::id()));
    let o = Command::new(env!("CARGO_BIN_EXE_palanquin"))
        .arg("sim")
        .args(args)
        .arg("--quiet")
        .arg("--out")
        .arg(&out)
        .output()
        .expect("palanquin runs");
    let _ = std::fs::remove_dir_all(&out);
    o
}

fn text(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr)
}

#[test]
fn sim_exits_zero_only_when_every_seed_succeeded() {
    let ok = sim(&[scenario("exp1.toml").as_os_str()]);
    assert_eq!(ok.status.code(), Some(0), "{}", text(&ok));
    // Without the look-ahead controller the box falls in the turn, every seed.
    let s = scenario("exp5_nola.toml");
    let failed = sim(&[s.as_os_str(), "--seeds".as_ref(), "3".as_ref()]);
    assert_eq!(failed.status.code(), Some(1), "{}", text(&failed));
    // The seeds are grouped by reason, not listed one per line.
    let t = text(&failed);
    let grouped: Vec<&str> = t
        .lines()
        .filter(|l| l.trim_start().starts_with("3 x "))
        .collect();
    assert_eq!(grouped.len(), 1, "{t}");
}

#[test]
fn an_unreadable_file_is_an_error_naming_it_and_its_cause_once() {
    let o = sim(&["/nonexistent/exp.toml".as_ref()]);
    assert_eq!(o.status.code(), Some(2));
    let t = text(&o);
    assert!(t.contains("/nonexistent/exp.toml: cannot read"), "{t}");
    assert_eq!(t.matches("No such file or directory").count(), 1, "{t}");
}

#[test]
fn a_non_finite_number_in_a_scenario_is_refused_naming_its_key() {
    let src = std::fs::read_to_string(scenario("exp1.toml")).unwrap();
    let dir = std::env::temp_dir().join(format!("palanquin-nan-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (bad, key) in [
        ("nan", "task.waypoints[1][0]"),
        ("inf", "task.waypoints[1][0]"),
    ] {
        // The second waypoint's x, whatever the numbers are.
        let line = src
            .lines()
            .find(|l| l.trim_start().starts_with("waypoints"))
            .expect("exp1 has waypoints");
        let mut parts: Vec<&str> = line.splitn(2, "], [").collect();
        assert_eq!(parts.len(), 2, "{line}");
        let rest = parts[1].split_once(',').expect("x, y").1;
        let changed = format!("{}], [{bad},{rest}", parts.remove(0));
        let path = dir.join(format!("{bad}.toml"));
        std::fs::write(&path, src.replace(line, &changed)).unwrap();
        let o = sim(&[path.as_os_str()]);
        let t = text(&o);
        assert_eq!(o.status.code(), Some(2), "{t}");
        assert!(
            t.contains(&format!("key `{key}`")) && t.contains("not a finite number"),
            "{t}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
