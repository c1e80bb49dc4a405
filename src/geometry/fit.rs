//! Best fit of a rigid transform over N point pairs (Kabsch / Horn), optionally weighted.
//!
//! Used when a part is placed by measuring N points and aligning them with their nominal
//! positions (a laser-tracker "best fit" in the assembly jig), and for measures that compare a
//! deviated feature set with its design. With weighted centroids p0, q0 and the covariance
//! `H = sum w (p - p0)(q - q0)^T`, the optimal rotation is found one of two ways:
//!
//! - Fast path (Horn 1987, J. Opt. Soc. Am. A 4 629): the rotation quaternion is the eigenvector
//!   of the largest eigenvalue of the symmetric 4x4 matrix `N(H)`. Writing
//!   `N = [[a, b^T], [b, M]]` and the quaternion as `(1, v)`, the eigen-equation reduces to
//!   `v = (lambda I - M)^-1 b` with `lambda` the root of the secular function
//!   `f(lambda) = lambda - a - b^T (lambda I - M)^-1 b`. Newton on f from `lambda = a` (the
//!   identity rotation) is monotone (f is increasing and concave above the spectrum of M) and
//!   converges in 2-3 evaluations (one 3x3 LDL^T solve each) when the pose is near the
//!   identity, which is the tolerance-study case. If `aI - M` is positive definite, the root lies above every
//!   eigenvalue of M, so by Cauchy interlacing it is the largest eigenvalue of N.
//! - Fallback (Kabsch 1976, Acta Cryst. A32 922; Umeyama 1991, IEEE PAMI 13 376): the SVD
//!   `H = U S V^T` gives `R = V diag(1, 1, det(V U^T)) U^T` (the last sign prevents a
//!   reflection). It is used whenever the fast path cannot certify its answer: `aI - M` not
//!   positive definite (rotations far from the identity, e.g. near 180 deg), no convergence of
//!   the secular residual to 1e-14 of `|N|` within a few steps, or an eigenvalue gap below 1e-9
//!   of `|N|`. The SVD also makes every collinearity decision (a certified gap implies a
//!   singular-value ratio far above [`MIN_SPREAD_RATIO`]), so both paths have one contract.
//!   Note that nalgebra's 3x3 SVD works on `H^T H`, so its rotation loses accuracy like
//!   `eps (s0 / s1)^2` on thin point sets; the fast path does not (see the tests).
//!
//! Then `t = q0 - R p0`. Everything is fixed-size: sums over the slices, 3x3 solves and the 3x3
//! SVD on the stack, no allocation.
//!
//! Points on one line (a panel on rollers along one spanwise line, or on two rollers) leave the
//! rotation about that line undetermined; [`best_fit_line`] fits the other five degrees of
//! freedom and keeps that rotation at zero (the smallest rotation aligning the line). The
//! assembly reader chooses it once, from the nominal points.

use nalgebra::{Matrix3, Vector3};

use super::{GeometryError, Pose};

/// Smallest accepted ratio of the second to the first singular value of H: below it the point
/// sets are (numerically) collinear and the rotation about their line is undetermined.
pub const MIN_SPREAD_RATIO: f64 = 1e-12;

/// Evaluations of the secular function before the fast path gives up (2-3 suffice near the
/// identity).
pub(crate) const FAST_MAX_STEPS: usize = 8;

/// Secular residual |f(lambda)| (the residual of `N q = lambda q` for `q = (1, v)`) accepted by
/// the fast path, relative to the Frobenius norm of N.
pub(crate) const FAST_RESIDUAL: f64 = 1e-14;

/// Smallest certified gap between the largest eigenvalue of N and the rest, relative to the
/// Frobenius norm of N, for the fast path; below it the SVD decides. It also implies a
/// singular-value ratio of H of at least 5e-10 (the gap is 2 (s1 +- s2) <= 4 s1 and
/// `|N|_F >= 2 s0`), far above [`MIN_SPREAD_RATIO`].
pub(crate) const FAST_MIN_GAP: f64 = 1e-9;

/// The pose X minimising `sum w_i |X p_i - q_i|^2` over rigid transforms (points in m).
///
/// `weights` (default all 1) must be finite and >= 0, with at least 3 positive. `Err` on length
/// mismatch, fewer than 3 weighted points, or (near-)collinear points.
pub fn best_fit(
    from: &[Vector3<f64>],
    to: &[Vector3<f64>],
    weights: Option<&[f64]>,
) -> Result<Pose, GeometryError> {
    let Centred { h, p0, q0 } = centred_covariance(from, to, weights)?;
    let r = match horn_rotation(&h) {
        Some(r) => r,
        None => kabsch_rotation(&h)?,
    };
    Ok(Pose::from_matrix_unchecked(r, q0 - r * p0))
}

