//! Foxglove's well-known messages this recording uses (foxglove.Log, foxglove.SceneUpdate,
//! foxglove.FrameTransforms), as serde types whose JSON validates against Foxglove's own
//! schemas (copied in `schemas/foxglove/`; the tests check it), and the helpers that build them
//! from a run's simple inputs: poses, radii, boxes, a path.
//!
//! The scene is planar: everything sits on z = 0 of the frame [`WORLD_FRAME`], a pose
//! `[x, y, theta]` (m, m, rad) becomes a translation and a rotation about z, and solids are
//! [`SOLID_HEIGHT`] tall. Robots' frames are named after the robots.

use serde::{Deserialize, Serialize};

/// The fixed frame of the scene and the parent of every robot's frame.
pub const WORLD_FRAME: &str = "world";
/// Height of the drawn robots, object and obstacles, m (for looking only).
pub const SOLID_HEIGHT: f64 = 0.3;
/// Width of the drawn planned path, m.
pub const PATH_THICKNESS: f64 = 0.02;

/// foxglove.Time / foxglove.Duration.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Time {
    /// Whole seconds.
    pub sec: u64,
    /// Nanoseconds, below 1e9.
    pub nsec: u32,
}

impl Time {
    /// The time of `t_ns` nanoseconds.
    pub fn from_ns(t_ns: u64) -> Time {
        Time {
            sec: t_ns / 1_000_000_000,
            nsec: (t_ns % 1_000_000_000) as u32,
        }
    }
}

/// foxglove.LogLevel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(into = "u8", try_from = "u8")]
pub enum LogLevel {
    /// 1.
    Debug,
    /// 2: phases, handovers.
    Info,
    /// 3: stops.
    Warning,
    /// 4: failures, aborts.
    Error,
}

impl From<LogLevel> for u8 {
    fn from(l: LogLevel) -> u8 {
        match l {
            LogLevel::Debug => 1,
            LogLevel::Info => 2,
            LogLevel::Warning => 3,
            LogLevel::Error => 4,
        }
    }
}

impl TryFrom<u8> for LogLevel {
    type Error = String;
    fn try_from(v: u8) -> Result<Self, String> {
        Ok(match v {
            1 => LogLevel::Debug,
            2 => LogLevel::Info,
            3 => LogLevel::Warning,
            4 => LogLevel::Error,
            _ => return Err(format!("log level {v} is not one palanquin writes")),
        })
    }
}

/// foxglove.Log: one event of the run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Log {
    /// When, on the recording's reference time.
    pub timestamp: Time,
    /// How serious.
    pub level: LogLevel,
    /// What happened, e.g. `"phase carry"`, `"stop PeerLost (member 2)"`.
    pub message: String,
    /// Who: the daemon's (robot's) name, or `"team"`.
    pub name: String,
    /// Always empty (no source file).
    pub file: String,
    /// Always 0.
    pub line: u32,
}

impl Log {
    /// An event at `t_ns` of `name`.
    pub fn new(t_ns: u64, level: LogLevel, name: &str, message: &str) -> Log {
        Log {
            timestamp: Time::from_ns(t_ns),
            level,
            message: message.to_string(),
            name: name.to_string(),
            file: String::new(),
            line: 0,
        }
    }
}

/// foxglove.Vector3 (also used for points).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// foxglove.Quaternion.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

impl Quaternion {
    /// A rotation by `theta` rad about z.
    pub fn about_z(theta: f64) -> Quaternion {
        Quaternion {
            x: 0.0,
            y: 0.0,
            z: (theta / 2.0).sin(),
            w: (theta / 2.0).cos(),
        }
    }
}

/// foxglove.Pose.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Position, m.
    pub position: Vector3,
    /// Orientation.
    pub orientation: Quaternion,
}

impl Pose {
    /// The planar pose `[x, y, theta]` lifted to height `z`.
    pub fn planar(pose: [f64; 3], z: f64) -> Pose {
        Pose {
            position: Vector3 {
                x: pose[0],
                y: pose[1],
                z,
            },
            orientation: Quaternion::about_z(pose[2]),
        }
    }
}

