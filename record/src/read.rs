//! The reader: a whole recording in memory, checked before anything of it is returned.
//!
//! [`Recording::from_bytes`] walks the file's records itself, so every error can say at which
//! byte it is, and hands each record's body to the `mcap` crate to parse. In order: the magic
//! at both ends (else not an MCAP file, or truncated); pass 1, each top-level record's framing,
//! the data section's CRC at its Data End record and the footer that ends the file, and the
//! identity metadata (a foreign file, another format version); pass 2, the data section's
//! records in file order, each chunk decompressed here (zstd, its stated size bounded by 64
//! MiB) and its CRC checked before its records are parsed. Never a panic, for any input: the
//! mcap crate's own chunk reader is not used because it sizes buffers from a damaged chunk's
//! record lengths before its CRC is checked.

use crate::format::{self, Direction, Link, RunInfo};
use mcap::records::{Record, op};
use serde::de::DeserializeOwned;
use std::collections::HashMap;
use std::path::Path;

/// Why a file is not a recording this build can read.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum ReadError {
    /// Reading the file failed.
    #[error("cannot read {path}: {why}")]
    Io {
        /// The file.
        path: String,
        /// Why.
        why: String,
    },
    /// It does not start with the MCAP magic.
    #[error("not an MCAP file: it does not start with the MCAP magic bytes")]
    NotMcap,
    /// It ends before its end magic: cut off (a run that did not finish its recording), or its
    /// last bytes damaged.
    #[error("truncated at byte {len}: the file does not end with the MCAP footer and magic")]
    Truncated {
        /// The file's length, bytes.
        len: u64,
    },
    /// A record that cannot be read.
    #[error("corrupt record (opcode {opcode:#04x}) at byte {at}: {why}")]
    Corrupt {
        /// Offset of the record, bytes from the file's start.
        at: u64,
        /// Its opcode.
        opcode: u8,
        /// What is wrong.
        why: String,
    },
    /// A chunk whose CRC does not match its contents, or that does not decompress.
    #[error("corrupt chunk at byte {at}: {why}")]
    CorruptChunk {
        /// Offset of the chunk record, bytes from the file's start.
        at: u64,
        /// What is wrong.
        why: String,
    },
    /// The data section's CRC does not match: some byte before the Data End record changed.
    #[error(
        "corrupt data section: its CRC (Data End record at byte {at}) is {saved:08x}, its bytes give {calculated:08x}"
    )]
    CorruptData {
        /// Offset of the Data End record.
        at: u64,
        /// The CRC written.
        saved: u32,
        /// The CRC of the bytes.
        calculated: u32,
    },
    /// An MCAP file, but not a palanquin recording.
    #[error(
        "not a palanquin recording: an MCAP file without the `{}` metadata (profile {profile:?})",
        format::METADATA_NAME
    )]
    Foreign {
        /// The file's MCAP profile.
        profile: String,
    },
    /// A palanquin recording of another format version.
    #[error(
        "recording format version {found} (written by palanquin {written_by}); this build reads version {expected}"
    )]
    Version {
        /// What the file says.
        found: String,
        /// [`format::FORMAT_VERSION`].
        expected: u32,
        /// The palanquin version that wrote it.
        written_by: String,
    },
    /// The identity metadata lacks a key or has a bad value.
    #[error("bad palanquin metadata: {0}")]
    Metadata(String),
    /// No channel of that topic in the recording.
    #[error("no channel {0} in the recording")]
    ChannelMissing(String),
    /// A message that does not have its channel's form.
    #[error("bad message {sequence} on {topic}: {why}")]
    BadMessage {
        /// The channel.
        topic: String,
        /// The message's sequence number on it.
        sequence: u32,
        /// What is wrong.
        why: String,
    },
}

/// A channel of the recording.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ChannelInfo {
    /// Its topic.
    pub topic: String,
    /// Its schema's name.
    pub schema_name: String,
    /// Its schema's encoding (`jsonschema`, `text`).
    pub schema_encoding: String,
    /// Its schema's data.
    pub schema: Vec<u8>,
    /// Its messages' encoding (`json`, [`format::DATAGRAM_ENCODING`]).
    pub message_encoding: String,
}

