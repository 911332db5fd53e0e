//! The network schedule of a recording: the fate of every team-bus datagram on every directed
//! link, so that a what-if run (`palanquin replay REC --sim`) meets the network the recorded
//! run had, datagram by datagram ([`crate::bus::Bus::with_schedule`]).
//!
//! Logic only (a [`Recording`] in, a table out). The rule, per sender X and receiver Y:
//! X's bus transmissions to Y, in X's order, are the link's datagrams 0, 1, 2, ... (a
//! transmission to [`BROADCAST`], a multicast send, is one datagram on the link to every other
//! member). The n-th is **delivered** after `rx log time - tx log time` ns when Y's receptions
//! from X hold a datagram with identical bytes (the earliest not yet matched), else it is
//! **lost**. Both log times are the run's one reference clock ([`palanquin_record`]'s "Time"),
//! so the delay is what the network took, whatever the robots' own clocks said.
//!
//! The end of the recording: a datagram not received that was sent so late that it may still
//! have been in flight when the recording ended (sent at t, with t plus the largest recorded
//! delay at or after the recording's last log time) has no known fate; the link's schedule ends before it,
//! and from there on the what-if's bus model decides.
//!
//! What this does not carry: a datagram the network corrupted does not match its sent bytes and
//! counts as lost (the receiver would have rejected it anyway); a duplicate delivery beyond the
//! first is dropped; links are keyed by the members' order in the recording's team (the world's
//! order, as in the sim's [`crate::bus::Bus`]). Both the team bus's unicast link and its
//! multicast group ([`Link::Bus`], [`Link::BusGroup`]) count; other links (hardware, arm,
//! telemetry) are not the bus's.

use palanquin_proto::BROADCAST;
use palanquin_record::{Direction, Link, ReadError, Recording};
use std::collections::{BTreeMap, HashMap, VecDeque};
use thiserror::Error;

/// A directed link: (sender index, receiver index).
type LinkKey = (usize, usize);

/// What the network did to one datagram.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fate {
    /// It arrived this long after it was sent, ns.
    Delivered {
        /// Reference time from the send to the delivery, ns.
        delay_ns: u64,
    },
    /// It never arrived (or arrived changed).
    Lost,
}

/// Why a recording gives no schedule.
#[derive(Debug, Error)]
pub enum ScheduleError {
    /// The recording could not be read.
    #[error(transparent)]
    Read(#[from] ReadError),
    /// A datagram names a peer that is not in the recorded team.
    #[error(
        "/daemon/{daemon}/{direction}: datagram {sequence} names peer {peer}, not a member of the recorded team"
    )]
    UnknownPeer {
        /// The daemon whose channel holds it.
        daemon: String,
        /// `rx` or `tx`.
        direction: &'static str,
        /// Its sequence number on the channel.
        sequence: u32,
        /// The unknown id.
        peer: u16,
    },
}

/// Every bus datagram's fate, per directed link `(sender index, receiver index)`, in order.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Schedule {
    links: BTreeMap<(usize, usize), Vec<Fate>>,
}

fn is_bus(link: Link) -> bool {
    matches!(link, Link::Bus | Link::BusGroup)
}

/// A daemon's datagrams in `direction`, none when it has no such channel (it never sent or
/// never received).
fn datagrams<'a>(
    rec: &'a Recording,
    name: &'a str,
    direction: Direction,
) -> Result<Vec<palanquin_record::DatagramRecord<'a>>, ReadError> {
    match rec.datagrams(name, direction) {
        Err(ReadError::ChannelMissing(_)) => Ok(Vec::new()),
        r => r,
    }
}

impl Schedule {
    /// A schedule of the given links (tests, and hand-made networks).
    pub fn from_links(links: BTreeMap<(usize, usize), Vec<Fate>>) -> Schedule {
        Schedule { links }
    }

