//! Kinematics of the 3-RPR arm: the Jacobian, its conditioning, and forward kinematics
//! (limb lengths to palm pose) by a guarded Newton iteration. Inverse kinematics is closed form
//! and lives in [`ArmGeometry::limb_lengths`].
//!
//! **Jacobian convention.** Row `i` of `J` holds `d l_i / d(x, y, theta)` at a palm pose:
//! `[u_ix, u_iy, (R(theta) c_i) x u_i]`, where `u_i` is the unit vector along limb `i` from its
//! base point to its palm point and `c_i` the palm point in the palm frame (`x` is the planar
//! cross product `a_x b_y - a_y b_x`). The same row is the wrench that a unit compressive limb
//! force exerts on the palm, so statics is `f = J^T tau` (see [`crate::statics`]).
//!
//! **Conditioning.** `J` mixes units (its last column is metres per radian). Before taking
//! singular values we divide that column by a length scale (default 0.12 m, the palm's lever
//! arm), which makes the condition number dimensionless and comparable to a fixed bound.

use crate::geometry::{ArmGeometry, LIMBS, Pose};
use crate::sym3::symmetric_eigenvalues;
use core::fmt;
use libm::{remainder, sqrt};
use nalgebra::{Matrix3, Vector3};

/// Wraps an angle to `(-pi, pi]`: the workspace's rule (`palanquin_formation::pose::wrap_angle`,
/// which a no_std firmware cannot depend on), the same bit for bit; plant's tests pin the two
/// together. In range the angle is returned unchanged; IEEE `remainder` is exact elsewhere.
pub fn wrap_angle(a: f64) -> f64 {
    use core::f64::consts::{PI, TAU};
    if a > -PI && a <= PI {
        return a;
    }
    // r = a - n 2 pi with n the nearest integer (ties to even): in [-pi, pi]; -pi is pi.
    let r = remainder(a, TAU);
    if r <= -PI { r + TAU } else { r }
}

/// The Jacobian `J` (rows: `d l_i / d(x, y, theta)`) at palm `pose`.
///
/// A limb of zero length has no direction; its row is zero, which the conditioning check then
/// reports as singular.
pub fn jacobian(geometry: &ArmGeometry, pose: &Pose) -> Matrix3<f64> {
    let (v, sc) = geometry.limb_vectors(pose);
    jacobian_from(geometry, &v, sc, &lengths_of(&v))
}

/// The limb lengths of limb vectors `v`.
fn lengths_of(v: &[[f64; 2]; LIMBS]) -> [f64; LIMBS] {
    v.map(|v| sqrt(v[0] * v[0] + v[1] * v[1]))
}

/// [`jacobian`] from the limb vectors `v`, their lengths `len` and `(sin, cos)` of the palm
/// angle, as [`ArmGeometry::limb_vectors`] gives them (no trig: forward kinematics shares one
/// sine and cosine per iterate between the residual and the Jacobian).
fn jacobian_from(
    geometry: &ArmGeometry,
    v: &[[f64; 2]; LIMBS],
    [s, c]: [f64; 2],
    len: &[f64; LIMBS],
) -> Matrix3<f64> {
    let mut j = Matrix3::zeros();
    for i in 0..LIMBS {
        let (v, len) = (v[i], len[i]);
        if len <= f64::MIN_POSITIVE {
            continue;
        }
        let u = [v[0] / len, v[1] / len];
        let b = geometry.palm[i];
        let rb = [c * b[0] - s * b[1], s * b[0] + c * b[1]];
        j[(i, 0)] = u[0];
        j[(i, 1)] = u[1];
        j[(i, 2)] = rb[0] * u[1] - rb[1] * u[0];
    }
    j
}

