//! Inputs of a hostile test that gave a wrong answer with exit code 0, or a rough one: each is
//! refused naming file, line and field, or answered saying what was left out.

mod cli_common;

use cli_common::{bin, exec, fails, ok, root, s};
use std::path::{Path, PathBuf};

/// A shipped file's text.
fn shipped(name: &str) -> String {
    std::fs::read_to_string(root().join("assemblies").join(name)).unwrap()
}

/// `text` written as `name` in `dir`, its path returned.
fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

const PANEL_CSV: &str = "paper_table1_stiffness_kN_per_m.csv";

/// The force-only jam model and its panel CSV copied to `dir`; the CSV's path.
fn force_only_jam_in(dir: &Path) -> (PathBuf, PathBuf) {
    let toml = write(dir, "force_only_jam.toml", &shipped("force_only_jam.toml"));
    let csv = write(dir, PANEL_CSV, &shipped(PANEL_CSV));
    (toml, csv)
}

/// The panel CSV with its first stiffness entry changed by 10 % (a different panel, the same
/// DOFs and the same assembly file text).
fn edit_panel(csv: &Path) {
    let text = std::fs::read_to_string(csv).unwrap();
    let edited = text.replacen("62925.2", "69217.7", 2);
    assert_ne!(edited, text);
    std::fs::write(csv, edited).unwrap();
}

#[test]
fn merge_refuses_shards_computed_with_another_panel_file_and_names_it() {
    let tmp = tempfile::tempdir().unwrap();
    let (toml, csv) = force_only_jam_in(tmp.path());
    let out = tmp.path().join("o");
    let shard = |i: u32| {
        ok(&[
            "run",
            s(&toml),
            "--samples",
            "131072",
            "--shard",
            &format!("{i}/2"),
            "--out",
            s(&out),
            "--quiet",
        ])
    };
    shard(1);
    edit_panel(&csv);
    shard(2);
    let part = |i: u32| out.join(format!("force_only_jam/partial-{i}-of-2.json"));
    let m = tmp.path().join("m");
    // The assembly file is the same text: the panel file it reads is what differs.
    let err = fails(&["merge", s(&toml), s(&part(1)), s(&part(2)), "--out", s(&m)]);
    assert!(err.contains(s(&part(1))), "{err}");
    assert!(err.contains(PANEL_CSV) && err.contains("differs"), "{err}");
    assert!(!m.join("force_only_jam").exists());
    // With the panel of shard 1 back, shard 2 is the one named.
    std::fs::write(&csv, shipped(PANEL_CSV)).unwrap();
    let err = fails(&["merge", s(&toml), s(&part(1)), s(&part(2)), "--out", s(&m)]);
    assert!(
        err.contains(s(&part(2))) && err.contains(PANEL_CSV),
        "{err}"
    );
    // Rerun on the files as they stand, the shards merge.
    shard(2);
    ok(&["merge", s(&toml), s(&part(1)), s(&part(2)), "--out", s(&m)]);
    assert!(m.join("force_only_jam/summary.json").exists());
}

#[test]
fn trade_merge_refuses_tasks_computed_with_another_panel_file_and_names_it() {
    let tmp = tempfile::tempdir().unwrap();
    let (toml, csv) = force_only_jam_in(tmp.path());
    let out = tmp.path().join("o");
    let trade = |extra: &[&str]| {
        let mut args = vec![
            "trade",
            s(&toml),
            "--vary",
            "limit=2kN,3kN",
            "--samples",
            "2048",
            "--out",
            s(&out),
        ];
        args.extend(extra);
        args.iter().map(|a| a.to_string()).collect::<Vec<_>>()
    };
    let run = |extra: &[&str]| {
        let args = trade(extra);
        exec(&args.iter().map(String::as_str).collect::<Vec<_>>())
    };
    assert!(run(&["--shard", "1/2"]).status.success());
    edit_panel(&csv);
    assert!(run(&["--shard", "2/2"]).status.success());
    let dir = out.join("force_only_jam");
    let (p1, p2) = (
        dir.join("trade-partial-1-of-2.json"),
        dir.join("trade-partial-2-of-2.json"),
    );
    let merged = run(&["--merge", s(&p1), "--merge", s(&p2)]);
    let err = String::from_utf8_lossy(&merged.stderr);
    assert!(!merged.status.success(), "merged: {err}");
    assert!(
        err.contains(s(&p1)) && err.contains(PANEL_CSV) && err.contains("differs"),
        "{err}"
    );
    assert!(!dir.join("trade.json").exists());
}

