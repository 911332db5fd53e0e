//! Process-level test of the `arm-fw` daemon over real UDP on loopback: the test plays the
//! plant's arm port and the robot's robotd, and checks the daemon's defined behaviour when
//! each of them falls silent.

use palanquin_arm_fw::ArmGeometry;
use palanquin_proto::message as m;
use palanquin_proto::{MAX_DATAGRAM, Message, Sealer, TeamKey, Verifier, VerifierConfig};
use std::net::{SocketAddr, UdpSocket};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const PLANT_ID: u16 = 512;
const MEMBER: u16 = 2;
const FW_ID: u16 = 256 + MEMBER;

/// Kills and reaps the child when dropped (also on panic).
struct Guard(Child, std::path::PathBuf);

impl Drop for Guard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
        let _ = std::fs::remove_dir_all(&self.1);
    }
}

fn now_ns() -> u64 {
    static T0: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();
    T0.get_or_init(Instant::now).elapsed().as_nanos() as u64 + 1
}

fn socket() -> (UdpSocket, SocketAddr) {
    let s = UdpSocket::bind("127.0.0.1:0").expect("bind");
    // Non-blocking: `drain` takes what has arrived and returns.
    s.set_nonblocking(true).expect("non-blocking");
    let a = s.local_addr().expect("addr");
    (s, a)
}

/// The fake peers: the plant (sends sensors, receives commands) and robotd.
struct Peers {
    plant: UdpSocket,
    robotd: UdpSocket,
    fw: SocketAddr,
    plant_sealer: Sealer,
    robotd_sealer: Sealer,
    plant_v: Verifier,
    robotd_v: Verifier,
    cmds: Vec<m::ArmCmd>,
    states: Vec<m::ArmState>,
}

impl Peers {
    fn send_sensors(&mut self, s: &m::ArmSensors) {
        let mut buf = [0u8; MAX_DATAGRAM];
        let n = self
            .plant_sealer
            .seal(now_ns(), FW_ID, &(*s).into(), &mut buf)
            .unwrap();
        let _ = self.plant.send_to(&buf[..n], self.fw);
    }
    fn send_setpoint(&mut self, s: &m::ArmSetpoint) {
        let mut buf = [0u8; MAX_DATAGRAM];
        let n = self
            .robotd_sealer
            .seal(now_ns(), FW_ID, &(*s).into(), &mut buf)
            .unwrap();
        let _ = self.robotd.send_to(&buf[..n], self.fw);
    }
    fn drain(&mut self) {
        let mut buf = [0u8; MAX_DATAGRAM + 1];
        while let Ok(n) = self.plant.recv(&mut buf) {
            if let Ok(a) = self.plant_v.verify(now_ns(), &buf[..n])
                && let Message::ArmCmd(c) = a.message
            {
                self.cmds.push(c);
            }
        }
        while let Ok(n) = self.robotd.recv(&mut buf) {
            if let Ok(a) = self.robotd_v.verify(now_ns(), &buf[..n])
                && let Message::ArmState(s) = a.message
            {
                self.states.push(s);
            }
        }
    }
    /// Runs for `dur` at 500 Hz, sending sensors and/or set points.
    fn run(&mut self, dur: Duration, sensors: Option<m::ArmSensors>, sp: Option<m::ArmSetpoint>) {
        self.cmds.clear();
        self.states.clear();
        let end = Instant::now() + dur;
        let mut k = 0u64;
        while Instant::now() < end {
            if let Some(s) = &sensors {
                self.send_sensors(s);
            }
            if let Some(p) = &sp
                && k.is_multiple_of(5)
            {
                self.send_setpoint(p);
            }
            k += 1;
            self.drain();
            std::thread::sleep(Duration::from_millis(2));
        }
    }
}

const KEY: [u8; 32] = [0x44; 32];

