//! `palanquin supervise GROUP` and `palanquin health GROUP`: a host group's daemons in one
//! container without a shell.
//!
//! The supervisor is the container's first process. It reads the group's daemons from
//! [`crate::compose::DAEMONS_FILE`] in its working directory (the team folder), starts them in
//! order, writes each one's stdout and stderr to `NAME.log` there (and echoes them, prefixed,
//! on its own stderr for `docker logs`), and keeps `GROUP.state.json` up to date: per daemon
//! whether it is starting, ready or has exited, and with what status. A daemon is **ready**
//! once it has said so itself: the plant, arm-fw and robotd print their control loop's
//! real-time status (`loop "NAME": ...; running POLICY PRIO`, `palanquin_rt::RtStatus`) once
//! their sockets are bound and the loop runs (their IO threads' lines, `NAME-io`, do not
//! count); netsim prints each link (`netsim: link ...`)
//! once its listeners are bound. `palanquin health GROUP` (the container's health check)
//! exits 0 when every daemon of the group is ready and none has exited, 1 otherwise, naming
//! who is not.
//!
//! Ending, as `start.sh` does: the group ends with its last daemon (robotd for a robot, else
//! the plant or netsim); the supervisor then sends SIGTERM to the rest, SIGKILL after
//! [`crate::run::GRACE`], writes the final state and exits with that daemon's status. A
//! daemon that ends before it (an arm-fw) is recorded and left to the robotd to notice, as on
//! a robot whose arm computer failed. SIGTERM or SIGINT to the supervisor (`docker stop`) go to
//! the last daemon first (a robotd then stops the team along its path and exits at rest),
//! then to the rest once it has exited or after its grace.

use crate::deploy::DaemonSpec;
use anyhow::{Context, bail};
use palanquin_proto::link::endpoint as link;
use serde::{Deserialize, Serialize};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Where a daemon of a group is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// Started, not ready yet.
    Starting,
    /// It has said it runs (module docs).
    Ready,
    /// It has exited.
    Exited,
}

/// One daemon of the group.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DaemonState {
    /// Its name ("robotd-B").
    pub name: String,
    /// Its program.
    pub program: String,
    /// Its pid in the container.
    pub pid: u32,
    /// Where it is.
    pub phase: Phase,
    /// Exit code, once it exited by itself.
    pub code: Option<i32>,
    /// The signal that ended it, if one did.
    pub signal: Option<i32>,
    /// Whether the supervisor signalled it (the group's end or a stop).
    pub stopped_by_supervisor: bool,
}

/// `GROUP.state.json`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GroupState {
    /// The group.
    pub group: String,
    /// Its daemons, in start order.
    pub daemons: Vec<DaemonState>,
    /// The supervisor has finished: every daemon has exited.
    pub ended: bool,
}

impl GroupState {
    /// Healthy: every daemon ready, none exited. `Err` says who is not and why.
    pub fn health(&self) -> Result<(), String> {
        let bad: Vec<String> = self
            .daemons
            .iter()
            .filter(|d| d.phase != Phase::Ready)
            .map(|d| match d.phase {
                Phase::Starting => format!("{} starting", d.name),
                _ => format!(
                    "{} exited ({})",
                    d.name,
                    match (d.code, d.signal) {
                        (Some(c), _) => format!("code {c}"),
                        (_, Some(s)) => format!("signal {s}"),
                        _ => "status unknown".into(),
                    }
                ),
            })
            .collect();
        if self.daemons.is_empty() {
            Err(format!("group {}: no daemon started", self.group))
        } else if bad.is_empty() {
            Ok(())
        } else {
            Err(format!("group {}: {}", self.group, bad.join(", ")))
        }
    }
}

/// Whether `line` of `program`'s output says that it runs (module docs): its control loop's
/// status, not one of its IO threads' (`NAME-io`, printed first with `--rt`).
pub fn says_ready(program: &str, line: &str) -> bool {
    match program {
        "netsim" => line.starts_with("netsim: link "),
        _ => {
            let name = line
                .split_once("loop \"")
                .and_then(|(_, rest)| rest.split_once('"'))
                .map(|(name, _)| name);
            name.is_some_and(|n| !n.ends_with("-io")) && line.contains("; running ")
        }
    }
}

/// The state file of `group` in `dir`.
pub fn state_path(dir: &Path, group: &str) -> PathBuf {
    dir.join(format!("{group}.state.json"))
}

/// Reads a group's state file (`None` while there is none or it does not parse).
pub fn read_state(dir: &Path, group: &str) -> Option<GroupState> {
    let text = std::fs::read_to_string(state_path(dir, group)).ok()?;
    serde_json::from_str(&text).ok()
}

