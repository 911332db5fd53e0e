//! A team as daemons: every daemon's configuration file, its command line and its host.
//!
//! [`plan`] turns a scenario's [`Team`] and a [`Layout`] (which host runs what, the port block)
//! into a [`Deployment`]: the files (world, plant, arm-fw, robotd and netsim configurations)
//! and one [`DaemonSpec`] per process. `palanquin run` writes it into its output folder and
//! starts every daemon on loopback; `palanquin export` writes it with a start script for
//! separate machines, or laid out for containers ([`crate::compose::layout`]: a robot's own
//! daemons on its loopback, its hardware links on a network of their own) with a compose
//! file. The key file is written by the caller.
//!
//! Ports ([`Ports`]), from the layout's `base_port` (default 7000), member `n` = 1, 2, ...,
//! N, with the stride `S` = 10 (N / 10 + 1) (10 up to 9 members, 70 for 64, 260 for 254):
//!
//! | port            | who binds it  | what arrives                                   |
//! |-----------------|---------------|------------------------------------------------|
//! | base            | collector     | Telemetry (plant truth, robotd state)          |
//! | base + S + n    | plant         | DriveCmd of member n (its locomotion port)     |
//! | base + 2 S + n  | plant         | ArmCmd of member n (its arm port)              |
//! | base + 3 S + n  | robotd n      | team bus                                       |
//! | base + 4 S + n  | robotd n      | Odometry, RangeScan, ArmState (hardware port)  |
//! | base + 5 S + n  | arm-fw n      | ArmSensors, ArmSetpoint                        |
//! | base + 6 S + n  | netsim        | team bus datagrams for n (with netsim), from any member: netsim tells the sender by its source port |
//!
//! The block is 7 S ports: 70 for up to 9 members, 490 for 64, 1820 for 254.

use crate::scenario::Scenario;
use crate::team::Team;
use palanquin_arm_fw::daemon::ArmFwConfig;
use palanquin_netsim::config::{DirectionConfig, Impairment};
use palanquin_netsim::proxy::config::{
    Directions, LinkConfig as ProxyLink, ProxyConfig, RuleConfig,
};
use palanquin_plant::config::EffectorConfig;
use palanquin_plant::daemon::{PlantDaemonConfig, RobotPorts};
use palanquin_robot::config::{ArmFwLink, BusConfig, Multicast, Peer, PlantLink, RobotdConfig};
use std::fmt::Write as _;
use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Why a team cannot be laid out.
#[derive(Debug, Error)]
pub enum DeployError {
    /// Ports or hosts do not fit.
    #[error("{0}")]
    Layout(String),
    /// A generated configuration failed its own validation (a bug, reported plainly).
    #[error("{file}: {message}")]
    Invalid {
        /// The file.
        file: String,
        /// What is wrong.
        message: String,
    },
}

/// Where the daemons run.
#[derive(Clone, Debug)]
pub struct Layout {
    /// First port of the block (see the module docs).
    pub base_port: u16,
    /// The plant's host.
    pub plant_host: IpAddr,
    /// Each robot's host (robotd and its arm-fw), in the world's order.
    pub robot_hosts: Vec<IpAddr>,
    /// The host of the telemetry collector (`palanquin run`), if any.
    pub collector_host: Option<IpAddr>,
    /// The host of netsim on the team bus, if it is used.
    pub netsim_host: Option<IpAddr>,
    /// Bind 0.0.0.0 instead of the host's own address (containers behind NAT).
    pub bind_any: bool,
    /// robotd gives up after this long, s (none: only on a stop).
    pub robotd_duration_s: Option<f64>,
    /// Real-time priority for every loop (`--rt`).
    pub rt: Option<u8>,
    /// The team bus's multicast group, if broadcasts go to one (`--multicast`; each robot
    /// joins it on its host's address).
    pub multicast: Option<std::net::SocketAddrV4>,
    /// Where the plant reaches each robot (its hardware links), when that is not its team-bus
    /// address: a container on a hardware network of its own (`--compose`). `None`: the robot
    /// hosts.
    pub hardware_hosts: Option<Vec<IpAddr>>,
    /// A robot's own daemons (robotd and arm-fw) talk on 127.0.0.1 (one container per robot)
    /// instead of the robot's host address.
    pub group_loopback: bool,
    /// Every robotd records its part of the run (`robotd-<name>.mcap` in its folder, see
    /// [`record_part`]).
    pub record: bool,
}

