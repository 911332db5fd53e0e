//! What a bench run measures: [`BenchOptions`], with defaults and validation.
//!
//! Every field is checked before anything starts; a bad value is refused with
//! an error naming the option (the `palanquin bench` flag is the field name
//! with `-` for `_`) and the accepted range.

use std::path::PathBuf;

use palanquin_proto::MAX_DATAGRAM;
use serde::{Deserialize, Serialize};

/// Longest measurement accepted per case, s (one hour).
pub const MAX_DURATION_S: f64 = 3600.0;
/// Most load workers accepted.
pub const MAX_LOAD: usize = 1024;
/// Most round trips accepted per bus case.
pub const MAX_ROUND_TRIPS: usize = 10_000_000;
/// Most rounds accepted.
pub const MAX_ROUNDS: usize = 1_000;
/// Period of the daemons' fastest loop (plant physics at 1 kHz), µs.
pub const DEFAULT_PERIOD_US: u64 = 1_000;

/// Settings of one `palanquin bench` run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BenchOptions {
    /// Length of each wake-latency measurement, s (our loop and cyclictest
    /// each, per condition). cyclictest takes whole seconds only, so when it
    /// runs both sides run `ceil(duration_s)` s.
    pub duration_s: f64,
    /// Loop period, µs (the wake-latency cases and the ping rate of the bus
    /// cases: one ping per period). Default 1000 µs, the plant's physics rate.
    pub period_us: u64,
    /// CPU-bound load workers for the "under load" condition; 0 measures the
    /// idle condition only.
    pub load: usize,
    /// SCHED_FIFO priority (and mlockall) for our loops and cyclictest alike;
    /// `None` runs both SCHED_OTHER.
    pub rt_priority: Option<u8>,
    /// Hold `/dev/cpu_dma_latency` at this many µs during the wake cases (both
    /// sides; root only; system-wide). `None` leaves the system as it is.
    pub cpu_dma_latency_us: Option<u32>,
    /// SCHED_FIFO priority for the bus cases' receivers (every path).
    /// `None` (default) runs them SCHED_OTHER, as a daemon's IO thread runs
    /// without `--rt`; a daemon under `--rt N` runs it at N-1. (The pinger
    /// loop inherits it too unless `rt_priority` sets its own.)
    pub bus_rx_priority: Option<u8>,
    /// Requested bus datagram size, bytes: the largest Plan (header + payload +
    /// MAC) not above it is sent, and the bare UDP ping-pong uses exactly that
    /// size. Default [`MAX_DATAGRAM`] (a full Plan is 574 bytes).
    pub datagram_bytes: usize,
    /// Round trips per bus case (one per period), split over `rounds`.
    pub round_trips: usize,
    /// Each case alternates ours and its baseline this many times and merges
    /// the rounds, so a change in background activity (other processes,
    /// frequency scaling) hits both sides alike.
    pub rounds: usize,
    /// The cyclictest program; `None` skips the cyclictest baseline.
    pub cyclictest: Option<PathBuf>,
}

impl Default for BenchOptions {
    fn default() -> Self {
        Self {
            duration_s: 5.0,
            period_us: DEFAULT_PERIOD_US,
            load: 0,
            rt_priority: None,
            cpu_dma_latency_us: None,
            bus_rx_priority: None,
            datagram_bytes: MAX_DATAGRAM,
            round_trips: 5_000,
            rounds: 5,
            cyclictest: Some(PathBuf::from("cyclictest")),
        }
    }
}

/// A refused option.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("bench option `{option}` = {value}: {why}")]
pub struct OptionError {
    /// The option's name.
    pub option: &'static str,
    /// The value as given.
    pub value: String,
    /// What is accepted.
    pub why: String,
}

fn refuse(option: &'static str, value: impl ToString, why: impl Into<String>) -> OptionError {
    OptionError {
        option,
        value: value.to_string(),
        why: why.into(),
    }
}

