//! Prints the model's validation table: configured (closed form) against measured, on a
//! virtual clock, with the 5-sigma (batch-means) band used by the tests.
//!
//! Run: `cargo run --release -p palanquin-netsim --example validate_model`.

use palanquin_netsim::config::{DirectionConfig, Impairment};
use palanquin_netsim::dist::Shape;
use palanquin_netsim::model::{DirectionModel, DropReason, Outcome};

const MS: u64 = 1_000_000;

fn model(rules: &str, seed: u64) -> DirectionModel {
    let imp: Impairment = toml::from_str(rules).expect("valid rules");
    DirectionModel::new(
        &DirectionConfig {
            impairment: imp,
            timeline: vec![],
        },
        seed,
        "v",
        "a_to_b",
        0,
    )
    .expect("valid rules")
}

fn flags(rules: &str, seed: u64, n: usize, f: impl Fn(&Outcome) -> bool) -> Vec<bool> {
    let mut m = model(rules, seed);
    (0..n)
        .map(|i| f(&m.decide(i as u64 * MS, 100).outcome))
        .collect()
}

/// (rate, 5 sigma, mean run length, 5 sigma) with batch means over 100 batches.
fn runs(l: &[bool]) -> (f64, f64, f64, f64) {
    let k = 100;
    let size = l.len() / k;
    let (mut lb, mut bb) = (vec![], vec![]);
    for b in 0..k {
        let s = &l[b * size..(b + 1) * size];
        lb.push(s.iter().filter(|x| **x).count() as f64);
        bb.push(
            (0..s.len())
                .filter(|&i| s[i] && (i == 0 || !s[i - 1]))
                .count() as f64,
        );
    }
    let kf = k as f64;
    let rate = lb.iter().sum::<f64>() / (size * k) as f64;
    let se = (lb
        .iter()
        .map(|x| (x / size as f64 - rate).powi(2))
        .sum::<f64>()
        / (kf * (kf - 1.0)))
        .sqrt();
    let burst = lb.iter().sum::<f64>() / bb.iter().sum::<f64>();
    let mb = bb.iter().sum::<f64>() / kf;
    let bse = (lb
        .iter()
        .zip(&bb)
        .map(|(l, b)| (l - burst * b).powi(2))
        .sum::<f64>()
        / (kf * (kf - 1.0)))
        .sqrt()
        / mb;
    (rate, 5.0 * se, burst, 5.0 * bse)
}

fn row(what: &str, configured: f64, measured: f64, band: f64) {
    let ok = if (measured - configured).abs() <= band {
        "yes"
    } else {
        "NO"
    };
    println!("| {what} | {configured:.5} | {measured:.5} | {band:.5} | {ok} |");
}

fn lost(o: &Outcome) -> bool {
    matches!(o, Outcome::Dropped(DropReason::Loss))
}

fn stationary(t: &[[f64; 4]; 4]) -> [f64; 4] {
    let mut pi = [0.25; 4];
    for _ in 0..20_000 {
        let mut next = [0.0; 4];
        for i in 0..4 {
            for j in 0..4 {
                next[j] += pi[i] * t[i][j];
            }
        }
        pi = next;
    }
    pi
}

