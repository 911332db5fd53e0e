//! `daemon::run` in this process over real loopback sockets: the test plays robot A's robotd
//! (DriveCmd sealed with proto's Sealer, Odometry back to where it came from), checks that the
//! platform moves, that foreign datagrams are counted and refused, and that the shutdown flag
//! ends the run with its summary. The process-level tests of the binary are tests/daemon.rs.

use palanquin_plant::daemon::{self, PlantDaemonConfig, RobotPorts, Sockets, Summary};
use palanquin_plant::paper;
use palanquin_proto::ids::{PLANT_ID, arm_fw_id};
use palanquin_proto::link::Receivers;
use palanquin_proto::message as m;
use palanquin_proto::{MAX_DATAGRAM, Message, Sealer, TeamKey, Verifier, VerifierConfig};
use palanquin_rt::RtRequest;
use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

const KEY: [u8; 32] = [0x44; 32];
const TEAM: u16 = 1;

fn loopback() -> SocketAddr {
    "127.0.0.1:0".parse().unwrap()
}

fn socket() -> (UdpSocket, SocketAddr) {
    let s = UdpSocket::bind(loopback()).expect("bind");
    s.set_read_timeout(Some(Duration::from_millis(10)))
        .expect("timeout");
    let a = s.local_addr().expect("addr");
    (s, a)
}

/// The test's clock, ns (one origin for the whole test binary).
fn now_ns() -> u64 {
    static T0: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();
    T0.get_or_init(Instant::now).elapsed().as_nanos() as u64 + 1
}

/// Verified Odometry received on `s` for `dur`, in arrival order.
fn odometry(s: &UdpSocket, v: &mut Verifier, dur: Duration) -> Vec<m::Odometry> {
    let end = Instant::now() + dur;
    let mut buf = [0u8; MAX_DATAGRAM + 1];
    let mut out = Vec::new();
    while Instant::now() < end {
        if let Ok(n) = s.recv(&mut buf)
            && let Ok(a) = v.verify(now_ns(), &buf[..n])
            && let Message::Odometry(o) = a.message
        {
            out.push(o);
        }
    }
    out
}

/// Seals `cmd` with `sealer` and sends it from `from` to `to`.
fn send(from: &UdpSocket, sealer: &mut Sealer, cmd: m::DriveCmd, to: SocketAddr) {
    let mut buf = [0u8; MAX_DATAGRAM];
    let n = sealer
        .seal(now_ns(), PLANT_ID, &cmd.into(), &mut buf)
        .expect("seal");
    from.send_to(&buf[..n], to).expect("send");
}

fn forward(vx: f32) -> m::DriveCmd {
    m::DriveCmd {
        twist: m::Twist2 {
            vx,
            vy: 0.0,
            omega: 0.0,
        },
        timeout_ns: 250_000_000,
        ..Default::default()
    }
}

/// Exp. 1's ports on loopback, every port bound by the OS. A answers whoever drives it (no
/// robotd address); B's sensors go to sinks nobody reads.
fn config(b_robotd: SocketAddr, b_arm_fw: SocketAddr) -> PlantDaemonConfig {
    PlantDaemonConfig {
        wait_for_team: false,
        ..PlantDaemonConfig::new(
            "unused.key".into(),
            vec![
                RobotPorts::new("A", loopback(), None),
                RobotPorts::new("B", loopback(), Some(b_robotd))
                    .with_arm(loopback(), Some(b_arm_fw)),
            ],
        )
    }
}

fn start(
    cfg: PlantDaemonConfig,
    sockets: Sockets,
    shutdown: &Arc<AtomicBool>,
) -> JoinHandle<anyhow::Result<Summary>> {
    start_with(Receivers::default(), cfg, sockets, shutdown)
}

