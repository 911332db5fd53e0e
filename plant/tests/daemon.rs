//! Process-level tests of the `plant` daemon: its hardware ports over real UDP on loopback,
//! the motor watchdog seen from outside, ground truth on the telemetry address, and errors
//! for bad files that name the file and the key.

use palanquin_plant::paper;
use palanquin_plant::telemetry::{ObjectTelemetry, ROBOT_CHANNEL_BASE, RobotTruthTelemetry};
use palanquin_proto::message as m;
use palanquin_proto::{MAX_DATAGRAM, Message, Sealer, TeamKey, Verifier, VerifierConfig};
use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use palanquin_proto::ids::{PLANT_ID, arm_fw_id};

/// Kills and reaps the child when dropped (also on panic).
struct Guard(Child);

impl Drop for Guard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("palanquin-plant-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

fn socket() -> (UdpSocket, SocketAddr) {
    let s = UdpSocket::bind("127.0.0.1:0").expect("bind");
    s.set_read_timeout(Some(Duration::from_millis(20)))
        .expect("timeout");
    let a = s.local_addr().expect("addr");
    (s, a)
}

/// A free loopback port (bound and released; the plant binds it next).
fn free_port() -> SocketAddr {
    socket().1
}

/// The test's clock, ns (one origin for the whole test binary).
fn now_ns() -> u64 {
    static T0: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();
    T0.get_or_init(Instant::now).elapsed().as_nanos() as u64 + 1
}

/// Receives verified messages on `s` for `dur`, newest last.
fn receive(s: &UdpSocket, v: &mut Verifier, dur: Duration) -> Vec<Message> {
    let end = Instant::now() + dur;
    let mut buf = [0u8; MAX_DATAGRAM + 1];
    let mut out = Vec::new();
    while Instant::now() < end {
        if let Ok(n) = s.recv(&mut buf)
            && let Ok(a) = v.verify(now_ns(), &buf[..n])
        {
            out.push(a.message);
        }
    }
    out
}

struct Setup {
    dir: PathBuf,
    key: TeamKey,
    loco_a: SocketAddr,
    loco_b: SocketAddr,
    arm_b: SocketAddr,
    robotd_a: (UdpSocket, SocketAddr),
    arm_fw_b: (UdpSocket, SocketAddr),
    telemetry: (UdpSocket, SocketAddr),
}

impl Drop for Setup {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// A plant set-up; `wait`: its `wait_for_team` (hold physics until every robot drives and
/// every arm commands).
fn setup(tag: &str, wait: bool) -> Setup {
    let dir = temp_dir(tag);
    let bytes = [0x33; 32];
    TeamKey::write_new(dir.join("team.key"), &bytes).expect("key");
    let world = paper::exp1(3);
    std::fs::write(
        dir.join("world.toml"),
        toml::to_string(&world).expect("toml"),
    )
    .expect("write");
    let (loco_a, loco_b, arm_b) = (free_port(), free_port(), free_port());
    let robotd_a = socket();
    let robotd_b = socket();
    let arm_fw_b = socket();
    let telemetry = socket();
    let cfg = format!(
        "key_file = \"team.key\"\ntelemetry = \"{}\"\nwait_for_team = {wait}\n\
         [[robots]]\nname = \"A\"\nlocomotion = \"{loco_a}\"\nrobotd = \"{}\"\n\
         [[robots]]\nname = \"B\"\nlocomotion = \"{loco_b}\"\nrobotd = \"{}\"\n\
         arm = \"{arm_b}\"\narm_fw = \"{}\"\n",
        telemetry.1, robotd_a.1, robotd_b.1, arm_fw_b.1
    );
    std::fs::write(dir.join("plant.toml"), cfg).expect("write");
    Setup {
        dir,
        key: TeamKey::from_bytes(bytes),
        loco_a,
        loco_b,
        arm_b,
        robotd_a,
        arm_fw_b,
        telemetry,
    }
}

fn start(dir: &Path) -> Guard {
    start_with(dir, &[])
}

fn start_with(dir: &Path, extra: &[&str]) -> Guard {
    let log = std::fs::File::create(dir.join("plant.log")).expect("log");
    Guard(
        Command::new(env!("CARGO_BIN_EXE_plant"))
            .arg("--world")
            .arg(dir.join("world.toml"))
            .arg("--config")
            .arg(dir.join("plant.toml"))
            .args(["--duration", "60"])
            .args(extra)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(log)
            .spawn()
            .expect("plant starts"),
    )
}

fn odometry(msgs: &[Message]) -> Vec<m::Odometry> {
    msgs.iter()
        .filter_map(|x| match x {
            Message::Odometry(o) => Some(*o),
            _ => None,
        })
        .collect()
}

#[test]
fn drive_port_moves_the_platform_and_the_watchdog_stops_it() {
    let s = setup("drive", false);
    let _plant = start(&s.dir);
    let mut v = Verifier::new(s.key.clone(), &VerifierConfig::new(1, 1, &[PLANT_ID])).unwrap();
    // Odometry flows before any command (to the configured robotd address).
    let first = receive(&s.robotd_a.0, &mut v, Duration::from_secs(3));
    assert!(
        odometry(&first).len() > 20,
        "odometry before commands: {} messages",
        first.len()
    );
    assert!(
        first.iter().any(|x| matches!(x, Message::RangeScan(_))),
        "A has a range sensor: scans expected"
    );
    // Drive A forward at 0.2 m/s for 1.5 s, 50 Hz, sealed as robotd 1.
    let mut sealer = Sealer::new(s.key.clone(), 1, 1, 1);
    let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
    let t0 = Instant::now();
    let mut got = Vec::new();
    while t0.elapsed() < Duration::from_millis(1500) {
        let cmd = m::DriveCmd {
            twist: m::Twist2 {
                vx: 0.2,
                vy: 0.0,
                omega: 0.0,
            },
            timeout_ns: 250_000_000,
            ..Default::default()
        };
        let mut buf = [0u8; MAX_DATAGRAM];
        let n = sealer
            .seal(now_ns(), PLANT_ID, &cmd.into(), &mut buf)
            .unwrap();
        tx.send_to(&buf[..n], s.loco_a).unwrap();
        got.extend(receive(&s.robotd_a.0, &mut v, Duration::from_millis(20)));
    }
    let moving = odometry(&got);
    let last = moving.last().expect("odometry while driving");
    assert!(
        last.twist.vx > 0.1,
        "driving: odometry vx = {}",
        last.twist.vx
    );
    let x_start = odometry(&first).last().unwrap().pose.x;
    assert!(
        last.pose.x > x_start + 0.1,
        "A moved forward: x {x_start} -> {}",
        last.pose.x
    );
    // Commands stop: after the watchdog's 0.25 s the last command is scaled down to rest
    // over the team's stop duration (2 s), so the platform is still moving 1 s after the last
    // command and at rest 3 s after it.
    let after = odometry(&receive(&s.robotd_a.0, &mut v, Duration::from_millis(3000)));
    let at = |t_s: f64| after[((t_s * 100.0) as usize).min(after.len() - 1)];
    assert!(after.len() > 200, "odometry at 100 Hz: {}", after.len());
    assert!(
        at(1.0).twist.vx > 0.03,
        "the stop ramps down, not braking at once: vx = {} 1 s after the last command",
        at(1.0).twist.vx
    );
    let rest = after.last().expect("odometry after commands stop");
    assert!(
        rest.twist.vx.abs() < 1e-3,
        "watchdog: vx = {} 3 s after the last command",
        rest.twist.vx
    );
}

#[test]
fn arm_sensors_and_ground_truth_are_published() {
    let s = setup("arm", false);
    let _plant = start(&s.dir);
    let mut v = Verifier::new(
        s.key.clone(),
        &VerifierConfig::new(1, arm_fw_id(2), &[PLANT_ID]),
    )
    .unwrap();
    let arm = receive(&s.arm_fw_b.0, &mut v, Duration::from_secs(2));
    let sensors: Vec<_> = arm
        .iter()
        .filter_map(|x| match x {
            Message::ArmSensors(a) => Some(*a),
            _ => None,
        })
        .collect();
    // 500 Hz nominal; a loaded machine may lose some: ask for a fifth.
    assert!(sensors.len() > 150, "ArmSensors in 2 s: {}", sensors.len());
    let last = sensors.last().unwrap();
    assert!(
        last.positions.iter().all(|p| (0.05..0.25).contains(p)),
        "actuators inside the stroke: {:?}",
        last.positions
    );
    let mut tv = Verifier::new(s.key.clone(), &VerifierConfig::new(1, 999, &[PLANT_ID])).unwrap();
    let tel = receive(&s.telemetry.0, &mut tv, Duration::from_secs(1));
    let truth: Vec<_> = tel
        .iter()
        .filter_map(|x| match x {
            Message::Telemetry(t) if t.channel == 1 => Some(*t),
            _ => None,
        })
        .collect();
    assert!(truth.len() > 10, "ground truth at 50 Hz: {}", truth.len());
    let object = ObjectTelemetry::from_values(truth.last().unwrap().values.as_slice())
        .expect("the object's layout");
    assert!(object.t > 0.0, "plant time advances");
    let robot_a: Vec<_> = tel
        .iter()
        .filter_map(|x| match x {
            Message::Telemetry(t) if t.channel == ROBOT_CHANNEL_BASE => {
                RobotTruthTelemetry::from_values(t.values.as_slice())
            }
            _ => None,
        })
        .collect();
    let a = robot_a.last().expect("robot A's truth on channel 256");
    let world = paper::exp1(3);
    // A is where the world put it (nothing drives it).
    assert!(
        (a.pose[0] - world.robots[0].initial_pose[0]).abs() < 0.05,
        "{a:?}"
    );
}

#[test]
fn a_bad_file_names_the_file_and_the_key() {
    let s = setup("bad", false);
    let path = s.dir.join("plant.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(&path, text.replace("name = \"B\"", "name = \"C\"")).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_plant"))
        .arg("--world")
        .arg(s.dir.join("world.toml"))
        .arg("--config")
        .arg(&path)
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("plant.toml") && err.contains("robots[1].name"),
        "{err}"
    );
    std::fs::write(&path, text.replace("key_file", "keyfile")).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_plant"))
        .arg("--world")
        .arg(s.dir.join("world.toml"))
        .arg("--config")
        .arg(&path)
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("plant.toml") && err.contains("keyfile"),
        "{err}"
    );
}

