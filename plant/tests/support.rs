//! Supports (issue 14): an object resting on stands or the ground, effectors' vertical axes
//! lifting it off and setting it down, grasps that open and close, falls; and the proof that
//! a world without supports runs bit for bit as before them.

use palanquin_plant::world_file::WorldSpec;
use palanquin_plant::{
    ConfigError, DriveCommand, DropCause, Failure, RobotInput, StepOutput, World, WorldConfig,
};

/// Hex of a hash.
fn hex(h: [u8; 32]) -> String {
    h.iter().map(|b| format!("{b:02x}")).collect()
}

/// One hash over every step's state hash of a world driven (unevenly), its lifts raised and
/// its sensors read every third step.
fn trajectory_hash(text: &str, seed: u64) -> String {
    let cfg = WorldSpec::from_toml(text)
        .and_then(|s| s.resolve(seed))
        .expect("world");
    let mut w = World::new(cfg).expect("world");
    let n = w.robot_count();
    let mut all = blake3::Hasher::new();
    for k in 0..1500 {
        let t = w.time();
        let inp: Vec<RobotInput> = (0..n)
            .map(|i| RobotInput {
                drive: Some(DriveCommand {
                    velocity: [0.1 + 0.01 * i as f64, 0.0, 0.02],
                    issued_at: t,
                    timeout: None,
                    schedule: Default::default(),
                }),
                arm: None,
                lift: (k > 300).then_some(0.75),
            })
            .collect();
        w.step_physics(w.dt(), &inp).expect("step");
        if k % 3 == 0 {
            w.read_sensors();
        }
        all.update(&w.state_hash());
    }
    hex(*all.finalize().as_bytes())
}

#[test]
fn worlds_without_supports_run_bit_for_bit_as_before_them() {
    // Recorded with the code of 7c9aa93 (before supports and vertical axes existed), by this
    // same function.
    for (name, text, before) in [
        (
            "exp1",
            include_str!("../../scenarios/worlds/exp1.toml"),
            "67103e776f6ee5b4b72a4e06b5984c20a6133c15ad98863390f5d2bfe959d266",
        ),
        (
            "exp6",
            include_str!("../../scenarios/worlds/exp6.toml"),
            "d8bb3f5f2e99c0c63da47709ceb58c73e1eb36f819cc5f4fb2a318b06f33e2e8",
        ),
        (
            "table6",
            include_str!("../../scenarios/worlds/table6.toml"),
            "a80965a3691e1c7a8ec8778932453b5afb6d4d7ddb2ea5c481efd9738a52631f",
        ),
        (
            "mixed4",
            include_str!("../../scenarios/worlds/mixed4.toml"),
            "b18fb8c6bcb07157fb1e3089007c03c04d32908f26359d3913601bfeb090b682",
        ),
        (
            "beam4",
            include_str!("../../scenarios/worlds/beam4.toml"),
            "58d40c1dc730d2c4d1c4760e52ead0d9e86e0500680bcd6d774a3079f837c0d8",
        ),
    ] {
        assert_eq!(trajectory_hash(text, 7), before, "{name}");
    }
}

/// Two omnidirectional robots facing each other across the object along x: `L` (a fork-lift)
/// holds its -x side, `R` (a passive revolute arm on a vertical axis) its +x side; each starts
/// `gap` m out from its station. Axes rest at 0.7 m and move at up to 0.1 m/s.
fn world_text(object: &str, grasps: [&str; 2], supports: &str, gap: f64, reach: f64) -> String {
    format!(
        r#"
{object}

[[robots]]
name = "L"
pose = [{l}, 0.0, 0.0]
start = [{ls}, 0.0, 0.0]
platform = "xr4000"
effector = "fork"
grasp = {g0}

[[robots]]
name = "R"
pose = [{r}, 0.0, 3.141592653589793]
start = [{rs}, 0.0, 3.141592653589793]
platform = "xr4000"
effector = "revolute"
grasp = {g1}

{supports}

[platforms.xr4000]
drive = {{ omni = {{ wheel_radius = 0.05, base_radius = 0.25 }} }}
max_speed = 0.6
max_yaw_rate = 1.0
max_accel = 0.5
max_yaw_accel = 1.5
lag_time_constant = 0.1
watchdog_timeout = 0.25
footprint_radius = 0.31

[effectors.fork]
kind = "fork_lift"
stiffness_printed = [[20000.0, 0.0, -14000.0], [0.0, 35000.0, 0.0], [-14000.0, 0.0, 6500.0]]
damping_ratio = 0.3
palm_mass = 2.0
palm_inertia = 0.05
contact_length = 0.3
joint_noise_std = 1e-4
lift = {{ range = [0.2, 1.0], rest_height = 0.7, bandwidth_hz = 5.0, max_speed = 0.1, max_accel = 0.5, height_noise_std = 1e-4, load_noise_std = 0.05 }}

[effectors.revolute]
kind = "passive_revolute"
stiffness_printed = [[20000.0, 0.0, -14000.0], [0.0, 35000.0, 0.0], [-14000.0, 0.0, 6500.0]]
damping_ratio = 0.3
palm_mass = 2.0
palm_inertia = 0.05
contact_length = 0.25
joint_noise_std = 1e-4
lift = {{ range = [0.2, 1.0], rest_height = 0.7, bandwidth_hz = 5.0, max_speed = 0.1, max_accel = 0.5 }}
"#,
        g0 = grasps[0],
        g1 = grasps[1],
        l = -reach,
        r = reach,
        ls = -reach - gap,
        rs = reach + gap,
    )
}

