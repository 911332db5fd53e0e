//! Platform velocity commands: feed-forward from the reference and the look-ahead law.
//!
//! **Differential drive (off-axle point).** A unicycle cannot follow an arbitrary rigid-body
//! motion of its nominal pose while the formation turns (that would need sideways velocity), so
//! it tracks one point instead: its arm's home point `h = (f, l)` in the body frame
//! (x forward, y left; the testbed's home `x_a = 254 mm, y_a = 568 mm` is `h = (0.568, -0.254)`).
//! The point's velocity is `R(theta) [v - omega l, omega f]`, invertible for `f != 0`, so the
//! feed-forward is exact: `omega = u_y / f`, `v = u_x + omega l` with `u = R(-theta) q'`. The
//! platform's heading then trails the formation like a trailer, and the compliant arm's three
//! degrees of freedom absorb the angle.
//!
//! **Look-ahead (PAPER.md eqs. 2-10), generalised.** The paper's Q is the arm's home point on the
//! platform and P the actual arm tip; the law `z' = -K (z - p)` moves Q toward P. We apply it to
//! the home point with its lateral offset: the commanded point velocity is the reference's plus
//! `K (P - Q)`, and `(P - Q)` in the body frame is the arm's displacement from home converted
//! with [`crate::pose::arm_to_body`]. With `l = 0` and `f = r` this is exactly eq. (10):
//! `v = K (y_a - r)`, `r omega = -K x_a` (see the test). We chose this generalisation over
//! re-measuring `x_a` from home because it keeps Q at the real workspace centre.
//!
//! **Omnidirectional.** The platform can follow its nominal pose exactly: body velocities are the
//! reference's plus a proportional correction of the pose error.

use crate::pose::{Pose2, arm_to_body, rotate, wrap_angle};
use serde::{Deserialize, Serialize};

/// Body-frame velocity command: `vx` forward, `vy` left (zero for a differential drive), `omega`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BodyTwist {
    /// Forward velocity, m/s.
    pub vx: f64,
    /// Leftward velocity, m/s.
    pub vy: f64,
    /// Angular velocity, rad/s.
    pub omega: f64,
}

impl BodyTwist {
    /// Scales all components by the largest factor <= 1 that respects the limits (keeps the
    /// direction of motion, so a saturated command still follows the path).
    pub fn saturate(self, v_max: f64, omega_max: f64) -> BodyTwist {
        let v = self.vx.hypot(self.vy);
        let mut k: f64 = 1.0;
        if v > v_max && v > 0.0 {
            k = k.min(v_max / v);
        }
        if self.omega.abs() > omega_max && self.omega != 0.0 {
            k = k.min(omega_max / self.omega.abs());
        }
        if !k.is_finite() {
            return BodyTwist::default();
        }
        BodyTwist {
            vx: self.vx * k,
            vy: self.vy * k,
            omega: self.omega * k,
        }
    }
}

/// The look-ahead controller's parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LookAhead {
    /// Gain `K` of eqs. (6)-(7), 1/s.
    pub gain: f64,
    /// Arm home (the workspace centre) in the arm frame of PAPER.md: `[x_a, y_a]`, m.
    pub home: [f64; 2],
    /// Off for the paper's contrast cases (feed-forward only).
    pub enabled: bool,
}

/// Differential-drive command that moves the body point `h` with world velocity `q_vel`, given
/// the platform heading `theta`. `None` if `h` lies on the wheel axis (`|f|` < 1 mm), where the
/// point cannot be steered.
pub fn diff_drive_point(q_vel: [f64; 2], theta: f64, h: [f64; 2]) -> Option<BodyTwist> {
    diff_drive_body(rotate(q_vel, -theta), h)
}

/// Differential-drive command that moves the body point `h` with velocity `u` expressed in the
/// body frame (the inverse of `u = [v - omega l, omega f]`). `None` if `|f|` < 1 mm.
pub fn diff_drive_body(u: [f64; 2], h: [f64; 2]) -> Option<BodyTwist> {
    let (f, l) = (h[0], h[1]);
    if f.abs() < 1e-3 {
        return None;
    }
    let omega = u[1] / f;
    Some(BodyTwist {
        vx: u[0] + omega * l,
        vy: 0.0,
        omega,
    })
}

/// The look-ahead correction of eqs. (6)-(10), generalised: the body-frame velocity to add to
/// the home point's so that it moves toward the measured arm tip, `K (P - Q)` in the body frame.
/// Zero when disabled.
pub fn look_ahead_body(arm_tip: [f64; 2], la: &LookAhead) -> [f64; 2] {
    if !la.enabled {
        return [0.0, 0.0];
    }
    let e = arm_to_body(arm_tip[0] - la.home[0], arm_tip[1] - la.home[1]);
    [la.gain * e[0], la.gain * e[1]]
}

