//! Release-mode cost of a rare-event estimate at P ~ 1e-7 on a cheap analytic model: a
//! series system of four linear limit states (two orthogonal directions, both senses, beta
//! 5.3 and 5.5, exact P = 1 - (1 - 2Φ(-5.3))(1 - 2Φ(-5.5)) = 1.54e-7) in `d` inputs.
//!
//!     cargo run --release --example rare_bench [-- DIM [RUNS]]
//!     cargo run --release --example rare_bench -- seeds [SEEDS]
//!     cargo run --release --example rare_bench -- models [SEEDS]
//!
//! Prints, for FORM + importance sampling and for subset simulation (each with its
//! cross-check) at the library defaults, the median wall time of RUNS runs (default 5) on
//! all cores, the evaluations and the estimate. With `seeds`: subset simulation at 1000
//! samples per level over SEEDS seeds (default 400) on four modes in 10 inputs at
//! P = 1.3e-5, 1.5e-7 and 6.4e-10: the mean against the exact value in standard errors, the
//! observed and stated CoV and the coverage of the 95 % intervals. With `models`: the same
//! over SEEDS seeds (default 2000) at the default options on a plane, two lobes, the
//! chi-square sphere and two modes (see `other_models`).

use std::time::Instant;

use flapstack::rare::{
    FnLimitState, ImportanceOptions, LimitState, RareEventResult, SubsetOptions,
    importance_sampling, subset_simulation, subset_simulation_checked,
};
use statrs::distribution::{ChiSquared, ContinuousCDF, Normal};

/// Subset simulation over `seeds` seeds on four modes at three depths.
fn over_seeds(seeds: u64) {
    let phi = |b: f64| Normal::standard().cdf(-b);
    let s = std::f64::consts::FRAC_1_SQRT_2;
    for (b1, b2) in [(4.4, 4.7), (5.3, 5.5), (6.2, 6.5)] {
        let exact = 1.0 - (1.0 - 2.0 * phi(b1)) * (1.0 - 2.0 * phi(b2));
        let ls = FnLimitState::new(10, move |u: &[f64]| {
            (b1 - (s * (u[0] + u[1])).abs()).min(b2 - (s * (u[0] - u[1])).abs())
        });
        seeded_runs("four modes in 10 inputs", exact, &ls, 1_000, seeds);
    }
}

/// Subset simulation at its default options over `seeds` seeds on the other models of
/// `src/rare/subset.rs`'s figures: a plane at beta 6 in 10 inputs (N = 2000), two lobes
/// 4 - |u_0| in 4 inputs (N = 4000), the chi-square sphere sum u^2 >= 40 in 10 inputs
/// (N = 4000) and two modes at beta 6 whose directions mix two axes, in 6 inputs (N = 2000).
fn other_models(seeds: u64) {
    let phi = |b: f64| Normal::standard().cdf(-b);
    let s = std::f64::consts::FRAC_1_SQRT_2;
    let plane = FnLimitState::new(10, |u: &[f64]| 6.0 - u[0]);
    seeded_runs("plane at beta 6, 10 inputs", phi(6.0), &plane, 2_000, seeds);
    let lobes = FnLimitState::new(4, |u: &[f64]| 4.0 - u[0].abs());
    seeded_runs(
        "two lobes 4 - |u0|, 4 inputs",
        2.0 * phi(4.0),
        &lobes,
        4_000,
        seeds,
    );
    let sphere = FnLimitState::new(10, |u: &[f64]| 40.0 - u.iter().map(|x| x * x).sum::<f64>());
    let chi2 = ChiSquared::new(10.0).expect("10 degrees of freedom");
    seeded_runs(
        "chi-square sphere sum u^2 >= 40, 10 inputs",
        chi2.sf(40.0),
        &sphere,
        4_000,
        seeds,
    );
    let modes = FnLimitState::new(6, move |u: &[f64]| {
        (6.0 - s * (u[0] + u[1])).min(6.0 - s * (u[0] - u[1]))
    });
    let q = phi(6.0);
    seeded_runs(
        "two modes at beta 6, 6 inputs",
        1.0 - (1.0 - q) * (1.0 - q),
        &modes,
        2_000,
        seeds,
    );
}

