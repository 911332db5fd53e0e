//! Benchmarks of the netsim proxy on loopback, printed as Markdown tables:
//! 1. added latency with no impairment (round trips, p50/p99) against a direct send in the
//!    same run, both through the unmatched fast path and through a pass-through rule;
//! 2. forwarding rate (closed loop with a window of datagrams in flight);
//! 3. delay accuracy: configured delay against measured one-way delay, with and without
//!    the release thread's final spin.
//!
//! Run: `cargo run --release -p palanquin-netsim --example bench_proxy [-- --quick]`
//! (`--accuracy-only`, `--spins 0,30,100`, `--delays 0.2,1,5` select the accuracy rows).
//! Only loopback addresses are used; every loop is bounded in count and time.

use palanquin_netsim::proxy::config::ProxyConfig;
use palanquin_netsim::proxy::{Proxy, StartOptions};
use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

fn echo_server(stop: Arc<AtomicBool>) -> SocketAddr {
    let s = UdpSocket::bind("127.0.0.1:0").unwrap();
    s.set_read_timeout(Some(Duration::from_millis(50))).unwrap();
    let addr = s.local_addr().unwrap();
    std::thread::spawn(move || {
        let mut buf = [0u8; 2048];
        while !stop.load(Ordering::Relaxed) {
            if let Ok((n, from)) = s.recv_from(&mut buf) {
                let _ = s.send_to(&buf[..n], from);
            }
        }
    });
    addr
}

fn start_proxy(target: SocketAddr, spin_us: u64, rule: &str) -> Proxy {
    let text = format!(
        "seed = 1\nspin_us = {spin_us}\n[[links]]\nname = \"l\"\nlisten = \"127.0.0.1:0\"\n\
         target = \"{target}\"\n{rule}"
    );
    let cfg = ProxyConfig::from_toml_str(&text, "bench").unwrap();
    let p = Proxy::start(cfg, StartOptions::default()).unwrap();
    for w in &p.warnings {
        eprintln!("warning: {w}");
    }
    p
}

