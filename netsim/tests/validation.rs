//! Statistical validation of the impairment model on a virtual clock.
//!
//! Every bound is 5 standard errors (batch means for correlated sequences), or exact where
//! the model is deterministic. Reference values are computed here, independently of the
//! model's code: closed forms, or the stationary distribution of the model's Markov chain.

use palanquin_netsim::config::{DirectionConfig, Impairment};
use palanquin_netsim::model::{DirectionModel, DropReason, Outcome};
use palanquin_netsim::{Network, NetworkConfig, Pipe};

const MS: u64 = 1_000_000;

fn imp(toml_text: &str) -> Impairment {
    toml::from_str(toml_text).unwrap_or_else(|e| panic!("bad test rules: {e}"))
}

fn model(rules: &str, seed: u64) -> DirectionModel {
    let cfg = DirectionConfig {
        impairment: imp(rules),
        timeline: vec![],
    };
    DirectionModel::new(&cfg, seed, "test", "a_to_b", 0).expect("valid rules")
}

/// Loss indicators for `n` packets one millisecond apart.
fn losses(rules: &str, seed: u64, n: usize) -> Vec<bool> {
    let mut m = model(rules, seed);
    (0..n)
        .map(|i| {
            matches!(
                m.decide(i as u64 * MS, 100).outcome,
                Outcome::Dropped(DropReason::Loss)
            )
        })
        .collect()
}

/// Loss rate and mean burst length, each with a batch-means standard error.
struct BurstStats {
    rate: f64,
    rate_se: f64,
    burst: f64,
    burst_se: f64,
}

fn burst_stats(l: &[bool], batches: usize) -> BurstStats {
    let size = l.len() / batches;
    let (mut lb, mut bb) = (Vec::new(), Vec::new());
    for b in 0..batches {
        let s = &l[b * size..(b + 1) * size];
        let losses = s.iter().filter(|x| **x).count() as f64;
        let starts = (0..s.len())
            .filter(|&i| s[i] && (i == 0 || !s[i - 1]))
            .count() as f64;
        lb.push(losses);
        bb.push(starts);
    }
    let k = batches as f64;
    let n = (size * batches) as f64;
    let rate = lb.iter().sum::<f64>() / n;
    let rates: Vec<f64> = lb.iter().map(|x| x / size as f64).collect();
    let rate_se = (rates.iter().map(|r| (r - rate).powi(2)).sum::<f64>() / (k * (k - 1.0))).sqrt();
    let burst = lb.iter().sum::<f64>() / bb.iter().sum::<f64>();
    let mean_b = bb.iter().sum::<f64>() / k;
    let resid: f64 = lb
        .iter()
        .zip(&bb)
        .map(|(l, b)| (l - burst * b).powi(2))
        .sum();
    let burst_se = (resid / (k * (k - 1.0))).sqrt() / mean_b;
    BurstStats {
        rate,
        rate_se,
        burst,
        burst_se,
    }
}

fn assert_within(what: &str, measured: f64, expected: f64, se: f64) {
    let tol = 5.0 * se.max(1e-12);
    assert!(
        (measured - expected).abs() <= tol,
        "{what}: measured {measured:.6}, expected {expected:.6}, 5 sigma = {tol:.6}"
    );
}

/// Stationary distribution of a row-stochastic matrix by power iteration.
fn stationary(t: &[Vec<f64>]) -> Vec<f64> {
    let n = t.len();
    let mut pi = vec![1.0 / n as f64; n];
    for _ in 0..20_000 {
        let mut next = vec![0.0; n];
        for i in 0..n {
            for j in 0..n {
                next[j] += pi[i] * t[i][j];
            }
        }
        pi = next;
    }
    pi
}

#[test]
fn bernoulli_loss_rate() {
    let l = losses("loss = { model = 'random', p = 0.1 }", 1, 200_000);
    let s = burst_stats(&l, 100);
    assert_within("loss rate", s.rate, 0.1, (0.1f64 * 0.9 / 200_000.0).sqrt());
    assert_within("mean burst", s.burst, 1.0 / 0.9, s.burst_se);
}