const BOX: &str = r#"
[object]
kind = "box"
size = [0.57, 0.5, 0.7]
weight = 25.0
friction = 0.5
crush_limit = 150.0
pose = [0.0, 0.0, 0.0]
"#;

const TABLE: &str = r#"
[object]
kind = "table"
radius = 0.4
thickness = 0.025
weight = 20.0
friction = 0.5
crush_limit = 150.0
pose = [0.0, 0.0, 0.0]
"#;

const STANDS: &str = r#"
[[supports]]
kind = "stands"
points = [[0.2, 0.15], [-0.2, 0.15], [0.2, -0.15], [-0.2, -0.15]]
height = 0.5
friction = 0.4
"#;

const GROUND: &str = r#"
[[supports]]
kind = "ground"
friction = 0.6
"#;

/// Mu of the stands and of the ground.
const MU_STANDS: f64 = 0.4;
const MU_GROUND: f64 = 0.6;

fn boxed(supports: &str) -> World {
    let t = world_text(
        BOX,
        ["{ face = \"minus_x\" }", "{ face = \"plus_x\" }"],
        supports,
        0.03,
        0.8,
    );
    World::new(resolve(&t).expect("box world")).expect("world")
}

fn tabled(supports: &str) -> World {
    let t = world_text(
        TABLE,
        ["{ rim = 3.141592653589793 }", "{ rim = 0.0 }"],
        supports,
        0.03,
        0.9,
    );
    World::new(resolve(&t).expect("table world")).expect("world")
}

fn resolve(text: &str) -> Result<WorldConfig, ConfigError> {
    WorldSpec::from_toml(text).and_then(|s| s.resolve(4))
}

/// Drives each robot to its target x (world; heading and y held) with a proportional law on
/// the true pose, for `seconds`, with lift setpoints `lift`.
struct Team {
    w: World,
    target_x: [f64; 2],
    lift: Option<f64>,
}

impl Team {
    fn new(w: World) -> Self {
        let target_x = [0, 1].map(|i| w.output().truth.platforms[i].pose[0]);
        Team {
            w,
            target_x,
            lift: None,
        }
    }

    fn stations(&self) -> [[f64; 3]; 2] {
        [0, 1].map(|i| self.w.config().robots[i].station.expect("station"))
    }

    /// Targets `squeeze` m inside the stations (the palms press on the object).
    fn close(&mut self, squeeze: f64) {
        let s = self.stations();
        self.target_x = [s[0][0] + squeeze, s[1][0] - squeeze];
    }

    /// Moves the targets `gap` m outwards (the palms leave the object).
    fn open(&mut self, gap: f64) {
        self.target_x[0] -= gap;
        self.target_x[1] += gap;
    }

    fn shift(&mut self, dx: f64) {
        self.target_x = self.target_x.map(|x| x + dx);
    }

    fn run(&mut self, seconds: f64) -> &StepOutput {
        let n = (seconds / self.w.dt()).round() as usize;
        for _ in 0..n {
            let t = self.w.time();
            let out = self.w.output();
            let inp: Vec<RobotInput> = (0..2)
                .map(|i| {
                    let p = out.truth.platforms[i].pose;
                    let heading = if i == 0 { 0.0 } else { core::f64::consts::PI };
                    let e = [(self.target_x[i] - p[0]), -p[1]];
                    let v = e.map(|x| (2.0 * x).clamp(-0.05, 0.05));
                    let (s, c) = p[2].sin_cos();
                    let dth = (heading - p[2] + core::f64::consts::PI)
                        .rem_euclid(core::f64::consts::TAU)
                        - core::f64::consts::PI;
                    RobotInput {
                        drive: Some(DriveCommand {
                            velocity: [c * v[0] + s * v[1], -s * v[0] + c * v[1], 2.0 * dth],
                            issued_at: t,
                            timeout: None,
                            schedule: Default::default(),
                        }),
                        arm: None,
                        lift: self.lift,
                    }
                })
                .collect();
            self.w.step(self.w.dt(), &inp).expect("step");
        }
        self.w.output()
    }

    fn carried(&self) -> f64 {
        self.w
            .output()
            .truth
            .contacts
            .iter()
            .map(|c| c.vertical)
            .sum()
    }
}

