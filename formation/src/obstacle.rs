//! Static obstacles as the planners know them, and distance queries against them.

use serde::{Deserialize, Serialize};

/// A static obstacle in the world (plan) frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "snake_case", deny_unknown_fields)]
pub enum Obstacle {
    /// A circle.
    Circle {
        /// Centre, m.
        center: [f64; 2],
        /// Radius, m.
        radius: f64,
    },
    /// A rectangle, rotated by `angle` about its centre.
    Box {
        /// Centre, m.
        center: [f64; 2],
        /// Half extents along its own axes, m.
        half_extents: [f64; 2],
        /// Rotation, rad.
        #[serde(default)]
        angle: f64,
    },
}

impl Obstacle {
    /// Signed distance from point `p` to the obstacle's boundary (negative inside).
    pub fn distance(&self, p: [f64; 2]) -> f64 {
        match *self {
            Obstacle::Circle { center, radius } => {
                (p[0] - center[0]).hypot(p[1] - center[1]) - radius
            }
            Obstacle::Box {
                center,
                half_extents,
                angle,
            } => {
                let local = crate::pose::rotate([p[0] - center[0], p[1] - center[1]], -angle);
                let q = [
                    local[0].abs() - half_extents[0],
                    local[1].abs() - half_extents[1],
                ];
                let outside = q[0].max(0.0).hypot(q[1].max(0.0));
                outside + q[0].max(q[1]).min(0.0)
            }
        }
    }
}

/// The smallest signed distance from `p` to any obstacle (`f64::INFINITY` if there are none).
pub fn clearance(obstacles: &[Obstacle], p: [f64; 2]) -> f64 {
    obstacles
        .iter()
        .map(|o| o.distance(p))
        .fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distances_are_signed() {
        let c = Obstacle::Circle {
            center: [1.0, 0.0],
            radius: 0.5,
        };
        assert!((c.distance([3.0, 0.0]) - 1.5).abs() < 1e-12);
        assert!((c.distance([1.0, 0.0]) + 0.5).abs() < 1e-12);
        let b = Obstacle::Box {
            center: [0.0, 0.0],
            half_extents: [1.0, 0.5],
            angle: std::f64::consts::FRAC_PI_2,
        };
        // Rotated 90 degrees: the long side now lies along y.
        assert!((b.distance([0.0, 2.0]) - 1.0).abs() < 1e-12);
        assert!((b.distance([1.0, 0.0]) - 0.5).abs() < 1e-12);
        assert!((b.distance([0.0, 0.0]) + 0.5).abs() < 1e-12);
        assert_eq!(clearance(&[], [0.0, 0.0]), f64::INFINITY);
    }
}
