//! Routes around known obstacles, and the clearance of a formation swept along a path.
//!
//! [`route`] finds waypoints from a start to a goal: A* on an 8-connected occupancy grid whose
//! cells are blocked within `inflation` of any obstacle, then line-of-sight shortcutting, so the
//! result is a short polyline with few corners for [`crate::path::Path::through`] to round.
//! Rounding moves the path inside each corner, so the planner checks the final path with
//! [`swept_clearance`] (every footprint circle of every member at every 5 cm) and retries with a
//! larger inflation when it is too close.

use crate::path::Path;
use palanquin_formation::obstacle::{Obstacle, clearance};
use palanquin_formation::pose::Pose2;
use std::cmp::Ordering;
use std::collections::BinaryHeap;
use thiserror::Error;

/// Grid resolution, m.
pub const CELL: f64 = 0.05;

/// Why no route exists.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum RouteError {
    /// Start or goal lies within the inflated obstacles.
    #[error("the {0} is within {1:.2} m of an obstacle")]
    Blocked(&'static str, f64),
    /// The goal cannot be reached.
    #[error("no route from start to goal keeps {0:.2} m from every obstacle")]
    NoRoute(f64),
}

/// An A* open-list entry (the approach's grid search uses it too).
#[derive(Copy, Clone, PartialEq)]
pub(crate) struct Open {
    pub(crate) f: f64,
    pub(crate) idx: usize,
}
impl Eq for Open {}
impl Ord for Open {
    fn cmp(&self, o: &Self) -> Ordering {
        // Min-heap on f; ties broken by index for determinism.
        o.f.total_cmp(&self.f).then_with(|| o.idx.cmp(&self.idx))
    }
}
impl PartialOrd for Open {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

/// True if the segment `a`-`b` keeps at least `r` from every obstacle (sampled every 2 cm).
pub fn segment_clear(obstacles: &[Obstacle], a: [f64; 2], b: [f64; 2], r: f64) -> bool {
    let len = (b[0] - a[0]).hypot(b[1] - a[1]);
    let n = (len / 0.02).ceil().max(1.0) as usize;
    (0..=n).all(|k| {
        let u = k as f64 / n as f64;
        clearance(
            obstacles,
            [a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])],
        ) >= r
    })
}

/// Waypoints (the goal last, the start excluded) of a route that keeps `inflation` from every
/// obstacle, with interior legs of at least `min_leg` where that can be had without losing
/// clearance (short legs cannot take rounded turns). A straight line is the goal alone.
pub fn route(
    start: [f64; 2],
    goal: [f64; 2],
    obstacles: &[Obstacle],
    inflation: f64,
    min_leg: f64,
) -> Result<Vec<[f64; 2]>, RouteError> {
    if clearance(obstacles, start) < inflation {
        return Err(RouteError::Blocked("start", inflation));
    }
    if clearance(obstacles, goal) < inflation {
        return Err(RouteError::Blocked("goal", inflation));
    }
    if segment_clear(obstacles, start, goal, inflation) {
        return Ok(vec![goal]);
    }
    // Grid over start, goal and obstacles with a margin.
    let margin = inflation + 2.0;
    let (mut lo, mut hi) = (
        [start[0].min(goal[0]), start[1].min(goal[1])],
        [start[0].max(goal[0]), start[1].max(goal[1])],
    );
    for o in obstacles {
        let (c, r) = match *o {
            Obstacle::Circle { center, radius } => (center, radius),
            Obstacle::Box {
                center,
                half_extents,
                ..
            } => (center, half_extents[0].hypot(half_extents[1])),
        };
        lo = [lo[0].min(c[0] - r), lo[1].min(c[1] - r)];
        hi = [hi[0].max(c[0] + r), hi[1].max(c[1] + r)];
    }
    let origin = [lo[0] - margin, lo[1] - margin];
    let nx = (((hi[0] - lo[0]) + 2.0 * margin) / CELL).ceil() as usize + 1;
    let ny = (((hi[1] - lo[1]) + 2.0 * margin) / CELL).ceil() as usize + 1;
    let center = |i: usize| {
        [
            origin[0] + (i % nx) as f64 * CELL,
            origin[1] + (i / nx) as f64 * CELL,
        ]
    };
    let cell_of = |p: [f64; 2]| {
        let ix = ((p[0] - origin[0]) / CELL).round() as usize;
        let iy = ((p[1] - origin[1]) / CELL).round() as usize;
        iy * nx + ix
    };
    let free: Vec<bool> = (0..nx * ny)
        .map(|i| clearance(obstacles, center(i)) >= inflation)
        .collect();
    let (s, g) = (cell_of(start), cell_of(goal));
    let h = |i: usize| {
        let (a, b) = (center(i), center(g));
        (a[0] - b[0]).hypot(a[1] - b[1])
    };
    let mut cost = vec![f64::INFINITY; nx * ny];
    let mut parent = vec![usize::MAX; nx * ny];
    let mut heap = BinaryHeap::new();
    cost[s] = 0.0;
    heap.push(Open { f: h(s), idx: s });
    while let Some(Open { idx, .. }) = heap.pop() {
        if idx == g {
            break;
        }
        let (x, y) = ((idx % nx) as i64, (idx / nx) as i64);
        for (dx, dy) in [
            (1, 0),
            (-1, 0),
            (0, 1),
            (0, -1),
            (1, 1),
            (1, -1),
            (-1, 1),
            (-1, -1),
        ] {
            let (qx, qy) = (x + dx, y + dy);
            if qx < 0 || qy < 0 || qx >= nx as i64 || qy >= ny as i64 {
                continue;
            }
            let q = qy as usize * nx + qx as usize;
            if !free[q] && q != g {
                continue;
            }
            let c = cost[idx] + CELL * ((dx * dx + dy * dy) as f64).sqrt();
            if c < cost[q] {
                cost[q] = c;
                parent[q] = idx;
                heap.push(Open {
                    f: c + h(q),
                    idx: q,
                });
            }
        }
    }
    if parent[g] == usize::MAX {
        return Err(RouteError::NoRoute(inflation));
    }
    let mut cells = vec![g];
    while let Some(&c) = cells.last() {
        if c == s {
            break;
        }
        cells.push(parent[c]);
    }
    cells.reverse();
    let mut pts: Vec<[f64; 2]> = cells.iter().map(|&c| center(c)).collect();
    pts[0] = start;
    *pts.last_mut().expect("route has a goal cell") = goal;
    // Shortcut: from each kept point, jump to the farthest visible one.
    let mut out = Vec::new();
    let mut i = 0;
    while i + 1 < pts.len() {
        let mut j = pts.len() - 1;
        while j > i + 1 && !segment_clear(obstacles, pts[i], pts[j], inflation) {
            j -= 1;
        }
        out.push(pts[j]);
        i = j;
    }
    Ok(merge_short_legs(start, out, obstacles, inflation, min_leg))
}

