//! The arm controller: one call per control cycle, time passed in as `dt`.
//!
//! **Physics conventions** (shared with the plant):
//! - limb length `l_i = actuator_pos_i + spring_free_length + spring_deflection_i`;
//! - limb force `tau_i = -spring_k * spring_deflection_i` (compression positive: a compressed
//!   spring pushes the palm out along the limb);
//! - wrench `(Fx, Fy, Mz)` applied **by the palm on the object**, in the arm frame (x right,
//!   y forward), moment about the palm origin; the palm is light, so quasi-statically that
//!   wrench equals `J^T tau`.
//!
//! **One cycle** ([`ArmController::step`]):
//! 1. accept the setpoint if it validates (else keep the last accepted one, flag it);
//! 2. refuse a bad `dt` and implausible sensors (safe hold);
//! 3. low-pass the limb lengths and limb forces; forward kinematics from the last pose gives
//!    `x`, `J^T tau` the wrench estimate;
//! 4. mode law, giving desired limb forces `tau_d` (see [`ArmMode`]):
//!    - stiffness: `f_d = f_preload + K (x0 - x)` (eq. 1), `tau_d = J^-T f_d`;
//!    - force: `tau_d = J^-T f_des`;
//!    - passive: actuators hold where they were when the mode was entered (the last command,
//!      or the measured positions if there was none); the law only monitors and reports;
//! 5. actuator target `a_i = l_i - spring_free_length + (tau_d_i + trim_i) / spring_k`: the
//!    position that makes spring `i` carry `tau_d_i` at the present limb length. `trim` is a
//!    limb-force integral of `tau_d - tau` (gains `ki_force`, `ki_stiffness`), clamped to
//!    `max_trim` and frozen while the output is limited in the direction it would push
//!    (anti-windup);
//! 6. clamp to the soft stroke limits, then rate-limit to `max_speed * dt` from the last
//!    command; finally clamp to the hard stroke;
//! 7. flags from the measured actuator positions (near limit, at stroke end).
//!
//! **Safe output.** On a bad `dt`, implausible sensors, an FK failure or a singular Jacobian
//! the command is the last valid command (before any command: each actuator's measured
//! position clamped to the stroke, or mid-stroke if that reading is not finite), the integrator is frozen and
//! the report repeats the last valid pose and wrench with `SAFE_HOLD` and the reason flagged.
//! After sensor or FK faults the filters restart from the next plausible sample.

use crate::config::{ArmControlConfig, ConfigError};
use crate::filter::LowPass3;
use crate::flags::ArmFlags;
use crate::geometry::{ArmGeometry, LIMBS, Pose};
use crate::kinematics::{FkError, forward_kinematics_with_jacobian, wrap_angle};
use crate::plausibility::{SensorFault, check_sensors};
use crate::setpoint::{ArmMode, ArmSetpoint, SetpointError};
use crate::statics::{StaticsError, limb_forces_from_wrench, wrench_from_limb_forces};
use core::fmt;

pub use crate::plausibility::ArmSensors;

/// Actuator position setpoints (m) for the three ball screws.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmCommand {
    /// Position setpoint of each actuator (m), inside the stroke.
    pub actuator_pos: [f64; LIMBS],
}

/// Why a cycle ended in the safe hold.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ArmFault {
    /// `dt` (s) was not finite, not positive, or above `max_dt`.
    BadDt {
        /// The value given.
        dt: f64,
    },
    /// A sensor reading was implausible.
    Sensor(SensorFault),
    /// Forward kinematics failed.
    Kinematics(FkError),
    /// Limb forces could not be computed from the desired wrench.
    Statics(StaticsError),
}

impl fmt::Display for ArmFault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ArmFault::BadDt { dt } => write!(f, "control step dt = {dt} s is not usable"),
            ArmFault::Sensor(e) => e.fmt(f),
            ArmFault::Kinematics(e) => e.fmt(f),
            ArmFault::Statics(e) => e.fmt(f),
        }
    }
}

impl core::error::Error for ArmFault {}

