//! Tasks and the roster: the sequence of tasks a core is given, who takes part in each (the
//! leader decides, by [`palanquin_leader::roster::next_roster`]), Joins and Leaves taken only
//! between tasks, and the audience of this robot's broadcasts.

use super::*;
use palanquin_leader::roster;

impl RobotCore {
    /// The current task's id.
    pub fn task_id(&self) -> u32 {
        self.mission.task_id
    }

    /// The current task's roster (member ids in the Task's order); empty while this robot is
    /// in no task.
    pub fn roster(&self) -> Vec<u16> {
        if self.in_task {
            self.mission.members.iter().map(|m| m.id).collect()
        } else {
            Vec::new()
        }
    }

    /// Whether this robot is in the current task's roster.
    pub fn in_task(&self) -> bool {
        self.in_task
    }

    /// Who the broadcasts of this tick should reach: `None` = every robot that may ever be a
    /// member (a robot in no task announces itself to all); otherwise the roster, plus (at
    /// the leader) robots asking to join and robots just released from the roster.
    pub fn bus_audience(&self) -> Option<Vec<u16>> {
        if !self.in_task {
            return None;
        }
        let mut ids: Vec<u16> = self
            .mission
            .members
            .iter()
            .map(|m| m.id)
            .chain(self.joins.keys().copied())
            .chain(self.departed.iter().copied())
            .filter(|&id| id != self.cfg.id)
            .collect();
        ids.sort_unstable();
        ids.dedup();
        Some(ids)
    }

    /// Whether this robot's part is over: the team stopped for a reason other than
    /// `TaskComplete`, or its last task is complete, or it is out of the team with no later
    /// task to join (a daemon may exit once at rest).
    pub fn finished(&self) -> bool {
        // A whole task is over when its phases are, an aborted one included.
        if let Some(done) = self.whole_finished() {
            return done;
        }
        if let Some((reason, _)) = self.stop
            && reason != m::StopReason::TaskComplete
            && self.in_task
        {
            return true;
        }
        if self.in_task {
            let later = self.task_index + 1 < self.tasks.len() && !self.no_next;
            self.stop.is_some() && !later
        } else {
            self.left || self.later_place().is_none()
        }
    }

    /// This robot wants out of the team. During a task it is deferred (noted) to the task's
    /// end, since every member holds the object; between tasks the Leave goes out at once. The
    /// leader cannot leave (refused, noted): it decides the roster.
    pub fn request_leave(&mut self, now: u64) {
        if !self.in_task {
            self.left = true;
            return;
        }
        if self.leading {
            let id = self.cfg.id;
            self.note(now, Note::LeaveRefused { member: id });
            return;
        }
        if !self.want_leave && self.stop.is_none() {
            let id = self.cfg.id;
            self.note(now, Note::LeaveDeferred { member: id });
        }
        self.want_leave = true;
    }

    /// The first later task in this robot's list that has a place for it.
    pub(super) fn later_place(&self) -> Option<&MemberTask> {
        self.tasks
            .iter()
            .skip(self.task_index + 1)
            .flat_map(|t| t.members.iter())
            .find(|m| m.id == self.cfg.id)
    }

    /// Whether this robot's list has a next task without a place for it (it then leaves).
    pub(super) fn next_task_without_me(&self) -> bool {
        self.tasks
            .get(self.task_index + 1)
            .is_some_and(|t| !t.members.iter().any(|m| m.id == self.cfg.id))
    }

    /// Begins task `index` with roster `members` in epoch `epoch`, led by `leader`: every
    /// per-task state starts afresh (the follower aligns to the new plan from where it is).
    pub(super) fn begin_task(
        &mut self,
        now: u64,
        index: usize,
        members: Vec<MemberTask>,
        epoch: u32,
        leader: u16,
    ) {
        let mut mission = self.tasks[index].clone();
        mission.members = members;
        mission.initial_leader = leader;
        if let Some(me) = mission.members.iter().find(|m| m.id == self.cfg.id) {
            self.me = *me;
        }
        let mut fcfg = self.cfg.follower.clone();
        fcfg.offset = self.me.offset;
        self.follower = Follower::new(fcfg);
        self.planner = FormationPlanner::new(self.cfg.planner.clone());
        self.leading = leader == self.cfg.id;
        if self.leading {
            self.follower.set_odom_kp(self.cfg.leader_odom_kp);
        }
        self.known = if self.leading {
            mission.known_obstacles.clone()
        } else {
            Vec::new()
        };
        self.epoch = epoch;
        self.leader = leader;
        self.leaders_seen.insert(epoch, leader);
        self.started = false;
        self.handover = Handover::Idle;
        self.stop = None;
        self.next_wp = 0;
        // Events of the finished task (its repeated Stop) must not go out in the new epoch.
        self.pending.clear();
        self.task_index = index;
        self.task_epoch = epoch;
        self.heard_in_task.clear();
        self.held_plans.clear();
        self.seen_stopping.clear();
        self.in_task = true;
        self.rest_since = None;
        self.announcing = self.leading;
        self.announced_at = now;
        self.handing_over = false;
        let n = mission.members.len().min(u8::MAX as usize) as u8;
        let task_id = mission.task_id;
        self.mission = mission;
        self.note(
            now,
            Note::TaskStarted {
                task_id,
                epoch,
                members: n,
            },
        );
    }

