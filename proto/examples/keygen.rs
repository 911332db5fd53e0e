//! Writes a new random 32-byte team key as 64 hex characters to PATH, mode 0600.
//!
//! `cargo run -p palanquin-proto --example keygen -- PATH` (refuses to overwrite a file).

use palanquin_proto::TeamKey;
use std::process::ExitCode;

fn main() -> ExitCode {
    let mut args = std::env::args().skip(1);
    let (Some(path), None) = (args.next(), args.next()) else {
        eprintln!("usage: keygen PATH");
        return ExitCode::from(2);
    };
    let bytes = match TeamKey::generate_bytes() {
        Ok(b) => b,
        Err(e) => {
            eprintln!("cannot read /dev/urandom: {e}");
            return ExitCode::FAILURE;
        }
    };
    if let Err(e) = TeamKey::write_new(&path, &bytes) {
        eprintln!("{e}");
        return ExitCode::FAILURE;
    }
    let key = TeamKey::from_bytes(bytes);
    println!(
        "wrote team key {path} (mode 0600, fingerprint {})",
        key.fingerprint()
    );
    ExitCode::SUCCESS
}
