//! The team's pre-shared 32-byte key: loading from a file, generating, writing.
//!
//! File format: either exactly 32 raw bytes, or 64 hexadecimal characters optionally
//! followed by one newline (`\n` or `\r\n`). A file whose mode grants any permission to group
//! or others is refused, with an error naming the path and the mode, as ssh does for private
//! keys. The permission check is made on the opened file (no race between check and read).
//!
//! The MAC does not use the file's key directly: [`TeamKey`] holds
//! `BLAKE3-derive_key("palanquin-proto 2026 datagram MAC v1", file key)`, so the same file key
//! could later feed other purposes without cross-use. Key bytes are never printed; `Debug`
//! shows a short fingerprint. Limits: the key is not wiped from memory on drop.

use std::fs::File;
use std::io::{Read, Write};
use std::os::unix::fs::{OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};

/// Length of a team key in bytes.
pub const KEY_LEN: usize = 32;
const MAC_CONTEXT: &str = "palanquin-proto 2026 datagram MAC v1";
/// Refuse absurd files before reading them whole.
const MAX_KEY_FILE: u64 = 256;

/// What went wrong with a key file.
#[derive(Debug, thiserror::Error)]
pub enum KeyError {
    /// The file could not be opened, read or written.
    #[error("key file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file is readable or writable by group or others.
    #[error(
        "key file {path} has mode {mode:04o}, which grants access to group or others; run `chmod 600 {path}`"
    )]
    TooOpen {
        /// The file.
        path: PathBuf,
        /// Its permission bits.
        mode: u32,
    },
    /// The contents are neither 32 raw bytes nor 64 hex characters.
    #[error("key file {path}: {detail}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        detail: &'static str,
    },
}

/// A team key, ready to compute MACs.
#[derive(Clone)]
pub struct TeamKey {
    mac_key: [u8; KEY_LEN],
}

impl core::fmt::Debug for TeamKey {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "TeamKey(fingerprint {})", self.fingerprint())
    }
}

impl TeamKey {
    /// The key for these 32 bytes (the contents of a key file).
    pub fn from_bytes(bytes: [u8; KEY_LEN]) -> Self {
        Self {
            mac_key: blake3::derive_key(MAC_CONTEXT, &bytes),
        }
    }

    /// Loads a key file (see the module docs for format and permission rules).
    pub fn load(path: impl AsRef<Path>) -> Result<Self, KeyError> {
        let path = path.as_ref();
        let io = |source| KeyError::Io {
            path: path.to_path_buf(),
            source,
        };
        let mut file = File::open(path).map_err(io)?;
        let meta = file.metadata().map_err(io)?;
        let mode = meta.permissions().mode() & 0o7777;
        if mode & 0o077 != 0 {
            return Err(KeyError::TooOpen {
                path: path.to_path_buf(),
                mode,
            });
        }
        if meta.len() > MAX_KEY_FILE {
            return Err(KeyError::Format {
                path: path.to_path_buf(),
                detail: "file too large for a key (expected 32 raw bytes or 64 hex characters)",
            });
        }
        let mut contents = Vec::with_capacity(meta.len() as usize);
        file.read_to_end(&mut contents).map_err(io)?;
        let bytes = parse_key(&contents).map_err(|detail| KeyError::Format {
            path: path.to_path_buf(),
            detail,
        })?;
        Ok(Self::from_bytes(bytes))
    }

    /// 32 fresh random bytes from the operating system (`/dev/urandom`).
    pub fn generate_bytes() -> std::io::Result<[u8; KEY_LEN]> {
        let mut bytes = [0u8; KEY_LEN];
        File::open("/dev/urandom")?.read_exact(&mut bytes)?;
        Ok(bytes)
    }

    /// Writes `bytes` as 64 hex characters and a newline to a new file of mode 0600.
    /// Refuses to overwrite an existing file.
    pub fn write_new(path: impl AsRef<Path>, bytes: &[u8; KEY_LEN]) -> Result<(), KeyError> {
        let path = path.as_ref();
        let io = |source| KeyError::Io {
            path: path.to_path_buf(),
            source,
        };
        let mut file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(0o600)
            .open(path)
            .map_err(io)?;
        // The umask can only clear bits, but be explicit in case the file system ignores mode.
        file.set_permissions(std::fs::Permissions::from_mode(0o600))
            .map_err(io)?;
        let mut text = [0u8; 2 * KEY_LEN + 1];
        for (i, b) in bytes.iter().enumerate() {
            text[2 * i] = HEX[(b >> 4) as usize];
            text[2 * i + 1] = HEX[(b & 0xf) as usize];
        }
        text[2 * KEY_LEN] = b'\n';
        file.write_all(&text).map_err(io)?;
        file.sync_all().map_err(io)
    }

    /// Eight hex digits identifying the key in logs without revealing it.
    pub fn fingerprint(&self) -> String {
        let h = blake3::hash(&self.mac_key);
        h.as_bytes()[..4]
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect()
    }

    pub(crate) fn mac_key(&self) -> &[u8; KEY_LEN] {
        &self.mac_key
    }

    /// Whether both are the same key (not constant time: for the in-process [`crate::memo`]).
    pub(crate) fn same_as(&self, other: &TeamKey) -> bool {
        self.mac_key == other.mac_key
    }
}

const HEX: &[u8; 16] = b"0123456789abcdef";

