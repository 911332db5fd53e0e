//! The world's description: serde-deserialisable (scenario TOML files embed it), every field
//! documented with its unit and its source (the paper, or our assumption), and checked by
//! [`WorldConfig::validate`] with an error that names the field and what is wrong with it.
//!
//! All values are SI: metres, seconds, radians, newtons, kilograms. Frames are explained in
//! the crate docs. Defaults marked "assumption" are our choices where the paper gives nothing;
//! the report of issue 3 lists them with the reasons.

use palanquin_arm_fw::geometry::{ArmGeometry, LIMBS, Pose};
use serde::{Deserialize, Serialize};

use crate::error::ConfigError;

/// The most robots a world holds: the team's member ids are 1..=254 (the port layout and the
/// sender ids: an arm-fw's 256 + n stays below the plant's 512).
pub const MAX_ROBOTS: usize = 254;

/// Standard gravity (m/s^2).
pub const STANDARD_GRAVITY: f64 = 9.81;

/// Default coupling bound used by [`make_positive_definite`]: an off-diagonal stiffness term is
/// limited to this fraction of `sqrt(k_ii k_jj)` (assumption, see PAPER.md: the printed passive
/// matrices are indefinite; 0.8 keeps their sign and the bulk of their coupling while leaving a
/// determinant margin of 1 - 0.8^2 = 36 % of the diagonal product).
pub const PASSIVE_COUPLING_CORRELATION: f64 = 0.8;

/// Everything the plant simulates.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldConfig {
    /// Seed of every random choice (sensor noise, wheel slip). Same seed => bit-identical run.
    pub seed: u64,
    /// Fixed physics rate (Hz). Default 1000 (DESIGN.md). Larger `dt` passed to `step` is
    /// sub-stepped internally so the stiffest mode stays inside the stability limit.
    #[serde(default = "default_physics_rate")]
    pub physics_rate_hz: f64,
    /// Gravity (m/s^2), acting out of plane on the object's weight share at each contact.
    #[serde(default = "default_gravity")]
    pub gravity: f64,
    /// The robots, 1..=[`MAX_ROBOTS`] of them. Index = robot id in inputs and outputs.
    pub robots: Vec<RobotConfig>,
    /// The carried object (or a fixed wall for arm tests); none for a team that marches in
    /// formation without one (every robot's grasp is then `none`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub object: Option<ObjectConfig>,
    /// Penalty contact and grasp-failure parameters (assumptions; see [`ContactConfig`]).
    #[serde(default)]
    pub contact: ContactConfig,
    /// Static obstacles.
    #[serde(default)]
    pub obstacles: Vec<ObstacleConfig>,
    /// What the object rests on before it is lifted (see [`SupportConfig`]). Empty: the
    /// object starts held, its weight taken up by the grasps over `contact.lift_duration`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub supports: Vec<SupportConfig>,
}

/// What a support is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SupportKind {
    /// Stands at fixed points of the world (`points`), their tops at `height`.
    Stands,
    /// The floor (or a table under the object) everywhere, at `height`.
    Ground,
}

/// A support the object rests on (ours: the paper's robots started with the object held).
///
/// Planar model: the object's underside is at an elevation `z` (m, the supports' frame);
/// a support carries it while it is under the object (the ground always; stands while at
/// least one of their points lies under its footprint: tipping off a stand is not modelled)
/// and the object is down on it (`z` at the support's `height`). Vertical balance while it
/// rests: `W = R + sum Fz_i`, the support's reaction `R >= 0` taking what the grasps' vertical
/// loads `Fz_i` do not; when they carry more than `W` it lifts off (`R = 0`) and `z` follows
/// `m z'' = sum Fz_i - W`. While it rests, Coulomb friction of the support (`|F| <= mu R`,
/// with the yaw moment over the object's radius of gyration in the same cone) resists its
/// planar motion as an elastic-slip element at its centre (stiffness and damping of the
/// contacts' tangential element, `contact.tangential_stiffness`/`_damping`, so it is stable at
/// the same substep); lifted, no support friction.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SupportConfig {
    /// Stands or ground.
    pub kind: SupportKind,
    /// Stands only: their points in the world frame (m), each under the object's footprint
    /// at the start.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub points: Vec<[f64; 2]>,
    /// Height of the support's top above the floor (m); the object's underside rests there.
    #[serde(default)]
    pub height: f64,
    /// Coulomb friction coefficient object-support (dimensionless).
    pub friction: f64,
}

fn default_physics_rate() -> f64 {
    1000.0
}
fn default_gravity() -> f64 {
    STANDARD_GRAVITY
}

/// One mobile manipulator.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// Human-readable name used in failure messages (e.g. "B").
    pub name: String,
    /// Initial platform pose `(x, y, theta)` in the world (m, m, rad).
    pub initial_pose: [f64; 3],
    /// Drive, limits and encoders.
    pub platform: PlatformConfig,
    /// What the robot carries the object with.
    pub effector: EffectorConfig,
    /// How the effector holds the object.
    pub grasp: Grasp,
    /// An optional range sensor.
    #[serde(default)]
    pub range_sensor: Option<RangeSensorConfig>,
    /// The pose where this robot holds its grasp (its stiff effector's rest pose and its
    /// grasp were resolved there) (m, m, rad); None: its initial pose.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub station: Option<[f64; 3]>,
}

/// Drive geometry: which kinematics the platform has.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum DriveConfig {
    /// Differential drive (TRC Labmate): two driven wheels on a common axle through the platform
    /// reference point; commands `(v, omega)`.
    DiffDrive {
        /// Nominal wheel radius (m). Assumption: 0.0762 (a 6 inch wheel).
        wheel_radius: f64,
        /// Nominal distance between the wheels' contact points (m). Assumption: 0.5.
        wheelbase: f64,
    },
    /// Omnidirectional base (Nomad XR4000), commands `(vx, vy, omega)` in the body frame. The
    /// real XR4000 steers four powered casters; for odometry we model the kinematically
    /// equivalent three omni-wheels at 0, 120 and 240 degrees on a circle (assumption).
    Omni {
        /// Nominal wheel radius (m). Assumption: 0.05.
        wheel_radius: f64,
        /// Nominal distance from the platform centre to each wheel (m). Assumption: 0.25.
        base_radius: f64,
    },
}

impl DriveConfig {
    /// Number of encoded wheels.
    pub fn wheels(&self) -> usize {
        match self {
            DriveConfig::DiffDrive { .. } => 2,
            DriveConfig::Omni { .. } => 3,
        }
    }
    /// True for the holonomic base.
    pub fn is_omni(&self) -> bool {
        matches!(self, DriveConfig::Omni { .. })
    }
}

/// A platform: kinematics, velocity and acceleration limits, command lag, watchdog, encoders.
/// Limits are assumptions (the paper gives none); defaults are modest indoor values.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlatformConfig {
    /// Kinematics and nominal wheel geometry.
    pub drive: DriveConfig,
    /// Maximum translational speed (m/s); for the omni base it bounds each of vx and vy.
    pub max_speed: f64,
    /// Maximum yaw rate (rad/s).
    pub max_yaw_rate: f64,
    /// Maximum translational acceleration and braking deceleration (m/s^2).
    pub max_accel: f64,
    /// Maximum yaw acceleration and deceleration (rad/s^2).
    pub max_yaw_accel: f64,
    /// Time constant of the first-order lag of the velocity loop on commands (s).
    pub lag_time_constant: f64,
    /// A command older than this (s) is stale: the motor watchdog brakes to a stop.
    pub watchdog_timeout: f64,
    /// Duration of the watchdog's stop (s): the motor controller scales the last command by
    /// the team's time-scaling s(t) = 1 - t / T, keeping its curvature, as the team's own stop
    /// does (a platform whose computer died stops like the others). Default 2 s, the team's
    /// default stop duration (ours); `palanquin` sets it to the team's.
    #[serde(default = "default_watchdog_stop")]
    pub watchdog_stop_s: f64,
    /// Radius of the circle that bounds the platform's footprint, for collisions (m).
    pub footprint_radius: f64,
    /// Wheel encoders and their errors.
    #[serde(default)]
    pub encoders: EncoderConfig,
}

