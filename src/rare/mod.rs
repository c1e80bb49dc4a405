//! Rare-event probability estimators: how likely is a jam that plain Monte Carlo
//! would need 10^7 runs to see even once?
//!
//! The model is handed over in *standard normal space*: a [`LimitState`] maps a
//! vector `u` of independent standard-normal inputs to a margin (for example the
//! actuator force limit minus the largest actuator force over the stroke, in N);
//! failure means `margin <= 0`. The caller maps `u` to physical tolerance
//! deviations through inverse CDFs, so this module knows nothing about flaps.
//!
//! Three tools, one result type ([`RareEventResult`]):
//!
//! * [`form()`] (in `form.rs`): first-order reliability method, improved HL-RF
//!   with a merit-function line search and central finite-difference gradients,
//!   multi-started to find several design points (the most probable failure
//!   points), because a misalignment whose force grows with its square fails in
//!   both directions.
//! * [`importance_sampling()`] (in `importance.rs`): a mixture of unit-covariance
//!   normals centred on the FORM design points.
//! * [`subset_simulation()`] (in `subset.rs`): Au & Beck (2001) subset
//!   simulation with adaptive conditional sampling chains (Papaioannou et al. 2015;
//!   modified Metropolis as an option); needs no design point and finds disjoint
//!   failure regions by itself.
//!
//! Determinism: every random number comes from a ChaCha8 stream keyed by
//! (seed, purpose, level, batch-or-chain index) (see `stream_rng`); work is
//! split into fixed batches or chains evaluated in parallel with rayon, and every
//! sum is formed per batch and merged in batch order, so a result is
//! bit-identical for any rayon thread count.
//!
//! Never here: printing, files, panics on bad input (options are checked and a
//! [`RareError`] returned).
//!
//! ```
//! use flapstack::rare::{FnLimitState, ImportanceOptions, importance_sampling};
//! // A misalignment failing at |u_0| >= 4: two design points, P = 2Φ(-4) = 6.334e-5.
//! let ls = FnLimitState::new(3, |u: &[f64]| 4.0 - u[0].abs());
//! let r = importance_sampling(&ls, &ImportanceOptions::default()).unwrap();
//! assert_eq!(r.design_points.len(), 2);
//! assert!((r.probability / 6.334e-5 - 1.0).abs() < 4.0 * r.cov.unwrap());
//! ```

mod form;
mod importance;
mod subset;

pub use form::{DesignPoint, FormOptions, FormResult, FormRun, FormStatus, form, form_from};
pub use importance::{
    ImportanceOptions, MixtureWeights, importance_sampling, importance_sampling_at,
};
pub use subset::{McmcSampler, SubsetLevel, SubsetOptions, subset_simulation};

/// Subset simulation cross-checked by importance sampling: FORM searches start from the
/// last level's failing samples ([`form_from`]), importance sampling (`is_opts`) around
/// the design points found gives them their probability shares and an independent
/// estimate; when the two intervals do not overlap the status is
/// [`EstimateStatus::NotConverged`]. `evaluations` is the subset simulation's; the check's
/// FORM and sampling evaluations are in its [`CrossCheck`].
pub fn subset_simulation_checked<L: LimitState + ?Sized>(
    ls: &L,
    opts: &SubsetOptions,
    is_opts: &ImportanceOptions,
) -> Result<RareEventResult, RareError> {
    is_opts.validate()?;
    let (mut r, starts) = subset::subset_core(ls, opts)?;
    let fr = form_from(ls, &is_opts.form, &starts)?;
    r.notes.push(format!(
        "FORM from the last level's {} failing samples: {} search(es), {} design point(s), {} evaluations",
        starts.len(),
        fr.runs.len(),
        fr.design_points.len(),
        fr.evaluations
    ));
    if fr.design_points.is_empty() {
        return Ok(r);
    }
    let check = importance_sampling_at(ls, &fr.design_points, fr.evaluations, is_opts)?;
    r.design_points = check.design_points.clone();
    r.mixture_weights = check.mixture_weights.clone();
    if r.status == EstimateStatus::Converged && check.cov.is_some() {
        let c = CrossCheck::new(
            "importance_sampling",
            check.probability,
            (check.ci_low, check.ci_high),
            check.cov,
            check.evaluations,
            &r,
        );
        r.add_cross_check(c);
    }
    Ok(r)
}

