//! The plant's ground truth on the telemetry channels, and its layout on the wire.
//!
//! The `plant` daemon sends, at its telemetry rate, one proto `Telemetry` message for the
//! object ([`OBJECT_CHANNEL`]) and one per robot ([`ROBOT_CHANNEL_BASE`] + robot index), so
//! any team size fits the 64 values of a message. `palanquin run` reads them to compute the
//! same metrics `palanquin sim` computes from the [`World`](crate::World) directly; both use
//! [`bending_ratio`]. The first value of each layout is its version.

use crate::config::ObjectConfig;
use crate::world::{GroundTruth, StepOutput};

/// Channel of the object's truth.
pub const OBJECT_CHANNEL: u16 = 1;
/// Channel of robot `i`'s truth is this plus `i` (0-based, the world's order).
pub const ROBOT_CHANNEL_BASE: u16 = 256;
/// Layout version (the first value of each message).
pub const VERSION: f64 = 1.0;
const OBJECT_LEN: usize = 8;
const ROBOT_LEN: usize = 17;

/// The board's worst bending as a fraction of what breaks it: the larger of stress over
/// flexural strength and compression over the buckling load; 0 for a rigid object or none.
pub fn bending_ratio(truth: &GroundTruth, object: Option<&ObjectConfig>) -> f64 {
    let (Some(b), Some(ObjectConfig::Board(cfg))) = (truth.board.as_ref(), object) else {
        return 0.0;
    };
    let buckling = if b.critical_load > 0.0 {
        b.compression / b.critical_load
    } else {
        0.0
    };
    (b.stress / cfg.flexural_strength).max(buckling)
}

/// The object's truth at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ObjectTelemetry {
    /// Plant time, s.
    pub t: f64,
    /// Pose of the object's centre (x, y, phi), world.
    pub pose: [f64; 3],
    /// Dropped or broken (or no object in the world).
    pub gone: bool,
    /// Physical failures so far.
    pub failures: u32,
    /// [`bending_ratio`].
    pub bending_ratio: f64,
}

/// One robot's truth at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RobotTruthTelemetry {
    /// Plant time, s.
    pub t: f64,
    /// Platform pose (x, y, theta), world.
    pub pose: [f64; 3],
    /// Executed body twist (vx, vy, omega).
    pub twist: [f64; 3],
    /// Palm pose in its base frame (the arm frame for the active arm).
    pub palm_pose: [f64; 3],
    /// Effector wrench on the object (Fx, Fy, Mz), base frame.
    pub wrench: [f64; 3],
    /// Palm centre, world (x, y).
    pub palm_world: [f64; 2],
    /// Normal force at the contact, N.
    pub normal: f64,
}

impl ObjectTelemetry {
    /// From a step's output (`failures`: how many so far).
    pub fn from_output(out: &StepOutput, failures: u32, object: Option<&ObjectConfig>) -> Self {
        let ob = &out.truth.object;
        Self {
            t: out.time,
            pose: ob.pose,
            gone: ob.gone,
            failures,
            bending_ratio: bending_ratio(&out.truth, object),
        }
    }

    /// The values on the wire.
    pub fn to_values(&self) -> [f64; OBJECT_LEN] {
        let p = self.pose;
        [
            VERSION,
            self.t,
            p[0],
            p[1],
            p[2],
            f64::from(u8::from(self.gone)),
            f64::from(self.failures),
            self.bending_ratio,
        ]
    }

    /// Reads the values; `None` unless they have this layout.
    pub fn from_values(v: &[f64]) -> Option<Self> {
        (v.len() == OBJECT_LEN && v[0] == VERSION).then(|| Self {
            t: v[1],
            pose: [v[2], v[3], v[4]],
            gone: v[5] != 0.0,
            failures: v[6] as u32,
            bending_ratio: v[7],
        })
    }
}

impl RobotTruthTelemetry {
    /// Robot `i`'s truth from a step's output.
    pub fn from_output(out: &StepOutput, i: usize) -> Self {
        let (p, e) = (&out.truth.platforms[i], &out.truth.effectors[i]);
        Self {
            t: out.time,
            pose: p.pose,
            twist: p.twist,
            palm_pose: e.palm_pose,
            wrench: e.wrench,
            palm_world: [e.palm_world[0], e.palm_world[1]],
            normal: out.truth.contacts.get(i).map_or(0.0, |c| c.normal),
        }
    }

    /// The values on the wire.
    pub fn to_values(&self) -> [f64; ROBOT_LEN] {
        let mut v = [0.0; ROBOT_LEN];
        v[0] = VERSION;
        v[1] = self.t;
        v[2..5].copy_from_slice(&self.pose);
        v[5..8].copy_from_slice(&self.twist);
        v[8..11].copy_from_slice(&self.palm_pose);
        v[11..14].copy_from_slice(&self.wrench);
        v[14..16].copy_from_slice(&self.palm_world);
        v[16] = self.normal;
        v
    }

    /// Reads the values; `None` unless they have this layout.
    pub fn from_values(v: &[f64]) -> Option<Self> {
        if v.len() != ROBOT_LEN || v[0] != VERSION {
            return None;
        }
        let a3 = |i: usize| [v[i], v[i + 1], v[i + 2]];
        Some(Self {
            t: v[1],
            pose: a3(2),
            twist: a3(5),
            palm_pose: a3(8),
            wrench: a3(11),
            palm_world: [v[14], v[15]],
            normal: v[16],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layouts_round_trip_and_refuse_others() {
        let o = ObjectTelemetry {
            t: 1.5,
            pose: [1.0, 2.0, 0.5],
            gone: true,
            failures: 2,
            bending_ratio: 0.25,
        };
        assert_eq!(ObjectTelemetry::from_values(&o.to_values()), Some(o));
        let r = RobotTruthTelemetry {
            t: 1.5,
            pose: [1.0, 2.0, 0.5],
            twist: [0.3, 0.0, 0.1],
            palm_pose: [0.0, 0.5, 0.01],
            wrench: [1.0, 44.0, -0.5],
            palm_world: [1.2, 2.4],
            normal: 43.0,
        };
        let v = r.to_values();
        assert_eq!(RobotTruthTelemetry::from_values(&v), Some(r));
        assert_eq!(RobotTruthTelemetry::from_values(&v[..16]), None);
        assert_eq!(
            ObjectTelemetry::from_values(&v),
            None,
            "a robot's layout is not an object's"
        );
    }

    #[test]
    fn the_boards_bending_ratio_is_zero_for_a_box_and_positive_when_loaded() {
        let mut w = crate::World::new(crate::paper::exp6(1)).expect("exp6 world");
        let none = vec![crate::world::RobotInput::default(); 3];
        for _ in 0..200 {
            w.step(1e-3, &none).expect("steps");
        }
        let out = w.step(1e-3, &none).expect("steps").clone();
        let ratio = bending_ratio(&out.truth, w.config().object.as_ref());
        assert!(
            ratio > 0.0 && ratio < 1.0,
            "board under its own weight: {ratio}"
        );
        let b = crate::World::new(crate::paper::exp1(1)).expect("exp1 world");
        assert_eq!(
            bending_ratio(&b.output().truth, b.config().object.as_ref()),
            0.0
        );
    }
}
