//! The team across containers (issue 16): `palanquin run --containers`, one container per host
//! group from the project's own image, on private networks made for each run, and the fault
//! tests of processes (tests/run_faults.rs) done to containers.
//!
//! - exp1 and exp6 complete, as with processes (tests/run.rs).
//! - `docker kill` of robot B's container mid-turn (robotd and arm-fw die at once, SIGKILL):
//!   as kill -9 of B's robotd, A stops the team (PeerLost, member 2) and the box is held.
//! - `docker network disconnect` of B from the team bus mid-turn (a partition of the bus alone:
//!   B keeps its hardware links): as netsim's partition with processes, both stop
//!   (PeerLost or PlanHorizonExhausted) and the box is held.
//! - `docker pause` of B for 2 s mid-turn (a frozen computer, both of B's processes): the same
//!   outcome as SIGSTOP of both of B's processes for 2 s (tests/run_faults.rs): 2 s is inside
//!   A's ride-through of B's silence (2.8 s), and B, thawed, finds its own links' inputs 2 s
//!   old and stops the team for them (LinkDown, member 2, at both); the box is held.
//! - netsim in its own container, 20 % bursty loss on the bus: exp1 completes, as with processes.
//! - SIGTERM to `palanquin run --containers` mid-turn: the operator's stop, the box held, the
//!   report written, and no container or network left.
//!
//! "Mid-turn" is exp1's arc, the instant the process tests use ([`EXP1_MID_TURN_S`]); every
//! test also checks, from `palanquin sim` of the same scenario, that the instant is in the
//! turn (the formation frame's curvature there is the arc's).
//!
//! The image is built once per test binary from the test build's binaries
//! (`palanquin image build --bin-dir`, tag [`IMAGE`]). Every run's containers and networks carry
//! its project's label; [`Project`]'s `Drop` removes whatever is left on every path, and each
//! test asserts that `palanquin run` itself left nothing. Needs a Docker Engine (as root on the
//! project's machines and in CI); where none answers each test says why it is skipped, and
//! fails instead where `CI` is set (`palanquin_rt::capability`).

use palanquin_cli::docker;
use palanquin_cli::run::{ContainerOptions, Progress, RunOptions, RunResult, run};
use palanquin_cli::scenario::Scenario;
use palanquin_rt::capability::{Capability, skip};
use palanquin_tests::{
    RunDir, assert_held, assert_stopped, base_port, bin_dir, exit_signal, json, load, logs,
    scenario_path, turn,
};
use std::path::Path;
use std::process::Command;
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// The image the tests build and share.
const IMAGE: &str = "palanquin:test";

/// Plant time of experiment 1's tightest point, in its 1.5 m arc (tests/run_faults.rs), s.
const EXP1_MID_TURN_S: f64 = 10.0;

/// The engine and the image, once per test binary; `None` (after a visible skip) when no
/// engine answers.
fn image() -> Option<&'static str> {
    static BUILT: OnceLock<Result<(), String>> = OnceLock::new();
    let built = BUILT.get_or_init(|| {
        let v = docker::engine().map_err(|e| format!("{e:#}"))?;
        let t = Instant::now();
        let b = palanquin_cli::image::build(&bin_dir(), IMAGE)
            .unwrap_or_else(|e| panic!("building the image: {e:#}"));
        eprintln!(
            "image {IMAGE}: {:.1} MB, {} files, built in {:.1} s (engine {v})",
            b.size_bytes as f64 / 1e6,
            b.files,
            t.elapsed().as_secs_f64()
        );
        Ok(())
    });
    match built {
        Ok(()) => Some(IMAGE),
        Err(why) => {
            skip(
                Capability::Docker,
                format!("no Docker Engine answers: {why}"),
            );
            None
        }
    }
}

/// A run's project: removes whatever of it is left when dropped (a failed test included).
struct Project(String);

impl Project {
    fn new(tag: &str) -> Project {
        Project(format!("pqt{}{tag}", std::process::id()))
    }