impl BenchOptions {
    /// Checks the options that do not depend on the system (the loop crate
    /// checks the priority and period against the kernel when it starts).
    pub fn validate(&self) -> Result<(), OptionError> {
        if !(self.duration_s.is_finite() && self.duration_s > 0.0) {
            return Err(refuse(
                "duration_s",
                self.duration_s,
                "must be a positive number of seconds",
            ));
        }
        if self.duration_s > MAX_DURATION_S {
            return Err(refuse(
                "duration_s",
                self.duration_s,
                format!("must be at most {MAX_DURATION_S} s"),
            ));
        }
        if !(1..=1_000_000).contains(&self.period_us) {
            return Err(refuse(
                "period_us",
                self.period_us,
                "must be 1..=1000000 µs",
            ));
        }
        if !(1..=MAX_ROUNDS).contains(&self.rounds) {
            return Err(refuse(
                "rounds",
                self.rounds,
                format!("must be 1..={MAX_ROUNDS}"),
            ));
        }
        if self.wake_round_seconds() * 1e6 < self.period_us as f64 {
            return Err(refuse(
                "duration_s",
                self.duration_s,
                format!(
                    "split over {} rounds is shorter than one period ({} µs): no tick would run",
                    self.rounds, self.period_us
                ),
            ));
        }
        if self.load > MAX_LOAD {
            return Err(refuse("load", self.load, format!("must be 0..={MAX_LOAD}")));
        }
        if let Some(p) = self.rt_priority
            && !(1..=99).contains(&p)
        {
            return Err(refuse("rt_priority", p, "SCHED_FIFO priorities are 1..=99"));
        }
        if let Some(p) = self.bus_rx_priority
            && !(1..=99).contains(&p)
        {
            return Err(refuse(
                "bus_rx_priority",
                p,
                "SCHED_FIFO priorities are 1..=99",
            ));
        }
        if let Some(us) = self.cpu_dma_latency_us
            && i32::try_from(us).is_err()
        {
            return Err(refuse(
                "cpu_dma_latency_us",
                us,
                "must fit the kernel's signed 32-bit value",
            ));
        }
        if self.datagram_bytes > MAX_DATAGRAM {
            return Err(refuse(
                "datagram_bytes",
                self.datagram_bytes,
                format!("must be at most {MAX_DATAGRAM} (the wire's limit)"),
            ));
        }
        if !(self.rounds..=MAX_ROUND_TRIPS).contains(&self.round_trips) {
            return Err(refuse(
                "round_trips",
                self.round_trips,
                format!(
                    "must be {}..={MAX_ROUND_TRIPS} (at least one per round)",
                    self.rounds
                ),
            ));
        }
        Ok(())
    }

    /// Period in ns.
    pub fn period_ns(&self) -> u64 {
        self.period_us.saturating_mul(1_000)
    }

    /// Seconds each wake-latency side runs per round: `duration_s / rounds`,
    /// rounded up to whole seconds when cyclictest runs (its `-D` takes whole
    /// seconds).
    pub fn wake_round_seconds(&self) -> f64 {
        let per_round = self.duration_s / self.rounds.max(1) as f64;
        if self.cyclictest.is_some() {
            per_round.ceil().max(1.0)
        } else {
            per_round
        }
    }

    /// Seconds each wake-latency side runs in all.
    pub fn wake_seconds(&self) -> f64 {
        self.wake_round_seconds() * self.rounds as f64
    }

    /// Ticks our loop runs per round (at least 1).
    pub fn wake_round_ticks(&self) -> u64 {
        ((self.wake_round_seconds() * 1e9) / self.period_ns().max(1) as f64)
            .round()
            .max(1.0) as u64
    }

