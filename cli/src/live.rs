//! `palanquin run --live`: the launcher's channels served live over the Foxglove WebSocket
//! protocol, so a user watches a run as it happens.
//!
//! The protocol is `foxglove.websocket.v1` under its current name: the Foxglove SDK (0.30)
//! negotiates the WebSocket subprotocol `foxglove.sdk.v1` (or `foxglove.sdk.v1.1`), the same
//! messages (serverInfo, advertise, subscribe, binary messageData) renamed. The Foxglove app
//! offers it; a client that offers only the old name (an old Foxglove Studio) gets HTTP 400.
//!
//! [`Live::start`] binds **127.0.0.1** only (never another address: the stream is not
//! authenticated), advertises every channel of the [`crate::watch`] with its JSON schema, and
//! serves it with the Foxglove SDK on a tokio runtime of its own (one worker thread) plus one
//! hand-off thread. [`Live::publish`] never blocks: it puts the message into a bounded queue
//! ([`QUEUE`]) and, when the queue is full, drops it and counts it ([`LiveCounts::dropped`]).
//! The hand-off thread serialises the message and gives it to the SDK, which keeps a bounded
//! backlog per client ([`CLIENT_BACKLOG`] messages) and drops a slow client's oldest messages
//! rather than wait for it (the SDK does not report how many; it logs that the client's
//! outbox is full). A message's timestamp (`messageData`'s and the log time) is its reference
//! time, ns of the launcher host's CLOCK_MONOTONIC, the same as in the recording.

use crate::watch::{Channel, Output};
use foxglove::{Context, PartialMetadata, RawChannel, Schema, WebSocketServer};
use std::collections::HashMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::thread::JoinHandle;
use std::time::Duration;

/// The port of `--live` without a value (Foxglove's default).
pub const DEFAULT_PORT: u16 = 8765;
/// Messages waiting for the hand-off thread before new ones are dropped (about 10 s of a
/// 3-robot team's channels).
pub const QUEUE: usize = 4096;
/// Messages the SDK buffers per client before it drops that client's oldest.
pub const CLIENT_BACKLOG: usize = 1024;
/// The server's name in its `serverInfo`.
pub const SERVER_NAME: &str = "palanquin";

/// Why the live server did not start.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// Its runtime or thread could not be made.
    #[error("live: cannot start its runtime: {0}")]
    Runtime(std::io::Error),
    /// The port could not be bound (in use, or privileged).
    #[error("live: cannot serve on 127.0.0.1:{port}: {source}")]
    Bind {
        /// The port asked for.
        port: u16,
        /// Why.
        source: foxglove::FoxgloveError,
    },
    /// A channel could not be made (e.g. the same topic twice).
    #[error("live: channel {topic}: {source}")]
    Channel {
        /// Its topic.
        topic: String,
        /// Why.
        source: foxglove::FoxgloveError,
    },
}

/// What the live server has done with the messages given to it.
#[derive(Debug, Default)]
pub struct LiveCounts {
    /// Given to the SDK (sent to every subscribed client, or dropped by it for a slow one).
    pub published: AtomicU64,
    /// Dropped because the hand-off queue was full.
    pub dropped: AtomicU64,
    /// Refused: a topic that was not advertised, or a message that did not serialise.
    pub refused: AtomicU64,
}

struct Frame {
    channel: usize,
    output: Output,
}

/// A running live server. Dropping it stops it (clients are disconnected).
pub struct Live {
    port: u16,
    topics: HashMap<String, usize>,
    tx: Option<SyncSender<Frame>>,
    thread: Option<JoinHandle<()>>,
    server: Option<foxglove::WebSocketServerHandle>,
    runtime: Option<tokio::runtime::Runtime>,
    counts: Arc<LiveCounts>,
    /// The server holds its context weakly: it lives as long as this.
    _context: Arc<Context>,
}