/// The plant in-process, its receivers as `shape` says (`run` has the default shape).
fn start_with(
    shape: Receivers,
    cfg: PlantDaemonConfig,
    sockets: Sockets,
    shutdown: &Arc<AtomicBool>,
) -> JoinHandle<anyhow::Result<Summary>> {
    let shutdown = shutdown.clone();
    std::thread::spawn(move || {
        let (world, key, rt) = (
            paper::exp1(3),
            TeamKey::from_bytes(KEY),
            RtRequest::default(),
        );
        if shape == Receivers::default() {
            daemon::run(&cfg, world, key, sockets, rt, &shutdown)
        } else {
            let io = daemon::io_runtime(&rt, shape)?;
            assert_eq!(io.receivers(), shape);
            daemon::run_on(io, &cfg, world, key, sockets, rt, &shutdown)
        }
    })
}

#[test]
fn run_in_process_answers_drive_commands_with_odometry_and_stops_on_shutdown() {
    answers_and_stops(Receivers::Threads);
}

#[test]
fn the_same_with_the_receivers_as_io_runtime_tasks() {
    answers_and_stops(Receivers::Tasks);
}

fn answers_and_stops(shape: Receivers) {
    let (_b_robotd, b_robotd_addr) = socket();
    let (_b_arm_fw, b_arm_fw_addr) = socket();
    let cfg = config(b_robotd_addr, b_arm_fw_addr);
    let sockets = Sockets::bind(&cfg).expect("bind");
    let loco_a = sockets.robots[0].locomotion.local_addr().unwrap();
    let shutdown = Arc::new(AtomicBool::new(false));
    let plant = start_with(shape, cfg, sockets, &shutdown);

    // Robot A's robotd: member 1, driving and listening on one socket.
    let (robotd, _) = socket();
    let mut sealer = Sealer::new(TeamKey::from_bytes(KEY), TEAM, 1, 1);
    let mut v = Verifier::new(
        TeamKey::from_bytes(KEY),
        &VerifierConfig::new(TEAM, 1, &[PLANT_ID]),
    )
    .unwrap();
    // Standing still first: Odometry comes back to the command's source.
    let t0 = Instant::now();
    let mut still = Vec::new();
    while t0.elapsed() < Duration::from_millis(500) {
        send(&robotd, &mut sealer, forward(0.0), loco_a);
        still.extend(odometry(&robotd, &mut v, Duration::from_millis(20)));
    }
    assert!(
        still.len() > 10,
        "Odometry at 100 Hz to the driver: {} in 0.5 s",
        still.len()
    );
    let x0 = still.last().unwrap().pose.x;
    // Forward at 0.2 m/s for 1.5 s, 50 Hz.
    let t0 = Instant::now();
    let mut moving = Vec::new();
    let mut sent = 0u64;
    while t0.elapsed() < Duration::from_millis(1500) {
        send(&robotd, &mut sealer, forward(0.2), loco_a);
        sent += 1;
        moving.extend(odometry(&robotd, &mut v, Duration::from_millis(20)));
    }
    let last = moving.last().expect("odometry while driving");
    assert!(last.twist.vx > 0.1, "driving: vx = {}", last.twist.vx);
    assert!(last.pose.x > x0 + 0.1, "A moved: x {x0} -> {}", last.pose.x);
    // A command sealed with another key, and one sealed as B's arm-fw: counted and refused.
    let mut stranger = Sealer::new(TeamKey::from_bytes([0x55; 32]), TEAM, 1, 1);
    let mut arm_fw = Sealer::new(TeamKey::from_bytes(KEY), TEAM, arm_fw_id(2), 1);
    for _ in 0..5 {
        send(&robotd, &mut stranger, forward(-0.2), loco_a);
        send(&robotd, &mut arm_fw, forward(-0.2), loco_a);
    }
    std::thread::sleep(Duration::from_millis(100));

    shutdown.store(true, Ordering::Relaxed);
    let asked = Instant::now();
    let summary = plant.join().unwrap().expect("run ends cleanly");
    assert!(
        asked.elapsed() < Duration::from_secs(2),
        "shutdown took {:?}",
        asked.elapsed()
    );
    assert_eq!(summary.error, None);
    assert!(summary.plant_time_s > 1.5, "{summary:?}");
    assert!(summary.timing.is_some());
    let a = &summary.links[0];
    assert_eq!(a.name, "A");
    assert!(
        a.drive_accepted > sent && a.drive_accepted < sent + 100,
        "{a:?}, {sent} sent while driving"
    );
    assert_eq!(a.drive_rejected, 10, "{a:?}");
    assert_eq!(
        (
            summary.links[1].drive_accepted,
            summary.links[1].arm_accepted
        ),
        (0, 0)
    );
    // The summary file's shape, as `palanquin run` reads it.
    let json = serde_json::to_value(&summary).unwrap();
    assert_eq!(json["links"][0]["drive_rejected"], 10);
    assert!(
        json["failures"].is_array() && json["timing"].is_object(),
        "{json}"
    );
    let back: Summary = serde_json::from_value(json).unwrap();
    assert_eq!(back, summary);
}

