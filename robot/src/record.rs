//! What a robot's runtime read and decided at one tick, as a recording holds it
//! (`/daemon/<name>/tick`), so that a replay can feed the same inputs through a fresh runtime
//! and check what it decides.
//!
//! A [`TickRecord`] holds every input of [`RobotRuntime::tick`] exactly: the tick's time, the
//! bus messages it took (as references to the daemon's recorded datagrams, which the replay
//! verifies again), the hardware values (odometry and scans as the core's f64, arm and lift
//! states as their wire payload's bytes), and the operator's calls on the core since the
//! previous tick. Its outputs are kept as a digest per field of the runtime's [`Tick`] (and the
//! drive command and lift set point in plain numbers, for plots); its `state` is the
//! controller's state for a viewer and is not compared.
//!
//! Guarantees: JSON round-trips every value exactly (serde_json with `float_roundtrip`; byte
//! strings in hex), so a replay's inputs are bit for bit the recorded ones; [`TickRecord::capture`]
//! reads only what it is given.

use crate::core::Phase;
use crate::detect::Scan;
use crate::runtime::{Inputs, Odometry, RobotRuntime, Stamped, Tick};
use palanquin_formation::pose::Pose2;
use palanquin_proto::hex::{decode as unhex, encode as hex};
use palanquin_proto::message::{self as m, Kind, Message};
use serde::{Deserialize, Serialize};

/// A bus message a tick took: the `n`-th datagram (from 0) this daemon recorded as received on
/// link `link` (`palanquin_record::Link` as its byte).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RxRef {
    /// The link's byte (0 the bus, 4 the bus's multicast group).
    pub link: u8,
    /// Its index among the link's received datagrams.
    pub n: u64,
}

/// An operator's call on the core between two ticks, applied before the next tick.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Operator {
    /// [`crate::RobotCore::operator_stop`] at this robot's time `at_ns`.
    Stop {
        /// When, ns (robot clock).
        at_ns: u64,
    },
    /// [`crate::RobotCore::abort`] at `at_ns`.
    Abort {
        /// When, ns (robot clock).
        at_ns: u64,
    },
}

impl Operator {
    /// Makes the call on `runtime`'s core.
    pub fn apply(&self, runtime: &mut RobotRuntime) {
        match *self {
            Operator::Stop { at_ns } => runtime.core_mut().operator_stop(at_ns),
            Operator::Abort { at_ns } => runtime.core_mut().abort(at_ns),
        }
    }
}

/// The newest odometry as the tick read it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct OdometryIn {
    /// Receive time, ns (robot clock).
    pub received_ns: u64,
    /// Sample number.
    pub seq: u64,
    /// Pose (x m, y m, theta rad), odometry frame.
    pub pose: [f64; 3],
    /// Body twist (vx, vy, omega).
    pub twist: [f64; 3],
}

/// The newest range scan as the tick read it; its values only when the sample is new to the
/// recording (the runtime hands a scan to the core once per sample).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScanIn {
    /// Receive time, ns (robot clock).
    pub received_ns: u64,
    /// Sample number.
    pub seq: u64,
    /// The scan, when this tick is the first to record this sample.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub values: Option<ScanValues>,
}

/// A scan's values: the angles in plain numbers, the ranges as the hex of their f64 bits (a
/// range may be infinite or NaN, which JSON cannot hold).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScanValues {
    /// First beam's angle, rad.
    pub angle_min: f64,
    /// Angle between beams, rad.
    pub angle_step: f64,
    /// Longest range, m.
    pub range_max: f64,
    /// Each range's f64, little-endian, in hex.
    pub ranges: String,
}

/// A hardware value in its wire form (the message's payload in hex).
pub use palanquin_proto::hex::WirePayload as WireIn;