/// Parses key file contents: 32 raw bytes, or 64 hex digits with an optional newline.
pub fn parse_key(contents: &[u8]) -> Result<[u8; KEY_LEN], &'static str> {
    let text = contents
        .strip_suffix(b"\r\n")
        .or_else(|| contents.strip_suffix(b"\n"))
        .unwrap_or(contents);
    if text.len() == 2 * KEY_LEN && text.iter().all(u8::is_ascii_hexdigit) {
        let mut out = [0u8; KEY_LEN];
        for (i, pair) in text.chunks_exact(2).enumerate() {
            out[i] = (hex_val(pair[0]) << 4) | hex_val(pair[1]);
        }
        return Ok(out);
    }
    if contents.len() == KEY_LEN {
        let mut out = [0u8; KEY_LEN];
        out.copy_from_slice(contents);
        return Ok(out);
    }
    Err("expected 32 raw bytes or 64 hex characters (optionally followed by a newline)")
}

fn hex_val(c: u8) -> u8 {
    match c {
        b'0'..=b'9' => c - b'0',
        b'a'..=b'f' => c - b'a' + 10,
        _ => c - b'A' + 10,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fresh folder of one test (tests run in parallel), removed on drop, panics included.
    struct TempDir(PathBuf);

    impl TempDir {
        fn new(test: &str) -> TempDir {
            let dir = std::env::temp_dir()
                .join(format!("palanquin-proto-key-{}-{test}", std::process::id()));
            let _ = std::fs::remove_dir_all(&dir);
            std::fs::create_dir_all(&dir).unwrap();
            TempDir(dir)
        }

        fn path(&self, name: &str) -> PathBuf {
            self.0.join(name)
        }
    }

    impl Drop for TempDir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    #[test]
    fn the_temp_dir_is_removed_on_drop() {
        let dir = TempDir::new("drop");
        let p = dir.path("k");
        std::fs::write(&p, [0u8; 32]).unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o400)).unwrap();
        let root = dir.0.clone();
        drop(dir);
        assert!(!root.exists(), "{} left behind", root.display());
    }

    #[test]
    fn written_key_loads_back_and_has_mode_0600() {
        let dir = TempDir::new("roundtrip");
        let p = dir.path("roundtrip.key");
        let bytes: [u8; 32] = core::array::from_fn(|i| (i * 37 + 11) as u8);
        TeamKey::write_new(&p, &bytes).unwrap();
        let mode = std::fs::metadata(&p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600);
        let loaded = TeamKey::load(&p).unwrap();
        assert_eq!(loaded.mac_key, TeamKey::from_bytes(bytes).mac_key);
        // Refuses to overwrite.
        assert!(matches!(
            TeamKey::write_new(&p, &bytes),
            Err(KeyError::Io { .. })
        ));
    }

    #[test]
    fn group_or_world_readable_file_is_refused_naming_path_and_mode() {
        let dir = TempDir::new("open");
        let p = dir.path("open.key");
        std::fs::write(&p, [1u8; 32]).unwrap();
        for mode in [0o640, 0o604, 0o660, 0o644] {
            std::fs::set_permissions(&p, std::fs::Permissions::from_mode(mode)).unwrap();
            let err = TeamKey::load(&p).unwrap_err();
            let text = err.to_string();
            assert!(matches!(err, KeyError::TooOpen { mode: m, .. } if m == mode));
            assert!(text.contains(&p.display().to_string()), "{text}");
            assert!(text.contains(&format!("{mode:04o}")), "{text}");
        }
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o400)).unwrap();
        assert!(TeamKey::load(&p).is_ok());
    }

    #[test]
    fn formats_raw_hex_and_errors() {
        let raw: [u8; 32] = core::array::from_fn(|i| i as u8);
        assert_eq!(parse_key(&raw).unwrap(), raw);
        let hex: String = raw.iter().map(|b| format!("{b:02X}")).collect();
        assert_eq!(parse_key(hex.as_bytes()).unwrap(), raw);
        assert_eq!(parse_key(format!("{hex}\n").as_bytes()).unwrap(), raw);
        assert_eq!(parse_key(format!("{hex}\r\n").as_bytes()).unwrap(), raw);
        assert!(parse_key(format!("{hex}\n\n").as_bytes()).is_err());
        assert!(parse_key(&hex.as_bytes()[..63]).is_err());
        assert!(parse_key(&[0u8; 31]).is_err());
        let dir = TempDir::new("formats");
        let p = dir.path("short.key");
        std::fs::write(&p, b"abc").unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o600)).unwrap();
        let err = TeamKey::load(&p).unwrap_err();
        assert!(matches!(err, KeyError::Format { .. }));
        assert!(err.to_string().contains("short.key"));
        let missing = dir.path("missing.key");
        assert!(
            TeamKey::load(&missing)
                .unwrap_err()
                .to_string()
                .contains("missing.key")
        );
    }

    #[test]
    fn generated_keys_differ_and_debug_hides_bytes() {
        let a = TeamKey::generate_bytes().unwrap();
        let b = TeamKey::generate_bytes().unwrap();
        assert_ne!(a, b);
        let k = TeamKey::from_bytes([0xab; 32]);
        let dbg = format!("{k:?}");
        assert!(!dbg.contains("abab"), "{dbg}");
        assert_eq!(k.fingerprint().len(), 8);
    }
}
