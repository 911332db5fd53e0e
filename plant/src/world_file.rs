//! World files: a world as a person describes it, resolved into the [`WorldConfig`] the
//! physics runs.
//!
//! A world file names its hardware once (`[platforms.NAME]`, `[effectors.NAME]`,
//! `[range_sensors.NAME]`), places the object (`[object]`: its kind, dimensions, mass,
//! friction and strength, and either its pose or the robot whose arm at home places it) and
//! each robot (`[[robots]]`: start pose, hardware by name, and the point of the object it
//! holds: a face, a point of the boundary, or a point it supports from below). What the
//! physics needs but a person should not compute is derived here: a stiff effector's rest pose
//! on its platform is where its palm meets its grasp point, pushing along the face's inward
//! normal; the object's pose can follow from an active arm's palm at its home.
//!
//! The object may rest on `[[supports]]` (stands or the ground) until the effectors' vertical
//! axes lift it; then a robot may `start` away from its station (its `pose`, where its grasp
//! resolves) and drive there to close its grasp.
//!
//! A world without `[object]` is a team that marches in formation: its robots name no effector
//! and no grasp. A robot without effector may also escort a team that carries an object.
//!
//! Resolving checks what makes a world unusable before any physics runs, each error naming the
//! key: duplicate robot names, start poses whose footprints overlap, a grasp point off the
//! object's boundary or beside the faces its kind can be held by (a round table top is held at
//! its rim only), an active arm whose palm at home is not at its grasp point, a name that no
//! table defines, and an object nobody can hold (a board needs both ends; a box needs two
//! opposite faces to squeeze it; a table, rim grasps with no gap wider than half a turn). The resolved world
//! is then checked by [`WorldConfig::validate`].
//!
//! The format, with every key, is in `scenarios/worlds/README.md`; the paper's set-ups are
//! `scenarios/worlds/exp1.toml` and `exp6.toml`.

use std::collections::BTreeMap;

use serde::Deserialize;

use crate::config::{
    ActiveArmConfig, BoardConfig, BoxConfig, ContactConfig, EffectorConfig, Face, Grasp,
    LiftConfig, ObjectConfig, ObstacleConfig, PASSIVE_COUPLING_CORRELATION, PlatformConfig,
    RangeSensorConfig, RobotConfig, StiffEffectorConfig, SupportConfig, TableConfig, WorldConfig,
    make_positive_definite,
};
use crate::error::ConfigError;
use crate::math::{arm_to_world, world_to_arm, wrap_angle};

/// How far (m) a grasp point given as coordinates may lie from the object's boundary.
pub const BOUNDARY_TOLERANCE: f64 = 1e-3;
/// How far (m) an active arm's palm at home may be from its grasp point: the arm's
/// controller closes a gap of this size when it takes up the squeeze (ours: 2 cm of the
/// testbed arm's +-75 mm stroke).
pub const HOME_TOLERANCE: f64 = 0.02;

/// A world file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldSpec {
    /// Fixed physics rate, Hz (default 1000, DESIGN.md).
    #[serde(default = "default_rate")]
    pub physics_rate_hz: f64,
    /// Gravity, m/s^2 (default 9.81).
    #[serde(default = "default_gravity")]
    pub gravity: f64,
    /// Penalty contact and grasp-failure parameters (default: [`ContactConfig::default`]).
    #[serde(default)]
    pub contact: ContactConfig,
    /// Platform models by name.
    #[serde(default)]
    pub platforms: BTreeMap<String, PlatformConfig>,
    /// Effector models by name.
    #[serde(default)]
    pub effectors: BTreeMap<String, EffectorSpec>,
    /// Range sensor models by name.
    #[serde(default)]
    pub range_sensors: BTreeMap<String, RangeSensorConfig>,
    /// The carried object; none for a team that marches in formation without one (its robots
    /// then have no effector and no grasp).
    #[serde(default)]
    pub object: Option<ObjectSpec>,
    /// The robots, in member order (member id = index + 1).
    pub robots: Vec<RobotSpec>,
    /// Static obstacles.
    #[serde(default)]
    pub obstacles: Vec<ObstacleConfig>,
    /// `[[supports]]`: what the object rests on until it is lifted (none: it starts held).
    #[serde(default)]
    pub supports: Vec<SupportConfig>,
}

fn default_rate() -> f64 {
    1000.0
}
fn default_gravity() -> f64 {
    crate::config::STANDARD_GRAVITY
}

/// `[object]`: the carried object, by `kind`.
#[derive(Clone, Debug, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ObjectSpec {
    /// A rigid box (any rectangular rigid body: the paper's box, a long rigid beam).
    Box(BoxSpec),
    /// The flexible board: a beam along its length, held at both ends, optionally supported.
    Board(BoardSpec),
    /// A round table top: a rigid disc held at its rim.
    Table(TableSpec),
}

/// A round table top: [`TableConfig`]'s fields and a placement.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableSpec {
    /// Radius, m.
    pub radius: f64,
    /// Thickness of the top, m.
    pub thickness: f64,
    /// Weight, N.
    pub weight: f64,
    /// Friction coefficient palm-rim.
    pub friction: f64,
    /// Normal force above which a contact crushes the rim, N.
    pub crush_limit: f64,
    /// The centre's pose `(x m, y m, theta rad)` (or `placed_by`).
    #[serde(default)]
    pub pose: Option<[f64; 3]>,
    /// The robot whose active arm at home places the table (or `pose`).
    #[serde(default)]
    pub placed_by: Option<String>,
}

