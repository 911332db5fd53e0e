//! The `arm-fw` daemon as a library: [`run`] drives the [`ArmRuntime`] from a real-time loop
//! thread over one bound UDP socket until a shutdown flag is set, so a test can run the daemon
//! in-process over loopback and `main` only parses flags, binds and waits for signals.
//!
//! Threads: the loop (`arm-fw`, palanquin-rt), and the daemon's IO runtime (proto's
//! [`IoRuntime`]): the IO thread [`IO_THREAD`] (a tokio current-thread runtime; in the binary the
//! signals) and the socket's receiver `rx-arm-fw` beside it, or with `--io tasks` a task on it;
//! under `--rt` SCHED_FIFO one below the loop. They share latest values only.
//!
//! The shell decides nothing: it verifies datagrams (team key, roster: the plant and its own
//! robotd), keeps the newest ArmSensors and ArmSetpoint with their receive times (latest
//! values, nothing queues), converts them to the core's types, ticks the runtime with the loop's
//! wake time as `dt` source ([`StepDt::SinceLastStep`]) and sends what the tick says: ArmCmd to
//! the plant, ArmState to robotd. The safe behaviour is the runtime's
//! ([`crate::runtime`]).
//!
//! Ids on the hardware links ([`crate::ids`]): the plant is 512, robotd is the member id `n`,
//! this daemon `256 + n`.

pub mod config;

// The crate is no_std; this module is the daemon's and has std.
use std::eprintln;
use std::prelude::rust_2024::*;

pub use config::{ArmFwConfig, load_toml};

/// The `kind` in an arm-fw part's `daemon/<name>` metadata.
pub const KIND_ARM_FW: &str = "arm-fw";

/// One tick of the arm-fw's loop as its recording holds it (`/daemon/<name>/tick`): the tick's
/// inputs exactly (the newest sensors and set point as their wire payloads), and which outputs
/// it sent (the datagrams themselves are on `/daemon/<name>/tx`).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
pub struct ArmTick {
    /// The tick's time, ns (the daemon's clock).
    pub now_ns: u64,
    /// When the loop woke, ns (the `dt` is measured from it).
    pub woke_ns: u64,
    /// The newest ArmSensors from the plant.
    pub sensors: Option<palanquin_proto::hex::WirePayload>,
    /// The newest ArmSetpoint from robotd.
    pub setpoint: Option<palanquin_proto::hex::WirePayload>,
    /// An ArmCmd went to the plant.
    pub command: bool,
    /// An ArmState went to robotd.
    pub status: bool,
}

use crate::ids::PLANT_ID;
use crate::runtime::{ArmCounters, ArmInputs, ArmRuntime, Received, StepDt};
use crate::{ArmControlConfig, ArmController, wire};
use palanquin_proto::link::endpoint as link;
use palanquin_proto::link::{IoRuntime, Receivers};
use palanquin_proto::message as m;
use palanquin_proto::{Clock, MonotonicClock, Sealer, TeamKey, Verifier, VerifierConfig};
use palanquin_rt::{
    Control, LatestReader, LoopConfig, RtRequest, TimingReport, latest, spawn_loop,
};
use serde::Serialize;
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// How often `run` looks at the shutdown flag.
const POLL: Duration = Duration::from_millis(20);
/// The name of the daemon's IO thread (its receiver and, in the binary, its signals).
pub const IO_THREAD: &str = "arm-fw-io";

/// What a run did (the daemon writes it as JSON with `--summary`).
#[derive(Clone, Debug, Default, Serialize)]
pub struct Summary {
    /// The runtime's cycle counters (steps, plant-silent, set-point-timeout, safe-hold).
    #[serde(flatten)]
    pub counters: ArmCounters,
    /// Datagrams accepted.
    pub accepted: u64,
    /// Datagrams rejected (bad MAC, replay, wrong sender, ...).
    pub rejected: u64,
    /// The rejections of its one socket (`arm-fw`) by reason, source address and sender.
    pub rejects: std::collections::BTreeMap<String, palanquin_proto::RejectReport>,
    /// Loop timing (absent if the loop thread could not be joined).
    pub timing: Option<TimingReport>,
}

/// Runs the arm firmware for `cfg` on `socket` (bound by the caller, so `cfg.bind` is not
/// used here; ArmSensors and ArmSetpoint arrive there, ArmCmd and ArmState leave from it) until
/// `shutdown` is set or the loop ends, and returns the summary. Returns within a few tens of ms
/// of `shutdown`: the loop stops after its current tick, the receiver within its read timeout.
/// `rt` is the control loop's real-time request (the IO threads run one priority below it);
/// refusals are reported on stderr, never fatal.
///
/// Errors: an invalid `cfg` ([`ArmFwConfig::check`]), a socket that cannot be cloned or
/// registered with the IO runtime, or a thread that cannot be started.
pub fn run(
    cfg: &ArmFwConfig,
    key: TeamKey,
    socket: UdpSocket,
    rt: RtRequest,
    shutdown: &AtomicBool,
) -> anyhow::Result<Summary> {
    run_on(
        io_runtime(&rt, Receivers::default())?,
        cfg,
        key,
        socket,
        rt,
        shutdown,
    )
}