/// The tick's outputs: a digest of each field of the runtime's [`Tick`] (the first 4 bytes of
/// the BLAKE3 of its `Debug` text, which writes every f64 exactly), and the commands in plain
/// numbers.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TickOut {
    /// The platform command (vx, vy, omega), if any.
    pub drive: Option<[f64; 3]>,
    /// The lift set point, m, if any.
    pub lift: Option<f64>,
    /// Bus messages sent (before fan-out).
    pub sends: usize,
    /// Whether the robot may exit.
    pub exit: bool,
    /// Digest per field, in [`OUTPUT_FIELDS`] order.
    pub digest: Vec<String>,
}

/// The names of the [`Tick`] fields whose digests [`TickOut::digest`] holds, in order.
pub const OUTPUT_FIELDS: [&str; 8] = [
    "drive",
    "odometry_fresh",
    "drive_watchdog_ns",
    "drive_ahead",
    "arm_setpoint",
    "lift",
    "bus",
    "exit",
];

/// The controller's state after the tick, for viewers (not compared by a replay).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TickState {
    /// Leads now.
    pub leader: bool,
    /// Leadership epoch.
    pub epoch: u32,
    /// The follower's mode ([`palanquin_follower::Mode::code`]).
    pub mode: u8,
    /// The whole task's phase, if one runs.
    pub phase: Option<String>,
    /// The team's stop: its reason, if stopped.
    pub stopped: Option<String>,
    /// The reference point Q (plan frame), m.
    pub q_ref: [f64; 2],
    /// The odometry pose, m and rad.
    pub pose: [f64; 3],
    /// The arm-fw's arm pose the core used (x m, y m, theta rad), if any.
    pub arm: Option<[f64; 3]>,
    /// The arm's distance from its home (its set point's x0), mm.
    pub arm_dev_mm: Option<f64>,
    /// The arm's force magnitude in the plane (its wrench's fx, fy), N.
    pub squeeze_n: Option<f64>,
}

/// One tick of a robot's runtime.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TickRecord {
    /// The tick's time, ns (robot clock).
    pub now_ns: u64,
    /// The loop's wake latency, µs (a daemon's loop; none in `sim`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wake_us: Option<f64>,
    /// The loop's compute time of the previous tick, µs (a daemon's loop; none in `sim`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub compute_us: Option<f64>,
    /// The bus messages this tick took, in order.
    pub bus: Vec<RxRef>,
    /// The operator's calls before it.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub operator: Vec<Operator>,
    /// The newest odometry.
    pub odometry: Option<OdometryIn>,
    /// The newest scan.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scan: Option<ScanIn>,
    /// The newest arm state.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arm: Option<WireIn>,
    /// The newest lift state.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lift: Option<WireIn>,
    /// What it decided.
    pub out: TickOut,
    /// The controller's state after it.
    pub state: TickState,
}

/// Why a recorded tick's inputs cannot be read back.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum InputError {
    /// A hex string is not hex.
    #[error("{field}: not hex ({why})")]
    Hex {
        /// The field.
        field: &'static str,
        /// What is wrong.
        why: String,
    },
    /// A payload is not hex or does not decode as its message.
    #[error("{field}: the payload {why}")]
    Payload {
        /// The field.
        field: &'static str,
        /// The message kind expected.
        kind: Kind,
        /// What is wrong.
        why: String,
    },
    /// A scan's ranges are not whole f64s.
    #[error("scan.values.ranges: {0} bytes is not a whole number of f64s")]
    Ranges(usize),
    /// A tick names a scan sample whose values no earlier tick recorded.
    #[error("scan: sample {0} has no recorded values")]
    ScanUnknown(u64),
}

/// The `Debug` text of each of a tick's output fields, in [`OUTPUT_FIELDS`] order (`Debug`
/// writes every f64 exactly, so equal texts are equal values).
pub fn output_texts(tick: &Tick) -> [String; 8] {
    [
        format!("{:?}", tick.drive),
        format!("{:?}", tick.odometry_fresh),
        format!("{:?}", tick.drive_watchdog_ns),
        format!("{:?}", tick.drive_ahead),
        format!("{:?}", tick.arm_setpoint),
        format!("{:?}", tick.lift),
        format!("{:?}", tick.bus),
        format!("{:?}", tick.exit),
    ]
}

