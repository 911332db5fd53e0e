//! Supervision: the team stops (a Stop broadcast, repeated until every member shows it) when a
//! member's plan has run out of ride-through, this robot's arm is silent or faulted, the plan
//! cannot be kept, or the task is complete; progress along the waypoints is tracked for
//! replans.
//!
//! Ride-through, the one rule for silence in motion: a member that hears nothing drives on the
//! horizon it holds until only the team's stop is left of it (its ride-through end, the
//! horizon's end less T / 2; [`palanquin_follower::ride_through_end`]) and stops then, along
//! its path. The leader applies the same rule to each follower, with the horizon that
//! follower's last Status says it holds: at that instant a silent follower stops by itself (or,
//! its computer dead, its motor controller does: its last DriveCmd's watchdog time is that
//! instant and its schedule the path to it and the stop, [`crate::ahead`]), so the leader stops
//! the team then, not earlier. A silence is therefore ridden through for up to horizon - T / 2 -
//! one plan spacing (2.8 s with the default 4 s horizon and 2 s stop), and a member that loses
//! its arm stops at once. The two instants differ only when the follower took a newer plan
//! (one every plan spacing) whose every Status was lost before the silence: one plan spacing,
//! v times that out of place (README, "Stops keep the formation"). `peer_timeout_ns` now only
//! bounds a member's silence while the team is at rest (a later task's announcement).

use super::*;

/// A waypoint counts as passed (later replans start after it) once the formation frame is
/// this close, m (ours: under the testbed's smallest turn radius).
const WAYPOINT_REACHED_M: f64 = 0.5;

impl RobotCore {
    pub(super) fn raise_stop(&mut self, now: u64, reason: m::StopReason, member: u16) {
        self.raise_stop_from(now, now, reason, member, false);
    }

    /// The team stops, the stop having started at `start` (this robot's clock; a received
    /// Stop's send time): every member comes to rest along its path with the team's
    /// time-scaling from (nearly) the same start, so the formation is kept through the stop.
    ///
    /// Who is told: a stop this robot raises goes to every member; a stop it heard (`relayed`)
    /// goes on to every member from the leader (which repeats it until every member's Status
    /// shows it) and only to the leader from a follower, so that a stop costs each follower
    /// one datagram per tick whatever the team's size.
    pub(super) fn raise_stop_from(
        &mut self,
        now: u64,
        start: u64,
        reason: m::StopReason,
        member: u16,
        relayed: bool,
    ) {
        // Also when already stopping: a slightly earlier start aligns this robot's scaling.
        self.follower.stop_at(start.min(now));
        if self.stop.is_some() {
            return;
        }
        self.stop = Some((reason, member));
        self.note(now, Note::Stopped { reason, member });
        let dest = if relayed && !self.leading {
            self.leader
        } else {
            BROADCAST
        };
        self.send(
            dest,
            Message::Stop(m::Stop {
                reason,
                detail: 0,
                member,
            }),
        );
    }

    /// Leader announcing a later task: a listed member silent for longer than the peer
    /// timeout (e.g. one that went away without a Leave) stops the team before it moves.
    pub(super) fn await_members(&mut self, now: u64) {
        if !(self.leading && self.announcing && self.stop.is_none()) {
            return;
        }
        // Silence counts from the announcement at the earliest, so that the Task (and then
        // the Stop, in the new epoch) reaches every other member first.
        if let Some(peer) = self.silent_member(now, Some(self.announced_at)) {
            self.raise_stop(now, m::StopReason::PeerLost, peer);
        }
    }

    /// The first other member of the mission silent for longer than the peer timeout: heard
    /// last before `since` counts as heard at `since`; without `since`, a member never heard is
    /// not silent.
    pub(super) fn silent_member(&self, now: u64, since: Option<u64>) -> Option<u16> {
        self.mission
            .members
            .iter()
            .filter(|m| m.id != self.cfg.id)
            .find(|m| {
                let heard = match (self.last_heard.get(&m.id), since) {
                    (Some(&t), s) => Some(s.map_or(t, |s| t.max(s))),
                    (None, s) => s,
                };
                heard.is_some_and(|h| now.saturating_sub(h) > self.cfg.peer_timeout_ns)
            })
            .map(|m| m.id)
    }

    /// Leader: the first other member whose held horizon (as its last Status gave it; before
    /// any, the first horizon of the task) has no ride-through left at `now`.
    fn member_past_ride_through(&self, now: u64) -> Option<u16> {
        let span = self.cfg.planner.spacing_ns * (self.cfg.planner.samples.max(1) as u64 - 1);
        let t_end = self.planner.t_end_ns();
        let half = (self.cfg.follower.stop_duration_s * 0.5 * 1e9) as u64;
        self.mission
            .members
            .iter()
            .filter(|m| m.id != self.cfg.id)
            .find(|m| {
                let t0 = self
                    .held_plans
                    .get(&m.id)
                    .copied()
                    .unwrap_or(self.started_at);
                let end = t0 + span;
                // A horizon that reaches the goal ends at rest: no stop is ever due on it.
                let at_rest = t_end.is_some_and(|te| end >= te);
                !at_rest && now > end.saturating_sub(half)
            })
            .map(|m| m.id)
    }

    /// An active arm that is silent (its state withheld as stale) or reports a fault of its
    /// own stops the team.
    pub(super) fn supervise_arm(&mut self, now: u64, s: &Sensors) {
        if self.me.arm == m::ArmKind::Active {
            match s.arm {
                None => self.raise_stop(now, m::StopReason::LinkDown, self.cfg.id),
                Some(a) if arm_faulted(&a) => {
                    self.raise_stop(now, m::StopReason::ArmFault, self.cfg.id);
                }
                _ => {}
            }
        }
    }

    pub(super) fn supervise(&mut self, now: u64, s: &Sensors) {
        if self.stop.is_some() || !self.started || !self.in_task {
            return;
        }
        if self.leading
            && let Some(peer) = self.member_past_ride_through(now)
        {
            self.raise_stop(now, m::StopReason::PeerLost, peer);
            return;
        }
        self.supervise_arm(now, s);
        // Progress along the mission's waypoints (used by replans).
        if let Some((_, frame)) = self.follower.nominal(now) {
            while let Some(w) = self.mission.waypoints.get(self.next_wp) {
                let d = (w[0] - frame.pose.x).hypot(w[1] - frame.pose.y);
                let is_last = self.next_wp + 1 == self.mission.waypoints.len();
                if d < WAYPOINT_REACHED_M && !is_last {
                    self.next_wp += 1;
                } else {
                    break;
                }
            }
        }
        if self.leading {
            if self.replan_retry_at.is_some_and(|t| now >= t) {
                self.replan(now);
            }
            if let Handover::Granted(g) = self.handover
                && g.retry_due(now, self.cfg.grant_retry_ns)
            {
                self.grant(now, g.to, g.epoch);
            }
            if let Handover::Detouring { to, obstacle } = self.handover
                && self.obstacle_behind(now, &obstacle)
            {
                self.grant(now, to, self.epoch + 1);
            }
            if self.planner.finished(now) && matches!(self.handover, Handover::Idle) {
                self.raise_stop(now, m::StopReason::TaskComplete, 0);
            }
        }
    }
}
