//! The `robotd` daemon's body, in the manner of mini-redis's `run(listener, shutdown)`:
//! [`run`] takes the configuration, the team key, the bound sockets and a shutdown flag, runs
//! the robot runtime on a real-time loop between them, and returns the summary. The `robotd`
//! binary only parses flags and files, binds and waits for signals; a test can run a whole team
//! in one process over real loopback sockets.
//!
//! A real-time loop (default 100 Hz, palanquin-rt) runs the [`RobotRuntime`] (leader or
//! follower of the current epoch, handover, stops, peer supervision; what a tick reads, stale
//! inputs, bus fan-out and exit at rest are the runtime's rules):
//! - every tick: the bus messages received since the last tick, the newest Odometry, the newest
//!   RangeScan, the newest ArmState and the newest LiftState go to the runtime; its DriveCmd
//!   (and, in a whole task, its LiftCmd) goes to the plant's locomotion port and its
//!   ArmSetpoint to the arm-fw;
//! - on the runtime's bus ticks: each message sealed once with the runtime's epoch, sent to
//!   each peer it reaches.
//!
//! Receiving runs on the daemon's IO runtime (proto's [`IoRuntime`]: the IO thread
//! [`IO_THREAD`] with a tokio current-thread runtime, and the receivers `rx-bus` and `rx-hw`
//! beside it, or with `--io tasks` as tasks on it; verifying with proto's verifier; under `--rt`
//! SCHED_FIFO one below the loop), handing the loop the newest hardware values and a bounded
//! queue of bus messages (full: the newest are dropped and counted; at 50 Hz per peer it never
//! fills while the loop runs). The binary also waits for its signals on that runtime
//! ([`run_on`]).

use crate::config::{ARM_FW_ID_BASE, PLANT_ID, RobotdConfig};
use crate::detect::Scan;
use crate::record::{Operator, RxRef, TickCapture};
use crate::recorder::{KIND_ROBOTD, RecordTo, Recording, Tape};
use crate::runtime::{Inputs, Odometry, RobotClock, RobotRuntime, Stamped};
use crate::summary::{PeerCounts, Summary};
use crate::telemetry::{self, RobotTelemetry};
use anyhow::Context;
use palanquin_formation::pose::Pose2;
use palanquin_proto::diagnose::{self, Awaited};
use palanquin_proto::floors::FloorFile;
use palanquin_proto::link::endpoint as link;
use palanquin_proto::link::{IoRuntime, Receivers, Tap};
use palanquin_proto::message as m;
use palanquin_proto::{
    Accepted, BROADCAST, BoundedList, Clock, Order, Sealer, TeamKey, Verifier, VerifierConfig,
};
use palanquin_record::Link;
use palanquin_rt::{
    Control, Distribution, LatestReader, LoopConfig, RtRequest, latest, monotonic_now_ns,
    spawn_loop,
};
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// The name of robotd's IO thread (its receivers and, in the binary, its signals).
pub const IO_THREAD: &str = "robotd-io";
/// After a shutdown's Stop the loop runs at most the stop's duration and this long.
const SHUTDOWN_MARGIN: Duration = Duration::from_millis(1500);
/// How often [`run`] looks at the shutdown flag and the loop.
const END_POLL: Duration = Duration::from_millis(20);

/// Bus messages queued between the bus receiver and the loop, at most.
const BUS_QUEUE: usize = 256;
/// A bus message between the receivers and the loop, with where the recording has it.
type Queued = (Accepted, RxRef);
/// How often the summary's plan-to-drive distribution is brought up to date, Hz.
const SUMMARY_RATE_HZ: f64 = 2.0;

/// The daemon's bound sockets.
#[derive(Debug)]
pub struct Sockets {
    /// The team bus socket (`bus.bind`).
    pub bus: UdpSocket,
    /// The hardware socket (`plant.bind`): Odometry, RangeScan and ArmState in; DriveCmd,
    /// ArmSetpoint and Telemetry out.
    pub hardware: UdpSocket,
    /// The bus's multicast group, joined (`bus.multicast`): the team's broadcasts in.
    pub group: Option<UdpSocket>,
}

impl Sockets {
    /// Binds `cfg`'s sockets: the bus (set to send to its multicast group from the group's
    /// interface, with loopback on so that members on one host hear each other), the group's
    /// receiver (bound to the group's address and port, shared with other members on this
    /// host) and the hardware socket. Errors name the socket, the address and the call.
    pub fn bind(cfg: &RobotdConfig) -> anyhow::Result<Sockets> {
        use palanquin_proto::link::SocketBuilder;
        let (bus, group) = match &cfg.bus.multicast {
            None => (link::bind("bus", cfg.bus.bind)?.0, None),
            Some(mc) => (
                SocketBuilder::new(cfg.bus.bind)
                    .multicast_interface_v4(mc.interface)
                    .multicast_ttl(mc.ttl)
                    .multicast_loop(true)
                    .build_std()
                    .map_err(|e| anyhow::anyhow!("bus port: {e}"))?,
                Some(
                    SocketBuilder::new(SocketAddr::V4(mc.group))
                        .reuse_address(true)
                        .reuse_port(true)
                        .multicast_interface_v4(mc.interface)
                        .join_multicast(std::net::IpAddr::V4(*mc.group.ip()))
                        .build_std()
                        .map_err(|e| anyhow::anyhow!("bus.multicast.group: {e}"))?,
                ),
            ),
        };
        let hardware = link::bind("hardware", cfg.plant.bind)?.0;
        Ok(Sockets {
            bus,
            hardware,
            group,
        })
    }
}

