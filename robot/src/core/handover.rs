//! Handover and epochs: a follower that sees an obstacle the plan does not clear asks for the
//! lead; the leader grants the next epoch to exactly one robot (re-sent until confirmed); the
//! grantee adopts the plan, replans around the obstacle and, once the obstacle is behind the
//! whole footprint, hands the lead back the same way (the rules of a grant and of the hand-back
//! are the leader role's, [`palanquin_leader::handover`]).

use super::*;
use palanquin_leader::handover::{self, Grant};

/// The step at which a kept plan is checked against the known obstacles, ns (ours: 5 cm at
/// the testbed's 1 m/s at most, under every footprint circle's radius).
const CLEAR_CHECK_STEP_NS: u64 = 50_000_000;

/// A failed replan, its current plan kept, is tried again this much later, ns (ours: a few
/// centimetres of progress at the testbed's speeds, well inside a 4 s horizon).
const REPLAN_RETRY_NS: u64 = 500_000_000;

impl RobotCore {
    pub(super) fn step_down(&mut self, now: u64, epoch: u32, leader: u16) {
        self.epoch = epoch;
        self.leader = leader;
        self.leaders_seen.entry(epoch).or_insert(leader);
        if self.leading {
            self.leading = false;
            self.drop_phases();
            self.follower.set_odom_kp(self.cfg.follower.odom_kp);
            self.note(now, Note::Follows { epoch, leader });
        }
        if matches!(self.handover, Handover::Granted(_)) {
            self.handover = Handover::Idle;
        }
    }

    pub(super) fn take_lead(
        &mut self,
        now: u64,
        epoch: u32,
        reason_obstacle: Option<Obstacle>,
        hand_back_to: Option<u16>,
    ) {
        let Some(plan) = self.follower.plan().cloned() else {
            return;
        };
        // Members not yet heard with a plan count from the plan adopted: a follower's Status
        // went to the previous leader, so what this robot holds of it (from an earlier turn
        // as leader) is stale.
        self.started_at = plan.t0_ns;
        self.held_plans.clear();
        self.planner
            .adopt(plan, self.follower.plan_id().unwrap_or(0));
        // Bumpless transfer: from now on this robot tracks the plan by odometry.
        let odometry = self.last_odometry;
        self.follower.realign(now, &odometry);
        self.leading = true;
        self.epoch = epoch;
        self.leader = self.cfg.id;
        self.leaders_seen.entry(epoch).or_insert(self.cfg.id);
        self.follower.set_odom_kp(self.cfg.leader_odom_kp);
        if let Some(o) = reason_obstacle {
            self.known.push(o);
        }
        self.handover = match (hand_back_to, reason_obstacle) {
            (Some(to), Some(obstacle)) => Handover::Detouring { to, obstacle },
            _ => Handover::Idle,
        };
        self.resume_phases();
        self.note(now, Note::Leads { epoch });
        self.send(BROADCAST, Message::Handover(m::Handover::Confirm { epoch }));
        self.replan(now);
    }

    pub(super) fn replan(&mut self, now: u64) {
        let wps: Vec<[f64; 2]> =
            self.mission.waypoints[self.next_wp.min(self.mission.waypoints.len())..].to_vec();
        if wps.is_empty() {
            return;
        }
        let retrying = self.replan_retry_at.take().is_some();
        if self.planner.replan(now, &wps, &self.known).is_err() {
            if !retrying {
                self.note(now, Note::PlanFailed);
            }
            // Keep the current plan if it still clears everything known, and try again from
            // further along it (the route around an obstacle depends on where the team is);
            // stop if it does not.
            if self.current_plan_clear(now) {
                self.replan_retry_at = Some(now + REPLAN_RETRY_NS);
            } else {
                self.raise_stop(now, m::StopReason::Obstacle, self.cfg.id);
            }
        }
    }

