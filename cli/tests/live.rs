//! What a user watches: the live server over real loopback sockets with a WebSocket client of
//! our own (serverInfo, advertised channels and schemas, subscribe, messageData with the
//! subscription id and the reference time; a client that never reads does not hold the
//! publisher), the launcher's recording part read back, and the shipped Foxglove layout
//! naming only topics the recording writes.

use palanquin_cli::live::{CLIENT_BACKLOG, Live, LiveError, SERVER_NAME};
use palanquin_cli::watch::{Message, ObjectShape, Output, RobotSetup, Setup, Watch};
use palanquin_plant::telemetry::{
    OBJECT_CHANNEL, ObjectTelemetry, ROBOT_CHANNEL_BASE, RobotTruthTelemetry,
};
use palanquin_proto::BoundedList;
use palanquin_proto::message as m;
use palanquin_record::foxglove::Obstacle;
use palanquin_record::{Recorder, Recording, RunInfo};
use palanquin_robot::config::PLANT_ID;
use palanquin_robot::telemetry::{self as robot_tel, RobotTelemetry};
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use std::io::Cursor;
use std::net::TcpStream;
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message as Ws, WebSocket};

const MS: u64 = 1_000_000;
/// A reference time like the launcher's monotonic clock (hours after boot).
const T0: u64 = 7_200 * 1_000 * MS;

fn setup(names: &[&str]) -> Setup {
    Setup {
        robots: names
            .iter()
            .enumerate()
            .map(|(i, n)| RobotSetup {
                name: n.to_string(),
                id: (i + 1) as u16,
                footprint_radius: 0.45,
                home: [0.5, 0.0],
            })
            .collect(),
        object: Some(ObjectShape::Rect([0.285, 0.25])),
        obstacles: vec![Obstacle::Circle([4.0, 1.0], 0.3)],
        path: vec![[0.0, 0.0], [2.0, 0.0], [4.0, 2.0]],
    }
}

fn tel(channel: u16, values: &[f64]) -> m::Telemetry {
    m::Telemetry {
        channel,
        stamp_ns: 0,
        values: BoundedList::from_slice(values).unwrap(),
    }
}

/// What the collector receives in `seconds` of a team of `n`: the plant's truth at 50 Hz and
/// every robotd's telemetry at 50 Hz, with a handover at 0.5 s and a stop at 0.8 s of each
/// second; fed through `w` at the reference times.
fn run_team(w: &mut Watch, n: usize, seconds: u64) -> Vec<Output> {
    let mut out = Vec::new();
    for k in 0..50 * seconds {
        let t_ns = T0 + 20 * MS * k;
        let t = k as f64 * 0.02;
        let o = ObjectTelemetry {
            t,
            pose: [0.2 * t, 0.0, 0.0],
            gone: false,
            failures: 0,
            bending_ratio: 0.0,
        };
        out.extend(w.on_telemetry(t_ns, PLANT_ID, &tel(OBJECT_CHANNEL, &o.to_values())));
        for i in 0..n {
            let r = RobotTruthTelemetry {
                t,
                pose: [0.2 * t, i as f64 * 1.3, 0.0],
                normal: 25.0 + i as f64,
                ..RobotTruthTelemetry::default()
            };
            let ch = ROBOT_CHANNEL_BASE + i as u16;
            out.extend(w.on_telemetry(t_ns, PLANT_ID, &tel(ch, &r.to_values())));
        }
        let second = k / 50;
        let handed = k % 50 >= 25;
        for i in 0..n {
            let leads = if handed { i == 1 } else { i == 0 };
            let r = RobotTelemetry {
                leader: leads,
                epoch: (2 * second + 1 + u64::from(handed)) as u32,
                tracking: true,
                mode: if k % 50 >= 40 { 2 } else { 1 },
                stopped: k % 50 >= 40,
                arm_est: [0.5 + 0.001 * (k % 7) as f64, 0.0, 0.0],
                desired: [0.0, 20.0, 0.0],
                ..RobotTelemetry::default()
            };
            let sender = (i + 1) as u16;
            out.extend(w.on_telemetry(t_ns, sender, &tel(robot_tel::CHANNEL, &r.to_values())));
        }
    }
    out
}

/// The subprotocol the SDK speaks: the Foxglove WebSocket protocol (`foxglove.websocket.v1`)
/// under its current name.
const SUBPROTOCOL: &str = "foxglove.sdk.v1";

