//! The world: robots (platform + encoders + effector + range sensor), the object, its contacts
//! and the obstacles, stepped with `dt` and per-robot inputs passed in.
//!
//! Each [`World::step`] runs `n` equal substeps of `h = dt / n`: platforms, encoders and
//! actuators advance; effector springs and contacts accumulate forces; palms and the object
//! integrate with semi-implicit (symplectic) Euler; failures are checked. Collisions and the
//! range sensor's schedule are evaluated once per step.
//!
//! Outputs are computed when read: [`World::step`] returns sensors and ground truth fresh
//! every step, while [`World::step_physics`] leaves them to [`World::read_sensors`] and
//! [`World::read_truth`], so a caller that reads the
//! arm at 500 Hz and the odometry at 100 Hz does not pay for noise drawn at 1 kHz. Noise comes
//! from per-robot ChaCha8 streams of their own (wheel slip, range, arm and joint sensors:
//! three streams per robot), so the physics never depends on when or how often sensors are
//! read, and a given read pattern gives bit-identical values for a given seed.
//!
//! Weight: without supports each friction grasp carries its share of the weight (equal
//! among a box's or a table's grasps, a board's end reactions), ramped in over
//! `contact.lift_duration` from t = 0. With supports ([`crate::support`]) the object starts
//! resting on them: each grasp's vertical load follows from its axis height against the
//! object's, the supports carry the rest, and the object's height is a state; a world without
//! supports runs the former code path unchanged, bit for bit.
//!
//! A fork-lift supporting a board from below (`Grasp::Support`): without supports, as in the
//! paper's experiment 6, the board's beam model gives its middle reaction from the fork's
//! displacement (its axis height over its rest height) and the end grasps carry the beam's
//! end reactions. With supports the fork's palm pushes the board's underside up by a stiff
//! unilateral spring-damper from its axis height, in series with the board's bending
//! stiffness at the fork, against an underside that sags there under the weight carried
//! (the beam's `at_support`, board.rs); the board itself stays one rigid vertical
//! state `z` (no pitch), held at its ends by their grasps. The bending model gets the
//! support's displacement `height - z` (the fork's top against the ends' line), so the
//! fork's load is, statically, the beam's middle reaction (5/8 of the weight for a level
//! fork under the centre), and the end grasps and the supports carry the rest. Frictionless
//! in plane, as without supports.
//!
//! Stability: `n` is the smallest count with `(omega h)^2 + 2 c h <= 3`, three quarters of the
//! limit `(omega h)^2 + 2 c h < 4` of semi-implicit Euler on a damped oscillator
//! `x'' = -omega^2 x - c x'`.
//! `omega^2` and `c` are upper estimates per body (every spring's stiffness / damping over the
//! body's mass, and its stiffness times squared lever over its inertia, whichever is larger),
//! summed over each pair of bodies joined by a contact, plus the supports' friction element on
//! the object. [`World::stability`] reports them.
//! With the defaults and the paper's set-ups `n = 1` at 1 kHz.

use palanquin_arm_fw::{ArmCommand, ArmSensors, LIMBS, Pose};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::board::BoardState;
use crate::config::{EffectorConfig, Face, Grasp, ObjectConfig, WorldConfig};
use crate::contact::{Contact, Hold};
use crate::effector::{ActiveArm, StiffPalm};
use crate::error::{ConfigError, StepError};
use crate::failure::{Body, DropCause, Failure, FailureEvent, StrokeEnd};
use crate::math::{V2, dot};
use crate::object::{Object, Shape};
use crate::obstacle::Obstacle;
use crate::odometry::{Encoders, Odometry};
use crate::platform::{DriveCommand, Platform};
use crate::range::{RangeScan, RangeSensor};
use crate::support::Supports;

/// Share of the semi-implicit Euler stability limit (4) the substep may use.
const STABILITY_BUDGET: f64 = 3.0;

/// What one robot gets from its computers this step. `None` fields keep the previous value
/// (latest-value semantics; a drive command goes stale and trips the watchdog). An arm command
/// for a robot without an active arm, or a lift setpoint for one without a vertical axis (a
/// fork-lift's, or an arm's optional `lift`), is ignored. Actuator setpoints outside the stroke drive the actuator to its hard stop.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RobotInput {
    /// New drive command, if any.
    pub drive: Option<DriveCommand>,
    /// New actuator position setpoints for an active arm (from `palanquin_arm_fw`).
    pub arm: Option<ArmCommand>,
    /// New height setpoint of the effector's vertical axis (m).
    pub lift: Option<f64>,
}

/// An effector's vertical axis sensors (with noise, `LiftConfig`'s).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct VerticalSensors {
    /// Axis height (m).
    pub height: f64,
    /// Vertical load the palm carries: the contact's vertical force on the object, up
    /// positive (N).
    pub load: f64,
}

/// A stiff effector's joint sensor.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointSensors {
    /// Revolute arm: joint angle `phi` (rad), the link's turn relative to the platform from
    /// its mount (positive counter-clockwise seen from above). Fork-lift: height (m).
    pub position: f64,
    /// The in-plane deflection of the palm from rest `(x, y, theta)` in its rest frame
    /// (strain-gauge style reading of the stiff arm's elastic deformation) (m, m, rad).
    pub deflection: [f64; 3],
}

/// What one robot's sensors report.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RobotOutput {
    /// Platform odometry (dead reckoning from the wheel encoders).
    pub odometry: Odometry,
    /// Active arm sensors for the arm-fw core (with noise).
    pub arm: Option<ArmSensors>,
    /// Stiff effector joint sensors (with noise).
    pub joint: Option<JointSensors>,
    /// Range scan (see `fresh`).
    pub range: Option<RangeScan>,
    /// The vertical axis, for a robot whose effector has one.
    pub vertical: Option<VerticalSensors>,
}

/// Stream offsets of the per-robot RNGs (robot `i` uses `offset + i + 1`): wheel slip,
/// range noise, arm and joint sensor noise are independent of each other.
const SLIP_STREAMS: u64 = 0;
const RANGE_STREAMS: u64 = 1 << 32;
const SENSOR_STREAMS: u64 = 2 << 32;
/// Vertical axis sensors (their own streams, so adding them left the others' draws as they
/// were).
const LIFT_STREAMS: u64 = 3 << 32;

/// A platform's true state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PlatformTruth {
    /// World pose `(x, y, theta)`.
    pub pose: [f64; 3],
    /// Executed body twist `(vx, vy, omega)`.
    pub twist: [f64; 3],
    /// The watchdog is braking (no fresh command).
    pub braking: bool,
}

