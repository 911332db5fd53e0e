//! The rules a payload must satisfy beyond its layout, each written once: every float is
//! finite, a [`Plan`] of two or more samples has a non-zero spacing, a [`Task`] part holds the
//! members its index and the team's size say, and a [`DriveCmd`]'s schedule has a non-zero
//! spacing and starts within one spacing before the command.
//!
//! [`validate`] is the only place they are checked: the payload encoder applies it before it
//! writes a byte, the decoder to whatever it read (by either path), so a message refused on
//! one side is refused on the other with the same [`PayloadError`].

use crate::message::*;
use crate::reject::PayloadError;

/// Checks `msg` against every rule of this module (the first rule broken is the error).
pub fn validate(msg: &Message) -> Result<(), PayloadError> {
    if let Some(field) = non_finite(msg) {
        return Err(PayloadError::NonFinite { field });
    }
    if let Message::Plan(p) = msg
        && p.samples.len() >= 2
        && p.spacing_ns == 0
    {
        return Err(PayloadError::Invalid(
            "Plan.spacing_ns must be > 0 with two or more samples",
        ));
    }
    if let Message::Task(t) = msg {
        let size = usize::from(t.team_size);
        let part = usize::from(t.part);
        if size == 0
            || size > usize::from(crate::ids::MAX_MEMBER_ID)
            || part >= crate::task_parts::parts_of(size)
            || t.members.len() != crate::task_parts::part_len(size, part)
        {
            return Err(PayloadError::Invalid(
                "Task needs 1 <= team_size <= 255, part < its part count, and the part's members \
                 (MAX_MEMBERS each, the rest in the last)",
            ));
        }
    }
    if let Message::DriveCmd(d) = msg
        && !d.ahead.is_empty()
        && (d.ahead_dt_ns == 0
            || d.ahead_t0_ns > 0
            || d.ahead_t0_ns.unsigned_abs() >= d.ahead_dt_ns)
    {
        return Err(PayloadError::Invalid(
            "DriveCmd.ahead needs ahead_dt_ns > 0 and -ahead_dt_ns < ahead_t0_ns <= 0",
        ));
    }
    Ok(())
}

/// The first field of `msg` holding a NaN or an infinity.
fn non_finite(msg: &Message) -> Option<&'static str> {
    // Exhaustive: a new kind does not compile until it says which of its fields are floats.
    match msg {
        Message::Plan(m) => m.non_finite(),
        Message::Task(m) => m.non_finite(),
        Message::Status(m) => m.non_finite(),
        Message::Handover(m) => m.non_finite(),
        Message::Stop(_) | Message::Join(_) | Message::Leave(_) | Message::Phase(_) => None,
        Message::DriveCmd(m) => m.non_finite(),
        Message::Odometry(m) => m.non_finite(),
        Message::RangeScan(m) => m.non_finite(),
        Message::ArmCmd(m) => m.non_finite(),
        Message::ArmSensors(m) => m.non_finite(),
        Message::ArmState(m) => m.non_finite(),
        Message::ArmSetpoint(m) => m.non_finite(),
        Message::LiftCmd(m) => check("LiftCmd.height", &[m.height]),
        Message::LiftState(m) => check("LiftState", &[m.height, m.load]),
        Message::Telemetry(m) => m.non_finite(),
    }
}

/// Finiteness of every float of a payload type; returns the first offending field.
trait Finite {
    fn non_finite(&self) -> Option<&'static str>;
}

fn check(name: &'static str, values: &[f32]) -> Option<&'static str> {
    values.iter().any(|v| !v.is_finite()).then_some(name)
}

impl Finite for Pose2 {
    fn non_finite(&self) -> Option<&'static str> {
        check("pose", &[self.x, self.y, self.theta])
    }
}
impl Finite for Twist2 {
    fn non_finite(&self) -> Option<&'static str> {
        check("twist", &[self.vx, self.vy, self.omega])
    }
}
impl Finite for Wrench {
    fn non_finite(&self) -> Option<&'static str> {
        check("wrench", &[self.fx, self.fy, self.mz])
    }
}
impl Finite for ArmPose {
    fn non_finite(&self) -> Option<&'static str> {
        check("arm pose", &[self.x_a, self.y_a, self.theta_a])
    }
}
impl Finite for Stiffness {
    fn non_finite(&self) -> Option<&'static str> {
        check("stiffness", self.k.as_flattened())
    }
}