#[test]
fn correlated_loss_keeps_rate_and_lengthens_bursts() {
    let (p, c) = (0.1, 0.6);
    let l = losses(
        "loss = { model = 'random', p = 0.1, correlation = 0.6 }",
        2,
        300_000,
    );
    let s = burst_stats(&l, 100);
    assert_within("loss rate", s.rate, p, s.rate_se);
    // P(L|L) = c + (1 - c) p, so bursts are geometric with mean 1 / (1 - P(L|L)).
    assert_within(
        "mean burst",
        s.burst,
        1.0 / ((1.0 - c) * (1.0 - p)),
        s.burst_se,
    );
}

#[test]
fn gilbert_elliott_matches_closed_form() {
    let (p, r, lb, lg) = (0.05, 0.3, 0.8, 0.02);
    let rules =
        "loss = { model = 'gemodel', p = 0.05, r = 0.3, one_minus_h = 0.8, one_minus_k = 0.02 }";
    let l = losses(rules, 3, 400_000);
    let s = burst_stats(&l, 100);
    // Hidden chain: state at arrival decides the loss. pi_B = p / (p + r).
    let pi_b = p / (p + r);
    let pi = [1.0 - pi_b, pi_b];
    let loss = [lg, lb];
    let t = [[1.0 - p, p], [r, 1.0 - r]];
    let rate = pi[0] * lg + pi[1] * lb;
    let mut run_start = 0.0;
    for i in 0..2 {
        for j in 0..2 {
            run_start += pi[i] * (1.0 - loss[i]) * t[i][j] * loss[j];
        }
    }
    assert_within("GE loss rate", s.rate, rate, s.rate_se);
    assert_within("GE mean burst", s.burst, rate / run_start, s.burst_se);
}

#[test]
fn simple_gilbert_burst_is_one_over_r() {
    // 1-h = 1, 1-k = 0 (netem's defaults): every Bad packet is lost, bursts last 1/r.
    let l = losses(
        "loss = { model = 'gemodel', p = 0.02, r = 0.25 }",
        4,
        300_000,
    );
    let s = burst_stats(&l, 100);
    assert_within("loss rate", s.rate, 0.02 / 0.27, s.rate_se);
    assert_within("mean burst", s.burst, 4.0, s.burst_se);
    // Only p given: netem's defaults make it Bernoulli(p).
    let l = losses("loss = { model = 'gemodel', p = 0.07 }", 5, 200_000);
    let s = burst_stats(&l, 100);
    assert_within("bernoulli special case", s.rate, 0.07, s.rate_se);
}

#[test]
fn four_state_matches_stationary_chain() {
    let (p13, p31, p32, p23, p14) = (0.02, 0.3, 0.4, 0.5, 0.01);
    let rules =
        "loss = { model = 'state', p13 = 0.02, p31 = 0.3, p32 = 0.4, p23 = 0.5, p14 = 0.01 }";
    let l = losses(rules, 6, 400_000);
    let s = burst_stats(&l, 100);
    // States 1..4 as indices 0..3: 1 gap-delivered, 2 burst-delivered, 3 burst-lost, 4 isolated.
    let t = vec![
        vec![1.0 - p13 - p14, 0.0, p13, p14],
        vec![0.0, 1.0 - p23, p23, 0.0],
        vec![p31, p32, 1.0 - p31 - p32, 0.0],
        vec![1.0, 0.0, 0.0, 0.0],
    ];
    let pi = stationary(&t);
    let rate = pi[2] + pi[3];
    let run_start: f64 = (0..2).map(|i| pi[i] * (t[i][2] + t[i][3])).sum();
    assert_within("4-state loss rate", s.rate, rate, s.rate_se);
    assert_within("4-state mean burst", s.burst, rate / run_start, s.burst_se);
}

// --- delay distributions: Kolmogorov-Smirnov against independently written CDFs ----------

fn phi(x: f64) -> f64 {
    0.5 * libm::erfc(-x / std::f64::consts::SQRT_2)
}

fn pareto_q(u: f64) -> f64 {
    (4.0 / 3.0 * ((1.0 - u).powf(-1.0 / 3.0) - 1.5)).min(32767.0 / 8192.0)
}

fn phi_inv(p: f64) -> f64 {
    let (mut lo, mut hi) = (-40.0, 40.0);
    for _ in 0..90 {
        let mid = 0.5 * (lo + hi);
        if phi(mid) < p { lo = mid } else { hi = mid }
    }
    0.5 * (lo + hi)
}

