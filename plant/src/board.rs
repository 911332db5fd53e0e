//! Out-of-plane bending of the flexible board: an Euler-Bernoulli beam along the board's length
//! `L`, simply supported at its two held ends (x = 0 at the `minus_x` end, x = L at `plus_x`) and,
//! when the fork is under it, at a third point `a` whose height may differ from the ends' line by
//! `delta` (the supports' relative displacement). Loaded by its weight (uniform `w = W / L`) and
//! compressed axially by the end contacts' normal force `P`.
//!
//! - Middle reaction from compatibility (the support can only push up, so `R >= 0`):
//!   `R = (delta - y_w(a)) 3 EI L / (a^2 b^2)`, `y_w(a) = -w a (L^3 - 2 L a^2 + a^3) / (24 EI)`,
//!   `b = L - a`; end reactions `R0 = w L / 2 - R b / L`, `RL = w L / 2 - R a / L`.
//! - Bending moment `M(x) = R0 x - w x^2 / 2 + R <x - a>`, largest where shear vanishes or at `a`.
//! - Compression amplifies bending (beam-column): `M_eff = M_max / (1 - P / P_cr)` with the Euler
//!   load `P_cr = pi^2 EI / L_e^2`, `L_e` the longer span when the middle support carries load,
//!   else `L` (a conservative approximation for unequal spans).
//! - Breaks when `P >= P_cr` (buckled) or `M_eff c / I` exceeds the strength (`c = t / 2`).
//! - The same reaction as a spring: `R = k_a (delta + s_a)`, the beam's stiffness at the support
//!   `k_a = 3 EI L / (a^2 b^2)` and its sag there on its ends alone `s_a = -y_w(a)`
//!   (`at_support`). In a world with supports the fork's vertical element uses them, so its
//!   load is this reaction (world.rs).

use crate::config::BoardConfig;
use crate::failure::BoardBreak;

/// The board's state for one step (ground truth).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BoardState {
    /// Axial compression from the end contacts (N, compression positive).
    pub compression: f64,
    /// Euler buckling load of the current support layout (N).
    pub critical_load: f64,
    /// Largest bending moment, amplified by the compression (N m).
    pub max_moment: f64,
    /// Outer-fibre bending stress (Pa).
    pub stress: f64,
    /// Upward reaction of the middle support (N); 0 when not under the board or lifted off.
    pub centre_reaction: f64,
    /// Upward reactions at the `minus_x` and `plus_x` ends (N): each end contact's weight share.
    pub end_reactions: [f64; 2],
    /// Middle support position from the `minus_x` end (m), if under the board.
    pub support_position: Option<f64>,
}

#[derive(Clone, Debug)]
pub(crate) struct BoardModel {
    pub(crate) length: f64,
    pub(crate) width: f64,
    ei: f64,
    /// pi^2 EI, the numerator of the Euler load (N m^2).
    pi2_ei: f64,
    /// 1 / (I / c), to turn a moment into the outer-fibre stress (1/m^3).
    inv_section_modulus: f64,
    strength: f64,
}

impl BoardModel {
    pub(crate) fn new(cfg: &BoardConfig) -> Self {
        let i = cfg.width * cfg.thickness.powi(3) / 12.0;
        BoardModel {
            length: cfg.length,
            width: cfg.width,
            ei: cfg.youngs_modulus * i,
            pi2_ei: core::f64::consts::PI * core::f64::consts::PI * cfg.youngs_modulus * i,
            inv_section_modulus: 0.5 * cfg.thickness / i,
            strength: cfg.flexural_strength,
        }
    }

    /// The beam on its ends against a point support at `a` (m from the `minus_x` end):
    /// its stiffness there, `3 EI L / (a^2 b^2)` (N/m), and its sag there under `weight`
    /// (N, uniform) on its ends alone, `-y_w(a)` (m, down positive). The middle reaction of
    /// [`evaluate`](Self::evaluate) is `stiffness * (delta + sag)`, at least 0. None for a
    /// point at an end.
    pub(crate) fn at_support(&self, weight: f64, a: f64) -> Option<(f64, f64)> {
        let l = self.length;
        if !(a > 1e-3 && a < l - 1e-3) {
            return None;
        }
        let b = l - a;
        let w = weight / l;
        let sag = w * a * (l * l * l - 2.0 * l * a * a + a * a * a) / (24.0 * self.ei);
        Some((3.0 * self.ei * l / (a * a * b * b), sag))
    }