/// A rigid box: [`BoxConfig`]'s fields and a placement.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxSpec {
    /// Footprint `(length x, width y)` and height, m.
    pub size: [f64; 3],
    /// Weight, N.
    pub weight: f64,
    /// Friction coefficient palm-box.
    pub friction: f64,
    /// Normal force above which a contact crushes the box, N.
    pub crush_limit: f64,
    /// The centre's pose `(x m, y m, theta rad)` (or `placed_by`).
    #[serde(default)]
    pub pose: Option<[f64; 3]>,
    /// The robot whose active arm at home places the box (or `pose`).
    #[serde(default)]
    pub placed_by: Option<String>,
}

/// The flexible board: [`BoardConfig`]'s fields and a placement.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoardSpec {
    /// Length along x between the end contacts, m.
    pub length: f64,
    /// Width, m.
    pub width: f64,
    /// Thickness, m.
    pub thickness: f64,
    /// Weight, N.
    pub weight: f64,
    /// Equivalent Young's modulus, Pa.
    pub youngs_modulus: f64,
    /// Equivalent outer-fibre bending strength, Pa.
    pub flexural_strength: f64,
    /// Friction coefficient palm-board edge.
    pub friction: f64,
    /// Normal force above which an end contact crushes the board's edge, N.
    pub crush_limit: f64,
    /// The centre's pose `(x m, y m, theta rad)` (or `placed_by`).
    #[serde(default)]
    pub pose: Option<[f64; 3]>,
    /// The robot whose active arm at home places the board (or `pose`).
    #[serde(default)]
    pub placed_by: Option<String>,
}

/// `[effectors.NAME]`: an effector model, by `kind`.
#[derive(Clone, Debug, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum EffectorSpec {
    /// The actively controlled compliant 3-limb arm (robot B's), [`ActiveArmConfig`]'s fields.
    ActiveArm(ActiveArmConfig),
    /// A stiff fork-lift with a vertical lift joint (robot A's); needs `lift`.
    ForkLift(StiffSpec),
    /// A passive stiff arm with one revolute joint (robot C's).
    PassiveRevolute(StiffSpec),
}

/// A stiff effector's palm and compliance; its rest pose follows from the grasp.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StiffSpec {
    /// Symmetric positive definite in-plane stiffness (x along the contact line, y normal,
    /// theta) (N/m, N/m, N m); or `stiffness_printed`.
    #[serde(default)]
    pub stiffness: Option<[[f64; 3]; 3]>,
    /// A stiffness as the paper prints it (indefinite): made positive definite by
    /// [`make_positive_definite`] with [`PASSIVE_COUPLING_CORRELATION`].
    #[serde(default)]
    pub stiffness_printed: Option<[[f64; 3]; 3]>,
    /// Viscous damping of `(x, y, theta)` (N s/m, N s/m, N m s); or `damping_ratio`.
    #[serde(default)]
    pub damping: Option<[f64; 3]>,
    /// Damping as a ratio of critical per axis, with the palm's mass and inertia.
    #[serde(default)]
    pub damping_ratio: Option<f64>,
    /// Effective moving mass of the palm, kg.
    pub palm_mass: f64,
    /// Effective yaw inertia of the palm, kg m^2.
    pub palm_inertia: f64,
    /// Length of the palm's contact line, m.
    pub contact_length: f64,
    /// Standard deviation of the joint sensor (rad for the revolute joint, m for the lift).
    pub joint_noise_std: f64,
    /// Passive revolute arm: the joint's position in the arm frame, m (default `[0, 0]`).
    #[serde(default)]
    pub joint: Option<[f64; 2]>,
    /// Passive revolute arm: the link's yaw inertia about the joint, kg m^2.
    #[serde(default)]
    pub link_inertia: Option<f64>,
    /// Passive revolute arm: viscous friction of the joint, N m s/rad.
    #[serde(default)]
    pub joint_friction: Option<f64>,
    /// Passive revolute arm: spring back to the joint's zero, N m/rad.
    #[serde(default)]
    pub joint_stiffness: Option<f64>,
    /// The vertical axis: a fork-lift's lift joint (required), or a passive revolute arm's
    /// optional axis.
    #[serde(default)]
    pub lift: Option<LiftConfig>,
}

/// `[[robots]]`: one mobile manipulator.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// Unique name (the paper's letters; any text without spaces).
    pub name: String,
    /// The platform's pose where it holds its grasp `(x m, y m, heading rad)`: its start
    /// pose unless `start` is given.
    pub pose: [f64; 3],
    /// Where the platform starts, if not at `pose` (a dispersed team that drives to its
    /// stations, grasps and lifts; needs `[[supports]]` for the object to rest on).
    #[serde(default)]
    pub start: Option<[f64; 3]>,
    /// A `[platforms.NAME]` of this file.
    pub platform: String,
    /// An `[effectors.NAME]` of this file; none for a robot with its platform alone.
    #[serde(default)]
    pub effector: Option<String>,
    /// What of the object it holds (with an effector; none without).
    #[serde(default)]
    pub grasp: Option<GraspSpec>,
    /// A `[range_sensors.NAME]` of this file, if it has one.
    #[serde(default)]
    pub range_sensor: Option<String>,
}

