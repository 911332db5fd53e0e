//! The robot runtime's own rules, one robot at a time (the team behaviour is in team.rs and
//! roster.rs): what stale inputs mean, who a broadcast reaches, scans handed once, message
//! times clamped into the tick, exit at rest.

use palanquin_follower::PlatformKind;
use palanquin_formation::pose::Pose2;
use palanquin_proto::message::{self as m};
use palanquin_robot::runtime::{
    DEFAULT_ARM_STATE_TIMEOUT_NS, DEFAULT_ODOMETRY_TIMEOUT_NS, Inputs, Odometry, RobotRuntime,
    RuntimeConfig, Stamped,
};
use palanquin_robot::{Mission, Note, RobotCore};

mod common;

use common::harness::{TICK, Team};
use common::{MS, TEAM, arm_state, key, robot_config, two_robot_mission};
use palanquin_proto::receive::{Verifier, VerifierConfig};
use palanquin_proto::{BROADCAST, Sealer};

fn mission() -> Mission {
    two_robot_mission(1, Vec::new())
}

fn config(peers: Vec<u16>) -> RuntimeConfig {
    RuntimeConfig {
        control_rate_hz: 100.0,
        bus_rate_hz: 50.0,
        odometry_timeout_ns: DEFAULT_ODOMETRY_TIMEOUT_NS,
        arm_state_timeout_ns: Some(DEFAULT_ARM_STATE_TIMEOUT_NS),
        detects_obstacles: false,
        exit_after_stop_s: 1.0,
        peers,
    }
}

fn odometry(pose: Pose2, twist: [f64; 3], at: u64) -> Option<Stamped<Odometry>> {
    Some(Stamped {
        value: Odometry { pose, twist },
        received_ns: at,
        seq: at,
    })
}

fn arm(at: u64) -> Option<Stamped<m::ArmState>> {
    Some(Stamped {
        value: arm_state(),
        received_ns: at,
        seq: at,
    })
}

/// A team of two that carries until it moves, then the test's runtime takes over robot `i`.
fn moving_team() -> Team {
    let ms = mission();
    let mut team = Team::new(vec![
        (
            RobotCore::new(robot_config(1, PlatformKind::Omni), ms.clone()).unwrap(),
            Pose2::new(1.3, 0.0, 0.0),
        ),
        (
            RobotCore::new(robot_config(2, PlatformKind::Diff), ms).unwrap(),
            Pose2::default(),
        ),
    ]);
    assert!(
        team.run_until(5_000, |t| t.bots[1].twist[0] > 0.05),
        "the team moves"
    );
    team
}

#[test]
fn nothing_is_driven_before_the_first_odometry() {
    let core = RobotCore::new(robot_config(2, PlatformKind::Diff), mission()).unwrap();
    let mut rt = RobotRuntime::new(core, config(vec![1]));
    for k in 0..50 {
        let tick = rt.tick(k * TICK, &Inputs::default(), []);
        assert_eq!(tick.drive, None, "tick {k}");
        assert!(!tick.odometry_fresh && tick.bus.is_none() && !tick.exit);
    }
    assert_eq!(rt.ticks(), 50);
}

#[test]
fn stale_odometry_drives_zero_for_as_long_as_it_is_stale() {
    let mut team = moving_team();
    let bot = &mut team.bots[1];
    let t0 = team.t;
    let pose = bot.pose;
    // The plant falls silent: its last odometry ages past the timeout and stays stale.
    let mut fresh_moving = 0;
    for k in 0..100 {
        let now = t0 + k * TICK;
        let tick = bot.runtime.tick(
            now,
            &Inputs {
                odometry: odometry(pose, [0.2, 0.0, 0.0], t0),
                scan: None,
                arm: arm(now),
                lift: None,
            },
            [],
        );
        let d = tick.drive.expect("odometry was seen");
        if now - t0 > DEFAULT_ODOMETRY_TIMEOUT_NS {
            assert!(!tick.odometry_fresh, "{k}");
            assert_eq!((d.vx, d.vy, d.omega), (0.0, 0.0, 0.0), "tick {k}");
        } else {
            assert!(tick.odometry_fresh, "{k}");
            fresh_moving += u64::from(d.vx.abs() > 1e-3);
        }
    }
    assert!(fresh_moving > 0, "it drove while the odometry was fresh");
}

#[test]
fn a_stale_arm_state_is_withheld_and_the_core_stops_for_it() {
    let mut team = moving_team();
    let bot = &mut team.bots[1];
    let t0 = team.t;
    let pose = bot.pose;
    let mut stopped_at = None;
    for k in 0..40 {
        let now = t0 + k * TICK;
        // The arm-fw's last state is from t0; the odometry stays fresh.
        bot.runtime.tick(
            now,
            &Inputs {
                odometry: odometry(pose, [0.0; 3], now),
                scan: None,
                arm: arm(t0),
                lift: None,
            },
            [],
        );
        if stopped_at.is_none() && bot.core().stopped().is_some() {
            stopped_at = Some(now);
        }
    }
    let at = stopped_at.expect("the core stopped");
    assert_eq!(bot.core().stopped(), Some((m::StopReason::LinkDown, 2)));
    assert!(
        at > t0 + DEFAULT_ARM_STATE_TIMEOUT_NS
            && at <= t0 + DEFAULT_ARM_STATE_TIMEOUT_NS + 2 * TICK,
        "stopped {} ms after the arm's last state",
        (at - t0) / MS
    );
}

