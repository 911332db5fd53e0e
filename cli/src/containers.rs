//! The team of `palanquin run --containers`: every host group in its container, from the
//! compose file `palanquin export --compose` writes, on networks created for the run.
//!
//! [`Team::create`] writes the compose file into the run's folder and creates the networks
//! and containers without starting them (`compose up --no-start`), so the collector can bind
//! the telemetry network's gateway before any daemon sends; [`Team::start`] starts them (the
//! robots once the plant and netsim are healthy). While the team runs, [`Team::poll`] reads
//! each group's state file (its supervisor's, [`crate::supervise`]: every daemon's exit
//! status as it happens) and, once a second, Docker's view of the containers, so that a
//! container that died whole (`docker kill`) counts its daemons as killed. [`Team::stop`]
//! ends the robots first (SIGTERM to their containers: each robotd stops the team along its
//! path and exits at rest), then the rest, then SIGKILL. Dropping the [`Team`] removes every
//! container and network of the project, on every path (an error, a panic, Ctrl-C).

use crate::compose::{self, ComposeFile};
use crate::deploy::DaemonSpec;
use crate::docker;
use crate::run::{GRACE, ProcessOutcome};
use crate::supervise::{self, GroupState, Phase};
use anyhow::Context as _;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// How often Docker is asked about the containers while the team runs.
const INSPECT_EVERY: Duration = Duration::from_secs(1);

/// A run's containers.
pub struct Team {
    project: String,
    dir: PathBuf,
    /// (group, container), in start order.
    groups: Vec<(String, String)>,
    daemons: Vec<DaemonSpec>,
    /// Latest state file per group.
    states: BTreeMap<String, GroupState>,
    /// Containers Docker reports as no longer running: their exit code.
    gone: BTreeMap<String, i32>,
    /// Groups this run signalled.
    signalled: BTreeSet<String>,
    inspected: Option<Instant>,
}

impl Team {
    /// Writes `file` into `dir` and creates its networks and containers (not started).
    pub fn create(
        dir: &Path,
        project: &str,
        file: &ComposeFile,
        daemons: &[DaemonSpec],
    ) -> anyhow::Result<Team> {
        std::fs::write(dir.join(compose::FILE), compose::text(file))?;
        let mut groups: Vec<(String, String)> = Vec::new();
        for d in daemons {
            if !groups.iter().any(|(g, _)| *g == d.group) {
                groups.push((d.group.clone(), compose::container_name(project, &d.group)));
            }
        }
        let team = Team {
            project: project.into(),
            dir: dir.into(),
            groups,
            daemons: daemons.to_vec(),
            states: BTreeMap::new(),
            gone: BTreeMap::new(),
            signalled: BTreeSet::new(),
            inspected: None,
        };
        // Whatever an earlier run of the same project left (killed before its clean-up).
        docker::remove(project)?;
        docker::compose(dir, project, &["up", "--no-start"])?;
        Ok(team)
    }

    /// Starts every container (compose orders the robots after the healthy plant and netsim).
    pub fn start(&mut self) -> anyhow::Result<()> {
        docker::compose(&self.dir, &self.project, &["up", "--detach"])?;
        Ok(())
    }

    /// The containers, (group, name).
    pub fn containers(&self) -> &[(String, String)] {
        &self.groups
    }

    fn daemon_ended(&self, spec: &DaemonSpec) -> bool {
        let own = self
            .states
            .get(&spec.group)
            .and_then(|s| s.daemons.iter().find(|d| d.name == spec.name))
            .is_some_and(|d| d.phase == Phase::Exited);
        own || self.container_gone(&spec.group)
    }

    fn container_gone(&self, group: &str) -> bool {
        self.groups
            .iter()
            .any(|(g, c)| g == group && self.gone.contains_key(c))
    }

    /// Reads what changed; returns how many robotds still run.
    pub fn poll(&mut self) -> usize {
        for (g, _) in &self.groups {
            if let Some(s) = supervise::read_state(&self.dir, g) {
                self.states.insert(g.clone(), s);
            }
        }
        if self.inspected.is_none_or(|t| t.elapsed() >= INSPECT_EVERY) {
            self.inspected = Some(Instant::now());
            let names: Vec<String> = self.groups.iter().map(|(_, c)| c.clone()).collect();
            for st in docker::states(&names) {
                if st.status == "exited" || st.status == "dead" {
                    self.gone.insert(st.name, st.exit_code);
                }
            }
        }
        self.daemons
            .iter()
            .filter(|d| d.program == "robotd" && !self.daemon_ended(d))
            .count()
    }

    fn signal_groups(&mut self, robots: bool, signal: &str) {
        let names: Vec<String> = self
            .groups
            .iter()
            .filter(|(g, c)| {
                let is_robot = self
                    .daemons
                    .iter()
                    .any(|d| &d.group == g && d.program == "robotd");
                is_robot == robots && !self.gone.contains_key(c)
            })
            .map(|(g, c)| {
                self.signalled.insert(g.clone());
                c.clone()
            })
            .collect();
        docker::kill(&names, signal);
    }

