//! A team as containers: the container layout of a scenario's daemons and its compose file.
//!
//! One service (one container) per host group of the [`Deployment`]: `plant`, `netsim` and
//! each robot (its robotd and, with an active arm, its arm-fw). Three private networks, each
//! a /24 the caller chooses ([`Nets`]), created and removed with the team:
//!
//! | network   | who is on it                    | what crosses it                          |
//! |-----------|---------------------------------|------------------------------------------|
//! | bus       | every robot, netsim             | the team bus (Plan, Status, Task, Stop)  |
//! | hardware  | the plant, every robot          | DriveCmd/Odometry, ArmCmd/ArmSensors     |
//! | telemetry | the plant, every robot; gateway | Telemetry to the collector (the host)    |
//!
//! Addresses in each /24: the gateway `.1` is the Docker host (where `palanquin run
//! --containers` collects telemetry), the plant `.2`, netsim `.3`, member `n` `.10 + n` (so at
//! most [`MAX_MEMBERS`] members). A robot's own daemons talk on the container's loopback; every
//! daemon binds 0.0.0.0, so a robot's hardware and bus sockets answer on both its networks.
//! Cutting a robot off the bus (`docker network disconnect` of the bus network) leaves its
//! hardware links and its telemetry as they were: a partition of the team bus alone.
//!
//! Every service: the image's non-root user (or the exporting user), a read-only root file
//! system, every capability dropped (SYS_NICE added back only with `--rt`; as a non-root
//! user a container gets no effective capability from Docker 20.10, so there the daemons'
//! SCHED_FIFO is refused and said so in their logs, never fatal), `no-new-privileges`, restart policy `no` (a robot that died must not
//! come back mid-task without rejoining), the export folder mounted at [`TEAM_DIR`] (the
//! daemons' configurations, their logs and summaries) and the team key mounted over it
//! read-only (its mode, 0600, and owner come from the host file). The command is the image's
//! supervisor (`palanquin supervise GROUP`, [`crate::supervise`]); the health check is
//! `palanquin health GROUP`, the daemons' own readiness as the supervisor saw it (exec form:
//! the image has no shell). The robots start once the plant (and netsim) are healthy.
//!
//! The file is JSON, which is YAML: `docker-compose.yml`, serialised from the types below
//! (compose file format 2.4, read by docker-compose 1.29 and by `docker compose`).

use crate::deploy::{DeployError, Deployment, Layout};
use serde::Serialize;
use std::collections::BTreeMap;
use std::net::{IpAddr, Ipv4Addr};

/// Where the team's folder is mounted in every container (the services' working directory).
pub const TEAM_DIR: &str = "/team";
/// The compose file's name in the export folder.
pub const FILE: &str = "docker-compose.yml";
/// The file the supervisors read their group's daemons from.
pub const DAEMONS_FILE: &str = "daemons.json";
/// Members a container layout serves (member `n` at `.10 + n` of each /24).
pub const MAX_MEMBERS: usize = 240;
/// The label every container and network of a team carries: its project name.
pub const PROJECT_LABEL: &str = "palanquin.project";

/// The three /24 networks of a team, by their first three octets.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Nets {
    /// The team bus.
    pub bus: [u8; 3],
    /// The plant's hardware links.
    pub hardware: [u8; 3],
    /// Telemetry to the collector on the gateway.
    pub telemetry: [u8; 3],
}

/// One of a team's networks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Net {
    /// The team bus.
    Bus,
    /// The hardware links.
    Hardware,
    /// Telemetry.
    Telemetry,
}

impl Net {
    /// Every network.
    pub const ALL: [Net; 3] = [Net::Bus, Net::Hardware, Net::Telemetry];

    /// Its key in the compose file, and the suffix of its Docker name.
    pub fn key(self) -> &'static str {
        match self {
            Net::Bus => "bus",
            Net::Hardware => "hardware",
            Net::Telemetry => "telemetry",
        }
    }
}

impl Nets {
    /// Three consecutive /24s from `first` (`10.79.1.0`: 10.79.1, 10.79.2, 10.79.3).
    pub fn from_first(first: Ipv4Addr) -> Result<Nets, DeployError> {
        let [a, b, c, d] = first.octets();
        if d != 0 || c > 253 {
            return Err(DeployError::Layout(format!(
                "--subnets {first}: the first of three /24 networks, A.B.C.0 with C at most 253"
            )));
        }
        Ok(Nets {
            bus: [a, b, c],
            hardware: [a, b, c + 1],
            telemetry: [a, b, c + 2],
        })
    }

