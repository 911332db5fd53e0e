//! The map (the paper's Fig. 6, 10 and 13): planned paths dashed, actual platform paths solid,
//! the tracked point P thin where it differs from the platform, the object's centre path,
//! pose arrows every [`POSE_EVERY_S`], handover marks, and obstacles (known: filled grey,
//! hidden: outlined red), with one metre the same length on both axes.
//!
//! The planned paths are in the plan frame and the actual paths in the world frame; the
//! record carries no transform between them, so the map assumes the plan frame starts
//! aligned with the world (odometry initialised at the true start pose), as in the paper.
//!
//! A large team (more than [`PLOT_MEMBERS`](crate::report::members::PLOT_MEMBERS)) keeps
//! every member's actual path, each thinned to a share of [`PATHS_POINT_BUDGET`] so the SVG
//! stays small, but draws the chosen members in colour over the others in grey, plans and
//! tracked points for the chosen members only, and instead of a pose arrow per member every
//! [`POSE_EVERY_S`] (a 100 s run would stack 50 drawings of the formation) the whole
//! formation, every platform's arrow and the formation's outline, at a few instants far
//! enough apart not to overlap (see [`snapshot_times`]).

use plotters::prelude::*;

use super::super::decimate;
use super::MAX_LINE_POINTS;
use super::chart::{
    DESC_PT, DrawResult, FIG_WIDTH, FONT, Line, NEUTRAL, TICK_PT, draw_legend, draw_line,
    inline_svg, legend_corner, plot_error,
};
use crate::record::{ObstacleShape, RobotSample, RunRecord};
use crate::report::ReportError;
use crate::report::members::{MUTED, Members, first_time};

/// Interval between drawn pose arrows, s (the paper's snapshots are about this dense).
pub(crate) const POSE_EVERY_S: f64 = 2.0;

/// Points of all actual paths together on the map: each of n paths gets `budget / n`, between
/// [`MIN_PATH_POINTS`] and [`MAX_LINE_POINTS`] (a team of up to 8 keeps the full 2000). At
/// 64 members that is 250 points a path, about 2 kB of SVG each.
pub(crate) const PATHS_POINT_BUDGET: usize = 16_000;
/// Fewest points a path is thinned to: one every few pixels over the map's width.
const MIN_PATH_POINTS: usize = 200;
/// Most instants at which a large team's whole formation is drawn (start and end included).
const MAX_SNAPSHOTS: usize = 6;
/// Two drawings of a large team's formation count as apart when their outlines, shrunk to
/// this fraction about their centres, do not overlap: outlines may touch or overlap by a few
/// per cent of the formation's size, the arrows inside them do not mix.
const OUTLINE_SLACK: f64 = 0.9;
/// Pose arrows of the members a large team's map does not single out: darker than their
/// paths, so the formation's shape reads at a glance.
const OTHER_POSE: RGBColor = RGBColor(120, 120, 128);

const MARGIN: u32 = 12;
const X_LABEL_AREA: u32 = 50;
const Y_LABEL_AREA: u32 = 72;
/// Height limits of the map's plotting area, px: a long straight run stays readable and a
/// tall map does not scroll forever.
const MIN_PLOT_H: u32 = 320;
const MAX_PLOT_H: u32 = 820;

/// World rectangle `[x0, x1] x [y0, y1]`, m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Bounds {
    pub x: (f64, f64),
    pub y: (f64, f64),
}

impl Bounds {
    fn of(points: impl Iterator<Item = (f64, f64)>) -> Option<Bounds> {
        let mut b: Option<Bounds> = None;
        for (x, y) in points.filter(|p| p.0.is_finite() && p.1.is_finite()) {
            b = Some(match b {
                None => Bounds {
                    x: (x, x),
                    y: (y, y),
                },
                Some(b) => Bounds {
                    x: (b.x.0.min(x), b.x.1.max(x)),
                    y: (b.y.0.min(y), b.y.1.max(y)),
                },
            });
        }
        b
    }

    fn extent(&self) -> f64 {
        (self.x.1 - self.x.0).max(self.y.1 - self.y.0)
    }
}

