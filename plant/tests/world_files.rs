//! World files: the paper's set-ups as the repository's files, and every error a world file
//! can have, each naming its key.

use palanquin_plant::config::{EffectorConfig, Face, Grasp, ObjectConfig};
use palanquin_plant::paper::{self, EXP1_WORLD, EXP6_R, EXP6_WORLD};
use palanquin_plant::world_file::WorldSpec;

fn resolve(text: &str) -> Result<palanquin_plant::WorldConfig, String> {
    WorldSpec::from_toml(text)
        .and_then(|s| s.resolve(1))
        .map_err(|e| e.to_string())
}

fn error(text: &str) -> String {
    resolve(text).expect_err("the world should be refused")
}

#[test]
fn exp6_distances_match_the_paper() {
    let c = paper::exp6(1);
    let p: Vec<[f64; 3]> = c.robots.iter().map(|r| r.initial_pose).collect();
    let d = |a: [f64; 3], b: [f64; 3]| (a[0] - b[0]).hypot(a[1] - b[1]);
    let [r12, r13, r23] = EXP6_R;
    assert!((d(p[0], p[1]) - r12).abs() < 1e-9);
    assert!((d(p[0], p[2]) - r13).abs() < 1e-9);
    assert!((d(p[1], p[2]) - r23).abs() < 1e-9);
    // PAPER.md: about 1133 mm behind C along the C-B line and 662 mm to its side (right).
    let u = [(p[0][0] - p[1][0]) / r12, (p[0][1] - p[1][1]) / r12];
    let ca = [p[0][0] - p[2][0], p[0][1] - p[2][1]];
    let behind = ca[0] * u[0] + ca[1] * u[1];
    let right = ca[0] * u[1] - ca[1] * u[0];
    assert!(
        (behind - 1.133).abs() < 2e-3 && (right + 0.662).abs() < 2e-3,
        "{behind} {right}"
    );
    // C's revolute joint (its platform centre) is on the board's centre line, and the board
    // starts where B's palm is at its home.
    let Some(ObjectConfig::Board(board)) = &c.object else {
        panic!("exp6 carries the board")
    };
    assert!((p[0][1] - board.initial_pose[1]).abs() < 1e-12);
    let EffectorConfig::ActiveArm(arm) = &c.robots[1].effector else {
        panic!("B has the active arm")
    };
    let home = arm.geometry.home;
    let palm = palanquin_plant::math::arm_to_world(p[1], [home[0], home[1]]);
    assert!((palm[0] + 0.5 * board.length - board.initial_pose[0]).abs() < 1e-12);
    assert!((palm[1] - board.initial_pose[1]).abs() < 1e-12);
    assert_eq!(c.robots[2].grasp, Grasp::Support);
}

#[test]
fn exp1_places_the_box_between_the_palms() {
    let w = paper::exp1(1);
    assert_eq!(w.robots[0].name, "A");
    assert!(
        (w.robots[0].initial_pose[0] - 1.3).abs() < 1e-12,
        "paper: r12"
    );
    let Some(ObjectConfig::Box(b)) = &w.object else {
        panic!("exp1 carries the box")
    };
    // A's fork rests at the box's front face, pushing back (its rest pose is derived).
    let EffectorConfig::ForkLift { arm, .. } = &w.robots[0].effector else {
        panic!("A has the fork")
    };
    let palm =
        palanquin_plant::math::arm_to_world(w.robots[0].initial_pose, [arm.mount[0], arm.mount[1]]);
    assert!((palm[0] - (b.initial_pose[0] + 0.5 * b.size[0])).abs() < 1e-12);
    assert!((arm.mount[2].abs() - core::f64::consts::PI).abs() < 1e-12);
    assert_eq!(w.robots[0].grasp, Grasp::Face(Face::PlusX));
    // The same file at another seed differs only in the seed.
    let mut other = paper::exp1(2);
    other.seed = 1;
    assert_eq!(other, w);
}

