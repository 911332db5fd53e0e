//! `report.html`: one self-contained page. All styling is inline CSS, all figures inline SVG;
//! the page references no script, stylesheet, font, image or URL, so it opens offline and
//! can be mailed or archived as one file.
//!
//! A team of more than [`PLOT_MEMBERS`] gets the large-team page: figures of chosen members
//! (see [`members`](super::members)) whose captions name them and say why, a one-line team
//! description instead of a legend per member, a per-member table sorted by id that says
//! which members the figures draw, and links summed per sender once there are more than
//! [`MAX_LINK_ROWS`]. A run without an object (a formation marching) says so where the
//! object would be described and has no object or force figures. A run with phase events gets
//! a phases section (the timeline and the per-phase table); one without has none.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use super::ReportError;
use super::format::{html, num, robot_name, time_span};
use super::members::{MUTED, Members, PLOT_MEMBERS};
use super::plots::{self, Drawn};
use crate::phases as phase_data;
use crate::record::{LinkStats, PhaseMetrics, RunRecord, Stat};

/// Rows of the events table shown on the page; the rest are in `events.csv`.
const MAX_EVENT_ROWS: usize = 2000;

/// Most links listed one by one (a team of 8 has 56); more are summed per sender, with the
/// [`WORST_LINKS`] worst by loss listed (a team of 64 has 4032 links).
const MAX_LINK_ROWS: usize = 64;
/// Links listed by loss under a per-sender table.
const WORST_LINKS: usize = 10;

/// What the page says where the object would be described, when there is none.
const NO_OBJECT: &str = "no object (formation marching)";

/// A run whose team carried nothing: robots, but no object samples.
fn marching(rec: &RunRecord) -> bool {
    rec.object.is_empty() && !rec.robots.is_empty()
}

