//! The recording format: topics, schemas, the identity metadata and the datagram layout
//! (documented at the crate root). Both the writer and the reader take them from here only.

use serde::{Deserialize, Serialize};

/// The recording format's version: a reader reads exactly this one. Bump it on any change of a
/// topic, a schema, the datagram layout or the metadata's keys.
pub const FORMAT_VERSION: u32 = 1;
/// The MCAP header's profile.
pub const PROFILE: &str = "palanquin";
/// The name of the metadata record that says who wrote the file.
pub const METADATA_NAME: &str = "palanquin";
/// The message encoding of the datagram channels (layout at the crate root).
pub const DATAGRAM_ENCODING: &str = "palanquin.datagram.v1";
/// Ground truth.
pub const TOPIC_TRUTH: &str = "/truth";
/// Events as foxglove.Log.
pub const TOPIC_EVENTS: &str = "/events";
/// foxglove.SceneUpdate.
pub const TOPIC_SCENE: &str = "/scene";
/// foxglove.FrameTransforms.
pub const TOPIC_TF: &str = "/tf";

/// A JSON channel's schema: its name and its JSON schema's text (`jsonschema` encoding).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct JsonSchema {
    /// The schema's name, e.g. `"palanquin.Truth"`.
    pub name: &'static str,
    /// The JSON schema (draft 2020-12).
    pub data: &'static str,
}

/// `/truth`'s schema.
pub const TRUTH_SCHEMA: JsonSchema = JsonSchema {
    name: SCHEMA_TRUTH,
    data: SCHEMA_TRUTH_JSON,
};
/// `/events`' schema (Foxglove's).
pub const LOG_SCHEMA: JsonSchema = JsonSchema {
    name: SCHEMA_LOG,
    data: SCHEMA_LOG_JSON,
};
/// `/scene`'s schema (Foxglove's).
pub const SCENE_SCHEMA: JsonSchema = JsonSchema {
    name: SCHEMA_SCENE,
    data: SCHEMA_SCENE_JSON,
};
/// `/tf`'s schema (Foxglove's).
pub const TF_SCHEMA: JsonSchema = JsonSchema {
    name: SCHEMA_TF,
    data: SCHEMA_TF_JSON,
};
/// The schema of the launcher's `/robot/<name>/telemetry` channels (a robotd's controller
/// state as the launcher received it), written with [`crate::Recorder::record_json`].
pub const ROBOT_TELEMETRY_SCHEMA: JsonSchema = JsonSchema {
    name: "palanquin.RobotTelemetry",
    data: include_str!("../schemas/palanquin/RobotTelemetry.json"),
};

/// The topic of the launcher's view of robot `name`'s controller state.
pub fn channel_robot_telemetry(name: &str) -> String {
    format!("/robot/{name}/telemetry")
}

/// The names of this crate's own schemas: a caller's JSON channel may not reuse them.
pub(crate) const OWN_SCHEMAS: [&str; 6] = [
    SCHEMA_DATAGRAM,
    SCHEMA_TICK,
    SCHEMA_TRUTH,
    SCHEMA_LOG,
    SCHEMA_SCENE,
    SCHEMA_TF,
];

/// Bytes before the sealed datagram in a datagram message: clock (8), peer (2), link (1).
pub(crate) const DATAGRAM_PREFIX: usize = 11;

pub(crate) const KEY_FORMAT: &str = "recording_format";
pub(crate) const KEY_VERSION: &str = "palanquin_version";
pub(crate) const KEY_PROTOCOL: &str = "protocol_version";
pub(crate) const KEY_SCENARIO: &str = "scenario";
pub(crate) const KEY_SEED: &str = "seed";
pub(crate) const KEY_TEAM: &str = "team";

pub(crate) const SCHEMA_DATAGRAM: &str = "palanquin.Datagram";
pub(crate) const SCHEMA_DATAGRAM_TEXT: &str = include_str!("../schemas/palanquin/Datagram.txt");
pub(crate) const SCHEMA_TICK: &str = "palanquin.Tick";
pub(crate) const SCHEMA_TICK_JSON: &str = include_str!("../schemas/palanquin/Tick.json");
pub(crate) const SCHEMA_TRUTH: &str = "palanquin.Truth";
pub(crate) const SCHEMA_TRUTH_JSON: &str = include_str!("../schemas/palanquin/Truth.json");
pub(crate) const SCHEMA_LOG: &str = "foxglove.Log";
pub(crate) const SCHEMA_LOG_JSON: &str = include_str!("../schemas/foxglove/Log.json");
pub(crate) const SCHEMA_SCENE: &str = "foxglove.SceneUpdate";
pub(crate) const SCHEMA_SCENE_JSON: &str = include_str!("../schemas/foxglove/SceneUpdate.json");
pub(crate) const SCHEMA_TF: &str = "foxglove.FrameTransforms";
pub(crate) const SCHEMA_TF_JSON: &str = include_str!("../schemas/foxglove/FrameTransforms.json");

/// The topic of daemon `name`'s datagrams in `direction`.
pub fn channel_datagrams(name: &str, direction: Direction) -> String {
    format!("/daemon/{name}/{}", direction.as_str())
}

/// The topic of daemon `name`'s core ticks.
pub fn channel_tick(name: &str) -> String {
    format!("/daemon/{name}/tick")
}

