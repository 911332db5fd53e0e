//! `plant`: the physical world of a palanquin team as a real-time daemon.
//!
//! Runs the [`World`] of a world file in real time at its physics rate on a dedicated
//! real-time loop thread (palanquin-rt: absolute CLOCK_MONOTONIC deadlines, `--rt` for
//! SCHED_FIFO). Per robot it serves the hardware ports a real robot's drivers would:
//! - locomotion: DriveCmd in; Odometry (at `odometry_rate_hz`) and RangeScan (whenever the
//!   world's range sensor has a fresh scan) out;
//! - arm (robots with the active arm): ArmCmd in; ArmSensors out at `arm_sensors_rate_hz`;
//! - ground truth as Telemetry (palanquin_plant::telemetry: the object on channel 1, robot i
//!   on channel 16 + i) to an optional address.
//!
//! Every datagram is authenticated with the team key (proto). Motor watchdogs are the world's
//! own (a platform whose last command is older than its `watchdog_timeout` brakes to a stop;
//! arm actuators hold their last set point). A late loop wake-up steps the world over the
//! missed periods too (one period at a time, at most 200 per wake-up; a longer stall loses the
//! rest and says so), so plant time keeps up with wall time.
//!
//! On SIGINT/SIGTERM or after `--duration` it stops and writes `--summary` (JSON: plant time,
//! failures, loop timing).

mod config;
use palanquin_proto::link::endpoint as link;

use anyhow::Context;
use clap::Parser;
use config::{ARM_FW_ID_BASE, PLANT_ID, PlantDaemonConfig, load_toml};
use palanquin_arm_fw::ArmCommand;
use palanquin_plant::WorldConfig;
use palanquin_plant::config::ObjectConfig;
use palanquin_plant::platform::DriveCommand;
use palanquin_plant::telemetry::{self, ObjectTelemetry, RobotTruthTelemetry};
use palanquin_plant::world::{RobotInput, World};
use palanquin_proto::message as m;
use palanquin_proto::{
    BROADCAST, BoundedList, Clock, MonotonicClock, Sealer, Verifier, VerifierConfig,
};
use palanquin_rt::{Control, LoopConfig, RtRequest, TimingReport, latest, spawn_loop};
use serde::Serialize;
use std::net::{SocketAddr, UdpSocket};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

/// At most this many physics steps per loop tick: a stall longer than that (0.2 s at 1 kHz)
/// loses the rest of its time instead of stepping the world in a burst.
const MAX_CATCH_UP: u64 = 200;

/// The daemon file's keys, for `--help`.
const PLANT_CONFIG_HELP: &str = "\
Daemon file (--config), every key:
  team = 1                      # team id in every header (default 1)
  key_file = \"team.key\"         # 64 hex digits, mode 0600; relative to this file
  odometry_rate_hz = 100        # Odometry per robot (default 100)
  arm_sensors_rate_hz = 500     # ArmSensors per active arm (default 500)
  telemetry = \"127.0.0.1:7000\"  # ground truth (object: channel 1, robot i: 16+i); omit for none
  telemetry_rate_hz = 50        # (default 50)
  wait_for_team = true          # hold physics (the object at rest where the set-up puts it)
                                # until every robot drives and every arm commands (default true)
  [[robots]]                    # one per world robot, in the world's order
  name = \"A\"                    # must match the world's robot
  locomotion = \"0.0.0.0:7101\"   # bind: DriveCmd in
  robotd = \"192.0.2.1:7201\"      # Odometry/RangeScan out (omit: reply to the last DriveCmd's source)
  arm = \"0.0.0.0:7102\"          # bind: ArmCmd in (active arm only)
  arm_fw = \"192.0.2.2:7301\"      # ArmSensors out (active arm only)
Motor watchdog: the world's platform.watchdog_timeout (a DriveCmd's timeout_ns is not used).
A physics error stops the daemon with exit code 2; physical failures (drops, crushing) are
logged and listed in --summary, and the world keeps running.";