/// Replaces the two ends `b`, `c` of a short interior leg by the intersection of the legs
/// before and after it, when that keeps the clearance. Around a convex obstacle the
/// intersection lies farther out than `b` and `c`, so this usually succeeds; when it does not,
/// the leg is kept.
fn merge_short_legs(
    start: [f64; 2],
    mut pts: Vec<[f64; 2]>,
    obstacles: &[Obstacle],
    inflation: f64,
    min_leg: f64,
) -> Vec<[f64; 2]> {
    let d = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
    'again: loop {
        // Interior legs join two interior waypoints (the goal, last, stays where it is).
        for k in 0..pts.len().saturating_sub(2) {
            let (b, c) = (pts[k], pts[k + 1]);
            if d(b, c) >= min_leg {
                continue;
            }
            let a = if k == 0 { start } else { pts[k - 1] };
            let e = pts[k + 2];
            let Some(x) = intersect(a, b, c, e) else {
                continue;
            };
            if segment_clear(obstacles, a, x, inflation)
                && segment_clear(obstacles, x, e, inflation)
            {
                pts.splice(k..k + 2, [x]);
                continue 'again;
            }
        }
        return pts;
    }
}

/// Intersection of line a-b (beyond b) with line c-e (before c), if it lies ahead on both.
fn intersect(a: [f64; 2], b: [f64; 2], c: [f64; 2], e: [f64; 2]) -> Option<[f64; 2]> {
    let r = [b[0] - a[0], b[1] - a[1]];
    let s = [e[0] - c[0], e[1] - c[1]];
    let den = r[0] * s[1] - r[1] * s[0];
    if den.abs() < 1e-9 {
        return None;
    }
    let q = [c[0] - a[0], c[1] - a[1]];
    let t = (q[0] * s[1] - q[1] * s[0]) / den;
    let u = (q[0] * r[1] - q[1] * r[0]) / den;
    (t >= 1.0 && u <= 0.0).then(|| [a[0] + t * r[0], a[1] + t * r[1]])
}

/// A circle of a formation's footprint, in the formation frame (x forward, y left).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FootCircle {
    /// Centre in the formation frame, m.
    pub center: [f64; 2],
    /// Radius, m.
    pub radius: f64,
}

