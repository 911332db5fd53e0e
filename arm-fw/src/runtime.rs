//! The arm firmware's runtime: every decision between the arm-fw's inputs and its outputs,
//! written once for the `arm-fw` daemon, `palanquin sim` and the tests. Like the controller it
//! owns, it has no IO and no clock (`no_std`): the shell passes each tick's time, the `dt` to
//! step with, and the newest sensors and set point it holds with their receive times; the
//! runtime answers with the actuator command to send and, when due, the status to report.
//!
//! What it guarantees, per [`ArmRuntime::tick`] (each tested in `tests/runtime.rs`):
//! - **before the first set point**: the controller is given [`ArmSetpoint::passive`] (the arm
//!   holds its actuators and reports);
//! - **robotd silent** (the set point is older than `setpoint_timeout_ns`): the controller is
//!   given [`hold_squeeze`] of that set point: its squeeze under force control, passive stays
//!   passive. The status carries `setpoint_timeout`; when a fresh set point arrives it is in
//!   force again from that tick;
//! - **plant silent** (no sensors, or older than `plant_timeout_ns`): the controller is not
//!   stepped on stale data and the last command is sent again unchanged (none before the first
//!   step: there is nothing safe to invent). The status carries `plant_silent` and repeats the
//!   last report. With [`StepDt::SinceLastStep`], the first step after the gap is given the whole
//!   gap as `dt`, so the controller's `max_dt` check holds the actuators once more instead of
//!   integrating over the gap;
//! - **a status every `state_every` ticks**, from the first tick on, whatever the peers do;
//! - otherwise the controller is stepped with exactly the `dt`, sensors and set point given: a
//!   shell that always passes fresh inputs gets [`ArmController::step`]'s outputs bit for bit.
//!
//! Times are nanoseconds on the shell's clock; an input stamped in the future has age 0.

use crate::controller::{ArmCommand, ArmController, ArmReport};
use crate::flags::ArmFlags;
use crate::geometry::{ArmGeometry, Pose};
use crate::plausibility::ArmSensors;
use crate::setpoint::{ArmSetpoint, hold_squeeze};

/// The runtime's timing (the daemon derives it from its configuration file, see
/// [`from_rates`](Self::from_rates)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmRuntimeConfig {
    /// Nominal loop period (s): the first step's `dt` under [`StepDt::SinceLastStep`].
    pub period_s: f64,
    /// Sensors older than this (ns) mean the plant is silent.
    pub plant_timeout_ns: u64,
    /// A set point older than this (ns) means robotd is silent.
    pub setpoint_timeout_ns: u64,
    /// A status is due every this many ticks (0 counts as 1).
    pub state_every: u64,
}

impl ArmRuntimeConfig {
    /// From the loop rate and the status rate (Hz) and the two timeouts (s): the status every
    /// `round(loop / state)` ticks (at least every tick), timeouts truncated to whole ns.
    pub fn from_rates(
        loop_rate_hz: f64,
        state_rate_hz: f64,
        plant_timeout_s: f64,
        setpoint_timeout_s: f64,
    ) -> Self {
        ArmRuntimeConfig {
            period_s: 1.0 / loop_rate_hz,
            plant_timeout_ns: (plant_timeout_s * 1e9) as u64,
            setpoint_timeout_ns: (setpoint_timeout_s * 1e9) as u64,
            state_every: libm::round(loop_rate_hz / state_rate_hz).max(1.0) as u64,
        }
    }
}

impl Default for ArmRuntimeConfig {
    /// The daemon's defaults: 500 Hz loop, status at 100 Hz, plant timeout 0.05 s (25 sensor
    /// periods), set point timeout 0.1 s (ten robotd periods).
    fn default() -> Self {
        Self::from_rates(500.0, 100.0, 0.05, 0.1)
    }
}

/// A value with the time (ns, the shell's clock) it was received.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Received<T> {
    /// The value.
    pub value: T,
    /// When it was received.
    pub received_ns: u64,
}

impl<T> Received<T> {
    /// `value` received at `received_ns`.
    pub fn new(value: T, received_ns: u64) -> Self {
        Received { value, received_ns }
    }
    /// Age at `now_ns` (0 if stamped in the future).
    pub fn age_ns(&self, now_ns: u64) -> u64 {
        now_ns.saturating_sub(self.received_ns)
    }
}

/// The `dt` the controller steps with. A shell uses one of the two for its whole life.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StepDt {
    /// This `dt` (s), as given: a simulator's fixed schedule.
    Given(f64),
    /// From the loop's wake time (ns): the time since the wake of the last tick that stepped
    /// the controller; one nominal period for the first step. Plant silence therefore shows as
    /// one long `dt` when the sensors return.
    SinceLastStep(u64),
}

/// One tick's inputs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmInputs {
    /// The tick's time (ns): ages are measured against it.
    pub now_ns: u64,
    /// The `dt` to step with.
    pub dt: StepDt,
    /// The newest sensor readings received from the plant, if any ever were.
    pub sensors: Option<Received<ArmSensors>>,
    /// The newest set point received from robotd, if any ever was.
    pub setpoint: Option<Received<ArmSetpoint>>,
}

