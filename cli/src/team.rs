//! The team a scenario describes: the world, each member's core configuration and the mission.
//!
//! [`build`] is the one place where a scenario becomes [`RobotConfig`]s and a [`Mission`]:
//! `palanquin sim` steps these cores in one process, `palanquin run` and `palanquin export`
//! write them into the daemons' files. Every choice that is ours rather than the paper's is
//! commented where it is made.

use crate::scenario::{self, Scenario};
use palanquin_arm_fw::ArmGeometry;
use palanquin_follower::{DEFAULT_STOP_DURATION_S, DiffReference, FollowerConfig, PlatformKind};
use palanquin_formation::drive::LookAhead;
use palanquin_formation::member::Offset;
use palanquin_formation::obstacle::Obstacle;
use palanquin_formation::pose::{Pose2, arm_to_body};
use palanquin_leader::path::TurnSpec;
use palanquin_leader::planner::PlannerConfig;
use palanquin_leader::profile::{Limits, MemberLimits};
use palanquin_leader::route::FootCircle;
use palanquin_plant::WorldConfig;
use palanquin_plant::config::EffectorConfig;
use palanquin_proto::message as m;
use palanquin_robot::detect::DetectConfig;
use palanquin_robot::{MemberTask, Mission, RobotConfig, RobotCore};
use thiserror::Error;

/// The team starts moving this long after every member has been heard; the grasp closes in
/// the meantime (in under 0.5 s), and the arm and force metrics count from then on, s.
pub const START_DELAY_S: f64 = 1.0;

/// Why a scenario does not make a team.
#[derive(Debug, Error)]
pub enum BuildError {
    /// A robot could not be configured.
    #[error("robot {0}: {1}")]
    Robot(String, String),
    /// The whole task's approach has no plan from the world's start poses.
    #[error("task.whole: no approach from the robots' start poses to their stations: {0}")]
    Approach(String),
}

/// One member: its name in the world, its core's configuration and what the runners need.
#[derive(Clone, Debug)]
pub struct Member {
    /// The world robot's name (the paper's letter); member id = index + 1.
    pub name: String,
    /// The core's configuration (follower, planner, detection, timeouts).
    pub config: RobotConfig,
    /// Arm home (x_a, y_a) in the arm frame: the tracked point of a differential drive.
    pub home: [f64; 2],
    /// Whether its range scans are searched for obstacles.
    pub detects: bool,
    /// Its clock's offset from simulation time, ns, and drift (fraction).
    pub clock_offset_ns: i64,
    /// Clock drift, dimensionless (ppm * 1e-6).
    pub clock_drift: f64,
}

/// A scenario's team at one seed.
#[derive(Clone, Debug)]
pub struct Team {
    /// The world (the plant's configuration).
    pub world: WorldConfig,
    /// Index of the initial leader.
    pub leader: usize,
    /// Index of the robot whose platform is the formation frame.
    pub frame: usize,
    /// The task every member is given.
    pub mission: Mission,
    /// The members, in the world's order.
    pub members: Vec<Member>,
    /// Every obstacle, and whether the initial leader knows it.
    pub obstacles: Vec<(Obstacle, bool)>,
    /// The whole task's settings, when the scenario runs one (`[task.whole]`).
    pub whole: Option<palanquin_robot::core::WholeTask>,
    /// The approach from the world's start poses to the stations, when a whole task's
    /// robots start elsewhere (every robot plans it alike).
    pub approach: Option<palanquin_leader::approach::ApproachProblem>,
}