#[test]
fn a_resting_box_stays_put_with_no_grasp() {
    let mut t = Team::new(boxed(STANDS));
    let out = t.run(2.0).clone();
    let o = out.truth.object;
    assert!(t.w.failures().is_empty(), "{:?}", t.w.failures());
    assert_eq!(o.pose, [0.0; 3]);
    assert!(o.resting && o.height == 0.0 && o.support_under);
    assert_eq!(o.support_force, 25.0);
    assert!(out.truth.contacts.iter().all(|c| c.normal == 0.0));
    // Start poses: 3 cm out of the stations; the stations are where the grasps resolved.
    let cfg = t.w.config();
    assert!(
        (cfg.robots[0].initial_pose[0] - (cfg.robots[0].station.unwrap()[0] - 0.03)).abs() < 1e-12
    );
}

/// Closes the grasp from open (3 cm out) and lets it settle: 2.2 mm of squeeze each side.
fn closed(w: World) -> Team {
    let mut t = Team::new(w);
    t.close(0.0022);
    t.run(3.0);
    let out = t.w.output();
    for c in &out.truth.contacts {
        assert!(c.normal > 25.0 && c.normal < 80.0, "squeeze {:?}", c);
    }
    assert!(t.w.failures().is_empty(), "{:?}", t.w.failures());
    assert!(out.truth.object.resting);
    t
}

fn lift_and_lower(w: World, weight: f64) {
    let mut t = closed(w);
    let start = t.w.output().truth.object.pose;
    t.lift = Some(0.75);
    let out = t.run(4.0).clone();
    let o = out.truth.object;
    assert!(t.w.failures().is_empty(), "{:?}", t.w.failures());
    assert!(!o.resting && o.support_force == 0.0, "{o:?}");
    assert!(
        (t.carried() - weight).abs() < 0.02 * weight,
        "carried {}",
        t.carried()
    );
    // The object follows the axes, less the vertical springs' sag (W / 2 over 2e4 N/m).
    assert!(
        (o.height - (0.05 - 0.5 * weight / 2e4)).abs() < 1e-3,
        "{}",
        o.height
    );
    for r in &out.robots {
        let v = r.vertical.expect("an axis");
        assert!((v.height - 0.75).abs() < 1e-3, "{v:?}");
        assert!((v.load - 0.5 * weight).abs() < 0.1 * weight, "{v:?}");
    }
    assert!((o.pose[0] - start[0]).abs() < 2e-3, "{:?}", o.pose);
    // Lowered: the support takes the weight back.
    t.lift = Some(0.7);
    let o = t.run(4.0).truth.object;
    assert!(t.w.failures().is_empty(), "{:?}", t.w.failures());
    assert!(o.resting && o.height == 0.0, "{o:?}");
    assert!((o.support_force - weight).abs() < 0.02 * weight, "{o:?}");
    assert!(t.carried().abs() < 0.02 * weight, "{}", t.carried());
}

#[test]
fn two_palms_close_on_a_box_on_stands_lift_it_and_set_it_down() {
    lift_and_lower(boxed(STANDS), 25.0);
}

#[test]
fn two_palms_lift_a_table_top_off_the_ground_and_set_it_down() {
    lift_and_lower(tabled(GROUND), 20.0);
}

#[test]
fn driving_before_lifting_drags_against_the_support_friction() {
    for (w, mu, weight) in [
        (boxed(STANDS), MU_STANDS, 25.0),
        (tabled(GROUND), MU_GROUND, 20.0),
    ] {
        let mut t = closed(w);
        t.shift(0.1);
        t.run(1.0);
        // Sliding at the drive's speed: the support's friction is mu W against the motion,
        // and the palms push that much more from behind than in front.
        let (mut f, mut push, mut k) = (0.0, 0.0, 0usize);
        let x0 = t.w.output().truth.object.pose[0];
        for _ in 0..500 {
            let out = t.run(0.001);
            let o = out.truth.object;
            f += o.support_friction[0];
            for e in &out.truth.effectors {
                let a = e.palm_world[2] - core::f64::consts::FRAC_PI_2;
                push += a.cos() * e.wrench[0] - a.sin() * e.wrench[1];
            }
            k += 1;
        }
        let (f, push) = (f / k as f64, push / k as f64);
        let o = t.w.output().truth.object;
        assert!(o.pose[0] - x0 > 0.01, "dragged: {x0} -> {:?}", o.pose);
        assert!(o.resting, "{o:?}");
        assert!((f + mu * weight).abs() < 0.05 * mu * weight, "friction {f}");
        assert!(
            (push - mu * weight).abs() < 0.1 * mu * weight,
            "palms push {push}"
        );
        assert!(t.w.failures().is_empty(), "{:?}", t.w.failures());
    }
}