/// The plotting area's height for a `plot_w` px wide area, and the axis ranges that give both
/// axes the same metres-per-pixel: the data bounds padded by `pad` m, then widened along the
/// shorter direction around their centre.
pub(crate) fn equal_scale(b: Bounds, pad: f64, plot_w: u32) -> (u32, Bounds) {
    let dx = (b.x.1 - b.x.0 + 2.0 * pad).max(1e-6);
    let dy = (b.y.1 - b.y.0 + 2.0 * pad).max(1e-6);
    let want_h = f64::from(plot_w) * dy / dx;
    let plot_h = (want_h.round() as u32).clamp(MIN_PLOT_H, MAX_PLOT_H);
    let m_per_px = (dx / f64::from(plot_w)).max(dy / f64::from(plot_h));
    let (cx, cy) = ((b.x.0 + b.x.1) / 2.0, (b.y.0 + b.y.1) / 2.0);
    let (hx, hy) = (
        m_per_px * f64::from(plot_w) / 2.0,
        m_per_px * f64::from(plot_h) / 2.0,
    );
    (
        plot_h,
        Bounds {
            x: (cx - hx, cx + hx),
            y: (cy - hy, cy + hy),
        },
    )
}

/// The outline of an obstacle as a polygon (circles as 64-gons), world frame.
fn outline(o: &ObstacleShape) -> (Vec<(f64, f64)>, bool) {
    match *o {
        ObstacleShape::Circle {
            center,
            radius,
            known,
        } => {
            let pts = (0..64)
                .map(|k| {
                    let a = f64::from(k) * std::f64::consts::TAU / 64.0;
                    (center[0] + radius * a.cos(), center[1] + radius * a.sin())
                })
                .collect();
            (pts, known)
        }
        ObstacleShape::Box {
            center,
            half_extents: [hx, hy],
            angle,
            known,
        } => {
            let (s, c) = angle.sin_cos();
            let pts = [(hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)]
                .iter()
                .map(|&(x, y)| (center[0] + c * x - s * y, center[1] + s * x + c * y))
                .collect();
            (pts, known)
        }
    }
}

/// A filled triangle at `pose` pointing along its heading, `len` m long.
fn arrow(pose: [f64; 3], len: f64) -> [(f64, f64); 3] {
    let (s, c) = pose[2].sin_cos();
    let (x, y) = (pose[0], pose[1]);
    let back = 0.35 * len;
    let half = 0.3 * len;
    [
        (x + c * len * 0.65, y + s * len * 0.65),
        (x - c * back - s * half, y - s * back + c * half),
        (x - c * back + s * half, y - s * back - c * half),
    ]
}

/// The map, and what the caption needs to say about it.
#[derive(Clone, Debug)]
pub(crate) struct PathsFigure {
    pub svg: String,
    /// Points each member's actual path was thinned to at most.
    pub points_per_path: usize,
    /// Instants at which the whole formation is drawn, s (empty for a small team, whose map
    /// has a pose arrow per member every [`POSE_EVERY_S`]).
    pub snapshots: Vec<f64>,
}

/// At most this many points per actual path for a team of `n`.
pub(crate) fn points_per_path(n: usize) -> usize {
    (PATHS_POINT_BUDGET / n.max(1)).clamp(MIN_PATH_POINTS, MAX_LINE_POINTS)
}

/// Member `samples`' sample at `t`: the first at or after it, else the last.
fn sample_at(samples: &[RobotSample], t: f64) -> Option<&RobotSample> {
    let idx = samples.partition_point(|s| s.t < t);
    samples.get(idx).or(samples.last())
}

/// Every member's finite platform position at `t`, with its plant index.
fn formation_at(rec: &RunRecord, t: f64) -> Vec<(usize, [f64; 3])> {
    rec.series
        .iter()
        .enumerate()
        .filter_map(|(i, s)| sample_at(s, t).map(|s| (i, s.pose)))
        .filter(|(_, p)| p.iter().all(|v| v.is_finite()))
        .collect()
}

fn centroid(poses: &[(usize, [f64; 3])]) -> Option<(f64, f64)> {
    if poses.is_empty() {
        return None;
    }
    let k = poses.len() as f64;
    let (x, y) = poses
        .iter()
        .fold((0.0, 0.0), |(x, y), (_, p)| (x + p[0], y + p[1]));
    Some((x / k, y / k))
}