/// A robot's grasp: exactly one of `face` (with `along`), `at`, `rim` or `support`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraspSpec {
    /// The face it presses on, at its centre shifted by `along`.
    #[serde(default)]
    pub face: Option<Face>,
    /// Offset along the face from its centre, m (object frame: y on the x faces, x on the y
    /// faces).
    #[serde(default)]
    pub along: Option<f64>,
    /// A point of the object's boundary, object frame, m.
    #[serde(default)]
    pub at: Option<[f64; 2]>,
    /// A round table top's rim at this angle of its frame, rad.
    #[serde(default)]
    pub rim: Option<f64>,
    /// A point under the object it supports from below (fork-lift and board), object frame, m.
    #[serde(default)]
    pub support: Option<[f64; 2]>,
}

impl WorldSpec {
    /// Parses a world file's text (errors carry toml's line and column).
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        toml::from_str(text).map_err(|e| ConfigError::Invalid {
            path: String::new(),
            reason: e.to_string(),
        })
    }

    /// The robots' names, in member order.
    pub fn names(&self) -> Vec<&str> {
        self.robots.iter().map(|r| r.name.as_str()).collect()
    }

    /// The world for `seed`, checked. Errors name the key (`robots[2].grasp.at`).
    pub fn resolve(&self, seed: u64) -> Result<WorldConfig, ConfigError> {
        let bad = |path: String, reason: String| ConfigError::Invalid { path, reason };
        self.check_team()?;
        let shape = self.object.as_ref().map(Shape::of);
        let grasps = self
            .robots
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let key = |k: &str| format!("robots[{i}].{k}");
                match (&r.effector, &r.grasp, &shape) {
                    (None, None, _) => Ok(None),
                    (Some(_), Some(g), Some(s)) => resolve_grasp(g, s, &key("grasp")).map(Some),
                    (None, Some(_), _) => Err(bad(
                        key("grasp"),
                        "a robot without effector holds nothing (give it an effector, or no \
                         grasp)"
                            .into(),
                    )),
                    (Some(e), None, Some(s)) => Err(bad(
                        key("grasp"),
                        format!(
                            "missing: `{e}` must hold the {} ({})",
                            s.kind,
                            if s.radius.is_some() {
                                "rim or at"
                            } else {
                                "face, at or support"
                            }
                        ),
                    )),
                    (Some(_), _, None) => Err(bad(
                        key("effector"),
                        "the world has no [object]: a robot that marches in formation has no \
                         effector and no grasp"
                            .into(),
                    )),
                }
            })
            .collect::<Result<Vec<_>, _>>()?;
        if let Some(shape) = &shape {
            let held: Vec<&ResolvedGrasp> = grasps.iter().flatten().collect();
            check_holdable(shape, &held)?;
        }

        let effector = |i: usize| -> Result<&EffectorSpec, ConfigError> {
            let r = &self.robots[i];
            let name = r.effector.as_deref().unwrap_or_default();
            self.effectors.get(name).ok_or_else(|| {
                bad(
                    format!("robots[{i}].effector"),
                    format!(
                        "no [effectors.{name}] in this file (defined: {})",
                        list(self.effectors.keys())
                    ),
                )
            })
        };
        let placement = shape
            .as_ref()
            .map(|s| (s.placement.pose, &s.placement.placed_by));
        let object_pose = match placement.unwrap_or((Some([0.0; 3]), &None)) {
            (Some(p), None) => p,
            (None, Some(by)) => {
                let i = self
                    .robots
                    .iter()
                    .position(|r| &r.name == by)
                    .ok_or_else(|| {
                        bad(
                            "object.placed_by".into(),
                            format!("no robot `{by}` (robots: {})", self.names().join(", ")),
                        )
                    })?;
                let EffectorSpec::ActiveArm(arm) = effector(i)? else {
                    return Err(bad(
                        "object.placed_by".into(),
                        format!("`{by}` has no active arm: only an arm's home places the object"),
                    ));
                };
                let g = grasps[i].as_ref().ok_or_else(|| {
                    bad(
                        format!("robots[{i}].grasp"),
                        format!("missing: `{by}` places the object"),
                    )
                })?;
                let r = &self.robots[i];
                let home = arm.geometry.home;
                let palm = arm_to_world(r.pose, [home[0], home[1]]);
                let push = r.pose[2] + home[2];
                let theta = wrap_angle(push - g.push);
                let (s, c) = theta.sin_cos();
                let gp = [c * g.at[0] - s * g.at[1], s * g.at[0] + c * g.at[1]];
                [palm[0] - gp[0], palm[1] - gp[1], theta]
            }
            _ => {
                return Err(bad(
                    "object".into(),
                    "give exactly one of `pose` and `placed_by`".into(),
                ));
            }
        };
        let to_world = |g: &ResolvedGrasp| {
            let (s, c) = object_pose[2].sin_cos();
            (
                [
                    object_pose[0] + c * g.at[0] - s * g.at[1],
                    object_pose[1] + s * g.at[0] + c * g.at[1],
                ],
                wrap_angle(object_pose[2] + g.push),
            )
        };

        let mut robots = Vec::with_capacity(self.robots.len());
        for (i, (r, g)) in self.robots.iter().zip(&grasps).enumerate() {
            let key = |k: &str| format!("robots[{i}].{k}");
            let platform = self.platforms.get(&r.platform).ok_or_else(|| {
                bad(
                    key("platform"),
                    format!(
                        "no [platforms.{}] in this file (defined: {})",
                        r.platform,
                        list(self.platforms.keys())
                    ),
                )
            })?;
            let range_sensor = match &r.range_sensor {
                None => None,
                Some(n) => Some(self.range_sensors.get(n).cloned().ok_or_else(|| {
                    bad(
                        key("range_sensor"),
                        format!(
                            "no [range_sensors.{n}] in this file (defined: {})",
                            list(self.range_sensors.keys())
                        ),
                    )
                })?),
            };
            let (initial_pose, station) = match r.start {
                Some(s) => (s, Some(r.pose)),
                None => (r.pose, None),
            };
            let Some(g) = g else {
                robots.push(RobotConfig {
                    name: r.name.clone(),
                    initial_pose,
                    platform: platform.clone(),
                    effector: EffectorConfig::None,
                    grasp: Grasp::None,
                    range_sensor,
                    station,
                });
                continue;
            };
            let (p, push) = to_world(g);
            let fx = format!("effectors.{}", r.effector.as_deref().unwrap_or_default());
            let effector = match effector(i)? {
                EffectorSpec::ActiveArm(a) => {
                    if g.support {
                        return Err(bad(
                            key("grasp.support"),
                            "an active arm holds a face; only a fork-lift supports".into(),
                        ));
                    }
                    let home = a.geometry.home;
                    let palm = arm_to_world(r.pose, [home[0], home[1]]);
                    let gap = (palm[0] - p[0]).hypot(palm[1] - p[1]);
                    if gap > HOME_TOLERANCE {
                        return Err(bad(
                            key("pose"),
                            format!(
                                "the arm's palm at home is {:.0} mm from its grasp point \
                                 (world [{:.3}, {:.3}]); it must be within {:.0} mm",
                                gap * 1e3,
                                p[0],
                                p[1],
                                HOME_TOLERANCE * 1e3
                            ),
                        ));
                    }
                    let tilt = wrap_angle(r.pose[2] + home[2] - push).abs();
                    if tilt > self.contact.max_tilt {
                        return Err(bad(
                            key("pose"),
                            format!(
                                "the arm's palm at home is {:.1} deg off the face's normal \
                                 (contact.max_tilt: {:.1} deg)",
                                tilt.to_degrees(),
                                self.contact.max_tilt.to_degrees()
                            ),
                        ));
                    }
                    EffectorConfig::ActiveArm(a.clone())
                }
                EffectorSpec::ForkLift(s) => {
                    let lift = s.lift.clone().ok_or_else(|| {
                        bad(format!("{fx}.lift"), "a fork-lift needs its lift".into())
                    })?;
                    if s.has_joint_fields() {
                        return Err(bad(
                            fx.clone(),
                            "joint, link_inertia, joint_friction and joint_stiffness belong to \
                             a passive_revolute arm"
                                .into(),
                        ));
                    }
                    EffectorConfig::ForkLift {
                        arm: s.at(mount_at(r.pose, p, push), &fx)?,
                        lift,
                    }
                }
                EffectorSpec::PassiveRevolute(s) => {
                    if g.support {
                        return Err(bad(
                            key("grasp.support"),
                            "a revolute arm holds a face; only a fork-lift supports".into(),
                        ));
                    }
                    let mut c = s.at(mount_at(r.pose, p, push), &fx)?;
                    c.joint = Some(s.joint.unwrap_or([0.0, 0.0]));
                    c.link_inertia = s.link_inertia;
                    c.joint_friction = s.joint_friction;
                    c.joint_stiffness = s.joint_stiffness;
                    c.lift = s.lift.clone();
                    EffectorConfig::PassiveRevolute(c)
                }
            };
            robots.push(RobotConfig {
                name: r.name.clone(),
                initial_pose,
                station,
                platform: platform.clone(),
                effector,
                grasp: match (g.face, g.rim) {
                    (Some(f), _) => Grasp::Face(f),
                    (None, Some(a)) => Grasp::Rim(a),
                    (None, None) => Grasp::Support,
                },
                range_sensor,
            });
        }
        // Palms side by side on one face must not overlap.
        let contact_length = |e: &EffectorConfig| match e {
            EffectorConfig::ActiveArm(a) => a.contact_length,
            EffectorConfig::PassiveRevolute(s) | EffectorConfig::ForkLift { arm: s, .. } => {
                s.contact_length
            }
            EffectorConfig::None => 0.0,
        };
        for j in 0..robots.len() {
            for i in 0..j {
                let (Some(gi), Some(gj)) = (&grasps[i], &grasps[j]) else {
                    continue;
                };
                if gi.support || gj.support || gi.face != gj.face {
                    continue;
                }
                let d = (gi.at[0] - gj.at[0]).hypot(gi.at[1] - gj.at[1]);
                let need = 0.5
                    * (contact_length(&robots[i].effector) + contact_length(&robots[j].effector));
                if d < need {
                    return Err(bad(
                        format!("robots[{j}].grasp"),
                        format!(
                            "its palm overlaps robot {}'s on the {}: their grasp points are \
                             {:.0} mm apart, their contact lines need {:.0} mm",
                            robots[i].name,
                            match gj.face {
                                Some(f) => format!("{f:?} face"),
                                None => "rim".into(),
                            },
                            d * 1e3,
                            need * 1e3
                        ),
                    ));
                }
            }
        }
        let object = self.object.as_ref().map(|o| match o {
            ObjectSpec::Box(b) => ObjectConfig::Box(BoxConfig {
                size: b.size,
                weight: b.weight,
                friction: b.friction,
                crush_limit: b.crush_limit,
                initial_pose: object_pose,
            }),
            ObjectSpec::Table(t) => ObjectConfig::Table(TableConfig {
                radius: t.radius,
                thickness: t.thickness,
                weight: t.weight,
                friction: t.friction,
                crush_limit: t.crush_limit,
                initial_pose: object_pose,
            }),
            ObjectSpec::Board(b) => ObjectConfig::Board(BoardConfig {
                length: b.length,
                width: b.width,
                thickness: b.thickness,
                weight: b.weight,
                youngs_modulus: b.youngs_modulus,
                flexural_strength: b.flexural_strength,
                friction: b.friction,
                crush_limit: b.crush_limit,
                initial_pose: object_pose,
            }),
        });
        let w = WorldConfig {
            seed,
            physics_rate_hz: self.physics_rate_hz,
            gravity: self.gravity,
            robots,
            object,
            contact: self.contact.clone(),
            obstacles: self.obstacles.clone(),
            supports: self.supports.clone(),
        };
        self.check_starts(&w)?;
        w.validate()?;
        Ok(w)
    }

    /// Start poses (`start`): with an object, only with supports to rest it on (a team
    /// without one gathers from anywhere); each clear of the other robots' start footprints,
    /// of the object and of the obstacles.
    fn check_starts(&self, w: &WorldConfig) -> Result<(), ConfigError> {
        let bad = |path: String, reason: String| Err(ConfigError::Invalid { path, reason });
        let Some(first) = self.robots.iter().position(|r| r.start.is_some()) else {
            return Ok(());
        };
        if self.supports.is_empty() && w.object.is_some() {
            return bad(
                format!("robots[{first}].start"),
                "a robot that starts away from its station cannot hold the object at the \
                 start: give the world [[supports]] for the object to rest on"
                    .into(),
            );
        }
        let has_start = |i: usize| self.robots[i].start.is_some();
        for (j, b) in w.robots.iter().enumerate() {
            for (i, a) in w.robots.iter().enumerate().take(j) {
                if !(has_start(i) || has_start(j)) {
                    continue;
                }
                let (p, q) = (a.initial_pose, b.initial_pose);
                let d = (p[0] - q[0]).hypot(p[1] - q[1]);
                let (ra, rb) = (a.platform.footprint_radius, b.platform.footprint_radius);
                if d < ra + rb {
                    let (k, other) = if has_start(j) { (j, i) } else { (i, j) };
                    return bad(
                        format!("robots[{k}].start"),
                        format!(
                            "`{}` starts {d:.3} m from `{}`: their footprints ({:.2} m and \
                             {:.2} m radius) overlap",
                            w.robots[k].name,
                            w.robots[other].name,
                            w.robots[k].platform.footprint_radius,
                            w.robots[other].platform.footprint_radius
                        ),
                    );
                }
            }
        }
        for (j, b) in w.robots.iter().enumerate() {
            if !has_start(j) {
                continue;
            }
            let key = format!("robots[{j}].start");
            let (p, rb) = (b.initial_pose, b.platform.footprint_radius);
            let centre = [p[0], p[1]];
            let on_object = match &w.object {
                Some(ObjectConfig::Box(o)) => {
                    crate::obstacle::Obstacle::from(&ObstacleConfig::Rect {
                        centre: [o.initial_pose[0], o.initial_pose[1]],
                        size: [o.size[0], o.size[1]],
                        angle: o.initial_pose[2],
                    })
                    .overlaps_circle(centre, rb)
                }
                Some(ObjectConfig::Board(o)) => {
                    crate::obstacle::Obstacle::from(&ObstacleConfig::Rect {
                        centre: [o.initial_pose[0], o.initial_pose[1]],
                        size: [o.length, o.width],
                        angle: o.initial_pose[2],
                    })
                    .overlaps_circle(centre, rb)
                }
                Some(ObjectConfig::Table(t)) => {
                    (t.initial_pose[0] - p[0]).hypot(t.initial_pose[1] - p[1]) < t.radius + rb
                }
                _ => false,
            };
            if on_object {
                return bad(
                    key,
                    format!(
                        "`{}`'s footprint ({rb:.2} m radius) at [{:.3}, {:.3}] overlaps the object",
                        b.name, p[0], p[1]
                    ),
                );
            }
            for (k, o) in w.obstacles.iter().enumerate() {
                if crate::obstacle::Obstacle::from(o).overlaps_circle(centre, rb) {
                    return bad(
                        key,
                        format!(
                            "`{}`'s footprint ({rb:.2} m radius) at [{:.3}, {:.3}] overlaps \
                             obstacles[{k}]",
                            b.name, p[0], p[1]
                        ),
                    );
                }
            }
        }
        Ok(())
    }

    /// Names unique and present, start footprints apart.
    fn check_team(&self) -> Result<(), ConfigError> {
        let bad = |path: String, reason: String| Err(ConfigError::Invalid { path, reason });
        if self.robots.is_empty() {
            return bad("robots".into(), "a world needs at least one robot".into());
        }
        for (i, r) in self.robots.iter().enumerate() {
            if r.name.is_empty() || r.name.chars().any(char::is_whitespace) {
                return bad(
                    format!("robots[{i}].name"),
                    format!("`{}`: a name is non-empty text without spaces", r.name),
                );
            }
            if let Some(j) = self.robots[..i].iter().position(|o| o.name == r.name) {
                return bad(
                    format!("robots[{i}].name"),
                    format!("`{}` is already the name of robots[{j}]", r.name),
                );
            }
            if r.pose.iter().any(|v| !v.is_finite()) {
                return bad(format!("robots[{i}].pose"), "must be finite".into());
            }
            if r.start.is_some_and(|s| s.iter().any(|v| !v.is_finite())) {
                return bad(format!("robots[{i}].start"), "must be finite".into());
            }
        }
        let radius = |r: &RobotSpec| self.platforms.get(&r.platform).map(|p| p.footprint_radius);
        for (i, a) in self.robots.iter().enumerate() {
            for (j, b) in self.robots.iter().enumerate().skip(i + 1) {
                let (Some(ra), Some(rb)) = (radius(a), radius(b)) else {
                    continue;
                };
                let d = (a.pose[0] - b.pose[0]).hypot(a.pose[1] - b.pose[1]);
                if d < ra + rb {
                    return bad(
                        format!("robots[{j}].pose"),
                        format!(
                            "`{}` starts {:.3} m from `{}`: their footprints ({:.2} m and {:.2} m \
                             radius) overlap",
                            b.name, d, a.name, rb, ra
                        ),
                    );
                }
            }
        }
        Ok(())
    }
}

