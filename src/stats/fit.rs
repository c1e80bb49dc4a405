//! Distributions fitted to measured values, and the Anderson-Darling goodness of fit.
//!
//! Normal: the sample mean and standard deviation (n - 1). Lognormal above a threshold t: the
//! mean and standard deviation (n - 1) of ln(x - t). Weibull above t: maximum likelihood (the
//! shape k from its profile equation by Newton steps, then lambda = mean((x - t)^k)^(1/k)).
//! The Anderson-Darling statistic A^2 = -n - (1/n) sum (2i - 1) [ln F(x_i) + ln(1 - F(x_(n+1-i)))]
//! of the fitted CDF; for the normal, the p-value of the modified statistic
//! A* = A^2 (1 + 0.75/n + 2.25/n^2) (D'Agostino and Stephens, Goodness-of-Fit Techniques,
//! 1986, table 4.9).

use statrs::distribution::{ContinuousCDF, Normal};

/// A fitted family.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Family {
    /// Normal (mean, sigma).
    Normal,
    /// Lognormal above a threshold (sigma of the log, exp(mu), threshold).
    Lognormal,
    /// Weibull above a threshold (k, lambda, threshold).
    Weibull,
}

impl Family {
    /// The file spelling.
    pub fn name(self) -> &'static str {
        match self {
            Family::Normal => "normal",
            Family::Lognormal => "lognormal",
            Family::Weibull => "weibull",
        }
    }
}

/// A fit: the family, its parameters (normal [mean, sigma, -]; lognormal [sigma of the log,
/// exp(mu), threshold]; Weibull [k, lambda, threshold]) and its Anderson-Darling statistic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fit {
    /// Family.
    pub family: Family,
    /// Parameters, in the data's units (the shapes dimensionless).
    pub params: [f64; 3],
    /// Anderson-Darling A^2 of the fitted CDF against the data.
    pub anderson_darling: f64,
}

/// Why a fit is impossible.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    /// Too few values.
    #[error("a fit needs at least 3 values, got {0}")]
    TooFew(usize),
    /// Every value equal.
    #[error("every value is the same ({0}): the data has no spread to fit")]
    NoSpread(f64),
    /// A value at or below the threshold of a lognormal or Weibull.
    #[error(
        "value {value} is at or below the threshold {threshold} a {family} starts at: give a \
         lower `threshold`, or fit normal"
    )]
    BelowThreshold {
        /// The family.
        family: &'static str,
        /// The value.
        value: f64,
        /// The threshold.
        threshold: f64,
    },
}

/// Sample mean and standard deviation (n - 1).
pub fn mean_sd(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let v = x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1.0);
    (m, v.sqrt())
}

fn check(x: &[f64]) -> Result<(), FitError> {
    if x.len() < 3 {
        return Err(FitError::TooFew(x.len()));
    }
    if x.iter().all(|v| *v == x[0]) {
        return Err(FitError::NoSpread(x[0]));
    }
    Ok(())
}

fn above(x: &[f64], t: f64, family: &'static str) -> Result<(), FitError> {
    match x.iter().find(|v| **v <= t) {
        Some(v) => Err(FitError::BelowThreshold {
            family,
            value: *v,
            threshold: t,
        }),
        None => Ok(()),
    }
}

/// The CDF of a family with parameters `p` at `x`.
pub fn cdf(family: Family, p: [f64; 3], x: f64) -> f64 {
    let n = Normal::standard();
    match family {
        Family::Normal => n.cdf((x - p[0]) / p[1]),
        Family::Lognormal => {
            if x <= p[2] {
                0.0
            } else {
                n.cdf(((x - p[2]) / p[1]).ln() / p[0])
            }
        }
        Family::Weibull => {
            if x <= p[2] {
                0.0
            } else {
                -(-((x - p[2]) / p[1]).powf(p[0])).exp_m1()
            }
        }
    }
}

/// Anderson-Darling A^2 of the values against a CDF.
pub fn anderson_darling(x: &[f64], f: impl Fn(f64) -> f64) -> f64 {
    let mut s: Vec<f64> = x.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    let tiny = 1e-300;
    let fs: Vec<f64> = s.iter().map(|&v| f(v).clamp(tiny, 1.0 - 1e-16)).collect();
    let mut sum = 0.0;
    for i in 0..n {
        let w = (2 * i + 1) as f64;
        sum += w * (fs[i].ln() + (1.0 - fs[n - 1 - i]).ln());
    }
    -(n as f64) - sum / n as f64
}

