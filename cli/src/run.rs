//! `palanquin run`: a scenario's team as real daemons on loopback, and the same report as `sim`.
//!
//! [`run`] lays the team out ([`deploy::plan`] on loopback, netsim on the team bus with
//! `via_netsim`), writes every configuration and a fresh team key into the output folder,
//! starts each daemon as a child process (plant and netsim first; logs as NAME.log), collects
//! the plant's ground truth and each robotd's controller state from their Telemetry, and ends
//! when every robotd has exited (a robotd exits after the team stops and it is at rest), on
//! SIGINT/SIGTERM, or at the scenario's duration plus a start-up allowance. Then it stops the
//! remaining daemons (SIGTERM, SIGKILL after [`GRACE`]), reads their summaries and writes the
//! report: `summary.json`, the CSV series and `report.html` as `sim` writes them, plus
//! `run.json` (processes, exit statuses, stop timing, every loop's timing) and a timing table.
//!
//! Children live in their own process group and get SIGTERM should `palanquin run` die
//! (PR_SET_PDEATHSIG), so no daemon outlives it. `pids.json` in the output folder names every
//! child's pid as soon as it runs (fault-injection tests kill from it).
//!
//! With [`RunOptions::containers`] every host group runs in its container instead
//! ([`crate::containers`]: the compose file of `palanquin export --compose`, on networks made
//! for the run and removed with it, whatever ends the run); the collector listens on the
//! telemetry network's gateway, the daemons write their logs and summaries into the same
//! folder (mounted in every container), and the report is the same. `containers.json` names
//! each group's container. Exit statuses come from each group's supervisor, or from Docker
//! when a container died whole (`docker kill`: SIGKILL).
//!
//! Times in the record are plant time (the plant's telemetry); a note of a core is timed by
//! the first telemetry that shows it (within one telemetry period, 20 ms by default).

use crate::deploy::{self, DaemonSpec, Deployment, Layout};
use crate::metrics::{ControlSample, Outcome, Recorder, TruthRobot};
use crate::scenario::Scenario;
use crate::team;
use crate::{compose, containers, docker};
use anyhow::{Context, bail};
use palanquin_plant::telemetry::{
    OBJECT_CHANNEL, ObjectTelemetry, ROBOT_CHANNEL_BASE, RobotTruthTelemetry,
};
use palanquin_proto::link::endpoint as link;
use palanquin_proto::link::{IoRuntime, Receivers};
use palanquin_proto::message as m;
use palanquin_proto::{MonotonicClock, RejectReport, TeamKey, Verifier, VerifierConfig};
use palanquin_report::record::{Event, LinkStats, ObjectSample, RunRecord, TimingRow};
use palanquin_robot::config::PLANT_ID;
use palanquin_robot::summary::Summary as RobotdSummary;
use palanquin_robot::telemetry::{self as robot_tel, RobotTelemetry};
use palanquin_rt::{Distribution, TimingReport};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::net::{IpAddr, Ipv4Addr};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// How long the daemons have to exit after SIGTERM before they are killed.
pub const GRACE: Duration = Duration::from_secs(5);
/// Start-up allowance on top of the scenario's duration, s.
const STARTUP_S: f64 = 20.0;
/// The collector's member id on the telemetry link.
const COLLECTOR_ID: u16 = 1000;

/// What to run and how.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Output folder (configurations, logs, summaries, report).
    pub out: PathBuf,
    /// The run's seed (world randomness, netsim streams).
    pub seed: u64,
    /// Put netsim on the team bus (the scenario's `[network]`, else its `[bus]` model).
    pub via_netsim: bool,
    /// SCHED_FIFO priority for every daemon's loop.
    pub rt: Option<u8>,
    /// CPU-bound load workers beside the team.
    pub load: usize,
    /// First port of the block (see [`deploy`]).
    pub base_port: u16,
    /// Where the daemons' binaries are (default: beside this executable, else PATH).
    pub bin_dir: Option<PathBuf>,
    /// The team bus's multicast group, if broadcasts go to one.
    pub multicast: Option<std::net::SocketAddrV4>,
    /// Every host group in its container instead of child processes (`--containers`).
    pub containers: Option<ContainerOptions>,
    /// Record the run into `OUT/recording.mcap` (`--record`, on by default).
    pub record: bool,
    /// The scenario's file, whose text the recording keeps for a what-if.
    pub scenario_file: Option<PathBuf>,
}

/// How `palanquin run --containers` runs the team.
#[derive(Clone, Debug)]
pub struct ContainerOptions {
    /// The image (`palanquin image build`).
    pub image: String,
    /// The compose project: the prefix of every container's and network's name.
    pub project: String,
}

/// One child's fate.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct ProcessOutcome {
    /// Daemon name.
    pub name: String,
    /// Its pid.
    pub pid: u32,
    /// Exit code, if it exited.
    pub code: Option<i32>,
    /// Signal that ended it, if one did.
    pub signal: Option<i32>,
    /// Whether `palanquin run` had to stop it (it was still running at the end).
    pub stopped_by_run: bool,
    /// CPU time it used, user + system, s: `/proc/<pid>/stat` read each time the run polls its
    /// children, the last reading before it exited (so to within one poll, 50 ms). `None` off
    /// Linux or when the file could not be read.
    #[serde(default)]
    pub cpu_s: Option<f64>,
}

