//! The team bus's steady traffic, as a model of what [`crate::core::RobotCore::poll_bus`]
//! sends while a task runs: the leader's Plan and Status go to every other member at the bus
//! rate (unicast fan-out: a broadcast is one datagram per peer), each follower's Status goes
//! to the leader only, and the leader repeats one of the task's Task parts, in turn, every
//! [`TASK_REPEAT_S`].
//! A follower's rates therefore do not depend on the team's size; only the leader's grow
//! with it (linearly). Events (a Stop, a handover, a Join) are short bursts on top and are
//! left out.
//!
//! It states the cost of a team of N before it runs (a scenario's datagram budget is checked
//! against it) and is checked against the datagrams `palanquin sim` counts.

use crate::core::TASK_REPEAT_S;

/// Datagrams per second of one member, by role.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rates {
    /// Sent, datagrams/s.
    pub sent: f64,
    /// Received, datagrams/s.
    pub received: f64,
}

impl Rates {
    /// Sent and received.
    pub fn total(&self) -> f64 {
        self.sent + self.received
    }
}

/// The steady traffic of a team.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Traffic {
    /// Members.
    pub members: usize,
    /// The leader's.
    pub leader: Rates,
    /// Each follower's.
    pub follower: Rates,
}

impl Traffic {
    /// The traffic of `members` at `bus_rate_hz`.
    pub fn steady(members: usize, bus_rate_hz: f64) -> Self {
        let peers = members.saturating_sub(1) as f64;
        let task = 1.0 / TASK_REPEAT_S;
        Traffic {
            members,
            // Its Status and Plan to every peer, the Task parts to every peer; a Status from
            // every peer.
            leader: Rates {
                sent: (2.0 * bus_rate_hz + task) * peers,
                received: bus_rate_hz * peers,
            },
            // Its Status to the leader; the leader's Plan, Status and Task parts.
            follower: Rates {
                sent: if peers > 0.0 { bus_rate_hz } else { 0.0 },
                received: if peers > 0.0 {
                    2.0 * bus_rate_hz + task
                } else {
                    0.0
                },
            },
        }
    }

    /// The whole team's datagrams per second (each counted once, as sent).
    pub fn total(&self) -> f64 {
        self.leader.sent + self.follower.sent * self.members.saturating_sub(1) as f64
    }

    /// The busiest member's sent plus received datagrams per second.
    pub fn busiest(&self) -> f64 {
        if self.members <= 1 {
            return 0.0;
        }
        self.leader.total().max(self.follower.total())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_members_at_50_hz() {
        let t = Traffic::steady(2, 50.0);
        assert_eq!(t.leader.sent, 101.0);
        assert_eq!(t.leader.received, 50.0);
        assert_eq!(t.follower.sent, 50.0);
        assert_eq!(t.follower.received, 101.0);
        assert_eq!(t.total(), 151.0);
        // A follower's rates are the same in a team of 64.
        let big = Traffic::steady(64, 50.0);
        assert_eq!(big.follower, t.follower);
        assert_eq!(big.leader.received, 50.0 * 63.0);
        // Sent and received balance over the team.
        for n in [2, 3, 8, 64] {
            let t = Traffic::steady(n, 50.0);
            let received = t.leader.received + t.follower.received * (n - 1) as f64;
            assert!((received - t.total()).abs() < 1e-9, "n {n}");
        }
    }
}
