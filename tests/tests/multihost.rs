//! Several hosts (issue 6): exp1 as `palanquin export --host ...` writes it, each host a
//! network namespace of its own, started with the exported `start.sh` exactly as an operator
//! would on separate machines.
//!
//! Topology per test run (names and subnet unique to this process and test):
//!
//! ```text
//!   ns pq<pid><t>-plant   ns pq<pid><t>-A     ns pq<pid><t>-B
//!     eth0 10.77.X.1        eth0 10.77.X.2      eth0 10.77.X.3
//!        |                     |                   |
//!     v-plant ------------- v-A ---- br0 ------ v-B        (ns pq<pid><t>-br)
//! ```
//!
//! The bridge lives in a namespace of its own, so nothing in the machine's own network
//! namespace changes (no routes, no firewall rules, no bridge netfilter). Everything is torn
//! down by [`Site`]'s `Drop` on every path, panics included: every process group the test
//! started is stopped (SIGTERM, then SIGKILL), whatever still runs inside the namespaces is
//! killed by pid, and the namespaces are deleted (which deletes their veths and the bridge).
//!
//! Needs root and `ip netns` (iproute2); CI runs as root. Elsewhere each test says why it is
//! skipped (`palanquin_rt::capability::skip`: visible in the normal output) and passes; in CI
//! (`CI` set) it fails instead.
//!
//! Exit statuses: the exported `start.sh` waits for all daemons of its group and exits with
//! one status for the group, and B's group also holds its arm-fw (which, like firmware, runs
//! until it is stopped). To observe each robotd's own exit status the tests point
//! `PALANQUIN_BIN` at a folder of the real binaries (symlinks into [`palanquin_tests::bin_dir`]) where
//! `robotd` is a small shim: it runs the real robotd, forwards SIGINT/SIGTERM to it and writes
//! its exit status to `robotd-NAME.exit` beside its summary.

use palanquin_rt::capability::{Capability, skip};
use std::fs::File;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// The host groups of exp1 and their host numbers in the test's /24.
const HOSTS: [(&str, u8); 3] = [("plant", 1), ("A", 2), ("B", 3)];

/// The daemons' SCHED_FIFO priority (`palanquin run --rt`'s default).
const RT_PRIORITY: &str = "80";

/// The whole run's limit: the task takes about 25 s of real time.
const RUN_LIMIT: Duration = Duration::from_secs(120);

/// Plant time of exp1's tightest point, in its 1.5 m arc (tests/run_faults.rs), s; the plant
/// runs in real time from "physics starts".
const EXP1_MID_TURN_S: f64 = 10.0;

/// How long a start.sh may take to stop its daemons after SIGTERM (robotd and plant write
/// their summaries first; the start script's own daemons stop within a second when idle).
const STOP_LIMIT: Duration = Duration::from_secs(20);

/// Why these tests cannot run here, if they cannot: the capability missing and the reason.
fn skip_reason() -> Option<(Capability, String)> {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    // "Uid: real effective saved fs".
    let euid = status
        .lines()
        .find_map(|l| l.strip_prefix("Uid:"))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|u| u.parse::<u32>().ok());
    if euid != Some(0) {
        return Some((
            Capability::Root,
            format!(
                "not root (effective uid {}): network namespaces need root",
                euid.map_or("unknown".into(), |u| u.to_string())
            ),
        ));
    }
    let netns = Capability::NetworkNamespaces;
    match Command::new("ip").args(["netns", "list"]).output() {
        Err(e) => Some((netns, format!("`ip` (iproute2) cannot run: {e}"))),
        Ok(o) if !o.status.success() => Some((
            netns,
            format!(
                "`ip netns list` fails: {}",
                String::from_utf8_lossy(&o.stderr).trim()
            ),
        )),
        Ok(_) => None,
    }
}

