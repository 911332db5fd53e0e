//! The whole task in the robot core (issue 14): the phases of [`palanquin_leader::phases`]
//! driven by what this robot senses, for a mission given a [`WholeTask`].
//!
//! The leader announces the phase (a `Phase` datagram every bus tick, its own epoch); every
//! member, the leader included, enters the newest phase it hears, does its part and confirms
//! it in its Status (`phase`, `phase_epoch`, `PHASE_DONE`, repeated while done); the leader
//! moves on only when every member has confirmed. What a member's part is, and when it is done
//! (each condition must hold for `settle_s` before it is confirmed):
//! - **gather, approach**: the members stand at their stations (this runtime has no approach
//!   drive: done at rest);
//! - **grasp**: an active arm ramps its preload from zero to the task's with a smoothstep over
//!   `squeeze_ramp_s` (its stiffness law closes the palm onto the face, so the squeeze rises
//!   without a shock); done when the wrench along the preload is within `force_tol` of the
//!   preload. A stiff or passive effector holds by its stiffness against the active arms' push:
//!   done at once. A grasp every member has not confirmed within `grasp_timeout_s` aborts the
//!   task (release, retreat: nothing was lifted);
//! - **lift**: the lift axis rises to `lift_height` at `lift_speed` (smoothstep); done when
//!   its height reads within `lift_tol` of the target;
//! - **carry / march**: the leader starts the motion plan on entering it; done when the task's
//!   plan is complete (`TaskComplete`) and the platform rests;
//! - **lower**: the axis comes down at `lift_speed` until the object rests on whatever is
//!   under it (the vertical load this effector reads is under `load_gone` of what it carried
//!   when the lift was done), at most to
//!   `lower_to` below the grasp height, and at least down to the grasp height; done when
//!   both (nothing under it within reach: still loaded, the team holds);
//! - **release**: the preload ramps down to zero, then the palm backs off `open_gap_m` along
//!   the preload; done when the squeeze reads under `force_tol` of the preload and the palm is
//!   back; the leader enters release only after every member confirmed lower, so no squeeze is
//!   let go while the object hangs on the grasps;
//! - **retreat / disperse**: the platform drives `retreat_m` away from the formation's centre
//!   (an omnidirectional one straight away; a differential drive along its heading, forward or
//!   back, whichever points away); done at rest there;
//! - **done**: nothing more; the robot's part is over.
//!
//! **Abort.** A stop of the team for any reason but the task's completion (issue 8's
//! controlled stop, so the formation is kept) aborts the task: once this robot, leading, has
//! come to rest from the stop and has seen every member stop, it announces the abort's tail
//! (lower, release, retreat from lift or carry; release from grasp; retreat before). A team
//! cut off from its leader stays at rest holding the object: nothing is let go unconfirmed.
//! The leader also aborts on [`RobotCore::abort`] (an operator's abort).
//!
//! A handover in any phase: the new leader resumes from the newest announcement it holds
//! under a newer phase epoch ([`PhaseLeader::resume`]); the old one stops announcing.

use super::*;
use palanquin_leader::approach::{self, ApproachPlan, ApproachProblem};
use palanquin_leader::phases::{Announce, Confirm, Phase, PhaseLeader, PhaseMember, TaskKind};

/// How a mission's whole task is done (every number ours; the paper gives none). In a file
/// every key may be left out: it takes [`WholeTask::default`]'s.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WholeTask {
    /// Carry an object, or march without one.
    pub kind: TaskKind,
    /// The lift axes' height while carrying, m above their lowest.
    pub lift_height: f64,
    /// Lift axis speed, m/s.
    pub lift_speed: f64,
    /// A lift height within this of its target counts as reached, m.
    pub lift_tol: f64,
    /// How far below the grasp height the axes may go to set the object down, m (< 0): in
    /// lower each axis comes down until the object rests (its load is gone) or this far.
    pub lower_to: f64,
    /// A vertical load under this fraction of the one the effector carried when the lift
    /// was done counts as gone (the object rests on its support).
    pub load_gone: f64,
    /// The squeeze ramps (up in grasp, down in release), s.
    pub squeeze_ramp_s: f64,
    /// The squeeze within this fraction of the preload counts as reached (and under it as
    /// let go).
    pub force_tol: f64,
    /// How long a done condition must hold before it is confirmed, s.
    pub settle_s: f64,
    /// A grasp not confirmed by every member within this aborts the task (the team lets go
    /// and backs away: nothing was lifted), s.
    pub grasp_timeout_s: f64,
    /// How far the palm backs off after the squeeze is let go, m.
    pub open_gap_m: f64,
    /// How far the platform backs away in retreat or disperse, m.
    pub retreat_m: f64,
    /// Its speed, m/s.
    pub retreat_speed: f64,
}

