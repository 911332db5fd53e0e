//! Costs the loop thread pays per tick and per publication, and the cost of
//! the latest-value handoff. Run:
//! `cargo bench -p palanquin-rt --bench overhead -- --warm-up-time 1 --measurement-time 3`

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use palanquin_rt::{LoopStats, TickSample, latest, monotonic_now_ns};

fn sample(i: u64) -> TickSample {
    TickSample {
        wake_latency_ns: 20_000 + (i * 7919) % 80_000,
        compute_ns: 500 + (i * 104_729) % 5_000,
        missed: u64::from(i.is_multiple_of(1_000)),
        woke_ns: i * 1_000_000,
    }
}

fn overhead(c: &mut Criterion) {
    c.bench_function("clock_gettime(CLOCK_MONOTONIC)", |b| {
        b.iter(|| black_box(monotonic_now_ns()))
    });

    let mut stats = LoopStats::new("bench", 1_000_000);
    let mut i = 0u64;
    c.bench_function("LoopStats::record (per tick)", |b| {
        b.iter(|| {
            i += 1;
            stats.record(black_box(sample(i)));
        })
    });

    // What the loop does every stats interval: replay its buffered samples.
    let mut shared = LoopStats::new("bench", 1_000_000);
    let buffered: Vec<_> = (0..100).map(sample).collect();
    c.bench_function("publish: 100 buffered ticks", |b| {
        b.iter(|| {
            for s in &buffered {
                shared.record(*s);
            }
        })
    });

    // Only when readers held the slot long enough to fill the buffer.
    let mut delta = LoopStats::new("bench", 1_000_000);
    c.bench_function("overflow fold: merge 100 ticks + reset", |b| {
        b.iter(|| {
            for k in 0..100 {
                delta.record(sample(k));
            }
            shared.merge(&delta);
            delta.reset();
        })
    });

    c.bench_function("LoopHandle::stats snapshot (clone)", |b| {
        b.iter(|| black_box(shared.clone()))
    });

    let (mut w, mut r) = latest::<[f64; 8]>();
    let mut v = [0.0f64; 8];
    c.bench_function("Latest::publish [f64; 8]", |b| {
        b.iter(|| {
            v[0] += 1.0;
            black_box(w.publish(v, 0));
        })
    });
    c.bench_function("Latest::latest [f64; 8]", |b| {
        b.iter(|| black_box(r.latest()))
    });
}

criterion_group!(benches, overhead);
criterion_main!(benches);
