//! A world holds any team up to 254 robots (the member ids' limit): 64 platforms in a grid
//! drive together, each where its command takes it, and the world refuses 255. A team without
//! object and without effectors (formation marching) has only its platforms.

use palanquin_plant::config::{
    EffectorConfig, Face, Grasp, LiftConfig, MAX_ROBOTS, ObjectConfig, PlatformConfig, RobotConfig,
    StiffEffectorConfig, WallConfig, WorldConfig,
};
use palanquin_plant::paper::EXP1_PASSIVE_PRINTED;
use palanquin_plant::{DriveCommand, RobotInput, World};

/// `n` fork-lift robots on a grid 1.5 m apart, all facing +x, and a wall far away.
fn grid(n: usize) -> WorldConfig {
    let side = (n as f64).sqrt().ceil() as usize;
    let fork =
        StiffEffectorConfig::with_paper_stiffness([0.0, 0.6, 0.0], EXP1_PASSIVE_PRINTED, 0.3);
    WorldConfig {
        seed: 5,
        physics_rate_hz: 1000.0,
        gravity: 9.81,
        robots: (0..n)
            .map(|i| RobotConfig {
                name: format!("R{i}"),
                initial_pose: [1.5 * (i % side) as f64, 1.5 * (i / side) as f64, 0.0],
                platform: PlatformConfig::xr4000(),
                effector: EffectorConfig::ForkLift {
                    arm: fork.clone(),
                    lift: LiftConfig::default(),
                },
                grasp: Grasp::Face(Face::MinusX),
                range_sensor: None,
                station: None,
            })
            .collect(),
        object: Some(ObjectConfig::Wall(WallConfig {
            pose: [500.0, 500.0, 0.0],
            length: 1.0,
            friction: 0.5,
        })),
        contact: Default::default(),
        obstacles: vec![],
        supports: vec![],
    }
}

#[test]
fn sixty_four_platforms_drive_each_where_its_command_takes_it() {
    let mut w = World::new(grid(64)).unwrap();
    let start: Vec<[f64; 3]> = w.output().truth.platforms.iter().map(|p| p.pose).collect();
    // Robot i drives forward at 0.1 + 0.004 i m/s for 2 s.
    let speed = |i: usize| 0.1 + 0.004 * i as f64;
    for _ in 0..2000 {
        let t = w.time();
        let inputs: Vec<RobotInput> = (0..64)
            .map(|i| RobotInput {
                drive: Some(DriveCommand {
                    velocity: [speed(i), 0.0, 0.0],
                    issued_at: t,
                    timeout: None,
                    schedule: Default::default(),
                }),
                ..Default::default()
            })
            .collect();
        w.step(w.dt(), &inputs).unwrap();
    }
    let o = w.output();
    assert_eq!(o.truth.platforms.len(), 64);
    assert_eq!(o.robots.len(), 64);
    for (i, (p, s)) in o.truth.platforms.iter().zip(&start).enumerate() {
        // Lag and acceleration limits take a little of the distance: 0.1 s lag, 0.5 m/s^2.
        let moved = p.pose[0] - s[0];
        let ideal = 2.0 * speed(i);
        assert!(
            moved > ideal - 0.15 && moved < ideal,
            "robot {i}: moved {moved:.3} m of {ideal:.3}"
        );
        assert!(
            (p.pose[1] - s[1]).abs() < 1e-9,
            "robot {i} drifted sideways"
        );
    }
}

#[test]
fn a_world_holds_up_to_254_robots() {
    assert_eq!(MAX_ROBOTS, 254);
    World::new(grid(MAX_ROBOTS)).unwrap();
    let e = World::new(grid(MAX_ROBOTS + 1)).unwrap_err().to_string();
    assert!(e.contains("1..=254 robots") && e.contains("255"), "{e}");
}

#[test]
fn a_team_without_object_or_effectors_has_only_its_platforms() {
    let bare = || {
        let mut c = grid(64);
        c.object = None;
        for r in &mut c.robots {
            r.effector = EffectorConfig::None;
            r.grasp = Grasp::None;
            // Slip: a random stream per robot, so that the run's determinism is not trivial.
            r.platform.encoders.slip_std = 0.01;
        }
        c
    };
    let drive = |w: &mut World| {
        for _ in 0..3000 {
            let t = w.time();
            let inputs: Vec<RobotInput> = (0..64)
                .map(|i| RobotInput {
                    drive: Some(DriveCommand {
                        velocity: [0.2, 0.01 * (i % 5) as f64, 0.1],
                        issued_at: t,
                        timeout: None,
                        schedule: Default::default(),
                    }),
                    ..Default::default()
                })
                .collect();
            let out = w.step(w.dt(), &inputs).unwrap();
            assert!(out.events.is_empty(), "{:?}", out.events);
        }
    };
    let mut w = World::new(bare()).unwrap();
    let start: Vec<[f64; 3]> = w.output().truth.platforms.iter().map(|p| p.pose).collect();
    drive(&mut w);
    assert!(w.failures().is_empty());
    let out = w.read_sensors().clone();
    assert!(out.truth.object.gone, "no object to carry");
    for (i, s) in start.iter().enumerate() {
        let p = out.truth.platforms[i].pose;
        assert!(
            (p[0] - s[0]).hypot(p[1] - s[1]) > 0.4,
            "robot {i} drove: {s:?} -> {p:?}"
        );
        // Without effector the palm is the platform itself, and nothing presses on anything.
        assert_eq!(out.truth.effectors[i].palm_world, p);
        assert_eq!(out.truth.effectors[i].wrench, [0.0; 3]);
        assert_eq!(out.truth.contacts[i].normal, 0.0);
        assert!(out.robots[i].arm.is_none() && out.robots[i].joint.is_none());
        assert!(
            out.robots[i].odometry.pose[0] > s[0] + 0.3,
            "robot {i}'s odometry"
        );
    }
    // The same seed gives the same run, bit for bit.
    let mut again = World::new(bare()).unwrap();
    drive(&mut again);
    assert_eq!(w.state_hash(), again.state_hash());
}