/// An effector's true state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EffectorTruth {
    /// Palm centre and push-direction angle in the world `(x, y, angle)`.
    pub palm_world: [f64; 3],
    /// Palm pose in its base frame: for the active arm `(x_a, y_a, theta_a)` in the arm frame;
    /// for a stiff effector its deflection from rest.
    pub palm_pose: Pose,
    /// Wrench applied by the palm on the object `(Fx, Fy, Mz)` in the same base frame, moment
    /// about the palm centre (N, N, N m).
    pub wrench: [f64; 3],
    /// Active arm: true actuator positions (m); zero otherwise.
    pub actuators: [f64; LIMBS],
    /// Active arm: true spring deflections (m); zero otherwise.
    pub deflections: [f64; LIMBS],
    /// Active arm: its drives hold the limbs in their fallback (the arm-fw silent).
    pub drives_holding: bool,
    /// Height of its vertical axis, if it has one (m).
    pub lift: Option<f64>,
}

/// A contact's true state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactTruth {
    /// Normal force (N); for the fork support, the board's centre reaction.
    pub normal: f64,
    /// Normal force at each end of the contact line (N).
    pub end_forces: [f64; 2],
    /// In-plane tangential friction force on the object (N).
    pub tangential: f64,
    /// Vertical friction force carrying the weight share (N).
    pub vertical: f64,
    /// Weight share this contact must carry now (N).
    pub weight_share: f64,
    /// Moment on the object about the palm centre (N m).
    pub moment: f64,
    /// Palm-to-face angle (rad).
    pub tilt: f64,
    /// Accumulated slip, in plane plus vertical (m).
    pub slip: f64,
    /// Friction is at the cone (slipping) this step.
    pub sliding: bool,
    /// The palm rolls on one edge (one end carries no load while the other does).
    pub edge: bool,
}

/// The object's true state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ObjectTruth {
    /// Pose of its centre `(x, y, phi)`.
    pub pose: [f64; 3],
    /// Velocity `(vx, vy, omega)` (world).
    pub velocity: [f64; 3],
    /// Dropped or broken: no longer carried (always, in a world without object).
    pub gone: bool,
    /// World with supports: height of its underside above the support under it (0 =
    /// resting), else above the support it last rested on (m). Zero without supports.
    pub height: f64,
    /// Its vertical velocity (m/s).
    pub vertical_velocity: f64,
    /// The supports' reaction on it (N).
    pub support_force: f64,
    /// The grasps' summed vertical load on it (N); without supports, their weight shares.
    pub carried: f64,
    /// The supports' friction on it `(Fx, Fy, Mz)` (world; N, N, N m).
    pub support_friction: [f64; 3],
    /// It rests on a support.
    pub resting: bool,
    /// A support is under it.
    pub support_under: bool,
}

/// Ground truth, kept apart from the sensors.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GroundTruth {
    /// Platforms, by robot.
    pub platforms: Vec<PlatformTruth>,
    /// Effectors, by robot.
    pub effectors: Vec<EffectorTruth>,
    /// Contacts, by robot.
    pub contacts: Vec<ContactTruth>,
    /// The object.
    pub object: ObjectTruth,
    /// The board's bending state, if the object is a board.
    pub board: Option<BoardState>,
}

/// Everything one step produces.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepOutput {
    /// World time at the end of the step (s).
    pub time: f64,
    /// Sensor outputs, by robot, sampled at `sensors_time` (after [`World::step`] always
    /// this step's; after [`World::step_physics`] those of the last
    /// [`World::read_sensors`]).
    pub robots: Vec<RobotOutput>,
    /// World time at which `robots` were sampled (s).
    pub sensors_time: f64,
    /// Ground truth (after [`World::step_physics`]: as of the last [`World::read_truth`]).
    pub truth: GroundTruth,
    /// Failures that started during this step.
    pub events: Vec<FailureEvent>,
}

/// The substep stability estimate (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stability {
    /// Estimated highest angular frequency (rad/s).
    pub omega_max: f64,
    /// Estimated highest damping rate c / m (1/s).
    pub damping_max: f64,
    /// Substeps per configured step.
    pub substeps: usize,
    /// `omega_max * h` at the configured step.
    pub omega_h: f64,
}

#[derive(Clone, Debug)]
enum Effector {
    Active(ActiveArm),
    Stiff(StiffPalm),
    /// No effector: the platform alone.
    None,
}

impl Effector {
    fn lift(&self) -> Option<&crate::effector::Lift> {
        match self {
            Effector::Active(a) => a.lift.as_ref(),
            Effector::Stiff(s) => s.lift.as_ref(),
            Effector::None => None,
        }
    }

    fn palm(&self) -> Option<&crate::effector::PalmBody> {
        match self {
            Effector::Active(a) => Some(&a.palm),
            Effector::Stiff(s) => Some(&s.palm),
            Effector::None => None,
        }
    }
}

/// The simulated world. See the crate docs.
#[derive(Clone, Debug)]
pub struct World {
    cfg: WorldConfig,
    time: f64,
    dt: f64,
    omega2: f64,
    damp: f64,
    cos_max_tilt: f64,
    platforms: Vec<Platform>,
    encoders: Vec<Encoders>,
    effectors: Vec<Effector>,
    contacts: Vec<Contact>,
    ranges: Vec<Option<RangeSensor>>,
    rngs: Vec<ChaCha8Rng>,
    range_rngs: Vec<ChaCha8Rng>,
    sensor_rngs: Vec<ChaCha8Rng>,
    lift_rngs: Vec<ChaCha8Rng>,
    /// `out.robots` were sampled at the current time.
    sensors_fresh: bool,
    /// `out.truth` is the current state.
    truth_fresh: bool,
    object: Object,
    obstacles: Vec<Obstacle>,
    board: Option<BoardState>,
    /// What the object rests on, and its vertical state (a world with supports).
    supports: Option<Supports>,
    /// The robot whose contact last pressed on the object.
    last_holder: usize,
    crushed: Vec<bool>,
    stroke: Vec<[Option<StrokeEnd>; LIMBS]>,
    colliding: Vec<bool>,
    history: Vec<FailureEvent>,
    out: StepOutput,
}

