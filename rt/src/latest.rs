//! Latest-value handoff between a loop thread and the rest of the process.
//!
//! [`latest`] makes one [`LatestWriter`] (single writer, not `Clone`) and a
//! [`LatestReader`] that can be cloned for any number of readers. Neither side
//! ever blocks or queues:
//! - the value lives in three slots, each an `RwLock`; the writer
//!   `try_write`s a slot that readers are not pointed at, then publishes that
//!   slot's index; readers `try_read` the published slot;
//! - a slot is held only for the copy of one `T`, so a failed `try_*` is rare
//!   (it needs a reader that is mid-copy on every other slot). Then the writer
//!   keeps the value as *pending* (one value, replaced by any newer one) and
//!   stores it at the next [`publish`](LatestWriter::publish) or
//!   [`flush`](LatestWriter::flush); a reader falls back to the other slots
//!   and finally to the newest value it saw before;
//! - every value carries a sequence number (1, 2, ...) and the writer's
//!   timestamp, so a reader knows how new it is; for one reader handle the
//!   sequence numbers it returns never go backwards.
//!
//! All safe code: no seqlock (whose racy reads of a non-atomic `T` are not
//! sound in Rust's memory model), no priority inversion on a long-held lock,
//! because no lock is ever waited for.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, RwLock};

const SLOTS: usize = 3;

/// A value with its sequence number and the writer's timestamp.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Sample<T> {
    /// The value.
    pub value: T,
    /// 1 for the first value published, then +1 per publish.
    pub seq: u64,
    /// Timestamp the writer gave (CLOCK_MONOTONIC ns by convention).
    pub stamp_ns: u64,
}

impl<T> Sample<T> {
    /// Age at `now_ns` (0 if the stamp is in the future).
    pub fn age_ns(&self, now_ns: u64) -> u64 {
        now_ns.saturating_sub(self.stamp_ns)
    }
}

struct Shared<T> {
    slots: [RwLock<Option<Sample<T>>>; SLOTS],
    /// Index of the slot holding the newest value.
    front: AtomicUsize,
}

/// What became of a published value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Publish {
    /// Readers can see it now; its sequence number.
    Stored(u64),
    /// Every slot was momentarily busy; it is kept and stored at the next
    /// `publish` or `flush` (a newer value replaces it).
    Deferred(u64),
}

/// The single writer of a latest-value slot.
pub struct LatestWriter<T: Copy> {
    shared: Arc<Shared<T>>,
    seq: u64,
    pending: Option<Sample<T>>,
}

/// A reader of a latest-value slot; clone one per reading thread.
pub struct LatestReader<T: Copy> {
    shared: Arc<Shared<T>>,
    newest_seen: Option<Sample<T>>,
}

impl<T: Copy> Clone for LatestReader<T> {
    fn clone(&self) -> Self {
        Self {
            shared: Arc::clone(&self.shared),
            newest_seen: self.newest_seen,
        }
    }
}

/// A new, empty latest-value slot.
pub fn latest<T: Copy>() -> (LatestWriter<T>, LatestReader<T>) {
    let shared = Arc::new(Shared {
        slots: [RwLock::new(None), RwLock::new(None), RwLock::new(None)],
        front: AtomicUsize::new(0),
    });
    (
        LatestWriter {
            shared: Arc::clone(&shared),
            seq: 0,
            pending: None,
        },
        LatestReader {
            shared,
            newest_seen: None,
        },
    )
}

impl<T: Copy> LatestWriter<T> {
    /// Publishes `value` stamped `stamp_ns`. Never blocks.
    pub fn publish(&mut self, value: T, stamp_ns: u64) -> Publish {
        self.seq += 1;
        self.pending = Some(Sample {
            value,
            seq: self.seq,
            stamp_ns,
        });
        self.store_pending()
    }

    /// Retries storing a deferred value; returns true when nothing is pending.
    pub fn flush(&mut self) -> bool {
        self.pending.is_none() || matches!(self.store_pending(), Publish::Stored(_))
    }

    /// Sequence number of the last value handed to `publish` (0 before any).
    pub fn seq(&self) -> u64 {
        self.seq
    }

