//! Process-level tests of the `plant` daemon: its hardware ports over real UDP on loopback,
//! the motor watchdog seen from outside, ground truth on the telemetry address, and errors
//! for bad files that name the file and the key.

use palanquin_plant::setups;
use palanquin_proto::message as m;
use palanquin_proto::{MAX_DATAGRAM, Message, Sealer, TeamKey, Verifier, VerifierConfig};
use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const PLANT_ID: u16 = 512;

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
    robotd_a: (UdpSocket, SocketAddr),
    arm_fw_b: (UdpSocket, SocketAddr),
    telemetry: (UdpSocket, SocketAddr),
}

impl Drop for Setup {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

fn setup(tag: &str) -> Setup {
    let dir = temp_dir(tag);
    let bytes = [0x33; 32];
    TeamKey::write_new(dir.join("team.key"), &bytes).expect("key");
    let world = setups::exp1(3);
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
        "key_file = \"team.key\"\ntelemetry = \"{}\"\n\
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
        robotd_a,
        arm_fw_b,
        telemetry,
    }
}

fn start(dir: &Path) -> Guard {
    let log = std::fs::File::create(dir.join("plant.log")).expect("log");
    Guard(
        Command::new(env!("CARGO_BIN_EXE_plant"))
            .arg("--world")
            .arg(dir.join("world.toml"))
            .arg("--config")
            .arg(dir.join("plant.toml"))
            .args(["--duration", "60"])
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
    let s = setup("drive");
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
    // Commands stop: the platform's watchdog (0.25 s) brakes it to rest.
    let after = odometry(&receive(&s.robotd_a.0, &mut v, Duration::from_millis(1500)));
    let rest = after.last().expect("odometry after commands stop");
    assert!(
        rest.twist.vx.abs() < 1e-3,
        "watchdog: vx = {} 1.5 s after the last command",
        rest.twist.vx
    );
}

#[test]
fn arm_sensors_and_ground_truth_are_published() {
    let s = setup("arm");
    let _plant = start(&s.dir);
    let mut v = Verifier::new(s.key.clone(), &VerifierConfig::new(1, 258, &[PLANT_ID])).unwrap();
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
    let vals = truth.last().unwrap().values.as_slice().to_vec();
    assert_eq!(vals.len(), 6 + 2 * 12, "layout: 6 + 12 per robot");
    let world = setups::exp1(3);
    // A's x (values[6]) is where the world put it (nothing drives it).
    assert!(
        (vals[6] - world.robots[0].initial_pose[0]).abs() < 0.05,
        "{vals:?}"
    );
    assert!(vals[0] > 0.0, "plant time advances");
}

#[test]
fn a_bad_file_names_the_file_and_the_key() {
    let s = setup("bad");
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
