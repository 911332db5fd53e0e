//! Conversions between the cores' types (f64, SI) and the wire's (f32, proto).

use palanquin_formation::member::Offset;
use palanquin_formation::pose::Pose2;
use palanquin_formation::trajectory::{Sample, Trajectory};
use palanquin_proto::bounded::BoundedList;
use palanquin_proto::message as m;

/// A pose to the wire.
pub fn pose_to_wire(p: &Pose2) -> m::Pose2 {
    m::Pose2 {
        x: p.x as f32,
        y: p.y as f32,
        theta: p.theta as f32,
    }
}

/// A pose from the wire.
pub fn pose_from_wire(p: &m::Pose2) -> Pose2 {
    Pose2::new(p.x as f64, p.y as f64, p.theta as f64)
}

/// A formation offset from the wire's `MemberSpec.formation`.
pub fn offset_from_wire(p: &m::Pose2) -> Offset {
    Offset {
        x: p.x as f64,
        y: p.y as f64,
        psi: p.theta as f64,
    }
}

/// A trajectory horizon as a `Plan` (at most [`m::MAX_PLAN_SAMPLES`] samples are kept).
pub fn plan_to_wire(plan_id: u32, t: &Trajectory) -> m::Plan {
    let mut samples = BoundedList::new();
    for s in t.samples.iter().take(m::MAX_PLAN_SAMPLES) {
        // Cannot fail: at most MAX_PLAN_SAMPLES are pushed.
        let _ = samples.push(m::PlanSample {
            pose: pose_to_wire(&s.pose),
            twist: m::Twist2 {
                vx: s.vel[0] as f32,
                vy: s.vel[1] as f32,
                omega: s.omega as f32,
            },
        });
    }
    m::Plan {
        plan_id,
        t0_ns: t.t0_ns,
        spacing_ns: t.dt_ns.min(u32::MAX as u64) as u32,
        samples,
    }
}

/// A `Plan` as a trajectory on the local clock, given `offset_ns` = local - sender time.
/// `None` for a plan without samples or spacing.
pub fn plan_from_wire(p: &m::Plan, offset_ns: i64) -> Option<Trajectory> {
    if p.samples.is_empty() || p.spacing_ns == 0 {
        return None;
    }
    let samples = p
        .samples
        .as_slice()
        .iter()
        .map(|s| Sample {
            pose: pose_from_wire(&s.pose),
            vel: [s.twist.vx as f64, s.twist.vy as f64],
            omega: s.twist.omega as f64,
        })
        .collect();
    Some(Trajectory {
        t0_ns: p.t0_ns.wrapping_add(offset_ns as u64),
        dt_ns: p.spacing_ns as u64,
        samples,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_plan_survives_the_wire_with_its_clock_shifted() {
        let t = Trajectory {
            t0_ns: 5_000_000_000,
            dt_ns: 100_000_000,
            samples: (0..30)
                .map(|k| Sample {
                    pose: Pose2::new(k as f64 * 0.03, 0.5, 0.1),
                    vel: [0.3, 0.0],
                    omega: 0.01,
                })
                .collect(),
        };
        let w = plan_to_wire(9, &t);
        assert_eq!(w.samples.len(), m::MAX_PLAN_SAMPLES);
        let back = plan_from_wire(&w, -2_000_000_000).unwrap();
        assert_eq!(back.t0_ns, 3_000_000_000);
        assert_eq!(back.samples.len(), m::MAX_PLAN_SAMPLES);
        assert!((back.samples[20].pose.x - 0.6).abs() < 1e-6);
        let empty = m::Plan {
            plan_id: 1,
            t0_ns: 0,
            spacing_ns: 0,
            samples: BoundedList::new(),
        };
        assert!(plan_from_wire(&empty, 0).is_none());
    }
}