/// foxglove.Color, components in [0, 1].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Color {
    /// Red.
    pub r: f64,
    /// Green.
    pub g: f64,
    /// Blue.
    pub b: f64,
    /// Alpha.
    pub a: f64,
}

const ROBOT_COLOR: Color = Color {
    r: 0.2,
    g: 0.4,
    b: 0.9,
    a: 1.0,
};
const OBJECT_COLOR: Color = Color {
    r: 0.9,
    g: 0.6,
    b: 0.2,
    a: 1.0,
};
const OBSTACLE_COLOR: Color = Color {
    r: 0.5,
    g: 0.5,
    b: 0.5,
    a: 0.8,
};
const PATH_COLOR: Color = Color {
    r: 0.1,
    g: 0.8,
    b: 0.3,
    a: 1.0,
};

/// foxglove.CubePrimitive.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CubePrimitive {
    /// Centre.
    pub pose: Pose,
    /// Full extents, m.
    pub size: Vector3,
    /// Colour.
    pub color: Color,
}

/// foxglove.CylinderPrimitive.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CylinderPrimitive {
    /// Centre.
    pub pose: Pose,
    /// Bounding box (diameter, diameter, height), m.
    pub size: Vector3,
    /// 1: a cylinder.
    pub bottom_scale: f64,
    /// 1: a cylinder.
    pub top_scale: f64,
    /// Colour.
    pub color: Color,
}

/// foxglove.LinePrimitive (a line strip here).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LinePrimitive {
    /// foxglove.LineType: 0 is LINE_STRIP.
    #[serde(rename = "type")]
    pub kind: u8,
    /// Origin of the points.
    pub pose: Pose,
    /// Width, m.
    pub thickness: f64,
    /// Whether `thickness` is in pixels.
    pub scale_invariant: bool,
    /// The points.
    pub points: Vec<Vector3>,
    /// Colour of the whole line.
    pub color: Color,
    /// Per-point colours (empty: `color`).
    pub colors: Vec<Color>,
    /// Point indices (empty: in order).
    pub indices: Vec<u32>,
}

/// A primitive kind this crate never draws (arrows, spheres, triangles, texts, models): the
/// schema requires their lists, always empty here.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Unused {}

/// foxglove.SceneEntity.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SceneEntity {
    /// When.
    pub timestamp: Time,
    /// The frame its primitives are in.
    pub frame_id: String,
    /// Stable id: an update with the same id replaces the entity.
    pub id: String,
    /// Zero: until replaced.
    pub lifetime: Time,
    /// Whether it moves with its frame.
    pub frame_locked: bool,
    /// Key-value pairs (unused: empty).
    pub metadata: Vec<Unused>,
    /// Unused.
    pub arrows: Vec<Unused>,
    /// Boxes.
    pub cubes: Vec<CubePrimitive>,
    /// Unused.
    pub spheres: Vec<Unused>,
    /// Cylinders.
    pub cylinders: Vec<CylinderPrimitive>,
    /// Lines.
    pub lines: Vec<LinePrimitive>,
    /// Unused.
    pub triangles: Vec<Unused>,
    /// Unused.
    pub texts: Vec<Unused>,
    /// Unused.
    pub models: Vec<Unused>,
}

impl SceneEntity {
    /// An empty entity `id` at `t_ns` in the world frame, kept until replaced (lifetime 0).
    pub fn new(t_ns: u64, id: String) -> SceneEntity {
        SceneEntity {
            timestamp: Time::from_ns(t_ns),
            frame_id: WORLD_FRAME.to_string(),
            id,
            lifetime: Time::default(),
            frame_locked: false,
            metadata: Vec::new(),
            arrows: Vec::new(),
            cubes: Vec::new(),
            spheres: Vec::new(),
            cylinders: Vec::new(),
            lines: Vec::new(),
            triangles: Vec::new(),
            texts: Vec::new(),
            models: Vec::new(),
        }
    }
}

