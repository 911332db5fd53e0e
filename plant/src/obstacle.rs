//! Static obstacles (circles and rotated rectangles): ray casting for the range sensors and
//! overlap tests for collisions of platform footprints (circles) and the object (a rectangle).

use crate::config::ObstacleConfig;
use crate::math::{V2, dot, sub};

/// An obstacle ready for geometric queries.
#[derive(Clone, Debug, PartialEq)]
pub enum Obstacle {
    /// A circle.
    Circle {
        /// Centre (m).
        centre: V2,
        /// Radius (m).
        radius: f64,
    },
    /// A rectangle rotated by an angle with sine `s` and cosine `c`.
    Rect {
        /// Centre (m).
        centre: V2,
        /// Half sizes along its own axes (m).
        half: V2,
        /// sin(angle).
        s: f64,
        /// cos(angle).
        c: f64,
    },
}

impl From<&ObstacleConfig> for Obstacle {
    fn from(o: &ObstacleConfig) -> Self {
        match *o {
            ObstacleConfig::Circle { centre, radius } => Obstacle::Circle { centre, radius },
            ObstacleConfig::Rect {
                centre,
                size,
                angle,
            } => {
                let (s, c) = angle.sin_cos();
                Obstacle::Rect {
                    centre,
                    half: [0.5 * size[0], 0.5 * size[1]],
                    s,
                    c,
                }
            }
        }
    }
}

/// World vector `v` expressed in a frame rotated by (s, c).
#[inline]
fn to_local(s: f64, c: f64, v: V2) -> V2 {
    [c * v[0] + s * v[1], -s * v[0] + c * v[1]]
}

impl Obstacle {
    /// Distance along the unit ray `origin + t dir` to the first hit, `t >= 0`; 0 if the origin
    /// is inside; `None` if the ray misses.
    pub fn ray(&self, origin: V2, dir: V2) -> Option<f64> {
        match *self {
            Obstacle::Circle { centre, radius } => {
                let oc = sub(origin, centre);
                let b = dot(dir, oc);
                let cc = dot(oc, oc) - radius * radius;
                if cc <= 0.0 {
                    return Some(0.0);
                }
                let disc = b * b - cc;
                if disc < 0.0 || b > 0.0 {
                    return None;
                }
                Some(-b - disc.sqrt())
            }
            Obstacle::Rect { centre, half, s, c } => {
                let o = to_local(s, c, sub(origin, centre));
                let d = to_local(s, c, dir);
                let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
                for k in 0..2 {
                    if d[k].abs() < 1e-300 {
                        if o[k].abs() > half[k] {
                            return None;
                        }
                    } else {
                        let a = (-half[k] - o[k]) / d[k];
                        let b = (half[k] - o[k]) / d[k];
                        let (lo, hi) = if a < b { (a, b) } else { (b, a) };
                        t0 = t0.max(lo);
                        t1 = t1.min(hi);
                        if t0 > t1 {
                            return None;
                        }
                    }
                }
                Some(t0)
            }
        }
    }

    /// Does a disc at `centre` with `radius` overlap the obstacle?
    pub fn overlaps_circle(&self, p: V2, r: f64) -> bool {
        match *self {
            Obstacle::Circle { centre, radius } => {
                let d = sub(p, centre);
                dot(d, d) < (r + radius) * (r + radius)
            }
            Obstacle::Rect { centre, half, s, c } => {
                let q = to_local(s, c, sub(p, centre));
                let dx = (q[0].abs() - half[0]).max(0.0);
                let dy = (q[1].abs() - half[1]).max(0.0);
                dx * dx + dy * dy < r * r
            }
        }
    }

