//! robotd over loopback UDP, as real processes and as the daemon's library body in one process:
//! three daemons run a sequence of two tasks and robot 3, on standby through task 1, joins for
//! task 2. The plant is a stand-in in this test
//! (ideal platforms integrating the DriveCmds and answering with sealed Odometry), so only
//! robotd and its sockets, clocks and fan-out are under test. Every robot has a stiff arm (no
//! arm-fw). Timeouts are wide (1.5 s) so a loaded machine cannot make the test flaky; it
//! takes about 12 s of wall time.

mod fixtures;

use fixtures::{KEY, Plant, Platform, addr, bind, place, robotd_config, spawn};
use palanquin_follower::PlatformKind;
use palanquin_formation::pose::Pose2;
use palanquin_proto::TeamKey;
use palanquin_robot::Mission;
use palanquin_robot::config::{Peer, RobotdConfig};
use palanquin_robot::daemon::Options;
use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Task 1 carries 1 m from x = 0 with robots 1 and 2; task 2 the next metre with 1, 2, 3.
fn tasks() -> Vec<Mission> {
    [(1u32, vec![1u16, 2]), (2, vec![1, 2, 3])]
        .into_iter()
        .map(|(task_id, ids)| {
            let x0 = task_id as f64 - 1.0;
            Mission {
                task_id,
                initial_leader: 1,
                members: ids.into_iter().map(place).collect(),
                start: Pose2::new(x0, 0.0, 0.0),
                waypoints: vec![[x0 + 1.0, 0.0]],
                known_obstacles: Vec::new(),
            }
        })
        .collect()
}

fn free_addr() -> SocketAddr {
    // Bound and released: the daemon binds it right after (loopback, no other users).
    UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .expect("a free loopback port")
}

const IDS: [u16; 3] = [1, 2, 3];

/// The three daemons' files for bus sockets `bus`, hardware sockets `hw` and the stand-in
/// plant's sockets `plant`, and the stand-in platforms.
fn team(
    bus: &[SocketAddr],
    hw: &[SocketAddr],
    plant: Vec<UdpSocket>,
) -> (Vec<RobotdConfig>, Vec<Platform>) {
    let kinds = [PlatformKind::Omni, PlatformKind::Diff, PlatformKind::Omni];
    let starts = [
        Pose2::new(1.3, 0.0, 0.0),
        Pose2::default(),
        Pose2::new(1.65, 0.7, 0.0),
    ];
    let mut cfgs = Vec::new();
    let mut platforms = Vec::new();
    for ((i, &id), socket) in IDS.iter().enumerate().zip(plant) {
        let peers = IDS
            .iter()
            .zip(bus)
            .filter(|(p, _)| **p != id)
            .map(|(&p, &addr)| Peer { id: p, addr })
            .collect();
        let (bus, plant) = (bus[i], addr(&socket));
        let cfg = robotd_config(id, kinds[i], bus, peers, hw[i], plant, &tasks());
        cfgs.push(cfg);
        platforms.push(Platform::new(id, socket, hw[i], starts[i], 1));
    }
    (cfgs, platforms)
}

fn plant_sockets() -> Vec<UdpSocket> {
    IDS.iter().map(|_| bind()).collect()
}

/// Both tasks completed by every robot, robot 3 joined for the second, and the platforms
/// carried 1 m per task.
fn assert_two_tasks_and_a_join(summaries: &[serde_json::Value], poses: &[Pose2]) {
    for s in summaries {
        assert_eq!(s["stop_reason"], "TaskComplete", "{s:#}");
        assert_eq!(s["task_id"], 2, "{s:#}");
        assert_eq!(s["roster"], serde_json::json!([1, 2, 3]), "{s:#}");
        let roster_notes = s["notes"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|n| n["kind"] == "roster")
            .count();
        assert!(roster_notes >= 2, "joined + task started: {s:#}");
    }
    let leader_notes: Vec<String> = summaries[0]["notes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n["detail"].as_str().unwrap().to_string())
        .collect();
    assert!(
        leader_notes.contains(&"robot 3 asks to join: taken at the next task".to_string()),
        "{leader_notes:?}"
    );
    // Each task carried the formation 1 m; robot 3 only in the second.
    assert!((poses[0].x - 3.3).abs() < 0.1, "{poses:?}");
    assert!((poses[1].x - 2.0).abs() < 0.1, "{poses:?}");
    assert!(
        (poses[2].x - 2.65).abs() < 0.1 && (poses[2].y - 0.7).abs() < 0.1,
        "{poses:?}"
    );
}

#[test]
fn three_robotd_in_one_process_run_two_tasks_over_loopback() {
    // The daemons' library body on sockets bound here (no files, no processes, no port race).
    let bus: Vec<UdpSocket> = IDS.iter().map(|_| bind()).collect();
    let hw: Vec<UdpSocket> = IDS.iter().map(|_| bind()).collect();
    let addrs = |v: &[UdpSocket]| -> Vec<SocketAddr> { v.iter().map(addr).collect() };
    let (cfgs, platforms) = team(&addrs(&bus), &addrs(&hw), plant_sockets());
    let plant = Plant::start(platforms);
    let shutdown = Arc::new(AtomicBool::new(false));
    let daemons: Vec<_> = cfgs
        .into_iter()
        .zip(bus.into_iter().zip(hw))
        .map(|(cfg, (bus, hw))| spawn(cfg, bus, hw, Options::default(), shutdown.clone()))
        .collect();
    // Each daemon ends by itself (exit at rest); the shutdown flag is the backstop.
    let deadline = Instant::now() + Duration::from_secs(90);
    while daemons.iter().any(|d| !d.is_finished()) && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(50));
    }
    let timed_out = daemons.iter().any(|d| !d.is_finished());
    shutdown.store(true, Ordering::Relaxed);
    let summaries: Vec<serde_json::Value> = daemons
        .into_iter()
        .map(|d| serde_json::to_value(d.join().unwrap().expect("robotd runs")).unwrap())
        .collect();
    let poses = plant.stop();
    assert!(!timed_out, "every daemon exited at rest: {summaries:#?}");
    assert_two_tasks_and_a_join(&summaries, &poses);
}

