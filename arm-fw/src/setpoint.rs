//! Controller modes and setpoints, and their validation.
//!
//! A stiffness matrix `K` (rows/columns x, y, theta; units N/m, N/rad, N m/rad) must be
//! symmetric positive semi-definite to be a spring: an indefinite `K` stores negative energy
//! along some direction and the palm runs away along it. The paper's passive-arm matrices
//! (PAPER.md) are indefinite and are rejected here with the offending block named.
//!
//! Definiteness is checked unit-free: `K` is congruence-scaled by `D = diag(1/sqrt(K_ii))`
//! (which preserves definiteness) and every principal minor of the scaled matrix must be
//! non-negative (up to a tolerance of [`PSD_TOLERANCE`]). Errors report the minor in the
//! original units.

use crate::config::ArmControlConfig;
use crate::geometry::{ArmGeometry, Pose};
use crate::kinematics::{condition_number, jacobian, wrap_angle};
use crate::statics::limb_forces_from_wrench;
use crate::sym3::symmetric_eigenvalues;
use core::fmt;
use libm::sqrt;
use nalgebra::Matrix3;

/// Relative tolerance for symmetry and for the scaled principal minors.
pub const PSD_TOLERANCE: f64 = 1e-9;

/// What the arm controller does (paper Sec. II-B).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum ArmMode {
    /// Render the Cartesian stiffness law `f = f_preload + K (x0 - x)` (eq. 1).
    Stiffness,
    /// Hold a prescribed wrench `f_des`.
    Force,
    /// Hold the actuators where they are; only monitor and report.
    #[default]
    Passive,
}

impl ArmMode {
    /// Stable one-byte code for reports (0 stiffness, 1 force, 2 passive).
    pub const fn code(self) -> u8 {
        match self {
            ArmMode::Stiffness => 0,
            ArmMode::Force => 1,
            ArmMode::Passive => 2,
        }
    }
    /// The mode of a [`code`](Self::code); `None` for an unknown byte.
    pub const fn from_code(code: u8) -> Option<Self> {
        match code {
            0 => Some(ArmMode::Stiffness),
            1 => Some(ArmMode::Force),
            2 => Some(ArmMode::Passive),
            _ => None,
        }
    }
}

/// What the arm should do. Units: SI; wrenches `(Fx, Fy, Mz)` applied by the palm on the object
/// in the arm frame, moment about the palm origin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmSetpoint {
    /// Control mode.
    pub mode: ArmMode,
    /// Desired palm pose `x0` in the arm frame (stiffness mode), normally the arm's home.
    pub x0: Pose,
    /// Desired Cartesian stiffness `K` (stiffness mode), row-major, rows/columns x, y, theta.
    pub stiffness: [[f64; 3]; 3],
    /// `f_preload` of eq. (1) (stiffness mode).
    pub preload: [f64; 3],
    /// The wrench to hold in force mode.
    pub f_des: [f64; 3],
}

impl ArmSetpoint {
    /// Passive monitoring (the other fields are unused; set to home and zero).
    pub fn passive(geometry: &ArmGeometry) -> Self {
        ArmSetpoint {
            mode: ArmMode::Passive,
            x0: geometry.home,
            stiffness: [[0.0; 3]; 3],
            preload: [0.0; 3],
            f_des: [0.0; 3],
        }
    }

    /// Stiffness control about `x0` with `K = stiffness` and `f_preload = preload`.
    pub fn stiffness(x0: Pose, stiffness: [[f64; 3]; 3], preload: [f64; 3]) -> Self {
        ArmSetpoint {
            mode: ArmMode::Stiffness,
            x0,
            stiffness,
            preload,
            f_des: preload,
        }
    }

    /// Force control holding `f_des`; `x0` is set to home for reporting.
    pub fn force(geometry: &ArmGeometry, f_des: [f64; 3]) -> Self {
        ArmSetpoint {
            mode: ArmMode::Force,
            x0: geometry.home,
            stiffness: [[0.0; 3]; 3],
            preload: f_des,
            f_des,
        }
    }