impl Live {
    /// Serves `channels` on 127.0.0.1:`port` (0: a free port, see [`Live::port`]).
    pub fn start(port: u16, channels: &[Channel]) -> Result<Live, LiveError> {
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .thread_name("palanquin-live")
            .enable_all()
            .build()
            .map_err(LiveError::Runtime)?;
        // A context of its own: the channels of one server, not the process's default set.
        let ctx = Context::new();
        let mut raw: Vec<Arc<RawChannel>> = Vec::with_capacity(channels.len());
        let mut topics = HashMap::new();
        for c in channels {
            let ch = ctx
                .channel_builder(c.topic.as_str())
                .message_encoding("json")
                .schema(Schema::new(
                    c.schema.name,
                    "jsonschema",
                    c.schema.data.as_bytes(),
                ))
                .build_raw()
                .map_err(|source| LiveError::Channel {
                    topic: c.topic.clone(),
                    source,
                })?;
            topics.insert(c.topic.clone(), raw.len());
            raw.push(ch);
        }
        // Started inside the runtime so the SDK runs its tasks there, not on a global one.
        let server = runtime
            .block_on(
                WebSocketServer::new()
                    .name(SERVER_NAME)
                    .bind("127.0.0.1", port)
                    .message_backlog_size(CLIENT_BACKLOG)
                    .context(&ctx)
                    .start(),
            )
            .map_err(|source| LiveError::Bind { port, source })?;
        let counts = Arc::new(LiveCounts::default());
        let (tx, rx) = sync_channel(QUEUE);
        let thread = {
            let counts = counts.clone();
            std::thread::Builder::new()
                .name("palanquin-live-pub".into())
                .spawn(move || hand_off(&rx, &raw, &counts))
                .map_err(LiveError::Runtime)?
        };
        Ok(Live {
            port: server.port(),
            topics,
            tx: Some(tx),
            thread: Some(thread),
            server: Some(server),
            runtime: Some(runtime),
            counts,
            _context: ctx,
        })
    }

    /// The port it serves on.
    pub fn port(&self) -> u16 {
        self.port
    }

    /// Its address for Foxglove's "Open connection" dialog.
    pub fn url(&self) -> String {
        format!("ws://127.0.0.1:{}", self.port)
    }

    /// Clients connected now.
    pub fn clients(&self) -> usize {
        self.server.as_ref().map_or(0, |s| s.client_count())
    }

    /// Queues `output` for its channel; never blocks. Returns whether it was queued (a full
    /// queue drops it, an unadvertised topic refuses it; both counted).
    pub fn publish(&self, output: Output) -> bool {
        let Some(&channel) = self.topics.get(&output.topic) else {
            self.counts.refused.fetch_add(1, Ordering::Relaxed);
            return false;
        };
        let Some(tx) = &self.tx else { return false };
        match tx.try_send(Frame { channel, output }) {
            Ok(()) => true,
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => {
                self.counts.dropped.fetch_add(1, Ordering::Relaxed);
                false
            }
        }
    }

    /// Its counters.
    pub fn counts(&self) -> &LiveCounts {
        &self.counts
    }
}

/// The hand-off thread: serialises each message and gives it to the SDK, until the queue's
/// sender is gone.
fn hand_off(rx: &Receiver<Frame>, channels: &[Arc<RawChannel>], counts: &LiveCounts) {
    while let Ok(f) = rx.recv() {
        match f.output.json() {
            Ok(bytes) => {
                channels[f.channel]
                    .log_with_meta(&bytes, PartialMetadata::with_log_time(f.output.t_ns));
                counts.published.fetch_add(1, Ordering::Relaxed);
            }
            Err(_) => {
                counts.refused.fetch_add(1, Ordering::Relaxed);
            }
        }
    }
}

impl Drop for Live {
    fn drop(&mut self) {
        // The queue first: the hand-off thread ends when its sender is gone.
        self.tx = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        // Dropped inside some runtime (an error path unwinding a collector's closure), it
        // may not block on its own: it stops without waiting.
        let may_block = tokio::runtime::Handle::try_current().is_err();
        if let (Some(server), Some(rt)) = (self.server.take(), self.runtime.as_ref()) {
            let shutdown = server.stop();
            if may_block {
                rt.block_on(async {
                    // Bounded: a client that does not read cannot hold the launcher's exit.
                    let _ = tokio::time::timeout(Duration::from_secs(2), shutdown.wait()).await;
                });
            } else {
                shutdown.detach_all();
            }
        }
        if let Some(rt) = self.runtime.take() {
            if may_block {
                rt.shutdown_timeout(Duration::from_secs(1));
            } else {
                rt.shutdown_background();
            }
        }
    }
}