#[test]
fn a_shutdown_ends_a_robotd_that_has_no_team() {
    // Robot 2 alone: its peers never answer; the shutdown flag ends it within a poll.
    let (bus, hardware) = (bind(), bind());
    let peers = [addr(&bind()), addr(&bus), addr(&bind())];
    let (cfgs, _) = team(&peers, &[addr(&hardware); 3], plant_sockets());
    let cfg = cfgs[1].clone();
    let shutdown = Arc::new(AtomicBool::new(false));
    let d = spawn(cfg, bus, hardware, Options::default(), shutdown.clone());
    std::thread::sleep(Duration::from_millis(300));
    assert!(!d.is_finished(), "it waits for its team");
    let asked = Instant::now();
    shutdown.store(true, Ordering::Relaxed);
    let s = d.join().unwrap().expect("robotd runs");
    assert!(
        asked.elapsed() < Duration::from_secs(2),
        "{:?}",
        asked.elapsed()
    );
    assert_eq!(s.stop_reason, None);
    assert!(
        s.waiting_ticks > 10,
        "no odometry: it only waited ({} ticks)",
        s.waiting_ticks
    );
}

#[test]
fn robotd_runs_two_tasks_and_a_standby_robot_joins_the_second() {
    let run_dir = palanquin_tests::RunDir::new("roster-daemons");
    let dir = run_dir.path();
    TeamKey::write_new(dir.join("team.key"), &KEY).unwrap();
    let bus: Vec<SocketAddr> = IDS.iter().map(|_| free_addr()).collect();
    let hw: Vec<SocketAddr> = IDS.iter().map(|_| free_addr()).collect();
    let (cfgs, platforms) = team(&bus, &hw, plant_sockets());
    let mut children = Vec::new();
    let rt_leader = palanquin_rt::sys::may_use_fifo();
    for cfg in &cfgs {
        let id = cfg.id;
        let file = dir.join(format!("robotd-{id}.toml"));
        std::fs::write(&file, toml::to_string(cfg).unwrap()).unwrap();
        // The leader runs under --rt where SCHED_FIFO is allowed (root here).
        let rt: &[&str] = if id == 1 && rt_leader {
            &["--rt", "20"]
        } else {
            &[]
        };
        let child = std::process::Command::new(palanquin_tests::bin("robotd"))
            .arg("--config")
            .arg(&file)
            .arg("--summary")
            .arg(dir.join(format!("robotd-{id}.json")))
            .args(["--duration", "60"])
            .args(rt)
            .stderr(std::process::Stdio::null())
            .spawn()
            .expect("robotd starts");
        children.push(child);
    }
    if rt_leader {
        // Its loop at the asked priority, its receivers just below.
        let pid = children[0].id();
        let fifo = |p| (palanquin_rt::Policy::Fifo, p);
        let wait = Duration::from_secs(10);
        let seen = |name, p| palanquin_rt::sys::await_thread_scheduling(pid, name, fifo(p), wait);
        assert_eq!(seen("robotd", 20), Some(fifo(20)), "control loop");
        assert_eq!(seen("rx-bus", 19), Some(fifo(19)), "bus receiver");
        assert_eq!(seen("rx-hw", 19), Some(fifo(19)), "hardware receiver");
        assert_eq!(seen("robotd-io", 19), Some(fifo(19)), "IO runtime");
    } else {
        // The test goes on without --rt; the skip of that part is said (and refused in CI).
        palanquin_rt::capability::skip(
            palanquin_rt::capability::Capability::SchedFifo,
            "the leader runs without --rt (run as root to test it)",
        );
    }
    let plant = Plant::start(platforms);
    let deadline = Instant::now() + Duration::from_secs(90);
    let mut codes = vec![None; children.len()];
    while codes.iter().any(Option::is_none) && Instant::now() < deadline {
        for (c, code) in children.iter_mut().zip(codes.iter_mut()) {
            if code.is_none()
                && let Ok(Some(s)) = c.try_wait()
            {
                *code = Some(s.code());
            }
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    for (c, code) in children.iter_mut().zip(&codes) {
        if code.is_none() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
    let poses = plant.stop();
    let summaries: Vec<serde_json::Value> = IDS
        .iter()
        .map(|id| {
            let text = std::fs::read_to_string(dir.join(format!("robotd-{id}.json")))
                .expect("robotd wrote its summary");
            serde_json::from_str(&text).unwrap()
        })
        .collect();
    assert_eq!(
        codes,
        vec![Some(Some(0)); 3],
        "exit codes; summaries {summaries:#?}"
    );
    assert_two_tasks_and_a_join(&summaries, &poses);
}
