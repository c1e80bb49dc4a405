//! Errors of the rigid-body geometry: every way a mating geometry can be invalid or unsolvable.
//!
//! The per-sample functions (locating, fitting) return these instead of panicking, so that the
//! Monte Carlo driver can count and report bad samples (an interference, a singular datum scheme)
//! with the numbers that explain them. Every message says what is wrong and what would be valid.

/// What went wrong in a geometric construction or a locating solve.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum GeometryError {
    /// An input number or vector is NaN or infinite.
    #[error("{what} is not finite; geometry inputs must be finite numbers (m, rad)")]
    NonFinite {
        /// Which input.
        what: &'static str,
    },
    /// A direction (normal, axis) has zero length.
    #[error("{what} has zero length; a direction must be a non-zero finite vector")]
    ZeroDirection {
        /// Which direction.
        what: &'static str,
    },
    /// A matrix offered as a rotation is not orthonormal with determinant +1.
    #[error(
        "matrix is not a rotation: max |R^T R - I| + |det R - 1| = {deviation:e}, allowed {limit:e}"
    )]
    NotARotation {
        /// Measured deviation from orthonormality plus |det - 1|.
        deviation: f64,
        /// Largest accepted deviation.
        limit: f64,
    },
    /// A size that must be strictly positive is not.
    #[error("{what} = {value} must be strictly positive")]
    NonPositive {
        /// Which size.
        what: &'static str,
        /// The rejected value (m).
        value: f64,
    },
    /// A hole or slot is smaller than its pin: the parts cannot be assembled.
    #[error(
        "interference: {feature} size {feature_size_m} m is smaller than pin diameter \
         {pin_diameter_m} m by {} m; a clearance fit needs feature size >= pin diameter",
        pin_diameter_m - feature_size_m
    )]
    Interference {
        /// "hole" or "slot".
        feature: &'static str,
        /// Hole diameter or slot width (m).
        feature_size_m: f64,
        /// Pin diameter (m).
        pin_diameter_m: f64,
    },
    /// A float offset lies outside the clearance the fit allows.
    #[error(
        "{feature} float {float_m} m exceeds the clearance {clearance_m} m; the float must lie \
         within (feature size - pin diameter) / 2"
    )]
    FloatOutsideClearance {
        /// "hole" or "slot".
        feature: &'static str,
        /// Magnitude of the requested float (m).
        float_m: f64,
        /// Radial (hole) or lateral (slot) clearance (m).
        clearance_m: f64,
    },
    /// An axis is parallel to the plane it should pierce.
    #[error(
        "{what} is parallel to the plane it must pierce (|cos| = {cos_angle:e}); the axis must \
         cross the plane"
    )]
    ParallelToPlane {
        /// Which axis.
        what: &'static str,
        /// |axis . normal| found.
        cos_angle: f64,
    },
    /// Two datum normals that must be non-parallel are (nearly) parallel.
    #[error(
        "{first} and {second} normals are parallel (angle {angle_rad:e} rad, need at least \
         {limit_rad:e} rad); the datums of a 3-2-1 scheme must be mutually non-parallel"
    )]
    ParallelNormals {
        /// First datum.
        first: &'static str,
        /// Second datum.
        second: &'static str,
        /// Angle between the normals, folded to [0, pi/2] (rad).
        angle_rad: f64,
        /// Smallest accepted angle (rad).
        limit_rad: f64,
    },
    /// Points that must span a plane (or space) are collinear or coincident.
    #[error(
        "{what} are collinear or coincident (spread ratio {ratio:e}, need more than {limit:e}); \
         give at least three points that do not lie on one line"
    )]
    Collinear {
        /// Which point set.
        what: &'static str,
        /// Measured spread ratio (0 for exactly collinear).
        ratio: f64,
        /// Smallest accepted ratio.
        limit: f64,
    },
    /// The scheme does not fix all six degrees of freedom well (checked once, on nominal data).
    #[error(
        "{what} is ill-conditioned: condition number {condition_number:e} exceeds {limit:e}; \
         check that the contact points are spread out and the datum normals span space"
    )]
    IllConditioned {
        /// Which scheme.
        what: &'static str,
        /// 2-norm condition number of the scaled Jacobian (infinite if exactly singular).
        condition_number: f64,
        /// Largest accepted condition number.
        limit: f64,
    },
    /// A per-sample linear solve met a (near) zero pivot: the configuration is singular.
    #[error(
        "{what} is singular: smallest/largest pivot = {pivot_ratio:e}, need more than {limit:e}; \
         the contact geometry does not fix all six degrees of freedom"
    )]
    Singular {
        /// Which solve.
        what: &'static str,
        /// Smallest over largest absolute pivot of the scaled Jacobian.
        pivot_ratio: f64,
        /// Smallest accepted ratio.
        limit: f64,
    },
    /// Newton's method did not reach the tolerance.
    #[error(
        "3-2-1 locating did not converge in {iterations} iterations: max residual \
         {max_residual_m:e} m, tolerance {tolerance_m:e} m; the targets are too far from the \
         start pose or inconsistent"
    )]
    NotConverged {
        /// Iterations performed.
        iterations: usize,
        /// Largest |constraint residual| at the end (m).
        max_residual_m: f64,
        /// Requested tolerance (m).
        tolerance_m: f64,
    },
    /// Two point lists that must pair up have different lengths.
    #[error("point lists differ in length ({from} vs {to}); best fit needs one target per point")]
    LengthMismatch {
        /// Length of the first list.
        from: usize,
        /// Length of the second list.
        to: usize,
    },
    /// Too few points for a best fit.
    #[error("best fit got {got} points with positive weight; it needs at least {min}")]
    TooFewPoints {
        /// Points given (with positive weight).
        got: usize,
        /// Minimum needed.
        min: usize,
    },
    /// A best-fit weight is negative or not finite.
    #[error("weight {index} = {value} is invalid; weights must be finite and >= 0")]
    InvalidWeight {
        /// Position in the weight list.
        index: usize,
        /// Rejected weight.
        value: f64,
    },
    /// The slot cannot reach its pin with the requested float.
    #[error(
        "slot cannot reach pin 2: required |cos| = {ratio} > 1; the pin spacing is shorter than \
         the slot's lateral offset from the hole"
    )]
    SlotUnreachable {
        /// The cosine that would be needed.
        ratio: f64,
    },
    /// A direction that must cross a line lies along it.
    #[error(
        "{what} lies along the reference line (|cos| = {cos_angle:e}); the offset from a line is \
         measured along the part of the normal across it, so the normal must not lie on the line"
    )]
    AlongLine {
        /// Which direction.
        what: &'static str,
        /// |direction . line| of the unit vectors.
        cos_angle: f64,
    },
    /// A matrix decomposition failed to converge (only with non-finite or absurd input).
    #[error("singular value decomposition did not converge in {what}")]
    DecompositionFailed {
        /// Which computation.
        what: &'static str,
    },
}
