//! Incarnation floors kept across a receiver's restarts: for each sender, the newest
//! incarnation this receiver has accepted, so that after its own reboot it refuses that
//! incarnation and every older one ([`VerifierConfig::floors`](crate::VerifierConfig::floors)).
//!
//! Why: a receiver that has just booted knows nothing of its peers, so without floors it
//! accepts the first incarnation it sees, and a captured stream of an earlier run (sealed with
//! the same team key) drives it while the real peer is down. With floors, a replay of any
//! incarnation this receiver has ever accepted is refused (`OldIncarnation`), while a peer
//! that boots again gets a newer incarnation (a persisted counter or the wall clock, see
//! [`incarnation`](crate::incarnation)) and is accepted. The price: a receiver restarted while
//! a peer keeps running refuses that peer's current incarnation until the peer restarts too
//! (every refusal is counted and named in the daemon's summary and its start-up messages).
//!
//! [`Floors`] is the logic (parse, raise, render; no IO); [`FloorFile`] keeps it in a file,
//! written atomically (temporary file, fsync, rename) each time a floor rises, which happens
//! once per sender boot, never per datagram. File format: one `sender incarnation` pair of
//! decimal numbers per line; `#` starts a comment.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Why the floors file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum FloorsError {
    /// Reading, writing or renaming failed.
    #[error("incarnation floors {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A line is not `sender incarnation`.
    #[error(
        "incarnation floors {path}, line {line}: expected `sender incarnation`, found {found:?}"
    )]
    Format {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// The line (first 40 characters).
        found: String,
    },
}

/// The newest accepted incarnation of each sender.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Floors(BTreeMap<u16, u32>);

impl Floors {
    /// Parses the file format; on error, the 1-based line and its text.
    pub fn parse(text: &str) -> Result<Floors, (usize, String)> {
        let mut map = BTreeMap::new();
        for (i, raw) in text.lines().enumerate() {
            let line = raw.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let mut words = line.split_whitespace();
            let pair = match (words.next(), words.next(), words.next()) {
                (Some(s), Some(n), None) => s.parse::<u16>().ok().zip(n.parse::<u32>().ok()),
                _ => None,
            };
            let Some((sender, incarnation)) = pair else {
                return Err((i + 1, raw.chars().take(40).collect()));
            };
            let e = map.entry(sender).or_insert(incarnation);
            *e = (*e).max(incarnation);
        }
        Ok(Floors(map))
    }

    /// The file's text.
    pub fn render(&self) -> String {
        let mut out = String::from("# sender incarnation: the newest accepted (palanquin)\n");
        for (s, n) in &self.0 {
            out += &format!("{s} {n}\n");
        }
        out
    }

    /// Raises `sender`'s floor to `incarnation`; true if it rose.
    pub fn raise(&mut self, sender: u16, incarnation: u32) -> bool {
        match self.0.get_mut(&sender) {
            Some(f) if *f >= incarnation => false,
            Some(f) => {
                *f = incarnation;
                true
            }
            None => {
                self.0.insert(sender, incarnation);
                true
            }
        }
    }

    /// The floor of `sender`.
    pub fn get(&self, sender: u16) -> Option<u32> {
        self.0.get(&sender).copied()
    }

    /// Every `(sender, floor)`, in sender order (what [`VerifierConfig::floors`] takes).
    ///
    /// [`VerifierConfig::floors`]: crate::VerifierConfig::floors
    pub fn to_vec(&self) -> Vec<(u16, u32)> {
        self.0.iter().map(|(&s, &n)| (s, n)).collect()
    }
}

/// [`Floors`] in a file: loaded once at start, written again whenever a floor rises.
#[derive(Debug)]
pub struct FloorFile {
    path: PathBuf,
    floors: Mutex<Floors>,
}

impl FloorFile {
    /// Loads `path` (missing: no floors yet; the file is created at the first rise).
    pub fn open(path: impl AsRef<Path>) -> Result<FloorFile, FloorsError> {
        let path = path.as_ref().to_path_buf();
        let floors = match std::fs::read_to_string(&path) {
            Ok(text) => Floors::parse(&text).map_err(|(line, found)| FloorsError::Format {
                path: path.clone(),
                line,
                found,
            })?,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Floors::default(),
            Err(source) => return Err(FloorsError::Io { path, source }),
        };
        Ok(FloorFile {
            path,
            floors: Mutex::new(floors),
        })
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The floors as loaded and raised since.
    pub fn floors(&self) -> Floors {
        self.floors
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .clone()
    }

    /// Records that `incarnation` of `sender` was accepted: raises its floor and, if it rose,
    /// writes the file (atomically) before returning. Ok(true) if it was written.
    pub fn accepted(&self, sender: u16, incarnation: u32) -> Result<bool, FloorsError> {
        let mut f = self.floors.lock().unwrap_or_else(|p| p.into_inner());
        if !f.raise(sender, incarnation) {
            return Ok(false);
        }
        write_atomically(&self.path, &f.render())?;
        Ok(true)
    }
}

/// Writes `text` to a temporary file beside `path`, syncs it and renames it over `path`.
fn write_atomically(path: &Path, text: &str) -> Result<(), FloorsError> {
    let io = |source| FloorsError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    let mut f = std::fs::File::create(&tmp).map_err(io)?;
    f.write_all(text.as_bytes()).map_err(io)?;
    f.sync_all().map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_raise_and_render_round_trip() {
        let mut f = Floors::parse("# c\n1 40\n\n2 7 # two\n1 30\n").unwrap();
        assert_eq!(f.to_vec(), [(1, 40), (2, 7)]);
        assert!(!f.raise(1, 40), "not a rise");
        assert!(!f.raise(1, 39));
        assert!(f.raise(1, 41));
        assert!(f.raise(3, 1));
        assert_eq!(Floors::parse(&f.render()).unwrap(), f);
        assert_eq!(f.get(3), Some(1));
        assert_eq!(Floors::parse("1 2 3\n").unwrap_err(), (1, "1 2 3".into()));
        assert_eq!(Floors::parse("x\n1 y").unwrap_err().0, 1);
        assert_eq!(Floors::parse("\n70000 1").unwrap_err().0, 2);
    }

    #[test]
    fn the_file_keeps_floors_across_opens_and_names_itself_in_errors() {
        struct TempDir(PathBuf);
        impl Drop for TempDir {
            fn drop(&mut self) {
                let _ = std::fs::remove_dir_all(&self.0);
            }
        }
        let dir =
            TempDir(std::env::temp_dir().join(format!("palanquin-floors-{}", std::process::id())));
        let _ = std::fs::remove_dir_all(&dir.0);
        std::fs::create_dir_all(&dir.0).unwrap();
        let p = dir.0.join("peers.floors");
        let file = FloorFile::open(&p).unwrap();
        assert_eq!(file.floors(), Floors::default());
        assert!(file.accepted(2, 100).unwrap());
        assert!(!file.accepted(2, 100).unwrap(), "written once per boot");
        assert!(file.accepted(512, 9).unwrap());
        let again = FloorFile::open(&p).unwrap();
        assert_eq!(again.floors().to_vec(), [(2, 100), (512, 9)]);
        std::fs::write(&p, "2 many\n").unwrap();
        let e = FloorFile::open(&p).unwrap_err().to_string();
        assert!(e.contains("peers.floors") && e.contains("line 1"), "{e}");
    }
}