/// How the daemon runs (the flags of `robotd`).
#[derive(Clone, Debug, Default)]
pub struct Options {
    /// This machine's clock as the robot sees it (offset and drift, for tests of the offset
    /// estimates).
    pub clock: RobotClock,
    /// Real-time scheduling for the loop (and one below it for the IO thread).
    pub rt: RtRequest,
    /// If every awaited sender (the task's other members, the plant, the arm-fw) has not been
    /// heard validly within this time of the start, end with `StartDeadline` and the reason in
    /// the summary's `start_failure`. None: wait as long as it takes.
    pub start_deadline: Option<Duration>,
    /// While waiting, say who is silent and what the sockets refused this often on stderr
    /// (zero: [`WAIT_REPORT`]).
    pub wait_report: Duration,
    /// The incarnation floors file (proto's [`FloorFile`]): the newest incarnation accepted
    /// from each sender, kept across restarts, so that a capture of an earlier run is refused
    /// after this daemon reboots. None: no memory across restarts.
    pub floors: Option<std::path::PathBuf>,
    /// Record what the daemon received, sent and decided into this part ([`crate::recorder`]).
    pub record: Option<RecordTo>,
}

/// Default interval of the messages while waiting for the team.
pub const WAIT_REPORT: Duration = Duration::from_secs(3);

/// This machine's CLOCK_MONOTONIC seen through the robot clock (offset and drift).
#[derive(Clone, Copy, Debug)]
struct DaemonClock(RobotClock);

impl Clock for DaemonClock {
    fn now_ns(&self) -> u64 {
        // The host's CLOCK_MONOTONIC, shared by every daemon on one machine: with no injected
        // offset, send times of other local daemons compare directly (plan-to-drive latency).
        self.0.local(monotonic_now_ns())
    }
}

/// Runs robot `cfg.id` on `sockets` until its runtime says it may exit or `shutdown` is set;
/// returns its summary (the outcome, notes, counters, loop timing). Errors: a core that is a
/// member of no task, a verifier or a socket that cannot be set up, an IO runtime or a loop
/// that cannot start.
pub fn run(
    cfg: &RobotdConfig,
    key: TeamKey,
    sockets: Sockets,
    opts: Options,
    shutdown: &AtomicBool,
) -> anyhow::Result<Summary> {
    let io = io_runtime(&opts, Receivers::default())?;
    run_on(io, cfg, key, sockets, opts, shutdown)
}

/// robotd's IO runtime: the thread [`IO_THREAD`], its receivers as `receivers` says, all under
/// `opts.rt`'s SCHED_FIFO one priority below the loop (a refusal is said on stderr, never fatal).
pub fn io_runtime(opts: &Options, receivers: Receivers) -> anyhow::Result<IoRuntime> {
    let setup = palanquin_rt::io_thread_setup("robotd", IO_THREAD, &opts.rt);
    IoRuntime::start(IO_THREAD, receivers, setup).context("IO runtime")
}

