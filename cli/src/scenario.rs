//! Scenario files: what a run simulates, in TOML.
//!
//! A scenario names its world file (`[world] file`: robots, object, start poses, obstacles;
//! scenarios/worlds/README.md), changes what it needs (encoder errors, obstacles), says what the team must do (`[task]`: leader, waypoints,
//! limits) and how each member is configured (`[[members]]`: arm mode and stiffness,
//! look-ahead, sensing, formation estimate errors, clock offsets), and what the bus does
//! (`[bus]`). Every number has a unit in its key name or its doc, and every assumption that is
//! ours rather than the paper's is stated in the scenario files' comments.
//!
//! Errors name the file, the key and what is wrong (toml's own messages carry the line).

use palanquin_formation::member::Offset;
use palanquin_formation::obstacle::Obstacle;
use palanquin_formation::pose::Pose2;
use palanquin_plant::config::{
    EncoderConfig, ObjectConfig, ObstacleConfig, RangeSensorConfig, WorldConfig,
};
use palanquin_plant::world_file::WorldSpec;
use palanquin_proto::config_file;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// A scenario as written in its file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short title (report heading).
    pub title: String,
    /// Longer description: what the run shows and where its numbers come from.
    #[serde(default)]
    pub description: String,
    /// Simulation parameters.
    pub sim: SimSection,
    /// The physical world.
    pub world: WorldSection,
    /// The team's task.
    pub task: TaskSection,
    /// The team bus model on links without a `[network]` entry.
    #[serde(default)]
    pub bus: BusSection,
    /// netsim's impairments per link and direction (links join robots by name, e.g. `a = "A"`,
    /// `b = "B"`); see netsim/README.md for every parameter.
    #[serde(default)]
    pub network: Option<palanquin_netsim::NetworkConfig>,
    /// Per-member settings, by the plant robot's name.
    #[serde(default)]
    pub members: Vec<MemberSection>,
    /// What counts as success.
    #[serde(default)]
    pub success: SuccessSection,
    /// Process faults `palanquin sim` injects (`[[faults]]`); `palanquin run`'s daemons are
    /// real processes, killed from outside (the fault tests do).
    #[serde(default)]
    pub faults: Vec<FaultSection>,
}

/// `[[faults]]`: a daemon of a robot dies (as by kill -9) at `at_s` of simulated time and
/// stays dead. A dead robotd sends nothing more: its platform's motor controller plays the last
/// DriveCmd's schedule, its arm-fw holds the squeeze once the set point is stale, its peers
/// hear silence. A dead arm-fw commands nothing more: the arm's actuator drives fall back to
/// their compliant hold, and robotd sees its arm go silent.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FaultSection {
    /// Simulated time of the kill, s.
    pub at_s: f64,
    /// The robot, by name.
    pub robot: String,
    /// Which of its daemons dies.
    pub process: FaultProcess,
}

/// The daemon a `[[faults]]` entry kills.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
pub enum FaultProcess {
    /// The robot's computer: robotd.
    #[serde(rename = "robotd")]
    Robotd,
    /// The arm's firmware (robots with an active arm only).
    #[serde(rename = "arm-fw")]
    ArmFw,
}

/// `[sim]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimSection {
    /// Longest simulated time, s; a run still going then fails with "timeout".
    pub duration_s: f64,
    /// Default seed (overridden by `--seed`).
    #[serde(default = "one")]
    pub seed: u64,
    /// robotd control loop rate, Hz (DESIGN.md: 100).
    #[serde(default = "hz100")]
    pub control_rate_hz: f64,
    /// arm-fw loop rate, Hz (DESIGN.md: 500).
    #[serde(default = "hz500")]
    pub arm_rate_hz: f64,
    /// Team bus publish rate, Hz (DESIGN.md: 50; the paper's IPX allowed 80 packets/s).
    #[serde(default = "hz50")]
    pub bus_rate_hz: f64,
    /// Rate of the recorded time series, Hz.
    #[serde(default = "hz20")]
    pub record_rate_hz: f64,
}

