//! The arm-fw daemon's configuration (TOML): ids, addresses, rates, watchdogs and the arm's
//! geometry (the same keys as the plant's `[robots.effector.active_arm.geometry]`).
//!
//! The types serialise as well as parse, so a tool that writes daemon files (`palanquin
//! export`) serialises an [`ArmFwConfig`] instead of filling a text template; a file written
//! that way reads back to the same value.

use crate::ids::arm_fw_id;
use crate::runtime::ArmRuntimeConfig;
use crate::{ArmControlConfig, ArmGeometry};
use serde::{Deserialize, Serialize};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
// The crate is no_std; this module is the daemon's and has std.
use std::prelude::rust_2024::*;

/// The daemon's configuration file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmFwConfig {
    /// Member id of the robot this arm belongs to (its robotd's id), 1..=255.
    pub member: u16,
    /// Team id.
    #[serde(default = "default_team")]
    pub team: u16,
    /// Team key file (64 hex digits); relative to the config file.
    pub key_file: PathBuf,
    /// The arm-fw binds here; ArmSensors (from the plant) and ArmSetpoint (from robotd) in.
    pub bind: SocketAddr,
    /// The plant's arm port: ArmCmd goes there.
    pub plant: SocketAddr,
    /// robotd's arm-fw port: ArmState goes there.
    pub robotd: SocketAddr,
    /// Control loop rate, Hz (default 500, DESIGN.md).
    #[serde(default = "default_loop_rate")]
    pub loop_rate_hz: f64,
    /// ArmState rate to robotd, Hz (default 100, at least robotd's loop rate).
    #[serde(default = "default_state_rate")]
    pub state_rate_hz: f64,
    /// Sensors older than this (s) mean the plant is silent: the controller is not stepped,
    /// the last actuator command is held and ArmState carries SENSOR (default 0.05 s: 25
    /// sensor periods).
    #[serde(default = "default_plant_timeout")]
    pub plant_timeout_s: f64,
    /// A set point older than this (s) means robotd is silent: the set point's squeeze is held
    /// under force control (releasing it would drop the object, see
    /// [`hold_squeeze`](crate::hold_squeeze)) and ArmState carries SETPOINT_TIMEOUT (default
    /// 0.1 s: ten robotd periods).
    #[serde(default = "default_setpoint_timeout")]
    pub setpoint_timeout_s: f64,
    /// Arm geometry; default: the testbed arm ([`ArmGeometry::testbed`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub geometry: Option<ArmGeometry>,
}

fn default_team() -> u16 {
    1
}
fn default_loop_rate() -> f64 {
    500.0
}
fn default_state_rate() -> f64 {
    100.0
}
fn default_plant_timeout() -> f64 {
    0.05
}
fn default_setpoint_timeout() -> f64 {
    0.1
}

/// The one TOML loader of every configuration file (proto's): errors name the file and the
/// key, and a non-finite number anywhere is refused.
pub use palanquin_proto::config_file::load_toml;

impl ArmFwConfig {
    /// A configuration with every optional key at its default.
    pub fn new(
        member: u16,
        key_file: PathBuf,
        bind: SocketAddr,
        plant: SocketAddr,
        robotd: SocketAddr,
    ) -> Self {
        ArmFwConfig {
            member,
            team: default_team(),
            key_file,
            bind,
            plant,
            robotd,
            loop_rate_hz: default_loop_rate(),
            state_rate_hz: default_state_rate(),
            plant_timeout_s: default_plant_timeout(),
            setpoint_timeout_s: default_setpoint_timeout(),
            geometry: None,
        }
    }

    /// Checks ids, rates, timeouts and the geometry; errors name the key.
    pub fn check(&self) -> anyhow::Result<()> {
        if self.member == 0 || self.member > 255 {
            anyhow::bail!("member = {}: must be 1..=255", self.member);
        }
        for (key, v) in [
            ("loop_rate_hz", self.loop_rate_hz),
            ("state_rate_hz", self.state_rate_hz),
            ("plant_timeout_s", self.plant_timeout_s),
            ("setpoint_timeout_s", self.setpoint_timeout_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                anyhow::bail!("{key} = {v}: must be a positive number");
            }
        }
        if self.state_rate_hz > self.loop_rate_hz {
            anyhow::bail!(
                "state_rate_hz = {}: at most loop_rate_hz ({})",
                self.state_rate_hz,
                self.loop_rate_hz
            );
        }
        ArmControlConfig::default()
            .validate(&self.geometry())
            .map_err(|e| anyhow::anyhow!("geometry: {e}"))
    }

