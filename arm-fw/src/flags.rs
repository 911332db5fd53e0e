//! Fault and status flags of the arm controller: a `u16` bit set (bitflags-like, no dependency),
//! stable bit positions so the value can travel in a report datagram.

use core::fmt;
use core::ops::{BitAnd, BitOr, BitOrAssign};

/// A set of [`ArmFlags`] bits. Bit positions are part of the wire contract: never renumber.
#[derive(Clone, Copy, Default, PartialEq, Eq, Hash)]
pub struct ArmFlags(pub u16);

impl ArmFlags {
    /// Some measured actuator is within `near_limit_margin` of a stroke end (near workspace
    /// limit): the look-ahead controller should bring the arm back towards home.
    pub const NEAR_LIMIT: ArmFlags = ArmFlags(1 << 0);
    /// Some measured actuator sits at (or beyond) its soft stroke limit: it cannot travel
    /// further that way.
    pub const AT_STROKE_END: ArmFlags = ArmFlags(1 << 1);
    /// Sensor readings are implausible (NaN, out of physical range, or limb lengths that match
    /// no pose in the workspace). The output is the safe hold.
    pub const SENSORS_IMPLAUSIBLE: ArmFlags = ArmFlags(1 << 2);
    /// Forward kinematics failed. The output is the safe hold.
    pub const FK_FAILED: ArmFlags = ArmFlags(1 << 3);
    /// Some limit shaped the output this step (any of the three below).
    pub const SATURATED: ArmFlags = ArmFlags(1 << 4);
    /// A command was clamped to the actuator's soft stroke limits.
    pub const STROKE_LIMITED: ArmFlags = ArmFlags(1 << 5);
    /// A command was rate limited to the actuator's maximum speed.
    pub const SPEED_LIMITED: ArmFlags = ArmFlags(1 << 6);
    /// The force integrator hit its clamp or was frozen by anti-windup.
    pub const INTEGRATOR_LIMITED: ArmFlags = ArmFlags(1 << 7);
    /// The output is the safe hold (last valid actuator command).
    pub const SAFE_HOLD: ArmFlags = ArmFlags(1 << 8);
    /// The setpoint given this step failed validation; the last accepted one is in force.
    pub const SETPOINT_REJECTED: ArmFlags = ArmFlags(1 << 9);
    /// `dt` was not finite, not positive, or longer than `max_dt`. The output is the safe hold.
    pub const BAD_DT: ArmFlags = ArmFlags(1 << 10);
    /// The Jacobian was too badly conditioned to compute limb forces. Safe hold.
    pub const SINGULAR: ArmFlags = ArmFlags(1 << 11);

    const NAMES: [(ArmFlags, &'static str); 12] = [
        (Self::NEAR_LIMIT, "NEAR_LIMIT"),
        (Self::AT_STROKE_END, "AT_STROKE_END"),
        (Self::SENSORS_IMPLAUSIBLE, "SENSORS_IMPLAUSIBLE"),
        (Self::FK_FAILED, "FK_FAILED"),
        (Self::SATURATED, "SATURATED"),
        (Self::STROKE_LIMITED, "STROKE_LIMITED"),
        (Self::SPEED_LIMITED, "SPEED_LIMITED"),
        (Self::INTEGRATOR_LIMITED, "INTEGRATOR_LIMITED"),
        (Self::SAFE_HOLD, "SAFE_HOLD"),
        (Self::SETPOINT_REJECTED, "SETPOINT_REJECTED"),
        (Self::BAD_DT, "BAD_DT"),
        (Self::SINGULAR, "SINGULAR"),
    ];

    /// No flag set.
    pub const fn empty() -> Self {
        ArmFlags(0)
    }
    /// Every defined flag.
    pub const fn all() -> Self {
        ArmFlags((1 << 12) - 1)
    }
    /// Raw bits.
    pub const fn bits(self) -> u16 {
        self.0
    }
    /// From raw bits, dropping undefined ones (a newer sender may define more).
    pub const fn from_bits_truncate(bits: u16) -> Self {
        ArmFlags(bits & Self::all().0)
    }
    /// True when no flag is set.
    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }
    /// True when every flag of `other` is set in `self`.
    pub const fn contains(self, other: ArmFlags) -> bool {
        self.0 & other.0 == other.0
    }
    /// True when any flag of `other` is set in `self`.
    pub const fn intersects(self, other: ArmFlags) -> bool {
        self.0 & other.0 != 0
    }
    /// Sets the flags of `other`.
    pub fn insert(&mut self, other: ArmFlags) {
        self.0 |= other.0;
    }
    /// True when the output was the safe hold for any reason.
    pub const fn is_fault(self) -> bool {
        self.contains(Self::SAFE_HOLD)
    }
}

impl BitOr for ArmFlags {
    type Output = ArmFlags;
    fn bitor(self, rhs: ArmFlags) -> ArmFlags {
        ArmFlags(self.0 | rhs.0)
    }
}

impl BitOrAssign for ArmFlags {
    fn bitor_assign(&mut self, rhs: ArmFlags) {
        self.0 |= rhs.0;
    }
}

impl BitAnd for ArmFlags {
    type Output = ArmFlags;
    fn bitand(self, rhs: ArmFlags) -> ArmFlags {
        ArmFlags(self.0 & rhs.0)
    }
}

impl fmt::Debug for ArmFlags {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "ArmFlags({self})")
    }
}

/// `NAME|NAME`, or `-` when empty.
impl fmt::Display for ArmFlags {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_empty() {
            return f.write_str("-");
        }
        let mut first = true;
        for (flag, name) in Self::NAMES {
            if self.contains(flag) {
                if !first {
                    f.write_str("|")?;
                }
                f.write_str(name)?;
                first = false;
            }
        }
        let unknown = self.0 & !Self::all().0;
        if unknown != 0 {
            if !first {
                f.write_str("|")?;
            }
            write!(f, "0x{unknown:04x}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use std::string::ToString;

    #[test]
    fn bits_are_distinct_and_named() {
        let mut seen = 0u16;
        for (flag, _) in ArmFlags::NAMES {
            assert_eq!(flag.0.count_ones(), 1);
            assert_eq!(seen & flag.0, 0, "bit reused");
            seen |= flag.0;
        }
        assert_eq!(seen, ArmFlags::all().0);
    }

    #[test]
    fn display_lists_set_flags() {
        let f = ArmFlags::SAFE_HOLD | ArmFlags::FK_FAILED;
        assert_eq!(f.to_string(), "FK_FAILED|SAFE_HOLD");
        assert_eq!(ArmFlags::empty().to_string(), "-");
        assert_eq!(ArmFlags(1 << 15).to_string(), "0x8000");
        assert!(f.contains(ArmFlags::FK_FAILED) && !f.contains(ArmFlags::BAD_DT));
        assert!(f.is_fault());
        assert_eq!(ArmFlags::from_bits_truncate(0xffff), ArmFlags::all());
    }
}