#[test]
fn bus_messages_go_out_every_second_tick_to_the_audience() {
    let mut team = moving_team();
    // Robot 1 leads a task of 1 and 2; robot 9 is configured as a peer but in no task: the
    // leader's broadcasts do not reach it, a unicast would.
    let bot = &mut team.bots[0];
    let t0 = team.t;
    let core = RobotCore::new(robot_config(1, PlatformKind::Omni), mission()).unwrap();
    let mut rt = RobotRuntime::new(core, config(vec![2, 9]));
    let pose = bot.pose;
    let mut bus_ticks = Vec::new();
    for k in 0..20 {
        let now = t0 + k * TICK;
        let tick = rt.tick(
            now,
            &Inputs {
                odometry: odometry(pose, [0.0; 3], now),
                scan: None,
                arm: None,
                lift: None,
            },
            [],
        );
        if let Some(bus) = tick.bus {
            bus_ticks.push(k);
            assert_eq!(bus.epoch, rt.core().epoch());
            assert!(!bus.sends.is_empty(), "the leader always says something");
            for s in &bus.sends {
                assert_eq!(s.dest, palanquin_proto::BROADCAST, "{:?}", s.message);
                assert_eq!(s.to, vec![2], "{:?}", s.message);
            }
        }
    }
    assert_eq!(bus_ticks, (0..20).step_by(2).collect::<Vec<_>>());
}

#[test]
fn a_message_received_before_the_previous_tick_is_taken_at_that_tick() {
    // Robot 2 alone: a Stop from robot 1 reaches its runtime with a receive time before its
    // previous tick (a receiver thread's clock read racing the loop's). The core must see a
    // time that never goes backwards: the stop is noted at the previous tick, not before.
    let core = RobotCore::new(robot_config(2, PlatformKind::Diff), mission()).unwrap();
    let mut rt = RobotRuntime::new(core, config(vec![1]));
    let pose = Pose2::default();
    let inputs = |now| Inputs {
        odometry: odometry(pose, [0.0; 3], now),
        scan: None,
        arm: arm(now),
        lift: None,
    };
    for k in 0..=100 {
        rt.tick(k * TICK, &inputs(k * TICK), []);
    }
    let prev = 100 * TICK;
    let mut sealer = Sealer::new(key(), TEAM, 1, 1);
    let mut verifier = Verifier::new(key(), &VerifierConfig::new(TEAM, 2, &[1])).unwrap();
    let stop = m::Message::Stop(m::Stop {
        reason: m::StopReason::Operator,
        detail: 0,
        member: 1,
    });
    let mut buf = [0u8; 576];
    let n = sealer
        .seal(prev - 50 * MS, BROADCAST, &stop, &mut buf)
        .unwrap();
    let late = verifier.verify(prev - 40 * MS, &buf[..n]).unwrap();
    rt.tick(prev + TICK, &inputs(prev + TICK), [late]);
    let (t, _) = rt
        .core()
        .notes()
        .iter()
        .find(|(_, n)| matches!(n, Note::Stopped { .. }))
        .expect("the Stop was taken");
    assert_eq!(*t, prev, "stamped at the previous tick");
    assert_eq!(rt.core().stopped(), Some((m::StopReason::Operator, 1)));
}

#[test]
fn a_robot_exits_only_after_its_part_is_over_and_it_rested_for_the_linger_time() {
    let ms = mission();
    let mut team = Team::new(vec![
        (
            RobotCore::new(robot_config(1, PlatformKind::Omni), ms.clone()).unwrap(),
            Pose2::new(1.3, 0.0, 0.0),
        ),
        (
            RobotCore::new(robot_config(2, PlatformKind::Diff), ms).unwrap(),
            Pose2::default(),
        ),
    ]);
    assert!(team.run_until(60_000, |t| t.bots.iter().all(|b| b.exited_at.is_some())));
    for b in &team.bots {
        let done = b
            .core()
            .notes()
            .iter()
            .find(|(_, n)| matches!(n, Note::Stopped { .. }))
            .map(|(t, _)| *t)
            .expect("stopped");
        assert_eq!(b.core().stopped(), Some((m::StopReason::TaskComplete, 0)));
        let exited = b.exited_at.unwrap();
        assert!(
            exited >= done + 1_000 * MS,
            "robot {} exited {} ms after its stop",
            b.core().id(),
            (exited - done) / MS
        );
    }
}
