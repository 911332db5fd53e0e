//! What a user watches of a run: the launcher's telemetry turned into Foxglove-ready messages.
//!
//! [`Watch`] takes what `palanquin run`'s collector receives (the plant's ground truth per
//! robot and the object, each robotd's controller state; [`Watch::on_telemetry`]) at a
//! reference time `t_ns` given by the caller (the launcher host's CLOCK_MONOTONIC,
//! [`palanquin_rt::monotonic_now_ns`]) and returns the messages of the launcher's channels:
//!
//! | topic | message | when |
//! |---|---|---|
//! | `/truth` | [`Truth`] | each complete truth sample (the object, then every robot of one plant instant) |
//! | `/scene` | [`SceneUpdate`]: robots (footprint circles), object, obstacles, the planned path | with a truth sample, at most every [`SCENE_PERIOD_NS`] |
//! | `/tf` | [`FrameTransforms`]: `world` -> each robot | with the scene |
//! | `/events` | [`Log`]: leader changes, the team stopped, mode changes, the plant's failures, the object gone | when the telemetry first shows it |
//! | `/robot/<name>/telemetry` | [`RobotJson`] ([`palanquin_record::ROBOT_TELEMETRY_SCHEMA`]) | each robotd telemetry message |
//!
//! No IO and no clock: the same inputs give the same outputs. The recorder
//! ([`Output::record`]) and the live server ([`crate::live`]) consume the outputs. Telemetry of
//! another layout, channel or sender is ignored (the collector counts rejections before it).
//!
//! Derived events are "first seen" facts: a leader is announced when a robotd reports leading
//! an epoch newer than any seen (two robotds claiming the same epoch is a warning); the team's
//! stop when the first robotd reports it; a failure when the plant's failure count grows.

use crate::team::Team;
use palanquin_plant::config::{ObjectConfig, ObstacleConfig};
use palanquin_plant::telemetry::{
    OBJECT_CHANNEL, ObjectTelemetry, ROBOT_CHANNEL_BASE, RobotTruthTelemetry,
};
use palanquin_proto::message as m;
use palanquin_record::foxglove::{
    self, Color, CylinderPrimitive, Footprint, FrameTransforms, Log, LogLevel, Obstacle, Pose,
    Rect, RobotShape, Scene, SceneEntity, SceneUpdate, Vector3,
};
use palanquin_record::{
    JsonSchema, LOG_SCHEMA, ObjectTruth, ROBOT_TELEMETRY_SCHEMA, RecordError, Recorder, RobotTruth,
    SCENE_SCHEMA, TF_SCHEMA, TOPIC_EVENTS, TOPIC_SCENE, TOPIC_TF, TOPIC_TRUTH, TRUTH_SCHEMA, Truth,
};
use palanquin_robot::config::PLANT_ID;
use palanquin_robot::telemetry::{self as robot_tel, RobotTelemetry};
use serde::Serialize;
use std::io::{Seek, Write};

/// The scene and the transforms go out at most this often (10 Hz), ns of reference time.
pub const SCENE_PERIOD_NS: u64 = 100_000_000;
/// The static entities (the planned path, the obstacles) go out at most this often, ns: they
/// persist in a viewer between their updates (lifetime 0), and the path alone is tens of kB.
pub const STATIC_PERIOD_NS: u64 = 5_000_000_000;
/// The planned path is drawn with at most this many points (it is sampled densely).
pub const PATH_POINTS: usize = 1000;
/// A wall's drawn thickness, m (the plant's wall has none).
const WALL_THICKNESS: f64 = 0.04;
const OBJECT_COLOR: Color = Color {
    r: 0.9,
    g: 0.6,
    b: 0.2,
    a: 1.0,
};

/// The carried object's outline.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ObjectShape {
    /// A box, a board or a wall: half extents along its own x and y, m.
    Rect([f64; 2]),
    /// A round table: radius, m.
    Disc(f64),
}

/// One robot as watched.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotSetup {
    /// Its name (the paper's letter): topics `/robot/<name>/...`, frame `<name>`.
    pub name: String,
    /// Its member id (robotd telemetry's sender).
    pub id: u16,
    /// Radius of its footprint circle, m.
    pub footprint_radius: f64,
    /// The arm's home (x_a, y_a) in the arm frame, m: what `arm_dev_mm` is measured from.
    pub home: [f64; 2],
}

/// What does not change during a run: the team, the object's outline, the obstacles, the
/// planned path.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Setup {
    /// The robots, in the plant's order (robot `i`'s truth is on channel base + `i`).
    pub robots: Vec<RobotSetup>,
    /// The object, if the world has one.
    pub object: Option<ObjectShape>,
    /// The obstacles, world frame.
    pub obstacles: Vec<Obstacle>,
    /// The planned path of the formation frame, world frame, m (empty: none drawn).
    pub path: Vec<[f64; 2]>,
}