impl Default for WholeTask {
    fn default() -> Self {
        WholeTask {
            kind: TaskKind::Carry,
            lift_height: 0.05,
            lift_speed: 0.05,
            lift_tol: 0.003,
            lower_to: -1.0,
            load_gone: 0.1,
            squeeze_ramp_s: 2.0,
            force_tol: 0.1,
            settle_s: 0.3,
            grasp_timeout_s: 10.0,
            open_gap_m: 0.02,
            retreat_m: 0.4,
            retreat_speed: 0.15,
        }
    }
}

/// A member's phase state.
#[derive(Clone, Debug)]
pub(super) struct Whole {
    pub(super) cfg: WholeTask,
    pub(super) member: PhaseMember,
    pub(super) leader: Option<PhaseLeader>,
    /// When this robot entered its current phase (its clock).
    entered_at: u64,
    /// Since when its done condition holds.
    holds_since: Option<u64>,
    /// The lift axis height set point at the phase's entry, m.
    lift_from: f64,
    /// The preload scale at the phase's entry.
    squeeze_from: f64,
    /// The odometry pose at the start of a retreat.
    retreat_from: Option<Pose2>,
    /// The last set points, m and fraction.
    lift_cmd: f64,
    squeeze: f64,
    open: f64,
    /// The previous tick's odometry and time (rest detection), and the time since it, s.
    last_pose: Option<(u64, Pose2)>,
    dt: f64,
    /// The vertical load this effector carried when its lift was done, N.
    carried: f64,
    rest_since: Option<u64>,
    /// An abort was asked for (operator) and is due at the leader.
    abort_asked: bool,
    /// When this robot heard (or, leading, made) its first announcement.
    began_at: Option<u64>,
    /// When the team's current phase began, this robot's clock (the leader's entry, mapped
    /// through the clock offset of its announcement): the approach's time base.
    team_entered_at: u64,
    /// The approach from a dispersed start, as every member computes it from the same
    /// problem ([`RobotCore::with_approach`]); `Err`: no plan (the team stops).
    approach: Option<Result<ApproachPlan, String>>,
}

/// A platform moving slower than this (m/s, rad/s) between ticks is at rest.
const REST_SPEED: f64 = 2e-3;

/// Smoothstep 0 -> 1 over `x` in [0, 1].
fn smooth(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// What the phase decides this tick, over the follower's output.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct PhaseOut {
    /// Drive override (retreat), body frame.
    pub(super) drive: Option<BodyTwist>,
    /// Preload scale (0..1) and the palm's back-off along the preload, m.
    pub(super) squeeze: f64,
    pub(super) open: f64,
    /// Lift axis set point, m.
    pub(super) lift: f64,
}

impl Whole {
    pub(super) fn new(cfg: WholeTask) -> Self {
        Whole {
            cfg,
            member: PhaseMember::new(),
            leader: None,
            entered_at: 0,
            holds_since: None,
            lift_from: 0.0,
            squeeze_from: 0.0,
            retreat_from: None,
            lift_cmd: 0.0,
            squeeze: 0.0,
            open: 0.0,
            last_pose: None,
            dt: 0.0,
            carried: 0.0,
            rest_since: None,
            abort_asked: false,
            began_at: None,
            team_entered_at: 0,
            approach: None,
        }
    }

    /// The phase this member is in, `Idle` before the first announcement.
    pub(super) fn phase(&self) -> Option<Phase> {
        self.member.phase()
    }
}

