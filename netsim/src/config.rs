//! Configuration types of one impairment rule set, its timeline and a scenario's
//! `[network]` section, with validation that names the offending key.
//!
//! Units are in the key names (`_ms`, `_s`, `_bytes`, `bits_per_s`). Probabilities and
//! correlations are fractions in [0, 1] (netem writes them as percent: netem `1%` is `0.01`
//! here). Every type rejects unknown keys, so a typo is an error, not a silently ignored rule.

use serde::{Deserialize, Serialize};

/// A configuration error: `path` is the dotted key path (`links[0].a_to_b.impairment.loss.p`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`{path}`: {message}")]
pub struct ConfigError {
    /// Dotted path of the offending key.
    pub path: String,
    /// What is wrong with it.
    pub message: String,
}

impl ConfigError {
    /// Builds an error at `path`.
    pub fn new(path: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            path: path.into(),
            message: message.into(),
        }
    }
}

type Result<T> = core::result::Result<T, ConfigError>;

fn check_prob(path: &str, key: &str, v: f64) -> Result<()> {
    if v.is_finite() && (0.0..=1.0).contains(&v) {
        Ok(())
    } else {
        Err(ConfigError::new(
            format!("{path}.{key}"),
            format!("{v} is not a probability in [0, 1] (netem's 5% is 0.05 here)"),
        ))
    }
}

fn check_corr(path: &str, key: &str, v: f64) -> Result<()> {
    if v.is_finite() && (0.0..1.0).contains(&v) {
        Ok(())
    } else {
        Err(ConfigError::new(
            format!("{path}.{key}"),
            format!("{v} is not a correlation in [0, 1)"),
        ))
    }
}

fn check_nonneg(path: &str, key: &str, v: f64) -> Result<()> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(ConfigError::new(
            format!("{path}.{key}"),
            format!("{v} must be finite and >= 0"),
        ))
    }
}

/// Jitter distribution names (netem's `distribution` argument, plus `custom`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DistributionKind {
    /// Uniform on [time - jitter, time + jitter) (netem's default).
    #[default]
    Uniform,
    /// time + jitter * N(0, 1).
    Normal,
    /// netem's Pareto table (heavy right tail).
    Pareto,
    /// netem's Pareto-normal table.
    Paretonormal,
    /// A user table of standardised values in `table`.
    Custom,
}

/// `delay`: netem `delay TIME [JITTER [CORRELATION]] [distribution DIST]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DelayConfig {
    /// Mean (for uniform/normal; the location for pareto) one-way delay, milliseconds.
    pub time_ms: f64,
    /// Jitter sigma, milliseconds (uniform: half-width).
    #[serde(default)]
    pub jitter_ms: f64,
    /// Lag-1 correlation of successive jitter draws on a latent normal (Gaussian copula), in
    /// [0, 1). Unlike netem's, it leaves the delay distribution unchanged.
    #[serde(default)]
    pub correlation: f64,
    /// Jitter distribution.
    #[serde(default)]
    pub distribution: DistributionKind,
    /// For `distribution = "custom"`: standardised values (multiples of `jitter_ms`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub table: Option<Vec<f64>>,
}

/// `loss`: which netem loss model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "lowercase", deny_unknown_fields)]
pub enum LossConfig {
    /// netem `loss random P [C]`: Bernoulli, or correlated with `P(L|L) = C + (1-C) P`,
    /// `P(L|R) = (1-C) P` (marginal loss rate stays P).
    Random {
        /// Loss probability.
        p: f64,
        /// Correlation C in [0, 1).
        #[serde(default)]
        correlation: f64,
    },
    /// netem `loss gemodel p [r [1-h [1-k]]]`: Gilbert-Elliott. Good->Bad with `p`, Bad->Good
    /// with `r`; a packet is lost with `1-h` in Bad and `1-k` in Good.
    Gemodel {
        /// P(Good -> Bad).
        p: f64,
        /// P(Bad -> Good); netem's default `1 - p`.
        #[serde(default)]
        r: Option<f64>,
        /// Loss probability in Bad; netem's default 1.
        #[serde(default)]
        one_minus_h: Option<f64>,
        /// Loss probability in Good; netem's default 0.
        #[serde(default)]
        one_minus_k: Option<f64>,
    },
    /// netem `loss state p13 [p31 [p32 [p23 [p14]]]]`: the 4-state Markov model of Salsano et
    /// al. State 1 = delivered in a gap, 2 = delivered in a burst, 3 = lost in a burst,
    /// 4 = isolated loss.
    State {
        /// P(1 -> 3).
        p13: f64,
        /// P(3 -> 1); netem's default `1 - p13`.
        #[serde(default)]
        p31: Option<f64>,
        /// P(3 -> 2); netem's default 0.
        #[serde(default)]
        p32: Option<f64>,
        /// P(2 -> 3); netem's default 1.
        #[serde(default)]
        p23: Option<f64>,
        /// P(1 -> 4); netem's default 0.
        #[serde(default)]
        p14: Option<f64>,
    },
}

