//! Process capability of one measure from its merged streaming statistics.
//!
//! The report a tolerance engineer reads: Cp/Cpk (within-subgroup sigma) and Pp/Ppk (overall
//! sigma) with confidence intervals, ISO 22514-2 percentile indices for non-normal output,
//! observed PPM with exact intervals, PPM predicted by the normal fit, and the sampling error of
//! the Monte Carlo estimate itself. Every index that cannot be computed (no limit, zero sigma)
//! is `None`, never NaN or infinity.
//!
//! References:
//! - Cp confidence interval from the chi-square distribution of s²: D. C. Montgomery,
//!   Introduction to Statistical Quality Control, 7th ed., section 8.3.5, eq. 8.19.
//! - Cpk (and one-sided Cpu, Cpl) interval: A. F. Bissell, "How reliable is your capability
//!   index?", Applied Statistics 39 (1990) 331-340: Ĉ ± z sqrt(1/(9n) + Ĉ²/(2(n-1))).
//! - Percentile indices: ISO 22514-2:2017, Cp = (U - L)/(X99.865 - X0.135) and
//!   Cpk = min((U - X50)/(X99.865 - X50), (X50 - L)/(X50 - X0.135)).
//! - Standard error of s: var(s²) ≈ σ⁴(κ - 1)/n with kurtosis κ = g2 + 3 (e.g. Kendall &
//!   Stuart, The Advanced Theory of Statistics vol. 1, 10.5), hence by the delta method
//!   var(s) ≈ σ²(κ - 1)/(4n) = σ²(g2 + 2)/(4n).

use serde::{Deserialize, Serialize};
use statrs::distribution::{ChiSquared, ContinuousCDF, Normal};

use super::{Moments, PooledWithin, QuantileSketch, StatsError, clopper_pearson};

/// Probabilities of the quantiles listed in [`Capability::quantiles`].
pub const REPORTED_QUANTILES: [f64; 9] = [0.001, 0.01, 0.05, 0.25, 0.5, 0.75, 0.95, 0.99, 0.999];

/// Degrees of freedom above which the chi-square quantile uses the Wilson-Hilferty cube-root
/// approximation instead of statrs' iterative inversion, whose cost grows with ν. Measured
/// against statrs at ν = 1e5: relative error 1.4e-9 at p = 0.025 and 0.975, 7.8e-9 at 0.005,
/// shrinking as ν grows (the Cp bounds take the square root: half of that).
const WILSON_HILFERTY_DOF: f64 = 1e5;

/// Validated specification limits of a measure: either, both or none, with LSL < USL.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RawSpecLimits")]
pub struct SpecLimits {
    /// Lower specification limit, in the measure's unit.
    lsl: Option<f64>,
    /// Upper specification limit, in the measure's unit.
    usl: Option<f64>,
}

/// Unvalidated mirror of [`SpecLimits`] for deserialization.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSpecLimits {
    lsl: Option<f64>,
    usl: Option<f64>,
}

impl TryFrom<RawSpecLimits> for SpecLimits {
    type Error = StatsError;
    fn try_from(raw: RawSpecLimits) -> Result<Self, StatsError> {
        SpecLimits::new(raw.lsl, raw.usl)
    }
}

impl SpecLimits {
    /// Limits from optional LSL and USL (finite, LSL < USL when both are given).
    pub fn new(lsl: Option<f64>, usl: Option<f64>) -> Result<Self, StatsError> {
        for (name, value) in [("LSL", lsl), ("USL", usl)] {
            if let Some(value) = value.filter(|v| !v.is_finite()) {
                return Err(StatsError::NonFiniteLimit { name, value });
            }
        }
        if let (Some(lsl), Some(usl)) = (lsl, usl)
            && lsl >= usl
        {
            return Err(StatsError::LimitOrder { lsl, usl });
        }
        Ok(Self { lsl, usl })
    }

    /// No limits: only the descriptive statistics are computed.
    pub fn none() -> Self {
        Self {
            lsl: None,
            usl: None,
        }
    }

    /// Lower specification limit, in the measure's unit.
    pub fn lsl(&self) -> Option<f64> {
        self.lsl
    }

    /// Upper specification limit, in the measure's unit.
    pub fn usl(&self) -> Option<f64> {
        self.usl
    }
}

/// Everything [`capability`] needs about one measure, merged over all batches.
#[derive(Clone, Copy, Debug)]
pub struct CapabilityInput<'a> {
    /// Moments of all finite samples.
    pub overall: &'a Moments,
    /// Batch moments pooled into the within-subgroup sigma.
    pub within: &'a PooledWithin,
    /// Quantile sketch of the same samples as `overall`.
    pub sketch: &'a QuantileSketch,
    /// Specification limits.
    pub limits: SpecLimits,
    /// Samples strictly below LSL, counted exactly at push time (0 without LSL).
    pub below_lsl: u64,
    /// Samples strictly above USL, counted exactly at push time (0 without USL).
    pub above_usl: u64,
    /// Two-sided confidence level of every interval, in (0, 1), e.g. 0.95.
    pub confidence: f64,
}

