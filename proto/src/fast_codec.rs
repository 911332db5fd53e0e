//! Hand-written encoders and decoders of the two payloads every member sends and receives at
//! the bus rate, [`Plan`] and [`Status`], for the well-formed case only.
//!
//! bincode's derived code reads and writes field by field through its generic reader and
//! writer, each call returning a `Result` that carries a large error type; for a 21-sample
//! plan that was most of the receive path's cost after the MAC. These functions produce and
//! read the same wire form (bincode 2, little-endian, fixed-width integers, `BoundedList` =
//! `u16` count then the elements) straight on the slice after one length check. Whenever the
//! input is anything but a well-formed, valid payload (truncated, over-long list, unknown
//! enum tag, undefined flag bits, a non-finite float, a plan of two or more samples without
//! spacing), or the output buffer is too small, they return `None` and the caller falls back
//! to bincode and the codec's validation, so every error keeps its exact form. A payload the
//! fast decoder accepts has therefore passed that validation already (the floats are checked
//! as they are read). Byte-for-byte and value-for-value equality with bincode on valid and
//! arbitrary inputs is tested.

use crate::message::{
    ArmPose, Health, Kind, MAX_PLAN_SAMPLES, Message, Plan, PlanSample, Pose2, Role, Status,
    StatusFlags, Twist2, Wrench,
};

/// Bytes of a [`Plan`] before its samples: plan_id (u32), t0_ns (u64), spacing_ns (u32) and
/// the samples' u16 count.
const PLAN_HEAD: usize = 4 + 8 + 4 + 2;
/// Bytes of one [`PlanSample`]: six f32.
const SAMPLE_LEN: usize = 24;
/// Bytes of a [`Status`]: four triples of f32, role (u8), plan_id (u32), plan_age_ns (u64),
/// flags (u16), health (u8).
const STATUS_LEN: usize = 48 + 1 + 4 + 8 + 2 + 1;

/// The message of `kind` at the start of `bytes` and the bytes it used, when `kind` has a
/// fast decoder and `bytes` starts with a well-formed payload that passes the codec's
/// validation; otherwise `None`.
pub(crate) fn try_decode(kind: Kind, bytes: &[u8]) -> Option<(Message, usize)> {
    match kind {
        Kind::Plan => plan(bytes).map(|(p, n)| (Message::Plan(p), n)),
        Kind::Status => status(bytes).map(|(s, n)| (Message::Status(s), n)),
        _ => None,
    }
}

/// Writes `msg`'s payload at the start of `out` and returns its length, when `msg` is of a
/// kind with a fast encoder, passes the codec's validation and fits in `out`; otherwise
/// `None` (and `out` may have been partly written).
pub(crate) fn try_encode(msg: &Message, out: &mut [u8]) -> Option<usize> {
    match msg {
        Message::Plan(p) => encode_plan(p, out),
        Message::Status(s) => encode_status(s, out),
        _ => None,
    }
}

/// Copies `bytes` to `out[at..]`, or `None` if they do not fit.
fn put(out: &mut [u8], at: usize, bytes: &[u8]) -> Option<()> {
    out.get_mut(at..at + bytes.len())?.copy_from_slice(bytes);
    Some(())
}

/// Writes three finite f32, or `None` if one is not finite.
fn put_triple(out: &mut [u8], at: usize, v: [f32; 3]) -> Option<()> {
    if !v.iter().all(|x| x.is_finite()) {
        return None;
    }
    put(out, at, &v[0].to_le_bytes())?;
    put(out, at + 4, &v[1].to_le_bytes())?;
    put(out, at + 8, &v[2].to_le_bytes())
}

fn encode_plan(p: &Plan, out: &mut [u8]) -> Option<usize> {
    let samples = p.samples.as_slice();
    if samples.len() >= 2 && p.spacing_ns == 0 {
        return None;
    }
    let used = PLAN_HEAD + samples.len() * SAMPLE_LEN;
    let out = out.get_mut(..used)?;
    put(out, 0, &p.plan_id.to_le_bytes())?;
    put(out, 4, &p.t0_ns.to_le_bytes())?;
    put(out, 12, &p.spacing_ns.to_le_bytes())?;
    put(out, 16, &(samples.len() as u16).to_le_bytes())?;
    for (s, o) in samples
        .iter()
        .zip(out[PLAN_HEAD..].chunks_exact_mut(SAMPLE_LEN))
    {
        put_triple(o, 0, [s.pose.x, s.pose.y, s.pose.theta])?;
        put_triple(o, 12, [s.twist.vx, s.twist.vy, s.twist.omega])?;
    }
    Some(used)
}