impl World {
    /// Build a world; the config is validated first.
    pub fn new(cfg: WorldConfig) -> Result<Self, ConfigError> {
        cfg.validate()?;
        let n = cfg.robots.len();
        let platforms: Vec<Platform> = cfg
            .robots
            .iter()
            .map(|r| Platform::new(&r.platform, r.initial_pose))
            .collect();
        let encoders = cfg
            .robots
            .iter()
            .map(|r| Encoders::new(&r.platform, r.initial_pose))
            .collect();
        let effectors = cfg
            .robots
            .iter()
            .zip(&platforms)
            .map(|(r, p)| match &r.effector {
                EffectorConfig::ActiveArm(a) => Effector::Active(ActiveArm::new(a, p)),
                EffectorConfig::PassiveRevolute(s) => {
                    Effector::Stiff(StiffPalm::new(s, None, true, p))
                }
                EffectorConfig::ForkLift { arm, lift } => {
                    Effector::Stiff(StiffPalm::new(arm, Some(lift), false, p))
                }
                EffectorConfig::None => Effector::None,
            })
            .collect();
        let contacts = cfg
            .robots
            .iter()
            .map(|r| {
                // A robot without effector has a contact that never touches (no face, and no
                // fork to support from below).
                Contact::new(match r.grasp {
                    Grasp::Face(f) => Some(Hold::Face(f)),
                    Grasp::Rim(_) => Some(Hold::Rim),
                    Grasp::Support | Grasp::None => None,
                })
            })
            .collect();
        let ranges = cfg
            .robots
            .iter()
            .map(|r| r.range_sensor.as_ref().map(RangeSensor::new))
            .collect();
        // Independent ChaCha streams per robot and purpose, so adding a sensor to one robot
        // does not change another robot's noise, and reading sensors does not change the
        // physics.
        let streams = |offset: u64| -> Vec<ChaCha8Rng> {
            (0..n)
                .map(|i| {
                    let mut r = ChaCha8Rng::seed_from_u64(cfg.seed);
                    r.set_stream(offset + i as u64 + 1);
                    r
                })
                .collect()
        };
        let (rngs, range_rngs, sensor_rngs, lift_rngs) = (
            streams(SLIP_STREAMS),
            streams(RANGE_STREAMS),
            streams(SENSOR_STREAMS),
            streams(LIFT_STREAMS),
        );
        let object = Object::new(cfg.object.as_ref(), cfg.gravity);
        let supports = Supports::new(&cfg, &object);
        let obstacles: Vec<Obstacle> = cfg.obstacles.iter().map(Obstacle::from).collect();
        let n_obst = obstacles.len();
        let dt = 1.0 / cfg.physics_rate_hz;
        let mut w = World {
            time: 0.0,
            dt,
            omega2: 0.0,
            damp: 0.0,
            cos_max_tilt: cfg.contact.max_tilt.cos(),
            platforms,
            encoders,
            effectors,
            contacts,
            ranges,
            rngs,
            range_rngs,
            sensor_rngs,
            lift_rngs,
            sensors_fresh: false,
            truth_fresh: false,
            object,
            obstacles,
            board: None,
            supports,
            last_holder: 0,
            crushed: vec![false; n],
            stroke: vec![[None; LIMBS]; n],
            colliding: vec![false; (n + 1) * n_obst],
            history: Vec::new(),
            out: StepOutput::default(),
            cfg,
        };
        w.estimate_stability();
        w.board = w.evaluate_board(0.0).map(|(s, _)| s);
        w.fill_truth();
        w.fill_sensors();
        Ok(w)
    }

    /// The configuration.
    pub fn config(&self) -> &WorldConfig {
        &self.cfg
    }

    /// World time (s).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// The configured fixed step `1 / physics_rate_hz` (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Number of robots.
    pub fn robot_count(&self) -> usize {
        self.platforms.len()
    }

    /// The latest output (also returned by [`step`](Self::step)). After
    /// [`step_physics`](Self::step_physics) its `robots` are those of the last sensor read
    /// (see `sensors_time`); [`read_sensors`](Self::read_sensors) brings them up to date.
    pub fn output(&self) -> &StepOutput {
        &self.out
    }

    /// The output with the ground truth brought up to date (cheap; no noise).
    pub fn read_truth(&mut self) -> &StepOutput {
        if !self.truth_fresh {
            self.fill_truth();
        }
        &self.out
    }

    /// The output with the sensors sampled now: draws their noise unless they were already
    /// sampled at this world time (then it returns the same values again).
    pub fn read_sensors(&mut self) -> &StepOutput {
        if !self.sensors_fresh {
            self.fill_sensors();
        }
        &self.out
    }

    /// Every failure so far, in order.
    pub fn failures(&self) -> &[FailureEvent] {
        &self.history
    }

    /// The substep stability estimate at the configured step.
    pub fn stability(&self) -> Stability {
        let n = self.substeps_for(self.dt);
        let h = self.dt / n as f64;
        Stability {
            omega_max: self.omega2.sqrt(),
            damping_max: self.damp,
            substeps: n,
            omega_h: self.omega2.sqrt() * h,
        }
    }

    fn estimate_stability(&mut self) {
        let c = &self.cfg.contact;
        let obj = &self.object;
        // The object's bound: all its contacts, linear and rotational (levers from the actual
        // face geometry) separately, then the larger.
        let (mut ok_lin, mut ok_rot, mut oc_lin, mut oc_rot) = (0.0, 0.0, 0.0, 0.0);
        if !obj.is_wall() {
            for (e, ct) in self.effectors.iter().zip(&self.contacts) {
                let (Some(hold), Some(palm)) = (ct.hold, e.palm()) else {
                    continue;
                };
                let hw = palm.half_width;
                let (ln, lt) = match hold {
                    Hold::Face(face) => {
                        let (fc, n, _) = obj.face(face);
                        let r = crate::math::sub(fc, obj.pos);
                        let t = [-n[1], n[0]];
                        (
                            crate::math::cross(r, n).abs() + hw,
                            crate::math::cross(r, t).abs(),
                        )
                    }
                    // A rim's normal passes through the centre; its tangent acts at the radius.
                    Hold::Rim => (hw, obj.half[0]),
                };
                ok_lin += (2.0 * c.normal_stiffness + c.tangential_stiffness) / obj.mass;
                oc_lin += (2.0 * c.normal_damping + c.tangential_damping) / obj.mass;
                ok_rot += (2.0 * c.normal_stiffness * ln * ln + c.tangential_stiffness * lt * lt)
                    / obj.inertia;
                oc_rot += (2.0 * c.normal_damping * ln * ln + c.tangential_damping * lt * lt)
                    / obj.inertia;
            }
        }
        let (mut ok_vert, mut oc_vert) = (0.0, 0.0);
        if let Some(s) = &self.supports {
            // The support's friction element acts on both the linear and the yaw mode; the
            // grasps' vertical elements make the vertical mode.
            let (ks, cs) = s.stability_bounds(obj);
            ok_lin += ks;
            ok_rot += ks;
            oc_lin += cs;
            oc_rot += cs;
            // Every friction grasp and every fork under the board is a vertical element.
            let holds = self
                .contacts
                .iter()
                .zip(&self.cfg.robots)
                .filter(|(ct, r)| ct.hold.is_some() || r.grasp == Grasp::Support)
                .count() as f64;
            ok_vert = holds * c.tangential_stiffness / obj.mass;
            oc_vert = holds * c.vertical_damping / obj.mass;
        }
        let (ko, co) = (
            ok_lin.max(ok_rot).max(ok_vert),
            oc_lin.max(oc_rot).max(oc_vert),
        );
        let (mut w2, mut dm) = (ko, co);
        for (e, ct) in self.effectors.iter().zip(&self.contacts) {
            let Some(p) = e.palm() else { continue };
            let (ke, ce) = match e {
                Effector::Active(a) => palm_bounds(
                    &a.palm,
                    a.geo.spring_k,
                    a.geo.palm.iter().map(|p| dot(*p, *p)),
                    3.0,
                    a_damping(a),
                ),
                Effector::Stiff(s) => s.stiffness_trace(),
                Effector::None => continue,
            };
            let (kc, cc, pair) = if ct.presses() {
                let hw2 = p.half_width * p.half_width;
                (
                    ((2.0 * c.normal_stiffness + c.tangential_stiffness) / p.mass)
                        .max(2.0 * c.normal_stiffness * hw2 / p.inertia),
                    ((2.0 * c.normal_damping + c.tangential_damping) / p.mass)
                        .max(2.0 * c.normal_damping * hw2 / p.inertia),
                    1.0,
                )
            } else {
                (0.0, 0.0, 0.0)
            };
            w2 = w2.max(ke + kc + pair * ko);
            dm = dm.max(ce + cc + pair * co);
        }
        self.omega2 = w2;
        self.damp = dm;
    }

