//! Conversions between the control core's types (f64, SI) and the wire's messages (proto):
//! the set point robotd sends and the state report it receives. Shared by the `arm-fw` daemon
//! and `palanquin sim`, so both speak the same fault mapping.

use crate::{ArmFlags, ArmMode, ArmReport, ArmSetpoint};
use palanquin_proto::message as m;

/// A palm pose as the wire's `ArmPose`.
pub fn pose_to_wire(p: [f64; 3]) -> m::ArmPose {
    m::ArmPose {
        x_a: p[0] as f32,
        y_a: p[1] as f32,
        theta_a: p[2] as f32,
    }
}

/// The wire's set point as the core's.
pub fn setpoint_from_wire(sp: &m::ArmSetpoint) -> ArmSetpoint {
    let w = |w: &m::Wrench| [w.fx as f64, w.fy as f64, w.mz as f64];
    ArmSetpoint {
        mode: match sp.mode {
            m::ArmMode::Stiffness => ArmMode::Stiffness,
            m::ArmMode::Force => ArmMode::Force,
            m::ArmMode::Passive => ArmMode::Passive,
        },
        x0: [sp.x0.x_a as f64, sp.x0.y_a as f64, sp.x0.theta_a as f64],
        stiffness: sp.stiffness.k.map(|r| r.map(|v| v as f64)),
        preload: w(&sp.preload),
        f_des: w(&sp.force),
    }
}

/// The core's report as the wire's `ArmState`: a stroke end is `STROKE_LIMIT`; implausible
/// sensors, a failed forward kinematics or a singular arm are `SENSOR`.
pub fn state_to_wire(r: &ArmReport) -> m::ArmState {
    let mut faults = m::ArmFaults::empty();
    if r.flags.contains(ArmFlags::AT_STROKE_END) {
        faults.insert(m::ArmFaults::STROKE_LIMIT);
    }
    if r.flags
        .intersects(ArmFlags::SENSORS_IMPLAUSIBLE | ArmFlags::FK_FAILED | ArmFlags::SINGULAR)
    {
        faults.insert(m::ArmFaults::SENSOR);
    }
    m::ArmState {
        pose: pose_to_wire(r.pose),
        wrench: m::Wrench {
            fx: r.wrench[0] as f32,
            fy: r.wrench[1] as f32,
            mz: r.wrench[2] as f32,
        },
        mode: match r.mode {
            ArmMode::Stiffness => m::ArmMode::Stiffness,
            ArmMode::Force => m::ArmMode::Force,
            ArmMode::Passive => m::ArmMode::Passive,
        },
        faults,
    }
}
