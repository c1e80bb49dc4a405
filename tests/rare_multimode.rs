//! Rare-event estimators on analytic multi-mode limit states with closed-form probabilities:
//! series systems of two and four linear limit states in orthogonal directions, beta 3 to 6.
//! Over 30 seeds per case and method the mean estimate is within 10 % of the exact value and
//! the stated 95 % interval covers it in at least 85 % of the runs.

use flapstack::rare::{
    EstimateStatus, FnLimitState, ImportanceOptions, LimitState, RareEventResult, SubsetOptions,
    importance_sampling, subset_simulation,
};
use statrs::distribution::{ContinuousCDF, Normal};

fn phi_tail(beta: f64) -> f64 {
    Normal::standard().cdf(-beta)
}

/// Orthonormal directions a1 = (e0 + e1)/√2, a2 = (e0 - e1)/√2.
fn a1(u: &[f64]) -> f64 {
    (u[0] + u[1]) / std::f64::consts::SQRT_2
}
fn a2(u: &[f64]) -> f64 {
    (u[0] - u[1]) / std::f64::consts::SQRT_2
}

/// A test case: the limit state and its exact failure probability.
struct Case {
    name: &'static str,
    ls: Box<dyn LimitState>,
    exact: f64,
}

fn cases() -> Vec<Case> {
    let mut v = Vec::new();
    // Two modes, a1·u >= b1 or a2·u >= b2: independent events (orthogonal directions), so
    // P = 1 - (1 - Φ(-b1))(1 - Φ(-b2)).
    for (b1, b2, d) in [(3.0, 3.3, 4), (6.0, 6.0, 6)] {
        v.push(Case {
            name: if b1 < 4.0 {
                "series of 2, beta 3.0/3.3"
            } else {
                "series of 2, beta 6/6"
            },
            ls: Box::new(FnLimitState::new(d, move |u: &[f64]| {
                (b1 - a1(u)).min(b2 - a2(u))
            })),
            exact: 1.0 - (1.0 - phi_tail(b1)) * (1.0 - phi_tail(b2)),
        });
    }
    // Four modes, |a1·u| >= b1 or |a2·u| >= b2 (either actuator, either sense): the two senses
    // of one direction are disjoint, the two directions independent, so
    // P = 1 - (1 - 2Φ(-b1))(1 - 2Φ(-b2)).
    for (b1, b2, d) in [(4.5, 4.8, 8), (5.5, 5.7, 10)] {
        v.push(Case {
            name: if b1 < 5.0 {
                "series of 4, beta 4.5/4.8"
            } else {
                "series of 4, beta 5.5/5.7"
            },
            ls: Box::new(FnLimitState::new(d, move |u: &[f64]| {
                (b1 - a1(u).abs()).min(b2 - a2(u).abs())
            })),
            exact: 1.0 - (1.0 - 2.0 * phi_tail(b1)) * (1.0 - 2.0 * phi_tail(b2)),
        });
    }
    v
}

/// Mean relative error and coverage count over `seeds`.
fn score(case: &Case, runs: &[RareEventResult]) -> (f64, usize) {
    let mean = runs.iter().map(|r| r.probability).sum::<f64>() / runs.len() as f64;
    let covered = runs
        .iter()
        .filter(|r| r.ci_low <= case.exact && case.exact <= r.ci_high)
        .count();
    (mean / case.exact - 1.0, covered)
}

const SEEDS: u64 = 30;

fn check(method: &str, run: impl Fn(&dyn LimitState, u64) -> RareEventResult) {
    let mut failures = Vec::new();
    for case in cases() {
        let runs: Vec<RareEventResult> = (0..SEEDS).map(|s| run(case.ls.as_ref(), s)).collect();
        let (rel, covered) = score(&case, &runs);
        let cov = runs.iter().filter_map(|r| r.cov).sum::<f64>() / SEEDS as f64;
        let evals = runs.iter().map(|r| r.evaluations).sum::<u64>() / SEEDS;
        let modes = runs
            .iter()
            .map(|r| r.design_points.len())
            .min()
            .unwrap_or(0);
        let not_conv = runs
            .iter()
            .filter(|r| r.status != EstimateStatus::Converged)
            .count();
        eprintln!(
            "{method} {}: exact {:.4e}, mean rel {:+.3}, covered {covered}/{SEEDS}, mean CoV {cov:.3}, \
             {evals} evaluations, min design points {modes}, not converged {not_conv}",
            case.name, case.exact, rel
        );
        if rel.abs() > 0.10 || covered * 100 < 85 * SEEDS as usize {
            failures.push(case.name);
        }
    }
    assert!(failures.is_empty(), "{method}: failed on {failures:?}");
}

