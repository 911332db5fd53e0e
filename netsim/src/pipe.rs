//! A direction's model plus the datagrams it holds: `submit` at arrival, `poll` when due.
//!
//! This is the API a simulator calls per datagram and the proxy daemon calls per received
//! packet, so both run the same model. `T` is the caller's routing tag (a destination id in a
//! simulation, a socket and address in the proxy).

use crate::config::{ConfigError, DirectionConfig};
use crate::model::{Decision, DirectionModel, Outcome};
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// A copy released by [`Pipe::poll`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Delivery<T> {
    /// The datagram (with the flipped bit, if corrupted).
    pub payload: Vec<u8>,
    /// The caller's tag given at submit.
    pub tag: T,
    /// When it was submitted, ns.
    pub submitted_ns: u64,
    /// When the model scheduled it, ns (the poll may come later).
    pub release_ns: u64,
    /// Sequence number of the datagram it copies.
    pub seq: u64,
    /// It is the duplicate copy.
    pub duplicate: bool,
}

struct Pending<T> {
    release_ns: u64,
    order: u64,
    delivery: Delivery<T>,
}

impl<T> PartialEq for Pending<T> {
    fn eq(&self, o: &Self) -> bool {
        (self.release_ns, self.order) == (o.release_ns, o.order)
    }
}
impl<T> Eq for Pending<T> {}
impl<T> PartialOrd for Pending<T> {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl<T> Ord for Pending<T> {
    // Reversed: BinaryHeap is a max-heap; earliest release (then first submitted) on top.
    fn cmp(&self, o: &Self) -> Ordering {
        (o.release_ns, o.order).cmp(&(self.release_ns, self.order))
    }
}

/// A direction: decision core plus release queue.
pub struct Pipe<T> {
    model: DirectionModel,
    queue: BinaryHeap<Pending<T>>,
    order: u64,
}

impl<T> std::fmt::Debug for Pipe<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Pipe")
            .field("model", &self.model)
            .field("queued", &self.queue.len())
            .finish()
    }
}

impl<T: Clone> Pipe<T> {
    /// Builds a pipe (see [`DirectionModel::new`]).
    pub fn new(
        config: &DirectionConfig,
        seed: u64,
        scope: &str,
        direction: &str,
        epoch_ns: u64,
    ) -> Result<Self, ConfigError> {
        Ok(Self {
            model: DirectionModel::new(config, seed, scope, direction, epoch_ns)?,
            queue: BinaryHeap::new(),
            order: 0,
        })
    }

    /// Submits a datagram arriving at `now_ns`; returns the decision. Delivered copies are
    /// queued (corruption applied) until [`Self::poll`] reaches their release time.
    pub fn submit(&mut self, now_ns: u64, payload: Vec<u8>, tag: T) -> Decision {
        let decision = self.model.decide(now_ns, payload.len());
        if let Outcome::Deliver(copies) = &decision.outcome {
            let mut payload = Some(payload);
            for (i, cp) in copies.iter().enumerate() {
                // The last copy takes the buffer; earlier ones clone it.
                let mut bytes = if i + 1 == copies.len() {
                    payload.take().unwrap_or_default()
                } else {
                    payload.clone().unwrap_or_default()
                };
                if let Some(bit) = cp.flip_bit
                    && let Some(b) = bytes.get_mut((bit / 8) as usize)
                {
                    *b ^= 1 << (bit % 8);
                }
                self.queue.push(Pending {
                    release_ns: cp.release_ns,
                    order: self.order,
                    delivery: Delivery {
                        payload: bytes,
                        tag: tag.clone(),
                        submitted_ns: now_ns,
                        release_ns: cp.release_ns,
                        seq: decision.seq,
                        duplicate: cp.duplicate,
                    },
                });
                self.order += 1;
            }
        }
        decision
    }

    /// The next copy due at or before `now_ns`, earliest first.
    pub fn poll(&mut self, now_ns: u64) -> Option<Delivery<T>> {
        if self.queue.peek()?.release_ns <= now_ns {
            self.queue.pop().map(|p| p.delivery)
        } else {
            None
        }
    }

    /// Release time of the earliest queued copy.
    pub fn next_release_ns(&self) -> Option<u64> {
        self.queue.peek().map(|p| p.release_ns)
    }

    /// Copies waiting.
    pub fn queued(&self) -> usize {
        self.queue.len()
    }

    /// Removes and returns every queued copy, earliest first.
    pub fn drain(&mut self) -> Vec<Delivery<T>> {
        let mut out = Vec::with_capacity(self.queue.len());
        while let Some(p) = self.queue.pop() {
            out.push(p.delivery);
        }
        out
    }

    /// The decision core (counters, log hash, run-time reconfiguration).
    pub fn model(&self) -> &DirectionModel {
        &self.model
    }

    /// Mutable access to the decision core.
    pub fn model_mut(&mut self) -> &mut DirectionModel {
        &mut self.model
    }
}
