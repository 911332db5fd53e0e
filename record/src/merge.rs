//! Merging a run's parts: each daemon records its own file on its own machine, and the launcher
//! joins them into the run's one recording.

use crate::format::RunInfo;
use crate::read::Recording;
use crate::write::{RecordError, Recorder};
use std::collections::BTreeMap;
use std::io::{Seek, Write};

/// Writes `parts` into `out` as one recording of `run`: the metadata records `extra` (e.g. the
/// scenario), every part's metadata records (but its identity) and every message, in log-time order (equal times in the order of `parts`, then
/// of each part), each with its channel, schema and sequence number unchanged. Two parts must
/// not share a topic (each daemon has its own channels); if they do, the messages still all
/// arrive, on the first part's channel.
pub fn merge<W: Write + Seek>(
    out: W,
    run: &RunInfo,
    extra: &[(&str, BTreeMap<String, String>)],
    parts: &[Recording],
) -> Result<W, RecordError> {
    let mut rec = Recorder::new(out, run)?;
    for (name, entries) in extra {
        rec.record_metadata(name, entries.clone())?;
    }
    for part in parts {
        for (name, entries) in part.metadata_records() {
            rec.record_metadata(name, entries.clone())?;
        }
    }
    let mut all: Vec<_> = parts.iter().flat_map(|p| p.messages()).collect();
    // Stable: equal times keep the parts' order and each part's own.
    all.sort_by_key(|m| m.t_ns);
    for m in &all {
        rec.copy(m)?;
    }
    rec.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::format::{Direction, Link, Member};
    use crate::write::Datagram;
    use std::io::Cursor;

    fn part(name: &str, id: u16, times: &[u64]) -> Recording {
        let run = RunInfo {
            scenario: String::new(),
            seed: 0,
            team: vec![Member {
                name: name.into(),
                id,
            }],
        };
        let mut rec = Recorder::new(Cursor::new(Vec::new()), &run).unwrap();
        rec.record_metadata(
            &format!("daemon/{name}"),
            [("kind".to_string(), "robotd".to_string())].into(),
        )
        .unwrap();
        for (k, &t) in times.iter().enumerate() {
            let bytes = [k as u8; 40];
            let d = Datagram {
                clock_ns: t + 1,
                link: Link::Bus,
                peer: 9,
                bytes: &bytes,
            };
            rec.record_datagram(name, Direction::Rx, t, &d).unwrap();
        }
        Recording::from_bytes(&rec.finish().unwrap().into_inner()).unwrap()
    }

    #[test]
    fn parts_merge_in_time_order_keeping_sequences_and_metadata() {
        let a = part("A", 1, &[10, 30, 50]);
        let b = part("B", 2, &[20, 30, 40]);
        let run = RunInfo {
            scenario: "exp1".into(),
            seed: 3,
            team: vec![
                Member {
                    name: "A".into(),
                    id: 1,
                },
                Member {
                    name: "B".into(),
                    id: 2,
                },
            ],
        };
        let scenario: BTreeMap<String, String> = [("text".to_string(), "x".to_string())].into();
        let out = merge(
            Cursor::new(Vec::new()),
            &run,
            &[("scenario", scenario.clone())],
            &[a, b],
        )
        .unwrap();
        let m = Recording::from_bytes(&out.into_inner()).unwrap();
        assert_eq!(m.run(), &run);
        assert_eq!(m.metadata("scenario"), Some(&scenario));
        assert_eq!(m.metadata("daemon/A").unwrap()["kind"], "robotd");
        assert!(m.metadata("daemon/B").is_some());
        let times: Vec<u64> = m.messages().map(|x| x.t_ns).collect();
        assert_eq!(times, [10, 20, 30, 30, 40, 50]);
        // Equal times: the first part's first.
        let at30: Vec<&str> = m
            .messages()
            .filter(|x| x.t_ns == 30)
            .map(|x| x.channel.topic.as_str())
            .collect();
        assert_eq!(at30, ["/daemon/A/rx", "/daemon/B/rx"]);
        let b_rx = m.datagrams("B", Direction::Rx).unwrap();
        let seq: Vec<u32> = b_rx.iter().map(|d| d.sequence).collect();
        assert_eq!(seq, [0, 1, 2]);
        assert_eq!(b_rx[2].bytes, &[2u8; 40][..]);
        assert_eq!(b_rx[1].clock_ns, 31);
    }
}
