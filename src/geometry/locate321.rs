//! 3-2-1 locating: a part resting on six point contacts against six (deviated) target planes.
//!
//! The part touches the base with three contacts on its primary datum, two on the secondary and
//! one on the tertiary. The base presents one target plane per contact, deviated by the sampled
//! tolerances. The part pose X solves the six exact constraints `m_k . (X p_k - q_k) = 0`.
//!
//! The solve is Newton's method on the pose with an exact, analytic Jacobian. The pose is updated
//! on the left about the contact centroid c: `y -> c + R(w) (y - c) + t`, so row k of the Jacobian
//! at the current pose is `[((y_k - c) x m_k) / L, m_k]` for the unknowns `(L w, t)`, with L the
//! RMS contact radius. Scaling by L makes the Jacobian dimensionless, so its condition number and
//! pivots mean the same thing for a 10 mm bracket and a 3 m flap. From a nominal start with
//! micrometre offsets and milliradian tilts of the targets Newton converges quadratically in two
//! linear solves (1e-5 m residual, then 1e-10 m, then the 1e-16 m rounding floor).
//!
//! Checking the conditioning by SVD costs more than the whole solve, so it is done once on the
//! nominal datum geometry by [`Datums321::new`]; the per-sample [`locate_321`] only guards its
//! pivots. Nothing here allocates.

use nalgebra::{Matrix6, Unit, Vector3};

use super::primitives::{check_finite, unit};
use super::{GeometryError, Plane, Pose};

/// Convergence tolerance on every constraint residual (m).
pub const TOLERANCE_321: f64 = 1e-13;
/// Newton iterations allowed before [`GeometryError::NotConverged`].
pub const MAX_ITERATIONS_321: usize = 30;
/// Largest accepted condition number of the scaled nominal Jacobian.
pub const MAX_CONDITION_321: f64 = 1e8;
/// Smallest accepted |pivot| ratio of the scaled Jacobian in a per-sample solve.
pub const MIN_PIVOT_RATIO_321: f64 = 1e-12;
/// Smallest accepted angle between two datum normals (rad).
pub const MIN_DATUM_ANGLE: f64 = 1e-6;

/// Nominal 3-2-1 datum geometry of a part, validated once: contact points and normals in the
/// part frame, ordered primary (3), secondary (2), tertiary (1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Datums321 {
    points: [Vector3<f64>; 6],
    normals: [Unit<Vector3<f64>>; 6],
    condition_number: f64,
}

impl Datums321 {
    /// Validates a 3-2-1 scheme: the three datum normals (any non-zero length) must be mutually
    /// non-parallel, the primary points non-collinear, and the scaled Jacobian's condition
    /// number at most [`MAX_CONDITION_321`]. Points in m, part frame.
    pub fn new(
        primary_normal: Vector3<f64>,
        primary: [Vector3<f64>; 3],
        secondary_normal: Vector3<f64>,
        secondary: [Vector3<f64>; 2],
        tertiary_normal: Vector3<f64>,
        tertiary: Vector3<f64>,
    ) -> Result<Self, GeometryError> {
        let n1 = unit(primary_normal, "primary datum normal")?;
        let n2 = unit(secondary_normal, "secondary datum normal")?;
        let n3 = unit(tertiary_normal, "tertiary datum normal")?;
        let names = ["primary datum", "secondary datum", "tertiary datum"];
        let ns = [n1, n2, n3];
        for (i, j) in [(0, 1), (0, 2), (1, 2)] {
            let angle = ns[i].cross(&ns[j]).norm().atan2(ns[i].dot(&ns[j]).abs());
            if angle < MIN_DATUM_ANGLE {
                return Err(GeometryError::ParallelNormals {
                    first: names[i],
                    second: names[j],
                    angle_rad: angle,
                    limit_rad: MIN_DATUM_ANGLE,
                });
            }
        }
        let points = [
            primary[0],
            primary[1],
            primary[2],
            secondary[0],
            secondary[1],
            tertiary,
        ];
        for p in &points {
            check_finite(p, "3-2-1 contact point")?;
        }
        // The primary contacts must span the plane (same test as Plane::through_points).
        if let Err(GeometryError::Collinear { ratio, limit, .. }) =
            Plane::through_points(&primary[0], &primary[1], &primary[2])
        {
            return Err(GeometryError::Collinear {
                what: "primary datum contact points",
                ratio,
                limit,
            });
        }
        let normals = [n1, n1, n1, n2, n2, n3];
        let condition_number = condition_number_321(&points, &normals)?;
        if condition_number > MAX_CONDITION_321 {
            return Err(GeometryError::IllConditioned {
                what: "3-2-1 datum scheme",
                condition_number,
                limit: MAX_CONDITION_321,
            });
        }
        Ok(Self {
            points,
            normals,
            condition_number,
        })
    }

