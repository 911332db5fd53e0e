//! `encode` does not allocate, and neither do `decode` nor `Verifier::verify` once the
//! verifier exists: checked with a counting global allocator.
//!
//! The allocator needs `unsafe impl GlobalAlloc`; it only counts and delegates to `System`.
//! Only allocations made by the test's own thread while counting is switched on are counted,
//! so the test harness's threads cannot disturb the result.
#![allow(unsafe_code)]

use palanquin_proto::*;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

// SAFETY: forwards every call unchanged to the system allocator; the counters are
// const-initialised thread-locals, which do not allocate.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.with(Cell::get) {
            COUNT.with(|c| c.set(c.get() + 1));
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

fn allocations(f: impl FnOnce()) -> u64 {
    COUNT.with(|c| c.set(0));
    COUNTING.with(|c| c.set(true));
    f();
    COUNTING.with(|c| c.set(false));
    COUNT.with(Cell::get)
}

#[test]
fn encode_decode_and_verify_do_not_allocate() {
    let key = TeamKey::from_bytes([4; 32]);
    let messages: Vec<Message> = Kind::ALL.iter().map(|&k| sizes::largest(k)).collect();
    let mut cfg = VerifierConfig::new(1, 9, &[2]);
    cfg.max_age_ns = None;
    let mut verifier = Verifier::new(key.clone(), &cfg).unwrap();
    let mut sealer = Sealer::new(key.clone(), 1, 2, 1);
    let mut buf = [0u8; MAX_DATAGRAM];
    // Sanity: the counter does see allocations.
    assert!(allocations(|| drop(std::hint::black_box(vec![1u8; 64]))) >= 1);
    for (i, msg) in messages.iter().enumerate() {
        let mut n = 0;
        let a = allocations(|| n = sealer.seal(i as u64, 0, msg, &mut buf).unwrap());
        assert_eq!(a, 0, "encode of {:?} allocated", msg.kind());
        let a = allocations(|| {
            decode(&buf[..n], &key).unwrap();
        });
        assert_eq!(a, 0, "decode of {:?} allocated", msg.kind());
        let a = allocations(|| {
            verifier.verify(i as u64 + 1_000, &buf[..n]).unwrap();
        });
        assert_eq!(a, 0, "verify of {:?} allocated", msg.kind());
    }
}
