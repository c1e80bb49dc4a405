//! Geometric measures evaluated per sample: distances, angles, and the misalignment of one track
//! with respect to the others.
//!
//! The panel's stiffness is only sensitive to the twist of its supports (the misalignment of one
//! attachment relative to the reference the others define), so that is the measure the jam
//! analysis needs. The reference of a track misalignment ([`misalignment_offset`]):
//!
//! - three other tracks not on one line: the plane through their points;
//! - four or more others not on one line: their best-fit plane (total least squares: through
//!   the centroid, normal along the scatter matrix's eigenvector of the smallest eigenvalue);
//! - two others, or others on one line (spread ratio at most [`LINE_SPREAD_LIMIT`]): the line
//!   through them (the best-fit line for three or more: through the centroid along the
//!   eigenvector of the largest eigenvalue). The offset from a line is measured along the part of
//!   the track normal `n` across the line, `m = n - (n . u) u` for the unit line direction u,
//!   normalised: the signed distance of the point from the plane that contains the line and is
//!   perpendicular to `m` (for tracks along x on a spanwise line with normal z: the height of the
//!   point above the line).
//!
//! Every offset is oriented with the given normal (positive on its side). Angles use
//! `atan2(|a x b|, a . b)`, accurate at every angle, where `acos` of a dot product loses half the
//! digits for the microradian angles of a tolerance study.

use nalgebra::{Matrix3, Vector3};

use super::{COLLINEAR_LIMIT, GeometryError, Plane};

/// Largest spread ratio ([`spread_ratio`]) at which the points of a misalignment reference are
/// taken as a line (about 1 mm off a line 1 km long, or 1 um over 1 m): below it a fitted plane's
/// tilt about the line would come from rounding and micrometre deviations, not from geometry.
pub const LINE_SPREAD_LIMIT: f64 = 1e-6;

/// Centroid (m) and scatter matrix `sum (p - c)(p - c)^T` (m^2) of points, the centroid being
/// their sum in order divided by their count; zeros for no points.
pub fn centroid_scatter(points: &[Vector3<f64>]) -> (Vector3<f64>, Matrix3<f64>) {
    if points.is_empty() {
        return (Vector3::zeros(), Matrix3::zeros());
    }
    let mut sum = Vector3::zeros();
    for p in points {
        sum += p;
    }
    let c = sum / points.len() as f64;
    let mut s = Matrix3::zeros();
    for p in points {
        let d = p - c;
        s += d * d.transpose();
    }
    (c, s)
}

/// Eigenvalues (clamped at 0, ascending) and unit eigenvectors (columns in the same order) of a
/// symmetric 3x3 matrix; `Err` if not finite.
fn sorted_eigen(s: &Matrix3<f64>) -> Result<([f64; 3], Matrix3<f64>), GeometryError> {
    if !s.iter().all(|x| x.is_finite()) {
        return Err(GeometryError::NonFinite {
            what: "reference points",
        });
    }
    let e = s.symmetric_eigen();
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| e.eigenvalues[a].total_cmp(&e.eigenvalues[b]));
    let values = order.map(|k| e.eigenvalues[k].max(0.0));
    let vectors = Matrix3::from_columns(&order.map(|k| e.eigenvectors.column(k).into_owned()));
    Ok((values, vectors))
}

/// Spread ratio of points from their scatter matrix: `sqrt(lambda_mid / lambda_max)`, about the
/// width of the point cloud over its length; 0 for coincident or collinear points.
pub fn spread_ratio(scatter: &Matrix3<f64>) -> Result<f64, GeometryError> {
    let (l, _) = sorted_eigen(scatter)?;
    Ok(if l[2] > 0.0 {
        (l[1] / l[2]).sqrt()
    } else {
        0.0
    })
}

/// Unit normal of the best-fit plane of points with this scatter matrix (the eigenvector of the
/// smallest eigenvalue), sign as the eigen solver gives it. `Err` if the points are collinear
/// (spread ratio at most [`COLLINEAR_LIMIT`]).
pub fn fitted_plane_normal(scatter: &Matrix3<f64>) -> Result<Vector3<f64>, GeometryError> {
    let (l, v) = sorted_eigen(scatter)?;
    let ratio = if l[2] > 0.0 {
        (l[1] / l[2]).sqrt()
    } else {
        0.0
    };
    if ratio <= COLLINEAR_LIMIT {
        return Err(GeometryError::Collinear {
            what: "reference plane points",
            ratio,
            limit: COLLINEAR_LIMIT,
        });
    }
    Ok(v.column(0).into_owned())
}