    /// Nominal contact points (part frame, m), primary, secondary, tertiary.
    pub fn points(&self) -> &[Vector3<f64>; 6] {
        &self.points
    }

    /// Contact normals (part frame), one per point.
    pub fn normals(&self) -> &[Unit<Vector3<f64>>; 6] {
        &self.normals
    }

    /// 2-norm condition number of the scaled Jacobian (dimensionless, >= 1).
    pub fn condition_number(&self) -> f64 {
        self.condition_number
    }

    /// The undeviated target planes for the part at `pose`: through `pose * p_k` with normal
    /// `pose * n_k` (world frame).
    pub fn nominal_targets(&self, pose: &Pose) -> [Plane; 6] {
        std::array::from_fn(|k| {
            Plane::from_unit(
                pose.transform_point(&self.points[k]),
                Unit::new_unchecked(pose.transform_vector(&self.normals[k])),
            )
        })
    }
}

/// 2-norm condition number of the scaled 3-2-1 Jacobian `[((p_k - c) x n_k)/L, n_k]` (infinite
/// if singular). Rigid motions leave it unchanged, so part-frame or world data give the same.
pub fn condition_number_321(
    points: &[Vector3<f64>; 6],
    normals: &[Unit<Vector3<f64>>; 6],
) -> Result<f64, GeometryError> {
    let (c, l) = centroid_and_radius(points);
    if l == 0.0 {
        return Ok(f64::INFINITY);
    }
    let rows: [[f64; 6]; 6] = std::array::from_fn(|k| jacobian_row(&points[k], normals[k], &c, l));
    let j = Matrix6::from_fn(|k, col| rows[k][col]);
    let svd =
        j.try_svd(false, false, f64::EPSILON, 1000)
            .ok_or(GeometryError::DecompositionFailed {
                what: "3-2-1 conditioning",
            })?;
    let s = svd.singular_values;
    let (smax, smin) = (s.max(), s.min());
    Ok(if smin > 0.0 {
        smax / smin
    } else {
        f64::INFINITY
    })
}

