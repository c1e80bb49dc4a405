//! Dense symmetric positive definite solves in plain loops: the same IEEE operations in the
//! same order on every machine (no BLAS, no fused multiply-add), so a regenerated punch file
//! matches the shipped one digit for digit.

/// The Cholesky factor `L` (lower, row-major) of a symmetric positive definite matrix.
#[derive(Debug, Clone)]
pub struct Cholesky {
    n: usize,
    l: Vec<f64>,
}

/// A pivot that is not positive: the matrix is singular (or indefinite) at `index`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NotPositive {
    /// The row whose pivot failed.
    pub index: usize,
    /// The pivot relative to that row's diagonal.
    pub ratio: f64,
}

/// Pivots below this fraction of their diagonal count as zero (singular).
pub const PIVOT_TOLERANCE: f64 = 1e-10;

impl Cholesky {
    /// Factor `a` (its lower triangle is read).
    pub fn new(a: &[Vec<f64>]) -> Result<Cholesky, NotPositive> {
        let n = a.len();
        let mut l = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..=i {
                let mut s = a[i][j];
                for k in 0..j {
                    s -= l[i * n + k] * l[j * n + k];
                }
                if i == j {
                    let ratio = s / a[i][i];
                    if ratio.is_nan() || ratio <= PIVOT_TOLERANCE {
                        return Err(NotPositive { index: i, ratio });
                    }
                    l[i * n + i] = s.sqrt();
                } else {
                    l[i * n + j] = s / l[j * n + j];
                }
            }
        }
        Ok(Cholesky { n, l })
    }

    /// Solve `A x = b`.
    pub fn solve(&self, b: &[f64]) -> Vec<f64> {
        let n = self.n;
        let mut y = b.to_vec();
        for i in 0..n {
            let mut s = y[i];
            for k in 0..i {
                s -= self.l[i * n + k] * y[k];
            }
            y[i] = s / self.l[i * n + i];
        }
        for i in (0..n).rev() {
            let mut s = y[i];
            for k in i + 1..n {
                s -= self.l[k * n + i] * y[k];
            }
            y[i] = s / self.l[i * n + i];
        }
        y
    }
}