/// Writes the state atomically (a reader never sees half a file).
fn write_state(dir: &Path, s: &GroupState) -> std::io::Result<()> {
    let path = state_path(dir, &s.group);
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, serde_json::to_string_pretty(s).unwrap_or_default())?;
    std::fs::rename(tmp, path)
}

/// `palanquin health GROUP`: `Ok` when healthy, else why not.
pub fn health(dir: &Path, group: &str) -> anyhow::Result<()> {
    let s = read_state(dir, group).with_context(|| {
        format!(
            "{}: no state yet (is `palanquin supervise {group}` running here?)",
            state_path(dir, group).display()
        )
    })?;
    s.health().map_err(anyhow::Error::msg)
}

/// The daemons of `group` from `dir`'s daemons file.
fn group_daemons(dir: &Path, group: &str) -> anyhow::Result<Vec<DaemonSpec>> {
    let path = dir.join(crate::compose::DAEMONS_FILE);
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    let all: Vec<DaemonSpec> =
        serde_json::from_str(&text).with_context(|| format!("{}", path.display()))?;
    let mine: Vec<DaemonSpec> = all.iter().filter(|d| d.group == group).cloned().collect();
    if mine.is_empty() {
        let mut groups: Vec<&str> = all.iter().map(|d| d.group.as_str()).collect();
        groups.dedup();
        bail!(
            "{}: no group `{group}` (groups: {})",
            path.display(),
            groups.join(", ")
        );
    }
    Ok(mine)
}

#[allow(unsafe_code)]
fn signal(pid: u32, sig: i32) {
    if let Ok(p) = i32::try_from(pid)
        && p > 1
    {
        // SAFETY: kill(2) has no memory effects; the pid is a child not yet reaped.
        unsafe {
            libc::kill(p, sig);
        }
    }
}

/// Copies a daemon's output to its log and to our stderr, marking it ready when it says so.
fn pump(
    from: impl std::io::Read + Send + 'static,
    mut log: std::fs::File,
    program: String,
    name: String,
    ready: Arc<Mutex<Vec<bool>>>,
    k: usize,
) {
    std::thread::spawn(move || {
        for line in BufReader::new(from).lines() {
            let Ok(line) = line else { break };
            let _ = writeln!(log, "{line}");
            eprintln!("{name}: {line}");
            if says_ready(&program, &line) {
                ready.lock().unwrap_or_else(|e| e.into_inner())[k] = true;
            }
        }
    });
}

