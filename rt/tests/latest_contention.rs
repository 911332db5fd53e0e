//! `Latest<T>` under contention: no torn values, no backwards sequence, the
//! final value always arrives. Outcomes only, no timing.

use std::sync::mpsc;
use std::thread;

use palanquin_rt::{Control, LoopConfig, Publish, latest, spawn_loop};

/// Every field is derived from `a`; a torn read breaks the relation.
#[derive(Clone, Copy, Debug)]
struct Consistent {
    a: u64,
    b: u64,
    c: [u64; 6],
    d: u64,
}

impl Consistent {
    fn new(a: u64) -> Self {
        Self {
            a,
            b: a.wrapping_mul(0x9E37_79B9_7F4A_7C15),
            c: [
                !a,
                a ^ 0x5555,
                a.rotate_left(17),
                a.wrapping_add(7),
                a << 3,
                a >> 1,
            ],
            d: a.wrapping_mul(3).wrapping_add(1),
        }
    }

    fn is_consistent(&self) -> bool {
        let fresh = Consistent::new(self.a);
        self.b == fresh.b && self.c == fresh.c && self.d == fresh.d
    }
}

#[test]
fn no_torn_reads_and_no_backwards_sequence_under_contention() {
    const N: u64 = 200_000;
    let (mut writer, reader) = latest::<Consistent>();
    let readers: Vec<_> = (0..3)
        .map(|_| {
            let mut r = reader.clone();
            thread::spawn(move || {
                let (mut last_seq, mut reads, mut distinct) = (0u64, 0u64, 0u64);
                loop {
                    let Some(s) = r.latest() else {
                        thread::yield_now();
                        continue;
                    };
                    reads += 1;
                    assert!(s.value.is_consistent(), "torn read: {:?}", s.value);
                    assert_eq!(s.value.a, s.seq, "value belongs to another sequence number");
                    assert_eq!(s.stamp_ns, s.seq * 10);
                    assert!(s.seq >= last_seq, "went back from {last_seq} to {}", s.seq);
                    if s.seq > last_seq {
                        distinct += 1;
                    }
                    last_seq = s.seq;
                    if s.seq == N {
                        return (reads, distinct);
                    }
                }
            })
        })
        .collect();
    let mut deferred = 0u64;
    for i in 1..=N {
        match writer.publish(Consistent::new(i), i * 10) {
            Publish::Stored(seq) => assert_eq!(seq, i),
            Publish::Deferred(seq) => {
                assert_eq!(seq, i);
                deferred += 1;
            }
        }
    }
    while !writer.flush() {
        thread::yield_now();
    }
    for r in readers {
        let (reads, distinct) = r.join().unwrap();
        assert!(reads >= 1 && distinct >= 1);
    }
    println!("deferred publishes: {deferred} of {N}");
}

#[test]
fn a_loop_hands_its_latest_tick_to_another_thread() {
    let (mut writer, mut reader) = latest::<(u64, u64)>();
    let (tx, rx) = mpsc::channel();
    let handle = spawn_loop(LoopConfig::new("handoff", 1_000_000), move |t| {
        writer.publish((t.index, t.deadline_ns), t.woke_ns);
        if t.index == 30 {
            // The loop never blocks on the slot; make sure the last value lands.
            while !writer.flush() {
                std::hint::spin_loop();
            }
            let _ = tx.send(());
            Control::Stop
        } else {
            Control::Continue
        }
    })
    .unwrap();
    let mut last = 0;
    loop {
        if let Some(s) = reader.latest() {
            assert_eq!(s.seq, s.value.0 + 1);
            assert!(s.seq >= last);
            last = s.seq;
        }
        if rx.try_recv().is_ok() {
            break;
        }
        thread::yield_now();
    }
    handle.join().unwrap();
    let s = reader.latest().unwrap();
    assert_eq!(s.value.0, 30);
    assert_eq!(s.seq, 31);
}
