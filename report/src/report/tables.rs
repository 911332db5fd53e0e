//! Plain-text tables for the terminal: one run ([`terminal_table`]) and many seeds
//! ([`seeds_table`]). Columns are aligned with spaces (numbers right-aligned), no colour
//! codes, so the output is also fine in logs and CI.
//!
//! Display units: small lengths in mm, angles in degrees, forces in N, times in s.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use super::format::num;
use crate::record::{PhaseMetrics, Stat, Summary};

const DEG: f64 = 180.0 / std::f64::consts::PI;

/// Lays out rows as columns separated by two spaces; column 0 is left-aligned, the others
/// right-aligned (they hold numbers). Trailing spaces are trimmed.
fn grid(rows: &[Vec<String>]) -> String {
    let cols = rows.iter().map(Vec::len).max().unwrap_or(0);
    let width: Vec<usize> = (0..cols)
        .map(|c| {
            rows.iter()
                .filter_map(|r| r.get(c))
                .map(|s| s.chars().count())
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut out = String::new();
    for r in rows {
        let mut line = String::new();
        for (c, cell) in r.iter().enumerate() {
            if c == 0 {
                let _ = write!(line, "{cell:<w$}", w = width[0]);
            } else {
                let _ = write!(line, "  {cell:>w$}", w = width[c]);
            }
        }
        out.push_str(line.trim_end());
        out.push('\n');
    }
    out
}

fn triple(st: &Option<[Stat; 3]>, pick: fn(&Stat) -> f64, scale: [f64; 3], d: usize) -> String {
    match st {
        Some(s) => (0..3)
            .map(|k| num(pick(&s[k]) * scale[k], d))
            .collect::<Vec<_>>()
            .join(" / "),
        None => "-".into(),
    }
}

/// The largest of each component over the members' arm deviations of a phase, `None` without
/// an active arm in it.
pub(crate) fn worst_arm(p: &PhaseMetrics) -> Option<[f64; 3]> {
    p.arm_dev_max
        .iter()
        .map(|(_, d)| *d)
        .reduce(|a, b| [a[0].max(b[0]), a[1].max(b[1]), a[2].max(b[2])])
}

/// The phases block of [`terminal_table`]: one row per phase.
fn phase_rows(phases: &[PhaseMetrics]) -> String {
    let mut rows = vec![
        vec![
            "  phase".to_string(),
            "from".into(),
            "to".into(),
            "duration".into(),
            "entry spread".into(),
            "members".into(),
            "squeeze max".into(),
            "arm dev max".into(),
        ],
        vec![
            String::new(),
            "[s]".into(),
            "[s]".into(),
            "[s]".into(),
            "[ms]".into(),
            "[in / done]".into(),
            "[N]".into(),
            "[mm / mm / deg]".into(),
        ],
    ];
    for p in phases {
        let name = if p.aborted {
            format!("  {} (abort)", p.phase)
        } else {
            format!("  {}", p.phase)
        };
        let arm = worst_arm(p).map_or("-".into(), |d| {
            format!(
                "{} / {} / {}",
                num(d[0] * 1000.0, 1),
                num(d[1] * 1000.0, 1),
                num(d[2] * DEG, 1)
            )
        });
        rows.push(vec![
            name,
            num(p.start_s, 2),
            num(p.end_s, 2),
            num(p.duration_s, 2),
            num(p.entry_spread_s * 1000.0, 0),
            format!("{} / {}", p.members, p.confirmed),
            p.squeeze_max_n.map_or("-".into(), |f| num(f, 1)),
            arm,
        ]);
    }
    grid(&rows)
}

/// A short aligned summary of one run: the outcome, the team metrics, per robot the arm
/// deviation, internal-force error, tracking error and oldest plan, and when the run went
/// through phases, per phase its times, members and peaks.
pub fn terminal_table(s: &Summary) -> String {
    let mut out = String::new();
    let outcome = if s.success {
        "SUCCESS".to_string()
    } else {
        match (&s.failure, s.failure_time) {
            (Some(r), Some(t)) => format!("FAILED: {r} at {} s", num(t, 3)),
            (Some(r), None) => format!("FAILED: {r}"),
            (None, _) => "FAILED".to_string(),
        }
    };
    let _ = writeln!(out, "{}  seed {}  {outcome}", s.scenario, s.seed);
    let mut kv: Vec<Vec<String>> = Vec::new();
    let mut add = |k: &str, v: String| kv.push(vec![format!("  {k}"), v]);
    add("simulated", format!("{} s", num(s.duration_s, 2)));
    add(
        "distance carried",
        format!("{} m", num(s.distance_carried_m, 3)),
    );
    add(
        "formation error",
        format!(
            "max {} mm, RMS {} mm",
            num(s.formation_err.max * 1000.0, 1),
            num(s.formation_err.rms * 1000.0, 1)
        ),
    );
    if let Some(c) = s.min_clearance_m {
        add("min clearance", format!("{} m", num(c, 3)));
    }
    if !s.handovers_s.is_empty() {
        let times: Vec<String> = s.handovers_s.iter().map(|t| num(*t, 2)).collect();
        add(
            "handovers",
            format!("{} at {} s", s.handovers_s.len(), times.join(", ")),
        );
    }
    if let Some(r) = &s.stop_reason {
        add("stop", r.clone());
    }
    let sent: u64 = s.links.iter().map(|l| l.sent).sum();
    let lost: u64 = s.links.iter().map(|l| l.lost).sum();
    if sent > 0 {
        add(
            "datagrams",
            format!(
                "{sent} sent, {lost} lost ({} %)",
                num(100.0 * lost as f64 / sent as f64, 2)
            ),
        );
    }
    // Left-align the values too: this block reads as "key  value".
    let kw = kv.iter().map(|r| r[0].chars().count()).max().unwrap_or(0);
    for r in &kv {
        let _ = writeln!(out, "{:<kw$}  {}", r[0], r[1]);
    }
    if !s.robots.is_empty() {
        out.push('\n');
        let mut rows = vec![
            vec![
                "  robot".to_string(),
                "arm dev max".into(),
                "arm dev RMS".into(),
                "force err max".into(),
                "force err RMS".into(),
                "tracking max/RMS".into(),
                "oldest plan".into(),
            ],
            vec![
                String::new(),
                "[mm / mm / deg]".into(),
                "[mm / mm / deg]".into(),
                "[N / N / N m]".into(),
                "[N / N / N m]".into(),
                "[mm]".into(),
                "[s]".into(),
            ],
        ];
        let arm_scale = [1000.0, 1000.0, DEG];
        for r in &s.robots {
            rows.push(vec![
                format!("  {}", r.name),
                triple(&r.arm_dev, |s| s.max, arm_scale, 1),
                triple(&r.arm_dev, |s| s.rms, arm_scale, 1),
                triple(&r.force_err, |s| s.max, [1.0; 3], 2),
                triple(&r.force_err, |s| s.rms, [1.0; 3], 2),
                format!(
                    "{} / {}",
                    num(r.tracking_err.max * 1000.0, 1),
                    num(r.tracking_err.rms * 1000.0, 1)
                ),
                num(r.oldest_plan_s, 3),
            ]);
        }
        out.push_str(&grid(&rows));
    }
    if !s.phases.is_empty() {
        out.push('\n');
        out.push_str(&phase_rows(&s.phases));
    }
    out
}

/// Order statistics of one metric over seeds (non-finite values excluded).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spread {
    /// Number of values.
    pub n: usize,
    /// Smallest value.
    pub min: f64,
    /// Median (mean of the two middle values for an even count).
    pub median: f64,
    /// Largest value.
    pub max: f64,
    /// Arithmetic mean.
    pub mean: f64,
}

impl Spread {
    /// The spread of the finite values in `values`; `None` when there are none.
    pub fn of(values: &[f64]) -> Option<Spread> {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let n = v.len();
        let median = if !n.is_multiple_of(2) {
            v[n / 2]
        } else {
            (v[n / 2 - 1] + v[n / 2]) / 2.0
        };
        Some(Spread {
            n,
            min: v[0],
            median,
            max: v[n - 1],
            mean: v.iter().sum::<f64>() / n as f64,
        })
    }
}

/// Values of the named metrics over the runs, in first-appearance order.
#[derive(Default)]
struct Columns {
    order: Vec<(String, &'static str, usize)>,
    values: Vec<Vec<f64>>,
}

impl Columns {
    fn push(&mut self, name: String, unit: &'static str, decimals: usize, v: f64) {
        let idx = match self.order.iter().position(|(n, _, _)| *n == name) {
            Some(i) => i,
            None => {
                self.order.push((name, unit, decimals));
                self.values.push(Vec::new());
                self.order.len() - 1
            }
        };
        self.values[idx].push(v);
    }
}

/// A member's metrics as (name, unit, decimals, value in the unit).
fn member_metrics(r: &crate::record::RobotMetrics) -> Vec<(String, &'static str, usize, f64)> {
    let comps = ["x_a", "y_a", "theta_a"];
    let forces = ["Fx", "Fy", "Mz"];
    let force_units = ["N", "N", "N m"];
    let mut m = Vec::new();
    if let Some(a) = &r.arm_dev {
        for (k, comp) in comps.iter().enumerate() {
            let (scale, unit) = if k < 2 { (1000.0, "mm") } else { (DEG, "deg") };
            m.push((format!("arm dev {comp} max"), unit, 1, a[k].max * scale));
            m.push((format!("arm dev {comp} RMS"), unit, 1, a[k].rms * scale));
        }
    }
    if let Some(f) = &r.force_err {
        for (k, comp) in forces.iter().enumerate() {
            m.push((format!("force err {comp} max"), force_units[k], 2, f[k].max));
            m.push((format!("force err {comp} RMS"), force_units[k], 2, f[k].rms));
        }
    }
    m.push((
        "tracking err max".into(),
        "mm",
        1,
        r.tracking_err.max * 1000.0,
    ));
    m.push((
        "tracking err RMS".into(),
        "mm",
        1,
        r.tracking_err.rms * 1000.0,
    ));
    m.push(("oldest plan".into(), "s", 3, r.oldest_plan_s));
    m
}

/// The runs' metrics; `condensed`: each member metric once, for each seed's worst member.
fn collect(runs: &[Summary], condensed: bool) -> Columns {
    let mut c = Columns::default();
    for s in runs {
        c.push("simulated time".into(), "s", 2, s.duration_s);
        c.push("distance carried".into(), "m", 3, s.distance_carried_m);
        c.push(
            "formation error max".into(),
            "mm",
            1,
            s.formation_err.max * 1000.0,
        );
        c.push(
            "formation error RMS".into(),
            "mm",
            1,
            s.formation_err.rms * 1000.0,
        );
        if let Some(v) = s.min_clearance_m {
            c.push("min clearance".into(), "m", 3, v);
        }
        c.push("handovers".into(), "count", 1, s.handovers_s.len() as f64);
        let sent: u64 = s.links.iter().map(|l| l.sent).sum();
        let lost: u64 = s.links.iter().map(|l| l.lost).sum();
        if sent > 0 {
            c.push(
                "datagrams lost".into(),
                "%",
                2,
                100.0 * lost as f64 / sent as f64,
            );
        }
        if condensed {
            // Per metric, the worst member of this seed (every member metric is worse larger).
            let mut worst: Vec<(String, &'static str, usize, f64)> = Vec::new();
            for r in &s.robots {
                for (kind, unit, d, v) in member_metrics(r) {
                    match worst.iter_mut().find(|w| w.0 == kind) {
                        Some(w) => w.3 = w.3.max(v),
                        None => worst.push((kind, unit, d, v)),
                    }
                }
            }
            for (kind, unit, d, v) in worst {
                c.push(format!("worst member {kind}"), unit, d, v);
            }
        } else {
            for r in &s.robots {
                for (kind, unit, d, v) in member_metrics(r) {
                    c.push(format!("{} {kind}", r.name), unit, d, v);
                }
            }
        }
    }
    c
}

/// What kind of failure `reason` is, for counting seeds together: the reason up to its first
/// comma (the figures of each run, forces and distances, follow it).
fn failure_kind(reason: Option<&str>) -> &str {
    reason
        .map_or("(no reason recorded)", |r| {
            r.split(", ").next().unwrap_or(r)
        })
        .trim()
}

/// The header of [`results_row`]'s Markdown table, with the line under it.
pub fn results_header() -> String {
    "| scenario | success | carried (median) | active arm's deviation from home, max (median over \
     seeds: x_a / y_a / theta_a) | squeeze error RMS (median over seeds, normal force f_y) |\n\
     |---|---|---|---|---|\n"
        .to_string()
}

/// One scenario's row of the results table over `runs` (its seeds): the success count (and
/// the most frequent failure when some failed), the distance carried, and, over the
/// successful runs, the active arm's largest deviation from home per component and its
/// squeeze error (RMS of the normal component f_y), each the median over the seeds. With
/// several active arms, each seed counts its worst. Blank where no run has the value.
pub fn results_row(name: &str, runs: &[Summary]) -> String {
    let n = runs.len();
    let ok: Vec<&Summary> = runs.iter().filter(|s| s.success).collect();
    let mut success = format!("{} of {n}", ok.len());
    let mut reasons: BTreeMap<&str, usize> = BTreeMap::new();
    for s in runs.iter().filter(|s| !s.success) {
        *reasons
            .entry(failure_kind(s.failure.as_deref()))
            .or_default() += 1;
    }
    if let Some((reason, _)) = reasons
        .iter()
        .max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(a.0)))
    {
        let _ = write!(success, " ({reason})");
    }
    let median = |v: Vec<f64>| Spread::of(&v).map(|sp| sp.median);
    let carried = median(runs.iter().map(|s| s.distance_carried_m).collect());
    let worst = |f: &dyn Fn(&crate::record::RobotMetrics) -> Option<f64>| -> Option<f64> {
        median(
            ok.iter()
                .filter_map(|s| s.robots.iter().filter_map(f).reduce(f64::max))
                .collect(),
        )
    };
    let dev: Vec<Option<f64>> = (0..3)
        .map(|k| worst(&|r| r.arm_dev.as_ref().map(|a| a[k].max)))
        .collect();
    let squeeze = worst(&|r| r.force_err.as_ref().map(|f| f[1].rms));
    let dev_text = match (dev[0], dev[1], dev[2]) {
        (Some(x), Some(y), Some(t)) => format!(
            "{} mm / {} mm / {} deg",
            num(x * 1000.0, 1),
            num(y * 1000.0, 1),
            num(t.to_degrees(), 1)
        ),
        _ => String::new(),
    };
    format!(
        "| {name} | {success} | {} | {dev_text} | {} |",
        carried.map_or(String::new(), |c| format!("{} m", num(c, 2))),
        squeeze.map_or(String::new(), |f| format!("{} N", num(f, 2)))
    )
}

/// Teams of more members than this get [`seeds_table`]'s member metrics once each, for the
/// worst member of every seed, rather than once per member (64 members would print 832
/// rows); [`seeds_table_full`] has every member.
pub const SEEDS_TABLE_MEMBERS: usize = 8;

/// A multi-seed summary: the success rate (k of n, %), the failure reasons counted, and for
/// each metric its min / median / max / mean over the seeds. A metric missing from some runs
/// (no obstacles, a robot without an active arm) shows how many runs it covers in column n.
/// A team of more than [`SEEDS_TABLE_MEMBERS`] shows each member metric once, over each
/// seed's worst member ("worst member tracking err max").
pub fn seeds_table(runs: &[Summary]) -> String {
    let large = runs.iter().any(|s| s.robots.len() > SEEDS_TABLE_MEMBERS);
    seeds_table_with(runs, large)
}

/// [`seeds_table`] with every member's metrics, whatever the team's size.
pub fn seeds_table_full(runs: &[Summary]) -> String {
    seeds_table_with(runs, false)
}

fn seeds_table_with(runs: &[Summary], condensed: bool) -> String {
    let mut out = String::new();
    if runs.is_empty() {
        out.push_str("no runs\n");
        return out;
    }
    let n = runs.len();
    let ok = runs.iter().filter(|s| s.success).count();
    let scenario = &runs[0].scenario;
    let _ = writeln!(
        out,
        "{scenario}  {n} seeds  success {ok} of {n} ({} %)",
        num(100.0 * ok as f64 / n as f64, 1)
    );
    let mut reasons: BTreeMap<&str, Vec<u64>> = BTreeMap::new();
    for s in runs.iter().filter(|s| !s.success) {
        reasons
            .entry(failure_kind(s.failure.as_deref()))
            .or_default()
            .push(s.seed);
    }
    if !reasons.is_empty() {
        let mut counted: Vec<(&str, Vec<u64>)> = reasons.into_iter().collect();
        counted.sort_by(|a, b| b.1.len().cmp(&a.1.len()).then(a.0.cmp(b.0)));
        out.push_str("failures:\n");
        for (reason, seeds) in counted {
            let list: Vec<String> = seeds.iter().map(u64::to_string).collect();
            let _ = writeln!(
                out,
                "  {:>4} x {reason} (seeds {})",
                seeds.len(),
                list.join(", ")
            );
        }
    }
    let cols = collect(runs, condensed);
    let mut rows = vec![vec![
        "  metric".to_string(),
        "unit".into(),
        "n".into(),
        "min".into(),
        "median".into(),
        "max".into(),
        "mean".into(),
    ]];
    for ((name, unit, d), values) in cols.order.iter().zip(&cols.values) {
        let mut r = vec![format!("  {name}"), (*unit).to_string()];
        match Spread::of(values) {
            Some(sp) => r.extend([
                sp.n.to_string(),
                num(sp.min, *d),
                num(sp.median, *d),
                num(sp.max, *d),
                num(sp.mean, *d),
            ]),
            None => r.extend(["0".into(), "-".into(), "-".into(), "-".into(), "-".into()]),
        }
        rows.push(r);
    }
    out.push('\n');
    out.push_str(&grid(&rows));
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::RobotMetrics;

    fn run(ok: bool, carried: f64, arms: &[(f64, f64)]) -> Summary {
        // arms: (y_a deviation max, f_y error RMS) of each active arm.
        let stat = |v: f64| Stat {
            max: v,
            rms: v / 2.0,
        };
        Summary {
            success: ok,
            failure: (!ok).then(|| "dropped".to_string()),
            distance_carried_m: carried,
            robots: std::iter::once(RobotMetrics::default())
                .chain(arms.iter().map(|&(y, f)| RobotMetrics {
                    arm_dev: Some([stat(0.001), stat(y), stat(0.01)]),
                    force_err: Some([stat(9.0), Stat { max: 9.0, rms: f }, stat(9.0)]),
                    ..RobotMetrics::default()
                }))
                .collect(),
            ..Summary::default()
        }
    }

    #[test]
    fn a_results_row_takes_medians_over_the_successful_seeds_and_each_seeds_worst_arm() {
        let runs = [
            run(true, 6.0, &[(0.002, 0.5), (0.004, 0.1)]),
            run(true, 6.2, &[(0.003, 0.2), (0.001, 0.3)]),
            run(true, 6.4, &[(0.009, 0.9)]),
            // A failed seed counts for success and distance, not for the arm's figures.
            run(false, 1.0, &[(0.5, 50.0)]),
        ];
        let row = results_row("exp", &runs);
        // Worst y_a per good seed: 4, 3, 9 mm (median 4); f_y RMS: 0.5, 0.3, 0.9 (median 0.5).
        assert_eq!(
            row,
            "| exp | 3 of 4 (dropped) | 6.10 m | 1.0 mm / 4.0 mm / 0.6 deg | 0.50 N |"
        );
        assert_eq!(results_header().lines().count(), 2);
        assert_eq!(
            results_header()
                .lines()
                .next()
                .unwrap()
                .matches('|')
                .count(),
            row.matches('|').count()
        );
    }

    #[test]
    fn a_results_row_without_arms_or_successes_leaves_those_cells_blank() {
        let row = results_row("nola", &[run(false, 0.9, &[]), run(false, 1.1, &[])]);
        assert_eq!(row, "| nola | 0 of 2 (dropped) | 1.00 m |  |  |");
    }

    #[test]
    fn spread_of_odd_even_and_non_finite() {
        let s = Spread::of(&[3.0, 1.0, 2.0]).unwrap();
        assert_eq!(
            (s.n, s.min, s.median, s.max, s.mean),
            (3, 1.0, 2.0, 3.0, 2.0)
        );
        let s = Spread::of(&[4.0, 1.0, 2.0, 10.0, f64::NAN]).unwrap();
        assert_eq!((s.n, s.median, s.mean), (4, 3.0, 4.25));
        assert!(Spread::of(&[f64::NAN]).is_none());
        assert!(Spread::of(&[]).is_none());
    }

    #[test]
    fn grid_aligns_columns() {
        let g = grid(&[
            vec!["a".into(), "1".into()],
            vec!["long name".into(), "12345".into()],
        ]);
        let lines: Vec<&str> = g.lines().collect();
        assert_eq!(lines[0], "a              1");
        assert_eq!(lines[1], "long name  12345");
    }
}
