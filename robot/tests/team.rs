//! Team protocol tests: several `RobotCore`s exchanging real sealed datagrams (proto's Sealer
//! and Inbox) over an in-memory bus with seeded loss, on ideal kinematic platforms. The
//! physics-level experiments live in `palanquin sim`; these pin the protocol: start, tracking,
//! handover around an obstacle and back, stops on silence, and behaviour under loss.

use palanquin_follower::PlatformKind;
use palanquin_formation::member::Offset;
use palanquin_formation::obstacle::Obstacle;
use palanquin_formation::pose::{Pose2, rotate};
use palanquin_proto::Sealer;
use palanquin_proto::message::{self as m};
use palanquin_proto::receive::{Inbox, Verifier, VerifierConfig};
use palanquin_robot::detect::Scan;
use palanquin_robot::{MemberTask, Mission, Note, RobotCore, Sensors};

mod common;

use common::{MS, TEAM, arm_state, key, robot_config, setpoint};

/// Robot 2 (differential drive, at the formation origin) and robot 1 (omnidirectional,
/// 1.3 m ahead), as in the paper's experiment 3 where the rear robot leads first.
fn mission(leader: u16, obstacles: Vec<Obstacle>) -> Mission {
    Mission {
        task_id: 1,
        initial_leader: leader,
        members: vec![
            MemberTask {
                id: 1,
                platform: m::PlatformKind::Omni,
                arm: m::ArmKind::Fork,
                offset: Offset {
                    x: 1.3,
                    y: 0.0,
                    psi: 0.0,
                },
                arm_setpoint: setpoint(),
            },
            MemberTask {
                id: 2,
                platform: m::PlatformKind::Diff,
                arm: m::ArmKind::Active,
                offset: Offset::default(),
                arm_setpoint: setpoint(),
            },
        ],
        start: Pose2::default(),
        waypoints: vec![[10.0, 0.0]],
        known_obstacles: obstacles,
    }
}

struct Bot {
    core: RobotCore,
    pose: Pose2,
    sealer: Sealer,
    inbox: Inbox,
    silent_after: Option<u64>,
    sees: Vec<Obstacle>,
}

/// Ranges of a 61-beam forward scanner (±60 degrees, 4 m) against circles.
fn scan(pose: &Pose2, obstacles: &[Obstacle]) -> Scan {
    let (n, amin, step, rmax) = (61, -1.047, 2.094 / 60.0, 4.0);
    let ranges = (0..n)
        .map(|i| {
            let a = pose.theta + amin + i as f64 * step;
            let d = [a.cos(), a.sin()];
            obstacles
                .iter()
                .filter_map(|o| match *o {
                    Obstacle::Circle { center, radius } => {
                        let f = [pose.x - center[0], pose.y - center[1]];
                        let b = f[0] * d[0] + f[1] * d[1];
                        let c = f[0] * f[0] + f[1] * f[1] - radius * radius;
                        let disc = b * b - c;
                        (disc >= 0.0 && -b - disc.sqrt() > 0.0).then(|| -b - disc.sqrt())
                    }
                    Obstacle::Box { .. } => None,
                })
                .fold(0.0f64, |acc, r| if acc == 0.0 { r } else { acc.min(r) })
        })
        .map(|r| if r >= rmax { 0.0 } else { r })
        .collect();
    Scan {
        angle_min: amin,
        angle_step: step,
        range_max: rmax,
        ranges,
    }
}

struct Run {
    bots: Vec<Bot>,
    loss: f64,
    rng: u64,
    min_gap: f64,
    max_gap: f64,
    closest: f64,
    hidden: Vec<Obstacle>,
}

impl Run {
    fn new(leader: u16, obstacles_known: Vec<Obstacle>, hidden: Vec<Obstacle>, loss: f64) -> Run {
        let ms = mission(leader, obstacles_known);
        let bots = [
            (1u16, PlatformKind::Omni, Pose2::new(1.3, 0.0, 0.0)),
            (2, PlatformKind::Diff, Pose2::default()),
        ]
        .into_iter()
        .map(|(id, kind, pose)| {
            let cfg = VerifierConfig::new(TEAM, id, &[1, 2]);
            Bot {
                core: RobotCore::new(robot_config(id, kind), ms.clone()).unwrap(),
                pose,
                sealer: Sealer::new(key(), TEAM, id, 1),
                inbox: Inbox::new(Verifier::new(key(), &cfg).unwrap()),
                silent_after: None,
                // Only the front robot (1) can see ahead past the box.
                sees: if id == 1 { hidden.clone() } else { Vec::new() },
            }
        })
        .collect();
        Run {
            bots,
            loss,
            rng: 0x9E37_79B9_7F4A_7C15,
            min_gap: f64::INFINITY,
            max_gap: 0.0,
            closest: f64::INFINITY,
            hidden,
        }
    }