use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// A reliability model in standard normal space.
pub trait LimitState: Sync {
    /// Number of independent standard-normal inputs.
    fn dim(&self) -> usize;
    /// Margin at the standard-normal point u: failure iff margin <= 0.
    ///
    /// `+inf` and `-inf` are allowed ("certainly safe" / "certainly failed");
    /// NaN makes the estimators stop with [`RareError::NanMargin`].
    fn margin(&self, u: &[f64]) -> f64;
}

/// A [`LimitState`] made from a closure and a dimension, for quick models and tests.
#[derive(Clone, Copy, Debug)]
pub struct FnLimitState<F> {
    dim: usize,
    f: F,
}

impl<F: Fn(&[f64]) -> f64 + Sync> FnLimitState<F> {
    /// Wraps `f` (margin of a `dim`-dimensional standard-normal point).
    pub fn new(dim: usize, f: F) -> Self {
        Self { dim, f }
    }
}

impl<F: Fn(&[f64]) -> f64 + Sync> LimitState for FnLimitState<F> {
    fn dim(&self) -> usize {
        self.dim
    }
    fn margin(&self, u: &[f64]) -> f64 {
        (self.f)(u)
    }
}

/// What can go wrong before or while estimating a rare-event probability.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum RareError {
    /// The limit state has no inputs.
    #[error("the limit state has dimension 0; it needs at least one standard-normal input")]
    ZeroDimension,
    /// An option is out of its valid range.
    #[error("option `{name}` = {value} is invalid; valid: {valid}")]
    InvalidOption {
        /// Field name in the options struct.
        name: &'static str,
        /// The value given.
        value: f64,
        /// The valid range, in words.
        valid: &'static str,
    },
    /// A user-supplied design point does not have the limit state's dimension.
    #[error(
        "design point {index} has {got} coordinates but the limit state has dimension {expected}"
    )]
    DimensionMismatch {
        /// Position of the design point in the slice given.
        index: usize,
        /// Its length.
        got: usize,
        /// `LimitState::dim()`.
        expected: usize,
    },
    /// The model returned NaN.
    #[error(
        "the limit state returned NaN at u = {u:?}; margins must be numbers \
         (use +inf for certainly safe, -inf for certainly failed)"
    )]
    NanMargin {
        /// The standard-normal point where it happened.
        u: Vec<f64>,
    },
}

/// Which estimator produced a [`RareEventResult`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Importance sampling around FORM design points.
    ImportanceSampling,
    /// Subset simulation (Au & Beck 2001).
    SubsetSimulation,
}

/// How an estimate ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EstimateStatus {
    /// The estimator ran to completion; `probability`, `cov` and the CI are meaningful.
    Converged,
    /// FORM found no point with margin <= 0 (within `beta_max`): `probability` is 0;
    /// the interval's upper end is the pilot subset simulation's upper estimate when the
    /// pilot ran and found no failure either, 1 otherwise; see `notes` for why.
    NoFailureFound,
    /// Subset simulation used `max_levels` levels without reaching margin <= 0:
    /// `ci_high` is the probability of the last intermediate event, an upper estimate.
    MaxLevelsReached,
    /// The next step would exceed `max_evaluations`; the estimate is partial.
    BudgetExhausted,
    /// Subset simulation could not lower the threshold (a plateau of the margin
    /// holds all samples); the estimate is partial.
    Stalled,
    /// The estimate ran to completion but an independent estimate of the same
    /// probability (another method, or plain Monte Carlo) disagrees with it beyond
    /// both intervals (see `cross_checks`): at least one of them is wrong, most often
    /// because a failure mode was missed. Do not use the number without a look.
    NotConverged,
}

/// An independent estimate of the same probability, compared with the main one.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CrossCheck {
    /// What produced it: `subset_simulation`, `importance_sampling` or `monte_carlo`.
    pub method: String,
    /// Its probability estimate.
    pub probability: f64,
    /// Lower end of its interval (same confidence as the main estimate's).
    pub ci_low: f64,
    /// Upper end of its interval.
    pub ci_high: f64,
    /// Its CoV, when it has one (a Monte Carlo check is judged by its interval).
    pub cov: Option<f64>,
    /// Model evaluations (or Monte Carlo samples) it used.
    pub evaluations: u64,
    /// Whether it agrees with the main estimate: when both have a CoV, their logarithms
    /// differ from the difference of their means (each estimate log-normal about the common
    /// probability, mean of the logarithm ln P - s²/2) by at most [`CROSS_CHECK_Z`] combined
    /// standard deviations (s² = ln(1 + CoV²) each); otherwise their intervals overlap.
    pub agrees: bool,
}

