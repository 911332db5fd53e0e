//! The Docker CLI, as the rest of the crate uses it: is an engine there, the size of an image,
//! compose up and down, free subnets, a project's containers and networks, and their removal.
//!
//! Every call runs `docker` (or `docker compose` / `docker-compose`) as a child process and
//! turns a failure into an error that names the command and what it printed. Nothing here
//! decides anything about the team.

use crate::compose::{self, Nets};
use anyhow::{Context, bail};
use std::net::Ipv4Addr;
use std::path::Path;
use std::process::{Command, Output, Stdio};

/// Runs `docker ARGS`; stdout on success.
pub fn docker(args: &[&str]) -> anyhow::Result<String> {
    out(
        Command::new("docker").args(args),
        &format!("docker {}", args.join(" ")),
    )
}

fn out(cmd: &mut Command, what: &str) -> anyhow::Result<String> {
    let o: Output = cmd
        .stdin(Stdio::null())
        .output()
        .with_context(|| format!("{what}: cannot run (is Docker installed?)"))?;
    if !o.status.success() {
        bail!(
            "{what}: {} ({})",
            String::from_utf8_lossy(&o.stderr).trim(),
            o.status
        );
    }
    Ok(String::from_utf8_lossy(&o.stdout).into_owned())
}

/// The engine's version, or why no engine answers.
pub fn engine() -> anyhow::Result<String> {
    Ok(docker(&["version", "--format", "{{.Server.Version}}"])?
        .trim()
        .to_string())
}

/// The size of image `tag`, bytes.
pub fn image_size(tag: &str) -> anyhow::Result<u64> {
    let s = docker(&["image", "inspect", "--format", "{{.Size}}", tag])?;
    s.trim()
        .parse()
        .with_context(|| format!("docker image inspect {tag}: size `{}`", s.trim()))
}

/// Whether image `tag` exists here.
pub fn has_image(tag: &str) -> bool {
    docker(&["image", "inspect", "--format", "{{.Id}}", tag]).is_ok()
}

/// The compose command: `docker compose` (the plugin) where it answers, else `docker-compose`.
fn compose_command() -> Vec<&'static str> {
    let plugin = Command::new("docker")
        .args(["compose", "version"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if plugin {
        vec!["docker", "compose"]
    } else {
        vec!["docker-compose"]
    }
}

/// `compose -f DIR/docker-compose.yml -p PROJECT ARGS`.
pub fn compose(dir: &Path, project: &str, args: &[&str]) -> anyhow::Result<String> {
    let c = compose_command();
    let file = dir.join(compose::FILE);
    let mut cmd = Command::new(c[0]);
    cmd.args(&c[1..])
        .arg("-f")
        .arg(&file)
        .args(["-p", project])
        .args(args);
    out(
        &mut cmd,
        &format!("{} -p {project} {}", c.join(" "), args.join(" ")),
    )
}

/// Every IPv4 subnet this machine routes or Docker holds, as `A.B.C.` prefixes of /24s and
/// wider: the text of `ip -4 route` and of every network's IPAM.
fn used_subnets() -> String {
    let mut s = Command::new("ip")
        .args(["-4", "route", "show", "table", "all"])
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).into_owned())
        .unwrap_or_default();
    if let Ok(ids) = docker(&["network", "ls", "-q"]) {
        let ids: Vec<&str> = ids.split_whitespace().collect();
        if !ids.is_empty() {
            let mut args = vec![
                "network",
                "inspect",
                "--format",
                "{{range .IPAM.Config}}{{.Subnet}} {{end}}",
            ];
            args.extend(ids);
            s += &docker(&args).unwrap_or_default();
        }
    }
    s
}

/// Three consecutive /24s `10.79.C.0` to `10.79.C+2.0` that no route or Docker network of
/// this machine uses, trying from C = `start` (mod 240).
pub fn free_nets(start: u8) -> anyhow::Result<Nets> {
    let used = used_subnets();
    let taken = |c: u8| {
        let p = format!("10.79.{c}.");
        used.contains(&p) || used.contains("10.79.0.0/16") || used.contains("10.0.0.0/8")
    };
    for k in 0..80u16 {
        let c = 3 * ((u16::from(start) + k) % 80) as u8 + 10;
        if !(taken(c) || taken(c + 1) || taken(c + 2)) {
            return Nets::from_first(Ipv4Addr::new(10, 79, c, 0)).map_err(anyhow::Error::from);
        }
    }
    bail!(
        "no three free /24s in 10.79.10.0 to 10.79.249.0 on this machine (ip route, docker network ls)"
    )
}

/// A container's state: (name, status as Docker says it, exit code).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ContainerState {
    /// Its name.
    pub name: String,
    /// "created", "running", "paused", "exited", ...
    pub status: String,
    /// Its first process's exit code (137: SIGKILL).
    pub exit_code: i32,
}

/// The states of the containers `names` (those that exist).
pub fn states(names: &[String]) -> Vec<ContainerState> {
    let mut args = vec![
        "inspect",
        "--format",
        "{{.Name}} {{.State.Status}} {{.State.ExitCode}}",
    ];
    args.extend(names.iter().map(String::as_str));
    // inspect fails if any is missing but still prints the others.
    let o = Command::new("docker").args(&args).output();
    let text = o
        .map(|o| String::from_utf8_lossy(&o.stdout).into_owned())
        .unwrap_or_default();
    text.lines()
        .filter_map(|l| {
            let mut f = l.split_whitespace();
            Some(ContainerState {
                name: f.next()?.trim_start_matches('/').to_string(),
                status: f.next()?.to_string(),
                exit_code: f.next()?.parse().ok()?,
            })
        })
        .collect()
}

/// What of `project` exists: (containers, networks), by name.
pub fn leftovers(project: &str) -> (Vec<String>, Vec<String>) {
    let label = format!("label={}={project}", compose::PROJECT_LABEL);
    let list = |args: &[&str]| -> Vec<String> {
        docker(args)
            .map(|s| s.split_whitespace().map(String::from).collect())
            .unwrap_or_default()
    };
    (
        list(&["ps", "-a", "--filter", &label, "--format", "{{.Names}}"]),
        list(&["network", "ls", "--filter", &label, "--format", "{{.Name}}"]),
    )
}

/// Removes every container and network of `project` (by its label), whatever state they are
/// in; what could not be removed is in the error.
pub fn remove(project: &str) -> anyhow::Result<()> {
    let (containers, _) = leftovers(project);
    if !containers.is_empty() {
        let mut args = vec!["rm", "--force", "--volumes"];
        args.extend(containers.iter().map(String::as_str));
        let _ = docker(&args);
    }
    let (_, networks) = leftovers(project);
    if !networks.is_empty() {
        let mut args = vec!["network", "rm"];
        args.extend(networks.iter().map(String::as_str));
        let _ = docker(&args);
    }
    let (c, n) = leftovers(project);
    if !(c.is_empty() && n.is_empty()) {
        bail!("project {project}: could not remove containers {c:?} and networks {n:?}");
    }
    Ok(())
}

/// `docker kill --signal SIG NAMES` (those not running are skipped by Docker with an error,
/// which is ignored: the caller only signals what should still run).
pub fn kill(names: &[String], signal: &str) {
    if names.is_empty() {
        return;
    }
    let mut args = vec!["kill", "--signal", signal];
    args.extend(names.iter().map(String::as_str));
    let _ = Command::new("docker")
        .args(&args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status();
}