/// Runs `ip ARGS`; the error names the command and what it printed.
fn ip(args: &[&str]) -> Result<(), String> {
    let o = Command::new("ip")
        .args(args)
        .stdin(Stdio::null())
        .output()
        .map_err(|e| format!("ip {}: {e}", args.join(" ")))?;
    if o.status.success() {
        Ok(())
    } else {
        Err(format!(
            "ip {}: {} ({})",
            args.join(" "),
            String::from_utf8_lossy(&o.stderr).trim(),
            o.status
        ))
    }
}

/// Sends `sig` to process `pid` (> 1), or to process group `-pid` when `pid` < -1: only
/// processes and groups this test started.
#[allow(unsafe_code)]
fn signal(pid: i32, sig: i32) {
    if pid.unsigned_abs() > 1 {
        // SAFETY: kill(2) takes plain integers and touches no memory of ours.
        unsafe {
            libc::kill(pid, sig);
        }
    }
}

/// The pid of a child as kill(2) takes it.
fn pid_of(c: &Child) -> i32 {
    i32::try_from(c.id()).unwrap_or(0)
}

/// The test's namespaces, bridge and veth pairs; deleted on drop.
struct Net {
    /// Namespace name per host group, as in [`HOSTS`].
    ns: Vec<(String, String)>,
    /// The bridge's namespace.
    bridge_ns: String,
    /// The /24 of the test, `10.77.X`.
    subnet: String,
    /// Namespaces that exist now (created by us), for the clean-up.
    created: Vec<String>,
}

impl Net {
    /// The namespaces of test `tag` ("a", "b", ...) for this process.
    ///
    /// `Ok(Err(why))` when namespaces cannot be created here at all (the first `ip netns
    /// add` fails: e.g. a container without CAP_SYS_ADMIN): the caller skips. Any later
    /// failure is an error.
    fn create(tag: &str, slot: u8) -> Result<Result<Net, String>, String> {
        let prefix = format!("pq{}{tag}", std::process::id());
        let subnet = free_subnet(slot)?;
        let mut net = Net {
            ns: HOSTS
                .iter()
                .map(|(g, _)| (g.to_string(), format!("{prefix}-{g}")))
                .collect(),
            bridge_ns: format!("{prefix}-br"),
            subnet,
            created: Vec::new(),
        };
        let mut all: Vec<String> = vec![net.bridge_ns.clone()];
        all.extend(net.ns.iter().map(|(_, n)| n.clone()));
        // A namespace left behind by an earlier process with the same pid (after SIGKILL).
        for n in &all {
            if Path::new("/run/netns").join(n).exists() {
                kill_namespace_pids(n);
                let _ = ip(&["netns", "del", n]);
            }
        }
        if let Err(e) = ip(&["netns", "add", &net.bridge_ns]) {
            return Ok(Err(e));
        }
        net.created.push(net.bridge_ns.clone());
        let br = net.bridge_ns.clone();
        ip(&["-n", &br, "link", "set", "lo", "up"])?;
        ip(&["-n", &br, "link", "add", "br0", "type", "bridge"])?;
        ip(&["-n", &br, "link", "set", "br0", "up"])?;
        for ((group, ns), (_, host)) in net.ns.clone().iter().zip(HOSTS) {
            ip(&["netns", "add", ns])?;
            net.created.push(ns.clone());
            ip(&["-n", ns, "link", "set", "lo", "up"])?;
            let side = format!("v-{group}");
            ip(&[
                "-n", &br, "link", "add", &side, "type", "veth", "peer", "name", "eth0", "netns",
                ns,
            ])?;
            ip(&["-n", &br, "link", "set", &side, "master", "br0"])?;
            ip(&["-n", &br, "link", "set", &side, "up"])?;
            let addr = format!("{}.{host}/24", net.subnet);
            ip(&["-n", ns, "addr", "add", &addr, "dev", "eth0"])?;
            ip(&["-n", ns, "link", "set", "eth0", "up"])?;
        }
        Ok(Ok(net))
    }