/// foxglove.SceneUpdate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SceneUpdate {
    /// Deletions (unused: entities are replaced by id).
    pub deletions: Vec<Unused>,
    /// The entities.
    pub entities: Vec<SceneEntity>,
}

/// foxglove.FrameTransform.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameTransform {
    /// When.
    pub timestamp: Time,
    /// Parent.
    pub parent_frame_id: String,
    /// Child.
    pub child_frame_id: String,
    /// The child's origin in the parent, m.
    pub translation: Vector3,
    /// The child's orientation in the parent.
    pub rotation: Quaternion,
}

/// foxglove.FrameTransforms.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameTransforms {
    /// The transforms.
    pub transforms: Vec<FrameTransform>,
}

/// A robot platform's outline.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Footprint {
    /// Round, radius m (drawn as a cylinder).
    Round(f64),
    /// Rectangular, length along the heading and width, m (drawn as a box).
    Rect(f64, f64),
}

/// A robot as drawn.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotShape {
    /// Its name (entity `robot/<name>`, frame `<name>`).
    pub name: String,
    /// Platform pose (x, y, theta), world frame.
    pub pose: [f64; 3],
    /// Outline.
    pub footprint: Footprint,
}

/// A box in the plane: the object, or a box obstacle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rect {
    /// Centre pose (x, y, angle), world frame.
    pub pose: [f64; 3],
    /// Half extents along its own axes, m.
    pub half_extents: [f64; 2],
}

/// An obstacle as drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Obstacle {
    /// Circle: centre (m) and radius (m).
    Circle([f64; 2], f64),
    /// Rotated box.
    Box(Rect),
}

/// What one scene update shows.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Scene<'a> {
    /// The robots.
    pub robots: &'a [RobotShape],
    /// The carried object.
    pub object: Option<Rect>,
    /// The obstacles.
    pub obstacles: &'a [Obstacle],
    /// The planned path of the tracked point, world frame, m (no line when it has fewer than
    /// two points).
    pub path: &'a [[f64; 2]],
}

fn cube(r: &Rect, color: Color) -> CubePrimitive {
    CubePrimitive {
        pose: Pose::planar(r.pose, SOLID_HEIGHT / 2.0),
        size: Vector3 {
            x: 2.0 * r.half_extents[0],
            y: 2.0 * r.half_extents[1],
            z: SOLID_HEIGHT,
        },
        color,
    }
}

fn cylinder(center: [f64; 3], radius: f64, color: Color) -> CylinderPrimitive {
    CylinderPrimitive {
        pose: Pose::planar(center, SOLID_HEIGHT / 2.0),
        size: Vector3 {
            x: 2.0 * radius,
            y: 2.0 * radius,
            z: SOLID_HEIGHT,
        },
        bottom_scale: 1.0,
        top_scale: 1.0,
        color,
    }
}

