//! Golden bytes: the header layout and one datagram of each kind, byte for byte.
//!
//! The hex constants were produced once by this code and checked by hand against the layout
//! in `src/header.rs` (magic "PQ", version 4, kind, team 0x0102, sender 3, destination 0,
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
                flags: StatusFlags::HOLDING.union(StatusFlags::PHASE_DONE),
                health: Health::Degraded,
                phase: TaskPhase::Lift,
                phase_epoch: 0x0102_0304,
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
            Phase {
                task_id: 1,
                phase: TaskPhase::Release,
                phase_epoch: 9,
                aborting: true,
                since_ns: 0x0102_0304_0506_0708,
            }
            .into(),
            PHASE,
        ),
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
        (LiftCmd { height: 0.125 }.into(), LIFT_CMD),
        (
            LiftState {
                height: 0.125,
                load: -2.0,
            }
            .into(),
            LIFT_STATE,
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
            "04",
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
    "505104010201030000000500000006000000070000000000000001020304050607084200",
    "09000000e80300000000000000e1f50502000000803f000000c00000003f0000803e0000",
    "0000000000be0000803f000000c00000003f0000803e00000000000000bed5bf289e26f6",
    "0acfedf6e0da991a5f98",
);
const TASK: &str = concat!(
    "505104020201030000000500000006000000070000000000000001020304050607085c00",
    "0100000001000100000d0c0b0a0100020001010000a03f00000000000000000000000000",
    "00304200000000010000af43000000000000000000000000004003440000000000000000",
    "000000000000b442000000000000304200000000d4a849fb51d3eaceb90ffa5dbcda8fc3",
);
const STATUS: &str = concat!(
    "505104030201030000000500000006000000070000000000000001020304050607084500",
    "0000803f000000c00000003f0000803e00000000000000be0000803e0000003f00000000",
    "0000000000003042000000000209000000002d3101000000001001020404030201968766",
    "1516238f2d51bfe222e998dea9",
);
const HANDOVER: &str = concat!(
    "505104040201030000000500000006000000070000000000000001020304050607080a00",
    "0100000002000600000038b9297bd1e0964c171a8ee345b5d368",
);
const STOP: &str = concat!(
    "505104050201030000000500000006000000070000000000000001020304050607080700",
    "030b0a00000200af3c985fea233dde4a56c97d417fc81f",
);
const JOIN: &str = concat!(
    "505104060201030000000500000006000000070000000000000001020304050607080400",
    "03000203be85455e71a4a2546ae6799eea56d1b5",
);
const LEAVE: &str = concat!(
    "505104070201030000000500000006000000070000000000000001020304050607080200",
    "03006a256ca38c7b1be7b9f96289002fafd0",
);
const DRIVE_CMD: &str = concat!(
    "505104100201030000000500000006000000070000000000000001020304050607083200",
    "0000803e00000000000000be80f0fa02001f0afa00c2eb0b02000000803e000000000000",
    "00be0000000000000000000000000c6f3ad1a9217f0dea67465e54c5e2fb",
);
const ODOMETRY: &str = concat!(
    "505104110201030000000500000006000000070000000000000001020304050607082800",
    "0000803f000000c00000003f0000803e00000000000000be01000000ffffffff00000000",
    "ffffff7f1e9a0bec0d0f39932cf838fb21209b75",
);
const RANGE_SCAN: &str = concat!(
    "505104120201030000000500000006000000070000000000000001020304050607081a00",
    "000080bf0000003f0000004103000000803f0000000000002040b1ec9a7ccba9fae3e9e2",
    "00c4c90576b0",
);
const ARM_CMD: &str = concat!(
    "505104130201030000000500000006000000070000000000000001020304050607080c00",
    "0000003e0000803e0000003f188c6ac3f58ab7d4e7dbd51b1f67329b",
);
const ARM_SENSORS: &str = concat!(
    "505104140201030000000500000006000000070000000000000001020304050607081800",
    "0000003e0000803e0000003f00000000000000be0000803f53b203d3405c1244d7109ebc",
    "1d86a97b",
);
const ARM_STATE: &str = concat!(
    "505104150201030000000500000006000000070000000000000001020304050607081b00",
    "0000803e0000003f000000000000000000003042000000000201008edf3b32a7326bc424",
    "1c3997400e89c5",
);
const ARM_SETPOINT: &str = concat!(
    "505104160201030000000500000006000000070000000000000001020304050607084900",
    "010000803e0000003f000000000000af4300000000000000000000000000400344000000",
    "0000000000000000000000b4420000000000003042000000000000000000003042000000",
    "00f9381cd67c9a93312ceb06afa0918123",
);
const PHASE: &str = concat!(
    "505104080201030000000500000006000000070000000000000001020304050607081200",
    "0100000007090000000108070605040302019a6dce3f20e36a2c5e1a866380df1c04",
);
const LIFT_CMD: &str = concat!(
    "505104170201030000000500000006000000070000000000000001020304050607080400",
    "0000003ea9a197b2b594493adf1653e91d377472",
);
const LIFT_STATE: &str = concat!(
    "505104180201030000000500000006000000070000000000000001020304050607080800",
    "0000003e000000c04ae2a6f3aeec79bd0f8db9c86ad63031",
);
const TELEMETRY: &str = concat!(
    "505104200201030000000500000006000000070000000000000001020304050607081c00",
    "040063000000000000000200000000000000f83f00000000000000c0c5be23f2a39c12e1",
    "a3d79107e76e95fa",
);