/// Builds `scn`'s team at `seed` (the seed varies the world's random parts).
pub fn build(scn: &Scenario, seed: u64) -> Result<Team, BuildError> {
    let wcfg = scn.world(seed);
    let names: Vec<String> = wcfg.robots.iter().map(|r| r.name.clone()).collect();
    let li = names
        .iter()
        .position(|n| *n == scn.task.leader)
        .ok_or_else(|| BuildError::Robot(scn.task.leader.clone(), "not in the world".into()))?;
    let frame_name = scn.task.frame.as_deref().unwrap_or(&scn.task.leader);
    let fi = names
        .iter()
        .position(|n| n == frame_name)
        .ok_or_else(|| BuildError::Robot(frame_name.into(), "not in the world".into()))?;
    // The formation frame: the frame robot's start pose.
    let lpose = station(&wcfg.robots[fi]);
    let obstacles = scn.obstacles(&wcfg);
    let margin = scn.task.limit_margin;

    // Members: nominal offsets from the initial poses, plus the scenario's estimate errors.
    let mut members = Vec::new();
    let mut limits = Vec::new();
    let mut footprint = Vec::new();
    let mut homes = Vec::new();
    for (i, rc) in wcfg.robots.iter().enumerate() {
        let ms = scn.member(&rc.name);
        let mut offset = scenario::offset_of(lpose, station(rc));
        footprint.push(FootCircle {
            center: [offset.x, offset.y],
            radius: rc.platform.footprint_radius,
        });
        if let Some(ms) = ms {
            if let Some(f) = ms.formation {
                offset = Offset {
                    x: f[0],
                    y: f[1],
                    psi: f[2],
                };
            }
            offset.x += ms.offset_error[0];
            offset.y += ms.offset_error[1];
            offset.psi += ms.offset_error[2];
        }
        let omni = rc.platform.drive.is_omni();
        let (arm, home, setpoint) = match &rc.effector {
            EffectorConfig::ActiveArm(a) => {
                let g: ArmGeometry = a.geometry;
                let mode = ms.and_then(|m| m.arm_mode).unwrap_or(m::ArmMode::Stiffness);
                let k = ms.and_then(|m| m.stiffness).unwrap_or([
                    [350.0, 0.0, 0.0],
                    [0.0, 525.0, 0.0],
                    [0.0, 0.0, 90.0],
                ]);
                let pre = ms.and_then(|m| m.preload).unwrap_or([0.0, 44.0, 0.0]);
                let f = ms.and_then(|m| m.force).unwrap_or(pre);
                let wr = |w: [f64; 3]| m::Wrench {
                    fx: w[0] as f32,
                    fy: w[1] as f32,
                    mz: w[2] as f32,
                };
                let sp = m::ArmSetpoint {
                    mode,
                    x0: m::ArmPose {
                        x_a: g.home[0] as f32,
                        y_a: g.home[1] as f32,
                        theta_a: g.home[2] as f32,
                    },
                    stiffness: m::Stiffness {
                        k: k.map(|r| r.map(|v| v as f32)),
                    },
                    preload: wr(pre),
                    force: wr(f),
                };
                (m::ArmKind::Active, [g.home[0], g.home[1]], sp)
            }
            EffectorConfig::PassiveRevolute(_)
            | EffectorConfig::ForkLift { .. }
            | EffectorConfig::None => {
                let kind = match rc.effector {
                    EffectorConfig::ForkLift { .. } => m::ArmKind::Fork,
                    EffectorConfig::PassiveRevolute(_) => m::ArmKind::PassiveRevolute,
                    _ => m::ArmKind::None,
                };
                // Without a compliant arm a differential drive tracks a point 0.5 m ahead.
                (
                    kind,
                    [0.0, 0.5],
                    m::ArmSetpoint {
                        mode: m::ArmMode::Passive,
                        x0: m::ArmPose::default(),
                        stiffness: m::Stiffness::default(),
                        preload: m::Wrench::default(),
                        force: m::Wrench::default(),
                    },
                )
            }
        };
        homes.push(home);
        let tracked = if omni {
            [offset.x, offset.y]
        } else {
            let h = palanquin_formation::pose::rotate(arm_to_body(home[0], home[1]), offset.psi);
            [offset.x + h[0], offset.y + h[1]]
        };
        let p = &rc.platform;
        limits.push(MemberLimits {
            point: tracked,
            v_max: p.max_speed * margin,
            a_max: p.max_accel * margin,
            a_lat_max: p.max_accel * margin,
            omega_max: p.max_yaw_rate * margin,
        });
        members.push(MemberTask {
            id: (i + 1) as u16,
            platform: if omni {
                m::PlatformKind::Omni
            } else {
                m::PlatformKind::Diff
            },
            arm,
            offset,
            arm_setpoint: setpoint,
        });
    }
    for (c, r) in scenario::object_footprint(&wcfg, lpose) {
        footprint.push(FootCircle {
            center: c,
            radius: r,
        });
    }
    let mission = Mission {
        task_id: 1,
        initial_leader: (li + 1) as u16,
        members: members.clone(),
        start: Pose2::new(lpose[0], lpose[1], lpose[2]),
        waypoints: scn.task.waypoints.clone(),
        known_obstacles: obstacles
            .iter()
            .filter(|(_, k)| *k)
            .map(|(o, _)| *o)
            .collect(),
    };
    let s_to_ns = |s: f64| (s * 1e9).round() as u64;
    let planner = PlannerConfig {
        turn: TurnSpec {
            radius: scn.task.turn_radius_m,
            clothoid_length: scn.task.clothoid_length_m,
        },
        min_radius: scn
            .task
            .min_turn_radius_m
            .unwrap_or(0.5 * scn.task.turn_radius_m),
        limits: Limits {
            v_max: scn.task.v_max,
            a_max: scn.task.a_max,
            d_max: scn.task.a_max,
            alpha_max: scn.task.alpha_max,
            members: limits,
        },
        footprint: footprint.clone(),
        clearance: scn.task.clearance_m,
        splice_lead_ns: s_to_ns(0.3),
        spacing_ns: s_to_ns(scn.task.plan_spacing_s),
        samples: scn.task.plan_samples,
    };
    follows_tightest_turn(scn, &mission, &planner, &wcfg)?;
    let bus_period = s_to_ns(1.0 / scn.sim.bus_rate_hz);
    // The team's one stop duration T (every member comes to rest along its path with the
    // same time-scaling): the shortest that keeps each member within 0.8 of its linear and
    // yaw deceleration limits from its highest allowed speed, at least the default. Braking
    // at the limit itself needs more friction at the grasp than a frozen arm leaves (tried:
    // the box slipped after an arm-fw was killed).
    let stop_duration_s = wcfg
        .robots
        .iter()
        .flat_map(|rc| {
            let p = &rc.platform;
            [
                p.max_speed * margin / (0.8 * p.max_accel),
                p.max_yaw_rate * margin / (0.8 * p.max_yaw_accel),
            ]
        })
        .fold(DEFAULT_STOP_DURATION_S, f64::max);
    // A stop needs T / 2 of plan ahead: the horizon must hold it, with room to ride through.
    let horizon_s = scn.task.plan_spacing_s * scn.task.plan_samples.saturating_sub(1) as f64;
    if stop_duration_s / 2.0 >= horizon_s {
        return Err(BuildError::Robot(
            scn.task.leader.clone(),
            format!(
                "task.plan_samples x task.plan_spacing_s: a {horizon_s:.2} s plan horizon \
                 cannot hold the team's {stop_duration_s:.2} s stop (it needs more than half \
                 the stop's duration)"
            ),
        ));
    }
    let mut team_members = Vec::new();
    for (i, rc) in wcfg.robots.iter().enumerate() {
        let ms = scn.member(&rc.name);
        let omni = rc.platform.drive.is_omni();
        let active = matches!(rc.effector, EffectorConfig::ActiveArm(_));
        let la_on = ms.and_then(|m| m.look_ahead).unwrap_or(false) && active && !omni;
        let cfg = RobotConfig {
            id: (i + 1) as u16,
            follower: FollowerConfig {
                platform: if omni {
                    PlatformKind::Omni
                } else {
                    PlatformKind::Diff
                },
                offset: members[i].offset,
                look_ahead: LookAhead {
                    gain: ms.and_then(|m| m.look_ahead_gain).unwrap_or(1.0),
                    home: homes[i],
                    enabled: la_on,
                },
                omni_kp: 1.0,
                omni_ktheta: 1.0,
                // A differential drive that holds the object rigidly (the compliant arm) tracks
                // its arm's home as a rigid point; one whose heading is free under the object
                // (C's revolute joint) keeps its axle on its formation point.
                diff_reference: if active {
                    DiffReference::RigidPoint
                } else {
                    DiffReference::AxleTangent
                },
                odom_kp: 0.0,
                v_max: rc.platform.max_speed,
                omega_max: rc.platform.max_yaw_rate,
                stop_duration_s,
                stale_after_ns: 3 * bus_period,
                velocity_lag_s: rc.platform.lag_time_constant,
            },
            // A robot with the compliant arm and its look-ahead steers by its arm in either role
            // (the arm measures what matters: where the object is); others by odometry.
            leader_odom_kp: if la_on { 0.0 } else { 1.0 },
            planner: planner.clone(),
            detect: DetectConfig::default(),
            peer_timeout_ns: s_to_ns(scn.task.peer_timeout_s),
            start_delay_ns: s_to_ns(START_DELAY_S),
            event_repeats: 5,
            bus_rate_hz: scn.sim.bus_rate_hz,
            grant_retry_ns: s_to_ns(0.5),
        };
        RobotCore::new(cfg.clone(), mission.clone())
            .ok_or_else(|| BuildError::Robot(rc.name.clone(), "not a member".into()))?;
        team_members.push(Member {
            name: rc.name.clone(),
            config: cfg,
            home: homes[i],
            detects: ms.and_then(|m| m.detects_obstacles).unwrap_or(i != li)
                && rc.range_sensor.is_some(),
            clock_offset_ns: ms.map_or(0, |m| (m.clock_offset_s * 1e9) as i64),
            clock_drift: ms.map_or(0.0, |m| m.clock_drift_ppm * 1e-6),
        });
    }
    // The motor controllers stop a platform whose computer died with the team's scaling.
    let mut wcfg = wcfg;
    for rc in &mut wcfg.robots {
        rc.platform.watchdog_stop_s = stop_duration_s;
    }
    let has_object = wcfg.object.is_some();
    let approach = scn
        .task
        .whole
        .as_ref()
        .and_then(|_| approach_problem(&wcfg, &obstacles, APPROACH_MARGIN_M));
    // Every robot plans the same approach; one that cannot exist is the scenario's error
    // (named by robot: ids are world indices + 1).
    if let Some(p) = &approach
        && let Err(e) = palanquin_leader::approach::plan(p)
    {
        let ids: Vec<String> = names
            .iter()
            .enumerate()
            .map(|(i, n)| format!("{} = {n}", i + 1))
            .collect();
        return Err(BuildError::Approach(format!(
            "{e} (robot ids: {})",
            ids.join(", ")
        )));
    }
    Ok(Team {
        world: wcfg,
        leader: li,
        frame: fi,
        mission,
        members: team_members,
        obstacles,
        whole: scn.task.whole.as_ref().map(|w| w.settings(has_object)),
        approach,
    })
}