impl StiffSpec {
    fn has_joint_fields(&self) -> bool {
        self.joint.is_some()
            || self.link_inertia.is_some()
            || self.joint_friction.is_some()
            || self.joint_stiffness.is_some()
    }

    /// The effector with its rest pose at `mount` (arm frame).
    fn at(&self, mount: [f64; 3], key: &str) -> Result<StiffEffectorConfig, ConfigError> {
        let bad = |k: &str, reason: &str| ConfigError::Invalid {
            path: format!("{key}.{k}"),
            reason: reason.into(),
        };
        let stiffness = match (self.stiffness, self.stiffness_printed) {
            (Some(k), None) => k,
            (None, Some(k)) => make_positive_definite(k, PASSIVE_COUPLING_CORRELATION),
            _ => {
                return Err(bad(
                    "stiffness",
                    "give exactly one of `stiffness` and `stiffness_printed`",
                ));
            }
        };
        let damping = match (self.damping, self.damping_ratio) {
            (Some(d), None) => d,
            (None, Some(zeta)) => [
                2.0 * zeta * (stiffness[0][0] * self.palm_mass).sqrt(),
                2.0 * zeta * (stiffness[1][1] * self.palm_mass).sqrt(),
                2.0 * zeta * (stiffness[2][2] * self.palm_inertia).sqrt(),
            ],
            _ => {
                return Err(bad(
                    "damping",
                    "give exactly one of `damping` and `damping_ratio`",
                ));
            }
        };
        Ok(StiffEffectorConfig {
            mount,
            stiffness,
            damping,
            palm_mass: self.palm_mass,
            palm_inertia: self.palm_inertia,
            contact_length: self.contact_length,
            joint_noise_std: self.joint_noise_std,
            joint: None,
            link_inertia: None,
            joint_friction: None,
            joint_stiffness: None,
            lift: None,
        })
    }
}

