//! Approach planning from a dispersed start: every robot from wherever it stands to its station
//! (a grasp pose by the object, or a formation station for a marching team's gather), at the
//! same time, without touching anything or anyone.
//!
//! # What a plan guarantees
//! For every robot, a time-parameterised motion that starts at rest at its start at t = 0 and
//! ends at rest exactly at its goal (position and heading bit for bit), then holds there. At
//! every instant (not only at samples):
//! - each robot keeps `radius + margin` from every static obstacle, and from the object except
//!   on its own final stretch (its straight legs are checked every 2 cm, which bounds the
//!   shortfall between checks by `(1 cm)^2 / (2 (radius + margin))`: 0.5 mm at 10 cm);
//! - each pair keeps `r_i + r_j + margin` between centres, less [`SEPARATION_TOLERANCE`];
//! - speed, yaw rate, acceleration and yaw acceleration stay within the robot's limits (turns
//!   and drives never overlap, each is a rest-to-rest trapezoid);
//! - a `Diff` robot never moves sideways (its body `vy` is exactly 0): it turns in place, drives
//!   along its heading, turns in place; an `Omni` robot first turns in place to its goal heading
//!   and then translates with that heading held (so it reaches the final stretch square).
//!
//! # The final stretch
//! With `final_approach = d > 0`, each goal is entered by a straight drive of length `d` along
//! its approach direction (`goal.theta + approach`), at `approach_speed` at most, from a
//! pre-goal where the robot stops. The object is no obstacle on that stretch (the palm must
//! reach its face) but is one everywhere else: the route goes to the pre-goal around it.
//!
//! # How: prioritised planning in space-time
//! Robots are planned one after another; each avoids, in space and time, those planned before
//! it, and a robot that has arrived is a static obstacle to those after it.
//! - **Priority.** Goals are ranked by burial depth (0: enterable with every other goal
//!   taken; 1: enterable once the depth-0 goals are left out; ...), deepest first, then by
//!   id, so an inner station is reached before the outer ones close it in. A robot that finds
//!   no route or no schedule is promoted to the front and planning starts over (at most `2 n`
//!   times); the error is returned when the front robot itself fails.
//! - **Route.** The next robot is the first in priority whose route exists among the static
//!   obstacles, the object, the starts of the robots not planned yet (they still stand there)
//!   and the goals of those planned (they will stand there for good): grid A* on 5 cm cells
//!   with line-of-sight shortcutting (module `grid`), a polyline it drives with a stop at every
//!   corner. A start in the way into its station is left out (that robot has to leave in
//!   time), so is a goal on its own start (it has to leave before that robot arrives); when
//!   nobody has a route, so are goals in the way into its station (it has to arrive first).
//!   The check in time below decides all of these.
//! - **Schedule.** It may wait (multiples of 0.2 s) at its start, at every corner and at its
//!   pre-goal; the waits are the ones of the earliest arrival that keeps clear of every robot
//!   planned before at every instant from t = 0 (while it waits) until all have arrived (it
//!   holds at its goal): a search over (stretch between stops, chunk). Waiting at the start
//!   alone always works when nothing was left out of its route: once all earlier robots stand
//!   at their goals, which its route avoids, and since their routes avoided its start,
//!   nothing can meet it.
//! - **Clearance in time** is checked on a 20 ms grid with a bound between samples (two
//!   circles that move at most `L_i`, `L_j` between samples at distances `D0`, `D1` stay at
//!   least `(D0 + D1 - L_i - L_j) / 2` apart), refined by bisection where that bound is too
//!   weak, down to [`SEPARATION_TOLERANCE`].
//!
//! # Limits of the method
//! Prioritised planning with waits is not complete: two robots that must swap places through
//! a gap only one wide, or a ring of robots each standing on the next one's station, have no
//! plan here (an error names the robot) though a joint planner might find one. Footprints are
//! circles, so turning in place needs no room and the heading never matters to a collision.

//! Deterministic: no hash maps, no randomness, no threads; the same problem gives the same plan
//! bit for bit on every robot that computes it. Logic without IO; time is an argument.

mod grid;
mod motion;

use crate::route::segment_clear;
use motion::{Motion, Piece, drive, turn};
use palanquin_formation::drive::BodyTwist;
use palanquin_formation::obstacle::{Obstacle, clearance};
use palanquin_formation::pose::{Pose2, rotate};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// How far below `r_i + r_j + margin` two robots may come, m: the bisection of the clearance
/// check in time stops there.
pub const SEPARATION_TOLERANCE: f64 = 5e-4;
/// The largest side of the world the route grid covers (with a margin), m: 100 m is 2000 x
/// 2000 cells of 5 cm, some 100 MB while a route is searched.
pub const MAX_EXTENT: f64 = 100.0;
/// Sample step of the clearance check in time, s.
const DT: f64 = 0.02;
/// Samples per chunk; waits and the stretches between stops are whole chunks (0.2 s).
const CHUNK: usize = 10;
/// Bisection depth of the clearance check between two samples (20 ms / 2^7 = 0.16 ms).
const DEPTH: u32 = 7;

/// A platform's kinematics.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Platform {
    /// Omnidirectional: vx, vy and omega at once.
    Omni,
    /// Differential drive: vy = 0 always; it can turn in place.
    Diff,
}

