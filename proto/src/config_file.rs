//! Configuration files (every daemon's and the scenarios): one TOML loader. Its errors name the
//! file and what is wrong (toml's message carries the key, line and column), and it refuses a
//! number that is not finite anywhere in the file, naming the key: TOML has `nan` and `inf`,
//! and no parameter of ours means either (a NaN waypoint would otherwise pass every range
//! check and surface much later as a misleading stop).

use serde::de::DeserializeOwned;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Why a configuration file was refused.
#[derive(Debug, Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{}: cannot read", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// Not TOML, or not of the expected form.
    #[error("{}: {message}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// toml's message (key, line and column).
        message: String,
    },
    /// A number that is not finite.
    #[error("{}: key `{key}`: {value} is not a finite number", path.display())]
    NotFinite {
        /// The file.
        path: PathBuf,
        /// Dotted key, with indices: `task.waypoints[1][0]`.
        key: String,
        /// The value as TOML spells it.
        value: f64,
    },
}

/// Reads and parses `path`.
pub fn load_toml<T: DeserializeOwned>(path: &Path) -> Result<T, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_toml(&text, path)
}

/// Parses `text` (`path` names it in errors): refuses a non-finite number first, then reads
/// the type.
pub fn parse_toml<T: DeserializeOwned>(text: &str, path: &Path) -> Result<T, ConfigError> {
    let parse = |e: toml::de::Error| ConfigError::Parse {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let value: toml::Table = toml::from_str(text).map_err(parse)?;
    if let Some((key, value)) = non_finite(&toml::Value::Table(value), "") {
        return Err(ConfigError::NotFinite {
            path: path.to_path_buf(),
            key,
            value,
        });
    }
    toml::from_str(text).map_err(parse)
}

/// The first non-finite number in `v` (depth first, in the file's key order) and its key.
pub fn non_finite(v: &toml::Value, key: &str) -> Option<(String, f64)> {
    match v {
        toml::Value::Float(x) if !x.is_finite() => Some((key.to_string(), *x)),
        toml::Value::Array(a) => a
            .iter()
            .enumerate()
            .find_map(|(i, x)| non_finite(x, &format!("{key}[{i}]"))),
        toml::Value::Table(t) => t.iter().find_map(|(k, x)| {
            let key = if key.is_empty() {
                k.clone()
            } else {
                format!("{key}.{k}")
            };
            non_finite(x, &key)
        }),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize)]
    struct Task {
        #[allow(dead_code)]
        waypoints: Vec<[f64; 2]>,
    }

    #[derive(Debug, serde::Deserialize)]
    struct File {
        #[allow(dead_code)]
        task: Task,
    }

    #[test]
    fn a_non_finite_number_is_refused_by_its_key() {
        let p = Path::new("s.toml");
        for (text, key) in [
            (
                "[task]\nwaypoints = [[1.0, 2.0], [nan, 0.0]]\n",
                "task.waypoints[1][0]",
            ),
            ("[task]\nwaypoints = [[1.0, inf]]\n", "task.waypoints[0][1]"),
            (
                "[task]\nwaypoints = [[1.0, -inf]]\n",
                "task.waypoints[0][1]",
            ),
        ] {
            let e = parse_toml::<File>(text, p).unwrap_err();
            assert!(
                matches!(&e, ConfigError::NotFinite { key: k, .. } if k == key),
                "{e}"
            );
            assert!(
                e.to_string().starts_with(&format!("s.toml: key `{key}`: ")),
                "{e}"
            );
        }
        assert!(parse_toml::<File>("[task]\nwaypoints = [[1.0, 2.0]]\n", p).is_ok());
    }

    #[test]
    fn a_read_error_names_the_file_and_its_cause_once() {
        let e = load_toml::<File>(Path::new("/nonexistent/palanquin.toml")).unwrap_err();
        assert_eq!(e.to_string(), "/nonexistent/palanquin.toml: cannot read");
        let chain = format!("{:#}", anyhow_like(&e));
        assert_eq!(chain.matches("No such file").count(), 1, "{chain}");
    }

    /// The message and its source chain, as `{:#}` of anyhow prints them.
    fn anyhow_like(e: &dyn std::error::Error) -> String {
        let mut s = e.to_string();
        let mut src = e.source();
        while let Some(c) = src {
            s += &format!(": {c}");
            src = c.source();
        }
        s
    }

    #[test]
    fn a_parse_error_names_the_file_and_the_key() {
        let e = parse_toml::<File>("[task]\nwaypoints = 3\n", Path::new("s.toml")).unwrap_err();
        let text = e.to_string();
        assert!(
            text.starts_with("s.toml: ") && text.contains("waypoints"),
            "{text}"
        );
    }
}
