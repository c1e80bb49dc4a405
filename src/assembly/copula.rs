//! Correlated inputs through a Gaussian copula.
//!
//! A group of inputs with a correlation matrix `R` (of the inputs' standard normal variates)
//! is drawn as `y = L z`, `L L^t = R` (Cholesky), `z` independent standard normals, and each
//! input takes `y_i` through its own inverse CDF ([`super::Dist::from_standard_normal`]), so
//! each keeps its own distribution. For the rare-event estimators, which see the model in
//! standard normal space, the copula is the same linear map applied to their `u`. The rank
//! correlation a Gaussian copula gives between continuous marginals is
//! `(6 / pi) asin(rho / 2)` whatever the marginals.

use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;

use super::distribution::{Dist, Shape};
use super::lanerng::{LANES, LaneRng};
use super::model::Assembly;

/// A group of correlated inputs.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Correlation {
    /// The inputs, by index into [`Assembly::inputs`].
    pub inputs: Vec<usize>,
    /// Their names as the file writes them.
    pub names: Vec<String>,
    /// The correlation matrix of their standard normal variates, row-major m x m.
    pub matrix: Vec<f64>,
    /// Its lower Cholesky factor, row-major m x m.
    #[serde(skip)]
    pub(crate) chol: Vec<f64>,
}

/// Why a correlation matrix is refused, by positions in the group.
#[derive(Debug, Clone, PartialEq)]
pub enum CorrelationError {
    /// Entry (i, j) differs from (j, i).
    NotSymmetric(usize, usize),
    /// A diagonal entry other than 1.
    Diagonal(usize),
    /// An off-diagonal entry outside (-1, 1), or not finite.
    OutOfRange(usize, usize),
    /// The leading block of rows 0..=row is not positive definite; `pair` is the entry whose
    /// value, with the others, makes it so.
    NotPositiveDefinite {
        /// The pair (j, row), j < row.
        pair: (usize, usize),
    },
}

impl Correlation {
    /// A validated group: `matrix` m x m row-major, symmetric, unit diagonal, off-diagonal
    /// entries in (-1, 1), positive definite.
    pub fn new(
        inputs: Vec<usize>,
        names: Vec<String>,
        matrix: Vec<f64>,
    ) -> Result<Correlation, CorrelationError> {
        let m = inputs.len();
        assert_eq!(matrix.len(), m * m, "an m x m matrix");
        for i in 0..m {
            if matrix[i * m + i] != 1.0 {
                return Err(CorrelationError::Diagonal(i));
            }
            for j in 0..i {
                let (a, b) = (matrix[i * m + j], matrix[j * m + i]);
                if a != b {
                    return Err(CorrelationError::NotSymmetric(j, i));
                }
                if a.is_nan() || a.abs() >= 1.0 {
                    return Err(CorrelationError::OutOfRange(j, i));
                }
            }
        }
        let chol = match cholesky(&matrix, m) {
            Ok(l) => l,
            Err(row) => {
                return Err(CorrelationError::NotPositiveDefinite {
                    pair: (breaking_column(&matrix, m, row), row),
                });
            }
        };
        Ok(Correlation {
            inputs,
            names,
            matrix,
            chol,
        })
    }

    /// `y = L u` for the group's members read from a standard normal vector `u` of every
    /// input; `out(i, y_i)`.
    pub(crate) fn apply(&self, u: &[f64], mut out: impl FnMut(usize, f64)) {
        let m = self.inputs.len();
        for i in 0..m {
            let mut y = 0.0;
            for j in 0..=i {
                y += self.chol[i * m + j] * u[self.inputs[j]];
            }
            out(i, y);
        }
    }
}

/// Lower Cholesky factor of a symmetric m x m matrix, or the first row whose pivot is not
/// positive.
pub fn cholesky(a: &[f64], m: usize) -> Result<Vec<f64>, usize> {
    let mut l = vec![0.0; m * m];
    for i in 0..m {
        for j in 0..=i {
            let mut s = a[i * m + j];
            for k in 0..j {
                s -= l[i * m + k] * l[j * m + k];
            }
            if i == j {
                if s.is_nan() || s <= 1e-12 {
                    return Err(i);
                }
                l[i * m + i] = s.sqrt();
            } else {
                l[i * m + j] = s / l[j * m + j];
            }
        }
    }
    Ok(l)
}