    pub(super) fn on_handover(&mut self, now: u64, from: u16, epoch: u32, h: m::Handover) {
        match h {
            m::Handover::Request { obstacle, .. } => {
                if self.leading && matches!(self.handover, Handover::Idle) && self.stop.is_none() {
                    let center = [f64::from(obstacle.x), f64::from(obstacle.y)];
                    self.known.push(handover::requested_obstacle(center));
                    self.grant(now, from, self.epoch + 1);
                }
            }
            m::Handover::Grant { to, new_epoch } => {
                if epoch < self.epoch || new_epoch <= self.epoch {
                    return;
                }
                if to == self.cfg.id && !self.leading {
                    let (obstacle, back) = match self.handover {
                        Handover::Requesting { obstacle } => (Some(obstacle), Some(from)),
                        _ => (None, None),
                    };
                    self.take_lead(now, new_epoch, obstacle, back);
                } else {
                    self.leaders_seen.entry(new_epoch).or_insert(to);
                }
            }
            m::Handover::Confirm { epoch: e } => {
                if e > self.epoch || (e == self.epoch && self.leading && from != self.cfg.id) {
                    self.step_down(now, e, from);
                }
            }
        }
    }

    /// Grants the lead of `epoch` to `to` (re-sent until the new epoch is heard; never to
    /// another robot for the same epoch).
    pub(super) fn grant(&mut self, now: u64, to: u16, epoch: u32) {
        self.handover = Handover::Granted(Grant {
            to,
            epoch,
            sent_ns: now,
        });
        self.send(
            to,
            Message::Handover(m::Handover::Grant {
                to,
                new_epoch: epoch,
            }),
        );
    }

    /// True if the footprint, swept along the current plan from `now` to its end, touches no
    /// known obstacle.
    pub(super) fn current_plan_clear(&self, now: u64) -> bool {
        let Some(end) = self.planner.t_end_ns() else {
            return false;
        };
        let mut t = now;
        while t <= end {
            let pose = self.planner.state_at(t).pose;
            let touches = self.cfg.planner.footprint.iter().any(|f| {
                palanquin_formation::obstacle::clearance(
                    &self.known,
                    pose.transform_point(f.center),
                ) < f.radius
            });
            if touches {
                return false;
            }
            t += CLEAR_CHECK_STEP_NS;
        }
        true
    }

    /// True when every footprint circle is past the obstacle (behind it along the heading).
    pub(super) fn obstacle_behind(&self, now: u64, o: &Obstacle) -> bool {
        let frame = self.planner.state_at(now).pose;
        handover::obstacle_behind(
            &frame,
            o,
            &self.cfg.planner.footprint,
            self.cfg.planner.clearance,
        )
    }

    pub(super) fn look(&mut self, now: u64, scan: &Scan, odometry: &Pose2) {
        if self.stop.is_some() {
            return;
        }
        let (Some(est), Some(plan), Some((_, frame))) = (
            self.pose_estimate(odometry),
            self.follower.plan(),
            self.follower.nominal(now),
        ) else {
            return;
        };
        let fp = &self.cfg.planner.footprint;
        let pts = detect::off_formation(detect::returns(scan, &est), &frame.pose, fp);
        let seen = detect::clusters(&pts, [est.x, est.y], &self.cfg.detect);
        let Some(threat) = detect::threat(&seen, &self.known, plan, now, fp, &self.cfg.detect)
        else {
            return;
        };
        if self.leading {
            self.known.push(threat);
            self.replan(now);
        } else if matches!(self.handover, Handover::Idle) {
            self.handover = Handover::Requesting { obstacle: threat };
            self.note(
                now,
                Note::Requested {
                    at: center(&threat),
                },
            );
            self.request_lead(&threat);
        }
    }

    /// Asks the leader for the lead because of `obstacle` (sent until granted).
    pub(super) fn request_lead(&mut self, obstacle: &Obstacle) {
        let c = center(obstacle);
        let leader = self.leader;
        self.send(
            leader,
            Message::Handover(m::Handover::Request {
                reason: m::HandoverReason::Obstacle,
                obstacle: m::Point2 {
                    x: c[0] as f32,
                    y: c[1] as f32,
                },
            }),
        );
    }
}

/// An obstacle's centre (plan frame).
fn center(o: &Obstacle) -> [f64; 2] {
    match *o {
        Obstacle::Circle { center, .. } | Obstacle::Box { center, .. } => center,
    }
}
