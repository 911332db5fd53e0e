//! The `plant` daemon as a library: [`run`] steps the [`World`] in real time on a real-time loop
//! thread over bound UDP sockets until a shutdown flag is set, so a test can run the plant
//! in-process over loopback and `main` only parses flags and files, binds and waits for signals.
//!
//! What a run guarantees (the hardware boundary of DESIGN.md):
//! - per robot, the ports a real robot's drivers would serve: locomotion (DriveCmd in; Odometry
//!   at `odometry_rate_hz` and RangeScan whenever the world's range sensor has a fresh scan,
//!   out) and, with the active arm, arm (ArmCmd in; ArmSensors at `arm_sensors_rate_hz` out);
//!   ground truth as Telemetry ([`crate::telemetry`]: the object on channel 1, robot i on
//!   channel 256 + i) at `telemetry_rate_hz` to the optional telemetry address. Rates are
//!   decimations of the physics rate. Telemetry is exact in plant time: a wake-up that steps
//!   over missed periods sends the telemetry of every grid instant among them (the newest
//!   [`MAX_TELEMETRY_BURST`] datagrams' worth), so the record keeps its rate under load. Sensors are decimations of the loop's wake-ups: after a stall
//!   a robot gets the newest reading once, not a burst of stale ones;
//! - every datagram is sealed and verified with the team key; a port accepts only its own
//!   sender (robotd of member n on robot n's locomotion port, that member's arm-fw on its arm
//!   port; ids from [`palanquin_proto::ids`]); receivers keep the newest command only, nothing
//!   queues; the receivers belong to the daemon's IO runtime (proto's [`IoRuntime`]: the IO
//!   thread [`IO_THREAD`], which in the binary waits for the signals, and a receiver thread per
//!   port, `rx-{robot}-loco` / `rx-{robot}-arm`, or with `--io tasks` a task per port on it;
//!   under `--rt` SCHED_FIFO one below the physics loop);
//! - with `wait_for_team` physics holds at plant time 0 until every robot has driven and every
//!   arm has commanded, sensors flowing meanwhile;
//! - a late loop wake-up steps the world over the missed periods too (one period at a time, at
//!   most [`MAX_CATCH_UP`] per wake-up; a longer stall loses the rest, says so on stderr and
//!   counts it in [`Summary::lost_time_s`]), so plant time keeps up with wall time;
//! - motor watchdogs are the world's own (a platform whose last command is older than its
//!   `watchdog_timeout` brakes to a stop; arm actuators hold their last set point);
//! - physical failures (drops, crushing) are logged, listed in [`Summary::failures`] and the
//!   world keeps running; a physics error stops the loop and is returned in
//!   [`Summary::error`] (the summary is still worth writing).

pub mod config;

pub use config::{PlantDaemonConfig, RobotPorts, check_world, load_toml};

use crate::WorldConfig;
use crate::config::ObjectConfig;
use crate::platform::{DriveCommand, DriveSchedule};
use crate::telemetry::{self, ObjectTelemetry, RobotTruthTelemetry};
use crate::world::{RobotInput, World};
use anyhow::Context;
use palanquin_arm_fw::ArmCommand;
use palanquin_proto::ids::{PLANT_ID, arm_fw_id};
use palanquin_proto::link::endpoint as link;
use palanquin_proto::link::{IoRuntime, Receivers};
use palanquin_proto::message as m;
use palanquin_proto::{
    BROADCAST, BoundedList, Clock, MonotonicClock, Sealer, TeamKey, Verifier, VerifierConfig,
};
use palanquin_rt::{
    Control, LatestReader, LoopConfig, RtRequest, TimingReport, latest, spawn_loop,
};
use serde::{Deserialize, Serialize};
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// At most this many physics steps per loop tick: a stall longer than that (0.2 s at 1 kHz)
/// loses the rest of its time instead of stepping the world in a burst.
pub const MAX_CATCH_UP: u64 = 200;

/// At most this many telemetry datagrams per loop tick: a wake-up after a stall sends the
/// telemetry of the newest grid instants it stepped over that fit (one datagram for the object
/// and one per robot each), so a large team's record does not flood the collector's socket
/// (about 160 such datagrams fill Linux's default receive buffer); exp1's three per instant
/// keep every instant of a stall up to [`MAX_CATCH_UP`].
pub const MAX_TELEMETRY_BURST: usize = 256;

