//! Process-level test: experiment 1 of the paper with real daemons over real UDP on loopback.
//!
//! A `plant`, an `arm-fw` (robot B's compliant arm) and two `robotd` (A leads, B follows) run
//! as child processes with exp1's configuration (plant: `setups::exp1`; members as in
//! scenarios/exp1.toml, without the seeded wheel slip); robot 2's clock runs two hours ahead
//! with 200 ppm drift, as an unsynchronised machine's would. The test asserts outcomes only: both
//! robotd report TaskComplete and exit 0, the plant saw no physical failure and the box was
//! carried. Every child is killed when the test ends, also on panic (see `common`).

mod common;

use common::{logs, start_exp1, wait_exit};
use palanquin_plant::config::ObjectConfig;
use std::process::Command;
use std::time::{Duration, Instant};

#[test]
fn exp1_completes_with_real_daemons_on_loopback() {
    // Unsynchronised machines: robot 2's clock is two hours ahead and runs 200 ppm fast.
    let mut run = start_exp1("daemons", 0, ["0", "7200"], ["0", "200"]);
    let dir = run.dir.clone();
    let world = run.world.clone();
    let children = &mut run.children;
    // The task takes about 30 s of real time; allow three times that on a loaded machine.
    let deadline = Instant::now() + Duration::from_secs(100);
    let mut statuses = Vec::new();
    for k in [2, 3] {
        let (name, child) = &mut children.0[k];
        let st = wait_exit(child, deadline);
        statuses.push((name.clone(), st));
    }
    // Stop the plant and arm-fw with SIGTERM so they write their summaries.
    for k in [0, 1] {
        let pid = children.0[k].1.id().to_string();
        let _ = Command::new("kill").args(["-TERM", &pid]).status();
    }
    let late = Instant::now() + Duration::from_secs(10);
    for k in [0, 1] {
        let _ = wait_exit(&mut children.0[k].1, late);
    }
    let context = logs(&dir);
    for (name, st) in &statuses {
        assert!(
            st.is_some_and(|s| s.success()),
            "{name} ended with {st:?} (0 = task complete)\n{context}"
        );
    }
    for id in [1, 2] {
        let s: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.join(format!("robotd-{id}.json"))).expect("summary"),
        )
        .expect("json");
        assert_eq!(
            s["stop_reason"], "TaskComplete",
            "robotd {id}: {s}\n{context}"
        );
        assert!(
            s["bus_accepted"].as_u64().unwrap_or(0) > 100,
            "robotd {id}: {s}"
        );
        // Each estimates the other's clock offset from the bus traffic (local minus peer,
        // plus the minimum delay): about -2 h for robot 1, +2 h for robot 2.
        let est = s["peer_offsets_ns"][0][1]
            .as_f64()
            .expect("an offset estimate")
            * 1e-9;
        let expect = if id == 1 { -7200.0 } else { 7200.0 };
        assert!(
            (est - expect).abs() < 1.0,
            "robotd {id}: offset {est} s, expected {expect} s"
        );
    }
    let plant: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("plant.json")).expect("summary"))
            .expect("json");
    assert_eq!(
        plant["failures"].as_array().map(Vec::len),
        Some(0),
        "plant failures: {plant}\n{context}"
    );
    // The box went round the turn: from (about 0.8, 0) to near (3.4 + 0.8, 3) or beyond.
    let x = plant["object_pose"][0].as_f64().expect("x");
    let y = plant["object_pose"][1].as_f64().expect("y");
    let start = match &world.object {
        ObjectConfig::Box(b) => b.initial_pose,
        _ => unreachable!("exp1 carries the box"),
    };
    let moved = (x - start[0]).hypot(y - start[1]);
    assert!(
        y > 2.0 && moved > 3.0,
        "box at ({x:.2}, {y:.2}), start {start:?}\n{context}"
    );
}
