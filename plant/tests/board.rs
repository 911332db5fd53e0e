//! Exp. 6's board on three supports: C's passive arm, B's active arm (stiffness K2, 4.45 N),
//! A's fork under the centre. It survives the paper's squeeze and breaks when compressed
//! beyond its buckling load.

mod common;

use common::{Rig, stiffness_setpoint};
use palanquin_plant::paper::{EXP6_ARM_STIFFNESS, exp6};
use palanquin_plant::{BoardBreak, Failure};

#[test]
fn the_board_held_at_4_45_n_survives() {
    let mut rig = Rig::new(
        exp6(5),
        stiffness_setpoint(EXP6_ARM_STIFFNESS, [0.0, 4.45, 0.0]),
    );
    rig.run(5.0);
    assert!(
        rig.world.failures().is_empty(),
        "{:?}",
        rig.world.failures()
    );
    let b = rig.world.output().truth.board.expect("board state");
    assert!(
        (b.compression - 4.45).abs() < 0.5,
        "compression {}",
        b.compression
    );
    assert!(
        b.support_position.is_some_and(|a| (a - 0.75).abs() < 0.01),
        "{b:?}"
    );
    // The fork carries 5/8 of the weight; each end 3/16 (level supports).
    assert!(
        (b.centre_reaction - 1.25).abs() < 0.05 && (b.end_reactions[0] - 0.375).abs() < 0.05,
        "{b:?}"
    );
    assert!(
        b.compression < 0.2 * b.critical_load && b.stress < 0.2 * 0.7e6,
        "{b:?}"
    );
}

#[test]
fn the_board_compressed_beyond_its_limit_breaks() {
    let mut rig = Rig::new(
        exp6(5),
        stiffness_setpoint(EXP6_ARM_STIFFNESS, [0.0, 4.45, 0.0]),
    );
    rig.run(1.5);
    let critical = rig.world.output().truth.board.unwrap().critical_load;
    rig.setpoints[1] = stiffness_setpoint(EXP6_ARM_STIFFNESS, [0.0, 1.3 * critical, 0.0]);
    rig.run(2.0);
    let f = rig.world.failures();
    let brk = f
        .iter()
        .find(|e| matches!(e.failure, Failure::BoardBroken(_)))
        .unwrap_or_else(|| panic!("not broken: {f:?}"));
    match brk.failure {
        Failure::BoardBroken(BoardBreak::Buckled {
            compression,
            critical: c,
        }) => assert!(compression >= c && (c - critical).abs() < 1e-6 * critical),
        Failure::BoardBroken(BoardBreak::Overstressed { stress, strength }) => {
            assert!(stress > strength)
        }
        _ => unreachable!(),
    }
    assert!(brk.failure.to_string().starts_with("board broken"), "{brk}");
    assert!(rig.world.output().truth.object.gone);
}