/// A WebSocket client of the Foxglove protocol over a plain loopback stream.
fn connect(port: u16) -> WebSocket<TcpStream> {
    try_connect(port, SUBPROTOCOL).unwrap_or_else(|e| panic!("handshake: {e}"))
}

fn try_connect(port: u16, subprotocol: &str) -> Result<WebSocket<TcpStream>, String> {
    let stream = TcpStream::connect(("127.0.0.1", port)).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    let mut req = format!("ws://127.0.0.1:{port}")
        .into_client_request()
        .unwrap();
    req.headers_mut()
        .insert("Sec-WebSocket-Protocol", subprotocol.parse().unwrap());
    let (ws, resp) = tungstenite::client(req, stream).map_err(|e| e.to_string())?;
    assert_eq!(
        resp.headers()
            .get("Sec-WebSocket-Protocol")
            .map(|v| v.to_str().unwrap()),
        Some(subprotocol)
    );
    Ok(ws)
}

/// The next message within `deadline`, `None` when none came.
fn next(ws: &mut WebSocket<TcpStream>, deadline: Instant) -> Option<Ws> {
    while Instant::now() < deadline {
        match ws.read() {
            Ok(Ws::Ping(_) | Ws::Pong(_)) => {}
            Ok(msg) => return Some(msg),
            Err(tungstenite::Error::Io(e))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) => {}
            Err(e) => panic!("reading: {e}"),
        }
    }
    None
}

/// serverInfo, then the advertised channels by topic.
fn handshake(ws: &mut WebSocket<TcpStream>) -> (Value, BTreeMap<String, Value>) {
    let deadline = Instant::now() + Duration::from_secs(5);
    let (mut info, mut channels) = (None, BTreeMap::new());
    while info.is_none() || channels.is_empty() {
        let t = match next(ws, deadline) {
            Some(Ws::Text(t)) => t,
            Some(_) => continue,
            None => panic!("no serverInfo and advertise within 5 s: {info:?} {channels:?}"),
        };
        let v: Value = serde_json::from_str(&t).unwrap();
        match v["op"].as_str() {
            Some("serverInfo") => info = Some(v),
            Some("advertise") => {
                for c in v["channels"].as_array().unwrap() {
                    channels.insert(c["topic"].as_str().unwrap().to_string(), c.clone());
                }
            }
            _ => {}
        }
    }
    (info.unwrap(), channels)
}

fn subscribe(ws: &mut WebSocket<TcpStream>, subs: &[(u32, u64)]) {
    let subscriptions: Vec<Value> = subs
        .iter()
        .map(|&(id, channel)| serde_json::json!({"id": id, "channelId": channel}))
        .collect();
    let msg = serde_json::json!({"op": "subscribe", "subscriptions": subscriptions});
    ws.send(Ws::Text(msg.to_string().into())).unwrap();
}

/// A binary messageData: (subscription id, timestamp, payload).
fn message_data(bytes: &[u8]) -> (u32, u64, &[u8]) {
    assert_eq!(bytes[0], 0x01, "messageData opcode");
    let sub = u32::from_le_bytes(bytes[1..5].try_into().unwrap());
    let t = u64::from_le_bytes(bytes[5..13].try_into().unwrap());
    (sub, t, &bytes[13..])
}