    /// Validates this setpoint for `geometry` and `config`:
    /// - every number finite (all fields, used or not: a NaN anywhere means corrupted input);
    /// - stiffness mode: `x0` inside the FK workspace, `K` symmetric PSD
    ///   ([`validate_stiffness`]), `K` renderable (generalised eigenvalue against the arm's
    ///   spring stiffness at `x0` at most `config.max_stiffness_ratio`), and the preload
    ///   reachable within the springs' travel;
    /// - force mode: `f_des` reachable within the springs' travel at home.
    ///
    /// Passive mode needs nothing more: `K` of a passive setpoint is unused.
    pub fn validate(
        &self,
        geometry: &ArmGeometry,
        config: &ArmControlConfig,
    ) -> Result<(), SetpointError> {
        finite3("x0", &self.x0)?;
        for (row, r) in self.stiffness.iter().enumerate() {
            for (col, v) in r.iter().enumerate() {
                if !v.is_finite() {
                    return Err(SetpointError::NotFinite {
                        field: "stiffness",
                        index: 3 * row + col,
                    });
                }
            }
        }
        finite3("preload", &self.preload)?;
        finite3("f_des", &self.f_des)?;
        match self.mode {
            ArmMode::Passive => Ok(()),
            ArmMode::Stiffness => {
                let h = geometry.home;
                let (ox, oy) = (self.x0[0] - h[0], self.x0[1] - h[1]);
                let off = sqrt(ox * ox + oy * oy);
                let ang = wrap_angle(self.x0[2] - h[2]).abs();
                if off > config.fk.max_offset || ang > config.fk.max_angle {
                    return Err(SetpointError::X0OutsideWorkspace {
                        offset: off,
                        angle: ang,
                    });
                }
                validate_stiffness(&self.stiffness)?;
                let j = jacobian(geometry, &self.x0);
                let ratio = stiffness_ratio(geometry, &j, &self.stiffness, config)?;
                if ratio > config.max_stiffness_ratio {
                    return Err(SetpointError::StiffnessTooHigh {
                        ratio,
                        max: config.max_stiffness_ratio,
                    });
                }
                reachable("preload", geometry, &j, &self.preload, config)
            }
            ArmMode::Force => {
                let j = jacobian(geometry, &geometry.home);
                reachable("f_des", geometry, &j, &self.f_des, config)
            }
        }
    }
}

/// The set point the arm holds while its robotd is silent: force control at `sp`'s squeeze
/// (`f_des` of a force set point, the `preload` of a stiffness one), everything else kept.
///
/// Why force control: without robotd the platforms brake on their own (the motor watchdog)
/// and drift apart or together by centimetres; the stiffness law would turn that drift into a
/// lost or a crushing grip, and releasing the squeeze would drop the object. Holding the
/// wrench keeps the object squeezed as the team stops. A passive set point stays passive
/// (there is no squeeze to keep). Applying it twice gives the same set point.
///
/// ```
/// use palanquin_arm_fw::*;
/// let g = ArmGeometry::testbed();
/// let k = [[350.0, 0.0, 0.0], [0.0, 525.0, 0.0], [0.0, 0.0, 90.0]];
/// let held = hold_squeeze(&ArmSetpoint::stiffness(g.home, k, [0.0, 44.0, 0.0]));
/// assert_eq!((held.mode, held.f_des), (ArmMode::Force, [0.0, 44.0, 0.0]));
/// ```
pub fn hold_squeeze(sp: &ArmSetpoint) -> ArmSetpoint {
    let squeeze = match sp.mode {
        ArmMode::Force => sp.f_des,
        ArmMode::Stiffness => sp.preload,
        ArmMode::Passive => return *sp,
    };
    ArmSetpoint {
        mode: ArmMode::Force,
        f_des: squeeze,
        ..*sp
    }
}