/// [`run`] with its receivers on `io` (from [`io_runtime`]), which the binary also waits for
/// its signals on; `io` is stopped once the loop has ended, before the counters are read.
pub fn run_on(
    io: IoRuntime,
    cfg: &RobotdConfig,
    key: TeamKey,
    sockets: Sockets,
    opts: Options,
    shutdown: &AtomicBool,
) -> anyhow::Result<Summary> {
    let core = cfg
        .core()
        .ok_or_else(|| anyhow::anyhow!("id {} is a member of no task", cfg.id))?;
    let robot_clock = opts.clock;
    let clock = DaemonClock(robot_clock);
    let start_ns = clock.now_ns();
    let incarnation = palanquin_proto::incarnation::incarnation_from_wall_clock();
    let floors = match &opts.floors {
        Some(path) => Some(Arc::new(FloorFile::open(path)?)),
        None => None,
    };
    let floor_list = floors
        .as_ref()
        .map(|f| f.floors().to_vec())
        .unwrap_or_default();
    let multicast = sockets.group.is_some();
    let recording = match &opts.record {
        Some(to) => {
            let meta = daemon_metadata(cfg, to, &robot_clock, incarnation, &floor_list, multicast);
            Some(
                Recording::start(to, cfg.id, meta, "robotd-record")
                    .with_context(|| format!("recording into {}", to.path.display()))?,
            )
        }
        None => None,
    };
    let tape = recording.as_ref().map(Recording::tape);
    let verifier_config = |roster: &[u16]| {
        let mut c = VerifierConfig::new(cfg.team, cfg.id, roster);
        c.floors = floor_list.clone();
        c
    };

    // Team bus.
    let bus_tx = sockets.bus.try_clone().context("bus socket")?;
    let roster: Vec<u16> = cfg.bus.peers.iter().map(|p| p.id).collect();
    let (queue_tx, queue_rx): (SyncSender<Queued>, Receiver<Queued>) = sync_channel(BUS_QUEUE);
    let dropped = Arc::new(AtomicU64::new(0));
    let bus_counts = Arc::new(link::RxCounters::default());
    let offsets: Arc<Mutex<Vec<(u16, i64)>>> = Arc::default();
    let per_peer: Arc<Vec<(u16, AtomicU64)>> =
        Arc::new(roster.iter().map(|&id| (id, AtomicU64::new(0))).collect());
    let rt = opts.rt;
    // With a multicast group, broadcasts arrive on the group's socket and datagrams to this
    // member on the bus socket; one on the other path (a replay of a capture sent to the
    // wrong port) is dropped and counted, so that neither receiver's replay window can be
    // passed by the other's traffic.
    let group_counts = Arc::new(link::RxCounters::expecting_echoes());
    let misrouted = Arc::new(AtomicU64::new(0));
    let mut receivers = vec![("bus", sockets.bus, bus_counts.clone(), false)];
    if let Some(g) = sockets.group {
        receivers.push(("bus-group", g, group_counts.clone(), true));
    }
    for (name, socket, counts, group) in receivers {
        let dropped = dropped.clone();
        let misrouted = misrouted.clone();
        let offsets = offsets.clone();
        let per_peer = per_peer.clone();
        let queue_tx = queue_tx.clone();
        let mut keep = floor_keeper(cfg.id, floors.clone());
        let mut estimates =
            std::collections::BTreeMap::<u16, palanquin_proto::OffsetEstimator>::new();
        let verifier =
            Verifier::new(key.clone(), &verifier_config(&roster)).context("bus verifier")?;
        // The n-th datagram of this link (accepted or not): the tap counts, on the receiver's
        // own thread, just before the same datagram is verified.
        let rx_link = if group { Link::BusGroup } else { Link::Bus };
        let arrivals = Arc::new(AtomicU64::new(0));
        let tap: Option<Tap> = tape.clone().map(|t| {
            let arrivals = arrivals.clone();
            Box::new(move |now: u64, _: SocketAddr, bytes: &[u8]| {
                arrivals.fetch_add(1, Ordering::Relaxed);
                t.received(rx_link, now, monotonic_now_ns(), bytes);
            }) as Tap
        });
        let rx_ref = move || RxRef {
            link: rx_link as u8,
            n: arrivals.load(Ordering::Relaxed).wrapping_sub(1),
        };
        io.receive_tapped(name, socket, verifier, clock, counts, tap, move |_, a| {
            if multicast && (a.header.envelope.destination == BROADCAST) != group {
                misrouted.fetch_add(1, Ordering::Relaxed);
                return;
            }
            keep(a);
            if let Some((_, n)) = per_peer
                .iter()
                .find(|(id, _)| *id == a.header.envelope.sender)
            {
                n.fetch_add(1, Ordering::Relaxed);
            }
            // Offsets of the peers' clocks against ours, from the traffic itself.
            let e = estimates.entry(a.header.envelope.sender).or_default();
            e.observe(a.received_ns, a.header.envelope.sent_ns);
            if let Some(o) = e.offset_ns() {
                let mut v = offsets.lock().unwrap_or_else(|p| p.into_inner());
                match v.iter_mut().find(|(id, _)| *id == a.header.envelope.sender) {
                    Some(slot) => slot.1 = o,
                    None => v.push((a.header.envelope.sender, o)),
                }
            }
            if let Err(TrySendError::Full(_)) = queue_tx.try_send((*a, rx_ref())) {
                dropped.fetch_add(1, Ordering::Relaxed);
            }
        })?;
    }
    drop(queue_tx);

    // Hardware: plant (Odometry, RangeScan) and arm-fw (ArmState) on one socket.
    let hw_tx = sockets.hardware.try_clone().context("hardware socket")?;
    let mut hw_roster = vec![PLANT_ID];
    if cfg.arm_fw.is_some() {
        hw_roster.push(ARM_FW_ID_BASE + cfg.id);
    }
    let hw_verifier =
        Verifier::new(key.clone(), &verifier_config(&hw_roster)).context("hardware verifier")?;
    let (mut odo_w, odo_r) = latest::<m::Odometry>();
    let (mut scan_w, scan_r) = latest::<m::RangeScan>();
    let (mut arm_w, arm_r) = latest::<m::ArmState>();
    let (mut lift_w, lift_r) = latest::<m::LiftState>();
    let hw_counts = Arc::new(link::RxCounters::default());
    let arm_id = ARM_FW_ID_BASE + cfg.id;
    let hw_heard: Arc<Vec<(u16, AtomicU64)>> = Arc::new(
        hw_roster
            .iter()
            .map(|&id| (id, AtomicU64::new(0)))
            .collect(),
    );
    let mut keep = floor_keeper(cfg.id, floors.clone());
    let heard = hw_heard.clone();
    let hw_tap: Option<Tap> = tape.clone().map(|t| {
        Box::new(move |now: u64, _: SocketAddr, bytes: &[u8]| {
            let from = palanquin_proto::header::Header::parse(bytes).map(|h| h.envelope.sender);
            let link = if from == Ok(arm_id) {
                Link::Arm
            } else {
                Link::Hardware
            };
            t.received(link, now, monotonic_now_ns(), bytes);
        }) as Tap
    });
    io.receive_tapped(
        "hw",
        sockets.hardware,
        hw_verifier,
        clock,
        hw_counts.clone(),
        hw_tap,
        move |_, a| {
            keep(a);
            let from = a.header.envelope.sender;
            if let Some((_, n)) = heard.iter().find(|(id, _)| *id == from) {
                n.fetch_add(1, Ordering::Relaxed);
            }
            if !a.is_newest() {
                // Latest values only: a late, older sample must not replace a newer one.
                return;
            }
            match a.message {
                m::Message::Odometry(o) if from == PLANT_ID => {
                    odo_w.publish(o, a.received_ns);
                }
                m::Message::RangeScan(s) if from == PLANT_ID => {
                    scan_w.publish(s, a.received_ns);
                }
                m::Message::ArmState(s) if from == arm_id => {
                    arm_w.publish(s, a.received_ns);
                }
                m::Message::LiftState(s) if from == PLANT_ID => {
                    lift_w.publish(s, a.received_ns);
                }
                _ => {}
            }
        },
    )?;

    let shared_clock = robot_clock.is_shared();
    let summary = Arc::new(Mutex::new(Summary {
        id: cfg.id,
        plan_to_drive_clock: if shared_clock {
            "shared host clock".into()
        } else {
            "not comparable: this daemon's clock was offset or scaled".into()
        },
        peers: cfg
            .bus
            .peers
            .iter()
            .map(|p| PeerCounts {
                id: p.id,
                ..PeerCounts::default()
            })
            .collect(),
        ..Summary::default()
    }));
    let period_ns = (1e9 / cfg.control_rate_hz).round() as u64;
    let telemetry_every = (cfg.control_rate_hz / cfg.telemetry_rate_hz)
        .round()
        .max(1.0) as u64;
    let desired = cfg
        .mission
        .members
        .iter()
        .find(|mb| mb.id == cfg.id)
        .map(|mb| desired_wrench(&mb.arm_setpoint))
        .unwrap_or_default();
    let done = Arc::new(AtomicBool::new(false));
    let stop_request = Arc::new(AtomicBool::new(false));
    let moving = Arc::new(AtomicBool::new(false));
    let mut d = Daemon {
        runtime: RobotRuntime::new(core, cfg.runtime_config()),
        stop_request: stop_request.clone(),
        moving: moving.clone(),
        clock,
        start_ns,
        queue: queue_rx,
        odometry: odo_r,
        scans: scan_r,
        scan: None,
        arm: arm_r,
        lift: lift_r,
        hw_tx,
        bus_tx,
        plant_sealer: Sealer::new(key.clone(), cfg.team, cfg.id, incarnation),
        arm_sealer: Sealer::new(key.clone(), cfg.team, cfg.id, incarnation),
        bus_sealer: Sealer::new(key.clone(), cfg.team, cfg.id, incarnation),
        telemetry_sealer: Sealer::new(key, cfg.team, cfg.id, incarnation),
        telemetry_every,
        desired,
        plan_sent: None,
        plan_to_drive: palanquin_rt::stats::time_histogram(),
        peers: cfg.bus.peers.iter().map(|p| (p.id, p.addr)).collect(),
        sent: vec![0; cfg.bus.peers.len()],
        summary_every: (cfg.control_rate_hz / SUMMARY_RATE_HZ).round().max(1.0) as u64,
        cfg: cfg.clone(),
        task_seen: None,
        summary: summary.clone(),
        done: done.clone(),
        tape: tape.clone(),
        scan_recorded: None,
        compute_us: None,
        record_name: opts.record.as_ref().map(|r| r.name.clone()),
    };
    let handle = spawn_loop(
        LoopConfig::new("robotd", period_ns).with_rt(rt),
        move |tick| d.tick(tick.index, tick.woke_ns.saturating_sub(tick.deadline_ns)),
    )
    .map_err(|e| anyhow::anyhow!("control loop: {e}"))?;
    eprintln!("robotd {}: {}", cfg.id, handle.rt_status().summary_line());
    eprintln!(
        "robotd {}: control {} Hz, bus {} Hz on {} to {} peers, plant {}, arm-fw {}",
        cfg.id,
        cfg.control_rate_hz,
        cfg.bus.rate_hz,
        cfg.bus.bind,
        cfg.bus.peers.len(),
        cfg.plant.locomotion,
        cfg.arm_fw
            .as_ref()
            .map_or("none".to_string(), |a| a.addr.to_string())
    );
    // Who the start waits for: the first task's other members (its leader, for a robot on
    // standby), the plant, the arm-fw.
    let mut awaited: Vec<(String, &str, u16, Option<SocketAddr>)> = Vec::new();
    let first_task: Vec<u16> = if cfg.mission.members.iter().any(|mb| mb.id == cfg.id) {
        cfg.mission.members.iter().map(|mb| mb.id).collect()
    } else {
        vec![cfg.mission.initial_leader]
    };
    for p in cfg.bus.peers.iter().filter(|p| first_task.contains(&p.id)) {
        awaited.push((format!("member {}", p.id), "bus", p.id, Some(p.addr)));
    }
    awaited.push(("plant".into(), "hw", PLANT_ID, Some(cfg.plant.locomotion)));
    if cfg.arm_fw.is_some() {
        let addr = cfg.arm_fw.as_ref().map(|a| a.addr);
        awaited.push(("arm-fw".into(), "hw", ARM_FW_ID_BASE + cfg.id, addr));
    }
    let heard = |link: &str, id: u16| {
        let list = if link == "bus" { &per_peer } else { &hw_heard };
        list.iter()
            .find(|(p, _)| *p == id)
            .is_some_and(|(_, n)| n.load(Ordering::Relaxed) > 0)
    };
    let silent = || -> Vec<String> {
        let (bus_tally, hw_tally) = (bus_counts.tally(), hw_counts.tally());
        awaited
            .iter()
            .filter(|(_, link, id, _)| !heard(link, *id))
            .map(|(name, link, id, addr)| {
                let who = Awaited {
                    id: *id,
                    name,
                    addr: *addr,
                };
                let tally = if *link == "bus" {
                    &bus_tally
                } else {
                    &hw_tally
                };
                diagnose::silence(link, &who, tally)
            })
            .collect()
    };
    let started_at = std::time::Instant::now();
    let report_every = if opts.wait_report.is_zero() {
        WAIT_REPORT
    } else {
        opts.wait_report
    };
    let mut next_report = started_at + report_every;
    let mut waiting = true;
    let mut start_failure = None;
    // The end: the loop stopped itself (exit at rest), the shell asked, or the start deadline.
    // Asked while the platform moves, the team first stops along its path (the operator's
    // Stop), and the loop ends once at rest or after the stop's duration and a margin.
    let stop_for =
        Duration::from_secs_f64(cfg.robot.follower.stop_duration_s.max(0.0)) + SHUTDOWN_MARGIN;
    let mut stopping_until: Option<std::time::Instant> = None;
    while !handle.is_finished() {
        if shutdown.load(Ordering::Relaxed) {
            let now = std::time::Instant::now();
            match stopping_until {
                None if moving.load(Ordering::Relaxed) => {
                    stop_request.store(true, Ordering::Relaxed);
                    stopping_until = Some(now + stop_for);
                    eprintln!("robotd {}: shutdown: stopping the team first", cfg.id);
                }
                None => break,
                Some(until) if now >= until || !moving.load(Ordering::Relaxed) => break,
                Some(_) => {}
            }
        }
        std::thread::sleep(END_POLL);
        if !waiting || shutdown.load(Ordering::Relaxed) {
            continue;
        }
        let now = std::time::Instant::now();
        let deadline = opts
            .start_deadline
            .is_some_and(|d| now.duration_since(started_at) >= d);
        if now < next_report && !deadline {
            continue;
        }
        next_report = now + report_every;
        let lines = silent();
        waiting = !lines.is_empty();
        for l in &lines {
            eprintln!("robotd {}: waiting for the team: {l}", cfg.id);
        }
        if waiting && deadline {
            let d = opts.start_deadline.unwrap_or_default().as_secs_f64();
            let why = format!(
                "no team within the start deadline of {d} s: {}",
                lines.join(" | ")
            );
            eprintln!("robotd {}: {why}", cfg.id);
            start_failure = Some(why);
            break;
        }
    }
    let timing = handle.finish();
    io.stop();
    drop(tape);
    let mut s = std::mem::take(&mut *summary.lock().unwrap_or_else(|e| e.into_inner()));
    if let Some(r) = recording {
        let (written, dropped) = r.finish().map_err(anyhow::Error::msg)?;
        s.record_dropped = dropped;
        eprintln!(
            "robotd {}: recorded {written} items{}",
            cfg.id,
            if dropped > 0 {
                format!(", dropped {dropped} (queue full): the replay of this part will diverge")
            } else {
                String::new()
            }
        );
    }
    s.timing = timing;
    s.bus_accepted =
        bus_counts.accepted.load(Ordering::Relaxed) + group_counts.accepted.load(Ordering::Relaxed);
    s.bus_rejected =
        bus_counts.rejected.load(Ordering::Relaxed) + group_counts.rejected.load(Ordering::Relaxed);
    s.bus_dropped = dropped.load(Ordering::Relaxed);
    s.bus_echoes = group_counts.echoes.load(Ordering::Relaxed);
    s.bus_misrouted = misrouted.load(Ordering::Relaxed);
    s.hw_accepted = hw_counts.accepted.load(Ordering::Relaxed);
    s.hw_rejected = hw_counts.rejected.load(Ordering::Relaxed);
    let bus_tally = bus_counts.tally();
    let group_tally = group_counts.tally();
    s.rejects = [
        ("bus".to_string(), bus_tally.report()),
        ("hw".to_string(), hw_counts.tally().report()),
    ]
    .into_iter()
    .collect();
    if multicast {
        s.rejects.insert("bus-group".into(), group_tally.report());
    }
    if start_failure.is_some() {
        s.stop_reason = Some("StartDeadline".into());
        s.start_failure = start_failure;
    }
    s.peer_offsets_ns = offsets.lock().unwrap_or_else(|p| p.into_inner()).clone();
    for p in &mut s.peers {
        if let Some((_, n)) = per_peer.iter().find(|(id, _)| *id == p.id) {
            p.accepted = n.load(Ordering::Relaxed);
        }
        p.rejected = bus_tally.sender(p.id).total() + group_tally.sender(p.id).total();
    }
    for (link, r) in &s.rejects {
        if r.total > 0 {
            eprintln!("robotd {}: {link} rejected {}", cfg.id, r.line());
        }
    }
    eprintln!(
        "robotd {}: exit: {}",
        cfg.id,
        s.stop_reason.as_deref().unwrap_or("not stopped")
    );
    Ok(s)
}

