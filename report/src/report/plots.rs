//! The report's figures as SVG strings drawn with plotters' in-memory SVG backend.
//!
//! Text is emitted as SVG `<text>` elements that the browser lays out with its own fonts, so
//! no font files or font libraries are needed (plotters is built without its `ttf` feature;
//! its layout estimate for labels is then approximate, which the margins absorb).
//!
//! - [`chart`]: palette, line and panel types, stacked time-series panels, value ranges;
//! - [`paths`]: the map of planned and actual paths with poses and obstacles (Fig. 6, 10, 13),
//!   and for a large team the whole formation at a few instants;
//! - [`sections`]: which lines go into the arm, force, velocity, P-vs-Q and object figures;
//! - [`phases`]: the phase timeline, a row of coloured bars per member.

mod chart;
mod paths;
mod phases;
mod sections;

pub(crate) use chart::robot_color;
pub(crate) use paths::{POSE_EVERY_S, PathsFigure, paths};
pub(crate) use phases::{PHASE_ROWS, Row as PhaseRow, phase_colors, timeline as phase_timeline};
pub(crate) use sections::{arm_pose, forces, object, p_vs_q, velocities};

/// A drawn figure: its SVG and the members it shows (plant indices, in drawing order).
#[derive(Clone, Debug)]
pub(crate) struct Drawn {
    pub svg: String,
    pub members: Vec<usize>,
}

/// Largest number of points one plot line gets; more would only add bytes, not detail, at
/// the figures' widths (about 1000 px).
pub(crate) const MAX_LINE_POINTS: usize = 2000;