/// Rest pose (arm frame) of a palm at world point `p` pushing along world angle `push`, on a
/// platform at `pose`.
pub fn mount_at(pose: [f64; 3], p: [f64; 2], push: f64) -> [f64; 3] {
    let a = world_to_arm(pose, p);
    [a[0], a[1], wrap_angle(push - pose[2])]
}

/// Where the object starts: its pose, or the robot whose active arm at home places it.
struct Placement {
    pose: Option<[f64; 3]>,
    placed_by: Option<String>,
}

/// The object's outline, as the grasps see it.
struct Shape {
    kind: &'static str,
    half: [f64; 2],
    /// A round table top's radius (its outline is the circle, `half` its bounding box).
    radius: Option<f64>,
    /// Faces a palm may press on.
    faces: &'static [Face],
    placement: Placement,
}

impl Shape {
    fn of(o: &ObjectSpec) -> Self {
        match o {
            ObjectSpec::Box(b) => Shape {
                kind: "box",
                half: [0.5 * b.size[0], 0.5 * b.size[1]],
                radius: None,
                faces: &[Face::PlusX, Face::MinusX, Face::PlusY, Face::MinusY],
                placement: Placement {
                    pose: b.pose,
                    placed_by: b.placed_by.clone(),
                },
            },
            ObjectSpec::Table(t) => Shape {
                kind: "table",
                half: [t.radius, t.radius],
                radius: Some(t.radius),
                faces: &[],
                placement: Placement {
                    pose: t.pose,
                    placed_by: t.placed_by.clone(),
                },
            },
            ObjectSpec::Board(b) => Shape {
                kind: "board",
                half: [0.5 * b.length, 0.5 * b.width],
                radius: None,
                faces: &[Face::PlusX, Face::MinusX],
                placement: Placement {
                    pose: b.pose,
                    placed_by: b.placed_by.clone(),
                },
            },
        }
    }
}

