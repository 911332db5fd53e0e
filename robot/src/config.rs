//! The `robotd` daemon's configuration file: serde-able forms of [`RobotConfig`] and
//! [`Mission`] (the cores' own types carry wire enums and planner types without serde), plus
//! the daemon's ids, addresses and rates.
//!
//! Units follow the cores' fields one to one (times in ns where the core counts ns), so a file
//! written from a [`RobotConfig`] and read back gives the same core
//! ([`RobotdConfig::robot_config`], [`MissionFile::to_mission`]; tested).
//!
//! A file may list further tasks after `mission` (`[[mission.then]]`,
//! [`MissionFile::to_tasks`]); a file without them reads and writes exactly as before.
//!
//! Ids on the links (documented in `robotd --help`): robotd of member `n` is `n` on the team
//! bus and on its hardware links; its arm-fw is `256 + n`; the plant is `512`.

use crate::core::{MemberTask, Mission, RobotConfig};
use crate::detect::DetectConfig;
use crate::runtime::RuntimeConfig;
use palanquin_follower::FollowerConfig;
use palanquin_formation::obstacle::Obstacle;
use palanquin_formation::pose::Pose2;
use palanquin_leader::planner::PlannerConfig;
use palanquin_proto::message as m;
use serde::{Deserialize, Serialize};
use std::net::SocketAddr;
use std::path::PathBuf;

pub use palanquin_proto::ids::{ARM_FW_ID_BASE, PLANT_ID};

/// Everything one `robotd` needs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotdConfig {
    /// Member id, 1..=255.
    pub id: u16,
    /// Team id.
    #[serde(default = "default_team")]
    pub team: u16,
    /// Team key file (64 hex digits); relative to the config file.
    pub key_file: PathBuf,
    /// Control loop rate, Hz (default 100, DESIGN.md).
    #[serde(default = "default_control_rate")]
    pub control_rate_hz: f64,
    /// The team bus.
    pub bus: BusConfig,
    /// The link to the plant (the robot's platform drivers).
    pub plant: PlantLink,
    /// The link to the robot's arm-fw, if it has the active arm.
    #[serde(default)]
    pub arm_fw: Option<ArmFwLink>,
    /// Whether this robot's range scans are searched for obstacles (handover requests).
    #[serde(default)]
    pub detects_obstacles: bool,
    /// Once this robot's part is over (its last task complete, or a stop for any other
    /// reason) and the platform is at rest, keep running this long (s) so the repeated Stop
    /// (or Leave) reaches everyone, then exit (0 if its last task completed, 1 otherwise).
    /// Negative: never exit on a stop.
    #[serde(default = "default_linger")]
    pub exit_after_stop_s: f64,
    /// Where the controller's state goes as Telemetry (channel
    /// [`crate::telemetry::CHANNEL`]); none if absent.
    #[serde(default)]
    pub telemetry: Option<SocketAddr>,
    /// Telemetry rate, Hz (default 50; at most control_rate_hz).
    #[serde(default = "default_telemetry_rate")]
    pub telemetry_rate_hz: f64,
    /// The robot's parameters.
    pub robot: RobotSettings,
    /// The task.
    pub mission: MissionFile,
}

/// Team bus addresses and rate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BusConfig {
    /// robotd binds its team-bus socket here.
    pub bind: SocketAddr,
    /// The team-bus address of every other robot that may ever be a member (of any task);
    /// broadcasts go only to the current roster (unicast fan-out).
    pub peers: Vec<Peer>,
    /// Bus rate, Hz (default 50, DESIGN.md; the paper's IPX allowed at most 80 packets/s).
    #[serde(default = "default_bus_rate")]
    pub rate_hz: f64,
    /// Send every broadcast (Plan, the leader's Status, Task, Stop, ...) once to this IPv4
    /// multicast group instead of once per peer; datagrams to one member stay unicast. Every
    /// member of the team must have the same group. None (the default): unicast fan-out
    /// (Wi-Fi multicast is lossy and slow: no link-layer retries, the lowest rate).
    #[serde(default)]
    pub multicast: Option<Multicast>,
}