/// Standard deviations of the difference of two log-estimates beyond which they disagree
/// (two-sided 0.27 %: a check that fails is a signal, not noise).
pub const CROSS_CHECK_Z: f64 = 3.0;

impl CrossCheck {
    /// A check of `main` against an estimate `probability` with interval `[lo, hi]` and
    /// CoV `cov` (see `agrees`).
    pub fn new(
        method: &str,
        probability: f64,
        (lo, hi): (f64, f64),
        cov: Option<f64>,
        evaluations: u64,
        main: &RareEventResult,
    ) -> Self {
        let agrees = match (cov, main.cov) {
            (Some(a), Some(b)) if probability > 0.0 && main.probability > 0.0 => {
                // Each estimate log-normal about the common P: ln p ~ N(ln P - s^2/2, s^2),
                // so the difference of the logarithms has mean (s_b^2 - s_a^2) / 2.
                let (sa2, sb2) = ((1.0 + a * a).ln(), (1.0 + b * b).ln());
                let d = probability.ln() - main.probability.ln() + 0.5 * (sa2 - sb2);
                d.abs() <= CROSS_CHECK_Z * (sa2 + sb2).sqrt()
            }
            _ => lo <= main.ci_high && main.ci_low <= hi,
        };
        Self {
            method: method.to_string(),
            probability,
            ci_low: lo,
            ci_high: hi,
            cov,
            evaluations,
            agrees,
        }
    }
}

impl RareEventResult {
    /// Records `check`; when it disagrees and the estimate had converged, the status becomes
    /// [`EstimateStatus::NotConverged`] and a note says which estimates differ.
    pub fn add_cross_check(&mut self, check: CrossCheck) {
        if !check.agrees {
            self.notes.push(format!(
                "cross-check failed: {} gives {:.4e} [{:.3e}, {:.3e}], inconsistent with this \
                 estimate's interval [{:.3e}, {:.3e}]; a failure mode may be missed or an \
                 interval is too narrow",
                check.method.replace('_', " "),
                check.probability,
                check.ci_low,
                check.ci_high,
                self.ci_low,
                self.ci_high
            ));
            if self.status == EstimateStatus::Converged {
                self.status = EstimateStatus::NotConverged;
            }
        }
        self.cross_checks.push(check);
    }
}

/// Result of a rare-event estimate, common to all methods (plain data).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RareEventResult {
    /// Estimator used.
    pub method: Method,
    /// Estimated failure probability P(margin <= 0), in [0, 1].
    pub probability: f64,
    /// Estimated coefficient of variation of `probability` (std / mean); `None`
    /// when no failure was observed (the spread is then unknown).
    pub cov: Option<f64>,
    /// Lower end of the confidence interval on the probability.
    pub ci_low: f64,
    /// Upper end of the confidence interval on the probability.
    pub ci_high: f64,
    /// Two-sided confidence level of `[ci_low, ci_high]`, e.g. 0.95.
    pub confidence: f64,
    /// Model evaluations used in total (for importance sampling FORM's included).
    pub evaluations: u64,
    /// Seed all random streams were derived from.
    pub seed: u64,
    /// How the run ended.
    pub status: EstimateStatus,
    /// Subset simulation: one entry per level (empty for importance sampling).
    pub levels: Vec<SubsetLevel>,
    /// Importance sampling: the mixture centres with their betas and weights
    /// (empty for subset simulation).
    pub design_points: Vec<DesignPoint>,
    /// Importance sampling: the mixture weight of each entry of `design_points`; the
    /// defensive standard-normal component has the rest, 1 - Σ (empty for subset).
    pub mixture_weights: Vec<f64>,
    /// Independent estimates of the same probability and whether they agree.
    #[serde(default)]
    pub cross_checks: Vec<CrossCheck>,
    /// Human-readable remarks: how the CI was formed, anything unusual.
    pub notes: Vec<String>,
}

