//! Planes and lines: the feature shapes every locating scheme and measure is built from.
//!
//! Both carry a unit direction as an invariant (checked once at construction), so the per-sample
//! code can take dot products as distances in metres without renormalising.

use nalgebra::{Unit, Vector3};

use super::{GeometryError, Pose};

/// Smallest accepted `2 * area / longest_edge^2` for three points spanning a plane.
pub const COLLINEAR_LIMIT: f64 = 1e-12;

/// An oriented plane: a point on it (m) and a unit normal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    point: Vector3<f64>,
    normal: Unit<Vector3<f64>>,
}

impl Plane {
    /// Plane through `point` (m) with normal direction `normal` (any non-zero length).
    pub fn new(point: Vector3<f64>, normal: Vector3<f64>) -> Result<Self, GeometryError> {
        check_finite(&point, "plane point")?;
        Ok(Self {
            point,
            normal: unit(normal, "plane normal")?,
        })
    }

    /// Plane from an already unit normal (no checks beyond the `Unit` invariant).
    pub fn from_unit(point: Vector3<f64>, normal: Unit<Vector3<f64>>) -> Self {
        Self { point, normal }
    }

    /// Plane through three points (m), normal `(b - a) x (c - a)` normalised (right-hand rule on
    /// the order a, b, c), anchored at their centroid; `Err` if they are collinear.
    ///
    /// The cross product is taken at the vertex opposite the longest edge, which minimises its
    /// rounding error.
    pub fn through_points(
        a: &Vector3<f64>,
        b: &Vector3<f64>,
        c: &Vector3<f64>,
    ) -> Result<Self, GeometryError> {
        for p in [a, b, c] {
            check_finite(p, "plane point")?;
        }
        let (ab, bc, ca) = (b - a, c - b, a - c);
        let (lab, lbc, lca) = (ab.norm_squared(), bc.norm_squared(), ca.norm_squared());
        let longest = lab.max(lbc).max(lca);
        let cross = if longest == lbc {
            ab.cross(&(-ca))
        } else if longest == lca {
            bc.cross(&(-ab))
        } else {
            ca.cross(&(-bc))
        };
        let len = cross.norm();
        let ratio = if longest > 0.0 { len / longest } else { 0.0 };
        if ratio <= COLLINEAR_LIMIT {
            return Err(GeometryError::Collinear {
                what: "plane points",
                ratio,
                limit: COLLINEAR_LIMIT,
            });
        }
        Ok(Self {
            point: (a + b + c) / 3.0,
            normal: Unit::new_unchecked(cross / len),
        })
    }

    /// The anchor point on the plane (m).
    pub fn point(&self) -> &Vector3<f64> {
        &self.point
    }

    /// The unit normal.
    pub fn normal(&self) -> &Unit<Vector3<f64>> {
        &self.normal
    }

    /// Offset d in the plane equation `n . x = d` (m).
    pub fn offset(&self) -> f64 {
        self.normal.dot(&self.point)
    }

    /// Signed distance of `x` from the plane, positive on the normal's side (m).
    pub fn signed_distance(&self, x: &Vector3<f64>) -> f64 {
        self.normal.dot(&(x - self.point))
    }

    /// Orthogonal projection of `x` onto the plane (m).
    pub fn project(&self, x: &Vector3<f64>) -> Vector3<f64> {
        x - self.normal.into_inner() * self.signed_distance(x)
    }

    /// The same plane seen through `pose` (point and normal mapped).
    pub fn transformed(&self, pose: &Pose) -> Plane {
        Plane {
            point: pose.transform_point(&self.point),
            normal: Unit::new_unchecked(pose.transform_vector(&self.normal)),
        }
    }

    /// The same plane with the normal reversed.
    pub fn flipped(&self) -> Plane {
        Plane {
            point: self.point,
            normal: -self.normal,
        }
    }
}

/// A directed line (an axis of a hole, pin or slot): a point on it (m) and a unit direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Line {
    point: Vector3<f64>,
    dir: Unit<Vector3<f64>>,
}

impl Line {
    /// Line through `point` (m) along `dir` (any non-zero length).
    pub fn new(point: Vector3<f64>, dir: Vector3<f64>) -> Result<Self, GeometryError> {
        check_finite(&point, "axis point")?;
        Ok(Self {
            point,
            dir: unit(dir, "axis direction")?,
        })
    }

    /// A point on the line (m).
    pub fn point(&self) -> &Vector3<f64> {
        &self.point
    }

    /// The unit direction.
    pub fn dir(&self) -> &Unit<Vector3<f64>> {
        &self.dir
    }

    /// The same line seen through `pose`.
    pub fn transformed(&self, pose: &Pose) -> Line {
        Line {
            point: pose.transform_point(&self.point),
            dir: Unit::new_unchecked(pose.transform_vector(&self.dir)),
        }
    }

