//! The phase timeline: one row per member, a bar per phase it spent time in, coloured by the
//! phase (the same phase has the same colour in every report), against the run's time.
//!
//! A bar is full colour from the member's entry until it confirmed its part done and pale from
//! there until it left the phase (it waited for the others), so a bar that stays full colour
//! to its end was never confirmed. Bars entered under the abort are outlined red, and the
//! abort's time is a red vertical line.
//!
//! A team of up to [`PLOT_MEMBERS`](crate::report::members::PLOT_MEMBERS) gets a row per member, in plant order. A larger team gets
//! at most [`PHASE_ROWS`] rows, by id, chosen in this order (a member picked twice carries
//! both reasons; past the limit it is "named but not drawn"):
//! 1. the members the other figures draw ([`Members`]), with their reasons;
//! 2. per phase, the member that entered it last, when later than the first;
//! 3. members that did not confirm a phase that some others confirmed.
//!
//! `phases.csv` and the per-phase table keep every member.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::chart::{
    CAPTION_PT, DESC_PT, DrawResult, FIG_WIDTH, FONT, TICK_PT, inline_svg, plot_error,
};
use crate::phases::MemberPhases;
use crate::record::RunRecord;
use crate::report::ReportError;
use crate::report::format::num;
use crate::report::members::Members;

/// Most rows a large team's timeline draws: the six chosen members and as many stragglers.
pub(crate) const PHASE_ROWS: usize = 12;

/// Height of one member's row, px.
const ROW_PX: u32 = 26;
const MARGIN: u32 = 8;
const CAPTION_AREA: u32 = 36;
const X_LABEL_AREA: u32 = 44;
/// Room for the members' names left of the bars, px.
const NAME_AREA: u32 = 96;
/// The abort's line and the outline of bars entered under it.
const ABORT: RGBColor = RGBColor(200, 30, 30);

/// Colours of the phases issue 14 defines, in task order; other names get [`OTHER_PHASES`].
const KNOWN_PHASES: [(&str, RGBColor); 10] = [
    ("gather", RGBColor(127, 127, 127)),
    ("approach", RGBColor(23, 190, 207)),
    ("grasp", RGBColor(255, 127, 14)),
    ("lift", RGBColor(148, 103, 189)),
    ("carry", RGBColor(31, 119, 180)),
    ("lower", RGBColor(188, 189, 34)),
    ("release", RGBColor(227, 119, 194)),
    ("retreat", RGBColor(140, 86, 75)),
    ("march", RGBColor(44, 160, 44)),
    ("disperse", RGBColor(214, 39, 40)),
];
/// Colours of phases with other names, in the order they first appear.
const OTHER_PHASES: [RGBColor; 4] = [
    RGBColor(60, 60, 60),
    RGBColor(0, 128, 128),
    RGBColor(180, 120, 0),
    RGBColor(100, 60, 160),
];

/// The phases of `timeline` in the order the team first entered them (ties by name), each
/// with its colour.
pub(crate) fn phase_colors(timeline: &[MemberPhases]) -> Vec<(String, RGBColor)> {
    let mut first: Vec<(String, f64)> = Vec::new();
    for s in timeline.iter().flat_map(|m| &m.spans) {
        match first.iter_mut().find(|(p, _)| *p == s.phase) {
            Some(f) => f.1 = f.1.min(s.start_s),
            None => first.push((s.phase.clone(), s.start_s)),
        }
    }
    first.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
    let mut others = 0;
    first
        .into_iter()
        .map(|(phase, _)| {
            let color = match KNOWN_PHASES.iter().find(|(n, _)| *n == phase) {
                Some((_, c)) => *c,
                None => {
                    others += 1;
                    OTHER_PHASES[(others - 1) % OTHER_PHASES.len()]
                }
            };
            (phase, color)
        })
        .collect()
}

/// One row of the timeline.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Row {
    /// Index into the timeline.
    pub member: usize,
    /// Why a large team's row is drawn (empty for a small team).
    pub reasons: Vec<String>,
}

/// The drawn figure and who it shows.
#[derive(Clone, Debug)]
pub(crate) struct PhaseFigure {
    pub svg: String,
    /// The drawn rows, top to bottom.
    pub rows: Vec<Row>,
    /// Members named by the rules past [`PHASE_ROWS`], by id.
    pub left_out: Vec<Row>,
}

