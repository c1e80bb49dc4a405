//! Measured data and correlated inputs through the whole study: a correlated linear stack
//! against its closed form, an empirical contributor against its data's own moments, a QIF
//! results file feeding a study, and bad data and impossible correlation matrices refused with
//! file, line and the pair that breaks them.

use flapstack::input::AssemblyFile;
use flapstack::montecarlo::NoObserver;
use flapstack::study::result::{StudyResult, Timing};
use flapstack::study::run::{Provenance, Study, finish};
use std::path::PathBuf;

mod cli_common;
use cli_common::{fails, root, s};

/// Writes `files` (name, text) into a fresh folder and reads `stack.toml` there.
fn read(files: &[(&str, &str)]) -> (tempfile::TempDir, Result<AssemblyFile, String>) {
    let dir = tempfile::tempdir().unwrap();
    for (name, text) in files {
        std::fs::write(dir.path().join(name), text).unwrap();
    }
    let r = flapstack::input::load(&dir.path().join("stack.toml")).map_err(|e| e.to_string());
    (dir, r)
}

fn study(file: &AssemblyFile, n: u64) -> StudyResult {
    let asm = file.assembly.as_ref().expect("tolerance model");
    let study = Study::new(asm, None).unwrap();
    let partial = study.run(n, 11, None, None, &NoObserver).unwrap();
    let prov = Provenance {
        name: &file.name,
        description: &file.description,
        fingerprint: &file.fingerprint,
        warnings: vec![],
        assumptions: vec![],
        tolerance_scale: 1.0,
    };
    let timing = Timing {
        elapsed_s: 0.0,
        samples_per_s: 0.0,
        threads: 1,
        date: String::new(),
        peak_rss_bytes: None,
    };
    finish(&study, &partial, 0.95, prov, timing).unwrap()
}

const HEAD: &str = "[assembly]\nname = \"m\"\n[study]\nsamples = 1000\n";

fn chain(contributors: &str, extra: &str) -> String {
    format!(
        "{HEAD}[[stack]]\nname = \"gap\"\nunit = \"mm\"\ncontributors = [\n{contributors}\n]\n{extra}"
    )
}

#[test]
fn a_correlated_pair_matches_the_closed_form_sigma() {
    // a: normal +/-0.3 mm (sigma 0.1), b: normal +/-0.6 mm (sigma 0.2), c: uniform +/-0.2
    // (sigma 0.11547), rho(a, b) = 0.5 and rho(a, c) = -0.3 in normal scores. For normal
    // marginals the value correlation is rho itself: var = .01 + .04 + 2 (.5)(.1)(.2) = 0.07
    // from a and b; for the uniform, the Pearson correlation of a normal and its copula
    // uniform is rho sqrt(3/pi) (the uniform is Phi of a normal): -0.3 * 0.977205 = -0.293162.
    // sign of c is -1, so + 2 * 0.293162 * .1 * .11547 and var = 0.07 + 0.013333 + 0.006770.
    let text = chain(
        r#"{ name = "a", nominal = 10, tol = 0.3 },
{ name = "b", nominal = 5, tol = 0.6 },
{ name = "c", nominal = 2, tol = 0.2, dist = "uniform", sign = -1 },"#,
        r#"[[correlation]]
inputs = ["gap.a", "gap.b"]
rho = 0.5
[[correlation]]
inputs = ["gap.a", "gap.c"]
rho = -0.3
"#,
    );
    let (_d, f) = read(&[("stack.toml", &text)]);
    let f = f.unwrap();
    let r = study(&f, 400_000);
    let cap = &r.measures[0].mc.capability;
    let s_c = 0.2e-3 / 3f64.sqrt();
    let r_ac = -0.3 * (3.0 / std::f64::consts::PI).sqrt();
    let var = 0.1e-3f64.powi(2) + 0.2e-3f64.powi(2) + s_c * s_c + 2.0 * 0.5 * 0.1e-3 * 0.2e-3
        - 2.0 * r_ac * 0.1e-3 * s_c;
    // The sample sigma's relative error at n = 400000 is about 1 / sqrt(2n) = 0.0011.
    assert!(
        (cap.sigma_overall / var.sqrt() - 1.0).abs() < 0.006,
        "{} vs {}",
        cap.sigma_overall,
        var.sqrt()
    );
    assert!(
        (cap.mean - 13e-3).abs() < 5.0 * var.sqrt() / 632.0,
        "{}",
        cap.mean
    );
    // Achieved rank correlations against (6/pi) asin(rho/2).
    assert_eq!(r.correlations.len(), 2);
    for c in &r.correlations {
        assert!((c.rank_achieved - c.rank_target).abs() < 0.015, "{c:?}");
    }
    // Without the correlation the same stack is the independent sum.
    let plain = chain(
        r#"{ name = "a", nominal = 10, tol = 0.3 },
{ name = "b", nominal = 5, tol = 0.6 },
{ name = "c", nominal = 2, tol = 0.2, dist = "uniform", sign = -1 },"#,
        "",
    );
    let (_d, f) = read(&[("stack.toml", &plain)]);
    let r = study(&f.unwrap(), 100_000);
    let s = r.measures[0].mc.capability.sigma_overall;
    let indep = (0.1e-3f64.powi(2) + 0.2e-3f64.powi(2) + s_c * s_c).sqrt();
    assert!((s / indep - 1.0).abs() < 0.012, "{s} vs {indep}");
}