/// Plant time at the newest object truth received within `dur`.
fn plant_time(s: &Setup, v: &mut Verifier, dur: Duration) -> Option<f64> {
    receive(&s.telemetry.0, v, dur)
        .iter()
        .filter_map(|x| match x {
            Message::Telemetry(t) if t.channel == 1 => {
                ObjectTelemetry::from_values(t.values.as_slice())
            }
            _ => None,
        })
        .map(|o| o.t)
        .next_back()
}

#[test]
fn physics_waits_until_every_robot_drives_and_every_arm_commands() {
    let s = setup("wait", true);
    let _plant = start(&s.dir);
    let mut tv = Verifier::new(s.key.clone(), &VerifierConfig::new(1, 999, &[PLANT_ID])).unwrap();
    let t = plant_time(&s, &mut tv, Duration::from_millis(800));
    assert_eq!(t, Some(0.0), "no commands yet: the world holds at t = 0");
    let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
    let drive = |sealer: &mut Sealer, to: SocketAddr| {
        let cmd = m::DriveCmd {
            twist: m::Twist2::default(),
            timeout_ns: 250_000_000,
            ..Default::default()
        };
        let mut buf = [0u8; MAX_DATAGRAM];
        let n = sealer
            .seal(now_ns(), PLANT_ID, &cmd.into(), &mut buf)
            .unwrap();
        tx.send_to(&buf[..n], to).unwrap();
    };
    let (mut a, mut b) = (
        Sealer::new(s.key.clone(), 1, 1, 1),
        Sealer::new(s.key.clone(), 1, 2, 1),
    );
    // Both platforms driven, but B's arm silent: still waiting.
    for _ in 0..10 {
        drive(&mut a, s.loco_a);
        drive(&mut b, s.loco_b);
        std::thread::sleep(Duration::from_millis(20));
    }
    let t = plant_time(&s, &mut tv, Duration::from_millis(300));
    assert_eq!(t, Some(0.0), "B's arm has not commanded: still t = 0");
    // B's arm-fw commands (as member 2's arm-fw): physics starts.
    let mut fw = Sealer::new(s.key.clone(), 1, arm_fw_id(2), 1);
    for _ in 0..25 {
        let cmd = m::ArmCmd {
            positions: [0.15; 3],
        };
        let mut buf = [0u8; MAX_DATAGRAM];
        let n = fw.seal(now_ns(), PLANT_ID, &cmd.into(), &mut buf).unwrap();
        tx.send_to(&buf[..n], s.arm_b).unwrap();
        drive(&mut a, s.loco_a);
        drive(&mut b, s.loco_b);
        std::thread::sleep(Duration::from_millis(20));
    }
    let t = plant_time(&s, &mut tv, Duration::from_millis(300)).expect("truth keeps coming");
    assert!(
        t > 0.1,
        "every robot drives and every arm commands: physics runs, t = {t}"
    );
}

