//! Robot C's passive revolute arm (exp. 6): a vertical joint at C's platform centre carries a
//! rigid link to the palm, so C's platform can turn under the held board while the palm stays
//! on the board's end, and the joint sensor reports the joint angle.

mod common;

use common::{Rig, stiffness_setpoint};
use palanquin_plant::config::{EffectorConfig, WorldConfig};
use palanquin_plant::paper::{EXP6_ARM_STIFFNESS, exp6};

#[test]
fn c_yaws_40_degrees_under_the_held_board_and_the_joint_sensor_follows() {
    let mut rig = Rig::new(
        exp6(11),
        stiffness_setpoint(EXP6_ARM_STIFFNESS, [0.0, 4.45, 0.0]),
    );
    // Close the grasp and lift the board.
    rig.run(2.0);
    assert!(
        rig.world.failures().is_empty(),
        "{:?}",
        rig.world.failures()
    );
    let out = rig.world.output();
    let palm0 = out.truth.effectors[0].palm_world;
    let theta0 = out.truth.platforms[0].pose[2];
    let phi0 = out.robots[0].joint.expect("joint sensor").position;
    assert!(phi0.abs() < 0.01, "joint starts near 0: {phi0}");
    let target = 40f64.to_radians();
    let (mut max_palm, mut max_sensor_err, mut yawed) = (0.0f64, 0.0f64, 0.0f64);
    for _ in 0..4000 {
        let theta = rig.world.output().truth.platforms[0].pose[2];
        // Yaw in place at 0.5 rad/s until 40 degrees, then hold still; B and A stay put.
        rig.drive[0] = Some(if theta - theta0 < target {
            [0.0, 0.0, 0.5]
        } else {
            [0.0; 3]
        });
        let o = rig.step();
        let p = o.truth.effectors[0].palm_world;
        max_palm = max_palm.max((p[0] - palm0[0]).hypot(p[1] - palm0[1]));
        let turned = o.truth.platforms[0].pose[2] - theta0;
        yawed = yawed.max(turned);
        let phi = o.robots[0].joint.expect("joint sensor").position;
        // The link keeps its direction in the world: the joint angle is minus the yaw.
        max_sensor_err = max_sensor_err.max((phi - phi0 + turned).abs());
    }
    assert!(
        rig.world.failures().is_empty(),
        "{:?}",
        rig.world.failures()
    );
    assert!(!rig.world.output().truth.object.gone);
    assert!(yawed > target - 0.02, "C turned only {yawed} rad");
    assert!(max_palm < 0.005, "the palm moved {max_palm} m");
    assert!(
        max_sensor_err < 0.01,
        "joint sensor off by {max_sensor_err} rad"
    );
    let phi = rig.world.output().robots[0].joint.unwrap().position;
    assert!(
        (phi + yawed).abs() < 0.02,
        "final joint angle {phi} after a yaw of {yawed}"
    );
}

#[test]
fn joint_fields_are_defaulted_for_old_configs_and_refused_on_the_fork() {
    // An exp. 6 config written before the joint existed (no joint fields) still parses.
    let mut c = exp6(3);
    if let EffectorConfig::PassiveRevolute(s) = &mut c.robots[0].effector {
        s.joint = None;
        s.link_inertia = None;
        s.joint_friction = None;
        s.joint_stiffness = None;
    }
    let text = toml::to_string(&c).unwrap();
    assert!(!text.contains("link_inertia"), "{text}");
    let back: WorldConfig = toml::from_str(&text).unwrap();
    back.validate().unwrap();
    // Defaults: the joint at the platform centre, as the preset sets it explicitly.
    let a = palanquin_plant::World::new(back).unwrap().stability();
    let b = palanquin_plant::World::new(exp6(3)).unwrap().stability();
    assert_eq!(a, b);
    // A fork-lift has no revolute joint.
    let mut f = exp6(3);
    if let EffectorConfig::ForkLift { arm, .. } = &mut f.robots[2].effector {
        arm.link_inertia = Some(0.1);
    }
    let e = f.validate().unwrap_err().to_string();
    assert!(
        e.contains("robots[2].effector.fork_lift.arm") && e.contains("revolute"),
        "{e}"
    );
    // The joint may not sit on the palm's rest point.
    let mut g = exp6(3);
    if let EffectorConfig::PassiveRevolute(s) = &mut g.robots[0].effector {
        s.joint = Some([s.mount[0], s.mount[1]]);
    }
    let e = g.validate().unwrap_err().to_string();
    assert!(
        e.contains("robots[0].effector.passive_revolute.joint"),
        "{e}"
    );
}
