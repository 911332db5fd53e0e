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
    // One folder per call: the tests run at once, and each removes its own.
    static CALLS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let k = CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let out = std::env::temp_dir().join(format!("palanquin-exit-codes-{}-{k}", std::process::id()));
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

#[test]
fn a_formation_a_differential_drive_cannot_follow_through_the_tightest_turn_is_refused() {
    // exp1 turned right instead of left, through a 0.2 m radius: B (differential drive, its
    // arm's home 0.254 m to its right) would be inside the turn's centre. Turned left through
    // the same radius it is outside and the scenario is accepted.
    let src = std::fs::read_to_string(scenario("exp1.toml")).unwrap();
    let world = scenario("worlds/exp1.toml");
    let dir = std::env::temp_dir().join(format!("palanquin-turn-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let set = |waypoints: &str| {
        src.lines()
            .map(|l| {
                let k = l.trim_start();
                if k.starts_with("waypoints") {
                    format!("waypoints = {waypoints}")
                } else if k.starts_with("turn_radius_m") {
                    "turn_radius_m = 0.2\nmin_turn_radius_m = 0.1".into()
                } else if k.starts_with("clothoid_length_m") {
                    "clothoid_length_m = 0.1".into()
                } else if k.starts_with("file = ") {
                    format!("file = {:?}", world.display().to_string())
                } else {
                    l.to_string()
                }
            })
            .collect::<Vec<_>>()
            .join("\n")
    };
    let right = dir.join("right.toml");
    std::fs::write(&right, set("[[3.4, 0.0], [3.4, -3.0]]")).unwrap();
    let o = sim(&[right.as_os_str()]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(2), "{t}");
    for part in [
        "robot B",
        "exp1.toml",
        "task.turn_radius_m = 0.2",
        "tightest turn to the right",
        "differential drive",
    ] {
        assert!(t.contains(part), "`{part}` missing from: {t}");
    }
    let left = dir.join("left.toml");
    std::fs::write(&left, set("[[3.4, 0.0], [3.4, 3.0]]")).unwrap();
    let o = sim(&[left.as_os_str(), "--seeds".as_ref(), "1".as_ref()]);
    let t = text(&o);
    assert!(!t.contains("tightest turn"), "{t}");
    assert_ne!(o.status.code(), Some(2), "{t}");
    let _ = std::fs::remove_dir_all(&dir);
}
