//! The report at team sizes beyond a handful: a team of 64 (chosen members in the time-series
//! figures, every member in the tables and on the map, a report of a few MB at most), a team
//! marching without an object, and small teams drawn whole as before.

mod common;

use std::fs;

use common::TempDir;
use common::team::{self, name, team};
use palanquin_report::report::write_run;

/// Duration and record rate of the large runs: 100 s at 50 Hz per robot (cli records at
/// `sim.record_rate_hz`, 20 Hz by default; 50 Hz is the dense end of what scenarios use).
const DURATION_S: f64 = 100.0;
const RATE_HZ: f64 = 50.0;
/// report.html of 64 members over 100 s measured 1.2 MB carrying and 0.74 MB marching
/// (it was 6.9 MB before the figures drew chosen members only); the bound leaves a margin.
const MAX_HTML_BYTES_64: usize = 3_000_000;
/// Figures that draw chosen members only (the map draws every member's path).
const TIME_SERIES: [&str; 5] = ["arm", "forces", "velocities", "pq", "object"];

/// The HTML of section `id` (up to its closing tag).
fn section<'a>(html: &'a str, id: &str) -> &'a str {
    let start = html
        .find(&format!("<section id=\"{id}\">"))
        .unwrap_or_else(|| panic!("no section {id}"));
    let end = start + html[start..].find("</section>").unwrap();
    &html[start..end]
}

/// The number of points of each SVG polyline in `svg`.
fn polyline_points(svg: &str) -> Vec<usize> {
    svg.split("<polyline")
        .skip(1)
        .map(|p| {
            let at = p.find("points=\"").unwrap() + "points=\"".len();
            p[at..at + p[at..].find('"').unwrap()]
                .split_whitespace()
                .count()
        })
        .collect()
}

fn report(dir: &TempDir, n: usize, duration_s: f64, carry: bool) -> String {
    let rec = team(n, duration_s, RATE_HZ, carry);
    write_run(&dir.0, &rec).unwrap();
    fs::read_to_string(dir.0.join("report.html")).unwrap()
}

#[test]
fn a_team_of_64_draws_chosen_members_and_lists_everyone_in_a_small_report() {
    let dir = TempDir::new("team-64");
    let n = 64;
    let html = report(&dir, n, DURATION_S, true);
    assert!(
        html.len() < MAX_HTML_BYTES_64,
        "report.html of {n} members is {} bytes",
        html.len()
    );
    assert!(!html.contains("NaN"));

    // Every member in the per-member table, one row each, in id order.
    let metrics = section(&html, "metrics");
    let mut at = 0;
    for i in 0..n {
        let cell = format!("<tr><td>{} (id {})</td>", name(i), i + 1);
        assert_eq!(metrics.matches(&cell).count(), 1, "{cell}");
        let found = metrics.find(&cell).unwrap();
        assert!(found > at, "{cell} out of id order");
        at = found;
    }
    // The links table sums 4032 links per sender instead of listing them.
    assert!(metrics.contains("4032 links, summed per sender"));
    assert!(metrics.matches("&rarr;").count() < 2 * n + 20);

    // The time-series figures name the leaders and the worst tracking in their captions, and
    // draw no member that was not chosen.
    let leader = format!("{} (leader", name(team::FIRST_LEADER));
    let second = format!("{} (leader from 60.0 s)", name(team::SECOND_LEADER));
    let worst = format!(
        "{} (worst tracking, 12.3 mm)",
        name(team::worst_tracking(n))
    );
    let arm = format!("{} (worst arm deviation, 4.0 mm)", name(team::ACTIVE_ARM));
    // Member 30 is no leader, tracks in mid-field (6.0 mm) and is named by nothing.
    let other = name(29);
    assert!(
        metrics.contains(&format!("<td>{other} (id 30)</td>")) && !html.contains("drawn: R30"),
        "the fixture's member 30 is not chosen"
    );
    for id in TIME_SERIES {
        let body = section(&html, id);
        assert_eq!(body.matches("<svg").count(), 1, "section {id}");
        let caption = &body[body.find("<figcaption>").unwrap()..];
        assert!(caption.contains("Members shown"), "{id}: {caption}");
        assert!(
            caption.contains("the per-member table lists all 64"),
            "{id}"
        );
        assert!(!body.contains(&other), "{id} draws {other}");
        if id == "velocities" || id == "object" {
            for named in [&leader, &second, &worst, &arm] {
                assert!(
                    caption.contains(named.as_str()),
                    "{id} lacks {named}: {caption}"
                );
            }
            // At most the chosen six are drawn: one legend entry each.
            let svg = &body[..body.find("</svg>").unwrap()];
            let drawn = (0..n).filter(|&i| svg.contains(&name(i))).count();
            assert!((1..=6).contains(&drawn), "{id} draws {drawn} members");
        } else {
            // The arm figures: the only member with an active arm.
            assert!(caption.contains(&arm), "{id}: {caption}");
        }
    }

    // The map: every member's path, each thinned; the whole formation at a few instants.
    let paths = section(&html, "paths");
    let long: Vec<usize> = polyline_points(paths)
        .into_iter()
        .filter(|&p| p >= 100)
        .collect();
    // One long polyline per member's path, and the object's centre (plans are dashed: short
    // pieces).
    assert_eq!(long.len(), n + 1, "long polylines");
    assert!(long.iter().all(|&p| p <= 2000));
    assert!(paths.contains("Actual platform paths of all 64 members"));
    assert!(paths.contains("the whole formation"));
    assert!(paths.contains("\nt = 0 s\n</text>") && paths.contains("\nt = 100 s\n</text>"));
    // A legend of a few entries, not 64: the chosen members are named on the map instead.
    assert!(paths.contains("platforms of the other 58 members"));
    assert!(!paths.contains(" platform\n</text>"));
    // Every platform's arrow at each drawn instant (plus the obstacle's filled circle).
    let instants = paths.matches("\nt = ").count();
    assert!((2..=6).contains(&instants), "{instants} instants");
    assert_eq!(paths.matches("<polygon").count(), n * instants + 1);
}

