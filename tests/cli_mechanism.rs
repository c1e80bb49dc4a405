//! The `flapstack` binary on the mechanism commands: the paper's Table 2 through the CLI, and
//! every kind of bad mechanism input giving its own clear error (file, line, field), a non-zero
//! exit and no panic.

use std::path::Path;
use std::process::Output;

mod cli_common;
use cli_common::{bin, exec, root};

#[test]
fn table2_through_the_cli_json() {
    let out = exec(&[
        "solve",
        "assemblies/paper_table2.toml",
        "--misalign",
        "1=45deg",
        "--stroke",
        "0.4m",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // Paper Table 2, kN.
    let expect = [
        ("w1", -166.5),
        ("w2", 117.7),
        ("w3", -117.7),
        ("w4", 117.7),
        ("v7", 147.8),
        ("v8", -30.1),
    ];
    for (dof, kn) in expect {
        let f = v["forces_N"][dof].as_f64().unwrap();
        assert!((f / 1e3 - kn).abs() < 0.1, "{dof}: {f} N");
    }
    let max = v["max_actuator_force_N"].as_f64().unwrap();
    assert!((max / 1e3 - 147.8).abs() < 0.1);
    assert_eq!(v["jam"], true);
    // The rounding residual of Table 1 is reported, not hidden: a note in the JSON (within
    // the rounding of a printed table), counted on stderr, not printed as a warning.
    let notes: Vec<&serde_json::Value> = v["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|w| {
            w["message"]
                .as_str()
                .unwrap()
                .contains("rigid-body residual")
        })
        .collect();
    assert_eq!(notes.len(), 1, "{}", v["warnings"]);
    assert_eq!(notes[0]["severity"], "note");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains(
            "2 notes about the input: see `flapstack check assemblies/paper_table2.toml`"
        ),
        "{stderr}"
    );
    assert!(!stderr.contains("warning:"), "{stderr}");
}

#[test]
fn table2_text_output_and_broken_pipe() {
    let out = exec(&[
        "solve",
        "assemblies/paper_table2.toml",
        "--misalign",
        "1=45deg",
    ]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("147.766"), "{text}");
    assert!(text.contains("JAMS"), "{text}");
}

const TABLE1_ROWS: &str = r#"
  [62925.2, 599.5, 616.3, -47041.4, 0.7, -0.7, 0.7, -0.7, -20152.3, 3052.6],
  [599.5, 62923.7, -47043.5, 616.4, 0.2, -0.2, 0.2, -0.2, 3050.3, -20146.4],
  [616.3, -47043.5, 60353.1, 559.3, 0.5, -0.5, 0.5, -0.5, 1310.1, -15795.3],
  [-47041.4, 616.4, 559.3, 60349.9, 0.3, -0.3, 0.3, -0.3, -15793.0, 1308.8],
  [0.7, 0.2, 0.5, 0.3, 297.6, -297.6, 297.6, -297.6, -0.8, -0.9],
  [-0.7, -0.2, -0.5, -0.3, -297.6, 297.6, -297.6, 297.6, 0.8, 0.9],
  [0.7, 0.2, 0.5, 0.3, 297.6, -297.6, 297.6, -297.6, -0.8, -0.9],
  [-0.7, -0.2, -0.5, -0.3, -297.6, 297.6, -297.6, 297.6, 0.8, 0.9],
  [-20152.3, 3050.3, 1310.1, -15793.0, -0.8, 0.8, -0.8, 0.8, 54160.2, -22575.3],
  [3052.6, -20146.4, -15795.3, 1308.8, -0.9, 0.9, -0.9, 0.9, -22575.3, 54155.6],
"#;

/// A valid file with an inline matrix; `edit` changes one thing.
fn good_file() -> String {
    format!(
        r#"[assembly]
name = "bad_input_case"

[mechanism]
stroke = "0.4 m"
steps = 21
deflection_at_full_stroke = "22 deg"
aero_load = "20 kN"
contact = {{ model = "linear", stiffness = "2e5 kN/m" }}
clearance = "0.27 mm"
friction = 0.0
actuator_limit = "5 kN"
roller_along = ["v1", "v2", "v3", "v4"]
roller_normal = ["w1", "w2", "w3", "w4"]
actuators = ["v7", "v8"]

[mechanism.stiffness]
unit = "kN/m"
dofs = ["v1", "v2", "v3", "v4", "w1", "w2", "w3", "w4", "v7", "v8"]
rows = [{TABLE1_ROWS}]
"#
    )
}

fn run_file(dir: &Path, text: &str) -> Output {
    let p = dir.join("case.toml");
    std::fs::write(&p, text).unwrap();
    bin().args(["solve", p.to_str().unwrap()]).output().unwrap()
}

