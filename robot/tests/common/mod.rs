//! Shared set-up of the process-level tests: exp1's team as real daemons on loopback.
//!
//! [`start_exp1`] writes every daemon's configuration (plant: `setups::exp1`; members as in
//! scenarios/exp1.toml, without the seeded wheel slip) into a fresh folder and starts a
//! `plant`, an `arm-fw` (robot B's compliant arm) and two `robotd` (A leads, B follows) as
//! child processes. Every child is killed when the [`Run`] is dropped, also on panic.
//!
//! The plant and arm-fw binaries belong to other packages; the set-up builds them with the same
//! cargo, target directory and profile as the test (a no-op when they are up to date).
//! `PALANQUIN_KEEP_RUN=1` keeps the run's folder (configs, logs, JSON summaries).

#![allow(dead_code)] // each test binary uses its own part

use palanquin_arm_fw::ArmGeometry;
use palanquin_follower::{DiffReference, FollowerConfig, PlatformKind};
use palanquin_formation::drive::LookAhead;
use palanquin_formation::member::Offset;
use palanquin_formation::pose::{Pose2, arm_to_body, rotate};
use palanquin_leader::path::TurnSpec;
use palanquin_leader::planner::PlannerConfig;
use palanquin_leader::profile::{Limits, MemberLimits};
use palanquin_leader::route::FootCircle;
use palanquin_plant::config::{EffectorConfig, ObjectConfig};
use palanquin_plant::setups;
use palanquin_proto::TeamKey;
use palanquin_proto::message as m;
use palanquin_robot::config::{ArmFwLink, BusConfig, Peer, PlantLink, RobotdConfig};
use palanquin_robot::detect::DetectConfig;
use palanquin_robot::{MemberTask, Mission, RobotConfig};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// Kills (SIGKILL) and reaps every child still running when dropped.
pub struct Children(pub Vec<(String, Child)>);