/// `[world]`: a world file, and what this scenario changes in it.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldSection {
    /// The world file (scenarios/worlds/README.md), relative to this scenario's folder.
    pub file: PathBuf,
    /// Static obstacles (plant format), added to the world file's.
    #[serde(default)]
    pub obstacles: Vec<ObstacleConfig>,
    /// Encoder / odometry errors by robot name.
    #[serde(default)]
    pub encoders: BTreeMap<String, EncoderConfig>,
    /// Range sensors by robot name, replacing the world file's.
    #[serde(default)]
    pub range_sensors: BTreeMap<String, RangeSensorConfig>,
    /// The world file as read (set by [`parse`]).
    #[serde(skip)]
    spec: Option<WorldSpec>,
}

/// `[task]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskSection {
    /// Name of the robot that leads at the start.
    pub leader: String,
    /// Name of the robot whose platform defines the formation frame (its pose at the start, and
    /// the frame every plan describes; default: the leader). With one differential-drive member
    /// rigidly holding the object (B with its compliant arm), the frame must be that member:
    /// a plan of the frame is then a unicycle path whose turning centre lies on that member's
    /// wheel axis, the only rigid motion it can follow; omnidirectional members take the rest.
    #[serde(default)]
    pub frame: Option<String>,
    /// Waypoints of the formation frame (the initial leader's frame), world m; the goal last.
    pub waypoints: Vec<[f64; 2]>,
    /// Indices into `world.obstacles` that the initial leader does not know of (found only by
    /// a member's range sensor).
    #[serde(default)]
    pub hidden_obstacles: Vec<usize>,
    /// Arc radius of turns, m.
    pub turn_radius_m: f64,
    /// Tightest turn a replan may use when waypoints are close (a late detour), m
    /// (default: half of `turn_radius_m`).
    #[serde(default)]
    pub min_turn_radius_m: Option<f64>,
    /// Clothoid length of the curvature ramps, m.
    pub clothoid_length_m: f64,
    /// Cruise speed of the formation frame, m/s.
    pub v_max: f64,
    /// Acceleration and deceleration of the formation frame, m/s^2.
    pub a_max: f64,
    /// Angular acceleration limit of the formation frame, rad/s^2.
    pub alpha_max: f64,
    /// Members' limits are the plant's platform limits times this factor (headroom for the
    /// feedback terms), dimensionless.
    #[serde(default = "limit_margin")]
    pub limit_margin: f64,
    /// Required clearance between the formation's footprint and any obstacle, m.
    #[serde(default = "clearance")]
    pub clearance_m: f64,
    /// Spacing of plan samples, s (default 0.2, ours: 21 samples then span a 4 s horizon, so a
    /// member rides a silence of up to 4 - T / 2 - 0.2 = 2.8 s with the default 2 s stop; the
    /// samples carry velocities and are interpolated as cubic Hermite curves, 6 cm apart at
    /// 0.3 m/s).
    #[serde(default = "spacing")]
    pub plan_spacing_s: f64,
    /// Samples per plan (at most 21: the wire's limit).
    #[serde(default = "samples")]
    pub plan_samples: usize,
    /// A member silent this long while the team is at rest between tasks (a later task's
    /// announcement) stops the team, s. In motion a silence is ridden through on the plan
    /// horizon instead (robot/src/core/supervision.rs).
    #[serde(default = "peer_timeout")]
    pub peer_timeout_s: f64,
    /// The whole task (issue 14, `[task.whole]`): the team goes through its phases (gather,
    /// approach, grasp, lift, carry, lower, release, retreat; or gather, march, disperse)
    /// instead of starting with the object held. Every key has a default
    /// ([`palanquin_robot::core::WholeTask`]).
    #[serde(default)]
    pub whole: Option<WholeSection>,
}

/// `[task.whole]`: how the phases are done; absent keys take the defaults of
/// [`palanquin_robot::core::WholeTask`] (the kind: carry with an object, march without).
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WholeSection {
    /// `carry` or `march`.
    #[serde(default)]
    pub kind: Option<palanquin_robot::core::TaskKind>,
    /// The lift axes' height while carrying, m.
    #[serde(default)]
    pub lift_height_m: Option<f64>,
    /// Lift speed, m/s.
    #[serde(default)]
    pub lift_speed: Option<f64>,
    /// Squeeze ramp (grasp and release), s.
    #[serde(default)]
    pub squeeze_ramp_s: Option<f64>,
    /// Retreat distance, m.
    #[serde(default)]
    pub retreat_m: Option<f64>,
    /// The operator aborts the task (a fault of the scenario, at the initial leader) once the
    /// leader has been this long in this phase: `{ phase = "lift", after_s = 0.8 }`.
    #[serde(default)]
    pub abort: Option<AbortSection>,
}

