//! `arm-fw`: the manipulation computer of a robot with the compliant arm, as a daemon.
//!
//! A real-time loop (default 500 Hz, palanquin-rt) steps the [`ArmController`] core with the
//! newest ArmSensors from the plant's arm port and sends the resulting ArmCmd back; it reports
//! ArmState (pose, wrench, mode, faults) to its robotd at `state_rate_hz` (default 100) and
//! takes ArmSetpoint from it.
//!
//! Defined safe behaviour:
//! - before the first set point: passive mode (the arm holds its actuators and reports);
//! - **robotd silent** (no set point for `setpoint_timeout_s`): the arm holds the last set
//!   point's squeeze under force control (its preload, or f_des in force mode), so the object
//!   stays squeezed while the platforms brake on their own and drift by centimetres (the
//!   stiffness law would lose the grip; releasing it would drop the object); ArmState carries
//!   SETPOINT_TIMEOUT so the team can stop;
//! - **plant silent** (no sensors for `plant_timeout_s`): the controller is not stepped on
//!   stale data; the last actuator command is re-sent (the actuators hold) and ArmState carries
//!   SENSOR; when sensors return, the core's own `max_dt` check holds for one more cycle;
//! - the core itself holds the last valid command on bad sensors, FK failure or singularity.
//!
//! Ids on the hardware links: the plant is 512, robotd is the member id `n`, this daemon
//! `256 + n`.

mod config;
use palanquin_arm_fw::wire;
use palanquin_proto::link::endpoint as link;

use anyhow::Context;
use clap::Parser;
use config::{ARM_FW_ID_BASE, ArmFwConfig, PLANT_ID, load_toml};
use palanquin_arm_fw::{
    ArmControlConfig, ArmController, ArmFlags, ArmGeometry, ArmMode, ArmReport, ArmSensors,
    ArmSetpoint,
};
use palanquin_proto::message as m;
use palanquin_proto::{Clock, MonotonicClock, Sealer, Verifier, VerifierConfig};
use palanquin_rt::{
    Control, LatestReader, LoopConfig, RtRequest, TimingReport, latest, spawn_loop,
};
use serde::Serialize;
use std::net::{SocketAddr, UdpSocket};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

/// The daemon file's keys, for `--help`.
const ARM_FW_CONFIG_HELP: &str = "\
Daemon file (--config), every key:
  member = 2                    # the robot's member id (its robotd's id), 1..=255
  team = 1                      # (default 1)
  key_file = \"team.key\"         # 64 hex digits, mode 0600; relative to this file
  bind = \"0.0.0.0:7301\"         # ArmSensors (plant) and ArmSetpoint (robotd) in
  plant = \"192.0.2.9:7102\"       # the plant's arm port: ArmCmd out
  robotd = \"127.0.0.1:7212\"     # robotd's hardware port: ArmState out
  loop_rate_hz = 500            # control loop (default 500)
  state_rate_hz = 100           # ArmState (default 100)
  plant_timeout_s = 0.05        # sensors older: hold actuators, flag SENSOR
  setpoint_timeout_s = 0.1      # set point older: hold its squeeze (force control), flag SETPOINT_TIMEOUT
  [geometry]                    # optional; default the testbed arm. Keys as the plant's
  base = [[0.034, 0.265], [0.474, 0.265], [-0.046, 0.548]]   # active_arm.geometry:
  palm = [[-0.12, -0.02], [0.12, -0.02], [0.0, -0.02]]       # m, N/m, m/s
  home = [0.254, 0.568, 0.0]
  spring_k = 5000.0
  spring_free_length = 0.15
  stroke = [0.075, 0.225]
  max_speed = 0.15";