/// Where a robot holds its grasp (its formation place): its station when it starts elsewhere.
fn station(rc: &palanquin_plant::config::RobotConfig) -> [f64; 3] {
    rc.station.unwrap_or(rc.initial_pose)
}

/// The final stretch into a station holding the object, m, and its speed, m/s (ours: a palm
/// arrives square to its face at walking pace for a hand).
const FINAL_APPROACH_M: f64 = 0.3;
const APPROACH_SPEED: f64 = 0.1;
/// How far short of its station a robot holding the object ends its approach, m (ours: about
/// the odometry's drift over the approach).
const STANDOFF_M: f64 = 0.03;
/// Clearance the approach keeps beyond every footprint, m (ours: tracking errors of a few
/// centimetres at most at the approach's speeds).
const APPROACH_MARGIN_M: f64 = 0.05;

/// The approach of a whole task from the world's start poses to the stations, as every robot
/// is to plan it; `None` when every robot starts at its station.
fn approach_problem(
    wcfg: &WorldConfig,
    obstacles: &[(Obstacle, bool)],
    margin: f64,
) -> Option<palanquin_leader::approach::ApproachProblem> {
    use palanquin_leader::approach::{ApproachProblem, ApproachRobot, Platform};
    if wcfg.robots.iter().all(|rc| station(rc) == rc.initial_pose) {
        return None;
    }
    let object = object_obstacles(wcfg);
    let robots = wcfg
        .robots
        .iter()
        .enumerate()
        .map(|(i, rc)| {
            let st = station(rc);
            let platform = if rc.platform.drive.is_omni() {
                Platform::Omni
            } else {
                Platform::Diff
            };
            // Into the station along the grasp's inward normal (the palm square to its face);
            // a differential drive straight ahead or back, whichever is nearer.
            let normal = grasp_normal(wcfg, &rc.grasp, st);
            // The approach ends short of the station (odometry has drifted over the drive):
            // the active arms' squeeze closes the gap in the grasp, sliding the object on its
            // support against the stiff palms, rather than a platform bumping into it.
            let goal = normal.map_or(st, |n| {
                [st[0] - STANDOFF_M * n[0], st[1] - STANDOFF_M * n[1], st[2]]
            });
            let approach = normal.map_or(0.0, |n| {
                let a = palanquin_formation::pose::wrap_angle(n[1].atan2(n[0]) - st[2]);
                match platform {
                    Platform::Omni => a,
                    Platform::Diff if a.cos() >= 0.0 => 0.0,
                    Platform::Diff => std::f64::consts::PI,
                }
            });
            let p = &rc.platform;
            ApproachRobot {
                id: (i + 1) as u16,
                platform,
                start: Pose2::new(rc.initial_pose[0], rc.initial_pose[1], rc.initial_pose[2]),
                goal: Pose2::new(goal[0], goal[1], goal[2]),
                approach,
                radius: p.footprint_radius,
                // Headroom for the tracking feedback (ours: 80 % of each limit).
                max_speed: 0.8 * p.max_speed,
                max_yaw_rate: 0.8 * p.max_yaw_rate,
                max_accel: 0.8 * p.max_accel,
                max_yaw_accel: 0.8 * p.max_yaw_accel,
            }
        })
        .collect();
    let carrying = !object.is_empty();
    Some(ApproachProblem {
        robots,
        obstacles: obstacles.iter().map(|(o, _)| *o).collect(),
        object,
        margin,
        final_approach: if carrying { FINAL_APPROACH_M } else { 0.0 },
        approach_speed: APPROACH_SPEED,
    })
}

