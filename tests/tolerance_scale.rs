//! `--tolerance-scale K` and the trade parameters `tolerance_scale` and `flight`: the spreads
//! scale by K about their means on closed-form stacks (mean shifts kept), a trade point is the
//! scaled run bit for bit, shards of different K are never merged, `flight=off` is the file
//! without its load case, and every trade point carries its largest roller pretension.

use std::path::Path;

use serde_json::Value;

mod cli_common;
use cli_common::{bin, fails, json, ok, root, s};

const FLAP: &str = "assemblies/fowler_flap.toml";
/// Samples per flap run or trade point: 5 batches.
const N: &str = "20000";

/// summary.json without its timing block.
fn summary(dir: &Path, name: &str) -> Value {
    let mut v = cli_common::summary(dir, name);
    v.as_object_mut().unwrap().remove("timing");
    v
}

/// (mean, sigma) of a measure of summary.json, SI.
fn stats(v: &Value, measure: &str) -> (f64, f64) {
    let m = v["measures"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["name"] == measure)
        .unwrap_or_else(|| panic!("{measure}"));
    let c = &m["mc"]["capability"];
    (
        c["mean"].as_f64().unwrap(),
        c["sigma_overall"].as_f64().unwrap(),
    )
}

#[test]
fn the_gap_stack_sigma_scales_by_k_and_its_mean_shift_stays() {
    // assemblies/gap_stack.toml: gap = housing - cover - gasket - bracket, mean 0.975 mm (the
    // gasket's zone 1.90..2.15 mm is centred on 2.025 mm: a mean shift of +0.025 mm), sigma
    // 0.0854888 mm. Every spread x K about its mean: sigma K x 0.0854888 mm, the mean stays
    // 0.975 mm (with the shift scaled too it would be 0.975 + 0.025 (1 - K) mm).
    let tmp = tempfile::tempdir().unwrap();
    let n = 200_000u64;
    let run = |k: &str| {
        let out = tmp.path().join(format!("k{k}"));
        let text = ok(&[
            "run",
            "assemblies/gap_stack.toml",
            "--samples",
            &n.to_string(),
            "--tolerance-scale",
            k,
            "--out",
            s(&out),
        ]);
        (summary(&out, "gap_stack"), text, out)
    };
    let (one, text1, _) = run("1");
    assert!(
        !text1.contains("tolerance scale"),
        "K = 1 says nothing: {text1}"
    );
    assert_eq!(one["tolerance_scale"], 1.0);
    let (m1, s1) = stats(&one, "gap");
    for (k, ks) in [(0.5, "0.5"), (0.1, "0.1")] {
        let (v, text, out) = run(ks);
        let (mean, sigma) = stats(&v, "gap");
        let want = k * 0.0854888e-3;
        // Sampling interval of a sigma: relative standard error 1 / sqrt(2 n) for a normal
        // (less for the uniform gasket); 4 of them.
        let rel = 4.0 / (2.0 * n as f64).sqrt();
        assert!(
            (sigma / want - 1.0).abs() < rel,
            "K {k}: sigma {sigma} vs {want}"
        );
        assert!(
            (mean - 0.975e-3).abs() < 4.0 * want / (n as f64).sqrt(),
            "K {k}: mean {mean}, the mean shift is kept"
        );
        // The same draws (common random numbers): every sample is nominal + K (its K = 1
        // deviation), so sigma is exactly K times and the sample mean's deviation from the
        // nominal too, up to rounding.
        let nominal = v["measures"][0]["nominal"].as_f64().unwrap();
        assert!((nominal - 0.975e-3).abs() < 1e-15);
        assert!((sigma / s1 - k).abs() < 1e-9 * k, "{sigma} / {s1}");
        assert!(
            ((mean - nominal) - k * (m1 - nominal)).abs() < 1e-9 * sigma,
            "{mean} vs {m1}"
        );
        // The worst case: 0.975 +/- 0.355 K mm, the linearised stack sees the same spreads.
        let wc = v["measures"][0]["worst_case_half"].as_f64().unwrap();
        assert!((wc - k * 0.355e-3).abs() < 1e-12, "worst case {wc}");
        // Stated in every place a reader looks.
        assert_eq!(v["tolerance_scale"], k);
        let assumptions = v["assumptions"].to_string();
        assert!(
            assumptions.contains(&format!("every tolerance spread x {ks}"))
                && assumptions.contains("systematic values unchanged"),
            "{assumptions}"
        );
        assert!(
            text.contains(&format!(
                "tolerance scale {ks}: every tolerance spread x {ks}"
            )),
            "{text}"
        );
        let html = std::fs::read_to_string(out.join("gap_stack/report.html")).unwrap();
        assert!(
            html.contains(&format!(
                "<dt>Tolerance scale</dt><dd>{ks}: every tolerance spread x {ks}"
            )),
            "report facts"
        );
    }
}

