//! Building blocks of every time-series figure: colours, lines, panels and their layout.

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::super::ReportError;
use super::super::decimate;
use super::MAX_LINE_POINTS;

/// Colours per robot in plant order (the Tableau 10 hues: distinct, and readable on white and
/// for the common colour-vision deficiencies); the same robot has the same colour everywhere.
const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
];

/// Neutral colour for references that belong to no robot (home, limits) and for the object.
pub(crate) const NEUTRAL: RGBColor = RGBColor(90, 90, 90);

/// The colour of robot `i` (plant order).
pub(crate) fn robot_color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// Width of every figure, px (the page's content width).
pub(crate) const FIG_WIDTH: u32 = 1100;
/// Height of one row of time-series panels, px.
const PANEL_HEIGHT: u32 = 260;
pub(crate) const FONT: &str = "sans-serif";
/// Font sizes in plotters' units (the SVG backend writes size / 1.24 px): captions, axis
/// descriptions, tick labels, legend.
pub(crate) const CAPTION_PT: f64 = 19.0;
pub(crate) const DESC_PT: f64 = 16.0;
pub(crate) const TICK_PT: f64 = 14.0;
pub(crate) const LEGEND_PT: f64 = 15.0;

/// One line of a plot.
#[derive(Clone, Debug)]
pub(crate) struct Line {
    /// Legend text (None: not in the legend).
    pub label: Option<String>,
    pub color: RGBColor,
    /// Dashed: desired / reference / planned values, as in the paper's figures.
    pub dashed: bool,
    pub width: u32,
    pub points: Vec<(f64, f64)>,
}

impl Line {
    /// A measured time series (solid), thinned to [`MAX_LINE_POINTS`] keeping extremes.
    pub(crate) fn actual(label: String, color: RGBColor, points: &[(f64, f64)]) -> Self {
        Line {
            label: Some(label),
            color,
            dashed: false,
            width: 2,
            points: decimate::min_max(points, MAX_LINE_POINTS),
        }
    }

    /// A desired / reference time series (dashed), thinned like [`Line::actual`].
    pub(crate) fn desired(label: String, color: RGBColor, points: &[(f64, f64)]) -> Self {
        Line {
            dashed: true,
            width: 1,
            ..Line::actual(label, color, points)
        }
    }
}

/// One panel: a title, a y-axis description with its unit, and lines against time.
#[derive(Clone, Debug)]
pub(crate) struct Panel {
    pub title: String,
    pub y_desc: String,
    pub lines: Vec<Line>,
}

/// The smallest and largest finite value, padded by 6 % (a flat series gets +-1 around its
/// value, a series without finite values the range -1..1) so lines never sit on the frame.
pub(crate) fn value_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let span = hi - lo;
    if span <= 1e-12 * lo.abs().max(1.0) {
        let pad = (lo.abs() * 0.1).max(1.0);
        return (lo - pad, hi + pad);
    }
    (lo - 0.06 * span, hi + 0.06 * span)
}

/// The runs of consecutive finite points: a non-finite value breaks the line.
pub(crate) fn segments(points: &[(f64, f64)]) -> impl Iterator<Item = &[(f64, f64)]> {
    points
        .split(|p| !(p.0.is_finite() && p.1.is_finite()))
        .filter(|s| s.len() >= 2)
}

/// A 2-D chart with f64 axes, on any backend (the report uses SVG).
pub(crate) type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;
/// Result of a drawing call on the SVG backend.
pub(crate) type DrawResult = Result<(), DrawingAreaErrorKind<std::io::Error>>;
/// Result of a drawing call on backend `DB`.
pub(crate) type DbResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// Draws `line` into `chart`, in pieces where it has gaps; only the first piece is labelled.
pub(crate) fn draw_line<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    line: &Line,
) -> DbResult<DB> {
    let style = ShapeStyle {
        color: line.color.to_rgba(),
        filled: false,
        stroke_width: line.width,
    };
    let mut label = line.label.clone();
    for seg in segments(&line.points) {
        let anno = if line.dashed {
            chart.draw_series(DashedLineSeries::new(seg.iter().copied(), 7, 4, style))?
        } else {
            chart.draw_series(LineSeries::new(seg.iter().copied(), style))?
        };
        if let Some(text) = label.take() {
            let dashed = line.dashed;
            anno.label(text)
                .legend(move |(x, y)| legend_glyph((x, y), style, dashed));
        }
    }
    Ok(())
}

