//! What a run records: the data model shared by `sim`, `run` and the report writer.
//!
//! A [`RunRecord`] holds the scenario's identity, the metrics ([`Summary`]), fixed-rate time
//! series per robot and for the object, the planned paths, the obstacles, and the events
//! (handovers, stops, failures, the task's phases). Everything is SI: metres, radians,
//! newtons, seconds.

use serde::{Deserialize, Serialize};

/// One robot's sample at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RobotSample {
    /// Simulated time, s.
    pub t: f64,
    /// True platform pose (x, y, theta), world frame.
    pub pose: [f64; 3],
    /// Odometry pose estimate in the plan frame (x, y, theta).
    pub estimate: [f64; 3],
    /// The tracked point's reference Q (plan frame): arm home point for a differential drive,
    /// nominal pose for an omnidirectional platform.
    pub q_ref: [f64; 2],
    /// Where the tracked point actually is, world frame (P for the compliant arm's robot:
    /// the palm; the platform point otherwise).
    pub p_actual: [f64; 2],
    /// Arm effector pose in the arm frame (x_a, y_a, theta_a); zeros without an active arm.
    pub arm: [f64; 3],
    /// Wrench applied by the effector on the object (Fx, Fy, Mz), arm / effector frame.
    pub wrench: [f64; 3],
    /// Desired wrench (preload in stiffness mode, f_des in force mode).
    pub wrench_desired: [f64; 3],
    /// Commanded body velocity (vx, vy, omega).
    pub cmd: [f64; 3],
    /// Feed-forward ("ideal") body velocity (vx, vy, omega).
    pub ideal: [f64; 3],
    /// 1 while this robot leads, else 0.
    pub leader: u8,
    /// The arm pose the controller used (the arm-fw's estimate from its ArmState: x_a, y_a,
    /// theta_a); zeros without an active arm or before the first state.
    #[serde(default)]
    pub arm_est: [f64; 3],
    /// The follower's mode: 0 waiting, 1 tracking, 2 stopping, 3 stopped.
    #[serde(default)]
    pub mode: u8,
}

/// The object's sample at one instant.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ObjectSample {
    /// Simulated time, s.
    pub t: f64,
    /// Pose of the object's centre (x, y, phi).
    pub pose: [f64; 3],
    /// Normal force at each robot's contact, N, in the world's order.
    pub normal: Vec<f64>,
    /// Board: largest bending stress as a fraction of the break limit (0 for a box).
    pub bending_ratio: f64,
}

/// A robot's identity in the record.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RobotInfo {
    /// Member id on the bus.
    pub id: u16,
    /// Name (the paper's robot letter).
    pub name: String,
    /// "diff" or "omni".
    pub platform: String,
    /// "active", "passive_revolute" or "fork".
    pub arm: String,
    /// Arm home in the arm frame (x_a, y_a), for plots of the arm against home.
    pub arm_home: [f64; 2],
}

/// An obstacle for plotting: a circle (centre, radius) or a box (centre, half extents, angle).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "snake_case")]
pub enum ObstacleShape {
    /// Circle.
    Circle {
        /// Centre, m.
        center: [f64; 2],
        /// Radius, m.
        radius: f64,
        /// Known to the initial leader's plan (false: hidden, found by sensing).
        known: bool,
    },
    /// Rotated rectangle.
    Box {
        /// Centre, m.
        center: [f64; 2],
        /// Half extents, m.
        half_extents: [f64; 2],
        /// Rotation, rad.
        angle: f64,
        /// Known to the initial leader's plan.
        known: bool,
    },
}

/// Something that happened.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// Simulated time, s.
    pub t: f64,
    /// Robot concerned (0 = the world / team).
    pub robot: u16,
    /// Kind: "handover", "stop", "failure", "request", "plan_failed"; for the task's phases
    /// (see [`crate::phases`]) "phase" and "phase_done" (detail: the phase's name) and
    /// "abort" (robot 0, detail: why).
    pub kind: String,
    /// Human-readable detail.
    pub detail: String,
}

/// Datagram counts of one directed link.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LinkStats {
    /// Sender id.
    pub from: u16,
    /// Receiver id.
    pub to: u16,
    /// Datagrams sent on the link.
    pub sent: u64,
    /// Lost in the network model.
    pub lost: u64,
    /// Accepted by the receiver's verifier.
    pub accepted: u64,
    /// Rejected by the receiver's verifier (any reason).
    pub rejected: u64,
}

/// Max and RMS of one quantity.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Stat {
    /// Largest absolute value.
    pub max: f64,
    /// Root mean square.
    pub rms: f64,
}

/// One stop of the team: from the first member's stop until every platform is at rest.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StopMetrics {
    /// When the first member stopped, s.
    pub t: f64,
    /// The member that stopped first.
    pub robot: u16,
    /// Its cause as that member gives it, e.g. "PeerLost (member 2)".
    pub cause: String,
    /// From the first member's stop to the last one's, s (how together the team stopped).
    pub spread_s: f64,
    /// From the first member's stop until every platform was at rest, s (`None`: still moving
    /// when the run ended).
    pub duration_s: Option<f64>,
    /// Largest formation error during the stop, m (as [`Summary::formation_err`]).
    pub formation_err_max_m: f64,
    /// Per robot with the active arm: its largest deviation from home during the stop
    /// (|x_a| m, |y_a| m, |theta_a| rad).
    pub arm_dev_max: Vec<(u16, [f64; 3])>,
}

