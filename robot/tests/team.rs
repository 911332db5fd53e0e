//! Team protocol tests: several robots, each the robot runtime around its `RobotCore`,
//! exchanging real sealed datagrams over the in-memory bus of `common::harness` (seeded loss),
//! on ideal kinematic platforms. The
//! physics-level experiments live in `palanquin sim`; these pin the protocol: start, tracking,
//! handover around an obstacle and back, stops on silence, and behaviour under loss.

use palanquin_follower::PlatformKind;
use palanquin_formation::obstacle::Obstacle;
use palanquin_formation::pose::Pose2;
use palanquin_proto::message::{self as m};
use palanquin_robot::{Note, RobotCore};

mod common;

use common::harness::{Bot, TICK, Team};
use common::{MS, robot_config, two_robot_mission};

struct Run {
    team: Team,
    min_gap: f64,
    max_gap: f64,
    closest: f64,
    hidden: Vec<Obstacle>,
}

impl Run {
    fn new(leader: u16, obstacles_known: Vec<Obstacle>, hidden: Vec<Obstacle>, loss: f64) -> Run {
        // Robot 2 (differential drive, at the formation origin) and robot 1 (omnidirectional,
        // 1.3 m ahead), as in the paper's experiment 3 where the rear robot leads first.
        let ms = two_robot_mission(leader, obstacles_known);
        let mut team = Team::new(
            [
                (1u16, PlatformKind::Omni, Pose2::new(1.3, 0.0, 0.0)),
                (2, PlatformKind::Diff, Pose2::default()),
            ]
            .into_iter()
            .map(|(id, kind, pose)| {
                (
                    RobotCore::new(robot_config(id, kind), ms.clone()).unwrap(),
                    pose,
                )
            })
            .collect(),
        );
        team.loss = loss;
        // Only the front robot (1) can see ahead past the box.
        team.bots[0].sees = hidden.clone();
        Run {
            team,
            min_gap: f64::INFINITY,
            max_gap: 0.0,
            closest: f64::INFINITY,
            hidden,
        }
    }

    fn run(&mut self, until_ms: u64) {
        while self.team.t < until_ms * MS {
            self.team.step();
            let t = self.team.t;
            self.team.t += MS;
            if !t.is_multiple_of(TICK) {
                continue;
            }
            let bots = &self.team.bots;
            // Distance between robot 1 and robot 2's home point (what the box spans).
            let home = bots[1].pose.transform_point([0.568, -0.254]);
            let front = bots[0].pose;
            let gap = (front.x - home[0]).hypot(front.y - home[1]);
            for b in bots {
                let c =
                    palanquin_formation::obstacle::clearance(&self.hidden, [b.pose.x, b.pose.y]);
                self.closest = self.closest.min(c);
            }
            if t > 1000 * MS {
                self.min_gap = self.min_gap.min(gap);
                self.max_gap = self.max_gap.max(gap);
            }
        }
    }

    fn bots(&self) -> &[Bot] {
        &self.team.bots
    }

    fn stop_reasons(&self) -> Vec<Option<(m::StopReason, u16)>> {
        self.bots().iter().map(|b| b.core().stopped()).collect()
    }
}

#[test]
fn the_team_carries_to_the_goal_and_stops_there() {
    let mut r = Run::new(1, vec![], vec![], 0.0);
    r.run(50_000);
    for b in r.bots() {
        assert_eq!(
            b.core().stopped(),
            Some((m::StopReason::TaskComplete, 0)),
            "robot {}",
            b.core().id()
        );
    }
    assert!(
        r.bots()[0].pose.x > 11.2 && r.bots()[0].pose.x < 11.4,
        "front at {:?}",
        r.bots()[0].pose
    );
    // The formation stayed rigid to a few millimetres on ideal platforms.
    let nominal = (1.3f64 - 0.568).hypot(0.254);
    assert!(
        r.max_gap - nominal < 0.01 && nominal - r.min_gap < 0.01,
        "{} {}",
        r.min_gap,
        r.max_gap
    );
}