/// The recording part daemon `name` (`robotd-B`, `arm-fw-B`) writes when the layout records.
pub fn record_part(name: &str) -> String {
    format!("{name}.mcap")
}

/// Whether daemon program `program` records a part (the cores: robotd and arm-fw).
pub fn records(program: &str) -> bool {
    matches!(program, "robotd" | "arm-fw")
}

impl Layout {
    /// Everything on loopback.
    pub fn loopback(base_port: u16, robots: usize) -> Self {
        let lo = IpAddr::V4(Ipv4Addr::LOCALHOST);
        Layout {
            base_port,
            plant_host: lo,
            robot_hosts: vec![lo; robots],
            collector_host: Some(lo),
            netsim_host: None,
            bind_any: false,
            robotd_duration_s: None,
            rt: None,
            multicast: None,
            hardware_hosts: None,
            group_loopback: false,
            record: false,
        }
    }

    fn at(&self, host: IpAddr, offset: u16) -> SocketAddr {
        SocketAddr::new(host, self.base_port + offset)
    }

    fn bind(&self, host: IpAddr, offset: u16) -> SocketAddr {
        let h = if self.bind_any {
            IpAddr::V4(Ipv4Addr::UNSPECIFIED)
        } else {
            host
        };
        self.at(h, offset)
    }
}

/// The port layout of a team (module docs): offsets from the base port.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Ports {
    stride: u16,
}

/// What a port of [`Ports`] receives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PortKind {
    /// The plant's DriveCmd port of a member.
    Drive = 1,
    /// The plant's ArmCmd port of a member.
    Arm = 2,
    /// A robotd's team bus.
    Bus = 3,
    /// A robotd's hardware port (Odometry, RangeScan, ArmState).
    Hardware = 4,
    /// An arm-fw's port (ArmSensors, ArmSetpoint).
    ArmFw = 5,
    /// netsim's port for the bus datagrams to a member.
    Netsim = 6,
}

impl PortKind {
    /// Every kind.
    pub const ALL: [PortKind; 6] = [
        PortKind::Drive,
        PortKind::Arm,
        PortKind::Bus,
        PortKind::Hardware,
        PortKind::ArmFw,
        PortKind::Netsim,
    ];
}

impl Ports {
    /// The most members a layout serves: member ids are 1..=254, arm-fw's sender ids
    /// 256 + n stay below the plant's 512.
    pub const MAX_MEMBERS: usize = 254;

    /// The layout of a team of `members`.
    pub fn for_team(members: usize) -> Result<Self, DeployError> {
        if members == 0 || members > Self::MAX_MEMBERS {
            return Err(DeployError::Layout(format!(
                "{members} robots: the port layout serves 1 to {}",
                Self::MAX_MEMBERS
            )));
        }
        Ok(Ports {
            stride: 10 * (members as u16 / 10 + 1),
        })
    }

    /// Ports the block spans from the base (the collector's port included).
    pub fn block(&self) -> u32 {
        7 * u32::from(self.stride)
    }

    /// The offset of member `n`'s (1-based) port of `kind`.
    pub fn offset(&self, kind: PortKind, n: u16) -> u16 {
        kind as u16 * self.stride + n
    }
}

/// One process of the deployment.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DaemonSpec {
    /// Unique name: "plant", "netsim", "arm-fw-B", "robotd-B".
    pub name: String,
    /// The host group it belongs to: "plant", "netsim" or the robot's name.
    pub group: String,
    /// The binary: "plant", "arm-fw", "robotd" or "netsim".
    pub program: String,
    /// Arguments; file names relative to the deployment's folder.
    pub args: Vec<String>,
    /// robotd's member id.
    pub member: Option<u16>,
}

/// Files and processes of a team.
#[derive(Clone, Debug, Default)]
pub struct Deployment {
    /// (file name, contents).
    pub files: Vec<(String, String)>,
    /// Processes, in start order (plant and netsim first, robotd last).
    pub daemons: Vec<DaemonSpec>,
    /// The collector's address, if telemetry is collected.
    pub collector: Option<SocketAddr>,
}

