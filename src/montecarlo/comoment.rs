//! Streaming co-moment of two variables, mergeable with Pébay's pairwise formula.
//!
//! The jam study asks which inputs drive the jams: the correlation of every output with the
//! event indicator (point-biserial correlation). Each batch forms its co-moment, and batches and
//! groups are merged in a fixed order like the univariate [`Moments`].
//!
//! Reference: P. Pébay, "Formulas for robust, one-pass parallel computation of covariances and
//! arbitrary-order statistical moments", Sandia report SAND2008-6212 (2008), eq. 3.12 (pairwise
//! update of the co-moment C = Σ(x - x̄)(y - ȳ)).

use serde::{Deserialize, Serialize};

use crate::stats::Moments;

/// Count, means, second moments and co-moment of finite pairs (x, y).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CoMoment {
    /// Number of pairs.
    n: u64,
    /// Mean of x.
    mean_x: f64,
    /// Mean of y.
    mean_y: f64,
    /// Σ(x - x̄)².
    m2_x: f64,
    /// Σ(y - ȳ)².
    m2_y: f64,
    /// Σ(x - x̄)(y - ȳ).
    c_xy: f64,
}

impl CoMoment {
    /// An empty accumulator.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one pair (Welford-style update); a pair with a non-finite member is ignored.
    pub fn push(&mut self, x: f64, y: f64) {
        if !(x.is_finite() && y.is_finite()) {
            return;
        }
        self.n += 1;
        let n = self.n as f64;
        let dx = x - self.mean_x;
        let dy = y - self.mean_y;
        self.mean_x += dx / n;
        self.mean_y += dy / n;
        self.m2_x += dx * (x - self.mean_x);
        self.m2_y += dy * (y - self.mean_y);
        self.c_xy += dx * (y - self.mean_y);
    }

    /// The co-moment of the samples in `m` paired with the constant y = `y`, with x measured
    /// from `shift` (a class of a binary indicator: all its pairs share one y).
    pub fn of_class(m: &Moments, y: f64, shift: f64) -> Self {
        if m.count() == 0 {
            return Self::new();
        }
        Self {
            n: m.count(),
            mean_x: m.mean() - shift,
            mean_y: y,
            m2_x: m.m2(),
            m2_y: 0.0,
            c_xy: 0.0,
        }
    }

    /// Merges `other` into `self` (Pébay 2008, eq. 3.12). Floating point: merge in a fixed order
    /// for reproducible bits.
    pub fn merge(&mut self, other: &CoMoment) {
        if other.n == 0 {
            return;
        }
        if self.n == 0 {
            *self = other.clone();
            return;
        }
        let na = self.n as f64;
        let nb = other.n as f64;
        let n = na + nb;
        let dx = other.mean_x - self.mean_x;
        let dy = other.mean_y - self.mean_y;
        let w = na * nb / n;
        self.mean_x += dx * nb / n;
        self.mean_y += dy * nb / n;
        self.m2_x += other.m2_x + dx * dx * w;
        self.m2_y += other.m2_y + dy * dy * w;
        self.c_xy += other.c_xy + dx * dy * w;
        self.n += other.n;
    }

    /// Number of pairs.
    pub fn count(&self) -> u64 {
        self.n
    }

    /// Mean of x (relative to the shift it was built with).
    pub fn mean_x(&self) -> f64 {
        self.mean_x
    }

    /// Mean of y.
    pub fn mean_y(&self) -> f64 {
        self.mean_y
    }

    /// Unbiased covariance C / (n - 1); 0 for n < 2.
    pub fn covariance(&self) -> f64 {
        if self.n < 2 {
            0.0
        } else {
            self.c_xy / (self.n - 1) as f64
        }
    }

    /// Pearson correlation C / sqrt(M2x · M2y), clamped to [-1, 1]; `None` when either
    /// variable is constant (or n < 2).
    pub fn correlation(&self) -> Option<f64> {
        let d = (self.m2_x * self.m2_y).sqrt();
        (self.n >= 2 && d > 0.0 && d.is_finite()).then(|| (self.c_xy / d).clamp(-1.0, 1.0))
    }