fn encode_status(s: &Status, out: &mut [u8]) -> Option<usize> {
    let out = out.get_mut(..STATUS_LEN)?;
    put_triple(out, 0, [s.pose.x, s.pose.y, s.pose.theta])?;
    put_triple(out, 12, [s.twist.vx, s.twist.vy, s.twist.omega])?;
    put_triple(out, 24, [s.arm.x_a, s.arm.y_a, s.arm.theta_a])?;
    put_triple(out, 36, [s.wrench.fx, s.wrench.fy, s.wrench.mz])?;
    put(out, 48, &[s.role as u8])?;
    put(out, 49, &s.plan_id.to_le_bytes())?;
    put(out, 53, &s.plan_age_ns.to_le_bytes())?;
    put(out, 61, &s.flags.bits().to_le_bytes())?;
    put(out, 63, &[s.health as u8])?;
    Some(STATUS_LEN)
}

fn u16_at(b: &[u8], at: usize) -> Option<u16> {
    Some(u16::from_le_bytes(*b.get(at..)?.first_chunk::<2>()?))
}

fn u32_at(b: &[u8], at: usize) -> Option<u32> {
    Some(u32::from_le_bytes(*b.get(at..)?.first_chunk::<4>()?))
}

fn u64_at(b: &[u8], at: usize) -> Option<u64> {
    Some(u64::from_le_bytes(*b.get(at..)?.first_chunk::<8>()?))
}

fn f32_at(b: &[u8], at: usize) -> Option<f32> {
    Some(f32::from_le_bytes(*b.get(at..)?.first_chunk::<4>()?))
}

/// Three finite f32 at `at`.
fn triple(b: &[u8], at: usize) -> Option<[f32; 3]> {
    let v = [f32_at(b, at)?, f32_at(b, at + 4)?, f32_at(b, at + 8)?];
    v.iter().all(|x| x.is_finite()).then_some(v)
}

fn plan(b: &[u8]) -> Option<(Plan, usize)> {
    let n = u16_at(b, 16)? as usize;
    if n > MAX_PLAN_SAMPLES {
        return None;
    }
    let used = PLAN_HEAD + n * SAMPLE_LEN;
    let body = b.get(PLAN_HEAD..used)?;
    let mut plan = Plan {
        plan_id: u32_at(b, 0)?,
        t0_ns: u64_at(b, 4)?,
        spacing_ns: u32_at(b, 12)?,
        ..Plan::default()
    };
    if n >= 2 && plan.spacing_ns == 0 {
        return None;
    }
    for s in body.chunks_exact(SAMPLE_LEN) {
        let [x, y, theta] = triple(s, 0)?;
        let [vx, vy, omega] = triple(s, 12)?;
        // Cannot fail: at most MAX_PLAN_SAMPLES chunks.
        plan.samples
            .push(PlanSample {
                pose: Pose2 { x, y, theta },
                twist: Twist2 { vx, vy, omega },
            })
            .ok()?;
    }
    Some((plan, used))
}