    fn store_pending(&mut self) -> Publish {
        let Some(sample) = self.pending else {
            return Publish::Stored(self.seq);
        };
        let front = self.shared.front.load(Ordering::Acquire);
        // Back slots first (readers are pointed at the front), then the front.
        for k in 1..=SLOTS {
            let i = (front + k) % SLOTS;
            if let Ok(mut slot) = self.shared.slots[i].try_write() {
                *slot = Some(sample);
                drop(slot);
                self.shared.front.store(i, Ordering::Release);
                self.pending = None;
                return Publish::Stored(sample.seq);
            }
        }
        Publish::Deferred(sample.seq)
    }
}

impl<T: Copy> LatestReader<T> {
    /// The newest value available now, or `None` before the first publish.
    /// Never blocks; never returns an older value than this handle returned
    /// before.
    pub fn latest(&mut self) -> Option<Sample<T>> {
        let front = self.shared.front.load(Ordering::Acquire);
        let mut best = self.read_slot(front);
        if best.is_none() {
            // Front busy (the writer fell back to it): take the newest of the rest.
            for k in 1..SLOTS {
                let candidate = self.read_slot((front + k) % SLOTS);
                best = newer(best, candidate);
            }
        }
        self.newest_seen = newer(self.newest_seen, best);
        self.newest_seen
    }

    fn read_slot(&self, i: usize) -> Option<Sample<T>> {
        match self.shared.slots[i].try_read() {
            Ok(slot) => *slot,
            Err(_) => None,
        }
    }
}

fn newer<T: Copy>(a: Option<Sample<T>>, b: Option<Sample<T>>) -> Option<Sample<T>> {
    match (a, b) {
        (Some(x), Some(y)) => Some(if y.seq > x.seq { y } else { x }),
        (x, None) => x,
        (None, y) => y,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_then_newest_with_seq_and_age() {
        let (mut w, mut r) = latest::<(u32, u32)>();
        assert_eq!(r.latest(), None);
        assert_eq!(w.publish((1, 1), 100), Publish::Stored(1));
        assert_eq!(w.publish((2, 2), 200), Publish::Stored(2));
        let s = r.latest().unwrap();
        assert_eq!((s.value, s.seq, s.stamp_ns), ((2, 2), 2, 200));
        assert_eq!(s.age_ns(250), 50);
        assert_eq!(s.age_ns(150), 0);
        assert!(w.flush());
        assert_eq!(w.seq(), 2);
    }

    #[test]
    fn a_busy_slot_set_defers_then_flush_stores_the_newest() {
        let (mut w, r) = latest::<u64>();
        w.publish(1, 0);
        // Hold every slot for reading, as three slow readers would.
        let guards: Vec<_> = r.shared.slots.iter().map(|s| s.read().unwrap()).collect();
        assert_eq!(w.publish(2, 0), Publish::Deferred(2));
        assert_eq!(w.publish(3, 0), Publish::Deferred(3));
        assert!(!w.flush());
        drop(guards);
        assert!(w.flush());
        let mut r = r;
        let s = r.latest().unwrap();
        assert_eq!((s.value, s.seq), (3, 3));
    }

    #[test]
    fn reader_falls_back_when_the_front_is_being_written() {
        let (mut w, mut r) = latest::<u64>();
        for v in 1..=3 {
            w.publish(v, 0);
        }
        let front = w.shared.front.load(Ordering::Acquire);
        let _g = w.shared.slots[front].write().unwrap();
        // The front (value 3) is locked: the newest other slot has value 2.
        let s = r.latest().unwrap();
        assert_eq!(s.seq, 2);
    }

    #[test]
    fn a_reader_never_goes_back_in_sequence() {
        let (mut w, mut r) = latest::<u64>();
        w.publish(7, 0);
        assert_eq!(r.latest().unwrap().seq, 1);
        // Make every slot unreadable: the reader keeps what it had.
        let guards: Vec<_> = w.shared.slots.iter().map(|s| s.write().unwrap()).collect();
        assert_eq!(r.latest().unwrap().value, 7);
        drop(guards);
    }
}
