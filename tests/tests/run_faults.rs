//! Faults in `palanquin run`: a follower's robotd killed (-9) mid-task, an arm-fw killed, a
//! team-bus partition longer than the plan horizon, and SIGTERM to `palanquin run` itself.
//!
//! Each kill is injected from the run's progress callback once the team is carrying (plant
//! time > 6 s), with SIGKILL: no goodbye from the victim. Outcomes asserted: who stops, why,
//! that the report names the reason, and how soon the others stop after the victim's last
//! datagram (run.json: the collector hears every robotd's telemetry at 50 Hz, so each time is
//! known to 20 ms; the bound asserted is the 300 ms plus those 2 x 20 ms).

use palanquin_cli::run::{RunOptions, RunResult, run};
use palanquin_cli::scenario::{self, Scenario};
use palanquin_tests::{RunDir, base_port, bin_dir, json, logs, scenario_path, turn};
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

fn load(name: &str) -> Scenario {
    scenario::load(&scenario_path(name)).expect("scenario loads")
}

fn pid_of(dir: &Path, daemon: &str) -> u32 {
    json(dir, "pids.json")[daemon]
        .as_u64()
        .unwrap_or_else(|| panic!("{daemon} in pids.json")) as u32
}

/// Plant time of experiment 1's tightest point: mid-way through its 1.5 m arc, s.
const EXP1_MID_TURN_S: f64 = 10.0;

/// Runs `scn`, sending SIGKILL to `victim` once plant time passes `kill_at` s.
fn run_and_kill(
    scn: &Scenario,
    dir: &RunDir,
    slot: u16,
    victim: Option<&str>,
    kill_at: f64,
    netsim: bool,
) -> RunResult {
    let opts = RunOptions {
        out: dir.0.clone(),
        seed: scn.sim.seed,
        via_netsim: netsim,
        rt: None,
        load: 0,
        base_port: base_port(slot),
        bin_dir: Some(bin_dir()),
    };
    let mut killed = false;
    let out = dir.0.clone();
    run(scn, &opts, &mut |p| {
        if let Some(v) = victim
            && !killed
            && p.plant_s > kill_at
        {
            let pid = pid_of(&out, v);
            let _ = Command::new("kill")
                .args(["-KILL", &pid.to_string()])
                .status();
            killed = true;
        }
    })
    .unwrap_or_else(|e| panic!("run: {e:#}\n{}", logs(&dir.0)))
}

fn exit_code(r: &RunResult, name: &str) -> Option<i32> {
    r.file
        .processes
        .iter()
        .find(|p| p.name == name)
        .and_then(|p| p.code)
}

/// The plant saw no physical failure: the object was held throughout.
fn assert_held(dir: &Path, ctx: &str) {
    let f = json(dir, "plant.json")["failures"].clone();
    assert_eq!(
        f.as_array().map(Vec::len),
        Some(0),
        "the object was held: {f}\n{ctx}"
    );
}

/// Both robotds stopped (exit 1, not complete) for one of `reasons`.
fn assert_team_stopped(r: &RunResult, dir: &Path, reasons: &[&str], ctx: &str) {
    for name in ["A", "B"] {
        assert_eq!(
            exit_code(r, &format!("robotd-{name}")),
            Some(1),
            "{name}\n{ctx}"
        );
        let j = json(dir, &format!("robotd-{name}.json"));
        let why = j["stop_reason"].as_str().unwrap_or("");
        assert!(reasons.contains(&why), "robotd {name}: {j}\n{ctx}");
    }
}

#[test]
fn killing_a_followers_robotd_mid_turn_stops_the_team_with_it_and_holds_the_object() {
    let _t = turn();
    let dir = RunDir::new("fault-robotd");
    let scn = load("exp1.toml");
    let r = run_and_kill(&scn, &dir, 0, Some("robotd-B"), EXP1_MID_TURN_S, false);
    let ctx = logs(&dir.0);
    let s = &r.record.summary;
    assert!(!s.success, "the task cannot complete without B");
    assert_eq!(
        exit_code(&r, "robotd-A"),
        Some(1),
        "A stopped, not complete\n{ctx}"
    );
    let a = json(&dir.0, "robotd-A.json");
    assert_eq!(a["stop_reason"], "PeerLost", "{a}\n{ctx}");
    assert_eq!(a["stop_member"], 2);
    // The report names the reason and the kill.
    let why = s.failure.clone().unwrap_or_default();
    assert!(
        why.contains("PeerLost") && why.contains("member 2"),
        "failure: {why}"
    );
    assert!(
        r.record.events.iter().any(|e| e.kind == "process"
            && e.detail.contains("robotd-B")
            && e.detail.contains('9')),
        "the kill is an event: {:?}",
        r.record.events
    );
    let last_b = r.file.last_heard_s[1].expect("B was heard");
    let stop_a = r.file.stopped_s[0].expect("A stopped");
    let after = stop_a - last_b;
    eprintln!("A stopped {:.0} ms after B's last datagram", after * 1e3);
    // A rides B's silence on the horizon B last said it holds and stops when only the stop is
    // left of it; B's motor controller, its last command carrying that same instant as its
    // watchdog time, drove on along its arc and stopped then too, with the same scaling.
    let team = palanquin_cli::team::build(&scn, scn.sim.seed).expect("the team builds");
    let cfg = &team.members[0].config;
    let spacing = cfg.planner.spacing_ns as f64 * 1e-9;
    let span = spacing * (cfg.planner.samples - 1) as f64;
    let ride = span - cfg.follower.stop_duration_s / 2.0;
    assert!(
        after > ride - spacing - 0.15 && after < ride + 0.15,
        "A stopped {after:.3} s after B's last datagram, ride-through {ride:.2} s\n{ctx}"
    );
    assert_held(&dir.0, &ctx);
}

