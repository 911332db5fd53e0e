//! The daemon's TOML configuration: listeners (listen address -> target), rules matched on
//! link, direction, addresses and ports, and timing options.
//!
//! ```toml
//! seed = 7                      # master seed of every rule's RNG streams
//! control = "127.0.0.1:8474"    # HTTP/JSON control API (toxiproxy's port); omit to disable
//!
//! [[links]]
//! name = "bus"
//! listen = "127.0.0.1:9000"     # clients send here ...
//! target = "127.0.0.1:9001"     # ... and netsim forwards to here; replies go back
//!
//! [[rules]]
//! name = "wifi"
//! link = "bus"
//! direction = "both"            # upstream (client -> target), downstream, or both
//! src = "127.0.0.1:*"           # optional address patterns, matched per direction
//! [rules.impairment]
//! loss = { model = "random", p = 0.02 }
//! ```

use crate::config::{ConfigError, DirectionConfig, Impairment, Phase};
use serde::{Deserialize, Serialize};
use std::net::{IpAddr, SocketAddr};

/// Which way a datagram travels through a link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Way {
    /// From a client (sender to the listen address) to the target.
    Upstream,
    /// From the target back to the client.
    Downstream,
}

impl Way {
    /// Name used in seeds, stats and the API.
    pub fn as_str(self) -> &'static str {
        match self {
            Way::Upstream => "upstream",
            Way::Downstream => "downstream",
        }
    }
}

/// The directions a rule applies to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Directions {
    /// Client to target only.
    Upstream,
    /// Target to client only.
    Downstream,
    /// Both, each with its own RNG streams and queue.
    #[default]
    Both,
}

impl Directions {
    /// Whether `way` is covered.
    pub fn covers(self, way: Way) -> bool {
        matches!(
            (self, way),
            (Directions::Both, _)
                | (Directions::Upstream, Way::Upstream)
                | (Directions::Downstream, Way::Downstream)
        )
    }
}

/// An address pattern: `IP:PORT` where either part may be `*`, or just `IP` or `*`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Pattern {
    ip: Option<IpAddr>,
    port: Option<u16>,
}

impl Pattern {
    /// Parses a pattern (`127.0.0.1:9000`, `*:9000`, `127.0.0.1:*`, `[::1]:*`, `10.0.0.1`, `*`).
    pub fn parse(s: &str) -> Result<Self, String> {
        let s = s.trim();
        if s == "*" {
            return Ok(Self {
                ip: None,
                port: None,
            });
        }
        if let Ok(ip) = s.parse::<IpAddr>() {
            return Ok(Self {
                ip: Some(ip),
                port: None,
            });
        }
        let (host, port) = s
            .rsplit_once(':')
            .ok_or_else(|| format!("`{s}` is not IP, IP:PORT, *:PORT or IP:* "))?;
        let host = host.trim_start_matches('[').trim_end_matches(']');
        let ip = if host == "*" {
            None
        } else {
            Some(
                host.parse::<IpAddr>()
                    .map_err(|_| format!("`{host}` in `{s}` is not an IP address"))?,
            )
        };
        let port = if port == "*" {
            None
        } else {
            Some(
                port.parse::<u16>()
                    .map_err(|_| format!("`{port}` in `{s}` is not a port"))?,
            )
        };
        Ok(Self { ip, port })
    }

    /// Whether `addr` matches.
    pub fn matches(&self, addr: SocketAddr) -> bool {
        self.ip.is_none_or(|ip| ip == addr.ip()) && self.port.is_none_or(|p| p == addr.port())
    }
}

/// One rule: where it applies and what it does.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RuleConfig {
    /// Unique name (also seeds the rule's streams).
    pub name: String,
    /// Name of the link (listener) it applies to.
    pub link: String,
    /// Directions it applies to.
    #[serde(default)]
    pub direction: Directions,
    /// Pattern for the datagram's source (upstream: the client; downstream: the target).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub src: Option<String>,
    /// Pattern for the datagram's destination (upstream: the target; downstream: the client).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dst: Option<String>,
    /// Base rule set.
    #[serde(default)]
    pub impairment: Impairment,
    /// Timeline; times count from when the rule was installed.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub timeline: Vec<Phase>,
}

impl RuleConfig {
    /// The per-direction model configuration.
    pub fn direction_config(&self) -> DirectionConfig {
        DirectionConfig {
            impairment: self.impairment.clone(),
            timeline: self.timeline.clone(),
        }
    }

    /// Parsed `src` and `dst` patterns; checks the rule's own values (not the link name).
    pub fn validate(&self, path: &str) -> Result<(Option<Pattern>, Option<Pattern>), ConfigError> {
        if self.name.is_empty() || self.name.contains('/') {
            return Err(ConfigError::new(
                format!("{path}.name"),
                "must be non-empty and contain no `/`",
            ));
        }
        let pat = |key: &str, v: &Option<String>| {
            v.as_deref()
                .map(Pattern::parse)
                .transpose()
                .map_err(|m| ConfigError::new(format!("{path}.{key}"), m))
        };
        let src = pat("src", &self.src)?;
        let dst = pat("dst", &self.dst)?;
        self.direction_config().validate(path)?;
        Ok((src, dst))
    }
}