/// Runs `group`'s daemons from the team folder `dir` (module docs); returns the exit code of
/// the group's last daemon (2 if it has none).
pub fn supervise(dir: &Path, group: &str, bin_dir: Option<&Path>) -> anyhow::Result<i32> {
    let specs = group_daemons(dir, group)?;
    let ready = Arc::new(Mutex::new(vec![false; specs.len()]));
    let mut kids: Vec<(DaemonSpec, Child)> = Vec::new();
    let mut state = GroupState {
        group: group.into(),
        ..GroupState::default()
    };
    for (k, spec) in specs.iter().enumerate() {
        let exe = match bin_dir {
            Some(d) => d.join(&spec.program),
            None => crate::deploy::binary(&spec.program),
        };
        let log_path = dir.join(format!("{}.log", spec.name));
        let log = std::fs::File::create(&log_path)
            .with_context(|| format!("{}: log file", log_path.display()))?;
        let mut child = Command::new(&exe)
            .args(&spec.args)
            .current_dir(dir)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .with_context(|| format!("starting {} ({})", spec.name, exe.display()))?;
        if let Some(o) = child.stdout.take() {
            pump(
                o,
                log.try_clone()?,
                spec.program.clone(),
                spec.name.clone(),
                ready.clone(),
                k,
            );
        }
        if let Some(e) = child.stderr.take() {
            pump(
                e,
                log,
                spec.program.clone(),
                spec.name.clone(),
                ready.clone(),
                k,
            );
        }
        state.daemons.push(DaemonState {
            name: spec.name.clone(),
            program: spec.program.clone(),
            pid: child.id(),
            phase: Phase::Starting,
            code: None,
            signal: None,
            stopped_by_supervisor: false,
        });
        kids.push((spec.clone(), child));
    }
    write_state(dir, &state)?;
    let last = kids.len() - 1;
    let state = std::cell::RefCell::new(state);
    let kids = std::cell::RefCell::new(kids);
    // Reaps what exited, marks who is ready, writes the file on a change; true once the
    // group's last daemon has exited.
    let poll = || -> bool {
        let mut s = state.borrow_mut();
        let before = s.clone();
        let r = ready.lock().unwrap_or_else(|e| e.into_inner()).clone();
        for (k, (_, c)) in kids.borrow_mut().iter_mut().enumerate() {
            let d = &mut s.daemons[k];
            if d.phase == Phase::Exited {
                continue;
            }
            if let Ok(Some(st)) = c.try_wait() {
                d.phase = Phase::Exited;
                d.code = st.code();
                d.signal = std::os::unix::process::ExitStatusExt::signal(&st);
            } else if r[k] {
                d.phase = Phase::Ready;
            }
        }
        if *s != before
            && let Err(e) = write_state(dir, &s)
        {
            eprintln!("supervise {group}: {e}");
        }
        s.daemons[last].phase == Phase::Exited
    };
    link::wait_for_end(Duration::from_millis(50), None, poll)?;
    // The last daemon first (if it still runs: a stop), then the rest.
    for order in [true, false] {
        let deadline = Instant::now()
            + if order {
                Duration::from_secs(10)
            } else {
                crate::run::GRACE
            };
        {
            let mut s = state.borrow_mut();
            for (k, (_, c)) in kids.borrow().iter().enumerate() {
                let d = &mut s.daemons[k];
                if d.phase != Phase::Exited && (k == last) == order {
                    signal(c.id(), libc::SIGTERM);
                    d.stopped_by_supervisor = true;
                }
            }
        }
        while Instant::now() < deadline {
            poll();
            let s = state.borrow();
            let running = s
                .daemons
                .iter()
                .enumerate()
                .any(|(k, d)| d.phase != Phase::Exited && (order == (k == last) || !order));
            if !running {
                break;
            }
            drop(s);
            std::thread::sleep(Duration::from_millis(50));
        }
    }
    for (k, (_, c)) in kids.borrow_mut().iter_mut().enumerate() {
        let mut s = state.borrow_mut();
        let d = &mut s.daemons[k];
        if d.phase != Phase::Exited {
            let _ = c.kill();
            let st = c.wait().ok();
            d.phase = Phase::Exited;
            d.code = st.and_then(|x| x.code());
            d.signal = st.and_then(|x| std::os::unix::process::ExitStatusExt::signal(&x));
            d.stopped_by_supervisor = true;
        }
    }
    let mut s = state.into_inner();
    s.ended = true;
    write_state(dir, &s)?;
    let d = &s.daemons[last];
    Ok(d.code.unwrap_or(128 + d.signal.unwrap_or(0)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn daemon(name: &str, phase: Phase, code: Option<i32>) -> DaemonState {
        DaemonState {
            name: name.into(),
            program: "robotd".into(),
            pid: 7,
            phase,
            code,
            signal: None,
            stopped_by_supervisor: false,
        }
    }

    #[test]
    fn healthy_means_every_daemon_ready_and_none_exited() {
        let mut s = GroupState {
            group: "B".into(),
            daemons: vec![
                daemon("arm-fw-B", Phase::Ready, None),
                daemon("robotd-B", Phase::Starting, None),
            ],
            ended: false,
        };
        assert_eq!(s.health(), Err("group B: robotd-B starting".into()));
        s.daemons[1].phase = Phase::Ready;
        assert_eq!(s.health(), Ok(()));
        s.daemons[0] = daemon("arm-fw-B", Phase::Exited, Some(2));
        assert_eq!(s.health(), Err("group B: arm-fw-B exited (code 2)".into()));
        s.daemons.clear();
        assert!(s.health().is_err());
    }

    #[test]
    fn a_daemon_is_ready_when_its_loop_says_it_runs() {
        let line = "robotd 2: loop \"robotd\": timer slack 1 ns granted, SCHED_FIFO not \
                    requested, mlockall not requested, cpu not requested, cpu_dma_latency not \
                    requested; running SCHED_OTHER 0";
        assert!(says_ready("robotd", line));
        let io = "robotd: loop \"robotd-io\": timer slack 1 ns granted, SCHED_FIFO 79 DENIED \
                  (EPERM); running SCHED_OTHER 0";
        assert!(
            !says_ready("robotd", io),
            "an IO thread's status is not the loop's"
        );
        let plant =
            "plant: loop \"plant-physics\": timer slack 1 ns granted; running SCHED_OTHER 0";
        assert!(says_ready("plant", plant));
        assert!(!says_ready(
            "robotd",
            "robotd 2: waiting for the team: member 1"
        ));
        assert!(says_ready(
            "netsim",
            "netsim: link to B: 0.0.0.0:7062 -> 10.79.1.12:7032"
        ));
        assert!(!says_ready("netsim", "netsim: warning: x"));
    }
}