/// What the arm reports each cycle (to its robotd: the look-ahead controller's `x_a, y_a,
/// theta_a`, and the grasp force).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmReport {
    /// Measured palm pose `(x_a, y_a, theta_a)` in the arm frame (in a hold: the last valid
    /// one, or home before any).
    pub pose: Pose,
    /// Wrench estimate `J^T tau` from the filtered spring deflections (N, N, N m).
    pub wrench: [f64; 3],
    /// The mode in force (of the last accepted setpoint).
    pub mode: ArmMode,
    /// Status and fault flags.
    pub flags: ArmFlags,
    /// The wrench the mode law asked for this cycle (`None` in passive mode and in a hold).
    pub desired_wrench: Option<[f64; 3]>,
    /// Filtered measured limb forces (N, compression positive).
    pub limb_forces: [f64; LIMBS],
    /// Why the output is the safe hold, if it is.
    pub fault: Option<ArmFault>,
    /// Why this cycle's setpoint was rejected, if it was.
    pub setpoint_error: Option<SetpointError>,
}

/// The arm's control core. Plain state, no IO: feed it `dt` and sensor readings.
#[derive(Clone, Debug)]
pub struct ArmController {
    geometry: ArmGeometry,
    config: ArmControlConfig,
    setpoint: Option<ArmSetpoint>,
    lengths: LowPass3,
    forces: LowPass3,
    pose: Pose,
    wrench: [f64; 3],
    limb_forces: [f64; LIMBS],
    last_command: Option<[f64; LIMBS]>,
    trim: [f64; LIMBS],
    passive_hold: Option<[f64; LIMBS]>,
}

impl ArmController {
    /// A controller for `geometry` tuned by `config`. Until a valid setpoint arrives it is
    /// passive.
    ///
    /// # Panics
    /// If `config` or `geometry` is invalid (a programming error; use
    /// [`try_new`](Self::try_new) for values read from files).
    pub fn new(geometry: ArmGeometry, config: ArmControlConfig) -> Self {
        match Self::try_new(geometry, config) {
            Ok(c) => c,
            Err(e) => panic!("ArmController::new: {e}"),
        }
    }

    /// Like [`new`](Self::new), returning the first invalid value instead of panicking.
    pub fn try_new(geometry: ArmGeometry, config: ArmControlConfig) -> Result<Self, ConfigError> {
        config.validate(&geometry)?;
        Ok(ArmController {
            geometry,
            config,
            setpoint: None,
            lengths: LowPass3::new(config.pose_filter_hz),
            forces: LowPass3::new(config.force_filter_hz),
            pose: geometry.home,
            wrench: [0.0; 3],
            limb_forces: [0.0; LIMBS],
            last_command: None,
            trim: [0.0; LIMBS],
            passive_hold: None,
        })
    }

    /// The arm geometry.
    pub fn geometry(&self) -> &ArmGeometry {
        &self.geometry
    }
    /// The tuning.
    pub fn config(&self) -> &ArmControlConfig {
        &self.config
    }
    /// The setpoint in force, if one was ever accepted.
    pub fn setpoint(&self) -> Option<&ArmSetpoint> {
        self.setpoint.as_ref()
    }
    /// The mode in force.
    pub fn mode(&self) -> ArmMode {
        self.setpoint.map_or(ArmMode::Passive, |s| s.mode)
    }
    /// Each limb's integral force trim (N).
    pub fn trim(&self) -> [f64; LIMBS] {
        self.trim
    }
    /// The last command sent, if any.
    pub fn last_command(&self) -> Option<[f64; LIMBS]> {
        self.last_command
    }

