//! One robot's runtime: everything between a robot's inputs and its outputs, once.
//!
//! `robotd`, `palanquin sim` and the in-memory team tests run this runtime around the
//! [`RobotCore`]; they differ only in their sources and sinks (sockets or the seeded bus, the
//! plant process or the in-process world), as copper-rs's simulation replaces only its source
//! and sink tasks. The rules that live here and nowhere else:
//!
//! - **What a tick reads.** The bus messages received since the last tick go to the core in
//!   arrival order, each at its receive time clamped into `[previous tick, this tick]`, so time
//!   never goes backwards for the core; then the newest odometry, the newest range scan (once,
//!   and only when this robot searches scans for obstacles) and the newest fresh arm state go
//!   to `core.tick`.
//! - **Stale inputs.** Before the first odometry the core is not ticked and nothing is driven
//!   (the motor controller's watchdog keeps the platform braked). Odometry older than
//!   [`RuntimeConfig::odometry_timeout_ns`] drives zero. An arm state older than
//!   [`RuntimeConfig::arm_state_timeout_ns`] is withheld from the core, which then stops the
//!   team.
//! - **Bus fan-out.** Every `bus_every`-th tick (the control rate over the bus rate) the core's
//!   bus messages go out with the epoch the core had before it was polled; a message addressed to
//!   a member reaches that member; a broadcast reaches the core's audience
//!   ([`RobotCore::bus_audience`]: the current roster, plus at the leader the robots asking to
//!   join or just released; every configured peer while this robot is in no task).
//! - **The robot clock** ([`RobotClock`]): a machine booted at another time with a drifting
//!   oscillator; one base, one formula, one inverse.
//! - **Exit at rest.** Once the core's part is over ([`RobotCore::finished`]) and the platform
//!   has been at rest (every odometry speed below [`AT_REST_SPEED`], or odometry stale: the
//!   runtime then drives zero) for `exit_after_stop_s`, the runtime says the robot may exit.
//!
//! Logic without IO: time and inputs are passed in, outputs returned; no clock, socket or sleep.

use crate::ahead::Ahead;
pub use crate::ahead::DriveAhead;
use crate::core::{Actions, RobotCore, Sensors};
use crate::detect::Scan;
use palanquin_formation::drive::BodyTwist;
use palanquin_formation::pose::Pose2;
use palanquin_proto::header::BROADCAST;
use palanquin_proto::message::{self as m, Message};
use palanquin_proto::receive::Accepted;

/// A platform whose every odometry speed is below this is at rest, m/s and rad/s.
pub const AT_REST_SPEED: f64 = 1e-3;

/// Odometry older than this drives zero unless configured otherwise, ns (ours: 20 control
/// periods at the default 100 Hz; under the DriveCmd watchdog's 250 ms).
pub const DEFAULT_ODOMETRY_TIMEOUT_NS: u64 = 200_000_000;
/// An arm state older than this is withheld unless configured otherwise, ns (10 of arm-fw's
/// 100 Hz reports).
pub const DEFAULT_ARM_STATE_TIMEOUT_NS: u64 = 100_000_000;

/// Every robot clock starts at this many ns plus its offset, so offsets down to minus this many
/// ns (31.7 years) are representable; time differences stay exact integers.
pub const CLOCK_BASE_NS: i64 = 1_000_000_000_000_000;

/// A robot's clock against a reference time base (the host's CLOCK_MONOTONIC in a daemon, the
/// simulation's time in `sim`): `local(t) = CLOCK_BASE_NS + offset + t * rate`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotClock {
    /// Offset from the reference, ns.
    pub offset_ns: i64,
    /// Rate against the reference: 1 + drift (drift as a fraction, ppm * 1e-6).
    pub rate: f64,
}

impl Default for RobotClock {
    fn default() -> Self {
        RobotClock {
            offset_ns: 0,
            rate: 1.0,
        }
    }
}

impl RobotClock {
    /// A clock `offset_s` ahead of the reference, running `drift` (fraction) fast.
    pub fn new(offset_s: f64, drift: f64) -> Self {
        RobotClock {
            offset_ns: (offset_s * 1e9) as i64,
            rate: 1.0 + drift,
        }
    }

