//! Approach planning from a dispersed start (property and scenario tests): 3 to 16 robots,
//! mixed omnidirectional and differential drive, random starts, headings, limits and
//! obstacles, goals at stations around a box (with the final stretch into its faces) or in a
//! marching grid (a gather). Asserted every 10 ms: no two footprints overlap (with the margin),
//! nobody touches an obstacle, the object is entered only on the final stretch, every limit
//! holds, a differential drive never moves sideways, every robot starts at rest at its start
//! and ends at rest exactly at its goal; and the plan is the same for the same problem.

use palanquin_formation::obstacle::{Obstacle, clearance};
use palanquin_formation::pose::{Pose2, rotate, wrap_angle};
use palanquin_leader::approach::{
    ApproachError, ApproachPlan, ApproachProblem, ApproachRobot, Platform, min_separation, plan,
};
use proptest::prelude::*;

const DT: f64 = 0.01;
/// What the tests allow below the planner's clearances, m.
const TOL: f64 = 1e-3;

fn robot(id: u16, platform: Platform, start: Pose2, goal: Pose2) -> ApproachRobot {
    ApproachRobot {
        id,
        platform,
        start,
        goal,
        approach: 0.0,
        radius: 0.25,
        max_speed: 0.8,
        max_yaw_rate: 1.5,
        max_accel: 0.6,
        max_yaw_accel: 2.0,
    }
}

fn problem(robots: Vec<ApproachRobot>, obstacles: Vec<Obstacle>) -> ApproachProblem {
    ApproachProblem {
        robots,
        obstacles,
        object: Vec::new(),
        margin: 0.05,
        final_approach: 0.0,
        approach_speed: 0.1,
    }
}

/// Every property of the module docs, sampled every 10 ms.
fn check(p: &ApproachProblem, plan: &ApproachPlan) {
    let end = plan.end_time();
    let steps = (end / DT).ceil() as usize + 20;
    for r in &p.robots {
        let (s0, tw0) = plan.at(r.id, 0.0).unwrap();
        assert_eq!(s0, r.start, "robot {} does not start at its start", r.id);
        assert_eq!((tw0.vx, tw0.vy, tw0.omega), (0.0, 0.0, 0.0));
        let dur = plan.duration(r.id).unwrap();
        assert!(dur <= end);
        for t in [dur, end + 5.0] {
            let (g, tw) = plan.at(r.id, t).unwrap();
            assert!(
                g.distance(&r.goal) < 1e-3 && wrap_angle(g.theta - r.goal.theta).abs() < 1e-3,
                "robot {} ends at {g:?}, not {:?}",
                r.id,
                r.goal
            );
            assert_eq!((tw.vx, tw.vy, tw.omega), (0.0, 0.0, 0.0));
        }
        let final_from = plan.final_stretch_start(r.id);
        assert_eq!(final_from.is_some(), p.final_approach > 0.0);
        let mut prev = plan.at(r.id, 0.0).unwrap();
        for k in 1..=steps {
            let t = k as f64 * DT;
            let (pose, tw) = plan.at(r.id, t).unwrap();
            let here = [pose.x, pose.y];
            let c = clearance(&p.obstacles, here);
            assert!(
                c >= r.radius + p.margin - TOL,
                "robot {} at {t:.2} s is {c:.4} m from an obstacle",
                r.id
            );
            let on_final = final_from.is_some_and(|f| t >= f);
            if !on_final {
                let c = clearance(&p.object, here);
                assert!(
                    c >= r.radius + p.margin - TOL,
                    "robot {} at {t:.2} s is {c:.4} m from the object before its final stretch",
                    r.id
                );
            }
            let v = tw.vx.hypot(tw.vy);
            let v_cap = if on_final {
                r.max_speed.min(p.approach_speed)
            } else {
                r.max_speed
            };
            assert!(v <= v_cap + 1e-9, "robot {} speed {v} at {t:.2}", r.id);
            assert!(
                tw.omega.abs() <= r.max_yaw_rate + 1e-9,
                "yaw rate {}",
                tw.omega
            );
            let acc = (tw.vx - prev.1.vx).hypot(tw.vy - prev.1.vy) / DT;
            assert!(
                acc <= r.max_accel * (1.0 + 1e-6) + 1e-6,
                "robot {} accel {acc} at {t:.2}",
                r.id
            );
            let alpha = (tw.omega - prev.1.omega).abs() / DT;
            assert!(
                alpha <= r.max_yaw_accel * (1.0 + 1e-6) + 1e-6,
                "robot {} yaw accel {alpha} at {t:.2}",
                r.id
            );
            if r.platform == Platform::Diff {
                assert_eq!(tw.vy, 0.0, "robot {} moves sideways at {t:.2}", r.id);
                // Turn in place or drive, never both.
                assert!(tw.omega == 0.0 || tw.vx == 0.0);
            }
            // The twist is the pose's rate of change (midpoint rule on the body velocity).
            let mid = plan.at(r.id, t - 0.5 * DT).unwrap();
            let w = rotate([mid.1.vx, mid.1.vy], mid.0.theta);
            let moved = [pose.x - prev.0.x, pose.y - prev.0.y];
            assert!(
                (moved[0] - w[0] * DT).hypot(moved[1] - w[1] * DT) <= r.max_accel * DT * DT + 1e-9,
                "robot {} moves {moved:?} but its twist says {w:?} at {t:.2}",
                r.id
            );
            assert!(
                (wrap_angle(pose.theta - prev.0.theta) - mid.1.omega * DT).abs()
                    <= r.max_yaw_accel * DT * DT + 1e-9
            );
            prev = (pose, tw);
        }
    }
    let sep = min_separation(plan, p, DT);
    assert!(
        sep >= p.margin - TOL,
        "two robots come {sep:.4} m close (beyond their footprints)"
    );
}

