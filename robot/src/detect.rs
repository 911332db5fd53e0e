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
    /// Beyond the plan's horizon the formation is assumed to go straight on along the last
    /// sample's heading for this far, m: a follower holds only a short horizon, and an obstacle
    /// must be reported while there is still room to plan around it.
    #[serde(default = "default_extrapolate")]
    pub extrapolate_m: f64,
}

fn default_extrapolate() -> f64 {
    3.0
}

impl Default for DetectConfig {
    fn default() -> Self {
        DetectConfig {
            cluster_gap: 0.15,
            min_returns: 3,
            clearance: 0.15,
            extrapolate_m: default_extrapolate(),
        }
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

/// Clusters points (in scan order) into circles. A range sensor sees only the near side of an
/// obstacle, so each cluster is taken as the visible arc of a round obstacle seen from
/// `sensor`: its radius is half the cluster's chord and its centre lies that far behind the
/// returns' centroid, away from the sensor (plus a 5 cm margin on the radius).
pub fn clusters(points: &[[f64; 2]], sensor: [f64; 2], cfg: &DetectConfig) -> Vec<Obstacle> {
    let mut out = Vec::new();
    let mut cur: Vec<[f64; 2]> = Vec::new();
    let flush = |cur: &mut Vec<[f64; 2]>, out: &mut Vec<Obstacle>| {
        if cur.len() >= cfg.min_returns {
            let n = cur.len() as f64;
            let m = [
                cur.iter().map(|p| p[0]).sum::<f64>() / n,
                cur.iter().map(|p| p[1]).sum::<f64>() / n,
            ];
            let (a, b) = (cur[0], cur[cur.len() - 1]);
            let half_chord = 0.5 * (a[0] - b[0]).hypot(a[1] - b[1]);
            let spread = cur
                .iter()
                .map(|p| (p[0] - m[0]).hypot(p[1] - m[1]))
                .fold(0.0, f64::max);
            let r = half_chord.max(spread);
            let away = [m[0] - sensor[0], m[1] - sensor[1]];
            let d = away[0].hypot(away[1]).max(1e-9);
            let c = [m[0] + r * away[0] / d, m[1] + r * away[1] / d];
            out.push(Obstacle::Circle {
                center: c,
                radius: r + 0.05,
            });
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
    // A cluster that overlaps a known obstacle is that obstacle seen again (scans of one post
    // from different places cluster differently).
    let radius = |o: &Obstacle| match *o {
        Obstacle::Circle { radius, .. } => radius,
        Obstacle::Box { half_extents, .. } => half_extents[0].hypot(half_extents[1]),
    };
    let center = |o: &Obstacle| match *o {
        Obstacle::Circle { center, .. } | Obstacle::Box { center, .. } => center,
    };
    seen.iter()
        .filter(|o| clearance(known, center(o)) > radius(o))
        .find(|o| {
            let hits = |pose: &Pose2| {
                footprint
                    .iter()
                    .any(|f| o.distance(pose.transform_point(f.center)) - f.radius < cfg.clearance)
            };
            let mut t = now_ns.max(plan.t0_ns);
            while t <= plan.t_end_ns() {
                if plan.at(t).is_some_and(|(s, _)| hits(&s.pose)) {
                    return true;
                }
                t += 50_000_000;
            }
            let Some(last) = plan.samples.last() else {
                return false;
            };
            let (sn, cs) = last.pose.theta.sin_cos();
            let mut d = 0.0;
            while d <= cfg.extrapolate_m {
                if hits(&Pose2::new(
                    last.pose.x + d * cs,
                    last.pose.y + d * sn,
                    last.pose.theta,
                )) {
                    return true;
                }
                d += 0.05;
            }
            false
        })
        .copied()
}

/// Drops returns that lie on the formation itself at its pose `frame` (plan frame).
pub fn off_formation(
    points: Vec<[f64; 2]>,
    frame: &Pose2,
    footprint: &[FootCircle],
) -> Vec<[f64; 2]> {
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
            samples: (0..n)
                .map(|k| Sample {
                    pose: Pose2::new(k as f64 * 0.03, 0.0, 0.0),
                    vel: [0.3, 0.0],
                    omega: 0.0,
                })
                .collect(),
        }
    }

    #[test]
    fn a_post_ahead_on_the_path_is_a_threat_and_one_beside_it_is_not() {
        let fp = [FootCircle {
            center: [0.0, 0.0],
            radius: 0.4,
        }];
        let cfg = DetectConfig::default();
        // A 0.1 m post 1 m ahead, seen by beams around 0 rad.
        let scan = Scan {
            angle_min: -0.2,
            angle_step: 0.02,
            range_max: 5.0,
            ranges: (0..21)
                .map(|i| {
                    let a = -0.2 + i as f64 * 0.02;
                    if a.abs() < 0.06 { 1.0 } else { 0.0 }
                })
                .collect(),
        };
        let pts = returns(&scan, &Pose2::new(0.0, 0.0, 0.0));
        let seen = clusters(&pts, [0.0, 0.0], &cfg);
        assert_eq!(seen.len(), 1);
        let plan = straight(21);
        assert!(threat(&seen, &[], &plan, 0, &fp, &cfg).is_some());
        // Already known: no new threat, also when seen again slightly elsewhere.
        assert!(threat(&seen, &seen, &plan, 0, &fp, &cfg).is_none());
        let again = [Obstacle::Circle {
            center: [1.1, 0.05],
            radius: 0.1,
        }];
        assert!(threat(&again, &seen, &plan, 0, &fp, &cfg).is_none());
        // Seen 2 m to the side: no threat.
        let side = clusters(
            &returns(&scan, &Pose2::new(0.0, 2.0, 0.0)),
            [0.0, 2.0],
            &cfg,
        );
        assert!(threat(&side, &[], &plan, 0, &fp, &cfg).is_none());
        // 3 m ahead: beyond the 0.6 m horizon, caught by the extrapolation, unless it is off.
        let far = [Obstacle::Circle {
            center: [3.0, 0.0],
            radius: 0.1,
        }];
        assert!(threat(&far, &[], &plan, 0, &fp, &cfg).is_some());
        let short = DetectConfig {
            extrapolate_m: 0.0,
            ..cfg
        };
        assert!(threat(&far, &[], &plan, 0, &fp, &short).is_none());
    }

    #[test]
    fn a_post_seen_from_one_side_is_placed_behind_its_visible_arc() {
        // Returns on the near half of a 0.25 m post centred 2 m ahead.
        let c = [2.0, 0.0];
        let pts: Vec<[f64; 2]> = (0..9)
            .map(|k| {
                let a = std::f64::consts::PI * (0.5 + k as f64 / 8.0);
                [c[0] + 0.25 * a.cos(), c[1] + 0.25 * a.sin()]
            })
            .collect();
        let got = clusters(&pts, [0.0, 0.0], &DetectConfig::default());
        let Obstacle::Circle { center, radius } = got[0] else {
            panic!("{got:?}")
        };
        assert!(
            (center[0] - 2.0).abs() < 0.15 && center[1].abs() < 0.05,
            "{center:?}"
        );
        // It covers the whole post.
        assert!((0.25..0.4).contains(&radius), "{radius}");
    }

    #[test]
    fn returns_on_the_formation_and_lone_returns_are_ignored() {
        let fp = [FootCircle {
            center: [1.0, 0.0],
            radius: 0.3,
        }];
        let pts = off_formation(vec![[1.1, 0.0], [3.0, 0.0]], &Pose2::default(), &fp);
        assert_eq!(pts, vec![[3.0, 0.0]]);
        assert!(clusters(&pts, [0.0, 0.0], &DetectConfig::default()).is_empty());
    }
}