/// The force-only jam model with `lines` added to its `[mechanism.inputs]` (and a
/// pure-number variation `k` with its measure `k_m` before the mechanism).
fn coupled(dir: &Path, lines: &str) -> PathBuf {
    let text = shipped("force_only_jam.toml")
        .replacen(
            "[mechanism]\n",
            "[[variation]]\nname = \"k\"\nkind = \"scalar\"\nnominal = 1.0\nvalue = 0.05\n\n\
             [[measure]]\nname = \"k_m\"\nkind = \"variation\"\nvariation = \"k\"\n\n[mechanism]\n",
            1,
        )
        .replace(
            "[mechanism.inputs]\n",
            &format!("[mechanism.inputs]\n{lines}\n"),
        );
    write(dir, "force_only_jam.toml", &text)
}

#[test]
fn coupling_measures_are_checked_for_their_dimension() {
    let tmp = tempfile::tempdir().unwrap();
    write(tmp.path(), PANEL_CSV, &shipped(PANEL_CSV));
    // The pure-number scale is accepted; the study runs.
    let good = coupled(tmp.path(), "stiffness_scale = \"k_m\"");
    ok(&["check", s(&good)]);
    // An angle measure as the stiffness scale was read as its value in radians.
    let cases = [
        (
            "stiffness_scale = \"track1_angle\"",
            "mechanism.inputs.stiffness_scale",
            "pure-number",
        ),
        (
            "flight_misalign = \"k_m\"",
            "mechanism.inputs.flight_misalign",
            "an angle measure",
        ),
        (
            "offset = [\"track1_angle\", \"track2_angle\", \"track3_angle\", \"track4_angle\"]",
            "mechanism.inputs.offset",
            "a length measure",
        ),
    ];
    for (line, field, need) in cases {
        let p = coupled(tmp.path(), line);
        let err = fails(&["check", s(&p)]);
        let at = format!("{}:", s(&p));
        assert!(
            err.contains(&at) && err.contains(field) && err.contains(need),
            "{line}: {err}"
        );
        assert!(fails(&["run", s(&p), "--samples", "100"]).contains(field));
    }
    // A misalignment given a pure number (the force_only_jam file's own list with one swapped).
    let text = shipped("force_only_jam.toml")
        .replace("misalign = [\"track1_angle\",", "misalign = [\"k_m\",");
    let text = text.replacen(
        "[mechanism]\n",
        "[[variation]]\nname = \"k\"\nkind = \"scalar\"\nnominal = 1.0\nvalue = 0.05\n\n\
         [[measure]]\nname = \"k_m\"\nkind = \"variation\"\nvariation = \"k\"\n\n[mechanism]\n",
        1,
    );
    let p = write(tmp.path(), "force_only_jam.toml", &text);
    let err = fails(&["check", s(&p)]);
    assert!(
        err.contains("mechanism.inputs.misalign") && err.contains("is a pure number"),
        "{err}"
    );
}

/// The gap stack with its housing contributor given `extra` keys.
fn gap_with(dir: &Path, housing: &str) -> PathBuf {
    let text = shipped("gap_stack.toml").replace(
        "{ name = \"housing\", nominal = 50, tol = 0.10 }",
        &format!("{{ name = \"housing\", nominal = 50, {housing} }}"),
    );
    write(dir, "gap_stack.toml", &text)
}

#[test]
fn stack_numbers_and_sigma_levels_are_range_checked() {
    let tmp = tempfile::tempdir().unwrap();
    let cases = [
        ("tol = 1e300", "contributors[0].tol", "out of range"),
        ("tol = 2e7", "contributors[0].tol", "at most 10 km"),
        (
            "tol = 0.1, sigma_level = 1e-300",
            "contributors[0].sigma_level",
            "from 0.5 to 10",
        ),
        (
            "tol = 0.1, sigma_level = 1e300",
            "contributors[0].sigma_level",
            "from 0.5 to 10",
        ),
    ];
    for (keys, field, why) in cases {
        let p = gap_with(tmp.path(), keys);
        let err = fails(&["check", s(&p)]);
        assert!(
            err.contains(&format!("{}:", s(&p))) && err.contains(field) && err.contains(why),
            "{keys}: {err}"
        );
    }
    // A nominal of 1e300 in the chain's unit (mm) is as far out of range.
    let text = shipped("gap_stack.toml").replace("nominal = 45,", "nominal = 1e300,");
    let p = write(tmp.path(), "gap_stack.toml", &text);
    assert!(fails(&["check", s(&p)]).contains("contributors[1].nominal"));
    // The ends of the range are accepted.
    for level in ["0.5", "10"] {
        let p = gap_with(tmp.path(), &format!("tol = 0.1, sigma_level = {level}"));
        ok(&["check", s(&p)]);
    }
}

