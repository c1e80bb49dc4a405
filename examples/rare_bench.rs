//! Release-mode cost of a rare-event estimate at P ~ 1e-7 on a cheap analytic model: a
//! series system of four linear limit states (two orthogonal directions, both senses, beta
//! 5.3 and 5.5, exact P = 1 - (1 - 2Φ(-5.3))(1 - 2Φ(-5.5)) = 1.54e-7) in `d` inputs.
//!
//!     cargo run --release --example rare_bench [-- DIM [RUNS]]
//!
//! Prints, for FORM + importance sampling and for subset simulation (each with its
//! cross-check) at the library defaults, the median wall time of RUNS runs (default 5) on
//! all cores, the evaluations and the estimate.

use std::time::Instant;

use flapstack::rare::{
    FnLimitState, ImportanceOptions, RareEventResult, SubsetOptions, importance_sampling,
    subset_simulation_checked,
};
use statrs::distribution::{ContinuousCDF, Normal};

fn main() {
    let args: Vec<String> = std::env::args().collect();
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
