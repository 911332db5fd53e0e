//! [`SealedMemo`]: the datagrams this process sealed itself, so that a receiver in the same
//! process can accept them without computing their MAC a second time.
//!
//! For the lock-step simulator, which seals, carries and delivers every datagram of a team in
//! one process: there the receivers' MAC checks were a tenth of a run's cost and could only
//! ever confirm what the sender had just computed. The memo keeps that exact: a datagram counts
//! as authentic only if it equals, byte for byte, one that [`SealedMemo::seal`] produced under
//! the verifier's own key. Any other datagram, such as one with a single bit flipped by
//! netsim's corruption, misses the memo and is verified in full (and then refused). Everything
//! else the [`Verifier`](crate::Verifier) checks (team, sender, destination, replay window,
//! epoch, age) is checked as always. A real daemon has no use for it: its datagrams come off a
//! socket.
//!
//! The memo holds the newest `capacity` datagrams in a ring; one delivered after it dropped
//! out (a very long delay) is verified in full, which is slower and gives the same answer.

use crate::header::MAX_DATAGRAM;
use crate::key::TeamKey;
use crate::mac::MAC_LEN;
use crate::message::Message;
use crate::payload::EncodeError;
use crate::seal::Sealer;

/// The newest datagrams sealed through it (see the module docs).
#[derive(Clone, Debug)]
pub struct SealedMemo {
    key: TeamKey,
    slots: Vec<Slot>,
    /// Ring size (a `Vec`'s capacity may exceed what was asked for).
    capacity: usize,
    /// Where the next datagram goes (the ring's oldest entry once full).
    next: usize,
}

#[derive(Clone, Debug)]
struct Slot {
    /// The first 8 bytes of the datagram's MAC: a cheap filter before the full comparison.
    tag: u64,
    len: usize,
    bytes: [u8; MAX_DATAGRAM],
}

impl SealedMemo {
    /// A memo of the newest `capacity` (at least 1) datagrams sealed under `key`.
    pub fn new(key: &TeamKey, capacity: usize) -> Self {
        Self {
            key: key.clone(),
            slots: Vec::with_capacity(capacity.max(1)),
            capacity: capacity.max(1),
            next: 0,
        }
    }

    /// [`Sealer::seal`], remembering the datagram if the sealer's key is the memo's.
    pub fn seal(
        &mut self,
        sealer: &mut Sealer,
        now_ns: u64,
        destination: u16,
        msg: &Message,
        out: &mut [u8],
    ) -> Result<usize, EncodeError> {
        let n = sealer.seal(now_ns, destination, msg, out)?;
        if sealer.key().same_as(&self.key) {
            self.remember(&out[..n]);
        }
        Ok(n)
    }

    /// Keeps `datagram` (a sealed one, so at least header and MAC long) in the ring.
    fn remember(&mut self, datagram: &[u8]) {
        if self.slots.len() < self.capacity {
            self.slots.push(Slot {
                tag: 0,
                len: 0,
                bytes: [0; MAX_DATAGRAM],
            });
        }
        let slot = &mut self.slots[self.next];
        slot.tag = tag_of(datagram);
        slot.len = datagram.len();
        slot.bytes[..datagram.len()].copy_from_slice(datagram);
        self.next = (self.next + 1) % self.capacity;
    }

    /// Whether `datagram` is byte for byte one this memo sealed under `key`.
    pub(crate) fn vouches_for(&self, key: &TeamKey, datagram: &[u8]) -> bool {
        if datagram.len() < MAC_LEN || datagram.len() > MAX_DATAGRAM || !key.same_as(&self.key) {
            return false;
        }
        let tag = tag_of(datagram);
        // Newest first: most datagrams are delivered within a few bus periods.
        let n = self.slots.len();
        (0..n)
            .map(|i| &self.slots[(self.next + n - 1 - i) % n])
            .any(|s| s.tag == tag && s.bytes[..s.len] == *datagram)
    }
}

/// The first 8 bytes of the MAC of a datagram at least [`MAC_LEN`] long.
fn tag_of(datagram: &[u8]) -> u64 {
    let start = datagram.len() - MAC_LEN;
    let mut t = [0u8; 8];
    t.copy_from_slice(&datagram[start..start + 8]);
    u64::from_le_bytes(t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::header::BROADCAST;
    use crate::message::Leave;

    fn sealed(memo: &mut SealedMemo, sealer: &mut Sealer, t: u64) -> Vec<u8> {
        let mut buf = [0u8; MAX_DATAGRAM];
        let n = memo
            .seal(sealer, t, BROADCAST, &Leave { member: 2 }.into(), &mut buf)
            .expect("seal");
        buf[..n].to_vec()
    }

    #[test]
    fn vouches_only_for_its_own_bytes_under_its_own_key() {
        let key = TeamKey::from_bytes([7; 32]);
        let mut memo = SealedMemo::new(&key, 4);
        let mut sealer = Sealer::new(key.clone(), 1, 2, 1);
        let d = sealed(&mut memo, &mut sealer, 1_000);
        assert!(memo.vouches_for(&key, &d));
        assert!(!memo.vouches_for(&TeamKey::from_bytes([8; 32]), &d));
        for bit in [0, 8 * 20 + 3, 8 * (d.len() - 1)] {
            let mut bad = d.clone();
            bad[bit / 8] ^= 1 << (bit % 8);
            assert!(!memo.vouches_for(&key, &bad), "bit {bit}");
        }
        assert!(!memo.vouches_for(&key, &d[..d.len() - 1]));
        // A sealer with another key is not remembered.
        let other = TeamKey::from_bytes([9; 32]);
        let mut stranger = Sealer::new(other.clone(), 1, 3, 1);
        let s = sealed(&mut memo, &mut stranger, 2_000);
        assert!(!memo.vouches_for(&other, &s) && !memo.vouches_for(&key, &s));
    }

    #[test]
    fn forgets_the_oldest_beyond_its_capacity() {
        let key = TeamKey::from_bytes([7; 32]);
        let mut memo = SealedMemo::new(&key, 3);
        let mut sealer = Sealer::new(key.clone(), 1, 2, 1);
        let all: Vec<_> = (0..5).map(|t| sealed(&mut memo, &mut sealer, t)).collect();
        let kept: Vec<bool> = all.iter().map(|d| memo.vouches_for(&key, d)).collect();
        assert_eq!(kept, [false, false, true, true, true]);
    }
}
