//! A task of any team size on the wire: [`split`] cuts its member list into [`Task`]
//! datagrams of at most [`MAX_MEMBERS`] members each (every one under 576 bytes), and a
//! [`TaskAssembler`] puts them together again whatever was lost, repeated or reordered.
//!
//! Every part carries the task id, the leader, the team's size, its own index and a
//! [`digest`] of the whole member list. Part `k` holds members `k M .. min((k + 1) M, size)`
//! (`M` = [`MAX_MEMBERS`]), so the part count follows from the size and a part's length is
//! checked on decoding (payload/valid.rs). The assembler keeps parts apart by (task id, size,
//! digest, leader): parts of two versions of a task never mix, and a whole task is returned
//! only when every part is there and its members hash to the digest.
//!
//! A member that only needs its own entry (the current task's formation and arm set point)
//! takes it from whichever part holds it; the whole list is for a later task's roster.

use crate::bounded::BoundedList;
use crate::message::{MAX_MEMBERS, MemberSpec, Task};

/// Parts of a task of `team_size` members.
pub const fn parts_of(team_size: usize) -> usize {
    if team_size == 0 {
        1
    } else {
        team_size.div_ceil(MAX_MEMBERS)
    }
}

/// Members part `part` of a task of `team_size` holds.
pub const fn part_len(team_size: usize, part: usize) -> usize {
    let start = part * MAX_MEMBERS;
    if start >= team_size {
        0
    } else if team_size - start < MAX_MEMBERS {
        team_size - start
    } else {
        MAX_MEMBERS
    }
}

/// FNV-1a (32 bit) over every field of every member, in order: the same list gives the same
/// digest on every machine (floats by their bits).
pub fn digest(members: &[MemberSpec]) -> u32 {
    let mut h: u32 = 0x811c_9dc5;
    let mut eat = |bytes: &[u8]| {
        for b in bytes {
            h ^= u32::from(*b);
            h = h.wrapping_mul(0x0100_0193);
        }
    };
    for m in members {
        eat(&m.member.to_le_bytes());
        eat(&[m.platform as u8, m.arm as u8, m.arm_mode as u8]);
        let f = m.formation;
        let (p, s) = (m.preload, m.force_setpoint);
        for v in [f.x, f.y, f.theta, p.fx, p.fy, p.mz, s.fx, s.fy, s.mz]
            .into_iter()
            .chain(m.stiffness.k.into_iter().flatten())
        {
            eat(&v.to_bits().to_le_bytes());
        }
    }
    h
}

/// A task's member list too long for the wire.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("a task of {0} members: the wire carries 1 to {max}", max = crate::ids::MAX_MEMBER_ID)]
pub struct TooManyMembers(pub usize);

/// The Task datagrams of a task: `parts_of(members.len())` of them, in part order.
pub fn split(
    task_id: u32,
    leader: u16,
    members: &[MemberSpec],
) -> Result<Vec<Task>, TooManyMembers> {
    let n = members.len();
    if n == 0 || n > usize::from(crate::ids::MAX_MEMBER_ID) {
        return Err(TooManyMembers(n));
    }
    let d = digest(members);
    Ok(members
        .chunks(MAX_MEMBERS)
        .enumerate()
        .map(|(k, chunk)| Task {
            task_id,
            leader,
            team_size: n as u16,
            part: k as u8,
            digest: d,
            members: BoundedList::from_slice(chunk).expect("a chunk holds at most MAX_MEMBERS"),
        })
        .collect())
}

/// A task put together from its parts.
#[derive(Clone, Debug, PartialEq)]
pub struct WholeTask {
    /// Task id.
    pub task_id: u32,
    /// The member that leads at its start.
    pub leader: u16,
    /// Every member, in the task's order.
    pub members: Vec<MemberSpec>,
}

/// How many tasks the assembler builds at once (a leader repeating the current task while a
/// later one is announced, and a version of either): the oldest is dropped beyond.
pub const ASSEMBLIES: usize = 4;

#[derive(Clone, Debug)]
struct Assembly {
    key: (u32, u16, u32, u16),
    parts: Vec<Option<BoundedList<MemberSpec, MAX_MEMBERS>>>,
    missing: usize,
    /// When it last got a new part (for eviction), in offers.
    touched: u64,
}

/// Reassembles [`Task`] parts (see the module docs).
#[derive(Clone, Debug, Default)]
pub struct TaskAssembler {
    open: Vec<Assembly>,
    offers: u64,
}

impl TaskAssembler {
    /// An empty assembler.
    pub fn new() -> Self {
        Self::default()
    }

