//! Importance sampling around FORM design points: the workhorse for a jam
//! probability of 1e-6 when the failure region is a few well-found lobes.
//!
//! The sampling density is the mixture q(u) = Σ_k π_k φ(u - μ_k) of unit-covariance
//! normals centred at the design points μ_k, with weights π_k equal or proportional
//! to Φ(-β_k) ([`MixtureWeights`]). Each sample's weight w = φ(u)/q(u) is formed in
//! log space,
//! `ln w = -ln Σ_k exp(ln π_k + u·μ_k - ½|μ_k|²)` (log-sum-exp),
//! so nothing under- or overflows at beta ≈ 30. The estimator is
//! `p = (1/N) Σ 1[g(u_i) <= 0] w_i`, its CoV the sample standard deviation of
//! 1[fail]·w divided by p√N, and its interval log-normal (see `CI_NOTE`).
//!
//! Samples come in fixed batches of `batch_size`; batch b draws from the ChaCha8
//! stream (seed, importance, 0, b) and returns its own sums, which are added in
//! batch order, so the result is bit-identical for any rayon thread count.
//! The mixture has full support, so the estimate is unbiased even if FORM missed a
//! lobe; only its variance (and the honesty of the reported CoV) suffers then.

use rand::RngExt;
use rand_distr::StandardNormal;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::form::{DesignPoint, FormOptions, FormStatus, form};
use super::{
    CI_NOTE, EstimateStatus, LimitState, Method, RareError, RareEventResult, StreamPurpose,
    check_confidence, eval_margin, ln_normal_tail, lognormal_ci, stream_rng,
};

/// How the mixture components share the samples.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MixtureWeights {
    /// π_k = 1/K.
    Equal,
    /// π_k ∝ Φ(-β_k), the FORM probability of each lobe.
    FormProbability,
}

/// Options of [`importance_sampling`]; defaults in `ImportanceOptions::default()`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ImportanceOptions {
    /// Number of importance samples N (each one model evaluation). Default 10 000.
    pub samples: usize,
    /// Samples per batch (one RNG stream and one partial sum each; fixed so results do
    /// not depend on the thread count). Default 1 000.
    pub batch_size: usize,
    /// Seed of all random streams. Default 0.
    pub seed: u64,
    /// Two-sided confidence level of the interval. Default 0.95.
    pub confidence: f64,
    /// Mixture weights. Default `FormProbability`.
    pub weights: MixtureWeights,
    /// Cap on model evaluations in total, FORM included; N is cut to fit and a note
    /// says so. Default 1 000 000.
    pub max_evaluations: u64,
    /// Options of the FORM search for the centres.
    pub form: FormOptions,
}

impl Default for ImportanceOptions {
    fn default() -> Self {
        Self {
            samples: 10_000,
            batch_size: 1_000,
            seed: 0,
            confidence: 0.95,
            weights: MixtureWeights::FormProbability,
            max_evaluations: 1_000_000,
            form: FormOptions::default(),
        }
    }
}

impl ImportanceOptions {
    /// Checks every field (FORM's included) is in its valid range.
    pub fn validate(&self) -> Result<(), RareError> {
        if self.samples < 2 {
            return Err(RareError::InvalidOption {
                name: "samples",
                value: self.samples as f64,
                valid: "an integer >= 2 (the CoV needs a sample variance), e.g. 10000",
            });
        }
        if self.batch_size == 0 {
            return Err(RareError::InvalidOption {
                name: "batch_size",
                value: 0.0,
                valid: "an integer >= 1, e.g. 1000",
            });
        }
        if self.max_evaluations == 0 {
            return Err(RareError::InvalidOption {
                name: "max_evaluations",
                value: 0.0,
                valid: "an integer >= 1, e.g. 1000000",
            });
        }
        check_confidence(self.confidence)?;
        self.form.validate()
    }
}

/// Partial sums of one batch.
#[derive(Clone, Copy, Debug, Default)]
struct BatchSums {
    /// Failing samples.
    hits: u64,
    /// Σ 1[fail] w.
    s1: f64,
    /// Σ 1[fail] w².
    s2: f64,
}

/// Note for a run without design points.
const NO_DESIGN_POINT: &str = "no design point: FORM found no point with margin <= 0 within \
     |u| <= beta_max; probability reported as 0, interval [0, 1] is uninformative (the failure \
     region, if any, was not found)";

