//! Cost of one impairment decision and of a submit + poll round through a `Pipe`, for
//! simulator budgets. Run:
//! `cargo bench -p palanquin-netsim --bench model -- --warm-up-time 1 --measurement-time 3`.

use criterion::{Criterion, criterion_group, criterion_main};
use palanquin_netsim::config::{DirectionConfig, Impairment};
use palanquin_netsim::model::DirectionModel;
use palanquin_netsim::pipe::Pipe;
use std::hint::black_box;

const WIFI: &str = "delay = { time_ms = 3.0, jitter_ms = 1.5, correlation = 0.3, distribution = 'normal' }\n\
                    loss = { model = 'gemodel', p = 0.01, r = 0.3, one_minus_h = 0.7, one_minus_k = 0.001 }\n\
                    duplicate = { p = 0.002 }\ncorrupt = { p = 0.001 }\n";

fn cfg(rules: &str) -> DirectionConfig {
    let imp: Impairment = toml::from_str(rules).expect("valid bench rules");
    DirectionConfig {
        impairment: imp,
        timeline: vec![],
    }
}

fn bench(c: &mut Criterion) {
    for (name, rules) in [
        ("none", ""),
        ("wifi", WIFI),
        (
            "pareto_rate",
            "delay = { time_ms = 5.0, jitter_ms = 2.0, correlation = 0.5, distribution = 'pareto' }\nrate = { bits_per_s = 1e9 }\n",
        ),
    ] {
        let mut m = DirectionModel::new(&cfg(rules), 1, "bench", "a_to_b", 0).expect("valid");
        let mut now = 0u64;
        c.bench_function(&format!("decide/{name}"), |b| {
            b.iter(|| {
                now += 1_000_000;
                black_box(m.decide(now, 200))
            })
        });
    }
    let mut p: Pipe<u32> = Pipe::new(&cfg(WIFI), 1, "bench", "a_to_b", 0).expect("valid");
    let payload = vec![0u8; 200];
    let mut now = 0u64;
    c.bench_function("pipe_submit_poll/wifi", |b| {
        b.iter(|| {
            now += 1_000_000;
            p.submit(now, payload.clone(), 1);
            while let Some(d) = p.poll(now) {
                black_box(d);
            }
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
