//! Correlated Bernoulli events (netem's `P [CORRELATION]` for loss, duplicate, corrupt,
//! reorder) as a two-state Markov chain that keeps the marginal probability.
//!
//! With probability `p` and correlation `c`: `P(event | last was event) = c + (1 - c) p` and
//! `P(event | last was not) = (1 - c) p`. The chain's stationary probability is exactly `p`
//! and the lag-k autocorrelation of the indicator is `c^k`. (netem's own `get_crandom`
//! mixes uniforms, which shifts the marginal; this does not.) The chain starts in its
//! stationary distribution, so even the first packets see rate `p`.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// One correlated Bernoulli stream's state.
#[derive(Debug, Clone, Default)]
pub struct Chance {
    last: Option<bool>,
}

impl Chance {
    /// Draws the next event with probability `p` and correlation `c`.
    pub fn draw(&mut self, rng: &mut ChaCha8Rng, p: f64, c: f64) -> bool {
        let prob = match self.last {
            None => p,
            Some(true) => c + (1.0 - c) * p,
            Some(false) => (1.0 - c) * p,
        };
        let event = bernoulli(rng, prob);
        self.last = Some(event);
        event
    }
}

/// A Bernoulli draw that is exactly 0 for `p <= 0` and exactly 1 for `p >= 1`.
pub fn bernoulli(rng: &mut ChaCha8Rng, p: f64) -> bool {
    if p <= 0.0 {
        false
    } else if p >= 1.0 {
        true
    } else {
        rng.random::<f64>() < p
    }
}