/// A point estimate with its two-sided confidence interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    /// Point estimate.
    pub value: f64,
    /// Lower confidence bound.
    pub lower: f64,
    /// Upper confidence bound.
    pub upper: f64,
}

/// One entry of the quantile table.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct QuantileValue {
    /// Probability in [0, 1].
    pub p: f64,
    /// Quantile from the sketch, in the measure's unit.
    pub value: f64,
}

/// Capability report of one measure. Lengths in the measure's unit (m for distances, rad for
/// angles); indices dimensionless; PPM in parts per million.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Capability {
    /// Number of finite samples n.
    pub n: u64,
    /// Non-finite samples seen and excluded from every statistic.
    pub non_finite: u64,
    /// Two-sided confidence level of the intervals.
    pub confidence: f64,
    /// Lower specification limit.
    pub lsl: Option<f64>,
    /// Upper specification limit.
    pub usl: Option<f64>,
    /// Sample mean.
    pub mean: f64,
    /// Overall sample standard deviation (n - 1 denominator), used by Pp/Ppk and the PPM fit.
    pub sigma_overall: f64,
    /// Pooled within-subgroup standard deviation, used by Cp/Cpk; `None` with no degrees of
    /// freedom.
    pub sigma_within: Option<f64>,
    /// Degrees of freedom Σ(n_b - 1) of `sigma_within`.
    pub dof_within: u64,
    /// Sample skewness g1.
    pub skewness: f64,
    /// Sample excess kurtosis g2 (0 for a normal distribution).
    pub excess_kurtosis: f64,
    /// Smallest sample (exact).
    pub min: f64,
    /// Largest sample (exact).
    pub max: f64,
    /// 0.135 % quantile (the normal -3 sigma point), from the sketch.
    pub q00135: f64,
    /// Median, from the sketch.
    pub q50: f64,
    /// 99.865 % quantile (the normal +3 sigma point), from the sketch.
    pub q99865: f64,
    /// Quantiles at [`REPORTED_QUANTILES`], from the sketch.
    pub quantiles: Vec<QuantileValue>,
    /// Cp = (USL - LSL)/(6 sigma_within) with chi-square interval; needs both limits.
    pub cp: Option<Estimate>,
    /// Cpk = min(Cpu, Cpl) over the limits present, Bissell interval.
    pub cpk: Option<Estimate>,
    /// Cpu = (USL - mean)/(3 sigma_within), Bissell interval.
    pub cpu: Option<Estimate>,
    /// Cpl = (mean - LSL)/(3 sigma_within), Bissell interval.
    pub cpl: Option<Estimate>,
    /// Pp = (USL - LSL)/(6 sigma_overall) with chi-square interval; needs both limits.
    pub pp: Option<Estimate>,
    /// Ppk = min(Ppu, Ppl) over the limits present, Bissell interval.
    pub ppk: Option<Estimate>,
    /// Ppu = (USL - mean)/(3 sigma_overall), Bissell interval.
    pub ppu: Option<Estimate>,
    /// Ppl = (mean - LSL)/(3 sigma_overall), Bissell interval.
    pub ppl: Option<Estimate>,
    /// ISO 22514-2 percentile index (USL - LSL)/(q99865 - q00135); needs both limits.
    pub cp_q: Option<f64>,
    /// ISO 22514-2 percentile index min(cpu_q, cpl_q) over the limits present.
    pub cpk_q: Option<f64>,
    /// ISO 22514-2 upper percentile index (USL - q50)/(q99865 - q50).
    pub cpu_q: Option<f64>,
    /// ISO 22514-2 lower percentile index (q50 - LSL)/(q50 - q00135).
    pub cpl_q: Option<f64>,
    /// Observed PPM below LSL with Clopper-Pearson interval.
    pub ppm_below_observed: Option<Estimate>,
    /// Observed PPM above USL with Clopper-Pearson interval.
    pub ppm_above_observed: Option<Estimate>,
    /// Observed PPM out of specification (both sides) with Clopper-Pearson interval.
    pub ppm_total_observed: Option<Estimate>,
    /// PPM below LSL predicted by the normal fit: Φ((LSL - mean)/sigma_overall) · 1e6.
    pub ppm_below_normal: Option<f64>,
    /// PPM above USL predicted by the normal fit: (1 - Φ((USL - mean)/sigma_overall)) · 1e6.
    pub ppm_above_normal: Option<f64>,
    /// Sum of the normal-fit PPM on the sides with a limit.
    pub ppm_total_normal: Option<f64>,
    /// Monte Carlo standard error of the mean: sigma_overall / sqrt(n).
    pub se_mean: f64,
    /// Monte Carlo standard error of sigma_overall: sigma sqrt((g2 + 2)/(4n)).
    pub se_sigma: f64,
    /// Monte Carlo standard error of the observed total PPM: sqrt(p(1 - p)/n) · 1e6.
    pub se_ppm_observed: Option<f64>,
}