fn finite3(field: &'static str, v: &[f64; 3]) -> Result<(), SetpointError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(SetpointError::NotFinite { field, index }),
        None => Ok(()),
    }
}

/// Limb forces for `wrench` must fit within the springs' travel (`k * max_deflection`).
fn reachable(
    field: &'static str,
    g: &ArmGeometry,
    j: &Matrix3<f64>,
    wrench: &[f64; 3],
    config: &ArmControlConfig,
) -> Result<(), SetpointError> {
    let tau = limb_forces_from_wrench(j, wrench, config.fk.length_scale, config.fk.max_condition)
        .map_err(|_| SetpointError::SingularAtX0)?;
    let max = g.spring_k * config.max_deflection;
    for (limb, t) in tau.iter().enumerate() {
        if t.abs() > max {
            return Err(SetpointError::ForceOutOfRange {
                field,
                limb,
                force: *t,
                max,
            });
        }
    }
    Ok(())
}

/// The largest generalised eigenvalue of `K` against the arm's spring stiffness `k J^T J`.
fn stiffness_ratio(
    g: &ArmGeometry,
    j: &Matrix3<f64>,
    k: &[[f64; 3]; 3],
    config: &ArmControlConfig,
) -> Result<f64, SetpointError> {
    if condition_number(j, config.fk.length_scale) > config.fk.max_condition {
        return Err(SetpointError::SingularAtX0);
    }
    let a = j.transpose() * j * g.spring_k;
    let l = a.cholesky().ok_or(SetpointError::SingularAtX0)?.l();
    let l_inv = l.try_inverse().ok_or(SetpointError::SingularAtX0)?;
    let km = Matrix3::from_fn(|r, c| k[r][c]);
    let m = l_inv * km * l_inv.transpose();
    let m = (m + m.transpose()) * 0.5;
    Ok(symmetric_eigenvalues(&m)[2])
}

const AXES: [&str; 3] = ["x", "y", "theta"];

/// Checks that `k` is symmetric positive semi-definite (see the module docs for the method).
pub fn validate_stiffness(k: &[[f64; 3]; 3]) -> Result<(), SetpointError> {
    for (row, r) in k.iter().enumerate() {
        for (col, v) in r.iter().enumerate() {
            if !v.is_finite() {
                return Err(SetpointError::NotFinite {
                    field: "stiffness",
                    index: 3 * row + col,
                });
            }
        }
    }
    for i in 0..3 {
        for j in (i + 1)..3 {
            let (u, l) = (k[i][j], k[j][i]);
            let scale = u.abs().max(l.abs()).max(sqrt((k[i][i] * k[j][j]).abs()));
            if (u - l).abs() > PSD_TOLERANCE * scale {
                return Err(SetpointError::Asymmetric {
                    row: i,
                    col: j,
                    upper: u,
                    lower: l,
                });
            }
        }
    }
    for (i, row) in k.iter().enumerate() {
        if row[i] < 0.0 {
            return Err(SetpointError::NegativeDiagonal {
                axis: AXES[i],
                value: row[i],
            });
        }
    }
    // Zero diagonal: PSD needs that whole row and column to be zero.
    for (i, row) in k.iter().enumerate() {
        if row[i] == 0.0 {
            for (j, v) in row.iter().enumerate() {
                if j != i && *v != 0.0 {
                    return Err(SetpointError::Indefinite {
                        axes: pair_name(i, j),
                        minor: -v * v,
                    });
                }
            }
        }
    }
    // Congruence-scaled matrix C = D K D with unit diagonal where K_ii > 0.
    let d: [f64; 3] = core::array::from_fn(|i| {
        if k[i][i] > 0.0 {
            1.0 / sqrt(k[i][i])
        } else {
            0.0
        }
    });
    let c = |i: usize, j: usize| d[i] * d[j] * 0.5 * (k[i][j] + k[j][i]);
    for i in 0..3 {
        for j in (i + 1)..3 {
            let scaled = c(i, i) * c(j, j) - c(i, j) * c(i, j);
            if scaled < -PSD_TOLERANCE {
                return Err(SetpointError::Indefinite {
                    axes: pair_name(i, j),
                    minor: k[i][i] * k[j][j] - k[i][j] * k[j][i],
                });
            }
        }
    }
    let cm = Matrix3::from_fn(c);
    if cm.determinant() < -PSD_TOLERANCE {
        let km = Matrix3::from_fn(|r, col| k[r][col]);
        return Err(SetpointError::Indefinite {
            axes: "x-y-theta",
            minor: km.determinant(),
        });
    }
    Ok(())
}

