//! The formation planner: the leader's trajectory over the whole task.
//!
//! The trajectory is a chain of segments on the leader's clock. The first is either a profile
//! planned from rest or a plan received from the previous leader (after a handover). Every
//! replan splices a new profile onto the chain at `now + splice_lead`, starting from the chain's
//! state there (pose, speed and curvature), so pose and velocity are continuous across replans
//! and across a change of leader: followers never see a jump.
//!
//! Routes avoid the obstacles the planner knows: [`crate::route::route`] on a grid inflated by
//! the formation's half width, then the rounded path is checked with the whole footprint swept
//! along it; if it comes closer than `clearance`, the inflation grows and the planner retries.

use crate::path::{Path, PathError, TurnSpec};
use crate::profile::{Limits, Profile, ProfileError};
use crate::route::{FootCircle, RouteError, route, swept_clearance};
use palanquin_formation::obstacle::Obstacle;
use palanquin_formation::pose::Pose2;
use palanquin_formation::trajectory::{Coverage, Sample, State, Trajectory};
use thiserror::Error;

/// Planner parameters (in a daemon's file as they are here).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerConfig {
    /// Corner rounding (the preferred turn).
    pub turn: TurnSpec,
    /// Tightest turn radius the team can take, m. When waypoints are too close for the
    /// preferred turn (a detour around an obstacle found late), the planner tightens turns
    /// step by step down to this radius; the speed profile slows the team accordingly.
    pub min_radius: f64,
    /// Speed limits of the frame and of every member.
    pub limits: Limits,
    /// The formation's footprint in its frame (members and object), for clearance checks.
    pub footprint: Vec<FootCircle>,
    /// Required clearance between the footprint and any obstacle, m.
    pub clearance: f64,
    /// Time between the decision to replan and the splice point, ns: the new plan must reach
    /// followers before they need it.
    pub splice_lead_ns: u64,
    /// Spacing of plan samples, ns.
    pub spacing_ns: u64,
    /// Samples per published horizon.
    pub samples: usize,
}