    fn substeps_for(&self, dt: f64) -> usize {
        let mut n = 1usize;
        loop {
            let h = dt / n as f64;
            if self.omega2 * h * h + 2.0 * self.damp * h <= STABILITY_BUDGET || n >= 1000 {
                return n;
            }
            n += 1;
        }
    }

    /// Advance the world by `dt` seconds with one input per robot; returns this step's output,
    /// sensors included. On an error nothing changes.
    pub fn step(&mut self, dt: f64, inputs: &[RobotInput]) -> Result<&StepOutput, StepError> {
        self.step_physics(dt, inputs)?;
        self.read_truth();
        Ok(self.read_sensors())
    }

    /// [`step`](Self::step) with the outputs left for when they are read: the output's time
    /// and events are this step's; its `truth` stays as it was until
    /// [`read_truth`](Self::read_truth), its `robots` until
    /// [`read_sensors`](Self::read_sensors). On an error nothing changes.
    pub fn step_physics(
        &mut self,
        dt: f64,
        inputs: &[RobotInput],
    ) -> Result<&StepOutput, StepError> {
        if !(dt.is_finite() && dt > 0.0 && dt <= 0.1) {
            return Err(StepError::BadDt(dt));
        }
        if inputs.len() != self.platforms.len() {
            return Err(StepError::InputCount {
                expected: self.platforms.len(),
                got: inputs.len(),
            });
        }
        for (i, inp) in inputs.iter().enumerate() {
            if let Some(d) = inp.drive
                && !(d.velocity.iter().all(|v| v.is_finite())
                    && d.issued_at.is_finite()
                    && d.schedule.t0.is_finite()
                    && d.schedule.dt.is_finite()
                    && d.schedule.twists.iter().flatten().all(|v| v.is_finite()))
            {
                return Err(StepError::NotFinite {
                    robot: i,
                    field: "drive",
                });
            }
            if let Some(a) = inp.arm
                && !a.actuator_pos.iter().all(|v| v.is_finite())
            {
                return Err(StepError::NotFinite {
                    robot: i,
                    field: "arm",
                });
            }
            if let Some(l) = inp.lift
                && !l.is_finite()
            {
                return Err(StepError::NotFinite {
                    robot: i,
                    field: "lift",
                });
            }
        }
        for (i, inp) in inputs.iter().enumerate() {
            if let Some(d) = inp.drive {
                self.platforms[i].command(d);
            }
            match &mut self.effectors[i] {
                Effector::Active(a) => {
                    if let Some(c) = inp.arm {
                        a.command(self.time, c.actuator_pos);
                    }
                    if let (Some(l), Some(lift)) = (inp.lift, a.lift.as_mut()) {
                        lift.command = l;
                    }
                }
                Effector::Stiff(s) => {
                    if let (Some(l), Some(lift)) = (inp.lift, s.lift.as_mut()) {
                        lift.command = l;
                    }
                }
                // Nothing to command (as an arm command to a stiff effector is ignored).
                Effector::None => {}
            }
        }
        self.out.events.clear();
        let n = self.substeps_for(dt);
        let h = dt / n as f64;
        let t0 = self.time;
        for k in 1..=n {
            let t = t0 + dt * k as f64 / n as f64;
            self.substep(t, h);
        }
        self.time = t0 + dt;
        self.check_collisions();
        self.sense();
        self.sensors_fresh = false;
        self.truth_fresh = false;
        self.out.time = self.time;
        Ok(&self.out)
    }

    fn lift_ramp(&self, t: f64) -> f64 {
        let d = self.cfg.contact.lift_duration;
        if d <= 0.0 { 1.0 } else { (t / d).min(1.0) }
    }

    fn substep(&mut self, t: f64, h: f64) {
        for i in 0..self.platforms.len() {
            let twist = self.platforms[i].step(t, h, &mut self.rngs[i]);
            self.encoders[i].update(twist, h);
            let p = &self.platforms[i];
            match &mut self.effectors[i] {
                Effector::Active(a) => {
                    a.fallback(t);
                    a.step_actuators(h);
                    if let Some(l) = &mut a.lift {
                        l.step(h);
                    }
                    a.apply_limb_forces(p);
                }
                Effector::Stiff(s) => {
                    s.step_lift(h);
                    s.apply_spring(p);
                }
                Effector::None => {}
            }
        }
        if self.supports.is_some() {
            self.substep_supported(t, h);
            return;
        }
        let ramp = self.lift_ramp(t);
        let g = self.cfg.gravity;
        if !self.object.gone {
            // Weight shares: box and table, equal among their friction grasps (opposite faces
            // or around the rim, symmetric by assumption); board, the beam's end reactions;
            // wall, none.
            let faces = self.contacts.iter().filter(|c| c.presses()).count().max(1) as f64;
            let board_ends = self.board.map(|b| b.end_reactions);
            let w_full = self.object.weight;
            for i in 0..self.contacts.len() {
                let Some(hold) = self.contacts[i].hold else {
                    continue;
                };
                let full = match (&self.object.shape, board_ends) {
                    (Shape::Box | Shape::Table, _) => w_full / faces,
                    (Shape::Board(_), Some(r)) => {
                        // Reactions are for the lifted weight; rescale to the full weight.
                        let k = if ramp > 0.0 { 1.0 / ramp } else { 0.0 };
                        if hold == Hold::Face(Face::MinusX) {
                            r[0] * k
                        } else {
                            r[1] * k
                        }
                    }
                    _ => 0.0,
                };
                let palm = match &mut self.effectors[i] {
                    Effector::Active(a) => &mut a.palm,
                    Effector::Stiff(s) => &mut s.palm,
                    // Validated: a robot without effector has no face to hold.
                    Effector::None => continue,
                };
                self.contacts[i].compute(
                    palm,
                    &mut self.object,
                    &self.cfg.contact,
                    full * ramp,
                    full,
                    g,
                    h,
                );
            }
        }
        for e in &mut self.effectors {
            match e {
                Effector::Active(a) => a.palm.integrate(h),
                Effector::Stiff(s) => {
                    s.palm.integrate(h);
                    if let Some(j) = &mut s.joint {
                        j.integrate(h);
                    }
                }
                Effector::None => {}
            }
        }
        self.object.integrate(h);
        self.check_failures(t, h, ramp);
    }