fn default_watchdog_stop() -> f64 {
    2.0
}

impl PlatformConfig {
    /// TRC Labmate (robots B and C). Assumed limits: 0.6 m/s, 1 rad/s, 0.5 m/s^2,
    /// 1.5 rad/s^2, 0.1 s lag, 0.25 s watchdog; footprint radius 0.45 m.
    pub fn labmate() -> Self {
        PlatformConfig {
            drive: DriveConfig::DiffDrive {
                wheel_radius: 0.0762,
                wheelbase: 0.5,
            },
            max_speed: 0.6,
            max_yaw_rate: 1.0,
            max_accel: 0.5,
            max_yaw_accel: 1.5,
            lag_time_constant: 0.1,
            watchdog_timeout: 0.25,
            watchdog_stop_s: default_watchdog_stop(),
            footprint_radius: 0.45,
            encoders: EncoderConfig::default(),
        }
    }
    /// Nomad XR4000 (robot A). Assumed limits as the Labmate's; footprint radius 0.31 m
    /// (the XR4000 is a cylinder of about 0.62 m diameter).
    pub fn xr4000() -> Self {
        PlatformConfig {
            drive: DriveConfig::Omni {
                wheel_radius: 0.05,
                base_radius: 0.25,
            },
            footprint_radius: 0.31,
            ..Self::labmate()
        }
    }
}

/// Wheel encoders and the drive's error model. All errors default to zero.
///
/// The velocity loop and the odometry both assume the nominal geometry; the platform moves by
/// the true one (see the `platform` and `odometry` modules): errors make the ground truth
/// drift from the commanded motion, which the odometry keeps reporting.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EncoderConfig {
    /// Encoder ticks per wheel revolution; 0 disables quantisation (ideal encoders).
    #[serde(default)]
    pub ticks_per_rev: u32,
    /// Per-wheel relative radius error: the true radius is `nominal * (1 + e)` while the
    /// velocity loop and the odometry assume the nominal one. Empty = no error; else one entry per wheel
    /// (diff drive: left, right; omni: wheels at 0, 120, 240 degrees).
    #[serde(default)]
    pub radius_error: Vec<f64>,
    /// Relative error of the wheelbase (diff drive) or base radius (omni): true = nominal (1 + e).
    #[serde(default)]
    pub base_error: f64,
    /// Standard deviation of the random slip: each wheel's ground speed per physics substep
    /// is its rotation times its true radius times `1 + slip_std * n`, `n` standard normal
    /// (dimensionless). The encoders do not see it.
    #[serde(default)]
    pub slip_std: f64,
}

/// The robot's effector.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum EffectorConfig {
    /// Robot B's actively controlled compliant 3-DOF arm.
    ActiveArm(ActiveArmConfig),
    /// Robot C's passive stiff arm with one revolute joint about the vertical axis.
    PassiveRevolute(StiffEffectorConfig),
    /// Robot A's stiff fork-lift with one vertical prismatic joint.
    ForkLift {
        /// In-plane compliance and palm.
        arm: StiffEffectorConfig,
        /// The vertical lift joint.
        lift: LiftConfig,
    },
    /// No effector: the platform alone (formation marching, an escort).
    None,
}

impl EffectorConfig {
    /// The effector's vertical axis, if it has one (a fork-lift's lift, or an arm's `lift`).
    pub fn vertical_axis(&self) -> Option<&LiftConfig> {
        match self {
            EffectorConfig::ActiveArm(a) => a.lift.as_ref(),
            EffectorConfig::PassiveRevolute(s) => s.lift.as_ref(),
            EffectorConfig::ForkLift { lift, .. } => Some(lift),
            EffectorConfig::None => None,
        }
    }
}

/// The arm's geometry when a file gives none: the testbed arm ([`ArmGeometry::testbed`]).
fn testbed_geometry() -> ArmGeometry {
    ArmGeometry::testbed()
}

/// Mechanics of the active arm (robot B). Defaults are assumptions (paper: none given).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActiveArmConfig {
    /// Limb geometry, springs, stroke (the firmware's own type; default: the testbed arm).
    #[serde(default = "testbed_geometry")]
    pub geometry: ArmGeometry,
    /// Closed-loop position bandwidth of each ball-screw actuator (Hz), first order.
    /// Assumption: 10 Hz (a DC-motor ball-screw position loop), rate-limited by `max_speed`;
    /// with the arm-fw controller it gives closed-loop force bandwidths near the paper's
    /// (stiffness mode on the box about 6 Hz, force mode on a wall about 20 Hz), where 30 Hz gives
    /// about 90 Hz with a +6 dB resonance (`examples/arm_bandwidth.rs`).
    pub actuator_bandwidth_hz: f64,
    /// Mass of the palm (kg). Assumption: 0.5 (light aluminium plate).
    pub palm_mass: f64,
    /// Yaw inertia of the palm about its centre (kg m^2). Assumption: 0.008 (a 0.3 m plate
    /// with its pads and limb brackets).
    pub palm_inertia: f64,
    /// Viscous damping along each limb (N s/m), the springs' and the screws' losses.
    /// Assumption: 40 (damping ratio about 0.7 of the palm on its limbs).
    pub limb_damping: f64,
    /// Length of the palm's contact line (m). Assumption: 0.25.
    pub contact_length: f64,
    /// Standard deviation of the actuator position sensors (m). Assumption: 2e-5 (encoder).
    pub actuator_noise_std: f64,
    /// Standard deviation of the spring deflection sensors (m). Assumption: 2e-5 (LVDT).
    pub deflection_noise_std: f64,
    /// The drives' fallback when the arm-fw falls silent (no ArmCmd for this long, s): each
    /// actuator's drive, a series-elastic actuator's local force loop on its own position and
    /// spring-deflection sensors, holds the limb force it had (plus `fallback_stiffness` times
    /// the limb's change of length), so the arm keeps the squeeze and stays compliant through
    /// the team's stop rather than freezing stiff on its springs: per limb what the arm-fw's
    /// own hold of the squeeze does when robotd falls silent. Assumption: 0.02 (ten arm-fw
    /// periods at 500 Hz).
    #[serde(default = "default_command_timeout")]
    pub command_timeout: f64,
    /// Stiffness of each limb under the fallback (N/m). Assumption: 0, a pure force hold: any
    /// stiffness turns the platform's open-loop drift under a dead computer (centimetres over
    /// a ride-through) into a change of squeeze, and exp. 6 squeezes with only 4.45 N.
    #[serde(default = "default_fallback_stiffness")]
    pub fallback_stiffness: f64,
    /// An optional vertical axis carrying the arm (ours): its height sets the vertical load
    /// the palm's contact carries (see [`SupportConfig`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lift: Option<LiftConfig>,
}

fn default_command_timeout() -> f64 {
    0.02
}

fn default_fallback_stiffness() -> f64 {
    0.0
}