/// The instants at which a large team's whole formation is drawn: the start, the end, and
/// between them, on the [`POSE_EVERY_S`] grid, the instants that split the way of the
/// formation's centre into equal parts, as many as fit without two drawings of the formation
/// overlapping (their outlines, shrunk by [`OUTLINE_SLACK`], disjoint), at most
/// [`MAX_SNAPSHOTS`] instants in all. The start and the end are always drawn.
pub(crate) fn snapshot_times(rec: &RunRecord) -> Vec<f64> {
    let times = rec
        .series
        .iter()
        .flatten()
        .map(|s| s.t)
        .filter(|t| t.is_finite());
    let (t0, t1) = times.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), t| {
        (lo.min(t), hi.max(t))
    });
    if !t0.is_finite() {
        return Vec::new();
    }
    if t1 <= t0 {
        return vec![t0];
    }
    let steps = ((t1 - t0) / POSE_EVERY_S).floor() as usize;
    let last = t0 + steps as f64 * POSE_EVERY_S;
    let grid: Vec<(f64, (f64, f64))> = (0..=steps)
        .map(|k| t0 + k as f64 * POSE_EVERY_S)
        .chain(std::iter::once(t1).filter(|&t| t > last))
        .filter_map(|t| centroid(&formation_at(rec, t)).map(|c| (t, c)))
        .collect();
    let mut along = vec![0.0];
    for w in grid.windows(2) {
        along.push(along[along.len() - 1] + (w[1].1.0 - w[0].1.0).hypot(w[1].1.1 - w[0].1.1));
    }
    let way = along.last().copied().unwrap_or(0.0);
    if way <= 1e-9 {
        return vec![t0, t1];
    }
    let outline = |t: f64| {
        let hull = convex_hull(
            formation_at(rec, t)
                .iter()
                .map(|(_, p)| (p[0], p[1]))
                .collect(),
        );
        shrunk(&hull, OUTLINE_SLACK)
    };
    for parts in (2..MAX_SNAPSHOTS).rev() {
        let mut times = vec![t0];
        for j in 1..parts {
            let target = way * j as f64 / parts as f64;
            let k = along.partition_point(|d| *d < target).min(grid.len() - 1);
            times.push(grid[k].0);
        }
        times.push(t1);
        if times.windows(2).any(|w| w[1] <= w[0]) {
            continue;
        }
        let outlines: Vec<Vec<(f64, f64)>> = times.iter().map(|&t| outline(t)).collect();
        let apart = outlines
            .iter()
            .enumerate()
            .all(|(i, a)| outlines[i + 1..].iter().all(|b| disjoint(a, b)));
        if apart {
            return times;
        }
    }
    vec![t0, t1]
}

/// `poly` scaled by `k` about its vertices' mean.
fn shrunk(poly: &[(f64, f64)], k: f64) -> Vec<(f64, f64)> {
    if poly.is_empty() {
        return Vec::new();
    }
    let n = poly.len() as f64;
    let (cx, cy) = poly
        .iter()
        .fold((0.0, 0.0), |(x, y), p| (x + p.0 / n, y + p.1 / n));
    poly.iter()
        .map(|p| (cx + k * (p.0 - cx), cy + k * (p.1 - cy)))
        .collect()
}

/// Whether two convex polygons (a point or a segment too) have no point in common: some
/// axis, an edge's normal or for a segment its direction, separates their projections.
fn disjoint(a: &[(f64, f64)], b: &[(f64, f64)]) -> bool {
    if a.is_empty() || b.is_empty() {
        return true;
    }
    let axes = |p: &[(f64, f64)]| -> Vec<(f64, f64)> {
        if p.len() < 2 {
            return Vec::new();
        }
        let mut axes: Vec<(f64, f64)> = (0..p.len())
            .map(|i| {
                let (u, v) = (p[i], p[(i + 1) % p.len()]);
                (u.1 - v.1, v.0 - u.0)
            })
            .collect();
        if p.len() == 2 {
            axes.push((p[1].0 - p[0].0, p[1].1 - p[0].1));
        }
        axes
    };
    let mut all = axes(a);
    all.extend(axes(b));
    if all.is_empty() {
        return a[0] != b[0];
    }
    let span = |p: &[(f64, f64)], ax: (f64, f64)| {
        p.iter()
            .map(|q| q.0 * ax.0 + q.1 * ax.1)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            })
    };
    all.into_iter()
        .filter(|ax| ax.0 != 0.0 || ax.1 != 0.0)
        .any(|ax| {
            let (a0, a1) = span(a, ax);
            let (b0, b1) = span(b, ax);
            a1 < b0 || b1 < a0
        })
}