impl Setup {
    /// The setup of `team`: its world's robots, object and obstacles, and the path the initial
    /// leader plans through the mission's waypoints when nothing unexpected is in the way (a
    /// detour it plans later is not drawn).
    pub fn from_team(team: &Team) -> Setup {
        let robots = team
            .world
            .robots
            .iter()
            .zip(&team.members)
            .enumerate()
            .map(|(i, (r, mb))| RobotSetup {
                name: r.name.clone(),
                id: (i + 1) as u16,
                footprint_radius: r.platform.footprint_radius,
                home: mb.home,
            })
            .collect();
        let object = team.world.object.as_ref().map(|o| match o {
            ObjectConfig::Box(b) => ObjectShape::Rect([0.5 * b.size[0], 0.5 * b.size[1]]),
            ObjectConfig::Board(b) => ObjectShape::Rect([0.5 * b.length, 0.5 * b.width]),
            ObjectConfig::Wall(w) => ObjectShape::Rect([0.5 * WALL_THICKNESS, 0.5 * w.length]),
            ObjectConfig::Table(t) => ObjectShape::Disc(t.radius),
        });
        let obstacles = team
            .world
            .obstacles
            .iter()
            .map(|o| match *o {
                ObstacleConfig::Circle { centre, radius } => Obstacle::Circle(centre, radius),
                ObstacleConfig::Rect {
                    centre,
                    size,
                    angle,
                } => Obstacle::Box(Rect {
                    pose: [centre[0], centre[1], angle],
                    half_extents: [0.5 * size[0], 0.5 * size[1]],
                }),
            })
            .collect();
        let path = team
            .members
            .get(team.leader)
            .and_then(|leader| {
                palanquin_leader::path::Path::through(
                    team.mission.start,
                    0.0,
                    &team.mission.waypoints,
                    &leader.config.planner.turn,
                )
                .ok()
            })
            .map(|p| thin(p.points().iter().map(|q| [q.pose.x, q.pose.y]).collect()))
            .unwrap_or_default();
        Setup {
            robots,
            object,
            obstacles,
            path,
        }
    }
}

/// At most [`PATH_POINTS`] of `points`, evenly strided, the first and the last kept.
fn thin(points: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    if points.len() <= PATH_POINTS {
        return points;
    }
    let stride = points.len().div_ceil(PATH_POINTS - 1);
    let mut out: Vec<[f64; 2]> = points.iter().step_by(stride).copied().collect();
    if let Some(&last) = points.last()
        && out.last() != Some(&last)
    {
        out.push(last);
    }
    out
}

/// A planar pose as named fields (Foxglove plots paths like `.estimate.x`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PoseJson {
    /// m.
    pub x: f64,
    /// m.
    pub y: f64,
    /// rad.
    pub theta: f64,
}

/// A point in the plane.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PointJson {
    /// m.
    pub x: f64,
    /// m.
    pub y: f64,
}

/// A body twist.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TwistJson {
    /// m/s.
    pub vx: f64,
    /// m/s.
    pub vy: f64,
    /// rad/s.
    pub omega: f64,
}

/// A planar wrench.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct WrenchJson {
    /// N.
    pub fx: f64,
    /// N.
    pub fy: f64,
    /// N m.
    pub mz: f64,
}

/// `/robot/<name>/telemetry`: a robotd's [`RobotTelemetry`] as a JSON object
/// (schema [`palanquin_record::ROBOT_TELEMETRY_SCHEMA`]).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RobotJson {
    /// Leads the current epoch.
    pub leader: bool,
    /// Its leadership epoch.
    pub epoch: u32,
    /// Tracking a plan.
    pub tracking: bool,
    /// The follower's mode by name ("unknown" for a code this build does not know).
    pub mode: &'static str,
    /// The follower's mode code.
    pub mode_code: u8,
    /// The team has stopped.
    pub stopped: bool,
    /// Pose estimate, plan frame.
    pub estimate: PoseJson,
    /// Reference of the tracked point, plan frame.
    pub q_ref: PointJson,
    /// Commanded body velocity.
    pub cmd: TwistJson,
    /// Feed-forward body velocity.
    pub ideal: TwistJson,
    /// Desired effector wrench.
    pub desired: WrenchJson,
    /// The arm pose the controller used, arm frame.
    pub arm_est: PoseJson,
    /// Distance of `arm_est`'s (x, y) from the arm's home, mm.
    pub arm_dev_mm: f64,
    /// Notes so far.
    pub notes: u32,
    /// Oldest plan used so far, s.
    pub oldest_plan_s: f64,
}

/// The name of follower mode `code` (`palanquin_follower::Mode::code`).
pub fn mode_name(code: u8) -> &'static str {
    use palanquin_follower::Mode;
    [Mode::Waiting, Mode::Tracking, Mode::Stopping, Mode::Stopped]
        .into_iter()
        .find(|m| m.code() == code)
        .map_or("unknown", |m| match m {
            Mode::Waiting => "waiting",
            Mode::Tracking => "tracking",
            Mode::Stopping => "stopping",
            Mode::Stopped => "stopped",
        })
}