fn main() {
    let n = 1_000_000;
    println!("## Model validation: configured (closed form) vs measured, n = {n} per row\n");
    println!("| quantity | configured | measured | 5 sigma | within |");
    println!("|---|---|---|---|---|");

    let (r, b, _, _) = runs(&flags("loss = { model = 'random', p = 0.1 }", 1, n, lost));
    row("random p=0.1: loss rate", 0.1, r, b);
    let (r, rb, m, mb) = runs(&flags(
        "loss = { model = 'random', p = 0.1, correlation = 0.6 }",
        2,
        n,
        lost,
    ));
    row("random p=0.1 C=0.6: loss rate", 0.1, r, rb);
    row("random p=0.1 C=0.6: mean burst", 1.0 / (0.4 * 0.9), m, mb);

    let (p, rr, lb, lg) = (0.05, 0.3, 0.8, 0.02);
    let l = flags(
        "loss = { model = 'gemodel', p = 0.05, r = 0.3, one_minus_h = 0.8, one_minus_k = 0.02 }",
        3,
        n,
        lost,
    );
    let (r, rb, m, mb) = runs(&l);
    let pi = [rr / (p + rr), p / (p + rr)];
    let loss = [lg, lb];
    let t = [[1.0 - p, p], [rr, 1.0 - rr]];
    let rate = pi[0] * lg + pi[1] * lb;
    let start: f64 = (0..2)
        .flat_map(|i| (0..2).map(move |j| (i, j)))
        .map(|(i, j)| pi[i] * (1.0 - loss[i]) * t[i][j] * loss[j])
        .sum();
    row("gemodel p=.05 r=.3 1-h=.8 1-k=.02: loss rate", rate, r, rb);
    row("gemodel ...: mean burst", rate / start, m, mb);

    let (r, rb, m, mb) = runs(&flags(
        "loss = { model = 'gemodel', p = 0.02, r = 0.25 }",
        4,
        n,
        lost,
    ));
    row(
        "simple Gilbert p=.02 r=.25: loss rate p/(p+r)",
        0.02 / 0.27,
        r,
        rb,
    );
    row("simple Gilbert: mean burst 1/r", 4.0, m, mb);

    let (p13, p31, p32, p23, p14) = (0.02, 0.3, 0.4, 0.5, 0.01);
    let l = flags(
        "loss = { model = 'state', p13 = 0.02, p31 = 0.3, p32 = 0.4, p23 = 0.5, p14 = 0.01 }",
        6,
        n,
        lost,
    );
    let (r, rb, m, mb) = runs(&l);
    let t = [
        [1.0 - p13 - p14, 0.0, p13, p14],
        [0.0, 1.0 - p23, p23, 0.0],
        [p31, p32, 1.0 - p31 - p32, 0.0],
        [1.0, 0.0, 0.0, 0.0],
    ];
    let pi = stationary(&t);
    let rate = pi[2] + pi[3];
    let start: f64 = (0..2).map(|i| pi[i] * (t[i][2] + t[i][3])).sum();
    row(
        "4-state p13=.02 p31=.3 p32=.4 p23=.5 p14=.01: loss rate",
        rate,
        r,
        rb,
    );
    row("4-state: mean burst", rate / start, m, mb);

    let two = flags(
        "duplicate = { p = 0.2 }\nloss = { model = 'random', p = 0.1 }",
        9,
        n,
        |o| matches!(o, Outcome::Deliver(c) if c.len() == 2),
    );
    let (r, rb, _, _) = runs(&two);
    row("duplicate d=.2 with loss L=.1: d(1-L)", 0.18, r, rb);

    for (gap, p) in [(1u32, 0.25f64), (5, 0.25)] {
        let rules = format!("delay = {{ time_ms = 10.0 }}\nreorder = {{ p = {p}, gap = {gap} }}");
        let f = flags(
            &rules,
            10,
            n,
            |o| matches!(o, Outcome::Deliver(c) if c[0].reordered),
        );
        let (r, rb, _, _) = runs(&f);
        row(
            &format!("reorder p={p} gap={gap}: 1/((gap-1)+1/p)"),
            1.0 / ((gap - 1) as f64 + 1.0 / p),
            r,
            rb,
        );
    }

    println!("\n### Delay: 50 ms +- 10 ms, n = 200000; KS distance against the configured CDF\n");
    println!(
        "| distribution | correlation | configured p50 (ms) | measured p50 | configured p99 | measured p99 | KS D | lag-1 corr |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for (name, shape) in [
        ("uniform", Shape::Uniform),
        ("normal", Shape::Normal),
        ("pareto", Shape::Pareto),
        ("paretonormal", Shape::ParetoNormal),
    ] {
        for corr in [0.0, 0.75] {
            let mut m = model(
                &format!(
                    "delay = {{ time_ms = 50.0, jitter_ms = 10.0, correlation = {corr}, distribution = '{name}' }}"
                ),
                7,
            );
            let mut d: Vec<f64> = (0..200_000u64)
                .map(|i| match m.decide(i * MS, 10).outcome {
                    Outcome::Deliver(c) => (c[0].release_ns - i * MS) as f64 / 1e6,
                    Outcome::Dropped(_) => f64::NAN,
                })
                .collect();
            let mean = d.iter().sum::<f64>() / d.len() as f64;
            let var = d.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / d.len() as f64;
            let lag1 = d
                .windows(2)
                .map(|w| (w[0] - mean) * (w[1] - mean))
                .sum::<f64>()
                / (d.len() - 1) as f64
                / var;
            d.sort_by(f64::total_cmp);
            let nf = d.len() as f64;
            // KS distance with ties (pareto's clipped tail is an atom): compare the
            // empirical CDF just below and at each distinct value.
            let mut ks: f64 = 0.0;
            let mut i = 0;
            while i < d.len() {
                let mut j = i;
                while j < d.len() && d[j] == d[i] {
                    j += 1;
                }
                // + half the 1 ns output rounding, so pareto's clip atom is not split.
                let x = (d[i] - 50.0) / 10.0 + 5e-8;
                ks = ks
                    .max((shape.cdf(x) - j as f64 / nf).abs())
                    .max((shape.cdf(x - 1e-7) - i as f64 / nf).abs());
                i = j;
            }
            let q = |p: f64| 50.0 + 10.0 * shape.quantile(p);
            println!(
                "| {name} | {corr} | {:.3} | {:.3} | {:.3} | {:.3} | {ks:.4} | {lag1:.3} |",
                q(0.5),
                d[(nf * 0.5) as usize],
                q(0.99),
                d[(nf * 0.99) as usize]
            );
        }
    }

    println!("\n### Rate limiter: 1000 B + 25 B overhead every 1 ms into 1 Mbit/s\n");
    let mut m = model(
        "rate = { bits_per_s = 1e6, packet_overhead_bytes = 25 }\nlimit = 100000",
        12,
    );
    let rel: Vec<u64> = (0..1000u64)
        .filter_map(|i| match m.decide(i * MS, 1000).outcome {
            Outcome::Deliver(c) => Some(c[0].release_ns),
            Outcome::Dropped(_) => None,
        })
        .collect();
    let gaps: Vec<u64> = rel.windows(2).map(|w| w[1] - w[0]).collect();
    println!(
        "configured inter-departure {:.3} ms; measured min {:.3} ms, max {:.3} ms over {} gaps",
        1025.0 * 8.0 / 1e6 * 1e3,
        *gaps.iter().min().unwrap_or(&0) as f64 / 1e6,
        *gaps.iter().max().unwrap_or(&0) as f64 / 1e6,
        gaps.len()
    );
}