    /// Round trips of bus round `round` (0-based): `round_trips` split as
    /// evenly as possible, the first rounds taking the remainder.
    pub fn round_trips_in(&self, round: usize) -> u64 {
        let rounds = self.rounds.max(1);
        let base = self.round_trips / rounds;
        let extra = usize::from(round < self.round_trips % rounds);
        (base + extra) as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate() {
        BenchOptions::default().validate().unwrap();
    }

    #[test]
    fn each_bad_value_names_its_option() {
        let cases: Vec<(BenchOptions, &str)> = vec![
            (
                BenchOptions {
                    duration_s: f64::NAN,
                    ..Default::default()
                },
                "duration_s",
            ),
            (
                BenchOptions {
                    duration_s: 0.0001,
                    period_us: 1000,
                    cyclictest: None,
                    ..Default::default()
                },
                "duration_s",
            ),
            (
                BenchOptions {
                    period_us: 0,
                    ..Default::default()
                },
                "period_us",
            ),
            (
                BenchOptions {
                    load: MAX_LOAD + 1,
                    ..Default::default()
                },
                "load",
            ),
            (
                BenchOptions {
                    rt_priority: Some(0),
                    ..Default::default()
                },
                "rt_priority",
            ),
            (
                BenchOptions {
                    datagram_bytes: MAX_DATAGRAM + 1,
                    ..Default::default()
                },
                "datagram_bytes",
            ),
            (
                BenchOptions {
                    round_trips: 0,
                    ..Default::default()
                },
                "round_trips",
            ),
            (
                BenchOptions {
                    round_trips: 3,
                    rounds: 4,
                    ..Default::default()
                },
                "round_trips",
            ),
            (
                BenchOptions {
                    bus_rx_priority: Some(100),
                    ..Default::default()
                },
                "bus_rx_priority",
            ),
            (
                BenchOptions {
                    rounds: 0,
                    ..Default::default()
                },
                "rounds",
            ),
            (
                BenchOptions {
                    cpu_dma_latency_us: Some(u32::MAX),
                    ..Default::default()
                },
                "cpu_dma_latency_us",
            ),
        ];
        for (opts, name) in cases {
            let err = opts.validate().unwrap_err();
            assert_eq!(err.option, name, "{err}");
            assert!(err.to_string().contains(name), "{err}");
        }
    }

    #[test]
    fn cyclictest_rounds_the_wake_duration_up_to_whole_seconds() {
        let mut o = BenchOptions {
            duration_s: 1.2,
            period_us: 500,
            rounds: 1,
            ..Default::default()
        };
        assert_eq!(o.wake_round_seconds(), 2.0);
        assert_eq!(o.wake_round_ticks(), 4_000);
        o.cyclictest = None;
        assert_eq!(o.wake_round_seconds(), 1.2);
        assert_eq!(o.wake_round_ticks(), 2_400);
        o.rounds = 4;
        assert!((o.wake_round_seconds() - 0.3).abs() < 1e-12);
        assert_eq!(o.wake_round_ticks(), 600);
        assert!((o.wake_seconds() - 1.2).abs() < 1e-12);
        o.cyclictest = Some("cyclictest".into());
        assert_eq!(o.wake_seconds(), 4.0, "four whole-second rounds");
    }

    #[test]
    fn round_trips_split_over_rounds_add_up() {
        for (total, rounds) in [(10usize, 3usize), (5, 5), (1000, 7), (3, 1)] {
            let o = BenchOptions {
                round_trips: total,
                rounds,
                ..Default::default()
            };
            o.validate().unwrap();
            let parts: Vec<u64> = (0..rounds).map(|r| o.round_trips_in(r)).collect();
            assert_eq!(parts.iter().sum::<u64>(), total as u64, "{parts:?}");
            let (lo, hi) = (parts.iter().min().unwrap(), parts.iter().max().unwrap());
            assert!(hi - lo <= 1 && *lo >= 1, "{parts:?}");
        }
    }

    #[test]
    fn options_read_from_json_with_defaults_and_reject_unknown_keys() {
        let o: BenchOptions = serde_json::from_str(r#"{"load": 2, "rt_priority": 80}"#).unwrap();
        assert_eq!(o.load, 2);
        assert_eq!(o.rt_priority, Some(80));
        assert_eq!(o.period_us, DEFAULT_PERIOD_US);
        let err = serde_json::from_str::<BenchOptions>(r#"{"loads": 2}"#).unwrap_err();
        assert!(err.to_string().contains("loads"), "{err}");
    }
}