    /// Evaluate for weight `weight` (N, the share currently lifted), compression `p` (N) and a
    /// middle support at `support = Some((a, delta))` (m, m). Returns the state and, if the
    /// board fails, why.
    pub(crate) fn evaluate(
        &self,
        weight: f64,
        p: f64,
        support: Option<(f64, f64)>,
    ) -> (BoardState, Option<BoardBreak>) {
        let l = self.length;
        let w = weight / l;
        let ei = self.ei;
        let (r, a) = match support {
            Some((a, delta)) if a > 1e-3 && a < l - 1e-3 => {
                let b = l - a;
                let y_w = -w * a * (l * l * l - 2.0 * l * a * a + a * a * a) / (24.0 * ei);
                (((delta - y_w) * 3.0 * ei * l / (a * a * b * b)).max(0.0), a)
            }
            _ => (0.0, 0.5 * l),
        };
        let b = l - a;
        let r0 = 0.5 * w * l - r * b / l;
        let rl = 0.5 * w * l - r * a / l;
        let m = |x: f64| r0 * x - 0.5 * w * x * x + if x > a { r * (x - a) } else { 0.0 };
        let mut m_max = m(a).abs();
        if w > 0.0 {
            let x1 = r0 / w;
            if x1 > 0.0 && x1 < a {
                m_max = m_max.max(m(x1).abs());
            }
            let x2 = (r0 + r) / w;
            if x2 > a && x2 < l {
                m_max = m_max.max(m(x2).abs());
            }
        }
        let le = if r > 0.0 { a.max(b) } else { l };
        let p_cr = self.pi2_ei / (le * le);
        let mut state = BoardState {
            compression: p,
            critical_load: p_cr,
            max_moment: m_max,
            stress: m_max * self.inv_section_modulus,
            centre_reaction: r,
            end_reactions: [r0, rl],
            support_position: support.map(|s| s.0).filter(|&a| a > 0.0 && a < l),
        };
        if p >= p_cr {
            state.max_moment = f64::INFINITY;
            state.stress = f64::INFINITY;
            return (
                state,
                Some(BoardBreak::Buckled {
                    compression: p,
                    critical: p_cr,
                }),
            );
        }
        let amp = if p > 0.0 { 1.0 / (1.0 - p / p_cr) } else { 1.0 };
        state.max_moment = m_max * amp;
        state.stress = state.max_moment * self.inv_section_modulus;
        let fail = (state.stress > self.strength).then_some(BoardBreak::Overstressed {
            stress: state.stress,
            strength: self.strength,
        });
        (state, fail)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> BoardModel {
        BoardModel::new(&BoardConfig::paper([0.0; 3]))
    }

    #[test]
    fn a_level_centre_support_takes_five_eighths_of_the_weight() {
        let (s, f) = model().evaluate(2.0, 0.0, Some((0.75, 0.0)));
        assert!(f.is_none());
        assert!(
            (s.centre_reaction - 1.25).abs() < 1e-9,
            "{}",
            s.centre_reaction
        );
        assert!((s.end_reactions[0] - 0.375).abs() < 1e-9);
        // Hogging moment over the middle support: w L^2 / 32.
        assert!((s.max_moment - (2.0 / 1.5) * 1.5 * 1.5 / 32.0).abs() < 1e-9);
    }

    #[test]
    fn the_support_stiffness_and_sag_give_the_middle_reaction() {
        let m = model();
        for (a, delta) in [(0.75, 0.0), (0.5, 0.004), (1.1, -0.01)] {
            let (k, sag) = m.at_support(2.0, a).expect("inside");
            let (s, _) = m.evaluate(2.0, 0.0, Some((a, delta)));
            let r = (k * (delta + sag)).max(0.0);
            assert!((s.centre_reaction - r).abs() < 1e-9, "{a}: {s:?} vs {r}");
        }
        // The paper's board sags 25.6 mm at its centre on its ends (5 w L^4 / 384 EI).
        let (_, sag) = m.at_support(2.0, 0.75).unwrap();
        assert!((sag - 0.02557).abs() < 1e-4, "{sag}");
        assert!(m.at_support(2.0, 0.0).is_none());
    }

    #[test]
    fn without_the_middle_support_it_is_simply_supported() {
        let (s, _) = model().evaluate(2.0, 0.0, None);
        assert_eq!(s.centre_reaction, 0.0);
        assert!((s.max_moment - 2.0 * 1.5 / 8.0).abs() < 1e-9);
        let ei = 0.66e9 * 0.5 * 0.005f64.powi(3) / 12.0;
        assert!((s.critical_load - core::f64::consts::PI.powi(2) * ei / 2.25).abs() < 1e-9);
    }

    #[test]
    fn a_lowered_support_lifts_off_and_a_raised_one_carries_more() {
        let m = model();
        let (low, _) = m.evaluate(2.0, 0.0, Some((0.75, -0.05)));
        assert_eq!(low.centre_reaction, 0.0);
        let (high, _) = m.evaluate(2.0, 0.0, Some((0.75, 0.01)));
        assert!(high.centre_reaction > 1.25 && high.end_reactions[0] < 0.375);
    }

    #[test]
    fn the_paper_squeeze_survives_and_buckling_breaks() {
        let m = model();
        let (s, f) = m.evaluate(2.0, 4.45, Some((0.75, 0.0)));
        assert!(f.is_none() && s.stress < 0.1 * 0.7e6, "{s:?}");
        let (s, f) = m.evaluate(2.0, 1.01 * s.critical_load, Some((0.75, 0.0)));
        assert!(matches!(f, Some(BoardBreak::Buckled { .. })), "{s:?}");
    }
}
