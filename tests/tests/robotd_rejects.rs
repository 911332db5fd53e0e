//! What robotd refuses, and that an operator can see it (issue 12, item 5): robotd's library
//! body (`palanquin_robot::daemon::run`) in this process over loopback, with a stand-in plant
//! (ideal platforms answering DriveCmds with sealed Odometry).
//!
//! - a spray of bad datagrams (a stranger's key, garbage, oversize, another team, an unknown
//!   sender, replays) is counted by reason in the summary's `rejects`, and robotd lives on;
//! - a member with the wrong team key is named as such, and the start deadline ends the wait
//!   with that reason (in-process, and the binary's exit code 1);
//! - a capture of an earlier run, replayed at a freshly booted robotd while its peer is down,
//!   is refused and counted (`old_incarnation`) when robotd keeps its incarnation floors, and
//!   accepted without them (the hole this closes).

mod fixtures;

use fixtures::{KEY, Plant, Platform, TEAM, addr, bind, place, robotd_config, spawn};
use palanquin_follower::PlatformKind;
use palanquin_formation::pose::Pose2;
use palanquin_proto::message::{self as m};
use palanquin_proto::{MAX_DATAGRAM, Sealer, TeamKey};
use palanquin_robot::Mission;
use palanquin_robot::config::{Peer, RobotdConfig};
use palanquin_robot::daemon::Options;
use palanquin_robot::summary::Summary;
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Robots 1 (leader) and 2 carry 5 m along x.
fn mission() -> Mission {
    Mission {
        task_id: 1,
        initial_leader: 1,
        members: vec![place(1), place(2)],
        start: Pose2::default(),
        waypoints: vec![[5.0, 0.0]],
        known_obstacles: Vec::new(),
    }
}

/// Robot `id`'s file: its bus peer (the other robot) at `peer`, its DriveCmds to `plant`.
fn config(
    id: u16,
    bus: SocketAddr,
    peer: SocketAddr,
    hw: SocketAddr,
    plant: SocketAddr,
) -> RobotdConfig {
    let kind = if id == 1 {
        PlatformKind::Omni
    } else {
        PlatformKind::Diff
    };
    let peers = vec![Peer {
        id: 3 - id,
        addr: peer,
    }];
    robotd_config(id, kind, bus, peers, hw, plant, &[mission()])
}

/// Sends `datagrams` to `to` from `from`, a few at a time, so the receiver's socket buffer
/// never overflows (every one sent should arrive).
fn spray(from: &UdpSocket, to: SocketAddr, datagrams: impl IntoIterator<Item = Vec<u8>>) -> u64 {
    let mut n = 0;
    for d in datagrams {
        if from.send_to(&d, to).is_ok() {
            n += 1;
        }
        if n % 50 == 0 {
            std::thread::sleep(Duration::from_millis(2));
        }
    }
    n
}

fn sealed(sealer: &mut Sealer, t: u64, msg: &m::Message) -> Vec<u8> {
    let mut buf = [0u8; MAX_DATAGRAM];
    let n = sealer.seal(t, 2, msg, &mut buf).unwrap();
    buf[..n].to_vec()
}

/// `got` is what was sent, but for at most 2 % lost on loopback under load.
fn about(got: u64, sent: u64, what: &str) {
    assert!(
        got <= sent && got * 100 >= sent * 98,
        "{what}: {got} counted of {sent} sent"
    );
}

/// Member 2 alone, its peer (member 1) a socket of the test's: robotd's configuration, its bus
/// and hardware sockets, the peer's socket, and a plant serving its platform at the origin
/// under `plant_incarnation`.
fn member_two(plant_incarnation: u32) -> (RobotdConfig, UdpSocket, UdpSocket, UdpSocket, Plant) {
    let (bus, hw, plant_sock, peer) = (bind(), bind(), bind(), bind());
    let cfg = config(2, addr(&bus), addr(&peer), addr(&hw), addr(&plant_sock));
    let plant = Plant::start(vec![Platform::new(
        2,
        plant_sock,
        addr(&hw),
        Pose2::default(),
        plant_incarnation,
    )]);
    (cfg, bus, hw, peer, plant)
}