fn reference_cdf(dist: &str, x: f64) -> f64 {
    match dist {
        "uniform" => ((x + 1.0) / 2.0).clamp(0.0, 1.0),
        "normal" => phi(x),
        "pareto" => {
            if x >= 32767.0 / 8192.0 {
                return 1.0;
            }
            let y = 0.75 * x + 1.5;
            if y <= 1.0 { 0.0 } else { 1.0 - y.powi(-3) }
        }
        "paretonormal" => {
            if x >= 32767.0 / 8192.0 {
                return 1.0;
            }
            // netem's construction: the same quantile of both tables, mixed 1:3. The grid of
            // that quantile function is built once; F is read off it by interpolation.
            static GRID: std::sync::OnceLock<Vec<f64>> = std::sync::OnceLock::new();
            const M: usize = 200_000;
            let grid = GRID.get_or_init(|| {
                (0..=M)
                    .map(|i| {
                        let u = (i as f64 / M as f64).clamp(1e-12, 1.0 - 1e-12);
                        (phi_inv(u) + 3.0 * pareto_q(u)) / 4.0
                    })
                    .collect()
            });
            let k = grid.partition_point(|q| *q <= x);
            if k == 0 {
                return 0.0;
            }
            if k > M {
                return 1.0;
            }
            let (q0, q1) = (grid[k - 1], grid[k]);
            let frac = if q1 > q0 { (x - q0) / (q1 - q0) } else { 0.0 };
            ((k - 1) as f64 + frac) / M as f64
        }
        // Custom table used below: five equally likely values.
        "custom" => {
            [-2.0, -0.5, 0.0, 1.0, 3.0]
                .iter()
                .filter(|v| **v <= x)
                .count() as f64
                / 5.0
        }
        other => panic!("no reference for {other}"),
    }
}

fn delays_ms(rules: &str, seed: u64, n: usize) -> Vec<f64> {
    let mut m = model(rules, seed);
    (0..n)
        .map(|i| {
            let now = i as u64 * MS;
            match m.decide(now, 100).outcome {
                Outcome::Deliver(c) => (c[0].release_ns - now) as f64 / MS as f64,
                Outcome::Dropped(r) => panic!("unexpected drop {r:?}"),
            }
        })
        .collect()
}

fn ks_distance(samples: &mut [f64], cdf: impl Fn(f64) -> f64) -> f64 {
    samples.sort_by(f64::total_cmp);
    let n = samples.len() as f64;
    let mut d: f64 = 0.0;
    let mut i = 0;
    while i < samples.len() {
        let x = samples[i];
        let mut j = i;
        while j < samples.len() && samples[j] == x {
            j += 1;
        }
        let f = cdf(x);
        // One output quantum (1 ns, in ms) below the value: the CDF just left of an atom.
        let below = cdf(x - 1e-6);
        d = d
            .max((j as f64 / n - f).abs())
            .max((below - i as f64 / n).abs());
        i = j;
    }
    d
}

fn lag1(x: &[f64]) -> f64 {
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    x.windows(2)
        .map(|w| (w[0] - mean) * (w[1] - mean))
        .sum::<f64>()
        / (n - 1.0)
        / var
}

#[test]
fn delay_distributions_pass_ks_with_and_without_correlation() {
    let n = 20_000;
    for dist in ["uniform", "normal", "pareto", "paretonormal", "custom"] {
        for corr in [0.0, 0.75] {
            let table = if dist == "custom" {
                ", table = [3.0, -2.0, 0.0, 1.0, -0.5]"
            } else {
                ""
            };
            let rules = format!(
                "delay = {{ time_ms = 50.0, jitter_ms = 10.0, correlation = {corr}, \
                 distribution = '{dist}'{table} }}"
            );
            let mut d = delays_ms(&rules, 7, n);
            let r1 = lag1(&d);
            // + half the 1 ns rounding of delays, so pareto's clip atom is compared whole.
            let dist_ks = ks_distance(&mut d, |x| reference_cdf(dist, (x - 50.0) / 10.0 + 5e-8));
            // KS critical value at alpha = 1e-6 is 2.69 / sqrt(n); AR(1) dependence with
            // rho = 0.75 inflates the variance of the empirical CDF by at most
            // (1 + rho) / (1 - rho) = 7, so the bound widens by sqrt(7).
            let crit = 2.69 / (n as f64).sqrt() * if corr > 0.0 { 7f64.sqrt() } else { 1.0 };
            assert!(
                dist_ks < crit,
                "{dist} corr={corr}: KS D = {dist_ks:.4} >= {crit:.4}"
            );
            if corr > 0.0 {
                assert!(r1 > 0.4, "{dist}: correlation not applied, lag-1 = {r1:.3}");
            } else {
                assert!(
                    r1.abs() < 5.0 / (n as f64).sqrt(),
                    "{dist}: lag-1 = {r1:.3} without correlation"
                );
            }
        }
    }
}

