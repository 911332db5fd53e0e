//! A member's place in the formation.
//!
//! Each member is given its pose relative to the leader's frame, `offset = (x, y, psi)` with x
//! forward and y to the left of the leader (the paper's `(r_1i, psi_1i)` is the in-line case
//! `x = -r_1i, y = 0`). Every point fixed to the member's nominal pose moves with the formation
//! frame as a rigid body; that is what the member must track.

use crate::pose::{Pose2, rotate};
use crate::trajectory::State;
use serde::{Deserialize, Serialize};

/// A member's nominal pose in the leader's (formation) frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Offset {
    /// Forward of the leader, m.
    pub x: f64,
    /// Left of the leader, m.
    pub y: f64,
    /// Heading relative to the leader, rad.
    pub psi: f64,
}

impl Offset {
    /// As a pose in the formation frame.
    pub fn pose(&self) -> Pose2 {
        Pose2::new(self.x, self.y, self.psi)
    }
}

/// Position, velocity and acceleration of one point (world frame).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PointMotion {
    /// Position, m.
    pub pos: [f64; 2],
    /// Velocity, m/s.
    pub vel: [f64; 2],
    /// Acceleration, m/s^2 (angular acceleration of the frame neglected).
    pub acc: [f64; 2],
}

/// The motion of a point fixed at `d` in the formation frame (rigid-body kinematics).
pub fn rigid_point(frame: &State, d: [f64; 2]) -> PointMotion {
    let rd = rotate(d, frame.pose.theta);
    let w = frame.omega;
    PointMotion {
        pos: [frame.pose.x + rd[0], frame.pose.y + rd[1]],
        vel: [frame.vel[0] - w * rd[1], frame.vel[1] + w * rd[0]],
        // Centripetal, and tangential from the angular acceleration.
        acc: [
            frame.acc[0] - w * w * rd[0] - frame.alpha * rd[1],
            frame.acc[1] - w * w * rd[1] + frame.alpha * rd[0],
        ],
    }
}

/// The member's nominal pose in the world, with its velocity and angular velocity.
pub fn member_state(frame: &State, offset: &Offset) -> (Pose2, PointMotion, f64) {
    let pose = frame.pose.compose(&offset.pose());
    (pose, rigid_point(frame, [offset.x, offset.y]), frame.omega)
}

/// The motion of a point `h` given in the member's body frame (x forward, y left), with the
/// member at its nominal place in the formation.
pub fn member_point(frame: &State, offset: &Offset, h: [f64; 2]) -> PointMotion {
    let hp = rotate(h, offset.psi);
    rigid_point(frame, [offset.x + hp[0], offset.y + hp[1]])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_point_behind_a_turning_frame_moves_sideways() {
        // Frame at the origin heading +x, moving at 1 m/s and turning left at 0.5 rad/s.
        let f = State {
            pose: Pose2::new(0.0, 0.0, 0.0),
            vel: [1.0, 0.0],
            omega: 0.5,
            acc: [0.0, 0.5],
            alpha: 0.0,
        };
        let m = rigid_point(&f, [-1.3, 0.0]);
        assert_eq!(m.pos, [-1.3, 0.0]);
        // omega x r: the tail swings to the right (negative y).
        assert!((m.vel[0] - 1.0).abs() < 1e-12 && (m.vel[1] + 0.65).abs() < 1e-12);
    }

    #[test]
    fn a_point_ahead_of_a_frame_that_turns_ever_faster_is_swung_round() {
        // At rest at the origin heading +x, starting to turn left at 0.1 rad/s^2: a point 2 m
        // ahead accelerates to the left at alpha r, which a clothoid's entry asks of a far member.
        let f = State {
            alpha: 0.1,
            ..State::default()
        };
        let m = rigid_point(&f, [2.0, 0.0]);
        assert!(
            m.acc[0].abs() < 1e-12 && (m.acc[1] - 0.2).abs() < 1e-12,
            "{:?}",
            m.acc
        );
    }

    #[test]
    fn member_point_composes_offset_and_body_point() {
        let f = State {
            pose: Pose2::new(1.0, 2.0, std::f64::consts::FRAC_PI_2),
            ..State::default()
        };
        let off = Offset {
            x: -1.0,
            y: 0.0,
            psi: 0.0,
        };
        let m = member_point(&f, &off, [0.5, 0.0]);
        assert!((m.pos[0] - 1.0).abs() < 1e-12 && (m.pos[1] - 1.5).abs() < 1e-12);
        let (pose, _, _) = member_state(&f, &off);
        assert!((pose.x - 1.0).abs() < 1e-12 && (pose.y - 1.0).abs() < 1e-12);
    }
}