#[test]
fn a_truncated_normal_with_a_tiny_sigma_level_is_refused_at_once() {
    let tmp = tempfile::tempdir().unwrap();
    let p = gap_with(
        tmp.path(),
        "tol = 0.1, dist = \"truncated_normal\", sigma_level = 1e-3",
    );
    let t0 = std::time::Instant::now();
    let err = fails(&["check", s(&p)]);
    assert!(
        t0.elapsed().as_secs_f64() < 5.0,
        "check took {:?}",
        t0.elapsed()
    );
    assert!(
        err.contains("contributors[0].sigma_level") && err.contains("from 0.5 to 10"),
        "{err}"
    );
    // The same in a part's tolerance (the tolerance model's reader).
    let text = shipped("linear_stack.toml").replacen(
        "dist = \"uniform\",",
        "dist = \"truncated_normal\", sigma_level = 0.001,",
        1,
    );
    let p = write(tmp.path(), "linear_stack.toml", &text);
    let err = fails(&["check", s(&p)]);
    assert!(
        err.contains(".sigma_level") && err.contains("from 0.5 to 10"),
        "{err}"
    );
    // At the lower end the rejection sampler draws about 2.6 normals a value: the study
    // of the file's samples runs.
    let p = gap_with(
        tmp.path(),
        "tol = 0.1, dist = \"truncated_normal\", sigma_level = 0.5",
    );
    ok(&["check", s(&p)]);
}

#[test]
fn check_refuses_a_file_with_nothing_to_run() {
    let tmp = tempfile::tempdir().unwrap();
    let p = write(
        tmp.path(),
        "empty.toml",
        "[assembly]\nname = \"empty\"\ndescription = \"nothing\"\n",
    );
    let err = fails(&["check", s(&p)]);
    assert!(
        err.contains(s(&p)) && err.contains("nothing to run"),
        "{err}"
    );
    // What check refuses, run, solve and sweep refuse too.
    for cmd in ["run", "solve", "sweep"] {
        fails(&[cmd, s(&p)]);
    }
}

/// The staging folders beside `root`'s report folders.
fn staging_in(root: &Path) -> Vec<String> {
    std::fs::read_dir(root)
        .map(|d| {
            d.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.contains(".new-"))
                .collect()
        })
        .unwrap_or_default()
}

#[test]
fn a_run_that_fails_on_a_full_disk_removes_its_staging_folder() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("o");
    let file = "assemblies/gap_stack.toml";
    let run = |fault: Option<&str>| {
        let mut c = bin();
        c.args(["run", file, "--samples", "5000", "--out", s(&out)]);
        if let Some(f) = fault {
            c.env("FLAPSTACK_FAULT_POINT", f);
        }
        c.output().unwrap()
    };
    // Into a new folder and into one holding an earlier set: every commit point fails in turn.
    for earlier in [false, true] {
        let _ = std::fs::remove_dir_all(&out);
        if earlier {
            assert!(run(None).status.success());
        }
        let before = std::fs::read(out.join("gap_stack/summary.json")).ok();
        for k in 1..=3 {
            let o = run(Some(&format!("full:{k}")));
            let err = String::from_utf8_lossy(&o.stderr);
            assert!(!o.status.success(), "full:{k} succeeded");
            assert!(err.contains("No space left on device"), "{err}");
            assert_eq!(staging_in(&out), Vec::<String>::new(), "full:{k}");
            assert_eq!(
                std::fs::read(out.join("gap_stack/summary.json")).ok(),
                before,
                "full:{k}"
            );
        }
    }
}