/// `[task.whole.abort]`: when the scenario's operator aborts a whole task.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AbortSection {
    /// The phase, by name (`grasp`, `lift`, `carry`, ...).
    pub phase: palanquin_robot::core::Phase,
    /// How long after the leader entered it, s.
    pub after_s: f64,
}

impl WholeSection {
    /// The robots' whole-task settings (`object`: whether the world has one to carry).
    pub fn settings(&self, object: bool) -> palanquin_robot::core::WholeTask {
        let d = palanquin_robot::core::WholeTask::default();
        palanquin_robot::core::WholeTask {
            kind: self.kind.unwrap_or(if object {
                palanquin_robot::core::TaskKind::Carry
            } else {
                palanquin_robot::core::TaskKind::March
            }),
            lift_height: self.lift_height_m.unwrap_or(d.lift_height),
            lift_speed: self.lift_speed.unwrap_or(d.lift_speed),
            squeeze_ramp_s: self.squeeze_ramp_s.unwrap_or(d.squeeze_ramp_s),
            retreat_m: self.retreat_m.unwrap_or(d.retreat_m),
            ..d
        }
    }
}

/// `[bus]`: a simple seeded model of the team bus, per directed link.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BusSection {
    /// One-way latency, ms.
    #[serde(default = "latency")]
    pub latency_ms: f64,
    /// Uniform jitter added to the latency, ms (0 .. jitter).
    #[serde(default)]
    pub jitter_ms: f64,
    /// Independent (Bernoulli) loss probability per datagram and receiver.
    #[serde(default)]
    pub loss: f64,
    /// The most datagrams per second (sent plus received) any one member may handle; a team
    /// whose steady traffic ([`palanquin_robot::traffic`]) needs more is refused.
    #[serde(default)]
    pub budget_datagrams_per_s: Option<f64>,
}

impl Default for BusSection {
    fn default() -> Self {
        BusSection {
            latency_ms: latency(),
            jitter_ms: 0.0,
            loss: 0.0,
            budget_datagrams_per_s: None,
        }
    }
}

/// `[[members]]`: settings of one robot (by its plant name).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MemberSection {
    /// Plant robot name ("A", "B", "C").
    pub name: String,
    /// Arm mode of an active arm: stiffness, force or passive.
    #[serde(default)]
    pub arm_mode: Option<palanquin_proto::message::ArmMode>,
    /// Desired Cartesian stiffness K of eq. (1), rows over (x, y, theta).
    #[serde(default)]
    pub stiffness: Option<[[f64; 3]; 3]>,
    /// Preload wrench f_preload (Fx N, Fy N, Mz N m), arm frame.
    #[serde(default)]
    pub preload: Option<[f64; 3]>,
    /// Force-mode target f_des (Fx N, Fy N, Mz N m).
    #[serde(default)]
    pub force: Option<[f64; 3]>,
    /// Look-ahead controller on or off (differential drive with the active arm).
    #[serde(default)]
    pub look_ahead: Option<bool>,
    /// Look-ahead gain K of eqs. (6)-(7), 1/s.
    #[serde(default)]
    pub look_ahead_gain: Option<f64>,
    /// Error of the member's formation pose as the task states it (x m, y m, psi rad), in the
    /// formation frame: exp. 5's wrong length estimate is `[0.14, 0, 0]` on A.
    #[serde(default)]
    pub offset_error: [f64; 3],
    /// The member's pose in the formation frame as the task states it (x m forward, y m left,
    /// psi rad), replacing the one measured from the set-up's start poses (the physical
    /// placement stays the set-up's; a difference is a formation estimate error, as
    /// `offset_error` gives it relatively).
    #[serde(default)]
    pub formation: Option<[f64; 3]>,
    /// Whether this robot's range sensor is used to detect obstacles (the rear robot's view is
    /// blocked by the object it carries).
    #[serde(default)]
    pub detects_obstacles: Option<bool>,
    /// This robot's clock offset from simulation time, s.
    #[serde(default)]
    pub clock_offset_s: f64,
    /// This robot's clock drift, parts per million.
    #[serde(default)]
    pub clock_drift_ppm: f64,
}

/// `[success]`: the definition of a successful run.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuccessSection {
    /// The object's centre must travel at least this far, m.
    #[serde(default)]
    pub min_distance_m: f64,
    /// The team must have stopped with "task complete".
    #[serde(default = "yes")]
    pub require_complete: bool,
}