/// exp1.toml with `from` replaced by `to` (the replaced text must be in the file).
fn exp1_with(from: &str, to: &str) -> String {
    assert!(EXP1_WORLD.contains(from), "exp1.toml has no `{from}`");
    EXP1_WORLD.replacen(from, to, 1)
}

#[test]
fn a_duplicate_name_is_refused() {
    let e = error(&exp1_with("name = \"A\"", "name = \"B\""));
    assert!(e.contains("robots[1].name") && e.contains("already"), "{e}");
}

#[test]
fn overlapping_start_poses_are_refused() {
    let e = error(&exp1_with(
        "pose = [1.3, 0.0, 0.0]",
        "pose = [0.5, 0.2, 0.0]",
    ));
    assert!(
        e.contains("robots[1].pose") && e.contains("overlap") && e.contains("`A`"),
        "{e}"
    );
}

#[test]
fn a_grasp_point_off_the_boundary_is_refused() {
    // 85 mm inside the front face.
    let e = error(&exp1_with(
        "grasp = { face = \"plus_x\" }",
        "grasp = { at = [0.2, 0.0] }",
    ));
    assert!(
        e.contains("robots[0].grasp.at") && e.contains("not on the box's boundary"),
        "{e}"
    );
    assert!(e.contains("85 mm"), "{e}");
    // On the boundary it is accepted, and it is the face it lies on.
    let w = resolve(&exp1_with(
        "grasp = { face = \"plus_x\" }",
        "grasp = { at = [0.285, 0.05] }",
    ))
    .unwrap();
    assert_eq!(w.robots[0].grasp, Grasp::Face(Face::PlusX));
    // Past the face's end.
    let e = error(&exp1_with(
        "grasp = { face = \"plus_x\" }",
        "grasp = { face = \"plus_x\", along = 0.4 }",
    ));
    assert!(e.contains("robots[0].grasp.along"), "{e}");
    // A corner is no face.
    let e = error(&exp1_with(
        "grasp = { face = \"plus_x\" }",
        "grasp = { at = [0.285, 0.25] }",
    ));
    assert!(e.contains("corner"), "{e}");
    // A board is held at its ends only.
    let e = error(&EXP6_WORLD.replacen(
        "grasp = { face = \"plus_x\" }",
        "grasp = { face = \"plus_y\" }",
        1,
    ));
    assert!(
        e.contains("robots[0].grasp.face") && e.contains("board"),
        "{e}"
    );
    // No form, or two.
    let e = error(&exp1_with(
        "grasp = { face = \"plus_x\" }",
        "grasp = { face = \"plus_x\", support = [0.0, 0.0] }",
    ));
    assert!(
        e.contains("robots[0].grasp") && e.contains("exactly one"),
        "{e}"
    );
}

#[test]
fn an_object_nobody_can_hold_is_refused() {
    // Both on the rear face is refused by the plant (one face, one palm); front and side
    // squeeze nothing.
    let e = error(&exp1_with(
        "grasp = { face = \"plus_x\" }",
        "grasp = { face = \"plus_y\" }",
    ));
    assert!(e.contains("nobody can hold the box"), "{e}");
    // A board held at one end only.
    let text = EXP6_WORLD.replacen(
        "grasp = { face = \"plus_x\" }",
        "grasp = { support = [0.5, 0.0] }",
        1,
    );
    let e = error(&text);
    assert!(e.contains("nobody can hold the board"), "{e}");
}

#[test]
fn an_active_arm_must_reach_its_grasp_at_home() {
    // B 10 cm back: its palm at home is 100 mm short of the box's rear face.
    let text = exp1_with("pose = [0.0, 0.0, 0.0]", "pose = [-0.1, 0.0, 0.0]").replacen(
        "placed_by = \"B\"",
        "pose = [0.853, -0.254, 0.0]",
        1,
    );
    let e = error(&text);
    assert!(
        e.contains("robots[1].pose") && e.contains("100 mm from its grasp point"),
        "{e}"
    );
    // Only an active arm's home places the object.
    let e = error(&exp1_with("placed_by = \"B\"", "placed_by = \"A\""));
    assert!(
        e.contains("object.placed_by") && e.contains("no active arm"),
        "{e}"
    );
    let e = error(&exp1_with("placed_by = \"B\"", "placed_by = \"Q\""));
    assert!(e.contains("object.placed_by") && e.contains("`Q`"), "{e}");
}