fn pair_name(i: usize, j: usize) -> &'static str {
    match (i.min(j), i.max(j)) {
        (0, 1) => "x-y",
        (0, 2) => "x-theta",
        _ => "y-theta",
    }
}

/// Why a setpoint was rejected.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SetpointError {
    /// `field[index]` is NaN or infinite (`stiffness` is indexed row-major, 0..9).
    NotFinite {
        /// Field name.
        field: &'static str,
        /// Element index.
        index: usize,
    },
    /// `K[row][col] != K[col][row]`.
    Asymmetric {
        /// Row of the upper element.
        row: usize,
        /// Column of the upper element.
        col: usize,
        /// `K[row][col]`.
        upper: f64,
        /// `K[col][row]`.
        lower: f64,
    },
    /// A diagonal stiffness is negative.
    NegativeDiagonal {
        /// Axis name: x, y or theta.
        axis: &'static str,
        /// The value.
        value: f64,
    },
    /// A principal minor of `K` is negative: `K` is indefinite.
    Indefinite {
        /// The block, e.g. `"x-theta"`, or `"x-y-theta"` for the full determinant.
        axes: &'static str,
        /// That minor of `K` in its own units.
        minor: f64,
    },
    /// `K` is stiffer than the series springs can render stably.
    StiffnessTooHigh {
        /// Largest generalised eigenvalue of `K` against `k J^T J`.
        ratio: f64,
        /// The configured bound.
        max: f64,
    },
    /// `x0` lies outside the workspace the forward kinematics accepts.
    X0OutsideWorkspace {
        /// Distance of its position from home (m).
        offset: f64,
        /// |theta - theta_home| (rad).
        angle: f64,
    },
    /// The Jacobian at `x0` (or home) is too badly conditioned.
    SingularAtX0,
    /// A wrench needs a limb force beyond the springs' travel.
    ForceOutOfRange {
        /// `"preload"` or `"f_des"`.
        field: &'static str,
        /// The limb.
        limb: usize,
        /// The limb force it needs (N).
        force: f64,
        /// The most a limb can give (N).
        max: f64,
    },
}

impl fmt::Display for SetpointError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SetpointError::NotFinite { field, index } => {
                write!(f, "setpoint: {field}[{index}] is not finite")
            }
            SetpointError::Asymmetric {
                row,
                col,
                upper,
                lower,
            } => write!(
                f,
                "setpoint: stiffness is not symmetric: K[{row}][{col}] = {upper} but K[{col}][{row}] = {lower}"
            ),
            SetpointError::NegativeDiagonal { axis, value } => {
                write!(f, "setpoint: stiffness along {axis} is negative ({value})")
            }
            SetpointError::Indefinite { axes, minor } => write!(
                f,
                "setpoint: stiffness is not positive semi-definite: its {axes} principal minor is {minor:.4e} < 0"
            ),
            SetpointError::StiffnessTooHigh { ratio, max } => write!(
                f,
                "setpoint: stiffness is {ratio:.3} times the arm's spring stiffness (at most {max} can be rendered stably)"
            ),
            SetpointError::X0OutsideWorkspace { offset, angle } => write!(
                f,
                "setpoint: x0 is outside the workspace ({offset:.4} m and {angle:.4} rad from home)"
            ),
            SetpointError::SingularAtX0 => {
                write!(f, "setpoint: the arm's Jacobian is singular at x0")
            }
            SetpointError::ForceOutOfRange {
                field,
                limb,
                force,
                max,
            } => write!(
                f,
                "setpoint: {field} needs {force:.1} N in limb {limb}, beyond the spring's {max:.1} N"
            ),
        }
    }
}

