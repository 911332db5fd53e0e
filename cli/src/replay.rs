//! `palanquin replay RECORDING [--daemon NAME]`: every recorded robot through a fresh runtime
//! and core, its recorded inputs in their recorded order and times, every output checked
//! against the recording ([`palanquin_robot::replay`]).
//!
//! What each daemon is built from is in the recording's `daemon/<name>` metadata: for a robotd
//! (`palanquin run`), its configuration file's text, incarnation, clock and incarnation
//! floors; for a robot of `palanquin sim --record`, its index in the recorded scenario (whose
//! text and seed the recording holds; the simulation's key is its seed's); for an arm-fw, its file's text and incarnation (its ticks hold the sensors and set
//! point it read, and its ArmCmd and ArmState datagrams are checked byte for byte); the team key is not recorded and comes from `--key` or `team.key` beside the
//! recording (the run's folder). A recording without any robot metadata is an error that says
//! so, and a daemon named by `--daemon` that the recording does not hold is one too.

use anyhow::{Context, bail};
use palanquin_proto::{Sealer, TeamKey, Verifier, VerifierConfig};
use palanquin_record::{Direction, Recording};
use palanquin_robot::config::{ARM_FW_ID_BASE, PLANT_ID, RobotdConfig};
use palanquin_robot::record::TickRecord;
use palanquin_robot::recorder::KIND_ROBOTD;
use palanquin_robot::replay::{self, Datagram, Divergence, HardwareOut, Replayed, Setup};
use palanquin_robot::runtime::RobotRuntime;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One daemon's replay.
#[derive(Debug)]
pub struct DaemonReplay {
    /// Its name.
    pub name: String,
    /// What it went through, or where it first differed.
    pub result: Result<Replayed, Box<Divergence>>,
}

/// The key of a recording: `key`, else `team.key` beside it.
fn key_for(recording: &Path, key: Option<&Path>) -> anyhow::Result<TeamKey> {
    let path: PathBuf = match key {
        Some(k) => k.to_path_buf(),
        None => recording
            .parent()
            .unwrap_or(Path::new("."))
            .join("team.key"),
    };
    TeamKey::load(&path).with_context(|| {
        format!(
            "the team key {} (the recording holds none: give --key FILE)",
            path.display()
        )
    })
}

fn field<'a>(meta: &'a BTreeMap<String, String>, name: &str, key: &str) -> anyhow::Result<&'a str> {
    meta.get(key)
        .map(String::as_str)
        .with_context(|| format!("daemon/{name}: the metadata has no `{key}`"))
}

/// Daemon `name`'s configuration file and incarnation, from its metadata.
fn config_of<T: serde::de::DeserializeOwned>(
    name: &str,
    meta: &BTreeMap<String, String>,
) -> anyhow::Result<(T, u32)> {
    let text = field(meta, name, "config")?;
    let cfg = palanquin_proto::config_file::parse_toml(
        text,
        Path::new(&format!("daemon/{name}.config")),
    )?;
    let incarnation = field(meta, name, "incarnation")?
        .parse()
        .with_context(|| format!("daemon/{name}: incarnation"))?;
    Ok((cfg, incarnation))
}

/// Daemon `name`'s recorded datagrams of `dir`, in the order it recorded them.
fn datagrams<'a>(rec: &'a Recording, name: &'a str, dir: Direction) -> Vec<Datagram<'a>> {
    rec.datagrams(name, dir)
        .unwrap_or_default()
        .into_iter()
        .map(|d| Datagram {
            link: d.link as u8,
            peer: d.peer,
            clock_ns: d.clock_ns,
            t_ns: d.t_ns,
            bytes: d.bytes,
        })
        .collect()
}