    /// [`substep`](Self::substep)'s second half in a world with supports: each contact's
    /// vertical load from its axis height against the object's (no weight shares, no start
    /// ramp), then the supports' reaction and friction and the object's vertical motion.
    fn substep_supported(&mut self, t: f64, h: f64) {
        if !self.object.gone {
            let (z, vz) = self.supports.as_ref().map_or((0.0, 0.0), |s| (s.z, s.vz));
            let mut carried = 0.0;
            for i in 0..self.contacts.len() {
                let (lift, rate) = self.effectors[i]
                    .lift()
                    .map_or((0.0, 0.0), |l| (l.height, l.rate));
                if self.cfg.robots[i].grasp == Grasp::Support {
                    // The fork under the board: vertical only, no in-plane force. The board
                    // sags onto it under the weight the grasps and the fork carried last
                    // substep (the bending model's lifted share).
                    let beam = match (&self.object.shape, self.support_point(i)) {
                        (Shape::Board(m), Some(a)) => {
                            m.at_support(self.supports.as_ref().map_or(0.0, |s| s.carried), a)
                        }
                        _ => None,
                    };
                    carried += self.contacts[i].support_from_below(
                        &self.cfg.contact,
                        beam,
                        lift,
                        rate,
                        z,
                        vz,
                    );
                    continue;
                }
                let palm = match &mut self.effectors[i] {
                    Effector::Active(a) => &mut a.palm,
                    Effector::Stiff(s) => &mut s.palm,
                    Effector::None => continue,
                };
                carried += self.contacts[i].compute_carrying(
                    palm,
                    &mut self.object,
                    &self.cfg.contact,
                    lift,
                    rate,
                    z,
                    vz,
                );
            }
            if let Some(s) = &mut self.supports {
                s.step(&mut self.object, carried, h);
            }
        }
        for e in &mut self.effectors {
            match e {
                Effector::Active(a) => a.palm.integrate(h),
                Effector::Stiff(s) => {
                    s.palm.integrate(h);
                    if let Some(j) = &mut s.joint {
                        j.integrate(h);
                    }
                }
                Effector::None => {}
            }
        }
        self.object.integrate(h);
        let carried = self.supports.as_ref().map_or(0.0, |s| {
            if self.object.weight > 0.0 {
                (s.carried / self.object.weight).clamp(0.0, 1.0)
            } else {
                0.0
            }
        });
        self.check_failures(t, h, carried);
    }

    /// The board's bending state with the weight lifted by fraction `ramp`; the compression is
    /// the mean normal force of the end contacts.
    fn evaluate_board(
        &self,
        ramp: f64,
    ) -> Option<(BoardState, Option<crate::failure::BoardBreak>)> {
        let Shape::Board(model) = &self.object.shape else {
            return None;
        };
        let (mut sum, mut count) = (0.0, 0usize);
        for c in self.contacts.iter().filter(|c| c.presses()) {
            sum += c.normal();
            count += 1;
        }
        let p = if count == 0 { 0.0 } else { sum / count as f64 };
        let mut support = None;
        for i in 0..self.contacts.len() {
            if let (Some(a), Effector::Stiff(s)) = (self.support_point(i), &self.effectors[i]) {
                // The support's displacement from the ends' line: without supports the ends
                // hold the board at the fork's rest height; with them the board's underside is
                // where the end grasps hold it (`z`), and the fork's top is its axis height.
                let delta = match (&s.lift, &self.supports) {
                    (Some(l), Some(sup)) => l.height - sup.z,
                    (Some(l), None) => l.height - l.cfg.rest_height,
                    (None, _) => 0.0,
                };
                support = Some((a, delta));
            }
        }
        Some(model.evaluate(self.object.weight * ramp, p, support))
    }

    /// Where robot `i`'s palm supports the board from below, if it is a stiff effector that
    /// presses on no face and its palm centre is under the board's footprint: the support's
    /// position from the board's `minus_x` end along its length (m).
    fn support_point(&self, i: usize) -> Option<f64> {
        let Shape::Board(model) = &self.object.shape else {
            return None;
        };
        let Effector::Stiff(s) = &self.effectors[i] else {
            return None;
        };
        if self.contacts[i].presses() {
            return None;
        }
        let local = self.object.to_local(s.palm.pos);
        let a = local[0] + 0.5 * model.length;
        (local[1].abs() <= 0.5 * model.width && a > 0.0 && a < model.length).then_some(a)
    }

    fn report(&mut self, time: f64, failure: Failure) {
        let ev = FailureEvent { time, failure };
        self.out.events.push(ev.clone());
        self.history.push(ev);
    }

    fn name(&self, i: usize) -> String {
        self.cfg.robots[i].name.clone()
    }

