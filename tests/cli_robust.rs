//! Inputs and situations that must not give a wrong or mixed result with exit code 0: merge
//! provenance, one consistent report set (fault points, a concurrent run, the folder lock),
//! CSV escaping, bounds on the command line, the streamed `--samples-out`.

use std::io::BufRead;
use std::path::{Path, PathBuf};
use std::process::Stdio;

mod cli_common;
use cli_common::{bin, fails, json, ok, root, s};

const STACK: &str = "assemblies/linear_stack.toml";

#[test]
fn merge_refuses_a_partial_of_another_file_and_names_it() {
    let tmp = tempfile::tempdir().unwrap();
    // The same assembly with one tolerance changed: same name, same measures.
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(STACK)).unwrap();
    let changed = text.replacen("value = \"0.06 mm\"", "value = \"0.6 mm\"", 1);
    assert_ne!(changed, text);
    let other = tmp.path().join("linear_stack.toml");
    std::fs::write(&other, changed).unwrap();
    let (orig, edit) = (tmp.path().join("o"), tmp.path().join("e"));
    for (i, file, out) in [(1, STACK, &orig), (2, STACK, &orig), (3, s(&other), &edit)] {
        let shard = format!("{i}/3");
        ok(&[
            "run",
            file,
            "--samples",
            "140000",
            "--shard",
            &shard,
            "--out",
            s(out),
        ]);
    }
    let part = |dir: &Path, i: u32| dir.join(format!("linear_stack/partial-{i}-of-3.json"));
    let (p1, p2, p3) = (part(&orig, 1), part(&orig, 2), part(&edit, 3));
    let m = tmp.path().join("m");
    let err = fails(&["merge", STACK, s(&p1), s(&p2), s(&p3), "--out", s(&m)]);
    assert!(err.contains(s(&p3)), "{err}");
    assert!(err.contains("another version of the input"), "{err}");
    assert!(!m.join("linear_stack").exists());
    // Merged against the edited file, the first partial is the one that differs.
    let err = fails(&["merge", s(&other), s(&p1), s(&p2), s(&p3), "--out", s(&m)]);
    assert!(err.contains(s(&p1)), "{err}");
    // An incomplete set names the missing shard.
    let err = fails(&["merge", STACK, s(&p1), s(&p2), "--out", s(&m)]);
    assert!(err.contains("shard 3/3 is missing"), "{err}");
    let err = fails(&["merge", STACK, s(&p2), "--out", s(&m)]);
    assert!(err.contains("shard 1/3 is missing"), "{err}");
    // A partial edited to claim the file's fingerprint but another seed: named as differing.
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&p2).unwrap()).unwrap();
    v["settings"]["seed"] = serde_json::json!(7);
    let p2b = tmp.path().join("p2b.json");
    std::fs::write(&p2b, v.to_string()).unwrap();
    let err = fails(&["merge", STACK, s(&p1), s(&p2b), "--out", s(&m)]);
    assert!(
        err.contains(&format!(
            "{} does not belong to the run of {}",
            s(&p2b),
            s(&p1)
        )),
        "{err}"
    );
    assert!(err.contains("different seeds"), "{err}");
    // The three partials of the one file merge.
    let p3o = tmp.path().join("o3");
    ok(&[
        "run",
        STACK,
        "--samples",
        "140000",
        "--shard",
        "3/3",
        "--out",
        s(&p3o),
    ]);
    ok(&[
        "merge",
        STACK,
        s(&part(&p3o, 3)),
        s(&p1),
        s(&p2),
        "--out",
        s(&m),
    ]);
    assert!(m.join("linear_stack/summary.json").exists());
}

