//! Teams of any size for the benchmarks: a marching formation of `n` robots without an object,
//! built as scenarios/worlds/march64.toml is (rows and columns 1.5 m apart, odd rows
//! omnidirectional XR4000s and even rows differential-drive Labmates, that file's hardware),
//! and a scenario that marches it along `waypoints` at march64's speeds.

// Each bench uses a part of this module.
#![allow(dead_code)]

use palanquin_cli::scenario::{self, Scenario};
use std::path::{Path, PathBuf};

/// Columns of the grid for a team of `n`: about square, at most 8 (march64's).
fn columns(n: usize) -> usize {
    ((n as f64).sqrt().ceil() as usize).clamp(1, 8)
}

/// The world file of a marching team of `n`, with the leader (the formation frame) named
/// `M01`... in the front row's column left of centre.
pub fn march_world(n: usize) -> (String, String) {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios/worlds");
    let hw = std::fs::read_to_string(root.join("march64.toml")).expect("march64.toml");
    let hw = &hw[hw.find("# Nomad XR4000").expect("march64.toml's hardware")..];
    let cols = columns(n);
    let lead_col = (cols / 2).saturating_sub(1);
    let mut w = String::from("physics_rate_hz = 1000.0\n");
    let mut leader = String::new();
    for k in 0..n {
        let (row, col) = (k / cols, k % cols);
        let name = format!("M{:02}", k + 1);
        if row == 0 && col == lead_col {
            leader = name.clone();
        }
        let platform = if row % 2 == 0 { "xr4000" } else { "labmate" };
        w += &format!(
            "\n[[robots]]\nname = \"{name}\"\npose = [{:.3}, {:.3}, 0.0]\nplatform = \"{platform}\"\n",
            -1.5 * row as f64,
            1.5 * (lead_col as f64 - col as f64)
        );
    }
    (w + "\n" + hw, leader)
}

/// A scenario in `dir` that marches a team of `n` along `waypoints` (world m) with march64's
/// turn radius and speeds; success needs `min_distance_m` travelled.
pub fn march_scenario(
    dir: &Path,
    n: usize,
    waypoints: &[[f64; 2]],
    min_distance_m: f64,
) -> Scenario {
    std::fs::create_dir_all(dir).expect("the folder");
    let (world, leader) = march_world(n);
    let world_file = format!("march{n}.toml");
    std::fs::write(dir.join(&world_file), world).expect("the world file");
    let text = format!(
        "title = \"{n} robots march\"\n[sim]\nduration_s = 300.0\nseed = 1\n\
         [world]\nfile = \"{world_file}\"\n\
         [task]\nleader = \"{leader}\"\nframe = \"{leader}\"\nwaypoints = {waypoints:?}\n\
         turn_radius_m = 8.0\nclothoid_length_m = 1.0\nv_max = 0.3\na_max = 0.2\n\
         alpha_max = 0.2\n[success]\nmin_distance_m = {min_distance_m}\n"
    );
    let path = dir.join(format!("march{n}-scenario.toml"));
    std::fs::write(&path, text).expect("the scenario file");
    scenario::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// The directory of the bench's executable's parent (`target/release/deps/..`), where
/// `cargo build --release` puts the daemons.
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("the bench's own path");
    let deps = exe.parent().expect("the bench's folder");
    deps.parent().unwrap_or(deps).to_path_buf()
}
