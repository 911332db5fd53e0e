//! The robot's role state machine: one per robot, the same in `palanquin sim` and in `robotd`.
//!
//! A robot is a leader or a follower of the current **leadership epoch**:
//! - The leader plans the formation frame's trajectory ([`FormationPlanner`]) and publishes its
//!   horizon as `Plan`, and the task as `Task`. It drives its own platform along the plan like
//!   any member (the formation frame is the task's frame, fixed through handovers, so a change
//!   of leader changes who plans, not what the plan describes).
//! - A follower takes the newest plan of the newest epoch and tracks its place in it
//!   ([`Follower`]).
//!
//! **Handover** (paper, experiment 3). A follower whose range sensor sees an obstacle that the
//! plan's swept footprint does not clear sends `Handover::Request` (repeated until answered).
//! The leader answers with one `Grant { to, new_epoch = epoch + 1 }` (re-sent, never to anyone
//! else for that epoch) and keeps publishing its plan until the grantee's first message of the
//! new epoch. The grantee adopts the plan it holds, replans around the obstacle from a splice
//! point ahead (continuous pose and velocity), publishes under the new epoch and sends
//! `Confirm`. When the obstacle is behind the whole footprint it hands the lead back the same
//! way. Safety under loss: a robot publishes plans only in an epoch it was granted (or epoch 1
//! as the task's leader); everyone follows the highest epoch; a leader that sees a higher epoch
//! steps down; so no two leaders are ever followed in the same epoch.
//!
//! **Stops.** Any robot that sees a reason (peer silent, plan horizon exhausted, arm fault,
//! task complete) broadcasts `Stop`, repeatedly; everyone who hears it brakes to rest.
//!
//! **Roster** (a robot joins or leaves between tasks). A core may be given a sequence of
//! tasks ([`RobotCore::with_tasks`]); each [`Mission`]'s `members` are the places that task
//! has. The leader is the authority on who takes part (the roster): a robot not in the
//! current task that has a place in a later task of its own list sends `Join` at the bus rate
//! until a `Task` lists it; a member whose list's next task has no place for it (or that
//! called [`RobotCore::request_leave`]) sends `Leave` at the bus rate once the task is
//! complete. Both are only *taken* between tasks: after `TaskComplete`, once its own platform
//! has been at rest for `start_delay_ns`, the leader forms the next roster (previous roster,
//! plus Joins, minus Leaves, restricted to the next task's places), and starts the next task
//! in a new epoch with a `Task` listing it (repeated every bus tick until every listed member
//! has been heard in that epoch). The next task is led by its mission's `initial_leader` if
//! that robot is in the new roster (the Task names it; the previous leader repeats the Task
//! until it hears the new leader in the new epoch), else by the previous task's leader. Members adopt the roster from that `Task`; supervision,
//! readiness and [`RobotCore::bus_audience`] follow it, so a member that left and went silent
//! never stops the team, and one that joined is supervised. During a task a `Leave` is
//! deferred (noted; the member stays supervised: it holds the object). Epochs keep rising
//! across tasks, so a late datagram of a finished task (a repeated `Stop`) is recognised and
//! ignored. With one task and no Join or Leave, the core behaves exactly as without roster.
//!
//! Logic without IO: time and inputs are passed in; outputs are returned.

use crate::detect::{self, DetectConfig, Scan};
use crate::wire;
use palanquin_follower::{Event, Follower, FollowerConfig, FollowerInput, Mode, PlatformKind};
use palanquin_formation::drive::BodyTwist;
use palanquin_formation::member::Offset;
use palanquin_formation::obstacle::Obstacle;
use palanquin_formation::pose::Pose2;
use palanquin_leader::planner::{FormationPlanner, PlannerConfig};
use palanquin_proto::bounded::BoundedList;
use palanquin_proto::header::BROADCAST;
use palanquin_proto::message::{self as m, Message};
use palanquin_proto::receive::Accepted;
use std::collections::{BTreeMap, BTreeSet};