/// The replay of robotd `name` as the run built it from its metadata.
fn robotd_setup(
    name: &str,
    meta: &BTreeMap<String, String>,
    key: &TeamKey,
) -> anyhow::Result<Setup> {
    let (cfg, incarnation): (RobotdConfig, u32) = config_of(name, meta)?;
    let floors: Vec<(u16, u32)> = field(meta, name, "floors")?
        .split(',')
        .filter(|s| !s.is_empty())
        .map(|p| {
            let (id, inc) = p.split_once(':')?;
            Some((id.parse().ok()?, inc.parse().ok()?))
        })
        .collect::<Option<_>>()
        .with_context(|| format!("daemon/{name}: floors"))?;
    let multicast = field(meta, name, "multicast")? == "true";
    let core = cfg
        .core()
        .with_context(|| format!("daemon/{name}: id {} is a member of no task", cfg.id))?;
    let roster: Vec<u16> = cfg.bus.peers.iter().map(|p| p.id).collect();
    let verifier = || {
        let mut c = VerifierConfig::new(cfg.team, cfg.id, &roster);
        c.floors = floors.clone();
        Verifier::new(key.clone(), &c).with_context(|| format!("daemon/{name}: verifier"))
    };
    let mut verifiers = vec![(replay::link::BUS, verifier()?)];
    if multicast {
        verifiers.push((replay::link::BUS_GROUP, verifier()?));
    }
    let sealer = || Sealer::new(key.clone(), cfg.team, cfg.id, incarnation);
    Ok(Setup {
        runtime: RobotRuntime::new(core, cfg.runtime_config()),
        verifiers,
        bus_sealer: sealer(),
        multicast,
        hardware: Some(HardwareOut {
            plant_sealer: sealer(),
            arm_sealer: cfg.arm_fw.as_ref().map(|_| sealer()),
            drive_timeout_ns: cfg.plant.drive_timeout_ns,
            plant_id: PLANT_ID,
            arm_fw_id: ARM_FW_ID_BASE + cfg.id,
        }),
        key: key.clone(),
    })
}