#[test]
fn normal_delay_correlation_is_the_configured_one() {
    let d = delays_ms(
        "delay = { time_ms = 100.0, jitter_ms = 5.0, correlation = 0.8, distribution = 'normal' }",
        8,
        50_000,
    );
    // For a Gaussian AR(1), the sample lag-1 correlation has sd ~ (1 - rho^2) / sqrt(n).
    assert_within("lag-1", lag1(&d), 0.8, (1.0 - 0.64) / (50_000f64).sqrt());
    let mean = d.iter().sum::<f64>() / d.len() as f64;
    // Variance of the mean of AR(1): sigma^2 (1 + rho) / ((1 - rho) n).
    assert_within("mean", mean, 100.0, 5.0 * (9.0f64 / 50_000.0).sqrt());
}

#[test]
fn duplicates_appear_at_d_times_one_minus_l() {
    let (d, l) = (0.2, 0.1);
    let mut m = model(
        "duplicate = { p = 0.2 }\nloss = { model = 'random', p = 0.1 }",
        9,
    );
    let n = 200_000;
    let (mut two, mut none) = (0usize, 0usize);
    for i in 0..n {
        match m.decide(i as u64 * MS, 64).outcome {
            Outcome::Deliver(c) if c.len() == 2 => two += 1,
            Outcome::Deliver(_) => {}
            Outcome::Dropped(_) => none += 1,
        }
    }
    let nf = n as f64;
    let pd = d * (1.0 - l);
    assert_within(
        "duplicate rate",
        two as f64 / nf,
        pd,
        (pd * (1.0 - pd) / nf).sqrt(),
    );
    let pl = l * (1.0 - d);
    assert_within(
        "drop rate",
        none as f64 / nf,
        pl,
        (pl * (1.0 - pl) / nf).sqrt(),
    );
    assert_eq!(m.counters().duplicated, two as u64);
}

#[test]
fn reorder_rate_follows_netem_gap_semantics() {
    for (gap, p) in [(1u32, 0.25f64), (5, 0.25), (3, 0.5)] {
        let rules = format!("delay = {{ time_ms = 10.0 }}\nreorder = {{ p = {p}, gap = {gap} }}");
        let mut m = model(&rules, 10);
        let n = 200_000;
        let flags: Vec<bool> = (0..n)
            .map(|i| match m.decide(i as u64 * MS, 64).outcome {
                Outcome::Deliver(c) => c[0].reordered,
                Outcome::Dropped(_) => panic!("no loss configured"),
            })
            .collect();
        // Renewal cycle: gap - 1 delayed packets, then geometric(p) trials.
        let expected = 1.0 / ((gap - 1) as f64 + 1.0 / p);
        let s = burst_stats(&flags, 100);
        assert_within(
            &format!("reorder rate gap={gap}"),
            s.rate,
            expected,
            s.rate_se,
        );
        // After a reordered packet, the next gap - 1 are never reordered.
        for w in flags.windows(gap as usize) {
            if w[0] {
                assert!(w[1..].iter().all(|x| !x), "gap {gap} violated");
            }
        }
    }
}

#[test]
fn reordered_packets_overtake_delayed_ones() {
    let cfg = DirectionConfig {
        impairment: imp("delay = { time_ms = 10.0 }\nreorder = { p = 0.3 }"),
        timeline: vec![],
    };
    let mut pipe: Pipe<u64> = Pipe::new(&cfg, 11, "t", "a_to_b", 0).unwrap();
    let mut out = Vec::new();
    for i in 0..2_000u64 {
        pipe.submit(i * MS, i.to_le_bytes().to_vec(), i);
        while let Some(d) = pipe.poll(i * MS) {
            out.push(d.tag);
        }
    }
    while let Some(d) = pipe.poll(u64::MAX) {
        out.push(d.tag);
    }
    assert_eq!(out.len(), 2_000);
    let inversions = out.windows(2).filter(|w| w[1] < w[0]).count();
    assert!(inversions > 300, "only {inversions} inversions");
}

