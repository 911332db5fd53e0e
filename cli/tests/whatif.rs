//! `palanquin sim --record` and the what-if (`palanquin replay REC --sim [--set K=V]`): a
//! recording does not change the run; it holds every channel and the scenario; a what-if with
//! nothing changed gives back the original summary.json, every metric equal, and one with a
//! changed parameter lists what changed; a recorded loss stays a loss; bad keys and foreign
//! recordings are clear errors.

use palanquin_cli::bus::{Bus, LinkModel};
use palanquin_cli::schedule::{Fate, Schedule};
use palanquin_cli::{scenario, sim, whatif};
use palanquin_record::{Datagram, Direction, Link, Member, Recorder, Recording, RunInfo};
use std::path::{Path, PathBuf};

fn scenario_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(format!("{name}.toml"))
        .canonicalize()
        .unwrap()
}

fn temp(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("palanquin-whatif-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Records `text` (a scenario read from `path`) at `seed` into `dir` as `palanquin sim
/// --record` does, with the report beside it; returns the summary's JSON.
fn record(dir: &Path, text: &str, path: &Path, seed: u64) -> serde_json::Value {
    let scn = scenario::parse(text, path).unwrap();
    let source = sim::Source {
        text: text.to_string(),
        path: path.to_path_buf(),
    };
    let file = dir.join("recording.mcap");
    let rec = sim::run_recorded(&scn, &source, seed, &file, None, &mut |_| {}).unwrap();
    palanquin_report::report::write_run(dir, &rec).unwrap();
    serde_json::to_value(&rec.summary).unwrap()
}

fn read_summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn a_recorded_run_is_the_same_run_and_its_whatif_reproduces_it() {
    let path = scenario_path("exp1");
    let text = std::fs::read_to_string(&path).unwrap();
    let dir = temp("same");
    let recorded = record(&dir, &text, &path, 1);
    let plain = sim::run(&scenario::load(&path).unwrap(), 1, &mut |_| {}).unwrap();
    assert_eq!(
        recorded,
        serde_json::to_value(&plain.summary).unwrap(),
        "recording changed the run"
    );

    // What the recording holds.
    let file = dir.join("recording.mcap");
    let rec = Recording::open(&file).unwrap();
    assert_eq!(
        rec.run().scenario,
        plain.summary.scenario,
        "the scenario's title"
    );
    assert_eq!(rec.run().seed, 1);
    let names: Vec<&str> = rec.run().team.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(rec.daemons().len(), names.len());
    let meta = rec.metadata("scenario").unwrap();
    assert_eq!(meta["text"], text, "the scenario's text verbatim");
    assert_eq!(meta["seed"], "1");
    assert_eq!(Path::new(&meta["path"]), path);
    for (i, m) in rec.run().team.iter().enumerate() {
        let d = rec.metadata(&format!("daemon/{}", m.name)).unwrap();
        assert_eq!(
            (d["kind"].as_str(), d["index"].clone()),
            ("sim", i.to_string())
        );
        // Every datagram sent and delivered is there: the summary's link counts.
        let links = plain.summary.links.iter();
        let sent: u64 = links
            .clone()
            .filter(|l| l.from == m.id)
            .map(|l| l.sent)
            .sum();
        let got: u64 = links
            .filter(|l| l.to == m.id)
            .map(|l| l.accepted + l.rejected)
            .sum();
        let tx = rec.datagrams(&m.name, Direction::Tx).unwrap();
        let rx = rec.datagrams(&m.name, Direction::Rx).unwrap();
        assert_eq!(
            (tx.len() as u64, rx.len() as u64),
            (sent, got),
            "{}",
            m.name
        );
        assert!(rx.iter().all(|d| d.link == Link::Bus && d.peer != m.id));
        let ticks: Vec<(u64, serde_json::Value)> = rec.ticks(&m.name).unwrap();
        // A control tick every 10 ms over the run (robotd lives throughout exp1).
        let expected = (plain.summary.duration_s * 100.0) as usize;
        assert!(
            ticks.len().abs_diff(expected) <= 2,
            "{}: {} ticks, {expected} expected",
            m.name,
            ticks.len()
        );
    }
    for topic in ["/truth", "/scene", "/tf", "/events"] {
        assert!(rec.channel(topic).unwrap().count() > 0, "{topic} is empty");
    }
    let truth = rec.channel("/truth").unwrap().count() as f64;
    let scene = rec.channel("/scene").unwrap().count() as f64;
    // Truth at 20 Hz, the scene at 10 Hz.
    assert!(
        (truth / scene - 2.0).abs() < 0.05,
        "{truth} truths, {scene} scenes"
    );

    // The what-if with nothing changed: every metric as before.
    let w = whatif::run(&file, &[], None).unwrap();
    assert!(w.differences.is_empty(), "{}", whatif::table(&w));
    assert_eq!(w.out, dir.join("whatif"));
    assert_eq!(read_summary(&w.out), read_summary(&dir));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(w.out.join("whatif.json")).unwrap()).unwrap();
    assert_eq!(json["differences"], serde_json::json!([]));
    assert!(w.out.join("report.html").exists());

    // A changed bus rate: fewer datagrams, and the what-if says so.
    let out = dir.join("slow");
    let sets = ["sim.bus_rate_hz=25".to_string()];
    let w = whatif::run(&file, &sets, Some(&out)).unwrap();
    let sent = w
        .differences
        .iter()
        .find(|d| d.metric == "links[0].sent")
        .unwrap_or_else(|| panic!("no links[0].sent in\n{}", whatif::table(&w)));
    let (before, after) = (sent.before.unwrap(), sent.after.unwrap());
    assert!(
        after < 0.75 * before,
        "half the rate, far fewer datagrams: {before} -> {after}"
    );
    assert_eq!(sent.change, Some(after - before));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("whatif.json")).unwrap()).unwrap();
    assert_eq!(
        json["differences"].as_array().unwrap().len(),
        w.differences.len()
    );
    assert!(whatif::table(&w).contains("links[0].sent"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn recorded_losses_stay_lost_when_the_model_would_lose_nothing() {
    // exp1 over a lossy bus, then its what-if over a perfect one: the recorded schedule decides
    // every datagram the what-if sends, so the losses, and the whole run, are the recorded ones.
    let path = scenario_path("exp1");
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("[world]\n", "[bus]\nloss = 0.1\n\n[world]\n");
    let dir = temp("loss");
    let recorded = record(&dir, &text, &path, 2);
    let lost: u64 = recorded["links"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l["lost"].as_u64().unwrap())
        .sum();
    assert!(lost > 100, "the recorded run lost {lost}");
    let file = dir.join("recording.mcap");
    let w = whatif::run(&file, &["bus.loss=0.0".to_string()], None).unwrap();
    assert_eq!(w.schedule.1 as u64, lost);
    assert!(w.differences.is_empty(), "{}", whatif::table(&w));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_schedule_with_a_recorded_loss_loses_that_datagram_on_the_bus() {
    let run = RunInfo {
        scenario: "t".into(),
        seed: 1,
        team: vec![
            Member {
                name: "A".into(),
                id: 1,
            },
            Member {
                name: "B".into(),
                id: 2,
            },
        ],
    };
    let mut rec = Recorder::new(std::io::Cursor::new(Vec::new()), &run).unwrap();
    fn dg(peer: u16, bytes: &[u8]) -> Datagram<'_> {
        Datagram {
            clock_ns: 0,
            link: Link::Bus,
            peer,
            bytes,
        }
    }
    for (t, b) in [(0u64, [1u8]), (10, [2]), (20, [3])] {
        rec.record_datagram("A", Direction::Tx, t, &dg(2, &b))
            .unwrap();
    }
    // B heard the first and the third, 4 ns after each was sent.
    rec.record_datagram("B", Direction::Rx, 4, &dg(1, &[1]))
        .unwrap();
    rec.record_datagram("B", Direction::Rx, 24, &dg(1, &[3]))
        .unwrap();
    let file = rec.finish().unwrap().into_inner();
    let schedule = Schedule::from_recording(&Recording::from_bytes(&file).unwrap()).unwrap();
    assert_eq!(schedule.fate(0, 1, 1), Some(Fate::Lost));
    let mut bus = Bus::new(
        LinkModel {
            latency_ns: 1,
            jitter_ns: 0,
            loss: 0.0,
        },
        1,
    )
    .with_schedule(schedule);
    for (t, b) in [(100u64, 1u8), (110, 2), (120, 3), (130, 4)] {
        bus.send(t, 0, 1, &[b]);
    }
    let got: Vec<(u64, Vec<u8>)> = bus
        .deliver(u64::MAX)
        .into_iter()
        .map(|(at, _, _, b)| (at, b))
        .collect();
    assert_eq!(
        got,
        [(104, vec![1]), (124, vec![3]), (131, vec![4])],
        "the second stays lost; the fourth, beyond the recording, takes the model"
    );
    assert_eq!(bus.counts[&(0, 1)], (4, 1));
}

/// A recording with the exp1 scenario's metadata but no run (and no summary beside it).
fn scenario_only(dir: &Path) -> PathBuf {
    let path = scenario_path("exp1");
    let run = RunInfo {
        scenario: "exp1".into(),
        seed: 1,
        team: vec![],
    };
    let file = dir.join("recording.mcap");
    let mut rec = Recorder::create(&file, &run).unwrap();
    let meta = [
        ("text", std::fs::read_to_string(&path).unwrap()),
        ("path", path.display().to_string()),
        ("seed", "1".to_string()),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect();
    rec.record_metadata("scenario", meta).unwrap();
    rec.finish().unwrap();
    file
}

#[test]
fn a_bad_set_key_is_named() {
    let dir = temp("badkey");
    let file = scenario_only(&dir);
    let err = |set: &str| {
        format!(
            "{:#}",
            whatif::run(&file, &[set.to_string()], None).unwrap_err()
        )
    };
    let e = err("sim.no_such_rate_hz=3");
    assert!(
        e.contains("--set sim.no_such_rate_hz=3") && e.contains("no_such_rate_hz"),
        "{e}"
    );
    assert_eq!(
        err("robot.follower.gain=2"),
        "--set robot.follower.gain=2: the scenario has no table `robot`"
    );
    let e = err("members.Z.look_ahead=true");
    assert!(e.contains("no element named `Z`"), "{e}");
    let e = err("sim.bus_rate_hz=-5");
    assert!(
        e.contains("sim.bus_rate_hz") && e.contains("positive"),
        "{e}"
    );
    // A valid key passes the scenario's checks and only then meets the missing summary.
    let e = err("sim.bus_rate_hz=25");
    assert!(e.contains("summary.json"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_recording_without_the_scenario_is_a_clear_error() {
    let dir = temp("noscenario");
    let file = dir.join("recording.mcap");
    let run = RunInfo {
        scenario: "exp1".into(),
        seed: 1,
        team: vec![],
    };
    Recorder::create(&file, &run).unwrap().finish().unwrap();
    let e = format!("{:#}", whatif::run(&file, &[], None).unwrap_err());
    assert!(
        e.contains(&file.display().to_string()) && e.contains("no \"scenario\" metadata record"),
        "{e}"
    );
    // A scenario record without its text (a run not started from a file).
    let mut rec = Recorder::create(&file, &run).unwrap();
    let meta = [("text", ""), ("path", ""), ("seed", "1")]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    rec.record_metadata("scenario", meta).unwrap();
    rec.finish().unwrap();
    let e = format!("{:#}", whatif::run(&file, &[], None).unwrap_err());
    assert!(e.contains("`text` is empty"), "{e}");
    // Not a recording at all.
    std::fs::write(&file, b"not an mcap file").unwrap();
    let e = format!("{:#}", whatif::run(&file, &[], None).unwrap_err());
    assert!(e.contains("reading the recording"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_sim_recording_replays_through_fresh_runtimes_built_as_the_sim_builds_them() {
    // The tick records and datagrams of `sim --record` are complete: each robot of
    // `replay_robots`, fed them, decides every output as recorded; exp1_abort_lift's operator
    // abort too.
    for name in ["exp1", "exp3", "exp1_abort_lift"] {
        let path = scenario_path(name);
        let text = std::fs::read_to_string(&path).unwrap();
        let dir = temp(&format!("replay-{name}"));
        record(&dir, &text, &path, 3);
        let file = dir.join("recording.mcap");
        let rec = Recording::open(&file).unwrap();
        let scn = scenario::parse(&text, &path).unwrap();
        let mut aborts = 0;
        for r in sim::replay_robots(&scn, 3).unwrap() {
            let ticks: Vec<(u64, palanquin_robot::record::TickRecord)> =
                rec.ticks(&r.name).unwrap();
            aborts += ticks
                .iter()
                .flat_map(|(_, t)| &t.operator)
                .filter(|o| matches!(o, palanquin_robot::record::Operator::Abort { .. }))
                .count();
        }
        // `palanquin replay` builds each robot from the recording's metadata alone.
        let (_, replays) = palanquin_cli::replay::run(&file, None, None).unwrap();
        assert_eq!(replays.len(), rec.run().team.len(), "{name}: every robot");
        for out in replays {
            let ok = out
                .result
                .unwrap_or_else(|d| panic!("{name} {}: diverged: {d}", out.name));
            assert!(
                ok.ticks > 500 && ok.sent > 500,
                "{name} {}: {ok:?}",
                out.name
            );
            if name == "exp3" {
                assert!(
                    ok.notes.iter().any(|(_, k, _)| k == "handover"),
                    "exp3 {}: the replayed core hands over: {:?}",
                    out.name,
                    ok.notes
                );
            }
        }
        let expected = usize::from(name == "exp1_abort_lift");
        assert_eq!(
            aborts, expected,
            "{name}: the operator's aborts in the ticks"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