#[test]
fn a_client_sees_the_channels_and_receives_what_it_subscribed_to() {
    let mut w = Watch::new(setup(&["B", "A"]));
    let live = Live::start(0, &w.channels()).unwrap();
    assert_ne!(live.port(), 0);
    assert_eq!(live.url(), format!("ws://127.0.0.1:{}", live.port()));
    let mut ws = connect(live.port());
    let (info, advertised) = handshake(&mut ws);
    assert_eq!(info["name"], SERVER_NAME);

    // Every channel of the watch, with its JSON schema.
    let want: BTreeSet<String> = w.channels().into_iter().map(|c| c.topic).collect();
    assert_eq!(advertised.keys().cloned().collect::<BTreeSet<_>>(), want);
    for c in w.channels() {
        let a = &advertised[&c.topic];
        assert_eq!(a["encoding"], "json", "{}", c.topic);
        assert_eq!(a["schemaName"], c.schema.name, "{}", c.topic);
        assert_eq!(a["schemaEncoding"], "jsonschema", "{}", c.topic);
        let schema: Value = serde_json::from_str(a["schema"].as_str().unwrap()).unwrap();
        let ours: Value = serde_json::from_str(c.schema.data).unwrap();
        assert_eq!(schema, ours, "{}", c.topic);
    }

    // Subscribe to /truth only; publish the team's messages until some arrive.
    let truth_id = advertised["/truth"]["id"].as_u64().unwrap();
    subscribe(&mut ws, &[(42, truth_id)]);
    let outputs = run_team(&mut w, 2, 2);
    let sent: BTreeMap<u64, Vec<u8>> = outputs
        .iter()
        .filter(|o| o.topic == "/truth")
        .map(|o| (o.t_ns, o.json().unwrap()))
        .collect();
    let mut received = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(5);
    let mut outs = outputs.into_iter().cycle();
    while received.len() < 5 && Instant::now() < deadline {
        // Until the server has the subscription, what is published goes nowhere.
        for _ in 0..20 {
            let o = outs.next().unwrap();
            live.publish(o);
        }
        while let Some(msg) = next(&mut ws, Instant::now() + Duration::from_millis(50)) {
            if let Ws::Binary(b) = msg {
                received.push(b.to_vec());
            }
        }
    }
    assert!(received.len() >= 5, "{} messages in 5 s", received.len());
    for b in &received {
        let (sub, t, payload) = message_data(b);
        assert_eq!(sub, 42, "only the subscribed channel, with our id");
        let want = sent
            .get(&t)
            .unwrap_or_else(|| panic!("a timestamp {t} that was not published"));
        assert_eq!(payload, &want[..], "the payload is the published JSON");
    }
    assert_eq!(
        live.counts()
            .refused
            .load(std::sync::atomic::Ordering::Relaxed),
        0
    );
}

#[test]
fn a_client_that_never_reads_does_not_block_publishing() {
    let mut w = Watch::new(setup(&["A", "B", "C"]));
    let live = Live::start(0, &w.channels()).unwrap();
    // A client that subscribes to everything and then never reads again.
    let mut stalled = connect(live.port());
    let (_, advertised) = handshake(&mut stalled);
    let subs: Vec<(u32, u64)> = advertised
        .values()
        .enumerate()
        .map(|(k, c)| (k as u32, c["id"].as_u64().unwrap()))
        .collect();
    subscribe(&mut stalled, &subs);
    std::thread::sleep(Duration::from_millis(200));

    // Far more than the client's backlog and the socket buffers hold.
    let outputs = run_team(&mut w, 3, 4);
    let per_round = outputs.len() as u64;
    let rounds = 40;
    assert!(
        per_round * rounds > 20 * CLIENT_BACKLOG as u64,
        "{per_round}"
    );
    let t = Instant::now();
    let mut slowest = Duration::ZERO;
    for _ in 0..rounds {
        for o in outputs.iter().cloned() {
            let one = Instant::now();
            live.publish(o);
            slowest = slowest.max(one.elapsed());
        }
    }
    let took = t.elapsed();
    assert!(took < Duration::from_secs(5), "{took:?} to publish");
    assert!(
        slowest < Duration::from_millis(500),
        "one publish took {slowest:?}"
    );
    // Everything is accounted for: handed to the server, or dropped at the queue and counted.
    let c = live.counts();
    let deadline = Instant::now() + Duration::from_secs(5);
    let load = std::sync::atomic::Ordering::Relaxed;
    while c.published.load(load) + c.dropped.load(load) < per_round * rounds
        && Instant::now() < deadline
    {
        std::thread::sleep(Duration::from_millis(10));
    }
    assert_eq!(
        c.published.load(load) + c.dropped.load(load),
        per_round * rounds
    );

    // The server still serves another client.
    let mut fresh = connect(live.port());
    let (_, advertised) = handshake(&mut fresh);
    subscribe(
        &mut fresh,
        &[(1, advertised["/events"]["id"].as_u64().unwrap())],
    );
    let events: Vec<Output> = outputs
        .iter()
        .filter(|o| o.topic == "/events")
        .cloned()
        .collect();
    assert!(!events.is_empty());
    let deadline = Instant::now() + Duration::from_secs(5);
    let mut got = None;
    while got.is_none() && Instant::now() < deadline {
        for e in &events {
            live.publish(e.clone());
        }
        while let Some(msg) = next(&mut fresh, Instant::now() + Duration::from_millis(50)) {
            if let Ws::Binary(b) = msg {
                got = Some(message_data(&b).0);
            }
        }
    }
    assert_eq!(got, Some(1));
    // Stopping does not wait for the stalled client.
    let t = Instant::now();
    drop(live);
    assert!(
        t.elapsed() < Duration::from_secs(5),
        "{:?} to stop",
        t.elapsed()
    );
    drop(stalled);
}