/// One robot of an approach problem.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ApproachRobot {
    /// Team id.
    pub id: u16,
    /// Kinematics.
    pub platform: Platform,
    /// Where it stands at t = 0, at rest.
    pub start: Pose2,
    /// Its station (grasp pose or formation station).
    pub goal: Pose2,
    /// Direction of travel on the final stretch in the goal's body frame, rad (0: straight
    /// ahead into the goal). A `Diff` robot allows 0 or pi only.
    #[serde(default)]
    pub approach: f64,
    /// Radius of its footprint circle, m.
    pub radius: f64,
    /// Speed limit, m/s.
    pub max_speed: f64,
    /// Yaw-rate limit, rad/s.
    pub max_yaw_rate: f64,
    /// Acceleration limit, m/s^2.
    pub max_accel: f64,
    /// Yaw-acceleration limit, rad/s^2.
    pub max_yaw_accel: f64,
}

/// An approach problem: robots, the world and the rules of the final stretch.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ApproachProblem {
    /// The robots (any order; ids unique).
    pub robots: Vec<ApproachRobot>,
    /// Static obstacles.
    pub obstacles: Vec<Obstacle>,
    /// The object's footprint (an obstacle except on each robot's final stretch). Empty for a
    /// gather without an object.
    pub object: Vec<Obstacle>,
    /// Clearance kept beyond the footprints, m.
    pub margin: f64,
    /// Length of the straight final stretch into every goal, m (0: none).
    pub final_approach: f64,
    /// Speed limit on the final stretch, m/s.
    pub approach_speed: f64,
}

/// Why no plan exists. Every variant names the robot concerned.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum ApproachError {
    /// A parameter that is not finite or not positive (`id` None: a problem-wide one).
    #[error("parameter `{name}` of {} must be finite and positive", whose(.id))]
    BadParameter {
        /// The robot, or None for the problem.
        id: Option<u16>,
        /// The parameter.
        name: &'static str,
    },
    /// Two robots share an id.
    #[error("robot id {id} appears twice")]
    DuplicateId {
        /// The id.
        id: u16,
    },
    /// A differential drive asked to enter its goal sideways.
    #[error(
        "robot {id} is a differential drive: its approach must be along its heading \
         (0 or pi), not {approach:.3} rad"
    )]
    SidewaysApproach {
        /// The robot.
        id: u16,
        /// The approach it was given, rad.
        approach: f64,
    },
    /// A start within `radius + margin` of an obstacle or the object.
    #[error(
        "robot {id} starts {clearance:.3} m from an obstacle or the object; it needs {needed:.3} m"
    )]
    StartInObstacle {
        /// The robot.
        id: u16,
        /// Its clearance, m (negative: inside).
        clearance: f64,
        /// Its radius plus the margin, m.
        needed: f64,
    },
    /// A goal within `radius + margin` of a static obstacle.
    #[error("robot {id}'s goal is {clearance:.3} m from an obstacle; it needs {needed:.3} m")]
    GoalInObstacle {
        /// The robot.
        id: u16,
        /// Its clearance, m.
        clearance: f64,
        /// Its radius plus the margin, m.
        needed: f64,
    },
    /// The pre-goal lies within `radius + margin` of an obstacle or the object, or the final
    /// stretch passes within `radius + margin` of a static obstacle.
    #[error("robot {id}'s final stretch is blocked: {what}")]
    FinalStretchBlocked {
        /// The robot.
        id: u16,
        /// What blocks it.
        what: &'static str,
    },
    /// Two starts closer than `r_i + r_j + margin`.
    #[error("robot {id} starts {distance:.3} m from robot {other}; they need {needed:.3} m")]
    StartsOverlap {
        /// The robot.
        id: u16,
        /// The other robot.
        other: u16,
        /// Centre distance, m.
        distance: f64,
        /// `r_i + r_j + margin`, m.
        needed: f64,
    },
    /// Two goals closer than `r_i + r_j + margin`.
    #[error("robot {id}'s goal is {distance:.3} m from robot {other}'s; they need {needed:.3} m")]
    GoalsOverlap {
        /// The robot.
        id: u16,
        /// The other robot.
        other: u16,
        /// Centre distance, m.
        distance: f64,
        /// `r_i + r_j + margin`, m.
        needed: f64,
    },
    /// No route to the goal keeps clear of obstacles, the object, the robots still at their
    /// starts and those already at their goals (in every order the planner could try).
    #[error("robot {id} has no route to its goal: {reason}")]
    NoRoute {
        /// The robot.
        id: u16,
        /// Why.
        reason: &'static str,
    },
    /// No waits keep the robot clear of those planned before it, in any priority tried (it
    /// has to leave or arrive before another, and cannot; see the module docs).
    #[error("robot {id} finds no waits that keep it clear of the robots planned before it")]
    NoSchedule {
        /// The robot.
        id: u16,
    },
    /// Starts, goals and obstacles span more than [`MAX_EXTENT`] on a side (the route grid
    /// would not fit in memory).
    #[error("the world spans {width:.0} m x {height:.0} m; at most {MAX_EXTENT} m a side")]
    WorldTooLarge {
        /// Extent along x, m.
        width: f64,
        /// Extent along y, m.
        height: f64,
    },
}

/// "robot 3" or "the problem", for messages.
fn whose(id: &Option<u16>) -> String {
    id.map_or_else(|| String::from("the problem"), |id| format!("robot {id}"))
}

/// One robot's planned motion.
#[derive(Clone, Debug, PartialEq)]
struct RobotPlan {
    id: u16,
    motion: Motion,
    /// When it starts moving (after its wait), s.
    departs: f64,
    /// When its final stretch begins, s.
    final_from: Option<f64>,
}

