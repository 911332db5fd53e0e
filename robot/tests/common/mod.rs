//! Shared set-up of the in-memory team tests (team.rs, roster.rs): the team key, an active
//! arm's set point and state, and a member's core configuration.

#![allow(dead_code)] // each test binary uses its own part

pub mod harness;

use palanquin_follower::{FollowerConfig, PlatformKind};
use palanquin_formation::drive::LookAhead;
use palanquin_formation::member::Offset;
use palanquin_formation::obstacle::Obstacle;
use palanquin_formation::pose::Pose2;
use palanquin_leader::path::TurnSpec;
use palanquin_leader::planner::PlannerConfig;
use palanquin_leader::profile::{Limits, MemberLimits};
use palanquin_leader::route::FootCircle;
use palanquin_proto::TeamKey;
use palanquin_proto::message as m;
use palanquin_robot::detect::DetectConfig;
use palanquin_robot::{MemberTask, Mission, RobotConfig};

/// One millisecond, ns.
pub const MS: u64 = 1_000_000;
/// The tests' team id.
pub const TEAM: u16 = 7;

/// An active arm at home holding the 44 N squeeze of [`setpoint`], fault-free.
pub fn arm_state() -> m::ArmState {
    m::ArmState {
        pose: m::ArmPose {
            x_a: 0.254,
            y_a: 0.568,
            theta_a: 0.0,
        },
        wrench: m::Wrench {
            fx: 0.0,
            fy: 44.0,
            mz: 0.0,
        },
        mode: m::ArmMode::Stiffness,
        faults: m::ArmFaults::empty(),
    }
}

pub fn setpoint() -> m::ArmSetpoint {
    m::ArmSetpoint {
        mode: m::ArmMode::Stiffness,
        x0: m::ArmPose {
            x_a: 0.254,
            y_a: 0.568,
            theta_a: 0.0,
        },
        stiffness: m::Stiffness::diagonal(350.0, 525.0, 90.0),
        preload: m::Wrench {
            fx: 0.0,
            fy: 44.0,
            mz: 0.0,
        },
        force: m::Wrench::default(),
    }
}

pub fn robot_config(id: u16, platform: PlatformKind) -> RobotConfig {
    RobotConfig {
        id,
        follower: FollowerConfig {
            platform,
            offset: Offset::default(),
            look_ahead: LookAhead {
                gain: 1.0,
                home: [0.254, 0.568],
                enabled: true,
            },
            omni_kp: 1.0,
            omni_ktheta: 1.0,
            diff_reference: palanquin_follower::DiffReference::RigidPoint,
            odom_kp: 0.0,
            v_max: 0.6,
            omega_max: 1.0,
            stop_duration_s: 2.0,
            stale_after_ns: 200 * MS,
            velocity_lag_s: 0.0,
        },
        leader_odom_kp: 1.0,
        planner: PlannerConfig {
            turn: TurnSpec {
                radius: 1.5,
                clothoid_length: 0.5,
            },
            min_radius: 0.6,
            limits: Limits {
                v_max: 0.3,
                a_max: 0.2,
                d_max: 0.2,
                alpha_max: 0.5,
                members: vec![
                    MemberLimits {
                        point: [0.0, 0.0],
                        v_max: 0.5,
                        a_max: 0.4,
                        a_lat_max: 0.4,
                        omega_max: 0.8,
                    },
                    MemberLimits {
                        point: [1.3, 0.0],
                        v_max: 0.5,
                        a_max: 0.4,
                        a_lat_max: 0.4,
                        omega_max: 0.8,
                    },
                ],
            },
            footprint: vec![
                FootCircle {
                    center: [0.0, 0.0],
                    radius: 0.35,
                },
                FootCircle {
                    center: [0.65, 0.0],
                    radius: 0.35,
                },
                FootCircle {
                    center: [1.3, 0.0],
                    radius: 0.35,
                },
            ],
            clearance: 0.2,
            splice_lead_ns: 300 * MS,
            spacing_ns: 100 * MS,
            samples: 21,
        },
        detect: DetectConfig::default(),
        peer_timeout_ns: 200 * MS,
        start_delay_ns: 500 * MS,
        event_repeats: 5,
        bus_rate_hz: 50.0,
        grant_retry_ns: 500 * MS,
    }
}

/// Member `id`'s place: 1 is omnidirectional with a fork 1.3 m ahead of the formation origin,
/// 2 differential with the active arm at the origin (experiment 3's robots), any other
/// omnidirectional with a fork beside them (0.65 m ahead, 0.7 m left).
pub fn member(id: u16) -> MemberTask {
    let (platform, arm, [x, y]) = match id {
        1 => (m::PlatformKind::Omni, m::ArmKind::Fork, [1.3, 0.0]),
        2 => (m::PlatformKind::Diff, m::ArmKind::Active, [0.0, 0.0]),
        _ => (m::PlatformKind::Omni, m::ArmKind::Fork, [0.65, 0.7]),
    };
    MemberTask {
        id,
        platform,
        arm,
        offset: Offset { x, y, psi: 0.0 },
        arm_setpoint: setpoint(),
    }
}

/// Robots 1 and 2 ([`member`]) carrying 10 m along x, led by `leader`, knowing `known`.
pub fn two_robot_mission(leader: u16, known: Vec<Obstacle>) -> Mission {
    Mission {
        task_id: 1,
        initial_leader: leader,
        members: vec![member(1), member(2)],
        start: Pose2::default(),
        waypoints: vec![[10.0, 0.0]],
        known_obstacles: known,
    }
}

/// The tests' team key.
pub fn key() -> TeamKey {
    TeamKey::from_bytes([7u8; 32])
}