#[test]
fn run_refuses_a_bad_configuration_or_mismatched_sockets_before_starting_anything() {
    let (_sink, sink) = socket();
    let shutdown = Arc::new(AtomicBool::new(false));
    let cfg = config(sink, sink);
    let refused = |cfg: PlantDaemonConfig, sockets: Sockets| {
        let e = start(cfg, sockets, &shutdown).join().unwrap().unwrap_err();
        e.to_string()
    };
    let bad_rate = PlantDaemonConfig {
        odometry_rate_hz: -1.0,
        ..cfg.clone()
    };
    let sockets = Sockets::bind(&bad_rate).unwrap();
    let e = refused(bad_rate, sockets);
    assert!(e.contains("odometry_rate_hz"), "{e}");
    let mut sockets = Sockets::bind(&cfg).unwrap();
    sockets.robots[1].arm = None;
    let e = refused(cfg.clone(), sockets);
    assert!(e.contains("robot 1 (B)") && e.contains("arm"), "{e}");
    let mut sockets = Sockets::bind(&cfg).unwrap();
    sockets.telemetry = Some(UdpSocket::bind(loopback()).unwrap());
    let e = refused(cfg, sockets);
    assert!(e.contains("telemetry"), "{e}");
}

#[test]
fn a_late_older_drive_command_never_replaces_a_newer_one() {
    let (_b_robotd, b_robotd_addr) = socket();
    let (_b_arm_fw, b_arm_fw_addr) = socket();
    let cfg = config(b_robotd_addr, b_arm_fw_addr);
    let sockets = Sockets::bind(&cfg).expect("bind");
    let loco_a = sockets.robots[0].locomotion.local_addr().unwrap();
    let shutdown = Arc::new(AtomicBool::new(false));
    let plant = start(cfg, sockets, &shutdown);
    let (robotd, _) = socket();
    let mut sealer = Sealer::new(TeamKey::from_bytes(KEY), TEAM, 1, 1);
    let mut v = Verifier::new(
        TeamKey::from_bytes(KEY),
        &VerifierConfig::new(TEAM, 1, &[PLANT_ID]),
    )
    .unwrap();
    // Stop commands sealed first (older sequence numbers), delivered late: each right after a
    // newer forward command, as a reordering network would.
    let stale: Vec<Vec<u8>> = (0..40)
        .map(|_| {
            let mut buf = [0u8; MAX_DATAGRAM];
            let n = sealer
                .seal(now_ns(), PLANT_ID, &forward(0.0).into(), &mut buf)
                .unwrap();
            buf[..n].to_vec()
        })
        .collect();
    let mut seen = Vec::new();
    for late in stale.iter().rev() {
        send(&robotd, &mut sealer, forward(0.2), loco_a);
        robotd.send_to(late, loco_a).unwrap();
        seen.extend(odometry(&robotd, &mut v, Duration::from_millis(20)));
    }
    shutdown.store(true, Ordering::Relaxed);
    plant.join().unwrap().expect("run ends cleanly");
    // After the first 0.2 s every sample drives forward: no late stop ever took hold.
    let driving: Vec<f32> = seen.iter().skip(20).map(|o| o.twist.vx).collect();
    assert!(driving.len() > 20, "{} samples", driving.len());
    assert!(
        driving.iter().all(|&vx| vx > 0.1),
        "a late stop replaced the newer command: {driving:?}"
    );
}
