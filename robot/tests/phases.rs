//! The whole task's phases through the robot runtime (issue 14), on the in-memory team
//! harness with an ideal arm and lift axis: every phase reached in order under loss, the
//! phase guarantee checked at every millisecond, and an operator's abort at every instant of a
//! sweep over the whole task ending with the object put down and let go.

mod common;

use common::harness::Team;
use common::{MS, member, robot_config};
use palanquin_follower::PlatformKind;
use palanquin_formation::pose::Pose2;
use palanquin_robot::core::{Phase, TaskKind, WholeTask};
use palanquin_robot::{Mission, Note, RobotCore};

fn whole() -> WholeTask {
    WholeTask {
        squeeze_ramp_s: 1.0,
        ..WholeTask::default()
    }
}

/// Robots 1 (omni, fork) and 2 (diff, active arm) with a whole task along 2 m of x.
fn team(loss: f64, seed: u64) -> Team {
    team_of(1, 2.0, loss, seed)
}

/// The same led by `leader` to `goal` m along x.
fn team_of(leader: u16, goal: f64, loss: f64, seed: u64) -> Team {
    let mission = Mission {
        task_id: 1,
        initial_leader: leader,
        members: vec![member(1), member(2)],
        start: Pose2::default(),
        waypoints: vec![[goal, 0.0]],
        known_obstacles: Vec::new(),
    };
    let cores = [(1, PlatformKind::Omni, 1.3), (2, PlatformKind::Diff, 0.0)]
        .into_iter()
        .map(|(id, kind, x)| {
            let core = RobotCore::new(robot_config(id, kind), mission.clone())
                .unwrap()
                .with_whole_task(whole());
            (core, Pose2::new(x, 0.0, 0.0))
        })
        .collect();
    let mut t = Team::new(cores);
    for b in &mut t.bots {
        b.ideal_hardware = true;
    }
    t.loss = loss;
    t.rng = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    t
}

/// A phase's place in the task's sequence (0: none yet).
fn position(p: Option<Phase>) -> usize {
    let seq = TaskKind::Carry.sequence();
    p.map_or(0, |p| seq.iter().position(|q| *q == p).unwrap() + 1)
}

/// The guarantee, now: a member in a phase has every other member in it too, or in the phase
/// before it with its part done; under an abort, the leader moves on from the phase it was
/// in at once (nothing of the abort's tail lets go of weight still held: release follows
/// lower, confirmed by everyone).
fn check(team: &Team, lived: &mut [Vec<Phase>]) {
    for (i, b) in team.bots.iter().enumerate() {
        if let Some(p) = b.core().phase()
            && lived[i].last() != Some(&p)
        {
            lived[i].push(p);
        }
    }
    for (i, a) in team.bots.iter().enumerate() {
        for (j, b) in team.bots.iter().enumerate() {
            if i == j {
                continue;
            }
            let (pa, pb) = (a.core().phase(), b.core().phase());
            if pa == pb {
                continue;
            }
            // b behind a: b must have finished its phase, and be a's predecessor in what
            // the team lived through (a's list of phases).
            let ahead = position(pa) > position(pb);
            if ahead {
                let la = &lived[i];
                let prev = la.len().checked_sub(2).map(|k| la[k]);
                assert_eq!(
                    prev,
                    pb,
                    "t = {} ms: robot {} in {pa:?} while robot {} is in {pb:?} (not the phase \
                     before)",
                    team.t / MS,
                    i + 1,
                    j + 1
                );
                let jumped = a.core().phase_aborting() && !b.core().phase_aborting();
                assert!(
                    pb.is_none() || b.core().phase_done() || jumped,
                    "t = {} ms: robot {} entered {pa:?} before robot {} finished {pb:?}",
                    team.t / MS,
                    i + 1,
                    j + 1
                );
            }
        }
    }
}

fn all_done(team: &Team) -> bool {
    team.bots
        .iter()
        .all(|b| b.core().phase() == Some(Phase::Done))
}

fn run(team: &mut Team, limit_ms: u64, abort_at: Option<(u64, usize)>) -> Vec<Vec<Phase>> {
    let mut lived = vec![Vec::new(); team.bots.len()];
    let end = team.t + limit_ms * MS;
    while team.t < end && !all_done(team) {
        if let Some((at, who)) = abort_at
            && team.t == at
        {
            let now = team.t;
            team.bots[who].runtime.core_mut().abort(now);
        }
        team.step();
        team.t += MS;
        check(team, &mut lived);
    }
    lived
}