/// The leader crate's phase on the wire.
pub fn phase_to_wire(p: Option<Phase>) -> m::TaskPhase {
    use m::TaskPhase as W;
    match p {
        None => W::Idle,
        Some(Phase::Gather) => W::Gather,
        Some(Phase::Approach) => W::Approach,
        Some(Phase::Grasp) => W::Grasp,
        Some(Phase::Lift) => W::Lift,
        Some(Phase::Carry) => W::Carry,
        Some(Phase::Lower) => W::Lower,
        Some(Phase::Release) => W::Release,
        Some(Phase::Retreat) => W::Retreat,
        Some(Phase::March) => W::March,
        Some(Phase::Disperse) => W::Disperse,
        Some(Phase::Done) => W::Done,
    }
}

/// A wire phase as the leader crate's (`None` for `Idle`).
pub fn phase_from_wire(p: m::TaskPhase) -> Option<Phase> {
    use m::TaskPhase as W;
    Some(match p {
        W::Idle => return None,
        W::Gather => Phase::Gather,
        W::Approach => Phase::Approach,
        W::Grasp => Phase::Grasp,
        W::Lift => Phase::Lift,
        W::Carry => Phase::Carry,
        W::Lower => Phase::Lower,
        W::Release => Phase::Release,
        W::Retreat => Phase::Retreat,
        W::March => Phase::March,
        W::Disperse => Phase::Disperse,
        W::Done => Phase::Done,
    })
}

impl RobotCore {
    /// Makes this robot's mission a whole task done as `cfg` says (from gather to done)
    /// instead of a carry that starts with the object held.
    pub fn with_whole_task(mut self, cfg: WholeTask) -> Self {
        let mut w = Whole::new(cfg);
        if self.leading {
            w.leader = Some(PhaseLeader::new(cfg.kind, self.member_ids()));
        }
        self.whole = Some(w);
        self
    }

    /// Gives a whole task its approach from a dispersed start: every member is given the same
    /// `problem` (its start, its station, every other member's, the obstacles and the object)
    /// and plans the same approach ([`approach::plan`], deterministic); in gather it drives its
    /// part on the team's time base (the leader's entry into gather). No plan: the team
    /// stops in gather, which aborts the task before anyone moved.
    pub fn with_approach(mut self, problem: &ApproachProblem) -> Self {
        if let Some(w) = &mut self.whole {
            w.approach = Some(approach::plan(problem).map_err(|e| e.to_string()));
        }
        self
    }

    /// The phase this robot is in (`None`: no whole task, or nothing announced yet).
    pub fn phase(&self) -> Option<Phase> {
        self.whole.as_ref().and_then(|w| w.phase())
    }

    /// When this robot entered the phase it is in (its clock).
    pub fn phase_entered_at(&self) -> Option<u64> {
        self.whole
            .as_ref()
            .filter(|w| w.phase().is_some())
            .map(|w| w.entered_at)
    }

    /// Whether the phase this robot is in was announced under an abort.
    pub fn phase_aborting(&self) -> bool {
        self.whole
            .as_ref()
            .and_then(|w| w.member.announced())
            .is_some_and(|a| a.aborting)
    }

    /// Whether this robot's part of its current phase is done (confirmed in its Status).
    pub fn phase_done(&self) -> bool {
        self.whole.as_ref().is_some_and(|w| w.member.is_done())
    }

    /// The operator aborts the task: the team stops along its path (if moving) and then puts
    /// the object down and lets go. Only the leader decides it; at a follower it raises the
    /// operator's stop, which aborts the task at the leader.
    pub fn abort(&mut self, now: u64) {
        if let Some(w) = &mut self.whole {
            w.abort_asked = true;
        }
        if self.in_task && self.stop.is_none() {
            self.raise_stop(now, m::StopReason::Operator, self.cfg.id);
        }
    }

    fn member_ids(&self) -> Vec<u16> {
        self.mission.members.iter().map(|m| m.id).collect()
    }