/// The 2-norm condition number `sigma_max / sigma_min` of `J` with its rotation column divided
/// by `length_scale` (m). Returns `f64::INFINITY` for a singular or non-finite `J`.
pub fn condition_number(j: &Matrix3<f64>, length_scale: f64) -> f64 {
    let mut js = *j;
    for r in 0..3 {
        js[(r, 2)] /= length_scale;
    }
    if js.iter().any(|v| !v.is_finite()) {
        return f64::INFINITY;
    }
    // Singular values are the square roots of the eigenvalues of J^T J (closed form, bounded
    // time). Rounding may make the smallest eigenvalue slightly negative: that is singular.
    let e = symmetric_eigenvalues(&(js.transpose() * js));
    if e[0] <= 0.0 || !e[2].is_finite() {
        return f64::INFINITY;
    }
    sqrt(e[2] / e[0])
}

/// Is `J` (rotation column divided by `length_scale`) better conditioned than `max`? `j_inv`
/// is `J^-1` if it exists. Same answer as `condition_number(j, length_scale) <= max`, but
/// cheap in the common case: the Frobenius condition number `|J_s|_F |J_s^-1|_F` bounds the
/// 2-norm one from above, so a bound within `max` settles it without the eigenvalues; only
/// otherwise (near a singularity) is the exact value computed. Returns the exact condition
/// number when it exceeds `max`.
pub(crate) fn conditioning_exceeds(
    j: &Matrix3<f64>,
    j_inv: Option<&Matrix3<f64>>,
    length_scale: f64,
    max: f64,
) -> Option<f64> {
    if let Some(inv) = j_inv {
        let mut nj = 0.0;
        let mut ni = 0.0;
        for r in 0..3 {
            for c in 0..3 {
                // J_s = J D, J_s^-1 = D^-1 J^-1 with D = diag(1, 1, 1 / length_scale).
                let a = if c == 2 {
                    j[(r, c)] / length_scale
                } else {
                    j[(r, c)]
                };
                let b = if r == 2 {
                    inv[(r, c)] * length_scale
                } else {
                    inv[(r, c)]
                };
                nj += a * a;
                ni += b * b;
            }
        }
        let bound = sqrt(nj * ni);
        if bound.is_finite() && bound <= max {
            return None;
        }
    }
    let k = condition_number(j, length_scale);
    (k > max).then_some(k)
}

/// Tuning of the forward-kinematics Newton iteration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FkConfig {
    /// Converged when every limb-length residual is below this (m). Default 1e-10 m.
    pub tolerance: f64,
    /// Give up after this many Newton steps. Default 25 (from a nearby seed it takes 2-4).
    pub max_iterations: u32,
    /// Length scale (m) that makes the Jacobian's rotation column dimensionless for the
    /// conditioning check. Default 0.12 m (half the palm's span between limbs 1 and 2).
    pub length_scale: f64,
    /// A Jacobian with a scaled condition number above this counts as singular. Default 1e3
    /// (the testbed arm has about 1.4 at home).
    pub max_condition: f64,
    /// Largest translation (m) of one Newton step; longer steps are scaled down so that an
    /// iterate cannot jump to another assembly mode. Default 0.05 m.
    pub max_step_translation: f64,
    /// Largest rotation (rad) of one Newton step. Default 0.3 rad.
    pub max_step_rotation: f64,
    /// The workspace the iteration may visit: distance (m) of the palm point from home.
    /// Default 0.2 m (beyond the reach allowed by the actuators' stroke).
    pub max_offset: f64,
    /// The workspace the iteration may visit: |theta - theta_home| (rad). Default 0.8 rad.
    pub max_angle: f64,
    /// Declared diverged when the residual grew this many Newton steps in a row. Default 4.
    pub max_growth_steps: u32,
}

impl Default for FkConfig {
    fn default() -> Self {
        FkConfig {
            tolerance: 1e-10,
            max_iterations: 25,
            length_scale: 0.12,
            max_condition: 1e3,
            max_step_translation: 0.05,
            max_step_rotation: 0.3,
            max_offset: 0.2,
            max_angle: 0.8,
            max_growth_steps: 4,
        }
    }
}

/// A converged forward-kinematics solution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FkSolution {
    /// Palm pose `(x_a, y_a, theta_a)` in the arm frame.
    pub pose: Pose,
    /// Newton steps taken.
    pub iterations: u32,
    /// Largest limb-length residual at `pose` (m).
    pub residual: f64,
}

