//! The receiving side without IO: [`Verifier`] (team, MAC, roster, destination, incarnation,
//! epoch, sequence window, age; per-sender counters). Each accepted datagram says how it
//! relates to its sender's sequence ([`Order`]): a consumer that keeps the newest value per
//! sender must drop an [`Order::Reordered`] one, which is older than a value it already had.
//!
//! Order of checks, and why: framing first (cheap, no key); team before MAC so another
//! team's traffic is an addressing error rather than "bad MAC"; MAC before anything that
//! trusts a field; own echo and roster next, so that every later rejection can be charged to
//! an authentic member; then destination, payload, incarnation, epoch, window, age. A rejected
//! datagram changes no state except a counter, with one exception: a datagram refused as
//! too old still feeds its sender's clock-offset estimate (see `TooOld` below).
//!
//! # Maximum age
//! A datagram whose excess delay (see [`clock`](crate::clock)) exceeds `max_age_ns` is
//! refused as `TooOld`. Its timing sample is still recorded, so when a path's delay grows for
//! good (a route change, or a sender clock that jumped) the old minimum ages out of the
//! ~10 s offset window and the stream is accepted again: a lasting shift is indistinguishable
//! from a clock offset, and the verifier re-baselines rather than refusing forever.
//!
//! # Restarts and replay
//! Each sender stamps a per-boot **incarnation** (a persisted boot counter, see
//! [`incarnation`](crate::incarnation)) and restarts its sequence at 1 in each incarnation.
//! The verifier keeps the newest incarnation per sender: a datagram from an older one is
//! refused (`OldIncarnation`), so recorded traffic of a previous boot cannot be replayed after
//! the restart; a newer one starts a fresh window and offset estimate (counted as a restart).
//! A *receiver* that restarts has no memory of its own, so it is given one: each sender's
//! **incarnation floor** ([`VerifierConfig::floors`], [`Verifier::set_floor`]; kept across
//! restarts by [`floors`](crate::floors)), the newest incarnation it accepted before. A
//! datagram whose incarnation is at or below its sender's floor is refused as
//! `OldIncarnation`, so a capture of an earlier run cannot drive a freshly booted receiver
//! even while the real sender is down. Without a floor, the first datagram it sees of a
//! sender is accepted whatever its incarnation and sequence number; replays within that
//! incarnation then show up as `TooOld` once live traffic has set the offset baseline, and as
//! `Replayed` for everything after it.
//!
//! # Epochs
//! The verifier tracks the newest leadership epoch seen on epoch-bound kinds
//! ([`Kind::epoch_bound`](crate::Kind::epoch_bound)) and refuses those kinds from older epochs
//! (`StaleEpoch`). All authenticated members are trusted to raise it; the window is per sender
//! incarnation, not per epoch, because a sender's sequence counter keeps running across
//! handovers. A `Handover::Grant`'s `new_epoch` is not applied here: the robot daemon decides
//! when it acts on a grant and then calls [`Verifier::set_epoch`] and `Sealer::set_epoch`.

use crate::clock::OffsetEstimator;
use crate::codec;
use crate::header::{BROADCAST, Header};
use crate::key::TeamKey;
use crate::memo::SealedMemo;
use crate::message::Message;
use crate::reject::{Reject, RejectCounts, RejectReason};
use crate::window::{SeqCheck, SeqWindow};

/// Configuration of a [`Verifier`].
#[derive(Clone, Debug)]
pub struct VerifierConfig {
    /// Our team id.
    pub team: u16,
    /// Our own member id (datagrams addressed to it or broadcast are ours).
    pub own_id: u16,
    /// Member ids allowed to send to us (never 0; our own id is ignored).
    pub roster: Vec<u16>,
    /// Maximum excess delay accepted, ns; `None` disables the age check.
    pub max_age_ns: Option<u64>,
    /// Bucket length of the per-sender offset estimator, ns.
    pub offset_bucket_ns: u64,
    /// Epoch to start from.
    pub initial_epoch: u32,
    /// Per sender, the newest incarnation accepted before this verifier existed: that one and
    /// older ones are refused (`OldIncarnation`).
    pub floors: Vec<(u16, u32)>,
}

impl VerifierConfig {
    /// Default maximum age: 100 ms, five periods of the 50 Hz team bus.
    pub const DEFAULT_MAX_AGE_NS: u64 = 100_000_000;