impl Default for ActiveArmConfig {
    fn default() -> Self {
        ActiveArmConfig {
            geometry: ArmGeometry::testbed(),
            actuator_bandwidth_hz: 10.0,
            palm_mass: 0.5,
            palm_inertia: 0.008,
            limb_damping: 40.0,
            contact_length: 0.25,
            actuator_noise_std: 2e-5,
            deflection_noise_std: 2e-5,
            command_timeout: default_command_timeout(),
            fallback_stiffness: default_fallback_stiffness(),
            lift: None,
        }
    }
}

/// Default yaw inertia of robot C's arm link about its joint (kg m^2). Assumption: a stiff
/// 5 kg arm with its palm bracket reaching about 0.4 m, about its end `m L^2 / 3 = 0.27`,
/// rounded to 0.25 (the palm's own inertia is modelled separately). Lighter links stiffen
/// the link's mode: with exp. 6's palm spring (about 1.3e4 N m/rad on the link) 0.25 keeps
/// that world at one substep at 1 kHz; 0.1 would need two.
pub const DEFAULT_LINK_INERTIA: f64 = 0.25;
/// Default viscous friction of robot C's passive joint (N m s/rad). Assumption: 0.5, a plain
/// bearing with a seal; it resists a 1 rad/s platform yaw with 0.5 N m.
pub const DEFAULT_JOINT_FRICTION: f64 = 0.5;

/// A stiff effector: a palm held at a rest pose by a 3x3 Cartesian spring.
///
/// Fork-lift (robot A): the rest pose is fixed on the platform (`mount`).
///
/// Passive revolute arm (robot C, "a passive stiff arm with one revolute joint"): a vertical
/// joint at `joint` on the platform carries a rigid link whose end is the palm's rest pose.
/// At joint angle `phi = 0` that rest pose is `mount`; in general its position is
/// `J + R(phi) (mount - J)` and its angle `mount.theta + phi` (arm frame). The joint is free
/// but for viscous friction and an optional spring to `phi = 0`; the link turns under the
/// moment of the palm spring about `J` over `link_inertia` (the link's own mass acts only
/// through that inertia: its centre is assumed on the joint axis's side of negligible
/// offset, and the platform's acceleration does not load the joint). The joint sensor
/// reports `phi`. So the platform can yaw and translate under the arm while the palm stays
/// on the object: only the link length constrains it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StiffEffectorConfig {
    /// Rest pose of the palm in the platform's arm frame (x right, y forward, theta; the palm
    /// pushes along its own +y, so theta = pi faces backwards) (m, m, rad).
    pub mount: Pose,
    /// In-plane stiffness in the palm frame (x along the contact line, y normal, theta)
    /// (N/m, N, N m). Must be symmetric positive definite; derive it from the paper's printed
    /// (indefinite) matrices with [`make_positive_definite`].
    pub stiffness: [[f64; 3]; 3],
    /// Viscous damping of the palm's in-plane deflection `(x, y, theta)` (N s/m, N s/m, N m s).
    pub damping: [f64; 3],
    /// Effective moving mass of the palm (kg). Assumption: 2.
    pub palm_mass: f64,
    /// Effective yaw inertia of the palm (kg m^2). Assumption: 0.05.
    pub palm_inertia: f64,
    /// Length of the palm's contact line (m). Assumption: 0.25 (fork face: 0.3).
    pub contact_length: f64,
    /// Standard deviation of the joint sensor (rad for the revolute joint, m for the lift).
    pub joint_noise_std: f64,
    /// Passive revolute arm only: the joint's position `[x, y]` in the arm frame (m). Absent:
    /// the platform reference point `[0, 0]` (assumption).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joint: Option<[f64; 2]>,
    /// Passive revolute arm only: yaw inertia of the link about the joint (kg m^2). Absent:
    /// [`DEFAULT_LINK_INERTIA`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub link_inertia: Option<f64>,
    /// Passive revolute arm only: viscous friction of the joint (N m s/rad). Absent:
    /// [`DEFAULT_JOINT_FRICTION`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joint_friction: Option<f64>,
    /// Passive revolute arm only: stiffness of an optional spring that pulls the joint back
    /// to `phi = 0` (N m/rad). Absent: 0 (a free joint).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joint_stiffness: Option<f64>,
    /// Passive revolute arm only: an optional vertical axis carrying the arm (ours). The
    /// fork-lift's axis is its own `lift`, beside this config.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lift: Option<LiftConfig>,
}

impl StiffEffectorConfig {
    /// A stiff effector at `mount` with the paper's Exp. 1 passive stiffness made positive
    /// definite, damping ratio about 0.3 for the given palm, and our default palm.
    pub fn with_paper_stiffness(mount: Pose, printed: [[f64; 3]; 3], contact_length: f64) -> Self {
        let stiffness = make_positive_definite(printed, PASSIVE_COUPLING_CORRELATION);
        let (m, i) = (2.0, 0.05);
        let zeta = 0.3;
        let damping = [
            2.0 * zeta * (stiffness[0][0] * m).sqrt(),
            2.0 * zeta * (stiffness[1][1] * m).sqrt(),
            2.0 * zeta * (stiffness[2][2] * i).sqrt(),
        ];
        StiffEffectorConfig {
            mount,
            stiffness,
            damping,
            palm_mass: m,
            palm_inertia: i,
            contact_length,
            joint_noise_std: 1e-4,
            joint: None,
            link_inertia: None,
            joint_friction: None,
            joint_stiffness: None,
            lift: None,
        }
    }

    /// Does this config set any of the revolute joint's fields?
    pub fn has_joint_fields(&self) -> bool {
        self.joint.is_some()
            || self.link_inertia.is_some()
            || self.joint_friction.is_some()
            || self.joint_stiffness.is_some()
    }
}

/// An effector's vertical prismatic axis (position controlled, first order): the fork-lift's
/// lift, or an optional axis under an active or passive revolute arm.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LiftConfig {
    /// Joint range `[min, max]` (m above the floor). Assumption: [0.2, 1.0].
    pub range: [f64; 2],
    /// Initial joint position (m). Without `supports`, also the height at which a fork
    /// supports a board level with its held ends (the board's relative support displacement
    /// is `height - rest_height`); with them a fork's top is at its height in the supports'
    /// frame (m above the floor), its displacement `height - z` against the board's
    /// underside `z`, and at rest it may not be above the board on its supports.
    pub rest_height: f64,
    /// Position bandwidth (Hz). Assumption: 5.
    pub bandwidth_hz: f64,
    /// Speed limit (m/s). Assumption: 0.1.
    pub max_speed: f64,
    /// Acceleration limit (m/s^2), with a braking curve `|v| <= sqrt(2 a |error|)` so the
    /// axis stops at its setpoint. None: the first-order loop alone, whose speed steps to
    /// `max_speed` at once (a velocity step a grasp carrying the object feels as a force
    /// overshoot of about `m v omega`; give one for lifting).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_accel: Option<f64>,
    /// Standard deviation of the axis height sensor (m). Default 0 (ideal).
    #[serde(default)]
    pub height_noise_std: f64,
    /// Standard deviation of the vertical load the effector measures (N). Default 0 (ideal).
    #[serde(default)]
    pub load_noise_std: f64,
}

impl Default for LiftConfig {
    fn default() -> Self {
        LiftConfig {
            range: [0.2, 1.0],
            rest_height: 0.7,
            bandwidth_hz: 5.0,
            max_speed: 0.1,
            max_accel: None,
            height_noise_std: 0.0,
            load_noise_std: 0.0,
        }
    }
}