/// Unit direction of the best-fit line of points with this scatter matrix (the eigenvector of
/// the largest eigenvalue), sign as the eigen solver gives it. `Err` if the points coincide.
pub fn fitted_line_direction(scatter: &Matrix3<f64>) -> Result<Vector3<f64>, GeometryError> {
    let (l, v) = sorted_eigen(scatter)?;
    if l[2] <= 0.0 {
        return Err(GeometryError::Collinear {
            what: "reference line points (they coincide)",
            ratio: 0.0,
            limit: 0.0,
        });
    }
    Ok(v.column(2).into_owned())
}

/// Offset of `point` from the line through `on_line` along `dir` (any non-zero length), measured
/// along `m = up - (up . u) u` normalised (u the unit line direction), so positive on the side of
/// `up` (m). `Err` if `dir` is zero or `up` lies along the line.
pub fn offset_across_line(
    point: &Vector3<f64>,
    on_line: &Vector3<f64>,
    dir: &Vector3<f64>,
    up: &Vector3<f64>,
) -> Result<f64, GeometryError> {
    let uu = dir.norm_squared();
    if uu.is_nan() || uu <= 0.0 || uu.is_infinite() {
        return Err(GeometryError::ZeroDirection {
            what: "reference line",
        });
    }
    let m = up - dir * (up.dot(dir) / uu);
    let mm = m.norm_squared();
    let cos = up.dot(dir).abs() / (uu.sqrt() * up.norm());
    if mm.is_nan() || mm <= 0.0 || cos >= 1.0 - 1e-12 {
        return Err(GeometryError::AlongLine {
            what: "track normal",
            cos_angle: cos,
        });
    }
    Ok(m.dot(&(point - on_line)) / mm.sqrt())
}

/// Misalignment offset of `point` from the reference of the `others` (see the module doc),
/// oriented with `up` (m): `line` false for the plane through three others or the best-fit plane
/// of more, true for the line through two others or the best-fit line of more.
pub fn misalignment_offset(
    others: &[Vector3<f64>],
    point: &Vector3<f64>,
    up: &Vector3<f64>,
    line: bool,
) -> Result<f64, GeometryError> {
    let min = if line { 2 } else { 3 };
    if others.len() < min {
        return Err(GeometryError::TooFewPoints {
            got: others.len(),
            min,
        });
    }
    if line {
        let (c, dir) = if others.len() == 2 {
            (others[0], others[1] - others[0])
        } else {
            let (c, s) = centroid_scatter(others);
            (c, fitted_line_direction(&s)?)
        };
        return offset_across_line(point, &c, &dir, up);
    }
    let (c, n) = if others.len() == 3 {
        let p = Plane::through_points(&others[0], &others[1], &others[2])?;
        (*p.point(), p.normal().into_inner())
    } else {
        let (c, s) = centroid_scatter(others);
        (c, fitted_plane_normal(&s)?)
    };
    let d = n.dot(&(point - c));
    Ok(if n.dot(up) < 0.0 { -d } else { d })
}

/// Signed distance of `point` from `plane`, positive on the normal's side (m).
pub fn signed_distance(point: &Vector3<f64>, plane: &Plane) -> f64 {
    plane.signed_distance(point)
}

/// Distance from `a` to `b` measured along `dir` (m): `dir . (b - a) / |dir|`; 0 if `dir` is
/// zero.
pub fn distance_along(a: &Vector3<f64>, b: &Vector3<f64>, dir: &Vector3<f64>) -> f64 {
    let n = dir.norm();
    if n == 0.0 { 0.0 } else { dir.dot(&(b - a)) / n }
}

/// Angle between two vectors in [0, pi] (rad), `atan2(|a x b|, a . b)`; 0 if either is zero.
pub fn angle_between(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    a.cross(b).norm().atan2(a.dot(b))
}

/// Plane through three points: (unit normal by the right-hand rule on a, b, c; offset d of
/// `n . x = d`, m). `Err` if the points are collinear.
pub fn plane_through_points(
    a: &Vector3<f64>,
    b: &Vector3<f64>,
    c: &Vector3<f64>,
) -> Result<(Vector3<f64>, f64), GeometryError> {
    let p = Plane::through_points(a, b, c)?;
    Ok((p.normal().into_inner(), p.offset()))
}

/// Signed distance of `d` from the plane through `a, b, c` (m, positive on the side of
/// `(b - a) x (c - a)`). `Err` if `a, b, c` are collinear.
pub fn out_of_plane_distance(
    a: &Vector3<f64>,
    b: &Vector3<f64>,
    c: &Vector3<f64>,
    d: &Vector3<f64>,
) -> Result<f64, GeometryError> {
    Ok(Plane::through_points(a, b, c)?.signed_distance(d))
}