    /// A configuration with the default age limit and offset window.
    pub fn new(team: u16, own_id: u16, roster: &[u16]) -> Self {
        Self {
            team,
            own_id,
            roster: roster.to_vec(),
            max_age_ns: Some(Self::DEFAULT_MAX_AGE_NS),
            offset_bucket_ns: OffsetEstimator::DEFAULT_BUCKET_NS,
            initial_epoch: 0,
            floors: Vec::new(),
        }
    }
}

/// A bad configuration.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ConfigError {
    /// Member id 0 is reserved for broadcast.
    #[error("roster contains member id 0, which is reserved for broadcast")]
    ZeroMember,
    /// Our own id must not be 0 either.
    #[error("own member id 0 is reserved for broadcast")]
    ZeroOwnId,
}

/// Counters of one sender.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SenderStats {
    /// Datagrams accepted.
    pub received: u64,
    /// Sequence numbers skipped and not (yet) received: gaps (IEC "loss").
    pub lost: u64,
    /// Accepted datagrams that arrived after a newer one (IEC "incorrect sequence").
    pub reordered: u64,
    /// New incarnations seen (sender restarts).
    pub restarts: u64,
    /// Rejections charged to this sender, by reason.
    pub rejected: RejectCounts,
}

impl SenderStats {
    /// Duplicates refused (IEC "unintended repetition").
    pub fn duplicated(&self) -> u64 {
        self.rejected.get(RejectReason::Replayed)
    }
}

/// How an accepted datagram relates to the sender's sequence.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Order {
    /// First datagram seen from this sender.
    First,
    /// First datagram of a new incarnation (the sender restarted).
    Restarted,
    /// Newest so far; `lost` numbers were skipped before it.
    InOrder {
        /// Gap size.
        lost: u64,
    },
    /// Older than the newest already accepted: must not replace a newer value.
    Reordered,
}

/// An authenticated, accepted datagram.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Accepted {
    /// Its header.
    pub header: Header,
    /// Its message.
    pub message: Message,
    /// Local receive time, ns.
    pub received_ns: u64,
    /// Delay above the fastest recent datagram of this sender, ns.
    pub excess_delay_ns: u64,
    /// Send time converted to local time (offset estimate applied), ns.
    pub sent_local_ns: u64,
    /// Sequence relation.
    pub order: Order,
}

impl Accepted {
    /// Whether this is the sender's newest datagram so far: only such a datagram may replace a
    /// latest value (odometry, sensors, a command); an older one that arrived late must not.
    /// Events (a Stop, a handover) count even when late: their receiver decides.
    pub fn is_newest(&self) -> bool {
        !matches!(self.order, Order::Reordered)
    }
}

#[derive(Clone, Debug)]
struct SenderState {
    id: u16,
    member: bool,
    /// Incarnations up to this one are refused (accepted before a restart of ours).
    floor: Option<u32>,
    incarnation: Option<u32>,
    first_seq: u64,
    window: SeqWindow,
    offset: OffsetEstimator,
    stats: SenderStats,
}

/// Stateful verification of incoming datagrams (see the module docs).
#[derive(Clone, Debug)]
pub struct Verifier {
    key: TeamKey,
    team: u16,
    own_id: u16,
    max_age_ns: Option<u64>,
    offset_bucket_ns: u64,
    epoch: u32,
    senders: Vec<SenderState>,
    unattributed: RejectCounts,
}

impl Verifier {
    /// A verifier for `config`, authenticating with `key`.
    pub fn new(key: TeamKey, config: &VerifierConfig) -> Result<Self, ConfigError> {
        if config.own_id == 0 {
            return Err(ConfigError::ZeroOwnId);
        }
        let mut v = Self {
            key,
            team: config.team,
            own_id: config.own_id,
            max_age_ns: config.max_age_ns,
            offset_bucket_ns: config.offset_bucket_ns,
            epoch: config.initial_epoch,
            senders: Vec::new(),
            unattributed: RejectCounts::default(),
        };
        for &id in &config.roster {
            v.add_member(id)?;
        }
        for &(id, incarnation) in &config.floors {
            v.set_floor(id, incarnation);
        }
        Ok(v)
    }

