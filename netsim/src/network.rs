//! A scenario's whole network: every configured link, both directions, one seed.
//!
//! `palanquin sim` builds a [`Network`] from the scenario's `[network]` section, asks
//! [`Network::route`] for the link between two endpoints, submits each datagram there and
//! polls the network at each simulation step. Endpoint pairs without a configured link have
//! no route: the simulator delivers those datagrams directly.
//!
//! ```
//! use palanquin_netsim::{Network, NetworkConfig};
//! let cfg = NetworkConfig::from_toml_str(
//!     r#"
//! [network]
//! seed = 1
//! [[network.links]]
//! name = "bus-1-2"
//! a = "robot1"
//! b = "robot2"
//! [network.links.a_to_b.impairment]
//! delay = { time_ms = 10.0 }
//! "#,
//! )
//! .unwrap();
//! let mut net: Network<&str> = Network::new(&cfg, 0).unwrap();
//! let route = net.route("robot1", "robot2").unwrap();
//! net.submit(route, 0, b"plan".to_vec(), "robot2");
//! assert!(net.poll(9_999_999).is_none(), "not due before 10 ms");
//! let (_, d) = net.poll(10_000_000).unwrap();
//! assert_eq!((d.tag, d.payload.as_slice()), ("robot2", &b"plan"[..]));
//! assert!(net.route("robot1", "robot3").is_none(), "no link: deliver directly");
//! ```

use crate::config::{ConfigError, DirectionConfig, NetworkConfig};
use crate::model::Decision;
use crate::pipe::{Delivery, Pipe};
use crate::stats::CountersSummary;
use serde::Serialize;

/// Direction along a link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LinkDir {
    /// From endpoint `a` to endpoint `b`.
    AToB,
    /// From `b` to `a`.
    BToA,
}

impl LinkDir {
    /// The name used in seeds and reports.
    pub fn as_str(self) -> &'static str {
        match self {
            LinkDir::AToB => "a_to_b",
            LinkDir::BToA => "b_to_a",
        }
    }
}

/// A link and direction to submit to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Route {
    /// Index of the link in configuration order.
    pub link: usize,
    /// Direction.
    pub dir: LinkDir,
}

struct Link<T> {
    name: String,
    a: String,
    b: String,
    pipes: [Pipe<T>; 2],
}

/// Every impaired link of a scenario.
pub struct Network<T> {
    links: Vec<Link<T>>,
}

/// Statistics of one direction of one link.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DirectionStats {
    /// Link name.
    pub link: String,
    /// Direction.
    pub dir: LinkDir,
    /// Counters.
    pub counters: CountersSummary,
    /// Hex BLAKE3 hash of the decision log.
    pub log_hash: String,
}

impl<T: Clone> Network<T> {
    /// Builds the network; timelines count from `epoch_ns` (the scenario start).
    pub fn new(config: &NetworkConfig, epoch_ns: u64) -> Result<Self, ConfigError> {
        config.validate()?;
        let mut links = Vec::with_capacity(config.links.len());
        for (i, l) in config.links.iter().enumerate() {
            let none = DirectionConfig::default();
            let (ab, ba) = match &l.both {
                Some(b) => (b, b),
                None => (
                    l.a_to_b.as_ref().unwrap_or(&none),
                    l.b_to_a.as_ref().unwrap_or(&none),
                ),
            };
            let pipe = |d: &DirectionConfig, dir: LinkDir| {
                Pipe::new(d, config.seed, &l.name, dir.as_str(), epoch_ns)
                    .map_err(|e| ConfigError::new(format!("links[{i}].{}", e.path), e.message))
            };
            links.push(Link {
                name: l.name.clone(),
                a: l.a.clone(),
                b: l.b.clone(),
                pipes: [pipe(ab, LinkDir::AToB)?, pipe(ba, LinkDir::BToA)?],
            });
        }
        Ok(Self { links })
    }

    /// The link and direction from endpoint `from` to endpoint `to`, if one is configured.
    pub fn route(&self, from: &str, to: &str) -> Option<Route> {
        self.links.iter().enumerate().find_map(|(i, l)| {
            if l.a == from && l.b == to {
                Some(Route {
                    link: i,
                    dir: LinkDir::AToB,
                })
            } else if l.b == from && l.a == to {
                Some(Route {
                    link: i,
                    dir: LinkDir::BToA,
                })
            } else {
                None
            }
        })
    }

    /// The pipe of a route (`None` for an index out of range).
    pub fn pipe_mut(&mut self, route: Route) -> Option<&mut Pipe<T>> {
        let l = self.links.get_mut(route.link)?;
        Some(&mut l.pipes[route.dir as usize])
    }

    /// Submits a datagram on `route` at `now_ns`; `None` if the route does not exist.
    pub fn submit(
        &mut self,
        route: Route,
        now_ns: u64,
        payload: Vec<u8>,
        tag: T,
    ) -> Option<Decision> {
        Some(self.pipe_mut(route)?.submit(now_ns, payload, tag))
    }

    /// The earliest copy due at or before `now_ns` on any link.
    pub fn poll(&mut self, now_ns: u64) -> Option<(Route, Delivery<T>)> {
        let mut best: Option<(u64, Route)> = None;
        for (i, l) in self.links.iter().enumerate() {
            for (d, dir) in [LinkDir::AToB, LinkDir::BToA].into_iter().enumerate() {
                if let Some(t) = l.pipes[d].next_release_ns()
                    && t <= now_ns
                    && best.is_none_or(|(bt, _)| t < bt)
                {
                    best = Some((t, Route { link: i, dir }));
                }
            }
        }
        let (_, route) = best?;
        let d = self.pipe_mut(route)?.poll(now_ns)?;
        Some((route, d))
    }

    /// When the next copy is due on any link.
    pub fn next_release_ns(&self) -> Option<u64> {
        self.links
            .iter()
            .flat_map(|l| l.pipes.iter().filter_map(Pipe::next_release_ns))
            .min()
    }

    /// Statistics and log hashes of every direction.
    pub fn stats(&self) -> Vec<DirectionStats> {
        let mut out = Vec::new();
        for l in &self.links {
            for (d, dir) in [LinkDir::AToB, LinkDir::BToA].into_iter().enumerate() {
                let m = l.pipes[d].model();
                out.push(DirectionStats {
                    link: l.name.clone(),
                    dir,
                    counters: m.counters().summary(),
                    log_hash: hex(&m.log_hash()),
                });
            }
        }
        out
    }

    /// One hash over every direction's decision log, for "same seed, same run" checks.
    pub fn log_hash(&self) -> [u8; 32] {
        let mut h = blake3::Hasher::new_derive_key("palanquin-netsim network log v1");
        for l in &self.links {
            for p in &l.pipes {
                h.update(&p.model().log_hash());
            }
        }
        *h.finalize().as_bytes()
    }
}

/// Lower-case hex of bytes.
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}
