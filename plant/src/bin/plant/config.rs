//! The plant daemon's own configuration (TOML): team, key, rates and the per-robot hardware
//! ports. The world itself (robots, object, obstacles) is a separate [`WorldConfig`] file.
//!
//! [`WorldConfig`]: palanquin_plant::WorldConfig

use serde::Deserialize;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};

/// The sender ids of every hardware link (proto's one numbering). Documented in the daemon's
/// `--help`.
pub use palanquin_proto::ids::{ARM_FW_ID_BASE, PLANT_ID};

/// The daemon's configuration file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantDaemonConfig {
    /// Team id carried in every datagram header.
    #[serde(default = "default_team")]
    pub team: u16,
    /// Team key file (64 hex digits); relative paths are relative to the config file.
    pub key_file: PathBuf,
    /// Odometry rate per robot, Hz (default 100: the robotd loop rate).
    #[serde(default = "default_odometry_rate")]
    pub odometry_rate_hz: f64,
    /// ArmSensors rate per active arm, Hz (default 500: the arm-fw loop rate).
    #[serde(default = "default_arm_rate")]
    pub arm_sensors_rate_hz: f64,
    /// Where ground-truth Telemetry goes (none if absent).
    #[serde(default)]
    pub telemetry: Option<SocketAddr>,
    /// Ground-truth rate, Hz (default 50).
    #[serde(default = "default_telemetry_rate")]
    pub telemetry_rate_hz: f64,
    /// Hold physics until every robot has sent a DriveCmd and every active arm an ArmCmd
    /// (default true): the object rests where the set-up puts it until the team is there to
    /// take it, as a real team's object rests on its stand until the grasp closes. Sensors
    /// are published meanwhile (at plant time 0).
    #[serde(default = "default_wait")]
    pub wait_for_team: bool,
    /// One entry per robot of the world, in the world's order (member id = index + 1).
    pub robots: Vec<RobotPorts>,
}

/// The hardware ports of one robot.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotPorts {
    /// Name; must match the world's robot at the same index (checked).
    pub name: String,
    /// Locomotion port: the plant binds here; DriveCmd in.
    pub locomotion: SocketAddr,
    /// Where Odometry and RangeScan go. If absent, to the source of the last authenticated
    /// DriveCmd (a hardware port answers whoever drives it).
    #[serde(default)]
    pub robotd: Option<SocketAddr>,
    /// Arm port (robots with an active arm only): the plant binds here; ArmCmd in.
    #[serde(default)]
    pub arm: Option<SocketAddr>,
    /// Where ArmSensors go. If absent, to the source of the last authenticated ArmCmd (then the
    /// arm-fw must be configured to speak first, which it does not: set this).
    #[serde(default)]
    pub arm_fw: Option<SocketAddr>,
}

fn default_wait() -> bool {
    true
}
fn default_team() -> u16 {
    1
}
fn default_odometry_rate() -> f64 {
    100.0
}
fn default_arm_rate() -> f64 {
    500.0
}
fn default_telemetry_rate() -> f64 {
    50.0
}

/// Reads a TOML file into `T`; errors name the file, and the key and line (from toml).
pub fn load_toml<T: serde::de::DeserializeOwned>(path: &Path) -> anyhow::Result<T> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| anyhow::anyhow!("{}: cannot read: {e}", path.display()))?;
    toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

impl PlantDaemonConfig {
    /// Checks rates and that the ports match the world's robots.
    pub fn validate(
        &self,
        file: &Path,
        world: &palanquin_plant::WorldConfig,
    ) -> anyhow::Result<()> {
        let f = file.display();
        for (key, v) in [
            ("odometry_rate_hz", self.odometry_rate_hz),
            ("arm_sensors_rate_hz", self.arm_sensors_rate_hz),
            ("telemetry_rate_hz", self.telemetry_rate_hz),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= world.physics_rate_hz) {
                anyhow::bail!(
                    "{f}: {key} = {v}: must be positive and at most the physics rate ({} Hz)",
                    world.physics_rate_hz
                );
            }
        }
        if self.robots.len() != world.robots.len() {
            anyhow::bail!(
                "{f}: robots: {} entries, but the world has {} robots",
                self.robots.len(),
                world.robots.len()
            );
        }
        for (i, (p, r)) in self.robots.iter().zip(&world.robots).enumerate() {
            if p.name != r.name {
                anyhow::bail!(
                    "{f}: robots[{i}].name = {:?}, but the world's robot {i} is {:?}",
                    p.name,
                    r.name
                );
            }
            let active = matches!(
                r.effector,
                palanquin_plant::config::EffectorConfig::ActiveArm(_)
            );
            if active && p.arm.is_none() {
                anyhow::bail!(
                    "{f}: robots[{i}].arm: robot {} has an active arm: give its port",
                    r.name
                );
            }
            if !active && p.arm.is_some() {
                anyhow::bail!("{f}: robots[{i}].arm: robot {} has no active arm", r.name);
            }
        }
        Ok(())
    }
}