/// Why a plan could not be made.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum PlanError {
    /// The route search failed.
    #[error("route: {0}")]
    Route(#[from] RouteError),
    /// The geometric path failed.
    #[error("path: {0}")]
    Path(#[from] PathError),
    /// The speed profile failed.
    #[error("profile: {0}")]
    Profile(#[from] ProfileError),
    /// No route keeps the footprint clear, even inflated.
    #[error("no path keeps {needed:.2} m of clearance (best {best:.2} m)")]
    Clearance {
        /// Required clearance, m.
        needed: f64,
        /// Best found, m.
        best: f64,
    },
    /// There is no trajectory to continue from.
    #[error("nothing to replan from: start a task first")]
    NotStarted,
}

#[derive(Clone, Debug, PartialEq)]
enum Segment {
    Planned { t_begin_ns: u64, profile: Profile },
    Received(Trajectory),
}

impl Segment {
    fn t_begin_ns(&self) -> u64 {
        match self {
            Segment::Planned { t_begin_ns, .. } => *t_begin_ns,
            Segment::Received(t) => t.t0_ns,
        }
    }

    fn state_at(&self, t_ns: u64) -> State {
        match self {
            Segment::Planned {
                t_begin_ns,
                profile,
            } => profile.state_at(t_ns.saturating_sub(*t_begin_ns) as f64 * 1e-9),
            Segment::Received(tr) => match tr.at(t_ns) {
                // Past a received horizon the frame has been told nothing more: hold still.
                Some((s, Coverage::After)) => State {
                    vel: [0.0; 2],
                    omega: 0.0,
                    acc: [0.0; 2],
                    alpha: 0.0,
                    ..s
                },
                Some((s, _)) => s,
                None => State::default(),
            },
        }
    }

    fn t_end_ns(&self) -> u64 {
        match self {
            Segment::Planned {
                t_begin_ns,
                profile,
            } => t_begin_ns + (profile.duration() * 1e9) as u64,
            Segment::Received(t) => t.t_end_ns(),
        }
    }
}

/// The leader's trajectory for the task.
#[derive(Clone, Debug, PartialEq)]
pub struct FormationPlanner {
    config: PlannerConfig,
    segments: Vec<Segment>,
    plan_id: u32,
    /// The last horizon, valid while `(t0, plan_id)` is unchanged: a horizon only changes on
    /// the sample grid or with a replan, and is asked for at every control and bus tick.
    cache: Option<(u64, u32, Trajectory)>,
}

impl FormationPlanner {
    /// A planner with no trajectory yet.
    pub fn new(config: PlannerConfig) -> Self {
        FormationPlanner {
            config,
            segments: Vec::new(),
            plan_id: 0,
            cache: None,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &PlannerConfig {
        &self.config
    }

    /// Id of the current plan (changes with every replan).
    pub fn plan_id(&self) -> u32 {
        self.plan_id
    }

    /// Starts the task from rest at `start` at time `now_ns`, toward `waypoints` (the goal last),
    /// around `obstacles`.
    pub fn start(
        &mut self,
        now_ns: u64,
        start: Pose2,
        waypoints: &[[f64; 2]],
        obstacles: &[Obstacle],
    ) -> Result<(), PlanError> {
        let profile = self.plan_profile(start, 0.0, 0.0, waypoints, obstacles)?;
        self.segments = vec![Segment::Planned {
            t_begin_ns: now_ns,
            profile,
        }];
        self.plan_id = self.plan_id.wrapping_add(1);
        self.cache = None;
        Ok(())
    }

    /// Takes over a trajectory received from the previous leader (times already on this
    /// robot's clock); it is followed unchanged until the next replan.
    pub fn adopt(&mut self, received: Trajectory, plan_id: u32) {
        self.segments = vec![Segment::Received(received)];
        self.plan_id = plan_id.wrapping_add(1);
        self.cache = None;
    }

    /// Replans from the state at `now + splice_lead` toward `waypoints` around `obstacles`.
    pub fn replan(
        &mut self,
        now_ns: u64,
        waypoints: &[[f64; 2]],
        obstacles: &[Obstacle],
    ) -> Result<(), PlanError> {
        if self.segments.is_empty() {
            return Err(PlanError::NotStarted);
        }
        let t_splice = now_ns + self.config.splice_lead_ns;
        let s = self.state_at(t_splice);
        let speed = s.vel[0].hypot(s.vel[1]);
        let kappa = if speed > 1e-3 { s.omega / speed } else { 0.0 };
        let profile = self.plan_profile(s.pose, kappa, speed, waypoints, obstacles)?;
        self.segments.retain(|seg| seg.t_begin_ns() < t_splice);
        self.segments.push(Segment::Planned {
            t_begin_ns: t_splice,
            profile,
        });
        self.plan_id = self.plan_id.wrapping_add(1);
        self.cache = None;
        Ok(())
    }

    fn plan_profile(
        &self,
        start: Pose2,
        kappa: f64,
        speed: f64,
        waypoints: &[[f64; 2]],
        obstacles: &[Obstacle],
    ) -> Result<Profile, PlanError> {
        let c = &self.config;
        let half_width = c
            .footprint
            .iter()
            .map(|f| f.center[1].abs() + f.radius)
            .fold(0.0, f64::max);
        let mut inflation = half_width + c.clearance;
        let mut best = f64::NEG_INFINITY;
        for _ in 0..6 {
            // Route leg by leg so that the user's waypoints are kept.
            let mut pts = Vec::new();
            let mut from = [start.x, start.y];
            for w in waypoints {
                pts.extend(route(
                    from,
                    *w,
                    obstacles,
                    inflation,
                    2.0 * (c.turn.radius + c.turn.clothoid_length),
                )?);
                from = *w;
            }
            let path = self.path_with_tightening(start, kappa, &pts)?;
            let clear = swept_clearance(&path, &c.footprint, obstacles);
            if clear >= c.clearance {
                return Ok(Profile::new(path, &c.limits, speed)?);
            }
            best = best.max(clear);
            inflation += (c.clearance - clear).max(0.1);
        }
        Err(PlanError::Clearance {
            needed: c.clearance,
            best,
        })
    }

    /// A path through `pts` with the preferred turn, or tighter turns (radius and clothoid
    /// scaled together by 0.8 per try) down to `min_radius` when legs are too short.
    fn path_with_tightening(
        &self,
        start: Pose2,
        kappa: f64,
        pts: &[[f64; 2]],
    ) -> Result<Path, PlanError> {
        let mut turn = self.config.turn;
        loop {
            match Path::through(start, kappa, pts, &turn) {
                Err(PathError::LegTooShort { .. })
                    if turn.radius * 0.8 >= self.config.min_radius =>
                {
                    turn = TurnSpec {
                        radius: turn.radius * 0.8,
                        clothoid_length: turn.clothoid_length * 0.8,
                    };
                }
                other => return Ok(other?),
            }
        }
    }

    /// The formation frame's planned state at `t_ns`.
    pub fn state_at(&self, t_ns: u64) -> State {
        match self
            .segments
            .iter()
            .rev()
            .find(|s| s.t_begin_ns() <= t_ns)
            .or(self.segments.first())
        {
            Some(seg) => seg.state_at(t_ns),
            None => State::default(),
        }
    }

    /// True once the last segment has ended at rest.
    pub fn finished(&self, now_ns: u64) -> bool {
        self.segments.last().is_some_and(|s| now_ns >= s.t_end_ns())
    }

    /// Time at which the current trajectory ends, ns.
    pub fn t_end_ns(&self) -> Option<u64> {
        self.segments.last().map(Segment::t_end_ns)
    }

    /// The horizon to publish at `now_ns`: samples on the spacing grid from the last grid point
    /// at or before `now_ns`.
    pub fn horizon(&mut self, now_ns: u64) -> Trajectory {
        let dt = self.config.spacing_ns.max(1);
        let t0 = now_ns - now_ns % dt;
        if let Some((t, id, h)) = &self.cache
            && *t == t0
            && *id == self.plan_id
        {
            return h.clone();
        }
        let h = self.compute_horizon(t0, dt);
        self.cache = Some((t0, self.plan_id, h.clone()));
        h
    }

    fn compute_horizon(&self, t0: u64, dt: u64) -> Trajectory {
        let samples = (0..self.config.samples.max(1))
            .map(|k| {
                let s = self.state_at(t0 + k as u64 * dt);
                Sample {
                    pose: s.pose,
                    vel: s.vel,
                    omega: s.omega,
                }
            })
            .collect();
        Trajectory {
            t0_ns: t0,
            dt_ns: dt,
            samples,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::profile::MemberLimits;

    fn config() -> PlannerConfig {
        PlannerConfig {
            turn: TurnSpec {
                radius: 1.5,
                clothoid_length: 0.5,
            },
            min_radius: 0.6,
            limits: Limits {
                v_max: 0.3,
                a_max: 0.3,
                d_max: 0.3,
                alpha_max: 0.8,
                members: vec![MemberLimits {
                    point: [-1.3, 0.0],
                    v_max: 0.5,
                    a_max: 0.5,
                    a_lat_max: 0.5,
                    omega_max: 0.8,
                }],
            },
            footprint: vec![
                FootCircle {
                    center: [0.0, 0.0],
                    radius: 0.35,
                },
                FootCircle {
                    center: [-1.3, 0.0],
                    radius: 0.4,
                },
            ],
            clearance: 0.2,
            splice_lead_ns: 300_000_000,
            spacing_ns: 100_000_000,
            samples: 21,
        }
    }

    const S: u64 = 1_000_000_000;

    fn assert_continuous(p: &FormationPlanner, from: u64, to: u64) {
        let step = 1_000_000;
        let mut prev = p.state_at(from);
        let mut t = from + step;
        while t < to {
            let s = p.state_at(t);
            let dpos = s.pose.distance(&prev.pose);
            assert!(dpos < 0.3 * 1e-3 * 1.5 + 1e-6, "pose jump {dpos} at {t}");
            let dv = (s.vel[0] - prev.vel[0]).hypot(s.vel[1] - prev.vel[1]);
            assert!(dv < 2e-3, "velocity jump {dv} at {t}");
            prev = s;
            t += step;
        }
    }

    #[test]
    fn replanning_keeps_pose_and_velocity_continuous() {
        let mut p = FormationPlanner::new(config());
        p.start(10 * S, Pose2::default(), &[[8.0, 0.0]], &[])
            .unwrap();
        let id = p.plan_id();
        p.replan(14 * S, &[[6.0, 0.0], [6.0, 5.0]], &[]).unwrap();
        assert_ne!(p.plan_id(), id);
        assert_continuous(&p, 10 * S, 40 * S);
        let end = p.state_at(p.t_end_ns().unwrap() + S);
        assert!(
            (end.pose.x - 6.0).abs() < 0.01 && (end.pose.y - 5.0).abs() < 0.01,
            "{:?}",
            end.pose
        );
        assert!(p.finished(p.t_end_ns().unwrap()));
    }

    #[test]
    fn an_adopted_plan_is_continued_without_a_jump() {
        let mut old = FormationPlanner::new(config());
        old.start(0, Pose2::default(), &[[8.0, 0.0]], &[]).unwrap();
        let received = old.horizon(5 * S + 37_000_000);
        let mut new = FormationPlanner::new(config());
        new.adopt(received, old.plan_id());
        new.replan(5 * S + 40_000_000, &[[5.0, 0.0], [5.0, 4.0]], &[])
            .unwrap();
        assert_continuous(&new, 5 * S + 40_000_000, 30 * S);
    }

    #[test]
    fn the_route_avoids_a_known_obstacle_with_the_whole_footprint() {
        let obs = [Obstacle::Circle {
            center: [4.0, 0.0],
            radius: 0.3,
        }];
        let mut p = FormationPlanner::new(config());
        p.start(0, Pose2::default(), &[[8.0, 0.0]], &obs).unwrap();
        let mut t = 0;
        let end = p.t_end_ns().unwrap();
        while t <= end {
            let s = p.state_at(t);
            for f in &config().footprint {
                let q = s.pose.transform_point(f.center);
                let c = palanquin_formation::obstacle::clearance(&obs, q) - f.radius;
                assert!(c >= 0.19, "clearance {c} at {t}");
            }
            t += 50_000_000;
        }
    }

    #[test]
    fn close_waypoints_get_tighter_turns_down_to_the_minimum() {
        let mut p = FormationPlanner::new(config());
        // A 2 m jog: two 90-degree corners 2 m apart cannot take 1.5 m turns, but 0.8 m ones.
        p.start(
            0,
            Pose2::default(),
            &[[3.0, 0.0], [3.0, 2.0], [6.0, 2.0]],
            &[],
        )
        .unwrap();
        let end = p.state_at(p.t_end_ns().unwrap());
        assert!((end.pose.x - 6.0).abs() < 0.01 && (end.pose.y - 2.0).abs() < 0.01);
        let mut tight = config();
        tight.min_radius = 1.4;
        let mut q = FormationPlanner::new(tight);
        assert!(matches!(
            q.start(
                0,
                Pose2::default(),
                &[[3.0, 0.0], [3.0, 2.0], [6.0, 2.0]],
                &[]
            ),
            Err(PlanError::Path(PathError::LegTooShort { .. }))
        ));
    }

    #[test]
    fn a_horizon_is_on_the_grid_and_long_enough() {
        let mut p = FormationPlanner::new(config());
        p.start(0, Pose2::default(), &[[8.0, 0.0]], &[]).unwrap();
        let h = p.horizon(1_234_567_890);
        assert_eq!(h.t0_ns, 1_200_000_000);
        assert_eq!(h.samples.len(), 21);
        assert!(
            h.t_end_ns() - 1_234_567_890 > S / 2,
            "horizon must cover 0.5 s of loss"
        );
        assert!(p.replan(0, &[], &[]).is_err());
        let mut fresh = FormationPlanner::new(config());
        assert_eq!(
            fresh.replan(0, &[[1.0, 0.0]], &[]),
            Err(PlanError::NotStarted)
        );
    }
}