/// Which face of the object a palm presses on (object frame: x along the object's length).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Face {
    /// The face at +x (outward normal +x).
    PlusX,
    /// The face at -x.
    MinusX,
    /// The face at +y.
    PlusY,
    /// The face at -y.
    MinusY,
}

/// How a robot's effector holds the object.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Grasp {
    /// A palm-like line contact on a face, holding its weight share by friction. For a board
    /// only its ends (`plus_x`, `minus_x`) qualify; a wall has one face and ignores the choice.
    Face(Face),
    /// Supports a board from below at the point above the palm centre (robot A in Exp. 6);
    /// frictionless in plane (the paper's K3 = 0: no in-plane force). In a world with
    /// `supports` the fork's palm pushes the board up by a stiff unilateral spring-damper
    /// from its axis height against the board's underside (`contact.tangential_stiffness`,
    /// `contact.vertical_damping`; it never pulls), in series with the board's bending at
    /// the fork, so it carries the beam's middle reaction once the axes lift the board off
    /// its supports (scenarios/worlds/README.md; the world module).
    Support,
    /// A palm pressed on a round table top's rim, its contact point at this angle of the
    /// table's frame (rad); a flat palm on a circle touches it at one point, wherever the
    /// palm's normal passes through the centre.
    Rim(f64),
    /// Holds nothing (a robot without effector).
    None,
}

/// The carried object.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum ObjectConfig {
    /// The rigid box.
    Box(BoxConfig),
    /// The flexible board.
    Board(BoardConfig),
    /// A fixed wall (infinite mass, no weight): for arm tests against an immovable face.
    Wall(WallConfig),
    /// A round table top: a rigid disc held at its rim.
    Table(TableConfig),
}

/// The rigid box: paper 0.5 m x 0.57 m x 0.7 m, 25 N.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxConfig {
    /// Footprint `(length x, width y)` and height (m). Paper's sizes; which is which is our
    /// assumption: 0.57 m between the grasped faces, 0.5 m wide, 0.7 m tall.
    pub size: [f64; 3],
    /// Weight (N). Paper: 25.
    pub weight: f64,
    /// Friction coefficient palm-box. Assumption: 0.5 (rubber pad on cardboard; the paper's
    /// 44 N squeeze needs >= 0.29).
    pub friction: f64,
    /// Normal force above which a contact crushes the box (N). Assumption: 150.
    pub crush_limit: f64,
    /// Initial pose of the box's centre `(x, y, theta)` (m, m, rad).
    pub initial_pose: [f64; 3],
}

impl BoxConfig {
    /// The paper's box at `initial_pose`.
    pub fn paper(initial_pose: [f64; 3]) -> Self {
        BoxConfig {
            size: [0.57, 0.5, 0.7],
            weight: 25.0,
            friction: 0.5,
            crush_limit: 150.0,
            initial_pose,
        }
    }
}

/// The flexible board, a beam along its length (x) on three supports. Paper: 0.5 m x 1.5 m x
/// 0.005 m, 2 N. Material (assumption): 5 mm foam-core board (polystyrene core, paper faces),
/// whose weight (272 g/m^2) matches the paper's 2 N; as an equivalent homogeneous plate:
/// E = 0.66 GPa (faces 0.2 mm, E_face 3 GPa) and an outer-fibre strength of 0.7 MPa (face
/// wrinkling at about 3 MPa).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoardConfig {
    /// Length along x between the end contacts (m). Paper: 1.5.
    pub length: f64,
    /// Width (m). Paper: 0.5.
    pub width: f64,
    /// Thickness (m). Paper: 0.005.
    pub thickness: f64,
    /// Weight (N). Paper: 2.
    pub weight: f64,
    /// Equivalent Young's modulus (Pa). Assumption: 0.66e9.
    pub youngs_modulus: f64,
    /// Equivalent outer-fibre bending strength (Pa). Assumption: 0.7e6.
    pub flexural_strength: f64,
    /// Friction coefficient palm-board edge. Assumption: 0.5.
    pub friction: f64,
    /// Normal force above which an end contact crushes the board's edge (N). Assumption: 100.
    pub crush_limit: f64,
    /// Initial pose of the board's centre (m, m, rad).
    pub initial_pose: [f64; 3],
}

impl BoardConfig {
    /// The paper's board at `initial_pose`, with our material.
    pub fn paper(initial_pose: [f64; 3]) -> Self {
        BoardConfig {
            length: 1.5,
            width: 0.5,
            thickness: 0.005,
            weight: 2.0,
            youngs_modulus: 0.66e9,
            flexural_strength: 0.7e6,
            friction: 0.5,
            crush_limit: 100.0,
            initial_pose,
        }
    }
}

/// A round table top: a rigid uniform disc, held at its rim by palms pressing towards its
/// centre, its weight shared equally by them (as a box's by its face grasps). No number is the
/// paper's (it carried no table).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableConfig {
    /// Radius of the top (m).
    pub radius: f64,
    /// Thickness of the top (m): how much rim a palm finds (the physics is planar).
    pub thickness: f64,
    /// Weight (N).
    pub weight: f64,
    /// Friction coefficient palm-rim.
    pub friction: f64,
    /// Normal force above which a contact crushes the rim (N).
    pub crush_limit: f64,
    /// Initial pose of the centre `(x, y, theta)` (m, m, rad); `theta` turns the frame in which
    /// rim grasps give their angles.
    pub initial_pose: [f64; 3],
}

/// A fixed wall: a face of length `length` centred at `pose[0..2]` with outward normal at
/// angle `pose[2]` (world).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallConfig {
    /// Face centre and outward-normal angle (m, m, rad).
    pub pose: [f64; 3],
    /// Face length (m).
    pub length: f64,
    /// Friction coefficient palm-wall.
    pub friction: f64,
}

/// Penalty contacts and grasp-failure thresholds (all assumptions).
///
/// Each line contact is two unilateral spring-dampers at the ends of the palm's contact line
/// (so the moment automatically obeys |M| <= N w / 2: beyond it one end lifts and the palm
/// rolls on the other) and one elastic-slip friction element at its centre whose force
/// (in-plane tangential, vertical weight share) is kept inside the cone sqrt(Ft^2 + Fz^2) <= mu N.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactConfig {
    /// Normal stiffness at each end of a contact line (N/m): a rubber palm pad. Default 2e4.
    pub normal_stiffness: f64,
    /// Normal damping at each end (N s/m). Default 25 (the light board between two pads is
    /// then damped at about 0.4 of critical; more would need substeps at 1 kHz).
    pub normal_damping: f64,
    /// Stiffness of the in-plane tangential stick spring (N/m). Default 2e4.
    pub tangential_stiffness: f64,
    /// Damping of the in-plane tangential stick spring (N s/m). Default 20 (more would make
    /// the light board's yaw mode need substeps at 1 kHz).
    pub tangential_damping: f64,
    /// Accumulated slip (in plane plus vertical) after which the object is dropped (m).
    /// Default 0.02.
    pub slip_limit: f64,
    /// Palm-to-face angle beyond which a line contact cannot hold the object (rad). Default
    /// 0.15 (8.6 degrees).
    pub max_tilt: f64,
    /// A grasp contact without normal force for longer than this drops the object (s).
    /// Default 0.05.
    pub lost_time: f64,
    /// The object's weight is taken up over this time from the start (the robots lift it off
    /// the floor after closing the grasp) (s). Default 1.0. Not used in a world with
    /// `supports`: there the support carries what the grasps do not.
    pub lift_duration: f64,
    /// Damping of a grasp's vertical stick element in a world with supports (its stiffness is
    /// `tangential_stiffness`) (N s/m). Default 100 (ours): the box on two palms (2.55 kg on
    /// 2 x 2e4 N/m) is damped at 0.3 of critical, so a lift at a fork's full 0.1 m/s does not
    /// overshoot the grasps' friction cones at lift-off (the in-plane element's 20 would
    /// leave 0.06).
    #[serde(default = "default_vertical_damping")]
    pub vertical_damping: f64,
}