/// One phase of the task as the team went through it, from the members' "phase" events
/// (computed by [`crate::phases::phase_metrics`]).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PhaseMetrics {
    /// The phase's snake_case name ("gather", "carry", "lower", ...).
    pub phase: String,
    /// When the first member entered it, s.
    pub start_s: f64,
    /// When the last member left it (entered its next phase, or the run ended), s.
    pub end_s: f64,
    /// `end_s - start_s`, s.
    pub duration_s: f64,
    /// From the first member's entry to the last one's, s (how together the team entered it).
    pub entry_spread_s: f64,
    /// Members that entered it.
    pub members: usize,
    /// Members that confirmed their part of it done (a "phase_done" event).
    pub confirmed: usize,
    /// Largest contact normal force of any contact from `start_s` to `end_s`, N (`None`: no
    /// object sample in that time, e.g. a team without an object).
    pub squeeze_max_n: Option<f64>,
    /// Per robot with the active arm: its largest deviation from home from `start_s` to
    /// `end_s` (|x_a| m, |y_a| m, |theta_a| rad; see [`RobotInfo::arm_deviation`]).
    pub arm_dev_max: Vec<(u16, [f64; 3])>,
    /// Entered under an abort: its first member entered it at or after the leader's abort.
    pub aborted: bool,
}

/// Per-robot metrics.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RobotMetrics {
    /// Member id.
    pub id: u16,
    /// Name.
    pub name: String,
    /// Arm deviation from home: x_a (m), y_a (m), theta_a (rad). Active arm only.
    pub arm_dev: Option<[Stat; 3]>,
    /// Internal-force error |f - f_desired| per component (N, N, N m). Active arm only.
    pub force_err: Option<[Stat; 3]>,
    /// Distance between the tracked point's true position (ground truth) and its reference,
    /// m, while tracking a plan (the look-ahead robot: its palm P against Q on its platform).
    pub tracking_err: Stat,
    /// Distance between the robot's own estimate of its tracked point (odometry aligned to
    /// the plan) and the point's true position, m, while tracking a plan.
    #[serde(default)]
    pub estimate_err: Stat,
    /// Oldest plan this robot had to use, s.
    pub oldest_plan_s: f64,
}

/// The metrics of one run (written as `summary.json`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Seed of the run.
    pub seed: u64,
    /// Whether the task succeeded (see the scenario docs for the definition).
    pub success: bool,
    /// First failure's reason, if any.
    pub failure: Option<String>,
    /// First failure's time, s.
    pub failure_time: Option<f64>,
    /// Why the team stopped, if it did.
    pub stop_reason: Option<String>,
    /// Simulated time, s.
    pub duration_s: f64,
    /// Distance the object's centre travelled, m.
    pub distance_carried_m: f64,
    /// Formation error: largest deviation of any member's true pose from its nominal place
    /// relative to the leader's true pose, m.
    pub formation_err: Stat,
    /// Smallest clearance between any platform or the object and any obstacle, m (None
    /// without obstacles).
    pub min_clearance_m: Option<f64>,
    /// Times of handovers, s.
    pub handovers_s: Vec<f64>,
    /// Per-robot metrics.
    pub robots: Vec<RobotMetrics>,
    /// Every stop of the team, in order (the task's end included).
    #[serde(default)]
    pub stops: Vec<StopMetrics>,
    /// Per-link datagram counts.
    pub links: Vec<LinkStats>,
    /// The task's phases in the order the team entered them (empty for a run without phase
    /// events; not written to `summary.json` then, so such a summary is what it always was).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub phases: Vec<PhaseMetrics>,
    /// Wall-clock time of the simulation, s (excluded from determinism checks).
    #[serde(skip)]
    pub wall_s: f64,
}

impl RobotInfo {
    /// Whether this robot carries the actively controlled compliant arm (the paper's robot B),
    /// the only arm whose pose and wrench are controlled and plotted against home / desired.
    pub fn has_active_arm(&self) -> bool {
        self.arm == "active"
    }

    /// The arm's deviation from home for the effector pose `arm` (x_a, y_a, theta_a, arm
    /// frame): `(x_a - home_x, y_a - home_y, theta_a)`, m, m, rad; theta_a's home is 0, as in
    /// the paper's figures. The one definition of the arm-deviation metrics (their maxima take
    /// its absolute value).
    pub fn arm_deviation(&self, arm: [f64; 3]) -> [f64; 3] {
        [arm[0] - self.arm_home[0], arm[1] - self.arm_home[1], arm[2]]
    }
}

