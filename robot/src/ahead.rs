//! The drive schedule a DriveCmd carries ([`m::DriveCmd::ahead`]): the body twists this robot
//! plans along its path should it fall silent, through its ride-through and the team's stop to
//! rest ([`Follower::planned_drive`]), so that its motor controller drives the path the team
//! keeps rather than its last curvature.
//!
//! The schedule depends only on the held plan and the stop under way, so it is sampled once per
//! change of either (5 times a second with the default plan spacing, not every control tick)
//! on a grid in this robot's time, and each tick's command carries the samples from the one
//! at or before now.

use palanquin_follower::{Follower, Mode};
use palanquin_formation::drive::BodyTwist;
use palanquin_proto::bounded::BoundedList;
use palanquin_proto::message::{self as m, MAX_DRIVE_AHEAD};

/// The schedule part of a DriveCmd.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DriveAhead {
    /// Time of the first twist relative to the command, ns (within one spacing before it).
    pub t0_ns: i32,
    /// Spacing, ns (0 with no twists).
    pub dt_ns: u32,
    /// The planned twists.
    pub twists: BoundedList<m::Twist2, MAX_DRIVE_AHEAD>,
}

/// What a sampled schedule was sampled from: the plan and the stop under way.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Key {
    plan_id: Option<u32>,
    t0_ns: Option<u64>,
    mode: Mode,
    stop_start: Option<u64>,
}

/// The sampled schedule, refreshed when its key changes.
#[derive(Clone, Debug, Default)]
pub struct Ahead {
    key: Option<Key>,
    origin_ns: u64,
    dt_ns: u64,
    twists: Vec<BodyTwist>,
}

impl Ahead {
    /// The schedule for a command sent at `now` (this robot's clock).
    pub fn at(&mut self, now: u64, follower: &Follower) -> DriveAhead {
        let key = Key {
            plan_id: follower.plan_id(),
            t0_ns: follower.plan().map(|p| p.t0_ns),
            mode: follower.mode(),
            stop_start: follower.stop_start(),
        };
        if self.key != Some(key) || now < self.origin_ns {
            self.key = Some(key);
            self.sample(now, follower);
        }
        let mut out = DriveAhead::default();
        if self.twists.is_empty() {
            return out;
        }
        let j0 = ((now - self.origin_ns) / self.dt_ns) as usize;
        if j0 >= self.twists.len() {
            return out;
        }
        out.t0_ns = -((now - self.origin_ns - j0 as u64 * self.dt_ns) as i32);
        out.dt_ns = self.dt_ns as u32;
        for t in self.twists[j0..].iter().take(MAX_DRIVE_AHEAD) {
            let _ = out.twists.push(m::Twist2 {
                vx: t.vx as f32,
                vy: t.vy as f32,
                omega: t.omega as f32,
            });
        }
        out
    }

