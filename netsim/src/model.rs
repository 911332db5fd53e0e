//! The impairment decision core of one direction: given a datagram's arrival time and
//! length, decide drop / deliver, how many copies, when each is released and which bit is
//! flipped. Pure and seeded: time is passed in, nothing reads a clock.
//!
//! Order per datagram, as netem's `netem_enqueue`: partition, duplicate, loss (a lost
//! duplicated packet still delivers one copy, so duplicates appear at rate `d (1 - L)`),
//! queue limit, corruption (of the original copy only; the duplicate is a clean copy),
//! then per copy reorder-or-delay and the rate limit
//! (`release = max(last_release, arrival + delay) + tx_time`, as netem computes it).
//!
//! The decision log is a BLAKE3 hash over every decision (sequence, time, length, outcome
//! with release times and bit positions): two runs with the same seed and inputs give the
//! same hash, and any divergence changes it.

use crate::chance::Chance;
use crate::config::{ConfigError, DEFAULT_LIMIT, DirectionConfig, DistributionKind, Impairment};
use crate::dist::{Shape, normal_cdf};
use crate::loss::{LossModel, LossState};
use crate::seed::{Component, stream};
use crate::stats::Counters;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Why a datagram was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DropReason {
    /// The loss model.
    Loss,
    /// A partition phase of the timeline.
    Partition,
    /// `limit` packets were already held.
    QueueFull,
}

/// One copy to deliver.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CopyPlan {
    /// When to release it, ns on the caller's clock.
    pub release_ns: u64,
    /// Bit to flip (`byte * 8 + bit`, bit 0 = least significant), if corrupted.
    pub flip_bit: Option<u32>,
    /// This copy is the duplicate.
    pub duplicate: bool,
    /// Sent ahead of the queue by reordering (no delay).
    pub reordered: bool,
}

/// The decision for one datagram.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// Nothing is delivered.
    Dropped(DropReason),
    /// One or two copies are delivered.
    Deliver(Vec<CopyPlan>),
}

/// A decision with its sequence number (0-based count of datagrams submitted).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Decision {
    /// Datagram sequence number within this direction.
    pub seq: u64,
    /// Arrival time, ns on the caller's clock.
    pub now_ns: u64,
    /// Datagram length, bytes.
    pub len: usize,
    /// What happens to it.
    pub outcome: Outcome,
}

#[derive(Debug, Clone)]
struct Delay {
    mu_ns: f64,
    sigma_ns: f64,
    rho: f64,
    shape: Shape,
}

#[derive(Debug, Clone)]
struct Rate {
    bits_per_s: f64,
    overhead: i64,
    cell: Option<(u64, i64)>,
}

impl Rate {
    /// Serialisation time of a `len`-byte packet, ns (netem's `packet_time_ns`).
    fn tx_ns(&self, len: usize) -> u64 {
        let mut bytes = (len as i64 + self.overhead).max(0);
        if let Some((size, overhead)) = self.cell {
            let cells = (bytes as u64).div_ceil(size) as i64;
            bytes = (cells * (size as i64 + overhead)).max(0);
        }
        ((bytes as f64) * 8.0 * 1e9 / self.bits_per_s).round() as u64
    }
}

/// A validated rule set in runtime form.
#[derive(Debug, Clone)]
struct RuleSet {
    delay: Option<Delay>,
    loss: Option<LossModel>,
    duplicate: Option<(f64, f64)>,
    corrupt: Option<(f64, f64)>,
    reorder: Option<(f64, f64, u32)>,
    rate: Option<Rate>,
    limit: usize,
}