#[test]
fn unknown_hardware_names_are_refused_with_what_is_defined() {
    let e = error(&exp1_with("platform = \"xr4000\"", "platform = \"xr5000\""));
    assert!(
        e.contains("robots[0].platform") && e.contains("labmate, xr4000"),
        "{e}"
    );
    let e = error(&exp1_with("effector = \"fork\"", "effector = \"spoon\""));
    assert!(
        e.contains("robots[0].effector") && e.contains("spoon"),
        "{e}"
    );
    let e = error(&exp1_with(
        "range_sensor = \"sonar\"",
        "range_sensor = \"lidar\"",
    ));
    assert!(e.contains("robots[0].range_sensor"), "{e}");
    // A fork-lift without its lift.
    let e = error(&exp1_with(
        "lift = { range = [0.2, 1.0], rest_height = 0.7, bandwidth_hz = 5.0, max_speed = 0.1 }",
        "",
    ));
    assert!(e.contains("effectors.fork.lift"), "{e}");
    // A typo is a parse error with its line.
    let e = error(&exp1_with("palm_mass = 2.0", "palm_mas = 2.0"));
    assert!(e.contains("palm_mas") && e.contains("line"), "{e}");
}

#[test]
fn a_placed_object_can_move_with_its_team() {
    // The whole exp1 world shifted by (2, 1): the box given by its pose instead of B's arm.
    let w = paper::exp1(1);
    let Some(ObjectConfig::Box(b)) = &w.object else {
        panic!("box")
    };
    let text = exp1_with("pose = [1.3, 0.0, 0.0]", "pose = [3.3, 1.0, 0.0]")
        .replacen("pose = [0.0, 0.0, 0.0]", "pose = [2.0, 1.0, 0.0]", 1)
        .replacen(
            "placed_by = \"B\"",
            &format!(
                "pose = [{:?}, {:?}, 0.0]",
                b.initial_pose[0] + 2.0,
                b.initial_pose[1] + 1.0
            ),
            1,
        );
    let moved = resolve(&text).unwrap();
    for (a, m) in w.robots.iter().zip(&moved.robots) {
        assert!((m.initial_pose[0] - a.initial_pose[0] - 2.0).abs() < 1e-12);
        let (EffectorConfig::ForkLift { arm: x, .. }, EffectorConfig::ForkLift { arm: y, .. }) =
            (&a.effector, &m.effector)
        else {
            continue;
        };
        for k in 0..3 {
            assert!((x.mount[k] - y.mount[k]).abs() < 1e-9, "{k}");
        }
    }
}

#[test]
fn palms_side_by_side_on_one_face_of_a_box_are_held_unless_they_overlap() {
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/worlds/panel8.toml"),
    )
    .unwrap();
    // The panel's world: three palms on each long face, 0.8 m apart.
    let w = resolve(&text).unwrap();
    let on = |f: Face| {
        w.robots
            .iter()
            .filter(|r| r.grasp == Grasp::Face(f))
            .count()
    };
    assert_eq!((on(Face::PlusY), on(Face::MinusY)), (3, 3));
    // Palms of 1 m on the same layout: C's and D's, 0.8 m apart on the +y face, overlap.
    let long = text.replace("contact_length = 0.25", "contact_length = 1.0");
    assert_ne!(long, text);
    let e = error(&long);
    assert!(
        e.contains("robots[3].grasp")
            && e.contains("overlaps robot C")
            && e.contains("800 mm apart")
            && e.contains("need 1000 mm"),
        "{e}"
    );
}

