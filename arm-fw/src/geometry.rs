//! Geometry of the actively controlled compliant arm (Robot B): a planar 3-RPR in-parallel
//! manipulator. Three limbs join base points fixed on the platform to points fixed on the palm;
//! each limb is a ball-screw linear actuator in series with a linear spring.
//!
//! Frames follow PAPER.md: the arm frame is the platform frame with **y along the platform's
//! heading and x to its right**. A palm pose is `(x_a, y_a, theta_a)` in that frame; a palm point
//! `b` (palm frame) sits at `p + R(theta_a) b`.
//!
//! The paper gives no limb geometry. The values of [`ArmGeometry::testbed`] are ours, chosen so
//! that the home pose is the testbed's `x_a = 254 mm, y_a = 568 mm, theta_a = 0` with every limb at
//! mid-stroke, and so that the Jacobian is well conditioned there (limbs 1 and 2 push the palm
//! forward from either side, inclined by about 19.5 degrees; limb 3 pushes it sideways).
//! Scaled condition number of the Jacobian at home: about 1.4 (see [`crate::kinematics`]).
//!
//! Limb bookkeeping shared by the firmware and the plant: limb length
//! `l_i = actuator_pos_i + spring_free_length + spring_deflection_i`, limb force
//! `tau_i = -spring_k * spring_deflection_i` (compression positive). Forward kinematics, the
//! Jacobian and statics live in [`crate::kinematics`] and [`crate::statics`].

use libm::{sincos, sqrt};

/// A planar pose or displacement `(x, y, theta)` in metres and radians.
pub type Pose = [f64; 3];

/// Number of limbs of the in-parallel arm.
pub const LIMBS: usize = 3;

/// The mechanical description of one arm. All lengths in metres, stiffness in N/m, speeds in m/s.
///
/// With the `serde` feature it is also the `[geometry]` table of configuration files, keys as
/// the field names (no mirror type needed).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct ArmGeometry {
    /// Base attachment points in the platform (arm) frame.
    pub base: [[f64; 2]; LIMBS],
    /// Palm attachment points in the palm frame.
    pub palm: [[f64; 2]; LIMBS],
    /// The home pose of the palm in the arm frame (centre of the workspace).
    pub home: Pose,
    /// Physical stiffness of each limb's series spring.
    pub spring_k: f64,
    /// Length of a limb at home with its spring relaxed and its actuator at mid-stroke.
    /// A limb's length is `actuator position + spring_free_length + spring deflection`.
    pub spring_free_length: f64,
    /// Actuator position range (ball-screw stroke), `[min, max]`.
    pub stroke: [f64; 2],
    /// Maximum actuator speed.
    pub max_speed: f64,
}

impl ArmGeometry {
    /// Our model of the testbed's arm (see the module docs for why these values).
    pub const fn testbed() -> Self {
        // Home palm point p_h = (0.254, 0.568). Palm points sit 20 mm behind the palm's contact
        // line; limbs 1 and 2 rise from base points 100 mm outboard and 283 mm behind them
        // (length 0.3002 m); limb 3 is horizontal, 300 mm long, from the left.
        ArmGeometry {
            base: [[0.034, 0.265], [0.474, 0.265], [-0.046, 0.548]],
            palm: [[-0.12, -0.02], [0.12, -0.02], [0.0, -0.02]],
            home: [0.254, 0.568, 0.0],
            spring_k: 5000.0,
            spring_free_length: 0.15,
            stroke: [0.075, 0.225],
            max_speed: 0.15,
        }
    }

    /// The world (arm-frame) position of palm point `i` when the palm is at `pose`.
    pub fn palm_point(&self, pose: &Pose, i: usize) -> [f64; 2] {
        let (s, c) = sincos(pose[2]);
        self.palm_point_sc(pose, s, c, i)
    }

    /// [`palm_point`](Self::palm_point) with `sin` and `cos` of `pose[2]` known (the same
    /// expression, so the same bits).
    fn palm_point_sc(&self, pose: &Pose, s: f64, c: f64, i: usize) -> [f64; 2] {
        let b = self.palm[i];
        [pose[0] + c * b[0] - s * b[1], pose[1] + s * b[0] + c * b[1]]
    }

    /// Limb vector `palm_point - base` of limb `i` at `pose` (arm frame).
    pub fn limb_vector(&self, pose: &Pose, i: usize) -> [f64; 2] {
        let q = self.palm_point(pose, i);
        [q[0] - self.base[i][0], q[1] - self.base[i][1]]
    }

    /// Every limb vector at `pose` with one sine and cosine (the hot path of forward
    /// kinematics: each Newton step needs all three); returns them with `(sin, cos)` of
    /// `pose[2]`. Bit for bit what [`limb_vector`](Self::limb_vector) gives per limb.
    pub fn limb_vectors(&self, pose: &Pose) -> ([[f64; 2]; LIMBS], [f64; 2]) {
        // libm's sincos shares one argument reduction and the kernels of sin and cos: the
        // same bits as the two calls, for about half the cost.
        let (s, c) = sincos(pose[2]);
        let v = core::array::from_fn(|i| {
            let q = self.palm_point_sc(pose, s, c, i);
            [q[0] - self.base[i][0], q[1] - self.base[i][1]]
        });
        (v, [s, c])
    }

    /// Inverse kinematics, exact and closed form: the three limb lengths at palm `pose`.
    pub fn limb_lengths(&self, pose: &Pose) -> [f64; LIMBS] {
        let (v, _) = self.limb_vectors(pose);
        v.map(|v| sqrt(v[0] * v[0] + v[1] * v[1]))
    }

    /// Mid-stroke actuator position.
    pub fn mid_stroke(&self) -> f64 {
        0.5 * (self.stroke[0] + self.stroke[1])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn home_puts_every_limb_at_mid_stroke_with_relaxed_springs() {
        let g = ArmGeometry::testbed();
        for l in g.limb_lengths(&g.home) {
            let free = g.mid_stroke() + g.spring_free_length;
            assert!((l - free).abs() < 1e-3, "limb length {l} vs {free}");
        }
    }
}
