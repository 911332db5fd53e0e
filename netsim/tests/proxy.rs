//! Socket-level tests through the real proxy on 127.0.0.1, with bounded packet counts,
//! read timeouts on every receive, and bounds loose enough for a loaded 2-core machine.

use palanquin_netsim::proxy::config::ProxyConfig;
use palanquin_netsim::proxy::{Proxy, StartOptions, client};
use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// A UDP echo server on loopback that stops when dropped.
struct Echo {
    addr: SocketAddr,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Echo {
    fn start() -> Self {
        let s = UdpSocket::bind("127.0.0.1:0").unwrap();
        s.set_read_timeout(Some(Duration::from_millis(50))).unwrap();
        let addr = s.local_addr().unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let st = stop.clone();
        let thread = std::thread::spawn(move || {
            let mut buf = [0u8; 2048];
            while !st.load(Ordering::Relaxed) {
                if let Ok((n, from)) = s.recv_from(&mut buf) {
                    let _ = s.send_to(&buf[..n], from);
                }
            }
        });
        Echo {
            addr,
            stop,
            thread: Some(thread),
        }
    }
}

impl Drop for Echo {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// A receiver that drains its socket on its own thread (so the kernel buffer never
/// overflows) until it has been silent for `quiet`.
struct Sink {
    addr: SocketAddr,
    thread: JoinHandle<Vec<Vec<u8>>>,
}

impl Sink {
    fn start(quiet: Duration) -> Self {
        let s = UdpSocket::bind("127.0.0.1:0").unwrap();
        s.set_read_timeout(Some(quiet)).unwrap();
        let addr = s.local_addr().unwrap();
        let thread = std::thread::spawn(move || {
            let mut out = Vec::new();
            let mut buf = [0u8; 2048];
            // Bounded: at most 100 000 datagrams, and it ends at the first silence.
            while out.len() < 100_000 {
                match s.recv_from(&mut buf) {
                    Ok((n, _)) => out.push(buf[..n].to_vec()),
                    Err(_) => break,
                }
            }
            out
        });
        Sink { addr, thread }
    }