/// One message of the recording.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MessageRef<'a> {
    /// Its channel.
    pub channel: &'a ChannelInfo,
    /// Its sequence number on the channel (0, 1, ... in the order written).
    pub sequence: u32,
    /// Reference time, ns.
    pub t_ns: u64,
    /// Its data.
    pub data: &'a [u8],
}

impl MessageRef<'_> {
    /// The message's JSON as `T`.
    pub fn json<T: DeserializeOwned>(&self) -> Result<T, ReadError> {
        serde_json::from_slice(self.data).map_err(|e| self.bad(e.to_string()))
    }

    fn bad(&self, why: String) -> ReadError {
        ReadError::BadMessage {
            topic: self.channel.topic.clone(),
            sequence: self.sequence,
            why,
        }
    }
}

/// A recorded datagram.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DatagramRecord<'a> {
    /// The daemon that received or sent it.
    pub daemon: &'a str,
    /// Received or sent.
    pub direction: Direction,
    /// Its sequence number on its channel: the order the daemon recorded it in (a link's
    /// datagrams in the order they arrived or were sent).
    pub sequence: u32,
    /// Reference time, ns.
    pub t_ns: u64,
    /// Time on the daemon's clock, ns.
    pub clock_ns: u64,
    /// The link.
    pub link: Link,
    /// The sender's (rx) or destination's (tx) id.
    pub peer: u16,
    /// The sealed datagram.
    pub bytes: &'a [u8],
}

/// The largest chunk this reader decompresses, bytes (the writer's chunks are well under 1 MiB).
const MAX_CHUNK: u64 = 64 << 20;

struct Stored {
    channel: usize,
    sequence: u32,
    t_ns: u64,
    data: Vec<u8>,
}

/// A palanquin recording, read and checked.
pub struct Recording {
    run: RunInfo,
    palanquin_version: String,
    protocol_version: String,
    channels: Vec<ChannelInfo>,
    /// In log-time order; equal times in file order.
    messages: Vec<Stored>,
    /// The metadata records but the identity, in file order.
    metadata: Vec<(String, std::collections::BTreeMap<String, String>)>,
}

fn corrupt(at: usize, opcode: u8, why: impl ToString) -> ReadError {
    ReadError::Corrupt {
        at: at as u64,
        opcode,
        why: why.to_string(),
    }
}

/// What the walk collects: schemas and channels by id, messages, and the first metadata
/// record of palanquin's name.
#[derive(Default)]
struct Walk {
    profile: String,
    schemas: HashMap<u16, (String, String, Vec<u8>)>,
    channels: HashMap<u16, (String, u16, String)>,
    messages: Vec<(u16, u32, u64, Vec<u8>)>,
    metadata: Option<std::collections::BTreeMap<String, String>>,
    /// Every other metadata record, in file order.
    others: Vec<(String, std::collections::BTreeMap<String, String>)>,
}

impl Walk {
    /// Takes one record (top-level, or from inside the chunk at `at`).
    fn take(&mut self, record: Record<'_>, at: usize, opcode: u8) -> Result<(), ReadError> {
        match record {
            Record::Header(h) => self.profile = h.profile,
            Record::Schema { header, data } => {
                if header.id == 0 {
                    return Err(corrupt(at, opcode, "schema id 0"));
                }
                self.schemas
                    .insert(header.id, (header.name, header.encoding, data.into_owned()));
            }
            Record::Channel(c) => {
                self.channels
                    .insert(c.id, (c.topic, c.schema_id, c.message_encoding));
            }
            Record::Message { header, data } => self.messages.push((
                header.channel_id,
                header.sequence,
                header.log_time,
                data.into_owned(),
            )),
            Record::Metadata(m) if m.name == format::METADATA_NAME && self.metadata.is_none() => {
                self.metadata = Some(m.metadata);
            }
            Record::Metadata(m) if m.name != format::METADATA_NAME => {
                self.others.push((m.name, m.metadata));
            }
            _ => {}
        }
        Ok(())
    }
}