/// A 20 px legend sample: a solid stroke, or two dashes for a dashed line.
pub(crate) fn legend_glyph<'a, DB: DrawingBackend + 'a>(
    at: (i32, i32),
    style: ShapeStyle,
    dashed: bool,
) -> impl IntoDynElement<'a, DB, (i32, i32)> {
    let gap = if dashed { 4 } else { 0 };
    EmptyElement::at(at)
        + PathElement::new(vec![(0, 0), (8, 0)], style)
        + PathElement::new(vec![(8 + gap, 0), (20, 0)], style)
}

/// The corner of the view `x` x `y` whose quarter-width, third-height box holds the fewest
/// of `points`, so the legend hides as little data as possible (ties: upper right first).
pub(crate) fn legend_corner(
    points: impl Iterator<Item = (f64, f64)>,
    x: (f64, f64),
    y: (f64, f64),
) -> SeriesLabelPosition {
    let (wx, wy) = ((x.1 - x.0) * 0.25, (y.1 - y.0) * 0.34);
    // Upper right, upper left, lower right, lower left.
    let mut count = [0usize; 4];
    for (px, py) in points {
        let right = px >= x.1 - wx;
        let left = px <= x.0 + wx;
        let top = py >= y.1 - wy;
        let bottom = py <= y.0 + wy;
        for (k, inside) in [right && top, left && top, right && bottom, left && bottom]
            .into_iter()
            .enumerate()
        {
            count[k] += usize::from(inside);
        }
    }
    let best = (0..4).min_by_key(|&k| count[k]).unwrap_or(0);
    [
        SeriesLabelPosition::UpperRight,
        SeriesLabelPosition::UpperLeft,
        SeriesLabelPosition::LowerRight,
        SeriesLabelPosition::LowerLeft,
    ][best]
        .clone()
}

/// Draws the legend box of a chart at `position`.
pub(crate) fn draw_legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    position: SeriesLabelPosition,
) -> DbResult<DB> {
    chart
        .configure_series_labels()
        .position(position)
        .margin(6)
        .legend_area_size(24)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(190, 190, 190))
        .label_font((FONT, LEGEND_PT))
        .draw()
}

/// One panel in `area`: caption, axes with descriptions, grid, lines, legend.
fn draw_panel(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    panel: &Panel,
    t: (f64, f64),
) -> DrawResult {
    let (y0, y1) = value_range(
        panel
            .lines
            .iter()
            .flat_map(|l| l.points.iter().map(|p| p.1)),
    );
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, (FONT, CAPTION_PT))
        .margin(8)
        .margin_right(16)
        .x_label_area_size(44)
        .y_label_area_size(78)
        .build_cartesian_2d(t.0..t.1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc(panel.y_desc.as_str())
        .axis_desc_style((FONT, DESC_PT))
        .label_style((FONT, TICK_PT))
        .light_line_style(RGBColor(242, 242, 242))
        .bold_line_style(RGBColor(218, 218, 218))
        .max_light_lines(1)
        .x_labels(10)
        .y_labels(6)
        .draw()?;
    for line in &panel.lines {
        draw_line(&mut chart, line)?;
    }
    if panel.lines.iter().any(|l| l.label.is_some()) {
        let corner = legend_corner(
            panel.lines.iter().flat_map(|l| l.points.iter().copied()),
            t,
            (y0, y1),
        );
        draw_legend(&mut chart, corner)?;
    }
    Ok(())
}

