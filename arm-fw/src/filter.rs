//! First-order low-pass filters for the measured limb lengths and limb forces.
//!
//! Discretised exactly for a step `dt` (zero-order hold on the input):
//! `y += (1 - exp(-2 pi f_c dt)) (u - y)`, so the filter stays correct when `dt` jitters.
//! A cutoff of `f64::INFINITY` passes the input through unchanged.

use libm::exp;

/// The smoothing factor of a first-order low-pass with cutoff `cutoff_hz` over a step `dt` (s).
pub fn low_pass_alpha(cutoff_hz: f64, dt: f64) -> f64 {
    if cutoff_hz == f64::INFINITY {
        1.0
    } else {
        1.0 - exp(-2.0 * core::f64::consts::PI * cutoff_hz * dt)
    }
}

/// Three first-order low-pass filters sharing one cutoff (one per limb).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LowPass3 {
    cutoff_hz: f64,
    state: Option<[f64; 3]>,
    /// `(dt, low_pass_alpha(cutoff_hz, dt))` of the last step: a fixed-rate loop pays the
    /// exp once.
    alpha: (f64, f64),
}

impl LowPass3 {
    /// A filter with cutoff `cutoff_hz` (> 0; `f64::INFINITY` disables filtering).
    pub const fn new(cutoff_hz: f64) -> Self {
        LowPass3 {
            cutoff_hz,
            state: None,
            alpha: (f64::NAN, 1.0),
        }
    }

    /// Filters `input` over a step `dt`; the first sample after construction or
    /// [`reset`](Self::reset) initialises the state (no start-up transient).
    pub fn update(&mut self, input: &[f64; 3], dt: f64) -> [f64; 3] {
        let y = match self.state {
            None => *input,
            Some(s) => {
                if self.alpha.0 != dt {
                    self.alpha = (dt, low_pass_alpha(self.cutoff_hz, dt));
                }
                let a = self.alpha.1;
                core::array::from_fn(|i| s[i] + a * (input[i] - s[i]))
            }
        };
        self.state = Some(y);
        y
    }

    /// Forgets the state: the next sample is taken as is.
    pub fn reset(&mut self) {
        self.state = None;
    }

    /// The current output, if any sample has been seen.
    pub fn value(&self) -> Option<[f64; 3]> {
        self.state
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_response_reaches_63_percent_after_one_time_constant() {
        let fc = 10.0;
        let dt = 1e-3;
        let tau = 1.0 / (2.0 * core::f64::consts::PI * fc);
        let mut f = LowPass3::new(fc);
        f.update(&[0.0; 3], dt);
        let n = libm::round(tau / dt) as usize;
        let mut y = [0.0; 3];
        for _ in 0..n {
            y = f.update(&[1.0, 2.0, -1.0], dt);
        }
        // exp(-n dt / tau) with n dt ~ tau.
        let want = 1.0 - exp(-(n as f64) * dt / tau);
        assert!((y[0] - want).abs() < 1e-12 && (y[1] - 2.0 * want).abs() < 1e-12);
        assert!((want - 0.632).abs() < 0.01);
    }

    #[test]
    fn infinite_cutoff_passes_through_and_reset_reinitialises() {
        let mut f = LowPass3::new(f64::INFINITY);
        f.update(&[1.0; 3], 1e-3);
        assert_eq!(f.update(&[5.0, 6.0, 7.0], 1e-3), [5.0, 6.0, 7.0]);
        let mut g = LowPass3::new(1.0);
        g.update(&[0.0; 3], 1e-3);
        g.reset();
        assert_eq!(g.value(), None);
        assert_eq!(g.update(&[3.0; 3], 1e-3), [3.0; 3]);
    }
}