/// The pose X minimising `sum w_i |X p_i - q_i|^2` when the `from` points lie on one line (m),
/// with the rotation about that line, which the points cannot determine, fixed at zero.
///
/// With u the unit direction of the `from` points' best-fit line (the eigenvector of the
/// largest eigenvalue of their weighted scatter matrix) and `H = sum w (p - p0)(q - q0)^T`, the
/// best direction of the targets is `v = H^T u / |H^T u|` (it maximises
/// `sum w (R (p - p0)) . (q - q0) = (R u) . H^T u` for points on the line). Of the rotations with
/// `R u = v` (any of them followed by a turn about v), this is the smallest: about `u x v` by
/// the angle between them, `R = I + [k]x + [k]x^2 / (1 + u . v)` with `k = u x v`; its rotation
/// vector is perpendicular to u, so the turn about the line stays at the nominal (zero). Then
/// `t = q0 - R p0`. The other five degrees of freedom are the least-squares ones: points on the
/// line land on their targets exactly when the targets are a rigid image of them.
///
/// `weights` as for [`best_fit`], with at least 2 positive. `Err` on length mismatch, fewer than
/// 2 weighted points, coincident points or targets, or targets that reverse the line's direction
/// (`u . v` within 1e-12 of -1: no smallest rotation).
pub fn best_fit_line(
    from: &[Vector3<f64>],
    to: &[Vector3<f64>],
    weights: Option<&[f64]>,
) -> Result<Pose, GeometryError> {
    let Centred { h, p0, q0 } = centred_covariance_min(from, to, weights, 2)?;
    let weight = |i: usize| weights.map_or(1.0, |w| w[i]);
    let mut scatter = Matrix3::zeros();
    for (i, p) in from.iter().enumerate() {
        let d = p - p0;
        scatter += d * (d * weight(i)).transpose();
    }
    let u = super::fitted_line_direction(&scatter).map_err(|_| GeometryError::Collinear {
        what: "best-fit points (they coincide)",
        ratio: 0.0,
        limit: 0.0,
    })?;
    let hu = h.transpose() * u;
    let len = hu.norm();
    if !(len.is_finite() && len > 0.0) {
        return Err(GeometryError::Collinear {
            what: "best-fit targets (they coincide)",
            ratio: 0.0,
            limit: 0.0,
        });
    }
    let v = hu / len;
    let c = u.dot(&v);
    if c <= -1.0 + 1e-12 {
        return Err(GeometryError::Collinear {
            what: "best-fit targets (they reverse the points' line)",
            ratio: 0.0,
            limit: 0.0,
        });
    }
    let k = u.cross(&v);
    let kx = k.cross_matrix();
    let r = Matrix3::identity() + kx + kx * kx * (1.0 / (1.0 + c));
    Ok(Pose::from_matrix_unchecked(r, q0 - r * p0))
}

/// Weighted centroids and covariance of two point sets.
struct Centred {
    /// `H = sum w (p - p0)(q - q0)^T` (m^2).
    h: Matrix3<f64>,
    /// Weighted centroid of the `from` points (m).
    p0: Vector3<f64>,
    /// Weighted centroid of the `to` points (m).
    q0: Vector3<f64>,
}

/// Validates the inputs and returns the weighted covariance H of the centred sets and the
/// weighted centroids p0, q0 (m).
fn centred_covariance(
    from: &[Vector3<f64>],
    to: &[Vector3<f64>],
    weights: Option<&[f64]>,
) -> Result<Centred, GeometryError> {
    centred_covariance_min(from, to, weights, 3)
}

/// [`centred_covariance`] with at least `min` positive weights.
fn centred_covariance_min(
    from: &[Vector3<f64>],
    to: &[Vector3<f64>],
    weights: Option<&[f64]>,
    min: usize,
) -> Result<Centred, GeometryError> {
    if from.len() != to.len() {
        return Err(GeometryError::LengthMismatch {
            from: from.len(),
            to: to.len(),
        });
    }
    if let Some(w) = weights
        && w.len() != from.len()
    {
        return Err(GeometryError::LengthMismatch {
            from: from.len(),
            to: w.len(),
        });
    }
    let weight = |i: usize| weights.map_or(1.0, |w| w[i]);
    let mut total = 0.0;
    let mut positive = 0;
    let mut p0 = Vector3::zeros();
    let mut q0 = Vector3::zeros();
    for i in 0..from.len() {
        let w = weight(i);
        if !(w.is_finite() && w >= 0.0) {
            return Err(GeometryError::InvalidWeight { index: i, value: w });
        }
        if w > 0.0 {
            positive += 1;
        }
        total += w;
        p0 += from[i] * w;
        q0 += to[i] * w;
    }
    if positive < min {
        return Err(GeometryError::TooFewPoints { got: positive, min });
    }
    p0 /= total;
    q0 /= total;
    let mut h = Matrix3::zeros();
    for i in 0..from.len() {
        h += (from[i] - p0) * ((to[i] - q0) * weight(i)).transpose();
    }
    if !h
        .iter()
        .chain(p0.iter())
        .chain(q0.iter())
        .all(|x| x.is_finite())
    {
        return Err(GeometryError::NonFinite {
            what: "best-fit points",
        });
    }
    Ok(Centred { h, p0, q0 })
}

