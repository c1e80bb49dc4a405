//! The report of a complete run: capability of every output, event probability and which
//! outputs drive the events.
//!
//! Totals are folded from the per-group entries in group order (the fixed merge tree). For an
//! event output, each output also gets its mean over event samples and its point-biserial
//! correlation with the event indicator, each with a Monte Carlo standard error.
//!
//! References:
//! - Standard error of a sample correlation from the mixed central moments μ_ab = E[u^a w^b]
//!   (delta method): M. G. Kendall, A. Stuart, The Advanced Theory of Statistics vol. 1,
//!   4th ed. (1977), eq. 10.17: var(r) ≈ (ρ²/n) [μ22/μ11² + (μ40/μ20² + μ04/μ02² +
//!   2 μ22/(μ20 μ02))/4 - (μ31/(μ11 μ20) + μ13/(μ11 μ02))], here multiplied out so that
//!   ρ = 0 needs no division by μ11.
//! - Clopper-Pearson interval of the event probability: see `crate::stats::clopper_pearson`.

use serde::{Deserialize, Serialize};

use super::partial::{fold_comoments, fold_moments, fold_within};
use super::{McError, Partial};
use crate::stats::{Capability, CapabilityInput, Estimate, Moments, capability, clopper_pearson};

/// Report of a complete run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// flapstack version that produced the samples.
    pub version: String,
    /// Seed of the run.
    pub seed: u64,
    /// Number of samples.
    pub samples: u64,
    /// Samples per batch (one within-subgroup each).
    pub batch_size: u32,
    /// Batches per group.
    pub group_batches: u32,
    /// Two-sided confidence level of every interval.
    pub confidence: f64,
    /// One entry per model output, in model order.
    pub outputs: Vec<OutputSummary>,
    /// Event statistics, when the run has an event output.
    pub event: Option<EventSummary>,
}

/// Report of one output.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OutputSummary {
    /// Output name.
    pub name: String,
    /// Nominal value, in the output's unit.
    pub reference: f64,
    /// Capability indices, PPM, quantiles and Monte Carlo standard errors of mean and sigma.
    pub capability: Capability,
    /// Finite samples strictly below LSL (exact count).
    pub below_lsl: u64,
    /// Finite samples strictly above USL (exact count).
    pub above_usl: u64,
    /// How this output relates to the event, when the run has an event output.
    pub event: Option<EventRelation>,
}

/// Probability of the event.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EventSummary {
    /// Index of the event output.
    pub output: usize,
    /// Name of the event output.
    pub name: String,
    /// Samples with a known indicator (0 or 1).
    pub trials: u64,
    /// Samples with indicator 1.
    pub events: u64,
    /// Samples whose indicator was NaN (excluded from `trials`).
    pub unknown: u64,
    /// Event probability events / trials with its Clopper-Pearson interval; `None` without
    /// trials.
    pub probability: Option<Estimate>,
    /// Monte Carlo standard error sqrt(p(1 - p)/trials) of the probability; `None` without
    /// trials.
    pub se_probability: Option<f64>,
    /// With samples of unknown indicator: the event fraction over all samples with them counted
    /// as not events and as events, `[events / n, (events + unknown) / n]` for
    /// `n = trials + unknown` (the range the excluded samples could move the probability
    /// over); absent when every indicator is known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bounds_with_unknown: Option<[f64; 2]>,
}

/// An output's statistics conditional on the event.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EventRelation {
    /// Event samples with a finite value of this output.
    pub event_samples: u64,
    /// Mean over all finite samples, in the output's unit.
    pub mean_all: f64,
    /// Mean over event samples, in the output's unit; `None` without event samples.
    pub mean_event: Option<f64>,
    /// Monte Carlo standard error s_event / sqrt(n_event) of `mean_event`; `None` below two
    /// event samples.
    pub se_mean_event: Option<f64>,
    /// Point-biserial correlation with the event indicator (Pearson correlation over samples
    /// with a finite value and a known indicator); `None` when either is constant.
    pub correlation: Option<f64>,
    /// Monte Carlo standard error of `correlation` (delta method, Kendall & Stuart eq. 10.17);
    /// `None` when the correlation is.
    pub se_correlation: Option<f64>,
}