/// `run.json`: what only a run of real processes has.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct RunFile {
    /// Why the run ended: "robots exited", "signal" or "timeout".
    pub ended_by: String,
    /// Every child.
    pub processes: Vec<ProcessOutcome>,
    /// Per robot (world order): when its robotd was last heard on the telemetry link, s since
    /// the run started (collector clock).
    pub last_heard_s: Vec<Option<f64>>,
    /// Per robot: when its telemetry first showed the team stopped, s since the run started.
    pub stopped_s: Vec<Option<f64>>,
    /// Telemetry datagrams accepted / rejected by the collector.
    pub telemetry_accepted: u64,
    /// Rejected.
    pub telemetry_rejected: u64,
    /// Every loop's timing, and the plan-to-drive latency.
    pub timing: Vec<TimingRow>,
    /// Every daemon socket's rejections by reason, source address and charged sender (from
    /// the daemons' summaries; sockets that refused nothing included, with zeros).
    #[serde(default)]
    pub rejects: Vec<SocketRejects>,
    /// Load workers that ran beside the team.
    pub load: usize,
    /// The run's recording, if it recorded.
    #[serde(default)]
    pub recording: Option<RecordingFile>,
}

/// The run's recording, in `run.json`.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct RecordingFile {
    /// Its file name in the output folder.
    pub file: String,
    /// Its size, bytes.
    pub bytes: u64,
    /// The parts merged into it (each robotd's, the launcher's).
    pub parts: Vec<String>,
    /// The parts that could not be read, and why (a daemon killed before it closed its part);
    /// they stay in the folder.
    #[serde(default)]
    pub unreadable: Vec<String>,
    /// Items the robotd parts dropped (a full queue), summed over the robots.
    pub dropped: u64,
}

/// The run's recording's file name in its output folder.
pub const RECORDING: &str = "recording.mcap";
/// The launcher's own part (ground truth, scene, events) before the merge.
pub const LAUNCHER_PART: &str = "launcher.mcap";

/// Merges the parts in `dir` (each robotd's and arm-fw's [`deploy::record_part`], and the launcher's if it
/// wrote one) into `dir/recording.mcap`, with the scenario's text for a what-if; removes the
/// parts once merged. A part that is missing or unreadable (a robotd killed before it closed
/// its part) is left out and named in [`RecordingFile::unreadable`], and stays in the folder.
pub fn merge_recording(
    dir: &Path,
    scn: &Scenario,
    scenario_file: Option<&Path>,
    seed: u64,
    team: &team::Team,
    deployment: &Deployment,
    dropped: u64,
) -> anyhow::Result<RecordingFile> {
    let mut names: Vec<String> = deployment
        .daemons
        .iter()
        .filter(|d| deploy::records(&d.program))
        .map(|d| deploy::record_part(&d.name))
        .collect();
    if dir.join(LAUNCHER_PART).exists() {
        names.push(LAUNCHER_PART.into());
    }
    // A daemon killed by a signal leaves its part unfinished: the run's recording goes on
    // without it, and run.json names it.
    let mut parts = Vec::new();
    let mut merged = Vec::new();
    let mut unreadable = Vec::new();
    for name in &names {
        match palanquin_record::Recording::open(&dir.join(name)) {
            Ok(p) => {
                parts.push(p);
                merged.push(name.clone());
            }
            Err(e) => unreadable.push(format!("{name}: {e}")),
        }
    }
    let run = palanquin_record::RunInfo {
        scenario: scn.title.clone(),
        seed,
        team: team
            .members
            .iter()
            .enumerate()
            .map(|(i, m)| palanquin_record::Member {
                name: m.name.clone(),
                id: (i + 1) as u16,
            })
            .collect(),
    };
    let out = dir.join(RECORDING);
    let file = std::fs::File::create(&out).with_context(|| format!("{}", out.display()))?;
    // The scenario first: a what-if re-runs it.
    let text = match scenario_file {
        Some(p) => std::fs::read_to_string(p).with_context(|| format!("{}", p.display()))?,
        None => String::new(),
    };
    let scenario: BTreeMap<String, String> = [
        ("text".to_string(), text),
        (
            "path".to_string(),
            scenario_file.map_or(String::new(), |p| p.display().to_string()),
        ),
        ("seed".to_string(), seed.to_string()),
    ]
    .into_iter()
    .collect();
    palanquin_record::merge(
        std::io::BufWriter::new(file),
        &run,
        &[("scenario", scenario)],
        &parts,
    )?;
    for name in &merged {
        let _ = std::fs::remove_file(dir.join(name));
    }
    Ok(RecordingFile {
        file: RECORDING.into(),
        bytes: std::fs::metadata(&out).map_or(0, |m| m.len()),
        parts: merged,
        unreadable,
        dropped,
    })
}

/// The rejections of one socket of one daemon, in `run.json`.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct SocketRejects {
    /// The daemon ("robotd-B", "plant", "arm-fw-B").
    pub daemon: String,
    /// Its socket ("bus", "hw", "B-drive", ...).
    pub socket: String,
    /// What it refused.
    #[serde(flatten)]
    pub report: RejectReport,
}

/// One row per socket of `rejects` (a daemon's summary), in socket order.
fn socket_rejects(daemon: &str, rejects: &BTreeMap<String, RejectReport>) -> Vec<SocketRejects> {
    rejects
        .iter()
        .map(|(socket, report)| SocketRejects {
            daemon: daemon.into(),
            socket: socket.clone(),
            report: report.clone(),
        })
        .collect()
}

