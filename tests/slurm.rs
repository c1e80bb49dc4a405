//! `flapstack submit` on a real Slurm scheduler (the one-node cluster `.ci/run` starts): a run
//! in 4 shards and a trade in 4 tasks, merged by the dependent merge job, equal the one-process
//! results (timing aside); a failed task stops the merge and `--only` reruns just it.
//!
//! Under `CI=true` these tests fail when Slurm is not up; elsewhere they print why and skip.
//! Jobs can "complete" without running anything on a misconfigured node, so every check is on
//! the files written, not on exit codes alone.

use std::path::Path;
use std::process::{Command, Output};

use serde_json::Value;

mod cli_common;
use cli_common::{exec, json, ok, root};

const FLAP: &str = "assemblies/fowler_flap.toml";
/// Longest wait for one submission, seconds (the jobs take seconds on an idle node).
const TIMEOUT_S: &str = "900";

/// `flapstack submit ARGS` under `timeout`.
fn submit(args: &[&str]) -> Output {
    Command::new("timeout")
        .arg(TIMEOUT_S)
        .arg(env!("CARGO_BIN_EXE_flapstack"))
        .arg("submit")
        .args(args)
        .current_dir(root())
        .output()
        .unwrap()
}

fn submit_ok(args: &[&str]) -> String {
    let out = submit(args);
    assert!(
        out.status.success(),
        "submit {args:?} (exit {:?}): {}\n{}",
        out.status.code(),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).to_string()
}

/// Whether Slurm answers with a usable node; under CI=true its absence is a failure.
fn slurm() -> bool {
    let why = match Command::new("timeout")
        .args(["10", "sinfo", "-h", "-o", "%t"])
        .output()
    {
        Err(e) => format!("sinfo cannot run: {e}"),
        Ok(o) if !o.status.success() => format!(
            "sinfo failed: {}",
            String::from_utf8_lossy(&o.stderr).trim()
        ),
        Ok(o) => {
            let states = String::from_utf8_lossy(&o.stdout).to_string();
            if states
                .split_whitespace()
                .any(|s| s.starts_with("idle") || s.starts_with("mix") || s.starts_with("alloc"))
            {
                return true;
            }
            format!("no node is up (sinfo: {:?})", states.trim())
        }
    };
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("CI=true but Slurm is not available: {why} (.ci/run starts a one-node cluster)");
    }
    eprintln!("skipping the Slurm test: {why}");
    false
}

/// The JSON without its `timing` block (elapsed time, date, memory differ between runs).
fn untimed(path: &Path) -> Value {
    let mut v = json(path);
    assert!(
        v["timing"].is_object(),
        "{} has a timing block",
        path.display()
    );
    v.as_object_mut().unwrap().remove("timing");
    v
}

fn scratch() -> tempfile::TempDir {
    tempfile::tempdir_in(env!("CARGO_TARGET_TMPDIR")).unwrap()
}

#[test]
fn submitted_run_in_4_shards_equals_the_one_process_run() {
    if !slurm() {
        return;
    }
    let d = scratch();
    let (one, sub) = (d.path().join("one"), d.path().join("sub"));
    // The file's own 200 000 samples: 4 groups of 65 536 samples, so 4 shards.
    ok(&["run", FLAP, "--out", one.to_str().unwrap()]);
    let text = submit_ok(&[
        "--shards",
        "4",
        "--wait",
        "run",
        FLAP,
        "--out",
        sub.to_str().unwrap(),
    ]);
    assert!(
        text.contains("submitted array job") && text.contains("done:"),
        "{text}"
    );
    let dir = sub.join("fowler_flap");
    for i in 1..=4 {
        let p = dir.join(format!("partial-{i}-of-4.json"));
        assert!(p.is_file(), "{} was not written", p.display());
    }
    assert!(dir.join("slurm/run-tasks.sbatch").is_file());
    let a = untimed(&one.join("fowler_flap/summary.json"));
    let b = untimed(&dir.join("summary.json"));
    assert_eq!(b["samples"], 200_000);
    assert!(a["mechanism"]["jam"]["events"].as_u64().unwrap() > 0);
    assert!(
        a == b,
        "the merged summary.json differs from the one-process one"
    );
    assert_eq!(
        std::fs::read(one.join("fowler_flap/measures.csv")).unwrap(),
        std::fs::read(dir.join("measures.csv")).unwrap()
    );
}

