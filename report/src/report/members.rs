//! Which members the figures draw, why, and in which colour.
//!
//! A team of up to [`PLOT_MEMBERS`] is drawn whole, each member in its palette colour by plant
//! order (the report of a small team is what it always was). A larger team is drawn through
//! at most [`PLOT_MEMBERS`] chosen members, so that its time-series figures stay readable:
//! a line per member of 64 is a grey band, and 23 MB of SVG. The choice is deterministic, in
//! this order of priority, ties broken by the lower id:
//!
//! 1. every member that ever led (the initial leader first, then by the time it took the lead);
//! 2. the member with the worst tracking error (largest `tracking_err.max`);
//! 3. the member with the worst arm deviation (largest of its `arm_dev` x_a, y_a maxima);
//! 4. when no member chosen so far applied a force (an active arm or a recorded wrench) but
//!    some member did: the one that applied the largest, so the forces figure is not empty;
//! 5. members that an event of kind "failure", "process" or "plan_failed" names;
//! 6. members that a stop's cause names ("PeerLost (member 5)"), then each stop's first member;
//! 7. then, up to the limit, the next-worst tracking errors.
//!
//! A member picked by several rules carries every reason; rules 1 to 6 past the limit are kept
//! as "named but not drawn" so the captions can say so. Chosen members get distinct palette
//! colours (in id order) and every other member [`MUTED`] grey, in every figure and legend.
//! The per-member tables always list every member.

use std::cmp::Ordering;

use plotters::style::RGBColor;

use super::format::num;
use super::plots::robot_color;
use crate::record::{RobotMetrics, RunRecord};

/// Most members a time-series figure draws. Six keeps a velocity panel at twelve lines (one
/// solid and one dashed per member) with a legend that still fits beside them, and leaves the
/// eight-colour palette room so chosen members never share a colour.
pub(crate) const PLOT_MEMBERS: usize = 6;

/// Colour of the members a large team's figures do not single out.
pub(crate) const MUTED: RGBColor = RGBColor(180, 180, 186);

/// One member picked for the figures, with why.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Pick {
    /// Plant index.
    pub index: usize,
    /// Why, in priority order ("leader", "worst tracking, 12.3 mm", ...); empty in a small team.
    pub reasons: Vec<String>,
}

/// The figures' choice of members for one record.
#[derive(Clone, Debug)]
pub(crate) struct Members {
    /// More than [`PLOT_MEMBERS`] members: figures draw only [`Members::chosen`].
    pub large: bool,
    /// The drawn members in id order (every member, in plant order, for a small team).
    pub chosen: Vec<Pick>,
    /// Members rules 1 to 6 named past the limit (empty for a small team).
    pub left_out: Vec<Pick>,
    /// Colour per plant index.
    colors: Vec<RGBColor>,
    /// Index into `chosen` per plant index.
    rank: Vec<Option<usize>>,
    /// Team size.
    n: usize,
}

/// The summary metrics of plant index `i` (matched by id; `None` when the summary lacks it).
pub(crate) fn metrics_of(rec: &RunRecord, i: usize) -> Option<&RobotMetrics> {
    let id = rec.robots[i].id;
    rec.summary.robots.iter().find(|m| m.id == id)
}

/// Whether member `i` applied a force: an active arm, or any nonzero recorded wrench.
pub(crate) fn applies_force(rec: &RunRecord, i: usize) -> bool {
    rec.robots[i].has_active_arm()
        || rec.series[i]
            .iter()
            .any(|s| s.wrench.iter().chain(&s.wrench_desired).any(|v| *v != 0.0))
}

/// The record's first sample time, s: the earliest finite time of any series' first sample
/// (infinity when there is none).
pub(crate) fn first_time(rec: &RunRecord) -> f64 {
    rec.series
        .iter()
        .filter_map(|s| s.first())
        .map(|s| s.t)
        .filter(|t| t.is_finite())
        .fold(f64::INFINITY, f64::min)
}

/// The ids named as "(member N)" in `text`, N > 0.
fn named_members(text: &str) -> Vec<u16> {
    text.match_indices("(member ")
        .filter_map(|(at, pat)| {
            let rest = &text[at + pat.len()..];
            let digits = &rest[..rest.find(')')?];
            digits.trim().parse::<u16>().ok().filter(|&id| id > 0)
        })
        .collect()
}

