//! End-to-end tests of `write_run` on a synthetic record, plus the terminal tables.

mod common;

use std::fs;

use common::{DETAIL_WITH_COMMA_AND_QUOTE, TempDir, record};
use palanquin_report::record::{RobotMetrics, Stat, Summary};
use palanquin_report::report::{ReportError, seeds_table, terminal_table, write_run};

const SAMPLES: usize = 300;
/// Plot sections the synthetic record fills: paths, arm, forces, velocities, P vs Q, object.
const PLOT_SECTIONS: [&str; 6] = ["paths", "arm", "forces", "velocities", "pq", "object"];

/// Splits one CSV record (RFC 4180 quoting; no embedded line breaks needed here).
fn parse_csv_line(line: &str) -> Vec<String> {
    let mut fields = vec![String::new()];
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                chars.next();
                fields.last_mut().unwrap().push('"');
            }
            ('"', _) => quoted = !quoted,
            (',', false) => fields.push(String::new()),
            (c, _) => fields.last_mut().unwrap().push(c),
        }
    }
    fields
}

#[test]
fn writes_every_file_with_consistent_contents() {
    let dir = TempDir::new("all-files");
    let rec = record(SAMPLES);
    let written = write_run(&dir.0, &rec).unwrap();

    let names: Vec<String> = written
        .files
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        [
            "summary.json",
            "robot-A.csv",
            "robot-B.csv",
            "object.csv",
            "events.csv",
            "planned.csv",
            "report.html"
        ]
    );
    for f in &written.files {
        assert!(f.starts_with(&dir.0), "{} outside the run dir", f.display());
        assert!(
            fs::metadata(f).unwrap().len() > 0,
            "{} is empty",
            f.display()
        );
    }

    // summary.json round-trips; wall_s is deliberately not serialised.
    let json = fs::read_to_string(dir.0.join("summary.json")).unwrap();
    let back: Summary = serde_json::from_str(&json).unwrap();
    let mut expected = rec.summary.clone();
    assert_ne!(
        expected.wall_s, 0.0,
        "the fixture sets wall_s to test that it is skipped"
    );
    expected.wall_s = 0.0;
    assert_eq!(back, expected);

    // CSV rows: one header plus one per sample; every row as wide as its header.
    for (file, rows) in [
        ("robot-A.csv", SAMPLES),
        ("robot-B.csv", SAMPLES),
        ("object.csv", SAMPLES),
        ("events.csv", rec.events.len()),
        ("planned.csv", rec.planned.iter().map(Vec::len).sum()),
    ] {
        let text = fs::read_to_string(dir.0.join(file)).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), rows + 1, "{file}");
        let width = parse_csv_line(lines[0]).len();
        for (i, l) in lines.iter().enumerate() {
            assert_eq!(parse_csv_line(l).len(), width, "{file} line {}", i + 1);
        }
    }
    let robot_b = fs::read_to_string(dir.0.join("robot-B.csv")).unwrap();
    assert!(robot_b.starts_with("t_s,x_m,y_m,theta_rad,"));
    let row: Vec<f64> = robot_b
        .lines()
        .nth(11)
        .unwrap()
        .split(',')
        .map(|f| f.parse().unwrap())
        .collect();
    let s = rec.series[1][10];
    assert_eq!(row[0], s.t);
    assert_eq!(
        &row[11..14],
        &s.arm,
        "arm columns hold the arm pose exactly"
    );
    let object = fs::read_to_string(dir.0.join("object.csv")).unwrap();
    assert!(object.starts_with("t_s,x_m,y_m,phi_rad,normal_A_n,normal_B_n,bending_ratio\n"));

    // Events: the detail with a comma and quotes is escaped and parses back.
    let events = fs::read_to_string(dir.0.join("events.csv")).unwrap();
    assert!(
        events.contains("\"obstacle at (6.0, 3.0), \"\"unplanned\"\"\""),
        "{events}"
    );
    let request = events.lines().find(|l| l.contains("request")).unwrap();
    let fields = parse_csv_line(request);
    assert_eq!(
        fields[1..],
        ["2", "B", "request", DETAIL_WITH_COMMA_AND_QUOTE]
    );
    assert!(events.lines().any(|l| l.starts_with("8,1,A,handover,")));
}

