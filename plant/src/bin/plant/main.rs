//! `plant`: the physical world of a palanquin team as a real-time daemon.
//!
//! Runs the [`World`](palanquin_plant::World) of a world file in real time at its physics rate
//! on a dedicated real-time loop thread (palanquin-rt: absolute CLOCK_MONOTONIC deadlines,
//! `--rt` for SCHED_FIFO) and serves each robot's hardware ports: locomotion (DriveCmd in;
//! Odometry and RangeScan out), arm (ArmCmd in; ArmSensors out), ground truth as Telemetry.
//!
//! What a run does and guarantees lives in the library, [`palanquin_plant::daemon::run_on`],
//! so in-process tests reach it; this binary parses flags and the two files, binds the ports,
//! waits for SIGINT / SIGTERM / `--duration` on the daemon's IO runtime (thread `plant-io`, its
//! receivers `rx-{robot}-loco` / `rx-{robot}-arm` beside it, or with `--io tasks` tasks on it;
//! setting the daemon's shutdown flag) and writes `--summary` (JSON: plant time, failures, loop
//! timing). A physics error exits with code 2 after writing the summary.

use palanquin_plant::daemon::{self, PlantDaemonConfig, Sockets, check_world, load_toml};
use palanquin_proto::link::Receivers;
use palanquin_proto::link::endpoint as link;

use clap::Parser;
use palanquin_plant::WorldConfig;
use palanquin_rt::RtRequest;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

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
Motor controller: between DriveCmds it follows the command's drive schedule (the twists its robotd plans ahead); a command older than its timeout_ns (never less than the world's platform.watchdog_timeout) fades with the team's time-scaling over platform.watchdog_stop_s.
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
    /// Where the ports' receivers run: `threads` (one std thread per port) or `tasks` (tasks of
    /// the IO runtime; `palanquin bench` compares them).
    #[arg(long, value_name = "SHAPE", default_value_t = Receivers::Threads)]
    io: Receivers,
    /// Write a JSON summary (plant time, failures, loop timing) here on exit.
    #[arg(long, value_name = "FILE")]
    summary: Option<PathBuf>,
}

fn main() {
    if let Err(e) = run() {
        eprintln!("plant: error: {e:#}");
        std::process::exit(2);
    }
}

fn run() -> anyhow::Result<()> {
    let args = Args::parse();
    let world: WorldConfig = load_toml(&args.world)?;
    let in_world = |e: &dyn std::fmt::Display| anyhow::anyhow!("{}: {e}", args.world.display());
    world.validate().map_err(|e| in_world(&e))?;
    let mut cfg = PlantDaemonConfig::load(&args.config, &world)?;
    if let Some(t) = args.telemetry {
        cfg.telemetry = Some(t);
    }
    link::check_duration(args.duration).map_err(anyhow::Error::msg)?;
    let key = link::team_key(&args.config, &cfg.key_file, args.key.as_deref())
        .map_err(anyhow::Error::msg)?;
    check_world(&world).map_err(|e| in_world(&e))?;
    let sockets = Sockets::bind(&cfg)?;
    let rt = args.rt.map_or(RtRequest::default(), RtRequest::fifo);
    let shutdown = Arc::new(AtomicBool::new(false));
    let io = daemon::io_runtime(&rt, args.io)?;
    io.shutdown_on_signals(args.duration, shutdown.clone())?;
    let s = daemon::run_on(io, &cfg, world, key, sockets, rt, &shutdown)?;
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