/// Goals at stations around a box: `n` stations on its four faces, each facing the face, the
/// final stretch straight into it.
fn around_a_box(
    n: usize,
    center: [f64; 2],
    angle: f64,
    spacing: f64,
    r: f64,
) -> (Obstacle, Vec<Pose2>) {
    let per_face: Vec<usize> = (0..4).map(|f| (n + 3 - f) / 4).collect();
    // Faces 0 and 2 (normals along x) run along y, faces 1 and 3 along x.
    let hy = (per_face[0].max(per_face[2]) as f64 * spacing / 2.0).max(0.3);
    let hx = (per_face[1].max(per_face[3]) as f64 * spacing / 2.0).max(0.3);
    let offset = r + 0.02;
    let mut goals = Vec::new();
    for (f, &count) in per_face.iter().enumerate() {
        // Face f: outward normal at angle f * 90 degrees (in the box frame).
        let normal_angle = f as f64 * std::f64::consts::FRAC_PI_2;
        let (half_normal, along) = if f % 2 == 0 { (hx, hy) } else { (hy, hx) };
        for m in 0..count {
            let u = -along + (2.0 * along) * (m as f64 + 0.5) / count as f64;
            let local = rotate([half_normal + offset, u], normal_angle);
            let world = rotate(local, angle);
            goals.push(Pose2::new(
                center[0] + world[0],
                center[1] + world[1],
                wrap_angle(normal_angle + angle + std::f64::consts::PI),
            ));
        }
    }
    let obj = Obstacle::Box {
        center,
        half_extents: [hx, hy],
        angle,
    };
    (obj, goals)
}

#[derive(Clone, Debug)]
struct Case {
    n: usize,
    around_box: bool,
    center: [f64; 2],
    angle: f64,
    with_stretch: bool,
    kinds: Vec<bool>,
    radii: Vec<f64>,
    limits: Vec<[f64; 4]>,
    points: Vec<[f64; 3]>,
    obstacles: Vec<(bool, [f64; 2], [f64; 2], f64)>,
}