/// A correlated chance (duplicate, corrupt): netem `duplicate P [C]`, `corrupt P [C]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChanceConfig {
    /// Probability per packet.
    pub p: f64,
    /// Correlation C in [0, 1) (same two-state chain as correlated loss).
    #[serde(default)]
    pub correlation: f64,
}

/// `reorder`: netem `reorder P [C] gap G` (needs a delay to have any effect).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReorderConfig {
    /// Probability that an eligible packet is sent at once instead of delayed.
    pub p: f64,
    /// Correlation C in [0, 1).
    #[serde(default)]
    pub correlation: f64,
    /// netem's gap: after a reordered packet the next `gap - 1` packets are delayed normally;
    /// from the `gap`-th on each is reordered with probability `p`. Default 1 (every packet
    /// is eligible), as iproute2 sets it.
    #[serde(default = "one")]
    pub gap: u32,
}

fn one() -> u32 {
    1
}

/// `rate`: netem `rate RATE [PACKETOVERHEAD [CELLSIZE [CELLOVERHEAD]]]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RateConfig {
    /// Link rate, bits per second.
    pub bits_per_s: f64,
    /// Bytes added to (or, negative, removed from) each packet's length for the rate.
    #[serde(default)]
    pub packet_overhead_bytes: i32,
    /// If set, the length is rounded up to whole cells of this size (ATM-like links).
    #[serde(default)]
    pub cell_size_bytes: Option<u32>,
    /// Bytes added per cell.
    #[serde(default)]
    pub cell_overhead_bytes: i32,
}

/// netem's default queue limit, packets.
pub const DEFAULT_LIMIT: u32 = 1000;

/// One rule set: what happens to each datagram (netem's argument list as a table).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Impairment {
    /// Delay and jitter.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub delay: Option<DelayConfig>,
    /// Loss model.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss: Option<LossConfig>,
    /// Duplication.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duplicate: Option<ChanceConfig>,
    /// Corruption: one random bit of the datagram flipped.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub corrupt: Option<ChanceConfig>,
    /// Reordering.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reorder: Option<ReorderConfig>,
    /// Rate limit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate: Option<RateConfig>,
    /// Queue limit: packets held (delayed or waiting for the rate) at once; more are dropped.
    /// Default 1000, as netem's `limit`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limit: Option<u32>,
}