impl Default for SuccessSection {
    fn default() -> Self {
        SuccessSection {
            min_distance_m: 0.0,
            require_complete: true,
        }
    }
}

fn one() -> u64 {
    1
}
fn hz100() -> f64 {
    100.0
}
fn hz500() -> f64 {
    500.0
}
fn hz50() -> f64 {
    50.0
}
fn hz20() -> f64 {
    20.0
}
fn limit_margin() -> f64 {
    0.7
}
fn clearance() -> f64 {
    0.2
}
fn spacing() -> f64 {
    0.2
}
fn samples() -> usize {
    21
}
fn peer_timeout() -> f64 {
    0.25
}
fn latency() -> f64 {
    2.0
}
fn yes() -> bool {
    true
}

/// A scenario that could not be used.
#[derive(Debug, Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{path}: cannot read")]
    Io {
        /// File.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// The TOML does not parse or does not match the format.
    #[error("{path}: {message}")]
    Parse {
        /// File.
        path: PathBuf,
        /// toml's message (with line and column).
        message: String,
    },
    /// A value is out of range or inconsistent.
    #[error("{path}: key `{key}`: {message}")]
    Invalid {
        /// File.
        path: PathBuf,
        /// Dotted key.
        key: String,
        /// What is wrong.
        message: String,
    },
}

/// Reads and validates a scenario file.
pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
    load_with_text(path).map(|(s, _)| s)
}

/// Reads and validates a scenario file, and returns its text verbatim beside it (what a
/// recording keeps, so that a what-if can run the same scenario again).
pub fn load_with_text(path: &Path) -> Result<(Scenario, String), ScenarioError> {
    let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse(&text, path).map(|s| (s, text))
}