/// The object's footprint as obstacles, world frame (none for a wall or no object).
fn object_obstacles(wcfg: &WorldConfig) -> Vec<Obstacle> {
    use palanquin_plant::config::ObjectConfig;
    let rect = |pose: [f64; 3], len: f64, width: f64| Obstacle::Box {
        center: [pose[0], pose[1]],
        half_extents: [0.5 * len, 0.5 * width],
        angle: pose[2],
    };
    match &wcfg.object {
        Some(ObjectConfig::Table(t)) => vec![Obstacle::Circle {
            center: [t.initial_pose[0], t.initial_pose[1]],
            radius: t.radius,
        }],
        Some(ObjectConfig::Box(b)) => vec![rect(b.initial_pose, b.size[0], b.size[1])],
        Some(ObjectConfig::Board(b)) => vec![rect(b.initial_pose, b.length, b.width)],
        Some(ObjectConfig::Wall(_)) | None => Vec::new(),
    }
}

/// The direction (unit, world frame) a grasp is entered in from station `st`: the inward
/// normal of the face or rim point it holds; towards the object's centre for a support from
/// below (the fork slides under it); none without a grasp.
fn grasp_normal(
    wcfg: &WorldConfig,
    grasp: &palanquin_plant::config::Grasp,
    st: [f64; 3],
) -> Option<[f64; 2]> {
    use palanquin_plant::config::{Face, Grasp, ObjectConfig};
    let pose = match &wcfg.object {
        Some(ObjectConfig::Table(t)) => t.initial_pose,
        Some(ObjectConfig::Box(b)) => b.initial_pose,
        Some(ObjectConfig::Board(b)) => b.initial_pose,
        Some(ObjectConfig::Wall(_)) | None => return None,
    };
    let angle = pose[2];
    if *grasp == Grasp::Support {
        let (dx, dy) = (pose[0] - st[0], pose[1] - st[1]);
        let d = dx.hypot(dy);
        return (d > 1e-9).then(|| [dx / d, dy / d]);
    }
    // In the object's frame, pointing into it.
    let local = match grasp {
        Grasp::Face(Face::PlusX) => [-1.0, 0.0],
        Grasp::Face(Face::MinusX) => [1.0, 0.0],
        Grasp::Face(Face::PlusY) => [0.0, -1.0],
        Grasp::Face(Face::MinusY) => [0.0, 1.0],
        Grasp::Rim(a) => [-a.cos(), -a.sin()],
        Grasp::Support | Grasp::None => return None,
    };
    Some(palanquin_formation::pose::rotate(local, angle))
}

