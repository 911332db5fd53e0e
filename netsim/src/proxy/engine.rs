//! The proxy's state without IO: links, ordered rules with one [`Pipe`] per covered
//! direction, counters, and the control operations (list, add, update, remove, stats).
//!
//! The IO shell passes time in and owns sockets; `T` is its routing tag. The first rule
//! whose link, direction and patterns match a datagram handles it; datagrams no rule matches
//! pass at once, unimpaired (and are counted).

use super::config::{LinkConfig, Pattern, RuleConfig, Way};
use crate::config::ConfigError;
use crate::network::hex;
use crate::pipe::{Delivery, Pipe};
use crate::stats::{CountersSummary, DelayHistogram, HistogramSummary};
use serde::Serialize;
use std::net::SocketAddr;

/// What to do with a submitted datagram.
#[derive(Debug)]
pub enum Submitted<T> {
    /// No rule matched: send it now, unchanged.
    Forward(Vec<u8>, T),
    /// A rule took it (queued or dropped); `next_release_ns` is the engine's earliest release.
    Handled {
        /// Index of the rule.
        rule: usize,
        /// Earliest release time over all rules after this submit.
        next_release_ns: Option<u64>,
    },
}

/// A control-API error: HTTP status and message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ApiError {
    /// HTTP status code.
    pub status: u16,
    /// Human-readable message.
    pub message: String,
}

impl ApiError {
    fn new(status: u16, message: impl Into<String>) -> Self {
        Self {
            status,
            message: message.into(),
        }
    }
}

impl From<ConfigError> for ApiError {
    fn from(e: ConfigError) -> Self {
        ApiError::new(400, e.to_string())
    }
}

#[derive(Debug, Default)]
struct SendCounters {
    sent: u64,
    send_errors: u64,
    lateness: DelayHistogram,
}

struct Rule<T> {
    config: RuleConfig,
    link: usize,
    src: Option<Pattern>,
    dst: Option<Pattern>,
    pipes: [Option<Pipe<T>>; 2],
    send: [SendCounters; 2],
}

/// Per-link counters.
#[derive(Debug, Clone, Default, Serialize)]
pub struct LinkCounters {
    /// Datagrams received from clients.
    pub upstream_in: u64,
    /// Datagrams received from the target.
    pub downstream_in: u64,
    /// Datagrams no rule matched (forwarded unimpaired).
    pub unmatched: u64,
    /// Datagrams dropped because `max_sessions` clients were already active.
    pub sessions_refused: u64,
    /// Client sessions open now.
    pub sessions: u64,
}

struct Link {
    config: LinkConfig,
    bound: SocketAddr,
    counters: LinkCounters,
}

/// Statistics of one direction of one rule.
#[derive(Debug, Clone, Serialize)]
pub struct WayStats {
    /// Model counters (in, out, drops, duplicates, reorders, corruptions, scheduled delay).
    #[serde(flatten)]
    pub model: CountersSummary,
    /// Copies handed to the socket.
    pub sent: u64,
    /// Copies the socket refused.
    pub send_errors: u64,
    /// Actual send time minus scheduled release (timer accuracy).
    pub lateness: HistogramSummary,
    /// Copies waiting.
    pub queued: usize,
    /// Hex BLAKE3 hash of the decision log.
    pub log_hash: String,
}

/// Statistics of one rule.
#[derive(Debug, Clone, Serialize)]
pub struct RuleStats {
    /// Rule name.
    pub name: String,
    /// Link name.
    pub link: String,
    /// Upstream statistics, if the rule covers it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub upstream: Option<WayStats>,
    /// Downstream statistics, if the rule covers it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub downstream: Option<WayStats>,
}

/// A listener as the API shows it.
#[derive(Debug, Clone, Serialize)]
pub struct LinkView {
    /// Name.
    pub name: String,
    /// Bound listen address.
    pub listen: SocketAddr,
    /// Target.
    pub target: SocketAddr,
    /// Counters.
    pub counters: LinkCounters,
}

/// The proxy's IO-free state.
pub struct Engine<T> {
    seed: u64,
    links: Vec<Link>,
    rules: Vec<Rule<T>>,
}

impl<T: Clone> Engine<T> {
    /// An engine with links (and their bound addresses) and no rules.
    pub fn new(seed: u64, links: Vec<(LinkConfig, SocketAddr)>) -> Self {
        Self {
            seed,
            links: links
                .into_iter()
                .map(|(config, bound)| Link {
                    config,
                    bound,
                    counters: LinkCounters::default(),
                })
                .collect(),
            rules: Vec::new(),
        }
    }

