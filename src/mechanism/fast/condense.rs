//! The per-sample condensation of the fast kernel (paper eq. 3-6) for the rigid and power
//! laws: the same maths as the plain condensation (`mechanism/condense.rs`), arranged for the
//! paper's 4 x 2 layout and for speed.
//!
//! `K' = T^t K T` is applied as two passes of elementwise 4-wide operations (in each row the
//! tracks' along-track and normal columns form the blocks `[0..4]` and `[4..8]`, and the row
//! pass mixes whole rows), computing only the entries the condensation reads; `Kuu = L L^t` is
//! factored by a hand-unrolled 4 x 4 Cholesky with reciprocal pivots;
//! with `Y = L^-1 Kup`, the condensed stiffness is `S = Kpp - Y^t Y` (symmetric by construction)
//! and the load transfer `X = Kuu^-1 Kup = L^-t Y`, all as operations on 6-wide rows, which the
//! compiler vectorises. Small track angles use the fdlibm sine and cosine kernels directly
//! (no argument reduction is needed below pi/4); larger ones use the standard library.

use super::N_DOF;
use super::N_ROLLERS;
use crate::mechanism::sample::SampleInputs;

/// The condensed panel of one sample of the paper's layout (4 rollers, 2 actuators): the fast
/// kernel's form of the plain condensation ([`crate::mechanism::condense::Condensed`]), which
/// the tests hold it to.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Condensed4x2 {
    /// Condensed stiffness over (w1..w4, a1, a2), scaled by the sample's stiffness scale, N/m.
    pub s: [[f64; 6]; 6],
    /// `X = Kuu^-1 Kup`: row `j` is column `j` of the load transfer `G = Kpu Kuu^-1` from an
    /// along-track load at roller `j` to the prescribed DOFs (w1..w4, a1, a2); independent of
    /// the stiffness scale.
    pub gt: [[f64; 6]; N_ROLLERS],
    /// `cos(theta_j)`, `sin(theta_j)` of each track's misalignment (1 and 0 exactly when
    /// aligned): the loads on the panel are resolved into the turned tracks' frames with them.
    pub cs: [f64; N_ROLLERS],
    pub sn: [f64; N_ROLLERS],
}

/// `(sin x, cos x)`: the fdlibm kernels for `|x| <= pi/4` (error below one unit in the last
/// place; shared with the assembly's lane kernel), the standard library beyond.
#[inline]
pub(crate) fn sin_cos(x: f64) -> (f64, f64) {
    if x.abs() > std::f64::consts::FRAC_PI_4 || x.is_nan() {
        return x.sin_cos();
    }
    let (s, c) = crate::assembly::lanes::sin_cos_kernel(crate::assembly::lanes::L([x]));
    (s.0[0], c.0[0])
}

/// Cholesky factor `L` of a symmetric positive definite 4 x 4 matrix (the first four columns
/// of its rows, lower triangle read): the entries below the diagonal and the reciprocal pivots.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Chol4 {
    pub l10: f64,
    pub l20: f64,
    pub l30: f64,
    pub l21: f64,
    pub l31: f64,
    pub l32: f64,
    pub inv: [f64; 4],
}

impl Chol4 {
    /// `None` unless every pivot is positive and finite.
    #[inline(always)]
    pub(crate) fn factor<const C: usize>(ku: &[[f64; C]; 4]) -> Option<Chol4> {
        let l00 = ku[0][0].sqrt();
        let i0 = 1.0 / l00;
        let l10 = ku[1][0] * i0;
        let l20 = ku[2][0] * i0;
        let l30 = ku[3][0] * i0;
        let d1 = ku[1][1] - l10 * l10;
        let l11 = d1.sqrt();
        let i1 = 1.0 / l11;
        let l21 = (ku[2][1] - l20 * l10) * i1;
        let l31 = (ku[3][1] - l30 * l10) * i1;
        let d2 = ku[2][2] - l20 * l20 - l21 * l21;
        let l22 = d2.sqrt();
        let i2 = 1.0 / l22;
        let l32 = (ku[3][2] - l30 * l20 - l31 * l21) * i2;
        let d3 = ku[3][3] - l30 * l30 - l31 * l31 - l32 * l32;
        let i3 = 1.0 / d3.sqrt();
        let ok = (ku[0][0] > 0.0)
            & (d1 > 0.0)
            & (d2 > 0.0)
            & (d3 > 0.0)
            & (i0 + i1 + i2 + i3).is_finite();
        ok.then_some(Chol4 {
            l10,
            l20,
            l30,
            l21,
            l31,
            l32,
            inv: [i0, i1, i2, i3],
        })
    }
}