/// How often [`run`] looks at the shutdown flag.
const POLL: Duration = Duration::from_millis(50);
/// The name of the daemon's IO thread (its receivers and, in the binary, its signals).
pub const IO_THREAD: &str = "plant-io";

/// What a run did (the daemon writes it as JSON with `--summary`; `palanquin run` reads its
/// `failures` and `timing`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Plant time reached, s.
    pub plant_time_s: f64,
    /// Physical failures (object dropped, crushed, ...), in order.
    pub failures: Vec<String>,
    /// Final object pose `(x, y, theta)`, m and rad.
    pub object_pose: [f64; 3],
    /// Per robot: datagrams accepted / rejected on the locomotion and arm ports.
    pub links: Vec<LinkCounts>,
    /// Every port's rejections (`NAME-drive`, `NAME-arm`) by reason, source address and sender.
    #[serde(default)]
    pub rejects: std::collections::BTreeMap<String, palanquin_proto::RejectReport>,
    /// Timing of the physics loop (absent if the loop thread could not be joined).
    pub timing: Option<TimingReport>,
    /// Error that stopped the physics, if any.
    pub error: Option<String>,
    /// Plant time lost to loop stalls longer than the catch-up limit, s.
    pub lost_time_s: f64,
}

/// The datagram counters of one robot's ports.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct LinkCounts {
    /// The robot's name.
    pub name: String,
    /// DriveCmd datagrams accepted on the locomotion port.
    pub drive_accepted: u64,
    /// Datagrams rejected on the locomotion port (bad MAC, replay, wrong sender, ...).
    pub drive_rejected: u64,
    /// ArmCmd datagrams accepted on the arm port (0 without an arm).
    pub arm_accepted: u64,
    /// Datagrams rejected on the arm port.
    pub arm_rejected: u64,
}

/// The plant's bound sockets, one per port of its configuration. Each receives on the IO
/// runtime (a thread of its own, or a task) and the physics loop sends from a clone, so a port
/// answers from the address it was bound to.
#[derive(Debug)]
pub struct Sockets {
    /// Per robot, in the configuration's order.
    pub robots: Vec<RobotSockets>,
    /// Where Telemetry leaves from: present exactly when the configuration has a telemetry
    /// address.
    pub telemetry: Option<UdpSocket>,
}

/// The bound ports of one robot.
#[derive(Debug)]
pub struct RobotSockets {
    /// The locomotion port: DriveCmd in, Odometry and RangeScan out.
    pub locomotion: UdpSocket,
    /// The arm port (robots with an active arm): ArmCmd in, ArmSensors out.
    pub arm: Option<UdpSocket>,
}

impl Sockets {
    /// Binds every port `cfg` names (errors name the port's role and address); the telemetry
    /// socket on an ephemeral port of the telemetry address's family.
    pub fn bind(cfg: &PlantDaemonConfig) -> anyhow::Result<Self> {
        let mut robots = Vec::with_capacity(cfg.robots.len());
        for ports in &cfg.robots {
            let (locomotion, _) =
                link::bind(&format!("{} locomotion", ports.name), ports.locomotion)?;
            let arm = match ports.arm {
                Some(addr) => Some(link::bind(&format!("{} arm", ports.name), addr)?.0),
                None => None,
            };
            robots.push(RobotSockets { locomotion, arm });
        }
        let telemetry = match cfg.telemetry {
            Some(addr) => {
                let any: SocketAddr = if addr.is_ipv4() {
                    "0.0.0.0:0".parse()?
                } else {
                    "[::]:0".parse()?
                };
                Some(link::bind("telemetry", any)?.1)
            }
            None => None,
        };
        Ok(Sockets { robots, telemetry })
    }

    /// Refuses sockets that do not match `cfg` port for port.
    fn check(&self, cfg: &PlantDaemonConfig) -> anyhow::Result<()> {
        if self.robots.len() != cfg.robots.len() {
            anyhow::bail!(
                "sockets: {} robots, but the configuration has {}",
                self.robots.len(),
                cfg.robots.len()
            );
        }
        for (i, (s, p)) in self.robots.iter().zip(&cfg.robots).enumerate() {
            if s.arm.is_some() != p.arm.is_some() {
                anyhow::bail!(
                    "sockets: robot {i} ({}) has {} arm socket, but robots[{i}].arm is {}",
                    p.name,
                    if s.arm.is_some() { "an" } else { "no" },
                    if p.arm.is_some() { "set" } else { "absent" }
                );
            }
        }
        if self.telemetry.is_some() != cfg.telemetry.is_some() {
            anyhow::bail!(
                "sockets: the telemetry socket is {}, but telemetry is {}",
                if self.telemetry.is_some() {
                    "given"
                } else {
                    "missing"
                },
                if cfg.telemetry.is_some() {
                    "set"
                } else {
                    "absent"
                }
            );
        }
        Ok(())
    }
}

