//! Roster tests: a robot joins or leaves the team between tasks. Three robots, each the robot
//! runtime around its `RobotCore`, exchange real sealed datagrams over the in-memory bus of
//! `common::harness` (the runtime fans out as robotd does: a broadcast reaches the sender's
//! `bus_audience`), on ideal kinematic platforms. Task 1 carries from x = 0 to 4 m with robots 1 (leader) and 2; task 2 from 4 to
//! 8 m has places for robots 1, 2 and 3.

use palanquin_follower::PlatformKind;
use palanquin_formation::pose::Pose2;
use palanquin_proto::message::{self as m};
use palanquin_robot::{Mission, Note, RobotCore};

mod common;

use common::harness::Team;
use common::{MS, member, robot_config};

const A: usize = 0;
const B: usize = 1;
const C: usize = 2;

/// Task `task_id` with places for `ids`: task 1 carries from x = 0 to 4 m, task 2 from 4 to
/// 8 m (the formation frame's origin is robot 2's place).
fn task(task_id: u32, ids: &[u16]) -> Mission {
    let x0 = 4.0 * (task_id - 1) as f64;
    Mission {
        task_id,
        initial_leader: 1,
        members: ids.iter().map(|&id| member(id)).collect(),
        start: Pose2::new(x0, 0.0, 0.0),
        waypoints: vec![[x0 + 4.0, 0.0]],
        known_obstacles: Vec::new(),
    }
}

/// The team, and what the leader's Task said while task 1 ran.
struct Run {
    team: Team,
    task1_rosters: Vec<Vec<u16>>,
    /// Every Task part sent: (task id, part, team size).
    task_parts: std::collections::BTreeSet<(u32, u8, u16)>,
}

impl std::ops::Deref for Run {
    type Target = Team;
    fn deref(&self) -> &Team {
        &self.team
    }
}

impl std::ops::DerefMut for Run {
    fn deref_mut(&mut self) -> &mut Team {
        &mut self.team
    }
}

impl Run {
    /// Robots 1 (leader), 2 and 3 with the task lists `lists[i]`; robot 3 starts at its place
    /// in task 2.
    fn new(lists: [Vec<Mission>; 3]) -> Run {
        Run::with(lists.into_iter().collect(), 3)
    }

    /// Robots 1 ..= `lists.len()` with the task lists `lists[i]`: 1 and 2 at their task-1
    /// places, every other one at its place in task 2.
    fn with(lists: Vec<Vec<Mission>>, n: usize) -> Run {
        assert_eq!(lists.len(), n);
        let start = |i: usize| match i {
            0 => (PlatformKind::Omni, Pose2::new(1.3, 0.0, 0.0)),
            1 => (PlatformKind::Diff, Pose2::default()),
            _ => (PlatformKind::Omni, Pose2::new(4.65, 0.7, 0.0)),
        };
        let cores = lists
            .into_iter()
            .enumerate()
            .map(|(i, tasks)| {
                let id = i as u16 + 1;
                let (kind, pose) = start(i);
                (
                    RobotCore::with_tasks(robot_config(id, kind), tasks).unwrap(),
                    pose,
                )
            })
            .collect();
        Run {
            team: Team::new(cores),
            task1_rosters: Vec::new(),
            task_parts: Default::default(),
        }
    }

    /// Runs 1 ms steps until `done` holds or `limit_ms` more have passed; true if `done`.
    fn run_until(&mut self, limit_ms: u64, done: impl Fn(&Run) -> bool) -> bool {
        let end = self.t + limit_ms * MS;
        while self.t < end {
            if done(self) {
                return true;
            }
            self.team.step();
            for (_, send) in &self.team.sent {
                if let m::Message::Task(tk) = &send.message {
                    self.task_parts.insert((tk.task_id, tk.part, tk.team_size));
                }
                if let m::Message::Task(tk) = &send.message
                    && tk.task_id == 1
                {
                    self.task1_rosters
                        .push(tk.members.as_slice().iter().map(|s| s.member).collect());
                }
            }
            self.team.t += MS;
        }
        done(self)
    }

    fn all_finished(&self) -> bool {
        self.bots.iter().all(|b| b.core().finished())
    }

    fn notes(&self, i: usize) -> Vec<Note> {
        self.bots[i]
            .core()
            .notes()
            .iter()
            .map(|(_, n)| *n)
            .collect()
    }