/// Pose X of the part such that each contact point `points[k]` (part frame, m) lies on
/// `targets[k]` (world frame), found by Newton from `start` (normally the nominal pose).
///
/// Converges when every residual `m_k . (X p_k - q_k)` is at most [`TOLERANCE_321`] (raised to
/// 8 ulp of the coordinates for assemblies far from the origin). If `start` already satisfies
/// the constraints it is returned unchanged. `Err` on a singular Jacobian (pivot ratio below
/// [`MIN_PIVOT_RATIO_321`]) or no convergence in [`MAX_ITERATIONS_321`] iterations.
pub fn locate_321(
    points: &[Vector3<f64>; 6],
    targets: &[Plane; 6],
    start: &Pose,
) -> Result<Pose, GeometryError> {
    let mut pose = *start;
    let mut y = [Vector3::zeros(); 6];
    let mut r = [0.0; 6];
    let mut tol = TOLERANCE_321;
    let mut max_r = f64::INFINITY;
    for iter in 0..=MAX_ITERATIONS_321 {
        max_r = 0.0;
        let mut finite = true;
        for k in 0..6 {
            y[k] = pose.transform_point(&points[k]);
            r[k] = targets[k].signed_distance(&y[k]);
            max_r = max_r.max(r[k].abs());
            finite &= r[k].is_finite();
        }
        if !finite {
            return Err(GeometryError::NonFinite {
                what: "3-2-1 residual (contact points or start pose)",
            });
        }
        if iter == 0 {
            let scale = (0..6)
                .map(|k| y[k].amax().max(targets[k].point().amax()))
                .fold(0.0, f64::max);
            tol = tol.max(8.0 * f64::EPSILON * scale);
        }
        if max_r <= tol {
            return Ok(pose);
        }
        if iter == MAX_ITERATIONS_321 {
            break;
        }
        let (c, l) = centroid_and_radius(&y);
        let mut a = [[0.0; 7]; 6];
        for k in 0..6 {
            a[k][..6].copy_from_slice(&jacobian_row(&y[k], *targets[k].normal(), &c, l));
            a[k][6] = -r[k];
        }
        let d = solve6(&mut a).map_err(|pivot_ratio| GeometryError::Singular {
            what: "3-2-1 Jacobian",
            pivot_ratio,
            limit: MIN_PIVOT_RATIO_321,
        })?;
        let w = Vector3::new(d[0], d[1], d[2]) / l;
        let t = Vector3::new(d[3], d[4], d[5]);
        // Left update about c: y -> c + R(w) (y - c) + t.
        let step = Pose::from_rotation_vector(&w, c + t) * Pose::from_translation(-c);
        pose = step * pose;
    }
    Err(GeometryError::NotConverged {
        iterations: MAX_ITERATIONS_321,
        max_residual_m: max_r,
        tolerance_m: tol,
    })
}

/// Constraint residuals `m_k . (X p_k - q_k)` of a pose (m), for checks and diagnostics.
pub fn residuals_321(pose: &Pose, points: &[Vector3<f64>; 6], targets: &[Plane; 6]) -> [f64; 6] {
    std::array::from_fn(|k| targets[k].signed_distance(&pose.transform_point(&points[k])))
}

/// Scaled Jacobian row `[((y - c) x m) / L, m]` for contact `y` with target normal `m`.
fn jacobian_row(y: &Vector3<f64>, m: Unit<Vector3<f64>>, c: &Vector3<f64>, l: f64) -> [f64; 6] {
    let lever = (y - c).cross(&m) / l;
    [lever.x, lever.y, lever.z, m.x, m.y, m.z]
}

/// Centroid of the six points and their RMS distance from it (m).
fn centroid_and_radius(y: &[Vector3<f64>; 6]) -> (Vector3<f64>, f64) {
    let c = y.iter().sum::<Vector3<f64>>() / 6.0;
    let l = (y.iter().map(|p| (p - c).norm_squared()).sum::<f64>() / 6.0).sqrt();
    (c, l)
}

