//! The task's phases: each member's timeline and the team's metrics per phase, computed from a
//! [`RunRecord`]'s events. Pure: nothing here reads a clock or does IO.
//!
//! The record carries, per member, an [`Event`] of kind [`PHASE`] each time the member enters
//! a phase (detail: the phase's snake_case name, e.g. "gather", "carry", "lower"), one of kind
//! [`PHASE_DONE`] when it confirms its part of that phase finished, and one of kind [`ABORT`]
//! (robot 0) when the leader aborts the task. From them:
//!
//! - [`timeline`]: per member, its spans `(phase, start, end)` in time order. A span ends when
//!   the member enters its next phase; the last one stays open until the run's end
//!   ([`run_end`]). An entry into the phase the member is already in (a repeated event) does
//!   not open a new span. A confirmation belongs to the member's latest span of that phase
//!   that started at or before it (its first confirmation counts); one for a phase the member
//!   never entered is ignored.
//! - [`phase_metrics`]: per phase, in the order the team first entered them: the first entry
//!   and the last exit over the members, the members that reached and confirmed it, the peak
//!   squeeze (largest contact normal force) and each active arm's largest deviation from home
//!   within that time, and whether it was entered under the abort.
//!
//! Guarantees: a record without phase events gives an empty timeline and no metrics (every
//! run before the phases existed), so its summary and report are what they always were; the
//! events need not be sorted (equal times keep the record's order); events with a non-finite
//! time and phase events of robot 0 (the team, not a member) are ignored; non-finite samples
//! are skipped, so every number in the metrics is finite.

use crate::record::{Event, PhaseMetrics, RunRecord};

/// Kind of the event a member records when it enters a phase.
pub const PHASE: &str = "phase";
/// Kind of the event a member records when it confirms its part of a phase done.
pub const PHASE_DONE: &str = "phase_done";
/// Kind of the event the leader records (robot 0) when it aborts the task.
pub const ABORT: &str = "abort";

/// One stretch of time a member spent in one phase.
#[derive(Clone, Debug, PartialEq)]
pub struct PhaseSpan {
    /// The phase's name.
    pub phase: String,
    /// When the member entered it, s.
    pub start_s: f64,
    /// When it entered its next phase, or the run's end, s.
    pub end_s: f64,
    /// When it confirmed its part done, s (`None`: it never did).
    pub done_s: Option<f64>,
    /// Entered at or after the leader's abort.
    pub aborted: bool,
}

/// One member's phases in time order.
#[derive(Clone, Debug, PartialEq)]
pub struct MemberPhases {
    /// Member id.
    pub robot: u16,
    /// Its spans, in time order, each ending where the next starts.
    pub spans: Vec<PhaseSpan>,
}

/// The run's end, s: the latest finite time among the summary's duration, every sample and
/// every event (0 for an empty record), so an open span never ends before it starts.
pub fn run_end(rec: &RunRecord) -> f64 {
    let samples = rec.series.iter().flatten().map(|s| s.t);
    let object = rec.object.iter().map(|o| o.t);
    let events = rec.events.iter().map(|e| e.t);
    std::iter::once(rec.summary.duration_s)
        .chain(samples)
        .chain(object)
        .chain(events)
        .filter(|t| t.is_finite())
        .fold(0.0, f64::max)
}

/// The leader's abort of the task: its first [`ABORT`] event (the earliest; ties: the first
/// in the record).
pub fn abort(rec: &RunRecord) -> Option<&Event> {
    rec.events
        .iter()
        .filter(|e| e.kind == ABORT && e.t.is_finite())
        .reduce(|a, b| if b.t < a.t { b } else { a })
}

/// When the leader aborted the task ([`abort`]), s.
pub fn abort_time(rec: &RunRecord) -> Option<f64> {
    abort(rec).map(|e| e.t)
}

/// Whether `e` is a member's phase event (entry or confirmation) this module reads.
fn is_phase_event(e: &Event) -> bool {
    (e.kind == PHASE || e.kind == PHASE_DONE) && e.robot != 0 && e.t.is_finite()
}

