//! The paper's set-ups, read from the repository's world files (`scenarios/worlds/exp1.toml`
//! and `exp6.toml`, where every number is marked as the paper's or ours), for tests,
//! benchmarks and examples; and the paper's printed controller numbers those tests set.
//! Robot order is the file's: index 0 leads (exp. 1: A; exp. 6: C).

use crate::config::WorldConfig;
use crate::world_file::WorldSpec;

/// The world file of experiments 1-5.
pub const EXP1_WORLD: &str = include_str!("../../scenarios/worlds/exp1.toml");
/// The world file of experiment 6.
pub const EXP6_WORLD: &str = include_str!("../../scenarios/worlds/exp6.toml");

/// Exp. 1 active-arm stiffness `K = diag(350 N/m, 525 N/m, 90 N m)`.
pub const EXP1_ARM_STIFFNESS: [[f64; 3]; 3] =
    [[350.0, 0.0, 0.0], [0.0, 525.0, 0.0], [0.0, 0.0, 90.0]];
/// Exp. 1 passive stiffness as printed (indefinite; see [`crate::config::make_positive_definite`]).
pub const EXP1_PASSIVE_PRINTED: [[f64; 3]; 3] = [
    [20000.0, 0.0, -14000.0],
    [0.0, 35000.0, 0.0],
    [-14000.0, 0.0, 6500.0],
];
/// Exp. 6 K2 (robot B's active arm) `diag(88 N/m, 175 N/m, 90 N m)`.
pub const EXP6_ARM_STIFFNESS: [[f64; 3]; 3] =
    [[88.0, 0.0, 0.0], [0.0, 175.0, 0.0], [0.0, 0.0, 90.0]];
/// Exp. 6 distances (m): C-B, C-A, B-A.
pub const EXP6_R: [f64; 3] = [2.315, 1.312, 1.355];

fn bundled(text: &str, what: &str, seed: u64) -> WorldConfig {
    // The files are the repository's own and tests/world_files.rs resolves them: a failure
    // here is a broken checkout, not an input error.
    WorldSpec::from_toml(text)
        .and_then(|s| s.resolve(seed))
        .unwrap_or_else(|e| panic!("scenarios/worlds/{what}.toml: {e}"))
}

/// Exp. 1's world (A omni + fork in front, B diff + active arm behind, the box) at `seed`.
pub fn exp1(seed: u64) -> WorldConfig {
    bundled(EXP1_WORLD, "exp1", seed)
}

/// Exp. 6's world (C passive revolute arm, B active arm, A's fork under the board's centre).
pub fn exp6(seed: u64) -> WorldConfig {
    bundled(EXP6_WORLD, "exp6", seed)
}
