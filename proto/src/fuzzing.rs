//! The body of the cargo-fuzz target (`fuzz/fuzz_targets/decode.rs`), also run by this
//! crate's property tests so it is compiled and exercised on stable Rust.

use crate::codec::decode;
use crate::header::Header;
use crate::key::TeamKey;
use crate::receive::{Verifier, VerifierConfig};

/// The key the fuzz body uses (fixed, so a fuzzer can learn valid MACs only by chance; the
/// second half of the body re-seals the input to reach the payload decoder anyway).
pub fn fuzz_key() -> TeamKey {
    TeamKey::from_bytes([0x5a; 32])
}

/// Feeds arbitrary bytes to every decoding path: header parsing, stateless decode, the
/// stateful verifier, and the payload decoder directly (by re-sealing the bytes with a valid
/// header and MAC so that MAC failure does not hide payload bugs). Must never panic.
pub fn decode_everything(data: &[u8]) {
    let key = fuzz_key();
    let _ = Header::parse(data);
    let _ = decode(data, &key);
    if let Ok(mut v) = Verifier::new(key.clone(), &VerifierConfig::new(1, 9, &[1, 2, 3])) {
        let _ = v.verify(0, data);
        let _ = v.verify(1, data);
    }
    // Re-seal: first byte picks the kind, the rest is the payload.
    if let Some((&kind, payload)) = data.split_first()
        && payload.len() <= crate::MAX_PAYLOAD
    {
        let mut frame = [0u8; crate::MAX_DATAGRAM];
        let total = crate::HEADER_LEN + payload.len() + crate::mac::MAC_LEN;
        frame[0..2].copy_from_slice(&crate::header::MAGIC);
        frame[2] = crate::PROTOCOL_VERSION;
        frame[3] = kind;
        frame[4..6].copy_from_slice(&1u16.to_le_bytes());
        frame[6..8].copy_from_slice(&1u16.to_le_bytes());
        frame[34..36].copy_from_slice(&(payload.len() as u16).to_le_bytes());
        frame[crate::HEADER_LEN..crate::HEADER_LEN + payload.len()].copy_from_slice(payload);
        let body = crate::HEADER_LEN + payload.len();
        let tag = crate::mac::compute(&key, &frame[..body]);
        frame[body..total].copy_from_slice(&tag);
        if let Ok((_, msg)) = decode(&frame[..total], &key) {
            // Whatever decodes must re-encode to the same bytes (canonical encoding).
            let mut again = [0u8; crate::MAX_DATAGRAM];
            let env = crate::header::Header::parse(&frame[..total])
                .map(|h| h.envelope)
                .ok();
            if let Some(env) = env {
                let n = crate::encode(&env, &msg, &key, &mut again);
                assert_eq!(
                    n.ok().map(|n| &again[..n]),
                    Some(&frame[..total]),
                    "decoded message does not re-encode to the same datagram"
                );
            }
        }
    }
}