    /// Does a rectangle (centre, half sizes, rotation with sine/cosine `rs`/`rc`) overlap it?
    pub fn overlaps_rect(&self, p: V2, h: V2, rs: f64, rc: f64) -> bool {
        match *self {
            Obstacle::Circle { centre, radius } => Obstacle::Rect {
                centre: p,
                half: h,
                s: rs,
                c: rc,
            }
            .overlaps_circle(centre, radius),
            Obstacle::Rect { centre, half, s, c } => {
                // Separating axis theorem over the four edge normals.
                let d = sub(p, centre);
                let axes = [[c, s], [-s, c], [rc, rs], [-rs, rc]];
                let a_axes = [[c, s], [-s, c]];
                let b_axes = [[rc, rs], [-rs, rc]];
                axes.iter().all(|ax| {
                    let ra =
                        half[0] * dot(a_axes[0], *ax).abs() + half[1] * dot(a_axes[1], *ax).abs();
                    let rb = h[0] * dot(b_axes[0], *ax).abs() + h[1] * dot(b_axes[1], *ax).abs();
                    dot(d, *ax).abs() < ra + rb
                })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn contains(o: &Obstacle, p: V2) -> bool {
        match *o {
            Obstacle::Circle { centre, radius } => {
                let d = sub(p, centre);
                dot(d, d) <= radius * radius
            }
            Obstacle::Rect { centre, half, s, c } => {
                let q = to_local(s, c, sub(p, centre));
                q[0].abs() <= half[0] && q[1].abs() <= half[1]
            }
        }
    }

    proptest! {
        #[test]
        fn ray_distance_agrees_with_marching(
            rect in any::<bool>(), cx in -3.0f64..3.0, cy in -3.0f64..3.0, a in 0.1f64..1.0,
            b in 0.1f64..1.0, ang in -3.2f64..3.2, dir in -3.2f64..3.2,
        ) {
            let o = if rect {
                Obstacle::from(&ObstacleConfig::Rect { centre: [cx, cy], size: [2.0 * a, 2.0 * b], angle: ang })
            } else {
                Obstacle::Circle { centre: [cx, cy], radius: a }
            };
            prop_assume!(!contains(&o, [0.0, 0.0]));
            let d = [dir.cos(), dir.sin()];
            let step = 1e-3;
            let marched = (0..10_000).map(|k| k as f64 * step).find(|&t| contains(&o, [t * d[0], t * d[1]]));
            match (o.ray([0.0, 0.0], d), marched) {
                (Some(t), Some(m)) => prop_assert!((t - m).abs() <= step + 1e-9, "{t} vs {m}"),
                // A grazing ray may slip between march samples; only a real miss must agree.
                (Some(t), None) => {
                    let p = [(t + 1e-9) * d[0], (t + 1e-9) * d[1]];
                    let grazes = contains(&o, p) || contains(&o, [t * d[0], t * d[1]]);
                    prop_assert!(t > 9.99 || grazes, "ray hit at {} but nothing there", t);
                }
                (None, Some(m)) => prop_assert!(false, "ray missed but marching hit at {m}"),
                (None, None) => {}
            }
        }
    }

    #[test]
    fn rays_hit_circles_and_rotated_rects_at_the_right_distance() {
        let c = Obstacle::Circle {
            centre: [3.0, 0.0],
            radius: 1.0,
        };
        assert!((c.ray([0.0, 0.0], [1.0, 0.0]).unwrap() - 2.0).abs() < 1e-12);
        assert_eq!(c.ray([0.0, 0.0], [-1.0, 0.0]), None);
        assert_eq!(c.ray([0.0, 2.0], [1.0, 0.0]), None);
        let r = Obstacle::from(&ObstacleConfig::Rect {
            centre: [2.0, 0.0],
            size: [1.0, 1.0],
            angle: core::f64::consts::FRAC_PI_4,
        });
        let d = r.ray([0.0, 0.0], [1.0, 0.0]).unwrap();
        assert!((d - (2.0 - 0.5 * 2f64.sqrt())).abs() < 1e-12, "{d}");
        assert_eq!(r.ray([0.0, 0.0], [0.0, 1.0]), None);
    }

    #[test]
    fn overlaps() {
        let r = Obstacle::from(&ObstacleConfig::Rect {
            centre: [0.0, 0.0],
            size: [2.0, 1.0],
            angle: 0.0,
        });
        assert!(r.overlaps_circle([1.2, 0.0], 0.3));
        assert!(!r.overlaps_circle([1.4, 0.0], 0.3));
        let (s, c) = 0.3f64.sin_cos();
        assert!(r.overlaps_rect([1.5, 0.0], [0.6, 0.2], s, c));
        assert!(!r.overlaps_rect([2.5, 0.0], [0.6, 0.2], s, c));
        let circle = Obstacle::Circle {
            centre: [0.0, 0.0],
            radius: 0.5,
        };
        assert!(circle.overlaps_rect([0.8, 0.0], [0.4, 0.4], 0.0, 1.0));
        assert!(!circle.overlaps_rect([1.0, 0.0], [0.4, 0.4], 0.0, 1.0));
    }
}