    /// Index of the link named `name`.
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.config.name == name)
    }

    /// Mutable counters of link `i` (the IO shell counts sessions there).
    pub fn link_counters_mut(&mut self, i: usize) -> Option<&mut LinkCounters> {
        self.links.get_mut(i).map(|l| &mut l.counters)
    }

    fn build(&self, rule: RuleConfig, path: &str, now_ns: u64) -> Result<Rule<T>, ApiError> {
        let (src, dst) = rule.validate(path)?;
        let link = self.link_index(&rule.link).ok_or_else(|| {
            ApiError::new(400, format!("`{path}.link`: no link named `{}`", rule.link))
        })?;
        let dc = rule.direction_config();
        let mut pipes = [None, None];
        for (k, way) in [Way::Upstream, Way::Downstream].into_iter().enumerate() {
            if rule.direction.covers(way) {
                pipes[k] = Some(Pipe::new(&dc, self.seed, &rule.name, way.as_str(), now_ns)?);
            }
        }
        Ok(Rule {
            config: rule,
            link,
            src,
            dst,
            pipes,
            send: Default::default(),
        })
    }

    /// Adds a rule at the end of the list (matched after the existing ones). Its timeline
    /// counts from `now_ns`.
    pub fn add(&mut self, rule: RuleConfig, now_ns: u64) -> Result<(), ApiError> {
        if self.rules.iter().any(|r| r.config.name == rule.name) {
            return Err(ApiError::new(
                409,
                format!("rule `{}` already exists", rule.name),
            ));
        }
        let built = self.build(rule, "rule", now_ns)?;
        self.rules.push(built);
        Ok(())
    }

    /// Replaces rule `name`, keeping its place, RNG streams, queues and counters where its
    /// link and directions stay; copies queued in a direction it no longer covers are
    /// returned for immediate sending. The new timeline counts from `now_ns`.
    pub fn update(
        &mut self,
        name: &str,
        rule: RuleConfig,
        now_ns: u64,
    ) -> Result<Vec<Delivery<T>>, ApiError> {
        let i = self.position(name)?;
        if rule.name != name {
            return Err(ApiError::new(
                400,
                format!(
                    "`rule.name`: `{}` differs from the rule being updated, `{name}`",
                    rule.name
                ),
            ));
        }
        let fresh = self.build(rule, "rule", now_ns)?;
        let old = &mut self.rules[i];
        let mut flushed = Vec::new();
        if old.link != fresh.link {
            for p in old.pipes.iter_mut().flatten() {
                flushed.extend(p.drain());
            }
            self.rules[i] = fresh;
            return Ok(flushed);
        }
        let dc = fresh.config.direction_config();
        let mut fresh_pipes = fresh.pipes;
        for (k, way) in [Way::Upstream, Way::Downstream].into_iter().enumerate() {
            match (&mut old.pipes[k], fresh_pipes[k].take()) {
                (Some(p), Some(_)) => p.model_mut().set_config(&dc, way.as_str(), now_ns)?,
                (slot @ None, Some(newp)) => *slot = Some(newp),
                (slot @ Some(_), None) => {
                    if let Some(mut p) = slot.take() {
                        flushed.extend(p.drain());
                    }
                }
                (None, None) => {}
            }
        }
        old.config = fresh.config;
        old.src = fresh.src;
        old.dst = fresh.dst;
        Ok(flushed)
    }

    /// Removes rule `name`; its queued copies are returned for immediate sending.
    pub fn remove(&mut self, name: &str) -> Result<Vec<Delivery<T>>, ApiError> {
        let i = self.position(name)?;
        let mut r = self.rules.remove(i);
        Ok(r.pipes
            .iter_mut()
            .flatten()
            .flat_map(|p| p.drain())
            .collect())
    }

    fn position(&self, name: &str) -> Result<usize, ApiError> {
        self.rules
            .iter()
            .position(|r| r.config.name == name)
            .ok_or_else(|| ApiError::new(404, format!("no rule named `{name}`")))
    }

    /// The configuration of every rule, in match order.
    pub fn rules(&self) -> Vec<RuleConfig> {
        self.rules.iter().map(|r| r.config.clone()).collect()
    }

    /// The configuration of rule `name`.
    pub fn rule(&self, name: &str) -> Result<RuleConfig, ApiError> {
        Ok(self.rules[self.position(name)?].config.clone())
    }

    /// The links.
    pub fn links(&self) -> Vec<LinkView> {
        self.links
            .iter()
            .map(|l| LinkView {
                name: l.config.name.clone(),
                listen: l.bound,
                target: l.config.target,
                counters: l.counters.clone(),
            })
            .collect()
    }

    /// Submits a datagram received on link `link` travelling `way` from `src` to `dst`.
    #[allow(clippy::too_many_arguments)]
    pub fn submit(
        &mut self,
        now_ns: u64,
        link: usize,
        way: Way,
        src: SocketAddr,
        dst: SocketAddr,
        payload: Vec<u8>,
        tag: T,
    ) -> Submitted<T> {
        if let Some(l) = self.links.get_mut(link) {
            match way {
                Way::Upstream => l.counters.upstream_in += 1,
                Way::Downstream => l.counters.downstream_in += 1,
            }
        }
        let k = way as usize;
        let found = self.rules.iter().position(|r| {
            r.link == link
                && r.pipes[k].is_some()
                && r.src.is_none_or(|p| p.matches(src))
                && r.dst.is_none_or(|p| p.matches(dst))
        });
        let Some(i) = found else {
            if let Some(l) = self.links.get_mut(link) {
                l.counters.unmatched += 1;
            }
            return Submitted::Forward(payload, tag);
        };
        if let Some(p) = self.rules[i].pipes[k].as_mut() {
            p.submit(now_ns, payload, tag);
        }
        Submitted::Handled {
            rule: i,
            next_release_ns: self.next_release_ns(),
        }
    }

    /// Appends every copy due at `now_ns` to `out` as (rule, way, delivery).
    pub fn poll_due(&mut self, now_ns: u64, out: &mut Vec<(usize, Way, Delivery<T>)>) {
        for (i, r) in self.rules.iter_mut().enumerate() {
            for (k, way) in [Way::Upstream, Way::Downstream].into_iter().enumerate() {
                if let Some(p) = r.pipes[k].as_mut() {
                    while let Some(d) = p.poll(now_ns) {
                        out.push((i, way, d));
                    }
                }
            }
        }
    }

    /// Earliest release time of any queued copy.
    pub fn next_release_ns(&self) -> Option<u64> {
        self.rules
            .iter()
            .flat_map(|r| r.pipes.iter().flatten().filter_map(Pipe::next_release_ns))
            .min()
    }

    /// Records the outcome of sending a copy of rule `rule`: `lateness_ns` after its release.
    pub fn record_send(&mut self, rule: usize, way: Way, lateness_ns: u64, ok: bool) {
        if let Some(r) = self.rules.get_mut(rule) {
            let s = &mut r.send[way as usize];
            if ok {
                s.sent += 1;
                s.lateness.record(lateness_ns);
            } else {
                s.send_errors += 1;
            }
        }
    }

    /// Statistics of every rule.
    pub fn stats(&self) -> Vec<RuleStats> {
        self.rules.iter().map(|r| self.rule_stats(r)).collect()
    }

    /// Statistics of rule `name`.
    pub fn stats_of(&self, name: &str) -> Result<RuleStats, ApiError> {
        Ok(self.rule_stats(&self.rules[self.position(name)?]))
    }

    fn rule_stats(&self, r: &Rule<T>) -> RuleStats {
        let way = |k: usize| {
            r.pipes[k].as_ref().map(|p| WayStats {
                model: p.model().counters().summary(),
                sent: r.send[k].sent,
                send_errors: r.send[k].send_errors,
                lateness: r.send[k].lateness.summary(),
                queued: p.queued(),
                log_hash: hex(&p.model().log_hash()),
            })
        };
        RuleStats {
            name: r.config.name.clone(),
            link: self
                .links
                .get(r.link)
                .map(|l| l.config.name.clone())
                .unwrap_or_default(),
            upstream: way(0),
            downstream: way(1),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Impairment;
    use crate::proxy::config::Directions;

    fn engine() -> Engine<u8> {
        let l = LinkConfig {
            name: "bus".into(),
            listen: "127.0.0.1:0".parse().unwrap(),
            target: "127.0.0.1:9".parse().unwrap(),
        };
        Engine::new(1, vec![(l, "127.0.0.1:5000".parse().unwrap())])
    }

    fn rule(name: &str, toml_imp: &str, dir: Directions, src: Option<&str>) -> RuleConfig {
        RuleConfig {
            name: name.into(),
            link: "bus".into(),
            direction: dir,
            src: src.map(String::from),
            dst: None,
            impairment: toml::from_str::<Impairment>(toml_imp).unwrap(),
            timeline: vec![],
        }
    }

    #[test]
    fn first_matching_rule_wins_and_unmatched_pass() {
        let mut e = engine();
        let c1: SocketAddr = "127.0.0.1:1111".parse().unwrap();
        let c2: SocketAddr = "127.0.0.1:2222".parse().unwrap();
        let t: SocketAddr = "127.0.0.1:9".parse().unwrap();
        e.add(
            rule(
                "drop-c1",
                "loss = { model = 'random', p = 1.0 }",
                Directions::Upstream,
                Some("*:1111"),
            ),
            0,
        )
        .unwrap();
        e.add(
            rule("slow", "delay = { time_ms = 10.0 }", Directions::Both, None),
            0,
        )
        .unwrap();
        assert!(matches!(
            e.submit(0, 0, Way::Upstream, c1, t, vec![1], 1),
            Submitted::Handled { rule: 0, .. }
        ));
        assert!(matches!(
            e.submit(0, 0, Way::Upstream, c2, t, vec![2], 2),
            Submitted::Handled {
                rule: 1,
                next_release_ns: Some(10_000_000)
            }
        ));
        // Downstream from the target to c1: rule 0 covers only upstream, so rule 1 takes it.
        assert!(matches!(
            e.submit(0, 0, Way::Downstream, t, c1, vec![3], 3),
            Submitted::Handled { rule: 1, .. }
        ));
        e.remove("slow")
            .unwrap()
            .iter()
            .for_each(|d| assert!(d.tag == 2 || d.tag == 3));
        assert!(matches!(
            e.submit(0, 0, Way::Upstream, c2, t, vec![4], 4),
            Submitted::Forward(_, 4)
        ));
        let s = e.stats_of("drop-c1").unwrap();
        assert_eq!(s.upstream.unwrap().model.dropped_loss, 1);
        assert_eq!(e.links()[0].counters.unmatched, 1);
    }

    #[test]
    fn control_errors_carry_status_and_field() {
        let mut e = engine();
        e.add(rule("a", "", Directions::Both, None), 0).unwrap();
        assert_eq!(
            e.add(rule("a", "", Directions::Both, None), 0)
                .unwrap_err()
                .status,
            409
        );
        assert_eq!(e.remove("zz").unwrap_err().status, 404);
        let bad = rule(
            "b",
            "loss = { model = 'random', p = 2.0 }",
            Directions::Both,
            None,
        );
        let err = e.add(bad, 0).unwrap_err();
        assert_eq!(err.status, 400);
        assert!(
            err.message.contains("rule.impairment.loss.p"),
            "{}",
            err.message
        );
        let mut other_link = rule("c", "", Directions::Both, None);
        other_link.link = "nope".into();
        assert!(
            e.add(other_link, 0)
                .unwrap_err()
                .message
                .contains("no link named")
        );
        assert!(
            e.update("a", rule("x", "", Directions::Both, None), 0)
                .unwrap_err()
                .message
                .contains("differs")
        );
    }

    #[test]
    fn update_keeps_queue_and_changes_rules() {
        let mut e = engine();
        let c: SocketAddr = "127.0.0.1:1111".parse().unwrap();
        let t: SocketAddr = "127.0.0.1:9".parse().unwrap();
        e.add(
            rule("r", "delay = { time_ms = 100.0 }", Directions::Both, None),
            0,
        )
        .unwrap();
        e.submit(0, 0, Way::Upstream, c, t, vec![1], 1);
        let flushed = e
            .update(
                "r",
                rule("r", "delay = { time_ms = 1.0 }", Directions::Upstream, None),
                0,
            )
            .unwrap();
        assert!(flushed.is_empty());
        e.submit(0, 0, Way::Upstream, c, t, vec![2], 2);
        let mut out = Vec::new();
        e.poll_due(1_000_000, &mut out);
        assert_eq!(
            out.iter().map(|(_, _, d)| d.tag).collect::<Vec<_>>(),
            vec![2]
        );
        e.poll_due(100_000_000, &mut out);
        assert_eq!(
            out.len(),
            2,
            "the packet queued before the update is still delivered"
        );
        assert!(matches!(
            e.submit(0, 0, Way::Downstream, t, c, vec![3], 3),
            Submitted::Forward(..)
        ));
    }
}
