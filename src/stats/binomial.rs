//! Exact (Clopper-Pearson) confidence interval of a binomial proportion.
//!
//! Observed out-of-specification fractions and jam probabilities are counts of rare events
//! among many Monte Carlo samples; the normal approximation fails exactly there (zero or a few
//! events), so every observed fraction is reported with this interval instead.
//!
//! Reference: C. J. Clopper, E. S. Pearson, "The use of confidence or fiducial limits
//! illustrated in the case of the binomial", Biometrika 26 (1934) 404-413; in Beta form, e.g.
//! L. D. Brown, T. T. Cai, A. DasGupta, Statistical Science 16 (2001) 101-133, section 4.2.1.

use statrs::distribution::{Beta, Continuous, ContinuousCDF};

/// Two-sided Clopper-Pearson interval (lower, upper) for the success probability after
/// `successes` in `trials`, at `confidence` (e.g. 0.95).
///
/// lower = Beta⁻¹(α/2; k, n-k+1), upper = Beta⁻¹(1-α/2; k+1, n-k) with α = 1 - confidence;
/// k = 0 gives exactly lower = 0, upper = 1 - (α/2)^(1/n), and k = n gives lower = (α/2)^(1/n),
/// upper = 1. Arguments that carry no information or are invalid (trials = 0, successes >
/// trials, confidence not strictly between 0 and 1) give the interval (0, 1), which claims
/// nothing.
pub fn clopper_pearson(successes: u64, trials: u64, confidence: f64) -> (f64, f64) {
    if trials == 0 || successes > trials || !(confidence > 0.0 && confidence < 1.0) {
        return (0.0, 1.0);
    }
    if 2 * successes > trials {
        // Mirror onto the failures so that the roots sought lie near 0, where f64 resolves
        // rare-event probabilities finely.
        let (lo, hi) = clopper_pearson(trials - successes, trials, confidence);
        return (1.0 - hi, 1.0 - lo);
    }
    let half_alpha = (1.0 - confidence) / 2.0;
    let (k, n) = (successes as f64, trials as f64);
    let lower = if successes == 0 {
        0.0
    } else if successes == trials {
        half_alpha.powf(1.0 / n)
    } else {
        // P(X >= k | p) = α/2  <=>  I_p(k, n-k+1) = α/2.
        beta_solve(k, n - k + 1.0, half_alpha, Tail::Lower)
    };
    let upper = if successes == trials {
        1.0
    } else if successes == 0 {
        // 1 - (α/2)^(1/n), written to keep precision for large n.
        -(half_alpha.ln() / n).exp_m1()
    } else {
        // P(X <= k | p) = α/2  <=>  1 - I_p(k+1, n-k) = α/2.
        beta_solve(k + 1.0, n - k, half_alpha, Tail::Upper)
    };
    (lower, upper)
}

/// Which tail probability of the Beta distribution is prescribed.
#[derive(Clone, Copy)]
enum Tail {
    /// cdf(x) = target.
    Lower,
    /// sf(x) = target.
    Upper,
}