const MARCH16: &str = include_str!("../../scenarios/worlds/march16.toml");

#[test]
fn a_world_without_object_is_a_marching_team_without_effectors() {
    let w = resolve(MARCH16).unwrap();
    assert_eq!(w.robots.len(), 16);
    assert!(w.object.is_none());
    assert!(w.robots.iter().all(|r| r.effector == EffectorConfig::None));
    assert!(w.robots.iter().all(|r| r.grasp == Grasp::None));
    // Escort: a robot without effector beside a team that carries the box.
    let escort = format!(
        "{EXP1_WORLD}\n[[robots]]\nname = \"C\"\npose = [0.6, 2.0, 0.0]\nplatform = \"xr4000\"\n"
    );
    let w = resolve(&escort).unwrap();
    assert_eq!(w.robots.len(), 3);
    assert_eq!(w.robots[2].effector, EffectorConfig::None);
    assert!(matches!(w.robots[1].effector, EffectorConfig::ActiveArm(_)));
    assert!(matches!(w.object, Some(ObjectConfig::Box(_))));
}

#[test]
fn effectors_grasps_and_objects_must_match() {
    let first = "platform = \"xr4000\"\n";
    // An effector in a world without object.
    let e = error(&MARCH16.replacen(first, "platform = \"xr4000\"\neffector = \"fork\"\n", 1));
    assert!(
        e.contains("robots[0].effector") && e.contains("no [object]"),
        "{e}"
    );
    // A grasp without effector.
    let e = error(&MARCH16.replacen(
        first,
        "platform = \"xr4000\"\ngrasp = { face = \"plus_x\" }\n",
        1,
    ));
    assert!(
        e.contains("robots[0].grasp") && e.contains("without effector"),
        "{e}"
    );
    // An effector without grasp where there is an object to hold.
    let e = error(&exp1_with("grasp = { face = \"minus_x\" }", ""));
    assert!(
        e.contains("robots[1].grasp") && e.contains("missing"),
        "{e}"
    );
    // The resolved world's own check, for a config written by hand.
    let mut w = paper::exp1(1);
    w.robots[0].effector = EffectorConfig::None;
    let e = w.validate().unwrap_err().to_string();
    assert!(
        e.contains("robots[0].grasp") && e.contains("grasp must be none"),
        "{e}"
    );
    let mut w = paper::exp1(1);
    w.object = None;
    let e = w.validate().unwrap_err().to_string();
    assert!(
        e.contains("robots[0].grasp") && e.contains("no object"),
        "{e}"
    );
}

const TABLE6: &str = include_str!("../../scenarios/worlds/table6.toml");

#[test]
fn the_round_table_is_held_at_its_rim_by_six_arms() {
    let w = resolve(TABLE6).unwrap();
    let Some(ObjectConfig::Table(t)) = &w.object else {
        panic!("a table: {:?}", w.object)
    };
    assert_eq!(w.robots.len(), 6);
    // B's arm at home places the centre one radius beyond its palm.
    assert!((t.initial_pose[0] - (0.568 + t.radius)).abs() < 1e-9);
    for r in &w.robots {
        let Grasp::Rim(a) = r.grasp else {
            panic!("{}: {:?}", r.name, r.grasp)
        };
        // Every palm at home is on the rim at its angle, pushing at the centre.
        let p = r.initial_pose;
        let (s, c) = p[2].sin_cos();
        let palm = [p[0] + c * 0.568 + s * 0.254, p[1] + s * 0.568 - c * 0.254];
        let on = [
            t.initial_pose[0] + t.radius * a.cos(),
            t.initial_pose[1] + t.radius * a.sin(),
        ];
        let gap = (palm[0] - on[0]).hypot(palm[1] - on[1]);
        assert!(gap < 1e-3, "{}: {:.2} mm off the rim", r.name, gap * 1e3);
    }
}

