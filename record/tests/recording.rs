//! A synthetic 3-robot team recorded at the real rates (bus 50 Hz per member, control ticks
//! 100 Hz, truth 50 Hz, scene 10 Hz) with real proto-sealed datagrams, read back exactly by
//! our reader and by an independent one (the PyPI `mcap` package); the recording's size; and
//! damaged files, which are errors that say what and where, never a panic.

use palanquin_proto::ids::PLANT_ID;
use palanquin_proto::message::{self as m, Message};
use palanquin_proto::{BoundedList, MAX_DATAGRAM, Sealer, TeamKey};
use palanquin_record::foxglove::{
    self, Footprint, Log, LogLevel, Obstacle, Rect, RobotShape, Scene,
};
use palanquin_record::*;
use proptest::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::Cursor;
use std::sync::OnceLock;

/// What a test tick records: a stand-in for the robot runtime's inputs and outputs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct TickIo {
    inputs: TickIn,
    outputs: TickOut,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct TickIn {
    odometry: [f64; 3],
    arm: Option<[f64; 3]>,
    bus: Vec<u64>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct TickOut {
    drive: [f64; 3],
    bus_sent: usize,
}

/// One message as written: topic, reference time, and the MCAP data the format prescribes.
#[derive(Clone, Debug, PartialEq)]
struct Written {
    topic: String,
    t_ns: u64,
    data: Vec<u8>,
}

/// The data of a JSON channel's message as the writer produces it.
fn json_bytes(v: &impl Serialize) -> Vec<u8> {
    serde_json::to_vec(&serde_json::to_value(v).unwrap()).unwrap()
}

/// The datagram layout of the crate docs, written out independently of the crate.
fn datagram_bytes(clock_ns: u64, peer: u16, link: u8, bytes: &[u8]) -> Vec<u8> {
    let mut v = clock_ns.to_le_bytes().to_vec();
    v.extend_from_slice(&peer.to_le_bytes());
    v.push(link);
    v.extend_from_slice(bytes);
    v
}

const TEAM: [(&str, u16); 3] = [("A", 1), ("B", 2), ("C", 3)];
const TICK_NS: u64 = 10_000_000;

fn run_info() -> RunInfo {
    run_info_of(3)
}

/// The run of the first `n` members of [`TEAM`].
fn run_info_of(n: usize) -> RunInfo {
    RunInfo {
        scenario: "exp1".into(),
        seed: 42,
        team: TEAM[..n]
            .iter()
            .map(|&(name, id)| Member {
                name: name.into(),
                id,
            })
            .collect(),
    }
}

/// Each robot's clock: booted at another time (offset) than the reference.
fn clock(robot: usize, t_ns: u64) -> u64 {
    1_000_000_000_000_000 + (robot as u64 + 1) * 3_700_000_123 + t_ns
}

struct Team {
    bus: Vec<Sealer>,
    hw: Vec<Sealer>,
    plant: Vec<Sealer>,
    arm_fw: Sealer,
    recorder: Recorder<Cursor<Vec<u8>>>,
    written: Vec<Written>,
}

impl Team {
    fn seal(sealer: &mut Sealer, now: u64, dest: u16, msg: &Message) -> Vec<u8> {
        let mut buf = [0u8; MAX_DATAGRAM];
        let n = sealer.seal(now, dest, msg, &mut buf).unwrap();
        buf[..n].to_vec()
    }

    fn datagram(&mut self, daemon: usize, dir: Direction, t: u64, link: Link, peer: u16, b: &[u8]) {
        let name = TEAM[daemon].0;
        let clock_ns = clock(daemon, t);
        self.recorder
            .record_datagram(
                name,
                dir,
                t,
                &Datagram {
                    clock_ns,
                    link,
                    peer,
                    bytes: b,
                },
            )
            .unwrap();
        self.written.push(Written {
            topic: format!("/daemon/{name}/{}", dir.as_str()),
            t_ns: t,
            data: datagram_bytes(clock_ns, peer, link as u8, b),
        });
    }

    fn json(&mut self, topic: &str, t: u64, v: &impl Serialize) {
        self.written.push(Written {
            topic: topic.into(),
            t_ns: t,
            data: json_bytes(v),
        });
    }
}

fn pose_of(robot: usize, t: f64) -> [f64; 3] {
    let y = robot as f64 * 0.8;
    [
        0.2 * t + 0.05 * (t * 0.7 + robot as f64).sin(),
        y,
        0.01 * t.sin(),
    ]
}

/// Records `seconds` of a synthetic team; returns the file and what was written in order.
fn synthetic_team(seconds: u64, n: usize) -> (Vec<u8>, Vec<Written>) {
    let key = TeamKey::from_bytes([9; 32]);
    let mut team = Team {
        bus: TEAM[..n]
            .iter()
            .map(|&(_, id)| Sealer::new(key.clone(), 1, id, 1))
            .collect(),
        hw: TEAM[..n]
            .iter()
            .map(|&(_, id)| Sealer::new(key.clone(), 1, id, 1))
            .collect(),
        plant: TEAM[..n]
            .iter()
            .map(|_| Sealer::new(key.clone(), 1, PLANT_ID, 1))
            .collect(),
        arm_fw: Sealer::new(key.clone(), 1, palanquin_proto::ids::arm_fw_id(2), 1),
        recorder: Recorder::new(Cursor::new(Vec::new()), &run_info_of(n)).unwrap(),
        written: Vec::new(),
    };
    let obstacles = [
        Obstacle::Circle([6.0, 0.5], 0.4),
        Obstacle::Box(Rect {
            pose: [9.0, -1.0, 0.2],
            half_extents: [0.5, 0.3],
        }),
    ];
    let path: Vec<[f64; 2]> = (0..50).map(|i| [i as f64 * 0.25, 0.8]).collect();
    let ticks = seconds * 1_000_000_000 / TICK_NS;
    for k in 0..ticks {
        let t = k * TICK_NS;
        let ts = t as f64 * 1e-9;
        let mut bus_in: Vec<Vec<u64>> = vec![Vec::new(); n];
        let mut bus_sent = vec![0usize; n];
        if k % 2 == 0 {
            // Bus at 50 Hz: each member's Status to both peers; the leader's Plan too.
            for r in 0..n {
                let p = pose_of(r, ts);
                let status = m::Status {
                    pose: m::Pose2 {
                        x: p[0] as f32,
                        y: p[1] as f32,
                        theta: p[2] as f32,
                    },
                    twist: m::Twist2 {
                        vx: 0.2,
                        vy: 0.0,
                        omega: 0.0,
                    },
                    arm: m::ArmPose::default(),
                    wrench: m::Wrench {
                        fx: 0.0,
                        fy: 5.0 + (ts * 3.0).sin() as f32,
                        mz: 0.0,
                    },
                    role: if r == 0 {
                        m::Role::Leader
                    } else {
                        m::Role::Follower
                    },
                    plan_id: (k / 50) as u32,
                    plan_age_ns: (k % 50) * TICK_NS,
                    flags: m::StatusFlags::empty(),
                    health: m::Health::Ok,
                    phase: m::TaskPhase::Approach,
                    phase_epoch: 1,
                };
                let mut msgs: Vec<Message> = vec![status.into()];
                if r == 0 {
                    let samples: Vec<m::PlanSample> = (0..m::MAX_PLAN_SAMPLES)
                        .map(|i| {
                            let p = pose_of(0, ts + i as f64 * 0.1);
                            m::PlanSample {
                                pose: m::Pose2 {
                                    x: p[0] as f32,
                                    y: p[1] as f32,
                                    theta: p[2] as f32,
                                },
                                twist: m::Twist2 {
                                    vx: 0.2,
                                    vy: 0.0,
                                    omega: 0.0,
                                },
                            }
                        })
                        .collect();
                    msgs.push(
                        m::Plan {
                            plan_id: (k / 50) as u32,
                            t0_ns: clock(0, t),
                            spacing_ns: 100_000_000,
                            samples: BoundedList::from_slice(&samples).unwrap(),
                        }
                        .into(),
                    );
                }
                for msg in &msgs {
                    for peer in (0..n).filter(|&q| q != r) {
                        let (pid, me) = (TEAM[peer].1, TEAM[r].1);
                        let b = Team::seal(&mut team.bus[r], clock(r, t), pid, msg);
                        team.datagram(r, Direction::Tx, t, Link::Bus, pid, &b);
                        let arrive = t + 1_300_000 + peer as u64 * 100_000;
                        team.datagram(peer, Direction::Rx, arrive, Link::Bus, me, &b);
                        bus_in[peer].push(team.bus[r].next_seq() - 1);
                        bus_sent[r] += 1;
                    }
                }
            }
        }
        for r in 0..n {
            let (name, id) = TEAM[r];
            let p = pose_of(r, ts);
            // Hardware at the control rate: odometry in, drive command out.
            let odo = m::Odometry {
                pose: m::Pose2 {
                    x: p[0] as f32,
                    y: p[1] as f32,
                    theta: p[2] as f32,
                },
                twist: m::Twist2 {
                    vx: 0.2,
                    vy: 0.0,
                    omega: 0.0,
                },
                ticks: [k as i32, k as i32 + 1, k as i32 * 2, 7],
            };
            let b = Team::seal(&mut team.plant[r], t, id, &odo.into());
            team.datagram(r, Direction::Rx, t + 200_000, Link::Hardware, PLANT_ID, &b);
            let ahead: Vec<m::Twist2> = (0..m::MAX_DRIVE_AHEAD)
                .map(|i| m::Twist2 {
                    vx: 0.2 * (1.0 - i as f32 / m::MAX_DRIVE_AHEAD as f32),
                    vy: 0.0,
                    omega: 0.001 * i as f32,
                })
                .collect();
            let drive = m::DriveCmd {
                twist: ahead[0],
                timeout_ns: 250_000_000,
                ahead_t0_ns: 0,
                ahead_dt_ns: 200_000_000,
                ahead: BoundedList::from_slice(&ahead).unwrap(),
            };
            let b = Team::seal(
                &mut team.hw[r],
                clock(r, t) + 400_000,
                PLANT_ID,
                &drive.into(),
            );
            team.datagram(r, Direction::Tx, t + 400_000, Link::Hardware, PLANT_ID, &b);
            let mut arm = None;
            if r == 1 {
                // Robot B's arm-fw at the control rate: state in, set point out.
                let fw = palanquin_proto::ids::arm_fw_id(2);
                let a = [0.01 * (ts * 2.0).sin(), 0.30, 0.002];
                let state = m::ArmState {
                    pose: m::ArmPose {
                        x_a: a[0] as f32,
                        y_a: a[1] as f32,
                        theta_a: a[2] as f32,
                    },
                    wrench: m::Wrench {
                        fx: 0.1,
                        fy: 5.0,
                        mz: 0.0,
                    },
                    mode: m::ArmMode::Stiffness,
                    faults: m::ArmFaults::empty(),
                };
                let b = Team::seal(&mut team.arm_fw, t, id, &state.into());
                team.datagram(r, Direction::Rx, t + 150_000, Link::Arm, fw, &b);
                let cmd = m::ArmCmd {
                    positions: [a[0] as f32, a[1] as f32, 0.0],
                };
                let b = Team::seal(&mut team.hw[r], clock(r, t) + 450_000, fw, &cmd.into());
                team.datagram(r, Direction::Tx, t + 450_000, Link::Arm, fw, &b);
                arm = Some(a);
            }
            let tick = TickIo {
                inputs: TickIn {
                    odometry: p,
                    arm,
                    bus: std::mem::take(&mut bus_in[r]),
                },
                outputs: TickOut {
                    drive: [0.2, 0.0, 0.0],
                    bus_sent: bus_sent[r],
                },
            };
            let tt = t + 300_000;
            team.recorder.record_tick(name, tt, &tick).unwrap();
            team.json(&format!("/daemon/{name}/tick"), tt, &tick);
        }
        if k % 2 == 0 {
            let truth = Truth {
                robots: (0..n)
                    .map(|r| RobotTruth {
                        id: TEAM[r].1,
                        pose: pose_of(r, ts),
                    })
                    .collect(),
                object: Some(ObjectTruth {
                    pose: [pose_of(1, ts)[0], 0.8, 0.0],
                    normals: [5.0 + ts.sin(), 5.1, 4.9][..n].to_vec(),
                }),
            };
            team.recorder.record_truth(t, &truth).unwrap();
            team.json("/truth", t, &truth);
        }
        if k % 10 == 0 {
            let robots: Vec<RobotShape> = (0..n)
                .map(|r| RobotShape {
                    name: TEAM[r].0.into(),
                    pose: pose_of(r, ts),
                    footprint: if r == 1 {
                        Footprint::Rect(0.6, 0.45)
                    } else {
                        Footprint::Round(0.25)
                    },
                })
                .collect();
            let object = Rect {
                pose: [pose_of(1, ts)[0], 0.8, 0.0],
                half_extents: [0.2, 1.0],
            };
            let scene = foxglove::scene_update(
                t,
                &Scene {
                    robots: &robots,
                    object: Some(object),
                    obstacles: &obstacles,
                    path: &path,
                },
            );
            team.recorder.record_scene(t, &scene).unwrap();
            team.json("/scene", t, &scene);
            let tf = foxglove::frame_transforms(t, &robots);
            team.recorder.record_tf(t, &tf).unwrap();
            team.json("/tf", t, &tf);
        }
        if k % 250 == 0 {
            let (level, what) = match (k / 250) % 3 {
                0 => (LogLevel::Info, "phase carry"),
                1 => (LogLevel::Info, "handover to B"),
                _ => (LogLevel::Warning, "stop PeerLost (member 3)"),
            };
            let event = Log::new(t, level, TEAM[(k / 250) as usize % n].0, what);
            team.recorder.record_event(&event).unwrap();
            team.json("/events", t, &event);
        }
    }
    let file = team.recorder.finish().unwrap().into_inner();
    (file, team.written)
}

/// A 3 s recording (about 10,000 datagrams), made once for all tests.
fn recording() -> &'static (Vec<u8>, Vec<Written>) {
    static R: OnceLock<(Vec<u8>, Vec<Written>)> = OnceLock::new();
    R.get_or_init(|| synthetic_team(3, 3))
}

