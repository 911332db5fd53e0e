//! Message kinds and their payload structs.
//!
//! Frames and units (SI throughout): the **world frame** is a robot's odometry frame, x and y
//! in metres and theta in radians counter-clockwise from x. The **platform (body) frame** has x
//! along the heading and y to the left for velocities (`vx` forward, `vy` left, `omega`
//! counter-clockwise). The **arm frame** follows the paper (PAPER.md, eq. 4-5): `y_a` along the
//! platform's heading, `x_a` to its right, `theta_a` counter-clockwise, origin at the arm's base
//! reference point. Wrenches are (Fx, Fy) in N along the arm frame's axes and Mz in N m.
//! Times on the wire are `u64` nanoseconds of the *sender's* clock. Floats are `f32`: 7 digits
//! are micrometres at 10 m, far below odometry error, and halve the bytes.
//!
//! Every float must be finite: encode refuses and decode rejects NaN or infinity, so a
//! controller never receives a NaN set point from the wire.
//!
//! This module holds the types and their bincode form (derived, or written out beside the type
//! for wire enums, flag sets and [`Message`]) and nothing else: it depends only on
//! [`bounded`](crate::bounded). The bincode configuration, payload encode and decode, and the
//! rules a payload must satisfy beyond its layout (finite floats, consistent fields) are
//! [`payload`](crate::payload)'s.

use crate::bounded::BoundedList;
use bincode::de::Decoder;
use bincode::enc::Encoder;
use bincode::error::{AllowedEnumVariants, DecodeError, EncodeError};
use bincode::{Decode, Encode};

/// Samples in one [`Plan`]: 21 samples at 0.1 s spacing span 2.0 s of the formation
/// trajectory, i.e. 100 bus periods at 50 Hz, so a follower rides through far more than
/// 0.5 s of lost plans.
pub const MAX_PLAN_SAMPLES: usize = 21;
/// Members described by one [`Task`] (the paper uses 2 or 3 robots).
pub const MAX_MEMBERS: usize = 6;
/// Ranges in one [`RangeScan`] (120 = one every 3 degrees over a full turn).
pub const MAX_RANGES: usize = 120;
/// Samples of a DriveCmd's drive schedule (6.2 s at the default 0.2 s spacing: a fresh plan's
/// ride-through and the team's stop).
pub const MAX_DRIVE_AHEAD: usize = 32;
/// Values in one [`Telemetry`] record.
pub const MAX_TELEMETRY_VALUES: usize = 64;