/// Asymptotic standard error of the correlation of x with a binary indicator y.
///
/// `all`: moments of x over all samples; `event`: moments of x over samples with y = 1;
/// `p`: fraction of samples with y = 1; `n`: pairs. The mixed central moments follow from
/// E[u^a w^b] = p e_a q^b + (A_a - p e_a)(-p)^b with u = x - mean, w = y - p, q = 1 - p,
/// A_a = E[u^a] and e_a = E[u^a | y = 1].
pub(crate) fn correlation_se(all: &Moments, event: &Moments, p: f64, n: u64) -> Option<f64> {
    let q = 1.0 - p;
    if all.count() < 2 || n < 2 || !(p > 0.0 && q > 0.0) {
        return None;
    }
    let central = |m: &Moments| {
        let c2 = m.m2() / m.count() as f64;
        (
            c2,
            m.skewness() * c2.powf(1.5),
            (m.excess_kurtosis() + 3.0) * c2 * c2,
        )
    };
    let (a2, a3, a4) = central(all);
    if a2 <= 0.0 {
        return None;
    }
    let (c2, c3, c4) = if event.count() > 0 {
        central(event)
    } else {
        (0.0, 0.0, 0.0)
    };
    let d = event.mean() - all.mean();
    // Moments of u about the overall mean, within the event class.
    let e = [
        1.0,
        d,
        c2 + d * d,
        c3 + 3.0 * d * c2 + d.powi(3),
        c4 + 4.0 * d * c3 + 6.0 * d * d * c2 + d.powi(4),
    ];
    let big_a = [1.0, 0.0, a2, a3, a4];
    let mu = |a: usize, b: i32| p * e[a] * q.powi(b) + (big_a[a] - p * e[a]) * (-p).powi(b);
    let (m20, m02, m11) = (a2, p * q, mu(1, 1));
    let (m22, m31, m13, m40, m04) = (mu(2, 2), mu(3, 1), mu(1, 3), a4, mu(0, 4));
    let s = m20 * m02;
    let var = (m22 / s
        + m11 * m11 / (4.0 * s) * (m40 / (m20 * m20) + m04 / (m02 * m02) + 2.0 * m22 / s)
        - m11 * (m31 / m20 + m13 / m02) / s)
        / n as f64;
    // A quadratic form of a covariance: never negative but by rounding (r = ±1 gives 0).
    var.is_finite().then(|| var.max(0.0).sqrt())
}

