//! palanquin-report: what a run records, and the files a user reads.
//!
//! - [`record`]: the run record (metrics, time series, paths, events), SI units throughout.
//! - [`phases`]: the task's phases from the record's events: each member's timeline and the
//!   team's metrics per phase.
//! - [`report`]: writes `summary.json`, CSV time series and a self-contained `report.html`
//!   with SVG plots in the spirit of the paper's figures 6-14, and the terminal tables.

pub mod phases;
pub mod record;
pub mod report;