/// The daemon's IO runtime: the thread [`IO_THREAD`], its receiver as `receivers` says, under
/// `rt`'s SCHED_FIFO one priority below the loop (a refusal is said on stderr, never fatal).
pub fn io_runtime(rt: &RtRequest, receivers: Receivers) -> anyhow::Result<IoRuntime> {
    let setup = palanquin_rt::io_thread_setup("arm-fw", IO_THREAD, rt);
    IoRuntime::start(IO_THREAD, receivers, setup).map_err(|e| anyhow::anyhow!("IO runtime: {e}"))
}

/// [`run`] with the receiver on `io` (from [`io_runtime`]), which the binary also waits for its
/// signals on; `io` is stopped once the loop has ended, before the counters are read.
pub fn run_on(
    io: IoRuntime,
    cfg: &ArmFwConfig,
    key: TeamKey,
    socket: UdpSocket,
    rt: RtRequest,
    shutdown: &AtomicBool,
) -> anyhow::Result<Summary> {
    run_recorded(io, cfg, key, socket, rt, shutdown, None)
}

/// [`run_on`], recording what the daemon receives, sends and decides into `record`'s part
/// (`palanquin_record::Part`) when given.
pub fn run_recorded(
    io: IoRuntime,
    cfg: &ArmFwConfig,
    key: TeamKey,
    socket: UdpSocket,
    rt: RtRequest,
    shutdown: &AtomicBool,
    record: Option<palanquin_record::RecordTo>,
) -> anyhow::Result<Summary> {
    cfg.check()?;
    let geometry = cfg.geometry();
    let controller = ArmController::try_new(geometry, ArmControlConfig::default())
        .map_err(|e| anyhow::anyhow!("geometry: {e}"))?;
    let me = cfg.sender_id();
    let member = cfg.member;
    let bound = socket.local_addr()?;
    let tx = socket.try_clone()?;
    let clock = MonotonicClock::new();
    let verifier = Verifier::new(
        key.clone(),
        &VerifierConfig::new(cfg.team, me, &[PLANT_ID, member]),
    )
    .map_err(|e| anyhow::anyhow!("verifier: {e}"))?;
    let (mut sensors_w, sensors_r) = latest::<m::ArmSensors>();
    let (mut sp_w, sp_r) = latest::<m::ArmSetpoint>();
    let counters = Arc::new(link::RxCounters::default());
    let incarnation = palanquin_proto::incarnation::incarnation_from_wall_clock();
    let part = match &record {
        Some(to) => {
            let meta = [
                ("kind", KIND_ARM_FW.to_string()),
                ("config", to.config_text.clone()),
                ("incarnation", incarnation.to_string()),
            ]
            .into_iter()
            .map(|(k, v)| (k.to_string(), v))
            .collect();
            Some(
                palanquin_record::Part::<ArmTick>::start(to, me, meta, "arm-fw-record")
                    .map_err(|e| anyhow::anyhow!("recording into {}: {e}", to.path.display()))?,
            )
        }
        None => None,
    };
    let tape = part.as_ref().map(palanquin_record::Part::tape);
    let tap: Option<palanquin_proto::link::Tap> = tape.clone().map(|t| {
        Box::new(move |now: u64, _: SocketAddr, bytes: &[u8]| {
            let from = palanquin_proto::header::Header::parse(bytes).map(|h| h.envelope.sender);
            let link = if from == Ok(member) {
                palanquin_record::Link::Arm
            } else {
                palanquin_record::Link::Hardware
            };
            t.received(link, now, palanquin_rt::monotonic_now_ns(), bytes);
        }) as palanquin_proto::link::Tap
    });
    io.receive_tapped(
        "arm-fw",
        socket,
        verifier,
        clock,
        counters.clone(),
        tap,
        // Latest values only: a late, older sample must not replace a newer one.
        move |_, a| match a.message {
            _ if !a.is_newest() => {}
            m::Message::ArmSensors(s) if a.header.envelope.sender == PLANT_ID => {
                sensors_w.publish(s, a.received_ns);
            }
            m::Message::ArmSetpoint(s) if a.header.envelope.sender == member => {
                sp_w.publish(s, a.received_ns);
            }
            _ => {}
        },
    )?;
    let shared = Arc::new(Mutex::new(ArmCounters::default()));
    let mut shell = Shell {
        runtime: ArmRuntime::new(controller, cfg.runtime()),
        sensors: sensors_r,
        setpoints: sp_r,
        tx,
        plant: cfg.plant,
        robotd: cfg.robotd,
        plant_sealer: Sealer::new(key.clone(), cfg.team, me, incarnation),
        robotd_sealer: Sealer::new(key, cfg.team, me, incarnation),
        member,
        clock,
        counters: shared.clone(),
        tape,
    };
    // On an error `io` is dropped, which stops it.
    let handle = spawn_loop(
        LoopConfig::new("arm-fw", cfg.period_ns()).with_rt(rt),
        move |tick| shell.tick(tick.woke_ns),
    )
    .map_err(|e| anyhow::anyhow!("control loop: {e}"))?;
    eprintln!("arm-fw: {}", handle.rt_status().summary_line());
    eprintln!(
        "arm-fw: member {member}, {} Hz, bound {bound}, plant {}, robotd {}",
        cfg.loop_rate_hz, cfg.plant, cfg.robotd
    );
    while !shutdown.load(Ordering::Relaxed) && !handle.is_finished() {
        std::thread::sleep(POLL);
    }
    let timing = handle.finish();
    io.stop();
    if let Some(p) = part {
        let (written, dropped) = p.finish().map_err(anyhow::Error::msg)?;
        eprintln!("arm-fw: recorded {written} items, dropped {dropped}");
    }
    let counters_now = *shared.lock().unwrap_or_else(|e| e.into_inner());
    Ok(Summary {
        counters: counters_now,
        accepted: counters.accepted.load(Ordering::Relaxed),
        rejected: counters.rejected.load(Ordering::Relaxed),
        rejects: [("arm-fw".to_string(), counters.tally().report())].into(),
        timing,
    })
}