    /// A `Phase` datagram from the leader; `offset` maps its clock onto this robot's.
    pub(super) fn on_phase(&mut self, now: u64, p: &m::Phase, offset: i64) {
        if p.task_id != self.mission.task_id || !self.in_task {
            return;
        }
        let Some(phase) = phase_from_wire(p.phase) else {
            return;
        };
        let a = Announce {
            phase,
            epoch: p.phase_epoch,
            aborting: p.aborting,
        };
        // The leader's entry on this robot's clock; never in the future.
        let began = (p.since_ns as i64).wrapping_add(offset).max(0) as u64;
        self.take_announce(now, a, began.min(now));
    }

    fn take_announce(&mut self, now: u64, a: Announce, team_entered_at: u64) {
        let Some(w) = &mut self.whole else { return };
        w.began_at.get_or_insert(now);
        if w.member.on_announce(a) {
            w.team_entered_at = team_entered_at;
            w.entered_at = now;
            w.holds_since = None;
            w.lift_from = w.lift_cmd;
            w.squeeze_from = w.squeeze;
            w.retreat_from = None;
            self.notes.push((
                now,
                Note::Phase {
                    phase: a.phase,
                    aborting: a.aborting,
                },
            ));
        }
    }

    /// A member's confirmation in its Status, at the leader.
    pub(super) fn on_phase_status(&mut self, from: u16, st: &m::Status) {
        let Some(w) = &mut self.whole else { return };
        let (Some(l), Some(phase)) = (&mut w.leader, phase_from_wire(st.phase)) else {
            return;
        };
        if st.flags.contains(m::StatusFlags::PHASE_DONE) {
            l.on_confirm(
                from,
                Confirm {
                    phase,
                    epoch: st.phase_epoch,
                },
            );
        }
    }

    /// This robot took the lead (a handover): it resumes the team's phases under a newer
    /// epoch from the newest announcement it holds.
    pub(super) fn resume_phases(&mut self) {
        let ids = self.member_ids();
        if let Some(w) = &mut self.whole
            && let Some(last) = w.member.announced()
        {
            w.leader = Some(PhaseLeader::resume(w.cfg.kind, ids, last));
        }
    }

    /// This robot stepped down: it announces nothing more.
    pub(super) fn drop_phases(&mut self) {
        if let Some(w) = &mut self.whole {
            w.leader = None;
        }
    }

    /// The leader's announcement to send this bus tick.
    pub(super) fn phase_message(&self, now: u64) -> Option<m::Phase> {
        // `since_ns`: when the leader entered the phase it announces (its own member's entry).
        let w = self.whole.as_ref()?;
        let a = w.leader.as_ref()?.announce();
        Some(m::Phase {
            task_id: self.mission.task_id,
            phase: phase_to_wire(Some(a.phase)),
            phase_epoch: a.epoch,
            aborting: a.aborting,
            since_ns: if w.member.phase() == Some(a.phase) {
                w.team_entered_at
            } else {
                now
            },
        })
    }

    /// The phase part of this robot's Status: the phase, its epoch, done.
    pub(super) fn phase_status(&self) -> (m::TaskPhase, u32, bool) {
        match &self.whole {
            Some(w) => (
                phase_to_wire(w.phase()),
                w.member.announced().map_or(0, |a| a.epoch),
                w.member.is_done(),
            ),
            None => (m::TaskPhase::Idle, 0, false),
        }
    }

    /// Whether a whole task is over for this robot (it confirmed... it reached `Done`).
    pub(super) fn whole_finished(&self) -> Option<bool> {
        self.whole.as_ref().map(|w| w.phase() == Some(Phase::Done))
    }

    /// Whether the leader may start the motion plan: always without a whole task; with one,
    /// once the team is in carry or march.
    pub(super) fn motion_allowed(&self) -> bool {
        match &self.whole {
            None => true,
            Some(w) => matches!(w.phase(), Some(Phase::Carry | Phase::March)),
        }
    }