    /// True when every field is finite and the sums of squares are not negative.
    pub(crate) fn is_valid(&self) -> bool {
        [self.mean_x, self.mean_y, self.m2_x, self.m2_y, self.c_xy]
            .iter()
            .all(|v| v.is_finite())
            && self.m2_x >= 0.0
            && self.m2_y >= 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::ChaCha8Rng;
    use rand::{RngExt, SeedableRng};
    use rand_distr::StandardNormal;

    /// Two-pass covariance and correlation: the textbook definitions, independent of the
    /// streaming update.
    fn two_pass(xs: &[(f64, f64)]) -> (f64, f64) {
        let n = xs.len() as f64;
        let mx = xs.iter().map(|p| p.0).sum::<f64>() / n;
        let my = xs.iter().map(|p| p.1).sum::<f64>() / n;
        let sxy: f64 = xs.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
        let sxx: f64 = xs.iter().map(|p| (p.0 - mx).powi(2)).sum();
        let syy: f64 = xs.iter().map(|p| (p.1 - my).powi(2)).sum();
        (sxy / (n - 1.0), sxy / (sxx * syy).sqrt())
    }

    #[test]
    fn push_and_merge_match_two_pass() {
        // Correlated pairs y = 0.6 x + 0.8 e: true correlation 0.6.
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let pairs: Vec<(f64, f64)> = (0..5000)
            .map(|_| {
                let x: f64 = rng.sample(StandardNormal);
                let e: f64 = rng.sample(StandardNormal);
                (3.0 + x, 0.6 * x + 0.8 * e)
            })
            .collect();
        let (cov, corr) = two_pass(&pairs);
        let mut whole = CoMoment::new();
        pairs.iter().for_each(|&(x, y)| whole.push(x, y));
        whole.push(f64::NAN, 1.0);
        assert_eq!(whole.count(), 5000);
        assert!((whole.covariance() - cov).abs() < 1e-12);
        assert!((whole.correlation().unwrap() - corr).abs() < 1e-12);
        // Merging uneven chunks gives the same statistics.
        let mut merged = CoMoment::new();
        for chunk in pairs.chunks(777) {
            let mut c = CoMoment::new();
            chunk.iter().for_each(|&(x, y)| c.push(x, y));
            merged.merge(&c);
        }
        assert!((merged.covariance() - cov).abs() < 1e-12);
        assert!((merged.correlation().unwrap() - corr).abs() < 1e-12);
        assert!((merged.mean_x() - whole.mean_x()).abs() < 1e-13);
        // Sampling error of r near 0.6 with n = 5000: (1 - r²)/sqrt(n) = 0.009.
        assert!((corr - 0.6).abs() < 0.04);
    }

    #[test]
    fn binary_classes_give_the_point_biserial_covariance() {
        // Class y = 0: {1, 2, 3}; class y = 1: {5, 7}. Pooled: mean 3.6, n = 5.
        // C = Σ(x - 3.6)(y - 0.4) = n1 (mean1 - mean) = 2 · (6 - 3.6) = 4.8; cov = 1.2.
        let mut zero = Moments::new();
        [1.0, 2.0, 3.0].iter().for_each(|&x| zero.push(x));
        let mut one = Moments::new();
        [5.0, 7.0].iter().for_each(|&x| one.push(x));
        let mut c = CoMoment::of_class(&zero, 0.0, 1.0);
        c.merge(&CoMoment::of_class(&one, 1.0, 1.0));
        let pairs = [(1.0, 0.0), (2.0, 0.0), (3.0, 0.0), (5.0, 1.0), (7.0, 1.0)];
        let (cov, corr) = two_pass(&pairs);
        assert!((c.covariance() - 1.2).abs() < 1e-15 && (cov - 1.2).abs() < 1e-15);
        assert!((c.correlation().unwrap() - corr).abs() < 1e-15);
        assert!((c.mean_x() - 2.6).abs() < 1e-15);
        assert!((c.mean_y() - 0.4).abs() < 1e-15);
        // A constant indicator has no correlation.
        assert_eq!(CoMoment::of_class(&zero, 1.0, 0.0).correlation(), None);
        assert_eq!(CoMoment::new().covariance(), 0.0);
    }
}