/// Differential-drive follower command: feed-forward of the home point's reference velocity
/// plus, when enabled, the look-ahead correction from the measured arm tip `(x_a, y_a)`.
pub fn diff_drive_follow(
    q_ref_vel: [f64; 2],
    theta: f64,
    arm_tip: [f64; 2],
    la: &LookAhead,
) -> Option<BodyTwist> {
    let h = arm_to_body(la.home[0], la.home[1]);
    let u = rotate(q_ref_vel, -theta);
    let c = look_ahead_body(arm_tip, la);
    diff_drive_body([u[0] + c[0], u[1] + c[1]], h)
}

/// Omnidirectional command toward a reference pose with world velocity `vel` and angular rate
/// `omega`, correcting the pose error with gains `kp` (1/s) and `ktheta` (1/s).
pub fn omni_track(
    estimate: &Pose2,
    reference: &Pose2,
    vel: [f64; 2],
    omega: f64,
    kp: f64,
    ktheta: f64,
) -> BodyTwist {
    let w = [
        vel[0] + kp * (reference.x - estimate.x),
        vel[1] + kp * (reference.y - estimate.y),
    ];
    let b = rotate(w, -estimate.theta);
    BodyTwist {
        vx: b[0],
        vy: b[1],
        omega: omega + ktheta * wrap_angle(reference.theta - estimate.theta),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn reduces_to_the_papers_eq_10_for_a_point_on_the_heading_axis() {
        // Home on the heading axis at distance r: x_a measured from it, y_a along the heading.
        let (r, k) = (0.6, 2.0);
        let la = LookAhead {
            gain: k,
            home: [0.0, r],
            enabled: true,
        };
        for (xa, ya) in [(0.03, 0.62), (-0.02, 0.55), (0.0, 0.6)] {
            let c = diff_drive_follow([0.0, 0.0], 0.3, [xa, ya], &la).unwrap();
            assert!((c.vx - k * (ya - r)).abs() < 1e-12, "v");
            assert!((r * c.omega + k * xa).abs() < 1e-12, "r omega");
        }
    }

    proptest! {
        #[test]
        fn the_point_moves_as_commanded(vx in -1.0..1.0f64, vy in -1.0..1.0f64, th in -3.0..3.0f64,
                                        f in 0.2..1.0f64, l in -0.5..0.5f64) {
            let c = diff_drive_point([vx, vy], th, [f, l]).unwrap();
            // Forward kinematics of the body point.
            let body = [c.vx - c.omega * l, c.omega * f];
            let w = rotate(body, th);
            prop_assert!((w[0] - vx).abs() < 1e-9 && (w[1] - vy).abs() < 1e-9);
        }

        #[test]
        fn look_ahead_drives_the_tip_error_down(ex in -0.05..0.05f64, ey in -0.05..0.05f64) {
            // Hold the object still: the tip P is fixed in the world; the platform moves by the
            // command for a short time and the tip's displacement from home must shrink.
            let la = LookAhead { gain: 1.5, home: [0.254, 0.568], enabled: true };
            let tip = [0.254 + ex, 0.568 + ey];
            let c = diff_drive_follow([0.0, 0.0], 0.0, tip, &la).unwrap();
            let dt = 0.01;
            // Platform motion in its own frame; the tip's body coordinates move the other way.
            let p_world = rotate(arm_to_body(tip[0], tip[1]), 0.0);
            let (dx, dth) = ([c.vx * dt, 0.0], c.omega * dt);
            let rel = rotate([p_world[0] - dx[0], p_world[1] - dx[1]], -dth);
            let new_tip = [-rel[1], rel[0]];
            let e0 = ex.hypot(ey);
            let e1 = (new_tip[0] - 0.254).hypot(new_tip[1] - 0.568);
            prop_assert!(e1 <= e0 + 1e-12, "error grew: {e0} -> {e1}");
        }
    }

    #[test]
    fn saturation_keeps_direction() {
        let t = BodyTwist {
            vx: 2.0,
            vy: 0.0,
            omega: 1.0,
        }
        .saturate(1.0, 10.0);
        assert!((t.vx - 1.0).abs() < 1e-12 && (t.omega - 0.5).abs() < 1e-12);
    }

    #[test]
    fn omni_converges_on_its_reference() {
        let mut est = Pose2::new(0.1, -0.05, 0.1);
        let r = Pose2::new(0.0, 0.0, 0.0);
        for _ in 0..500 {
            let c = omni_track(&est, &r, [0.0, 0.0], 0.0, 2.0, 2.0);
            let w = rotate([c.vx, c.vy], est.theta);
            est = Pose2::new(
                est.x + w[0] * 0.01,
                est.y + w[1] * 0.01,
                est.theta + c.omega * 0.01,
            );
        }
        assert!(est.distance(&r) < 1e-3 && est.theta.abs() < 1e-3);
    }
}