#[test]
fn report_html_is_self_contained_and_has_every_plot() {
    let dir = TempDir::new("html");
    let rec = record(SAMPLES);
    write_run(&dir.0, &rec).unwrap();
    let html = fs::read_to_string(dir.0.join("report.html")).unwrap();

    assert!(html.starts_with("<!DOCTYPE html>"));
    assert!(html.trim_end().ends_with("</html>"));
    // The title is HTML-escaped, both in <title> and the heading.
    assert!(html.contains("<h1>Experiment 1 &lt;synthetic&gt;: box, stiffness control</h1>"));
    assert!(html.contains("seed <b>42</b>"));
    // A run of real processes has its timing table: wake latency p99 120 us.
    assert!(html.contains("<h3>Timing</h3>"));
    assert!(html.contains(
        "<td>robotd-B</td><td>wake latency</td><td>10.0</td><td>1000</td><td>40</td><td>120</td>"
    ));
    assert!(html.contains("synthetic-exp1"));

    // Nothing that could load anything.
    for needle in [
        "http", "src=", "<script", "<link", "<img", "url(", "@import",
    ] {
        assert!(!html.contains(needle), "report.html contains {needle:?}");
    }

    // One SVG per plot section, each inside its section.
    assert_eq!(html.matches("<svg").count(), PLOT_SECTIONS.len());
    for id in PLOT_SECTIONS {
        let start = html
            .find(&format!("<section id=\"{id}\">"))
            .unwrap_or_else(|| panic!("no section {id}"));
        let end = start + html[start..].find("</section>").unwrap();
        let body = &html[start..end];
        assert_eq!(body.matches("<svg").count(), 1, "section {id}");
        assert!(body.contains("</svg>"), "section {id}");
    }

    // Well-formed enough: <svg> and </svg> alternate, never nested or left open.
    let mut open = false;
    let mut rest = html.as_str();
    while let Some(i) = rest.find("svg") {
        let before = &rest[..i];
        if before.ends_with("</") {
            assert!(open, "</svg> without <svg");
            open = false;
        } else if before.ends_with('<') {
            assert!(!open, "nested <svg");
            open = true;
        }
        rest = &rest[i + 3..];
    }
    assert!(!open, "unclosed <svg");

    // Axis labels with units and the legend texts are real SVG text.
    for label in [
        "x [m]",
        "x_a [mm]",
        "θ_a [deg]",
        "Fy [N]",
        "Mz [N m]",
        "v_x [m/s]",
        "ω [rad/s]",
        "P - Q [mm]",
        "normal force [N]",
        "bending ratio [-]",
        "B planned",
        "hidden obstacle",
        "known obstacle",
        "H1",
    ] {
        assert!(html.contains(label), "missing {label:?}");
    }

    // Metrics and events tables.
    assert!(html.contains("<span class=\"badge ok\">SUCCESS</span>"));
    assert!(html.contains("12.3 mm"), "formation error max in mm");
    assert!(html.contains("A &rarr; B"));
    assert!(html.contains("obstacle at (6.0, 3.0), &quot;unplanned&quot;"));
}

#[test]
fn same_record_gives_identical_files() {
    let (d1, d2) = (TempDir::new("det-1"), TempDir::new("det-2"));
    let rec = record(SAMPLES);
    let w1 = write_run(&d1.0, &rec).unwrap();
    let w2 = write_run(&d2.0, &rec).unwrap();
    for (a, b) in w1.files.iter().zip(&w2.files) {
        assert_eq!(
            fs::read(a).unwrap(),
            fs::read(b).unwrap(),
            "{}",
            a.display()
        );
    }
}

#[test]
fn long_series_are_thinned_for_the_plots_but_not_the_csv() {
    let dir = TempDir::new("long");
    let n = 40_000;
    let rec = record(n);
    write_run(&dir.0, &rec).unwrap();
    let csv = fs::read_to_string(dir.0.join("robot-B.csv")).unwrap();
    assert_eq!(csv.lines().count(), n + 1);
    let html = fs::read_to_string(dir.0.join("report.html")).unwrap();
    // Every polyline of the page holds at most 2000 points.
    for poly in html.split("points=\"").skip(1) {
        let pts = poly[..poly.find('"').unwrap()].split_whitespace().count();
        assert!(pts <= 2000, "a polyline with {pts} points");
    }
    // 14 lines over 40 000 samples would be tens of MB unthinned.
    assert!(
        html.len() < 6_000_000,
        "report.html is {} bytes",
        html.len()
    );
}