#[test]
fn under_rt_the_io_threads_run_sched_fifo_just_below_the_physics_loop() {
    if !palanquin_rt::sys::may_use_fifo() {
        palanquin_rt::capability::skip(
            palanquin_rt::capability::Capability::SchedFifo,
            "not allowed here (run as root to test --rt)",
        );
        return;
    }
    let fifo = |p| (palanquin_rt::Policy::Fifo, p);
    let wait = Duration::from_secs(10);
    for (tag, io) in [("rt", None), ("rt-tasks", Some("tasks"))] {
        let s = setup(tag, false);
        let mut flags = vec!["--rt", "30"];
        flags.extend(io.map(|shape| ["--io", shape]).into_iter().flatten());
        let plant = start_with(&s.dir, &flags);
        let pid = plant.0.id();
        let seen = |name, p| palanquin_rt::sys::await_thread_scheduling(pid, name, fifo(p), wait);
        assert_eq!(seen("plant-physics", 30), Some(fifo(30)), "physics loop");
        assert_eq!(seen("plant-io", 29), Some(fifo(29)), "{flags:?}: IO thread");
        let receivers = ["rx-A-loco", "rx-B-loco", "rx-B-arm"];
        if io.is_none() {
            // By default each port has its receiver thread.
            for rx in receivers {
                assert_eq!(seen(rx, 29), Some(fifo(29)), "{rx}");
            }
        } else {
            // With --io tasks the three ports are tasks of the one IO thread.
            let names: Vec<String> = palanquin_rt::sys::process_threads(pid)
                .expect("threads")
                .into_iter()
                .map(|t| t.0)
                .collect();
            assert_eq!(
                names.iter().filter(|n| *n == "plant-io").count(),
                1,
                "{names:?}"
            );
            assert!(!names.iter().any(|n| n.starts_with("rx-")), "{names:?}");
        }
    }
}