/// Every robot's motion from its start to its goal.
#[derive(Clone, Debug, PartialEq)]
pub struct ApproachPlan {
    /// Sorted by id.
    robots: Vec<RobotPlan>,
    /// Ids in the order they were planned (priority).
    order: Vec<u16>,
}

impl ApproachPlan {
    fn get(&self, id: u16) -> Option<&RobotPlan> {
        self.robots
            .binary_search_by_key(&id, |r| r.id)
            .ok()
            .map(|i| &self.robots[i])
    }

    /// Pose and body-frame twist of robot `id` at `t_s` seconds from the plan's start: at rest
    /// at its start before 0, at rest at its goal after its end. None for an unknown id.
    pub fn at(&self, id: u16, t_s: f64) -> Option<(Pose2, BodyTwist)> {
        self.get(id).map(|r| {
            let (p, tw, _) = r.motion.at(t_s);
            (p, tw)
        })
    }

    /// When robot `id` arrives (at rest at its goal), s.
    pub fn duration(&self, id: u16) -> Option<f64> {
        self.get(id).map(|r| r.motion.duration())
    }

    /// When robot `id` starts to move (it waits at rest before), s.
    pub fn departure(&self, id: u16) -> Option<f64> {
        self.get(id).map(|r| r.departs)
    }

    /// When robot `id`'s final stretch begins (None: unknown id or no final stretch), s. From
    /// then on it may enter the object's footprint.
    pub fn final_stretch_start(&self, id: u16) -> Option<f64> {
        self.get(id).and_then(|r| r.final_from)
    }

    /// When the last robot arrives, s.
    pub fn end_time(&self) -> f64 {
        self.robots
            .iter()
            .map(|r| r.motion.duration())
            .fold(0.0, f64::max)
    }

    /// The ids in planning order (each one avoided those before it).
    pub fn order(&self) -> &[u16] {
        &self.order
    }

    /// The ids, ascending.
    pub fn ids(&self) -> Vec<u16> {
        self.robots.iter().map(|r| r.id).collect()
    }
}

/// The smallest gap `distance - r_i - r_j` between any two robots of `problem` over `plan`,
/// sampled every `dt` seconds from 0 to the plan's end (both included); `f64::INFINITY` with
/// fewer than two robots. Negative means two footprints overlap.
pub fn min_separation(plan: &ApproachPlan, problem: &ApproachProblem, dt: f64) -> f64 {
    let rs: Vec<(u16, f64)> = problem.robots.iter().map(|r| (r.id, r.radius)).collect();
    let end = plan.end_time();
    let steps = if dt > 0.0 {
        (end / dt).ceil() as usize
    } else {
        0
    };
    let mut min = f64::INFINITY;
    for k in 0..=steps {
        let t = (k as f64 * dt).min(end);
        let poses: Vec<Option<Pose2>> = rs
            .iter()
            .map(|(id, _)| plan.at(*id, t).map(|p| p.0))
            .collect();
        for i in 0..rs.len() {
            for j in i + 1..rs.len() {
                if let (Some(a), Some(b)) = (poses[i], poses[j]) {
                    min = min.min(a.distance(&b) - rs[i].1 - rs[j].1);
                }
            }
        }
    }
    min
}