/// One member's part in the task (what the leader's `Task` carries, plus the footprint).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MemberTask {
    /// Member id.
    pub id: u16,
    /// Platform kind.
    pub platform: m::PlatformKind,
    /// Arm kind.
    pub arm: m::ArmKind,
    /// Nominal pose in the formation frame.
    pub offset: Offset,
    /// The arm's set point (mode, x0, stiffness, preload, force).
    pub arm_setpoint: m::ArmSetpoint,
}

/// The mission every member is given.
#[derive(Clone, Debug, PartialEq)]
pub struct Mission {
    /// Task id.
    pub task_id: u32,
    /// The member that leads at the start (epoch 1).
    pub initial_leader: u16,
    /// Every member, leader included.
    pub members: Vec<MemberTask>,
    /// Start pose of the formation frame (plan frame).
    pub start: Pose2,
    /// Waypoints of the formation frame, the goal last.
    pub waypoints: Vec<[f64; 2]>,
    /// Obstacles the initial leader knows of.
    pub known_obstacles: Vec<Obstacle>,
}

/// Parameters of one robot.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotConfig {
    /// This robot's member id.
    pub id: u16,
    /// Its platform tracker (the offset is taken from the mission).
    pub follower: FollowerConfig,
    /// Odometry feedback gain while leading, 1/s (a follower uses its arm instead).
    pub leader_odom_kp: f64,
    /// The planner (used while leading).
    pub planner: PlannerConfig,
    /// Obstacle detection.
    pub detect: DetectConfig,
    /// A peer silent for longer than this stops the team, ns.
    pub peer_timeout_ns: u64,
    /// Delay from "every member heard" to the start of motion, ns.
    pub start_delay_ns: u64,
    /// Bus ticks over which an event message (handover, stop) is repeated.
    pub event_repeats: u32,
    /// A grant not confirmed within this is re-sent, ns.
    pub grant_retry_ns: u64,
}

/// Measurements for one control tick.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Sensors {
    /// Odometry pose (own odometry frame).
    pub odometry: Pose2,
    /// The arm firmware's latest state, if this robot has one and it is fresh.
    pub arm: Option<m::ArmState>,
    /// A new range scan, if one arrived since the last tick.
    pub scan: Option<Scan>,
}

/// What one control tick decides.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Actions {
    /// Platform velocity command.
    pub drive: BodyTwist,
    /// The arm's set point (sent every tick; latest-value).
    pub arm_setpoint: Option<m::ArmSetpoint>,
    /// The reference point Q (plan frame), for telemetry.
    pub q_ref: [f64; 2],
    /// The feed-forward part of the drive command.
    pub feed_forward: BodyTwist,
}

/// Something the robot did, for the report.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Note {
    /// This robot became leader of `epoch`.
    Leads {
        /// Epoch.
        epoch: u32,
    },
    /// This robot stepped down (someone else leads `epoch`).
    Follows {
        /// Epoch.
        epoch: u32,
        /// The new leader.
        leader: u16,
    },
    /// This robot asked for the lead because of an obstacle at `at`.
    Requested {
        /// Obstacle centre (plan frame).
        at: [f64; 2],
    },
    /// The team stops.
    Stopped {
        /// Why.
        reason: m::StopReason,
        /// Concerning which member (0 = team).
        member: u16,
    },
    /// A plan could not be made.
    PlanFailed,
    /// The leader heard `member` ask to join: it is taken at the next task (never mid-task).
    JoinDeferred {
        /// Who asked.
        member: u16,
    },
    /// A Leave from `member` (this robot's own, or one the leader heard) during a task: taken
    /// at the task's end; until then the member is supervised as before.
    LeaveDeferred {
        /// Who asked.
        member: u16,
    },
    /// The leader cannot leave: it decides the roster (hand the lead over first).
    LeaveRefused {
        /// The leader.
        member: u16,
    },
    /// Task `task_id` begins with `members` robots in epoch `epoch` (started by the leader or
    /// adopted from its Task).
    TaskStarted {
        /// Task id.
        task_id: u32,
        /// Its first epoch.
        epoch: u32,
        /// Robots in its roster.
        members: u8,
    },
    /// `member` is in the roster of `task_id` and was not in the previous task's.
    Joined {
        /// The member.
        member: u16,
        /// The task.
        task_id: u32,
    },
    /// `member` is not in the roster of `task_id` (it left, or that task has no place for it).
    Left {
        /// The member.
        member: u16,
        /// The task.
        task_id: u32,
    },
    /// `member` asked to join or stay, but task `task_id` has no place for it.
    NoPlace {
        /// The member.
        member: u16,
        /// The task.
        task_id: u32,
    },
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Handover {
    Idle,
    /// Follower asking for the lead.
    Requesting {
        obstacle: Obstacle,
    },
    /// Leader that granted `epoch` to `to`, still publishing until it hears the new epoch.
    Granted {
        to: u16,
        epoch: u32,
        sent_ns: u64,
    },
    /// Temporary leader that will hand the lead back to `to` past `obstacle`.
    Detouring {
        to: u16,
        obstacle: Obstacle,
    },
}