    /// Leader, between tasks: forms the next roster and starts the next task.
    pub(super) fn start_next_task(&mut self, now: u64) {
        let index = self.task_index + 1;
        let next = self.tasks[index].clone();
        let task_id = next.task_id;
        let old: Vec<u16> = self.mission.members.iter().map(|m| m.id).collect();
        if !next.members.iter().any(|m| m.id == self.cfg.id) {
            let id = self.cfg.id;
            self.note(
                now,
                Note::NoPlace {
                    member: id,
                    task_id,
                },
            );
            self.no_next = true;
            return;
        }
        let joins: Vec<u16> = self.joins.keys().copied().collect();
        let leaves: Vec<u16> = self.leaves.iter().copied().collect();
        let places: Vec<u16> = next.members.iter().map(|m| m.id).collect();
        let change = roster::next_roster(
            self.cfg.id,
            &old,
            &places,
            &joins,
            &leaves,
            next.initial_leader,
        );
        for &id in &change.no_place {
            self.note(
                now,
                Note::NoPlace {
                    member: id,
                    task_id,
                },
            );
        }
        for &id in &change.joined {
            self.note(
                now,
                Note::Joined {
                    member: id,
                    task_id,
                },
            );
        }
        for &id in &change.left {
            self.note(
                now,
                Note::Left {
                    member: id,
                    task_id,
                },
            );
        }
        let members: Vec<MemberTask> = next
            .members
            .iter()
            .filter(|m| change.members.contains(&m.id))
            .copied()
            .collect();
        self.departed = change.left;
        self.joins.clear();
        self.leaves.clear();
        let epoch = self
            .leaders_seen
            .keys()
            .next_back()
            .copied()
            .unwrap_or(0)
            .max(self.epoch)
            + 1;
        // The next task's own leader if it takes part, else this robot leads on. A handing
        // leader keeps announcing until it hears the new one in the new epoch.
        let leader = change.leader;
        self.begin_task(now, index, members, epoch, leader);
        self.handing_over = leader != self.cfg.id;
    }

    /// A Task of a later task (index `index` in this robot's list) from its leader.
    pub(super) fn on_next_task(
        &mut self,
        now: u64,
        index: usize,
        epoch: u32,
        t: &task_parts::WholeTask,
    ) {
        let task_id = t.task_id;
        let places = &self.tasks[index];
        let x0_of = |id: u16, fallback: m::ArmPose| {
            places
                .members
                .iter()
                .find(|p| p.id == id)
                .map_or(fallback, |p| p.arm_setpoint.x0)
        };
        let members: Vec<MemberTask> = t
            .members
            .iter()
            .map(|s| MemberTask {
                id: s.member,
                platform: s.platform,
                arm: s.arm,
                offset: wire::offset_from_wire(&s.formation),
                arm_setpoint: m::ArmSetpoint {
                    mode: s.arm_mode,
                    x0: x0_of(s.member, self.me.arm_setpoint.x0),
                    stiffness: s.stiffness,
                    preload: s.preload,
                    force: s.force_setpoint,
                },
            })
            .collect();
        let listed = members.iter().any(|m| m.id == self.cfg.id);
        let old: Vec<u16> = if self.in_task {
            self.mission.members.iter().map(|m| m.id).collect()
        } else {
            Vec::new()
        };
        if listed {
            for mb in &members {
                if !old.contains(&mb.id) && (self.in_task || mb.id == self.cfg.id) {
                    self.note(
                        now,
                        Note::Joined {
                            member: mb.id,
                            task_id,
                        },
                    );
                }
            }
            for &id in &old {
                if !members.iter().any(|m| m.id == id) {
                    self.note(
                        now,
                        Note::Left {
                            member: id,
                            task_id,
                        },
                    );
                }
            }
            self.begin_task(now, index, members, epoch, t.leader);
            if self.want_leave {
                // The Leave did not reach the leader in time: it waits for this task's end.
                let id = self.cfg.id;
                self.note(now, Note::LeaveDeferred { member: id });
            }
        } else {
            let id = self.cfg.id;
            if !self.in_task && !self.left {
                self.note(
                    now,
                    Note::NoPlace {
                        member: id,
                        task_id,
                    },
                );
            }
            if self.in_task {
                self.note(
                    now,
                    Note::Left {
                        member: id,
                        task_id,
                    },
                );
                if self.want_leave {
                    self.left = true;
                    self.want_leave = false;
                }
            }
            self.in_task = false;
            self.task_index = index;
            self.epoch = epoch;
            self.leader = t.leader;
            self.leaders_seen.entry(epoch).or_insert(t.leader);
            self.leading = false;
            self.started = false;
            self.pending.clear();
            self.held_plans.clear();
            self.seen_stopping.clear();
            let mut fcfg = self.cfg.follower.clone();
            fcfg.offset = self.me.offset;
            self.follower = Follower::new(fcfg);
        }
    }

    /// Leader, after `TaskComplete`: once its platform has rested for `start_delay_ns`, the
    /// next task of the sequence starts with the new roster.
    pub(super) fn between_tasks(&mut self, now: u64) {
        let complete = self.stop == Some((m::StopReason::TaskComplete, 0));
        if !(self.leading
            && self.in_task
            && complete
            && !self.no_next
            && self.task_index + 1 < self.tasks.len())
        {
            return;
        }
        if self.follower.mode() != Mode::Stopped {
            self.rest_since = None;
            return;
        }
        let since = *self.rest_since.get_or_insert(now);
        if now.saturating_sub(since) >= self.cfg.start_delay_ns {
            self.start_next_task(now);
        }
    }
}