#[test]
fn releasing_a_resting_box_is_no_failure() {
    let mut t = closed(boxed(STANDS));
    t.open(0.03);
    let out = t.run(3.0).clone();
    assert!(t.w.failures().is_empty(), "{:?}", t.w.failures());
    assert!(out.truth.contacts.iter().all(|c| c.normal == 0.0));
    assert!(out.truth.object.resting && !out.truth.object.gone);
    assert_eq!(out.truth.object.support_force, 25.0);
    // And it closes again from open.
    t.close(0.0022);
    t.run(3.0);
    assert!(t.w.output().truth.contacts.iter().all(|c| c.normal > 25.0));
    assert!(t.w.failures().is_empty(), "{:?}", t.w.failures());
}

#[test]
fn releasing_a_lifted_box_is_a_fall() {
    let mut t = closed(boxed(STANDS));
    t.lift = Some(0.75);
    t.run(4.0);
    t.open(0.03);
    t.run(1.0);
    let f = t.w.failures();
    assert_eq!(f.len(), 1, "{f:?}");
    match &f[0].failure {
        Failure::Dropped {
            cause:
                DropCause::Fell {
                    height,
                    support_under,
                },
            ..
        } => {
            assert!(*support_under);
            // From the height it was carried at, less what it slid down the opening palms.
            assert!(*height > 0.03 && *height < 0.05, "{height}");
        }
        other => panic!("{other:?}"),
    }
    assert!(t.w.output().truth.object.gone);
    assert!(
        f[0].failure.to_string().contains("fell"),
        "{}",
        f[0].failure
    );
}

#[test]
fn a_box_dragged_off_its_stands_with_open_palms_falls_without_support() {
    let mut t = closed(boxed(STANDS));
    t.lift = Some(0.75);
    t.run(4.0);
    // Carried 0.6 m sideways, past its stands, then released.
    t.shift(0.6);
    t.run(14.0);
    assert!(t.w.failures().is_empty(), "{:?}", t.w.failures());
    assert!(!t.w.output().truth.object.support_under);
    t.open(0.03);
    t.run(1.0);
    match &t.w.failures()[0].failure {
        Failure::Dropped {
            cause: DropCause::Fell { support_under, .. },
            ..
        } => assert!(!support_under),
        other => panic!("{other:?}"),
    }
}

fn key_of(text: &str) -> String {
    match resolve(text) {
        Err(ConfigError::Invalid { path, .. }) => path,
        other => panic!("expected an error, got {other:?}"),
    }
}

#[test]
fn world_file_errors_name_their_key() {
    let boxed = |supports: &str, gap: f64| {
        world_text(
            BOX,
            ["{ face = \"minus_x\" }", "{ face = \"plus_x\" }"],
            supports,
            gap,
            0.8,
        )
    };
    // A start needs supports.
    assert_eq!(key_of(&boxed("", 0.03)), "robots[0].start");
    // Stands outside the footprint.
    let off = STANDS.replace("[-0.2, 0.15]", "[-0.4, 0.15]");
    assert_eq!(key_of(&boxed(&off, 0.03)), "supports[0].points[1]");
    // Stands all elsewhere are a place to set it down; the object must still start on some.
    let away = STANDS.replace(
        "points = [[0.2, 0.15], [-0.2, 0.15], [0.2, -0.15], [-0.2, -0.15]]",
        "points = [[5.2, 0.15], [4.8, 0.15]]",
    );
    assert_eq!(key_of(&boxed(&away, 0.03)), "supports");
    let both = format!("{STANDS}\n{away}");
    assert!(
        palanquin_plant::world_file::WorldSpec::from_toml(&boxed(&both, 0.03))
            .and_then(|w| w.resolve(1))
            .is_ok(),
        "stands under the start and a drop-off elsewhere"
    );
    // Ground with points, stands without.
    let g = GROUND.replace("friction", "points = [[0.0, 0.0]]\nfriction");
    assert_eq!(key_of(&boxed(&g, 0.03)), "supports[0].points");
    let s = STANDS.replace(
        "points = [[0.2, 0.15], [-0.2, 0.15], [0.2, -0.15], [-0.2, -0.15]]",
        "points = []",
    );
    assert_eq!(key_of(&boxed(&s, 0.03)), "supports[0].points");
    let s = STANDS.replace("friction = 0.4", "friction = -0.4");
    assert_eq!(key_of(&boxed(&s, 0.03)), "supports[0].friction");
    // A start on the object: L 0.3 m inside its station.
    let t = boxed(STANDS, 0.03).replace(
        &format!("start = [{}, 0.0", -0.8 - 0.03),
        "start = [-0.5, 0.0",
    );
    assert_eq!(key_of(&t), "robots[0].start");
    // Two starts overlapping.
    let t = boxed(STANDS, 0.03).replace(
        &format!("start = [{}, 0.0", 0.8 + 0.03),
        "start = [-1.0, 0.0",
    );
    assert_eq!(key_of(&t), "robots[1].start");
    // A start on an obstacle.
    let t = format!(
        "{}\n[[obstacles]]\ncircle = {{ centre = [-0.83, 0.3], radius = 0.1 }}\n",
        boxed(STANDS, 0.03)
    );
    assert_eq!(key_of(&t), "robots[0].start");
    // Supports without an object.
    let t = boxed(STANDS, 0.03)
        .replace(BOX, "")
        .replace("effector = \"fork\"\ngrasp = { face = \"minus_x\" }", "")
        .replace("effector = \"revolute\"\ngrasp = { face = \"plus_x\" }", "");
    assert_eq!(key_of(&t), "supports");
    // An axis out of its range.
    let t = boxed(STANDS, 0.03).replace(
        "lift = { range = [0.2, 1.0], rest_height = 0.7, bandwidth_hz = 5.0, max_speed = 0.1, max_accel = 0.5 }",
        "lift = { range = [0.2, 1.0], rest_height = 1.7, bandwidth_hz = 5.0, max_speed = 0.1, max_accel = 0.5 }",
    );
    assert_eq!(
        key_of(&t),
        "robots[1].effector.passive_revolute.lift.rest_height"
    );
}

