//! # palanquin-proto
//!
//! The wire protocol of palanquin: every process (robot daemons on the team bus, arm
//! firmware and plant on the hardware links, telemetry to the launcher) speaks it.
//!
//! What it guarantees:
//! - **Bounded frames.** Every datagram is a 36-byte [header], a bincode 2.0.1 payload
//!   (little-endian, fixed-width integers) and a 16-byte keyed-BLAKE3 [MAC](mac); every kind
//!   at its largest fits the paper's 576-byte IPX packet (table below, checked by a test).
//! - **No allocation when encoding** ([`encode`] writes into the caller's buffer) and **no
//!   panic when decoding** ([`decode`] returns a typed [`Reject`] for any input).
//! - **Detection of the IEC 61784-3 channel errors** (corruption, repetition, incorrect
//!   sequence, loss, unacceptable delay, insertion, masquerade, addressing; see [`reject`]) by the
//!   stateful [`Verifier`], with per-sender counters.
//! - **Latest-value semantics.** [`link::Publisher`] sends the newest value at a fixed rate
//!   and never queues; every [`Accepted`] datagram says whether it is older than one already
//!   accepted from its sender ([`Order::Reordered`]), which a receiver that keeps the newest
//!   value drops.
//! - **Logic without IO.** Codec, verifier, window, offset estimator and the publisher core
//!   take time as an argument; only [`link`] touches sockets and clocks.
//!
//! Time is integer nanoseconds of a [`Clock`]; senders' clocks are not synchronised, and
//! [`OffsetEstimator`] says what can and cannot be measured about message age.
//!
//! ## Example
//! ```
//! use palanquin_proto::*;
//!
//! let key = TeamKey::from_bytes([7; 32]); // in a daemon: TeamKey::load(path)?
//! // Member 2 of team 1, first boot.
//! let mut sealer = Sealer::new(key.clone(), 1, 2, 1);
//! let mut buf = [0u8; MAX_DATAGRAM];
//! let n = sealer.seal(1_000, BROADCAST, &Leave { member: 2 }.into(), &mut buf)?;
//!
//! // Member 3 accepts datagrams from member 2.
//! let mut verifier = Verifier::new(key, &VerifierConfig::new(1, 3, &[2]))?;
//! let accepted = verifier.verify(5_000, &buf[..n])?;
//! assert_eq!(accepted.message, Leave { member: 2 }.into());
//! // The same datagram again is a replay, refused and counted.
//! assert_eq!(verifier.verify(6_000, &buf[..n]), Err(Reject::Replayed { seq: 1 }));
//! assert_eq!(verifier.stats(2).map(|s| s.duplicated()), Some(1));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! ## Datagram sizes
//! Largest datagram of each kind (header + payload + MAC), as the `size_table_matches_docs`
//! test measures them:
//!
//! | kind        |  datagram | payload | bound                              |
//! |-------------|----------:|--------:|------------------------------------|
//! | Plan        |       574 |     522 | 21 samples (`MAX_PLAN_SAMPLES`)    |
//! | Task        |       529 |     477 | 6 members (`MAX_MEMBERS`)          |
//! | Status      |       121 |      69 | fixed size                         |
//! | Handover    |        65 |      13 | largest variant (`Request`)        |
//! | Stop        |        59 |       7 | fixed size                         |
//! | Join        |        56 |       4 | fixed size                         |
//! | Leave       |        54 |       2 | fixed size                         |
//! | Phase       |        70 |      18 | fixed size                         |
//! | DriveCmd    |       462 |     410 | 32 twists (`MAX_DRIVE_AHEAD`)      |
//! | Odometry    |        92 |      40 | fixed size                         |
//! | RangeScan   |       546 |     494 | 120 ranges (`MAX_RANGES`)          |
//! | ArmCmd      |        64 |      12 | fixed size                         |
//! | ArmSensors  |        76 |      24 | fixed size                         |
//! | ArmState    |        79 |      27 | fixed size                         |
//! | ArmSetpoint |       125 |      73 | fixed size                         |
//! | LiftCmd     |        56 |       4 | fixed size                         |
//! | LiftState   |        60 |       8 | fixed size                         |
//! | Telemetry   |       576 |     524 | 64 values (`MAX_TELEMETRY_VALUES`) |
//!
//! ## Modules
//! [`config_file`] the one TOML loader of every configuration file, [`header`] layout and frame
//! bounds, [`message`] kinds and their types (frames and units),
//! [`bounded`] inline bounded lists, [`payload`] the payloads' wire form and rules (bincode
//! configuration, encode/decode, validation, and the fast path of the hot Plan and Status),
//! [`codec`] whole datagrams (framing and MAC), [`mac`], [`key`] team keys, [`seal`] sending
//! state, [`memo`] datagrams sealed in-process, [`ids`] the sender ids of every link,
//! [`window`] sequence window, [`receive`] verifier (order of checks, restarts, epochs,
//! maximum age), [`reject`] rejection reasons and their IEC 61784-3 mapping, [`clock`] clocks
//! and offset estimation, [`incarnation`] boot counter, [`floors`] the newest incarnation
//! accepted per sender, kept across a receiver's restarts, [`tally`] one socket's rejections by
//! reason, source and sender, [`diagnose`] what they say about a silent sender, [`link`] UDP
//! sockets, publisher and
//! subscriber, [`loopback`] the end-to-end exchange, [`sizes`] the largest message of each
//! kind, [`fuzzing`] the body of the fuzz target.
//!
//! Dependencies between these modules run one way (none uses a module that uses it back):
//! `message` -> `bounded`; `payload` -> `message`, `reject`; `codec` -> `header`, `payload`,
//! `mac`; `seal` -> `codec`; `receive` -> `codec`, `memo`; `link` -> `receive`, `seal`.

pub mod bounded;
pub mod clock;
pub mod codec;
pub mod config_file;
pub mod diagnose;
pub mod floors;
pub mod fuzzing;
pub mod header;
pub mod hex;
pub mod ids;
pub mod incarnation;
pub mod key;
pub mod link;
pub mod loopback;
pub mod mac;
pub mod memo;
pub mod message;
pub mod payload;
pub mod receive;
pub mod reject;
pub mod seal;
pub mod sizes;
pub mod tally;
pub mod task_parts;
pub mod window;

pub use bounded::{BoundedList, CapacityError};
pub use clock::{Clock, ManualClock, MonotonicClock, OffsetEstimator};
pub use codec::{decode, encode};
pub use header::{
    BROADCAST, Envelope, HEADER_LEN, Header, MAX_DATAGRAM, MAX_PAYLOAD, PROTOCOL_VERSION,
};
pub use key::{KeyError, TeamKey};
pub use memo::SealedMemo;
pub use message::*;
pub use payload::EncodeError;
pub use receive::{Accepted, ConfigError, Order, SenderStats, Verifier, VerifierConfig};
pub use reject::{PayloadError, Reject, RejectCounts, RejectReason};
pub use seal::Sealer;
pub use tally::{RejectReport, RejectTally};
