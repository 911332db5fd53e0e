//! Velocity-controlled mobile platforms: differential drive (TRC Labmate) and omnidirectional
//! (Nomad XR4000), with speed and acceleration limits, a first-order lag of the velocity loop,
//! and a motor controller that plays the sender's drive schedule between commands and stops
//! the platform when the newest command is older than its watchdog time: a command carries
//! the body twists its computer plans along its path (through the ride-through and the team's
//! stop, [`DriveSchedule`]); the motor controller follows them, plus the command's own feedback
//! until its own watchdog timeout, faded out over as long again (nobody measures the errors it
//! corrects any more). A command's watchdog time starts the team's time-scaling s(t) = 1 - t / T
//! (`watchdog_stop_s`). So a platform whose computer died drives on along its planned path and comes to rest
//! on it as the team's own stop does. A command without a schedule is held, then scaled by
//! s(t), its curvature kept.
//!
//! A platform is kinematic: its drive's velocity loop is assumed to reject the arm's reaction
//! forces (a 100+ kg base against tens of newtons), so the arm does not push it around.
//! Body twist `(vx, vy, omega)`: x forward, y left; a differential drive has `vy = 0` and
//! ignores a commanded `vy`. Pose integration is the exact SE(2) exponential of the twist
//! (unicycle `x' = v cos theta`, PAPER.md eq. 9, for the differential drive).
//!
//! Actuation goes through the wheels: command -> limits and lag (the *drive twist*, what the
//! velocity loop realises on its encoders) -> wheel speeds by the nominal inverse kinematics
//! -> the *true* body twist by the true wheel radii, the true wheelbase / base radius and the
//! random slip (the private `wheels` module) -> pose integration. So encoder errors make the ground
//! truth drift away from the commanded motion, which the odometry keeps reporting. Example,
//! diff drive with wheelbase `b`, right and left radius errors `e_r`, `e_l`, straight command
//! `v`: the platform really turns at `(v / b) (e_r - e_l)` and moves at
//! `v (1 + (e_l + e_r) / 2)`, a circle of curvature `(e_r - e_l) / (b (1 + (e_l + e_r) / 2))`
//! whatever the speed profile, so its lateral drift grows quadratically with the distance.
//! With every error zero the drive twist is executed exactly (bit for bit).

use rand::Rng;

use crate::config::PlatformConfig;
use crate::math::{advance_sc, integrate_twist_sc};
use crate::wheels::Wheels;

/// Samples a drive schedule holds at most (the wire's `MAX_DRIVE_AHEAD`).
pub const DRIVE_SCHEDULE_LEN: usize = 32;

/// What the platform's computer plans to command next, should it fall silent: body twists
/// `(vx, vy, omega)` at `t0 + k dt` after the command's issue (linear between samples), the
/// path it is on through its ride-through and the team's stop to rest.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DriveSchedule {
    /// Time of `twists[0]` after the command's issue, s (at most 0).
    pub t0: f64,
    /// Spacing, s (> 0).
    pub dt: f64,
    /// Samples in use.
    pub len: usize,
    /// The samples.
    pub twists: [[f64; 3]; DRIVE_SCHEDULE_LEN],
}

impl DriveSchedule {
    /// No schedule: the command alone (held, then scaled to rest, its curvature kept).
    pub const NONE: DriveSchedule = DriveSchedule {
        t0: 0.0,
        dt: 1.0,
        len: 0,
        twists: [[0.0; 3]; DRIVE_SCHEDULE_LEN],
    };

    /// From samples (at most [`DRIVE_SCHEDULE_LEN`] are kept) `t0` and `dt` s apart.
    pub fn new(t0: f64, dt: f64, samples: impl IntoIterator<Item = [f64; 3]>) -> Self {
        let mut s = DriveSchedule {
            t0,
            dt,
            ..DriveSchedule::NONE
        };
        for (slot, v) in s.twists.iter_mut().zip(samples) {
            *slot = v;
            s.len += 1;
        }
        s
    }

    /// From the wire's units: `t0_ns` and `dt_ns` in ns, twists in f32 (a DriveCmd's `ahead`).
    pub fn from_wire(t0_ns: i32, dt_ns: u32, twists: impl IntoIterator<Item = [f32; 3]>) -> Self {
        DriveSchedule::new(
            f64::from(t0_ns) * 1e-9,
            f64::from(dt_ns) * 1e-9,
            twists.into_iter().map(|t| t.map(f64::from)),
        )
    }

