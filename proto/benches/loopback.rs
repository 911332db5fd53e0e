//! Publish-to-receive latency over 127.0.0.1: seal, send_to, recv_from, verify + decode, on
//! blocking std sockets in one thread (kernel loopback path included, no scheduler hop).
//! `cargo bench -p palanquin-proto --bench loopback -- --warm-up-time 1 --measurement-time 3`

use criterion::{Criterion, criterion_group, criterion_main};
use palanquin_proto::link::SocketBuilder;
use palanquin_proto::*;
use std::time::Duration;

fn loopback(c: &mut Criterion) {
    let key = TeamKey::from_bytes([9; 32]);
    let b = SocketBuilder::new("127.0.0.1:0".parse().unwrap())
        .recv_buffer(1 << 20)
        .read_timeout(Some(Duration::from_secs(5)));
    let rx = b.build_std().unwrap();
    let tx = b.build_std().unwrap();
    let to = rx.local_addr().unwrap();
    let mut cfg = VerifierConfig::new(1, 9, &[2]);
    cfg.max_age_ns = None;
    let mut v = Verifier::new(key.clone(), &cfg).unwrap();
    let mut sealer = Sealer::new(key, 1, 2, 1);
    let clock = MonotonicClock::new();
    for kind in [Kind::Status, Kind::Plan] {
        let msg = sizes::largest(kind);
        c.bench_function(
            &format!("loopback seal->send->recv->verify/{kind:?}"),
            |bch| {
                let mut out = [0u8; MAX_DATAGRAM];
                let mut inb = [0u8; MAX_DATAGRAM + 1];
                bch.iter(|| {
                    let n = sealer.seal(clock.now_ns(), 0, &msg, &mut out).unwrap();
                    tx.send_to(&out[..n], to).unwrap();
                    let (m, _) = rx.recv_from(&mut inb).unwrap();
                    v.verify(clock.now_ns(), &inb[..m]).unwrap()
                })
            },
        );
    }
}

criterion_group!(benches, loopback);
criterion_main!(benches);
