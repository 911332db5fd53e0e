//! The shipped example configurations and every TOML block of README.md parse and validate,
//! so the documentation cannot drift from the code.

use palanquin_netsim::config::{DirectionConfig, Impairment, NetworkConfig};
use palanquin_netsim::proxy::config::{ProxyConfig, RuleConfig};
use std::path::Path;

fn parses_as_something(text: &str, origin: &str) -> Result<&'static str, String> {
    let mut errors = Vec::new();
    if text.contains("[[links]]") || text.contains("control =") {
        match ProxyConfig::from_toml_str(text, origin) {
            Ok(_) => return Ok("proxy"),
            Err(e) => errors.push(e),
        }
    }
    if text.contains("[network]") || text.contains("[[network.links]]") {
        match NetworkConfig::from_toml_str(text) {
            Ok(_) => return Ok("network"),
            Err(e) => errors.push(e),
        }
    }
    match toml::from_str::<RuleConfig>(text) {
        Ok(r) => match r.validate("rule") {
            Ok(_) => return Ok("rule"),
            Err(e) => errors.push(e.to_string()),
        },
        Err(e) => errors.push(e.to_string()),
    }
    match toml::from_str::<DirectionConfig>(text) {
        Ok(d) if d.validate("direction").is_ok() => return Ok("direction"),
        Ok(d) => errors.push(d.validate("direction").unwrap_err().to_string()),
        Err(e) => errors.push(e.to_string()),
    }
    match toml::from_str::<Impairment>(text) {
        Ok(i) if i.validate("impairment").is_ok() => return Ok("impairment"),
        Ok(i) => errors.push(i.validate("impairment").unwrap_err().to_string()),
        Err(e) => errors.push(e.to_string()),
    }
    Err(format!(
        "{origin} parses as nothing:\n{}",
        errors.join("\n---\n")
    ))
}

#[test]
fn example_configs_are_valid() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/configs");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_some_and(|e| e == "toml") {
            let text = std::fs::read_to_string(&p).unwrap();
            parses_as_something(&text, &p.display().to_string()).unwrap();
            n += 1;
        }
    }
    assert!(n >= 4, "expected the shipped examples, found {n}");
}

#[test]
fn readme_toml_blocks_are_valid() {
    let readme =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md")).unwrap();
    let mut blocks = 0;
    let mut rest = readme.as_str();
    while let Some(start) = rest.find("```toml\n") {
        let body = &rest[start + 8..];
        let end = body.find("```").expect("unterminated toml block");
        let line = readme[..readme.len() - rest.len() + start].lines().count() + 1;
        parses_as_something(&body[..end], &format!("README.md block at line {line}")).unwrap();
        blocks += 1;
        rest = &body[end + 3..];
    }
    assert!(blocks >= 5, "README has only {blocks} toml blocks");
}
