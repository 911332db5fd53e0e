//! Statics of the in-parallel arm: limb forces to palm wrench and back.
//!
//! **Conventions.** A limb force `tau_i` is positive in compression: the limb pushes the palm
//! out along `u_i` (from base point to palm point). The wrench `f = (Fx, Fy, Mz)` is the one the
//! limbs exert on the palm, in the arm frame, with the moment about the palm origin. The palm is
//! light, so in quasi-static equilibrium this is also the wrench the palm applies to the object.
//! By virtual work `f = J^T tau`, with `J` from [`crate::kinematics::jacobian`].

use crate::geometry::LIMBS;
use crate::kinematics::conditioning_exceeds;
use core::fmt;
use nalgebra::{Matrix3, Vector3};

/// The wrench `(Fx, Fy, Mz)` (N, N, N m) on the palm produced by limb forces `tau` (N,
/// compression positive): `f = J^T tau`.
pub fn wrench_from_limb_forces(j: &Matrix3<f64>, tau: &[f64; LIMBS]) -> [f64; 3] {
    (j.transpose() * Vector3::from(*tau)).into()
}

/// Why limb forces could not be computed from a wrench.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StaticsError {
    /// Component `index` (0 = Fx, 1 = Fy, 2 = Mz) of the wrench is NaN or infinite.
    NotFinite {
        /// Offending component.
        index: usize,
    },
    /// The Jacobian is too badly conditioned for a trustworthy inverse.
    IllConditioned {
        /// Its scaled condition number.
        condition: f64,
        /// The bound it exceeded.
        max: f64,
    },
}

impl fmt::Display for StaticsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StaticsError::NotFinite { index } => {
                let name = ["Fx", "Fy", "Mz"].get(*index).copied().unwrap_or("?");
                write!(f, "statics: wrench component {name} is not finite")
            }
            StaticsError::IllConditioned { condition, max } => write!(
                f,
                "statics: Jacobian condition number {condition:.3e} exceeds {max:.3e}; limb forces are not determined"
            ),
        }
    }
}

impl core::error::Error for StaticsError {}

/// The limb forces `tau = J^-T f` (N, compression positive) that produce wrench `f` on the
/// palm. Refuses when the Jacobian's condition number (rotation column scaled by
/// `length_scale`, m) exceeds `max_condition`: near a singularity a small wrench needs huge
/// limb forces and the answer is dominated by rounding and model error.
pub fn limb_forces_from_wrench(
    j: &Matrix3<f64>,
    f: &[f64; 3],
    length_scale: f64,
    max_condition: f64,
) -> Result<[f64; LIMBS], StaticsError> {
    if let Some(index) = f.iter().position(|v| !v.is_finite()) {
        return Err(StaticsError::NotFinite { index });
    }
    let jt_inv = j.transpose().try_inverse();
    let j_inv = jt_inv.map(|m| m.transpose());
    if let Some(condition) = conditioning_exceeds(j, j_inv.as_ref(), length_scale, max_condition) {
        return Err(StaticsError::IllConditioned {
            condition,
            max: max_condition,
        });
    }
    let jt_inv = jt_inv.ok_or(StaticsError::IllConditioned {
        condition: f64::INFINITY,
        max: max_condition,
    })?;
    Ok((jt_inv * Vector3::from(*f)).into())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{ArmGeometry, Pose};
    use crate::kinematics::jacobian;
    use proptest::prelude::*;
    use proptest::test_runner::{Config, RngSeed};

    fn cfg() -> Config {
        Config {
            cases: 512,
            rng_seed: RngSeed::Fixed(0x057a_71c5),
            failure_persistence: None,
            ..Config::default()
        }
    }

    fn workspace_pose() -> impl Strategy<Value = Pose> {
        let h = ArmGeometry::testbed().home;
        (-0.06..0.06f64, -0.06..0.06f64, -0.35..0.35f64)
            .prop_map(move |(dx, dy, dt)| [h[0] + dx, h[1] + dy, h[2] + dt])
    }

    /// Independent statics: sum the limb forces and their moments about the palm origin.
    fn wrench_by_summation(g: &ArmGeometry, pose: &Pose, tau: &[f64; 3]) -> [f64; 3] {
        let mut w = [0.0; 3];
        for (i, t) in tau.iter().enumerate() {
            let q = g.palm_point(pose, i);
            let b = g.base[i];
            let (vx, vy) = (q[0] - b[0], q[1] - b[1]);
            let n = libm::sqrt(vx * vx + vy * vy);
            let (fx, fy) = (t * vx / n, t * vy / n);
            let (rx, ry) = (q[0] - pose[0], q[1] - pose[1]);
            w[0] += fx;
            w[1] += fy;
            w[2] += rx * fy - ry * fx;
        }
        w
    }

    proptest! {
        #![proptest_config(cfg())]

        #[test]
        fn jt_tau_equals_summed_limb_forces(pose in workspace_pose(),
                                             tau in prop::array::uniform3(-200.0..200.0f64)) {
            let g = ArmGeometry::testbed();
            let f = wrench_from_limb_forces(&jacobian(&g, &pose), &tau);
            let w = wrench_by_summation(&g, &pose, &tau);
            for k in 0..3 {
                prop_assert!((f[k] - w[k]).abs() < 1e-9, "{f:?} vs {w:?}");
            }
        }

        #[test]
        fn limb_forces_round_trip(pose in workspace_pose(),
                                  f in (-100.0..100.0f64, -100.0..100.0f64, -20.0..20.0f64)) {
            let g = ArmGeometry::testbed();
            let j = jacobian(&g, &pose);
            let f = [f.0, f.1, f.2];
            let tau = limb_forces_from_wrench(&j, &f, 0.12, 1e3).unwrap();
            let back = wrench_from_limb_forces(&j, &tau);
            for k in 0..3 {
                prop_assert!((back[k] - f[k]).abs() < 1e-9, "{back:?} vs {f:?}");
            }
        }
    }

    #[test]
    fn compression_in_limbs_1_and_2_pushes_the_palm_forward() {
        let g = ArmGeometry::testbed();
        let f = wrench_from_limb_forces(&jacobian(&g, &g.home), &[10.0, 10.0, 0.0]);
        assert!(f[1] > 18.0, "Fy = {}", f[1]);
        assert!(f[0].abs() < 1e-12 && f[2].abs() < 1e-12, "{f:?}");
    }

    #[test]
    fn singular_jacobian_is_refused() {
        let mut g = ArmGeometry::testbed();
        g.palm = [[0.0, 0.0]; 3];
        let j = jacobian(&g, &g.home);
        let e = limb_forces_from_wrench(&j, &[0.0, 10.0, 1.0], 0.12, 1e3).unwrap_err();
        assert!(matches!(e, StaticsError::IllConditioned { .. }), "{e:?}");
    }

    #[test]
    fn non_finite_wrench_names_the_component() {
        let g = ArmGeometry::testbed();
        let j = jacobian(&g, &g.home);
        let e = limb_forces_from_wrench(&j, &[0.0, 1.0, f64::NAN], 0.12, 1e3).unwrap_err();
        assert_eq!(e, StaticsError::NotFinite { index: 2 });
    }
}
