//! `palanquin sim`: the whole team in one process, lock-step, seeded and deterministic.
//!
//! The same runtimes that the daemons run ([`RobotRuntime`] per robot, [`ArmRuntime`] per active
//! arm) are stepped against the plant's [`World`] at its physics rate. The team bus carries real
//! datagrams: every message is sealed by proto's [`Sealer`] with the robot's own clock, crosses
//! the seeded [`Bus`] model, and is verified by the receiver's [`Verifier`] (which takes the MAC
//! of bytes sealed in this run as good without recomputing it, [`SealedMemo`]). Each robot has its own
//! clock (offset and drift from the scenario), so plans are converted between clocks exactly as
//! on real machines.
//!
//! Schedules (from `[sim]`): physics every step; arm-fw at `arm_rate_hz`; robotd control at
//! `control_rate_hz`; bus at `bus_rate_hz`; recording at `record_rate_hz`. A run ends when the
//! team has stopped and every platform is at rest, at the first physical failure (plus half a
//! second, so the record shows it), or at `duration_s`.
//!
//! Recording (`palanquin sim --record`, [`run_recorded`]): every bus datagram each robot sent
//! and was delivered, every control tick's record ([`TickRecord`]: what the runtime read and
//! decided), ground truth, a Foxglove scene, the events, and the scenario's own text and seed,
//! so that `palanquin replay` can feed each robot's inputs through a fresh runtime
//! ([`replay_robots`]) and a what-if ([`crate::whatif`]) can run the scenario again over the
//! recorded network ([`run_with`] with a [`Schedule`]). Recording only reads the run: the same
//! seed gives the same run record with and without it.

use crate::bus::{Bus, LinkModel};
use crate::metrics::{ControlSample, Outcome, Recorder, TruthRobot};
use crate::scenario::{FaultProcess, Scenario};
use crate::schedule::Schedule;
use crate::team;
use palanquin_arm_fw::wire::{setpoint_from_wire, state_to_wire};
use palanquin_arm_fw::{
    ArmControlConfig, ArmController, ArmGeometry, ArmInputs, ArmMode, ArmReport, ArmRuntime,
    ArmRuntimeConfig, ArmSensors, ArmSetpoint, Received, StepDt,
};
use palanquin_formation::pose::Pose2;
use palanquin_plant::WorldConfig;
use palanquin_plant::config::EffectorConfig;
use palanquin_plant::config::{ObjectConfig, ObstacleConfig};
use palanquin_plant::platform::{DriveCommand, DriveSchedule};
use palanquin_plant::world::{GroundTruth, RobotInput, StepOutput, World};
use palanquin_proto::Accepted;
use palanquin_proto::receive::{Verifier, VerifierConfig};
use palanquin_proto::{SealedMemo, Sealer, TeamKey};
use palanquin_record::foxglove::{self, LogLevel};
use palanquin_record::{
    Datagram, Direction, Link, Member, ObjectTruth, RecordError, Recorder as McapRecorder,
    RobotTruth, RunInfo, Truth,
};
use palanquin_report::record::{Event, LinkStats, ObjectSample, RunRecord};
use palanquin_robot::RobotCore;
use palanquin_robot::detect::Scan;
use palanquin_robot::record::{Operator, RxRef, TickRecord};
use palanquin_robot::runtime::{
    self, AT_REST_SPEED, Inputs, Odometry, RobotClock, RobotRuntime, RuntimeConfig, Stamped,
};
use std::collections::BTreeMap;
use std::io::{Seek, Write};
use thiserror::Error;

const TEAM: u16 = 1;

/// Rate of a recording's `/scene` and `/tf`, Hz (enough to watch; truth has its own rate).
pub const SCENE_RATE_HZ: f64 = 10.0;

