//! The best fit of a part over N point pairs, per lane: the fast path of
//! [`crate::geometry::best_fit`] (Horn's quaternion by Newton on the secular function, see
//! `geometry/fit.rs`) with the same operations in the same order, run on all lanes together.
//! A lane converges, fails or goes on independently (a finished lane is frozen); a lane whose
//! fast path cannot certify its answer is handed to `geometry::best_fit` on its own, which
//! takes the same fast-path decisions and then its SVD fallback. So every lane has exactly the
//! bits of the one-sample fit.

use nalgebra::Vector3;

use super::lanes::{L, M3, PoseL, V3, add3, dot3, mat_vec, norm_sq3, select, sub3};
use super::model::EvalError;
use crate::geometry::{FAST_MAX_STEPS, FAST_MIN_GAP, FAST_RESIDUAL};

/// The pose taking the `from` points onto the `to` points (unit weights), per lane; with `line`
/// (the `from` points lie on one line) [`crate::geometry::best_fit_line`] lane by lane.
/// `pts_a`, `pts_b` are scratch for a lane's points when it needs the one-sample fit (their
/// capacity is reserved for the plan's largest fit, so filling them does not allocate).
/// (Inlined so that it is compiled with the caller's vector instructions.)
#[inline(always)]
pub(crate) fn best_fit_l<const N: usize>(
    pairs: &[(V3<N>, V3<N>)],
    line: bool,
    pts_a: &mut Vec<Vector3<f64>>,
    pts_b: &mut Vec<Vector3<f64>>,
) -> Result<PoseL<N>, EvalError> {
    if line {
        let mut pose = PoseL::identity();
        for lane in 0..N {
            lane_points(pairs, lane, pts_a, pts_b);
            let fit = crate::geometry::best_fit_line(pts_a, pts_b, None)
                .map_err(|e| EvalError(e.to_string()))?;
            pose.set_lane(lane, &fit);
        }
        return Ok(pose);
    }
    let zero = L::splat(0.0);
    let mut p0 = [zero; 3];
    let mut q0 = [zero; 3];
    let mut total = 0.0;
    for (a, b) in pairs {
        total += 1.0;
        p0 = add3(&p0, &[a[0] * 1.0, a[1] * 1.0, a[2] * 1.0]);
        q0 = add3(&q0, &[b[0] * 1.0, b[1] * 1.0, b[2] * 1.0]);
    }
    let mut done = [false; N];
    let mut rot: M3<N> = [[zero; 3]; 3];
    let mut fast = pairs.len() >= 3;
    let mut h: M3<N> = [[zero; 3]; 3];
    if fast {
        p0 = [p0[0] / total, p0[1] / total, p0[2] / total];
        q0 = [q0[0] / total, q0[1] / total, q0[2] / total];
        for (a, b) in pairs {
            let d = sub3(a, &p0);
            let e = sub3(b, &q0);
            let e = [e[0] * 1.0, e[1] * 1.0, e[2] * 1.0];
            for r in 0..3 {
                for c in 0..3 {
                    h[r][c] += d[r] * e[c];
                }
            }
        }
        let finite = h
            .iter()
            .flatten()
            .chain(&p0)
            .chain(&q0)
            .all(|x| x.all(f64::is_finite));
        fast = finite;
    }
    if fast {
        horn_l(&h, &mut done, &mut rot);
    }
    // Lanes the fast path did not certify: the one-sample fit (its SVD fallback, or its error).
    let mut pose = PoseL {
        r: rot,
        t: sub3(&q0, &mat_vec(&rot, &p0)),
    };
    for lane in 0..N {
        if done[lane] {
            continue;
        }
        lane_points(pairs, lane, pts_a, pts_b);
        let fit =
            crate::geometry::best_fit(pts_a, pts_b, None).map_err(|e| EvalError(e.to_string()))?;
        pose.set_lane(lane, &fit);
    }
    Ok(pose)
}

/// Lane `lane` of the point pairs into `pts_a` (from) and `pts_b` (to).
#[inline(always)]
fn lane_points<const N: usize>(
    pairs: &[(V3<N>, V3<N>)],
    lane: usize,
    pts_a: &mut Vec<Vector3<f64>>,
    pts_b: &mut Vec<Vector3<f64>>,
) {
    pts_a.clear();
    pts_b.clear();
    for (a, b) in pairs {
        pts_a.push(Vector3::new(a[0].0[lane], a[1].0[lane], a[2].0[lane]));
        pts_b.push(Vector3::new(b[0].0[lane], b[1].0[lane], b[2].0[lane]));
    }
}