/// Rotate each track (eq. 3), scale and condense (eq. 5-6). `k` must be symmetric. `None` if
/// the rotated `Kuu` is not positive definite (or not finite).
#[inline(always)]
pub(crate) fn condense(k: &[[f64; N_DOF]; N_DOF], x: &SampleInputs) -> Option<Condensed4x2> {
    const R: usize = N_ROLLERS;
    // (cos, sin) per track; an aligned track is the identity exactly.
    let mut cs = [1.0; R];
    let mut sn = [0.0; R];
    for i in 0..R {
        if x.misalign_rad[i] != 0.0 {
            (sn[i], cs[i]) = sin_cos(x.misalign_rad[i]);
        }
    }
    // M = K T: in every row, the track's (v, w) columns mix as blocks [0..4] and [4..8].
    let mut m = [[0.0; N_DOF]; N_DOF];
    for (mr, kr) in m.iter_mut().zip(k) {
        for i in 0..R {
            let (a, b) = (kr[i], kr[R + i]);
            mr[i] = cs[i] * a - sn[i] * b;
            mr[R + i] = sn[i] * a + cs[i] * b;
        }
        mr[2 * R] = kr[2 * R];
        mr[2 * R + 1] = kr[2 * R + 1];
    }
    // K' = T^t M, row by row: the rows of the roller DOFs (all columns: Kuu and Kup), the rows
    // of the prescribed DOFs (their columns: Kpp).
    let mut ku = [[0.0; N_DOF]; R];
    let mut kp = [[0.0; 6]; 6];
    for i in 0..R {
        let (mv, mw) = (&m[i], &m[R + i]);
        for c in 0..N_DOF {
            ku[i][c] = cs[i] * mv[c] - sn[i] * mw[c];
        }
        for c in 0..6 {
            kp[i][c] = sn[i] * mv[R + c] + cs[i] * mw[R + c];
        }
    }
    kp[4].copy_from_slice(&m[2 * R][R..]);
    kp[5].copy_from_slice(&m[2 * R + 1][R..]);
    let Chol4 {
        l10,
        l20,
        l30,
        l21,
        l31,
        l32,
        inv: [i0, i1, i2, i3],
    } = Chol4::factor(&ku)?;
    // Y = L^-1 Kup on 6-wide rows; then S = Kpp - Y^t Y (lower triangle, mirrored: exactly
    // symmetric) and X = L^-t Y.
    let up = |r: usize| -> [f64; 6] { std::array::from_fn(|c| ku[r][R + c]) };
    let (u0, u1, u2, u3) = (up(0), up(1), up(2), up(3));
    let y0: [f64; 6] = std::array::from_fn(|c| u0[c] * i0);
    let y1: [f64; 6] = std::array::from_fn(|c| (u1[c] - l10 * y0[c]) * i1);
    let y2: [f64; 6] = std::array::from_fn(|c| (u2[c] - (l20 * y0[c] + l21 * y1[c])) * i2);
    let y3: [f64; 6] =
        std::array::from_fn(|c| (u3[c] - (l30 * y0[c] + l31 * y1[c] + l32 * y2[c])) * i3);
    let sc = x.stiffness_scale;
    // Whole rows (they vectorise; a triangle does not), then the lower triangle mirrored.
    let mut s = [[0.0; 6]; 6];
    for r in 0..6 {
        let (a0, a1, a2, a3) = (y0[r], y1[r], y2[r], y3[r]);
        for c in 0..6 {
            let yy = a0 * y0[c] + a1 * y1[c] + a2 * y2[c] + a3 * y3[c];
            s[r][c] = (kp[r][c] - yy) * sc;
        }
    }
    for r in 0..6 {
        for c in r + 1..6 {
            s[r][c] = s[c][r];
        }
    }
    let x3: [f64; 6] = std::array::from_fn(|c| y3[c] * i3);
    let x2: [f64; 6] = std::array::from_fn(|c| (y2[c] - l32 * x3[c]) * i2);
    let x1: [f64; 6] = std::array::from_fn(|c| (y1[c] - (l21 * x2[c] + l31 * x3[c])) * i1);
    let x0: [f64; 6] =
        std::array::from_fn(|c| (y0[c] - (l10 * x1[c] + l20 * x2[c] + l30 * x3[c])) * i0);
    Some(Condensed4x2 {
        s,
        gt: [x0, x1, x2, x3],
        cs,
        sn,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernel_sin_cos_is_within_two_ulp_of_the_standard_library() {
        // The fdlibm kernels are accurate to below 1 ulp (k_sin.c, k_cos.c error bounds); the
        // standard library (glibc) is correctly rounded in practice: allow 2 ulp between them.
        let ulp = |a: f64, b: f64| (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs();
        let n = 20_000;
        for k in 0..=n {
            let x = std::f64::consts::FRAC_PI_4 * (2.0 * k as f64 / n as f64 - 1.0);
            let (s, c) = sin_cos(x);
            assert!(ulp(s, x.sin()) <= 2, "sin {x}: {s} vs {}", x.sin());
            assert!(ulp(c, x.cos()) <= 2, "cos {x}: {c} vs {}", x.cos());
        }
        for x in [1e-300, -1e-20, 1e-9, 0.0, 1.0, -1.5, 3.0] {
            let (s, c) = sin_cos(x);
            assert!(ulp(s, x.sin()) <= 2 && ulp(c, x.cos()) <= 2, "{x}");
        }
    }
}