/// A result with probability 0 and an uninformative interval: nothing was sampled.
fn unsampled(
    evaluations: u64,
    opts: &ImportanceOptions,
    status: EstimateStatus,
    notes: Vec<String>,
) -> RareEventResult {
    RareEventResult {
        method: Method::ImportanceSampling,
        probability: 0.0,
        cov: None,
        ci_low: 0.0,
        ci_high: 1.0,
        confidence: opts.confidence,
        evaluations,
        seed: opts.seed,
        status,
        levels: Vec::new(),
        design_points: Vec::new(),
        mixture_weights: Vec::new(),
        notes,
    }
}

/// FORM (multi-start, `opts.form`) then importance sampling around the design points found.
///
/// `evaluations` in the result includes FORM's. When FORM finds no design point the
/// result has probability 0 and status [`EstimateStatus::NoFailureFound`].
pub fn importance_sampling<L: LimitState + ?Sized>(
    ls: &L,
    opts: &ImportanceOptions,
) -> Result<RareEventResult, RareError> {
    opts.validate()?;
    let form_opts = FormOptions {
        max_evaluations: opts.form.max_evaluations.min(opts.max_evaluations),
        ..opts.form.clone()
    };
    let fr = form(ls, &form_opts)?;
    let mut notes: Vec<String> = fr.notes.iter().map(|n| format!("FORM: {n}")).collect();
    let converged = fr
        .runs
        .iter()
        .filter(|r| r.status == FormStatus::Converged)
        .count();
    notes.push(format!(
        "FORM: {} search(es), {converged} converged, {} distinct design point(s), {} evaluations",
        fr.runs.len(),
        fr.design_points.len(),
        fr.evaluations
    ));
    if fr.design_points.is_empty() {
        notes.push(NO_DESIGN_POINT.to_string());
        let status = EstimateStatus::NoFailureFound;
        return Ok(unsampled(fr.evaluations, opts, status, notes));
    }
    let mut r = importance_sampling_at(ls, &fr.design_points, fr.evaluations, opts)?;
    notes.append(&mut r.notes);
    r.notes = notes;
    Ok(r)
}