#[test]
fn submitted_trade_equals_the_one_process_trade() {
    if !slurm() {
        return;
    }
    let d = scratch();
    let (one, sub) = (d.path().join("one"), d.path().join("sub"));
    // 2 grid points of 66 000 samples (2 groups each): 4 tasks run 2 shards of each point.
    let trade = [
        "trade",
        FLAP,
        "--vary",
        "limit=4.6kN,5kN",
        "--samples",
        "66000",
        "--out",
    ];
    let mut args = trade.to_vec();
    args.push(one.to_str().unwrap());
    ok(&args);
    let mut args = vec!["--shards", "4", "--wait"];
    args.extend(trade);
    args.push(sub.to_str().unwrap());
    submit_ok(&args);
    let (a, b) = (one.join("fowler_flap"), sub.join("fowler_flap"));
    for i in 1..=4 {
        assert!(b.join(format!("trade-partial-{i}-of-4.json")).is_file());
    }
    let (ja, jb) = (
        untimed(&a.join("trade.json")),
        untimed(&b.join("trade.json")),
    );
    assert_eq!(ja["points"].as_array().unwrap().len(), 2);
    assert!(ja["points"][0]["jam"]["events"].as_u64().unwrap() > 0);
    assert!(
        ja == jb,
        "the merged trade.json differs from the one-process one"
    );
    for f in ["trade.csv", "trade.svg"] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f}"
        );
    }
}

#[test]
fn a_failed_task_stops_the_merge_and_only_reruns_it() {
    if !slurm() {
        return;
    }
    let d = scratch();
    let (one, sub) = (d.path().join("one"), d.path().join("sub"));
    // A template line that fails task 2 before flapstack runs.
    let tpl = d.path().join("fail2.sh");
    std::fs::write(
        &tpl,
        "#!/bin/bash\n[ \"$SLURM_ARRAY_TASK_ID\" != 2 ] || exit 3\n",
    )
    .unwrap();
    let run = ["run", FLAP, "--samples", "70000", "--out"];
    let mut args = run.to_vec();
    args.push(one.to_str().unwrap());
    ok(&args);
    let mut args = vec![
        "--shards",
        "2",
        "--wait",
        "--template",
        tpl.to_str().unwrap(),
    ];
    args.extend(run);
    args.push(sub.to_str().unwrap());
    let out = submit(&args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("task 2 FAILED") && err.contains("--only 2"),
        "{err}"
    );
    let dir = sub.join("fowler_flap");
    assert!(dir.join("partial-1-of-2.json").is_file());
    assert!(!dir.join("partial-2-of-2.json").exists());
    assert!(!dir.join("summary.json").exists(), "the merge ran");
    // The merge by hand names what is missing.
    let m = exec(&[
        "merge",
        FLAP,
        dir.join("partial-1-of-2.json").to_str().unwrap(),
    ]);
    assert!(!m.status.success());
    assert!(String::from_utf8_lossy(&m.stderr).contains("missing"));
    // Rerun task 2 only (without the faulty template).
    let mut args = vec!["--shards", "2", "--wait", "--only", "2"];
    args.extend(run);
    args.push(sub.to_str().unwrap());
    let text = submit_ok(&args);
    assert!(text.contains("1 of 2 tasks: --array=2"), "{text}");
    assert!(
        untimed(&one.join("fowler_flap/summary.json")) == untimed(&dir.join("summary.json")),
        "the rerun merge differs from the one-process run"
    );
}

/// Needs no scheduler: `--shard auto` outside an array job is a clear error, and a merge of an
/// incomplete trade names the missing task and the rerun.
#[test]
fn shard_auto_outside_an_array_and_an_incomplete_trade() {
    let out = exec(&["run", FLAP, "--samples", "1000", "--shard", "auto"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("not inside a Slurm array job"), "{err}");
    let d = scratch();
    let o = d.path().to_str().unwrap();
    let trade = [
        "trade",
        FLAP,
        "--vary",
        "limit=4.6kN,5kN",
        "--samples",
        "4096",
    ];
    let mut args = trade.to_vec();
    args.extend(["--shard", "1/2", "--out", o]);
    ok(&args);
    let p = d.path().join("fowler_flap/trade-partial-1-of-2.json");
    let mut args = trade.to_vec();
    args.extend(["--out", o, "--merge", p.to_str().unwrap()]);
    let out = exec(&args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("task 2 of 2 is missing (trade-partial-2-of-2.json)")
            && err.contains("--only 2"),
        "{err}"
    );
}