#[test]
fn a_recording_reads_back_exactly() {
    let (file, written) = recording();
    let datagrams = written.iter().filter(|w| w.topic.ends_with("x")).count();
    assert_eq!(datagrams, 4_800, "1,600 datagrams a second");
    let rec = Recording::from_bytes(file).unwrap();
    assert_eq!(rec.run(), &run_info());
    assert_eq!(rec.palanquin_version(), env!("CARGO_PKG_VERSION"));
    assert_eq!(
        rec.protocol_version(),
        palanquin_proto::PROTOCOL_VERSION.to_string()
    );

    // Every message, per channel in the order written, with its time and data.
    let mut want: BTreeMap<&str, Vec<(u64, &[u8])>> = BTreeMap::new();
    for w in written {
        want.entry(&w.topic).or_default().push((w.t_ns, &w.data));
    }
    let topics: Vec<&str> = rec.channels().iter().map(|c| c.topic.as_str()).collect();
    let mut sorted = topics.clone();
    sorted.sort_unstable();
    assert_eq!(sorted, want.keys().copied().collect::<Vec<_>>());
    for (topic, msgs) in &want {
        let got: Vec<(u64, &[u8])> = rec
            .channel(topic)
            .unwrap()
            .map(|m| (m.t_ns, m.data))
            .collect();
        // Log-time order; equal times in write order (a daemon's bus datagrams of a tick come
        // after its odometry of that tick in time but before it in writing).
        let mut by_time = msgs.clone();
        by_time.sort_by_key(|m| m.0);
        assert!(got == by_time, "{topic}: messages differ");
        // Sequence numbers count the messages in the order written.
        let mut seqs: Vec<(u32, u64)> = rec
            .channel(topic)
            .unwrap()
            .map(|m| (m.sequence, m.t_ns))
            .collect();
        seqs.sort_unstable();
        let want: Vec<(u32, u64)> = (0..).zip(msgs.iter().map(|m| m.0)).collect();
        assert!(seqs == want, "{topic}: sequence numbers");
    }

    // All channels merged in log-time order.
    let times: Vec<u64> = rec.messages().map(|m| m.t_ns).collect();
    assert_eq!(times.len(), written.len());
    assert!(times.windows(2).all(|w| w[0] <= w[1]));

    // Typed accessors.
    let rx_b = rec.datagrams("B", Direction::Rx).unwrap();
    let arm: Vec<_> = rx_b.iter().filter(|d| d.link == Link::Arm).collect();
    assert_eq!(arm.len(), 300, "B's arm states at 100 Hz for 3 s");
    assert_eq!(arm[0].peer, palanquin_proto::ids::arm_fw_id(2));
    assert_eq!(arm[0].clock_ns, clock(1, 150_000));
    let key = TeamKey::from_bytes([9; 32]);
    let mut verifier = palanquin_proto::Verifier::new(
        key,
        &palanquin_proto::VerifierConfig::new(1, 2, &[palanquin_proto::ids::arm_fw_id(2)]),
    )
    .unwrap();
    for d in &arm {
        let accepted = verifier.verify(d.clock_ns, d.bytes).unwrap();
        assert!(matches!(accepted.message, Message::ArmState(_)));
    }
    let ticks: Vec<(u64, TickIo)> = rec.ticks("C").unwrap();
    assert_eq!(ticks.len(), 300);
    assert_eq!(ticks[0].1.inputs.odometry, pose_of(2, 0.0));
    let truth: Vec<(u64, Truth)> = rec.json("/truth").unwrap();
    assert_eq!(truth.len(), 150);
    let events: Vec<(u64, Log)> = rec.json("/events").unwrap();
    assert_eq!(events[1].1.message, "handover to B");
    assert_eq!(events[1].0, 2_500_000_000);
    assert_eq!(
        rec.channel("/daemon/D/rx").err(),
        Some(ReadError::ChannelMissing("/daemon/D/rx".into()))
    );
    assert!(matches!(
        rec.ticks::<Truth>("A"),
        Err(ReadError::BadMessage { sequence: 0, .. })
    ));
}