#[test]
fn progress_goes_to_a_log_as_plain_lines_and_quiet_turns_it_off() {
    let run = |quiet: bool| {
        let tmp = tempfile::tempdir().unwrap();
        let mut c = bin();
        c.args([
            "run",
            "assemblies/gap_stack.toml",
            "--samples",
            "300000",
            "--out",
            s(tmp.path()),
        ]);
        if quiet {
            c.arg("--quiet");
        }
        // stderr is a pipe here, as in a Slurm task; a line at every report.
        let o = c.env("FLAPSTACK_PROGRESS_EVERY_S", "0").output().unwrap();
        assert!(o.status.success());
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let err = run(false);
    let lines: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("progress: "))
        .collect();
    assert!(!lines.is_empty(), "{err}");
    for l in &lines {
        assert!(
            l.contains(" s elapsed, ")
                && l.contains(" of 300000 samples")
                && l.contains("samples/s"),
            "{l}"
        );
    }
    // The samples done never decrease and the last report is the whole run.
    let done: Vec<u64> = lines
        .iter()
        .map(|l| {
            l.split(" s elapsed, ")
                .nth(1)
                .unwrap()
                .split(' ')
                .next()
                .unwrap()
                .parse()
                .unwrap()
        })
        .collect();
    assert!(done.windows(2).all(|w| w[0] <= w[1]), "{done:?}");
    assert_eq!(*done.last().unwrap(), 300000);
    assert!(!run(true).contains("progress: "));
}

/// The shipped flap (and the files it reads) copied to `dir` with `edit` applied to its text.
fn flap_with(dir: &Path, edit: impl Fn(&str) -> String) -> PathBuf {
    for f in ["fowler_flap_no_tooling.toml", PANEL_CSV] {
        write(dir, f, &shipped(f));
    }
    let text = shipped("fowler_flap.toml");
    let edited = edit(&text);
    assert_ne!(edited, text);
    write(dir, "fowler_flap.toml", &edited)
}

#[test]
fn samples_that_cannot_be_assembled_are_counted_and_explained() {
    let tmp = tempfile::tempdir().unwrap();
    // One tool bush axis typed [100000, 0, 1]: the false flap cannot be located on some samples.
    let p = flap_with(tmp.path(), |t| {
        t.replacen(
            "{ name = \"bush1_1\", kind = \"hole\", origin = \"-50, 200, 0 mm\", axis = [0, 0, 1]",
            "{ name = \"bush1_1\", kind = \"hole\", origin = \"-50, 200, 0 mm\", axis = [100000, 0, 1]",
            1,
        )
    });
    let out = exec(&["check", s(&p)]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("warning:") && err.contains("cannot be assembled"),
        "{err}"
    );
    let dir = tmp.path().join("o");
    let out = ok(&[
        "run",
        s(&p),
        "--samples",
        "8192",
        "--out",
        s(&dir),
        "--quiet",
    ]);
    // The terminal's verdict says how many samples were used and why some were left out.
    let verdict: Vec<&str> = out
        .lines()
        .skip_while(|l| *l != "verdict:")
        .take_while(|l| !l.is_empty())
        .collect();
    assert!(verdict.len() > 1, "{out}");
    let left: Vec<&&str> = verdict.iter().filter(|l| l.contains("left out")).collect();
    assert!(
        left.iter().any(|l| l.contains("computed on n = ")),
        "{verdict:#?}"
    );
    assert!(
        left.iter()
            .any(|l| l.contains("cannot be assembled") && l.contains("step ")),
        "{verdict:#?}"
    );
    // summary.json: for every output listed, n + left out is the run's samples, and n is the
    // count the output's statistics hold.
    let j = cli_common::json(&dir.join("fowler_flap/summary.json"));
    let lo = &j["left_out"];
    let outputs = lo["outputs"].as_array().unwrap();
    assert!(!outputs.is_empty());
    for o in outputs {
        let (n, l) = (o["n"].as_u64().unwrap(), o["left_out"].as_u64().unwrap());
        assert_eq!(n + l, 8192, "{o}");
        assert!(l > 0);
        if let Some(m) = j["measures"]
            .as_array()
            .unwrap()
            .iter()
            .find(|m| m["name"] == o["name"])
        {
            assert_eq!(m["mc"]["capability"]["n"].as_u64(), Some(n), "{o}");
        }
    }
    // The probe examined the run's first samples: its failures are at most those left out,
    // and every failure is among the reasons given.
    let (probe, failed) = (
        lo["probe_samples"].as_u64().unwrap(),
        lo["probe_unassembled"].as_u64().unwrap(),
    );
    assert_eq!(probe, 4096);
    assert!(failed > 0 && failed <= outputs[0]["left_out"].as_u64().unwrap());
    let listed: u64 = lo["reasons"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r[1].as_u64().unwrap())
        .sum::<u64>()
        + lo["other_reasons"].as_u64().unwrap();
    assert_eq!(listed, failed);
    let html = std::fs::read_to_string(dir.join("fowler_flap/report.html")).unwrap();
    assert!(html.contains("Samples left out") && html.contains("cannot be assembled"));
    // The shipped file leaves nothing out and says nothing about it.
    let clean = tmp.path().join("c");
    let out = ok(&[
        "run",
        "assemblies/gap_stack.toml",
        "--samples",
        "5000",
        "--out",
        s(&clean),
    ]);
    assert!(!out.contains("left out"), "{out}");
    assert!(cli_common::json(&clean.join("gap_stack/summary.json"))["left_out"].is_null());
}

