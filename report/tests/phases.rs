//! The task's phases in the report: `summary.phases`, `phases.csv`, the phase timeline and
//! table in `report.html` and the terminal's phase table, for two members with an abort and a
//! member that never confirmed, a team of 64 with a straggler, a marching team, and records
//! without phase events (whose files stay what they were).

mod common;

use std::fs;

use common::TempDir;
use common::team::{name, team};
use palanquin_report::phases::{ABORT, PHASE, PHASE_DONE};
use palanquin_report::record::{Event, RunRecord, Summary};
use palanquin_report::report::{terminal_table, write_run};

/// A carrying team's phases with their start times, s (20 s runs).
const CARRY: [(&str, f64); 8] = [
    ("gather", 0.0),
    ("approach", 2.0),
    ("grasp", 4.0),
    ("lift", 5.0),
    ("carry", 6.0),
    ("lower", 15.0),
    ("release", 16.5),
    ("retreat", 17.5),
];

/// Confirmations come this long before the next phase starts, s.
const DONE_BEFORE: f64 = 0.2;

fn ev(t: f64, robot: u16, kind: &str, detail: &str) -> Event {
    Event {
        t,
        robot,
        kind: kind.into(),
        detail: detail.into(),
    }
}

/// Adds phase events to `rec`: every member (ids `1..=n`) enters phase `k` at `schedule[k]`
/// plus `lag(id, phase)` and confirms it `DONE_BEFORE` before the next phase starts, except
/// for the `(id, phase)` in `unconfirmed`; the last phase is confirmed at `last_done`.
fn add_phases(
    rec: &mut RunRecord,
    schedule: &[(&str, f64)],
    lag: impl Fn(u16, &str) -> f64,
    unconfirmed: &[(u16, &str)],
    last_done: f64,
) {
    let ids: Vec<u16> = rec.robots.iter().map(|r| r.id).collect();
    for id in ids {
        for (k, &(phase, start)) in schedule.iter().enumerate() {
            rec.events
                .push(ev(start + lag(id, phase), id, PHASE, phase));
            if unconfirmed.contains(&(id, phase)) {
                continue;
            }
            let done = schedule.get(k + 1).map_or(last_done, |n| n.1 - DONE_BEFORE);
            rec.events.push(ev(done, id, PHASE_DONE, phase));
        }
    }
    rec.events.sort_by(|a, b| a.t.total_cmp(&b.t));
}

fn section<'a>(html: &'a str, id: &str) -> &'a str {
    let start = html
        .find(&format!("<section id=\"{id}\">"))
        .unwrap_or_else(|| panic!("no section {id}"));
    let end = start + html[start..].find("</section>").unwrap();
    &html[start..end]
}

/// The table row of `phase` in the phases section's table, as its cells' text.
fn table_row(phases: &str, phase: &str) -> Vec<String> {
    let table = &phases[phases.find("<table>").unwrap()..];
    let at = table
        .find(&format!("<tr><td>{phase}</td>"))
        .unwrap_or_else(|| panic!("no row {phase}"));
    let row = &table[at..at + table[at..].find("</tr>").unwrap()];
    row.split("<td")
        .skip(1)
        .map(|c| {
            let c = &c[c.find('>').unwrap() + 1..];
            c[..c.find("</td>").unwrap()].to_string()
        })
        .collect()
}

/// exp1's two members with the leader aborting in carry at 10 s: the team lowers, releases
/// and retreats; B enters every phase 40 ms after A and never confirms lift.
fn aborted_exp1() -> RunRecord {
    let mut rec = common::record(400);
    let schedule = [
        ("gather", 0.0),
        ("approach", 2.0),
        ("grasp", 4.0),
        ("lift", 5.0),
        ("carry", 6.0),
        ("lower", 10.1),
        ("release", 11.5),
        ("retreat", 12.5),
    ];
    add_phases(
        &mut rec,
        &schedule,
        |id, _| 0.04 * f64::from(id - 1),
        &[(2, "lift")],
        19.0,
    );
    rec.events.push(ev(10.0, 0, ABORT, "obstacle ahead"));
    rec.events.sort_by(|a, b| a.t.total_cmp(&b.t));
    rec.fill_phases();
    rec
}

