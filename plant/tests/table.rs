//! The round table top of `scenarios/worlds/table6.toml` between six active arms at its rim
//! (arm-fw controller in stiffness mode): held with 44 N each, every contact carrying a sixth
//! of the weight; dropped, for the right reason, below what friction needs (share / mu).

mod common;

use common::{Rig, assert_slipped_during_the_lift, stiffness_setpoint};
use palanquin_plant::config::{ObjectConfig, WorldConfig};
use palanquin_plant::paper::EXP1_ARM_STIFFNESS;
use palanquin_plant::world_file::WorldSpec;

const TABLE6: &str = include_str!("../../scenarios/worlds/table6.toml");

fn world(seed: u64) -> WorldConfig {
    WorldSpec::from_toml(TABLE6)
        .and_then(|s| s.resolve(seed))
        .unwrap_or_else(|e| panic!("{e}"))
}

/// The table's weight share per palm and its friction coefficient.
fn share_and_mu(w: &WorldConfig) -> (f64, f64) {
    match &w.object {
        Some(ObjectConfig::Table(t)) => (t.weight / w.robots.len() as f64, t.friction),
        _ => panic!("a table"),
    }
}

#[test]
fn six_44_n_squeezes_hold_the_table_top_at_its_rim_for_10_s() {
    let w = world(3);
    let (share, _) = share_and_mu(&w);
    let start = match &w.object {
        Some(ObjectConfig::Table(t)) => t.initial_pose,
        _ => unreachable!(),
    };
    let mut rig = Rig::new(w, stiffness_setpoint(EXP1_ARM_STIFFNESS, [0.0, 44.0, 0.0]));
    rig.run(10.0);
    let o = rig.world.output();
    assert!(
        rig.world.failures().is_empty(),
        "{:?}",
        rig.world.failures()
    );
    let obj = &o.truth.object;
    assert!(!obj.gone);
    // Six balanced squeezes: the top stays where it was put.
    let moved = (obj.pose[0] - start[0]).hypot(obj.pose[1] - start[1]);
    assert!(moved < 5e-3, "moved {:.1} mm", moved * 1e3);
    assert!(
        (obj.pose[2] - start[2]).abs() < 5e-3,
        "turned {}",
        obj.pose[2]
    );
    assert_eq!(o.truth.contacts.len(), 6);
    for c in &o.truth.contacts {
        assert!(c.slip < 1e-3, "slip {}", c.slip);
        assert!(
            (c.weight_share - share).abs() < 1e-9,
            "share {}",
            c.weight_share
        );
        assert!(
            (c.vertical - share).abs() < 1e-9,
            "the friction carries the share: {}",
            c.vertical
        );
        assert!(c.normal > 40.0 && c.normal < 48.0, "normal {}", c.normal);
        assert!(!c.edge && c.tilt.abs() < 0.02, "{c:?}");
    }
}

#[test]
fn a_squeeze_below_what_friction_needs_drops_the_table_and_says_why() {
    let w = world(3);
    let (share, mu) = share_and_mu(&w);
    let needed = share / mu;
    let mut rig = Rig::new(
        w,
        stiffness_setpoint(EXP1_ARM_STIFFNESS, [0.0, 0.8 * needed, 0.0]),
    );
    rig.run(5.0);
    assert_slipped_during_the_lift(&rig);
    // Just above what friction needs, it holds.
    let mut rig = Rig::new(
        world(3),
        stiffness_setpoint(EXP1_ARM_STIFFNESS, [0.0, 1.25 * needed, 0.0]),
    );
    rig.run(3.0);
    assert!(
        rig.world.failures().is_empty(),
        "{:?}",
        rig.world.failures()
    );
}

#[test]
fn the_same_seed_gives_the_same_run() {
    let hash = |seed| {
        let mut rig = Rig::new(
            world(seed),
            stiffness_setpoint(EXP1_ARM_STIFFNESS, [0.0, 44.0, 0.0]),
        );
        rig.run(1.0);
        rig.world.state_hash()
    };
    assert_eq!(hash(4), hash(4));
}
