//! Planar poses and the frame conversions used across the team.

use serde::{Deserialize, Serialize};

/// A planar pose: position in metres, heading in radians (counter-clockwise from world x).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose2 {
    /// x in metres.
    pub x: f64,
    /// y in metres.
    pub y: f64,
    /// Heading in radians.
    pub theta: f64,
}

impl Pose2 {
    /// A pose from its parts.
    pub const fn new(x: f64, y: f64, theta: f64) -> Self {
        Pose2 { x, y, theta }
    }

    /// The world position of a point given in this pose's frame.
    pub fn transform_point(&self, p: [f64; 2]) -> [f64; 2] {
        let r = rotate(p, self.theta);
        [self.x + r[0], self.y + r[1]]
    }

    /// `self ⊕ other`: the pose `other`, given in this pose's frame, expressed in the world.
    pub fn compose(&self, other: &Pose2) -> Pose2 {
        let p = self.transform_point([other.x, other.y]);
        Pose2::new(p[0], p[1], wrap_angle(self.theta + other.theta))
    }

    /// The inverse pose: `self.compose(&self.inverse())` is the identity.
    pub fn inverse(&self) -> Pose2 {
        let p = rotate([-self.x, -self.y], -self.theta);
        Pose2::new(p[0], p[1], wrap_angle(-self.theta))
    }

    /// `other` expressed in this pose's frame (`self⁻¹ ⊕ other`).
    pub fn relative(&self, other: &Pose2) -> Pose2 {
        self.inverse().compose(other)
    }

    /// Euclidean distance between the positions of two poses.
    pub fn distance(&self, other: &Pose2) -> f64 {
        (self.x - other.x).hypot(self.y - other.y)
    }
}

/// Rotates a vector by `angle` radians.
pub fn rotate(v: [f64; 2], angle: f64) -> [f64; 2] {
    let (s, c) = angle.sin_cos();
    [c * v[0] - s * v[1], s * v[0] + c * v[1]]
}

/// Wraps an angle to `(-pi, pi]`: the workspace's one rule (the no_std arm firmware keeps the
/// same rule, bit for bit, in `palanquin_arm_fw::kinematics::wrap_angle`; plant's tests pin
/// the two together). An angle already in range is returned unchanged (bit for bit); others go
/// through IEEE `remainder`, which is exact, so a turn or many out land on the same value.
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    if a > -PI && a <= PI {
        return a;
    }
    // r = a - n 2 pi with n the nearest integer (ties to even): in [-pi, pi]; -pi is pi.
    let r = libm::remainder(a, TAU);
    if r <= -PI { r + TAU } else { r }
}

/// Converts a point of the arm frame of PAPER.md (x to the right, y along the heading) into the
/// body frame (x along the heading, y to the left): `(x_a, y_a) -> (y_a, -x_a)`.
pub fn arm_to_body(xa: f64, ya: f64) -> [f64; 2] {
    [ya, -xa]
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn compose_with_inverse_is_identity(x in -50.0..50.0f64, y in -50.0..50.0f64, t in -7.0..7.0f64) {
            let p = Pose2::new(x, y, t);
            let id = p.compose(&p.inverse());
            prop_assert!(id.x.abs() < 1e-9 && id.y.abs() < 1e-9 && id.theta.abs() < 1e-9);
        }

        #[test]
        fn relative_undoes_compose(x in -5.0..5.0f64, y in -5.0..5.0f64, t in -3.0..3.0f64,
                                   u in -5.0..5.0f64, v in -5.0..5.0f64, s in -3.0..3.0f64) {
            let a = Pose2::new(x, y, t);
            let b = Pose2::new(u, v, s);
            let r = a.relative(&a.compose(&b));
            prop_assert!((r.x - b.x).abs() < 1e-9 && (r.y - b.y).abs() < 1e-9);
            prop_assert!(wrap_angle(r.theta - b.theta).abs() < 1e-9);
        }

        #[test]
        fn wrap_stays_in_range(a in -100.0..100.0f64) {
            let w = wrap_angle(a);
            prop_assert!(w > -std::f64::consts::PI - 1e-12 && w <= std::f64::consts::PI + 1e-12);
            let k = ((a - w) / std::f64::consts::TAU).round();
            prop_assert!((k * std::f64::consts::TAU - (a - w)).abs() < 1e-9);
        }
    }

    #[test]
    fn wrap_keeps_in_range_angles_and_lands_strictly_inside_at_the_ends() {
        use std::f64::consts::{PI, TAU};
        for a in [0.1, -0.1, PI, 3.0, -3.0, 1e-300] {
            assert_eq!(wrap_angle(a).to_bits(), a.to_bits(), "{a}");
        }
        for a in [
            -PI,
            PI + TAU,
            -PI - TAU,
            3.0 * PI,
            -3.0 * PI,
            1e6,
            -1e6,
            PI + 1e-15,
        ] {
            let w = wrap_angle(a);
            assert!(w > -PI && w <= PI, "{a} -> {w}");
        }
        assert_eq!(wrap_angle(-PI), PI);
        assert!((wrap_angle(1.5 * PI) + 0.5 * PI).abs() < 1e-15);
    }

    #[test]
    fn arm_home_of_the_testbed_is_ahead_and_to_the_right() {
        let b = arm_to_body(0.254, 0.568);
        assert_eq!(b, [0.568, -0.254]);
    }
}