/// Runs the plant for `cfg` and `world` over `sockets` (bound, one per port of `cfg`:
/// [`Sockets::bind`]) until `shutdown` is set or the physics stops, and returns the summary.
/// `rt` is the physics loop's real-time request (the IO threads run one priority below it);
/// refusals are reported on stderr, never fatal.
///
/// Errors, before anything starts: an invalid `cfg` ([`PlantDaemonConfig::check`]) or `world`
/// ([`WorldConfig::validate`], [`check_world`]), sockets that do not match `cfg`, a socket
/// that cannot be cloned or registered with the IO runtime, or a thread that cannot be
/// started. A physics error is not an `Err`: it ends the run and is in [`Summary::error`].
pub fn run(
    cfg: &PlantDaemonConfig,
    world: WorldConfig,
    key: TeamKey,
    sockets: Sockets,
    rt: RtRequest,
    shutdown: &AtomicBool,
) -> anyhow::Result<Summary> {
    let io = io_runtime(&rt, Receivers::default())?;
    run_on(io, cfg, world, key, sockets, rt, shutdown)
}

/// The daemon's IO runtime: the thread [`IO_THREAD`], its receivers as `receivers` says, under
/// `rt`'s SCHED_FIFO one priority below the physics loop (a refusal is said on stderr, never
/// fatal).
pub fn io_runtime(rt: &RtRequest, receivers: Receivers) -> anyhow::Result<IoRuntime> {
    let setup = palanquin_rt::io_thread_setup("plant", IO_THREAD, rt);
    IoRuntime::start(IO_THREAD, receivers, setup).context("IO runtime")
}

