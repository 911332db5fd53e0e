//! `palanquin image build`: the one image of the team, built here without a registry.
//!
//! The image is `FROM scratch`: nothing is pulled. Its file system is the project's own
//! binaries (`palanquin`, `plant`, `arm-fw`, `robotd`, `netsim`) in `/bin`, an `/etc/passwd`
//! and `/etc/group` naming the non-root user [`USER`] ([`UID`]:[`UID`]) it runs as, and the
//! empty folder `/team` (where the team's folder is mounted). No shell, no libraries, unless
//! a binary needs them: a statically linked binary (README: `cargo build --release --target
//! x86_64-unknown-linux-gnu` with `-C target-feature=+crt-static`) brings nothing else; a
//! dynamically linked one brings its ELF interpreter and the shared libraries `ldd` resolves
//! on this machine (glibc's, from the build host), copied at their paths. So the image is
//! built from whatever build the caller has (the tests use the test build's binaries), and is
//! smallest from the static release build.
//!
//! Binaries go in without their debug information (`strip --strip-debug`, where it runs).
//! The build context is a temporary folder ([`context`] lists its files; [`dockerfile`] is
//! its Dockerfile), sent to `docker build` (the classic builder, `DOCKER_BUILDKIT=0`: it needs
//! no buildx component and pulls nothing for `FROM scratch`). A rebuild removes the image it
//! replaced under the same tag (untagged images with the label [`LABEL`]).

use anyhow::{Context, bail};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// The image's default tag.
pub const TAG: &str = "palanquin:latest";
/// The user the daemons run as.
pub const USER: &str = "palanquin";
/// Its uid and gid.
pub const UID: u32 = 10001;
/// The label of every image built here: the image a rebuild replaces (left untagged) is
/// removed by it.
pub const LABEL: &str = "palanquin.image";
/// The binaries the image holds.
pub const BINARIES: [&str; 5] = ["palanquin", "plant", "arm-fw", "robotd", "netsim"];

/// The image's Dockerfile (its files come from the context's `rootfs/`).
pub fn dockerfile() -> String {
    format!(
        "# palanquin's image (cli/src/image.rs): the project's binaries, nothing pulled.\n\
         FROM scratch\n\
         LABEL {LABEL}=1\n\
         COPY rootfs/ /\n\
         USER {UID}:{UID}\n\
         WORKDIR /team\n\
         ENTRYPOINT [\"/bin/palanquin\"]\n\
         CMD [\"--help\"]\n"
    )
}