#[test]
fn the_report_of_64_is_deterministic() {
    let (d1, d2) = (TempDir::new("team-64-a"), TempDir::new("team-64-b"));
    assert_eq!(report(&d1, 64, 20.0, true), report(&d2, 64, 20.0, true));
}

#[test]
fn a_marching_team_has_no_object_figures_and_no_nan() {
    for n in [3, 64] {
        let dir = TempDir::new(&format!("march-{n}"));
        let html = report(&dir, n, DURATION_S, false);
        assert!(!html.contains("NaN"), "{n} members");
        assert!(
            !html.contains("inf<") && !html.contains(">inf"),
            "{n} members"
        );
        // The map and the velocities; nothing of an object, a force or an arm.
        assert_eq!(html.matches("<svg").count(), 2, "{n} members");
        for id in ["arm", "forces", "pq", "object"] {
            assert!(!section(&html, id).contains("<svg"), "{n} members: {id}");
        }
        assert!(section(&html, "object").contains("No object (formation marching)."));
        let metrics = section(&html, "metrics");
        assert!(
            metrics.contains("<tr><th>Object</th><td>no object (formation marching)</td></tr>")
        );
        assert!(metrics.contains("<tr><th>Distance travelled</th><td>30.000 m</td></tr>"));
        for absent in [
            "Distance carried",
            "internal-force error",
            "arm deviation from home",
            "arm deviation max",
            "normal force",
            "bending",
            "object centre",
            "object's centre",
            "object&#39;s centre",
        ] {
            assert!(!html.contains(absent), "{n} members: {absent:?}");
        }
        // Every SVG is a complete, non-empty figure with lines in it.
        for svg in html.split("<svg").skip(1) {
            let svg = &svg[..svg.find("</svg>").expect("closed svg")];
            assert!(polyline_points(svg).iter().any(|&p| p >= 2));
        }
        let summary = fs::read_to_string(dir.0.join("summary.json")).unwrap();
        assert!(summary.contains("\"distance_carried_m\": 30.0"));
    }
}

#[test]
fn small_teams_are_drawn_whole_and_a_seventh_member_starts_the_choice() {
    // Six and fewer: every member in every time-series figure, no choice in the captions,
    // every link listed, a legend entry per member on the map.
    for n in [3, 6] {
        let dir = TempDir::new(&format!("small-{n}"));
        let html = report(&dir, n, 20.0, true);
        assert!(!html.contains("Members shown"), "{n}");
        let velocities = section(&html, "velocities");
        let paths = section(&html, "paths");
        for i in 0..n {
            assert!(
                velocities.contains(&format!("{} v_x cmd", name(i))),
                "{n}: {i}"
            );
            assert!(paths.contains(&format!("{} platform", name(i))), "{n}: {i}");
            assert!(html.contains(&format!("<b>{}</b> (id {}, ", name(i), i + 1)));
        }
        assert_eq!(
            section(&html, "metrics").matches("&rarr;").count(),
            n * (n - 1)
        );
        assert!(paths.contains("poses as arrows every 2 s"));
    }
    // Seven: six drawn (the choice fills up by tracking error), the seventh only in the tables.
    let dir = TempDir::new("small-7");
    let html = report(&dir, 7, 20.0, true);
    let velocities = section(&html, "velocities");
    assert!(velocities.contains("Members shown"));
    let svg = &velocities[..velocities.find("</svg>").unwrap()];
    let drawn = (0..7).filter(|&i| svg.contains(&name(i))).count();
    assert_eq!(drawn, 6);
    assert_eq!(html.matches("drawn: ").count(), 6);
    assert_eq!(
        section(&html, "metrics").matches("&rarr;").count(),
        42,
        "42 links are still listed one by one"
    );
}