/// Which run (by seed) each file of a report set belongs to; `None` for a file that is missing
/// or belongs to neither.
fn set_of(dir: &Path, refs: &[(u64, PathBuf)]) -> Vec<Option<u64>> {
    let read = |p: PathBuf| std::fs::read(p).ok();
    let summary = read(dir.join("summary.json")).and_then(|b| {
        let v: serde_json::Value = serde_json::from_slice(&b).ok()?;
        v["seed"].as_u64()
    });
    let html = read(dir.join("report.html")).and_then(|b| {
        let t = String::from_utf8(b).ok()?;
        refs.iter()
            .map(|(n, _)| *n)
            .find(|n| t.contains(&format!(" · seed {n} · ")))
    });
    let csv = read(dir.join("measures.csv")).and_then(|b| {
        refs.iter()
            .find(|(_, r)| std::fs::read(r.join("measures.csv")).ok() == Some(b.clone()))
            .map(|(n, _)| *n)
    });
    vec![summary, html, csv]
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn a_kill_at_any_point_between_writes_leaves_one_complete_set() {
    let tmp = tempfile::tempdir().unwrap();
    let run = |seed: u64, out: &Path, fault: Option<u32>| {
        let n = seed.to_string();
        let mut c = bin();
        c.args([
            "run",
            STACK,
            "--samples",
            "3000",
            "--seed",
            &n,
            "--out",
            s(out),
        ]);
        if let Some(k) = fault {
            c.env("FLAPSTACK_FAULT_POINT", k.to_string());
        }
        c.output().unwrap()
    };
    let refs: Vec<(u64, PathBuf)> = [3000u64, 5000]
        .iter()
        .map(|&n| {
            let d = tmp.path().join(format!("ref{n}"));
            assert!(run(n, &d, None).status.success());
            (n, d.join("linear_stack"))
        })
        .collect();
    // report.html, summary.json, measures.csv: staging, each file, the exchange.
    let points = flapstack::report::fs::fault_points(3);
    for k in 1..=points {
        let out = tmp.path().join(format!("k{k}"));
        let dir = out.join("linear_stack");
        assert!(run(3000, &out, None).status.success());
        std::fs::write(dir.join("trade.csv"), b"kept\n").unwrap();
        let killed = run(5000, &out, Some(k));
        assert!(
            !killed.status.success(),
            "fault point {k} did not stop the run"
        );
        let got = set_of(&dir, &refs);
        let want = if k < points { 3000 } else { 5000 };
        assert_eq!(got, vec![Some(want); 3], "fault point {k}");
        assert_eq!(std::fs::read(dir.join("trade.csv")).unwrap(), b"kept\n");
        // The next run removes what the killed one left beside the folder.
        assert!(run(5000, &out, None).status.success());
        assert_eq!(set_of(&dir, &refs), vec![Some(5000); 3], "fault point {k}");
        assert_eq!(names(&out), [".linear_stack.lock", "linear_stack"]);
        assert_eq!(
            names(&dir),
            ["measures.csv", "report.html", "summary.json", "trade.csv"]
        );
    }
}

#[test]
fn concurrent_runs_into_one_folder_leave_one_complete_set() {
    let tmp = tempfile::tempdir().unwrap();
    let refs: Vec<(u64, PathBuf)> = [3000u64, 5000]
        .iter()
        .map(|&n| {
            let d = tmp.path().join(format!("ref{n}"));
            ok(&[
                "run",
                STACK,
                "--samples",
                "3000",
                "--seed",
                &n.to_string(),
                "--out",
                s(&d),
            ]);
            (n, d.join("linear_stack"))
        })
        .collect();
    let out = tmp.path().join("both");
    for _ in 0..3 {
        let children: Vec<_> = [3000u64, 5000]
            .iter()
            .map(|n| {
                bin()
                    .args([
                        "run",
                        STACK,
                        "--samples",
                        "3000",
                        "--seed",
                        &n.to_string(),
                        "--out",
                        s(&out),
                    ])
                    .stdout(Stdio::null())
                    .stderr(Stdio::null())
                    .spawn()
                    .unwrap()
            })
            .collect();
        for mut c in children {
            assert!(c.wait().unwrap().success());
        }
        let got = set_of(&out.join("linear_stack"), &refs);
        assert!(
            got[0].is_some() && got.iter().all(|g| *g == got[0]),
            "{got:?}"
        );
    }
}

#[test]
fn shards_run_at_once_into_one_folder_all_keep_their_partial() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("sh");
    let children: Vec<_> = (1..=3)
        .map(|i| {
            bin()
                .args([
                    "run",
                    STACK,
                    "--samples",
                    "140000",
                    "--shard",
                    &format!("{i}/3"),
                    "--out",
                    s(&out),
                ])
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .unwrap()
        })
        .collect();
    for mut c in children {
        assert!(c.wait().unwrap().success());
    }
    let dir = out.join("linear_stack");
    assert_eq!(
        names(&dir),
        [
            "partial-1-of-3.json",
            "partial-2-of-3.json",
            "partial-3-of-3.json"
        ]
    );
    let parts: Vec<PathBuf> = (1..=3)
        .map(|i| dir.join(format!("partial-{i}-of-3.json")))
        .collect();
    let m = tmp.path().join("m");
    ok(&[
        "merge",
        STACK,
        s(&parts[0]),
        s(&parts[1]),
        s(&parts[2]),
        "--out",
        s(&m),
    ]);
}

