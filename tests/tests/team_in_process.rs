//! Whole teams in this one process over real loopback sockets: the plant, every arm-fw and
//! every robotd run their daemons' library bodies (`run(config, key, bound sockets, rt,
//! shutdown)`) on the configurations `palanquin export` writes, each on its own threads,
//! exactly as the binaries run them, but without a process between them. Experiment 1 carries
//! the box to the goal with unicast fan-out; experiment 6 carries the board with every
//! broadcast sent once to a multicast group on loopback. Every robotd exits at rest by
//! itself; the shutdown flag ends the plant and the arm-fw.

use palanquin_arm_fw::daemon::ArmFwConfig;
use palanquin_cli::deploy::{self, Layout};
use palanquin_cli::{scenario, team};
use palanquin_plant::WorldConfig;
use palanquin_plant::daemon::Summary as PlantSummary;
use palanquin_plant::daemon::{PlantDaemonConfig, Sockets as PlantSockets};
use palanquin_proto::TeamKey;
use palanquin_proto::config_file::parse_toml;
use palanquin_robot::config::RobotdConfig;
use palanquin_robot::daemon::{Options, Sockets as RobotSockets};
use palanquin_robot::summary::Summary;
use palanquin_rt::RtRequest;
use palanquin_tests::{base_port, scenario_path, turn};
use std::net::{Ipv4Addr, SocketAddrV4, UdpSocket};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// What a team's in-process run ended with.
struct Ended {
    robotds: Vec<Summary>,
    plant: PlantSummary,
    /// The object's start pose.
    start: [f64; 3],
    /// Every robotd exited by itself (at rest after the task).
    by_themselves: bool,
    arm_fw_steps: Vec<u64>,
}

/// Runs `scenario`'s team from its exported files on ports from `base_port(slot)`.
fn carry(scenario: &str, slot: u16, multicast: Option<SocketAddrV4>) -> Ended {
    let scn = scenario::load(&scenario_path(scenario)).expect("the scenario loads");
    let team = team::build(&scn, 1).expect("the team builds");
    let mut layout = Layout::loopback(base_port(slot), team.members.len());
    layout.collector_host = None;
    layout.multicast = multicast;
    let d = deploy::plan(&scn, &team, 1, &layout).expect("the team lays out");
    let file = |name: &str| -> Option<&str> {
        d.files
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, text)| text.as_str())
    };
    let key = TeamKey::from_bytes([0x3c; 32]);
    let shutdown = Arc::new(AtomicBool::new(false));

    let world: WorldConfig =
        parse_toml(file("world.toml").unwrap(), Path::new("world.toml")).unwrap();
    let start = match &world.object {
        Some(palanquin_plant::config::ObjectConfig::Box(b)) => b.initial_pose,
        Some(palanquin_plant::config::ObjectConfig::Board(b)) => b.initial_pose,
        other => panic!("{scenario} carries a box or a board, not {other:?}"),
    };
    let plant_cfg: PlantDaemonConfig =
        parse_toml(file("plant.toml").unwrap(), Path::new("plant.toml")).unwrap();
    let plant_sockets = PlantSockets::bind(&plant_cfg).expect("the plant's ports");
    let plant = {
        let (key, shutdown) = (key.clone(), shutdown.clone());
        std::thread::spawn(move || {
            palanquin_plant::daemon::run(
                &plant_cfg,
                world,
                key,
                plant_sockets,
                RtRequest::default(),
                &shutdown,
            )
        })
    };
    let arm_fws: Vec<_> = team
        .members
        .iter()
        .filter_map(|mb| {
            let name = format!("arm-fw-{}.toml", mb.name);
            let fw_cfg: ArmFwConfig = parse_toml(file(&name)?, Path::new(&name)).unwrap();
            let fw_socket = UdpSocket::bind(fw_cfg.bind).expect("arm-fw's port");
            let (key, shutdown) = (key.clone(), shutdown.clone());
            Some(std::thread::spawn(move || {
                palanquin_arm_fw::daemon::run(
                    &fw_cfg,
                    key,
                    fw_socket,
                    RtRequest::default(),
                    &shutdown,
                )
            }))
        })
        .collect();
    let robotds: Vec<_> = team
        .members
        .iter()
        .map(|mb| {
            let name = format!("robotd-{}.toml", mb.name);
            let cfg: RobotdConfig = parse_toml(file(&name).unwrap(), Path::new(&name)).unwrap();
            let sockets = RobotSockets::bind(&cfg).expect("robotd's ports");
            let (key, shutdown) = (key.clone(), shutdown.clone());
            std::thread::spawn(move || {
                palanquin_robot::daemon::run(&cfg, key, sockets, Options::default(), &shutdown)
            })
        })
        .collect();

    // Every robotd ends by itself once the task is complete and the team at rest.
    let deadline = Instant::now() + Duration::from_secs(150);
    while robotds.iter().any(|r| !r.is_finished()) && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(100));
    }
    let by_themselves = robotds.iter().all(|r| r.is_finished());
    shutdown.store(true, Ordering::Relaxed);
    let robotds = robotds
        .into_iter()
        .map(|r| r.join().unwrap().expect("robotd runs"))
        .collect();
    let arm_fw_steps = arm_fws
        .into_iter()
        .map(|f| f.join().unwrap().expect("arm-fw runs").counters.steps)
        .collect();
    let plant = plant.join().unwrap().expect("the plant runs");
    Ended {
        robotds,
        plant,
        start,
        by_themselves,
        arm_fw_steps,
    }
}