fn default_vertical_damping() -> f64 {
    100.0
}

impl Default for ContactConfig {
    fn default() -> Self {
        ContactConfig {
            normal_stiffness: 2e4,
            normal_damping: 25.0,
            tangential_stiffness: 2e4,
            tangential_damping: 20.0,
            slip_limit: 0.02,
            max_tilt: 0.15,
            lost_time: 0.05,
            lift_duration: 1.0,
            vertical_damping: default_vertical_damping(),
        }
    }
}

/// A static obstacle.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum ObstacleConfig {
    /// A circle (m).
    Circle {
        /// Centre (m).
        centre: [f64; 2],
        /// Radius (m).
        radius: f64,
    },
    /// A rectangle, rotated by `angle` (0 = axis aligned).
    Rect {
        /// Centre (m).
        centre: [f64; 2],
        /// Full size along its own x and y (m).
        size: [f64; 2],
        /// Rotation (rad).
        #[serde(default)]
        angle: f64,
    },
}

/// A planar range sensor (a sonar ring or a laser scanner), seeing static obstacles only.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RangeSensorConfig {
    /// Number of beams, spread evenly over the field of view (first beam at -fov/2).
    pub beams: u32,
    /// Field of view (rad).
    pub fov: f64,
    /// Maximum range (m); beams with no return report +infinity (REP 117).
    pub max_range: f64,
    /// Standard deviation of the range noise (m).
    pub noise_std: f64,
    /// Scan rate (Hz); scans are produced on the physics steps that cross a scan period.
    pub rate_hz: f64,
    /// Sensor pose on the platform `(forward, left, yaw)` (m, m, rad).
    #[serde(default)]
    pub mount: [f64; 3],
}

impl Default for RangeSensorConfig {
    /// A 16-beam sonar-like ring segment: 180 degrees, 5 m, 1 cm noise, 10 Hz (assumption).
    fn default() -> Self {
        RangeSensorConfig {
            beams: 16,
            fov: core::f64::consts::PI,
            max_range: 5.0,
            noise_std: 0.01,
            rate_hz: 10.0,
            mount: [0.0; 3],
        }
    }
}

/// Limit every off-diagonal term of a symmetric stiffness to `max_correlation * sqrt(k_ii k_jj)`
/// keeping its sign, then, if the result is still not positive definite (possible with several
/// couplings), shrink all couplings together until it is. Diagonal terms are kept exactly.
/// This is our positive-definite model of the paper's printed passive stiffness (PAPER.md).
pub fn make_positive_definite(k: [[f64; 3]; 3], max_correlation: f64) -> [[f64; 3]; 3] {
    let rho = max_correlation.clamp(0.0, 0.99);
    let mut out = k;
    for i in 0..3 {
        for j in 0..3 {
            if i != j {
                let sym = 0.5 * (k[i][j] + k[j][i]);
                let bound = rho * (k[i][i] * k[j][j]).max(0.0).sqrt();
                out[i][j] = sym.clamp(-bound, bound);
            }
        }
    }
    let mut shrink = 1.0;
    while check_positive_definite(&scaled_off_diagonal(&out, shrink)).is_err() && shrink > 1e-3 {
        shrink *= 0.9;
    }
    scaled_off_diagonal(&out, shrink)
}

fn scaled_off_diagonal(k: &[[f64; 3]; 3], s: f64) -> [[f64; 3]; 3] {
    let mut o = *k;
    for (i, row) in o.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            if i != j {
                *v *= s;
            }
        }
    }
    o
}

/// The three leading principal minors of `k` (Sylvester's criterion).
pub fn leading_minors(k: &[[f64; 3]; 3]) -> [f64; 3] {
    let m1 = k[0][0];
    let m2 = k[0][0] * k[1][1] - k[0][1] * k[1][0];
    let m3 = k[0][0] * (k[1][1] * k[2][2] - k[1][2] * k[2][1])
        - k[0][1] * (k[1][0] * k[2][2] - k[1][2] * k[2][0])
        + k[0][2] * (k[1][0] * k[2][1] - k[1][1] * k[2][0]);
    [m1, m2, m3]
}

/// Ok if `k` is symmetric (to 1e-9 relative) and positive definite; else why not.
#[allow(clippy::needless_range_loop)] // k[i][j] against k[j][i] reads best with indices
pub fn check_positive_definite(k: &[[f64; 3]; 3]) -> Result<(), String> {
    let scale = (0..3)
        .map(|i| k[i][i].abs())
        .fold(0.0, f64::max)
        .max(1e-300);
    for i in 0..3 {
        for j in 0..3 {
            if !k[i][j].is_finite() {
                return Err(format!("entry [{i}][{j}] is not finite"));
            }
            if (k[i][j] - k[j][i]).abs() > 1e-9 * scale {
                return Err(format!(
                    "not symmetric: [{i}][{j}] = {} but [{j}][{i}] = {}",
                    k[i][j], k[j][i]
                ));
            }
        }
    }
    let m = leading_minors(k);
    // The x-theta block is where the paper's matrices fail; name it explicitly.
    let xt = k[0][0] * k[2][2] - k[0][2] * k[2][0];
    if m.iter().any(|&v| v <= 0.0) || xt <= 0.0 {
        return Err(format!(
            "not positive definite: leading minors {:.4e}, {:.4e}, {:.4e}; x-theta block determinant {:.4e}",
            m[0], m[1], m[2], xt
        ));
    }
    Ok(())
}