/// What a run produced.
pub struct RunResult {
    /// The report's record.
    pub record: RunRecord,
    /// The run's own file.
    pub file: RunFile,
}

/// Progress for the caller's display: while the team runs, the plant's time against the
/// scenario's `duration_s` (the longest a run may take, not how long the task takes: a task
/// usually completes well before it); once more at the end, with why the run ended.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Progress {
    /// Plant time, s.
    pub plant_s: f64,
    /// The scenario's `duration_s`.
    pub limit_s: f64,
    /// Robots whose telemetry shows the team stopped.
    pub stopped: usize,
    /// Robots.
    pub robots: usize,
    /// Set on the last call: why the run ended ("robots exited", "signal", "timeout").
    pub ended_by: Option<String>,
}

impl Progress {
    /// Percent done: the plant's time of `limit_s` while running; 100 once every robotd has
    /// ended by itself (the team finished, whatever the time).
    pub fn percent(&self) -> f64 {
        if self.ended_by.as_deref() == Some("robots exited") {
            100.0
        } else if self.limit_s > 0.0 {
            (100.0 * self.plant_s / self.limit_s).clamp(0.0, 100.0)
        } else {
            0.0
        }
    }

    /// The progress line, e.g. `plant time   12.3 s of the scenario's 60 s limit ( 21 %), 0 of 2
    /// robots stopped`, or at the end `plant time 25.1 s, done (100 %): robots exited, 2 of 2
    /// robots stopped`.
    pub fn line(&self) -> String {
        let robots = format!("{} of {} robots stopped", self.stopped, self.robots);
        match &self.ended_by {
            None => format!(
                "plant time {:6.1} s of the scenario's {} s limit ({:3.0} %), {robots}",
                self.plant_s,
                self.limit_s,
                self.percent()
            ),
            Some(why) => format!(
                "plant time {:.1} s, {} ({:.0} %): {why}, {robots}",
                self.plant_s,
                if why == "robots exited" {
                    "done"
                } else {
                    "ended"
                },
                self.percent()
            ),
        }
    }
}

/// What the collector thread keeps.
struct Collected {
    recorder: Recorder,
    /// The world has an object (without one the plant's object channel only marks the time).
    has_object: bool,
    object: Option<ObjectTelemetry>,
    truth: Vec<Option<RobotTruthTelemetry>>,
    control: Vec<ControlSample>,
    notes_seen: Vec<u32>,
    note_times: Vec<Vec<f64>>,
    failures_seen: u32,
    failure_times: Vec<f64>,
    last_heard: Vec<Option<Instant>>,
    stopped_at: Vec<Option<Instant>>,
    plant_s: f64,
    /// Plant time when the collector's clock read `anchor`.
    anchor: Option<(Instant, f64)>,
}

impl Collected {
    fn plant_now(&self) -> f64 {
        match self.anchor {
            Some((at, t)) => t + at.elapsed().as_secs_f64(),
            None => 0.0,
        }
    }

    fn on_telemetry(&mut self, sender: u16, t: &m::Telemetry, now: Instant) {
        let v = t.values.as_slice();
        let n = self.truth.len();
        if sender == PLANT_ID {
            if t.channel == OBJECT_CHANNEL {
                if let Some(o) = ObjectTelemetry::from_values(v) {
                    self.plant_s = o.t;
                    self.anchor = Some((now, o.t));
                    while self.failures_seen < o.failures {
                        self.failures_seen += 1;
                        self.failure_times.push(o.t);
                    }
                    self.object = Some(o);
                }
            } else if let Some(i) = t.channel.checked_sub(ROBOT_CHANNEL_BASE)
                && usize::from(i) < n
                && let Some(r) = RobotTruthTelemetry::from_values(v)
            {
                self.truth[usize::from(i)] = Some(r);
                // The plant sends the object, then robot 0, 1, ...: the last robot completes a
                // sample.
                if usize::from(i) == n - 1 {
                    self.sample();
                }
            }
        } else if t.channel == robot_tel::CHANNEL
            && let Some(i) = usize::from(sender).checked_sub(1).filter(|&i| i < n)
            && let Some(r) = RobotTelemetry::from_values(v)
        {
            self.last_heard[i] = Some(now);
            if r.stopped && self.stopped_at[i].is_none() {
                self.stopped_at[i] = Some(now);
            }
            let at = self.plant_now();
            while self.notes_seen[i] < r.notes {
                self.notes_seen[i] += 1;
                self.note_times[i].push(at);
            }
            let c = &mut self.control[i];
            // Hold the last reference while waiting or braking, as `sim` records it.
            if r.tracking || c.q_ref == [0.0; 2] {
                c.q_ref = r.q_ref;
            }
            c.estimate = r.estimate;
            c.tracking = r.tracking;
            c.cmd = r.cmd;
            c.ideal = r.ideal;
            c.desired = r.desired;
            c.leader = r.leader;
            c.arm_est = r.arm_est;
            c.mode = r.mode;
        }
    }