/// The digests of a tick's fields, in [`OUTPUT_FIELDS`] order: 4 bytes of the BLAKE3 of each
/// field's [`output_texts`], hex.
pub fn digests(tick: &Tick) -> Vec<String> {
    output_texts(tick)
        .iter()
        .map(|t| hex(&blake3::hash(t.as_bytes()).as_bytes()[..4]))
        .collect()
}

fn wire_in<T: Copy + Into<Message>>(s: &Stamped<T>) -> WireIn {
    let msg: Message = s.value.into();
    // A hardware state is of a fixed size far below a datagram: it always encodes.
    WireIn::of(&msg, s.received_ns, s.seq).unwrap_or(WireIn {
        received_ns: s.received_ns,
        seq: s.seq,
        payload: String::new(),
    })
}

impl TickRecord {
    /// The record of a tick at `now_ns` that took the bus messages `bus` and read `inputs`,
    /// after the operator's calls `operator`, and decided `tick`; `runtime` is read after it.
    /// A scan's values are written when `scan_is_new` (the first tick to see that sample).
    pub fn capture(
        now_ns: u64,
        bus: Vec<RxRef>,
        inputs: &Inputs<'_>,
        operator: Vec<Operator>,
        tick: &Tick,
        runtime: &RobotRuntime,
        scan_is_new: bool,
    ) -> TickRecord {
        let mut r = TickCapture::new(now_ns, bus, inputs, operator, tick, runtime, scan_is_new);
        r.record.out.digest = digests(tick);
        r.record
    }
}

/// A tick's record whose output digests are made when it is serialised: a daemon's loop hands
/// this to its recording thread, which then pays for the digests (they format every number of
/// the tick's outputs), not the loop.
#[derive(Clone, Debug)]
pub struct TickCapture {
    record: TickRecord,
    tick: Tick,
}

impl Serialize for TickCapture {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut r = self.record.clone();
        r.out.digest = digests(&self.tick);
        r.serialize(s)
    }
}

impl TickCapture {
    /// [`TickRecord::capture`]'s record, its digests left to serialisation.
    pub fn new(
        now_ns: u64,
        bus: Vec<RxRef>,
        inputs: &Inputs<'_>,
        operator: Vec<Operator>,
        tick: &Tick,
        runtime: &RobotRuntime,
        scan_is_new: bool,
    ) -> TickCapture {
        let core = runtime.core();
        let arm = core.arm_state();
        let home = core.arm_home();
        let pose = runtime.pose();
        let record = TickRecord {
            now_ns,
            wake_us: None,
            compute_us: None,
            bus,
            operator,
            odometry: inputs.odometry.map(|o| OdometryIn {
                received_ns: o.received_ns,
                seq: o.seq,
                pose: [o.value.pose.x, o.value.pose.y, o.value.pose.theta],
                twist: o.value.twist,
            }),
            scan: inputs.scan.map(|s| ScanIn {
                received_ns: s.received_ns,
                seq: s.seq,
                values: scan_is_new.then(|| ScanValues {
                    angle_min: s.value.angle_min,
                    angle_step: s.value.angle_step,
                    range_max: s.value.range_max,
                    ranges: hex(&s
                        .value
                        .ranges
                        .iter()
                        .flat_map(|r| r.to_le_bytes())
                        .collect::<Vec<u8>>()),
                }),
            }),
            arm: inputs.arm.as_ref().map(wire_in),
            lift: inputs.lift.as_ref().map(wire_in),
            out: TickOut {
                drive: tick.drive.map(|d| [d.vx, d.vy, d.omega]),
                lift: tick.lift,
                sends: tick.bus.as_ref().map_or(0, |b| b.sends.len()),
                exit: tick.exit,
                digest: Vec::new(),
            },
            state: TickState {
                leader: core.is_leader(),
                epoch: core.epoch(),
                mode: core.follower().mode().code(),
                phase: core.phase().map(|p: Phase| p.name().to_string()),
                stopped: core.stopped().map(|(r, _)| format!("{r:?}")),
                q_ref: runtime.actions().q_ref,
                pose: [pose.x, pose.y, pose.theta],
                arm: arm.map(|s| {
                    [
                        f64::from(s.pose.x_a),
                        f64::from(s.pose.y_a),
                        f64::from(s.pose.theta_a),
                    ]
                }),
                arm_dev_mm: arm.map(|s| {
                    1e3 * f64::from(s.pose.x_a - home.x_a).hypot(f64::from(s.pose.y_a - home.y_a))
                }),
                squeeze_n: arm.map(|s| f64::from(s.wrench.fx).hypot(f64::from(s.wrench.fy))),
            },
        };
        TickCapture {
            record,
            tick: tick.clone(),
        }
    }