/// A record's opcode and body at `pos`, and where the next one starts.
fn frame(buf: &[u8], pos: usize, end: usize) -> Result<(u8, &[u8], usize), ReadError> {
    let opcode = buf.get(pos).copied().unwrap_or(0);
    let len_bytes = buf
        .get(pos + 1..pos + 9)
        .filter(|_| pos + 9 <= end)
        .ok_or_else(|| corrupt(pos, opcode, "record header runs past the data"))?;
    let mut len = [0u8; 8];
    len.copy_from_slice(len_bytes);
    let len = u64::from_le_bytes(len);
    let next = u64::try_from(pos + 9)
        .ok()
        .and_then(|start| start.checked_add(len))
        .filter(|&n| n <= end as u64)
        .ok_or_else(|| {
            corrupt(
                pos,
                opcode,
                format!("record length {len} runs past the end"),
            )
        })? as usize;
    Ok((opcode, &buf[pos + 9..next], next))
}

/// What the identity metadata says, checked.
struct Identity {
    run: RunInfo,
    palanquin_version: String,
    protocol_version: String,
}

impl Identity {
    /// The identity of a palanquin recording of this format version, or why the file is not
    /// one.
    fn of(walk: &Walk) -> Result<Identity, ReadError> {
        let Some(meta) = &walk.metadata else {
            return Err(ReadError::Foreign {
                profile: walk.profile.clone(),
            });
        };
        let get = |key: &str| {
            meta.get(key)
                .cloned()
                .ok_or_else(|| ReadError::Metadata(format!("no `{key}`")))
        };
        let palanquin_version = get(format::KEY_VERSION).unwrap_or_else(|_| "unknown".into());
        let found = get(format::KEY_FORMAT)?;
        if found != format::FORMAT_VERSION.to_string() {
            return Err(ReadError::Version {
                found,
                expected: format::FORMAT_VERSION,
                written_by: palanquin_version,
            });
        }
        let seed = get(format::KEY_SEED)?;
        let run = RunInfo {
            scenario: get(format::KEY_SCENARIO)?,
            seed: seed
                .parse()
                .map_err(|_| ReadError::Metadata(format!("seed {seed:?} is not a u64")))?,
            team: serde_json::from_str(&get(format::KEY_TEAM)?)
                .map_err(|e| ReadError::Metadata(format!("team: {e}")))?,
        };
        Ok(Identity {
            run,
            palanquin_version,
            protocol_version: get(format::KEY_PROTOCOL)?,
        })
    }
}

/// A chunk's records, decompressed (zstd or none), of the size its header says and with the
/// CRC it says (when one was written).
fn decompress(header: &mcap::records::ChunkHeader, data: &[u8]) -> Result<Vec<u8>, String> {
    if header.uncompressed_size > MAX_CHUNK {
        return Err(format!(
            "{} bytes uncompressed, more than this reader's {MAX_CHUNK}",
            header.uncompressed_size
        ));
    }
    let size = header.uncompressed_size as usize;
    let out = match header.compression.as_str() {
        "" => data.to_vec(),
        "zstd" => zstd::bulk::decompress(data, size).map_err(|e| format!("zstd: {e}"))?,
        other => {
            return Err(format!(
                "compression {other:?}, this reader knows zstd only"
            ));
        }
    };
    if out.len() != size {
        return Err(format!(
            "{} bytes uncompressed, its header says {size}",
            out.len()
        ));
    }
    let crc = crc32fast::hash(&out);
    if header.uncompressed_crc != 0 && header.uncompressed_crc != crc {
        return Err(format!(
            "CRC {crc:08x} of its contents, its header says {:08x}",
            header.uncompressed_crc
        ));
    }
    Ok(out)
}

impl Recording {
    /// Reads and checks the recording at `path`.
    pub fn open(path: &Path) -> Result<Recording, ReadError> {
        let bytes = std::fs::read(path).map_err(|e| ReadError::Io {
            path: path.display().to_string(),
            why: e.to_string(),
        })?;
        Recording::from_bytes(&bytes)
    }

