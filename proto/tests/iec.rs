//! The communication errors of IEC 61784-3, each produced, detected, counted, with the valid
//! stream around it unaffected. Pure (no sockets): time is passed in.

use palanquin_proto::*;

const TEAM: u16 = 7;
const ME: u16 = 9;
const MS: u64 = 1_000_000;
/// Sender clocks run this far behind the receiver's (unsynchronised clocks).
const OFFSETS: [u64; 2] = [3_000 * MS, 11_000 * MS];
const DELAY: u64 = MS;

fn key() -> TeamKey {
    TeamKey::from_bytes([0x11; 32])
}

struct Rig {
    verifier: Verifier,
    /// Newest Status accepted per sender, as a latest-value consumer keeps it: a datagram the
    /// verifier marks `Order::Reordered` is older and does not replace it.
    newest: [Option<Accepted>; 2],
    senders: [Sealer; 2],
    /// Sender-clock time of sender 1 (sender 2 is the same instant on its own clock).
    t: u64,
    accepted: [u64; 2],
}

impl Rig {
    fn new() -> Self {
        let v = Verifier::new(key(), &VerifierConfig::new(TEAM, ME, &[1, 2])).unwrap();
        Rig {
            verifier: v,
            newest: [None; 2],
            senders: [
                Sealer::new(key(), TEAM, 1, 1),
                Sealer::new(key(), TEAM, 2, 1),
            ],
            t: 1_000 * MS,
            accepted: [0; 2],
        }
    }

    fn sender_time(&self, who: usize) -> u64 {
        self.t + who as u64 * 17 * MS
    }

    /// Local receive time of something sent now by `who` with the nominal delay.
    fn arrival(&self, who: usize) -> u64 {
        self.sender_time(who) + OFFSETS[who] + DELAY
    }

    fn status(&self, who: usize) -> Message {
        let mut m = sizes::largest(Kind::Status);
        if let Message::Status(s) = &mut m {
            s.plan_id = (self.t / MS) as u32 + who as u32;
        }
        m
    }

    /// A valid datagram from `who` (0 or 1) stamped now.
    fn datagram(&mut self, who: usize) -> Vec<u8> {
        let mut buf = [0u8; MAX_DATAGRAM];
        let msg = self.status(who);
        let now = self.sender_time(who);
        let n = self.senders[who].seal(now, 0, &msg, &mut buf).unwrap();
        buf[..n].to_vec()
    }

    fn feed(&mut self, at: u64, d: &[u8]) -> Result<Accepted, Reject> {
        let r = self.verifier.verify(at, d);
        if let Ok(a) = &r
            && a.header.kind == Kind::Status
            && a.order != Order::Reordered
        {
            self.newest[usize::from(a.header.envelope.sender) - 1] = Some(*a);
        }
        r
    }

    fn newest(&self, id: u16) -> &Accepted {
        self.newest[usize::from(id) - 1]
            .as_ref()
            .expect("a Status accepted")
    }

    /// One period of valid traffic from both senders; every datagram must be accepted.
    fn period(&mut self) {
        self.t += 20 * MS;
        for who in 0..2 {
            let d = self.datagram(who);
            let at = self.arrival(who);
            let r = self.feed(at, &d);
            assert!(r.is_ok(), "valid datagram from {} refused: {r:?}", who + 1);
            self.accepted[who] += 1;
        }
    }

    fn stats(&self, id: u16) -> SenderStats {
        *self.verifier.stats(id).unwrap()
    }

    /// The valid stream went through untouched: all accepted, no loss, no reorder.
    fn assert_clean_stream(&self, lost: [u64; 2]) {
        for (who, lost) in lost.into_iter().enumerate() {
            let s = self.stats(who as u16 + 1);
            assert_eq!(s.received, self.accepted[who], "sender {}", who + 1);
            assert_eq!(s.lost, lost, "sender {}", who + 1);
            let latest = self.newest(who as u16 + 1);
            assert_eq!(latest.header.envelope.seq, self.senders[who].next_seq() - 1);
        }
    }
}