fn status(b: &[u8]) -> Option<(Status, usize)> {
    let b = b.get(..STATUS_LEN)?;
    let [x, y, theta] = triple(b, 0)?;
    let [vx, vy, omega] = triple(b, 12)?;
    let [x_a, y_a, theta_a] = triple(b, 24)?;
    let [fx, fy, mz] = triple(b, 36)?;
    let status = Status {
        pose: Pose2 { x, y, theta },
        twist: Twist2 { vx, vy, omega },
        arm: ArmPose { x_a, y_a, theta_a },
        wrench: Wrench { fx, fy, mz },
        role: Role::from_u8(*b.get(48)?)?,
        plan_id: u32_at(b, 49)?,
        plan_age_ns: u64_at(b, 53)?,
        flags: StatusFlags::from_bits(u16_at(b, 61)?)?,
        health: Health::from_u8(*b.get(63)?)?,
    };
    Some((status, STATUS_LEN))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bounded::BoundedList;
    use crate::codec::CONFIG;
    use proptest::prelude::*;

    /// bincode's decode of `kind` and the codec's validation, the reference.
    fn reference(kind: Kind, bytes: &[u8]) -> Result<(Message, usize), String> {
        let (m, n) = match kind {
            Kind::Plan => bincode::decode_from_slice::<Plan, _>(bytes, CONFIG)
                .map(|(p, n)| (Message::Plan(p), n)),
            Kind::Status => bincode::decode_from_slice::<Status, _>(bytes, CONFIG)
                .map(|(s, n)| (Message::Status(s), n)),
            _ => unreachable!("only the fast kinds are compared"),
        }
        .map_err(|e| e.to_string())?;
        crate::codec::validate(&m).map_err(|e| e.to_string())?;
        Ok((m, n))
    }

    /// Debug text compares NaN payloads too (PartialEq would not).
    fn same(kind: Kind, bytes: &[u8]) {
        let fast = try_decode(kind, bytes);
        let slow = reference(kind, bytes);
        match (&fast, &slow) {
            (Some(f), Ok(s)) => assert_eq!(format!("{f:?}"), format!("{s:?}")),
            // The fast path may decline anything; bincode then decides.
            (None, _) => {}
            (Some(f), Err(e)) => panic!("fast decoded {f:?} where bincode refused: {e}"),
        }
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
        let (m, used) = try_decode(Kind::Plan, &buf[..n]).expect("fast path");
        assert_eq!((m, used), (Message::Plan(p), n));
        let mut fast = [0u8; 600];
        assert_eq!(try_encode(&Message::Plan(p), &mut fast), Some(n));
        assert_eq!(fast[..n], buf[..n]);
        assert_eq!(
            try_encode(&Message::Plan(p), &mut fast[..n - 1]),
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
        };
        let n = bincode::encode_into_slice(s, &mut buf, CONFIG).unwrap();
        assert_eq!(n, STATUS_LEN);
        let mut fast = [0u8; STATUS_LEN];
        assert_eq!(try_encode(&Message::Status(s), &mut fast), Some(n));
        assert_eq!(fast[..], buf[..n]);
        let (m, used) = try_decode(Kind::Status, &buf[..n + 5]).expect("fast path");
        assert_eq!(
            (m, used),
            (Message::Status(s), n),
            "trailing bytes are not used"
        );
    }

    #[test]
    fn malformed_payloads_are_left_to_bincode() {
        let p = plan_of(1, 2, 3, &[0.5; 12]);
        let mut buf = [0u8; 100];
        let n = bincode::encode_into_slice(p, &mut buf, CONFIG).unwrap();
        assert!(try_decode(Kind::Plan, &buf[..n - 1]).is_none(), "truncated");
        let mut long = buf;
        long[16..18].copy_from_slice(&(MAX_PLAN_SAMPLES as u16 + 1).to_le_bytes());
        assert!(try_decode(Kind::Plan, &long).is_none(), "over-long list");
        let mut nan = buf;
        nan[PLAN_HEAD + 4..PLAN_HEAD + 8].copy_from_slice(&f32::NAN.to_le_bytes());
        assert!(try_decode(Kind::Plan, &nan[..n]).is_none(), "non-finite");
        let mut unspaced = buf;
        unspaced[12..16].copy_from_slice(&0u32.to_le_bytes());
        assert!(
            try_decode(Kind::Plan, &unspaced[..n]).is_none(),
            "no spacing"
        );
        let mut st = [0u8; STATUS_LEN];
        st[48] = Role::Leader as u8;
        st[63] = Health::Ok as u8;
        assert!(try_decode(Kind::Status, &st).is_some());
        st[48] = 0;
        assert!(try_decode(Kind::Status, &st).is_none(), "unknown role");
        st[48] = Role::Leader as u8;
        st[61..63].copy_from_slice(&0x8000u16.to_le_bytes());
        assert!(try_decode(Kind::Status, &st).is_none(), "undefined flag");
        assert!(try_decode(Kind::Task, &st).is_none(), "no fast decoder");
    }

    proptest! {
        #[test]
        fn valid_plans_decode_as_bincode_decodes_them(
            id in any::<u32>(), t0 in any::<u64>(), sp in any::<u32>(),
            v in proptest::collection::vec(any::<f32>(), 0..=6 * MAX_PLAN_SAMPLES),
            extra in 0usize..8,
        ) {
            let p = plan_of(id, t0, sp, &v);
            let mut buf = [0u8; 600];
            let n = bincode::encode_into_slice(p, &mut buf, CONFIG).unwrap();
            let mut fast = [0u8; 600];
            if let Some(k) = try_encode(&Message::Plan(p), &mut fast) {
                prop_assert_eq!(&fast[..k], &buf[..n]);
            }
            let valid = crate::codec::validate(&Message::Plan(p)).is_ok();
            prop_assert_eq!(try_encode(&Message::Plan(p), &mut fast).is_some(), valid);
            prop_assert_eq!(try_decode(Kind::Plan, &buf[..n + extra]).is_some(), valid);
            same(Kind::Plan, &buf[..n + extra]);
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
                if let Some((m, n)) = try_decode(kind, b) {
                    let mut fast = [0u8; 600];
                    let mut slow = [0u8; 600];
                    prop_assert_eq!(try_encode(&m, &mut fast), Some(n));
                    let k = m.encode_payload(&mut slow).unwrap();
                    prop_assert_eq!(&fast[..n], &slow[..k]);
                }
            }
        }
    }
}
