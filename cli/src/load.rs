//! CPU-bound load workers beside a team (`palanquin run --load N`), to measure control timing
//! under load: N threads that spin on arithmetic until dropped.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;

/// Running load workers; dropping stops and joins them.
pub struct Load {
    stop: Arc<AtomicBool>,
    workers: Vec<JoinHandle<u64>>,
}

impl Load {
    /// Starts `n` workers (none for 0).
    pub fn start(n: usize) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let workers = (0..n)
            .map(|k| {
                let stop = stop.clone();
                std::thread::Builder::new()
                    .name(format!("load-{k}"))
                    .spawn(move || {
                        // A xorshift chain the optimiser cannot remove (its result is returned).
                        let mut x = 0x9E37_79B9_7F4A_7C15u64 ^ k as u64;
                        while !stop.load(Ordering::Relaxed) {
                            for _ in 0..10_000 {
                                x ^= x << 13;
                                x ^= x >> 7;
                                x ^= x << 17;
                            }
                        }
                        x
                    })
                    .expect("a load worker thread starts")
            })
            .collect();
        Load { stop, workers }
    }

    /// Workers running.
    pub fn workers(&self) -> usize {
        self.workers.len()
    }
}

impl Drop for Load {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for w in self.workers.drain(..) {
            let _ = w.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn workers_start_and_stop() {
        let l = Load::start(2);
        assert_eq!(l.workers(), 2);
        drop(l);
        assert_eq!(Load::start(0).workers(), 0);
    }
}
