//! The fixed 36-byte datagram header: layout, writing and parsing.
//!
//! All integers are little-endian. Byte layout (offsets in bytes):
//!
//! | offset | size | field         | meaning                                                   |
//! |-------:|-----:|---------------|-----------------------------------------------------------|
//! | 0      | 2    | `magic`       | `b"PQ"` (0x50 0x51)                                       |
//! | 2      | 1    | `version`     | [`PROTOCOL_VERSION`]                                      |
//! | 3      | 1    | `kind`        | [`Kind`] discriminant                                      |
//! | 4      | 2    | `team`        | team id; a datagram for another team is an addressing error |
//! | 6      | 2    | `sender`      | sender id, never 0                                        |
//! | 8      | 2    | `destination` | receiver id, 0 = broadcast to the whole team              |
//! | 10     | 4    | `epoch`       | leadership epoch (raised at every handover)               |
//! | 14     | 4    | `incarnation` | sender's boot counter; never goes backwards               |
//! | 18     | 8    | `seq`         | sequence number, per sender and incarnation               |
//! | 26     | 8    | `sent_ns`     | sender's clock at send time, ns (clocks not synchronised) |
//! | 34     | 2    | `payload_len` | bytes of bincode payload that follow                      |
//!
//! The payload follows at offset 36 and a 16-byte MAC (see [`mac`](crate::mac)) ends the
//! datagram, so a datagram is `36 + payload_len + 16` bytes, at most [`MAX_DATAGRAM`].
//! [`Header::parse`] checks those bounds before anything else.

use crate::mac::MAC_LEN;
use crate::message::Kind;
use crate::reject::Reject;

/// Largest datagram (the paper's IPX packet limit), bytes.
pub const MAX_DATAGRAM: usize = 576;
/// Largest payload that fits, bytes.
pub const MAX_PAYLOAD: usize = MAX_DATAGRAM - HEADER_LEN - MAC_LEN;

/// First two bytes of every datagram.
pub const MAGIC: [u8; 2] = *b"PQ";
/// Wire protocol version; bumped whenever a header or payload layout changes.
pub const PROTOCOL_VERSION: u8 = 4;
/// Size of the fixed header in bytes.
pub const HEADER_LEN: usize = 36;
/// Destination id meaning "every member of the team".
pub const BROADCAST: u16 = 0;

/// What the sender chooses for each datagram: everything in the header except the kind and
/// payload length, which the codec derives from the message.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Envelope {
    /// Team id; receivers drop datagrams of other teams.
    pub team: u16,
    /// Sender's member id (1..=65535; 0 is reserved so that it can never be a valid sender).
    pub sender: u16,
    /// Receiver's member id, or [`BROADCAST`].
    pub destination: u16,
    /// Leadership epoch the sender believes in.
    pub epoch: u32,
    /// Sender's boot counter (see [`incarnation`](crate::incarnation)).
    pub incarnation: u32,
    /// Sequence number, strictly increasing per (sender, incarnation).
    pub seq: u64,
    /// Sender clock at send time, nanoseconds.
    pub sent_ns: u64,
}

/// A parsed header (not yet authenticated unless it came out of [`decode`](crate::decode)).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Header {
    /// Protocol version found on the wire (always [`PROTOCOL_VERSION`] once parsed).
    pub version: u8,
    /// Message kind of the payload.
    pub kind: Kind,
    /// The sender-chosen fields.
    pub envelope: Envelope,
    /// Payload length in bytes.
    pub payload_len: u16,
}

impl Header {
    /// Writes the header into `out` (the first [`HEADER_LEN`] bytes of a datagram).
    pub(crate) fn write(&self, out: &mut [u8; HEADER_LEN]) {
        let e = &self.envelope;
        out[0..2].copy_from_slice(&MAGIC);
        out[2] = self.version;
        out[3] = self.kind as u8;
        out[4..6].copy_from_slice(&e.team.to_le_bytes());
        out[6..8].copy_from_slice(&e.sender.to_le_bytes());
        out[8..10].copy_from_slice(&e.destination.to_le_bytes());
        out[10..14].copy_from_slice(&e.epoch.to_le_bytes());
        out[14..18].copy_from_slice(&e.incarnation.to_le_bytes());
        out[18..26].copy_from_slice(&e.seq.to_le_bytes());
        out[26..34].copy_from_slice(&e.sent_ns.to_le_bytes());
        out[34..36].copy_from_slice(&self.payload_len.to_le_bytes());
    }

    /// Parses the header of a whole datagram and checks that its length matches
    /// `HEADER_LEN + payload_len + MAC_LEN`. Does not authenticate.
    pub fn parse(datagram: &[u8]) -> Result<Header, Reject> {
        let min = HEADER_LEN + MAC_LEN;
        if datagram.len() > MAX_DATAGRAM {
            return Err(Reject::BadLength {
                len: datagram.len(),
                expected: MAX_DATAGRAM,
            });
        }
        let Some(h) = datagram.first_chunk::<HEADER_LEN>() else {
            return Err(Reject::BadLength {
                len: datagram.len(),
                expected: min,
            });
        };
        if h[0..2] != MAGIC {
            return Err(Reject::BadMagic {
                found: [h[0], h[1]],
            });
        }
        if h[2] != PROTOCOL_VERSION {
            return Err(Reject::BadVersion { found: h[2] });
        }
        let kind = Kind::from_u8(h[3]).ok_or(Reject::BadKind { found: h[3] })?;
        let u16_at = |i: usize| u16::from_le_bytes([h[i], h[i + 1]]);
        let u32_at = |i: usize| u32::from_le_bytes([h[i], h[i + 1], h[i + 2], h[i + 3]]);
        let u64_at = |i: usize| {
            let mut b = [0u8; 8];
            b.copy_from_slice(&h[i..i + 8]);
            u64::from_le_bytes(b)
        };
        let payload_len = u16_at(34);
        let expected = HEADER_LEN + payload_len as usize + MAC_LEN;
        if datagram.len() != expected {
            return Err(Reject::BadLength {
                len: datagram.len(),
                expected,
            });
        }
        Ok(Header {
            version: h[2],
            kind,
            envelope: Envelope {
                team: u16_at(4),
                sender: u16_at(6),
                destination: u16_at(8),
                epoch: u32_at(10),
                incarnation: u32_at(14),
                seq: u64_at(18),
                sent_ns: u64_at(26),
            },
            payload_len,
        })
    }
}
