//! `palanquin`: the user's front door.
//!
//! - `palanquin sim SCENARIO.toml [--seed N] [--seeds N] [--out DIR] [--record]` runs a scenario of the
//!   paper in simulation and writes `summary.json`, CSV series and `report.html`.
//! - `palanquin results SCENARIO.toml... [--seeds N]` prints README's results table (medians
//!   over the seeds).
//! - `palanquin run SCENARIO.toml [--out DIR] [--via-netsim] [--rt] [--load N]` runs it as
//!   real daemons on loopback and writes the same report plus the timing of every loop.
//! - `palanquin replay RECORDING --sim [--set KEY=VALUE ...] [--out DIR]`: the what-if, the
//!   recorded team re-run in the simulator over the recorded network, compared with the
//!   original (`palanquin_cli::whatif`).
//! - `palanquin bench [--load N] [--rt]` measures loop wake latency against cyclictest and
//!   bus latency against bare UDP.
//! - `palanquin export SCENARIO.toml [--out DIR] [--host NAME=IP ...]` writes every daemon's
//!   configuration and a start script for separate machines; `--compose DIR` writes the same
//!   for containers, with a compose file.
//! - `palanquin image build [--bin-dir DIR] [--tag TAG]` builds the team's one image
//!   (`FROM scratch`, the project's binaries); `palanquin supervise GROUP` and `palanquin
//!   health GROUP` are its supervisor and health check.
//!
//! Output folders default to `runs/` (ignored by git): `runs/NAME` (sim), `runs/NAME-run`
//! (run), `runs/NAME-export` (export), NAME the scenario file's stem.

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use palanquin_cli::{deploy, run, scenario, sim, team};
use palanquin_report::report;
use std::io::IsTerminal as _;
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "palanquin",
    version,
    about = "Cooperating mobile manipulators after Sugar & Kumar (2002)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario in simulation (one process, lock-step, deterministic).
    Sim {
        /// The scenario file (see scenarios/).
        scenario: PathBuf,
        /// Seed of the run (default: the scenario's `sim.seed`).
        #[arg(long)]
        seed: Option<u64>,
        /// Run this many seeds (seed, seed+1, ...) and print the success rate and the spread of
        /// each metric; each run's files go to OUT/seed-N/.
        #[arg(long, default_value_t = 1)]
        seeds: u64,
        /// Output folder (default: runs/<scenario file stem>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// Record the run into OUT/recording.mcap (with --seeds, one per seed folder): every
        /// bus datagram, every robot tick, ground truth, a Foxglove scene, the events, and the
        /// scenario itself (what `palanquin replay REC --sim` re-runs).
        #[arg(long)]
        record: bool,
    },
    /// Run scenarios in simulation over many seeds and print the results table (Markdown, as
    /// in README: success, distance carried, the active arm's deviation from home and its
    /// squeeze error, medians over the seeds). Writes no files.
    Results {
        /// The scenario files.
        #[arg(required = true)]
        scenarios: Vec<PathBuf>,
        /// Seeds per scenario (its `sim.seed`, +1, ...).
        #[arg(long, default_value_t = 20)]
        seeds: u64,
    },
    /// Run a scenario as real daemons (plant, arm-fw, robotd, netsim) on loopback.
    #[command(
        long_about = "Starts every daemon of the scenario as a child process on \
loopback (ports from --base-port, see `palanquin export --help`), collects the plant's ground \
truth and each robot's controller state from their telemetry, and writes the same report as \
`sim` (summary.json, CSV, report.html) plus run.json (processes, exit statuses, stop timing) \
and the timing of every daemon's loop. Ends when every robotd has exited (after the team \
stops and is at rest), at the scenario's duration plus 30 s, or on Ctrl-C / SIGTERM; then it \
stops the other daemons (SIGTERM, SIGKILL after 5 s) and still writes the report. Exit code \
0 when the run succeeded, 1 when it did not, 2 on an error."
    )]
    Run {
        /// The scenario file (see scenarios/).
        scenario: PathBuf,
        /// Output folder (default: runs/<scenario file stem>-run).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Seed of the run (default: the scenario's `sim.seed`).
        #[arg(long)]
        seed: Option<u64>,
        /// Put netsim on every team-bus link, impaired as the scenario's `[network]` says
        /// (links without an entry: its `[bus]` latency, jitter and loss).
        #[arg(long)]
        via_netsim: bool,
        /// Replace the scenario's `[network]` with this file's (a TOML file with a
        /// `[network]` table, as in a scenario); implies --via-netsim.
        #[arg(long, value_name = "FILE")]
        network: Option<PathBuf>,
        /// SCHED_FIFO at this priority and locked memory for every daemon's loop (refusals
        /// are reported in each log and in the timing, never fatal).
        #[arg(long, value_name = "PRIO", num_args = 0..=1, default_missing_value = "80")]
        rt: Option<u8>,
        /// Run N CPU-bound load workers beside the team (control timing under load).
        #[arg(long, value_name = "N", default_value_t = 0)]
        load: usize,
        /// Send every team-bus broadcast once to this IPv4 multicast group (ADDR:PORT, e.g.
        /// 239.255.77.1:7900) instead of once per peer (default: unicast fan-out).
        #[arg(long, value_name = "GROUP:PORT")]
        multicast: Option<std::net::SocketAddrV4>,
        /// First port of the daemons' port block.
        #[arg(long, value_name = "PORT", default_value_t = 7000)]
        base_port: u16,
        /// Where the daemons' binaries are (default: beside this executable, else PATH).
        #[arg(long, value_name = "DIR")]
        bin_dir: Option<PathBuf>,
        /// Every host group in its own container (the compose file of `export --compose`, on
        /// private networks made for the run); every container and network is removed at the
        /// end, also on Ctrl-C / SIGTERM. Needs Docker and the image (`palanquin image build`).
        #[arg(long)]
        containers: bool,
        /// The image, with --containers.
        #[arg(long, value_name = "TAG", default_value = palanquin_cli::image::TAG)]
        image: String,
        /// The compose project (prefix of the containers' and networks' names), with
        /// --containers (default: palanquin-<pid>).
        #[arg(long, value_name = "NAME")]
        project: Option<String>,
        /// Serve the run live over the Foxglove WebSocket protocol on 127.0.0.1:PORT (default
        /// 8765): open it in Foxglove (Open connection -> Foxglove WebSocket) with
        /// docs/foxglove/palanquin-layout.json.
        #[arg(long, value_name = "PORT", num_args = 0..=1, default_missing_value = "8765")]
        live: Option<u16>,
        /// No progress line.
        #[arg(long)]
        quiet: bool,
        /// Do not record the run (by default every robotd records its part, merged at the end
        /// into OUT/recording.mcap for `palanquin replay` and Foxglove).
        #[arg(long)]
        no_record: bool,
    },
    /// Replay a recording: every recorded robot's inputs, in their recorded order and times,
    /// through a fresh runtime and core, each output checked byte for byte against the
    /// recording. Exit 1 at the first divergence (printed: time, daemon, message, field).
    Replay {
        /// The recording (`OUT/recording.mcap` of `palanquin run`).
        recording: PathBuf,
        /// Only this robot (its name, e.g. A).
        #[arg(long, value_name = "NAME")]
        daemon: Option<String>,
        /// The team key (default: team.key beside the recording).
        #[arg(long, value_name = "FILE")]
        key: Option<PathBuf>,
        /// The what-if instead: re-run the recorded scenario in the simulator at the recorded
        /// seed, every bus datagram meeting its recorded fate (lost, or delivered after its
        /// recorded delay); writes the usual report and whatif.json (the metrics that differ
        /// from the summary.json beside the recording). Needs the recorded scenario, which
        /// `palanquin sim --record` and `palanquin run` record.
        #[arg(long, conflicts_with_all = ["daemon", "key"])]
        sim: bool,
        /// With --sim: change one value of the recorded scenario (dotted path into its TOML,
        /// e.g. sim.bus_rate_hz=25, members.B.look_ahead_gain=2.0; repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE", requires = "sim")]
        sets: Vec<String>,
        /// With --sim: the what-if's report folder (default: <recording's folder>/whatif).
        #[arg(long, requires = "sim")]
        out: Option<PathBuf>,
    },
    /// The team's container image.
    #[command(subcommand)]
    Image(ImageCommand),
    /// Run a host group's daemons in a container (the image's supervisor; no shell needed):
    /// starts them in order from daemons.json in --dir, logs each to NAME.log, keeps
    /// GROUP.state.json, forwards SIGTERM/SIGINT and exits with the group's last daemon.
    Supervise {
        /// The host group: plant, netsim or a robot's name.
        group: String,
        /// The team folder.
        #[arg(long, default_value = ".")]
        dir: PathBuf,
        /// Where the daemons' binaries are (default: beside this executable, else PATH).
        #[arg(long, value_name = "DIR")]
        bin_dir: Option<PathBuf>,
    },
    /// A host group's health (a container's health check): exit 0 when every daemon of the
    /// group has said it runs and none has exited, 1 otherwise (who is not, on stderr).
    Health {
        /// The host group.
        group: String,
        /// The team folder.
        #[arg(long, default_value = ".")]
        dir: PathBuf,
    },
    /// Measure control timing and bus latency against cyclictest and bare UDP, idle and
    /// under load.
    #[command(
        long_about = "Measures, in one go on this machine: the wake latency of the \
daemons' real-time loop (palanquin-rt, the code every daemon runs) against cyclictest (Debian \
rt-tests) at the same period, policy and priority; and the team bus's one-way latency (round \
trip / 2) through the sealed, verified link layer against a bare UDP ping-pong of the same \
574-byte size; each idle and under --load N CPU-bound workers, ours and the baseline \
alternating in rounds. Prints the percentiles and the ratios ours / baseline."
    )]
    Bench(palanquin_bench::args::BenchArgs),
    /// Write every daemon's configuration and a start script, for separate machines.
    #[command(
        long_about = "Writes into --out (default runs/NAME-export): world.toml, plant.toml, \
arm-fw-NAME.toml, robotd-NAME.toml (netsim.toml with --netsim-host), a fresh team.key (mode \
0600: copy it to every machine over a secure channel) and start.sh. On each machine run \
`./start.sh GROUP` (GROUP: plant, netsim, or a robot's name; `all` for one machine), the \
plant first. Binaries come from the folder $PALANQUIN_BIN (a relative one from the directory \
start.sh is called from) or PATH; start.sh names a missing one and exits 2 before it starts \
anything. Ports from --base-port B (default 7000): B telemetry collector; member n of N: \
B + k S + n with S = 10 (N / 10 + 1) and k = 1 plant locomotion, 2 plant arm port, 3 robotd \
team bus, 4 robotd hardware port, 5 arm-fw, 6 netsim's port for the bus datagrams to n \
(README, \"Ports\"). --multicast GROUP:PORT sends every team-bus broadcast once to the group \
(incompatible with --netsim-host: a group's datagrams do not pass netsim)."
    )]
    Export {
        /// The scenario file.
        scenario: PathBuf,
        /// Output folder (default: runs/<scenario file stem>-export).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Host of a group: `plant=10.0.0.1`, `A=10.0.0.2` (robot groups by the robot's name);
        /// groups not given run on 127.0.0.1.
        #[arg(long = "host", value_name = "GROUP=IP")]
        hosts: Vec<String>,
        /// Send telemetry (plant truth, robot state) to this host's collector port.
        #[arg(long, value_name = "IP")]
        collector: Option<std::net::IpAddr>,
        /// Run netsim on this host on the team bus.
        #[arg(long, value_name = "IP")]
        netsim_host: Option<std::net::IpAddr>,
        /// Bind 0.0.0.0 instead of each host's address (containers behind NAT).
        #[arg(long)]
        bind_any: bool,
        /// Seed (the world's random parts; default: the scenario's).
        #[arg(long)]
        seed: Option<u64>,
        /// First port of the port block.
        #[arg(long, value_name = "PORT", default_value_t = 7000)]
        base_port: u16,
        /// `--rt PRIO` in every daemon's command line.
        #[arg(long, value_name = "PRIO")]
        rt: Option<u8>,
        /// Send every team-bus broadcast once to this IPv4 multicast group (ADDR:PORT);
        /// each robot joins it on its host's address (default: unicast fan-out).
        #[arg(long, value_name = "GROUP:PORT")]
        multicast: Option<std::net::SocketAddrV4>,
        /// Write the team for containers into DIR instead: the same files laid out for one
        /// container per host group, daemons.json and docker-compose.yml (run it with
        /// `docker-compose -f DIR/docker-compose.yml up`; README, "Containers").
        #[arg(long, value_name = "DIR", conflicts_with_all = ["out", "hosts", "collector", "netsim_host", "bind_any", "multicast"])]
        compose: Option<PathBuf>,
        /// With --compose: netsim as its own container on the team bus.
        #[arg(long, requires = "compose")]
        netsim: bool,
        /// With --compose: the first of the three /24 networks (bus, hardware, telemetry).
        #[arg(
            long,
            value_name = "A.B.C.0",
            default_value = "10.79.1.0",
            requires = "compose"
        )]
        subnets: std::net::Ipv4Addr,
        /// With --compose: the image.
        #[arg(long, value_name = "TAG", default_value = palanquin_cli::image::TAG, requires = "compose")]
        image: String,
        /// With --compose: the project (prefix of the containers' and networks' names;
        /// default palanquin-<scenario file stem>).
        #[arg(long, value_name = "NAME", requires = "compose")]
        project: Option<String>,
    },
}

