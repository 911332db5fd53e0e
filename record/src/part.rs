//! One daemon's part of a run's recording, written by a thread of its own: the daemon's
//! threads hand items to a bounded queue ([`Tape`]) and never write, lock or wait; `palanquin
//! run` merges the parts ([`crate::merge`]).
//!
//! Should the queue be full (the disk stalled for seconds), an item is dropped and counted
//! ([`Tape::dropped`]): the daemon's summary says so, and a replay of that part reports the gap
//! as a divergence rather than a silent difference. Every time is passed in by the caller.

use crate::format::{Direction, Link, Member, RunInfo};
use crate::foxglove::Log;
use crate::write::{Datagram, RecordError, Recorder};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

/// Items queued between the daemon's threads and the writer, at most (about ten seconds of a
/// robot's traffic and ticks).
const QUEUE: usize = 1 << 14;

/// Where and as whom a daemon records.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RecordTo {
    /// The part's file.
    pub path: PathBuf,
    /// The daemon's name in the recording's topics (`/daemon/<name>/...`).
    pub name: String,
    /// Its configuration file's text, kept for the replay.
    pub config_text: String,
}

enum Item<T> {
    Datagram {
        direction: Direction,
        link: Link,
        clock_ns: u64,
        t_ns: u64,
        peer: u16,
        bytes: Vec<u8>,
    },
    Tick {
        t_ns: u64,
        record: Box<T>,
    },
    Event(Log),
    End,
}

/// The daemon's side of its part: cheap to clone, never blocks.
pub struct Tape<T> {
    queue: SyncSender<Item<T>>,
    dropped: Arc<AtomicU64>,
}

impl<T> Clone for Tape<T> {
    fn clone(&self) -> Self {
        Tape {
            queue: self.queue.clone(),
            dropped: self.dropped.clone(),
        }
    }
}

impl<T> Tape<T> {
    fn put(&self, item: Item<T>) {
        if self.queue.try_send(item).is_err() {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// A datagram received on `link` at `clock_ns` (the daemon's clock; reference time `t_ns`),
    /// before it is verified.
    pub fn received(&self, link: Link, clock_ns: u64, t_ns: u64, bytes: &[u8]) {
        let peer = palanquin_proto::header::Header::parse(bytes).map_or(0, |h| h.envelope.sender);
        self.put(Item::Datagram {
            direction: Direction::Rx,
            link,
            clock_ns,
            t_ns,
            peer,
            bytes: bytes.to_vec(),
        });
    }

    /// A datagram sealed at `clock_ns` and sent on `link` to `peer`.
    pub fn sent(&self, link: Link, clock_ns: u64, t_ns: u64, peer: u16, bytes: &[u8]) {
        self.put(Item::Datagram {
            direction: Direction::Tx,
            link,
            clock_ns,
            t_ns,
            peer,
            bytes: bytes.to_vec(),
        });
    }

    /// A tick's record.
    pub fn tick(&self, t_ns: u64, record: T) {
        self.put(Item::Tick {
            t_ns,
            record: Box::new(record),
        });
    }

    /// An event of the run (`/events`).
    pub fn event(&self, log: Log) {
        self.put(Item::Event(log));
    }

    /// Items dropped so far (queue full).
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

/// A part being written.
pub struct Part<T> {
    tape: Tape<T>,
    thread: JoinHandle<Result<u64, String>>,
}

impl<T: Serialize + Send + 'static> Part<T> {
    /// Creates the part of daemon `to.name` (member id `id`) with its metadata record
    /// `daemon/<name>` = `meta`, and starts its writer thread (named `thread`).
    pub fn start(
        to: &RecordTo,
        id: u16,
        meta: BTreeMap<String, String>,
        thread: &str,
    ) -> Result<Part<T>, RecordError> {
        let run = RunInfo {
            scenario: String::new(),
            seed: 0,
            team: vec![Member {
                name: to.name.clone(),
                id,
            }],
        };
        let mut rec = Recorder::create(&to.path, &run)?;
        rec.record_metadata(&format!("daemon/{}", to.name), meta)?;
        let (queue, items) = sync_channel(QUEUE);
        let name = to.name.clone();
        let thread = std::thread::Builder::new()
            .name(thread.into())
            .spawn(move || write_all(rec, &name, items))
            .map_err(|source| RecordError::Create {
                path: to.path.display().to_string(),
                source,
            })?;
        Ok(Part {
            tape: Tape {
                queue,
                dropped: Arc::default(),
            },
            thread,
        })
    }

    /// The daemon's side.
    pub fn tape(&self) -> Tape<T> {
        self.tape.clone()
    }

    /// Writes what is queued and closes the file; returns the items written and dropped.
    pub fn finish(self) -> Result<(u64, u64), String> {
        // Blocking: the daemon's loop has ended; the queue drains first.
        let _ = self.tape.queue.send(Item::End);
        let written = self
            .thread
            .join()
            .map_err(|_| "the recording thread panicked".to_string())??;
        Ok((written, self.tape.dropped()))
    }
}

fn write_all<T: Serialize>(
    mut rec: Recorder<std::io::BufWriter<std::fs::File>>,
    name: &str,
    items: Receiver<Item<T>>,
) -> Result<u64, String> {
    let mut n = 0u64;
    let mut error = None;
    while let Ok(item) = items.recv() {
        let r = match item {
            Item::End => break,
            Item::Datagram {
                direction,
                link,
                clock_ns,
                t_ns,
                peer,
                bytes,
            } => rec.record_datagram(
                name,
                direction,
                t_ns,
                &Datagram {
                    clock_ns,
                    link,
                    peer,
                    bytes: &bytes,
                },
            ),
            Item::Tick { t_ns, record } => rec.record_tick(name, t_ns, &*record),
            Item::Event(log) => rec.record_event(&log),
        };
        match r {
            Ok(()) => n += 1,
            // Keep draining (the daemon never waits on a full queue); report the first error.
            Err(e) => {
                error.get_or_insert(e.to_string());
            }
        }
    }
    let finished = rec.finish().map_err(|e| e.to_string());
    match (error, finished) {
        (Some(e), _) | (None, Err(e)) => Err(e),
        (None, Ok(_)) => Ok(n),
    }
}