/// Why a simulation could not run.
#[derive(Debug, Error)]
pub enum SimError {
    /// The plant rejected the world.
    #[error("world: {0}")]
    World(String),
    /// A robot could not be configured.
    #[error("robot {0}: {1}")]
    Robot(String, String),
    /// The scenario does not make a team.
    #[error(transparent)]
    Team(#[from] team::BuildError),
    /// The recording could not be written.
    #[error(transparent)]
    Record(#[from] RecordError),
}

/// One robot: its runtime (as in robotd) with the sim's sources and sinks.
struct Robot {
    id: u16,
    name: String,
    runtime: RobotRuntime,
    sealer: Sealer,
    /// The runtime takes every accepted message itself (no latest-value store needed).
    verifier: Verifier,
    /// Accepted bus messages since the robot's last tick, in arrival order.
    inbox: Vec<Accepted>,
    /// For each of `inbox`, its datagram's index among the robot's bus receptions (a tick
    /// record's [`RxRef`]).
    inbox_rx: Vec<u64>,
    /// Bus datagrams delivered to the robot so far, accepted or rejected.
    rx_count: u64,
    /// Operator calls on the core since its last tick (a tick record's).
    operator: Vec<Operator>,
    clock: RobotClock,
    /// The arm-fw's runtime (as in the daemon), the set point robotd last sent it and when
    /// (the sim's time, ns).
    arm: Option<(ArmRuntime, ArmSetpoint, u64)>,
    /// Simulated times (ns) from which robotd and the arm-fw are dead (`[[faults]]`).
    robotd_dies_ns: Option<u64>,
    arm_fw_dies_ns: Option<u64>,
    /// The arm-fw's newest report and when (this robot's clock) it was made.
    arm_report: Option<(ArmReport, u64)>,
    /// The newest range scan in the core's units, and its sample (the plant's scan time, ns).
    scan: Option<(u64, Scan)>,
    range_max: f64,
    /// The rest height of the effector's vertical axis, if it has one: the robot commands
    /// and reads the axis relative to it (m).
    axis_rest: Option<f64>,
}

impl Robot {
    fn core(&self) -> &RobotCore {
        self.runtime.core()
    }
}

/// Runs `scn` with `seed`; `progress` is called with the fraction of `duration_s` done.
pub fn run(
    scn: &Scenario,
    seed: u64,
    progress: &mut dyn FnMut(f64),
) -> Result<RunRecord, SimError> {
    run_with::<std::io::Cursor<Vec<u8>>>(scn, seed, None, None, progress)
}

/// The scenario as its file says it, for a recording's `"scenario"` metadata.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Source {
    /// The file's TOML text, verbatim.
    pub text: String,
    /// Its path (a what-if resolves the world file against it).
    pub path: std::path::PathBuf,
}

/// Runs `scn` with `seed` as [`run`] does and records it into a new file at `file`: the
/// identity (the scenario's title, as `palanquin run` records it; the seed; the team), the
/// metadata records `"scenario"` (`text`, `path`, `seed`) and `"daemon/<name>"` (`kind` =
/// `sim`, `index` = its world index), and every channel of [`run_with`]. With `schedule`, the bus gives each link's datagrams those fates first.
pub fn run_recorded(
    scn: &Scenario,
    source: &Source,
    seed: u64,
    file: &std::path::Path,
    schedule: Option<Schedule>,
    progress: &mut dyn FnMut(f64),
) -> Result<RunRecord, SimError> {
    let team = team::build(scn, seed)?;
    let run = RunInfo {
        scenario: scn.title.clone(),
        seed,
        team: team
            .members
            .iter()
            .map(|m| Member {
                name: m.name.clone(),
                id: m.config.id,
            })
            .collect(),
    };
    let mut rec = McapRecorder::create(file, &run)?;
    let entries = |kv: &[(&str, String)]| {
        kv.iter()
            .map(|(k, v)| (k.to_string(), v.clone()))
            .collect::<BTreeMap<String, String>>()
    };
    rec.record_metadata(
        "scenario",
        entries(&[
            ("text", source.text.clone()),
            ("path", source.path.display().to_string()),
            ("seed", seed.to_string()),
        ]),
    )?;
    for (i, m) in run.team.iter().enumerate() {
        rec.record_metadata(
            &format!("daemon/{}", m.name),
            entries(&[("kind", "sim".into()), ("index", i.to_string())]),
        )?;
    }
    let out = run_with(scn, seed, schedule, Some(&mut rec), progress)?;
    rec.finish()?;
    Ok(out)
}

/// Runs `scn` with `seed`, optionally over a recorded network (`schedule`: each link's first
/// datagrams meet those fates, [`Bus::with_schedule`]) and optionally recording into `record`:
/// per robot `/daemon/<name>/rx` (every bus datagram delivered to it, accepted or rejected, at
/// its arrival time, with the robot's local time of arrival), `/daemon/<name>/tx` (every
/// datagram sent, one record per receiver, with the sender's local send time) and
/// `/daemon/<name>/tick` (every control tick of a live robotd, [`TickRecord`]); `/truth` at
/// `record_rate_hz`, `/scene` and `/tf` at [`SCENE_RATE_HZ`], `/events` for the run's events.
/// Reference time is the simulation's. Recording reads the run's state and never changes it:
/// the same seed gives the same run record with and without it.
pub fn run_with<W: Write + Seek>(
    scn: &Scenario,
    seed: u64,
    schedule: Option<Schedule>,
    mut record: Option<&mut McapRecorder<W>>,
    progress: &mut dyn FnMut(f64),
) -> Result<RunRecord, SimError> {
    let wall = std::time::Instant::now();
    let team = team::build(scn, seed)?;
    let wcfg = team.world.clone();
    let mut world = World::new(wcfg.clone()).map_err(|e| SimError::World(e.to_string()))?;
    let names: Vec<String> = team.members.iter().map(|m| m.name.clone()).collect();
    let key = team_key(seed);
    let mut robots = build_robots(scn, &team, &key)?;
    let s_to_ns = |s: f64| (s * 1e9).round() as u64;

    let dt = 1.0 / wcfg.physics_rate_hz;
    let dt_ns = s_to_ns(dt);
    let every = |rate: f64| ((1.0 / rate) / dt).round().max(1.0) as u64;
    let (arm_every, ctl_every, rec_every) = (
        every(scn.sim.arm_rate_hz),
        every(scn.sim.control_rate_hz),
        every(scn.sim.record_rate_hz),
    );
    let mut bus = Bus::new(
        LinkModel {
            latency_ns: s_to_ns(scn.bus.latency_ms * 1e-3),
            jitter_ns: s_to_ns(scn.bus.jitter_ms * 1e-3),
            loss: scn.bus.loss,
        },
        seed ^ 0xB05,
    );
    if let Some(net) = &scn.network {
        // The run's seed varies netsim's streams too.
        let mut net = net.clone();
        net.seed ^= seed.wrapping_mul(0x9E37_79B9_7F4A_7C15);
        bus = bus
            .with_network(&net, names.clone())
            .map_err(|e| SimError::World(format!("network.{}: {}", e.path, e.message)))?;
    }
    // Every datagram is sealed and delivered here: receivers skip recomputing the MAC of
    // bytes sealed in this run (proto's memo; a corrupted copy is verified in full). 256
    // datagrams are several seconds of the team's traffic, longer than any modelled delay.
    if let Some(s) = schedule {
        bus = bus.with_schedule(s);
    }
    let mut memo = SealedMemo::new(&key, 256);
    let scene_every = every(SCENE_RATE_HZ);
    let shapes = Shapes::of(&wcfg);
    // The reference's path so far (the frame member's, while it tracks), for the scene.
    let mut path: Vec<[f64; 2]> = Vec::new();
    let mut inputs = vec![RobotInput::default(); robots.len()];
    let steps = (scn.sim.duration_s / dt).ceil() as u64;
    let mut events = Vec::new();
    let mut failure: Option<(f64, String)> = None;
    let mut end_at: Option<u64> = None;
    let mut recorder = Recorder::new(&team);
    let mut accepted = vec![vec![0u64; robots.len()]; robots.len()];
    let mut rejected = vec![vec![0u64; robots.len()]; robots.len()];
    let mut k = 0u64;
    // The scenario's operator abort of a whole task, at the initial leader, in a phase.
    let abort = scn.task.whole.as_ref().and_then(|w| w.abort.clone());
    let mut aborted = false;
    while k < steps {
        let t_ns = k * dt_ns;
        let t = k as f64 * dt;
        if let Some(a) = abort.as_ref().filter(|_| !aborted) {
            let r = &mut robots[team.leader];
            let local = r.clock.local(t_ns);
            let core = r.runtime.core_mut();
            let due = core.phase() == Some(a.phase)
                && core
                    .phase_entered_at()
                    .is_some_and(|at| local.saturating_sub(at) >= s_to_ns(a.after_s));
            if due {
                aborted = true;
                core.abort(local);
                r.operator.push(Operator::Abort { at_ns: local });
            }
        }
        // Team bus deliveries.
        for (at, from, to, bytes) in bus.deliver(t_ns) {
            let sender = robots[from].id;
            let r = &mut robots[to];
            let local = r.clock.local(at);
            if let Some(rec) = record.as_deref_mut() {
                let d = Datagram {
                    clock_ns: local,
                    link: Link::Bus,
                    peer: sender,
                    bytes: &bytes,
                };
                rec.record_datagram(&r.name, Direction::Rx, at, &d)?;
            }
            let n = r.rx_count;
            r.rx_count += 1;
            match r.verifier.verify_with(local, &bytes, &memo) {
                Ok(a) => {
                    accepted[from][to] += 1;
                    r.inbox.push(a);
                    r.inbox_rx.push(n);
                }
                Err(_) => rejected[from][to] += 1,
            }
        }
        // arm-fw loops.
        if k.is_multiple_of(arm_every) {
            // Sensors are sampled (noise drawn) only when a loop reads them.
            let out = world.read_sensors();
            for (i, r) in robots.iter_mut().enumerate() {
                if r.arm_fw_dies_ns.is_some_and(|d| t_ns >= d) {
                    // Dead: no command, no report (the plant's drives hold, robotd sees silence).
                    continue;
                }
                if let (Some((fw, sp, sp_at)), Some(sensors)) =
                    (r.arm.as_mut(), out.robots[i].arm.as_ref())
                {
                    let s = ArmSensors {
                        actuator_pos: sensors.actuator_pos,
                        spring_deflection: sensors.spring_deflection,
                    };
                    // The sensors are this tick's own (age 0) and the set point is robotd's
                    // newest (fresh while robotd lives): the firmware runtime then steps its
                    // controller with exactly the sim's schedule.
                    let out = fw.tick(&ArmInputs {
                        now_ns: t_ns,
                        dt: StepDt::Given(arm_every as f64 * dt),
                        sensors: Some(Received::new(s, t_ns)),
                        setpoint: Some(Received::new(*sp, *sp_at)),
                    });
                    inputs[i].arm = out.command;
                    if let Some(rep) = out.report {
                        r.arm_report = Some((rep, r.clock.local(t_ns)));
                    }
                }
            }
        }
        // robotd control loops, with their bus transmissions (the runtime's schedule).
        if k.is_multiple_of(ctl_every) {
            let out = world.read_sensors();
            for (i, r) in robots.iter_mut().enumerate() {
                if r.robotd_dies_ns.is_some_and(|d| t_ns >= d) {
                    // Dead: it hears and says nothing; the motor and arm controllers' own
                    // timeouts take over.
                    r.inbox.clear();
                    r.inbox_rx.clear();
                    r.operator.clear();
                    continue;
                }
                let o = &out.robots[i];
                let local = r.clock.local(t_ns);
                let odometry = Stamped {
                    value: Odometry {
                        pose: Pose2::new(
                            o.odometry.pose[0],
                            o.odometry.pose[1],
                            o.odometry.pose[2],
                        ),
                        twist: o.odometry.velocity,
                    },
                    received_ns: local,
                    seq: k,
                };
                // Converted once per scan, and only for a robot that searches scans.
                let mut scan_is_new = false;
                if let Some(s) = o.range.as_ref()
                    && r.runtime.config().detects_obstacles
                {
                    let seq = s_to_ns(s.time);
                    if r.scan.as_ref().is_none_or(|(last, _)| *last != seq) {
                        scan_is_new = true;
                        r.scan = Some((
                            seq,
                            Scan {
                                angle_min: s.angle_min,
                                angle_step: s.angle_increment,
                                range_max: r.range_max,
                                ranges: s
                                    .ranges
                                    .iter()
                                    .map(|&x| if x.is_finite() { x } else { 0.0 })
                                    .collect(),
                            },
                        ));
                    }
                }
                let scan = r.scan.as_ref().map(|(seq, s)| Stamped {
                    value: s,
                    received_ns: local,
                    seq: *seq,
                });
                let arm = r.arm_report.as_ref().map(|(rep, at)| Stamped {
                    value: state_to_wire(rep),
                    received_ns: *at,
                    seq: *at,
                });
                let tick_inputs = Inputs {
                    odometry: Some(odometry),
                    scan,
                    arm,
                    lift: r
                        .axis_rest
                        .zip(o.vertical.as_ref())
                        .map(|(rest, v)| Stamped {
                            value: lift_to_wire(v.height - rest, v.load),
                            received_ns: local,
                            seq: k,
                        }),
                };
                let tick = r.runtime.tick(local, &tick_inputs, r.inbox.drain(..));
                let operator = std::mem::take(&mut r.operator);
                if let Some(rec) = record.as_deref_mut() {
                    let rx: Vec<RxRef> = r
                        .inbox_rx
                        .drain(..)
                        .map(|n| RxRef {
                            link: Link::Bus as u8,
                            n,
                        })
                        .collect();
                    let tr = TickRecord::capture(
                        local,
                        rx,
                        &tick_inputs,
                        operator,
                        &tick,
                        &r.runtime,
                        scan_is_new,
                    );
                    rec.record_tick(&r.name, t_ns, &tr)?;
                } else {
                    r.inbox_rx.clear();
                }
                if let (Some((_, sp, sp_at)), Some(new)) = (r.arm.as_mut(), tick.arm_setpoint) {
                    *sp = setpoint_from_wire(&new);
                    *sp_at = t_ns;
                }
                if let (Some(rest), Some(h)) = (r.axis_rest, tick.lift) {
                    inputs[i].lift = Some(rest + h);
                }
                if let Some(d) = tick.drive {
                    inputs[i].drive = Some(DriveCommand {
                        velocity: [d.vx, d.vy, d.omega],
                        issued_at: t,
                        timeout: tick.drive_watchdog_ns.map(|ns| ns as f64 * 1e-9),
                        schedule: drive_schedule(&tick.drive_ahead),
                    });
                }
                if let Some(bus_out) = tick.bus {
                    r.sealer.set_epoch(bus_out.epoch);
                    for send in &bus_out.sends {
                        let mut buf = [0u8; palanquin_proto::MAX_DATAGRAM];
                        let Ok(n) =
                            memo.seal(&mut r.sealer, local, send.dest, &send.message, &mut buf)
                        else {
                            continue;
                        };
                        // Member ids are world indices + 1.
                        for &to in &send.to {
                            if let Some(rec) = record.as_deref_mut() {
                                let d = Datagram {
                                    clock_ns: local,
                                    link: Link::Bus,
                                    peer: to,
                                    bytes: &buf[..n],
                                };
                                rec.record_datagram(&r.name, Direction::Tx, t_ns, &d)?;
                            }
                            bus.send(t_ns, i, usize::from(to) - 1, &buf[..n]);
                        }
                    }
                }
            }
        }
        // Physics.
        if let Err(e) = world.step_physics(dt, &inputs) {
            failure.get_or_insert((t, format!("physics: {e}")));
            break;
        }
        for r in &mut inputs {
            r.drive = None;
            r.arm = None;
            r.lift = None;
        }
        // The record reads truth and odometry; otherwise the events suffice.
        let out = if k.is_multiple_of(rec_every) {
            world.read_truth();
            world.read_sensors()
        } else {
            world.output()
        };
        for e in &out.events {
            events.push(Event {
                t: e.time,
                robot: 0,
                kind: "failure".into(),
                detail: e.failure.to_string(),
            });
            if failure.is_none() {
                failure = Some((e.time, e.failure.to_string()));
                end_at.get_or_insert(k + (0.5 / dt) as u64);
            }
        }
        // Metrics every step would be costly; sample at the record rate.
        if k.is_multiple_of(rec_every) {
            sample(&mut recorder, &robots, out, t, &wcfg);
            if let Some(rec) = record.as_deref_mut() {
                rec.record_truth(t_ns, &truth_of(&robots, out, wcfg.object.is_some()))?;
            }
            progress(t / scn.sim.duration_s);
        }
        if let Some(rec) = record.as_deref_mut()
            && k.is_multiple_of(scene_every)
        {
            let f = &robots[team.frame];
            if f.core().follower().mode() == palanquin_follower::Mode::Tracking {
                let q = f.runtime.actions().q_ref;
                path.push([q[0], q[1]]);
            }
            // Noise-free and cached: reading the truth changes nothing of the run.
            let truth = &world.read_truth().truth;
            shapes.record(rec, t_ns, truth, &path)?;
        }
        // The end: everyone stopped and at rest.
        if end_at.is_none()
            && k.is_multiple_of(ctl_every)
            && robots.iter().all(|r| {
                // A whole task ends when its phases do; a carry when the team has stopped.
                let over = match r.core().phase() {
                    _ if team.whole.is_none() => r.core().stopped().is_some(),
                    p => p == Some(palanquin_robot::core::Phase::Done),
                };
                over || r.robotd_dies_ns.is_some_and(|d| t_ns >= d)
            })
        {
            let at_rest = world
                .read_truth()
                .truth
                .platforms
                .iter()
                .all(|p| p.twist.iter().all(|v| v.abs() < AT_REST_SPEED));
            if at_rest {
                end_at = Some(k + (0.5 / dt) as u64);
            }
        }
        if end_at.is_some_and(|e| k >= e) {
            break;
        }
        k += 1;
    }
    let duration = k as f64 * dt;

    // The kills, as `run` reports a daemon that died of a signal.
    for f in scn.faults.iter().filter(|f| f.at_s <= duration) {
        let process = match f.process {
            FaultProcess::Robotd => "robotd",
            FaultProcess::ArmFw => "arm-fw",
        };
        events.push(Event {
            t: f.at_s,
            robot: names
                .iter()
                .position(|n| *n == f.robot)
                .map_or(0, |i| i as u16 + 1),
            kind: "process".into(),
            detail: format!("{process}-{} ended by signal 9", f.robot),
        });
    }
    // Events from the cores.
    let mut handovers = Vec::new();
    let mut stop_reason = None;
    for r in &robots {
        for (lt, n) in r.core().notes() {
            let ts = r.clock.reference_s(*lt);
            if n.is_handover() {
                handovers.push(ts);
            }
            if let Some((reason, _)) = n.stop() {
                stop_reason.get_or_insert_with(|| format!("{reason:?}"));
            }
            events.push(Event {
                t: ts,
                robot: r.id,
                kind: n.kind().into(),
                detail: palanquin_robot::notes::event_detail(n.kind(), &r.name, &n.detail()),
            });
        }
    }
    let links = (0..robots.len())
        .flat_map(|i| {
            (0..robots.len())
                .filter(move |&j| j != i)
                .map(move |j| (i, j))
        })
        .map(|(i, j)| {
            let (sent, lost) = bus.counts.get(&(i, j)).copied().unwrap_or((0, 0));
            LinkStats {
                from: (i + 1) as u16,
                to: (j + 1) as u16,
                sent,
                lost,
                accepted: accepted[i][j],
                rejected: rejected[i][j],
            }
        })
        .collect();
    let outcome = Outcome {
        duration_s: duration,
        failure,
        events,
        handovers,
        stops: robots
            .iter()
            .map(|r| {
                r.core()
                    .stopped()
                    .map(|(reason, m)| (format!("{reason:?}"), m))
            })
            .collect(),
        stop_reason,
        oldest_plan_s: robots
            .iter()
            .map(|r| r.core().max_plan_age_ns() as f64 * 1e-9)
            .collect(),
        links,
        wall_s: wall.elapsed().as_secs_f64(),
        object_resting: (!wcfg.supports.is_empty() && wcfg.object.is_some())
            .then(|| world.read_truth().truth.object.resting),
    };
    if let Some(rec) = record {
        for e in &outcome.events {
            rec.record_event(&event_log(e, &names))?;
        }
    }
    Ok(recorder.finish(scn, seed, outcome))
}

/// The team's robots as the sim runs them, fresh (nothing ticked): each one's runtime with
/// its core, verifier, sealer, clock and arm-fw, in world order. The one place a sim robot is
/// made, for [`run_with`] and [`replay_robots`].
fn build_robots(scn: &Scenario, team: &team::Team, key: &TeamKey) -> Result<Vec<Robot>, SimError> {
    let roster: Vec<u16> = (1..=team.world.robots.len() as u16).collect();
    let mut robots = Vec::new();
    for (i, (rc, mb)) in team.world.robots.iter().zip(&team.members).enumerate() {
        let id = mb.config.id;
        let mut core = RobotCore::new(mb.config.clone(), team.mission.clone())
            .ok_or_else(|| SimError::Robot(rc.name.clone(), "not a member".into()))?;
        if let Some(w) = team.whole {
            core = core.with_whole_task(w);
        }
        if let Some(p) = &team.approach {
            core = core.with_approach(p);
        }
        let vcfg = VerifierConfig::new(TEAM, id, &roster);
        let verifier = Verifier::new(key.clone(), &vcfg)
            .map_err(|e| SimError::Robot(rc.name.clone(), e.to_string()))?;
        let task = &team.mission.members[i];
        let arm = match &rc.effector {
            EffectorConfig::ActiveArm(a) => {
                let g: ArmGeometry = a.geometry;
                let c = ArmController::try_new(g, ArmControlConfig::default())
                    .map_err(|e| SimError::Robot(rc.name.clone(), e.to_string()))?;
                let fw = ArmRuntime::new(
                    c,
                    ArmRuntimeConfig {
                        period_s: 1.0 / scn.sim.arm_rate_hz,
                        ..ArmRuntimeConfig::default()
                    },
                );
                Some((fw, setpoint_from_wire(&task.arm_setpoint), 0))
            }
            _ => None,
        };
        let dies = |process: FaultProcess| {
            scn.faults
                .iter()
                .filter(|f| f.robot == rc.name && f.process == process)
                .map(|f| (f.at_s * 1e9).round() as u64)
                .min()
        };
        let arm_fw_dies_ns = dies(FaultProcess::ArmFw);
        if arm_fw_dies_ns.is_some() && arm.is_none() {
            return Err(SimError::Robot(
                rc.name.clone(),
                "faults: an arm-fw is killed but this robot has no active arm".into(),
            ));
        }
        let rcfg = RuntimeConfig {
            control_rate_hz: scn.sim.control_rate_hz,
            bus_rate_hz: scn.sim.bus_rate_hz,
            odometry_timeout_ns: runtime::DEFAULT_ODOMETRY_TIMEOUT_NS,
            arm_state_timeout_ns: arm
                .is_some()
                .then_some(runtime::DEFAULT_ARM_STATE_TIMEOUT_NS),
            detects_obstacles: mb.detects,
            // The run ends by the world's rule below, not by a robot's exit.
            exit_after_stop_s: -1.0,
            peers: roster.iter().copied().filter(|&p| p != id).collect(),
        };
        robots.push(Robot {
            id,
            name: rc.name.clone(),
            runtime: RobotRuntime::new(core, rcfg),
            sealer: Sealer::new(key.clone(), TEAM, id, 1),
            verifier,
            inbox: Vec::new(),
            inbox_rx: Vec::new(),
            rx_count: 0,
            operator: Vec::new(),
            clock: RobotClock {
                offset_ns: mb.clock_offset_ns,
                rate: 1.0 + mb.clock_drift,
            },
            arm,
            robotd_dies_ns: dies(FaultProcess::Robotd),
            arm_fw_dies_ns,
            arm_report: None,
            scan: None,
            range_max: rc.range_sensor.as_ref().map_or(0.0, |r| r.max_range),
            axis_rest: rc.effector.vertical_axis().map(|l| l.rest_height),
        });
    }
    Ok(robots)
}

/// A simulated robot as replay needs it: what [`run_with`] runs for robot `name`, fresh.
pub struct ReplayRobot {
    /// The robot's name (its daemon's name in a recording).
    pub name: String,
    /// Its member id.
    pub id: u16,
    /// Its runtime, nothing ticked.
    pub runtime: RobotRuntime,
    /// Its verifier of bus datagrams (the sim's team key, [`team_key`]).
    pub verifier: Verifier,
    /// Its sealer of bus datagrams.
    pub sealer: Sealer,
    /// Its clock against the sim's reference time.
    pub clock: RobotClock,
}

/// The robots `sim::run` would run for `scn` at `seed`, built by the same code, in world order,
/// fresh: what a replay of a sim recording feeds the recorded inputs through.
pub fn replay_robots(scn: &Scenario, seed: u64) -> Result<Vec<ReplayRobot>, SimError> {
    let team = team::build(scn, seed)?;
    let robots = build_robots(scn, &team, &team_key(seed))?;
    Ok(robots
        .into_iter()
        .map(|r| ReplayRobot {
            name: r.name,
            id: r.id,
            runtime: r.runtime,
            verifier: r.verifier,
            sealer: r.sealer,
            clock: r.clock,
        })
        .collect())
}

/// The team key of a simulated run at `seed` (derived from the seed; a simulation has no
/// secrets).
pub fn team_key(seed: u64) -> TeamKey {
    TeamKey::from_bytes(blake3_key(seed))
}

/// The ground truth as a recording's `/truth` holds it.
fn truth_of(robots: &[Robot], out: &StepOutput, object: bool) -> Truth {
    Truth {
        robots: robots
            .iter()
            .zip(&out.truth.platforms)
            .map(|(r, p)| RobotTruth {
                id: r.id,
                pose: p.pose,
            })
            .collect(),
        object: object.then(|| ObjectTruth {
            pose: out.truth.object.pose,
            normals: out.truth.contacts.iter().map(|c| c.normal).collect(),
        }),
    }
}

/// What a recording's scene draws of the world that does not move: the robots' names and
/// outlines, the object's outline, the obstacles.
struct Shapes {
    robots: Vec<(String, f64)>,
    /// Half extents of the object's outline, m (none for a wall).
    object: Option<[f64; 2]>,
    obstacles: Vec<foxglove::Obstacle>,
}

impl Shapes {
    fn of(w: &WorldConfig) -> Shapes {
        Shapes {
            robots: w
                .robots
                .iter()
                .map(|r| (r.name.clone(), r.platform.footprint_radius))
                .collect(),
            object: w.object.as_ref().and_then(|o| match o {
                ObjectConfig::Box(b) => Some([b.size[0] / 2.0, b.size[1] / 2.0]),
                ObjectConfig::Board(b) => Some([b.length / 2.0, b.width / 2.0]),
                ObjectConfig::Table(t) => Some([t.radius, t.radius]),
                ObjectConfig::Wall(_) => None,
            }),
            obstacles: w
                .obstacles
                .iter()
                .map(|o| match *o {
                    ObstacleConfig::Circle { centre, radius } => {
                        foxglove::Obstacle::Circle(centre, radius)
                    }
                    ObstacleConfig::Rect {
                        centre,
                        size,
                        angle,
                    } => foxglove::Obstacle::Box(foxglove::Rect {
                        pose: [centre[0], centre[1], angle],
                        half_extents: [size[0] / 2.0, size[1] / 2.0],
                    }),
                })
                .collect(),
        }
    }

