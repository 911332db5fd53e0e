//! Routes for footprint circles among static obstacles and other robots' circles.
//!
//! The distance to the static obstacles (and the object) is computed once per problem on a
//! 5 cm grid ([`Field`]); each robot's search then blocks the cells nearer than its inflation
//! (plus a pad that covers the dip of a straight step between two cell centres) and the discs
//! of the robots it must avoid. A* runs from the exact start to the exact goal: the start links
//! to nearby cells and nearby cells link to the goal only by segments checked at the exact
//! inflation, and the found cells are shortcut by line of sight. Every leg of the result is
//! checked by [`crate::route::segment_clear`] at the exact inflation, so a returned route keeps
//! that clearance wherever the 2 cm sampling of that check can see.

use crate::route::{CELL, Open, segment_clear};
use palanquin_formation::obstacle::{Obstacle, clearance};
use std::collections::BinaryHeap;

/// Extra clearance a free cell needs beyond the inflation: a 7 cm diagonal step between two
/// free cell centres then keeps the exact inflation for obstacles of radius >= 3 cm.
const PAD: f64 = 0.02;
/// How far (in cells) the exact start and goal link into the grid.
const LINK: i64 = 3;

/// Distances to the static obstacles on a grid covering the problem.
pub(crate) struct Field {
    origin: [f64; 2],
    nx: usize,
    ny: usize,
    dist: Vec<f64>,
}

impl Field {
    /// A field over the box `lo`..`hi` (the caller adds the margin it wants).
    pub(crate) fn new(lo: [f64; 2], hi: [f64; 2], obstacles: &[Obstacle]) -> Field {
        let nx = ((hi[0] - lo[0]) / CELL).ceil().max(1.0) as usize + 1;
        let ny = ((hi[1] - lo[1]) / CELL).ceil().max(1.0) as usize + 1;
        let mut f = Field {
            origin: lo,
            nx,
            ny,
            dist: Vec::new(),
        };
        f.dist = (0..nx * ny)
            .map(|i| clearance(obstacles, f.center(i)))
            .collect();
        f
    }

    fn center(&self, i: usize) -> [f64; 2] {
        [
            self.origin[0] + (i % self.nx) as f64 * CELL,
            self.origin[1] + (i / self.nx) as f64 * CELL,
        ]
    }

    fn cell_xy(&self, p: [f64; 2]) -> (i64, i64) {
        (
            ((p[0] - self.origin[0]) / CELL).round() as i64,
            ((p[1] - self.origin[1]) / CELL).round() as i64,
        )
    }