/// Collects picks in priority order, merging the reasons of a member picked twice.
struct Picker<'a> {
    rec: &'a RunRecord,
    picks: Vec<Pick>,
}

impl Picker<'_> {
    fn add(&mut self, index: usize, reason: String) {
        match self.picks.iter_mut().find(|p| p.index == index) {
            Some(p) => {
                if !p.reasons.contains(&reason) {
                    p.reasons.push(reason);
                }
            }
            None => self.picks.push(Pick {
                index,
                reasons: vec![reason],
            }),
        }
    }

    fn add_id(&mut self, id: u16, reason: String) {
        if let Some(i) = self.rec.robots.iter().position(|r| r.id == id) {
            self.add(i, reason);
        }
    }

    fn has(&self, f: impl Fn(usize) -> bool) -> bool {
        self.picks.iter().any(|p| f(p.index))
    }
}

/// Orders members by a value, largest first, ties by the lower id; non-finite values last.
fn by_value_desc(rec: &RunRecord, a: (usize, f64), b: (usize, f64)) -> Ordering {
    let key = |v: f64| if v.is_finite() { v } else { f64::NEG_INFINITY };
    key(b.1)
        .total_cmp(&key(a.1))
        .then(rec.robots[a.0].id.cmp(&rec.robots[b.0].id))
}

fn mm(v: f64) -> String {
    format!("{} mm", num(v * 1000.0, 1))
}

