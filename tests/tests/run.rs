//! `palanquin run`: the paper's experiments as real daemons (plant, arm-fw, robotd, netsim)
//! over real UDP on loopback, each a child process.
//!
//! exp1, exp3 (handover on the real bus) and exp6 (three robots, the board) must succeed as
//! they do in `sim`, and again with netsim on every team-bus link dropping 20 % of the
//! datagrams in bursts (Gilbert-Elliott: p = 0.125, r = 0.5, every datagram lost in the bad
//! state; mean burst 2 datagrams). With that loss the peer timeout is 0.5 s, as
//! scenarios/exp1_wifi.toml has it: 0.25 s is 12 bus periods, and bursts that long come about
//! once in ten runs of this model (a stop for a peer that is only unlucky).
//! Larger teams: the beam (4), the round table (6, through its turn) and the panel (8, over
//! multicast) as real daemons, and 64 robots marching a short course.
//! exp1 also runs with robot B's clock two hours ahead and 200 ppm fast (an unsynchronised
//! machine): each robotd estimates the other's offset from the bus traffic.
//! The tests assert outcomes only (success, stop reasons, files), never timing.

use palanquin_cli::run::{Progress, RunOptions, RunResult, run};
use palanquin_cli::scenario::Scenario;
use palanquin_tests::{RunDir, base_port, bin_dir, json, load, logs, turn};

/// 20 % loss in bursts on every link between `names`, both ways.
fn bursty_loss(names: &[&str]) -> palanquin_netsim::NetworkConfig {
    let mut text = String::from("[network]\nseed = 5\n");
    for (i, a) in names.iter().enumerate() {
        for b in &names[i + 1..] {
            text += &format!(
                "[[network.links]]\nname = \"{a}-{b}\"\na = \"{a}\"\nb = \"{b}\"\n\
                 [network.links.both.impairment]\n\
                 loss = {{ model = \"gemodel\", p = 0.125, r = 0.5, one_minus_h = 1.0, \
                 one_minus_k = 0.0 }}\n"
            );
        }
    }
    palanquin_netsim::NetworkConfig::from_toml_str(&text).expect("a valid network")
}

fn run_team(scn: &Scenario, dir: &RunDir, slot: u16, via_netsim: bool) -> RunResult {
    run_team_with(scn, dir, slot, via_netsim, &mut |_| {})
}

fn run_team_with(
    scn: &Scenario,
    dir: &RunDir,
    slot: u16,
    via_netsim: bool,
    progress: &mut dyn FnMut(&Progress),
) -> RunResult {
    run_team_over(scn, dir, slot, via_netsim, None, progress)
}

fn run_team_over(
    scn: &Scenario,
    dir: &RunDir,
    slot: u16,
    via_netsim: bool,
    multicast: Option<std::net::SocketAddrV4>,
    progress: &mut dyn FnMut(&Progress),
) -> RunResult {
    let opts = RunOptions {
        out: dir.0.clone(),
        seed: scn.sim.seed,
        via_netsim,
        rt: None,
        load: 0,
        base_port: base_port(slot),
        bin_dir: Some(bin_dir()),
        multicast,
        containers: None,
        record: true,
        scenario_file: None,
    };
    let r = run(scn, &opts, progress).unwrap_or_else(|e| panic!("run: {e:#}\n{}", logs(&dir.0)));
    assert_replays(dir);
    r
}