/// Purpose tag of a random stream, so that streams of different estimators never coincide.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum StreamPurpose {
    /// Importance-sampling batches.
    Importance = 1,
    /// Subset simulation: level-0 batches and Markov chains of later levels.
    Subset = 2,
    /// The pilot run of a subset simulation, which fixes the final run's thresholds.
    SubsetPilot = 3,
}

/// The RNG for one batch or chain: ChaCha8 seeded from `seed`, on stream
/// `purpose << 56 | level << 40 | index` (level < 2^16, index < 2^40, both masked).
pub(crate) fn stream_rng(seed: u64, purpose: StreamPurpose, level: u64, index: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let stream = ((purpose as u64) << 56) | ((level & 0xFFFF) << 40) | (index & ((1 << 40) - 1));
    rng.set_stream(stream);
    rng
}

/// Evaluates the margin, turning NaN into an error.
pub(crate) fn eval_margin<L: LimitState + ?Sized>(ls: &L, u: &[f64]) -> Result<f64, RareError> {
    let g = ls.margin(u);
    if g.is_nan() {
        Err(RareError::NanMargin { u: u.to_vec() })
    } else {
        Ok(g)
    }
}

/// Standard normal CDF Φ(x).
pub(crate) fn normal_cdf(x: f64) -> f64 {
    0.5 * statrs::function::erf::erfc(-x / std::f64::consts::SQRT_2)
}

/// ln Φ(-beta), accurate far into the tail (asymptotic series beyond beta = 30,
/// where Φ(-beta) < 5e-198 would lose precision or underflow).
pub(crate) fn ln_normal_tail(beta: f64) -> f64 {
    if beta < 30.0 {
        normal_cdf(-beta).ln()
    } else {
        // Mills ratio: Φ(-b) = φ(b)/b (1 - 1/b² + 3/b⁴ - ...), Abramowitz & Stegun 26.2.12.
        let b2 = beta * beta;
        -0.5 * b2 - (beta * (2.0 * std::f64::consts::PI).sqrt()).ln()
            + (1.0 - 1.0 / b2 + 3.0 / (b2 * b2)).ln()
    }
}

/// Two-sided standard-normal quantile z with P(|Z| <= z) = confidence.
pub(crate) fn z_two_sided(confidence: f64) -> f64 {
    // Φ^{-1}(q) = -√2 erfc^{-1}(2q), with q = (1 + confidence)/2.
    let q = 0.5 * (1.0 + confidence);
    -std::f64::consts::SQRT_2 * statrs::function::erf::erfc_inv(2.0 * q)
}

/// Log-normal confidence interval: ln p̂ taken normal with variance
/// σ² = ln(1 + cov²), giving [p̂ e^{-zσ}, p̂ e^{zσ}], the upper end clipped to 1.
pub(crate) fn lognormal_ci(p: f64, cov: f64, confidence: f64) -> (f64, f64) {
    let s = (1.0 + cov * cov).ln().sqrt();
    let z = z_two_sided(confidence);
    ((p * (-z * s).exp()).max(0.0), (p * (z * s).exp()).min(1.0))
}

/// Checks a confidence level is in (0, 1).
pub(crate) fn check_confidence(confidence: f64) -> Result<(), RareError> {
    if confidence > 0.0 && confidence < 1.0 {
        Ok(())
    } else {
        Err(RareError::InvalidOption {
            name: "confidence",
            value: confidence,
            valid: "a two-sided confidence level strictly between 0 and 1, e.g. 0.95",
        })
    }
}

/// Below this probability an estimate is the model's assumed tails far out (beta about 8 and
/// more), not a rate.
pub const TAIL_FLOOR: f64 = 1e-15;

/// The sentence an estimate `p` below [`TAIL_FLOOR`] carries (`beta`: the smallest design
/// point's reliability index, where known); `None` at or above it (or at 0).
pub fn tail_note(p: f64, beta: Option<f64>) -> Option<String> {
    if !(p > 0.0 && p < TAIL_FLOOR) {
        return None;
    }
    let out = match beta {
        Some(b) if b.is_finite() => format!("the inputs {b:.1} standard deviations out"),
        _ => "inputs far out in their tails".to_string(),
    };
    Some(format!(
        "P = {p:.2e} is below {TAIL_FLOOR:.0e}: the failure needs {out}, where the \
         distributions' shapes are assumed, not known; read it as P below {TAIL_FLOOR:.0e}, not \
         as a rate"
    ))
}