/// Every robotd exited by itself with TaskComplete, nothing failed, the object moved more
/// than `min_moved` m and every arm-fw ran.
fn assert_carried(e: &Ended, min_moved: f64) {
    let summaries = &e.robotds;
    assert!(
        e.by_themselves,
        "robotd did not exit by itself: {summaries:#?}"
    );
    for s in summaries {
        assert_eq!(s.stop_reason.as_deref(), Some("TaskComplete"), "{s:#?}");
    }
    assert!(e.plant.failures.is_empty(), "{:?}", e.plant.failures);
    let end = e.plant.object_pose;
    let moved = (end[0] - e.start[0]).hypot(end[1] - e.start[1]);
    assert!(
        moved > min_moved,
        "the object moved {moved} m: {:?}",
        e.plant
    );
    assert!(!e.arm_fw_steps.is_empty(), "no arm-fw");
    for &steps in &e.arm_fw_steps {
        assert!(steps > 1000, "an arm-fw ran {steps} steps");
    }
}

#[test]
fn exp1_as_library_daemons_in_one_process_carries_the_box_to_the_goal() {
    let _turn = turn();
    // exp1 carries the box 6.4 m (mostly along x, then through the turn).
    let e = carry("exp1.toml", 5, None);
    assert_carried(&e, 4.0);
    for s in &e.robotds {
        assert_eq!((s.bus_echoes, s.bus_misrouted), (0, 0), "{s:#?}");
    }
}

#[test]
fn exp6_with_a_multicast_bus_carries_the_board_each_broadcast_sent_once() {
    let _turn = turn();
    // A group of this process's own (so that concurrent test processes do not hear it).
    let port = base_port(6) + 499;
    let group = SocketAddrV4::new(
        Ipv4Addr::new(239, 255, 77, 1 + (std::process::id() % 250) as u8),
        port,
    );
    let e = carry("exp6.toml", 6, Some(group));
    assert_carried(&e, 2.0);
    let leader = e
        .robotds
        .iter()
        .find(|s| s.leader)
        .expect("a robotd led at the end");
    // The leader's Plan and Status went once to the group for both followers: it sent about
    // half the datagrams its peers were sent (its Task parts and Stops go the same way).
    let reached: u64 = leader.peers.iter().map(|p| p.sent).sum();
    assert!(
        leader.bus_sent * 10 < reached * 6 && leader.bus_sent * 10 > reached * 4,
        "leader sent {} datagrams for {reached} deliveries",
        leader.bus_sent
    );
    // It heard its own broadcasts back from the group, as the group's member.
    assert!(leader.bus_echoes * 10 > leader.bus_sent * 8, "{leader:#?}");
    for s in &e.robotds {
        assert_eq!(s.bus_misrouted, 0, "{s:#?}");
        assert_eq!(s.bus_rejected, 0, "{s:#?}");
        // Every follower heard the leader on the group at about the bus rate.
        if !s.leader {
            let from_leader = s
                .peers
                .iter()
                .find(|p| p.id == leader.id)
                .expect("the leader is a peer");
            assert!(from_leader.accepted > 1000, "{s:#?}");
        }
    }
}