/// [`run`] with the receivers on `io` (from [`io_runtime`]), which the binary also waits for
/// its signals on; `io` is stopped once the physics loop has ended, before the counters are
/// read, and on every error return (dropped).
pub fn run_on(
    io: IoRuntime,
    cfg: &PlantDaemonConfig,
    world: WorldConfig,
    key: TeamKey,
    sockets: Sockets,
    rt: RtRequest,
    shutdown: &AtomicBool,
) -> anyhow::Result<Summary> {
    cfg.check(&world)?;
    check_world(&world)?;
    sockets.check(cfg)?;
    let world_cfg = world;
    let world = World::new(world_cfg.clone()).map_err(|e| anyhow::anyhow!("world: {e}"))?;

    let clock = MonotonicClock::new();
    let incarnation = palanquin_proto::incarnation::incarnation_from_wall_clock();
    let mut counters = Vec::new();
    let mut ios = Vec::new();
    let Sockets {
        robots: robot_sockets,
        telemetry: telemetry_socket,
    } = sockets;
    for (i, (ports, socks)) in cfg.robots.iter().zip(robot_sockets).enumerate() {
        let member = (i + 1) as u16;
        let role = format!("{}-loco", ports.name);
        let tx = socks
            .locomotion
            .try_clone()
            .with_context(|| format!("{role} port: clone"))?;
        let verifier = Verifier::new(
            key.clone(),
            &VerifierConfig::new(cfg.team, PLANT_ID, &[member]),
        )
        .context("locomotion verifier")?;
        let (mut drive_w, drive_r) = latest::<m::DriveCmd>();
        let (mut lift_w, lift_r) = latest::<m::LiftCmd>();
        let (mut from_w, from_r) = latest::<SocketAddr>();
        let loco_counts = Arc::new(link::RxCounters::default());
        io.receive(
            &role,
            socks.locomotion,
            verifier,
            clock,
            loco_counts.clone(),
            move |from, a| {
                // Latest values only: a late, older command must not replace a newer one.
                if !a.is_newest() {
                    return;
                }
                match a.message {
                    m::Message::DriveCmd(c) => {
                        drive_w.publish(c, a.received_ns);
                        from_w.publish(from, a.received_ns);
                    }
                    m::Message::LiftCmd(c) => {
                        lift_w.publish(c, a.received_ns);
                    }
                    _ => {}
                }
            },
        )?;
        let mut arm_counts = None;
        let arm = match socks.arm {
            Some(socket) => {
                let role = format!("{}-arm", ports.name);
                let tx = socket
                    .try_clone()
                    .with_context(|| format!("{role} port: clone"))?;
                let fw = arm_fw_id(member);
                let verifier =
                    Verifier::new(key.clone(), &VerifierConfig::new(cfg.team, PLANT_ID, &[fw]))
                        .context("arm verifier")?;
                let (mut cmd_w, cmd_r) = latest::<m::ArmCmd>();
                let (mut from_w, from_r) = latest::<SocketAddr>();
                let c = Arc::new(link::RxCounters::default());
                arm_counts = Some(c.clone());
                io.receive(&role, socket, verifier, clock, c, move |from, a| {
                    if let m::Message::ArmCmd(c) = a.message
                        && a.is_newest()
                    {
                        cmd_w.publish(c, a.received_ns);
                        from_w.publish(from, a.received_ns);
                    }
                })?;
                Some(ArmIo {
                    tx,
                    sealer: Sealer::new(key.clone(), cfg.team, PLANT_ID, incarnation),
                    arm_fw: ports.arm_fw,
                    learned: from_r,
                    cmd: cmd_r,
                    last_seq: 0,
                })
            }
            None => None,
        };
        counters.push((ports.name.clone(), loco_counts, arm_counts));
        ios.push(RobotIo {
            member,
            loco_tx: tx,
            loco_sealer: Sealer::new(key.clone(), cfg.team, PLANT_ID, incarnation),
            robotd: ports.robotd,
            robotd_learned: from_r,
            drive: drive_r,
            last_drive_seq: 0,
            lift: lift_r,
            last_lift_seq: 0,
            axis_rest: world_cfg.robots[i]
                .effector
                .vertical_axis()
                .map(|l| l.rest_height),
            arm,
            range_max: world_cfg.robots[i]
                .range_sensor
                .as_ref()
                .map_or(0.0, |r| r.max_range),
        });
    }
    let telemetry = match (telemetry_socket, cfg.telemetry) {
        (Some(tx), Some(addr)) => Some((
            tx,
            Sealer::new(key.clone(), cfg.team, PLANT_ID, incarnation),
            addr,
        )),
        _ => None,
    };
    let bound: Vec<String> = ios
        .iter()
        .zip(&cfg.robots)
        .map(|(io, p)| {
            let loco = local(&io.loco_tx);
            match &io.arm {
                Some(a) => format!("{} loco {loco} arm {}", p.name, local(&a.tx)),
                None => format!("{} loco {loco}", p.name),
            }
        })
        .collect();

    let summary = Arc::new(Mutex::new(Summary::default()));
    let period_ns = (1e9 / world_cfg.physics_rate_hz).round() as u64;
    // Sensor and telemetry rates are decimations of the physics steps.
    let every = |rate: f64| (world_cfg.physics_rate_hz / rate).round().max(1.0) as u64;
    let loop_cfg = LoopConfig::new("plant-physics", period_ns).with_rt(rt.clone());
    let mut physics = Physics {
        world,
        ios,
        telemetry,
        clock,
        period_s: period_ns as f64 * 1e-9,
        odo_every: every(cfg.odometry_rate_hz),
        arm_every: every(cfg.arm_sensors_rate_hz),
        tel_every: every(cfg.telemetry_rate_hz),
        inputs: vec![RobotInput::default(); world_cfg.robots.len()],
        summary: summary.clone(),
        step: 0,
        physics_steps: 0,
        object: world_cfg.object.clone(),
        waiting: cfg.wait_for_team,
    };
    let handle = spawn_loop(loop_cfg, move |tick| physics.tick(tick.missed))
        .map_err(|e| anyhow::anyhow!("physics loop: {e}"))?;
    eprintln!("plant: {}", handle.rt_status().summary_line());
    eprintln!(
        "plant: {} robots, physics {} Hz; ports: {}",
        world_cfg.robots.len(),
        world_cfg.physics_rate_hz,
        bound.join(", ")
    );

    while !shutdown.load(Ordering::Relaxed) && !handle.is_finished() {
        std::thread::sleep(POLL);
    }
    let timing = handle.finish();
    io.stop();
    let mut s = std::mem::take(&mut *summary.lock().unwrap_or_else(|e| e.into_inner()));
    s.timing = timing;
    for (name, loco, arm) in &counters {
        s.rejects
            .insert(format!("{name}-drive"), loco.tally().report());
        if let Some(a) = arm {
            s.rejects.insert(format!("{name}-arm"), a.tally().report());
        }
    }
    s.links = counters
        .iter()
        .map(|(name, loco, arm)| LinkCounts {
            name: name.clone(),
            drive_accepted: loco.accepted.load(Ordering::Relaxed),
            drive_rejected: loco.rejected.load(Ordering::Relaxed),
            arm_accepted: arm
                .as_ref()
                .map_or(0, |a| a.accepted.load(Ordering::Relaxed)),
            arm_rejected: arm
                .as_ref()
                .map_or(0, |a| a.rejected.load(Ordering::Relaxed)),
        })
        .collect();
    Ok(s)
}