    fn container(&self, group: &str) -> String {
        palanquin_cli::compose::container_name(&self.0, group)
    }

    fn network(&self, net: palanquin_cli::compose::Net) -> String {
        palanquin_cli::compose::network_name(&self.0, net)
    }

    /// Asserts that `palanquin run` left no container or network of this project.
    fn assert_nothing_left(&self) {
        let (c, n) = docker::leftovers(&self.0);
        assert!(
            c.is_empty() && n.is_empty(),
            "left behind: containers {c:?}, networks {n:?}"
        );
    }
}

impl Drop for Project {
    fn drop(&mut self) {
        if let Err(e) = docker::remove(&self.0) {
            eprintln!("clean-up: {e:#}");
        }
    }
}

/// `docker ARGS`, which must succeed.
fn docker_do(args: &[&str]) {
    let o = Command::new("docker")
        .args(args)
        .output()
        .expect("docker runs");
    assert!(
        o.status.success(),
        "docker {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Runs `scn` in containers of `project`, calling `fault` with each progress report.
fn run_in_containers(
    scn: &Scenario,
    dir: &RunDir,
    project: &Project,
    slot: u16,
    via_netsim: bool,
    fault: &mut dyn FnMut(&Progress),
) -> RunResult {
    let image = IMAGE.to_string();
    let opts = RunOptions {
        out: dir.0.clone(),
        seed: scn.sim.seed,
        via_netsim,
        rt: None,
        load: 0,
        base_port: base_port(slot),
        bin_dir: Some(bin_dir()),
        multicast: None,
        containers: Some(ContainerOptions {
            image,
            project: project.0.clone(),
        }),
        record: false,
        scenario_file: None,
    };
    let t = Instant::now();
    let r = run(scn, &opts, fault).unwrap_or_else(|e| panic!("run: {e:#}\n{}", logs(&dir.0)));
    eprintln!(
        "{}: {:.1} s of wall time, {:.1} s of plant time, ended by {}",
        project.0,
        t.elapsed().as_secs_f64(),
        r.record.summary.duration_s,
        r.file.ended_by
    );
    project.assert_nothing_left();
    r
}

/// Checks from `palanquin sim` of `scn` that plant time `at` is inside its turn: the
/// formation frame's heading turns there at the arc's rate (at least 80 % of the highest).
fn assert_mid_turn(scn: &Scenario, at: f64) {
    let rec = palanquin_cli::sim::run(scn, scn.sim.seed, &mut |_| {}).expect("sim runs");
    let team = palanquin_cli::team::build(scn, scn.sim.seed).expect("the team builds");
    let frame_name = scn
        .task
        .frame
        .clone()
        .unwrap_or_else(|| scn.task.leader.clone());
    let i = team
        .members
        .iter()
        .position(|m| m.name == frame_name)
        .expect("the frame is a member");
    let frame = &rec.series[i];
    let rate = |k: usize| {
        let (a, b) = (&frame[k - 1], &frame[k]);
        let dt = b.t - a.t;
        let mut dh = b.pose[2] - a.pose[2];
        while dh > std::f64::consts::PI {
            dh -= 2.0 * std::f64::consts::PI;
        }
        while dh < -std::f64::consts::PI {
            dh += 2.0 * std::f64::consts::PI;
        }
        if dt > 0.0 { (dh / dt).abs() } else { 0.0 }
    };
    let max = (1..frame.len()).map(rate).fold(0.0, f64::max);
    let k = frame
        .iter()
        .position(|s| s.t >= at)
        .expect("the instant is in the run");
    let here = rate(k.max(1));
    assert!(
        here >= 0.8 * max,
        "plant time {at} s: the frame turns at {here:.3} rad/s, the arc's rate is {max:.3}"
    );
}

/// The ride-through of a silence and the plan's spacing, s (run_faults.rs: the horizon's span
/// less half the stop).
fn ride_through_s(scn: &Scenario) -> (f64, f64) {
    let team = palanquin_cli::team::build(scn, scn.sim.seed).expect("the team builds");
    let cfg = &team.members[0].config;
    let spacing = cfg.planner.spacing_ns as f64 * 1e-9;
    let span = spacing * (cfg.planner.samples - 1) as f64;
    (span - cfg.follower.stop_duration_s / 2.0, spacing)
}

/// The task completed as with processes (tests/run.rs's assertions).
fn assert_success(r: &RunResult, dir: &RunDir) {
    let s = &r.record.summary;
    assert!(
        s.success,
        "{}: {:?} at {:?}; stop {:?}\n{}",
        s.scenario,
        s.failure,
        s.failure_time,
        s.stop_reason,
        logs(&dir.0)
    );
    assert_eq!(s.stop_reason.as_deref(), Some("TaskComplete"));
    assert_eq!(r.file.ended_by, "robots exited");
    for p in &r.file.processes {
        if p.name.starts_with("robotd") {
            assert_eq!(p.code, Some(0), "{}: exit 0 = task complete", p.name);
        } else {
            assert!(p.stopped_by_run, "{} ran to the end", p.name);
            assert_eq!(p.code, Some(0), "{} exits cleanly on SIGTERM", p.name);
        }
    }
}

#[test]
fn exp1_completes_in_containers() {
    let _t = turn();
    if image().is_none() {
        return;
    }
    let p = Project::new("a");
    let dir = RunDir::new("containers-exp1");
    let r = run_in_containers(&load("exp1.toml"), &dir, &p, 0, false, &mut |_| {});
    assert_success(&r, &dir);
    // The compose file's rules hold for what ran: every daemon wrote its summary into the
    // mounted folder as the containers' non-root user, who owns the folder (the image's user
    // when the run is root's, else the caller: palanquin_cli::containers::hand_over).
    let uid = |p: &Path| {
        std::os::unix::fs::MetadataExt::uid(
            &std::fs::metadata(p).unwrap_or_else(|e| panic!("{}: {e}", p.display())),
        )
    };
    let user = uid(&dir.0);
    assert_ne!(user, 0, "the containers' user is not root");
    for f in [
        "plant.json",
        "robotd-A.json",
        "robotd-B.json",
        "arm-fw-B.json",
    ] {
        assert_eq!(
            uid(&dir.0.join(f)),
            user,
            "{f} written by the containers' user"
        );
    }
}

#[test]
fn exp6_completes_in_containers() {
    let _t = turn();
    if image().is_none() {
        return;
    }
    let p = Project::new("b");
    let dir = RunDir::new("containers-exp6");
    let r = run_in_containers(&load("exp6.toml"), &dir, &p, 1, false, &mut |_| {});
    assert_success(&r, &dir);
}

#[test]
fn docker_kill_of_robot_b_mid_turn_stops_the_team_and_holds_the_box() {
    let _t = turn();
    if image().is_none() {
        return;
    }
    let scn = load("exp1.toml");
    assert_mid_turn(&scn, EXP1_MID_TURN_S);
    let p = Project::new("c");
    let dir = RunDir::new("containers-kill");
    let b = p.container("B");
    let mut done = false;
    let r = run_in_containers(&scn, &dir, &p, 2, false, &mut |pr| {
        if !done && pr.plant_s > EXP1_MID_TURN_S {
            docker_do(&["kill", &b]);
            eprintln!("docker kill {b} at plant time {:.2} s", pr.plant_s);
            done = true;
        }
    });
    let ctx = logs(&dir.0);
    assert!(done, "the kill happened\n{ctx}");
    assert!(
        !r.record.summary.success,
        "the task cannot complete without B"
    );
    assert_eq!(exit_signal(&r, "robotd-B"), Some(libc::SIGKILL), "{ctx}");
    assert_eq!(exit_signal(&r, "arm-fw-B"), Some(libc::SIGKILL), "{ctx}");
    // As kill -9 of B's robotd (run_faults.rs): A stops for B's silence, naming member 2.
    assert_stopped(&r, &dir.0, &["A"], &["PeerLost"], &ctx);
    assert_eq!(json(&dir.0, "robotd-A.json")["stop_member"], 2, "{ctx}");
    let why = r.record.summary.failure.clone().unwrap_or_default();
    assert!(
        why.contains("PeerLost") && why.contains("member 2"),
        "failure: {why}"
    );
    // And when: at the end of A's ride-through of B's silence, as with processes (run_faults.rs
    // takes 0.15 s either side; a container's telemetry crosses one more bridge).
    let after = r.file.stopped_s[0].expect("A stopped") - r.file.last_heard_s[1].expect("B heard");
    let (ride, spacing) = ride_through_s(&scn);
    eprintln!(
        "A stopped {:.0} ms after B's last datagram (ride-through {ride:.2} s)",
        after * 1e3
    );
    assert!(
        after > ride - spacing - 0.3 && after < ride + 0.3,
        "A stopped {after:.3} s after B's last datagram, ride-through {ride:.2} s\n{ctx}"
    );
    assert_held(&dir.0, &ctx);
}

#[test]
fn docker_network_disconnect_of_robot_b_from_the_bus_mid_turn_is_a_controlled_stop() {
    let _t = turn();
    if image().is_none() {
        return;
    }
    let scn = load("exp1.toml");
    assert_mid_turn(&scn, EXP1_MID_TURN_S);
    let p = Project::new("d");
    let dir = RunDir::new("containers-partition");
    let (b, bus) = (
        p.container("B"),
        p.network(palanquin_cli::compose::Net::Bus),
    );
    let mut done = false;
    let r = run_in_containers(&scn, &dir, &p, 3, false, &mut |pr| {
        if !done && pr.plant_s > EXP1_MID_TURN_S {
            docker_do(&["network", "disconnect", &bus, &b]);
            eprintln!(
                "docker network disconnect {bus} {b} at plant time {:.2} s",
                pr.plant_s
            );
            done = true;
        }
    });
    let ctx = logs(&dir.0);
    assert!(done, "the partition happened\n{ctx}");
    // As netsim's partition of the bus with processes (run_faults.rs): both stop, held.
    assert_stopped(
        &r,
        &dir.0,
        &["A", "B"],
        &["PeerLost", "PlanHorizonExhausted"],
        &ctx,
    );
    assert_held(&dir.0, &ctx);
}

#[test]
fn docker_pause_of_robot_b_for_2_s_mid_turn_stops_the_team_and_holds_the_box() {
    let _t = turn();
    if image().is_none() {
        return;
    }
    let scn = load("exp1.toml");
    assert_mid_turn(&scn, EXP1_MID_TURN_S);
    let p = Project::new("e");
    let dir = RunDir::new("containers-pause");
    let b = p.container("B");
    let mut thaw: Option<std::thread::JoinHandle<()>> = None;
    let r = run_in_containers(&scn, &dir, &p, 4, false, &mut |pr| {
        if thaw.is_none() && pr.plant_s > EXP1_MID_TURN_S {
            docker_do(&["pause", &b]);
            eprintln!("docker pause {b} at plant time {:.2} s", pr.plant_s);
            let b = b.clone();
            thaw = Some(std::thread::spawn(move || {
                std::thread::sleep(Duration::from_secs(2));
                docker_do(&["unpause", &b]);
            }));
        }
    });
    let ctx = logs(&dir.0);
    thaw.expect("the pause happened").join().expect("unpaused");
    // As SIGSTOP of B's robotd and arm-fw for 2 s (run_faults.rs): B, thawed, stops the team
    // for its own stale links, naming itself.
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

/// What the members give as their stop reason after B's computer froze for 2 s mid-turn, with
/// processes (run_faults.rs, `freezing_robot_b_s_processes_for_2_s_mid_turn...`) as with
/// containers: B's own LinkDown (its arm-fw's state and odometry 2 s old when it thaws).
const FROZEN_B_REASONS: &[&str] = &["LinkDown"];

#[test]
fn netsim_in_its_own_container_with_20_percent_bursty_loss_exp1_completes() {
    let _t = turn();
    if image().is_none() {
        return;
    }
    let mut scn = load("exp1.toml");
    // tests/run.rs's bursty loss: Gilbert-Elliott p = 0.125, r = 0.5, both ways.
    scn.network = Some(
        palanquin_netsim::NetworkConfig::from_toml_str(
            "[network]\nseed = 5\n[[network.links]]\nname = \"A-B\"\na = \"A\"\nb = \"B\"\n\
             [network.links.both.impairment]\n\
             loss = { model = \"gemodel\", p = 0.125, r = 0.5, one_minus_h = 1.0, \
             one_minus_k = 0.0 }\n",
        )
        .expect("a valid network"),
    );
    let p = Project::new("f");
    let dir = RunDir::new("containers-netsim");
    let r = run_in_containers(&scn, &dir, &p, 5, true, &mut |_| {});
    assert_success(&r, &dir);
    let (sent, lost) = r
        .record
        .summary
        .links
        .iter()
        .fold((0, 0), |a, l| (a.0 + l.sent, a.1 + l.lost));
    let rate = lost as f64 / sent.max(1) as f64;
    eprintln!("netsim dropped {lost} of {sent} ({rate:.3})");
    assert!(
        (0.12..0.30).contains(&rate),
        "netsim dropped {lost} of {sent} ({rate:.3}); expected about 20 %"
    );
    assert!(
        json(&dir.0, "netsim.state.json")["daemons"][0]["name"] == "netsim",
        "netsim ran in its own container"
    );
}

#[test]
fn sigterm_to_palanquin_run_containers_mid_turn_stops_the_team_and_leaves_nothing() {
    let _t = turn();
    if image().is_none() {
        return;
    }
    let p = Project::new("g");
    let dir = RunDir::new("containers-sigterm");
    let mut child = Command::new(palanquin_tests::bin("palanquin"))
        .args([
            "run",
            "--quiet",
            "--containers",
            "--image",
            IMAGE,
            "--project",
            &p.0,
        ])
        .arg("--base-port")
        .arg(base_port(6).to_string())
        .arg("--out")
        .arg(&dir.0)
        .arg(scenario_path("exp1.toml"))
        .stdout(std::process::Stdio::null())
        .spawn()
        .expect("palanquin runs");
    let plant_log = dir.0.join("plant.log");
    let started = |t: &str| std::fs::read_to_string(&plant_log).is_ok_and(|l| l.contains(t));
    let deadline = Instant::now() + Duration::from_secs(90);
    while Instant::now() < deadline && !started("physics starts") {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(
        started("physics starts"),
        "the physics never started\n{}",
        logs(&dir.0)
    );
    std::thread::sleep(Duration::from_secs_f64(EXP1_MID_TURN_S));
    let (running, _) = docker::leftovers(&p.0);
    assert_eq!(running.len(), 3, "plant, A and B run: {running:?}");
    let _ = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status();
    let deadline = Instant::now() + Duration::from_secs(60);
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
        "exit 1 (not complete)\n{ctx}"
    );
    p.assert_nothing_left();
    for f in ["summary.json", "report.html", "run.json"] {
        assert!(dir.0.join(f).exists(), "{f} written\n{ctx}");
    }
    assert_eq!(json(&dir.0, "run.json")["ended_by"], "signal");
    for name in ["A", "B"] {
        let j = json(&dir.0, &format!("robotd-{name}.json"));
        assert_eq!(j["stop_reason"], "Operator", "robotd {name}: {j}\n{ctx}");
    }
    assert_held(&dir.0, &ctx);
}