impl RuleSet {
    /// Compiles a rule set; `path` names it in errors. Validates first.
    fn compile(imp: &Impairment, path: &str) -> Result<Self, ConfigError> {
        imp.validate(path)?;
        let delay = match &imp.delay {
            None => None,
            Some(d) => Some(Delay {
                mu_ns: d.time_ms * 1e6,
                sigma_ns: d.jitter_ms * 1e6,
                rho: d.correlation,
                shape: match d.distribution {
                    DistributionKind::Uniform => Shape::Uniform,
                    DistributionKind::Normal => Shape::Normal,
                    DistributionKind::Pareto => Shape::Pareto,
                    DistributionKind::Paretonormal => Shape::ParetoNormal,
                    DistributionKind::Custom => {
                        d.table.clone().and_then(Shape::custom).ok_or_else(|| {
                            ConfigError::new(format!("{path}.delay.table"), "needs finite values")
                        })?
                    }
                },
            }),
        };
        Ok(RuleSet {
            delay,
            loss: imp.loss.as_ref().map(LossModel::from_config),
            duplicate: imp.duplicate.as_ref().map(|c| (c.p, c.correlation)),
            corrupt: imp.corrupt.as_ref().map(|c| (c.p, c.correlation)),
            reorder: imp.reorder.as_ref().map(|r| (r.p, r.correlation, r.gap)),
            rate: imp.rate.as_ref().map(|r| Rate {
                bits_per_s: r.bits_per_s,
                overhead: i64::from(r.packet_overhead_bytes),
                cell: r
                    .cell_size_bytes
                    .map(|s| (u64::from(s), i64::from(r.cell_overhead_bytes))),
            }),
            limit: imp.limit.unwrap_or(DEFAULT_LIMIT) as usize,
        })
    }
}

#[derive(Debug, Clone)]
enum PhaseKind {
    Partition,
    Rules(Box<RuleSet>),
    Ramp { from: f64, to: f64 },
}

#[derive(Debug, Clone)]
struct CompiledPhase {
    start_ns: u64,
    end_ns: Option<u64>,
    kind: PhaseKind,
}

fn secs_to_ns(s: f64) -> u64 {
    (s * 1e9).round().clamp(0.0, u64::MAX as f64) as u64
}

/// Which rule set is in force.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Active {
    Base,
    Phase(usize),
}

struct Streams {
    loss: ChaCha8Rng,
    delay: ChaCha8Rng,
    duplicate: ChaCha8Rng,
    corrupt: ChaCha8Rng,
    reorder: ChaCha8Rng,
}

/// The decision core of one direction of a link or rule.
pub struct DirectionModel {
    base: RuleSet,
    phases: Vec<CompiledPhase>,
    epoch_ns: u64,
    streams: Streams,
    active: Active,
    loss_state: LossState,
    dup_chance: Chance,
    corrupt_chance: Chance,
    reorder_chance: Chance,
    reorder_counter: u32,
    latent: Option<f64>,
    last_release_ns: u64,
    in_flight: BinaryHeap<Reverse<u64>>,
    seq: u64,
    log: blake3::Hasher,
    record: Option<Vec<Decision>>,
    counters: Counters,
}

impl std::fmt::Debug for DirectionModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DirectionModel")
            .field("seq", &self.seq)
            .field("in_flight", &self.in_flight.len())
            .finish_non_exhaustive()
    }
}

impl DirectionModel {
    /// Builds the model of direction `direction` of `scope` (a link or rule name). Timeline
    /// times count from `epoch_ns` on the caller's clock. The configuration is validated;
    /// error paths start with `direction`.
    pub fn new(
        config: &DirectionConfig,
        seed: u64,
        scope: &str,
        direction: &str,
        epoch_ns: u64,
    ) -> Result<Self, ConfigError> {
        let s = |c| stream(seed, scope, direction, c);
        let mut m = DirectionModel {
            base: RuleSet::compile(&Impairment::default(), direction)?,
            phases: Vec::new(),
            epoch_ns,
            streams: Streams {
                loss: s(Component::Loss),
                delay: s(Component::Delay),
                duplicate: s(Component::Duplicate),
                corrupt: s(Component::Corrupt),
                reorder: s(Component::Reorder),
            },
            active: Active::Base,
            loss_state: LossState::default(),
            dup_chance: Chance::default(),
            corrupt_chance: Chance::default(),
            reorder_chance: Chance::default(),
            reorder_counter: 0,
            latent: None,
            last_release_ns: 0,
            in_flight: BinaryHeap::new(),
            seq: 0,
            log: blake3::Hasher::new_derive_key("palanquin-netsim decision log v1"),
            record: None,
            counters: Counters::default(),
        };
        m.set_config(config, direction, epoch_ns)?;
        Ok(m)
    }

