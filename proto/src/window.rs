//! Per-sender sequence window: duplicates, reordering and loss.
//!
//! The window tracks the highest sequence number seen and a 128-bit map of which of the 128
//! numbers below it were seen. A datagram is:
//! - *in order* if newer than the highest; the gap to the previous highest counts as lost;
//! - *reordered* if inside the window and not seen: it is **accepted** (latest-value
//!   receivers must never let it replace a newer stored value) and one earlier "lost" is
//!   taken back, so the counters stay exact;
//! - *replayed* if already seen;
//! - *outside the window* if 128 or more below the highest: it cannot be judged, so it is
//!   refused; if it was counted lost it stays lost.
//!
//! Loss is counted from the first datagram seen (a receiver that starts late does not count
//! the sender's earlier traffic). A new incarnation of the sender starts a new window.

/// Width of the window in sequence numbers.
pub const WINDOW: u64 = 128;

/// What a sequence number means to the window.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SeqCheck {
    /// First datagram of this incarnation.
    First,
    /// Newer than everything; `lost` numbers were skipped.
    InOrder {
        /// Size of the gap.
        lost: u64,
    },
    /// Older than the highest, inside the window, not seen before.
    Reordered,
    /// Already seen.
    Duplicate,
    /// Too old to judge; `floor` is the oldest number the window tracks.
    BelowWindow {
        /// Oldest tracked number.
        floor: u64,
    },
}

/// The window state of one sender incarnation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SeqWindow {
    /// Highest sequence number seen, if any.
    highest: Option<u64>,
    /// Bit i set: `highest - i` seen (bit 0 is `highest` itself).
    seen: u128,
}

impl SeqWindow {
    /// An empty window.
    pub fn new() -> Self {
        Self::default()
    }

    /// Highest sequence number seen.
    pub fn highest(&self) -> Option<u64> {
        self.highest
    }

    /// Classifies `seq` without changing the window.
    pub fn check(&self, seq: u64) -> SeqCheck {
        let Some(h) = self.highest else {
            return SeqCheck::First;
        };
        if seq > h {
            return SeqCheck::InOrder { lost: seq - h - 1 };
        }
        let back = h - seq;
        if back >= WINDOW {
            return SeqCheck::BelowWindow {
                floor: h - (WINDOW - 1),
            };
        }
        if self.seen & (1u128 << back) != 0 {
            SeqCheck::Duplicate
        } else {
            SeqCheck::Reordered
        }
    }

    /// Records `seq` as seen. Call only after [`check`](Self::check) returned `First`,
    /// `InOrder` or `Reordered`.
    pub fn commit(&mut self, seq: u64) {
        match self.highest {
            None => {
                self.highest = Some(seq);
                self.seen = 1;
            }
            Some(h) if seq > h => {
                let shift = seq - h;
                self.seen = if shift >= WINDOW {
                    0
                } else {
                    self.seen << shift
                };
                self.seen |= 1;
                self.highest = Some(seq);
            }
            Some(h) => {
                let back = h - seq;
                if back < WINDOW {
                    self.seen |= 1u128 << back;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn feed(w: &mut SeqWindow, seq: u64) -> SeqCheck {
        let c = w.check(seq);
        if matches!(
            c,
            SeqCheck::First | SeqCheck::InOrder { .. } | SeqCheck::Reordered
        ) {
            w.commit(seq);
        }
        c
    }

    #[test]
    fn classifies_order_gaps_duplicates_and_floor() {
        let mut w = SeqWindow::new();
        assert_eq!(feed(&mut w, 10), SeqCheck::First);
        assert_eq!(feed(&mut w, 11), SeqCheck::InOrder { lost: 0 });
        assert_eq!(feed(&mut w, 15), SeqCheck::InOrder { lost: 3 });
        assert_eq!(feed(&mut w, 13), SeqCheck::Reordered);
        assert_eq!(feed(&mut w, 13), SeqCheck::Duplicate);
        assert_eq!(feed(&mut w, 15), SeqCheck::Duplicate);
        assert_eq!(feed(&mut w, 11), SeqCheck::Duplicate);
        assert_eq!(feed(&mut w, 12), SeqCheck::Reordered);
        assert_eq!(feed(&mut w, 200), SeqCheck::InOrder { lost: 184 });
        assert_eq!(feed(&mut w, 73), SeqCheck::Reordered);
        assert_eq!(feed(&mut w, 72), SeqCheck::BelowWindow { floor: 73 });
        assert_eq!(feed(&mut w, 15), SeqCheck::BelowWindow { floor: 73 });
        // A jump wider than the window clears the map.
        assert_eq!(feed(&mut w, 1000), SeqCheck::InOrder { lost: 799 });
        assert_eq!(feed(&mut w, 999), SeqCheck::Reordered);
        assert_eq!(feed(&mut w, 1000), SeqCheck::Duplicate);
    }
}