    /// The /24 of `net`.
    pub fn prefix(&self, net: Net) -> [u8; 3] {
        match net {
            Net::Bus => self.bus,
            Net::Hardware => self.hardware,
            Net::Telemetry => self.telemetry,
        }
    }

    /// Host `h` of `net`.
    pub fn addr(&self, net: Net, h: u8) -> Ipv4Addr {
        let [a, b, c] = self.prefix(net);
        Ipv4Addr::new(a, b, c, h)
    }

    /// `A.B.C.0/24` of `net`.
    pub fn subnet(&self, net: Net) -> String {
        format!("{}/24", self.addr(net, 0))
    }

    /// The gateway (the Docker host) of `net`.
    pub fn gateway(&self, net: Net) -> Ipv4Addr {
        self.addr(net, 1)
    }
}

/// The host number of a group in each /24: plant 2, netsim 3, member `i + 1` at 11 + i.
fn host_number(group: &Group) -> u8 {
    match group {
        Group::Plant => 2,
        Group::Netsim => 3,
        // i < MAX_MEMBERS, checked by `layout`.
        Group::Robot(i) => 11 + *i as u8,
    }
}

/// What a host group is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Group {
    Plant,
    Netsim,
    Robot(usize),
}

/// The daemons' layout in containers on `nets` (module docs): the collector on the
/// telemetry network's gateway, netsim (if `netsim`) on the bus.
pub fn layout(
    base_port: u16,
    robots: usize,
    nets: &Nets,
    netsim: bool,
) -> Result<Layout, DeployError> {
    if robots > MAX_MEMBERS {
        return Err(DeployError::Layout(format!(
            "{robots} robots: a container layout serves at most {MAX_MEMBERS}"
        )));
    }
    let v4 = IpAddr::V4;
    let mut l = Layout::loopback(base_port, robots);
    l.plant_host = v4(nets.addr(Net::Hardware, host_number(&Group::Plant)));
    l.robot_hosts = (0..robots)
        .map(|i| v4(nets.addr(Net::Bus, host_number(&Group::Robot(i)))))
        .collect();
    l.hardware_hosts = Some(
        (0..robots)
            .map(|i| v4(nets.addr(Net::Hardware, host_number(&Group::Robot(i)))))
            .collect(),
    );
    l.collector_host = Some(v4(nets.gateway(Net::Telemetry)));
    l.netsim_host = netsim.then(|| v4(nets.addr(Net::Bus, host_number(&Group::Netsim))));
    l.bind_any = true;
    l.group_loopback = true;
    Ok(l)
}

/// How the compose file names and runs things.
#[derive(Clone, Debug)]
pub struct Options {
    /// The image (`palanquin image build`'s tag).
    pub image: String,
    /// The project: prefix of every container's and network's name, and their label.
    pub project: String,
    /// `uid:gid` the daemons run as (non-root).
    pub user: String,
    /// `--rt`: SYS_NICE added back.
    pub rt: bool,
}

/// A compose file (format 2.4), as much of it as a team uses.
#[derive(Clone, Debug, Serialize)]
pub struct ComposeFile {
    /// "2.4".
    pub version: String,
    /// By service name (the host group).
    pub services: BTreeMap<String, Service>,
    /// By key ([`Net::key`]).
    pub networks: BTreeMap<String, Network>,
}

/// One container.
#[derive(Clone, Debug, Serialize)]
pub struct Service {
    /// The image.
    pub image: String,
    /// `PROJECT-GROUP`.
    pub container_name: String,
    /// Arguments to the image's entry point (`palanquin`).
    pub command: Vec<String>,
    /// [`TEAM_DIR`].
    pub working_dir: String,
    /// `uid:gid`.
    pub user: String,
    /// Read-only root file system.
    pub read_only: bool,
    /// `["ALL"]`.
    pub cap_drop: Vec<String>,
    /// `["SYS_NICE"]` with `--rt`.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub cap_add: Vec<String>,
    /// `no-new-privileges`.
    pub security_opt: Vec<String>,
    /// `"no"`.
    pub restart: String,
    /// The team folder and the key over it.
    pub volumes: Vec<Volume>,
    /// The networks and the service's address on each.
    pub networks: BTreeMap<String, Address>,
    /// `palanquin health GROUP`.
    pub healthcheck: Healthcheck,
    /// Services that must be healthy first.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub depends_on: BTreeMap<String, Condition>,
    /// [`PROJECT_LABEL`].
    pub labels: BTreeMap<String, String>,
    /// How long a SIGTERM may take before SIGKILL (the team's stop and summaries).
    pub stop_grace_period: String,
}

