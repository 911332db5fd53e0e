//! The phase machine under loss, repetition, reordering and handovers (property test): a team
//! of 2 to 6 whose announcements and confirmations are delivered in any order, any number of
//! times or never, whose lead passes at random instants in any phase and which aborts at a
//! random instant or not at all. Asserted at every event: no member lifts before every grasp holds, no member
//! releases while another still lifts or carries; and once the network delivers again, the
//! task ends (every member in `Done`), through the abort's tail when it aborted.

use palanquin_leader::phases::{Announce, Confirm, Phase, PhaseLeader, PhaseMember, TaskKind};
use proptest::prelude::*;

#[derive(Clone, Debug)]
enum Event {
    /// Deliver to a member an announcement: the newest (`None`) or one from the history.
    Announce(usize, Option<usize>),
    /// Deliver to the leader a member's confirmation: its newest or one from the history.
    Confirm(usize, Option<usize>),
    /// A member's part of its phase is done.
    Finish(usize),
    /// The leader moves on if it can.
    Advance,
    /// The lead passes to a member.
    Handover(usize),
    /// The task aborts.
    Abort,
}

fn event(n: usize) -> impl Strategy<Value = Event> {
    prop_oneof![
        4 => (0..n, proptest::option::weighted(0.7, 0..64usize)).prop_map(|(m, h)| Event::Announce(m, h)),
        4 => (0..n, proptest::option::weighted(0.7, 0..64usize)).prop_map(|(m, h)| Event::Confirm(m, h)),
        3 => (0..n).prop_map(Event::Finish),
        2 => Just(Event::Advance),
        1 => (0..n).prop_map(Event::Handover),
    ]
}

struct Team {
    task: TaskKind,
    ids: Vec<u16>,
    leader: PhaseLeader,
    members: Vec<PhaseMember>,
    announced: Vec<Announce>,
    confirmed: Vec<Vec<Confirm>>,
    /// Whether each member finished its grasp (a grasp that holds).
    grasped: Vec<bool>,
    aborted: bool,
}

impl Team {
    fn new(task: TaskKind, n: usize) -> Self {
        let ids: Vec<u16> = (1..=n as u16).collect();
        let leader = PhaseLeader::new(task, ids.clone());
        let first = leader.announce();
        Team {
            task,
            ids,
            leader,
            members: vec![PhaseMember::new(); n],
            announced: vec![first],
            confirmed: vec![Vec::new(); n],
            grasped: vec![false; n],
            aborted: false,
        }
    }

    fn publish(&mut self) {
        let a = self.leader.announce();
        if self.announced.last() != Some(&a) {
            self.announced.push(a);
        }
    }

    fn apply(&mut self, e: &Event) {
        match *e {
            Event::Announce(m, h) => {
                let a = match h {
                    Some(k) => self.announced[k % self.announced.len()],
                    None => *self.announced.last().unwrap(),
                };
                let before = self.members[m].announced().map(|a| a.epoch);
                self.members[m].on_announce(a);
                let after = self.members[m].announced().map(|a| a.epoch);
                assert!(
                    after >= before,
                    "member {m} went back: {before:?} -> {after:?}"
                );
            }
            Event::Confirm(m, h) => {
                let list = &self.confirmed[m];
                let c = match h {
                    Some(k) if !list.is_empty() => Some(list[k % list.len()]),
                    _ => self.members[m].confirm(),
                };
                if let Some(c) = c {
                    self.leader.on_confirm(self.ids[m], c);
                }
            }
            Event::Finish(m) => {
                if let Some(p) = self.members[m].phase() {
                    self.members[m].finish();
                    if p == Phase::Grasp {
                        self.grasped[m] = true;
                    }
                    if let Some(c) = self.members[m].confirm() {
                        self.confirmed[m].push(c);
                    }
                }
            }
            Event::Advance => {
                self.leader.advance();
            }
            Event::Handover(_) => {
                // The grant hands over the newest announcement; the old leader falls silent
                // (its copies still in flight stay in the history, older than what follows).
                let last = self.leader.announce();
                self.leader = PhaseLeader::resume(self.task, self.ids.clone(), last);
            }
            Event::Abort => {
                // An abort after the task ended changes nothing.
                self.leader.abort();
                self.aborted = self.leader.announce().aborting;
            }
        }
        self.publish();
    }

    fn check(&self) {
        let phases: Vec<Option<Phase>> = self.members.iter().map(PhaseMember::phase).collect();
        let any = |p: Phase| phases.contains(&Some(p));
        if any(Phase::Lift) {
            assert!(
                self.grasped.iter().all(|g| *g),
                "a member lifts before every grasp holds: {phases:?} {:?}",
                self.grasped
            );
        }
        if any(Phase::Release) || any(Phase::Retreat) {
            assert!(
                !any(Phase::Lift) && !any(Phase::Carry),
                "a member lets go while another holds weight: {phases:?}"
            );
        }
        // Without an abort (which may send a gathering team straight to disperse), nobody
        // disperses while another still gathers.
        if any(Phase::Disperse) && !self.aborted {
            assert!(!any(Phase::Gather), "{phases:?}");
        }
    }

    /// The network delivers everything, members do their part: rounds until `Done`.
    fn finish(&mut self) -> usize {
        for round in 0..64 {
            if self.members.iter().all(|m| m.phase() == Some(Phase::Done)) {
                return round;
            }
            let n = self.members.len();
            for m in 0..n {
                self.apply(&Event::Announce(m, None));
                self.apply(&Event::Finish(m));
                self.apply(&Event::Confirm(m, None));
                self.check();
            }
            self.apply(&Event::Advance);
            self.check();
        }
        panic!("the task never ended: {:?}", self.leader.announce());
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn no_member_lets_go_or_lifts_out_of_turn_and_every_task_ends(
        n in 2usize..=6,
        carry in any::<bool>(),
        events in proptest::collection::vec(event(6), 0..400),
        abort_at in proptest::option::of(0usize..400),
    ) {
        let task = if carry { TaskKind::Carry } else { TaskKind::March };
        let mut team = Team::new(task, n);
        for (k, e) in events.iter().enumerate() {
            if abort_at == Some(k) {
                team.apply(&Event::Abort);
                team.check();
            }
            let e = match e.clone() {
                Event::Announce(m, h) => Event::Announce(m % n, h),
                Event::Confirm(m, h) => Event::Confirm(m % n, h),
                Event::Finish(m) => Event::Finish(m % n),
                Event::Handover(m) => Event::Handover(m % n),
                other => other,
            };
            team.apply(&e);
            team.check();
        }
        team.finish();
        // The leader never went back: every phase it announced is at or after the one before
        // in the task's order (an abort only jumps ahead, to its tail).
        let seq = task.sequence();
        let mut last = 0usize;
        for a in &team.announced {
            let k = seq.iter().position(|p| *p == a.phase).expect("a phase of the task");
            prop_assert!(k >= last, "{:?}", team.announced);
            last = k;
        }
    }
}

#[test]
fn every_phase_is_reached_in_order_without_loss() {
    for task in [TaskKind::Carry, TaskKind::March] {
        let mut team = Team::new(task, 4);
        team.finish();
        let phases: Vec<Phase> = team.announced.iter().map(|a| a.phase).collect();
        assert_eq!(phases, task.sequence(), "{task:?}");
    }
}