    /// Replaces the rules and timeline (run-time update), keeping the RNG streams, the
    /// packets in flight, the rate limiter's clock, the counters and the log. Loss-model
    /// state restarts (Good / state 1). On error nothing changes.
    pub fn set_config(
        &mut self,
        config: &DirectionConfig,
        path: &str,
        epoch_ns: u64,
    ) -> Result<(), ConfigError> {
        config.validate(path)?;
        let base = RuleSet::compile(&config.impairment, &format!("{path}.impairment"))?;
        let mut phases = Vec::with_capacity(config.timeline.len());
        for (i, p) in config.timeline.iter().enumerate() {
            let start_ns = secs_to_ns(p.at_s);
            let kind = if p.partition {
                PhaseKind::Partition
            } else if let Some(imp) = &p.impairment {
                let at = format!("{path}.timeline[{i}].impairment");
                PhaseKind::Rules(Box::new(RuleSet::compile(imp, &at)?))
            } else if let Some(r) = &p.loss_ramp {
                PhaseKind::Ramp {
                    from: r.from,
                    to: r.to,
                }
            } else {
                return Err(ConfigError::new(
                    format!("{path}.timeline[{i}]"),
                    "empty phase",
                ));
            };
            phases.push(CompiledPhase {
                start_ns,
                end_ns: p.duration_s.map(|d| start_ns.saturating_add(secs_to_ns(d))),
                kind,
            });
        }
        self.base = base;
        self.phases = phases;
        self.epoch_ns = epoch_ns;
        self.active = Active::Base;
        self.loss_state = LossState::default();
        self.reorder_counter = 0;
        Ok(())
    }

    /// Keeps every decision in memory as well as in the hash (for debugging a simulation).
    pub fn record_decisions(&mut self) {
        self.record.get_or_insert_with(Vec::new);
    }

    /// The recorded decisions (empty unless [`Self::record_decisions`] was called).
    pub fn decisions(&self) -> &[Decision] {
        self.record.as_deref().unwrap_or(&[])
    }

    /// BLAKE3 hash of the decision log so far.
    pub fn log_hash(&self) -> [u8; 32] {
        *self.log.clone().finalize().as_bytes()
    }

    /// Counters and the delay histogram.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// Packets decided but not yet due at the last decision.
    pub fn in_flight(&self) -> usize {
        self.in_flight.len()
    }

    fn select_phase(&self, t_ns: u64) -> Active {
        let mut best: Option<(u64, usize)> = None;
        for (i, p) in self.phases.iter().enumerate() {
            let on = t_ns >= p.start_ns && p.end_ns.is_none_or(|e| t_ns < e);
            if on && best.is_none_or(|(s, _)| p.start_ns >= s) {
                best = Some((p.start_ns, i));
            }
        }
        best.map_or(Active::Base, |(_, i)| Active::Phase(i))
    }