impl Drop for Children {
    fn drop(&mut self) {
        for (_, c) in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

pub fn bin_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_robotd"))
        .parent()
        .expect("robotd has a directory")
        .to_path_buf()
}

/// Builds `plant` and `arm-fw` into the directory robotd was built in.
pub fn build_other_daemons() {
    let dir = bin_dir();
    let profile = dir.file_name().and_then(|n| n.to_str()).unwrap_or("debug");
    let target = dir.parent().expect("target dir");
    let mut cmd = Command::new(env!("CARGO"));
    cmd.args([
        "build",
        "-p",
        "palanquin-plant",
        "--bin",
        "plant",
        "-p",
        "palanquin-arm-fw",
        "--bin",
        "arm-fw",
    ])
    .env("CARGO_TARGET_DIR", target);
    match profile {
        "debug" => {}
        "release" => {
            cmd.arg("--release");
        }
        p => {
            cmd.args(["--profile", p]);
        }
    }
    let status = cmd.status().expect("cargo runs");
    assert!(
        status.success(),
        "building plant and arm-fw failed: {status}"
    );
}

/// Ports for this run: a block chosen from the process id, so parallel runs rarely collide.
pub fn base_port() -> u16 {
    20_000 + (std::process::id() % 4000) as u16 * 10
}

pub fn addr(port: u16) -> std::net::SocketAddr {
    std::net::SocketAddr::from(([127, 0, 0, 1], port))
}

/// exp1's team, as `palanquin sim` builds it from scenarios/exp1.toml.
pub fn exp1_team(world: &palanquin_plant::WorldConfig) -> (Vec<RobotConfig>, Mission) {
    let s = |x: f64| (x * 1e9).round() as u64;
    let (li, fi) = (0usize, 1usize); // A leads; the formation frame is B's platform.
    let l = world.robots[fi].initial_pose;
    let lp = Pose2::new(l[0], l[1], l[2]);
    let margin = 0.7;
    let mut members = Vec::new();
    let mut limits = Vec::new();
    let mut footprint = Vec::new();
    let mut homes = Vec::new();
    for (i, rc) in world.robots.iter().enumerate() {
        let p = rc.initial_pose;
        let rel = lp.relative(&Pose2::new(p[0], p[1], p[2]));
        let offset = Offset {
            x: rel.x,
            y: rel.y,
            psi: rel.theta,
        };
        footprint.push(FootCircle {
            center: [offset.x, offset.y],
            radius: rc.platform.footprint_radius,
        });
        let omni = rc.platform.drive.is_omni();
        let (arm, home, sp) = match &rc.effector {
            EffectorConfig::ActiveArm(a) => {
                let g: ArmGeometry = (&a.geometry).into();
                let sp = m::ArmSetpoint {
                    mode: m::ArmMode::Stiffness,
                    x0: m::ArmPose {
                        x_a: g.home[0] as f32,
                        y_a: g.home[1] as f32,
                        theta_a: g.home[2] as f32,
                    },
                    stiffness: m::Stiffness::diagonal(350.0, 525.0, 90.0),
                    preload: m::Wrench {
                        fx: 0.0,
                        fy: 44.0,
                        mz: 0.0,
                    },
                    force: m::Wrench {
                        fx: 0.0,
                        fy: 44.0,
                        mz: 0.0,
                    },
                };
                (m::ArmKind::Active, [g.home[0], g.home[1]], sp)
            }
            _ => (
                m::ArmKind::Fork,
                [0.0, 0.5],
                m::ArmSetpoint {
                    mode: m::ArmMode::Passive,
                    x0: m::ArmPose::default(),
                    stiffness: m::Stiffness::default(),
                    preload: m::Wrench::default(),
                    force: m::Wrench::default(),
                },
            ),
        };
        homes.push(home);
        let tracked = if omni {
            [offset.x, offset.y]
        } else {
            let h = rotate(arm_to_body(home[0], home[1]), offset.psi);
            [offset.x + h[0], offset.y + h[1]]
        };
        let pc = &rc.platform;
        limits.push(MemberLimits {
            point: tracked,
            v_max: pc.max_speed * margin,
            a_max: pc.max_accel * margin,
            a_lat_max: pc.max_accel * margin,
            omega_max: pc.max_yaw_rate * margin,
        });
        members.push(MemberTask {
            id: (i + 1) as u16,
            platform: if omni {
                m::PlatformKind::Omni
            } else {
                m::PlatformKind::Diff
            },
            arm,
            offset,
            arm_setpoint: sp,
        });
    }
    if let ObjectConfig::Box(b) = &world.object {
        let (len, width) = (b.size[0], b.size[1]);
        let op = Pose2::new(b.initial_pose[0], b.initial_pose[1], b.initial_pose[2]);
        let n = (len / width).ceil().max(1.0) as usize;
        let r = (0.5 * width).hypot(0.5 * len / n as f64);
        for k in 0..n {
            let u = -0.5 * len + (k as f64 + 0.5) * len / n as f64;
            let w = op.transform_point([u, 0.0]);
            footprint.push(FootCircle {
                center: lp.inverse().transform_point(w),
                radius: r,
            });
        }
    }
    let mission = Mission {
        task_id: 1,
        initial_leader: (li + 1) as u16,
        members: members.clone(),
        start: lp,
        waypoints: vec![[3.4, 0.0], [3.4, 3.0]],
        known_obstacles: Vec::new(),
    };
    let planner = PlannerConfig {
        turn: TurnSpec {
            radius: 1.5,
            clothoid_length: 0.5,
        },
        min_radius: 0.75,
        limits: Limits {
            v_max: 0.3,
            a_max: 0.2,
            d_max: 0.2,
            alpha_max: 0.5,
            members: limits,
        },
        footprint,
        clearance: 0.2,
        splice_lead_ns: s(0.3),
        spacing_ns: s(0.1),
        samples: 21,
    };
    let cfgs = world
        .robots
        .iter()
        .enumerate()
        .map(|(i, rc)| {
            let omni = rc.platform.drive.is_omni();
            let active = matches!(rc.effector, EffectorConfig::ActiveArm(_));
            // scenarios/exp1.toml: B (the active arm) has the look-ahead.
            let la_on = active && !omni;
            RobotConfig {
                id: (i + 1) as u16,
                follower: FollowerConfig {
                    platform: if omni {
                        PlatformKind::Omni
                    } else {
                        PlatformKind::Diff
                    },
                    offset: members[i].offset,
                    look_ahead: LookAhead {
                        gain: 1.0,
                        home: homes[i],
                        enabled: la_on,
                    },
                    omni_kp: 1.0,
                    omni_ktheta: 1.0,
                    diff_reference: if active {
                        DiffReference::RigidPoint
                    } else {
                        DiffReference::AxleTangent
                    },
                    odom_kp: 0.0,
                    v_max: rc.platform.max_speed,
                    omega_max: rc.platform.max_yaw_rate,
                    stop_decel: 0.8 * rc.platform.max_accel,
                    stop_alpha: 0.8 * rc.platform.max_yaw_accel,
                    stale_after_ns: 3 * s(1.0 / 50.0),
                    velocity_lag_s: rc.platform.lag_time_constant,
                },
                leader_odom_kp: if la_on { 0.0 } else { 1.0 },
                planner: planner.clone(),
                detect: DetectConfig::default(),
                peer_timeout_ns: s(0.25),
                start_delay_ns: s(1.0),
                event_repeats: 5,
                grant_retry_ns: s(0.5),
            }
        })
        .collect();
    (cfgs, mission)
}

pub fn write(path: &Path, text: &str) {
    std::fs::write(path, text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
}

pub fn spawn(children: &mut Children, name: &str, exe: &Path, args: &[&str], dir: &Path) {
    let log = std::fs::File::create(dir.join(format!("{name}.log"))).expect("log file");
    let child = Command::new(exe)
        .args(args)
        .stdin(Stdio::null())
        .stdout(log.try_clone().expect("log"))
        .stderr(log)
        .spawn()
        .unwrap_or_else(|e| panic!("{}: {e}", exe.display()));
    children.0.push((name.to_string(), child));
}

pub fn wait_exit(child: &mut Child, deadline: Instant) -> Option<ExitStatus> {
    while Instant::now() < deadline {
        if let Ok(Some(s)) = child.try_wait() {
            return Some(s);
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    None
}

pub fn logs(dir: &Path) -> String {
    let mut out = String::new();
    for n in ["plant", "arm-fw", "robotd-1", "robotd-2"] {
        let t = std::fs::read_to_string(dir.join(format!("{n}.log"))).unwrap_or_default();
        let tail: Vec<&str> = t.lines().rev().take(15).collect();
        out += &format!("--- {n} (last lines)\n");
        for l in tail.into_iter().rev() {
            out += l;
            out.push('\n');
        }
    }
    out
}

/// A running team: its folder, its children (plant, arm-fw, robotd 1, robotd 2) and world.
pub struct Run {
    /// Configs, logs and summaries.
    pub dir: PathBuf,
    /// plant, arm-fw, robotd-1, robotd-2, in that order.
    pub children: Children,
    /// The world the plant runs.
    pub world: palanquin_plant::WorldConfig,
    /// One team at a time per test binary: two would share the two cores and the timing.
    _turn: std::sync::MutexGuard<'static, ()>,
}

static TURN: std::sync::Mutex<()> = std::sync::Mutex::new(());

impl Drop for Run {
    fn drop(&mut self) {
        for (_, c) in &mut self.children.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
        if std::env::var_os("PALANQUIN_KEEP_RUN").is_none() {
            let _ = std::fs::remove_dir_all(&self.dir);
        } else {
            eprintln!("run kept in {}", self.dir.display());
        }
    }
}

/// Starts exp1's team in folder `tag`; `clock_offset` and `clock_drift` (s, ppm, as text) per
/// robotd; `port_block` separates the ports of runs in one process.
pub fn start_exp1(
    tag: &str,
    port_block: u16,
    clock_offset: [&str; 2],
    clock_drift: [&str; 2],
) -> Run {
    let turn = TURN.lock().unwrap_or_else(|p| p.into_inner());
    build_other_daemons();
    let dir = std::env::temp_dir().join(format!("palanquin-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    let key = dir.join("team.key");
    TeamKey::write_new(&key, &[0x5a; 32]).expect("key file");

    let world = setups::exp1(1);
    let (robots, mission) = exp1_team(&world);
    let p = base_port() + 10 * port_block;
    // Ports: plant A loco p, B loco p+1, B arm p+2; robotd n bus p+2+2n, hw p+3+2n; arm-fw p+9.
    let (loco_a, loco_b, arm_b, arm_fw) = (addr(p), addr(p + 1), addr(p + 2), addr(p + 9));
    let bus = |n: u16| addr(p + 2 + 2 * n);
    let hw = |n: u16| addr(p + 3 + 2 * n);

    write(
        &dir.join("world.toml"),
        &toml::to_string(&world).expect("world serialises"),
    );
    write(
        &dir.join("plant.toml"),
        &format!(
            "key_file = \"team.key\"\n\
             [[robots]]\nname = \"A\"\nlocomotion = \"{loco_a}\"\nrobotd = \"{}\"\n\
             [[robots]]\nname = \"B\"\nlocomotion = \"{loco_b}\"\nrobotd = \"{}\"\n\
             arm = \"{arm_b}\"\narm_fw = \"{arm_fw}\"\n",
            hw(1),
            hw(2)
        ),
    );
    write(
        &dir.join("arm-fw.toml"),
        &format!(
            "member = 2\nkey_file = \"team.key\"\nbind = \"{arm_fw}\"\nplant = \"{arm_b}\"\n\
             robotd = \"{}\"\n",
            hw(2)
        ),
    );
    for (i, rc) in robots.iter().enumerate() {
        let id = rc.id;
        let other = 3 - id;
        let cfg = RobotdConfig {
            id,
            team: 1,
            key_file: "team.key".into(),
            control_rate_hz: 100.0,
            bus: BusConfig {
                bind: bus(id),
                peers: vec![Peer {
                    id: other,
                    addr: bus(other),
                }],
                rate_hz: 50.0,
            },
            plant: PlantLink {
                bind: hw(id),
                locomotion: if i == 0 { loco_a } else { loco_b },
                drive_timeout_ns: 250_000_000,
                odometry_timeout_ns: 200_000_000,
            },
            arm_fw: (id == 2).then_some(ArmFwLink {
                addr: arm_fw,
                state_timeout_ns: 100_000_000,
            }),
            detects_obstacles: id != 1,
            exit_after_stop_s: 1.0,
            telemetry: None,
            telemetry_rate_hz: 50.0,
            robot: rc.into(),
            mission: (&mission).into(),
        };
        cfg.validate().expect("robotd config is valid");
        write(
            &dir.join(format!("robotd-{id}.toml")),
            &toml::to_string(&cfg).expect("robotd config serialises"),
        );
    }

    let bins = bin_dir();
    let d = |f: &str| dir.join(f).to_string_lossy().into_owned();
    let mut children = Children(Vec::new());
    let (world_f, plant_f, plant_s) = (d("world.toml"), d("plant.toml"), d("plant.json"));
    spawn(
        &mut children,
        "plant",
        &bins.join("plant"),
        &[
            "--world",
            &world_f,
            "--config",
            &plant_f,
            "--summary",
            &plant_s,
            "--duration",
            "120",
        ],
        &dir,
    );
    let (fw_f, fw_s) = (d("arm-fw.toml"), d("arm-fw.json"));
    spawn(
        &mut children,
        "arm-fw",
        &bins.join("arm-fw"),
        &["--config", &fw_f, "--summary", &fw_s, "--duration", "120"],
        &dir,
    );
    for id in [1, 2] {
        let (c, s) = (
            d(&format!("robotd-{id}.toml")),
            d(&format!("robotd-{id}.json")),
        );
        spawn(
            &mut children,
            &format!("robotd-{id}"),
            Path::new(env!("CARGO_BIN_EXE_robotd")),
            &[
                "--config",
                &c,
                "--summary",
                &s,
                "--duration",
                "90",
                "--clock-offset-s",
                clock_offset[id as usize - 1],
                "--clock-drift-ppm",
                clock_drift[id as usize - 1],
            ],
            &dir,
        );
    }

    Run {
        dir,
        children,
        world,
        _turn: turn,
    }
}
