//! What one receiving socket refused, without IO: [`RejectTally`] counts every rejection by
//! reason, by the source address it came from and, where the verifier could charge it to an
//! authentic member ([`RejectReason::charged_to_sender`]), by that member's id.
//! [`RejectReport`] is its JSON form in the daemons' summaries (`"rejects": {"bus": ...}`).
//!
//! The per-source table is bounded ([`RejectTally::MAX_SOURCES`] addresses; rejects from any
//! further address are added to one `other` entry), so a spray from many spoofed addresses
//! cannot grow it; the per-reason counters are exact whatever the number of sources.

use crate::reject::{RejectCounts, RejectReason};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::net::SocketAddr;

/// Rejections of one socket by reason, source address and charged sender.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RejectTally {
    by_reason: RejectCounts,
    by_source: Vec<(SocketAddr, RejectCounts)>,
    other_sources: RejectCounts,
    by_sender: Vec<(u16, RejectCounts)>,
}

impl RejectTally {
    /// Source addresses tracked one by one, at most; the rest are summed as `other`.
    pub const MAX_SOURCES: usize = 16;

    /// Counts one rejection for `reason` of a datagram from `from`; `sender` is the member it
    /// is charged to (only for reasons found after the MAC and roster checks).
    pub fn record(&mut self, from: SocketAddr, sender: Option<u16>, reason: RejectReason) {
        self.by_reason.record(reason);
        let tracked = self.by_source.len();
        match self.by_source.iter_mut().find(|(a, _)| *a == from) {
            Some((_, c)) => c.record(reason),
            None if tracked < Self::MAX_SOURCES => {
                let mut c = RejectCounts::default();
                c.record(reason);
                self.by_source.push((from, c));
            }
            None => self.other_sources.record(reason),
        }
        if let Some(id) = sender.filter(|_| reason.charged_to_sender()) {
            match self.by_sender.iter_mut().find(|(s, _)| *s == id) {
                Some((_, c)) => c.record(reason),
                None => {
                    let mut c = RejectCounts::default();
                    c.record(reason);
                    self.by_sender.push((id, c));
                }
            }
        }
    }

    /// Every rejection by reason.
    pub fn by_reason(&self) -> &RejectCounts {
        &self.by_reason
    }

    /// Rejections from each tracked source address, in order of first appearance.
    pub fn sources(&self) -> impl Iterator<Item = (SocketAddr, &RejectCounts)> + '_ {
        self.by_source.iter().map(|(a, c)| (*a, c))
    }

    /// Rejections from addresses beyond the first [`MAX_SOURCES`](Self::MAX_SOURCES).
    pub fn other_sources(&self) -> &RejectCounts {
        &self.other_sources
    }

    /// Rejections charged to member `id` (replays, stale epochs, too old, ...).
    pub fn sender(&self, id: u16) -> RejectCounts {
        self.by_sender
            .iter()
            .find(|(s, _)| *s == id)
            .map(|(_, c)| *c)
            .unwrap_or_default()
    }

    /// The JSON form.
    pub fn report(&self) -> RejectReport {
        let mut by_source: BTreeMap<String, BTreeMap<String, u64>> = self
            .by_source
            .iter()
            .map(|(a, c)| (a.to_string(), c.to_map()))
            .collect();
        if self.other_sources.total() > 0 {
            by_source.insert("other".into(), self.other_sources.to_map());
        }
        RejectReport {
            total: self.by_reason.total(),
            by_reason: self.by_reason.to_map(),
            by_source,
            by_sender: self
                .by_sender
                .iter()
                .map(|(id, c)| (*id, c.to_map()))
                .collect(),
        }
    }
}

/// One socket's rejections in a summary (reasons by their snake_case labels, only non-zero
/// counters), e.g. `{"total": 3, "by_reason": {"bad_mac": 2, "replayed": 1},
/// "by_source": {"127.0.0.1:7202": {"bad_mac": 2}, ...}, "by_sender": {"1": {"replayed": 1}}}`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct RejectReport {
    /// All rejections.
    pub total: u64,
    /// By reason.
    pub by_reason: BTreeMap<String, u64>,
    /// By source address (`other` sums the addresses beyond the tracked ones).
    pub by_source: BTreeMap<String, BTreeMap<String, u64>>,
    /// By the authentic member they are charged to.
    pub by_sender: BTreeMap<u16, BTreeMap<String, u64>>,
}

impl RejectReport {
    /// Rejections charged to member `id`, all reasons.
    pub fn charged_to(&self, id: u16) -> u64 {
        self.by_sender.get(&id).map_or(0, |m| m.values().sum())
    }

    /// The counter of reason `label` (0 if absent).
    pub fn reason(&self, label: &str) -> u64 {
        self.by_reason.get(label).copied().unwrap_or(0)
    }

    /// One line: `total (reason n, reason n, ...)`, or `0`.
    pub fn line(&self) -> String {
        if self.total == 0 {
            return "0".into();
        }
        let reasons: Vec<String> = self
            .by_reason
            .iter()
            .map(|(r, n)| format!("{r} {n}"))
            .collect();
        format!("{} ({})", self.total, reasons.join(", "))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn addr(port: u16) -> SocketAddr {
        SocketAddr::from(([127, 0, 0, 1], port))
    }

    #[test]
    fn counts_by_reason_source_and_charged_sender() {
        let mut t = RejectTally::default();
        for _ in 0..3 {
            t.record(addr(7202), Some(2), RejectReason::BadMac);
        }
        t.record(addr(7203), Some(3), RejectReason::Replayed);
        t.record(addr(7203), None, RejectReason::TooOld);
        assert_eq!(t.by_reason().get(RejectReason::BadMac), 3);
        assert_eq!(t.by_reason().total(), 5);
        // A bad MAC is never charged to the id its header claims.
        assert_eq!(t.sender(2).total(), 0);
        assert_eq!(t.sender(3).get(RejectReason::Replayed), 1);
        let r = t.report();
        assert_eq!(r.total, 5);
        assert_eq!(r.reason("bad_mac"), 3);
        assert_eq!(r.by_source["127.0.0.1:7202"]["bad_mac"], 3);
        assert_eq!(r.by_source["127.0.0.1:7203"].len(), 2);
        assert_eq!(r.charged_to(3), 1);
        assert_eq!(r.line(), "5 (bad_mac 3, replayed 1, too_old 1)");
    }

    #[test]
    fn sources_beyond_the_bound_are_summed_and_reasons_stay_exact() {
        let mut t = RejectTally::default();
        for port in 0..100u16 {
            t.record(addr(20_000 + port), None, RejectReason::BadMagic);
        }
        assert_eq!(t.sources().count(), RejectTally::MAX_SOURCES);
        assert_eq!(
            t.other_sources().get(RejectReason::BadMagic),
            100 - RejectTally::MAX_SOURCES as u64
        );
        assert_eq!(t.by_reason().get(RejectReason::BadMagic), 100);
        assert_eq!(t.report().by_source["other"]["bad_magic"], 84);
    }
}
