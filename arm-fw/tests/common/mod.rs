//! The fake peers of an arm-fw over real UDP on loopback, shared by the process test
//! (`daemon.rs`) and the in-process test (`run.rs`): the plant's arm port (sends sensors,
//! receives commands) and the robot's robotd (sends set points, receives states).

#![allow(dead_code)] // each test file uses its own part

use palanquin_arm_fw::ArmGeometry;
use palanquin_arm_fw::ids::{PLANT_ID, arm_fw_id};
use palanquin_proto::message as m;
use palanquin_proto::{MAX_DATAGRAM, Message, Sealer, TeamKey, Verifier, VerifierConfig};
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

pub const MEMBER: u16 = 2;
pub const KEY: [u8; 32] = [0x44; 32];

pub fn fw_id() -> u16 {
    arm_fw_id(MEMBER)
}

pub fn now_ns() -> u64 {
    static T0: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();
    T0.get_or_init(Instant::now).elapsed().as_nanos() as u64 + 1
}

/// A non-blocking loopback socket (`drain` takes what has arrived and returns) and its address.
pub fn socket() -> (UdpSocket, SocketAddr) {
    let s = UdpSocket::bind("127.0.0.1:0").expect("bind");
    s.set_nonblocking(true).expect("non-blocking");
    let a = s.local_addr().expect("addr");
    (s, a)
}

/// The plant's sensors with the palm at home and the springs relaxed.
pub fn home_sensors() -> m::ArmSensors {
    let g = ArmGeometry::testbed();
    let l = g.limb_lengths(&g.home);
    m::ArmSensors {
        positions: l.map(|l| (l - g.spring_free_length) as f32),
        deflections: [0.0; 3],
    }
}

/// Experiment 1's set point: the paper's stiffness about home with a 44 N forward preload.
pub fn stiffness_setpoint() -> m::ArmSetpoint {
    let g = ArmGeometry::testbed();
    m::ArmSetpoint {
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
    }
}

/// The fake plant and robotd. What they received during the last [`run`](Self::run), each with
/// its time since that run began.
pub struct Peers {
    plant: UdpSocket,
    robotd: UdpSocket,
    fw: SocketAddr,
    plant_sealer: Sealer,
    robotd_sealer: Sealer,
    plant_v: Verifier,
    robotd_v: Verifier,
    started: Instant,
    pub cmds: Vec<(Duration, m::ArmCmd)>,
    pub states: Vec<(Duration, m::ArmState)>,
}

impl Peers {
    /// Peers on `plant` and `robotd` (from [`socket`]) of the arm-fw at `fw`.
    pub fn new(plant: UdpSocket, robotd: UdpSocket, fw: SocketAddr) -> Self {
        let key = TeamKey::from_bytes(KEY);
        let fw_id = fw_id();
        Peers {
            plant,
            robotd,
            fw,
            plant_sealer: Sealer::new(key.clone(), 1, PLANT_ID, 1),
            robotd_sealer: Sealer::new(key.clone(), 1, MEMBER, 1),
            plant_v: Verifier::new(key.clone(), &VerifierConfig::new(1, PLANT_ID, &[fw_id]))
                .unwrap(),
            robotd_v: Verifier::new(key, &VerifierConfig::new(1, MEMBER, &[fw_id])).unwrap(),
            started: Instant::now(),
            cmds: Vec::new(),
            states: Vec::new(),
        }
    }
    fn send_sensors(&mut self, s: &m::ArmSensors) {
        let mut buf = [0u8; MAX_DATAGRAM];
        let n = self
            .plant_sealer
            .seal(now_ns(), fw_id(), &(*s).into(), &mut buf)
            .unwrap();
        let _ = self.plant.send_to(&buf[..n], self.fw);
    }
    fn send_setpoint(&mut self, s: &m::ArmSetpoint) {
        let mut buf = [0u8; MAX_DATAGRAM];
        let n = self
            .robotd_sealer
            .seal(now_ns(), fw_id(), &(*s).into(), &mut buf)
            .unwrap();
        let _ = self.robotd.send_to(&buf[..n], self.fw);
    }
    fn drain(&mut self) {
        let mut buf = [0u8; MAX_DATAGRAM + 1];
        let at = self.started.elapsed();
        while let Ok(n) = self.plant.recv(&mut buf) {
            if let Ok(a) = self.plant_v.verify(now_ns(), &buf[..n])
                && let Message::ArmCmd(c) = a.message
            {
                self.cmds.push((at, c));
            }
        }
        while let Ok(n) = self.robotd.recv(&mut buf) {
            if let Ok(a) = self.robotd_v.verify(now_ns(), &buf[..n])
                && let Message::ArmState(s) = a.message
            {
                self.states.push((at, s));
            }
        }
    }
    /// Runs for `dur`, sending sensors at 500 Hz and set points at 100 Hz (each if given).
    pub fn run(
        &mut self,
        dur: Duration,
        sensors: Option<m::ArmSensors>,
        sp: Option<m::ArmSetpoint>,
    ) {
        self.cmds.clear();
        self.states.clear();
        self.started = Instant::now();
        let end = self.started + dur;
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
    /// The newest state received in the last run.
    pub fn last_state(&self) -> Option<m::ArmState> {
        self.states.last().map(|s| s.1)
    }
    /// The newest command received in the last run.
    pub fn last_cmd(&self) -> Option<m::ArmCmd> {
        self.cmds.last().map(|c| c.1)
    }
    /// States received later than `after` into the last run.
    pub fn states_after(&self, after: Duration) -> Vec<m::ArmState> {
        self.states
            .iter()
            .filter(|s| s.0 > after)
            .map(|s| s.1)
            .collect()
    }
    /// Commands received later than `after` into the last run.
    pub fn cmds_after(&self, after: Duration) -> Vec<m::ArmCmd> {
        self.cmds
            .iter()
            .filter(|c| c.0 > after)
            .map(|c| c.1)
            .collect()
    }
}