impl WorldConfig {
    /// Check every field; the error names the field (a path like `robots[1].platform.max_speed`)
    /// and what is wrong with it.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |path: String, reason: String| Err(ConfigError::Invalid { path, reason });
        pos("physics_rate_hz", self.physics_rate_hz)?;
        if !(10.0..=1e6).contains(&self.physics_rate_hz) {
            return bad(
                "physics_rate_hz".into(),
                format!(
                    "must be within 10..=1e6 Hz (a step is at most 0.1 s), got {}",
                    self.physics_rate_hz
                ),
            );
        }
        pos("gravity", self.gravity)?;
        if self.robots.is_empty() || self.robots.len() > MAX_ROBOTS {
            return bad(
                "robots".into(),
                format!("need 1..={MAX_ROBOTS} robots, got {}", self.robots.len()),
            );
        }
        self.contact.validate()?;
        let (kind, faces_ok): (&str, fn(Face) -> bool) = match &self.object {
            Some(ObjectConfig::Box(b)) => {
                b.validate()?;
                ("box", |_| true)
            }
            Some(ObjectConfig::Board(b)) => {
                b.validate()?;
                ("board", |f| matches!(f, Face::PlusX | Face::MinusX))
            }
            Some(ObjectConfig::Wall(w)) => {
                w.validate()?;
                ("wall", |_| true)
            }
            Some(ObjectConfig::Table(t)) => {
                t.validate()?;
                ("table", |_| false)
            }
            None => ("none", |_| false),
        };
        let mut faces_used: Vec<Face> = Vec::new();
        for (i, r) in self.robots.iter().enumerate() {
            let p = format!("robots[{i}]");
            r.validate(&p)?;
            let bare = matches!(r.effector, EffectorConfig::None);
            if bare != (r.grasp == Grasp::None) {
                return bad(
                    format!("{p}.grasp"),
                    if bare {
                        "a robot without effector holds nothing: its grasp must be none".into()
                    } else {
                        "a robot with an effector must hold the object (grasp none is for a \
                         robot without effector)"
                            .into()
                    },
                );
            }
            if self.object.is_none() && r.grasp != Grasp::None {
                return bad(
                    format!("{p}.grasp"),
                    "the world has no object to hold: a team without object marches with \
                     effector none and grasp none"
                        .into(),
                );
            }
            match r.grasp {
                Grasp::None => {}
                Grasp::Face(f) => {
                    if !faces_ok(f) {
                        return bad(
                            format!("{p}.grasp"),
                            if kind == "table" {
                                format!(
                                    "a table has no face {f:?}: it is held at its rim (grasp \
                                     rim)"
                                )
                            } else {
                                format!("a {kind} cannot be held on face {f:?}")
                            },
                        );
                    }
                    // A board's end has one holder; a box's face takes several palms side by
                    // side (world files check that they do not overlap).
                    if kind == "board" && faces_used.contains(&f) {
                        return bad(
                            format!("{p}.grasp"),
                            format!("face {f:?} is already held by another robot"),
                        );
                    }
                    faces_used.push(f);
                }
                Grasp::Rim(a) => {
                    finite(&format!("{p}.grasp.rim"), a)?;
                    if kind != "table" {
                        return bad(
                            format!("{p}.grasp"),
                            format!("only a round table top has a rim, not a {kind}"),
                        );
                    }
                }
                Grasp::Support => {
                    if kind != "board" {
                        return bad(
                            format!("{p}.grasp"),
                            format!("only a board can be supported from below, not a {kind}"),
                        );
                    }
                    if !matches!(r.effector, EffectorConfig::ForkLift { .. }) {
                        return bad(
                            format!("{p}.grasp"),
                            "only a fork-lift can support from below".into(),
                        );
                    }
                }
            }
        }
        if kind == "board" && faces_used.len() != 2 {
            return bad(
                "robots".into(),
                format!(
                    "a board needs both ends held, found {} end grasps",
                    faces_used.len()
                ),
            );
        }
        for (i, o) in self.obstacles.iter().enumerate() {
            o.validate(&format!("obstacles[{i}]"))?;
        }
        self.validate_supports()
    }

    /// Supports: kinds and numbers, an object (box, board or table) to carry, stands under
    /// its footprint, and a fork supporting a board from below at rest at or under the
    /// board's underside on them.
    fn validate_supports(&self) -> Result<(), ConfigError> {
        let bad = |path: String, reason: String| Err(ConfigError::Invalid { path, reason });
        if self.supports.is_empty() {
            return Ok(());
        }
        let footprint: Option<(&str, [f64; 3], Footprint)> = match &self.object {
            Some(ObjectConfig::Box(b)) => Some((
                "box",
                b.initial_pose,
                Footprint::Rect([0.5 * b.size[0], 0.5 * b.size[1]]),
            )),
            Some(ObjectConfig::Board(b)) => Some((
                "board",
                b.initial_pose,
                Footprint::Rect([0.5 * b.length, 0.5 * b.width]),
            )),
            Some(ObjectConfig::Table(t)) => {
                Some(("table", t.initial_pose, Footprint::Disc(t.radius)))
            }
            Some(ObjectConfig::Wall(_)) => {
                return bad(
                    "supports".into(),
                    "a wall is fixed: only a box, a board or a table rests on a support".into(),
                );
            }
            None => None,
        };
        let Some((kind, pose, fp)) = footprint else {
            return bad(
                "supports".into(),
                "a support carries the object, and this world has no [object]".into(),
            );
        };
        for (i, s) in self.supports.iter().enumerate() {
            let p = format!("supports[{i}]");
            finite(&format!("{p}.height"), s.height)?;
            nonneg(&format!("{p}.friction"), s.friction)?;
            match s.kind {
                SupportKind::Ground => {
                    if !s.points.is_empty() {
                        return bad(
                            format!("{p}.points"),
                            "the ground is everywhere: points belong to stands".into(),
                        );
                    }
                }
                SupportKind::Stands => {
                    if s.points.is_empty() {
                        return bad(
                            format!("{p}.points"),
                            "stands need at least one point (world frame, m)".into(),
                        );
                    }
                    for (j, q) in s.points.iter().enumerate() {
                        finite_all(&format!("{p}.points[{j}]"), q)?;
                    }
                    // A set of stands is where the object starts (every point under it) or a
                    // place to set it down later (none under it); a set partly under it is a
                    // mistake.
                    let under: Vec<bool> = s.points.iter().map(|q| fp.covers(pose, *q)).collect();
                    if let Some(j) = under.iter().position(|u| !u)
                        && under.iter().any(|u| *u)
                    {
                        let q = s.points[j];
                        return bad(
                            format!("{p}.points[{j}]"),
                            format!(
                                "[{}, {}] is not under the {kind}'s footprint at its initial \
                                 pose {pose:?}, but other points of these stands are: a set of \
                                 stands is all under the {kind} at the start or all elsewhere \
                                 (where it is set down)",
                                q[0], q[1]
                            ),
                        );
                    }
                }
            }
        }
        // The board's underside at the start: the top of the highest support under it.
        let level = self
            .supports
            .iter()
            .filter(|s| match s.kind {
                SupportKind::Ground => true,
                SupportKind::Stands => s.points.iter().all(|q| fp.covers(pose, *q)),
            })
            .map(|s| s.height)
            .reduce(f64::max);
        let Some(level) = level else {
            return bad(
                "supports".into(),
                format!(
                    "the {kind} rests on nothing at its initial pose {pose:?}: give the ground \
                     or stands under its start footprint"
                ),
            );
        };
        // A fork that supports the board from below comes under it at its axis's rest height:
        // touching its underside or below it, never inside it.
        for (i, r) in self.robots.iter().enumerate() {
            if let (Grasp::Support, EffectorConfig::ForkLift { lift, .. }) = (r.grasp, &r.effector)
                && lift.rest_height > level
            {
                return bad(
                    format!("robots[{i}].effector.fork_lift.lift.rest_height"),
                    format!(
                        "the fork's top at rest ({} m) is above the {kind}'s underside on its \
                         supports ({level} m): it would start inside the {kind}; rest it at or \
                         below the supports' height",
                        lift.rest_height
                    ),
                );
            }
        }
        Ok(())
    }
}

/// An object's footprint, for the supports under it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Footprint {
    /// A rectangle of these half sizes (object frame).
    Rect([f64; 2]),
    /// A disc of this radius.
    Disc(f64),
}

impl Footprint {
    /// Whether world point `q` lies under the footprint of an object at `pose`.
    pub(crate) fn covers(self, pose: [f64; 3], q: [f64; 2]) -> bool {
        let (s, c) = pose[2].sin_cos();
        let d = [q[0] - pose[0], q[1] - pose[1]];
        let l = [c * d[0] + s * d[1], -s * d[0] + c * d[1]];
        match self {
            Footprint::Rect(h) => l[0].abs() <= h[0] && l[1].abs() <= h[1],
            Footprint::Disc(r) => l[0].hypot(l[1]) <= r,
        }
    }
}

