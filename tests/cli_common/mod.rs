//! Helpers of the integration tests that run the `flapstack` binary (`mod cli_common;`). Each
//! test file uses some of them, so the unused rest is allowed.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

/// The repository root (the binary runs there, so `assemblies/...` paths resolve).
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Runs `flapstack ARGS` from the repository root.
pub fn exec(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flapstack"))
        .current_dir(root())
        .args(args)
        .output()
        .unwrap()
}

/// The standard output of a command that must succeed.
pub fn ok(args: &[&str]) -> String {
    let out = exec(args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).to_string()
}

/// The error text of a command that must fail.
pub fn fails(args: &[&str]) -> String {
    let out = exec(args);
    assert!(!out.status.success(), "{args:?} succeeded");
    String::from_utf8_lossy(&out.stderr).to_string()
}

/// A JSON file.
pub fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}
