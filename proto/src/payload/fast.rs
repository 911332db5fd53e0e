//! A hand-written writer and reader of the two payloads every member sends and receives at the
//! bus rate, [`Plan`] and [`Status`], for their layout only.
//!
//! bincode's derived code reads and writes field by field through its generic reader and
//! writer, each call returning a `Result` that carries a large error type. These functions
//! write and read the same bytes (bincode 2, little-endian, fixed-width integers,
//! `BoundedList` = `u16` count then the elements) straight on the slice. They hold no rule of
//! their own: enum tags and flag bits go through the same `from_u8` / `from_bits` as the
//! derived code, the list bound through [`BoundedList::push`](crate::BoundedList::push), and
//! the payload rules (finite floats, plan spacing) stay with the caller's
//! [`validate`](super::validate), which runs on every path. Whenever they cannot write or read
//! a payload (another kind, too little room, truncated input, an unknown tag, an over-long
//! list) they return `None` and the caller hands the case to bincode, which decides the error.
//! The parent module's tests check byte-for-byte and value-for-value equality with bincode.

use crate::message::{
    ArmPose, Health, Kind, Message, Plan, PlanSample, Pose2, Role, Status, StatusFlags, TaskPhase,
    Twist2, Wrench,
};

/// Bytes of a [`Plan`] before its samples: plan_id (u32), t0_ns (u64), spacing_ns (u32) and
/// the samples' u16 count.
pub(super) const PLAN_HEAD: usize = 4 + 8 + 4 + 2;
/// Bytes of one [`PlanSample`]: six f32.
pub(super) const SAMPLE_LEN: usize = 24;
/// Bytes of a [`Status`]: four triples of f32, role (u8), plan_id (u32), plan_age_ns (u64),
/// flags (u16), health (u8), phase (u8), phase_epoch (u32).
pub(super) const STATUS_LEN: usize = 48 + 1 + 4 + 8 + 2 + 1 + 1 + 4;

/// The message of `kind` at the start of `bytes` and the bytes it used, when `kind` has a fast
/// reader and `bytes` starts with a payload bincode would read the same way; otherwise `None`.
pub(super) fn decode(kind: Kind, bytes: &[u8]) -> Option<(Message, usize)> {
    match kind {
        Kind::Plan => plan(bytes).map(|(p, n)| (Message::Plan(p), n)),
        Kind::Status => status(bytes).map(|(s, n)| (Message::Status(s), n)),
        _ => None,
    }
}

/// Writes `msg`'s payload at the start of `out` and returns its length, when `msg` is of a
/// kind with a fast writer and fits in `out`; otherwise `None` (and `out` may have been partly
/// written).
pub(super) fn encode(msg: &Message, out: &mut [u8]) -> Option<usize> {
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

/// Writes three f32.
fn put_triple(out: &mut [u8], at: usize, v: [f32; 3]) -> Option<()> {
    put(out, at, &v[0].to_le_bytes())?;
    put(out, at + 4, &v[1].to_le_bytes())?;
    put(out, at + 8, &v[2].to_le_bytes())
}

fn encode_plan(p: &Plan, out: &mut [u8]) -> Option<usize> {
    let samples = p.samples.as_slice();
    let used = PLAN_HEAD + samples.len() * SAMPLE_LEN;
    let out = out.get_mut(..used)?;
    put(out, 0, &p.plan_id.to_le_bytes())?;
    put(out, 4, &p.t0_ns.to_le_bytes())?;
    put(out, 12, &p.spacing_ns.to_le_bytes())?;
    // A BoundedList's length fits a u16 by construction.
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
    put(out, 64, &[s.phase as u8])?;
    put(out, 65, &s.phase_epoch.to_le_bytes())?;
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

/// Three f32 at `at`.
fn triple(b: &[u8], at: usize) -> Option<[f32; 3]> {
    Some([f32_at(b, at)?, f32_at(b, at + 4)?, f32_at(b, at + 8)?])
}

fn plan(b: &[u8]) -> Option<(Plan, usize)> {
    let n = u16_at(b, 16)? as usize;
    let used = PLAN_HEAD + n * SAMPLE_LEN;
    let body = b.get(PLAN_HEAD..used)?;
    let mut plan = Plan {
        plan_id: u32_at(b, 0)?,
        t0_ns: u64_at(b, 4)?,
        spacing_ns: u32_at(b, 12)?,
        ..Plan::default()
    };
    for s in body.chunks_exact(SAMPLE_LEN) {
        let [x, y, theta] = triple(s, 0)?;
        let [vx, vy, omega] = triple(s, 12)?;
        // Fails past the list's capacity: bincode then reports the over-long list.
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
        phase: TaskPhase::from_u8(*b.get(64)?)?,
        phase_epoch: u32_at(b, 65)?,
    };
    Some((status, STATUS_LEN))
}