impl RobotJson {
    /// The JSON form of `r`, for a robot whose arm's home is `home`.
    pub fn new(r: &RobotTelemetry, home: [f64; 2]) -> RobotJson {
        let pose = |p: [f64; 3]| PoseJson {
            x: p[0],
            y: p[1],
            theta: p[2],
        };
        let twist = |v: [f64; 3]| TwistJson {
            vx: v[0],
            vy: v[1],
            omega: v[2],
        };
        RobotJson {
            leader: r.leader,
            epoch: r.epoch,
            tracking: r.tracking,
            mode: mode_name(r.mode),
            mode_code: r.mode,
            stopped: r.stopped,
            estimate: pose(r.estimate),
            q_ref: PointJson {
                x: r.q_ref[0],
                y: r.q_ref[1],
            },
            cmd: twist(r.cmd),
            ideal: twist(r.ideal),
            desired: WrenchJson {
                fx: r.desired[0],
                fy: r.desired[1],
                mz: r.desired[2],
            },
            arm_est: pose(r.arm_est),
            arm_dev_mm: 1e3 * (r.arm_est[0] - home[0]).hypot(r.arm_est[1] - home[1]),
            notes: r.notes,
            oldest_plan_s: r.oldest_plan_s,
        }
    }
}

/// One message of a launcher channel.
#[derive(Clone, Debug, PartialEq)]
pub enum Message {
    /// `/truth`.
    Truth(Truth),
    /// `/scene`.
    Scene(SceneUpdate),
    /// `/tf`.
    Tf(FrameTransforms),
    /// `/events` (its own timestamp is the output's time).
    Event(Log),
    /// `/robot/<name>/telemetry`.
    Robot(Box<RobotJson>),
}

/// A message with its topic and reference time.
#[derive(Clone, Debug, PartialEq)]
pub struct Output {
    /// Reference time, ns.
    pub t_ns: u64,
    /// The channel.
    pub topic: String,
    /// The message.
    pub message: Message,
}

impl Output {
    /// Its message as JSON (what the recording and the live server carry).
    pub fn json(&self) -> Result<Vec<u8>, serde_json::Error> {
        match &self.message {
            Message::Truth(v) => serde_json::to_vec(v),
            Message::Scene(v) => serde_json::to_vec(v),
            Message::Tf(v) => serde_json::to_vec(v),
            Message::Event(v) => serde_json::to_vec(v),
            Message::Robot(v) => serde_json::to_vec(v),
        }
    }

    /// Writes it into a recording (the launcher's part).
    pub fn record<W: Write + Seek>(&self, rec: &mut Recorder<W>) -> Result<(), RecordError> {
        match &self.message {
            Message::Truth(v) => rec.record_truth(self.t_ns, v),
            Message::Scene(v) => rec.record_scene(self.t_ns, v),
            Message::Tf(v) => rec.record_tf(self.t_ns, v),
            Message::Event(v) => rec.record_event(v),
            Message::Robot(v) => rec.record_json(
                &self.topic,
                ROBOT_TELEMETRY_SCHEMA.name,
                ROBOT_TELEMETRY_SCHEMA.data,
                self.t_ns,
                v,
            ),
        }
    }
}

/// A launcher channel: topic and JSON schema (message encoding `json`).
#[derive(Clone, Debug, PartialEq)]
pub struct Channel {
    /// Topic.
    pub topic: String,
    /// Its schema.
    pub schema: JsonSchema,
}

/// The watch state: the latest truth per robot and what has been announced.
#[derive(Clone, Debug)]
pub struct Watch {
    setup: Setup,
    object: Option<ObjectTelemetry>,
    truth: Vec<Option<RobotTruthTelemetry>>,
    last_scene_ns: Option<u64>,
    /// When the static entities last went out.
    last_static_ns: Option<u64>,
    /// The newest epoch a leader was announced for, and who.
    leader: Option<(u32, usize)>,
    team_stopped: bool,
    modes: Vec<Option<u8>>,
    failures: u32,
    gone: bool,
}

impl Watch {
    /// A watch of `setup`'s team; nothing seen yet.
    pub fn new(setup: Setup) -> Watch {
        let n = setup.robots.len();
        Watch {
            setup,
            object: None,
            truth: vec![None; n],
            last_scene_ns: None,
            last_static_ns: None,
            leader: None,
            team_stopped: false,
            modes: vec![None; n],
            failures: 0,
            gone: false,
        }
    }

    /// The setup watched.
    pub fn setup(&self) -> &Setup {
        &self.setup
    }