    /// One control cycle: `dt` (s) since the previous one, this cycle's sensor readings and
    /// setpoint. Never panics; every output is finite.
    pub fn step(
        &mut self,
        dt: f64,
        sensors: &ArmSensors,
        sp: &ArmSetpoint,
    ) -> (ArmCommand, ArmReport) {
        let mut flags = ArmFlags::empty();
        let setpoint_error = self.accept_setpoint(sp, sensors);
        if setpoint_error.is_some() {
            flags |= ArmFlags::SETPOINT_REJECTED;
        }
        let mode = self.mode();

        if !(dt.is_finite() && dt > 0.0 && dt <= self.config.max_dt) {
            return self.hold(
                sensors,
                flags | ArmFlags::BAD_DT,
                ArmFault::BadDt { dt },
                setpoint_error,
            );
        }
        if let Err(e) = check_sensors(&self.geometry, &self.config, sensors) {
            self.reset_filters();
            return self.hold(
                sensors,
                flags | ArmFlags::SENSORS_IMPLAUSIBLE,
                ArmFault::Sensor(e),
                setpoint_error,
            );
        }

        let g = self.geometry;
        let k = g.spring_k;
        let raw_l: [f64; LIMBS] = core::array::from_fn(|i| {
            sensors.actuator_pos[i] + g.spring_free_length + sensors.spring_deflection[i]
        });
        let raw_tau: [f64; LIMBS] = core::array::from_fn(|i| -k * sensors.spring_deflection[i]);
        let l = self.lengths.update(&raw_l, dt);
        let tau = self.forces.update(&raw_tau, dt);

        let (pose, j) = match forward_kinematics_with_jacobian(&g, &l, &self.pose, &self.config.fk)
        {
            Ok((sol, j)) => (sol.pose, j),
            Err(e) => {
                self.reset_filters();
                let mut f = flags | ArmFlags::FK_FAILED;
                if matches!(e, FkError::OutOfWorkspace { .. }) {
                    // Lengths that match no pose near home: the sensors disagree with the
                    // geometry.
                    f |= ArmFlags::SENSORS_IMPLAUSIBLE;
                }
                return self.hold(sensors, f, ArmFault::Kinematics(e), setpoint_error);
            }
        };
        let wrench = wrench_from_limb_forces(&j, &tau);

        let sp = self.setpoint.unwrap_or_else(|| ArmSetpoint::passive(&g));
        let (target, desired_wrench, tau_d) = match mode {
            ArmMode::Passive => {
                let hold = self.passive_hold.unwrap_or(sensors.actuator_pos);
                self.passive_hold = Some(hold);
                (hold, None, None)
            }
            ArmMode::Stiffness | ArmMode::Force => {
                let f_d = if mode == ArmMode::Stiffness {
                    stiffness_law(&sp, &pose)
                } else {
                    sp.f_des
                };
                let fk = &self.config.fk;
                let tau_d =
                    match limb_forces_from_wrench(&j, &f_d, fk.length_scale, fk.max_condition) {
                        Ok(t) => t,
                        Err(e) => {
                            return self.hold(
                                sensors,
                                flags | ArmFlags::SINGULAR,
                                ArmFault::Statics(e),
                                setpoint_error,
                            );
                        }
                    };
                let target: [f64; LIMBS] = core::array::from_fn(|i| {
                    l[i] - g.spring_free_length + (tau_d[i] + self.trim[i]) / k
                });
                (target, Some(f_d), Some(tau_d))
            }
        };

        // Limits: soft stroke, then speed from the last command, then the hard stroke.
        let lo = g.stroke[0] + self.config.soft_limit_margin;
        let hi = g.stroke[1] - self.config.soft_limit_margin;
        let prev = self.last_command.unwrap_or(sensors.actuator_pos);
        let max_step = g.max_speed * dt;
        let mut cmd = [0.0; LIMBS];
        let mut limited = [0.0_f64; LIMBS]; // sign of (target - cmd) where a limit acted
        for i in 0..LIMBS {
            let clamped = target[i].clamp(lo, hi);
            if clamped != target[i] {
                flags |= ArmFlags::STROKE_LIMITED;
            }
            let delta = clamped - prev[i];
            let stepped = prev[i] + delta.clamp(-max_step, max_step);
            if delta.abs() > max_step {
                flags |= ArmFlags::SPEED_LIMITED;
            }
            cmd[i] = stepped.clamp(g.stroke[0], g.stroke[1]);
            let gap = target[i] - cmd[i];
            if gap != 0.0 {
                limited[i] = gap.signum();
            }
        }

        if let Some(tau_d) = tau_d {
            let ki = if mode == ArmMode::Force {
                self.config.ki_force
            } else {
                self.config.ki_stiffness
            };
            if ki > 0.0 {
                for i in 0..LIMBS {
                    let err = tau_d[i] - tau[i];
                    // Positive trim raises the target; freeze while the output is held back
                    // in the direction the integral would push it further.
                    if limited[i] != 0.0 && err.signum() == limited[i] {
                        flags |= ArmFlags::INTEGRATOR_LIMITED;
                        continue;
                    }
                    let t = self.trim[i] + ki * err * dt;
                    let c = t.clamp(-self.config.max_trim, self.config.max_trim);
                    if c != t {
                        flags |= ArmFlags::INTEGRATOR_LIMITED;
                    }
                    self.trim[i] = c;
                }
            }
        }

        flags |= self.position_flags(&sensors.actuator_pos);
        if flags.intersects(
            ArmFlags::STROKE_LIMITED | ArmFlags::SPEED_LIMITED | ArmFlags::INTEGRATOR_LIMITED,
        ) {
            flags |= ArmFlags::SATURATED;
        }

        self.pose = pose;
        self.wrench = wrench;
        self.limb_forces = tau;
        self.last_command = Some(cmd);
        (
            ArmCommand { actuator_pos: cmd },
            ArmReport {
                pose,
                wrench,
                mode,
                flags,
                desired_wrench,
                limb_forces: tau,
                fault: None,
                setpoint_error,
            },
        )
    }