    /// Records the scene and the robots' frames at `t_ns`.
    fn record<W: Write + Seek>(
        &self,
        rec: &mut McapRecorder<W>,
        t_ns: u64,
        truth: &GroundTruth,
        path: &[[f64; 2]],
    ) -> Result<(), RecordError> {
        let robots: Vec<foxglove::RobotShape> = self
            .robots
            .iter()
            .zip(&truth.platforms)
            .map(|((name, radius), p)| foxglove::RobotShape {
                name: name.clone(),
                pose: p.pose,
                footprint: foxglove::Footprint::Round(*radius),
            })
            .collect();
        let object = self.object.map(|half_extents| foxglove::Rect {
            pose: truth.object.pose,
            half_extents,
        });
        let scene = foxglove::Scene {
            robots: &robots,
            object: object.filter(|_| !truth.object.gone),
            obstacles: &self.obstacles,
            path,
        };
        rec.record_scene(t_ns, &foxglove::scene_update(t_ns, &scene))?;
        rec.record_tf(t_ns, &foxglove::frame_transforms(t_ns, &robots))
    }
}

/// A run's event as a recording's `/events` log line (`names[i]` is member `i + 1`'s name).
fn event_log(e: &Event, names: &[String]) -> foxglove::Log {
    let level = match e.kind.as_str() {
        "failure" | "abort" | "process" => LogLevel::Error,
        "stop" | "plan_failed" => LogLevel::Warning,
        _ => LogLevel::Info,
    };
    let who = usize::from(e.robot)
        .checked_sub(1)
        .and_then(|i| names.get(i))
        .map_or("team", String::as_str);
    let t_ns = (e.t.max(0.0) * 1e9).round() as u64;
    foxglove::Log::new(t_ns, level, who, &format!("{}: {}", e.kind, e.detail))
}

/// Samples truth and controller state into the recorder.
fn sample(rec: &mut Recorder, robots: &[Robot], out: &StepOutput, t: f64, wcfg: &WorldConfig) {
    let truth: Vec<TruthRobot> = out
        .truth
        .platforms
        .iter()
        .zip(&out.truth.effectors)
        .map(|(p, e)| TruthRobot {
            pose: p.pose,
            palm_world: [e.palm_world[0], e.palm_world[1]],
            palm_pose: e.palm_pose,
            wrench: e.wrench,
        })
        .collect();
    let control: Vec<ControlSample> = robots
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let raw = out.robots[i].odometry.pose;
            let odo = Pose2::new(raw[0], raw[1], raw[2]);
            let est = r.core().pose_estimate(&odo).unwrap_or(odo);
            let a = r.runtime.actions();
            ControlSample {
                estimate: [est.x, est.y, est.theta],
                q_ref: a.q_ref,
                // A dead robotd tracks nothing (its frozen core is no reference for its platform).
                tracking: r.core().follower().mode() == palanquin_follower::Mode::Tracking
                    && r.robotd_dies_ns.is_none_or(|d| ((t * 1e9) as u64) < d),
                cmd: [a.drive.vx, a.drive.vy, a.drive.omega],
                ideal: [a.feed_forward.vx, a.feed_forward.vy, a.feed_forward.omega],
                desired: r.arm.as_ref().map_or([0.0; 3], |(_, sp, _)| {
                    if sp.mode == ArmMode::Force {
                        sp.f_des
                    } else {
                        sp.preload
                    }
                }),
                leader: r.core().is_leader(),
                arm_est: r.core().arm_state().map_or([0.0; 3], |s| {
                    [
                        f64::from(s.pose.x_a),
                        f64::from(s.pose.y_a),
                        f64::from(s.pose.theta_a),
                    ]
                }),
                mode: r.core().follower().mode().code(),
            }
        })
        .collect();
    let object = wcfg.object.as_ref().map(|o| ObjectSample {
        t,
        pose: out.truth.object.pose,
        normal: out.truth.contacts.iter().map(|c| c.normal).collect(),
        bending_ratio: palanquin_plant::telemetry::bending_ratio(&out.truth, Some(o)),
    });
    rec.sample(t, &truth, &control, object);
}
/// A tick's drive schedule as the plant's motor controller takes it (as the plant daemon
/// converts a DriveCmd's).
fn drive_schedule(a: &runtime::DriveAhead) -> DriveSchedule {
    DriveSchedule::from_wire(
        a.t0_ns,
        a.dt_ns,
        a.twists.as_slice().iter().map(|t| [t.vx, t.vy, t.omega]),
    )
}

/// The team key of a simulated run (derived from the seed; a simulation has no secrets).
fn blake3_key(seed: u64) -> [u8; 32] {
    let mut k = [0u8; 32];
    for (i, b) in k.iter_mut().enumerate() {
        *b = (seed.rotate_left(i as u32 * 5) as u8) ^ (i as u8).wrapping_mul(37);
    }
    k
}

/// An axis reading as its LiftState datagram carries it (f32, as robotd reads it in `run`).
fn lift_to_wire(height: f64, load: f64) -> palanquin_proto::message::LiftState {
    palanquin_proto::message::LiftState {
        height: height as f32,
        load: load as f32,
    }
}