impl Deployment {
    /// Writes every file into `dir`.
    pub fn write(&self, dir: &Path) -> std::io::Result<()> {
        std::fs::create_dir_all(dir)?;
        for (name, text) in &self.files {
            std::fs::write(dir.join(name), text)?;
        }
        Ok(())
    }

    /// The names of the host groups, in start order.
    pub fn groups(&self) -> Vec<String> {
        let mut g: Vec<String> = Vec::new();
        for d in &self.daemons {
            if !g.contains(&d.group) {
                g.push(d.group.clone());
            }
        }
        g
    }
}

fn toml_text<T: serde::Serialize>(file: &str, v: &T) -> Result<String, DeployError> {
    toml::to_string(v).map_err(|e| DeployError::Invalid {
        file: file.into(),
        message: e.to_string(),
    })
}

/// The impairment of `[bus]` (latency, jitter, Bernoulli loss) as netsim rules.
fn bus_impairment(scn: &Scenario) -> Result<Impairment, DeployError> {
    let b = &scn.bus;
    let text = format!(
        "delay = {{ time_ms = {}, jitter_ms = {} }}\nloss = {{ model = \"random\", p = {} }}\n",
        b.latency_ms, b.jitter_ms, b.loss
    );
    toml::from_str(&text).map_err(|e| DeployError::Invalid {
        file: "netsim.toml".into(),
        message: format!("[bus] as a netsim impairment: {e}"),
    })
}

/// The rules of the directed link `from -> to` (robot names): the scenario's `[network]` link
/// between them if there is one, else the `[bus]` model.
fn direction_rules(scn: &Scenario, from: &str, to: &str) -> Result<DirectionConfig, DeployError> {
    if let Some(net) = &scn.network {
        for l in &net.links {
            let dir = if l.a == from && l.b == to {
                l.a_to_b.as_ref().or(l.both.as_ref())
            } else if l.b == from && l.a == to {
                l.b_to_a.as_ref().or(l.both.as_ref())
            } else {
                continue;
            };
            return Ok(dir.cloned().unwrap_or_default());
        }
    }
    Ok(DirectionConfig {
        impairment: bus_impairment(scn)?,
        timeline: Vec::new(),
    })
}

/// `--config FILE --summary NAME.json`.
fn config_args(file: String, name: &str) -> Vec<String> {
    vec![
        "--config".into(),
        file,
        "--summary".into(),
        format!("{name}.json"),
    ]
}