    /// Decides the fate of a `len`-byte datagram arriving at `now_ns`.
    pub fn decide(&mut self, now_ns: u64, len: usize) -> Decision {
        while self.in_flight.peek().is_some_and(|Reverse(t)| *t <= now_ns) {
            self.in_flight.pop();
        }
        let t = now_ns.saturating_sub(self.epoch_ns);
        let active = self.select_phase(t);
        if active != self.active {
            self.active = active;
            self.loss_state = LossState::default();
            self.reorder_counter = 0;
        }
        let (rules, ramp): (&RuleSet, Option<f64>) = match active {
            Active::Base => (&self.base, None),
            Active::Phase(i) => match &self.phases[i].kind {
                PhaseKind::Partition => {
                    return self.finish(now_ns, len, Outcome::Dropped(DropReason::Partition));
                }
                PhaseKind::Rules(r) => (r, None),
                PhaseKind::Ramp { from, to } => {
                    let p = &self.phases[i];
                    let span = p.end_ns.map_or(1, |e| e - p.start_ns).max(1) as f64;
                    let frac = ((t - p.start_ns) as f64 / span).clamp(0.0, 1.0);
                    (&self.base, Some(from + (to - from) * frac))
                }
            },
        };
        let rules = rules.clone();

        let mut count = 1u8;
        if let Some((p, c)) = rules.duplicate
            && self.dup_chance.draw(&mut self.streams.duplicate, p, c)
        {
            count += 1;
        }
        let lost = match ramp {
            Some(p) => self
                .loss_state
                .lose(&LossModel::Random { p, c: 0.0 }, &mut self.streams.loss),
            None => rules
                .loss
                .as_ref()
                .is_some_and(|m| self.loss_state.lose(m, &mut self.streams.loss)),
        };
        if lost {
            count -= 1;
            if count == 0 {
                return self.finish(now_ns, len, Outcome::Dropped(DropReason::Loss));
            }
        }
        let mut flip_bit = None;
        if let Some((p, c)) = rules.corrupt
            && self.corrupt_chance.draw(&mut self.streams.corrupt, p, c)
            && len > 0
        {
            flip_bit = Some(
                self.streams
                    .corrupt
                    .random_range(0..(len as u32).saturating_mul(8)),
            );
        }
        let mut copies = Vec::with_capacity(usize::from(count));
        for k in 0..count {
            if self.in_flight.len() >= rules.limit {
                break;
            }
            let duplicate = k == 1;
            let mut plan = CopyPlan {
                release_ns: now_ns,
                flip_bit: if k == 0 { flip_bit } else { None },
                duplicate,
                reordered: false,
            };
            let reorder_now = rules.reorder.is_some_and(|(p, c, gap)| {
                self.reorder_counter >= gap - 1
                    && self.reorder_chance.draw(&mut self.streams.reorder, p, c)
            });
            if reorder_now {
                self.reorder_counter = 0;
                plan.reordered = true;
            } else {
                let delay_ns = rules.delay.as_ref().map_or(0, |d| self.sample_delay(d));
                let mut release = now_ns.saturating_add(delay_ns);
                if let Some(rate) = &rules.rate {
                    release = release
                        .max(self.last_release_ns)
                        .saturating_add(rate.tx_ns(len));
                    self.last_release_ns = release;
                }
                plan.release_ns = release;
                if rules.reorder.is_some() {
                    self.reorder_counter = self.reorder_counter.saturating_add(1);
                }
            }
            self.in_flight.push(Reverse(plan.release_ns));
            copies.push(plan);
        }
        if copies.is_empty() {
            return self.finish(now_ns, len, Outcome::Dropped(DropReason::QueueFull));
        }
        self.finish(now_ns, len, Outcome::Deliver(copies))
    }

    fn sample_delay(&mut self, d: &Delay) -> u64 {
        let x = if d.sigma_ns == 0.0 {
            0.0
        } else {
            let e: f64 = self.streams.delay.sample(StandardNormal);
            // AR(1) on a latent standard normal: stationary N(0, 1) for every rho, so the
            // mapped jitter has exactly the configured marginal (Gaussian copula).
            let z = match self.latent {
                None => e,
                Some(prev) => d.rho * prev + (1.0 - d.rho * d.rho).sqrt() * e,
            };
            self.latent = Some(z);
            match d.shape {
                Shape::Normal => z,
                ref s => s.quantile(normal_cdf(z)),
            }
        };
        (d.mu_ns + d.sigma_ns * x).round().max(0.0) as u64
    }

    fn finish(&mut self, now_ns: u64, len: usize, outcome: Outcome) -> Decision {
        let c = &mut self.counters;
        c.packets_in += 1;
        self.log.update(&self.seq.to_le_bytes());
        self.log.update(&now_ns.to_le_bytes());
        self.log.update(&(len as u64).to_le_bytes());
        match &outcome {
            Outcome::Dropped(r) => {
                self.log.update(&[0, *r as u8]);
                match r {
                    DropReason::Loss => c.dropped_loss += 1,
                    DropReason::Partition => c.dropped_partition += 1,
                    DropReason::QueueFull => c.dropped_queue += 1,
                }
            }
            Outcome::Deliver(copies) => {
                self.log.update(&[1, copies.len() as u8]);
                for cp in copies {
                    self.log.update(&cp.release_ns.to_le_bytes());
                    self.log
                        .update(&cp.flip_bit.map_or(u64::MAX, u64::from).to_le_bytes());
                    self.log
                        .update(&[u8::from(cp.duplicate), u8::from(cp.reordered)]);
                    c.copies_out += 1;
                    c.duplicated += u64::from(cp.duplicate);
                    c.reordered += u64::from(cp.reordered);
                    c.corrupted += u64::from(cp.flip_bit.is_some());
                    c.delay.record(cp.release_ns - now_ns);
                }
            }
        }
        let d = Decision {
            seq: self.seq,
            now_ns,
            len,
            outcome,
        };
        self.seq += 1;
        if let Some(r) = &mut self.record {
            r.push(d.clone());
        }
        d
    }
}