/// The smallest clearance between any footprint circle and any obstacle along `path`
/// (sampled every 5 cm; negative means a collision).
pub fn swept_clearance(path: &Path, footprint: &[FootCircle], obstacles: &[Obstacle]) -> f64 {
    let mut min = f64::INFINITY;
    let mut s = 0.0;
    loop {
        let pose: Pose2 = path.at(s).pose;
        for c in footprint {
            let p = pose.transform_point(c.center);
            min = min.min(clearance(obstacles, p) - c.radius);
        }
        if s >= path.length() {
            break;
        }
        s = (s + 0.05).min(path.length());
    }
    min
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::path::TurnSpec;

    #[test]
    fn goes_straight_when_nothing_is_in_the_way() {
        assert_eq!(
            route([0.0, 0.0], [5.0, 0.0], &[], 0.5, 1.0).unwrap(),
            vec![[5.0, 0.0]]
        );
    }

    #[test]
    fn routes_around_a_circle_and_keeps_its_clearance() {
        let obs = [Obstacle::Circle {
            center: [3.0, 0.0],
            radius: 0.4,
        }];
        let infl = 0.8;
        let w = route([0.0, 0.0], [6.0, 0.0], &obs, infl, 1.0).unwrap();
        assert!(w.len() >= 2, "expected a detour, got {w:?}");
        let mut prev = [0.0, 0.0];
        for p in &w {
            assert!(segment_clear(&obs, prev, *p, infl));
            prev = *p;
        }
        assert_eq!(*w.last().unwrap(), [6.0, 0.0]);
        // A smoothed path through it keeps most of the clearance.
        let path = Path::through(
            Pose2::default(),
            0.0,
            &w,
            &TurnSpec {
                radius: 1.0,
                clothoid_length: 0.3,
            },
        );
        if let Ok(path) = path {
            let c = swept_clearance(
                &path,
                &[FootCircle {
                    center: [0.0, 0.0],
                    radius: 0.0,
                }],
                &obs,
            );
            assert!(c > 0.3, "clearance {c}");
        }
    }

    #[test]
    fn short_legs_around_an_obstacle_are_merged_without_losing_clearance() {
        let obs = [Obstacle::Circle {
            center: [3.0, 0.2],
            radius: 0.3,
        }];
        let infl = 1.1;
        let w = route([0.0, 0.0], [8.0, 0.0], &obs, infl, 1.5).unwrap();
        let mut prev = [0.0, 0.0];
        for (k, p) in w.iter().enumerate() {
            assert!(
                segment_clear(&obs, prev, *p, infl),
                "leg {k} not clear: {w:?}"
            );
            if k + 1 < w.len() && k > 0 {
                assert!(
                    (p[0] - prev[0]).hypot(p[1] - prev[1]) >= 1.5,
                    "short leg {k}: {w:?}"
                );
            }
            prev = *p;
        }
    }

    #[test]
    fn reports_blocked_and_unreachable_goals() {
        let obs = [Obstacle::Circle {
            center: [5.0, 0.0],
            radius: 0.4,
        }];
        assert_eq!(
            route([0.0, 0.0], [5.0, 0.1], &obs, 0.5, 1.0),
            Err(RouteError::Blocked("goal", 0.5))
        );
        // The goal inside a closed room.
        let wall = |c: [f64; 2], h: [f64; 2]| Obstacle::Box {
            center: c,
            half_extents: h,
            angle: 0.0,
        };
        let room = [
            wall([6.0, 2.0], [2.0, 0.1]),
            wall([6.0, -2.0], [2.0, 0.1]),
            wall([4.0, 0.0], [0.1, 2.0]),
            wall([8.0, 0.0], [0.1, 2.0]),
        ];
        assert_eq!(
            route([0.0, 0.0], [6.0, 0.0], &room, 0.5, 1.0),
            Err(RouteError::NoRoute(0.5))
        );
        // A long wall is walked around.
        let long = [wall([3.0, 0.0], [0.1, 5.0])];
        let w = route([0.0, 0.0], [6.0, 0.0], &long, 0.5, 1.0).unwrap();
        assert!(w.iter().any(|p| p[1].abs() > 5.0), "{w:?}");
    }

    #[test]
    fn swept_clearance_sees_a_tail_collision() {
        // A straight path past an obstacle that only the trailing member's circle hits.
        let path = Path::through(
            Pose2::default(),
            0.0,
            &[[4.0, 0.0]],
            &TurnSpec {
                radius: 1.0,
                clothoid_length: 0.2,
            },
        )
        .unwrap();
        let obs = [Obstacle::Circle {
            center: [-1.0, 0.5],
            radius: 0.3,
        }];
        let lead_only = swept_clearance(
            &path,
            &[FootCircle {
                center: [0.0, 0.0],
                radius: 0.2,
            }],
            &obs,
        );
        let with_tail = swept_clearance(
            &path,
            &[
                FootCircle {
                    center: [0.0, 0.0],
                    radius: 0.2,
                },
                FootCircle {
                    center: [-1.3, 0.0],
                    radius: 0.3,
                },
            ],
            &obs,
        );
        assert!(
            lead_only > 0.0 && with_tail < 0.0,
            "{lead_only} {with_tail}"
        );
    }
}
