//! The `flapstack run` / `merge` commands on the shipped assemblies: reports written, numbers
//! reproducible bit for bit across thread counts and shard splits, pinned values for a seed,
//! and tooling / clearance / stiffness / limit moving the jam probability as the paper says.

use std::path::Path;

mod cli_common;
use cli_common::{ok, root};

/// summary.json without its timing block.
fn summary(dir: &Path, name: &str) -> serde_json::Value {
    let mut v = cli_common::summary(dir, name);
    v.as_object_mut().unwrap().remove("timing");
    v
}

#[test]
fn same_numbers_for_any_thread_count_and_shard_split() {
    let tmp = tempfile::tempdir().unwrap();
    let d = |s: &str| tmp.path().join(s);
    let f = "assemblies/fowler_flap.toml";
    let n = "140000";
    ok(&[
        "run",
        f,
        "--samples",
        n,
        "--threads",
        "1",
        "--out",
        d("t1").to_str().unwrap(),
    ]);
    ok(&[
        "run",
        f,
        "--samples",
        n,
        "--threads",
        "2",
        "--out",
        d("t2").to_str().unwrap(),
    ]);
    for i in 1..=3 {
        ok(&[
            "run",
            f,
            "--samples",
            n,
            "--threads",
            "2",
            "--shard",
            &format!("{i}/3"),
            "--out",
            d("sh").to_str().unwrap(),
        ]);
    }
    let parts: Vec<String> = (1..=3)
        .rev()
        .map(|i| {
            d("sh")
                .join("fowler_flap")
                .join(format!("partial-{i}-of-3.json"))
                .to_str()
                .unwrap()
                .to_string()
        })
        .collect();
    let mut args = vec!["merge", f];
    args.extend(parts.iter().map(String::as_str));
    let merged_dir = d("m");
    args.extend(["--out", merged_dir.to_str().unwrap()]);
    ok(&args);
    let a = summary(&d("t1"), "fowler_flap");
    let b = summary(&d("t2"), "fowler_flap");
    let c = summary(&d("m"), "fowler_flap");
    assert_eq!(a, b, "1 vs 2 threads differ");
    assert_eq!(a, c, "single run vs 3 merged shards differ");
    assert!(d("t1").join("fowler_flap").join("measures.csv").exists());
}

#[test]
fn pinned_values_for_a_fixed_seed() {
    // Value-stability: these exact numbers come from seed 20261213 and 20000 samples; a change
    // in sampling, geometry or statistics shows here first.
    let tmp = tempfile::tempdir().unwrap();
    ok(&[
        "run",
        "assemblies/linear_stack.toml",
        "--samples",
        "20000",
        "--out",
        tmp.path().to_str().unwrap(),
    ]);
    let v = summary(tmp.path(), "linear_stack");
    let cap = &v["measures"][0]["mc"]["capability"];
    let mean = cap["mean"].as_f64().unwrap();
    let sigma = cap["sigma_overall"].as_f64().unwrap();
    eprintln!(
        "pinned: mean {mean:e} ({}) sigma {sigma:e} ({})",
        mean.to_bits(),
        sigma.to_bits()
    );
    assert_eq!(mean.to_bits(), PINNED_MEAN_BITS, "mean {mean:e}");
    assert_eq!(sigma.to_bits(), PINNED_SIGMA_BITS, "sigma {sigma:e}");
    // And they agree with the closed form (0.5 mm, 0.038944 mm) within the MC error.
    assert!((mean - 0.5e-3).abs() < 4.0 * 0.038944e-3 / (20000f64).sqrt());
    assert!((sigma - 0.038944e-3).abs() < 0.03 * 0.038944e-3);
}

#[test]
fn summary_json_snapshot() {
    // The whole summary.json of a fixed seed (timing aside) against the committed snapshot.
    // Regenerate deliberately with FLAPSTACK_UPDATE_SNAPSHOTS=1 when a change is intended.
    let tmp = tempfile::tempdir().unwrap();
    ok(&[
        "run",
        "assemblies/pin_hole_float.toml",
        "--samples",
        "20000",
        "--out",
        tmp.path().to_str().unwrap(),
    ]);
    let mut v = summary(tmp.path(), "pin_hole_float");
    v.as_object_mut().unwrap().remove("warnings");
    // The file's path from the report folder depends on where the two are.
    let source = v.as_object_mut().unwrap().remove("source_file");
    let folder = tmp.path().join("pin_hole_float");
    let file = root().join("assemblies/pin_hole_float.toml");
    assert_eq!(
        source
            .as_ref()
            .and_then(|s| s.as_str())
            .map(|s| folder.join(s).canonicalize().unwrap()),
        Some(file.canonicalize().unwrap())
    );
    let path = root().join("tests/snapshots/pin_hole_float_summary.json");
    let text = serde_json::to_string_pretty(&v).unwrap() + "\n";
    if std::env::var_os("FLAPSTACK_UPDATE_SNAPSHOTS").is_some() {
        std::fs::write(&path, &text).unwrap();
    }
    let want = std::fs::read_to_string(&path).expect("snapshot present");
    assert!(
        want == text,
        "summary.json differs from tests/snapshots/pin_hole_float_summary.json"
    );
}

// Since the four-lane sampling (four xoshiro256++ streams per 256-sample chunk, seeded from the
// batch's ChaCha8 stream, and a four-lane ziggurat), the values are those of the new streams.
const PINNED_MEAN_BITS: u64 = 4557751280947973823; // 5.000402952383894e-4 m
const PINNED_SIGMA_BITS: u64 = 4540864307657790422; // 3.8892248902889774e-5 m

#[test]
fn run_reports_capability_pretension_and_jam_probability() {
    let tmp = tempfile::tempdir().unwrap();
    let text = ok(&[
        "run",
        "assemblies/fowler_flap.toml",
        "--samples",
        "40000",
        "--out",
        tmp.path().to_str().unwrap(),
    ]);
    assert!(text.contains("jam probability"), "{text}");
    assert!(text.contains("pretension"), "{text}");
    let v = summary(tmp.path(), "fowler_flap");
    let jam = &v["mechanism"]["jam"];
    let p = jam["probability"]["value"].as_f64().unwrap();
    // 2.5e-2 at 200 000 samples: the in-flight torsion under the air load against 5 kN.
    assert!(p > 0.01 && p < 0.05, "jam probability {p}");
    assert!(jam["probability"]["lower"].as_f64().unwrap() < p);
    assert_eq!(v["samples"], 40000);
}
