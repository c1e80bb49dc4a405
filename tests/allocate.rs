//! `flapstack allocate`: the least-cost tolerances against their closed-form optimum, bounds
//! that bind, targets no tolerance can meet, the allocated file confirmed by `flapstack run`,
//! the same allocation on any thread count, and bad `allocate` keys refused with their place.

mod cli_common;

use std::path::{Path, PathBuf};

use cli_common::{exec, json, root};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("flapstack-allocate-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Run `allocate` on `file` into `out`; (exit code, stdout + stderr, allocation.json).
fn allocate(
    file: &Path,
    out: &Path,
    name: &str,
    extra: &[&str],
) -> (i32, String, serde_json::Value) {
    let mut args = vec![
        "allocate",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let o = exec(&args);
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    let p = out.join(name).join("allocation.json");
    let v = if p.exists() {
        json(&p)
    } else {
        serde_json::Value::Null
    };
    (o.status.code().unwrap_or(-1), text, v)
}

fn to_mm(a: &serde_json::Value, name: &str) -> f64 {
    let t = a["tolerances"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["name"] == name)
        .unwrap_or_else(|| panic!("{name} in {a}"));
    t["to_si"].as_f64().unwrap() * 1e3
}

/// The closed-form optimum of min sum b_i / t_i subject to sum t_i^2 <= rss^2 (equal
/// sensitivities): t_i = rss b_i^(1/3) / sqrt(sum b_j^(2/3)).
fn closed_form(b: &[f64], rss: f64) -> Vec<f64> {
    let s: f64 = b.iter().map(|b| b.powf(2.0 / 3.0)).sum::<f64>().sqrt();
    b.iter().map(|b| rss * b.cbrt() / s).collect()
}

const NAMES: [&str; 4] = ["gap.housing", "gap.cover", "gap.gasket", "gap.bracket"];
const B: [f64; 4] = [1.0, 0.8, 0.3, 0.5];

fn tutorial() -> PathBuf {
    root().join("assemblies/tutorial/05_allocate.toml")
}

#[test]
fn a_gap_stack_with_reciprocal_costs_gets_its_closed_form_optimum() {
    let out = tmp("closed");
    let (code, text, a) = allocate(&tutorial(), &out, "tutorial_05_allocate", &[]);
    assert_eq!(code, 0, "{text}");
    // Cpk 1.33 on 1.0 +/- 0.3 mm: 3 sigma <= 0.3 / 1.33.
    let want = closed_form(&B, 0.3 / 1.33);
    for (n, w) in NAMES.iter().zip(&want) {
        let got = to_mm(&a, n);
        assert!(
            (got - w).abs() < 0.02 * w,
            "{n}: {got} mm, closed form {w} mm"
        );
    }
    let cost: f64 = B.iter().zip(&want).map(|(b, t)| b / t).sum();
    let got = a["total_cost_to"].as_f64().unwrap();
    assert!((got - cost).abs() < 0.02 * cost, "cost {got} vs {cost}");
    assert!((a["total_cost_from"].as_f64().unwrap() - 35.0).abs() < 1e-9);
    let t = &a["targets"][0];
    assert_eq!(t["name"], "gap");
    assert!(
        t["met"].as_bool().unwrap() && t["binding"].as_bool().unwrap(),
        "{t}"
    );
    assert!(t["achieved"].as_f64().unwrap() >= 1.33);
    assert!(t["ci_low"].as_f64().unwrap() < 1.33 && t["ci_high"].as_f64().unwrap() > 1.33);
    // The price: d cost / d Cpk of the closed form, cost = C0 * Cpk (every t scales as 1/Cpk).
    let price = t["price"].as_f64().unwrap();
    assert!(
        (price - cost / 1.33).abs() < 0.03 * cost / 1.33,
        "price {price}"
    );
    // The allocated file runs as it stands and meets the target there.
    let file = out
        .join("tutorial_05_allocate")
        .join("tutorial_05_allocate.allocated.toml");
    let text = std::fs::read_to_string(&file).unwrap();
    assert!(text.contains("# Tutorial step 5"), "comments kept");
    // Named apart, so that its studies have a report folder of their own.
    assert!(
        text.contains("name = \"tutorial_05_allocate_allocated\""),
        "{text}"
    );
    let run_out = out.join("run");
    let o = exec(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        run_out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = json(
        &run_out
            .join("tutorial_05_allocate_allocated")
            .join("summary.json"),
    );
    let cpk = s["measures"][0]["mc"]["capability"]["cpk"]["value"]
        .as_f64()
        .unwrap();
    assert!(cpk >= 1.33, "run of the allocated file: Cpk {cpk}");
    // The other outputs.
    for f in ["allocation.csv", "allocation.svg", "allocation.html"] {
        assert!(out.join("tutorial_05_allocate").join(f).exists(), "{f}");
    }
    let csv = std::fs::read_to_string(out.join("tutorial_05_allocate/allocation.csv")).unwrap();
    let mut r = csv::ReaderBuilder::new().from_reader(csv.as_bytes());
    let rows: Vec<csv::StringRecord> = r.records().map(|r| r.unwrap()).collect();
    assert_eq!(rows.len(), 4 + 1 + 1, "{csv}");
}

/// The tutorial's text with `edit` applied.
fn variant(name: &str, edit: impl Fn(String) -> String) -> PathBuf {
    let d = tmp(name);
    let p = d.join("in.toml");
    std::fs::write(&p, edit(std::fs::read_to_string(tutorial()).unwrap())).unwrap();
    p
}

#[test]
fn a_bound_that_binds_leaves_the_rest_to_the_others() {
    // The housing may not open beyond 0.05 mm: it sits there, the others share the rest of
    // the RSS budget by the same closed form.
    let file = variant("bound", |t| {
        t.replace(
            "tol = 0.10, allocate = { min = 0.01, max = 0.30",
            "tol = 0.10, allocate = { min = 0.01, max = 0.05",
        )
    });
    let out = file.parent().unwrap().join("out");
    let (code, text, a) = allocate(&file, &out, "tutorial_05_allocate", &[]);
    assert_eq!(code, 0, "{text}");
    assert!((to_mm(&a, "gap.housing") - 0.05).abs() < 1e-12);
    assert_eq!(a["tolerances"][0]["at_bound"], "max");
    let rss = 0.3 / 1.33;
    let rest = (rss * rss - 0.05f64 * 0.05).sqrt();
    let want = closed_form(&B[1..], rest);
    for (n, w) in NAMES[1..].iter().zip(&want) {
        let got = to_mm(&a, n);
        assert!(
            (got - w).abs() < 0.02 * w,
            "{n}: {got} mm, closed form {w} mm"
        );
    }
}

#[test]
fn targets_no_tolerance_can_meet_are_said_so() {
    // A contributor without `allocate` alone breaks the Cpk target.
    let file = variant("fixed", |t| {
        t.replace(
            "tol = 0.10, allocate = { min = 0.01, max = 0.30, cost = { model = \"reciprocal\", b = 1.0 } }",
            "tol = 0.25",
        )
    });
    let out = file.parent().unwrap().join("out");
    let (code, text, a) = allocate(&file, &out, "tutorial_05_allocate", &[]);
    assert_eq!(code, 2, "{text}");
    assert!(
        text.contains("INFEASIBLE") && text.contains("cannot be met by tolerances"),
        "{text}"
    );
    assert!(text.contains("without `allocate` alone"), "{text}");
    assert_eq!(a["infeasible"], true);
    assert_eq!(a["targets"][0]["feasible"], false);
    // The mean outside the limits: systematic, no tolerance removes it.
    let file = variant("mean", |t| t.replace("lsl = 0.7", "lsl = 1.05"));
    let out = file.parent().unwrap().join("out");
    let (code, text, _) = allocate(&file, &out, "tutorial_05_allocate", &[]);
    assert_eq!(code, 2, "{text}");
    assert!(text.contains("systematic part"), "{text}");
    // Minimums too large to reach the target.
    let file = variant("mins", |t| t.replace("min = 0.01", "min = 0.2"));
    let out = file.parent().unwrap().join("out");
    let (code, text, _) = allocate(&file, &out, "tutorial_05_allocate", &[]);
    assert_eq!(code, 2, "{text}");
    assert!(text.contains("at its minimum"), "{text}");
}

#[test]
fn the_allocation_is_the_same_on_any_thread_count() {
    let out = tmp("threads");
    let one = out.join("one");
    let two = out.join("two");
    let (c1, t1, _) = allocate(
        &tutorial(),
        &one,
        "tutorial_05_allocate",
        &["--threads", "1"],
    );
    let (c2, t2, _) = allocate(
        &tutorial(),
        &two,
        "tutorial_05_allocate",
        &["--threads", "2"],
    );
    assert_eq!((c1, c2), (0, 0), "{t1}{t2}");
    for f in [
        "allocation.json",
        "allocation.csv",
        "tutorial_05_allocate.allocated.toml",
    ] {
        let a = std::fs::read(one.join("tutorial_05_allocate").join(f)).unwrap();
        let b = std::fs::read(two.join("tutorial_05_allocate").join(f)).unwrap();
        assert!(a == b, "{f} differs between 1 and 2 threads");
    }
}

#[test]
fn bad_allocate_keys_name_their_place() {
    let cases: [(&str, &str, &str); 5] = [
        (
            "model = \"reciprocal\", b = 1.0",
            "model = \"recip\", b = 1.0",
            "unknown cost model `recip`; valid: reciprocal, reciprocal_square, exponential, table",
        ),
        (
            "min = 0.01, max = 0.30, cost = { model = \"reciprocal\", b = 1.0",
            "min = 0.4, max = 0.30, cost = { model = \"reciprocal\", b = 1.0",
            "is below min",
        ),
        (
            "model = \"reciprocal\", b = 1.0",
            "model = \"reciprocal\", b = -1.0",
            "`b` is >= 0",
        ),
        (
            "model = \"reciprocal\", b = 1.0",
            "model = \"exponential\", b = 1.0",
            "needs `c`",
        ),
        (
            "cpk_target = 1.33 ",
            "cpk_target = -1 ",
            "a Cpk target is a number > 0",
        ),
    ];
    for (i, (from, to, want)) in cases.iter().enumerate() {
        let file = variant(&format!("bad{i}"), |t| t.replacen(from, to, 1));
        let o = exec(&["check", file.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{to}");
        assert!(err.contains(want), "{to}: {err}");
        assert!(err.contains("in.toml:"), "{err}: names the file and line");
    }
    // A table that does not cover the range.
    let file = variant("table", |t| {
        t.replacen(
            "cost = { model = \"reciprocal\", b = 1.0 }",
            "cost = { model = \"table\", points = [[0.05, 20.0], [0.3, 3.0]] }",
            1,
        )
    });
    let o = exec(&["check", file.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("it must cover the range"), "{err}");
}
