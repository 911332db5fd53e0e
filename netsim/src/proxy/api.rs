//! The run-time control API over HTTP/JSON, in the manner of toxiproxy.
//!
//! | method and path            | does                                              |
//! |----------------------------|---------------------------------------------------|
//! | `GET /links`               | listeners with their counters                     |
//! | `GET /rules`               | every rule's configuration, in match order        |
//! | `POST /rules`              | add a rule (JSON body: a rule), 201; 409 if taken |
//! | `GET /rules/NAME`          | one rule                                          |
//! | `POST /rules/NAME`         | replace rule NAME (`PUT` also accepted)           |
//! | `DELETE /rules/NAME`       | remove it (its queued datagrams are sent at once) |
//! | `GET /stats`               | statistics of every rule, plus uptime             |
//! | `GET /rules/NAME/stats`    | statistics of one rule                            |
//!
//! Errors are `{"error": "..."}` with 400 (bad JSON or values, naming the field), 404
//! (unknown rule or path), 405 (method), 409 (name taken) or 413 (body over 1 MiB).

use super::Shared;
use super::config::RuleConfig;
use super::engine::ApiError;
use std::io::Read;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

const MAX_BODY: u64 = 1 << 20;

/// Serves requests until shutdown.
pub(crate) fn serve(server: tiny_http::Server, shared: Arc<Shared>) {
    while !shared.shutdown.load(Ordering::Relaxed) {
        let mut req = match server.recv_timeout(Duration::from_millis(100)) {
            Ok(Some(r)) => r,
            Ok(None) => continue,
            Err(e) => {
                tracing::warn!("control API: {e}");
                continue;
            }
        };
        let method = req.method().as_str().to_ascii_uppercase();
        let url = req.url().split('?').next().unwrap_or("").to_string();
        let mut body = String::new();
        let read = req.as_reader().take(MAX_BODY + 1).read_to_string(&mut body);
        let (status, json) = match read {
            Err(e) => (
                400,
                error_json(&format!("cannot read the request body: {e}")),
            ),
            Ok(n) if n as u64 > MAX_BODY => (413, error_json("request body over 1 MiB")),
            Ok(_) => match route(&shared, &method, &url, &body) {
                Ok((s, v)) => (s, v),
                Err(e) => (e.status, error_json(&e.message)),
            },
        };
        let header = tiny_http::Header::from_bytes(&b"Content-Type"[..], &b"application/json"[..])
            .unwrap_or_else(|_| unreachable!("constant header is valid"));
        let resp = tiny_http::Response::from_string(json)
            .with_status_code(status)
            .with_header(header);
        if let Err(e) = req.respond(resp) {
            tracing::debug!("control API: response not sent: {e}");
        }
    }
}

fn error_json(msg: &str) -> String {
    serde_json::json!({ "error": msg }).to_string()
}

fn to_json<T: serde::Serialize>(v: &T) -> String {
    serde_json::to_string_pretty(v).unwrap_or_else(|e| error_json(&e.to_string()))
}

fn parse_rule(body: &str) -> Result<RuleConfig, ApiError> {
    serde_json::from_str(body).map_err(|e| ApiError {
        status: 400,
        message: format!("rule JSON: {e}"),
    })
}

fn route(shared: &Shared, method: &str, url: &str, body: &str) -> Result<(u16, String), ApiError> {
    let parts: Vec<&str> = url
        .trim_matches('/')
        .split('/')
        .filter(|p| !p.is_empty())
        .collect();
    let not_allowed = || ApiError {
        status: 405,
        message: format!("{method} is not allowed on {url}"),
    };
    let now = shared.clock.now_ns();
    match parts.as_slice() {
        ["links"] if method == "GET" => Ok((200, to_json(&shared.lock().links()))),
        ["rules"] => match method {
            "GET" => Ok((200, to_json(&shared.lock().rules()))),
            "POST" => {
                let rule = parse_rule(body)?;
                shared.lock().add(rule.clone(), now)?;
                Ok((201, to_json(&rule)))
            }
            _ => Err(not_allowed()),
        },
        ["rules", name] => match method {
            "GET" => Ok((200, to_json(&shared.lock().rule(name)?))),
            "POST" | "PUT" | "PATCH" => {
                let rule = parse_rule(body)?;
                let flushed = shared.lock().update(name, rule.clone(), now)?;
                shared.send_flushed(flushed);
                Ok((200, to_json(&rule)))
            }
            "DELETE" => {
                let flushed = shared.lock().remove(name)?;
                shared.send_flushed(flushed);
                Ok((204, String::new()))
            }
            _ => Err(not_allowed()),
        },
        ["rules", name, "stats"] if method == "GET" => {
            Ok((200, to_json(&shared.lock().stats_of(name)?)))
        }
        ["stats"] if method == "GET" => {
            let g = shared.lock();
            let v = serde_json::json!({
                "uptime_s": now as f64 / 1e9,
                "links": g.links(),
                "rules": g.stats(),
            });
            Ok((200, to_json(&v)))
        }
        ["links"] | ["stats"] | ["rules", _, "stats"] => Err(not_allowed()),
        _ => Err(ApiError {
            status: 404,
            message: format!("no such path `{url}`"),
        }),
    }
}
