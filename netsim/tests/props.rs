//! Property tests: parsing never panics, and the model keeps its invariants for any rules
//! and any arrival pattern.

use palanquin_netsim::config::{DirectionConfig, Impairment, NetworkConfig};
use palanquin_netsim::model::{DirectionModel, Outcome};
use palanquin_netsim::proxy::config::{ProxyConfig, RuleConfig};
use proptest::prelude::*;

fn rules_strategy() -> impl Strategy<Value = String> {
    let delay = prop_oneof![
        Just(String::new()),
        (0.0..50.0f64, 0.0..20.0f64, 0.0..0.99f64, 0..4usize).prop_map(|(t, j, c, d)| {
            let dist = ["uniform", "normal", "pareto", "paretonormal"][d];
            format!(
                "delay = {{ time_ms = {t}, jitter_ms = {j}, correlation = {c}, distribution = '{dist}' }}\n"
            )
        }),
    ];
    let loss = prop_oneof![
        Just(String::new()),
        (0.0..1.0f64, 0.0..0.99f64)
            .prop_map(|(p, c)| format!("loss = {{ model = 'random', p = {p}, correlation = {c} }}\n")),
        (0.0..1.0f64, 0.0..1.0f64, 0.0..1.0f64, 0.0..1.0f64).prop_map(|(p, r, h, k)| format!(
            "loss = {{ model = 'gemodel', p = {p}, r = {r}, one_minus_h = {h}, one_minus_k = {k} }}\n"
        )),
        (0.0..0.5f64, 0.0..0.5f64, 0.0..0.5f64, 0.0..1.0f64, 0.0..0.5f64).prop_map(
            |(a, b, c, d, e)| format!(
                "loss = {{ model = 'state', p13 = {a}, p31 = {b}, p32 = {c}, p23 = {d}, p14 = {e} }}\n"
            )
        ),
    ];
    let extra = (
        0.0..1.0f64,
        0.0..1.0f64,
        proptest::option::of(1e3..1e8f64),
        1..50u32,
        0.0..1.0f64,
        1..6u32,
    )
        .prop_map(|(d, c, rate, limit, ro, gap)| {
            let mut s =
                format!("duplicate = {{ p = {d} }}\ncorrupt = {{ p = {c} }}\nlimit = {limit}\n");
            if let Some(r) = rate {
                s += &format!("rate = {{ bits_per_s = {r}, packet_overhead_bytes = -10 }}\n");
            }
            (s, ro, gap)
        });
    (delay, loss, extra).prop_map(|(d, l, (e, ro, gap))| {
        let reorder = if d.is_empty() {
            String::new()
        } else {
            format!("reorder = {{ p = {ro}, gap = {gap} }}\n")
        };
        format!("{d}{l}{e}{reorder}")
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn model_invariants_hold(rules in rules_strategy(), gaps in proptest::collection::vec((0u64..3_000_000, 0usize..1500), 1..300), seed in any::<u64>()) {
        let imp: Impairment = toml::from_str(&rules).unwrap();
        let limit = imp.limit.unwrap_or(1000) as usize;
        let cfg = DirectionConfig { impairment: imp, timeline: vec![] };
        let mut a = DirectionModel::new(&cfg, seed, "p", "a_to_b", 0).unwrap();
        let mut b = DirectionModel::new(&cfg, seed, "p", "a_to_b", 0).unwrap();
        let mut now = 0u64;
        let mut copies = 0u64;
        for (gap, len) in &gaps {
            now += gap;
            let d = a.decide(now, *len);
            prop_assert_eq!(&d, &b.decide(now, *len), "same seed, same decision");
            prop_assert!(a.in_flight() <= limit);
            if let Outcome::Deliver(c) = &d.outcome {
                prop_assert!(!c.is_empty() && c.len() <= 2);
                for cp in c {
                    prop_assert!(cp.release_ns >= now);
                    if let Some(bit) = cp.flip_bit {
                        prop_assert!((bit as usize) < len * 8);
                    }
                }
                copies += c.len() as u64;
            }
        }
        let k = a.counters();
        prop_assert_eq!(k.packets_in, gaps.len() as u64);
        prop_assert_eq!(k.copies_out, copies);
        prop_assert_eq!(k.delay.len(), copies);
        prop_assert_eq!(a.log_hash(), b.log_hash());
    }

    #[test]
    fn parsers_never_panic(text in ".{0,300}") {
        let _ = NetworkConfig::from_toml_str(&text);
        let _ = ProxyConfig::from_toml_str(&text, "fuzz.toml");
        let _ = serde_json::from_str::<RuleConfig>(&text);
        let _ = palanquin_netsim::dist::parse_netem_dist(&text);
        let _ = palanquin_netsim::proxy::client::parse_response(text.as_bytes());
    }

    #[test]
    fn rule_json_with_random_values_is_accepted_or_named(p in -2.0..2.0f64, t in -10.0..100.0f64) {
        let json = format!(r#"{{"name":"r","link":"bus","impairment":{{"delay":{{"time_ms":{t}}},"loss":{{"model":"random","p":{p}}}}}}}"#);
        let r: RuleConfig = serde_json::from_str(&json).unwrap();
        match r.validate("rule") {
            Ok(_) => prop_assert!((0.0..=1.0).contains(&p) && t >= 0.0),
            Err(e) => prop_assert!(e.path.starts_with("rule.impairment."), "{}", e),
        }
    }
}