/// A bind mount.
#[derive(Clone, Debug, Serialize)]
pub struct Volume {
    /// "bind".
    #[serde(rename = "type")]
    pub kind: String,
    /// Host path, relative to the compose file.
    pub source: String,
    /// Container path.
    pub target: String,
    /// Mounted read-only.
    pub read_only: bool,
}

/// A service's fixed address on a network.
#[derive(Clone, Debug, Serialize)]
pub struct Address {
    /// The address.
    pub ipv4_address: Ipv4Addr,
}

/// A health check (exec form).
#[derive(Clone, Debug, Serialize)]
pub struct Healthcheck {
    /// `["CMD", "/bin/palanquin", "health", GROUP]`.
    pub test: Vec<String>,
    /// Between checks.
    pub interval: String,
    /// Of one check.
    pub timeout: String,
    /// Failures before unhealthy.
    pub retries: u32,
    /// Grace at start.
    pub start_period: String,
}

/// `depends_on` with a condition.
#[derive(Clone, Debug, Serialize)]
pub struct Condition {
    /// "service_healthy".
    pub condition: String,
}

/// A network.
#[derive(Clone, Debug, Serialize)]
pub struct Network {
    /// `PROJECT-KEY`.
    pub name: String,
    /// "bridge".
    pub driver: String,
    /// No route out (the bus and the hardware links).
    pub internal: bool,
    /// Its subnet and gateway.
    pub ipam: Ipam,
    /// [`PROJECT_LABEL`].
    pub labels: BTreeMap<String, String>,
}

/// IP address management of a network.
#[derive(Clone, Debug, Serialize)]
pub struct Ipam {
    /// One subnet.
    pub config: Vec<IpamConfig>,
}

/// A subnet and its gateway.
#[derive(Clone, Debug, Serialize)]
pub struct IpamConfig {
    /// `A.B.C.0/24`.
    pub subnet: String,
    /// `A.B.C.1`.
    pub gateway: Ipv4Addr,
}

/// The container of `group` of `project`.
pub fn container_name(project: &str, group: &str) -> String {
    format!("{project}-{group}")
}

/// The Docker network `net` of `project`.
pub fn network_name(project: &str, net: Net) -> String {
    format!("{project}-{}", net.key())
}

/// Whether `s` may name a service, container or network: Docker's `[a-zA-Z0-9][a-zA-Z0-9_.-]*`.
pub fn valid_name(s: &str) -> bool {
    let mut c = s.chars();
    c.next().is_some_and(|f| f.is_ascii_alphanumeric())
        && c.all(|ch| ch.is_ascii_alphanumeric() || "_.-".contains(ch))
}