/// Why forward kinematics gave no pose. FK never returns a NaN pose: it returns one of these.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FkError {
    /// A measured limb length (or the seed) is NaN or infinite.
    NotFinite {
        /// Limb index, or 3 when the seed pose is not finite.
        limb: usize,
    },
    /// The Jacobian at an iterate is (near) singular.
    Singular {
        /// Newton step at which it happened (0 = at the seed).
        iteration: u32,
        /// Scaled condition number found there.
        condition: f64,
    },
    /// The residual kept growing.
    Diverged {
        /// Newton step at which divergence was declared.
        iteration: u32,
        /// Largest limb-length residual then (m).
        residual: f64,
    },
    /// An iterate left the plausible workspace: the limb lengths match no pose near home.
    OutOfWorkspace {
        /// The offending iterate.
        pose: Pose,
    },
    /// No convergence within the iteration budget.
    NoConvergence {
        /// Steps taken.
        iterations: u32,
        /// Largest limb-length residual at the last iterate (m).
        residual: f64,
    },
}

impl fmt::Display for FkError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FkError::NotFinite { limb } if *limb < LIMBS => {
                write!(f, "forward kinematics: limb {limb} length is not finite")
            }
            FkError::NotFinite { .. } => write!(f, "forward kinematics: seed pose is not finite"),
            FkError::Singular {
                iteration,
                condition,
            } => write!(
                f,
                "forward kinematics: Jacobian singular at step {iteration} (condition {condition:.3e})"
            ),
            FkError::Diverged {
                iteration,
                residual,
            } => write!(
                f,
                "forward kinematics: diverged at step {iteration} (residual {residual:.3e} m)"
            ),
            FkError::OutOfWorkspace { pose } => write!(
                f,
                "forward kinematics: limb lengths match no pose in the workspace (iterate x={:.4} m, y={:.4} m, theta={:.4} rad)",
                pose[0], pose[1], pose[2]
            ),
            FkError::NoConvergence {
                iterations,
                residual,
            } => write!(
                f,
                "forward kinematics: no convergence in {iterations} steps (residual {residual:.3e} m)"
            ),
        }
    }
}

impl core::error::Error for FkError {}

fn max_abs(v: &[f64; LIMBS]) -> f64 {
    v.iter().fold(0.0_f64, |m, x| m.max(x.abs()))
}

fn in_workspace(geometry: &ArmGeometry, config: &FkConfig, pose: &Pose) -> bool {
    let dx = pose[0] - geometry.home[0];
    let dy = pose[1] - geometry.home[1];
    sqrt(dx * dx + dy * dy) <= config.max_offset
        && wrap_angle(pose[2] - geometry.home[2]).abs() <= config.max_angle
}

/// Forward kinematics: the palm pose whose limb lengths equal `lengths` (m), found by Newton's
/// method from `seed` (the previous pose, or the geometry's home).
///
/// A 3-RPR arm has up to six poses for one set of limb lengths; seeding from the previous pose
/// and bounding each step keeps the iteration on the branch the arm is physically in.
/// Every failure is an [`FkError`]; the returned pose is always finite.
pub fn forward_kinematics(
    geometry: &ArmGeometry,
    lengths: &[f64; LIMBS],
    seed: &Pose,
    config: &FkConfig,
) -> Result<FkSolution, FkError> {
    forward_kinematics_with_jacobian(geometry, lengths, seed, config).map(|(sol, _)| sol)
}