    /// The leader's side of a tick: its own confirmation, the next phase, an abort.
    fn lead_phases(&mut self, now: u64) {
        let id = self.cfg.id;
        let stopped_for_abort = match self.stop {
            Some((r, _)) => r != m::StopReason::TaskComplete,
            None => false,
        };
        let all_stopping = self.all_seen_stopping();
        let Some(w) = &mut self.whole else { return };
        let at_rest = w.rest_since.is_some();
        let mine = w.member.confirm();
        let Some(l) = &mut w.leader else { return };
        if let Some(c) = mine {
            l.on_confirm(id, c);
        }
        // The abort waits until the stop is over everywhere this robot can tell: it at rest,
        // every member showing the stop (or the operator's abort, with nothing moving).
        // A grasp that does not hold in time (an arm that finds no face, a squeeze that does not
        // build) aborts too: the tail from grasp lets go and backs away.
        let grasp_failed = l.phase() == Phase::Grasp
            && now.saturating_sub(w.entered_at) > (w.cfg.grasp_timeout_s * 1e9) as u64;
        let abort_due = (stopped_for_abort && at_rest && all_stopping)
            || (w.abort_asked && at_rest && (self.stop.is_none() || all_stopping))
            || grasp_failed;
        let from = l.phase();
        let aborted = abort_due && !l.announce().aborting;
        if abort_due {
            l.abort();
        }
        l.advance();
        let a = l.announce();
        if aborted {
            self.notes.push((now, Note::Aborted { from }));
        }
        self.take_announce(now, a, now);
    }