#[test]
fn a_second_writer_waits_for_the_folder_lock() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("r");
    ok(&["run", STACK, "--samples", "3000", "--out", s(&out)]);
    let dir = out.join("linear_stack");
    let before = std::fs::read(dir.join("summary.json")).unwrap();
    let lock = std::fs::File::open(out.join(".linear_stack.lock")).unwrap();
    lock.lock().unwrap();
    let mut child = bin()
        .args(["run", STACK, "--samples", "5000", "--out", s(&out)])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = std::io::BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    loop {
        line.clear();
        assert!(err.read_line(&mut line).unwrap() > 0, "no waiting message");
        if line.contains("waiting for its lock") {
            break;
        }
    }
    assert!(line.contains(".linear_stack.lock"), "{line}");
    assert_eq!(std::fs::read(dir.join("summary.json")).unwrap(), before);
    lock.unlock().unwrap();
    assert!(child.wait().unwrap().success());
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(v["samples"], 5000);
    assert_ne!(std::fs::read(dir.join("summary.json")).unwrap(), before);
}

#[test]
fn the_output_folder_is_checked_before_the_study() {
    let tmp = tempfile::tempdir().unwrap();
    let blocker = tmp.path().join("file");
    std::fs::write(&blocker, b"").unwrap();
    // 10^9 samples would take many minutes: the refusal comes first.
    let t0 = std::time::Instant::now();
    let err = fails(&[
        "run",
        STACK,
        "--samples",
        "1000000000",
        "--out",
        s(&blocker),
    ]);
    assert!(t0.elapsed().as_secs() < 30, "{:?}", t0.elapsed());
    assert!(err.contains(s(&blocker)), "{err}");
}

/// The one-block assembly of `tests/memory.rs` with a measure name given.
fn one_block(name: &str) -> String {
    format!(
        r#"
[assembly]
name = "one_block"
description = "One fixed block, a profile tolerance on its top; the measure is its height"

[[part]]
name = "block"
datums = ["bottom", "back", "left"]
feature = [
  {{ name = "bottom", kind = "plane", origin = "0, 0, 0 mm", normal = [0, 0, -1] }},
  {{ name = "back", kind = "plane", origin = "0, 0, 0 mm", normal = [-1, 0, 0] }},
  {{ name = "left", kind = "plane", origin = "0, 0, 0 mm", normal = [0, -1, 0] }},
  {{ name = "top", kind = "plane", origin = "10, 10, 20 mm", normal = [0, 0, 1] }},
]
tolerance = [{{ feature = "top", kind = "profile", value = "0.10 mm", datums = "A" }}]

[[move]]
kind = "fixed"
part = "block"

[[measure]]
name = {name}
kind = "distance"
from = "block.bottom"
to = "block.top"
direction = [0, 0, 1]
lsl = "19.95 mm"
usl = "20.05 mm"
"#
    )
}

#[test]
fn measure_names_with_commas_quotes_newlines_or_formulas_stay_in_their_csv_cell() {
    let tmp = tempfile::tempdir().unwrap();
    let hostile = "=HYPERLINK(\"x\"),a\nb";
    let f = tmp.path().join("one.toml");
    std::fs::write(&f, one_block(&format!("{hostile:?}"))).unwrap();
    let out = tmp.path().join("r");
    let samples = tmp.path().join("samples.csv");
    ok(&[
        "run",
        s(&f),
        "--samples",
        "1000",
        "--out",
        s(&out),
        "--samples-out",
        s(&samples),
    ]);
    let read = |p: &Path| {
        let mut r = csv::ReaderBuilder::new()
            .has_headers(false)
            .from_path(p)
            .unwrap();
        r.records().map(|r| r.unwrap()).collect::<Vec<_>>()
    };
    let m = read(&out.join("one_block/measures.csv"));
    assert_eq!(m.len(), 2);
    assert_eq!(m[0].len(), m[1].len());
    assert_eq!(&m[1][0], format!("'{hostile}"));
    let rows = read(&samples);
    assert_eq!(rows.len(), 1001);
    assert!(rows.iter().all(|r| r.len() == 2));
    // The header states each column's unit (SI), after the name.
    assert_eq!(&rows[0][0], "sample");
    assert_eq!(&rows[0][1], format!("'{hostile} [m]"));
    assert_eq!(&rows[1000][0], "999");
    let h: f64 = rows[500][1].parse().unwrap();
    assert!((h - 0.020).abs() < 1e-4, "{h}");
}

