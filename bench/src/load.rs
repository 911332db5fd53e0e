//! CPU-bound background load: N busy worker threads that run until dropped.
//!
//! Used by `palanquin bench` (the "under load" conditions) and by
//! `palanquin run --load N`. Each worker is a SCHED_OTHER thread (nice 0; a
//! call from a real-time thread, whose policy the workers would inherit, is
//! refused) that never sleeps: it walks a private 64 KiB buffer (it fits in L2, so it keeps
//! the core's caches and load/store units busy as well as its ALUs) at
//! pseudo-random indices drawn from a SplitMix64 stream seeded per worker.
//! The work is deterministic: worker `i` of a load with seed `s` computes
//! exactly the same sequence in every run ([`churn`] is the pure step).
//!
//! Threads, not processes: they are simpler to stop (dropping the [`Load`]
//! stops and joins them, so there are no orphans even on an error path) and
//! the kernel schedules threads and processes alike (CFS entities). A
//! process-wide `mlockall` requested by a real-time loop also locks the
//! workers' buffers, which is harmless (64 KiB each).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::thread::{self, JoinHandle};

/// Words (u64) in each worker's buffer: 64 KiB.
pub const WORKING_SET_WORDS: usize = 8 * 1024;
/// Buffer updates between two checks of the stop flag (~tens of µs of work),
/// so a drop stops the workers promptly without the check costing anything.
pub const STEPS_PER_CHUNK: usize = 4096;
/// Seed of [`Load::start`]; worker `i` uses `seed + i`.
pub const DEFAULT_SEED: u64 = 0x7061_6c61_6e71_7569; // "palanqui"

/// Running load workers; dropping it stops and joins them.
#[derive(Debug)]
pub struct Load {
    stop: Arc<AtomicBool>,
    chunks: Arc<[AtomicU64]>,
    threads: Vec<JoinHandle<()>>,
}

/// SplitMix64 (Steele, Lea, Flood 2014): one step of the worker's index
/// stream. Returns the new state and the output.
fn splitmix64(state: u64) -> (u64, u64) {
    let state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = state;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    (state, z ^ (z >> 31))
}

/// `steps` read-modify-writes of `buf` at indices drawn from the stream
/// `state`; returns the new stream state. Pure and deterministic.
pub fn churn(buf: &mut [u64], mut state: u64, steps: usize) -> u64 {
    if buf.is_empty() {
        return state;
    }
    let len = buf.len() as u64;
    for _ in 0..steps {
        let (next, r) = splitmix64(state);
        state = next;
        let i = (r % len) as usize;
        buf[i] = buf[i].rotate_left(7) ^ r;
    }
    state
}

impl Load {
    /// Starts `workers` busy threads seeded from [`DEFAULT_SEED`]; returns
    /// once every one of them is running. `Load::start(0)` starts nothing.
    pub fn start(workers: usize) -> std::io::Result<Load> {
        Self::start_seeded(workers, DEFAULT_SEED)
    }

    /// Starts `workers` busy threads; worker `i` is seeded with `seed + i`.
    pub fn start_seeded(workers: usize, seed: u64) -> std::io::Result<Load> {
        let stop = Arc::new(AtomicBool::new(false));
        let chunks: Arc<[AtomicU64]> = (0..workers).map(|_| AtomicU64::new(0)).collect();
        let running = Arc::new(AtomicUsize::new(0));
        // New threads inherit the creating thread's policy: busy workers
        // started from a SCHED_FIFO thread would be real-time spinners that
        // starve the machine. std cannot reset the policy without `unsafe`,
        // so such a call is refused instead.
        if let Ok((policy, priority)) = palanquin_rt::sys::current_scheduling()
            && workers > 0
            && matches!(
                policy,
                palanquin_rt::Policy::Fifo
                    | palanquin_rt::Policy::RoundRobin
                    | palanquin_rt::Policy::Unknown(_)
            )
        {
            return Err(std::io::Error::other(format!(
                "load workers would inherit {policy} {priority} from the calling thread and spin at \
                 real-time priority: start the load from a SCHED_OTHER thread"
            )));
        }
        // On an error below, dropping `load` stops and joins what started.
        let mut load = Load {
            stop: Arc::clone(&stop),
            chunks: Arc::clone(&chunks),
            threads: Vec::with_capacity(workers),
        };
        for i in 0..workers {
            let stop = Arc::clone(&stop);
            let chunks = Arc::clone(&chunks);
            let running = Arc::clone(&running);
            let thread = thread::Builder::new()
                .name(format!("load-{i}"))
                .spawn(move || {
                    let mut buf = vec![0u64; WORKING_SET_WORDS];
                    let mut state = seed.wrapping_add(i as u64);
                    running.fetch_add(1, Ordering::Release);
                    while !stop.load(Ordering::Relaxed) {
                        state = churn(&mut buf, state, STEPS_PER_CHUNK);
                        chunks[i].fetch_add(1, Ordering::Relaxed);
                    }
                    std::hint::black_box(&buf);
                })
                .map_err(|e| {
                    std::io::Error::other(format!(
                        "load worker {i} of {workers}: cannot start its thread: {e}"
                    ))
                })?;
            load.threads.push(thread);
        }
        // Measurements start only once every worker is on a CPU.
        while running.load(Ordering::Acquire) < workers {
            thread::sleep(std::time::Duration::from_micros(200));
        }
        Ok(load)
    }

