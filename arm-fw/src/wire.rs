//! Conversions between the control core's types (f64, SI) and the wire's messages (proto):
//! the set point robotd sends and the state report it receives, the plant's sensors and the
//! actuator command. Shared by the `arm-fw` daemon and `palanquin sim`, so both speak the same
//! fault mapping.

use crate::{ArmCommand, ArmFlags, ArmMode, ArmReport, ArmSensors, ArmSetpoint, ArmStatus};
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

/// The runtime's status as the wire's `ArmState`: the report's state ([`state_to_wire`]), or
/// passive at home with no faults before the first step; a silent plant adds `SENSOR`, a
/// timed-out set point `SETPOINT_TIMEOUT`.
pub fn status_to_wire(s: &ArmStatus) -> m::ArmState {
    let mut st = s.report.as_ref().map_or(
        m::ArmState {
            pose: pose_to_wire(s.home),
            wrench: m::Wrench::default(),
            mode: m::ArmMode::Passive,
            faults: m::ArmFaults::empty(),
        },
        state_to_wire,
    );
    if s.plant_silent {
        st.faults.insert(m::ArmFaults::SENSOR);
    }
    if s.setpoint_timeout {
        st.faults.insert(m::ArmFaults::SETPOINT_TIMEOUT);
    }
    st
}

/// The plant's `ArmSensors` as the core's (f32 widened exactly to f64).
pub fn sensors_from_wire(s: &m::ArmSensors) -> ArmSensors {
    ArmSensors {
        actuator_pos: s.positions.map(f64::from),
        spring_deflection: s.deflections.map(f64::from),
    }
}

/// The core's actuator command as the wire's `ArmCmd` (rounded to f32).
pub fn command_to_wire(c: &ArmCommand) -> m::ArmCmd {
    m::ArmCmd {
        positions: c.actuator_pos.map(|v| v as f32),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ArmGeometry;

    #[test]
    fn status_faults_add_the_runtimes_conditions_to_the_reports() {
        let g = ArmGeometry::testbed();
        let before = ArmStatus {
            report: None,
            home: g.home,
            plant_silent: false,
            setpoint_timeout: false,
        };
        let st = status_to_wire(&before);
        assert_eq!(st.mode, m::ArmMode::Passive);
        assert_eq!(st.pose, pose_to_wire(g.home));
        assert_eq!(st.faults, m::ArmFaults::empty());
        let both = status_to_wire(&ArmStatus {
            plant_silent: true,
            setpoint_timeout: true,
            ..before
        });
        assert!(both.faults.contains(m::ArmFaults::SENSOR));
        assert!(both.faults.contains(m::ArmFaults::SETPOINT_TIMEOUT));
        let only_timeout = status_to_wire(&ArmStatus {
            setpoint_timeout: true,
            ..before
        });
        assert!(!only_timeout.faults.contains(m::ArmFaults::SENSOR));
    }
}