    /// [`check`](Self::check), the errors prefixed with the file they came from.
    pub fn validate(&self, file: &Path) -> anyhow::Result<()> {
        self.check()
            .map_err(|e| anyhow::anyhow!("{}: {e}", file.display()))
    }

    /// The arm's geometry: the `[geometry]` table, or the testbed arm.
    pub fn geometry(&self) -> ArmGeometry {
        self.geometry.unwrap_or(ArmGeometry::testbed())
    }

    /// This daemon's sender id on the hardware links.
    pub fn sender_id(&self) -> u16 {
        arm_fw_id(self.member)
    }

    /// The control loop's period (ns), as the loop thread sleeps it.
    pub fn period_ns(&self) -> u64 {
        (1e9 / self.loop_rate_hz).round() as u64
    }

    /// The runtime's timing from the rates and timeouts.
    pub fn runtime(&self) -> ArmRuntimeConfig {
        ArmRuntimeConfig::from_rates(
            self.loop_rate_hz,
            self.state_rate_hz,
            self.plant_timeout_s,
            self.setpoint_timeout_s,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::format;

    fn minimal() -> &'static str {
        "member = 2\nkey_file = \"team.key\"\nbind = \"127.0.0.1:7301\"\n\
         plant = \"127.0.0.1:7102\"\nrobotd = \"127.0.0.1:7212\"\n"
    }

    #[test]
    fn defaults_fill_a_minimal_file_and_serialising_reads_back_the_same() {
        let cfg: ArmFwConfig = toml::from_str(minimal()).unwrap();
        let built = ArmFwConfig::new(
            2,
            "team.key".into(),
            "127.0.0.1:7301".parse().unwrap(),
            "127.0.0.1:7102".parse().unwrap(),
            "127.0.0.1:7212".parse().unwrap(),
        );
        assert_eq!(cfg, built);
        cfg.check().unwrap();
        assert_eq!(cfg.sender_id(), 258);
        assert_eq!(cfg.period_ns(), 2_000_000);
        assert_eq!(cfg.runtime(), ArmRuntimeConfig::default());
        for c in [
            cfg.clone(),
            ArmFwConfig {
                geometry: Some(ArmGeometry {
                    spring_k: 4000.0,
                    ..ArmGeometry::testbed()
                }),
                loop_rate_hz: 250.0,
                ..cfg
            },
        ] {
            let text = toml::to_string(&c).unwrap();
            let back: ArmFwConfig = toml::from_str(&text).unwrap();
            assert_eq!(back, c, "{text}");
        }
    }

    #[test]
    fn bad_values_are_refused_naming_the_file_and_the_key() {
        let ok: ArmFwConfig = toml::from_str(minimal()).unwrap();
        let file = Path::new("/etc/arm-fw.toml");
        for (bad, key) in [
            (
                ArmFwConfig {
                    member: 0,
                    ..ok.clone()
                },
                "member",
            ),
            (
                ArmFwConfig {
                    plant_timeout_s: f64::NAN,
                    ..ok.clone()
                },
                "plant_timeout_s",
            ),
            (
                ArmFwConfig {
                    state_rate_hz: 1000.0,
                    ..ok.clone()
                },
                "state_rate_hz",
            ),
            (
                ArmFwConfig {
                    geometry: Some(ArmGeometry {
                        stroke: [0.2, 0.1],
                        ..ArmGeometry::testbed()
                    }),
                    ..ok.clone()
                },
                "geometry",
            ),
        ] {
            let e = bad.validate(file).unwrap_err().to_string();
            assert!(e.starts_with("/etc/arm-fw.toml: "), "{e}");
            assert!(e.contains(key), "{key}: {e}");
        }
        let unknown = format!("{}speed = 3\n", minimal());
        assert!(toml::from_str::<ArmFwConfig>(&unknown).is_err());
    }
}