    /// The schedule of the recorded run (the rule in the module docs).
    pub fn from_recording(rec: &Recording) -> Result<Schedule, ScheduleError> {
        let team = &rec.run().team;
        let index = |id: u16| team.iter().position(|m| m.id == id);
        // Receptions per link, by their bytes: the reference times still unmatched, in order.
        let mut arrivals: HashMap<LinkKey, HashMap<&[u8], VecDeque<u64>>> = HashMap::new();
        for (j, member) in team.iter().enumerate() {
            for d in datagrams(rec, &member.name, Direction::Rx)? {
                if !is_bus(d.link) {
                    continue;
                }
                let i = index(d.peer).ok_or_else(|| ScheduleError::UnknownPeer {
                    daemon: member.name.clone(),
                    direction: "rx",
                    sequence: d.sequence,
                    peer: d.peer,
                })?;
                arrivals
                    .entry((i, j))
                    .or_default()
                    .entry(d.bytes)
                    .or_default()
                    .push_back(d.t_ns);
            }
        }
        // Per link: each datagram's send time and, if it arrived, its delay.
        let mut sent: BTreeMap<LinkKey, Vec<(u64, Option<u64>)>> = BTreeMap::new();
        for (i, member) in team.iter().enumerate() {
            for d in datagrams(rec, &member.name, Direction::Tx)? {
                if !is_bus(d.link) {
                    continue;
                }
                let receivers: Vec<usize> = if d.peer == BROADCAST {
                    (0..team.len()).filter(|&j| j != i).collect()
                } else {
                    vec![index(d.peer).ok_or_else(|| ScheduleError::UnknownPeer {
                        daemon: member.name.clone(),
                        direction: "tx",
                        sequence: d.sequence,
                        peer: d.peer,
                    })?]
                };
                for j in receivers {
                    let arrived = arrivals
                        .get_mut(&(i, j))
                        .and_then(|by| by.get_mut(d.bytes))
                        .and_then(VecDeque::pop_front);
                    let delay = arrived.map(|t| t.saturating_sub(d.t_ns));
                    sent.entry((i, j)).or_default().push((d.t_ns, delay));
                }
            }
        }
        let end = rec.messages().map(|m| m.t_ns).max().unwrap_or(0);
        let longest = sent
            .values()
            .flatten()
            .filter_map(|(_, d)| *d)
            .max()
            .unwrap_or(0);
        let links = sent
            .into_iter()
            .map(|(link, datagrams)| {
                let fates = datagrams
                    .into_iter()
                    // Possibly still in flight at the end: unknown, and so is the rest.
                    .take_while(|(t, d)| d.is_some() || t.saturating_add(longest) < end)
                    .map(|(_, d)| match d {
                        Some(delay_ns) => Fate::Delivered { delay_ns },
                        None => Fate::Lost,
                    })
                    .collect();
                (link, fates)
            })
            .collect();
        Ok(Schedule { links })
    }

    /// The fate of the `n`-th datagram (0-based) from `from` to `to`, if the schedule has it.
    pub fn fate(&self, from: usize, to: usize, n: usize) -> Option<Fate> {
        self.links.get(&(from, to))?.get(n).copied()
    }

    /// Every fate of the link from `from` to `to`, in order (empty if it carried nothing).
    pub fn link(&self, from: usize, to: usize) -> &[Fate] {
        self.links.get(&(from, to)).map_or(&[], Vec::as_slice)
    }

    /// The links with datagrams, `(sender, receiver)`, in order.
    pub fn links(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.links.keys().copied()
    }

    /// Datagrams delivered and lost, over every link.
    pub fn totals(&self) -> (usize, usize) {
        let lost = self
            .links
            .values()
            .flatten()
            .filter(|f| **f == Fate::Lost)
            .count();
        let all: usize = self.links.values().map(Vec::len).sum();
        (all - lost, lost)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use palanquin_record::{Datagram, Member, Recorder, RunInfo};
    use std::io::Cursor;

    fn team() -> RunInfo {
        RunInfo {
            scenario: "t".into(),
            seed: 1,
            team: vec![
                Member {
                    name: "A".into(),
                    id: 1,
                },
                Member {
                    name: "B".into(),
                    id: 2,
                },
                Member {
                    name: "C".into(),
                    id: 3,
                },
            ],
        }
    }

    fn dg(peer: u16, link: Link, bytes: &[u8]) -> Datagram<'_> {
        Datagram {
            clock_ns: 0,
            link,
            peer,
            bytes,
        }
    }

