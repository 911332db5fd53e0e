//! The team bus as `palanquin sim` models it: per directed link, seeded loss, latency and
//! jitter; datagrams are delivered in arrival order. (A `[network]` section with netsim's full
//! impairment model replaces this where a scenario has one.)

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;

/// Link parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkModel {
    /// One-way latency, ns.
    pub latency_ns: u64,
    /// Uniform jitter, ns.
    pub jitter_ns: u64,
    /// Loss probability.
    pub loss: f64,
}

/// Datagrams in flight between robots (indices), each link with its own random stream.
#[derive(Debug)]
pub struct Bus {
    model: LinkModel,
    links: BTreeMap<(usize, usize), ChaCha8Rng>,
    seed: u64,
    in_flight: Vec<(u64, u64, usize, usize, Vec<u8>)>,
    next_order: u64,
    /// (sent, lost) per directed link.
    pub counts: BTreeMap<(usize, usize), (u64, u64)>,
}

impl Bus {
    /// A bus with `model` on every link, seeded.
    pub fn new(model: LinkModel, seed: u64) -> Self {
        Bus {
            model,
            links: BTreeMap::new(),
            seed,
            in_flight: Vec::new(),
            next_order: 0,
            counts: BTreeMap::new(),
        }
    }

    /// Sends `datagram` from robot `from` to robot `to` at simulation time `now`.
    pub fn send(&mut self, now: u64, from: usize, to: usize, datagram: &[u8]) {
        let seed = self.seed;
        let rng = self.links.entry((from, to)).or_insert_with(|| {
            ChaCha8Rng::seed_from_u64(
                seed ^ ((from as u64) << 32 | to as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15),
            )
        });
        let c = self.counts.entry((from, to)).or_default();
        c.0 += 1;
        if self.model.loss > 0.0 && rng.random::<f64>() < self.model.loss {
            c.1 += 1;
            return;
        }
        let jitter = if self.model.jitter_ns > 0 {
            rng.random_range(0..=self.model.jitter_ns)
        } else {
            0
        };
        let at = now + self.model.latency_ns + jitter;
        self.in_flight
            .push((at, self.next_order, from, to, datagram.to_vec()));
        self.next_order += 1;
    }

    /// Removes and returns, in arrival order, every datagram that has arrived by `now`:
    /// `(arrival, from, to, bytes)`.
    pub fn deliver(&mut self, now: u64) -> Vec<(u64, usize, usize, Vec<u8>)> {
        if !self.in_flight.iter().any(|d| d.0 <= now) {
            return Vec::new();
        }
        let (mut due, rest): (Vec<_>, Vec<_>) = self.in_flight.drain(..).partition(|d| d.0 <= now);
        self.in_flight = rest;
        due.sort_by_key(|d| (d.0, d.1));
        due.into_iter()
            .map(|(at, _, f, t, b)| (at, f, t, b))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delivers_after_the_latency_and_loses_at_the_configured_rate() {
        let mut bus = Bus::new(
            LinkModel {
                latency_ns: 2_000_000,
                jitter_ns: 0,
                loss: 0.2,
            },
            5,
        );
        for k in 0..10_000u64 {
            bus.send(k * 1000, 0, 1, &[1, 2, 3]);
        }
        assert!(bus.deliver(1_999_999).is_empty());
        let got = bus.deliver(u64::MAX);
        let lost = 10_000 - got.len();
        // 4.5 sigma of a binomial(10000, 0.2): sigma = 40.
        assert!((lost as f64 - 2000.0).abs() < 180.0, "lost {lost}");
        assert_eq!(bus.counts[&(0, 1)], (10_000, lost as u64));
        assert!(got.windows(2).all(|w| w[0].0 <= w[1].0));
    }

    #[test]
    fn the_same_seed_loses_the_same_datagrams() {
        let run = |seed| {
            let mut bus = Bus::new(
                LinkModel {
                    latency_ns: 0,
                    jitter_ns: 500,
                    loss: 0.3,
                },
                seed,
            );
            for k in 0..500u64 {
                bus.send(k, 0, 1, &k.to_le_bytes());
            }
            bus.deliver(u64::MAX)
        };
        assert_eq!(run(9), run(9));
        assert_ne!(run(9), run(10));
    }
}