/// Parses and validates scenario text (`path` names it in errors).
pub fn parse(text: &str, path: &Path) -> Result<Scenario, ScenarioError> {
    // Also refuses a non-finite number anywhere (a `nan` waypoint), naming its key.
    let s: Scenario = config_file::parse_toml(text, path).map_err(from_config)?;
    let bad = |key: &str, message: String| ScenarioError::Invalid {
        path: path.to_path_buf(),
        key: key.into(),
        message,
    };
    let positive = |key: &str, x: f64| {
        if x.is_finite() && x > 0.0 {
            Ok(())
        } else {
            Err(bad(key, format!("must be a positive number, got {x}")))
        }
    };
    positive("sim.duration_s", s.sim.duration_s)?;
    positive("sim.control_rate_hz", s.sim.control_rate_hz)?;
    positive("sim.arm_rate_hz", s.sim.arm_rate_hz)?;
    positive("sim.bus_rate_hz", s.sim.bus_rate_hz)?;
    positive("sim.record_rate_hz", s.sim.record_rate_hz)?;
    positive("task.turn_radius_m", s.task.turn_radius_m)?;
    positive("task.v_max", s.task.v_max)?;
    positive("task.a_max", s.task.a_max)?;
    positive("task.alpha_max", s.task.alpha_max)?;
    positive("task.plan_spacing_s", s.task.plan_spacing_s)?;
    positive("task.peer_timeout_s", s.task.peer_timeout_s)?;
    if !(s.task.clothoid_length_m.is_finite() && s.task.clothoid_length_m >= 0.0) {
        return Err(bad("task.clothoid_length_m", "must be >= 0".into()));
    }
    if !(s.task.limit_margin > 0.0 && s.task.limit_margin <= 1.0) {
        return Err(bad(
            "task.limit_margin",
            format!("must be in (0, 1], got {}", s.task.limit_margin),
        ));
    }
    if s.task.plan_samples < 2 || s.task.plan_samples > palanquin_proto::MAX_PLAN_SAMPLES {
        return Err(bad(
            "task.plan_samples",
            format!("must be 2..={}", palanquin_proto::MAX_PLAN_SAMPLES),
        ));
    }
    if s.task.waypoints.is_empty() {
        return Err(bad("task.waypoints", "needs at least the goal".into()));
    }
    if !(0.0..1.0).contains(&s.bus.loss) {
        return Err(bad(
            "bus.loss",
            format!("must be in [0, 1), got {}", s.bus.loss),
        ));
    }
    if s.bus.latency_ms < 0.0 || s.bus.jitter_ms < 0.0 {
        return Err(bad(
            "bus.latency_ms",
            "latency and jitter must be >= 0".into(),
        ));
    }
    if let Some(n) = &s.network {
        n.validate()
            .map_err(|e| bad(&format!("network.{}", e.path), e.message))?;
    }
    let mut s = s;
    let file = path.parent().unwrap_or(Path::new("")).join(&s.world.file);
    let spec = load_world(&file)?;
    // Resolving at one seed checks the world: the seed varies only its random parts.
    spec.resolve(s.sim.seed)
        .map_err(|e| world_error(&file, e))?;
    let names: Vec<String> = spec.names().into_iter().map(String::from).collect();
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    s.world.spec = Some(spec);
    if let Some(budget) = s.bus.budget_datagrams_per_s {
        positive("bus.budget_datagrams_per_s", budget)?;
        let t = palanquin_robot::traffic::Traffic::steady(names.len(), s.sim.bus_rate_hz);
        if t.busiest() > budget {
            return Err(bad(
                "bus.budget_datagrams_per_s",
                format!(
                    "{} members at {} Hz: the leader sends {:.0} and receives {:.0} datagrams/s, \
                     a follower {:.0} and {:.0}; the busiest needs {:.0} /s, over the budget of \
                     {budget} /s",
                    names.len(),
                    s.sim.bus_rate_hz,
                    t.leader.sent,
                    t.leader.received,
                    t.follower.sent,
                    t.follower.received,
                    t.busiest()
                ),
            ));
        }
    }
    if let Some(n) = &s.network {
        for (i, l) in n.links.iter().enumerate() {
            for (k, e) in [("a", &l.a), ("b", &l.b)] {
                if !names.contains(&e.as_str()) {
                    return Err(bad(
                        &format!("network.links[{i}].{k}"),
                        format!("no robot `{e}` (robots: {})", names.join(", ")),
                    ));
                }
            }
        }
    }
    if !names.contains(&s.task.leader.as_str()) {
        return Err(bad(
            "task.leader",
            format!(
                "no robot `{}` in {} (robots: {})",
                s.task.leader,
                s.world.file.display(),
                names.join(", ")
            ),
        ));
    }
    if let Some(f) = &s.task.frame
        && !names.contains(&f.as_str())
    {
        return Err(bad(
            "task.frame",
            format!("no robot `{f}` (robots: {})", names.join(", ")),
        ));
    }
    for (i, m) in s.members.iter().enumerate() {
        if !names.contains(&m.name.as_str()) {
            return Err(bad(
                &format!("members[{i}].name"),
                format!("no robot `{}` (robots: {})", m.name, names.join(", ")),
            ));
        }
    }
    for (table, keys) in [
        ("encoders", s.world.encoders.keys().collect::<Vec<_>>()),
        ("range_sensors", s.world.range_sensors.keys().collect()),
    ] {
        for name in keys {
            if !names.contains(&name.as_str()) {
                return Err(bad(
                    &format!("world.{table}.{name}"),
                    format!("no robot `{name}` (robots: {})", names.join(", ")),
                ));
            }
        }
    }
    for (i, f) in s.faults.iter().enumerate() {
        if f.at_s < 0.0 {
            return Err(bad(
                &format!("faults[{i}].at_s"),
                format!("must be >= 0, got {}", f.at_s),
            ));
        }
        if !names.contains(&f.robot.as_str()) {
            return Err(bad(
                &format!("faults[{i}].robot"),
                format!("no robot `{}` (robots: {})", f.robot, names.join(", ")),
            ));
        }
    }
    for &h in &s.task.hidden_obstacles {
        if h >= s.world.obstacles.len() {
            return Err(bad(
                "task.hidden_obstacles",
                format!("index {h} but only {} obstacles", s.world.obstacles.len()),
            ));
        }
    }
    Ok(s)
}

/// Reads a world file; errors name it.
fn load_world(file: &Path) -> Result<WorldSpec, ScenarioError> {
    config_file::load_toml::<WorldSpec>(file).map_err(from_config)
}

/// A file's read or parse error; a non-finite number names its key.
fn from_config(e: config_file::ConfigError) -> ScenarioError {
    match e {
        config_file::ConfigError::NotFinite { path, key, value } => ScenarioError::Invalid {
            path,
            key,
            message: format!("{value} is not a finite number"),
        },
        config_file::ConfigError::Parse { path, message } => ScenarioError::Parse { path, message },
        config_file::ConfigError::Io { path, source } => ScenarioError::Io { path, source },
    }
}