#[test]
fn corruption_is_detected_as_bad_mac() {
    let mut r = Rig::new();
    r.period();
    let mut d = r.datagram(0);
    d[HEADER_LEN + 3] ^= 0x40; // a payload bit
    let at = r.arrival(0);
    assert_eq!(r.feed(at, &d), Err(Reject::BadMac));
    let mut d = r.datagram(1);
    d[20] ^= 1; // a sequence-number bit in the header
    assert_eq!(r.feed(r.arrival(1), &d), Err(Reject::BadMac));
    let mut d = r.datagram(1);
    d.truncate(d.len() - 1);
    assert!(matches!(
        r.feed(r.arrival(1), &d),
        Err(Reject::BadLength { .. })
    ));
    for _ in 0..10 {
        r.period();
    }
    let u = r.verifier.unattributed();
    assert_eq!(u.get(RejectReason::BadMac), 2);
    assert_eq!(u.get(RejectReason::BadLength), 1);
    // The corrupted datagrams consumed sequence numbers that were never received: lost.
    r.assert_clean_stream([1, 2]);
}

#[test]
fn unintended_repetition_is_refused_as_replayed() {
    let mut r = Rig::new();
    r.period();
    let d = r.datagram(0);
    let at = r.arrival(0);
    assert!(r.feed(at, &d).is_ok());
    r.accepted[0] += 1;
    assert!(matches!(r.feed(at + MS, &d), Err(Reject::Replayed { .. })));
    for _ in 0..5 {
        r.period();
    }
    // A replay much later is still refused.
    assert!(matches!(
        r.feed(r.arrival(0), &d),
        Err(Reject::Replayed { .. })
    ));
    r.assert_clean_stream([0, 0]);
    assert_eq!(r.stats(1).duplicated(), 2);
    assert_eq!(r.stats(2).duplicated(), 0);
}

#[test]
fn incorrect_sequence_is_accepted_counted_and_never_replaces_newer() {
    let mut r = Rig::new();
    r.period();
    let early = r.datagram(0);
    r.t += 20 * MS;
    let late = r.datagram(0);
    let at = r.arrival(0);
    // Swap: the newer arrives first.
    let a = r.feed(at, &late).unwrap();
    assert_eq!(a.order, Order::InOrder { lost: 1 });
    let b = r.feed(at + MS, &early).unwrap();
    assert_eq!(b.order, Order::Reordered);
    r.accepted[0] += 2;
    let held = r.newest(1);
    assert_eq!(
        held.message, a.message,
        "older datagram replaced the newer value"
    );
    let s = r.stats(1);
    assert_eq!((s.reordered, s.lost), (1, 0));
    // Far behind the window: cannot be judged, refused.
    let mut old = Vec::new();
    for i in 0..140 {
        r.t += 20 * MS;
        let d = r.datagram(0);
        if i == 0 {
            old = d;
            continue;
        }
        assert!(r.feed(r.arrival(0), &d).is_ok());
        r.accepted[0] += 1;
    }
    assert!(matches!(
        r.feed(r.arrival(0), &old),
        Err(Reject::OutsideWindow { .. })
    ));
    r.period();
    r.accepted[1] = 2; // sender 2 only sent in the two periods
    r.assert_clean_stream([1, 0]);
}

#[test]
fn loss_is_counted_from_sequence_gaps() {
    let mut r = Rig::new();
    r.period();
    for _ in 0..3 {
        r.t += 20 * MS;
        let _dropped = r.datagram(1);
    }
    r.t -= 60 * MS;
    for _ in 0..5 {
        r.period();
    }
    r.assert_clean_stream([0, 3]);
    let s = r.stats(2);
    assert_eq!(s.received, 6);
}

