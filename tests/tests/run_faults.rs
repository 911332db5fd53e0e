//! Faults in `palanquin run` at the tightest point of the turn: a follower's and the leader's
//! robotd killed (-9), every robotd of exp6 killed, an arm-fw of exp1 and of exp6 killed, a team-bus partition
//! longer than the plan horizon, robot B's computer frozen for 2 s (SIGSTOP of its robotd and
//! arm-fw, as `docker pause` freezes its container in tests/containers.rs), and SIGTERM to
//! `palanquin run` itself.
//!
//! Each kill is injected from the run's progress callback once plant time passes the instant
//! (the callback runs about twice a second, so within 0.5 s of it), with SIGKILL: no goodbye
//! from the victim. Outcomes asserted: who stops, why, that the report names the reason, how
//! soon the others stop after the victim's last datagram (run.json: the collector hears every
//! robotd's telemetry at 50 Hz, so each time is known to 20 ms), and that the object is held
//! (plant.json lists no physical failure).
//!
//! The instants, from `palanquin sim` (seed 1) of each scenario: the curvature of the formation
//! frame's path (B's axle centre in both). exp1: 0.67 1/m (the 1.5 m arc) from 9.0 s to 14.9 s;
//! a kill at 10 s puts the whole ride-through (about 2.8 s) and the 2 s stop inside the arc.
//! exp6: at most 0.45 1/m at 13.9 s (above 95 % of it from 12.9 s to 15.4 s; the 2.5 m arc runs
//! to about 27 s), so 14 s.

use palanquin_cli::run::{RunOptions, RunResult, run};
use palanquin_cli::scenario::Scenario;
use palanquin_tests::{
    RunDir, assert_held, assert_stopped, base_port, bin_dir, exit_code, exit_signal, json, load,
    logs, scenario_path, turn,
};
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

fn pid_of(dir: &Path, daemon: &str) -> u32 {
    json(dir, "pids.json")[daemon]
        .as_u64()
        .unwrap_or_else(|| panic!("{daemon} in pids.json")) as u32
}

/// Plant time of experiment 1's tightest point: in its 1.5 m arc, s (module docs).
const EXP1_MID_TURN_S: f64 = 10.0;

/// Plant time of experiment 6's tightest point: the formation frame's highest curvature, s.
const EXP6_TIGHTEST_S: f64 = 14.0;

/// The team's members by name, in member order (member `i + 1` is `names[i]`).
fn members(scn: &Scenario) -> Vec<String> {
    palanquin_cli::team::build(scn, scn.sim.seed)
        .expect("the team builds")
        .members
        .iter()
        .map(|m| m.name.clone())
        .collect()
}

/// The ride-through of a silence, s: a member drives on the horizon it holds (samples x
/// spacing) until only the stop is left of it (the stop's time-scaling covers half its
/// duration's worth of path at the full speed).
fn ride_through_s(scn: &Scenario) -> (f64, f64) {
    let team = palanquin_cli::team::build(scn, scn.sim.seed).expect("the team builds");
    let cfg = &team.members[0].config;
    let spacing = cfg.planner.spacing_ns as f64 * 1e-9;
    let span = spacing * (cfg.planner.samples - 1) as f64;
    (span - cfg.follower.stop_duration_s / 2.0, spacing)
}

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
        multicast: None,
        containers: None,
        record: true,
        scenario_file: None,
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
            eprintln!("{v} killed at plant time {:.2} s", p.plant_s);
            killed = true;
        }
    })
    .unwrap_or_else(|e| panic!("run: {e:#}\n{}", logs(&dir.0)))
}

/// Both robotds of exp1 stopped for one of `reasons`.
fn assert_team_stopped(r: &RunResult, dir: &Path, reasons: &[&str], ctx: &str) {
    assert_stopped(r, dir, &["A", "B"], reasons, ctx);
}

