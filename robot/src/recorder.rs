//! robotd's recording (`robotd --record FILE`): what the daemon received and sent on every
//! link and each tick's [`TickRecord`], written by a thread of its own into one MCAP part
//! (`palanquin_record`), which `palanquin run` merges into the run's recording.
//!
//! The loop and the receivers only hand items to a bounded queue ([`Tape`]): never a write, a
//! lock or a wait on the loop's path. Should the queue be full (the disk stalled for seconds),
//! the item is dropped and counted ([`Tape::dropped`]); the summary says so, and a replay of
//! that part reports the gap as a divergence rather than a silent difference.
//!
//! Times: each item's reference time is the host's CLOCK_MONOTONIC when it was recorded
//! (`palanquin_rt::monotonic_now_ns`), the same base as every other daemon's on the machine;
//! a datagram also carries its time on this daemon's clock, which is what the runtime saw.

use crate::record::TickRecord;
use palanquin_proto::header::Header;
use palanquin_record::{Datagram, Direction, Link, Member, Recorder, RunInfo};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::thread::JoinHandle;

/// Items queued between the daemon's threads and the recording thread, at most (about ten
/// seconds of a robot's traffic and ticks).
const QUEUE: usize = 1 << 14;

/// Where and as whom robotd records.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RecordTo {
    /// The part's file.
    pub path: PathBuf,
    /// The daemon's name in the recording's topics (`/daemon/<name>/...`).
    pub name: String,
    /// Its configuration file's text, kept for the replay.
    pub config_text: String,
}

/// The metadata record of a robotd part (`daemon/<name>`): what the replay needs to build the
/// same runtime, verifiers and sealers.
pub const KIND_ROBOTD: &str = "robotd";

enum Item {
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
        record: Box<TickRecord>,
    },
    End,
}

/// The daemon's side of the recording: cheap to clone, never blocks.
#[derive(Clone)]
pub struct Tape {
    queue: SyncSender<Item>,
    dropped: Arc<AtomicU64>,
}

impl Tape {
    fn put(&self, item: Item) {
        if let Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) =
            self.queue.try_send(item)
        {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// A datagram received on `link` at `clock_ns` (this daemon's clock), before it is verified.
    pub fn received(&self, link: Link, clock_ns: u64, bytes: &[u8]) {
        let peer = Header::parse(bytes).map_or(0, |h| h.envelope.sender);
        self.put(Item::Datagram {
            direction: Direction::Rx,
            link,
            clock_ns,
            t_ns: palanquin_rt::monotonic_now_ns(),
            peer,
            bytes: bytes.to_vec(),
        });
    }

    /// A datagram sealed at `clock_ns` and sent on `link` to `peer`.
    pub fn sent(&self, link: Link, clock_ns: u64, peer: u16, bytes: &[u8]) {
        self.put(Item::Datagram {
            direction: Direction::Tx,
            link,
            clock_ns,
            t_ns: palanquin_rt::monotonic_now_ns(),
            peer,
            bytes: bytes.to_vec(),
        });
    }

    /// A tick's record.
    pub fn tick(&self, record: TickRecord) {
        self.put(Item::Tick {
            t_ns: palanquin_rt::monotonic_now_ns(),
            record: Box::new(record),
        });
    }

    /// Items dropped so far (queue full).
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

/// The recording thread.
pub struct Recording {
    tape: Tape,
    thread: JoinHandle<Result<u64, String>>,
}

impl Recording {
    /// Creates the part and starts its thread; `meta` is the daemon's metadata record.
    pub fn start(
        to: &RecordTo,
        id: u16,
        meta: BTreeMap<String, String>,
    ) -> anyhow::Result<Recording> {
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
        let (queue, items): (SyncSender<Item>, Receiver<Item>) = sync_channel(QUEUE);
        let name = to.name.clone();
        let thread = std::thread::Builder::new()
            .name("robotd-record".into())
            .spawn(move || write_all(rec, &name, items))?;
        Ok(Recording {
            tape: Tape {
                queue,
                dropped: Arc::default(),
            },
            thread,
        })
    }

    /// The daemon's side.
    pub fn tape(&self) -> Tape {
        self.tape.clone()
    }

    /// Writes what is queued and closes the file; returns the items written and dropped.
    pub fn finish(self) -> anyhow::Result<(u64, u64)> {
        // Blocking: the loop has ended; the queue drains first.
        let _ = self.tape.queue.send(Item::End);
        let written = self
            .thread
            .join()
            .map_err(|_| anyhow::anyhow!("the recording thread panicked"))?
            .map_err(anyhow::Error::msg)?;
        Ok((written, self.tape.dropped()))
    }
}

fn write_all(
    mut rec: Recorder<std::io::BufWriter<std::fs::File>>,
    name: &str,
    items: Receiver<Item>,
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
        };
        match r {
            Ok(()) => n += 1,
            // Keep draining (the daemon never waits on a full queue), report the first error.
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
