//! A recorded robot, replayed through a fresh runtime: every recorded tick's inputs go to the
//! same [`RobotRuntime`] and core as in the run, and every output is checked against the
//! recording, byte for byte where it was a datagram.
//!
//! What is fed: each bus datagram the daemon recorded as received goes through a fresh
//! [`Verifier`] of its link, in the recorded order at its recorded receive time (so the replay
//! window, the offset estimates and every `Accepted` field come out as in the run); each tick
//! takes the accepted messages its record names, its recorded hardware values and the
//! operator's calls ([`crate::record`]). What is checked, per tick: the digest of every field of
//! the runtime's [`Tick`]; every bus datagram, sealed again with the daemon's identity, against
//! the next recorded one of its link and peer; and for a daemon (not `sim`) its drive, lift and
//! arm datagrams. The first difference ends the replay with a [`Divergence`] that names the time,
//! the tick or datagram, the message and the field.
//!
//! Logic without IO: the caller reads the recording and builds the runtime, verifiers and
//! sealers the way the run did.

use crate::record::{OUTPUT_FIELDS, RxRef, ScanBook, TickRecord, digests, output_texts};
use crate::runtime::{Inputs, RobotRuntime, Stamped, Tick, drive_cmd};
use palanquin_proto::header::BROADCAST;
use palanquin_proto::message::{self as m, Message};
use palanquin_proto::{Accepted, Reject, Sealer, TeamKey, Verifier};
use std::collections::BTreeMap;

/// A recorded datagram, as the replay reads it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Datagram<'a> {
    /// The link's byte (`palanquin_record::Link`).
    pub link: u8,
    /// The sender's id (received) or the destination's (sent).
    pub peer: u16,
    /// Time on the daemon's clock, ns.
    pub clock_ns: u64,
    /// Reference time, ns.
    pub t_ns: u64,
    /// The sealed bytes.
    pub bytes: &'a [u8],
}

/// The links' bytes, as `palanquin_record::Link` numbers them.
pub mod link {
    /// The team bus.
    pub const BUS: u8 = 0;
    /// The plant's locomotion port.
    pub const HARDWARE: u8 = 1;
    /// The arm-fw.
    pub const ARM: u8 = 2;
    /// The bus's multicast group.
    pub const BUS_GROUP: u8 = 4;
}

/// A daemon's hardware outputs, sealed again as robotd sealed them.
pub struct HardwareOut {
    /// Seals the DriveCmd and LiftCmd to the plant.
    pub plant_sealer: Sealer,
    /// Seals the ArmSetpoint to the arm-fw, if the robot has one.
    pub arm_sealer: Option<Sealer>,
    /// The plant link's shortest drive watchdog, ns (`plant.drive_timeout_ns`).
    pub drive_timeout_ns: u32,
    /// The plant's id.
    pub plant_id: u16,
    /// The arm-fw's id.
    pub arm_fw_id: u16,
}

/// Everything the replay runs: the fresh runtime and the daemon's identity.
pub struct Setup {
    /// The runtime, built as the run built it, not yet ticked.
    pub runtime: RobotRuntime,
    /// A verifier per bus link (bus, and the multicast group's if any), as the run's.
    pub verifiers: Vec<(u8, Verifier)>,
    /// Seals the bus messages.
    pub bus_sealer: Sealer,
    /// Broadcasts went to a multicast group (one datagram, peer [`BROADCAST`]).
    pub multicast: bool,
    /// The hardware outputs, for a daemon's recording (`sim` records none).
    pub hardware: Option<HardwareOut>,
    /// The team key, to read a differing datagram's fields.
    pub key: TeamKey,
}

/// The first difference between the replay and the recording.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Divergence {
    /// Reference time, ns.
    pub t_ns: u64,
    /// Where: a tick (its index and time), or a datagram (link, index, peer).
    pub at: String,
    /// The message (kind) or output concerned.
    pub message: String,
    /// The field that differs.
    pub field: String,
    /// What the recording holds there.
    pub recorded: String,
    /// What the replay made.
    pub replayed: String,
}

impl std::fmt::Display for Divergence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}: {}, field {}: recorded {}, replayed {}",
            self.at, self.message, self.field, self.recorded, self.replayed
        )
    }
}

