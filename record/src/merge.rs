//! Merging a run's parts: each daemon records its own file on its own machine, and the launcher
//! joins them into the run's one recording.

use crate::format::RunInfo;
use crate::read::Recording;
use crate::write::{RecordError, Recorder};
use std::io::{Seek, Write};

/// Writes `parts` into `out` as one recording of `run`: every part's metadata records (but its
/// identity) and every message, in log-time order (equal times in the order of `parts`, then
/// of each part), each with its channel, schema and sequence number unchanged. Two parts must
/// not share a topic (each daemon has its own channels); if they do, the messages still all
/// arrive, on the first part's channel.
pub fn merge<W: Write + Seek>(
    out: W,
    run: &RunInfo,
    parts: &[Recording],
) -> Result<W, RecordError> {
    let mut rec = Recorder::new(out, run)?;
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
