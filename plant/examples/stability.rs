//! Prints the substep stability estimate (see `palanquin_plant::world`) of the paper's set-ups.
//! Run: `cargo run -p palanquin-plant --example stability`

use palanquin_plant::{World, paper};

fn main() {
    for (name, cfg) in [
        ("exp1 (box)", paper::exp1(0)),
        ("exp6 (board)", paper::exp6(0)),
    ] {
        let s = World::new(cfg).expect("valid setup").stability();
        println!(
            "{name}: omega_max = {:.0} rad/s, c_max = {:.0} 1/s, substeps at 1 kHz = {}, omega h = {:.3}, (omega h)^2 + 2 c h = {:.2} (limit 4, budget 3)",
            s.omega_max,
            s.damping_max,
            s.substeps,
            s.omega_h,
            s.omega_h * s.omega_h + 2.0 * s.damping_max * 1e-3 / s.substeps as f64
        );
    }
}