    fn sample(&mut self) {
        let Some(o) = self.object else { return };
        let mut truth = Vec::with_capacity(self.truth.len());
        for r in &self.truth {
            match r {
                Some(r) if r.t == o.t => truth.push(TruthRobot {
                    pose: r.pose,
                    palm_world: r.palm_world,
                    palm_pose: r.palm_pose,
                    wrench: r.wrench,
                }),
                // A robot's truth of another instant (a datagram lost on loopback): skip.
                _ => return,
            }
        }
        let object = self.has_object.then(|| ObjectSample {
            t: o.t,
            pose: o.pose,
            normal: self
                .truth
                .iter()
                .map(|r| r.as_ref().map_or(0.0, |r| r.normal))
                .collect(),
            bending_ratio: o.bending_ratio,
        });
        self.recorder.sample(o.t, &truth, &self.control, object);
    }
}

/// Kills every child still running when dropped (a panic or an early error included).
/// The second field is each child's CPU time by pid, as last read: [`cpu_seconds`] just before
/// each `try_wait`, so the last reading is the last before it was reaped (a zombie's file
/// still has its times).
struct Children(
    Vec<(DaemonSpec, Child, Option<std::process::ExitStatus>)>,
    BTreeMap<u32, f64>,
);

/// User + system CPU time of process `pid` (all its threads), s, from `/proc/<pid>/stat`;
/// `None` when the file cannot be read or parsed.
#[cfg(target_os = "linux")]
#[allow(unsafe_code)]
pub fn cpu_seconds(pid: u32) -> Option<f64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // SAFETY: sysconf only reads a system constant.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
    if hz <= 0 {
        return None;
    }
    Some(cpu_ticks(&stat)? as f64 / hz as f64)
}

/// User + system CPU time of process `pid`: not known off Linux.
#[cfg(not(target_os = "linux"))]
pub fn cpu_seconds(_pid: u32) -> Option<f64> {
    None
}

/// utime + stime (fields 14 and 15, clock ticks) of a `/proc/<pid>/stat` line. The command
/// name (field 2) is in parentheses and may hold spaces and parentheses itself, so the fields
/// are counted after the last `)`.
#[cfg_attr(not(target_os = "linux"), allow(dead_code))]
fn cpu_ticks(stat: &str) -> Option<u64> {
    let rest = &stat[stat.rfind(')')? + 1..];
    // rest starts at field 3 (state): utime is field 14, the 12th from there.
    let mut fields = rest.split_whitespace().skip(11);
    let utime: u64 = fields.next()?.parse().ok()?;
    let stime: u64 = fields.next()?.parse().ok()?;
    Some(utime + stime)
}

impl Children {
    /// Reaps what exited; returns how many robotds still run.
    fn poll(&mut self) -> usize {
        let mut robots_left = 0;
        for (spec, c, st) in self.0.iter_mut() {
            if st.is_none() {
                if let Some(s) = cpu_seconds(c.id()) {
                    self.1.insert(c.id(), s);
                }
                if let Ok(Some(s)) = c.try_wait() {
                    *st = Some(s);
                }
            }
            if spec.program == "robotd" && st.is_none() {
                robots_left += 1;
            }
        }
        robots_left
    }

    /// Every child's fate, in start order (`stopped`: those [`stop_all`] ended).
    fn outcomes(&self, stopped: &[String]) -> Vec<ProcessOutcome> {
        self.0
            .iter()
            .map(|(spec, child, st)| ProcessOutcome {
                name: spec.name.clone(),
                pid: child.id(),
                code: st.and_then(|s| s.code()),
                signal: st.and_then(|s| std::os::unix::process::ExitStatusExt::signal(&s)),
                stopped_by_run: stopped.contains(&spec.name),
                cpu_s: self.1.get(&child.id()).copied(),
            })
            .collect()
    }
}

/// The team's daemons: child processes, or containers.
enum Daemons {
    Processes(Children),
    Containers(containers::Team),
}

impl Daemons {
    /// How many robotds still run.
    fn poll(&mut self) -> usize {
        match self {
            Daemons::Processes(c) => c.poll(),
            Daemons::Containers(t) => t.poll(),
        }
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        for (_, c, st) in &mut self.0 {
            if st.is_none() {
                let _ = c.kill();
                let _ = c.wait();
            }
        }
    }
}

#[allow(unsafe_code)]
fn signal_child(pid: u32, sig: i32) {
    if let Ok(p) = i32::try_from(pid) {
        // SAFETY: kill(2) has no memory effects; the pid is a child of ours not yet reaped,
        // so it cannot have been reused.
        unsafe {
            libc::kill(p, sig);
        }
    }
}