#[derive(Parser, Debug)]
#[command(
    name = "plant",
    about = "The physical world of a palanquin team, in real time, behind UDP hardware ports",
    long_about = "Runs the world of --world in real time and serves each robot's hardware ports \
(locomotion: DriveCmd in, Odometry/RangeScan out; arm: ArmCmd in, ArmSensors out). Every \
datagram is sealed and verified with the team key. Sender ids on the hardware links: robotd of \
member n (the world's robot n-1) is n, its arm-fw 256+n, the plant 512.",
    after_long_help = PLANT_CONFIG_HELP
)]
struct Args {
    /// World file (TOML, palanquin_plant::WorldConfig): robots, object, obstacles, seed.
    #[arg(long, value_name = "FILE")]
    world: PathBuf,
    /// Daemon file (TOML): team, key_file, rates, telemetry address, per-robot ports.
    #[arg(long, value_name = "FILE")]
    config: PathBuf,
    /// Team key file; overrides the config's key_file.
    #[arg(long, value_name = "FILE")]
    key: Option<PathBuf>,
    /// Ground-truth Telemetry address; overrides the config's telemetry.
    #[arg(long, value_name = "ADDR")]
    telemetry: Option<SocketAddr>,
    /// Stop after this many seconds (default: run until SIGINT/SIGTERM).
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Ask for SCHED_FIFO at this priority and locked memory for the physics loop (refusals
    /// are reported, never fatal).
    #[arg(long, value_name = "PRIO", num_args = 0..=1, default_missing_value = "80")]
    rt: Option<u8>,
    /// Write a JSON summary (plant time, failures, loop timing) here on exit.
    #[arg(long, value_name = "FILE")]
    summary: Option<PathBuf>,
}

/// What the daemon reports at exit.
#[derive(Debug, Default, Serialize)]
struct Summary {
    /// Plant time reached, s.
    plant_time_s: f64,
    /// Physical failures (object dropped, crushed, ...), in order.
    failures: Vec<String>,
    /// Final object pose.
    object_pose: [f64; 3],
    /// Per robot: datagrams accepted / rejected on the locomotion and arm ports.
    links: Vec<LinkCounts>,
    /// Timing of the physics loop.
    timing: Option<TimingReport>,
    /// Error that stopped the physics, if any.
    error: Option<String>,
    /// Plant time lost to loop stalls longer than the catch-up limit, s.
    lost_time_s: f64,
}

#[derive(Debug, Default, Serialize)]
struct LinkCounts {
    name: String,
    drive_accepted: u64,
    drive_rejected: u64,
    arm_accepted: u64,
    arm_rejected: u64,
}

/// The sending side of one robot, owned by the loop thread.
struct RobotIo {
    member: u16,
    loco_tx: UdpSocket,
    loco_sealer: Sealer,
    robotd: Option<SocketAddr>,
    robotd_learned: palanquin_rt::LatestReader<SocketAddr>,
    drive: palanquin_rt::LatestReader<m::DriveCmd>,
    last_drive_seq: u64,
    arm: Option<ArmIo>,
    range_max: f64,
}

struct ArmIo {
    tx: UdpSocket,
    sealer: Sealer,
    arm_fw: Option<SocketAddr>,
    learned: palanquin_rt::LatestReader<SocketAddr>,
    cmd: palanquin_rt::LatestReader<m::ArmCmd>,
    last_seq: u64,
}

fn main() {
    if let Err(e) = run() {
        eprintln!("plant: error: {e:#}");
        std::process::exit(2);
    }
}

fn run() -> anyhow::Result<()> {
    let args = Args::parse();
    let world_cfg: WorldConfig = load_toml(&args.world)?;
    world_cfg
        .validate()
        .map_err(|e| anyhow::anyhow!("{}: {e}", args.world.display()))?;
    let mut cfg: PlantDaemonConfig = load_toml(&args.config)?;
    cfg.validate(&args.config, &world_cfg)?;
    if let Some(t) = args.telemetry {
        cfg.telemetry = Some(t);
    }
    link::check_duration(args.duration).map_err(anyhow::Error::msg)?;
    let key = link::team_key(&args.config, &cfg.key_file, args.key.as_deref())
        .map_err(anyhow::Error::msg)?;
    for (i, r) in world_cfg.robots.iter().enumerate() {
        if let Some(rs) = &r.range_sensor
            && rs.beams as usize > m::MAX_RANGES
        {
            anyhow::bail!(
                "{}: robots[{i}].range_sensor.beams = {}: the wire carries at most {} ranges",
                args.world.display(),
                rs.beams,
                m::MAX_RANGES
            );
        }
    }
    let world = World::new(world_cfg.clone())
        .map_err(|e| anyhow::anyhow!("{}: {e}", args.world.display()))?;

    let clock = MonotonicClock::new();
    let stop = Arc::new(AtomicBool::new(false));
    let incarnation = palanquin_proto::incarnation::incarnation_from_wall_clock();
    // Under --rt the receivers run SCHED_FIFO just below the physics loop (palanquin-rt).
    let rt = args.rt.map_or(RtRequest::default(), RtRequest::fifo);
    let io_rt = |name: &str| palanquin_rt::io_thread_setup("plant", name, &rt);
    let mut receivers = Vec::new();
    let mut counters = Vec::new();
    let mut ios = Vec::new();
    for (i, ports) in cfg.robots.iter().enumerate() {
        let member = (i + 1) as u16;
        let (rx, tx) = link::bind(&format!("{} locomotion", ports.name), ports.locomotion)?;
        let verifier = Verifier::new(
            key.clone(),
            &VerifierConfig::new(cfg.team, PLANT_ID, &[member]),
        )
        .context("locomotion verifier")?;
        let (mut drive_w, drive_r) = latest::<m::DriveCmd>();
        let (mut from_w, from_r) = latest::<SocketAddr>();
        let loco_counts = Arc::new(link::RxCounters::default());
        receivers.push(link::spawn_receiver_with(
            &format!("{}-loco", ports.name),
            rx,
            verifier,
            clock,
            stop.clone(),
            loco_counts.clone(),
            io_rt(&format!("rx-{}-loco", ports.name)),
            move |from, a| {
                if let m::Message::DriveCmd(c) = a.message {
                    drive_w.publish(c, a.received_ns);
                    from_w.publish(from, a.received_ns);
                }
            },
        )?);
        let mut arm_counts = None;
        let arm = match ports.arm {
            Some(addr) => {
                let (rx, tx) = link::bind(&format!("{} arm", ports.name), addr)?;
                let fw = ARM_FW_ID_BASE + member;
                let verifier =
                    Verifier::new(key.clone(), &VerifierConfig::new(cfg.team, PLANT_ID, &[fw]))
                        .context("arm verifier")?;
                let (mut cmd_w, cmd_r) = latest::<m::ArmCmd>();
                let (mut from_w, from_r) = latest::<SocketAddr>();
                let c = Arc::new(link::RxCounters::default());
                arm_counts = Some(c.clone());
                receivers.push(link::spawn_receiver_with(
                    &format!("{}-arm", ports.name),
                    rx,
                    verifier,
                    clock,
                    stop.clone(),
                    c,
                    io_rt(&format!("rx-{}-arm", ports.name)),
                    move |from, a| {
                        if let m::Message::ArmCmd(c) = a.message {
                            cmd_w.publish(c, a.received_ns);
                            from_w.publish(from, a.received_ns);
                        }
                    },
                )?);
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
            arm,
            range_max: world_cfg.robots[i]
                .range_sensor
                .as_ref()
                .map_or(0.0, |r| r.max_range),
        });
    }
    let telemetry = match cfg.telemetry {
        Some(addr) => {
            let bind: SocketAddr = if addr.is_ipv4() {
                "0.0.0.0:0".parse()?
            } else {
                "[::]:0".parse()?
            };
            let (_, tx) = link::bind("telemetry", bind)?;
            Some((
                tx,
                Sealer::new(key.clone(), cfg.team, PLANT_ID, incarnation),
                addr,
            ))
        }
        None => None,
    };

    let summary = Arc::new(Mutex::new(Summary::default()));
    let period_ns = (1e9 / world_cfg.physics_rate_hz).round() as u64;
    let every = |rate: f64| (world_cfg.physics_rate_hz / rate).round().max(1.0) as u64;
    let (odo_every, arm_every, tel_every) = (
        every(cfg.odometry_rate_hz),
        every(cfg.arm_sensors_rate_hz),
        every(cfg.telemetry_rate_hz),
    );
    let loop_cfg = LoopConfig::new("plant-physics", period_ns).with_rt(rt);
    let mut physics = Physics {
        world,
        ios,
        telemetry,
        clock,
        period_s: period_ns as f64 * 1e-9,
        odo_every,
        arm_every,
        tel_every,
        inputs: vec![RobotInput::default(); world_cfg.robots.len()],
        summary: summary.clone(),
        step: 0,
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
        cfg.robots
            .iter()
            .map(|r| match r.arm {
                Some(a) => format!("{} loco {} arm {a}", r.name, r.locomotion),
                None => format!("{} loco {}", r.name, r.locomotion),
            })
            .collect::<Vec<_>>()
            .join(", ")
    );

    link::wait_for_end(std::time::Duration::from_millis(50), args.duration, || {
        handle.is_finished()
    })?;
    handle.stop();
    let timing = handle
        .join()
        .ok()
        .map(|s| TimingReport::from_stats(&s.stats));
    stop.store(true, Ordering::Relaxed);
    for r in receivers {
        let _ = r.join();
    }
    let mut s = std::mem::take(&mut *summary.lock().unwrap_or_else(|e| e.into_inner()));
    s.timing = timing;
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
    eprintln!(
        "plant: stopped at t = {:.2} s; failures: {}",
        s.plant_time_s,
        if s.failures.is_empty() {
            "none".to_string()
        } else {
            s.failures.join("; ")
        }
    );
    if let Some(path) = &args.summary {
        std::fs::write(path, serde_json::to_string_pretty(&s)?)
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    }
    if let Some(e) = s.error {
        anyhow::bail!("physics: {e}");
    }
    Ok(())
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
    step: u64,
    /// The object's configuration (for the board's bending ratio).
    object: ObjectConfig,
    /// Physics has not started: waiting for every robot's first DriveCmd and every arm's
    /// first ArmCmd (`wait_for_team`).
    waiting: bool,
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
                });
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
            for k in 0..steps {
                res = self.world.step(self.period_s, &self.inputs).map(|_| ());
                if k == 0 {
                    for input in &mut self.inputs {
                        input.drive = None;
                        input.arm = None;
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
            }
        }
        for input in &mut self.inputs {
            input.drive = None;
            input.arm = None;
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
                    ARM_FW_ID_BASE + io.member,
                    &msg.into(),
                    to,
                );
            }
        }
        if self.step.is_multiple_of(self.tel_every) {
            let nf = {
                let mut s = self.summary.lock().unwrap_or_else(|e| e.into_inner());
                s.plant_time_s = out.time;
                s.object_pose = out.truth.object.pose;
                s.failures.len()
            };
            if let Some((tx, sealer, to)) = &mut self.telemetry {
                // One message for the object, one per robot: any team fits (telemetry.rs).
                let object = ObjectTelemetry::from_output(out, nf as u32, &self.object);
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
        Control::Continue
    }
}