/// Plans every robot's approach (see the module docs for what the plan guarantees).
pub fn plan(problem: &ApproachProblem) -> Result<ApproachPlan, ApproachError> {
    validate(problem)?;
    if problem.robots.is_empty() {
        return Ok(ApproachPlan {
            robots: Vec::new(),
            order: Vec::new(),
        });
    }
    let mut robots: Vec<ApproachRobot> = problem.robots.clone();
    robots.sort_by_key(|r| r.id);
    let d = problem.final_approach;
    let pre: Vec<[f64; 2]> = robots.iter().map(|r| pre_goal(r, d)).collect();
    let fixed: Vec<Obstacle> = problem
        .obstacles
        .iter()
        .chain(&problem.object)
        .copied()
        .collect();
    let field = {
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        let mut grow = |p: [f64; 2], r: f64| {
            lo = [lo[0].min(p[0] - r), lo[1].min(p[1] - r)];
            hi = [hi[0].max(p[0] + r), hi[1].max(p[1] + r)];
        };
        for (r, p) in robots.iter().zip(&pre) {
            grow([r.start.x, r.start.y], 0.0);
            grow([r.goal.x, r.goal.y], 0.0);
            grow(*p, 0.0);
        }
        for o in &fixed {
            match *o {
                Obstacle::Circle { center, radius } => grow(center, radius),
                Obstacle::Box {
                    center,
                    half_extents,
                    ..
                } => grow(center, half_extents[0].hypot(half_extents[1])),
            }
        }
        // Room to walk around whatever lies at the edge.
        let r_max = robots.iter().map(|r| r.radius).fold(0.0, f64::max);
        let m = 2.0 * (r_max + problem.margin) + 1.0;
        let (width, height) = (hi[0] - lo[0] + 2.0 * m, hi[1] - lo[1] + 2.0 * m);
        if !(width <= MAX_EXTENT && height <= MAX_EXTENT) {
            return Err(ApproachError::WorldTooLarge { width, height });
        }
        grid::Field::new([lo[0] - m, lo[1] - m], [hi[0] + m, hi[1] + m], &fixed)
    };

    let n = robots.len();
    // Burial depth of each goal: 0 when it can be entered with every other goal taken, 1 when
    // it can once those of depth 0 are left out, and so on. Deeper goals are tried first, so
    // that an inner station is reached before the outer ones close it in.
    let mut depth = vec![0usize; n];
    let mut buried: Vec<usize> = (0..n).collect();
    let mut level = 0;
    while !buried.is_empty() {
        let open: Vec<usize> = buried
            .iter()
            .copied()
            .filter(|&k| {
                let r = &robots[k];
                let discs: Vec<Obstacle> = buried
                    .iter()
                    .filter(|&&j| j != k)
                    .map(|&j| disc([robots[j].goal.x, robots[j].goal.y], robots[j].radius))
                    .collect();
                let infl = r.radius + problem.margin;
                grid::enterable(&field, &fixed, &discs, pre[k], infl)
                    && segment_clear(&discs, pre[k], [r.goal.x, r.goal.y], infl)
            })
            .collect();
        if open.is_empty() {
            // Enclosed whatever the order: the route search will say so.
            buried.iter().for_each(|&k| depth[k] = level);
            break;
        }
        open.iter().for_each(|&k| depth[k] = level);
        buried.retain(|k| !open.contains(k));
        level += 1;
    }
    let mut rank: Vec<usize> = (0..n).collect();
    rank.sort_by_key(|&k| (std::cmp::Reverse(depth[k]), k));
    let world = World {
        robots: &robots,
        pre: &pre,
        problem,
        field: &field,
        fixed: &fixed,
    };
    // Prioritised planning can fail where another priority succeeds: a robot that finds no
    // route or schedule is promoted to the front and planning starts over (at most twice per
    // robot; the promotions are part of the deterministic input to output map).
    let mut promoted: Vec<usize> = Vec::new();
    let mut restarts = 0;
    loop {
        let mut order: Vec<usize> = promoted.clone();
        order.extend(rank.iter().filter(|k| !promoted.contains(k)));
        match world.attempt(order) {
            Ok(plan) => return Ok(plan),
            Err((k, e)) => {
                if promoted.first() == Some(&k) || restarts >= 2 * n {
                    return Err(e);
                }
                promoted.retain(|&j| j != k);
                promoted.insert(0, k);
                restarts += 1;
            }
        }
    }
}

/// What every attempt at an order shares.
struct World<'a> {
    robots: &'a [ApproachRobot],
    pre: &'a [[f64; 2]],
    problem: &'a ApproachProblem,
    field: &'a grid::Field,
    fixed: &'a [Obstacle],
}

impl World<'_> {
    /// Plans the robots (indices) in the priority order given; on failure, the robot that
    /// failed and why.
    fn attempt(&self, mut unplanned: Vec<usize>) -> Result<ApproachPlan, (usize, ApproachError)> {
        let (robots, pre, problem, field, fixed) =
            (self.robots, self.pre, self.problem, self.field, self.fixed);
        let d = problem.final_approach;
        let n = robots.len();
        let mut planned: Vec<usize> = Vec::with_capacity(n);
        let mut tracks: Vec<Track> = Vec::with_capacity(n);
        let mut plans: Vec<RobotPlan> = Vec::with_capacity(n);
        while !unplanned.is_empty() {
            let mut first_err = None;
            let mut chosen = None;
            // First pass: discs as they are. Second pass, when nobody can go: the discs that block
            // a robot's own pre-goal or final stretch are dropped, and the check in time decides
            // whether it can arrive before they stand there (or after they left).
            'passes: for relaxed in [false, true] {
                for (pos, &k) in unplanned.iter().enumerate() {
                    let discs = discs_for(k, robots, pre, &unplanned, &planned, problem, relaxed);
                    match local_motion(&robots[k], pre[k], d, problem, field, fixed, &discs) {
                        Ok(m) => {
                            chosen = Some((pos, k, m));
                            break 'passes;
                        }
                        Err(e) => {
                            first_err.get_or_insert((k, e));
                        }
                    }
                }
            }
            let Some((pos, k, local)) = chosen else {
                return Err(first_err.expect("an unplanned robot reported why it failed"));
            };
            unplanned.remove(pos);
            let r = &robots[k];
            let blocks = blocks_of(&local, r.radius);
            let goal = [r.goal.x, r.goal.y];
            let waits = schedule(&blocks, goal, r.radius, &tracks, problem.margin)
                .ok_or((k, ApproachError::NoSchedule { id: r.id }))?;
            let mut pieces = Vec::with_capacity(local.pieces().len() + 2 * blocks.len());
            for (b, &w) in blocks.iter().zip(&waits) {
                if w > 0 {
                    pieces.push(Piece::Hold {
                        pose: b.track.motion.start(),
                        duration: (w * CHUNK) as f64 * DT,
                    });
                }
                pieces.extend_from_slice(b.track.motion.pieces());
            }
            let motion = Motion::new(r.start, pieces);
            tracks.push(Track::new(motion.clone(), r.radius));
            planned.push(k);
            plans.push(RobotPlan {
                id: r.id,
                departs: (waits.first().copied().unwrap_or(0) * CHUNK) as f64 * DT,
                final_from: if d > 0.0 {
                    motion.last_drive_start()
                } else {
                    None
                },
                motion,
            });
        }
        let order = plans.iter().map(|p| p.id).collect();
        plans.sort_by_key(|p| p.id);
        Ok(ApproachPlan {
            robots: plans,
            order,
        })
    }
}