/// Every member can follow the path through the waypoints at its tightest turn (each way).
///
/// The profile slows the formation for every member's speed, acceleration and turn-rate
/// limits, so those are always kept; what slowing cannot help is geometry. A member's tracked
/// point at `(d_x, d_y)` in the frame moves along `(1 - kappa d_y, kappa d_x)`: on the inside
/// of a turn tighter than its lateral offset (`kappa d_y >= 1`) its direction of travel turns
/// more than 90 degrees from the formation's heading. A differential drive cannot drive
/// sideways and tracks a point ahead of it: it would have to turn its back on the object
/// (ours: refused for a differential drive; an omnidirectional platform follows any point).
/// Checked on the path the leader plans from the start when nothing unexpected is in the way;
/// a detour around a hidden obstacle is the planner's own (its `min_radius`).
fn follows_tightest_turn(
    scn: &Scenario,
    mission: &Mission,
    planner: &PlannerConfig,
    wcfg: &WorldConfig,
) -> Result<(), BuildError> {
    use palanquin_leader::path::Path as Route;
    let Ok(path) = Route::through(mission.start, 0.0, &mission.waypoints, &planner.turn) else {
        // The planner reports a path it cannot make when it starts (the team stops at once).
        return Ok(());
    };
    let pts = path.points();
    let left = pts.iter().map(|p| p.kappa).fold(0.0, f64::max);
    let right = pts.iter().map(|p| p.kappa).fold(0.0, f64::min);
    for ((rc, lim), mt) in wcfg
        .robots
        .iter()
        .zip(&planner.limits.members)
        .zip(&mission.members)
    {
        if mt.platform != m::PlatformKind::Diff {
            continue;
        }
        let [dx, dy] = lim.point;
        for (kappa, side) in [(left, "left"), (right, "right")] {
            if kappa * dy >= 1.0 {
                let turn = 1.0 / kappa.abs();
                let course = (kappa * dx).atan2(1.0 - kappa * dy).to_degrees().abs();
                return Err(BuildError::Robot(
                    rc.name.clone(),
                    format!(
                        "{}: task.turn_radius_m = {}: the path's tightest turn to the {side} \
                         has a {turn:.2} m radius, but this differential drive's tracked point \
                         is {:.2} m to that side of the formation frame (at [{dx:.2}, \
                         {dy:.2}] m): inside the turn's centre it would travel {course:.0} \
                         degrees off the formation's heading, backwards under the object; \
                         widen the turn or bring the member nearer the frame",
                        scn.world.file.display(),
                        scn.task.turn_radius_m,
                        dy.abs(),
                    ),
                ));
            }
        }
    }
    Ok(())
}
