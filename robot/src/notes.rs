//! How a [`Note`] reads in reports: its kind, its text, and what it means for the run's
//! outcome. `palanquin sim` and `robotd` (its summary, which `palanquin run` reads) both use
//! these, so a note reads the same whichever ran the team.

use crate::core::Note;
use palanquin_proto::message as m;
use serde::{Deserialize, Serialize};

impl Note {
    /// The report's event kind: "handover", "request", "stop", "plan_failed" or "roster"
    /// (joins, leaves and task starts of a sequence of tasks).
    pub fn kind(&self) -> &'static str {
        match self {
            Note::Leads { .. } | Note::Follows { .. } => "handover",
            Note::Requested { .. } => "request",
            Note::Stopped { .. } => "stop",
            Note::PlanFailed => "plan_failed",
            Note::Phase { .. } => "phase",
            Note::PhaseDone { .. } => "phase_done",
            Note::Aborted { .. } => "abort",
            Note::JoinDeferred { .. }
            | Note::LeaveDeferred { .. }
            | Note::LeaveRefused { .. }
            | Note::TaskStarted { .. }
            | Note::Joined { .. }
            | Note::Left { .. }
            | Note::NoPlace { .. } => "roster",
        }
    }

    /// What happened, as a sentence without the robot's name.
    pub fn detail(&self) -> String {
        match self {
            Note::Leads { epoch } => format!("leads epoch {epoch}"),
            Note::Follows { epoch, leader } => format!("follows robot {leader} in epoch {epoch}"),
            Note::Requested { at } => format!(
                "asks for the lead: obstacle at ({:.2}, {:.2})",
                at[0], at[1]
            ),
            Note::Stopped { reason, member } => format!("stops: {reason:?} (member {member})"),
            Note::PlanFailed => "could not plan".into(),
            Note::Phase { phase, .. } => phase.name().into(),
            Note::PhaseDone { phase } => phase.name().into(),
            Note::Aborted { from } => format!("aborts the task in {}", from.name()),
            Note::JoinDeferred { member } => {
                format!("robot {member} asks to join: taken at the next task")
            }
            Note::LeaveDeferred { member } => {
                format!("robot {member} asks to leave during a task: deferred to the task's end")
            }
            Note::LeaveRefused { member } => {
                format!("robot {member} leads: it cannot leave (hand the lead over first)")
            }
            Note::TaskStarted {
                task_id,
                epoch,
                members,
            } => format!("task {task_id} starts in epoch {epoch} with {members} robots"),
            Note::Joined { member, task_id } => {
                format!("robot {member} joins the team for task {task_id}")
            }
            Note::Left { member, task_id } => {
                format!("robot {member} is not in task {task_id}")
            }
            Note::NoPlace { member, task_id } => {
                format!("task {task_id} has no place for robot {member}")
            }
        }
    }

    /// Whether this robot took over the lead from another (epoch 1 is the initial leader's).
    pub fn is_handover(&self) -> bool {
        matches!(self, Note::Leads { epoch } if *epoch > 1)
    }

    /// The stop's reason and member, for a stop.
    pub fn stop(&self) -> Option<(m::StopReason, u16)> {
        match self {
            Note::Stopped { reason, member } => Some((*reason, *member)),
            _ => None,
        }
    }

    /// The note as a record at time `t` (s).
    pub fn record(&self, t: f64) -> NoteRecord {
        NoteRecord {
            t,
            kind: self.kind().into(),
            detail: self.detail(),
            handover: self.is_handover(),
            stop: self.stop().map(|(r, mb)| (format!("{r:?}"), mb)),
        }
    }
}

/// A note's detail in a run's events (sim's and run's alike): "<name> <detail>", but a phase
/// and its confirmation by the phase's name alone (the report groups phases by it; the event
/// names the robot).
pub fn event_detail(kind: &str, name: &str, detail: &str) -> String {
    match kind {
        "phase" | "phase_done" => detail.to_string(),
        _ => format!("{name} {detail}"),
    }
}

/// A note as `robotd` writes it in its summary.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NoteRecord {
    /// Time, s (the writer says since when).
    pub t: f64,
    /// [`Note::kind`].
    pub kind: String,
    /// [`Note::detail`].
    pub detail: String,
    /// [`Note::is_handover`].
    pub handover: bool,
    /// A stop's reason (the StopReason's name) and member.
    pub stop: Option<(String, u16)>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn notes_read_as_the_report_expects() {
        let first = Note::Leads { epoch: 1 };
        let second = Note::Leads { epoch: 2 };
        assert!(!first.is_handover());
        assert!(second.is_handover());
        assert_eq!(second.kind(), "handover");
        let stop = Note::Stopped {
            reason: m::StopReason::PeerLost,
            member: 2,
        };
        let r = stop.record(1.5);
        assert_eq!(r.kind, "stop");
        assert_eq!(r.stop, Some(("PeerLost".to_string(), 2)));
        assert_eq!(r.detail, "stops: PeerLost (member 2)");
        assert_eq!(
            Note::Requested { at: [1.0, -2.0] }.detail(),
            "asks for the lead: obstacle at (1.00, -2.00)"
        );
        let joined = Note::Joined {
            member: 3,
            task_id: 2,
        }
        .record(2.0);
        assert_eq!(joined.kind, "roster");
        assert_eq!(joined.detail, "robot 3 joins the team for task 2");
        assert!(!joined.handover && joined.stop.is_none());
        assert_eq!(
            Note::LeaveDeferred { member: 2 }.detail(),
            "robot 2 asks to leave during a task: deferred to the task's end"
        );
    }
}
