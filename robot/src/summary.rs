//! What a `robotd` reports at exit (its `--summary` file), for the operator and for
//! `palanquin run`, which reads it back to build the run's report.

use crate::notes::NoteRecord;
use palanquin_proto::RejectReport;
use palanquin_rt::{Distribution, TimingReport};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// What robotd writes to `--summary` at exit.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct Summary {
    /// Member id.
    pub id: u16,
    /// Why the team stopped (`TaskComplete` on success), if it did.
    pub stop_reason: Option<String>,
    /// The member named in the stop.
    pub stop_member: Option<u16>,
    /// The task this robot was in (or waiting for) at exit, and that task's roster.
    pub task_id: u32,
    pub roster: Vec<u16>,
    /// The core's notes (t: local time s since start).
    pub notes: Vec<NoteRecord>,
    /// Epoch at exit, and whether this robot led.
    pub epoch: u32,
    pub leader: bool,
    /// Oldest plan the follower used, s.
    pub oldest_plan_s: f64,
    /// Control ticks run; ticks skipped for want of odometry.
    pub ticks: u64,
    pub waiting_ticks: u64,
    /// Datagrams on the bus: accepted, rejected, dropped for a full queue, sent.
    pub bus_accepted: u64,
    pub bus_rejected: u64,
    pub bus_dropped: u64,
    pub bus_sent: u64,
    /// With a multicast group: this robot's own broadcasts heard back from the group (not
    /// rejections), and datagrams that came on the wrong path (a broadcast on the bus port,
    /// or one to a member on the group), dropped.
    #[serde(default)]
    pub bus_echoes: u64,
    #[serde(default)]
    pub bus_misrouted: u64,
    /// Recording items dropped because the recording's queue was full (`--record`).
    #[serde(default)]
    pub record_dropped: u64,
    /// Hardware datagrams accepted / rejected.
    pub hw_accepted: u64,
    pub hw_rejected: u64,
    /// Every rejection per socket (`bus`, `hw`): by reason, source address and the member it
    /// is charged to (`bus_rejected` and `hw_rejected` are their totals).
    pub rejects: BTreeMap<String, RejectReport>,
    /// Why the team never started, when the start deadline ended the wait (`stop_reason` is
    /// then `StartDeadline`): who was never heard and what their sockets refused.
    pub start_failure: Option<String>,
    /// Estimated clock offset of each peer, ns: our clock minus the peer's plus the minimum
    /// one-way delay (proto's OffsetEstimator over the bus traffic).
    pub peer_offsets_ns: Vec<(u16, i64)>,
    /// Per peer: datagrams sent to it and accepted from it on the bus.
    pub peers: Vec<PeerCounts>,
    /// From a Plan's send time (the leader's clock) to the first DriveCmd this robot sent after
    /// using it, ns. Meaningful only when both daemons read one clock (one host, no injected
    /// clock offset): `plan_to_drive_clock` says whether that held here.
    pub plan_to_drive: Option<Distribution>,
    /// "shared host clock" when no clock offset or drift was injected, else why not.
    pub plan_to_drive_clock: String,
    /// Loop timing.
    pub timing: Option<TimingReport>,
}

/// Datagrams exchanged with one peer on the bus.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct PeerCounts {
    /// The peer's member id.
    pub id: u16,
    /// Sent to it.
    pub sent: u64,
    /// Accepted from it.
    pub accepted: u64,
    /// Its authentic datagrams refused (replayed, stale epoch, too old, old incarnation, ...);
    /// datagrams that fail the MAC cannot be charged to a sender (see `rejects.bus`).
    pub rejected: u64,
}
