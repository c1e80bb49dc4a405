//! The README's tutorial: every step under `assemblies/tutorial/` runs as the README shows, and
//! its numbers match the closed forms its comments state.

use std::path::{Path, PathBuf};

mod cli_common;
use cli_common::{json, root, s, succeeds, summary};

/// `flapstack run FILE --out DIR`; the summary.json it wrote.
fn run(file: &Path, out: &Path, name: &str) -> serde_json::Value {
    succeeds(&["run", s(file), "--out", s(out)]);
    summary(out, name)
}

fn tutorial(step: &str) -> PathBuf {
    root()
        .join("assemblies/tutorial")
        .join(format!("{step}.toml"))
}

/// The named measure's Monte Carlo capability block.
fn capability<'a>(s: &'a serde_json::Value, measure: &str) -> &'a serde_json::Value {
    let m = s["measures"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["name"] == measure)
        .unwrap_or_else(|| panic!("measure {measure}"));
    &m["mc"]["capability"]
}

fn sigma(s: &serde_json::Value, measure: &str) -> f64 {
    capability(s, measure)["sigma_overall"].as_f64().unwrap()
}

fn close(got: f64, want: f64, rel: f64, what: &str) {
    assert!(
        ((got - want) / want).abs() < rel,
        "{what}: {got:e}, closed form {want:e}"
    );
}

#[test]
fn step1_one_part_matches_its_closed_form() {
    let tmp = tempfile::tempdir().unwrap();
    let s = run(&tutorial("01_one_part"), tmp.path(), "tutorial_01_one_part");
    // A 0.10 mm profile zone is +/-3 sigma: sigma = 0.10 / 6 mm; Cp = 0.12 mm / (6 sigma) = 1.2.
    close(
        sigma(&s, "thickness"),
        0.10e-3 / 6.0,
        0.01,
        "thickness sigma",
    );
    let cp = capability(&s, "thickness")["cp"]["value"].as_f64().unwrap();
    close(cp, 1.2, 0.02, "thickness Cp");
}

#[test]
fn step2_two_parts_matches_its_closed_form() {
    let tmp = tempfile::tempdir().unwrap();
    let s = run(
        &tutorial("02_two_parts"),
        tmp.path(),
        "tutorial_02_two_parts",
    );
    close(
        sigma(&s, "cover_height"),
        0.10e-3 / 6.0,
        0.01,
        "height sigma",
    );
    // 0.10 mm clearance: the hole centre is uniform in a disc of radius r = 0.05 mm; x sigma = r/2.
    close(sigma(&s, "hole_x"), 0.05e-3 / 2.0, 0.01, "hole x sigma");
}

#[test]
fn step3_the_jig_narrows_the_cover_position() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tutorial("03_tooling");
    let with = run(&file, tmp.path(), "tutorial_03_tooling");
    // The same file without its two drill moves: the dowels keep their own 0.4 mm position.
    let text = std::fs::read_to_string(&file).unwrap();
    let mut without = String::new();
    for block in text.split("\n[[move]]\n") {
        if block.starts_with("kind = \"drill\"") {
            continue;
        }
        if !without.is_empty() {
            without.push_str("\n[[move]]\n");
        }
        without.push_str(block);
    }
    assert_eq!(without.matches("kind = \"drill\"").count(), 0);
    let plain = tmp.path().join("plain.toml");
    std::fs::write(&plain, without).unwrap();
    let out = tmp.path().join("plain");
    let without = run(&plain, &out, "tutorial_03_tooling");
    for m in ["cover_x", "rotation"] {
        let (a, b) = (sigma(&with, m), sigma(&without, m));
        assert!(a < b / 2.5, "{m}: with the jig {a:e}, without {b:e}");
    }
    // Without the jig the dowel positions alone: a 0.4 mm diameter zone is a radial normal
    // with sigma 0.4 / 6 mm per axis at pin 1, so cover_x has at least that sigma.
    assert!(sigma(&without, "cover_x") > 0.4e-3 / 6.0);
}

#[test]
fn step4_mechanism_reports_a_jam_probability() {
    let tmp = tempfile::tempdir().unwrap();
    let s = run(
        &tutorial("04_mechanism"),
        tmp.path(),
        "tutorial_04_mechanism",
    );
    // A 3 mm tilt over 400 mm at +/-3 sigma: sigma = atan(3/400) / 3.
    let want = (3.0f64 / 400.0).atan() / 3.0;
    for t in 1..=4 {
        close(
            sigma(&s, &format!("track{t}_angle")),
            want,
            0.02,
            "track angle sigma",
        );
    }
    close(
        sigma(&s, "in_flight_misalignment"),
        2.4f64.to_radians() / 3.0,
        0.02,
        "torsion sigma",
    );
    let jam = &s["mechanism"]["jam"];
    let events = jam["events"].as_u64().unwrap();
    let trials = jam["trials"].as_u64().unwrap();
    // A few jams in a hundred: the in-flight torsion turns track 1 under the air load
    // (1.73e-2 at 100 000 samples).
    assert!(
        events > 0 && events * 20 < trials,
        "{events} jams of {trials}"
    );
    let p = &jam["probability"];
    let (lo, v, hi) = (
        p["lower"].as_f64().unwrap(),
        p["value"].as_f64().unwrap(),
        p["upper"].as_f64().unwrap(),
    );
    assert!(lo < v && v < hi);
    assert_eq!(v, events as f64 / trials as f64);
}

#[test]
fn step5_allocation_gives_the_closed_form_tolerances() {
    let tmp = tempfile::tempdir().unwrap();
    succeeds(&[
        "allocate",
        s(&tutorial("05_allocate")),
        "--out",
        s(tmp.path()),
    ]);
    let dir = tmp.path().join("tutorial_05_allocate");
    let a = json(&dir.join("allocation.json"));
    // The comment's closed form: t_i = (0.3 / 1.33) b_i^(1/3) / sqrt(sum b_j^(2/3)).
    let b = [1.0f64, 0.8, 0.3, 0.5];
    let s = b.iter().map(|b| b.powf(2.0 / 3.0)).sum::<f64>().sqrt();
    for (k, b) in b.iter().enumerate() {
        let want = 0.3 / 1.33 * b.cbrt() / s * 1e-3;
        close(
            a["tolerances"][k]["to_si"].as_f64().unwrap(),
            want,
            0.02,
            "allocated tolerance",
        );
    }
    close(
        a["total_cost_to"].as_f64().unwrap(),
        22.347,
        0.02,
        "allocated cost",
    );
    // The written file runs as it stands, into a report folder of its own, and meets Cpk 1.33.
    let s = run(
        &dir.join("tutorial_05_allocate.allocated.toml"),
        tmp.path(),
        "tutorial_05_allocate_allocated",
    );
    let cpk = capability(&s, "gap")["cpk"]["value"].as_f64().unwrap();
    assert!(cpk >= 1.33, "Cpk {cpk}");
}
