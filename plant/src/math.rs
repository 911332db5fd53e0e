//! Small planar (SE(2)) helpers on plain arrays, so the hot physics loop stays allocation free
//! and independent of a linear-algebra crate.
//!
//! Conventions: world frame x, y in metres, heading theta in radians measured from world x
//! counter-clockwise. A body twist is `(vx, vy, omega)` in the body frame with x forward, y left.

/// A 2-D vector in metres (or newtons, metres per second, ...).
pub type V2 = [f64; 2];

#[inline]
pub(crate) fn add(a: V2, b: V2) -> V2 {
    [a[0] + b[0], a[1] + b[1]]
}

#[inline]
pub(crate) fn sub(a: V2, b: V2) -> V2 {
    [a[0] - b[0], a[1] - b[1]]
}

#[inline]
pub(crate) fn scale(a: V2, s: f64) -> V2 {
    [a[0] * s, a[1] * s]
}

#[inline]
pub(crate) fn dot(a: V2, b: V2) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// z component of the cross product `a x b`.
#[inline]
pub(crate) fn cross(a: V2, b: V2) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

#[inline]
pub(crate) fn norm(a: V2) -> f64 {
    // Plain sqrt: libm's hypot guards against overflow we cannot have here and is slow.
    (a[0] * a[0] + a[1] * a[1]).sqrt()
}

/// Rotate `v` by the angle whose sine and cosine are `(s, c)`.
#[inline]
pub(crate) fn rot_sc(s: f64, c: f64, v: V2) -> V2 {
    [c * v[0] - s * v[1], s * v[0] + c * v[1]]
}

/// Rotate `v` by `theta`.
#[inline]
pub(crate) fn rot(theta: f64, v: V2) -> V2 {
    let (s, c) = theta.sin_cos();
    rot_sc(s, c, v)
}

/// Velocity of the material point at offset `r` (world) of a body spinning at `omega`.
#[inline]
pub(crate) fn omega_cross(omega: f64, r: V2) -> V2 {
    [-omega * r[1], omega * r[0]]
}

/// Exact re-evaluation period of [`advance_sc`]: it bounds the rounding the incremental
/// rotations accumulate to a few hundred ulps (below 1e-13).
const SC_RESYNC: u32 = 256;

/// Keep `sc = (sin, cos)` of an angle current after the angle changed by `delta` to `angle`
/// (any 2 pi wrap in between does not matter). Small increments rotate the cached pair by
/// the series of `sin delta`, `cos delta` (to `delta^5` / `delta^6`: exact to double precision
/// below |delta| = 1e-2, next terms `delta^7 / 5040 < 2e-18`), about a tenth of the cost of
/// `sin_cos`; a larger increment, or every `SC_RESYNC`-th update (`age` counts them),
/// evaluates `angle.sin_cos()` exactly. A zero increment leaves `sc` untouched.
#[inline]
pub(crate) fn advance_sc(sc: &mut [f64; 2], age: &mut u32, delta: f64, angle: f64) {
    if delta == 0.0 {
        return;
    }
    *age += 1;
    if delta.abs() < 1e-2 && *age < SC_RESYNC {
        let d2 = delta * delta;
        let sd = delta * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0));
        let cd = 1.0 - d2 * 0.5 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0));
        let [s, c] = *sc;
        *sc = [s * cd + c * sd, c * cd - s * sd];
    } else {
        let (s, c) = angle.sin_cos();
        *sc = [s, c];
        *age = 0;
    }
}

/// Angles wrap to `(-pi, pi]` by the workspace's one rule (the shared geometry crate's).
pub use palanquin_formation::pose::wrap_angle;

/// Exact integration of a constant body twist `(vx, vy, omega)` over `dt` (the SE(2)
/// exponential), applied to `pose`. Both the platforms' ground truth and the odometry use it,
/// so that error-free odometry reproduces the truth to rounding.
pub fn integrate_twist(pose: [f64; 3], twist: [f64; 3], dt: f64) -> [f64; 3] {
    let (s, c) = pose[2].sin_cos();
    integrate_twist_sc(pose, s, c, twist, dt)
}

/// [`integrate_twist`] with the sine and cosine of `pose[2]` already known.
pub(crate) fn integrate_twist_sc(
    pose: [f64; 3],
    s: f64,
    c: f64,
    twist: [f64; 3],
    dt: f64,
) -> [f64; 3] {
    let [vx, vy, w] = twist;
    let x = w * dt;
    // Body-frame displacement of the exponential map: sin(x)/x and (1 - cos x)/x. Below
    // |x| = 1e-2 their series to x^4 / x^5 are exact to double precision (next terms
    // x^6/5040 < 2e-16) and avoid both trig calls and 0/0.
    let (a, b) = if x.abs() < 1e-2 {
        let x2 = x * x;
        (
            1.0 - x2 / 6.0 + x2 * x2 / 120.0,
            x * (0.5 - x2 / 24.0 + x2 * x2 / 720.0),
        )
    } else {
        (x.sin() / x, (1.0 - x.cos()) / x)
    };
    let dx = (a * vx - b * vy) * dt;
    let dy = (b * vx + a * vy) * dt;
    let d = rot_sc(s, c, [dx, dy]);
    [pose[0] + d[0], pose[1] + d[1], wrap_angle(pose[2] + x)]
}