/// The compose file of `d` (laid out by [`layout`] on `nets`; `robots` the members' names in
/// member order).
pub fn file(
    d: &Deployment,
    robots: &[String],
    nets: &Nets,
    opts: &Options,
) -> Result<ComposeFile, DeployError> {
    if !valid_name(&opts.project) {
        return Err(DeployError::Layout(format!(
            "project `{}`: a Docker name is letters, digits and `_.-`, starting with a letter or digit",
            opts.project
        )));
    }
    let labels = BTreeMap::from([(PROJECT_LABEL.to_string(), opts.project.clone())]);
    let mut services = BTreeMap::new();
    let groups = d.groups();
    for g in &groups {
        let kind = match g.as_str() {
            "plant" => Group::Plant,
            "netsim" => Group::Netsim,
            name => Group::Robot(robots.iter().position(|r| r == name).ok_or_else(|| {
                DeployError::Layout(format!("host group `{name}` is not a robot of the team"))
            })?),
        };
        if !valid_name(g) || (kind != Group::Plant && g == "plant") {
            return Err(DeployError::Layout(format!(
                "robot `{g}`: a service name is letters, digits and `_.-` (and not `plant` or `netsim`)"
            )));
        }
        let h = host_number(&kind);
        let on = |n: Net| {
            (
                n.key().to_string(),
                Address {
                    ipv4_address: nets.addr(n, h),
                },
            )
        };
        let networks: BTreeMap<String, Address> = match kind {
            Group::Plant => [on(Net::Hardware), on(Net::Telemetry)].into(),
            Group::Netsim => [on(Net::Bus)].into(),
            Group::Robot(_) => [on(Net::Bus), on(Net::Hardware), on(Net::Telemetry)].into(),
        };
        let mut depends_on = BTreeMap::new();
        if let Group::Robot(_) = kind {
            for first in groups.iter().filter(|x| *x == "plant" || *x == "netsim") {
                depends_on.insert(
                    first.clone(),
                    Condition {
                        condition: "service_healthy".into(),
                    },
                );
            }
        }
        let bind = |source: &str, target: String, read_only| Volume {
            kind: "bind".into(),
            source: source.into(),
            target,
            read_only,
        };
        services.insert(
            g.clone(),
            Service {
                image: opts.image.clone(),
                container_name: container_name(&opts.project, g),
                command: vec!["supervise".into(), g.clone()],
                working_dir: TEAM_DIR.into(),
                user: opts.user.clone(),
                read_only: true,
                cap_drop: vec!["ALL".into()],
                cap_add: if opts.rt {
                    vec!["SYS_NICE".into()]
                } else {
                    Vec::new()
                },
                security_opt: vec!["no-new-privileges:true".into()],
                restart: "no".into(),
                volumes: vec![
                    bind(".", TEAM_DIR.into(), false),
                    bind("./team.key", format!("{TEAM_DIR}/team.key"), true),
                ],
                networks,
                healthcheck: Healthcheck {
                    test: ["CMD", "/bin/palanquin", "health", g]
                        .map(String::from)
                        .to_vec(),
                    // The plant's and netsim's health gates the robots' start; a robot's is
                    // for the operator, so it is asked less often (each check is an exec).
                    interval: if let Group::Robot(_) = kind {
                        "5s"
                    } else {
                        "1s"
                    }
                    .into(),
                    timeout: "5s".into(),
                    retries: 3,
                    start_period: "30s".into(),
                },
                depends_on,
                labels: labels.clone(),
                stop_grace_period: "15s".into(),
            },
        );
    }
    let networks = Net::ALL
        .iter()
        .map(|&n| {
            (
                n.key().to_string(),
                Network {
                    name: network_name(&opts.project, n),
                    driver: "bridge".into(),
                    // The telemetry network keeps its gateway (the collector) routable.
                    internal: n != Net::Telemetry,
                    ipam: Ipam {
                        config: vec![IpamConfig {
                            subnet: nets.subnet(n),
                            gateway: nets.gateway(n),
                        }],
                    },
                    labels: labels.clone(),
                },
            )
        })
        .collect();
    Ok(ComposeFile {
        version: "2.4".into(),
        services,
        networks,
    })
}

/// The compose file as text (JSON, which YAML readers take).
pub fn text(f: &ComposeFile) -> String {
    serde_json::to_string_pretty(f).unwrap_or_default() + "\n"
}

#[cfg(test)]
mod tests {
    use super::*;
    use palanquin_robot::config::RobotdConfig;
    use std::path::Path;

    fn team(name: &str) -> (crate::scenario::Scenario, crate::team::Team) {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../scenarios")
            .join(name);
        let scn = crate::scenario::load(&path).unwrap();
        let team = crate::team::build(&scn, 1).unwrap();
        (scn, team)
    }

    fn opts(rt: bool) -> Options {
        Options {
            image: "palanquin:latest".into(),
            project: "pq-test".into(),
            user: "10001:10001".into(),
            rt,
        }
    }