#[test]
fn a_spray_of_bad_datagrams_is_counted_by_reason_and_robotd_lives_on() {
    let (cfg, bus, hw, _peer, plant) = member_two(1);
    let (bus_addr, hw_addr) = (addr(&bus), addr(&hw));
    let shutdown = Arc::new(AtomicBool::new(false));
    let d = spawn(cfg, bus, hw, Options::default(), shutdown.clone());

    let key = TeamKey::from_bytes(KEY);
    let leave: m::Message = m::Leave { member: 1 }.into();
    let mut stranger = Sealer::new(TeamKey::from_bytes([1; 32]), TEAM, 1, 1);
    let mut other_team = Sealer::new(key.clone(), 9, 1, 1);
    let mut outsider = Sealer::new(key.clone(), TEAM, 77, 1);
    let mut peer_sealer = Sealer::new(key.clone(), TEAM, 1, 1);
    let sprayer = bind();
    // `n` Leaves sealed by `sealer` at times 0..n, sprayed at `to`.
    let spray_leaves = |sealer: &mut Sealer, n: u64, to: SocketAddr| {
        spray(&sprayer, to, (0..n).map(|t| sealed(sealer, t, &leave)))
    };
    let bad_mac = spray_leaves(&mut stranger, 3000, bus_addr);
    let garbage = spray(
        &sprayer,
        bus_addr,
        (0..2000u32).map(|i| {
            let mut g = vec![b'X'; 100];
            g[2..6].copy_from_slice(&i.to_le_bytes());
            g
        }),
    );
    let oversize = spray(
        &sprayer,
        bus_addr,
        (0..500).map(|_| vec![0u8; MAX_DATAGRAM + 1]),
    );
    let wrong_team = spray_leaves(&mut other_team, 1000, bus_addr);
    let unknown = spray_leaves(&mut outsider, 1000, bus_addr);
    // One authentic datagram of member 1, then 1000 copies of it.
    let now = palanquin_rt::monotonic_now_ns();
    let genuine = sealed(&mut peer_sealer, now, &leave);
    let copies = spray(&sprayer, bus_addr, std::iter::repeat_n(genuine, 1001)) - 1;
    let hw_bad = spray_leaves(&mut stranger, 1000, hw_addr);
    std::thread::sleep(Duration::from_millis(500));
    assert!(!d.is_finished(), "robotd lives through the spray");
    shutdown.store(true, Ordering::Relaxed);
    let s = d.join().unwrap().expect("robotd ran");
    plant.stop();

    let bus = &s.rejects["bus"];
    about(bus.reason("bad_mac"), bad_mac, "bad MAC");
    about(bus.reason("bad_magic"), garbage, "garbage");
    about(bus.reason("bad_length"), oversize, "oversize");
    about(bus.reason("wrong_team"), wrong_team, "wrong team");
    about(bus.reason("unknown_sender"), unknown, "unknown sender");
    about(bus.reason("replayed"), copies, "replays");
    assert_eq!(bus.by_reason.len(), 6, "no other reason: {bus:?}");
    assert_eq!(s.bus_rejected, bus.total);
    assert_eq!(s.bus_accepted, 1, "only the genuine datagram");
    // Replays are charged to member 1 on its link; the rest to their source address.
    assert_eq!(s.peers[0].rejected, bus.reason("replayed"));
    assert_eq!(bus.charged_to(1), bus.reason("replayed"));
    assert_eq!(
        bus.by_source[&addr(&sprayer).to_string()]
            .values()
            .sum::<u64>(),
        bus.total
    );
    let hw = &s.rejects["hw"];
    about(hw.reason("bad_mac"), hw_bad, "hardware bad MAC");
    assert_eq!(hw.by_reason.len(), 1, "{hw:?}");
    assert_eq!(s.hw_rejected, hw.total);
    assert!(s.hw_accepted > 50, "the plant's odometry still arrived");
    // The JSON an operator reads.
    let json = serde_json::to_value(&s).unwrap();
    assert_eq!(
        json["rejects"]["bus"]["by_reason"]["bad_mac"],
        bus.reason("bad_mac")
    );
}