#[test]
fn every_phase_is_reached_in_order_under_loss() {
    for seed in 0..20u64 {
        let loss = [0.0, 0.1, 0.3][seed as usize % 3];
        let mut team = team(loss, seed);
        let lived = run(&mut team, 120_000, None);
        assert!(
            all_done(&team),
            "seed {seed}, loss {loss}: not done: {lived:?}"
        );
        for (i, l) in lived.iter().enumerate() {
            assert_eq!(
                l.as_slice(),
                TaskKind::Carry.sequence(),
                "seed {seed}, loss {loss}: robot {}",
                i + 1
            );
        }
        for b in &team.bots {
            assert!(
                b.lift <= 0.0 && b.lift > -1e-3,
                "the axes are down at the end: {}",
                b.lift
            );
        }
        let sp = team.bots[1]
            .arm_setpoint
            .expect("the active arm got set points");
        assert!(sp.preload.fy.abs() < 1e-3, "the squeeze is let go");
        // The carry moved the frame (robot 2) to its goal, 2 m on; the retreat then backed
        // each robot away from the formation's centre (robot 2 back, robot 1 forward).
        let r = whole().retreat_m;
        for (b, x) in team.bots.iter().zip([3.3 + r, 2.0 - r]) {
            assert!(
                (b.pose.x - x).abs() < 0.05,
                "seed {seed}: robot {} at {:?}, not {x}",
                b.core().id(),
                b.pose
            );
        }
    }
}

#[test]
fn an_abort_at_any_instant_puts_the_object_down_and_lets_go() {
    // The nominal run's length bounds the sweep.
    let mut nominal = team(0.0, 1);
    run(&mut nominal, 120_000, None);
    let length_ms = nominal.t / MS;
    let mut aborted_in = std::collections::BTreeSet::new();
    for (k, at_ms) in (100..length_ms).step_by(700).enumerate() {
        let who = k % 2;
        let mut team = team(0.1, k as u64);
        let lived = run(&mut team, 120_000, Some((at_ms * MS, who)));
        assert!(
            all_done(&team),
            "abort at {at_ms} ms by robot {}: {lived:?}",
            who + 1
        );
        let notes = team.bots[0].core().notes();
        let from = notes.iter().find_map(|(_, n)| match n {
            Note::Aborted { from } => Some(*from),
            _ => None,
        });
        if let Some(from) = from {
            aborted_in.insert(from);
            // After the abort, only the tail that puts it down: from lift or carry through
            // lower; never a lift or carry again.
            let l = &lived[0];
            let i = l.iter().position(|p| *p == from).unwrap();
            let tail = &l[i + 1..];
            assert!(
                !tail.contains(&Phase::Lift) && !tail.contains(&Phase::Carry),
                "abort at {at_ms} ms from {from:?}: {l:?}"
            );
            if matches!(from, Phase::Lift | Phase::Carry) {
                assert_eq!(tail.first(), Some(&Phase::Lower), "{l:?}");
            }
        }
        for b in &team.bots {
            // Down until the object rests (here at the grasp height, 0).
            assert!(
                b.lift <= 0.0 && b.lift > -1e-3,
                "abort at {at_ms} ms: an axis at {}",
                b.lift
            );
        }
        let sp = team.bots[1].arm_setpoint.expect("set points");
        assert!(
            sp.preload.fy.abs() < 1e-3,
            "abort at {at_ms} ms: still squeezing"
        );
    }
    // The sweep reached the phases that hold weight.
    for p in [Phase::Grasp, Phase::Lift, Phase::Carry] {
        assert!(
            aborted_in.contains(&p),
            "no abort fell in {p:?}: {aborted_in:?}"
        );
    }
}

#[test]
fn the_lead_passes_twice_during_the_carry_and_the_phases_go_on() {
    // Experiment 3's handovers inside a whole task: the rear robot leads; the front robot sees
    // a post the plan does not clear, takes the lead, and hands it back past it.
    for seed in 0..5u64 {
        let mut team = team_of(2, 10.0, 0.05 * seed as f64, seed);
        team.bots[0].sees = vec![palanquin_formation::obstacle::Obstacle::Circle {
            center: [6.0, 0.1],
            radius: 0.25,
        }];
        let lived = run(&mut team, 200_000, None);
        assert!(all_done(&team), "seed {seed}: {lived:?}");
        for l in &lived {
            assert_eq!(l.as_slice(), TaskKind::Carry.sequence(), "seed {seed}");
        }
        let leads: Vec<u32> = team
            .bots
            .iter()
            .flat_map(|b| b.core().notes().iter())
            .filter_map(|(_, n)| match n {
                Note::Leads { epoch } => Some(*epoch),
                _ => None,
            })
            .collect();
        assert!(leads.len() >= 2, "seed {seed}: handovers {leads:?}");
    }
}