impl Impairment {
    /// Checks every value; `path` prefixes error paths.
    pub fn validate(&self, path: &str) -> Result<()> {
        if let Some(d) = &self.delay {
            let p = format!("{path}.delay");
            check_nonneg(&p, "time_ms", d.time_ms)?;
            check_nonneg(&p, "jitter_ms", d.jitter_ms)?;
            check_corr(&p, "correlation", d.correlation)?;
            match (d.distribution, &d.table) {
                (DistributionKind::Custom, None) => {
                    return Err(ConfigError::new(
                        format!("{p}.table"),
                        "distribution = \"custom\" needs a `table` of standardised values",
                    ));
                }
                (DistributionKind::Custom, Some(t)) => {
                    if t.is_empty() {
                        return Err(ConfigError::new(format!("{p}.table"), "the table is empty"));
                    }
                    if let Some(i) = t.iter().position(|v| !v.is_finite()) {
                        return Err(ConfigError::new(
                            format!("{p}.table[{i}]"),
                            "value is not finite",
                        ));
                    }
                }
                (_, Some(_)) => {
                    return Err(ConfigError::new(
                        format!("{p}.table"),
                        "`table` is only used with distribution = \"custom\"",
                    ));
                }
                (_, None) => {}
            }
        }
        if let Some(l) = &self.loss {
            let p = format!("{path}.loss");
            match l {
                LossConfig::Random { p: pr, correlation } => {
                    check_prob(&p, "p", *pr)?;
                    check_corr(&p, "correlation", *correlation)?;
                }
                LossConfig::Gemodel {
                    p: pg,
                    r,
                    one_minus_h,
                    one_minus_k,
                } => {
                    check_prob(&p, "p", *pg)?;
                    for (k, v) in [
                        ("r", r),
                        ("one_minus_h", one_minus_h),
                        ("one_minus_k", one_minus_k),
                    ] {
                        if let Some(v) = v {
                            check_prob(&p, k, *v)?;
                        }
                    }
                }
                LossConfig::State {
                    p13,
                    p31,
                    p32,
                    p23,
                    p14,
                } => {
                    check_prob(&p, "p13", *p13)?;
                    for (k, v) in [("p31", p31), ("p32", p32), ("p23", p23), ("p14", p14)] {
                        if let Some(v) = v {
                            check_prob(&p, k, *v)?;
                        }
                    }
                    let (p13v, p14v) = (*p13, p14.unwrap_or(0.0));
                    if p13v + p14v > 1.0 {
                        return Err(ConfigError::new(
                            format!("{p}.p14"),
                            format!("p13 + p14 = {} exceeds 1 (both leave state 1)", p13v + p14v),
                        ));
                    }
                    let (p31v, p32v) = (p31.unwrap_or(1.0 - p13v), p32.unwrap_or(0.0));
                    if p31v + p32v > 1.0 {
                        return Err(ConfigError::new(
                            format!("{p}.p32"),
                            format!("p31 + p32 = {} exceeds 1 (both leave state 3)", p31v + p32v),
                        ));
                    }
                }
            }
        }
        for (key, c) in [("duplicate", &self.duplicate), ("corrupt", &self.corrupt)] {
            if let Some(c) = c {
                let p = format!("{path}.{key}");
                check_prob(&p, "p", c.p)?;
                check_corr(&p, "correlation", c.correlation)?;
            }
        }
        if let Some(r) = &self.reorder {
            let p = format!("{path}.reorder");
            check_prob(&p, "p", r.p)?;
            check_corr(&p, "correlation", r.correlation)?;
            if r.gap == 0 {
                return Err(ConfigError::new(format!("{p}.gap"), "gap must be >= 1"));
            }
            if self.delay.as_ref().is_none_or(|d| d.time_ms <= 0.0) {
                return Err(ConfigError::new(
                    p,
                    "reordering sends some packets ahead of delayed ones: it needs a `delay` \
                     with time_ms > 0 (as netem does)",
                ));
            }
        }
        if let Some(r) = &self.rate {
            let p = format!("{path}.rate");
            if !(r.bits_per_s.is_finite() && r.bits_per_s > 0.0) {
                return Err(ConfigError::new(
                    format!("{p}.bits_per_s"),
                    format!("{} must be finite and > 0", r.bits_per_s),
                ));
            }
            if r.cell_size_bytes == Some(0) {
                return Err(ConfigError::new(
                    format!("{p}.cell_size_bytes"),
                    "must be > 0",
                ));
            }
        }
        if self.limit == Some(0) {
            return Err(ConfigError::new(
                format!("{path}.limit"),
                "must be >= 1 packet",
            ));
        }
        Ok(())
    }
}

/// A Bernoulli loss that moves linearly from `from` to `to` over a phase's duration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LossRamp {
    /// Loss probability at the phase start.
    pub from: f64,
    /// Loss probability at the phase end.
    pub to: f64,
}

/// One timeline entry. Exactly one of `partition`, `impairment`, `loss_ramp` is given.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Phase {
    /// Start, seconds after the model's epoch (scenario start, or when the rule was installed).
    pub at_s: f64,
    /// Length in seconds; omitted means until the end of time.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration_s: Option<f64>,
    /// Drop every datagram sent inside the window.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub partition: bool,
    /// Replace the base rule set inside the window (a delay step, a lossier link, ...).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub impairment: Option<Impairment>,
    /// Keep the base rule set but replace its loss with a linear Bernoulli ramp.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss_ramp: Option<LossRamp>,
}

