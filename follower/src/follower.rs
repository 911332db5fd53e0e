//! The follower state machine.

use palanquin_formation::drive::{
    BodyTwist, LookAhead, diff_drive_body, look_ahead_body, omni_track,
};
use palanquin_formation::member::{Offset, member_point, member_state};
use palanquin_formation::pose::{Pose2, arm_to_body, rotate, wrap_angle};
use palanquin_formation::trajectory::{Coverage, State, Trajectory};
use serde::{Deserialize, Serialize};

/// How the member's platform moves.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlatformKind {
    /// Differential drive: tracks its arm's home point (off-axle point).
    Diff,
    /// Omnidirectional: tracks its nominal pose.
    Omni,
}

/// What a differential drive's reference is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DiffReference {
    /// The tracked point (the arm's home) is a rigid point of the formation: for the member
    /// that holds the object rigidly in heading (the compliant arm's line contact), whose axle
    /// the formation's turning centre lies on.
    #[default]
    RigidPoint,
    /// The axle centre follows its rigid formation point with the heading of that point's
    /// velocity (a unicycle can follow any smooth point trajectory that way): for a member
    /// whose heading is free under the object (a passive revolute joint, or no grasp).
    AxleTangent,
}

/// Follower parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FollowerConfig {
    /// Platform kind.
    pub platform: PlatformKind,
    /// Nominal pose relative to the leader's frame.
    pub offset: Offset,
    /// Look-ahead controller (differential drive with the compliant arm). `home` also defines
    /// the tracked point of a differential drive when the look-ahead is disabled.
    pub look_ahead: LookAhead,
    /// The reference of a differential drive.
    #[serde(default)]
    pub diff_reference: DiffReference,
    /// Position gain of the omnidirectional pose tracker, 1/s.
    pub omni_kp: f64,
    /// Heading gain of the omnidirectional pose tracker, 1/s.
    pub omni_ktheta: f64,
    /// Odometry feedback gain on a differential drive's tracked point, 1/s. Zero for a
    /// follower that carries the compliant arm (the paper's follower uses feed-forward plus
    /// look-ahead only: the arm measures what matters); positive for a leader, which has only
    /// its odometry to hold it on the plan.
    #[serde(default)]
    pub odom_kp: f64,
    /// Speed limit of the platform, m/s.
    pub v_max: f64,
    /// Angular velocity limit, rad/s.
    pub omega_max: f64,
    /// Deceleration of a controlled stop, m/s^2.
    pub stop_decel: f64,
    /// Angular deceleration of a controlled stop, rad/s^2.
    pub stop_alpha: f64,
    /// A plan older than this is flagged stale, ns.
    pub stale_after_ns: u64,
    /// Time constant of the platform's velocity loop, s: the drive reaches a commanded
    /// velocity with this first-order lag, so the feed-forward commands the reference's
    /// velocity this far ahead (exact compensation of a first-order lag on a smooth reference).
    /// Positions are still compared at the present.
    #[serde(default)]
    pub velocity_lag_s: f64,
}

/// Measurements for one step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FollowerInput {
    /// Odometry pose in the follower's own odometry frame.
    pub odometry: Pose2,
    /// Measured arm effector pose in the arm frame `[x_a, y_a, theta_a]` (None: no compliant
    /// arm or no reading).
    pub arm: Option<[f64; 3]>,
}

/// What the follower is doing.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// No plan yet: standing still.
    Waiting,
    /// Tracking a plan that covers the present.
    Tracking,
    /// Braking to a stop (horizon exhausted or told to stop).
    Stopping,
    /// At rest after a stop.
    Stopped,
}

/// Something the robot shell must act on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Event {
    /// The plan horizon ran out: the follower is stopping and the team must be told.
    HorizonExhausted,
}

/// Output of one step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FollowerOutput {
    /// Body-frame velocity command (saturated).
    pub drive: BodyTwist,
    /// The feed-forward part alone (the paper's "ideal" velocities).
    pub feed_forward: BodyTwist,
    /// The reference point Q's reference position in the plan frame (home point, or nominal
    /// pose for an omnidirectional platform).
    pub q_ref: [f64; 2],
    /// The plan is older than the staleness threshold.
    pub plan_stale: bool,
    /// Age of the plan in use, ns (0 without a plan).
    pub plan_age_ns: u64,
    /// Event raised this step.
    pub event: Option<Event>,
}