    /// Allows `id` to send (its counters are kept if it was a member before).
    pub fn add_member(&mut self, id: u16) -> Result<(), ConfigError> {
        if id == 0 {
            return Err(ConfigError::ZeroMember);
        }
        if id == self.own_id {
            return Ok(());
        }
        match self.senders.iter_mut().find(|s| s.id == id) {
            Some(s) => s.member = true,
            None => self.senders.push(SenderState {
                id,
                member: true,
                floor: None,
                incarnation: None,
                first_seq: 0,
                window: SeqWindow::new(),
                offset: OffsetEstimator::new(self.offset_bucket_ns),
                stats: SenderStats::default(),
            }),
        }
        Ok(())
    }

    /// Stops accepting `id` (its counters stay readable).
    pub fn remove_member(&mut self, id: u16) {
        if let Some(s) = self.senders.iter_mut().find(|s| s.id == id) {
            s.member = false;
        }
    }

    /// Refuses incarnations of `sender` up to `incarnation` from now on (one accepted before
    /// a restart of this receiver); a lower floor than one already set is ignored. A sender
    /// not in the roster keeps it for when it is added.
    pub fn set_floor(&mut self, sender: u16, incarnation: u32) {
        if sender == self.own_id || sender == 0 {
            return;
        }
        let bucket = self.offset_bucket_ns;
        let state = match self.senders.iter_mut().position(|s| s.id == sender) {
            Some(i) => &mut self.senders[i],
            None => {
                self.senders.push(SenderState {
                    id: sender,
                    member: false,
                    floor: None,
                    incarnation: None,
                    first_seq: 0,
                    window: SeqWindow::new(),
                    offset: OffsetEstimator::new(bucket),
                    stats: SenderStats::default(),
                });
                self.senders.last_mut().expect("just pushed")
            }
        };
        state.floor = Some(state.floor.map_or(incarnation, |f| f.max(incarnation)));
    }

    /// The incarnation floor of `sender`, if one is set.
    pub fn floor(&self, sender: u16) -> Option<u32> {
        self.senders
            .iter()
            .find(|s| s.id == sender)
            .and_then(|s| s.floor)
    }

    /// Newest epoch seen (or set).
    pub fn epoch(&self) -> u32 {
        self.epoch
    }

    /// Sets the epoch (e.g. after a handover this member granted).
    pub fn set_epoch(&mut self, epoch: u32) {
        self.epoch = epoch;
    }

    /// Counters of `sender`, if it is or was a member.
    pub fn stats(&self, sender: u16) -> Option<&SenderStats> {
        self.senders
            .iter()
            .find(|s| s.id == sender)
            .map(|s| &s.stats)
    }