/// One direction of a link: a base rule set and a timeline of changes.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DirectionConfig {
    /// Rules in force outside every timeline phase.
    #[serde(default)]
    pub impairment: Impairment,
    /// Phases; where several are active, the one that started last wins.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub timeline: Vec<Phase>,
}

impl DirectionConfig {
    /// Checks the base rules and every phase.
    pub fn validate(&self, path: &str) -> Result<()> {
        self.impairment.validate(&format!("{path}.impairment"))?;
        for (i, ph) in self.timeline.iter().enumerate() {
            let p = format!("{path}.timeline[{i}]");
            check_nonneg(&p, "at_s", ph.at_s)?;
            if let Some(d) = ph.duration_s
                && !(d.is_finite() && d > 0.0)
            {
                return Err(ConfigError::new(
                    format!("{p}.duration_s"),
                    "must be finite and > 0",
                ));
            }
            let n = usize::from(ph.partition)
                + usize::from(ph.impairment.is_some())
                + usize::from(ph.loss_ramp.is_some());
            if n != 1 {
                return Err(ConfigError::new(
                    p,
                    "give exactly one of `partition = true`, `impairment`, `loss_ramp`",
                ));
            }
            if let Some(imp) = &ph.impairment {
                imp.validate(&format!("{p}.impairment"))?;
            }
            if let Some(r) = &ph.loss_ramp {
                check_prob(&format!("{p}.loss_ramp"), "from", r.from)?;
                check_prob(&format!("{p}.loss_ramp"), "to", r.to)?;
                if ph.duration_s.is_none() {
                    return Err(ConfigError::new(
                        format!("{p}.duration_s"),
                        "a loss_ramp needs a duration to ramp over",
                    ));
                }
            }
        }
        Ok(())
    }
}

/// One link of a scenario between two named endpoints, impaired per direction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkConfig {
    /// Unique link name (also seeds the link's RNG streams).
    pub name: String,
    /// First endpoint (a process name in the scenario, e.g. "robot1").
    pub a: String,
    /// Second endpoint.
    pub b: String,
    /// Rules for both directions (each direction gets its own streams and queue).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub both: Option<DirectionConfig>,
    /// Rules for datagrams from `a` to `b`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub a_to_b: Option<DirectionConfig>,
    /// Rules for datagrams from `b` to `a`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub b_to_a: Option<DirectionConfig>,
}

/// A scenario's `[network]` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetworkConfig {
    /// Master seed; each link, direction and impairment draws from its own stream of it.
    pub seed: u64,
    /// Impaired links; endpoint pairs without a link are perfect.
    #[serde(default)]
    pub links: Vec<LinkConfig>,
}

impl NetworkConfig {
    /// Parses a `[network]` table from TOML text (the section's content, or a whole scenario
    /// whose `network` table is then used). Errors name the key and the position.
    pub fn from_toml_str(text: &str) -> core::result::Result<Self, String> {
        #[derive(Deserialize)]
        struct Wrapper {
            network: NetworkConfig,
        }
        let parsed: NetworkConfig = match toml::from_str::<toml::Table>(text) {
            Ok(t) if t.contains_key("network") => toml::from_str::<Wrapper>(text)
                .map(|w| w.network)
                .map_err(|e| e.to_string())?,
            Ok(_) => toml::from_str::<NetworkConfig>(text).map_err(|e| e.to_string())?,
            Err(e) => return Err(e.to_string()),
        };
        parsed
            .validate()
            .map_err(|e| format!("`network.{}`: {}", e.path, e.message))?;
        Ok(parsed)
    }

