//! Notes versus warnings: facts about the input (features passed from tools, a published
//! table's rounding within its size, a free rotation kept at nominal) are notes, listed by
//! `check` and in summary.json and the report; what a user should act on stays a warning,
//! printed before every command's output.

use std::path::Path;
use std::process::Output;

use flapstack::input::Severity;

mod cli_common;
use cli_common::{root, succeeds};

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn the_shipped_flap_prints_no_warning_and_one_line_about_its_notes() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().to_str().unwrap();
    for file in [
        "assemblies/fowler_flap.toml",
        "assemblies/fowler_flap_no_tooling.toml",
    ] {
        let o = succeeds(&["run", file, "--samples", "4096", "--out", out]);
        let err = stderr(&o);
        assert!(
            !err.lines().any(|l| l.starts_with("warning:")),
            "{file}: {err}"
        );
        let notes: Vec<&str> = err.lines().filter(|l| l.contains("notes")).collect();
        assert_eq!(
            notes,
            [format!(
                "{} notes about the input: see `flapstack check {file}`",
                flapstack::input::load(&root().join(file))
                    .unwrap()
                    .notes()
                    .count()
            )],
            "{file}: {err}"
        );
        // The notes are not repeated before the output.
        assert!(!err.contains("passed from tools"), "{err}");
        assert!(!stdout(&o).contains("note:"));
    }
    // The sweep and solve commands load the file the same way.
    let o = succeeds(&["sweep", "assemblies/fowler_flap.toml", "--out", out]);
    assert!(!stderr(&o).lines().any(|l| l.starts_with("warning:")));
}

#[test]
fn check_lists_the_notes_with_their_severity() {
    let o = succeeds(&["check", "assemblies/fowler_flap.toml"]);
    let text = stdout(&o);
    let notes: Vec<&str> = text
        .lines()
        .filter(|l| l.trim_start().starts_with("note: "))
        .collect();
    assert_eq!(notes.len(), 3, "{text}");
    assert!(notes[0].contains("move (drill): 16 features are passed from tools"));
    assert!(
        notes[1].contains("rigid-body residual") && notes[1].contains("1.59e-6"),
        "{}",
        notes[1]
    );
    assert!(notes[2].contains("smallest eigenvalue"), "{}", notes[2]);
    assert!(text.contains("notes (3: facts about the input, nothing to act on):"));
    assert!(!stderr(&o).contains("warning:"), "{}", stderr(&o));
}

#[test]
fn a_residual_beyond_rounding_stays_a_warning() {
    // Table 1 with 1000 kN/m more on v1's diagonal: row v1 sums to 999.9 kN/m, 1.6e-2 of the
    // largest entry, far beyond the 1e-5 a table rounded to six digits leaves.
    let tmp = tempfile::tempdir().unwrap();
    let csv =
        std::fs::read_to_string(root().join("assemblies/paper_table1_stiffness_kN_per_m.csv"))
            .unwrap();
    assert!(csv.contains("v1,62925.2,"));
    std::fs::write(
        tmp.path().join("paper_table1_stiffness_kN_per_m.csv"),
        csv.replacen("v1,62925.2,", "v1,63925.2,", 1),
    )
    .unwrap();
    let file = tmp.path().join("force_only_jam.toml");
    std::fs::copy(root().join("assemblies/force_only_jam.toml"), &file).unwrap();
    let f = flapstack::input::load(&file).unwrap();
    let stiff: Vec<_> = f
        .warnings
        .iter()
        .filter(|w| w.field == "mechanism.stiffness")
        .collect();
    let residual = stiff
        .iter()
        .find(|w| w.message.contains("along-track translation"))
        .expect("the residual is reported");
    assert_eq!(residual.severity, Severity::Warning, "{residual}");
    assert!(residual.message.contains("too large for rounding"));
    // 999.9 kN/m on v1 of a 1 m translation, in N.
    assert!(
        residual.message.contains("999900.0000 N on v1"),
        "{residual}"
    );
    let o = succeeds(&[
        "run",
        file.to_str().unwrap(),
        "--samples",
        "4096",
        "--out",
        tmp.path().join("out").to_str().unwrap(),
    ]);
    let err = stderr(&o);
    assert!(
        err.lines()
            .any(|l| l.starts_with("warning:") && l.contains("too large for rounding")),
        "{err}"
    );
    // The unedited table: the same residual within rounding is a note.
    let f = flapstack::input::load(&root().join("assemblies/force_only_jam.toml")).unwrap();
    assert!(f.warnings_to_act_on().next().is_none(), "{:?}", f.warnings);
    assert!(
        f.notes()
            .any(|n| n.message.contains("along-track translation")),
        "{:?}",
        f.warnings
    );
}

#[test]
fn summary_json_and_the_report_carry_each_message_with_its_severity() {
    let tmp = tempfile::tempdir().unwrap();
    succeeds(&[
        "run",
        "assemblies/fowler_flap.toml",
        "--samples",
        "4096",
        "--out",
        tmp.path().to_str().unwrap(),
    ]);
    let dir = tmp.path().join("fowler_flap");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let msgs = v["warnings"].as_array().unwrap();
    let file =
        flapstack::input::load(Path::new(&root().join("assemblies/fowler_flap.toml"))).unwrap();
    assert_eq!(msgs.len(), file.warnings.len());
    for (m, w) in msgs.iter().zip(&file.warnings) {
        assert_eq!(m["severity"], "note", "{m}");
        assert_eq!(m["field"], w.field.as_str());
        assert_eq!(m["message"], w.message.as_str());
        assert!(
            m["location"]
                .as_str()
                .unwrap()
                .contains("fowler_flap.toml:")
        );
    }
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    // Warnings open, notes collapsed under their own heading.
    assert!(html.contains("None: the input checks raised nothing to act on."));
    let notes_at = html
        .find("<summary><h3>Notes about the input</h3></summary>")
        .unwrap();
    let end = notes_at + html[notes_at..].find("</details>").unwrap();
    assert_eq!(html[notes_at..end].matches("<li>note: ").count(), 3);
}