/// The p-value of the Anderson-Darling normality test (mean and sigma estimated from the data).
pub fn normal_p_value(a2: f64, n: usize) -> f64 {
    let n = n as f64;
    let a = a2 * (1.0 + 0.75 / n + 2.25 / (n * n));
    let p = if a >= 0.6 {
        (1.2937 - 5.709 * a + 0.0186 * a * a).exp()
    } else if a >= 0.34 {
        (0.9177 - 4.279 * a - 1.38 * a * a).exp()
    } else if a >= 0.2 {
        1.0 - (-8.318 + 42.796 * a - 59.938 * a * a).exp()
    } else {
        1.0 - (-13.436 + 101.14 * a - 223.73 * a * a).exp()
    };
    p.clamp(0.0, 1.0)
}

fn with_ad(family: Family, params: [f64; 3], x: &[f64]) -> Fit {
    Fit {
        family,
        params,
        anderson_darling: anderson_darling(x, |v| cdf(family, params, v)),
    }
}

/// Fit a normal.
pub fn fit_normal(x: &[f64]) -> Result<Fit, FitError> {
    check(x)?;
    let (m, s) = mean_sd(x);
    Ok(with_ad(Family::Normal, [m, s, 0.0], x))
}

/// Fit a lognormal above the threshold `t`.
pub fn fit_lognormal(x: &[f64], t: f64) -> Result<Fit, FitError> {
    check(x)?;
    above(x, t, "lognormal")?;
    let logs: Vec<f64> = x.iter().map(|v| (v - t).ln()).collect();
    let (mu, s) = mean_sd(&logs);
    Ok(with_ad(Family::Lognormal, [s, mu.exp(), t], x))
}

/// Fit a Weibull above the threshold `t` (maximum likelihood).
pub fn fit_weibull(x: &[f64], t: f64) -> Result<Fit, FitError> {
    check(x)?;
    above(x, t, "weibull")?;
    let y: Vec<f64> = x.iter().map(|v| v - t).collect();
    // Work in units of the largest y, so y^k stays in range.
    let ymax = y.iter().copied().fold(0.0, f64::max);
    let z: Vec<f64> = y.iter().map(|v| v / ymax).collect();
    let lz: Vec<f64> = z.iter().map(|v| v.ln()).collect();
    let n = z.len() as f64;
    let mean_lz = lz.iter().sum::<f64>() / n;
    // g(k) = 1/k + mean(ln z) - sum z^k ln z / sum z^k = 0, decreasing in k.
    let g = |k: f64| {
        let (mut a, mut b, mut c) = (0.0, 0.0, 0.0);
        for (zi, li) in z.iter().zip(&lz) {
            let p = zi.powf(k);
            a += p;
            b += p * li;
            c += p * li * li;
        }
        let val = 1.0 / k + mean_lz - b / a;
        let der = -1.0 / (k * k) - (c * a - b * b) / (a * a);
        (val, der)
    };
    // Start from the moment estimate k ~ 1.2 / CV, then Newton, kept positive by halving.
    let (m, s) = mean_sd(&z);
    let mut k = (1.2 * m / s).clamp(0.05, 50.0);
    for _ in 0..100 {
        let (val, der) = g(k);
        let mut next = k - val / der;
        if next.is_nan() || next <= 0.0 || !next.is_finite() {
            next = 0.5 * k;
        }
        if (next - k).abs() <= 1e-12 * k {
            k = next;
            break;
        }
        k = next;
    }
    let lambda = ymax * (z.iter().map(|v| v.powf(k)).sum::<f64>() / n).powf(1.0 / k);
    Ok(with_ad(Family::Weibull, [k, lambda, t], x))
}

/// Fit every family that applies (lognormal and Weibull only when every value is above `t`)
/// and return them, the smallest Anderson-Darling statistic first.
pub fn fit_best(x: &[f64], t: f64) -> Result<Vec<Fit>, FitError> {
    let mut fits = vec![fit_normal(x)?];
    fits.extend(fit_lognormal(x, t).ok());
    fits.extend(fit_weibull(x, t).ok());
    fits.sort_by(|a, b| a.anderson_darling.total_cmp(&b.anderson_darling));
    Ok(fits)
}

