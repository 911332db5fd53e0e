//! The whole task's phases as a team state machine (issue 14), as logic without IO.
//!
//! A carrying task runs gather, approach, grasp, lift, carry, lower, release, retreat; a team
//! without an object runs gather, march, disperse. The leader announces the phase it is in
//! with an epoch of its own ([`Announce`], carried in every plan); each member enters the
//! newest phase it has heard of and, once its part of it is done (its grasp holds by force,
//! its share of the weight is off the support, ...), confirms that phase and epoch
//! ([`Confirm`], carried in every status). The leader moves on only when every member has
//! confirmed the phase and epoch it announces.
//!
//! What it guarantees, under loss, repetition and reordering of both messages:
//! - no member enters a phase before every member has finished the one before: members are
//!   never more than one phase apart, so no member releases while another still lifts and no
//!   member lifts before every grasp holds;
//! - epochs only grow ([`PhaseMember`] takes an announcement only with a newer epoch than it
//!   has), so a late copy of an old announcement moves nobody back;
//! - a new leader after a handover, in any phase, resumes from the newest announcement of the
//!   team (the one its predecessor hands over with the grant, after which the predecessor
//!   announces nothing) under a newer epoch ([`PhaseLeader::resume`]): it counts only
//!   confirmations made for its own epoch, so one meant for its predecessor does not move it
//!   on;
//! - an abort ([`PhaseLeader::abort`]) in any phase puts the object down and never drops it:
//!   from a phase in which the team may hold weight (lift, carry) it goes on with lower, then
//!   release and retreat; from grasp (the object still on its support) with release; before
//!   the grasp with retreat; marching, with disperse. Phases of that tail are not skipped.
//!
//! Liveness needs every member to confirm again while it is done (each status repeats the
//! confirmation), as every plan repeats the announcement.

use serde::{Deserialize, Serialize};

/// A phase of the team's task.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// Members come together (from anywhere in free space).
    Gather,
    /// Each member drives to its grasp pose, the formation aligned.
    Approach,
    /// Arms close until contact and ramp the squeeze to its preload.
    Grasp,
    /// The weight moves from the support onto the effectors.
    Lift,
    /// The formation carries the object along its path.
    Carry,
    /// The weight moves back onto the support.
    Lower,
    /// Arms ramp the squeeze down and open.
    Release,
    /// Members back away from the object.
    Retreat,
    /// The formation marches along its path (no object).
    March,
    /// Members leave the formation.
    Disperse,
    /// The task is over.
    Done,
}

impl Phase {
    /// The phase's name in reports and files: `gather`, `approach`, ..., `done`.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Gather => "gather",
            Phase::Approach => "approach",
            Phase::Grasp => "grasp",
            Phase::Lift => "lift",
            Phase::Carry => "carry",
            Phase::Lower => "lower",
            Phase::Release => "release",
            Phase::Retreat => "retreat",
            Phase::March => "march",
            Phase::Disperse => "disperse",
            Phase::Done => "done",
        }
    }
}

/// What the team does: carry an object, or march without one.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TaskKind {
    /// Gather, approach, grasp, lift, carry, lower, release, retreat.
    Carry,
    /// Gather, march, disperse.
    March,
}

impl TaskKind {
    /// The phases in order, `Done` last.
    pub fn sequence(self) -> &'static [Phase] {
        use Phase::*;
        match self {
            TaskKind::Carry => &[
                Gather, Approach, Grasp, Lift, Carry, Lower, Release, Retreat, Done,
            ],
            TaskKind::March => &[Gather, March, Disperse, Done],
        }
    }

    /// Where an abort in `phase` continues: the first phase of the tail that puts the object
    /// down and lets go (see the module docs), or `phase` itself when it is part of that tail.
    pub fn abort_to(self, phase: Phase) -> Phase {
        use Phase::*;
        match (self, phase) {
            (TaskKind::Carry, Gather | Approach) => Retreat,
            (TaskKind::Carry, Grasp) => Release,
            (TaskKind::Carry, Lift | Carry) => Lower,
            (TaskKind::March, Gather | March) => Disperse,
            (_, p) => p,
        }
    }
}

/// The leader's phase and its epoch, in every plan.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Announce {
    /// The phase every member is to be in.
    pub phase: Phase,
    /// Grows with every announced phase, across leaders.
    pub epoch: u32,
    /// The task is being aborted (the phases left are the abort's tail).
    pub aborting: bool,
}

/// A member's confirmation that its part of `phase` under `epoch` is done, in every status.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Confirm {
    /// The phase done.
    pub phase: Phase,
    /// The epoch it was announced with.
    pub epoch: u32,
}