/// [`forward_kinematics`], also returning the Jacobian at the solution (bit for bit
/// [`jacobian`] there), which the iteration has at hand: the controller needs both.
pub fn forward_kinematics_with_jacobian(
    geometry: &ArmGeometry,
    lengths: &[f64; LIMBS],
    seed: &Pose,
    config: &FkConfig,
) -> Result<(FkSolution, Matrix3<f64>), FkError> {
    if let Some(limb) = lengths.iter().position(|l| !l.is_finite()) {
        return Err(FkError::NotFinite { limb });
    }
    if seed.iter().any(|v| !v.is_finite()) {
        return Err(FkError::NotFinite { limb: LIMBS });
    }
    // Limb vectors, their lengths, the trig of the angle and the residual at one iterate:
    // one sine and cosine serve both the residual and the Jacobian.
    let eval = |pose: &Pose| {
        let (v, sc) = geometry.limb_vectors(pose);
        let l = lengths_of(&v);
        let r: [f64; LIMBS] = core::array::from_fn(|i| l[i] - lengths[i]);
        (v, sc, l, r)
    };
    let mut pose = *seed;
    let (mut v, mut sc, mut l, mut r) = eval(&pose);
    let mut res = max_abs(&r);
    let mut growth = 0;
    for iteration in 0..config.max_iterations {
        let j = jacobian_from(geometry, &v, sc, &l);
        if res <= config.tolerance {
            let sol = FkSolution {
                pose,
                iterations: iteration,
                residual: res,
            };
            return Ok((sol, j));
        }
        let j_inv = j.try_inverse();
        if let Some(condition) = conditioning_exceeds(
            &j,
            j_inv.as_ref(),
            config.length_scale,
            config.max_condition,
        ) {
            return Err(FkError::Singular {
                iteration,
                condition,
            });
        }
        let Some(j_inv) = j_inv else {
            return Err(FkError::Singular {
                iteration,
                condition: f64::INFINITY,
            });
        };
        let mut dx = -(j_inv * Vector3::from(r));
        // Bound the step (keeps the iterate on its assembly branch and away from wild jumps).
        let trans = sqrt(dx[0] * dx[0] + dx[1] * dx[1]);
        let scale = (config.max_step_translation / trans)
            .min(config.max_step_rotation / dx[2].abs())
            .min(1.0);
        dx *= scale;
        pose = [pose[0] + dx[0], pose[1] + dx[1], pose[2] + dx[2]];
        if !in_workspace(geometry, config, &pose) {
            return Err(FkError::OutOfWorkspace { pose });
        }
        (v, sc, l, r) = eval(&pose);
        let new_res = max_abs(&r);
        growth = if new_res > res { growth + 1 } else { 0 };
        res = new_res;
        if growth >= config.max_growth_steps {
            return Err(FkError::Diverged {
                iteration: iteration + 1,
                residual: res,
            });
        }
    }
    if res <= config.tolerance {
        let sol = FkSolution {
            pose,
            iterations: config.max_iterations,
            residual: res,
        };
        return Ok((sol, jacobian_from(geometry, &v, sc, &l)));
    }
    Err(FkError::NoConvergence {
        iterations: config.max_iterations,
        residual: res,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use proptest::test_runner::{Config, RngSeed};

    fn cfg() -> Config {
        Config {
            cases: 512,
            rng_seed: RngSeed::Fixed(0x5eed_a4f1),
            failure_persistence: None,
            ..Config::default()
        }
    }

    /// Poses the arm reaches with its actuators inside their stroke (checked per case).
    fn workspace_pose() -> impl Strategy<Value = Pose> {
        let h = ArmGeometry::testbed().home;
        (-0.06..0.06f64, -0.06..0.06f64, -0.35..0.35f64)
            .prop_map(move |(dx, dy, dt)| [h[0] + dx, h[1] + dy, h[2] + dt])
    }

    fn reachable(g: &ArmGeometry, pose: &Pose) -> bool {
        g.limb_lengths(pose).iter().all(|l| {
            let a = l - g.spring_free_length;
            a >= g.stroke[0] && a <= g.stroke[1]
        })
    }

    proptest! {
        #![proptest_config(cfg())]

        #[test]
        fn the_shared_trig_paths_give_the_same_bits(pose in workspace_pose(), seed_off in -0.02..0.02f64) {
            let g = ArmGeometry::testbed();
            let (v, sc) = g.limb_vectors(&pose);
            prop_assert_eq!(sc.map(f64::to_bits), [libm::sin(pose[2]).to_bits(), libm::cos(pose[2]).to_bits()]);
            for (i, vi) in v.iter().enumerate() {
                prop_assert_eq!(vi.map(f64::to_bits), g.limb_vector(&pose, i).map(f64::to_bits));
            }
            prop_assume!(reachable(&g, &pose));
            let seed = [pose[0] + seed_off, pose[1] - seed_off, pose[2] + seed_off];
            let l = g.limb_lengths(&pose);
            let (sol, j) = forward_kinematics_with_jacobian(&g, &l, &seed, &FkConfig::default()).unwrap();
            prop_assert_eq!(sol, forward_kinematics(&g, &l, &seed, &FkConfig::default()).unwrap());
            let want = jacobian(&g, &sol.pose);
            for (a, b) in j.iter().zip(want.iter()) {
                prop_assert_eq!(a.to_bits(), b.to_bits());
            }
        }

        #[test]
        fn fk_inverts_ik_over_the_workspace(pose in workspace_pose()) {
            let g = ArmGeometry::testbed();
            prop_assume!(reachable(&g, &pose));
            let l = g.limb_lengths(&pose);
            let sol = forward_kinematics(&g, &l, &g.home, &FkConfig::default()).unwrap();
            for k in 0..3 {
                prop_assert!((sol.pose[k] - pose[k]).abs() < 1e-8, "{:?} vs {:?}", sol.pose, pose);
            }
            prop_assert!(sol.residual <= 1e-10);
            prop_assert!(sol.iterations <= 10, "took {} steps", sol.iterations);
        }

        #[test]
        fn fk_from_a_nearby_seed_takes_few_steps(pose in workspace_pose(),
                                                  d in (-2e-3..2e-3f64, -2e-3..2e-3f64, -1e-2..1e-2f64)) {
            let g = ArmGeometry::testbed();
            prop_assume!(reachable(&g, &pose));
            let seed = [pose[0] + d.0, pose[1] + d.1, pose[2] + d.2];
            let sol = forward_kinematics(&g, &g.limb_lengths(&pose), &seed, &FkConfig::default())
                .unwrap();
            prop_assert!(sol.iterations <= 5, "took {} steps", sol.iterations);
        }

        #[test]
        fn the_cheap_conditioning_check_decides_as_the_exact_one(pose in workspace_pose(),
                                                                 max in 1.0..4.0f64,
                                                                 squash in 0.0..1.0f64) {
            // Squashing the palm points towards its origin drives J towards singularity.
            let mut g = ArmGeometry::testbed();
            for p in &mut g.palm {
                p[0] *= squash;
                p[1] *= squash;
            }
            let j = jacobian(&g, &pose);
            let exact = condition_number(&j, 0.12);
            let got = conditioning_exceeds(&j, j.try_inverse().as_ref(), 0.12, max);
            prop_assert_eq!(got.is_some(), exact > max, "exact {} max {}", exact, max);
            if let Some(k) = got {
                prop_assert_eq!(k.to_bits(), exact.to_bits());
            }
        }

        #[test]
        fn jacobian_matches_central_differences(pose in workspace_pose()) {
            let g = ArmGeometry::testbed();
            let j = jacobian(&g, &pose);
            let h = 1e-6;
            for k in 0..3 {
                let mut p = pose;
                let mut m = pose;
                p[k] += h;
                m[k] -= h;
                let (lp, lm) = (g.limb_lengths(&p), g.limb_lengths(&m));
                for i in 0..3 {
                    let fd = (lp[i] - lm[i]) / (2.0 * h);
                    prop_assert!((j[(i, k)] - fd).abs() < 1e-7,
                        "J[{i},{k}] = {} vs finite difference {fd}", j[(i, k)]);
                }
            }
        }

        #[test]
        fn fk_never_panics_and_never_returns_non_finite(
            l in prop::array::uniform3(prop_oneof![
                4 => 0.0..0.6f64,
                1 => Just(f64::NAN),
                1 => Just(f64::INFINITY),
                1 => -1.0..0.0f64,
            ]),
            seed in workspace_pose(),
        ) {
            let g = ArmGeometry::testbed();
            let c = FkConfig::default();
            if let Ok(sol) = forward_kinematics(&g, &l, &seed, &c) {
                prop_assert!(sol.pose.iter().all(|v| v.is_finite()));
                // A returned pose really reproduces the lengths.
                let back = g.limb_lengths(&sol.pose);
                for i in 0..3 {
                    prop_assert!((back[i] - l[i]).abs() <= c.tolerance);
                }
            }
        }
    }

    #[test]
    fn home_is_well_conditioned() {
        let g = ArmGeometry::testbed();
        let k = condition_number(&jacobian(&g, &g.home), 0.12);
        assert!(k > 1.0 && k < 10.0, "condition {k}");
    }

    #[test]
    fn concurrent_limbs_are_reported_singular() {
        // All three palm points at the palm origin: every limb line passes through it, so a
        // rotation about it leaves every length unchanged (a zero Jacobian column).
        let mut g = ArmGeometry::testbed();
        g.palm = [[0.0, 0.0]; 3];
        let l = g.limb_lengths(&g.home);
        let seed = [g.home[0] + 0.01, g.home[1], 0.05];
        match forward_kinematics(&g, &l, &seed, &FkConfig::default()) {
            Err(FkError::Singular { condition, .. }) => assert!(condition > 1e3),
            other => panic!("expected Singular, got {other:?}"),
        }
    }

    #[test]
    fn inconsistent_lengths_fail_without_nan() {
        let g = ArmGeometry::testbed();
        // Limbs 1 and 2 far too short to meet a palm that limb 3 holds out at 0.6 m.
        let l = [0.05, 0.05, 0.6];
        let e = forward_kinematics(&g, &l, &g.home, &FkConfig::default()).unwrap_err();
        assert!(
            matches!(
                e,
                FkError::OutOfWorkspace { .. }
                    | FkError::Diverged { .. }
                    | FkError::NoConvergence { .. }
                    | FkError::Singular { .. }
            ),
            "{e:?}"
        );
        if let FkError::OutOfWorkspace { pose } = e {
            assert!(pose.iter().all(|v| v.is_finite()));
        }
    }

    #[test]
    fn nan_length_names_the_limb() {
        let g = ArmGeometry::testbed();
        let mut l = g.limb_lengths(&g.home);
        l[1] = f64::NAN;
        let e = forward_kinematics(&g, &l, &g.home, &FkConfig::default()).unwrap_err();
        assert_eq!(e, FkError::NotFinite { limb: 1 });
        assert!(alloc_free_contains(&e, "limb 1"));
    }

    #[test]
    fn iteration_budget_is_respected() {
        let g = ArmGeometry::testbed();
        let target = [g.home[0] + 0.04, g.home[1] - 0.03, 0.2];
        let l = g.limb_lengths(&target);
        let c = FkConfig {
            max_iterations: 1,
            ..FkConfig::default()
        };
        let e = forward_kinematics(&g, &l, &g.home, &c).unwrap_err();
        assert!(
            matches!(e, FkError::NoConvergence { iterations: 1, .. }),
            "{e:?}"
        );
    }

    #[test]
    fn wrap_angle_stays_in_range() {
        let pi = core::f64::consts::PI;
        assert!((wrap_angle(3.0 * pi / 2.0) + pi / 2.0).abs() < 1e-12);
        assert!((wrap_angle(-0.25) + 0.25).abs() < 1e-15);
        // The open end: -pi is pi.
        assert_eq!(wrap_angle(-pi), pi);
        assert_eq!(wrap_angle(-3.0 * pi), pi);
        // The in-range fast path is bit for bit what remainder gives.
        for a in [
            pi,
            0.0,
            -0.0,
            1e-300,
            3.0,
            -3.0,
            pi.next_down(),
            (-pi).next_up(),
        ] {
            assert_eq!(
                wrap_angle(a).to_bits(),
                remainder(a, 2.0 * pi).to_bits(),
                "{a}"
            );
        }
    }

    /// `format!` needs alloc; the test harness has std, so use it through a tiny writer.
    fn alloc_free_contains(e: &dyn fmt::Display, needle: &str) -> bool {
        extern crate std;
        use std::string::ToString;
        e.to_string().contains(needle)
    }
}