/// A receiver's hook that raises the floors file's entry of each sender at the first datagram
/// of each of its incarnations (once per sender boot: a write and an fsync, never per
/// datagram); without a file it does nothing. A write error is said once on stderr and the
/// datagram still counts: the floors protect the next boot, not this one.
fn floor_keeper(id: u16, floors: Option<Arc<FloorFile>>) -> impl FnMut(&Accepted) + Send {
    let mut said = false;
    move |a: &Accepted| {
        let Some(f) = &floors else { return };
        if !matches!(a.order, Order::First | Order::Restarted) {
            return;
        }
        let env = a.header.envelope;
        if let Err(e) = f.accepted(env.sender, env.incarnation)
            && !said
        {
            said = true;
            eprintln!("robotd {id}: {e} (the next boot will not know this sender's incarnation)");
        }
    }
}

/// The loop thread's state: the robot runtime between the sockets.
struct Daemon {
    runtime: RobotRuntime,
    /// Set by the shell on shutdown: the operator's Stop, applied at the next tick.
    stop_request: Arc<AtomicBool>,
    /// Whether the platform still moves (tracking or stopping, or not yet at rest).
    moving: Arc<AtomicBool>,
    clock: DaemonClock,
    start_ns: u64,
    queue: Receiver<Queued>,
    odometry: LatestReader<m::Odometry>,
    scans: LatestReader<m::RangeScan>,
    /// The newest scan in the core's units, and the sample it came from.
    scan: Option<(u64, Scan)>,
    arm: LatestReader<m::ArmState>,
    lift: LatestReader<m::LiftState>,
    hw_tx: UdpSocket,
    bus_tx: UdpSocket,
    plant_sealer: Sealer,
    arm_sealer: Sealer,
    bus_sealer: Sealer,
    telemetry_sealer: Sealer,
    telemetry_every: u64,
    /// Ticks between updates of the plan-to-drive distribution in the summary.
    summary_every: u64,
    /// The desired wrench of the arm set point in force (for telemetry).
    desired: [f64; 3],
    /// Send time of the newest Plan not yet followed by a DriveCmd.
    plan_sent: Option<u64>,
    plan_to_drive: hdrhistogram::Histogram<u64>,
    peers: Vec<(u16, SocketAddr)>,
    /// Datagrams sent to each peer in this tick.
    sent: Vec<u64>,
    cfg: RobotdConfig,
    /// (task id, in it) when the summary's roster was last copied.
    task_seen: Option<(u32, bool)>,
    summary: Arc<Mutex<Summary>>,
    done: Arc<AtomicBool>,
    /// The recording's side, if recording.
    tape: Option<Tape>,
    /// The newest scan sample whose values are in the recording.
    scan_recorded: Option<u64>,
    /// The previous tick's compute time, µs.
    compute_us: Option<f64>,
    /// The daemon's name in the recording.
    record_name: Option<String>,
}