#[test]
fn every_channel_has_its_schema() {
    let rec = Recording::from_bytes(&recording().0).unwrap();
    for c in rec.channels() {
        let (name, enc, msg) = match c.topic.as_str() {
            "/truth" => ("palanquin.Truth", "jsonschema", "json"),
            "/events" => ("foxglove.Log", "jsonschema", "json"),
            "/scene" => ("foxglove.SceneUpdate", "jsonschema", "json"),
            "/tf" => ("foxglove.FrameTransforms", "jsonschema", "json"),
            t if t.ends_with("/tick") => ("palanquin.Tick", "jsonschema", "json"),
            t if t.ends_with("/rx") || t.ends_with("/tx") => {
                ("palanquin.Datagram", "text", DATAGRAM_ENCODING)
            }
            t => panic!("unexpected channel {t}"),
        };
        assert_eq!(
            (c.schema_name.as_str(), c.schema_encoding.as_str()),
            (name, enc),
            "{}",
            c.topic
        );
        assert_eq!(c.message_encoding, msg, "{}", c.topic);
        assert!(!c.schema.is_empty());
        if enc == "jsonschema" {
            let s: serde_json::Value = serde_json::from_slice(&c.schema).unwrap();
            assert_eq!(s["title"], name, "{}", c.topic);
        }
    }
}