    /// Whether this clock leaves the reference time base's readings unchanged but for the
    /// base (no offset, no drift): its times then compare directly with another such clock's.
    pub fn is_shared(&self) -> bool {
        self.offset_ns == 0 && self.rate == 1.0
    }

    /// This robot's time at reference time `t_ns`, ns.
    pub fn local(&self, t_ns: u64) -> u64 {
        (CLOCK_BASE_NS + self.offset_ns + (t_ns as f64 * self.rate) as i64) as u64
    }

    /// The reference time of this robot's time `local_ns`, s (the inverse of [`Self::local`]).
    pub fn reference_s(&self, local_ns: u64) -> f64 {
        ((local_ns as i64 - CLOCK_BASE_NS - self.offset_ns) as f64 / self.rate) * 1e-9
    }
}

/// The runtime's parameters (the daemon file's, or the scenario's in `sim`).
#[derive(Clone, Debug, PartialEq)]
pub struct RuntimeConfig {
    /// Control ticks per second, Hz.
    pub control_rate_hz: f64,
    /// Bus transmissions per second, Hz (at most the control rate).
    pub bus_rate_hz: f64,
    /// Odometry older than this drives zero, ns.
    pub odometry_timeout_ns: u64,
    /// An arm state older than this is withheld from the core, ns; `None`: no arm-fw.
    pub arm_state_timeout_ns: Option<u64>,
    /// Whether range scans are searched for obstacles.
    pub detects_obstacles: bool,
    /// After the robot's part is over and at rest this long, it may exit, s (< 0: never).
    pub exit_after_stop_s: f64,
    /// Every other member this robot can address on the bus.
    pub peers: Vec<u16>,
}

impl RuntimeConfig {
    /// Control ticks per bus transmission (at least 1).
    pub fn bus_every(&self) -> u64 {
        (self.control_rate_hz / self.bus_rate_hz).round().max(1.0) as u64
    }
}

/// A value with the time it was received (on this robot's clock) and its sample number.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stamped<T> {
    /// The value.
    pub value: T,
    /// Receive time, ns (this robot's clock).
    pub received_ns: u64,
    /// Sample number: a new sample has a new one.
    pub seq: u64,
}

impl<T> Stamped<T> {
    /// Age at `now`, ns (0 if received "after" now, as across threads).
    pub fn age_ns(&self, now: u64) -> u64 {
        now.saturating_sub(self.received_ns)
    }
}

/// The platform's odometry as the runtime reads it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Odometry {
    /// Dead-reckoned pose, odometry frame.
    pub pose: Pose2,
    /// Measured body twist (vx, vy, omega), m/s and rad/s.
    pub twist: [f64; 3],
}

/// The newest hardware values at a tick (latest-value semantics: no queue).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Inputs<'a> {
    /// The newest odometry, if any has arrived.
    pub odometry: Option<Stamped<Odometry>>,
    /// The newest range scan, if any (handed to the core once per sample).
    pub scan: Option<Stamped<&'a Scan>>,
    /// The arm-fw's newest state, if any.
    pub arm: Option<Stamped<m::ArmState>>,
    /// The lift axis's newest reading, if any.
    pub lift: Option<Stamped<m::LiftState>>,
}

/// Messages to send on the bus this tick.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BusOut {
    /// Seal every message with this epoch (the core's before it was polled).
    pub epoch: u32,
    /// Each message with its header's destination and the members it reaches.
    pub sends: Vec<BusSend>,
}

/// One message and where it goes.
#[derive(Clone, Debug, PartialEq)]
pub struct BusSend {
    /// The header's destination (a member id, or [`BROADCAST`]).
    pub dest: u16,
    /// The message.
    pub message: Message,
    /// The peers it reaches, in the configured order.
    pub to: Vec<u16>,
}