/// Heading and turn rate of a point's velocity; `fallback` when it is (almost) at rest.
fn tangent(p: &palanquin_formation::member::PointMotion, fallback: f64) -> (f64, f64) {
    let v2 = p.vel[0] * p.vel[0] + p.vel[1] * p.vel[1];
    if v2 < 1e-6 {
        return (fallback, 0.0);
    }
    (
        p.vel[1].atan2(p.vel[0]),
        (p.vel[0] * p.acc[1] - p.vel[1] * p.acc[0]) / v2,
    )
}

/// The follower core.
#[derive(Clone, Debug)]
pub struct Follower {
    config: FollowerConfig,
    plan: Option<(Trajectory, u32, u64)>,
    mode: Mode,
    /// Plan frame <- odometry frame, fixed when the first plan is taken.
    odom_to_plan: Option<Pose2>,
    last: BodyTwist,
    last_t: Option<u64>,
}

impl Follower {
    /// A follower waiting for its first plan.
    pub fn new(config: FollowerConfig) -> Self {
        Follower {
            config,
            plan: None,
            mode: Mode::Waiting,
            odom_to_plan: None,
            last: BodyTwist::default(),
            last_t: None,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &FollowerConfig {
        &self.config
    }

    /// Replaces the configuration's formation offset (a new task).
    pub fn set_offset(&mut self, offset: Offset) {
        self.config.offset = offset;
    }

    /// Sets the odometry feedback gain of a differential drive (see [`FollowerConfig::odom_kp`]).
    pub fn set_odom_kp(&mut self, kp: f64) {
        self.config.odom_kp = kp;
    }

    /// Enables or disables the look-ahead correction.
    pub fn set_look_ahead(&mut self, enabled: bool) {
        self.config.look_ahead.enabled = enabled;
    }

    /// Current mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Id of the plan in use.
    pub fn plan_id(&self) -> Option<u32> {
        self.plan.as_ref().map(|p| p.1)
    }

    /// The plan in use (times on this robot's clock).
    pub fn plan(&self) -> Option<&Trajectory> {
        self.plan.as_ref().map(|p| &p.0)
    }

    /// Alignment of the odometry frame with the plan frame, once known.
    pub fn odom_to_plan(&self) -> Option<Pose2> {
        self.odom_to_plan
    }

    /// Bumpless transfer: re-aligns the odometry frame so that the pose `odometry` reads now is
    /// the member's nominal pose at `now_ns`. A member that steered by its arm (look-ahead) has
    /// odometry that drifted from the plan; before it starts to track the plan with odometry
    /// feedback (as a new leader) this keeps it from jumping toward the stale estimate.
    pub fn realign(&mut self, now_ns: u64, odometry: &Pose2) {
        if let Some((nominal, _)) = self.nominal(now_ns) {
            self.odom_to_plan = Some(nominal.compose(&odometry.inverse()));
        }
    }

    /// Sets the alignment explicitly (e.g. after a handover, from the previous role's estimate).
    pub fn set_odom_to_plan(&mut self, t: Pose2) {
        self.odom_to_plan = Some(t);
    }

    /// A plan arrived (times converted to this robot's clock by the caller). Older plans than the
    /// one held (by first-sample time) are ignored: latest-value semantics.
    pub fn on_plan(&mut self, now_ns: u64, plan: Trajectory, plan_id: u32) {
        if let Some((held, _, _)) = &self.plan
            && plan.t0_ns < held.t0_ns
        {
            return;
        }
        self.plan = Some((plan, plan_id, now_ns));
        if self.mode == Mode::Waiting {
            self.mode = Mode::Tracking;
        }
    }

    /// Stop on the team's request (a `Stop` from anyone): brake to rest and stay there.
    pub fn stop(&mut self) {
        if self.mode != Mode::Stopped {
            self.mode = Mode::Stopping;
        }
    }

    /// The member's nominal pose in the plan frame at `t` per the held plan.
    pub fn nominal(&self, t_ns: u64) -> Option<(Pose2, State)> {
        let (plan, _, _) = self.plan.as_ref()?;
        let (frame, _) = plan.at(t_ns)?;
        Some((member_state(&frame, &self.config.offset).0, frame))
    }

    /// One control step at `now_ns`.
    pub fn step(&mut self, now_ns: u64, input: &FollowerInput) -> FollowerOutput {
        let dt = self
            .last_t
            .map_or(0.0, |t| now_ns.saturating_sub(t) as f64 * 1e-9);
        self.last_t = Some(now_ns);
        let mut out = FollowerOutput::default();
        if let Some((_, _, received)) = &self.plan {
            out.plan_age_ns = now_ns.saturating_sub(*received);
            out.plan_stale = out.plan_age_ns > self.config.stale_after_ns;
        }
        match self.mode {
            Mode::Waiting | Mode::Stopped => {
                self.last = BodyTwist::default();
                out.drive = self.last;
                return out;
            }
            Mode::Stopping => {
                out.drive = self.brake(dt);
                return out;
            }
            Mode::Tracking => {}
        }
        let Some((plan, _, _)) = &self.plan else {
            return out;
        };
        let Some((frame, coverage)) = plan.at(now_ns) else {
            return out;
        };
        if coverage == Coverage::After {
            self.mode = Mode::Stopping;
            out.event = Some(Event::HorizonExhausted);
            out.drive = self.brake(dt);
            return out;
        }
        let c = &self.config;
        // The reference a velocity lag ahead, for the feed-forward velocities.
        let ahead = plan
            .at(now_ns + (c.velocity_lag_s.max(0.0) * 1e9) as u64)
            .map_or(frame, |(f, _)| f);
        // Align the odometry frame with the plan frame the first time: the member starts at
        // its nominal place in the formation.
        let (nominal, _, _) = member_state(&frame, &c.offset);
        let align = *self
            .odom_to_plan
            .get_or_insert_with(|| nominal.compose(&input.odometry.inverse()));
        let est = align.compose(&input.odometry);
        let (ff, cmd) = match c.platform {
            PlatformKind::Omni => {
                let (pose, motion, _) = member_state(&frame, &c.offset);
                let (_, ff_motion, omega) = member_state(&ahead, &c.offset);
                out.q_ref = motion.pos;
                let ff = omni_track(&est, &est, ff_motion.vel, omega, 0.0, 0.0);
                (
                    ff,
                    omni_track(&est, &pose, ff_motion.vel, omega, c.omni_kp, c.omni_ktheta),
                )
            }
            PlatformKind::Diff if c.diff_reference == DiffReference::AxleTangent => {
                let h = arm_to_body(c.look_ahead.home[0], c.look_ahead.home[1]);
                let nominal_heading = member_state(&frame, &c.offset).0.theta;
                let (axle, axle_ahead) = (
                    member_point(&frame, &c.offset, [0.0, 0.0]),
                    member_point(&ahead, &c.offset, [0.0, 0.0]),
                );
                let (th, _) = tangent(&axle, nominal_heading);
                let (th_a, thdot_a) = tangent(&axle_ahead, nominal_heading);
                let hq = rotate(h, th);
                out.q_ref = [axle.pos[0] + hq[0], axle.pos[1] + hq[1]];
                let ha = rotate(h, th_a);
                let q_vel = [
                    axle_ahead.vel[0] - thdot_a * ha[1],
                    axle_ahead.vel[1] + thdot_a * ha[0],
                ];
                let u_ff = rotate(q_vel, -th_a);
                let ff = diff_drive_body(u_ff, h).unwrap_or_default();
                let q_est = est.transform_point(h);
                let fb = rotate(
                    [
                        c.odom_kp * (out.q_ref[0] - q_est[0]),
                        c.odom_kp * (out.q_ref[1] - q_est[1]),
                    ],
                    -est.theta,
                );
                (
                    ff,
                    diff_drive_body([u_ff[0] + fb[0], u_ff[1] + fb[1]], h).unwrap_or_default(),
                )
            }
            PlatformKind::Diff => {
                // The feed-forward is the reference's own motion, expressed with the reference
                // heading (independent of odometry, whose heading drifts); the feedback is the
                // look-ahead on the measured arm tip (body frame, no heading needed) and, when
                // enabled, odometry feedback on the tracked point (with the estimated heading).
                let h = arm_to_body(c.look_ahead.home[0], c.look_ahead.home[1]);
                let q = member_point(&frame, &c.offset, h);
                out.q_ref = q.pos;
                // The platform's heading: with the arm read, the object's (on plan) minus the
                // arm's measured angle, which does not drift; else odometry's.
                let heading = match input.arm {
                    Some(a) => member_state(&ahead, &c.offset).0.theta - a[2],
                    None => est.theta,
                };
                let u_ff = rotate(member_point(&ahead, &c.offset, h).vel, -heading);
                let ff = diff_drive_body(u_ff, h).unwrap_or_default();
                let q_est = est.transform_point(h);
                let fb = rotate(
                    [
                        c.odom_kp * (q.pos[0] - q_est[0]),
                        c.odom_kp * (q.pos[1] - q_est[1]),
                    ],
                    -est.theta,
                );
                let la = input
                    .arm
                    .map_or([0.0, 0.0], |a| look_ahead_body([a[0], a[1]], &c.look_ahead));
                let u = [u_ff[0] + fb[0] + la[0], u_ff[1] + fb[1] + la[1]];
                (ff, diff_drive_body(u, h).unwrap_or_default())
            }
        };
        out.feed_forward = ff;
        self.last = cmd.saturate(c.v_max, c.omega_max);
        out.drive = self.last;
        out
    }

    /// Decelerates the last command toward rest; switches to `Stopped` at rest.
    fn brake(&mut self, dt: f64) -> BodyTwist {
        let c = &self.config;
        let v = self.last.vx.hypot(self.last.vy);
        let k = if v > 0.0 {
            ((v - c.stop_decel * dt).max(0.0)) / v
        } else {
            0.0
        };
        let w = self.last.omega;
        let w_new = w.signum() * (w.abs() - c.stop_alpha * dt).max(0.0);
        self.last = BodyTwist {
            vx: self.last.vx * k,
            vy: self.last.vy * k,
            omega: w_new,
        };
        if self.last.vx == 0.0 && self.last.vy == 0.0 && self.last.omega == 0.0 {
            self.mode = Mode::Stopped;
        }
        self.last
    }

    /// Heading difference between the platform and its nominal pose, rad (diagnostics).
    pub fn heading_error(&self, now_ns: u64, odometry: &Pose2) -> Option<f64> {
        let (nominal, _) = self.nominal(now_ns)?;
        let est = self.odom_to_plan?.compose(odometry);
        Some(wrap_angle(est.theta - nominal.theta))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use palanquin_formation::pose::rotate;
    use palanquin_formation::trajectory::Sample;

    const S: u64 = 1_000_000_000;

    /// The formation frame on a circle of radius `r` at speed `v`, sampled every 0.1 s.
    fn circle_plan(t0: u64, n: usize, r: f64, v: f64) -> Trajectory {
        let w = v / r;
        let samples = (0..n)
            .map(|k| {
                let th = w * (k as f64 * 0.1 + t0 as f64 * 1e-9);
                Sample {
                    pose: Pose2::new(r * th.sin(), r * (1.0 - th.cos()), wrap_angle(th)),
                    vel: [v * th.cos(), v * th.sin()],
                    omega: w,
                }
            })
            .collect();
        Trajectory {
            t0_ns: t0,
            dt_ns: S / 10,
            samples,
        }
    }

    fn config(platform: PlatformKind) -> FollowerConfig {
        FollowerConfig {
            platform,
            offset: Offset {
                x: -1.3,
                y: 0.0,
                psi: 0.0,
            },
            look_ahead: LookAhead {
                gain: 1.0,
                home: [0.254, 0.568],
                enabled: true,
            },
            omni_kp: 1.0,
            diff_reference: DiffReference::RigidPoint,
            omni_ktheta: 1.0,
            odom_kp: 0.0,
            v_max: 1.0,
            omega_max: 1.5,
            stop_decel: 0.5,
            stop_alpha: 1.0,
            stale_after_ns: S / 5,
            velocity_lag_s: 0.0,
        }
    }

    /// Integrates a platform under the follower's commands on a perfect plant and returns the
    /// largest distance between the tracked point and its reference.
    fn track(platform: PlatformKind, look_ahead: bool) -> f64 {
        let mut f = Follower::new(config(platform));
        f.set_look_ahead(look_ahead);
        let plan = circle_plan(0, 200, 3.0, 0.3);
        // Start exactly at the nominal pose of t = 0.
        let (frame0, _) = plan.at(0).unwrap();
        let mut pose = member_state(&frame0, &f.config().offset).0;
        f.on_plan(0, plan.clone(), 1);
        let dt = 0.01;
        let mut worst: f64 = 0.0;
        for k in 0..1500 {
            let t = k * S / 100;
            let out = f.step(
                t,
                &FollowerInput {
                    odometry: pose,
                    arm: None,
                },
            );
            let d = rotate([out.drive.vx, out.drive.vy], pose.theta);
            pose = Pose2::new(
                pose.x + d[0] * dt,
                pose.y + d[1] * dt,
                pose.theta + out.drive.omega * dt,
            );
            let p = match platform {
                PlatformKind::Omni => [pose.x, pose.y],
                PlatformKind::Diff => pose.transform_point(arm_to_body(0.254, 0.568)),
            };
            worst = worst.max((p[0] - out.q_ref[0]).hypot(p[1] - out.q_ref[1]));
        }
        worst
    }

    #[test]
    fn feed_forward_alone_tracks_a_curved_plan_on_a_perfect_plant() {
        assert!(
            track(PlatformKind::Diff, false) < 0.01,
            "diff {}",
            track(PlatformKind::Diff, false)
        );
        assert!(
            track(PlatformKind::Omni, true) < 0.01,
            "omni {}",
            track(PlatformKind::Omni, true)
        );
    }

    #[test]
    fn a_free_heading_member_keeps_its_axle_on_the_formation_through_a_turn() {
        // A differential drive 1.3 m behind the frame on a 3 m circle: its axle point moves
        // sideways relative to the formation's heading, which only a free heading can follow.
        let mut cfg = config(PlatformKind::Diff);
        cfg.diff_reference = DiffReference::AxleTangent;
        cfg.look_ahead = LookAhead {
            gain: 0.0,
            home: [0.0, 0.5],
            enabled: false,
        };
        cfg.odom_kp = 1.0;
        let mut f = Follower::new(cfg);
        let plan = circle_plan(0, 200, 3.0, 0.3);
        let (frame0, _) = plan.at(0).unwrap();
        // Start on the axle point, heading along its velocity (the plan is already moving).
        let axle0 = member_point(&frame0, &f.config().offset, [0.0, 0.0]);
        let mut pose = Pose2::new(axle0.pos[0], axle0.pos[1], axle0.vel[1].atan2(axle0.vel[0]));
        f.on_plan(0, plan.clone(), 1);
        f.set_odom_to_plan(Pose2::default());
        let mut worst: f64 = 0.0;
        for k in 0..1500 {
            let t = k * S / 100;
            let out = f.step(
                t,
                &FollowerInput {
                    odometry: pose,
                    arm: None,
                },
            );
            let d = rotate([out.drive.vx, 0.0], pose.theta);
            pose = Pose2::new(
                pose.x + d[0] * 0.01,
                pose.y + d[1] * 0.01,
                pose.theta + out.drive.omega * 0.01,
            );
            let (frame, _) = plan.at(t + S / 100).unwrap();
            let axle = member_point(&frame, &f.config().offset, [0.0, 0.0]).pos;
            worst = worst.max((pose.x - axle[0]).hypot(pose.y - axle[1]));
        }
        assert!(worst < 0.01, "axle off its formation point by {worst}");
    }

    #[test]
    fn rides_the_horizon_then_stops_and_says_so() {
        let mut f = Follower::new(config(PlatformKind::Diff));
        let plan = circle_plan(0, 10, 3.0, 0.3); // 0.9 s of horizon
        f.on_plan(0, plan, 7);
        let mut pose = Pose2::new(-1.3, 0.0, 0.0);
        let mut events = Vec::new();
        let mut t = 0;
        while t < 3 * S {
            let out = f.step(
                t,
                &FollowerInput {
                    odometry: pose,
                    arm: Some([0.254, 0.568, 0.0]),
                },
            );
            if let Some(e) = out.event {
                events.push((t, e));
            }
            if t < 9 * S / 10 {
                assert_eq!(f.mode(), Mode::Tracking, "at {t}");
                assert!(out.drive.vx > 0.2);
            }
            assert_eq!(out.plan_stale, t > S / 5);
            pose.x += out.drive.vx * 0.01;
            t += S / 100;
        }
        assert_eq!(events.len(), 1);
        assert!(events[0].0 > 9 * S / 10 && events[0].0 <= S, "{events:?}");
        assert_eq!(f.mode(), Mode::Stopped);
        // Braked at the configured deceleration: 0.3 m/s at 0.5 m/s^2 takes 0.6 s.
        let out = f.step(t, &FollowerInput::default());
        assert_eq!(out.drive, BodyTwist::default());
    }

    #[test]
    fn lag_compensation_removes_the_lag_of_a_first_order_drive() {
        // A drive with a 0.1 s first-order velocity lag on an accelerating straight plan.
        let run = |lag: f64| {
            let mut cfg = config(PlatformKind::Omni);
            cfg.velocity_lag_s = lag;
            cfg.omni_kp = 0.0;
            cfg.omni_ktheta = 0.0;
            let mut f = Follower::new(cfg);
            let samples = (0..60)
                .map(|k| {
                    let t = k as f64 * 0.1;
                    let (x, v) = if t < 2.0 {
                        (0.05 * t * t, 0.1 * t)
                    } else {
                        (0.2 + 0.2 * (t - 2.0), 0.2)
                    };
                    Sample {
                        pose: Pose2::new(x, 0.0, 0.0),
                        vel: [v, 0.0],
                        omega: 0.0,
                    }
                })
                .collect();
            f.on_plan(
                0,
                Trajectory {
                    t0_ns: 0,
                    dt_ns: S / 10,
                    samples,
                },
                1,
            );
            let (mut pose, mut v) = (Pose2::new(-1.3, 0.0, 0.0), 0.0);
            let mut worst: f64 = 0.0;
            for k in 0..500 {
                let out = f.step(
                    k * S / 100,
                    &FollowerInput {
                        odometry: pose,
                        arm: None,
                    },
                );
                v += (out.drive.vx - v) * (0.01 / 0.1);
                pose.x += v * 0.01;
                worst = worst.max((pose.x - out.q_ref[0]).abs());
            }
            worst
        };
        let (without, with) = (run(0.0), run(0.1));
        assert!(without > 0.015, "an uncompensated lag lags: {without}");
        assert!(with < 0.3 * without, "compensated {with} vs {without}");
    }

    #[test]
    fn odometry_feedback_removes_a_start_offset() {
        let mut f = Follower::new(config(PlatformKind::Diff));
        f.set_odom_kp(1.0);
        let plan = circle_plan(0, 200, 3.0, 0.3);
        f.on_plan(0, plan, 1);
        // Fix the alignment, then start 5 cm to the side of the nominal pose.
        let (nominal, _) = f.nominal(0).unwrap();
        f.set_odom_to_plan(Pose2::default());
        let mut pose = Pose2::new(nominal.x, nominal.y + 0.05, nominal.theta);
        let h = arm_to_body(0.254, 0.568);
        let mut err = 1.0;
        for k in 0..1000 {
            let out = f.step(
                k * S / 100,
                &FollowerInput {
                    odometry: pose,
                    arm: None,
                },
            );
            let d = rotate([out.drive.vx, 0.0], pose.theta);
            pose = Pose2::new(
                pose.x + d[0] * 0.01,
                pose.y + d[1] * 0.01,
                pose.theta + out.drive.omega * 0.01,
            );
            let q = pose.transform_point(h);
            err = (q[0] - out.q_ref[0]).hypot(q[1] - out.q_ref[1]);
        }
        assert!(err < 0.005, "residual {err}");
    }

    #[test]
    fn realign_makes_the_estimate_the_nominal_pose() {
        let mut f = Follower::new(config(PlatformKind::Omni));
        f.on_plan(0, circle_plan(0, 50, 3.0, 0.3), 1);
        let odo = Pose2::new(5.0, -2.0, 0.7);
        f.realign(S, &odo);
        let (nominal, _) = f.nominal(S).unwrap();
        let est = f.odom_to_plan().unwrap().compose(&odo);
        assert!(
            est.distance(&nominal) < 1e-9 && wrap_angle(est.theta - nominal.theta).abs() < 1e-9
        );
    }

    #[test]
    fn an_older_plan_never_replaces_a_newer_one() {
        let mut f = Follower::new(config(PlatformKind::Omni));
        f.on_plan(0, circle_plan(S, 20, 3.0, 0.3), 2);
        f.on_plan(0, circle_plan(0, 20, 3.0, 0.3), 1);
        assert_eq!(f.plan_id(), Some(2));
    }

    #[test]
    fn the_look_ahead_pulls_the_arm_back_toward_home() {
        let mut f = Follower::new(config(PlatformKind::Diff));
        f.on_plan(0, circle_plan(0, 50, 1e6, 0.0), 1); // standing formation
        // Arm pushed 3 cm back and 2 cm right: the platform must move forward and turn right.
        let out = f.step(
            0,
            &FollowerInput {
                odometry: Pose2::new(-1.3, 0.0, 0.0),
                arm: Some([0.274, 0.538, 0.0]),
            },
        );
        assert!(
            out.drive.vx < 0.0,
            "arm compressed: back off, got {}",
            out.drive.vx
        );
        assert!(out.drive.omega < 0.0, "tip to the right: turn right");
        f.set_look_ahead(false);
        let out = f.step(
            S / 100,
            &FollowerInput {
                odometry: Pose2::new(-1.3, 0.0, 0.0),
                arm: Some([0.274, 0.538, 0.0]),
            },
        );
        assert!(out.drive.vx.abs() < 1e-9 && out.drive.omega.abs() < 1e-9);
    }
}
