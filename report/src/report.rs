//! The files a user reads after a run, and the tables printed to the terminal.
//!
//! [`write_run`] creates a directory holding:
//! - `summary.json`: the [`Summary`](crate::record::Summary) (pretty JSON; parses back to an equal value, except
//!   `wall_s`, which is not serialised);
//! - `robot-<name>.csv` per robot, `object.csv`, `events.csv`, `planned.csv`: the time series
//!   and paths, one header row naming each column with its SI unit; `phases.csv` (each
//!   member's phase spans, see [`crate::phases`]) when the record has phase events;
//! - `report.html`: one self-contained page (no scripts, fonts, images or links that load
//!   anything) with a metrics table, inline SVG plots in the spirit of the paper's figures 6-14
//!   and the events. A team larger than six is drawn through chosen members (leaders, worst
//!   tracking and arm deviation, members named in failures and stops; the captions name them
//!   and say why), its whole formation on the map at a few instants, and its tables compact
//!   but complete. A run without an object (a marching formation) has no object figures.
//!   A run with phase events gets a phases section: the phase timeline (a row of coloured
//!   bars per member) and the per-phase table of `summary.phases`; a run without them has
//!   neither, nor `phases.csv`.
//!
//! [`results_header`] and [`results_row`] make README's results table (Markdown, medians over
//! seeds). [`terminal_table`] and [`seeds_table`] format a run's or many seeds' metrics as aligned plain
//! text. Nothing here reads a clock; the only IO is writing the files.

mod csv_out;
mod decimate;
mod format;
mod html_page;
mod members;
mod plots;
mod tables;

use std::fs;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::record::RunRecord;

pub use tables::{
    SEEDS_TABLE_MEMBERS, Spread, results_header, results_row, seeds_table, seeds_table_full,
    terminal_table,
};

/// The files [`write_run`] wrote, in the order written.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Written {
    /// Paths of the written files (inside the run directory).
    pub files: Vec<PathBuf>,
}

/// Why a report could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The run directory could not be created.
    #[error("cannot create report directory {}: {source}", path.display())]
    CreateDir {
        /// The directory.
        path: PathBuf,
        /// The underlying error.
        source: io::Error,
    },
    /// A file could not be written.
    #[error("cannot write {}: {source}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: io::Error,
    },
    /// The summary could not be serialised to JSON.
    #[error("cannot serialise the summary for {}: {source}", path.display())]
    Json {
        /// The file it was meant for.
        path: PathBuf,
        /// The underlying error.
        source: serde_json::Error,
    },
    /// The record is inconsistent or holds values that cannot be written faithfully.
    #[error("invalid run record: {0}")]
    InvalidRecord(String),
    /// plotters failed to draw a plot (into memory; not expected in practice).
    #[error("cannot draw the {plot} plot: {detail}")]
    Plot {
        /// Which plot.
        plot: &'static str,
        /// plotters' message.
        detail: String,
    },
}

/// Creates `dir` (and its parents) and writes the run's summary, CSV series and HTML report
/// into it, replacing files of the same names.
///
/// The record is checked first: one series per robot, at most one planned path per robot,
/// robot names that are unique and usable in a file name (`A-Z a-z 0-9 _ -`), and a summary
/// whose numbers are all finite (JSON cannot hold NaN or infinity). Series values themselves
/// may be non-finite: the CSV writes them as `NaN` / `inf` and the plots leave gaps.
pub fn write_run(dir: &Path, rec: &RunRecord) -> Result<Written, ReportError> {
    validate(rec)?;
    fs::create_dir_all(dir).map_err(|source| ReportError::CreateDir {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut written = Written::default();

    let path = dir.join("summary.json");
    let json = serde_json::to_string_pretty(&rec.summary).map_err(|source| ReportError::Json {
        path: path.clone(),
        source,
    })?;
    write_file(&path, |w| {
        w.write_all(json.as_bytes())?;
        w.write_all(b"\n")
    })?;
    written.files.push(path);

    for (info, samples) in rec.robots.iter().zip(&rec.series) {
        let path = dir.join(format!("robot-{}.csv", info.name));
        write_file(&path, |w| csv_out::robot(w, samples))?;
        written.files.push(path);
    }
    let path = dir.join("object.csv");
    write_file(&path, |w| csv_out::object(w, rec))?;
    written.files.push(path);
    let path = dir.join("events.csv");
    write_file(&path, |w| csv_out::events(w, rec))?;
    written.files.push(path);
    let path = dir.join("planned.csv");
    write_file(&path, |w| csv_out::planned(w, rec))?;
    written.files.push(path);
    let timeline = crate::phases::timeline(rec);
    if !timeline.is_empty() {
        let path = dir.join("phases.csv");
        write_file(&path, |w| csv_out::phases(w, rec, &timeline))?;
        written.files.push(path);
    }

    let html = html_page::render(rec)?;
    let path = dir.join("report.html");
    write_file(&path, |w| w.write_all(html.as_bytes()))?;
    written.files.push(path);
    Ok(written)
}

/// Checks what the writers rely on, so that a bad record fails with a message naming the
/// offending robot or field instead of producing misleading files.
fn validate(rec: &RunRecord) -> Result<(), ReportError> {
    let bad = |msg: String| Err(ReportError::InvalidRecord(msg));
    if rec.series.len() != rec.robots.len() {
        return bad(format!(
            "{} robots but {} robot series (need one series per robot, same order)",
            rec.robots.len(),
            rec.series.len()
        ));
    }
    if rec.planned.len() > rec.robots.len() {
        return bad(format!(
            "{} robots but {} planned paths (at most one per robot, same order)",
            rec.robots.len(),
            rec.planned.len()
        ));
    }
    for (i, r) in rec.robots.iter().enumerate() {
        let usable = !r.name.is_empty()
            && r.name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
        if !usable {
            return bad(format!(
                "robots[{i}] (id {}) has name {:?}, which is not usable in a file name \
                 (need 1+ characters from A-Z a-z 0-9 _ -)",
                r.id, r.name
            ));
        }
        if let Some(j) = rec.robots[..i].iter().position(|o| o.name == r.name) {
            return bad(format!(
                "robots[{j}] and robots[{i}] share the name {:?}; names must be unique",
                r.name
            ));
        }
    }
    if let Some(field) = rec.summary.first_non_finite() {
        return bad(format!(
            "summary.{field} is not finite; JSON cannot represent it"
        ));
    }
    Ok(())
}

/// Writes one file through a buffer; any IO error is reported with the file's path.
fn write_file(
    path: &Path,
    body: impl FnOnce(&mut BufWriter<fs::File>) -> io::Result<()>,
) -> Result<(), ReportError> {
    let wrap = |source| ReportError::Write {
        path: path.to_path_buf(),
        source,
    };
    let file = fs::File::create(path).map_err(wrap)?;
    let mut w = BufWriter::new(file);
    body(&mut w).map_err(wrap)?;
    w.flush().map_err(wrap)
}
