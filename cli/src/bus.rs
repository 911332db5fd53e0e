//! The team bus as `palanquin sim` models it, per directed link between robots: netsim's full
//! impairment model (the same one the `netsim` proxy runs) on the links a scenario's
//! `[network]` section configures, and elsewhere the simple `[bus]` model (seeded Bernoulli
//! loss, latency and jitter). Datagrams are delivered in arrival order.
//!
//! With a recorded network ([`Bus::with_schedule`], a what-if run) the recording decides first:
//! the n-th datagram from robot i to robot j meets the recorded fate n of that link
//! ([`crate::schedule`]), whatever the models would have drawn; only datagrams beyond the
//! recording (a what-if run that sends more than the recorded one did) meet the scenario's own
//! model, whose random stream for that link then starts where it would have started at the
//! link's first datagram.

use crate::schedule::{Fate, Schedule};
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

/// netsim's model of the configured links, and each robot's endpoint name (by index).
type Netsim = (palanquin_netsim::Network<(usize, usize)>, Vec<String>);

/// Datagrams in flight between robots (indices), each link with its own random stream.
pub struct Bus {
    model: LinkModel,
    /// netsim's model and the robots' names its links use as endpoints.
    network: Option<Netsim>,
    /// The recorded fates, which come before either model.
    schedule: Option<Schedule>,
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
            network: None,
            schedule: None,
            links: BTreeMap::new(),
            seed,
            in_flight: Vec::new(),
            next_order: 0,
            counts: BTreeMap::new(),
        }
    }

    /// Puts netsim's model on the links `config` names; `names[i]` is robot `i`'s endpoint name.
    pub fn with_network(
        mut self,
        config: &palanquin_netsim::NetworkConfig,
        names: Vec<String>,
    ) -> Result<Self, palanquin_netsim::ConfigError> {
        self.network = Some((palanquin_netsim::Network::new(config, 0)?, names));
        Ok(self)
    }

    /// Gives each link's first datagrams the recorded fates of `schedule` (module docs).
    pub fn with_schedule(mut self, schedule: Schedule) -> Self {
        self.schedule = Some(schedule);
        self
    }

    /// Sends `datagram` from robot `from` to robot `to` at simulation time `now`.
    pub fn send(&mut self, now: u64, from: usize, to: usize, datagram: &[u8]) {
        let c = self.counts.entry((from, to)).or_default();
        // The link's datagram number: how many it carried before this one.
        let n = c.0 as usize;
        if let Some(fate) = self.schedule.as_ref().and_then(|s| s.fate(from, to, n)) {
            c.0 += 1;
            match fate {
                Fate::Lost => c.1 += 1,
                Fate::Delivered { delay_ns } => {
                    self.in_flight.push((
                        now + delay_ns,
                        self.next_order,
                        from,
                        to,
                        datagram.to_vec(),
                    ));
                    self.next_order += 1;
                }
            }
            return;
        }
        if let Some((net, names)) = &mut self.network
            && let Some(route) = net.route(&names[from], &names[to])
        {
            let c = self.counts.entry((from, to)).or_default();
            c.0 += 1;
            if let Some(d) = net.submit(route, now, datagram.to_vec(), (from, to))
                && matches!(d.outcome, palanquin_netsim::Outcome::Dropped(_))
            {
                c.1 += 1;
            }
            return;
        }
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
        let mut out = Vec::new();
        if let Some((net, _)) = &mut self.network {
            while let Some((_, d)) = net.poll(now) {
                out.push((d.release_ns, d.tag.0, d.tag.1, d.payload));
            }
        }
        if self.in_flight.iter().any(|d| d.0 <= now) {
            let (mut due, rest): (Vec<_>, Vec<_>) =
                self.in_flight.drain(..).partition(|d| d.0 <= now);
            self.in_flight = rest;
            due.sort_by_key(|d| (d.0, d.1));
            out.extend(due.into_iter().map(|(at, _, f, t, b)| (at, f, t, b)));
            // Stable: equal arrival times keep their send order.
            out.sort_by_key(|d| d.0);
        }
        out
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
    fn netsim_links_take_their_impairments_and_others_stay_perfect() {
        let cfg = palanquin_netsim::NetworkConfig::from_toml_str(
            "[network]\nseed = 3\n[[network.links]]\nname = \"ab\"\na = \"A\"\nb = \"B\"\n[network.links.a_to_b.impairment]\ndelay = { time_ms = 10.0 }\nloss = { model = \"random\", p = 0.5 }\n",
        )
        .unwrap();
        let mut bus = Bus::new(
            LinkModel {
                latency_ns: 0,
                jitter_ns: 0,
                loss: 0.0,
            },
            1,
        )
        .with_network(&cfg, vec!["A".into(), "B".into(), "C".into()])
        .unwrap();
        for k in 0..2000u64 {
            bus.send(k * 1_000_000, 0, 1, &[1]);
            bus.send(k * 1_000_000, 0, 2, &[2]);
        }
        let got = bus.deliver(10_000_000_000);
        let ab = got.iter().filter(|d| d.2 == 1).count();
        let ac = got.iter().filter(|d| d.2 == 2).count();
        assert_eq!(ac, 2000, "no link to C: perfect");
        assert!(
            (ab as f64 - 1000.0).abs() < 120.0,
            "half lost on A->B: {ab}"
        );
        assert_eq!(bus.counts[&(0, 1)], (2000, 2000 - ab as u64));
        assert!(
            got.iter().filter(|d| d.2 == 1).all(|d| d.0 >= 10_000_000),
            "delayed 10 ms"
        );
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

    #[test]
    fn a_schedule_decides_its_datagrams_and_the_model_the_rest() {
        // The model would deliver everything after 1 ms; the schedule loses the second datagram
        // and delays the first by 7 ms.
        let links = [(
            (0, 1),
            vec![
                Fate::Delivered {
                    delay_ns: 7_000_000,
                },
                Fate::Lost,
            ],
        )];
        let mut bus = Bus::new(
            LinkModel {
                latency_ns: 1_000_000,
                jitter_ns: 0,
                loss: 0.0,
            },
            3,
        )
        .with_schedule(Schedule::from_links(links.into_iter().collect()));
        for k in 0..3u8 {
            bus.send(u64::from(k), 0, 1, &[k]);
        }
        bus.send(0, 1, 0, &[9]);
        let got = bus.deliver(u64::MAX);
        assert_eq!(
            got,
            [
                (1_000_000, 1, 0, vec![9]),
                (1_000_002, 0, 1, vec![2]),
                (7_000_000, 0, 1, vec![0])
            ],
            "the lost one stays lost; the third and the unscheduled link take the model"
        );
        assert_eq!(bus.counts[&(0, 1)], (3, 1));
    }
}