/// The leader's side: the phase, its epoch and who confirmed it.
#[derive(Clone, Debug)]
pub struct PhaseLeader {
    task: TaskKind,
    members: Vec<u16>,
    step: usize,
    epoch: u32,
    aborting: bool,
    confirmed: Vec<bool>,
}

impl PhaseLeader {
    /// The first leader of a task for `members` (every member, the leader itself included),
    /// in the task's first phase at epoch 1.
    pub fn new(task: TaskKind, members: Vec<u16>) -> Self {
        let n = members.len();
        PhaseLeader {
            task,
            members,
            step: 0,
            epoch: 1,
            aborting: false,
            confirmed: vec![false; n],
        }
    }

    /// A new leader (after a handover) taking over from `last`, the newest announcement of the
    /// team (its predecessor's, handed over with the grant): the same phase under a newer
    /// epoch, every confirmation still to come.
    pub fn resume(task: TaskKind, members: Vec<u16>, last: Announce) -> Self {
        let step = task
            .sequence()
            .iter()
            .position(|p| *p == last.phase)
            .unwrap_or(0);
        let n = members.len();
        PhaseLeader {
            task,
            members,
            step,
            epoch: last.epoch.saturating_add(1),
            aborting: last.aborting,
            confirmed: vec![false; n],
        }
    }

    /// What to put in the next plan.
    pub fn announce(&self) -> Announce {
        Announce {
            phase: self.phase(),
            epoch: self.epoch,
            aborting: self.aborting,
        }
    }

    /// The phase announced.
    pub fn phase(&self) -> Phase {
        self.task.sequence()[self.step]
    }

    /// A member's confirmation; one for another phase or epoch (late, repeated, or meant for
    /// another leader) or from a non-member counts for nothing.
    pub fn on_confirm(&mut self, member: u16, c: Confirm) {
        if c.epoch != self.epoch || c.phase != self.phase() {
            return;
        }
        if let Some(i) = self.members.iter().position(|m| *m == member) {
            self.confirmed[i] = true;
        }
    }

    /// Moves to the next phase when every member has confirmed this one; the new phase.
    pub fn advance(&mut self) -> Option<Phase> {
        if self.phase() == Phase::Done || !self.confirmed.iter().all(|c| *c) {
            return None;
        }
        self.enter(self.step + 1);
        Some(self.phase())
    }

    /// Aborts the task: from here on the phases that put the object down and let go. The new
    /// phase (announced under a new epoch) when the abort moved the team.
    pub fn abort(&mut self) -> Option<Phase> {
        if self.aborting || self.phase() == Phase::Done {
            return None;
        }
        self.aborting = true;
        let to = self.task.abort_to(self.phase());
        if to == self.phase() {
            // Already putting it down: the abort only marks it.
            self.epoch = self.epoch.saturating_add(1);
            self.confirmed.fill(false);
            return None;
        }
        let step = self
            .task
            .sequence()
            .iter()
            .position(|p| *p == to)
            .unwrap_or(self.step);
        self.enter(step);
        Some(self.phase())
    }

    fn enter(&mut self, step: usize) {
        self.step = step;
        self.epoch = self.epoch.saturating_add(1);
        self.confirmed.fill(false);
    }
}

/// A member's side: the newest announcement it heard and whether its part of it is done.
#[derive(Clone, Debug, Default)]
pub struct PhaseMember {
    current: Option<Announce>,
    done: bool,
}

impl PhaseMember {
    /// A member that has heard nothing yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// An announcement from a plan; true when it moved the member to a new phase (only a
    /// newer epoch does; the part of the new phase is not done yet).
    pub fn on_announce(&mut self, a: Announce) -> bool {
        let newer = self.current.is_none_or(|c| a.epoch > c.epoch);
        if !newer {
            return false;
        }
        let moved = self.current.map(|c| c.phase) != Some(a.phase);
        // A new epoch of the same phase (a new leader, or an abort's mark) keeps the part done.
        if moved {
            self.done = false;
        }
        self.current = Some(a);
        moved
    }

    /// The phase the member is in (none before the first announcement).
    pub fn phase(&self) -> Option<Phase> {
        self.current.map(|c| c.phase)
    }

    /// The newest announcement heard.
    pub fn announced(&self) -> Option<Announce> {
        self.current
    }

    /// The member's part of its phase is done.
    pub fn finish(&mut self) {
        self.done = self.current.is_some();
    }

    /// Whether its part of its phase is done.
    pub fn is_done(&self) -> bool {
        self.done
    }