/// The scene at `t_ns`: entity `robot/<name>` per robot, `object`, `obstacle/<i>` per obstacle
/// (in the given order) and `path`; ids are stable, so each update replaces the last one's.
pub fn scene_update(t_ns: u64, scene: &Scene<'_>) -> SceneUpdate {
    let mut entities = Vec::new();
    for r in scene.robots {
        let mut e = SceneEntity::new(t_ns, format!("robot/{}", r.name));
        match r.footprint {
            Footprint::Round(radius) => e.cylinders.push(cylinder(r.pose, radius, ROBOT_COLOR)),
            Footprint::Rect(length, width) => e.cubes.push(cube(
                &Rect {
                    pose: r.pose,
                    half_extents: [length / 2.0, width / 2.0],
                },
                ROBOT_COLOR,
            )),
        }
        entities.push(e);
    }
    if let Some(o) = &scene.object {
        let mut e = SceneEntity::new(t_ns, "object".to_string());
        e.cubes.push(cube(o, OBJECT_COLOR));
        entities.push(e);
    }
    for (i, o) in scene.obstacles.iter().enumerate() {
        let mut e = SceneEntity::new(t_ns, format!("obstacle/{i}"));
        match o {
            Obstacle::Circle(c, radius) => {
                e.cylinders
                    .push(cylinder([c[0], c[1], 0.0], *radius, OBSTACLE_COLOR));
            }
            Obstacle::Box(r) => e.cubes.push(cube(r, OBSTACLE_COLOR)),
        }
        entities.push(e);
    }
    if scene.path.len() >= 2 {
        let mut e = SceneEntity::new(t_ns, "path".to_string());
        e.lines.push(LinePrimitive {
            kind: 0,
            pose: Pose::planar([0.0; 3], 0.0),
            thickness: PATH_THICKNESS,
            scale_invariant: false,
            points: scene
                .path
                .iter()
                .map(|p| Vector3 {
                    x: p[0],
                    y: p[1],
                    z: 0.0,
                })
                .collect(),
            color: PATH_COLOR,
            colors: Vec::new(),
            indices: Vec::new(),
        });
        entities.push(e);
    }
    SceneUpdate {
        deletions: Vec::new(),
        entities,
    }
}

/// `world` -> each robot's frame (named after the robot) at `t_ns`.
pub fn frame_transforms(t_ns: u64, robots: &[RobotShape]) -> FrameTransforms {
    FrameTransforms {
        transforms: robots
            .iter()
            .map(|r| {
                let p = Pose::planar(r.pose, 0.0);
                FrameTransform {
                    timestamp: Time::from_ns(t_ns),
                    parent_frame_id: WORLD_FRAME.to_string(),
                    child_frame_id: r.name.clone(),
                    translation: p.position,
                    rotation: p.orientation,
                }
            })
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_splits_seconds_and_nanoseconds() {
        assert_eq!(Time::from_ns(3_000_000_007), Time { sec: 3, nsec: 7 });
    }

    #[test]
    fn a_quarter_turn_is_the_documented_quaternion() {
        let q = Quaternion::about_z(std::f64::consts::FRAC_PI_2);
        assert!((q.z - 0.5f64.sqrt()).abs() < 1e-12 && (q.w - 0.5f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn the_scene_has_one_entity_per_thing_with_stable_ids() {
        let robots = [
            RobotShape {
                name: "A".into(),
                pose: [1.0, 2.0, 0.0],
                footprint: Footprint::Round(0.25),
            },
            RobotShape {
                name: "B".into(),
                pose: [0.0, 0.0, 0.0],
                footprint: Footprint::Rect(0.6, 0.4),
            },
        ];
        let obstacles = [
            Obstacle::Circle([5.0, 0.0], 0.5),
            Obstacle::Box(Rect {
                pose: [3.0, 1.0, 0.3],
                half_extents: [0.5, 0.2],
            }),
        ];
        let scene = Scene {
            robots: &robots,
            object: Some(Rect {
                pose: [0.5, 1.0, 0.0],
                half_extents: [1.0, 0.1],
            }),
            obstacles: &obstacles,
            path: &[[0.0, 0.0], [1.0, 0.0], [2.0, 0.5]],
        };
        let u = scene_update(5, &scene);
        let ids: Vec<_> = u.entities.iter().map(|e| e.id.as_str()).collect();
        assert_eq!(
            ids,
            [
                "robot/A",
                "robot/B",
                "object",
                "obstacle/0",
                "obstacle/1",
                "path"
            ]
        );
        assert_eq!(u.entities[0].cylinders[0].size.x, 0.5);
        assert_eq!(u.entities[1].cubes[0].size.x, 0.6);
        assert_eq!(u.entities[2].cubes[0].size.x, 2.0);
        assert_eq!(u.entities[5].lines[0].points.len(), 3);
        let tf = frame_transforms(5, &robots);
        assert_eq!(tf.transforms[0].child_frame_id, "A");
        assert_eq!(tf.transforms[0].translation.y, 2.0);
    }
}
