//! `flapstack trade` on the shipped flap: grid points equal standalone runs (common random
//! numbers), parameters move the jam probability in the paper's directions, results do not
//! depend on the thread count, and bad `--vary` arguments fail with a message naming them.

use std::path::Path;

use serde_json::Value;

mod cli_common;
use cli_common::{exec, json, ok, root};

const FLAP: &str = "assemblies/fowler_flap.toml";
/// Samples per grid point: 5 batches, about 2 s per point in the test profile.
const N: &str = "20000";

/// `flapstack trade FLAP --samples N --vary ... --out dir`, returning trade.json.
fn trade(dir: &Path, vary: &[&str], extra: &[&str]) -> Value {
    let mut args = vec![
        "trade",
        FLAP,
        "--samples",
        N,
        "--out",
        dir.to_str().unwrap(),
    ];
    for v in vary {
        args.extend(["--vary", v]);
    }
    args.extend(extra);
    ok(&args);
    json(&dir.join("fowler_flap/trade.json"))
}

fn points(t: &Value) -> &Vec<Value> {
    t["points"].as_array().unwrap()
}

fn events(p: &Value) -> u64 {
    p["jam"]["events"].as_u64().unwrap()
}

fn mean_force(p: &Value) -> f64 {
    p["max_force"]["mean_n"].as_f64().unwrap()
}

fn measure_sigma(p: &Value, name: &str) -> f64 {
    p["measures"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["name"] == name)
        .unwrap()["sigma"]
        .as_f64()
        .unwrap()
}

#[test]
fn limit_points_equal_plain_runs_and_jam_less_with_a_stronger_actuator() {
    let tmp = tempfile::tempdir().unwrap();
    let t = trade(&tmp.path().join("trade"), &["limit=4.8kN..5kN:3"], &[]);
    ok(&[
        "run",
        FLAP,
        "--samples",
        N,
        "--out",
        tmp.path().join("run").to_str().unwrap(),
    ]);
    let run = json(&tmp.path().join("run/fowler_flap/summary.json"));
    let mech = &run["mechanism"];
    let p = &points(&t)[2];
    assert_eq!(
        p["limit_n"].as_f64(),
        Some(5000.0),
        "the shipped 5 kN limit"
    );
    // Common random numbers: the 5 kN point is the plain run, bit for bit.
    assert_eq!(p["jam"], mech["jam"], "jam count, probability and interval");
    assert_eq!(
        p["max_force"]["mean_n"],
        mech["max_force"]["capability"]["mean"]
    );
    assert_eq!(
        p["max_force"]["q99865_n"],
        mech["max_force"]["capability"]["q99865"]
    );
    // Same samples at every limit: the jam count can only fall as the limit rises (paper
    // section 6: a stronger actuator), and the force distribution is the same.
    let e: Vec<u64> = points(&t).iter().map(events).collect();
    assert!(e[0] >= e[1] && e[1] >= e[2], "{e:?}");
    assert!(e[0] > e[2], "4.8 kN jams more than 5 kN: {e:?}");
    let f: Vec<f64> = points(&t).iter().map(mean_force).collect();
    assert!(f[0] == f[1] && f[1] == f[2], "{f:?}");
}