    /// Every channel this watch writes, in a stable order: `/truth`, `/scene`, `/tf`,
    /// `/events`, then `/robot/<name>/telemetry` per robot.
    pub fn channels(&self) -> Vec<Channel> {
        let mut out: Vec<Channel> = [
            (TOPIC_TRUTH, TRUTH_SCHEMA),
            (TOPIC_SCENE, SCENE_SCHEMA),
            (TOPIC_TF, TF_SCHEMA),
            (TOPIC_EVENTS, LOG_SCHEMA),
        ]
        .into_iter()
        .map(|(topic, schema)| Channel {
            topic: topic.to_string(),
            schema,
        })
        .collect();
        out.extend(self.setup.robots.iter().map(|r| Channel {
            topic: palanquin_record::channel_robot_telemetry(&r.name),
            schema: ROBOT_TELEMETRY_SCHEMA,
        }));
        out
    }

    /// One telemetry message from member `sender` received at reference time `t_ns`; returns
    /// the messages it makes, in the order to publish them.
    pub fn on_telemetry(&mut self, t_ns: u64, sender: u16, t: &m::Telemetry) -> Vec<Output> {
        let v = t.values.as_slice();
        let n = self.setup.robots.len();
        let mut out = Vec::new();
        if sender == PLANT_ID {
            if t.channel == OBJECT_CHANNEL {
                if let Some(o) = ObjectTelemetry::from_values(v) {
                    self.on_object(t_ns, &o, &mut out);
                }
            } else if let Some(i) = t.channel.checked_sub(ROBOT_CHANNEL_BASE)
                && usize::from(i) < n
                && let Some(r) = RobotTruthTelemetry::from_values(v)
            {
                self.truth[usize::from(i)] = Some(r);
                // The plant sends the object, then robot 0, 1, ...: the last robot completes a
                // sample (as the collector's report samples it).
                if usize::from(i) == n - 1 {
                    self.sample(t_ns, &mut out);
                }
            }
        } else if t.channel == robot_tel::CHANNEL
            && let Some(i) = self.setup.robots.iter().position(|r| r.id == sender)
            && let Some(r) = RobotTelemetry::from_values(v)
        {
            self.on_robot(t_ns, i, &r, &mut out);
        }
        out
    }

    fn event(t_ns: u64, level: LogLevel, name: &str, message: &str) -> Output {
        Output {
            t_ns,
            topic: TOPIC_EVENTS.to_string(),
            message: Message::Event(Log::new(t_ns, level, name, message)),
        }
    }

    fn on_object(&mut self, t_ns: u64, o: &ObjectTelemetry, out: &mut Vec<Output>) {
        while self.failures < o.failures {
            self.failures += 1;
            out.push(Self::event(
                t_ns,
                LogLevel::Error,
                "plant",
                &format!(
                    "physical failure {} at plant time {:.2} s (its reason is in plant.json)",
                    self.failures, o.t
                ),
            ));
        }
        // Without an object in the world the plant reports it gone from the start: no news.
        if o.gone && !self.gone && self.setup.object.is_some() {
            out.push(Self::event(
                t_ns,
                LogLevel::Error,
                "plant",
                "the object is gone (dropped or broken)",
            ));
        }
        self.gone = o.gone;
        self.object = Some(*o);
    }

    fn on_robot(&mut self, t_ns: u64, i: usize, r: &RobotTelemetry, out: &mut Vec<Output>) {
        let name = self.setup.robots[i].name.clone();
        if r.leader {
            match self.leader {
                Some((epoch, who)) if r.epoch == epoch && who != i => {
                    out.push(Self::event(
                        t_ns,
                        LogLevel::Warning,
                        &name,
                        &format!(
                            "{name} also leads epoch {epoch} (announced for {})",
                            self.setup.robots[who].name
                        ),
                    ));
                }
                Some((epoch, _)) if r.epoch <= epoch => {}
                _ => {
                    self.leader = Some((r.epoch, i));
                    out.push(Self::event(
                        t_ns,
                        LogLevel::Info,
                        &name,
                        &format!("leader {name} (epoch {})", r.epoch),
                    ));
                }
            }
        }
        if self.modes[i] != Some(r.mode) {
            if self.modes[i].is_some() {
                out.push(Self::event(
                    t_ns,
                    LogLevel::Info,
                    &name,
                    &format!("{name} {}", mode_name(r.mode)),
                ));
            }
            self.modes[i] = Some(r.mode);
        }
        if r.stopped && !self.team_stopped {
            self.team_stopped = true;
            out.push(Self::event(
                t_ns,
                LogLevel::Warning,
                "team",
                &format!("the team stopped (first reported by {name})"),
            ));
        }
        out.push(Output {
            t_ns,
            topic: palanquin_record::channel_robot_telemetry(&name),
            message: Message::Robot(Box::new(RobotJson::new(r, self.setup.robots[i].home))),
        });
    }

