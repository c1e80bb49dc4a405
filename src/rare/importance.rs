//! Importance sampling around FORM design points: the workhorse for a jam
//! probability of 1e-7 when the failure region is a few lobes.
//!
//! Finding every lobe: a small subset simulation (the pilot,
//! `pilot_samples_per_level` per level) reaches the failure region without any
//! design point, and its failing samples start FORM searches
//! ([`form_from`](super::form_from)) wherever no design point found so far explains
//! them; the origin, the mirror of every design point and, in few dimensions, the
//! axes start searches too.
//!
//! The sampling density is the defensive mixture
//! q(u) = α φ(u) + (1 - α) Σ_k π_k φ(u - μ_k) of unit-covariance normals centred at
//! the design points μ_k and the standard normal itself (weight α =
//! `defensive_weight`), with π_k equal or proportional to Φ(-β_k)
//! ([`MixtureWeights`]). The defensive component bounds every weight by 1/α, so a
//! failing sample far from every design point cannot carry an unbounded weight.
//! Each sample's weight w = φ(u)/q(u) is formed in log space,
//! `ln w = -ln [α + Σ_k exp(ln((1-α)π_k) + u·μ_k - ½|μ_k|²)]` (log-sum-exp),
//! so nothing under- or overflows at beta ≈ 30. The estimator is
//! `p = (1/N) Σ 1[g(u_i) <= 0] w_i`, its CoV the sample standard deviation of
//! 1[fail]·w divided by p√N, and its interval log-normal (see `CI_NOTE`). Each
//! failing sample is also credited to the design point whose component is most
//! likely to have drawn it, which gives every design point its share of p.
//!
//! The pilot's own estimate is a cross-check ([`CrossCheck`]), one-sided: when the
//! importance-sampling estimate is below it by more than 3 combined standard deviations
//! of their logs (what a missed mode does; a small pilot is itself low when its chains
//! lose a mode, measured at P ≈ 1e-7 with 1000 samples per level) the status is
//! [`EstimateStatus::NotConverged`].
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

use super::form::{DesignPoint, FormOptions, FormStatus, form_from};
use super::subset::{SubsetOptions, subset_core};
use super::{
    CI_NOTE, CrossCheck, EstimateStatus, LimitState, Method, RareError, RareEventResult,
    StreamPurpose, check_confidence, eval_margin, ln_normal_tail, lognormal_ci, stream_rng,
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
    /// Weight α of the standard-normal (defensive) component of the mixture, in [0, 1).
    /// Default 0.1.
    pub defensive_weight: f64,
    /// Samples per level of the pilot subset simulation whose failing samples start
    /// the design-point searches and whose estimate cross-checks the result; 0 runs no
    /// pilot (searches start at the origin, mirrors and axes only). Default 1 000 (at
    /// 500, a mode with a fifth of the probability was lost in 5 % of runs).
    pub pilot_samples_per_level: usize,
    /// Cap on model evaluations in total, pilot and FORM included; N is cut to fit and a
    /// note says so. Default 1 000 000.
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
            defensive_weight: 0.1,
            pilot_samples_per_level: 1_000,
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
        if !(self.defensive_weight >= 0.0 && self.defensive_weight < 1.0) {
            return Err(RareError::InvalidOption {
                name: "defensive_weight",
                value: self.defensive_weight,
                valid: "a mixture weight in [0, 1), e.g. 0.1",
            });
        }
        if self.pilot_samples_per_level != 0 && self.pilot_samples_per_level < 20 {
            return Err(RareError::InvalidOption {
                name: "pilot_samples_per_level",
                value: self.pilot_samples_per_level as f64,
                valid: "0 (no pilot) or an integer >= 20, e.g. 1000",
            });
        }
        check_confidence(self.confidence)?;
        self.form.validate()
    }

    /// The pilot subset simulation's options: its own seed (so it never shares streams
    /// with a subset simulation of the same seed), p0 = 0.1.
    fn pilot(&self) -> SubsetOptions {
        SubsetOptions {
            samples_per_level: self.pilot_samples_per_level,
            seed: self.seed ^ 0x9E37_79B9_7F4A_7C15,
            confidence: self.confidence,
            max_evaluations: self
                .max_evaluations
                .max(self.pilot_samples_per_level as u64),
            // One adaptive run: only its failing samples and a rough estimate are needed.
            pilot_samples_per_level: 0,
            ..SubsetOptions::default()
        }
    }
}

