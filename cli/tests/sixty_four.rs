//! A team of 64 through every layer that has a team's size in it (issue 13: no ceiling below
//! 64 members): a generated world (a 22 m beam, B's compliant arm and A's fork at its ends, 31
//! omnidirectional robots with compliant arms along each side), the team's planner and member
//! limits, its export (64 robotd files, netsim with a listener per receiver and a rule per
//! directed pair, no port twice), and `palanquin sim` carrying it for its first seconds with
//! every member's Status, Plan and Task parts on the sealed bus.

use palanquin_cli::deploy::{self, Layout};
use palanquin_cli::{scenario, sim, team};
use palanquin_robot::config::RobotdConfig;
use std::collections::BTreeSet;
use std::net::{IpAddr, Ipv4Addr};
use std::path::PathBuf;

/// A side robot every this many metres (its footprint is 0.62 m across).
const SPACING: f64 = 0.7;
const SIDE: usize = 31;

fn world_text() -> String {
    let hw = std::fs::read_to_string(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios/worlds/exp1.toml"),
    )
    .unwrap();
    let hw = &hw[hw.find("[platforms.xr4000]").unwrap()..];
    // B at the origin: its palm at home (0.568, -0.254) on the rear face.
    let (len, wid) = (22.0, 2.0);
    let (xo, yo) = (0.568 + len / 2.0, -0.254);
    let mut w = format!(
        "physics_rate_hz = 1000.0\n\n[object]\nkind = \"box\"\nsize = [{len}, {wid}, 0.3]\n\
         weight = 320.0\nfriction = 0.5\ncrush_limit = 150.0\nplaced_by = \"B\"\n"
    );
    let mut robot = |name: &str, pose: [f64; 3], platform: &str, effector: &str, grasp: &str| {
        w += &format!(
            "\n[[robots]]\nname = \"{name}\"\npose = [{}, {}, {}]\nplatform = \"{platform}\"\n\
             effector = \"{effector}\"\ngrasp = {grasp}\n",
            pose[0], pose[1], pose[2]
        );
    };
    robot(
        "A",
        [xo + len / 2.0 + 0.162, 0.0, 0.0],
        "xr4000",
        "fork",
        "{ face = \"plus_x\" }",
    );
    robot(
        "B",
        [0.0, 0.0, 0.0],
        "labmate",
        "arm",
        "{ face = \"minus_x\" }",
    );
    let half = std::f64::consts::FRAC_PI_2;
    for k in 0..SIDE {
        let a = (k as f64 - (SIDE - 1) as f64 / 2.0) * SPACING;
        // Left row: heading -y, palm at home 0.568 ahead and 0.254 right of the platform.
        robot(
            &format!("L{k}"),
            [xo + a + 0.254, yo + wid / 2.0 + 0.568, -half],
            "xr4000",
            "arm",
            &format!("{{ face = \"plus_y\", along = {a} }}"),
        );
        robot(
            &format!("R{k}"),
            [xo + a - 0.254, yo - wid / 2.0 - 0.568, half],
            "xr4000",
            "arm",
            &format!("{{ face = \"minus_y\", along = {a} }}"),
        );
    }
    w + "\n" + hw
}

#[test]
fn a_team_of_64_plans_exports_and_carries() {
    let dir = std::env::temp_dir().join(format!("palanquin-64-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("world64.toml"), world_text()).unwrap();
    let scn_text = "title = \"64 robots carry a 22 m beam\"\n\
        [sim]\nduration_s = 8.0\n\
        [world]\nfile = \"world64.toml\"\n\
        [task]\nleader = \"B\"\nframe = \"B\"\nwaypoints = [[20.0, 0.0]]\n\
        turn_radius_m = 3.0\nclothoid_length_m = 1.0\nv_max = 0.2\na_max = 0.15\nalpha_max = 0.2\n\
        [[members]]\nname = \"B\"\nlook_ahead = true\n\
        [success]\nmin_distance_m = 0.5\nrequire_complete = false\n";
    let path = dir.join("sixty_four.toml");
    std::fs::write(&path, scn_text).unwrap();
    let scn = scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(scn.robot_names().len(), 64);

    // The planner knows every member's limits; every member's core is configured.
    let team = team::build(&scn, 1).unwrap();
    assert_eq!(team.members.len(), 64);
    for m in &team.members {
        assert_eq!(m.config.planner.limits.members.len(), 64, "{}", m.name);
    }

    // Export through netsim: 64 robotd files that validate, one netsim listener per receiver,
    // a rule per directed pair, no address bound twice.
    let mut layout = Layout::loopback(20_000, 64);
    layout.netsim_host = Some(IpAddr::V4(Ipv4Addr::LOCALHOST));
    let d = deploy::plan(&scn, &team, 1, &layout).unwrap();
    let file = |name: &str| {
        &d.files
            .iter()
            .find(|(f, _)| f == name)
            .unwrap_or_else(|| panic!("no {name}"))
            .1
    };
    let net: palanquin_netsim::proxy::config::ProxyConfig =
        toml::from_str(file("netsim.toml")).unwrap();
    assert_eq!(net.links.len(), 64);
    assert_eq!(net.rules.len(), 64 * 63);
    let mut bound = BTreeSet::new();
    for m in &team.members {
        let r: RobotdConfig = toml::from_str(file(&format!("robotd-{}.toml", m.name))).unwrap();
        r.validate()
            .unwrap_or_else(|e| panic!("robotd-{}: {e}", m.name));
        assert_eq!(r.bus.peers.len(), 63);
        assert_eq!(r.mission.members.len(), 64);
        assert!(bound.insert(r.bus.bind), "{} bus", m.name);
        assert!(bound.insert(r.plant.bind), "{} hardware", m.name);
    }
    for l in &net.links {
        assert!(bound.insert(l.listen), "{} collides", l.listen);
    }

    // The sim carries it for its first seconds: the team starts, nothing fails, the beam moves.
    let rec = sim::run(&scn, 1, &mut |_| {}).unwrap();
    let s = &rec.summary;
    let failures: Vec<_> = rec.events.iter().filter(|e| e.kind == "failure").collect();
    assert!(failures.is_empty(), "{failures:?}");
    assert!(s.success, "{:?}", s.failure);
    assert!(
        s.distance_carried_m > 0.5,
        "carried {} m",
        s.distance_carried_m
    );
    assert_eq!(s.robots.len(), 64);
    // Every follower's link to the leader carried its Status at about the bus rate; links
    // between followers carried nothing steady.
    let leader = 1 + scn.robot_names().iter().position(|n| *n == "B").unwrap() as u16;
    let to_leader: Vec<_> = s.links.iter().filter(|l| l.to == leader).collect();
    assert_eq!(to_leader.len(), 63);
    for l in &to_leader {
        let rate = l.sent as f64 / s.duration_s;
        assert!(
            (rate - scn.sim.bus_rate_hz).abs() < 0.1 * scn.sim.bus_rate_hz,
            "{} -> leader: {rate:.1}/s",
            l.from
        );
    }
    let between: u64 = s
        .links
        .iter()
        .filter(|l| l.from != leader && l.to != leader)
        .map(|l| l.sent)
        .sum();
    assert_eq!(between, 0, "datagrams between followers");
    let _ = std::fs::remove_dir_all(&dir);
}