/// Out-of-plane misalignment of `d` as an angle (rad): `atan2(h, lever_arm)` with h the signed
/// out-of-plane distance and `lever_arm` (m, > 0) the in-plane distance over which it acts.
pub fn out_of_plane_angle(
    a: &Vector3<f64>,
    b: &Vector3<f64>,
    c: &Vector3<f64>,
    d: &Vector3<f64>,
    lever_arm: f64,
) -> Result<f64, GeometryError> {
    if !lever_arm.is_finite() {
        return Err(GeometryError::NonFinite { what: "lever arm" });
    }
    if lever_arm <= 0.0 {
        return Err(GeometryError::NonPositive {
            what: "lever arm",
            value: lever_arm,
        });
    }
    Ok(out_of_plane_distance(a, b, c, d)?.atan2(lever_arm))
}

#[cfg(test)]
mod tests {
    use super::*;

    // Vectors 1e-9 rad apart: atan2 gives the angle to 1e-15 relative, acos(dot) would give
    // either 0 or about 1.5e-8 (sqrt(2 eps)), both wrong (closed form: angle of (1, t) is atan t).
    #[test]
    fn tiny_angle_is_accurate() {
        let t = 1e-9;
        let a = Vector3::new(1.0, 0.0, 0.0);
        let b = Vector3::new(1.0, t, 0.0);
        let got = angle_between(&a, &b);
        assert!((got - t.atan()).abs() < 1e-24);
        let naive = (a.dot(&b) / (a.norm() * b.norm())).acos();
        assert!((naive - t).abs() > 1e-10);
        assert!((angle_between(&a, &(-a)) - std::f64::consts::PI).abs() < 1e-15);
        assert!(
            (angle_between(&a, &Vector3::new(0.0, 0.0, 3.0)) - std::f64::consts::FRAC_PI_2).abs()
                < 1e-15
        );
        assert_eq!(angle_between(&a, &Vector3::zeros()), 0.0);
    }

    #[test]
    fn distances() {
        let plane = Plane::new(Vector3::new(0.0, 0.0, 1.0), Vector3::new(0.0, 0.0, 2.0)).unwrap();
        assert!((signed_distance(&Vector3::new(5.0, 5.0, 0.25), &plane) + 0.75).abs() < 1e-16);
        let a = Vector3::new(1.0, 2.0, 3.0);
        let b = Vector3::new(4.0, 6.0, 3.0);
        assert!((distance_along(&a, &b, &Vector3::new(3.0, 4.0, 0.0)) - 5.0).abs() < 1e-15);
        assert!((distance_along(&a, &b, &Vector3::new(0.0, -2.0, 0.0)) + 4.0).abs() < 1e-15);
    }

    // Plane x + y + z = 1 through its axis intercepts: normal (1,1,1)/sqrt3, offset 1/sqrt3.
    #[test]
    fn plane_through_intercepts() {
        let (n, d) = plane_through_points(&Vector3::x(), &Vector3::y(), &Vector3::z()).unwrap();
        let s = 1.0 / 3f64.sqrt();
        assert!((n - Vector3::new(s, s, s)).amax() < 1e-16);
        assert!((d - s).abs() < 4e-16);
    }

    // Four track points of a 2 m x 1 m panel with the fourth corner raised by h = 0.5 mm: the
    // distance is h (plane z = 0 through the other three), the angle over a 1 m arm atan(h/1 m).
    #[test]
    fn fourth_point_misalignment() {
        let h = 0.5e-3;
        let a = Vector3::new(0.0, 0.0, 0.0);
        let b = Vector3::new(2.0, 0.0, 0.0);
        let c = Vector3::new(0.0, 1.0, 0.0);
        let d = Vector3::new(2.0, 1.0, h);
        assert!((out_of_plane_distance(&a, &b, &c, &d).unwrap() - h).abs() < 1e-18);
        let angle = out_of_plane_angle(&a, &b, &c, &d, 1.0).unwrap();
        assert!((angle - h.atan()).abs() < 1e-18);
        assert!(matches!(
            out_of_plane_angle(&a, &b, &c, &d, 0.0),
            Err(GeometryError::NonPositive { .. })
        ));
        assert!(matches!(
            out_of_plane_distance(&a, &b, &(b * 2.0), &d),
            Err(GeometryError::Collinear { .. })
        ));
    }