#[test]
fn unacceptable_delay_is_refused_as_too_old() {
    let mut r = Rig::new();
    for _ in 0..5 {
        r.period();
    }
    r.t += 20 * MS;
    let d = r.datagram(0);
    // Arrives 150 ms later than the fastest datagrams (limit 100 ms).
    let at = r.arrival(0) + 150 * MS;
    match r.feed(at, &d) {
        Err(Reject::TooOld {
            excess_delay_ns, ..
        }) => assert_eq!(excess_delay_ns, 150 * MS),
        other => panic!("expected TooOld, got {other:?}"),
    }
    // 60 ms late is within the limit and accepted.
    r.t += 20 * MS;
    let d = r.datagram(0);
    let a = r.feed(r.arrival(0) + 60 * MS, &d).unwrap();
    assert_eq!(a.excess_delay_ns, 60 * MS);
    r.accepted[0] += 1;
    for _ in 0..5 {
        r.period();
    }
    assert_eq!(r.stats(1).rejected.get(RejectReason::TooOld), 1);
    r.assert_clean_stream([1, 0]);
    // The offset estimates reflect each sender's own clock.
    assert_eq!(r.verifier.offset_ns(1), Some((OFFSETS[0] + DELAY) as i64));
    assert_eq!(r.verifier.offset_ns(2), Some((OFFSETS[1] + DELAY) as i64));
}

#[test]
fn a_lasting_delay_increase_is_refused_then_rebaselined_within_the_offset_window() {
    let mut r = Rig::new();
    for _ in 0..10 {
        r.period();
    }
    // From now on sender 1's datagrams take 300 ms longer, for good.
    let (mut refused, mut first_accepted_after) = (0u64, None);
    for i in 0..1_000u64 {
        r.t += 20 * MS;
        let d = r.datagram(0);
        match r.feed(r.arrival(0) + 300 * MS, &d) {
            Err(Reject::TooOld { .. }) => refused += 1,
            Ok(_) => {
                first_accepted_after.get_or_insert(i);
            }
            Err(other) => panic!("unexpected {other:?}"),
        }
    }
    // Refused for about one offset window (8.75-10 s = 437-500 periods), then accepted.
    let first = first_accepted_after.expect("stream never accepted again");
    assert!(
        (400..=520).contains(&first),
        "re-baselined after {first} periods"
    );
    assert_eq!(refused, first);
    let s = r.stats(1);
    assert_eq!(s.rejected.get(RejectReason::TooOld), refused);
    assert_eq!(s.received, 10 + 1_000 - refused);
}

#[test]
fn insertion_from_a_sender_outside_the_roster_is_refused() {
    let mut r = Rig::new();
    r.period();
    let mut intruder = Sealer::new(key(), TEAM, 5, 1);
    let mut buf = [0u8; MAX_DATAGRAM];
    let n = intruder.seal(r.t, 0, &r.status(0), &mut buf).unwrap();
    assert_eq!(
        r.feed(r.arrival(0), &buf[..n]),
        Err(Reject::UnknownSender { sender: 5 })
    );
    // Our own id coming back (multicast loopback) is not an intruder but is not accepted.
    let mut me = Sealer::new(key(), TEAM, ME, 1);
    let n = me.seal(r.t, 0, &r.status(0), &mut buf).unwrap();
    assert_eq!(r.feed(r.arrival(0), &buf[..n]), Err(Reject::OwnEcho));
    for _ in 0..5 {
        r.period();
    }
    assert_eq!(
        r.verifier.unattributed().get(RejectReason::UnknownSender),
        1
    );
    assert!(r.verifier.stats(5).is_none());
    r.assert_clean_stream([0, 0]);
}