/// The warnings `check` prints for `p`.
fn check_warnings(p: &Path) -> String {
    let out = exec(&["check", s(p)]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn implausible_geometry_is_warned_about_with_its_threshold() {
    let tmp = tempfile::tempdir().unwrap();
    // The shipped flap raises none of these warnings.
    let base = flap_with(tmp.path(), |t| t.replacen("# ", "#  ", 1));
    let clean = check_warnings(&base);
    for w in [
        "deg an orientation",
        "a drawing plausibly",
        "deg/m a part",
        "off the line",
        "from the direction",
    ] {
        assert!(!clean.contains(w), "{clean}");
    }
    let cases: [(&str, &str, &str, &str); 5] = [
        // An orientation tilt of 1e6 deg.
        (
            "{ feature = \"sup1_face\", kind = \"orientation\", value = \"0.3 mm\", length = \"100 mm\"",
            "{ feature = \"sup1_face\", kind = \"orientation\", angle = \"1e6 deg\"",
            ".tolerance",
            "more than the 10 deg an orientation zone",
        ),
        // A twist rate of 1e6 deg/m.
        (
            "value = \"0.02 deg/m\"",
            "value = \"1e6 deg/m\"",
            "variation `jack_twist`",
            "more than the 10 deg/m",
        ),
        // A roller position tolerance of 0.5 m.
        (
            "{ feature = \"roller1\", kind = \"position\", value = \"0.5 mm\"",
            "{ feature = \"roller1\", kind = \"position\", value = \"500 mm\"",
            "part `panel`.tolerance",
            "more than the 100 mm",
        ),
        // A pretension measured along its track.
        (
            "roller = \"panel.roller1\"\ntrack = \"track1.path\"\nnormal = [0, 0, 1]",
            "roller = \"panel.roller1\"\ntrack = \"track1.path\"\nnormal = [1, 0, 0.01]",
            "pretension `roller1`.normal",
            "less than 45 deg",
        ),
        // A pretension paired with a track 1.6 m away.
        (
            "roller = \"panel.roller1\"\ntrack = \"track1.path\"",
            "roller = \"panel.roller1\"\ntrack = \"track2.path\"",
            "pretension `roller1`.track",
            "more than 5 roller diameters",
        ),
    ];
    for (from, to, field, threshold) in cases {
        let p = flap_with(tmp.path(), |t| t.replacen(from, to, 1));
        let err = check_warnings(&p);
        let line = err
            .lines()
            .find(|l| l.contains(field) && l.contains(threshold))
            .unwrap_or_else(|| panic!("{to}: {err}"));
        assert!(
            line.starts_with("warning: ") && line.contains(&format!("{}:", s(&p))),
            "{line}"
        );
    }
    // A roller size tolerance below its diameter leaves no roller: refused.
    let p = flap_with(tmp.path(), |t| {
        t.replacen(
            "{ feature = \"roller1\", kind = \"size\", plus = \"0 mm\", minus = \"0.02 mm\" }",
            "{ feature = \"roller1\", kind = \"size\", plus = \"0 mm\", minus = \"31 mm\" }",
            1,
        )
    });
    let err = fails(&["check", s(&p)]);
    assert!(
        err.contains("pretension `roller1`.roller")
            && err.contains("minimum diameter of -1.0000 mm"),
        "{err}"
    );
}
