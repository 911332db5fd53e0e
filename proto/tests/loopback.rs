//! Real sockets on 127.0.0.1: two publisher threads at 200 Hz and one
//! subscriber exchange 1 200 datagrams with exact counters; a forged and a replayed datagram
//! injected into the stream are refused and counted. Outcomes only, no timing assertions.

use palanquin_proto::link::{Event, SocketBuilder, Subscriber};
use palanquin_proto::loopback::{self, LoopbackConfig, PUBLISHER_IDS};
use palanquin_proto::*;
use palanquin_rt::capability::{Capability, skip};
use std::time::Duration;

#[test]
fn two_publishers_at_200_hz_exact_counters_forged_and_replayed_rejected() {
    let config = LoopbackConfig::default();
    assert_eq!(config.rate_hz, 200.0);
    let n = config.messages_per_publisher;
    assert!(2 * n > 1000);
    let report = loopback::run(&config).unwrap();
    let table = report.table();
    assert!(report.complete, "run did not complete:\n{table}");
    assert!(report.injected, "{table}");
    for (id, s) in &report.publishers {
        assert_eq!(s.sealed, n, "publisher {id}\n{table}");
        assert_eq!(s.send_errors, 0, "{table}");
        // Publisher 1 also feeds the tap.
        let peers = if *id == PUBLISHER_IDS[0] { 2 } else { 1 };
        assert_eq!(s.sent, n * peers, "{table}");
    }
    for (id, s) in &report.senders {
        assert_eq!(s.received, n, "sender {id}\n{table}");
        assert_eq!(s.lost, 0, "{table}");
        assert_eq!(s.reordered, 0, "{table}");
        assert_eq!(s.restarts, 0, "{table}");
        let expected_dups = u64::from(*id == PUBLISHER_IDS[0]);
        assert_eq!(s.duplicated(), expected_dups, "{table}");
        assert_eq!(s.rejected.total(), expected_dups, "{table}");
    }
    assert_eq!(report.senders.len(), 2);
    assert_eq!(report.unattributed.get(RejectReason::BadMac), 1, "{table}");
    assert_eq!(report.unattributed.total(), 1, "{table}");
    assert_eq!(report.latest_seq, vec![(1, n), (2, n)], "{table}");
    assert_eq!(report.latencies_ns.len() as u64, 2 * n);
    assert!(table.contains("bad_mac: 1"), "{table}");
}

#[test]
fn ipv6_loopback_subscriber_accepts_and_counts() {
    let b = SocketBuilder::new("[::1]:0".parse().unwrap())
        .dscp(palanquin_proto::link::DSCP_EF)
        .read_timeout(Some(Duration::from_secs(10)));
    let (rx, tx) = match (b.build_std(), b.build_std()) {
        (Ok(rx), Ok(tx)) => (rx, tx),
        (rx, tx) => {
            let why = rx.err().or(tx.err()).map(|e| e.to_string());
            skip(Capability::Ipv6Loopback, why.unwrap_or_default());
            return;
        }
    };
    let key = TeamKey::from_bytes([6; 32]);
    let to = rx.local_addr().unwrap();
    let v = Verifier::new(key.clone(), &VerifierConfig::new(5, 2, &[1])).unwrap();
    let clock = ManualClock::new(1_000);
    let mut sub = Subscriber::new(rx, v, clock.clone());
    let mut sealer = Sealer::new(key, 5, 1, 1);
    let mut buf = [0u8; MAX_DATAGRAM];
    let mut sent = Vec::new();
    for i in 0..20u64 {
        let n = sealer
            .seal(i * 1_000_000, 0, &Leave { member: 1 }.into(), &mut buf)
            .unwrap();
        sent.push(buf[..n].to_vec());
        tx.send_to(&buf[..n], to).unwrap();
    }
    tx.send_to(&sent[3], to).unwrap();
    let mut accepted = 0;
    let mut rejected = Vec::new();
    for _ in 0..21 {
        clock.advance(1_000_000);
        match sub.recv().unwrap().expect("datagram within 10 s") {
            Event::Accepted { from, .. } => {
                assert_eq!(from, tx.local_addr().unwrap());
                accepted += 1;
            }
            Event::Rejected { reject, .. } => rejected.push(reject),
        }
    }
    assert_eq!(accepted, 20);
    assert_eq!(rejected, vec![Reject::Replayed { seq: 4 }]);
    assert_eq!(sub.stats(1).unwrap().duplicated(), 1);
}
