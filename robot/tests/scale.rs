//! Teams of growing size on the in-memory bus of `common::harness` (the robot runtime around
//! each `RobotCore`, real sealed datagrams, ideal kinematic platforms): a follower's traffic
//! does not grow with the team, only the leader's received rate does; and a member's silence
//! or a follower's own stop still reaches every member of a large team under loss.

use palanquin_follower::PlatformKind;
use palanquin_formation::obstacle::Obstacle;
use palanquin_formation::pose::Pose2;
use palanquin_proto::message::{self as m};
use palanquin_robot::{MemberTask, Mission, Note, RobotCore};

mod common;

use common::harness::Team;
use common::{MS, member, robot_config};

/// Member `id`'s place: robots 1 and 2 as in the other tests, every other one omnidirectional
/// with a fork, in two rows beside them (0.7 m apart).
fn place(id: u16) -> MemberTask {
    let mut p = member(id);
    if id > 2 {
        let k = (id - 3) as f64;
        p.offset.x = 0.65 * (k / 2.0).floor();
        p.offset.y = if id % 2 == 1 { 0.7 } else { -0.7 } * (1.0 + (k / 4.0).floor());
    }
    p
}

/// A team of `n` carrying 3 m along x, led by robot 1, every member at its place.
fn team(n: u16, loss: f64) -> Team {
    team_to(n, loss, 1, 3.0)
}

/// A team of `n` carrying `length` m along x, led by `leader`, every member at its place.
fn team_to(n: u16, loss: f64, leader: u16, length: f64) -> Team {
    let ms = Mission {
        task_id: 1,
        initial_leader: leader,
        members: (1..=n).map(place).collect(),
        start: Pose2::default(),
        waypoints: vec![[length, 0.0]],
        known_obstacles: Vec::new(),
    };
    let mut t = Team::new(
        (1..=n)
            .map(|id| {
                let kind = if id == 2 {
                    PlatformKind::Diff
                } else {
                    PlatformKind::Omni
                };
                let o = place(id).offset;
                (
                    RobotCore::new(robot_config(id, kind), ms.clone()).unwrap(),
                    Pose2::new(o.x, o.y, o.psi),
                )
            })
            .collect(),
    );
    t.loss = loss;
    t
}

/// Datagrams per second each member sent and received between 2 s and 6 s (the team in
/// motion), without loss.
fn rates(n: u16) -> Vec<(f64, f64)> {
    let mut counts = vec![(0u64, 0u64); n as usize];
    let (from, until) = (2_000 * MS, 6_000 * MS);
    let mut t = team(n, 0.0);
    while t.t < until {
        t.step();
        if t.t >= from {
            for (i, send) in &t.sent {
                counts[*i].0 += send.to.len() as u64;
                for to in &send.to {
                    counts[*to as usize - 1].1 += 1;
                }
            }
        }
        t.t += MS;
    }
    assert!(
        t.bots.iter().all(|b| b.core().stopped().is_none()),
        "the team of {n} is still on its way"
    );
    let span = (until - from) as f64 / 1e9;
    counts
        .iter()
        .map(|&(s, r)| (s as f64 / span, r as f64 / span))
        .collect()
}

#[test]
fn a_followers_traffic_does_not_grow_with_the_team_only_the_leaders_received_rate_does() {
    let small = rates(3);
    for n in [8u16, 24, 64] {
        let big = rates(n);
        for (i, &(sent, received)) in big.iter().enumerate().skip(1) {
            let (s0, r0) = small[1];
            assert!(
                (sent - s0).abs() <= 0.02 * s0,
                "team of {n}, member {}: sent {sent:.1}/s, in a team of 3 {s0:.1}/s",
                i + 1
            );
            assert!(
                (received - r0).abs() <= 0.02 * r0,
                "team of {n}, member {}: received {received:.1}/s, in a team of 3 {r0:.1}/s",
                i + 1
            );
        }
        // The leader hears every follower: its received rate grows with the followers.
        let per_follower = small[0].1 / 2.0;
        let want = per_follower * (n - 1) as f64;
        assert!(
            (big[0].1 - want).abs() <= 0.02 * want,
            "team of {n}: the leader received {:.1}/s, {want:.1}/s expected",
            big[0].1
        );
    }
    // A follower sends its Status to the leader at the bus rate and hears the leader's Plan,
    // Status and one Task part a second.
    assert!((small[1].0 - 50.0).abs() < 1.0, "{:?}", small[1]);
    assert!((small[1].1 - 101.0).abs() < 2.0, "{:?}", small[1]);
}

