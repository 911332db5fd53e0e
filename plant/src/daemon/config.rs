//! The plant daemon's configuration (TOML): team, key file, sensor and telemetry rates, and the
//! hardware ports of each robot. The world itself (robots, object, obstacles) is a separate
//! [`WorldConfig`] file.
//!
//! What it guarantees:
//! - the types serialise as well as parse, so a tool that writes daemon files (`palanquin
//!   export`) serialises a [`PlantDaemonConfig`] instead of filling a text template; a file
//!   written that way reads back to the same value, and every file accepted before the type
//!   moved here is accepted unchanged (the same keys, defaults and unknown-key refusal);
//! - [`PlantDaemonConfig::check`] and [`check_world`] refuse what the daemon cannot serve, and
//!   every error names the key (`robots[1].name`, `odometry_rate_hz`, ...);
//!   [`PlantDaemonConfig::validate`] and [`load_toml`] prefix the file as well.

use crate::WorldConfig;
use crate::config::EffectorConfig;
use palanquin_proto::message::MAX_RANGES;
use serde::{Deserialize, Serialize};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};

/// The daemon's configuration file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantDaemonConfig {
    /// Team id carried in every datagram header.
    #[serde(default = "default_team")]
    pub team: u16,
    /// Team key file (64 hex digits); relative paths are relative to the config file.
    pub key_file: PathBuf,
    /// Odometry rate per robot, Hz (default 100: the robotd loop rate, DESIGN.md).
    #[serde(default = "default_odometry_rate")]
    pub odometry_rate_hz: f64,
    /// ArmSensors rate per active arm, Hz (default 500: the arm-fw loop rate, DESIGN.md).
    #[serde(default = "default_arm_rate")]
    pub arm_sensors_rate_hz: f64,
    /// Where ground-truth Telemetry goes (none if absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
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
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotPorts {
    /// Name; must match the world's robot at the same index (checked).
    pub name: String,
    /// Locomotion port: the plant binds here; DriveCmd in.
    pub locomotion: SocketAddr,
    /// Where Odometry and RangeScan go. If absent, to the source of the last authenticated
    /// DriveCmd (a hardware port answers whoever drives it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robotd: Option<SocketAddr>,
    /// Arm port (robots with an active arm only): the plant binds here; ArmCmd in.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arm: Option<SocketAddr>,
    /// Where ArmSensors go. If absent, to the source of the last authenticated ArmCmd (then the
    /// arm-fw must be configured to speak first, which it does not: set this).
    #[serde(default, skip_serializing_if = "Option::is_none")]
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

/// The one TOML loader of every configuration file (proto's): errors name the file and the
/// key, and a non-finite number anywhere is refused.
pub use palanquin_proto::config_file::load_toml;

/// Checks that the world fits the daemon's wire (a range scan carries at most
/// [`MAX_RANGES`] beams); errors name the world's key. The world's own rules are
/// [`WorldConfig::validate`].
pub fn check_world(world: &WorldConfig) -> anyhow::Result<()> {
    for (i, r) in world.robots.iter().enumerate() {
        if let Some(rs) = &r.range_sensor
            && rs.beams as usize > MAX_RANGES
        {
            anyhow::bail!(
                "robots[{i}].range_sensor.beams = {}: the wire carries at most {MAX_RANGES} ranges",
                rs.beams
            );
        }
    }
    Ok(())
}

impl PlantDaemonConfig {
    /// A configuration with every optional key at its default.
    pub fn new(key_file: PathBuf, robots: Vec<RobotPorts>) -> Self {
        PlantDaemonConfig {
            team: default_team(),
            key_file,
            odometry_rate_hz: default_odometry_rate(),
            arm_sensors_rate_hz: default_arm_rate(),
            telemetry: None,
            telemetry_rate_hz: default_telemetry_rate(),
            wait_for_team: default_wait(),
            robots,
        }
    }

    /// Reads and validates the file `path` against `world`; errors name the file and the key.
    pub fn load(path: &Path, world: &WorldConfig) -> anyhow::Result<Self> {
        let cfg: Self = load_toml(path)?;
        cfg.validate(path, world)?;
        Ok(cfg)
    }

    /// Checks rates and that the ports match the world's robots; errors name the key.
    pub fn check(&self, world: &WorldConfig) -> anyhow::Result<()> {
        for (key, v) in [
            ("odometry_rate_hz", self.odometry_rate_hz),
            ("arm_sensors_rate_hz", self.arm_sensors_rate_hz),
            ("telemetry_rate_hz", self.telemetry_rate_hz),
        ] {
            // A rate above the physics rate could only repeat the same step's sensors.
            if !(v.is_finite() && v > 0.0 && v <= world.physics_rate_hz) {
                anyhow::bail!(
                    "{key} = {v}: must be positive and at most the physics rate ({} Hz)",
                    world.physics_rate_hz
                );
            }
        }
        if self.robots.len() != world.robots.len() {
            anyhow::bail!(
                "robots: {} entries, but the world has {} robots",
                self.robots.len(),
                world.robots.len()
            );
        }
        for (i, (p, r)) in self.robots.iter().zip(&world.robots).enumerate() {
            if p.name != r.name {
                anyhow::bail!(
                    "robots[{i}].name = {:?}, but the world's robot {i} is {:?}",
                    p.name,
                    r.name
                );
            }
            let active = matches!(r.effector, EffectorConfig::ActiveArm(_));
            if active && p.arm.is_none() {
                anyhow::bail!(
                    "robots[{i}].arm: robot {} has an active arm: give its port",
                    r.name
                );
            }
            if !active && p.arm.is_some() {
                anyhow::bail!("robots[{i}].arm: robot {} has no active arm", r.name);
            }
        }
        Ok(())
    }

    /// [`check`](Self::check), the errors prefixed with the file they came from.
    pub fn validate(&self, file: &Path, world: &WorldConfig) -> anyhow::Result<()> {
        self.check(world)
            .map_err(|e| anyhow::anyhow!("{}: {e}", file.display()))
    }
}

impl RobotPorts {
    /// The ports of a robot without an arm port; Odometry and RangeScan go to `robotd`.
    pub fn new(
        name: impl Into<String>,
        locomotion: SocketAddr,
        robotd: Option<SocketAddr>,
    ) -> Self {
        RobotPorts {
            name: name.into(),
            locomotion,
            robotd,
            arm: None,
            arm_fw: None,
        }
    }

    /// These ports with the arm port `arm` bound and ArmSensors sent to `arm_fw`.
    pub fn with_arm(mut self, arm: SocketAddr, arm_fw: Option<SocketAddr>) -> Self {
        self.arm = Some(arm);
        self.arm_fw = arm_fw;
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::paper;

    /// What `palanquin export` (cli/src/deploy.rs) writes for Exp. 1 today.
    const EXPORTED: &str = "\
# palanquin plant: the world's hardware ports (deploy.rs).
key_file = \"team.key\"
odometry_rate_hz = 100.0
arm_sensors_rate_hz = 500.0
telemetry = \"127.0.0.1:7000\"
telemetry_rate_hz = 50.0

[[robots]]
name = \"A\"
locomotion = \"127.0.0.1:7101\"
robotd = \"127.0.0.1:7211\"

[[robots]]
name = \"B\"
locomotion = \"127.0.0.1:7102\"
robotd = \"127.0.0.1:7212\"
arm = \"127.0.0.1:7112\"
arm_fw = \"127.0.0.1:7302\"
";

    fn addr(s: &str) -> SocketAddr {
        s.parse().unwrap()
    }

    fn exported() -> PlantDaemonConfig {
        PlantDaemonConfig {
            telemetry: Some(addr("127.0.0.1:7000")),
            ..PlantDaemonConfig::new(
                "team.key".into(),
                vec![
                    RobotPorts::new("A", addr("127.0.0.1:7101"), Some(addr("127.0.0.1:7211"))),
                    RobotPorts::new("B", addr("127.0.0.1:7102"), Some(addr("127.0.0.1:7212")))
                        .with_arm(addr("127.0.0.1:7112"), Some(addr("127.0.0.1:7302"))),
                ],
            )
        }
    }

    #[test]
    fn the_exported_file_parses_and_serialising_reads_back_the_same() {
        let cfg: PlantDaemonConfig = toml::from_str(EXPORTED).unwrap();
        assert_eq!(cfg, exported());
        cfg.check(&paper::exp1(3)).unwrap();
        let minimal = PlantDaemonConfig::new(
            "/etc/palanquin/team.key".into(),
            vec![RobotPorts::new("A", addr("[::1]:7101"), None)],
        );
        let odd = PlantDaemonConfig {
            team: 7,
            wait_for_team: false,
            odometry_rate_hz: 62.5,
            ..exported()
        };
        for c in [cfg, minimal, odd] {
            let text = toml::to_string(&c).unwrap();
            let back: PlantDaemonConfig = toml::from_str(&text).unwrap();
            assert_eq!(back, c, "{text}");
        }
    }

    #[test]
    fn bad_values_are_refused_naming_the_file_and_the_key() {
        let world = paper::exp1(3);
        let ok = exported();
        let file = Path::new("/etc/plant.toml");
        let with_robots = |f: &dyn Fn(&mut Vec<RobotPorts>)| {
            let mut c = ok.clone();
            f(&mut c.robots);
            c
        };
        for (bad, key) in [
            (
                PlantDaemonConfig {
                    odometry_rate_hz: 0.0,
                    ..ok.clone()
                },
                "odometry_rate_hz",
            ),
            (
                PlantDaemonConfig {
                    arm_sensors_rate_hz: 2.0 * world.physics_rate_hz,
                    ..ok.clone()
                },
                "arm_sensors_rate_hz",
            ),
            (
                PlantDaemonConfig {
                    telemetry_rate_hz: f64::NAN,
                    ..ok.clone()
                },
                "telemetry_rate_hz",
            ),
            (with_robots(&|r| r.truncate(1)), "robots:"),
            (with_robots(&|r| r[1].name = "C".into()), "robots[1].name"),
            (with_robots(&|r| r[1].arm = None), "robots[1].arm"),
            (
                with_robots(&|r| r[0].arm = Some(addr("127.0.0.1:7111"))),
                "robots[0].arm",
            ),
        ] {
            let e = bad.validate(file, &world).unwrap_err().to_string();
            assert!(e.starts_with("/etc/plant.toml: "), "{e}");
            assert!(e.contains(key), "{key}: {e}");
        }
        let unknown = format!("speed = 3\n{EXPORTED}");
        let e = toml::from_str::<PlantDaemonConfig>(&unknown).unwrap_err();
        assert!(e.to_string().contains("speed"), "{e}");
    }

    #[test]
    fn a_world_whose_scan_does_not_fit_the_wire_is_refused_naming_the_beams() {
        let mut world = paper::exp1(3);
        check_world(&world).unwrap();
        let rs = world.robots[0].range_sensor.as_mut().expect("A scans");
        rs.beams = MAX_RANGES as u32 + 1;
        let e = check_world(&world).unwrap_err().to_string();
        assert!(e.contains("robots[0].range_sensor.beams"), "{e}");
    }

    #[test]
    fn load_names_the_file_that_cannot_be_read_or_parsed() {
        let dir = std::env::temp_dir().join(format!("palanquin-plant-cfg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let world = paper::exp1(3);
        let path = dir.join("plant.toml");
        let e = PlantDaemonConfig::load(&path, &world)
            .unwrap_err()
            .to_string();
        assert!(e.contains("plant.toml: cannot read"), "{e}");
        std::fs::write(&path, EXPORTED.replace("key_file", "keyfile")).unwrap();
        let e = PlantDaemonConfig::load(&path, &world)
            .unwrap_err()
            .to_string();
        assert!(e.contains("plant.toml") && e.contains("keyfile"), "{e}");
        std::fs::write(&path, EXPORTED.replace("\"B\"", "\"C\"")).unwrap();
        let e = PlantDaemonConfig::load(&path, &world)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("plant.toml") && e.contains("robots[1].name"),
            "{e}"
        );
        std::fs::write(&path, EXPORTED).unwrap();
        assert_eq!(PlantDaemonConfig::load(&path, &world).unwrap(), exported());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
