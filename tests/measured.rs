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
    // The RSS stack carries the pairs' covariance with the same value correlations: the
    // closed form to rounding, and so the Monte Carlo sigma.
    let rss = r.measures[0].rss_sigma;
    assert!(
        (rss / var.sqrt() - 1.0).abs() < 1e-6,
        "{rss} vs {}",
        var.sqrt()
    );
    assert!(
        (cap.sigma_overall / rss - 1.0).abs() < 0.006,
        "{} vs {rss}",
        cap.sigma_overall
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
    assert!((r.measures[0].rss_sigma / indep - 1.0).abs() < 1e-9);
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

/// A plate with a hole (position tolerance, 0.4 mm zone) and a top face (orientation, 0.2 mm
/// over 100 mm), with measured `data` of each; measures along x, y and the diagonal.
fn plate(position_data: &str, orientation_data: &str, extra: &str) -> String {
    format!(
        r#"[assembly]
name = "plate"
[study]
samples = 1000
[[part]]
name = "plate"
datums = ["bottom", "back", "left"]
feature = [
  {{ name = "bottom", kind = "plane", origin = "0, 0, 0 mm", normal = [0, 0, -1] }},
  {{ name = "back", kind = "plane", origin = "0, 0, 0 mm", normal = [-1, 0, 0] }},
  {{ name = "left", kind = "plane", origin = "0, 0, 0 mm", normal = [0, -1, 0] }},
  {{ name = "top", kind = "plane", origin = "50, 50, 20 mm", normal = [0, 0, 1] }},
  {{ name = "hole", kind = "hole", origin = "30, 40, 20 mm", axis = [0, 0, 1], diameter = "8 mm" }},
]
tolerance = [
  {{ feature = "hole", kind = "position", value = "0.4 mm", datums = "A|B|C"{position_data} }},
  {{ feature = "top", kind = "orientation", value = "0.2 mm", length = "100 mm", datums = "A"{orientation_data} }},
]
[[move]]
kind = "fixed"
part = "plate"
[[measure]]
name = "hole_x"
kind = "distance"
from = "plate.back"
to = "plate.hole"
direction = [1, 0, 0]
unit = "mm"
[[measure]]
name = "hole_y"
kind = "distance"
from = "plate.left"
to = "plate.hole"
direction = [0, 1, 0]
unit = "mm"
[[measure]]
name = "hole_diagonal"
kind = "distance"
from = "plate.bottom"
to = "plate.hole"
direction = [0.70710678118654752, 0.70710678118654752, 0]
unit = "mm"
{extra}"#
    )
}

/// Measured hole positions (mm, deviations): x skewed, y correlated with x, 40 parts.
fn positions_csv() -> (String, Vec<f64>, Vec<f64>) {
    let mut x = Vec::new();
    let mut y = Vec::new();
    let mut s = String::from("part,hx,hy,tilt_x,tilt_y\n");
    for i in 0..40 {
        let a = (i as f64 * 0.618_033_988_75).fract();
        let b = (i as f64 * 0.414_213_562_37).fract();
        let (xi, yi) = (
            0.01 + 0.12 * a * a - 0.04,
            -0.02 + 0.6 * (0.12 * a * a) + 0.05 * b,
        );
        s.push_str(&format!("{},{xi},{yi},{},{}\n", i + 1, 0.3 * xi, -0.5 * yi));
        x.push(xi);
        y.push(yi);
    }
    (s, x, y)
}

/// Mean and population variance (what resampling with equal weights gives).
fn moments(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    (m, v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n)
}

#[test]
fn an_empirical_position_tolerance_reproduces_its_datas_moments_per_axis_and_together() {
    let (csv, x, y) = positions_csv();
    let text = plate(
        r#", data = { csv = "holes.csv", columns = ["hx", "hy"] }"#,
        r#", data = { csv = "holes.csv", columns = ["tilt_x", "tilt_y"] }"#,
        "",
    );
    let (_d, f) = read(&[("stack.toml", &text), ("holes.csv", &csv)]);
    let f = f.unwrap();
    let n = 200_000;
    let r = study(&f, n);
    let (mx, vx) = moments(&x);
    let (my, vy) = moments(&y);
    let cov = x
        .iter()
        .zip(&y)
        .map(|(a, b)| (a - mx) * (b - my))
        .sum::<f64>()
        / x.len() as f64;
    assert!(cov / (vx * vy).sqrt() > 0.5, "the data are correlated");
    // Whole rows are resampled: the diagonal's variance carries the data's covariance,
    // (var x + var y + 2 cov) / 2, which independent axes would not.
    let c = std::f64::consts::FRAC_1_SQRT_2;
    let diag = (
        30.0 * c + 40.0 * c + c * (mx + my),
        0.5 * (vx + vy + 2.0 * cov),
    );
    for (k, (nominal, mean, var)) in [
        (30.0, mx, vx),
        (40.0, my, vy),
        (70.0 * c, diag.0 - 70.0 * c, diag.1),
    ]
    .into_iter()
    .enumerate()
    {
        let cap = &r.measures[k].mc.capability;
        let sd = var.sqrt() * 1e-3;
        let want = (nominal + mean) * 1e-3;
        assert!(
            (cap.mean - want).abs() < 5.0 * sd / (n as f64).sqrt(),
            "{}: {} vs {want}",
            r.measures[k].name,
            cap.mean
        );
        assert!(
            (cap.sigma_overall / sd - 1.0).abs() < 0.01,
            "{}: {} vs {sd}",
            r.measures[k].name,
            cap.sigma_overall
        );
        // The RSS stack carries the rows' own correlation.
        assert!(
            (r.measures[k].rss_sigma / sd - 1.0).abs() < 1e-6,
            "{}: RSS {} vs {sd}",
            r.measures[k].name,
            r.measures[k].rss_sigma
        );
    }
    // The zone stays the drawing's for the worst case: +/- 0.2 mm on each axis.
    assert!((r.measures[0].worst_case_half - 0.2e-3).abs() < 1e-12);
    // Each input reports its own column; the tilts are the rise over 100 mm, in mm.
    let names: Vec<&str> = r.measured_inputs.iter().map(|m| m.input.as_str()).collect();
    assert_eq!(
        names,
        [
            "plate.hole position x",
            "plate.hole position y",
            "plate.top orientation rx",
            "plate.top orientation ry"
        ]
    );
    let m = &r.measured_inputs[1];
    assert_eq!(m.data.n, 40);
    assert!((m.data.mean - my).abs() < 1e-12 && m.data.unit == "mm");
    assert_eq!(m.zone, [-0.2, 0.2]);
    let t = &r.measured_inputs[3];
    assert!((t.data.mean + 0.5 * my).abs() < 1e-12, "{t:?}");
    assert!((t.zone[1] - 0.2).abs() < 1e-12, "{t:?}");
    let asm = f.assembly.as_ref().unwrap();
    let rx = asm
        .inputs
        .iter()
        .find(|i| i.name == "plate.top orientation rx")
        .unwrap();
    // 0.3 x mm over 100 mm, in rad.
    assert!((rx.dist.mean() - 0.3 * mx * 1e-3 / 0.1).abs() < 1e-15);
    assert!((rx.dist.worst_case().1 - 0.2 / 100.0).abs() < 1e-15);
}

#[test]
fn a_fitted_position_tolerance_draws_its_axes_independently() {
    let (csv, x, y) = positions_csv();
    let text = plate(
        r#", data = { csv = "holes.csv", columns = ["hx", "hy"], fit = "normal" }"#,
        "",
        "",
    );
    let (_d, f) = read(&[("stack.toml", &text), ("holes.csv", &csv)]);
    let r = study(&f.unwrap(), 100_000);
    // Sample variances (n - 1) of the fitted normals, no covariance.
    let k = x.len() as f64 / (x.len() as f64 - 1.0);
    let want = (0.5 * (moments(&x).1 + moments(&y).1) * k).sqrt() * 1e-3;
    let cap = &r.measures[2].mc.capability;
    assert!(
        (cap.sigma_overall / want - 1.0).abs() < 0.012,
        "{} vs {want}",
        cap.sigma_overall
    );
    assert_eq!(r.measured_inputs[0].data.model, "normal");
}

#[test]
fn bad_position_data_is_refused_naming_file_line_and_field() {
    let (csv, ..) = positions_csv();
    let with = |data: &str, extra: &str, csv_text: &str| {
        refused(&[
            ("stack.toml", &plate(data, "", extra)),
            ("holes.csv", csv_text),
        ])
    };
    let e = with(
        r#", data = { csv = "holes.csv", columns = ["hx"] }"#,
        "",
        &csv,
    );
    assert!(
        e.contains(".data.columns")
            && e.contains("1 column(s) for 2 inputs")
            && e.contains("`plate.hole position x`, `plate.hole position y`"),
        "{e}"
    );
    let e = with(r#", data = { csv = "holes.csv", column = "hx" }"#, "", &csv);
    assert!(
        e.contains("data.column") && e.contains("columns = [...]"),
        "{e}"
    );
    let e = with(r#", data = { mean = 0.0, sigma = 0.01, n = 10 }"#, "", &csv);
    assert!(
        e.contains("data.mean") && e.contains("one column of deviations per input"),
        "{e}"
    );
    let cols = r#", data = { csv = "holes.csv", columns = ["hx", "hy"] }"#;
    let e = with(cols, "", "hx,hy\n0.01,0.02\n0.03,abc\n");
    assert!(
        e.contains("holes.csv:3:6") && e.contains("`abc` is not a number"),
        "{e}"
    );
    let e = with(cols, "", "hx,hy\n0.01,0.02\nNaN,0.01\n");
    assert!(
        e.contains("holes.csv:3:1") && e.contains("not a finite number"),
        "{e}"
    );
    let e = with(cols, "", "hx,hy\n0.01,0.02\n0.03,\n0.01,0.01\n");
    assert!(
        e.contains("holes.csv:3:1") && e.contains("gives `hx` but not `hy`"),
        "{e}"
    );
    let e = with(cols, "", "hx,hy\n0.01,0.02\n,\n");
    assert!(e.contains("have 1 complete row(s)"), "{e}");
    let e = with(
        r#", data = { csv = "holes.csv", columns = ["hx", "hx"] }"#,
        "",
        &csv,
    );
    assert!(e.contains("named twice"), "{e}");
    let e = with(
        r#", modifier = "mmc", data = { csv = "holes.csv", columns = ["hx", "hy"] }"#,
        "",
        &csv,
    );
    assert!(
        e.contains(".modifier") && e.contains("actual locations"),
        "{e}"
    );
    let e = with(
        cols,
        "[[correlation]]\ninputs = [\"plate.hole position y\", \"plate.top orientation rx\"]\nrho = 0.3\n",
        &csv,
    );
    assert!(e.contains("resampled from measured rows"), "{e}");
    // `columns` belongs to a tolerance of several inputs.
    let text = chain(
        r#"{ name = "a", nominal = 10, tol = 0.2, data = { csv = "d.csv", columns = ["x", "y"] } },"#,
        "",
    );
    let e = refused(&[("stack.toml", &text), ("d.csv", "x,y\n1,2\n3,4\n")]);
    assert!(
        e.contains("data.columns") && e.contains("give `column`"),
        "{e}"
    );
}

#[test]
fn the_report_tables_the_measured_inputs() {
    let (csv, v) = data_csv();
    let text = chain(
        r#"{ name = "a", nominal = 10, tol = 0.2, data = { csv = "supports.csv", column = "offset", fit = "normal" } },
{ name = "b", nominal = 1, tol = 0.1 },"#,
        "",
    );
    let (_d, f) = read(&[("stack.toml", &text), ("supports.csv", &csv)]);
    let r = study(&f.unwrap(), 4096);
    let html = String::from_utf8(flapstack::report::html::render(&r, None)).unwrap();
    let at = html.find("<h3>Measured inputs</h3>").expect("the table");
    let table = &html[at..at + html[at..].find("</table>").unwrap()];
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let a2 = r.measured_inputs[0].data.anderson_darling.unwrap();
    // One row, the data's own n, mean (4 significant digits), fit and A^2.
    assert_eq!(table.matches("<tr>").count(), 2, "{table}");
    for cell in [
        "gap.a <span class=\"unit\">[mm]</span>".to_string(),
        "supports.csv column offset".to_string(),
        format!("<td>{}</td>", v.len()),
        format!("<td>{}</td>", flapstack::plot::format_sig(mean, 4)),
        "<td class=\"l\">normal</td>".to_string(),
        format!("<td>{a2:.3}</td>"),
    ] {
        assert!(table.contains(&cell), "{cell} in {table}");
    }
    assert!(html.contains("<dt>A²</dt>"), "the glossary defines A²");
    // Without measured data there is no table.
    let (_d, f) = read(&[(
        "stack.toml",
        &chain(r#"{ name = "b", nominal = 1, tol = 0.1 },"#, ""),
    )]);
    let html = String::from_utf8(flapstack::report::html::render(
        &study(&f.unwrap(), 4096),
        None,
    ))
    .unwrap();
    assert!(!html.contains("Measured inputs") && !html.contains("<dt>A²</dt>"));
}

#[test]
fn measured_rows_stay_whole_in_standard_normal_space_and_for_any_thread_count() {
    let (csv, x, y) = positions_csv();
    let text = plate(
        r#", data = { csv = "holes.csv", columns = ["hx", "hy"] }"#,
        "",
        "",
    );
    let (_d, f) = read(&[("stack.toml", &text), ("holes.csv", &csv)]);
    let f = f.unwrap();
    let asm = f.assembly.as_ref().unwrap();
    let kx = asm
        .inputs
        .iter()
        .position(|i| i.name == "plate.hole position x")
        .unwrap();
    // The rare-event map: y follows x's variate (its own is ignored), so every u gives a
    // measured row.
    let mut scratch = asm.scratch();
    for (ux, uy) in [
        (-2.5, 1.0),
        (-0.3, -3.0),
        (0.0, 0.0),
        (0.7, 2.0),
        (3.1, -1.0),
    ] {
        let mut u = vec![0.0; asm.inputs.len()];
        u[kx] = ux;
        u[kx + 1] = uy;
        asm.set_from_standard_normal(&u, &mut scratch);
        let (vx, vy) = (scratch.values[kx] * 1e3, scratch.values[kx + 1] * 1e3);
        assert!(
            x.iter()
                .zip(&y)
                .any(|(a, b)| (a - vx).abs() < 1e-12 && (b - vy).abs() < 1e-12),
            "({vx}, {vy}) is no measured row"
        );
    }
    let study = Study::new(asm, None).unwrap();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let a = one.install(|| study.run(50_000, 5, None, None, &NoObserver).unwrap());
    let b = study.run(50_000, 5, None, None, &NoObserver).unwrap();
    assert_eq!(
        serde_json::to_string(&a).unwrap(),
        serde_json::to_string(&b).unwrap()
    );
}