#[test]
fn masquerade_with_a_wrong_key_or_a_foreign_id_is_refused() {
    let mut r = Rig::new();
    r.period();
    let mut buf = [0u8; MAX_DATAGRAM];
    // Claims to be member 1 but does not hold the team key.
    let mut fake = Sealer::new(TeamKey::from_bytes([0x12; 32]), TEAM, 1, 1);
    fake.seal(0, 0, &r.status(0), &mut buf).unwrap();
    let n = fake.seal(r.t + 5 * MS, 0, &r.status(0), &mut buf).unwrap();
    assert_eq!(r.feed(r.arrival(0), &buf[..n]), Err(Reject::BadMac));
    // Holds a team key, but claims an id that is not a member.
    let mut foreign = Sealer::new(key(), TEAM, 3, 1);
    let n = foreign.seal(r.t, 0, &r.status(0), &mut buf).unwrap();
    assert_eq!(
        r.feed(r.arrival(0), &buf[..n]),
        Err(Reject::UnknownSender { sender: 3 })
    );
    for _ in 0..5 {
        r.period();
    }
    r.assert_clean_stream([0, 0]);
    // Nothing was charged to member 1, whose name the forger used.
    assert_eq!(r.stats(1).rejected.total(), 0);
    assert_eq!(r.verifier.unattributed().get(RejectReason::BadMac), 1);
}

#[test]
fn addressing_errors_wrong_team_and_wrong_destination_are_refused() {
    let mut r = Rig::new();
    r.period();
    let mut buf = [0u8; MAX_DATAGRAM];
    let mut other_team = Sealer::new(key(), TEAM + 1, 1, 1);
    let n = other_team.seal(r.t, 0, &r.status(0), &mut buf).unwrap();
    assert_eq!(
        r.feed(r.arrival(0), &buf[..n]),
        Err(Reject::WrongTeam {
            found: TEAM + 1,
            expected: TEAM
        })
    );
    // A datagram of member 2 addressed to member 4.
    r.t += 20 * MS;
    let now = r.sender_time(1);
    let msg = r.status(1);
    let n = r.senders[1].seal(now, 4, &msg, &mut buf).unwrap();
    assert_eq!(
        r.feed(r.arrival(1), &buf[..n]),
        Err(Reject::WrongDestination { found: 4 })
    );
    // Addressed to us: accepted.
    r.t += 20 * MS;
    let now = r.sender_time(1);
    let n = r.senders[1].seal(now, ME, &msg, &mut buf).unwrap();
    assert!(r.feed(r.arrival(1), &buf[..n]).is_ok());
    r.accepted[1] += 1;
    r.t -= 40 * MS;
    for _ in 0..5 {
        r.period();
    }
    assert_eq!(r.verifier.unattributed().get(RejectReason::WrongTeam), 1);
    assert_eq!(r.stats(2).rejected.get(RejectReason::WrongDestination), 1);
    // The misaddressed datagram is "lost" to us: its sequence number never arrived.
    r.assert_clean_stream([0, 1]);
}

#[test]
fn restart_opens_a_new_window_without_a_replay_hole() {
    let mut r = Rig::new();
    let mut recorded = Vec::new();
    for _ in 0..5 {
        r.period();
        recorded.push(r.datagram(0));
    }
    // Those recorded datagrams were never delivered; deliver one so it is not "unseen".
    let first = recorded.remove(0);
    assert!(r.feed(r.arrival(0), &first).is_ok());
    // Sender 1 reboots: incarnation 2, sequence numbers from 1 again, clock restarted.
    r.senders[0] = Sealer::new(key(), TEAM, 1, 2);
    let mut buf = [0u8; MAX_DATAGRAM];
    let n = r.senders[0]
        .seal(5 * MS, 0, &r.status(0), &mut buf)
        .unwrap();
    let at = r.arrival(0);
    let a = r.feed(at, &buf[..n]).unwrap();
    assert_eq!(a.order, Order::Restarted);
    assert_eq!(r.stats(1).restarts, 1);
    // Recorded traffic of the previous boot cannot be replayed now.
    for old in &recorded {
        assert!(matches!(
            r.feed(at + MS, old),
            Err(Reject::OldIncarnation {
                incarnation: 1,
                current: 2
            })
        ));
    }
    // The new boot's stream continues normally.
    for i in 1..=5u64 {
        let n = r.senders[0]
            .seal(5 * MS + i * 20 * MS, 0, &r.status(0), &mut buf)
            .unwrap();
        let a = r.feed(at + i * 20 * MS, &buf[..n]).unwrap();
        assert_eq!(a.order, Order::InOrder { lost: 0 });
    }
    let s = r.stats(1);
    assert_eq!(s.rejected.get(RejectReason::OldIncarnation), 4);
    let latest = r.newest(1);
    assert_eq!(latest.header.envelope.incarnation, 2);
    assert_eq!(latest.header.envelope.seq, 6);
}