/// Every member's phase spans (see the module docs): members in plant order, then ids the
/// record's robots do not list, by id. Members without phase events are absent.
pub fn timeline(rec: &RunRecord) -> Vec<MemberPhases> {
    let mut ids: Vec<u16> = Vec::new();
    for e in rec.events.iter().filter(|e| is_phase_event(e)) {
        if !ids.contains(&e.robot) {
            ids.push(e.robot);
        }
    }
    let plant = |id: u16| rec.robots.iter().position(|r| r.id == id);
    ids.sort_by_key(|&id| (plant(id).unwrap_or(usize::MAX), id));
    let end = run_end(rec);
    let abort = abort_time(rec);
    ids.into_iter()
        .map(|robot| {
            let mut events: Vec<&Event> = rec
                .events
                .iter()
                .filter(|e| e.robot == robot && is_phase_event(e))
                .collect();
            // Stable: events at one instant keep the record's order.
            events.sort_by(|a, b| a.t.total_cmp(&b.t));
            let mut spans: Vec<PhaseSpan> = Vec::new();
            for e in events {
                if e.kind == PHASE {
                    if spans.last().is_some_and(|s| s.phase == e.detail) {
                        continue;
                    }
                    if let Some(open) = spans.last_mut() {
                        open.end_s = e.t;
                    }
                    spans.push(PhaseSpan {
                        phase: e.detail.clone(),
                        start_s: e.t,
                        end_s: f64::NAN,
                        done_s: None,
                        aborted: abort.is_some_and(|a| e.t >= a),
                    });
                } else if let Some(s) = spans
                    .iter_mut()
                    .rev()
                    .find(|s| s.phase == e.detail && s.start_s <= e.t)
                {
                    s.done_s.get_or_insert(e.t);
                }
            }
            if let Some(open) = spans.last_mut() {
                open.end_s = end.max(open.start_s);
            }
            MemberPhases { robot, spans }
        })
        .collect()
}

/// The team's metrics per phase from `timeline` (as [`timeline`] gives it for `rec`), in the
/// order the team first entered the phases (ties by name). Phases no member reached are
/// absent.
pub fn phase_metrics_of(rec: &RunRecord, timeline: &[MemberPhases]) -> Vec<PhaseMetrics> {
    let mut phases: Vec<PhaseMetrics> = Vec::new();
    for m in timeline {
        for s in &m.spans {
            let p = match phases.iter_mut().position(|p| p.phase == s.phase) {
                Some(k) => &mut phases[k],
                None => {
                    phases.push(PhaseMetrics {
                        phase: s.phase.clone(),
                        start_s: s.start_s,
                        end_s: s.end_s,
                        ..PhaseMetrics::default()
                    });
                    phases.last_mut().expect("just pushed")
                }
            };
            p.start_s = p.start_s.min(s.start_s);
            p.end_s = p.end_s.max(s.end_s);
        }
    }
    let abort = abort_time(rec);
    for p in &mut phases {
        // Per member: its first entry, and whether it confirmed any of its spans of the phase.
        let mut entries: Vec<f64> = Vec::new();
        for m in timeline {
            let mut spans = m.spans.iter().filter(|s| s.phase == p.phase).peekable();
            if let Some(first) = spans.peek() {
                entries.push(first.start_s);
                p.members += 1;
                p.confirmed += usize::from(spans.any(|s| s.done_s.is_some()));
            }
        }
        let last_entry = entries.iter().copied().fold(p.start_s, f64::max);
        p.entry_spread_s = last_entry - p.start_s;
        p.duration_s = p.end_s - p.start_s;
        p.aborted = abort.is_some_and(|a| p.start_s >= a);
        let within = |t: f64| t >= p.start_s && t <= p.end_s;
        p.squeeze_max_n = rec
            .object
            .iter()
            .filter(|o| within(o.t))
            .flat_map(|o| o.normal.iter().copied())
            .filter(|f| f.is_finite())
            .reduce(f64::max);
        p.arm_dev_max = rec
            .robots
            .iter()
            .zip(&rec.series)
            .filter(|(info, _)| info.has_active_arm())
            .filter_map(|(info, series)| {
                let mut max: Option<[f64; 3]> = None;
                for s in series.iter().filter(|s| within(s.t)) {
                    let d = info.arm_deviation(s.arm);
                    let m = max.get_or_insert([0.0; 3]);
                    for k in 0..3 {
                        if d[k].is_finite() {
                            m[k] = m[k].max(d[k].abs());
                        }
                    }
                }
                max.map(|m| (info.id, m))
            })
            .collect();
    }
    phases.sort_by(|a, b| a.start_s.total_cmp(&b.start_s).then(a.phase.cmp(&b.phase)));
    phases
}

/// The team's metrics per phase of `rec` (see the module docs); empty without phase events.
pub fn phase_metrics(rec: &RunRecord) -> Vec<PhaseMetrics> {
    phase_metrics_of(rec, &timeline(rec))
}

