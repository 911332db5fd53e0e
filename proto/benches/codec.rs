//! encode + MAC and verify + decode for each kind at its largest, plus the stateful verifier.
//! Run briefly: `cargo bench -p palanquin-proto --bench codec -- --warm-up-time 1 --measurement-time 3`

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use palanquin_proto::*;
use std::hint::black_box;

fn env() -> Envelope {
    Envelope {
        team: 1,
        sender: 2,
        destination: 0,
        epoch: 3,
        incarnation: 4,
        seq: 5,
        sent_ns: 6,
    }
}

fn codec(c: &mut Criterion) {
    let key = TeamKey::from_bytes([9; 32]);
    for &kind in Kind::ALL {
        let msg = sizes::largest(kind);
        let mut buf = [0u8; MAX_DATAGRAM];
        let n = encode(&env(), &msg, &key, &mut buf).unwrap();
        c.bench_function(&format!("encode+mac/{kind:?} ({n} B)"), |b| {
            let mut out = [0u8; MAX_DATAGRAM];
            b.iter(|| encode(black_box(&env()), black_box(&msg), &key, &mut out).unwrap())
        });
        let datagram = buf[..n].to_vec();
        c.bench_function(&format!("verify+decode/{kind:?} ({n} B)"), |b| {
            b.iter(|| decode(black_box(&datagram), &key).unwrap())
        });
    }
}

fn verifier(c: &mut Criterion) {
    let key = TeamKey::from_bytes([9; 32]);
    let mut cfg = VerifierConfig::new(1, 9, &[2]);
    cfg.max_age_ns = None;
    let mut v = Verifier::new(key.clone(), &cfg).unwrap();
    let mut sealer = Sealer::new(key, 1, 2, 1);
    let msg = sizes::largest(Kind::Status);
    let mut t = 0u64;
    c.bench_function("verifier (stateful, Status)", |b| {
        b.iter_batched(
            || {
                t += 20_000_000;
                let mut buf = [0u8; MAX_DATAGRAM];
                let n = sealer.seal(t, 0, &msg, &mut buf).unwrap();
                (buf, n, t)
            },
            |(buf, n, t)| v.verify(t + 1_000, &buf[..n]).unwrap(),
            BatchSize::SmallInput,
        )
    });
}

criterion_group!(benches, codec, verifier);
criterion_main!(benches);