/// What a replay that matched went through.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Replayed {
    /// Ticks replayed.
    pub ticks: u64,
    /// Received datagrams verified again.
    pub received: u64,
    /// Sent datagrams sealed again and found equal.
    pub sent: u64,
    /// The core's notes, as the replay made them (robot time, kind, text).
    pub notes: Vec<(u64, String, String)>,
}

/// A daemon's recorded sends, checked in order per link against what its replay seals again.
pub struct SentCheck<'a> {
    by_link: BTreeMap<u8, Vec<Datagram<'a>>>,
    next: BTreeMap<u8, usize>,
    key: TeamKey,
    checked: u64,
}

impl<'a> SentCheck<'a> {
    /// The check of `sent` (each link's in the order recorded); `key` reads a differing
    /// datagram's fields.
    pub fn new(sent: &[Datagram<'a>], key: TeamKey) -> Self {
        let mut by_link: BTreeMap<u8, Vec<Datagram<'a>>> = BTreeMap::new();
        for d in sent {
            by_link.entry(d.link).or_default().push(*d);
        }
        SentCheck {
            by_link,
            next: BTreeMap::new(),
            key,
            checked: 0,
        }
    }

    fn take(&mut self, link: u8) -> Option<(usize, Datagram<'a>)> {
        let i = self.next.entry(link).or_default();
        let d = self.by_link.get(&link).and_then(|v| v.get(*i)).copied()?;
        *i += 1;
        Some((*i - 1, d))
    }

    /// The kind of a sealed datagram, for a report.
    pub fn kind_of(&self, bytes: &[u8]) -> String {
        match palanquin_proto::decode(bytes, &self.key) {
            Ok((_, msg)) => format!("{:?}", msg.kind()),
            Err(e) => format!("undecodable ({e})"),
        }
    }

    /// Checks `bytes`, sealed again for `peer` on `link` in the tick at reference time `t_ns`,
    /// against the next recorded send of that link.
    pub fn check(
        &mut self,
        link: u8,
        peer: u16,
        bytes: &[u8],
        t_ns: u64,
    ) -> Result<(), Box<Divergence>> {
        let Some((i, d)) = self.take(link) else {
            return Err(Box::new(Divergence {
                t_ns,
                at: format!("sent {} datagram (beyond the recording)", link_name(link)),
                message: self.kind_of(bytes),
                field: "(presence)".into(),
                recorded: "nothing".into(),
                replayed: format!("{} bytes to {peer}", bytes.len()),
            }));
        };
        if d.bytes == bytes && d.peer == peer {
            self.checked += 1;
            return Ok(());
        }
        let at = format!("sent {} datagram {i}", link_name(link));
        if d.peer != peer {
            return Err(Box::new(Divergence {
                t_ns: d.t_ns,
                at,
                message: self.kind_of(d.bytes),
                field: "peer".into(),
                recorded: d.peer.to_string(),
                replayed: peer.to_string(),
            }));
        }
        let (message, field, recorded, replayed) = match (
            palanquin_proto::decode(d.bytes, &self.key),
            palanquin_proto::decode(bytes, &self.key),
        ) {
            (Ok(a), Ok(b)) => {
                let (field, ra, rb) = first_field(&format!("{a:#?}"), &format!("{b:#?}"));
                (format!("{:?}", a.1.kind()), field, ra, rb)
            }
            (Err(e), Ok(b)) => (
                format!("{:?}", b.1.kind()),
                "(bytes)".into(),
                format!("undecodable ({e})"),
                format!("{} bytes", bytes.len()),
            ),
            _ => (
                "?".into(),
                "(bytes)".into(),
                format!("{} bytes", d.bytes.len()),
                format!("{} bytes", bytes.len()),
            ),
        };
        Err(Box::new(Divergence {
            t_ns: d.t_ns,
            at,
            message,
            field,
            recorded,
            replayed,
        }))
    }

    /// Every recorded send was made again: the number checked, or the first one missing.
    pub fn finish(&self) -> Result<u64, Box<Divergence>> {
        for (&l, v) in &self.by_link {
            let done = self.next.get(&l).copied().unwrap_or(0);
            if let Some(d) = v.get(done) {
                return Err(Box::new(Divergence {
                    t_ns: d.t_ns,
                    at: format!("sent {} datagram {done}", link_name(l)),
                    message: self.kind_of(d.bytes),
                    field: "(presence)".into(),
                    recorded: format!("{} bytes to {}", d.bytes.len(), d.peer),
                    replayed: "not sent".into(),
                }));
            }
        }
        Ok(self.checked)
    }
}

fn link_name(link: u8) -> &'static str {
    match link {
        link::BUS => "bus",
        link::HARDWARE => "hardware",
        link::ARM => "arm",
        link::BUS_GROUP => "bus-group",
        _ => "link",
    }
}