    fn index(&self, x: i64, y: i64) -> Option<usize> {
        (x >= 0 && y >= 0 && (x as usize) < self.nx && (y as usize) < self.ny)
            .then(|| y as usize * self.nx + x as usize)
    }
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// Waypoints from `start` to `goal` (the goal last, the start excluded) that keep `inflation`
/// from every static obstacle of `field` (given again as `obstacles` for the exact checks)
/// and from every disc of `discs` (circles the route must keep `inflation` from). `None` when
/// no such route exists on the grid. The caller has checked that start and goal are clear.
pub(crate) fn route(
    field: &Field,
    obstacles: &[Obstacle],
    discs: &[Obstacle],
    start: [f64; 2],
    goal: [f64; 2],
    inflation: f64,
) -> Option<Vec<[f64; 2]>> {
    let all: Vec<Obstacle> = obstacles.iter().chain(discs).copied().collect();
    let clear = |a: [f64; 2], b: [f64; 2]| segment_clear(&all, a, b, inflation);
    if clear(start, goal) {
        return Some(vec![goal]);
    }
    let free = free_cells(field, discs, inflation);
    let n = field.nx * field.ny;

    let links_goal = links(field, &free, &clear, goal);
    if !links_goal.iter().any(|&l| l) {
        return None;
    }
    let h = |i: usize| dist(field.center(i), goal);
    let mut cost = vec![f64::INFINITY; n];
    let mut parent = vec![usize::MAX; n];
    let mut heap = BinaryHeap::new();
    let (sx, sy) = field.cell_xy(start);
    for y in sy - LINK..=sy + LINK {
        for x in sx - LINK..=sx + LINK {
            if let Some(i) = field.index(x, y)
                && free[i]
                && clear(start, field.center(i))
            {
                cost[i] = dist(start, field.center(i));
                heap.push(Open {
                    f: cost[i] + h(i),
                    idx: i,
                });
            }
        }
    }
    let mut closed = vec![false; n];
    let mut last = None;
    while let Some(Open { idx, .. }) = heap.pop() {
        if closed[idx] {
            continue;
        }
        closed[idx] = true;
        if links_goal[idx] {
            last = Some(idx);
            break;
        }
        let (x, y) = ((idx % field.nx) as i64, (idx / field.nx) as i64);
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
            let Some(q) = field.index(x + dx, y + dy) else {
                continue;
            };
            if !free[q] || closed[q] {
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
    let mut cells = vec![last?];
    while let Some(&c) = cells.last() {
        if parent[c] == usize::MAX {
            break;
        }
        cells.push(parent[c]);
    }
    cells.reverse();
    let mut pts = vec![start];
    pts.extend(cells.iter().map(|&c| field.center(c)));
    pts.push(goal);
    // Shortcut: from each kept point, jump to the farthest visible one.
    let mut out = Vec::new();
    let mut i = 0;
    while i + 1 < pts.len() {
        let mut j = pts.len() - 1;
        while j > i + 1 && !clear(pts[i], pts[j]) {
            j -= 1;
        }
        // Neighbouring cells of the search are clear by the pad; check rather than trust it.
        if !clear(pts[i], pts[j]) {
            return None;
        }
        out.push(pts[j]);
        i = j;
    }
    Some(out)
}

/// The cells at least `inflation` plus the pad from the static obstacles and from `discs`.
fn free_cells(field: &Field, discs: &[Obstacle], inflation: f64) -> Vec<bool> {
    let need = inflation + PAD;
    let mut free: Vec<bool> = field.dist.iter().map(|&d| d >= need).collect();
    for d in discs {
        let Obstacle::Circle { center, radius } = *d else {
            continue;
        };
        let reach = radius + need;
        let (cx, cy) = field.cell_xy(center);
        let k = (reach / CELL).ceil() as i64 + 1;
        for y in cy - k..=cy + k {
            for x in cx - k..=cx + k {
                if let Some(i) = field.index(x, y)
                    && dist(field.center(i), center) < reach
                {
                    free[i] = false;
                }
            }
        }
    }
    free
}

/// The free cells near `goal` from which a straight segment reaches it (per cell).
fn links(
    field: &Field,
    free: &[bool],
    clear: &dyn Fn([f64; 2], [f64; 2]) -> bool,
    goal: [f64; 2],
) -> Vec<bool> {
    let mut out = vec![false; free.len()];
    let (gx, gy) = field.cell_xy(goal);
    for y in gy - LINK..=gy + LINK {
        for x in gx - LINK..=gx + LINK {
            if let Some(i) = field.index(x, y)
                && free[i]
                && clear(field.center(i), goal)
            {
                out[i] = true;
            }
        }
    }
    out
}

/// Whether `goal` can be entered at all from its neighbourhood (a cheap, local test: false
/// means it is enclosed; true does not promise a route from afar).
pub(crate) fn enterable(
    field: &Field,
    obstacles: &[Obstacle],
    discs: &[Obstacle],
    goal: [f64; 2],
    inflation: f64,
) -> bool {
    let all: Vec<Obstacle> = obstacles.iter().chain(discs).copied().collect();
    if clearance(&all, goal) < inflation {
        return false;
    }
    let need = inflation + PAD;
    let (gx, gy) = field.cell_xy(goal);
    (gy - LINK..=gy + LINK).any(|y| {
        (gx - LINK..=gx + LINK).any(|x| {
            field.index(x, y).is_some_and(|i| {
                let c = field.center(i);
                field.dist[i] >= need
                    && clearance(discs, c) >= need
                    && segment_clear(&all, c, goal, inflation)
            })
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn legs_clear(all: &[Obstacle], start: [f64; 2], w: &[[f64; 2]], r: f64) -> bool {
        let mut prev = start;
        w.iter().all(|&p| {
            let ok = segment_clear(all, prev, p, r);
            prev = p;
            ok
        })
    }

    #[test]
    fn routes_around_obstacles_and_discs_with_the_exact_clearance() {
        let obs = [Obstacle::Box {
            center: [3.0, 0.0],
            half_extents: [0.3, 1.5],
            angle: 0.2,
        }];
        let discs = [Obstacle::Circle {
            center: [3.0, 2.3],
            radius: 0.3,
        }];
        let field = Field::new([-3.0, -5.0], [9.0, 5.0], &obs);
        let (s, g) = ([0.0, 0.3], [6.0, -0.2]);
        let w = route(&field, &obs, &discs, s, g, 0.35).unwrap();
        assert_eq!(*w.last().unwrap(), g);
        let all = [obs[0], discs[0]];
        assert!(legs_clear(&all, s, &w, 0.35), "{w:?}");
        // The disc blocks the way above, so the route passes below the box.
        assert!(w.iter().any(|p| p[1] < -1.5), "{w:?}");
        assert_eq!(
            route(&field, &obs, &[], s, [0.0, 3.0], 0.35).unwrap(),
            vec![[0.0, 3.0]]
        );
    }

    #[test]
    fn an_enclosed_goal_has_no_route() {
        let ring: Vec<Obstacle> = (0..8)
            .map(|k| {
                let a = k as f64 * std::f64::consts::FRAC_PI_4;
                Obstacle::Circle {
                    center: [5.0 + 0.6 * a.cos(), 0.6 * a.sin()],
                    radius: 0.3,
                }
            })
            .collect();
        let field = Field::new([-3.0, -4.0], [9.0, 4.0], &[]);
        assert!(route(&field, &[], &ring, [0.0, 0.0], [5.0, 0.0], 0.25).is_none());
    }
}