#[test]
fn rim_grasps_are_checked_by_key() {
    // A rim on a box.
    let e = error(&exp1_with(
        "grasp = { face = \"plus_x\" }",
        "grasp = { rim = 0.0 }",
    ));
    assert!(
        e.contains("robots[0].grasp.rim") && e.contains("no rim"),
        "{e}"
    );
    // A face on the table.
    let e = error(&TABLE6.replacen("grasp = { rim = 0.0 }", "grasp = { face = \"plus_x\" }", 1));
    assert!(
        e.contains("robots[1].grasp.face") && e.contains("no faces"),
        "{e}"
    );
    // A point off the rim (50 mm inside), and the same point on it.
    let e = error(&TABLE6.replacen("grasp = { rim = 0.0 }", "grasp = { at = [0.55, 0.0] }", 1));
    assert!(
        e.contains("robots[1].grasp.at") && e.contains("not on the table's rim: 50 mm"),
        "{e}"
    );
    let on = resolve(&TABLE6.replacen("grasp = { rim = 0.0 }", "grasp = { at = [0.6, 0.0] }", 1))
        .unwrap();
    assert_eq!(on.robots[1].grasp, Grasp::Rim(0.0));
    // Both `rim` and `at`.
    let e = error(&TABLE6.replacen(
        "grasp = { rim = 0.0 }",
        "grasp = { rim = 0.0, at = [0.6, 0.0] }",
        1,
    ));
    assert!(
        e.contains("robots[1].grasp") && e.contains("exactly one"),
        "{e}"
    );
    // A support under a table.
    let e = error(&TABLE6.replacen(
        "grasp = { rim = 0.0 }",
        "grasp = { support = [0.0, 0.0] }",
        1,
    ));
    assert!(e.contains("robots[1].grasp.support"), "{e}");
}

#[test]
fn a_table_held_on_one_half_of_its_rim_is_refused() {
    // Only three of the six, at 0, 60 and 120 degrees (the others escort it): a 240-degree gap.
    let mut text = TABLE6.to_string();
    for (n, a) in [
        ("B", "3.141592653589793"),
        ("E", "-2.0943951023931953"),
        ("F", "-1.0471975511965976"),
    ] {
        let grasp = format!("effector = \"arm\"\ngrasp = {{ rim = {a} }}");
        assert!(text.contains(&grasp), "{n}");
        text = text.replacen(&grasp, "", 1);
    }
    let text = text.replace("placed_by = \"B\"", "pose = [1.168, -0.254, 0.0]");
    let e = error(&text);
    assert!(
        e.contains("nobody can hold the table") && e.contains("gap of 240 deg"),
        "{e}"
    );
    // Two opposite palms squeeze it as a box's two faces: held.
    let two = TABLE6
        .replacen(
            "effector = \"arm\"\ngrasp = { rim = 1.0471975511965976 }",
            "",
            1,
        )
        .replacen(
            "effector = \"arm\"\ngrasp = { rim = 2.0943951023931953 }",
            "",
            1,
        )
        .replacen(
            "effector = \"arm\"\ngrasp = { rim = -2.0943951023931953 }",
            "",
            1,
        )
        .replacen(
            "effector = \"arm\"\ngrasp = { rim = -1.0471975511965976 }",
            "",
            1,
        );
    let w = resolve(&two).unwrap();
    let held = w.robots.iter().filter(|r| r.grasp != Grasp::None).count();
    assert_eq!(held, 2);
}

#[test]
fn palms_on_the_rim_must_not_overlap() {
    // Neighbours at 60 degrees on a 0.6 m rim are 0.6 m apart: palms of 0.7 m overlap.
    let long = TABLE6.replace("contact_length = 0.25", "contact_length = 0.7");
    assert_ne!(long, TABLE6);
    let e = error(&long);
    assert!(
        e.contains("robots[2].grasp")
            && e.contains("overlaps robot A's on the rim")
            && e.contains("600 mm apart")
            && e.contains("need 700 mm"),
        "{e}"
    );
}