    fn wait_gone(&mut self, robots: bool, limit: Duration) {
        let t = Instant::now();
        loop {
            self.inspected = None;
            self.poll();
            let running = self.groups.iter().any(|(g, c)| {
                let is_robot = self
                    .daemons
                    .iter()
                    .any(|d| &d.group == g && d.program == "robotd");
                is_robot == robots && !self.gone.contains_key(c)
            });
            if !running || t.elapsed() >= limit {
                return;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// Ends every container still running: the robots first (SIGTERM, up to `robot_grace`),
    /// then the plant and netsim (SIGTERM, up to [`GRACE`]), then SIGKILL. Returns the names
    /// of the daemons this ended.
    pub fn stop(&mut self, robot_grace: Duration) -> Vec<String> {
        self.inspected = None;
        self.poll();
        let before: Vec<String> = self
            .daemons
            .iter()
            .filter(|d| !self.daemon_ended(d))
            .map(|d| d.name.clone())
            .collect();
        for robots in [true, false] {
            self.signal_groups(robots, "TERM");
            self.wait_gone(robots, if robots { robot_grace } else { GRACE * 2 });
        }
        let left: Vec<String> = self
            .groups
            .iter()
            .filter(|(_, c)| !self.gone.contains_key(c))
            .map(|(_, c)| c.clone())
            .collect();
        docker::kill(&left, "KILL");
        self.wait_gone(true, Duration::from_secs(5));
        self.wait_gone(false, Duration::from_secs(5));
        before
    }

    /// Every daemon's fate, in the deployment's order: from its supervisor's state file, or,
    /// when its container died whole, from the container's exit (137 is SIGKILL).
    /// `stopped_by_run`: the daemons [`Team::stop`] found running.
    pub fn outcomes(&self, stopped_by_run: &[String]) -> Vec<ProcessOutcome> {
        self.daemons
            .iter()
            .map(|spec| {
                let own = self
                    .states
                    .get(&spec.group)
                    .and_then(|s| s.daemons.iter().find(|d| d.name == spec.name))
                    .filter(|d| d.phase == Phase::Exited);
                let container = &compose::container_name(&self.project, &spec.group);
                let (code, signal, pid) = match own {
                    Some(d) => (d.code, d.signal, d.pid),
                    None => match self.gone.get(container) {
                        Some(&c) if c > 128 => (None, Some(c - 128), 0),
                        Some(&c) => (Some(c), None, 0),
                        None => (None, None, 0),
                    },
                };
                ProcessOutcome {
                    name: spec.name.clone(),
                    pid,
                    code,
                    signal,
                    // Ended by the run's machinery: this run's signal, or its group's supervisor
                    // when the group ended (a robot's arm-fw after its robotd).
                    stopped_by_run: (stopped_by_run.contains(&spec.name)
                        && self.signalled.contains(&spec.group))
                        || own.is_some_and(|d| d.stopped_by_supervisor),
                    cpu_s: None,
                }
            })
            .collect()
    }
}

impl Drop for Team {
    fn drop(&mut self) {
        // compose down removes the containers and the networks; the label catches the rest.
        let _ = docker::compose(
            &self.dir,
            &self.project,
            &["down", "--volumes", "--remove-orphans", "--timeout", "2"],
        );
        if let Err(e) = docker::remove(&self.project) {
            eprintln!("palanquin run: {e:#}");
        }
    }
}

/// Writes the deployment's daemons ([`compose::DAEMONS_FILE`]) for the supervisors.
pub fn write_daemons(dir: &Path, d: &crate::deploy::Deployment) -> anyhow::Result<()> {
    let path = dir.join(compose::DAEMONS_FILE);
    std::fs::write(&path, serde_json::to_string_pretty(&d.daemons)? + "\n")
        .with_context(|| path.display().to_string())
}

/// The user the containers run as (`uid:gid`), with the team folder `dir` made theirs.
///
/// As root: the image's own user ([`crate::image::UID`]), which then owns the folder (it
/// writes its logs and summaries there) and the team key (mode 0600: only its owner reads
/// it). As anyone else: that user, who owns them already (a container never runs as root).
pub fn hand_over(dir: &Path) -> anyhow::Result<String> {
    #[allow(unsafe_code)]
    // SAFETY: geteuid and getegid only read the process's credentials.
    let (uid, gid) = unsafe { (libc::geteuid(), libc::getegid()) };
    if uid != 0 {
        return Ok(format!("{uid}:{gid}"));
    }
    let id = crate::image::UID;
    for p in [dir.to_path_buf(), dir.join("team.key")] {
        std::os::unix::fs::chown(&p, Some(id), Some(id))
            .with_context(|| format!("{}: chown to {id}", p.display()))?;
    }
    Ok(format!("{id}:{id}"))
}
