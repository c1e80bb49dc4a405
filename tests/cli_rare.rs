//! `flapstack run --method is|subset --event ...` and `trade --method` on the files of only
//! variation sources and measures: the force-only jam model's four failure modes are all
//! found and reported, the methods agree with each other and with plain Monte Carlo, and a
//! two-sided measure event is P(outside the spec) with the closed-form value.

use std::path::{Path, PathBuf};

use statrs::distribution::{ContinuousCDF, Normal};

mod cli_common;
use cli_common::{outcome, root, summary};

/// The force-only model with the actuator limit set to `limit` (text replacement).
fn force_only(dir: &Path, limit: &str) -> PathBuf {
    let text = std::fs::read_to_string(root().join("assemblies/force_only_jam.toml")).unwrap();
    let text = text
        .replace(
            "actuator_limit = \"3 kN\"",
            &format!("actuator_limit = \"{limit}\""),
        )
        .replace(
            "stiffness = { csv = \"paper_table1",
            &format!(
                "stiffness = {{ csv = \"{}/assemblies/paper_table1",
                root().display()
            ),
        );
    let p = dir.join("force_only_jam.toml");
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn every_jam_mode_of_the_force_only_model_is_found_and_both_methods_agree() {
    let tmp = tempfile::tempdir().unwrap();
    let file = force_only(tmp.path(), "3 kN");
    let mut p = Vec::new();
    for method in ["is", "subset"] {
        let out = tmp.path().join(method);
        let (ok, stdout, stderr) = outcome(&[
            "run",
            file.to_str().unwrap(),
            "--samples",
            "4096",
            "--method",
            method,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(ok, "{stderr}");
        assert!(stdout.contains("design point 4:"), "{stdout}");
        let s = summary(&out, "force_only_jam");
        let ev = &s["rare_event"];
        assert_eq!(ev["side"], "above");
        // Four modes: either actuator, either sense of twist; by symmetry of the panel each
        // carries a similar share (19-34 % measured), none is missed.
        let dps = ev["design_points"].as_array().unwrap();
        assert_eq!(dps.len(), 4, "{}", ev["design_points"]);
        let shares: Vec<f64> = dps
            .iter()
            .map(|d| d["probability_share"].as_f64().unwrap())
            .collect();
        assert!((shares.iter().sum::<f64>() - 1.0).abs() < 1e-9);
        assert!(shares.iter().all(|s| *s > 0.1), "{shares:?}");
        // Each direction is a twist of two tracks: its two largest inputs carry > 80 % of alpha².
        for d in dps {
            let dir = d["direction"].as_array().unwrap();
            let a2: f64 = dir[..2]
                .iter()
                .map(|x| x["alpha"].as_f64().unwrap().powi(2))
                .sum();
            assert!(a2 > 0.8, "{d}");
            assert!(dir[0]["input"].as_str().unwrap().starts_with("track"));
        }
        let r = &ev["result"];
        assert_eq!(r["status"], "converged", "{}", r["notes"]);
        let checks = r["cross_checks"].as_array().unwrap();
        assert!(checks.iter().all(|c| c["agrees"] == true), "{checks:?}");
        assert!(checks.iter().any(|c| c["method"] == "monte_carlo"));
        p.push((
            r["probability"].as_f64().unwrap(),
            r["ci_low"].as_f64().unwrap(),
            r["ci_high"].as_f64().unwrap(),
        ));
    }
    eprintln!("IS {:?}, subset {:?}", p[0], p[1]);
    // The two estimates agree as the cross-check judges (logs within 3 combined standard
    // deviations, each s = ln(hi/lo)/(2·1.96) from its 95 % interval), and P is of the order
    // the jam model gives (~1e-7).
    let s = |q: (f64, f64, f64)| (q.2 / q.1).ln() / (2.0 * 1.959_964);
    let combined = (s(p[0]).powi(2) + s(p[1]).powi(2)).sqrt();
    assert!((p[0].0.ln() - p[1].0.ln()).abs() <= 3.0 * combined);
    assert!(p[0].0 > 1e-8 && p[0].0 < 1e-6);
}

#[test]
fn rare_estimates_agree_with_plain_monte_carlo_where_it_sees_jams() {
    // At 1.1 kN the force-only model jams in about 1.6e-3 of the samples: 60 000 Monte Carlo
    // samples see ~100 jams, an independent reference for both methods.
    let tmp = tempfile::tempdir().unwrap();
    let file = force_only(tmp.path(), "1.1 kN");
    for method in ["is", "subset"] {
        let out = tmp.path().join(method);
        let (ok, _, stderr) = outcome(&[
            "run",
            file.to_str().unwrap(),
            "--samples",
            "60000",
            "--method",
            method,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(ok, "{stderr}");
        let s = summary(&out, "force_only_jam");
        let r = &s["rare_event"]["result"];
        let mc = &s["mechanism"]["jam"];
        eprintln!(
            "{method}: {} [{}, {}] vs MC {} jams of {}",
            r["probability"], r["ci_low"], r["ci_high"], mc["events"], mc["trials"]
        );
        assert!(mc["events"].as_u64().unwrap() >= 10);
        assert_eq!(r["status"], "converged", "{}", r["notes"]);
        let checks = r["cross_checks"].as_array().unwrap();
        let m = checks
            .iter()
            .find(|c| c["method"] == "monte_carlo")
            .unwrap();
        assert_eq!(m["agrees"], true);
    }
}

/// A textbook stack with its gap N(0.5 mm, 0.0333 mm) and limits `below` and `above`
/// sigmas from the mean (the normal variant of `linear_stack.toml`).
fn normal_stack(dir: &Path, below: f64, above: f64) -> PathBuf {
    let base = std::fs::read_to_string(root().join("assemblies/linear_stack.toml")).unwrap();
    let sigma = 4f64.sqrt() * 0.1 / 6.0;
    let text = base
        .replace(", dist = \"uniform\"", "")
        .replace(", dist = \"triangular\"", "")
        .replace("value = \"0.08 mm\"", "value = \"0.10 mm\"")
        .replace("value = \"0.06 mm\"", "value = \"0.10 mm\"")
        .replace(
            "{ feature = \"lid\", kind = \"profile\", value = \"0.10 mm\", datums = \"A\" },",
            "",
        )
        .replace(
            "lsl = \"0.4 mm\"\nusl = \"0.6 mm\"",
            &format!(
                "lsl = \"{:.12} mm\"\nusl = \"{:.12} mm\"",
                0.5 - below * sigma,
                0.5 + above * sigma
            ),
        );
    let p = dir.join("normal_stack.toml");
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn a_two_sided_event_is_both_tails_and_one_side_is_one() {
    let tmp = tempfile::tempdir().unwrap();
    let (below, above) = (4.2, 4.6);
    let file = normal_stack(tmp.path(), below, above);
    let phi = |b: f64| Normal::standard().cdf(-b);
    let name = std::fs::read_to_string(&file)
        .unwrap()
        .lines()
        .find_map(|l| {
            l.strip_prefix("name = \"")
                .map(|n| n.trim_end_matches('"').to_string())
        })
        .unwrap();
    let measure = "lid_gap";
    for (event, exact, side) in [
        (measure.to_string(), phi(below) + phi(above), "outside"),
        (format!("{measure}:above"), phi(above), "above"),
        (format!("{measure}:below"), phi(below), "below"),
    ] {
        let out = tmp.path().join(side);
        let (ok, _, stderr) = outcome(&[
            "run",
            file.to_str().unwrap(),
            "--samples",
            "4096",
            "--method",
            "is",
            "--event",
            &event,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(ok, "{stderr}");
        let s = summary(&out, &name);
        let ev = &s["rare_event"];
        assert_eq!(ev["side"], side);
        let r = &ev["result"];
        let p = r["probability"].as_f64().unwrap();
        let cov = r["cov"].as_f64().unwrap();
        eprintln!("{event}: {p:e} vs exact {exact:e}, CoV {cov}");
        assert!((p / exact - 1.0).abs() < 3.3 * cov, "{p} vs {exact}");
        let n = if side == "outside" { 2 } else { 1 };
        assert_eq!(ev["design_points"].as_array().unwrap().len(), n);
    }
    let (ok, _, stderr) = outcome(&[
        "run",
        file.to_str().unwrap(),
        "--samples",
        "100",
        "--method",
        "is",
        "--event",
        "lid_gap:sideways",
    ]);
    assert!(!ok);
    assert!(stderr.contains("unknown side `sideways`"), "{stderr}");
}

#[test]
fn trade_with_a_rare_event_method_per_point() {
    let tmp = tempfile::tempdir().unwrap();
    let file = force_only(tmp.path(), "3 kN");
    let (ok, stdout, stderr) = outcome(&[
        "trade",
        file.to_str().unwrap(),
        "--vary",
        "limit=2.6kN,3kN",
        "--samples",
        "4096",
        "--method",
        "subset",
        "--out",
        tmp.path().to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("P(jam) SuS"), "{stdout}");
    let csv = std::fs::read_to_string(tmp.path().join("force_only_jam/trade.csv")).unwrap();
    let head: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = head.iter().position(|h| *h == "rare_p_jam").unwrap();
    let p: Vec<f64> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(col).unwrap().parse().unwrap())
        .collect();
    // A higher limit jams less: ~1e-7 at 3 kN, several times that at 2.6 kN.
    assert!(p[0] > 2.0 * p[1] && p[1] > 1e-8, "{p:?}");
}

/// A shipped mechanism with its actuator limit `from` replaced by `to` (text replacement).
fn with_limit(dir: &Path, name: &str, from: &str, to: &str) -> PathBuf {
    let text = std::fs::read_to_string(root().join(format!("assemblies/{name}.toml"))).unwrap();
    let old = format!("actuator_limit = \"{from}\"");
    assert!(text.contains(&old), "{name}: no `{old}`");
    // The files it reads (stiffness tables, panel matrices) beside it.
    for e in std::fs::read_dir(root().join("assemblies")).unwrap() {
        let f = e.unwrap().path();
        if matches!(f.extension().and_then(|x| x.to_str()), Some("csv" | "pch")) {
            std::fs::copy(&f, dir.join(f.file_name().unwrap())).unwrap();
        }
    }
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(
        &p,
        text.replace(&old, &format!("actuator_limit = \"{to}\"")),
    )
    .unwrap();
    p
}

#[test]
fn the_slat_and_the_three_track_flap_agree_with_monte_carlo_by_both_methods() {
    // Limits lowered to where plain Monte Carlo counts jams: the slat's max actuator force is
    // 2.68 ± 0.14 kN (99.865 % quantile 3.21 kN), the three-track flap's 5.062 kN ± 6 N
    // (99.865 % quantile 5.080 kN). Both estimators, each with its own cross-check, and the
    // run's Monte Carlo count of the same jam must agree (status converged), and the two
    // estimates' intervals must overlap each other.
    let tmp = tempfile::tempdir().unwrap();
    for (name, from, to, samples) in [
        ("slat_two_track", "3.5 kN", "2.48 kN", "12000"),
        ("three_track_flap", "7 kN", "5.08 kN", "20000"),
    ] {
        let file = with_limit(tmp.path(), name, from, to);
        let mut p = Vec::new();
        for method in ["is", "subset"] {
            let out = tmp.path().join(format!("{name}-{method}"));
            let (ok, _, stderr) = outcome(&[
                "run",
                file.to_str().unwrap(),
                "--samples",
                samples,
                "--method",
                method,
                "--out",
                out.to_str().unwrap(),
            ]);
            assert!(ok, "{name} {method}: {stderr}");
            let s = summary(&out, name);
            let r = &s["rare_event"]["result"];
            let mc = &s["mechanism"]["jam"];
            eprintln!(
                "{name} {method}: {} [{}, {}] CoV {}, {} evaluations vs MC {} jams of {}",
                r["probability"],
                r["ci_low"],
                r["ci_high"],
                r["cov"],
                r["evaluations"],
                mc["events"],
                mc["trials"]
            );
            assert!(
                mc["events"].as_u64().unwrap() >= 10,
                "{name}: MC cannot count"
            );
            assert_eq!(r["status"], "converged", "{name} {method}: {}", r["notes"]);
            let checks = r["cross_checks"].as_array().unwrap();
            assert!(
                checks.iter().any(|c| c["method"] == "monte_carlo"),
                "{name} {method}: no Monte Carlo check"
            );
            assert!(checks.iter().all(|c| c["agrees"] == true), "{checks:?}");
            p.push((
                r["probability"].as_f64().unwrap(),
                r["ci_low"].as_f64().unwrap(),
                r["ci_high"].as_f64().unwrap(),
            ));
        }
        assert!(
            p[0].1 <= p[1].2 && p[1].1 <= p[0].2,
            "{name}: IS {:?} and subset {:?} disagree",
            p[0],
            p[1]
        );
    }
}

#[test]
fn the_slat_beyond_monte_carlo_is_estimated_alike_by_both_methods() {
    // The slat's force is its air load with a 10 N spread (its carriages turn as one): at
    // 2.495 kN the jam is too rare for a small Monte Carlo (none in 200 000); importance
    // sampling and subset simulation, independent estimators, must agree within their stated
    // uncertainty (the cross-check's 3 combined log standard deviations).
    let tmp = tempfile::tempdir().unwrap();
    let file = with_limit(tmp.path(), "slat_two_track", "3.5 kN", "2.495 kN");
    let mut r = Vec::new();
    for method in ["is", "subset"] {
        let out = tmp.path().join(method);
        let (ok, _, stderr) = outcome(&[
            "run",
            file.to_str().unwrap(),
            "--samples",
            "1024",
            "--method",
            method,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(ok, "{method}: {stderr}");
        let s = summary(&out, "slat_two_track");
        let e = s["rare_event"]["result"].clone();
        assert_eq!(e["status"], "converged", "{method}: {}", e["notes"]);
        eprintln!(
            "slat {method}: {} CoV {} [{}, {}]",
            e["probability"], e["cov"], e["ci_low"], e["ci_high"]
        );
        r.push((
            e["probability"].as_f64().unwrap(),
            e["cov"].as_f64().unwrap(),
        ));
    }
    let s2 = (1.0 + r[0].1 * r[0].1).ln() + (1.0 + r[1].1 * r[1].1).ln();
    assert!(
        (r[0].0.ln() - r[1].0.ln()).abs() <= 3.0 * s2.sqrt(),
        "{r:?}"
    );
    assert!(r[0].0 > 1e-9 && r[0].0 < 1e-4, "{r:?}");
}

#[test]
fn an_estimate_far_out_keeps_its_cov_and_every_output_says_the_tails_decide() {
    // The shipped three-track flap at its 7 kN limit: the design point is 32.4 standard
    // deviations out (flight torsion), P = Phi(-32.4) ~ 1e-230. The weights' squares underflow
    // there; the CoV must still be the plane's theory (about 6 % at 1e4 samples: CoV^2 ~
    // 1.25 beta / N), and the terminal, summary.json and report.html say that such a figure
    // is the assumed tails, not a rate.
    let tmp = tempfile::tempdir().unwrap();
    let file = root().join("assemblies/three_track_flap.toml");
    let out = tmp.path().join("far");
    let (ok, stdout, stderr) = outcome(&[
        "run",
        file.to_str().unwrap(),
        "--samples",
        "4000",
        "--method",
        "is",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    let s = summary(&out, "three_track_flap");
    let r = &s["rare_event"]["result"];
    let p = r["probability"].as_f64().unwrap();
    let cov = r["cov"].as_f64().unwrap();
    assert!(p > 0.0 && p < 1e-200, "{p}");
    assert!((0.04..0.09).contains(&cov), "CoV {cov}");
    assert!(r["ci_low"].as_f64().unwrap() < p && p < r["ci_high"].as_f64().unwrap());
    let said = "is below 1e-15: the failure needs the inputs 32.4 standard deviations out";
    assert!(stdout.contains(said), "{stdout}");
    assert!(r["notes"].to_string().contains(said), "{}", r["notes"]);
    let html = std::fs::read_to_string(out.join("three_track_flap/report.html")).unwrap();
    assert!(html.contains(said), "report.html");
}

#[test]
fn a_rare_event_that_cannot_run_is_refused_before_any_sample() {
    let tmp = tempfile::tempdir().unwrap();
    let file = force_only(tmp.path(), "3 kN");
    let out = tmp.path().join("out");
    let f = file.to_str().unwrap();
    let o = out.to_str().unwrap();
    for (args, says) in [
        (
            vec![
                "run",
                f,
                "--method",
                "is",
                "--event",
                "no_such_output",
                "--out",
                o,
            ],
            "no output `no_such_output`",
        ),
        (
            vec!["run", f, "--event", "max_actuator_force", "--out", o],
            "give --method is or --method subset",
        ),
        (
            vec!["run", f, "--method", "subset", "--shard", "1/2", "--out", o],
            "a --shard task cannot",
        ),
    ] {
        let (ok, _, stderr) = outcome(&args);
        assert!(!ok, "{args:?} ran");
        assert!(stderr.contains(says), "{args:?}: {stderr}");
        // Refused before the study: nothing was written.
        assert!(
            !out.join("force_only_jam").exists(),
            "{args:?} wrote a report"
        );
    }
}