/// Whether the test must fail for a missing Python reader (CI, as palanquin_rt::capability
/// decides for the capabilities CI provides), or may skip visibly.
fn python_missing(why: &str) {
    let ci = std::env::var("CI").ok();
    let allow = std::env::var("PALANQUIN_ALLOW_SKIP").unwrap_or_default();
    let is_ci = ci
        .as_deref()
        .is_some_and(|v| !matches!(v.trim(), "" | "0") && !v.trim().eq_ignore_ascii_case("false"));
    let allowed = allow.split(',').any(|k| k.trim() == "python-mcap");
    if is_ci && !allowed {
        panic!(
            "CI must have python3 with the PyPI packages mcap and jsonschema (.ci/run installs them): {why} (list `python-mcap` in PALANQUIN_ALLOW_SKIP to skip)"
        );
    }
    palanquin_rt::capability::skip(
        palanquin_rt::capability::Capability::Other("python3 with mcap and jsonschema"),
        why,
    );
}

#[test]
fn the_independent_reader_reads_what_was_written() {
    let probe = std::process::Command::new("python3")
        .args(["-c", "import mcap.reader, jsonschema"])
        .output();
    match probe {
        Err(e) => return python_missing(&format!("python3: {e}")),
        Ok(o) if !o.status.success() => {
            return python_missing(String::from_utf8_lossy(&o.stderr).trim());
        }
        Ok(_) => {}
    }
    let (file, written) = recording();
    let dir = std::env::temp_dir().join(format!("palanquin-record-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("run.mcap");
    std::fs::write(&path, file).unwrap();

    let rec = Recording::from_bytes(file).unwrap();
    let mut channels = serde_json::Map::new();
    for c in rec.channels() {
        let msgs: Vec<&Written> = written.iter().filter(|w| w.topic == c.topic).collect();
        let mut crc = crc32fast::Hasher::new();
        for w in &msgs {
            crc.update(&w.data);
        }
        channels.insert(
            c.topic.clone(),
            serde_json::json!({
                "schema_name": c.schema_name,
                "schema_encoding": c.schema_encoding,
                "message_encoding": c.message_encoding,
                "count": msgs.len(),
                "first_log_time": msgs.iter().map(|w| w.t_ns).min(),
                "last_log_time": msgs.iter().map(|w| w.t_ns).max(),
                "crc32": crc.finalize(),
            }),
        );
    }
    let expected = serde_json::json!({
        "profile": PROFILE,
        "metadata": {
            "recording_format": FORMAT_VERSION.to_string(),
            "palanquin_version": env!("CARGO_PKG_VERSION"),
            "protocol_version": palanquin_proto::PROTOCOL_VERSION.to_string(),
            "scenario": "exp1",
            "seed": "42",
            "team": serde_json::to_string(&run_info().team).unwrap(),
        },
        "channels": channels,
    });
    let expected_path = dir.join("expected.json");
    std::fs::write(&expected_path, expected.to_string()).unwrap();
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/read_recording.py");
    let out = std::process::Command::new("python3")
        .arg(script)
        .arg(&path)
        .arg(&expected_path)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let _ = std::fs::remove_dir_all(&dir);
    assert!(
        out.status.success(),
        "the Python reader disagrees:\n{}\n{stdout}",
        String::from_utf8_lossy(&out.stderr)
    );
    // One line per channel: 3 daemons x (rx, tx, tick) + truth, events, scene, tf.
    assert_eq!(stdout.lines().count(), 13, "{stdout}");
    assert!(
        stdout.contains("/daemon/B/rx palanquin.Datagram (text)"),
        "{stdout}"
    );
}

#[test]
fn a_minute_of_the_team_is_a_few_mb() {
    // 3 robots, and 2 as in exp1 (B and A).
    for (n, bound) in [(3, 8_000_000), (2, 5_000_000)] {
        let (file, written) = synthetic_team(60, n);
        let datagrams = written
            .iter()
            .filter(|w| w.topic.ends_with("/rx") || w.topic.ends_with("/tx"))
            .count();
        let raw: usize = written.iter().map(|w| w.data.len()).sum();
        // Shown with --nocapture: the figures the crate docs quote.
        println!(
            "60 s of a {n}-robot team: {datagrams} datagrams, {} messages, {raw} B of message \
             data, {} B recorded ({} B per recorded second)",
            written.len(),
            file.len(),
            file.len() / 60
        );
        // Measured: 6.4 MB for 3 robots, 4.2 MB for 2; the bounds leave room, not slack for
        // a format that doubles.
        assert!(file.len() < bound, "{n} robots: {} B for 60 s", file.len());
        assert!(file.len() < raw / 3, "compression is on");
        let rec = Recording::from_bytes(&file).unwrap();
        assert_eq!(rec.run(), &run_info_of(n));
    }
}

/// A recording whose one metadata value is changed, written with the mcap crate directly.
fn with_metadata(edit: impl FnOnce(&mut BTreeMap<String, String>)) -> Vec<u8> {
    let mut meta: BTreeMap<String, String> = [
        ("recording_format", FORMAT_VERSION.to_string()),
        ("palanquin_version", "9.9.9".into()),
        ("protocol_version", "4".into()),
        ("scenario", "exp1".into()),
        ("seed", "1".into()),
        ("team", "[]".into()),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect();
    edit(&mut meta);
    let mut w = mcap::WriteOptions::new()
        .profile("palanquin")
        .create(Cursor::new(Vec::new()))
        .unwrap();
    w.write_metadata(&mcap::records::Metadata {
        name: METADATA_NAME.into(),
        metadata: meta,
    })
    .unwrap();
    w.finish().unwrap();
    w.into_inner().into_inner()
}

#[test]
fn a_file_of_another_kind_or_version_is_refused_saying_so() {
    assert_eq!(
        Recording::from_bytes(b"PK\x03\x04 a zip file").err(),
        Some(ReadError::NotMcap)
    );
    assert_eq!(Recording::from_bytes(b"").err(), Some(ReadError::NotMcap));

    let mut foreign = mcap::WriteOptions::new()
        .profile("ros2")
        .create(Cursor::new(Vec::new()))
        .unwrap();
    let ch = foreign
        .add_channel(0, "/chatter", "json", &BTreeMap::new())
        .unwrap();
    foreign
        .write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: ch,
                sequence: 0,
                log_time: 1,
                publish_time: 1,
            },
            b"{}",
        )
        .unwrap();
    foreign.finish().unwrap();
    let err = Recording::from_bytes(&foreign.into_inner().into_inner()).err();
    assert_eq!(
        err,
        Some(ReadError::Foreign {
            profile: "ros2".into()
        })
    );
    assert!(
        err.unwrap()
            .to_string()
            .contains("not a palanquin recording")
    );

    let other = with_metadata(|m| {
        m.insert("recording_format".into(), "7".into());
    });
    let err = Recording::from_bytes(&other).err().unwrap();
    assert_eq!(
        err,
        ReadError::Version {
            found: "7".into(),
            expected: FORMAT_VERSION,
            written_by: "9.9.9".into()
        }
    );
    assert_eq!(
        err.to_string(),
        format!(
            "recording format version 7 (written by palanquin 9.9.9); this build reads version {FORMAT_VERSION}"
        )
    );
    let no_seed = with_metadata(|m| {
        m.remove("seed");
    });
    assert_eq!(
        Recording::from_bytes(&no_seed).err(),
        Some(ReadError::Metadata("no `seed`".into()))
    );
    // The same writer's file with its metadata intact reads (an empty team, no channels).
    let ok = Recording::from_bytes(&with_metadata(|_| {})).unwrap();
    assert_eq!(ok.palanquin_version(), "9.9.9");
    assert!(ok.channels().is_empty());
}

/// Offsets of the top-level records of an MCAP file: (opcode, offset).
fn records(file: &[u8]) -> Vec<(u8, usize)> {
    let mut out = Vec::new();
    let mut pos = 8;
    while pos + 9 <= file.len() - 8 {
        let len = u64::from_le_bytes(file[pos + 1..pos + 9].try_into().unwrap()) as usize;
        out.push((file[pos], pos));
        pos += 9 + len;
    }
    out
}

#[test]
fn damage_is_named_with_its_byte() {
    let file = &recording().0;
    let cut = &file[..file.len() / 2];
    assert_eq!(
        Recording::from_bytes(cut).err(),
        Some(ReadError::Truncated {
            len: cut.len() as u64
        })
    );
    assert!(
        Recording::from_bytes(cut)
            .err()
            .unwrap()
            .to_string()
            .starts_with(&format!("truncated at byte {}", cut.len()))
    );

    // A byte of a chunk's compressed data: the data section's CRC catches it first.
    let chunks: Vec<usize> = records(file)
        .into_iter()
        .filter(|&(op, _)| op == mcap::records::op::CHUNK)
        .map(|(_, at)| at)
        .collect();
    assert!(chunks.len() >= 2, "{} chunks", chunks.len());
    let mut flipped = file.clone();
    flipped[chunks[1] + 200] ^= 0x10;
    assert!(matches!(
        Recording::from_bytes(&flipped).err(),
        Some(ReadError::CorruptData { .. })
    ));

    // Without the data section's CRC (written as 0: not computed), the chunk's own CRC or its
    // decompression names the chunk's byte.
    let data_end = records(file)
        .into_iter()
        .find(|&(op, _)| op == mcap::records::op::DATA_END)
        .unwrap()
        .1;
    flipped[data_end + 9..data_end + 13].fill(0);
    match Recording::from_bytes(&flipped).err() {
        Some(ReadError::CorruptChunk { at, why }) => {
            assert_eq!(at, chunks[1] as u64, "{why}")
        }
        other => panic!("{other:?}"),
    }
    // A record's length that runs past the end names the record.
    let mut long = file.clone();
    long[chunks[0] + 8] = 0x7f;
    match Recording::from_bytes(&long).err() {
        Some(ReadError::Corrupt { at, opcode, .. }) => {
            assert_eq!((at, opcode), (chunks[0] as u64, mcap::records::op::CHUNK))
        }
        other => panic!("{other:?}"),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Any truncation is an error.
    #[test]
    fn a_truncated_recording_is_an_error(cut in 0.0f64..1.0) {
        let file = &recording().0;
        let n = (cut * file.len() as f64) as usize;
        prop_assert!(Recording::from_bytes(&file[..n]).is_err());
    }

    /// Changed bytes anywhere give an error or the very same messages, never a panic and
    /// never a different message.
    #[test]
    fn changed_bytes_are_an_error_or_change_nothing(
        flips in proptest::collection::vec((0.0f64..1.0, 1u8..=255), 1..4)
    ) {
        let file = &recording().0;
        let mut bad = file.clone();
        for (at, x) in flips {
            let i = ((at * bad.len() as f64) as usize).min(bad.len() - 1);
            bad[i] ^= x;
        }
        if let Ok(rec) = Recording::from_bytes(&bad) {
            let good = Recording::from_bytes(file).unwrap();
            prop_assert_eq!(rec.run(), good.run());
            prop_assert!(rec.messages().eq(good.messages()));
        }
    }

    /// With the data section's CRC not written (0), changed bytes in the chunks reach the
    /// chunk parser and decompressor: still an error or the same messages, never a panic.
    #[test]
    fn changed_chunks_without_the_data_crc_are_an_error_or_change_nothing(
        flips in proptest::collection::vec((0.0f64..1.0, 1u8..=255), 1..4)
    ) {
        let file = &recording().0;
        let all = records(file);
        let data_end = all.iter().find(|r| r.0 == mcap::records::op::DATA_END).unwrap().1;
        let mut bad = file.clone();
        bad[data_end + 9..data_end + 13].fill(0);
        for (at, x) in flips {
            bad[8 + ((at * (data_end - 8) as f64) as usize).min(data_end - 9)] ^= x;
        }
        if let Ok(rec) = Recording::from_bytes(&bad) {
            let good = Recording::from_bytes(file).unwrap();
            prop_assert!(rec.messages().eq(good.messages()));
        }
    }
}

#[test]
fn a_file_written_to_disk_reads_back_and_a_missing_one_is_named() {
    let dir = std::env::temp_dir().join(format!("palanquin-record-file-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("run.mcap");
    let mut rec = Recorder::create(&path, &run_info()).unwrap();
    let bytes = [1u8, 2, 3];
    rec.record_datagram(
        "plant",
        Direction::Tx,
        5,
        &Datagram {
            clock_ns: 7,
            link: Link::Hardware,
            peer: 2,
            bytes: &bytes,
        },
    )
    .unwrap();
    rec.record_tick("A", 6, &serde_json::json!({"drive": [0.0, 0.0, 0.0]}))
        .unwrap();
    rec.finish().unwrap();
    let read = Recording::open(&path).unwrap();
    assert_eq!(read.daemons(), ["A", "plant"]);
    let d = read.datagrams("plant", Direction::Tx).unwrap();
    assert_eq!(
        d,
        [DatagramRecord {
            daemon: "plant",
            direction: Direction::Tx,
            sequence: 0,
            t_ns: 5,
            clock_ns: 7,
            link: Link::Hardware,
            peer: 2,
            bytes: &bytes,
        }]
    );
    let _ = std::fs::remove_dir_all(&dir);
    assert!(matches!(
        Recording::open(&path),
        Err(ReadError::Io { path: p, .. }) if p.ends_with("run.mcap")
    ));
    assert!(matches!(
        Recorder::create(&dir.join("no/such/dir.mcap"), &run_info()),
        Err(RecordError::Create { .. })
    ));
}

#[test]
fn values_the_format_cannot_hold_are_refused() {
    let mut rec = Recorder::new(Cursor::new(Vec::new()), &run_info()).unwrap();
    assert!(matches!(
        rec.record_tick("A", 0, &[1.0, 2.0]),
        Err(RecordError::NotAnObject {
            found: "an array",
            ..
        })
    ));
    assert!(matches!(
        rec.record_tick("A", 0, &3),
        Err(RecordError::NotAnObject {
            found: "a number",
            ..
        })
    ));
    let long = [0u8; MAX_DATAGRAM + 1];
    let err = rec
        .record_datagram(
            "A",
            Direction::Rx,
            0,
            &Datagram {
                clock_ns: 0,
                link: Link::Bus,
                peer: 1,
                bytes: &long,
            },
        )
        .unwrap_err();
    assert_eq!(
        err.to_string(),
        format!(
            "a datagram of 577 bytes on /daemon/A/rx (the protocol's largest is {MAX_DATAGRAM})"
        )
    );
    // Nothing refused was written: the file has no channel.
    let file = rec.finish().unwrap().into_inner();
    assert!(Recording::from_bytes(&file).unwrap().channels().is_empty());
}