    /// The member's side of a tick: the set points of its phase and whether its part is done.
    pub(super) fn phase_tick(&mut self, now: u64, s: &Sensors) -> Option<PhaseOut> {
        self.whole.as_ref()?;
        // Rest detection from odometry.
        {
            let w = self.whole.as_mut()?;
            let moving = w.last_pose.is_some_and(|(t, p)| {
                let dt = now.saturating_sub(t) as f64 * 1e-9;
                dt > 0.0
                    && ((s.odometry.x - p.x).hypot(s.odometry.y - p.y) / dt > REST_SPEED
                        || palanquin_formation::pose::wrap_angle(s.odometry.theta - p.theta).abs()
                            / dt
                            > REST_SPEED)
            });
            w.dt = w
                .last_pose
                .map_or(0.0, |(t, _)| now.saturating_sub(t) as f64 * 1e-9);
            w.last_pose = Some((now, s.odometry));
            if moving {
                w.rest_since = None;
            } else if w.rest_since.is_none() {
                w.rest_since = Some(now);
            }
        }
        if self.leading {
            self.lead_phases(now);
        }
        let complete = self.stop == Some((m::StopReason::TaskComplete, 0));
        let centre = self.formation_centre();
        let me = self.me;
        let limits = (self.cfg.follower.v_max, self.cfg.follower.omega_max);
        let home = self.cfg.follower.look_ahead.home;
        let w = self.whole.as_mut()?;
        let cfg = w.cfg;
        let dt = w.dt;
        let since = now.saturating_sub(w.entered_at) as f64 * 1e-9;
        let settle = (cfg.settle_s * 1e9) as u64;
        let at_rest = w
            .rest_since
            .is_some_and(|t| now.saturating_sub(t) >= settle);
        let active = me.arm == m::ArmKind::Active;
        let preload = me.arm_setpoint.preload;
        let p_mag = (preload.fx as f64).hypot(preload.fy as f64);
        let along = |a: &m::ArmState| -> f64 {
            if p_mag <= 0.0 {
                0.0
            } else {
                (a.wrench.fx as f64 * preload.fx as f64 + a.wrench.fy as f64 * preload.fy as f64)
                    / p_mag
            }
        };
        let lift_ramp = |from: f64, to: f64| -> f64 {
            let t = (to - from).abs() / cfg.lift_speed.max(1e-6);
            // Smoothstep peaks at 1.5x the mean speed: stretch it to keep the speed.
            from + (to - from) * smooth(if t > 0.0 { since / (1.5 * t) } else { 1.0 })
        };
        let mut drive = None;
        let mut no_plan = false;
        let team_since = now.saturating_sub(w.team_entered_at) as f64 * 1e-9;
        let condition = match (w.phase(), &w.approach) {
            (Some(Phase::Gather), Some(Ok(plan))) => {
                // Drive the approach on the team's time base, then hold the station.
                let (p, tw) = plan
                    .at(me.id, team_since)
                    .unwrap_or((s.odometry, BodyTwist::default()));
                drive = Some(track(&p, &tw, &s.odometry, me.platform, &limits));
                let end = plan.duration(me.id).unwrap_or(0.0);
                team_since >= end && s.odometry.distance(&p) <= STATION_TOL_M && at_rest
            }
            (Some(Phase::Gather), Some(Err(_))) => {
                no_plan = true;
                false
            }
            (Some(Phase::Approach), _) if active => {
                // An active arm aligns on what it touches, not on odometry (which has drifted
                // over the approach): the platform moves until the palm rests at its home.
                let (d, centred) = centre_arm(s.arm.as_ref(), home, me.platform);
                drive = Some(d);
                centred && at_rest
            }
            (Some(Phase::Approach), Some(Ok(plan))) => {
                // Align on the station: hold its pose until within tolerance, at rest.
                let end = plan.duration(me.id).unwrap_or(0.0);
                let (p, _) = plan
                    .at(me.id, end)
                    .unwrap_or((s.odometry, BodyTwist::default()));
                drive = Some(track(
                    &p,
                    &BodyTwist::default(),
                    &s.odometry,
                    me.platform,
                    &limits,
                ));
                let e = palanquin_formation::pose::wrap_angle(p.theta - s.odometry.theta).abs();
                s.odometry.distance(&p) <= STATION_TOL_M && e <= STATION_TOL_RAD && at_rest
            }
            (p, _) => match p {
                None => false,
                Some(Phase::Gather | Phase::Approach) => at_rest,
                Some(Phase::Grasp) => {
                    w.squeeze = w.squeeze_from
                        + (1.0 - w.squeeze_from) * smooth(since / cfg.squeeze_ramp_s.max(1e-3));
                    w.open = 0.0;
                    if active {
                        // The platform keeps the palm at home while the squeeze rises, so the
                        // squeeze is the preload (the look-ahead's job in the carry).
                        drive = Some(centre_arm(s.arm.as_ref(), home, me.platform).0);
                        w.squeeze >= 1.0
                            && s.arm
                                .is_some_and(|a| (along(&a) - p_mag).abs() <= cfg.force_tol * p_mag)
                    } else {
                        true
                    }
                }
                Some(Phase::Lift) => {
                    w.lift_cmd = lift_ramp(w.lift_from, cfg.lift_height);
                    lift_reached(s, cfg.lift_height, cfg.lift_tol)
                }
                Some(Phase::Carry | Phase::March) => complete && at_rest,
                Some(Phase::Lower) => {
                    // Down at the lift's speed until the object rests on whatever is under it
                    // (the load this effector carries is gone), then hold: the support need
                    // not be where it was picked up. Nothing under it within `lower_to`: the
                    // axis stops there, still loaded, and the team holds the object.
                    // (A load at or below zero is the palm pressing the resting object down.)
                    let unloaded = s.lift.is_none_or(|l| {
                        (l.load as f64) <= (cfg.load_gone * w.carried).max(LOAD_FLOOR_N)
                    });
                    // At least back to the grasp height: an effector that carries nothing now
                    // (the object hangs on the others) would otherwise stay up and catch it.
                    let down = w.lift_cmd <= 0.0 || s.lift.is_none();
                    if !(unloaded && down) {
                        w.lift_cmd = (w.lift_cmd - cfg.lift_speed * dt).max(cfg.lower_to);
                    }
                    unloaded && down
                }
                Some(Phase::Release) => {
                    let down = smooth(since / cfg.squeeze_ramp_s.max(1e-3));
                    w.squeeze = w.squeeze_from * (1.0 - down);
                    // The palm backs off only once the squeeze is gone, over half a second.
                    let back = smooth((since - cfg.squeeze_ramp_s) / 0.5);
                    w.open = cfg.open_gap_m * back;
                    if active {
                        back >= 1.0
                            && s.arm
                                .is_some_and(|a| along(&a).abs() <= cfg.force_tol * p_mag)
                    } else {
                        true
                    }
                }
                Some(Phase::Retreat | Phase::Disperse) => {
                    w.squeeze = 0.0;
                    let from = *w.retreat_from.get_or_insert(s.odometry);
                    let gone = (s.odometry.x - from.x).hypot(s.odometry.y - from.y);
                    let left = cfg.retreat_m - gone;
                    let dir = retreat_direction(&me, centre, me.platform);
                    let v = if left > 0.005 {
                        // Slow down over the last 10 cm.
                        cfg.retreat_speed * (left / 0.1).min(1.0)
                    } else {
                        0.0
                    };
                    drive = Some(BodyTwist {
                        vx: v * dir[0],
                        vy: v * dir[1],
                        omega: 0.0,
                    });
                    left <= 0.005 && at_rest
                }
                Some(Phase::Done) => {
                    w.squeeze = 0.0;
                    drive = Some(BodyTwist::default());
                    false
                }
            },
        };
        if no_plan && self.stop.is_none() {
            self.note(now, Note::PlanFailed);
            self.raise_stop(now, m::StopReason::Obstacle, self.cfg.id);
        }
        let w = self.whole.as_mut()?;
        if condition {
            let t = *w.holds_since.get_or_insert(now);
            if now.saturating_sub(t) >= settle && !w.member.is_done() {
                if w.phase() == Some(Phase::Lift) {
                    w.carried = s.lift.map_or(0.0, |l| (l.load as f64).max(0.0));
                }
                w.member.finish();
                if let Some(phase) = w.phase() {
                    self.notes.push((now, Note::PhaseDone { phase }));
                }
            }
        } else {
            w.holds_since = None;
        }
        Some(PhaseOut {
            drive,
            squeeze: w.squeeze,
            open: w.open,
            lift: w.lift_cmd,
        })
    }