#[test]
fn supported_worlds_are_deterministic_need_one_substep_and_read_their_axes() {
    let run = || {
        let mut t = closed(boxed(STANDS));
        t.lift = Some(0.72);
        let out = t.run(2.0).clone();
        (t.w.state_hash(), out, t.w.stability().substeps)
    };
    let (h1, out, substeps) = run();
    let (h2, _, _) = run();
    assert_eq!(h1, h2);
    assert_eq!(substeps, 1);
    // L's axis sensors are noisy (as configured), R's ideal.
    let (l, r) = (
        out.robots[0].vertical.unwrap(),
        out.robots[1].vertical.unwrap(),
    );
    let (tl, tr) = (
        out.truth.effectors[0].lift.unwrap(),
        out.truth.effectors[1].lift.unwrap(),
    );
    assert!(
        l.height != tl && (l.height - tl).abs() < 5e-4,
        "{l:?} vs {tl}"
    );
    assert_eq!(r.height, tr);
    assert_eq!(r.load, out.truth.contacts[1].vertical);
    assert!((l.load - out.truth.contacts[0].vertical).abs() < 0.25);
}

#[test]
fn an_active_arm_s_axis_follows_its_setpoint() {
    use palanquin_plant::config::{ActiveArmConfig, EffectorConfig, LiftConfig};
    let t = world_text(
        BOX,
        ["{ face = \"minus_x\" }", "{ face = \"plus_x\" }"],
        STANDS,
        0.03,
        0.8,
    );
    let mut cfg = resolve(&t).expect("world");
    cfg.robots[1].effector = EffectorConfig::ActiveArm(ActiveArmConfig {
        lift: Some(LiftConfig::default()),
        ..Default::default()
    });
    // Far from the box: its palm touches nothing.
    cfg.robots[1].initial_pose = [2.0, 0.0, core::f64::consts::PI];
    let mut w = World::new(cfg).expect("world");
    let inp = [
        RobotInput::default(),
        RobotInput {
            lift: Some(0.8),
            ..Default::default()
        },
    ];
    for _ in 0..3000 {
        w.step(w.dt(), &inp).expect("step");
    }
    let out = w.output();
    assert!((out.truth.effectors[1].lift.unwrap() - 0.8).abs() < 1e-6);
    assert!((out.robots[1].vertical.unwrap().height - 0.8).abs() < 1e-6);
    assert_eq!(out.robots[1].vertical.unwrap().load, 0.0);
    // The fork was not commanded: it stays at rest.
    assert_eq!(out.truth.effectors[0].lift, Some(0.7));
    assert!(w.failures().is_empty(), "{:?}", w.failures());
}

#[test]
fn two_palms_lift_the_board_off_its_stands_and_set_it_down() {
    const BOARD: &str = r#"
[object]
kind = "board"
length = 1.5
width = 0.5
thickness = 0.005
weight = 2.0
youngs_modulus = 0.66e9
flexural_strength = 0.7e6
friction = 0.5
crush_limit = 100.0
pose = [0.0, 0.0, 0.0]
"#;
    let stands = STANDS.replace(
        "[[0.2, 0.15], [-0.2, 0.15], [0.2, -0.15], [-0.2, -0.15]]",
        "[[0.5, 0.0], [-0.5, 0.0]]",
    );
    let t = world_text(
        BOARD,
        ["{ face = \"minus_x\" }", "{ face = \"plus_x\" }"],
        &stands,
        0.03,
        1.2,
    );
    let mut t = Team::new(World::new(resolve(&t).expect("board world")).expect("world"));
    // A light squeeze (about 5 N): the board buckles near 15 N.
    t.close(0.00027);
    t.run(3.0);
    assert!(t.w.failures().is_empty(), "{:?}", t.w.failures());
    assert!(t.w.output().truth.object.resting);
    for c in &t.w.output().truth.contacts {
        assert!(c.normal > 2.0 && c.normal < 12.0, "squeeze {c:?}");
    }
    t.lift = Some(0.75);
    let o = t.run(4.0).truth.object;
    assert!(t.w.failures().is_empty(), "{:?}", t.w.failures());
    assert!(!o.resting && (t.carried() - 2.0).abs() < 0.05, "{o:?}");
    let b = t.w.output().truth.board.expect("a board");
    assert!(
        b.end_reactions.iter().all(|r| (r - 1.0).abs() < 0.05),
        "{b:?}"
    );
    t.lift = Some(0.7);
    let o = t.run(4.0).truth.object;
    assert!(t.w.failures().is_empty(), "{:?}", t.w.failures());
    assert!(o.resting && (o.support_force - 2.0).abs() < 0.05, "{o:?}");
}

