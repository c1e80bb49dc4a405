//! Rigid transforms (`Pose`) and the exact exponential / logarithm maps of rotations.
//!
//! Every part of an assembly is placed by a pose built from sampled deviations of micrometres and
//! milliradians. The deviations are applied exactly (no small-angle linearisation), and the maps
//! are written so that a rotation of 1e-9 rad keeps full relative precision: the Rodrigues
//! coefficients use their Taylor series near zero and the logarithm uses an `atan2` form.
//!
//! A pose is stored as a 3x3 rotation matrix and a translation (`x -> R x + t`); the matrix form
//! transforms a point in 9 multiplications and gives the Jacobians of the locating solvers directly.

use std::ops::Mul;

use nalgebra::{Matrix3, Rotation3, Unit, Vector3};

use super::GeometryError;

/// Largest deviation from orthonormality accepted by [`Pose::try_from_matrix`].
pub const ROTATION_TOLERANCE: f64 = 1e-9;

/// A rigid transform `x -> R x + t` (R a proper rotation, t in m).
///
/// Composition follows matrix order: `(a * b).transform_point(x) == a.transform_point(b.transform_point(x))`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    rot: Matrix3<f64>,
    trans: Vector3<f64>,
}

/// Difference between two poses as a rotation vector and a translation (see [`Pose::delta_world`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseDelta {
    /// Rotation vector (axis times angle, rad).
    pub rotation: Vector3<f64>,
    /// Translation (m).
    pub translation: Vector3<f64>,
}

impl Default for Pose {
    fn default() -> Self {
        Self::identity()
    }
}

impl Pose {
    /// The identity transform.
    pub fn identity() -> Self {
        Self {
            rot: Matrix3::identity(),
            trans: Vector3::zeros(),
        }
    }

    /// Pose from a nalgebra rotation and a translation (m); the rotation is trusted to be proper.
    pub fn from_parts(rot: &Rotation3<f64>, trans: Vector3<f64>) -> Self {
        Self {
            rot: *rot.matrix(),
            trans,
        }
    }

    /// Pose from a raw matrix, checked to be a proper rotation within [`ROTATION_TOLERANCE`].
    pub fn try_from_matrix(rot: Matrix3<f64>, trans: Vector3<f64>) -> Result<Self, GeometryError> {
        if !rot.iter().chain(trans.iter()).all(|x| x.is_finite()) {
            return Err(GeometryError::NonFinite {
                what: "pose matrix or translation",
            });
        }
        let ortho = (rot.transpose() * rot - Matrix3::identity()).amax();
        let deviation = ortho + (rot.determinant() - 1.0).abs();
        if deviation > ROTATION_TOLERANCE {
            return Err(GeometryError::NotARotation {
                deviation,
                limit: ROTATION_TOLERANCE,
            });
        }
        Ok(Self { rot, trans })
    }

    /// Pose from a matrix known to be a rotation (e.g. a product of rotations); no check.
    pub(crate) fn from_matrix_unchecked(rot: Matrix3<f64>, trans: Vector3<f64>) -> Self {
        Self { rot, trans }
    }

    /// Pure translation (m).
    pub fn from_translation(trans: Vector3<f64>) -> Self {
        Self {
            rot: Matrix3::identity(),
            trans,
        }
    }

    /// Rotation by the rotation vector `w` (axis times angle, rad, exact Rodrigues), then
    /// translation by `trans` (m).
    pub fn from_rotation_vector(w: &Vector3<f64>, trans: Vector3<f64>) -> Self {
        Self {
            rot: exp_so3(w),
            trans,
        }
    }