/// Lays out `team` (of `scn` at `seed`) as daemons.
pub fn plan(
    scn: &Scenario,
    team: &Team,
    seed: u64,
    layout: &Layout,
) -> Result<Deployment, DeployError> {
    let n = team.members.len();
    let ports = Ports::for_team(n)?;
    if layout.robot_hosts.len() != n {
        return Err(DeployError::Layout(format!(
            "{} robot hosts for {n} robots",
            layout.robot_hosts.len()
        )));
    }
    if let Some(hw) = &layout.hardware_hosts
        && hw.len() != n
    {
        return Err(DeployError::Layout(format!(
            "{} robot hardware hosts for {n} robots",
            hw.len()
        )));
    }
    if u32::from(layout.base_port) + ports.block() > u32::from(u16::MAX) + 1 {
        return Err(DeployError::Layout(format!(
            "base port {}: {n} robots need a block of {} ports below 65536",
            layout.base_port,
            ports.block()
        )));
    }
    if layout.multicast.is_some() && layout.netsim_host.is_some() {
        return Err(DeployError::Layout(
            "--multicast with netsim on the bus: a group's datagrams do not pass netsim's \
             per-receiver ports (impair a multicast bus with `tc netem` on the interface)"
                .into(),
        ));
    }
    if layout.multicast.is_some()
        && let Some(h) = layout.robot_hosts.iter().find(|h| !h.is_ipv4())
    {
        return Err(DeployError::Layout(format!(
            "--multicast: robot host {h} is not IPv4 (the group is an IPv4 one)"
        )));
    }
    let id = |i: usize| (i + 1) as u16;
    let host = |i: usize| layout.robot_hosts[i];
    // Where the plant reaches robot i, and where robot i's own daemons reach each other.
    let hw_host = |i: usize| layout.hardware_hosts.as_ref().map_or(host(i), |h| h[i]);
    let local = |i: usize| {
        if layout.group_loopback {
            IpAddr::V4(Ipv4Addr::LOCALHOST)
        } else {
            host(i)
        }
    };
    let loco = |i: usize| ports.offset(PortKind::Drive, id(i));
    let arm_port = |i: usize| ports.offset(PortKind::Arm, id(i));
    let bus = |i: usize| ports.offset(PortKind::Bus, id(i));
    let hw = |i: usize| ports.offset(PortKind::Hardware, id(i));
    let fw = |i: usize| ports.offset(PortKind::ArmFw, id(i));
    let via = |to: usize| ports.offset(PortKind::Netsim, id(to));
    let collector = layout.collector_host.map(|h| layout.at(h, 0));
    let rt_args = |v: &mut Vec<String>| {
        if let Some(p) = layout.rt {
            v.push(format!("--rt={p}"));
        }
    };

    let mut d = Deployment {
        collector,
        ..Deployment::default()
    };
    d.files
        .push(("world.toml".into(), toml_text("world.toml", &team.world)?));

    // The plant.
    let robots = team
        .world
        .robots
        .iter()
        .enumerate()
        .map(|(i, rc)| {
            let ports = RobotPorts::new(
                rc.name.clone(),
                layout.bind(layout.plant_host, loco(i)),
                Some(layout.at(hw_host(i), hw(i))),
            );
            if matches!(rc.effector, EffectorConfig::ActiveArm(_)) {
                ports.with_arm(
                    layout.bind(layout.plant_host, arm_port(i)),
                    Some(layout.at(hw_host(i), fw(i))),
                )
            } else {
                ports
            }
        })
        .collect();
    let mut plant = PlantDaemonConfig {
        odometry_rate_hz: scn.sim.control_rate_hz,
        arm_sensors_rate_hz: scn.sim.arm_rate_hz,
        ..PlantDaemonConfig::new("team.key".into(), robots)
    };
    if let Some(c) = collector {
        plant.telemetry = Some(c);
        plant.telemetry_rate_hz = scn.sim.record_rate_hz;
    }
    plant.check(&team.world).map_err(|e| DeployError::Invalid {
        file: "plant.toml".into(),
        message: format!("{e:#}"),
    })?;
    let text = format!(
        "# palanquin plant: the world's hardware ports (deploy.rs).\n{}",
        toml_text("plant.toml", &plant)?
    );
    d.files.push(("plant.toml".into(), text));
    let mut args: Vec<String> = [
        "--world",
        "world.toml",
        "--config",
        "plant.toml",
        "--summary",
        "plant.json",
    ]
    .map(String::from)
    .to_vec();
    rt_args(&mut args);
    d.daemons.push(DaemonSpec {
        name: "plant".into(),
        group: "plant".into(),
        program: "plant".into(),
        args,
        member: None,
    });

    // netsim on the team bus: one listener per receiving member; a rule per directed pair
    // tells the sender by its bus port (unique in the layout, whatever NAT does to its host).
    if let Some(nh) = layout.netsim_host {
        let mut links = Vec::new();
        let mut rules = Vec::new();
        for j in 0..n {
            let b = &team.members[j].name;
            let link = format!("to {b}");
            links.push(ProxyLink {
                name: link.clone(),
                listen: layout.bind(nh, via(j)),
                target: layout.at(host(j), bus(j)),
            });
            for i in (0..n).filter(|&i| i != j) {
                let a = &team.members[i].name;
                let dir = direction_rules(scn, a, b)?;
                rules.push(RuleConfig {
                    name: format!("bus {a}>{b}"),
                    link: link.clone(),
                    direction: Directions::Upstream,
                    src: Some(format!("*:{}", layout.base_port + bus(i))),
                    dst: None,
                    impairment: dir.impairment,
                    timeline: dir.timeline,
                });
            }
        }
        let net_seed = scn.network.as_ref().map_or(0, |n| n.seed);
        let cfg = ProxyConfig {
            // As in sim: the run's seed varies netsim's streams too.
            seed: net_seed ^ seed.wrapping_mul(0x9E37_79B9_7F4A_7C15),
            control: None,
            // Sleeping alone releases 50-100 us late, far inside the bus's 20 ms period; a
            // spinning release thread would take a core from the control loops.
            spin_us: 0,
            session_idle_s: 60.0,
            // One session per sender.
            max_sessions: n.max(2),
            links,
            rules,
        };
        d.files
            .push(("netsim.toml".into(), toml_text("netsim.toml", &cfg)?));
        let mut args = vec!["run".to_string(), "netsim.toml".to_string()];
        if layout.rt.is_some() {
            args.push("--rt".into());
        }
        d.daemons.push(DaemonSpec {
            name: "netsim".into(),
            group: "netsim".into(),
            program: "netsim".into(),
            args,
            member: None,
        });
    }

    // Per robot: its arm-fw (active arm) and robotd.
    for (i, (mb, rc)) in team.members.iter().zip(&team.world.robots).enumerate() {
        let active = match &rc.effector {
            EffectorConfig::ActiveArm(a) => Some(a),
            _ => None,
        };
        if let Some(a) = active {
            let file = format!("arm-fw-{}.toml", mb.name);
            let fw_cfg = ArmFwConfig {
                loop_rate_hz: scn.sim.arm_rate_hz,
                // 0.15 s (75 sensor periods): a plant that hiccups for 50 ms on a loaded
                // machine is not a dead one; the actuators hold meanwhile either way.
                plant_timeout_s: 0.15,
                state_rate_hz: scn.sim.control_rate_hz.max(100.0),
                geometry: Some(a.geometry),
                ..ArmFwConfig::new(
                    id(i),
                    "team.key".into(),
                    layout.bind(host(i), fw(i)),
                    layout.at(layout.plant_host, arm_port(i)),
                    layout.at(local(i), hw(i)),
                )
            };
            fw_cfg.check().map_err(|e| DeployError::Invalid {
                file: file.clone(),
                message: format!("{e:#}"),
            })?;
            let t = format!(
                "# palanquin arm-fw of robot {} (deploy.rs).\n{}",
                mb.name,
                toml_text(&file, &fw_cfg)?
            );
            d.files.push((file.clone(), t));
            let mut args = config_args(file, &format!("arm-fw-{}", mb.name));
            if layout.record {
                let name = format!("arm-fw-{}", mb.name);
                args.push(format!("--record={}", record_part(&name)));
                args.push(format!("--record-name={name}"));
            }
            rt_args(&mut args);
            d.daemons.push(DaemonSpec {
                name: format!("arm-fw-{}", mb.name),
                group: mb.name.clone(),
                program: "arm-fw".into(),
                args,
                member: None,
            });
        }
        let peers = (0..n)
            .filter(|&j| j != i)
            .map(|j| Peer {
                id: id(j),
                addr: match layout.netsim_host {
                    Some(nh) => layout.at(nh, via(j)),
                    None => layout.at(host(j), bus(j)),
                },
            })
            .collect();
        let cfg = RobotdConfig {
            id: id(i),
            team: 1,
            key_file: "team.key".into(),
            control_rate_hz: scn.sim.control_rate_hz,
            bus: BusConfig {
                bind: layout.bind(host(i), bus(i)),
                peers,
                rate_hz: scn.sim.bus_rate_hz,
                multicast: layout.multicast.map(|group| Multicast {
                    group,
                    interface: match host(i) {
                        IpAddr::V4(a) => a,
                        // Refused above.
                        IpAddr::V6(_) => Ipv4Addr::LOCALHOST,
                    },
                    ttl: 1,
                }),
            },
            plant: PlantLink {
                bind: layout.bind(host(i), hw(i)),
                locomotion: layout.at(layout.plant_host, loco(i)),
                drive_timeout_ns: 250_000_000,
                odometry_timeout_ns: 200_000_000,
            },
            arm_fw: active.map(|_| ArmFwLink {
                addr: layout.at(local(i), fw(i)),
                state_timeout_ns: 200_000_000,
            }),
            detects_obstacles: mb.detects,
            exit_after_stop_s: 1.0,
            telemetry: collector,
            telemetry_rate_hz: scn.sim.record_rate_hz.min(scn.sim.control_rate_hz),
            robot: (&mb.config).into(),
            mission: palanquin_robot::config::MissionFile {
                whole: team.whole,
                approach: team.approach.clone(),
                ..(&team.mission).into()
            },
        };
        let file = format!("robotd-{}.toml", mb.name);
        cfg.validate().map_err(|e| DeployError::Invalid {
            file: file.clone(),
            message: e.to_string(),
        })?;
        d.files.push((file.clone(), toml_text(&file, &cfg)?));
        let mut args = config_args(file, &format!("robotd-{}", mb.name));
        if mb.clock_offset_ns != 0 {
            args.push(format!(
                "--clock-offset-s={}",
                mb.clock_offset_ns as f64 * 1e-9
            ));
        }
        if mb.clock_drift != 0.0 {
            args.push(format!("--clock-drift-ppm={}", mb.clock_drift * 1e6));
        }
        if let Some(s) = layout.robotd_duration_s {
            args.push(format!("--duration={s}"));
        }
        if layout.record {
            args.push(format!(
                "--record={}",
                record_part(&format!("robotd-{}", mb.name))
            ));
            args.push(format!("--record-name={}", mb.name));
        }
        rt_args(&mut args);
        d.daemons.push(DaemonSpec {
            name: format!("robotd-{}", mb.name),
            group: mb.name.clone(),
            program: "robotd".into(),
            args,
            member: Some(id(i)),
        });
    }
    Ok(d)
}

