//! Constructors for the paper's set-ups (PAPER.md, Sec. IV-V), so tests and the team simulator
//! of issue 4 start from the same worlds. Robot order is the paper's: index 0 is R1 (leader).
//!
//! Placement assumptions (the paper gives only distances between robots): every platform
//! starts at heading 0 (+x); `r_ij` is measured between platform reference points; a stiff
//! effector's palm is mounted where the object's face is (so its reach follows from the
//! distances), with no preload at t = 0: the active arm's controller closes the grasp.

use core::f64::consts::PI;

use crate::config::{
    ActiveArmConfig, BoardConfig, BoxConfig, EffectorConfig, Face, Grasp, LiftConfig, ObjectConfig,
    PlatformConfig, RangeSensorConfig, RobotConfig, StiffEffectorConfig, WorldConfig,
};
use crate::math::{arm_to_world, world_to_arm};

/// Exp. 1 active-arm stiffness `K = diag(350 N/m, 525 N/m, 90 N m)`.
pub const EXP1_ARM_STIFFNESS: [[f64; 3]; 3] =
    [[350.0, 0.0, 0.0], [0.0, 525.0, 0.0], [0.0, 0.0, 90.0]];
/// Exp. 1 desired wrench `(Fx, Fy, Mz) = (0, 44 N, 0)`.
pub const EXP1_PRELOAD: [f64; 3] = [0.0, 44.0, 0.0];
/// Exp. 2 force-mode target `(0, 44.48 N, 0)`.
pub const EXP2_FORCE: [f64; 3] = [0.0, 44.48, 0.0];
/// Exp. 1 passive stiffness as printed (indefinite; see [`crate::config::make_positive_definite`]).
pub const EXP1_PASSIVE_PRINTED: [[f64; 3]; 3] = [
    [20000.0, 0.0, -14000.0],
    [0.0, 35000.0, 0.0],
    [-14000.0, 0.0, 6500.0],
];
/// Exp. 6 K1 (robot C's passive arm) as printed (indefinite).
pub const EXP6_K1_PRINTED: [[f64; 3]; 3] = [
    [20000.0, 0.0, -16000.0],
    [0.0, 35000.0, 0.0],
    [-16000.0, 0.0, 7300.0],
];
/// Exp. 6 K2 (robot B's active arm) `diag(88 N/m, 175 N/m, 90 N m)`.
pub const EXP6_ARM_STIFFNESS: [[f64; 3]; 3] =
    [[88.0, 0.0, 0.0], [0.0, 175.0, 0.0], [0.0, 0.0, 90.0]];
/// Exp. 6 internal force f12 = 4.45 N (squeeze along the board).
pub const EXP6_PRELOAD: [f64; 3] = [0.0, 4.45, 0.0];
/// Exp. 1 distance A-B (m).
pub const EXP1_R12: f64 = 1.3;
/// Exp. 6 distances (m): C-B, C-A, B-A.
pub const EXP6_R: [f64; 3] = [2.315, 1.312, 1.355];

fn robot_b(pose: [f64; 3], face: Face) -> RobotConfig {
    RobotConfig {
        name: "B".into(),
        initial_pose: pose,
        platform: PlatformConfig::labmate(),
        effector: EffectorConfig::ActiveArm(ActiveArmConfig::default()),
        grasp: Grasp::Face(face),
        range_sensor: Some(RangeSensorConfig::default()),
    }
}

/// Mount (in the platform's arm frame) of a palm at world point `p` pushing along world angle
/// `push`, on a platform at `pose`.
fn mount_at(pose: [f64; 3], p: [f64; 2], push: f64) -> [f64; 3] {
    let a = world_to_arm(pose, p);
    [a[0], a[1], crate::math::wrap_angle(push - pose[2])]
}

/// Exp. 1: robot A (omni XR4000, stiff fork-lift, leader, index 0) in front, robot B
/// (Labmate, active arm, index 1) behind, the box between, `r12 = 1.3 m`, both at heading 0.
/// B starts at the origin; its palm at home touches the box's rear (`minus_x`) face.
pub fn exp1(seed: u64) -> WorldConfig {
    let b_pose = [0.0, 0.0, 0.0];
    let home = ActiveArmConfig::default().geometry.home;
    let palm_b = arm_to_world(b_pose, [home[0], home[1]]);
    let bx = BoxConfig::paper([palm_b[0] + 0.5 * 0.57, palm_b[1], 0.0]);
    let a_pose = [EXP1_R12, 0.0, 0.0];
    let front = [palm_b[0] + 0.57, palm_b[1]];
    let fork = StiffEffectorConfig::with_paper_stiffness(
        mount_at(a_pose, front, PI),
        EXP1_PASSIVE_PRINTED,
        0.3,
    );
    WorldConfig {
        seed,
        physics_rate_hz: 1000.0,
        gravity: crate::config::STANDARD_GRAVITY,
        robots: vec![
            RobotConfig {
                name: "A".into(),
                initial_pose: a_pose,
                platform: PlatformConfig::xr4000(),
                effector: EffectorConfig::ForkLift {
                    arm: fork,
                    lift: LiftConfig::default(),
                },
                grasp: Grasp::Face(Face::PlusX),
                range_sensor: Some(RangeSensorConfig::default()),
            },
            robot_b(b_pose, Face::MinusX),
        ],
        object: ObjectConfig::Box(bx),
        contact: Default::default(),
        obstacles: Vec::new(),
    }
}

