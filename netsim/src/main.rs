//! `netsim`: the UDP impairment proxy daemon and its control client.
//!
//! - `netsim run CONFIG.toml [--rt]`: run the proxy until Ctrl-C / SIGTERM.
//! - `netsim check CONFIG.toml`: validate a configuration and print what it would do.
//! - `netsim table FILE.dist`: turn a netem distribution table into a `custom` table.
//! - `netsim ctl [--api ADDR] list|links|get|add|update|remove|stats ...`: drive a running
//!   proxy's HTTP/JSON control API.

use anyhow::{Context, bail};
use clap::{Parser, Subcommand};
use palanquin_netsim::proxy::config::{ProxyConfig, RuleConfig};
use palanquin_netsim::proxy::{Proxy, StartOptions, client};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};

#[derive(Parser)]
#[command(
    name = "netsim",
    version,
    about = "UDP impairment proxy with netem semantics"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run the proxy.
    Run {
        /// TOML configuration (links, rules, seed, control address).
        config: PathBuf,
        /// Ask for SCHED_FIFO on the release thread (needs privileges; refused = warning).
        #[arg(long)]
        rt: bool,
    },
    /// Validate a configuration file.
    Check {
        /// TOML configuration.
        config: PathBuf,
    },
    /// Convert an iproute2 netem distribution table (a `.dist` file) into a `table = [...]`
    /// line for `distribution = "custom"`.
    Table {
        /// The `.dist` file (integers scaled by 8192, `#` comments).
        file: PathBuf,
    },
    /// Talk to a running proxy's control API.
    Ctl {
        /// Control API address.
        #[arg(long, default_value = "127.0.0.1:8474")]
        api: SocketAddr,
        #[command(subcommand)]
        op: CtlOp,
    },
}

#[derive(Subcommand)]
enum CtlOp {
    /// List rules.
    List,
    /// List links and their counters.
    Links,
    /// Show one rule.
    Get {
        /// Rule name.
        name: String,
    },
    /// Add a rule: inline JSON, or a path to a .json or .toml file holding one rule.
    Add {
        /// Rule (JSON text or file).
        rule: String,
    },
    /// Replace a rule.
    Update {
        /// Rule name.
        name: String,
        /// New rule (JSON text or file).
        rule: String,
    },
    /// Remove a rule.
    Remove {
        /// Rule name.
        name: String,
    },
    /// Show statistics (of every rule, or of one).
    Stats {
        /// Rule name.
        name: Option<String>,
    },
}

fn read_rule(arg: &str) -> anyhow::Result<String> {
    if arg.trim_start().starts_with('{') {
        let r: RuleConfig = serde_json::from_str(arg).context("rule JSON")?;
        return Ok(serde_json::to_string(&r)?);
    }
    let path = Path::new(arg);
    let text = std::fs::read_to_string(path).with_context(|| format!("{arg}: cannot read"))?;
    let rule: RuleConfig = if path.extension().is_some_and(|e| e == "toml") {
        toml::from_str(&text).map_err(|e| anyhow::anyhow!("{arg}: {e}"))?
    } else {
        serde_json::from_str(&text).map_err(|e| anyhow::anyhow!("{arg}: {e}"))?
    };
    Ok(serde_json::to_string(&rule)?)
}

fn ctl(api: SocketAddr, op: CtlOp) -> anyhow::Result<()> {
    let (method, path, body) = match op {
        CtlOp::List => ("GET", "/rules".to_string(), None),
        CtlOp::Links => ("GET", "/links".to_string(), None),
        CtlOp::Get { name } => ("GET", format!("/rules/{name}"), None),
        CtlOp::Add { rule } => ("POST", "/rules".to_string(), Some(read_rule(&rule)?)),
        CtlOp::Update { name, rule } => ("POST", format!("/rules/{name}"), Some(read_rule(&rule)?)),
        CtlOp::Remove { name } => ("DELETE", format!("/rules/{name}"), None),
        CtlOp::Stats { name: None } => ("GET", "/stats".to_string(), None),
        CtlOp::Stats { name: Some(n) } => ("GET", format!("/rules/{n}/stats"), None),
    };
    let (status, text) =
        client::request(api, method, &path, body.as_deref()).map_err(anyhow::Error::msg)?;
    if (200..300).contains(&status) {
        if !text.is_empty() {
            println!("{text}");
        }
        Ok(())
    } else {
        let msg = serde_json::from_str::<serde_json::Value>(&text)
            .ok()
            .and_then(|v| v.get("error").and_then(|e| e.as_str()).map(String::from))
            .unwrap_or(text);
        bail!("{method} {path}: HTTP {status}: {msg}")
    }
}

fn run(config: &Path, rt: bool) -> anyhow::Result<()> {
    let cfg = ProxyConfig::load(config).map_err(anyhow::Error::msg)?;
    let names: Vec<String> = cfg.links.iter().map(|l| l.name.clone()).collect();
    let targets: Vec<SocketAddr> = cfg.links.iter().map(|l| l.target).collect();
    let proxy = Proxy::start(cfg, StartOptions { realtime: rt })?;
    for w in &proxy.warnings {
        eprintln!("netsim: warning: {w}");
    }
    for (n, t) in names.iter().zip(&targets) {
        if let Some(a) = proxy.link_addr(n) {
            println!("netsim: link {n}: {a} -> {t}");
        }
    }
    if let Some(a) = proxy.control_addr() {
        println!("netsim: control API on http://{a}");
    }
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    rt.block_on(async {
        let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())?;
        tokio::select! {
            r = tokio::signal::ctrl_c() => r,
            _ = term.recv() => Ok(()),
        }
    })?;
    println!("netsim: shutting down");
    proxy.shutdown();
    Ok(())
}

fn main() -> std::process::ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_env("NETSIM_LOG"))
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let result = match cli.cmd {
        Cmd::Run { config, rt } => run(&config, rt),
        Cmd::Check { config } => ProxyConfig::load(&config)
            .map_err(anyhow::Error::msg)
            .map(|c| {
                println!(
                    "{}: ok: {} link(s), {} rule(s), seed {}",
                    config.display(),
                    c.links.len(),
                    c.rules.len(),
                    c.seed
                );
            }),
        Cmd::Table { file } => std::fs::read_to_string(&file)
            .map_err(|e| anyhow::anyhow!("{}: cannot read: {e}", file.display()))
            .and_then(|text| {
                palanquin_netsim::dist::parse_netem_dist(&text)
                    .map_err(|e| anyhow::anyhow!("{}: {e}", file.display()))
            })
            .map(|values| {
                let list: Vec<String> = values.iter().map(|v| format!("{v}")).collect();
                println!("table = [{}]", list.join(", "));
            }),
        Cmd::Ctl { api, op } => ctl(api, op),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("netsim: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