/// Defines a fieldless enum encoded as one `u8` on the wire; an unknown value is a decode
/// error naming the type.
macro_rules! wire_enum {
    ($(#[$m:meta])* pub enum $name:ident { $($(#[$vm:meta])* $var:ident = $val:expr),+ $(,)? }) => {
        $(#[$m])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
        #[derive(serde::Serialize, serde::Deserialize)]
        #[serde(rename_all = "snake_case")]
        #[repr(u8)]
        pub enum $name { $($(#[$vm])* $var = $val),+ }

        impl $name {
            /// Every value, in wire order.
            pub const ALL: &'static [$name] = &[$($name::$var),+];
            const ALLOWED: AllowedEnumVariants = AllowedEnumVariants::Allowed(&[$($val),+]);

            /// The value whose wire byte is `v`, if any.
            pub fn from_u8(v: u8) -> Option<Self> {
                match v {
                    $(x if x == $val => Some($name::$var),)+
                    _ => None,
                }
            }
        }

        impl Encode for $name {
            fn encode<E: Encoder>(&self, encoder: &mut E) -> Result<(), EncodeError> {
                (*self as u8).encode(encoder)
            }
        }

        impl<C> Decode<C> for $name {
            fn decode<D: Decoder<Context = C>>(decoder: &mut D) -> Result<Self, DecodeError> {
                let v = u8::decode(decoder)?;
                Self::from_u8(v).ok_or(DecodeError::UnexpectedVariant {
                    type_name: stringify!($name),
                    allowed: &Self::ALLOWED,
                    found: v as u32,
                })
            }
        }
        bincode::impl_borrow_decode!($name);
    };
}

/// Defines a bit-set newtype; decode rejects bits that this protocol version does not define.
macro_rules! wire_flags {
    ($(#[$m:meta])* pub struct $name:ident($t:ty) { $($(#[$fm:meta])* $flag:ident = $bit:expr),+ $(,)? }) => {
        $(#[$m])*
        #[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
        pub struct $name($t);

        impl $name {
            $($(#[$fm])* pub const $flag: $name = $name(1 << $bit);)+
            /// Every defined flag.
            pub const ALL: $name = $name(0 $(| (1 << $bit))+);

            /// No flag set.
            pub const fn empty() -> Self { $name(0) }
            /// The raw bits.
            pub const fn bits(self) -> $t { self.0 }
            /// The set with these bits, or `None` if an undefined bit is set.
            pub const fn from_bits(bits: $t) -> Option<Self> {
                if bits & !Self::ALL.0 == 0 { Some($name(bits)) } else { None }
            }
            /// Whether every flag of `other` is set.
            pub const fn contains(self, other: Self) -> bool { self.0 & other.0 == other.0 }
            /// Sets the flags of `other`.
            pub fn insert(&mut self, other: Self) { self.0 |= other.0; }
            /// Clears the flags of `other`.
            pub fn remove(&mut self, other: Self) { self.0 &= !other.0; }
            /// Union of both sets.
            #[must_use]
            pub const fn union(self, other: Self) -> Self { $name(self.0 | other.0) }
        }

        impl Encode for $name {
            fn encode<E: Encoder>(&self, encoder: &mut E) -> Result<(), EncodeError> {
                self.0.encode(encoder)
            }
        }

        impl<C> Decode<C> for $name {
            fn decode<D: Decoder<Context = C>>(decoder: &mut D) -> Result<Self, DecodeError> {
                let bits = <$t>::decode(decoder)?;
                Self::from_bits(bits).ok_or(DecodeError::Other(concat!(
                    "undefined bits set in ",
                    stringify!($name)
                )))
            }
        }
        bincode::impl_borrow_decode!($name);
    };
}

/// A pose in the plane: `x`, `y` in m, `theta` in rad.
#[derive(Clone, Copy, Debug, Default, PartialEq, Encode, Decode)]
pub struct Pose2 {
    /// x, m.
    pub x: f32,
    /// y, m.
    pub y: f32,
    /// Orientation, rad, counter-clockwise.
    pub theta: f32,
}

/// A planar velocity: `vx`, `vy` in m/s, `omega` in rad/s (frame given by the field using it).
#[derive(Clone, Copy, Debug, Default, PartialEq, Encode, Decode)]
pub struct Twist2 {
    /// Velocity along x, m/s.
    pub vx: f32,
    /// Velocity along y, m/s.
    pub vy: f32,
    /// Angular velocity, rad/s, counter-clockwise.
    pub omega: f32,
}

/// A point in the plane, m.
#[derive(Clone, Copy, Debug, Default, PartialEq, Encode, Decode)]
pub struct Point2 {
    /// x, m.
    pub x: f32,
    /// y, m.
    pub y: f32,
}

/// A planar wrench in the arm frame: forces in N, moment in N m.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Encode, Decode, serde::Serialize, serde::Deserialize,
)]
#[serde(deny_unknown_fields)]
pub struct Wrench {
    /// Force along the arm frame's x (the platform's right), N.
    pub fx: f32,
    /// Force along the arm frame's y (the platform's heading), N.
    pub fy: f32,
    /// Moment about z, N m.
    pub mz: f32,
}

/// The arm effector's pose in the arm frame (PAPER.md eq. 4-5).
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Encode, Decode, serde::Serialize, serde::Deserialize,
)]
#[serde(deny_unknown_fields)]
pub struct ArmPose {
    /// To the platform's right, m.
    pub x_a: f32,
    /// Along the platform's heading, m.
    pub y_a: f32,
    /// Orientation, rad.
    pub theta_a: f32,
}

/// A 3x3 Cartesian stiffness `K` of eq. (1), row-major over (x, y, theta): units N/m in the
/// translational block, N/rad (= N m/m) in the coupling terms, N m/rad for theta-theta.
/// Not required to be symmetric or definite on the wire: the paper's passive matrices are
/// indefinite, and judging them is the receiver's job.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Encode, Decode, serde::Serialize, serde::Deserialize,
)]
#[serde(deny_unknown_fields)]
pub struct Stiffness {
    /// Rows of `K`.
    pub k: [[f32; 3]; 3],
}

impl Stiffness {
    /// A diagonal stiffness.
    pub fn diagonal(kx: f32, ky: f32, ktheta: f32) -> Self {
        Self {
            k: [[kx, 0.0, 0.0], [0.0, ky, 0.0], [0.0, 0.0, ktheta]],
        }
    }
}

wire_enum! {
    /// Locomotion of a member's platform.
    pub enum PlatformKind {
        /// Differential drive (nonholonomic), like the Labmate.
        Diff = 1,
        /// Omnidirectional (holonomic), like the XR4000.
        Omni = 2,
    }
}

wire_enum! {
    /// A member's manipulator.
    pub enum ArmKind {
        /// Actively controlled compliant 3-DOF in-parallel arm.
        Active = 1,
        /// Passive stiff arm with one revolute joint.
        PassiveRevolute = 2,
        /// Stiff fork-lift arm (one vertical prismatic joint).
        Fork = 3,
        /// No manipulator: the platform alone (formation marching).
        None = 4,
    }
}

wire_enum! {
    /// Arm control mode (PAPER.md, "Arm control").
    pub enum ArmMode {
        /// Stiffness law f = f_preload + K (x0 - x).
        Stiffness = 1,
        /// Hold a prescribed wrench.
        Force = 2,
        /// No force control; monitor only.
        Passive = 3,
    }
}

wire_enum! {
    /// A robot's role in the current epoch.
    pub enum Role {
        /// Plans and broadcasts the formation trajectory.
        Leader = 1,
        /// Tracks its reference derived from the leader's plan.
        Follower = 2,
    }
}

wire_enum! {
    /// Coarse health of a member.
    pub enum Health {
        /// Everything nominal.
        Ok = 1,
        /// Working with reduced margins (e.g. stale plan, arm near limit).
        Degraded = 2,
        /// Cannot continue the task.
        Fault = 3,
    }
}

wire_enum! {
    /// Why a member asks for the lead.
    pub enum HandoverReason {
        /// It sees an obstacle the leader may not see (paper, experiment 3).
        Obstacle = 1,
        /// The operator asked.
        Operator = 2,
        /// The current leader reports a fault.
        LeaderFault = 3,
        /// A planned change of leader at a stage boundary.
        Planned = 4,
    }
}

wire_enum! {
    /// Why the team must stop.
    pub enum StopReason {
        /// Operator stop.
        Operator = 1,
        /// A peer's messages stopped arriving.
        PeerLost = 2,
        /// The plan horizon ran out before a new plan arrived.
        PlanHorizonExhausted = 3,
        /// An arm reported a fault.
        ArmFault = 4,
        /// The object was dropped or lost contact.
        ObjectDropped = 5,
        /// An obstacle blocks the path.
        Obstacle = 6,
        /// A hardware link (drive, arm) went silent.
        LinkDown = 7,
        /// An arm left its workspace.
        ArmWorkspace = 8,
        /// Internal force far outside its set point (crushing or slipping).
        ForceLimit = 9,
        /// The task is complete.
        TaskComplete = 10,
    }
}

wire_flags! {
    /// Status flags of a member.
    pub struct StatusFlags(u16) {
        /// The arm is close to a workspace limit.
        ARM_NEAR_LIMIT = 0,
        /// An obstacle is in view.
        OBSTACLE_SEEN = 1,
        /// The plan in use is older than the staleness threshold.
        PLAN_STALE = 2,
        /// The member is executing a stop.
        STOPPING = 3,
        /// The member holds the object (contact detected).
        HOLDING = 4,
        /// The arm reports a fault.
        ARM_FAULT = 5,
        /// Odometry is suspect (slip, encoder fault).
        ODOMETRY_SUSPECT = 6,
        /// A link to a peer or to hardware is degraded.
        LINK_DEGRADED = 7,
        /// The member has done its part of the phase in `Status.phase` under
        /// `Status.phase_epoch` (its confirmation, repeated while it stays done).
        PHASE_DONE = 8,
    }
}

wire_enum! {
    /// A phase of the team's whole task (issue 14): a carrying team runs gather, approach,
    /// grasp, lift, carry, lower, release, retreat; a team without an object gather, march,
    /// disperse. `Idle`: no phased task (a run that starts in formation, object held).
    pub enum TaskPhase {
        /// No phase announced yet, or no phased task.
        Idle = 0,
        /// Members come together from anywhere in free space.
        Gather = 1,
        /// Each member drives to its grasp pose, the formation aligned.
        Approach = 2,
        /// Arms close until contact and ramp the squeeze to its preload.
        Grasp = 3,
        /// The weight moves from the support onto the effectors.
        Lift = 4,
        /// The formation carries the object along its path.
        Carry = 5,
        /// The weight moves back onto the support.
        Lower = 6,
        /// Arms ramp the squeeze down and open.
        Release = 7,
        /// Members back away from the object.
        Retreat = 8,
        /// The formation marches along its path (no object).
        March = 9,
        /// Members leave the formation.
        Disperse = 10,
        /// The task is over.
        Done = 11,
    }
}

wire_flags! {
    /// Arm fault flags.
    pub struct ArmFaults(u16) {
        /// An actuator reached its stroke limit.
        STROKE_LIMIT = 0,
        /// A spring deflection exceeded its rated range.
        SPRING_OVERLOAD = 1,
        /// The arm controller missed deadlines.
        OVERRUN = 2,
        /// No set point arrived within the watchdog time.
        SETPOINT_TIMEOUT = 3,
        /// A sensor reading was implausible.
        SENSOR = 4,
    }
}

/// One sample of the formation reference frame, world frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Encode, Decode)]
pub struct PlanSample {
    /// Pose of the formation reference frame.
    pub pose: Pose2,
    /// Its velocity in the world frame (for cubic Hermite interpolation).
    pub twist: Twist2,
}

/// The leader's horizon of the formation trajectory. Sample `i` is at sender time
/// `t0_ns + i * spacing_ns`; the epoch is in the header.
#[derive(Clone, Copy, Debug, Default, PartialEq, Encode, Decode)]
pub struct Plan {
    /// Plan id; a new id means a replanned trajectory.
    pub plan_id: u32,
    /// Sender clock of the first sample, ns.
    pub t0_ns: u64,
    /// Spacing between samples, ns (> 0 when there are two or more samples).
    pub spacing_ns: u32,
    /// Samples, oldest first.
    pub samples: BoundedList<PlanSample, MAX_PLAN_SAMPLES>,
}

/// What the leader tells one member about its part in the task.
#[derive(Clone, Copy, Debug, PartialEq, Encode, Decode)]
pub struct MemberSpec {
    /// Member id.
    pub member: u16,
    /// Its platform.
    pub platform: PlatformKind,
    /// Its arm.
    pub arm: ArmKind,
    /// Desired pose relative to the leader frame: (x, y, psi) = (r_1i, psi_1i).
    pub formation: Pose2,
    /// Internal force / preload wrench f_1i, arm frame.
    pub preload: Wrench,
    /// Arm mode.
    pub arm_mode: ArmMode,
    /// Desired Cartesian stiffness.
    pub stiffness: Stiffness,
    /// Wrench to hold in force mode.
    pub force_setpoint: Wrench,
}

impl Default for MemberSpec {
    /// An all-zero entry for member 0 (a placeholder slot of a [`BoundedList`]).
    fn default() -> Self {
        Self {
            member: 0,
            platform: PlatformKind::Diff,
            arm: ArmKind::Active,
            formation: Pose2::default(),
            preload: Wrench::default(),
            arm_mode: ArmMode::Stiffness,
            stiffness: Stiffness::default(),
            force_setpoint: Wrench::default(),
        }
    }
}

/// The task description: formation geometry and grasp for every member, or one part of it: a
/// team of more than [`MAX_MEMBERS`] goes as several Task datagrams ([`crate::task_parts`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Encode, Decode)]
pub struct Task {
    /// Task id.
    pub task_id: u32,
    /// The member that leads at the start of the task.
    pub leader: u16,
    /// Members in the whole task (every part), leader included.
    pub team_size: u16,
    /// This part's index: it holds members `part * MAX_MEMBERS ..` of the task's list.
    pub part: u8,
    /// [`crate::task_parts::digest`] of the whole member list: parts of two versions of a
    /// task never mix.
    pub digest: u32,
    /// This part's members.
    pub members: BoundedList<MemberSpec, MAX_MEMBERS>,
}

/// A member's periodic status.
#[derive(Clone, Copy, Debug, PartialEq, Encode, Decode)]
pub struct Status {
    /// Pose estimate, world frame.
    pub pose: Pose2,
    /// Velocity estimate, world frame.
    pub twist: Twist2,
    /// Arm effector pose.
    pub arm: ArmPose,
    /// Arm wrench.
    pub wrench: Wrench,
    /// Current role.
    pub role: Role,
    /// Plan id in use.
    pub plan_id: u32,
    /// Age of that plan at send time, ns.
    pub plan_age_ns: u64,
    /// Flags.
    pub flags: StatusFlags,
    /// Health.
    pub health: Health,
    /// The task phase this member is in (`Idle`: none); `PHASE_DONE` confirms it.
    pub phase: TaskPhase,
    /// The phase epoch the member's phase was announced with (0: none).
    pub phase_epoch: u32,
}

/// Leadership handover (paper, experiment 3).
#[derive(Clone, Copy, Debug, PartialEq, Encode, Decode)]
pub enum Handover {
    /// A member asks for the lead.
    Request {
        /// Why.
        reason: HandoverReason,
        /// Obstacle position in the requester's world frame (zero if not applicable).
        obstacle: Point2,
    },
    /// The current leader hands the lead to `to` from `new_epoch` on.
    Grant {
        /// New leader.
        to: u16,
        /// Epoch under which the new leader will publish.
        new_epoch: u32,
    },
    /// The new leader confirms it leads in `epoch`.
    Confirm {
        /// The epoch now in force.
        epoch: u32,
    },
}

/// Stop the team.
#[derive(Clone, Copy, Debug, PartialEq, Encode, Decode)]
pub struct Stop {
    /// Why.
    pub reason: StopReason,
    /// Reason-specific detail code (e.g. a fault bit set).
    pub detail: u32,
    /// The member the reason concerns (0 = the team as a whole).
    pub member: u16,
}

/// The leader's announcement of the phase of the whole task every member is to be in, sent at
/// the bus rate while a phased task runs (the Plan has no room for it). Its epoch is the
/// phase's own, growing with every announced phase across leaders; the header's epoch is the
/// leadership epoch, so a deposed leader's announcement is rejected like its plan.
#[derive(Clone, Copy, Debug, PartialEq, Encode, Decode)]
pub struct Phase {
    /// The task the phase belongs to.
    pub task_id: u32,
    /// The phase.
    pub phase: TaskPhase,
    /// Its epoch (> 0).
    pub phase_epoch: u32,
    /// The task is being aborted: the phases left are the abort's tail.
    pub aborting: bool,
    /// Sender clock when the phase was announced, ns (members time its motions from it).
    pub since_ns: u64,
}

/// A member announces itself.
#[derive(Clone, Copy, Debug, PartialEq, Encode, Decode)]
pub struct Join {
    /// Member id.
    pub member: u16,
    /// Its platform.
    pub platform: PlatformKind,
    /// Its arm.
    pub arm: ArmKind,
}

/// A member leaves.
#[derive(Clone, Copy, Debug, PartialEq, Encode, Decode)]
pub struct Leave {
    /// Member id.
    pub member: u16,
}

/// Velocity command to a platform, body frame, with what the platform is to do if no newer
/// command arrives: the sender's drive schedule (`ahead`: the body twists it plans along its
/// path, through its ride-through and the team's stop to rest) and when its watchdog starts
/// the stop (`timeout_ns`). A platform whose computer died then drives that path with the
/// team's time-scaling, as the team does, rather than its last curvature.
#[derive(Clone, Copy, Debug, Default, PartialEq, Encode, Decode)]
pub struct DriveCmd {
    /// Commanded body velocity (vy = 0 for a differential drive).
    pub twist: Twist2,
    /// How long the motor controller executes this command before its watchdog stops the
    /// platform (what the command adds to the schedule scaled down with the team's
    /// time-scaling), ns; 0: the platform's own timeout.
    pub timeout_ns: u32,
    /// Time of `ahead[0]` relative to this command, ns (`-ahead_dt_ns < t0 <= 0`).
    pub ahead_t0_ns: i32,
    /// Spacing of `ahead`, ns (> 0 when `ahead` is not empty).
    pub ahead_dt_ns: u32,
    /// The planned body twists at `ahead_t0_ns + k * ahead_dt_ns` (the feed-forward alone,
    /// linear between samples; the last one holds, scaled as the command is); empty: none.
    pub ahead: BoundedList<Twist2, MAX_DRIVE_AHEAD>,
}

/// Platform odometry.
#[derive(Clone, Copy, Debug, Default, PartialEq, Encode, Decode)]
pub struct Odometry {
    /// Dead-reckoned pose, world (odometry) frame.
    pub pose: Pose2,
    /// Measured velocity, body frame.
    pub twist: Twist2,
    /// Wrapping encoder tick counters, one per wheel (unused wheels 0).
    pub ticks: [i32; 4],
}

/// A planar range scan in the platform frame. Beam `i` points at
/// `angle_min + i * angle_step` rad from the heading, counter-clockwise; a range of 0 means
/// no return within `range_max`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Encode, Decode)]
pub struct RangeScan {
    /// Angle of the first beam, rad.
    pub angle_min: f32,
    /// Angle between beams, rad.
    pub angle_step: f32,
    /// Sensor's maximum range, m.
    pub range_max: f32,
    /// Ranges, m.
    pub ranges: BoundedList<f32, MAX_RANGES>,
}

/// Position set points of the arm's three linear actuators, m.
#[derive(Clone, Copy, Debug, Default, PartialEq, Encode, Decode)]
pub struct ArmCmd {
    /// Actuator positions, m.
    pub positions: [f32; 3],
}

/// Height set point of an effector's lift axis (robotd -> platform), m above its lowest.
#[derive(Clone, Copy, Debug, Default, PartialEq, Encode, Decode)]
pub struct LiftCmd {
    /// Height, m.
    pub height: f32,
}

/// An effector's lift axis as its sensors read it (platform -> robotd).
#[derive(Clone, Copy, Debug, Default, PartialEq, Encode, Decode)]
pub struct LiftState {
    /// Height, m.
    pub height: f32,
    /// Vertical load the effector carries (the object's weight share it holds), N.
    pub load: f32,
}

/// Raw arm sensors.
#[derive(Clone, Copy, Debug, Default, PartialEq, Encode, Decode)]
pub struct ArmSensors {
    /// Actuator positions, m.
    pub positions: [f32; 3],
    /// Spring deflections, m.
    pub deflections: [f32; 3],
}

/// The arm's state as its firmware estimates it.
#[derive(Clone, Copy, Debug, PartialEq, Encode, Decode)]
pub struct ArmState {
    /// Effector pose.
    pub pose: ArmPose,
    /// Wrench applied by the effector.
    pub wrench: Wrench,
    /// Mode in force.
    pub mode: ArmMode,
    /// Faults.
    pub faults: ArmFaults,
}

/// Set point from robotd to its arm firmware.
#[derive(Clone, Copy, Debug, PartialEq, Encode, Decode, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmSetpoint {
    /// Mode.
    pub mode: ArmMode,
    /// Desired relative pose x0 of eq. (1).
    pub x0: ArmPose,
    /// Desired stiffness K.
    pub stiffness: Stiffness,
    /// Preload wrench.
    pub preload: Wrench,
    /// Wrench for force mode.
    pub force: Wrench,
}

/// Generic observability record: a channel id (meaning defined by the producer's crate),
/// the sender time the values refer to, and up to [`MAX_TELEMETRY_VALUES`] `f64` values
/// (`f64` so nanosecond counts up to 2^53 and ground truth stay exact).
#[derive(Clone, Copy, Debug, Default, PartialEq, Encode, Decode)]
pub struct Telemetry {
    /// Channel id.
    pub channel: u16,
    /// Sender time of the values, ns.
    pub stamp_ns: u64,
    /// Values.
    pub values: BoundedList<f64, MAX_TELEMETRY_VALUES>,
}

/// Defines [`Kind`], [`Message`] and the per-kind dispatch of its bincode form in one place so
/// they cannot drift apart.
macro_rules! messages {
    ($($(#[$doc:meta])* $kind:ident = $val:expr),+ $(,)?) => {
        wire_enum! {
            /// The message kind carried in the header (its wire byte is the discriminant:
            /// 1-15 team bus, 16-31 hardware links, 32+ observability).
            pub enum Kind { $($(#[$doc])* $kind = $val),+ }
        }

        /// Every message, one variant per [`Kind`].
        #[derive(Clone, Copy, Debug, PartialEq)]
        #[allow(clippy::large_enum_variant)] // inline by design: nothing on the wire allocates
        pub enum Message { $($(#[$doc])* $kind($kind)),+ }

        impl Message {
            /// This message's kind.
            pub fn kind(&self) -> Kind {
                match self { $(Message::$kind(_) => Kind::$kind),+ }
            }
        }

        /// Writes the payload of the message it holds (no tag: the kind travels in the
        /// header), so `encode` and `Decode<Kind>` are each other's inverse.
        impl Encode for Message {
            fn encode<E: Encoder>(&self, encoder: &mut E) -> Result<(), EncodeError> {
                match self { $(Message::$kind(m) => m.encode(encoder)),+ }
            }
        }

        /// Reads the payload of the kind given as the decoder's context (the header's kind).
        impl Decode<Kind> for Message {
            fn decode<D: Decoder<Context = Kind>>(decoder: &mut D) -> Result<Self, DecodeError> {
                match *decoder.context() {
                    $(Kind::$kind => $kind::decode(decoder).map(Message::$kind)),+
                }
            }
        }

        $(impl From<$kind> for Message {
            fn from(m: $kind) -> Self { Message::$kind(m) }
        })+
    };
}

messages! {
    /// Leader's formation trajectory horizon (team bus).
    Plan = 1,
    /// Formation geometry and grasp per member (team bus).
    Task = 2,
    /// A member's periodic status (team bus).
    Status = 3,
    /// Leadership handover step (team bus).
    Handover = 4,
    /// Team stop (team bus).
    Stop = 5,
    /// A member joins (team bus).
    Join = 6,
    /// A member leaves (team bus).
    Leave = 7,
    /// The phase of the whole task (team bus).
    Phase = 8,
    /// Platform velocity command (robotd -> platform).
    DriveCmd = 16,
    /// Platform odometry (platform -> robotd).
    Odometry = 17,
    /// Range sensor scan (platform -> robotd).
    RangeScan = 18,
    /// Arm actuator set points (arm-fw -> arm).
    ArmCmd = 19,
    /// Raw arm sensors (arm -> arm-fw).
    ArmSensors = 20,
    /// Arm state estimate (arm-fw -> robotd).
    ArmState = 21,
    /// Arm set point (robotd -> arm-fw).
    ArmSetpoint = 22,
    /// Lift axis height set point (robotd -> platform).
    LiftCmd = 23,
    /// Lift axis height and load (platform -> robotd).
    LiftState = 24,
    /// Observability record (any -> launcher).
    Telemetry = 32,
}

impl Kind {
    /// Kinds whose authority comes from the leadership epoch: receivers reject them when
    /// their epoch is older than the newest epoch seen (a deposed leader's plan must not be
    /// followed). Other kinds (status, stop, membership, hardware, telemetry) are accepted in
    /// any epoch: a stop from a member that has not yet heard of a handover is still a stop.
    pub fn epoch_bound(self) -> bool {
        matches!(self, Kind::Plan | Kind::Task | Kind::Handover | Kind::Phase)
    }
}