/// The x in (0, 1) where the Beta(a, b) tail `tail` equals `target` (a, b > 0 and target in
/// (0, 1/2] guaranteed by the caller).
///
/// statrs' `Beta::inverse_cdf` is not used: for rare events it is off by 0.4 % in probability
/// (k = 3 in n = 1e6) or does not return at all (k = 5 in n = 1e8). The root is found instead by
/// Newton steps on the regularized incomplete beta function from the mean a/(a+b), safeguarded
/// by a bracket and falling back to bisection (geometric when the bracket spans decades), to a
/// relative accuracy of 1e-14.
fn beta_solve(a: f64, b: f64, target: f64, tail: Tail) -> f64 {
    let Ok(beta) = Beta::new(a, b) else {
        // Unreachable: the caller passes positive finite shapes.
        return match tail {
            Tail::Lower => 0.0,
            Tail::Upper => 1.0,
        };
    };
    // Residual increasing in x for both tails.
    let residual = |x: f64| match tail {
        Tail::Lower => beta.cdf(x) - target,
        Tail::Upper => target - beta.sf(x),
    };
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    let mut x = a / (a + b);
    for _ in 0..200 {
        let r = residual(x);
        if r == 0.0 {
            return x;
        }
        if r < 0.0 {
            lo = x;
        } else {
            hi = x;
        }
        let newton = x - r / beta.pdf(x);
        let next = if newton.is_finite() && newton > lo && newton < hi {
            newton
        } else if lo > 0.0 && hi / lo > 4.0 {
            (lo * hi).sqrt()
        } else {
            0.5 * (lo + hi)
        };
        if (next - x).abs() <= 1e-14 * x || hi - lo <= 1e-14 * lo {
            return next;
        }
        x = next;
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Binomial P(X <= k) by the pmf recurrence pmf(i+1) = pmf(i) (n-i)/(i+1) p/(1-p) from
    /// pmf(0) = (1-p)^n: independent of the incomplete beta function, accurate for small k.
    fn binomial_cdf(k: u64, n: u64, p: f64) -> f64 {
        let nf = n as f64;
        let mut pmf = (nf * (-p).ln_1p()).exp();
        let mut sum = pmf;
        for i in 0..k {
            let i = i as f64;
            pmf *= (nf - i) / (i + 1.0) * p / (1.0 - p);
            sum += pmf;
        }
        sum
    }

    #[test]
    fn known_values() {
        // k = 0, n = 10: upper = 1 - 0.025^(1/10) = 0.308497 (closed form).
        let (lo, hi) = clopper_pearson(0, 10, 0.95);
        assert_eq!(lo, 0.0);
        assert!((hi - (1.0 - 0.025f64.powf(0.1))).abs() < 1e-15);
        assert!((hi - 0.3085).abs() < 5e-5);
        // k = 5, n = 10: (0.1871, 0.8129), e.g. Brown, Cai & DasGupta (2001), and symmetric.
        let (lo, hi) = clopper_pearson(5, 10, 0.95);
        assert!((lo - 0.187086).abs() < 1e-6, "{lo}");
        assert!((hi - 0.812914).abs() < 1e-6, "{hi}");
        assert!((lo + hi - 1.0).abs() < 1e-12);
        // k = n mirrors k = 0.
        let (lo, hi) = clopper_pearson(10, 10, 0.95);
        assert!((lo - 0.025f64.powf(0.1)).abs() < 1e-15);
        assert_eq!(hi, 1.0);
    }

    #[test]
    fn bounds_solve_the_defining_tail_equations() {
        // By definition P(X >= k | p_lo) = α/2 and P(X <= k | p_hi) = α/2 (Clopper & Pearson
        // 1934); checked with a direct binomial sum, including rare events in n = 1e6 and 1e8.
        for (k, n, conf) in [
            (1u64, 20u64, 0.95),
            (3, 1_000_000, 0.95),
            (17, 400, 0.99),
            (250, 500, 0.9),
            (5, 100_000_000, 0.95),
        ] {
            let a2 = (1.0 - conf) / 2.0;
            let (lo, hi) = clopper_pearson(k, n, conf);
            let upper_tail_at_lo = 1.0 - binomial_cdf(k - 1, n, lo);
            let lower_tail_at_hi = binomial_cdf(k, n, hi);
            assert!(
                (upper_tail_at_lo - a2).abs() < 1e-8 * a2.max(1.0) + 1e-9,
                "{k}/{n} lo"
            );
            assert!((lower_tail_at_hi - a2).abs() < 1e-9, "{k}/{n} hi");
            let phat = k as f64 / n as f64;
            assert!(lo < phat && phat < hi);
        }
        // More successes than failures: the interval mirrors that of the failures.
        let (lo, hi) = clopper_pearson(999_990, 1_000_000, 0.95);
        let (flo, fhi) = clopper_pearson(10, 1_000_000, 0.95);
        assert_eq!((lo, hi), (1.0 - fhi, 1.0 - flo));
    }

    #[test]
    fn large_n_zero_events_is_rule_of_three() {
        // With no event in n trials, the 95 % two-sided upper bound is -ln(0.025)/n ≈ 3.689/n
        // for large n (the "rule of three" uses the one-sided 0.05 instead).
        let n = 100_000_000u64;
        let (lo, hi) = clopper_pearson(0, n, 0.95);
        assert_eq!(lo, 0.0);
        assert!((hi * n as f64 - (-0.025f64.ln())).abs() < 1e-6);
    }

    #[test]
    fn invalid_input_claims_nothing() {
        assert_eq!(clopper_pearson(0, 0, 0.95), (0.0, 1.0));
        assert_eq!(clopper_pearson(5, 4, 0.95), (0.0, 1.0));
        assert_eq!(clopper_pearson(1, 4, 1.0), (0.0, 1.0));
        assert_eq!(clopper_pearson(1, 4, f64::NAN), (0.0, 1.0));
    }
}