/// The arm-frame point `(xa, ya)` (x to the platform's right, y along its heading) of a platform
/// at world `pose`, in world coordinates: `p + R(theta) (ya, -xa)` (PAPER.md eqs. 4-5).
#[inline]
pub fn arm_to_world(pose: [f64; 3], arm: V2) -> V2 {
    add([pose[0], pose[1]], rot(pose[2], [arm[1], -arm[0]]))
}

/// World direction angle of an arm-frame angle `theta_a` on a platform with heading `theta`
/// when the palm pushes along its own +y: the palm normal points along `theta + theta_a`.
#[inline]
pub fn arm_angle_to_world(theta: f64, theta_a: f64) -> f64 {
    theta + theta_a
}

/// Inverse of [`arm_to_world`]: world point to the platform's arm frame.
#[inline]
pub fn world_to_arm(pose: [f64; 3], p: V2) -> V2 {
    let d = rot(-pose[2], sub(p, [pose[0], pose[1]]));
    [-d[1], d[0]]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn incremental_sin_cos_tracks_the_angle() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut a = 0.3f64;
        let mut sc = [a.sin(), a.cos()];
        let mut age = 0;
        let mut worst = 0.0f64;
        for k in 0..100_000 {
            // Mostly small increments (every path: series, resync, large steps, wraps).
            let d = if k % 997 == 0 {
                rng.random_range(-1.0..1.0)
            } else {
                rng.random_range(-9e-3..9e-3)
            };
            a = wrap_angle(a + d);
            advance_sc(&mut sc, &mut age, d, a);
            let (s, c) = a.sin_cos();
            worst = worst.max((sc[0] - s).abs()).max((sc[1] - c).abs());
        }
        assert!(worst < 1e-13, "worst deviation {worst:e}");
        // A zero increment keeps the bits.
        let before = sc;
        advance_sc(&mut sc, &mut age, 0.0, a);
        assert_eq!(before.map(f64::to_bits), sc.map(f64::to_bits));
    }

    #[test]
    fn twist_integration_matches_a_circle() {
        // Quarter circle of radius 2 m at v = 1 m/s.
        let w = 0.5;
        let t = core::f64::consts::FRAC_PI_2 / w;
        let mut p = [0.0, 0.0, 0.0];
        let n = 1000;
        for _ in 0..n {
            p = integrate_twist(p, [1.0, 0.0, w], t / n as f64);
        }
        assert!(
            (p[0] - 2.0).abs() < 1e-9 && (p[1] - 2.0).abs() < 1e-9,
            "{p:?}"
        );
        assert!((p[2] - core::f64::consts::FRAC_PI_2).abs() < 1e-9);
    }

    #[test]
    fn arm_frame_round_trips_and_matches_the_paper() {
        let pose = [1.0, 2.0, 0.3];
        let (xa, ya) = (0.254, 0.568);
        let w = arm_to_world(pose, [xa, ya]);
        // PAPER.md eqs. (4)-(5).
        let p1 = pose[0] + xa * pose[2].sin() + ya * pose[2].cos();
        let p2 = pose[1] - xa * pose[2].cos() + ya * pose[2].sin();
        assert!((w[0] - p1).abs() < 1e-12 && (w[1] - p2).abs() < 1e-12);
        let back = world_to_arm(pose, w);
        assert!((back[0] - xa).abs() < 1e-12 && (back[1] - ya).abs() < 1e-12);
    }

    #[test]
    fn the_firmware_wraps_angles_exactly_as_the_rest_of_the_workspace() {
        // arm-fw is no_std and keeps its own copy of the rule: the same bits everywhere.
        let pi = core::f64::consts::PI;
        let mut cases = vec![pi, -pi, 3.0 * pi, -3.0 * pi, 0.0, -0.0, f64::NAN, 1e9, -1e9];
        cases.extend((-4000..4000).map(|k| k as f64 * 0.00731 * pi));
        for a in cases {
            let (w, fw) = (wrap_angle(a), palanquin_arm_fw::kinematics::wrap_angle(a));
            assert!(
                w.to_bits() == fw.to_bits() || (w.is_nan() && fw.is_nan()),
                "{a}: {w} {fw}"
            );
        }
    }

    #[test]
    fn wrap_angle_stays_in_range() {
        // Many turns out, where the plant's integrators can drift over a long run.
        for k in -200..200 {
            let a = wrap_angle(0.1 + k as f64 * 1.7);
            assert!(
                a > -core::f64::consts::PI && a <= core::f64::consts::PI,
                "{k}: {a}"
            );
        }
    }
}