/// Partial sums of one batch.
#[derive(Clone, Debug, Default)]
struct BatchSums {
    /// Failing samples.
    hits: u64,
    /// Σ 1[fail] w.
    s1: f64,
    /// Σ 1[fail] w / w_ref and Σ 1[fail] (w / w_ref)², with w_ref the weight at the most
    /// probable design point: w² of a probability below about 1e-154 underflows, the scaled
    /// squares do not.
    s1_ref: f64,
    s2_ref: f64,
    /// Σ 1[fail] w per design point (the one most likely to have drawn the sample).
    by_point: Vec<f64>,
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
        cross_checks: Vec::new(),
        notes,
    }
}

/// Pilot subset simulation (unless switched off), FORM from its failing samples and the
/// other starts, then importance sampling around every design point found, cross-checked
/// against the pilot.
///
/// `evaluations` in the result includes the pilot's and FORM's. When FORM finds no design
/// point the result has probability 0 and status [`EstimateStatus::NoFailureFound`].
pub fn importance_sampling<L: LimitState + ?Sized>(
    ls: &L,
    opts: &ImportanceOptions,
) -> Result<RareEventResult, RareError> {
    opts.validate()?;
    if ls.dim() == 0 {
        return Err(RareError::ZeroDimension);
    }
    let mut notes: Vec<String> = Vec::new();
    let (pilot, starts) = if opts.pilot_samples_per_level > 0 {
        let (p, s) = subset_core(ls, &opts.pilot())?;
        notes.push(format!(
            "pilot subset simulation: {:.3e}, {} levels, {} evaluations, {} failing samples as FORM starts",
            p.probability,
            p.levels.len(),
            p.evaluations,
            s.len()
        ));
        (Some(p), s)
    } else {
        (None, Vec::new())
    };
    let pilot_evals = pilot.as_ref().map_or(0, |p| p.evaluations);
    let form_opts = FormOptions {
        max_evaluations: opts
            .form
            .max_evaluations
            .min(opts.max_evaluations.saturating_sub(pilot_evals).max(1)),
        ..opts.form.clone()
    };
    let fr = form_from(ls, &form_opts, &starts)?;
    notes.extend(fr.notes.iter().map(|n| format!("FORM: {n}")));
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
    let prior = pilot_evals + fr.evaluations;
    let mut r = if fr.design_points.is_empty() {
        notes.push(NO_DESIGN_POINT.to_string());
        unsampled(prior, opts, EstimateStatus::NoFailureFound, Vec::new())
    } else {
        importance_sampling_at(ls, &fr.design_points, prior, opts)?
    };
    // No design point, and the pilot reached no failure either: the pilot's upper estimate
    // (the probability of its last level's event, which contains the failure event) is the
    // interval's upper end, where the estimate alone would say only [0, 1].
    if let Some(p) = pilot.as_ref().filter(|p| {
        fr.design_points.is_empty()
            && matches!(
                p.status,
                EstimateStatus::NoFailureFound | EstimateStatus::MaxLevelsReached
            )
            && p.ci_high.is_finite()
            && p.ci_high < r.ci_high
    }) {
        r.ci_high = p.ci_high;
        notes.push(format!(
            "the interval's upper end {:.3e} is the pilot subset simulation's upper estimate \
             (no pilot sample failed: the probability of its last level's event, {} levels)",
            p.ci_high,
            p.levels.len()
        ));
    }
    notes.append(&mut r.notes);
    r.notes = notes;
    if let Some(p) = pilot.filter(|p| p.status == EstimateStatus::Converged) {
        let mut check = CrossCheck::new(
            "subset_simulation",
            p.probability,
            (p.ci_low, p.ci_high),
            p.cov,
            p.evaluations,
            &r,
        );
        // One-sided: a missed mode makes importance sampling low; a small pilot comes out
        // low when its own chains lose a mode, which is no fault of this estimate.
        check.agrees |= p.probability <= r.probability;
        r.add_cross_check(check);
    }
    Ok(r)
}