/// Capability of measured values alone (individual values, in file order).
///
/// sigma_within is the moving-range estimate MR-bar / d2 (d2 = 1.128 for ranges of two
/// consecutive values), sigma_overall the sample standard deviation (n - 1). Cp and Pp carry
/// the chi-square interval on n - 1 degrees of freedom, Cpk and Ppk Bissell's normal
/// approximation `k +/- z sqrt(1 / (9 n) + k^2 / (2 (n - 1)))`. The percentile indices (ISO
/// 22514-2) take the 0.135 %, 50 % and 99.865 % points of the best-fitting family (the
/// smallest Anderson-Darling statistic of normal, lognormal and Weibull above a threshold just
/// below the smallest value), since a handful of parts has no empirical 0.135 % point.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ValuesCapability {
    /// Number of values.
    pub n: usize,
    /// Sample mean.
    pub mean: f64,
    /// Sample standard deviation (n - 1).
    pub sigma_overall: f64,
    /// Moving-range sigma MR-bar / 1.128.
    pub sigma_within: f64,
    /// Smallest and largest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// Lower and upper specification limits.
    pub lsl: Option<f64>,
    /// Upper specification limit.
    pub usl: Option<f64>,
    /// Confidence level of the intervals.
    pub confidence: f64,
    /// Cp with its interval.
    pub cp: Option<crate::stats::Estimate>,
    /// Cpk with its interval.
    pub cpk: Option<crate::stats::Estimate>,
    /// Pp with its interval.
    pub pp: Option<crate::stats::Estimate>,
    /// Ppk with its interval.
    pub ppk: Option<crate::stats::Estimate>,
    /// Observed parts per million outside the limits, with the Clopper-Pearson interval.
    pub ppm_observed: Option<crate::stats::Estimate>,
    /// Parts per million outside the limits by the normal fit.
    pub ppm_normal: Option<f64>,
    /// Parts per million outside the limits by the best fit.
    pub ppm_best_fit: Option<f64>,
    /// Anderson-Darling A^2 of the normal fit and its p-value.
    pub normality_a2: f64,
    /// p-value of the normality test.
    pub normality_p: f64,
    /// Every fitted family with its A^2, best first.
    pub fits: Vec<(String, f64)>,
    /// The best fit's parameters (normal [mean, sigma, -], lognormal [sigma of the log,
    /// exp(mu), threshold], Weibull [k, lambda, threshold]).
    pub best_params: [f64; 3],
    /// The best fit's 0.135 %, 50 % and 99.865 % points.
    pub percentiles: [f64; 3],
    /// Percentile index Cp (USL - LSL) / (x99.865 - x0.135).
    pub cp_percentile: Option<f64>,
    /// Percentile index Cpk min((USL - x50) / (x99.865 - x50), (x50 - LSL) / (x50 - x0.135)).
    pub cpk_percentile: Option<f64>,
}

/// The inverse CDF of a fitted family at `p`.
pub fn quantile(family: Family, p: [f64; 3], prob: f64) -> f64 {
    let z = Normal::standard().inverse_cdf(prob);
    match family {
        Family::Normal => p[0] + p[1] * z,
        Family::Lognormal => p[2] + p[1] * (p[0] * z).exp(),
        Family::Weibull => p[2] + p[1] * (-(-prob).ln_1p()).powf(1.0 / p[0]),
    }
}