/// The column `j < row` whose entry (j, row) breaks the positive definiteness of the leading
/// block 0..=row: the first whose setting to zero makes that block positive definite, or else
/// the largest in magnitude.
fn breaking_column(a: &[f64], m: usize, row: usize) -> usize {
    let n = row + 1;
    let block = |zero: Option<usize>| {
        let mut b = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                b[i * n + j] = a[i * m + j];
            }
        }
        if let Some(j) = zero {
            b[j * n + row] = 0.0;
            b[row * n + j] = 0.0;
        }
        b
    };
    (0..row)
        .find(|&j| cholesky(&block(Some(j)), n).is_ok())
        .unwrap_or_else(|| {
            (0..row)
                .max_by(|&x, &y| a[x * m + row].abs().total_cmp(&a[y * m + row].abs()))
                .unwrap_or(0)
        })
}

/// The rank correlation (Spearman) a Gaussian copula of correlation `rho` gives between two
/// continuous marginals: `(6 / pi) asin(rho / 2)`.
pub fn spearman_of_gaussian(rho: f64) -> f64 {
    6.0 / std::f64::consts::PI * (0.5 * rho).asin()
}

/// The correlation of the values (Pearson) a Gaussian copula of normal-score correlation
/// `rho` gives between an input of distribution `a` and one of `b`: what a linear stack's
/// variance adds for the pair, `2 rho_v (a_i s_i) (a_j s_j)`. For two normal marginals (a
/// zone's or a fitted normal, and the Rayleigh's axis) the value is a linear map of the score
/// and `rho_v = rho`; otherwise `rho_v = E[g_a(Z_a) g_b(Z_b)]` of the standardised values
/// `g(z)` (the input's inverse CDF at `Phi(z)`) over the scores' bivariate normal, by the
/// trapezoid rule on a grid of step 1/50 over +/-8 in each score, the grid's own means and
/// variances standardising `g` (a uniform against a normal gives `rho sqrt(3 / pi)`, two
/// uniforms `(6 / pi) asin(rho / 2)`). `|rho_v| <= |rho|`: a copula never adds correlation.
pub fn value_correlation(a: &Dist, b: &Dist, rho: f64) -> f64 {
    let linear = |d: &Dist| matches!(d.shape(), Shape::Normal | Shape::Rayleigh);
    if rho == 0.0 || (linear(a) && linear(b)) {
        return rho;
    }
    const N: usize = 801;
    let z: Vec<f64> = (0..N)
        .map(|k| -8.0 + 16.0 * k as f64 / (N - 1) as f64)
        .collect();
    let w: Vec<f64> = z.iter().map(|z| (-0.5 * z * z).exp()).collect();
    let sw: f64 = w.iter().sum();
    let standardised = |d: &Dist| -> Option<Vec<f64>> {
        let g: Vec<f64> = z.iter().map(|&z| d.from_standard_normal(z)).collect();
        let mean = g.iter().zip(&w).map(|(g, w)| g * w).sum::<f64>() / sw;
        let var = g
            .iter()
            .zip(&w)
            .map(|(g, w)| (g - mean) * (g - mean) * w)
            .sum::<f64>()
            / sw;
        (var > 0.0 && var.is_finite()).then(|| {
            let s = var.sqrt();
            g.iter().map(|g| (g - mean) / s).collect()
        })
    };
    // A constant input correlates with nothing.
    let (Some(ga), Some(gb)) = (standardised(a), standardised(b)) else {
        return 0.0;
    };
    let q = 2.0 * (1.0 - rho * rho);
    let (mut num, mut den) = (0.0, 0.0);
    for (x, gx) in z.iter().zip(&ga) {
        for (y, gy) in z.iter().zip(&gb) {
            let e = (-(x * x - 2.0 * rho * x * y + y * y) / q).exp();
            num += gx * gy * e;
            den += e;
        }
    }
    (num / den).clamp(-rho.abs(), rho.abs())
}