/// The convex hull of `points`, counter-clockwise (Andrew's monotone chain); fewer than three
/// distinct points come back as they are.
fn convex_hull(mut points: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    points.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    points.dedup();
    if points.len() < 3 {
        return points;
    }
    let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| {
        (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
    };
    // Each half keeps only left turns; its last point starts the other half.
    let half = |pts: &mut dyn Iterator<Item = (f64, f64)>| {
        let mut h: Vec<(f64, f64)> = Vec::new();
        for p in pts {
            while h.len() >= 2 && cross(h[h.len() - 2], h[h.len() - 1], p) <= 0.0 {
                h.pop();
            }
            h.push(p);
        }
        h.pop();
        h
    };
    let mut hull = half(&mut points.iter().copied());
    hull.extend(half(&mut points.iter().rev().copied()));
    hull
}

/// The median distance from each platform to its nearest neighbour at the start, m.
fn neighbour_spacing(rec: &RunRecord) -> Option<f64> {
    let start = formation_at(rec, first_time(rec));
    let mut nearest: Vec<f64> = start
        .iter()
        .filter_map(|a| {
            start
                .iter()
                .filter(|b| b.0 != a.0)
                .map(|b| (a.1[0] - b.1[0]).hypot(a.1[1] - b.1[1]))
                .filter(|d| *d > 1e-6)
                .reduce(f64::min)
        })
        .collect();
    if nearest.is_empty() {
        return None;
    }
    nearest.sort_by(f64::total_cmp);
    Some(nearest[nearest.len() / 2])
}

/// The map as one SVG.
pub(crate) fn paths(rec: &RunRecord, m: &Members) -> Result<PathsFigure, ReportError> {
    let platform_pts = rec.series.iter().flatten().map(|s| (s.pose[0], s.pose[1]));
    let p_pts = rec
        .series
        .iter()
        .flatten()
        .map(|s| (s.p_actual[0], s.p_actual[1]));
    let planned_pts = rec.planned.iter().flatten().map(|p| (p[0], p[1]));
    let object_pts = rec.object.iter().map(|o| (o.pose[0], o.pose[1]));
    let obstacle_pts: Vec<(f64, f64)> = rec.obstacles.iter().flat_map(|o| outline(o).0).collect();
    let bounds = Bounds::of(
        platform_pts
            .chain(p_pts)
            .chain(planned_pts)
            .chain(object_pts)
            .chain(obstacle_pts.iter().copied()),
    )
    .unwrap_or(Bounds {
        x: (-1.0, 1.0),
        y: (-1.0, 1.0),
    });
    let extent = bounds.extent().max(0.5);
    let mut arrow_len = (0.03 * extent).clamp(0.05, 0.6);
    let snapshots = if m.large {
        // Arrows of neighbouring platforms in one drawing of the formation must not touch.
        if let Some(d) = neighbour_spacing(rec) {
            arrow_len = arrow_len.min(0.45 * d).max(0.01);
        }
        snapshot_times(rec)
    } else {
        Vec::new()
    };
    let plot_w = FIG_WIDTH - 2 * MARGIN - Y_LABEL_AREA;
    let (plot_h, view) = equal_scale(bounds, 0.06 * extent + arrow_len, plot_w);
    let height = plot_h + 2 * MARGIN + X_LABEL_AREA;
    let per_path = points_per_path(rec.robots.len());

    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, (FIG_WIDTH, height)).into_drawing_area();
        let map = Map {
            rec,
            m,
            view,
            arrow_len,
            per_path,
            snapshots: &snapshots,
        };
        draw(&root, &map).map_err(|e| plot_error("paths", e))?;
    }
    Ok(PathsFigure {
        svg: inline_svg(buf),
        points_per_path: per_path,
        snapshots,
    })
}

/// What [`draw`] needs besides the drawing area.
struct Map<'a> {
    rec: &'a RunRecord,
    m: &'a Members,
    view: Bounds,
    arrow_len: f64,
    per_path: usize,
    snapshots: &'a [f64],
}

type MapChart<'a, 'b> = super::chart::Chart<'a, SVGBackend<'b>>;

