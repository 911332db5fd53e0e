//! The largest message of each kind, for the size table and the 576-byte tests.
//!
//! Fixed-size kinds have one size; kinds with lists are largest with every list full;
//! `Handover` is largest in its biggest variant. [`largest`] builds them with non-zero values
//! (sizes do not depend on values with fixed-width encoding, but golden tests read better).

use crate::bounded::BoundedList;
use crate::codec::encode;
use crate::header::Envelope;
use crate::key::TeamKey;
use crate::message::*;

/// Every variant of `kind` at its largest (several for enums with data).
pub fn largest_candidates(kind: Kind) -> Vec<Message> {
    let pose = Pose2 {
        x: 1.5,
        y: -2.25,
        theta: 0.5,
    };
    let twist = Twist2 {
        vx: 0.3,
        vy: 0.0,
        omega: -0.1,
    };
    let wrench = Wrench {
        fx: 0.0,
        fy: 44.0,
        mz: 0.0,
    };
    let arm = ArmPose {
        x_a: 0.254,
        y_a: 0.568,
        theta_a: 0.0,
    };
    let stiffness = Stiffness::diagonal(350.0, 525.0, 90.0);
    match kind {
        Kind::Plan => vec![
            Plan {
                plan_id: 7,
                t0_ns: 1_000_000_000,
                spacing_ns: 100_000_000,
                samples: BoundedList::full(PlanSample { pose, twist }),
            }
            .into(),
        ],
        Kind::Task => vec![
            Task {
                task_id: 3,
                leader: 1,
                team_size: 64,
                part: 0,
                digest: 0xdead_beef,
                members: BoundedList::full(MemberSpec {
                    member: 2,
                    platform: PlatformKind::Diff,
                    arm: ArmKind::Active,
                    formation: Pose2 {
                        x: 1.3,
                        y: 0.0,
                        theta: 0.0,
                    },
                    preload: wrench,
                    arm_mode: ArmMode::Stiffness,
                    stiffness,
                    force_setpoint: wrench,
                }),
            }
            .into(),
        ],
        Kind::Status => vec![
            Status {
                pose,
                twist,
                arm,
                wrench,
                role: Role::Follower,
                plan_id: 7,
                plan_age_ns: 20_000_000,
                flags: StatusFlags::HOLDING.union(StatusFlags::PHASE_DONE),
                health: Health::Ok,
                phase: TaskPhase::Release,
                phase_epoch: 12,
            }
            .into(),
        ],
        Kind::Handover => vec![
            Handover::Request {
                reason: HandoverReason::Obstacle,
                obstacle: Point2 { x: 3.0, y: 0.5 },
            }
            .into(),
            Handover::Grant {
                to: 2,
                new_epoch: 4,
            }
            .into(),
            Handover::Confirm { epoch: 4 }.into(),
        ],
        Kind::Stop => vec![
            Stop {
                reason: StopReason::PeerLost,
                detail: 1,
                member: 2,
            }
            .into(),
        ],
        Kind::Join => vec![
            Join {
                member: 3,
                platform: PlatformKind::Omni,
                arm: ArmKind::Fork,
            }
            .into(),
        ],
        Kind::Leave => vec![Leave { member: 3 }.into()],
        Kind::Phase => vec![
            Phase {
                task_id: 2,
                phase: TaskPhase::Lower,
                phase_epoch: 9,
                aborting: true,
                since_ns: 123_456_789_000,
            }
            .into(),
        ],
        Kind::DriveCmd => vec![
            DriveCmd {
                twist,
                timeout_ns: 50_000_000,
                ahead_t0_ns: -100_000_000,
                ahead_dt_ns: 200_000_000,
                ahead: BoundedList::full(twist),
            }
            .into(),
        ],
        Kind::Odometry => vec![
            Odometry {
                pose,
                twist,
                ticks: [1000, -1000, 0, 0],
            }
            .into(),
        ],
        Kind::RangeScan => vec![
            RangeScan {
                angle_min: -core::f32::consts::PI,
                angle_step: core::f32::consts::PI / 60.0,
                range_max: 8.0,
                ranges: BoundedList::full(2.5),
            }
            .into(),
        ],
        Kind::ArmCmd => vec![
            ArmCmd {
                positions: [0.01, 0.02, 0.03],
            }
            .into(),
        ],
        Kind::ArmSensors => vec![
            ArmSensors {
                positions: [0.01, 0.02, 0.03],
                deflections: [0.001, -0.002, 0.0],
            }
            .into(),
        ],
        Kind::ArmState => vec![
            ArmState {
                pose: arm,
                wrench,
                mode: ArmMode::Stiffness,
                faults: ArmFaults::empty(),
            }
            .into(),
        ],
        Kind::ArmSetpoint => vec![
            ArmSetpoint {
                mode: ArmMode::Stiffness,
                x0: arm,
                stiffness,
                preload: wrench,
                force: wrench,
            }
            .into(),
        ],
        Kind::LiftCmd => vec![LiftCmd { height: 0.05 }.into()],
        Kind::LiftState => vec![
            LiftState {
                height: 0.05,
                load: 12.5,
            }
            .into(),
        ],
        Kind::Telemetry => vec![
            Telemetry {
                channel: 1,
                stamp_ns: 5,
                values: BoundedList::full(0.125),
            }
            .into(),
        ],
    }
}

/// Datagram length of `msg` (header + payload + MAC).
pub fn datagram_len(msg: &Message) -> usize {
    let mut buf = [0u8; crate::MAX_DATAGRAM];
    let key = TeamKey::from_bytes([0; 32]);
    let env = Envelope {
        team: 1,
        sender: 1,
        destination: 0,
        epoch: 0,
        incarnation: 1,
        seq: 1,
        sent_ns: 0,
    };
    // The largest messages fit by construction; the 576-byte tests check exactly that, so a
    // message that does not fit reports a length above the limit instead of panicking here.
    encode(&env, msg, &key, &mut buf).unwrap_or(crate::MAX_DATAGRAM + 1)
}

/// The largest message of `kind`.
pub fn largest(kind: Kind) -> Message {
    let mut candidates = largest_candidates(kind);
    candidates.sort_by_key(|m| std::cmp::Reverse(datagram_len(m)));
    candidates.swap_remove(0)
}

/// What bounds a kind's size, for the table.
pub fn bound_note(kind: Kind) -> String {
    match kind {
        Kind::Plan => format!("{MAX_PLAN_SAMPLES} samples (`MAX_PLAN_SAMPLES`)"),
        Kind::Task => format!("{MAX_MEMBERS} members (`MAX_MEMBERS`)"),
        Kind::RangeScan => format!("{MAX_RANGES} ranges (`MAX_RANGES`)"),
        Kind::DriveCmd => format!("{MAX_DRIVE_AHEAD} twists (`MAX_DRIVE_AHEAD`)"),
        Kind::Telemetry => format!("{MAX_TELEMETRY_VALUES} values (`MAX_TELEMETRY_VALUES`)"),
        Kind::Handover => "largest variant (`Request`)".to_string(),
        _ => "fixed size".to_string(),
    }
}

/// The size table of the crate docs, one markdown row per kind.
pub fn size_table_rows() -> Vec<String> {
    Kind::ALL
        .iter()
        .map(|&k| {
            let n = datagram_len(&largest(k));
            let payload = n - crate::HEADER_LEN - crate::mac::MAC_LEN;
            format!(
                "| {:<11} | {:>9} | {:>7} | {:<34} |",
                format!("{k:?}"),
                n,
                payload,
                bound_note(k)
            )
        })
        .collect()
}
