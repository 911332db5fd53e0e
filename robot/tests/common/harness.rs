//! The one in-memory team harness of the robot tests: each robot runs the robot runtime (as
//! robotd and `palanquin sim` do) on an ideal kinematic platform; datagrams are sealed and
//! verified with proto's Sealer and Verifier and cross an in-memory bus with 1 ms latency and
//! seeded loss per receiver. The runtime decides who a datagram reaches.

use super::{MS, TEAM, arm_state, key};
use palanquin_formation::obstacle::Obstacle;
use palanquin_formation::pose::{Pose2, rotate};
use palanquin_proto::Sealer;
use palanquin_proto::header::BROADCAST;
use palanquin_proto::message::Message;
use palanquin_proto::receive::{Accepted, Verifier, VerifierConfig};
use palanquin_robot::RobotCore;
use palanquin_robot::detect::Scan;
use palanquin_robot::runtime::{
    BusSend, DEFAULT_ARM_STATE_TIMEOUT_NS, DEFAULT_ODOMETRY_TIMEOUT_NS, Inputs, Odometry,
    RobotRuntime, RuntimeConfig, Stamped,
};

/// Control tick, ns (100 Hz).
pub const TICK: u64 = 10 * MS;
/// Bus latency, ns.
pub const LATENCY: u64 = MS;

/// One robot of the harness.
pub struct Bot {
    pub runtime: RobotRuntime,
    pub pose: Pose2,
    /// The body twist it drove in the last tick (what its odometry measures).
    pub twist: [f64; 3],
    sealer: Sealer,
    verifier: Verifier,
    inbox: Vec<Accepted>,
    /// Powered off (no ticks, no datagrams, deaf) before this time.
    pub wakes_at: u64,
    /// Sends nothing from this time on (a cut cable).
    pub silent_after: Option<u64>,
    /// Receives nothing in `[from, until)` (a burst of loss on every link to it).
    pub deaf: Option<(u64, u64)>,
    /// When its runtime said it may exit (a daemon then exits: no ticks, no datagrams).
    pub exited_at: Option<u64>,
    /// Obstacles its range sensor sees (a 61-beam forward scanner, every 100 ms).
    pub sees: Vec<Obstacle>,
    scan: Option<(u64, Scan)>,
    /// An ideal arm and lift axis (a whole task): the arm's wrench is the preload of the
    /// newest set point, the axis's height its newest command.
    pub ideal_hardware: bool,
    /// The ideal arm finds no face: its wrench stays zero (a grasp that never holds).
    pub grasp_fails: bool,
    /// The newest arm set point and lift command this robot sent.
    pub arm_setpoint: Option<palanquin_proto::message::ArmSetpoint>,
    pub lift: f64,
}

impl Bot {
    /// Its core.
    pub fn core(&self) -> &RobotCore {
        self.runtime.core()
    }

    fn alive(&self, t: u64) -> bool {
        t >= self.wakes_at && self.exited_at.is_none()
    }

    fn sends(&self, t: u64) -> bool {
        self.alive(t) && self.silent_after.is_none_or(|s| t < s)
    }
}

/// The team on its in-memory bus.
pub struct Team {
    pub bots: Vec<Bot>,
    /// Time, ns.
    pub t: u64,
    /// Probability that a datagram is lost on its way to one receiver.
    pub loss: f64,
    /// The loss stream's state (xorshift64*; any non-zero seed).
    pub rng: u64,
    /// Raw messages to inject: (time, sender index, destination, message).
    pub inject: Vec<(u64, usize, u16, Message)>,
    /// Every bus message sent in the last step: (sender index, message and its receivers).
    pub sent: Vec<(usize, BusSend)>,
    /// Datagrams in flight: (delivery time, receiver index, bytes).
    wire: Vec<(u64, usize, Vec<u8>)>,
}