/// A listener: datagrams to `listen` are forwarded to `target`, replies come back.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkConfig {
    /// Unique name.
    pub name: String,
    /// Address to listen on (port 0 picks a free port).
    pub listen: SocketAddr,
    /// Where to forward to.
    pub target: SocketAddr,
}

fn default_spin_us() -> u64 {
    100
}
fn default_idle_s() -> f64 {
    60.0
}
fn default_max_sessions() -> usize {
    1024
}

/// The whole daemon configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProxyConfig {
    /// Master seed.
    pub seed: u64,
    /// Control API address; `None` disables it.
    #[serde(default)]
    pub control: Option<SocketAddr>,
    /// The release thread busy-waits this long before each deadline, microseconds (0 = never).
    /// Sleeping alone wakes 50-100 us late; spinning the last stretch removes most of that.
    #[serde(default = "default_spin_us")]
    pub spin_us: u64,
    /// A client session (its upstream socket) is closed after this long without traffic, s.
    #[serde(default = "default_idle_s")]
    pub session_idle_s: f64,
    /// At most this many client sessions per link; datagrams of further clients are dropped.
    #[serde(default = "default_max_sessions")]
    pub max_sessions: usize,
    /// Listeners.
    #[serde(default)]
    pub links: Vec<LinkConfig>,
    /// Rules, first match wins; unmatched datagrams pass unimpaired.
    #[serde(default)]
    pub rules: Vec<RuleConfig>,
}

impl ProxyConfig {
    /// Parses and validates TOML text; `origin` (a file name) prefixes every error.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, String> {
        let cfg: ProxyConfig = toml::from_str(text).map_err(|e| format!("{origin}: {e}"))?;
        cfg.validate().map_err(|e| format!("{origin}: {e}"))?;
        Ok(cfg)
    }

    /// Reads, parses and validates a file.
    pub fn load(path: &std::path::Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// Checks names, references and every rule.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if !(self.session_idle_s.is_finite() && self.session_idle_s > 0.0) {
            return Err(ConfigError::new("session_idle_s", "must be finite and > 0"));
        }
        if self.max_sessions == 0 {
            return Err(ConfigError::new("max_sessions", "must be >= 1"));
        }
        let mut names = std::collections::BTreeSet::new();
        for (i, l) in self.links.iter().enumerate() {
            if l.name.is_empty() || !names.insert(l.name.as_str()) {
                return Err(ConfigError::new(
                    format!("links[{i}].name"),
                    format!("`{}` is empty or used twice", l.name),
                ));
            }
            if l.target.port() == 0 {
                return Err(ConfigError::new(
                    format!("links[{i}].target"),
                    "needs a port",
                ));
            }
        }
        let mut rules = std::collections::BTreeSet::new();
        for (i, r) in self.rules.iter().enumerate() {
            let p = format!("rules[{i}]");
            r.validate(&p)?;
            if !rules.insert(r.name.as_str()) {
                return Err(ConfigError::new(
                    format!("{p}.name"),
                    format!("`{}` is used twice", r.name),
                ));
            }
            if !names.contains(r.link.as_str()) {
                return Err(ConfigError::new(
                    format!("{p}.link"),
                    format!("no link named `{}` (links: {:?})", r.link, names),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn patterns_parse_and_match() {
        let a: SocketAddr = "127.0.0.1:9000".parse().unwrap();
        assert!(Pattern::parse("*").unwrap().matches(a));
        assert!(Pattern::parse("127.0.0.1").unwrap().matches(a));
        assert!(Pattern::parse("*:9000").unwrap().matches(a));
        assert!(!Pattern::parse("*:9001").unwrap().matches(a));
        assert!(Pattern::parse("127.0.0.1:*").unwrap().matches(a));
        assert!(!Pattern::parse("[::1]:*").unwrap().matches(a));
        assert!(
            Pattern::parse("localhost:1")
                .unwrap_err()
                .contains("not an IP")
        );
        assert!(
            Pattern::parse("1.2.3.4:x")
                .unwrap_err()
                .contains("not a port")
        );
    }

    #[test]
    fn errors_name_file_and_key() {
        let text = "seed = 1\n[[links]]\nname = 'bus'\nlisten = '127.0.0.1:0'\ntarget = '127.0.0.1:9'\n\
                    [[rules]]\nname = 'r'\nlink = 'nope'\n";
        let e = ProxyConfig::from_toml_str(text, "net.toml").unwrap_err();
        assert!(e.starts_with("net.toml: `rules[0].link`"), "{e}");
        let e = ProxyConfig::from_toml_str("seed = 1\nspeed = 2\n", "net.toml").unwrap_err();
        assert!(e.contains("net.toml") && e.contains("speed"), "{e}");
        let text = "seed = 1\n[[links]]\nname = 'bus'\nlisten = '127.0.0.1:0'\ntarget = '127.0.0.1:9'\n\
                    [[rules]]\nname = 'r'\nlink = 'bus'\nsrc = '1.2.3:4'\n";
        let e = ProxyConfig::from_toml_str(text, "n.toml").unwrap_err();
        assert!(e.contains("`rules[0].src`"), "{e}");
    }
}