    fn lose(&mut self) -> bool {
        // xorshift64*: seeded, deterministic.
        self.rng ^= self.rng >> 12;
        self.rng ^= self.rng << 25;
        self.rng ^= self.rng >> 27;
        let x = self.rng.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11;
        (x as f64 / (1u64 << 53) as f64) < self.loss
    }

    fn run(&mut self, until_ms: u64) {
        for t in (0..until_ms).map(|k| k * MS) {
            if t % (20 * MS) == 0 {
                let mut wire: Vec<(usize, u16, Vec<u8>)> = Vec::new();
                for (i, b) in self.bots.iter_mut().enumerate() {
                    if b.silent_after.is_some_and(|s| t >= s) {
                        continue;
                    }
                    b.sealer.set_epoch(b.core.epoch());
                    for (dest, msg) in b.core.poll_bus(t, &b.pose) {
                        let mut buf = [0u8; 576];
                        let n = b.sealer.seal(t, dest, &msg, &mut buf).unwrap();
                        wire.push((i, dest, buf[..n].to_vec()));
                    }
                }
                for (from, _dest, d) in wire {
                    for j in 0..self.bots.len() {
                        if j == from || self.lose() {
                            continue;
                        }
                        let b = &mut self.bots[j];
                        if let Ok(a) = b.inbox.handle(t + MS, &d) {
                            b.core.on_message(t + MS, &a);
                        }
                    }
                }
            }
            if t % (10 * MS) == 0 {
                for b in &mut self.bots {
                    let arm = Some(arm_state());
                    let scan =
                        (t % (100 * MS) == 0 && !b.sees.is_empty()).then(|| scan(&b.pose, &b.sees));
                    let a = b.core.tick(
                        t,
                        &Sensors {
                            odometry: b.pose,
                            arm,
                            scan,
                        },
                    );
                    let d = rotate([a.drive.vx, a.drive.vy], b.pose.theta);
                    b.pose = Pose2::new(
                        b.pose.x + d[0] * 0.01,
                        b.pose.y + d[1] * 0.01,
                        b.pose.theta + a.drive.omega * 0.01,
                    );
                }
                // Distance between robot 1 and robot 2's home point (what the box spans).
                let home = self.bots[1].pose.transform_point([0.568, -0.254]);
                let front = self.bots[0].pose;
                let gap = (front.x - home[0]).hypot(front.y - home[1]);
                for b in &self.bots {
                    let c = palanquin_formation::obstacle::clearance(
                        &self.hidden,
                        [b.pose.x, b.pose.y],
                    );
                    self.closest = self.closest.min(c);
                }
                if t > 1000 * MS {
                    self.min_gap = self.min_gap.min(gap);
                    self.max_gap = self.max_gap.max(gap);
                }
            }
        }
    }

    fn stop_reasons(&self) -> Vec<Option<(m::StopReason, u16)>> {
        self.bots.iter().map(|b| b.core.stopped()).collect()
    }
}

#[test]
fn the_team_carries_to_the_goal_and_stops_there() {
    let mut r = Run::new(1, vec![], vec![], 0.0);
    r.run(50_000);
    for b in &r.bots {
        assert_eq!(
            b.core.stopped(),
            Some((m::StopReason::TaskComplete, 0)),
            "robot {}",
            b.core.id()
        );
    }
    assert!(
        r.bots[0].pose.x > 11.2 && r.bots[0].pose.x < 11.4,
        "front at {:?}",
        r.bots[0].pose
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
    let front = &r.bots[0].core;
    let rear = &r.bots[1].core;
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
fn a_silent_peer_stops_the_team_within_the_timeout() {
    let mut r = Run::new(1, vec![], vec![], 0.0);
    r.bots[1].silent_after = Some(5_000 * MS);
    r.run(6_000);
    let notes = r.bots[0].core.notes();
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
    // Last datagram at 4.98 s (received 4.981 s); timeout 200 ms; a 10 ms tick.
    assert!(*t > 5_100 * MS && *t <= 5_200 * MS, "stopped at {t}");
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
        r.bots[1].core.max_plan_age_ns() >= 40 * MS,
        "loss must have aged some plans"
    );
    assert!(r.bots[1].core.max_plan_age_ns() < 400 * MS);
}