#[test]
fn palms_squeezing_too_lightly_slide_up_a_box_that_stays_on_its_stands() {
    let mut t = Team::new(boxed(STANDS));
    // About 19 N a side: mu N = 9.3 N against the 12.5 N each palm would have to carry.
    t.close(0.001);
    t.run(3.0);
    t.lift = Some(0.8);
    let out = t.run(3.0).clone();
    assert!(t.w.failures().is_empty(), "{:?}", t.w.failures());
    let o = out.truth.object;
    assert!(o.resting && o.height == 0.0, "{o:?}");
    // Each palm carries what its cone allows, the stands the rest.
    let cone: f64 = out.truth.contacts.iter().map(|c| 0.5 * c.normal).sum();
    assert!(cone < 25.0, "{cone}");
    assert!(
        (t.carried() - cone).abs() < 0.05 * cone,
        "{} vs {cone}",
        t.carried()
    );
    assert!((o.support_force - (25.0 - t.carried())).abs() < 1e-9);
}

#[test]
fn both_palms_backing_off_a_hanging_box_is_a_fall_from_the_grasps() {
    let mut t = closed(boxed(STANDS));
    t.lift = Some(0.75);
    t.run(4.0);
    // L backs off; R's palm pushes the box after it until it loses the box too.
    t.target_x[0] -= 0.03;
    t.run(1.0);
    let f = t.w.failures();
    assert_eq!(f.len(), 1, "{f:?}");
    assert!(
        matches!(
            f[0].failure,
            Failure::Dropped {
                cause: DropCause::Fell {
                    support_under: true,
                    ..
                },
                ..
            }
        ),
        "{f:?}"
    );
}

const EXP6_WHOLE: &str = include_str!("../../scenarios/worlds/exp6_whole.toml");
/// exp6's robots, in member order.
const C: usize = 0;
const B: usize = 1;
const A: usize = 2;

#[test]
fn exp6_whole_resolves_with_the_fork_under_the_board_and_stands_at_start_and_goal() {
    let cfg = resolve(EXP6_WHOLE).expect("exp6_whole");
    let Some(palanquin_plant::config::ObjectConfig::Board(board)) = &cfg.object else {
        panic!("a board");
    };
    assert_eq!(cfg.robots[A].grasp, palanquin_plant::config::Grasp::Support);
    // The board's centre from B's station, turned onto B's goal frame [4, 4, pi/2], is the
    // centre of the goal stands; the start stands straddle it now.
    let b = cfg.robots[B].station.expect("station");
    let c = board.initial_pose;
    let off = [c[0] - b[0], c[1] - b[1]];
    let goal = [4.0 - off[1], 4.0 + off[0]];
    let mid = |s: &palanquin_plant::config::SupportConfig| {
        let n = s.points.len() as f64;
        [0, 1].map(|k| s.points.iter().map(|p| p[k]).sum::<f64>() / n)
    };
    let (start, end) = (mid(&cfg.supports[0]), mid(&cfg.supports[1]));
    assert!(
        (start[0] - c[0]).hypot(start[1] - c[1]) < 2e-3,
        "{start:?} vs {c:?}"
    );
    assert!(
        (end[0] - goal[0]).hypot(end[1] - goal[1]) < 2e-3,
        "{end:?} vs {goal:?}"
    );
    // Every robot starts 2 to 3 m from its station, on a vertical axis with max_accel 0.5;
    // the fork's top at rest is the stands' top (it comes under the board touching it).
    for r in &cfg.robots {
        let (p, s) = (r.initial_pose, r.station.expect("station"));
        let d = (p[0] - s[0]).hypot(p[1] - s[1]);
        assert!((2.0..=3.0).contains(&d), "{}: {d}", r.name);
        let lift = r.effector.vertical_axis().expect("an axis");
        assert_eq!(lift.max_accel, Some(0.5), "{}", r.name);
    }
    match &cfg.robots[A].effector {
        palanquin_plant::config::EffectorConfig::ForkLift { lift, .. } => {
            assert_eq!(lift.rest_height, cfg.supports[0].height);
        }
        e => panic!("{e:?}"),
    }
    // exp6's stations and board, unchanged.
    let exp6 = resolve(include_str!("../../scenarios/worlds/exp6.toml")).expect("exp6");
    for (r, e) in cfg.robots.iter().zip(&exp6.robots) {
        assert_eq!(r.station, Some(e.initial_pose), "{}", r.name);
        assert_eq!(r.grasp, e.grasp, "{}", r.name);
    }
    assert_eq!(cfg.object, exp6.object);
    // It builds and rests on its stands, the fork away from it.
    let w = World::new(cfg).expect("world");
    let o = w.output().truth.object;
    assert!(o.resting && o.support_force == 2.0, "{o:?}");
    assert!(
        w.output()
            .truth
            .board
            .expect("board")
            .support_position
            .is_none()
    );
}