#[test]
fn an_unadvertised_topic_is_refused_and_a_taken_port_is_named() {
    let w = Watch::new(setup(&["A"]));
    let live = Live::start(0, &w.channels()).unwrap();
    let stray = Output {
        t_ns: 1,
        topic: "/robot/Z/telemetry".into(),
        message: Message::Event(palanquin_record::foxglove::Log::new(
            1,
            palanquin_record::foxglove::LogLevel::Info,
            "Z",
            "x",
        )),
    };
    assert!(!live.publish(stray));
    assert_eq!(
        live.counts()
            .refused
            .load(std::sync::atomic::Ordering::Relaxed),
        1
    );

    // The protocol's old name alone is refused (the Foxglove app offers the current one; an
    // old Foxglove Studio offers only the old one).
    let e = try_connect(live.port(), "foxglove.websocket.v1").expect_err("refused");
    assert!(e.contains("400"), "{e}");

    let taken = live.port();
    let err = Live::start(taken, &w.channels())
        .err()
        .expect("the port is taken");
    assert!(matches!(err, LiveError::Bind { port, .. } if port == taken));
    assert!(
        err.to_string()
            .contains(&format!("cannot serve on 127.0.0.1:{taken}")),
        "{err}"
    );
}

fn run_info(names: &[&str]) -> RunInfo {
    RunInfo {
        scenario: "exp1".into(),
        seed: 3,
        team: names
            .iter()
            .enumerate()
            .map(|(i, n)| palanquin_record::Member {
                name: n.to_string(),
                id: (i + 1) as u16,
            })
            .collect(),
    }
}

/// The part as `palanquin run --record` writes it: the watch's outputs through the recorder.
fn write_part(names: &[&str], seconds: u64) -> (Vec<u8>, Vec<Output>) {
    let mut w = Watch::new(setup(names));
    let outputs = run_team(&mut w, names.len(), seconds);
    let mut rec = Recorder::new(Cursor::new(Vec::new()), &run_info(names)).unwrap();
    for o in &outputs {
        o.record(&mut rec).unwrap();
    }
    (rec.finish().unwrap().into_inner(), outputs)
}

#[test]
fn the_launcher_part_reads_back_with_its_channels() {
    let names = ["B", "A"];
    let (file, outputs) = write_part(&names, 2);
    let rec = Recording::from_bytes(&file).unwrap();
    assert_eq!(rec.run(), &run_info(&names));
    let mut want: BTreeMap<&str, Vec<&Output>> = BTreeMap::new();
    for o in &outputs {
        want.entry(o.topic.as_str()).or_default().push(o);
    }
    let topics: BTreeSet<&str> = rec.channels().iter().map(|c| c.topic.as_str()).collect();
    assert_eq!(
        topics,
        BTreeSet::from([
            "/truth",
            "/scene",
            "/tf",
            "/events",
            "/robot/B/telemetry",
            "/robot/A/telemetry"
        ])
    );
    assert_eq!(topics, want.keys().copied().collect());
    for c in rec.channels() {
        let msgs: Vec<_> = rec.channel(&c.topic).unwrap().collect();
        assert_eq!(msgs.len(), want[c.topic.as_str()].len(), "{}", c.topic);
        assert_eq!(c.message_encoding, "json");
        assert_eq!(c.schema_encoding, "jsonschema");
        let schema: Value = serde_json::from_slice(&c.schema).unwrap();
        assert_eq!(schema["title"], c.schema_name.as_str());
    }
    assert_eq!(
        rec.channels()
            .iter()
            .find(|c| c.topic == "/robot/A/telemetry")
            .unwrap()
            .schema_name,
        "palanquin.RobotTelemetry"
    );
    // 50 Hz truth for 2 s, the scene at 10 Hz.
    assert_eq!(want["/truth"].len(), 100);
    assert_eq!(want["/scene"].len(), 20);
    let truth: Vec<(u64, palanquin_record::Truth)> = rec.json("/truth").unwrap();
    let Message::Truth(first) = &want["/truth"][0].message else {
        panic!("not a truth");
    };
    assert_eq!((truth[0].0, &truth[0].1), (T0, first));
    let events: Vec<(u64, palanquin_record::foxglove::Log)> = rec.json("/events").unwrap();
    let texts: Vec<&str> = events.iter().map(|e| e.1.message.as_str()).collect();
    assert_eq!(texts[0], "leader B (epoch 1)");
    assert!(texts.contains(&"leader A (epoch 2)"), "{texts:?}");
    assert!(
        texts.contains(&"the team stopped (first reported by B)"),
        "{texts:?}"
    );
    let robot: Vec<(u64, Value)> = rec.json("/robot/A/telemetry").unwrap();
    assert_eq!(robot.len(), 100);
    assert_eq!(robot[0].1["desired"]["fy"], 20.0);
}

