//! Property tests: every kind round-trips through encode/decode; arbitrary bytes never make
//! decoding panic (the fuzz target's body, >= 100 000 cases); corrupted datagrams are refused.
//! Seeds are fixed so every run checks the same cases.

use palanquin_proto::fuzzing::decode_everything;
use palanquin_proto::*;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};

fn config(cases: u32, seed: u64) -> Config {
    Config {
        cases,
        rng_seed: RngSeed::Fixed(seed),
        failure_persistence: None,
        ..Config::default()
    }
}

fn real() -> impl Strategy<Value = f32> {
    prop_oneof![
        any::<f32>().prop_filter("finite", |v| v.is_finite()),
        -10.0f32..10.0,
        Just(0.0f32),
        Just(-0.0f32),
    ]
}
fn pose() -> impl Strategy<Value = Pose2> {
    (real(), real(), real()).prop_map(|(x, y, theta)| Pose2 { x, y, theta })
}
fn twist() -> impl Strategy<Value = Twist2> {
    (real(), real(), real()).prop_map(|(vx, vy, omega)| Twist2 { vx, vy, omega })
}
fn wrench() -> impl Strategy<Value = Wrench> {
    (real(), real(), real()).prop_map(|(fx, fy, mz)| Wrench { fx, fy, mz })
}
fn arm_pose() -> impl Strategy<Value = ArmPose> {
    (real(), real(), real()).prop_map(|(x_a, y_a, theta_a)| ArmPose { x_a, y_a, theta_a })
}
fn stiffness() -> impl Strategy<Value = Stiffness> {
    prop::array::uniform3(prop::array::uniform3(real())).prop_map(|k| Stiffness { k })
}
fn pick<T: Copy + core::fmt::Debug + 'static>(all: &'static [T]) -> impl Strategy<Value = T> {
    prop::sample::select(all)
}
fn list<T: Copy + Default + core::fmt::Debug, const N: usize>(
    item: impl Strategy<Value = T>,
) -> impl Strategy<Value = BoundedList<T, N>> {
    prop::collection::vec(item, 0..=N).prop_map(|v| BoundedList::from_slice(&v).unwrap())
}
fn member_spec() -> impl Strategy<Value = MemberSpec> {
    (
        any::<u16>(),
        pick(PlatformKind::ALL),
        pick(ArmKind::ALL),
        pose(),
        wrench(),
        pick(ArmMode::ALL),
        stiffness(),
        wrench(),
    )
        .prop_map(
            |(member, platform, arm, formation, preload, arm_mode, stiffness, force_setpoint)| {
                MemberSpec {
                    member,
                    platform,
                    arm,
                    formation,
                    preload,
                    arm_mode,
                    stiffness,
                    force_setpoint,
                }
            },
        )
}

