//! A simple planar range sensor: `beams` rays over a field of view, hitting static obstacles,
//! with seeded Gaussian noise on returns; beams without a return within `max_range` report
//! `+infinity` (REP 117). Scans are produced at the sensor's own rate.

use rand::Rng;
use rand_distr::StandardNormal;

use crate::config::RangeSensorConfig;
use crate::math::{add, rot};
use crate::obstacle::Obstacle;

/// One scan.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RangeScan {
    /// Plant time of the scan (s).
    pub time: f64,
    /// Angle of the first beam relative to the sensor's heading (rad).
    pub angle_min: f64,
    /// Angle between beams (rad).
    pub angle_increment: f64,
    /// Ranges (m), one per beam; `f64::INFINITY` for no return.
    pub ranges: Vec<f64>,
    /// True when read on the step that produced this scan (a reader that samples less often
    /// than every step should compare `time` with the last scan it used instead).
    pub fresh: bool,
}

#[derive(Clone, Debug)]
pub(crate) struct RangeSensor {
    cfg: RangeSensorConfig,
    period: f64,
    next: f64,
    pub(crate) scan: RangeScan,
}

impl RangeSensor {
    pub(crate) fn new(cfg: &RangeSensorConfig) -> Self {
        let n = cfg.beams as usize;
        let full_circle = cfg.fov >= core::f64::consts::TAU - 1e-9;
        let inc = match n {
            1 => 0.0,
            _ if full_circle => cfg.fov / n as f64,
            _ => cfg.fov / (n - 1) as f64,
        };
        RangeSensor {
            cfg: cfg.clone(),
            period: 1.0 / cfg.rate_hz,
            next: 0.0,
            scan: RangeScan {
                time: 0.0,
                angle_min: if n == 1 { 0.0 } else { -0.5 * cfg.fov },
                angle_increment: inc,
                ranges: vec![f64::INFINITY; n],
                fresh: false,
            },
        }
    }

    /// Scan if a period has elapsed at time `now`; platform at `pose`.
    pub(crate) fn maybe_scan<R: Rng>(
        &mut self,
        now: f64,
        pose: [f64; 3],
        obstacles: &[Obstacle],
        rng: &mut R,
    ) {
        self.scan.fresh = false;
        // A tolerance of a nanosecond keeps the schedule stable against rounding of `now`.
        if now + 1e-9 < self.next {
            return;
        }
        self.next += self.period;
        if self.next <= now {
            self.next = now + self.period;
        }
        let origin = add(
            [pose[0], pose[1]],
            rot(pose[2], [self.cfg.mount[0], self.cfg.mount[1]]),
        );
        let heading = pose[2] + self.cfg.mount[2];
        for (i, r) in self.scan.ranges.iter_mut().enumerate() {
            let a = heading + self.scan.angle_min + i as f64 * self.scan.angle_increment;
            let dir = [a.cos(), a.sin()];
            let hit = obstacles
                .iter()
                .filter_map(|o| o.ray(origin, dir))
                .fold(f64::INFINITY, f64::min);
            *r = if hit <= self.cfg.max_range {
                let n: f64 = if self.cfg.noise_std > 0.0 {
                    rng.sample(StandardNormal)
                } else {
                    0.0
                };
                (hit + self.cfg.noise_std * n).clamp(0.0, self.cfg.max_range)
            } else {
                f64::INFINITY
            };
        }
        self.scan.time = now;
        self.scan.fresh = true;
    }
}