/// Note attached to every sampled result about the interval.
pub(crate) const CI_NOTE: &str = "confidence interval is log-normal: ln(p) taken normal with \
     variance ln(1 + cov^2), i.e. [p exp(-z s), p exp(z s)], s = sqrt(ln(1 + cov^2)), upper end clipped to 1";

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn tail_and_quantile_helpers_match_tables() {
        // Φ(-3) = 1.349898031630e-3, Φ(-4.75) = 1.0170832426e-6 (Abramowitz & Stegun table 26.1; mpmath).
        // statrs' erfc is good to ~1e-10 relative, far more than any estimate here needs.
        assert_relative_eq!(
            normal_cdf(-3.0),
            1.349_898_031_630_095e-3,
            max_relative = 1e-9
        );
        assert_relative_eq!(
            ln_normal_tail(4.75).exp(),
            1.017_083_242_568_7e-6,
            max_relative = 1e-9
        );
        // Continuity of the asymptotic branch at beta = 30: ln Φ(-30) = -454.3212439563 (mpmath, 30 digits).
        assert_relative_eq!(
            ln_normal_tail(29.999_999),
            ln_normal_tail(30.0),
            max_relative = 1e-7
        );
        assert_relative_eq!(
            ln_normal_tail(30.0),
            -454.321_243_956_3,
            max_relative = 1e-10
        );
        // z for 95 % two-sided = 1.959963984540.
        assert_relative_eq!(
            z_two_sided(0.95),
            1.959_963_984_540_054,
            max_relative = 1e-12
        );
    }

    #[test]
    fn streams_differ_and_repeat() {
        use rand::Rng;
        let a = stream_rng(7, StreamPurpose::Subset, 1, 3).next_u64();
        let b = stream_rng(7, StreamPurpose::Subset, 1, 3).next_u64();
        let c = stream_rng(7, StreamPurpose::Subset, 1, 4).next_u64();
        let d = stream_rng(7, StreamPurpose::Importance, 1, 3).next_u64();
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_ne!(a, d);
    }

    #[test]
    fn result_round_trips_through_json() {
        // Plain data: serialise and read back. serde_json's default float parser may
        // differ from the written value in the last bit (its `float_roundtrip` feature
        // is off), so floats are compared to 1e-15 relative and the rest exactly.
        let ls = FnLimitState::new(2, |u: &[f64]| 3.0 - u[0].abs());
        let is = importance_sampling(
            &ls,
            &ImportanceOptions {
                samples: 200,
                ..Default::default()
            },
        )
        .unwrap();
        let ss = subset_simulation(
            &ls,
            &SubsetOptions {
                samples_per_level: 200,
                ..Default::default()
            },
        )
        .unwrap();
        for r in [is, ss] {
            let json = serde_json::to_string(&r).unwrap();
            let back: RareEventResult = serde_json::from_str(&json).unwrap();
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-15 * a.abs().max(b.abs());
            assert!(close(back.probability, r.probability));
            assert!(close(back.cov.unwrap(), r.cov.unwrap()));
            assert!(close(back.ci_low, r.ci_low) && close(back.ci_high, r.ci_high));
            assert_eq!(
                (back.method, back.status, back.evaluations, back.seed),
                (r.method, r.status, r.evaluations, r.seed)
            );
            assert_eq!(back.levels.len(), r.levels.len());
            assert_eq!(back.design_points.len(), r.design_points.len());
            assert_eq!(back.notes, r.notes);
        }
        // Options read from a partial document fill the rest with defaults.
        let o: SubsetOptions = serde_json::from_str("{\"p0\": 0.2}").unwrap();
        assert_eq!(o.p0, 0.2);
        assert_eq!(
            o.samples_per_level,
            SubsetOptions::default().samples_per_level
        );
        let m: ImportanceOptions = serde_json::from_str("{\"weights\": \"equal\"}").unwrap();
        assert_eq!(m.weights, MixtureWeights::Equal);
    }

    #[test]
    fn a_missed_mode_fails_the_cross_check() {
        // Two modes, |u0| >= 3.5: P = 2Φ(-3.5) = 4.65e-4. Sampling around one design point
        // only (the other one missed) gives about half; subset simulation, which needs no
        // design point, finds both, and the check marks the estimate not converged.
        let ls = FnLimitState::new(3, |u: &[f64]| 3.5 - u[0].abs());
        let one = form(&ls, &FormOptions::default()).unwrap().design_points[0].clone();
        let opts = ImportanceOptions {
            samples: 4_000,
            defensive_weight: 0.0,
            ..Default::default()
        };
        let mut missed = importance_sampling_at(&ls, &[one], 0, &opts).unwrap();
        assert_eq!(missed.status, EstimateStatus::Converged);
        assert!((missed.probability / (2.0 * normal_cdf(-3.5)) - 0.5).abs() < 0.1);
        let ss = subset_simulation(
            &ls,
            &SubsetOptions {
                samples_per_level: 4_000,
                ..Default::default()
            },
        )
        .unwrap();
        let check = CrossCheck::new(
            "subset_simulation",
            ss.probability,
            (ss.ci_low, ss.ci_high),
            ss.cov,
            ss.evaluations,
            &missed,
        );
        assert!(!check.agrees, "{check:?} vs {missed:?}");
        missed.add_cross_check(check);
        assert_eq!(missed.status, EstimateStatus::NotConverged);
        assert!(
            missed
                .notes
                .last()
                .unwrap()
                .starts_with("cross-check failed")
        );
        // With both design points the same check agrees.
        let full = importance_sampling(&ls, &opts).unwrap();
        assert_eq!(full.design_points.len(), 2);
        assert_eq!(full.status, EstimateStatus::Converged);
        let check = CrossCheck::new(
            "subset_simulation",
            ss.probability,
            (ss.ci_low, ss.ci_high),
            ss.cov,
            ss.evaluations,
            &full,
        );
        assert!(check.agrees);
    }

    /// Two unbiased log-normal estimates of the same P with very different CoVs (a subset
    /// simulation's 0.8 against importance sampling's 0.03): the check fails in about the
    /// two-sided 0.27 % of pairs its z = 3 stands for (40 000 seeded pairs: binomial 3-sigma
    /// band 0.12-0.42 %; this seed: 44 low and 49 high), and the low side and the high side
    /// fail alike. Without the s^2/2 shift the difference of the logarithms has mean
    /// (s_b^2 - s_a^2) / 2 = -0.247 against a standard deviation of 0.704, and the low side
    /// would fail ten times as often as the high (0.40 % against 0.04 %).
    #[test]
    fn the_cross_check_fails_as_often_as_its_z_says() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let p = 1e-7f64;
        let (ca, cb) = (0.8f64, 0.03f64);
        let (sa2, sb2) = ((1.0 + ca * ca).ln(), (1.0 + cb * cb).ln());
        let draw = |rng: &mut ChaCha8Rng, s2: f64| {
            let z: f64 = StandardNormal.sample(rng);
            (p.ln() - 0.5 * s2 + s2.sqrt() * z).exp()
        };
        let main = |q: f64| RareEventResult {
            method: Method::ImportanceSampling,
            probability: q,
            cov: Some(cb),
            ci_low: 0.0,
            ci_high: 1.0,
            confidence: 0.95,
            evaluations: 0,
            seed: 0,
            status: EstimateStatus::Converged,
            levels: Vec::new(),
            design_points: Vec::new(),
            mixture_weights: Vec::new(),
            cross_checks: Vec::new(),
            notes: Vec::new(),
        };
        let n = 40_000;
        let (mut low, mut high) = (0u32, 0u32);
        for _ in 0..n {
            let a = draw(&mut rng, sa2);
            let b = draw(&mut rng, sb2);
            let check = CrossCheck::new("subset_simulation", a, (0.0, 1.0), Some(ca), 0, &main(b));
            if !check.agrees {
                if a < b {
                    low += 1;
                } else {
                    high += 1;
                }
            }
        }
        let rate = f64::from(low + high) / f64::from(n);
        assert!(
            (0.0012..=0.0042).contains(&rate),
            "{low} low, {high} high of {n}"
        );
        assert!(low.abs_diff(high) <= 25, "{low} low, {high} high of {n}");
    }

    #[test]
    fn nan_margin_is_an_error() {
        let ls = FnLimitState::new(2, |_u: &[f64]| f64::NAN);
        assert_eq!(
            eval_margin(&ls, &[1.0, 2.0]),
            Err(RareError::NanMargin { u: vec![1.0, 2.0] })
        );
    }
}