#[test]
fn a_fork_support_with_supports_is_accepted_and_one_resting_inside_the_board_refused() {
    assert!(resolve(EXP6_WHOLE).is_ok());
    // The fork's top at rest above the stands' (0.7 m): it would start inside the board.
    let high = EXP6_WHOLE.replace(
        "lift = { range = [0.2, 1.0], rest_height = 0.7, bandwidth_hz = 5.0, max_speed = 0.1, max_accel = 0.5 }  # ours (whole task",
        "lift = { range = [0.2, 1.0], rest_height = 0.71, bandwidth_hz = 5.0, max_speed = 0.1, max_accel = 0.5 }  # (",
    );
    assert_ne!(high, EXP6_WHOLE);
    assert_eq!(
        key_of(&high),
        "robots[2].effector.fork_lift.lift.rest_height"
    );
    // Below it is fine: the fork comes under the board with a gap.
    let low = high.replace("rest_height = 0.71", "rest_height = 0.68");
    assert!(resolve(&low).is_ok());
    // Still refused: a support from below under a box, and a board whose end holder
    // supports it from below instead (one end unheld).
    let t = world_text(
        BOX,
        ["{ support = [0.0, 0.0] }", "{ face = \"plus_x\" }"],
        STANDS,
        0.03,
        0.8,
    );
    assert_eq!(key_of(&t), "robots[0].grasp.support");
    let arm = EXP6_WHOLE.replace(
        "grasp = { face = \"plus_x\" }",
        "grasp = { support = [0.3, 0.0] }",
    );
    assert_eq!(key_of(&arm), "robots");
}

/// exp6_whole's team at its stations (the fork under the board's centre), B's platform
/// driven to `squeeze` m past its station (C and A hold theirs), with lift setpoints.
struct Three {
    w: World,
    b_x: f64,
    lift: [Option<f64>; 3],
}

impl Three {
    fn new() -> Self {
        let mut cfg = resolve(EXP6_WHOLE).expect("exp6_whole");
        for r in &mut cfg.robots {
            r.initial_pose = r.station.expect("station");
        }
        let w = World::new(cfg).expect("world");
        let b_x = w.output().truth.platforms[B].pose[0];
        Three {
            w,
            b_x,
            lift: [None; 3],
        }
    }

    fn run(&mut self, seconds: f64) -> &StepOutput {
        let n = (seconds / self.w.dt()).round() as usize;
        for _ in 0..n {
            let t = self.w.time();
            let pb = self.w.output().truth.platforms[B].pose;
            let inp: Vec<RobotInput> = (0..3)
                .map(|i| {
                    // Slowly (2 mm/s at most), so the squeeze builds without a kick.
                    let v = if i == B {
                        (2.0 * (self.b_x - pb[0])).clamp(-0.002, 0.002)
                    } else {
                        0.0
                    };
                    RobotInput {
                        drive: Some(DriveCommand {
                            velocity: [v, 0.0, 0.0],
                            issued_at: t,
                            timeout: None,
                            schedule: Default::default(),
                        }),
                        arm: None,
                        lift: self.lift[i],
                    }
                })
                .collect();
            self.w.step(self.w.dt(), &inp).expect("step");
        }
        self.w.output()
    }

    /// Squeezed: B's palm 0.8 mm into the board's end, about 4 N on both ends.
    fn squeezed() -> Self {
        let mut t = Three::new();
        t.b_x += 0.0008;
        let out = t.run(4.0).clone();
        assert!(t.w.failures().is_empty(), "{:?}", t.w.failures());
        for i in [B, C] {
            let n = out.truth.contacts[i].normal;
            assert!(n > 2.5 && n < 8.0, "squeeze {i}: {n}");
        }
        let o = out.truth.object;
        assert!(o.resting && (o.support_force - 2.0).abs() < 1e-9, "{o:?}");
        // The fork is under the centre, touching the board with no load.
        assert_eq!(out.truth.contacts[A].vertical, 0.0);
        assert_eq!(out.robots[A].vertical.expect("fork axis").load, 0.0);
        let b = out.truth.board.expect("board");
        assert!(
            (b.support_position.expect("fork under it") - 0.75).abs() < 0.01,
            "{b:?}"
        );
        t
    }

    fn loads(&self) -> [f64; 3] {
        [C, B, A].map(|i| self.w.output().truth.contacts[i].vertical)
    }
}

