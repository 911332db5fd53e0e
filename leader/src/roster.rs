//! The roster: who takes part in the next task. The leader is the authority (DESIGN.md); it
//! forms the next roster between tasks from the current one, the Joins and Leaves it heard,
//! and the places the next task has. A pure function, so every rule is tested here.

/// The next task's roster and how it differs from the current one.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RosterChange {
    /// Members of the next task, in the order of its places.
    pub members: Vec<u16>,
    /// Members of the next task that were not in the current one.
    pub joined: Vec<u16>,
    /// Members of the current task that are not in the next one.
    pub left: Vec<u16>,
    /// Robots that asked to take part (stayed without a Leave, or asked to join) but have no
    /// place in the next task: the current roster's order, then the Joins'.
    pub no_place: Vec<u16>,
    /// Who leads the next task: its mission's initial leader if that robot takes part, else
    /// the current leader.
    pub leader: u16,
}

/// The roster of the next task, formed by leader `me`: every place of `places` (the next
/// task's member ids, in order) is taken by the robot that holds it if that robot is `me`, is
/// in the `current` roster without a Leave in `leaves`, or asked to join (`joins`).
pub fn next_roster(
    me: u16,
    current: &[u16],
    places: &[u16],
    joins: &[u16],
    leaves: &[u16],
    initial_leader: u16,
) -> RosterChange {
    let members: Vec<u16> = places
        .iter()
        .copied()
        .filter(|id| {
            *id == me || (current.contains(id) && !leaves.contains(id)) || joins.contains(id)
        })
        .collect();
    let asked = current
        .iter()
        .copied()
        .filter(|id| !leaves.contains(id))
        .chain(joins.iter().copied());
    RosterChange {
        no_place: asked.filter(|id| !members.contains(id)).collect(),
        joined: members
            .iter()
            .copied()
            .filter(|id| !current.contains(id))
            .collect(),
        left: current
            .iter()
            .copied()
            .filter(|id| !members.contains(id))
            .collect(),
        leader: if members.contains(&initial_leader) {
            initial_leader
        } else {
            me
        },
        members,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_join_takes_its_place_and_a_leave_gives_it_up() {
        let c = next_roster(1, &[1, 2], &[1, 2, 3], &[3], &[2], 1);
        assert_eq!(c.members, vec![1, 3]);
        assert_eq!(c.joined, vec![3]);
        assert_eq!(c.left, vec![2]);
        assert!(c.no_place.is_empty());
        assert_eq!(c.leader, 1);
    }

    #[test]
    fn a_robot_without_a_place_is_named_and_stays_out() {
        // 2 stays without a Leave and 4 asks to join, but the next task has places for 1 and
        // 3 only; 3 is in no roster and did not ask.
        let c = next_roster(1, &[1, 2], &[1, 3], &[4], &[], 1);
        assert_eq!(c.members, vec![1]);
        assert_eq!(c.no_place, vec![2, 4]);
        assert_eq!(c.left, vec![2]);
        assert!(c.joined.is_empty());
    }

    #[test]
    fn the_next_task_is_led_by_its_initial_leader_only_if_it_takes_part() {
        assert_eq!(next_roster(1, &[1, 2], &[1, 2], &[], &[], 2).leader, 2);
        assert_eq!(next_roster(1, &[1, 2], &[1, 2], &[], &[2], 2).leader, 1);
    }

    #[test]
    fn the_leader_keeps_its_own_place_and_places_keep_their_order() {
        let c = next_roster(5, &[2, 5], &[3, 5, 2], &[3], &[5], 5);
        assert_eq!(
            c.members,
            vec![3, 5, 2],
            "a Leave of the leader's own does not count"
        );
    }
}