    fn note_time(&self, i: usize, f: impl Fn(&Note) -> bool) -> Option<u64> {
        self.bots[i]
            .core()
            .notes()
            .iter()
            .find(|(_, n)| f(n))
            .map(|(t, _)| *t)
    }
}

fn stops(notes: &[Note]) -> Vec<(m::StopReason, u16)> {
    notes.iter().filter_map(|n| n.stop()).collect()
}

fn complete() -> Vec<(m::StopReason, u16)> {
    vec![(m::StopReason::TaskComplete, 0); 2]
}

/// Every robot plans tasks 1 (robots 1 and 2) and 2 (robots 1, 2 and 3).
fn joining_lists() -> [Vec<Mission>; 3] {
    let l = vec![task(1, &[1, 2]), task(2, &[1, 2, 3])];
    [l.clone(), l.clone(), l]
}

#[test]
fn a_robot_joins_between_tasks_and_the_next_task_lists_it() {
    let mut r = Run::new(joining_lists());
    assert!(!r.bots[C].core().in_task(), "robot 3 starts on standby");
    assert!(r.run_until(120_000, Run::all_finished), "the sequence ends");
    for i in [A, B, C] {
        let core = r.bots[i].core();
        assert_eq!(core.task_id(), 2, "robot {}", i + 1);
        assert_eq!(core.roster(), vec![1, 2, 3], "robot {}", i + 1);
        assert_eq!(core.stopped(), Some((m::StopReason::TaskComplete, 0)));
    }
    assert_eq!(stops(&r.notes(A)), complete(), "two tasks, both complete");
    assert_eq!(stops(&r.notes(C)), vec![(m::StopReason::TaskComplete, 0)]);
    assert!(r.notes(A).contains(&Note::Joined {
        member: 3,
        task_id: 2
    }));
    // Task 1's Tasks never listed robot 3; task 2 began in a later epoch than task 1's.
    assert!(!r.task1_rosters.is_empty());
    assert!(r.task1_rosters.iter().all(|ids| ids == &[1, 2]));
    let epoch2 = r.notes(C).iter().find_map(|n| match n {
        Note::TaskStarted {
            task_id: 2,
            epoch,
            members: 3,
        } => Some(*epoch),
        _ => None,
    });
    assert!(epoch2.is_some_and(|e| e >= 2), "{epoch2:?}");
    // Robot 3 carried in task 2: from its place at x = 4.65 m to about 8.65 m.
    let c = r.bots[C].pose;
    assert!(
        (c.x - 8.65).abs() < 0.1 && (c.y - 0.7).abs() < 0.05,
        "{c:?}"
    );
    let a = r.bots[A].pose;
    assert!((a.x - 9.3).abs() < 0.1, "{a:?}");
    assert_eq!(
        r.bots
            .iter()
            .map(|b| b.core().leader_conflicts())
            .sum::<u64>(),
        0
    );
}

#[test]
fn a_later_task_of_more_members_than_one_task_datagram_holds_reaches_every_joiner() {
    // Task 2 lists nine members: its Task goes as two parts (six and three members), one per
    // bus tick while the leader announces it; robots 3 to 9 adopt its roster only whole.
    let ids: Vec<u16> = (1..=9).collect();
    let l = vec![task(1, &[1, 2]), task(2, &ids)];
    let mut r = Run::with(vec![l; 9], 9);
    let done = r.run_until(150_000, |r| {
        r.bots
            .iter()
            .all(|b| b.core().task_id() == 2 && b.core().finished())
    });
    assert!(done, "the sequence ends");
    for (i, b) in r.bots.iter().enumerate() {
        assert_eq!(b.core().roster(), ids, "robot {}", i + 1);
        assert_eq!(
            b.core().stopped(),
            Some((m::StopReason::TaskComplete, 0)),
            "robot {}",
            i + 1
        );
    }
    assert!(r.notes(A).contains(&Note::Joined {
        member: 9,
        task_id: 2
    }));
    // Task 1 went as one part of two members, task 2 as two of nine.
    assert!(r.task1_rosters.iter().all(|ids| ids == &[1, 2]));
    let parts: Vec<_> = r.task_parts.iter().copied().collect();
    assert_eq!(parts, vec![(1, 0, 2), (2, 0, 9), (2, 1, 9)]);
}

