//! The what-if (`palanquin replay RECORDING --sim [--set KEY=VALUE ...] [--out DIR]`): the
//! recorded team run again in the simulator, over the network the recording had, optionally
//! with changed parameters, and compared with the original run.
//!
//! The recording names its scenario (the `"scenario"` metadata record that `palanquin sim
//! --record` writes: the scenario file's text verbatim, its path and the seed). Each `--set`
//! changes one value of that text's TOML tree; the scenario is then validated as any scenario
//! file is, and run at the recorded seed with the recorded network schedule
//! ([`crate::schedule`]: the n-th datagram of every directed link meets the recorded fate n;
//! datagrams beyond the recording meet the scenario's own bus model). The usual report
//! (summary.json, CSVs, report.html) goes to `--out` (default `<recording's folder>/whatif/`),
//! and every numeric metric of its `summary.json` that differs from the original `summary.json`
//! beside the recording is listed in `whatif.json` there ([`WhatIf::differences`]).
//!
//! Guarantees: with no `--set`, a recording of `palanquin sim` gives back its summary.json,
//! every metric equal (the sim is deterministic, and the recorded fates are the sim's own);
//! a `--set` whose key the scenario format does not have, or whose table, array element or
//! member does not exist, is an error naming the key; a recording without the scenario's
//! metadata is an error saying which record or entry is missing.
//!
//! ## `--set KEY=VALUE`
//! `KEY` is a dotted path into the scenario file: `sim.bus_rate_hz=25`, `bus.loss=0.05`,
//! `task.v_max=0.2`. An array element is `members[1].look_ahead_gain=2.0`, or by its `name`:
//! `members.B.look_ahead_gain=2.0`. `VALUE` is a TOML value (`25`, `0.05`, `true`,
//! `[0.0, 30.0, 0.0]`, `"force"`); a bare word that is not one is taken as a string
//! (`arm_mode=force`). A key the file leaves out takes the value given (the scenario format
//! decides whether that key exists).

use crate::scenario::{self, Scenario};
use crate::schedule::Schedule;
use crate::sim;
use anyhow::{Context, Result, anyhow};
use palanquin_record::Recording;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// One metric that differs between the original run and the what-if.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Difference {
    /// Its path in summary.json, e.g. `robots[0].arm_dev[1].max`.
    pub metric: String,
    /// The original's value (none: the original has no such metric, e.g. a handover more).
    pub before: Option<f64>,
    /// The what-if's value.
    pub after: Option<f64>,
    /// `after - before`, when both exist.
    pub change: Option<f64>,
}

/// A what-if's outcome.
#[derive(Clone, Debug, Serialize)]
pub struct WhatIf {
    /// The recording.
    pub recording: PathBuf,
    /// The `--set`s applied, as given.
    pub sets: Vec<String>,
    /// The recorded seed it ran.
    pub seed: u64,
    /// Where its report is.
    pub out: PathBuf,
    /// Datagrams the recorded schedule delivered and lost.
    pub schedule: (usize, usize),
    /// Whether the what-if succeeded.
    pub success: bool,
    /// Every numeric metric that differs, by path in key order (then those only the original
    /// has).
    pub differences: Vec<Difference>,
}

/// The `"scenario"` metadata of a recording: the scenario's text, path and seed.
pub struct Recorded {
    /// The scenario file's text, verbatim.
    pub text: String,
    /// Its path when recorded (the world file is found beside it).
    pub path: PathBuf,
    /// The run's seed.
    pub seed: u64,
}

/// Reads the `"scenario"` metadata of `rec` (`file` names it in errors).
pub fn recorded_scenario(rec: &Recording, file: &Path) -> Result<Recorded> {
    let meta = rec.metadata("scenario").ok_or_else(|| {
        anyhow!(
            "{}: no \"scenario\" metadata record (the scenario's text, path and seed, which \
             `palanquin sim --record` writes); a what-if needs it",
            file.display()
        )
    })?;
    let entry = |k: &str| {
        meta.get(k).ok_or_else(|| {
            anyhow!(
                "{}: the \"scenario\" metadata record has no `{k}` entry",
                file.display()
            )
        })
    };
    let text = entry("text")?.clone();
    if text.trim().is_empty() {
        return Err(anyhow!(
            "{}: the \"scenario\" metadata record's `text` is empty (the run was not started \
             from a scenario file)",
            file.display()
        ));
    }
    let path = PathBuf::from(entry("path")?);
    let seed = entry("seed")?.parse().map_err(|e| {
        anyhow!(
            "{}: the \"scenario\" metadata record's `seed` is not a number: {e}",
            file.display()
        )
    })?;
    Ok(Recorded { text, path, seed })
}