/// Some(x) when x is finite.
fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// Chi-square quantile at probability `p` with `nu` degrees of freedom.
fn chi2_quantile(nu: f64, p: f64, z_p: f64) -> Option<f64> {
    if nu > WILSON_HILFERTY_DOF {
        // Wilson & Hilferty (1931): (χ²/ν)^(1/3) ≈ N(1 - 2/(9ν), 2/(9ν)).
        let c = 2.0 / (9.0 * nu);
        return finite(nu * (1.0 - c + z_p * c.sqrt()).powi(3));
    }
    finite(ChiSquared::new(nu).ok()?.inverse_cdf(p))
}

/// Standard normal distribution (valid parameters, so construction cannot fail).
fn std_normal() -> Normal {
    Normal::standard()
}

/// Cp-like and Cpk-like indices for one sigma.
struct Indices {
    cp: Option<Estimate>,
    cpk: Option<Estimate>,
    cpu: Option<Estimate>,
    cpl: Option<Estimate>,
}

/// Indices from `sigma` with `nu` degrees of freedom; `n` enters Bissell's 1/(9n) term.
fn indices(
    mean: f64,
    sigma: Option<f64>,
    nu: u64,
    n: u64,
    limits: SpecLimits,
    alpha: f64,
) -> Indices {
    let none = Indices {
        cp: None,
        cpk: None,
        cpu: None,
        cpl: None,
    };
    let Some(sigma) = sigma.filter(|s| *s > 0.0 && s.is_finite()) else {
        return none;
    };
    if nu == 0 {
        return none;
    }
    let nu_f = nu as f64;
    let z = std_normal().inverse_cdf(1.0 - alpha / 2.0);
    let cp = match (limits.lsl, limits.usl) {
        (Some(lsl), Some(usl)) => finite((usl - lsl) / (6.0 * sigma)).and_then(|value| {
            let lo = chi2_quantile(nu_f, alpha / 2.0, -z)?;
            let hi = chi2_quantile(nu_f, 1.0 - alpha / 2.0, z)?;
            Some(Estimate {
                value,
                lower: value * (lo / nu_f).sqrt(),
                upper: value * (hi / nu_f).sqrt(),
            })
        }),
        _ => None,
    };
    let bissell = |value: f64| -> Option<Estimate> {
        let value = finite(value)?;
        let half = z * (1.0 / (9.0 * n as f64) + value * value / (2.0 * nu_f)).sqrt();
        Some(Estimate {
            value,
            lower: value - half,
            upper: value + half,
        })
    };
    let cpu = limits
        .usl
        .and_then(|usl| bissell((usl - mean) / (3.0 * sigma)));
    let cpl = limits
        .lsl
        .and_then(|lsl| bissell((mean - lsl) / (3.0 * sigma)));
    let cpk = match (cpu, cpl) {
        (Some(u), Some(l)) => bissell(u.value.min(l.value)),
        (one, other) => one.or(other),
    };
    Indices { cp, cpk, cpu, cpl }
}

/// Observed fraction `k / n` in PPM with its Clopper-Pearson interval.
fn ppm_observed(k: u64, n: u64, confidence: f64) -> Estimate {
    let (lo, hi) = clopper_pearson(k, n, confidence);
    Estimate {
        value: k as f64 / n as f64 * 1e6,
        lower: lo * 1e6,
        upper: hi * 1e6,
    }
}