#[test]
fn rate_limiter_spaces_departures_exactly() {
    // 1000-byte packets every 1 ms into a 1 Mbit/s link with 25 bytes overhead.
    let mut m = model(
        "rate = { bits_per_s = 1e6, packet_overhead_bytes = 25 }\nlimit = 100000",
        12,
    );
    let tx = (1025.0 * 8.0 / 1e6 * 1e9) as u64;
    let mut last = None;
    for i in 0..500u64 {
        let Outcome::Deliver(c) = m.decide(i * MS, 1000).outcome else {
            panic!("dropped")
        };
        if let Some(prev) = last {
            assert_eq!(c[0].release_ns - prev, tx, "packet {i}");
        } else {
            assert_eq!(c[0].release_ns, tx);
        }
        last = Some(c[0].release_ns);
    }
    // ATM-like cells: ceil(1025 / 48) = 22 cells of 48 + 5 bytes.
    let mut m = model(
        "rate = { bits_per_s = 1e6, packet_overhead_bytes = 25, cell_size_bytes = 48, cell_overhead_bytes = 5 }",
        13,
    );
    let a = m.decide(0, 1000);
    let b = m.decide(0, 1000);
    let (Outcome::Deliver(a), Outcome::Deliver(b)) = (a.outcome, b.outcome) else {
        panic!()
    };
    assert_eq!(
        b[0].release_ns - a[0].release_ns,
        (22.0 * 53.0 * 8.0 / 1e6 * 1e9) as u64
    );
    // Slower arrivals than the link: each packet leaves one tx time after it arrives.
    let mut m = model("rate = { bits_per_s = 8e6 }", 14);
    for i in 0..100u64 {
        let Outcome::Deliver(c) = m.decide(i * 10 * MS, 1000).outcome else {
            panic!()
        };
        assert_eq!(c[0].release_ns, i * 10 * MS + MS);
    }
}

#[test]
fn queue_limit_drops_when_full_and_never_exceeds() {
    let mut m = model("rate = { bits_per_s = 1e6 }\nlimit = 10", 15);
    let mut dropped = 0;
    for i in 0..1_000u64 {
        match m.decide(i * MS, 1000).outcome {
            Outcome::Dropped(DropReason::QueueFull) => dropped += 1,
            Outcome::Dropped(r) => panic!("{r:?}"),
            Outcome::Deliver(_) => {}
        }
        assert!(m.in_flight() <= 10);
    }
    // The link drains one 8 ms packet per 8 arrivals: about 7 of 8 are dropped.
    assert!(dropped > 800 && dropped < 900, "dropped {dropped}");
    assert_eq!(m.counters().dropped_queue, dropped);
}

fn timeline_model(toml_text: &str) -> DirectionModel {
    let cfg: DirectionConfig = toml::from_str(toml_text).unwrap();
    DirectionModel::new(&cfg, 16, "t", "a_to_b", 0).unwrap()
}

#[test]
fn partition_delivers_nothing_sent_inside_its_window() {
    let mut m = timeline_model(
        "[impairment]\ndelay = { time_ms = 50.0 }\n[[timeline]]\nat_s = 10.0\nduration_s = 2.0\npartition = true\n",
    );
    for i in 0..20_000u64 {
        let now = i * MS;
        let inside = (10_000 * MS..12_000 * MS).contains(&now);
        match m.decide(now, 64).outcome {
            Outcome::Dropped(DropReason::Partition) => assert!(inside, "dropped at {now}"),
            Outcome::Deliver(c) => {
                assert!(!inside, "delivered at {now}");
                assert_eq!(c[0].release_ns, now + 50 * MS);
            }
            Outcome::Dropped(r) => panic!("{r:?}"),
        }
    }
    assert_eq!(m.counters().dropped_partition, 2_000);
}

