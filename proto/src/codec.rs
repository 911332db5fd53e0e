//! Stateless framing of whole datagrams: header, payload, MAC.
//!
//! [`encode`] writes into the caller's buffer and never allocates: the payload (validated and
//! written by [`payload`]), then the header that states its kind and length,
//! then the MAC over both. [`decode`] never panics, for any input: it checks length bounds,
//! magic, version, kind and the payload length against the datagram length
//! ([`Header::parse`]), then the MAC (before looking at the payload), then hands the payload
//! to [`payload::decode`], whose refusals become
//! [`Reject::BadPayload`]. Team, roster, sequence, epoch and age are the stateful
//! [`Verifier`](crate::Verifier)'s job.

use crate::header::{Envelope, HEADER_LEN, Header, PROTOCOL_VERSION};
pub use crate::header::{MAX_DATAGRAM, MAX_PAYLOAD};
use crate::key::TeamKey;
use crate::mac::{self, MAC_LEN};
use crate::message::{Kind, Message};
use crate::payload;
pub use crate::payload::EncodeError;
use crate::reject::{PayloadError, Reject};

/// Encodes `msg` with the header fields `env`, sealed with `key`, into `out`. Returns the
/// datagram length. Does not allocate. On an error `out` may hold part of a datagram.
pub fn encode(
    env: &Envelope,
    msg: &Message,
    key: &TeamKey,
    out: &mut [u8],
) -> Result<usize, EncodeError> {
    encode_with(env, msg, key, out, payload::encode)
}

/// Parses, authenticates and decodes one datagram. Never panics.
pub fn decode(datagram: &[u8], key: &TeamKey) -> Result<(Header, Message), Reject> {
    decode_with(datagram, key, payload::decode)
}

/// [`encode`] with the payload written by bincode only (see
/// [`payload::encode_generic`](crate::payload::encode_generic)): the `payload` benchmark's
/// reference.
#[doc(hidden)]
pub fn encode_generic(
    env: &Envelope,
    msg: &Message,
    key: &TeamKey,
    out: &mut [u8],
) -> Result<usize, EncodeError> {
    encode_with(env, msg, key, out, payload::encode_generic)
}

/// [`decode`] with the payload read by bincode only (see
/// [`payload::decode_generic`](crate::payload::decode_generic)): the `payload` benchmark's
/// reference.
#[doc(hidden)]
pub fn decode_generic(datagram: &[u8], key: &TeamKey) -> Result<(Header, Message), Reject> {
    decode_with(datagram, key, payload::decode_generic)
}

type PayloadEncoder = fn(&Message, &mut [u8]) -> Result<usize, EncodeError>;
type PayloadDecoder = fn(Kind, &[u8]) -> Result<Message, PayloadError>;

fn encode_with(
    env: &Envelope,
    msg: &Message,
    key: &TeamKey,
    out: &mut [u8],
    encode_payload: PayloadEncoder,
) -> Result<usize, EncodeError> {
    let kind = msg.kind();
    let too_small = EncodeError::BufferTooSmall {
        available: out.len(),
        kind,
    };
    let cap = out.len().min(MAX_DATAGRAM);
    // A buffer without room for header and MAC leaves the payload none: the payload encoder
    // still validates first, so an invalid message is reported as such whatever the buffer.
    let room = out
        .get_mut(HEADER_LEN..cap.saturating_sub(MAC_LEN))
        .unwrap_or_default();
    let n = encode_payload(msg, room).map_err(|e| match e {
        EncodeError::BufferTooSmall { .. } => too_small,
        invalid => invalid,
    })?;
    let header = Header {
        version: PROTOCOL_VERSION,
        kind,
        envelope: *env,
        // n <= MAX_PAYLOAD < 65536 by construction of `room`.
        payload_len: n as u16,
    };
    let (head, _) = out.split_first_chunk_mut::<HEADER_LEN>().ok_or(too_small)?;
    header.write(head);
    let body = HEADER_LEN + n;
    let tag = mac::compute(key, &out[..body]);
    out[body..body + MAC_LEN].copy_from_slice(&tag);
    Ok(body + MAC_LEN)
}

fn decode_with(
    datagram: &[u8],
    key: &TeamKey,
    decode_payload: PayloadDecoder,
) -> Result<(Header, Message), Reject> {
    let header = Header::parse(datagram)?;
    check_mac(&header, datagram, key)?;
    let msg = open_payload(&header, datagram, decode_payload)?;
    Ok((header, msg))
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

/// Decodes the payload of a datagram whose header `Header::parse` accepted (its MAC checked
/// or vouched for).
pub(crate) fn decode_body(header: &Header, datagram: &[u8]) -> Result<Message, Reject> {
    open_payload(header, datagram, payload::decode)
}

fn open_payload(
    header: &Header,
    datagram: &[u8],
    decode_payload: PayloadDecoder,
) -> Result<Message, Reject> {
    let end = HEADER_LEN + header.payload_len as usize;
    let bytes = datagram.get(HEADER_LEN..end).ok_or(Reject::BadLength {
        len: datagram.len(),
        expected: end + MAC_LEN,
    })?;
    decode_payload(header.kind, bytes).map_err(|error| Reject::BadPayload {
        kind: header.kind,
        error,
    })
}