/// The loop thread's state: the runtime and its IO.
struct Shell {
    runtime: ArmRuntime,
    sensors: LatestReader<m::ArmSensors>,
    setpoints: LatestReader<m::ArmSetpoint>,
    tx: UdpSocket,
    plant: SocketAddr,
    robotd: SocketAddr,
    plant_sealer: Sealer,
    robotd_sealer: Sealer,
    member: u16,
    clock: MonotonicClock,
    counters: Arc<Mutex<ArmCounters>>,
    /// The recording's side, if recording.
    tape: Option<palanquin_record::Tape<ArmTick>>,
}

impl Shell {
    fn tick(&mut self, woke_ns: u64) -> Control {
        let now = self.clock.now_ns();
        let sensors = self.sensors.latest();
        let setpoint = self.setpoints.latest();
        let inputs = ArmInputs {
            now_ns: now,
            dt: StepDt::SinceLastStep(woke_ns),
            sensors: sensors
                .as_ref()
                .map(|s| Received::new(wire::sensors_from_wire(&s.value), s.stamp_ns)),
            setpoint: setpoint
                .as_ref()
                .map(|s| Received::new(wire::setpoint_from_wire(&s.value), s.stamp_ns)),
        };
        let out = self.runtime.tick(&inputs);
        let tape = self.tape.as_ref();
        // The sealed bytes of each send, into the recording.
        let seen = |l: palanquin_record::Link, dest: u16| {
            move |b: &[u8]| {
                if let Some(t) = tape {
                    t.sent(l, now, palanquin_rt::monotonic_now_ns(), dest, b);
                }
            }
        };
        if let Some(cmd) = out.command {
            let msg = wire::command_to_wire(&cmd).into();
            link::send_seen(
                &self.tx,
                &mut self.plant_sealer,
                now,
                PLANT_ID,
                &msg,
                self.plant,
                seen(palanquin_record::Link::Hardware, PLANT_ID),
            );
        }
        if let Some(status) = out.status {
            let msg = wire::status_to_wire(&status).into();
            link::send_seen(
                &self.tx,
                &mut self.robotd_sealer,
                now,
                self.member,
                &msg,
                self.robotd,
                seen(palanquin_record::Link::Arm, self.member),
            );
        }
        if let Some(t) = tape {
            use palanquin_proto::hex::WirePayload;
            t.tick(
                palanquin_rt::monotonic_now_ns(),
                ArmTick {
                    now_ns: now,
                    woke_ns,
                    sensors: sensors
                        .and_then(|s| WirePayload::of(&s.value.into(), s.stamp_ns, s.seq)),
                    setpoint: setpoint
                        .and_then(|s| WirePayload::of(&s.value.into(), s.stamp_ns, s.seq)),
                    command: out.command.is_some(),
                    status: out.status.is_some(),
                },
            );
        }
        *self.counters.lock().unwrap_or_else(|e| e.into_inner()) = self.runtime.counters();
        Control::Continue
    }
}