/// Importance sampling around given `centres` (e.g. from [`form`] or an earlier run);
/// `prior_evaluations` (spent finding them) is added to the reported count and to the budget.
pub fn importance_sampling_at<L: LimitState + ?Sized>(
    ls: &L,
    centres: &[DesignPoint],
    prior_evaluations: u64,
    opts: &ImportanceOptions,
) -> Result<RareEventResult, RareError> {
    opts.validate()?;
    let d = ls.dim();
    if d == 0 {
        return Err(RareError::ZeroDimension);
    }
    if let Some((index, c)) = centres.iter().enumerate().find(|(_, c)| c.u.len() != d) {
        return Err(RareError::DimensionMismatch {
            index,
            got: c.u.len(),
            expected: d,
        });
    }
    let mut notes = Vec::new();
    if centres.is_empty() {
        notes.push(NO_DESIGN_POINT.to_string());
        let status = EstimateStatus::NoFailureFound;
        return Ok(unsampled(prior_evaluations, opts, status, notes));
    }
    // Mixture weights, in log space.
    let ln_pi: Vec<f64> = match opts.weights {
        MixtureWeights::Equal => vec![-(centres.len() as f64).ln(); centres.len()],
        MixtureWeights::FormProbability => {
            let l: Vec<f64> = centres.iter().map(|c| ln_normal_tail(c.beta)).collect();
            let total = log_sum_exp(&l);
            l.iter().map(|x| x - total).collect()
        }
    };
    let pi: Vec<f64> = ln_pi.iter().map(|x| x.exp()).collect();
    let mut cumulative = Vec::with_capacity(pi.len());
    let mut acc = 0.0;
    for p in &pi {
        acc += p;
        cumulative.push(acc);
    }
    // ln π_k - ½|μ_k|², the constant part of each mixture term of ln(q/φ).
    let offsets: Vec<f64> = centres
        .iter()
        .zip(&ln_pi)
        .map(|(c, l)| l - 0.5 * c.u.iter().map(|x| x * x).sum::<f64>())
        .collect();

    let budget = opts.max_evaluations.saturating_sub(prior_evaluations);
    let n = (opts.samples as u64).min(budget) as usize;
    if n < opts.samples {
        notes.push(format!(
            "sample count cut from {} to {n} to stay within max_evaluations = {}",
            opts.samples, opts.max_evaluations
        ));
    }
    if n < 2 {
        notes.push("evaluation budget used up before sampling; nothing estimated".to_string());
        let status = EstimateStatus::BudgetExhausted;
        return Ok(unsampled(prior_evaluations, opts, status, notes));
    }
    let n_batches = n.div_ceil(opts.batch_size);
    let partials: Vec<Result<BatchSums, RareError>> = (0..n_batches)
        .into_par_iter()
        .map(|b| {
            let count = opts.batch_size.min(n - b * opts.batch_size);
            let mut rng = stream_rng(opts.seed, StreamPurpose::Importance, 0, b as u64);
            let mut sums = BatchSums::default();
            let mut u = vec![0.0; d];
            let mut terms = vec![0.0; centres.len()];
            for _ in 0..count {
                let r: f64 = rng.random();
                // The last cumulative weight is 1 up to rounding: fall back to the last component.
                let k = cumulative
                    .iter()
                    .position(|c| r < *c)
                    .unwrap_or(centres.len() - 1);
                for (ui, mi) in u.iter_mut().zip(&centres[k].u) {
                    let z: f64 = rng.sample(StandardNormal);
                    *ui = mi + z;
                }
                let g = eval_margin(ls, &u)?;
                if g <= 0.0 {
                    for ((t, c), o) in terms.iter_mut().zip(centres).zip(&offsets) {
                        *t = o + u.iter().zip(&c.u).map(|(a, b)| a * b).sum::<f64>();
                    }
                    let w = (-log_sum_exp(&terms)).exp();
                    sums.hits += 1;
                    sums.s1 += w;
                    sums.s2 += w * w;
                }
            }
            Ok(sums)
        })
        .collect();
    let mut total = BatchSums::default();
    for p in partials {
        let p = p?;
        total.hits += p.hits;
        total.s1 += p.s1;
        total.s2 += p.s2;
    }
    let nf = n as f64;
    let p = total.s1 / nf;
    let evaluations = prior_evaluations + n as u64;
    notes.push(format!(
        "{n} importance samples in {n_batches} batch(es), {} failing; mixture of {} normal(s)",
        total.hits,
        centres.len()
    ));
    let (cov, ci_low, ci_high) = if total.hits == 0 {
        notes.push("no importance sample failed: probability 0, CoV unknown, interval [0, 1] uninformative".into());
        (None, 0.0, 1.0)
    } else {
        let var = ((total.s2 - nf * p * p) / (nf - 1.0)).max(0.0);
        let cov = (var / nf).sqrt() / p;
        let (lo, hi) = lognormal_ci(p, cov, opts.confidence);
        notes.push(CI_NOTE.to_string());
        if total.hits < 30 {
            notes.push(format!(
                "only {} failing samples: the CoV estimate itself is unreliable",
                total.hits
            ));
        }
        (Some(cov), lo, hi)
    };
    Ok(RareEventResult {
        method: Method::ImportanceSampling,
        probability: p,
        cov,
        ci_low,
        ci_high,
        confidence: opts.confidence,
        evaluations,
        seed: opts.seed,
        status: if n < opts.samples {
            EstimateStatus::BudgetExhausted
        } else {
            EstimateStatus::Converged
        },
        levels: Vec::new(),
        design_points: centres.to_vec(),
        mixture_weights: pi,
        notes,
    })
}