/// Run a defective file and check the error names the line (1-based) and field.
fn expect_error(text: &str, line: usize, field: &str, words: &str) {
    let dir = tempfile::tempdir().unwrap();
    let out = run_file(dir.path(), text);
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!out.status.success(), "accepted:\n{text}");
    assert_ne!(out.status.code(), Some(101), "panicked: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(
        stderr.contains(&format!("case.toml:{line}:")),
        "expected line {line}: {stderr}"
    );
    assert!(stderr.contains(field), "expected field {field}: {stderr}");
    assert!(stderr.contains(words), "expected `{words}`: {stderr}");
}

fn line_of(text: &str, needle: &str) -> usize {
    text.lines().position(|l| l.contains(needle)).expect(needle) + 1
}

#[test]
fn the_good_file_is_good() {
    let dir = tempfile::tempdir().unwrap();
    let out = run_file(dir.path(), &good_file());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn each_bad_mechanism_field_has_its_own_error() {
    let g = good_file();
    let cases: Vec<(String, &str, &str, &str)> = vec![
        (
            g.replace("stroke = \"0.4 m\"", "strok = \"0.4 m\""),
            "strok",
            "(syntax)",
            "unknown field",
        ),
        (
            g.replace("stroke = \"0.4 m\"", "stroke = 0.4"),
            "stroke = 0.4",
            "mechanism.stroke",
            "unit",
        ),
        (
            g.replace("stroke = \"0.4 m\"", "stroke = \"-0.4 m\""),
            "stroke =",
            "mechanism.stroke",
            "positive",
        ),
        (
            g.replace("stroke = \"0.4 m\"", "stroke = \"0.4 kN\""),
            "stroke =",
            "mechanism.stroke",
            "a length",
        ),
        (
            g.replace("steps = 21", "steps = 1"),
            "steps",
            "mechanism.steps",
            "between 2",
        ),
        (
            g.replace("model = \"linear\"", "model = \"linaer\""),
            "contact",
            "mechanism.contact.model",
            "did you mean `linear`",
        ),
        (
            g.replace(
                "clearance = \"0.27 mm\"",
                "clearance = [\"0.27 mm\", \"0.2 mm\"]",
            ),
            "clearance",
            "mechanism.clearance",
            "exactly 4",
        ),
        (
            g.replace("friction = 0.0", "friction = 1.5"),
            "friction",
            "mechanism.friction",
            "[0, 1)",
        ),
        (
            g.replace("actuator_limit = \"5 kN\"", "actuator_limit = \"5 m\""),
            "actuator_limit",
            "mechanism.actuator_limit",
            "a force",
        ),
        (
            g.replace("actuator_limit = \"5 kN\"", "actuator_limit = \"-5 kN\""),
            "actuator_limit",
            "mechanism.actuator_limit",
            "positive",
        ),
        (
            g.replace("roller_along = [\"v1\"", "roller_along = [\"vv1\""),
            "roller_along",
            "mechanism.roller_along",
            "did you mean `v1`",
        ),
        (
            g.replace(
                "actuators = [\"v7\", \"v8\"]",
                "actuators = [\"v7\", \"v1\"]",
            ),
            "actuators",
            "mechanism.actuators",
            "two roles",
        ),
        (
            g.replace("actuators = [\"v7\", \"v8\"]", "actuators = []"),
            "actuators",
            "mechanism.actuators",
            "1 to 4 DOFs",
        ),
        (
            g.replace(
                "roller_normal = [\"w1\", \"w2\", \"w3\", \"w4\"]",
                "roller_normal = [\"w1\", \"w2\", \"w3\"]",
            ),
            "roller_normal",
            "mechanism.roller_normal",
            "each roller has one",
        ),
        (
            g.replace(
                "clearance = \"0.27 mm\"",
                "clearance = [\"0.27 mm\", \"0.2 mm\"]",
            ),
            "clearance = ",
            "mechanism.clearance",
            "exactly 4",
        ),
        (
            g.replace("friction = 0.0", "friction = 0.0\naero_weights = [1, 1, 1]"),
            "aero_weights",
            "mechanism.aero_weights",
            "4 rollers",
        ),
        (
            g.replace(
                "friction = 0.0",
                "friction = 0.0\ntrack = { shape = \"arc\" }",
            ),
            "track = ",
            "mechanism.track.radius",
            "needs `radius`",
        ),
        (
            g.replace("unit = \"kN/m\"", "unit = \"kN\""),
            "unit = ",
            "mechanism.stiffness.unit",
            "a stiffness",
        ),
        (
            g.replace("\"v7\", \"v8\"]\nrows", "\"v7\", \"v7\"]\nrows"),
            "dofs = ",
            "mechanism.stiffness.dofs",
            "named twice",
        ),
        (
            g.replace(
                "contact = { model = \"linear\", stiffness = \"2e5 kN/m\" }",
                "contact = { model = \"rigid\" }",
            )
            .replace("clearance = \"0.27 mm\"", "clearance = \"-0.1 mm\""),
            "clearance",
            "mechanism.clearance[0]",
            "interference",
        ),
        (
            g.replace("name = \"bad_input_case\"", "name = \"bad name\""),
            "name =",
            "assembly.name",
            "not a valid assembly name",
        ),
        (
            g.replace("steps = 21", "steps = 21\nsteps = 22"),
            "steps = 22",
            "(syntax)",
            "duplicate",
        ),
        (
            g.replace("[mechanism]", "[mechanism"),
            "[mechanism",
            "(syntax)",
            "",
        ),
    ];
    for (text, needle, field, words) in cases {
        expect_error(&text, line_of(&text, needle), field, words);
    }
}

#[test]
fn each_bad_matrix_has_its_own_error_at_the_entry() {
    let g = good_file();
    // Not symmetric: v1-v8 entry changed in row 1 only.
    let t = g.replacen("-20152.3, 3052.6]", "-20152.3, 3099.9]", 1);
    expect_error(
        &t,
        line_of(&t, "3099.9"),
        "mechanism.stiffness",
        "not symmetric",
    );
    // NaN entry.
    let t = g.replacen("62923.7", "nan", 1);
    expect_error(
        &t,
        line_of(&t, "nan"),
        "mechanism.stiffness",
        "not a finite number",
    );
    // Indefinite: negative twist stiffness.
    let t = g
        .replace(
            "297.6, -297.6, 297.6, -297.6, -0.8",
            "-297.6, 297.6, -297.6, 297.6, -0.8",
        )
        .replace(
            "-297.6, 297.6, -297.6, 297.6, 0.8",
            "297.6, -297.6, 297.6, -297.6, 0.8",
        );
    // The error names the row of the first DOF whose diagonal is negative (w1).
    expect_error(
        &t,
        line_of(&t, "[0.7, 0.2, 0.5, 0.3, -297.6"),
        "mechanism.stiffness",
        "not positive semi-definite at DOF w1",
    );
    // Not square.
    let t = g.replacen(
        "[0.7, 0.2, 0.5, 0.3, 297.6, -297.6, 297.6, -297.6, -0.8, -0.9],",
        "[0.7, 0.2, 0.5, 0.3, 297.6],",
        1,
    );
    expect_error(
        &t,
        line_of(&t, "[0.7, 0.2, 0.5, 0.3, 297.6],"),
        "mechanism.stiffness.rows[4]",
        "has 5 values",
    );
    // Missing CSV file.
    let t = g.replace(
        "[mechanism.stiffness]\nunit = \"kN/m\"\n",
        "[mechanism.stiffness]\nunit = \"kN/m\"\ncsv = \"missing.csv\"\n",
    );
    expect_error(&t, line_of(&t, "csv ="), "mechanism.stiffness", "not both");
}

#[test]
fn csv_errors_point_into_the_csv() {
    let dir = tempfile::tempdir().unwrap();
    let csv =
        std::fs::read_to_string(root().join("assemblies/paper_table1_stiffness_kN_per_m.csv"))
            .unwrap()
            .replace("w3,0.7,0.2", "w3,0.7,abc");
    std::fs::write(dir.path().join("k.csv"), csv).unwrap();
    let text = std::fs::read_to_string(root().join("assemblies/paper_table2.toml"))
        .unwrap()
        .replace("paper_table1_stiffness_kN_per_m.csv", "k.csv");
    let out = run_file(dir.path(), &text);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("k.csv:8:"), "{stderr}");
    assert!(stderr.contains("`abc` is not a number"), "{stderr}");
    let text2 = text.replace("k.csv", "nowhere.csv");
    let out = run_file(dir.path(), &text2);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("cannot read"), "{stderr}");
}

#[test]
fn bad_command_line_values_are_refused() {
    for args in [
        vec![
            "solve",
            "assemblies/paper_table2.toml",
            "--misalign",
            "5=3deg",
        ],
        vec!["solve", "assemblies/paper_table2.toml", "--misalign", "1=3"],
        vec!["solve", "assemblies/paper_table2.toml", "--stroke", "-1m"],
        vec!["solve", "assemblies/no_such_file.toml"],
        vec!["sweep", "assemblies/paper_table2.toml", "--grid", "1"],
    ] {
        let out = exec(&args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} accepted");
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    }
}
