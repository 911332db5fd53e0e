//! The hand-written Plan/Status payload path against bincode's generic path, in the same run:
//! payload encode + decode of the largest Plan and of a Status, and a whole Plan datagram
//! (header, payload, MAC) encoded and decoded (MAC verified) both ways. proto/README.md gives
//! the ratios. Run briefly:
//! `cargo bench -p palanquin-proto --bench payload -- --warm-up-time 1 --measurement-time 3`

use criterion::{Criterion, criterion_group, criterion_main};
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

type Encoder = fn(&Message, &mut [u8]) -> Result<usize, EncodeError>;
type Decoder = fn(Kind, &[u8]) -> Result<Message, PayloadError>;

const PAYLOAD_PATHS: [(&str, Encoder, Decoder); 2] = [
    ("fast", payload::encode, payload::decode),
    ("generic", payload::encode_generic, payload::decode_generic),
];

fn payload_round_trip(c: &mut Criterion) {
    for kind in [Kind::Plan, Kind::Status] {
        let msg = sizes::largest(kind);
        let mut group = c.benchmark_group(format!("payload encode+decode/{kind:?}"));
        for (name, encode, decode) in PAYLOAD_PATHS {
            group.bench_function(name, |b| {
                let mut out = [0u8; MAX_PAYLOAD];
                b.iter(|| {
                    let n = encode(black_box(&msg), &mut out).unwrap();
                    decode(kind, black_box(&out[..n])).unwrap()
                })
            });
        }
        group.finish();
    }
}

type DatagramEncoder = fn(&Envelope, &Message, &TeamKey, &mut [u8]) -> Result<usize, EncodeError>;
type DatagramDecoder = fn(&[u8], &TeamKey) -> Result<(Header, Message), Reject>;

fn datagram_round_trip(c: &mut Criterion) {
    let key = TeamKey::from_bytes([9; 32]);
    let msg = sizes::largest(Kind::Plan);
    let paths: [(&str, DatagramEncoder, DatagramDecoder); 2] = [
        ("fast", codec::encode, codec::decode),
        ("generic", codec::encode_generic, codec::decode_generic),
    ];
    let mut group = c.benchmark_group("datagram seal+verify/Plan");
    for (name, encode, decode) in paths {
        group.bench_function(name, |b| {
            let mut out = [0u8; MAX_DATAGRAM];
            b.iter(|| {
                let n = encode(black_box(&env()), black_box(&msg), &key, &mut out).unwrap();
                decode(black_box(&out[..n]), &key).unwrap()
            })
        });
    }
    group.finish();
}

criterion_group!(benches, payload_round_trip, datagram_round_trip);
criterion_main!(benches);