    /// Where the line pierces `plane` (m); `Err` if it is parallel to the plane within 1e-9.
    pub fn intersect_plane(
        &self,
        plane: &Plane,
        what: &'static str,
    ) -> Result<Vector3<f64>, GeometryError> {
        let cos = self.dir.dot(plane.normal());
        if cos.abs() <= 1e-9 {
            return Err(GeometryError::ParallelToPlane {
                what,
                cos_angle: cos.abs(),
            });
        }
        let s = -plane.signed_distance(&self.point) / cos;
        Ok(self.point + self.dir.into_inner() * s)
    }
}

/// Normalise `v`, rejecting zero or non-finite vectors.
pub(crate) fn unit(
    v: Vector3<f64>,
    what: &'static str,
) -> Result<Unit<Vector3<f64>>, GeometryError> {
    check_finite(&v, what)?;
    Unit::try_new(v, 0.0).ok_or(GeometryError::ZeroDirection { what })
}

/// Reject vectors with a NaN or infinite component.
pub(crate) fn check_finite(v: &Vector3<f64>, what: &'static str) -> Result<(), GeometryError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(GeometryError::NonFinite { what })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Plane z = 2 through three points: normal +z by the right-hand rule, offset 2,
    // distance of (0,0,5) is 3 (hand computation).
    #[test]
    fn plane_through_points_hand_case() {
        let p = Plane::through_points(
            &Vector3::new(0.0, 0.0, 2.0),
            &Vector3::new(1.0, 0.0, 2.0),
            &Vector3::new(0.0, 1.0, 2.0),
        )
        .unwrap();
        assert!((p.normal().into_inner() - Vector3::z()).amax() < 1e-16);
        assert!((p.offset() - 2.0).abs() < 1e-15);
        assert!((p.signed_distance(&Vector3::new(3.0, -4.0, 5.0)) - 3.0).abs() < 1e-15);
        assert!(
            (p.project(&Vector3::new(3.0, -4.0, 5.0)) - Vector3::new(3.0, -4.0, 2.0)).amax()
                < 1e-15
        );
        // Reversed order flips the normal.
        let q = Plane::through_points(
            &Vector3::new(0.0, 1.0, 2.0),
            &Vector3::new(1.0, 0.0, 2.0),
            &Vector3::new(0.0, 0.0, 2.0),
        )
        .unwrap();
        assert!((q.normal().into_inner() + Vector3::z()).amax() < 1e-16);
    }

    // The choice of vertex does not change orientation: all three cyclic orders agree.
    #[test]
    fn plane_orientation_independent_of_longest_edge() {
        let pts = [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(10.0, 0.0, 0.0),
            Vector3::new(0.5, 1.0, 0.0),
        ];
        for k in 0..3 {
            let p = Plane::through_points(&pts[k], &pts[(k + 1) % 3], &pts[(k + 2) % 3]).unwrap();
            assert!((p.normal().into_inner() - Vector3::z()).amax() < 1e-16);
        }
    }

    #[test]
    fn collinear_and_bad_inputs_are_errors() {
        let a = Vector3::new(0.0, 0.0, 0.0);
        let b = Vector3::new(1.0, 1.0, 1.0);
        let c = Vector3::new(2.0, 2.0, 2.0);
        assert!(matches!(
            Plane::through_points(&a, &b, &c),
            Err(GeometryError::Collinear { .. })
        ));
        assert!(matches!(
            Plane::through_points(&a, &a, &a),
            Err(GeometryError::Collinear { .. })
        ));
        assert!(matches!(
            Plane::new(a, Vector3::zeros()),
            Err(GeometryError::ZeroDirection { .. })
        ));
        assert!(matches!(
            Line::new(Vector3::new(f64::INFINITY, 0.0, 0.0), Vector3::x()),
            Err(GeometryError::NonFinite { .. })
        ));
    }

    // Line x = (1, 2, 0) + s (1, 0, 1)/sqrt2 pierces z = 3 at (4, 2, 3) (hand computation).
    #[test]
    fn line_plane_intersection() {
        let l = Line::new(Vector3::new(1.0, 2.0, 0.0), Vector3::new(1.0, 0.0, 1.0)).unwrap();
        let p = Plane::new(Vector3::new(0.0, 0.0, 3.0), Vector3::z()).unwrap();
        let x = l.intersect_plane(&p, "test axis").unwrap();
        assert!((x - Vector3::new(4.0, 2.0, 3.0)).amax() < 1e-15);
        let parallel = Line::new(Vector3::zeros(), Vector3::x()).unwrap();
        assert!(matches!(
            parallel.intersect_plane(&p, "test axis"),
            Err(GeometryError::ParallelToPlane { .. })
        ));
    }

    #[test]
    fn transformed_plane_keeps_distances() {
        let p = Plane::new(Vector3::new(0.0, 0.0, 1.0), Vector3::z()).unwrap();
        let pose = Pose::from_deviation(0.1, -0.2, 0.3, 1.0, 2.0, 3.0);
        let x = Vector3::new(0.3, 0.4, 1.7);
        let d0 = p.signed_distance(&x);
        let d1 = p
            .transformed(&pose)
            .signed_distance(&pose.transform_point(&x));
        assert!((d0 - d1).abs() < 1e-15);
        assert!((p.flipped().signed_distance(&x) + d0).abs() < 1e-16);
    }
}