/// The discs robot `k` routes around: the others still at their starts, the planned ones at
/// their goals, each a hair smaller than its footprint so that goals exactly
/// `r_i + r_j + margin` apart are reachable (the check in time has its own tolerance). Left
/// out, because the check in time decides them: a start in the way into `k`'s station (that
/// robot has to leave before `k` arrives), a goal covering `k`'s start (`k` has to leave
/// before its owner arrives) and, when `relaxed`, a goal in the way into `k`'s station (`k`
/// has to arrive before its owner).
fn discs_for(
    k: usize,
    robots: &[ApproachRobot],
    pre: &[[f64; 2]],
    unplanned: &[usize],
    planned: &[usize],
    problem: &ApproachProblem,
    relaxed: bool,
) -> Vec<Obstacle> {
    let me = &robots[k];
    let infl = me.radius + problem.margin;
    let blocks_goal = |o: &Obstacle| {
        !segment_clear(
            std::slice::from_ref(o),
            pre[k],
            [me.goal.x, me.goal.y],
            infl,
        )
    };
    let covers_start = |o: &Obstacle| o.distance([me.start.x, me.start.y]) < infl;
    // A robot still standing in the way into the station only has to leave in time.
    let waiting = unplanned
        .iter()
        .filter(|&&j| j != k)
        .map(|&j| disc([robots[j].start.x, robots[j].start.y], robots[j].radius))
        .filter(|o| !blocks_goal(o));
    let arrived = planned
        .iter()
        .map(|&j| disc([robots[j].goal.x, robots[j].goal.y], robots[j].radius))
        .filter(|o| !(covers_start(o) || (relaxed && blocks_goal(o))));
    waiting.chain(arrived).collect()
}

fn disc(center: [f64; 2], radius: f64) -> Obstacle {
    Obstacle::Circle {
        center,
        radius: radius - 1e-9,
    }
}

/// Direction of travel on the final stretch, world frame.
fn approach_dir(r: &ApproachRobot) -> [f64; 2] {
    let a = r.goal.theta + r.approach;
    [a.cos(), a.sin()]
}

fn pre_goal(r: &ApproachRobot, d: f64) -> [f64; 2] {
    let u = approach_dir(r);
    [r.goal.x - d * u[0], r.goal.y - d * u[1]]
}

fn validate(p: &ApproachProblem) -> Result<(), ApproachError> {
    let fin = |x: f64| x.is_finite();
    let pos = |x: f64| x.is_finite() && x > 0.0;
    let bad = |id, name| Err(ApproachError::BadParameter { id, name });
    if !(fin(p.margin) && p.margin >= 0.0) {
        return bad(None, "margin");
    }
    if !(fin(p.final_approach) && p.final_approach >= 0.0) {
        return bad(None, "final_approach");
    }
    if p.final_approach > 0.0 && !pos(p.approach_speed) {
        return bad(None, "approach_speed");
    }
    let mut ids: Vec<u16> = p.robots.iter().map(|r| r.id).collect();
    ids.sort_unstable();
    if let Some(w) = ids.windows(2).find(|w| w[0] == w[1]) {
        return Err(ApproachError::DuplicateId { id: w[0] });
    }
    let fixed: Vec<Obstacle> = p.obstacles.iter().chain(&p.object).copied().collect();
    for r in &p.robots {
        let id = Some(r.id);
        for (name, x) in [
            ("radius", r.radius),
            ("max_speed", r.max_speed),
            ("max_yaw_rate", r.max_yaw_rate),
            ("max_accel", r.max_accel),
            ("max_yaw_accel", r.max_yaw_accel),
        ] {
            if !pos(x) {
                return bad(id, name);
            }
        }
        for (name, x) in [
            ("start", r.start.x + r.start.y + r.start.theta),
            ("goal", r.goal.x + r.goal.y + r.goal.theta),
            ("approach", r.approach),
        ] {
            if !fin(x) {
                return bad(id, name);
            }
        }
        if r.platform == Platform::Diff && r.approach.sin().abs() > 1e-9 {
            return Err(ApproachError::SidewaysApproach {
                id: r.id,
                approach: r.approach,
            });
        }
        let needed = r.radius + p.margin;
        let c = clearance(&fixed, [r.start.x, r.start.y]);
        if c < needed {
            return Err(ApproachError::StartInObstacle {
                id: r.id,
                clearance: c,
                needed,
            });
        }
        let g = [r.goal.x, r.goal.y];
        let c = clearance(&p.obstacles, g);
        if c < needed {
            return Err(ApproachError::GoalInObstacle {
                id: r.id,
                clearance: c,
                needed,
            });
        }
        let pg = pre_goal(r, p.final_approach);
        if clearance(&fixed, pg) < needed {
            return Err(ApproachError::FinalStretchBlocked {
                id: r.id,
                what: "its start (the pre-goal) is too close to an obstacle or the object",
            });
        }
        if !segment_clear(&p.obstacles, pg, g, needed) {
            return Err(ApproachError::FinalStretchBlocked {
                id: r.id,
                what: "it passes too close to a static obstacle",
            });
        }
    }
    for (i, a) in p.robots.iter().enumerate() {
        for b in &p.robots[i + 1..] {
            let needed = a.radius + b.radius + p.margin;
            let ds = a.start.distance(&b.start);
            if ds < needed {
                return Err(ApproachError::StartsOverlap {
                    id: a.id,
                    other: b.id,
                    distance: ds,
                    needed,
                });
            }
            let dg = a.goal.distance(&b.goal);
            if dg < needed {
                return Err(ApproachError::GoalsOverlap {
                    id: a.id,
                    other: b.id,
                    distance: dg,
                    needed,
                });
            }
        }
    }
    Ok(())
}