    #[test]
    fn delivered_after_the_reference_delay_lost_when_never_received() {
        let mut rec = Recorder::new(Cursor::new(Vec::new()), &team()).unwrap();
        // A sends three datagrams to B; B receives the first after 2 ms and the third after
        // 5 ms; the second never arrives.
        for (t, b) in [(1_000_000, [1u8]), (2_000_000, [2]), (3_000_000, [3])] {
            rec.record_datagram("A", Direction::Tx, t, &dg(2, Link::Bus, &b))
                .unwrap();
        }
        rec.record_datagram("B", Direction::Rx, 3_000_000, &dg(1, Link::Bus, &[1]))
            .unwrap();
        rec.record_datagram("B", Direction::Rx, 8_000_000, &dg(1, Link::Bus, &[3]))
            .unwrap();
        // A hardware datagram is not the bus's.
        rec.record_datagram("B", Direction::Tx, 1, &dg(512, Link::Hardware, &[9]))
            .unwrap();
        let file = rec.finish().unwrap().into_inner();
        let s = Schedule::from_recording(&Recording::from_bytes(&file).unwrap()).unwrap();
        assert_eq!(
            s.link(0, 1),
            [
                Fate::Delivered {
                    delay_ns: 2_000_000
                },
                Fate::Lost,
                Fate::Delivered {
                    delay_ns: 5_000_000
                }
            ]
        );
        assert_eq!(s.fate(0, 1, 3), None, "beyond the recording");
        assert!(s.link(1, 0).is_empty());
        assert_eq!(s.totals(), (2, 1));
        assert_eq!(s.links().collect::<Vec<_>>(), [(0, 1)]);
    }

    #[test]
    fn a_datagram_perhaps_in_flight_at_the_end_has_no_fate() {
        let mut rec = Recorder::new(Cursor::new(Vec::new()), &team()).unwrap();
        // Delivered after 3 ns, then one lost 10 ns before the end, then one sent 2 ns
        // before the end (in flight), then one delivered at the end.
        rec.record_datagram("A", Direction::Tx, 0, &dg(2, Link::Bus, &[1]))
            .unwrap();
        rec.record_datagram("B", Direction::Rx, 3, &dg(1, Link::Bus, &[1]))
            .unwrap();
        rec.record_datagram("A", Direction::Tx, 20, &dg(2, Link::Bus, &[2]))
            .unwrap();
        rec.record_datagram("A", Direction::Tx, 28, &dg(2, Link::Bus, &[3]))
            .unwrap();
        rec.record_datagram("A", Direction::Tx, 27, &dg(2, Link::Bus, &[4]))
            .unwrap();
        rec.record_datagram("B", Direction::Rx, 30, &dg(1, Link::Bus, &[4]))
            .unwrap();
        let file = rec.finish().unwrap().into_inner();
        let s = Schedule::from_recording(&Recording::from_bytes(&file).unwrap()).unwrap();
        assert_eq!(
            s.link(0, 1),
            [Fate::Delivered { delay_ns: 3 }, Fate::Lost],
            "the third may have been in flight: it and the rest are the model's"
        );
    }

    #[test]
    fn a_broadcast_is_one_datagram_per_receiver_and_changed_bytes_are_a_loss() {
        let mut rec = Recorder::new(Cursor::new(Vec::new()), &team()).unwrap();
        rec.record_datagram(
            "B",
            Direction::Tx,
            10,
            &dg(BROADCAST, Link::BusGroup, &[7, 7]),
        )
        .unwrap();
        rec.record_datagram("A", Direction::Rx, 15, &dg(2, Link::BusGroup, &[7, 7]))
            .unwrap();
        // C got a corrupted copy, and a duplicate of it.
        rec.record_datagram("C", Direction::Rx, 12, &dg(2, Link::BusGroup, &[7, 6]))
            .unwrap();
        rec.record_datagram("A", Direction::Rx, 16, &dg(2, Link::BusGroup, &[7, 7]))
            .unwrap();
        let file = rec.finish().unwrap().into_inner();
        let s = Schedule::from_recording(&Recording::from_bytes(&file).unwrap()).unwrap();
        assert_eq!(s.link(1, 0), [Fate::Delivered { delay_ns: 5 }]);
        assert_eq!(s.link(1, 2), [Fate::Lost]);
        assert_eq!(s.totals(), (1, 1));
    }

    #[test]
    fn a_peer_outside_the_team_is_named() {
        let mut rec = Recorder::new(Cursor::new(Vec::new()), &team()).unwrap();
        rec.record_datagram("A", Direction::Tx, 10, &dg(9, Link::Bus, &[1]))
            .unwrap();
        let file = rec.finish().unwrap().into_inner();
        let e = Schedule::from_recording(&Recording::from_bytes(&file).unwrap()).unwrap_err();
        assert_eq!(
            e.to_string(),
            "/daemon/A/tx: datagram 0 names peer 9, not a member of the recorded team"
        );
    }
}