impl core::error::Error for SetpointError {}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use std::string::ToString;

    fn diag(a: f64, b: f64, c: f64) -> [[f64; 3]; 3] {
        [[a, 0.0, 0.0], [0.0, b, 0.0], [0.0, 0.0, c]]
    }

    #[test]
    fn hold_squeeze_keeps_the_squeeze_under_force_control_and_passive_stays_passive() {
        let g = ArmGeometry::testbed();
        let cfg = ArmControlConfig::default();
        // Stiffness: the preload becomes the held force; pose, K and preload are kept.
        let st = ArmSetpoint::stiffness(
            [g.home[0] + 0.01, g.home[1], 0.02],
            diag(350.0, 525.0, 90.0),
            [3.0, 44.0, -0.5],
        );
        let st = ArmSetpoint {
            f_des: [9.0, 9.0, 9.0], // unused in stiffness mode: must not leak into the hold
            ..st
        };
        let held = hold_squeeze(&st);
        assert_eq!(held.mode, ArmMode::Force);
        assert_eq!(held.f_des, [3.0, 44.0, -0.5]);
        assert_eq!(
            (held.x0, held.stiffness, held.preload),
            (st.x0, st.stiffness, st.preload)
        );
        held.validate(&g, &cfg).unwrap();
        // Force: the same wrench, still force control (and holding twice changes nothing).
        let f = ArmSetpoint {
            preload: [1.0, 2.0, 0.0], // a stale preload must not replace f_des
            ..ArmSetpoint::force(&g, [0.0, 30.0, 0.2])
        };
        assert_eq!(hold_squeeze(&f), f);
        assert_eq!(hold_squeeze(&held), held);
        // Passive: untouched.
        let p = ArmSetpoint::passive(&g);
        assert_eq!(hold_squeeze(&p), p);
    }

    #[test]
    fn paper_active_stiffness_is_accepted() {
        let g = ArmGeometry::testbed();
        let sp = ArmSetpoint::stiffness(g.home, diag(350.0, 525.0, 90.0), [0.0, 44.0, 0.0]);
        sp.validate(&g, &ArmControlConfig::default()).unwrap();
        // K3 = 0 (the fork only supports the board) is PSD too.
        validate_stiffness(&[[0.0; 3]; 3]).unwrap();
    }

    #[test]
    fn paper_passive_matrices_are_rejected_as_indefinite_in_x_theta() {
        let exp1 = [
            [20000.0, 0.0, -14000.0],
            [0.0, 35000.0, 0.0],
            [-14000.0, 0.0, 6500.0],
        ];
        let e = validate_stiffness(&exp1).unwrap_err();
        match e {
            SetpointError::Indefinite { axes, minor } => {
                assert_eq!(axes, "x-theta");
                assert!((minor - (20000.0 * 6500.0 - 14000.0 * 14000.0)).abs() < 1e-3);
            }
            other => panic!("{other:?}"),
        }
        assert!(e.to_string().contains("x-theta"));
        let exp6 = [
            [20000.0, 0.0, -16000.0],
            [0.0, 35000.0, 0.0],
            [-16000.0, 0.0, 7300.0],
        ];
        assert!(matches!(
            validate_stiffness(&exp6),
            Err(SetpointError::Indefinite {
                axes: "x-theta",
                ..
            })
        ));
    }

    #[test]
    fn full_determinant_catches_indefiniteness_invisible_in_pairs() {
        // Every 2x2 minor is positive (|rho| = 0.9) but the correlation pattern is
        // impossible: det = 1 - 3 * 0.81 - 2 * 0.729 < 0.
        let k = [[1.0, 0.9, -0.9], [0.9, 1.0, 0.9], [-0.9, 0.9, 1.0]];
        assert!(matches!(
            validate_stiffness(&k),
            Err(SetpointError::Indefinite {
                axes: "x-y-theta",
                ..
            })
        ));
    }

    #[test]
    fn asymmetric_negative_and_zero_diagonal_cases() {
        let mut k = diag(100.0, 100.0, 10.0);
        k[0][2] = 5.0;
        assert!(matches!(
            validate_stiffness(&k),
            Err(SetpointError::Asymmetric { row: 0, col: 2, .. })
        ));
        assert!(matches!(
            validate_stiffness(&diag(100.0, -1.0, 10.0)),
            Err(SetpointError::NegativeDiagonal { axis: "y", .. })
        ));
        let mut z = diag(100.0, 0.0, 10.0);
        z[0][1] = 1.0;
        z[1][0] = 1.0;
        assert!(matches!(
            validate_stiffness(&z),
            Err(SetpointError::Indefinite { axes: "x-y", .. })
        ));
        // A coupled but positive-definite matrix passes.
        let mut pd = diag(20000.0, 35000.0, 6500.0);
        pd[0][2] = -10000.0;
        pd[2][0] = -10000.0;
        validate_stiffness(&pd).unwrap();
    }

    #[test]
    fn non_finite_fields_are_named() {
        let g = ArmGeometry::testbed();
        let c = ArmControlConfig::default();
        let mut sp = ArmSetpoint::passive(&g);
        sp.f_des[1] = f64::NAN;
        assert_eq!(
            sp.validate(&g, &c),
            Err(SetpointError::NotFinite {
                field: "f_des",
                index: 1
            })
        );
        let mut sp = ArmSetpoint::stiffness(g.home, diag(1.0, 1.0, 1.0), [0.0; 3]);
        sp.stiffness[2][1] = f64::INFINITY;
        assert_eq!(
            sp.validate(&g, &c),
            Err(SetpointError::NotFinite {
                field: "stiffness",
                index: 7
            })
        );
    }

    #[test]
    fn passive_setpoint_ignores_an_indefinite_k() {
        let g = ArmGeometry::testbed();
        let mut sp = ArmSetpoint::passive(&g);
        sp.stiffness = [[1.0, 0.0, 2.0], [0.0, 1.0, 0.0], [2.0, 0.0, 1.0]];
        sp.validate(&g, &ArmControlConfig::default()).unwrap();
    }

    #[test]
    fn unrenderable_stiffness_and_forces_are_rejected() {
        let g = ArmGeometry::testbed();
        let c = ArmControlConfig::default();
        let sp = ArmSetpoint::stiffness(g.home, diag(20000.0, 35000.0, 6500.0), [0.0; 3]);
        assert!(matches!(
            sp.validate(&g, &c),
            Err(SetpointError::StiffnessTooHigh { .. })
        ));
        let sp = ArmSetpoint::force(&g, [0.0, 1000.0, 0.0]);
        assert!(matches!(
            sp.validate(&g, &c),
            Err(SetpointError::ForceOutOfRange { field: "f_des", .. })
        ));
        let x0 = [g.home[0] + 0.5, g.home[1], 0.0];
        let sp = ArmSetpoint::stiffness(x0, diag(350.0, 525.0, 90.0), [0.0; 3]);
        assert!(matches!(
            sp.validate(&g, &c),
            Err(SetpointError::X0OutsideWorkspace { .. })
        ));
    }

    #[test]
    fn mode_codes_round_trip() {
        for m in [ArmMode::Stiffness, ArmMode::Force, ArmMode::Passive] {
            assert_eq!(ArmMode::from_code(m.code()), Some(m));
        }
        assert_eq!(ArmMode::from_code(9), None);
    }
}