/// The robot's motion from rest at its start to rest at its goal, without waits.
fn local_motion(
    r: &ApproachRobot,
    pre: [f64; 2],
    d: f64,
    problem: &ApproachProblem,
    field: &grid::Field,
    fixed: &[Obstacle],
    discs: &[Obstacle],
) -> Result<Motion, ApproachError> {
    let infl = r.radius + problem.margin;
    let start = [r.start.x, r.start.y];
    let goal = [r.goal.x, r.goal.y];
    let no_route = |reason| ApproachError::NoRoute { id: r.id, reason };
    if clearance(discs, pre) < infl {
        return Err(no_route("its pre-goal is taken by another robot"));
    }
    if d > 0.0 && !segment_clear(discs, pre, goal, infl) {
        return Err(no_route(
            "its final stretch passes another robot's start or goal",
        ));
    }
    let legs = if start == pre {
        Vec::new()
    } else {
        grid::route(field, fixed, discs, start, pre, infl).ok_or(no_route(
            "obstacles, the object or other robots enclose it or its goal",
        ))?
    };
    let (v, a, w, al) = (r.max_speed, r.max_accel, r.max_yaw_rate, r.max_yaw_accel);
    let mut pieces: Vec<Piece> = Vec::new();
    let mut pose = r.start;
    let mut at = start;
    match r.platform {
        Platform::Omni => {
            pieces.extend(turn(pose, r.goal.theta, w, al));
            pose.theta = r.goal.theta;
            for &p in &legs {
                let len = (p[0] - at[0]).hypot(p[1] - at[1]);
                if len < 1e-9 {
                    continue;
                }
                let u = [(p[0] - at[0]) / len, (p[1] - at[1]) / len];
                pieces.push(drive(at, p, pose.theta, rotate(u, -pose.theta), v, a));
                at = p;
            }
        }
        Platform::Diff => {
            for &p in &legs {
                let (dx, dy) = (p[0] - at[0], p[1] - at[1]);
                if dx.hypot(dy) < 1e-9 {
                    continue;
                }
                let h = dy.atan2(dx);
                pieces.extend(turn(Pose2::new(at[0], at[1], pose.theta), h, w, al));
                pieces.push(drive(at, p, h, [1.0, 0.0], v, a));
                at = p;
                pose.theta = h;
            }
            // Square to the goal heading at the pre-goal (or at the goal without a stretch).
            pieces.extend(turn(
                Pose2::new(at[0], at[1], pose.theta),
                r.goal.theta,
                w,
                al,
            ));
        }
    }
    if d > 0.0 {
        let body = match r.platform {
            // Forward or reversed, exactly along the heading.
            Platform::Diff => [r.approach.cos().signum(), 0.0],
            Platform::Omni => [r.approach.cos(), r.approach.sin()],
        };
        pieces.push(drive(
            pre,
            goal,
            r.goal.theta,
            body,
            v.min(problem.approach_speed),
            a,
        ));
    }
    Ok(Motion::new(r.start, pieces))
}

/// A motion sampled every [`DT`], padded at rest to whole chunks, with a bounding disc per
/// chunk for the broad phase.
struct Track {
    motion: Motion,
    pos: Vec<[f64; 2]>,
    /// Distance travelled at each sample.
    s: Vec<f64>,
    /// Per chunk: its first sample's position and the distance travelled within it (every
    /// position of the chunk lies within that distance of the first).
    chunks: Vec<([f64; 2], f64)>,
    radius: f64,
}

impl Track {
    /// Sampled one chunk beyond its end (the broad phase then sees it at rest).
    fn new(motion: Motion, radius: f64) -> Track {
        let n_chunks = (motion.duration() / (DT * CHUNK as f64)).ceil() as usize + 1;
        Track::with_chunks(motion, radius, n_chunks)
    }

    fn with_chunks(motion: Motion, radius: f64, n_chunks: usize) -> Track {
        let n = n_chunks * CHUNK;
        let mut pos = Vec::with_capacity(n + 1);
        let mut s = Vec::with_capacity(n + 1);
        for k in 0..=n {
            let (p, d) = motion.position(k as f64 * DT);
            pos.push(p);
            s.push(d);
        }
        let chunks = (0..n_chunks)
            .map(|c| (pos[c * CHUNK], s[(c + 1) * CHUNK] - s[c * CHUNK]))
            .collect();
        Track {
            motion,
            pos,
            s,
            chunks,
            radius,
        }
    }

    fn n_chunks(&self) -> usize {
        self.chunks.len()
    }

    /// Sample `k` (held at the end beyond the track).
    fn sample(&self, k: usize) -> ([f64; 2], f64) {
        let k = k.min(self.pos.len() - 1);
        (self.pos[k], self.s[k])
    }

    fn chunk(&self, c: usize) -> ([f64; 2], f64) {
        self.chunks.get(c).copied().unwrap_or((self.end(), 0.0))
    }

    fn end(&self) -> [f64; 2] {
        *self.pos.last().expect("a track has samples")
    }
}

/// A stretch of the candidate's motion from one place where it may wait (its start, a corner,
/// its pre-goal) to the next, padded at rest to whole chunks.
struct Block {
    track: Track,
}