/// The team bus's multicast group ([`BusConfig::multicast`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Multicast {
    /// The group and its port (e.g. 239.255.77.1:7900; 239.0.0.0/8 is administratively
    /// scoped: it stays on the site).
    pub group: std::net::SocketAddrV4,
    /// The interface (its IPv4 address) the group is joined on and sent from: the host's
    /// address on the team's network (127.0.0.1 for a team on loopback).
    pub interface: std::net::Ipv4Addr,
    /// Hops a datagram may take (default 1: the team's own subnet).
    #[serde(default = "default_multicast_ttl")]
    pub ttl: u32,
}

fn default_multicast_ttl() -> u32 {
    1
}

/// One peer on the bus.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Peer {
    /// Its member id.
    pub id: u16,
    /// Its team-bus address.
    pub addr: SocketAddr,
}

/// The plant link.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantLink {
    /// robotd binds its hardware socket here (Odometry, RangeScan and ArmState arrive here).
    pub bind: SocketAddr,
    /// The plant's locomotion port for this robot (DriveCmd goes there).
    pub locomotion: SocketAddr,
    /// The shortest watchdog time a DriveCmd carries, ns (default 250 ms): while tracking a
    /// DriveCmd carries the robot's ride-through end instead when that is later.
    #[serde(default = "default_drive_timeout")]
    pub drive_timeout_ns: u32,
    /// Odometry older than this means the platform link is silent: the drive command is zero
    /// and the core is not ticked on stale data, ns (default 200 ms).
    #[serde(default = "default_odometry_timeout")]
    pub odometry_timeout_ns: u64,
}

/// The arm-fw link.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmFwLink {
    /// The arm-fw's address (ArmSetpoint goes there).
    pub addr: SocketAddr,
    /// ArmState older than this is not given to the core (it then sees no arm and stops the
    /// team), ns (default 100 ms).
    #[serde(default = "default_arm_timeout")]
    pub state_timeout_ns: u64,
}

/// [`RobotConfig`] without its id (the file's top-level `id`) and with a serde planner.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSettings {
    /// The platform tracker (its offset is taken from the mission).
    pub follower: FollowerConfig,
    /// Odometry feedback gain while leading, 1/s.
    pub leader_odom_kp: f64,
    /// The planner (used while leading).
    pub planner: PlannerConfig,
    /// Obstacle detection.
    #[serde(default)]
    pub detect: DetectConfig,
    /// A peer silent for longer than this stops the team, ns.
    pub peer_timeout_ns: u64,
    /// Delay from "every member heard" to the start of motion, ns.
    pub start_delay_ns: u64,
    /// Bus ticks over which an event message is repeated.
    pub event_repeats: u32,
    /// A grant not confirmed within this is re-sent, ns.
    pub grant_retry_ns: u64,
}

/// [`Mission`] in a file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MissionFile {
    /// Task id.
    pub task_id: u32,
    /// Member leading at the start.
    pub initial_leader: u16,
    /// Every member.
    pub members: Vec<MemberTask>,
    /// Start pose of the formation frame.
    pub start: Pose2,
    /// Waypoints, the goal last.
    pub waypoints: Vec<[f64; 2]>,
    /// Obstacles the initial leader knows of.
    #[serde(default)]
    pub known_obstacles: Vec<Obstacle>,
    /// Further tasks, in order, after this one (`[[mission.then]]`; only on the top-level
    /// mission). Each has the same keys; its `members` are the places that task has. The
    /// leader decides the roster between tasks: a robot with no place in the current task but
    /// one in a later task of its own file asks to join; a member whose file's next task has
    /// no place for it leaves after the current task. The team's leader at the end of a task
    /// forms the next roster and starts the next task, led by that task's `initial_leader` if
    /// it is in the roster, else by itself. Absent: one task, as before.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub then: Vec<MissionFile>,
    /// A whole task (issue 14): the team goes through its phases from gather to done instead
    /// of starting with the object held (`[mission.whole]`; only on a mission without `then`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub whole: Option<crate::core::WholeTask>,
    /// The whole task's approach from a dispersed start (`[mission.approach]`): the same
    /// problem in every member's file; each plans it alike. Needs `whole`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub approach: Option<palanquin_leader::approach::ApproachProblem>,
}

