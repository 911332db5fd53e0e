//! The run's metrics and record, from samples of truth and controller state.
//!
//! [`Recorder`] is fed at the record rate with what the world truly did ([`TruthRobot`], the
//! object's [`ObjectSample`]) and what each controller believed and commanded
//! ([`ControlSample`]); [`Recorder::finish`] turns it and the run's [`Outcome`] into the
//! [`RunRecord`] the report writer takes. `palanquin sim` samples its in-process world and
//! cores; `palanquin run` samples the plant's and the daemons' telemetry. One definition of
//! every metric, whichever ran the team.

use crate::scenario::Scenario;
use crate::team::{START_DELAY_S, Team};
use palanquin_follower::{DiffReference, PlatformKind};
use palanquin_formation::member::Offset;
use palanquin_formation::obstacle::{Obstacle, clearance};
use palanquin_formation::pose::{Pose2, arm_to_body};
use palanquin_plant::config::EffectorConfig;
use palanquin_report::record::{
    Event, LinkStats, ObjectSample, ObstacleShape, RobotInfo, RobotMetrics, RobotSample, RunRecord,
    Stat, StopMetrics, Summary,
};

/// A platform slower than this (m/s, and rad/s in yaw), measured between two samples of its
/// true pose, is at rest (for the stop metrics).
const REST_SPEED: f64 = 2e-3;

/// Accumulates max and RMS.
#[derive(Clone, Copy, Debug, Default)]
pub struct Acc {
    max: f64,
    sum2: f64,
    n: u64,
}

impl Acc {
    /// Adds a sample.
    pub fn add(&mut self, x: f64) {
        self.max = self.max.max(x.abs());
        self.sum2 += x * x;
        self.n += 1;
    }

    /// Max and RMS so far (zeros without samples).
    pub fn stat(&self) -> Stat {
        Stat {
            max: self.max,
            rms: if self.n > 0 {
                (self.sum2 / self.n as f64).sqrt()
            } else {
                0.0
            },
        }
    }
}

/// One robot's truth at a sample.
#[derive(Clone, Copy, Debug, Default)]
pub struct TruthRobot {
    /// Platform pose, world.
    pub pose: [f64; 3],
    /// Palm centre, world (x, y).
    pub palm_world: [f64; 2],
    /// Palm pose in the arm frame.
    pub palm_pose: [f64; 3],
    /// Effector wrench on the object, arm frame.
    pub wrench: [f64; 3],
}

/// One robot's controller state at a sample.
#[derive(Clone, Copy, Debug, Default)]
pub struct ControlSample {
    /// Pose estimate, plan frame.
    pub estimate: [f64; 3],
    /// Reference of the tracked point, plan frame.
    pub q_ref: [f64; 2],
    /// Tracking a plan (tracking error counts only then).
    pub tracking: bool,
    /// Commanded and feed-forward body velocities.
    pub cmd: [f64; 3],
    /// Feed-forward body velocity.
    pub ideal: [f64; 3],
    /// Desired effector wrench (active arm).
    pub desired: [f64; 3],
    /// Leads now.
    pub leader: bool,
    /// The arm pose the controller used (the arm-fw's ArmState), arm frame.
    pub arm_est: [f64; 3],
    /// The follower's mode ([`palanquin_follower::Mode::code`]).
    pub mode: u8,
}

/// What a member is, for the metrics.
#[derive(Clone, Debug)]
struct MemberView {
    id: u16,
    name: String,
    home: [f64; 2],
    offset: Offset,
    active: bool,
    diff: bool,
    look_ahead: bool,
    rigid_point: bool,
    info: RobotInfo,
}

struct PerRobot {
    arm_dev: [Acc; 3],
    force_err: [Acc; 3],
    tracking: Acc,
    estimate: Acc,
    series: Vec<RobotSample>,
    /// The reference's path from the first sample the member tracked (before it, the
    /// reference is not yet a point of any plan).
    planned: Vec<[f64; 2]>,
}

/// How a run ended, as the runner knows it.
#[derive(Clone, Debug, Default)]
pub struct Outcome {
    /// Time run, s.
    pub duration_s: f64,
    /// The first physical failure (time s, text).
    pub failure: Option<(f64, String)>,
    /// Every event (failures, the cores' notes), in any order.
    pub events: Vec<Event>,
    /// Handover times, s.
    pub handovers: Vec<f64>,
    /// Per robot: its stop's reason (the StopReason's name) and member, if it stopped.
    pub stops: Vec<Option<(String, u16)>>,
    /// Why the team stopped: the first stop note's reason, robots in order.
    pub stop_reason: Option<String>,
    /// Per robot: oldest plan used, s.
    pub oldest_plan_s: Vec<f64>,
    /// Per directed link.
    pub links: Vec<LinkStats>,
    /// Wall-clock time, s.
    pub wall_s: f64,
    /// Whether the object rests on a support at the end (a world with supports, where the
    /// runner can tell; `sim` can, `run` cannot yet).
    pub object_resting: Option<bool>,
}