/// LDL^T factors of a symmetric positive definite 3x3 matrix (pivots stored with their
/// reciprocals, so a solve needs no division).
struct Ldl3 {
    d: [f64; 3],
    inv_d: [f64; 3],
    l10: f64,
    l20: f64,
    l21: f64,
}

impl Ldl3 {
    /// Factors the symmetric matrix with upper entries `a00 a01 a02 a11 a12 a22`; `None` unless
    /// every pivot is finite and strictly positive (i.e. unless the matrix is positive definite).
    fn new(a00: f64, a01: f64, a02: f64, a11: f64, a12: f64, a22: f64) -> Option<Self> {
        if !(a00.is_finite() && a00 > 0.0) {
            return None;
        }
        let inv0 = 1.0 / a00;
        let l10 = a01 * inv0;
        let l20 = a02 * inv0;
        let d1 = a11 - l10 * a01;
        if !(d1.is_finite() && d1 > 0.0) {
            return None;
        }
        let inv1 = 1.0 / d1;
        let l21 = (a12 - l20 * a01) * inv1;
        let d2 = a22 - l20 * a02 - l21 * l21 * d1;
        if !(d2.is_finite() && d2 > 0.0) {
            return None;
        }
        Some(Self {
            d: [a00, d1, d2],
            inv_d: [inv0, inv1, 1.0 / d2],
            l10,
            l20,
            l21,
        })
    }

    /// Solution x of `A x = b`.
    fn solve(&self, b: &Vector3<f64>) -> Vector3<f64> {
        let z0 = b.x;
        let z1 = b.y - self.l10 * z0;
        let z2 = b.z - self.l20 * z0 - self.l21 * z1;
        let y2 = z2 * self.inv_d[2];
        let y1 = z1 * self.inv_d[1] - self.l21 * y2;
        let y0 = z0 * self.inv_d[0] - self.l10 * y1 - self.l20 * y2;
        Vector3::new(y0, y1, y2)
    }

    /// det A.
    fn det(&self) -> f64 {
        self.d[0] * self.d[1] * self.d[2]
    }
}

/// Fast path: Horn's quaternion by Newton on the secular function from the identity (see the
/// module doc); `None` when the answer cannot be certified, and the SVD must decide.
fn horn_rotation(h: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let (sxx, sxy, sxz) = (h[(0, 0)], h[(0, 1)], h[(0, 2)]);
    let (syx, syy, syz) = (h[(1, 0)], h[(1, 1)], h[(1, 2)]);
    let (szx, szy, szz) = (h[(2, 0)], h[(2, 1)], h[(2, 2)]);
    // N = [[a, b^T], [b, M]] (Horn 1987, with S_xy = H[(x, y)]).
    let a = sxx + syy + szz;
    let b = Vector3::new(syz - szy, szx - sxz, sxy - syx);
    let (m00, m01, m02) = (sxx - syy - szz, sxy + syx, szx + sxz);
    let (m11, m12, m22) = (-sxx + syy - szz, syz + szy, -sxx - syy + szz);
    // |N|_F = 2 |H|_F (each entry of H enters 4 entries of N with unit weight).
    let norm_n = 2.0 * h.norm();
    if !(norm_n.is_finite() && norm_n > 0.0) {
        return None;
    }
    let mut lambda = a;
    for _ in 0..FAST_MAX_STEPS {
        let ldl = Ldl3::new(lambda - m00, -m01, -m02, lambda - m11, -m12, lambda - m22)?;
        let v = ldl.solve(&b);
        let f = lambda - a - b.dot(&v);
        if f.abs() <= FAST_RESIDUAL * norm_n {
            // lambda_min(A) >= det A / lambda_max(A)^2 >= det A / tr(A)^2, and the gap of N
            // below lambda is at least lambda_min(A) (interlacing); tr A = 3 lambda + a.
            let trace = 3.0 * lambda + a;
            let det = ldl.det();
            if !(det.is_finite() && det >= FAST_MIN_GAP * norm_n * trace * trace) {
                return None;
            }
            return Some(rotation_from_quaternion(&v));
        }
        // f'(lambda) = 1 + b^T (lambda I - M)^-2 b = 1 + |v|^2.
        lambda -= f / (1.0 + v.norm_squared());
    }
    None
}

/// Rotation matrix of the (unnormalised) quaternion `(1, v)`.
fn rotation_from_quaternion(v: &Vector3<f64>) -> Matrix3<f64> {
    let (x, y, z) = (v.x, v.y, v.z);
    let s = 2.0 / (1.0 + v.norm_squared());
    #[rustfmt::skip]
    let r = Matrix3::new(
        1.0 - s * (y * y + z * z), s * (x * y - z),           s * (x * z + y),
        s * (x * y + z),           1.0 - s * (x * x + z * z), s * (y * z - x),
        s * (x * z - y),           s * (y * z + x),           1.0 - s * (x * x + y * y),
    );
    r
}

