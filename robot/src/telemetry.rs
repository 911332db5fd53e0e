//! What `robotd` reports on the telemetry channel, and its layout on the wire.
//!
//! A [`RobotTelemetry`] travels as a proto `Telemetry` message on channel [`CHANNEL`] at the
//! daemon's telemetry rate; `palanquin run` pairs it with the plant's ground truth to compute
//! the same metrics `palanquin sim` computes. The layout is fixed (a version in the first
//! value), so a collector can refuse what it does not understand.

/// Telemetry channel of a robotd's controller state.
pub const CHANNEL: u16 = 32;
/// Layout version (the first value).
pub const VERSION: f64 = 2.0;
/// Values in the layout.
pub const LEN: usize = 25;

/// One robotd's controller state at one tick.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RobotTelemetry {
    /// Leads the current epoch.
    pub leader: bool,
    /// Current leadership epoch.
    pub epoch: u32,
    /// The follower is tracking a plan (not waiting, not braking).
    pub tracking: bool,
    /// Reference of the tracked point, plan frame, m.
    pub q_ref: [f64; 2],
    /// Pose estimate in the plan frame (x m, y m, theta rad).
    pub estimate: [f64; 3],
    /// Commanded body velocity (vx m/s, vy m/s, omega rad/s).
    pub cmd: [f64; 3],
    /// Feed-forward body velocity.
    pub ideal: [f64; 3],
    /// Desired effector wrench (preload in stiffness mode, f_des in force mode), N, N, N m.
    pub desired: [f64; 3],
    /// Notes the core has made so far (a collector times each note by when it appears).
    pub notes: u32,
    /// The team has stopped (for any reason).
    pub stopped: bool,
    /// Oldest plan used so far, s.
    pub oldest_plan_s: f64,
    /// The arm pose the controller used (the arm-fw's ArmState: x_a m, y_a m, theta_a rad).
    pub arm_est: [f64; 3],
    /// The follower's mode (`palanquin_follower::Mode::code`).
    pub mode: u8,
}

impl RobotTelemetry {
    /// The values on the wire.
    pub fn to_values(&self) -> [f64; LEN] {
        let b = |x: bool| f64::from(u8::from(x));
        [
            VERSION,
            b(self.leader),
            f64::from(self.epoch),
            b(self.tracking),
            self.q_ref[0],
            self.q_ref[1],
            self.estimate[0],
            self.estimate[1],
            self.estimate[2],
            self.cmd[0],
            self.cmd[1],
            self.cmd[2],
            self.ideal[0],
            self.ideal[1],
            self.ideal[2],
            self.desired[0],
            self.desired[1],
            self.desired[2],
            f64::from(self.notes),
            b(self.stopped),
            self.oldest_plan_s,
            self.arm_est[0],
            self.arm_est[1],
            self.arm_est[2],
            f64::from(self.mode),
        ]
    }

    /// Reads the values; `None` unless they have this layout's version and length.
    pub fn from_values(v: &[f64]) -> Option<Self> {
        if v.len() != LEN || v[0] != VERSION {
            return None;
        }
        let a3 = |i: usize| [v[i], v[i + 1], v[i + 2]];
        Some(Self {
            leader: v[1] != 0.0,
            epoch: v[2] as u32,
            tracking: v[3] != 0.0,
            q_ref: [v[4], v[5]],
            estimate: a3(6),
            cmd: a3(9),
            ideal: a3(12),
            desired: a3(15),
            notes: v[18] as u32,
            stopped: v[19] != 0.0,
            oldest_plan_s: v[20],
            arm_est: a3(21),
            mode: v[24] as u8,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn telemetry_round_trips_and_refuses_other_layouts() {
        let t = RobotTelemetry {
            leader: true,
            epoch: 3,
            tracking: true,
            q_ref: [1.0, -2.0],
            estimate: [0.5, 0.25, 0.125],
            cmd: [0.3, 0.0, -0.1],
            ideal: [0.29, 0.0, -0.09],
            desired: [0.0, 44.0, 0.0],
            notes: 4,
            stopped: false,
            oldest_plan_s: 0.06,
            arm_est: [0.001, -0.002, 0.01],
            mode: 1,
        };
        let v = t.to_values();
        assert_eq!(RobotTelemetry::from_values(&v), Some(t));
        let mut other = v;
        other[0] = 1.0;
        assert_eq!(RobotTelemetry::from_values(&other), None);
        assert_eq!(RobotTelemetry::from_values(&v[..LEN - 1]), None);
    }
}