    /// Small-deviation pose: exact rotations by `rx`, `ry`, `rz` (rad) about the fixed X, then Y,
    /// then Z axes (`R = Rz Ry Rx`), then translation by `(tx, ty, tz)` (m).
    pub fn from_deviation(rx: f64, ry: f64, rz: f64, tx: f64, ty: f64, tz: f64) -> Self {
        let (sx, cx) = rx.sin_cos();
        let (sy, cy) = ry.sin_cos();
        let (sz, cz) = rz.sin_cos();
        #[rustfmt::skip]
        let rot = Matrix3::new(
            cz * cy, cz * sy * sx - sz * cx, cz * sy * cx + sz * sx,
            sz * cy, sz * sy * sx + cz * cx, sz * sy * cx - cz * sx,
            -sy,     cy * sx,                cy * cx,
        );
        Self {
            rot,
            trans: Vector3::new(tx, ty, tz),
        }
    }

    /// The rotation matrix R.
    pub fn rot(&self) -> &Matrix3<f64> {
        &self.rot
    }

    /// The translation t (m).
    pub fn trans(&self) -> &Vector3<f64> {
        &self.trans
    }

    /// `self` followed by `next`: the same as `next * self`.
    pub fn then(&self, next: &Pose) -> Pose {
        *next * *self
    }

    /// The inverse transform `x -> R^T (x - t)`.
    pub fn inverse(&self) -> Pose {
        let rt = self.rot.transpose();
        Pose {
            rot: rt,
            trans: -(rt * self.trans),
        }
    }

    /// Image of a point: `R p + t` (m).
    pub fn transform_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rot * p + self.trans
    }

    /// Image of a free vector (direction, displacement): `R v`.
    pub fn transform_vector(&self, v: &Vector3<f64>) -> Vector3<f64> {
        self.rot * v
    }

    /// Rotation vector of R (axis times angle, angle in [0, pi], rad).
    pub fn rotation_vector(&self) -> Vector3<f64> {
        log_so3(&self.rot)
    }

    /// Rotation angle of R in [0, pi] (rad), accurate for tiny angles.
    pub fn angle(&self) -> f64 {
        let (s, c) = sin_cos_of(&self.rot);
        s.atan2(c)
    }

    /// Unit rotation axis (right-handed with [`Pose::angle`]), `None` for the identity rotation.
    pub fn axis(&self) -> Option<Unit<Vector3<f64>>> {
        Unit::try_new(log_so3(&self.rot), 0.0)
    }

    /// World-frame difference: `D` with `to = D * self`, as (rotation vector, translation).
    ///
    /// D's translation is the displacement of the world origin; for a part far from the origin
    /// prefer [`Pose::delta_local`].
    pub fn delta_world(&self, to: &Pose) -> PoseDelta {
        let d = *to * self.inverse();
        PoseDelta {
            rotation: log_so3(&d.rot),
            translation: d.trans,
        }
    }

    /// Local-frame difference: `L` with `to = self * L`, as (rotation vector, translation), both
    /// expressed in `self`'s frame; L's translation is the move of the part origin.
    pub fn delta_local(&self, to: &Pose) -> PoseDelta {
        let l = self.inverse() * *to;
        PoseDelta {
            rotation: log_so3(&l.rot),
            translation: l.trans,
        }
    }
}

impl Mul for Pose {
    type Output = Pose;

    /// Composition: apply `rhs` first, then `self`.
    fn mul(self, rhs: Pose) -> Pose {
        Pose {
            rot: self.rot * rhs.rot,
            trans: self.rot * rhs.trans + self.trans,
        }
    }
}

/// Exact rotation matrix of the rotation vector `w` (Rodrigues), accurate for any angle.
///
/// `R = I + a [w]x + b [w]x^2` with `a = sin(t)/t`, `b = (1 - cos t)/t^2`, `t = |w|`; `b` is
/// evaluated as `(sin(t/2)/(t/2))^2 / 2` (no cancellation) and both by their Taylor series for
/// `t < 1e-4`, where the truncation error is below 1e-27.
pub fn exp_so3(w: &Vector3<f64>) -> Matrix3<f64> {
    let t2 = w.norm_squared();
    let (a, b) = exp_so3_coefficients(t2);
    let (x, y, z) = (w.x, w.y, w.z);
    // [w]x^2 = w w^T - t2 I
    #[rustfmt::skip]
    let r = Matrix3::new(
        1.0 - b * (y * y + z * z), b * x * y - a * z,         b * x * z + a * y,
        b * x * y + a * z,         1.0 - b * (x * x + z * z), b * y * z - a * x,
        b * x * z - a * y,         b * y * z + a * x,         1.0 - b * (x * x + y * y),
    );
    r
}