/// A copy of the recording at `from` with one message's data changed by `change` (the first
/// for which it returns true), written to `to`.
fn tampered(
    from: &std::path::Path,
    to: &std::path::Path,
    mut change: impl FnMut(&palanquin_record::MessageRef<'_>, &mut Vec<u8>) -> bool,
) {
    let rec = palanquin_record::Recording::open(from).expect("the recording reads");
    let mut out = palanquin_record::Recorder::create(to, rec.run()).expect("a copy");
    for (name, m) in rec.metadata_records() {
        out.record_metadata(name, m.clone()).expect("metadata");
    }
    let mut done = false;
    for m in rec.messages() {
        let mut data = m.data.to_vec();
        if !done && change(&m, &mut data) {
            done = true;
        }
        let copy = palanquin_record::MessageRef { data: &data, ..m };
        out.copy(&copy).expect("a message");
    }
    assert!(done, "the change found its message");
    out.finish().expect("the copy closes");
}

/// One changed byte of a datagram B received, and one changed odometry reading of A, are each
/// found where they are: at that datagram, and at that tick's drive command.
fn assert_tampering_is_found(dir: &RunDir) {
    let path = dir.0.join("recording.mcap");
    let bad = dir.0.join("tampered.mcap");
    // Key beside the copy: the run's folder.
    let key = dir.0.join("team.key");
    // The 300th bus datagram B received: a byte inside its payload (after the 11-byte record
    // prefix and the header).
    let mut bus_rx = 0;
    tampered(&path, &bad, |m, data| {
        if m.channel.topic != "/daemon/B/rx" || data[10] != 0 {
            return false;
        }
        bus_rx += 1;
        if bus_rx < 300 {
            return false;
        }
        data[11 + 40] ^= 0x10;
        true
    });
    let (rec, replays) =
        palanquin_cli::replay::run(&bad, Some("B"), Some(&key)).expect("the replay runs");
    let d = replays[0].result.as_ref().expect_err("the change is found");
    assert!(
        d.at.starts_with("received bus datagram 299 "),
        "found at {d:?}\n{}",
        palanquin_cli::replay::report(&rec, &replays)
    );
    assert_eq!(d.field, "verdict", "{d:?}");
    assert!(d.replayed.contains("rejected"), "{d:?}");
    // A's 500th tick: its odometry's x moved by a millimetre.
    let mut ticks = 0;
    tampered(&path, &bad, |m, data| {
        if m.channel.topic != "/daemon/A/tick" {
            return false;
        }
        ticks += 1;
        if ticks < 500 {
            return false;
        }
        let mut t: palanquin_robot::record::TickRecord =
            serde_json::from_slice(data).expect("a tick record");
        let Some(o) = t.odometry.as_mut() else {
            return false;
        };
        o.pose[0] += 1e-3;
        *data = serde_json::to_vec(&t).expect("json");
        true
    });
    let (_, replays) =
        palanquin_cli::replay::run(&bad, Some("A"), Some(&key)).expect("the replay runs");
    let d = replays[0].result.as_ref().expect_err("the change is found");
    assert!(d.at.starts_with("tick "), "{d:?}");
    let tick: usize = d.at["tick ".len()..].parse().expect("a tick index");
    assert!(
        tick >= 499,
        "found at tick {tick}, changed at the 500th: {d:?}"
    );
    assert_eq!(d.field, "drive", "{d:?}");
}

/// The run's recording replays bit for bit: every robot, every tick and datagram, and the
/// replayed cores make the notes (handovers, stops, phases) their daemons reported.
fn assert_replays(dir: &RunDir) {
    let path = dir.0.join("recording.mcap");
    let (rec, replays) = palanquin_cli::replay::run(&path, None, None)
        .unwrap_or_else(|e| panic!("replay of {}: {e:#}", path.display()));
    for m in &rec.run().team {
        assert!(
            replays.iter().any(|r| r.name == m.name),
            "robot {} replays",
            m.name
        );
    }
    for r in &replays {
        let ok = r.result.as_ref().unwrap_or_else(|d| {
            panic!(
                "{} diverged: {}",
                r.name,
                palanquin_cli::replay::report(&rec, std::slice::from_ref(r))
                    .trim_end()
                    .replace(&r.name, &format!("{d:?} "))
            )
        });
        assert!(ok.ticks > 100 && ok.sent > 100, "{}: {ok:?}", r.name);
        if r.name.starts_with("arm-fw-") {
            continue;
        }
        let s = json(&dir.0, &format!("robotd-{}.json", r.name));
        let reported: Vec<(String, String)> = s["notes"]
            .as_array()
            .expect("notes")
            .iter()
            .map(|n| {
                (
                    n["kind"].as_str().unwrap_or("").to_string(),
                    n["detail"].as_str().unwrap_or("").to_string(),
                )
            })
            .collect();
        let replayed: Vec<(String, String)> = ok
            .notes
            .iter()
            .map(|(_, k, d)| (k.clone(), d.clone()))
            .collect();
        assert_eq!(replayed, reported, "{}: the replay's notes", r.name);
    }
}

fn assert_success(r: &RunResult, dir: &RunDir) {
    let s = &r.record.summary;
    assert!(
        s.success,
        "{}: {:?} at {:?}; stop {:?}\n{}",
        s.scenario,
        s.failure,
        s.failure_time,
        s.stop_reason,
        logs(&dir.0)
    );
    assert_eq!(s.stop_reason.as_deref(), Some("TaskComplete"));
    assert_eq!(
        r.file.ended_by, "robots exited",
        "every robotd ended itself"
    );
    for p in &r.file.processes {
        if p.name.starts_with("robotd") {
            assert_eq!(p.code, Some(0), "{}: exit 0 = task complete", p.name);
        } else {
            // Stopped by SIGTERM at the end: they exit 0 after writing their summaries.
            assert!(p.stopped_by_run, "{} ran to the end", p.name);
            assert_eq!(p.code, Some(0), "{} exits cleanly on SIGTERM", p.name);
        }
    }
}

#[test]
fn exp1_runs_as_daemons_with_an_unsynchronised_clock() {
    let _t = turn();
    let dir = RunDir::new("run-exp1");
    let mut scn = load("exp1.toml");
    let b = scn
        .members
        .iter_mut()
        .find(|m| m.name == "B")
        .expect("exp1 configures B");
    b.clock_offset_s = 7200.0;
    b.clock_drift_ppm = 200.0;
    let mut seen: Vec<Progress> = Vec::new();
    let r = run_team_with(&scn, &dir, 0, false, &mut |p| seen.push(p.clone()));
    assert_success(&r, &dir);
    // Progress: plant time against the scenario's limit while running; 100 % at the end of
    // the completed run, though it took less than the limit.
    let (last, running) = seen.split_last().expect("progress was reported");
    assert!(!running.is_empty(), "progress while running: {seen:?}");
    assert!(
        running
            .iter()
            .all(|p| p.ended_by.is_none() && p.percent() < 100.0)
    );
    assert!(running.iter().any(|p| p.percent() > 0.0), "{running:?}");
    assert_eq!(last.ended_by.as_deref(), Some("robots exited"));
    assert!(last.plant_s < scn.sim.duration_s, "{last:?}");
    assert!(last.line().contains("done (100 %)"), "{}", last.line());
    let s = &r.record.summary;
    assert!(
        s.distance_carried_m > 5.5,
        "carried {}",
        s.distance_carried_m
    );
    // The same report as sim: series, events, every file.
    palanquin_report::report::write_run(&dir.0, &r.record).expect("the report writes");
    for f in [
        "summary.json",
        "report.html",
        "run.json",
        "robot-B.csv",
        "object.csv",
    ] {
        assert!(dir.0.join(f).exists(), "{f} written");
    }
    let expected = s.duration_s * scn.sim.record_rate_hz;
    let got = r.record.series[1].len() as f64;
    // A sample is a complete set (the object and every robot at one plant instant). The plant
    // sends the telemetry of every instant of its grid in plant time, also those a late
    // wake-up steps over (before 2026-12-22 it sent one per wake-up, and a host stealing time
    // cut the record to 51 % of its instants); what may still go is a datagram lost on
    // loopback.
    assert!(
        got > 0.9 * expected,
        "B sampled at the record rate: {got} of {expected} samples"
    );
    assert!(r.record.events.iter().any(|e| e.kind == "stop"));
    assert_tampering_is_found(&dir);
    // Every loop reported its timing; the follower measured plan-to-drive latency.
    for d in ["plant", "arm-fw-B", "robotd-A", "robotd-B"] {
        assert!(
            r.file
                .timing
                .iter()
                .any(|t| t.daemon == d && t.what == "wake latency" && t.count > 100),
            "{d} timing in {:?}",
            r.file.timing
        );
    }
    // Each robot estimates the other's clock offset (ours minus theirs plus the minimum
    // delay): about -2 h for A, +2 h for B, plus the drift: B's clock is the host's
    // CLOCK_MONOTONIC scaled by 1 + 200 ppm, so it is ahead by 200 ppm of the host's uptime.
    let drift_s = 200e-6 * palanquin_rt::monotonic_now_ns() as f64 * 1e-9;
    for (name, expect) in [("A", -7200.0 - drift_s), ("B", 7200.0 + drift_s)] {
        let s = json(&dir.0, &format!("robotd-{name}.json"));
        let est = s["peer_offsets_ns"][0][1]
            .as_f64()
            .expect("an offset estimate")
            * 1e-9;
        assert!(
            (est - expect).abs() < 1.0,
            "robotd {name}: offset {est} s, expected {expect} s"
        );
    }
}

#[test]
fn exp1_runs_with_bursty_loss_on_the_bus() {
    let _t = turn();
    let dir = RunDir::new("run-exp1-loss");
    let mut scn = load("exp1.toml");
    scn.network = Some(bursty_loss(&["A", "B"]));
    let r = run_team(&scn, &dir, 1, true);
    assert_success(&r, &dir);
    let links = &r.record.summary.links;
    let (sent, lost): (u64, u64) = links
        .iter()
        .fold((0, 0), |a, l| (a.0 + l.sent, a.1 + l.lost));
    let rate = lost as f64 / sent.max(1) as f64;
    assert!(
        (0.12..0.30).contains(&rate),
        "netsim dropped {lost} of {sent} ({rate:.3}); expected about 20 %"
    );
    // The follower's plan-to-drive latency was measured on the shared host clock.
    assert!(
        r.file
            .timing
            .iter()
            .any(|t| t.what == "plan to drive" && t.count > 100),
        "{:?}",
        r.file.timing
    );
}

#[test]
fn exp3_hands_over_on_the_real_bus_also_with_bursty_loss() {
    let _t = turn();
    for (slot, lossy) in [(2, false), (3, true)] {
        let dir = RunDir::new(if lossy { "run-exp3-loss" } else { "run-exp3" });
        let mut scn = load("exp3.toml");
        if lossy {
            scn.network = Some(bursty_loss(&["A", "B"]));
        }
        let r = run_team(&scn, &dir, slot, lossy);
        assert_success(&r, &dir);
        assert!(
            !r.record.summary.handovers_s.is_empty(),
            "lossy {lossy}: the lead passed to B and back\n{}",
            logs(&dir.0)
        );
        assert!(
            r.record.summary.min_clearance_m.is_some_and(|c| c > 0.0),
            "lossy {lossy}: clear of the obstacle: {:?}",
            r.record.summary.min_clearance_m
        );
    }
}

#[test]
fn exp6_carries_the_board_with_three_daemons_also_with_bursty_loss() {
    let _t = turn();
    for (slot, lossy) in [(4, false), (5, true)] {
        let dir = RunDir::new(if lossy { "run-exp6-loss" } else { "run-exp6" });
        let mut scn = load("exp6.toml");
        if lossy {
            scn.network = Some(bursty_loss(&["A", "B", "C"]));
        }
        let r = run_team(&scn, &dir, slot, lossy);
        assert_success(&r, &dir);
        assert_eq!(r.record.robots.len(), 3);
        let bending = r
            .record
            .object
            .iter()
            .map(|o| o.bending_ratio)
            .fold(0.0, f64::max);
        assert!(
            bending > 0.0 && bending < 1.0,
            "lossy {lossy}: the board bent ({bending}) and did not break"
        );
    }
}

#[test]
fn four_robots_carry_the_beam_and_eight_the_panel_as_real_daemons_the_panel_over_multicast() {
    let _t = turn();
    // The beam: 4 robotd, 3 arm-fw and the plant; unicast fan-out.
    let dir = RunDir::new("run-beam4");
    let r = run_team(&load("beam4.toml"), &dir, 6, false);
    assert_success(&r, &dir);
    assert_eq!(r.record.robots.len(), 4);
    assert!(
        r.record.summary.distance_carried_m > 12.0,
        "{:?}",
        r.record.summary
    );
    // The panel: 8 robotd, 7 arm-fw and the plant, every broadcast once to a group of this
    // process's own; the lead passes to the front robot and back.
    let dir = RunDir::new("run-panel8");
    let group = std::net::SocketAddrV4::new(
        std::net::Ipv4Addr::new(239, 255, 78, 1 + (std::process::id() % 250) as u8),
        base_port(7) + 499,
    );
    let r = run_team_over(
        &load("panel8.toml"),
        &dir,
        7,
        false,
        Some(group),
        &mut |_| {},
    );
    assert_success(&r, &dir);
    assert_eq!(r.record.robots.len(), 8);
    assert_eq!(
        r.record.summary.handovers_s.len(),
        2,
        "the lead passed to A and back: {:?}\n{}",
        r.record.summary.handovers_s,
        logs(&dir.0)
    );
}

#[test]
fn six_robots_carry_the_round_table_through_the_turn_as_real_daemons() {
    let _t = turn();
    // 6 robotd, 6 arm-fw and the plant; the table's whole course, its 90-degree turn included.
    let dir = RunDir::new("run-table6");
    let r = run_team(&load("table6.toml"), &dir, 6, false);
    assert_success(&r, &dir);
    let rec = &r.record;
    assert_eq!(rec.robots.len(), 6);
    assert_eq!(
        r.file
            .processes
            .iter()
            .filter(|p| p.name.starts_with("arm-fw"))
            .count(),
        6
    );
    assert!(rec.summary.distance_carried_m > 10.0, "{:?}", rec.summary);
    let last = rec.object.last().expect("object samples");
    assert!(
        (last.pose[2] - core::f64::consts::FRAC_PI_2).abs() < 0.1,
        "the top turned with the team: {:.3} rad",
        last.pose[2]
    );
    // Every palm on the rim with its squeeze after the lift, to the end.
    for o in rec.object.iter().filter(|o| o.t > 1.0) {
        assert!(
            o.normal.iter().all(|n| (25.0..65.0).contains(n)),
            "at {:.2} s: {:?}",
            o.t,
            o.normal
        );
    }
}

#[test]
fn experiment_1_as_a_whole_task_from_a_dispersed_start_as_real_daemons() {
    let _t = turn();
    // Issue 14: A and B drive from their starts to their stations, grasp, lift the box off its
    // stands, carry it through the turn, set it on the stands at the goal, let go and back
    // away: every phase over the bus (Phase and Status), every lift over the plant's port.
    let dir = RunDir::new("run-exp1-whole");
    let r = run_team(&load("exp1_whole.toml"), &dir, 7, false);
    assert_success(&r, &dir);
    let rec = &r.record;
    let names = [
        "gather", "approach", "grasp", "lift", "carry", "lower", "release", "retreat", "done",
    ];
    for robot in &rec.robots {
        let lived: Vec<&str> = rec
            .events
            .iter()
            .filter(|e| e.robot == robot.id && e.kind == "phase")
            .map(|e| e.detail.as_str())
            .collect();
        assert_eq!(lived, names, "{}: {}", robot.name, logs(&dir.0));
    }
    let grasp = rec
        .summary
        .phases
        .iter()
        .find(|p| p.phase == "grasp")
        .expect("a grasp phase");
    let peak = grasp.squeeze_max_n.expect("a squeeze");
    assert!(
        (peak - 44.0).abs() <= 4.4,
        "grasp peak {peak:.1} N against 44 N"
    );
    assert!(rec.summary.distance_carried_m > 5.5, "{:?}", rec.summary);
    // Set down on the stands at the goal (worlds/exp1_whole.toml: [3.654, 3.75..3.95]).
    let last = rec.object.last().expect("object samples");
    assert!(
        (last.pose[0] - 3.654).abs() < 0.3 && (last.pose[1] - 3.85).abs() < 0.3,
        "the box ends at {:?}",
        last.pose
    );
}

#[test]
fn sixty_four_robots_march_a_short_course_as_real_daemons() {
    let _t = turn();
    // 64 robotd and the plant on this machine's cores (no arm-fw: nobody has an arm); the
    // march64 formation on a 4 m straight course.
    let mut scn = load("march64.toml");
    scn.task.waypoints = vec![[4.0, 0.0]];
    scn.success.min_distance_m = 3.5;
    let dir = RunDir::new("run-march64");
    let r = run_team(&scn, &dir, 5, false);
    assert_success(&r, &dir);
    let rec = &r.record;
    assert_eq!(rec.robots.len(), 64);
    assert_eq!(
        r.file
            .processes
            .iter()
            .filter(|p| p.name.starts_with("robotd"))
            .count(),
        64
    );
    assert!(
        !r.file
            .processes
            .iter()
            .any(|p| p.name.starts_with("arm-fw")),
        "a team without arms runs no arm firmware"
    );
    assert!(rec.object.is_empty(), "no object, no object samples");
    // The formation's accuracy at 64 is asserted in `sim` (cli --test teams, 20 seeds); here,
    // where 65 processes share two cores with the host's own load, the outcome is.
    let s = &rec.summary;
    assert!(s.distance_carried_m > 3.5, "{s:?}");
    // Every member ended with the task complete, none judged lost on the crowded machine.
    let stops: Vec<&str> = rec
        .events
        .iter()
        .filter(|e| e.kind == "stop")
        .map(|e| e.detail.as_str())
        .collect();
    assert_eq!(stops.len(), 64, "{stops:?}");
    assert!(
        stops.iter().all(|d| d.contains("TaskComplete")),
        "{stops:?}"
    );
}