/// Collects samples and computes the metrics.
pub struct Recorder {
    members: Vec<MemberView>,
    robots: Vec<PerRobot>,
    frame: usize,
    formation: Acc,
    /// The formation error of each sample (largest over the members), m.
    formation_at: Vec<f64>,
    object: Vec<ObjectSample>,
    distance: f64,
    /// The distance at each sample (cumulative), for a window of the run.
    travelled: Vec<f64>,
    /// Where the distance was last measured from: the object's centre, or without object the
    /// formation frame's platform.
    last_at: Option<[f64; 2]>,
    obstacles: Vec<(Obstacle, bool)>,
    shapes: Vec<Obstacle>,
    footprints: Vec<f64>,
    min_clear: f64,
}

impl Recorder {
    /// A recorder for `team`.
    pub fn new(team: &Team) -> Self {
        let members = team
            .members
            .iter()
            .zip(&team.world.robots)
            .map(|(mb, rc)| {
                let f = &mb.config.follower;
                let active = matches!(rc.effector, EffectorConfig::ActiveArm(_));
                MemberView {
                    id: mb.config.id,
                    name: mb.name.clone(),
                    home: mb.home,
                    offset: f.offset,
                    active,
                    diff: f.platform == PlatformKind::Diff,
                    look_ahead: f.look_ahead.enabled,
                    rigid_point: f.diff_reference == DiffReference::RigidPoint,
                    info: RobotInfo {
                        id: mb.config.id,
                        name: mb.name.clone(),
                        platform: if rc.platform.drive.is_omni() {
                            "omni"
                        } else {
                            "diff"
                        }
                        .into(),
                        arm: match rc.effector {
                            EffectorConfig::ActiveArm(_) => "active",
                            EffectorConfig::PassiveRevolute(_) => "passive_revolute",
                            EffectorConfig::ForkLift { .. } => "fork",
                            EffectorConfig::None => "none",
                        }
                        .into(),
                        arm_home: mb.home,
                    },
                }
            })
            .collect::<Vec<_>>();
        Self {
            robots: members
                .iter()
                .map(|_| PerRobot {
                    arm_dev: [Acc::default(); 3],
                    force_err: [Acc::default(); 3],
                    tracking: Acc::default(),
                    estimate: Acc::default(),
                    series: Vec::new(),
                    planned: Vec::new(),
                })
                .collect(),
            members,
            frame: team.frame,
            formation: Acc::default(),
            formation_at: Vec::new(),
            object: Vec::new(),
            distance: 0.0,
            travelled: Vec::new(),
            last_at: None,
            obstacles: team.obstacles.clone(),
            shapes: team.obstacles.iter().map(|(o, _)| *o).collect(),
            footprints: team
                .world
                .robots
                .iter()
                .map(|r| r.platform.footprint_radius)
                .collect(),
            min_clear: f64::INFINITY,
        }
    }