fn default_team() -> u16 {
    1
}
fn default_control_rate() -> f64 {
    100.0
}
fn default_telemetry_rate() -> f64 {
    50.0
}
fn default_bus_rate() -> f64 {
    50.0
}
fn default_linger() -> f64 {
    1.0
}
fn default_drive_timeout() -> u32 {
    250_000_000
}
fn default_odometry_timeout() -> u64 {
    crate::runtime::DEFAULT_ODOMETRY_TIMEOUT_NS
}
fn default_arm_timeout() -> u64 {
    crate::runtime::DEFAULT_ARM_STATE_TIMEOUT_NS
}

impl From<&Mission> for MissionFile {
    fn from(ms: &Mission) -> Self {
        MissionFile {
            task_id: ms.task_id,
            initial_leader: ms.initial_leader,
            members: ms.members.clone(),
            start: ms.start,
            waypoints: ms.waypoints.clone(),
            known_obstacles: ms.known_obstacles.clone(),
            then: Vec::new(),
            whole: None,
            approach: None,
        }
    }
}

impl MissionFile {
    /// A file of the sequence `tasks` (the first, with the others as `then`); `None` if empty.
    pub fn from_tasks(tasks: &[Mission]) -> Option<Self> {
        let (first, rest) = tasks.split_first()?;
        let mut f = MissionFile::from(first);
        f.then = rest.iter().map(MissionFile::from).collect();
        Some(f)
    }

    /// The sequence of tasks: this one, then each of `then` (their own `then` is not read:
    /// [`RobotdConfig::validate`] refuses it).
    pub fn to_tasks(&self) -> Vec<Mission> {
        std::iter::once(self.to_mission())
            .chain(self.then.iter().map(MissionFile::to_mission))
            .collect()
    }

    /// The core's mission (this task alone, without `then`).
    pub fn to_mission(&self) -> Mission {
        Mission {
            task_id: self.task_id,
            initial_leader: self.initial_leader,
            members: self.members.clone(),
            start: self.start,
            waypoints: self.waypoints.clone(),
            known_obstacles: self.known_obstacles.clone(),
        }
    }
}

impl From<&RobotConfig> for RobotSettings {
    fn from(c: &RobotConfig) -> Self {
        RobotSettings {
            follower: c.follower.clone(),
            leader_odom_kp: c.leader_odom_kp,
            planner: c.planner.clone(),
            detect: c.detect,
            peer_timeout_ns: c.peer_timeout_ns,
            start_delay_ns: c.start_delay_ns,
            event_repeats: c.event_repeats,
            grant_retry_ns: c.grant_retry_ns,
        }
    }
}

/// A configuration problem: the key and what is wrong with it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ConfigProblem {
    /// Dotted key, e.g. `bus.peers[1].id`.
    pub key: String,
    /// What is wrong.
    pub message: String,
}

impl std::fmt::Display for ConfigProblem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.key, self.message)
    }
}

impl std::error::Error for ConfigProblem {}

fn problem(key: impl Into<String>, message: impl Into<String>) -> ConfigProblem {
    ConfigProblem {
        key: key.into(),
        message: message.into(),
    }
}

impl RobotdConfig {
    /// The core this file describes (its tasks, whole task and approach), as robotd builds it;
    /// `None` if this robot is a member of no task.
    pub fn core(&self) -> Option<crate::RobotCore> {
        let mut core = crate::RobotCore::with_tasks(self.robot_config(), self.mission.to_tasks())?;
        if let Some(w) = self.mission.whole {
            core = core.with_whole_task(w);
        }
        if let Some(p) = &self.mission.approach {
            core = core.with_approach(p);
        }
        Some(core)
    }

    /// The core's parameters.
    pub fn robot_config(&self) -> RobotConfig {
        let r = &self.robot;
        RobotConfig {
            id: self.id,
            follower: r.follower.clone(),
            leader_odom_kp: r.leader_odom_kp,
            planner: r.planner.clone(),
            detect: r.detect,
            peer_timeout_ns: r.peer_timeout_ns,
            start_delay_ns: r.start_delay_ns,
            event_repeats: r.event_repeats,
            bus_rate_hz: self.bus.rate_hz,
            grant_retry_ns: r.grant_retry_ns,
        }
    }