#[derive(Subcommand)]
enum ImageCommand {
    /// Build the image from the project's binaries (FROM scratch, nothing pulled; a
    /// dynamically linked binary brings its loader and libraries from this machine).
    Build {
        /// The binaries' folder (default: beside this executable).
        #[arg(long, value_name = "DIR")]
        bin_dir: Option<PathBuf>,
        /// The image's tag.
        #[arg(long, value_name = "TAG", default_value = palanquin_cli::image::TAG)]
        tag: String,
    },
}

/// Progress written to a file or pipe: a line at most this often, s.
const PROGRESS_LINE_S: f64 = 2.0;

fn main() {
    match real_main() {
        Ok(true) => {}
        Ok(false) => std::process::exit(1),
        Err(e) => {
            eprintln!("palanquin: error: {e:#}");
            std::process::exit(2);
        }
    }
}

fn stem(path: &std::path::Path) -> String {
    path.file_stem()
        .map_or("run".into(), |s| s.to_string_lossy().into_owned())
}

/// `palanquin export --compose DIR`: the container layout's files, the team key, daemons.json
/// and docker-compose.yml.
#[allow(clippy::too_many_arguments)]
fn export_compose(
    scn: &scenario::Scenario,
    dir: &std::path::Path,
    seed: Option<u64>,
    base_port: u16,
    rt: Option<u8>,
    netsim: bool,
    subnets: std::net::Ipv4Addr,
    image: String,
    project: String,
) -> Result<bool> {
    use palanquin_cli::{compose, containers};
    let seed = seed.unwrap_or(scn.sim.seed);
    let team = team::build(scn, seed)?;
    let nets = compose::Nets::from_first(subnets)?;
    let mut layout = compose::layout(base_port, team.members.len(), &nets, netsim)?;
    layout.rt = rt;
    let d = deploy::plan(scn, &team, seed, &layout)?;
    d.write(dir)
        .with_context(|| format!("writing into {}", dir.display()))?;
    let key = dir.join("team.key");
    if !key.exists() {
        palanquin_proto::TeamKey::write_new(&key, &deploy::fresh_key())
            .with_context(|| format!("{}", key.display()))?;
    }
    containers::write_daemons(dir, &d)?;
    let user = containers::hand_over(dir)?;
    let names: Vec<String> = team.members.iter().map(|m| m.name.clone()).collect();
    let file = compose::file(
        &d,
        &names,
        &nets,
        &compose::Options {
            image,
            project: project.clone(),
            user,
            rt: rt.is_some(),
        },
    )?;
    let path = dir.join(compose::FILE);
    std::fs::write(&path, compose::text(&file)).with_context(|| format!("{}", path.display()))?;
    println!(
        "wrote {} files, daemons.json and {} into {}; start the team with: docker-compose -f {} -p {project} up",
        d.files.len() + 1,
        compose::FILE,
        dir.display(),
        path.display()
    );
    Ok(true)
}