/// A world file's resolution error, naming the file and the key.
fn world_error(file: &Path, e: palanquin_plant::ConfigError) -> ScenarioError {
    let palanquin_plant::ConfigError::Invalid { path, reason } = e;
    ScenarioError::Invalid {
        path: file.to_path_buf(),
        key: path,
        message: reason,
    }
}

impl Scenario {
    /// The world file as read.
    pub fn world_spec(&self) -> &WorldSpec {
        self.world
            .spec
            .as_ref()
            .expect("scenario::parse reads the world file")
    }

    /// The robots' names, in member order.
    pub fn robot_names(&self) -> Vec<&str> {
        self.world_spec().names()
    }

    /// The plant's world for `seed`.
    pub fn world(&self, seed: u64) -> WorldConfig {
        let mut w = self
            .world_spec()
            .resolve(seed)
            .expect("scenario::parse resolved the world");
        w.obstacles.extend(self.world.obstacles.iter().cloned());
        for r in &mut w.robots {
            if let Some(e) = self.world.encoders.get(&r.name) {
                r.platform.encoders = e.clone();
            }
            if let Some(rs) = self.world.range_sensors.get(&r.name) {
                r.range_sensor = Some(rs.clone());
            }
        }
        w
    }

    /// The member settings of robot `name`, if any.
    pub fn member(&self, name: &str) -> Option<&MemberSection> {
        self.members.iter().find(|m| m.name == name)
    }

    /// The obstacles as the planners model them, with whether the initial leader knows each.
    pub fn obstacles(&self, world: &WorldConfig) -> Vec<(Obstacle, bool)> {
        let file_count = world.obstacles.len() - self.world.obstacles.len();
        world
            .obstacles
            .iter()
            .enumerate()
            .map(|(i, o)| {
                let known =
                    i < file_count || !self.task.hidden_obstacles.contains(&(i - file_count));
                (to_planner_obstacle(o), known)
            })
            .collect()
    }
}

/// A plant obstacle as the planners model it.
pub fn to_planner_obstacle(o: &ObstacleConfig) -> Obstacle {
    match *o {
        ObstacleConfig::Circle { centre, radius } => Obstacle::Circle {
            center: centre,
            radius,
        },
        ObstacleConfig::Rect {
            centre,
            size,
            angle,
        } => Obstacle::Box {
            center: centre,
            half_extents: [0.5 * size[0], 0.5 * size[1]],
            angle,
        },
    }
}

/// The formation offset of robot pose `p` relative to the leader pose `l`.
pub fn offset_of(l: [f64; 3], p: [f64; 3]) -> Offset {
    let rel = Pose2::new(l[0], l[1], l[2]).relative(&Pose2::new(p[0], p[1], p[2]));
    Offset {
        x: rel.x,
        y: rel.y,
        psi: rel.theta,
    }
}