    /// Supervision before the motion plan starts (supervision proper begins with it): a
    /// silent peer (at the leader, any member; at a follower, its leader) or a silent or
    /// faulted arm stops the team, which aborts the task.
    pub(super) fn supervise_phases(&mut self, now: u64, s: &Sensors) {
        let Some(began) = self.whole.as_ref().and_then(|w| w.began_at) else {
            return;
        };
        if self.started || self.stop.is_some() || !self.in_task {
            return;
        }
        let silent = if self.leading {
            self.silent_member(now, Some(began))
        } else {
            let heard = self
                .last_heard
                .get(&self.leader)
                .map_or(began, |&t| t.max(began));
            (now.saturating_sub(heard) > self.cfg.peer_timeout_ns).then_some(self.leader)
        };
        if let Some(peer) = silent {
            self.raise_stop(now, m::StopReason::PeerLost, peer);
            return;
        }
        self.supervise_arm(now, s);
    }

    /// The centre of the formation's stations (the formation frame), where the object is.
    fn formation_centre(&self) -> [f64; 2] {
        let n = self.mission.members.len().max(1) as f64;
        let (x, y) = self
            .mission
            .members
            .iter()
            .fold((0.0, 0.0), |(x, y), m| (x + m.offset.x, y + m.offset.y));
        [x / n, y / n]
    }
}

/// A load under this always counts as gone, N (ours: a load cell's resolution; an effector
/// that carried almost nothing of a light object still sees it land).
const LOAD_FLOOR_N: f64 = 0.05;

/// A station counts as reached within this, m and rad (ours: a tenth of the arm's stroke).
const STATION_TOL_M: f64 = 0.01;
const STATION_TOL_RAD: f64 = 0.02;