/// Importance sampling around given `centres` (e.g. from [`form`](super::form) or an
/// earlier run); `prior_evaluations` (spent finding them) is added to the reported count
/// and to the budget. The returned design points carry their probability shares.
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
    let k_count = centres.len();
    let alpha = opts.defensive_weight;
    // Mixture weights of the design points (in log space), before the defensive share.
    let ln_pi: Vec<f64> = match opts.weights {
        MixtureWeights::Equal => vec![-(k_count as f64).ln(); k_count],
        MixtureWeights::FormProbability => {
            let l: Vec<f64> = centres.iter().map(|c| ln_normal_tail(c.beta)).collect();
            let total = log_sum_exp(&l);
            l.iter().map(|x| x - total).collect()
        }
    };
    let ln_keep = (1.0 - alpha).ln();
    let pi: Vec<f64> = ln_pi.iter().map(|x| (x + ln_keep).exp()).collect();
    // Cumulative weights of the components: design points, then the defensive one.
    let mut cumulative = Vec::with_capacity(k_count);
    let mut acc = 0.0;
    for p in &pi {
        acc += p;
        cumulative.push(acc);
    }
    // ½|μ_k|² per design point.
    let half_sq: Vec<f64> = centres
        .iter()
        .map(|c| 0.5 * c.u.iter().map(|x| x * x).sum::<f64>())
        .collect();
    // ln((1-α)π_k) - ½|μ_k|², the constant part of each mixture term of ln(q/φ).
    let offsets: Vec<f64> = ln_pi
        .iter()
        .zip(&half_sq)
        .map(|(l, h)| l + ln_keep - h)
        .collect();
    // ln w_ref = -½ β_min², about the log weight of a sample at the most probable design point:
    // the variance sums are taken relative to it.
    let ln_ref = half_sq.iter().map(|h| -h).fold(f64::NEG_INFINITY, f64::max);
    let ln_ref = if ln_ref.is_finite() { ln_ref } else { 0.0 };
    let ln_alpha = if alpha > 0.0 {
        alpha.ln()
    } else {
        f64::NEG_INFINITY
    };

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
            let mut sums = BatchSums {
                by_point: vec![0.0; k_count],
                ..BatchSums::default()
            };
            let mut u = vec![0.0; d];
            let mut terms = vec![0.0; k_count + 1];
            for _ in 0..count {
                let r: f64 = rng.random();
                // Past the last design point's cumulative weight: the defensive component.
                let centre = cumulative
                    .iter()
                    .position(|c| r < *c)
                    .map(|k| &centres[k].u);
                for (i, ui) in u.iter_mut().enumerate() {
                    let z: f64 = rng.sample(StandardNormal);
                    *ui = centre.map_or(0.0, |m| m[i]) + z;
                }
                let g = eval_margin(ls, &u)?;
                if g <= 0.0 {
                    for ((t, c), o) in terms.iter_mut().zip(centres).zip(&offsets) {
                        *t = o + u.iter().zip(&c.u).map(|(a, b)| a * b).sum::<f64>();
                    }
                    terms[k_count] = ln_alpha;
                    let ln_w = -log_sum_exp(&terms);
                    let w = ln_w.exp();
                    let w_rel = (ln_w - ln_ref).exp();
                    let best = (0..k_count)
                        .max_by(|&a, &b| terms[a].total_cmp(&terms[b]))
                        .unwrap_or(0);
                    sums.hits += 1;
                    sums.s1 += w;
                    sums.s1_ref += w_rel;
                    sums.s2_ref += w_rel * w_rel;
                    sums.by_point[best] += w;
                }
            }
            Ok(sums)
        })
        .collect();
    let mut total = BatchSums {
        by_point: vec![0.0; k_count],
        ..BatchSums::default()
    };
    for p in partials {
        let p = p?;
        total.hits += p.hits;
        total.s1 += p.s1;
        total.s1_ref += p.s1_ref;
        total.s2_ref += p.s2_ref;
        for (t, x) in total.by_point.iter_mut().zip(&p.by_point) {
            *t += x;
        }
    }
    let nf = n as f64;
    let p = total.s1 / nf;
    let evaluations = prior_evaluations + n as u64;
    notes.push(format!(
        "{n} importance samples in {n_batches} batch(es), {} failing; mixture of {} normal(s) \
         and a standard-normal defensive component of weight {alpha}",
        total.hits, k_count
    ));
    let (cov, ci_low, ci_high) = if total.hits == 0 {
        notes.push("no importance sample failed: probability 0, CoV unknown, interval [0, 1] uninformative".into());
        (None, 0.0, 1.0)
    } else {
        // The CoV from the sums relative to w_ref (the same number where w² does not underflow).
        let q = total.s1_ref / nf;
        let var = ((total.s2_ref - nf * q * q) / (nf - 1.0)).max(0.0);
        let cov = (var / nf).sqrt() / q;
        let (lo, hi) = lognormal_ci(p, cov, opts.confidence);
        notes.push(CI_NOTE.to_string());
        let beta = centres.iter().map(|c| c.beta).fold(f64::INFINITY, f64::min);
        if let Some(n) = super::tail_note(p, Some(beta)) {
            notes.push(n);
        }
        if total.hits < 30 {
            notes.push(format!(
                "only {} failing samples: the CoV estimate itself is unreliable",
                total.hits
            ));
        }
        (Some(cov), lo, hi)
    };
    let design_points = centres
        .iter()
        .zip(&total.by_point)
        .map(|(c, s)| DesignPoint {
            probability_share: (total.s1 > 0.0).then(|| s / total.s1),
            ..c.clone()
        })
        .collect();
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
        design_points,
        mixture_weights: pi,
        cross_checks: Vec::new(),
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
        // CoV² = (e^{β²} Φ(-2β)/Φ(-β)² - 1)/N ≈ 5.4/N, CoV ≈ 0.023 at N = 1e4 (0.025 with
        // a tenth of the samples drawn by the defensive component, which rarely fail).
        let cov = r.cov.unwrap();
        assert!((0.015..0.035).contains(&cov), "cov {cov}");
        // One seed: within 3.3 CoVs (99.9 %); coverage over seeds is tested in
        // tests/rare_multimode.rs.
        assert!(rel < 3.3 * cov, "rel {rel} cov {cov}");
        assert_eq!(r.design_points.len(), 1);
        assert!((r.design_points[0].beta - 4.75).abs() < 1e-6);
    }

    #[test]
    fn a_plane_far_out_keeps_its_cov_and_says_the_tails_decide() {
        // beta 30: P = Φ(-30) = 4.906e-198, whose weights' squares (about 1e-395) underflow;
        // the CoV of the relative sums is the plane's theory, CoV² ≈ (√(2π) β / 2) / N for a
        // large beta, 0.061 at N = 1e4 (about 0.065 with the defensive tenth).
        let exact = ln_normal_tail(30.0).exp();
        assert!((exact / 4.906e-198 - 1.0).abs() < 1e-3, "{exact}");
        let opts = ImportanceOptions {
            samples: 10_000,
            seed: 5,
            ..Default::default()
        };
        let r = importance_sampling(&plane(4, 30.0), &opts).unwrap();
        assert_eq!(r.status, EstimateStatus::Converged);
        let cov = r.cov.unwrap();
        assert!((0.045..0.09).contains(&cov), "cov {cov}");
        let rel = (r.probability / exact - 1.0).abs();
        assert!(rel < 3.3 * cov, "p {} exact {exact}", r.probability);
        assert!(r.ci_low < exact && exact < r.ci_high, "{r:?}");
        assert!(
            r.notes.iter().any(|n| n.contains("below 1e-15")),
            "{:?}",
            r.notes
        );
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
        assert!((r.mixture_weights[0] - 0.45).abs() < 1e-12);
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

    /// A plane 40 standard deviations out (P = Φ(-40), about 4e-350): beyond FORM's reach
    /// and beyond the pilot's levels. The estimate is 0 with the pilot subset simulation's
    /// upper estimate as the interval's upper end (the same bits as that pilot run alone),
    /// not the uninformative 1.
    #[test]
    fn no_design_point_takes_the_pilots_upper_estimate() {
        let ls = plane(4, 40.0);
        let opts = ImportanceOptions {
            samples: 1000,
            ..Default::default()
        };
        let r = importance_sampling(&ls, &opts).unwrap();
        assert_eq!(r.status, EstimateStatus::NoFailureFound);
        assert_eq!(r.probability, 0.0);
        let (pilot, _) = subset_core(&ls, &opts.pilot()).unwrap();
        assert_eq!(pilot.status, EstimateStatus::MaxLevelsReached);
        assert_eq!(r.ci_high.to_bits(), pilot.ci_high.to_bits());
        assert!(r.ci_high > 0.0 && r.ci_high < 1e-10, "{}", r.ci_high);
        assert!(
            r.notes
                .iter()
                .any(|n| n.contains("pilot subset simulation's upper estimate")),
            "{:?}",
            r.notes
        );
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
            probability_share: None,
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