/// The candidate's motion cut after every drive: every block starts and ends at rest.
fn blocks_of(local: &Motion, radius: f64) -> Vec<Block> {
    let chunk = DT * CHUNK as f64;
    let make = |pose: Pose2, mut pieces: Vec<Piece>| {
        let m = Motion::new(pose, pieces.clone());
        let n_chunks = ((m.duration() / chunk) - 1e-9).ceil().max(1.0) as usize;
        let pad = n_chunks as f64 * chunk - m.duration();
        if pad > 0.0 {
            pieces.push(Piece::Hold {
                pose: m.at(f64::INFINITY).0,
                duration: pad,
            });
        }
        Block {
            track: Track::with_chunks(Motion::new(pose, pieces), radius, n_chunks),
        }
    };
    let mut out = Vec::new();
    let mut cur = Vec::new();
    let mut pose = local.start();
    for p in local.pieces() {
        cur.push(p.clone());
        if matches!(p, Piece::Drive { .. }) {
            let b = make(pose, std::mem::take(&mut cur));
            pose = b.track.motion.at(f64::INFINITY).0;
            out.push(b);
        }
    }
    if !cur.is_empty() {
        out.push(make(pose, cur));
    }
    out
}

/// Where the candidate is during a global chunk: standing still, or in a block that began at
/// a given global chunk.
#[derive(Clone, Copy)]
enum Mine<'a> {
    Still([f64; 2]),
    Moving(&'a Track, usize),
}

/// Waits (in chunks, one before each block) for which the candidate keeps clear of every
/// planned track at every instant, waiting at its start, at corners or at its pre-goal, and
/// arriving the earliest. A search over (block, chunk): a block can begin at a chunk when the
/// candidate stands at its first place by then (arrived, then waited there clear) and its
/// motion from that chunk on is clear. Waiting at the start alone always suffices when the
/// routes avoided starts and goals (module docs); waits elsewhere make arrivals earlier and
/// solve the cases where a robot must leave its start before it may arrive.
fn schedule(
    blocks: &[Block],
    goal: [f64; 2],
    radius: f64,
    tracks: &[Track],
    margin: f64,
) -> Option<Vec<usize>> {
    if tracks.is_empty() {
        return Some(vec![0; blocks.len()]);
    }
    let ok = |mine: Mine<'_>, c: usize| {
        tracks
            .iter()
            .all(|o| chunk_clear(mine, radius, o, c, margin))
    };
    // From this chunk on every planned robot stands at its goal.
    let horizon = tracks.iter().map(Track::n_chunks).max().unwrap_or(0);
    // Standing at its goal next to the others', for good.
    if !ok(Mine::Still(goal), horizon) {
        return None;
    }
    // Once arrived it must not be run into: it arrives after the last such chunk.
    let arrive_after = (0..horizon)
        .rev()
        .find(|&c| !ok(Mine::Still(goal), c))
        .map_or(0, |c| c + 1);
    let total: usize = blocks.iter().map(|b| b.track.n_chunks()).sum();
    // Waiting beyond the horizon gains nothing but a later arrival.
    let last = (horizon + 1).max(arrive_after) + total + 1;
    let nb = blocks.len();
    // arrived[b][g]: when the candidate reached block b's first place, if it can stand there,
    // ready, at chunk g; begun[b][g]: whether block b can begin at chunk g.
    let mut arrived: Vec<Vec<Option<usize>>> = vec![vec![None; last + 1]; nb + 1];
    let mut begun: Vec<Vec<bool>> = vec![vec![false; last + 1]; nb];
    arrived[0][0] = Some(0);
    for (b, block) in blocks.iter().enumerate() {
        let from = block.track.pos[0];
        let mc = block.track.n_chunks();
        for g in 0..=last {
            if arrived[b][g].is_none() && g > 0 && arrived[b][g - 1].is_some() {
                // Waited through chunk g - 1 at its place.
                if ok(Mine::Still(from), g - 1) {
                    arrived[b][g] = arrived[b][g - 1];
                }
            }
            if arrived[b][g].is_none() || g + mc > last {
                continue;
            }
            if (0..mc).all(|l| ok(Mine::Moving(&block.track, g), g + l)) {
                begun[b][g] = true;
                arrived[b + 1][g + mc].get_or_insert(g + mc);
            }
        }
    }
    let mut g = (arrive_after..=last).find(|&g| arrived[nb][g].is_some())?;
    // Back from the arrival: each block began at the latest chunk from which it ends at g.
    let mut waits = vec![0; nb];
    for b in (0..nb).rev() {
        let begin = g - blocks[b].track.n_chunks();
        debug_assert!(begun[b][begin]);
        let reached = arrived[b][begin].expect("a begun block was reached");
        waits[b] = begin - reached;
        g = reached;
    }
    Some(waits)
}