/// What the arm reports to its robotd (the wire's `ArmState`, see `wire::status_to_wire`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmStatus {
    /// The controller's newest report (pose, wrench, mode, flags); `None` before its first step.
    pub report: Option<ArmReport>,
    /// The arm's home pose, reported as its pose before the first step.
    pub home: Pose,
    /// This tick's sensors were missing or too old: the actuators hold the last command.
    pub plant_silent: bool,
    /// This tick's set point was too old: its squeeze is held under force control.
    pub setpoint_timeout: bool,
}

/// What one tick decided.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmTick {
    /// The actuator command to send to the plant: this tick's, or the last one again while the
    /// plant is silent; `None` until the controller has stepped once.
    pub command: Option<ArmCommand>,
    /// The controller's report of this tick; `None` when it was not stepped.
    pub report: Option<ArmReport>,
    /// The status to report to robotd, when one is due this tick.
    pub status: Option<ArmStatus>,
    /// The set point the controller was given (or would have been, if it had stepped).
    pub setpoint: ArmSetpoint,
    /// The controller was not stepped: the sensors were missing or too old.
    pub plant_silent: bool,
    /// The set point had timed out (never before the first one).
    pub setpoint_timeout: bool,
}

/// Cycle counters, for the daemon's summary.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ArmCounters {
    /// Ticks that stepped the controller (fresh sensors).
    pub steps: u64,
    /// Ticks held because the plant was silent.
    pub plant_silent_cycles: u64,
    /// Ticks run with a timed-out set point.
    pub setpoint_timeout_cycles: u64,
    /// Steps the controller ended in its safe hold.
    pub safe_hold_cycles: u64,
}

/// The arm firmware's runtime: the controller, the last command and report, the counters.
#[derive(Clone, Debug)]
pub struct ArmRuntime {
    controller: ArmController,
    config: ArmRuntimeConfig,
    ticks: u64,
    last_step_ns: Option<u64>,
    last_command: Option<ArmCommand>,
    last_report: Option<ArmReport>,
    counters: ArmCounters,
}

impl ArmRuntime {
    /// A runtime around `controller` (normally fresh: passive, never stepped).
    pub fn new(controller: ArmController, config: ArmRuntimeConfig) -> Self {
        ArmRuntime {
            controller,
            config,
            ticks: 0,
            last_step_ns: None,
            last_command: None,
            last_report: None,
            counters: ArmCounters::default(),
        }
    }

    /// One tick: decide the set point, step the controller if the sensors are fresh, say what to
    /// send and whether a status is due (see the module docs for the rules).
    pub fn tick(&mut self, inputs: &ArmInputs) -> ArmTick {
        let now = inputs.now_ns;
        let cfg = self.config;
        let geometry: ArmGeometry = *self.controller.geometry();
        let setpoint_timeout = inputs
            .setpoint
            .is_some_and(|s| s.age_ns(now) > cfg.setpoint_timeout_ns);
        let setpoint = match &inputs.setpoint {
            None => ArmSetpoint::passive(&geometry),
            Some(s) if setpoint_timeout => hold_squeeze(&s.value),
            Some(s) => s.value,
        };
        let fresh = inputs
            .sensors
            .as_ref()
            .filter(|s| s.age_ns(now) <= cfg.plant_timeout_ns);
        let plant_silent = fresh.is_none();
        let mut stepped = None;
        if let Some(s) = fresh {
            let dt = match inputs.dt {
                StepDt::Given(dt) => dt,
                StepDt::SinceLastStep(woke_ns) => {
                    let dt = self
                        .last_step_ns
                        .map_or(cfg.period_s, |t| woke_ns.saturating_sub(t) as f64 * 1e-9);
                    self.last_step_ns = Some(woke_ns);
                    dt
                }
            };
            let (cmd, report) = self.controller.step(dt, &s.value, &setpoint);
            self.last_command = Some(cmd);
            self.last_report = Some(report);
            stepped = Some(report);
        }
        let status = self
            .ticks
            .is_multiple_of(cfg.state_every.max(1))
            .then_some(ArmStatus {
                report: self.last_report,
                home: geometry.home,
                plant_silent,
                setpoint_timeout,
            });
        self.ticks += 1;
        let c = &mut self.counters;
        c.steps += u64::from(!plant_silent);
        c.plant_silent_cycles += u64::from(plant_silent);
        c.setpoint_timeout_cycles += u64::from(setpoint_timeout);
        c.safe_hold_cycles +=
            u64::from(stepped.is_some_and(|r| r.flags.contains(ArmFlags::SAFE_HOLD)));
        ArmTick {
            command: self.last_command,
            report: stepped,
            status,
            setpoint,
            plant_silent,
            setpoint_timeout,
        }
    }

    /// The controller's newest report (`None` before its first step).
    pub fn last_report(&self) -> Option<&ArmReport> {
        self.last_report.as_ref()
    }
    /// The newest actuator command (`None` before the first step).
    pub fn last_command(&self) -> Option<ArmCommand> {
        self.last_command
    }
    /// The counters so far.
    pub fn counters(&self) -> ArmCounters {
        self.counters
    }
    /// Ticks so far.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }
    /// The controller (its set point in force, trim, geometry).
    pub fn controller(&self) -> &ArmController {
        &self.controller
    }
    /// The timing.
    pub fn config(&self) -> &ArmRuntimeConfig {
        &self.config
    }
}
