//! `arm-fw`: the manipulation computer of a robot with the compliant arm, as a daemon.
//!
//! A real-time loop (default 500 Hz, palanquin-rt) ticks the arm firmware's runtime
//! ([`palanquin_arm_fw::ArmRuntime`]) with the newest ArmSensors from the plant's arm port and
//! sends the resulting ArmCmd back; it reports ArmState (pose, wrench, mode, faults) to its
//! robotd at `state_rate_hz` (default 100) and takes ArmSetpoint from it.
//!
//! Defined safe behaviour (the runtime's, documented and tested there): passive before the
//! first set point; **robotd silent** for `setpoint_timeout_s`: the last set point's squeeze held
//! under force control, ArmState carries SETPOINT_TIMEOUT; **plant silent** for
//! `plant_timeout_s`: the controller is not stepped, the last actuator command is re-sent,
//! ArmState carries SENSOR; the core itself holds on bad sensors, FK failure or singularity.
//!
//! The decisions live in the library ([`palanquin_arm_fw::runtime`]), the socket shell in
//! [`palanquin_arm_fw::daemon::run_on`]; this binary parses flags and the file, binds, waits for
//! SIGINT / SIGTERM / `--duration` on the daemon's IO runtime (thread `arm-fw-io`, its receiver
//! `rx-arm-fw` beside it or with `--io tasks` a task on it; setting the daemon's shutdown flag)
//! and writes the summary.
//!
//! Ids on the hardware links: the plant is 512, robotd is the member id `n`, this daemon
//! `256 + n` ([`palanquin_arm_fw::ids`]).

use palanquin_arm_fw::daemon::{self, ArmFwConfig};
use palanquin_proto::link::Receivers;
use palanquin_proto::link::endpoint as link;

use clap::Parser;
use palanquin_rt::RtRequest;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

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
    /// Where the socket's receiver runs: `threads` (a std thread of its own) or `tasks` (a task
    /// of the IO runtime; `palanquin bench` compares them).
    #[arg(long, value_name = "SHAPE", default_value_t = Receivers::Threads)]
    io: Receivers,
    /// Write a JSON summary (loop timing, counters, faults seen) here on exit.
    #[arg(long, value_name = "FILE")]
    summary: Option<PathBuf>,
    /// Record everything this daemon receives, sends and decides into FILE (an MCAP part that
    /// `palanquin run` merges into the run's recording; `palanquin replay` checks it).
    #[arg(long, value_name = "FILE")]
    record: Option<PathBuf>,
    /// This daemon's name in the recording's topics (default: arm-fw-<MEMBER>).
    #[arg(long, value_name = "NAME", requires = "record")]
    record_name: Option<String>,
}

fn main() {
    if let Err(e) = run() {
        eprintln!("arm-fw: error: {e:#}");
        std::process::exit(2);
    }
}

fn run() -> anyhow::Result<()> {
    let args = Args::parse();
    let text = std::fs::read_to_string(&args.config)
        .map_err(|e| anyhow::anyhow!("{}: {e}", args.config.display()))?;
    let cfg: ArmFwConfig = palanquin_proto::config_file::parse_toml(&text, &args.config)?;
    cfg.validate(&args.config)?;
    link::check_duration(args.duration).map_err(anyhow::Error::msg)?;
    let key = link::team_key(&args.config, &cfg.key_file, args.key.as_deref())
        .map_err(anyhow::Error::msg)?;
    let (socket, _) = link::bind("arm-fw", cfg.bind)?;
    let rt = args.rt.map_or(RtRequest::default(), RtRequest::fifo);
    let shutdown = Arc::new(AtomicBool::new(false));
    let io = daemon::io_runtime(&rt, args.io)?;
    io.shutdown_on_signals(args.duration, shutdown.clone())?;
    let record = args.record.clone().map(|path| palanquin_record::RecordTo {
        path,
        name: args
            .record_name
            .clone()
            .unwrap_or_else(|| format!("arm-fw-{}", cfg.member)),
        config_text: text.clone(),
    });
    let s = daemon::run_recorded(io, &cfg, key, socket, rt, &shutdown, record)?;
    let c = &s.counters;
    eprintln!(
        "arm-fw: stopped after {} steps ({} plant-silent, {} set-point-timeout cycles)",
        c.steps, c.plant_silent_cycles, c.setpoint_timeout_cycles
    );
    if let Some(path) = &args.summary {
        std::fs::write(path, serde_json::to_string_pretty(&s)?)
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    }
    Ok(())
}