#[test]
fn a_join_during_a_task_is_deferred_to_the_next_task() {
    let mut r = Run::new(joining_lists());
    // Robot 3 comes up while task 1 runs.
    r.bots[C].wakes_at = 6_000 * MS;
    let c0 = r.bots[C].pose;
    let task1_done = |r: &Run| r.bots[A].core().stopped().is_some();
    assert!(r.run_until(60_000, task1_done));
    let heard = r
        .note_time(A, |n| *n == Note::JoinDeferred { member: 3 })
        .expect("the leader heard the Join");
    let done1 = r.note_time(A, |n| n.stop().is_some()).unwrap();
    assert!(heard > 6_000 * MS && heard < 6_100 * MS, "heard at {heard}");
    assert!(heard < done1, "the Join arrived during task 1");
    // Task 1 ran to its end with its own roster, and robot 3 stayed put.
    assert_eq!(r.bots[A].core().roster(), vec![1, 2]);
    assert_eq!(
        r.bots[A].core().stopped(),
        Some((m::StopReason::TaskComplete, 0))
    );
    assert_eq!(r.bots[C].pose, c0);
    assert!(!r.bots[C].core().in_task());
    assert!(r.run_until(60_000, Run::all_finished));
    assert_eq!(r.bots[C].core().roster(), vec![1, 2, 3]);
    let joined = r.note_time(A, |n| matches!(n, Note::Joined { member: 3, .. }));
    assert!(joined.is_some_and(|t| t > done1), "taken after task 1");
    assert_eq!(stops(&r.notes(A)), complete());
}

#[test]
fn a_joined_robot_is_supervised_its_silence_stops_the_team() {
    let mut r = Run::new(joining_lists());
    let in_task2 = |r: &Run| {
        r.bots[C].core().in_task()
            && r.bots[C].core().follower().mode() == palanquin_follower::Mode::Tracking
    };
    assert!(r.run_until(60_000, in_task2));
    let t_silent = r.t + 3_000 * MS;
    r.bots[C].silent_after = Some(t_silent);
    r.run_until(6_000, |_| false);
    let notes = r.bots[A].core().notes();
    let (t, n) = notes
        .iter()
        .filter(|(_, n)| n.stop().is_some())
        .nth(1)
        .expect("a second stop");
    assert_eq!(
        n.stop(),
        Some((m::StopReason::PeerLost, 3)),
        "the leader stops for robot 3"
    );
    // The leader rides robot 3's silence on the horizon robot 3 last said it holds, and stops
    // the team when only the stop is left of it: horizon - T / 2 after that horizon's start,
    // which is at most one plan spacing and one bus period before the silence.
    let cfg = robot_config(3, PlatformKind::Omni);
    let span = cfg.planner.spacing_ns * (cfg.planner.samples as u64 - 1);
    let ride = span - (cfg.follower.stop_duration_s * 0.5e9) as u64;
    let early = cfg.planner.spacing_ns + 2 * 20 * MS;
    assert!(
        *t > t_silent + ride - early && *t <= t_silent + ride + 20 * MS,
        "stopped {} ms after the silence, ride-through {} ms",
        (*t - t_silent) / MS,
        ride / MS
    );
    assert_eq!(
        r.bots[B].core().stopped(),
        Some((m::StopReason::PeerLost, 3))
    );
    assert!(r.bots[A].core().finished() && r.bots[B].core().finished());
}

#[test]
fn a_robot_leaves_after_a_task_and_its_silence_stops_no_one() {
    // Robot 2's own list has no place for it in task 2: it leaves after task 1.
    let all = vec![task(1, &[1, 2]), task(2, &[1, 2, 3])];
    let mine = vec![task(1, &[1, 2]), task(2, &[1, 3])];
    let mut r = Run::new([all.clone(), mine, all]);
    assert!(r.run_until(120_000, Run::all_finished));
    assert_eq!(r.bots[A].core().roster(), vec![1, 3]);
    assert_eq!(r.bots[C].core().roster(), vec![1, 3]);
    assert!(r.notes(A).contains(&Note::Left {
        member: 2,
        task_id: 2
    }));
    assert!(r.notes(B).contains(&Note::Left {
        member: 2,
        task_id: 2
    }));
    assert!(!r.bots[B].core().in_task());
    // Robot 2 went quiet (its daemon exited) while task 2 ran: nobody stopped for it.
    let b_quiet = r.bots[B].exited_at.unwrap() + 1_000 * MS;
    let last_stop = r.bots[A]
        .core()
        .notes()
        .iter()
        .filter(|(_, n)| n.stop().is_some())
        .map(|(t, _)| *t)
        .next_back()
        .unwrap();
    assert!(
        last_stop > b_quiet + 5_000 * MS,
        "task 2 ran long after robot 2 left"
    );
    assert_eq!(stops(&r.notes(A)), complete());
    assert_eq!(stops(&r.notes(C)), vec![(m::StopReason::TaskComplete, 0)]);
    // Robot 2 stayed where task 1 left it (about x = 4 m); robot 3 carried on to 8.65 m.
    assert!((r.bots[B].pose.x - 4.0).abs() < 0.1, "{:?}", r.bots[B].pose);
    assert!(
        (r.bots[C].pose.x - 8.65).abs() < 0.1,
        "{:?}",
        r.bots[C].pose
    );
}