#[test]
fn a_member_with_the_wrong_key_is_named_and_the_start_deadline_ends_the_wait() {
    let (cfg, bus, hw, peer, plant) = member_two(1);
    let peer_addr = addr(&peer);
    let bus_addr = addr(&bus);
    let shutdown = Arc::new(AtomicBool::new(false));
    let opts = Options {
        start_deadline: Some(Duration::from_millis(1500)),
        wait_report: Duration::from_millis(300),
        ..Options::default()
    };
    let started = Instant::now();
    let d = spawn(cfg, bus, hw, opts, shutdown.clone());
    // Member 1 with another team key, from its configured address, at 50 Hz.
    let stop_peer = Arc::new(AtomicBool::new(false));
    let sender = {
        let stop = stop_peer.clone();
        std::thread::spawn(move || {
            let mut sealer = Sealer::new(TeamKey::from_bytes([3; 32]), TEAM, 1, 1);
            let mut n = 0u64;
            while !stop.load(Ordering::Relaxed) {
                let d = sealed(&mut sealer, n, &m::Leave { member: 1 }.into());
                let _ = peer.send_to(&d, bus_addr);
                n += 1;
                std::thread::sleep(Duration::from_millis(20));
            }
        })
    };
    let deadline = Instant::now() + Duration::from_secs(10);
    while !d.is_finished() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(20));
    }
    let took = started.elapsed();
    shutdown.store(true, Ordering::Relaxed);
    stop_peer.store(true, Ordering::Relaxed);
    sender.join().unwrap();
    let s = d.join().unwrap().expect("robotd ran");
    plant.stop();
    assert!(
        took >= Duration::from_millis(1400) && took < Duration::from_secs(5),
        "ended by the deadline: {took:?}"
    );
    assert_eq!(s.stop_reason.as_deref(), Some("StartDeadline"), "{s:#?}");
    let why = s.start_failure.as_deref().unwrap_or_default();
    let expect = format!("bus: no valid datagram from member 1 ({peer_addr}) yet; ");
    assert!(why.contains(&expect), "{why}");
    assert!(
        why.contains(&format!(
            "datagrams from {peer_addr} failed the MAC: wrong team key?"
        )),
        "{why}"
    );
    assert!(!why.contains("plant"), "the plant was heard: {why}");
    assert!(s.rejects["bus"].reason("bad_mac") >= 50, "{:?}", s.rejects);
}