    /// Number of workers.
    pub fn workers(&self) -> usize {
        self.threads.len()
    }

    /// Chunks of [`STEPS_PER_CHUNK`] steps each worker has completed so far
    /// (evidence that the load really runs).
    pub fn chunks_done(&self) -> Vec<u64> {
        self.chunks
            .iter()
            .map(|c| c.load(Ordering::Relaxed))
            .collect()
    }
}

impl Drop for Load {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn churn_is_deterministic_per_seed_and_differs_between_seeds() {
        let run = |seed| {
            let mut buf = vec![0u64; 256];
            let state = churn(&mut buf, seed, 10_000);
            (state, buf)
        };
        assert_eq!(run(3), run(3));
        assert_ne!(run(3).1, run(4).1);
        // It really writes the buffer.
        assert!(run(3).1.iter().filter(|w| **w != 0).count() > 200);
    }

    #[test]
    fn churn_on_an_empty_buffer_does_nothing() {
        assert_eq!(churn(&mut [], 9, 100), 9);
    }

    #[test]
    fn splitmix_matches_the_reference_sequence() {
        // First outputs of SplitMix64 seeded with 0 (reference implementation).
        let (s, a) = splitmix64(0);
        let (_, b) = splitmix64(s);
        assert_eq!(a, 0xe220_a839_7b1d_cdaf);
        assert_eq!(b, 0x6e78_9e6a_a1b9_65f4);
    }

    #[test]
    fn workers_run_until_dropped() {
        let load = Load::start(2).unwrap();
        assert_eq!(load.workers(), 2);
        // Wait (bounded by a generous iteration cap, not a clock) until both
        // have done some work.
        let mut polls = 0u32;
        while load.chunks_done().contains(&0) {
            polls += 1;
            assert!(
                polls < 100_000,
                "workers never ran: {:?}",
                load.chunks_done()
            );
            thread::sleep(std::time::Duration::from_micros(100));
        }
        let chunks = Arc::clone(&load.chunks);
        drop(load); // joins: returns only once every worker has stopped
        let after: Vec<u64> = chunks.iter().map(|c| c.load(Ordering::Relaxed)).collect();
        thread::sleep(std::time::Duration::from_millis(5));
        let later: Vec<u64> = chunks.iter().map(|c| c.load(Ordering::Relaxed)).collect();
        assert_eq!(after, later, "a worker kept running after drop");
    }

    #[test]
    fn starting_from_a_fifo_thread_is_refused() {
        let outcome = thread::spawn(|| {
            if palanquin_rt::sys::set_fifo(1).is_err() {
                return None; // not permitted here: nothing to check
            }
            Some(Load::start(1).map(|l| l.workers()))
        })
        .join()
        .unwrap();
        if let Some(result) = outcome {
            let err = result.unwrap_err().to_string();
            assert!(err.contains("SCHED_FIFO"), "{err}");
        }
    }

    #[test]
    fn zero_workers_is_a_valid_empty_load() {
        let load = Load::start(0).unwrap();
        assert_eq!(load.workers(), 0);
        assert!(load.chunks_done().is_empty());
    }
}