impl Members {
    /// The choice for `rec` (see the module docs).
    pub(crate) fn of(rec: &RunRecord) -> Members {
        let n = rec.robots.len();
        if n <= PLOT_MEMBERS {
            return Members {
                large: false,
                chosen: (0..n)
                    .map(|index| Pick {
                        index,
                        reasons: Vec::new(),
                    })
                    .collect(),
                left_out: Vec::new(),
                colors: (0..n).map(robot_color).collect(),
                rank: (0..n).map(Some).collect(),
                n,
            };
        }
        let mut p = Picker {
            rec,
            picks: Vec::new(),
        };
        let t0 = first_time(rec);

        // 1. Leaders, by the time they first led.
        let mut leaders: Vec<(usize, f64)> = rec
            .series
            .iter()
            .enumerate()
            .filter_map(|(i, s)| s.iter().find(|s| s.leader != 0).map(|s| (i, s.t)))
            .collect();
        leaders.sort_by(|a, b| {
            a.1.total_cmp(&b.1)
                .then(rec.robots[a.0].id.cmp(&rec.robots[b.0].id))
        });
        for (i, t) in leaders {
            let reason = if t <= t0 || !t.is_finite() {
                "leader".to_string()
            } else {
                format!("leader from {} s", num(t, 1))
            };
            p.add(i, reason);
        }

        // 2. Worst tracking.
        let mut tracking: Vec<(usize, f64)> = (0..n)
            .filter_map(|i| metrics_of(rec, i).map(|m| (i, m.tracking_err.max)))
            .collect();
        tracking.sort_by(|a, b| by_value_desc(rec, *a, *b));
        if let Some(&(i, v)) = tracking.first().filter(|(_, v)| *v > 0.0) {
            p.add(i, format!("worst tracking, {}", mm(v)));
        }

        // 3. Worst arm deviation.
        let mut arm: Vec<(usize, f64)> = (0..n)
            .filter_map(|i| {
                let d = metrics_of(rec, i)?.arm_dev?;
                Some((i, d[0].max.max(d[1].max)))
            })
            .collect();
        arm.sort_by(|a, b| by_value_desc(rec, *a, *b));
        if let Some(&(i, v)) = arm.first() {
            p.add(i, format!("worst arm deviation, {}", mm(v)));
        }

        // 4. Someone who applied a force, when nobody chosen did.
        if !p.has(|i| applies_force(rec, i)) {
            let mut force: Vec<(usize, f64)> = (0..n)
                .filter(|&i| applies_force(rec, i))
                .map(|i| {
                    let f = rec.series[i]
                        .iter()
                        .map(|s| s.wrench[0].hypot(s.wrench[1]))
                        .filter(|v| v.is_finite())
                        .fold(0.0, f64::max);
                    (i, f)
                })
                .collect();
            force.sort_by(|a, b| by_value_desc(rec, *a, *b));
            if let Some(&(i, f)) = force.first() {
                p.add(i, format!("largest force, {} N", num(f, 1)));
            }
        }

        // 5. Named in failures.
        for e in &rec.events {
            if e.robot != 0 && matches!(e.kind.as_str(), "failure" | "process" | "plan_failed") {
                p.add_id(e.robot, format!("{} at {} s", e.kind, num(e.t, 1)));
            }
        }

        // 6. Named in stops: the member a cause names, then who stopped first.
        for s in &rec.summary.stops {
            for id in named_members(&s.cause) {
                p.add_id(id, format!("named in the stop at {} s", num(s.t, 1)));
            }
        }
        for e in rec.events.iter().filter(|e| e.kind == "stop") {
            for id in named_members(&e.detail) {
                p.add_id(id, format!("named in a stop at {} s", num(e.t, 1)));
            }
        }
        for s in &rec.summary.stops {
            p.add_id(s.robot, format!("first to stop at {} s", num(s.t, 1)));
        }

        let mut picks = p.picks;
        let left_out = if picks.len() > PLOT_MEMBERS {
            let mut rest = picks.split_off(PLOT_MEMBERS);
            rest.sort_by_key(|p| rec.robots[p.index].id);
            rest
        } else {
            Vec::new()
        };

        // 7. Fill with the next-worst tracking.
        for &(i, v) in &tracking {
            if picks.len() >= PLOT_MEMBERS {
                break;
            }
            if !picks.iter().chain(&left_out).any(|p| p.index == i) {
                picks.push(Pick {
                    index: i,
                    reasons: vec![format!("next-worst tracking, {}", mm(v))],
                });
            }
        }
        // A team without metrics: fill in id order.
        let mut by_id: Vec<usize> = (0..n).collect();
        by_id.sort_by_key(|&i| rec.robots[i].id);
        for i in by_id {
            if picks.len() >= PLOT_MEMBERS {
                break;
            }
            if !picks.iter().chain(&left_out).any(|p| p.index == i) {
                picks.push(Pick {
                    index: i,
                    reasons: vec!["fills the figures (by id)".into()],
                });
            }
        }

        picks.sort_by_key(|p| rec.robots[p.index].id);
        let mut colors = vec![MUTED; n];
        let mut rank = vec![None; n];
        for (k, pick) in picks.iter().enumerate() {
            colors[pick.index] = robot_color(k);
            rank[pick.index] = Some(k);
        }
        Members {
            large: true,
            chosen: picks,
            left_out,
            colors,
            rank,
            n,
        }
    }

    /// The colour of member `i` (plant index) in every figure and legend.
    pub(crate) fn color(&self, i: usize) -> RGBColor {
        self.colors.get(i).copied().unwrap_or(MUTED)
    }

    /// A second colour for member `i`'s own panels (a second line next to its own colour).
    pub(crate) fn second_color(&self, i: usize) -> RGBColor {
        match self.rank.get(i).copied().flatten() {
            Some(k) if self.large => robot_color(k + 4),
            _ => robot_color(i + 4),
        }
    }

    /// Whether the figures draw member `i`.
    pub(crate) fn is_chosen(&self, i: usize) -> bool {
        self.rank.get(i).is_some_and(Option::is_some)
    }

    /// Why member `i` is drawn (or named), empty when it is not.
    pub(crate) fn reasons(&self, i: usize) -> (&[String], bool) {
        if let Some(p) = self.chosen.iter().find(|p| p.index == i) {
            return (&p.reasons, true);
        }
        match self.left_out.iter().find(|p| p.index == i) {
            Some(p) => (&p.reasons, false),
            None => (&[], false),
        }
    }

