//! Why a datagram was refused: [`Reject`] (with details) and [`RejectReason`] (its fieldless
//! class, used to index counters).
//!
//! Mapping to the communication errors of IEC 61784-3 ("black channel"):
//!
//! | IEC 61784-3 error     | detected as                                                    |
//! |-----------------------|----------------------------------------------------------------|
//! | corruption            | `BadMac`, `BadLength`, `BadMagic`, `BadVersion`, `BadKind`, `BadPayload` |
//! | unintended repetition | `Replayed` (sequence number already seen)                      |
//! | incorrect sequence    | accepted and counted as *reordered*; `OutsideWindow` if older than the window floor; `OldIncarnation` for a previous boot |
//! | loss                  | not a rejection: sequence gaps are counted as *lost*           |
//! | unacceptable delay    | `TooOld` (excess delay above the sender's estimated clock offset) |
//! | insertion             | `UnknownSender` (a sender id not in the roster), `OwnEcho`     |
//! | masquerade            | `BadMac` (wrong key); `UnknownSender` (right key, id not a member) |
//! | addressing error      | `WrongTeam`, `WrongDestination`                                |

use crate::message::Kind;

/// What was wrong inside an authenticated payload.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum PayloadError {
    /// The payload ended before the message did.
    #[error("payload truncated")]
    Truncated,
    /// Bytes left over after the message.
    #[error("{count} trailing bytes after the message")]
    TrailingBytes {
        /// How many.
        count: usize,
    },
    /// A list's length prefix exceeds its `MAX_*` bound.
    #[error("a list's length exceeds its MAX_* bound")]
    ListTooLong,
    /// An enum's tag is not one this protocol version defines.
    #[error("unknown {type_name} tag {found}")]
    UnknownTag {
        /// The enum.
        type_name: &'static str,
        /// The tag found.
        found: u32,
    },
    /// A float is NaN or infinite.
    #[error("non-finite float in {field}")]
    NonFinite {
        /// The field.
        field: &'static str,
    },
    /// Any other invalid value (undefined flag bits, inconsistent fields).
    #[error("{0}")]
    Invalid(&'static str),
}

/// A refused datagram, with what was found.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum Reject {
    /// Length outside the frame's bounds or not matching the header's payload length.
    #[error("bad length: datagram of {len} bytes, expected {expected}")]
    BadLength {
        /// Datagram length.
        len: usize,
        /// Length the header implies (or the bound violated).
        expected: usize,
    },
    /// The first two bytes are not `PQ`.
    #[error("bad magic {found:02x?}")]
    BadMagic {
        /// Bytes found.
        found: [u8; 2],
    },
    /// Unsupported protocol version.
    #[error("unsupported protocol version {found}")]
    BadVersion {
        /// Version found.
        found: u8,
    },
    /// Unknown message kind byte.
    #[error("unknown message kind {found}")]
    BadKind {
        /// Kind byte found.
        found: u8,
    },
    /// Datagram of another team (addressing error).
    #[error("wrong team {found} (this is team {expected})")]
    WrongTeam {
        /// Team id found.
        found: u16,
        /// Our team id.
        expected: u16,
    },
    /// MAC does not verify: corrupted, or sealed with another key.
    #[error("bad MAC")]
    BadMac,
    /// Authenticated payload that does not decode.
    #[error("bad {kind:?} payload: {error}")]
    BadPayload {
        /// Kind from the header.
        kind: Kind,
        /// What is wrong.
        error: PayloadError,
    },
    /// Our own datagram came back (multicast loopback).
    #[error("own datagram echoed back")]
    OwnEcho,
    /// Sender id not in the roster (insertion, or masquerade with the team key).
    #[error("unknown sender {sender}")]
    UnknownSender {
        /// Sender id found.
        sender: u16,
    },
    /// Addressed to another member (addressing error).
    #[error("datagram for member {found}, not for us")]
    WrongDestination {
        /// Destination id found.
        found: u16,
    },
    /// From a previous boot of the sender (replay across a restart of the sender, or of this
    /// receiver when it keeps incarnation floors).
    #[error("incarnation {incarnation} of a previous boot of the sender (newest known {current})")]
    OldIncarnation {
        /// Incarnation found.
        incarnation: u32,
        /// Newest incarnation seen from this sender, or its floor (the newest accepted before
        /// this receiver restarted; that one is refused too).
        current: u32,
    },
    /// An epoch-bound kind from an older leadership epoch.
    #[error("epoch {epoch} older than the team's current {current}")]
    StaleEpoch {
        /// Epoch found.
        epoch: u32,
        /// Newest epoch seen.
        current: u32,
    },
    /// Sequence number already received (unintended repetition or replay).
    #[error("sequence number {seq} already received")]
    Replayed {
        /// Sequence number.
        seq: u64,
    },
    /// Sequence number older than the replay window can judge.
    #[error("sequence number {seq} below the window floor {floor}")]
    OutsideWindow {
        /// Sequence number.
        seq: u64,
        /// Oldest sequence number the window still tracks.
        floor: u64,
    },
    /// Delayed beyond the maximum message age.
    #[error(
        "delayed {excess_delay_ns} ns beyond the fastest recent datagram (limit {max_age_ns} ns)"
    )]
    TooOld {
        /// Delay in excess of the sender's estimated offset + minimum delay.
        excess_delay_ns: u64,
        /// Configured limit.
        max_age_ns: u64,
    },
}

