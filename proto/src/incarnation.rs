//! Per-boot incarnation numbers, persisted in a small file.
//!
//! A sender's sequence numbers restart at 1 on every boot, so the header also carries an
//! incarnation that must grow from boot to boot; receivers refuse older incarnations (see
//! [`receive`](crate::receive)). [`next_incarnation`] reads the counter file (missing = 0),
//! writes the incremented value to a temporary file, syncs it and renames it over the old one,
//! so a crash leaves either the old or the new value, never a torn one. It returns the new
//! value, which the process then uses for its whole life. File format: the decimal number and
//! a newline.
//!
//! Without writable storage, [`incarnation_from_wall_clock`] derives the number from the
//! system's real-time clock instead; that is only sound where the wall clock never goes back
//! across boots (an RTC or NTP) and boots are more than a second apart.

use std::io::Write;
use std::path::{Path, PathBuf};

/// Why the counter file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum IncarnationError {
    /// Reading, writing or renaming failed.
    #[error("incarnation file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file does not hold a decimal u32.
    #[error("incarnation file {path}: expected a decimal number, found {found:?}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What it holds (first 32 bytes).
        found: String,
    },
    /// 2^32 - 1 boots used up.
    #[error("incarnation file {path}: counter exhausted at {value}")]
    Exhausted {
        /// The file.
        path: PathBuf,
        /// The value found.
        value: u32,
    },
}

/// Increments the persisted boot counter at `path` and returns the new value (1 on first use).
pub fn next_incarnation(path: impl AsRef<Path>) -> Result<u32, IncarnationError> {
    let path = path.as_ref();
    let io = |source| IncarnationError::Io {
        path: path.to_path_buf(),
        source,
    };
    let current = match std::fs::read(path) {
        Ok(bytes) => {
            let text = String::from_utf8_lossy(&bytes);
            text.trim_end()
                .parse::<u32>()
                .map_err(|_| IncarnationError::Format {
                    path: path.to_path_buf(),
                    found: text.chars().take(32).collect(),
                })?
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => 0,
        Err(e) => return Err(io(e)),
    };
    let next = current
        .checked_add(1)
        .ok_or_else(|| IncarnationError::Exhausted {
            path: path.to_path_buf(),
            value: current,
        })?;
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    let mut f = std::fs::File::create(&tmp).map_err(io)?;
    writeln!(f, "{next}").map_err(io)?;
    f.sync_all().map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)?;
    Ok(next)
}

/// Seconds since 2025-01-01T00:00:00Z as an incarnation (lasts until the year 2161).
/// Reads the system clock: for IO shells only, and see the module docs for when it is sound.
pub fn incarnation_from_wall_clock() -> u32 {
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    incarnation_from_unix_seconds(now)
}

/// The incarnation for a wall-clock reading of `unix_seconds`: seconds since
/// 2025-01-01T00:00:00Z, saturating at 0 before and at `u32::MAX` after its range.
pub fn incarnation_from_unix_seconds(unix_seconds: u64) -> u32 {
    const EPOCH_2025: u64 = 1_735_689_600;
    u32::try_from(unix_seconds.saturating_sub(EPOCH_2025)).unwrap_or(u32::MAX)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_up_across_calls_and_rejects_garbage() {
        // Removed on drop, panics included.
        struct TempDir(std::path::PathBuf);
        impl Drop for TempDir {
            fn drop(&mut self) {
                let _ = std::fs::remove_dir_all(&self.0);
            }
        }
        let dir =
            TempDir(std::env::temp_dir().join(format!("palanquin-inc-{}", std::process::id())));
        let _ = std::fs::remove_dir_all(&dir.0);
        std::fs::create_dir_all(&dir.0).unwrap();
        let p = dir.0.join("boot");
        assert_eq!(next_incarnation(&p).unwrap(), 1);
        assert_eq!(next_incarnation(&p).unwrap(), 2);
        assert_eq!(next_incarnation(&p).unwrap(), 3);
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "3\n");
        std::fs::write(&p, "three\n").unwrap();
        let err = next_incarnation(&p).unwrap_err();
        assert!(err.to_string().contains("three"), "{err}");
        std::fs::write(&p, format!("{}\n", u32::MAX)).unwrap();
        assert!(matches!(
            next_incarnation(&p),
            Err(IncarnationError::Exhausted { .. })
        ));
    }

    #[test]
    fn wall_clock_incarnation_counts_seconds_since_2025() {
        assert_eq!(incarnation_from_unix_seconds(0), 0);
        assert_eq!(incarnation_from_unix_seconds(1_735_689_600), 0);
        // 2026-01-01T00:00:00Z is 365 days later.
        assert_eq!(incarnation_from_unix_seconds(1_767_225_600), 365 * 86_400);
        assert_eq!(incarnation_from_unix_seconds(u64::MAX), u32::MAX);
    }
}