/// `(sin t, cos t)` of the rotation angle t of R: `|vee(R - R^T)| / 2` and `(tr R - 1) / 2`.
/// The coefficients `(sin t / t, (1 - cos t) / t^2)` of Rodrigues' formula for `t2 = t^2`.
///
/// Tolerance deviations are 1e-5..1e-2 rad: below 0.01 rad the series of sin(t)/t and
/// (1 - cos t)/t^2 to t^6 is exact to 3e-22 (next terms t^8/9! and t^8/10!), and needs no libm
/// call. (The lane kernel of the assembly evaluation has the same series inline.)
#[inline]
pub(crate) fn exp_so3_coefficients(t2: f64) -> (f64, f64) {
    if t2 < 1e-4 {
        (
            1.0 - t2 / 6.0 * (1.0 - t2 / 20.0 * (1.0 - t2 / 42.0)),
            0.5 - t2 / 24.0 * (1.0 - t2 / 30.0 * (1.0 - t2 / 56.0)),
        )
    } else {
        let t = t2.sqrt();
        let h = 0.5 * t;
        let sh = h.sin() / h;
        (t.sin() / t, 0.5 * sh * sh)
    }
}

fn sin_cos_of(r: &Matrix3<f64>) -> (f64, f64) {
    (skew_part(r).norm(), 0.5 * (r.trace() - 1.0))
}

/// `vee(R - R^T) / 2 = sin(t) * axis`.
fn skew_part(r: &Matrix3<f64>) -> Vector3<f64> {
    0.5 * Vector3::new(
        r[(2, 1)] - r[(1, 2)],
        r[(0, 2)] - r[(2, 0)],
        r[(1, 0)] - r[(0, 1)],
    )
}