    /// Sets the loop's timing of this tick.
    pub fn set_timing(&mut self, wake_us: Option<f64>, compute_us: Option<f64>) {
        self.record.wake_us = wake_us;
        self.record.compute_us = compute_us;
    }
}

/// A recorded tick's hardware inputs, read back into the runtime's types.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Hardware {
    /// The odometry.
    pub odometry: Option<Stamped<Odometry>>,
    /// The scan's sample and receive time (its values are the [`ScanBook`]'s).
    pub scan: Option<(u64, u64)>,
    /// The arm state.
    pub arm: Option<Stamped<m::ArmState>>,
    /// The lift state.
    pub lift: Option<Stamped<m::LiftState>>,
}

/// The scans a replay has read so far, by sample number.
#[derive(Clone, Debug, Default)]
pub struct ScanBook {
    scans: std::collections::HashMap<u64, Scan>,
}

impl ScanBook {
    /// The scan of sample `seq`, if recorded.
    pub fn get(&self, seq: u64) -> Option<&Scan> {
        self.scans.get(&seq)
    }
}

fn decode_wire(field: &'static str, kind: Kind, w: &WireIn) -> Result<Message, InputError> {
    w.message(kind)
        .map_err(|why| InputError::Payload { field, kind, why })
}

impl TickRecord {
    /// The hardware inputs of this tick; a scan's values go into `book`.
    pub fn hardware(&self, book: &mut ScanBook) -> Result<Hardware, InputError> {
        let mut hw = Hardware {
            odometry: self.odometry.map(|o| Stamped {
                value: Odometry {
                    pose: Pose2::new(o.pose[0], o.pose[1], o.pose[2]),
                    twist: o.twist,
                },
                received_ns: o.received_ns,
                seq: o.seq,
            }),
            ..Hardware::default()
        };
        if let Some(s) = &self.scan {
            if let Some(v) = &s.values {
                let bytes = unhex(&v.ranges).map_err(|why| InputError::Hex {
                    field: "scan.values.ranges",
                    why,
                })?;
                if !bytes.len().is_multiple_of(8) {
                    return Err(InputError::Ranges(bytes.len()));
                }
                let ranges = bytes
                    .chunks_exact(8)
                    .map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
                    .collect();
                book.scans.insert(
                    s.seq,
                    Scan {
                        angle_min: v.angle_min,
                        angle_step: v.angle_step,
                        range_max: v.range_max,
                        ranges,
                    },
                );
            }
            if book.get(s.seq).is_none() {
                return Err(InputError::ScanUnknown(s.seq));
            }
            hw.scan = Some((s.seq, s.received_ns));
        }
        if let Some(a) = &self.arm
            && let Message::ArmState(v) = decode_wire("arm.payload", Kind::ArmState, a)?
        {
            hw.arm = Some(Stamped {
                value: v,
                received_ns: a.received_ns,
                seq: a.seq,
            });
        }
        if let Some(l) = &self.lift
            && let Message::LiftState(v) = decode_wire("lift.payload", Kind::LiftState, l)?
        {
            hw.lift = Some(Stamped {
                value: v,
                received_ns: l.received_ns,
                seq: l.seq,
            });
        }
        Ok(hw)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn bits() -> impl Strategy<Value = f64> {
        // Every f64 bit pattern but NaN and the infinities (JSON holds none of them).
        any::<u64>()
            .prop_map(f64::from_bits)
            .prop_filter("finite", |x| x.is_finite())
    }

    proptest! {
        /// A tick's inputs read back bit for bit: odometry through JSON numbers, a scan's ranges
        /// (any bits, NaN and infinities included) through hex, arm and lift states through their
        /// wire payload.
        #[test]
        fn inputs_round_trip_through_json_exactly(
            pose in proptest::array::uniform3(bits()),
            twist in proptest::array::uniform3(bits()),
            ranges in proptest::collection::vec(any::<u64>().prop_map(f64::from_bits), 0..40),
            height in any::<u32>().prop_map(f32::from_bits).prop_filter("finite", |x| x.is_finite()),
            load in -1e3f32..1e3,
            received in any::<u64>(),
        ) {
            let lift = m::LiftState { height, load };
            let rec = TickRecord {
                now_ns: received,
                wake_us: None,
                compute_us: None,
                bus: vec![RxRef { link: 0, n: 7 }],
                operator: vec![Operator::Abort { at_ns: 3 }],
                odometry: Some(OdometryIn { received_ns: received, seq: 1, pose, twist }),
                scan: Some(ScanIn {
                    received_ns: received,
                    seq: 9,
                    values: Some(ScanValues {
                        angle_min: -1.5,
                        angle_step: 0.01,
                        range_max: 8.0,
                        ranges: hex(&ranges.iter().flat_map(|r| r.to_le_bytes()).collect::<Vec<u8>>()),
                    }),
                }),
                arm: None,
                lift: Some(wire_in(&Stamped { value: lift, received_ns: received, seq: 2 })),
                out: TickOut { drive: None, lift: None, sends: 0, exit: false, digest: vec![] },
                state: TickState::default(),
            };
            let json = serde_json::to_vec(&rec).unwrap();
            let back: TickRecord = serde_json::from_slice(&json).unwrap();
            prop_assert_eq!(&back, &rec);
            let mut book = ScanBook::default();
            let hw = back.hardware(&mut book).unwrap();
            let o = hw.odometry.unwrap();
            prop_assert_eq!([o.value.pose.x, o.value.pose.y, o.value.pose.theta].map(f64::to_bits), pose.map(f64::to_bits));
            prop_assert_eq!(o.value.twist.map(f64::to_bits), twist.map(f64::to_bits));
            let scan = book.get(9).unwrap();
            let got: Vec<u64> = scan.ranges.iter().map(|r| r.to_bits()).collect();
            let want: Vec<u64> = ranges.iter().map(|r| r.to_bits()).collect();
            prop_assert_eq!(got, want);
            let l = hw.lift.unwrap();
            prop_assert_eq!(l.value.height.to_bits(), height.to_bits());
            prop_assert_eq!(l.value.load.to_bits(), load.to_bits());
        }
    }

    #[test]
    fn bad_inputs_say_what_is_wrong() {
        let rec = TickRecord {
            now_ns: 0,
            wake_us: None,
            compute_us: None,
            bus: vec![],
            operator: vec![],
            odometry: None,
            scan: Some(ScanIn {
                received_ns: 0,
                seq: 4,
                values: None,
            }),
            arm: None,
            lift: None,
            out: TickOut {
                drive: None,
                lift: None,
                sends: 0,
                exit: false,
                digest: vec![],
            },
            state: TickState::default(),
        };
        assert_eq!(
            rec.hardware(&mut ScanBook::default()),
            Err(InputError::ScanUnknown(4))
        );
        let mut short = rec.clone();
        short.scan = None;
        short.lift = Some(WireIn {
            received_ns: 0,
            seq: 0,
            payload: "00".into(),
        });
        let e = short.hardware(&mut ScanBook::default()).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("lift.payload: the payload does not decode"),
            "{e}"
        );
        short.lift = Some(WireIn {
            received_ns: 0,
            seq: 0,
            payload: "0".into(),
        });
        let e = short.hardware(&mut ScanBook::default()).unwrap_err();
        assert!(e.to_string().contains("not hex"), "{e}");
    }
}