#[test]
fn the_launcher_part_on_disk_passes_the_independent_reader() {
    let names = ["A", "B", "C"];
    let (bytes, outputs) = write_part(&names, 1);
    let dir = std::env::temp_dir().join(format!("palanquin-live-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("launcher.mcap");
    // The launcher's way: Recorder::create on a path.
    let mut rec = Recorder::create(&path, &run_info(&names)).unwrap();
    for o in &outputs {
        o.record(&mut rec).unwrap();
    }
    rec.finish().unwrap();
    let file = std::fs::read(&path).unwrap();
    assert_eq!(file, bytes, "the same bytes as in memory");

    let probe = std::process::Command::new("python3")
        .args(["-c", "import mcap.reader, jsonschema"])
        .output();
    let why = match probe {
        Err(e) => Some(format!("python3: {e}")),
        Ok(o) if !o.status.success() => Some(String::from_utf8_lossy(&o.stderr).trim().to_string()),
        Ok(_) => None,
    };
    if let Some(why) = why {
        let _ = std::fs::remove_dir_all(&dir);
        palanquin_rt::capability::skip(
            palanquin_rt::capability::Capability::Other("python3 with mcap and jsonschema"),
            &why,
        );
        return;
    }
    let read = Recording::from_bytes(&file).unwrap();
    let mut channels = serde_json::Map::new();
    for c in read.channels() {
        let msgs: Vec<&Output> = outputs.iter().filter(|o| o.topic == c.topic).collect();
        let mut crc = crc32fast::Hasher::new();
        for m in read.channel(&c.topic).unwrap() {
            crc.update(m.data);
        }
        channels.insert(
            c.topic.clone(),
            serde_json::json!({
                "schema_name": c.schema_name,
                "schema_encoding": "jsonschema",
                "message_encoding": "json",
                "count": msgs.len(),
                "first_log_time": msgs.iter().map(|o| o.t_ns).min(),
                "last_log_time": msgs.iter().map(|o| o.t_ns).max(),
                "crc32": crc.finalize(),
            }),
        );
    }
    let expected = serde_json::json!({
        "profile": palanquin_record::PROFILE,
        "metadata": {
            "recording_format": palanquin_record::FORMAT_VERSION.to_string(),
            "palanquin_version": read.palanquin_version(),
            "protocol_version": read.protocol_version(),
            "scenario": "exp1",
            "seed": "3",
            "team": serde_json::to_string(&run_info(&names).team).unwrap(),
        },
        "channels": channels,
    });
    let expected_path = dir.join("expected.json");
    std::fs::write(&expected_path, expected.to_string()).unwrap();
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../record/tests/read_recording.py"
    );
    let out = std::process::Command::new("python3")
        .arg(script)
        .arg(&path)
        .arg(&expected_path)
        .output()
        .unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "the Python reader disagrees:\n{}\n{stdout}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(stdout.lines().count(), 7, "{stdout}");
    assert!(stdout.contains("/robot/C/telemetry palanquin.RobotTelemetry (jsonschema) json"));
}

/// Resolves a Foxglove message path's field part (`.a.b[2]`) in `v`.
fn resolve<'a>(v: &'a Value, path: &str) -> Option<&'a Value> {
    let mut v = v;
    for part in path.split('.').filter(|p| !p.is_empty()) {
        let (name, index) = match part.split_once('[') {
            Some((n, i)) => (n, Some(i.trim_end_matches(']').parse::<usize>().ok()?)),
            None => (part, None),
        };
        v = v.get(name)?;
        if let Some(i) = index {
            v = v.get(i)?;
        }
    }
    Some(v)
}