/// Solves the augmented 6x7 system in place by Gaussian elimination with partial pivoting.
/// `Err(pivot_ratio)` if the smallest/largest |pivot| is below [`MIN_PIVOT_RATIO_321`].
fn solve6(a: &mut [[f64; 7]; 6]) -> Result<[f64; 6], f64> {
    let mut pmax: f64 = 0.0;
    let mut pmin = f64::INFINITY;
    for col in 0..6 {
        let mut best = col;
        for row in col + 1..6 {
            if a[row][col].abs() > a[best][col].abs() {
                best = row;
            }
        }
        a.swap(col, best);
        let piv = a[col][col];
        pmax = pmax.max(piv.abs());
        pmin = pmin.min(piv.abs());
        if piv.is_nan() || piv.abs() <= MIN_PIVOT_RATIO_321 * pmax {
            return Err(if pmax > 0.0 { pmin / pmax } else { 0.0 });
        }
        let pivot_row = a[col];
        for row in a.iter_mut().skip(col + 1) {
            let f = row[col] / piv;
            if f != 0.0 {
                for (x, p) in row[col..].iter_mut().zip(&pivot_row[col..]) {
                    *x -= f * p;
                }
            }
        }
    }
    if pmin < MIN_PIVOT_RATIO_321 * pmax {
        return Err(pmin / pmax);
    }
    let mut x = [0.0; 6];
    for row in (0..6).rev() {
        let mut s = a[row][6];
        for k in row + 1..6 {
            s -= a[row][k] * x[k];
        }
        x[row] = s / a[row][row];
    }
    Ok(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    /// A box-like part: primary z = 0 (3 pads), secondary y = 0 (2 pads), tertiary x = 0 (1 pad).
    fn block() -> Datums321 {
        Datums321::new(
            Vector3::z(),
            [
                Vector3::new(0.1, 0.1, 0.0),
                Vector3::new(0.9, 0.1, 0.0),
                Vector3::new(0.5, 0.6, 0.0),
            ],
            Vector3::y(),
            [Vector3::new(0.2, 0.0, 0.05), Vector3::new(0.8, 0.0, 0.05)],
            Vector3::x(),
            Vector3::new(0.0, 0.3, 0.05),
        )
        .unwrap()
    }

    fn nominal() -> Pose {
        Pose::from_deviation(0.0, 0.0, 0.3, 2.0, -1.0, 0.5)
    }

    fn max_abs(r: &[f64; 6]) -> f64 {
        r.iter().fold(0.0, |m: f64, x| m.max(x.abs()))
    }

    #[test]
    fn undeviated_targets_return_the_nominal_pose_exactly() {
        let d = block();
        let x0 = nominal();
        let x = locate_321(d.points(), &d.nominal_targets(&x0), &x0).unwrap();
        assert_eq!(x, x0);
    }

    // Replacing the primary target plane z = 0 by the plane through the origin tilted by alpha
    // about x tilts the part by exactly alpha. Hand derivation: the primary forces R e_z = m =
    // Rx(alpha) e_z; the two secondary pads (same height z = 0.05, different x) on y = 0 force
    // (R e_x)_y = 0, so R e_x = e_x and R = Rx(alpha). Then the secondary pads give
    // ty = 0.05 sin(alpha), the tertiary pad tx = 0, and m . t = 0 gives tz = tan(alpha) ty.
    #[test]
    fn tilted_primary_tilts_part_by_the_same_angle() {
        let d = block();
        let x0 = Pose::identity();
        let alpha = 2.5e-3;
        let tilt = Rotation3::from_axis_angle(&Vector3::x_axis(), alpha);
        let m = Unit::new_unchecked(tilt * Vector3::z());
        let mut targets = d.nominal_targets(&x0);
        for t in targets.iter_mut().take(3) {
            *t = Plane::from_unit(Vector3::zeros(), m);
        }
        let x = locate_321(d.points(), &targets, &x0).unwrap();
        assert!(max_abs(&residuals_321(&x, d.points(), &targets)) <= 1e-12);
        assert!((x.angle() - alpha).abs() < 1e-17, "angle {}", x.angle());
        assert!((x.rot() - tilt.matrix()).amax() < 2e-16);
        let ty = 0.05 * alpha.sin();
        let expect_t = Vector3::new(0.0, ty, alpha.tan() * ty);
        assert!((x.trans() - expect_t).amax() < 1e-17);
        // Angle between the part's primary normal and the untilted one is alpha.
        let n = x.transform_vector(&Vector3::z());
        assert!((n.cross(&Vector3::z()).norm().atan2(n.z) - alpha).abs() < 1e-17);
    }

    // Hand-derived case. Primary targets z = 0 (untouched), secondary targets y = a1, y = a2 at
    // the pads x1 = 0.2, x2 = 0.8, tertiary target x = a3 at pad (0, y3 = 0.3). The solution is
    // a rotation about z by theta with sin(theta) = (a2 - a1)/(x2 - x1), translation
    // ty = a1 - x1 sin(theta) - 0 and tx = a3 + y3 sin(theta), tz = 0, because the rotated pads
    // sit at y = x_i sin(theta) + ty and x = -y3 sin(theta) + tx.
    #[test]
    fn hand_derived_planar_case() {
        let d = block();
        let x0 = Pose::identity();
        let (a1, a2, a3) = (10e-6, 40e-6, -25e-6);
        let mut targets = d.nominal_targets(&x0);
        targets[3] = Plane::new(Vector3::new(0.0, a1, 0.0), Vector3::y()).unwrap();
        targets[4] = Plane::new(Vector3::new(0.0, a2, 0.0), Vector3::y()).unwrap();
        targets[5] = Plane::new(Vector3::new(a3, 0.0, 0.0), Vector3::x()).unwrap();
        let x = locate_321(d.points(), &targets, &x0).unwrap();
        let s = (a2 - a1) / 0.6;
        let theta = s.asin();
        let expect = Pose::from_rotation_vector(
            &Vector3::new(0.0, 0.0, theta),
            Vector3::new(a3 + 0.3 * s, a1 - 0.2 * s, 0.0),
        );
        assert!((x.rot() - expect.rot()).amax() < 2e-16);
        // Translation: rounding of the update about the contact centroid (~0.5 m) is ~1e-17 m.
        assert!((x.trans() - expect.trans()).amax() < 1e-16);
        assert!((x.angle() - theta).abs() < 1e-18);
    }

    // Random-ish deviations of every target (10 um offsets, 1 mrad tilts): all six constraints
    // hold to 1e-12 and the part moves by the order of the deviations.
    #[test]
    fn general_deviations_satisfy_all_constraints() {
        let d = block();
        let x0 = nominal();
        let mut targets = d.nominal_targets(&x0);
        for (k, t) in targets.iter_mut().enumerate() {
            let f = k as f64 + 1.0;
            let dev = Pose::from_deviation(
                1e-3 * (0.3 * f).sin(),
                1e-3 * (0.7 * f).cos(),
                1e-3 * (1.1 * f).sin(),
                1e-5 * (1.3 * f).cos(),
                1e-5 * (1.7 * f).sin(),
                1e-5 * (0.5 * f).cos(),
            );
            let local = t.point() + dev.trans();
            *t = Plane::from_unit(
                local,
                Unit::new_normalize(dev.rot() * t.normal().into_inner()),
            );
        }
        let x = locate_321(d.points(), &targets, &x0).unwrap();
        assert!(max_abs(&residuals_321(&x, d.points(), &targets)) <= 1e-12);
        let delta = x0.delta_local(&x);
        assert!(delta.rotation.amax() < 1e-3 && delta.translation.amax() < 1e-3);
    }

    // A large, far-from-origin assembly still converges to the residual floor.
    #[test]
    fn converges_far_from_origin() {
        let d = block();
        let x0 = Pose::from_deviation(0.2, -0.1, 1.0, 25.0, -12.0, 3.0);
        let mut targets = d.nominal_targets(&x0);
        targets[0] = Plane::from_unit(
            targets[0].point() + Vector3::new(0.0, 0.0, 3e-5),
            *targets[0].normal(),
        );
        let x = locate_321(d.points(), &targets, &x0).unwrap();
        assert!(max_abs(&residuals_321(&x, d.points(), &targets)) <= 1e-12);
    }

    #[test]
    fn bad_datum_geometry_is_rejected_with_its_conditioning() {
        // Collinear primary pads.
        let collinear = Datums321::new(
            Vector3::z(),
            [
                Vector3::new(0.0, 0.0, 0.0),
                Vector3::new(0.5, 0.0, 0.0),
                Vector3::new(1.0, 0.0, 0.0),
            ],
            Vector3::y(),
            [Vector3::new(0.2, 0.0, 0.05), Vector3::new(0.8, 0.0, 0.05)],
            Vector3::x(),
            Vector3::new(0.0, 0.3, 0.05),
        );
        assert!(matches!(collinear, Err(GeometryError::Collinear { .. })));
        // Tertiary normal parallel to the primary one.
        let parallel = Datums321::new(
            Vector3::z(),
            [
                Vector3::new(0.1, 0.1, 0.0),
                Vector3::new(0.9, 0.1, 0.0),
                Vector3::new(0.5, 0.6, 0.0),
            ],
            Vector3::y(),
            [Vector3::new(0.2, 0.0, 0.05), Vector3::new(0.8, 0.0, 0.05)],
            -Vector3::z(),
            Vector3::new(0.0, 0.3, 0.05),
        );
        assert!(matches!(
            parallel,
            Err(GeometryError::ParallelNormals { .. })
        ));
        // Non-parallel but coplanar normals: n3 = (0, 1, 1) lies in span(n1, n2), so no contact
        // fixes the x translation and the Jacobian is exactly singular.
        let coplanar = Datums321::new(
            Vector3::z(),
            [
                Vector3::new(0.1, 0.1, 0.0),
                Vector3::new(0.9, 0.1, 0.0),
                Vector3::new(0.5, 0.6, 0.0),
            ],
            Vector3::y(),
            [Vector3::new(0.2, 0.0, 0.05), Vector3::new(0.8, 0.0, 0.05)],
            Vector3::new(0.0, 1.0, 1.0),
            Vector3::new(0.0, 0.3, 0.05),
        );
        match coplanar {
            Err(GeometryError::IllConditioned {
                condition_number, ..
            }) => {
                assert!(condition_number > 1e12)
            }
            other => panic!("expected IllConditioned, got {other:?}"),
        }
        // Secondary pads one above the other (separation along the primary normal): rotation
        // about z is not fixed.
        let stacked = Datums321::new(
            Vector3::z(),
            [
                Vector3::new(0.1, 0.1, 0.0),
                Vector3::new(0.9, 0.1, 0.0),
                Vector3::new(0.5, 0.6, 0.0),
            ],
            Vector3::y(),
            [Vector3::new(0.5, 0.0, 0.02), Vector3::new(0.5, 0.0, 0.08)],
            Vector3::x(),
            Vector3::new(0.0, 0.3, 0.05),
        );
        assert!(matches!(stacked, Err(GeometryError::IllConditioned { .. })));
        assert!(block().condition_number() < 100.0);
    }

    #[test]
    fn singular_per_sample_solve_is_an_error() {
        let d = block();
        let x0 = Pose::identity();
        let mut targets = d.nominal_targets(&x0);
        // Deviate, and make the tertiary target parallel to the primary: x is unconstrained.
        targets[0] = Plane::from_unit(Vector3::new(0.0, 0.0, 1e-5), *targets[0].normal());
        targets[5] = Plane::new(*targets[5].point(), Vector3::z()).unwrap();
        assert!(matches!(
            locate_321(d.points(), &targets, &x0),
            Err(GeometryError::Singular { .. })
        ));
    }

    // Property (seeded): 500 random deviations of every target (offsets up to 0.1 mm, tilts up
    // to 2 mrad) all converge and satisfy the six constraints to 1e-12 m.
    #[test]
    fn random_deviations_always_satisfy_constraints() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(321);
        let d = block();
        let x0 = nominal();
        let nom = d.nominal_targets(&x0);
        for _ in 0..500 {
            let targets: [Plane; 6] = std::array::from_fn(|k| {
                let tilt = Vector3::from_fn(|_, _| rng.random_range(-2e-3..2e-3));
                let shift = Vector3::from_fn(|_, _| rng.random_range(-1e-4..1e-4));
                let n = crate::geometry::exp_so3(&tilt) * nom[k].normal().into_inner();
                Plane::from_unit(nom[k].point() + shift, Unit::new_normalize(n))
            });
            let x = locate_321(d.points(), &targets, &x0).unwrap();
            assert!(max_abs(&residuals_321(&x, d.points(), &targets)) <= 1e-12);
        }
    }

    // A NaN start is a NonFinite error, never a panic.
    #[test]
    fn non_finite_input_is_an_error() {
        let d = block();
        let x0 = Pose::from_translation(Vector3::new(f64::NAN, 0.0, 0.0));
        assert!(matches!(
            locate_321(d.points(), &d.nominal_targets(&Pose::identity()), &x0),
            Err(GeometryError::NonFinite { .. })
        ));
    }
}
