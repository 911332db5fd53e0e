//! Process-level test of the `arm-fw` daemon over real UDP on loopback: the test plays the
//! plant's arm port and the robot's robotd, and checks the daemon's defined behaviour when
//! each of them falls silent.

mod common;

use common::{KEY, MEMBER, Peers, home_sensors, socket, stiffness_setpoint};
use palanquin_arm_fw::daemon::ArmFwConfig;
use palanquin_proto::TeamKey;
use palanquin_proto::message as m;
use std::net::SocketAddr;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

/// Kills and reaps the child when dropped (also on panic).
struct Guard(Child, std::path::PathBuf);

impl Drop for Guard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
        let _ = std::fs::remove_dir_all(&self.1);
    }
}

/// Starts arm-fw with `extra` flags on a free loopback port, its plant and robotd at these
/// addresses; returns the guard (which kills it) and its port.
fn start(tag: &str, plant: SocketAddr, robotd: SocketAddr, extra: &[&str]) -> (Guard, SocketAddr) {
    let dir = std::env::temp_dir().join(format!("palanquin-armfw-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    TeamKey::write_new(dir.join("team.key"), &KEY).unwrap();
    let fw = socket().1;
    // The file as `palanquin export` writes it: the configuration type, serialised.
    let cfg = ArmFwConfig::new(MEMBER, "team.key".into(), fw, plant, robotd);
    std::fs::write(dir.join("arm-fw.toml"), toml::to_string(&cfg).unwrap()).unwrap();
    let log = std::fs::File::create(dir.join("arm-fw.log")).unwrap();
    let child = Command::new(env!("CARGO_BIN_EXE_arm-fw"))
        .arg("--config")
        .arg(dir.join("arm-fw.toml"))
        .args(["--duration", "60"])
        .args(extra)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(log)
        .spawn()
        .expect("arm-fw starts");
    (Guard(child, dir), fw)
}

#[test]
fn arm_fw_controls_and_holds_safely_when_a_peer_falls_silent() {
    let (plant, plant_addr) = socket();
    let (robotd, robotd_addr) = socket();
    let (_guard, fw) = start("safe", plant_addr, robotd_addr, &[]);
    let mut p = Peers::new(plant, robotd, fw);
    let home = home_sensors();
    let sp = stiffness_setpoint();

    // Sensors only: passive, reporting, commands flowing.
    p.run(Duration::from_millis(800), Some(home), None);
    let st = p.last_state().expect("ArmState while the plant talks");
    assert_eq!(st.mode, m::ArmMode::Passive, "no set point yet: passive");
    assert!(!p.cmds.is_empty(), "ArmCmd flows");
    assert!(
        p.states.len() > 20,
        "ArmState at 100 Hz: {}",
        p.states.len()
    );

    // A stiffness set point: mode follows; the 44 N preload extends limbs 1 and 2.
    p.run(Duration::from_millis(800), Some(home), Some(sp));
    let st = p.last_state().unwrap();
    assert_eq!(st.mode, m::ArmMode::Stiffness);
    assert!(
        !st.faults.contains(m::ArmFaults::SETPOINT_TIMEOUT),
        "{st:?}"
    );
    let cmd = p.last_cmd().unwrap();
    assert!(
        cmd.positions[0] > home.positions[0] && cmd.positions[1] > home.positions[1],
        "preload pushes: {cmd:?} vs {home:?}"
    );

    // robotd silent: the last set point's squeeze held under force control, flagged.
    p.run(Duration::from_millis(600), Some(home), None);
    let st = p.last_state().unwrap();
    assert_eq!(
        st.mode,
        m::ArmMode::Force,
        "the squeeze is held by force control"
    );
    assert!(st.faults.contains(m::ArmFaults::SETPOINT_TIMEOUT), "{st:?}");
    let held = p.last_cmd().unwrap();
    assert!(
        held.positions[0] > home.positions[0] && held.positions[1] > home.positions[1],
        "still squeezing: {held:?} vs {home:?}"
    );

    // Plant silent: actuators hold the last command, ArmState carries SENSOR.
    p.run(Duration::from_millis(200), Some(home), Some(sp));
    p.run(Duration::from_millis(600), None, Some(sp));
    let st = p
        .last_state()
        .expect("ArmState continues without the plant");
    assert!(st.faults.contains(m::ArmFaults::SENSOR), "{st:?}");
    let n = p.cmds.len();
    assert!(n > 50, "the held command is re-sent: {n}");
    let last = p.cmds[n - 1].1;
    assert_eq!(p.cmds[n - 20].1, last, "held, not moving");
}

#[test]
fn under_rt_the_io_threads_run_sched_fifo_just_below_the_loop() {
    // Only where this process may use SCHED_FIFO (root, or CAP_SYS_NICE).
    if !palanquin_rt::sys::may_use_fifo() {
        palanquin_rt::capability::skip(
            palanquin_rt::capability::Capability::SchedFifo,
            "run as root to test --rt",
        );
        return;
    }
    let fifo = |p| (palanquin_rt::Policy::Fifo, p);
    let wait = Duration::from_secs(10);
    for (tag, io, receiver) in [("rt", None, true), ("rt-tasks", Some("tasks"), false)] {
        let (_plant, plant_addr) = socket();
        let (_robotd, robotd_addr) = socket();
        let mut flags = vec!["--rt", "20"];
        flags.extend(io.map(|shape| ["--io", shape]).into_iter().flatten());
        let (guard, _) = start(tag, plant_addr, robotd_addr, &flags);
        let pid = guard.0.id();
        let seen = |name, p| palanquin_rt::sys::await_thread_scheduling(pid, name, fifo(p), wait);
        assert_eq!(
            seen("arm-fw", 20),
            Some(fifo(20)),
            "{flags:?}: control loop"
        );
        // The IO thread (signals; with --io tasks the receiver too) and, by default, the
        // receiver's own thread.
        assert_eq!(
            seen("arm-fw-io", 19),
            Some(fifo(19)),
            "{flags:?}: IO thread"
        );
        if receiver {
            assert_eq!(seen("rx-arm-fw", 19), Some(fifo(19)), "{flags:?}: receiver");
        } else {
            let names: Vec<String> = palanquin_rt::sys::process_threads(pid)
                .expect("threads")
                .into_iter()
                .map(|t| t.0)
                .collect();
            assert!(!names.iter().any(|n| n.starts_with("rx-")), "{names:?}");
        }
    }
}