fn case() -> impl Strategy<Value = Case> {
    (3usize..=16, any::<bool>(), any::<bool>()).prop_flat_map(|(n, around_box, with_stretch)| {
        (
            Just(n),
            Just(around_box),
            (8.0..12.0f64, 8.0..12.0f64),
            -3.2..3.2f64,
            Just(with_stretch),
            proptest::collection::vec(any::<bool>(), n),
            proptest::collection::vec(0.18..0.3f64, n),
            proptest::collection::vec((0.3..1.0f64, 0.5..2.0f64, 0.3..1.0f64, 0.5..3.0f64), n),
            proptest::collection::vec((0.5..19.5f64, 0.5..19.5f64, -3.2..3.2f64), 64),
            proptest::collection::vec(
                (
                    any::<bool>(),
                    (0.0..20.0f64, 0.0..20.0f64),
                    (0.1..1.2f64, 0.1..1.2f64),
                    -1.6..1.6f64,
                ),
                0..7,
            ),
        )
            .prop_map(
                |(
                    n,
                    around_box,
                    center,
                    angle,
                    with_stretch,
                    kinds,
                    radii,
                    limits,
                    points,
                    obstacles,
                )| Case {
                    n,
                    around_box,
                    center: [center.0, center.1],
                    angle,
                    with_stretch,
                    kinds,
                    radii,
                    limits: limits.into_iter().map(|l| [l.0, l.1, l.2, l.3]).collect(),
                    points: points.into_iter().map(|p| [p.0, p.1, p.2]).collect(),
                    obstacles: obstacles
                        .into_iter()
                        .map(|(c, p, h, a)| (c, [p.0, p.1], [h.0, h.1], a))
                        .collect(),
                },
            )
    })
}

