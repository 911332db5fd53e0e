//! Obstacles seen by the range sensor that the plan does not avoid.
//!
//! A scan's returns are put in the plan frame, returns that fall on the formation itself (team
//! mates and the carried object, within its footprint now) are dropped, the rest are clustered
//! into circles, and a circle is a threat when the formation's footprint swept along the held
//! plan comes closer to it than the required clearance.

use palanquin_formation::obstacle::{Obstacle, clearance};
use palanquin_formation::pose::Pose2;
use palanquin_formation::trajectory::Trajectory;
use palanquin_leader::route::FootCircle;
use serde::{Deserialize, Serialize};

/// Detection parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DetectConfig {
    /// Returns closer together than this belong to one obstacle, m.
    pub cluster_gap: f64,
    /// Fewest returns that make an obstacle (rejects single noisy returns).
    pub min_returns: usize,
    /// Clearance the swept footprint must keep, m.
    pub clearance: f64,
}

impl Default for DetectConfig {
    fn default() -> Self {
        DetectConfig { cluster_gap: 0.15, min_returns: 3, clearance: 0.15 }
    }
}

/// A scan in the sensor's frame: beam `i` at `angle_min + i * angle_step` from the heading.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Scan {
    /// First beam angle, rad.
    pub angle_min: f64,
    /// Angle between beams, rad.
    pub angle_step: f64,
    /// Maximum range, m; a range of 0 or >= this is no return.
    pub range_max: f64,
    /// Ranges, m.
    pub ranges: Vec<f64>,
}

/// The returns of `scan` taken at `sensor` (plan frame) as plan-frame points.
pub fn returns(scan: &Scan, sensor: &Pose2) -> Vec<[f64; 2]> {
    scan.ranges
        .iter()
        .enumerate()
        .filter(|(_, r)| **r > 0.0 && **r < scan.range_max)
        .map(|(i, r)| {
            let a = sensor.theta + scan.angle_min + i as f64 * scan.angle_step;
            [sensor.x + r * a.cos(), sensor.y + r * a.sin()]
        })
        .collect()
}

/// Clusters points (in scan order) into bounding circles.
pub fn clusters(points: &[[f64; 2]], cfg: &DetectConfig) -> Vec<Obstacle> {
    let mut out = Vec::new();
    let mut cur: Vec<[f64; 2]> = Vec::new();
    let flush = |cur: &mut Vec<[f64; 2]>, out: &mut Vec<Obstacle>| {
        if cur.len() >= cfg.min_returns {
            let n = cur.len() as f64;
            let c = [cur.iter().map(|p| p[0]).sum::<f64>() / n, cur.iter().map(|p| p[1]).sum::<f64>() / n];
            let r = cur.iter().map(|p| (p[0] - c[0]).hypot(p[1] - c[1])).fold(0.0, f64::max);
            out.push(Obstacle::Circle { center: c, radius: r + 0.05 });
        }
        cur.clear();
    };
    for p in points {
        if let Some(q) = cur.last()
            && (p[0] - q[0]).hypot(p[1] - q[1]) > cfg.cluster_gap
        {
            flush(&mut cur, &mut out);
        }
        cur.push(*p);
    }
    flush(&mut cur, &mut out);
    out
}

/// The first obstacle in `seen` that the footprint swept along `plan` from `now_ns` on comes
/// within `cfg.clearance` of, skipping those already `known` (by overlap).
pub fn threat(
    seen: &[Obstacle],
    known: &[Obstacle],
    plan: &Trajectory,
    now_ns: u64,
    footprint: &[FootCircle],
    cfg: &DetectConfig,
) -> Option<Obstacle> {
    let center = |o: &Obstacle| match *o {
        Obstacle::Circle { center, .. } | Obstacle::Box { center, .. } => center,
    };
    seen.iter()
        .filter(|o| clearance(known, center(o)) > 0.0)
        .find(|o| {
            let mut t = now_ns.max(plan.t0_ns);
            while t <= plan.t_end_ns() {
                if let Some((s, _)) = plan.at(t) {
                    for f in footprint {
                        let p = s.pose.transform_point(f.center);
                        if o.distance(p) - f.radius < cfg.clearance {
                            return true;
                        }
                    }
                }
                t += 50_000_000;
            }
            false
        })
        .copied()
}

/// Drops returns that lie on the formation itself at its pose `frame` (plan frame).
pub fn off_formation(points: Vec<[f64; 2]>, frame: &Pose2, footprint: &[FootCircle]) -> Vec<[f64; 2]> {
    points
        .into_iter()
        .filter(|p| {
            footprint.iter().all(|f| {
                let c = frame.transform_point(f.center);
                (p[0] - c[0]).hypot(p[1] - c[1]) > f.radius + 0.05
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use palanquin_formation::trajectory::Sample;

    fn straight(n: usize) -> Trajectory {
        Trajectory {
            t0_ns: 0,
            dt_ns: 100_000_000,
            samples: (0..n).map(|k| Sample { pose: Pose2::new(k as f64 * 0.03, 0.0, 0.0), vel: [0.3, 0.0], omega: 0.0 }).collect(),
        }
    }

    #[test]
    fn a_post_ahead_on_the_path_is_a_threat_and_one_beside_it_is_not() {
        let fp = [FootCircle { center: [0.0, 0.0], radius: 0.4 }];
        let cfg = DetectConfig::default();
        // A 0.1 m post 1 m ahead, seen by beams around 0 rad.
        let scan = Scan {
            angle_min: -0.2,
            angle_step: 0.02,
            range_max: 5.0,
            ranges: (0..21).map(|i| { let a = -0.2 + i as f64 * 0.02; if a.abs() < 0.06 { 1.0 } else { 0.0 } }).collect(),
        };
        let pts = returns(&scan, &Pose2::new(0.0, 0.0, 0.0));
        let seen = clusters(&pts, &cfg);
        assert_eq!(seen.len(), 1);
        let plan = straight(21);
        assert!(threat(&seen, &[], &plan, 0, &fp, &cfg).is_some());
        // Already known: no new threat.
        assert!(threat(&seen, &seen, &plan, 0, &fp, &cfg).is_none());
        // Seen 2 m to the side: no threat.
        let side = clusters(&returns(&scan, &Pose2::new(0.0, 2.0, 0.0)), &cfg);
        assert!(threat(&side, &[], &plan, 0, &fp, &cfg).is_none());
    }

    #[test]
    fn returns_on_the_formation_and_lone_returns_are_ignored() {
        let fp = [FootCircle { center: [1.0, 0.0], radius: 0.3 }];
        let pts = off_formation(vec![[1.1, 0.0], [3.0, 0.0]], &Pose2::default(), &fp);
        assert_eq!(pts, vec![[3.0, 0.0]]);
        assert!(clusters(&pts, &DetectConfig::default()).is_empty());
    }
}
