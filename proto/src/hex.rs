//! Lower-case hex of byte strings, and a message's payload in it with its receive time: how a
//! recording's tick holds a hardware value exactly ([`WirePayload`]).

use crate::message::{Kind, Message};

/// Lower-case hex of `bytes`.
pub fn encode(bytes: &[u8]) -> String {
    const DIGITS: &[u8; 16] = b"0123456789abcdef";
    let mut s = String::with_capacity(bytes.len() * 2);
    for b in bytes {
        s.push(char::from(DIGITS[usize::from(b >> 4)]));
        s.push(char::from(DIGITS[usize::from(b & 15)]));
    }
    s
}

/// The bytes of hex string `s` (either case), or what is wrong with it.
pub fn decode(s: &str) -> Result<Vec<u8>, String> {
    if !s.len().is_multiple_of(2) {
        return Err(format!("{} digits, an odd number", s.len()));
    }
    let digit = |c: u8, at: usize| match c {
        b'0'..=b'9' => Ok(c - b'0'),
        b'a'..=b'f' => Ok(c - b'a' + 10),
        b'A'..=b'F' => Ok(c - b'A' + 10),
        _ => Err(format!("byte {at} is {:?}", char::from(c))),
    };
    s.as_bytes()
        .chunks(2)
        .enumerate()
        .map(|(i, p)| Ok(digit(p[0], 2 * i)? << 4 | digit(p[1], 2 * i + 1)?))
        .collect()
}

/// A received message's payload (its bincode, exactly) in hex, with when it arrived.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct WirePayload {
    /// Receive time, ns (the receiver's clock).
    pub received_ns: u64,
    /// Sample number (the receiver's count of this value).
    pub seq: u64,
    /// The payload, hex.
    pub payload: String,
}

impl WirePayload {
    /// `msg`'s payload received at `received_ns` as sample `seq`; `None` if it does not
    /// encode (no message of a fixed-size kind fails).
    pub fn of(msg: &Message, received_ns: u64, seq: u64) -> Option<WirePayload> {
        let mut buf = [0u8; crate::MAX_DATAGRAM];
        let n = crate::payload::encode(msg, &mut buf).ok()?;
        Some(WirePayload {
            received_ns,
            seq,
            payload: encode(&buf[..n]),
        })
    }

    /// The message of kind `kind`, or what is wrong with the payload.
    pub fn message(&self, kind: Kind) -> Result<Message, String> {
        let bytes = decode(&self.payload).map_err(|e| format!("not hex: {e}"))?;
        crate::payload::decode(kind, &bytes)
            .map_err(|e| format!("does not decode as {kind:?}: {e}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hex_round_trips_and_says_what_is_wrong() {
        let all: Vec<u8> = (0..=255).collect();
        assert_eq!(decode(&encode(&all)), Ok(all));
        assert_eq!(encode(&[0x0a, 0xff]), "0aff");
        assert_eq!(decode("0AfF"), Ok(vec![10, 255]));
        assert_eq!(decode("abc"), Err("3 digits, an odd number".into()));
        assert_eq!(decode("zz"), Err("byte 0 is 'z'".into()));
        let lift = crate::message::LiftState {
            height: 0.05,
            load: -3.5,
        };
        let w = WirePayload::of(&lift.into(), 7, 2).unwrap();
        assert_eq!(w.message(Kind::LiftState), Ok(lift.into()));
        assert!(
            w.message(Kind::ArmState)
                .unwrap_err()
                .starts_with("does not decode")
        );
    }
}