/// Horn's rotation by Newton on the secular function, per lane (`geometry/fit.rs`,
/// `horn_rotation`): sets `done` and `rot` of every lane it certifies.
#[inline(always)]
fn horn_l<const N: usize>(h: &M3<N>, done: &mut [bool; N], rot: &mut M3<N>) {
    let [[sxx, sxy, sxz], [syx, syy, syz], [szx, szy, szz]] = *h;
    let a = sxx + syy + szz;
    let b = [syz - szy, szx - sxz, sxy - syx];
    let (m00, m01, m02) = (sxx - syy - szz, sxy + syx, szx + sxz);
    let (m11, m12, m22) = (-sxx + syy - szz, syz + szy, -sxx - syy + szz);
    // nalgebra's Frobenius norm: column by column, each column's squares in row order.
    let col = |j: usize| h[0][j] * h[0][j] + h[1][j] * h[1][j] + h[2][j] * h[2][j];
    let norm_n = (L::splat(0.0) + col(0) + col(1) + col(2)).sqrt() * 2.0;
    let mut active: [bool; N] = std::array::from_fn(|i| {
        let n = norm_n.0[i];
        n.is_finite() && n > 0.0
    });
    let mut lambda = a;
    for _ in 0..FAST_MAX_STEPS {
        if !active.iter().any(|&x| x) {
            return;
        }
        // LDL^T of lambda I - M (Ldl3::new, upper entries a00 a01 a02 a11 a12 a22).
        let (a00, a01, a02) = (lambda - m00, -m01, -m02);
        let (a11, a12, a22) = (lambda - m11, -m12, lambda - m22);
        let inv0 = 1.0 / a00;
        let l10 = a01 * inv0;
        let l20 = a02 * inv0;
        let d1 = a11 - l10 * a01;
        let inv1 = 1.0 / d1;
        let l21 = (a12 - l20 * a01) * inv1;
        let d2 = a22 - l20 * a02 - l21 * l21 * d1;
        let inv2 = 1.0 / d2;
        // Solve.
        let z0 = b[0];
        let z1 = b[1] - l10 * z0;
        let z2 = b[2] - l20 * z0 - l21 * z1;
        let y2 = z2 * inv2;
        let y1 = z1 * inv1 - l21 * y2;
        let y0 = z0 * inv0 - l10 * y1 - l20 * y2;
        let v = [y0, y1, y2];
        let f = lambda - a - dot3(&b, &v);
        let det = a00 * d1 * d2;
        let trace = 3.0 * lambda + a;
        let vv = norm_sq3(&v);
        let r = rotation_from_quaternion(&v, vv);
        // Each active lane: a pivot not positive and finite stops it (not certified); a
        // residual below the bound stops it, certified when the eigenvalue gap is wide
        // enough; else a Newton step. Lane masks and selects (no branch per lane), the same
        // comparisons and arithmetic as the one-sample fit.
        let pd = |x: L<N>, i: usize| x.0[i].is_finite() && x.0[i] > 0.0;
        let ok: [bool; N] =
            std::array::from_fn(|i| active[i] && pd(a00, i) && pd(d1, i) && pd(d2, i));
        let converged: [bool; N] =
            std::array::from_fn(|i| ok[i] && f.0[i].abs() <= FAST_RESIDUAL * norm_n.0[i]);
        let min_gap = norm_n * FAST_MIN_GAP * trace * trace;
        let certified: [bool; N] = std::array::from_fn(|i| {
            converged[i] && det.0[i].is_finite() && det.0[i] >= min_gap.0[i]
        });
        let step: [bool; N] = std::array::from_fn(|i| ok[i] && !converged[i]);
        for (row, rrow) in rot.iter_mut().zip(&r) {
            for (x, y) in row.iter_mut().zip(rrow) {
                *x = select(certified, *y, *x);
            }
        }
        for i in 0..N {
            done[i] |= certified[i];
        }
        lambda = select(step, lambda - f / (1.0 + vv), lambda);
        active = step;
    }
}