#[test]
fn bad_tolerance_scales_fail_and_say_what_is_valid() {
    for k in ["0", "-1", "inf", "NaN"] {
        let e = fails(&[
            "run",
            "assemblies/gap_stack.toml",
            "--samples",
            "100",
            "--tolerance-scale",
            k,
        ]);
        assert!(e.contains("finite number > 0"), "{k}: {e}");
    }
    let e = fails(&[
        "run",
        "assemblies/gap_stack.toml",
        "--tolerance-scale",
        "half",
    ]);
    assert!(e.contains("`half` is not a number"), "{e}");
}

#[test]
fn shards_of_one_scale_merge_into_the_run_and_of_two_scales_are_refused() {
    // linear_stack: 140 000 samples are 3 groups, so 2 shards.
    let tmp = tempfile::tempdir().unwrap();
    let d = |x: &str| tmp.path().join(x);
    let f = "assemblies/linear_stack.toml";
    let n = "140000";
    let shard = |i: &str, k: &str, out: &Path| {
        ok(&[
            "run",
            f,
            "--samples",
            n,
            "--shard",
            i,
            "--tolerance-scale",
            k,
            "--out",
            s(out),
        ])
    };
    shard("1/2", "0.5", &d("half"));
    shard("2/2", "0.5", &d("half"));
    shard("2/2", "1", &d("one"));
    let p = |dir: &str, i: u32| d(dir).join(format!("linear_stack/partial-{i}-of-2.json"));
    // The run itself at K = 0.5; its sigma is half the file's closed form 0.038944 mm.
    ok(&[
        "run",
        f,
        "--samples",
        n,
        "--tolerance-scale",
        "0.5",
        "--out",
        s(&d("run")),
    ]);
    let whole = summary(&d("run"), "linear_stack");
    let (_, sigma) = stats(&whole, "lid_gap");
    assert!((sigma / (0.5 * 0.038944e-3) - 1.0).abs() < 0.01, "{sigma}");
    // The merge takes K from the partials, or checks the one given; the result is the run's.
    let (h1, h2) = (p("half", 1), p("half", 2));
    for extra in [&[][..], &["--tolerance-scale", "0.5"][..]] {
        let out = d("merged");
        let mut args = vec!["merge", f, s(&h1), s(&h2), "--out", s(&out)];
        args.extend(extra);
        ok(&args);
        let mut merged = summary(&out, "linear_stack");
        let mut w = whole.clone();
        for v in [&mut merged, &mut w] {
            v.as_object_mut().unwrap().remove("warnings");
        }
        assert_eq!(merged, w, "merged {extra:?} differs from the run");
    }
    // Shards of two scales: refused, naming both partials and both scales.
    let (a, b) = (p("half", 1), p("one", 2));
    let e = fails(&["merge", f, s(&a), s(&b), "--out", s(&d("bad"))]);
    assert!(
        e.contains(s(&a)) && e.contains(s(&b)),
        "names both partials: {e}"
    );
    assert!(
        e.contains("--tolerance-scale 1,") && e.contains("--tolerance-scale 0.5"),
        "{e}"
    );
    // A scale given to merge that the partials were not run with.
    let e = fails(&[
        "merge",
        f,
        s(&p("half", 1)),
        s(&p("half", 2)),
        "--tolerance-scale",
        "0.25",
        "--out",
        s(&d("bad")),
    ]);
    assert!(
        e.contains(s(&p("half", 1)))
            && e.contains("--tolerance-scale 0.5, not the --tolerance-scale 0.25"),
        "{e}"
    );
    assert!(!d("bad").join("linear_stack/summary.json").exists());
}