    /// The planned twist `e` s after the command, with the watchdog's speed factor `sigma`
    /// (1 until the watchdog time): interpolated inside the schedule, the last sample scaled
    /// by `sigma` after it, zero without one.
    fn at(&self, e: f64, sigma: f64) -> [f64; 3] {
        if self.len == 0 || self.dt.is_nan() || self.dt <= 0.0 {
            return [0.0; 3];
        }
        let u = ((e - self.t0) / self.dt).max(0.0);
        let j = u.floor() as usize;
        if j + 1 >= self.len {
            return self.twists[self.len - 1].map(|v| v * sigma);
        }
        let f = u - j as f64;
        let (a, b) = (self.twists[j], self.twists[j + 1]);
        [0, 1, 2].map(|k| a[k] + (b[k] - a[k]) * f)
    }
}

impl Default for DriveSchedule {
    fn default() -> Self {
        DriveSchedule::NONE
    }
}

/// A drive command: body-frame velocities and the plant time it was issued (for the watchdog).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DriveCommand {
    /// `(vx, vy, omega)` (m/s, m/s, rad/s), body frame (x forward, y left).
    pub velocity: [f64; 3],
    /// Time the command was issued, on the plant's clock (s).
    pub issued_at: f64,
    /// How long the motor controller executes it before its watchdog stops the platform, s
    /// (the sender's ride-through: until the instant the team would stop if this platform's
    /// computer said nothing more), never shorter than the platform's `watchdog_timeout`;
    /// `None`: that timeout.
    pub timeout: Option<f64>,
    /// The sender's plan should no newer command arrive ([`DriveSchedule::NONE`]: none).
    pub schedule: DriveSchedule,
}

impl DriveCommand {
    /// The target twist `e` s after issue, at watchdog speed factor `sigma` (1 until the
    /// watchdog time), on a platform whose own watchdog timeout is `own` s. Without a schedule:
    /// the command times `sigma`, exactly. With one: the schedule, plus what the command adds
    /// to it now (its feedback on errors nobody measures any more once its computer is silent),
    /// faded out linearly over the `own` s after the platform's own timeout.
    fn target(&self, e: f64, sigma: f64, own: f64) -> [f64; 3] {
        if self.schedule.len == 0 {
            return self.velocity.map(|v| v * sigma);
        }
        let fade = if e <= own {
            1.0
        } else {
            (1.0 - (e - own) / own.max(1e-3)).clamp(0.0, 1.0)
        };
        let now = self.schedule.at(e, sigma);
        let base = self.schedule.at(0.0, 1.0);
        [0, 1, 2].map(|k| now[k] + (self.velocity[k] - base[k]) * fade.min(sigma))
    }
}

/// Runtime state of one platform.
#[derive(Clone, Debug)]
pub(crate) struct Platform {
    speed_limit: [f64; 3],
    accel_limit: [f64; 3],
    lag: f64,
    timeout: f64,
    /// The watchdog's stop duration, s (see [`PlatformConfig::watchdog_stop_s`]).
    stop_s: f64,
    pub(crate) pose: [f64; 3],
    /// Body twist the velocity loop realises on the wheel encoders (limited, lagged command).
    pub(crate) drive_twist: [f64; 3],
    /// Body twist actually executed over the ground (true wheel geometry and slip).
    pub(crate) twist: [f64; 3],
    wheels: Wheels,
    last: Option<DriveCommand>,
    pub(crate) braking: bool,
    /// sin and cos of `pose[2]`, kept current.
    pub(crate) sc: [f64; 2],
    /// Updates of `sc` since its last exact evaluation ([`advance_sc`]).
    sc_age: u32,
    /// `(dt, 1 - exp(-dt / lag))` of the last step, to skip the exp for a fixed dt.
    alpha: (f64, f64),
}

impl Platform {
    pub(crate) fn new(cfg: &PlatformConfig, pose: [f64; 3]) -> Self {
        let omni = cfg.drive.is_omni();
        Platform {
            speed_limit: [
                cfg.max_speed,
                if omni { cfg.max_speed } else { 0.0 },
                cfg.max_yaw_rate,
            ],
            accel_limit: [
                cfg.max_accel,
                if omni { cfg.max_accel } else { 0.0 },
                cfg.max_yaw_accel,
            ],
            lag: cfg.lag_time_constant,
            timeout: cfg.watchdog_timeout,
            stop_s: cfg.watchdog_stop_s,
            pose,
            drive_twist: [0.0; 3],
            twist: [0.0; 3],
            wheels: Wheels::new(cfg),
            last: None,
            braking: true,
            sc: [pose[2].sin(), pose[2].cos()],
            sc_age: 0,
            alpha: (f64::NAN, 1.0),
        }
    }