/// Applies `sets` (`KEY=VALUE`, module docs) to the scenario `text` read from `path`, and
/// validates the result as a scenario file. With no sets the text is used verbatim.
pub fn apply_sets(text: &str, path: &Path, sets: &[String]) -> Result<Scenario> {
    if sets.is_empty() {
        return scenario::parse(text, path).map_err(Into::into);
    }
    let mut tree: toml::Table = toml::from_str(text)
        .with_context(|| format!("{}: the recorded scenario is not TOML", path.display()))?;
    for set in sets {
        set_one(&mut tree, set)?;
    }
    let changed = toml::to_string(&tree).context("writing the changed scenario")?;
    scenario::parse(&changed, path).map_err(|e| {
        // The original parses (it was run): the error is the sets'.
        anyhow!(
            "--set {}: the scenario with this change is refused (line numbers are the changed \
             text's): {e}",
            sets.join(" --set ")
        )
    })
}

/// A `--set` value: a TOML value, else the bare word as a string.
fn parse_value(v: &str) -> toml::Value {
    toml::from_str::<toml::Table>(&format!("v = {v}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(v.to_string()))
}

/// One step of a `--set` key: a key of a table (or, in an array of tables, the element of
/// that `name`), or an array index.
#[derive(Clone, Debug, PartialEq)]
enum Step {
    Key(String),
    Index(usize),
}

/// The steps of a dotted key with optional `[index]` suffixes.
fn steps(key: &str) -> Result<Vec<Step>, String> {
    let mut out = Vec::new();
    for seg in key.split('.') {
        let bad = || format!("`{seg}` is not KEY or KEY[INDEX]");
        let (name, indices) = seg
            .split_once('[')
            .map_or((seg, None), |(n, r)| (n, Some(r)));
        if name.is_empty() {
            return Err(format!("an empty key in `{key}`"));
        }
        out.push(Step::Key(name.to_string()));
        // `i]`, `i][j]`, ...: what follows the first `[`.
        let mut rest = indices;
        while let Some(r) = rest {
            let (i, after) = r.split_once(']').ok_or_else(bad)?;
            out.push(Step::Index(i.parse().map_err(|_| bad())?));
            rest = match after {
                "" => None,
                a => Some(a.strip_prefix('[').ok_or_else(bad)?),
            };
        }
    }
    Ok(out)
}

/// Applies one `KEY=VALUE` to `tree`.
fn set_one(tree: &mut toml::Table, set: &str) -> Result<()> {
    let (key, value) = set
        .split_once('=')
        .ok_or_else(|| anyhow!("--set {set}: expected KEY=VALUE"))?;
    let steps = steps(key.trim()).map_err(|why| anyhow!("--set {set}: {why}"))?;
    let mut root = toml::Value::Table(std::mem::take(tree));
    let r = set_in(&mut root, &steps, parse_value(value));
    if let toml::Value::Table(t) = root {
        *tree = t;
    }
    r.map_err(|why| anyhow!("--set {set}: {why}"))
}

/// Puts `value` at `steps` under `cur`: every step but the last must exist; the last may be a
/// new key of a table (the scenario format then decides whether it has that key).
fn set_in(cur: &mut toml::Value, steps: &[Step], value: toml::Value) -> Result<(), String> {
    let mut cur = cur;
    let mut at = String::new();
    for (k, step) in steps.iter().enumerate() {
        let last = k + 1 == steps.len();
        let here = match step {
            Step::Key(n) if at.is_empty() => n.clone(),
            Step::Key(n) => format!("{at}.{n}"),
            Step::Index(i) => format!("{at}[{i}]"),
        };
        cur = match (cur, step) {
            (toml::Value::Table(t), Step::Key(n)) if last => {
                t.insert(n.clone(), value);
                return Ok(());
            }
            (toml::Value::Table(t), Step::Key(n)) => t
                .get_mut(n)
                .ok_or_else(|| format!("the scenario has no table `{here}`"))?,
            (toml::Value::Array(a), Step::Index(i)) => {
                let len = a.len();
                let slot = a
                    .get_mut(*i)
                    .ok_or_else(|| format!("`{at}` has {len} elements, no [{i}]"))?;
                if last {
                    *slot = value;
                    return Ok(());
                }
                slot
            }
            (toml::Value::Array(a), Step::Key(n)) if !last => {
                let names: Vec<String> = a
                    .iter()
                    .filter_map(|e| e.get("name")?.as_str().map(String::from))
                    .collect();
                a.iter_mut()
                    .find(|e| e.get("name").and_then(toml::Value::as_str) == Some(n))
                    .ok_or_else(|| {
                        format!(
                            "`{at}` has no element named `{n}` (names: {})",
                            names.join(", ")
                        )
                    })?
            }
            (toml::Value::Array(_), Step::Key(_)) => {
                return Err(format!("`{here}` is an element: give one of its keys"));
            }
            (_, Step::Index(_)) => return Err(format!("`{at}` is not an array")),
            (_, Step::Key(_)) => return Err(format!("`{at}` is a value, not a table")),
        };
        at = here;
    }
    Err("no key".into())
}

/// Every number (and boolean, as 0 or 1) of a summary's JSON, by its path, in order; the
/// wall-clock fields are not metrics.
fn numbers(v: &serde_json::Value) -> Vec<(String, f64)> {
    fn walk(v: &serde_json::Value, path: String, out: &mut Vec<(String, f64)>) {
        match v {
            serde_json::Value::Number(n) => {
                if let Some(x) = n.as_f64() {
                    out.push((path, x));
                }
            }
            serde_json::Value::Bool(b) => out.push((path, f64::from(u8::from(*b)))),
            serde_json::Value::Array(a) => {
                for (i, e) in a.iter().enumerate() {
                    walk(e, format!("{path}[{i}]"), out);
                }
            }
            serde_json::Value::Object(o) => {
                for (k, e) in o {
                    if k.starts_with("wall") {
                        continue;
                    }
                    let p = if path.is_empty() {
                        k.clone()
                    } else {
                        format!("{path}.{k}")
                    };
                    walk(e, p, out);
                }
            }
            serde_json::Value::Null | serde_json::Value::String(_) => {}
        }
    }
    let mut out = Vec::new();
    walk(v, String::new(), &mut out);
    out
}

/// Every numeric metric that differs between two summaries (their JSON), in `after`'s key order,
/// then the ones only `before` has.
pub fn differences(before: &serde_json::Value, after: &serde_json::Value) -> Vec<Difference> {
    let b = numbers(before);
    let a = numbers(after);
    let find = |v: &[(String, f64)], k: &str| v.iter().find(|(p, _)| p == k).map(|(_, x)| *x);
    let mut out: Vec<Difference> = a
        .iter()
        .filter_map(|(k, x)| {
            let old = find(&b, k);
            (old != Some(*x)).then(|| Difference {
                metric: k.clone(),
                before: old,
                after: Some(*x),
                change: old.map(|o| x - o),
            })
        })
        .collect();
    out.extend(
        b.iter()
            .filter(|(k, _)| find(&a, k).is_none())
            .map(|(k, x)| Difference {
                metric: k.clone(),
                before: Some(*x),
                after: None,
                change: None,
            }),
    );
    out
}

/// The differences as an aligned table (a line saying so when there are none).
pub fn table(w: &WhatIf) -> String {
    if w.differences.is_empty() {
        return "every metric as in the original run".into();
    }
    let num = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{x:.6}"));
    let rows: Vec<[String; 4]> = w
        .differences
        .iter()
        .map(|d| {
            [
                d.metric.clone(),
                num(d.before),
                num(d.after),
                d.change.map_or("-".into(), |c| format!("{c:+.6}")),
            ]
        })
        .collect();
    let head = ["metric", "before", "after", "change"].map(String::from);
    let width: Vec<usize> = (0..4)
        .map(|c| {
            rows.iter()
                .chain([&head])
                .map(|r| r[c].len())
                .max()
                .unwrap_or(0)
        })
        .collect();
    let line = |r: &[String; 4]| {
        format!(
            "{:<w0$}  {:>w1$}  {:>w2$}  {:>w3$}",
            r[0],
            r[1],
            r[2],
            r[3],
            w0 = width[0],
            w1 = width[1],
            w2 = width[2],
            w3 = width[3]
        )
    };
    let mut s = line(&head);
    for r in &rows {
        s.push('\n');
        s += &line(r);
    }
    s
}

/// Runs the what-if of `recording` with `sets` (module docs), writes its report and
/// `whatif.json` into `out` (default `<recording's folder>/whatif/`), and returns it.
pub fn run(recording: &Path, sets: &[String], out: Option<&Path>) -> Result<WhatIf> {
    let rec = Recording::open(recording)
        .with_context(|| format!("reading the recording {}", recording.display()))?;
    let recorded = recorded_scenario(&rec, recording)?;
    let scn = apply_sets(&recorded.text, &recorded.path, sets)?;
    let schedule = Schedule::from_recording(&rec)
        .with_context(|| format!("{}: the network schedule", recording.display()))?;
    let totals = schedule.totals();
    let folder = recording.parent().unwrap_or(Path::new("."));
    let original = folder.join("summary.json");
    let before: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&original).with_context(|| {
            format!(
                "{}: cannot read the original run's summary beside the recording",
                original.display()
            )
        })?)
        .with_context(|| format!("{}: not a summary", original.display()))?;
    let out = out.map_or_else(|| folder.join("whatif"), Path::to_path_buf);
    let record = sim::run_with::<std::io::Cursor<Vec<u8>>>(
        &scn,
        recorded.seed,
        Some(schedule),
        None,
        &mut |_| {},
    )?;
    palanquin_report::report::write_run(&out, &record)
        .with_context(|| format!("writing the report to {}", out.display()))?;
    let after = serde_json::to_value(&record.summary).context("the what-if's summary")?;
    let w = WhatIf {
        recording: recording.to_path_buf(),
        sets: sets.to_vec(),
        seed: recorded.seed,
        out: out.clone(),
        schedule: totals,
        success: record.summary.success,
        differences: differences(&before, &after),
    };
    let path = out.join("whatif.json");
    let json = serde_json::to_string_pretty(&w).context("whatif.json")?;
    std::fs::write(&path, json + "\n").with_context(|| format!("writing {}", path.display()))?;
    Ok(w)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tree(text: &str) -> toml::Table {
        toml::from_str(text).unwrap()
    }

    #[test]
    fn sets_reach_tables_array_elements_by_index_and_by_name() {
        let mut t = tree(
            "[sim]\nduration_s = 60.0\n[[members]]\nname = \"B\"\n[[members]]\nname = \"A\"\n",
        );
        set_one(&mut t, "sim.bus_rate_hz=25").unwrap();
        set_one(&mut t, "members[1].look_ahead=true").unwrap();
        set_one(&mut t, "members.B.look_ahead_gain=2.5").unwrap();
        set_one(&mut t, "members.B.arm_mode=force").unwrap();
        set_one(&mut t, "members.B.preload=[0.0, 30.0, 0.0]").unwrap();
        set_one(&mut t, "members.B.preload[1]=31.0").unwrap();
        assert_eq!(t["sim"]["bus_rate_hz"].as_integer(), Some(25));
        let m = t["members"].as_array().unwrap();
        assert_eq!(m[1]["look_ahead"].as_bool(), Some(true));
        assert_eq!(m[0]["look_ahead_gain"].as_float(), Some(2.5));
        assert_eq!(m[0]["arm_mode"].as_str(), Some("force"));
        assert_eq!(m[0]["preload"][1].as_float(), Some(31.0));
    }

    #[test]
    fn a_missing_table_element_or_member_is_named() {
        let mut t = tree("[sim]\nduration_s = 60.0\n[[members]]\nname = \"B\"\n");
        let err = |t: &mut toml::Table, s: &str| set_one(t, s).unwrap_err().to_string();
        assert_eq!(
            err(&mut t, "robot.follower.gain=1"),
            "--set robot.follower.gain=1: the scenario has no table `robot`"
        );
        assert_eq!(
            err(&mut t, "members[3].look_ahead=true"),
            "--set members[3].look_ahead=true: `members` has 1 elements, no [3]"
        );
        assert_eq!(
            err(&mut t, "members.C.look_ahead=true"),
            "--set members.C.look_ahead=true: `members` has no element named `C` (names: B)"
        );
        assert_eq!(
            err(&mut t, "sim.duration_s.x=1"),
            "--set sim.duration_s.x=1: `sim.duration_s` is a value, not a table"
        );
        assert_eq!(err(&mut t, "sim"), "--set sim: expected KEY=VALUE");
    }

    #[test]
    fn differences_list_changed_and_missing_numbers_but_not_wall_time() {
        let before = serde_json::json!({
            "seed": 1, "success": true, "wall_s": 3.0, "scenario": "x",
            "handovers_s": [1.0, 2.0], "robots": [{"err": {"max": 0.1}}]
        });
        let after = serde_json::json!({
            "seed": 1, "success": false, "wall_s": 9.0, "scenario": "y",
            "handovers_s": [1.5], "robots": [{"err": {"max": 0.1}}]
        });
        let d = differences(&before, &after);
        let names: Vec<&str> = d.iter().map(|d| d.metric.as_str()).collect();
        assert_eq!(names, ["handovers_s[0]", "success", "handovers_s[1]"]);
        assert_eq!(d[0].change, Some(0.5));
        assert_eq!(d[1].change, Some(-1.0));
        assert_eq!((d[2].before, d[2].after), (Some(2.0), None));
        assert!(differences(&before, &before).is_empty());
    }
}
