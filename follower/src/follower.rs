//! The follower state machine.

use palanquin_formation::drive::{
    BodyTwist, LookAhead, diff_drive_body, look_ahead_body, omni_track,
};
use palanquin_formation::member::{Offset, member_point, member_state};
use palanquin_formation::pose::{Pose2, arm_to_body, rotate, wrap_angle};
use palanquin_formation::trajectory::{Coverage, State, Trajectory};
use serde::{Deserialize, Serialize};

/// How the member's platform moves: the wire's kind (one type for the Task, the files and the
/// tracker). Differential drive: tracks its arm's home point (off-axle point);
/// omnidirectional: tracks its nominal pose.
pub use palanquin_proto::message::PlatformKind;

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
    /// Duration of the team's controlled stop, s: every member comes to rest along its own
    /// path with the one time-scaling s(t) = 1 - t / T (see [`Follower::stop_at`]). The same
    /// for every member of a team (it is the team's, not the platform's), and long enough for
    /// every member's deceleration limits at its highest speed.
    #[serde(default = "default_stop_duration")]
    pub stop_duration_s: f64,
    /// A plan older than this is flagged stale, ns.
    pub stale_after_ns: u64,
    /// Time constant of the platform's velocity loop, s: the drive reaches a commanded
    /// velocity with this first-order lag, so the feed-forward commands the reference's
    /// velocity this far ahead (exact compensation of a first-order lag on a smooth reference).
    /// Positions are still compared at the present.
    #[serde(default)]
    pub velocity_lag_s: f64,
}

/// The team's stop duration unless configured: 2 s (ours: the testbed's 0.3 m/s formation
/// speed at 0.15 m/s^2, well inside every platform's limits; measured on exp1 and exp6).
pub const DEFAULT_STOP_DURATION_S: f64 = 2.0;

/// How far back a stop under way moves to an earlier start heard from another member, at most,
/// ns (ours: ten bus periods at 50 Hz; the reference then steps back by at most
/// 0.2^2 / (2 T) = 10 mm along the path at T = 2 s, which the compliant arm absorbs).
pub const MAX_STOP_ALIGN_NS: u64 = 200_000_000;

fn default_stop_duration() -> f64 {
    DEFAULT_STOP_DURATION_S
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
    /// Coming to rest along the plan with the team's common time-scaling (horizon about to
    /// run out, or told to stop).
    Stopping,
    /// At rest after a stop.
    Stopped,
}

impl Mode {
    /// The mode as a number for records and telemetry: 0 waiting, 1 tracking, 2 stopping,
    /// 3 stopped.
    pub fn code(self) -> u8 {
        match self {
            Mode::Waiting => 0,
            Mode::Tracking => 1,
            Mode::Stopping => 2,
            Mode::Stopped => 3,
        }
    }
}

/// Something the robot shell must act on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Event {
    /// The plan horizon has only a stop left: the follower is stopping and the team must be
    /// told.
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
    stop: Option<StopState>,
    /// The platform heading (plan frame) the last tracking step's feed-forward used; None for
    /// an axle-tangent member (whose feed-forward needs none) and before the first step.
    heading: Option<f64>,
}

/// A stop under way: its start (this robot's clock) and the command when it began (the
/// fallback where no plan covers the stop).
#[derive(Clone, Copy, Debug)]
struct StopState {
    start_ns: u64,
    cmd: BodyTwist,
}

/// The common time-scaling of a stop of duration `t_stop` s, `e` s after its start: the speed
/// factor s = 1 - e / T, and the plan time reached, tau - start = e - e^2 / (2 T) (the integral
/// of s), both held at the end (tau = start + T / 2).
fn stop_scaling(e: f64, t_stop: f64) -> (f64, f64) {
    let e = e.clamp(0.0, t_stop);
    (1.0 - e / t_stop, e - e * e / (2.0 * t_stop))
}