#[test]
fn from_a_dispersed_start_the_team_gathers_at_its_stations_and_carries() {
    use palanquin_formation::obstacle::Obstacle;
    use palanquin_leader::approach::{ApproachProblem, ApproachRobot, Platform};
    let robot = |id, platform, start: Pose2, goal: Pose2, approach| ApproachRobot {
        id,
        platform,
        start,
        goal,
        approach,
        radius: 0.35,
        max_speed: 0.4,
        max_yaw_rate: 0.8,
        max_accel: 0.3,
        max_yaw_accel: 1.0,
    };
    // Robot 1 (omni) ends 1.3 m ahead of robot 2 (diff), the box between them; both start
    // far off, on the other side of a post.
    let problem = ApproachProblem {
        robots: vec![
            robot(
                1,
                Platform::Omni,
                Pose2::new(-1.5, 3.0, 1.0),
                Pose2::new(1.3, 0.0, 0.0),
                std::f64::consts::PI,
            ),
            robot(
                2,
                Platform::Diff,
                Pose2::new(-2.5, -2.0, 2.5),
                Pose2::new(0.0, 0.0, 0.0),
                0.0,
            ),
        ],
        obstacles: vec![Obstacle::Circle {
            center: [-1.5, 0.5],
            radius: 0.3,
        }],
        object: vec![Obstacle::Box {
            center: [0.65, 0.0],
            half_extents: [0.25, 0.28],
            angle: 0.0,
        }],
        margin: 0.05,
        final_approach: 0.3,
        approach_speed: 0.1,
    };
    for seed in 0..5u64 {
        let mission = Mission {
            task_id: 1,
            initial_leader: 1,
            members: vec![member(1), member(2)],
            start: Pose2::default(),
            waypoints: vec![[2.0, 0.0]],
            known_obstacles: Vec::new(),
        };
        let cores = problem
            .robots
            .iter()
            .map(|r| {
                let kind = match r.platform {
                    Platform::Omni => PlatformKind::Omni,
                    Platform::Diff => PlatformKind::Diff,
                };
                let core = RobotCore::new(robot_config(r.id, kind), mission.clone())
                    .unwrap()
                    .with_whole_task(whole())
                    .with_approach(&problem);
                (core, r.start)
            })
            .collect();
        let mut team = Team::new(cores);
        for b in &mut team.bots {
            b.ideal_hardware = true;
        }
        team.loss = 0.1 * seed as f64;
        team.rng = seed | 1;
        let mut lived = vec![Vec::new(); 2];
        let mut closest = f64::INFINITY;
        while team.t < 200_000 * MS && !all_done(&team) {
            team.step();
            team.t += MS;
            check(&team, &mut lived);
            let (a, b) = (team.bots[0].pose, team.bots[1].pose);
            closest = closest.min(a.distance(&b));
            // At the grasp, each stands at its station.
            if team
                .bots
                .iter()
                .all(|b| b.core().phase() == Some(Phase::Grasp))
            {
                for (b, r) in team.bots.iter().zip(&problem.robots) {
                    assert!(
                        b.pose.distance(&r.goal) < 0.02,
                        "seed {seed}: robot {} grasps at {:?}, its station {:?}",
                        r.id,
                        b.pose,
                        r.goal
                    );
                }
            }
        }
        assert!(all_done(&team), "seed {seed}: {lived:?}");
        for l in &lived {
            assert_eq!(l.as_slice(), TaskKind::Carry.sequence(), "seed {seed}");
        }
        assert!(
            closest > 0.7,
            "seed {seed}: the robots came {closest:.3} m close"
        );
    }
}

#[test]
fn a_grasp_that_never_holds_aborts_cleanly_before_anything_is_lifted() {
    for seed in 0..5u64 {
        let mut team = team(0.1 * seed as f64, seed);
        team.bots[1].grasp_fails = true;
        let lived = run(&mut team, 120_000, None);
        assert!(all_done(&team), "seed {seed}: {lived:?}");
        let expected = [
            Phase::Gather,
            Phase::Approach,
            Phase::Grasp,
            Phase::Release,
            Phase::Retreat,
            Phase::Done,
        ];
        for l in &lived {
            assert_eq!(l.as_slice(), expected, "seed {seed}");
        }
        let aborted = team.bots[0]
            .core()
            .notes()
            .iter()
            .any(|(_, n)| matches!(n, Note::Aborted { from: Phase::Grasp }));
        assert!(aborted, "seed {seed}: the leader aborted in the grasp");
        for b in &team.bots {
            assert!(b.lift <= 0.0, "seed {seed}: nothing was lifted");
        }
    }
}