    /// Latest-value semantics: keep the newest command by issue time.
    pub(crate) fn command(&mut self, cmd: DriveCommand) {
        match self.last {
            Some(l) if l.issued_at > cmd.issued_at => {}
            _ => self.last = Some(cmd),
        }
    }

    /// Advance by `dt` at plant time `now` (the end of the step); `rng` draws the wheel slip.
    /// Returns the drive twist (what the wheel encoders see).
    pub(crate) fn step<R: Rng>(&mut self, now: f64, dt: f64, rng: &mut R) -> [f64; 3] {
        let timeout = |c: &DriveCommand| c.timeout.map_or(self.timeout, |t| t.max(self.timeout));
        // Past its watchdog time the command fades with the team's time-scaling from then,
        // sigma = 1 - (e - timeout) / T, and its schedule (if any) carries the path and the
        // team's stop; a platform without a stop duration brakes at its limits.
        let target = self.last.and_then(|c| {
            let e = now - c.issued_at;
            let over = e - timeout(&c);
            let sigma = if over <= 0.0 {
                1.0
            } else if self.stop_s > 0.0 {
                (1.0 - over / self.stop_s).clamp(0.0, 1.0)
            } else {
                return None;
            };
            Some(c.target(e, sigma, self.timeout))
        });
        self.braking = self.last.is_none_or(|c| now - c.issued_at > timeout(&c));
        // Fraction of the remaining error a first-order lag removes in dt (exact for a step).
        if self.alpha.0 != dt {
            self.alpha = (
                dt,
                if self.lag > 0.0 {
                    1.0 - (-dt / self.lag).exp()
                } else {
                    1.0
                },
            );
        }
        let alpha = self.alpha.1;
        for k in 0..3 {
            let lim = self.speed_limit[k];
            let dv_max = self.accel_limit[k] * dt;
            let v = self.drive_twist[k];
            let change = match target {
                Some(target) => ((target[k].clamp(-lim, lim) - v) * alpha).clamp(-dv_max, dv_max),
                // Never commanded, or stale without a stop duration: brake at the limit,
                // never overshooting zero.
                None => (-v).clamp(-dv_max, dv_max),
            };
            self.drive_twist[k] = (v + change).clamp(-lim, lim);
        }
        self.twist = self.wheels.execute(self.drive_twist, rng);
        self.pose = integrate_twist_sc(self.pose, self.sc[0], self.sc[1], self.twist, dt);
        // Incremental rotation by this step's turn (exact sin_cos every SC_RESYNC updates):
        // two libm calls per platform and step were a tenth of the plant's cost.
        advance_sc(
            &mut self.sc,
            &mut self.sc_age,
            self.twist[2] * dt,
            self.pose[2],
        );
        self.drive_twist
    }

    /// World-frame linear velocity of the platform reference point.
    pub(crate) fn world_velocity(&self) -> [f64; 2] {
        crate::math::rot_sc(self.sc[0], self.sc[1], [self.twist[0], self.twist[1]])
    }