#[test]
fn a_rare_event_estimate_sees_the_scaled_model() {
    // linear_stack, lid_gap outside 0.4..0.6 mm: about 8.5e-3 with the file's tolerances,
    // about 1e-3 with every spread x 0.8. Importance sampling at K = 0.8 agrees with the
    // run's own Monte Carlo count of the scaled model, so both see the same scaled inputs.
    let tmp = tempfile::tempdir().unwrap();
    let rare = |k: &str| {
        let out = tmp.path().join(k);
        ok(&[
            "run",
            "assemblies/linear_stack.toml",
            "--samples",
            "40000",
            "--method",
            "is",
            "--tolerance-scale",
            k,
            "--out",
            s(&out),
        ]);
        summary(&out, "linear_stack")["rare_event"]["result"].clone()
    };
    let (one, scaled) = (rare("1"), rare("0.8"));
    assert_eq!(scaled["status"], "converged", "{scaled}");
    let mc = scaled["cross_checks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["method"] == "monte_carlo")
        .expect("the Monte Carlo cross-check");
    assert_eq!(mc["agrees"], true, "{mc}");
    let (p1, p) = (
        one["probability"].as_f64().unwrap(),
        scaled["probability"].as_f64().unwrap(),
    );
    assert!(p < p1 / 5.0 && p > 0.0, "{p} vs {p1}");
}

#[test]
fn submit_passes_the_scale_to_the_tasks_and_the_merge() {
    // No scheduler: sbatch is not on the PATH, so submit stops after writing the job scripts.
    let tmp = tempfile::tempdir().unwrap();
    let empty = tmp.path().join("bin");
    std::fs::create_dir_all(&empty).unwrap();
    let out = tmp.path().join("out");
    let o = bin()
        .env("PATH", &empty)
        .args([
            "submit",
            "--shards",
            "2",
            "run",
            "assemblies/linear_stack.toml",
            "--samples",
            "140000",
            "--tolerance-scale",
            "0.5",
            "--out",
            s(&out),
        ])
        .output()
        .unwrap();
    assert!(!o.status.success(), "sbatch cannot run here");
    let slurm = out.join("linear_stack/slurm");
    let tasks = std::fs::read_to_string(slurm.join("run-tasks.sbatch")).unwrap();
    let merge = std::fs::read_to_string(slurm.join("run-merge.sbatch")).unwrap();
    let exec_line = |t: &str| {
        t.lines()
            .find(|l| l.starts_with("exec "))
            .unwrap()
            .to_string()
    };
    assert!(
        exec_line(&tasks).contains("--tolerance-scale 0.5 --out"),
        "{tasks}"
    );
    let m = exec_line(&merge);
    assert!(
        m.contains(" merge ") && m.contains("--tolerance-scale 0.5"),
        "{merge}"
    );
}

/// `flapstack trade FILE --samples N --vary ... --out dir`, returning trade.json.
fn trade(file: &str, dir: &Path, vary: &[&str]) -> Value {
    let mut args = vec!["trade", file, "--samples", N, "--out", s(dir)];
    for v in vary {
        args.extend(["--vary", v]);
    }
    ok(&args);
    let name = Path::new(file).file_stem().unwrap().to_str().unwrap();
    json(&dir.join(name).join("trade.json"))
}

fn points(t: &Value) -> &Vec<Value> {
    t["points"].as_array().unwrap()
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

/// The largest pretension of summary.json: (roller, mm, P(interference) triple).
fn worst_pretension(v: &Value) -> (String, f64, Value) {
    let p = v["pretension"]
        .as_array()
        .unwrap()
        .iter()
        .max_by(|a, b| {
            a["pretension_m"]
                .as_f64()
                .unwrap()
                .total_cmp(&b["pretension_m"].as_f64().unwrap())
        })
        .unwrap();
    (
        p["name"].as_str().unwrap().to_string(),
        p["pretension_m"].as_f64().unwrap(),
        p["interference_probability"].clone(),
    )
}

#[test]
fn a_scaled_trade_point_is_the_scaled_run_bit_for_bit() {
    let tmp = tempfile::tempdir().unwrap();
    let t = trade(FLAP, &tmp.path().join("trade"), &["tolerance_scale=0.5,1"]);
    let p = &points(&t)[0];
    assert_eq!(p["labels"][0], "0.5");
    ok(&[
        "run",
        FLAP,
        "--samples",
        N,
        "--tolerance-scale",
        "0.5",
        "--out",
        s(&tmp.path().join("run")),
    ]);
    let run = summary(&tmp.path().join("run"), "fowler_flap");
    let mech = &run["mechanism"];
    assert_eq!(p["jam"], mech["jam"]);
    assert_eq!(
        p["max_force"]["mean_n"],
        mech["max_force"]["capability"]["mean"]
    );
    assert_eq!(
        p["max_force"]["q99865_n"],
        mech["max_force"]["capability"]["q99865"]
    );
    for m in ["track4_misalignment", "in_flight_misalignment"] {
        assert_eq!(measure_sigma(p, m), stats(&run, m).1, "{m}");
    }
    // The pretension of the point is the run's largest.
    let (roller, pre, pi) = worst_pretension(&run);
    assert_eq!(p["pretension"]["roller"], roller.as_str());
    assert_eq!(p["pretension"]["pretension_m"].as_f64(), Some(pre));
    assert_eq!(p["pretension"]["interference_probability"], pi);
    // Halving every spread halves the in-flight misalignment's sigma (2.4 deg / 3 at K = 1;
    // the same draws, so exactly up to rounding).
    let q = &points(&t)[1];
    let (a, b) = (
        measure_sigma(p, "in_flight_misalignment"),
        measure_sigma(q, "in_flight_misalignment"),
    );
    assert!((a / b - 0.5).abs() < 1e-9, "{a} / {b}");
}

#[test]
fn flight_off_is_the_file_without_its_load_case() {
    let tmp = tempfile::tempdir().unwrap();
    let t = trade(FLAP, &tmp.path().join("trade"), &["flight=on,off"]);
    let (on, off) = (&points(&t)[0], &points(&t)[1]);
    assert_eq!(
        (on["labels"][0].as_str(), off["labels"][0].as_str()),
        (Some("on"), Some("off"))
    );
    // The same flap with `flight_misalign` (and its roller) taken out of [mechanism.inputs].
    let text = std::fs::read_to_string(root().join(FLAP)).unwrap();
    let cut = text
        .lines()
        .filter(|l| !l.starts_with("flight_misalign") && !l.starts_with("flight_roller"))
        .collect::<Vec<_>>()
        .join("\n");
    assert_eq!(text.lines().count(), cut.lines().count() + 2);
    let dir = tmp.path().join("edited");
    std::fs::create_dir_all(&dir).unwrap();
    let csv = "paper_table1_stiffness_kN_per_m.csv";
    std::fs::copy(root().join("assemblies").join(csv), dir.join(csv)).unwrap();
    let edited = dir.join("fowler_flap.toml");
    std::fs::write(&edited, cut).unwrap();
    ok(&[
        "run",
        s(&edited),
        "--samples",
        N,
        "--out",
        s(&tmp.path().join("run")),
    ]);
    let run = summary(&tmp.path().join("run"), "fowler_flap");
    let mech = &run["mechanism"];
    assert_eq!(off["jam"], mech["jam"]);
    assert_eq!(
        off["max_force"]["mean_n"],
        mech["max_force"]["capability"]["mean"]
    );
    assert_eq!(
        off["max_force"]["q99865_n"],
        mech["max_force"]["capability"]["q99865"]
    );
    // The load case adds to the force: the assembled state alone jams no more often.
    assert!(
        on["max_force"]["mean_n"].as_f64() > off["max_force"]["mean_n"].as_f64(),
        "{on} {off}"
    );
    assert!(on["jam"]["events"].as_u64() >= off["jam"]["events"].as_u64());
    // The geometry is the same: the same measures (their moments merge by jam class, so the
    // last digits follow the jams), the same pretension (sketches and counts, exact).
    for (a, b) in on["measures"]
        .as_array()
        .unwrap()
        .iter()
        .zip(off["measures"].as_array().unwrap())
    {
        assert_eq!(a["name"], b["name"]);
        let (sa, sb) = (a["sigma"].as_f64().unwrap(), b["sigma"].as_f64().unwrap());
        let (ma, mb) = (a["mean"].as_f64().unwrap(), b["mean"].as_f64().unwrap());
        assert!((sa - sb).abs() <= 1e-12 * sa, "{a} {b}");
        assert!((ma - mb).abs() <= 1e-12 * sa, "{a} {b}");
    }
    assert_eq!(on["pretension"], off["pretension"]);
    // The file without a load case has nothing to switch off.
    let mut args = vec![
        "trade",
        s(&edited),
        "--samples",
        "100",
        "--vary",
        "flight=on,off",
    ];
    let out = tmp.path().join("refused");
    args.extend(["--out", s(&out)]);
    let e = fails(&args);
    assert!(
        e.contains("--vary flight")
            && e.contains("no in-flight load case")
            && e.contains("flight_misalign"),
        "{e}"
    );
    assert!(!out.exists());
}

#[test]
fn every_trade_point_has_its_pretension_and_tooling_off_has_more() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("trade");
    let t = trade(FLAP, &dir, &["tooling=on,off"]);
    let (on, off) = (&points(&t)[0], &points(&t)[1]);
    let pre = |p: &Value| p["pretension"]["pretension_m"].as_f64().unwrap();
    // Paper section 4: without the false flap and false wing the rollers no longer fit with
    // clearance; the assembly carries more pretension.
    assert!(pre(off) > pre(on), "off {} vs on {}", pre(off), pre(on));
    for p in [on, off] {
        let (v, lo, hi) = (
            p["pretension"]["interference_probability"][0]
                .as_f64()
                .unwrap(),
            p["pretension"]["interference_probability"][1]
                .as_f64()
                .unwrap(),
            p["pretension"]["interference_probability"][2]
                .as_f64()
                .unwrap(),
        );
        assert!((0.0..=1.0).contains(&v) && lo <= v && v <= hi, "{p}");
    }
    // The tooling-on point is the plain run's largest pretension.
    ok(&[
        "run",
        FLAP,
        "--samples",
        N,
        "--out",
        s(&tmp.path().join("run")),
    ]);
    let run = summary(&tmp.path().join("run"), "fowler_flap");
    let (roller, p_run, _) = worst_pretension(&run);
    assert_eq!(on["pretension"]["roller"], roller.as_str());
    assert_eq!(pre(on), p_run);
    // trade.csv: the pretension in mm beside P(interference).
    let csv = std::fs::read_to_string(dir.join("fowler_flap/trade.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv.lines().map(|l| l.split(',').collect()).collect();
    let col = |name: &str| rows[0].iter().position(|c| *c == name).unwrap();
    let (r, mm, pi) = (
        col("pretension_roller"),
        col("pretension_mm"),
        col("p_interference"),
    );
    assert_eq!(rows[1][0], "on");
    assert_eq!(rows[1][r], roller);
    let mm_on: f64 = rows[1][mm].parse().unwrap();
    assert!((mm_on - pre(on) * 1e3).abs() < 1e-12, "{mm_on}");
    let pi_off: f64 = rows[2][pi].parse().unwrap();
    assert_eq!(
        Some(pi_off),
        off["pretension"]["interference_probability"][0].as_f64()
    );
    // The chart: tooling as two labelled categories, a pretension panel in mm.
    let svg = std::fs::read_to_string(dir.join("fowler_flap/trade.svg")).unwrap();
    assert!(svg.contains("fowler_flap: largest roller pretension vs tooling"));
    assert!(svg.contains(">Pretension [mm]<"));
    assert!(svg.contains(">on<") && svg.contains(">off<"));
    assert!(!svg.contains("0 = on"), "no 0..1 number axis");
}