/// Starts arm-fw with `extra` flags on a free loopback port, its plant and robotd at these
/// addresses; returns the guard (which kills it) and its port.
fn start(tag: &str, plant: SocketAddr, robotd: SocketAddr, extra: &[&str]) -> (Guard, SocketAddr) {
    let dir = std::env::temp_dir().join(format!("palanquin-armfw-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    TeamKey::write_new(dir.join("team.key"), &KEY).unwrap();
    let fw = socket().1;
    std::fs::write(
        dir.join("arm-fw.toml"),
        format!(
            "member = {MEMBER}\nkey_file = \"team.key\"\nbind = \"{fw}\"\nplant = \"{plant}\"\n\
             robotd = \"{robotd}\"\n"
        ),
    )
    .unwrap();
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
    let key = TeamKey::from_bytes(KEY);
    let (plant, plant_addr) = socket();
    let (robotd, robotd_addr) = socket();
    let (_guard, fw) = start("safe", plant_addr, robotd_addr, &[]);
    let mut p = Peers {
        plant,
        robotd,
        fw,
        plant_sealer: Sealer::new(key.clone(), 1, PLANT_ID, 1),
        robotd_sealer: Sealer::new(key.clone(), 1, MEMBER, 1),
        plant_v: Verifier::new(key.clone(), &VerifierConfig::new(1, PLANT_ID, &[FW_ID])).unwrap(),
        robotd_v: Verifier::new(key, &VerifierConfig::new(1, MEMBER, &[FW_ID])).unwrap(),
        cmds: Vec::new(),
        states: Vec::new(),
    };
    let g = ArmGeometry::testbed();
    let l = g.limb_lengths(&g.home);
    let home = m::ArmSensors {
        positions: l.map(|l| (l - g.spring_free_length) as f32),
        deflections: [0.0; 3],
    };
    let sp = m::ArmSetpoint {
        mode: m::ArmMode::Stiffness,
        x0: m::ArmPose {
            x_a: g.home[0] as f32,
            y_a: g.home[1] as f32,
            theta_a: 0.0,
        },
        stiffness: m::Stiffness::diagonal(350.0, 525.0, 90.0),
        preload: m::Wrench {
            fx: 0.0,
            fy: 44.0,
            mz: 0.0,
        },
        force: m::Wrench::default(),
    };

    // Sensors only: passive, reporting, commands flowing.
    p.run(Duration::from_millis(800), Some(home), None);
    let st = *p.states.last().expect("ArmState while the plant talks");
    assert_eq!(st.mode, m::ArmMode::Passive, "no set point yet: passive");
    assert!(!p.cmds.is_empty(), "ArmCmd flows");
    assert!(
        p.states.len() > 20,
        "ArmState at 100 Hz: {}",
        p.states.len()
    );

    // A stiffness set point: mode follows; the 44 N preload extends limbs 1 and 2.
    p.run(Duration::from_millis(800), Some(home), Some(sp));
    let st = *p.states.last().unwrap();
    assert_eq!(st.mode, m::ArmMode::Stiffness);
    assert!(
        !st.faults.contains(m::ArmFaults::SETPOINT_TIMEOUT),
        "{st:?}"
    );
    let cmd = *p.cmds.last().unwrap();
    assert!(
        cmd.positions[0] > home.positions[0] && cmd.positions[1] > home.positions[1],
        "preload pushes: {cmd:?} vs {home:?}"
    );

    // robotd silent: the last set point's squeeze held under force control, flagged.
    p.run(Duration::from_millis(600), Some(home), None);
    let st = *p.states.last().unwrap();
    assert_eq!(
        st.mode,
        m::ArmMode::Force,
        "the squeeze is held by force control"
    );
    assert!(st.faults.contains(m::ArmFaults::SETPOINT_TIMEOUT), "{st:?}");
    let held = *p.cmds.last().unwrap();
    assert!(
        held.positions[0] > home.positions[0] && held.positions[1] > home.positions[1],
        "still squeezing: {held:?} vs {home:?}"
    );

    // Plant silent: actuators hold the last command, ArmState carries SENSOR.
    p.run(Duration::from_millis(200), Some(home), Some(sp));
    p.run(Duration::from_millis(600), None, Some(sp));
    let st = *p
        .states
        .last()
        .expect("ArmState continues without the plant");
    assert!(st.faults.contains(m::ArmFaults::SENSOR), "{st:?}");
    let n = p.cmds.len();
    assert!(n > 50, "the held command is re-sent: {n}");
    let last = p.cmds[n - 1];
    assert_eq!(p.cmds[n - 20], last, "held, not moving");
}

#[test]
fn under_rt_the_receiver_runs_sched_fifo_just_below_the_loop() {
    // Only where this process may use SCHED_FIFO (root, or CAP_SYS_NICE).
    if !palanquin_rt::sys::may_use_fifo() {
        eprintln!("skipped: SCHED_FIFO is not allowed here (run as root to test --rt)");
        return;
    }
    let (_plant, plant_addr) = socket();
    let (_robotd, robotd_addr) = socket();
    let (guard, _) = start("rt", plant_addr, robotd_addr, &["--rt", "20"]);
    let pid = guard.0.id();
    let fifo = |p| (palanquin_rt::Policy::Fifo, p);
    let wait = Duration::from_secs(10);
    let seen = |name, p| palanquin_rt::sys::await_thread_scheduling(pid, name, fifo(p), wait);
    assert_eq!(seen("arm-fw", 20), Some(fifo(20)), "control loop");
    assert_eq!(seen("rx-arm-fw", 19), Some(fifo(19)), "receiver");
}