#[test]
fn results_are_the_same_for_any_thread_count() {
    let text = chain(
        r#"{ name = "a", nominal = 10, tol = 0.3, dist = "lognormal", shape = 0.4 },
{ name = "b", nominal = 5, tol = 0.6, dist = "weibull", shape = 1.5 },
{ name = "c", nominal = 2, tol = 0.2, dist = "beta", alpha = 2, beta = 5 },"#,
        "[[correlation]]\ninputs = [\"gap.a\", \"gap.b\", \"gap.c\"]\nmatrix = [[1, 0.4, 0.2], [0.4, 1, 0.1], [0.2, 0.1, 1]]\n",
    );
    let (_d, f) = read(&[("stack.toml", &text)]);
    let f = f.unwrap();
    let asm = f.assembly.as_ref().unwrap();
    let study = Study::new(asm, None).unwrap();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let a = one.install(|| study.run(50_000, 3, None, None, &NoObserver).unwrap());
    let b = study.run(50_000, 3, None, None, &NoObserver).unwrap();
    assert_eq!(
        serde_json::to_string(&a).unwrap(),
        serde_json::to_string(&b).unwrap()
    );
}

fn data_csv() -> (String, Vec<f64>) {
    // Generated deviations (mm): a skewed set, so the check is not only of a normal.
    let v: Vec<f64> = (0..40)
        .map(|i| {
            let x = (i as f64 * 0.61803398875).fract();
            0.02 + 0.09 * x * x - 0.03 * (i % 3) as f64
        })
        .collect();
    let mut s = String::from("part,offset,other\n");
    for (i, x) in v.iter().enumerate() {
        s.push_str(&format!("{},{x},1\n", i + 1));
    }
    (s, v)
}

#[test]
fn an_empirical_contributor_reproduces_its_datas_mean_and_variance() {
    let (csv, v) = data_csv();
    let text = chain(
        r#"{ name = "a", nominal = 10, tol = 0.2, data = { csv = "supports.csv", column = "offset" } },"#,
        "",
    );
    let (_d, f) = read(&[("stack.toml", &text), ("supports.csv", &csv)]);
    let f = f.unwrap();
    let r = study(&f, 200_000);
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    // Resampling with equal weights: the population variance (1/n) of the data.
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
    let cap = &r.measures[0].mc.capability;
    let sd = var.sqrt() * 1e-3;
    assert!(
        (cap.mean - (10e-3 + mean * 1e-3)).abs() < 5.0 * sd / (2e5f64).sqrt(),
        "{} vs {}",
        cap.mean,
        10e-3 + mean * 1e-3
    );
    assert!(
        (cap.sigma_overall / sd - 1.0).abs() < 0.01,
        "{} vs {sd}",
        cap.sigma_overall
    );
    // The zone stays the drawing's for the worst case.
    assert!((r.measures[0].worst_case_half - 0.2e-3).abs() < 1e-12);
    let m = &r.measured_inputs[0];
    assert_eq!(m.data.n, 40);
    assert_eq!(m.data.model, "empirical");
    assert!((m.data.mean - mean).abs() < 1e-12);
    assert_eq!(m.zone, [-0.2, 0.2]);
}

#[test]
fn a_fitted_normal_and_the_spc_summary_give_their_parameters() {
    let (csv, v) = data_csv();
    let text = chain(
        r#"{ name = "a", nominal = 10, tol = 0.2, data = { csv = "supports.csv", column = "offset", fit = "normal" } },
{ name = "b", nominal = 1, tol = 0.1, data = { mean = 0.01, sigma = 0.02, n = 25 } },"#,
        "",
    );
    let (_d, f) = read(&[("stack.toml", &text), ("supports.csv", &csv)]);
    let r = study(&f.unwrap(), 200_000);
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let s = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    let a = &r.measured_inputs[0].data;
    assert_eq!(a.model, "normal");
    assert!(a.anderson_darling.is_some());
    assert!((a.params[1].1 - s).abs() < 1e-12);
    let cap = &r.measures[0].mc.capability;
    let sigma = (s * s + 0.02f64.powi(2)).sqrt() * 1e-3;
    assert!((cap.sigma_overall / sigma - 1.0).abs() < 0.01);
    assert!((cap.mean - (11e-3 + (mean + 0.01) * 1e-3)).abs() < 5.0 * sigma / 447.0);
    let b = &r.measured_inputs[1].data;
    // Student t (24 dof) 2.0639 x 0.02 / 5 = 0.008256 either side of the mean.
    assert!(
        (b.mean_interval[1] - 0.01 - 0.008_256).abs() < 1e-5,
        "{b:?}"
    );
}