    // Five points on the plane z = c + a x + b y (spread over 3 m x 1 m) and a sixth h above it
    // vertically: the best-fit plane is that plane, and the offset is the distance
    // h / sqrt(1 + a^2 + b^2), positive on the side of the normal given (z up), negative with
    // the normal reversed.
    #[test]
    fn fitted_plane_offset_is_the_distance_to_the_plane() {
        let (a, b, c, h) = (0.01, -0.02, 0.3, 2e-4);
        let z = |x: f64, y: f64| c + a * x + b * y;
        let others: Vec<_> = [(0.0, 0.0), (3.0, 0.0), (3.0, 1.0), (0.0, 1.0), (1.5, 0.4)]
            .iter()
            .map(|&(x, y)| Vector3::new(x, y, z(x, y)))
            .collect();
        let p = Vector3::new(1.0, 0.7, z(1.0, 0.7) + h);
        let want = h / (1.0 + a * a + b * b).sqrt();
        let got = misalignment_offset(&others, &p, &Vector3::z(), false).unwrap();
        assert!((got - want).abs() < 1e-15, "{got:e} vs {want:e}");
        let down = misalignment_offset(&others, &p, &-Vector3::z(), false).unwrap();
        assert!((down + want).abs() < 1e-15);
        // Three others: the plane through them, as `out_of_plane_distance` with the normal
        // oriented up.
        let three = misalignment_offset(&others[..3], &p, &Vector3::z(), false).unwrap();
        let d = out_of_plane_distance(&others[0], &others[1], &others[2], &p).unwrap();
        assert_eq!(three, d);
        assert!((three - want).abs() < 1e-15);
    }

    // Two others at y = 0.3 and 2.7 m with heights h1, h3 (the three-track flap's outer tracks),
    // the measured point at y = 1.5 m with height h2 and any chordwise shift: the offset is the
    // distance from the line in the y-z plane, (2.4 (h2 - h1) - 1.2 (h3 - h1)) / sqrt(2.4^2 +
    // (h3 - h1)^2); a chordwise (x) shift of the point does not count, the normal z made
    // perpendicular to the line is the direction measured.
    #[test]
    fn offset_from_a_line_of_two_tracks() {
        let (h1, h2, h3): (f64, f64, f64) = (1e-4, -3e-4, 5e-4);
        let others = [
            Vector3::new(0.45, 0.3, -0.12 + h1),
            Vector3::new(0.45, 2.7, -0.12 + h3),
        ];
        let want =
            (2.4 * (h2 - h1) - 1.2 * (h3 - h1)) / (2.4f64.powi(2) + (h3 - h1).powi(2)).sqrt();
        for dx in [0.0, 2e-3, -0.05] {
            let p = Vector3::new(0.45 + dx, 1.5, -0.12 + h2);
            let got = misalignment_offset(&others, &p, &Vector3::z(), true).unwrap();
            assert!((got - want).abs() < 1e-15, "{got:e} vs {want:e}");
        }
        // Three or more collinear others: the best-fit line, the same line.
        let mut more = others.to_vec();
        more.push(others[0] + (others[1] - others[0]) * 0.25);
        let p = Vector3::new(0.45, 1.5, -0.12 + h2);
        let got = misalignment_offset(&more, &p, &Vector3::z(), true).unwrap();
        assert!((got - want).abs() < 1e-15, "{got:e} vs {want:e}");
        // The normal along the line has nothing across it.
        assert!(matches!(
            misalignment_offset(&others, &p, &Vector3::new(0.0, 2.4, h3 - h1), true),
            Err(GeometryError::AlongLine { .. })
        ));
        assert!(matches!(
            misalignment_offset(&others[..1], &p, &Vector3::z(), true),
            Err(GeometryError::TooFewPoints { got: 1, min: 2 })
        ));
        assert!(matches!(
            misalignment_offset(&more, &p, &Vector3::z(), false),
            Err(GeometryError::Collinear { .. })
        ));
    }

    // Rectangle corners (+-L, +-W, 0): scatter diag(4 L^2, 4 W^2, 0), spread ratio W / L; points
    // on a line have a ratio below the line limit.
    #[test]
    fn spread_ratio_of_a_rectangle_and_a_line() {
        let (l, w) = (1.5, 0.3);
        let pts: Vec<_> = [(-l, -w), (l, -w), (l, w), (-l, w)]
            .iter()
            .map(|&(x, y)| Vector3::new(x, y, 0.0) + Vector3::new(0.2, 1.0, -0.1))
            .collect();
        let (c, s) = centroid_scatter(&pts);
        assert!((c - Vector3::new(0.2, 1.0, -0.1)).amax() < 1e-15);
        assert!((spread_ratio(&s).unwrap() - w / l).abs() < 1e-15);
        let line: Vec<_> = (0..4)
            .map(|k| Vector3::new(0.45, 0.3 + 0.8 * k as f64, -0.12))
            .collect();
        let (_, s) = centroid_scatter(&line);
        assert!(spread_ratio(&s).unwrap() <= LINE_SPREAD_LIMIT);
        let d = fitted_line_direction(&s).unwrap();
        assert!((d.y.abs() - 1.0).abs() < 1e-15);
    }
}