fn real_main() -> Result<bool> {
    let cli = Cli::parse();
    match cli.command {
        Command::Image(ImageCommand::Build { bin_dir, tag }) => {
            let bin_dir = match bin_dir {
                Some(d) => d,
                None => std::env::current_exe()?
                    .parent()
                    .context("the folder of this executable")?
                    .to_path_buf(),
            };
            let b = palanquin_cli::image::build(&bin_dir, &tag)?;
            println!(
                "built {} from {} ({} files): {:.1} MB in {:.1} s",
                b.tag,
                bin_dir.display(),
                b.files,
                b.size_bytes as f64 / 1e6,
                b.seconds
            );
            Ok(true)
        }
        Command::Replay {
            recording,
            sim: true,
            sets,
            out,
            ..
        } => {
            let w = palanquin_cli::whatif::run(&recording, &sets, out.as_deref())?;
            println!("{}", palanquin_cli::whatif::table(&w));
            println!(
                "what-if of {} at seed {} ({} datagrams delivered, {} lost as recorded): {}; report: {}",
                recording.display(),
                w.seed,
                w.schedule.0,
                w.schedule.1,
                if w.success { "succeeded" } else { "failed" },
                w.out.join("report.html").display()
            );
            Ok(w.success)
        }
        Command::Replay {
            recording,
            daemon,
            key,
            ..
        } => {
            let started = std::time::Instant::now();
            let (rec, replays) =
                palanquin_cli::replay::run(&recording, daemon.as_deref(), key.as_deref())?;
            print!("{}", palanquin_cli::replay::report(&rec, &replays));
            let recorded_s =
                rec.messages()
                    .last()
                    .map_or(0, |m| m.t_ns)
                    .saturating_sub(palanquin_cli::replay::origin_ns(&rec)) as f64
                    * 1e-9;
            let wall = started.elapsed().as_secs_f64();
            println!(
                "replayed {recorded_s:.1} s of recording in {wall:.2} s ({:.0}x)",
                recorded_s / wall.max(1e-9)
            );
            Ok(replays.iter().all(|r| r.result.is_ok()))
        }
        Command::Supervise {
            group,
            dir,
            bin_dir,
        } => {
            let code = palanquin_cli::supervise::supervise(&dir, &group, bin_dir.as_deref())?;
            std::process::exit(code);
        }
        Command::Health { group, dir } => {
            if let Err(e) = palanquin_cli::supervise::health(&dir, &group) {
                eprintln!("{e:#}");
                return Ok(false);
            }
            Ok(true)
        }
        Command::Bench(args) => {
            palanquin_bench::args::run_from_args(&args)?;
            Ok(true)
        }
        Command::Run {
            scenario: path,
            out,
            seed,
            via_netsim,
            network,
            rt,
            load,
            base_port,
            bin_dir,
            quiet,
            multicast,
            containers,
            image,
            project,
            no_record,
            live,
        } => {
            let mut scn = scenario::load(&path)?;
            let mut via_netsim = via_netsim;
            if let Some(f) = &network {
                let text = std::fs::read_to_string(f)
                    .with_context(|| format!("{}: cannot read", f.display()))?;
                scn.network = Some(
                    palanquin_netsim::NetworkConfig::from_toml_str(&text)
                        .map_err(|e| anyhow::anyhow!("{}: {e}", f.display()))?,
                );
                via_netsim = true;
            }
            let out =
                out.unwrap_or_else(|| PathBuf::from("runs").join(format!("{}-run", stem(&path))));
            let opts = run::RunOptions {
                out: out.clone(),
                seed: seed.unwrap_or(scn.sim.seed),
                via_netsim,
                rt,
                load,
                base_port,
                bin_dir,
                multicast,
                containers: containers.then(|| run::ContainerOptions {
                    image,
                    project: project.unwrap_or_else(|| format!("palanquin-{}", std::process::id())),
                }),
                record: !no_record,
                scenario_file: Some(path.clone()),
                live,
            };
            let name = stem(&path);
            // On a terminal one line rewritten in place; into a file or pipe, plain lines at
            // most every PROGRESS_LINE_S, and the last one.
            let terminal = std::io::stderr().is_terminal();
            let mut printed_at: Option<std::time::Instant> = None;
            let mut pending: Option<String> = None;
            let result = run::run(&scn, &opts, &mut |p| {
                if quiet {
                    return;
                }
                let line = format!("{name} {}", p.line());
                if terminal {
                    // Padded so that a shorter line wipes a longer one it overwrites.
                    eprint!("\r{line:<80}");
                } else if printed_at.is_none_or(|at| at.elapsed().as_secs_f64() >= PROGRESS_LINE_S)
                {
                    eprintln!("{line}");
                    printed_at = Some(std::time::Instant::now());
                    pending = None;
                } else {
                    pending = Some(line);
                }
            })?;
            if !quiet {
                if terminal {
                    eprintln!();
                } else if let Some(line) = pending {
                    eprintln!("{line}");
                }
            }
            let rec = &result.record;
            report::write_run(&out, rec)
                .with_context(|| format!("writing the report to {}", out.display()))?;
            println!("{}", report::terminal_table(&rec.summary));
            println!("{}", run::timing_table(&rec.timing));
            println!(
                "ran {:.1} s of plant time ({}); report: {}",
                rec.summary.duration_s,
                result.file.ended_by,
                out.join("report.html").display()
            );
            Ok(rec.summary.success)
        }
        Command::Export {
            scenario: path,
            out,
            hosts,
            collector,
            netsim_host,
            bind_any,
            seed,
            base_port,
            rt,
            multicast,
            compose,
            netsim,
            subnets,
            image,
            project,
        } => {
            let scn = scenario::load(&path)?;
            if let Some(dir) = compose {
                let project = project.unwrap_or_else(|| format!("palanquin-{}", stem(&path)));
                return export_compose(
                    &scn, &dir, seed, base_port, rt, netsim, subnets, image, project,
                );
            }
            let out = out
                .unwrap_or_else(|| PathBuf::from("runs").join(format!("{}-export", stem(&path))));
            let seed = seed.unwrap_or(scn.sim.seed);
            let team = team::build(&scn, seed)?;
            let mut layout = deploy::Layout::loopback(base_port, team.members.len());
            layout.collector_host = collector;
            layout.netsim_host = netsim_host;
            layout.bind_any = bind_any;
            layout.rt = rt;
            layout.multicast = multicast;
            for h in &hosts {
                let (group, ip) = h
                    .split_once('=')
                    .with_context(|| format!("--host {h}: expected GROUP=IP"))?;
                let ip: std::net::IpAddr = ip
                    .parse()
                    .with_context(|| format!("--host {h}: `{ip}` is not an IP address"))?;
                if group == "plant" {
                    layout.plant_host = ip;
                } else if let Some(i) = team.members.iter().position(|m| m.name == group) {
                    layout.robot_hosts[i] = ip;
                } else {
                    bail!(
                        "--host {h}: no group `{group}` (plant or a robot: {})",
                        team.members
                            .iter()
                            .map(|m| m.name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    );
                }
            }
            let d = deploy::plan(&scn, &team, seed, &layout)?;
            d.write(&out)
                .with_context(|| format!("writing into {}", out.display()))?;
            let script = out.join("start.sh");
            std::fs::write(&script, deploy::start_script(&d))
                .with_context(|| format!("{}", script.display()))?;
            let mut perm = std::fs::metadata(&script)?.permissions();
            std::os::unix::fs::PermissionsExt::set_mode(&mut perm, 0o755);
            std::fs::set_permissions(&script, perm)?;
            let key = out.join("team.key");
            if !key.exists() {
                palanquin_proto::TeamKey::write_new(&key, &deploy::fresh_key())
                    .with_context(|| format!("{}", key.display()))?;
            }
            println!(
                "wrote {} files and start.sh into {}; on each machine: ./start.sh GROUP ({}|all)",
                d.files.len() + 1,
                out.display(),
                d.groups().join("|")
            );
            Ok(true)
        }
        Command::Results { scenarios, seeds } => {
            if seeds == 0 {
                bail!("--seeds must be at least 1");
            }
            let mut table = report::results_header();
            for path in &scenarios {
                let scn = scenario::load(path)?;
                let runs = (scn.sim.seed..scn.sim.seed + seeds)
                    .map(|s| sim::run(&scn, s, &mut |_| {}).map(|r| r.summary))
                    .collect::<Result<Vec<_>, _>>()
                    .with_context(|| path.display().to_string())?;
                table += &report::results_row(&stem(path), &runs);
                table.push('\n');
            }
            print!("{table}");
            Ok(true)
        }
        Command::Sim {
            scenario: path,
            seed,
            seeds,
            out,
            quiet,
            record,
        } => {
            let (scn, text) = scenario::load_with_text(&path)?;
            // Absolute, so that a what-if finds the world file from any folder.
            let source = sim::Source {
                text,
                path: std::fs::canonicalize(&path).unwrap_or_else(|_| path.clone()),
            };
            if seeds == 0 {
                bail!("--seeds must be at least 1");
            }
            let stem = path
                .file_stem()
                .map_or("run".into(), |s| s.to_string_lossy().into_owned());
            let out = out.unwrap_or_else(|| PathBuf::from("runs").join(&stem));
            let first = seed.unwrap_or(scn.sim.seed);
            let mut summaries = Vec::new();
            for s in first..first + seeds {
                let bar = if quiet {
                    ProgressBar::hidden()
                } else {
                    let b = ProgressBar::new(1000);
                    b.set_style(
                        ProgressStyle::with_template(
                            "{prefix} [{bar:40}] {percent:>3}% sim time, {elapsed} wall",
                        )
                        .context("progress template")?
                        .progress_chars("=> "),
                    );
                    b.set_prefix(format!("{stem} seed {s}"));
                    b
                };
                let dir = if seeds == 1 {
                    out.clone()
                } else {
                    out.join(format!("seed-{s}"))
                };
                let mut on_progress = |f: f64| bar.set_position((f * 1000.0) as u64);
                let rec = if record {
                    std::fs::create_dir_all(&dir)
                        .with_context(|| format!("creating {}", dir.display()))?;
                    let file = dir.join("recording.mcap");
                    sim::run_recorded(&scn, &source, s, &file, None, &mut on_progress)
                        .with_context(|| format!("recording into {}", file.display()))?
                } else {
                    sim::run(&scn, s, &mut on_progress)?
                };
                bar.finish_and_clear();
                report::write_run(&dir, &rec)
                    .with_context(|| format!("writing the report to {}", dir.display()))?;
                if seeds == 1 {
                    println!("{}", report::terminal_table(&rec.summary));
                    println!(
                        "simulated {:.1} s in {:.2} s of wall time ({:.0}x real time); report: {}",
                        rec.summary.duration_s,
                        rec.summary.wall_s,
                        rec.summary.duration_s / rec.summary.wall_s.max(1e-9),
                        dir.join("report.html").display()
                    );
                }
                summaries.push(rec.summary);
            }
            if seeds > 1 {
                println!("{}", report::seeds_table(&summaries));
                if summaries
                    .iter()
                    .any(|s| s.robots.len() > report::SEEDS_TABLE_MEMBERS)
                {
                    // A large team's table shows each seed's worst member; every member's
                    // figures go beside the reports.
                    let full = out.join("seeds.txt");
                    std::fs::write(&full, report::seeds_table_full(&summaries))
                        .with_context(|| format!("writing {}", full.display()))?;
                    println!("every member over the seeds: {}", full.display());
                }
                println!("reports: {}/seed-*/report.html", out.display());
            }
            // As `run`: 1 unless every run succeeded (2 is left for errors).
            Ok(summaries.iter().all(|s| s.success))
        }
    }
}