    /// The namespace of a host group.
    fn of(&self, group: &str) -> &str {
        &self
            .ns
            .iter()
            .find(|(g, _)| g == group)
            .expect("a host group of exp1")
            .1
    }

    /// The address of a host group.
    fn addr(&self, group: &str) -> String {
        let host = HOSTS.iter().find(|(g, _)| *g == group).expect("group").1;
        format!("{}.{host}", self.subnet)
    }

    /// Pulls the cable of `group` at the bridge: the bridge-side veth goes down, so the host
    /// sees its carrier drop (as when a switch port dies) and nothing passes either way.
    fn link_down(&self, group: &str) -> Result<(), String> {
        ip(&[
            "-n",
            &self.bridge_ns,
            "link",
            "set",
            &format!("v-{group}"),
            "down",
        ])
    }

    /// Processes that still run in the test's host namespaces.
    fn pids(&self) -> Vec<(String, Vec<i32>)> {
        self.ns
            .iter()
            .map(|(_, n)| (n.clone(), namespace_pids(n)))
            .filter(|(_, p)| !p.is_empty())
            .collect()
    }
}

impl Drop for Net {
    fn drop(&mut self) {
        for n in self.created.iter().rev() {
            kill_namespace_pids(n);
            if let Err(e) = ip(&["netns", "del", n]) {
                eprintln!("clean-up: {e}");
            }
        }
    }
}

/// The pids inside namespace `ns` (`ip netns pids`).
fn namespace_pids(ns: &str) -> Vec<i32> {
    Command::new("ip")
        .args(["netns", "pids", ns])
        .output()
        .map(|o| {
            String::from_utf8_lossy(&o.stdout)
                .split_whitespace()
                .filter_map(|p| p.parse().ok())
                .collect()
        })
        .unwrap_or_default()
}

/// SIGKILL to everything still inside `ns` (only processes this test started live there).
fn kill_namespace_pids(ns: &str) {
    for p in namespace_pids(ns) {
        signal(p, libc::SIGKILL);
    }
}

/// A /24 `10.77.X` derived from the pid and `slot` that no address or route of the machine's
/// own namespace uses.
fn free_subnet(slot: u8) -> Result<String, String> {
    let seen = |args: &[&str]| {
        Command::new("ip")
            .args(args)
            .output()
            .map(|o| String::from_utf8_lossy(&o.stdout).into_owned())
            .unwrap_or_default()
    };
    let used = seen(&["-4", "-o", "addr"]) + &seen(&["-4", "route", "show", "table", "all"]);
    let start = (std::process::id() % 100) as u8 * 2 + slot % 2;
    (0..200u8)
        .map(|k| 20 + (start + k * 2) % 200)
        .map(|x| format!("10.77.{x}"))
        .find(|s| !used.contains(&format!("{s}.")))
        .ok_or_else(|| "every 10.77.X.0/24 with X in 20..220 is in use here".into())
}

/// The robotd shim of the module docs: the real binary's path is written in.
fn robotd_shim(real: &Path) -> String {
    format!(
        r#"#!/bin/sh
# multihost test shim: runs the real robotd, forwards SIGINT/SIGTERM, and writes its exit
# status to NAME.exit beside its --summary NAME.json.
out=
prev=
for a in "$@"; do
    if [ "$prev" = --summary ]; then out="${{a%.json}}.exit"; fi
    prev=$a
done
'{real}' "$@" &
child=$!
trap 'kill -TERM $child 2>/dev/null' INT TERM
while :; do
    wait $child
    rc=$?
    kill -0 $child 2>/dev/null || break
done
if [ -n "$out" ]; then echo $rc >"$out.tmp" && mv "$out.tmp" "$out"; fi
exit $rc
"#,
        real = real.display()
    )
}

