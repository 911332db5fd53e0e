//! What a run records about each controller, checked from the record and its CSVs alone: the
//! tracking error is measured against ground truth (so it varies with the seed's wheel slip)
//! and the estimate's own error is named apart; each robot's CSV carries the arm pose the
//! controller used (the arm-fw's estimate) and the follower's mode, so the look-ahead law can be
//! checked from the CSV.

use palanquin_cli::{scenario, sim};
use std::path::PathBuf;

fn scenario(name: &str) -> scenario::Scenario {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(format!("{name}.toml"));
    scenario::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn tracking_error_is_against_truth_and_the_estimate_error_is_apart() {
    // exp3's wheels slip randomly per seed: the truth differs between seeds, the plan barely.
    let s = scenario("exp3");
    let runs: Vec<_> = [1, 2]
        .into_iter()
        .map(|seed| sim::run(&s, seed, &mut |_| {}).unwrap().summary)
        .collect();
    let a = |i: usize| {
        runs[i]
            .robots
            .iter()
            .find(|r| r.name == "A")
            .expect("robot A")
            .clone()
    };
    let (a1, a2) = (a(0), a(1));
    assert!(
        a1.tracking_err.max != a2.tracking_err.max,
        "A's tracking error is the same in both seeds: {:?}",
        a1.tracking_err
    );
    for r in [&a1, &a2] {
        // Dead reckoning drifts from the truth: a few millimetres to centimetres over 11 m.
        assert!(
            r.estimate_err.max > 1e-4 && r.estimate_err.max < 0.5,
            "{:?}",
            r.estimate_err
        );
        // The truth includes what odometry does not see (measured: about 0.2 m at worst, the
        // slip's drift of the whole formation over 11 m).
        assert!(r.tracking_err.max < 0.5, "{:?}", r.tracking_err);
        assert!(r.tracking_err.max > r.estimate_err.max * 0.1, "{r:?}");
    }
}

#[test]
fn the_robot_csv_has_the_controllers_arm_estimate_and_mode() {
    let s = scenario("exp1");
    let rec = sim::run(&s, 1, &mut |_| {}).unwrap();
    let dir = std::env::temp_dir().join(format!("palanquin-records-{}", std::process::id()));
    palanquin_report::report::write_run(&dir, &rec).unwrap();
    let text = std::fs::read_to_string(dir.join("robot-B.csv")).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .unwrap_or_else(|| panic!("{name} in {header:?}"))
    };
    let (ax, ay, ex, ey, mode) = (
        col("arm_x_m"),
        col("arm_y_m"),
        col("arm_est_x_m"),
        col("arm_est_y_m"),
        col("mode"),
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    let tracking: Vec<&Vec<f64>> = rows.iter().filter(|r| r[mode] == 1.0).collect();
    assert!(tracking.len() > 100, "{} tracking rows", tracking.len());
    // The modes go from waiting through tracking to the stop at the goal, in that order.
    let modes: Vec<f64> = rows.iter().map(|r| r[mode]).collect();
    assert_eq!(modes.first(), Some(&0.0));
    assert!(
        modes.last().is_some_and(|&m| m >= 2.0),
        "{:?}",
        modes.last()
    );
    assert!(modes.windows(2).all(|w| w[1] >= w[0]), "modes go forward");
    // The arm-fw's estimate of the palm is the true palm within a few millimetres.
    for r in &tracking {
        let d = (r[ex] - r[ax]).hypot(r[ey] - r[ay]);
        assert!(d < 0.005, "estimate {d} m from the true palm: {r:?}");
    }
}
