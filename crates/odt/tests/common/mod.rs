//! Running the project's binaries from the integration tests: one helper for all of them.

#![allow(dead_code)] // each test binary uses its own part of it

use std::ffi::OsStr;
use std::path::PathBuf;
use std::process::{Command, Output};

/// The user's binary.
pub const ODT: &str = env!("CARGO_BIN_EXE_odt");
/// The developers' binary (benchmarks, the CDR round trip).
pub const ODT_DEV: &str = env!("CARGO_BIN_EXE_odt-dev");

/// The repository's root (this crate is crates/odt in it): config/, msg/, docs/.
pub fn repo() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
}

/// Runs `binary` with `args` from the repository's root; its output, whatever its status.
pub fn run<S: AsRef<OsStr>>(binary: &str, args: &[S]) -> Output {
    Command::new(binary)
        .args(args)
        .current_dir(repo())
        .output()
        .unwrap_or_else(|e| panic!("{binary} could not be run: {e}"))
}

/// [`run`], checked to have succeeded.
pub fn run_ok<S: AsRef<OsStr>>(binary: &str, args: &[S]) -> Output {
    let output = run(binary, args);
    assert!(
        output.status.success(),
        "{binary}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    output
}

/// What a run wrote to stderr.
pub fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}
