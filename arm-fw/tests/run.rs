//! `daemon::run` in this process over real loopback sockets: the test plays the plant and
//! robotd (tests/common), checks that the runtime's safe behaviour arrives over the wire when
//! each falls silent, and that the shutdown flag ends the run with its summary.

mod common;

use common::{KEY, MEMBER, Peers, home_sensors, socket, stiffness_setpoint};
use palanquin_arm_fw::daemon::{self, ArmFwConfig};
use palanquin_proto::TeamKey;
use palanquin_proto::link::Receivers;
use palanquin_proto::message as m;
use palanquin_rt::RtRequest;
use std::net::UdpSocket;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

const MS: Duration = Duration::from_millis(1);

/// Limbs 1 and 2 extended beyond their relaxed positions: the arm pushes the object forward.
fn squeezes(c: &m::ArmCmd, home: &m::ArmSensors) -> bool {
    c.positions[0] > home.positions[0] + 1e-4 && c.positions[1] > home.positions[1] + 1e-4
}

#[test]
fn run_in_process_holds_the_squeeze_and_the_actuators_over_the_wire_and_stops_on_shutdown() {
    holds_and_stops(Receivers::Threads);
}

#[test]
fn the_same_with_the_receiver_as_an_io_runtime_task() {
    holds_and_stops(Receivers::Tasks);
}

/// The daemon in-process, its receiver as `shape` says (`run` has the default shape).
fn holds_and_stops(shape: Receivers) {
    let (plant, plant_addr) = socket();
    let (robotd, robotd_addr) = socket();
    let fw_socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    let fw = fw_socket.local_addr().unwrap();
    let cfg = ArmFwConfig::new(MEMBER, "unused.key".into(), fw, plant_addr, robotd_addr);
    let shutdown = Arc::new(AtomicBool::new(false));
    let fw_thread = {
        let shutdown = shutdown.clone();
        std::thread::spawn(move || {
            let (key, rt) = (TeamKey::from_bytes(KEY), RtRequest::default());
            if shape == Receivers::default() {
                daemon::run(&cfg, key, fw_socket, rt, &shutdown)
            } else {
                let io = daemon::io_runtime(&rt, shape)?;
                assert_eq!(io.receivers(), shape);
                daemon::run_on(io, &cfg, key, fw_socket, rt, &shutdown)
            }
        })
    };
    let mut p = Peers::new(plant, robotd, fw);
    let home = home_sensors();
    let sp = stiffness_setpoint();
    // The timeouts are 50 ms (plant) and 100 ms (set point); phases are judged from 200 ms on,
    // a wide margin for a loaded machine.
    let settled = 200 * MS;

    p.run(600 * MS, Some(home), Some(sp));
    let st = p.last_state().expect("ArmState flows");
    assert_eq!(st.mode, m::ArmMode::Stiffness, "{st:?}");
    assert!(
        squeezes(&p.last_cmd().unwrap(), &home),
        "the preload pushes"
    );

    // robotd silent: over the whole silence, force control holding the squeeze, flagged.
    p.run(800 * MS, Some(home), None);
    let states = p.states_after(settled);
    assert!(states.len() > 20, "ArmState at 100 Hz: {}", states.len());
    for st in &states {
        assert_eq!(st.mode, m::ArmMode::Force, "{st:?}");
        assert!(st.faults.contains(m::ArmFaults::SETPOINT_TIMEOUT), "{st:?}");
        assert!(!st.faults.contains(m::ArmFaults::SENSOR), "{st:?}");
    }
    let cmds = p.cmds_after(settled);
    assert!(cmds.len() > 100, "{}", cmds.len());
    assert!(cmds.iter().all(|c| squeezes(c, &home)), "never released");

    // robotd back, then the plant silent: over the whole silence the same command, SENSOR.
    p.run(300 * MS, Some(home), Some(sp));
    let st = p.last_state().unwrap();
    assert_eq!(st.mode, m::ArmMode::Stiffness, "{st:?}");
    assert!(
        !st.faults.contains(m::ArmFaults::SETPOINT_TIMEOUT),
        "{st:?}"
    );
    p.run(800 * MS, None, Some(sp));
    let cmds = p.cmds_after(settled);
    assert!(
        cmds.len() > 100,
        "the held command is re-sent: {}",
        cmds.len()
    );
    assert!(cmds.iter().all(|c| *c == cmds[0]), "held, not moving");
    assert!(squeezes(&cmds[0], &home), "held where it squeezed");
    let states = p.states_after(settled);
    assert!(states.len() > 20);
    assert!(
        states
            .iter()
            .all(|st| st.faults.contains(m::ArmFaults::SENSOR)),
        "{states:?}"
    );

    // The plant back: control resumes, the flag clears.
    p.run(400 * MS, Some(home), Some(sp));
    let st = p.last_state().unwrap();
    assert!(!st.faults.contains(m::ArmFaults::SENSOR), "{st:?}");
    assert_eq!(st.mode, m::ArmMode::Stiffness);

    shutdown.store(true, Ordering::Relaxed);
    let asked = Instant::now();
    let summary = fw_thread.join().unwrap().expect("run ends cleanly");
    assert!(
        asked.elapsed() < Duration::from_secs(2),
        "{:?}",
        asked.elapsed()
    );
    let c = summary.counters;
    // 2.9 s of fresh sensors, 0.8 s of plant silence, 0.8 s of robotd silence at 500 Hz.
    assert!(c.steps > 700, "{c:?}");
    assert!(c.plant_silent_cycles > 150, "{c:?}");
    assert!(c.setpoint_timeout_cycles > 150, "{c:?}");
    assert!(
        // About 1450 sent; a loaded machine sends fewer in the same wall time.
        summary.accepted > 500 && summary.rejected == 0,
        "{summary:?}"
    );
    assert!(summary.timing.is_some());
    // The summary file's shape: the counters at the top level.
    let json = serde_json::to_value(&summary).unwrap();
    assert_eq!(json["steps"], c.steps);
    assert_eq!(json["plant_silent_cycles"], c.plant_silent_cycles);
}

#[test]
fn run_refuses_a_bad_configuration_before_starting_anything() {
    let fw_socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    let a = fw_socket.local_addr().unwrap();
    let cfg = ArmFwConfig {
        setpoint_timeout_s: -1.0,
        ..ArmFwConfig::new(MEMBER, "k".into(), a, a, a)
    };
    let e = daemon::run(
        &cfg,
        TeamKey::from_bytes(KEY),
        fw_socket,
        RtRequest::default(),
        &AtomicBool::new(false),
    )
    .unwrap_err();
    assert!(e.to_string().contains("setpoint_timeout_s"), "{e}");
}