    /// Validates and adopts `sp` if it differs from the setpoint in force. Returns the
    /// rejection reason, if any.
    fn accept_setpoint(&mut self, sp: &ArmSetpoint, sensors: &ArmSensors) -> Option<SetpointError> {
        if self.setpoint.as_ref() == Some(sp) {
            return None;
        }
        if let Err(e) = sp.validate(&self.geometry, &self.config) {
            return Some(e);
        }
        let old_mode = self.mode();
        self.setpoint = Some(*sp);
        if sp.mode != old_mode {
            // A new law starts with a clean integrator (the rate limiter keeps the output
            // continuous).
            self.trim = [0.0; LIMBS];
        }
        if sp.mode == ArmMode::Passive {
            if old_mode != ArmMode::Passive || self.passive_hold.is_none() {
                self.passive_hold = Some(self.hold_positions(sensors));
            }
        } else {
            self.passive_hold = None;
        }
        None
    }

    /// Where to hold: the last command; before any, each finite measured position (clamped to
    /// the stroke), else mid-stroke.
    fn hold_positions(&self, sensors: &ArmSensors) -> [f64; LIMBS] {
        if let Some(c) = self.last_command {
            return c;
        }
        let g = &self.geometry;
        core::array::from_fn(|i| {
            let a = sensors.actuator_pos[i];
            if a.is_finite() {
                a.clamp(g.stroke[0], g.stroke[1])
            } else {
                g.mid_stroke()
            }
        })
    }

    fn reset_filters(&mut self) {
        self.lengths.reset();
        self.forces.reset();
    }

    fn position_flags(&self, a: &[f64; LIMBS]) -> ArmFlags {
        let g = &self.geometry;
        let c = &self.config;
        let mut flags = ArmFlags::empty();
        let lo = g.stroke[0] + c.soft_limit_margin + c.at_limit_tolerance;
        let hi = g.stroke[1] - c.soft_limit_margin - c.at_limit_tolerance;
        for &ai in a {
            if ai <= g.stroke[0] + c.near_limit_margin || ai >= g.stroke[1] - c.near_limit_margin {
                flags |= ArmFlags::NEAR_LIMIT;
            }
            if ai <= lo || ai >= hi {
                flags |= ArmFlags::AT_STROKE_END;
            }
        }
        flags
    }

    fn hold(
        &mut self,
        sensors: &ArmSensors,
        flags: ArmFlags,
        fault: ArmFault,
        setpoint_error: Option<SetpointError>,
    ) -> (ArmCommand, ArmReport) {
        let cmd = self.hold_positions(sensors);
        self.last_command = Some(cmd);
        let mut flags = flags | ArmFlags::SAFE_HOLD;
        // Position flags only from readings that are themselves finite.
        if sensors.actuator_pos.iter().all(|a| a.is_finite()) {
            flags |= self.position_flags(&sensors.actuator_pos);
        }
        (
            ArmCommand { actuator_pos: cmd },
            ArmReport {
                pose: self.pose,
                wrench: self.wrench,
                mode: self.mode(),
                flags,
                desired_wrench: None,
                limb_forces: self.limb_forces,
                fault: Some(fault),
                setpoint_error,
            },
        )
    }
}

/// Eq. (1): `f = f_preload + K (x0 - x)`, the angle difference wrapped to `[-pi, pi]`.
pub fn stiffness_law(sp: &ArmSetpoint, x: &Pose) -> [f64; 3] {
    let dx = [
        sp.x0[0] - x[0],
        sp.x0[1] - x[1],
        wrap_angle(sp.x0[2] - x[2]),
    ];
    core::array::from_fn(|r| {
        sp.preload[r]
            + sp.stiffness[r][0] * dx[0]
            + sp.stiffness[r][1] * dx[1]
            + sp.stiffness[r][2] * dx[2]
    })
}