#[test]
fn bad_records_and_paths_fail_with_clear_errors() {
    let dir = TempDir::new("errors");
    fs::create_dir_all(&dir.0).unwrap();
    let file = dir.0.join("not-a-dir");
    fs::write(&file, b"x").unwrap();
    let err = write_run(&file.join("run"), &record(10)).unwrap_err();
    assert!(matches!(err, ReportError::CreateDir { .. }), "{err}");
    assert!(err.to_string().contains("not-a-dir"), "{err}");

    let mut rec = record(10);
    rec.robots[1].name = "../B".into();
    let err = write_run(&dir.0.join("r1"), &rec).unwrap_err();
    assert!(
        err.to_string().contains("robots[1]") && err.to_string().contains("../B"),
        "{err}"
    );
    assert!(
        !dir.0.join("r1").exists(),
        "nothing is written for an invalid record"
    );

    let mut rec = record(10);
    rec.robots[1].name = "A".into();
    let err = write_run(&dir.0.join("r2"), &rec).unwrap_err();
    assert!(err.to_string().contains("share the name"), "{err}");

    let mut rec = record(10);
    rec.series.pop();
    let err = write_run(&dir.0.join("r3"), &rec).unwrap_err();
    assert!(
        err.to_string().contains("2 robots but 1 robot series"),
        "{err}"
    );

    let mut rec = record(10);
    rec.summary.robots[1].force_err.as_mut().unwrap()[2].rms = f64::NAN;
    let err = write_run(&dir.0.join("r4"), &rec).unwrap_err();
    assert!(
        err.to_string()
            .contains("summary.robots[1].force_err[2].rms"),
        "{err}"
    );

    // Non-finite series values are data, not errors: the CSV spells them, plots leave gaps.
    let mut rec = record(50);
    rec.series[1][20].arm[0] = f64::NAN;
    rec.object[5].normal[0] = f64::INFINITY;
    write_run(&dir.0.join("r5"), &rec).unwrap();
    let csv = fs::read_to_string(dir.0.join("r5/robot-B.csv")).unwrap();
    assert!(csv.lines().nth(21).unwrap().contains(",NaN,"));
    let html = fs::read_to_string(dir.0.join("r5/report.html")).unwrap();
    assert!(!html.contains("NaN,") && !html.contains(",NaN") && !html.contains("inf,"));
}

#[test]
fn terminal_table_states_the_outcome_and_metrics() {
    let mut s = record(10).summary;
    let t = terminal_table(&s);
    assert!(t.starts_with("synthetic-exp1  seed 42  SUCCESS\n"), "{t}");
    assert!(t.contains(&format!("{:.3} m", s.distance_carried_m)), "{t}");
    assert!(t.contains("max 12.3 mm, RMS 4.5 mm"), "{t}");
    assert!(t.contains("0.321 m"), "{t}");
    let b = t
        .lines()
        .find(|l| l.trim_start().starts_with("B "))
        .unwrap();
    assert!(
        b.contains("4.0 / 3.0 / 1.1"),
        "arm dev max in mm / mm / deg: {b}"
    );
    assert!(
        b.contains("1.40 / 1.57 / 1.80") || b.contains("1.40 / 1.58 / 1.80"),
        "{b}"
    );
    let a = t
        .lines()
        .find(|l| l.trim_start().starts_with("A "))
        .unwrap();
    assert!(a.contains(" - "), "no active arm: {a}");
    // Columns line up: the robot rows and the header have the same width.
    let rows: Vec<&str> = t
        .lines()
        .skip_while(|l| !l.contains("arm dev max"))
        .collect();
    assert!(rows.len() >= 4);
    assert_eq!(rows[2].len(), rows[3].len(), "{t}");

    s.success = false;
    s.failure = Some("box dropped".into());
    s.failure_time = Some(12.345);
    let t = terminal_table(&s);
    assert!(t.contains("FAILED: box dropped at 12.345 s"), "{t}");
    assert!(!t.contains("SUCCESS"));
}

fn run(success: bool, failure: Option<&str>, distance: f64, b_track_max: f64) -> Summary {
    Summary {
        scenario: "exp1".into(),
        success,
        failure: failure.map(Into::into),
        distance_carried_m: distance,
        robots: vec![RobotMetrics {
            id: 2,
            name: "B".into(),
            tracking_err: Stat {
                max: b_track_max,
                rms: 0.0,
            },
            ..Default::default()
        }],
        ..Default::default()
    }
}