/// Subset simulation with `n` samples per level (other options at their defaults) over
/// `seeds` seeds on `ls`: the mean against the exact value `exact` in standard errors, the
/// observed and stated CoV and the coverage of the 95 % intervals.
fn seeded_runs<L: LimitState>(label: &str, exact: f64, ls: &L, n: usize, seeds: u64) {
    use rayon::prelude::*;
    let t0 = Instant::now();
    let runs: Vec<RareEventResult> = (0..seeds)
        .into_par_iter()
        .map(|seed| {
            subset_simulation(
                ls,
                &SubsetOptions {
                    samples_per_level: n,
                    seed,
                    ..Default::default()
                },
            )
            .unwrap()
        })
        .collect();
    let wall = t0.elapsed().as_secs_f64();
    let count = seeds as f64;
    let ps: Vec<f64> = runs.iter().map(|r| r.probability).collect();
    let mean = ps.iter().sum::<f64>() / count;
    let sd = (ps.iter().map(|p| (p - mean).powi(2)).sum::<f64>() / (count - 1.0)).sqrt();
    let mut covs: Vec<f64> = runs
        .iter()
        .map(|r| r.cov.unwrap_or(f64::INFINITY))
        .collect();
    let rms = (covs.iter().map(|c| c * c).sum::<f64>() / count).sqrt();
    covs.sort_by(f64::total_cmp);
    let covered = runs
        .iter()
        .filter(|r| r.ci_low <= exact && exact <= r.ci_high)
        .count();
    let evals = runs.iter().map(|r| r.evaluations).sum::<u64>() / seeds;
    println!(
        "{label}, N = {n}, P = {exact:.3e}: mean {:+.2} % ({:+.2} standard errors), CoV observed \
         {:.3}, stated rms {rms:.3} median {:.3}, coverage {covered}/{seeds} ({:.2} %), {evals} \
         evaluations per run, {wall:.2} s",
        100.0 * (mean / exact - 1.0),
        (mean - exact) / (sd / count.sqrt()),
        sd / mean,
        covs[covs.len() / 2],
        100.0 * covered as f64 / count,
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    match args.get(1).map(String::as_str) {
        Some("seeds") => {
            over_seeds(args.get(2).and_then(|s| s.parse().ok()).unwrap_or(400));
            return;
        }
        Some("models") => {
            other_models(args.get(2).and_then(|s| s.parse().ok()).unwrap_or(2000));
            return;
        }
        _ => {}
    }
    let d: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(10);
    let runs: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(5);
    let (b1, b2) = (5.3, 5.5);
    let phi = |b: f64| Normal::standard().cdf(-b);
    let exact = 1.0 - (1.0 - 2.0 * phi(b1)) * (1.0 - 2.0 * phi(b2));
    let s = std::f64::consts::FRAC_1_SQRT_2;
    let ls = FnLimitState::new(d, move |u: &[f64]| {
        (b1 - (s * (u[0] + u[1])).abs()).min(b2 - (s * (u[0] - u[1])).abs())
    });
    println!(
        "series of 4 linear limit states in {d} inputs, exact P = {exact:.4e}, {} threads",
        rayon::current_num_threads()
    );
    let time = |name: &str, f: &dyn Fn(u64) -> RareEventResult| {
        let mut t = Vec::new();
        let mut last = None;
        for seed in 0..runs as u64 {
            let t0 = Instant::now();
            let r = f(seed);
            t.push(t0.elapsed().as_secs_f64());
            last = Some(r);
        }
        t.sort_by(f64::total_cmp);
        let r = last.unwrap();
        println!(
            "{name}: median {:.3} s (min {:.3}, max {:.3}) over {runs} runs; last: P = {:.4e} ({:+.1} %), CoV {:.3}, {} evaluations, {} design points, status {:?}",
            t[t.len() / 2],
            t[0],
            t[t.len() - 1],
            r.probability,
            100.0 * (r.probability / exact - 1.0),
            r.cov.unwrap_or(f64::NAN),
            r.evaluations,
            r.design_points.len(),
            r.status
        );
    };
    time("FORM + importance sampling", &|seed| {
        importance_sampling(
            &ls,
            &ImportanceOptions {
                seed,
                ..Default::default()
            },
        )
        .unwrap()
    });
    time("subset simulation + IS check", &|seed| {
        subset_simulation_checked(
            &ls,
            &SubsetOptions {
                seed,
                ..Default::default()
            },
            &ImportanceOptions {
                seed,
                samples: 4_000,
                ..Default::default()
            },
        )
        .unwrap()
    });
}
