//! # palanquin-record
//!
//! One MCAP file per run: what every daemon sent and received, what each core read and
//! decided at every tick, the plant's ground truth, the team's events and a Foxglove scene.
//! [`Recorder`] writes it, [`Recording`] reads it back and checks it. Logic and file IO only:
//! no sockets and no clock reads, every time is passed in.
//!
//! ## Time
//! Every message's MCAP `log_time` (and `publish_time`) is the run's **reference time**, ns,
//! given by the caller: the simulation's time in `sim`, the launcher host's monotonic clock in
//! `run`. One time base for the whole file, so "all channels in log-time order" is the order
//! things happened. A datagram also carries its time on its **daemon's clock**
//! ([`Datagram::clock_ns`]), which is what that daemon's runtime saw and what replay feeds it.
//!
//! ## Example
//! ```
//! use palanquin_record::*;
//! use std::io::Cursor;
//!
//! let run = RunInfo {
//!     scenario: "exp1".into(),
//!     seed: 7,
//!     team: vec![Member { name: "B".into(), id: 1 }, Member { name: "A".into(), id: 2 }],
//! };
//! // In a run: Recorder::create(path, &run)?.
//! let mut rec = Recorder::new(Cursor::new(Vec::new()), &run)?;
//! let sealed = [0u8; 54]; // a datagram as a daemon received it
//! let datagram = Datagram { clock_ns: 1_000_123, link: Link::Bus, peer: 2, bytes: &sealed };
//! rec.record_datagram("B", Direction::Rx, 1_000_000, &datagram)?;
//! rec.record_tick("B", 1_000_000, &serde_json::json!({"inputs": {}, "outputs": {}}))?;
//! let file = rec.finish()?.into_inner();
//!
//! let read = Recording::from_bytes(&file)?;
//! assert_eq!(read.run(), &run);
//! let rx = read.datagrams("B", Direction::Rx)?;
//! assert_eq!((rx[0].clock_ns, rx[0].peer, rx[0].bytes), (1_000_123, 2, &sealed[..]));
//! assert_eq!(read.daemons(), ["B"]);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! ## Channels (names are stable; recording format [`FORMAT_VERSION`])
//! | topic | schema (encoding) | message encoding | one message |
//! |---|---|---|---|
//! | `/daemon/<name>/rx` | `palanquin.Datagram` (`text`: the layout below) | [`DATAGRAM_ENCODING`] | a datagram the daemon received |
//! | `/daemon/<name>/tx` | `palanquin.Datagram` | [`DATAGRAM_ENCODING`] | a datagram the daemon sent |
//! | `/daemon/<name>/tick` | `palanquin.Tick` (`jsonschema`) | `json` | one core tick's inputs and outputs, a JSON object of the caller's type |
//! | `/truth` | `palanquin.Truth` (`jsonschema`) | `json` | [`Truth`]: the plant's ground truth at one record step |
//! | `/events` | `foxglove.Log` (`jsonschema`) | `json` | a phase, stop, handover or failure ([`foxglove::Log`]) |
//! | `/scene` | `foxglove.SceneUpdate` (`jsonschema`) | `json` | robots, object, obstacles, planned path ([`foxglove::scene_update`]) |
//! | `/tf` | `foxglove.FrameTransforms` (`jsonschema`) | `json` | `world` -> each robot ([`foxglove::frame_transforms`]) |
//! | `/robot/<name>/telemetry` | `palanquin.RobotTelemetry` (`jsonschema`) | `json` | the launcher's part: a robotd's controller state as received ([`Recorder::record_json`], [`ROBOT_TELEMETRY_SCHEMA`]) |
//!
//! A caller may add JSON channels of its own with [`Recorder::record_json`] (its topic, schema
//! name and JSON schema); the launcher's `/robot/<name>/telemetry` is one.
//!
//! A channel appears in the file when its first message is written. The Foxglove schemas are
//! Foxglove's own JSON schemas, copied unchanged from the foxglove-sdk repository
//! (`schemas/jsonschema`, MIT licence, beside them in `schemas/foxglove/`); ours are in
//! `schemas/palanquin/`.
//!
//! **The datagram layout** ([`DATAGRAM_ENCODING`]): the MCAP message's data is, little-endian,
//! `clock_ns: u64` (the daemon's clock), `peer: u16` (the sender's id for rx, the destination's
//! for tx; [`palanquin_proto::ids`]), `link: u8` ([`Link`]), then the sealed datagram's bytes to
//! the end, exactly as on the wire (header, bincode payload and MAC, at most
//! [`palanquin_proto::MAX_DATAGRAM`] bytes). Binary, not base64 in JSON: the MACs do not
//! compress, and a 60 s run stays within a few MB.
//!
//! ## Parts, metadata and the merge
//! A daemon records its own part on its own machine: [`Part`] writes it from a thread of its
//! own, and the daemon's threads only hand items to its [`Tape`] (a bounded queue that never
//! blocks; what does not fit is dropped and counted). A part's metadata record
//! `daemon/<name>` says what the replay needs to build the same daemon (`kind`: `robotd`,
//! `arm-fw` or `sim`; its configuration's text, incarnation, clock, floors, never the key).
//! [`merge`] joins a run's parts into one file, in log-time order, every channel, schema,
//! sequence number and metadata record kept, with the caller's records first (`palanquin run`
//! adds `scenario`: the scenario's text, path and seed, for a what-if).
//!
//! ## Identity
//! The file's MCAP header has profile [`PROFILE`]; one metadata record named [`METADATA_NAME`]
//! holds `recording_format` ([`FORMAT_VERSION`]), `palanquin_version`, `protocol_version`
//! ([`palanquin_proto::PROTOCOL_VERSION`]), `scenario`, `seed` and `team` (a JSON list of
//! `{"name", "id"}`; see [`RunInfo`]). A reader refuses a file without it
//! ([`ReadError::Foreign`]) and one of another format version ([`ReadError::Version`]) before
//! reading anything else of it.
//!
//! ## Size
//! A synthetic 3-robot team at the real rates (bus 50 Hz per member: each member's Status to both
//! peers and the leader's full Plan; odometry in and a full 32-twist DriveCmd out at 100 Hz per
//! robot; one arm-fw link at 100 Hz each way; JSON ticks at 100 Hz per robot; truth at 50 Hz;
//! scene and transforms at 10 Hz) records 1,600 datagrams and about 1,970 messages per second:
//! about 107 kB per recorded second with zstd at its default level, 6.4 MB for a 60 s run; with
//! exp1's two robots, 900 datagrams a second, 70 kB per recorded second and 4.2 MB for its 60 s
//! (`a_minute_of_the_team_is_a_few_mb` prints them). The 16-byte MACs and the sequence numbers
//! and clocks of every datagram do not compress; zstd's level 19 gains 13 % at 20 times the
//! time.
//!
//! ## Reading guarantees
//! [`Recording::from_bytes`] never panics, and a damaged size makes it allocate at most 64 MiB
//! for a chunk: every input is either a valid recording or a [`ReadError`] saying what and at
//! which byte. The data section's CRC is checked before anything is decompressed, and each
//! chunk's CRC before its records are read, so a changed byte anywhere the messages come from
//! is an error, never a silently different message; bytes after the data section (the
//! summary, which this reader does not need) may change without effect. The whole file is
//! read into memory (a run's recording is a few MB).

mod format;
pub mod foxglove;
mod merge;
mod part;
mod read;
mod write;

pub use format::{
    DATAGRAM_ENCODING, Direction, FORMAT_VERSION, Link, METADATA_NAME, Member, ObjectTruth,
    PROFILE, RobotTruth, RunInfo, Truth, channel_datagrams, channel_tick,
};
pub use format::{
    JsonSchema, LOG_SCHEMA, ROBOT_TELEMETRY_SCHEMA, SCENE_SCHEMA, TF_SCHEMA, TRUTH_SCHEMA,
    channel_robot_telemetry,
};
pub use format::{TOPIC_EVENTS, TOPIC_SCENE, TOPIC_TF, TOPIC_TRUTH};
pub use merge::merge;
pub use part::{Part, RecordTo, Tape};
pub use read::{ChannelInfo, DatagramRecord, MessageRef, ReadError, Recording};
pub use write::{Datagram, RecordError, Recorder};