/// `st` seen through a time-scaling with speed factor `s` that falls at `1 / t_stop` per second:
/// velocities scale by s, accelerations (linear and angular) by s^2 plus the slowing of the
/// scaling itself.
fn scaled(st: State, s: f64, t_stop: f64) -> State {
    State {
        pose: st.pose,
        vel: [st.vel[0] * s, st.vel[1] * s],
        omega: st.omega * s,
        acc: [
            st.acc[0] * s * s - st.vel[0] / t_stop,
            st.acc[1] * s * s - st.vel[1] / t_stop,
        ],
        alpha: st.alpha * s * s - st.omega / t_stop,
    }
}

/// The frame's states a stop started at `start_ns` reaches `e` s in (and a velocity lag `lag` s
/// later), seen through the team's time-scaling: `Ok` where `plan` covers the stop's plan time;
/// else `Err(s)`, the speed factor by which to scale the command the stop began with.
fn along_stop(
    plan: &Trajectory,
    start_ns: u64,
    e: f64,
    lag: f64,
    t_stop: f64,
) -> Result<(State, State), f64> {
    let (s, advanced) = stop_scaling(e, t_stop);
    let (s_ahead, advanced_ahead) = stop_scaling(e + lag, t_stop);
    let at = |adv: f64| plan.at(start_ns + (adv * 1e9) as u64);
    match at(advanced) {
        Some((f, Coverage::Inside | Coverage::Before)) => {
            let a = at(advanced_ahead).map_or(f, |(a, _)| a);
            Ok((scaled(f, s, t_stop), scaled(a, s_ahead, t_stop)))
        }
        _ => Err(s),
    }
}