#[test]
fn seeds_table_counts_success_and_computes_the_spread() {
    let mut runs = [
        run(true, None, 6.0, 0.004),
        run(false, Some("box dropped, slipped 20.1 mm"), 1.0, 0.010),
        run(true, None, 2.0, 0.001),
        run(false, Some("arm left its workspace"), 3.0, 0.002),
        run(false, Some("box dropped, slipped 20.3 mm"), 10.0, 0.003),
    ];
    for (seed, r) in runs.iter_mut().enumerate() {
        r.seed = seed as u64 + 1;
    }
    let t = seeds_table(&runs);
    assert!(
        t.starts_with("exp1  5 seeds  success 2 of 5 (40.0 %)\n"),
        "{t}"
    );
    assert!(
        // Grouped by the kind of failure (up to its figures), with the seeds of each.
        t.contains(
            "\nfailures:\n     2 x box dropped (seeds 2, 5)\n     1 x arm left its workspace (seeds 4)\n"
        ),
        "{t}"
    );
    let cols = |name: &str| -> Vec<String> {
        let line = t
            .lines()
            .find(|l| l.trim_start().starts_with(name))
            .unwrap_or_else(|| panic!("no row {name}: {t}"));
        line[line.find(name).unwrap() + name.len()..]
            .split_whitespace()
            .map(Into::into)
            .collect()
    };
    // unit, n, min, median, max, mean
    assert_eq!(
        cols("distance carried"),
        ["m", "5", "1.000", "3.000", "10.000", "4.400"]
    );
    assert_eq!(
        cols("B tracking err max"),
        ["mm", "5", "1.0", "3.0", "10.0", "4.0"]
    );
    // Four runs: the median is the mean of the middle two.
    let t4 = seeds_table(&runs[..4]);
    assert!(t4.contains("success 2 of 4 (50.0 %)"), "{t4}");
    let line = t4.lines().find(|l| l.contains("distance carried")).unwrap();
    assert!(line.split_whitespace().any(|f| f == "2.500"), "{line}");
    assert_eq!(seeds_table(&[]), "no runs\n");
}

#[test]
fn a_large_teams_seeds_table_shows_each_seeds_worst_member_and_the_full_one_every_member() {
    // Twelve members; in seed s member M{k} tracks within (k + s) mm, so each seed's worst is
    // M12, at 13, 14 and 15 mm.
    let runs: Vec<Summary> = (1..=3)
        .map(|seed| Summary {
            scenario: "march12".into(),
            seed,
            success: true,
            robots: (1..=12)
                .map(|k| RobotMetrics {
                    id: k,
                    name: format!("M{k:02}"),
                    tracking_err: Stat {
                        max: (k as f64 + seed as f64) * 1e-3,
                        rms: 0.0,
                    },
                    ..Default::default()
                })
                .collect(),
            ..Default::default()
        })
        .collect();
    assert!(runs[0].robots.len() > palanquin_report::report::SEEDS_TABLE_MEMBERS);
    let t = seeds_table(&runs);
    let row = |t: &str, name: &str| -> Option<Vec<String>> {
        t.lines()
            .find(|l| l.trim_start().starts_with(name))
            .map(|l| {
                l[l.find(name).unwrap() + name.len()..]
                    .split_whitespace()
                    .map(Into::into)
                    .collect()
            })
    };
    assert_eq!(
        row(&t, "worst member tracking err max").unwrap_or_else(|| panic!("{t}")),
        ["mm", "3", "13.0", "14.0", "15.0", "14.0"]
    );
    assert!(row(&t, "M05 tracking err max").is_none(), "{t}");
    assert!(t.lines().count() < 20, "{t}");
    let full = palanquin_report::report::seeds_table_full(&runs);
    assert_eq!(
        row(&full, "M05 tracking err max").unwrap_or_else(|| panic!("{full}")),
        ["mm", "3", "6.0", "7.0", "8.0", "7.0"]
    );
    assert!(row(&full, "worst member").is_none());
}

#[test]
fn an_empty_record_still_gives_a_complete_report() {
    let dir = TempDir::new("empty");
    let rec = palanquin_report::record::RunRecord::default();
    let written = write_run(&dir.0, &rec).unwrap();
    assert_eq!(written.files.len(), 5, "no robot CSVs without robots");
    let html = fs::read_to_string(dir.0.join("report.html")).unwrap();
    // Only the (empty) map is drawn; the other sections say why they are empty.
    assert_eq!(html.matches("<svg").count(), 1);
    assert!(html.contains("No robot has an active arm."));
    assert!(html.contains("No events."));
    let events = fs::read_to_string(dir.0.join("events.csv")).unwrap();
    assert_eq!(events, "t_s,robot_id,robot,kind,detail\n");
}
