//! The bus traffic model (`palanquin_robot::traffic`) against what `palanquin sim` counts on
//! every link of exp6 (three members): a follower's links carry its Status at the bus rate,
//! the leader's its Status, its Plan and the Task parts.

use palanquin_cli::{scenario, sim};
use palanquin_robot::traffic::Traffic;
use std::path::PathBuf;

#[test]
fn the_model_matches_the_counted_datagrams_of_exp6() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios/exp6.toml");
    let scn = scenario::load(&path).unwrap();
    let rec = sim::run(&scn, 1, &mut |_| {}).unwrap();
    let s = &rec.summary;
    let n = s.robots.len();
    let model = Traffic::steady(n, scn.sim.bus_rate_hz);
    let leader = 1 + scn
        .robot_names()
        .iter()
        .position(|r| *r == scn.task.leader)
        .unwrap() as u16;
    let per_link = |from: u16, to: u16| {
        s.links
            .iter()
            .find(|l| l.from == from && l.to == to)
            .map(|l| l.sent as f64 / s.duration_s)
            .unwrap_or_else(|| panic!("no link {from} -> {to}"))
    };
    let peers = (n - 1) as f64;
    for from in 1..=n as u16 {
        for to in (1..=n as u16).filter(|&t| t != from) {
            let got = per_link(from, to);
            if from == leader {
                // Plans only while the team moves: between the Status rate and the model's.
                let full = model.leader.sent / peers;
                assert!(
                    got > 0.75 * full && got <= 1.02 * full,
                    "{from} -> {to}: {got:.1}/s, model {full:.1}/s"
                );
            } else {
                let want = model.follower.sent / peers;
                assert!(
                    (got - want).abs() < 0.05 * want,
                    "{from} -> {to}: {got:.1}/s, model {want:.1}/s"
                );
            }
        }
    }
}