    /// A complete sample: every robot's truth of the object's instant.
    fn sample(&mut self, t_ns: u64, out: &mut Vec<Output>) {
        let Some(o) = self.object else { return };
        let mut robots = Vec::with_capacity(self.truth.len());
        for r in &self.truth {
            match r {
                Some(r) if r.t == o.t => robots.push(*r),
                // A robot's truth of another instant (a datagram lost on loopback): skip.
                _ => return,
            }
        }
        let truth = Truth {
            robots: robots
                .iter()
                .zip(&self.setup.robots)
                .map(|(r, s)| RobotTruth {
                    id: s.id,
                    pose: r.pose,
                })
                .collect(),
            object: self.setup.object.map(|_| ObjectTruth {
                pose: o.pose,
                normals: robots.iter().map(|r| r.normal).collect(),
            }),
        };
        out.push(Output {
            t_ns,
            topic: TOPIC_TRUTH.to_string(),
            message: Message::Truth(truth),
        });
        if self
            .last_scene_ns
            .is_some_and(|last| t_ns.saturating_sub(last) < SCENE_PERIOD_NS)
        {
            return;
        }
        self.last_scene_ns = Some(t_ns);
        let shapes: Vec<RobotShape> = robots
            .iter()
            .zip(&self.setup.robots)
            .map(|(r, s)| RobotShape {
                name: s.name.clone(),
                pose: r.pose,
                footprint: Footprint::Round(s.footprint_radius),
            })
            .collect();
        let rect = match self.setup.object {
            Some(ObjectShape::Rect(half_extents)) => Some(Rect {
                pose: o.pose,
                half_extents,
            }),
            _ => None,
        };
        let mut scene = foxglove::scene_update(
            t_ns,
            &Scene {
                robots: &shapes,
                object: rect,
                obstacles: &self.setup.obstacles,
                path: &self.setup.path,
            },
        );
        let static_due = self
            .last_static_ns
            .is_none_or(|last| t_ns.saturating_sub(last) >= STATIC_PERIOD_NS);
        if static_due {
            self.last_static_ns = Some(t_ns);
        } else {
            scene
                .entities
                .retain(|e| e.id != "path" && !e.id.starts_with("obstacle/"));
        }
        if let Some(ObjectShape::Disc(radius)) = self.setup.object {
            // The record crate draws a rectangular object only; a table is a disc.
            let at = shapes.len().min(scene.entities.len());
            scene.entities.insert(at, disc_entity(t_ns, o.pose, radius));
        }
        out.push(Output {
            t_ns,
            topic: TOPIC_SCENE.to_string(),
            message: Message::Scene(scene),
        });
        out.push(Output {
            t_ns,
            topic: TOPIC_TF.to_string(),
            message: Message::Tf(foxglove::frame_transforms(t_ns, &shapes)),
        });
    }
}