/// `c` scaled by `s` (its curvature kept).
fn times(c: BodyTwist, s: f64) -> BodyTwist {
    BodyTwist {
        vx: c.vx * s,
        vy: c.vy * s,
        omega: c.omega * s,
    }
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
            stop: None,
            heading: None,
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

    /// Stop from `start_ns` (this robot's clock; a `Stop` from anyone, or this robot's own
    /// reason): come to rest along the plan with the team's time-scaling and stay there. The
    /// reference follows the plan at plan time tau(t) = start + (t - start) - (t - start)^2 /
    /// (2 T), so its speed falls as s(t) = 1 - (t - start) / T and it reaches rest at start + T,
    /// T / 2 of plan time after the start. Every member holding the same plan and the same
    /// start comes to rest on its own path in the same way: the rigid formation is kept through
    /// the stop, in a turn as on a straight. An earlier start, learned later (a member that
    /// heard of the stop late), moves the start back; the reference then steps back by
    /// (late by)^2 / (2 T) along the path, 0.1 mm for 20 ms. Without a plan that covers the
    /// stop, the command at the stop's start is scaled by s(t) instead (the same curvature).
    pub fn stop_at(&mut self, start_ns: u64) {
        match self.mode {
            Mode::Stopped => {}
            Mode::Waiting => self.mode = Mode::Stopped,
            Mode::Stopping => {
                // Aligning with a start a little earlier keeps the team's scaling common; one
                // much earlier (heard after a long silence) would jump the reference: ignored.
                if let Some(st) = &mut self.stop
                    && start_ns < st.start_ns
                    && st.start_ns - start_ns <= MAX_STOP_ALIGN_NS
                {
                    st.start_ns = start_ns;
                }
            }
            Mode::Tracking => {
                self.mode = Mode::Stopping;
                self.stop = Some(StopState {
                    start_ns,
                    cmd: self.last,
                });
            }
        }
    }

    /// When the stop under way began, if one is.
    pub fn stop_start(&self) -> Option<u64> {
        self.stop.map(|s| s.start_ns)
    }

    /// Whether the held plan leaves room for a stop started at `now_ns`: it covers the stop's
    /// T / 2 of plan time, or it ends at rest anyway.
    fn stop_fits(&self, plan: &Trajectory, now_ns: u64) -> bool {
        ride_through_end(plan, self.config.stop_duration_s).is_none_or(|end| now_ns <= end)
    }

    /// The last instant (this robot's clock) at which the held plan still leaves room for the
    /// team's stop, while tracking: a member that hears nothing more rides the silence until
    /// then and stops then. `None`: not tracking, or the plan ends at rest (no stop is due).
    pub fn ride_through_end(&self) -> Option<u64> {
        if self.mode != Mode::Tracking {
            return None;
        }
        let (plan, _, _) = self.plan.as_ref()?;
        ride_through_end(plan, self.config.stop_duration_s)
    }

    /// The drives this member would command at `from_ns + k dt_ns`, `k < n` (this robot's
    /// clock, from now on) if it heard and measured nothing more: the feed-forward along the
    /// held plan to its ride-through end, then the team's stop from there (or the rest of the
    /// stop under way), zero at rest. The platform's heading is predicted from the heading the
    /// last step used, turned by these very drives (the unicycle the motor controller will
    /// drive open loop), not taken from the plan: a differential drive's heading is not rigid
    /// in the formation, and a feed-forward for the wrong heading walks its point off the
    /// path. A DriveCmd hands these to the motor controller, so a platform whose computer died
    /// drives the path the team keeps, with the team's time-scaling.
    pub fn planned_drives(&self, from_ns: u64, dt_ns: u64, n: usize) -> Vec<BodyTwist> {
        // Heading integration steps per sample (Euler; 0.05 s at the default spacing).
        const SUB: u64 = 4;
        let mut heading = self.heading;
        let mut out = Vec::with_capacity(n);
        for k in 0..n as u64 {
            let t = from_ns + k * dt_ns;
            for j in 0..SUB {
                let d = self.planned_drive(t + j * dt_ns / SUB, heading);
                if j == 0 {
                    out.push(d);
                }
                if let Some(h) = heading.as_mut() {
                    *h += d.omega * (dt_ns / SUB) as f64 * 1e-9;
                }
            }
        }
        out
    }

    /// The planned drive at `t_ns` with the platform's heading `heading` (plan frame; None:
    /// the nominal one).
    fn planned_drive(&self, t_ns: u64, heading: Option<f64>) -> BodyTwist {
        let zero = BodyTwist::default();
        let Some((plan, _, _)) = &self.plan else {
            return zero;
        };
        let c = &self.config;
        let t_stop = c.stop_duration_s.max(1e-3);
        let lag_ns = (c.velocity_lag_s.max(0.0) * 1e9) as u64;
        let start = match (self.mode, self.stop) {
            (Mode::Tracking, _) => ride_through_end(plan, c.stop_duration_s),
            (Mode::Stopping, Some(st)) => Some(st.start_ns),
            _ => return zero,
        };
        let (frame, ahead) = match start {
            Some(start) if t_ns >= start => {
                let e = (t_ns - start) as f64 * 1e-9;
                if e >= t_stop {
                    return zero;
                }
                match along_stop(plan, start, e, c.velocity_lag_s.max(0.0), t_stop) {
                    Ok(frames) => frames,
                    // No plan under the stop: the command at its start, scaled (as stepping).
                    Err(s) => return times(self.stop.map_or(self.last, |st| st.cmd), s),
                }
            }
            _ => {
                let Some((f, _)) = plan.at(t_ns) else {
                    return zero;
                };
                (f, plan.at(t_ns + lag_ns).map_or(f, |(a, _)| a))
            }
        };
        self.feed_forward(&frame, &ahead, heading)
            .saturate(c.v_max, c.omega_max)
    }

    /// The feed-forward body twist for the formation frame's state `frame` (`ahead` a velocity
    /// lag later), with the platform's heading `heading` (None: the nominal one).
    fn feed_forward(&self, frame: &State, ahead: &State, heading: Option<f64>) -> BodyTwist {
        let c = &self.config;
        match c.platform {
            PlatformKind::Omni => {
                let (pose, _, _) = member_state(frame, &c.offset);
                let (_, motion, omega) = member_state(ahead, &c.offset);
                let est = Pose2 {
                    theta: heading.unwrap_or(pose.theta),
                    ..pose
                };
                omni_track(&est, &est, motion.vel, omega, 0.0, 0.0)
            }
            PlatformKind::Diff if c.diff_reference == DiffReference::AxleTangent => {
                axle_tangent(frame, ahead, c).1
            }
            PlatformKind::Diff => {
                let h = arm_to_body(c.look_ahead.home[0], c.look_ahead.home[1]);
                let heading = heading.unwrap_or_else(|| member_state(ahead, &c.offset).0.theta);
                let u_ff = rotate(member_point(ahead, &c.offset, h).vel, -heading);
                diff_drive_body(u_ff, h).unwrap_or_default()
            }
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
                self.stopping(now_ns, input, &mut out);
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
        if coverage == Coverage::After || !self.stop_fits(plan, now_ns) {
            // Ride-through ends here: what is left of the horizon is the stop.
            out.event = Some(Event::HorizonExhausted);
            self.stop_at(now_ns);
            self.stopping(now_ns, input, &mut out);
            return out;
        }
        // The reference a velocity lag ahead, for the feed-forward velocities.
        let ahead = plan
            .at(now_ns + (self.config.velocity_lag_s.max(0.0) * 1e9) as u64)
            .map_or(frame, |(f, _)| f);
        self.track(&frame, &ahead, input, &mut out);
        out
    }

    /// A step of the stop under way (see [`Follower::stop_at`]).
    fn stopping(&mut self, now_ns: u64, input: &FollowerInput, out: &mut FollowerOutput) {
        let Some(st) = self.stop else {
            self.mode = Mode::Stopped;
            self.last = BodyTwist::default();
            out.drive = self.last;
            return;
        };
        let t_stop = self.config.stop_duration_s.max(1e-3);
        let e = now_ns.saturating_sub(st.start_ns) as f64 * 1e-9;
        if e >= t_stop {
            self.mode = Mode::Stopped;
            self.last = BodyTwist::default();
            out.drive = self.last;
            return;
        }
        let lag = self.config.velocity_lag_s.max(0.0);
        let along = match (&self.plan, self.odom_to_plan) {
            (Some((plan, _, _)), Some(_)) => along_stop(plan, st.start_ns, e, lag, t_stop),
            _ => Err(stop_scaling(e, t_stop).0),
        };
        match along {
            Ok((frame, ahead)) => self.track(&frame, &ahead, input, out),
            Err(s) => {
                self.last = times(st.cmd, s);
                out.drive = self.last;
            }
        }
    }

    /// Tracks the formation frame's state `frame` (and `ahead`, a velocity lag later, for the
    /// feed-forward): the member's command into `out`.
    fn track(
        &mut self,
        frame: &State,
        ahead: &State,
        input: &FollowerInput,
        out: &mut FollowerOutput,
    ) {
        let (frame, ahead) = (*frame, *ahead);
        let c = &self.config;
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
                self.heading = Some(est.theta);
                (
                    self.feed_forward(&frame, &ahead, Some(est.theta)),
                    omni_track(&est, &pose, ff_motion.vel, omega, c.omni_kp, c.omni_ktheta),
                )
            }
            PlatformKind::Diff if c.diff_reference == DiffReference::AxleTangent => {
                let h = arm_to_body(c.look_ahead.home[0], c.look_ahead.home[1]);
                let (u_ff, ff, q_ref) = axle_tangent(&frame, &ahead, c);
                out.q_ref = q_ref;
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
                self.heading = Some(heading);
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
    }

    /// Heading difference between the platform and its nominal pose, rad (diagnostics).
    pub fn heading_error(&self, now_ns: u64, odometry: &Pose2) -> Option<f64> {
        let (nominal, _) = self.nominal(now_ns)?;
        let est = self.odom_to_plan?.compose(odometry);
        Some(wrap_angle(est.theta - nominal.theta))
    }
}

/// An axle-tangent member's reference: its tracked point's feed-forward velocity in the body
/// frame of the reference heading, the feed-forward twist, and the tracked point's reference
/// position (plan frame). The axle centre follows its rigid formation point with the heading of
/// that point's velocity.
fn axle_tangent(
    frame: &State,
    ahead: &State,
    c: &FollowerConfig,
) -> ([f64; 2], BodyTwist, [f64; 2]) {
    let h = arm_to_body(c.look_ahead.home[0], c.look_ahead.home[1]);
    let nominal_heading = member_state(frame, &c.offset).0.theta;
    let (axle, axle_ahead) = (
        member_point(frame, &c.offset, [0.0, 0.0]),
        member_point(ahead, &c.offset, [0.0, 0.0]),
    );
    let (th, _) = tangent(&axle, nominal_heading);
    let (th_a, thdot_a) = tangent(&axle_ahead, nominal_heading);
    let hq = rotate(h, th);
    let q_ref = [axle.pos[0] + hq[0], axle.pos[1] + hq[1]];
    let ha = rotate(h, th_a);
    let q_vel = [
        axle_ahead.vel[0] - thdot_a * ha[1],
        axle_ahead.vel[1] + thdot_a * ha[0],
    ];
    let u_ff = rotate(q_vel, -th_a);
    (u_ff, diff_drive_body(u_ff, h).unwrap_or_default(), q_ref)
}

/// The last instant at which `plan` still holds the T / 2 of plan time that a stop of
/// `stop_duration_s` started then covers (T = `stop_duration_s`): its end less T / 2. `None` if
/// the plan ends at rest (the frame comes to rest on it anyway: no stop is ever due). The one
/// rule every member applies to its own plan, and a leader to the plan each follower says it
/// holds.
pub fn ride_through_end(plan: &Trajectory, stop_duration_s: f64) -> Option<u64> {
    let half = (stop_duration_s * 0.5 * 1e9) as u64;
    let end = plan.t0_ns + plan.dt_ns * (plan.samples.len().max(1) as u64 - 1);
    let at_rest = plan
        .samples
        .last()
        .is_some_and(|s| s.vel[0].hypot(s.vel[1]) < 1e-3 && s.omega.abs() < 1e-3);
    (!at_rest).then(|| end.saturating_sub(half))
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
            stop_duration_s: 2.0,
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
    fn rides_the_horizon_then_stops_along_the_plan_and_says_so() {
        let mut f = Follower::new(config(PlatformKind::Omni));
        let plan = circle_plan(0, 30, 3.0, 0.3); // 2.9 s of horizon
        f.on_plan(0, plan.clone(), 7);
        let (frame0, _) = plan.at(0).unwrap();
        let mut pose = member_state(&frame0, &f.config().offset).0;
        let mut events = Vec::new();
        let mut speeds = Vec::new();
        let mut t = 0;
        while t < 5 * S {
            let out = f.step(
                t,
                &FollowerInput {
                    odometry: pose,
                    arm: None,
                },
            );
            if let Some(e) = out.event {
                events.push((t, e));
            }
            // Ride-through while the horizon still holds a whole stop (T / 2 = 1 s of plan).
            if t < 19 * S / 10 {
                assert_eq!(f.mode(), Mode::Tracking, "at {t}");
                assert!(out.drive.vx.hypot(out.drive.vy) > 0.25, "at {t}");
            }
            if f.mode() == Mode::Stopping {
                speeds.push(out.drive.vx.hypot(out.drive.vy));
            }
            let d = rotate([out.drive.vx, out.drive.vy], pose.theta);
            pose = Pose2::new(
                pose.x + d[0] * 0.01,
                pose.y + d[1] * 0.01,
                pose.theta + out.drive.omega * 0.01,
            );
            t += S / 100;
        }
        assert_eq!(events.len(), 1, "{events:?}");
        let started = events[0].0;
        assert!((19 * S / 10..=2 * S).contains(&started), "{events:?}");
        assert_eq!(f.mode(), Mode::Stopped);
        // The speed falls with the common scaling: about 0.3 s(t), monotonically, in T = 2 s.
        assert!(
            speeds.len() >= 195 && speeds.len() <= 201,
            "{}",
            speeds.len()
        );
        for (k, w) in speeds.windows(2).enumerate() {
            assert!(w[1] <= w[0] + 2e-3, "speed rose at {k}: {w:?}");
        }
        let mid = speeds[speeds.len() / 2];
        assert!((mid - 0.15).abs() < 0.03, "half way: {mid}");
        // At rest on its own path: at the plan's pose T / 2 after the stop began.
        let end = member_state(&plan.at(started + S).unwrap().0, &f.config().offset).0;
        assert!(
            (pose.x - end.x).hypot(pose.y - end.y) < 0.01,
            "rest at {pose:?}, the path's point {end:?}"
        );
        let out = f.step(t, &FollowerInput::default());
        assert_eq!(out.drive, BodyTwist::default());
    }

    #[test]
    fn members_stopped_in_a_turn_keep_their_places_in_the_formation() {
        // Two members of one formation on a 3 m turn, the stop heard 20 ms apart: both come
        // to rest at their places of one and the same formation pose.
        let plan = circle_plan(0, 60, 3.0, 0.3);
        let offsets = [
            Offset {
                x: -1.3,
                y: 0.0,
                psi: 0.0,
            },
            Offset {
                x: 0.0,
                y: 0.8,
                psi: 0.0,
            },
        ];
        let mut rest = Vec::new();
        for (i, offset) in offsets.iter().enumerate() {
            let mut cfg = config(PlatformKind::Omni);
            cfg.offset = *offset;
            let mut f = Follower::new(cfg);
            f.on_plan(0, plan.clone(), 1);
            let (frame0, _) = plan.at(0).unwrap();
            let mut pose = member_state(&frame0, offset).0;
            let heard = 2 * S + i as u64 * S / 50;
            let mut t = 0;
            while t < 6 * S {
                if t == heard {
                    // Member 1 learns of the stop 20 ms late, with its start.
                    f.stop_at(2 * S);
                }
                let out = f.step(
                    t,
                    &FollowerInput {
                        odometry: pose,
                        arm: None,
                    },
                );
                let d = rotate([out.drive.vx, out.drive.vy], pose.theta);
                pose = Pose2::new(
                    pose.x + d[0] * 0.01,
                    pose.y + d[1] * 0.01,
                    pose.theta + out.drive.omega * 0.01,
                );
                t += S / 100;
            }
            assert_eq!(f.mode(), Mode::Stopped);
            assert_eq!(f.stop_start(), Some(2 * S));
            rest.push(pose);
        }
        // Where the formation frame is T / 2 = 1 s of plan after the stop's start.
        let frame = plan.at(3 * S).unwrap().0;
        for (pose, offset) in rest.iter().zip(&offsets) {
            let place = member_state(&frame, offset).0;
            let err = (pose.x - place.x).hypot(pose.y - place.y);
            assert!(err < 0.01, "off its place by {err}: {pose:?} vs {place:?}");
        }
    }

    #[test]
    fn a_much_earlier_start_heard_late_does_not_jump_the_reference() {
        let mut f = Follower::new(config(PlatformKind::Omni));
        f.on_plan(0, circle_plan(0, 60, 3.0, 0.3), 1);
        let input = FollowerInput {
            odometry: Pose2::new(-1.3, 0.0, 0.0),
            arm: None,
        };
        f.step(0, &input);
        f.stop_at(2 * S);
        f.stop_at(2 * S - MAX_STOP_ALIGN_NS - 1);
        assert_eq!(f.stop_start(), Some(2 * S), "too far back: kept");
        f.stop_at(2 * S - MAX_STOP_ALIGN_NS);
        assert_eq!(f.stop_start(), Some(2 * S - MAX_STOP_ALIGN_NS));
        f.stop_at(3 * S);
        assert_eq!(
            f.stop_start(),
            Some(2 * S - MAX_STOP_ALIGN_NS),
            "a later one never"
        );
    }

    #[test]
    fn a_plan_ending_at_rest_is_ridden_to_its_end() {
        // The task's last horizon ends at the goal at rest: no stop is due before it.
        let mut f = Follower::new(config(PlatformKind::Omni));
        let mut plan = circle_plan(0, 10, 3.0, 0.3);
        let last = plan.samples.last_mut().unwrap();
        last.vel = [0.0, 0.0];
        last.omega = 0.0;
        f.on_plan(0, plan, 1);
        let input = FollowerInput {
            odometry: Pose2::new(-1.3, 0.0, 0.0),
            arm: None,
        };
        for k in 0..85 {
            let out = f.step(k * S / 100, &input);
            assert_eq!(out.event, None, "{k}");
            assert_eq!(f.mode(), Mode::Tracking, "{k}");
        }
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