fn local(s: &UdpSocket) -> String {
    s.local_addr()
        .map_or_else(|e| format!("? ({e})"), |a| a.to_string())
}

/// The sending side of one robot, owned by the loop thread.
struct RobotIo {
    member: u16,
    loco_tx: UdpSocket,
    loco_sealer: Sealer,
    robotd: Option<SocketAddr>,
    robotd_learned: LatestReader<SocketAddr>,
    drive: LatestReader<m::DriveCmd>,
    last_drive_seq: u64,
    /// The newest lift axis command (height above the axis's rest height).
    lift: LatestReader<m::LiftCmd>,
    last_lift_seq: u64,
    /// The rest height of the effector's vertical axis, if it has one (m): LiftCmd and
    /// LiftState are relative to it.
    axis_rest: Option<f64>,
    arm: Option<ArmIo>,
    range_max: f64,
}

struct ArmIo {
    tx: UdpSocket,
    sealer: Sealer,
    arm_fw: Option<SocketAddr>,
    learned: LatestReader<SocketAddr>,
    cmd: LatestReader<m::ArmCmd>,
    last_seq: u64,
}

/// The physics loop's state (owned by the loop thread).
struct Physics {
    world: World,
    ios: Vec<RobotIo>,
    telemetry: Option<(UdpSocket, Sealer, SocketAddr)>,
    clock: MonotonicClock,
    period_s: f64,
    odo_every: u64,
    arm_every: u64,
    tel_every: u64,
    inputs: Vec<RobotInput>,
    summary: Arc<Mutex<Summary>>,
    /// Loop ticks (wake-ups) so far: sensors are decimations of these.
    step: u64,
    /// Physics steps so far: telemetry is a decimation of these.
    physics_steps: u64,
    /// The object's configuration (for the board's bending ratio).
    object: Option<ObjectConfig>,
    /// Physics has not started: waiting for every robot's first DriveCmd and every arm's
    /// first ArmCmd (`wait_for_team`).
    waiting: bool,
}

/// How many of the telemetry instants among `steps` physics steps after `done` (every
/// `every`-th step is one) a wake-up leaves out, the oldest first, so that it sends at most
/// [`MAX_TELEMETRY_BURST`] datagrams of `per_instant` each (always the newest instant).
fn telemetry_skipped(done: u64, steps: u64, every: u64, per_instant: usize) -> u64 {
    let instants = (done + steps) / every - done / every;
    let fit = (MAX_TELEMETRY_BURST / per_instant.max(1)).max(1) as u64;
    instants.saturating_sub(fit)
}

/// The drive schedule a DriveCmd carries, in the plant's units (the wire's rules guarantee a
/// positive spacing whenever it is not empty).
fn schedule_of(cmd: &m::DriveCmd) -> DriveSchedule {
    const _: () = assert!(crate::platform::DRIVE_SCHEDULE_LEN >= m::MAX_DRIVE_AHEAD);
    DriveSchedule::from_wire(
        cmd.ahead_t0_ns,
        cmd.ahead_dt_ns,
        cmd.ahead.as_slice().iter().map(|t| [t.vx, t.vy, t.omega]),
    )
}