/// Panels against the common time span `t`, laid out row-major in `cols` columns, as one SVG.
pub(crate) fn time_figure(
    plot: &'static str,
    panels: &[Panel],
    cols: usize,
    t: (f64, f64),
) -> Result<String, ReportError> {
    let cols = cols.clamp(1, panels.len().max(1));
    let rows = panels.len().div_ceil(cols).max(1);
    let height = PANEL_HEIGHT * rows as u32;
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, (FIG_WIDTH, height)).into_drawing_area();
        let result = (|| -> DrawResult {
            root.fill(&WHITE)?;
            let areas = root.split_evenly((rows, cols));
            for (area, panel) in areas.iter().zip(panels) {
                draw_panel(area, panel, t)?;
            }
            root.present()
        })();
        result.map_err(|e| plot_error(plot, e))?;
    }
    Ok(inline_svg(buf))
}

/// A plotters error as a [`ReportError`] naming the plot.
pub(crate) fn plot_error(
    plot: &'static str,
    e: DrawingAreaErrorKind<std::io::Error>,
) -> ReportError {
    ReportError::Plot {
        plot,
        detail: e.to_string(),
    }
}

/// Prepares plotters' SVG for inlining into HTML5: the namespace declaration is implied there
/// (and dropping it keeps the page free of any URL).
pub(crate) fn inline_svg(svg: String) -> String {
    svg.replacen(" xmlns=\"http://www.w3.org/2000/svg\"", "", 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_range_pads_and_handles_degenerate_input() {
        let (lo, hi) = value_range([0.0, 10.0].into_iter());
        assert!(lo < 0.0 && lo > -1.0 && hi > 10.0 && hi < 11.0);
        assert_eq!(value_range([5.0, 5.0].into_iter()), (4.0, 6.0));
        assert_eq!(value_range([f64::NAN].into_iter()), (-1.0, 1.0));
        let (lo, hi) = value_range([f64::INFINITY, 2.0, 3.0].into_iter());
        assert!(lo < 2.0 && hi > 3.0 && hi.is_finite());
    }

    #[test]
    fn legend_goes_to_the_emptiest_corner() {
        let rising: Vec<(f64, f64)> = (0..=100).map(|i| (f64::from(i), f64::from(i))).collect();
        // A rising line fills the lower left and upper right corners.
        let c = legend_corner(rising.iter().copied(), (0.0, 100.0), (0.0, 100.0));
        assert!(matches!(c, SeriesLabelPosition::UpperLeft), "{c:?}");
        let falling = rising.iter().map(|&(x, y)| (x, 100.0 - y));
        let c = legend_corner(falling, (0.0, 100.0), (0.0, 100.0));
        assert!(matches!(c, SeriesLabelPosition::UpperRight), "{c:?}");
    }

    #[test]
    fn segments_break_at_gaps() {
        let p = [
            (0.0, 1.0),
            (1.0, 2.0),
            (2.0, f64::NAN),
            (3.0, 1.0),
            (4.0, 1.0),
            (5.0, 1.0),
        ];
        let s: Vec<usize> = segments(&p).map(|s| s.len()).collect();
        assert_eq!(s, vec![2, 3]);
    }

    #[test]
    fn time_figure_is_one_closed_svg_with_its_labels() {
        let pts: Vec<(f64, f64)> = (0..50)
            .map(|i| (i as f64 * 0.1, (i as f64).sqrt()))
            .collect();
        let panel = Panel {
            title: "Forward velocity".into(),
            y_desc: "v [m/s]".into(),
            lines: vec![
                Line::actual("A cmd".into(), robot_color(0), &pts),
                Line::desired("A ideal".into(), robot_color(0), &pts),
            ],
        };
        let svg = time_figure("test", &[panel.clone(), panel], 1, (0.0, 5.0)).unwrap();
        assert_eq!(svg.matches("<svg").count(), 1);
        assert!(svg.trim_end().ends_with("</svg>"));
        assert!(svg.contains(">Forward velocity<") || svg.contains("Forward velocity"));
        assert!(svg.contains("v [m/s]"));
        assert!(svg.contains("A ideal"));
        assert!(!svg.contains("http"));
    }
}