#[derive(Clone, Copy, Debug)]
struct Pending {
    dest: u16,
    msg: Message,
    left: u32,
}

/// The role state machine of one robot.
#[derive(Clone, Debug)]
pub struct RobotCore {
    cfg: RobotConfig,
    mission: Mission,
    me: MemberTask,
    leading: bool,
    epoch: u32,
    leader: u16,
    /// Who was seen leading each epoch (for the "never two leaders" invariant).
    leaders_seen: BTreeMap<u32, u16>,
    conflicts: u64,
    planner: FormationPlanner,
    follower: Follower,
    started: bool,
    last_heard: BTreeMap<u16, u64>,
    handover: Handover,
    stop: Option<(m::StopReason, u16)>,
    known: Vec<Obstacle>,
    next_wp: usize,
    pending: Vec<Pending>,
    notes: Vec<(u64, Note)>,
    bus_ticks: u64,
    last_arm: Option<m::ArmState>,
    last_odometry: Pose2,
    max_plan_age_ns: u64,
    /// Every task of the sequence, as this robot's list gives them (places per task).
    tasks: Vec<Mission>,
    /// Index in `tasks` of the current (or last) task.
    task_index: usize,
    /// Whether this robot is in the current task's roster.
    in_task: bool,
    /// The current task's first epoch (0 for the first task: every epoch counts).
    task_epoch: u32,
    /// Members heard in the current task's epochs (readiness).
    heard_in_task: BTreeSet<u16>,
    /// Leader: Joins heard (member -> its Join), taken at the next task.
    joins: BTreeMap<u16, m::Join>,
    /// Leader: Leaves heard, taken at the next task.
    leaves: BTreeSet<u16>,
    /// Leader: members removed at the last roster change (still sent the task's broadcasts,
    /// so they hear the Task that releases them).
    departed: Vec<u16>,
    /// Leader: a later task's Task is repeated every bus tick until it has started.
    announcing: bool,
    /// This robot wants out after the current task.
    want_leave: bool,
    /// This robot left (a Task without it followed its Leave): it does not ask to join again.
    left: bool,
    /// Leader: at rest after a TaskComplete since.
    rest_since: Option<u64>,
    /// Leader: the next task cannot be led by it (no place for it): the sequence ends here.
    no_next: bool,
    /// Leader: when the current task was announced.
    announced_at: u64,
    /// The previous task's leader, having named another leader for this task: it repeats the
    /// Task until it hears that leader in this task's epochs.
    handing_over: bool,
}

impl RobotCore {
    /// A robot of `mission` with parameters `cfg`. Returns `None` if `cfg.id` is not a member.
    pub fn new(cfg: RobotConfig, mission: Mission) -> Option<Self> {
        if !mission.members.iter().any(|m| m.id == cfg.id) {
            return None;
        }
        Self::with_tasks(cfg, vec![mission])
    }