    /// Takes one part; returns the whole task when this part completed it. A part already
    /// held is ignored; a complete task can be returned again by a later full set of parts.
    pub fn offer(&mut self, t: &Task) -> Option<WholeTask> {
        self.offers += 1;
        let size = usize::from(t.team_size);
        let parts = parts_of(size);
        let k = usize::from(t.part);
        // The decoder already refuses these; an assembler used on its own stays safe.
        if size == 0 || k >= parts || t.members.len() != part_len(size, k) {
            return None;
        }
        let key = (t.task_id, t.team_size, t.digest, t.leader);
        let i = match self.open.iter().position(|a| a.key == key) {
            Some(i) => i,
            None => {
                if self.open.len() >= ASSEMBLIES
                    && let Some(oldest) = (0..self.open.len()).min_by_key(|&i| self.open[i].touched)
                {
                    self.open.swap_remove(oldest);
                }
                self.open.push(Assembly {
                    key,
                    parts: vec![None; parts],
                    missing: parts,
                    touched: self.offers,
                });
                self.open.len() - 1
            }
        };
        let a = &mut self.open[i];
        if a.parts[k].is_some() {
            return None;
        }
        a.parts[k] = Some(t.members);
        a.missing -= 1;
        a.touched = self.offers;
        if a.missing > 0 {
            return None;
        }
        let a = self.open.swap_remove(i);
        let members: Vec<MemberSpec> = a
            .parts
            .iter()
            .flatten()
            .flat_map(|p| p.as_slice().iter().copied())
            .collect();
        (digest(&members) == t.digest).then_some(WholeTask {
            task_id: t.task_id,
            leader: t.leader,
            members,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::message::{ArmKind, ArmMode, PlatformKind, Pose2, Stiffness, Wrench};
    use proptest::prelude::*;

    fn member(id: u16) -> MemberSpec {
        MemberSpec {
            member: id,
            platform: if id.is_multiple_of(2) {
                PlatformKind::Diff
            } else {
                PlatformKind::Omni
            },
            arm: ArmKind::Active,
            formation: Pose2 {
                x: -0.5 * f32::from(id),
                y: 0.25 * f32::from(id % 3),
                theta: 0.0,
            },
            preload: Wrench {
                fx: 0.0,
                fy: 4.0,
                mz: 0.0,
            },
            arm_mode: ArmMode::Stiffness,
            stiffness: Stiffness::diagonal(100.0, 200.0, 30.0),
            force_setpoint: Wrench::default(),
        }
    }

    fn team(n: u16) -> Vec<MemberSpec> {
        (1..=n).map(member).collect()
    }

    #[test]
    fn parts_hold_six_members_and_the_last_the_rest() {
        for n in 1..=255usize {
            let parts = split(1, 1, &team(n as u16)).unwrap();
            assert_eq!(parts.len(), parts_of(n));
            for (k, p) in parts.iter().enumerate() {
                assert_eq!(p.members.len(), part_len(n, k), "n {n} part {k}");
                assert_eq!(usize::from(p.part), k);
            }
        }
        assert_eq!(parts_of(254), 43);
        assert!(split(1, 1, &[]).is_err());
        let too_many: Vec<MemberSpec> = (0..256).map(|i| member(i as u16)).collect();
        assert!(split(1, 1, &too_many).is_err());
    }

    #[test]
    fn digests_tell_lists_apart() {
        let a = team(64);
        let mut b = a.clone();
        b[40].formation.x += 0.001;
        assert_ne!(digest(&a), digest(&b));
        let mut c = a.clone();
        c.swap(3, 4);
        assert_ne!(digest(&a), digest(&c));
        assert_eq!(digest(&a), digest(&team(64)));
    }

    #[test]
    fn two_versions_of_a_task_never_mix() {
        let a = team(20);
        let mut b = a.clone();
        b[19].formation.y = 3.0;
        let pa = split(7, 1, &a).unwrap();
        let pb = split(7, 1, &b).unwrap();
        let mut asm = TaskAssembler::new();
        // Interleave: a's part 0, b's parts 1..3, then b's 0 completes b, a's 1..3 complete a.
        assert_eq!(asm.offer(&pa[0]), None);
        for p in &pb[1..] {
            assert_eq!(asm.offer(p), None);
        }
        assert_eq!(asm.offer(&pb[0]).unwrap().members, b);
        for p in &pa[1..pa.len() - 1] {
            assert_eq!(asm.offer(p), None);
        }
        assert_eq!(asm.offer(&pa[pa.len() - 1]).unwrap().members, a);
    }

    #[test]
    fn a_part_of_the_wrong_length_or_index_is_ignored() {
        let mut p = split(1, 1, &team(8)).unwrap();
        let mut asm = TaskAssembler::new();
        let mut bad = p[1];
        bad.part = 2;
        assert_eq!(asm.offer(&bad), None);
        p[0].members = BoundedList::from_slice(&team(5)).unwrap();
        assert_eq!(asm.offer(&p[0]), None);
        assert_eq!(
            asm.offer(&p[1]),
            None,
            "part 0 was refused, so not complete"
        );
    }

    proptest! {
        /// Whatever is lost, repeated and reordered, a complete set of parts gives exactly the
        /// task sent, and an incomplete one gives nothing.
        #[test]
        fn parts_reassemble_under_loss_repetition_and_reordering(
            n in 1u16..=254,
            order in proptest::collection::vec((0usize..64, any::<bool>()), 1..200),
        ) {
            let members = team(n);
            let parts = split(3, 2, &members).unwrap();
            let mut asm = TaskAssembler::new();
            let mut held = vec![false; parts.len()];
            for (i, keep) in order {
                let k = i % parts.len();
                if !keep {
                    continue; // lost
                }
                let got = asm.offer(&parts[k]);
                if !held[k] {
                    held[k] = true;
                    if held.iter().all(|h| *h) {
                        let whole = got.expect("the last missing part completes the task");
                        prop_assert_eq!(&whole.members, &members);
                        prop_assert_eq!((whole.task_id, whole.leader), (3, 2));
                        held = vec![false; parts.len()];
                        continue;
                    }
                }
                prop_assert!(got.is_none(), "complete only with every part");
            }
        }
    }
}