fn add(rows: &mut Vec<Row>, member: usize, reason: String) {
    match rows.iter_mut().find(|r| r.member == member) {
        Some(r) => {
            if !r.reasons.contains(&reason) {
                r.reasons.push(reason);
            }
        }
        None => rows.push(Row {
            member,
            reasons: vec![reason],
        }),
    }
}

/// The rows (see the module docs) and the members named past the limit.
pub(crate) fn rows(
    rec: &RunRecord,
    m: &Members,
    timeline: &[MemberPhases],
) -> (Vec<Row>, Vec<Row>) {
    if !m.large {
        let all = (0..timeline.len())
            .map(|member| Row {
                member,
                reasons: Vec::new(),
            })
            .collect();
        return (all, Vec::new());
    }
    let of_id = |id: u16| timeline.iter().position(|t| t.robot == id);
    let mut rows: Vec<Row> = Vec::new();
    // 1. The members the other figures draw.
    for p in &m.chosen {
        if let Some(k) = of_id(rec.robots[p.index].id) {
            if p.reasons.is_empty() {
                add(&mut rows, k, "drawn in the other figures".into());
            }
            for r in &p.reasons {
                add(&mut rows, k, r.clone());
            }
        }
    }
    let phases = phase_colors(timeline);
    // 2. The last into each phase; one reason per member and delay ("last into lift, lower,
    // +63 ms"), so a member late everywhere does not fill the caption.
    let mut last_into: Vec<(usize, String, Vec<&str>)> = Vec::new();
    for (phase, _) in &phases {
        let entries = timeline.iter().enumerate().filter_map(|(k, t)| {
            t.spans
                .iter()
                .find(|s| s.phase == *phase)
                .map(|s| (k, s.start_s))
        });
        let (mut first, mut last): (Option<f64>, Option<(usize, f64)>) = (None, None);
        for (k, t) in entries {
            first = Some(first.map_or(t, |f| f.min(t)));
            // Ties: the lower id (the timeline is in plant order; compare ids).
            let later = last
                .is_none_or(|(l, lt)| t > lt || (t == lt && timeline[k].robot < timeline[l].robot));
            if later {
                last = Some((k, t));
            }
        }
        if let (Some(f), Some((k, t))) = (first, last)
            && t > f
        {
            let delay = num((t - f) * 1e3, 0);
            match last_into.iter_mut().find(|l| l.0 == k && l.1 == delay) {
                Some(l) => l.2.push(phase),
                None => last_into.push((k, delay, vec![phase])),
            }
        }
    }
    for (k, delay, phases) in last_into {
        add(
            &mut rows,
            k,
            format!("last into {}, +{delay} ms", phases.join(", ")),
        );
    }
    // 3. Members that did not confirm a phase others confirmed.
    for (phase, _) in &phases {
        let reached: Vec<(usize, bool)> = timeline
            .iter()
            .enumerate()
            .filter(|(_, t)| t.spans.iter().any(|s| s.phase == *phase))
            .map(|(k, t)| {
                let done = t
                    .spans
                    .iter()
                    .any(|s| s.phase == *phase && s.done_s.is_some());
                (k, done)
            })
            .collect();
        let confirmed = reached.iter().filter(|r| r.1).count();
        if confirmed == 0 || confirmed == reached.len() {
            continue;
        }
        let mut missing: Vec<usize> = reached.iter().filter(|r| !r.1).map(|r| r.0).collect();
        missing.sort_by_key(|&k| timeline[k].robot);
        for k in missing {
            add(&mut rows, k, format!("did not confirm {phase}"));
        }
    }
    let mut left_out = if rows.len() > PHASE_ROWS {
        rows.split_off(PHASE_ROWS)
    } else {
        Vec::new()
    };
    rows.sort_by_key(|r| timeline[r.member].robot);
    left_out.sort_by_key(|r| timeline[r.member].robot);
    (rows, left_out)
}