#[derive(Parser, Debug)]
#[command(
    name = "arm-fw",
    about = "Arm firmware daemon: the compliant arm's control loop between the plant and robotd",
    long_about = "Steps the arm-fw control core at loop_rate_hz with the plant's ArmSensors, sends \
ArmCmd to the plant and ArmState to robotd, takes ArmSetpoint from robotd. Every datagram is \
sealed and verified with the team key. If robotd falls silent the arm holds the last set point's \
squeeze under force control (SETPOINT_TIMEOUT); if the plant falls silent the actuators hold (SENSOR).",
    after_long_help = ARM_FW_CONFIG_HELP
)]
struct Args {
    /// Daemon file (TOML): member, team, key_file, bind, plant, robotd, rates, timeouts,
    /// the `[geometry]` table.
    #[arg(long, value_name = "FILE")]
    config: PathBuf,
    /// Team key file; overrides the config's key_file.
    #[arg(long, value_name = "FILE")]
    key: Option<PathBuf>,
    /// Stop after this many seconds (default: run until SIGINT/SIGTERM).
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Ask for SCHED_FIFO at this priority and locked memory for the control loop (refusals
    /// are reported, never fatal).
    #[arg(long, value_name = "PRIO", num_args = 0..=1, default_missing_value = "85")]
    rt: Option<u8>,
    /// Write a JSON summary (loop timing, counters, faults seen) here on exit.
    #[arg(long, value_name = "FILE")]
    summary: Option<PathBuf>,
}

#[derive(Debug, Default, Serialize)]
struct Summary {
    /// Control cycles stepped with fresh sensors.
    steps: u64,
    /// Cycles held because the plant was silent.
    plant_silent_cycles: u64,
    /// Cycles run with a timed-out set point.
    setpoint_timeout_cycles: u64,
    /// Cycles the core ended in its safe hold.
    safe_hold_cycles: u64,
    /// Datagrams accepted / rejected.
    accepted: u64,
    rejected: u64,
    /// Loop timing.
    timing: Option<TimingReport>,
}

fn main() {
    if let Err(e) = run() {
        eprintln!("arm-fw: error: {e:#}");
        std::process::exit(2);
    }
}

fn run() -> anyhow::Result<()> {
    let args = Args::parse();
    let cfg: ArmFwConfig = load_toml(&args.config)?;
    cfg.validate(&args.config)?;
    link::check_duration(args.duration).map_err(anyhow::Error::msg)?;
    let key = link::team_key(&args.config, &cfg.key_file, args.key.as_deref())
        .map_err(anyhow::Error::msg)?;
    let geometry: ArmGeometry = cfg
        .geometry
        .as_ref()
        .map_or(ArmGeometry::testbed(), ArmGeometry::from);
    let controller = ArmController::try_new(geometry, ArmControlConfig::default())
        .map_err(|e| anyhow::anyhow!("{}: geometry: {e}", args.config.display()))?;

    let me = ARM_FW_ID_BASE + cfg.member;
    let clock = MonotonicClock::new();
    let stop = Arc::new(AtomicBool::new(false));
    let (rx, tx) = link::bind("arm-fw", cfg.bind)?;
    let verifier = Verifier::new(
        key.clone(),
        &VerifierConfig::new(cfg.team, me, &[PLANT_ID, cfg.member]),
    )
    .context("verifier")?;
    let (mut sensors_w, sensors_r) = latest::<m::ArmSensors>();
    let (mut sp_w, sp_r) = latest::<m::ArmSetpoint>();
    let counters = Arc::new(link::RxCounters::default());
    let member = cfg.member;
    // Under --rt the receiver runs SCHED_FIFO just below the control loop (palanquin-rt).
    let rt = args.rt.map_or(RtRequest::default(), RtRequest::fifo);
    let receiver = link::spawn_receiver_with(
        "arm-fw",
        rx,
        verifier,
        clock,
        stop.clone(),
        counters.clone(),
        palanquin_rt::io_thread_setup("arm-fw", "rx-arm-fw", &rt),
        move |_, a| match a.message {
            m::Message::ArmSensors(s) if a.header.envelope.sender == PLANT_ID => {
                sensors_w.publish(s, a.received_ns);
            }
            m::Message::ArmSetpoint(s) if a.header.envelope.sender == member => {
                sp_w.publish(s, a.received_ns);
            }
            _ => {}
        },
    )?;
    let incarnation = palanquin_proto::incarnation::incarnation_from_wall_clock();
    let summary = Arc::new(Mutex::new(Summary::default()));
    let period_ns = (1e9 / cfg.loop_rate_hz).round() as u64;
    let mut fw = Firmware {
        controller,
        geometry,
        sensors: sensors_r,
        setpoints: sp_r,
        tx,
        plant: cfg.plant,
        robotd: cfg.robotd,
        plant_sealer: Sealer::new(key.clone(), cfg.team, me, incarnation),
        robotd_sealer: Sealer::new(key, cfg.team, me, incarnation),
        member,
        clock,
        plant_timeout_ns: (cfg.plant_timeout_s * 1e9) as u64,
        setpoint_timeout_ns: (cfg.setpoint_timeout_s * 1e9) as u64,
        state_every: (cfg.loop_rate_hz / cfg.state_rate_hz).round().max(1.0) as u64,
        last_step_ns: None,
        last_cmd: None,
        last_report: None,
        summary: summary.clone(),
    };
    let handle = spawn_loop(
        LoopConfig::new("arm-fw", period_ns).with_rt(rt),
        move |tick| fw.tick(tick.index, tick.woke_ns),
    )
    .map_err(|e| anyhow::anyhow!("control loop: {e}"))?;
    eprintln!("arm-fw: {}", handle.rt_status().summary_line());
    eprintln!(
        "arm-fw: member {}, {} Hz, bound {}, plant {}, robotd {}",
        cfg.member, cfg.loop_rate_hz, cfg.bind, cfg.plant, cfg.robotd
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
    let _ = receiver.join();
    let mut s = std::mem::take(&mut *summary.lock().unwrap_or_else(|e| e.into_inner()));
    s.timing = timing;
    s.accepted = counters.accepted.load(Ordering::Relaxed);
    s.rejected = counters.rejected.load(Ordering::Relaxed);
    eprintln!(
        "arm-fw: stopped after {} steps ({} plant-silent, {} set-point-timeout cycles)",
        s.steps, s.plant_silent_cycles, s.setpoint_timeout_cycles
    );
    if let Some(path) = &args.summary {
        std::fs::write(path, serde_json::to_string_pretty(&s)?)
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    }
    Ok(())
}

/// The loop thread's state.
struct Firmware {
    controller: ArmController,
    geometry: ArmGeometry,
    sensors: LatestReader<m::ArmSensors>,
    setpoints: LatestReader<m::ArmSetpoint>,
    tx: UdpSocket,
    plant: SocketAddr,
    robotd: SocketAddr,
    plant_sealer: Sealer,
    robotd_sealer: Sealer,
    member: u16,
    clock: MonotonicClock,
    plant_timeout_ns: u64,
    setpoint_timeout_ns: u64,
    state_every: u64,
    last_step_ns: Option<u64>,
    last_cmd: Option<m::ArmCmd>,
    last_report: Option<ArmReport>,
    summary: Arc<Mutex<Summary>>,
}

/// What the arm does while its robotd is silent: force control at the set point's squeeze
/// (f_des in force mode, the preload otherwise), so the object stays squeezed while the
/// platforms brake on their own (the motor watchdog) and drift apart or together by
/// centimetres, which the stiffness law would turn into a lost or crushing grip. A passive set
/// point stays passive.
fn hold_squeeze(sp: &ArmSetpoint) -> ArmSetpoint {
    let squeeze = match sp.mode {
        ArmMode::Force => sp.f_des,
        ArmMode::Stiffness => sp.preload,
        ArmMode::Passive => return *sp,
    };
    ArmSetpoint {
        mode: ArmMode::Force,
        f_des: squeeze,
        ..*sp
    }
}

impl Firmware {
    fn tick(&mut self, index: u64, woke_ns: u64) -> Control {
        let now = self.clock.now_ns();
        let sp_sample = self.setpoints.latest();
        let sp_stale = sp_sample.is_none_or(|s| s.age_ns(now) > self.setpoint_timeout_ns);
        // Before the first set point: passive (hold and report). After: the newest one; when
        // it is stale, its squeeze under force control (see the module docs).
        let sp = sp_sample.map_or(ArmSetpoint::passive(&self.geometry), |s| {
            let sp = wire::setpoint_from_wire(&s.value);
            if sp_stale { hold_squeeze(&sp) } else { sp }
        });
        let fresh = self
            .sensors
            .latest()
            .filter(|s| s.age_ns(now) <= self.plant_timeout_ns);
        let mut plant_silent = false;
        match fresh {
            Some(s) => {
                let sensors = ArmSensors {
                    actuator_pos: s.value.positions.map(f64::from),
                    spring_deflection: s.value.deflections.map(f64::from),
                };
                // dt from the loop's own wake times; the first step uses one nominal period.
                let dt = self
                    .last_step_ns
                    .map_or(0.002, |t| woke_ns.saturating_sub(t) as f64 * 1e-9);
                self.last_step_ns = Some(woke_ns);
                let (cmd, rep) = self.controller.step(dt, &sensors, &sp);
                self.last_cmd = Some(m::ArmCmd {
                    positions: cmd.actuator_pos.map(|v| v as f32),
                });
                self.last_report = Some(rep);
            }
            None => {
                // Plant silent: hold; the core sees a long dt on the next fresh step and holds
                // once more, so it never extrapolates over the gap.
                plant_silent = true;
            }
        }
        if let Some(cmd) = self.last_cmd {
            link::send(
                &self.tx,
                &mut self.plant_sealer,
                now,
                PLANT_ID,
                &cmd.into(),
                self.plant,
            );
        }
        if index.is_multiple_of(self.state_every) {
            let mut st = self.last_report.as_ref().map_or(
                m::ArmState {
                    pose: wire::pose_to_wire(self.geometry.home),
                    wrench: m::Wrench::default(),
                    mode: m::ArmMode::Passive,
                    faults: m::ArmFaults::empty(),
                },
                wire::state_to_wire,
            );
            if plant_silent {
                st.faults.insert(m::ArmFaults::SENSOR);
            }
            if sp_stale && sp_sample.is_some() {
                st.faults.insert(m::ArmFaults::SETPOINT_TIMEOUT);
            }
            link::send(
                &self.tx,
                &mut self.robotd_sealer,
                now,
                self.member,
                &st.into(),
                self.robotd,
            );
        }
        {
            let mut s = self.summary.lock().unwrap_or_else(|e| e.into_inner());
            s.steps += u64::from(!plant_silent);
            s.plant_silent_cycles += u64::from(plant_silent);
            s.setpoint_timeout_cycles += u64::from(sp_stale && sp_sample.is_some());
            s.safe_hold_cycles += u64::from(
                !plant_silent
                    && self
                        .last_report
                        .as_ref()
                        .is_some_and(|r| r.flags.contains(ArmFlags::SAFE_HOLD)),
            );
        }
        Control::Continue
    }
}