    /// A robot of a sequence of tasks (the first is the team's first task; its `members` are
    /// the first roster). A robot that is not in the first task starts on standby and asks to
    /// join. Returns `None` if `tasks` is empty or `cfg.id` has a place in none of them.
    pub fn with_tasks(cfg: RobotConfig, tasks: Vec<Mission>) -> Option<Self> {
        let first = tasks.first()?.clone();
        let in_task = first.members.iter().any(|m| m.id == cfg.id);
        let me = *tasks
            .iter()
            .flat_map(|t| t.members.iter())
            .find(|m| m.id == cfg.id)?;
        let mut fcfg = cfg.follower.clone();
        fcfg.offset = me.offset;
        let leading = in_task && first.initial_leader == cfg.id;
        let mut follower = Follower::new(fcfg);
        if leading {
            follower.set_odom_kp(cfg.leader_odom_kp);
        }
        let known = if leading {
            first.known_obstacles.clone()
        } else {
            Vec::new()
        };
        Some(RobotCore {
            planner: FormationPlanner::new(cfg.planner.clone()),
            follower,
            me,
            leading,
            epoch: 1,
            leader: first.initial_leader,
            leaders_seen: BTreeMap::from([(1, first.initial_leader)]),
            conflicts: 0,
            started: false,
            last_heard: BTreeMap::new(),
            handover: Handover::Idle,
            stop: None,
            known,
            next_wp: 0,
            pending: Vec::new(),
            notes: Vec::new(),
            bus_ticks: 0,
            last_arm: None,
            last_odometry: Pose2::default(),
            max_plan_age_ns: 0,
            cfg,
            mission: first,
            tasks,
            task_index: 0,
            in_task,
            task_epoch: 0,
            heard_in_task: BTreeSet::new(),
            joins: BTreeMap::new(),
            leaves: BTreeSet::new(),
            departed: Vec::new(),
            announcing: false,
            want_leave: false,
            left: false,
            rest_since: None,
            no_next: false,
            announced_at: 0,
            handing_over: false,
        })
    }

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
    fn later_place(&self) -> Option<&MemberTask> {
        self.tasks
            .iter()
            .skip(self.task_index + 1)
            .flat_map(|t| t.members.iter())
            .find(|m| m.id == self.cfg.id)
    }

    /// Whether this robot's list has a next task without a place for it (it then leaves).
    fn next_task_without_me(&self) -> bool {
        self.tasks
            .get(self.task_index + 1)
            .is_some_and(|t| !t.members.iter().any(|m| m.id == self.cfg.id))
    }

    /// Begins task `index` with roster `members` in epoch `epoch`, led by `leader`: every
    /// per-task state starts afresh (the follower aligns to the new plan from where it is).
    fn begin_task(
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
    fn start_next_task(&mut self, now: u64) {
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
        let mut members = Vec::new();
        for slot in &next.members {
            let stays = old.contains(&slot.id) && !self.leaves.contains(&slot.id);
            if slot.id == self.cfg.id || stays || self.joins.contains_key(&slot.id) {
                members.push(*slot);
            }
        }
        let asked: Vec<u16> = old
            .iter()
            .copied()
            .filter(|id| !self.leaves.contains(id))
            .chain(self.joins.keys().copied())
            .collect();
        for id in asked {
            if !members.iter().any(|m| m.id == id) {
                self.note(
                    now,
                    Note::NoPlace {
                        member: id,
                        task_id,
                    },
                );
            }
        }
        for mb in &members {
            if !old.contains(&mb.id) {
                self.note(
                    now,
                    Note::Joined {
                        member: mb.id,
                        task_id,
                    },
                );
            }
        }
        self.departed = old
            .iter()
            .copied()
            .filter(|id| !members.iter().any(|m| m.id == *id))
            .collect();
        for &id in &self.departed.clone() {
            self.note(
                now,
                Note::Left {
                    member: id,
                    task_id,
                },
            );
        }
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
        let leader = if members.iter().any(|m| m.id == next.initial_leader) {
            next.initial_leader
        } else {
            self.cfg.id
        };
        self.begin_task(now, index, members, epoch, leader);
        self.handing_over = leader != self.cfg.id;
    }

    /// A Task of a later task (index `index` in this robot's list) from its leader.
    fn on_next_task(&mut self, now: u64, index: usize, epoch: u32, t: &m::Task) {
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
            .as_slice()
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
            let mut fcfg = self.cfg.follower.clone();
            fcfg.offset = self.me.offset;
            self.follower = Follower::new(fcfg);
        }
    }

