//! The map (the paper's Fig. 6, 10 and 13): planned paths dashed, actual platform paths solid,
//! the tracked point P thin where it differs from the platform, the object's centre path,
//! pose arrows every [`POSE_EVERY_S`], handover marks, and obstacles (known: filled grey,
//! hidden: outlined red), with one metre the same length on both axes.
//!
//! The planned paths are in the plan frame and the actual paths in the world frame; the
//! record carries no transform between them, so the map assumes the plan frame starts
//! aligned with the world (odometry initialised at the true start pose), as in the paper.

use plotters::prelude::*;

use super::super::decimate;
use super::MAX_LINE_POINTS;
use super::chart::{
    DESC_PT, DrawResult, FIG_WIDTH, FONT, Line, NEUTRAL, TICK_PT, draw_legend, draw_line,
    inline_svg, legend_corner, plot_error, robot_color,
};
use crate::record::{ObstacleShape, RunRecord};
use crate::report::ReportError;

/// Interval between drawn pose arrows, s (the paper's snapshots are about this dense).
pub(crate) const POSE_EVERY_S: f64 = 2.0;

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

/// The map as one SVG.
pub(crate) fn paths(rec: &RunRecord) -> Result<String, ReportError> {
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
    let arrow_len = (0.03 * extent).clamp(0.05, 0.6);
    let plot_w = FIG_WIDTH - 2 * MARGIN - Y_LABEL_AREA;
    let (plot_h, view) = equal_scale(bounds, 0.06 * extent + arrow_len, plot_w);
    let height = plot_h + 2 * MARGIN + X_LABEL_AREA;

    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, (FIG_WIDTH, height)).into_drawing_area();
        draw(&root, rec, view, arrow_len).map_err(|e| plot_error("paths", e))?;
    }
    Ok(inline_svg(buf))
}

fn draw(
    root: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
    rec: &RunRecord,
    view: Bounds,
    arrow_len: f64,
) -> DrawResult {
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

    for (i, info) in rec.robots.iter().enumerate() {
        let color = robot_color(i);
        if let Some(plan) = rec.planned.get(i).filter(|p| p.len() >= 2) {
            let pts: Vec<(f64, f64)> = decimate::stride(plan, MAX_LINE_POINTS)
                .into_iter()
                .map(|p| (p[0], p[1]))
                .collect();
            draw_line(
                &mut chart,
                &Line {
                    label: Some(format!("{} planned", info.name)),
                    color,
                    dashed: true,
                    width: 1,
                    points: pts,
                },
            )?;
        }
        let samples = decimate::stride(&rec.series[i], MAX_LINE_POINTS);
        draw_line(
            &mut chart,
            &Line {
                label: Some(format!("{} platform", info.name)),
                color,
                dashed: false,
                width: 2,
                points: samples.iter().map(|s| (s.pose[0], s.pose[1])).collect(),
            },
        )?;
        // The tracked point P only when it is not the platform point itself (1 cm apart).
        let offset = rec.series[i]
            .iter()
            .map(|s| (s.p_actual[0] - s.pose[0]).hypot(s.p_actual[1] - s.pose[1]))
            .fold(0.0_f64, f64::max);
        if offset > 0.01 {
            draw_line(
                &mut chart,
                &Line {
                    label: Some(format!("{} tracked point P", info.name)),
                    color: RGBColor(color.0 / 2 + 100, color.1 / 2 + 100, color.2 / 2 + 100),
                    dashed: false,
                    width: 1,
                    points: samples
                        .iter()
                        .map(|s| (s.p_actual[0], s.p_actual[1]))
                        .collect(),
                },
            )?;
        }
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

    // Handover marks H1, H2, ... on every platform's path at the handover time.
    for (k, e) in rec
        .events
        .iter()
        .filter(|e| e.kind == "handover")
        .enumerate()
    {
        for (i, samples) in rec.series.iter().enumerate() {
            let idx = samples.partition_point(|s| s.t < e.t);
            let Some(s) = samples.get(idx).or(samples.last()) else {
                continue;
            };
            if !(s.pose[0].is_finite() && s.pose[1].is_finite()) {
                continue;
            }
            let color = robot_color(i);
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