#[test]
fn delay_step_and_loss_ramp() {
    let mut m = timeline_model(
        "[impairment]\ndelay = { time_ms = 5.0 }\n\
         [[timeline]]\nat_s = 1.0\nduration_s = 1.0\nimpairment = { delay = { time_ms = 80.0 } }\n\
         [[timeline]]\nat_s = 10.0\nduration_s = 100.0\nloss_ramp = { from = 0.0, to = 0.5 }\n",
    );
    let mut lost_first = 0;
    let mut lost_last = 0;
    for i in 0..120_000u64 {
        let now = i * MS;
        let d = m.decide(now, 64);
        match d.outcome {
            Outcome::Deliver(c) => {
                let delay = c[0].release_ns - now;
                let expect = if (1_000..2_000).contains(&i) {
                    80 * MS
                } else {
                    5 * MS
                };
                assert_eq!(delay, expect, "at {i} ms");
            }
            Outcome::Dropped(_) => {
                assert!(
                    (10_000..110_000).contains(&i),
                    "loss outside the ramp at {i} ms"
                );
                if i < 20_000 {
                    lost_first += 1;
                } else if i >= 100_000 {
                    lost_last += 1;
                }
            }
        }
    }
    // Mean loss over the first tenth of the ramp is 0.025, over the last 0.475.
    assert_within(
        "ramp start",
        lost_first as f64 / 10_000.0,
        0.025,
        (0.025f64 * 0.975 / 1e4).sqrt() * 1.5,
    );
    assert_within(
        "ramp end",
        lost_last as f64 / 10_000.0,
        0.475,
        (0.25f64 / 1e4).sqrt(),
    );
}

#[test]
fn corruption_flips_exactly_one_bit_of_the_original() {
    let cfg = DirectionConfig {
        impairment: imp("corrupt = { p = 0.1 }\nduplicate = { p = 0.5 }"),
        timeline: vec![],
    };
    let mut pipe: Pipe<()> = Pipe::new(&cfg, 17, "t", "a_to_b", 0).unwrap();
    let original: Vec<u8> = (0..64u8).collect();
    let n = 50_000;
    let mut corrupted = 0;
    for i in 0..n {
        pipe.submit(i, original.clone(), ());
        while let Some(d) = pipe.poll(i) {
            let bits: u32 = d
                .payload
                .iter()
                .zip(&original)
                .map(|(a, b)| (a ^ b).count_ones())
                .sum();
            assert!(bits <= 1, "{bits} bits flipped");
            if bits == 1 {
                assert!(!d.duplicate, "the duplicate must be clean");
                corrupted += 1;
            }
        }
    }
    let p = 0.1;
    assert_within(
        "corrupt rate",
        corrupted as f64 / n as f64,
        p,
        (p * (1.0 - p) / n as f64).sqrt(),
    );
}

#[test]
fn same_seed_same_log_hash_and_independent_streams() {
    let text = r#"
seed = 42
[[links]]
name = "wifi"
a = "r1"
b = "r2"
[links.both.impairment]
delay = { time_ms = 3.0, jitter_ms = 1.0, correlation = 0.3, distribution = "pareto" }
loss = { model = "gemodel", p = 0.03, r = 0.4, one_minus_h = 0.9 }
duplicate = { p = 0.01 }
corrupt = { p = 0.01 }
"#;
    let run = |text: &str| {
        let cfg = NetworkConfig::from_toml_str(text).unwrap();
        let mut net: Network<u32> = Network::new(&cfg, 0).unwrap();
        let ab = net.route("r1", "r2").unwrap();
        let ba = net.route("r2", "r1").unwrap();
        assert_ne!(ab, ba);
        for i in 0..5_000u64 {
            net.submit(ab, i * MS, vec![1; 100], 0);
            net.submit(ba, i * MS + 1, vec![2; 50], 1);
            while net.poll(i * MS).is_some() {}
        }
        (net.log_hash(), net.stats())
    };
    let (h1, s1) = run(text);
    let (h2, s2) = run(text);
    assert_eq!(h1, h2);
    assert_eq!(s1, s2);
    let (h3, _) = run(&text.replace("seed = 42", "seed = 43"));
    assert_ne!(h1, h3);
    assert_ne!(
        s1[0].log_hash, s1[1].log_hash,
        "directions must draw from separate streams"
    );

    // Adding corruption and jitter does not change which packets the loss model drops.
    let a = losses("loss = { model = 'random', p = 0.2 }", 5, 10_000);
    let b = losses(
        "loss = { model = 'random', p = 0.2 }\ncorrupt = { p = 0.3 }\n\
         delay = { time_ms = 5.0, jitter_ms = 2.0 }",
        5,
        10_000,
    );
    assert_eq!(a, b);
    assert!(a.iter().filter(|x| **x).count() > 1_500);
}
