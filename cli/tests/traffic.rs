//! The bus traffic model (`palanquin_robot::traffic`) against what `palanquin sim` counts on
//! every link of exp6 (three members): a follower's link to the leader carries its Status at
//! the bus rate and its links to other followers nothing steady; the leader's links carry its
//! Status, its Plan and the Task parts.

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
    let peers = (n - 1) as f64;
    let rate = |from: u16, to: u16| {
        s.links
            .iter()
            .find(|l| l.from == from && l.to == to)
            .map_or(0.0, |l| l.sent as f64 / s.duration_s)
    };
    for from in 1..=n as u16 {
        for to in (1..=n as u16).filter(|&t| t != from) {
            let got = rate(from, to);
            if from == leader {
                // Plans only while the team moves: between the Status rate and the model's.
                let full = model.leader.sent / peers;
                assert!(
                    got > 0.75 * full && got <= 1.02 * full,
                    "{from} -> {to}: {got:.1}/s, model {full:.1}/s"
                );
            } else if to == leader {
                let want = model.follower.sent;
                assert!(
                    (got - want).abs() < 0.05 * want,
                    "{from} -> {to}: {got:.1}/s, model {want:.1}/s"
                );
            } else {
                // Between followers only events pass (none in exp6: the leader ends the task).
                assert!(
                    got < 0.02 * scn.sim.bus_rate_hz,
                    "{from} -> {to}: {got:.2}/s between followers"
                );
            }
        }
    }
}