fn finite(path: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(ConfigError::Invalid {
            path: path.into(),
            reason: format!("must be finite, got {v}"),
        })
    }
}

fn pos(path: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::Invalid {
            path: path.into(),
            reason: format!("must be finite and > 0, got {v}"),
        })
    }
}

fn nonneg(path: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(ConfigError::Invalid {
            path: path.into(),
            reason: format!("must be finite and >= 0, got {v}"),
        })
    }
}

fn finite_all(path: &str, v: &[f64]) -> Result<(), ConfigError> {
    for (i, x) in v.iter().enumerate() {
        finite(&format!("{path}[{i}]"), *x)?;
    }
    Ok(())
}

impl ContactConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        pos("contact.normal_stiffness", self.normal_stiffness)?;
        nonneg("contact.normal_damping", self.normal_damping)?;
        pos("contact.tangential_stiffness", self.tangential_stiffness)?;
        nonneg("contact.tangential_damping", self.tangential_damping)?;
        pos("contact.slip_limit", self.slip_limit)?;
        pos("contact.max_tilt", self.max_tilt)?;
        pos("contact.lost_time", self.lost_time)?;
        nonneg("contact.lift_duration", self.lift_duration)?;
        nonneg("contact.vertical_damping", self.vertical_damping)
    }
}

impl BoxConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        for (i, s) in self.size.iter().enumerate() {
            pos(&format!("object.box.size[{i}]"), *s)?;
        }
        pos("object.box.weight", self.weight)?;
        pos("object.box.friction", self.friction)?;
        pos("object.box.crush_limit", self.crush_limit)?;
        finite_all("object.box.initial_pose", &self.initial_pose)
    }
}

impl TableConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        pos("object.table.radius", self.radius)?;
        pos("object.table.thickness", self.thickness)?;
        pos("object.table.weight", self.weight)?;
        pos("object.table.friction", self.friction)?;
        pos("object.table.crush_limit", self.crush_limit)?;
        finite_all("object.table.initial_pose", &self.initial_pose)
    }
}

impl BoardConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        pos("object.board.length", self.length)?;
        pos("object.board.width", self.width)?;
        pos("object.board.thickness", self.thickness)?;
        pos("object.board.weight", self.weight)?;
        pos("object.board.youngs_modulus", self.youngs_modulus)?;
        pos("object.board.flexural_strength", self.flexural_strength)?;
        pos("object.board.friction", self.friction)?;
        pos("object.board.crush_limit", self.crush_limit)?;
        finite_all("object.board.initial_pose", &self.initial_pose)
    }
}

impl WallConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        finite_all("object.wall.pose", &self.pose)?;
        pos("object.wall.length", self.length)?;
        pos("object.wall.friction", self.friction)
    }
}

impl ObstacleConfig {
    fn validate(&self, p: &str) -> Result<(), ConfigError> {
        match self {
            ObstacleConfig::Circle { centre, radius } => {
                finite_all(&format!("{p}.centre"), centre)?;
                pos(&format!("{p}.radius"), *radius)
            }
            ObstacleConfig::Rect {
                centre,
                size,
                angle,
            } => {
                finite_all(&format!("{p}.centre"), centre)?;
                pos(&format!("{p}.size[0]"), size[0])?;
                pos(&format!("{p}.size[1]"), size[1])?;
                finite(&format!("{p}.angle"), *angle)
            }
        }
    }
}

impl RobotConfig {
    fn validate(&self, p: &str) -> Result<(), ConfigError> {
        finite_all(&format!("{p}.initial_pose"), &self.initial_pose)?;
        if let Some(s) = &self.station {
            finite_all(&format!("{p}.station"), s)?;
        }
        self.platform.validate(&format!("{p}.platform"))?;
        match &self.effector {
            EffectorConfig::ActiveArm(a) => {
                let q = format!("{p}.effector.active_arm");
                a.validate(&q)?;
                if let Some(l) = &a.lift {
                    l.validate(&format!("{q}.lift"))?;
                }
            }
            EffectorConfig::PassiveRevolute(s) => {
                let q = format!("{p}.effector.passive_revolute");
                s.validate(&q)?;
                if let Some(l) = &s.lift {
                    l.validate(&format!("{q}.lift"))?;
                }
                {
                    let j = s.joint.unwrap_or([0.0; 2]);
                    finite_all(&format!("{q}.joint"), &j)?;
                    let reach = (s.mount[0] - j[0]).hypot(s.mount[1] - j[1]);
                    if reach <= 1e-3 {
                        return Err(ConfigError::Invalid {
                            path: format!("{q}.joint"),
                            reason: format!(
                                "the joint {j:?} must be at least 1 mm from the palm's rest point {:?} (the link carries the palm)",
                                [s.mount[0], s.mount[1]]
                            ),
                        });
                    }
                }
                if let Some(v) = s.link_inertia {
                    pos(&format!("{q}.link_inertia"), v)?;
                }
                if let Some(v) = s.joint_friction {
                    nonneg(&format!("{q}.joint_friction"), v)?;
                }
                if let Some(v) = s.joint_stiffness {
                    nonneg(&format!("{q}.joint_stiffness"), v)?;
                }
            }
            EffectorConfig::ForkLift { arm, lift } => {
                arm.validate(&format!("{p}.effector.fork_lift.arm"))?;
                if arm.has_joint_fields() {
                    return Err(ConfigError::Invalid {
                        path: format!("{p}.effector.fork_lift.arm"),
                        reason: "joint, link_inertia, joint_friction and joint_stiffness belong to a passive_revolute arm; the fork-lift has no revolute joint".into(),
                    });
                }
                if arm.lift.is_some() {
                    return Err(ConfigError::Invalid {
                        path: format!("{p}.effector.fork_lift.arm.lift"),
                        reason: "the fork-lift's vertical axis is its own `lift`, not its arm's"
                            .into(),
                    });
                }
                lift.validate(&format!("{p}.effector.fork_lift.lift"))?;
            }
            EffectorConfig::None => {}
        }
        if let Some(r) = &self.range_sensor {
            let q = format!("{p}.range_sensor");
            if r.beams == 0 || r.beams > 4096 {
                return Err(ConfigError::Invalid {
                    path: format!("{q}.beams"),
                    reason: format!("need 1..=4096 beams, got {}", r.beams),
                });
            }
            nonneg(&format!("{q}.fov"), r.fov)?;
            if r.fov > core::f64::consts::TAU {
                return Err(ConfigError::Invalid {
                    path: format!("{q}.fov"),
                    reason: format!("at most 2 pi, got {}", r.fov),
                });
            }
            pos(&format!("{q}.max_range"), r.max_range)?;
            nonneg(&format!("{q}.noise_std"), r.noise_std)?;
            pos(&format!("{q}.rate_hz"), r.rate_hz)?;
            finite_all(&format!("{q}.mount"), &r.mount)?;
        }
        Ok(())
    }
}

