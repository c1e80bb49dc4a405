//! The plain condensation of one sample (paper eq. 3-6), for any layout: rotate each track in
//! its (v, w) plane, `K' = T^t K T` (eq. 3), applied as a 2 x 2 rotation on the rows and
//! columns of each turned track; scale by the sample's stiffness scale; condense out the free
//! along-track roller DOFs, `S = Kpp - Kpu Kuu^-1 Kup` (eq. 5-6), with a Cholesky factor of
//! `Kuu`, and keep the load transfer `G = Kpu Kuu^-1` from along-track roller loads to the
//! prescribed DOFs (roller normals, then actuators).
//!
//! The plain path's condensation: the reference solve (`solver.rs`, `walk.rs`) reads it for every
//! layout, and the fast 4 x 2 kernel (`fast/`), which condenses in its own arrangement, is held
//! to it by the tests.

use super::dims::{MAX_ACTUATORS, MAX_ROLLERS};
use super::sample::SampleInputs;

/// Largest number of prescribed DOFs after condensation (roller normals and actuators).
pub(crate) const MAX_P: usize = MAX_ROLLERS + MAX_ACTUATORS;
/// Largest number of attachment DOFs (`2N + M`).
const MAX_ATT: usize = 2 * MAX_ROLLERS + MAX_ACTUATORS;

/// The per-sample condensed panel of `N` rollers (and the solver's `M` actuators).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Condensed<const N: usize> {
    /// Condensed stiffness over (w1..wN, a1..aM) in its top-left corner, N/m.
    pub(crate) s: [[f64; MAX_P]; MAX_P],
    /// The load transfer `G = Kpu Kuu^-1` from along-track roller loads to the prescribed DOFs
    /// by columns (`gt[j][r] = G_rj`, zero past the prescribed DOFs), for products accumulated
    /// a column at a time; [`Condensed::g_row`] gives a row.
    pub(crate) gt: [[f64; MAX_P]; N],
}

impl<const N: usize> Condensed<N> {
    /// Row `r` of `G` (prescribed DOF `r`'s load per unit along-track roller load).
    #[inline(always)]
    pub(crate) fn g_row(&self, r: usize) -> [f64; N] {
        std::array::from_fn(|j| self.gt[j][r])
    }
}

/// Eq. 3 (rotation of each track) and eq. 5-6 (condensation), scaled, for `N` rollers and
/// `m` actuators of the attachment matrix `kg` (`2N + m` square, row-major, N/m; its
/// roller block `Kuu` positive definite, as the stiffness reader checks).
#[inline(always)]
pub(crate) fn condense<const N: usize>(kg: &[f64], m: usize, x: &SampleInputs) -> Condensed<N> {
    let d = 2 * N + m;
    let mut k = [[0.0; MAX_ATT]; MAX_ATT];
    for (r, row) in k.iter_mut().enumerate().take(d) {
        row[..d].copy_from_slice(&kg[r * d..(r + 1) * d]);
    }
    for i in 0..N {
        let th = x.misalign_rad[i];
        if th == 0.0 {
            continue;
        }
        let (s, c) = th.sin_cos();
        let (vi, wi) = (i, N + i);
        // K T: columns vi, wi.
        for row in k.iter_mut().take(d) {
            let kv = row[vi];
            let kw = row[wi];
            row[vi] = c * kv - s * kw;
            row[wi] = s * kv + c * kw;
        }
        // T^t (K T): rows vi, wi.
        let rv = k[vi];
        let rw = k[wi];
        for col in 0..d {
            k[vi][col] = c * rv[col] - s * rw[col];
            k[wi][col] = s * rv[col] + c * rw[col];
        }
    }
    let sc = x.stiffness_scale;
    let p = N + m;
    // Cholesky of Kuu (N x N), positive definite by validation.
    let mut l = [[0.0; N]; N];
    for i in 0..N {
        for j in 0..=i {
            let mut sum = k[i][j];
            for q in 0..j {
                sum -= l[i][q] * l[j][q];
            }
            if i == j {
                l[i][i] = sum.max(f64::MIN_POSITIVE).sqrt();
            } else {
                l[i][j] = sum / l[j][j];
            }
        }
    }
    // X = Kuu^-1 Kup (N x P), column by column.
    let mut xm = [[0.0; MAX_P]; N];
    for c in 0..p {
        let mut y = [0.0; N];
        for i in 0..N {
            let mut sum = k[i][N + c];
            for q in 0..i {
                sum -= l[i][q] * y[q];
            }
            y[i] = sum / l[i][i];
        }
        for i in (0..N).rev() {
            let mut sum = y[i];
            for q in (i + 1)..N {
                sum -= l[q][i] * xm[q][c];
            }
            xm[i][c] = sum / l[i][i];
        }
    }
    let mut s = [[0.0; MAX_P]; MAX_P];
    for r in 0..p {
        for c in 0..p {
            let mut sum = k[N + r][N + c];
            for q in 0..N {
                sum -= k[N + r][q] * xm[q][c];
            }
            s[r][c] = sum * sc;
        }
    }
    // G = Kpu Kuu^-1 = X^t (Kuu symmetric), so X's rows are G's columns; independent of the
    // stiffness scale.
    Condensed { s, gt: xm }
}