    /// The runtime's parameters (robot::runtime).
    pub fn runtime_config(&self) -> RuntimeConfig {
        RuntimeConfig {
            control_rate_hz: self.control_rate_hz,
            bus_rate_hz: self.bus.rate_hz,
            odometry_timeout_ns: self.plant.odometry_timeout_ns,
            arm_state_timeout_ns: self.arm_fw.as_ref().map(|a| a.state_timeout_ns),
            detects_obstacles: self.detects_obstacles,
            exit_after_stop_s: self.exit_after_stop_s,
            peers: self.bus.peers.iter().map(|p| p.id).collect(),
        }
    }

    /// Checks what the types cannot: ids, rates, membership, peers.
    pub fn validate(&self) -> Result<(), ConfigProblem> {
        if self.id == 0 || self.id > 255 {
            return Err(problem("id", format!("{}: must be 1..=255", self.id)));
        }
        for (key, v) in [
            ("control_rate_hz", self.control_rate_hz),
            ("bus.rate_hz", self.bus.rate_hz),
            ("telemetry_rate_hz", self.telemetry_rate_hz),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= 10_000.0) {
                return Err(problem(key, format!("{v}: must be in (0, 10000] Hz")));
            }
        }
        if self.bus.rate_hz > self.control_rate_hz {
            return Err(problem(
                "bus.rate_hz",
                format!(
                    "{}: at most control_rate_hz ({}): the bus is polled from the control loop",
                    self.bus.rate_hz, self.control_rate_hz
                ),
            ));
        }
        if self.telemetry_rate_hz > self.control_rate_hz {
            return Err(problem(
                "telemetry_rate_hz",
                format!(
                    "{}: at most control_rate_hz ({}): telemetry is sent from the control loop",
                    self.telemetry_rate_hz, self.control_rate_hz
                ),
            ));
        }
        if let Some(mc) = &self.bus.multicast {
            if !mc.group.ip().is_multicast() {
                return Err(problem(
                    "bus.multicast.group",
                    format!("{}: not an IPv4 multicast address (224.0.0.0/4)", mc.group),
                ));
            }
            if mc.group.port() == 0 {
                return Err(problem("bus.multicast.group", "needs a port"));
            }
            if mc.interface.is_multicast() || mc.interface.is_unspecified() {
                return Err(problem(
                    "bus.multicast.interface",
                    format!(
                        "{}: the address of this host's interface on the team's network",
                        mc.interface
                    ),
                ));
            }
            if mc.ttl == 0 || mc.ttl > 255 {
                return Err(problem(
                    "bus.multicast.ttl",
                    format!("{}: must be 1..=255", mc.ttl),
                ));
            }
        }
        if !self.exit_after_stop_s.is_finite() {
            return Err(problem("exit_after_stop_s", "must be a finite number"));
        }
        let tasks: Vec<(String, &MissionFile)> =
            std::iter::once(("mission".to_string(), &self.mission))
                .chain(
                    self.mission
                        .then
                        .iter()
                        .enumerate()
                        .map(|(i, t)| (format!("mission.then[{i}]"), t)),
                )
                .collect();
        let mut me: Option<(&str, &MemberTask)> = None;
        if self.mission.whole.is_some() && !self.mission.then.is_empty() {
            return Err(problem(
                "mission.whole",
                "a whole task is the mission's only task (no mission.then)",
            ));
        }
        if self.mission.approach.is_some() && self.mission.whole.is_none() {
            return Err(problem(
                "mission.approach",
                "an approach belongs to a whole task (mission.whole)",
            ));
        }
        if let Some(w) = &self.mission.whole {
            let positive = [
                ("lift_speed", w.lift_speed),
                ("squeeze_ramp_s", w.squeeze_ramp_s),
                ("retreat_speed", w.retreat_speed),
                ("lift_tol", w.lift_tol),
                ("force_tol", w.force_tol),
                ("load_gone", w.load_gone),
                ("grasp_timeout_s", w.grasp_timeout_s),
            ];
            let nonneg = [
                ("lift_height", w.lift_height),
                ("settle_s", w.settle_s),
                ("open_gap_m", w.open_gap_m),
                ("retreat_m", w.retreat_m),
            ];
            for (k, v) in positive {
                if !(v.is_finite() && v > 0.0) {
                    return Err(problem(format!("mission.whole.{k}"), "must be > 0"));
                }
            }
            if !(w.lower_to.is_finite() && w.lower_to <= 0.0) {
                return Err(problem(
                    "mission.whole.lower_to",
                    "must be <= 0 (below the grasp height)",
                ));
            }
            for (k, v) in nonneg {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(problem(format!("mission.whole.{k}"), "must be >= 0"));
                }
            }
        }
        for (k, (key, ms)) in tasks.iter().enumerate() {
            if k > 0 && !ms.then.is_empty() {
                return Err(problem(
                    format!("{key}.then"),
                    "further tasks go in mission.then, not nested",
                ));
            }
            if tasks[..k].iter().any(|(_, t)| t.task_id == ms.task_id) {
                return Err(problem(
                    format!("{key}.task_id"),
                    format!("{}: used by an earlier task", ms.task_id),
                ));
            }
            for (i, a) in ms.members.iter().enumerate() {
                if ms.members[..i].iter().any(|b| b.id == a.id) {
                    return Err(problem(
                        format!("{key}.members[{i}].id"),
                        format!("{}: listed twice", a.id),
                    ));
                }
            }
            if ms.members.len() > usize::from(palanquin_proto::ids::MAX_MEMBER_ID) {
                return Err(problem(
                    format!("{key}.members"),
                    format!(
                        "{} members: a team has at most {}",
                        ms.members.len(),
                        palanquin_proto::ids::MAX_MEMBER_ID
                    ),
                ));
            }
            if !ms.members.iter().any(|m| m.id == ms.initial_leader) {
                return Err(problem(
                    format!("{key}.initial_leader"),
                    format!("{}: not a member", ms.initial_leader),
                ));
            }
            if ms.waypoints.is_empty() {
                return Err(problem(
                    format!("{key}.waypoints"),
                    "at least one waypoint (the goal)",
                ));
            }
            if let Some(mb) = ms.members.iter().find(|m| m.id == self.id) {
                match me {
                    None => me = Some((key.as_str(), mb)),
                    Some((first, m0)) if m0.arm != mb.arm || m0.platform != mb.platform => {
                        return Err(problem(
                            format!("{key}.members"),
                            format!(
                                "robot {}: its platform or arm differs from its place in {first}",
                                self.id
                            ),
                        ));
                    }
                    Some(_) => {}
                }
            }
        }
        let Some((_, me)) = me else {
            return Err(problem(
                "mission.members",
                format!("no member with this robot's id {} in any task", self.id),
            ));
        };
        for (i, p) in self.bus.peers.iter().enumerate() {
            if p.id == self.id {
                return Err(problem(
                    format!("bus.peers[{i}].id"),
                    format!("{}: this robot's own id", p.id),
                ));
            }
            if !tasks
                .iter()
                .any(|(_, ms)| ms.members.iter().any(|m| m.id == p.id))
            {
                return Err(problem(
                    format!("bus.peers[{i}].id"),
                    format!("{}: not a member of any task", p.id),
                ));
            }
        }
        for (key, ms) in &tasks {
            for m in &ms.members {
                if m.id != self.id && !self.bus.peers.iter().any(|p| p.id == m.id) {
                    return Err(problem(
                        "bus.peers",
                        format!("member {} of {key} has no address", m.id),
                    ));
                }
            }
        }
        match (me.arm, &self.arm_fw) {
            (m::ArmKind::Active, None) => {
                return Err(problem(
                    "arm_fw",
                    "this member has the active arm: give its arm-fw",
                ));
            }
            (m::ArmKind::PassiveRevolute | m::ArmKind::Fork | m::ArmKind::None, Some(_)) => {
                return Err(problem("arm_fw", "this member has no active arm"));
            }
            _ => {}
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use palanquin_follower::{DiffReference, PlatformKind};
    use palanquin_formation::drive::LookAhead;
    use palanquin_formation::member::Offset;
    use palanquin_leader::path::TurnSpec;
    use palanquin_leader::profile::{Limits, MemberLimits};
    use palanquin_leader::route::FootCircle;

    fn sample() -> (RobotConfig, Mission) {
        let sp = m::ArmSetpoint {
            mode: m::ArmMode::Stiffness,
            x0: m::ArmPose {
                x_a: 0.254,
                y_a: 0.568,
                theta_a: 0.0,
            },
            stiffness: m::Stiffness::diagonal(350.0, 525.0, 90.0),
            preload: m::Wrench {
                fx: 0.0,
                fy: 44.0,
                mz: 0.0,
            },
            force: m::Wrench::default(),
        };
        let mission = Mission {
            task_id: 7,
            initial_leader: 1,
            members: vec![
                MemberTask {
                    id: 1,
                    platform: m::PlatformKind::Omni,
                    arm: m::ArmKind::Fork,
                    offset: Offset {
                        x: 1.3,
                        y: 0.0,
                        psi: 0.0,
                    },
                    arm_setpoint: sp,
                },
                MemberTask {
                    id: 2,
                    platform: m::PlatformKind::Diff,
                    arm: m::ArmKind::Active,
                    offset: Offset::default(),
                    arm_setpoint: sp,
                },
            ],
            start: Pose2::new(0.0, 0.0, 0.0),
            waypoints: vec![[3.4, 0.0], [3.4, 3.0]],
            known_obstacles: vec![Obstacle::Circle {
                center: [2.0, 1.0],
                radius: 0.3,
            }],
        };
        let cfg = RobotConfig {
            id: 2,
            follower: FollowerConfig {
                platform: PlatformKind::Diff,
                offset: Offset::default(),
                look_ahead: LookAhead {
                    gain: 1.0,
                    home: [0.254, 0.568],
                    enabled: true,
                },
                diff_reference: DiffReference::RigidPoint,
                omni_kp: 1.0,
                omni_ktheta: 1.0,
                odom_kp: 0.0,
                v_max: 0.5,
                omega_max: 1.0,
                stop_duration_s: 2.0,
                stale_after_ns: 60_000_000,
                velocity_lag_s: 0.1,
            },
            leader_odom_kp: 0.0,
            planner: PlannerConfig {
                turn: TurnSpec {
                    radius: 1.5,
                    clothoid_length: 0.5,
                },
                min_radius: 0.75,
                limits: Limits {
                    v_max: 0.3,
                    a_max: 0.2,
                    d_max: 0.2,
                    alpha_max: 0.5,
                    members: vec![MemberLimits {
                        point: [0.0, 0.0],
                        v_max: 0.5,
                        a_max: 0.5,
                        a_lat_max: 0.5,
                        omega_max: 1.0,
                    }],
                },
                footprint: vec![FootCircle {
                    center: [0.5, 0.0],
                    radius: 0.4,
                }],
                clearance: 0.2,
                splice_lead_ns: 300_000_000,
                spacing_ns: 100_000_000,
                samples: 21,
            },
            detect: DetectConfig::default(),
            peer_timeout_ns: 300_000_000,
            start_delay_ns: 1_000_000_000,
            event_repeats: 5,
            bus_rate_hz: 50.0,
            grant_retry_ns: 500_000_000,
        };
        (cfg, mission)
    }

    fn file(cfg: &RobotConfig, mission: &Mission) -> RobotdConfig {
        RobotdConfig {
            id: cfg.id,
            team: 1,
            key_file: "team.key".into(),
            control_rate_hz: 100.0,
            bus: BusConfig {
                multicast: None,
                bind: "127.0.0.1:7202".parse().unwrap(),
                peers: vec![Peer {
                    id: 1,
                    addr: "127.0.0.1:7201".parse().unwrap(),
                }],
                rate_hz: 50.0,
            },
            plant: PlantLink {
                bind: "127.0.0.1:7212".parse().unwrap(),
                locomotion: "127.0.0.1:7102".parse().unwrap(),
                drive_timeout_ns: default_drive_timeout(),
                odometry_timeout_ns: default_odometry_timeout(),
            },
            arm_fw: Some(ArmFwLink {
                addr: "127.0.0.1:7302".parse().unwrap(),
                state_timeout_ns: default_arm_timeout(),
            }),
            detects_obstacles: true,
            exit_after_stop_s: 1.0,
            telemetry: None,
            telemetry_rate_hz: 50.0,
            robot: cfg.into(),
            mission: mission.into(),
        }
    }

    #[test]
    fn toml_round_trip_gives_the_same_core_inputs() {
        let (cfg, mission) = sample();
        let f = file(&cfg, &mission);
        let text = toml::to_string(&f).expect("serialises");
        let back: RobotdConfig = toml::from_str(&text).expect("parses");
        assert_eq!(back, f);
        assert_eq!(back.robot_config(), cfg);
        assert_eq!(back.mission.to_mission(), mission);
        assert_eq!(back.validate(), Ok(()));
    }

    #[test]
    fn problems_name_the_key() {
        let (cfg, mission) = sample();
        let mut f = file(&cfg, &mission);
        f.bus.peers[0].id = 9;
        assert_eq!(f.validate().unwrap_err().key, "bus.peers[0].id");
        let mut f = file(&cfg, &mission);
        f.bus.peers.clear();
        let e = f.validate().unwrap_err();
        assert_eq!(e.key, "bus.peers");
        assert!(e.message.contains("member 1"), "{e}");
        let mut f = file(&cfg, &mission);
        f.arm_fw = None;
        assert_eq!(f.validate().unwrap_err().key, "arm_fw");
        let mut f = file(&cfg, &mission);
        f.bus.rate_hz = 200.0;
        assert_eq!(f.validate().unwrap_err().key, "bus.rate_hz");
        let mut f = file(&cfg, &mission);
        f.id = 3;
        assert_eq!(f.validate().unwrap_err().key, "mission.members");
        // A multicast group: a group address with a port, a host's interface, 1..=255 hops.
        let group = |g: &str, iface: &str, ttl: u32| {
            let mut f = file(&cfg, &mission);
            f.bus.multicast = Some(Multicast {
                group: g.parse().unwrap(),
                interface: iface.parse().unwrap(),
                ttl,
            });
            f.validate().err().map(|e| e.key)
        };
        for (g, iface, ttl, refused) in [
            ("239.255.77.1:7900", "127.0.0.1", 1, None),
            ("10.0.0.1:7900", "127.0.0.1", 1, Some("bus.multicast.group")),
            (
                "239.255.77.1:0",
                "127.0.0.1",
                1,
                Some("bus.multicast.group"),
            ),
            (
                "239.255.77.1:7900",
                "0.0.0.0",
                1,
                Some("bus.multicast.interface"),
            ),
            (
                "239.255.77.1:7900",
                "127.0.0.1",
                0,
                Some("bus.multicast.ttl"),
            ),
        ] {
            assert_eq!(
                group(g, iface, ttl),
                refused.map(String::from),
                "{g} {iface} {ttl}"
            );
        }
        let text = "group = \"239.255.77.1:7900\"\ninterface = \"127.0.0.1\"\n";
        let mc: Multicast = toml::from_str(text).unwrap();
        assert_eq!(mc.ttl, 1, "one hop by default");
    }

    /// The sample's mission, then a second task with a place for robot 3 as well.
    fn two_tasks(mission: &Mission) -> Vec<Mission> {
        let mut second = mission.clone();
        second.task_id = 8;
        second.start = Pose2::new(3.4, 3.0, 1.57);
        second.waypoints = vec![[3.4, 6.0]];
        second.known_obstacles.clear();
        let mut third = second.members[0];
        third.id = 3;
        third.offset = Offset {
            x: 0.65,
            y: 0.7,
            psi: 0.0,
        };
        second.members.push(third);
        vec![mission.clone(), second]
    }

    #[test]
    fn further_tasks_round_trip_as_mission_then() {
        let (cfg, mission) = sample();
        let tasks = two_tasks(&mission);
        let mut f = file(&cfg, &mission);
        f.mission = MissionFile::from_tasks(&tasks).unwrap();
        f.bus.peers.push(Peer {
            id: 3,
            addr: "127.0.0.1:7203".parse().unwrap(),
        });
        let text = toml::to_string(&f).expect("serialises");
        assert!(text.contains("[[mission.then]]"), "{text}");
        let back: RobotdConfig = toml::from_str(&text).expect("parses");
        assert_eq!(back, f);
        assert_eq!(back.mission.to_tasks(), tasks);
        assert_eq!(back.mission.to_mission(), mission);
        assert_eq!(back.validate(), Ok(()));
        // A standby robot: a place only in the second task.
        let mut standby = back.clone();
        standby.id = 3;
        standby.arm_fw = None;
        standby.bus.peers = vec![
            Peer {
                id: 1,
                addr: "127.0.0.1:7201".parse().unwrap(),
            },
            Peer {
                id: 2,
                addr: "127.0.0.1:7202".parse().unwrap(),
            },
        ];
        assert_eq!(standby.validate(), Ok(()));
        assert!(MissionFile::from_tasks(&[]).is_none());
    }

    #[test]
    fn a_file_without_further_tasks_reads_and_writes_as_before() {
        let (cfg, mission) = sample();
        let f = file(&cfg, &mission);
        let text = toml::to_string(&f).expect("serialises");
        assert!(!text.contains("then"), "no new key in a one-task file");
        let back: RobotdConfig = toml::from_str(&text).expect("parses");
        assert_eq!(back.mission.to_tasks(), vec![mission]);
    }

    #[test]
    fn problems_in_further_tasks_name_their_key() {
        let (cfg, mission) = sample();
        let tasks = two_tasks(&mission);
        let base = {
            let mut f = file(&cfg, &mission);
            f.mission = MissionFile::from_tasks(&tasks).unwrap();
            f
        };
        // Robot 3 has a place in the second task but no address.
        let e = base.validate().unwrap_err();
        assert_eq!(e.key, "bus.peers");
        assert!(e.message.contains("member 3 of mission.then[0]"), "{e}");
        let mut f = base.clone();
        f.mission.then[0].members.truncate(2);
        assert_eq!(f.validate(), Ok(()));
        let mut g = f.clone();
        g.mission.then[0].task_id = g.mission.task_id;
        assert_eq!(g.validate().unwrap_err().key, "mission.then[0].task_id");
        let mut g = f.clone();
        g.mission.then[0].waypoints.clear();
        assert_eq!(g.validate().unwrap_err().key, "mission.then[0].waypoints");
        let mut g = f.clone();
        g.mission.then[0].initial_leader = 9;
        assert_eq!(
            g.validate().unwrap_err().key,
            "mission.then[0].initial_leader"
        );
        let mut g = f.clone();
        let nested = g.mission.then[0].clone();
        g.mission.then[0].then.push(nested);
        assert_eq!(g.validate().unwrap_err().key, "mission.then[0].then");
        let mut g = f.clone();
        g.mission.then[0].members[1].arm = m::ArmKind::Fork;
        let e = g.validate().unwrap_err();
        assert_eq!(e.key, "mission.then[0].members");
        assert!(
            e.message.contains("differs from its place in mission"),
            "{e}"
        );
        let mut g = f.clone();
        let dup = g.mission.then[0].members[0];
        g.mission.then[0].members.push(dup);
        assert_eq!(
            g.validate().unwrap_err().key,
            "mission.then[0].members[2].id"
        );
        // Robot 2 in no task at all.
        let mut g = f;
        g.mission.members.retain(|m| m.id != 2);
        g.mission.initial_leader = 1;
        g.mission.then[0].members.retain(|m| m.id != 2);
        let e = g.validate().unwrap_err();
        assert_eq!(e.key, "mission.members");
        assert!(e.message.contains("in any task"), "{e}");
    }

    #[test]
    fn unknown_keys_are_refused_with_their_name() {
        let (cfg, mission) = sample();
        let text = toml::to_string(&file(&cfg, &mission)).expect("serialises");
        let bad = text.replacen("control_rate_hz", "control_rate", 1);
        let e = toml::from_str::<RobotdConfig>(&bad)
            .unwrap_err()
            .to_string();
        assert!(e.contains("control_rate"), "{e}");
    }
}