/// Exp. 6: robot C (Labmate, passive revolute arm, leader, index 0) holds the board's front
/// (`plus_x`) end, robot B (active arm, index 1) its rear end, robot A (XR4000 fork-lift,
/// index 2) supports its centre from below. Distances `r12 = 2315 mm`, `r13 = 1312 mm`,
/// `r23 = 1355 mm`; A 1133 mm behind C along the C-B line and 662 mm to its right (the side of
/// B's arm offset, so the fork reaches under the board's centre).
///
/// C's platform centre sits on the board's centre line (0.254 m to the right of B's, B's
/// arm home offset), 2315 mm from B: its arm's revolute joint is at the platform centre, so
/// the squeeze passes through the joint. A free joint cannot hold a squeeze whose line misses
/// it: with C beside the line (0.254 m off) the 4.45 N squeeze would need 1.13 N m at the
/// joint, more than the line contact's moment (N w / 2 = 0.56 N m) and friction together
/// can give, and the board would be dropped.
pub fn exp6(seed: u64) -> WorldConfig {
    let [r12, r13, r23] = EXP6_R;
    let b_pose = [0.0, 0.0, 0.0];
    let lateral = -ActiveArmConfig::default().geometry.home[0];
    let c_pose = [(r12 * r12 - lateral * lateral).sqrt(), lateral, 0.0];
    // A from the two distances (law of cosines along the C-B line), to its right.
    let u = [c_pose[0] / r12, c_pose[1] / r12];
    let along = (r13 * r13 - r23 * r23 + r12 * r12) / (2.0 * r12);
    let side = (r13 * r13 - along * along).sqrt();
    let a_pose = [
        c_pose[0] - along * u[0] + side * u[1],
        c_pose[1] - along * u[1] - side * u[0],
        0.0,
    ];
    let home = ActiveArmConfig::default().geometry.home;
    let palm_b = arm_to_world(b_pose, [home[0], home[1]]);
    let board = BoardConfig::paper([palm_b[0] + 0.75, palm_b[1], 0.0]);
    let front = [palm_b[0] + 1.5, palm_b[1]];
    let centre = [palm_b[0] + 0.75, palm_b[1]];
    // Robot C's passive revolute arm: the joint at C's platform centre, the link back to the
    // palm's position on the board's front end (0.233 m); link inertia and joint
    // friction are our defaults (config.rs), no joint spring.
    let c_arm = StiffEffectorConfig {
        joint: Some([0.0, 0.0]),
        link_inertia: Some(crate::config::DEFAULT_LINK_INERTIA),
        joint_friction: Some(crate::config::DEFAULT_JOINT_FRICTION),
        joint_stiffness: Some(0.0),
        ..StiffEffectorConfig::with_paper_stiffness(
            mount_at(c_pose, front, PI),
            EXP6_K1_PRINTED,
            0.25,
        )
    };
    // K3 = 0 in the paper means no in-plane force on the board (our support is frictionless in
    // plane); the fork's own compliance is that of Exp. 1.
    let fork = StiffEffectorConfig::with_paper_stiffness(
        mount_at(a_pose, centre, 0.0),
        EXP1_PASSIVE_PRINTED,
        0.3,
    );
    WorldConfig {
        seed,
        physics_rate_hz: 1000.0,
        gravity: crate::config::STANDARD_GRAVITY,
        robots: vec![
            RobotConfig {
                name: "C".into(),
                initial_pose: c_pose,
                platform: PlatformConfig::labmate(),
                effector: EffectorConfig::PassiveRevolute(c_arm),
                grasp: Grasp::Face(Face::PlusX),
                range_sensor: Some(RangeSensorConfig::default()),
            },
            robot_b(b_pose, Face::MinusX),
            RobotConfig {
                name: "A".into(),
                initial_pose: a_pose,
                platform: PlatformConfig::xr4000(),
                effector: EffectorConfig::ForkLift {
                    arm: fork,
                    lift: LiftConfig::default(),
                },
                grasp: Grasp::Support,
                range_sensor: Some(RangeSensorConfig::default()),
            },
        ],
        object: ObjectConfig::Board(board),
        contact: Default::default(),
        obstacles: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp6_distances_match_the_paper() {
        let c = exp6(1);
        let p: Vec<[f64; 3]> = c.robots.iter().map(|r| r.initial_pose).collect();
        let d = |a: [f64; 3], b: [f64; 3]| (a[0] - b[0]).hypot(a[1] - b[1]);
        assert!((d(p[0], p[1]) - 2.315).abs() < 1e-9);
        assert!((d(p[0], p[2]) - 1.312).abs() < 1e-9);
        assert!((d(p[1], p[2]) - 1.355).abs() < 1e-9);
        // PAPER.md: about 1133 mm behind C along the C-B line and 662 mm to its side (right).
        let u = [(p[0][0] - p[1][0]) / 2.315, (p[0][1] - p[1][1]) / 2.315];
        let ca = [p[0][0] - p[2][0], p[0][1] - p[2][1]];
        let behind = ca[0] * u[0] + ca[1] * u[1];
        let right = ca[0] * u[1] - ca[1] * u[0];
        assert!(
            (behind - 1.133).abs() < 2e-3 && (right + 0.662).abs() < 2e-3,
            "{behind} {right}"
        );
        // C's revolute joint (its platform centre) is on the board's centre line.
        let board = match &c.object {
            crate::config::ObjectConfig::Board(b) => b.initial_pose,
            _ => unreachable!("exp6 carries the board"),
        };
        assert!((p[0][1] - board[1]).abs() < 1e-12);
        c.validate().unwrap();
        exp1(1).validate().unwrap();
    }
}