    /// Records one sample at time `t` (s); `object` is none in a world without object (the
    /// distance is then the formation frame's).
    pub fn sample(
        &mut self,
        t: f64,
        truth: &[TruthRobot],
        control: &[ControlSample],
        object: Option<ObjectSample>,
    ) {
        let lp = truth[self.frame].pose;
        let frame = Pose2::new(lp[0], lp[1], lp[2]);
        let mut formation_now: f64 = 0.0;
        for (i, (mv, r)) in self.members.iter().zip(&mut self.robots).enumerate() {
            let tr = &truth[i];
            let c = &control[i];
            let pose = Pose2::new(tr.pose[0], tr.pose[1], tr.pose[2]);
            let h = arm_to_body(mv.home[0], mv.home[1]);
            // The tracked point: the palm (P) for the compliant arm's robot, else the
            // platform's tracked point.
            let p_actual = if mv.active {
                tr.palm_world
            } else if mv.diff {
                pose.transform_point(h)
            } else {
                [pose.x, pose.y]
            };
            let q = c.q_ref;
            let est = Pose2::new(c.estimate[0], c.estimate[1], c.estimate[2]);
            if c.tracking {
                // Against ground truth (the plan frame is the world frame: the mission's start
                // and waypoints are world coordinates). The look-ahead robot steers by its arm:
                // P against Q on its platform; the others: their tracked point's true position
                // against its reference. The estimate's own error is kept apart.
                let (point, point_est) = if mv.diff {
                    (pose.transform_point(h), est.transform_point(h))
                } else {
                    ([pose.x, pose.y], [est.x, est.y])
                };
                let err = if mv.active && mv.look_ahead {
                    let qh = pose.transform_point(h);
                    (p_actual[0] - qh[0]).hypot(p_actual[1] - qh[1])
                } else {
                    (point[0] - q[0]).hypot(point[1] - q[1])
                };
                r.tracking.add(err);
                r.planned.push(q);
                r.estimate
                    .add((point_est[0] - point[0]).hypot(point_est[1] - point[1]));
            }
            let desired = if mv.active { c.desired } else { [0.0; 3] };
            if mv.active && t >= START_DELAY_S {
                let home = [mv.home[0], mv.home[1], 0.0];
                for k in 0..3 {
                    r.arm_dev[k].add(tr.palm_pose[k] - home[k]);
                    r.force_err[k].add(tr.wrench[k] - desired[k]);
                }
            }
            if i != self.frame {
                // Formation error: the member's rigid point (its arm home for the member that
                // holds the object rigidly, its platform centre otherwise) relative to the
                // frame robot's true pose, against its nominal place.
                let rigid_home = mv.diff && mv.rigid_point;
                let point = if rigid_home {
                    pose.transform_point(h)
                } else {
                    [pose.x, pose.y]
                };
                let rel = frame.inverse().transform_point(point);
                let nominal = if rigid_home {
                    mv.offset.pose().transform_point(h)
                } else {
                    [mv.offset.x, mv.offset.y]
                };
                let err = (rel[0] - nominal[0]).hypot(rel[1] - nominal[1]);
                self.formation.add(err);
                formation_now = formation_now.max(err);
            }
            r.series.push(RobotSample {
                t,
                pose: tr.pose,
                estimate: c.estimate,
                q_ref: q,
                p_actual,
                arm: if mv.active { tr.palm_pose } else { [0.0; 3] },
                wrench: tr.wrench,
                wrench_desired: desired,
                cmd: c.cmd,
                ideal: c.ideal,
                leader: u8::from(c.leader),
                arm_est: if mv.active { c.arm_est } else { [0.0; 3] },
                mode: c.mode,
            });
        }
        self.formation_at.push(formation_now);
        let at = match &object {
            Some(o) => [o.pose[0], o.pose[1]],
            None => [lp[0], lp[1]],
        };
        if let Some(p) = self.last_at {
            self.distance += (at[0] - p[0]).hypot(at[1] - p[1]);
        }
        self.last_at = Some(at);
        self.travelled.push(self.distance);
        self.object.extend(object);
        if !self.shapes.is_empty() {
            for (tr, r) in truth.iter().zip(&self.footprints) {
                let c = clearance(&self.shapes, [tr.pose[0], tr.pose[1]]);
                self.min_clear = self.min_clear.min(c - r);
            }
        }
    }

    /// Whether every platform was at rest at sample `k` (its motion since sample `k - 1`).
    fn at_rest(&self, k: usize) -> bool {
        k > 0
            && self.robots.iter().all(|r| {
                let (a, b) = (&r.series[k - 1], &r.series[k]);
                let dt = (b.t - a.t).max(1e-9);
                let v = (b.pose[0] - a.pose[0]).hypot(b.pose[1] - a.pose[1]) / dt;
                let w = palanquin_formation::pose::wrap_angle(b.pose[2] - a.pose[2]).abs() / dt;
                v < REST_SPEED && w < REST_SPEED
            })
    }