/// Whether the candidate (`mine`, of radius `radius`) keeps `r_i + r_j + margin` (less the
/// tolerance) from track `o` at every instant of global chunk `c`.
fn chunk_clear(mine: Mine<'_>, radius: f64, o: &Track, c: usize, margin: f64) -> bool {
    let need = radius + o.radius + margin;
    let (mc, mr) = match mine {
        Mine::Still(p) => (p, 0.0),
        Mine::Moving(t, g0) => t.chunk(c - g0),
    };
    let (oc, or) = o.chunk(c);
    if dist(mc, oc) - mr - or >= need {
        return true;
    }
    // Times below are the global ones.
    let t0 = match mine {
        Mine::Still(_) => 0.0,
        Mine::Moving(_, g0) => (g0 * CHUNK) as f64 * DT,
    };
    let mine_at = |t: f64| -> ([f64; 2], f64) {
        match mine {
            Mine::Still(p) => (p, 0.0),
            Mine::Moving(tr, _) => tr.motion.position(t - t0),
        }
    };
    let mine_sample = |k: usize| -> ([f64; 2], f64) {
        match mine {
            Mine::Still(p) => (p, 0.0),
            Mine::Moving(tr, g0) => tr.sample((c - g0) * CHUNK + k),
        }
    };
    let theirs = |t: f64| o.motion.position(t);
    (0..CHUNK).all(|k| {
        let n = c * CHUNK + k;
        let (t0, t1) = (n as f64 * DT, (n + 1) as f64 * DT);
        let (a0, b0) = (mine_sample(k), o.sample(n));
        let (a1, b1) = (mine_sample(k + 1), o.sample(n + 1));
        clear_between(&mine_at, &theirs, (t0, a0, b0), (t1, a1, b1), need, DEPTH)
    })
}

/// A state of two robots at one instant: time, and each one's position and distance travelled.
type Pair = (f64, ([f64; 2], f64), ([f64; 2], f64));

/// Whether two robots keep `need` (less the tolerance) between the instants `x` and `y`: by the
/// bound of the module docs, bisected up to `depth` times where it is too weak.
fn clear_between(
    a: &dyn Fn(f64) -> ([f64; 2], f64),
    b: &dyn Fn(f64) -> ([f64; 2], f64),
    x: Pair,
    y: Pair,
    need: f64,
    depth: u32,
) -> bool {
    let (d0, d1) = (dist(x.1.0, x.2.0), dist(y.1.0, y.2.0));
    let lower = 0.5 * (d0 + d1 - (y.1.1 - x.1.1) - (y.2.1 - x.2.1));
    if lower >= need {
        return true;
    }
    if d0.min(d1) < need - SEPARATION_TOLERANCE {
        return false;
    }
    if depth == 0 {
        return lower >= need - SEPARATION_TOLERANCE;
    }
    let tm = 0.5 * (x.0 + y.0);
    let m = (tm, a(tm), b(tm));
    clear_between(a, b, x, m, need, depth - 1) && clear_between(a, b, m, y, need, depth - 1)
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_clearance_check_sees_a_crossing_between_two_samples() {
        // Two robots at 10 m/s meet at the origin at t = 10 ms, between samples 20 ms apart
        // where both are 0.14 m apart (more than the 0.1 m they need).
        let v = 10.0;
        let a = |t: f64| ([v * (t - 0.01), 0.0], v * t);
        let b = |t: f64| ([0.0, v * (t - 0.01)], v * t);
        let at = |t: f64| (t, a(t), b(t));
        assert!(dist(a(0.0).0, b(0.0).0) > 0.1 && dist(a(0.02).0, b(0.02).0) > 0.1);
        assert!(!clear_between(&a, &b, at(0.0), at(0.02), 0.1, DEPTH));
        // A metre apart they pass.
        let c = |t: f64| ([1.0, v * (t - 0.01)], v * t);
        let at = |t: f64| (t, a(t), c(t));
        assert!(clear_between(&a, &c, at(0.0), at(0.02), 0.1, DEPTH));
        // Standing still, the bound is the distance itself (no bisection needed).
        let p = |_: f64| ([0.0, 0.0], 0.0);
        let q = |_: f64| ([0.3, 0.0], 0.0);
        let at = |t: f64| (t, p(t), q(t));
        assert!(clear_between(&p, &q, at(0.0), at(0.02), 0.3, 0));
        assert!(!clear_between(
            &p,
            &q,
            at(0.0),
            at(0.02),
            0.3 + 2.0 * SEPARATION_TOLERANCE,
            0
        ));
    }

    #[test]
    fn a_motion_is_cut_after_every_drive_into_whole_chunks() {
        let start = Pose2::new(0.0, 0.0, 0.0);
        let pieces = vec![
            turn(start, 1.0, 1.0, 1.0).unwrap(),
            drive([0.0, 0.0], [1.0, 1.0], 1.0, [0.7, 0.7], 0.5, 0.5),
            turn(Pose2::new(1.0, 1.0, 1.0), 0.0, 1.0, 1.0).unwrap(),
            drive([1.0, 1.0], [1.3, 1.0], 0.0, [1.0, 0.0], 0.1, 0.5),
            turn(Pose2::new(1.3, 1.0, 0.0), 2.0, 1.0, 1.0).unwrap(),
        ];
        let m = Motion::new(start, pieces);
        let blocks = blocks_of(&m, 0.2);
        assert_eq!(blocks.len(), 3);
        let chunk = DT * CHUNK as f64;
        let mut total = 0.0;
        for b in &blocks {
            let d = b.track.motion.duration();
            assert!((d / chunk - b.track.n_chunks() as f64).abs() < 1e-9, "{d}");
            total += d;
            // Each block ends at rest where the next begins.
            let (end, tw, _) = b.track.motion.at(d);
            assert_eq!((tw.vx, tw.vy, tw.omega), (0.0, 0.0, 0.0));
            assert_eq!([end.x, end.y], *b.track.pos.last().unwrap());
        }
        assert!(total >= m.duration() && total < m.duration() + 3.0 * chunk);
        assert_eq!(blocks[1].track.pos[0], [1.0, 1.0]);
        assert_eq!(blocks[2].track.pos[0], [1.3, 1.0]);
    }
}
