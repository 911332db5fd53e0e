//! robotd's recording (`robotd --record FILE`): what the daemon received and sent on every
//! link, each tick's [`crate::record::TickRecord`] (its digests made on the recording thread) and the core's notes as events, in one MCAP part written by
//! a thread of its own ([`palanquin_record::Part`]), which `palanquin run` merges into the
//! run's recording.
//!
//! Times: each item's reference time is the host's CLOCK_MONOTONIC when it was recorded
//! (`palanquin_rt::monotonic_now_ns`), the same base as every other daemon's on the machine;
//! a datagram also carries its time on this daemon's clock, which is what the runtime saw.

use crate::record::TickCapture;
use palanquin_record::foxglove::{Log, LogLevel};

pub use palanquin_record::RecordTo;

/// The `kind` in a robotd part's `daemon/<name>` metadata.
pub const KIND_ROBOTD: &str = "robotd";

/// robotd's side of its part.
pub type Tape = palanquin_record::Tape<TickCapture>;

/// robotd's part being written.
pub type Recording = palanquin_record::Part<TickCapture>;

/// A note of the core (a phase, a handover, a stop) as an event of the run at `t_ns`.
pub fn note_event(t_ns: u64, name: &str, kind: &str, detail: &str) -> Log {
    let level = match kind {
        "stop" => LogLevel::Warning,
        "abort" | "plan_failed" => LogLevel::Error,
        _ => LogLevel::Info,
    };
    let message = if detail.is_empty() {
        kind.to_string()
    } else {
        format!("{kind}: {detail}")
    };
    Log::new(t_ns, level, name, &message)
}