    pub(crate) fn hash_into(&self, h: &mut blake3::Hasher) {
        for v in self.pose.iter().chain(&self.twist).chain(&self.drive_twist) {
            h.update(&v.to_bits().to_le_bytes());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::PlatformConfig;
    use proptest::prelude::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn rng() -> ChaCha8Rng {
        ChaCha8Rng::seed_from_u64(3)
    }

    fn cmd(v: [f64; 3], t: f64) -> DriveCommand {
        DriveCommand {
            velocity: v,
            issued_at: t,
            timeout: None,
            schedule: Default::default(),
        }
    }

    #[test]
    fn reaches_the_commanded_speed_and_the_watchdog_stops_with_the_common_scaling() {
        let cfg = PlatformConfig::labmate();
        let mut p = Platform::new(&cfg, [0.0; 3]);
        let mut r = rng();
        let dt = 1e-3;
        let mut t = 0.0;
        for _ in 0..3000 {
            t += dt;
            p.command(cmd([0.4, 0.0, 0.2], t));
            p.step(t, dt, &mut r);
        }
        assert!(
            (p.twist[0] - 0.4).abs() < 1e-6 && (p.twist[2] - 0.2).abs() < 1e-6,
            "{:?}",
            p.twist
        );
        // Stop sending: after the timeout the watchdog scales the last command by
        // s = 1 - t / T: the curvature (omega / v) stays the command's, the speed falls at
        // 0.4 / T, within the limits, and the platform is at rest T (plus the lag) later.
        let stale_from = t;
        let mut at_rest = None;
        let mut prev = p.twist[0];
        for _ in 0..4000 {
            t += dt;
            p.step(t, dt, &mut r);
            let e = t - stale_from;
            if e > cfg.watchdog_timeout + dt {
                assert!(p.braking);
                let decel = (prev - p.twist[0]) / dt;
                assert!(decel <= cfg.max_accel * (1.0 + 1e-9), "decel {decel}");
                if p.twist[0] > 0.02 {
                    let curvature = p.twist[2] / p.twist[0];
                    assert!(
                        (curvature - 0.5).abs() < 0.02,
                        "curvature {curvature} at {e}"
                    );
                }
            }
            if e > cfg.watchdog_timeout + 0.3 && e < cfg.watchdog_timeout + 1.5 {
                // Half way through the 2 s stop the speed is near half (the lag trails 0.1 s).
                let s = 1.0 - (e - cfg.watchdog_timeout) / cfg.watchdog_stop_s;
                assert!((p.twist[0] - 0.4 * s).abs() < 0.03, "{} at {e}", p.twist[0]);
            }
            prev = p.twist[0];
            if at_rest.is_none() && p.twist.iter().all(|v| v.abs() < 1e-3) {
                at_rest = Some(e);
            }
        }
        let s = at_rest.expect("the watchdog never stopped the platform");
        let end = cfg.watchdog_timeout + cfg.watchdog_stop_s;
        assert!(s > end - 0.1 && s < end + 0.6, "at rest after {s} s");
    }

    #[test]
    fn a_command_carries_its_own_watchdog_time_never_shorter_than_the_platforms() {
        let cfg = PlatformConfig::labmate();
        let dt = 1e-3;
        // When the scaled stop begins after the last command at t = 0, for a command timeout.
        let stop_begins = |timeout: Option<f64>| {
            let mut p = Platform::new(&cfg, [0.0; 3]);
            let mut r = rng();
            let mut t = -2.0;
            while t < 0.0 {
                t += dt;
                p.command(DriveCommand {
                    velocity: [0.3, 0.0, 0.0],
                    issued_at: t,
                    timeout,
                    schedule: DriveSchedule::NONE,
                });
                p.step(t, dt, &mut r);
            }
            let last = t;
            while !p.braking {
                t += dt;
                p.step(t, dt, &mut r);
                assert!(t < 10.0, "never braked");
            }
            // Still at full speed when its watchdog fires: it drove on the command until then.
            assert!((p.twist[0] - 0.3).abs() < 1e-3, "{:?}", p.twist);
            t - last
        };
        let own = stop_begins(None);
        assert!((own - cfg.watchdog_timeout).abs() < 2.0 * dt, "{own}");
        let ride = stop_begins(Some(1.7));
        assert!((ride - 1.7).abs() < 2.0 * dt, "{ride}");
        let short = stop_begins(Some(0.01));
        assert!((short - cfg.watchdog_timeout).abs() < 2.0 * dt, "{short}");
    }

    #[test]
    fn a_diff_drive_never_moves_sideways() {
        let mut p = Platform::new(&PlatformConfig::labmate(), [0.0; 3]);
        let mut r = rng();
        for i in 0..500 {
            let t = i as f64 * 1e-3;
            p.command(cmd([0.3, 0.5, 0.0], t));
            p.step(t, 1e-3, &mut r);
        }
        assert_eq!(p.twist[1], 0.0);
        assert!(p.pose[1].abs() < 1e-12);
    }

    proptest! {
        #[test]
        fn limits_are_never_exceeded(
            cmds in proptest::collection::vec((-5.0f64..5.0, -5.0f64..5.0, -5.0f64..5.0, 0u8..4), 1..200),
            omni in any::<bool>(),
        ) {
            let cfg = if omni { PlatformConfig::xr4000() } else { PlatformConfig::labmate() };
            let mut p = Platform::new(&cfg, [0.0; 3]);
            let mut r = rng();
            let dt = 1e-3;
            let mut t = 0.0;
            let lim = [cfg.max_speed, if omni { cfg.max_speed } else { 0.0 }, cfg.max_yaw_rate];
            let acc = [cfg.max_accel, if omni { cfg.max_accel } else { 0.0 }, cfg.max_yaw_accel];
            for (vx, vy, w, skip) in cmds {
                for _ in 0..20 {
                    t += dt;
                    // Some commands are withheld so the watchdog also gets exercised.
                    if skip != 0 { p.command(cmd([vx, vy, w], t)); }
                    let before = p.drive_twist;
                    p.step(t, dt, &mut r);
                    for k in 0..3 {
                        prop_assert!(p.drive_twist[k].abs() <= lim[k] + 1e-12);
                        prop_assert!((p.drive_twist[k] - before[k]).abs() <= acc[k] * dt * (1.0 + 1e-9) + 1e-15);
                    }
                }
            }
        }
    }
}