impl Physics {
    fn tick(&mut self, missed: u64) -> Control {
        let t = self.world.time();
        for (io, input) in self.ios.iter_mut().zip(&mut self.inputs) {
            if let Some(s) = io.drive.latest()
                && s.seq != io.last_drive_seq
            {
                io.last_drive_seq = s.seq;
                let tw = s.value.twist;
                input.drive = Some(DriveCommand {
                    velocity: [tw.vx as f64, tw.vy as f64, tw.omega as f64],
                    issued_at: t,
                    // The sender's watchdog time (0: the platform's own).
                    timeout: (s.value.timeout_ns > 0).then(|| f64::from(s.value.timeout_ns) * 1e-9),
                    schedule: schedule_of(&s.value),
                });
            }
            if let (Some(rest), Some(s)) = (io.axis_rest, io.lift.latest())
                && s.seq != io.last_lift_seq
            {
                io.last_lift_seq = s.seq;
                input.lift = Some(rest + f64::from(s.value.height));
            }
            if let Some(arm) = &mut io.arm
                && let Some(s) = arm.cmd.latest()
                && s.seq != arm.last_seq
            {
                arm.last_seq = s.seq;
                input.arm = Some(ArmCommand {
                    actuator_pos: s.value.positions.map(f64::from),
                });
            }
        }
        if self.waiting {
            // The object rests where the set-up puts it until every robot drives and every
            // arm commands (then the team holds it from its first physics step, as in `sim`).
            self.waiting = !self.ios.iter().all(|io| {
                io.last_drive_seq != 0 && io.arm.as_ref().is_none_or(|a| a.last_seq != 0)
            });
            if !self.waiting {
                eprintln!("plant: every robot drives and every arm commands: physics starts");
            }
        }
        // Missed deadlines are stepped over too, one period at a time, so plant time keeps up
        // with wall time; a stall longer than MAX_CATCH_UP periods loses the rest (counted).
        let mut res = Ok(());
        if !self.waiting {
            let steps = (1 + missed).min(MAX_CATCH_UP);
            if missed > 0 && (1 + missed) > MAX_CATCH_UP {
                let lost = (1 + missed - MAX_CATCH_UP) as f64 * self.period_s;
                eprintln!(
                    "plant: the loop stalled for {} periods; {lost:.3} s of plant time lost",
                    1 + missed
                );
                self.summary
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .lost_time_s += lost;
            }
            let mut skip = telemetry_skipped(
                self.physics_steps,
                steps,
                self.tel_every,
                1 + self.ios.len(),
            );
            for k in 0..steps {
                res = self.world.step(self.period_s, &self.inputs).map(|_| ());
                if k == 0 {
                    for input in &mut self.inputs {
                        input.drive = None;
                        input.arm = None;
                        input.lift = None;
                    }
                }
                if res.is_err() {
                    break;
                }
                // Failures start in a step: record each step's, catch-up steps included.
                let events = &self.world.output().events;
                if !events.is_empty() {
                    let mut s = self.summary.lock().unwrap_or_else(|e| e.into_inner());
                    for e in events {
                        eprintln!("plant: FAILURE {e}");
                        s.failures.push(e.to_string());
                    }
                }
                // Telemetry is the run's record: every instant of its grid in plant time,
                // catch-up steps included (a wake-up that steps over missed periods sends
                // each one's), so a loaded machine records as many samples as an idle one.
                self.physics_steps += 1;
                if self.physics_steps.is_multiple_of(self.tel_every) {
                    if skip > 0 {
                        skip -= 1;
                    } else {
                        self.send_telemetry();
                    }
                }
            }
        }
        for input in &mut self.inputs {
            input.drive = None;
            input.arm = None;
            input.lift = None;
        }
        if let Err(e) = res {
            let mut s = self.summary.lock().unwrap_or_else(|e| e.into_inner());
            s.error = Some(e.to_string());
            s.plant_time_s = self.world.time();
            return Control::Stop;
        }
        self.step += 1;
        let now = self.clock.now_ns();
        let out = self.world.output();
        for (i, io) in self.ios.iter_mut().enumerate() {
            let o = &out.robots[i];
            let robotd = io
                .robotd
                .or_else(|| io.robotd_learned.latest().map(|s| s.value));
            if let Some(to) = robotd {
                if self.step.is_multiple_of(self.odo_every) {
                    let od = &o.odometry;
                    let mut ticks = [0i32; 4];
                    for (t, v) in ticks.iter_mut().zip(od.ticks) {
                        // Wrapping counters, as encoder registers are.
                        *t = v as i32;
                    }
                    let msg = m::Odometry {
                        pose: m::Pose2 {
                            x: od.pose[0] as f32,
                            y: od.pose[1] as f32,
                            theta: od.pose[2] as f32,
                        },
                        twist: m::Twist2 {
                            vx: od.velocity[0] as f32,
                            vy: od.velocity[1] as f32,
                            omega: od.velocity[2] as f32,
                        },
                        ticks,
                    };
                    link::send(
                        &io.loco_tx,
                        &mut io.loco_sealer,
                        now,
                        io.member,
                        &msg.into(),
                        to,
                    );
                    // The lift axis with the odometry, relative to its rest height.
                    if let (Some(rest), Some(v)) = (io.axis_rest, o.vertical.as_ref()) {
                        let msg = m::LiftState {
                            height: (v.height - rest) as f32,
                            load: v.load as f32,
                        };
                        link::send(
                            &io.loco_tx,
                            &mut io.loco_sealer,
                            now,
                            io.member,
                            &msg.into(),
                            to,
                        );
                    }
                }
                if let Some(r) = o.range.as_ref().filter(|r| r.fresh) {
                    let mut ranges = BoundedList::new();
                    for &x in r.ranges.iter().take(m::MAX_RANGES) {
                        // 0 = no return within range_max (the wire's convention).
                        let v = if x.is_finite() && x < io.range_max {
                            x as f32
                        } else {
                            0.0
                        };
                        let _ = ranges.push(v);
                    }
                    let msg = m::RangeScan {
                        angle_min: r.angle_min as f32,
                        angle_step: r.angle_increment as f32,
                        range_max: io.range_max as f32,
                        ranges,
                    };
                    link::send(
                        &io.loco_tx,
                        &mut io.loco_sealer,
                        now,
                        io.member,
                        &msg.into(),
                        to,
                    );
                }
            }
            if let (Some(arm), Some(sensors)) = (&mut io.arm, o.arm.as_ref())
                && self.step.is_multiple_of(self.arm_every)
                && let Some(to) = arm.arm_fw.or_else(|| arm.learned.latest().map(|s| s.value))
            {
                let msg = m::ArmSensors {
                    positions: sensors.actuator_pos.map(|v| v as f32),
                    deflections: sensors.spring_deflection.map(|v| v as f32),
                };
                link::send(
                    &arm.tx,
                    &mut arm.sealer,
                    now,
                    arm_fw_id(io.member),
                    &msg.into(),
                    to,
                );
            }
        }
        if self.waiting && self.step.is_multiple_of(self.tel_every) {
            // Plant time 0 while the team gathers: the collector sees the plant is up.
            self.send_telemetry();
        }
        Control::Continue
    }