    fn join(self) -> Vec<Vec<u8>> {
        self.thread.join().unwrap()
    }
}

fn proxy(target: SocketAddr, rules: &str, control: bool) -> Proxy {
    let control = if control {
        "control = \"127.0.0.1:0\"\n"
    } else {
        ""
    };
    let text = format!(
        "seed = 5\n{control}[[links]]\nname = \"bus\"\nlisten = \"127.0.0.1:0\"\ntarget = \"{target}\"\n{rules}"
    );
    let cfg = ProxyConfig::from_toml_str(&text, "test.toml").unwrap();
    Proxy::start(cfg, StartOptions::default()).unwrap()
}

fn client_socket() -> UdpSocket {
    let c = UdpSocket::bind("127.0.0.1:0").unwrap();
    c.set_read_timeout(Some(Duration::from_millis(500)))
        .unwrap();
    c
}

/// Receives until `want` datagrams arrived or the socket stays silent for its timeout.
fn collect(c: &UdpSocket, want: usize) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    let mut buf = [0u8; 2048];
    while out.len() < want {
        match c.recv_from(&mut buf) {
            Ok((n, _)) => out.push(buf[..n].to_vec()),
            Err(_) => break,
        }
    }
    out
}

/// Sends `n` numbered datagrams in bursts of 5 with a short pause (no socket overflow).
fn send_numbered(c: &UdpSocket, to: SocketAddr, n: u32, len: usize) {
    for i in 0..n {
        let mut p = vec![0xA5u8; len];
        p[..4].copy_from_slice(&i.to_le_bytes());
        c.send_to(&p, to).unwrap();
        if i % 5 == 4 {
            std::thread::sleep(Duration::from_millis(1));
        }
    }
}

#[test]
fn passes_traffic_both_ways_unchanged_without_rules() {
    let echo = Echo::start();
    let p = proxy(echo.addr, "", false);
    let c = client_socket();
    let to = p.link_addr("bus").unwrap();
    send_numbered(&c, to, 100, 100);
    let got = collect(&c, 100);
    assert_eq!(
        got.len(),
        100,
        "loopback through an idle proxy loses nothing"
    );
    let mut ids: Vec<u32> = got
        .iter()
        .map(|g| u32::from_le_bytes(g[..4].try_into().unwrap()))
        .collect();
    ids.sort_unstable();
    assert_eq!(ids, (0..100).collect::<Vec<_>>());
    assert!(
        got.iter()
            .all(|g| g.len() == 100 && g[4..].iter().all(|b| *b == 0xA5))
    );
    p.shutdown();
}

#[test]
fn delay_is_never_early_and_bounded_late() {
    let echo = Echo::start();
    let rules = "[[rules]]\nname = \"slow\"\nlink = \"bus\"\ndirection = \"upstream\"\n\
                 [rules.impairment]\ndelay = { time_ms = 20.0 }\n";
    let p = proxy(echo.addr, rules, false);
    let c = client_socket();
    let to = p.link_addr("bus").unwrap();
    let mut rtts = Vec::new();
    for i in 0..30u32 {
        let t0 = Instant::now();
        c.send_to(&i.to_le_bytes(), to).unwrap();
        let got = collect(&c, 1);
        assert_eq!(got.len(), 1, "reply {i} missing");
        rtts.push(t0.elapsed());
    }
    assert!(
        rtts.iter().all(|r| *r >= Duration::from_millis(20)),
        "released early: {rtts:?}"
    );
    rtts.sort();
    assert!(
        rtts[rtts.len() / 2] < Duration::from_millis(200),
        "median RTT {:?}",
        rtts[rtts.len() / 2]
    );
    let s = &p.stats()[0];
    let up = s.upstream.as_ref().unwrap();
    assert_eq!(up.sent, 30);
    assert!(s.downstream.is_none());
}

#[test]
fn loss_rate_matches_and_accounts_for_every_datagram() {
    let sink = Sink::start(Duration::from_millis(1500));
    let rules = "[[rules]]\nname = \"lossy\"\nlink = \"bus\"\n\
                 [rules.impairment]\nloss = { model = \"random\", p = 0.3 }\nduplicate = { p = 0.1 }\n";
    let p = proxy(sink.addr, rules, false);
    let c = client_socket();
    let n = 2_000u32;
    send_numbered(&c, p.link_addr("bus").unwrap(), n, 64);
    let got = sink.join();
    let s = p.stats();
    let up = s[0].upstream.as_ref().unwrap();
    assert_eq!(up.model.packets_in, u64::from(n));
    // Every copy the proxy sent arrived, up to what a starved receiver thread on a loaded
    // machine can lose in its socket buffer.
    let (got_n, sent) = (got.len() as f64, up.sent as f64);
    assert!(
        got_n <= sent && got_n >= 0.95 * sent,
        "{got_n} of {sent} copies arrived"
    );
    assert_eq!(up.model.copies_out, up.sent);
    let loss = up.model.dropped as f64 / f64::from(n);
    // netem order: a lost duplicated packet still delivers one copy: drop rate L (1 - d).
    let expected = 0.3 * 0.9;
    let sd = (expected * (1.0 - expected) / f64::from(n)).sqrt();
    assert!(
        (loss - expected).abs() < 5.0 * sd,
        "loss {loss} vs {expected}"
    );
}

#[test]
fn duplicate_and_corrupt_on_the_wire() {
    let sink = Sink::start(Duration::from_millis(1000));
    let rules = "[[rules]]\nname = \"bad\"\nlink = \"bus\"\n\
                 [rules.impairment]\nduplicate = { p = 1.0 }\ncorrupt = { p = 1.0 }\n";
    let p = proxy(sink.addr, rules, false);
    let c = client_socket();
    let to = p.link_addr("bus").unwrap();
    // Payload: id, !id, then 0xA5 bytes; any single flipped bit breaks exactly one relation.
    for i in 0..50u8 {
        let mut d = vec![0xA5u8; 32];
        d[0] = i;
        d[1] = !i;
        c.send_to(&d, to).unwrap();
    }
    let got = sink.join();
    assert_eq!(got.len(), 100, "each datagram arrives twice");
    let bits = |g: &Vec<u8>| {
        (g[0] ^ !g[1]).count_ones() + g[2..].iter().map(|b| (b ^ 0xA5).count_ones()).sum::<u32>()
    };
    let flipped = got.iter().filter(|g| bits(g) == 1).count();
    let clean = got.iter().filter(|g| bits(g) == 0).count();
    assert_eq!(
        (flipped, clean),
        (50, 50),
        "originals corrupted by one bit, duplicates clean"
    );
}

#[test]
fn control_api_partition_added_and_removed_at_run_time() {
    let sink = UdpSocket::bind("127.0.0.1:0").unwrap();
    sink.set_read_timeout(Some(Duration::from_millis(300)))
        .unwrap();
    let p = proxy(sink.local_addr().unwrap(), "", true);
    let api = p.control_addr().unwrap();
    let to = p.link_addr("bus").unwrap();
    let c = client_socket();
    let rule = r#"{"name":"cut","link":"bus","direction":"upstream",
                   "timeline":[{"at_s":0.0,"duration_s":30.0,"partition":true}]}"#;
    let (status, body) = client::request(api, "POST", "/rules", Some(rule)).unwrap();
    assert_eq!(status, 201, "{body}");
    send_numbered(&c, to, 20, 16);
    assert!(
        collect(&sink, 1).is_empty(),
        "the partition let a datagram through"
    );
    let (status, body) = client::request(api, "GET", "/rules/cut/stats", None).unwrap();
    assert_eq!(status, 200);
    let v: serde_json::Value = serde_json::from_str(&body).unwrap();
    assert_eq!(v["upstream"]["dropped_partition"], 20, "{body}");
    let (status, _) = client::request(api, "DELETE", "/rules/cut", None).unwrap();
    assert_eq!(status, 204);
    send_numbered(&c, to, 20, 16);
    assert_eq!(collect(&sink, 20).len(), 20);