    /// This robot's id.
    pub fn id(&self) -> u16 {
        self.cfg.id
    }

    /// The epoch this robot believes in (stamp outgoing datagrams with it).
    pub fn epoch(&self) -> u32 {
        self.epoch
    }

    /// True while this robot leads.
    pub fn is_leader(&self) -> bool {
        self.leading
    }

    /// The leader of the current epoch as this robot knows it.
    pub fn leader(&self) -> u16 {
        self.leader
    }

    /// Why the team stopped, if it did.
    pub fn stopped(&self) -> Option<(m::StopReason, u16)> {
        self.stop
    }

    /// The follower core (mode, plan in use).
    pub fn follower(&self) -> &Follower {
        &self.follower
    }

    /// Everything notable that happened, with its local time.
    pub fn notes(&self) -> &[(u64, Note)] {
        &self.notes
    }

    /// Epoch -> leader, as seen by this robot.
    pub fn leaders_seen(&self) -> &BTreeMap<u32, u16> {
        &self.leaders_seen
    }

    /// Plans from a second sender in an epoch that already had a leader (must stay 0).
    pub fn leader_conflicts(&self) -> u64 {
        self.conflicts
    }

    /// The oldest plan this robot had to use, ns.
    pub fn max_plan_age_ns(&self) -> u64 {
        self.max_plan_age_ns
    }

    /// Obstacles this robot knows (plan frame).
    pub fn known_obstacles(&self) -> &[Obstacle] {
        &self.known
    }

    /// This robot's pose in the plan frame, once aligned.
    pub fn pose_estimate(&self, odometry: &Pose2) -> Option<Pose2> {
        self.follower.odom_to_plan().map(|t| t.compose(odometry))
    }

    fn note(&mut self, now: u64, n: Note) {
        self.notes.push((now, n));
    }

    fn send(&mut self, dest: u16, msg: Message) {
        // A newer event of the same kind for the same destination replaces the older one.
        self.pending
            .retain(|p| !(p.dest == dest && p.msg.kind() == msg.kind()));
        self.pending.push(Pending {
            dest,
            msg,
            left: self.cfg.event_repeats.max(1),
        });
    }

    fn raise_stop(&mut self, now: u64, reason: m::StopReason, member: u16) {
        if self.stop.is_some() {
            return;
        }
        self.stop = Some((reason, member));
        self.follower.stop();
        self.note(now, Note::Stopped { reason, member });
        self.send(
            BROADCAST,
            Message::Stop(m::Stop {
                reason,
                detail: 0,
                member,
            }),
        );
    }

    fn step_down(&mut self, now: u64, epoch: u32, leader: u16) {
        self.epoch = epoch;
        self.leader = leader;
        self.leaders_seen.entry(epoch).or_insert(leader);
        if self.leading {
            self.leading = false;
            self.follower.set_odom_kp(self.cfg.follower.odom_kp);
            self.note(now, Note::Follows { epoch, leader });
        }
        if matches!(self.handover, Handover::Granted { .. }) {
            self.handover = Handover::Idle;
        }
    }

    fn take_lead(
        &mut self,
        now: u64,
        epoch: u32,
        reason_obstacle: Option<Obstacle>,
        hand_back_to: Option<u16>,
    ) {
        let Some(plan) = self.follower.plan().cloned() else {
            return;
        };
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
        self.note(now, Note::Leads { epoch });
        self.send(BROADCAST, Message::Handover(m::Handover::Confirm { epoch }));
        self.replan(now);
    }

    fn replan(&mut self, now: u64) {
        let wps: Vec<[f64; 2]> =
            self.mission.waypoints[self.next_wp.min(self.mission.waypoints.len())..].to_vec();
        if wps.is_empty() {
            return;
        }
        if self.planner.replan(now, &wps, &self.known).is_err() {
            self.note(now, Note::PlanFailed);
            // Keep the current plan if it still clears everything known; stop if it does not.
            if !self.current_plan_clear(now) {
                self.raise_stop(now, m::StopReason::Obstacle, self.cfg.id);
            }
        }
    }