#[test]
fn a_leave_during_a_task_is_deferred_and_the_task_goes_on() {
    let mut r = Run::new(joining_lists());
    r.run_until(5_000, |_| false);
    let now = r.t;
    r.bots[B].runtime.core_mut().request_leave(now);
    r.bots[A].runtime.core_mut().request_leave(now);
    // A Leave on the wire mid-task (as another implementation might send it).
    r.inject
        .push((6_000 * MS, B, 1, m::Message::Leave(m::Leave { member: 2 })));
    assert!(r.run_until(120_000, Run::all_finished));
    assert!(r.notes(B).contains(&Note::LeaveDeferred { member: 2 }));
    assert!(r.notes(A).contains(&Note::LeaveDeferred { member: 2 }));
    assert!(r.notes(A).contains(&Note::LeaveRefused { member: 1 }));
    // Task 1 went on to its goal with robot 2 in it.
    let b_stop = r.note_time(B, |n| n.stop().is_some()).unwrap();
    let deferred = r
        .note_time(A, |n| *n == Note::LeaveDeferred { member: 2 })
        .unwrap();
    assert!(deferred < b_stop);
    assert_eq!(stops(&r.notes(B)), vec![(m::StopReason::TaskComplete, 0)]);
    assert!((r.bots[B].pose.x - 4.0).abs() < 0.1, "{:?}", r.bots[B].pose);
    // It was taken at the task's end: task 2 without robot 2, the leader still leading.
    assert_eq!(r.bots[A].core().roster(), vec![1, 3]);
    assert!(r.bots[A].core().is_leader());
    assert_eq!(stops(&r.notes(A)), complete());
}

#[test]
fn one_task_without_roster_changes_ends_like_before() {
    let l = vec![task(1, &[1, 2])];
    let lists = [
        l.clone(),
        l.clone(),
        vec![task(1, &[1, 2]), task(2, &[1, 2, 3])],
    ];
    let mut r = Run::new(lists);
    // Robot 3 never comes up: the two-robot team carries its one task and is done.
    r.bots[C].wakes_at = u64::MAX;
    assert!(r.run_until(60_000, |r| r.bots[A].core().finished()
        && r.bots[B].core().finished()));
    for i in [A, B] {
        assert_eq!(stops(&r.notes(i)), vec![(m::StopReason::TaskComplete, 0)]);
        assert!(
            r.notes(i).iter().all(|n| n.kind() != "roster"),
            "{:?}",
            r.notes(i)
        );
        assert_eq!(r.bots[i].core().epoch(), 1);
    }
    let plain = RobotCore::new(robot_config(1, PlatformKind::Omni), task(1, &[1, 2])).unwrap();
    assert_eq!(plain.bus_audience(), Some(vec![2]));
    assert!(RobotCore::new(robot_config(3, PlatformKind::Omni), task(1, &[1, 2])).is_none());
}

#[test]
fn joins_and_leaves_hold_under_twenty_percent_loss() {
    for seed in [1u64, 2, 3] {
        // Robot 2 leaves after task 1, robot 3 joins for task 2.
        let all = vec![task(1, &[1, 2]), task(2, &[1, 2, 3])];
        let mine = vec![task(1, &[1, 2]), task(2, &[1, 3])];
        let mut r = Run::new([all.clone(), mine, all]);
        r.loss = 0.2;
        r.rng ^= seed.wrapping_mul(0xD1B5_4A32_D192_ED03);
        assert!(r.run_until(120_000, Run::all_finished), "seed {seed}");
        assert_eq!(stops(&r.notes(A)), complete(), "seed {seed}");
        assert_eq!(r.bots[C].core().roster(), vec![1, 3], "seed {seed}");
        assert_eq!(
            stops(&r.notes(C)),
            vec![(m::StopReason::TaskComplete, 0)],
            "seed {seed}"
        );
        assert!(!r.bots[B].core().in_task(), "seed {seed}");
        assert!((r.bots[C].pose.x - 8.65).abs() < 0.1, "seed {seed}");
    }
}