    // Errors name what is wrong.
    let (s, b) = client::request(
        api,
        "POST",
        "/rules",
        Some(r#"{"name":"x","link":"bus","impairment":{"loss":{"model":"random","p":7}}}"#),
    )
    .unwrap();
    assert_eq!(s, 400);
    assert!(b.contains("rule.impairment.loss.p"), "{b}");
    let (s, b) = client::request(
        api,
        "POST",
        "/rules",
        Some(r#"{"name":"x","link":"bus","colour":1}"#),
    )
    .unwrap();
    assert_eq!(s, 400);
    assert!(b.contains("colour"), "{b}");
    let (s, _) = client::request(api, "DELETE", "/rules/nope", None).unwrap();
    assert_eq!(s, 404);
    let (s, _) = client::request(api, "PUT", "/stats", None).unwrap();
    assert_eq!(s, 405);
    let (s, _) = client::request(api, "GET", "/nothing", None).unwrap();
    assert_eq!(s, 404);
}

#[test]
fn rules_match_on_client_port() {
    let sink = UdpSocket::bind("127.0.0.1:0").unwrap();
    sink.set_read_timeout(Some(Duration::from_millis(300)))
        .unwrap();
    let c1 = client_socket();
    let c2 = client_socket();
    let port = c1.local_addr().unwrap().port();
    let rules = format!(
        "[[rules]]\nname = \"drop-one\"\nlink = \"bus\"\nsrc = \"127.0.0.1:{port}\"\n\
         [rules.impairment]\nloss = {{ model = \"random\", p = 1.0 }}\n"
    );
    let p = proxy(sink.local_addr().unwrap(), &rules, false);
    let to = p.link_addr("bus").unwrap();
    send_numbered(&c1, to, 10, 8);
    send_numbered(&c2, to, 10, 8);
    assert_eq!(
        collect(&sink, 20).len(),
        10,
        "only the other client's datagrams pass"
    );
}

#[test]
fn start_errors_name_the_cause() {
    let taken = UdpSocket::bind("127.0.0.1:0").unwrap();
    let text = format!(
        "seed = 1\n[[links]]\nname = \"bus\"\nlisten = \"{}\"\ntarget = \"127.0.0.1:9\"\n",
        taken.local_addr().unwrap()
    );
    let cfg = ProxyConfig::from_toml_str(&text, "t.toml").unwrap();
    let e = format!(
        "{:#}",
        Proxy::start(cfg, StartOptions::default()).err().unwrap()
    );
    assert!(e.contains("link `bus`: bind"), "{e}");
    let tcp = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let text = format!("seed = 1\ncontrol = \"{}\"\n", tcp.local_addr().unwrap());
    let cfg = ProxyConfig::from_toml_str(&text, "t.toml").unwrap();
    let e = format!(
        "{:#}",
        Proxy::start(cfg, StartOptions::default()).err().unwrap()
    );
    assert!(e.contains("control API: cannot listen"), "{e}");
}

#[test]
fn directions_are_impaired_separately_and_idle_sessions_close() {
    let echo = Echo::start();
    let text = format!(
        "seed = 9\nsession_idle_s = 0.2\n[[links]]\nname = \"bus\"\nlisten = \"127.0.0.1:0\"\n\
         target = \"{}\"\n[[rules]]\nname = \"no-replies\"\nlink = \"bus\"\ndirection = \"downstream\"\n\
         [rules.impairment]\nloss = {{ model = \"random\", p = 1.0 }}\n",
        echo.addr
    );
    let p = Proxy::start(
        ProxyConfig::from_toml_str(&text, "t.toml").unwrap(),
        StartOptions::default(),
    )
    .unwrap();
    let c = client_socket();
    send_numbered(&c, p.link_addr("bus").unwrap(), 10, 8);
    assert!(collect(&c, 1).is_empty(), "replies must all be lost");
    let s = &p.stats()[0];
    assert!(s.upstream.is_none());
    let down = s.downstream.as_ref().unwrap();
    // The echo answered every request: the requests went through untouched.
    assert_eq!((down.model.packets_in, down.model.dropped_loss), (10, 10));
    // The session closes after 0.2 s idle; the sweep runs every 0.5 s. Bounded wait.
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let body = serde_json::to_string(&p.links()).unwrap();
        if body.contains("\"sessions\":0") {
            break;
        }
        assert!(Instant::now() < deadline, "session never closed: {body}");
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[test]
fn works_over_ipv6_loopback() {
    let echo = match UdpSocket::bind("[::1]:0") {
        Ok(s) => s,
        Err(e) => {
            palanquin_rt::capability::skip(
                palanquin_rt::capability::Capability::Ipv6Loopback,
                format!("cannot bind [::1]:0: {e}"),
            );
            return;
        }
    };
    echo.set_read_timeout(Some(Duration::from_millis(500)))
        .unwrap();
    let text = format!(
        "seed = 1\n[[links]]\nname = \"v6\"\nlisten = \"[::1]:0\"\ntarget = \"{}\"\n\
         [[rules]]\nname = \"d\"\nlink = \"v6\"\nsrc = \"[::1]:*\"\n[rules.impairment]\ndelay = {{ time_ms = 2.0 }}\n",
        echo.local_addr().unwrap()
    );
    let p = Proxy::start(
        ProxyConfig::from_toml_str(&text, "t.toml").unwrap(),
        StartOptions::default(),
    )
    .unwrap();
    let c = UdpSocket::bind("[::1]:0").unwrap();
    c.set_read_timeout(Some(Duration::from_millis(500)))
        .unwrap();
    c.send_to(b"hello6", p.link_addr("v6").unwrap()).unwrap();
    let mut buf = [0u8; 64];
    let (n, from) = echo.recv_from(&mut buf).unwrap();
    assert_eq!(&buf[..n], b"hello6");
    assert!(from.ip().is_loopback() && from.is_ipv6());
    echo.send_to(b"back", from).unwrap();
    let (n, _) = c.recv_from(&mut buf).unwrap();
    assert_eq!(&buf[..n], b"back");
    assert_eq!(p.stats()[0].upstream.as_ref().unwrap().sent, 1);
}