    /// Reads and checks a recording held in memory (see the module docs for the order of
    /// the checks).
    pub fn from_bytes(buf: &[u8]) -> Result<Recording, ReadError> {
        let magic = mcap::MAGIC;
        if !buf.starts_with(magic) {
            return Err(ReadError::NotMcap);
        }
        if buf.len() < 2 * magic.len() || !buf.ends_with(magic) {
            return Err(ReadError::Truncated {
                len: buf.len() as u64,
            });
        }
        let end = buf.len() - magic.len();
        // Pass 1, framing only: every record within the file, a footer that ends it, the data
        // section's CRC, and the file's identity (header and metadata are top-level records),
        // before any chunk is decompressed.
        let mut walk = Walk::default();
        let mut pos = magic.len();
        let mut data_end = None;
        loop {
            if pos >= end {
                return Err(ReadError::Truncated {
                    len: buf.len() as u64,
                });
            }
            let (opcode, body, next) = frame(buf, pos, end)?;
            if opcode == op::FOOTER {
                if next != end {
                    return Err(corrupt(pos, opcode, "footer before the end of the file"));
                }
                break;
            }
            if opcode == op::DATA_END && data_end.is_none() {
                let Ok(Record::DataEnd(d)) = mcap::read::parse_record(opcode, body) else {
                    return Err(corrupt(pos, opcode, "unreadable Data End record"));
                };
                let calculated = crc32fast::hash(&buf[..pos]);
                if d.data_section_crc != 0 && d.data_section_crc != calculated {
                    return Err(ReadError::CorruptData {
                        at: pos as u64,
                        saved: d.data_section_crc,
                        calculated,
                    });
                }
                data_end = Some(pos);
            }
            if data_end.is_none() && (opcode == op::HEADER || opcode == op::METADATA) {
                let record = mcap::read::parse_record(opcode, body)
                    .map_err(|e| corrupt(pos, opcode, error_text(&e)))?;
                walk.take(record, pos, opcode)?;
            }
            pos = next;
        }
        let Some(data_end) = data_end else {
            return Err(corrupt(
                pos,
                op::FOOTER,
                "no Data End record before the footer",
            ));
        };
        let identity = Identity::of(&walk)?;
        // Pass 2: the data section's records in file order, chunks decompressed here with
        // bounded sizes and their CRCs checked before their records are read.
        let mut pos = magic.len();
        while pos < data_end {
            let (opcode, body, next) = frame(buf, pos, data_end)?;
            if opcode != op::HEADER && opcode != op::METADATA {
                let record = mcap::read::parse_record(opcode, body)
                    .map_err(|e| corrupt(pos, opcode, error_text(&e)))?;
                if let Record::Chunk { header, data } = record {
                    let chunk =
                        decompress(&header, &data).map_err(|why| ReadError::CorruptChunk {
                            at: pos as u64,
                            why,
                        })?;
                    let mut inner = 0;
                    while inner < chunk.len() {
                        let (op_in, body_in, next_in) =
                            frame(&chunk, inner, chunk.len()).map_err(|e| {
                                ReadError::CorruptChunk {
                                    at: pos as u64,
                                    why: format!("at byte {inner} of its contents: {e}"),
                                }
                            })?;
                        let record = mcap::read::parse_record(op_in, body_in).map_err(|e| {
                            ReadError::CorruptChunk {
                                at: pos as u64,
                                why: format!(
                                    "record at byte {inner} of its contents: {}",
                                    error_text(&e)
                                ),
                            }
                        })?;
                        walk.take(record, pos, op_in)?;
                        inner = next_in;
                    }
                } else {
                    walk.take(record, pos, opcode)?;
                }
            }
            pos = next;
        }
        Recording::assemble(walk, identity)
    }

    fn assemble(walk: Walk, identity: Identity) -> Result<Recording, ReadError> {
        let Identity {
            run,
            palanquin_version,
            protocol_version,
        } = identity;
        let mut ids: Vec<_> = walk.channels.keys().copied().collect();
        ids.sort_unstable();
        let mut index = HashMap::new();
        let mut channels = Vec::new();
        for id in ids {
            let (topic, schema_id, message_encoding) = &walk.channels[&id];
            let (schema_name, schema_encoding, schema) =
                walk.schemas.get(schema_id).cloned().ok_or_else(|| {
                    ReadError::Metadata(format!("channel {topic} has no schema ({schema_id})"))
                })?;
            index.insert(id, channels.len());
            channels.push(ChannelInfo {
                topic: topic.clone(),
                schema_name,
                schema_encoding,
                schema,
                message_encoding: message_encoding.clone(),
            });
        }
        let mut messages = Vec::with_capacity(walk.messages.len());
        for (channel_id, sequence, t_ns, data) in walk.messages {
            let channel = *index.get(&channel_id).ok_or_else(|| {
                ReadError::Metadata(format!("a message on unknown channel {channel_id}"))
            })?;
            messages.push(Stored {
                channel,
                sequence,
                t_ns,
                data,
            });
        }
        // Stable: equal times keep the file's order, which is the order they were written.
        messages.sort_by_key(|m| m.t_ns);
        Ok(Recording {
            run,
            palanquin_version,
            protocol_version,
            channels,
            messages,
            metadata: walk.others,
        })
    }