    /// An accepted datagram from the team bus, received at local time `now`.
    pub fn on_message(&mut self, now: u64, a: &Accepted) {
        let env = a.header.envelope;
        let from = env.sender;
        if from == self.cfg.id {
            return;
        }
        self.last_heard.insert(from, now);
        if env.epoch >= self.task_epoch {
            self.heard_in_task.insert(from);
        }
        if env.destination != BROADCAST && env.destination != self.cfg.id {
            return;
        }
        let offset = a.sent_local_ns.wrapping_sub(env.sent_ns) as i64;
        match a.message {
            Message::Plan(p) => {
                if env.epoch < self.epoch || !self.in_task {
                    return;
                }
                match self.leaders_seen.get(&env.epoch) {
                    Some(&l) if l != from => {
                        self.conflicts += 1;
                        return;
                    }
                    _ => {}
                }
                if env.epoch > self.epoch
                    || (self.leading && env.epoch == self.epoch && from != self.cfg.id)
                {
                    self.step_down(now, env.epoch, from);
                }
                if let Some(tr) = wire::plan_from_wire(&p, offset)
                    && !self.leading
                {
                    self.follower.on_plan(now, tr, p.plan_id);
                }
            }
            Message::Task(t) if t.task_id != self.mission.task_id || !self.in_task => {
                // A later task of the sequence: adopt its roster (or learn that we are out).
                let later = self
                    .tasks
                    .iter()
                    .enumerate()
                    .skip(self.task_index + 1)
                    .find(|(_, ms)| ms.task_id == t.task_id)
                    .map(|(i, _)| i);
                let free = !self.in_task
                    || self
                        .stop
                        .is_none_or(|(r, _)| r == m::StopReason::TaskComplete);
                if let Some(index) = later
                    && env.epoch >= self.epoch
                    && free
                    && !self.leading
                {
                    self.on_next_task(now, index, env.epoch, &t);
                }
            }
            Message::Task(t) => {
                if let Some(spec) = t
                    .members
                    .as_slice()
                    .iter()
                    .find(|s| s.member == self.cfg.id)
                {
                    self.me.offset = wire::offset_from_wire(&spec.formation);
                    self.me.arm_setpoint = m::ArmSetpoint {
                        mode: spec.arm_mode,
                        x0: self.me.arm_setpoint.x0,
                        stiffness: spec.stiffness,
                        preload: spec.preload,
                        force: spec.force_setpoint,
                    };
                    self.follower.set_offset(self.me.offset);
                }
            }
            Message::Handover(h) if self.in_task => self.on_handover(now, from, env.epoch, h),
            // Relay the stop as well: a member that missed the original hears it from us. A
            // stop from an earlier task's epochs (a late repeat) concerns no one now.
            Message::Stop(s) if self.in_task && env.epoch >= self.task_epoch => {
                self.raise_stop(now, s.reason, s.member)
            }
            Message::Join(j) if self.leading && self.in_task => {
                // A robot speaks only for itself (the MAC authenticates the sender id).
                let member = if j.member == from { from } else { return };
                let listed = self.mission.members.iter().any(|m| m.id == member);
                if !listed && !self.joins.contains_key(&member) {
                    self.joins.insert(member, j);
                    self.note(now, Note::JoinDeferred { member });
                }
            }
            Message::Leave(l) if self.leading && self.in_task => {
                let member = if l.member == from { from } else { return };
                let listed = self.mission.members.iter().any(|m| m.id == member);
                if listed && self.leaves.insert(member) && self.stop.is_none() {
                    self.note(now, Note::LeaveDeferred { member });
                }
            }
            _ => {}
        }
    }

