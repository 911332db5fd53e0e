//! The writer: one MCAP file per run, zstd-compressed chunks with CRCs, the identity metadata
//! first, a channel (and its schema) added when its first message comes.

use crate::format::{self, Direction, Link, RunInfo};
use crate::foxglove::{FrameTransforms, Log, SceneUpdate};
use mcap::records::{MessageHeader, Metadata};
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::Path;

/// Why a recording could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// Creating the file failed.
    #[error("cannot create the recording {path}: {source}")]
    Create {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// The MCAP writer failed (usually an IO error underneath).
    #[error("writing the recording: {0}")]
    Mcap(#[from] mcap::McapError),
    /// A value could not be serialised to JSON (e.g. a map with non-string keys).
    #[error("serialising a {topic} message: {source}")]
    Json {
        /// The channel.
        topic: String,
        /// Why.
        source: serde_json::Error,
    },
    /// A JSON channel's message must be a JSON object (Foxglove's rule, and the schemas').
    #[error("a {topic} message must serialise to a JSON object, found {found}")]
    NotAnObject {
        /// The channel.
        topic: String,
        /// What it was instead ("array", "number", ...).
        found: &'static str,
    },
    /// A datagram longer than any the protocol allows.
    #[error("a datagram of {len} bytes on {topic} (the protocol's largest is {max})")]
    TooLong {
        /// The channel.
        topic: String,
        /// Its length.
        len: usize,
        /// [`palanquin_proto::MAX_DATAGRAM`].
        max: usize,
    },
}

/// One datagram as a daemon received or sent it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Datagram<'a> {
    /// Its time on the daemon's clock, ns: the receive time for rx, the send time for tx.
    pub clock_ns: u64,
    /// The link it travelled.
    pub link: Link,
    /// The sender's id (rx) or the destination's (tx).
    pub peer: u16,
    /// The sealed datagram as on the wire.
    pub bytes: &'a [u8],
}

/// Writes one run's recording. Call [`Recorder::finish`] at the end: without it the file has
/// no summary and no end magic, and [`crate::Recording`] refuses it as truncated.
pub struct Recorder<W: Write + Seek> {
    mcap: mcap::Writer<W>,
    /// Channel id and next sequence number per topic.
    channels: HashMap<String, (u16, u32)>,
    /// Schema id per schema name.
    schemas: HashMap<&'static str, u16>,
    /// Schema id per schema name, of copied messages.
    copied_schemas: HashMap<String, u16>,
}

impl Recorder<BufWriter<File>> {
    /// Creates (or truncates) the file at `path` and writes the identity of `run` into it.
    pub fn create(path: &Path, run: &RunInfo) -> Result<Self, RecordError> {
        let file = File::create(path).map_err(|source| RecordError::Create {
            path: path.display().to_string(),
            source,
        })?;
        Recorder::new(BufWriter::new(file), run)
    }
}

