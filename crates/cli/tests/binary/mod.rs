//! Running the `actuate` binary for the CLI's integration tests.

use std::path::Path;
use std::process::Command;

/// Runs `actuate` with `args`: (exit code, stdout, stderr).
pub fn actuate(args: &[&str]) -> (i32, String, String) {
    actuate_in(&std::env::current_dir().unwrap(), args)
}

/// [`actuate`] with `dir` as its working directory.
#[allow(dead_code)] // not every test crate changes directory
pub fn actuate_in(dir: &Path, args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_actuate"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

/// `s` parsed as JSON, or a panic that shows it.
pub fn json(s: &str) -> serde_json::Value {
    serde_json::from_str(s.trim()).unwrap_or_else(|e| panic!("not JSON ({e}): {s}"))
}