#[test]
fn killing_an_arm_firmware_makes_its_robotd_stop_the_team() {
    let _t = turn();
    let dir = RunDir::new("fault-armfw");
    let scn = load("exp1.toml");
    let r = run_and_kill(&scn, &dir, 1, Some("arm-fw-B"), EXP1_MID_TURN_S, false);
    let ctx = logs(&dir.0);
    assert_team_stopped(&r, &dir.0, &["LinkDown"], &ctx);
    for name in ["A", "B"] {
        assert_eq!(
            json(&dir.0, &format!("robotd-{name}.json"))["stop_member"],
            2
        );
    }
    // Not asserted (the issue asks for the stop): with the arm-fw dead its actuators freeze
    // and nobody renders the stiffness law; the braking then needs about 12.5 N of friction at
    // B's palm against 7 to 12 N left, and the box slips in some runs.
    eprintln!(
        "plant failures after the arm-fw's kill: {}",
        json(&dir.0, "plant.json")["failures"]
    );
}

#[test]
fn a_bus_partition_longer_than_the_plan_horizon_is_a_controlled_stop() {
    let _t = turn();
    let dir = RunDir::new("fault-partition");
    let mut scn = load("exp1.toml");
    // 4 s without a datagram either way, from 6 s: longer than the 2.8 s ride-through.
    scn.network = Some(
        palanquin_netsim::NetworkConfig::from_toml_str(
            "[network]\nseed = 3\n[[network.links]]\nname = \"A-B\"\na = \"A\"\nb = \"B\"\n\
             [[network.links.both.timeline]]\nat_s = 6.0\nduration_s = 4.0\npartition = true\n",
        )
        .expect("a valid network"),
    );
    let r = run_and_kill(&scn, &dir, 2, None, 0.0, true);
    let ctx = logs(&dir.0);
    assert_team_stopped(&r, &dir.0, &["PeerLost", "PlanHorizonExhausted"], &ctx);
    assert_held(&dir.0, &ctx);
}

#[test]
fn sigterm_to_palanquin_run_stops_every_daemon_and_still_writes_the_report() {
    let _t = turn();
    let dir = RunDir::new("fault-sigterm");
    let mut child = Command::new(palanquin_tests::bin("palanquin"))
        .args(["run", "--quiet", "--base-port"])
        .arg(base_port(3).to_string())
        .arg("--bin-dir")
        .arg(bin_dir())
        .arg("--out")
        .arg(&dir.0)
        .arg(scenario_path("exp1.toml"))
        .stdout(std::process::Stdio::null())
        .spawn()
        .expect("palanquin runs");
    // Wait until every daemon runs, then a few seconds more.
    let deadline = Instant::now() + Duration::from_secs(60);
    while Instant::now() < deadline {
        let n = std::fs::read_to_string(dir.0.join("pids.json"))
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .and_then(|v| v.as_object().map(|o| o.len()))
            .unwrap_or(0);
        if n == 4 {
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    std::thread::sleep(Duration::from_secs(4));
    let pids: Vec<u32> = ["plant", "arm-fw-B", "robotd-A", "robotd-B"]
        .iter()
        .map(|d| pid_of(&dir.0, d))
        .collect();
    let _ = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status();
    let deadline = Instant::now() + Duration::from_secs(30);
    let status = loop {
        if let Ok(Some(s)) = child.try_wait() {
            break Some(s);
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            break None;
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let ctx = logs(&dir.0);
    assert_eq!(
        status.and_then(|s| s.code()),
        Some(1),
        "palanquin run exits 1 (the run did not complete)\n{ctx}"
    );
    for pid in pids {
        assert!(
            !Path::new(&format!("/proc/{pid}")).exists(),
            "daemon {pid} outlived palanquin run\n{ctx}"
        );
    }
    for f in ["summary.json", "report.html", "run.json"] {
        assert!(dir.0.join(f).exists(), "{f} written\n{ctx}");
    }
    assert_eq!(json(&dir.0, "run.json")["ended_by"], "signal");
}
