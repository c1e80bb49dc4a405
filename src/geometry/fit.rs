//! Best fit of a rigid transform over N point pairs (Kabsch / Horn), optionally weighted.
//!
//! Used when a part is placed by measuring N points and aligning them with their nominal
//! positions (a laser-tracker "best fit" in the assembly jig), and for measures that compare a
//! deviated feature set with its design. The closed form: with weighted centroids p0, q0 and the
//! covariance `H = sum w (p - p0)(q - q0)^T = U S V^T`, the optimal rotation is
//! `R = V diag(1, 1, det(V U^T)) U^T` (the last sign prevents a reflection) and `t = q0 - R p0`
//! (Kabsch 1976, Acta Cryst. A32 922; Umeyama 1991, IEEE PAMI 13 376). Everything is fixed-size:
//! sums over the slices, a 3x3 SVD on the stack, no allocation.

use nalgebra::{Matrix3, Vector3};

use super::{GeometryError, Pose};

/// Smallest accepted ratio of the second to the first singular value of H: below it the point
/// sets are (numerically) collinear and the rotation about their line is undetermined.
pub const MIN_SPREAD_RATIO: f64 = 1e-12;

/// The pose X minimising `sum w_i |X p_i - q_i|^2` over rigid transforms (points in m).
///
/// `weights` (default all 1) must be finite and >= 0, with at least 3 positive. `Err` on length
/// mismatch, fewer than 3 weighted points, or (near-)collinear points.
pub fn best_fit(
    from: &[Vector3<f64>],
    to: &[Vector3<f64>],
    weights: Option<&[f64]>,
) -> Result<Pose, GeometryError> {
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
    if positive < 3 {
        return Err(GeometryError::TooFewPoints {
            got: positive,
            min: 3,
        });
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
    let r = v_fixed * u.transpose();
    Ok(Pose::from_matrix_unchecked(r, q0 - r * p0))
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
}