#[test]
fn a_stalled_plant_still_records_every_telemetry_instant_it_steps_over() {
    let s = setup("stall", false);
    let plant = start(&s.dir);
    let mut v = Verifier::new(s.key.clone(), &VerifierConfig::new(1, 999, &[PLANT_ID])).unwrap();
    let signal = |sig: &str| {
        let ok = Command::new("kill")
            .args([sig, &plant.0.id().to_string()])
            .status()
            .expect("kill runs")
            .success();
        assert!(ok, "kill {sig}");
    };
    let mut times = Vec::new();
    let mut collect = |dur: Duration, times: &mut Vec<f64>| {
        for x in receive(&s.telemetry.0, &mut v, dur) {
            if let Message::Telemetry(t) = x
                && t.channel == 1
                && let Some(o) = ObjectTelemetry::from_values(t.values.as_slice())
            {
                times.push(o.t);
            }
        }
    };
    collect(Duration::from_millis(400), &mut times);
    // A frozen computer for 120 ms: 120 missed periods, within the catch-up limit.
    signal("-STOP");
    std::thread::sleep(Duration::from_millis(120));
    signal("-CONT");
    collect(Duration::from_millis(600), &mut times);
    let period = 0.02; // the daemon's default telemetry rate, 50 Hz
    times.retain(|&t| t > 0.0);
    assert!(times.len() > 20, "{times:?}");
    // Plant time on the telemetry grid without a hole: the instants the wake-up after the stall
    // stepped over were each sent (before, one per wake-up: a 120 ms gap).
    let worst = times.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max);
    assert!(
        worst < 1.5 * period,
        "a gap of {:.0} ms in the record: {times:?}",
        worst * 1e3
    );
}