/// The `daemon/<name>` metadata of robotd's part: what a replay needs to build the same
/// runtime, verifiers and sealers (never the key).
fn daemon_metadata(
    cfg: &RobotdConfig,
    to: &RecordTo,
    clock: &RobotClock,
    incarnation: u32,
    floors: &[(u16, u32)],
    multicast: bool,
) -> std::collections::BTreeMap<String, String> {
    [
        ("kind", KIND_ROBOTD.to_string()),
        ("id", cfg.id.to_string()),
        ("config", to.config_text.clone()),
        ("incarnation", incarnation.to_string()),
        ("clock_offset_ns", clock.offset_ns.to_string()),
        // Exactly: the rate's bits.
        ("clock_rate_bits", format!("{:016x}", clock.rate.to_bits())),
        (
            "floors",
            floors
                .iter()
                .map(|(id, inc)| format!("{id}:{inc}"))
                .collect::<Vec<_>>()
                .join(","),
        ),
        ("multicast", multicast.to_string()),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect()
}

impl Daemon {
    fn tick(&mut self, index: u64, wake_ns: u64) -> Control {
        let now = self.clock.now_ns();
        let started = monotonic_now_ns();
        // Bus messages in arrival order (the runtime clamps their times into this tick).
        let mut messages = Vec::new();
        let mut refs = Vec::new();
        while let Ok((a, r)) = self.queue.try_recv() {
            if matches!(a.message, m::Message::Plan(_)) && !self.runtime.core().is_leader() {
                self.plan_sent = Some(a.header.envelope.sent_ns);
            }
            messages.push(a);
            refs.push(r);
        }
        let odometry = self.odometry.latest().map(|o| Stamped {
            value: Odometry {
                pose: Pose2::new(
                    f64::from(o.value.pose.x),
                    f64::from(o.value.pose.y),
                    f64::from(o.value.pose.theta),
                ),
                twist: [
                    f64::from(o.value.twist.vx),
                    f64::from(o.value.twist.vy),
                    f64::from(o.value.twist.omega),
                ],
            },
            received_ns: o.stamp_ns,
            seq: o.seq,
        });
        if let Some(s) = self.scans.latest()
            && self.scan.as_ref().is_none_or(|(seq, _)| *seq != s.seq)
        {
            self.scan = Some((
                s.seq,
                Scan {
                    angle_min: f64::from(s.value.angle_min),
                    angle_step: f64::from(s.value.angle_step),
                    range_max: f64::from(s.value.range_max),
                    ranges: s
                        .value
                        .ranges
                        .as_slice()
                        .iter()
                        .map(|&r| f64::from(r))
                        .collect(),
                },
            ));
        }
        let scan = self.scan.as_ref().map(|(seq, s)| Stamped {
            value: s,
            received_ns: now,
            seq: *seq,
        });
        let arm = self.arm.latest().map(|s| Stamped {
            value: s.value,
            received_ns: s.stamp_ns,
            seq: s.seq,
        });
        let lift = self.lift.latest().map(|s| Stamped {
            value: s.value,
            received_ns: s.stamp_ns,
            seq: s.seq,
        });
        let mut operator = Vec::new();
        if self.stop_request.swap(false, Ordering::Relaxed) {
            let op = Operator::Stop { at_ns: now };
            op.apply(&mut self.runtime);
            operator.push(op);
        }
        let at_rest = odometry.as_ref().is_none_or(|o| {
            o.value
                .twist
                .iter()
                .all(|v| v.abs() < crate::runtime::AT_REST_SPEED)
        });
        let inputs = Inputs {
            odometry,
            scan,
            arm,
            lift,
        };
        let tick = self.runtime.tick(now, &inputs, messages);
        let record = self.tape.as_ref().map(|_| {
            let scan_seq = inputs.scan.as_ref().map(|s| s.seq);
            let scan_is_new = scan_seq.is_some() && scan_seq != self.scan_recorded;
            if scan_is_new {
                self.scan_recorded = scan_seq;
            }
            let mut r = TickCapture::new(
                now,
                refs,
                &inputs,
                operator,
                &tick,
                &self.runtime,
                scan_is_new,
            );
            r.set_timing(Some(wake_ns as f64 * 1e-3), self.compute_us);
            r
        });
        let mode = self.runtime.core().follower().mode();
        let moving = matches!(
            mode,
            palanquin_follower::Mode::Tracking | palanquin_follower::Mode::Stopping
        ) || (!at_rest && tick.odometry_fresh);
        self.moving.store(moving, Ordering::Relaxed);
        let (Some(drive), Some(cmd)) = (
            tick.drive,
            crate::runtime::drive_cmd(&tick, self.cfg.plant.drive_timeout_ns),
        ) else {
            if let (Some(t), Some(r)) = (&self.tape, record) {
                t.tick(monotonic_now_ns(), r);
            }
            self.summary
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .waiting_ticks += 1;
            return Control::Continue;
        };
        let tape = self.tape.as_ref();
        // The sealed bytes of each send, into the recording.
        let seen = |l: Link, dest: u16| {
            move |b: &[u8]| {
                if let Some(t) = tape {
                    t.sent(l, now, monotonic_now_ns(), dest, b);
                }
            }
        };
        let drove = link::send_seen(
            &self.hw_tx,
            &mut self.plant_sealer,
            now,
            PLANT_ID,
            &cmd.into(),
            self.cfg.plant.locomotion,
            seen(Link::Hardware, PLANT_ID),
        );
        if let Some(sent) = self.plan_sent.take().filter(|_| drove) {
            let after = self.clock.now_ns();
            let _ = self.plan_to_drive.record(after.saturating_sub(sent).max(1));
        }
        if let Some(height) = tick.lift {
            let cmd = m::LiftCmd {
                height: height as f32,
            };
            link::send_seen(
                &self.hw_tx,
                &mut self.plant_sealer,
                now,
                PLANT_ID,
                &cmd.into(),
                self.cfg.plant.locomotion,
                seen(Link::Hardware, PLANT_ID),
            );
        }
        if let Some(sp) = tick.arm_setpoint {
            self.desired = desired_wrench(&sp);
        }
        if let (Some(link_cfg), Some(sp)) = (&self.cfg.arm_fw, tick.arm_setpoint) {
            link::send_seen(
                &self.hw_tx,
                &mut self.arm_sealer,
                now,
                ARM_FW_ID_BASE + self.cfg.id,
                &sp.into(),
                link_cfg.addr,
                seen(Link::Arm, ARM_FW_ID_BASE + self.cfg.id),
            );
        }
        self.sent.iter_mut().for_each(|n| *n = 0);
        let mut sent_total = 0;
        if let Some(bus) = &tick.bus {
            self.bus_sealer.set_epoch(bus.epoch);
            for send in &bus.sends {
                // Sealed once; every receiver checks its own replay window.
                let mut buf = [0u8; palanquin_proto::MAX_DATAGRAM];
                let Ok(n) = self
                    .bus_sealer
                    .seal(now, send.dest, &send.message, &mut buf)
                else {
                    continue;
                };
                if let Some(mc) = &self.cfg.bus.multicast
                    && send.dest == BROADCAST
                {
                    if let Some(t) = tape {
                        t.sent(Link::Bus, now, monotonic_now_ns(), BROADCAST, &buf[..n]);
                    }
                    // One datagram for every receiver; each peer it was for counts it.
                    if self
                        .bus_tx
                        .send_to(&buf[..n], SocketAddr::V4(mc.group))
                        .is_ok()
                    {
                        sent_total += 1;
                        for (k, &(id, _)) in self.peers.iter().enumerate() {
                            if send.to.contains(&id) {
                                self.sent[k] += 1;
                            }
                        }
                    }
                    continue;
                }
                for (k, &(id, addr)) in self.peers.iter().enumerate() {
                    if !send.to.contains(&id) {
                        continue;
                    }
                    if let Some(t) = tape {
                        t.sent(Link::Bus, now, monotonic_now_ns(), id, &buf[..n]);
                    }
                    if self.bus_tx.send_to(&buf[..n], addr).is_ok() {
                        sent_total += 1;
                        self.sent[k] += 1;
                    }
                }
            }
        }
        let core = self.runtime.core();
        let stopped = core.stopped();
        let pose = self.runtime.pose();
        if let Some(to) = self.cfg.telemetry
            && index.is_multiple_of(self.telemetry_every)
        {
            let actions = self.runtime.actions();
            let est = core.pose_estimate(&pose).unwrap_or(pose);
            let t = RobotTelemetry {
                leader: core.is_leader(),
                epoch: core.epoch(),
                tracking: core.follower().mode() == palanquin_follower::Mode::Tracking,
                q_ref: actions.q_ref,
                estimate: [est.x, est.y, est.theta],
                cmd: [drive.vx, drive.vy, drive.omega],
                ideal: [
                    actions.feed_forward.vx,
                    actions.feed_forward.vy,
                    actions.feed_forward.omega,
                ],
                desired: self.desired,
                notes: core.notes().len() as u32,
                stopped: stopped.is_some(),
                oldest_plan_s: core.max_plan_age_ns() as f64 * 1e-9,
                arm_est: core.arm_state().map_or([0.0; 3], |s| {
                    [
                        f64::from(s.pose.x_a),
                        f64::from(s.pose.y_a),
                        f64::from(s.pose.theta_a),
                    ]
                }),
                mode: core.follower().mode().code(),
            };
            if let Ok(values) = BoundedList::from_slice(&t.to_values()) {
                let msg = m::Telemetry {
                    channel: telemetry::CHANNEL,
                    stamp_ns: now,
                    values,
                };
                link::send(
                    &self.hw_tx,
                    &mut self.telemetry_sealer,
                    now,
                    BROADCAST,
                    &msg.into(),
                    to,
                );
            }
        }
        {
            let mut s = self.summary.lock().unwrap_or_else(|e| e.into_inner());
            s.ticks += 1;
            s.bus_sent += sent_total;
            for (p, n) in s.peers.iter_mut().zip(&self.sent) {
                p.sent += n;
            }
            // The distribution costs a histogram walk: at SUMMARY_RATE_HZ, and at the stop.
            if !self.plan_to_drive.is_empty()
                && (index.is_multiple_of(self.summary_every) || stopped.is_some())
            {
                s.plan_to_drive = Some(Distribution::from_histogram(&self.plan_to_drive, None));
            }
            s.epoch = core.epoch();
            s.leader = core.is_leader();
            s.oldest_plan_s = core.max_plan_age_ns() as f64 * 1e-9;
            // The current task's stop (none while a later task runs).
            s.stop_reason = stopped.map(|(reason, _)| format!("{reason:?}"));
            s.stop_member = stopped.map(|(_, member)| member);
            // The roster changes only with the task (or on leaving it): copy it then.
            let task = (core.task_id(), core.in_task());
            if self.task_seen != Some(task) {
                self.task_seen = Some(task);
                s.task_id = task.0;
                s.roster = core.roster();
            }
            // Notes only grow; format the new ones (no allocation on a quiet tick).
            for (t, n) in core.notes().iter().skip(s.notes.len()) {
                let r = n.record(t.saturating_sub(self.start_ns) as f64 * 1e-9);
                if let (Some(tape), Some(to)) = (&self.tape, &self.record_name) {
                    tape.event(crate::recorder::note_event(
                        monotonic_now_ns(),
                        to,
                        &r.kind,
                        &r.detail,
                    ));
                }
                s.notes.push(r);
            }
        }
        if let (Some(t), Some(r)) = (&self.tape, record) {
            t.tick(monotonic_now_ns(), r);
            self.compute_us = Some(monotonic_now_ns().saturating_sub(started) as f64 * 1e-3);
        }
        if tick.exit {
            self.done.store(true, Ordering::Relaxed);
            return Control::Stop;
        }
        Control::Continue
    }
}

/// The wrench an arm set point asks for: f_des in force mode, else the preload.
fn desired_wrench(sp: &m::ArmSetpoint) -> [f64; 3] {
    let w = if sp.mode == m::ArmMode::Force {
        sp.force
    } else {
        sp.preload
    };
    [f64::from(w.fx), f64::from(w.fy), f64::from(w.mz)]
}