/// Circles covering the object in the formation frame (leader pose `l`).
pub fn object_footprint(world: &WorldConfig, l: [f64; 3]) -> Vec<([f64; 2], f64)> {
    let lp = Pose2::new(l[0], l[1], l[2]);
    let (pose, len, width) = match &world.object {
        Some(ObjectConfig::Table(t)) => {
            let c = [t.initial_pose[0], t.initial_pose[1]];
            return vec![(lp.inverse().transform_point(c), t.radius)];
        }
        Some(ObjectConfig::Box(b)) => (b.initial_pose, b.size[0], b.size[1]),
        Some(ObjectConfig::Board(b)) => (b.initial_pose, b.length, b.width),
        Some(ObjectConfig::Wall(_)) | None => return Vec::new(),
    };
    let op = Pose2::new(pose[0], pose[1], pose[2]);
    // Circles of diameter `width` along the length, enough to cover the rectangle.
    let n = (len / width).ceil().max(1.0) as usize;
    let r = (0.5 * width).hypot(0.5 * len / n as f64);
    (0..n)
        .map(|k| {
            let u = -0.5 * len + (k as f64 + 0.5) * len / n as f64;
            let w = op.transform_point([u, 0.0]);
            let rel = lp.inverse().transform_point(w);
            (rel, r)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const MIN: &str = r#"
title = "t"
[sim]
duration_s = 10
[world]
file = "../scenarios/worlds/exp1.toml"
[task]
leader = "A"
waypoints = [[5.0, 0.0]]
turn_radius_m = 1.5
clothoid_length_m = 0.5
v_max = 0.3
a_max = 0.2
alpha_max = 0.5
"#;

    #[test]
    fn a_minimal_scenario_parses_with_defaults() {
        let s = parse(MIN, Path::new("min.toml")).unwrap();
        assert_eq!(s.sim.bus_rate_hz, 50.0);
        assert_eq!(s.task.plan_samples, 21);
        assert!(s.success.require_complete);
    }

    #[test]
    fn errors_name_the_file_and_the_key() {
        let e = parse(
            &MIN.replace("v_max = 0.3", "v_max = -1"),
            Path::new("x.toml"),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("x.toml") && e.contains("task.v_max"), "{e}");
        let e = parse(
            &MIN.replace("leader = \"A\"", "leader = \"Z\""),
            Path::new("x.toml"),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("task.leader") && e.contains("`Z`"), "{e}");
        let e = parse(
            &MIN.replace("[task]", "[task]\nspeeed = 3"),
            Path::new("y.toml"),
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("y.toml") && e.contains("speeed") && e.contains("line"),
            "{e}"
        );
        let e = parse(
            &format!("{MIN}\n[[members]]\nname = \"Q\"\n"),
            Path::new("x.toml"),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("members[0].name"), "{e}");
    }

    #[test]
    fn faults_name_a_robot_a_process_and_a_time() {
        let fault =
            |body: &str| parse(&format!("{MIN}\n[[faults]]\n{body}\n"), Path::new("k.toml"));
        let s = fault("at_s = 8.5\nrobot = \"B\"\nprocess = \"arm-fw\"").unwrap();
        assert_eq!(
            s.faults,
            vec![FaultSection {
                at_s: 8.5,
                robot: "B".into(),
                process: FaultProcess::ArmFw
            }]
        );
        let e = fault("at_s = 1.0\nrobot = \"Q\"\nprocess = \"robotd\"")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("k.toml") && e.contains("faults[0].robot") && e.contains("`Q`"),
            "{e}"
        );
        let e = fault("at_s = -1.0\nrobot = \"A\"\nprocess = \"robotd\"")
            .unwrap_err()
            .to_string();
        assert!(e.contains("faults[0].at_s"), "{e}");
        let e = fault("at_s = 1.0\nrobot = \"A\"\nprocess = \"plant\"")
            .unwrap_err()
            .to_string();
        assert!(e.contains("k.toml") && e.contains("plant"), "{e}");
    }

    #[test]
    fn a_team_over_its_datagram_budget_is_refused() {
        // exp1: two members at 50 Hz, the leader 101 sent + 50 received.
        let with = |budget: &str| {
            parse(
                &MIN.replace(
                    "[task]",
                    &format!("[bus]\nbudget_datagrams_per_s = {budget}\n[task]"),
                ),
                Path::new("b.toml"),
            )
        };
        assert!(with("151").is_ok());
        let e = with("150").unwrap_err().to_string();
        assert!(
            e.contains("b.toml") && e.contains("bus.budget_datagrams_per_s") && e.contains("151"),
            "{e}"
        );
        assert!(with("0").is_err());
    }

    #[test]
    fn a_member_can_state_its_formation_pose() {
        let s = parse(
            &format!("{MIN}\n[[members]]\nname = \"B\"\nformation = [-1.5, 0.0, 0.0]\n"),
            Path::new("f.toml"),
        )
        .unwrap();
        assert_eq!(
            s.member("B").and_then(|m| m.formation),
            Some([-1.5, 0.0, 0.0])
        );
    }

    #[test]
    fn offsets_and_object_footprint_are_in_the_leader_frame() {
        let o = offset_of([1.3, 0.0, 0.0], [0.0, 0.0, 0.0]);
        assert!((o.x + 1.3).abs() < 1e-12 && o.y.abs() < 1e-12);
        let s = parse(MIN, Path::new("min.toml")).unwrap();
        let w = s.world(1);
        let fp = object_footprint(&w, w.robots[0].initial_pose);
        assert!(!fp.is_empty());
        // The box lies between the robots: behind the leader.
        assert!(fp.iter().all(|(c, _)| c[0] < 0.0 && c[0] > -1.3));
    }
}