    /// Failures after a substep. `ramp`: the fraction of the weight the grasps carry (the
    /// start ramp without supports; their vertical loads over the weight with them).
    fn check_failures(&mut self, t: f64, h: f64, ramp: f64) {
        // Arm stroke ends (edge triggered, re-armed when the actuator leaves the end).
        for i in 0..self.effectors.len() {
            if let Effector::Active(a) = &self.effectors[i] {
                let ends = a.at_end;
                let pos = a.actuator;
                for j in 0..LIMBS {
                    if let Some(end) = ends[j]
                        && self.stroke[i][j] != Some(end)
                    {
                        let f = Failure::ArmStrokeEnd {
                            robot: i,
                            name: self.name(i),
                            actuator: j,
                            end,
                            position: pos[j],
                        };
                        self.report(t, f);
                    }
                    self.stroke[i][j] = ends[j];
                }
            }
        }
        if self.object.gone || self.object.is_wall() {
            return;
        }
        let c = self.cfg.contact.clone();
        let cos_max_tilt = self.cos_max_tilt;
        let mut drop: Option<(usize, DropCause)> = None;
        // With supports: a resting object is no grasp's to drop; one that rests on nothing
        // and that no grasp presses falls.
        let resting = self.supports.as_ref().map(|s| s.resting);
        if let Some(s) = &mut self.supports {
            // A fork under it carrying load holds it up as a pressing grasp does.
            let pressed = self
                .contacts
                .iter()
                .any(|ct| (ct.presses() && ct.normal() > 0.0) || (!ct.presses() && ct.fz > 0.0));
            let fell = s.track_fall(pressed, h, c.lost_time);
            if let Some(cause) = fell {
                drop = Some((self.last_holder, cause));
            }
        }
        for i in 0..self.contacts.len() {
            let ct = &mut self.contacts[i];
            if !ct.presses() {
                continue;
            }
            let n = ct.normal();
            if n > 0.0 {
                ct.established = true;
                ct.lost_for = 0.0;
                self.last_holder = i;
            } else if resting == Some(true) {
                // An open grasp beside a resting object.
                ct.established = false;
                ct.lost_for = 0.0;
            } else if ct.established || (resting.is_none() && ramp >= 1.0) {
                ct.lost_for += h;
            }
            if resting == Some(true) {
                // Slip on a resting object drops nothing; a lift starts counting afresh.
                ct.slip_t = 0.0;
                ct.slip_z = 0.0;
            }
            // Slipping out of a contact that no longer touches is a lost contact, not a
            // friction failure.
            let cause = if resting == Some(true) {
                None
            } else if ct.lost_for > c.lost_time || (n == 0.0 && ct.slip() > c.slip_limit) {
                Some(DropCause::ContactLost {
                    duration: ct.lost_for,
                })
            } else if n > 0.0 && ct.tilt_sc[1] < cos_max_tilt {
                Some(DropCause::Tilted {
                    angle: ct.tilt(),
                    limit: c.max_tilt,
                })
            } else if ct.slip() > c.slip_limit {
                Some(DropCause::Slipped {
                    slip: ct.slip(),
                    needed: ct.needed,
                    capacity: ct.capacity,
                })
            } else {
                None
            };
            let crushed = n > self.object.crush_limit && !self.crushed[i];
            if crushed {
                self.crushed[i] = true;
                let f = Failure::Crushed {
                    robot: i,
                    name: self.name(i),
                    normal_force: n,
                    limit: self.object.crush_limit,
                };
                self.report(t, f);
            }
            if drop.is_none()
                && let Some(cause) = cause
            {
                drop = Some((i, cause));
            }
        }
        if let Some((robot, cause)) = drop {
            let f = Failure::Dropped {
                robot,
                name: self.name(robot),
                cause,
            };
            self.report(t, f);
            self.release_object();
            return;
        }
        if let Some((state, brk)) = self.evaluate_board(ramp) {
            self.board = Some(state);
            if let Some(b) = brk {
                self.report(t, Failure::BoardBroken(b));
                self.release_object();
            }
        }
    }

    fn release_object(&mut self) {
        self.object.gone = true;
        self.object.vel = [0.0; 2];
        self.object.omega = 0.0;
        for c in &mut self.contacts {
            c.release();
        }
    }

    fn check_collisions(&mut self) {
        let n = self.platforms.len();
        let no = self.obstacles.len();
        if no == 0 {
            return;
        }
        let [os, oc] = self.object.sc;
        for j in 0..no {
            for b in 0..=n {
                let hit = if b < n {
                    let p = &self.platforms[b];
                    self.obstacles[j].overlaps_circle(
                        [p.pose[0], p.pose[1]],
                        self.cfg.robots[b].platform.footprint_radius,
                    )
                } else {
                    !self.object.is_wall()
                        && !self.object.gone
                        && match self.object.radius() {
                            Some(r) => self.obstacles[j].overlaps_circle(self.object.pos, r),
                            None => self.obstacles[j].overlaps_rect(
                                self.object.pos,
                                self.object.half,
                                os,
                                oc,
                            ),
                        }
                };
                let k = j * (n + 1) + b;
                if hit && !self.colliding[k] {
                    let (body, name) = if b < n {
                        (Body::Platform(b), self.name(b))
                    } else {
                        (Body::Object, "object".to_string())
                    };
                    self.report(
                        self.time,
                        Failure::Collision {
                            body,
                            name,
                            obstacle: j,
                        },
                    );
                }
                self.colliding[k] = hit;
            }
        }
    }

    fn sense(&mut self) {
        let now = self.time;
        for i in 0..self.platforms.len() {
            let rng = &mut self.range_rngs[i];
            if let Some(r) = &mut self.ranges[i] {
                r.maybe_scan(now, self.platforms[i].pose, &self.obstacles, rng);
            }
        }
    }

    /// Time and ground truth (cheap: copies and frame changes, no noise).
    fn fill_truth(&mut self) {
        let n = self.platforms.len();
        self.truth_fresh = true;
        let truth = &mut self.out.truth;
        truth.platforms.resize_with(n, PlatformTruth::default);
        truth.effectors.resize_with(n, EffectorTruth::default);
        truth.contacts.resize_with(n, ContactTruth::default);
        for i in 0..n {
            let p = &self.platforms[i];
            let et = &mut truth.effectors[i];
            let c = &self.contacts[i];
            match &self.effectors[i] {
                Effector::Active(a) => {
                    let f = a.frame(p);
                    et.palm_pose = a.palm.relative_pose(&f);
                    et.actuators = a.actuator;
                    et.deflections = a.deflection;
                    et.drives_holding = a.holding();
                    et.wrench = wrench_in(c.force_on_object, c.moment, &f);
                }
                Effector::Stiff(s) => {
                    et.palm_pose = s.deflection;
                    et.wrench = wrench_in(c.force_on_object, c.moment, &s.rest_frame(p));
                }
                Effector::None => *et = EffectorTruth::default(),
            }
            et.lift = self.effectors[i].lift().map(|l| l.height);
            // Without effector, the "palm" is the platform's centre and heading.
            et.palm_world = match self.effectors[i].palm() {
                Some(palm) => [
                    palm.pos[0],
                    palm.pos[1],
                    palm.psi + core::f64::consts::FRAC_PI_2,
                ],
                None => p.pose,
            };
            truth.platforms[i] = PlatformTruth {
                pose: p.pose,
                twist: p.twist,
                braking: p.braking,
            };
            truth.contacts[i] = if c.presses() {
                ContactTruth {
                    normal: c.normal(),
                    end_forces: c.ends,
                    tangential: c.ft,
                    vertical: c.fz,
                    weight_share: c.share,
                    moment: c.moment,
                    tilt: c.tilt(),
                    slip: c.slip(),
                    sliding: c.sliding,
                    edge: (c.ends[0] > 0.0) != (c.ends[1] > 0.0),
                }
            } else if matches!(self.effectors[i], Effector::None) {
                ContactTruth::default()
            } else if self.supports.is_some() {
                // A fork under the board in a world with supports: its spring's load.
                ContactTruth {
                    normal: c.fz,
                    weight_share: c.fz,
                    vertical: c.fz,
                    ..ContactTruth::default()
                }
            } else {
                let r = self.board.map(|b| b.centre_reaction).unwrap_or(0.0);
                ContactTruth {
                    normal: r,
                    weight_share: r,
                    vertical: r,
                    ..ContactTruth::default()
                }
            };
        }
        let o = &self.object;
        truth.object = ObjectTruth {
            pose: [o.pos[0], o.pos[1], o.phi],
            velocity: [o.vel[0], o.vel[1], o.omega],
            gone: o.gone,
            ..ObjectTruth::default()
        };
        if let Some(s) = &self.supports {
            let ob = &mut truth.object;
            ob.height = s.height();
            ob.vertical_velocity = s.vz;
            ob.support_force = s.reaction;
            ob.carried = s.carried;
            ob.support_friction = s.friction;
            ob.resting = s.resting;
            ob.support_under = s.under.is_some();
        } else {
            truth.object.carried = truth.contacts.iter().map(|c| c.vertical).sum();
        }
        truth.board = self.board;
    }

