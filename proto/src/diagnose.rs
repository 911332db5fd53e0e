//! Why a receiver has heard nothing valid from a sender it waits for, in words for an
//! operator, from what its socket refused ([`RejectTally`]); no IO.
//!
//! A member with the wrong team key looks like an absent one: its datagrams arrive and fail
//! the MAC. [`silence`] says so: "bus: no valid datagram from member 2 (127.0.0.1:7202) yet;
//! 999 datagrams from 127.0.0.1:7202 failed the MAC: wrong team key?". The sources are listed
//! by their rejections, the awaited sender's own address first, at most [`MAX_SOURCES`] of
//! them with their two commonest reasons each.

use crate::reject::RejectReason;
use crate::tally::RejectTally;
use std::net::SocketAddr;

/// Sources named in one message, at most.
pub const MAX_SOURCES: usize = 3;

/// A sender a daemon waits for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Awaited<'a> {
    /// Its id on the link.
    pub id: u16,
    /// How the operator knows it ("member 2", "plant", "arm-fw").
    pub name: &'a str,
    /// The address it is configured to send from, if known.
    pub addr: Option<SocketAddr>,
}

/// What `n` datagrams from one source refused for `reason` suggest (follows "N datagrams from
/// ADDR").
pub fn hint(reason: RejectReason) -> &'static str {
    use RejectReason as R;
    match reason {
        R::BadMac => "failed the MAC: wrong team key?",
        R::WrongTeam => "carried another team id: wrong `team`?",
        R::BadLength | R::BadMagic | R::BadVersion | R::BadKind => {
            "were not datagrams of this protocol version"
        }
        R::BadPayload => "carried payloads this version cannot read: another software version?",
        R::OwnEcho => "were our own, echoed back",
        R::UnknownSender => {
            "were sealed with the team key by a sender id not in this roster: wrong id or peer list?"
        }
        R::WrongDestination => "were addressed to another member",
        R::OldIncarnation => {
            "came from a previous boot of their sender: a replay of an earlier run, or a peer \
             that kept running while this daemon restarted (restart the peer)"
        }
        R::StaleEpoch => "carried an old leadership epoch: a replay?",
        R::Replayed | R::OutsideWindow => "repeated datagrams already received: a replay?",
        R::TooOld => "arrived too late: a delayed path or a replay?",
    }
}

/// The message for `who`, silent so far on `link`, given what that socket refused.
pub fn silence(link: &str, who: &Awaited<'_>, tally: &RejectTally) -> String {
    let mut out = format!("{link}: no valid datagram from {}", who.name);
    if let Some(a) = who.addr {
        out += &format!(" ({a})");
    }
    out += " yet";
    let mut sources: Vec<_> = tally.sources().filter(|(_, c)| c.total() > 0).collect();
    // Its own address first, then by count.
    sources.sort_by_key(|(a, c)| (Some(*a) != who.addr, std::cmp::Reverse(c.total())));
    if sources.is_empty() && tally.other_sources().total() == 0 {
        out += "; nothing was refused on this socket either: is it running and sending here?";
        return out;
    }
    for (addr, counts) in sources.iter().take(MAX_SOURCES) {
        let mut reasons: Vec<_> = counts.iter_nonzero().collect();
        reasons.sort_by_key(|&(r, n)| (std::cmp::Reverse(n), r));
        for (reason, n) in reasons.into_iter().take(2) {
            out += &format!("; {n} datagrams from {addr} {}", hint(reason));
        }
    }
    let rest: u64 = sources
        .iter()
        .skip(MAX_SOURCES)
        .map(|(_, c)| c.total())
        .sum::<u64>()
        + tally.other_sources().total();
    if rest > 0 {
        out += &format!("; {rest} more refused from other addresses");
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn addr(port: u16) -> SocketAddr {
        SocketAddr::from(([127, 0, 0, 1], port))
    }

    #[test]
    fn a_wrong_key_is_named_with_its_count_and_source() {
        let mut t = RejectTally::default();
        for _ in 0..999 {
            t.record(addr(7202), None, RejectReason::BadMac);
        }
        let who = Awaited {
            id: 2,
            name: "member 2",
            addr: Some(addr(7202)),
        };
        assert_eq!(
            silence("bus", &who, &t),
            "bus: no valid datagram from member 2 (127.0.0.1:7202) yet; 999 datagrams from \
             127.0.0.1:7202 failed the MAC: wrong team key?"
        );
    }

    #[test]
    fn its_own_address_comes_first_and_the_rest_is_summed() {
        let mut t = RejectTally::default();
        for p in 0..5u16 {
            for _ in 0..=(10 * p) {
                t.record(addr(9000 + p), None, RejectReason::BadMagic);
            }
        }
        t.record(addr(7202), Some(2), RejectReason::OldIncarnation);
        let who = Awaited {
            id: 2,
            name: "member 2",
            addr: Some(addr(7202)),
        };
        let m = silence("bus", &who, &t);
        let first = m.find("127.0.0.1:7202 came from a previous boot").unwrap();
        let next = m.find("41 datagrams from 127.0.0.1:9004").unwrap();
        assert!(first < next, "{m}");
        assert!(m.contains("31 datagrams from 127.0.0.1:9003"), "{m}");
        // 9002 (21), 9001 (11), 9000 (1) are beyond the three named.
        assert!(m.ends_with("; 33 more refused from other addresses"), "{m}");
        let quiet = silence(
            "hw",
            &Awaited {
                id: 512,
                name: "plant",
                addr: None,
            },
            &RejectTally::default(),
        );
        assert_eq!(
            quiet,
            "hw: no valid datagram from plant yet; nothing was refused on this socket either: \
             is it running and sending here?"
        );
    }
}