/// Summarizes a complete run at two-sided `confidence` (e.g. 0.95).
///
/// Errors when the partial is inconsistent or does not cover every sample (naming the missing
/// samples and, when known, shards), the confidence is not in (0, 1), or an output has no
/// finite sample.
pub fn summarize(p: &Partial, confidence: f64) -> Result<RunSummary, McError> {
    let layout = p.check()?;
    if !(confidence > 0.0 && confidence < 1.0) {
        return Err(McError::Confidence(confidence));
    }
    if p.first_group > 0 {
        return Err(layout.missing(0..p.first_group, p.shard_count));
    }
    if p.end_group < layout.groups {
        return Err(layout.missing(p.end_group..layout.groups, p.shard_count));
    }
    let mut outputs = Vec::with_capacity(p.stats.len());
    for (spec, s) in p.outputs.iter().zip(&p.stats) {
        let overall = fold_moments(&s.groups);
        let within = fold_within(&s.within);
        let cap = capability(&CapabilityInput {
            overall: &overall,
            within: &within,
            sketch: &s.sketch,
            limits: spec.limits,
            below_lsl: s.below_lsl,
            above_usl: s.above_usl,
            confidence,
        })
        .map_err(|source| McError::Output {
            name: spec.name.clone(),
            source,
        })?;
        let event = p.events.map(|_| {
            let ev = fold_moments(&s.event_groups);
            let co = fold_comoments(&s.event_comoments);
            let n1 = ev.count();
            let correlation = co.correlation();
            EventRelation {
                event_samples: n1,
                mean_all: overall.mean(),
                mean_event: (n1 > 0).then(|| ev.mean()),
                se_mean_event: (n1 > 1).then(|| ev.std_dev() / (n1 as f64).sqrt()),
                correlation,
                se_correlation: correlation
                    .and_then(|_| correlation_se(&overall, &ev, co.mean_y(), co.count())),
            }
        });
        outputs.push(OutputSummary {
            name: spec.name.clone(),
            reference: spec.reference,
            capability: cap,
            below_lsl: s.below_lsl,
            above_usl: s.above_usl,
            event,
        });
    }
    let event = p.settings.event_output.zip(p.events).map(|(output, c)| {
        let (probability, se) = if c.trials > 0 {
            let ph = c.events as f64 / c.trials as f64;
            let (lower, upper) = clopper_pearson(c.events, c.trials, confidence);
            (
                Some(Estimate {
                    value: ph,
                    lower,
                    upper,
                }),
                Some((ph * (1.0 - ph) / c.trials as f64).sqrt()),
            )
        } else {
            (None, None)
        };
        EventSummary {
            output,
            name: p.outputs[output].name.clone(),
            trials: c.trials,
            events: c.events,
            unknown: c.unknown,
            probability,
            se_probability: se,
            bounds_with_unknown: (c.unknown > 0).then(|| {
                let n = (c.trials + c.unknown) as f64;
                [c.events as f64 / n, (c.events + c.unknown) as f64 / n]
            }),
        }
    });
    Ok(RunSummary {
        version: p.version.clone(),
        seed: p.settings.seed,
        samples: p.settings.samples,
        batch_size: p.settings.batch_size,
        group_batches: p.settings.group_batches,
        confidence,
        outputs,
        event,
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use rand::rngs::ChaCha8Rng;
    use rand::{RngExt, SeedableRng};
    use rand_distr::StandardNormal;

    /// Reference: Kendall & Stuart (1977) eq. 10.17 as printed, from the mixed central moments
    /// `mu(a, b)` of n pairs.
    pub(crate) fn kendall_stuart_variance(mu: &dyn Fn(i32, i32) -> f64, n: f64) -> f64 {
        let rho2 = mu(1, 1).powi(2) / (mu(2, 0) * mu(0, 2));
        rho2 / n
            * (mu(2, 2) / mu(1, 1).powi(2)
                + (mu(4, 0) / mu(2, 0).powi(2)
                    + mu(0, 4) / mu(0, 2).powi(2)
                    + 2.0 * mu(2, 2) / (mu(2, 0) * mu(0, 2)))
                    / 4.0
                - (mu(3, 1) / (mu(1, 1) * mu(2, 0)) + mu(1, 3) / (mu(1, 1) * mu(0, 2))))
    }

    #[test]
    fn reference_formula_gives_the_bivariate_normal_closed_form() {
        // Bivariate normal moments: μ20 = μ02 = 1, μ11 = ρ, μ22 = 1 + 2ρ², μ40 = μ04 = 3,
        // μ31 = μ13 = 3ρ; then var(r) = (1 - ρ²)²/n (Kendall & Stuart eq. 16.33).
        let r = 0.6;
        let mu = |a: i32, b: i32| match (a, b) {
            (2, 0) | (0, 2) => 1.0,
            (1, 1) => r,
            (2, 2) => 1.0 + 2.0 * r * r,
            (4, 0) | (0, 4) => 3.0,
            (3, 1) | (1, 3) => 3.0 * r,
            _ => unreachable!(),
        };
        let v = kendall_stuart_variance(&mu, 100.0);
        assert!((v - (1.0 - r * r).powi(2) / 100.0).abs() < 1e-15);
    }

    #[test]
    fn correlation_se_matches_two_pass_mixed_moments() {
        // x = z + 1.5 y with y ~ Bernoulli(0.3), z ~ N(0, 1): a skewed mixture. The se from the
        // class moments must equal the reference formula fed with two-pass mixed moments.
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let n = 20_000;
        let pairs: Vec<(f64, f64)> = (0..n)
            .map(|_| {
                let y = f64::from(u8::from(rng.random::<f64>() < 0.3));
                (rng.sample::<f64, _>(StandardNormal) + 1.5 * y, y)
            })
            .collect();
        let (mut all, mut event) = (Moments::new(), Moments::new());
        for &(x, y) in &pairs {
            all.push(x);
            if y == 1.0 {
                event.push(x);
            }
        }
        let nf = n as f64;
        let mx = pairs.iter().map(|p| p.0).sum::<f64>() / nf;
        let my = pairs.iter().map(|p| p.1).sum::<f64>() / nf;
        let mu = |a: i32, b: i32| {
            pairs
                .iter()
                .map(|p| (p.0 - mx).powi(a) * (p.1 - my).powi(b))
                .sum::<f64>()
                / nf
        };
        let reference = kendall_stuart_variance(&mu, nf).sqrt();
        let se = correlation_se(&all, &event, my, n).unwrap();
        assert!((se / reference - 1.0).abs() < 1e-9, "{se} vs {reference}");
    }

    #[test]
    fn correlation_se_is_none_when_undefined() {
        let mut all = Moments::new();
        [1.0, 2.0, 3.0].iter().for_each(|&x| all.push(x));
        assert_eq!(correlation_se(&all, &Moments::new(), 0.0, 3), None);
        assert_eq!(correlation_se(&all, &all, 1.0, 3), None);
        let mut constant = Moments::new();
        [2.0, 2.0].iter().for_each(|&x| constant.push(x));
        assert_eq!(correlation_se(&constant, &constant, 0.5, 2), None);
    }
}