/// Replays arm-fw `name` from its metadata: its runtime built from its configuration text as
/// the daemon built it, each recorded tick's sensors and set point fed to it, and every ArmCmd
/// and ArmState it sends sealed again and checked against the recording.
fn replay_arm_fw(
    rec: &Recording,
    name: &str,
    meta: &BTreeMap<String, String>,
    key: &TeamKey,
) -> anyhow::Result<DaemonReplay> {
    use palanquin_arm_fw::daemon::{ArmFwConfig, ArmTick};
    use palanquin_arm_fw::runtime::{ArmInputs, ArmRuntime, Received, StepDt};
    use palanquin_arm_fw::{ArmControlConfig, ArmController, wire};
    use palanquin_proto::message::{Kind, Message};
    let (cfg, incarnation): (ArmFwConfig, u32) = config_of(name, meta)?;
    let controller = ArmController::try_new(cfg.geometry(), ArmControlConfig::default())
        .map_err(|e| anyhow::anyhow!("daemon/{name}: geometry: {e}"))?;
    let mut runtime = ArmRuntime::new(controller, cfg.runtime());
    let me = cfg.sender_id();
    let mut plant_sealer = Sealer::new(key.clone(), cfg.team, me, incarnation);
    let mut robotd_sealer = Sealer::new(key.clone(), cfg.team, me, incarnation);
    let sent = datagrams(rec, name, Direction::Tx);
    let mut check = replay::SentCheck::new(&sent, key.clone());
    let ticks: Vec<(u64, ArmTick)> = rec
        .ticks(name)
        .with_context(|| format!("daemon {name}: its ticks"))?;
    let mut buf = [0u8; palanquin_proto::MAX_DATAGRAM];
    let result = (|| -> Result<Replayed, Box<Divergence>> {
        for (index, (t_ns, t)) in ticks.iter().enumerate() {
            let bad = |field: &str, why: String| {
                Box::new(Divergence {
                    t_ns: *t_ns,
                    at: format!("tick {index}"),
                    message: "inputs".into(),
                    field: field.into(),
                    recorded: why,
                    replayed: "-".into(),
                })
            };
            let sensors = match &t.sensors {
                Some(w) => match w.message(Kind::ArmSensors) {
                    Ok(Message::ArmSensors(v)) => {
                        Some(Received::new(wire::sensors_from_wire(&v), w.received_ns))
                    }
                    Ok(_) => None,
                    Err(e) => return Err(bad("sensors", e)),
                },
                None => None,
            };
            let setpoint = match &t.setpoint {
                Some(w) => match w.message(Kind::ArmSetpoint) {
                    Ok(Message::ArmSetpoint(v)) => {
                        Some(Received::new(wire::setpoint_from_wire(&v), w.received_ns))
                    }
                    Ok(_) => None,
                    Err(e) => return Err(bad("setpoint", e)),
                },
                None => None,
            };
            let out = runtime.tick(&ArmInputs {
                now_ns: t.now_ns,
                dt: StepDt::SinceLastStep(t.woke_ns),
                sensors,
                setpoint,
            });
            if out.command.is_some() != t.command || out.status.is_some() != t.status {
                return Err(Box::new(Divergence {
                    t_ns: *t_ns,
                    at: format!("tick {index}"),
                    message: "the runtime's outputs".into(),
                    field: "command, status".into(),
                    recorded: format!("{}, {}", t.command, t.status),
                    replayed: format!("{}, {}", out.command.is_some(), out.status.is_some()),
                }));
            }
            if let Some(cmd) = out.command {
                let msg: Message = wire::command_to_wire(&cmd).into();
                if let Ok(n) = plant_sealer.seal(t.now_ns, PLANT_ID, &msg, &mut buf) {
                    check.check(replay::link::HARDWARE, PLANT_ID, &buf[..n], *t_ns)?;
                }
            }
            if let Some(status) = out.status {
                let msg: Message = wire::status_to_wire(&status).into();
                if let Ok(n) = robotd_sealer.seal(t.now_ns, cfg.member, &msg, &mut buf) {
                    check.check(replay::link::ARM, cfg.member, &buf[..n], *t_ns)?;
                }
            }
        }
        Ok(Replayed {
            ticks: ticks.len() as u64,
            received: 0,
            sent: check.finish()?,
            notes: Vec::new(),
        })
    })();
    Ok(DaemonReplay {
        name: name.to_string(),
        result,
    })
}

/// The `kind` of a robot recorded by `palanquin sim --record`.
pub const KIND_SIM: &str = "sim";

/// The replay of simulated robot `name`: its runtime, verifier and sealer built by the very code
/// `sim` builds them with, from the recorded scenario and seed.
fn sim_setup(
    rec: &Recording,
    path: &Path,
    name: &str,
    meta: &BTreeMap<String, String>,
) -> anyhow::Result<Setup> {
    let r = crate::whatif::recorded_scenario(rec, path)?;
    let scn = crate::scenario::parse(&r.text, &r.path)?;
    let i: usize = field(meta, name, "index")?
        .parse()
        .with_context(|| format!("daemon/{name}: index"))?;
    let robot = crate::sim::replay_robots(&scn, r.seed)?
        .into_iter()
        .nth(i)
        .with_context(|| format!("daemon/{name}: no robot {i} in the recorded scenario"))?;
    Ok(Setup {
        runtime: robot.runtime,
        verifiers: vec![(replay::link::BUS, robot.verifier)],
        bus_sealer: robot.sealer,
        multicast: false,
        hardware: None,
        key: crate::sim::team_key(r.seed),
    })
}

/// The robots a recording can replay: every `daemon/<name>` metadata record, by name.
pub fn robots(rec: &Recording) -> Vec<(String, &BTreeMap<String, String>)> {
    rec.metadata_records()
        .filter_map(|(n, m)| Some((n.strip_prefix("daemon/")?.to_string(), m)))
        .collect()
}

