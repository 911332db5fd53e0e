//! Golden bytes: the header layout and one datagram of each kind, byte for byte.
//!
//! The hex constants were produced once by this code and checked by hand against the layout
//! in `src/header.rs` (magic "PQ", version 3, kind, team 0x0102, sender 3, destination 0,
//! epoch 5, incarnation 6, seq 7, sent_ns 0x0807060504030201, payload length, payload, MAC).
//! Any change to the wire format breaks them, which is the point: bump PROTOCOL_VERSION.

use palanquin_proto::*;

fn key() -> TeamKey {
    TeamKey::from_bytes(*b"palanquin golden test key 32 by!")
}

fn env() -> Envelope {
    Envelope {
        team: 0x0102,
        sender: 3,
        destination: 0,
        epoch: 5,
        incarnation: 6,
        seq: 7,
        sent_ns: 0x0807_0605_0403_0201,
    }
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn samples() -> Vec<(Message, &'static str)> {
    let pose = Pose2 {
        x: 1.0,
        y: -2.0,
        theta: 0.5,
    };
    let twist = Twist2 {
        vx: 0.25,
        vy: 0.0,
        omega: -0.125,
    };
    let wrench = Wrench {
        fx: 0.0,
        fy: 44.0,
        mz: 0.0,
    };
    let arm = ArmPose {
        x_a: 0.25,
        y_a: 0.5,
        theta_a: 0.0,
    };
    let k = Stiffness::diagonal(350.0, 525.0, 90.0);
    vec![
        (
            Plan {
                plan_id: 9,
                t0_ns: 1_000,
                spacing_ns: 100_000_000,
                samples: BoundedList::from_slice(&[PlanSample { pose, twist }; 2]).unwrap(),
            }
            .into(),
            PLAN,
        ),
        (
            Task {
                task_id: 1,
                leader: 1,
                team_size: 1,
                part: 0,
                digest: 0x0a0b_0c0d,
                members: BoundedList::from_slice(&[MemberSpec {
                    member: 2,
                    platform: PlatformKind::Diff,
                    arm: ArmKind::Active,
                    formation: Pose2 {
                        x: 1.25,
                        y: 0.0,
                        theta: 0.0,
                    },
                    preload: wrench,
                    arm_mode: ArmMode::Stiffness,
                    stiffness: k,
                    force_setpoint: wrench,
                }])
                .unwrap(),
            }
            .into(),
            TASK,
        ),
        (
            Status {
                pose,
                twist,
                arm,
                wrench,
                role: Role::Follower,
                plan_id: 9,
                plan_age_ns: 20_000_000,
                flags: StatusFlags::HOLDING.union(StatusFlags::PLAN_STALE),
                health: Health::Degraded,
            }
            .into(),
            STATUS,
        ),
        (
            Handover::Grant {
                to: 2,
                new_epoch: 6,
            }
            .into(),
            HANDOVER,
        ),
        (
            Stop {
                reason: StopReason::PlanHorizonExhausted,
                detail: 0x0a0b,
                member: 2,
            }
            .into(),
            STOP,
        ),
        (
            Join {
                member: 3,
                platform: PlatformKind::Omni,
                arm: ArmKind::Fork,
            }
            .into(),
            JOIN,
        ),
        (Leave { member: 3 }.into(), LEAVE),
        (
            DriveCmd {
                twist,
                timeout_ns: 50_000_000,
                ahead_t0_ns: -100_000_000,
                ahead_dt_ns: 200_000_000,
                ahead: BoundedList::from_slice(&[twist, Twist2::default()]).unwrap(),
            }
            .into(),
            DRIVE_CMD,
        ),
        (
            Odometry {
                pose,
                twist,
                ticks: [1, -1, 0, 0x7fff_ffff],
            }
            .into(),
            ODOMETRY,
        ),
        (
            RangeScan {
                angle_min: -1.0,
                angle_step: 0.5,
                range_max: 8.0,
                ranges: BoundedList::from_slice(&[1.0, 0.0, 2.5]).unwrap(),
            }
            .into(),
            RANGE_SCAN,
        ),
        (
            ArmCmd {
                positions: [0.125, 0.25, 0.5],
            }
            .into(),
            ARM_CMD,
        ),
        (
            ArmSensors {
                positions: [0.125, 0.25, 0.5],
                deflections: [0.0, -0.125, 1.0],
            }
            .into(),
            ARM_SENSORS,
        ),
        (
            ArmState {
                pose: arm,
                wrench,
                mode: ArmMode::Force,
                faults: ArmFaults::STROKE_LIMIT,
            }
            .into(),
            ARM_STATE,
        ),
        (
            ArmSetpoint {
                mode: ArmMode::Stiffness,
                x0: arm,
                stiffness: k,
                preload: wrench,
                force: wrench,
            }
            .into(),
            ARM_SETPOINT,
        ),
        (
            Telemetry {
                channel: 4,
                stamp_ns: 99,
                values: BoundedList::from_slice(&[1.5, -2.0]).unwrap(),
            }
            .into(),
            TELEMETRY,
        ),
    ]
}

#[test]
fn header_layout_is_golden() {
    let mut buf = [0u8; MAX_DATAGRAM];
    let n = encode(&env(), &Leave { member: 3 }.into(), &key(), &mut buf).unwrap();
    assert_eq!(
        hex(&buf[..HEADER_LEN]),
        concat!(
            "5051",
            "03",
            "07",
            "0201",
            "0300",
            "0000",
            "05000000",
            "06000000",
            "0700000000000000",
            "0102030405060708",
            "0200"
        )
    );
    assert_eq!(n, HEADER_LEN + 2 + 16);
    let h = Header::parse(&buf[..n]).unwrap();
    assert_eq!(h.envelope, env());
    assert_eq!(h.kind, Kind::Leave);
    assert_eq!(h.payload_len, 2);
}

#[test]
fn every_kind_is_golden() {
    let all = samples();
    // One sample per kind, in kind order.
    let kinds: Vec<Kind> = all.iter().map(|(m, _)| m.kind()).collect();
    assert_eq!(kinds, Kind::ALL);
    let mut failures = Vec::new();
    for (msg, golden) in &all {
        let mut buf = [0u8; MAX_DATAGRAM];
        let n = encode(&env(), msg, &key(), &mut buf).unwrap();
        let got = hex(&buf[..n]);
        if got != *golden {
            failures.push(format!("{:?}: {got}", msg.kind()));
        }
        let (h, back) = decode(&buf[..n], &key()).unwrap();
        assert_eq!(&back, msg);
        assert_eq!(h.envelope, env());
    }
    assert!(
        failures.is_empty(),
        "golden mismatch:\n{}",
        failures.join("\n")
    );
}

const PLAN: &str = concat!(
    "505103010201030000000500000006000000070000000000000001020304050607084200",
    "09000000e80300000000000000e1f50502000000803f000000c00000003f0000803e0000",
    "0000000000be0000803f000000c00000003f0000803e00000000000000becb06eaf999e4",
    "9bc3a3ec8a3ace109286",
);
const TASK: &str = concat!(
    "505103020201030000000500000006000000070000000000000001020304050607085c00",
    "0100000001000100000d0c0b0a0100020001010000a03f00000000000000000000000000",
    "00304200000000010000af43000000000000000000000000004003440000000000000000",
    "000000000000b44200000000000030420000000074fbbff603f2e31f1697074ba796e6b8",
);
const STATUS: &str = concat!(
    "505103030201030000000500000006000000070000000000000001020304050607084000",
    "0000803f000000c00000003f0000803e00000000000000be0000803e0000003f00000000",
    "0000000000003042000000000209000000002d310100000000140002ef17b39be0fa9fce",
    "714ab2e95221b64b",
);
const HANDOVER: &str = concat!(
    "505103040201030000000500000006000000070000000000000001020304050607080a00",
    "01000000020006000000f12610d687ca2c19972ad2d22f1cfcbd",
);
const STOP: &str = concat!(
    "505103050201030000000500000006000000070000000000000001020304050607080700",
    "030b0a0000020055a01f1b91b3b31b326bb3fefe450285",
);
const JOIN: &str = concat!(
    "505103060201030000000500000006000000070000000000000001020304050607080400",
    "03000203c053cb448cd46b0fc531640341fca931",
);
const LEAVE: &str = concat!(
    "505103070201030000000500000006000000070000000000000001020304050607080200",
    "0300c29168b6d767f1f50120182059ca51ba",
);
const DRIVE_CMD: &str = concat!(
    "505103100201030000000500000006000000070000000000000001020304050607083200",
    "0000803e00000000000000be80f0fa02001f0afa00c2eb0b02000000803e000000000000",
    "00be000000000000000000000000fe28cb2ae72af4e17f0e8b94c6b0f285",
);
const ODOMETRY: &str = concat!(
    "505103110201030000000500000006000000070000000000000001020304050607082800",
    "0000803f000000c00000003f0000803e00000000000000be01000000ffffffff00000000",
    "ffffff7f4a8805f5b385817cbed81d38c78b5b5c",
);
const RANGE_SCAN: &str = concat!(
    "505103120201030000000500000006000000070000000000000001020304050607081a00",
    "000080bf0000003f0000004103000000803f0000000000002040ed524c11fc9cfeab6bd3",
    "572ee33ddd1f",
);
const ARM_CMD: &str = concat!(
    "505103130201030000000500000006000000070000000000000001020304050607080c00",
    "0000003e0000803e0000003fdb560ccca91d2dd14ce37eb525d45ea9",
);
const ARM_SENSORS: &str = concat!(
    "505103140201030000000500000006000000070000000000000001020304050607081800",
    "0000003e0000803e0000003f00000000000000be0000803f13953270014bc5e906fe7fc0",
    "36e9fc67",
);
const ARM_STATE: &str = concat!(
    "505103150201030000000500000006000000070000000000000001020304050607081b00",
    "0000803e0000003f000000000000000000003042000000000201003a77f3ce7842f50fba",
    "ba309c4fb85bd2",
);
const ARM_SETPOINT: &str = concat!(
    "505103160201030000000500000006000000070000000000000001020304050607084900",
    "010000803e0000003f000000000000af4300000000000000000000000000400344000000",
    "0000000000000000000000b4420000000000003042000000000000000000003042000000",
    "00618ffa4e817cd288df5d8af0a0b8a2f4",
);
const TELEMETRY: &str = concat!(
    "505103200201030000000500000006000000070000000000000001020304050607081c00",
    "040063000000000000000200000000000000f83f00000000000000c0dcca4cb642a69cb7",
    "0f6e4ced40ebe2ee",
);