    #[test]
    fn exp1_is_a_service_per_group_on_three_private_networks() {
        let (scn, team) = team("exp1.toml");
        let nets = Nets::from_first(Ipv4Addr::new(10, 79, 1, 0)).unwrap();
        let l = layout(7000, 2, &nets, true).unwrap();
        let d = crate::deploy::plan(&scn, &team, 1, &l).unwrap();
        let names: Vec<String> = team.members.iter().map(|m| m.name.clone()).collect();
        let f = file(&d, &names, &nets, &opts(false)).unwrap();
        assert_eq!(
            f.services.keys().collect::<Vec<_>>(),
            ["A", "B", "netsim", "plant"]
        );
        let b = &f.services["B"];
        assert_eq!(b.container_name, "pq-test-B");
        assert_eq!(b.command, ["supervise", "B"]);
        assert!(b.read_only && b.cap_drop == ["ALL"] && b.cap_add.is_empty());
        assert_eq!(b.restart, "no");
        assert_eq!(b.healthcheck.test, ["CMD", "/bin/palanquin", "health", "B"]);
        assert!(
            b.volumes
                .iter()
                .any(|v| v.target == "/team/team.key" && v.read_only)
        );
        assert_eq!(b.depends_on.keys().collect::<Vec<_>>(), ["netsim", "plant"]);
        // B (member 2) at .12 on each of its networks; the plant is not on the bus, netsim
        // is on the bus only.
        let at = |s: &Service, n: &str| s.networks.get(n).map(|a| a.ipv4_address.to_string());
        assert_eq!(at(b, "bus").as_deref(), Some("10.79.1.12"));
        assert_eq!(at(b, "hardware").as_deref(), Some("10.79.2.12"));
        assert_eq!(at(b, "telemetry").as_deref(), Some("10.79.3.12"));
        assert_eq!(at(&f.services["plant"], "bus"), None);
        assert_eq!(
            f.services["netsim"].networks.keys().collect::<Vec<_>>(),
            ["bus"]
        );
        assert!(f.networks["bus"].internal && f.networks["hardware"].internal);
        assert!(!f.networks["telemetry"].internal);
        assert_eq!(f.networks["bus"].name, "pq-test-bus");
        // robotd-B reaches its arm-fw on loopback, its peer through netsim on the bus, the
        // plant on the hardware network; telemetry goes to the telemetry gateway.
        let text = &d
            .files
            .iter()
            .find(|(n, _)| n == "robotd-B.toml")
            .unwrap()
            .1;
        let r: RobotdConfig = toml::from_str(text).unwrap();
        assert_eq!(r.arm_fw.unwrap().addr.to_string(), "127.0.0.1:7052");
        assert_eq!(r.plant.locomotion.ip().to_string(), "10.79.2.2");
        assert_eq!(r.bus.peers[0].addr.ip().to_string(), "10.79.1.3");
        assert_eq!(r.bus.bind.ip().to_string(), "0.0.0.0");
        assert_eq!(r.telemetry.unwrap().to_string(), "10.79.3.1:7000");
        // The plant sends B's odometry and arm sensors to B's hardware address; B's arm-fw
        // reaches the plant there and its robotd on loopback.
        let file_of = |name: &str| &d.files.iter().find(|(n, _)| n == name).unwrap().1;
        let plant: palanquin_plant::daemon::PlantDaemonConfig =
            toml::from_str(file_of("plant.toml")).unwrap();
        let pb = &plant.robots[1];
        assert_eq!(pb.robotd.unwrap().to_string(), "10.79.2.12:7042");
        assert_eq!(pb.arm_fw.unwrap().to_string(), "10.79.2.12:7052");
        let fw: palanquin_arm_fw::daemon::ArmFwConfig =
            toml::from_str(file_of("arm-fw-B.toml")).unwrap();
        assert_eq!(fw.plant.to_string(), "10.79.2.2:7022");
        assert_eq!(fw.robotd.to_string(), "127.0.0.1:7042");
        // The text is JSON (and so YAML).
        let back: serde_json::Value = serde_json::from_str(&text_of(&f)).unwrap();
        assert_eq!(back["version"], "2.4");
    }

    fn text_of(f: &ComposeFile) -> String {
        text(f)
    }

    #[test]
    fn rt_adds_sys_nice_alone_and_bad_names_are_refused() {
        let (scn, team) = team("exp6.toml");
        let nets = Nets::from_first(Ipv4Addr::new(10, 79, 1, 0)).unwrap();
        let l = layout(7000, 3, &nets, false).unwrap();
        let d = crate::deploy::plan(&scn, &team, 1, &l).unwrap();
        let names: Vec<String> = team.members.iter().map(|m| m.name.clone()).collect();
        let f = file(&d, &names, &nets, &opts(true)).unwrap();
        for s in f.services.values() {
            assert_eq!(s.cap_add, ["SYS_NICE"]);
        }
        assert!(!f.services.contains_key("netsim"));
        let mut bad = opts(false);
        bad.project = "a b".into();
        let e = file(&d, &names, &nets, &bad).unwrap_err().to_string();
        assert!(e.contains("a b"), "{e}");
        let e = Nets::from_first(Ipv4Addr::new(10, 79, 254, 0))
            .unwrap_err()
            .to_string();
        assert!(e.contains("10.79.254.0"), "{e}");
        let e = layout(7000, 241, &nets, false).unwrap_err().to_string();
        assert!(e.contains("240"), "{e}");
    }
}
