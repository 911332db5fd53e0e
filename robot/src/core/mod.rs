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

mod handover;
mod messages;
mod phases;
mod roster;
mod supervision;

pub use palanquin_leader::phases::{Phase, TaskKind};
pub use phases::{WholeTask, phase_from_wire, phase_to_wire};

use crate::detect::{self, DetectConfig, Scan};
use crate::wire;
use palanquin_follower::{Event, Follower, FollowerConfig, FollowerInput, Mode, PlatformKind};
use palanquin_formation::drive::BodyTwist;
use palanquin_formation::member::Offset;
use palanquin_formation::obstacle::Obstacle;
use palanquin_formation::pose::Pose2;
use palanquin_leader::planner::{FormationPlanner, PlannerConfig};
use palanquin_proto::header::BROADCAST;
use palanquin_proto::message::{self as m, Message};
use palanquin_proto::receive::Accepted;
use palanquin_proto::task_parts;
use std::collections::{BTreeMap, BTreeSet};

/// The leader repeats the current task's Task this often, s (ours: a member that missed it
/// at the start, or restarted, learns its part within a second).
pub const TASK_REPEAT_S: f64 = 1.0;

/// One member's part in the task (what the leader's `Task` carries, plus the footprint); in a
/// daemon's file as it is here.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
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
    /// The team bus rate, Hz: the core counts bus ticks, and repeats the leader's Task every
    /// [`TASK_REPEAT_S`] whatever the rate.
    pub bus_rate_hz: f64,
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
    /// The lift axis's newest reading, if this robot has one and it is fresh.
    pub lift: Option<m::LiftState>,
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
    /// The lift axis's height set point, m (a whole task only).
    pub lift: Option<f64>,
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
    /// This robot entered a phase of the whole task.
    Phase {
        /// The phase.
        phase: Phase,
        /// Entered under an abort.
        aborting: bool,
    },
    /// This robot's part of a phase is done (it confirms it).
    PhaseDone {
        /// The phase.
        phase: Phase,
    },
    /// The leader aborted the whole task.
    Aborted {
        /// The phase it was in.
        from: Phase,
    },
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
    /// Leader that granted an epoch, still publishing until it hears the new epoch.
    Granted(palanquin_leader::handover::Grant),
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
    /// Repeated every bus tick until every other member's Status shows a stop (a Stop).
    until_stopped: bool,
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
    /// Each member's plan as its last Status gave it: the held horizon's start, this robot's
    /// clock (its ride-through end follows from it).
    held_plans: BTreeMap<u16, u64>,
    /// When this robot, leading, started the task's motion plan (this robot's clock).
    started_at: u64,
    /// Members whose Status has shown a stop in the current task.
    seen_stopping: BTreeSet<u16>,
    /// Parts of later tasks' Task datagrams, put together ([`task_parts`]).
    task_assembler: task_parts::TaskAssembler,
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
    /// Leader: a replan failed and the current plan was kept; try again at this time.
    replan_retry_at: Option<u64>,
    /// The whole task's phases, when the mission is one ([`RobotCore::with_whole_task`]).
    whole: Option<phases::Whole>,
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
            held_plans: BTreeMap::new(),
            started_at: 0,
            seen_stopping: BTreeSet::new(),
            task_assembler: task_parts::TaskAssembler::new(),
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
            replan_retry_at: None,
            whole: None,
        })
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

    /// The operator's Stop (a SIGTERM to robotd): while the task runs, the team stops as for
    /// any other cause, along its path, and this robot says so; otherwise nothing.
    pub fn operator_stop(&mut self, now: u64) {
        if self.in_task && (self.started || self.whole.is_some()) && self.stop.is_none() {
            self.raise_stop(now, m::StopReason::Operator, self.cfg.id);
        }
    }

    /// The arm's home in this robot's current task: its set point's relative pose x0.
    pub fn arm_home(&self) -> m::ArmPose {
        self.me.arm_setpoint.x0
    }

    /// The newest arm state the core used (the arm-fw's estimate of its arm), if any.
    pub fn arm_state(&self) -> Option<m::ArmState> {
        self.last_arm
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
                // A later task of the sequence: adopt its roster (or learn that we are out)
                // once every part of it is here.
                let Some(t) = self.task_assembler.offer(&t) else {
                    return;
                };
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
            Message::Status(st) if self.in_task && env.epoch >= self.task_epoch => {
                if st.plan_id != 0 {
                    let t0 = a.sent_local_ns.saturating_sub(st.plan_age_ns);
                    let held = self.held_plans.entry(from).or_insert(t0);
                    *held = (*held).max(t0);
                }
                if st.flags.contains(m::StatusFlags::STOPPING) {
                    self.seen_stopping.insert(from);
                }
                if self.leading {
                    self.on_phase_status(from, &st);
                }
            }
            Message::Phase(p) if env.epoch >= self.epoch && !self.leading => {
                self.on_phase(now, &p, offset)
            }
            Message::Handover(h) if self.in_task => self.on_handover(now, from, env.epoch, h),
            // Relay the stop as well (the leader to every member, a follower to its leader): a
            // member that missed the original hears it from the leader. A stop from an earlier
            // task's epochs (a late repeat) concerns no one now.
            Message::Stop(s) if self.in_task && env.epoch >= self.task_epoch => {
                self.raise_stop_from(now, a.sent_local_ns, s.reason, s.member, true)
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

    /// One control tick at local time `now`.
    pub fn tick(&mut self, now: u64, s: &Sensors) -> Actions {
        self.last_arm = s.arm;
        self.last_odometry = s.odometry;
        self.between_tasks(now);
        self.await_members(now);
        // Start: the leader waits until it has heard every member (and, in a whole task, for
        // the team to be in carry or march), then plans from rest.
        if self.leading && !self.started && self.motion_allowed() {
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
                    Ok(()) => {
                        self.started = true;
                        self.started_at = now;
                    }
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
        self.supervise_phases(now, s);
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
        let mut arm_setpoint = (self.me.arm == m::ArmKind::Active).then_some(self.me.arm_setpoint);
        let mut drive = out.drive;
        let mut lift = None;
        if let Some(po) = self.phase_tick(now, s) {
            if let Some(d) = po.drive {
                drive = d;
            }
            if let Some(a) = &mut arm_setpoint {
                squeeze_and_open(a, po.squeeze, po.open);
            }
            lift = Some(po.lift);
        }
        Actions {
            drive,
            arm_setpoint,
            q_ref: out.q_ref,
            feed_forward: out.feed_forward,
            lift,
        }
    }

    /// The platform kind of this robot's tracker.
    pub fn platform(&self) -> PlatformKind {
        self.follower.config().platform
    }
}

/// The arm set point with its preload scaled by `squeeze` (0..1) and its rest pose backed off
/// `open` m against the preload's direction (the palm opens away from the face it pushes).
fn squeeze_and_open(a: &mut m::ArmSetpoint, squeeze: f64, open: f64) {
    let (fx, fy) = (a.preload.fx as f64, a.preload.fy as f64);
    let mag = fx.hypot(fy);
    if mag > 0.0 {
        a.x0.x_a -= (open * fx / mag) as f32;
        a.x0.y_a -= (open * fy / mag) as f32;
    }
    a.preload.fx = (fx * squeeze) as f32;
    a.preload.fy = (fy * squeeze) as f32;
    a.preload.mz = (a.preload.mz as f64 * squeeze) as f32;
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