#[test]
fn a_qif_results_file_feeds_a_study() {
    let qif =
        std::fs::read_to_string(root().join("tests/data/qif/SheetMetal_QIF_Results_6_samples.QIF"))
            .unwrap();
    let text = chain(
        r#"{ name = "a", nominal = 10, tol = 1.0, data = { qif = "parts.qif", characteristic = "W1RFTMRA02V" } },"#,
        "",
    );
    let (_d, f) = read(&[("stack.toml", &text), ("parts.qif", &qif)]);
    let r = study(&f.unwrap(), 100_000);
    let m = &r.measured_inputs[0].data;
    assert_eq!(m.n, 6);
    assert_eq!(m.unit, "mm");
    let cap = &r.measures[0].mc.capability;
    assert!((cap.mean - (10e-3 + m.mean * 1e-3)).abs() < 5.0 * m.sigma * 1e-3 / 316.0);
}

fn refused(files: &[(&str, &str)]) -> String {
    let (_d, r) = read(files);
    match r {
        Ok(_) => panic!("the file should be refused"),
        Err(e) => e,
    }
}

#[test]
fn bad_data_is_refused_with_file_and_line() {
    let text = chain(
        r#"{ name = "a", nominal = 10, tol = 0.2, data = { csv = "d.csv", column = "x" } },"#,
        "",
    );
    let e = refused(&[("stack.toml", &text), ("d.csv", "x\n0.1\nabc\n")]);
    assert!(
        e.contains("d.csv:3:1") && e.contains("`abc` is not a number"),
        "{e}"
    );
    let e = refused(&[("stack.toml", &text), ("d.csv", "x\n0.1\nNaN\n")]);
    assert!(
        e.contains("d.csv:3:1") && e.contains("not a finite number"),
        "{e}"
    );
    let e = refused(&[("stack.toml", &text), ("d.csv", "x,y\n,1\n,2\n")]);
    assert!(
        e.contains("d.csv:1:1") && e.contains("has 0 value(s)"),
        "{e}"
    );
    let e = refused(&[("stack.toml", &text), ("d.csv", "y\n1\n2\n")]);
    assert!(e.contains("no column `x`"), "{e}");
    let e = refused(&[("stack.toml", &text)]);
    assert!(
        e.contains("contributors[0].data.csv") && e.contains("cannot read"),
        "{e}"
    );
}

#[test]
fn check_refuses_a_matrix_that_is_not_positive_definite_naming_the_pair() {
    let text = chain(
        r#"{ name = "a", nominal = 10, tol = 0.3 },
{ name = "b", nominal = 5, tol = 0.6 },
{ name = "c", nominal = 2, tol = 0.2 },"#,
        "[[correlation]]\ninputs = [\"gap.a\", \"gap.b\", \"gap.c\"]\nmatrix = [[1, 0.9, 0], [0.9, 1, 0.6], [0, 0.6, 1]]\n",
    );
    let e = refused(&[("stack.toml", &text)]);
    assert!(
        e.contains("not positive definite") && e.contains("`gap.b`, `gap.c` (rho 0.6)"),
        "{e}"
    );
    // The file position of the entry: the `0.6` of the matrix's second row, line 15.
    assert!(e.contains("stack.toml:15:"), "{e}");
    // Through the binary: `check` exits non-zero with the message.
    let dir = tempfile::tempdir().unwrap();
    let p: PathBuf = dir.path().join("stack.toml");
    std::fs::write(&p, &text).unwrap();
    let err = fails(&["check", s(&p)]);
    assert!(err.contains("`gap.b`, `gap.c`"), "{err}");
    let e = refused(&[(
        "stack.toml",
        &chain(
            r#"{ name = "a", nominal = 10, tol = 0.3 },"#,
            "[[correlation]]\ninputs = [\"gap.a\", \"gap.z\"]\nrho = 0.2\n",
        ),
    )]);
    assert!(e.contains("unknown input `gap.z`"), "{e}");
}

#[test]
fn a_measured_input_is_neither_allocated_nor_written_as_an_empirical_dist() {
    let text = chain(
        r#"{ name = "a", nominal = 10, tol = 0.2, data = { csv = "d.csv", column = "x" },
  allocate = { min = 0.05, max = 0.3, cost = { model = "reciprocal", b = 1.0 } } },"#,
        "",
    );
    let e = refused(&[("stack.toml", &text), ("d.csv", "x\n0.1\n0.05\n-0.02\n")]);
    assert!(
        e.contains("contributors[0].allocate") && e.contains("not allocated"),
        "{e}"
    );
    let text = chain(
        r#"{ name = "a", nominal = 10, tol = 0.2, dist = "empirical" },"#,
        "",
    );
    let e = refused(&[("stack.toml", &text)]);
    assert!(
        e.contains("unknown distribution `empirical`") && !e.contains("beta, empirical"),
        "{e}"
    );
}
