//! The verifier's sequence counters against a naive model, over random arrival orders with
//! duplicates, gaps and long delays (fixed seed).

use palanquin_proto::*;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use std::collections::BTreeSet;

proptest! {
    #![proptest_config(Config {
        cases: 2_000,
        rng_seed: RngSeed::Fixed(0x5eed_0004),
        failure_persistence: None,
        ..Config::default()
    })]

    #[test]
    fn counters_match_a_naive_model(arrivals in prop::collection::vec(1u64..400, 1..300)) {
        let key = TeamKey::from_bytes([8; 32]);
        let mut cfg = VerifierConfig::new(1, 9, &[2]);
        cfg.max_age_ns = None;
        let mut verifier = Verifier::new(key.clone(), &cfg).unwrap();
        // What a latest-value consumer holds: the newest accepted that is not `Reordered`.
        let mut newest = None;
        let msg: Message = Leave { member: 2 }.into();

        let mut accepted = BTreeSet::new();
        let mut highest: Option<u64> = None;
        let mut first = 0;
        let (mut dups, mut outside, mut reordered) = (0u64, 0u64, 0u64);
        for (i, &seq) in arrivals.iter().enumerate() {
            let env = Envelope {
                team: 1, sender: 2, destination: 0, epoch: 0, incarnation: 1, seq, sent_ns: 0,
            };
            let mut buf = [0u8; MAX_DATAGRAM];
            let n = encode(&env, &msg, &key, &mut buf).unwrap();
            let got = verifier.verify(i as u64, &buf[..n]);
            if let Ok(a) = &got && a.order != Order::Reordered {
                newest = Some(a.header.envelope.seq);
            }
            // Model.
            // Below the window nothing can be judged, seen or not: that check comes first.
            let expect = if highest.is_some_and(|h| h >= seq + 128) {
                outside += 1;
                Err(RejectReason::OutsideWindow)
            } else if accepted.contains(&seq) {
                dups += 1;
                Err(RejectReason::Replayed)
            } else {
                if highest.is_none() {
                    first = seq;
                } else if highest.is_some_and(|h| seq < h) {
                    reordered += 1;
                }
                accepted.insert(seq);
                highest = highest.max(Some(seq));
                Ok(())
            };
            prop_assert_eq!(got.map(|_| ()).map_err(|r| r.reason()), expect, "seq {}", seq);
        }
        let h = highest.unwrap();
        let lost = (first + 1..=h).filter(|s| !accepted.contains(s)).count() as u64;
        let s = *verifier.stats(2).unwrap();
        prop_assert_eq!(s.received, accepted.len() as u64);
        prop_assert_eq!(s.duplicated(), dups);
        prop_assert_eq!(s.rejected.get(RejectReason::OutsideWindow), outside);
        prop_assert_eq!(s.reordered, reordered);
        prop_assert_eq!(s.lost, lost);
        // Dropping what the verifier marks reordered keeps the highest sequence number accepted.
        prop_assert_eq!(newest, Some(h));
    }
}