impl<W: Write + Seek> Recorder<W> {
    /// A recorder writing into `out` (a file, or a `Cursor<Vec<u8>>` in tests), starting with
    /// the identity of `run`.
    pub fn new(out: W, run: &RunInfo) -> Result<Self, RecordError> {
        let options = mcap::WriteOptions::new()
            .profile(format::PROFILE)
            .library(concat!("palanquin-record/", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .calculate_chunk_crcs(true)
            .calculate_data_section_crc(true)
            // Compress on the recording thread when a chunk fills: no hidden worker threads
            // beside a daemon's loops, and the same bytes for the same messages.
            .compression_threads(0);
        let mut mcap = options.create(out)?;
        let team = serde_json::to_string(&run.team).map_err(|source| RecordError::Json {
            topic: "metadata".into(),
            source,
        })?;
        let metadata: BTreeMap<String, String> = [
            (format::KEY_FORMAT, format::FORMAT_VERSION.to_string()),
            (format::KEY_VERSION, env!("CARGO_PKG_VERSION").to_string()),
            (
                format::KEY_PROTOCOL,
                palanquin_proto::PROTOCOL_VERSION.to_string(),
            ),
            (format::KEY_SCENARIO, run.scenario.clone()),
            (format::KEY_SEED, run.seed.to_string()),
            (format::KEY_TEAM, team),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
        mcap.write_metadata(&Metadata {
            name: format::METADATA_NAME.to_string(),
            metadata,
        })?;
        Ok(Recorder {
            mcap,
            channels: HashMap::new(),
            schemas: HashMap::new(),
            copied_schemas: HashMap::new(),
        })
    }

    /// The channel of `topic`, added (with its schema) on first use; returns its id and the
    /// message's sequence number.
    fn channel(
        &mut self,
        topic: &str,
        schema: (&'static str, &'static str, &'static str),
        message_encoding: &str,
    ) -> Result<(u16, u32), RecordError> {
        if let Some((id, seq)) = self.channels.get_mut(topic) {
            let out = (*id, *seq);
            *seq = seq.wrapping_add(1);
            return Ok(out);
        }
        let (name, encoding, data) = schema;
        let schema_id = match self.schemas.get(name) {
            Some(&id) => id,
            None => {
                let id = self.mcap.add_schema(name, encoding, data.as_bytes())?;
                self.schemas.insert(name, id);
                id
            }
        };
        let id = self
            .mcap
            .add_channel(schema_id, topic, message_encoding, &BTreeMap::new())?;
        self.channels.insert(topic.to_string(), (id, 1));
        Ok((id, 0))
    }

    fn write(&mut self, id: u16, sequence: u32, t_ns: u64, data: &[u8]) -> Result<(), RecordError> {
        self.mcap.write_to_known_channel(
            &MessageHeader {
                channel_id: id,
                sequence,
                log_time: t_ns,
                publish_time: t_ns,
            },
            data,
        )?;
        Ok(())
    }

    fn write_json(
        &mut self,
        topic: &str,
        schema: (&'static str, &'static str, &'static str),
        t_ns: u64,
        value: &impl Serialize,
    ) -> Result<(), RecordError> {
        let json = serde_json::to_value(value).map_err(|source| RecordError::Json {
            topic: topic.to_string(),
            source,
        })?;
        let found = match &json {
            serde_json::Value::Object(_) => None,
            serde_json::Value::Null => Some("null"),
            serde_json::Value::Bool(_) => Some("a boolean"),
            serde_json::Value::Number(_) => Some("a number"),
            serde_json::Value::String(_) => Some("a string"),
            serde_json::Value::Array(_) => Some("an array"),
        };
        if let Some(found) = found {
            return Err(RecordError::NotAnObject {
                topic: topic.to_string(),
                found,
            });
        }
        // Serialising a Value to a Vec cannot fail: its keys are strings.
        let bytes = serde_json::to_vec(&json).map_err(|source| RecordError::Json {
            topic: topic.to_string(),
            source,
        })?;
        let (id, seq) = self.channel(topic, schema, "json")?;
        self.write(id, seq, t_ns, &bytes)
    }

    /// Records a datagram daemon `daemon` received (`Rx`) or sent (`Tx`) at reference time
    /// `t_ns`, on `/daemon/<daemon>/rx` or `/tx`.
    pub fn record_datagram(
        &mut self,
        daemon: &str,
        direction: Direction,
        t_ns: u64,
        datagram: &Datagram<'_>,
    ) -> Result<(), RecordError> {
        let topic = format::channel_datagrams(daemon, direction);
        if datagram.bytes.len() > palanquin_proto::MAX_DATAGRAM {
            return Err(RecordError::TooLong {
                topic,
                len: datagram.bytes.len(),
                max: palanquin_proto::MAX_DATAGRAM,
            });
        }
        let data = format::encode_datagram(
            datagram.clock_ns,
            datagram.peer,
            datagram.link,
            datagram.bytes,
        );
        let schema = (
            format::SCHEMA_DATAGRAM,
            "text",
            format::SCHEMA_DATAGRAM_TEXT,
        );
        let (id, seq) = self.channel(&topic, schema, format::DATAGRAM_ENCODING)?;
        self.write(id, seq, t_ns, &data)
    }

    /// Records one core tick of daemon `daemon` at reference time `t_ns` on
    /// `/daemon/<daemon>/tick`: `tick` (its inputs and outputs, the caller's type) must
    /// serialise to a JSON object.
    pub fn record_tick(
        &mut self,
        daemon: &str,
        t_ns: u64,
        tick: &impl Serialize,
    ) -> Result<(), RecordError> {
        let schema = (format::SCHEMA_TICK, "jsonschema", format::SCHEMA_TICK_JSON);
        self.write_json(&format::channel_tick(daemon), schema, t_ns, tick)
    }

    /// Records the ground truth at reference time `t_ns` on `/truth`.
    pub fn record_truth(&mut self, t_ns: u64, truth: &format::Truth) -> Result<(), RecordError> {
        let schema = (
            format::SCHEMA_TRUTH,
            "jsonschema",
            format::SCHEMA_TRUTH_JSON,
        );
        self.write_json(format::TOPIC_TRUTH, schema, t_ns, truth)
    }

    /// Records an event on `/events`, at its own timestamp.
    pub fn record_event(&mut self, event: &Log) -> Result<(), RecordError> {
        let schema = (format::SCHEMA_LOG, "jsonschema", format::SCHEMA_LOG_JSON);
        let t = event.timestamp;
        let t_ns = t
            .sec
            .saturating_mul(1_000_000_000)
            .saturating_add(t.nsec.into());
        self.write_json(format::TOPIC_EVENTS, schema, t_ns, event)
    }

    /// Records a scene update at reference time `t_ns` on `/scene`.
    pub fn record_scene(&mut self, t_ns: u64, scene: &SceneUpdate) -> Result<(), RecordError> {
        let schema = (
            format::SCHEMA_SCENE,
            "jsonschema",
            format::SCHEMA_SCENE_JSON,
        );
        self.write_json(format::TOPIC_SCENE, schema, t_ns, scene)
    }

    /// Records frame transforms at reference time `t_ns` on `/tf`.
    pub fn record_tf(&mut self, t_ns: u64, tf: &FrameTransforms) -> Result<(), RecordError> {
        let schema = (format::SCHEMA_TF, "jsonschema", format::SCHEMA_TF_JSON);
        self.write_json(format::TOPIC_TF, schema, t_ns, tf)
    }

    /// Writes a metadata record `name` (e.g. a daemon's configuration, for its replay).
    pub fn record_metadata(
        &mut self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), RecordError> {
        self.mcap.write_metadata(&Metadata {
            name: name.to_string(),
            metadata: entries,
        })?;
        Ok(())
    }

    /// Copies a message of another recording (its channel, schema, sequence number and time
    /// unchanged): merging the parts of one run into one file.
    pub fn copy(&mut self, m: &crate::MessageRef<'_>) -> Result<(), RecordError> {
        let c = m.channel;
        let id = match self.channels.get(&c.topic) {
            Some(&(id, _)) => id,
            None => {
                let schema_id = match self.copied_schemas.get(&c.schema_name) {
                    Some(&id) => id,
                    None => {
                        let id =
                            self.mcap
                                .add_schema(&c.schema_name, &c.schema_encoding, &c.schema)?;
                        self.copied_schemas.insert(c.schema_name.clone(), id);
                        id
                    }
                };
                let id = self.mcap.add_channel(
                    schema_id,
                    &c.topic,
                    &c.message_encoding,
                    &BTreeMap::new(),
                )?;
                self.channels.insert(c.topic.clone(), (id, 0));
                id
            }
        };
        self.write(id, m.sequence, m.t_ns, m.data)
    }

    /// Writes the last chunk, the summary and the end magic, and returns the output.
    pub fn finish(mut self) -> Result<W, RecordError> {
        self.mcap.finish()?;
        let mut out = self.mcap.into_inner();
        out.flush().map_err(mcap::McapError::Io)?;
        Ok(out)
    }
}
