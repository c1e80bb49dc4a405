//! The tolerance model against closed forms, sampled directly (no runner): the shipped textbook
//! assemblies whose answers are known analytically.

use flapstack::assembly::Assembly;
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;

mod common;

use common::load_assembly as load;

/// Sample `n` evaluations; returns per-measure (mean, sigma, min, max).
fn sample(asm: &Assembly, n: usize, seed: u64) -> Vec<(f64, f64, f64, f64)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut s = asm.scratch();
    let m = asm.measures.len();
    let mut out = vec![0.0; m];
    let mut acc = vec![(0.0f64, 0.0f64, f64::INFINITY, f64::NEG_INFINITY); m];
    for _ in 0..n {
        asm.draw(&mut rng, &mut s);
        asm.evaluate(&mut s, &mut out).unwrap();
        for (a, x) in acc.iter_mut().zip(&out) {
            a.0 += x;
            a.1 += x * x;
            a.2 = a.2.min(*x);
            a.3 = a.3.max(*x);
        }
    }
    acc.iter()
        .map(|(s1, s2, lo, hi)| {
            let mean = s1 / n as f64;
            let var = (s2 / n as f64 - mean * mean) * n as f64 / (n - 1) as f64;
            (mean, var.max(0.0).sqrt(), *lo, *hi)
        })
        .collect()
}

#[test]
fn linear_stack_matches_its_closed_form() {
    let asm = load("linear_stack.toml");
    let n = 100_000;
    let r = sample(&asm, n, 11)[0];
    // Closed form (see the file): mean 0.5 mm, sigma 0.038944 mm, worst case 0.5 +/- 0.22 mm.
    let sigma = (3.0 * (0.1e-3f64 / 6.0).powi(2)
        + (0.04e-3f64 / 3f64.sqrt()).powi(2)
        + (0.03e-3f64 / 6f64.sqrt()).powi(2))
    .sqrt();
    assert!((sigma - 0.038944e-3).abs() < 1e-9);
    let se_mean = sigma / (n as f64).sqrt();
    assert!(
        (r.0 - 0.5e-3).abs() < 4.0 * se_mean,
        "mean {} vs 0.5 mm",
        r.0
    );
    // Standard error of sigma ~ sigma / sqrt(2n) = 0.22 %.
    assert!(
        (r.1 - sigma).abs() < 0.01 * sigma,
        "sigma {} vs {sigma}",
        r.1
    );
    // Worst case bounds every sample.
    assert!(
        r.2 >= 0.5e-3 - 0.22e-3 - 1e-12 && r.3 <= 0.5e-3 + 0.22e-3 + 1e-12,
        "{r:?}"
    );
}

#[test]
fn two_pin_float_matches_its_closed_form() {
    let asm = load("pin_hole_float.toml");
    let n = 100_000;
    let r = sample(&asm, n, 5);
    // Hole float uniform in a disc of radius 0.05 mm: x has sigma r/2.
    let sx = 0.05e-3 / 2.0;
    assert!(r[0].0.abs() < 4.0 * sx / (n as f64).sqrt(), "{:?}", r[0]);
    assert!((r[0].1 - sx).abs() < 0.01 * sx, "{} vs {sx}", r[0].1);
    assert!(r[0].2 >= -0.05e-3 && r[0].3 <= 0.05e-3);
    // Rotation: sqrt(0.04^2/3 + 0.05^2/4) mm / 200 mm.
    let sr = ((0.04e-3f64).powi(2) / 3.0 + (0.05e-3f64).powi(2) / 4.0).sqrt() / 0.2;
    assert!((r[1].1 - sr).abs() < 0.01 * sr, "{} vs {sr}", r[1].1);
}

#[test]
fn tooling_reduces_the_track_misalignment() {
    let with = load("fowler_flap.toml");
    let without = load("fowler_flap_no_tooling.toml");
    let idx = |a: &Assembly, n: &str| a.measures.iter().position(|m| m.name == n).unwrap();
    let n = 20_000;
    let rw = sample(&with, n, 3);
    let ro = sample(&without, n, 3);
    for name in [
        "track4_misalignment",
        "track4_offset_full_stroke",
        "roller1.misfit",
        "roller1.interference",
    ] {
        let (a, b) = (rw[idx(&with, name)], ro[idx(&without, name)]);
        eprintln!(
            "{name}: with tooling sigma {:.4e}, without {:.4e}",
            a.1, b.1
        );
    }
    let m = idx(&with, "track4_misalignment");
    assert!(rw[m].1 < 0.5 * ro[idx(&without, "track4_misalignment")].1);
}