impl RunRecord {
    /// Fills `summary.phases` from the record's events ([`phase_metrics`]); leaves it empty
    /// for a record without phase events.
    pub fn fill_phases(&mut self) {
        self.summary.phases = phase_metrics(self);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::{ObjectSample, RobotInfo, RobotSample};

    const HOME: [f64; 2] = [0.25, 0.5];

    fn ev(t: f64, robot: u16, kind: &str, detail: &str) -> Event {
        Event {
            t,
            robot,
            kind: kind.into(),
            detail: detail.into(),
        }
    }

    /// A (id 1, fork) and B (id 2, active arm) sampled each second over 10 s; B's arm is off
    /// home by 4 mm in x at 3 s, 1 mm in y at 5 s, -9 mm in y at 7 s and -0.03 rad at 8 s; the
    /// contacts press 40 and 44 N, with 90 N at A's at 1 s and 70 N at B's at 6 s.
    fn two() -> RunRecord {
        let mut rec = RunRecord {
            robots: vec![
                RobotInfo {
                    id: 1,
                    name: "A".into(),
                    platform: "omni".into(),
                    arm: "fork".into(),
                    arm_home: [0.0; 2],
                },
                RobotInfo {
                    id: 2,
                    name: "B".into(),
                    platform: "diff".into(),
                    arm: "active".into(),
                    arm_home: HOME,
                },
            ],
            ..RunRecord::default()
        };
        let dev = |t: u32| match t {
            3 => [-0.004, 0.0, 0.0],
            5 => [0.0, 0.001, 0.0],
            7 => [0.0, -0.009, 0.0],
            8 => [0.0, 0.0, -0.03],
            _ => [0.0; 3],
        };
        for arm in [false, true] {
            rec.series.push(
                (0..=10)
                    .map(|t| RobotSample {
                        t: f64::from(t),
                        // A fork's arm pose is zeros (no active arm): no deviation is read.
                        arm: if arm {
                            let d = dev(t);
                            [HOME[0] + d[0], HOME[1] + d[1], d[2]]
                        } else {
                            [0.0; 3]
                        },
                        ..RobotSample::default()
                    })
                    .collect(),
            );
        }
        rec.object = (0..=10)
            .map(|t| ObjectSample {
                t: f64::from(t),
                normal: vec![
                    if t == 1 { 90.0 } else { 40.0 },
                    if t == 6 { 70.0 } else { 44.0 },
                ],
                ..ObjectSample::default()
            })
            .collect();
        rec.summary.duration_s = 10.0;
        // Out of order on purpose; at 2.5 s B's confirmation of gather follows its entry into
        // carry in the record.
        rec.events = vec![
            ev(6.3, 2, PHASE, "lower"),
            ev(0.0, 1, PHASE, "gather"),
            ev(0.0, 2, PHASE, "gather"),
            ev(2.5, 2, PHASE, "carry"),
            ev(2.5, 2, PHASE_DONE, "gather"),
            ev(1.5, 1, PHASE_DONE, "gather"),
            ev(2.0, 1, PHASE, "carry"),
            ev(5.5, 1, PHASE_DONE, "carry"),
            ev(5.8, 0, ABORT, "obstacle ahead"),
            ev(6.0, 1, PHASE, "lower"),
            // A repeated entry, a confirmation of a phase A never entered, a team-wide phase
            // event and one without a time: all ignored.
            ev(7.0, 1, PHASE, "lower"),
            ev(8.0, 1, PHASE_DONE, "release"),
            ev(1.0, 0, PHASE, "gather"),
            ev(f64::NAN, 2, PHASE, "retreat"),
            ev(3.0, 1, "handover", "not a phase"),
        ];
        rec
    }

    fn span(phase: &str, start: f64, end: f64, done: Option<f64>, aborted: bool) -> PhaseSpan {
        PhaseSpan {
            phase: phase.into(),
            start_s: start,
            end_s: end,
            done_s: done,
            aborted,
        }
    }

    #[test]
    fn each_member_gets_its_own_spans_and_the_last_stays_open_to_the_end() {
        let tl = timeline(&two());
        assert_eq!(
            tl,
            [
                MemberPhases {
                    robot: 1,
                    spans: vec![
                        span("gather", 0.0, 2.0, Some(1.5), false),
                        span("carry", 2.0, 6.0, Some(5.5), false),
                        span("lower", 6.0, 10.0, None, true),
                    ],
                },
                MemberPhases {
                    robot: 2,
                    spans: vec![
                        span("gather", 0.0, 2.5, Some(2.5), false),
                        span("carry", 2.5, 6.3, None, false),
                        span("lower", 6.3, 10.0, None, true),
                    ],
                },
            ]
        );
        assert_eq!(abort_time(&two()), Some(5.8));
    }

    #[test]
    fn a_phase_runs_from_its_first_entry_to_its_last_exit_with_the_peaks_inside() {
        let p = phase_metrics(&two());
        let names: Vec<&str> = p.iter().map(|p| p.phase.as_str()).collect();
        assert_eq!(names, ["gather", "carry", "lower"]);
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;

        let gather = &p[0];
        assert!(close(gather.start_s, 0.0) && close(gather.end_s, 2.5));
        assert!(close(gather.duration_s, 2.5) && close(gather.entry_spread_s, 0.0));
        assert_eq!((gather.members, gather.confirmed), (2, 2));
        // Samples at 0, 1, 2 s: A's 90 N spike at 1 s.
        assert_eq!(gather.squeeze_max_n, Some(90.0));
        assert_eq!(gather.arm_dev_max, [(2, [0.0, 0.0, 0.0])]);
        assert!(!gather.aborted);

        let carry = &p[1];
        assert!(close(carry.start_s, 2.0) && close(carry.end_s, 6.3));
        assert!(close(carry.duration_s, 4.3) && close(carry.entry_spread_s, 0.5));
        // B never confirmed carry.
        assert_eq!((carry.members, carry.confirmed), (2, 1));
        // Samples 2 to 6 s: B's 70 N at 6 s, not A's 90 N at 1 s; only B's (active) arm:
        // 4 mm in x at 3 s, 1 mm in y at 5 s (the 9 mm at 7 s is after).
        assert_eq!(carry.squeeze_max_n, Some(70.0));
        let [(id, d)] = carry.arm_dev_max[..] else {
            panic!("{:?}", carry.arm_dev_max)
        };
        assert_eq!(id, 2);
        assert!(
            close(d[0], 0.004) && close(d[1], 0.001) && d[2] == 0.0,
            "{d:?}"
        );
        assert!(!carry.aborted, "entered before the abort");

        let lower = &p[2];
        assert!(close(lower.start_s, 6.0) && close(lower.end_s, 10.0));
        assert!(close(lower.entry_spread_s, 0.3));
        assert_eq!((lower.members, lower.confirmed), (2, 0));
        assert_eq!(lower.squeeze_max_n, Some(70.0), "6 s is inside both");
        let d = lower.arm_dev_max[0].1;
        assert!(
            close(d[0], 0.0) && close(d[1], 0.009) && close(d[2], 0.03),
            "{d:?}"
        );
        assert!(lower.aborted);
    }

    #[test]
    fn fill_phases_sets_the_summary_and_a_record_without_phase_events_has_none() {
        let mut rec = two();
        rec.fill_phases();
        assert_eq!(rec.summary.phases, phase_metrics(&two()));
        assert_eq!(rec.summary.first_non_finite(), None);
        rec.summary.phases[1].squeeze_max_n = Some(f64::INFINITY);
        assert_eq!(
            rec.summary.first_non_finite().as_deref(),
            Some("phases[1].squeeze_max_n")
        );
        rec.summary.phases[1].squeeze_max_n = None;
        rec.summary.phases[2].arm_dev_max[0].1[1] = f64::NAN;
        assert_eq!(
            rec.summary.first_non_finite().as_deref(),
            Some("phases[2].arm_dev_max[0][1]")
        );

        let mut plain = two();
        plain
            .events
            .retain(|e| e.kind != PHASE && e.kind != PHASE_DONE);
        assert!(timeline(&plain).is_empty());
        plain.fill_phases();
        assert!(plain.summary.phases.is_empty());
    }

    #[test]
    fn without_an_object_or_an_arm_the_peaks_are_absent_and_non_finite_samples_skipped() {
        let mut rec = two();
        rec.object.clear();
        rec.robots[1].arm = "fork".into();
        let p = phase_metrics(&rec);
        assert!(
            p.iter()
                .all(|p| p.squeeze_max_n.is_none() && p.arm_dev_max.is_empty())
        );

        let mut rec = two();
        rec.object[2].normal[0] = f64::INFINITY;
        rec.series[1][1].arm = [f64::NAN; 3];
        let gather = &phase_metrics(&rec)[0];
        assert_eq!(gather.squeeze_max_n, Some(90.0));
        assert_eq!(gather.arm_dev_max, [(2, [0.0; 3])]);
    }

    #[test]
    fn the_run_end_covers_events_after_the_last_sample() {
        let mut rec = two();
        rec.summary.duration_s = 4.0;
        rec.events.push(ev(12.5, 2, PHASE, "retreat"));
        let tl = timeline(&rec);
        assert_eq!(run_end(&rec), 12.5);
        let last = tl[1].spans.last().unwrap();
        assert_eq!(
            (last.phase.as_str(), last.start_s, last.end_s),
            ("retreat", 12.5, 12.5)
        );
        assert_eq!(tl[0].spans.last().unwrap().end_s, 12.5);
        assert_eq!(run_end(&RunRecord::default()), 0.0);
    }
}