    /// Samples the follower's planned drive from `now` to rest, at the plan's spacing or wider
    /// so that the whole of it fits one command.
    fn sample(&mut self, now: u64, follower: &Follower) {
        self.twists.clear();
        self.origin_ns = now;
        let Some(plan) = follower.plan() else {
            return;
        };
        let stop_ns = (follower.config().stop_duration_s * 1e9) as u64;
        let rest = match follower.mode() {
            Mode::Tracking => follower.ride_through_end().map_or(
                plan.t0_ns + plan.dt_ns * plan.samples.len().saturating_sub(1) as u64,
                |end| end + stop_ns,
            ),
            Mode::Stopping => follower.stop_start().map_or(now, |s| s + stop_ns),
            Mode::Waiting | Mode::Stopped => return,
        };
        let span = rest.saturating_sub(now);
        let dt = plan
            .dt_ns
            .max(span.div_ceil(MAX_DRIVE_AHEAD as u64 - 1))
            .clamp(1, u64::from(i32::MAX as u32));
        self.dt_ns = dt;
        let n = (span.div_ceil(dt) + 1) as usize;
        self.twists = follower.planned_drives(now, dt, n);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use palanquin_follower::{FollowerConfig, PlatformKind};
    use palanquin_formation::drive::LookAhead;
    use palanquin_formation::member::Offset;
    use palanquin_formation::pose::Pose2;
    use palanquin_formation::trajectory::{Sample, Trajectory};

    const S: u64 = 1_000_000_000;

    fn follower() -> Follower {
        Follower::new(FollowerConfig {
            platform: PlatformKind::Omni,
            offset: Offset::default(),
            look_ahead: LookAhead {
                gain: 1.0,
                home: [0.254, 0.568],
                enabled: true,
            },
            diff_reference: Default::default(),
            omni_kp: 1.0,
            omni_ktheta: 1.0,
            odom_kp: 0.0,
            v_max: 1.0,
            omega_max: 1.0,
            stop_duration_s: 2.0,
            stale_after_ns: S,
            velocity_lag_s: 0.0,
        })
    }

    /// The frame on a circle of radius 2 m at 0.3 m/s, 21 samples 0.2 s apart from `t0`.
    fn circle(t0: u64) -> Trajectory {
        let (r, v) = (2.0, 0.3);
        let w = v / r;
        Trajectory {
            t0_ns: t0,
            dt_ns: S / 5,
            samples: (0..21)
                .map(|k| {
                    let a = w * k as f64 * 0.2;
                    Sample {
                        pose: Pose2::new(r * a.sin(), r * (1.0 - a.cos()), a),
                        vel: [v * a.cos(), v * a.sin()],
                        omega: w,
                    }
                })
                .collect(),
        }
    }

    #[test]
    fn a_fresh_plan_is_ridden_then_stopped_and_every_command_carries_it_to_rest() {
        let mut f = follower();
        let t0 = 100 * S;
        f.on_plan(t0, circle(t0), 1);
        let mut a = Ahead::default();
        let end = f
            .ride_through_end()
            .expect("a moving plan has a ride-through end");
        for now in [t0, t0 + S / 100, t0 + S / 3, t0 + 2 * S] {
            let d = a.at(now, &f);
            assert!(d.t0_ns <= 0 && d.t0_ns.unsigned_abs() < d.dt_ns, "{d:?}");
            let tw = d.twists.as_slice();
            let time = |k: usize| now as i64 + i64::from(d.t0_ns) + k as i64 * i64::from(d.dt_ns);
            // Full speed on the circle during the ride-through, turning at v / r.
            for (k, t) in tw.iter().enumerate().filter(|(k, _)| time(*k) < end as i64) {
                let speed = t.vx.hypot(t.vy);
                assert!((speed - 0.3).abs() < 1e-3, "{k}: {t:?}");
                assert!((t.omega - 0.15).abs() < 1e-3, "{k}: {t:?}");
            }
            // Then the common time-scaling: speed 0.3 (1 - e / T), at rest after T.
            for (k, t) in tw
                .iter()
                .enumerate()
                .filter(|(k, _)| time(*k) >= end as i64)
            {
                let e = (time(k) - end as i64) as f64 * 1e-9;
                let want = (0.3 * (1.0 - e / 2.0)).max(0.0);
                assert!(
                    (t.vx.hypot(t.vy) as f64 - want).abs() < 1e-3,
                    "{k}: {t:?} {want}"
                );
            }
            let last = tw.last().expect("samples");
            assert_eq!(
                (last.vx, last.vy, last.omega),
                (0.0, 0.0, 0.0),
                "ends at rest"
            );
            assert!(
                time(tw.len() - 1) >= (end + 2 * S) as i64,
                "covers the whole stop"
            );
        }
    }

    #[test]
    fn a_stop_under_way_is_carried_from_its_start_and_nothing_once_stopped() {
        let mut f = follower();
        let t0 = 100 * S;
        f.on_plan(t0, circle(t0), 1);
        let mut a = Ahead::default();
        let start = t0 + S / 2;
        f.stop_at(start);
        let d = a.at(start + S, &f);
        let first = d.twists.as_slice()[0];
        // Half-way through the stop (t0 <= 0 so within one spacing of it): about half speed.
        let e = 1.0 + f64::from(d.t0_ns) * 1e-9;
        assert!((first.vx.hypot(first.vy) as f64 - 0.3 * (1.0 - e / 2.0)).abs() < 1e-3);
        let empty = Follower::new(f.config().clone());
        assert!(a.at(start + S, &empty).twists.is_empty(), "no plan: none");
    }
}