/// What one tick decided.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Tick {
    /// The platform command; `None` before the first odometry (send nothing: the watchdog
    /// brakes); zero while odometry is stale.
    pub drive: Option<BodyTwist>,
    /// Whether the odometry was fresh (false also before the first one).
    pub odometry_fresh: bool,
    /// How long the motor controller is to execute `drive` if nothing follows, ns: while
    /// tracking, until this robot's ride-through end (the instant it would stop itself), so a
    /// platform whose computer died stops when the team does; `None` otherwise (the
    /// controller's own timeout).
    pub drive_watchdog_ns: Option<u64>,
    /// What the motor controller is to drive if nothing follows: this robot's planned path
    /// through its ride-through and the team's stop ([`crate::ahead`]); empty while
    /// odometry is stale (the watchdog then brakes the zero command).
    pub drive_ahead: DriveAhead,
    /// The arm set point to send, if the core gave one.
    pub arm_setpoint: Option<m::ArmSetpoint>,
    /// The lift axis set point to send (m), if the core gave one.
    pub lift: Option<f64>,
    /// The bus messages of this tick, on bus ticks.
    pub bus: Option<BusOut>,
    /// Whether the robot may exit now (its part over, at rest for `exit_after_stop_s`).
    pub exit: bool,
}

/// The DriveCmd to the motor controller of a tick that drives (`None` before the first
/// odometry): its twist, its watchdog (the ride-through's end, at least `drive_timeout_ns`,
/// the plant link's shortest) and the planned twists ahead.
pub fn drive_cmd(tick: &Tick, drive_timeout_ns: u32) -> Option<m::DriveCmd> {
    let drive = tick.drive?;
    Some(m::DriveCmd {
        twist: m::Twist2 {
            vx: drive.vx as f32,
            vy: drive.vy as f32,
            omega: drive.omega as f32,
        },
        timeout_ns: tick.drive_watchdog_ns.map_or(drive_timeout_ns, |ns| {
            ns.clamp(u64::from(drive_timeout_ns), u64::from(u32::MAX)) as u32
        }),
        ahead_t0_ns: tick.drive_ahead.t0_ns,
        ahead_dt_ns: tick.drive_ahead.dt_ns,
        ahead: tick.drive_ahead.twists,
    })
}

/// One robot's runtime around its core.
#[derive(Debug)]
pub struct RobotRuntime {
    core: RobotCore,
    cfg: RuntimeConfig,
    bus_every: u64,
    ticks: u64,
    last_now: u64,
    last_scan_seq: Option<u64>,
    at_rest_since: Option<u64>,
    actions: Actions,
    pose: Pose2,
    ahead: Ahead,
}

impl RobotRuntime {
    /// A runtime around `core`.
    pub fn new(core: RobotCore, cfg: RuntimeConfig) -> Self {
        RobotRuntime {
            bus_every: cfg.bus_every(),
            core,
            cfg,
            ticks: 0,
            last_now: 0,
            last_scan_seq: None,
            at_rest_since: None,
            actions: Actions::default(),
            pose: Pose2::default(),
            ahead: Ahead::default(),
        }
    }

    /// The core.
    pub fn core(&self) -> &RobotCore {
        &self.core
    }

    /// The core, to change (a leave request, an operator's command).
    pub fn core_mut(&mut self) -> &mut RobotCore {
        &mut self.core
    }

    /// The configuration.
    pub fn config(&self) -> &RuntimeConfig {
        &self.cfg
    }

    /// The newest actions; the reference point Q is held from the last tick that tracked,
    /// while waiting or braking.
    pub fn actions(&self) -> &Actions {
        &self.actions
    }

    /// The odometry pose of the newest tick.
    pub fn pose(&self) -> Pose2 {
        self.pose
    }