/// `/etc/passwd` and `/etc/group` of the image.
fn accounts() -> [(&'static str, String); 2] {
    [
        (
            "etc/passwd",
            format!("root:x:0:0::/:/nonexistent\n{USER}:x:{UID}:{UID}::/team:/nonexistent\n"),
        ),
        ("etc/group", format!("root:x:0:\n{USER}:x:{UID}:\n")),
    ]
}

/// The shared objects `ldd` names in its output (absolute paths), interpreter included;
/// empty for a static binary ("not a dynamic executable", "statically linked").
pub fn ldd_paths(out: &str) -> Vec<PathBuf> {
    let mut v = Vec::new();
    for line in out.lines() {
        let l = line.trim();
        // "libc.so.6 => /lib/x86_64-linux-gnu/libc.so.6 (0x...)" or
        // "/lib64/ld-linux-x86-64.so.2 (0x...)"; "linux-vdso.so.1 (0x...)" has no file.
        let path = match l.split_once("=>") {
            Some((_, rest)) => rest.trim(),
            None => l,
        };
        let path = path.split(" (").next().unwrap_or("").trim();
        if path.starts_with('/') {
            v.push(PathBuf::from(path));
        }
    }
    v
}

/// What the context holds: (file on this machine, path in the image without the leading
/// `/`), binaries first, then each library once.
pub fn context(bin_dir: &Path) -> anyhow::Result<Vec<(PathBuf, PathBuf)>> {
    let mut files: Vec<(PathBuf, PathBuf)> = Vec::new();
    let mut missing = Vec::new();
    for b in BINARIES {
        let p = bin_dir.join(b);
        if p.is_file() {
            files.push((p, Path::new("bin").join(b)));
        } else {
            missing.push(p.display().to_string());
        }
    }
    if !missing.is_empty() {
        bail!(
            "missing {}: build them first (cargo build --release --workspace --bins), or name \
             their folder with --bin-dir",
            missing.join(", ")
        );
    }
    let mut libs: Vec<PathBuf> = Vec::new();
    for (p, _) in files.clone() {
        let o = Command::new("ldd").arg(&p).output();
        let out = match o {
            Ok(o) => String::from_utf8_lossy(&o.stdout).into_owned(),
            // No ldd: only static binaries can go in.
            Err(e) => {
                if is_dynamic(&p)? {
                    bail!(
                        "{} is dynamically linked and `ldd` cannot run ({e}): build static \
                         binaries (README, \"Containers\")",
                        p.display()
                    );
                }
                String::new()
            }
        };
        for l in ldd_paths(&out) {
            if !libs.contains(&l) {
                libs.push(l);
            }
        }
    }
    for l in libs {
        let inside = l.strip_prefix("/").unwrap_or(&l).to_path_buf();
        files.push((l, inside));
    }
    Ok(files)
}

/// Whether the ELF file at `p` has an interpreter (a PT_INTERP program header).
fn is_dynamic(p: &Path) -> anyhow::Result<bool> {
    let b = std::fs::read(p).with_context(|| p.display().to_string())?;
    if b.len() < 64 || &b[..4] != b"\x7fELF" || b[4] != 2 {
        bail!("{}: not a 64-bit ELF file", p.display());
    }
    let u = |o: usize, n: usize| {
        b.get(o..o + n).map_or(0, |s| {
            s.iter().rev().fold(0u64, |a, &x| a << 8 | u64::from(x))
        })
    };
    let (phoff, phentsize, phnum) = (u(32, 8) as usize, u(54, 2) as usize, u(56, 2) as usize);
    Ok((0..phnum).any(|k| u(phoff + k * phentsize, 4) == 3))
}

/// What a build produced.
#[derive(Clone, Debug)]
pub struct Built {
    /// The tag.
    pub tag: String,
    /// The image's size, bytes (`docker image inspect`).
    pub size_bytes: u64,
    /// Wall time of the build, s (context included).
    pub seconds: f64,
    /// Files in the image (binaries and libraries).
    pub files: usize,
}

/// Builds the image `tag` from the binaries in `bin_dir`.
pub fn build(bin_dir: &Path, tag: &str) -> anyhow::Result<Built> {
    let t0 = Instant::now();
    let files = context(bin_dir)?;
    let ctx = std::env::temp_dir().join(format!("palanquin-image-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&ctx);
    let guard = RemoveOnDrop(ctx.clone());
    let root = ctx.join("rootfs");
    for (from, inside) in &files {
        let to = root.join(inside);
        if let Some(parent) = to.parent() {
            std::fs::create_dir_all(parent)?;
        }
        // Binaries without their debug information where `strip` runs (a test build's are
        // mostly that); libraries, and binaries where it does not, as they are.
        let stripped = inside.starts_with("bin")
            && Command::new("strip")
                .arg("--strip-debug")
                .arg("-o")
                .arg(&to)
                .arg(from)
                .status()
                .is_ok_and(|s| s.success());
        if !stripped {
            std::fs::copy(from, &to)
                .with_context(|| format!("{} -> {}", from.display(), to.display()))?;
        }
    }
    for (inside, text) in accounts() {
        let to = root.join(inside);
        std::fs::create_dir_all(to.parent().unwrap_or(&root))?;
        std::fs::write(&to, text)?;
    }
    std::fs::create_dir_all(root.join("team"))?;
    std::fs::write(ctx.join("Dockerfile"), dockerfile())?;
    let o = Command::new("docker")
        .args(["build", "--quiet", "--tag", tag])
        .arg(&ctx)
        .env("DOCKER_BUILDKIT", "0")
        .output()
        .context("running `docker build` (is Docker installed?)")?;
    if !o.status.success() {
        bail!(
            "docker build: {}\n{}",
            o.status,
            String::from_utf8_lossy(&o.stderr).trim()
        );
    }
    drop(guard);
    // The image this one replaced under the same tag, now untagged (only ours, only untagged).
    let _ = crate::docker::docker(&[
        "image",
        "prune",
        "--force",
        "--filter",
        &format!("label={LABEL}"),
    ]);
    let size = crate::docker::image_size(tag)?;
    Ok(Built {
        tag: tag.into(),
        size_bytes: size,
        seconds: t0.elapsed().as_secs_f64(),
        files: files.len(),
    })
}

struct RemoveOnDrop(PathBuf);

impl Drop for RemoveOnDrop {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ldd_output_gives_the_libraries_and_the_interpreter() {
        let out = "\tlinux-vdso.so.1 (0x00007ffd)\n\
                   \tlibgcc_s.so.1 => /lib/x86_64-linux-gnu/libgcc_s.so.1 (0x00007f)\n\
                   \tlibc.so.6 => /lib/x86_64-linux-gnu/libc.so.6 (0x00007f)\n\
                   \t/lib64/ld-linux-x86-64.so.2 (0x00007f)\n";
        assert_eq!(
            ldd_paths(out),
            [
                "/lib/x86_64-linux-gnu/libgcc_s.so.1",
                "/lib/x86_64-linux-gnu/libc.so.6",
                "/lib64/ld-linux-x86-64.so.2"
            ]
            .map(PathBuf::from)
        );
        assert!(ldd_paths("\tnot a dynamic executable\n").is_empty());
        assert!(ldd_paths("\tstatically linked\n").is_empty());
    }

    #[test]
    fn the_image_is_from_scratch_and_runs_as_its_own_user() {
        let d = dockerfile();
        assert!(d.contains("FROM scratch\n"), "{d}");
        assert!(d.contains("USER 10001:10001\n"), "{d}");
        assert!(!d.contains("RUN"), "no shell to run anything: {d}");
        let [passwd, _] = accounts();
        assert!(passwd.1.contains("palanquin:x:10001:10001"));
    }

    #[test]
    fn this_test_binary_is_dynamic_by_its_program_headers() {
        let me = std::env::current_exe().unwrap();
        // Test binaries are linked as the target's default: dynamic on glibc unless the
        // build asked for crt-static.
        let dynamic = is_dynamic(&me).unwrap();
        let ldd = Command::new("ldd").arg(&me).output();
        if let Ok(o) = ldd {
            let out = String::from_utf8_lossy(&o.stdout);
            assert_eq!(dynamic, !ldd_paths(&out).is_empty(), "{out}");
        }
    }
}