#[test]
fn clearance_points_equal_wider_slots_and_lower_the_force() {
    let tmp = tempfile::tempdir().unwrap();
    let t = trade(
        &tmp.path().join("trade"),
        &["clearance=0.10mm,0.18mm,0.28mm"],
        &[],
    );
    // The same study with every track slot machined 0.03 mm narrower (30.17 mm): its
    // nominal clearance (at the tolerances' means) is 0.18 mm.
    let text = std::fs::read_to_string(root().join(FLAP))
        .unwrap()
        .replace("width = \"30.20 mm\"", "width = \"30.17 mm\"");
    let dir = tmp.path().join("edited");
    std::fs::create_dir_all(&dir).unwrap();
    let csv = "paper_table1_stiffness_kN_per_m.csv";
    std::fs::copy(root().join("assemblies").join(csv), dir.join(csv)).unwrap();
    let edited = dir.join("fowler_flap.toml");
    std::fs::write(&edited, text).unwrap();
    ok(&[
        "run",
        edited.to_str().unwrap(),
        "--samples",
        N,
        "--out",
        tmp.path().join("run").to_str().unwrap(),
    ]);
    let run = json(&tmp.path().join("run/fowler_flap/summary.json"));
    let p = &points(&t)[1];
    assert_eq!(p["labels"][0], "0.18 mm");
    // The shift and the narrower slot differ only in rounding (1e-19 m): same jams, same
    // forces to 1e-9.
    assert_eq!(p["jam"]["events"], run["mechanism"]["jam"]["events"]);
    let f_run = run["mechanism"]["max_force"]["capability"]["mean"]
        .as_f64()
        .unwrap();
    assert!(
        (mean_force(p) / f_run - 1.0).abs() < 1e-9,
        "{} vs {f_run}",
        mean_force(p)
    );
    // Paper section 3.3: clearance lowers the actuator force of misaligned tracks.
    let e: Vec<u64> = points(&t).iter().map(events).collect();
    assert!(e[0] >= e[1] && e[1] >= e[2], "{e:?}");
    let f: Vec<f64> = points(&t).iter().map(mean_force).collect();
    assert!(f[0] > f[1] && f[1] > f[2], "{f:?}");
    // trade.csv has the same rows.
    let csv = std::fs::read_to_string(tmp.path().join("trade/fowler_flap/trade.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(rows.len(), 4);
    assert!(rows[0].starts_with("clearance_mm,limit_N,trials,jammed,"));
    assert!(
        rows[2].starts_with(&format!("0.18,5000,20000,{},", e[1])),
        "{}",
        rows[2]
    );
}

#[test]
fn tooling_off_widens_the_misalignment() {
    let tmp = tempfile::tempdir().unwrap();
    let t = trade(&tmp.path().join("trade"), &["tooling=on,off"], &[]);
    let (on, off) = (&points(&t)[0], &points(&t)[1]);
    assert_eq!(
        (on["labels"][0].as_str(), off["labels"][0].as_str()),
        (Some("on"), Some("off"))
    );
    // Paper section 4 (README: 0.0118 vs 0.111 deg at 200 000 samples): without the false
    // flap and false wing the track misalignment is about ten times wider.
    let s_on = measure_sigma(on, "track4_misalignment").to_degrees();
    let s_off = measure_sigma(off, "track4_misalignment").to_degrees();
    assert!((s_on - 0.0118).abs() < 0.001, "{s_on}");
    assert!((s_off - 0.111).abs() < 0.01, "{s_off}");
    assert!(s_off > 5.0 * s_on);
    // The report says the two files do not share their random numbers.
    let notes = t["notes"].to_string();
    assert!(
        notes.contains("no common random numbers between them"),
        "{notes}"
    );
}

#[test]
fn one_and_two_threads_give_the_same_trade() {
    let tmp = tempfile::tempdir().unwrap();
    let vary = ["stiffness=0.9,1.2", "limit=5kN"];
    let mut a = trade(&tmp.path().join("t1"), &vary, &["--threads", "1"]);
    let mut b = trade(&tmp.path().join("t2"), &vary, &["--threads", "2"]);
    assert_eq!(a["timing"]["threads"], 1);
    assert_eq!(b["timing"]["threads"], 2);
    a.as_object_mut().unwrap().remove("timing");
    b.as_object_mut().unwrap().remove("timing");
    assert_eq!(a, b);
    // Paper section 5: a stiffer panel needs more force.
    let f: Vec<f64> = points(&a).iter().map(mean_force).collect();
    assert!(f[1] > f[0], "{f:?}");
    let svg = std::fs::read_to_string(tmp.path().join("t1/fowler_flap/trade.svg")).unwrap();
    assert!(svg.contains("fowler_flap: jam probability vs stiffness"));
    assert!(svg.contains("jam target 0.001"));
}

#[test]
fn bad_arguments_fail_and_name_the_problem() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().to_str().unwrap();
    let fails = |vary: &str, want: &[&str]| {
        let o = exec(&[
            "trade",
            FLAP,
            "--samples",
            "100",
            "--out",
            out,
            "--vary",
            vary,
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{vary} succeeded");
        for w in want {
            assert!(err.contains(w), "{vary}: `{w}` not in {err}");
        }
    };
    fails(
        "clearnace=0.1mm..0.2mm",
        &["clearnace", "did you mean `clearance`", "limit (force)"],
    );
    fails(
        "tol:flight_torsio=2deg..3deg",
        &[
            "did you mean `tol:flight_torsion`",
            "wing.sup1_face.profile",
        ],
    );
    fails(
        "clearance=0.2mm..0.1mm",
        &["LO `0.2mm` is above HI `0.1mm`"],
    );
    fails("clearance=0.1mm..0.2mm:1", &["STEPS must be at least 2"]);
    fails("limit=4deg..5deg", &["--vary limit", "a force"]);
    fails("stiffness=1mm", &["--vary stiffness", "a plain number"]);
    fails(
        "tooling=on,maybe",
        &["`maybe` is not a tooling value", "on, off"],
    );
    // Nothing was written.
    assert!(!tmp.path().join("fowler_flap").exists());
}