#[test]
fn the_robotd_binary_exits_1_at_its_start_deadline_and_says_why() {
    let dir = palanquin_tests::RunDir::new("robotd-start-deadline");
    let dir = dir.path();
    TeamKey::write_new(dir.join("team.key"), &KEY).unwrap();
    let (bus, hw, plant, peer) = (bind(), bind(), bind(), bind());
    let cfg = config(2, addr(&bus), addr(&peer), addr(&hw), addr(&plant));
    drop((bus, hw));
    let path = dir.join("robotd-2.toml");
    std::fs::write(&path, toml::to_string(&cfg).unwrap()).unwrap();
    let summary = dir.join("robotd-2.json");
    let started = Instant::now();
    let out = std::process::Command::new(palanquin_tests::bin("robotd"))
        .arg("--config")
        .arg(&path)
        .args(["--start-deadline-s", "1.0", "--duration", "20", "--summary"])
        .arg(&summary)
        .output()
        .unwrap();
    assert!(started.elapsed() < Duration::from_secs(10));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("no team within the start deadline of 1 s"),
        "{stderr}"
    );
    assert!(
        stderr.contains("no valid datagram from member 1"),
        "{stderr}"
    );
    assert!(
        stderr.contains("hw: no valid datagram from plant"),
        "{stderr}"
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    assert_eq!(s["stop_reason"], "StartDeadline");
    let out = std::process::Command::new(palanquin_tests::bin("robotd"))
        .arg("--config")
        .arg(&path)
        .args(["--start-deadline-s", "0"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("--start-deadline-s 0: must be a positive"),
        "{stderr}"
    );
}

/// Robot 2 in a fresh boot, its peer down, the stand-in plant up (a new plant boot,
/// `plant_incarnation`); `capture` replayed at its bus as it was captured, 20 ms apart.
/// Returns its summary and how far its platform moved, m.
fn replay_at_fresh_robot(
    capture: &[Vec<u8>],
    floors: Option<&std::path::Path>,
    plant_incarnation: u32,
) -> (Summary, f64) {
    let (cfg, bus, hw, _peer, plant) = member_two(plant_incarnation);
    let bus_addr = addr(&bus);
    let shutdown = Arc::new(AtomicBool::new(false));
    let opts = Options {
        floors: floors.map(|p| p.to_path_buf()),
        ..Options::default()
    };
    let d = spawn(cfg, bus, hw, opts, shutdown.clone());
    std::thread::sleep(Duration::from_millis(300));
    let attacker = bind();
    for datagram in capture {
        attacker.send_to(datagram, bus_addr).unwrap();
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(Duration::from_millis(300));
    shutdown.store(true, Ordering::Relaxed);
    let s = d.join().unwrap().expect("robotd ran");
    let poses = plant.stop();
    (s, poses[0].x.hypot(poses[0].y))
}

#[test]
fn a_replayed_capture_of_an_earlier_run_is_refused_after_a_reboot_with_floors() {
    let dir = palanquin_tests::RunDir::new("robotd-replay");
    let floors = dir.path().join("robotd-2.floors");

    // Session 1: robots 1 and 2 carry; every bus datagram of robot 1 to robot 2 passes a
    // tap that records it.
    let (bus1, bus2, hw1, hw2, tap) = (bind(), bind(), bind(), bind(), bind());
    let (p1, p2) = (bind(), bind());
    let cfg1 = config(1, addr(&bus1), addr(&tap), addr(&hw1), addr(&p1));
    let cfg2 = config(2, addr(&bus2), addr(&bus1), addr(&hw2), addr(&p2));
    let plant = Plant::start(vec![
        Platform::new(1, p1, addr(&hw1), Pose2::new(1.3, 0.0, 0.0), 1),
        Platform::new(2, p2, addr(&hw2), Pose2::default(), 1),
    ]);
    let capture = Arc::new(Mutex::new(Vec::<Vec<u8>>::new()));
    let tap_stop = Arc::new(AtomicBool::new(false));
    let tap_thread = {
        let (capture, stop, to) = (capture.clone(), tap_stop.clone(), addr(&bus2));
        tap.set_read_timeout(Some(Duration::from_millis(20)))
            .unwrap();
        std::thread::spawn(move || {
            let mut buf = [0u8; 2048];
            while !stop.load(Ordering::Relaxed) {
                if let Ok(n) = tap.recv(&mut buf) {
                    capture.lock().unwrap().push(buf[..n].to_vec());
                    let _ = tap.send_to(&buf[..n], to);
                }
            }
        })
    };
    let shutdown = Arc::new(AtomicBool::new(false));
    let opts2 = Options {
        floors: Some(floors.clone()),
        ..Options::default()
    };
    let r1 = spawn(cfg1, bus1, hw1, Options::default(), shutdown.clone());
    let r2 = spawn(cfg2, bus2, hw2, opts2, shutdown.clone());
    // Until the carry is under way: robot 2 has driven 0.3 m.
    let deadline = Instant::now() + Duration::from_secs(30);
    while plant.poses()[1].x < 0.3 && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(20));
    }
    let moved_in_session_1 = plant.poses()[1].x;
    shutdown.store(true, Ordering::Relaxed);
    let (s1, s2) = (r1.join().unwrap().unwrap(), r2.join().unwrap().unwrap());
    tap_stop.store(true, Ordering::Relaxed);
    tap_thread.join().unwrap();
    plant.stop();
    assert!(
        moved_in_session_1 >= 0.3,
        "session 1 carried: {s1:#?} {s2:#?}"
    );
    let capture = capture.lock().unwrap().clone();
    assert!(capture.len() > 50, "{} datagrams captured", capture.len());
    let kept = std::fs::read_to_string(&floors).unwrap();
    assert!(
        kept.lines().any(|l| l.starts_with("1 ")),
        "member 1's floor: {kept}"
    );

    // Session 2: robot 2 boots again, robot 1 is down, the capture is replayed: every
    // datagram is refused as a previous boot's, counted, and the robot does not move.
    let (s, moved) = replay_at_fresh_robot(&capture, Some(&floors), 2);
    let bus = &s.rejects["bus"];
    about(
        bus.reason("old_incarnation"),
        capture.len() as u64,
        "replay refused",
    );
    assert_eq!(s.bus_accepted, 0, "{s:#?}");
    assert_eq!(s.peers[0].accepted, 0);
    assert_eq!(s.peers[0].rejected, bus.reason("old_incarnation"));
    assert!(moved < 1e-3, "robot 2 moved {moved} m on a replayed plan");
    assert!(
        s.hw_accepted > 50,
        "the new plant boot was accepted: {s:#?}"
    );

    // Without floors the same replay drives the freshly booted robot: the hole closed above.
    let (s, _) = replay_at_fresh_robot(&capture, None, 3);
    assert!(
        s.bus_accepted * 2 > capture.len() as u64,
        "without floors the capture is taken: {} of {}",
        s.bus_accepted,
        capture.len()
    );
}
