//! The arm-fw daemon's configuration (TOML): ids, addresses, rates, watchdogs and the arm's
//! geometry (the same keys as the plant's `[robots.effector.active_arm.geometry]`).

use palanquin_arm_fw::ArmGeometry;
use serde::Deserialize;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};

/// Sender id of the plant on the hardware links.
pub const PLANT_ID: u16 = 512;
/// arm-fw of member `n` sends as `ARM_FW_ID_BASE + n`.
pub const ARM_FW_ID_BASE: u16 = 256;

/// The daemon's configuration file.
#[derive(Clone, Debug, Deserialize)]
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
    /// A set point older than this (s) means robotd is silent: the last set point stays in
    /// force (releasing the squeeze would drop the object) and ArmState carries
    /// SETPOINT_TIMEOUT (default 0.1 s: ten robotd periods).
    #[serde(default = "default_setpoint_timeout")]
    pub setpoint_timeout_s: f64,
    /// Arm geometry; default: the testbed arm (palanquin_arm_fw::ArmGeometry::testbed).
    #[serde(default)]
    pub geometry: Option<GeometryConfig>,
}

/// The arm's geometry (m, N/m, m/s; see palanquin_arm_fw::ArmGeometry).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GeometryConfig {
    /// Base attachment points, arm frame.
    pub base: [[f64; 2]; 3],
    /// Palm attachment points, palm frame.
    pub palm: [[f64; 2]; 3],
    /// Home pose (x_a, y_a, theta_a).
    pub home: [f64; 3],
    /// Series spring stiffness.
    pub spring_k: f64,
    /// Limb length beyond the actuator with the spring relaxed.
    pub spring_free_length: f64,
    /// Actuator stroke [min, max].
    pub stroke: [f64; 2],
    /// Actuator speed limit.
    pub max_speed: f64,
}

impl From<&GeometryConfig> for ArmGeometry {
    fn from(g: &GeometryConfig) -> Self {
        ArmGeometry {
            base: g.base,
            palm: g.palm,
            home: g.home,
            spring_k: g.spring_k,
            spring_free_length: g.spring_free_length,
            stroke: g.stroke,
            max_speed: g.max_speed,
        }
    }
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

/// Reads a TOML file into `T`; errors name the file, and the key and line (from toml).
pub fn load_toml<T: serde::de::DeserializeOwned>(path: &Path) -> anyhow::Result<T> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| anyhow::anyhow!("{}: cannot read: {e}", path.display()))?;
    toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

impl ArmFwConfig {
    /// Checks ids, rates and timeouts; errors name the file and the key.
    pub fn validate(&self, file: &Path) -> anyhow::Result<()> {
        let f = file.display();
        if self.member == 0 || self.member > 255 {
            anyhow::bail!("{f}: member = {}: must be 1..=255", self.member);
        }
        for (key, v) in [
            ("loop_rate_hz", self.loop_rate_hz),
            ("state_rate_hz", self.state_rate_hz),
            ("plant_timeout_s", self.plant_timeout_s),
            ("setpoint_timeout_s", self.setpoint_timeout_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                anyhow::bail!("{f}: {key} = {v}: must be a positive number");
            }
        }
        if self.state_rate_hz > self.loop_rate_hz {
            anyhow::bail!(
                "{f}: state_rate_hz = {}: at most loop_rate_hz ({})",
                self.state_rate_hz,
                self.loop_rate_hz
            );
        }
        Ok(())
    }
}
