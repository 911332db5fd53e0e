//! `Sealer`: the sending side's per-datagram state (sequence counter, epoch, incarnation).

use crate::codec::encode;
use crate::header::Envelope;
use crate::key::TeamKey;
use crate::message::Message;
use crate::payload::EncodeError;

/// Stamps and seals outgoing messages of one sender: every successful [`seal`](Self::seal)
/// uses the next sequence number (starting at 1 in each incarnation), the current epoch and
/// the caller's clock reading.
#[derive(Clone, Debug)]
pub struct Sealer {
    key: TeamKey,
    team: u16,
    sender: u16,
    incarnation: u32,
    epoch: u32,
    next_seq: u64,
}

impl Sealer {
    /// A sealer for `sender` of `team` in boot `incarnation`, at epoch 0.
    pub fn new(key: TeamKey, team: u16, sender: u16, incarnation: u32) -> Self {
        Self {
            key,
            team,
            sender,
            incarnation,
            epoch: 0,
            next_seq: 1,
        }
    }

    /// Sets the leadership epoch stamped from now on.
    pub fn set_epoch(&mut self, epoch: u32) {
        self.epoch = epoch;
    }

    /// Current epoch.
    pub fn epoch(&self) -> u32 {
        self.epoch
    }

    /// The key it seals with.
    pub(crate) fn key(&self) -> &TeamKey {
        &self.key
    }

    /// Sender id.
    pub fn sender(&self) -> u16 {
        self.sender
    }

    /// Team id.
    pub fn team(&self) -> u16 {
        self.team
    }

    /// Sequence number the next datagram will carry.
    pub fn next_seq(&self) -> u64 {
        self.next_seq
    }

    /// Seals `msg` for `destination` (0 = broadcast) at sender time `now_ns` into `out`.
    pub fn seal(
        &mut self,
        now_ns: u64,
        destination: u16,
        msg: &Message,
        out: &mut [u8],
    ) -> Result<usize, EncodeError> {
        let env = Envelope {
            team: self.team,
            sender: self.sender,
            destination,
            epoch: self.epoch,
            incarnation: self.incarnation,
            seq: self.next_seq,
            sent_ns: now_ns,
        };
        let n = encode(&env, msg, &self.key, out)?;
        self.next_seq += 1;
        Ok(n)
    }
}