/// kill -9 of robotd `victim` of `scn` at plant time `at`: the victim's process died of
/// SIGKILL, every other robotd stopped the team (PeerLost: the leader lost a member, or a
/// member lost the leader; PlanHorizonExhausted: a member rode the silence of the leader to
/// the end of its horizon) and the run failed. Returns the run, per survivor how long after the
/// victim's last datagram it stopped (s), and the plant's failures (the caller asserts them).
fn kill_robotd(
    scn: &Scenario,
    tag: &str,
    slot: u16,
    victim: &str,
    at: f64,
) -> (RunResult, RunDir, Vec<(String, f64)>, Vec<String>) {
    let dir = RunDir::new(tag);
    let names = members(scn);
    let r = run_and_kill(
        scn,
        &dir,
        slot,
        Some(&format!("robotd-{victim}")),
        at,
        false,
    );
    let ctx = logs(&dir.0);
    assert!(!r.record.summary.success, "the task cannot complete");
    assert_eq!(
        exit_signal(&r, &format!("robotd-{victim}")),
        Some(libc::SIGKILL),
        "robotd-{victim} died of the kill\n{ctx}"
    );
    let v = names
        .iter()
        .position(|n| n == victim)
        .expect("the victim is a member");
    let rest: Vec<&str> = names
        .iter()
        .filter(|n| *n != victim)
        .map(String::as_str)
        .collect();
    assert_stopped(
        &r,
        &dir.0,
        &rest,
        &["PeerLost", "PlanHorizonExhausted"],
        &ctx,
    );
    // The recording: the victim's part ends with no summary (it was killed) and stays out, named;
    // every other daemon's replays bit for bit, the stop it made included.
    let recording = r.file.recording.as_ref().expect("the run recorded");
    assert!(
        recording
            .unreadable
            .iter()
            .any(|u| u.starts_with(&format!("robotd-{victim}.mcap"))),
        "the killed robotd's part is named: {recording:?}"
    );
    let (rec, replays) =
        palanquin_cli::replay::run(&dir.0.join("recording.mcap"), None, None).expect("replay");
    for n in &rest {
        let d = replays
            .iter()
            .find(|d| d.name == *n)
            .unwrap_or_else(|| panic!("{n} replays"));
        assert!(
            d.result.as_ref().is_ok_and(|ok| ok.notes.iter().any(|(_, k, _)| k == "stop")),
            "{n} replays with its stop: {}",
            palanquin_cli::replay::report(&rec, &replays)
        );
    }
    let last = r.file.last_heard_s[v].expect("the victim was heard");
    let mut after = Vec::new();
    for (i, n) in names.iter().enumerate().filter(|(i, _)| *i != v) {
        let j = json(&dir.0, &format!("robotd-{n}.json"));
        let stop = r.file.stopped_s[i].unwrap_or_else(|| panic!("{n} stopped: {j}\n{ctx}"));
        eprintln!(
            "{tag}: {n} stopped {:.0} ms after {victim}'s last datagram: {} (member {})",
            (stop - last) * 1e3,
            j["stop_reason"],
            j["stop_member"]
        );
        after.push((n.clone(), stop - last));
    }
    let failures = json(&dir.0, "plant.json")["failures"]
        .as_array()
        .expect("plant.json lists its failures")
        .iter()
        .map(|f| f.as_str().unwrap_or_default().to_string())
        .collect();
    (r, dir, after, failures)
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
    let (ride, spacing) = ride_through_s(&scn);
    assert!(
        after > ride - spacing - 0.15 && after < ride + 0.15,
        "A stopped {after:.3} s after B's last datagram, ride-through {ride:.2} s\n{ctx}"
    );
    assert_held(&dir.0, &ctx);
}

#[test]
fn killing_the_leaders_robotd_mid_turn_stops_the_follower_and_holds_the_object() {
    let _t = turn();
    let scn = load("exp1.toml");
    assert_eq!(scn.task.leader, "A", "exp1's leader");
    let (r, dir, after, _) = kill_robotd(&scn, "fault-leader", 4, "A", EXP1_MID_TURN_S);
    let ctx = logs(&dir.0);
    assert_held(&dir.0, &ctx);
    // B rides the leader's silence on the plan it holds and stops when only the stop is left
    // of it; A's motor controller does the same on A's last command.
    let (ride, spacing) = ride_through_s(&scn);
    let (_, b_after) = after[0];
    assert!(
        b_after > ride - spacing - 0.3 && b_after < ride + 0.3,
        "B stopped {b_after:.3} s after A's last datagram, ride-through {ride:.2} s\n{ctx}"
    );
    assert!(
        r.record.summary.failure.is_some(),
        "the report names the stop"
    );
}

