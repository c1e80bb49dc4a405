//! Exact rigid-body geometry of the tolerance engine: poses, locating schemes, best fit, measures.
//!
//! Parts are placed in the assembly by mating features: 3-2-1 locating against six target
//! planes ([`locate_321`]), face + hole + slot on two pins with float ([`locate_two_pin`]), a
//! single hole on a pin ([`hole_on_pin`]), or a best fit over N measured points ([`best_fit`]).
//! Each is a pure function from the (already deviated) mating geometry to the part's [`Pose`].
//!
//! Deviations are micrometres and milliradians, but nothing is linearised: rotations are exact
//! (Rodrigues with series coefficients near zero, `atan2` angles), and the 3-2-1 solve iterates
//! Newton to 1e-13 m. These functions run per Monte Carlo sample, so none of them allocates:
//! fixed-size nalgebra types, arrays, sums over caller slices. Validation that costs an SVD
//! (conditioning of a datum scheme) happens once, on the nominal geometry ([`Datums321::new`]).
//!
//! Units: m and rad throughout.

mod error;
mod fit;
mod locate321;
mod measure;
mod pins;
mod pose;
mod primitives;

pub use error::GeometryError;
pub(crate) use fit::{FAST_MAX_STEPS, FAST_MIN_GAP, FAST_RESIDUAL};
pub use fit::{MIN_SPREAD_RATIO, best_fit, best_fit_line, weighted_sum_squares};
pub use locate321::{
    Datums321, MAX_CONDITION_321, MAX_ITERATIONS_321, MIN_DATUM_ANGLE, MIN_PIVOT_RATIO_321,
    TOLERANCE_321, condition_number_321, locate_321, residuals_321,
};
pub use measure::{
    LINE_SPREAD_LIMIT, angle_between, centroid_scatter, distance_along, fitted_line_direction,
    fitted_plane_normal, misalignment_offset, offset_across_line, out_of_plane_angle,
    out_of_plane_distance, plane_through_points, signed_distance, spread_ratio,
};
pub use pins::{
    Hole, MIN_SLOT_ALIGNMENT, Pin, PlaneBasis, Slot, TwoPinBase, TwoPinFloat, TwoPinPart,
    clearance, hole_on_pin, in_plane_basis, lateral_clearance, locate_two_pin, radial_clearance,
    uniform_in_disc,
};
pub(crate) use pose::exp_so3_coefficients;
pub use pose::{Pose, PoseDelta, ROTATION_TOLERANCE, exp_so3, log_so3};
pub use primitives::{COLLINEAR_LIMIT, Line, Plane};