/// Computes the capability report of one measure from its merged statistics.
///
/// Errors when the confidence level is not in (0, 1), there is no finite sample, the sketch and
/// the moments saw different sample counts, or the out-of-specification counts are inconsistent
/// with the limits or the sample size.
pub fn capability(input: &CapabilityInput) -> Result<Capability, StatsError> {
    let conf = input.confidence;
    if !(conf > 0.0 && conf < 1.0) {
        return Err(StatsError::Confidence(conf));
    }
    let overall = input.overall;
    let n = overall.count();
    let (Some(min), Some(max)) = (overall.min(), overall.max()) else {
        return Err(StatsError::NoSamples);
    };
    if input.sketch.count() != n {
        return Err(StatsError::CountMismatch {
            moments: n,
            sketch: input.sketch.count(),
        });
    }
    let limits = input.limits;
    let (below, above) = (input.below_lsl, input.above_usl);
    for (name, limit, count) in [("LSL", limits.lsl, below), ("USL", limits.usl, above)] {
        if limit.is_none() && count > 0 {
            return Err(StatsError::CountWithoutLimit { name, count });
        }
    }
    if below.checked_add(above).is_none_or(|t| t > n) {
        return Err(StatsError::OutOfSpecCounts { below, above, n });
    }

    let alpha = 1.0 - conf;
    let mean = overall.mean();
    let sigma_overall = overall.std_dev();
    let sigma_within = input.within.sigma();
    let g2 = overall.excess_kurtosis();
    let within = indices(mean, sigma_within, input.within.dof(), n, limits, alpha);
    let perf = indices(mean, Some(sigma_overall), n - 1, n, limits, alpha);

    // n > 0 here, so every quantile exists; the fallback is the mean for the type system only.
    let q = |p: f64| input.sketch.quantile(p).unwrap_or(mean);
    let (q00135, q50, q99865) = (q(0.00135), q(0.5), q(0.99865));
    let ratio = |num: f64, den: f64| (den > 0.0).then(|| finite(num / den)).flatten();
    let cp_q = match (limits.lsl, limits.usl) {
        (Some(lsl), Some(usl)) => ratio(usl - lsl, q99865 - q00135),
        _ => None,
    };
    let cpu_q = limits.usl.and_then(|usl| ratio(usl - q50, q99865 - q50));
    let cpl_q = limits.lsl.and_then(|lsl| ratio(q50 - lsl, q50 - q00135));
    let cpk_q = match (cpu_q, cpl_q) {
        (Some(u), Some(l)) => Some(u.min(l)),
        (one, other) => one.or(other),
    };

    let has_limit = limits.lsl.is_some() || limits.usl.is_some();
    let ppm_below_observed = limits.lsl.map(|_| ppm_observed(below, n, conf));
    let ppm_above_observed = limits.usl.map(|_| ppm_observed(above, n, conf));
    let ppm_total_observed = has_limit.then(|| ppm_observed(below + above, n, conf));

    let fit_ok = sigma_overall > 0.0 && sigma_overall.is_finite();
    let phi = std_normal();
    let ppm_below_normal = limits
        .lsl
        .filter(|_| fit_ok)
        .and_then(|lsl| finite(phi.cdf((lsl - mean) / sigma_overall) * 1e6));
    let ppm_above_normal = limits
        .usl
        .filter(|_| fit_ok)
        .and_then(|usl| finite(phi.sf((usl - mean) / sigma_overall) * 1e6));
    let ppm_total_normal = match (ppm_below_normal, ppm_above_normal) {
        (Some(b), Some(a)) => Some(b + a),
        (one, other) => one.or(other),
    };

    let nf = n as f64;
    let p_out = (below + above) as f64 / nf;
    Ok(Capability {
        n,
        non_finite: overall.non_finite(),
        confidence: conf,
        lsl: limits.lsl,
        usl: limits.usl,
        mean,
        sigma_overall,
        sigma_within,
        dof_within: input.within.dof(),
        skewness: overall.skewness(),
        excess_kurtosis: g2,
        min,
        max,
        q00135,
        q50,
        q99865,
        quantiles: REPORTED_QUANTILES
            .iter()
            .map(|&p| QuantileValue { p, value: q(p) })
            .collect(),
        cp: within.cp,
        cpk: within.cpk,
        cpu: within.cpu,
        cpl: within.cpl,
        pp: perf.cp,
        ppk: perf.cpk,
        ppu: perf.cpu,
        ppl: perf.cpl,
        cp_q,
        cpk_q,
        cpu_q,
        cpl_q,
        ppm_below_observed,
        ppm_above_observed,
        ppm_total_observed,
        ppm_below_normal,
        ppm_above_normal,
        ppm_total_normal,
        se_mean: sigma_overall / nf.sqrt(),
        // g2 >= -2 for every distribution; the max guards rounding.
        se_sigma: sigma_overall * ((g2 + 2.0).max(0.0) / (4.0 * nf)).sqrt(),
        se_ppm_observed: has_limit.then(|| (p_out * (1.0 - p_out) / nf).sqrt() * 1e6),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::ChaCha8Rng;
    use rand::{RngExt, SeedableRng};
    use rand_distr::StandardNormal;

    /// Merged statistics of one measure, as the engine would build them from batches.
    struct Acc {
        overall: Moments,
        within: PooledWithin,
        sketch: QuantileSketch,
        below: u64,
        above: u64,
        limits: SpecLimits,
    }

    impl Acc {
        fn from_batches(xs: &[f64], batch: usize, reference: f64, limits: SpecLimits) -> Acc {
            let mut acc = Acc {
                overall: Moments::new(),
                within: PooledWithin::new(),
                sketch: QuantileSketch::new(reference).unwrap(),
                below: 0,
                above: 0,
                limits,
            };
            for chunk in xs.chunks(batch) {
                let mut m = Moments::new();
                let mut s = QuantileSketch::new(reference).unwrap();
                for &x in chunk {
                    m.push(x);
                    s.push(x);
                    acc.below += u64::from(limits.lsl().is_some_and(|l| x < l));
                    acc.above += u64::from(limits.usl().is_some_and(|u| x > u));
                }
                acc.overall.merge(&m);
                acc.within.push_subgroup(&m);
                acc.sketch.merge(&s).unwrap();
            }
            acc
        }

        fn input(&self, confidence: f64) -> CapabilityInput<'_> {
            CapabilityInput {
                overall: &self.overall,
                within: &self.within,
                sketch: &self.sketch,
                limits: self.limits,
                below_lsl: self.below,
                above_usl: self.above,
                confidence,
            }
        }
    }

    fn normal_sample(seed: u64, n: usize, mu: f64, sigma: f64) -> Vec<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| mu + sigma * rng.sample::<f64, _>(StandardNormal))
            .collect()
    }

    /// No NaN or infinity anywhere in the report (Debug prints them as "NaN" and "inf"), and the
    /// JSON form reads back (a NaN would be written as null and refused for an f64 field).
    fn assert_all_finite(c: &Capability) {
        let text = format!("{c:?}");
        assert!(!text.contains("NaN") && !text.contains("inf"), "{text}");
        let json = serde_json::to_string(c).unwrap();
        assert!(serde_json::from_str::<Capability>(&json).is_ok(), "{json}");
    }

    fn covers(e: Option<Estimate>, truth: f64) -> bool {
        e.is_some_and(|e| e.lower <= truth && truth <= e.upper)
    }

    #[test]
    fn large_normal_sample_matches_true_indices() {
        // Nominal 0.1234 m, true mean 2 µm above, sigma 10 µm, limits ±40 µm. True values:
        // Cp = 80/60 = 1.3333, Cpu = 38/30 = 1.2667, Cpl = 42/30 = 1.4, Cpk = 1.2667.
        let (nominal, mu, sigma) = (0.1234, 0.1234 + 2e-6, 1e-5);
        let limits = SpecLimits::new(Some(nominal - 4e-5), Some(nominal + 4e-5)).unwrap();
        let xs = normal_sample(2024, 200_000, mu, sigma);
        let acc = Acc::from_batches(&xs, 1000, nominal, limits);
        let c = capability(&acc.input(0.95)).unwrap();
        assert_eq!(c.n, 200_000);
        assert_eq!(c.dof_within, 200_000 - 200);
        for (name, e, truth) in [
            ("cp", c.cp, 4.0 / 3.0),
            ("cpk", c.cpk, 38.0 / 30.0),
            ("cpu", c.cpu, 38.0 / 30.0),
            ("cpl", c.cpl, 1.4),
            ("pp", c.pp, 4.0 / 3.0),
            ("ppk", c.ppk, 38.0 / 30.0),
        ] {
            assert!(covers(e, truth), "{name}: {e:?} vs {truth}");
            // A 2e5 sample pins the index to about ±0.5 %.
            let e = e.unwrap();
            assert!((e.upper - e.lower) / e.value < 0.015, "{name} {e:?}");
        }
        // Normal-fit PPM: Φ(-4.2) + Φ(-3.8) = 1.334575e-5 + 7.234804e-5 = 85.694 ppm
        // (standard normal table, e.g. Abramowitz & Stegun 26.2). Its relative MC error here is
        // about z² · se(σ)/σ ≈ 2 %, so 10 % is a loose bound.
        let truth_ppm = (1.334575e-5 + 7.234804e-5) * 1e6;
        let est = c.ppm_total_normal.unwrap();
        assert!((est / truth_ppm - 1.0).abs() < 0.1, "{est} vs {truth_ppm}");
        assert!(
            covers(c.ppm_total_observed, truth_ppm),
            "{:?}",
            c.ppm_total_observed
        );
        // Quantiles near mu ∓ 3 sigma; the 0.135 % quantile's MC standard error is
        // sqrt(p(1 - p)/n)/φ(3) sigma ≈ 0.019 sigma (asymptotic order-statistic variance).
        assert!(
            (c.q00135 - (mu - 3.0 * sigma)).abs() < 0.08 * sigma,
            "{}",
            c.q00135
        );
        assert!(
            (c.q99865 - (mu + 3.0 * sigma)).abs() < 0.08 * sigma,
            "{}",
            c.q99865
        );
        assert!((c.q50 - mu).abs() < 0.01 * sigma);
        // For normal data the percentile indices estimate the same Cp, Cpk.
        assert!((c.cp_q.unwrap() / (4.0 / 3.0) - 1.0).abs() < 0.03);
        assert!((c.cpk_q.unwrap() / (38.0 / 30.0) - 1.0).abs() < 0.03);
        assert!((c.se_mean / (sigma / (2e5f64).sqrt()) - 1.0).abs() < 0.01);
        assert!((c.se_sigma / (sigma / (4e5f64).sqrt()) - 1.0).abs() < 0.02);
        assert_eq!(c.quantiles.len(), REPORTED_QUANTILES.len());
    }

    #[test]
    fn interval_formulas_match_tables() {
        // n = 30 in one subgroup, ν = 29: χ²(0.025, 29) = 16.047, χ²(0.975, 29) = 45.722
        // (NIST/SEMATECH e-Handbook, table 1.3.6.7.4), so the Cp interval is
        // Cp · [sqrt(16.047/29), sqrt(45.722/29)] = Cp · [0.74388, 1.25564].
        let xs = normal_sample(1, 30, 10.0, 1.0);
        let limits = SpecLimits::new(Some(6.0), Some(14.5)).unwrap();
        let acc = Acc::from_batches(&xs, 30, 10.0, limits);
        let c = capability(&acc.input(0.95)).unwrap();
        let cp = c.cp.unwrap();
        assert!((cp.value - 8.5 / (6.0 * c.sigma_within.unwrap())).abs() < 1e-12);
        assert!((cp.lower / cp.value - (16.047f64 / 29.0).sqrt()).abs() < 2e-5);
        assert!((cp.upper / cp.value - (45.722f64 / 29.0).sqrt()).abs() < 2e-5);
        assert_eq!(c.cp, c.pp); // one subgroup: within == overall
        // Bissell with z(0.975) = 1.959964 (normal table).
        let cpk = c.cpk.unwrap();
        let half = 1.959964 * (1.0 / 270.0 + cpk.value * cpk.value / 58.0).sqrt();
        assert!((cpk.upper - cpk.value - half).abs() < 1e-6);
        assert!((cpk.value - cpk.lower - half).abs() < 1e-6);

        // Large ν switches to Wilson-Hilferty; check continuity against statrs at the switch.
        let z = std_normal().inverse_cdf(0.975);
        let wh = chi2_quantile(WILSON_HILFERTY_DOF + 1.0, 0.975, z).unwrap();
        let exact = ChiSquared::new(WILSON_HILFERTY_DOF + 1.0)
            .unwrap()
            .inverse_cdf(0.975);
        assert!((wh / exact - 1.0).abs() < 1e-8, "{wh} {exact}");
    }

    #[test]
    fn cpk_interval_covers_at_nominal_rate() {
        // 400 independent studies of n = 200 (4 batches of 50) from N(0, 1) with LSL = -3,
        // USL = 4: true Cp = 7/6, Cpk = 1. The 95 % intervals must cover about 95 % of the time;
        // the binomial sd of the coverage is 1.1 %, so [0.92, 0.98] is a ±2.7 sd band.
        // The same studies check the MC standard errors: the spread of the mean and of sigma
        // across studies must match the reported se_mean and se_sigma (with g2 = 0 for a normal
        // and g2 = -1.2 for a uniform, whose sigma is much better determined).
        let limits = SpecLimits::new(Some(-3.0), Some(4.0)).unwrap();
        let reps = 400;
        let (mut cov_cpk, mut cov_cp, mut cov_ppk, mut cov_pp) = (0, 0, 0, 0);
        let mut means = Moments::new();
        let mut sigmas = Moments::new();
        let mut se_mean = 0.0;
        let mut se_sigma = 0.0;
        let mut uni_sigmas = Moments::new();
        let mut uni_se_sigma = 0.0;
        for seed in 0..reps {
            let xs = normal_sample(1000 + seed, 200, 0.0, 1.0);
            let acc = Acc::from_batches(&xs, 50, 0.0, limits);
            let c = capability(&acc.input(0.95)).unwrap();
            cov_cpk += u32::from(covers(c.cpk, 1.0));
            cov_cp += u32::from(covers(c.cp, 7.0 / 6.0));
            cov_ppk += u32::from(covers(c.ppk, 1.0));
            cov_pp += u32::from(covers(c.pp, 7.0 / 6.0));
            means.push(c.mean);
            sigmas.push(c.sigma_overall);
            se_mean += c.se_mean / reps as f64;
            se_sigma += c.se_sigma / reps as f64;

            let mut rng = ChaCha8Rng::seed_from_u64(5000 + seed);
            let us: Vec<f64> = (0..200).map(|_| rng.random::<f64>()).collect();
            let acc = Acc::from_batches(&us, 50, 0.5, SpecLimits::none());
            let c = capability(&acc.input(0.95)).unwrap();
            uni_sigmas.push(c.sigma_overall);
            uni_se_sigma += c.se_sigma / reps as f64;
        }
        let rate = |k: u32| f64::from(k) / reps as f64;
        for (name, k) in [
            ("cpk", cov_cpk),
            ("cp", cov_cp),
            ("ppk", cov_ppk),
            ("pp", cov_pp),
        ] {
            assert!(
                (0.92..=0.98).contains(&rate(k)),
                "{name} coverage {}",
                rate(k)
            );
        }
        // The sd of an sd estimate from 400 values is uncertain by about 1/sqrt(800) = 3.5 %.
        assert!((means.std_dev() / se_mean - 1.0).abs() < 0.12);
        assert!((sigmas.std_dev() / se_sigma - 1.0).abs() < 0.12);
        assert!((uni_sigmas.std_dev() / uni_se_sigma - 1.0).abs() < 0.12);
        // Uniform: se_sigma = sigma sqrt(0.8/(4n)), 63 % of the normal sqrt(2/(4n)).
        let uni_expected = (1.0f64 / 12.0).sqrt() * (0.8f64 / 800.0).sqrt();
        assert!((uni_se_sigma / uni_expected - 1.0).abs() < 0.05);
    }

    #[test]
    fn percentile_indices_for_uniform_data() {
        // U(0, 1) with limits 0 and 1: quantiles are p itself, so ISO 22514-2 gives
        // Cp = 1/(0.99865 - 0.00135) = 1.002707 and Cpk = 0.5/0.49865 = 1.002707, while the
        // normal-based Pp = 1/(6 sqrt(1/12)) = 0.57735 understates the capability.
        let mut rng = ChaCha8Rng::seed_from_u64(77);
        let xs: Vec<f64> = (0..100_000).map(|_| rng.random::<f64>()).collect();
        let limits = SpecLimits::new(Some(0.0), Some(1.0)).unwrap();
        let acc = Acc::from_batches(&xs, 10_000, 0.5, limits);
        let c = capability(&acc.input(0.95)).unwrap();
        // Quantile MC error sqrt(p(1 - p)/n) ≤ 0.0016 at the median; 0.00012 in the tails.
        assert!((c.cp_q.unwrap() - 1.002707).abs() < 2e-3, "{:?}", c.cp_q);
        assert!((c.cpk_q.unwrap() - 1.002707).abs() < 8e-3, "{:?}", c.cpk_q);
        assert!((c.pp.unwrap().value - 0.57735).abs() < 5e-3);
        assert!((c.excess_kurtosis + 1.2).abs() < 0.02);
        // Nothing lies outside [0, 1): observed PPM is 0 with upper bound 1 - 0.025^(1/n).
        let obs = c.ppm_total_observed.unwrap();
        assert_eq!((obs.value, obs.lower), (0.0, 0.0));
        assert!((obs.upper - (1.0 - 0.025f64.powf(1e-5)) * 1e6).abs() < 1e-6);
        assert_eq!(c.se_ppm_observed, Some(0.0));
    }

    #[test]
    fn observed_ppm_uses_exact_counts() {
        let xs: Vec<f64> = (0..1000).map(|i| f64::from(i) / 1000.0).collect();
        // 0.000 .. 0.009 are below 0.01 (10), 0.996 .. 0.999 are above 0.995 (4).
        let limits = SpecLimits::new(Some(0.01), Some(0.995)).unwrap();
        let acc = Acc::from_batches(&xs, 100, 0.5, limits);
        assert_eq!((acc.below, acc.above), (10, 4));
        let c = capability(&acc.input(0.9)).unwrap();
        let (lo, hi) = clopper_pearson(14, 1000, 0.9);
        let total = c.ppm_total_observed.unwrap();
        assert_eq!(total.value, 14_000.0);
        assert_eq!((total.lower, total.upper), (lo * 1e6, hi * 1e6));
        assert_eq!(c.ppm_below_observed.unwrap().value, 10_000.0);
        assert_eq!(c.ppm_above_observed.unwrap().value, 4_000.0);
        let p: f64 = 0.014;
        assert!((c.se_ppm_observed.unwrap() - (p * (1.0 - p) / 1000.0).sqrt() * 1e6).abs() < 1e-6);
    }

    #[test]
    fn one_sided_and_degenerate_cases() {
        let xs = normal_sample(3, 5000, 1.0, 0.1);
        // Only USL = 1.3: Cpk is Cpu, two-sided and lower-side indices are absent.
        let acc = Acc::from_batches(&xs, 500, 1.0, SpecLimits::new(None, Some(1.3)).unwrap());
        let c = capability(&acc.input(0.95)).unwrap();
        assert!(c.cp.is_none() && c.cpl.is_none() && c.pp.is_none() && c.cp_q.is_none());
        assert_eq!(c.cpk, c.cpu);
        assert_eq!(c.ppk, c.ppu);
        assert_eq!(c.cpk_q, c.cpu_q);
        assert!(c.ppm_below_observed.is_none() && c.ppm_below_normal.is_none());
        assert_eq!(c.ppm_total_normal, c.ppm_above_normal);
        let cpu = c.cpu.unwrap().value;
        assert!((cpu - (1.3 - c.mean) / (3.0 * c.sigma_within.unwrap())).abs() < 1e-12);

        // Only LSL.
        let acc = Acc::from_batches(&xs, 500, 1.0, SpecLimits::new(Some(0.6), None).unwrap());
        let c = capability(&acc.input(0.95)).unwrap();
        assert_eq!(c.cpk, c.cpl);
        assert!(c.cpu.is_none() && c.ppm_above_observed.is_none());

        // No limits: only the descriptive part.
        let acc = Acc::from_batches(&xs, 500, 1.0, SpecLimits::none());
        let c = capability(&acc.input(0.95)).unwrap();
        assert!(c.cp.is_none() && c.cpk.is_none() && c.ppk.is_none() && c.cpk_q.is_none());
        assert!(c.ppm_total_observed.is_none() && c.se_ppm_observed.is_none());

        // Zero sigma: every index is None, nothing is NaN or infinite.
        let constant = vec![2.0; 100];
        let limits = SpecLimits::new(Some(1.0), Some(3.0)).unwrap();
        let acc = Acc::from_batches(&constant, 10, 2.0, limits);
        let c = capability(&acc.input(0.95)).unwrap();
        assert!(c.cp.is_none() && c.cpk.is_none() && c.pp.is_none() && c.ppk.is_none());
        assert!(c.cp_q.is_none() && c.cpk_q.is_none() && c.ppm_total_normal.is_none());
        assert_eq!((c.sigma_within, c.se_sigma, c.q50), (Some(0.0), 0.0, 2.0));
        assert_all_finite(&c);

        // A single sample: no degrees of freedom, still no NaN.
        let acc = Acc::from_batches(&[2.5], 1, 2.0, limits);
        let c = capability(&acc.input(0.95)).unwrap();
        assert!(c.sigma_within.is_none() && c.cp.is_none() && c.ppk.is_none());
        assert_all_finite(&c);
    }

    #[test]
    fn bad_input_is_rejected() {
        let xs = normal_sample(4, 100, 0.0, 1.0);
        let limits = SpecLimits::new(Some(-2.0), Some(2.0)).unwrap();
        let acc = Acc::from_batches(&xs, 10, 0.0, limits);
        for conf in [0.0, 1.0, f64::NAN, 1.5] {
            assert!(matches!(
                capability(&acc.input(conf)),
                Err(StatsError::Confidence(_))
            ));
        }
        let mut bad = acc.input(0.95);
        bad.below_lsl = 101;
        assert!(matches!(
            capability(&bad),
            Err(StatsError::OutOfSpecCounts { .. })
        ));
        let mut bad = acc.input(0.95);
        bad.limits = SpecLimits::new(None, Some(2.0)).unwrap();
        bad.below_lsl = 1;
        assert!(matches!(
            capability(&bad),
            Err(StatsError::CountWithoutLimit { name: "LSL", .. })
        ));
        let other = QuantileSketch::new(0.0).unwrap();
        let mut bad = acc.input(0.95);
        bad.sketch = &other;
        assert!(matches!(
            capability(&bad),
            Err(StatsError::CountMismatch { .. })
        ));
        let empty = Moments::new();
        let mut bad = acc.input(0.95);
        bad.overall = &empty;
        assert!(matches!(capability(&bad), Err(StatsError::NoSamples)));

        assert!(matches!(
            SpecLimits::new(Some(2.0), Some(1.0)),
            Err(StatsError::LimitOrder { .. })
        ));
        assert!(SpecLimits::new(Some(f64::NAN), None).is_err());
        assert!(serde_json::from_str::<SpecLimits>(r#"{"lsl":3.0,"usl":1.0}"#).is_err());
        let ok: SpecLimits = serde_json::from_str(r#"{"lsl":null,"usl":1.0}"#).unwrap();
        assert_eq!(ok, SpecLimits::new(None, Some(1.0)).unwrap());
    }
}