    /// Sensor outputs now, with their noise.
    fn fill_sensors(&mut self) {
        let n = self.platforms.len();
        self.out.sensors_time = self.time;
        self.sensors_fresh = true;
        self.out.robots.resize_with(n, RobotOutput::default);
        for i in 0..n {
            let p = &self.platforms[i];
            let rng = &mut self.sensor_rngs[i];
            let ro = &mut self.out.robots[i];
            ro.odometry = self.encoders[i].out;
            match &self.effectors[i] {
                Effector::Active(a) => {
                    let an = a.actuator_noise;
                    let dn = a.deflection_noise;
                    let mut s = ArmSensors::default();
                    for j in 0..LIMBS {
                        s.actuator_pos[j] = a.actuator[j] + noise(rng, an);
                        s.spring_deflection[j] = a.deflection[j] + noise(rng, dn);
                    }
                    ro.arm = Some(s);
                }
                Effector::Stiff(s) => {
                    let position = match &s.lift {
                        Some(l) => l.height,
                        None => s.joint.as_ref().map_or(s.deflection[2], |j| j.phi(p)),
                    } + noise(rng, s.joint_noise);
                    ro.joint = Some(JointSensors {
                        position,
                        deflection: s.deflection,
                    });
                }
                Effector::None => {}
            }
            ro.vertical = self.effectors[i].lift().map(|l| {
                let rng = &mut self.lift_rngs[i];
                let height = l.height + noise(rng, l.cfg.height_noise_std);
                VerticalSensors {
                    height,
                    load: self.contacts[i].fz + noise(rng, l.cfg.load_noise_std),
                }
            });
            if let Some(r) = &self.ranges[i] {
                match &mut ro.range {
                    // A scan's rays change only when a new scan is taken: copy them then
                    // (into the same buffer), otherwise only the flag.
                    Some(scan) => {
                        if scan.time != r.scan.time || scan.ranges.len() != r.scan.ranges.len() {
                            scan.time = r.scan.time;
                            scan.angle_min = r.scan.angle_min;
                            scan.angle_increment = r.scan.angle_increment;
                            scan.ranges.clone_from(&r.scan.ranges);
                        }
                        scan.fresh = r.scan.fresh;
                    }
                    None => ro.range = Some(r.scan.clone()),
                }
            }
        }
    }

    /// Mechanical energy: kinetic energy of palms and object plus the potential energy of limb
    /// springs, stiff-effector springs and contact springs (J). Platforms are velocity
    /// sources and not counted.
    pub fn energy(&self) -> f64 {
        let mut e = self.object.kinetic_energy();
        for ef in &self.effectors {
            e += match ef {
                Effector::Active(a) => a.palm.kinetic_energy() + a.spring_energy(),
                Effector::Stiff(s) => s.palm.kinetic_energy() + s.spring_energy(),
                Effector::None => 0.0,
            };
        }
        for c in &self.contacts {
            e += c.spring_energy(&self.cfg.contact);
        }
        e
    }

    /// A BLAKE3 hash of the complete dynamic state (every float's bits, the RNG positions),
    /// for bit-identical determinism checks.
    pub fn state_hash(&self) -> [u8; 32] {
        let mut h = blake3::Hasher::new();
        h.update(&self.time.to_bits().to_le_bytes());
        for i in 0..self.platforms.len() {
            self.platforms[i].hash_into(&mut h);
            self.encoders[i].hash_into(&mut h);
            match &self.effectors[i] {
                Effector::Active(a) => a.hash_into(&mut h),
                Effector::Stiff(s) => s.hash_into(&mut h),
                Effector::None => {}
            }
            self.contacts[i].hash_into(&mut h);
            for r in [&self.rngs[i], &self.range_rngs[i], &self.sensor_rngs[i]] {
                h.update(&r.get_word_pos().to_le_bytes());
            }
            // The axis sensors' stream draws only with noise configured (a stream that never
            // draws is no state, and worlds from before the axes hash as they did).
            if self.effectors[i]
                .lift()
                .is_some_and(|l| l.cfg.height_noise_std > 0.0 || l.cfg.load_noise_std > 0.0)
            {
                h.update(&self.lift_rngs[i].get_word_pos().to_le_bytes());
            }
            if self.supports.is_some() {
                self.contacts[i].hash_vertical_into(&mut h);
            }
            if let Some(r) = &self.ranges[i] {
                for v in &r.scan.ranges {
                    h.update(&v.to_bits().to_le_bytes());
                }
            }
        }
        self.object.hash_into(&mut h);
        if let Some(s) = &self.supports {
            s.hash_into(&mut h);
            // A fork under a board sags it by last substep's carried weight: state there.
            if self.cfg.robots.iter().any(|r| r.grasp == Grasp::Support) {
                h.update(&s.carried.to_bits().to_le_bytes());
            }
        }
        h.update(&(self.history.len() as u64).to_le_bytes());
        *h.finalize().as_bytes()
    }

    /// Place the object at `pose` at rest (for tests and scenario set-up before the first step).
    pub fn set_object_pose(&mut self, pose: [f64; 3]) {
        self.object.pos = [pose[0], pose[1]];
        self.object.phi = pose[2];
        self.object.sc = [pose[2].sin(), pose[2].cos()];
        self.object.sc_age = 0;
        self.object.vel = [0.0; 2];
        self.object.omega = 0.0;
        self.fill_truth();
    }