/// ln Σ exp(x_i), shifted by the maximum so it neither overflows nor underflows.
fn log_sum_exp(x: &[f64]) -> f64 {
    let m = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !m.is_finite() {
        return m;
    }
    m + x.iter().map(|v| (v - m).exp()).sum::<f64>().ln()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rare::{FnLimitState, normal_cdf};

    /// Linear margin beta - a·u, a = (1,...,1)/√d; exact p = Φ(-beta).
    fn plane(d: usize, beta: f64) -> FnLimitState<impl Fn(&[f64]) -> f64 + Sync> {
        let s = 1.0 / (d as f64).sqrt();
        FnLimitState::new(d, move |u: &[f64]| beta - s * u.iter().sum::<f64>())
    }

    #[test]
    fn plane_at_beta_4_75_within_15_percent_under_1e5_evaluations() {
        // Exact: Φ(-4.75) = 1.0170832426e-6 (A&S table 26.1).
        let exact = normal_cdf(-4.75);
        let opts = ImportanceOptions {
            samples: 10_000,
            max_evaluations: 100_000,
            seed: 11,
            ..Default::default()
        };
        let r = importance_sampling(&plane(6, 4.75), &opts).unwrap();
        assert_eq!(r.status, EstimateStatus::Converged);
        assert!(r.evaluations <= 100_000, "evaluations {}", r.evaluations);
        let rel = (r.probability / exact - 1.0).abs();
        assert!(rel < 0.15, "p {} exact {exact} rel {rel}", r.probability);
        // Theory for a plane with the density shifted to the design point:
        // CoV² = (e^{β²} Φ(-2β)/Φ(-β)² - 1)/N ≈ 5.4/N, CoV ≈ 0.023 at N = 1e4.
        let cov = r.cov.unwrap();
        assert!((0.015..0.035).contains(&cov), "cov {cov}");
        assert!(r.ci_low < exact && exact < r.ci_high);
        assert_eq!(r.design_points.len(), 1);
        assert!((r.design_points[0].beta - 4.75).abs() < 1e-6);
    }

    #[test]
    fn two_symmetric_regions_are_both_found() {
        // margin = beta - |u0| in 4 dims: exact p = 2Φ(-beta), design points ±beta e0.
        let beta = 4.0;
        let exact = 2.0 * normal_cdf(-beta);
        let ls = FnLimitState::new(4, move |u: &[f64]| beta - u[0].abs());
        let opts = ImportanceOptions {
            samples: 10_000,
            seed: 5,
            ..Default::default()
        };
        let r = importance_sampling(&ls, &opts).unwrap();
        assert_eq!(r.design_points.len(), 2);
        assert!(r.design_points.iter().all(|p| (p.beta - beta).abs() < 1e-6));
        assert!(r.design_points[0].u[0] * r.design_points[1].u[0] < 0.0);
        assert!((r.mixture_weights[0] - 0.5).abs() < 1e-12);
        let rel = (r.probability / exact - 1.0).abs();
        assert!(rel < 0.15, "p {} exact {exact} rel {rel}", r.probability);
        assert!(rel < 3.0 * r.cov.unwrap(), "{r:?}");
    }

    #[test]
    fn reported_cov_matches_spread_over_seeds() {
        // 30 independent runs on a plane at beta = 3.5 (p = Φ(-3.5) = 2.326e-4, A&S 26.1):
        // the empirical relative std of the estimates must be within a factor 2 of the mean reported CoV.
        let ls = plane(6, 3.5);
        let mut ps = Vec::new();
        let mut covs = Vec::new();
        for seed in 0..30 {
            let opts = ImportanceOptions {
                samples: 500,
                seed,
                ..Default::default()
            };
            let r = importance_sampling(&ls, &opts).unwrap();
            ps.push(r.probability);
            covs.push(r.cov.unwrap());
        }
        let mean = ps.iter().sum::<f64>() / 30.0;
        let sd = (ps.iter().map(|p| (p - mean).powi(2)).sum::<f64>() / 29.0).sqrt();
        let emp = sd / mean;
        let rep = covs.iter().sum::<f64>() / 30.0;
        assert!(
            emp / rep < 2.0 && rep / emp < 2.0,
            "empirical {emp} reported {rep}"
        );
        assert!((mean / normal_cdf(-3.5) - 1.0).abs() < 3.0 * rep / 30f64.sqrt());
    }

    #[test]
    fn never_failing_model_reports_zero_with_status() {
        let ls = FnLimitState::new(3, |u: &[f64]| 2.0 + u[1] * u[1]);
        let r = importance_sampling(&ls, &ImportanceOptions::default()).unwrap();
        assert_eq!(r.status, EstimateStatus::NoFailureFound);
        assert_eq!(r.probability, 0.0);
        assert_eq!(r.cov, None);
    }

    #[test]
    fn bit_identical_for_one_and_two_threads() {
        let ls = FnLimitState::new(4, |u: &[f64]| 3.5 - u[0].abs() + 0.1 * u[1] * u[2]);
        let opts = ImportanceOptions {
            samples: 5_000,
            batch_size: 250,
            seed: 3,
            ..Default::default()
        };
        let run = |threads| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| importance_sampling(&ls, &opts).unwrap())
        };
        let (a, b) = (run(1), run(2));
        assert!(a.probability > 0.0);
        assert_eq!(a.probability.to_bits(), b.probability.to_bits());
        assert_eq!(
            serde_json::to_string(&a).unwrap(),
            serde_json::to_string(&b).unwrap()
        );
    }

    #[test]
    fn wrong_centre_dimension_is_an_error() {
        let ls = plane(3, 3.0);
        let c = DesignPoint {
            u: vec![1.0; 2],
            beta: 1.0,
            alpha: vec![0.0; 2],
            margin: 0.0,
        };
        let e = importance_sampling_at(&ls, &[c], 0, &ImportanceOptions::default()).unwrap_err();
        assert_eq!(
            e,
            RareError::DimensionMismatch {
                index: 0,
                got: 2,
                expected: 3
            }
        );
    }
}
