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

/// The `flapstack` command, run from the repository root and outside any Slurm array task
/// (tests run inside one would otherwise hand `--shard auto` its task); arguments, environment
/// and standard streams are the caller's to add.
pub fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_flapstack"));
    c.current_dir(root()).env_remove("SLURM_ARRAY_TASK_ID");
    c
}

/// Runs `flapstack ARGS` from the repository root.
pub fn exec(args: &[&str]) -> Output {
    bin().args(args).output().unwrap()
}

/// Whether `flapstack ARGS` succeeded, with its standard output and standard error.
pub fn outcome(args: &[&str]) -> (bool, String, String) {
    let out = exec(args);
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).to_string(),
        String::from_utf8_lossy(&out.stderr).to_string(),
    )
}

/// The output of a command that must succeed.
pub fn succeeds(args: &[&str]) -> Output {
    let out = exec(args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// The standard output of a command that must succeed.
pub fn ok(args: &[&str]) -> String {
    String::from_utf8_lossy(&succeeds(args).stdout).to_string()
}

/// The error text of a command that must fail.
pub fn fails(args: &[&str]) -> String {
    let out = exec(args);
    assert!(!out.status.success(), "{args:?} succeeded");
    String::from_utf8_lossy(&out.stderr).to_string()
}

/// A JSON file (a missing one named in the panic).
pub fn json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{} was not written: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

/// The summary.json of assembly `name` under the report root `out` (`<out>/<name>/`).
pub fn summary(out: &Path, name: &str) -> Value {
    json(&out.join(name).join("summary.json"))
}

/// A path as a command-line argument (the test paths are UTF-8).
pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}