/// The start script of an exported deployment: `./start.sh GROUP` on each machine.
///
/// Binaries come from the folder `$PALANQUIN_BIN` (a relative one is taken from the
/// directory the script is called from), else from PATH. Before it starts anything the
/// script checks that every program of the chosen group(s) is there and executable, and
/// otherwise says which one is missing on stderr and exits 2 (nothing started).
///
/// A robot group ends when its robotd ends (the script then stops the group's arm-fw and exits
/// with robotd's status: 0 task complete, 1 stopped); the plant and netsim groups run until
/// SIGINT/SIGTERM, which the script passes on to its daemons before it waits for them.
pub fn start_script(d: &Deployment) -> String {
    let groups = d.groups();
    let mut s = String::from(
        r#"#!/bin/sh
# Starts this machine's palanquin daemons (written by `palanquin export`).
# Usage: ./start.sh GROUP   (GROUP: plant, netsim or a robot's name; `all` starts every
# group here, for a single machine). Binaries come from the folder $PALANQUIN_BIN (a relative
# one is taken from the directory you call this script from; default: PATH); a missing one
# is named on stderr and nothing starts (exit 2).
# Logs go to NAME.log beside this script; each daemon's summary to NAME.json.
# Start the plant first, then the robots (each waits for its peers before it moves).
# A robot group ends with its robotd (exit 0: task complete, 1: stopped); Ctrl-C or
# SIGTERM stops this machine's daemons.
set -eu
case "${PALANQUIN_BIN:-}" in
  "") bin="" ;;
  /*) bin="$PALANQUIN_BIN/" ;;
  *) bin="$(pwd)/$PALANQUIN_BIN/" ;;
esac
if [ -n "$bin" ] && [ ! -d "$bin" ]; then
    echo "start.sh: PALANQUIN_BIN=$PALANQUIN_BIN: no such folder (${bin%/})" >&2
    exit 2
fi
cd "$(dirname "$0")"
# Exits 2 naming the first program that cannot run (before anything has started).
need() {
    for prog in "$@"; do
        if [ -n "$bin" ]; then
            [ -f "$bin$prog" ] && [ -x "$bin$prog" ] || {
                echo "start.sh: $bin$prog: no executable file (PALANQUIN_BIN=$PALANQUIN_BIN)" >&2
                exit 2
            }
        else
            command -v "$prog" >/dev/null 2>&1 || {
                echo "start.sh: $prog is not on PATH; set PALANQUIN_BIN to the folder of the palanquin binaries" >&2
                exit 2
            }
        fi
    done
}
pids=""
robots=""
trap 'kill -TERM $pids 2>/dev/null || :' INT TERM
start() { name=$1; shift; prog=$1; shift; "$bin$prog" "$@" >"$name.log" 2>&1 & pids="$pids $!"; [ "$prog" != robotd ] || robots="$robots $!"; echo "started $name (pid $!)"; }
# Waits until process $1 has exited (a trap interrupts wait); its status in $rc.
reap() { while :; do rc=0; wait "$1" || rc=$?; kill -0 "$1" 2>/dev/null || break; done; }
"#,
    );
    // The programs of some groups, each once, in start order.
    let programs = |of: &[&String]| {
        let mut p: Vec<&str> = Vec::new();
        for dm in d.daemons.iter().filter(|x| of.contains(&&x.group)) {
            if !p.contains(&dm.program.as_str()) {
                p.push(dm.program.as_str());
            }
        }
        p.join(" ")
    };
    for (k, g) in groups.iter().enumerate() {
        let _ = writeln!(s, "group_{k}() {{ # {g}");
        for dm in d.daemons.iter().filter(|x| &x.group == g) {
            let _ = writeln!(
                s,
                "    start {} {} {}",
                dm.name,
                dm.program,
                dm.args.join(" ")
            );
        }
        let _ = writeln!(s, "}}");
    }
    let _ = writeln!(s, "case \"${{1:-}}\" in");
    for (k, g) in groups.iter().enumerate() {
        let _ = writeln!(s, "  {g}) need {}; group_{k} ;;", programs(&[g]));
    }
    let all: Vec<String> = (0..groups.len()).map(|k| format!("group_{k}")).collect();
    let every: Vec<&String> = groups.iter().collect();
    let _ = writeln!(s, "  all) need {}; {} ;;", programs(&every), all.join("; "));
    let _ = writeln!(
        s,
        "  *) echo \"usage: $0 {{{}|all}}\" >&2; exit 2 ;;\nesac",
        groups.join("|")
    );
    s += "status=0\n\
          if [ -n \"$robots\" ]; then\n\
          \x20   # Robots: the first robotd that did not complete sets the status; then the rest stops.\n\
          \x20   for p in $robots; do reap \"$p\"; [ \"$status\" -ne 0 ] || status=$rc; done\n\
          \x20   kill -TERM $pids 2>/dev/null || :\n\
          \x20   for p in $pids; do reap \"$p\"; done\n\
          else\n\
          \x20   for p in $pids; do reap \"$p\"; [ \"$rc\" -eq 0 ] || status=$rc; done\n\
          fi\n\
          exit $status\n";
    s
}

/// Where the daemons' binaries are: beside the running `palanquin`, else on PATH.
pub fn binary(program: &str) -> PathBuf {
    let beside = std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(|d| d.join(program)));
    match beside {
        Some(p) if p.is_file() => p,
        _ => PathBuf::from(program),
    }
}

/// A fresh team key from the kernel's random source (a key is a secret, not part of a run's
/// behaviour: it is the one thing not derived from the seed).
pub fn fresh_key() -> [u8; 32] {
    use std::io::Read;
    let mut k = [0u8; 32];
    let read = std::fs::File::open("/dev/urandom").and_then(|mut f| f.read_exact(&mut k));
    if read.is_err() {
        // No /dev/urandom: hash what differs between machines and moments.
        let mut h = blake3::Hasher::new();
        h.update(&std::process::id().to_le_bytes());
        let t = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos());
        h.update(&t.to_le_bytes());
        k = *h.finalize().as_bytes();
    }
    k
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeSet;

    #[test]
    fn the_port_layout_has_no_collision_up_to_254_members() {
        for n in 1..=Ports::MAX_MEMBERS {
            let p = Ports::for_team(n).unwrap();
            let mut seen = BTreeSet::from([0u16]); // the collector
            for kind in PortKind::ALL {
                for m in 1..=n as u16 {
                    let o = p.offset(kind, m);
                    assert!(u32::from(o) < p.block(), "n {n}: {kind:?} {m} at {o}");
                    assert!(seen.insert(o), "n {n}: {kind:?} of {m} at {o} collides");
                }
            }
        }
        // Up to 9 members the block is 70 ports, 64 fit in 490, 254 in 1820.
        assert_eq!(Ports::for_team(9).unwrap().block(), 70);
        assert_eq!(Ports::for_team(64).unwrap().block(), 490);
        assert_eq!(Ports::for_team(254).unwrap().block(), 1820);
        for n in [0, 255] {
            let e = Ports::for_team(n).unwrap_err().to_string();
            assert!(e.contains("1 to 254"), "{e}");
        }
    }

    #[test]
    fn netsim_listens_per_receiver_and_tells_senders_by_their_bus_port() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/exp6.toml");
        let scn = crate::scenario::load(&path).unwrap();
        let team = crate::team::build(&scn, 1).unwrap();
        let mut layout = Layout::loopback(30_000, 3);
        layout.netsim_host = Some(IpAddr::V4(Ipv4Addr::LOCALHOST));
        let d = plan(&scn, &team, 1, &layout).unwrap();
        let file = |name: &str| {
            &d.files
                .iter()
                .find(|(f, _)| f == name)
                .unwrap_or_else(|| panic!("no {name}"))
                .1
        };
        let net: ProxyConfig = toml::from_str(file("netsim.toml")).unwrap();
        assert_eq!(net.links.len(), 3);
        assert_eq!(net.rules.len(), 6);
        let ports = Ports::for_team(3).unwrap();
        let mut bound = BTreeSet::new();
        for (j, m) in team.members.iter().enumerate() {
            let robotd: RobotdConfig =
                toml::from_str(file(&format!("robotd-{}.toml", m.name))).unwrap();
            assert_eq!(
                robotd.bus.bind.port(),
                30_000 + ports.offset(PortKind::Bus, j as u16 + 1)
            );
            assert!(bound.insert(robotd.bus.bind));
            assert!(bound.insert(robotd.plant.bind));
            // Every peer is reached through netsim's listener for that peer.
            for peer in &robotd.bus.peers {
                let link = net
                    .links
                    .iter()
                    .find(|l| l.listen == peer.addr)
                    .expect("a peer address is a netsim listener");
                let k = usize::from(peer.id - 1);
                assert_eq!(link.name, format!("to {}", team.members[k].name));
                // And this member's datagrams on it match the rule of this pair.
                let rule = net
                    .rules
                    .iter()
                    .find(|r| {
                        r.link == link.name
                            && r.name == format!("bus {}>{}", m.name, team.members[k].name)
                    })
                    .expect("a rule per directed pair");
                assert_eq!(rule.src, Some(format!("*:{}", robotd.bus.bind.port())));
            }
        }
        for l in &net.links {
            assert!(bound.insert(l.listen), "{} collides", l.listen);
        }
    }

    #[test]
    fn a_multicast_bus_is_joined_on_each_robots_host_and_refused_with_netsim() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/exp6.toml");
        let scn = crate::scenario::load(&path).unwrap();
        let team = crate::team::build(&scn, 1).unwrap();
        let group: std::net::SocketAddrV4 = "239.255.77.9:7999".parse().unwrap();
        let mut layout = Layout::loopback(30_000, 3);
        layout.multicast = Some(group);
        let hosts = ["10.0.0.2", "10.0.0.3", "10.0.0.4"];
        for (h, a) in layout.robot_hosts.iter_mut().zip(hosts) {
            *h = a.parse().unwrap();
        }
        let d = plan(&scn, &team, 1, &layout).unwrap();
        for (m, host) in team.members.iter().zip(hosts) {
            let name = format!("robotd-{}.toml", m.name);
            let text = &d.files.iter().find(|(f, _)| *f == name).unwrap().1;
            let robotd: RobotdConfig = toml::from_str(text).unwrap();
            robotd.validate().unwrap();
            let mc = robotd
                .bus
                .multicast
                .expect("the group is in every robotd file");
            assert_eq!(
                (mc.group, mc.interface.to_string(), mc.ttl),
                (group, host.into(), 1)
            );
        }
        layout.netsim_host = Some(IpAddr::V4(Ipv4Addr::LOCALHOST));
        let e = plan(&scn, &team, 1, &layout).unwrap_err().to_string();
        assert!(e.contains("--multicast") && e.contains("netsim"), "{e}");
        layout.netsim_host = None;
        layout.robot_hosts[1] = "::1".parse().unwrap();
        let e = plan(&scn, &team, 1, &layout).unwrap_err().to_string();
        assert!(e.contains("::1") && e.contains("IPv4"), "{e}");
    }
}