impl Team {
    /// Robots with ids 1..=n from `cores` at their start poses.
    pub fn new(cores: Vec<(RobotCore, Pose2)>) -> Team {
        let ids: Vec<u16> = (1..=cores.len() as u16).collect();
        let bots = cores
            .into_iter()
            .map(|(core, pose)| {
                let id = core.id();
                let cfg = RuntimeConfig {
                    control_rate_hz: 1e9 / TICK as f64,
                    bus_rate_hz: 50.0,
                    odometry_timeout_ns: DEFAULT_ODOMETRY_TIMEOUT_NS,
                    arm_state_timeout_ns: Some(DEFAULT_ARM_STATE_TIMEOUT_NS),
                    detects_obstacles: true,
                    exit_after_stop_s: 1.0,
                    peers: ids.iter().copied().filter(|&p| p != id).collect(),
                };
                Bot {
                    runtime: RobotRuntime::new(core, cfg),
                    pose,
                    twist: [0.0; 3],
                    sealer: Sealer::new(key(), TEAM, id, 1),
                    verifier: Verifier::new(key(), &VerifierConfig::new(TEAM, id, &ids)).unwrap(),
                    inbox: Vec::new(),
                    wakes_at: 0,
                    silent_after: None,
                    deaf: None,
                    exited_at: None,
                    sees: Vec::new(),
                    scan: None,
                    ideal_hardware: false,
                    grasp_fails: false,
                    arm_setpoint: None,
                    lift: 0.0,
                }
            })
            .collect();
        Team {
            bots,
            t: 0,
            loss: 0.0,
            rng: 0x9E37_79B9_7F4A_7C15,
            inject: Vec::new(),
            sent: Vec::new(),
            wire: Vec::new(),
        }
    }

    fn lose(&mut self) -> bool {
        // xorshift64*: seeded, deterministic.
        self.rng ^= self.rng >> 12;
        self.rng ^= self.rng << 25;
        self.rng ^= self.rng >> 27;
        let x = self.rng.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11;
        (x as f64 / (1u64 << 53) as f64) < self.loss
    }

    /// Runs 1 ms steps until `done` holds or `limit_ms` more have passed; true if `done`.
    pub fn run_until(&mut self, limit_ms: u64, done: impl Fn(&Team) -> bool) -> bool {
        let end = self.t + limit_ms * MS;
        while self.t < end {
            if done(self) {
                return true;
            }
            self.step();
            self.t += MS;
        }
        done(self)
    }

    /// One 1 ms step: deliveries due, then every robot's control tick (with its bus sends).
    pub fn step(&mut self) {
        let t = self.t;
        self.sent.clear();
        let (due, later): (Vec<_>, Vec<_>) = std::mem::take(&mut self.wire)
            .into_iter()
            .partition(|(at, ..)| *at <= t);
        self.wire = later;
        for (at, j, bytes) in due {
            let b = &mut self.bots[j];
            let deaf = b
                .deaf
                .is_some_and(|(from, until)| (from..until).contains(&at));
            if b.alive(at)
                && !deaf
                && let Ok(a) = b.verifier.verify(at, &bytes)
            {
                b.inbox.push(a);
            }
        }
        if !t.is_multiple_of(TICK) {
            return;
        }
        for i in 0..self.bots.len() {
            self.tick(i, t);
        }
    }