/// The `object` entity of a round table.
fn disc_entity(t_ns: u64, pose: [f64; 3], radius: f64) -> SceneEntity {
    SceneEntity {
        cylinders: vec![CylinderPrimitive {
            pose: Pose::planar(pose, foxglove::SOLID_HEIGHT / 2.0),
            size: Vector3 {
                x: 2.0 * radius,
                y: 2.0 * radius,
                z: foxglove::SOLID_HEIGHT,
            },
            bottom_scale: 1.0,
            top_scale: 1.0,
            color: OBJECT_COLOR,
        }],
        ..SceneEntity::new(t_ns, "object".to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use palanquin_proto::BoundedList;

    const MS: u64 = 1_000_000;

    fn setup(object: Option<ObjectShape>) -> Setup {
        Setup {
            robots: vec![
                RobotSetup {
                    name: "B".into(),
                    id: 1,
                    footprint_radius: 0.45,
                    home: [0.5, 0.0],
                },
                RobotSetup {
                    name: "A".into(),
                    id: 2,
                    footprint_radius: 0.3,
                    home: [0.4, 0.1],
                },
            ],
            object,
            obstacles: vec![Obstacle::Circle([3.0, 1.0], 0.2)],
            path: vec![[0.0, 0.0], [1.0, 0.0], [2.0, 0.5]],
        }
    }

    fn tel(channel: u16, values: &[f64]) -> m::Telemetry {
        m::Telemetry {
            channel,
            stamp_ns: 0,
            values: BoundedList::from_slice(values).unwrap(),
        }
    }

    fn object(t: f64, failures: u32, gone: bool) -> m::Telemetry {
        let o = ObjectTelemetry {
            t,
            pose: [1.0 + t, 2.0, 0.1],
            gone,
            failures,
            bending_ratio: 0.0,
        };
        tel(OBJECT_CHANNEL, &o.to_values())
    }

    fn robot_truth(i: u16, t: f64) -> m::Telemetry {
        let r = RobotTruthTelemetry {
            t,
            pose: [t, f64::from(i), 0.5],
            normal: 40.0 + f64::from(i),
            ..RobotTruthTelemetry::default()
        };
        tel(ROBOT_CHANNEL_BASE + i, &r.to_values())
    }

    fn robot(leader: bool, epoch: u32, mode: u8, stopped: bool) -> m::Telemetry {
        let r = RobotTelemetry {
            leader,
            epoch,
            mode,
            stopped,
            arm_est: [0.503, 0.004, 0.0],
            ..RobotTelemetry::default()
        };
        tel(robot_tel::CHANNEL, &r.to_values())
    }

    /// Feeds one plant instant (object, then every robot) at `t_ns`; returns the topics out.
    fn plant_instant(w: &mut Watch, t_ns: u64, t: f64) -> Vec<Output> {
        let mut out = w.on_telemetry(t_ns, PLANT_ID, &object(t, 0, false));
        for i in 0..2 {
            out.extend(w.on_telemetry(t_ns, PLANT_ID, &robot_truth(i, t)));
        }
        out
    }

    fn topics(out: &[Output]) -> Vec<&str> {
        out.iter().map(|o| o.topic.as_str()).collect()
    }

    fn events(out: &[Output]) -> Vec<(LogLevel, String)> {
        out.iter()
            .filter_map(|o| match &o.message {
                Message::Event(l) => Some((l.level, l.message.clone())),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn a_complete_plant_instant_is_one_truth_with_ids_and_normals() {
        let mut w = Watch::new(setup(Some(ObjectShape::Rect([0.3, 0.25]))));
        let out = plant_instant(&mut w, 5 * MS, 0.25);
        assert_eq!(topics(&out), ["/truth", "/scene", "/tf"]);
        let Message::Truth(truth) = &out[0].message else {
            panic!("not a truth: {:?}", out[0]);
        };
        assert_eq!(out[0].t_ns, 5 * MS);
        assert_eq!(
            truth.robots.iter().map(|r| r.id).collect::<Vec<_>>(),
            [1, 2]
        );
        assert_eq!(truth.robots[1].pose, [0.25, 1.0, 0.5]);
        let o = truth.object.as_ref().unwrap();
        assert_eq!(o.pose, [1.25, 2.0, 0.1]);
        assert_eq!(o.normals, [40.0, 41.0]);
        let Message::Scene(scene) = &out[1].message else {
            panic!("not a scene");
        };
        let ids: Vec<&str> = scene.entities.iter().map(|e| e.id.as_str()).collect();
        assert_eq!(ids, ["robot/B", "robot/A", "object", "obstacle/0", "path"]);
        assert_eq!(scene.entities[1].cylinders[0].size.x, 0.6, "A's footprint");
        assert_eq!(scene.entities[2].cubes[0].size.x, 0.6, "the box's length");
        let Message::Tf(tf) = &out[2].message else {
            panic!("not transforms");
        };
        assert_eq!(tf.transforms[0].child_frame_id, "B");
        assert_eq!(tf.transforms[1].translation.y, 1.0);
    }

    #[test]
    fn scene_and_transforms_are_limited_to_ten_hertz_of_reference_time() {
        let mut w = Watch::new(setup(None));
        let mut scenes = Vec::new();
        let mut truths = 0;
        // The plant's telemetry at 50 Hz for 1 s.
        for k in 0..50u64 {
            let out = plant_instant(&mut w, 1_000 * MS + 20 * MS * k, k as f64 * 0.02);
            truths += out.iter().filter(|o| o.topic == "/truth").count();
            for o in out.iter().filter(|o| o.topic == "/scene") {
                scenes.push(o.t_ns);
            }
        }
        assert_eq!(truths, 50, "every truth goes out");
        assert_eq!(scenes.len(), 10, "{scenes:?}");
        assert!(scenes.windows(2).all(|s| s[1] - s[0] >= SCENE_PERIOD_NS));
    }

    #[test]
    fn the_path_and_obstacles_go_out_once_per_static_period_the_robots_every_time() {
        let mut w = Watch::new(setup(None));
        let mut with_path = Vec::new();
        // 12 s of the plant's telemetry at 50 Hz.
        for k in 0..600u64 {
            let t = 1_000 * MS + 20 * MS * k;
            for o in plant_instant(&mut w, t, k as f64 * 0.02) {
                if let Message::Scene(scene) = &o.message {
                    let has = |id: &str| scene.entities.iter().any(|e| e.id == id);
                    assert!(has("robot/A") && has("robot/B"));
                    assert_eq!(has("path"), has("obstacle/0"));
                    if has("path") {
                        with_path.push(o.t_ns);
                    }
                }
            }
        }
        assert_eq!(with_path.len(), 3, "at 0, 5 and 10 s: {with_path:?}");
        assert!(
            with_path
                .windows(2)
                .all(|s| s[1] - s[0] >= STATIC_PERIOD_NS)
        );
    }

    #[test]
    fn truth_of_mixed_instants_or_no_object_yet_is_no_sample() {
        let mut w = Watch::new(setup(None));
        // Robots before any object: nothing.
        assert!(w.on_telemetry(0, PLANT_ID, &robot_truth(0, 0.1)).is_empty());
        assert!(w.on_telemetry(0, PLANT_ID, &robot_truth(1, 0.1)).is_empty());
        w.on_telemetry(MS, PLANT_ID, &object(0.2, 0, false));
        w.on_telemetry(MS, PLANT_ID, &robot_truth(0, 0.2));
        // Robot 1's truth of another instant (robot 1's 0.2 was lost).
        assert!(
            w.on_telemetry(MS, PLANT_ID, &robot_truth(1, 0.18))
                .is_empty()
        );
        // Without an object in the world the truth has none.
        let out = plant_instant(&mut w, 2 * MS, 0.3);
        let Message::Truth(t) = &out[0].message else {
            panic!("no truth");
        };
        assert_eq!(t.object, None);
    }

    #[test]
    fn leaders_are_announced_once_per_newer_epoch_and_a_second_claim_warned() {
        let mut w = Watch::new(setup(None));
        let (b, a) = (1, 2);
        let ev = |w: &mut Watch, who: u16, leader: bool, epoch: u32| {
            events(&w.on_telemetry(0, who, &robot(leader, epoch, 1, false)))
        };
        assert_eq!(
            ev(&mut w, b, true, 1),
            [(LogLevel::Info, "leader B (epoch 1)".to_string())]
        );
        assert!(ev(&mut w, b, true, 1).is_empty());
        assert!(ev(&mut w, a, false, 1).is_empty());
        assert_eq!(
            ev(&mut w, a, true, 2),
            [(LogLevel::Info, "leader A (epoch 2)".to_string())]
        );
        assert!(ev(&mut w, b, true, 1).is_empty(), "B's stale epoch");
        assert_eq!(
            ev(&mut w, b, true, 2),
            [(
                LogLevel::Warning,
                "B also leads epoch 2 (announced for A)".to_string()
            )]
        );
    }

    #[test]
    fn the_team_stop_is_announced_once_and_mode_changes_by_name() {
        let mut w = Watch::new(setup(None));
        assert!(events(&w.on_telemetry(0, 1, &robot(false, 1, 0, false))).is_empty());
        assert_eq!(
            events(&w.on_telemetry(0, 1, &robot(false, 1, 2, true))),
            [
                (LogLevel::Info, "B stopping".to_string()),
                (
                    LogLevel::Warning,
                    "the team stopped (first reported by B)".to_string()
                )
            ]
        );
        assert_eq!(
            events(&w.on_telemetry(0, 2, &robot(false, 1, 3, true))),
            [],
            "A's first mode is no change; the stop is old news"
        );
        assert_eq!(
            events(&w.on_telemetry(0, 1, &robot(false, 1, 3, true))),
            [(LogLevel::Info, "B stopped".to_string())]
        );
    }

    #[test]
    fn every_failure_the_plant_counts_is_an_error_and_so_is_the_object_gone() {
        let mut w = Watch::new(setup(Some(ObjectShape::Rect([0.3, 0.25]))));
        assert!(
            w.on_telemetry(0, PLANT_ID, &object(0.1, 0, false))
                .is_empty()
        );
        let e = events(&w.on_telemetry(0, PLANT_ID, &object(0.2, 2, true)));
        assert_eq!(e.len(), 3, "{e:?}");
        assert!(e.iter().all(|(l, _)| *l == LogLevel::Error));
        assert!(
            e[0].1
                .starts_with("physical failure 1 at plant time 0.20 s")
        );
        assert!(e[1].1.starts_with("physical failure 2"));
        assert_eq!(e[2].1, "the object is gone (dropped or broken)");
        assert!(
            w.on_telemetry(0, PLANT_ID, &object(0.3, 2, true))
                .is_empty()
        );
        // No object in the world: "gone" from the start is no event.
        let mut w = Watch::new(setup(None));
        assert!(
            w.on_telemetry(0, PLANT_ID, &object(0.1, 0, true))
                .is_empty()
        );
    }

    #[test]
    fn robot_telemetry_is_its_json_object_with_the_arm_deviation_from_home() {
        let mut w = Watch::new(setup(None));
        let out = w.on_telemetry(7 * MS, 2, &robot(false, 3, 1, false));
        assert_eq!(topics(&out), ["/robot/A/telemetry"]);
        let Message::Robot(r) = &out[0].message else {
            panic!("not a robot's");
        };
        // A's home is (0.4, 0.1); its arm at (0.503, 0.004).
        let want = 1e3 * (0.103f64).hypot(-0.096);
        assert!((r.arm_dev_mm - want).abs() < 1e-9, "{}", r.arm_dev_mm);
        assert_eq!((r.mode, r.epoch), ("tracking", 3));
        let json: serde_json::Value = serde_json::from_slice(&out[0].json().unwrap()).unwrap();
        assert_eq!(json["arm_est"]["x"], 0.503);
        // The JSON has exactly the schema's properties, all of them required.
        let schema: serde_json::Value = serde_json::from_str(ROBOT_TELEMETRY_SCHEMA.data).unwrap();
        let mut keys: Vec<&str> = json
            .as_object()
            .unwrap()
            .keys()
            .map(|k| k.as_str())
            .collect();
        let mut props: Vec<&str> = schema["properties"]
            .as_object()
            .unwrap()
            .keys()
            .map(|k| k.as_str())
            .collect();
        let mut required: Vec<&str> = schema["required"]
            .as_array()
            .unwrap()
            .iter()
            .map(|k| k.as_str().unwrap())
            .collect();
        keys.sort_unstable();
        props.sort_unstable();
        required.sort_unstable();
        assert_eq!(keys, props);
        assert_eq!(keys, required);
        assert_eq!(mode_name(9), "unknown");
    }

    #[test]
    fn other_layouts_channels_and_senders_are_ignored_without_a_panic() {
        let mut w = Watch::new(setup(None));
        for (sender, t) in [
            (PLANT_ID, tel(OBJECT_CHANNEL, &[1.0, 2.0])),
            (
                PLANT_ID,
                tel(
                    ROBOT_CHANNEL_BASE + 2,
                    robot_truth(0, 0.1).values.as_slice(),
                ),
            ),
            (PLANT_ID, tel(7, &[1.0])),
            (9, robot(true, 1, 1, false)),
            (1, tel(robot_tel::CHANNEL, &[f64::NAN; 3])),
            (1, tel(robot_tel::CHANNEL + 1, &[])),
        ] {
            assert!(w.on_telemetry(0, sender, &t).is_empty(), "{sender} {t:?}");
        }
    }

    #[test]
    fn a_table_is_drawn_as_a_disc_named_object() {
        let mut w = Watch::new(setup(Some(ObjectShape::Disc(0.6))));
        let out = plant_instant(&mut w, 0, 0.0);
        let Message::Scene(scene) = &out[1].message else {
            panic!("no scene");
        };
        let ids: Vec<&str> = scene.entities.iter().map(|e| e.id.as_str()).collect();
        assert_eq!(ids, ["robot/B", "robot/A", "object", "obstacle/0", "path"]);
        assert_eq!(scene.entities[2].cylinders[0].size.x, 1.2);
        assert_eq!(scene.entities[2].cylinders[0].pose.position.x, 1.0);
    }

    #[test]
    fn channels_are_the_fixed_four_then_one_per_robot() {
        let w = Watch::new(setup(None));
        let c: Vec<(String, &str)> = w
            .channels()
            .into_iter()
            .map(|c| (c.topic, c.schema.name))
            .collect();
        assert_eq!(
            c,
            [
                ("/truth".to_string(), "palanquin.Truth"),
                ("/scene".to_string(), "foxglove.SceneUpdate"),
                ("/tf".to_string(), "foxglove.FrameTransforms"),
                ("/events".to_string(), "foxglove.Log"),
                ("/robot/B/telemetry".to_string(), "palanquin.RobotTelemetry"),
                ("/robot/A/telemetry".to_string(), "palanquin.RobotTelemetry"),
            ]
        );
    }

    #[test]
    fn a_long_path_is_thinned_keeping_its_ends() {
        let pts: Vec<[f64; 2]> = (0..5003).map(|k| [k as f64, 0.0]).collect();
        let t = thin(pts.clone());
        assert!(t.len() <= PATH_POINTS, "{}", t.len());
        assert_eq!((t[0], *t.last().unwrap()), (pts[0], pts[5002]));
        assert_eq!(thin(pts[..10].to_vec()), pts[..10]);
    }

    #[test]
    fn the_setup_of_exp1_has_its_robots_object_and_planned_path() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/exp1.toml");
        let scn = crate::scenario::load(&path).unwrap();
        let team = crate::team::build(&scn, 1).unwrap();
        let s = Setup::from_team(&team);
        let names: Vec<&str> = s.robots.iter().map(|r| r.name.as_str()).collect();
        let want: Vec<&str> = team.members.iter().map(|m| m.name.as_str()).collect();
        assert_eq!(names, want);
        assert_eq!(s.robots[0].id, 1);
        assert!(s.robots.iter().all(|r| r.footprint_radius > 0.0));
        assert!(matches!(s.object, Some(ObjectShape::Rect(_))));
        assert!(s.path.len() >= 2 && s.path.len() <= PATH_POINTS);
        let start = team.mission.start;
        assert!((s.path[0][0] - start.x).hypot(s.path[0][1] - start.y) < 1e-6);
        let goal = team.mission.waypoints.last().unwrap();
        let end = s.path.last().unwrap();
        assert!(
            (end[0] - goal[0]).hypot(end[1] - goal[1]) < 0.05,
            "{end:?} {goal:?}"
        );
    }
}