fn message() -> impl Strategy<Value = Message> {
    prop_oneof![
        (
            any::<u32>(),
            any::<u64>(),
            1u32..,
            list::<_, MAX_PLAN_SAMPLES>(
                (pose(), twist()).prop_map(|(pose, twist)| PlanSample { pose, twist })
            )
        )
            .prop_map(|(plan_id, t0_ns, spacing_ns, samples)| Message::Plan(Plan {
                plan_id,
                t0_ns,
                spacing_ns,
                samples
            })),
        (
            any::<u32>(),
            any::<u16>(),
            1u16..=255,
            any::<u32>(),
            any::<prop::sample::Index>(),
        )
            .prop_flat_map(|(task_id, leader, team_size, digest, part)| {
                // A valid part: its index within the part count, its length what they say.
                let part = part.index(task_parts::parts_of(usize::from(team_size)));
                let len = task_parts::part_len(usize::from(team_size), part);
                proptest::collection::vec(member_spec(), len).prop_map(move |m| {
                    Message::Task(Task {
                        task_id,
                        leader,
                        team_size,
                        part: part as u8,
                        digest,
                        members: BoundedList::from_slice(&m).unwrap(),
                    })
                })
            }),
        (
            (pose(), twist(), arm_pose(), wrench()),
            pick(Role::ALL),
            any::<u32>(),
            any::<u64>(),
            (0u16..512).prop_map(|b| StatusFlags::from_bits(b).unwrap()),
            pick(Health::ALL),
            (pick(TaskPhase::ALL), any::<u32>())
        )
            .prop_map(
                |(
                    (pose, twist, arm, wrench),
                    role,
                    plan_id,
                    plan_age_ns,
                    flags,
                    health,
                    (phase, phase_epoch),
                )| {
                    Message::Status(Status {
                        pose,
                        twist,
                        arm,
                        wrench,
                        role,
                        plan_id,
                        plan_age_ns,
                        flags,
                        health,
                        phase,
                        phase_epoch,
                    })
                }
            ),
        prop_oneof![
            (pick(HandoverReason::ALL), real(), real()).prop_map(|(reason, x, y)| {
                Handover::Request {
                    reason,
                    obstacle: Point2 { x, y },
                }
            }),
            (any::<u16>(), any::<u32>())
                .prop_map(|(to, new_epoch)| Handover::Grant { to, new_epoch }),
            any::<u32>().prop_map(|epoch| Handover::Confirm { epoch }),
        ]
        .prop_map(Message::Handover),
        (pick(StopReason::ALL), any::<u32>(), any::<u16>()).prop_map(|(reason, detail, member)| {
            Message::Stop(Stop {
                reason,
                detail,
                member,
            })
        }),
        (any::<u16>(), pick(PlatformKind::ALL), pick(ArmKind::ALL)).prop_map(
            |(member, platform, arm)| Message::Join(Join {
                member,
                platform,
                arm
            })
        ),
        any::<u16>().prop_map(|member| Message::Leave(Leave { member })),
        (
            any::<u32>(),
            pick(TaskPhase::ALL),
            any::<u32>(),
            any::<bool>(),
            any::<u64>()
        )
            .prop_map(|(task_id, phase, phase_epoch, aborting, since_ns)| {
                Message::Phase(Phase {
                    task_id,
                    phase,
                    phase_epoch,
                    aborting,
                    since_ns,
                })
            }),
        real().prop_map(|height| Message::LiftCmd(LiftCmd { height })),
        (real(), real()).prop_map(|(height, load)| Message::LiftState(LiftState { height, load })),
        (
            twist(),
            any::<u32>(),
            1u32..=u32::MAX,
            any::<u32>(),
            list::<_, MAX_DRIVE_AHEAD>(twist())
        )
            .prop_map(|(twist, timeout_ns, ahead_dt_ns, back, ahead)| {
                Message::DriveCmd(DriveCmd {
                    twist,
                    timeout_ns,
                    // Within one spacing before the command, as the rules ask.
                    ahead_t0_ns: -((back % ahead_dt_ns).min(i32::MAX as u32) as i32),
                    ahead_dt_ns,
                    ahead,
                })
            }),
        (pose(), twist(), any::<[i32; 4]>())
            .prop_map(|(pose, twist, ticks)| Message::Odometry(Odometry { pose, twist, ticks })),
        (real(), real(), real(), list::<_, MAX_RANGES>(real())).prop_map(
            |(angle_min, angle_step, range_max, ranges)| Message::RangeScan(RangeScan {
                angle_min,
                angle_step,
                range_max,
                ranges
            })
        ),
        prop::array::uniform3(real()).prop_map(|positions| Message::ArmCmd(ArmCmd { positions })),
        (prop::array::uniform3(real()), prop::array::uniform3(real())).prop_map(
            |(positions, deflections)| Message::ArmSensors(ArmSensors {
                positions,
                deflections
            })
        ),
        (
            arm_pose(),
            wrench(),
            pick(ArmMode::ALL),
            (0u16..32).prop_map(|b| ArmFaults::from_bits(b).unwrap())
        )
            .prop_map(|(pose, wrench, mode, faults)| Message::ArmState(ArmState {
                pose,
                wrench,
                mode,
                faults
            })),
        (
            pick(ArmMode::ALL),
            arm_pose(),
            stiffness(),
            wrench(),
            wrench()
        )
            .prop_map(
                |(mode, x0, stiffness, preload, force)| Message::ArmSetpoint(ArmSetpoint {
                    mode,
                    x0,
                    stiffness,
                    preload,
                    force
                })
            ),
        (
            any::<u16>(),
            any::<u64>(),
            list::<_, MAX_TELEMETRY_VALUES>(any::<f64>().prop_filter("finite", |v| v.is_finite()))
        )
            .prop_map(|(channel, stamp_ns, values)| Message::Telemetry(Telemetry {
                channel,
                stamp_ns,
                values
            })),
    ]
}