/// One correlated pair as drawn.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AchievedPair {
    /// First input.
    pub a: String,
    /// Second input.
    pub b: String,
    /// The correlation of their standard normal variates, as the file gives it.
    pub rho: f64,
    /// The rank correlation that gives between continuous marginals, (6/pi) asin(rho/2).
    pub rank_target: f64,
    /// The rank correlation (Spearman) of the drawn values.
    pub rank_achieved: f64,
    /// How many draws it is measured over.
    pub draws: usize,
}

/// Spearman rank correlation of two equally long columns (ties take their mean rank).
pub fn spearman(x: &[f64], y: &[f64]) -> f64 {
    let (rx, ry) = (ranks(x), ranks(y));
    let n = rx.len() as f64;
    let mean = (n + 1.0) / 2.0;
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in rx.iter().zip(&ry) {
        let (da, db) = (a - mean, b - mean);
        sxy += da * db;
        sxx += da * da;
        syy += db * db;
    }
    if sxx == 0.0 || syy == 0.0 {
        return 0.0;
    }
    sxy / (sxx * syy).sqrt()
}

/// 1-based ranks, ties at their mean rank.
fn ranks(x: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..x.len()).collect();
    idx.sort_by(|&a, &b| x[a].total_cmp(&x[b]));
    let mut r = vec![0.0; x.len()];
    let mut i = 0;
    while i < idx.len() {
        let mut j = i;
        while j + 1 < idx.len() && x[idx[j + 1]] == x[idx[i]] {
            j += 1;
        }
        let rank = (i + j) as f64 / 2.0 + 1.0;
        for &k in &idx[i..=j] {
            r[k] = rank;
        }
        i = j + 1;
    }
    r
}