    /// Every sender with its counters, in roster order.
    pub fn senders(&self) -> impl Iterator<Item = (u16, &SenderStats)> + '_ {
        self.senders.iter().map(|s| (s.id, &s.stats))
    }

    /// Rejections that cannot be charged to an authentic member (framing, team, MAC, own
    /// echo, unknown sender).
    pub fn unattributed(&self) -> &RejectCounts {
        &self.unattributed
    }

    /// Current offset estimate of `sender` (local minus sender time, incl. minimum delay).
    pub fn offset_ns(&self, sender: u16) -> Option<i64> {
        self.senders
            .iter()
            .find(|s| s.id == sender)
            .and_then(|s| s.offset.offset_ns())
    }

    fn unattributed_reject(&mut self, r: Reject) -> Reject {
        self.unattributed.record(r.reason());
        r
    }

    /// Verifies one datagram received at local time `now_ns`.
    pub fn verify(&mut self, now_ns: u64, datagram: &[u8]) -> Result<Accepted, Reject> {
        self.verify_inner(now_ns, datagram, None)
    }

    /// [`verify`](Self::verify), with the MAC taken as good without computing it when
    /// `memo` sealed exactly these bytes under this verifier's key ([`SealedMemo`]). The answer
    /// is the same as `verify`'s for every datagram.
    pub fn verify_with(
        &mut self,
        now_ns: u64,
        datagram: &[u8],
        memo: &SealedMemo,
    ) -> Result<Accepted, Reject> {
        self.verify_inner(now_ns, datagram, Some(memo))
    }

    fn verify_inner(
        &mut self,
        now_ns: u64,
        datagram: &[u8],
        memo: Option<&SealedMemo>,
    ) -> Result<Accepted, Reject> {
        let header = Header::parse(datagram).map_err(|r| self.unattributed_reject(r))?;
        let env = header.envelope;
        if env.team != self.team {
            return Err(self.unattributed_reject(Reject::WrongTeam {
                found: env.team,
                expected: self.team,
            }));
        }
        let vouched = memo.is_some_and(|m| m.vouches_for(&self.key, datagram));
        if !vouched && let Err(r) = codec::check_mac(&header, datagram, &self.key) {
            return Err(self.unattributed_reject(r));
        }
        if env.sender == self.own_id {
            return Err(self.unattributed_reject(Reject::OwnEcho));
        }
        let Some(idx) = self
            .senders
            .iter()
            .position(|s| s.id == env.sender && s.member)
        else {
            return Err(self.unattributed_reject(Reject::UnknownSender { sender: env.sender }));
        };
        let result = self.verify_member(idx, now_ns, &header, datagram);
        if let Err(r) = &result {
            self.senders[idx].stats.rejected.record(r.reason());
        }
        result
    }

    fn verify_member(
        &mut self,
        idx: usize,
        now_ns: u64,
        header: &Header,
        datagram: &[u8],
    ) -> Result<Accepted, Reject> {
        let env = header.envelope;
        if env.destination != BROADCAST && env.destination != self.own_id {
            return Err(Reject::WrongDestination {
                found: env.destination,
            });
        }
        let message = codec::decode_body(header, datagram)?;
        let epoch = self.epoch;
        let max_age = self.max_age_ns;
        let state = &mut self.senders[idx];
        if let Some(floor) = state.floor
            && env.incarnation <= floor
        {
            return Err(Reject::OldIncarnation {
                incarnation: env.incarnation,
                current: floor,
            });
        }
        let restart = match state.incarnation {
            None => false,
            Some(current) if env.incarnation < current => {
                return Err(Reject::OldIncarnation {
                    incarnation: env.incarnation,
                    current,
                });
            }
            Some(current) => env.incarnation > current,
        };
        if header.kind.epoch_bound() && env.epoch < epoch {
            return Err(Reject::StaleEpoch {
                epoch: env.epoch,
                current: epoch,
            });
        }
        let mut window = if restart {
            SeqWindow::new()
        } else {
            state.window
        };
        let check = window.check(env.seq);
        match check {
            SeqCheck::Duplicate => return Err(Reject::Replayed { seq: env.seq }),
            SeqCheck::BelowWindow { floor } => {
                return Err(Reject::OutsideWindow {
                    seq: env.seq,
                    floor,
                });
            }
            SeqCheck::First | SeqCheck::InOrder { .. } | SeqCheck::Reordered => {}
        }
        let mut offset = state.offset;
        if restart {
            offset.reset();
        }
        let excess_delay_ns = offset.observe(now_ns, env.sent_ns);
        if let Some(max_age_ns) = max_age
            && excess_delay_ns > max_age_ns
        {
            // The timing sample is authentic and unique, so keep it: if the path's delay
            // has grown for good, the old minimum ages out of the window and traffic is
            // accepted again instead of being refused forever. (No restart can reach here:
            // a fresh estimator reports zero excess.)
            state.offset = offset;
            return Err(Reject::TooOld {
                excess_delay_ns,
                max_age_ns,
            });
        }
        // Accepted: commit.
        window.commit(env.seq);
        state.window = window;
        state.offset = offset;
        let first_of_incarnation = restart || state.incarnation.is_none();
        let order = if first_of_incarnation {
            state.first_seq = env.seq;
            if restart {
                state.stats.restarts += 1;
                Order::Restarted
            } else {
                Order::First
            }
        } else {
            match check {
                SeqCheck::InOrder { lost } => {
                    state.stats.lost += lost;
                    Order::InOrder { lost }
                }
                _ => {
                    // Numbers between the first seen and the highest were counted lost.
                    if env.seq > state.first_seq {
                        state.stats.lost = state.stats.lost.saturating_sub(1);
                    }
                    state.stats.reordered += 1;
                    Order::Reordered
                }
            }
        };
        state.incarnation = Some(env.incarnation);
        state.stats.received += 1;
        if header.kind.epoch_bound() && env.epoch > self.epoch {
            self.epoch = env.epoch;
        }
        let sent_local_ns = offset.to_local(env.sent_ns).unwrap_or(now_ns);
        Ok(Accepted {
            header: *header,
            message,
            received_ns: now_ns,
            excess_delay_ns,
            sent_local_ns,
            order,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::message::Leave;
    use crate::seal::Sealer;

    /// A byte inside the header's sequence number.
    const SEQ_BYTE: usize = 20;

    fn sealed(memo: &mut SealedMemo, sealer: &mut Sealer, t: u64) -> Vec<u8> {
        let mut buf = [0u8; crate::header::MAX_DATAGRAM];
        let n = memo
            .seal(sealer, t, BROADCAST, &Leave { member: 2 }.into(), &mut buf)
            .expect("seal");
        buf[..n].to_vec()
    }

    #[test]
    fn a_verifier_with_the_memo_answers_as_one_without() {
        let key = TeamKey::from_bytes([7; 32]);
        let mut memo = SealedMemo::new(&key, 2);
        let mut sealer = Sealer::new(key.clone(), 1, 2, 1);
        let cfg = VerifierConfig::new(1, 3, &[2]);
        let mut with = Verifier::new(key.clone(), &cfg).expect("verifier");
        let mut without = Verifier::new(key.clone(), &cfg).expect("verifier");
        let d: Vec<Vec<u8>> = (0..4)
            .map(|t| sealed(&mut memo, &mut sealer, 1_000 * t))
            .collect();
        let mut bad = d[2].clone();
        bad[SEQ_BYTE] ^= 0x10;
        // d0 is forgotten (verified in full, accepted), d3 twice (a replay), a corrupted
        // copy of d2 (its MAC is computed and fails), then d2 and d1 late.
        let order = [&d[0], &d[3], &d[3], &bad, &d[2], &d[1]];
        let mut answers = Vec::new();
        for (i, datagram) in order.into_iter().enumerate() {
            let now = 10_000 + i as u64;
            let a = with.verify_with(now, datagram, &memo);
            assert_eq!(a, without.verify(now, datagram), "datagram {i}");
            answers.push(a.map(|_| ()));
        }
        assert_eq!(
            answers,
            [
                Ok(()),
                Ok(()),
                Err(Reject::Replayed { seq: 4 }),
                Err(Reject::BadMac),
                Ok(()),
                Ok(())
            ]
        );
    }
    #[test]
    fn a_fresh_verifier_with_floors_refuses_a_capture_of_an_earlier_session() {
        let key = TeamKey::from_bytes([7; 32]);
        let mut memo = SealedMemo::new(&key, 2);
        // Session 1: member 2 in incarnation 5; member 3 accepts and its floor becomes 5.
        let mut old = Sealer::new(key.clone(), 1, 2, 5);
        let capture: Vec<Vec<u8>> = (0..20)
            .map(|t| sealed(&mut memo, &mut old, 1_000 * t))
            .collect();
        let mut first = Verifier::new(key.clone(), &VerifierConfig::new(1, 3, &[2])).unwrap();
        assert!(first.verify(10, &capture[0]).is_ok());
        // Without a floor a rebooted receiver takes the capture whole.
        let mut amnesiac = Verifier::new(key.clone(), &VerifierConfig::new(1, 3, &[2])).unwrap();
        assert!(capture.iter().all(|d| amnesiac.verify(50_000, d).is_ok()));
        // With the floor kept across its reboot, every datagram is refused and counted.
        let mut cfg = VerifierConfig::new(1, 3, &[2]);
        cfg.floors = vec![(2, 5)];
        let mut fresh = Verifier::new(key.clone(), &cfg).unwrap();
        for d in &capture {
            assert_eq!(
                fresh.verify(50_000, d),
                Err(Reject::OldIncarnation {
                    incarnation: 5,
                    current: 5
                })
            );
        }
        let stats = *fresh.stats(2).unwrap();
        assert_eq!(stats.rejected.get(RejectReason::OldIncarnation), 20);
        assert_eq!(stats.received, 0);
        // The peer's next boot is accepted; a lower floor set later does not lower it.
        fresh.set_floor(2, 1);
        assert_eq!(fresh.floor(2), Some(5));
        let mut new = Sealer::new(key.clone(), 1, 2, 6);
        let d = sealed(&mut memo, &mut new, 60_000);
        assert_eq!(fresh.verify(60_000, &d).map(|a| a.order), Ok(Order::First));
        // A floor for a sender not yet in the roster waits for it.
        let mut later = Verifier::new(key, &VerifierConfig::new(1, 3, &[])).unwrap();
        later.set_floor(2, 5);
        assert!(matches!(
            later.verify(10, &capture[1]),
            Err(Reject::UnknownSender { sender: 2 })
        ));
        later.add_member(2).unwrap();
        assert!(matches!(
            later.verify(10, &capture[1]),
            Err(Reject::OldIncarnation { .. })
        ));
    }
}