/// One exported team in its namespaces, with the start scripts it runs.
struct Site {
    /// The start scripts: (group, `ip netns exec NS ./start.sh GROUP` as its own process group).
    shells: Vec<(String, Child)>,
    net: Net,
    /// The exported deployment (start.sh, configurations, logs, summaries).
    team: PathBuf,
    bin: PathBuf,
    /// Dropped last: the run's files (kept with PALANQUIN_KEEP_RUN).
    dir: palanquin_tests::RunDir,
}

impl Site {
    /// Namespaces and an exported exp1 for test `tag`; `None` when skipped.
    fn new(tag: &str, slot: u8) -> Option<Site> {
        if let Some((cap, why)) = skip_reason() {
            skip(cap, why);
            return None;
        }
        let real = palanquin_tests::bin_dir();
        let net = match Net::create(tag, slot) {
            Ok(Ok(n)) => n,
            Ok(Err(e)) => {
                skip(
                    Capability::NetworkNamespaces,
                    format!("`ip netns add` is not permitted here: {e}"),
                );
                return None;
            }
            Err(e) => panic!("setting up the namespaces: {e}"),
        };
        let dir = palanquin_tests::RunDir::new(&format!("multihost-{tag}"));
        let team = dir.0.join("team");
        let bin = dir.0.join("bin");
        std::fs::create_dir_all(&bin).expect("bin folder");
        for prog in ["plant", "arm-fw", "netsim"] {
            std::os::unix::fs::symlink(real.join(prog), bin.join(prog)).expect("symlink");
        }
        let shim = bin.join("robotd");
        std::fs::write(&shim, robotd_shim(&real.join("robotd"))).expect("shim");
        let mut perm = std::fs::metadata(&shim).expect("shim").permissions();
        std::os::unix::fs::PermissionsExt::set_mode(&mut perm, 0o755);
        std::fs::set_permissions(&shim, perm).expect("shim mode");

        let scenario = palanquin_tests::scenario_path("exp1.toml");
        let mut export = Command::new(palanquin_tests::bin("palanquin"));
        export.arg("export").arg(&scenario).arg("--out").arg(&team);
        for (g, _) in HOSTS {
            export.arg("--host").arg(format!("{g}={}", net.addr(g)));
        }
        // SCHED_FIFO for every daemon's loop, as a deployment on robots' computers runs
        // (the loopback tests cover the default, SCHED_OTHER).
        export.args(["--rt", RT_PRIORITY]);
        let o = export.output().expect("palanquin export runs");
        assert!(
            o.status.success(),
            "palanquin export: {}\n{}",
            o.status,
            String::from_utf8_lossy(&o.stderr)
        );
        println!(
            "{tag}: exp1 exported for plant={} A={} B={} (namespaces {}, {}, {})",
            net.addr("plant"),
            net.addr("A"),
            net.addr("B"),
            net.of("plant"),
            net.of("A"),
            net.of("B")
        );
        Some(Site {
            shells: Vec::new(),
            net,
            team,
            bin,
            dir,
        })
    }

    /// `./start.sh GROUP` in the group's namespace, as its own process group.
    fn start(&mut self, group: &str) {
        let out = File::create(self.dir.0.join(format!("start-{group}.out"))).expect("out file");
        let err = out.try_clone().expect("out file");
        // `ip netns exec` execs the command, so the child is start.sh itself.
        let child = Command::new("ip")
            .args(["netns", "exec", self.net.of(group), "./start.sh", group])
            .current_dir(&self.team)
            .env("PALANQUIN_BIN", &self.bin)
            .stdin(Stdio::null())
            .stdout(out)
            .stderr(err)
            .process_group(0)
            .spawn()
            .unwrap_or_else(|e| panic!("starting start.sh {group}: {e}"));
        self.shells.push((group.to_string(), child));
    }