fn draw(root: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>, map: &Map<'_>) -> DrawResult {
    let Map { rec, m, view, .. } = *map;
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(root)
        .margin(MARGIN)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(view.x.0..view.x.1, view.y.0..view.y.1)?;
    chart
        .configure_mesh()
        .x_desc("x [m]")
        .y_desc("y [m]")
        .axis_desc_style((FONT, DESC_PT))
        .label_style((FONT, TICK_PT))
        .light_line_style(RGBColor(244, 244, 244))
        .bold_line_style(RGBColor(222, 222, 222))
        .max_light_lines(4)
        .draw()?;

    // What the legend should not cover: paths, plans and obstacle outlines (thinned).
    let mut legend_avoid: Vec<(f64, f64)> = Vec::new();
    for (i, samples) in rec.series.iter().enumerate() {
        legend_avoid.extend(
            decimate::stride(samples, 400)
                .iter()
                .map(|s| (s.pose[0], s.pose[1])),
        );
        if let Some(plan) = rec.planned.get(i) {
            legend_avoid.extend(decimate::stride(plan, 400).iter().map(|p| (p[0], p[1])));
        }
    }
    legend_avoid.extend(rec.obstacles.iter().flat_map(|o| outline(o).0));

    // Obstacles first, so paths stay visible over them.
    let grey = RGBColor(170, 170, 170);
    let red = RGBColor(200, 30, 30);
    let (mut known_labelled, mut hidden_labelled) = (false, false);
    for o in &rec.obstacles {
        let (pts, known) = outline(o);
        if known {
            let anno = chart.draw_series(std::iter::once(Polygon::new(
                pts.clone(),
                grey.mix(0.55).filled(),
            )))?;
            if !known_labelled {
                anno.label("known obstacle").legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 20, y + 5)], grey.mix(0.55).filled())
                });
                known_labelled = true;
            }
            let mut closed = pts;
            closed.push(closed[0]);
            chart.draw_series(std::iter::once(PathElement::new(
                closed,
                grey.stroke_width(1),
            )))?;
        } else {
            let mut closed = pts;
            closed.push(closed[0]);
            let anno = chart.draw_series(std::iter::once(PathElement::new(
                closed,
                red.stroke_width(2),
            )))?;
            if !hidden_labelled {
                anno.label("hidden obstacle").legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 20, y + 5)], red.stroke_width(2))
                });
                hidden_labelled = true;
            }
        }
    }

    if m.large {
        draw_large_team(&mut chart, map)?;
    } else {
        draw_small_team(&mut chart, map)?;
    }

    if rec.object.len() >= 2 {
        let centre: Vec<(f64, f64)> = rec.object.iter().map(|o| (o.pose[0], o.pose[1])).collect();
        let pts = decimate::stride(&centre, MAX_LINE_POINTS);
        draw_line(
            &mut chart,
            &Line {
                label: Some("object centre".into()),
                color: NEUTRAL,
                dashed: false,
                width: 1,
                points: pts,
            },
        )?;
    }

    // Handover marks H1, H2, ... on every platform's path at the handover time (a large
    // team's: on the paths of the drawn members that ever led).
    let marked: Vec<bool> = rec
        .series
        .iter()
        .enumerate()
        .map(|(i, s)| !m.large || (m.is_chosen(i) && s.iter().any(|s| s.leader != 0)))
        .collect();
    for (k, e) in rec
        .events
        .iter()
        .filter(|e| e.kind == "handover")
        .enumerate()
    {
        for (i, samples) in rec.series.iter().enumerate().filter(|(i, _)| marked[*i]) {
            let Some(s) = sample_at(samples, e.t) else {
                continue;
            };
            if !(s.pose[0].is_finite() && s.pose[1].is_finite()) {
                continue;
            }
            let color = m.color(i);
            let mark = EmptyElement::at((s.pose[0], s.pose[1]))
                + Circle::new((0, 0), 5, color.stroke_width(2))
                + Text::new(format!("H{}", k + 1), (7, -16), (FONT, DESC_PT).into_font());
            chart.draw_series(std::iter::once(mark))?;
        }
    }

    let corner = legend_corner(legend_avoid.into_iter(), view.x, view.y);
    draw_legend(&mut chart, corner)?;
    root.present()
}

/// The legend entries of one member's lines on the map; `None` draws a line without one.
struct PathLabels {
    planned: Option<String>,
    platform: Option<String>,
    p: Option<String>,
}

/// Member `i`'s plan (dashed, where it has one), platform path, and, when the tracked point
/// P is ever more than 1 cm from the platform point, P's path thinner in a lighter `color`.
/// Returns whether P's path was drawn.
fn draw_member_paths<'a, 'b: 'a>(
    chart: &mut MapChart<'a, 'b>,
    rec: &RunRecord,
    i: usize,
    color: RGBColor,
    labels: PathLabels,
) -> Result<bool, DrawingAreaErrorKind<std::io::Error>> {
    if let Some(plan) = rec.planned.get(i).filter(|p| p.len() >= 2) {
        let pts: Vec<(f64, f64)> = decimate::stride(plan, MAX_LINE_POINTS)
            .into_iter()
            .map(|p| (p[0], p[1]))
            .collect();
        draw_line(
            chart,
            &Line {
                label: labels.planned,
                color,
                dashed: true,
                width: 1,
                points: pts,
            },
        )?;
    }
    let samples = decimate::stride(&rec.series[i], MAX_LINE_POINTS);
    draw_line(
        chart,
        &Line {
            label: labels.platform,
            color,
            dashed: false,
            width: 2,
            points: samples.iter().map(|s| (s.pose[0], s.pose[1])).collect(),
        },
    )?;
    let offset = rec.series[i]
        .iter()
        .map(|s| (s.p_actual[0] - s.pose[0]).hypot(s.p_actual[1] - s.pose[1]))
        .fold(0.0_f64, f64::max);
    if offset > 0.01 {
        draw_line(
            chart,
            &Line {
                label: labels.p,
                color: RGBColor(color.0 / 2 + 100, color.1 / 2 + 100, color.2 / 2 + 100),
                dashed: false,
                width: 1,
                points: samples
                    .iter()
                    .map(|s| (s.p_actual[0], s.p_actual[1]))
                    .collect(),
            },
        )?;
        return Ok(true);
    }
    Ok(false)
}