#[test]
fn a_hidden_obstacle_passes_the_lead_to_the_robot_that_sees_it_and_back() {
    let post = Obstacle::Circle {
        center: [6.0, 0.1],
        radius: 0.25,
    };
    let mut r = Run::new(2, vec![], vec![post], 0.0);
    r.run(80_000);
    let front = r.bots()[0].core();
    let rear = r.bots()[1].core();
    let leads = |c: &RobotCore| {
        c.notes()
            .iter()
            .filter_map(|(_, n)| match n {
                Note::Leads { epoch } => Some(*epoch),
                _ => None,
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(leads(front), vec![2], "front robot leads epoch 2");
    assert_eq!(
        leads(rear),
        vec![3],
        "rear robot takes the lead back in epoch 3"
    );
    assert!(
        front
            .notes()
            .iter()
            .any(|(_, n)| matches!(n, Note::Requested { .. }))
    );
    assert_eq!(
        front.leaders_seen(),
        rear.leaders_seen(),
        "both agree who led each epoch"
    );
    assert_eq!(front.leader_conflicts() + rear.leader_conflicts(), 0);
    assert_eq!(
        r.stop_reasons(),
        vec![Some((m::StopReason::TaskComplete, 0)); 2]
    );
    // Nobody touched the post (platforms of radius 0.35 m).
    assert!(
        r.closest > 0.35,
        "closest approach to the post {}",
        r.closest
    );
    assert!(
        r.max_gap - r.min_gap < 0.05,
        "formation held through both handovers: {} {}",
        r.min_gap,
        r.max_gap
    );
}

#[test]
fn a_silent_peer_stops_the_team_when_its_horizon_has_only_the_stop_left() {
    let mut r = Run::new(1, vec![], vec![], 0.0);
    r.team.bots[1].silent_after = Some(5_000 * MS);
    r.run(6_000);
    let notes = r.bots()[0].core().notes();
    let (t, n) = notes
        .iter()
        .find(|(_, n)| matches!(n, Note::Stopped { .. }))
        .unwrap();
    assert_eq!(
        *n,
        Note::Stopped {
            reason: m::StopReason::PeerLost,
            member: 2
        }
    );
    // Last datagram at 4.98 s: its Status names the horizon it holds (started at most one
    // spacing earlier); the leader stops when that horizon has only the stop left, as the
    // silent member itself does.
    let cfg = robot_config(2, PlatformKind::Diff);
    let span = cfg.planner.spacing_ns * (cfg.planner.samples as u64 - 1);
    let ride = span - (cfg.follower.stop_duration_s * 0.5e9) as u64;
    let early = cfg.planner.spacing_ns + 2 * 20 * MS;
    let silent = 5_000 * MS;
    assert!(
        *t > silent + ride - early && *t <= silent + ride + 20 * MS,
        "stopped at {t}, ride-through {ride}"
    );
}

#[test]
fn a_stop_is_repeated_until_every_member_shows_it() {
    // The follower (robot 2) hears nothing for 0.6 s, far longer than the 5 repeats (0.1 s) an
    // event gets; a Stop raised by the leader in that time must still reach it.
    let mut r = Run::new(1, vec![], vec![], 0.0);
    r.team.bots[1].deaf = Some((5_000 * MS, 5_600 * MS));
    // The operator's Stop reaches the leader alone (sent as if by robot 2, whose own core does
    // not hear it).
    let stop = m::Stop {
        reason: m::StopReason::Operator,
        detail: 0,
        member: 2,
    };
    r.team
        .inject
        .push((5_050 * MS, 1, 1, m::Message::Stop(stop)));
    let mut last_repeat = 0;
    while r.team.t < 8_000 * MS {
        r.run(r.team.t / MS + 1);
        for (i, send) in &r.team.sent {
            if *i == 0 && matches!(send.message, m::Message::Stop(_)) {
                last_repeat = r.team.t;
            }
        }
    }
    let leader = r.bots()[0].core().stopped();
    let follower = r.bots()[1].core().stopped();
    assert_eq!(leader, Some((m::StopReason::Operator, 2)));
    assert_eq!(follower, leader, "the deaf member learnt of the stop");
    let heard = r.bots()[1]
        .core()
        .notes()
        .iter()
        .find(|(_, n)| matches!(n, Note::Stopped { .. }))
        .map(|(t, _)| *t)
        .unwrap();
    assert!(
        (5_600 * MS..5_700 * MS).contains(&heard),
        "heard at {heard}"
    );
    // Once its Status shows the stop, the repeats end.
    assert!(
        last_repeat > 5_600 * MS && last_repeat < 5_800 * MS,
        "last Stop from the leader at {last_repeat}"
    );
}

#[test]
fn twenty_percent_loss_does_not_stop_the_carry() {
    let mut r = Run::new(1, vec![], vec![], 0.2);
    r.run(50_000);
    assert_eq!(
        r.stop_reasons(),
        vec![Some((m::StopReason::TaskComplete, 0)); 2]
    );
    assert!(
        r.bots()[1].core().max_plan_age_ns() >= 40 * MS,
        "loss must have aged some plans"
    );
    assert!(r.bots()[1].core().max_plan_age_ns() < 400 * MS);
}