/// Replays `setup` against daemon `name`'s recorded datagrams and ticks.
pub fn replay_daemon(rec: &Recording, name: &str, setup: Setup) -> anyhow::Result<DaemonReplay> {
    let received = datagrams(rec, name, Direction::Rx);
    let sent = datagrams(rec, name, Direction::Tx);
    let ticks: Vec<(u64, TickRecord)> = rec
        .ticks(name)
        .with_context(|| format!("daemon {name}: its ticks"))?;
    Ok(DaemonReplay {
        name: name.to_string(),
        result: setup.replay(&received, &ticks, &sent),
    })
}

/// Replays every robot of the recording at `path` (or only `only`); `key` as [`key_for`].
pub fn run(
    path: &Path,
    only: Option<&str>,
    key: Option<&Path>,
) -> anyhow::Result<(Recording, Vec<DaemonReplay>)> {
    let rec = Recording::open(path).with_context(|| format!("{}", path.display()))?;
    let ours = palanquin_proto::PROTOCOL_VERSION.to_string();
    if rec.protocol_version() != ours {
        bail!(
            "{}: recorded with wire protocol {} by palanquin {}; this build speaks protocol {ours}: \
             its datagrams cannot be verified or sealed alike",
            path.display(),
            rec.protocol_version(),
            rec.palanquin_version()
        );
    }
    let all = robots(&rec);
    if all.is_empty() {
        bail!(
            "{}: no robot to replay (no daemon/<name> metadata: a recording from another tool?)",
            path.display()
        );
    }
    if let Some(o) = only
        && !all.iter().any(|(n, _)| n == o)
    {
        let names: Vec<&str> = all.iter().map(|(n, _)| n.as_str()).collect();
        bail!(
            "{}: no daemon {o} in the recording (it holds {})",
            path.display(),
            names.join(", ")
        );
    }
    let mut key_cache: Option<TeamKey> = None;
    let mut out = Vec::new();
    for (name, meta) in all.iter().filter(|(n, _)| only.is_none_or(|o| o == n)) {
        let kind = field(meta, name, "kind")?;
        // A simulation's key is its seed's; a daemon's is the run's file.
        if key_cache.is_none() && kind != KIND_SIM {
            key_cache = Some(key_for(path, key)?);
        }
        let k = key_cache.as_ref();
        let k = || k.context("the team key");
        match kind {
            KIND_ROBOTD => {
                let setup = robotd_setup(name, meta, k()?)?;
                out.push(replay_daemon(&rec, name, setup)?);
            }
            palanquin_arm_fw::daemon::KIND_ARM_FW => {
                out.push(replay_arm_fw(&rec, name, meta, k()?)?);
            }
            KIND_SIM => {
                let setup = sim_setup(&rec, path, name, meta)?;
                out.push(replay_daemon(&rec, name, setup)?);
            }
            other => bail!("daemon/{name}: kind `{other}` cannot be replayed"),
        }
    }
    Ok((rec, out))
}

/// The recording's first message time, ns (the origin of the times a replay prints).
pub fn origin_ns(rec: &Recording) -> u64 {
    rec.messages().next().map_or(0, |m| m.t_ns)
}

/// One line per daemon: what matched, or the first divergence.
pub fn report(rec: &Recording, replays: &[DaemonReplay]) -> String {
    let t0 = origin_ns(rec);
    let mut s = String::new();
    let ours = env!("CARGO_PKG_VERSION");
    if rec.palanquin_version() != ours {
        s.push_str(&format!(
            "note: recorded by palanquin {}, replayed by {ours}: a change of the cores between them is a divergence too\n",
            rec.palanquin_version()
        ));
    }
    for r in replays {
        match &r.result {
            Ok(ok) => s.push_str(&format!(
                "{}: identical: {} ticks, {} datagrams received verified again, {} sent sealed again, {} notes\n",
                r.name,
                ok.ticks,
                ok.received,
                ok.sent,
                ok.notes.len()
            )),
            Err(d) => s.push_str(&format!(
                "{}: first divergence at {:.3} s: {d}\n",
                r.name,
                d.t_ns.saturating_sub(t0) as f64 * 1e-9
            )),
        }
    }
    s
}