/// Whether a datagram came in or went out.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    /// Received by the daemon.
    Rx,
    /// Sent by the daemon.
    Tx,
}

impl Direction {
    /// `"rx"` or `"tx"`, the topic's last part.
    pub fn as_str(self) -> &'static str {
        match self {
            Direction::Rx => "rx",
            Direction::Tx => "tx",
        }
    }
}

/// Which link a datagram travelled (its byte in the datagram layout).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[repr(u8)]
pub enum Link {
    /// The team bus between robot daemons.
    Bus = 0,
    /// A robot's hardware link to the plant (or the platform): drive commands, odometry,
    /// range scans, the lift.
    Hardware = 1,
    /// A robot's link to its arm-fw: set points, arm states.
    Arm = 2,
    /// Telemetry to the launcher.
    Telemetry = 3,
    /// The team bus's multicast group (its own receiver and replay window beside [`Link::Bus`]).
    BusGroup = 4,
}

impl Link {
    /// Every link, in byte order.
    pub const ALL: [Link; 5] = [
        Link::Bus,
        Link::Hardware,
        Link::Arm,
        Link::Telemetry,
        Link::BusGroup,
    ];

    /// The link whose byte is `b`, if any.
    pub fn from_u8(b: u8) -> Option<Link> {
        Link::ALL.get(usize::from(b)).copied()
    }
}

/// A member of the recorded team.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Member {
    /// The robot's name (the paper's letter), also its daemon's name in the topics.
    pub name: String,
    /// Its member id on the bus.
    pub id: u16,
}

/// What the run was, written into the identity metadata.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RunInfo {
    /// Scenario name.
    pub scenario: String,
    /// The run's seed.
    pub seed: u64,
    /// The team, in plant order.
    pub team: Vec<Member>,
}

/// One robot's true pose.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotTruth {
    /// Member id.
    pub id: u16,
    /// Platform pose (x m, y m, theta rad), world frame.
    pub pose: [f64; 3],
}

/// The object's true state.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectTruth {
    /// Pose of the object's centre (x m, y m, phi rad), world frame.
    pub pose: [f64; 3],
    /// Normal force at each robot's contact, N, in the team's order.
    pub normals: Vec<f64>,
}

/// The plant's ground truth at one record step (`/truth`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Truth {
    /// Every robot, in plant order.
    pub robots: Vec<RobotTruth>,
    /// The object, if the scenario has one.
    pub object: Option<ObjectTruth>,
}

/// The datagram message's data: the layout at the crate root.
pub(crate) fn encode_datagram(clock_ns: u64, peer: u16, link: Link, bytes: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(DATAGRAM_PREFIX + bytes.len());
    out.extend_from_slice(&clock_ns.to_le_bytes());
    out.extend_from_slice(&peer.to_le_bytes());
    out.push(link as u8);
    out.extend_from_slice(bytes);
    out
}

/// The fields of a datagram message, or why it is not one.
pub(crate) fn decode_datagram(data: &[u8]) -> Result<(u64, u16, Link, &[u8]), String> {
    if data.len() < DATAGRAM_PREFIX {
        return Err(format!(
            "{} bytes, shorter than the {DATAGRAM_PREFIX}-byte prefix",
            data.len()
        ));
    }
    let (prefix, bytes) = data.split_at(DATAGRAM_PREFIX);
    let mut clock = [0u8; 8];
    clock.copy_from_slice(&prefix[..8]);
    let peer = u16::from_le_bytes([prefix[8], prefix[9]]);
    let link = Link::from_u8(prefix[10]).ok_or_else(|| format!("unknown link {}", prefix[10]))?;
    Ok((u64::from_le_bytes(clock), peer, link, bytes))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn datagram_layout_round_trips_and_is_the_documented_bytes() {
        let data = encode_datagram(0x0102_0304_0506_0708, 0x0a0b, Link::Arm, &[0xee, 0xff]);
        assert_eq!(
            data,
            [8, 7, 6, 5, 4, 3, 2, 1, 0x0b, 0x0a, 2, 0xee, 0xff],
            "little-endian clock, peer, link, then the bytes"
        );
        let (clock, peer, link, bytes) = decode_datagram(&data).unwrap();
        assert_eq!(
            (clock, peer, link, bytes),
            (0x0102_0304_0506_0708, 0x0a0b, Link::Arm, &[0xee, 0xff][..])
        );
    }

    #[test]
    fn short_or_unknown_link_is_refused() {
        assert!(decode_datagram(&[0; 10]).unwrap_err().contains("10 bytes"));
        let mut data = encode_datagram(1, 2, Link::Bus, &[]);
        data[10] = 5;
        assert_eq!(decode_datagram(&data).unwrap_err(), "unknown link 5");
        for l in Link::ALL {
            assert_eq!(Link::from_u8(l as u8), Some(l));
        }
    }

    #[test]
    fn topics_are_the_documented_names() {
        assert_eq!(channel_datagrams("B", Direction::Rx), "/daemon/B/rx");
        assert_eq!(
            channel_datagrams("plant", Direction::Tx),
            "/daemon/plant/tx"
        );
        assert_eq!(channel_tick("A"), "/daemon/A/tick");
    }
}