#[test]
fn exp6_killing_the_leader_c_s_robotd_at_the_tightest_point_stops_the_team() {
    let _t = turn();
    let scn = load("exp6.toml");
    assert_eq!(scn.task.leader, "C", "exp6's leader");
    let (_, dir, _, failures) = kill_robotd(&scn, "fault-exp6-c", 5, "C", EXP6_TIGHTEST_S);
    // C, 2.3 m ahead of the frame, is leaving its own tightest bend then: its curvature grows
    // from 0.15 to 0.26 1/m during the ride-through. Its motor controller drives the schedule
    // of C's last DriveCmd (that growing curvature, then the team's stop), not the last
    // command's curvature, which let the board slip at C in 7 of 7 runs.
    assert!(failures.is_empty(), "plant failures: {failures:?}");
    drop(dir);
}

#[test]
fn exp6_killing_follower_b_s_robotd_at_the_tightest_point_holds_the_board() {
    let _t = turn();
    let scn = load("exp6.toml");
    let (_, dir, _, _) = kill_robotd(&scn, "fault-exp6-b", 6, "B", EXP6_TIGHTEST_S);
    assert_held(&dir.0, &logs(&dir.0));
}

#[test]
fn exp6_killing_follower_a_s_robotd_at_the_tightest_point_holds_the_board() {
    let _t = turn();
    let scn = load("exp6.toml");
    let (_, dir, _, _) = kill_robotd(&scn, "fault-exp6-a", 7, "A", EXP6_TIGHTEST_S);
    assert_held(&dir.0, &logs(&dir.0));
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
    // With the arm-fw dead its actuator drives hold their limb forces (the plant's fallback):
    // the squeeze is kept and the arm stays compliant through the stop. Frozen actuators let
    // the box slip at B's palm in 3 of 9 runs.
    assert_held(&dir.0, &ctx);
}

