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
    /// A topic written with another schema than its first message's (or a caller's JSON
    /// channel using the name of one of this crate's schemas).
    #[error("{topic}: schema {now}, but the channel's schema is {first}")]
    SchemaMismatch {
        /// The channel.
        topic: String,
        /// The schema it has.
        first: String,
        /// The schema asked for now.
        now: String,
    },
    /// A caller's JSON schema that is not a JSON object.
    #[error("the JSON schema {name} is not a JSON object: {why}")]
    BadSchema {
        /// The schema's name.
        name: String,
        /// Why.
        why: String,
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
    /// Schema name per topic (a topic keeps the schema of its first message).
    topic_schemas: HashMap<String, String>,
    /// Schema id per schema name.
    schemas: HashMap<String, u16>,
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
            topic_schemas: HashMap::new(),
            schemas: HashMap::new(),
        })
    }

    /// The channel of `topic`, added (with its schema) on first use; returns its id and the
    /// message's sequence number.
    fn channel(
        &mut self,
        topic: &str,
        schema: (&str, &str, &str),
        message_encoding: &str,
    ) -> Result<(u16, u32), RecordError> {
        if let Some(first) = self.topic_schemas.get(topic)
            && first != schema.0
        {
            return Err(RecordError::SchemaMismatch {
                topic: topic.to_string(),
                first: first.clone(),
                now: schema.0.to_string(),
            });
        }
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
                self.schemas.insert(name.to_string(), id);
                id
            }
        };
        let id = self
            .mcap
            .add_channel(schema_id, topic, message_encoding, &BTreeMap::new())?;
        self.channels.insert(topic.to_string(), (id, 1));
        self.topic_schemas
            .insert(topic.to_string(), name.to_string());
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
        schema: (&str, &str, &str),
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

    /// Records `value` at reference time `t_ns` on a JSON channel of the caller's: `topic`
    /// with the JSON schema `schema_json` named `schema_name` (e.g.
    /// [`crate::ROBOT_TELEMETRY_SCHEMA`] on `/robot/<name>/telemetry`). `value` must serialise
    /// to a JSON object that validates against the schema (the Python reader test checks
    /// it; this writer does not). A topic keeps the schema of its first message: another
    /// schema name on it later is [`RecordError::SchemaMismatch`], and so is a name this
    /// crate's own channels use; a schema text that is not a JSON object is
    /// [`RecordError::BadSchema`].
    pub fn record_json(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema_json: &str,
        t_ns: u64,
        value: &impl Serialize,
    ) -> Result<(), RecordError> {
        if format::OWN_SCHEMAS.contains(&schema_name) {
            return Err(RecordError::SchemaMismatch {
                topic: topic.to_string(),
                first: schema_name.to_string(),
                now: format!("a caller's {schema_name}"),
            });
        }
        if !self.schemas.contains_key(schema_name) {
            match serde_json::from_str::<serde_json::Value>(schema_json) {
                Ok(serde_json::Value::Object(_)) => {}
                Ok(_) => {
                    return Err(RecordError::BadSchema {
                        name: schema_name.to_string(),
                        why: "not a JSON object".to_string(),
                    });
                }
                Err(e) => {
                    return Err(RecordError::BadSchema {
                        name: schema_name.to_string(),
                        why: e.to_string(),
                    });
                }
            }
        }
        self.write_json(topic, (schema_name, "jsonschema", schema_json), t_ns, value)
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
                let schema_id = match self.schemas.get(&c.schema_name) {
                    Some(&id) => id,
                    None => {
                        let id =
                            self.mcap
                                .add_schema(&c.schema_name, &c.schema_encoding, &c.schema)?;
                        self.schemas.insert(c.schema_name.clone(), id);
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
                self.topic_schemas
                    .insert(c.topic.clone(), c.schema_name.clone());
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Member, ROBOT_TELEMETRY_SCHEMA, Recording};
    use std::io::Cursor;

    fn recorder() -> Recorder<Cursor<Vec<u8>>> {
        let run = RunInfo {
            scenario: "exp1".into(),
            seed: 1,
            team: vec![Member {
                name: "A".into(),
                id: 1,
            }],
        };
        Recorder::new(Cursor::new(Vec::new()), &run).unwrap()
    }

    const SCHEMA: &str = r#"{"title": "test.Thing", "type": "object"}"#;

    #[test]
    fn a_callers_json_channel_reads_back_with_its_schema() {
        let mut rec = recorder();
        for k in 0..3u64 {
            let v = serde_json::json!({"k": k, "name": "A"});
            rec.record_json("/thing/A", "test.Thing", SCHEMA, 10 + k, &v)
                .unwrap();
        }
        let s = ROBOT_TELEMETRY_SCHEMA;
        rec.record_json(
            "/robot/A/telemetry",
            s.name,
            s.data,
            11,
            &serde_json::json!({}),
        )
        .unwrap();
        let file = rec.finish().unwrap().into_inner();
        let read = Recording::from_bytes(&file).unwrap();
        let c = read
            .channels()
            .iter()
            .find(|c| c.topic == "/thing/A")
            .unwrap();
        assert_eq!(
            (
                c.schema_name.as_str(),
                c.schema_encoding.as_str(),
                c.message_encoding.as_str()
            ),
            ("test.Thing", "jsonschema", "json")
        );
        assert_eq!(c.schema, SCHEMA.as_bytes());
        let got: Vec<(u64, serde_json::Value)> = read.json("/thing/A").unwrap();
        assert_eq!(got.len(), 3);
        assert_eq!((got[2].0, &got[2].1["k"]), (12, &serde_json::json!(2)));
        let t = read
            .channels()
            .iter()
            .find(|c| c.topic == "/robot/A/telemetry")
            .unwrap();
        assert_eq!(t.schema_name, "palanquin.RobotTelemetry");
        let schema: serde_json::Value = serde_json::from_slice(&t.schema).unwrap();
        assert_eq!(schema["title"], "palanquin.RobotTelemetry");
    }

    #[test]
    fn another_schema_on_a_topic_or_one_of_ours_or_a_bad_one_is_refused() {
        let mut rec = recorder();
        let v = serde_json::json!({"k": 1});
        rec.record_json("/thing", "test.Thing", SCHEMA, 1, &v)
            .unwrap();
        let e = rec
            .record_json("/thing", "test.Other", SCHEMA, 2, &v)
            .unwrap_err();
        assert!(
            matches!(&e, RecordError::SchemaMismatch { topic, first, now }
                if topic == "/thing" && first == "test.Thing" && now == "test.Other"),
            "{e}"
        );
        // This crate's channels and schema names are not the caller's to reuse.
        let truth = crate::Truth {
            robots: Vec::new(),
            object: None,
        };
        rec.record_truth(3, &truth).unwrap();
        assert!(matches!(
            rec.record_json("/truth", "test.Thing", SCHEMA, 4, &v),
            Err(RecordError::SchemaMismatch { .. })
        ));
        assert!(matches!(
            rec.record_json("/mine", "palanquin.Truth", SCHEMA, 4, &v),
            Err(RecordError::SchemaMismatch { .. })
        ));
        assert!(matches!(
            rec.record_tick("x", 4, &v).and_then(|()| rec.record_json(
                "/daemon/x/tick",
                "test.Thing",
                SCHEMA,
                5,
                &v
            )),
            Err(RecordError::SchemaMismatch { .. })
        ));
        for bad in ["", "[1]", "{"] {
            let e = rec.record_json("/bad", "test.Bad", bad, 6, &v).unwrap_err();
            assert!(
                matches!(&e, RecordError::BadSchema { name, .. } if name == "test.Bad"),
                "{bad:?}: {e}"
            );
        }
        assert!(matches!(
            rec.record_json("/thing", "test.Thing", SCHEMA, 7, &[1, 2]),
            Err(RecordError::NotAnObject { .. })
        ));
        // The recording still finishes and reads.
        let file = rec.finish().unwrap().into_inner();
        assert_eq!(
            Recording::from_bytes(&file)
                .unwrap()
                .json::<serde_json::Value>("/thing")
                .unwrap()
                .len(),
            1
        );
    }
}