    fn tick(&mut self, i: usize, t: u64) {
        let everyone: Vec<u16> = (1..=self.bots.len() as u16).collect();
        let injected: Vec<(u16, Message)> = self
            .inject
            .iter()
            .filter(|(at, j, ..)| *at == t && *j == i)
            .map(|&(_, _, dest, message)| (dest, message))
            .collect();
        let b = &mut self.bots[i];
        if !b.alive(t) {
            return;
        }
        if !b.sees.is_empty() && t.is_multiple_of(100 * MS) {
            b.scan = Some((t, scan(&b.pose, &b.sees)));
        }
        let inputs = Inputs {
            odometry: Some(Stamped {
                value: Odometry {
                    pose: b.pose,
                    twist: b.twist,
                },
                received_ns: t,
                seq: t,
            }),
            scan: b.scan.as_ref().map(|(seq, s)| Stamped {
                value: s,
                received_ns: *seq,
                seq: *seq,
            }),
            arm: Some(Stamped {
                value: match (b.ideal_hardware, b.arm_setpoint) {
                    (true, Some(sp)) => palanquin_proto::message::ArmState {
                        wrench: if b.grasp_fails {
                            palanquin_proto::message::Wrench::default()
                        } else {
                            sp.preload
                        },
                        ..arm_state()
                    },
                    _ => arm_state(),
                },
                received_ns: t,
                seq: t,
            }),
            lift: b.ideal_hardware.then_some(Stamped {
                // The object rests at the grasp height (0) and hangs on the axes above it.
                value: palanquin_proto::message::LiftState {
                    height: b.lift as f32,
                    load: if b.lift > 0.0 { 12.5 } else { 0.0 },
                },
                received_ns: t,
                seq: t,
            }),
        };
        let tick = b.runtime.tick(t, &inputs, b.inbox.drain(..));
        if let Some(sp) = tick.arm_setpoint {
            b.arm_setpoint = Some(sp);
        }
        if let Some(h) = tick.lift {
            b.lift = h;
        }
        let d = tick.drive.unwrap_or_default();
        let v = rotate([d.vx, d.vy], b.pose.theta);
        let dt = TICK as f64 * 1e-9;
        b.pose = Pose2::new(
            b.pose.x + v[0] * dt,
            b.pose.y + v[1] * dt,
            b.pose.theta + d.omega * dt,
        );
        b.twist = [d.vx, d.vy, d.omega];
        if tick.exit {
            b.exited_at = Some(t);
        }
        if !b.sends(t) {
            return;
        }
        let mut sends = Vec::new();
        if let Some(bus) = tick.bus {
            b.sealer.set_epoch(bus.epoch);
            sends = bus.sends;
        }
        // Injected messages go out as this robot's: to their destination, a broadcast to
        // everyone else.
        let me = b.core().id();
        for (dest, message) in injected {
            let to = everyone
                .iter()
                .copied()
                .filter(|&id| id != me && (dest == BROADCAST || dest == id))
                .collect();
            sends.push(BusSend { dest, message, to });
        }
        for send in sends {
            let mut buf = [0u8; 576];
            let n = self.bots[i]
                .sealer
                .seal(t, send.dest, &send.message, &mut buf)
                .unwrap();
            for &to in &send.to {
                if !self.lose() {
                    self.wire
                        .push((t + LATENCY, usize::from(to) - 1, buf[..n].to_vec()));
                }
            }
            self.sent.push((i, send));
        }
    }
}

/// Ranges of a 61-beam forward scanner (±60 degrees, 4 m) against circles.
pub fn scan(pose: &Pose2, obstacles: &[Obstacle]) -> Scan {
    let (n, amin, step, rmax) = (61, -1.047, 2.094 / 60.0, 4.0);
    let ranges = (0..n)
        .map(|i| {
            let a = pose.theta + amin + i as f64 * step;
            let d = [a.cos(), a.sin()];
            obstacles
                .iter()
                .filter_map(|o| match *o {
                    Obstacle::Circle { center, radius } => {
                        let f = [pose.x - center[0], pose.y - center[1]];
                        let b = f[0] * d[0] + f[1] * d[1];
                        let c = f[0] * f[0] + f[1] * f[1] - radius * radius;
                        let disc = b * b - c;
                        (disc >= 0.0 && -b - disc.sqrt() > 0.0).then(|| -b - disc.sqrt())
                    }
                    Obstacle::Box { .. } => None,
                })
                .fold(0.0f64, |acc, r| if acc == 0.0 { r } else { acc.min(r) })
        })
        .map(|r| if r >= rmax { 0.0 } else { r })
        .collect();
    Scan {
        angle_min: amin,
        angle_step: step,
        range_max: rmax,
        ranges,
    }
}