    fn shell(&mut self, group: &str) -> &mut Child {
        &mut self
            .shells
            .iter_mut()
            .find(|(g, _)| g == group)
            .unwrap_or_else(|| panic!("start.sh {group} was not started"))
            .1
    }

    /// The start script's exit status, if it has exited.
    fn exited(&mut self, group: &str) -> Option<ExitStatus> {
        self.shell(group).try_wait().expect("try_wait")
    }

    /// SIGTERM to a start script (its trap stops its daemons); waits for it to exit and for
    /// its daemons to be gone from its namespace (their summaries are written by then).
    fn terminate(&mut self, group: &str) -> ExitStatus {
        // The start script alone, not its group: it is its trap that must stop the daemons.
        let pid = pid_of(self.shell(group));
        signal(pid, libc::SIGTERM);
        let status = self.wait_exit(group, STOP_LIMIT).unwrap_or_else(|| {
            panic!(
                "start.sh {group} still runs {STOP_LIMIT:?} after SIGTERM\n{}",
                self.logs()
            )
        });
        // start.sh's final `wait` returns as soon as the trap has run, before the daemons it
        // signalled have exited (see the report of issue 6): wait for them here.
        let ns = self.net.of(group).to_string();
        let left = namespace_pids(&ns);
        if !left.is_empty() {
            println!("start.sh {group} exited ({status}) while its daemons {left:?} still ran");
        }
        assert!(
            self.wait_until(STOP_LIMIT, |_| namespace_pids(&ns).is_empty()),
            "start.sh {group}'s daemons still run {STOP_LIMIT:?} after SIGTERM: {:?}",
            namespace_pids(&ns)
        );
        status
    }

