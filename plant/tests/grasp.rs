//! Exp. 1's box between robot A's stiff fork and robot B's active arm (arm-fw controller in
//! stiffness mode): held with the paper's 44 N; dropped, for the right reason, below
//! what friction needs (25 N / (2 mu)).

mod common;

use common::{Rig, assert_slipped_during_the_lift, stiffness_setpoint};
use palanquin_plant::config::ObjectConfig;
use palanquin_plant::paper::{EXP1_ARM_STIFFNESS, exp1};

fn mu() -> f64 {
    match exp1(0).object {
        Some(ObjectConfig::Box(b)) => b.friction,
        _ => unreachable!(),
    }
}

#[test]
fn a_44_n_squeeze_holds_the_box_for_10_s() {
    let mut rig = Rig::new(
        exp1(11),
        stiffness_setpoint(EXP1_ARM_STIFFNESS, [0.0, 44.0, 0.0]),
    );
    rig.run(10.0);
    let o = rig.world.output();
    assert!(
        rig.world.failures().is_empty(),
        "{:?}",
        rig.world.failures()
    );
    assert!(!o.truth.object.gone);
    for c in &o.truth.contacts {
        assert!(c.slip < 1e-3, "slip {}", c.slip);
        assert!(
            (c.weight_share - 12.5).abs() < 1e-9,
            "share {}",
            c.weight_share
        );
        assert!(
            (c.vertical - 12.5).abs() < 1e-9,
            "the friction carries the share: {}",
            c.vertical
        );
        assert!(c.normal > 40.0 && c.normal < 46.0, "normal {}", c.normal);
    }
}

#[test]
fn a_squeeze_below_what_friction_needs_drops_the_box_and_says_why() {
    let needed = 25.0 / (2.0 * mu());
    let mut rig = Rig::new(
        exp1(11),
        stiffness_setpoint(EXP1_ARM_STIFFNESS, [0.0, 0.8 * needed, 0.0]),
    );
    rig.run(5.0);
    let drop = assert_slipped_during_the_lift(&rig);
    let text = drop.to_string();
    assert!(
        text.contains("friction cone violated") && text.contains("dropped"),
        "{text}"
    );
}

#[test]
fn a_squeeze_just_above_what_friction_needs_holds() {
    let needed = 25.0 / (2.0 * mu());
    let mut rig = Rig::new(
        exp1(11),
        stiffness_setpoint(EXP1_ARM_STIFFNESS, [0.0, 1.25 * needed, 0.0]),
    );
    rig.run(3.0);
    assert!(
        rig.world.failures().is_empty(),
        "{:?}",
        rig.world.failures()
    );
}