/// A small team's paths: per member its plan (dashed), platform path, tracked point where it
/// is not the platform point, and a pose arrow every [`POSE_EVERY_S`].
fn draw_small_team<'a, 'b: 'a>(chart: &mut MapChart<'a, 'b>, map: &Map<'_>) -> DrawResult {
    let Map {
        rec, m, arrow_len, ..
    } = *map;
    for (i, info) in rec.robots.iter().enumerate() {
        let color = m.color(i);
        draw_member_paths(
            chart,
            rec,
            i,
            color,
            PathLabels {
                planned: Some(format!("{} planned", info.name)),
                platform: Some(format!("{} platform", info.name)),
                p: Some(format!("{} tracked point P", info.name)),
            },
        )?;
        // Pose arrows: the first sample, then each time POSE_EVERY_S has passed.
        let mut next = f64::NEG_INFINITY;
        let mut arrows = Vec::new();
        for s in &rec.series[i] {
            if s.t >= next && s.pose.iter().all(|v| v.is_finite()) {
                arrows.push(Polygon::new(
                    arrow(s.pose, arrow_len).to_vec(),
                    color.filled(),
                ));
                next = s.t + POSE_EVERY_S;
            }
        }
        chart.draw_series(arrows)?;
    }
    Ok(())
}

/// A legend entry that draws nothing on the map: one entry for a group of lines.
fn legend_only<'a, 'b: 'a>(
    chart: &mut MapChart<'a, 'b>,
    label: &str,
    style: ShapeStyle,
    dashed: bool,
) -> DrawResult {
    chart
        .draw_series(std::iter::empty::<PathElement<(f64, f64)>>())?
        .label(label)
        .legend(move |(x, y)| super::chart::legend_glyph((x, y), style, dashed));
    Ok(())
}