impl PlatformConfig {
    fn validate(&self, p: &str) -> Result<(), ConfigError> {
        match self.drive {
            DriveConfig::DiffDrive {
                wheel_radius,
                wheelbase,
            } => {
                pos(&format!("{p}.drive.diff_drive.wheel_radius"), wheel_radius)?;
                pos(&format!("{p}.drive.diff_drive.wheelbase"), wheelbase)?;
            }
            DriveConfig::Omni {
                wheel_radius,
                base_radius,
            } => {
                pos(&format!("{p}.drive.omni.wheel_radius"), wheel_radius)?;
                pos(&format!("{p}.drive.omni.base_radius"), base_radius)?;
            }
        }
        pos(&format!("{p}.max_speed"), self.max_speed)?;
        pos(&format!("{p}.max_yaw_rate"), self.max_yaw_rate)?;
        pos(&format!("{p}.max_accel"), self.max_accel)?;
        pos(&format!("{p}.max_yaw_accel"), self.max_yaw_accel)?;
        nonneg(&format!("{p}.lag_time_constant"), self.lag_time_constant)?;
        pos(&format!("{p}.watchdog_timeout"), self.watchdog_timeout)?;
        pos(&format!("{p}.footprint_radius"), self.footprint_radius)?;
        let e = &self.encoders;
        let n = self.drive.wheels();
        if !e.radius_error.is_empty() && e.radius_error.len() != n {
            return Err(ConfigError::Invalid {
                path: format!("{p}.encoders.radius_error"),
                reason: format!(
                    "need {n} entries (one per wheel) or none, got {}",
                    e.radius_error.len()
                ),
            });
        }
        for (i, v) in e.radius_error.iter().enumerate() {
            if !(v.is_finite() && *v > -0.5 && *v < 0.5) {
                return Err(ConfigError::Invalid {
                    path: format!("{p}.encoders.radius_error[{i}]"),
                    reason: format!("must be in (-0.5, 0.5), got {v}"),
                });
            }
        }
        if !(e.base_error.is_finite() && e.base_error > -0.5 && e.base_error < 0.5) {
            return Err(ConfigError::Invalid {
                path: format!("{p}.encoders.base_error"),
                reason: format!("must be in (-0.5, 0.5), got {}", e.base_error),
            });
        }
        nonneg(&format!("{p}.encoders.slip_std"), e.slip_std)
    }
}

impl ActiveArmConfig {
    fn validate(&self, p: &str) -> Result<(), ConfigError> {
        let g = &self.geometry;
        for i in 0..LIMBS {
            finite_all(&format!("{p}.geometry.base[{i}]"), &g.base[i])?;
            finite_all(&format!("{p}.geometry.palm[{i}]"), &g.palm[i])?;
        }
        finite_all(&format!("{p}.geometry.home"), &g.home)?;
        pos(&format!("{p}.geometry.spring_k"), g.spring_k)?;
        pos(
            &format!("{p}.geometry.spring_free_length"),
            g.spring_free_length,
        )?;
        finite_all(&format!("{p}.geometry.stroke"), &g.stroke)?;
        if g.stroke[0] < 0.0 || g.stroke[0] >= g.stroke[1] {
            return Err(ConfigError::Invalid {
                path: format!("{p}.geometry.stroke"),
                reason: format!(
                    "need 0 <= min < max (a ball-screw position), got [{}, {}]",
                    g.stroke[0], g.stroke[1]
                ),
            });
        }
        pos(&format!("{p}.geometry.max_speed"), g.max_speed)?;
        pos(
            &format!("{p}.actuator_bandwidth_hz"),
            self.actuator_bandwidth_hz,
        )?;
        pos(&format!("{p}.palm_mass"), self.palm_mass)?;
        pos(&format!("{p}.palm_inertia"), self.palm_inertia)?;
        nonneg(&format!("{p}.limb_damping"), self.limb_damping)?;
        pos(&format!("{p}.contact_length"), self.contact_length)?;
        nonneg(&format!("{p}.actuator_noise_std"), self.actuator_noise_std)?;
        nonneg(
            &format!("{p}.deflection_noise_std"),
            self.deflection_noise_std,
        )?;
        pos(&format!("{p}.command_timeout"), self.command_timeout)?;
        nonneg(&format!("{p}.fallback_stiffness"), self.fallback_stiffness)?;
        // Home must be reachable with the actuators inside their stroke.
        let geo: ArmGeometry = *g;
        for (i, l) in geo.limb_lengths(&geo.home).iter().enumerate() {
            let a = l - geo.spring_free_length;
            if a < geo.stroke[0] || a > geo.stroke[1] {
                return Err(ConfigError::Invalid {
                    path: format!("{p}.geometry"),
                    reason: format!(
                        "limb {i} needs actuator position {a:.4} m at home, outside the stroke {:?}",
                        geo.stroke
                    ),
                });
            }
        }
        Ok(())
    }
}

impl StiffEffectorConfig {
    fn validate(&self, p: &str) -> Result<(), ConfigError> {
        finite_all(&format!("{p}.mount"), &self.mount)?;
        check_positive_definite(&self.stiffness).map_err(|reason| ConfigError::Invalid {
            path: format!("{p}.stiffness"),
            reason,
        })?;
        for i in 0..3 {
            nonneg(&format!("{p}.damping[{i}]"), self.damping[i])?;
        }
        pos(&format!("{p}.palm_mass"), self.palm_mass)?;
        pos(&format!("{p}.palm_inertia"), self.palm_inertia)?;
        pos(&format!("{p}.contact_length"), self.contact_length)?;
        nonneg(&format!("{p}.joint_noise_std"), self.joint_noise_std)
    }
}

impl LiftConfig {
    fn validate(&self, p: &str) -> Result<(), ConfigError> {
        finite_all(&format!("{p}.range"), &self.range)?;
        if self.range[0] >= self.range[1] {
            return Err(ConfigError::Invalid {
                path: format!("{p}.range"),
                reason: format!("min {} must be below max {}", self.range[0], self.range[1]),
            });
        }
        if !(self.rest_height >= self.range[0] && self.rest_height <= self.range[1]) {
            return Err(ConfigError::Invalid {
                path: format!("{p}.rest_height"),
                reason: format!("{} is outside the range {:?}", self.rest_height, self.range),
            });
        }
        pos(&format!("{p}.bandwidth_hz"), self.bandwidth_hz)?;
        pos(&format!("{p}.max_speed"), self.max_speed)?;
        if let Some(a) = self.max_accel {
            pos(&format!("{p}.max_accel"), a)?;
        }
        nonneg(&format!("{p}.height_noise_std"), self.height_noise_std)?;
        nonneg(&format!("{p}.load_noise_std"), self.load_noise_std)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const EXP1: [[f64; 3]; 3] = [
        [20000.0, 0.0, -14000.0],
        [0.0, 35000.0, 0.0],
        [-14000.0, 0.0, 6500.0],
    ];

    #[test]
    fn the_printed_passive_matrix_is_rejected_with_the_block_named() {
        let err = check_positive_definite(&EXP1).unwrap_err();
        assert!(err.contains("x-theta block determinant"), "{err}");
        assert!(err.contains("-6.6"), "{err}");
    }

    #[test]
    fn the_pd_model_keeps_the_diagonal_and_the_coupling_sign() {
        let k = make_positive_definite(EXP1, PASSIVE_COUPLING_CORRELATION);
        check_positive_definite(&k).unwrap();
        assert_eq!([k[0][0], k[1][1], k[2][2]], [20000.0, 35000.0, 6500.0]);
        let expect = -0.8 * (20000.0f64 * 6500.0).sqrt();
        assert!((k[0][2] - expect).abs() < 1e-9 && k[2][0] == k[0][2]);
        let m = leading_minors(&k);
        assert!(m[2] > 0.3 * 20000.0 * 35000.0 * 6500.0);
    }

    #[test]
    fn asymmetric_stiffness_is_rejected() {
        let mut k = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        k[0][1] = 0.1;
        assert!(
            check_positive_definite(&k)
                .unwrap_err()
                .contains("not symmetric")
        );
    }
}