#[test]
fn an_aborted_run_writes_its_phases_everywhere() {
    let dir = TempDir::new("phases-abort");
    let rec = aborted_exp1();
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
            "phases.csv",
            "report.html"
        ]
    );

    // The summary: eight phases, the tail under the abort, and it round-trips.
    let s = &rec.summary;
    let order: Vec<&str> = s.phases.iter().map(|p| p.phase.as_str()).collect();
    assert_eq!(order, CARRY.map(|p| p.0));
    for p in &s.phases {
        let tail = ["lower", "release", "retreat"].contains(&p.phase.as_str());
        assert_eq!(p.aborted, tail, "{}", p.phase);
        assert_eq!(p.members, 2);
        assert_eq!(
            p.confirmed,
            if p.phase == "lift" { 1 } else { 2 },
            "{}",
            p.phase
        );
        assert!((p.entry_spread_s - 0.04).abs() < 1e-9, "{}", p.phase);
    }
    let carry = &s.phases[4];
    // A enters at 6.0 and leaves at 10.1, B at 6.04 and 10.14.
    assert_eq!(carry.start_s, 6.0);
    assert!((carry.end_s - 10.14).abs() < 1e-9 && (carry.duration_s - 4.14).abs() < 1e-9);
    // The normal forces are 44 +- 2 sin(0.8 t) N: the peak within [6, 10.14] s is at the
    // sample nearest 0.8 t = 5 pi / 2 (9.8 s).
    let peak = 44.0 + 2.0 * (0.8f64 * 9.8).sin().abs();
    assert!((carry.squeeze_max_n.unwrap() - peak).abs() < 1e-9);
    // B's arm is off home by (4, -3 mm, 0.02 rad) sin(0.8 t).
    let [(2, d)] = carry.arm_dev_max[..] else {
        panic!("{:?}", carry.arm_dev_max)
    };
    assert!(
        (d[0] - 0.004 * (0.8f64 * 9.8).sin().abs()).abs() < 1e-12,
        "{d:?}"
    );
    let json = fs::read_to_string(dir.0.join("summary.json")).unwrap();
    let back: Summary = serde_json::from_str(&json).unwrap();
    assert_eq!(back.phases, s.phases);

    // phases.csv: a row per member and phase; B's lift has no confirmation.
    let csv = fs::read_to_string(dir.0.join("phases.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], "robot_id,robot,phase,start_s,end_s,done_s");
    assert_eq!(lines.len(), 1 + 2 * 8);
    assert!(lines.contains(&"1,A,carry,6,10.1,9.9"), "{csv}");
    // The last span stays open until the last sample (399 at 20 Hz).
    let retreat = format!("1,A,retreat,12.5,{},19", 399.0 * 0.05);
    assert!(lines.contains(&retreat.as_str()), "{csv}");
    let b_lift = lines.iter().find(|l| l.starts_with("2,B,lift,")).unwrap();
    assert!(b_lift.ends_with(','), "{b_lift}");

    // report.html: the timeline with the abort, the legend and the table.
    let html = fs::read_to_string(dir.0.join("report.html")).unwrap();
    let phases = section(&html, "phases");
    assert_eq!(phases.matches("<svg").count(), 1);
    for (phase, _) in CARRY {
        assert!(
            phases.contains(&format!("</span>{phase}")),
            "legend lacks {phase}"
        );
    }
    assert!(phases.contains("The red line is the abort at 10.00 s (obstacle ahead)"));
    assert!(phases.contains("abort\n</text>"), "the abort's label");
    let svg = &phases[..phases.find("</svg>").unwrap()];
    assert!(
        svg.contains("A\n</text>") && svg.contains("B\n</text>"),
        "a row per member"
    );
    // Two bars (working, then waiting) per span, and an outline per span under the abort.
    assert!(svg.matches("<rect").count() >= 2 * 16 + 2 * 3);
    let row = table_row(phases, "carry");
    assert_eq!(
        row,
        [
            "carry",
            "6.000",
            "10.140",
            "4.140",
            "40",
            "2",
            "2",
            "46.0",
            "B: 4.0 / 3.0 / 1.15",
            "no"
        ]
    );
    assert_eq!(table_row(phases, "lift")[6], "1");
    assert_eq!(table_row(phases, "lower").last().unwrap(), "yes");
    assert!(!html.contains("NaN"));

    // The terminal: a phase table after the members'.
    let text = terminal_table(s);
    let lift = text.lines().find(|l| l.starts_with("  lift ")).unwrap();
    assert!(lift.contains("2 / 1"), "{lift}");
    let lower = text
        .lines()
        .find(|l| l.starts_with("  lower (abort)"))
        .unwrap();
    assert!(
        lower.contains("10.10") && lower.contains("11.54"),
        "{lower}"
    );
    let carry = text.lines().find(|l| l.starts_with("  carry ")).unwrap();
    assert!(
        carry.contains("46.0") && carry.contains("4.0 / 3.0 / 1.1"),
        "{carry}"
    );
}

#[test]
fn a_team_of_64_keeps_every_member_in_the_csv_and_table_and_draws_the_stragglers() {
    let dir = TempDir::new("phases-64");
    let n = 64;
    let mut rec = team(n, 100.0, 20.0, true);
    let schedule = CARRY.map(|(p, t)| (p, 5.0 * t));
    // R40 enters carry half a second late; R50 never confirms grasp; the others are 1 ms
    // apart per id.
    add_phases(
        &mut rec,
        &schedule,
        |id, phase| {
            if id == 40 && phase == "carry" {
                0.5
            } else {
                0.001 * f64::from(id - 1)
            }
        },
        &[(50, "grasp")],
        99.0,
    );
    rec.fill_phases();
    write_run(&dir.0, &rec).unwrap();

    let carry = rec
        .summary
        .phases
        .iter()
        .find(|p| p.phase == "carry")
        .unwrap();
    assert_eq!((carry.members, carry.confirmed), (64, 64));
    assert!((carry.entry_spread_s - 0.5).abs() < 1e-9);
    let grasp = rec
        .summary
        .phases
        .iter()
        .find(|p| p.phase == "grasp")
        .unwrap();
    assert_eq!((grasp.members, grasp.confirmed), (64, 63));
    assert!((grasp.entry_spread_s - 0.063).abs() < 1e-9);
    // The only active arm is reported, not 64 members' zeros.
    assert!(rec.summary.phases.iter().all(|p| p.arm_dev_max.len() == 1));

    let csv = fs::read_to_string(dir.0.join("phases.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + n * 8);
    for i in 0..n {
        let prefix = format!("{},{},", i + 1, name(i));
        assert_eq!(csv.lines().filter(|l| l.starts_with(&prefix)).count(), 8);
    }

    let html = fs::read_to_string(dir.0.join("report.html")).unwrap();
    assert!(html.len() < 3_000_000, "{} bytes", html.len());
    let phases = section(&html, "phases");
    let svg = &phases[..phases.find("</svg>").unwrap()];
    let rows: Vec<usize> = (0..n)
        .filter(|&i| svg.contains(&format!(">\n{}\n</text>", name(i))))
        .collect();
    assert!(
        (7..=12).contains(&rows.len()),
        "{} rows: {rows:?}",
        rows.len()
    );
    // The stragglers are drawn and said why; R30 (nothing special) is not.
    for i in [39, 49, 63] {
        assert!(rows.contains(&i), "{} not drawn", name(i));
    }
    assert!(!rows.contains(&29));
    let caption = &phases[phases.find("<figcaption>").unwrap()..];
    assert!(
        caption.contains("R40 (last into carry, +500 ms)"),
        "{caption}"
    );
    assert!(caption.contains("R50 (did not confirm grasp)"), "{caption}");
    assert!(
        caption.contains(
            "R64 (last into gather, approach, grasp, lift, lower, release, retreat, +63 ms)"
        ),
        "{caption}"
    );
    assert!(caption.contains("of the 64 members with phases, at most 12"));
    assert_eq!(table_row(phases, "grasp")[5..7], ["64", "63"]);
}

#[test]
fn a_marching_team_has_no_squeeze_and_no_arms_in_its_phases() {
    let dir = TempDir::new("phases-march");
    let mut rec = team(8, 30.0, 20.0, false);
    add_phases(
        &mut rec,
        &[("gather", 0.0), ("march", 5.0), ("disperse", 25.0)],
        |id, _| 0.01 * f64::from(id),
        &[],
        29.0,
    );
    rec.fill_phases();
    write_run(&dir.0, &rec).unwrap();
    let s = &rec.summary;
    assert_eq!(s.phases.len(), 3);
    assert!(
        s.phases
            .iter()
            .all(|p| p.squeeze_max_n.is_none() && p.arm_dev_max.is_empty() && !p.aborted)
    );
    let html = fs::read_to_string(dir.0.join("report.html")).unwrap();
    let phases = section(&html, "phases");
    assert!(!phases.contains("peak squeeze") && !phases.contains("arm deviation"));
    assert_eq!(
        table_row(phases, "march"),
        ["march", "5.010", "25.080", "20.070", "70", "8", "8", "no"]
    );
    let text = terminal_table(s);
    let march = text.lines().find(|l| l.starts_with("  march ")).unwrap();
    let cells: Vec<&str> = march.split_whitespace().collect();
    assert_eq!(cells[5..], ["8", "/", "8", "-", "-"], "{march}");
}

#[test]
fn records_without_phase_events_give_no_phase_output() {
    for (label, rec) in [
        ("exp1", common::record(400)),
        ("team", team(64, 20.0, 20.0, true)),
        ("march", team(8, 20.0, 20.0, false)),
    ] {
        let dir = TempDir::new(&format!("no-phases-{label}"));
        let written = write_run(&dir.0, &rec).unwrap();
        assert!(
            written.files.iter().all(|p| !p.ends_with("phases.csv")),
            "{label}"
        );
        assert!(!dir.0.join("phases.csv").exists(), "{label}");
        let html = fs::read_to_string(dir.0.join("report.html")).unwrap();
        assert!(!html.contains("<section id=\"phases\">"), "{label}");
        assert!(!html.contains("Phases of each member"), "{label}");
        let json = fs::read_to_string(dir.0.join("summary.json")).unwrap();
        assert!(!json.contains("\"phases\""), "{label}");
        // An older summary.json (no phases key) still parses.
        let back: Summary = serde_json::from_str(&json).unwrap();
        assert!(back.phases.is_empty());
        let text = terminal_table(&rec.summary);
        assert!(!text.contains("phase"), "{label}: {text}");
    }
}