fn pct(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

fn rtt_us(c: &UdpSocket, to: SocketAddr, n: usize, out: &mut Vec<f64>) {
    let mut buf = [0u8; 2048];
    let payload = [7u8; 64];
    for _ in 0..n {
        let t0 = Instant::now();
        c.send_to(&payload, to).unwrap();
        if c.recv_from(&mut buf).is_ok() {
            out.push(t0.elapsed().as_secs_f64() * 1e6);
        }
    }
}

fn latency(echo: SocketAddr, rounds: usize) {
    let bare = start_proxy(echo, 100, "");
    let rule = start_proxy(
        echo,
        100,
        "[[rules]]\nname = \"pass\"\nlink = \"l\"\n[rules.impairment]\n",
    );
    let c = UdpSocket::bind("127.0.0.1:0").unwrap();
    c.set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    let (mut d, mut b, mut r) = (Vec::new(), Vec::new(), Vec::new());
    // Interleaved blocks so that machine load affects all three alike.
    for _ in 0..rounds {
        rtt_us(&c, echo, 500, &mut d);
        rtt_us(&c, bare.link_addr("l").unwrap(), 500, &mut b);
        rtt_us(&c, rule.link_addr("l").unwrap(), 500, &mut r);
    }
    for v in [&mut d, &mut b, &mut r] {
        v.sort_by(f64::total_cmp);
    }
    println!(
        "\n### Added latency, no impairment ({} round trips each, 64 B)\n",
        d.len()
    );
    println!("| path | RTT p50 (us) | RTT p99 (us) | added p50 (us) | added p99 (us) |");
    println!("|---|---|---|---|---|");
    let row = |name: &str, v: &[f64]| {
        println!(
            "| {name} | {:.1} | {:.1} | {:.1} | {:.1} |",
            pct(v, 0.5),
            pct(v, 0.99),
            pct(v, 0.5) - pct(&d, 0.5),
            pct(v, 0.99) - pct(&d, 0.99)
        );
    };
    row("direct", &d);
    row("proxy, no rule (both ways)", &b);
    row("proxy, pass-through rule (both ways)", &r);
}

fn throughput(echo: SocketAddr, secs: f64) {
    println!("\n### Forwarding rate (closed loop, 64 B, window 32, {secs} s)\n");
    println!("| path | round trips/s | datagrams forwarded/s |");
    println!("|---|---|---|");
    let run = |to: SocketAddr| {
        let c = UdpSocket::bind("127.0.0.1:0").unwrap();
        c.set_read_timeout(Some(Duration::from_millis(20))).unwrap();
        let payload = [1u8; 64];
        for _ in 0..32 {
            c.send_to(&payload, to).unwrap();
        }
        let mut buf = [0u8; 2048];
        let t0 = Instant::now();
        let mut n = 0u64;
        while t0.elapsed().as_secs_f64() < secs {
            if c.recv_from(&mut buf).is_ok() {
                n += 1;
            }
            // One reply (or a timeout after a loss) frees a slot in the window.
            c.send_to(&payload, to).unwrap();
        }
        n as f64 / t0.elapsed().as_secs_f64()
    };
    let direct = run(echo);
    println!("| direct | {direct:.0} | {:.0} |", direct * 2.0);
    let p = start_proxy(
        echo,
        100,
        "[[rules]]\nname = \"pass\"\nlink = \"l\"\n[rules.impairment]\n",
    );
    let via = run(p.link_addr("l").unwrap());
    println!(
        "| proxy, pass-through rule | {via:.0} | {:.0} (through the proxy) |",
        via * 2.0
    );
}

fn one_way(to: SocketAddr, sink: &UdpSocket, n: usize) -> Vec<f64> {
    let c = UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut buf = [0u8; 2048];
    let mut out = Vec::with_capacity(n);
    let base = Instant::now();
    sink.set_read_timeout(Some(Duration::from_millis(500)))
        .unwrap();
    let (tx_done, rx_done) = std::sync::mpsc::channel();
    let sink = sink.try_clone().unwrap();
    let recv = std::thread::spawn(move || {
        let mut got = Vec::new();
        while let Ok((len, _)) = sink.recv_from(&mut buf) {
            if len >= 8 {
                let sent_ns = u64::from_le_bytes(buf[..8].try_into().unwrap());
                got.push(base.elapsed().as_nanos() as u64 - sent_ns);
            }
            if rx_done.try_recv().is_ok() && got.len() >= n {
                break;
            }
        }
        got
    });
    for _ in 0..n {
        let t = base.elapsed().as_nanos() as u64;
        c.send_to(&t.to_le_bytes(), to).unwrap();
        std::thread::sleep(Duration::from_micros(700));
    }
    let _ = tx_done.send(());
    for ns in recv.join().unwrap() {
        out.push(ns as f64 / 1e3);
    }
    out.sort_by(f64::total_cmp);
    out
}

fn accuracy(n: usize, delays: &[f64], spins: &[u64]) {
    let sink = UdpSocket::bind("127.0.0.1:0").unwrap();
    let target = sink.local_addr().unwrap();
    let direct = one_way(target, &sink, n);
    println!("\n### Delay accuracy ({n} datagrams per row, one way, ~1.4 kHz)\n");
    println!(
        "Direct one-way loopback: p50 {:.1} us, p99 {:.1} us.\n",
        pct(&direct, 0.5),
        pct(&direct, 0.99)
    );
    println!(
        "| configured (ms) | spin (us) | measured p50 (ms) | error p50 (us) | error p99 (us) | \
         error max (us) | proxy lateness p99 (us) |"
    );
    println!("|---|---|---|---|---|---|---|");
    for &delay_ms in delays {
        for &spin in spins {
            let rule = format!(
                "[[rules]]\nname = \"d\"\nlink = \"l\"\ndirection = \"upstream\"\n\
                 [rules.impairment]\ndelay = {{ time_ms = {delay_ms} }}\n"
            );
            let p = start_proxy(target, spin, &rule);
            let m = one_way(p.link_addr("l").unwrap(), &sink, n);
            let err: Vec<f64> = m.iter().map(|v| v - delay_ms * 1e3).collect();
            let late = p.stats()[0]
                .upstream
                .as_ref()
                .map_or(f64::NAN, |u| u.lateness.p99_us);
            println!(
                "| {delay_ms} | {spin} | {:.3} | {:.1} | {:.1} | {:.1} | {late:.1} |",
                pct(&m, 0.5) / 1e3,
                pct(&err, 0.5),
                pct(&err, 0.99),
                err.last().copied().unwrap_or(f64::NAN)
            );
            p.shutdown();
        }
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let quick = args.iter().any(|a| a == "--quick");
    // `--spins 0,30,100` and `--delays 0.2,1,5` choose the accuracy rows.
    let list = |flag: &str| {
        args.iter()
            .position(|a| a == flag)
            .and_then(|i| args.get(i + 1))
            .map(|v| {
                v.split(',')
                    .map(|x| x.trim().to_string())
                    .collect::<Vec<_>>()
            })
    };
    let spins: Vec<u64> = list("--spins")
        .map(|v| {
            v.iter()
                .map(|x| x.parse().expect("--spins takes microseconds"))
                .collect()
        })
        .unwrap_or_else(|| vec![0, 100]);
    let delays: Vec<f64> = list("--delays")
        .map(|v| {
            v.iter()
                .map(|x| x.parse().expect("--delays takes milliseconds"))
                .collect()
        })
        .unwrap_or_else(|| vec![0.2, 1.0, 5.0]);
    let only_accuracy = args.iter().any(|a| a == "--accuracy-only");
    let stop = Arc::new(AtomicBool::new(false));
    let echo = echo_server(stop.clone());
    println!(
        "## netsim proxy benchmarks (loopback, {} cores)",
        std::thread::available_parallelism().map_or(0, |n| n.get())
    );
    if !only_accuracy {
        latency(echo, if quick { 2 } else { 10 });
        throughput(echo, if quick { 0.5 } else { 2.0 });
    }
    accuracy(if quick { 300 } else { 2000 }, &delays, &spins);
    stop.store(true, Ordering::Relaxed);
}