#[test]
fn stale_epoch_refuses_a_deposed_leaders_plan_but_not_its_stop() {
    let mut r = Rig::new();
    let plan = sizes::largest(Kind::Plan);
    let stop: Message = Stop {
        reason: StopReason::Operator,
        detail: 0,
        member: 0,
    }
    .into();
    let mut buf = [0u8; MAX_DATAGRAM];
    r.t += 20 * MS;
    r.senders[1].set_epoch(1);
    let n = r.senders[1]
        .seal(r.sender_time(1), 0, &plan, &mut buf)
        .unwrap();
    assert!(r.feed(r.arrival(1), &buf[..n]).is_ok());
    assert_eq!(r.verifier.epoch(), 1);
    // Sender 1 still believes in epoch 0.
    let n = r.senders[0]
        .seal(r.sender_time(0), 0, &plan, &mut buf)
        .unwrap();
    assert_eq!(
        r.feed(r.arrival(0), &buf[..n]),
        Err(Reject::StaleEpoch {
            epoch: 0,
            current: 1
        })
    );
    let n = r.senders[0]
        .seal(r.sender_time(0), 0, &stop, &mut buf)
        .unwrap();
    assert!(r.feed(r.arrival(0), &buf[..n]).is_ok());
    assert_eq!(r.stats(1).rejected.get(RejectReason::StaleEpoch), 1);
}