#[test]
fn command_line_counts_are_bounded_and_negative_values_named() {
    let err = fails(&["run", STACK, "--threads", "10000"]);
    assert!(err.contains("10000 threads: at most"), "{err}");
    let err = fails(&["run", STACK, "--samples", "-5"]);
    assert!(err.contains("must be positive, got -5"), "{err}");
    let err = fails(&["run", STACK, "--seed", "-1"]);
    assert!(err.contains("must be positive, got -1"), "{err}");
    let err = fails(&["run", STACK, "--samples", "9200000000000000000"]);
    assert!(err.contains("at most 10^12"), "{err}");
    let err = fails(&["trade", STACK, "--vary", "limit=1kN,2kN", "--threads", "-2"]);
    assert!(err.contains("must be positive, got -2"), "{err}");
}

/// Peak RSS (bytes) that `run` reports for `samples` samples written to `--samples-out`.
fn peak_with_samples_out(file: &Path, samples: u64) -> u64 {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("r");
    let csv = tmp.path().join("s.csv");
    ok(&[
        "run",
        s(file),
        "--samples",
        &samples.to_string(),
        "--threads",
        "2",
        "--out",
        s(&out),
        "--samples-out",
        s(&csv),
    ]);
    let lines = std::io::BufReader::new(std::fs::File::open(&csv).unwrap())
        .lines()
        .count();
    assert_eq!(lines as u64, samples + 1);
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("one_block/summary.json")).unwrap())
            .unwrap();
    v["timing"]["peak_rss_bytes"].as_u64().unwrap()
}

#[test]
fn samples_out_is_streamed_not_kept_in_memory() {
    if !Path::new("/proc/self/status").exists() {
        return; // peak RSS is read from Linux /proc
    }
    let tmp = tempfile::tempdir().unwrap();
    let f = tmp.path().join("one.toml");
    std::fs::write(&f, one_block("\"height\"")).unwrap();
    // 2e6 rows of about 30 bytes: 60 MB if they were kept.
    let small = peak_with_samples_out(&f, 20_000);
    let large = peak_with_samples_out(&f, 2_000_000);
    eprintln!("peak RSS with --samples-out: {small} B at 2e4 samples, {large} B at 2e6");
    assert!(
        (large as f64) < small as f64 * 1.1 + 8e6,
        "peak RSS {small} B at 2e4 samples, {large} B at 2e6"
    );
}

#[test]
fn a_measure_out_of_spec_in_every_sample_with_zero_sigma_is_reported_as_failing() {
    let tmp = tempfile::tempdir().unwrap();
    // The tolerance is on a face the measure does not read: the height is exactly 20 mm in
    // every sample, below its LSL of 25 mm.
    let text = one_block("\"height\"")
        .replace(
            "tolerance = [{ feature = \"top\"",
            "tolerance = [{ feature = \"left\"",
        )
        .replace("lsl = \"19.95 mm\"", "lsl = \"25 mm\"")
        .replace("usl = \"20.05 mm\"", "usl = \"26 mm\"");
    let f = tmp.path().join("one.toml");
    std::fs::write(&f, text).unwrap();
    let out = tmp.path().join("r");
    ok(&["run", s(&f), "--samples", "1000", "--out", s(&out)]);
    let html = std::fs::read_to_string(out.join("one_block/report.html")).unwrap();
    assert!(html.contains("✗ out of limits, zero sigma"), "row verdict");
    // "Characteristics below Cpk 1.33": this one, not "0 of 0".
    assert!(
        html.contains("<div class=\"big\">1 of 1</div>"),
        "verdict count"
    );
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("one_block/summary.json")).unwrap())
            .unwrap();
    assert_eq!(v["measures"][0]["mc"]["below_lsl"], 1000);
}

#[test]
fn check_runs_what_run_would_and_names_the_line() {
    let tmp = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(STACK)).unwrap();
    let f = tmp.path().join("linear_stack.toml");
    std::fs::write(&f, text.replacen("\"0.06 mm\"", "\"1e308 mm\"", 1)).unwrap();
    let err = fails(&["check", s(&f)]);
    assert!(err.contains(&format!("{}:80:", s(&f))), "{err}");
    let err = fails(&["run", s(&f), "--samples", "100"]);
    assert!(err.contains(&format!("{}:80:", s(&f))), "{err}");
    ok(&["check", STACK]);
}

