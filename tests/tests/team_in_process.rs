//! The whole team of experiment 1 in this one process over real loopback sockets: the plant,
//! B's arm-fw and both robotd run their daemons' library bodies (`run(config, key, bound
//! sockets, rt, shutdown)`) on the configurations `palanquin export` writes, each on its own
//! threads, exactly as the binaries run them, but without a process between them. The team
//! carries the box to the goal; every robotd exits at rest by itself; the shutdown flag ends
//! the plant and the arm-fw.

use palanquin_arm_fw::daemon::ArmFwConfig;
use palanquin_cli::deploy::{self, Layout};
use palanquin_cli::{scenario, team};
use palanquin_plant::WorldConfig;
use palanquin_plant::daemon::{PlantDaemonConfig, Sockets as PlantSockets};
use palanquin_proto::TeamKey;
use palanquin_proto::config_file::parse_toml;
use palanquin_robot::config::RobotdConfig;
use palanquin_robot::daemon::{Options, Sockets as RobotSockets};
use palanquin_rt::RtRequest;
use palanquin_tests::{base_port, scenario_path, turn};
use std::net::UdpSocket;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

#[test]
fn exp1_as_library_daemons_in_one_process_carries_the_box_to_the_goal() {
    let _turn = turn();
    let scn = scenario::load(&scenario_path("exp1.toml")).expect("exp1 loads");
    let team = team::build(&scn, 1).expect("the team builds");
    let mut layout = Layout::loopback(base_port(5), team.members.len());
    layout.collector_host = None;
    let d = deploy::plan(&scn, &team, 1, &layout).expect("the team lays out");
    let file = |name: &str| -> &str {
        &d.files
            .iter()
            .find(|(n, _)| n == name)
            .unwrap_or_else(|| panic!("{name} in the deployment"))
            .1
    };
    let key = TeamKey::from_bytes([0x3c; 32]);
    let shutdown = Arc::new(AtomicBool::new(false));

    let world: WorldConfig = parse_toml(file("world.toml"), Path::new("world.toml")).unwrap();
    let start = match &world.object {
        palanquin_plant::config::ObjectConfig::Box(b) => b.initial_pose,
        other => panic!("exp1 carries a box, not {other:?}"),
    };
    let plant_cfg: PlantDaemonConfig =
        parse_toml(file("plant.toml"), Path::new("plant.toml")).unwrap();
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
    let fw_cfg: ArmFwConfig =
        parse_toml(file("arm-fw-B.toml"), Path::new("arm-fw-B.toml")).unwrap();
    let fw_socket = UdpSocket::bind(fw_cfg.bind).expect("arm-fw's port");
    let arm_fw = {
        let (key, shutdown) = (key.clone(), shutdown.clone());
        std::thread::spawn(move || {
            palanquin_arm_fw::daemon::run(&fw_cfg, key, fw_socket, RtRequest::default(), &shutdown)
        })
    };
    let robotds: Vec<_> = team
        .members
        .iter()
        .map(|mb| {
            let name = format!("robotd-{}.toml", mb.name);
            let cfg: RobotdConfig = parse_toml(file(&name), Path::new(&name)).unwrap();
            let sockets = RobotSockets {
                bus: UdpSocket::bind(cfg.bus.bind).expect("bus port"),
                hardware: UdpSocket::bind(cfg.plant.bind).expect("hardware port"),
            };
            let (key, shutdown) = (key.clone(), shutdown.clone());
            std::thread::spawn(move || {
                palanquin_robot::daemon::run(&cfg, key, sockets, Options::default(), &shutdown)
            })
        })
        .collect();

    // Every robotd ends by itself once the task is complete and the team at rest.
    let deadline = Instant::now() + Duration::from_secs(120);
    while robotds.iter().any(|r| !r.is_finished()) && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(100));
    }
    let by_themselves = robotds.iter().all(|r| r.is_finished());
    shutdown.store(true, Ordering::Relaxed);
    let summaries: Vec<_> = robotds
        .into_iter()
        .map(|r| r.join().unwrap().expect("robotd runs"))
        .collect();
    let fw = arm_fw.join().unwrap().expect("arm-fw runs");
    let world_end = plant.join().unwrap().expect("the plant runs");
    assert!(
        by_themselves,
        "robotd did not exit by itself: {summaries:#?}"
    );
    for s in &summaries {
        assert_eq!(s.stop_reason.as_deref(), Some("TaskComplete"), "{s:#?}");
    }
    assert!(world_end.failures.is_empty(), "{:?}", world_end.failures);
    // exp1 carries the box 6.4 m (mostly along x, then through the turn).
    let moved = (world_end.object_pose[0] - start[0]).hypot(world_end.object_pose[1] - start[1]);
    assert!(moved > 4.0, "the box moved {moved} m: {world_end:?}");
    assert!(fw.counters.steps > 1000, "{fw:?}");
}