#[test]
fn a_member_gone_without_a_leave_stops_the_next_task_before_it_moves() {
    let mut r = Run::new(joining_lists());
    let complete1 = |r: &Run| r.bots[B].core().stopped().is_some();
    assert!(r.run_until(60_000, complete1));
    // Robot 2's daemon dies at rest after task 1, without a Leave.
    r.bots[B].silent_after = Some(r.t);
    assert!(r.run_until(10_000, |r| r.bots[A].core().finished()));
    // The stop takes a bus tick or two to reach robot 3.
    r.run_until(1_000, |_| false);
    assert_eq!(r.bots[A].core().task_id(), 2);
    assert_eq!(
        r.bots[A].core().stopped(),
        Some((m::StopReason::PeerLost, 2)),
        "{:?}",
        r.notes(A)
    );
    // Robot 3 had adopted task 2 (the Task came first) and heard the stop in its epoch.
    assert!(
        r.notes(C)
            .iter()
            .any(|n| matches!(n, Note::TaskStarted { task_id: 2, .. }))
    );
    assert_eq!(
        r.bots[C].core().stopped(),
        Some((m::StopReason::PeerLost, 2))
    );
    // Nobody moved in task 2: robot 3 is still at its place, robot 1 where task 1 ended.
    assert!(
        (r.bots[C].pose.x - 4.65).abs() < 1e-9,
        "{:?}",
        r.bots[C].pose
    );
    assert!(
        (r.bots[A].pose.x - 5.3).abs() < 0.05,
        "{:?}",
        r.bots[A].pose
    );
}

#[test]
fn a_join_for_a_task_without_a_place_is_noted_and_the_robot_stays_out() {
    // The leader's task 2 has no place for robot 3 (robot 3's own list thinks it has one).
    let two = vec![task(1, &[1, 2]), task(2, &[1, 2])];
    let mut r = Run::new([two.clone(), two, joining_lists()[2].clone()]);
    assert!(r.run_until(60_000, |r| r.bots[A].core().finished()));
    assert!(r.notes(A).contains(&Note::NoPlace {
        member: 3,
        task_id: 2
    }));
    assert_eq!(r.bots[A].core().roster(), vec![1, 2]);
    assert_eq!(stops(&r.notes(A)), complete());
    // Robot 3 learnt it from the Task: no later task in its list, so its part is over.
    assert!(r.notes(C).contains(&Note::NoPlace {
        member: 3,
        task_id: 2
    }));
    assert!(!r.bots[C].core().in_task() && r.bots[C].core().finished());
    assert!((r.bots[C].pose.x - 4.65).abs() < 1e-9);
}

#[test]
fn the_next_task_is_led_by_its_own_initial_leader() {
    let mut second = task(2, &[1, 2, 3]);
    second.initial_leader = 2;
    let l = vec![task(1, &[1, 2]), second];
    let mut r = Run::new([l.clone(), l.clone(), l]);
    assert!(r.run_until(120_000, Run::all_finished));
    assert!(!r.bots[A].core().is_leader() && r.bots[B].core().is_leader());
    for i in [A, B, C] {
        let core = r.bots[i].core();
        assert_eq!(core.leader(), 2, "robot {}", i + 1);
        assert_eq!(core.roster(), vec![1, 2, 3]);
        assert_eq!(core.stopped(), Some((m::StopReason::TaskComplete, 0)));
        assert_eq!(core.leader_conflicts(), 0);
    }
    assert_eq!(
        r.bots[A].core().leaders_seen(),
        r.bots[B].core().leaders_seen(),
        "robots 1 and 2 agree who led each epoch"
    );
    let e2 = r.bots[B].core().epoch();
    assert_eq!(r.bots[C].core().leaders_seen().get(&e2), Some(&2));
    assert!(
        (r.bots[C].pose.x - 8.65).abs() < 0.1,
        "{:?}",
        r.bots[C].pose
    );
    assert!((r.bots[B].pose.x - 8.0).abs() < 0.1, "{:?}", r.bots[B].pose);
}