/// A large team's paths and formation: the others' paths grey and thin, the chosen members'
/// plans, paths and tracked points in colour over them, then the whole formation at each of
/// the map's snapshot instants with its outline and time.
fn draw_large_team<'a, 'b: 'a>(chart: &mut MapChart<'a, 'b>, map: &Map<'_>) -> DrawResult {
    let Map {
        rec,
        m,
        arrow_len,
        per_path,
        snapshots,
        ..
    } = *map;
    let others = rec.robots.len() - m.chosen.len();
    if others > 0 {
        legend_only(
            chart,
            &format!("platforms of the other {others} members"),
            MUTED.stroke_width(1),
            false,
        )?;
    }
    for i in (0..rec.robots.len()).filter(|&i| !m.is_chosen(i)) {
        let samples = decimate::stride(&rec.series[i], per_path);
        draw_line(
            chart,
            &Line {
                label: None,
                color: MUTED,
                dashed: false,
                width: 1,
                points: samples.iter().map(|s| (s.pose[0], s.pose[1])).collect(),
            },
        )?;
    }
    let chosen: Vec<usize> = m.chosen.iter().map(|p| p.index).collect();
    legend_only(
        chart,
        "chosen members' platforms (named at the end)",
        NEUTRAL.stroke_width(2),
        false,
    )?;
    if chosen
        .iter()
        .any(|&i| rec.planned.get(i).is_some_and(|p| p.len() >= 2))
    {
        legend_only(chart, "planned (dashed)", NEUTRAL.stroke_width(1), true)?;
    }
    let mut p_labelled = false;
    for &i in &chosen {
        let color = m.color(i);
        let labels = PathLabels {
            planned: None,
            platform: None,
            p: (!p_labelled).then(|| "tracked point P (lighter)".to_string()),
        };
        p_labelled |= draw_member_paths(chart, rec, i, color, labels)?;
    }

    let outline_style = NEUTRAL.mix(0.7).stroke_width(1);
    if !snapshots.is_empty() {
        legend_only(chart, "formation (poses, outline)", outline_style, false)?;
    }
    for &t in snapshots {
        let poses = formation_at(rec, t);
        let mut hull = convex_hull(poses.iter().map(|(_, p)| (p[0], p[1])).collect());
        if hull.len() >= 2 {
            let top = hull
                .iter()
                .copied()
                .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.total_cmp(&a.0)))
                .unwrap_or(hull[0]);
            hull.push(hull[0]);
            chart.draw_series(std::iter::once(PathElement::new(hull, outline_style)))?;
            let label = EmptyElement::at(top)
                + Text::new(
                    format!("t = {} s", super::super::format::num(t, 0)),
                    (-12, -22),
                    (FONT, TICK_PT).into_font().color(&NEUTRAL),
                );
            chart.draw_series(std::iter::once(label))?;
        }
        // The others first, so the chosen members' arrows stay on top.
        let arrows = |chosen: bool| {
            poses
                .iter()
                .filter(move |(i, _)| m.is_chosen(*i) == chosen)
                .map(|&(i, p)| {
                    let c = if chosen { m.color(i) } else { OTHER_POSE };
                    Polygon::new(arrow(p, arrow_len).to_vec(), c.filled())
                })
                .collect::<Vec<_>>()
        };
        chart.draw_series(arrows(false))?;
        chart.draw_series(arrows(true))?;
    }
    // Each chosen member named where its path ends (instead of a legend entry each), last so
    // that no arrow covers the name.
    for &i in &chosen {
        let end = rec.series[i]
            .iter()
            .rev()
            .find(|s| s.pose[0].is_finite() && s.pose[1].is_finite());
        if let Some(end) = end {
            let name = EmptyElement::at((end.pose[0], end.pose[1]))
                + Text::new(
                    rec.robots[i].name.clone(),
                    (8, -8),
                    (FONT, TICK_PT).into_font().color(&m.color(i)),
                );
            chart.draw_series(std::iter::once(name))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_scale_gives_both_axes_the_same_metres_per_pixel() {
        for b in [
            Bounds {
                x: (0.0, 10.0),
                y: (0.0, 1.0),
            },
            Bounds {
                x: (0.0, 1.0),
                y: (-3.0, 7.0),
            },
            Bounds {
                x: (2.0, 8.0),
                y: (1.0, 5.0),
            },
        ] {
            let (h, v) = equal_scale(b, 0.2, 1000);
            assert!((MIN_PLOT_H..=MAX_PLOT_H).contains(&h));
            let sx = (v.x.1 - v.x.0) / 1000.0;
            let sy = (v.y.1 - v.y.0) / f64::from(h);
            assert!((sx - sy).abs() < 1e-9 * sx, "{sx} vs {sy}");
            assert!(v.x.0 <= b.x.0 - 0.2 + 1e-9 && v.x.1 >= b.x.1 + 0.2 - 1e-9);
            assert!(v.y.0 <= b.y.0 - 0.2 + 1e-9 && v.y.1 >= b.y.1 + 0.2 - 1e-9);
        }
    }

    #[test]
    fn chart_plotting_area_matches_the_layout_assumed_for_equal_scale() {
        let b = Bounds {
            x: (0.0, 6.0),
            y: (-1.0, 2.0),
        };
        let plot_w = FIG_WIDTH - 2 * MARGIN - Y_LABEL_AREA;
        let (plot_h, v) = equal_scale(b, 0.1, plot_w);
        let mut buf = String::new();
        let root =
            SVGBackend::with_string(&mut buf, (FIG_WIDTH, plot_h + 2 * MARGIN + X_LABEL_AREA))
                .into_drawing_area();
        let chart = ChartBuilder::on(&root)
            .margin(MARGIN)
            .x_label_area_size(X_LABEL_AREA)
            .y_label_area_size(Y_LABEL_AREA)
            .build_cartesian_2d(v.x.0..v.x.1, v.y.0..v.y.1)
            .unwrap();
        let (w, h) = chart.plotting_area().dim_in_pixel();
        assert_eq!((w, h), (plot_w, plot_h));
    }

    /// A record of `cols` x `cols` platforms `spacing` m apart moving along +x at `speed`
    /// for `duration` s, sampled at 10 Hz.
    fn grid_march(cols: usize, spacing: f64, speed: f64, duration: f64) -> RunRecord {
        let mut rec = RunRecord::default();
        for i in 0..cols * cols {
            let (r, c) = ((i / cols) as f64, (i % cols) as f64);
            rec.series.push(
                (0..=(duration * 10.0) as usize)
                    .map(|k| {
                        let t = k as f64 * 0.1;
                        RobotSample {
                            t,
                            pose: [speed * t - r * spacing, c * spacing, 0.0],
                            ..RobotSample::default()
                        }
                    })
                    .collect(),
            );
        }
        rec
    }

    #[test]
    fn the_formation_is_drawn_at_start_end_and_between_without_overlap() {
        // 12 m long, 40 m of way: four parts of 10 m would overlap (10.8 m shrunk), three
        // do not; each instant the first on the 2 s grid past a third of the way.
        let rec = grid_march(5, 3.0, 0.4, 100.0);
        assert_eq!(snapshot_times(&rec), [0.0, 34.0, 68.0, 100.0]);
        // Longer than its way: only the start and the end.
        let rec = grid_march(5, 2.0, 0.05, 100.0);
        assert_eq!(snapshot_times(&rec), [0.0, 100.0]);
        // A long way: at most MAX_SNAPSHOTS instants, on the POSE_EVERY_S grid.
        let rec = grid_march(3, 0.5, 2.0, 100.0);
        let t = snapshot_times(&rec);
        assert_eq!(t.len(), MAX_SNAPSHOTS);
        assert!(t.iter().all(|t| (t / POSE_EVERY_S).fract() == 0.0), "{t:?}");
        // Standing still: the start and the end.
        let rec = grid_march(3, 0.5, 0.0, 10.0);
        assert_eq!(snapshot_times(&rec), [0.0, 10.0]);
        assert!(snapshot_times(&RunRecord::default()).is_empty());
    }

    #[test]
    fn polygons_apart_and_overlapping() {
        let sq = |x: f64, y: f64| vec![(x, y), (x + 1.0, y), (x + 1.0, y + 1.0), (x, y + 1.0)];
        assert!(disjoint(&sq(0.0, 0.0), &sq(1.5, 0.0)));
        assert!(!disjoint(&sq(0.0, 0.0), &sq(0.5, 0.5)));
        // A diamond off the square's corner: their x and y spans overlap, a diagonal (the
        // diamond's edge normal) separates them.
        let diamond = vec![(1.8, 1.3), (1.3, 1.8), (0.8, 1.3), (1.3, 0.8)];
        assert!(disjoint(&sq(0.0, 0.0), &diamond));
        // Segments (a line abreast) and points.
        assert!(disjoint(
            &[(0.0, 0.0), (4.0, 0.0)],
            &[(5.0, 0.0), (9.0, 0.0)]
        ));
        assert!(!disjoint(
            &[(0.0, 0.0), (4.0, 0.0)],
            &[(3.0, 0.0), (9.0, 0.0)]
        ));
        assert!(!disjoint(&[(0.5, 0.5)], &sq(0.0, 0.0)));
        assert!(disjoint(&[(2.0, 2.0)], &[(2.0, 2.1)]));
        assert_eq!(shrunk(&sq(0.0, 0.0), 0.5)[0], (0.25, 0.25));
    }

    #[test]
    fn the_hull_of_a_grid_is_its_corners() {
        let pts: Vec<(f64, f64)> = (0..16)
            .map(|i| (f64::from(i / 4), f64::from(i % 4)))
            .collect();
        let mut hull = convex_hull(pts);
        hull.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
        assert_eq!(hull, [(0.0, 0.0), (0.0, 3.0), (3.0, 0.0), (3.0, 3.0)]);
        assert_eq!(convex_hull(vec![(1.0, 1.0), (1.0, 1.0)]), [(1.0, 1.0)]);
    }

    #[test]
    fn a_large_team_gets_a_share_of_the_points_a_small_one_all() {
        assert_eq!(points_per_path(2), MAX_LINE_POINTS);
        assert_eq!(points_per_path(8), MAX_LINE_POINTS);
        assert_eq!(points_per_path(64), 250);
        assert_eq!(points_per_path(1000), MIN_PATH_POINTS);
    }

    #[test]
    fn box_outline_is_rotated_about_its_centre() {
        let (pts, known) = outline(&ObstacleShape::Box {
            center: [1.0, 2.0],
            half_extents: [0.5, 0.25],
            angle: std::f64::consts::FRAC_PI_2,
            known: false,
        });
        assert!(!known);
        // The first corner (+hx, +hy) rotated by 90 degrees lands at (-hy, +hx).
        assert!((pts[0].0 - 0.75).abs() < 1e-12 && (pts[0].1 - 2.5).abs() < 1e-12);
    }
}