macro_rules! reasons {
    ($($(#[$doc:meta])* $name:ident => $label:literal),+ $(,)?) => {
        /// The class of a [`Reject`], used to index [`RejectCounts`].
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
        #[repr(u8)]
        pub enum RejectReason { $($(#[$doc])* $name),+ }

        impl RejectReason {
            /// Every reason, in counter order.
            pub const ALL: &'static [RejectReason] = &[$(RejectReason::$name),+];
            /// Number of reasons.
            pub const COUNT: usize = Self::ALL.len();

            /// Short snake_case label (for tables and logs).
            pub fn label(self) -> &'static str {
                match self { $(RejectReason::$name => $label),+ }
            }
        }

        impl Reject {
            /// The class of this rejection.
            pub fn reason(&self) -> RejectReason {
                match self { $(Reject::$name { .. } => RejectReason::$name),+ }
            }
        }
    };
}

reasons! {
    /// See [`Reject::BadLength`].
    BadLength => "bad_length",
    /// See [`Reject::BadMagic`].
    BadMagic => "bad_magic",
    /// See [`Reject::BadVersion`].
    BadVersion => "bad_version",
    /// See [`Reject::BadKind`].
    BadKind => "bad_kind",
    /// See [`Reject::WrongTeam`].
    WrongTeam => "wrong_team",
    /// See [`Reject::BadMac`].
    BadMac => "bad_mac",
    /// See [`Reject::BadPayload`].
    BadPayload => "bad_payload",
    /// See [`Reject::OwnEcho`].
    OwnEcho => "own_echo",
    /// See [`Reject::UnknownSender`].
    UnknownSender => "unknown_sender",
    /// See [`Reject::WrongDestination`].
    WrongDestination => "wrong_destination",
    /// See [`Reject::OldIncarnation`].
    OldIncarnation => "old_incarnation",
    /// See [`Reject::StaleEpoch`].
    StaleEpoch => "stale_epoch",
    /// See [`Reject::Replayed`].
    Replayed => "replayed",
    /// See [`Reject::OutsideWindow`].
    OutsideWindow => "outside_window",
    /// See [`Reject::TooOld`].
    TooOld => "too_old",
}

impl RejectReason {
    /// Whether a rejection of this class is charged to an authentic member: it is found only
    /// after the MAC and the roster checks passed, so the header's sender id is genuine.
    pub fn charged_to_sender(self) -> bool {
        matches!(
            self,
            RejectReason::WrongDestination
                | RejectReason::BadPayload
                | RejectReason::OldIncarnation
                | RejectReason::StaleEpoch
                | RejectReason::Replayed
                | RejectReason::OutsideWindow
                | RejectReason::TooOld
        )
    }

    /// The reason whose [`label`](Self::label) is `label`.
    pub fn from_label(label: &str) -> Option<RejectReason> {
        Self::ALL.iter().copied().find(|r| r.label() == label)
    }
}

impl core::fmt::Display for RejectReason {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.label())
    }
}

/// One counter per [`RejectReason`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RejectCounts([u64; RejectReason::COUNT]);

impl RejectCounts {
    /// Counter of `reason`.
    pub fn get(&self, reason: RejectReason) -> u64 {
        self.0[reason as usize]
    }

    /// Adds one to the counter of `reason`.
    pub fn record(&mut self, reason: RejectReason) {
        self.0[reason as usize] += 1;
    }

    /// Sum over all reasons.
    pub fn total(&self) -> u64 {
        self.0.iter().sum()
    }

    /// Adds every counter of `other`.
    pub fn add(&mut self, other: &RejectCounts) {
        for (a, b) in self.0.iter_mut().zip(other.0) {
            *a += b;
        }
    }

    /// The non-zero counters by [`label`](RejectReason::label) (for JSON summaries).
    pub fn to_map(&self) -> std::collections::BTreeMap<String, u64> {
        self.iter_nonzero()
            .map(|(r, n)| (r.label().to_string(), n))
            .collect()
    }

    /// Non-zero counters.
    pub fn iter_nonzero(&self) -> impl Iterator<Item = (RejectReason, u64)> + '_ {
        RejectReason::ALL
            .iter()
            .map(|&r| (r, self.get(r)))
            .filter(|&(_, n)| n > 0)
    }
}
