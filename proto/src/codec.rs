//! Stateless encode and decode of whole datagrams: header, bincode payload, MAC.
//!
//! [`encode`] writes into the caller's buffer and never allocates. [`decode`] never panics,
//! for any input: it checks length bounds, magic, version, kind, the payload length against
//! the datagram length, the MAC (before looking at the payload), then decodes the payload,
//! refusing unknown enum tags, over-long lists, trailing bytes and non-finite floats.
//! Team, roster, sequence, epoch and age are the stateful [`Verifier`](crate::Verifier)'s job.
//! Plan and Status payloads, the bus's steady traffic, take a hand-written path that writes
//! and reads bincode's exact bytes (tested against it) and hands every other case to bincode.

use crate::header::{Envelope, HEADER_LEN, Header, PROTOCOL_VERSION};
use crate::key::TeamKey;
use crate::mac::{self, MAC_LEN};
use crate::message::{Kind, Message};
use crate::reject::{PayloadError, Reject};
use bincode::error::DecodeError;

/// Largest datagram (the paper's IPX packet limit), bytes.
pub const MAX_DATAGRAM: usize = 576;
/// Largest payload that fits, bytes.
pub const MAX_PAYLOAD: usize = MAX_DATAGRAM - HEADER_LEN - MAC_LEN;

/// bincode configuration of every payload: little-endian, fixed-width integers, so each
/// field's size is known and the largest message of a kind has a fixed size.
pub(crate) const CONFIG: bincode::config::Configuration<
    bincode::config::LittleEndian,
    bincode::config::Fixint,
> = bincode::config::standard()
    .with_little_endian()
    .with_fixed_int_encoding();

/// Why a message could not be encoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum EncodeError {
    /// The output buffer cannot hold the datagram.
    #[error("output buffer of {available} bytes too small for a {kind:?} datagram")]
    BufferTooSmall {
        /// Buffer length.
        available: usize,
        /// Kind being encoded.
        kind: Kind,
    },
    /// The message holds a value the protocol does not allow (e.g. NaN).
    #[error("invalid {kind:?} message: {error}")]
    Invalid {
        /// Kind being encoded.
        kind: Kind,
        /// What is wrong.
        error: PayloadError,
    },
}

/// Checks that apply to both directions: finite floats and consistent fields.
pub(crate) fn validate(msg: &Message) -> Result<(), PayloadError> {
    if let Some(field) = msg.non_finite() {
        return Err(PayloadError::NonFinite { field });
    }
    if let Message::Plan(p) = msg
        && p.samples.len() >= 2
        && p.spacing_ns == 0
    {
        return Err(PayloadError::Invalid(
            "Plan.spacing_ns must be > 0 with two or more samples",
        ));
    }
    Ok(())
}

/// Encodes `msg` with the header fields `env`, sealed with `key`, into `out`. Returns the
/// datagram length. Does not allocate. On an error `out` may hold part of a datagram.
pub fn encode(
    env: &Envelope,
    msg: &Message,
    key: &TeamKey,
    out: &mut [u8],
) -> Result<usize, EncodeError> {
    let kind = msg.kind();
    let too_small = EncodeError::BufferTooSmall {
        available: out.len(),
        kind,
    };
    let cap = out.len().min(MAX_DATAGRAM);
    // The hot kinds' fast encoder writes only valid messages that fit; anything else takes
    // the checks and bincode, which decide the error.
    let fast = match out.get_mut(HEADER_LEN..cap.saturating_sub(MAC_LEN)) {
        Some(payload) => crate::fast_codec::try_encode(msg, payload),
        None => None,
    };
    let n = match fast {
        Some(n) => n,
        None => {
            validate(msg).map_err(|error| EncodeError::Invalid { kind, error })?;
            if cap < HEADER_LEN + MAC_LEN {
                return Err(too_small);
            }
            msg.encode_payload(&mut out[HEADER_LEN..cap - MAC_LEN])
                .map_err(|_| too_small)?
        }
    };
    let header = Header {
        version: PROTOCOL_VERSION,
        kind,
        envelope: *env,
        // n <= MAX_PAYLOAD < 65536 by construction of `cap`.
        payload_len: n as u16,
    };
    let (head, _) = out.split_first_chunk_mut::<HEADER_LEN>().ok_or(too_small)?;
    header.write(head);
    let body = HEADER_LEN + n;
    let tag = mac::compute(key, &out[..body]);
    out[body..body + MAC_LEN].copy_from_slice(&tag);
    Ok(body + MAC_LEN)
}

/// Parses, authenticates and decodes one datagram. Never panics.
pub fn decode(datagram: &[u8], key: &TeamKey) -> Result<(Header, Message), Reject> {
    let header = Header::parse(datagram)?;
    let msg = open(&header, datagram, key)?;
    Ok((header, msg))
}

/// MAC check and payload decode of a datagram whose header `Header::parse` accepted.
pub(crate) fn open(header: &Header, datagram: &[u8], key: &TeamKey) -> Result<Message, Reject> {
    check_mac(header, datagram, key)?;
    decode_body(header, datagram)
}

/// Verifies the MAC of a datagram whose header `Header::parse` accepted.
pub(crate) fn check_mac(header: &Header, datagram: &[u8], key: &TeamKey) -> Result<(), Reject> {
    let body_len = HEADER_LEN + header.payload_len as usize;
    let bad_len = Reject::BadLength {
        len: datagram.len(),
        expected: body_len + MAC_LEN,
    };
    let body = datagram.get(..body_len).ok_or(bad_len)?;
    let tag: &[u8; MAC_LEN] = datagram
        .get(body_len..)
        .and_then(|t| t.try_into().ok())
        .ok_or(bad_len)?;
    if mac::verify(key, body, tag) {
        Ok(())
    } else {
        Err(Reject::BadMac)
    }
}

/// Decodes and validates the payload of a datagram whose header `Header::parse` accepted.
pub(crate) fn decode_body(header: &Header, datagram: &[u8]) -> Result<Message, Reject> {
    let bad = |error| Reject::BadPayload {
        kind: header.kind,
        error,
    };
    let end = HEADER_LEN + header.payload_len as usize;
    let payload = datagram.get(HEADER_LEN..end).ok_or(Reject::BadLength {
        len: datagram.len(),
        expected: end + MAC_LEN,
    })?;
    // The hot kinds' fast decoder accepts only what the validation below would accept.
    let (msg, used, valid) = match crate::fast_codec::try_decode(header.kind, payload) {
        Some((msg, used)) => (msg, used, true),
        None => {
            let (msg, used) =
                Message::decode_payload(header.kind, payload).map_err(|e| bad(payload_error(e)))?;
            (msg, used, false)
        }
    };
    if used != payload.len() {
        return Err(bad(PayloadError::TrailingBytes {
            count: payload.len() - used,
        }));
    }
    if !valid {
        validate(&msg).map_err(bad)?;
    }
    Ok(msg)
}

fn payload_error(e: DecodeError) -> PayloadError {
    match e {
        DecodeError::UnexpectedEnd { .. } => PayloadError::Truncated,
        DecodeError::UnexpectedVariant {
            type_name, found, ..
        } => PayloadError::UnknownTag { type_name, found },
        DecodeError::Other(s) if s == crate::bounded::LIST_TOO_LONG => PayloadError::ListTooLong,
        DecodeError::Other(s) => PayloadError::Invalid(s),
        _ => PayloadError::Invalid("malformed payload"),
    }
}
