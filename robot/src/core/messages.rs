//! Message building: what this robot says at each bus tick (Plan and Task at the leader, a
//! handover request while asking, Join and Leave, Status, and the repeated events).

use super::*;

impl RobotCore {
    pub(super) fn send(&mut self, dest: u16, msg: Message) {
        // A newer event of the same kind for the same destination replaces the older one.
        self.pending
            .retain(|p| !(p.dest == dest && p.msg.kind() == msg.kind()));
        self.pending.push(Pending {
            dest,
            msg,
            left: self.cfg.event_repeats.max(1),
            until_stopped: matches!(msg, Message::Stop(_)),
        });
    }

    /// The datagrams to send at this bus tick: `(destination, message)`.
    pub fn poll_bus(&mut self, now: u64, odometry: &Pose2) -> Vec<(u16, Message)> {
        self.bus_ticks += 1;
        let mut out = Vec::new();
        if self.leading && self.started && self.stop.is_none() {
            let h = self.planner.horizon(now);
            out.push((
                BROADCAST,
                Message::Plan(wire::plan_to_wire(self.planner.plan_id(), &h)),
            ));
            let every = (self.cfg.bus_rate_hz * TASK_REPEAT_S).round().max(1.0) as u64;
            if (self.bus_ticks - 1).is_multiple_of(every) {
                // One part per repeat, in turn: what a follower receives does not grow with
                // the team (a team of N repeats its whole task every N / MAX_MEMBERS repeats).
                if let Some(t) = self.task_part((self.bus_ticks - 1) / every) {
                    out.push((BROADCAST, Message::Task(t)));
                }
            }
        }
        if self.leading
            && self.in_task
            && let Some(p) = self.phase_message(now)
        {
            out.push((BROADCAST, Message::Phase(p)));
        }
        if let Handover::Requesting { obstacle } = self.handover
            && !self.leading
            && self
                .pending
                .iter()
                .all(|p| p.msg.kind() != m::Kind::Handover)
        {
            // Keep asking until granted.
            self.request_lead(&obstacle);
        }
        if self.handing_over && self.heard_in_task.contains(&self.leader) {
            self.handing_over = false;
        }
        let announce = (self.leading && self.announcing) || self.handing_over;
        if announce && self.in_task && self.stop.is_none() {
            // A later task: announced every tick until every listed member has been heard (by
            // its leader; by the previous leader until it hears the new one), one part per
            // tick: a team of N hears the whole task every N / MAX_MEMBERS ticks.
            if let Some(t) = self.task_part(self.bus_ticks) {
                out.push((BROADCAST, Message::Task(t)));
            }
        }
        if !self.in_task && !self.left && self.later_place().is_some() {
            out.push((BROADCAST, Message::Join(self.join_message())));
        }
        let complete = self.stop == Some((m::StopReason::TaskComplete, 0));
        if self.in_task
            && !self.leading
            && complete
            && (self.want_leave || self.next_task_without_me())
        {
            out.push((
                self.leader,
                Message::Leave(m::Leave {
                    member: self.cfg.id,
                }),
            ));
        }
        // A follower's Status goes to its leader only (the leader alone supervises the team;
        // its Stop carries a member's loss to every member), so that what a follower sends and
        // receives does not grow with the team. The leader's goes to every member: it shows
        // each follower the stop has reached the leader.
        let status_to = if self.leading { BROADCAST } else { self.leader };
        out.push((status_to, Message::Status(self.status(now, odometry))));
        let all_stopping = self.all_seen_stopping();
        for p in &mut self.pending {
            out.push((p.dest, p.msg));
            p.left = p.left.saturating_sub(1);
        }
        // A Stop goes on until every member has shown that it stops (a member that missed a
        // burst of them still learns it), at least `event_repeats` times.
        self.pending
            .retain(|p| p.left > 0 || (p.until_stopped && !all_stopping));
        out
    }

    /// Whether the stop is known to have reached everyone this robot answers for: at the
    /// leader, every other member of the task has shown a stop in its Status; at a follower,
    /// the leader has (the leader then repeats it until every member shows it).
    pub(super) fn all_seen_stopping(&self) -> bool {
        if !self.leading {
            return self.seen_stopping.contains(&self.leader);
        }
        self.mission
            .members
            .iter()
            .all(|m| m.id == self.cfg.id || self.seen_stopping.contains(&m.id))
    }

    pub(super) fn join_message(&self) -> m::Join {
        let place = self.later_place().copied().unwrap_or(self.me);
        m::Join {
            member: self.cfg.id,
            platform: place.platform,
            arm: place.arm,
        }
    }

    /// Part `turn` modulo the number of parts of the task's Task datagrams: successive turns
    /// give every part in order.
    fn task_part(&self, turn: u64) -> Option<m::Task> {
        let parts = self.task_parts();
        let k = (turn % parts.len().max(1) as u64) as usize;
        parts.into_iter().nth(k)
    }

    /// The task's Task datagrams ([`task_parts::split`]).
    pub(super) fn task_parts(&self) -> Vec<m::Task> {
        let mut members = Vec::with_capacity(self.mission.members.len());
        for mt in &self.mission.members {
            members.push(m::MemberSpec {
                member: mt.id,
                platform: mt.platform,
                arm: mt.arm,
                formation: m::Pose2 {
                    x: mt.offset.x as f32,
                    y: mt.offset.y as f32,
                    theta: mt.offset.psi as f32,
                },
                preload: mt.arm_setpoint.preload,
                arm_mode: mt.arm_setpoint.mode,
                stiffness: mt.arm_setpoint.stiffness,
                force_setpoint: mt.arm_setpoint.force,
            });
        }
        // The mission's size is checked against the wire's limit when it is configured.
        task_parts::split(self.mission.task_id, self.leader, &members).unwrap_or_default()
    }

    pub(super) fn status(&self, now: u64, odometry: &Pose2) -> m::Status {
        let pose = self.pose_estimate(odometry).unwrap_or(*odometry);
        let mut flags = m::StatusFlags::empty();
        if self.stop.is_some() {
            flags.insert(m::StatusFlags::STOPPING);
        }
        let arm = self.last_arm;
        if arm.as_ref().is_some_and(arm_faulted) {
            flags.insert(m::StatusFlags::ARM_FAULT);
        }
        let age = self
            .follower
            .plan()
            .map_or(0, |p| now.saturating_sub(p.t0_ns));
        let (phase, phase_epoch, done) = self.phase_status();
        if done {
            flags.insert(m::StatusFlags::PHASE_DONE);
        }
        m::Status {
            pose: wire::pose_to_wire(&pose),
            twist: m::Twist2::default(),
            arm: arm.map(|a| a.pose).unwrap_or_default(),
            wrench: arm.map(|a| a.wrench).unwrap_or_default(),
            role: if self.leading {
                m::Role::Leader
            } else {
                m::Role::Follower
            },
            plan_id: self.follower.plan_id().unwrap_or(0),
            plan_age_ns: age,
            flags,
            health: if self.stop.is_some() {
                m::Health::Degraded
            } else {
                m::Health::Ok
            },
            phase,
            phase_epoch,
        }
    }
}
