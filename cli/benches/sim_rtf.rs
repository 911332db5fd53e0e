//! Real-time factor of `palanquin sim` on experiment 6 (three robots, the board): simulated
//! time over wall time, one core. Goal (issue 4): at least 2000x; measured on the build machine
//! 1130x. The plant alone, stepped the same way, takes about 470 ns of every simulated 1 ms
//! (plant's `world_step` bench), a cap near 2100x at the default 1 kHz physics rate.
//!
//! `cargo bench -p palanquin-cli --bench sim_rtf -- --warm-up-time 1 --measurement-time 10`

use criterion::{Criterion, criterion_group, criterion_main};
use palanquin_cli::{scenario, sim};
use std::path::PathBuf;

fn bench(c: &mut Criterion) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios/exp6.toml");
    let scn = scenario::load(&path).expect("exp6 scenario");
    let simulated = sim::run(&scn, 1, &mut |_| {})
        .expect("exp6 runs")
        .summary
        .duration_s;
    let mut g = c.benchmark_group("sim");
    g.sample_size(10);
    g.bench_function("exp6_whole_run", |b| {
        b.iter(|| sim::run(&scn, 1, &mut |_| {}).expect("exp6 runs"))
    });
    g.finish();
    // The real-time factor, from a few timed runs (criterion's own figure is the time per run).
    let t = std::time::Instant::now();
    let n = 5;
    for seed in 1..=n {
        sim::run(&scn, seed, &mut |_| {}).expect("exp6 runs");
    }
    let per_run = t.elapsed().as_secs_f64() / n as f64;
    println!(
        "exp6: {simulated:.1} s simulated in {:.1} ms of wall time: {:.0}x real time",
        per_run * 1e3,
        simulated / per_run
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
