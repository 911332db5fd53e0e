//! The leader's side of a handover (paper, experiment 3): what a request means, how a grant is
//! kept, and when a temporary leader hands the lead back.
//!
//! - A follower's request carries only the obstacle's centre; the leader takes it as a circle
//!   of [`REQUESTED_OBSTACLE_RADIUS_M`].
//! - A [`Grant`] names exactly one robot for one new epoch; it is re-sent every
//!   `grant_retry_ns` until the new epoch is heard, and never to another robot for that epoch.
//! - A robot that took the lead for an obstacle hands it back once the obstacle is behind the
//!   whole footprint by the planner's clearance plus [`HAND_BACK_MARGIN_M`]
//!   ([`obstacle_behind`]).

use crate::route::FootCircle;
use palanquin_formation::obstacle::Obstacle;
use palanquin_formation::pose::Pose2;

/// The radius the leader assumes for a requested obstacle, m (ours: the request carries only
/// its centre; 0.3 m covers the testbed's posts, 0.25 m in experiment 3, with a margin).
pub const REQUESTED_OBSTACLE_RADIUS_M: f64 = 0.3;
/// How far behind the footprint's tail, beyond the planner's clearance, an obstacle must be
/// before the lead goes back, m (ours: the follower's stopping distance at the testbed's
/// speeds, so the old leader's replan does not swing back into it).
pub const HAND_BACK_MARGIN_M: f64 = 0.3;

/// The obstacle a handover request at `center` (plan frame) stands for.
pub fn requested_obstacle(center: [f64; 2]) -> Obstacle {
    Obstacle::Circle {
        center,
        radius: REQUESTED_OBSTACLE_RADIUS_M,
    }
}

/// A grant of the lead of `epoch` to `to`, last sent at `sent_ns`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Grant {
    /// The grantee.
    pub to: u16,
    /// The epoch it leads.
    pub epoch: u32,
    /// When the grant was last sent, ns.
    pub sent_ns: u64,
}

impl Grant {
    /// Whether the grant, unconfirmed at `now`, is due to be sent again (the same grantee and
    /// epoch).
    pub fn retry_due(&self, now: u64, retry_ns: u64) -> bool {
        now.saturating_sub(self.sent_ns) > retry_ns
    }
}

/// Whether `obstacle` is behind every footprint circle of the formation at `frame` (along its
/// heading) by `clearance` plus [`HAND_BACK_MARGIN_M`].
pub fn obstacle_behind(
    frame: &Pose2,
    obstacle: &Obstacle,
    footprint: &[FootCircle],
    clearance: f64,
) -> bool {
    let c = match *obstacle {
        Obstacle::Circle { center, .. } | Obstacle::Box { center, .. } => center,
    };
    let rel = frame.inverse().transform_point(c);
    let tail = footprint
        .iter()
        .map(|f| f.center[0] - f.radius)
        .fold(f64::INFINITY, f64::min);
    rel[0] < tail - clearance - HAND_BACK_MARGIN_M
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_grant_is_resent_only_after_the_retry_time() {
        let g = Grant {
            to: 2,
            epoch: 3,
            sent_ns: 1_000,
        };
        assert!(!g.retry_due(1_000 + 500, 500));
        assert!(g.retry_due(1_000 + 501, 500));
        assert!(
            !g.retry_due(0, 500),
            "a clock behind the send time is not late"
        );
    }

    #[test]
    fn the_lead_goes_back_once_the_obstacle_is_behind_the_tail_with_margin() {
        let footprint = [
            FootCircle {
                center: [0.0, 0.0],
                radius: 0.35,
            },
            FootCircle {
                center: [1.3, 0.0],
                radius: 0.35,
            },
        ];
        let post = requested_obstacle([5.0, 0.1]);
        let clearance = 0.2;
        // The tail is at x - 0.35; the obstacle must be behind it by 0.2 + 0.3.
        let at = |x: f64| Pose2::new(x, 0.0, 0.0);
        assert!(!obstacle_behind(&at(5.0), &post, &footprint, clearance));
        assert!(!obstacle_behind(&at(5.84), &post, &footprint, clearance));
        assert!(obstacle_behind(&at(5.86), &post, &footprint, clearance));
        // Heading matters: facing back, the same obstacle is ahead.
        let back = Pose2::new(5.86, 0.0, std::f64::consts::PI);
        assert!(!obstacle_behind(&back, &post, &footprint, clearance));
    }
}