/// Capability of the values `x` against the limits (at least one), at `confidence`.
pub fn values_capability(
    x: &[f64],
    lsl: Option<f64>,
    usl: Option<f64>,
    confidence: f64,
) -> Result<ValuesCapability, FitError> {
    use crate::stats::Estimate;
    use statrs::distribution::ChiSquared;
    let normal = fit_normal(x)?;
    let n = x.len();
    let nf = n as f64;
    let (mean, s) = (normal.params[0], normal.params[1]);
    let mr = x.windows(2).map(|w| (w[1] - w[0]).abs()).sum::<f64>() / (nf - 1.0);
    let within = mr / 1.128;
    let alpha = 1.0 - confidence;
    let z = Normal::standard().inverse_cdf(1.0 - alpha / 2.0);
    let chi = ChiSquared::new(nf - 1.0).expect("n >= 3");
    let (c_lo, c_hi) = (
        chi.inverse_cdf(alpha / 2.0),
        chi.inverse_cdf(1.0 - alpha / 2.0),
    );
    let dof = nf - 1.0;
    let spread = |sig: f64| -> Option<Estimate> {
        let (l, u) = (lsl?, usl?);
        let v = (u - l) / (6.0 * sig);
        Some(Estimate {
            value: v,
            lower: v * (c_lo / dof).sqrt(),
            upper: v * (c_hi / dof).sqrt(),
        })
    };
    let centred = |sig: f64| -> Option<Estimate> {
        let k = [
            usl.map(|u| (u - mean) / (3.0 * sig)),
            lsl.map(|l| (mean - l) / (3.0 * sig)),
        ]
        .into_iter()
        .flatten()
        .fold(f64::INFINITY, f64::min);
        if !k.is_finite() {
            return None;
        }
        let half = z * (1.0 / (9.0 * nf) + k * k / (2.0 * dof)).sqrt();
        Some(Estimate {
            value: k,
            lower: k - half,
            upper: k + half,
        })
    };
    let outside = x
        .iter()
        .filter(|v| lsl.is_some_and(|l| **v < l) || usl.is_some_and(|u| **v > u))
        .count() as u64;
    let ppm_observed = (lsl.is_some() || usl.is_some()).then(|| {
        let (lo, hi) = crate::stats::clopper_pearson(outside, n as u64, confidence);
        Estimate {
            value: outside as f64 / nf * 1e6,
            lower: lo * 1e6,
            upper: hi * 1e6,
        }
    });
    let min = x.iter().copied().fold(f64::INFINITY, f64::min);
    let max = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    // A threshold just below the smallest value: 10 % of the range under it.
    let t = min - 0.1 * (max - min);
    let fits = fit_best(x, t)?;
    let best = fits[0];
    let out_of = |f: Family, p: [f64; 3]| {
        (lsl.map(|l| cdf(f, p, l)).unwrap_or(0.0) + usl.map(|u| 1.0 - cdf(f, p, u)).unwrap_or(0.0))
            * 1e6
    };
    let q = [0.001_35, 0.5, 0.998_65].map(|pr| quantile(best.family, best.params, pr));
    let cp_percentile = match (lsl, usl) {
        (Some(l), Some(u)) => Some((u - l) / (q[2] - q[0])),
        _ => None,
    };
    let cpk_percentile = [
        usl.map(|u| (u - q[1]) / (q[2] - q[1])),
        lsl.map(|l| (q[1] - l) / (q[1] - q[0])),
    ]
    .into_iter()
    .flatten()
    .reduce(f64::min);
    Ok(ValuesCapability {
        n,
        mean,
        sigma_overall: s,
        sigma_within: within,
        min,
        max,
        lsl,
        usl,
        confidence,
        cp: spread(within),
        cpk: centred(within),
        pp: spread(s),
        ppk: centred(s),
        ppm_observed,
        ppm_normal: (lsl.is_some() || usl.is_some()).then(|| out_of(Family::Normal, normal.params)),
        ppm_best_fit: (lsl.is_some() || usl.is_some()).then(|| out_of(best.family, best.params)),
        normality_a2: normal.anderson_darling,
        normality_p: normal_p_value(normal.anderson_darling, n),
        fits: fits
            .iter()
            .map(|f| (f.family.name().to_string(), f.anderson_darling))
            .collect(),
        best_params: best.params,
        percentiles: q,
        cp_percentile,
        cpk_percentile,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::ChaCha8Rng;
    use rand::{RngExt, SeedableRng};
    use rand_distr::{Distribution, StandardNormal};

    fn normals(n: usize, seed: u64) -> Vec<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n).map(|_| StandardNormal.sample(&mut rng)).collect()
    }

    #[test]
    fn each_family_recovers_known_parameters() {
        let n = 20_000;
        // Normal mean 0.02, sigma 0.05: the mean's error is 0.05 / sqrt(n) = 0.00035.
        let x: Vec<f64> = normals(n, 1).iter().map(|z| 0.02 + 0.05 * z).collect();
        let f = fit_normal(&x).unwrap();
        assert!((f.params[0] - 0.02).abs() < 0.0015, "{f:?}");
        assert!((f.params[1] / 0.05 - 1.0).abs() < 0.02, "{f:?}");
        // Lognormal above -0.1: sigma of the log 0.4, exp(mu) 0.08.
        let x: Vec<f64> = normals(n, 2)
            .iter()
            .map(|z| -0.1 + 0.08 * (0.4 * z).exp())
            .collect();
        let f = fit_lognormal(&x, -0.1).unwrap();
        assert!((f.params[0] / 0.4 - 1.0).abs() < 0.02, "{f:?}");
        assert!((f.params[1] / 0.08 - 1.0).abs() < 0.02, "{f:?}");
        // Weibull above -0.1, k 1.8, lambda 0.12, by inversion of uniforms.
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let x: Vec<f64> = (0..n)
            .map(|_| {
                let u: f64 = rng.random();
                -0.1 + 0.12 * (-(1.0 - u).ln()).powf(1.0 / 1.8)
            })
            .collect();
        let f = fit_weibull(&x, -0.1).unwrap();
        // The MLE of k has a standard error 0.78 k / sqrt(n) = 0.0099.
        assert!((f.params[0] - 1.8).abs() < 0.05, "{f:?}");
        assert!((f.params[1] / 0.12 - 1.0).abs() < 0.02, "{f:?}");
        // The best fit of Weibull data is the Weibull.
        assert_eq!(fit_best(&x, -0.1).unwrap()[0].family, Family::Weibull);
    }

    #[test]
    fn anderson_darling_has_its_known_null_distribution() {
        // With the CDF fully known, A^2 has mean 1 (its asymptotic distribution's mean, and
        // close to it from n = 5 on); 2000 samples of n = 50 give the mean within 0.05.
        let n = Normal::standard();
        let reps = 2000;
        let mean: f64 = (0..reps)
            .map(|r| anderson_darling(&normals(50, 100 + r), |v| n.cdf(v)))
            .sum::<f64>()
            / reps as f64;
        assert!((mean - 1.0).abs() < 0.05, "{mean}");
        // With mean and sigma estimated, the modified statistic exceeds 0.752 with
        // probability 0.05: the p-value is below 0.05 in about 5% of normal samples
        // (binomial error sqrt(.05 .95 / 2000) = 0.005).
        let rejected = (0..reps)
            .filter(|r| {
                let x = normals(30, 5000 + r);
                let f = fit_normal(&x).unwrap();
                normal_p_value(f.anderson_darling, 30) < 0.05
            })
            .count() as f64
            / reps as f64;
        assert!((rejected - 0.05).abs() < 0.02, "{rejected}");
        // At the critical value itself the p-value is 0.05 (table 4.9).
        let a2 = 0.752 / (1.0 + 0.75 / 30.0 + 2.25 / 900.0);
        assert!((normal_p_value(a2, 30) - 0.05).abs() < 0.003);
    }

    #[test]
    fn capability_of_values_matches_a_hand_calculation() {
        // x = 1, 3, 2, 4, 5 against 0 .. 6: mean 3, s = sqrt(10/4) = 1.581139, moving ranges
        // 2, 1, 2, 1 -> MR-bar 1.5, sigma_within 1.5 / 1.128 = 1.329787.
        let x = [1.0, 3.0, 2.0, 4.0, 5.0];
        let c = values_capability(&x, Some(0.0), Some(6.0), 0.95).unwrap();
        assert!((c.sigma_overall - 2.5f64.sqrt()).abs() < 1e-15);
        assert!((c.sigma_within - 1.5 / 1.128).abs() < 1e-15);
        let pp = 6.0 / (6.0 * 2.5f64.sqrt());
        assert!((c.pp.unwrap().value - pp).abs() < 1e-12);
        assert!(
            (c.ppk.unwrap().value - pp).abs() < 1e-12,
            "centred: Ppk = Pp"
        );
        assert!((c.cp.unwrap().value - 6.0 / (6.0 * 1.5 / 1.128)).abs() < 1e-12);
        // Chi-square interval on 4 dof at 95 %: chi2(0.025) = 0.484419, chi2(0.975) = 11.1433.
        let pp_e = c.pp.unwrap();
        assert!((pp_e.lower - pp * (0.484_419f64 / 4.0).sqrt()).abs() < 1e-5);
        assert!((pp_e.upper - pp * (11.143_3f64 / 4.0).sqrt()).abs() < 1e-5);
        assert_eq!(c.ppm_observed.unwrap().value, 0.0);
        // No value outside, so the Clopper-Pearson upper bound is 1 - 0.025^(1/5) = 0.52182.
        assert!((c.ppm_observed.unwrap().upper / 1e6 - (1.0 - 0.025f64.powf(0.2))).abs() < 1e-6);
        // Normal-fit PPM: 2 Phi(-3 / 1.581139) = 2 Phi(-1.897367) = 0.057780.
        assert!((c.ppm_normal.unwrap() / 1e6 - 0.057_780).abs() < 1e-5);
        // A normal best fit makes the percentile indices the normal ones.
        let q = [0.001_35, 0.5, 0.998_65].map(|p| quantile(Family::Normal, [3.0, 2.0, 0.0], p));
        assert!((q[2] - q[0] - 6.0 * 2.0).abs() < 1e-3);
    }

    #[test]
    fn impossible_fits_are_refused() {
        assert_eq!(fit_normal(&[1.0, 2.0]), Err(FitError::TooFew(2)));
        assert_eq!(fit_normal(&[1.0; 5]), Err(FitError::NoSpread(1.0)));
        assert!(matches!(
            fit_lognormal(&[0.0, 1.0, 2.0], 0.0),
            Err(FitError::BelowThreshold { .. })
        ));
    }
}