const STYLE: &str = "
body { font-family: system-ui, -apple-system, 'Segoe UI', Roboto, Helvetica, Arial, sans-serif;
       color: #222; margin: 0 auto; max-width: 1140px; padding: 16px 20px 60px; line-height: 1.4; }
h1 { font-size: 1.6em; margin: 0.4em 0 0.1em; }
h2 { font-size: 1.25em; margin: 1.6em 0 0.4em; border-bottom: 1px solid #ddd; padding-bottom: 0.2em; }
.meta { color: #555; margin: 0 0 0.6em; }
.desc { white-space: pre-wrap; margin: 0.4em 0 1em; }
.badge { display: inline-block; padding: 0.15em 0.7em; border-radius: 0.3em; font-weight: bold;
         color: #fff; }
.ok { background: #2e7d32; } .fail { background: #c62828; }
table { border-collapse: collapse; margin: 0.4em 0 1em; font-size: 0.9em; }
th, td { border: 1px solid #ddd; padding: 0.25em 0.6em; text-align: left; vertical-align: top; }
th { background: #f4f4f4; }
td:first-child { white-space: nowrap; }
td.n { text-align: right; font-variant-numeric: tabular-nums; }
figure { margin: 0.5em 0 1.2em; }
figcaption { color: #555; font-size: 0.9em; margin-top: 0.2em; }
svg { max-width: 100%; height: auto; display: block; }
.swatch { display: inline-block; width: 0.9em; height: 0.9em; border-radius: 0.15em;
          vertical-align: -0.1em; margin-right: 0.3em; }
.note { color: #666; font-style: italic; }
";

/// The whole page.
pub(crate) fn render(rec: &RunRecord) -> Result<String, ReportError> {
    let s = &rec.summary;
    let t = time_span(rec);
    let title = if rec.title.is_empty() {
        s.scenario.as_str()
    } else {
        rec.title.as_str()
    };
    let mut out = String::with_capacity(1 << 20);
    let _ = write!(
        out,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <title>{} (seed {}): palanquin run report</title>\n<style>{STYLE}</style>\n</head>\n<body>\n",
        html(title),
        s.seed
    );
    let _ = write!(out, "<h1>{}</h1>\n<p class=\"meta\">", html(title));
    let _ = write!(
        out,
        "scenario <b>{}</b> &middot; seed <b>{}</b> &middot; simulated {} s &middot; ",
        html(&s.scenario),
        s.seed,
        num(s.duration_s, 2)
    );
    if s.success {
        out.push_str("<span class=\"badge ok\">SUCCESS</span>");
    } else {
        out.push_str("<span class=\"badge fail\">FAILED</span>");
    }
    out.push_str("</p>\n");
    if !rec.description.is_empty() {
        let _ = writeln!(out, "<p class=\"desc\">{}</p>", html(&rec.description));
    }
    let m = Members::of(rec);
    robots_legend(&mut out, rec, &m);

    out.push_str("<section id=\"metrics\">\n<h2>Metrics</h2>\n");
    metrics(&mut out, rec);
    robot_metrics(&mut out, rec, &m);
    links(&mut out, rec);
    timing(&mut out, rec);
    out.push_str("</section>\n");
    phases(&mut out, rec, &m, t)?;

    let map = plots::paths(rec, &m)?;
    let caption = paths_caption(rec, &m, &map);
    figure(&mut out, "paths", "Paths", Some(map.svg), &caption, "");
    let drawn = |d: Option<Drawn>, caption: &str, what: &str| {
        d.map(|d| {
            let text = format!("{caption}{}", m.caption(rec, &d.members, what));
            (d.svg, text)
        })
    };
    figure_of(
        &mut out,
        "arm",
        "Arm pose against home",
        drawn(
            plots::arm_pose(rec, &m, t)?,
            "Active arm's effector pose in the arm frame; home dashed. (Paper: Fig. 7, 9, 12.)",
            "with an active arm",
        ),
        "No robot has an active arm.",
    );
    figure_of(
        &mut out,
        "forces",
        "Forces against desired",
        drawn(
            plots::forces(rec, &m, t)?,
            "Wrench applied by the effector on the object (solid) against the desired wrench \
             (dashed). (Paper: Fig. 8.)",
            "that applied a force",
        ),
        if marching(rec) {
            "No object (formation marching): no force applied to one."
        } else {
            "No robot has an active arm or a recorded wrench."
        },
    );
    figure_of(
        &mut out,
        "velocities",
        "Velocities",
        drawn(
            plots::velocities(rec, &m, t)?,
            "Commanded body velocities (solid) against the ideal feed-forward velocities \
             (dashed); they differ where the look-ahead controller corrects. \
             (Paper: Fig. 11, 12, 14.)",
            "",
        ),
        "No robots.",
    );
    figure_of(
        &mut out,
        "pq",
        "P against Q",
        drawn(
            plots::p_vs_q(rec, &m, t)?,
            "The active arm's tracked point P = (p1, p2) against the look-ahead reference \
             Q = (z1, z2), and their difference. (Paper: Fig. 11, 12.)",
            "with an active arm",
        ),
        "No robot has an active arm.",
    );
    let object_caption = if m.large {
        format!(
            "Normal force at the drawn members' contacts, the smallest and largest over all \
             {} contacts (grey), the object's heading, and for a board its largest bending \
             stress as a fraction of the break limit.",
            rec.robots.len()
        )
    } else {
        "Normal force at each robot's contact, the object's heading, and for a board its \
         largest bending stress as a fraction of the break limit."
            .to_string()
    };
    figure_of(
        &mut out,
        "object",
        "Object",
        drawn(plots::object(rec, &m, t)?, &object_caption, ""),
        if marching(rec) {
            "No object (formation marching)."
        } else {
            "No object samples were recorded."
        },
    );

    out.push_str("<section id=\"events\">\n<h2>Events</h2>\n");
    stops(&mut out, rec);
    events(&mut out, rec);
    out.push_str("</section>\n</body>\n</html>\n");
    Ok(out)
}

fn plots_pose_every() -> String {
    num(plots::POSE_EVERY_S, 0)
}

/// The map's caption: what is drawn how, and for a large team which members stand out and
/// when the whole formation is drawn.
fn paths_caption(rec: &RunRecord, m: &Members, map: &plots::PathsFigure) -> String {
    let object = if rec.object.is_empty() {
        ""
    } else {
        "the object's centre (grey), "
    };
    if !m.large {
        return format!(
            "Planned paths of the tracked points (dashed), actual platform paths (solid), \
             {object}poses as arrows every {} s, handovers marked H1, H2, ...; known obstacles \
             filled grey, hidden ones outlined red. Equal axis scaling. (Paper: Fig. 6, 10, 13.)",
            plots_pose_every()
        );
    }
    let n = rec.robots.len();
    let k = m.chosen.len();
    let times: Vec<String> = map.snapshots.iter().map(|t| num(*t, 0)).collect();
    let formation = if times.is_empty() {
        String::new()
    } else {
        format!(
            "the whole formation (every platform's pose as an arrow, the formation's outline \
             grey) at t = {} s, ",
            times.join(", ")
        )
    };
    let chosen: Vec<usize> = m.chosen.iter().map(|p| p.index).collect();
    let planned = if rec.planned.iter().any(|p| p.len() >= 2) {
        "planned paths of the chosen members' tracked points (dashed), "
    } else {
        ""
    };
    format!(
        "Actual platform paths of all {n} members (solid, each thinned to at most {} points): \
         the {k} chosen members in colour and named where they end, the other {} grey; \
         {planned}{object}{formation}handovers marked H1, H2, ... on the paths of the chosen \
         members that led; known obstacles filled grey, hidden ones outlined red. Equal axis \
         scaling. (Paper: Fig. 6, 10, 13.){}",
        map.points_per_path,
        n - k,
        m.caption(rec, &chosen, "")
    )
}

/// A figure section from a drawn figure and its caption, or a note saying why it is empty.
fn figure_of(out: &mut String, id: &str, heading: &str, fig: Option<(String, String)>, none: &str) {
    match fig {
        Some((svg, caption)) => figure(out, id, heading, Some(svg), &caption, none),
        None => figure(out, id, heading, None, "", none),
    }
}

/// A figure section, or a note saying why it is empty.
fn figure(
    out: &mut String,
    id: &str,
    heading: &str,
    svg: Option<String>,
    caption: &str,
    none: &str,
) {
    let _ = writeln!(out, "<section id=\"{id}\">\n<h2>{}</h2>", html(heading));
    match svg {
        Some(svg) => {
            let _ = writeln!(
                out,
                "<figure>\n{svg}<figcaption>{}</figcaption>\n</figure>",
                html(caption)
            );
        }
        None => {
            let _ = writeln!(out, "<p class=\"note\">{}</p>", html(none));
        }
    }
    out.push_str("</section>\n");
}

fn swatch(out: &mut String, c: plotters::style::RGBColor) {
    let _ = write!(
        out,
        "<span class=\"swatch\" style=\"background: rgb({},{},{})\"></span>",
        c.0, c.1, c.2
    );
}

/// An arm kind as the legend reads it: "fork arm", "no arm".
fn arm_text(arm: &str) -> String {
    if arm == "none" {
        "no arm".into()
    } else {
        format!("{} arm", html(arm))
    }
}

/// The robots with their colours, platform and arm; for a large team, the team's make-up in
/// one line and the drawn members with their colours and why.
fn robots_legend(out: &mut String, rec: &RunRecord, m: &Members) {
    out.push_str("<p class=\"meta\">");
    if !m.large {
        for (i, r) in rec.robots.iter().enumerate() {
            if i > 0 {
                out.push_str(" &middot; ");
            }
            swatch(out, m.color(i));
            let _ = write!(
                out,
                "<b>{}</b> (id {}, {} platform, {})",
                html(&r.name),
                r.id,
                html(&r.platform),
                arm_text(&r.arm)
            );
        }
        out.push_str("</p>\n");
        return;
    }
    let count = |f: fn(&crate::record::RobotInfo) -> &str| -> String {
        let mut kinds: BTreeMap<&str, usize> = BTreeMap::new();
        for r in &rec.robots {
            *kinds.entry(f(r)).or_default() += 1;
        }
        kinds
            .iter()
            .map(|(k, n)| match *k {
                "none" => format!("{n} without an arm"),
                k => format!("{n} {}", html(k)),
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    let ids = rec.robots.iter().map(|r| r.id);
    let (lo, hi) = (ids.clone().min().unwrap_or(0), ids.max().unwrap_or(0));
    let _ = write!(
        out,
        "<b>{}</b> members (ids {lo} to {hi}); platforms: {}; arms: {}. Drawn in colour: ",
        rec.robots.len(),
        count(|r| r.platform.as_str()),
        count(|r| r.arm.as_str())
    );
    for (k, p) in m.chosen.iter().enumerate() {
        if k > 0 {
            out.push_str(" &middot; ");
        }
        swatch(out, m.color(p.index));
        let _ = write!(out, "<b>{}</b>", html(&rec.robots[p.index].name));
        if !p.reasons.is_empty() {
            let _ = write!(out, " ({})", html(&p.reasons.join("; ")));
        }
    }
    out.push_str(" &middot; ");
    swatch(out, MUTED);
    let _ = writeln!(
        out,
        "the other {} (every member is in the per-member table).</p>",
        rec.robots.len() - m.chosen.len()
    );
}

fn row(out: &mut String, key: &str, value: &str) {
    let _ = writeln!(
        out,
        "<tr><th>{}</th><td>{}</td></tr>",
        html(key),
        html(value)
    );
}

fn stat_mm(s: &Stat) -> String {
    format!(
        "max {} mm, RMS {} mm",
        num(s.max * 1000.0, 1),
        num(s.rms * 1000.0, 1)
    )
}

/// The team-level metrics.
fn metrics(out: &mut String, rec: &RunRecord) {
    let s = &rec.summary;
    out.push_str("<table>\n");
    row(out, "Result", if s.success { "success" } else { "failed" });
    row(out, "Failure", s.failure.as_deref().unwrap_or("none"));
    row(
        out,
        "Failure time",
        &s.failure_time
            .map_or("-".into(), |t| format!("{} s", num(t, 3))),
    );
    row(
        out,
        "Stop reason",
        s.stop_reason.as_deref().unwrap_or("none"),
    );
    row(
        out,
        "Simulated time",
        &format!("{} s", num(s.duration_s, 3)),
    );
    if marching(rec) {
        row(out, "Object", NO_OBJECT);
        row(
            out,
            "Distance travelled",
            &format!("{} m", num(s.distance_carried_m, 3)),
        );
    } else {
        row(
            out,
            "Distance carried",
            &format!("{} m", num(s.distance_carried_m, 3)),
        );
    }
    row(out, "Formation error", &stat_mm(&s.formation_err));
    row(
        out,
        "Minimum obstacle clearance",
        &s.min_clearance_m
            .map_or("no obstacles".into(), |c| format!("{} m", num(c, 3))),
    );
    let handovers = if s.handovers_s.is_empty() {
        "none".to_string()
    } else {
        s.handovers_s
            .iter()
            .map(|t| format!("{} s", num(*t, 2)))
            .collect::<Vec<_>>()
            .join(", ")
    };
    row(out, "Handovers", &handovers);
    out.push_str("</table>\n");
}

fn cells3(out: &mut String, v: Option<[Stat; 3]>, scale: [f64; 3], decimals: usize) {
    match v {
        Some(st) => {
            for pick in [|s: &Stat| s.max, |s: &Stat| s.rms] {
                let text: Vec<String> = (0..3)
                    .map(|k| num(pick(&st[k]) * scale[k], decimals))
                    .collect();
                let _ = write!(out, "<td class=\"n\">{}</td>", text.join(" / "));
            }
        }
        None => out.push_str("<td>-</td><td>-</td>"),
    }
}

/// Per-robot metrics: arm deviation, force error, tracking error (against ground truth) and the
/// estimate's error, oldest plan. A small team carrying an object gets the full table in the
/// summary's order; a large team or a marching one the compact table.
fn robot_metrics(out: &mut String, rec: &RunRecord, m: &Members) {
    let s = &rec.summary;
    if s.robots.is_empty() {
        return;
    }
    if m.large || marching(rec) {
        compact_robot_metrics(out, rec, m);
        return;
    }
    out.push_str(
        "<table>\n<tr><th rowspan=\"2\">robot</th>\
         <th colspan=\"2\">arm deviation from home x_a / y_a / theta_a [mm / mm / deg]</th>\
         <th colspan=\"2\">internal-force error Fx / Fy / Mz [N / N / N m]</th>\
         <th colspan=\"2\">tracking error, true [mm]</th>\
         <th colspan=\"2\">estimate error [mm]</th><th rowspan=\"2\">oldest plan [s]</th></tr>\n\
         <tr><th>max</th><th>RMS</th><th>max</th><th>RMS</th><th>max</th><th>RMS</th>\
         <th>max</th><th>RMS</th></tr>\n",
    );
    let deg = 180.0 / std::f64::consts::PI;
    for r in &s.robots {
        let _ = write!(out, "<tr><td>{} (id {})</td>", html(&r.name), r.id);
        cells3(out, r.arm_dev, [1000.0, 1000.0, deg], 1);
        cells3(out, r.force_err, [1.0, 1.0, 1.0], 2);
        let _ = writeln!(
            out,
            "<td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td>\
             <td class=\"n\">{}</td><td class=\"n\">{}</td></tr>",
            num(r.tracking_err.max * 1000.0, 1),
            num(r.tracking_err.rms * 1000.0, 1),
            num(r.estimate_err.max * 1000.0, 1),
            num(r.estimate_err.rms * 1000.0, 1),
            num(r.oldest_plan_s, 3)
        );
    }
    out.push_str("</table>\n");
}

/// The per-member table of a large or marching team: one row per member sorted by id, the
/// arm and force columns only where some member has them (force errors only with an object),
/// and for a large team which members the figures draw and why.
fn compact_robot_metrics(out: &mut String, rec: &RunRecord, m: &Members) {
    let s = &rec.summary;
    let arm = s.robots.iter().any(|r| r.arm_dev.is_some());
    let force = !marching(rec) && s.robots.iter().any(|r| r.force_err.is_some());
    let mut rows: Vec<&crate::record::RobotMetrics> = s.robots.iter().collect();
    rows.sort_by_key(|r| r.id);
    if m.large {
        let _ = writeln!(
            out,
            "<p class=\"meta\">Every member, by id. The figures draw the {} members marked \
             in the last column.</p>",
            m.chosen.len()
        );
    }
    out.push_str("<table>\n<tr><th rowspan=\"2\">robot</th>");
    if arm {
        out.push_str(
            "<th colspan=\"2\">arm deviation from home x_a / y_a / theta_a [mm / mm / deg]</th>",
        );
    }
    if force {
        out.push_str("<th colspan=\"2\">internal-force error Fx / Fy / Mz [N / N / N m]</th>");
    }
    out.push_str(
        "<th colspan=\"2\">tracking error, true [mm]</th>\
         <th colspan=\"2\">estimate error [mm]</th><th rowspan=\"2\">oldest plan [s]</th>",
    );
    if m.large {
        out.push_str("<th rowspan=\"2\">in the figures</th>");
    }
    out.push_str("</tr>\n<tr>");
    let sub = "<th>max</th><th>RMS</th>";
    for _ in 0..(2 + usize::from(arm) + usize::from(force)) {
        out.push_str(sub);
    }
    out.push_str("</tr>\n");
    let deg = 180.0 / std::f64::consts::PI;
    for r in rows {
        let _ = write!(out, "<tr><td>{} (id {})</td>", html(&r.name), r.id);
        if arm {
            cells3(out, r.arm_dev, [1000.0, 1000.0, deg], 1);
        }
        if force {
            cells3(out, r.force_err, [1.0, 1.0, 1.0], 2);
        }
        let _ = write!(
            out,
            "<td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td>\
             <td class=\"n\">{}</td><td class=\"n\">{}</td>",
            num(r.tracking_err.max * 1000.0, 1),
            num(r.tracking_err.rms * 1000.0, 1),
            num(r.estimate_err.max * 1000.0, 1),
            num(r.estimate_err.rms * 1000.0, 1),
            num(r.oldest_plan_s, 3)
        );
        if m.large {
            let index = rec.robots.iter().position(|i| i.id == r.id);
            let (reasons, drawn) = index.map_or((&[][..], false), |i| m.reasons(i));
            let note = match (drawn, reasons.is_empty()) {
                (true, _) => format!("drawn: {}", reasons.join("; ")),
                (false, false) => {
                    format!("not drawn (limit {PLOT_MEMBERS}): {}", reasons.join("; "))
                }
                (false, true) => "-".into(),
            };
            let _ = write!(out, "<td>{}</td>", html(&note));
        }
        out.push_str("</tr>\n");
    }
    out.push_str("</table>\n");
}

/// A link's sender: a robot, or for id 0 every source whose datagrams the receiver could not
/// charge to a member (bad MAC, another team, garbage, an unknown sender; `palanquin run`'s
/// `run.json` and the "rejects" events give them by reason).
fn link_source(rec: &RunRecord, from: u16) -> String {
    if from == 0 {
        "any (unauthenticated)".into()
    } else {
        robot_name(&rec.robots, from)
    }
}

fn loss_pct(l: &LinkStats) -> String {
    if l.sent > 0 {
        num(100.0 * l.lost as f64 / l.sent as f64, 2)
    } else {
        "-".into()
    }
}

/// Per-link datagram counts: every link, or past [`MAX_LINK_ROWS`] the sums per sender, the
/// team's total and the worst links by loss.
fn links(out: &mut String, rec: &RunRecord) {
    let links = &rec.summary.links;
    if links.is_empty() {
        return;
    }
    if links.len() > MAX_LINK_ROWS {
        link_sums(out, rec);
        return;
    }
    out.push_str(
        "<table>\n<tr><th>link</th><th>sent</th><th>lost</th><th>lost [%]</th>\
         <th>accepted</th><th>rejected</th></tr>\n",
    );
    for l in links {
        let pct = if l.sent > 0 {
            num(100.0 * l.lost as f64 / l.sent as f64, 2)
        } else {
            "-".into()
        };
        let _ = writeln!(
            out,
            "<tr><td>{} &rarr; {}</td><td class=\"n\">{}</td><td class=\"n\">{}</td>\
             <td class=\"n\">{pct}</td><td class=\"n\">{}</td><td class=\"n\">{}</td></tr>",
            html(&link_source(rec, l.from)),
            html(&robot_name(&rec.robots, l.to)),
            l.sent,
            l.lost,
            l.accepted,
            l.rejected
        );
    }
    out.push_str("</table>\n");
}

/// A large team's links: per sender the sums over its links (and its worst link), the total,
/// then the [`WORST_LINKS`] links with the largest loss (ties: more lost first, then by ids).
fn link_sums(out: &mut String, rec: &RunRecord) {
    let links = &rec.summary.links;
    let loss = |l: &LinkStats| {
        if l.sent > 0 {
            l.lost as f64 / l.sent as f64
        } else {
            0.0
        }
    };
    let worse = |a: &&LinkStats, b: &&LinkStats| {
        loss(b)
            .total_cmp(&loss(a))
            .then(b.lost.cmp(&a.lost))
            .then((a.from, a.to).cmp(&(b.from, b.to)))
    };
    let mut per: BTreeMap<u16, (LinkStats, usize, Option<&LinkStats>)> = BTreeMap::new();
    let mut total = LinkStats::default();
    for l in links {
        let e = per.entry(l.from).or_insert_with(|| {
            (
                LinkStats {
                    from: l.from,
                    ..LinkStats::default()
                },
                0,
                None,
            )
        });
        for (sum, add) in [(&mut e.0, l), (&mut total, l)] {
            sum.sent += add.sent;
            sum.lost += add.lost;
            sum.accepted += add.accepted;
            sum.rejected += add.rejected;
        }
        e.1 += 1;
        if e.2.is_none_or(|w| worse(&l, &w).is_lt()) {
            e.2 = Some(l);
        }
    }
    let _ = writeln!(
        out,
        "<p class=\"meta\">{} links, summed per sender (summary.json lists each link).</p>",
        links.len()
    );
    out.push_str(
        "<table>\n<tr><th>sender</th><th>links</th><th>sent</th><th>lost</th><th>lost [%]</th>\
         <th>accepted</th><th>rejected</th><th>worst link, lost [%]</th></tr>\n",
    );
    let cells = |out: &mut String, l: &LinkStats| {
        let _ = write!(
            out,
            "<td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td>\
             <td class=\"n\">{}</td><td class=\"n\">{}</td>",
            l.sent,
            l.lost,
            loss_pct(l),
            l.accepted,
            l.rejected
        );
    };
    for (from, (sum, count, worst)) in &per {
        let _ = write!(
            out,
            "<tr><td>{}</td><td class=\"n\">{count}</td>",
            html(&link_source(rec, *from))
        );
        cells(out, sum);
        let worst = worst.map_or(String::new(), |w| {
            format!(
                "&rarr; {}: {}",
                html(&robot_name(&rec.robots, w.to)),
                loss_pct(w)
            )
        });
        let _ = writeln!(out, "<td>{worst}</td></tr>");
    }
    let _ = write!(out, "<tr><th>all</th><td class=\"n\">{}</td>", links.len());
    cells(out, &total);
    out.push_str("<td></td></tr>\n</table>\n");

    let mut worst: Vec<&LinkStats> = links.iter().collect();
    worst.sort_by(worse);
    let _ = writeln!(
        out,
        "<p class=\"meta\">The {} links with the largest loss:</p>",
        WORST_LINKS.min(worst.len())
    );
    out.push_str(
        "<table>\n<tr><th>link</th><th>sent</th><th>lost</th><th>lost [%]</th>\
         <th>accepted</th><th>rejected</th></tr>\n",
    );
    for l in worst.into_iter().take(WORST_LINKS) {
        let _ = write!(
            out,
            "<tr><td>{} &rarr; {}</td>",
            html(&link_source(rec, l.from)),
            html(&robot_name(&rec.robots, l.to))
        );
        cells(out, l);
        out.push_str("</tr>\n");
    }
    out.push_str("</table>\n");
}

/// The stops table: each stop's cause, how together and how long, and what the formation and
/// the arms went through during it (the arms' column only when some stop has an arm in it or
/// the team carried an object; past [`PLOT_MEMBERS`] arms, the worst of them).
fn stops(out: &mut String, rec: &RunRecord) {
    let stops = &rec.summary.stops;
    if stops.is_empty() {
        return;
    }
    let arm_column = !marching(rec) || stops.iter().any(|s| !s.arm_dev_max.is_empty());
    out.push_str(
        "<h3>Stops</h3>\n<table>\n<tr><th>t [s]</th><th>first</th><th>cause</th>\
         <th>spread [ms]</th><th>to rest [s]</th><th>formation error max [mm]</th>",
    );
    if arm_column {
        out.push_str("<th>arm deviation max (x_a / y_a mm, theta_a deg)</th>");
    }
    out.push_str("</tr>\n");
    for s in stops {
        let arms = arm_list(rec, &s.arm_dev_max);
        let _ = write!(
            out,
            "<tr><td class=\"n\">{}</td><td>{}</td><td>{}</td><td class=\"n\">{}</td>\
             <td class=\"n\">{}</td><td class=\"n\">{}</td>",
            num(s.t, 3),
            html(&robot_name(&rec.robots, s.robot)),
            html(&s.cause),
            num(s.spread_s * 1e3, 0),
            s.duration_s.map_or("still moving".into(), |d| num(d, 2)),
            num(s.formation_err_max_m * 1e3, 1),
        );
        if arm_column {
            let _ = write!(out, "<td>{}</td>", html(&arms));
        }
        out.push_str("</tr>\n");
    }
    out.push_str("</table>\n");
}

/// Arms' largest deviations from home as the stops and phases tables list them: "B: x_a /
/// y_a mm / theta_a deg" each, past [`PLOT_MEMBERS`] arms the worst of them by position (ties
/// by id) and how many more summary.json has.
fn arm_list(rec: &RunRecord, arm_dev_max: &[(u16, [f64; 3])]) -> String {
    let mut listed: Vec<&(u16, [f64; 3])> = arm_dev_max.iter().collect();
    let more = listed.len().saturating_sub(PLOT_MEMBERS);
    if more > 0 {
        // The worst by position (ties by id), in id order.
        listed.sort_by(|a, b| {
            b.1[0]
                .max(b.1[1])
                .total_cmp(&a.1[0].max(a.1[1]))
                .then(a.0.cmp(&b.0))
        });
        listed.truncate(PLOT_MEMBERS);
        listed.sort_by_key(|a| a.0);
    }
    let mut arms: Vec<String> = listed
        .into_iter()
        .map(|(id, d)| {
            format!(
                "{}: {} / {} / {}",
                robot_name(&rec.robots, *id),
                num(d[0] * 1e3, 1),
                num(d[1] * 1e3, 1),
                num(d[2].to_degrees(), 2)
            )
        })
        .collect();
    if more > 0 {
        arms.push(format!("{more} more in summary.json"));
    }
    arms.join("; ")
}

/// The phases section: the legend of the phases' colours, the timeline and the per-phase
/// table (`summary.phases`; computed from the events when the summary lacks them). Nothing
/// for a run without phases.
fn phases(
    out: &mut String,
    rec: &RunRecord,
    m: &Members,
    t: (f64, f64),
) -> Result<(), ReportError> {
    let timeline = phase_data::timeline(rec);
    let metrics: Vec<PhaseMetrics> = if rec.summary.phases.is_empty() {
        phase_data::phase_metrics_of(rec, &timeline)
    } else {
        rec.summary.phases.clone()
    };
    if timeline.is_empty() && metrics.is_empty() {
        return Ok(());
    }
    out.push_str("<section id=\"phases\">\n<h2>Phases</h2>\n");
    let abort = phase_data::abort(rec);
    if let Some(fig) = plots::phase_timeline(rec, m, &timeline, abort.map(|e| e.t), t)? {
        out.push_str("<p class=\"meta\">");
        for (k, (phase, color)) in plots::phase_colors(&timeline).into_iter().enumerate() {
            if k > 0 {
                out.push_str(" &middot; ");
            }
            swatch(out, color);
            out.push_str(&html(&phase));
        }
        out.push_str("</p>\n");
        let mut caption = "Each member's phases against time: full colour from entering a phase \
                           until the member confirmed its part done, pale while it then waited \
                           for the others; a bar full colour to its end was never confirmed."
            .to_string();
        if let Some(e) = abort {
            let _ = write!(
                caption,
                " The red line is the abort at {} s ({}); bars outlined red were entered under it.",
                num(e.t, 2),
                e.detail
            );
        }
        if m.large {
            let name = |k: usize| robot_name(&rec.robots, timeline[k].robot);
            let list = |rows: &[plots::PhaseRow]| {
                rows.iter()
                    .map(|r| format!("{} ({})", name(r.member), r.reasons.join("; ")))
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            let _ = write!(
                caption,
                " Rows: {} of the {} members with phases, at most {}: {}. The table below \
                 counts all {}; phases.csv lists every member's spans.",
                fig.rows.len(),
                timeline.len(),
                plots::PHASE_ROWS,
                list(&fig.rows),
                timeline.len()
            );
            if !fig.left_out.is_empty() {
                let _ = write!(
                    caption,
                    " Named but not drawn (limit {}): {}.",
                    plots::PHASE_ROWS,
                    list(&fig.left_out)
                );
            }
        }
        let _ = writeln!(
            out,
            "<figure>\n{}<figcaption>{}</figcaption>\n</figure>",
            fig.svg,
            html(&caption)
        );
    }
    if !metrics.is_empty() {
        phase_table(out, rec, &metrics);
    }
    out.push_str("</section>\n");
    Ok(())
}

/// The per-phase table: times, members, the peak squeeze (with an object) and the arms'
/// deviation (with an active arm).
fn phase_table(out: &mut String, rec: &RunRecord, metrics: &[PhaseMetrics]) {
    let squeeze = metrics.iter().any(|p| p.squeeze_max_n.is_some());
    let arm = metrics.iter().any(|p| !p.arm_dev_max.is_empty());
    out.push_str(
        "<table>\n<tr><th>phase</th><th>from [s]</th><th>to [s]</th><th>duration [s]</th>\
         <th>entry spread [ms]</th><th>members in</th><th>confirmed</th>",
    );
    if squeeze {
        out.push_str("<th>peak squeeze [N]</th>");
    }
    if arm {
        out.push_str("<th>arm deviation max (x_a / y_a mm, theta_a deg)</th>");
    }
    out.push_str("<th>under abort</th></tr>\n");
    for p in metrics {
        let _ = write!(
            out,
            "<tr><td>{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td>\
             <td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td>\
             <td class=\"n\">{}</td>",
            html(&p.phase),
            num(p.start_s, 3),
            num(p.end_s, 3),
            num(p.duration_s, 3),
            num(p.entry_spread_s * 1e3, 0),
            p.members,
            p.confirmed
        );
        if squeeze {
            let f = p.squeeze_max_n.map_or("-".into(), |f| num(f, 1));
            let _ = write!(out, "<td class=\"n\">{f}</td>");
        }
        if arm {
            let _ = write!(out, "<td>{}</td>", html(&arm_list(rec, &p.arm_dev_max)));
        }
        let _ = writeln!(
            out,
            "<td>{}</td></tr>",
            if p.aborted { "yes" } else { "no" }
        );
    }
    out.push_str("</table>\n");
}

/// The events table (the first [`MAX_EVENT_ROWS`]).
fn events(out: &mut String, rec: &RunRecord) {
    if rec.events.is_empty() {
        out.push_str("<p class=\"note\">No events.</p>\n");
        return;
    }
    out.push_str("<table>\n<tr><th>t [s]</th><th>robot</th><th>kind</th><th>detail</th></tr>\n");
    for e in rec.events.iter().take(MAX_EVENT_ROWS) {
        let _ = writeln!(
            out,
            "<tr><td class=\"n\">{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            num(e.t, 3),
            html(&robot_name(&rec.robots, e.robot)),
            html(&e.kind),
            html(&e.detail)
        );
    }
    out.push_str("</table>\n");
    if rec.events.len() > MAX_EVENT_ROWS {
        let _ = writeln!(
            out,
            "<p class=\"note\">{} more events in events.csv.</p>",
            rec.events.len() - MAX_EVENT_ROWS
        );
    }
}

/// The timing table of a run of real processes (nothing for a simulation).
fn timing(out: &mut String, rec: &RunRecord) {
    if rec.timing.is_empty() {
        return;
    }
    out.push_str(
        "<h3>Timing</h3>\n<table>\n<tr><th>daemon</th><th>what</th><th>period ms</th>\
         <th>count</th><th>p50 us</th><th>p99 us</th><th>p99.9 us</th><th>max us</th>\
         <th>missed</th></tr>\n",
    );
    for r in &rec.timing {
        let _ = writeln!(
            out,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td>\
             <td>{}</td><td>{}</td></tr>",
            html(&r.daemon),
            html(&r.what),
            num(r.period_s * 1e3, 1),
            r.count,
            num(r.p50_s * 1e6, 0),
            num(r.p99_s * 1e6, 0),
            num(r.p999_s * 1e6, 0),
            num(r.max_s * 1e6, 0),
            r.missed.map_or("-".to_string(), |m| m.to_string())
        );
    }
    out.push_str("</table>\n");
}