/// The first line where two `{:#?}` texts differ, with the field path the indentation gives.
fn first_field(a: &str, b: &str) -> (String, String, String) {
    let mut path: Vec<(usize, String)> = Vec::new();
    for (la, lb) in a.lines().zip(b.lines()) {
        let depth = la.len() - la.trim_start().len();
        let name = la.trim().split([':', ' ', '(', '{']).next().unwrap_or("");
        path.retain(|(d, _)| *d < depth);
        if la != lb {
            let mut p: Vec<&str> = path.iter().map(|(_, n)| n.as_str()).collect();
            p.push(name);
            return (p.join("."), la.trim().to_string(), lb.trim().to_string());
        }
        if la.trim_end().ends_with('{') || la.trim_end().ends_with('(') {
            path.push((depth, name.to_string()));
        }
    }
    (
        "(length)".into(),
        format!("{} lines", a.lines().count()),
        format!("{} lines", b.lines().count()),
    )
}

impl Setup {
    /// Replays `ticks` (in order, each with its reference time) against the daemon's recorded
    /// `received` and `sent` datagrams (each link's in the order recorded).
    pub fn replay(
        mut self,
        received: &[Datagram<'_>],
        ticks: &[(u64, TickRecord)],
        sent: &[Datagram<'_>],
    ) -> Result<Replayed, Box<Divergence>> {
        let mut out = Replayed::default();
        // Every received bus datagram through its link's verifier, in order.
        let mut accepted: BTreeMap<(u8, u64), (u64, Result<Accepted, Reject>)> = BTreeMap::new();
        let mut counts: BTreeMap<u8, u64> = BTreeMap::new();
        for d in received {
            let n = counts.entry(d.link).or_default();
            if let Some((_, v)) = self.verifiers.iter_mut().find(|(l, _)| *l == d.link) {
                accepted.insert((d.link, *n), (d.t_ns, v.verify(d.clock_ns, d.bytes)));
                out.received += 1;
            }
            *n += 1;
        }
        let mut sent = SentCheck::new(sent, self.key.clone());
        let mut book = ScanBook::default();
        for (index, (t_ns, rec)) in ticks.iter().enumerate() {
            let at = || format!("tick {index}");
            let diverge = |message: &str, field: &str, recorded: String, replayed: String| {
                Box::new(Divergence {
                    t_ns: *t_ns,
                    at: at(),
                    message: message.into(),
                    field: field.into(),
                    recorded,
                    replayed,
                })
            };
            for op in &rec.operator {
                op.apply(&mut self.runtime);
            }
            let mut messages = Vec::with_capacity(rec.bus.len());
            for &RxRef { link, n } in &rec.bus {
                match accepted.get(&(link, n)) {
                    Some((_, Ok(a))) => messages.push(*a),
                    Some((rx_t, Err(r))) => {
                        return Err(Box::new(Divergence {
                            t_ns: *rx_t,
                            at: format!(
                                "received {} datagram {n} (taken by {})",
                                link_name(link),
                                at()
                            ),
                            message: "a datagram the run accepted".into(),
                            field: "verdict".into(),
                            recorded: "accepted".into(),
                            replayed: format!("rejected: {r}"),
                        }));
                    }
                    None => {
                        return Err(diverge(
                            "bus input",
                            "bus",
                            format!("{} datagram {n}", link_name(link)),
                            "no such recorded datagram".into(),
                        ));
                    }
                }
            }
            let hw = rec
                .hardware(&mut book)
                .map_err(|e| diverge("hardware input", "inputs", e.to_string(), "-".into()))?;
            let scan = hw.scan.and_then(|(seq, received_ns)| {
                book.get(seq).map(|value| Stamped {
                    value,
                    received_ns,
                    seq,
                })
            });
            let inputs = Inputs {
                odometry: hw.odometry,
                scan,
                arm: hw.arm,
                lift: hw.lift,
            };
            let tick = self.runtime.tick(rec.now_ns, &inputs, messages);
            let now_digests = digests(&tick);
            if let Some(i) =
                (0..OUTPUT_FIELDS.len()).find(|&i| rec.out.digest.get(i) != now_digests.get(i))
            {
                return Err(diverge(
                    "the runtime's outputs",
                    OUTPUT_FIELDS[i],
                    format!(
                        "digest {}",
                        rec.out.digest.get(i).map_or("(none)", |s| s.as_str())
                    ),
                    format!("digest {} ({})", now_digests[i], field_text(&tick, i)),
                ));
            }
            self.check_hardware(&tick, rec.now_ns, &mut sent, t_ns)?;
            self.check_bus(&tick, rec.now_ns, &mut sent, t_ns)?;
            out.ticks += 1;
        }
        // Every recorded send must have been made again.
        out.sent = sent.finish()?;
        let core = self.runtime.core();
        out.notes = core
            .notes()
            .iter()
            .map(|(t, n)| (*t, n.kind().to_string(), n.detail()))
            .collect();
        Ok(out)
    }

    fn check_hardware(
        &mut self,
        tick: &Tick,
        now: u64,
        sent: &mut SentCheck<'_>,
        t_ns: &u64,
    ) -> Result<(), Box<Divergence>> {
        let Some(hw) = self.hardware.as_mut().filter(|_| tick.drive.is_some()) else {
            // robotd sends nothing before its first odometry.
            return Ok(());
        };
        let mut sealed: Vec<(u8, u16, Vec<u8>)> = Vec::new();
        let mut buf = [0u8; palanquin_proto::MAX_DATAGRAM];
        let mut seal = |sealer: &mut Sealer, link: u8, dest: u16, msg: Message| {
            if let Ok(n) = sealer.seal(now, dest, &msg, &mut buf) {
                sealed.push((link, dest, buf[..n].to_vec()));
            }
        };
        if let Some(cmd) = drive_cmd(tick, hw.drive_timeout_ns) {
            seal(
                &mut hw.plant_sealer,
                link::HARDWARE,
                hw.plant_id,
                cmd.into(),
            );
        }
        if let Some(height) = tick.lift {
            let cmd = m::LiftCmd {
                height: height as f32,
            };
            seal(
                &mut hw.plant_sealer,
                link::HARDWARE,
                hw.plant_id,
                cmd.into(),
            );
        }
        if let (Some(s), Some(sp)) = (hw.arm_sealer.as_mut(), tick.arm_setpoint) {
            seal(s, link::ARM, hw.arm_fw_id, sp.into());
        }
        for (link, dest, bytes) in sealed {
            sent.check(link, dest, &bytes, *t_ns)?;
        }
        Ok(())
    }

    fn check_bus(
        &mut self,
        tick: &Tick,
        now: u64,
        sent: &mut SentCheck<'_>,
        t_ns: &u64,
    ) -> Result<(), Box<Divergence>> {
        let Some(bus) = &tick.bus else { return Ok(()) };
        self.bus_sealer.set_epoch(bus.epoch);
        let mut buf = [0u8; palanquin_proto::MAX_DATAGRAM];
        for send in &bus.sends {
            let Ok(n) = self
                .bus_sealer
                .seal(now, send.dest, &send.message, &mut buf)
            else {
                continue;
            };
            let bytes = buf[..n].to_vec();
            if self.multicast && send.dest == BROADCAST {
                sent.check(link::BUS, BROADCAST, &bytes, *t_ns)?;
                continue;
            }
            for &to in &send.to {
                sent.check(link::BUS, to, &bytes, *t_ns)?;
            }
        }
        Ok(())
    }
}

/// Field `i` of [`OUTPUT_FIELDS`] of `tick`, as text (shortened).
fn field_text(tick: &Tick, i: usize) -> String {
    let s = output_texts(tick).into_iter().nth(i).unwrap_or_default();
    if s.len() > 160 {
        format!("{}...", &s[..s.floor_char_boundary(160)])
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_differing_line_names_its_field_path() {
        let a = "Plan {\n    id: 3,\n    pose: Pose {\n        x: 1.0,\n        y: 2.0,\n    },\n}";
        let b = "Plan {\n    id: 3,\n    pose: Pose {\n        x: 1.0,\n        y: 2.5,\n    },\n}";
        let (field, ra, rb) = first_field(a, b);
        assert_eq!(field, "Plan.pose.y");
        assert_eq!((ra.as_str(), rb.as_str()), ("y: 2.0,", "y: 2.5,"));
        let (field, _, _) = first_field(a, a);
        assert_eq!(field, "(length)");
    }
}