#[test]
fn exp6_killing_b_s_arm_firmware_at_the_tightest_point_stops_the_team_and_holds_the_board() {
    let _t = turn();
    let dir = RunDir::new("fault-exp6-armfw");
    let scn = load("exp6.toml");
    let r = run_and_kill(&scn, &dir, 1, Some("arm-fw-B"), EXP6_TIGHTEST_S, false);
    let ctx = logs(&dir.0);
    let names = members(&scn);
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    assert_stopped(&r, &dir.0, &names, &["LinkDown"], &ctx);
    for name in &names {
        // Every member names B (member 2) as the one whose arm went silent.
        assert_eq!(
            json(&dir.0, &format!("robotd-{name}.json"))["stop_member"],
            2,
            "{name}\n{ctx}"
        );
    }
    assert_held(&dir.0, &ctx);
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

/// Whether `file` (a daemon's log) holds `text`.
fn log_has(file: &Path, text: &str) -> bool {
    std::fs::read_to_string(file).is_ok_and(|t| t.contains(text))
}

#[test]
fn sigterm_to_palanquin_run_mid_turn_stops_every_daemon_holds_the_object_and_writes_the_report() {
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
    // The plant's clock starts with the physics (the plant runs in real time): SIGTERM at
    // plant time EXP1_MID_TURN_S, in the arc.
    let deadline = Instant::now() + Duration::from_secs(60);
    let plant_log = dir.0.join("plant.log");
    while Instant::now() < deadline && !log_has(&plant_log, "physics starts") {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(
        log_has(&plant_log, "physics starts"),
        "the physics never started\n{}",
        logs(&dir.0)
    );
    std::thread::sleep(Duration::from_secs_f64(EXP1_MID_TURN_S));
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
    // `palanquin run` ends the robotds first: each stops the team along its path (the
    // operator's Stop) and exits at rest, while the plant still runs; only then the plant.
    // So the physics ran on through the whole stop, and the object was held through it.
    let plant = json(&dir.0, "plant.json");
    let last = plant["plant_time_s"]
        .as_f64()
        .expect("the plant's last time");
    let team = palanquin_cli::team::build(&load("exp1.toml"), 1).expect("the team builds");
    let stop_s = team.members[0].config.follower.stop_duration_s;
    eprintln!(
        "SIGTERM about {EXP1_MID_TURN_S} s after the physics started; the plant's last time {last} s"
    );
    assert!(
        last >= EXP1_MID_TURN_S + stop_s,
        "the plant ran through the stop: last time {last} s\n{ctx}"
    );
    for name in ["A", "B"] {
        let j = json(&dir.0, &format!("robotd-{name}.json"));
        assert_eq!(j["stop_reason"], "Operator", "robotd {name}: {j}\n{ctx}");
    }
    assert_held(&dir.0, &ctx);
}

/// What the members give as their stop reason after B's computer froze for 2 s mid-turn (the
/// same tests/containers.rs asserts for `docker pause`): a freeze shorter than A's ride-through
/// of B's silence (2.8 s) is not a lost peer; B's robotd, thawed, finds its arm-fw's state and
/// its odometry 2 s old (older than its 0.2 s timeouts) and stops the team for its own link,
/// naming itself (member 2). Seen in every run, with processes and with containers.
const FROZEN_B_REASONS: &[&str] = &["LinkDown"];

#[test]
fn freezing_robot_b_s_processes_for_2_s_mid_turn_stops_the_team_and_holds_the_object() {
    let _t = turn();
    let dir = RunDir::new("fault-freeze");
    let scn = load("exp1.toml");
    let opts = RunOptions {
        out: dir.0.clone(),
        seed: scn.sim.seed,
        via_netsim: false,
        rt: None,
        load: 0,
        base_port: base_port(7),
        bin_dir: Some(bin_dir()),
        multicast: None,
        containers: None,
        record: true,
        scenario_file: None,
    };
    let out = dir.0.clone();
    let mut thaw: Option<std::thread::JoinHandle<()>> = None;
    // A frozen computer: SIGSTOP to both of B's processes at once, SIGCONT 2 s later (what
    // `docker pause` does to a container with the cgroup freezer).
    let r = run(&scn, &opts, &mut |p| {
        if thaw.is_none() && p.plant_s > EXP1_MID_TURN_S {
            let pids: Vec<String> = ["robotd-B", "arm-fw-B"]
                .iter()
                .map(|d| pid_of(&out, d).to_string())
                .collect();
            let _ = Command::new("kill").arg("-STOP").args(&pids).status();
            eprintln!("B frozen at plant time {:.2} s", p.plant_s);
            thaw = Some(std::thread::spawn(move || {
                std::thread::sleep(Duration::from_secs(2));
                let _ = Command::new("kill").arg("-CONT").args(&pids).status();
            }));
        }
    })
    .unwrap_or_else(|e| panic!("run: {e:#}\n{}", logs(&dir.0)));
    thaw.expect("B was frozen").join().expect("thawed");
    let ctx = logs(&dir.0);
    for name in ["A", "B"] {
        let j = json(&dir.0, &format!("robotd-{name}.json"));
        eprintln!(
            "robotd-{name}: exit {:?}, {} (member {})",
            exit_code(&r, &format!("robotd-{name}")),
            j["stop_reason"],
            j["stop_member"]
        );
    }
    assert_stopped(&r, &dir.0, &["A", "B"], FROZEN_B_REASONS, &ctx);
    for name in ["A", "B"] {
        assert_eq!(
            json(&dir.0, &format!("robotd-{name}.json"))["stop_member"],
            2,
            "{name}\n{ctx}"
        );
    }
    assert_held(&dir.0, &ctx);
}