    /// The members a figure draws among those `eligible` for it, in id order: the chosen ones
    /// that are eligible, or, should no chosen member be (only when rules 1 to 6 filled the
    /// limit first), the eligible member with the lowest id.
    pub(crate) fn drawn(&self, rec: &RunRecord, eligible: impl Fn(usize) -> bool) -> Vec<usize> {
        let shown: Vec<usize> = self
            .chosen
            .iter()
            .map(|p| p.index)
            .filter(|&i| eligible(i))
            .collect();
        if !shown.is_empty() || !self.large {
            return shown;
        }
        (0..self.n)
            .filter(|&i| eligible(i))
            .min_by_key(|&i| rec.robots[i].id)
            .into_iter()
            .collect()
    }

    /// The caption sentence naming what a figure of a large team draws and why: `drawn` (plant
    /// indices) are the members it shows, `what` qualifies them ("with an active arm").
    /// Empty for a small team, whose figures draw everyone.
    pub(crate) fn caption(&self, rec: &RunRecord, drawn: &[usize], what: &str) -> String {
        if !self.large {
            return String::new();
        }
        let list = |picks: &mut dyn Iterator<Item = (usize, &[String])>| -> String {
            picks
                .map(|(i, reasons)| {
                    let name = &rec.robots[i].name;
                    if reasons.is_empty() {
                        name.clone()
                    } else {
                        format!("{name} ({})", reasons.join("; "))
                    }
                })
                .collect::<Vec<_>>()
                .join(", ")
        };
        let shown = list(&mut drawn.iter().map(|&i| (i, self.reasons(i).0)));
        let qualifier = if what.is_empty() {
            String::new()
        } else {
            format!(" {what}")
        };
        let mut text = format!(
            " Members shown{qualifier}: {shown}. With {} members (more than {PLOT_MEMBERS}), \
             the figures draw only chosen members (every leader, the worst tracking and arm \
             deviation, members named in failures and stops, then the next-worst tracking); \
             the per-member table lists all {}.",
            self.n, self.n
        );
        if !self.left_out.is_empty() {
            let named = list(
                &mut self
                    .left_out
                    .iter()
                    .map(|p| (p.index, p.reasons.as_slice())),
            );
            text.push_str(&format!(
                " Named but not drawn (limit {PLOT_MEMBERS}): {named}."
            ));
        }
        text
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::{Event, RobotInfo, RobotMetrics, RobotSample, Stat, StopMetrics};

    /// `n` members R1.. with tracking error maxima `track` (m) and the given leaders.
    fn rec(n: usize, track: &[f64], leaders: &[(usize, f64)]) -> RunRecord {
        let mut r = RunRecord::default();
        for i in 0..n {
            r.robots.push(RobotInfo {
                id: i as u16 + 1,
                name: format!("R{}", i + 1),
                platform: "diff".into(),
                arm: "none".into(),
                arm_home: [0.0; 2],
            });
            let series = (0..10)
                .map(|k| RobotSample {
                    t: f64::from(k),
                    leader: u8::from(leaders.iter().any(|&(l, t)| l == i && f64::from(k) >= t)),
                    ..RobotSample::default()
                })
                .collect();
            r.series.push(series);
            r.summary.robots.push(RobotMetrics {
                id: i as u16 + 1,
                name: format!("R{}", i + 1),
                tracking_err: Stat {
                    max: track.get(i).copied().unwrap_or(0.001),
                    rms: 0.0,
                },
                ..RobotMetrics::default()
            });
        }
        r
    }

    fn names(m: &Members, r: &RunRecord) -> Vec<String> {
        m.chosen
            .iter()
            .map(|p| r.robots[p.index].name.clone())
            .collect()
    }

    #[test]
    fn a_small_team_is_drawn_whole_in_palette_order() {
        let r = rec(PLOT_MEMBERS, &[], &[(0, 0.0)]);
        let m = Members::of(&r);
        assert!(!m.large);
        assert_eq!(m.chosen.len(), PLOT_MEMBERS);
        for i in 0..PLOT_MEMBERS {
            assert_eq!(m.color(i), robot_color(i));
            assert!(m.reasons(i).0.is_empty());
        }
        assert_eq!(m.caption(&r, &[0, 1], ""), "");
    }

    #[test]
    fn a_large_team_draws_leaders_worst_and_named_then_fills_by_tracking() {
        let mut track = vec![0.001; 20];
        track[9] = 0.0123; // R10 worst
        track[14] = 0.008; // R15 next
        track[3] = 0.007; // R4 after
        track[16] = 0.007; // R17 ties with R4: the lower id first
        let mut r = rec(20, &track, &[(0, 0.0), (5, 4.0)]);
        r.summary.robots[11].arm_dev = Some([
            Stat {
                max: 0.004,
                rms: 0.0,
            },
            Stat::default(),
            Stat::default(),
        ]);
        r.summary.stops.push(StopMetrics {
            t: 8.0,
            robot: 1,
            cause: "TaskComplete (member 0)".into(),
            ..StopMetrics::default()
        });
        let m = Members::of(&r);
        assert!(m.large);
        assert_eq!(names(&m, &r), ["R1", "R4", "R6", "R10", "R12", "R15"]);
        let reasons = |i: usize| m.reasons(i).0.join("; ");
        assert_eq!(reasons(0), "leader; first to stop at 8.0 s");
        assert_eq!(reasons(5), "leader from 4.0 s");
        assert_eq!(reasons(9), "worst tracking, 12.3 mm");
        assert_eq!(reasons(11), "worst arm deviation, 4.0 mm");
        assert_eq!(reasons(14), "next-worst tracking, 8.0 mm");
        assert_eq!(reasons(3), "next-worst tracking, 7.0 mm");
        assert!(
            reasons(16).is_empty(),
            "R17 ties with R4 and has the higher id"
        );
        // Distinct colours for the chosen, grey for the rest.
        let mut colors: Vec<RGBColor> = m.chosen.iter().map(|p| m.color(p.index)).collect();
        colors.dedup();
        assert_eq!(colors.len(), PLOT_MEMBERS);
        assert_eq!(m.color(16), MUTED);
        let caption = m.caption(&r, &[0, 9], "");
        assert!(
            caption.contains("R1 (leader; first to stop at 8.0 s), R10 (worst tracking, 12.3 mm).")
        );
        assert!(caption.contains("lists all 20"));
    }

    #[test]
    fn named_members_past_the_limit_are_left_out_and_said() {
        let leaders: Vec<(usize, f64)> = (0..8).map(|i| (i, i as f64)).collect();
        let mut r = rec(12, &[], &leaders);
        r.events.push(Event {
            t: 3.0,
            robot: 12,
            kind: "process".into(),
            detail: "robotd-R12 ended by signal 9".into(),
        });
        r.summary.stops.push(StopMetrics {
            t: 9.0,
            robot: 1,
            cause: "PeerLost (member 11)".into(),
            ..StopMetrics::default()
        });
        let m = Members::of(&r);
        assert_eq!(names(&m, &r), ["R1", "R2", "R3", "R4", "R5", "R6"]);
        let left: Vec<usize> = m.left_out.iter().map(|p| p.index).collect();
        assert_eq!(left, [6, 7, 10, 11]);
        assert_eq!(
            m.reasons(10),
            (&["named in the stop at 9.0 s".to_string()][..], false)
        );
        assert!(!m.is_chosen(11));
        let c = m.caption(&r, &[0], "");
        assert!(
            c.contains("Named but not drawn (limit 6): R7 (leader from 6.0 s)"),
            "{c}"
        );
        assert!(c.contains("R12 (process at 3.0 s)"), "{c}");
    }

    #[test]
    fn a_figure_with_no_chosen_eligible_member_draws_the_lowest_id() {
        let leaders: Vec<(usize, f64)> = (0..8).map(|i| (i, i as f64)).collect();
        let r = rec(12, &[], &leaders);
        let m = Members::of(&r);
        assert_eq!(m.drawn(&r, |i| i >= 9), [9]);
        assert_eq!(m.drawn(&r, |i| i == 2 || i == 4), [2, 4]);
        assert!(m.drawn(&r, |_| false).is_empty());
    }

    #[test]
    fn member_ids_are_read_from_causes() {
        assert_eq!(named_members("PeerLost (member 5)"), [5]);
        assert_eq!(named_members("TaskComplete (member 0)"), Vec::<u16>::new());
        assert_eq!(
            named_members("a (member 2), b (member x), c (member 31)"),
            [2, 31]
        );
        assert!(named_members("(member 7").is_empty());
    }
}
