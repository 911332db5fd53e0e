//! `robotd`: one robot's locomotion computer as a daemon.
//!
//! The daemon's body is [`palanquin_robot::daemon::run_on`] (the robot runtime on a real-time
//! loop between the sockets); this binary parses the flags and the file, binds the sockets,
//! and waits for SIGINT / SIGTERM or `--duration` on the daemon's IO runtime (thread
//! `robotd-io`; its receivers `rx-bus` and `rx-hw` beside it, or with `--io tasks` tasks on it),
//! which set the daemon's shutdown flag.
//!
//! Tasks: the file's `mission`, then each `[[mission.then]]` in order. The leader starts the
//! next task once the team is at rest after `TaskComplete`; a robot whose file gives it a
//! place only in a later task starts on standby and asks to join (see `palanquin_robot::core`).
//!
//! Safe behaviour (the runtime's rules, `palanquin_robot::runtime`): before the first Odometry
//! nothing is driven (the plant's motor watchdog keeps the platform braked); Odometry older
//! than `plant.odometry_timeout_ns` drives zero; an ArmState older than
//! `arm_fw.state_timeout_ns` is withheld from the core, which then stops the team.
//!
//! Clocks: `--clock-offset-s` and `--clock-drift-ppm` shift this daemon's clock as a machine
//! booted at another time with a drifting oscillator would (for tests of the offset estimates).
//!
//! Start: while the task's other members, the plant or the arm-fw are silent, stderr says who
//! and what the sockets refused every few seconds ("bus: no valid datagram from member 1
//! (127.0.0.1:7201) yet; 999 datagrams from 127.0.0.1:7201 failed the MAC: wrong team key?");
//! `--start-deadline-s` ends the wait (exit 1). `--floors` keeps the newest incarnation of
//! each sender across restarts, so a replay of an earlier run is refused after a reboot.
//!
//! Exit (after `exit_after_stop_s` at rest): when this robot's last task completed (exit 0),
//! or when the team stopped for another reason (1); 2 on a configuration or start-up error;
//! SIGINT/SIGTERM stop it (exit 1 unless its last task completed).