    /// Ticks so far (including those before the first odometry).
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// One control tick at `now` (this robot's clock): `messages` are the bus messages received
    /// since the last tick, in arrival order.
    pub fn tick(
        &mut self,
        now: u64,
        inputs: &Inputs<'_>,
        messages: impl IntoIterator<Item = Accepted>,
    ) -> Tick {
        let now = now.max(self.last_now);
        for a in messages {
            let t = a.received_ns.clamp(self.last_now, now);
            self.core.on_message(t, &a);
        }
        self.last_now = now;
        let index = self.ticks;
        self.ticks += 1;
        let Some(odo) = inputs.odometry else {
            return Tick::default();
        };
        let odometry_fresh = odo.age_ns(now) <= self.cfg.odometry_timeout_ns;
        let pose = odo.value.pose;
        self.pose = pose;
        let scan = match inputs.scan {
            Some(s) if self.cfg.detects_obstacles && self.last_scan_seq != Some(s.seq) => {
                self.last_scan_seq = Some(s.seq);
                Some(s.value.clone())
            }
            _ => None,
        };
        let arm = match (self.cfg.arm_state_timeout_ns, inputs.arm) {
            (Some(timeout), Some(s)) if s.age_ns(now) <= timeout => Some(s.value),
            _ => None,
        };
        let mut actions = self.core.tick(
            now,
            &Sensors {
                odometry: pose,
                arm,
                scan,
                // A lift reading as old as stale odometry is no reading (same link).
                lift: inputs
                    .lift
                    .filter(|l| l.age_ns(now) <= self.cfg.odometry_timeout_ns)
                    .map(|l| l.value),
            },
        );
        if self.core.follower().mode() != palanquin_follower::Mode::Tracking {
            // Hold the last reference while waiting or braking (telemetry and the record).
            actions.q_ref = self.actions.q_ref;
        }
        self.actions = actions;
        let drive = if odometry_fresh {
            actions.drive
        } else {
            BodyTwist::default()
        };
        let bus = index
            .is_multiple_of(self.bus_every)
            .then(|| self.poll_bus(now, &pose));
        let drive_watchdog_ns = self
            .core
            .follower()
            .ride_through_end()
            .filter(|_| odometry_fresh)
            .map(|end| end.saturating_sub(now));
        let drive_ahead = if odometry_fresh {
            self.ahead.at(now, self.core.follower())
        } else {
            DriveAhead::default()
        };
        Tick {
            drive: Some(drive),
            odometry_fresh,
            drive_watchdog_ns,
            drive_ahead,
            arm_setpoint: actions.arm_setpoint,
            lift: actions.lift,
            bus,
            exit: self.exit_due(now, &odo.value, odometry_fresh),
        }
    }

    /// The bus messages of a bus tick, fanned out by destination and audience.
    fn poll_bus(&mut self, now: u64, pose: &Pose2) -> BusOut {
        let epoch = self.core.epoch();
        let audience = self.core.bus_audience();
        let peers = &self.cfg.peers;
        let sends = self
            .core
            .poll_bus(now, pose)
            .into_iter()
            .map(|(dest, message)| {
                let to = peers
                    .iter()
                    .copied()
                    .filter(|&id| match &audience {
                        _ if dest == id => true,
                        Some(ids) => dest == BROADCAST && ids.contains(&id),
                        None => dest == BROADCAST,
                    })
                    .collect();
                BusSend { dest, message, to }
            })
            .collect();
        BusOut { epoch, sends }
    }

    /// Whether the robot may exit: its part over and at rest for `exit_after_stop_s`.
    fn exit_due(&mut self, now: u64, odo: &Odometry, fresh: bool) -> bool {
        if !self.core.finished() || self.cfg.exit_after_stop_s < 0.0 {
            return false;
        }
        // Stale odometry (the plant unreachable) counts as at rest: the runtime drives zero and
        // the motor watchdog brakes well inside the linger time.
        let at_rest = !fresh || odo.twist.iter().all(|v| v.abs() < AT_REST_SPEED);
        if !at_rest {
            self.at_rest_since = None;
            return false;
        }
        let since = *self.at_rest_since.get_or_insert(now);
        now.saturating_sub(since) as f64 * 1e-9 >= self.cfg.exit_after_stop_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_clock_inverts_with_offset_and_drift() {
        for (offset_s, drift) in [(0.0, 0.0), (-5.0, 30e-6), (1234.5, -80e-6)] {
            let c = RobotClock::new(offset_s, drift);
            for t_s in [0.0, 1.0, 3600.0] {
                let back = c.reference_s(c.local((t_s * 1e9) as u64));
                assert!(
                    (back - t_s).abs() < 1e-6,
                    "{offset_s} {drift} {t_s}: {back}"
                );
            }
        }
        assert!(RobotClock::default().is_shared());
        assert!(!RobotClock::new(0.0, 1e-6).is_shared());
    }

    #[test]
    fn a_clock_runs_at_its_rate() {
        let c = RobotClock::new(0.0, 100e-6);
        let d = c.local(10_000_000_000) - c.local(0);
        assert_eq!(d, 10_001_000_000);
    }
}