impl Summary {
    /// The path of the first non-finite number (NaN or infinite) in the summary, e.g.
    /// `robots[1].force_err[2].rms`, or `None` when every number is finite.
    ///
    /// JSON has no NaN or infinity (serde_json writes `null`), so a summary with one would not
    /// round-trip through `summary.json`; the report writer refuses it with this path.
    pub fn first_non_finite(&self) -> Option<String> {
        fn stat(path: &str, s: &Stat) -> Option<String> {
            if !s.max.is_finite() {
                Some(format!("{path}.max"))
            } else if !s.rms.is_finite() {
                Some(format!("{path}.rms"))
            } else {
                None
            }
        }
        fn value(path: &str, v: f64) -> Option<String> {
            (!v.is_finite()).then(|| path.to_string())
        }
        let mut found = value("duration_s", self.duration_s)
            .or_else(|| value("distance_carried_m", self.distance_carried_m))
            .or_else(|| self.failure_time.and_then(|v| value("failure_time", v)))
            .or_else(|| stat("formation_err", &self.formation_err))
            .or_else(|| {
                self.min_clearance_m
                    .and_then(|v| value("min_clearance_m", v))
            });
        for (i, &t) in self.handovers_s.iter().enumerate() {
            found = found.or_else(|| value(&format!("handovers_s[{i}]"), t));
        }
        for (i, r) in self.robots.iter().enumerate() {
            let base = format!("robots[{i}]");
            for (name, stats) in [("arm_dev", &r.arm_dev), ("force_err", &r.force_err)] {
                if let Some(stats) = stats {
                    for (k, s) in stats.iter().enumerate() {
                        found = found.or_else(|| stat(&format!("{base}.{name}[{k}]"), s));
                    }
                }
            }
            found = found
                .or_else(|| stat(&format!("{base}.tracking_err"), &r.tracking_err))
                .or_else(|| stat(&format!("{base}.estimate_err"), &r.estimate_err))
                .or_else(|| value(&format!("{base}.oldest_plan_s"), r.oldest_plan_s));
        }
        for (i, s) in self.stops.iter().enumerate() {
            let base = format!("stops[{i}]");
            found = found
                .or_else(|| value(&format!("{base}.t"), s.t))
                .or_else(|| value(&format!("{base}.spread_s"), s.spread_s))
                .or_else(|| {
                    s.duration_s
                        .and_then(|d| value(&format!("{base}.duration_s"), d))
                })
                .or_else(|| {
                    value(
                        &format!("{base}.formation_err_max_m"),
                        s.formation_err_max_m,
                    )
                });
            for (j, (_, d)) in s.arm_dev_max.iter().enumerate() {
                for (k, v) in d.iter().enumerate() {
                    found = found.or_else(|| value(&format!("{base}.arm_dev_max[{j}][{k}]"), *v));
                }
            }
        }
        for (i, p) in self.phases.iter().enumerate() {
            let base = format!("phases[{i}]");
            found = found
                .or_else(|| value(&format!("{base}.start_s"), p.start_s))
                .or_else(|| value(&format!("{base}.end_s"), p.end_s))
                .or_else(|| value(&format!("{base}.duration_s"), p.duration_s))
                .or_else(|| value(&format!("{base}.entry_spread_s"), p.entry_spread_s))
                .or_else(|| {
                    p.squeeze_max_n
                        .and_then(|v| value(&format!("{base}.squeeze_max_n"), v))
                });
            for (j, (_, d)) in p.arm_dev_max.iter().enumerate() {
                for (k, v) in d.iter().enumerate() {
                    found = found.or_else(|| value(&format!("{base}.arm_dev_max[{j}][{k}]"), *v));
                }
            }
        }
        found
    }
}

/// Everything a run produced.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// Scenario title (for the report's heading).
    pub title: String,
    /// Scenario description (free text from the scenario file).
    pub description: String,
    /// The robots, in plant order.
    pub robots: Vec<RobotInfo>,
    /// Per robot (same order), samples at the record rate.
    pub series: Vec<Vec<RobotSample>>,
    /// Object samples at the record rate.
    pub object: Vec<ObjectSample>,
    /// The planned path of each robot's tracked point (plan frame), as the plans were made.
    pub planned: Vec<Vec<[f64; 2]>>,
    /// Obstacles.
    pub obstacles: Vec<ObstacleShape>,
    /// Events.
    pub events: Vec<Event>,
    /// Metrics.
    pub summary: Summary,
    /// Timing of real processes (`palanquin run`; empty for `sim`).
    pub timing: Vec<TimingRow>,
}

/// One row of a run's timing table: a distribution of times measured in a daemon.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TimingRow {
    /// The daemon ("robotd-B", "plant", ...).
    pub daemon: String,
    /// What was measured ("wake latency", "compute", "plan to drive").
    pub what: String,
    /// The loop's period, s (0 for a latency that is not a loop's).
    pub period_s: f64,
    /// Samples.
    pub count: u64,
    /// Median, s.
    pub p50_s: f64,
    /// 99th percentile, s.
    pub p99_s: f64,
    /// 99.9th percentile, s.
    pub p999_s: f64,
    /// Largest, s.
    pub max_s: f64,
    /// Deadlines missed (loops only).
    pub missed: Option<u64>,
}