/// Rotation matrix of the (unnormalised) quaternion `(1, v)`, `vv = |v|^2`.
#[inline(always)]
fn rotation_from_quaternion<const N: usize>(v: &V3<N>, vv: L<N>) -> M3<N> {
    let [x, y, z] = *v;
    let s = 2.0 / (1.0 + vv);
    [
        [1.0 - s * (y * y + z * z), s * (x * y - z), s * (x * z + y)],
        [s * (x * y + z), 1.0 - s * (x * x + z * z), s * (y * z - x)],
        [s * (x * z - y), s * (y * z + x), 1.0 - s * (x * x + y * y)],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand::rngs::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    /// Lane `i` of a lane vector set from nalgebra.
    fn set(v: &mut V3<4>, i: usize, p: &Vector3<f64>) {
        for k in 0..3 {
            v[k].0[i] = p[k];
        }
    }

    #[test]
    fn every_lane_equals_the_one_sample_fit_bit_for_bit() {
        // Point sets of 3 to 6 points, moved by rotations from 1e-4 rad (the tolerance case,
        // fast path) to 3 rad (the SVD fallback), plus noise; lanes mixed within a pass.
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let unit = Normal::new(0.0, 1.0).unwrap();
        let (mut a, mut b) = (Vec::new(), Vec::new());
        let mut slow = 0;
        for pass in 0..400 {
            let n = 3 + pass % 4;
            let mut pairs = vec![([L::splat(0.0); 3], [L::splat(0.0); 3]); n];
            let mut sets = Vec::new();
            for lane in 0..4 {
                let angle = [1e-4, 1e-2, 0.5, 3.0][(pass + lane) % 4];
                let w = Vector3::new(unit.sample(&mut rng), unit.sample(&mut rng), 0.3).normalize()
                    * angle;
                let r = crate::geometry::exp_so3(&w);
                let t = Vector3::new(0.1, -0.2, 0.05);
                let mut from = Vec::new();
                let mut to = Vec::new();
                for (k, pair) in pairs.iter_mut().enumerate() {
                    let p = Vector3::new(
                        unit.sample(&mut rng),
                        unit.sample(&mut rng),
                        unit.sample(&mut rng) * 0.5,
                    ) + Vector3::new(k as f64, 0.0, 0.0);
                    let noise = Vector3::new(
                        unit.sample(&mut rng),
                        unit.sample(&mut rng),
                        unit.sample(&mut rng),
                    ) * 1e-5;
                    let q = r * p + t + noise;
                    set(&mut pair.0, lane, &p);
                    set(&mut pair.1, lane, &q);
                    from.push(p);
                    to.push(q);
                }
                sets.push((from, to));
            }
            let got = best_fit_l(&pairs, false, &mut a, &mut b).unwrap();
            for (lane, (from, to)) in sets.iter().enumerate() {
                let want = crate::geometry::best_fit(from, to, None).unwrap();
                assert_eq!(got.lane(lane), want, "pass {pass} lane {lane}");
                if (pass + lane) % 4 == 3 {
                    slow += 1;
                }
            }
        }
        assert!(slow > 0);
    }

    #[test]
    fn degenerate_lanes_give_the_one_sample_error() {
        // Two points only: the one-sample fit's error, whatever the other lanes do.
        let p: V3<4> = [L::splat(0.0), L::splat(1.0), L::splat(0.0)];
        let pairs = vec![(p, p), (p, p)];
        let (mut a, mut b) = (Vec::new(), Vec::new());
        let err = best_fit_l(&pairs, false, &mut a, &mut b).unwrap_err();
        let one = crate::geometry::best_fit(
            &[Vector3::y(), Vector3::y()],
            &[Vector3::y(), Vector3::y()],
            None,
        )
        .unwrap_err();
        assert_eq!(err.0, one.to_string());
    }

    #[test]
    fn line_lanes_equal_the_one_sample_line_fit() {
        // Three rollers on a spanwise line with micrometre deviations, lanes with different
        // targets: every lane is `best_fit_line` of its own points, bit for bit.
        let mut rng = ChaCha8Rng::seed_from_u64(19);
        let unit = Normal::new(0.0, 1.0).unwrap();
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for _ in 0..50 {
            let mut pairs = vec![([L::splat(0.0); 3], [L::splat(0.0); 3]); 3];
            let mut sets = vec![(Vec::new(), Vec::new()); 4];
            for (lane, (from, to)) in sets.iter_mut().enumerate() {
                for (k, pair) in pairs.iter_mut().enumerate() {
                    let p = Vector3::new(0.45, 0.3 + 1.2 * k as f64, -0.12)
                        + Vector3::new(unit.sample(&mut rng), 0.0, unit.sample(&mut rng)) * 1e-6;
                    let q = p + Vector3::new(
                        unit.sample(&mut rng),
                        unit.sample(&mut rng),
                        unit.sample(&mut rng),
                    ) * 1e-4
                        * (lane + 1) as f64;
                    set(&mut pair.0, lane, &p);
                    set(&mut pair.1, lane, &q);
                    from.push(p);
                    to.push(q);
                }
            }
            let got = best_fit_l(&pairs, true, &mut a, &mut b).unwrap();
            for (lane, (from, to)) in sets.iter().enumerate() {
                let want = crate::geometry::best_fit_line(from, to, None).unwrap();
                assert_eq!(got.lane(lane), want, "lane {lane}");
            }
        }
    }
}