fn spawn(spec: &DaemonSpec, dir: &Path, bin_dir: Option<&Path>) -> anyhow::Result<Child> {
    let exe = match bin_dir {
        Some(d) => d.join(&spec.program),
        None => deploy::binary(&spec.program),
    };
    let log = std::fs::File::create(dir.join(format!("{}.log", spec.name)))
        .with_context(|| format!("{}: log file", spec.name))?;
    let mut cmd = Command::new(&exe);
    cmd.args(&spec.args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(log.try_clone()?)
        .stderr(log);
    // Own process group: a terminal's Ctrl-C reaches `palanquin run` only, which then stops
    // the daemons in order and still writes the report.
    std::os::unix::process::CommandExt::process_group(&mut cmd, 0);
    die_with_parent(&mut cmd);
    cmd.spawn().with_context(|| {
        format!(
            "starting {} ({}): is it built? (cargo build --release --workspace)",
            spec.name,
            exe.display()
        )
    })
}

/// The child gets SIGTERM when `palanquin run` dies, however it dies.
#[allow(unsafe_code)]
fn die_with_parent(cmd: &mut Command) {
    // SAFETY: prctl is async-signal-safe and touches no memory of the parent; the closure
    // runs in the forked child before exec.
    unsafe {
        std::os::unix::process::CommandExt::pre_exec(cmd, || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
}

#[derive(Deserialize, Default)]
struct DaemonSummary {
    #[serde(default)]
    failures: Vec<String>,
    #[serde(default)]
    timing: Option<TimingReport>,
    #[serde(default)]
    rejects: BTreeMap<String, RejectReport>,
}

fn read_json<T: serde::de::DeserializeOwned + Default>(path: &Path) -> Option<T> {
    let text = std::fs::read_to_string(path).ok()?;
    serde_json::from_str(&text).ok()
}

fn rows(daemon: &str, t: &TimingReport) -> Vec<TimingRow> {
    let row = |what: &str, d: &Distribution, missed: Option<u64>| TimingRow {
        daemon: daemon.into(),
        what: what.into(),
        period_s: t.period_ns as f64 * 1e-9,
        count: d.count,
        p50_s: d.p50_ns as f64 * 1e-9,
        p99_s: d.p99_ns as f64 * 1e-9,
        p999_s: d.p999_ns as f64 * 1e-9,
        max_s: d.max_ns as f64 * 1e-9,
        missed,
    };
    let mut v = vec![row("wake latency", &t.wake_latency, Some(t.missed))];
    if let Some(c) = &t.compute {
        v.push(row("compute", c, None));
    }
    v
}

/// Runs `scn` as daemons; `progress` is called about twice a second while the team runs and
/// once when the run has ended (with [`Progress::ended_by`] set).
pub fn run(
    scn: &Scenario,
    opts: &RunOptions,
    progress: &mut dyn FnMut(&Progress),
) -> anyhow::Result<RunResult> {
    let wall = Instant::now();
    let team = team::build(scn, opts.seed)?;
    let n = team.members.len();
    let nets = match &opts.containers {
        Some(c) => {
            if opts.multicast.is_some() {
                bail!("--multicast with --containers: the container layout is unicast only");
            }
            docker::engine().context("--containers: no Docker Engine answers")?;
            if !docker::has_image(&c.image) {
                bail!(
                    "--containers: no image `{}` here: build it with `palanquin image build`",
                    c.image
                );
            }
            Some(docker::free_nets((std::process::id() % 80) as u8)?)
        }
        None => None,
    };
    let mut layout = match &nets {
        Some(nets) => compose::layout(opts.base_port, n, nets, opts.via_netsim)?,
        None => Layout::loopback(opts.base_port, n),
    };
    if opts.via_netsim && nets.is_none() {
        layout.netsim_host = Some(IpAddr::V4(Ipv4Addr::LOCALHOST));
    }
    layout.rt = opts.rt;
    layout.multicast = opts.multicast;
    layout.record = opts.record;
    layout.robotd_duration_s = Some(scn.sim.duration_s + STARTUP_S);
    let deployment: Deployment = deploy::plan(scn, &team, opts.seed, &layout)?;
    let dir = &opts.out;
    std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    deployment
        .write(dir)
        .with_context(|| format!("writing the daemons' files into {}", dir.display()))?;
    let key_path = dir.join("team.key");
    let _ = std::fs::remove_file(&key_path);
    TeamKey::write_new(&key_path, &deploy::fresh_key())
        .with_context(|| format!("{}: team key", key_path.display()))?;
    let key = TeamKey::load(&key_path).with_context(|| key_path.display().to_string())?;
    // The containers, created (not started) before the collector binds their gateway.
    let mut daemons = match (&opts.containers, &nets) {
        (Some(c), Some(nets)) => {
            let names: Vec<String> = team.members.iter().map(|m| m.name.clone()).collect();
            let user = containers::hand_over(dir)?;
            let file = compose::file(
                &deployment,
                &names,
                nets,
                &compose::Options {
                    image: c.image.clone(),
                    project: c.project.clone(),
                    user,
                    rt: opts.rt.is_some(),
                },
            )?;
            containers::write_daemons(dir, &deployment)?;
            let t = containers::Team::create(dir, &c.project, &file, &deployment.daemons)?;
            let names: BTreeMap<&str, &str> = t
                .containers()
                .iter()
                .map(|(g, c)| (g.as_str(), c.as_str()))
                .collect();
            std::fs::write(
                dir.join("containers.json"),
                serde_json::to_string_pretty(&names)?,
            )?;
            Daemons::Containers(t)
        }
        _ => Daemons::Processes(Children(Vec::new(), BTreeMap::new())),
    };

    // The collector.
    let collector_addr = deployment
        .collector
        .context("the loopback layout has a collector")?;
    let (rx, _tx) = link::bind("telemetry", collector_addr)
        .with_context(|| format!("telemetry collector on {collector_addr}"))?;
    let mut roster: Vec<u16> = (1..=n as u16).collect();
    roster.push(PLANT_ID);
    let mut vcfg = VerifierConfig::new(1, COLLECTOR_ID, &roster);
    // Telemetry is for the record, not for control: a late datagram is still a true sample.
    vcfg.max_age_ns = None;
    let verifier = Verifier::new(key, &vcfg).context("telemetry verifier")?;
    let collected = Arc::new(Mutex::new(Collected {
        recorder: Recorder::new(&team),
        has_object: team.world.object.is_some(),
        object: None,
        truth: vec![None; n],
        control: vec![ControlSample::default(); n],
        notes_seen: vec![0; n],
        note_times: vec![Vec::new(); n],
        failures_seen: 0,
        failure_times: Vec::new(),
        last_heard: vec![None; n],
        stopped_at: vec![None; n],
        plant_s: 0.0,
        anchor: None,
    }));
    let counts = Arc::new(link::RxCounters::default());
    // The collector receives as the daemons do, on an IO runtime of its own.
    let io = IoRuntime::start("palanquin-io", Receivers::default(), || {})
        .context("telemetry IO runtime")?;
    {
        let collected = collected.clone();
        io.receive(
            "telemetry",
            rx,
            verifier,
            MonotonicClock::new(),
            counts.clone(),
            move |_, a| {
                if let m::Message::Telemetry(t) = &a.message {
                    collected
                        .lock()
                        .unwrap_or_else(|e| e.into_inner())
                        .on_telemetry(a.header.envelope.sender, t, Instant::now());
                }
            },
        )?;
    }

    let load = palanquin_bench::Load::start(opts.load).context("load workers")?;

    // The daemons, in order; their pids as soon as they run.
    match &mut daemons {
        Daemons::Processes(children) => {
            for spec in &deployment.daemons {
                let child = spawn(spec, dir, opts.bin_dir.as_deref())?;
                children.0.push((spec.clone(), child, None));
                let pids: std::collections::BTreeMap<&str, u32> = children
                    .0
                    .iter()
                    .map(|(s, c, _)| (s.name.as_str(), c.id()))
                    .collect();
                std::fs::write(dir.join("pids.json"), serde_json::to_string_pretty(&pids)?)?;
                if spec.program == "plant" || spec.program == "netsim" {
                    // Let the plant bind its ports before the robots drive at them.
                    std::thread::sleep(Duration::from_millis(200));
                }
            }
        }
        Daemons::Containers(t) => t.start()?,
    }

    // Wait for the robots to finish, a signal, or the time limit.
    let limit = scn.sim.duration_s + STARTUP_S + 10.0;
    let finished = std::cell::Cell::new(false);
    let last_progress = std::cell::Cell::new(Instant::now());
    let kids = std::cell::RefCell::new(&mut daemons);
    let prog = std::cell::RefCell::new(progress);
    link::wait_for_end(Duration::from_millis(50), Some(limit), || {
        let robots_left = kids.borrow_mut().poll();
        if last_progress.get().elapsed() >= Duration::from_millis(500) {
            last_progress.set(Instant::now());
            let c = collected.lock().unwrap_or_else(|e| e.into_inner());
            let p = Progress {
                plant_s: c.plant_s,
                limit_s: scn.sim.duration_s,
                stopped: c.stopped_at.iter().flatten().count(),
                robots: n,
                ended_by: None,
            };
            drop(c);
            (prog.borrow_mut())(&p);
        }
        let done = robots_left == 0;
        finished.set(done);
        done
    })?;
    let ended_by = if finished.get() {
        "robots exited"
    } else if wall.elapsed().as_secs_f64() >= limit {
        "timeout"
    } else {
        "signal"
    };
    {
        let c = collected.lock().unwrap_or_else(|e| e.into_inner());
        let p = Progress {
            plant_s: c.plant_s,
            limit_s: scn.sim.duration_s,
            stopped: c.stopped_at.iter().flatten().count(),
            robots: n,
            ended_by: Some(ended_by.into()),
        };
        drop(c);
        (prog.borrow_mut())(&p);
    }
    // Every robotd stops the team first (its stop's duration, and a margin to come to rest).
    let stop_s = team
        .members
        .iter()
        .map(|m| m.config.follower.stop_duration_s)
        .fold(0.0, f64::max);
    let robotd_grace = Duration::from_secs_f64(stop_s + 3.0);
    let outcomes = match &mut daemons {
        Daemons::Processes(children) => {
            let stopped = stop_all(children, robotd_grace);
            children.outcomes(&stopped)
        }
        Daemons::Containers(t) => {
            let stopped = t.stop(robotd_grace);
            t.outcomes(&stopped)
        }
    };
    drop(load);
    io.stop();

    // Summaries.
    let c = Arc::try_unwrap(collected)
        .map_err(|_| anyhow::anyhow!("the collector still holds its state"))?
        .into_inner()
        .unwrap_or_else(|e| e.into_inner());
    let start = wall;
    let since = |i: Option<Instant>| i.map(|t| t.duration_since(start).as_secs_f64());
    let mut file = RunFile {
        ended_by: ended_by.into(),
        last_heard_s: c.last_heard.iter().map(|&t| since(t)).collect(),
        stopped_s: c.stopped_at.iter().map(|&t| since(t)).collect(),
        telemetry_accepted: counts.accepted.load(Ordering::Relaxed),
        telemetry_rejected: counts.rejected.load(Ordering::Relaxed),
        load: opts.load,
        ..RunFile::default()
    };
    let mut events = Vec::new();
    for (spec, p) in deployment.daemons.iter().zip(outcomes) {
        if let Some(sig) = p.signal
            && sig != libc::SIGTERM
        {
            events.push(Event {
                t: c.plant_s,
                robot: spec.member.unwrap_or(0),
                kind: "process".into(),
                detail: format!("{} ended by signal {sig}", spec.name),
            });
        }
        file.processes.push(p);
    }

    let mut handovers = Vec::new();
    let mut stops = vec![None; n];
    let mut oldest = vec![0.0; n];
    let mut stop_reason = None;
    let mut summaries = Vec::new();
    for (i, mb) in team.members.iter().enumerate() {
        let s: RobotdSummary =
            read_json(&dir.join(format!("robotd-{}.json", mb.name))).unwrap_or_default();
        for (k, note) in s.notes.iter().enumerate() {
            let t = c.note_times[i].get(k).copied().unwrap_or(note.t);
            if note.handover {
                handovers.push(t);
            }
            if let Some((r, _)) = &note.stop {
                stop_reason.get_or_insert_with(|| r.clone());
            }
            events.push(Event {
                t,
                robot: (i + 1) as u16,
                kind: note.kind.clone(),
                detail: palanquin_robot::notes::event_detail(&note.kind, &mb.name, &note.detail),
            });
        }
        stops[i] = s.stop_reason.clone().zip(s.stop_member);
        oldest[i] = s.oldest_plan_s;
        let name = format!("robotd-{}", mb.name);
        file.rejects.extend(socket_rejects(&name, &s.rejects));
        if let Some(t) = &s.timing {
            file.timing.extend(rows(&name, t));
        }
        if let Some(d) = &s.plan_to_drive {
            file.timing.push(TimingRow {
                daemon: name,
                what: "plan to drive".into(),
                period_s: 0.0,
                count: d.count,
                p50_s: d.p50_ns as f64 * 1e-9,
                p99_s: d.p99_ns as f64 * 1e-9,
                p999_s: d.p999_ns as f64 * 1e-9,
                max_s: d.max_ns as f64 * 1e-9,
                missed: None,
            });
        }
        summaries.push(s);
    }
    let plant: DaemonSummary = read_json(&dir.join("plant.json")).unwrap_or_default();
    if let Some(t) = &plant.timing {
        file.timing.extend(rows("plant", t));
    }
    file.rejects.extend(socket_rejects("plant", &plant.rejects));
    for spec in deployment.daemons.iter().filter(|d| d.program == "arm-fw") {
        let s: DaemonSummary =
            read_json(&dir.join(format!("{}.json", spec.name))).unwrap_or_default();
        if let Some(t) = &s.timing {
            file.timing.extend(rows(&spec.name, t));
        }
        file.rejects.extend(socket_rejects(&spec.name, &s.rejects));
    }
    // Every socket that refused anything, as an event of the report (reasons and counts).
    for r in file.rejects.iter().filter(|r| r.report.total > 0) {
        let robot = team
            .members
            .iter()
            .position(|mb| r.daemon.ends_with(&format!("-{}", mb.name)))
            .map_or(0, |i| (i + 1) as u16);
        events.push(Event {
            t: c.plant_s,
            robot,
            kind: "rejects".into(),
            detail: format!("{} {} rejected {}", r.daemon, r.socket, r.report.line()),
        });
    }
    let failure = plant.failures.first().map(|f| {
        (
            c.failure_times.first().copied().unwrap_or(c.plant_s),
            f.clone(),
        )
    });
    for (k, f) in plant.failures.iter().enumerate() {
        events.push(Event {
            t: c.failure_times.get(k).copied().unwrap_or(c.plant_s),
            robot: 0,
            kind: "failure".into(),
            detail: f.clone(),
        });
    }
    let mut links = Vec::new();
    for (i, si) in summaries.iter().enumerate() {
        for (j, sj) in summaries.iter().enumerate().filter(|&(j, _)| j != i) {
            let (from, to) = ((i + 1) as u16, (j + 1) as u16);
            let sent = si.peers.iter().find(|p| p.id == to).map_or(0, |p| p.sent);
            let (accepted, rejected) = sj
                .peers
                .iter()
                .find(|p| p.id == from)
                .map_or((0, 0), |p| (p.accepted, p.rejected));
            links.push(LinkStats {
                from,
                to,
                sent,
                lost: sent.saturating_sub(accepted + rejected),
                accepted,
                rejected,
            });
        }
    }
    // What robot j's bus refused that no member can be charged with (bad MAC, other teams,
    // garbage, unknown senders): one row from "any source" (id 0) per robot.
    for (j, sj) in summaries.iter().enumerate() {
        let bus = sj.rejects.get("bus").cloned().unwrap_or_default();
        let charged: u64 = sj.peers.iter().map(|p| p.rejected).sum();
        let unattributed = bus.total.saturating_sub(charged);
        if unattributed > 0 {
            links.push(LinkStats {
                from: 0,
                to: (j + 1) as u16,
                rejected: unattributed,
                ..LinkStats::default()
            });
        }
    }
    if opts.record {
        let dropped = summaries.iter().map(|s| s.record_dropped).sum();
        file.recording = Some(merge_recording(
            dir,
            scn,
            opts.scenario_file.as_deref(),
            opts.seed,
            &team,
            &deployment,
            dropped,
        )?);
    }
    let outcome = Outcome {
        duration_s: c.plant_s,
        failure,
        events,
        handovers,
        stops,
        stop_reason,
        oldest_plan_s: oldest,
        links,
        wall_s: wall.elapsed().as_secs_f64(),
        object_resting: None,
    };
    let mut record = c.recorder.finish(scn, opts.seed, outcome);
    record.timing = file.timing.clone();
    std::fs::write(dir.join("run.json"), serde_json::to_string_pretty(&file)?)
        .with_context(|| format!("{}: run.json", dir.display()))?;
    if record.series.iter().all(Vec::is_empty) {
        bail!(
            "no telemetry arrived from the plant (see {}/plant.log)",
            dir.display()
        );
    }
    Ok(RunResult { record, file })
}

/// Ends every running child in two steps: SIGTERM first to every robotd, which stops the team
/// along its path (the operator's Stop) and exits once at rest, waiting up to `robotd_grace`
/// while the plant and the arm-fws still run; then SIGTERM to the rest. A child still running
/// after [`GRACE`] gets SIGKILL. Returns the names of those this ended.
fn stop_all(children: &mut Children, robotd_grace: Duration) -> Vec<String> {
    let mut stopped = Vec::new();
    for robotds in [true, false] {
        for (spec, c, st) in &mut children.0 {
            if st.is_none() && spec.name.starts_with("robotd") == robotds {
                signal_child(c.id(), libc::SIGTERM);
                stopped.push(spec.name.clone());
            }
        }
        let deadline = Instant::now() + if robotds { robotd_grace } else { GRACE };
        loop {
            let mut running = 0;
            for (spec, c, st) in &mut children.0 {
                if st.is_none() && (!robotds || spec.name.starts_with("robotd")) {
                    if let Some(s) = cpu_seconds(c.id()) {
                        children.1.insert(c.id(), s);
                    }
                    match c.try_wait() {
                        Ok(Some(s)) => *st = Some(s),
                        _ => running += 1,
                    }
                }
            }
            if running == 0 || Instant::now() >= deadline {
                break;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }
    for (_, c, st) in &mut children.0 {
        if st.is_none() {
            if let Some(s) = cpu_seconds(c.id()) {
                children.1.insert(c.id(), s);
            }
            let _ = c.kill();
            *st = c.wait().ok();
        }
    }
    stopped
}

/// The timing rows as a text table, times in microseconds.
pub fn timing_table(rows: &[TimingRow]) -> String {
    let mut out = format!(
        "{:<16} {:<14} {:>9} {:>8} {:>8} {:>8} {:>9} {:>8} {:>7}\n",
        "daemon", "what", "period ms", "count", "p50 us", "p99 us", "p99.9 us", "max us", "missed"
    );
    for r in rows {
        out += &format!(
            "{:<16} {:<14} {:>9.1} {:>8} {:>8.0} {:>8.0} {:>9.0} {:>8.0} {:>7}\n",
            r.daemon,
            r.what,
            r.period_s * 1e3,
            r.count,
            r.p50_s * 1e6,
            r.p99_s * 1e6,
            r.p999_s * 1e6,
            r.max_s * 1e6,
            r.missed.map_or("-".to_string(), |m| m.to_string())
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::{Progress, cpu_ticks};

    #[test]
    fn cpu_ticks_are_utime_plus_stime_counted_after_the_last_parenthesis() {
        // The command name `a) b (c) d`: spaces and parentheses inside its own parentheses.
        let stat = "4242 (a) b (c) d) S 1 4242 4242 0 -1 4194560 1234 0 0 0 \
                    250 37 0 0 20 0 3 0 123456 1000000 500 18446744073709551615";
        assert_eq!(cpu_ticks(stat), Some(287));
        let plain = "7 (robotd) R 1 7 7 0 -1 0 0 0 0 0 5 6 7 8 20 0 1 0 9 10 11";
        assert_eq!(cpu_ticks(plain), Some(11));
        // Cut short, or not numbers: no reading.
        assert_eq!(cpu_ticks("7 (robotd) R 1 7 7 0 -1 0 0 0 0 0 5"), None);
        assert_eq!(cpu_ticks("7 (robotd) R 1 7 7 0 -1 0 0 0 0 0 x 6"), None);
        assert_eq!(cpu_ticks("no parenthesis 1 2 3"), None);
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn this_process_has_read_its_own_cpu_time() {
        let s = super::cpu_seconds(std::process::id()).expect("/proc/self/stat");
        assert!((0.0..1e6).contains(&s), "{s}");
    }

    fn at(plant_s: f64, ended_by: Option<&str>) -> Progress {
        Progress {
            plant_s,
            limit_s: 60.0,
            stopped: usize::from(ended_by.is_some()) * 2,
            robots: 2,
            ended_by: ended_by.map(String::from),
        }
    }

    #[test]
    fn while_running_the_percentage_is_of_the_scenario_limit_and_says_so() {
        let p = at(15.0, None);
        assert_eq!(p.percent(), 25.0);
        assert_eq!(
            p.line(),
            "plant time   15.0 s of the scenario's 60 s limit ( 25 %), 0 of 2 robots stopped"
        );
        // Past the limit (the daemons' own limits are wider): never above 100.
        assert_eq!(at(75.0, None).percent(), 100.0);
    }

    #[test]
    fn a_completed_run_ends_at_100_percent_whatever_its_time() {
        let p = at(23.4, Some("robots exited"));
        assert_eq!(p.percent(), 100.0);
        assert_eq!(
            p.line(),
            "plant time 23.4 s, done (100 %): robots exited, 2 of 2 robots stopped"
        );
    }

    #[test]
    fn a_run_ended_by_a_signal_or_timeout_keeps_its_percentage() {
        let p = at(30.0, Some("signal"));
        assert_eq!(p.percent(), 50.0);
        assert_eq!(
            p.line(),
            "plant time 30.0 s, ended (50 %): signal, 2 of 2 robots stopped"
        );
        assert_eq!(at(0.0, None).percent(), 0.0);
    }
}