fn envelope() -> impl Strategy<Value = Envelope> {
    (
        any::<u16>(),
        1u16..,
        any::<u16>(),
        any::<u32>(),
        any::<u32>(),
        any::<u64>(),
        any::<u64>(),
    )
        .prop_map(
            |(team, sender, destination, epoch, incarnation, seq, sent_ns)| Envelope {
                team,
                sender,
                destination,
                epoch,
                incarnation,
                seq,
                sent_ns,
            },
        )
}

fn key() -> TeamKey {
    TeamKey::from_bytes([0x33; 32])
}

/// Bit-exact comparison (so -0.0 vs 0.0 differences are caught too).
fn same_bits(a: &Message, b: &Message) -> bool {
    format!("{a:?}") == format!("{b:?}") && a == b
}

proptest! {
    #![proptest_config(config(4_000, 0x5eed_0001))]

    #[test]
    fn every_kind_round_trips(env in envelope(), msg in message()) {
        let mut buf = [0u8; MAX_DATAGRAM];
        let n = encode(&env, &msg, &key(), &mut buf).unwrap();
        prop_assert!(n <= MAX_DATAGRAM);
        let (h, back) = decode(&buf[..n], &key()).unwrap();
        prop_assert_eq!(h.envelope, env);
        prop_assert_eq!(h.kind, msg.kind());
        prop_assert!(same_bits(&back, &msg), "{:?} != {:?}", back, msg);
    }

    #[test]
    fn any_corruption_of_a_valid_datagram_is_refused(
        env in envelope(),
        msg in message(),
        flips in prop::collection::vec((any::<prop::sample::Index>(), 1u8..), 1..4),
    ) {
        let mut buf = [0u8; MAX_DATAGRAM];
        let n = encode(&env, &msg, &key(), &mut buf).unwrap();
        for (at, mask) in &flips {
            buf[at.index(n)] ^= mask;
        }
        // XOR masks can cancel when two flips hit one byte; only a real change must fail.
        let mut original = [0u8; MAX_DATAGRAM];
        let m = encode(&env, &msg, &key(), &mut original).unwrap();
        prop_assume!(buf[..n] != original[..m]);
        prop_assert!(decode(&buf[..n], &key()).is_err());
    }

    #[test]
    fn truncation_and_extension_are_refused(env in envelope(), msg in message(), cut in 1usize..60) {
        let mut buf = [0u8; MAX_DATAGRAM + 64];
        let n = encode(&env, &msg, &key(), &mut buf).unwrap();
        let short = n.saturating_sub(cut);
        let truncated = matches!(decode(&buf[..short], &key()), Err(Reject::BadLength { .. }));
        prop_assert!(truncated, "truncated to {} of {}", short, n);
        let long = (n + cut).min(buf.len());
        let extended = matches!(decode(&buf[..long], &key()), Err(Reject::BadLength { .. }));
        prop_assert!(extended, "extended to {} of {}", long, n);
    }
}

proptest! {
    #![proptest_config(config(100_000, 0x5eed_0002))]

    /// The fuzz target's body on 100 000 arbitrary inputs: must not panic.
    #[test]
    fn arbitrary_bytes_never_panic(data in prop::collection::vec(any::<u8>(), 0..700)) {
        decode_everything(&data);
    }
}

proptest! {
    #![proptest_config(config(20_000, 0x5eed_0003))]

    /// Arbitrary bytes after a valid header prefix reach deeper: must not panic either.
    #[test]
    fn arbitrary_payloads_behind_a_valid_kind_never_panic(
        kind in pick(Kind::ALL),
        payload in prop::collection::vec(any::<u8>(), 0..540),
    ) {
        let mut data = vec![kind as u8];
        data.extend_from_slice(&payload);
        decode_everything(&data);
    }
}