#[test]
fn two_files_of_one_name_do_not_replace_each_others_results() {
    let tmp = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(root().join(STACK)).unwrap();
    let file = |d: &str| {
        let dir = tmp.path().join(d);
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("linear_stack.toml");
        std::fs::write(&p, &text).unwrap();
        p.canonicalize().unwrap()
    };
    let (a, b) = (file("a"), file("b"));
    let out = tmp.path().join("out");
    let summary = out.join("linear_stack/summary.json");
    ok(&["run", s(&a), "--samples", "2000", "--out", s(&out)]);
    // The file is named from the report folder, so a tree moved whole keeps its reports.
    assert_eq!(json(&summary)["source_file"], "../../a/linear_stack.toml");
    let before = std::fs::read(&summary).unwrap();
    // The other file of the same name is refused before its study, naming both files.
    let err = fails(&["run", s(&b), "--samples", "3000", "--out", s(&out)]);
    assert!(err.contains(s(&a)) && err.contains(s(&b)), "{err}");
    assert!(
        err.contains("`linear_stack`") && err.contains("--out"),
        "{err}"
    );
    assert_eq!(std::fs::read(&summary).unwrap(), before);
    // So is its merge: the partial of a one-shard run, merged into the same folder.
    let elsewhere = tmp.path().join("elsewhere");
    ok(&[
        "run",
        s(&b),
        "--samples",
        "2000",
        "--shard",
        "1/1",
        "--out",
        s(&elsewhere),
    ]);
    let partial = elsewhere.join("linear_stack/partial-1-of-1.json");
    let err = fails(&["merge", s(&b), s(&partial), "--out", s(&out)]);
    assert!(err.contains(s(&a)) && err.contains(s(&b)), "{err}");
    assert_eq!(std::fs::read(&summary).unwrap(), before);
    // The same file, also by another path to it, replaces its own results as before.
    let again = tmp.path().join("a/../a/linear_stack.toml");
    ok(&["run", s(&again), "--samples", "3000", "--out", s(&out)]);
    assert_eq!(json(&summary)["samples"], 3000);
    assert_eq!(json(&summary)["source_file"], "../../a/linear_stack.toml");
    // Under another report root the other file has its own folder.
    ok(&["merge", s(&b), s(&partial), "--out", s(&elsewhere)]);
    assert_eq!(
        json(&elsewhere.join("linear_stack/summary.json"))["source_file"],
        "../../b/linear_stack.toml"
    );
}

#[test]
fn sweep_and_trade_refuse_the_report_folder_of_another_file_of_one_name() {
    let tmp = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(root().join("assemblies/force_only_jam.toml")).unwrap();
    let csv = root().join("assemblies/paper_table1_stiffness_kN_per_m.csv");
    let file = |d: &str| {
        let dir = tmp.path().join(d);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::copy(&csv, dir.join("paper_table1_stiffness_kN_per_m.csv")).unwrap();
        let p = dir.join("force_only_jam.toml");
        std::fs::write(&p, &text).unwrap();
        p.canonicalize().unwrap()
    };
    let (a, b) = (file("a"), file("b"));
    let out = tmp.path().join("out");
    ok(&["run", s(&a), "--samples", "2000", "--out", s(&out)]);
    let folder = out.join("force_only_jam");
    let listing = || {
        let mut v: Vec<String> = std::fs::read_dir(&folder)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    };
    let before = listing();
    for args in [
        vec!["sweep", s(&b), "--out", s(&out)],
        vec![
            "trade",
            s(&b),
            "--vary",
            "limit=3kN,3.5kN",
            "--samples",
            "2000",
            "--out",
            s(&out),
        ],
    ] {
        let err = fails(&args);
        assert!(
            err.contains(s(&a)) && err.contains(s(&b)) && err.contains("--out"),
            "{args:?}: {err}"
        );
        assert_eq!(
            listing(),
            before,
            "{args:?} wrote into the other file's folder"
        );
    }
    // The file whose results the folder holds sweeps into it as before.
    ok(&["sweep", s(&a), "--out", s(&out)]);
    assert!(listing().contains(&"sweep.svg".to_string()));
    // A folder that holds only a trade names its file too (trade.json `source_file`): the
    // other file's run is refused there.
    let traded = tmp.path().join("traded");
    ok(&[
        "trade",
        s(&a),
        "--vary",
        "limit=3kN,3.5kN",
        "--samples",
        "2000",
        "--out",
        s(&traded),
    ]);
    let trade_json = traded.join("force_only_jam/trade.json");
    assert_eq!(
        json(&trade_json)["source_file"],
        "../../a/force_only_jam.toml"
    );
    let err = fails(&["run", s(&b), "--samples", "2000", "--out", s(&traded)]);
    assert!(err.contains(s(&a)) && err.contains(s(&b)), "{err}");
    assert!(!traded.join("force_only_jam/summary.json").exists());
}