/// Rotation vector (axis times angle in [0, pi], rad) of a rotation matrix: the inverse of
/// [`exp_so3`].
///
/// Angle from `atan2(sin, cos)` (accurate at every angle); axis from the skew part below pi/2
/// and from the symmetric part `(R + R^T)/2 - cos(t) I = (1 - cos t) a a^T` above, where the
/// skew part vanishes.
pub fn log_so3(r: &Matrix3<f64>) -> Vector3<f64> {
    let v = skew_part(r);
    let s = v.norm();
    let c = 0.5 * (r.trace() - 1.0);
    let theta = s.atan2(c);
    if c > 0.0 {
        if s == 0.0 {
            return Vector3::zeros();
        }
        // theta / s -> 1 as theta -> 0, evaluated without cancellation.
        return v * (theta / s);
    }
    let sym = 0.5 * (r + r.transpose()) - Matrix3::from_diagonal_element(c);
    let d = sym.diagonal();
    let i = d.imax();
    let col = sym.column(i).into_owned();
    let n = col.norm();
    if n == 0.0 {
        // Only for a non-rotation input; return the angle about an arbitrary axis.
        return Vector3::new(theta, 0.0, 0.0);
    }
    let mut axis = col / n;
    if axis.dot(&v) < 0.0 {
        axis = -axis;
    }
    axis * theta
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    // Closed form: rotation about z by t is [[c,-s,0],[s,c,0],[0,0,1]] (any textbook).
    #[test]
    fn rodrigues_matches_axis_rotation_closed_form() {
        for &t in &[
            0.0,
            1e-12,
            1e-9,
            1e-6,
            1e-4,
            2e-4,
            0.3,
            1.0,
            3.0,
            std::f64::consts::PI,
        ] {
            let r = exp_so3(&Vector3::new(0.0, 0.0, t));
            let (s, c) = t.sin_cos();
            let expect = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
            // A few ulp (the diagonal at pi is off by 2 ulp).
            assert!((r - expect).amax() < 1e-15, "t = {t}: {r} vs {expect}");
        }
    }

    // Against nalgebra's own axis-angle construction (independent implementation).
    #[test]
    fn rodrigues_matches_nalgebra_general_axis() {
        let axis = Unit::new_normalize(Vector3::new(0.3, -1.2, 0.7));
        for &t in &[1e-5, 0.01, 0.7, 2.5] {
            let r = exp_so3(&(axis.into_inner() * t));
            let expect = Rotation3::from_axis_angle(&axis, t);
            assert!((r - expect.matrix()).amax() < 1e-15, "t = {t}");
        }
    }

    // Tiny angles keep full relative precision: off-diagonal = sin(t) * axis_k, and the log
    // returns the input vector to 1e-15 relative.
    #[test]
    fn tiny_angles_round_trip_with_relative_precision() {
        let w = Vector3::new(3e-10, -7e-10, 2e-10);
        let r = exp_so3(&w);
        // R[1,0] - R[0,1] = 2 sin(t)/t * wz; sin(t)/t = 1 to 1e-19 here.
        assert!(rel(r[(1, 0)] - r[(0, 1)], 2.0 * w.z) < 1e-15);
        let back = log_so3(&r);
        for k in 0..3 {
            assert!(rel(back[k], w[k]) < 1e-15, "component {k}");
        }
        let p = Pose::from_rotation_vector(&w, Vector3::zeros());
        assert!(rel(p.angle(), w.norm()) < 1e-15);
    }

    // The series branch (t < 0.01) and the trig branch agree at the switch point, and the
    // series matches the trigonometric Rodrigues formula across the tolerance range.
    #[test]
    fn series_and_trig_branches_agree() {
        let axis = Vector3::new(1.0, 2.0, -2.0) / 3.0;
        let below = exp_so3(&(axis * (1e-2 * (1.0 - 1e-14))));
        let above = exp_so3(&(axis * (1e-2 * (1.0 + 1e-14))));
        assert!((below - above).amax() < 1e-15);
        let unit = Unit::new_normalize(axis);
        for &t in &[3e-5, 1e-4, 1e-3, 4e-3, 9.9e-3] {
            let r = exp_so3(&(axis * t));
            let expect = Rotation3::from_axis_angle(&unit, t);
            assert!((r - expect.matrix()).amax() < 4e-16, "t = {t}");
        }
    }

    #[test]
    fn log_handles_angles_up_to_pi() {
        let axis = Vector3::new(-0.2, 0.5, 0.84).normalize();
        for &t in &[
            0.1,
            1.5,
            2.0,
            3.0,
            3.1,
            std::f64::consts::PI - 1e-6,
            std::f64::consts::PI,
        ] {
            let w = axis * t;
            let back = log_so3(&exp_so3(&w));
            if t < std::f64::consts::PI {
                assert!((back - w).amax() < 1e-9, "t = {t}: {back:?}");
            } else {
                // At pi the axis sign is arbitrary.
                assert!((back - w).amax() < 1e-9 || (back + w).amax() < 1e-9);
            }
        }
    }

    // from_deviation equals the product of the three elementary rotations, computed with
    // nalgebra's Rotation3::from_axis_angle.
    #[test]
    fn deviation_is_z_y_x_product() {
        let (rx, ry, rz) = (1e-3, -2e-3, 0.5e-3);
        let p = Pose::from_deviation(rx, ry, rz, 1e-6, 2e-6, -3e-6);
        let e = Rotation3::from_axis_angle(&Vector3::z_axis(), rz)
            * Rotation3::from_axis_angle(&Vector3::y_axis(), ry)
            * Rotation3::from_axis_angle(&Vector3::x_axis(), rx);
        assert!((p.rot() - e.matrix()).amax() < 1e-16);
        assert_eq!(*p.trans(), Vector3::new(1e-6, 2e-6, -3e-6));
    }

    #[test]
    fn compose_inverse_and_transform() {
        let a =
            Pose::from_rotation_vector(&Vector3::new(0.1, 0.2, -0.3), Vector3::new(1.0, 2.0, 3.0));
        let b = Pose::from_deviation(0.01, 0.02, 0.03, -0.5, 0.25, 4.0);
        let x = Vector3::new(0.7, -1.1, 2.3);
        let ab = a * b;
        assert!(
            (ab.transform_point(&x) - a.transform_point(&b.transform_point(&x))).amax() < 1e-15
        );
        assert_eq!(b.then(&a), ab);
        let id = a * a.inverse();
        assert!((id.rot() - Matrix3::identity()).amax() < 1e-15);
        assert!(id.trans().amax() < 1e-15);
        // A vector ignores translation.
        assert_relative_eq!(a.transform_vector(&x), a.rot() * x, epsilon = 0.0);
    }

    // Rotation about z by t, then translation d: the world delta has rotation vector (0,0,t)
    // and the local delta moves the origin by R^T d.
    #[test]
    fn deltas_recover_known_differences() {
        let base =
            Pose::from_rotation_vector(&Vector3::new(0.0, 0.3, 0.0), Vector3::new(5.0, 0.0, 0.0));
        let d =
            Pose::from_rotation_vector(&Vector3::new(0.0, 0.0, 2e-6), Vector3::new(1e-5, 0.0, 0.0));
        let moved = d * base;
        let dw = base.delta_world(&moved);
        // Matrix products round at 1e-16 absolute, which bounds the recovered rotation vector.
        assert!((dw.rotation - Vector3::new(0.0, 0.0, 2e-6)).amax() < 5e-16);
        assert!((dw.translation - Vector3::new(1e-5, 0.0, 0.0)).amax() < 1e-15);
        let l =
            Pose::from_rotation_vector(&Vector3::new(1e-6, 0.0, 0.0), Vector3::new(0.0, 3e-6, 0.0));
        let moved_local = base * l;
        let dl = base.delta_local(&moved_local);
        assert!((dl.rotation - Vector3::new(1e-6, 0.0, 0.0)).amax() < 5e-16);
        assert!((dl.translation - Vector3::new(0.0, 3e-6, 0.0)).amax() < 1e-15);
    }

    #[test]
    fn axis_and_angle() {
        let p = Pose::from_rotation_vector(&Vector3::new(0.0, -0.4, 0.0), Vector3::zeros());
        assert!((p.angle() - 0.4).abs() < 1e-15);
        let a = p.axis().unwrap();
        assert!((a.into_inner() - Vector3::new(0.0, -1.0, 0.0)).amax() < 1e-15);
        assert!(Pose::identity().axis().is_none());
    }

    #[test]
    fn try_from_matrix_validates() {
        let good = exp_so3(&Vector3::new(0.2, 0.1, 0.0));
        assert!(Pose::try_from_matrix(good, Vector3::zeros()).is_ok());
        let mut bad = good;
        bad[(0, 0)] += 1e-6;
        assert!(matches!(
            Pose::try_from_matrix(bad, Vector3::zeros()),
            Err(GeometryError::NotARotation { .. })
        ));
        let reflection = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
        assert!(Pose::try_from_matrix(reflection, Vector3::zeros()).is_err());
        let nan = Vector3::new(f64::NAN, 0.0, 0.0);
        assert!(matches!(
            Pose::try_from_matrix(good, nan),
            Err(GeometryError::NonFinite { .. })
        ));
    }
}
