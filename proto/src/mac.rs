//! The datagram MAC: keyed BLAKE3 over header and payload, truncated to 16 bytes, compared in
//! constant time.
//!
//! 128 bits of tag leave forgery at 2^-128 per attempt. BLAKE3 in keyed mode is a PRF, so its
//! truncation is a sound MAC. The key is not the raw team key but one derived from it for this
//! purpose only (see [`TeamKey`]).

use crate::key::TeamKey;

/// Bytes of MAC at the end of every datagram.
pub const MAC_LEN: usize = 16;

/// The MAC of `data` under `key`.
pub fn compute(key: &TeamKey, data: &[u8]) -> [u8; MAC_LEN] {
    let hash = blake3::keyed_hash(key.mac_key(), data);
    let mut tag = [0u8; MAC_LEN];
    tag.copy_from_slice(&hash.as_bytes()[..MAC_LEN]);
    tag
}

/// Whether `tag` is the MAC of `data` under `key`, in time independent of where they differ.
pub fn verify(key: &TeamKey, data: &[u8], tag: &[u8; MAC_LEN]) -> bool {
    constant_time_eq(&compute(key, data), tag)
}

/// Compares without an early exit; `black_box` keeps the optimiser from adding one.
fn constant_time_eq(a: &[u8; MAC_LEN], b: &[u8; MAC_LEN]) -> bool {
    let mut diff = 0u8;
    for (x, y) in a.iter().zip(b) {
        diff |= x ^ y;
    }
    core::hint::black_box(diff) == 0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn any_flipped_bit_fails_verification() {
        let key = TeamKey::from_bytes([7; 32]);
        let data = b"header and payload";
        let tag = compute(&key, data);
        assert!(verify(&key, data, &tag));
        for byte in 0..MAC_LEN {
            for bit in 0..8 {
                let mut bad = tag;
                bad[byte] ^= 1 << bit;
                assert!(!verify(&key, data, &bad), "byte {byte} bit {bit}");
            }
        }
        assert!(!verify(&TeamKey::from_bytes([8; 32]), data, &tag));
    }
}