/// A grasp in the object's frame.
struct ResolvedGrasp {
    /// Contact point, object frame, m.
    at: [f64; 2],
    /// The direction the palm pushes, object frame, rad (the face's inward normal).
    push: f64,
    /// The face, or `None` for a rim or a support from below.
    face: Option<Face>,
    /// The rim's angle, table frame, rad.
    rim: Option<f64>,
    support: bool,
}

fn inward(f: Face) -> f64 {
    use core::f64::consts::{FRAC_PI_2, PI};
    match f {
        Face::PlusX => PI,
        Face::MinusX => 0.0,
        Face::PlusY => -FRAC_PI_2,
        Face::MinusY => FRAC_PI_2,
    }
}

fn resolve_grasp(g: &GraspSpec, s: &Shape, key: &str) -> Result<ResolvedGrasp, ConfigError> {
    let bad = |k: &str, reason: String| ConfigError::Invalid {
        path: if k.is_empty() {
            key.into()
        } else {
            format!("{key}.{k}")
        },
        reason,
    };
    let [hx, hy] = s.half;
    let held = |f: Face| s.faces.contains(&f);
    let faces_named = || {
        s.faces
            .iter()
            .map(|f| format!("{f:?}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    if let Some(r) = s.radius {
        return resolve_rim(g, r, key);
    }
    if g.rim.is_some() {
        return Err(bad(
            "rim",
            format!("a {} has no rim: only a round table top has one", s.kind),
        ));
    }
    match (g.face, g.at, g.support) {
        (Some(f), None, None) => {
            if !held(f) {
                return Err(bad(
                    "face",
                    format!("a {} is held only on {}", s.kind, faces_named()),
                ));
            }
            let along = g.along.unwrap_or(0.0);
            let (at, extent) = match f {
                Face::PlusX => ([hx, along], hy),
                Face::MinusX => ([-hx, along], hy),
                Face::PlusY => ([along, hy], hx),
                Face::MinusY => ([along, -hy], hx),
            };
            if !(along.is_finite() && along.abs() <= extent) {
                return Err(bad(
                    "along",
                    format!(
                        "{along} m is off the {f:?} face (it spans +-{extent:.3} m of the {})",
                        s.kind
                    ),
                ));
            }
            Ok(ResolvedGrasp {
                at,
                push: inward(f),
                face: Some(f),
                rim: None,
                support: false,
            })
        }
        (None, Some(at), None) => {
            if g.along.is_some() {
                return Err(bad("along", "belongs to `face`, not to `at`".into()));
            }
            let [u, v] = at;
            let on_x = (u.abs() - hx).abs() <= BOUNDARY_TOLERANCE && v.abs() <= hy;
            let on_y = (v.abs() - hy).abs() <= BOUNDARY_TOLERANCE && u.abs() <= hx;
            let face = match (on_x, on_y) {
                (true, false) => {
                    if u > 0.0 {
                        Face::PlusX
                    } else {
                        Face::MinusX
                    }
                }
                (false, true) => {
                    if v > 0.0 {
                        Face::PlusY
                    } else {
                        Face::MinusY
                    }
                }
                (true, true) => {
                    return Err(bad(
                        "at",
                        format!(
                            "[{u}, {v}] is a corner of the {}: a palm holds a face",
                            s.kind
                        ),
                    ));
                }
                (false, false) => {
                    // Distance to the rectangle's outline, inside or out.
                    let dx = u.abs() - hx;
                    let dy = v.abs() - hy;
                    let d = if dx <= 0.0 && dy <= 0.0 {
                        -dx.max(dy)
                    } else {
                        dx.max(0.0).hypot(dy.max(0.0))
                    };
                    return Err(bad(
                        "at",
                        format!(
                            "[{u}, {v}] is not on the {}'s boundary: {:.0} mm from it (its faces \
                             are at x = +-{hx:.3} m, y = +-{hy:.3} m of its frame)",
                            s.kind,
                            d * 1e3
                        ),
                    ));
                }
            };
            if !held(face) {
                return Err(bad(
                    "at",
                    format!(
                        "[{u}, {v}] is on the {face:?} face; a {} is held only on {}",
                        s.kind,
                        faces_named()
                    ),
                ));
            }
            let at = match face {
                Face::PlusX => [hx, v],
                Face::MinusX => [-hx, v],
                Face::PlusY => [u, hy],
                Face::MinusY => [u, -hy],
            };
            Ok(ResolvedGrasp {
                at,
                push: inward(face),
                face: Some(face),
                rim: None,
                support: false,
            })
        }
        (None, None, Some(at)) => {
            if s.kind != "board" {
                return Err(bad(
                    "support",
                    format!("only a board is supported from below, not a {}", s.kind),
                ));
            }
            if !(at[0].abs() < hx && at[1].abs() < hy) {
                return Err(bad(
                    "support",
                    format!("[{}, {}] is not under the {}", at[0], at[1], s.kind),
                ));
            }
            Ok(ResolvedGrasp {
                at,
                push: 0.0,
                face: None,
                rim: None,
                support: true,
            })
        }
        _ => Err(bad(
            "",
            "give exactly one of `face`, `at` and `support`".into(),
        )),
    }
}

/// A grasp of a round table top of radius `r`: `rim` (an angle) or `at` (a point of the rim).
fn resolve_rim(g: &GraspSpec, r: f64, key: &str) -> Result<ResolvedGrasp, ConfigError> {
    let bad = |k: &str, reason: String| ConfigError::Invalid {
        path: if k.is_empty() {
            key.into()
        } else {
            format!("{key}.{k}")
        },
        reason,
    };
    if g.face.is_some() || g.along.is_some() {
        let k = if g.face.is_some() { "face" } else { "along" };
        return Err(bad(
            k,
            "a round table top has no faces: it is held at its rim (`rim` = angle in rad, or \
             `at` = a point of the rim)"
                .into(),
        ));
    }
    if g.support.is_some() {
        return Err(bad(
            "support",
            "only a board is supported from below, not a table".into(),
        ));
    }
    let angle = match (g.rim, g.at) {
        (Some(a), None) => {
            if !a.is_finite() {
                return Err(bad("rim", format!("must be a finite angle (rad), got {a}")));
            }
            a
        }
        (None, Some([u, v])) => {
            let d = u.hypot(v) - r;
            if !d.is_finite() || d.abs() > BOUNDARY_TOLERANCE {
                return Err(bad(
                    "at",
                    format!(
                        "[{u}, {v}] is not on the table's rim: {:.0} mm from it (its rim is the \
                         circle of radius {r:.3} m about its centre)",
                        d.abs() * 1e3
                    ),
                ));
            }
            v.atan2(u)
        }
        _ => {
            return Err(bad("", "give exactly one of `rim` and `at`".into()));
        }
    };
    let (s, c) = angle.sin_cos();
    Ok(ResolvedGrasp {
        at: [r * c, r * s],
        push: wrap_angle(angle + core::f64::consts::PI),
        face: None,
        rim: Some(wrap_angle(angle)),
        support: false,
    })
}

/// Whether the grasps can hold the object at all.
fn check_holdable(s: &Shape, grasps: &[&ResolvedGrasp]) -> Result<(), ConfigError> {
    if s.radius.is_some() {
        return check_rim_holdable(grasps);
    }
    let faces: Vec<Face> = grasps.iter().filter_map(|g| g.face).collect();
    let has = |f: Face| faces.contains(&f);
    let squeezed =
        (has(Face::PlusX) && has(Face::MinusX)) || (has(Face::PlusY) && has(Face::MinusY));
    let ok = match s.kind {
        "board" => has(Face::PlusX) && has(Face::MinusX),
        _ => squeezed,
    };
    if ok {
        return Ok(());
    }
    Err(ConfigError::Invalid {
        path: "robots".into(),
        reason: format!(
            "nobody can hold the {}: held on [{}], but {}",
            s.kind,
            faces
                .iter()
                .map(|f| format!("{f:?}"))
                .collect::<Vec<_>>()
                .join(", "),
            if s.kind == "board" {
                "a board needs both ends (PlusX and MinusX) held"
            } else {
                "friction holds a box only squeezed between two opposite faces"
            }
        ),
    })
}

/// Palms pressing towards a disc's centre squeeze it in balance only if they do not all sit
/// on one half of the rim: no gap between neighbouring grasps wider than half a turn (two
/// opposite palms, a gap of exactly half a turn each, squeeze it as a box's two faces do).
fn check_rim_holdable(grasps: &[&ResolvedGrasp]) -> Result<(), ConfigError> {
    use core::f64::consts::{PI, TAU};
    let mut angles: Vec<f64> = grasps
        .iter()
        .filter_map(|g| g.rim)
        .map(|a| a.rem_euclid(TAU))
        .collect();
    angles.sort_by(f64::total_cmp);
    let widest = match angles.len() {
        0 | 1 => TAU,
        n => (0..n)
            .map(|k| {
                let next = if k + 1 < n {
                    angles[k + 1]
                } else {
                    angles[0] + TAU
                };
                next - angles[k]
            })
            .fold(0.0, f64::max),
    };
    if widest <= PI + 1e-9 {
        return Ok(());
    }
    Err(ConfigError::Invalid {
        path: "robots".into(),
        reason: format!(
            "nobody can hold the table: its {} rim grasp(s) at [{}] deg leave a gap of {:.0} deg; \
             palms that press towards the centre balance only if no gap between neighbours is \
             wider than 180 deg",
            angles.len(),
            angles
                .iter()
                .map(|a| format!("{:.0}", a.to_degrees()))
                .collect::<Vec<_>>()
                .join(", "),
            widest.to_degrees()
        ),
    })
}

fn list<'a>(keys: impl Iterator<Item = &'a String>) -> String {
    let v: Vec<&str> = keys.map(String::as_str).collect();
    if v.is_empty() {
        "none".into()
    } else {
        v.join(", ")
    }
}