    /// What to put in the next status: the confirmation of the phase it is in, once done.
    pub fn confirm(&self) -> Option<Confirm> {
        match (self.done, self.current) {
            (true, Some(a)) => Some(Confirm {
                phase: a.phase,
                epoch: a.epoch,
            }),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_leader_moves_on_only_when_every_member_confirmed_this_phase_and_epoch() {
        let mut l = PhaseLeader::new(TaskKind::Carry, vec![1, 2, 3]);
        let a = l.announce();
        assert_eq!((a.phase, a.epoch), (Phase::Gather, 1));
        let c = Confirm {
            phase: Phase::Gather,
            epoch: 1,
        };
        l.on_confirm(1, c);
        l.on_confirm(2, c);
        assert_eq!(l.advance(), None);
        // Wrong epoch, wrong phase, a stranger: nothing.
        l.on_confirm(3, Confirm { epoch: 0, ..c });
        l.on_confirm(
            3,
            Confirm {
                phase: Phase::Grasp,
                ..c
            },
        );
        l.on_confirm(9, c);
        assert_eq!(l.advance(), None);
        l.on_confirm(3, c);
        assert_eq!(l.advance(), Some(Phase::Approach));
        assert_eq!(l.announce().epoch, 2);
        // The old confirmations do not count for the new phase.
        assert_eq!(l.advance(), None);
    }

    #[test]
    fn an_abort_in_every_phase_ends_with_the_object_put_down_and_released() {
        use Phase::*;
        for (task, from, to) in [
            (TaskKind::Carry, Gather, Some(Retreat)),
            (TaskKind::Carry, Approach, Some(Retreat)),
            (TaskKind::Carry, Grasp, Some(Release)),
            (TaskKind::Carry, Lift, Some(Lower)),
            (TaskKind::Carry, Carry, Some(Lower)),
            (TaskKind::Carry, Lower, None),
            (TaskKind::Carry, Release, None),
            (TaskKind::Carry, Retreat, None),
            (TaskKind::March, Gather, Some(Disperse)),
            (TaskKind::March, March, Some(Disperse)),
            (TaskKind::March, Disperse, None),
        ] {
            let mut l = PhaseLeader::new(task, vec![1, 2]);
            while l.phase() != from {
                let a = l.announce();
                for m in [1, 2] {
                    l.on_confirm(
                        m,
                        Confirm {
                            phase: a.phase,
                            epoch: a.epoch,
                        },
                    );
                }
                l.advance().expect("moves on");
            }
            let before = l.announce().epoch;
            assert_eq!(l.abort(), to, "{task:?} {from:?}");
            assert!(l.announce().aborting && l.announce().epoch > before);
            assert_eq!(l.abort(), None, "an abort is once");
            // The rest of the way: every phase of the tail, in order, to Done.
            let mut seen = vec![l.phase()];
            while l.phase() != Done {
                let a = l.announce();
                for m in [1, 2] {
                    l.on_confirm(
                        m,
                        Confirm {
                            phase: a.phase,
                            epoch: a.epoch,
                        },
                    );
                }
                seen.push(l.advance().expect("moves on"));
            }
            let tail: &[Phase] = match task {
                TaskKind::Carry if from == Gather || from == Approach => &[Retreat, Done],
                TaskKind::Carry if from == Grasp => &[Release, Retreat, Done],
                TaskKind::Carry if from == Lift || from == Carry => {
                    &[Lower, Release, Retreat, Done]
                }
                TaskKind::Carry if from == Lower => &[Lower, Release, Retreat, Done],
                TaskKind::Carry if from == Release => &[Release, Retreat, Done],
                TaskKind::Carry => &[Retreat, Done],
                TaskKind::March => &[Disperse, Done],
            };
            assert_eq!(seen, tail, "{task:?} {from:?}");
        }
    }

    #[test]
    fn a_member_takes_only_newer_epochs_and_keeps_its_part_across_a_new_leaders_epoch() {
        let mut m = PhaseMember::new();
        assert_eq!(m.confirm(), None);
        let a = |phase, epoch| Announce {
            phase,
            epoch,
            aborting: false,
        };
        assert!(m.on_announce(a(Phase::Grasp, 3)));
        m.finish();
        assert_eq!(
            m.confirm(),
            Some(Confirm {
                phase: Phase::Grasp,
                epoch: 3
            })
        );
        // A late copy of an older announcement moves nobody back.
        assert!(!m.on_announce(a(Phase::Approach, 2)));
        assert_eq!(m.phase(), Some(Phase::Grasp));
        // A new leader's epoch of the same phase: still done, confirmed under the new epoch.
        assert!(!m.on_announce(a(Phase::Grasp, 4)));
        assert_eq!(m.confirm().map(|c| c.epoch), Some(4));
        // The next phase: not done yet.
        assert!(m.on_announce(a(Phase::Lift, 5)));
        assert_eq!(m.confirm(), None);
    }
}