#[test]
fn importance_sampling_is_unbiased_and_covers_on_multi_mode_series_systems() {
    check("IS", |ls, seed| {
        importance_sampling(
            ls,
            &ImportanceOptions {
                samples: 2_000,
                seed,
                ..ImportanceOptions::default()
            },
        )
        .unwrap()
    });
}

#[test]
fn subset_simulation_is_unbiased_and_covers_on_multi_mode_series_systems() {
    check("subset", |ls, seed| {
        subset_simulation(
            ls,
            &SubsetOptions {
                samples_per_level: 5_000,
                seed,
                ..SubsetOptions::default()
            },
        )
        .unwrap()
    });
}

#[test]
fn importance_sampling_of_one_linear_mode_reaches_five_percent_in_1e4_evaluations() {
    // margin = 4 - a·u, a = (1,...,1)/√6: exact Φ(-4) = 3.167e-5. Pilot (1000 per level,
    // five levels) + FORM + 5000 importance samples stay under 1e4 evaluations.
    let exact = phi_tail(4.0);
    let s = 1.0 / 6f64.sqrt();
    let ls = FnLimitState::new(6, move |u: &[f64]| 4.0 - s * u.iter().sum::<f64>());
    let runs: Vec<RareEventResult> = (0..SEEDS)
        .map(|seed| {
            importance_sampling(
                &ls,
                &ImportanceOptions {
                    samples: 5_000,
                    seed,
                    ..ImportanceOptions::default()
                },
            )
            .unwrap()
        })
        .collect();
    // The pilot subset simulation (1000 per level) is the cross-check; its own CoV is
    // somewhat understated, so it can disagree with a correct estimate now and then.
    let alarms = runs
        .iter()
        .filter(|r| r.status == EstimateStatus::NotConverged)
        .count();
    eprintln!("false alarms of the pilot cross-check: {alarms}/{SEEDS}");
    assert!(alarms <= 3, "{alarms} false alarms");
    for r in &runs {
        assert!(matches!(
            r.status,
            EstimateStatus::Converged | EstimateStatus::NotConverged
        ));
        assert!(r.evaluations <= 10_000, "{} evaluations", r.evaluations);
        assert!(r.cov.unwrap() < 0.05, "CoV {:?}", r.cov);
        assert_eq!(r.design_points.len(), 1);
        assert!((r.design_points[0].probability_share.unwrap() - 1.0).abs() < 1e-12);
    }
    let case = Case {
        name: "plane, beta 4",
        ls: Box::new(ls),
        exact,
    };
    let (rel, covered) = score(&case, &runs);
    eprintln!(
        "IS {}: mean rel {rel:+.4}, covered {covered}/{SEEDS}",
        case.name
    );
    assert!(rel.abs() < 0.05 && covered * 100 >= 85 * SEEDS as usize);
}

/// Four modes |a1·u| >= b1 or |a2·u| >= b2 in 10 inputs, exact P = 1 - (1 - 2Φ(-b1))(1 - 2Φ(-b2)).
fn four_modes(b1: f64, b2: f64) -> (impl LimitState, f64) {
    let ls = FnLimitState::new(10, move |u: &[f64]| {
        (b1 - a1(u).abs()).min(b2 - a2(u).abs())
    });
    (
        ls,
        1.0 - (1.0 - 2.0 * phi_tail(b1)) * (1.0 - 2.0 * phi_tail(b2)),
    )
}