    /// Every stop of the team from the stop events (sorted): one starts at a member's stop
    /// while the team moves and lasts until every platform is at rest; the members' later
    /// stops in that time belong to it.
    fn stops(&self, events: &[Event]) -> Vec<StopMetrics> {
        let times: Vec<f64> = self
            .robots
            .first()
            .map(|r| r.series.iter().map(|s| s.t).collect())
            .unwrap_or_default();
        let mut out: Vec<StopMetrics> = Vec::new();
        let mut rest_t = f64::NEG_INFINITY;
        for e in events.iter().filter(|e| e.kind == "stop") {
            if let Some(last) = out.last_mut()
                && last.duration_s.is_none_or(|d| e.t <= last.t + d)
            {
                last.spread_s = last.spread_s.max(e.t - last.t);
                continue;
            }
            if e.t <= rest_t {
                continue;
            }
            let first = times.partition_point(|&t| t < e.t);
            let rest = (first.max(1)..times.len()).find(|&k| self.at_rest(k));
            let end = rest.unwrap_or(times.len().saturating_sub(1));
            rest_t = rest.map_or(f64::INFINITY, |k| times[k]);
            let window = first..=end.max(first).min(times.len().saturating_sub(1));
            let formation_err_max_m = self
                .formation_at
                .get(window.clone())
                .map_or(0.0, |w| w.iter().copied().fold(0.0, f64::max));
            let arm_dev_max = self
                .members
                .iter()
                .zip(&self.robots)
                .filter(|(mv, _)| mv.active)
                .map(|(mv, r)| {
                    let mut m = [0.0f64; 3];
                    for s in r.series.get(window.clone()).unwrap_or_default() {
                        let home = [mv.home[0], mv.home[1], 0.0];
                        for k in 0..3 {
                            m[k] = m[k].max((s.arm[k] - home[k]).abs());
                        }
                    }
                    (mv.id, m)
                })
                .collect();
            out.push(StopMetrics {
                t: e.t,
                robot: e.robot,
                // The detail is "<name> stops: <reason> (member <m>)".
                cause: e
                    .detail
                    .split_once("stops: ")
                    .map_or(e.detail.as_str(), |(_, c)| c)
                    .to_string(),
                spread_s: 0.0,
                duration_s: rest.map(|k| times[k] - e.t),
                formation_err_max_m,
                arm_dev_max,
            });
        }
        out
    }

    /// The formation error, arm deviations, force errors and the distance carried again, over
    /// the samples in `[from, to]` (s) only.
    fn measure_within(&mut self, (from, to): (f64, f64)) {
        let inside = |t: f64| t >= from && t <= to;
        let times: Vec<f64> = self
            .robots
            .first()
            .map(|r| r.series.iter().map(|s| s.t).collect())
            .unwrap_or_default();
        let mut formation = Acc::default();
        for (k, e) in self.formation_at.iter().enumerate() {
            if times.get(k).is_some_and(|&t| inside(t)) {
                formation.add(*e);
            }
        }
        self.formation = formation;
        // The distance carried within the window (the approach is no carrying).
        let at = |t: f64| {
            let k = times.partition_point(|&s| s < t);
            self.travelled
                .get(k.min(self.travelled.len().saturating_sub(1)))
                .copied()
                .unwrap_or(0.0)
        };
        self.distance = at(to) - at(from);
        for (mv, r) in self.members.iter().zip(&mut self.robots) {
            if !mv.active {
                continue;
            }
            let home = [mv.home[0], mv.home[1], 0.0];
            let (mut dev, mut force) = ([Acc::default(); 3], [Acc::default(); 3]);
            for s in r.series.iter().filter(|s| inside(s.t)) {
                for k in 0..3 {
                    dev[k].add(s.arm[k] - home[k]);
                    force[k].add(s.wrench[k] - s.wrench_desired[k]);
                }
            }
            r.arm_dev = dev;
            r.force_err = force;
        }
    }