/// Runs `t` until every member has stopped or `limit_ms` passed; every member's stop.
fn stops(t: &mut Team, limit_ms: u64) -> Vec<Option<(m::StopReason, u16)>> {
    t.run_until(limit_ms, |t| {
        t.bots
            .iter()
            .filter(|b| b.silent_after.is_none())
            .all(|b| b.core().stopped().is_some())
    });
    t.bots
        .iter()
        .filter(|b| b.silent_after.is_none())
        .map(|b| b.core().stopped())
        .collect()
}

#[test]
fn a_silent_follower_of_a_team_of_twelve_stops_every_member_under_loss_at_every_instant() {
    // A follower goes silent at instants across the carry (every 0.9 s from 1 s on), with
    // 20 % loss on every link: the leader alone hears the followers, and its Stop must reach
    // every other member.
    for (k, silent) in (0..6).map(|k| (k, 1_000 + 900 * k)) {
        let mut t = team(12, 0.2);
        t.rng ^= 0x1234_5678 * (k + 1);
        let who = 3 + (k as usize % 9);
        t.bots[who].silent_after = Some(silent * MS);
        let got = stops(&mut t, silent + 8_000);
        for (i, s) in got.iter().enumerate() {
            assert_eq!(
                *s,
                Some((m::StopReason::PeerLost, who as u16 + 1)),
                "silent {} at {silent} ms: member {i} (of the live ones)",
                who + 1
            );
        }
    }
}

#[test]
fn a_followers_own_stop_reaches_every_member_of_a_team_of_twelve_under_loss() {
    // A follower's operator stops it (its own stop, told to every member); under 20 % loss
    // every member learns it, and each member's stop came from that follower.
    for k in 0..5u64 {
        let mut t = team(12, 0.2);
        t.rng ^= 0x9876_5431 * (k + 1);
        let who = 4 + k as usize;
        let at = 1_500 + 700 * k;
        t.run_until(at, |_| false);
        t.bots[who].runtime.core_mut().operator_stop(t.t);
        let got = stops(&mut t, 4_000);
        for (i, s) in got.iter().enumerate() {
            assert_eq!(
                *s,
                Some((m::StopReason::Operator, who as u16 + 1)),
                "stop of {} at {at} ms: member {}",
                who + 1,
                i + 1
            );
        }
    }
}

#[test]
fn a_team_of_six_hands_the_lead_to_the_robot_that_sees_a_post_and_back_and_completes() {
    // The rear robot (2) leads; the front one (1) alone sees a post and takes the lead around
    // it, then hands it back. Each follower's Status goes to whoever leads: a leader that
    // takes the lead (again) must judge every follower from the plan it took over, not from
    // what it heard when it last led. Under 10 % loss, three seeds.
    for seed in 1..=3u64 {
        let mut t = team_to(6, 0.1, 2, 10.0);
        t.rng ^= 0x5151_0000 * seed;
        t.bots[0].sees = vec![Obstacle::Circle {
            center: [6.0, 0.1],
            radius: 0.25,
        }];
        let got = stops(&mut t, 80_000);
        assert_eq!(
            got,
            vec![Some((m::StopReason::TaskComplete, 0)); 6],
            "seed {seed}"
        );
        let leads = |i: usize| {
            t.bots[i]
                .core()
                .notes()
                .iter()
                .filter(|(_, n)| matches!(n, Note::Leads { .. }))
                .count()
        };
        assert_eq!((leads(0), leads(1)), (1, 1), "seed {seed}: both handovers");
    }
}