#[test]
fn payload_errors_are_typed_and_charged_to_the_sender() {
    // Build datagrams with a valid MAC around a hand-made payload.
    fn sealed(kind: Kind, payload: &[u8]) -> Vec<u8> {
        let mut buf = [0u8; MAX_DATAGRAM];
        let env = Envelope {
            team: TEAM,
            sender: 1,
            destination: 0,
            epoch: 0,
            incarnation: 1,
            seq: 1,
            sent_ns: 0,
        };
        encode(&env, &Leave { member: 1 }.into(), &key(), &mut buf).unwrap();
        buf[3] = kind as u8;
        buf[34..36].copy_from_slice(&(payload.len() as u16).to_le_bytes());
        buf[HEADER_LEN..HEADER_LEN + payload.len()].copy_from_slice(payload);
        let body = HEADER_LEN + payload.len();
        let tag = mac::compute(&key(), &buf[..body]);
        buf[body..body + 16].copy_from_slice(&tag);
        buf[..body + 16].to_vec()
    }
    let k = key();
    let err = |d: &[u8]| match decode(d, &k) {
        Err(Reject::BadPayload { error, .. }) => error,
        other => panic!("expected BadPayload, got {other:?}"),
    };
    // Leave with a trailing byte.
    assert_eq!(
        err(&sealed(Kind::Leave, &[3, 0, 9])),
        PayloadError::TrailingBytes { count: 1 }
    );
    assert_eq!(err(&sealed(Kind::Leave, &[3])), PayloadError::Truncated);
    // Join with an unknown platform tag.
    assert_eq!(
        err(&sealed(Kind::Join, &[3, 0, 9, 1])),
        PayloadError::UnknownTag {
            type_name: "PlatformKind",
            found: 9
        }
    );
    // Handover with an unknown variant.
    assert!(matches!(
        err(&sealed(Kind::Handover, &[7, 0, 0, 0])),
        PayloadError::UnknownTag { .. }
    ));
    // RangeScan claiming 121 ranges.
    let mut scan = vec![0u8; 12];
    scan.extend_from_slice(&121u16.to_le_bytes());
    assert_eq!(
        err(&sealed(Kind::RangeScan, &scan)),
        PayloadError::ListTooLong
    );
    // ArmCmd with a NaN.
    let mut cmd = Vec::new();
    for v in [0.0f32, f32::NAN, 1.0] {
        cmd.extend_from_slice(&v.to_le_bytes());
    }
    assert_eq!(
        err(&sealed(Kind::ArmCmd, &cmd)),
        PayloadError::NonFinite {
            field: "ArmCmd.positions"
        }
    );
    // ArmState with an undefined fault bit.
    let mut st = vec![0u8; 24];
    st.push(ArmMode::Force as u8);
    st.extend_from_slice(&0x8000u16.to_le_bytes());
    assert!(matches!(
        err(&sealed(Kind::ArmState, &st)),
        PayloadError::Invalid(s) if s.contains("ArmFaults")
    ));
    // A verifier charges a bad payload from a member to that member.
    let mut v = Verifier::new(key(), &VerifierConfig::new(TEAM, ME, &[1])).unwrap();
    assert!(matches!(
        v.verify(0, &sealed(Kind::Leave, &[3])),
        Err(Reject::BadPayload {
            kind: Kind::Leave,
            ..
        })
    ));
    assert_eq!(
        v.stats(1).unwrap().rejected.get(RejectReason::BadPayload),
        1
    );
    // And the header checks name what they found.
    let mut d = sealed(Kind::Leave, &[3, 0]);
    d[0] = b'X';
    assert_eq!(
        decode(&d, &k),
        Err(Reject::BadMagic {
            found: [b'X', b'Q']
        })
    );
    let mut d = sealed(Kind::Leave, &[3, 0]);
    // An earlier version's datagram (version 1: the DriveCmd before its drive schedule).
    d[2] = PROTOCOL_VERSION - 1;
    assert_eq!(
        decode(&d, &k),
        Err(Reject::BadVersion {
            found: PROTOCOL_VERSION - 1
        })
    );
    let mut d = sealed(Kind::Leave, &[3, 0]);
    d[3] = 99;
    assert_eq!(decode(&d, &k), Err(Reject::BadKind { found: 99 }));
    assert!(matches!(
        decode(&[0u8; 600], &k),
        Err(Reject::BadLength { len: 600, .. })
    ));
    assert!(matches!(
        decode(&[], &k),
        Err(Reject::BadLength { len: 0, .. })
    ));
}

#[test]
fn encode_refuses_invalid_messages_and_small_buffers() {
    let mut buf = [0u8; MAX_DATAGRAM];
    let env = Envelope {
        team: TEAM,
        sender: 1,
        destination: 0,
        epoch: 0,
        incarnation: 1,
        seq: 1,
        sent_ns: 0,
    };
    let mut m = sizes::largest(Kind::Plan);
    let n = encode(&env, &m, &key(), &mut buf).unwrap();
    let mut small = vec![0u8; n - 1];
    assert!(matches!(
        encode(&env, &m, &key(), &mut small),
        Err(EncodeError::BufferTooSmall {
            kind: Kind::Plan,
            ..
        })
    ));
    if let Message::Plan(p) = &mut m {
        p.spacing_ns = 0;
    }
    assert!(matches!(
        encode(&env, &m, &key(), &mut buf),
        Err(EncodeError::Invalid {
            kind: Kind::Plan,
            ..
        })
    ));
    if let Message::Plan(p) = &mut m {
        p.spacing_ns = 1;
        p.samples.as_mut_slice()[3].twist.omega = f32::INFINITY;
    }
    let e = encode(&env, &m, &key(), &mut buf).unwrap_err();
    assert!(e.to_string().contains("Plan.samples"), "{e}");
}