    /// The record of the run: metrics, outcome, series, events.
    pub fn finish(mut self, scn: &Scenario, seed: u64, mut outcome: Outcome) -> RunRecord {
        outcome.events.sort_by(|a, b| a.t.total_cmp(&b.t));
        outcome.handovers.sort_by(f64::total_cmp);
        let events = outcome.events;
        let duration = outcome.duration_s;
        let stop_reason = outcome.stop_reason;
        let complete = !outcome.stops.is_empty()
            && outcome
                .stops
                .iter()
                .all(|s| s.as_ref().is_some_and(|s| s.0 == "TaskComplete"));
        let mut failure_reason = outcome.failure.as_ref().map(|f| f.1.clone());
        let mut failure_time = outcome.failure.as_ref().map(|f| f.0);
        // A whole task: every member must have reached `done`; the scenario's own abort (the
        // operator's stop) is then the expected end, not a failure.
        let whole = scn.task.whole.as_ref();
        let abort_expected = whole.is_some_and(|w| w.abort.is_some());
        // A whole task is measured over its carry (or march), as the paper's experiments are:
        // from the first member entering it to the first entering the next phase; the phase
        // table gives the others.
        if let Some(w) = whole.and_then(|_| carry_window(&events, duration)) {
            self.measure_within(w);
        }
        let phases_done = self.members.iter().all(|m| {
            events
                .iter()
                .any(|e| e.robot == m.id && e.kind == "phase" && e.detail == "done")
        });
        if failure_reason.is_none() && whole.is_some() && !phases_done {
            failure_reason = Some("timeout: not every member reached the phase done".into());
            failure_time = Some(duration);
        }
        // Put down means on a support, the abort's ends included.
        if failure_reason.is_none() && whole.is_some() && outcome.object_resting == Some(false) {
            failure_reason = Some("the object does not rest on a support at the end".into());
            failure_time = Some(duration);
        }
        let complete = if whole.is_some() {
            phases_done && (abort_expected || complete)
        } else {
            complete
        };
        if failure_reason.is_none() {
            if let Some((reason, member)) = outcome
                .stops
                .iter()
                .flatten()
                .next()
                .filter(|(r, _)| r != "TaskComplete")
                .filter(|(r, _)| !(abort_expected && r == "Operator"))
            {
                failure_reason = Some(format!("team stopped: {reason} (member {member})"));
                failure_time = events.iter().find(|e| e.kind == "stop").map(|e| e.t);
            } else if let Some(death) = events
                .iter()
                .find(|e| e.kind == "process")
                .filter(|_| !complete)
            {
                // A daemon died and the rest finished without it (its platform drove its plan).
                failure_reason = Some(format!("{} at {:.2} s", death.detail, death.t));
                failure_time = Some(death.t);
            } else if scn.success.require_complete && !complete {
                failure_reason = Some("timeout: the task did not complete".into());
                failure_time = Some(duration);
            } else if self.distance < scn.success.min_distance_m && !abort_expected {
                failure_reason = Some(format!(
                    "carried {:.2} m of the required {:.2} m",
                    self.distance, scn.success.min_distance_m
                ));
                failure_time = Some(duration);
            }
        }
        let robot_metrics = self
            .members
            .iter()
            .zip(&self.robots)
            .enumerate()
            .map(|(i, (mv, r))| RobotMetrics {
                id: mv.id,
                name: mv.name.clone(),
                arm_dev: mv.active.then(|| r.arm_dev.map(|a| a.stat())),
                force_err: mv.active.then(|| r.force_err.map(|a| a.stat())),
                tracking_err: r.tracking.stat(),
                estimate_err: r.estimate.stat(),
                oldest_plan_s: outcome.oldest_plan_s.get(i).copied().unwrap_or(0.0),
            })
            .collect();
        let stops = self.stops(&events);
        let summary = Summary {
            scenario: scn.title.clone(),
            seed,
            success: failure_reason.is_none(),
            failure: failure_reason,
            failure_time,
            stop_reason,
            duration_s: duration,
            distance_carried_m: self.distance,
            formation_err: self.formation.stat(),
            min_clearance_m: (!self.obstacles.is_empty()).then_some(self.min_clear),
            handovers_s: outcome.handovers,
            robots: robot_metrics,
            stops,
            links: outcome.links,
            wall_s: outcome.wall_s,
            phases: Vec::new(),
        };
        let planned = self.robots.iter().map(|r| r.planned.clone()).collect();
        let mut record = RunRecord {
            title: scn.title.clone(),
            description: scn.description.clone(),
            robots: self.members.iter().map(|m| m.info.clone()).collect(),
            series: self.robots.into_iter().map(|r| r.series).collect(),
            object: self.object,
            planned,
            obstacles: self
                .obstacles
                .iter()
                .map(|(o, known)| match *o {
                    Obstacle::Circle { center, radius } => ObstacleShape::Circle {
                        center,
                        radius,
                        known: *known,
                    },
                    Obstacle::Box {
                        center,
                        half_extents,
                        angle,
                    } => ObstacleShape::Box {
                        center,
                        half_extents,
                        angle,
                        known: *known,
                    },
                })
                .collect(),
            events,
            summary,
            timing: Vec::new(),
        };
        // The whole task's phase metrics, from the phase events (none otherwise).
        record.fill_phases();
        record
    }
}

/// A whole task's carry (or march), s: from the first member entering it to the first
/// entering the phase after it (the run's end if none did); `None` if no member reached it.
fn carry_window(events: &[Event], end: f64) -> Option<(f64, f64)> {
    let first = |names: &[&str], after: f64| {
        events
            .iter()
            .filter(|e| e.kind == "phase" && names.contains(&e.detail.as_str()) && e.t >= after)
            .map(|e| e.t)
            .min_by(f64::total_cmp)
    };
    let from = first(&["carry", "march"], 0.0)?;
    let to = first(&["lower", "disperse", "release", "retreat", "done"], from).unwrap_or(end);
    Some((from, to))
}