    /// What the run was.
    pub fn run(&self) -> &RunInfo {
        &self.run
    }

    /// The palanquin version that wrote it.
    pub fn palanquin_version(&self) -> &str {
        &self.palanquin_version
    }

    /// The wire protocol's version of the recorded datagrams.
    pub fn protocol_version(&self) -> &str {
        &self.protocol_version
    }

    /// The metadata record `name` (the first of that name), if the file has one.
    pub fn metadata(&self, name: &str) -> Option<&std::collections::BTreeMap<String, String>> {
        self.metadata
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, m)| m)
    }

    /// Every metadata record but the identity, in file order.
    pub fn metadata_records(
        &self,
    ) -> impl Iterator<Item = (&str, &std::collections::BTreeMap<String, String>)> {
        self.metadata.iter().map(|(n, m)| (n.as_str(), m))
    }

    /// Every channel, in the order they were added.
    pub fn channels(&self) -> &[ChannelInfo] {
        &self.channels
    }

    /// The names of the daemons with a channel in the recording, sorted.
    pub fn daemons(&self) -> Vec<&str> {
        let mut names: Vec<&str> = self
            .channels
            .iter()
            .filter_map(|c| c.topic.strip_prefix("/daemon/")?.rsplit_once('/'))
            .map(|(name, _)| name)
            .collect();
        names.sort_unstable();
        names.dedup();
        names
    }

    /// Every message, in log-time order (equal times in the order written).
    pub fn messages(&self) -> impl Iterator<Item = MessageRef<'_>> {
        self.messages.iter().map(|m| MessageRef {
            channel: &self.channels[m.channel],
            sequence: m.sequence,
            t_ns: m.t_ns,
            data: &m.data,
        })
    }

    /// The messages of `topic`, in log-time order.
    pub fn channel(&self, topic: &str) -> Result<impl Iterator<Item = MessageRef<'_>>, ReadError> {
        let i = self
            .channels
            .iter()
            .position(|c| c.topic == topic)
            .ok_or_else(|| ReadError::ChannelMissing(topic.to_string()))?;
        Ok(self
            .messages()
            .filter(move |m| std::ptr::eq(m.channel, &self.channels[i])))
    }

    /// Every datagram daemon `daemon` received or sent, in the order it recorded them (its
    /// channel's sequence numbers; a merged file keeps every part's).
    pub fn datagrams<'a>(
        &'a self,
        daemon: &'a str,
        direction: Direction,
    ) -> Result<Vec<DatagramRecord<'a>>, ReadError> {
        self.channel(&format::channel_datagrams(daemon, direction))?
            .map(|m| {
                let (clock_ns, peer, link, bytes) =
                    format::decode_datagram(m.data).map_err(|why| m.bad(why))?;
                Ok(DatagramRecord {
                    daemon,
                    direction,
                    sequence: m.sequence,
                    t_ns: m.t_ns,
                    clock_ns,
                    link,
                    peer,
                    bytes,
                })
            })
            .collect::<Result<Vec<_>, ReadError>>()
            .map(|mut v| {
                v.sort_by_key(|d| d.sequence);
                v
            })
    }

    /// Every message of a JSON channel as `T`, with its reference time, in log-time order.
    pub fn json<T: DeserializeOwned>(&self, topic: &str) -> Result<Vec<(u64, T)>, ReadError> {
        self.channel(topic)?
            .map(|m| Ok((m.t_ns, m.json()?)))
            .collect()
    }

    /// Daemon `daemon`'s ticks as `T`.
    pub fn ticks<T: DeserializeOwned>(&self, daemon: &str) -> Result<Vec<(u64, T)>, ReadError> {
        self.json(&format::channel_tick(daemon))
    }
}

/// The mcap error's text, with its source (binrw's says which field).
fn error_text(e: &mcap::McapError) -> String {
    match std::error::Error::source(e) {
        Some(s) => format!("{e}: {s}"),
        None => e.to_string(),
    }
}