    fn on_handover(&mut self, now: u64, from: u16, epoch: u32, h: m::Handover) {
        match h {
            m::Handover::Request { obstacle, .. } => {
                if self.leading && matches!(self.handover, Handover::Idle) && self.stop.is_none() {
                    self.known.push(Obstacle::Circle {
                        center: [obstacle.x as f64, obstacle.y as f64],
                        radius: 0.3,
                    });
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

    /// One control tick at local time `now`.
    pub fn tick(&mut self, now: u64, s: &Sensors) -> Actions {
        self.last_arm = s.arm;
        self.last_odometry = s.odometry;
        self.between_tasks(now);
        self.await_members(now);
        // Start: the leader waits until it has heard every member, then plans from rest.
        if self.leading && !self.started {
            let all = self
                .mission
                .members
                .iter()
                .all(|m| m.id == self.cfg.id || self.heard_in_task.contains(&m.id));
            if all {
                let t0 = now + self.cfg.start_delay_ns;
                self.announcing = false;
                match self.planner.start(
                    t0,
                    self.mission.start,
                    &self.mission.waypoints,
                    &self.known,
                ) {
                    Ok(()) => self.started = true,
                    Err(_) => {
                        self.note(now, Note::PlanFailed);
                        self.raise_stop(now, m::StopReason::Obstacle, self.cfg.id);
                        self.started = true;
                    }
                }
            }
        }
        if self.follower.plan().is_some() {
            self.started = true;
        }
        if self.leading && self.started && self.stop.is_none() {
            let h = self.planner.horizon(now);
            self.follower.on_plan(now, h, self.planner.plan_id());
        }
        self.supervise(now, s);
        let out = self.follower.step(
            now,
            &FollowerInput {
                odometry: s.odometry,
                arm: s
                    .arm
                    .filter(|_| self.me.arm == m::ArmKind::Active)
                    .map(|a| [a.pose.x_a as f64, a.pose.y_a as f64, a.pose.theta_a as f64]),
            },
        );
        if !self.leading && self.follower.mode() == Mode::Tracking {
            self.max_plan_age_ns = self.max_plan_age_ns.max(out.plan_age_ns);
        }
        if out.event == Some(Event::HorizonExhausted) {
            self.raise_stop(now, m::StopReason::PlanHorizonExhausted, self.cfg.id);
        }
        if let Some(scan) = &s.scan {
            self.look(now, scan, &s.odometry);
        }
        Actions {
            drive: out.drive,
            arm_setpoint: (self.me.arm == m::ArmKind::Active).then_some(self.me.arm_setpoint),
            q_ref: out.q_ref,
            feed_forward: out.feed_forward,
        }
    }

    /// Leader, after `TaskComplete`: once its platform has rested for `start_delay_ns`, the
    /// next task of the sequence starts with the new roster.
    fn between_tasks(&mut self, now: u64) {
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

    /// Leader announcing a later task: a listed member silent for longer than the peer
    /// timeout (e.g. one that went away without a Leave) stops the team before it moves.
    fn await_members(&mut self, now: u64) {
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
    fn silent_member(&self, now: u64, since: Option<u64>) -> Option<u16> {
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

    fn supervise(&mut self, now: u64, s: &Sensors) {
        if self.stop.is_some() || !self.started || !self.in_task {
            return;
        }
        if let Some(peer) = self.silent_member(now, None) {
            self.raise_stop(now, m::StopReason::PeerLost, peer);
            return;
        }
        if self.me.arm == m::ArmKind::Active {
            match s.arm {
                None => self.raise_stop(now, m::StopReason::LinkDown, self.cfg.id),
                Some(a) if arm_faulted(&a) => {
                    self.raise_stop(now, m::StopReason::ArmFault, self.cfg.id);
                }
                _ => {}
            }
        }
        // Progress along the mission's waypoints (used by replans).
        if let Some((_, frame)) = self.follower.nominal(now) {
            while let Some(w) = self.mission.waypoints.get(self.next_wp) {
                let d = (w[0] - frame.pose.x).hypot(w[1] - frame.pose.y);
                let is_last = self.next_wp + 1 == self.mission.waypoints.len();
                if d < 0.5 && !is_last {
                    self.next_wp += 1;
                } else {
                    break;
                }
            }
        }
        if self.leading {
            if let Handover::Granted { to, epoch, sent_ns } = self.handover
                && now.saturating_sub(sent_ns) > self.cfg.grant_retry_ns
            {
                self.grant(now, to, epoch);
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

    /// Grants the lead of `epoch` to `to` (re-sent until the new epoch is heard; never to
    /// another robot for the same epoch).
    fn grant(&mut self, now: u64, to: u16, epoch: u32) {
        self.handover = Handover::Granted {
            to,
            epoch,
            sent_ns: now,
        };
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
    fn current_plan_clear(&self, now: u64) -> bool {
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
            t += 50_000_000;
        }
        true
    }

    /// True when every footprint circle is past the obstacle (behind it along the heading).
    fn obstacle_behind(&self, now: u64, o: &Obstacle) -> bool {
        let frame = self.planner.state_at(now).pose;
        let c = match *o {
            Obstacle::Circle { center, .. } | Obstacle::Box { center, .. } => center,
        };
        let rel = frame.inverse().transform_point(c);
        let tail = self
            .cfg
            .planner
            .footprint
            .iter()
            .map(|f| f.center[0] - f.radius)
            .fold(f64::INFINITY, f64::min);
        rel[0] < tail - self.cfg.planner.clearance - 0.3
    }

    fn look(&mut self, now: u64, scan: &Scan, odometry: &Pose2) {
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
            let c = match threat {
                Obstacle::Circle { center, .. } | Obstacle::Box { center, .. } => center,
            };
            self.note(now, Note::Requested { at: c });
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
            if self.bus_ticks % 50 == 1 {
                out.push((BROADCAST, Message::Task(self.task_message())));
            }
        }
        if let Handover::Requesting { obstacle } = self.handover
            && !self.leading
            && self
                .pending
                .iter()
                .all(|p| p.msg.kind() != m::Kind::Handover)
        {
            // Keep asking until granted.
            let c = match obstacle {
                Obstacle::Circle { center, .. } | Obstacle::Box { center, .. } => center,
            };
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
        if self.handing_over && self.heard_in_task.contains(&self.leader) {
            self.handing_over = false;
        }
        let announce = (self.leading && self.announcing) || self.handing_over;
        if announce && self.in_task && self.stop.is_none() {
            // A later task: announced every tick until every listed member has been heard (by
            // its leader; by the previous leader until it hears the new one).
            out.push((BROADCAST, Message::Task(self.task_message())));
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
        out.push((BROADCAST, Message::Status(self.status(now, odometry))));
        for p in &mut self.pending {
            out.push((p.dest, p.msg));
            p.left -= 1;
        }
        self.pending.retain(|p| p.left > 0);
        out
    }

    fn join_message(&self) -> m::Join {
        let place = self.later_place().copied().unwrap_or(self.me);
        m::Join {
            member: self.cfg.id,
            platform: place.platform,
            arm: place.arm,
        }
    }

    fn task_message(&self) -> m::Task {
        let mut members = BoundedList::new();
        for mt in self.mission.members.iter().take(m::MAX_MEMBERS) {
            let _ = members.push(m::MemberSpec {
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
        m::Task {
            task_id: self.mission.task_id,
            leader: self.leader,
            members,
        }
    }

    fn status(&self, now: u64, odometry: &Pose2) -> m::Status {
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
        }
    }

    /// The platform kind of this robot's tracker.
    pub fn platform(&self) -> PlatformKind {
        self.follower.config().platform
    }
}

/// Whether the arm reports a fault of its own. SETPOINT_TIMEOUT is not one: it says the arm
/// went without this robot's set points for a while (the arm then holds the squeeze), and an
/// ArmState that reaches this core shows the robot is back; a robot that stays silent cannot
/// act on it anyway, and its peers stop the team for its silence.
fn arm_faulted(a: &m::ArmState) -> bool {
    let mut f = a.faults;
    f.remove(m::ArmFaults::SETPOINT_TIMEOUT);
    f.bits() != 0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_set_point_timeout_alone_is_not_an_arm_fault() {
        let mut a = m::ArmState {
            pose: m::ArmPose::default(),
            wrench: m::Wrench::default(),
            mode: m::ArmMode::Force,
            faults: m::ArmFaults::empty(),
        };
        assert!(!arm_faulted(&a));
        a.faults.insert(m::ArmFaults::SETPOINT_TIMEOUT);
        assert!(!arm_faulted(&a), "the arm only missed our set points");
        a.faults.insert(m::ArmFaults::STROKE_LIMIT);
        assert!(arm_faulted(&a), "a stroke limit is the arm's own fault");
    }
}