/// Statistics of an estimator over seeds against the exact value.
struct OverSeeds {
    /// (mean - exact) / standard error of the mean.
    z: f64,
    /// Mean relative error.
    rel: f64,
    /// Observed CoV: standard deviation of the estimates / their mean.
    observed_cov: f64,
    /// Root mean square of the stated CoVs.
    stated_cov: f64,
    /// Standard deviation of ln(estimate).
    observed_log_sd: f64,
    /// Root mean square of the stated log-normal sigmas sqrt(ln(1 + CoV²)).
    stated_log_sd: f64,
    /// Fraction of the runs whose interval holds the exact value.
    coverage: f64,
}

fn over_seeds(runs: &[RareEventResult], exact: f64) -> OverSeeds {
    let n = runs.len() as f64;
    let mean = runs.iter().map(|r| r.probability).sum::<f64>() / n;
    let sd = |x: &[f64]| {
        let m = x.iter().sum::<f64>() / n;
        (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    };
    let ps: Vec<f64> = runs.iter().map(|r| r.probability).collect();
    let logs: Vec<f64> = ps.iter().map(|p| p.ln()).collect();
    // A run without a CoV counts as CoV infinite (its interval is uninformative).
    let covs: Vec<f64> = runs
        .iter()
        .map(|r| r.cov.unwrap_or(f64::INFINITY))
        .collect();
    let rms = |x: &[f64]| (x.iter().map(|c| c * c).sum::<f64>() / n).sqrt();
    let log_sds: Vec<f64> = covs.iter().map(|c| (1.0 + c * c).ln().sqrt()).collect();
    let covered = runs
        .iter()
        .filter(|r| r.ci_low <= exact && exact <= r.ci_high)
        .count();
    OverSeeds {
        z: (mean - exact) / (sd(&ps) / n.sqrt()),
        rel: mean / exact - 1.0,
        observed_cov: sd(&ps) / mean,
        stated_cov: rms(&covs),
        observed_log_sd: sd(&logs),
        stated_log_sd: rms(&log_sds),
        coverage: covered as f64 / n,
    }
}

#[test]
fn subset_simulation_over_400_seeds_is_unbiased() {
    // Four modes at P = 1.3e-5, 1.5e-7 and 6.4e-10 (4 to 10 levels), 1000 samples per level,
    // 400 seeds each: the mean is within 2.5 standard errors of the exact value (thresholds
    // chosen from a run's own samples gave +7 % at 6e-10, three standard errors), the rms of
    // the stated CoVs is within 15 % of the observed spread (measured: +1, +5 and +8 %) and the
    // 95 % intervals cover the exact value in at least 93 % of the runs (measured: 95.0, 95.75
    // and 95.5 %; see `src/rare/subset.rs`).
    use rayon::prelude::*;
    let seeds: u64 = 400;
    let mut failures = Vec::new();
    for (b1, b2) in [(4.4, 4.7), (5.3, 5.5), (6.2, 6.5)] {
        let (ls, exact) = four_modes(b1, b2);
        let runs: Vec<RareEventResult> = (0..seeds)
            .into_par_iter()
            .map(|seed| {
                subset_simulation(
                    &ls,
                    &SubsetOptions {
                        samples_per_level: 1_000,
                        seed,
                        ..SubsetOptions::default()
                    },
                )
                .unwrap()
            })
            .collect();
        let s = over_seeds(&runs, exact);
        let evals = runs.iter().map(|r| r.evaluations).sum::<u64>() / seeds;
        eprintln!(
            "subset, four modes beta {b1}/{b2}, exact {exact:.4e}, {seeds} seeds: mean {:+.2} % \
             ({:+.2} standard errors), CoV observed {:.3} stated (rms) {:.3}, ln sd observed \
             {:.3} stated {:.3}, coverage {:.3}, {evals} evaluations",
            100.0 * s.rel,
            s.z,
            s.observed_cov,
            s.stated_cov,
            s.observed_log_sd,
            s.stated_log_sd,
            s.coverage,
        );
        if s.z.abs() > 2.5
            || s.stated_cov < 0.85 * s.observed_cov
            || s.stated_cov > 1.15 * s.observed_cov
            || s.coverage < 0.93
        {
            failures.push((b1, b2));
        }
    }
    assert!(failures.is_empty(), "failed at {failures:?}");
}