use clap::Parser;
use palanquin_proto::link::Receivers;
use palanquin_proto::link::endpoint as link;
use palanquin_robot::config::RobotdConfig;
use palanquin_robot::daemon::{self, Options, Sockets};
use palanquin_robot::recorder::RecordTo;
use palanquin_robot::runtime::RobotClock;
use palanquin_rt::RtRequest;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// The daemon file's layout, for `--help`.
const ROBOTD_CONFIG_HELP: &str = "\
Daemon file (--config), palanquin_robot::config::RobotdConfig:
  id = 2                        # member id, 1..=255
  team = 1                      # (default 1)
  key_file = \"team.key\"         # 64 hex digits, mode 0600; relative to this file
  control_rate_hz = 100         # (default 100)
  detects_obstacles = true      # search range scans for obstacles (default false)
  exit_after_stop_s = 1.0       # after a stop and at rest, linger then exit (<0: never)
  [bus]
  bind = \"0.0.0.0:7202\"         # team bus socket
  rate_hz = 50                  # (default 50; at most control_rate_hz)
  peers = [{ id = 1, addr = \"192.0.2.1:7201\" }]   # every other member
  [plant]
  bind = \"0.0.0.0:7212\"         # hardware socket: Odometry, RangeScan, ArmState in
  locomotion = \"192.0.2.9:7102\"  # the plant's locomotion port: DriveCmd out
  drive_timeout_ns = 250000000  # shortest DriveCmd watchdog time
  odometry_timeout_ns = 200000000   # older odometry: drive zero
  [arm_fw]                      # only for the member with the active arm
  addr = \"127.0.0.1:7301\"       # ArmSetpoint out
  state_timeout_ns = 100000000  # older ArmState is withheld from the core
  [robot]                       # the core's RobotConfig without id (follower, planner, ...)
  [mission]                     # the task: task_id, initial_leader, members, start, waypoints
  [[mission.then]]              # optional further tasks, same keys; members = that task's places.
                                # No place in the current task but one later: standby, Join;
                                # no place in the next task: Leave after the current one.
RobotdConfig implements From for the core types: tests/tests/robotd.rs writes complete files.";

#[derive(Parser, Debug)]
#[command(
    name = "robotd",
    about = "One robot of a palanquin team: leader/follower core on the team bus, its platform and arm",
    long_about = "Runs the robot core at control_rate_hz against the plant's locomotion port and \
the robot's arm-fw, and talks to the other robots on the team bus (unicast fan-out at \
bus.rate_hz). Every datagram is sealed and verified with the team key. Ids: this robot is its \
member id n on every link, its arm-fw 256+n, the plant 512. Exit code 0: task complete; 1: the \
team stopped for another reason; 2: configuration or start-up error.",
    after_long_help = ROBOTD_CONFIG_HELP
)]
struct Args {
    /// Daemon file (TOML): id, team, key_file, bus (bind, peers, rate), plant, arm_fw, robot
    /// parameters, mission.
    #[arg(long, value_name = "FILE")]
    config: PathBuf,
    /// Team key file; overrides the config's key_file.
    #[arg(long, value_name = "FILE")]
    key: Option<PathBuf>,
    /// Stop after this many seconds even if the task is not done.
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Ask for SCHED_FIFO at this priority and locked memory for the control loop (refusals
    /// are reported, never fatal).
    #[arg(long, value_name = "PRIO", num_args = 0..=1, default_missing_value = "75")]
    rt: Option<u8>,
    /// Offset of this daemon's clock, s (simulates an unsynchronised machine).
    #[arg(
        long,
        value_name = "S",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    clock_offset_s: f64,
    /// Drift of this daemon's clock, ppm.
    #[arg(
        long,
        value_name = "PPM",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    clock_drift_ppm: f64,
    /// Where the sockets' receivers run: `threads` (one std thread per socket) or `tasks` (tasks
    /// of the IO runtime; `palanquin bench` compares them).
    #[arg(long, value_name = "SHAPE", default_value_t = Receivers::Threads)]
    io: Receivers,
    /// Write a JSON summary (outcome, notes, counters, rejections per socket by reason and
    /// source, loop timing) here on exit.
    #[arg(long, value_name = "FILE")]
    summary: Option<PathBuf>,
    /// Record everything this daemon receives, sends and decides into FILE (an MCAP part that
    /// `palanquin run` merges into the run's recording; `palanquin replay` checks it).
    #[arg(long, value_name = "FILE")]
    record: Option<PathBuf>,
    /// This daemon's name in the recording's topics (default: robot<ID>).
    #[arg(long, value_name = "NAME", requires = "record")]
    record_name: Option<String>,
    /// Give up (exit 1, stop_reason `StartDeadline`, the reason in the summary's
    /// `start_failure`) if the task's other members, the plant and the arm-fw have not all been
    /// heard validly within this many seconds. Default: wait as long as it takes. Either way,
    /// who is silent and what the sockets refused (e.g. a wrong team key) is said on stderr
    /// every few seconds while waiting.
    #[arg(long, value_name = "S")]
    start_deadline_s: Option<f64>,
    /// Incarnation floors file (created if missing): the newest incarnation accepted from each
    /// sender, kept across restarts of this daemon, so that a replayed capture of an earlier run
    /// is refused (old_incarnation) after a reboot. Its price: after a restart of this daemon
    /// alone, a peer that kept running is refused until it restarts too.
    #[arg(long, value_name = "FILE")]
    floors: Option<PathBuf>,
}

fn main() {
    match run() {
        Ok(true) => {}
        Ok(false) => std::process::exit(1),
        Err(e) => {
            eprintln!("robotd: error: {e:#}");
            std::process::exit(2);
        }
    }
}

fn run() -> anyhow::Result<bool> {
    let args = Args::parse();
    let text = std::fs::read_to_string(&args.config)
        .map_err(|e| anyhow::anyhow!("{}: {e}", args.config.display()))?;
    let cfg: RobotdConfig = palanquin_proto::config_file::parse_toml(&text, &args.config)?;
    cfg.validate()
        .map_err(|e| anyhow::anyhow!("{}: {e}", args.config.display()))?;
    for (flag, v) in [
        ("--clock-offset-s", args.clock_offset_s),
        ("--clock-drift-ppm", args.clock_drift_ppm),
    ] {
        if !v.is_finite() {
            anyhow::bail!("{flag} {v}: must be a finite number");
        }
    }
    link::check_duration(args.duration).map_err(anyhow::Error::msg)?;
    link::check_duration(args.start_deadline_s)
        .map_err(|e| anyhow::anyhow!("{}", e.replace("--duration", "--start-deadline-s")))?;
    let key = link::team_key(&args.config, &cfg.key_file, args.key.as_deref())
        .map_err(anyhow::Error::msg)?;
    let sockets = Sockets::bind(&cfg)?;
    let opts = Options {
        clock: RobotClock::new(args.clock_offset_s, args.clock_drift_ppm * 1e-6),
        rt: args.rt.map_or(RtRequest::default(), RtRequest::fifo),
        start_deadline: args
            .start_deadline_s
            .map(std::time::Duration::from_secs_f64),
        floors: args.floors.clone(),
        record: args.record.clone().map(|path| RecordTo {
            path,
            name: args
                .record_name
                .clone()
                .unwrap_or_else(|| format!("robot{}", cfg.id)),
            config_text: text.clone(),
        }),
        ..Options::default()
    };
    let shutdown = Arc::new(AtomicBool::new(false));
    let io = daemon::io_runtime(&opts, args.io)?;
    io.shutdown_on_signals(args.duration, shutdown.clone())?;
    let s = daemon::run_on(io, &cfg, key, sockets, opts, &shutdown)
        .map_err(|e| anyhow::anyhow!("{}: {e:#}", args.config.display()))?;
    if let Some(path) = &args.summary {
        std::fs::write(path, serde_json::to_string_pretty(&s)?)
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    }
    Ok(s.stop_reason.as_deref() == Some("TaskComplete"))
}