#[test]
fn two_palms_and_a_fork_lift_the_board_off_its_stands_and_set_it_down() {
    let mut t = Three::squeezed();
    let w = 2.0;
    t.lift = [Some(0.75); 3];
    let out = t.run(4.0).clone();
    assert!(t.w.failures().is_empty(), "{:?}", t.w.failures());
    let o = out.truth.object;
    assert!(!o.resting && o.support_force == 0.0, "{o:?}");
    assert!((o.height - 0.05).abs() < 1e-3, "{}", o.height);
    let [lc, lb, la] = t.loads();
    assert!((lc + lb + la - w).abs() < 0.02 * w, "{lc} + {lb} + {la}");
    assert!((o.carried - w).abs() < 0.02 * w, "{o:?}");
    // Each carries a real share; the fork's, read by its load sensor, pushes up.
    for l in [lc, lb, la] {
        assert!(l > 0.15 * w, "{:?}", t.loads());
    }
    let fork = out.robots[A].vertical.expect("fork axis");
    assert!((fork.load - la).abs() < 1e-12 && (fork.height - 0.75).abs() < 1e-3);
    let b = out.truth.board.expect("board");
    assert!(
        b.support_position.is_some() && b.stress < 0.5 * 0.7e6,
        "{b:?}"
    );
    // The fork's load is the beam's middle reaction for its displacement (the board sags
    // onto it: 5/8 of the weight for a level fork under the centre), the ends share the rest.
    assert!((la - b.centre_reaction).abs() < 0.02 * w, "{la} vs {b:?}");
    assert!((la - 0.625 * w).abs() < 0.05 * w, "{:?}", t.loads());
    assert!((lb - lc).abs() < 0.02 * w, "{:?}", t.loads());
    // Lowered: the stands take the weight back, the fork and palms none.
    t.lift = [Some(0.7); 3];
    let o = t.run(4.0).truth.object;
    assert!(t.w.failures().is_empty(), "{:?}", t.w.failures());
    assert!(o.resting && o.height == 0.0, "{o:?}");
    assert!((o.support_force - w).abs() < 0.02 * w, "{o:?}");
    assert!(
        t.loads().iter().sum::<f64>().abs() < 0.02 * w,
        "{:?}",
        t.loads()
    );
}

#[test]
fn a_fork_lowered_away_under_the_lifted_board_leaves_it_on_the_end_grasps() {
    let mut t = Three::squeezed();
    t.lift = [Some(0.75); 3];
    t.run(4.0);
    assert!(t.loads()[2] > 0.4, "{:?}", t.loads());
    // Lowered 1 cm, less than the board's sag onto it (25.6 mm): the board bends after it
    // and it still carries, less (the beam's middle reaction for -1 cm).
    t.lift[A] = Some(0.74);
    t.run(3.0);
    assert!(t.w.failures().is_empty(), "{:?}", t.w.failures());
    let la = t.loads()[2];
    let b = t.w.output().truth.board.expect("board");
    assert!(la > 0.2 && la < 1.0, "{:?}", t.loads());
    assert!((la - b.centre_reaction).abs() < 0.04, "{la} vs {b:?}");
    // Lowered 10 cm: away from it.
    t.lift[A] = Some(0.65);
    let out = t.run(3.0).clone();
    assert!(t.w.failures().is_empty(), "{:?}", t.w.failures());
    let o = out.truth.object;
    assert!(!o.resting && (o.height - 0.05).abs() < 1e-3, "{o:?}");
    let [lc, lb, la] = t.loads();
    assert_eq!(la, 0.0);
    assert!((lc + lb - 2.0).abs() < 0.04, "{lc} + {lb}");
    assert!((lc - lb).abs() < 0.1, "{lc} vs {lb}");
    // The beam on its ends alone: no centre reaction, the bending within the limit.
    let b = out.truth.board.expect("board");
    assert_eq!(b.centre_reaction, 0.0, "{b:?}");
    assert!(b.stress > 0.0 && b.stress < 0.7e6, "{b:?}");
    // Raised again, the fork takes a share back.
    t.lift[A] = Some(0.75);
    t.run(3.0);
    assert!(t.w.failures().is_empty(), "{:?}", t.w.failures());
    assert!(t.loads()[2] > 0.4, "{:?}", t.loads());
}

#[test]
fn the_three_on_the_board_are_deterministic_and_stable_at_two_substeps() {
    let run = || {
        let mut t = Three::squeezed();
        t.lift = [Some(0.75); 3];
        t.run(1.5);
        (t.w.state_hash(), t.w.stability().substeps, t.loads())
    };
    let (h1, n, l1) = run();
    let (h2, _, l2) = run();
    assert_eq!((h1, l1), (h2, l2));
    // The three vertical elements' damping on the 0.2 kg board (conservatively counted with
    // the fork's contact stiffness) need a second substep at 1 kHz.
    assert_eq!(n, 2);
}
