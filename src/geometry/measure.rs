//! Geometric measures evaluated per sample: distances, angles, and the out-of-plane
//! misalignment of the fourth track with respect to the plane of the other three.
//!
//! The panel's stiffness is only sensitive to the twist of its four supports (the misalignment of
//! the fourth attachment relative to the plane through the other three), so that is the measure
//! the jam analysis needs. Angles use `atan2(|a x b|, a . b)`, accurate at every angle, where
//! `acos` of a dot product loses half the digits for the microradian angles of a tolerance study.

use nalgebra::Vector3;

use super::{GeometryError, Plane};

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
}
