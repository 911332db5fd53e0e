//! Closed-form eigenvalues of symmetric 3x3 matrices.
//!
//! The firmware needs eigenvalues for two checks (Jacobian conditioning and the renderable
//! stiffness ratio). Iterative decompositions (SVD, Jacobi/QR eigen solvers) have data-dependent
//! run time and, fed a non-finite matrix, may not terminate; the trigonometric solution of the
//! characteristic cubic (O. K. Smith, CACM 1961) runs in constant time and never loops.
//! Callers must pass finite matrices; a non-finite input yields non-finite eigenvalues, never a
//! hang.

use libm::{acos, cos, sqrt};
use nalgebra::Matrix3;

/// Eigenvalues of the symmetric matrix `a` (only its upper triangle is read), sorted ascending.
///
/// Absolute accuracy is about `1e-15 * max|a_ij|`: good for conditioning checks, not for
/// resolving eigenvalues many orders of magnitude below the largest.
pub fn symmetric_eigenvalues(a: &Matrix3<f64>) -> [f64; 3] {
    let (a00, a11, a22) = (a[(0, 0)], a[(1, 1)], a[(2, 2)]);
    let (a01, a02, a12) = (a[(0, 1)], a[(0, 2)], a[(1, 2)]);
    let p1 = a01 * a01 + a02 * a02 + a12 * a12;
    if p1 == 0.0 {
        let mut e = [a00, a11, a22];
        sort3(&mut e);
        return e;
    }
    let q = (a00 + a11 + a22) / 3.0;
    let p2 = (a00 - q) * (a00 - q) + (a11 - q) * (a11 - q) + (a22 - q) * (a22 - q) + 2.0 * p1;
    let p = sqrt(p2 / 6.0);
    // B = (A - q I) / p; r = det(B) / 2 lies in [-1, 1] up to rounding.
    let (b00, b11, b22) = ((a00 - q) / p, (a11 - q) / p, (a22 - q) / p);
    let (b01, b02, b12) = (a01 / p, a02 / p, a12 / p);
    let det_b = b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02)
        + b02 * (b01 * b12 - b11 * b02);
    let r = (0.5 * det_b).clamp(-1.0, 1.0);
    let phi = acos(r) / 3.0;
    let largest = q + 2.0 * p * cos(phi);
    let smallest = q + 2.0 * p * cos(phi + 2.0 * core::f64::consts::PI / 3.0);
    let middle = 3.0 * q - largest - smallest;
    let mut e = [smallest, middle, largest];
    sort3(&mut e);
    e
}

fn sort3(e: &mut [f64; 3]) {
    // total_cmp keeps the order defined even for NaN (which then sorts last).
    e.sort_unstable_by(f64::total_cmp);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn diagonal_matrix_gives_its_diagonal_sorted() {
        let a = Matrix3::from_diagonal(&nalgebra::Vector3::new(3.0, -1.0, 2.0));
        assert_eq!(symmetric_eigenvalues(&a), [-1.0, 2.0, 3.0]);
    }

    #[test]
    fn rotated_diagonal_matrix_recovers_eigenvalues() {
        // A = R D R^T with a non-trivial rotation: the eigenvalues are those of D.
        let r = nalgebra::Rotation3::from_euler_angles(0.3, -0.7, 1.1).into_inner();
        let d = Matrix3::from_diagonal(&nalgebra::Vector3::new(5.0, 0.25, -2.0));
        let a = r * d * r.transpose();
        let e = symmetric_eigenvalues(&a);
        for (got, want) in e.iter().zip([-2.0, 0.25, 5.0]) {
            assert!((got - want).abs() < 1e-12, "{e:?}");
        }
    }

    #[test]
    fn eigenvalues_satisfy_trace_and_determinant() {
        let a = Matrix3::new(4.0, 1.0, -2.0, 1.0, 3.0, 0.5, -2.0, 0.5, 1.0);
        let e = symmetric_eigenvalues(&a);
        assert!((e.iter().sum::<f64>() - a.trace()).abs() < 1e-12);
        assert!((e[0] * e[1] * e[2] - a.determinant()).abs() < 1e-11);
        assert!(e[0] <= e[1] && e[1] <= e[2]);
    }
}