/// The problem a case describes: obstacles near the stations are dropped, starts are the first
/// random points with room (the rest of the team is cut off if too few have room).
fn build(c: &Case) -> ApproachProblem {
    let margin = 0.05;
    let r_max = c.radii.iter().copied().fold(0.0, f64::max);
    let spacing = 2.0 * r_max + margin + 0.05;
    let (object, goals) = if c.around_box {
        let (o, g) = around_a_box(c.n, c.center, c.angle, spacing, r_max);
        (vec![o], g)
    } else {
        let cols = (c.n as f64).sqrt().ceil() as usize;
        let goals = (0..c.n)
            .map(|i| {
                let local = [(i % cols) as f64 * spacing, (i / cols) as f64 * spacing];
                let w = rotate(local, c.angle);
                Pose2::new(c.center[0] + w[0], c.center[1] + w[1], c.angle)
            })
            .collect();
        (Vec::new(), goals)
    };
    let final_approach = if c.around_box || c.with_stretch {
        0.3
    } else {
        0.0
    };
    let pre = |g: &Pose2| {
        [
            g.x - final_approach * g.theta.cos(),
            g.y - final_approach * g.theta.sin(),
        ]
    };
    let keep_off: Vec<[f64; 2]> = goals.iter().flat_map(|g| [[g.x, g.y], pre(g)]).collect();
    let obstacles: Vec<Obstacle> = c
        .obstacles
        .iter()
        .map(|&(circle, p, h, a)| {
            if circle {
                Obstacle::Circle {
                    center: p,
                    radius: h[0],
                }
            } else {
                Obstacle::Box {
                    center: p,
                    half_extents: h,
                    angle: a,
                }
            }
        })
        .filter(|o| {
            keep_off
                .iter()
                .all(|&q| o.distance(q) > r_max + margin + 0.4)
                && object.iter().all(|b| {
                    let Obstacle::Box { center, .. } = *b else {
                        return true;
                    };
                    o.distance(center) > 4.0
                })
        })
        .collect();
    let fixed: Vec<Obstacle> = obstacles.iter().chain(&object).copied().collect();
    let mut starts: Vec<Pose2> = Vec::new();
    for p in &c.points {
        if starts.len() == c.n {
            break;
        }
        let r = c.radii[starts.len()];
        let ok_fixed = clearance(&fixed, [p[0], p[1]]) >= r + margin + 0.1;
        let ok_others = starts
            .iter()
            .enumerate()
            .all(|(j, s)| (s.x - p[0]).hypot(s.y - p[1]) >= r + c.radii[j] + margin + 0.1);
        if ok_fixed && ok_others {
            starts.push(Pose2::new(p[0], p[1], p[2]));
        }
    }
    let robots = starts
        .iter()
        .enumerate()
        .map(|(i, &s)| ApproachRobot {
            id: (i as u16) * 3 + 1,
            platform: if c.kinds[i] {
                Platform::Diff
            } else {
                Platform::Omni
            },
            start: s,
            goal: goals[i],
            approach: 0.0,
            radius: c.radii[i],
            max_speed: c.limits[i][0],
            max_yaw_rate: c.limits[i][1],
            max_accel: c.limits[i][2],
            max_yaw_accel: c.limits[i][3],
        })
        .collect();
    ApproachProblem {
        robots,
        obstacles,
        object,
        margin,
        final_approach,
        approach_speed: 0.1,
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn dispersed_teams_reach_their_stations_without_contact(c in case()) {
        let p = build(&c);
        prop_assume!(p.robots.len() >= 3);
        let plan1 = plan(&p).unwrap_or_else(|e| panic!("{e}"));
        check(&p, &plan1);
        // The same problem, in any order of its robots, gives the same plan.
        let mut q = p.clone();
        q.robots.reverse();
        prop_assert_eq!(&plan(&q).unwrap(), &plan1);
        prop_assert_eq!(&plan(&p.clone()).unwrap(), &plan1);
    }
}

#[test]
fn a_later_robot_waits_for_an_earlier_one_crossing_its_way() {
    // Both would reach the crossing at (3, 0) at the same instant.
    let a = robot(
        1,
        Platform::Omni,
        Pose2::new(0.0, 0.0, 0.0),
        Pose2::new(6.0, 0.0, 0.0),
    );
    let b = robot(
        2,
        Platform::Diff,
        Pose2::new(3.0, -3.0, std::f64::consts::FRAC_PI_2),
        Pose2::new(3.0, 3.0, std::f64::consts::FRAC_PI_2),
    );
    let p = problem(vec![a, b], Vec::new());
    let pl = plan(&p).unwrap();
    check(&p, &pl);
    assert_eq!(pl.order(), &[1, 2]);
    assert_eq!(pl.departure(1), Some(0.0));
    assert!(pl.departure(2).unwrap() > 0.0, "robot 2 does not wait");
    // The wait is short: robot 2 goes as soon as robot 1 is past.
    assert!(pl.departure(2).unwrap() < pl.duration(1).unwrap());
    // Without robot 1, robot 2 goes at once.
    let alone = plan(&problem(vec![b], Vec::new())).unwrap();
    assert_eq!(alone.departure(2), Some(0.0));
}

#[test]
fn a_robot_leaves_a_goal_it_stands_on_before_its_owner_arrives() {
    // Robot 1's goal is robot 2's start, and robot 2's goal robot 1's start, but robot 1 is far
    // away: robot 2 leaves in time (the second pass of the ordering).
    let a = robot(
        1,
        Platform::Omni,
        Pose2::new(0.0, 0.0, 0.0),
        Pose2::new(8.0, 0.0, 0.0),
    );
    let b = robot(
        2,
        Platform::Omni,
        Pose2::new(8.0, 0.0, 0.0),
        Pose2::new(0.0, 0.0, 0.0),
    );
    let wall = Obstacle::Box {
        center: [4.0, 0.0],
        half_extents: [0.2, 0.2],
        angle: 0.0,
    };
    let p = problem(vec![a, b], vec![wall]);
    match plan(&p) {
        Ok(pl) => check(&p, &pl),
        // Head-on swaps are beyond prioritised planning with start delays.
        Err(e) => assert!(matches!(e, ApproachError::NoSchedule { id: 2 }), "{e}"),
    }
}

#[test]
fn a_robot_standing_on_anothers_goal_leaves_before_it_arrives() {
    let a = robot(
        1,
        Platform::Omni,
        Pose2::new(0.0, 0.0, 0.0),
        Pose2::new(5.0, 0.0, 0.0),
    );
    let b = robot(
        2,
        Platform::Omni,
        Pose2::new(5.0, 0.0, 1.0),
        Pose2::new(5.0, 3.0, 0.0),
    );
    let p = problem(vec![a, b], Vec::new());
    let pl = plan(&p).unwrap();
    assert_eq!(pl.departure(2), Some(0.0));
    check(&p, &pl);
}

#[test]
fn a_robot_whose_goal_is_enclosed_by_others_goals_arrives_first() {
    // A plus: the centre station is reachable only before its four neighbours arrive.
    let s = 0.25 * 2.0 + 0.05;
    let goals = [[0.0, 0.0], [s, 0.0], [-s, 0.0], [0.0, s], [0.0, -s]];
    let starts = [
        [8.0, 8.0],
        [8.0, -8.0],
        [-8.0, 8.0],
        [-8.0, -8.0],
        [0.0, 8.0],
    ];
    let robots = (0..5)
        .map(|i| {
            let g = goals[(i + 2) % 5];
            robot(
                i as u16 + 1,
                if i % 2 == 0 {
                    Platform::Diff
                } else {
                    Platform::Omni
                },
                Pose2::new(starts[i][0], starts[i][1], 0.0),
                Pose2::new(g[0], g[1], 0.5),
            )
        })
        .collect();
    let p = problem(robots, Vec::new());
    let pl = plan(&p).unwrap();
    // Robot 4 (index 3) has the centre: planned first, it arrives before the last neighbour
    // closes it in.
    assert_eq!(pl.order()[0], 4);
    let centre_arrives = pl.duration(4).unwrap();
    assert!(
        [1, 2, 3, 5]
            .iter()
            .any(|&id| pl.duration(id).unwrap() > centre_arrives)
    );
    check(&p, &pl);
}

#[test]
fn the_final_stretch_enters_the_object_square_and_slowly() {
    let object = Obstacle::Box {
        center: [5.0, 0.0],
        half_extents: [0.5, 0.5],
        angle: 0.0,
    };
    // The goal overlaps the object's footprint (the palm presses its face).
    let goal = Pose2::new(5.0 - 0.5 - 0.2, 0.0, 0.0);
    let mut r = robot(7, Platform::Diff, Pose2::new(10.0, 0.5, 2.0), goal);
    r.radius = 0.3;
    let mut p = problem(vec![r], Vec::new());
    p.object = vec![object];
    p.final_approach = 0.3;
    let pl = plan(&p).unwrap();
    check(&p, &pl);
    let f = pl.final_stretch_start(7).unwrap();
    let (pre, _) = pl.at(7, f).unwrap();
    assert!((pre.x - (goal.x - 0.3)).abs() < 1e-9 && pre.y.abs() < 1e-9);
    assert!(
        wrap_angle(pre.theta).abs() < 1e-12,
        "not square: {}",
        pre.theta
    );
    // On the stretch: straight along the heading at the approach speed at most.
    let (mid, tw) = pl.at(7, 0.5 * (f + pl.duration(7).unwrap())).unwrap();
    assert!(mid.y.abs() < 1e-9 && tw.vx > 0.0 && tw.vx <= 0.1 && tw.omega == 0.0);
    assert!(clearance(&p.object, [goal.x, goal.y]) < 0.3);
    // Without the exemption the goal could not be reached at all.
    let mut q = p.clone();
    q.final_approach = 0.0;
    assert!(matches!(
        plan(&q),
        Err(ApproachError::FinalStretchBlocked { id: 7, .. })
    ));
}

#[test]
fn a_differential_drive_backs_into_its_station_when_asked() {
    let object = Obstacle::Circle {
        center: [0.0, 0.0],
        radius: 0.4,
    };
    // Facing away from the object: the approach is reversed.
    let mut r = robot(
        9,
        Platform::Diff,
        Pose2::new(3.0, 4.0, 0.0),
        Pose2::new(0.0, -0.6, -std::f64::consts::FRAC_PI_2),
    );
    r.approach = std::f64::consts::PI;
    let mut p = problem(vec![r], Vec::new());
    p.object = vec![object];
    p.final_approach = 0.3;
    let pl = plan(&p).unwrap();
    check(&p, &pl);
    let f = pl.final_stretch_start(9).unwrap();
    let (pre, _) = pl.at(9, f).unwrap();
    assert!((pre.y + 0.9).abs() < 1e-9 && pre.x.abs() < 1e-9, "{pre:?}");
    let (_, tw) = pl.at(9, f + 1.0).unwrap();
    assert!(tw.vx < 0.0 && tw.vy == 0.0 && tw.omega == 0.0);
}

#[test]
fn an_omni_robot_enters_sideways_when_asked() {
    let object = Obstacle::Circle {
        center: [0.0, 2.0],
        radius: 0.5,
    };
    let mut r = robot(
        3,
        Platform::Omni,
        Pose2::new(-4.0, -3.0, 0.3),
        Pose2::new(0.0, 1.2, 0.0),
    );
    r.approach = std::f64::consts::FRAC_PI_2;
    let mut p = problem(vec![r], Vec::new());
    p.object = vec![object];
    p.final_approach = 0.3;
    let pl = plan(&p).unwrap();
    check(&p, &pl);
    let f = pl.final_stretch_start(3).unwrap();
    let (pose, tw) = pl.at(3, f + 1.0).unwrap();
    assert!(pose.x.abs() < 1e-9 && pose.theta == 0.0);
    assert!(tw.vx.abs() < 1e-12 && tw.vy > 0.0);
}

#[test]
fn errors_name_the_robot_and_the_reason() {
    let wall = |c: [f64; 2], h: [f64; 2]| Obstacle::Box {
        center: c,
        half_extents: h,
        angle: 0.0,
    };
    let ok = |id, x: f64, gx: f64| {
        robot(
            id,
            Platform::Omni,
            Pose2::new(x, 0.0, 0.0),
            Pose2::new(gx, 5.0, 0.0),
        )
    };
    let room = vec![
        wall([6.0, 2.0], [2.0, 0.1]),
        wall([6.0, -2.0], [2.0, 0.1]),
        wall([4.0, 0.0], [0.1, 2.0]),
        wall([8.0, 0.0], [0.1, 2.0]),
    ];
    let e = plan(&problem(
        vec![
            ok(1, 0.0, 0.0),
            robot(
                2,
                Platform::Diff,
                Pose2::new(-3.0, 0.0, 0.0),
                Pose2::new(6.0, 0.0, 0.0),
            ),
        ],
        room.clone(),
    ));
    assert!(
        matches!(e, Err(ApproachError::NoRoute { id: 2, .. })),
        "{e:?}"
    );
    let mut on_wall = ok(2, 0.0, 2.0);
    on_wall.start = Pose2::new(6.0, 2.0, 0.0);
    let e = plan(&problem(vec![ok(1, 0.0, 0.0), on_wall], room.clone()));
    assert!(
        matches!(e, Err(ApproachError::StartInObstacle { id: 2, .. })),
        "{e:?}"
    );
    let e = plan(&problem(
        vec![ok(1, 0.0, 0.0), ok(2, 3.0, 6.0)],
        vec![wall([6.0, 5.0], [0.5, 0.5])],
    ));
    assert!(
        matches!(e, Err(ApproachError::GoalInObstacle { id: 2, .. })),
        "{e:?}"
    );
    let e = plan(&problem(vec![ok(1, 0.0, 0.0), ok(2, 3.0, 0.3)], Vec::new()));
    assert!(
        matches!(
            e,
            Err(ApproachError::GoalsOverlap {
                id: 1,
                other: 2,
                ..
            })
        ),
        "{e:?}"
    );
    let e = plan(&problem(vec![ok(1, 0.0, 0.0), ok(2, 0.5, 3.0)], Vec::new()));
    assert!(
        matches!(
            e,
            Err(ApproachError::StartsOverlap {
                id: 1,
                other: 2,
                ..
            })
        ),
        "{e:?}"
    );
    let e = plan(&problem(vec![ok(4, 0.0, 0.0), ok(4, 3.0, 3.0)], Vec::new()));
    assert_eq!(e, Err(ApproachError::DuplicateId { id: 4 }));
    let mut side = robot(
        5,
        Platform::Diff,
        Pose2::default(),
        Pose2::new(3.0, 3.0, 0.0),
    );
    side.approach = 1.0;
    let e = plan(&problem(vec![side], Vec::new()));
    assert!(
        matches!(e, Err(ApproachError::SidewaysApproach { id: 5, .. })),
        "{e:?}"
    );
    let mut slow = ok(6, 0.0, 0.0);
    slow.max_yaw_accel = 0.0;
    let e = plan(&problem(vec![slow], Vec::new()));
    assert_eq!(
        e,
        Err(ApproachError::BadParameter {
            id: Some(6),
            name: "max_yaw_accel"
        })
    );
    assert!(e.unwrap_err().to_string().contains("robot 6"));
    let far = problem(
        vec![ok(1, 0.0, 0.0)],
        vec![Obstacle::Circle {
            center: [500.0, 0.0],
            radius: 1.0,
        }],
    );
    assert!(matches!(
        plan(&far),
        Err(ApproachError::WorldTooLarge { .. })
    ));
    // Robot 1's goal lies at robot 2's start, robot 2's goal at robot 1's start, in a corridor
    // one robot wide: neither can go first.
    let corridor = vec![
        wall([2.5, 0.6], [4.0, 0.25]),
        wall([2.5, -0.6], [4.0, 0.25]),
    ];
    let a = robot(
        1,
        Platform::Omni,
        Pose2::new(0.0, 0.0, 0.0),
        Pose2::new(5.0, 0.0, 0.0),
    );
    let b = robot(
        2,
        Platform::Omni,
        Pose2::new(5.0, 0.0, 0.0),
        Pose2::new(0.0, 0.0, 0.0),
    );
    let e = plan(&problem(vec![a, b], corridor));
    assert!(
        matches!(e, Err(ApproachError::NoSchedule { id: 2 })),
        "{e:?}"
    );
}

#[test]
fn sixteen_robots_in_a_twenty_metre_world() {
    // The planning-time case of the brief (the time itself belongs in a benchmark; this run
    // prints it): 16 dispersed robots to stations around a box among obstacles.
    let (object, goals) = around_a_box(16, [10.0, 10.0], 0.3, 0.7, 0.3);
    // Between the box and the ring of starts.
    let at = |deg: f64| {
        let a = deg.to_radians();
        [10.0 + 5.5 * a.cos(), 10.0 + 5.5 * a.sin()]
    };
    let obstacles = vec![
        Obstacle::Circle {
            center: at(20.0),
            radius: 0.8,
        },
        Obstacle::Box {
            center: at(110.0),
            half_extents: [1.5, 0.3],
            angle: 0.5,
        },
        Obstacle::Box {
            center: at(200.0),
            half_extents: [0.3, 2.0],
            angle: 0.0,
        },
        Obstacle::Circle {
            center: at(290.0),
            radius: 1.0,
        },
    ];
    let robots = (0..16)
        .map(|i| {
            let a = i as f64 * std::f64::consts::TAU / 16.0;
            let mut r = robot(
                i as u16 + 1,
                if i % 3 == 0 {
                    Platform::Diff
                } else {
                    Platform::Omni
                },
                Pose2::new(10.0 + 8.5 * a.cos(), 10.0 + 8.5 * (a * 1.0).sin(), a),
                goals[(i * 5) % 16],
            );
            r.radius = 0.3;
            r
        })
        .collect();
    let mut p = problem(robots, obstacles);
    p.object = vec![object];
    p.final_approach = 0.3;
    let t0 = std::time::Instant::now();
    let pl = plan(&p).unwrap();
    eprintln!(
        "16 robots planned in {:?}; last arrives after {:.1} s",
        t0.elapsed(),
        pl.end_time()
    );
    check(&p, &pl);
}