/// Fallback: Kabsch's rotation from the SVD of H, with the collinearity check.
fn kabsch_rotation(h: &Matrix3<f64>) -> Result<Matrix3<f64>, GeometryError> {
    let svd =
        h.try_svd(true, true, f64::EPSILON, 1000)
            .ok_or(GeometryError::DecompositionFailed {
                what: "best fit covariance",
            })?;
    let s = svd.singular_values;
    let ratio = if s[0] > 0.0 { s[1] / s[0] } else { 0.0 };
    if ratio.is_nan() || ratio <= MIN_SPREAD_RATIO {
        return Err(GeometryError::Collinear {
            what: "best-fit points",
            ratio,
            limit: MIN_SPREAD_RATIO,
        });
    }
    // Both factors are requested above, so they are present.
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(GeometryError::DecompositionFailed {
            what: "best fit covariance",
        });
    };
    let v = v_t.transpose();
    let d = (v * u.transpose()).determinant();
    let mut v_fixed = v;
    if d < 0.0 {
        let mut last = v_fixed.column_mut(2);
        last.neg_mut();
    }
    Ok(v_fixed * u.transpose())
}

/// `sum w_i |X p_i - q_i|^2` (m^2) for a pose, e.g. the residual of [`best_fit`]; unmatched
/// trailing points are ignored and missing weights count as 1.
pub fn weighted_sum_squares(
    pose: &Pose,
    from: &[Vector3<f64>],
    to: &[Vector3<f64>],
    weights: Option<&[f64]>,
) -> f64 {
    from.iter()
        .zip(to)
        .enumerate()
        .map(|(i, (p, q))| {
            let w = weights.and_then(|w| w.get(i)).copied().unwrap_or(1.0);
            w * (pose.transform_point(p) - q).norm_squared()
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    fn points() -> Vec<Vector3<f64>> {
        vec![
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(1.2, 0.1, -0.2),
            Vector3::new(0.3, 0.9, 0.1),
            Vector3::new(0.4, 0.2, 0.8),
            Vector3::new(-0.5, 0.6, 0.3),
            Vector3::new(0.9, -0.7, 0.5),
        ]
    }

    fn known() -> Pose {
        Pose::from_rotation_vector(&Vector3::new(0.3, -0.5, 1.2), Vector3::new(2.0, -1.0, 0.5))
    }

    fn assert_pose_eq(a: &Pose, b: &Pose, tol: f64) {
        assert!(
            (a.rot() - b.rot()).amax() < tol,
            "rot {}",
            (a.rot() - b.rot()).amax()
        );
        assert!(
            (a.trans() - b.trans()).amax() < tol,
            "trans {}",
            (a.trans() - b.trans()).amax()
        );
    }

    // Noise-free points: the fit recovers the generating transform.
    #[test]
    fn recovers_exact_transform() {
        let x = known();
        let p = points();
        for n in [3, 4, 6] {
            let q: Vec<_> = p[..n].iter().map(|v| x.transform_point(v)).collect();
            let fit = best_fit(&p[..n], &q, None).unwrap();
            assert_pose_eq(&fit, &x, 1e-12);
        }
        // Tiny deviation (the tolerance-study case): 1 urad, 1 um.
        let small = Pose::from_deviation(1e-6, -2e-6, 0.5e-6, 1e-6, 0.0, -1e-6);
        let q: Vec<_> = p.iter().map(|v| small.transform_point(v)).collect();
        let fit = best_fit(&p, &q, None).unwrap();
        assert_pose_eq(&fit, &small, 1e-15);
    }

    // Coplanar points (rank-2 covariance) and a symmetric square (equal singular values) still
    // give the proper rotation: this exercises the reflection fix.
    #[test]
    fn coplanar_and_symmetric_sets() {
        let x = known();
        let square = [
            Vector3::new(1.0, 1.0, 0.0),
            Vector3::new(-1.0, 1.0, 0.0),
            Vector3::new(-1.0, -1.0, 0.0),
            Vector3::new(1.0, -1.0, 0.0),
        ];
        let q: Vec<_> = square.iter().map(|v| x.transform_point(v)).collect();
        let fit = best_fit(&square, &q, None).unwrap();
        assert_pose_eq(&fit, &x, 1e-12);
        assert!((fit.rot().determinant() - 1.0).abs() < 1e-14);
        let cube: Vec<_> = (0..8)
            .map(|k| Vector3::new((k & 1) as f64, ((k >> 1) & 1) as f64, ((k >> 2) & 1) as f64))
            .collect();
        let q: Vec<_> = cube.iter().map(|v| x.transform_point(v)).collect();
        assert_pose_eq(&best_fit(&cube, &q, None).unwrap(), &x, 1e-12);
    }

    /// Removes from `e` its weighted projection on the tangent space of rigid motions at the
    /// points `y` (translations a and rotations w x y_i), so `X` stays the exact minimiser.
    fn orthogonal_noise(y: &[Vector3<f64>], e: &[Vector3<f64>], w: &[f64]) -> Vec<Vector3<f64>> {
        let n = y.len();
        let mut b = DMatrix::<f64>::zeros(3 * n, 6);
        for i in 0..n {
            for a in 0..3 {
                b[(3 * i + a, 3 + a)] = 1.0;
                let axis = Vector3::ith(a, 1.0);
                let col = axis.cross(&y[i]);
                for k in 0..3 {
                    b[(3 * i + k, a)] = col[k];
                }
            }
        }
        let wd = DMatrix::from_diagonal(&DVector::from_fn(3 * n, |r, _| w[r / 3]));
        let ev = DVector::from_fn(3 * n, |r, _| e[r / 3][r % 3]);
        let btw = b.transpose() * &wd;
        let coef = (&btw * &b).lu().solve(&(&btw * &ev)).unwrap();
        let out = ev - b * coef;
        (0..n)
            .map(|i| Vector3::new(out[3 * i], out[3 * i + 1], out[3 * i + 2]))
            .collect()
    }

    // With noise orthogonal (in the weighted sense) to all rigid motions, the generating X is
    // the least-squares optimum and the minimum equals sum w |e|^2 (orthogonality principle of
    // least squares; the rigid-motion tangent space is {a + w x y_i}).
    #[test]
    fn noisy_fit_attains_the_known_least_squares_value() {
        let x = known();
        let p = points();
        let y: Vec<_> = p.iter().map(|v| x.transform_point(v)).collect();
        let raw: Vec<_> = (0..p.len())
            .map(|i| {
                let f = i as f64 + 1.0;
                Vector3::new((1.3 * f).sin(), (2.1 * f).cos(), (0.7 * f).sin()) * 1e-5
            })
            .collect();
        for weights in [None, Some(vec![1.0, 2.0, 0.5, 3.0, 1.0, 0.25])] {
            let w = weights.clone().unwrap_or(vec![1.0; p.len()]);
            let e = orthogonal_noise(&y, &raw, &w);
            let q: Vec<_> = y.iter().zip(&e).map(|(a, b)| a + b).collect();
            let fit = best_fit(&p, &q, weights.as_deref()).unwrap();
            assert_pose_eq(&fit, &x, 1e-13);
            let expect: f64 = e.iter().zip(&w).map(|(v, wi)| wi * v.norm_squared()).sum();
            let got = weighted_sum_squares(&fit, &p, &q, weights.as_deref());
            assert!((got - expect).abs() < 1e-9 * expect, "{got} vs {expect}");
        }
    }

    // Property (seeded): random rotations (any angle) and translations are recovered from
    // 4 noise-free random points to 1e-12.
    #[test]
    fn random_transforms_are_recovered() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(44);
        for _ in 0..300 {
            let axis = Vector3::from_fn(|_, _| rng.random_range(-1.0..1.0));
            let x = Pose::from_rotation_vector(
                &(axis.normalize() * rng.random_range(0.0..3.1)),
                Vector3::from_fn(|_, _| rng.random_range(-5.0..5.0)),
            );
            let p: [Vector3<f64>; 4] =
                std::array::from_fn(|_| Vector3::from_fn(|_, _| rng.random_range(-1.0..1.0)));
            let q: [Vector3<f64>; 4] = std::array::from_fn(|k| x.transform_point(&p[k]));
            assert_pose_eq(&best_fit(&p, &q, None).unwrap(), &x, 1e-12);
        }
    }

    // Zero weights drop points: fitting 6 points with the last 3 weighted 0 equals fitting the
    // first 3 alone, even when those 3 carry garbage.
    #[test]
    fn zero_weights_ignore_points() {
        let x = known();
        let p = points();
        let mut q: Vec<_> = p.iter().map(|v| x.transform_point(v)).collect();
        for v in q.iter_mut().skip(3) {
            *v += Vector3::new(0.1, -0.2, 0.3);
        }
        let fit = best_fit(&p, &q, Some(&[1.0, 1.0, 1.0, 0.0, 0.0, 0.0])).unwrap();
        assert_pose_eq(&fit, &x, 1e-12);
    }

    #[test]
    fn degenerate_inputs_are_errors() {
        let line: Vec<_> = (0..5)
            .map(|k| Vector3::new(1.0, 2.0, 3.0) * k as f64)
            .collect();
        let q: Vec<_> = line.iter().map(|v| known().transform_point(v)).collect();
        assert!(matches!(
            best_fit(&line, &q, None),
            Err(GeometryError::Collinear { .. })
        ));
        let same = vec![Vector3::new(1.0, 1.0, 1.0); 4];
        assert!(matches!(
            best_fit(&same, &same, None),
            Err(GeometryError::Collinear { .. })
        ));
        let p = points();
        assert!(matches!(
            best_fit(&p[..2], &p[..2], None),
            Err(GeometryError::TooFewPoints { got: 2, min: 3 })
        ));
        assert!(matches!(
            best_fit(&p, &p[..4], None),
            Err(GeometryError::LengthMismatch { .. })
        ));
        assert!(matches!(
            best_fit(&p, &p, Some(&[1.0, -1.0, 1.0, 1.0, 1.0, 1.0])),
            Err(GeometryError::InvalidWeight { index: 1, .. })
        ));
        let mut bad = p.clone();
        bad[2].x = f64::NAN;
        assert!(matches!(
            best_fit(&bad, &p, None),
            Err(GeometryError::NonFinite { .. })
        ));
    }

    // A mirrored target set has no rigid fit; the result is still a proper rotation and a local
    // minimum (every small perturbation raises the residual).
    #[test]
    fn mirrored_targets_give_a_proper_rotation() {
        let p = points();
        let q: Vec<_> = p.iter().map(|v| Vector3::new(v.x, v.y, -v.z)).collect();
        let fit = best_fit(&p, &q, None).unwrap();
        assert!((fit.rot().determinant() - 1.0).abs() < 1e-14);
        let base = weighted_sum_squares(&fit, &p, &q, None);
        for k in 0..6 {
            let mut dv = [0.0; 6];
            dv[k] = 1e-4;
            for sign in [-1.0, 1.0] {
                let d = Pose::from_rotation_vector(
                    &(Vector3::new(dv[0], dv[1], dv[2]) * sign),
                    Vector3::new(dv[3], dv[4], dv[5]) * sign,
                );
                assert!(weighted_sum_squares(&(d * fit), &p, &q, None) > base);
            }
        }
    }

    /// The SVD (Kabsch) path alone, for comparison with the fast path.
    fn best_fit_svd(
        from: &[Vector3<f64>],
        to: &[Vector3<f64>],
        weights: Option<&[f64]>,
    ) -> Result<Pose, GeometryError> {
        let Centred { h, p0, q0 } = centred_covariance(from, to, weights)?;
        let r = kabsch_rotation(&h)?;
        Ok(Pose::from_matrix_unchecked(r, q0 - r * p0))
    }

    /// The fast (Horn / Newton) path alone; `None` where it declines.
    fn best_fit_fast(
        from: &[Vector3<f64>],
        to: &[Vector3<f64>],
        weights: Option<&[f64]>,
    ) -> Option<Pose> {
        let Centred { h, p0, q0 } = centred_covariance(from, to, weights).ok()?;
        let r = horn_rotation(&h)?;
        Some(Pose::from_matrix_unchecked(r, q0 - r * p0))
    }

    // Property (seeded): on near-identity poses (rotations up to 1e-2 rad, translations up to
    // 1 mm), for coplanar and general sets of 3 to 8 points over 4 m x 2 m (x 2 m), with and
    // without 50 um noise and random weights (one of them 0 on larger sets), the fast path is
    // taken, is what `best_fit` returns, and agrees with the SVD (Kabsch) result to 1e-12.
    // Noise-free cases also recover the generating pose to 1e-12. The reference needs s1 / s0 of
    // H >= 0.02: nalgebra's 3x3 SVD works on H^T H, so its rotation errs by about
    // 0.2 eps (s0 / s1)^2 (measured: 3.5e-9 at s1 / s0 = 1.1e-4, 1e-12 at 5e-3), while the fast
    // path stays at 1e-15 (see `fast_path_is_accurate_on_thin_sets`); thinner sets are redrawn.
    #[test]
    fn fast_path_matches_svd_near_identity() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(45);
        let unit = |rng: &mut rand::rngs::ChaCha8Rng| {
            Vector3::from_fn(|_, _| rng.random_range(-1.0..1.0)).normalize()
        };
        const MIN_REFERENCE_SPREAD: f64 = 0.02;
        const THIN_REDRAWS: usize = 215;
        let mut thin = 0;
        for case in 0..2000 {
            let n = 3 + case % 6;
            let coplanar = case % 2 == 0;
            let noisy = (case / 2) % 2 == 1;
            let weighted = (case / 4) % 2 == 1;
            let w: Vec<f64> = (0..n)
                .map(|i| {
                    if n >= 5 && i == n - 1 {
                        0.0
                    } else {
                        rng.random_range(0.1..3.0)
                    }
                })
                .collect();
            let weights = weighted.then_some(w.as_slice());
            let p = loop {
                let origin = Vector3::from_fn(|_, _| rng.random_range(-3.0..3.0));
                let e1 = unit(&mut rng);
                let e2 = e1.cross(&unit(&mut rng)).normalize();
                let e3 = e1.cross(&e2);
                let p: Vec<Vector3<f64>> = (0..n)
                    .map(|_| {
                        let z = if coplanar {
                            0.0
                        } else {
                            rng.random_range(-1.0..1.0)
                        };
                        origin
                            + e1 * rng.random_range(-2.0..2.0)
                            + e2 * rng.random_range(-1.0..1.0)
                            + e3 * z
                    })
                    .collect();
                let s = centred_covariance(&p, &p, weights)
                    .unwrap()
                    .h
                    .singular_values();
                if s[1] >= MIN_REFERENCE_SPREAD * s[0] {
                    break p;
                }
                thin += 1;
            };
            let x = Pose::from_rotation_vector(
                &(unit(&mut rng) * rng.random_range(0.0..1e-2)),
                unit(&mut rng) * rng.random_range(0.0..1e-3),
            );
            let q: Vec<Vector3<f64>> = p
                .iter()
                .map(|v| {
                    let e = if noisy {
                        Vector3::from_fn(|_, _| rng.random_range(-5e-5..5e-5))
                    } else {
                        Vector3::zeros()
                    };
                    x.transform_point(v) + e
                })
                .collect();
            let fast = best_fit_fast(&p, &q, weights)
                .unwrap_or_else(|| panic!("case {case}: fast path declined"));
            let svd = best_fit_svd(&p, &q, weights).unwrap();
            assert_eq!(best_fit(&p, &q, weights).unwrap(), fast, "case {case}");
            assert_pose_eq(&fast, &svd, 1e-12);
            if !noisy {
                assert_pose_eq(&fast, &x, 1e-12);
            }
        }
        // The seeded stream redraws a few thin 3-point sets; pinned so the population is known.
        assert_eq!(thin, THIN_REDRAWS);
    }

    // A set fitted onto itself is exactly the identity on the fast path (v = 0 from b = 0).
    #[test]
    fn self_fit_is_exactly_the_identity() {
        let p = points();
        assert_eq!(best_fit(&p, &p, None).unwrap(), Pose::identity());
    }

    // Far from the identity (170, 179.9 and 180 deg about several axes) the pose is still
    // recovered to 1e-12, whichever path answers; at exactly 180 deg the quaternion (1, v) form
    // does not exist, so the fast path must decline and the SVD answers.
    #[test]
    fn far_from_identity_is_recovered() {
        let square = [
            Vector3::new(1.0, 1.0, 0.0),
            Vector3::new(-1.0, 1.0, 0.0),
            Vector3::new(-1.0, -1.0, 0.0),
            Vector3::new(1.0, -1.0, 0.0),
        ];
        let general = points();
        let axes = [
            Vector3::z(),
            Vector3::x(),
            Vector3::new(1.0, 2.0, -0.5).normalize(),
        ];
        for set in [&square[..], &general[..]] {
            for axis in &axes {
                for deg in [170.0_f64, 179.9] {
                    let x =
                        Pose::from_rotation_vector(&(axis * deg.to_radians()), *known().trans());
                    let q: Vec<_> = set.iter().map(|v| x.transform_point(v)).collect();
                    assert_pose_eq(&best_fit(set, &q, None).unwrap(), &x, 1e-12);
                }
                // Exact half turn: R = 2 n n^T - I.
                let half = Pose::from_matrix_unchecked(
                    axis * axis.transpose() * 2.0 - Matrix3::identity(),
                    Vector3::new(0.1, 0.2, 0.3),
                );
                let q: Vec<_> = set.iter().map(|v| half.transform_point(v)).collect();
                assert!(best_fit_fast(set, &q, None).is_none());
                assert_pose_eq(&best_fit(set, &q, None).unwrap(), &half, 1e-12);
            }
        }
    }

    // Thin rectangles 4 m long with s1 / s0 of H from 1e-2 down to 1e-8, noise-free: the fast
    // path is taken and recovers the generating pose to 1e-12 (for 3 urad rotations over the
    // whole range; for 4 mrad rotations down to 1e-5, below which `aI - M` is not positive
    // definite at the identity start and the SVD answers). For comparison, the SVD path (on
    // H^T H) was measured off by 4.5e-11 at 1e-5 / 4 mrad and by 0.07 rad at 1e-8 / 3 urad.
    #[test]
    fn fast_path_is_accurate_on_thin_sets() {
        let small = Pose::from_deviation(3e-6, -2e-6, 4e-6, 1e-4, -3e-4, 2e-4);
        let large = Pose::from_deviation(3e-3, -2e-3, 4e-3, 1e-4, -3e-4, 2e-4);
        for ratio in [1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8] {
            // Corners (+-2, +-b): spread ratio b^2 / 4 = ratio.
            let b = 2.0 * f64::sqrt(ratio);
            let c = Vector3::new(1.5, -2.0, 0.7);
            let p: Vec<_> = [(-2.0, -b), (2.0, -b), (-2.0, b), (2.0, b)]
                .iter()
                .map(|&(s, t)| c + Vector3::new(s, t, 0.3 * t))
                .collect();
            let poses = if ratio >= 1e-5 {
                vec![small, large]
            } else {
                vec![small]
            };
            for x in poses {
                let q: Vec<_> = p.iter().map(|v| x.transform_point(v)).collect();
                let fast = best_fit_fast(&p, &q, None)
                    .unwrap_or_else(|| panic!("ratio {ratio}: fast path declined"));
                assert_pose_eq(&fast, &x, 1e-12);
            }
        }
    }

    // Points on a line along u moved by a known pose X whose rotation has a component about
    // the line: the line fit is the smallest rotation taking u to X u (about u x Xu by their
    // angle, so no turn about the line) and lands every point exactly on its target; with the
    // rotation across the line only, it is X itself; about the line only, the identity.
    #[test]
    fn line_fit_keeps_the_rotation_about_the_line() {
        let u = Vector3::new(0.0, 1.0, 0.0);
        let p: Vec<_> = [0.3, 1.5, 2.7]
            .iter()
            .map(|&y| Vector3::new(0.45, y, -0.12))
            .collect();
        let t = Vector3::new(2e-4, -1e-4, 3e-4);
        for w in [
            Vector3::new(1e-3, 2e-3, -4e-3),
            Vector3::new(0.3, 0.5, -0.2),
            Vector3::new(2e-3, 0.0, -1e-3),
            Vector3::new(0.0, 5e-3, 0.0),
        ] {
            let x = Pose::from_rotation_vector(&w, t);
            let q: Vec<_> = p.iter().map(|v| x.transform_point(v)).collect();
            let fit = best_fit_line(&p, &q, None).unwrap();
            let xu = x.rot() * u;
            let axis = u.cross(&xu);
            let angle = axis.norm().atan2(u.dot(&xu));
            let want_r = if axis.norm() > 0.0 {
                crate::geometry::exp_so3(&(axis.normalize() * angle))
            } else {
                Matrix3::identity()
            };
            assert!((fit.rot() - want_r).amax() < 1e-15, "{w}");
            for (a, b) in p.iter().zip(&q) {
                assert!((fit.transform_point(a) - b).amax() < 1e-15, "{w}");
            }
            // The fitted rotation vector has no component along the line.
            let rv = crate::geometry::log_so3(fit.rot());
            assert!(rv.dot(&u).abs() < 1e-16, "{w}: {rv}");
            if w.y == 0.0 {
                assert!((fit.rot() - x.rot()).amax() < 1e-15);
                assert!((fit.trans() - x.trans()).amax() < 1e-15);
            }
            if w.x == 0.0 && w.z == 0.0 {
                assert!((fit.rot() - Matrix3::identity()).amax() < 1e-15);
            }
        }
    }

    // Noisy targets: the line fit's centroid and direction are the least-squares ones (the
    // translation puts the centroid on the targets' centroid, the line direction along
    // H^T u); two points and weights work; coincident or reversed targets are errors.
    #[test]
    fn line_fit_least_squares_and_errors() {
        let p: Vec<_> = (0..4)
            .map(|k| Vector3::new(1.0, 0.2, 0.0) + Vector3::new(1.0, 2.0, 0.5) * k as f64)
            .collect();
        let q: Vec<_> = p
            .iter()
            .enumerate()
            .map(|(k, v)| v + Vector3::new(1e-4 * (k as f64).sin(), 2e-4, -1e-4 * k as f64))
            .collect();
        let fit = best_fit_line(&p, &q, None).unwrap();
        let c = |v: &[Vector3<f64>]| v.iter().sum::<Vector3<f64>>() / v.len() as f64;
        assert!((fit.transform_point(&c(&p)) - c(&q)).amax() < 1e-15);
        // Over the directions R u, sum (R d) . e is largest at the fitted one: small tilts lower
        // the residual never.
        let base = weighted_sum_squares(&fit, &p, &q, None);
        for k in 0..3 {
            for sgn in [-1.0, 1.0] {
                let d =
                    Pose::from_rotation_vector(&(Vector3::ith(k, 1e-6) * sgn), Vector3::zeros());
                let c0 = c(&q);
                let moved = Pose::from_rotation_vector(&Vector3::zeros(), c0)
                    * d
                    * Pose::from_rotation_vector(&Vector3::zeros(), -c0)
                    * fit;
                assert!(weighted_sum_squares(&moved, &p, &q, None) >= base * (1.0 - 1e-12));
            }
        }
        let two = best_fit_line(&p[..2], &q[..2], None).unwrap();
        assert!((two.transform_point(&p[0]) - q[0]).amax() < 2e-4);
        let w = best_fit_line(&p, &q, Some(&[1.0, 0.0, 0.0, 1.0])).unwrap();
        let two_end = best_fit_line(&[p[0], p[3]], &[q[0], q[3]], None).unwrap();
        assert!((w.rot() - two_end.rot()).amax() < 1e-15);
        assert!(matches!(
            best_fit_line(&p[..1], &q[..1], None),
            Err(GeometryError::TooFewPoints { got: 1, min: 2 })
        ));
        let same = vec![p[0]; 3];
        assert!(matches!(
            best_fit_line(&same, &q[..3], None),
            Err(GeometryError::Collinear { .. })
        ));
        assert!(matches!(
            best_fit_line(&p[..3], &same, None),
            Err(GeometryError::Collinear { .. })
        ));
        let reversed: Vec<_> = p.iter().rev().copied().collect();
        assert!(matches!(
            best_fit_line(&p, &reversed, None),
            Err(GeometryError::Collinear { .. })
        ));
    }
}
