//! Payloads: the bytes between a datagram's header and its MAC, for every [`Kind`].
//!
//! What this module guarantees (and no other module of the crate encodes or decodes a
//! payload):
//! - **One wire form.** A payload is the message in bincode 2.0.1 with this module's
//!   configuration: little-endian, fixed-width integers, so every field has a fixed size and
//!   the largest message of a kind has a fixed size. Lists are
//!   [`BoundedList`](crate::BoundedList)s (a `u16` count, then the elements); the kind is not
//!   in the payload (the header carries it).
//! - **One set of rules.** [`validate`] holds every rule beyond the layout (finite floats,
//!   consistent fields). [`encode`] refuses what it refuses before writing, and
//!   [`decode`] applies it to whatever it read, so both directions and both decoding paths
//!   refuse the same messages with the same [`PayloadError`].
//! - **No allocation when encoding**: [`encode`] writes into the caller's buffer.
//! - **No panic when decoding**, for any input: [`decode`] refuses a short payload, an unknown
//!   enum tag, undefined flag bits, an over-long list, trailing bytes and whatever [`validate`]
//!   refuses, each as a typed [`PayloadError`].
//! - **The same bytes on the fast path.** [`Plan`](crate::Plan) and [`Status`](crate::Status),
//!   the bus's steady traffic, are written and read by a hand-written codec (the private
//!   `fast` module) that produces and reads bincode's exact bytes; it only handles the layout
//!   and hands every case it cannot handle to bincode, which decides the error. This module's
//!   tests check that both paths agree byte for byte and value for value, on valid and on
//!   arbitrary input; [`encode_generic`] and [`decode_generic`] are the bincode-only paths they
//!   (and the `payload` benchmark) compare against.

mod fast;
mod valid;

pub use valid::validate;

use crate::message::{Kind, Message};
use crate::reject::PayloadError;
use bincode::error::DecodeError;

/// bincode configuration of every payload: little-endian, fixed-width integers, so each
/// field's size is known and the largest message of a kind has a fixed size.
const CONFIG: bincode::config::Configuration<
    bincode::config::LittleEndian,
    bincode::config::Fixint,
> = bincode::config::standard()
    .with_little_endian()
    .with_fixed_int_encoding();

/// Why a message could not be encoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum EncodeError {
    /// The output buffer cannot hold the datagram ([`crate::encode`]) or the payload
    /// ([`encode`]).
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

/// Writes `msg`'s payload at the start of `out`; returns its length. Does not allocate. A
/// message that [`validate`] refuses is an [`EncodeError::Invalid`] and nothing is written;
/// too small a buffer is [`EncodeError::BufferTooSmall`] (and `out` may hold part of the
/// payload).
pub fn encode(msg: &Message, out: &mut [u8]) -> Result<usize, EncodeError> {
    encode_by(msg, out, fast::encode)
}

/// Reads the payload of a `kind` message that fills `payload` exactly. Never panics.
pub fn decode(kind: Kind, payload: &[u8]) -> Result<Message, PayloadError> {
    decode_by(kind, payload, fast::decode)
}

/// [`encode`] through bincode only, without the fast path: the same bytes and errors (the
/// reference of this module's tests and of the `payload` benchmark).
#[doc(hidden)]
pub fn encode_generic(msg: &Message, out: &mut [u8]) -> Result<usize, EncodeError> {
    encode_by(msg, out, |_, _| None)
}

/// [`decode`] through bincode only, without the fast path: the same answers (the reference of
/// this module's tests and of the `payload` benchmark).
#[doc(hidden)]
pub fn decode_generic(kind: Kind, payload: &[u8]) -> Result<Message, PayloadError> {
    decode_by(kind, payload, |_, _| None)
}