/// Follows reference pose `r` with body twist `tw` from odometry pose `p`: the reference's
/// twist fed forward plus pose feedback in the body frame (a differential drive by Kanayama's
/// law: it cannot move sideways, so its lateral error turns it), within `(v_max, omega_max)`.
fn track(
    r: &Pose2,
    tw: &BodyTwist,
    p: &Pose2,
    platform: m::PlatformKind,
    limits: &(f64, f64),
) -> BodyTwist {
    const K_X: f64 = 1.0;
    const K_Y: f64 = 4.0;
    const K_THETA: f64 = 2.0;
    let (c, s) = (p.theta.cos(), p.theta.sin());
    let (dx, dy) = (r.x - p.x, r.y - p.y);
    let (ex, ey) = (c * dx + s * dy, -s * dx + c * dy);
    let et = palanquin_formation::pose::wrap_angle(r.theta - p.theta);
    // The reference's twist is in its own body frame: turn it into ours.
    let (ce, se) = (et.cos(), et.sin());
    let (vx_r, vy_r) = (ce * tw.vx - se * tw.vy, se * tw.vx + ce * tw.vy);
    let (vmax, wmax) = *limits;
    let clamp = |v: f64, m: f64| v.clamp(-m, m);
    match platform {
        m::PlatformKind::Omni => BodyTwist {
            vx: clamp(vx_r + K_X * ex, vmax),
            vy: clamp(vy_r + K_X * ey, vmax),
            omega: clamp(tw.omega + K_THETA * et, wmax),
        },
        m::PlatformKind::Diff => {
            let v = tw.vx;
            BodyTwist {
                vx: clamp(v * ce + K_X * ex, vmax),
                vy: 0.0,
                omega: clamp(tw.omega + K_Y * v * ey + K_THETA * se, wmax),
            }
        }
    }
}

/// A palm within this of its home counts as centred, m (ours: under the arm's 75 mm stroke
/// by far; 5 mm at the testbed's 525 N/m is a 2.6 N squeeze error).
const ARM_CENTRED_M: f64 = 0.005;
/// Gain and speed limit of the platform's arm centring, 1/s and m/s (ours: slow, the palm
/// presses on the object meanwhile).
const CENTRE_GAIN: f64 = 1.0;
const CENTRE_SPEED: f64 = 0.05;

/// The platform twist that brings the arm's palm back to `home` (arm frame: y along the
/// heading, x to the right), and whether it is there. A differential drive corrects along its
/// heading only (the arm takes the rest).
fn centre_arm(
    arm: Option<&m::ArmState>,
    home: [f64; 2],
    platform: m::PlatformKind,
) -> (BodyTwist, bool) {
    let Some(a) = arm else {
        return (BodyTwist::default(), false);
    };
    let (ex, ey) = (a.pose.x_a as f64 - home[0], a.pose.y_a as f64 - home[1]);
    let v = |e: f64| (CENTRE_GAIN * e).clamp(-CENTRE_SPEED, CENTRE_SPEED);
    // A palm pushed back (y below home) moves the platform back.
    let (vx, vy, centred) = match platform {
        m::PlatformKind::Omni => (v(ey), -v(ex), ex.hypot(ey) <= ARM_CENTRED_M),
        m::PlatformKind::Diff => (v(ey), 0.0, ey.abs() <= ARM_CENTRED_M),
    };
    (BodyTwist { vx, vy, omega: 0.0 }, centred)
}

/// Whether the lift axis reads within `tol` of `target` (a robot without a lift axis has
/// nothing to lift: reached).
fn lift_reached(s: &Sensors, target: f64, tol: f64) -> bool {
    s.lift
        .is_none_or(|l| (l.height as f64 - target).abs() <= tol)
}

/// The body-frame unit direction a member backs away in: away from the formation's centre;
/// a differential drive along its heading only (forward or back, whichever points away).
fn retreat_direction(me: &MemberTask, centre: [f64; 2], platform: m::PlatformKind) -> [f64; 2] {
    // In the formation frame the member sits at its offset, heading psi.
    let (dx, dy) = (me.offset.x - centre[0], me.offset.y - centre[1]);
    let d = dx.hypot(dy);
    let (ux, uy) = if d > 1e-6 {
        (dx / d, dy / d)
    } else {
        (-1.0, 0.0)
    };
    let (c, s) = (me.offset.psi.cos(), me.offset.psi.sin());
    // The away direction in the member's body frame.
    let bx = c * ux + s * uy;
    let by = -s * ux + c * uy;
    match platform {
        m::PlatformKind::Omni => [bx, by],
        m::PlatformKind::Diff => [if bx >= 0.0 { 1.0 } else { -1.0 }, 0.0],
    }
}