    /// Give the object a velocity `(vx, vy, omega)` (for stability tests).
    pub fn set_object_velocity(&mut self, v: [f64; 3]) {
        self.object.vel = [v[0], v[1]];
        self.object.omega = v[2];
    }

    /// Is the object config a board?
    pub fn has_board(&self) -> bool {
        matches!(self.cfg.object, Some(ObjectConfig::Board(_)))
    }
}

fn a_damping(a: &ActiveArm) -> f64 {
    a.limb_damping()
}

/// Per-DOF bounds of a palm on its limbs: linear `sum k / m`, rotational `sum k r^2 / I`.
fn palm_bounds(
    p: &crate::effector::PalmBody,
    k: f64,
    r2: impl Iterator<Item = f64> + Clone,
    limbs: f64,
    c: f64,
) -> (f64, f64) {
    let sum_r2: f64 = r2.sum();
    (
        (limbs * k / p.mass).max(k * sum_r2 / p.inertia),
        (limbs * c / p.mass).max(c * sum_r2 / p.inertia),
    )
}

fn noise(rng: &mut ChaCha8Rng, std: f64) -> f64 {
    if std > 0.0 {
        let n: f64 = StandardNormal.sample(rng);
        std * n
    } else {
        0.0
    }
}

/// Express a world force and moment in a platform-mounted frame.
fn wrench_in(f: V2, m: f64, frame: &crate::effector::Frame) -> [f64; 3] {
    let l = crate::math::rot_sc(-frame.s, frame.c, f);
    [l[0], l[1], m]
}

// The only unsafe code of the crate: a test-only counting allocator (forwarding to the
// system's), to prove the step loop allocation free.
#[cfg(test)]
#[allow(unsafe_code)]
mod tests {
    use super::*;
    use crate::paper;
    use std::alloc::{GlobalAlloc, Layout, System};
    use std::cell::Cell;

    /// Counts this thread's allocations (tests run in parallel threads).
    struct Counting;
    std::thread_local! {
        static ALLOCS: Cell<u64> = const { Cell::new(0) };
    }
    // SAFETY: forwards to the system allocator; only counts.
    unsafe impl GlobalAlloc for Counting {
        unsafe fn alloc(&self, l: Layout) -> *mut u8 {
            ALLOCS.with(|c| c.set(c.get() + 1));
            // SAFETY: same contract as the caller's.
            unsafe { System.alloc(l) }
        }
        unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
            // SAFETY: same contract as the caller's.
            unsafe { System.dealloc(p, l) }
        }
    }
    #[global_allocator]
    static GLOBAL: Counting = Counting;

    fn allocs() -> u64 {
        ALLOCS.with(Cell::get)
    }

    /// Three robots carrying the board, driven straight; B's arm squeezes a little.
    fn drive(w: &mut World, steps: usize, read_every: usize) -> Vec<[f64; 3]> {
        let dt = w.dt();
        let a = w.output().truth.effectors[1].actuators;
        let mut poses = Vec::with_capacity(steps);
        let mut inp = [RobotInput::default(); 3];
        for k in 0..steps {
            for (i, r) in inp.iter_mut().enumerate() {
                r.drive = Some(DriveCommand {
                    velocity: [0.2, 0.0, 0.0],
                    issued_at: w.time(),
                    timeout: None,
                    schedule: Default::default(),
                });
                r.arm = (i == 1).then_some(ArmCommand {
                    actuator_pos: [a[0] + 0.001, a[1] + 0.001, a[2]],
                });
            }
            w.step_physics(dt, &inp).expect("step");
            if read_every > 0 && k % read_every == 0 {
                w.read_sensors();
            }
            poses.push(w.read_truth().truth.object.pose);
        }
        poses
    }

    #[test]
    fn stepping_and_reading_never_allocate() {
        let mut w = World::new(paper::exp6(3)).expect("exp6");
        // Warm up (the first reads size the output buffers).
        drive(&mut w, 50, 1);
        let a = w.output().truth.effectors[1].actuators;
        let failures = w.failures().len();
        let mut inp = [RobotInput::default(); 3];
        let before = allocs();
        for k in 0..500 {
            for (i, r) in inp.iter_mut().enumerate() {
                r.drive = Some(DriveCommand {
                    velocity: [0.2, 0.0, 0.0],
                    issued_at: w.time(),
                    timeout: None,
                    schedule: Default::default(),
                });
                r.arm = (i == 1).then_some(ArmCommand {
                    actuator_pos: [a[0] + 0.001, a[1] + 0.001, a[2]],
                });
            }
            w.step_physics(w.dt(), &inp).expect("step");
            if k % 3 == 0 {
                w.read_truth();
                w.read_sensors();
            }
            w.step(w.dt(), &inp).expect("step");
        }
        let n = allocs() - before;
        // A failure report allocates its names; none may happen here.
        assert_eq!(w.failures().len(), failures, "{:?}", w.failures());
        assert_eq!(n, 0, "allocations in the step loop");
    }

    #[test]
    fn physics_does_not_depend_on_when_sensors_are_read() {
        let run = |read_every| {
            let mut w = World::new(paper::exp6(5)).expect("exp6");
            let poses = drive(&mut w, 800, read_every);
            (poses, w.output().truth.platforms.clone())
        };
        let (a, pa) = run(0);
        let (b, pb) = run(1);
        let (c, pc) = run(7);
        assert_eq!(a, b);
        assert_eq!(a, c);
        assert_eq!(pa, pb);
        assert_eq!(pa, pc);
        // The board really moved (the comparison is not between resting worlds).
        assert!(
            (a[799][0] - a[0][0]).abs() > 0.01,
            "{:?} -> {:?}",
            a[0],
            a[799]
        );
    }

    #[test]
    fn sensors_are_sampled_once_per_time_and_go_stale_after_a_physics_step() {
        let mut w = World::new(paper::exp6(9)).expect("exp6");
        let inp = [RobotInput::default(); 3];
        w.step_physics(w.dt(), &inp).expect("step");
        assert!(w.output().sensors_time < w.time());
        let first = w.read_sensors().robots.clone();
        assert_eq!(w.output().sensors_time, w.time());
        // Reading again at the same time repeats the same noisy values.
        assert_eq!(w.read_sensors().robots, first);
        w.step_physics(w.dt(), &inp).expect("step");
        assert_eq!(w.output().robots, first, "stale until read");
        let second = w.read_sensors().robots.clone();
        // New noise: B's arm readings change although nothing moved much.
        let (x, y) = (first[1].arm.unwrap(), second[1].arm.unwrap());
        assert_ne!(x.actuator_pos, y.actuator_pos);
    }
}