    /// The summary's latest figures and, with a telemetry address, the world's ground truth
    /// now: one message for the object, one per robot (any team fits, telemetry.rs).
    fn send_telemetry(&mut self) {
        let out = self.world.output();
        let nf = {
            let mut s = self.summary.lock().unwrap_or_else(|e| e.into_inner());
            s.plant_time_s = out.time;
            s.object_pose = out.truth.object.pose;
            s.failures.len()
        };
        if let Some((tx, sealer, to)) = &mut self.telemetry {
            let now = self.clock.now_ns();
            let object = ObjectTelemetry::from_output(out, nf as u32, self.object.as_ref());
            let mut send = |channel: u16, v: &[f64]| {
                if let Ok(values) = BoundedList::from_slice(v) {
                    let msg = m::Telemetry {
                        channel,
                        stamp_ns: now,
                        values,
                    };
                    link::send(tx, sealer, now, BROADCAST, &msg.into(), *to);
                }
            };
            send(telemetry::OBJECT_CHANNEL, &object.to_values());
            for i in 0..out.truth.platforms.len() {
                let r = RobotTruthTelemetry::from_output(out, i);
                send(telemetry::ROBOT_CHANNEL_BASE + i as u16, &r.to_values());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_wake_up_sends_every_telemetry_instant_it_stepped_over_up_to_the_burst_limit() {
        // On time: one step, an instant every 20th step.
        assert_eq!(telemetry_skipped(19, 1, 20, 3), 0);
        // exp1 (3 datagrams an instant) after a 200-step stall: all 10 instants.
        assert_eq!(telemetry_skipped(0, 200, 20, 3), 0);
        // 64 robots (65 an instant): 3 fit in 256 datagrams, the 7 oldest are left out.
        assert_eq!(telemetry_skipped(0, 200, 20, 65), 7);
        // 254 robots: still the newest instant.
        assert_eq!(telemetry_skipped(0, 200, 20, 255), 9);
        assert_eq!(telemetry_skipped(5, 200, 1, 1000), 199);
    }
}
