//! `report.html`: one self-contained page. All styling is inline CSS, all figures inline SVG;
//! the page references no script, stylesheet, font, image or URL, so it opens offline and
//! can be mailed or archived as one file.

use std::fmt::Write as _;

use super::ReportError;
use super::format::{html, num, robot_name, time_span};
use super::plots;
use crate::record::{RunRecord, Stat, Summary};

/// Rows of the events table shown on the page; the rest are in `events.csv`.
const MAX_EVENT_ROWS: usize = 2000;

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
    robots_legend(&mut out, rec);

    out.push_str("<section id=\"metrics\">\n<h2>Metrics</h2>\n");
    metrics(&mut out, s);
    robot_metrics(&mut out, s);
    links(&mut out, rec);
    timing(&mut out, rec);
    out.push_str("</section>\n");

    figure(
        &mut out,
        "paths",
        "Paths",
        Some(plots::paths(rec)?),
        &format!(
            "Planned paths of the tracked points (dashed), actual platform paths (solid), the \
             object's centre (grey), poses as arrows every {} s, handovers marked H1, H2, ...; \
             known obstacles filled grey, hidden ones outlined red. Equal axis scaling. \
             (Paper: Fig. 6, 10, 13.)",
            plots_pose_every()
        ),
        "",
    );
    figure(
        &mut out,
        "arm",
        "Arm pose against home",
        plots::arm_pose(rec, t)?,
        "Active arm's effector pose in the arm frame; home dashed. (Paper: Fig. 7, 9, 12.)",
        "No robot has an active arm.",
    );
    figure(
        &mut out,
        "forces",
        "Forces against desired",
        plots::forces(rec, t)?,
        "Wrench applied by the effector on the object (solid) against the desired wrench \
         (dashed). (Paper: Fig. 8.)",
        "No robot has an active arm or a recorded wrench.",
    );
    figure(
        &mut out,
        "velocities",
        "Velocities",
        plots::velocities(rec, t)?,
        "Commanded body velocities (solid) against the ideal feed-forward velocities (dashed); \
         they differ where the look-ahead controller corrects. (Paper: Fig. 11, 12, 14.)",
        "No robots.",
    );
    figure(
        &mut out,
        "pq",
        "P against Q",
        plots::p_vs_q(rec, t)?,
        "The active arm's tracked point P = (p1, p2) against the look-ahead reference \
         Q = (z1, z2), and their difference. (Paper: Fig. 11, 12.)",
        "No robot has an active arm.",
    );
    figure(
        &mut out,
        "object",
        "Object",
        plots::object(rec, t)?,
        "Normal force at each robot's contact, the object's heading, and for a board its \
         largest bending stress as a fraction of the break limit.",
        "No object samples were recorded.",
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

/// The robots with their colours, platform and arm.
fn robots_legend(out: &mut String, rec: &RunRecord) {
    out.push_str("<p class=\"meta\">");
    for (i, r) in rec.robots.iter().enumerate() {
        let c = plots::robot_color(i);
        let _ = write!(
            out,
            "{}<span class=\"swatch\" style=\"background: rgb({},{},{})\"></span>\
             <b>{}</b> (id {}, {} platform, {} arm)",
            if i > 0 { " &middot; " } else { "" },
            c.0,
            c.1,
            c.2,
            html(&r.name),
            r.id,
            html(&r.platform),
            html(&r.arm)
        );
    }
    out.push_str("</p>\n");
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
fn metrics(out: &mut String, s: &Summary) {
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
    row(
        out,
        "Distance carried",
        &format!("{} m", num(s.distance_carried_m, 3)),
    );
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
/// estimate's error, oldest plan.
fn robot_metrics(out: &mut String, s: &Summary) {
    if s.robots.is_empty() {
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

/// Per-link datagram counts.
fn links(out: &mut String, rec: &RunRecord) {
    let links = &rec.summary.links;
    if links.is_empty() {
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

/// The stops table: each stop's cause, how together and how long, and what the formation and
/// the arms went through during it.
fn stops(out: &mut String, rec: &RunRecord) {
    let stops = &rec.summary.stops;
    if stops.is_empty() {
        return;
    }
    out.push_str(
        "<h3>Stops</h3>\n<table>\n<tr><th>t [s]</th><th>first</th><th>cause</th>\
         <th>spread [ms]</th><th>to rest [s]</th><th>formation error max [mm]</th>\
         <th>arm deviation max (x_a / y_a mm, theta_a deg)</th></tr>\n",
    );
    for s in stops {
        let arms: Vec<String> = s
            .arm_dev_max
            .iter()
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
        let _ = writeln!(
            out,
            "<tr><td class=\"n\">{}</td><td>{}</td><td>{}</td><td class=\"n\">{}</td>\
             <td class=\"n\">{}</td><td class=\"n\">{}</td><td>{}</td></tr>",
            num(s.t, 3),
            html(&robot_name(&rec.robots, s.robot)),
            html(&s.cause),
            num(s.spread_s * 1e3, 0),
            s.duration_s.map_or("still moving".into(), |d| num(d, 2)),
            num(s.formation_err_max_m * 1e3, 1),
            html(&arms.join("; "))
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
