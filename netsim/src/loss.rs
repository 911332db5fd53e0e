//! netem's loss models: random (optionally correlated), Gilbert-Elliott and the 4-state
//! Markov model, with the transition order of the Linux kernel's `sch_netem.c`.
//!
//! - Gilbert-Elliott: the loss of a packet is decided in the state the chain is in when the
//!   packet arrives (after the transition drawn for it, as the kernel does: first the
//!   transition, then the loss draw with the *old* state's probability). Stationary
//!   `P(Bad) = p / (p + r)`, loss rate `P(Good) (1-k) + P(Bad) (1-h)`.
//! - 4-state: the packet is lost iff the chain's new state is 3 (burst loss) or 4 (isolated
//!   loss); 1 = delivered in a gap, 2 = delivered in a burst.

use crate::chance::{Chance, bernoulli};
use crate::config::LossConfig;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// A loss model with resolved netem defaults.
#[derive(Debug, Clone, PartialEq)]
pub enum LossModel {
    /// Correlated Bernoulli.
    Random {
        /// Loss probability.
        p: f64,
        /// Correlation.
        c: f64,
    },
    /// Gilbert-Elliott.
    Gilbert {
        /// P(Good -> Bad).
        p: f64,
        /// P(Bad -> Good).
        r: f64,
        /// Loss probability in Bad (netem's 1-h).
        loss_bad: f64,
        /// Loss probability in Good (netem's 1-k).
        loss_good: f64,
    },
    /// 4-state Markov.
    FourState {
        /// P(1 -> 3).
        p13: f64,
        /// P(3 -> 1).
        p31: f64,
        /// P(3 -> 2).
        p32: f64,
        /// P(2 -> 3).
        p23: f64,
        /// P(1 -> 4).
        p14: f64,
    },
}

impl LossModel {
    /// Resolves a validated configuration, applying netem's defaults.
    pub fn from_config(c: &LossConfig) -> Self {
        match *c {
            LossConfig::Random { p, correlation } => LossModel::Random { p, c: correlation },
            LossConfig::Gemodel {
                p,
                r,
                one_minus_h,
                one_minus_k,
            } => LossModel::Gilbert {
                p,
                r: r.unwrap_or(1.0 - p),
                loss_bad: one_minus_h.unwrap_or(1.0),
                loss_good: one_minus_k.unwrap_or(0.0),
            },
            LossConfig::State {
                p13,
                p31,
                p32,
                p23,
                p14,
            } => LossModel::FourState {
                p13,
                p31: p31.unwrap_or(1.0 - p13),
                p32: p32.unwrap_or(0.0),
                p23: p23.unwrap_or(1.0),
                p14: p14.unwrap_or(0.0),
            },
        }
    }
}

/// The mutable state of whichever model is active.
#[derive(Debug, Clone, Default)]
pub struct LossState {
    chance: Chance,
    /// Gilbert-Elliott: in Bad. 4-state: the current state 1..=4 (0 = not started = 1).
    bad: bool,
    state4: u8,
}

impl LossState {
    /// Decides whether the next packet is lost.
    pub fn lose(&mut self, model: &LossModel, rng: &mut ChaCha8Rng) -> bool {
        match *model {
            LossModel::Random { p, c } => self.chance.draw(rng, p, c),
            LossModel::Gilbert {
                p,
                r,
                loss_bad,
                loss_good,
            } => {
                if self.bad {
                    if bernoulli(rng, r) {
                        self.bad = false;
                    }
                    bernoulli(rng, loss_bad)
                } else {
                    if bernoulli(rng, p) {
                        self.bad = true;
                    }
                    bernoulli(rng, loss_good)
                }
            }
            LossModel::FourState {
                p13,
                p31,
                p32,
                p23,
                p14,
            } => {
                let u: f64 = rng.random();
                let state = if self.state4 == 0 { 1 } else { self.state4 };
                let next = match state {
                    1 => {
                        if u < p14 {
                            4
                        } else if u < p14 + p13 {
                            3
                        } else {
                            1
                        }
                    }
                    2 => {
                        if u < p23 {
                            3
                        } else {
                            2
                        }
                    }
                    3 => {
                        if u < p32 {
                            2
                        } else if u < p32 + p31 {
                            1
                        } else {
                            3
                        }
                    }
                    _ => 1,
                };
                self.state4 = next;
                next == 3 || next == 4
            }
        }
    }
}