    /// Waits up to `limit` for a start script to exit; its status, or `None` on timeout.
    fn wait_exit(&mut self, group: &str, limit: Duration) -> Option<ExitStatus> {
        let t = Instant::now();
        loop {
            if let Some(s) = self.exited(group) {
                return Some(s);
            }
            if t.elapsed() >= limit {
                return None;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// A robotd's exit status from its shim, once it has exited.
    fn robotd_exit(&self, name: &str) -> Option<i32> {
        std::fs::read_to_string(self.team.join(format!("robotd-{name}.exit")))
            .ok()
            .and_then(|t| t.trim().parse().ok())
    }

    /// Whether a daemon's log holds `text`.
    fn log_has(&self, daemon: &str, text: &str) -> bool {
        std::fs::read_to_string(self.team.join(format!("{daemon}.log")))
            .is_ok_and(|t| t.contains(text))
    }

    fn json(&self, name: &str) -> serde_json::Value {
        palanquin_tests::json(&self.team, name)
    }

    fn logs(&self) -> String {
        palanquin_tests::logs(&self.team) + &palanquin_tests::logs(&self.dir.0)
    }

    /// Waits until `done` holds or `limit` passes; false on timeout.
    fn wait_until(&self, limit: Duration, mut done: impl FnMut(&Self) -> bool) -> bool {
        let t = Instant::now();
        while t.elapsed() < limit {
            if done(self) {
                return true;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        done(self)
    }

    /// The plant first, bound on its ports; then both robots.
    fn start_team(&mut self) -> Instant {
        self.start("plant");
        assert!(
            self.wait_until(Duration::from_secs(30), |s| s.log_has("plant", "ports:")),
            "the plant did not come up\n{}",
            self.logs()
        );
        self.start("A");
        self.start("B");
        Instant::now()
    }

    /// Distance the object moved, m: from the world's initial pose to the plant's final one.
    fn object_moved(&self, plant: &serde_json::Value) -> f64 {
        let world: toml::Value = toml::from_str(
            &std::fs::read_to_string(self.team.join("world.toml")).expect("world.toml"),
        )
        .expect("world.toml parses");
        let start = world["object"]
            .as_table()
            .and_then(|t| t.values().find_map(|o| o.get("initial_pose")))
            .and_then(|p| p.as_array())
            .expect("the object's initial_pose in world.toml");
        let xy0 = [start[0].as_float().unwrap(), start[1].as_float().unwrap()];
        let end = plant["object_pose"].as_array().expect("object_pose");
        let xy1 = [end[0].as_f64().unwrap(), end[1].as_f64().unwrap()];
        (xy1[0] - xy0[0]).hypot(xy1[1] - xy0[1])
    }
}

impl Drop for Site {
    fn drop(&mut self) {
        // Every process group we started: politely, then for certain.
        for (_, c) in &self.shells {
            signal(-pid_of(c), libc::SIGTERM);
        }
        let t = Instant::now();
        for (_, c) in &mut self.shells {
            while c.try_wait().ok().flatten().is_none() && t.elapsed() < Duration::from_secs(5) {
                std::thread::sleep(Duration::from_millis(50));
            }
        }
        for (_, c) in &mut self.shells {
            signal(-pid_of(c), libc::SIGKILL);
            let _ = c.wait();
        }
        // `net` (namespaces, and anything left inside them) and `dir` drop next.
    }
}

fn secs(d: Duration) -> String {
    format!("{:.1} s", d.as_secs_f64())
}

#[test]
fn exp1_across_three_network_namespaces_completes_the_task() {
    let _turn = palanquin_tests::turn();
    let Some(mut site) = Site::new("a", 0) else {
        return;
    };
    let t0 = site.start_team();
    let both = site.wait_until(RUN_LIMIT, |s| {
        s.robotd_exit("A").is_some() && s.robotd_exit("B").is_some()
    });
    assert!(
        both,
        "the robotds did not both exit within {RUN_LIMIT:?}\n{}",
        site.logs()
    );
    println!(
        "a: both robotds exited {} after the start",
        secs(t0.elapsed())
    );
    for name in ["A", "B"] {
        let s = site.json(&format!("robotd-{name}.json"));
        assert_eq!(
            s["stop_reason"],
            "TaskComplete",
            "robotd-{name}: {s:#}\n{}",
            site.logs()
        );
        assert_eq!(
            site.robotd_exit(name),
            Some(0),
            "robotd-{name}'s exit status"
        );
        assert!(
            s["bus_accepted"].as_u64().unwrap_or(0) > 100,
            "robotd-{name} heard its peer across the bridge: {}",
            s["bus_accepted"]
        );
    }
    // A's group is its robotd alone: start.sh exits with its status by itself.
    let a_status = site.wait_exit("A", STOP_LIMIT);
    assert!(
        a_status.is_some_and(|s| s.success()),
        "start.sh A exits 0 with its robotd: {a_status:?}"
    );
    // The plant and B's arm-fw run until stopped: SIGTERM to their start scripts.
    let plant_status = site.terminate("plant");
    let b_status = site.terminate("B");
    println!("a: start.sh plant after SIGTERM: {plant_status}; start.sh B: {b_status}");
    assert!(
        site.wait_until(Duration::from_secs(10), |s| s.net.pids().is_empty()),
        "the start scripts' traps left daemons running: {:?}",
        site.net.pids()
    );
    let plant = site.json("plant.json");
    println!(
        "a: plant time {} s, failures {}",
        plant["plant_time_s"], plant["failures"]
    );
    assert!(plant["error"].is_null(), "plant error: {}", plant["error"]);
    assert_eq!(
        plant["failures"].as_array().map(Vec::len),
        Some(0),
        "plant failures: {}",
        plant["failures"]
    );
    let moved = site.object_moved(&plant);
    println!("a: the box moved {moved:.2} m");
    assert!(moved > 3.0, "the box moved only {moved:.2} m");
}

#[test]
fn robot_b_s_link_down_mid_turn_stops_the_team() {
    let _turn = palanquin_tests::turn();
    let Some(mut site) = Site::new("b", 1) else {
        return;
    };
    let t0 = site.start_team();
    assert!(
        site.wait_until(Duration::from_secs(60), |s| s
            .log_has("plant", "physics starts")),
        "the team never commanded the plant\n{}",
        site.logs()
    );
    let t_physics = Instant::now();
    println!(
        "b: physics started {} after the start",
        secs(t_physics - t0)
    );
    std::thread::sleep(Duration::from_secs_f64(EXP1_MID_TURN_S));
    assert!(
        site.robotd_exit("A").is_none() && site.robotd_exit("B").is_none(),
        "a robotd exited before the link went down\n{}",
        site.logs()
    );
    site.net.link_down("B").expect("B's link down");
    let t_down = Instant::now();
    println!(
        "b: B's link down at {} of physics",
        secs(t_down - t_physics)
    );

    // A loses its peer: PeerLost (member 2), exit 1, within a few seconds.
    assert!(
        site.wait_until(Duration::from_secs(30), |s| s.robotd_exit("A").is_some()),
        "robotd-A did not stop after B's link went down\n{}",
        site.logs()
    );
    println!(
        "b: robotd-A exited {} after the link went down",
        secs(t_down.elapsed())
    );
    let a = site.json("robotd-A.json");
    assert_eq!(a["stop_reason"], "PeerLost", "robotd-A: {a:#}");
    assert_eq!(a["stop_member"], 2, "robotd-A names B: {a:#}");
    assert_eq!(site.robotd_exit("A"), Some(1), "robotd-A's exit status");

    // B loses the plant, its arm-fw's plant link and its peer. It stops; it cannot see its
    // platform come to rest (no odometry), so it may not exit by itself: then SIGTERM.
    let by_itself = site.wait_until(Duration::from_secs(15), |s| s.robotd_exit("B").is_some());
    if by_itself {
        println!(
            "b: robotd-B exited by itself {} after the link went down",
            secs(t_down.elapsed())
        );
    } else {
        println!(
            "b: robotd-B had not exited {} after the link went down: SIGTERM to start.sh B",
            secs(t_down.elapsed())
        );
        let st = site.terminate("B");
        println!("b: start.sh B after SIGTERM: {st}");
    }
    assert!(
        site.wait_until(STOP_LIMIT, |s| s.robotd_exit("B").is_some()),
        "robotd-B did not exit\n{}",
        site.logs()
    );
    let b = site.json("robotd-B.json");
    let reason = b["stop_reason"].as_str().unwrap_or("none");
    println!(
        "b: robotd-B stopped: {reason} (member {})",
        b["stop_member"]
    );
    // LinkDown/ArmFault: its own hardware went silent (the arm-fw flags the silent plant);
    // PeerLost: the leader went silent. Any of them is this robot's own safe stop.
    assert!(
        ["LinkDown", "PeerLost", "ArmFault"].contains(&reason),
        "robotd-B: {b:#}"
    );
    assert_eq!(site.robotd_exit("B"), Some(1), "robotd-B's exit status");

    // The plant keeps running through all of it.
    assert!(
        site.exited("plant").is_none(),
        "the plant's start.sh exited on its own\n{}",
        site.logs()
    );
    site.terminate("plant");
    let plant = site.json("plant.json");
    assert!(plant["error"].is_null(), "plant error: {}", plant["error"]);
    // Cut off from the plant, B's platform drives the schedule of B's last DriveCmd (its path
    // through the ride-through and the team's stop) and B's arm drives hold their limb
    // forces: the object is held. (With the last command's curvature and frozen actuators it
    // was lost in 6 of 6 runs: crushed at A and B in 5, slipped at B's palm in 1.)
    println!(
        "b: plant time {} s; failures: {}",
        plant["plant_time_s"], plant["failures"]
    );
    assert_eq!(
        plant["failures"].as_array().map(Vec::len),
        Some(0),
        "the object was held: {}\n{}",
        plant["failures"],
        site.logs()
    );
}