/// Validates, then writes with `fast` if it can, else with bincode.
fn encode_by(
    msg: &Message,
    out: &mut [u8],
    fast: impl FnOnce(&Message, &mut [u8]) -> Option<usize>,
) -> Result<usize, EncodeError> {
    let kind = msg.kind();
    validate(msg).map_err(|error| EncodeError::Invalid { kind, error })?;
    if let Some(n) = fast(msg, out) {
        return Ok(n);
    }
    // Our types' encoders fail only when the writer runs out of room.
    bincode::encode_into_slice(msg, &mut *out, CONFIG).map_err(|_| EncodeError::BufferTooSmall {
        available: out.len(),
        kind,
    })
}

/// Reads with `fast` if it can, else with bincode; then the checks every path shares.
fn decode_by(
    kind: Kind,
    payload: &[u8],
    fast: impl FnOnce(Kind, &[u8]) -> Option<(Message, usize)>,
) -> Result<Message, PayloadError> {
    let (msg, used) = match fast(kind, payload) {
        Some(read) => read,
        None => {
            bincode::decode_from_slice_with_context(payload, CONFIG, kind).map_err(payload_error)?
        }
    };
    if used != payload.len() {
        return Err(PayloadError::TrailingBytes {
            count: payload.len() - used,
        });
    }
    validate(&msg)?;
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

#[cfg(test)]
mod tests {
    use super::fast::{PLAN_HEAD, SAMPLE_LEN, STATUS_LEN};
    use super::*;
    use crate::bounded::BoundedList;
    use crate::message::*;
    use proptest::prelude::*;

    /// bincode's own reading of `bytes` as a `kind` payload (layout only, no rules).
    fn bincode_read(kind: Kind, bytes: &[u8]) -> Result<(Message, usize), DecodeError> {
        bincode::decode_from_slice_with_context(bytes, CONFIG, kind)
    }

    /// The fast reader declines exactly what bincode cannot read, and reads the rest as
    /// bincode does; the whole decode then answers the same on both paths. Debug text
    /// compares NaN payloads too (PartialEq would not).
    fn same(kind: Kind, bytes: &[u8]) {
        let fast = fast::decode(kind, bytes);
        let slow = bincode_read(kind, bytes);
        match (&fast, &slow) {
            (Some(f), Ok(s)) => assert_eq!(format!("{f:?}"), format!("{s:?}")),
            (None, Err(_)) => {}
            (Some(f), Err(e)) => panic!("fast read {f:?} where bincode refused: {e}"),
            (None, Ok(s)) => panic!("fast declined {s:?}, which bincode reads"),
        }
        assert_eq!(
            format!("{:?}", decode(kind, bytes)),
            format!("{:?}", decode_generic(kind, bytes))
        );
    }

    fn plan_of(id: u32, t0: u64, sp: u32, v: &[f32]) -> Plan {
        let mut samples = BoundedList::new();
        for c in v.chunks_exact(6) {
            samples
                .push(PlanSample {
                    pose: Pose2 {
                        x: c[0],
                        y: c[1],
                        theta: c[2],
                    },
                    twist: Twist2 {
                        vx: c[3],
                        vy: c[4],
                        omega: c[5],
                    },
                })
                .unwrap();
        }
        Plan {
            plan_id: id,
            t0_ns: t0,
            spacing_ns: sp,
            samples,
        }
    }

    #[test]
    fn a_full_plan_and_a_status_take_the_fast_path_and_match_bincode() {
        let v: Vec<f32> = (0..6 * MAX_PLAN_SAMPLES)
            .map(|i| i as f32 * 0.37 - 5.0)
            .collect();
        let p = plan_of(7, 123_456_789_012, 100_000_000, &v);
        let mut buf = [0u8; 600];
        let n = bincode::encode_into_slice(p, &mut buf, CONFIG).unwrap();
        assert_eq!(n, PLAN_HEAD + MAX_PLAN_SAMPLES * SAMPLE_LEN);
        let (m, used) = fast::decode(Kind::Plan, &buf[..n]).expect("fast path");
        assert_eq!((m, used), (Message::Plan(p), n));
        let mut fast = [0u8; 600];
        assert_eq!(fast::encode(&Message::Plan(p), &mut fast), Some(n));
        assert_eq!(fast[..n], buf[..n]);
        assert_eq!(
            fast::encode(&Message::Plan(p), &mut fast[..n - 1]),
            None,
            "no room"
        );
        let s = Status {
            pose: Pose2 {
                x: 1.0,
                y: -2.0,
                theta: 0.5,
            },
            twist: Twist2 {
                vx: 0.1,
                vy: 0.2,
                omega: -0.3,
            },
            arm: ArmPose {
                x_a: 0.01,
                y_a: 0.4,
                theta_a: -0.02,
            },
            wrench: Wrench {
                fx: 3.0,
                fy: 44.0,
                mz: -1.5,
            },
            role: Role::Follower,
            plan_id: 9,
            plan_age_ns: 20_000_000,
            flags: StatusFlags::HOLDING.union(StatusFlags::PLAN_STALE),
            health: Health::Degraded,
            phase: TaskPhase::Carry,
            phase_epoch: 0x0a0b_0c0d,
        };
        let n = bincode::encode_into_slice(s, &mut buf, CONFIG).unwrap();
        assert_eq!(n, STATUS_LEN);
        let mut fast = [0u8; STATUS_LEN];
        assert_eq!(fast::encode(&Message::Status(s), &mut fast), Some(n));
        assert_eq!(fast[..], buf[..n]);
        let (m, used) = fast::decode(Kind::Status, &buf[..n + 5]).expect("fast path");
        assert_eq!(
            (m, used),
            (Message::Status(s), n),
            "trailing bytes are not used"
        );
        assert_eq!(
            decode(Kind::Status, &buf[..n + 5]),
            Err(PayloadError::TrailingBytes { count: 5 })
        );
    }

    #[test]
    fn malformed_payloads_are_left_to_bincode_and_the_rules_apply_on_both_paths() {
        let p = plan_of(1, 2, 3, &[0.5; 12]);
        let mut buf = [0u8; 100];
        let n = bincode::encode_into_slice(p, &mut buf, CONFIG).unwrap();
        assert!(
            fast::decode(Kind::Plan, &buf[..n - 1]).is_none(),
            "truncated"
        );
        assert_eq!(
            decode(Kind::Plan, &buf[..n - 1]),
            Err(PayloadError::Truncated)
        );
        let mut long = [0u8; 600];
        long[..n].copy_from_slice(&buf[..n]);
        long[16..18].copy_from_slice(&(MAX_PLAN_SAMPLES as u16 + 1).to_le_bytes());
        let end = PLAN_HEAD + (MAX_PLAN_SAMPLES + 1) * SAMPLE_LEN;
        assert!(
            fast::decode(Kind::Plan, &long[..end]).is_none(),
            "over-long list"
        );
        assert_eq!(
            decode(Kind::Plan, &long[..end]),
            Err(PayloadError::ListTooLong)
        );
        // Layout fine, rules broken: read on the fast path, refused by the shared rules.
        let mut nan = buf;
        nan[PLAN_HEAD + 4..PLAN_HEAD + 8].copy_from_slice(&f32::NAN.to_le_bytes());
        assert!(fast::decode(Kind::Plan, &nan[..n]).is_some());
        for d in [decode, decode_generic] {
            assert_eq!(
                d(Kind::Plan, &nan[..n]),
                Err(PayloadError::NonFinite {
                    field: "Plan.samples"
                })
            );
        }
        let mut unspaced = buf;
        unspaced[12..16].copy_from_slice(&0u32.to_le_bytes());
        for d in [decode, decode_generic] {
            assert!(
                matches!(d(Kind::Plan, &unspaced[..n]), Err(PayloadError::Invalid(_))),
                "no spacing"
            );
        }
        let mut st = [0u8; STATUS_LEN];
        st[48] = Role::Leader as u8;
        st[63] = Health::Ok as u8;
        assert!(fast::decode(Kind::Status, &st).is_some());
        st[48] = 0;
        assert!(fast::decode(Kind::Status, &st).is_none(), "unknown role");
        assert!(matches!(
            decode(Kind::Status, &st),
            Err(PayloadError::UnknownTag {
                type_name: "Role",
                found: 0
            })
        ));
        st[48] = Role::Leader as u8;
        st[61..63].copy_from_slice(&0x8000u16.to_le_bytes());
        assert!(fast::decode(Kind::Status, &st).is_none(), "undefined flag");
        assert!(fast::decode(Kind::Task, &st).is_none(), "no fast reader");
    }

    #[test]
    fn encode_validates_before_writing_on_both_paths() {
        let mut p = plan_of(1, 2, 0, &[0.5; 12]);
        let mut out = [0xeeu8; 100];
        for e in [encode, encode_generic] {
            assert!(matches!(
                e(&Message::Plan(p), &mut out),
                Err(EncodeError::Invalid {
                    kind: Kind::Plan,
                    error: PayloadError::Invalid(_)
                })
            ));
        }
        p.spacing_ns = 1;
        p.samples.as_mut_slice()[1].pose.theta = f32::INFINITY;
        for e in [encode, encode_generic] {
            assert_eq!(
                e(&Message::Plan(p), &mut out),
                Err(EncodeError::Invalid {
                    kind: Kind::Plan,
                    error: PayloadError::NonFinite {
                        field: "Plan.samples"
                    }
                })
            );
        }
        assert!(out.iter().all(|&b| b == 0xee), "nothing written");
    }

    proptest! {
        #[test]
        fn plans_encode_and_decode_as_bincode_does(
            id in any::<u32>(), t0 in any::<u64>(), sp in any::<u32>(),
            v in proptest::collection::vec(any::<f32>(), 0..=6 * MAX_PLAN_SAMPLES),
            extra in 0usize..8,
        ) {
            let p = plan_of(id, t0, sp, &v);
            let mut buf = [0u8; 600];
            let n = bincode::encode_into_slice(p, &mut buf, CONFIG).unwrap();
            let mut fast = [0u8; 600];
            prop_assert_eq!(fast::encode(&Message::Plan(p), &mut fast), Some(n));
            prop_assert_eq!(&fast[..n], &buf[..n]);
            let valid = validate(&Message::Plan(p)).is_ok();
            let mut slow = [0u8; 600];
            let (a, b) = (encode(&Message::Plan(p), &mut fast), encode_generic(&Message::Plan(p), &mut slow));
            prop_assert_eq!(a, b);
            prop_assert_eq!(a.is_ok(), valid);
            if let Ok(k) = a {
                prop_assert_eq!(&fast[..k], &slow[..k]);
            }
            same(Kind::Plan, &buf[..n + extra]);
            prop_assert_eq!(decode(Kind::Plan, &buf[..n]).is_ok(), valid);
        }

        #[test]
        fn arbitrary_bytes_never_decode_differently(
            bytes in proptest::collection::vec(any::<u8>(), 0..600),
            count in 0u16..30,
        ) {
            let mut plan = bytes.clone();
            if plan.len() >= PLAN_HEAD {
                plan[16..18].copy_from_slice(&count.to_le_bytes());
            }
            same(Kind::Plan, &plan);
            same(Kind::Status, &bytes);
            let mut st = bytes;
            if st.len() >= STATUS_LEN {
                st[48] = 1 + (count % 2) as u8;
                st[61..63].copy_from_slice(&(count & 0xff).to_le_bytes());
                st[63] = 1 + (count % 3) as u8;
            }
            same(Kind::Status, &st);
            // Whatever decodes re-encodes to the same bytes, by either encoder.
            for (kind, b) in [(Kind::Plan, &plan), (Kind::Status, &st)] {
                if let Some((m, n)) = fast::decode(kind, b) {
                    let mut fast = [0u8; 600];
                    let mut slow = [0u8; 600];
                    prop_assert_eq!(fast::encode(&m, &mut fast), Some(n));
                    let k = bincode::encode_into_slice(m, &mut slow, CONFIG).unwrap();
                    prop_assert_eq!(&fast[..n], &slow[..k]);
                }
            }
        }
    }
}