/// The phase timeline of `timeline` over `t` (widened to cover every span), or `None`
/// without phases.
pub(crate) fn timeline(
    rec: &RunRecord,
    m: &Members,
    timeline: &[MemberPhases],
    abort: Option<f64>,
    t: (f64, f64),
) -> Result<Option<PhaseFigure>, ReportError> {
    if timeline.is_empty() {
        return Ok(None);
    }
    let (rows, left_out) = rows(rec, m, timeline);
    let spans = || timeline.iter().flat_map(|m| &m.spans);
    let t0 = spans().map(|s| s.start_s).fold(t.0, f64::min);
    let t1 = spans().map(|s| s.end_s).fold(t.1, f64::max);
    let t1 = if t1 > t0 { t1 } else { t0 + 1.0 };
    let colors = phase_colors(timeline);
    let height = 2 * MARGIN
        + CAPTION_AREA
        + X_LABEL_AREA
        + ROW_PX * rows.len() as u32
        + if abort.is_some() { ROW_PX * 7 / 10 } else { 0 };
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, (FIG_WIDTH, height)).into_drawing_area();
        let names: Vec<&str> = rows
            .iter()
            .map(|r| {
                let id = timeline[r.member].robot;
                rec.robots
                    .iter()
                    .find(|i| i.id == id)
                    .map_or("?", |i| i.name.as_str())
            })
            .collect();
        let result = (|| -> DrawResult {
            root.fill(&WHITE)?;
            let n = rows.len() as f64;
            // Room above the rows for the abort's label.
            let top = if abort.is_some() { n + 0.7 } else { n };
            let mut chart = ChartBuilder::on(&root)
                .caption("Phases of each member", (FONT, CAPTION_PT))
                .margin(MARGIN)
                .margin_right(16)
                .x_label_area_size(X_LABEL_AREA)
                .y_label_area_size(NAME_AREA)
                .build_cartesian_2d(t0..t1, 0.0..top)?;
            chart
                .configure_mesh()
                .x_desc("t [s]")
                .axis_desc_style((FONT, DESC_PT))
                .label_style((FONT, TICK_PT))
                .light_line_style(RGBColor(242, 242, 242))
                .bold_line_style(RGBColor(218, 218, 218))
                .max_light_lines(1)
                .x_labels(10)
                .disable_y_mesh()
                .y_labels(0)
                .draw()?;
            let color = |phase: &str| {
                colors
                    .iter()
                    .find(|(p, _)| p == phase)
                    .map_or(BLACK, |(_, c)| *c)
            };
            for (k, row) in rows.iter().enumerate() {
                // Row 0 at the top.
                let y = n - 1.0 - k as f64;
                let (lo, hi) = (y + 0.18, y + 0.82);
                for s in &timeline[row.member].spans {
                    let c = color(&s.phase);
                    let done = s.done_s.map_or(s.end_s, |d| d.clamp(s.start_s, s.end_s));
                    chart.draw_series([
                        Rectangle::new([(s.start_s, lo), (done, hi)], c.filled()),
                        Rectangle::new([(done, lo), (s.end_s, hi)], c.mix(0.35).filled()),
                    ])?;
                    if s.aborted {
                        chart.draw_series(std::iter::once(Rectangle::new(
                            [(s.start_s, lo), (s.end_s, hi)],
                            ABORT.stroke_width(2),
                        )))?;
                    }
                }
                let (x, yc) = chart.backend_coord(&(t0, y + 0.5));
                let style = (FONT, TICK_PT)
                    .into_font()
                    .into_text_style(&root)
                    .pos(Pos::new(HPos::Right, VPos::Center));
                root.draw(&Text::new(names[k].to_string(), (x - 6, yc), style))?;
            }
            if let Some(a) = abort.filter(|a| (t0..=t1).contains(a)) {
                chart.draw_series(std::iter::once(PathElement::new(
                    vec![(a, 0.0), (a, top)],
                    ABORT.stroke_width(2),
                )))?;
                let (x, y) = chart.backend_coord(&(a, top));
                root.draw(&Text::new(
                    "abort",
                    (x + 4, y + 1),
                    (FONT, TICK_PT).into_font().color(&ABORT),
                ))?;
            }
            root.present()
        })();
        result.map_err(|e| plot_error("phases", e))?;
    }
    Ok(Some(PhaseFigure {
        svg: inline_svg(buf),
        rows,
        left_out,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::phases::PhaseSpan;
    use crate::report::members::PLOT_MEMBERS;

    fn member(robot: u16, spans: &[(&str, f64, f64, Option<f64>)]) -> MemberPhases {
        MemberPhases {
            robot,
            spans: spans
                .iter()
                .map(|&(p, s, e, d)| PhaseSpan {
                    phase: p.into(),
                    start_s: s,
                    end_s: e,
                    done_s: d,
                    aborted: false,
                })
                .collect(),
        }
    }

    /// `n` members R1.. without metrics, sampled over 10 s, and their timeline: eight
    /// phases a second apart, each entered last (by `k + 1` ms) by member `late[k]`.
    fn team(n: usize, late: [u16; 8]) -> (RunRecord, Vec<MemberPhases>) {
        let mut rec = RunRecord::default();
        for i in 0..n {
            rec.robots.push(crate::record::RobotInfo {
                id: i as u16 + 1,
                name: format!("R{}", i + 1),
                ..Default::default()
            });
            rec.series.push(
                (0..=10)
                    .map(|t| crate::record::RobotSample {
                        t: f64::from(t),
                        ..Default::default()
                    })
                    .collect(),
            );
        }
        let phases = [
            "gather", "approach", "grasp", "lift", "carry", "lower", "release", "retreat",
        ];
        let tl = (1..=n as u16)
            .map(|id| {
                let starts: Vec<f64> = (0..8)
                    .map(|k| {
                        k as f64
                            + if late[k] == id {
                                1e-3 * (k + 1) as f64
                            } else {
                                0.0
                            }
                    })
                    .collect();
                let spans: Vec<(&str, f64, f64, Option<f64>)> = (0..8)
                    .map(|k| {
                        (
                            phases[k],
                            starts[k],
                            starts.get(k + 1).copied().unwrap_or(10.0),
                            None,
                        )
                    })
                    .collect();
                member(id, &spans)
            })
            .collect();
        (rec, tl)
    }

    #[test]
    fn a_large_team_draws_the_chosen_and_the_stragglers_up_to_the_limit() {
        // R20 and R19 are last into two phases each (by different delays), four others once.
        let late = [20, 20, 19, 18, 17, 16, 15, 19];
        let (rec, tl) = team(20, late);
        let m = Members::of(&rec);
        let (rows, left_out) = super::rows(&rec, &m, &tl);
        let ids = |r: &[Row]| r.iter().map(|r| tl[r.member].robot).collect::<Vec<_>>();
        // R1..R6 fill the other figures by id; then the stragglers: R20 twice (two delays,
        // two reasons), R19, R18, R17, R16, R15, and R19 again: twelve rows, by id.
        assert_eq!(ids(&rows), [1, 2, 3, 4, 5, 6, 15, 16, 17, 18, 19, 20]);
        assert!(left_out.is_empty());
        let reasons = |id: u16| {
            rows.iter()
                .find(|r| tl[r.member].robot == id)
                .map(|r| r.reasons.join("; "))
                .unwrap()
        };
        assert_eq!(
            reasons(20),
            "last into gather, +1 ms; last into approach, +2 ms"
        );
        assert_eq!(
            reasons(19),
            "last into grasp, +3 ms; last into retreat, +8 ms"
        );
        assert_eq!(reasons(1), "fills the figures (by id)");

        // A seventh straggler is named but not drawn.
        let (rec, tl) = team(20, [20, 14, 19, 18, 17, 16, 15, 13]);
        let m = Members::of(&rec);
        let (rows, left_out) = super::rows(&rec, &m, &tl);
        assert_eq!(rows.len(), PHASE_ROWS);
        // R20, R14, R19, R18, R17, R16 fill the twelve; R15 and R13 come after.
        assert_eq!(ids(&left_out), [13, 15]);
        assert_eq!(left_out[0].reasons, ["last into retreat, +8 ms"]);
    }

    #[test]
    fn a_small_team_gets_every_member_without_reasons() {
        let (rec, tl) = team(PLOT_MEMBERS, [2; 8]);
        let (rows, left_out) = super::rows(&rec, &Members::of(&rec), &tl);
        assert_eq!(rows.len(), PLOT_MEMBERS);
        assert!(rows.iter().all(|r| r.reasons.is_empty()) && left_out.is_empty());
    }

    #[test]
    fn known_phases_keep_their_colours_and_others_get_the_spares_in_order() {
        let tl = [
            member(1, &[("zeta", 0.0, 1.0, None), ("carry", 1.0, 2.0, None)]),
            member(2, &[("gather", -1.0, 0.5, None), ("alpha", 0.5, 3.0, None)]),
        ];
        let c = phase_colors(&tl);
        let names: Vec<&str> = c.iter().map(|(p, _)| p.as_str()).collect();
        assert_eq!(names, ["gather", "zeta", "alpha", "carry"]);
        assert_eq!(c[0].1, KNOWN_PHASES[0].1);
        assert_eq!(c[3].1, KNOWN_PHASES[4].1);
        assert_eq!((c[1].1, c[2].1), (OTHER_PHASES[0], OTHER_PHASES[1]));
    }
}