impl Assembly {
    /// The rank correlations of every correlated pair over `draws` (a multiple of four) draws
    /// of the inputs with the Monte Carlo's four-lane sampler, from a stream seeded by `seed`.
    pub fn achieved_rank_correlations(&self, seed: u64, draws: usize) -> Vec<AchievedPair> {
        if self.correlations.is_empty() {
            return Vec::new();
        }
        let mut scratch = self.scratch();
        let mut rng = LaneRng::from_rng(&mut ChaCha8Rng::seed_from_u64(seed));
        let members: Vec<usize> = self
            .correlations
            .iter()
            .flat_map(|c| c.inputs.iter().copied())
            .collect();
        let mut cols = vec![Vec::with_capacity(draws); members.len()];
        for _ in 0..draws.div_ceil(LANES) {
            self.draw4(&mut rng, &mut scratch);
            for (col, &k) in cols.iter_mut().zip(&members) {
                col.extend_from_slice(&scratch.lane_input(k));
            }
        }
        let mut out = Vec::new();
        let mut base = 0;
        for c in &self.correlations {
            let m = c.inputs.len();
            for i in 0..m {
                for j in i + 1..m {
                    let rho = c.matrix[i * m + j];
                    if rho == 0.0 {
                        continue;
                    }
                    out.push(AchievedPair {
                        a: c.names[i].clone(),
                        b: c.names[j].clone(),
                        rho,
                        rank_target: spearman_of_gaussian(rho),
                        rank_achieved: spearman(&cols[base + i], &cols[base + j]),
                        draws: cols[base + i].len(),
                    });
                }
            }
            base += m;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_reproduces_the_matrix() {
        let a = [1.0, 0.5, 0.2, 0.5, 1.0, -0.3, 0.2, -0.3, 1.0];
        let l = cholesky(&a, 3).unwrap();
        for i in 0..3 {
            for j in 0..3 {
                let s: f64 = (0..3).map(|k| l[i * 3 + k] * l[j * 3 + k]).sum();
                assert!((s - a[i * 3 + j]).abs() < 1e-15, "{i},{j}");
            }
        }
    }

    #[test]
    fn a_matrix_that_is_not_positive_definite_names_its_pair() {
        // rho(a,b) = rho(a,c) = 0.9 forces rho(b,c) >= 2*0.81 - 1 = 0.62; -0.5 is impossible.
        let a = vec![1.0, 0.9, 0.9, 0.9, 1.0, -0.5, 0.9, -0.5, 1.0];
        let e = Correlation::new(vec![0, 1, 2], vec!["a".into(), "b".into(), "c".into()], a)
            .unwrap_err();
        // Zeroing (a, c) leaves [[1,.9,0],[.9,1,-.5],[0,-.5,1]]: det = 1 - .25 - .81 < 0, still
        // not positive definite; zeroing (b, c) leaves det = 1 - .81 - .81 < 0; so the largest
        // entry of row c is named: (a, c).
        assert_eq!(e, CorrelationError::NotPositiveDefinite { pair: (0, 2) });
        let a = vec![1.0, 0.9, 0.0, 0.9, 1.0, 0.6, 0.0, 0.6, 1.0];
        // det = 1 - 0.36 - 0.81 < 0; zeroing (b, c) makes it positive definite.
        let e = Correlation::new(vec![0, 1, 2], vec!["a".into(), "b".into(), "c".into()], a)
            .unwrap_err();
        assert_eq!(e, CorrelationError::NotPositiveDefinite { pair: (1, 2) });
        let e = Correlation::new(vec![0, 1], vec![], vec![1.0, 1.0, 1.0, 1.0]).unwrap_err();
        assert_eq!(e, CorrelationError::OutOfRange(0, 1));
        let e = Correlation::new(vec![0, 1], vec![], vec![1.0, 0.2, 0.3, 1.0]).unwrap_err();
        assert_eq!(e, CorrelationError::NotSymmetric(0, 1));
    }

    #[test]
    fn the_value_correlation_matches_its_closed_forms() {
        // A normal and a uniform: rho sqrt(3 / pi) (E[Z Phi(Z)] = 1 / (2 sqrt(pi))); two
        // uniforms: their Pearson is their Spearman, (6 / pi) asin(rho / 2); two normals: rho.
        let n = Dist::new(Shape::Normal, 3e-4, 3.0, 1e-5).unwrap();
        let u = Dist::new(Shape::Uniform, 2e-4, 3.0, 0.0).unwrap();
        let v = Dist::new(Shape::Uniform, 5.0, 3.0, -1.0).unwrap();
        for rho in [-0.9, -0.3, 0.5, 0.97] {
            let want = rho * (3.0 / std::f64::consts::PI).sqrt();
            let got = value_correlation(&n, &u, rho);
            assert!((got - want).abs() < 1e-6, "{rho}: {got} vs {want}");
            let got = value_correlation(&u, &v, rho);
            let want = spearman_of_gaussian(rho);
            assert!((got - want).abs() < 1e-5, "{rho}: {got} vs {want}");
            assert_eq!(value_correlation(&n, &n, rho), rho);
        }
        assert_eq!(value_correlation(&u, &v, 0.0), 0.0);
    }

    #[test]
    fn spearman_of_a_gaussian_copula_matches_its_closed_form() {
        // Independent check of the rank-correlation code: bivariate normal pairs of rho = 0.6
        // have Spearman (6/pi) asin(0.3) = 0.5819; the sampling error at n = 40000 is about
        // (1 - rho_s^2) / sqrt(n) = 0.0033.
        use rand_distr::{Distribution, StandardNormal};
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let n = 40_000;
        let rho: f64 = 0.6;
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for _ in 0..n {
            let a: f64 = StandardNormal.sample(&mut rng);
            let b: f64 = StandardNormal.sample(&mut rng);
            x.push(a);
            y.push((rho * a + (1.0 - rho * rho).sqrt() * b).exp());
        }
        let s = spearman(&x, &y);
        assert!((s - spearman_of_gaussian(rho)).abs() < 0.015, "{s}");
        assert!((spearman_of_gaussian(0.6) - 0.581_93).abs() < 1e-4);
        // Ties take their mean rank: [1, 2, 2, 3] against itself is 1.
        assert!((spearman(&[1.0, 2.0, 2.0, 3.0], &[1.0, 2.0, 2.0, 3.0]) - 1.0).abs() < 1e-15);
    }
}