    /// Checks names and every direction's rules.
    pub fn validate(&self) -> Result<()> {
        let mut names = std::collections::BTreeSet::new();
        for (i, l) in self.links.iter().enumerate() {
            let p = format!("links[{i}]");
            if l.name.is_empty() {
                return Err(ConfigError::new(format!("{p}.name"), "must not be empty"));
            }
            if !names.insert(l.name.as_str()) {
                return Err(ConfigError::new(
                    format!("{p}.name"),
                    format!("link name `{}` is used twice", l.name),
                ));
            }
            if l.a == l.b {
                return Err(ConfigError::new(
                    format!("{p}.b"),
                    "a link joins two different endpoints",
                ));
            }
            if l.both.is_some() && (l.a_to_b.is_some() || l.b_to_a.is_some()) {
                return Err(ConfigError::new(
                    format!("{p}.both"),
                    "give either `both` or `a_to_b`/`b_to_a`, not both",
                ));
            }
            for (k, d) in [
                ("both", &l.both),
                ("a_to_b", &l.a_to_b),
                ("b_to_a", &l.b_to_a),
            ] {
                if let Some(d) = d {
                    d.validate(&format!("{p}.{k}"))?;
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_a_full_network_section() {
        let text = r#"
[network]
seed = 7
[[network.links]]
name = "wifi"
a = "robot1"
b = "robot2"
[network.links.both.impairment]
delay = { time_ms = 5.0, jitter_ms = 2.0, correlation = 0.25, distribution = "normal" }
loss = { model = "gemodel", p = 0.01, r = 0.3 }
[[network.links.both.timeline]]
at_s = 10.0
duration_s = 2.0
partition = true
"#;
        let n = NetworkConfig::from_toml_str(text).unwrap();
        assert_eq!(n.seed, 7);
        let both = n.links[0].both.as_ref().unwrap();
        assert_eq!(
            both.impairment.loss,
            Some(LossConfig::Gemodel {
                p: 0.01,
                r: Some(0.3),
                one_minus_h: None,
                one_minus_k: None
            })
        );
        assert!(both.timeline[0].partition);
    }

    #[test]
    fn unknown_keys_and_bad_values_are_named() {
        let typo =
            "seed = 1\n[[links]]\nname='x'\na='p'\nb='q'\n[links.both.impairment]\nlos = {}\n";
        let e = NetworkConfig::from_toml_str(typo).unwrap_err();
        assert!(e.contains("los"), "{e}");
        let bad = "seed = 1\n[[links]]\nname='x'\na='p'\nb='q'\n[links.a_to_b.impairment]\n\
                   loss = { model = 'random', p = 1.5 }\n";
        let e = NetworkConfig::from_toml_str(bad).unwrap_err();
        assert!(
            e.contains("network.links[0].a_to_b.impairment.loss.p"),
            "{e}"
        );
        let bad_model = "seed = 1\n[[links]]\nname='x'\na='p'\nb='q'\n[links.a_to_b.impairment]\n\
                         loss = { model = 'bursty', p = 0.5 }\n";
        let e = NetworkConfig::from_toml_str(bad_model).unwrap_err();
        assert!(e.contains("bursty"), "{e}");
    }

    #[test]
    fn validation_catches_inconsistent_rules() {
        let mut imp = Impairment {
            reorder: Some(ReorderConfig {
                p: 0.1,
                correlation: 0.0,
                gap: 1,
            }),
            ..Impairment::default()
        };
        assert!(
            imp.validate("r")
                .unwrap_err()
                .message
                .contains("needs a `delay`")
        );
        imp.delay = Some(DelayConfig {
            time_ms: 1.0,
            jitter_ms: 0.0,
            correlation: 0.0,
            distribution: DistributionKind::Custom,
            table: None,
        });
        assert_eq!(imp.validate("r").unwrap_err().path, "r.delay.table");
        let dir = DirectionConfig {
            impairment: Impairment::default(),
            timeline: vec![Phase {
                at_s: 1.0,
                duration_s: None,
                partition: true,
                impairment: None,
                loss_ramp: Some(LossRamp { from: 0.0, to: 0.5 }),
            }],
        };
        assert!(
            dir.validate("d")
                .unwrap_err()
                .message
                .contains("exactly one")
        );
        let state = Impairment {
            loss: Some(LossConfig::State {
                p13: 0.6,
                p31: None,
                p32: None,
                p23: None,
                p14: Some(0.5),
            }),
            ..Impairment::default()
        };
        assert_eq!(state.validate("s").unwrap_err().path, "s.loss.p14");
    }
}