#[test]
fn the_layout_names_only_topics_the_recording_writes() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../docs/foxglove/palanquin-layout.json"
    );
    let layout: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap())
        .unwrap_or_else(|e| panic!("{path}: {e}"));
    let configs = layout["configById"].as_object().expect("configById");
    // Every panel of the layout tree is configured, and every configured panel is shown.
    fn leaves(v: &Value, out: &mut BTreeSet<String>) {
        match v {
            Value::String(s) => {
                out.insert(s.clone());
            }
            Value::Object(o) => {
                leaves(&o["first"], out);
                leaves(&o["second"], out);
            }
            _ => panic!("a layout node {v}"),
        }
    }
    let mut shown = BTreeSet::new();
    leaves(&layout["layout"], &mut shown);
    assert_eq!(shown, configs.keys().cloned().collect());

    // (topic, field path) of everything the layout reads.
    let mut reads: Vec<(String, String)> = Vec::new();
    for (id, c) in configs {
        let kind = id.split('!').next().unwrap();
        match kind {
            "3D" => {
                assert_eq!(c["followTf"], "world");
                for t in c["topics"].as_object().unwrap().keys() {
                    reads.push((t.clone(), String::new()));
                }
            }
            "Plot" => {
                for p in c["paths"].as_array().unwrap() {
                    let v = p["value"].as_str().unwrap();
                    let (topic, field) = v.split_at(v.find('.').expect("a field"));
                    reads.push((topic.to_string(), field.to_string()));
                }
            }
            "RosOut" => reads.push((c["topicToRender"].as_str().unwrap().into(), String::new())),
            "RawMessages" => reads.push((c["topicPath"].as_str().unwrap().into(), String::new())),
            _ => panic!("a panel {id} this test does not know"),
        }
    }
    let kinds: BTreeSet<&str> = configs
        .keys()
        .map(|k| k.split('!').next().unwrap())
        .collect();
    assert_eq!(
        kinds,
        BTreeSet::from(["3D", "Plot", "RosOut", "RawMessages"])
    );

    // The launcher's channels, with a message of each to resolve the fields in.
    let names = ["A", "B", "C"];
    let mut w = Watch::new(setup(&names));
    let mut example: BTreeMap<String, Value> = BTreeMap::new();
    for o in run_team(&mut w, 3, 1) {
        example
            .entry(o.topic.clone())
            .or_insert_with(|| serde_json::from_slice(&o.json().unwrap()).unwrap());
    }
    assert_eq!(
        example.keys().cloned().collect::<BTreeSet<_>>(),
        w.channels().into_iter().map(|c| c.topic).collect()
    );
    let mut plotted = BTreeSet::new();
    for (topic, field) in &reads {
        if let Some(msg) = example.get(topic) {
            if !field.is_empty() {
                let v =
                    resolve(msg, field).unwrap_or_else(|| panic!("{topic}{field}: no such field"));
                assert!(v.is_number(), "{topic}{field} is {v}");
            }
        } else {
            let (name, kind) =
                daemon_topic(topic).unwrap_or_else(|| panic!("{topic}: not recorded"));
            assert!(names.contains(&name), "{topic}: robot {name}");
            assert_eq!(kind, "tick", "{topic}: plots read ticks");
        }
        plotted.insert(topic.clone());
    }
    // The brief's panels: scene, arm deviation, squeeze, normals, wake latency, events.
    for t in [
        "/scene",
        "/tf",
        "/events",
        "/truth",
        "/daemon/A/tick",
        "/daemon/C/tick",
    ] {
        assert!(plotted.contains(t), "{t} is not in the layout");
    }
    let fields: BTreeSet<&str> = reads.iter().map(|(_, f)| f.as_str()).collect();
    for f in [
        ".state.arm_dev_mm",
        ".state.squeeze_n",
        ".wake_us",
        ".object.normals[2]",
    ] {
        assert!(fields.contains(f), "{f} is not plotted");
    }
}

/// `/daemon/<name>/<rx|tx|tick>` as (name, kind).
fn daemon_topic(topic: &str) -> Option<(&str, &str)> {
    let rest = topic.strip_prefix("/daemon/")?;
    let (name, kind) = rest.split_once('/')?;
    (!name.is_empty() && ["rx", "tx", "tick"].contains(&kind)).then_some((name, kind))
}