impl Finite for Plan {
    fn non_finite(&self) -> Option<&'static str> {
        self.samples
            .as_slice()
            .iter()
            .find_map(|s| s.pose.non_finite().or(s.twist.non_finite()))
            .map(|_| "Plan.samples")
    }
}
impl Finite for Task {
    fn non_finite(&self) -> Option<&'static str> {
        self.members.as_slice().iter().find_map(|m| {
            m.formation
                .non_finite()
                .map(|_| "Task.members.formation")
                .or(m.preload.non_finite().map(|_| "Task.members.preload"))
                .or(m.stiffness.non_finite().map(|_| "Task.members.stiffness"))
                .or(m
                    .force_setpoint
                    .non_finite()
                    .map(|_| "Task.members.force_setpoint"))
        })
    }
}
impl Finite for Status {
    fn non_finite(&self) -> Option<&'static str> {
        (self.pose.non_finite().map(|_| "Status.pose"))
            .or(self.twist.non_finite().map(|_| "Status.twist"))
            .or(self.arm.non_finite().map(|_| "Status.arm"))
            .or(self.wrench.non_finite().map(|_| "Status.wrench"))
    }
}
impl Finite for Handover {
    fn non_finite(&self) -> Option<&'static str> {
        match self {
            Handover::Request { obstacle, .. } => {
                check("Handover.obstacle", &[obstacle.x, obstacle.y])
            }
            Handover::Grant { .. } | Handover::Confirm { .. } => None,
        }
    }
}
impl Finite for DriveCmd {
    fn non_finite(&self) -> Option<&'static str> {
        (self.twist.non_finite().map(|_| "DriveCmd.twist")).or_else(|| {
            self.ahead
                .as_slice()
                .iter()
                .any(|t| t.non_finite().is_some())
                .then_some("DriveCmd.ahead")
        })
    }
}
impl Finite for Odometry {
    fn non_finite(&self) -> Option<&'static str> {
        (self.pose.non_finite().map(|_| "Odometry.pose"))
            .or(self.twist.non_finite().map(|_| "Odometry.twist"))
    }
}
impl Finite for RangeScan {
    fn non_finite(&self) -> Option<&'static str> {
        check(
            "RangeScan.angles",
            &[self.angle_min, self.angle_step, self.range_max],
        )
        .or(check("RangeScan.ranges", self.ranges.as_slice()))
    }
}
impl Finite for ArmCmd {
    fn non_finite(&self) -> Option<&'static str> {
        check("ArmCmd.positions", &self.positions)
    }
}
impl Finite for ArmSensors {
    fn non_finite(&self) -> Option<&'static str> {
        check("ArmSensors.positions", &self.positions)
            .or(check("ArmSensors.deflections", &self.deflections))
    }
}
impl Finite for ArmState {
    fn non_finite(&self) -> Option<&'static str> {
        (self.pose.non_finite().map(|_| "ArmState.pose"))
            .or(self.wrench.non_finite().map(|_| "ArmState.wrench"))
    }
}
impl Finite for ArmSetpoint {
    fn non_finite(&self) -> Option<&'static str> {
        (self.x0.non_finite().map(|_| "ArmSetpoint.x0"))
            .or(self.stiffness.non_finite().map(|_| "ArmSetpoint.stiffness"))
            .or(self.preload.non_finite().map(|_| "ArmSetpoint.preload"))
            .or(self.force.non_finite().map(|_| "ArmSetpoint.force"))
    }
}
impl Finite for Telemetry {
    fn non_finite(&self) -> Option<&'static str> {
        self.values
            .as_slice()
            .iter()
            .any(|v| !v.is_finite())
            .then_some("Telemetry.values")
    }
}
