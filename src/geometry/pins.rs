//! Hole-on-pin and slot-on-pin locating with float: the usual way flap fittings, track supports
//! and tools are pinned to one another.
//!
//! A hole of diameter D on a pin of diameter d <= D can sit anywhere within a radial clearance of
//! (D - d)/2: the *float*, sampled by the caller (uniform in the disc with [`uniform_in_disc`],
//! or biased when fitters push parts one way). A slot on a pin floats only across its width.
//!
//! Model (short-hole, stated once here for every function): the part already lies on a contact
//! face; a hole or slot engages its pin where the feature's axis and the pin's axis pierce that
//! face, and the float is the in-face offset of the feature's piercing point from the pin's
//! ("feature minus pin"). Pin tilt relative to the hole does not reduce the clearance.
//!
//! [`locate_two_pin`] is the common two-pin scheme: primary face (plane contact) + round hole on
//! pin 1 (fixes the in-face position) + slot on pin 2 (fixes the in-face rotation). It is solved
//! in closed form: align the face normals with the minimal exact rotation, place the hole, then
//! turn about the face normal until pin 2 sits at the requested lateral offset in the slot.

use nalgebra::{Matrix3, Unit, Vector2, Vector3};

use super::pose::exp_so3;
use super::primitives::unit;
use super::{GeometryError, Line, Plane, Pose};

/// Relative slack allowed on the float magnitude (rounding of `uniform_in_disc` at the rim).
const FLOAT_SLACK: f64 = 1e-12;
/// Smallest accepted |cos| between the slot's length direction and the hole-to-slot line.
pub const MIN_SLOT_ALIGNMENT: f64 = 0.1;

/// A round hole (in the part frame): axis and diameter (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hole {
    axis: Line,
    diameter: f64,
}

/// A round pin (on the base, world frame): axis and diameter (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pin {
    axis: Line,
    diameter: f64,
}

/// A straight slot (in the part frame): depth axis through its centre, length direction and
/// width (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Slot {
    axis: Line,
    length_dir: Unit<Vector3<f64>>,
    width: f64,
}

fn check_size(value: f64, what: &'static str) -> Result<f64, GeometryError> {
    if !value.is_finite() {
        Err(GeometryError::NonFinite { what })
    } else if value <= 0.0 {
        Err(GeometryError::NonPositive { what, value })
    } else {
        Ok(value)
    }
}

impl Hole {
    /// Hole along `axis` with diameter `diameter` (m, > 0).
    pub fn new(axis: Line, diameter: f64) -> Result<Self, GeometryError> {
        Ok(Self {
            axis,
            diameter: check_size(diameter, "hole diameter")?,
        })
    }

    /// The hole axis.
    pub fn axis(&self) -> &Line {
        &self.axis
    }

    /// The diameter (m).
    pub fn diameter(&self) -> f64 {
        self.diameter
    }
}

impl Pin {
    /// Pin along `axis` with diameter `diameter` (m, > 0).
    pub fn new(axis: Line, diameter: f64) -> Result<Self, GeometryError> {
        Ok(Self {
            axis,
            diameter: check_size(diameter, "pin diameter")?,
        })
    }

    /// The pin axis.
    pub fn axis(&self) -> &Line {
        &self.axis
    }

    /// The diameter (m).
    pub fn diameter(&self) -> f64 {
        self.diameter
    }
}

impl Slot {
    /// Slot with depth axis `axis`, length direction `length_dir` (made perpendicular to the
    /// axis; must not be parallel to it) and width `width` (m, > 0).
    pub fn new(axis: Line, length_dir: Vector3<f64>, width: f64) -> Result<Self, GeometryError> {
        let a = axis.dir();
        let along = unit(length_dir, "slot length direction")?;
        let perp = along.into_inner() - a.into_inner() * a.dot(&along);
        if perp.norm() <= 1e-9 {
            return Err(GeometryError::ParallelToPlane {
                what: "slot length direction (parallel to the slot axis)",
                cos_angle: a.dot(&along).abs(),
            });
        }
        Ok(Self {
            axis,
            length_dir: Unit::new_normalize(perp),
            width: check_size(width, "slot width")?,
        })
    }

    /// The depth axis through the slot centre.
    pub fn axis(&self) -> &Line {
        &self.axis
    }

    /// Unit length direction (perpendicular to the axis).
    pub fn length_dir(&self) -> &Unit<Vector3<f64>> {
        &self.length_dir
    }

    /// The width (m).
    pub fn width(&self) -> f64 {
        self.width
    }
}

/// Float allowance `(feature_size - pin_diameter) / 2` (m); `Err(Interference)` if the feature
/// (hole diameter or slot width, m) is smaller than the pin.
pub fn clearance(
    feature_size: f64,
    pin_diameter: f64,
    feature: &'static str,
) -> Result<f64, GeometryError> {
    if feature_size < pin_diameter {
        return Err(GeometryError::Interference {
            feature,
            feature_size_m: feature_size,
            pin_diameter_m: pin_diameter,
        });
    }
    Ok(0.5 * (feature_size - pin_diameter))
}

/// Radial clearance of a hole on a pin (m): the radius of the float disc.
pub fn radial_clearance(hole: &Hole, pin: &Pin) -> Result<f64, GeometryError> {
    clearance(hole.diameter, pin.diameter, "hole")
}

/// Lateral clearance of a slot on a pin (m): the float range is `[-c, c]`.
pub fn lateral_clearance(slot: &Slot, pin: &Pin) -> Result<f64, GeometryError> {
    clearance(slot.width, pin.diameter, "slot")
}

/// Maps two uniforms `u1, u2` in [0, 1) to a point uniform in the disc of radius `radius` (m):
/// `r = radius * sqrt(u1)`, angle `2 pi u2` (exact inverse-CDF map, area fraction = u1).
pub fn uniform_in_disc(radius: f64, u1: f64, u2: f64) -> Vector2<f64> {
    let r = radius * u1.sqrt();
    let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
    Vector2::new(r * c, r * s)
}

/// Two orthonormal directions `(u, v)` spanning a plane.
pub type PlaneBasis = (Unit<Vector3<f64>>, Unit<Vector3<f64>>);

/// Orthonormal in-plane basis `(u, v)` for float vectors: `u` is `reference` with its normal
/// component removed, `v = normal x u`; `Err` if `reference` is parallel to the normal.
pub fn in_plane_basis(
    normal: &Unit<Vector3<f64>>,
    reference: &Vector3<f64>,
) -> Result<PlaneBasis, GeometryError> {
    let perp = reference - normal.into_inner() * normal.dot(reference);
    if perp.norm().is_nan() || perp.norm() <= 1e-9 * reference.norm() {
        return Err(GeometryError::ZeroDirection {
            what: "float reference direction (zero, or parallel to the face normal)",
        });
    }
    let u = unit(perp, "float reference direction (in the face plane)")?;
    let v = Unit::new_normalize(normal.cross(&u));
    Ok((u, v))
}

fn check_float(float_m: f64, clearance_m: f64, feature: &'static str) -> Result<(), GeometryError> {
    if !float_m.is_finite() {
        return Err(GeometryError::NonFinite {
            what: "float vector",
        });
    }
    if float_m > clearance_m * (1.0 + FLOAT_SLACK) {
        return Err(GeometryError::FloatOutsideClearance {
            feature,
            float_m,
            clearance_m,
        });
    }
    Ok(())
}

/// Places a hole on a pin: translates `pose` (which already puts the part on the world contact
/// `face`) within that face so the hole's piercing point sits at the pin's piercing point plus
/// `float` (m, components along the [`in_plane_basis`] of `face` and `reference`). The rotation
/// is unchanged. `Err` on interference, float beyond the radial clearance, or an axis that does
/// not cross the face.
pub fn hole_on_pin(
    pose: &Pose,
    hole: &Hole,
    pin: &Pin,
    face: &Plane,
    reference: &Vector3<f64>,
    float: &Vector2<f64>,
) -> Result<Pose, GeometryError> {
    check_float(float.norm(), radial_clearance(hole, pin)?, "hole")?;
    let h = hole
        .axis
        .transformed(pose)
        .intersect_plane(face, "hole axis")?;
    let p = pin.axis.intersect_plane(face, "pin axis")?;
    let (u, v) = in_plane_basis(face.normal(), reference)?;
    let target = p + u.into_inner() * float.x + v.into_inner() * float.y;
    Ok(Pose::from_translation(target - h) * *pose)
}

/// Part side of a two-pin scheme (part frame): contact face, round hole, slot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwoPinPart {
    face: Plane,
    hole: Hole,
    slot: Slot,
    hole_point: Vector3<f64>,
    slot_point: Vector3<f64>,
    slot_dir: Unit<Vector3<f64>>,
}

impl TwoPinPart {
    /// Validates the part features: hole and slot axes must cross the face at distinct points,
    /// and the slot must point roughly along the hole-to-slot line (|cos| >= [`MIN_SLOT_ALIGNMENT`]),
    /// otherwise it does not fix the rotation.
    pub fn new(face: Plane, hole: Hole, slot: Slot) -> Result<Self, GeometryError> {
        let hole_point = hole.axis.intersect_plane(&face, "hole axis")?;
        let slot_point = slot.axis.intersect_plane(&face, "slot axis")?;
        let n = face.normal().into_inner();
        let slot_dir = unit(
            slot.length_dir.into_inner() - n * n.dot(&slot.length_dir),
            "slot length direction (in the face plane)",
        )?;
        let span = slot_point - hole_point;
        let len = span.norm();
        if len == 0.0 || (slot_dir.dot(&span) / len).abs() < MIN_SLOT_ALIGNMENT {
            return Err(GeometryError::Collinear {
                what: "hole and slot (coincident, or slot across the hole-to-slot line)",
                ratio: if len == 0.0 {
                    0.0
                } else {
                    (slot_dir.dot(&span) / len).abs()
                },
                limit: MIN_SLOT_ALIGNMENT,
            });
        }
        Ok(Self {
            face,
            hole,
            slot,
            hole_point,
            slot_point,
            slot_dir,
        })
    }

    /// The contact face (part frame).
    pub fn face(&self) -> &Plane {
        &self.face
    }

    /// The round hole (part frame).
    pub fn hole(&self) -> &Hole {
        &self.hole
    }

    /// The slot (part frame).
    pub fn slot(&self) -> &Slot {
        &self.slot
    }

    /// Where the hole axis pierces the face (part frame, m).
    pub fn hole_point(&self) -> &Vector3<f64> {
        &self.hole_point
    }

    /// Where the slot axis pierces the face (part frame, m).
    pub fn slot_point(&self) -> &Vector3<f64> {
        &self.slot_point
    }

    /// Unit slot length direction in the face plane (part frame).
    pub fn slot_dir(&self) -> &Unit<Vector3<f64>> {
        &self.slot_dir
    }
}

/// Base side of a two-pin scheme (world frame, deviations applied): contact face and two pins.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwoPinBase {
    face: Plane,
    pin1: Pin,
    pin2: Pin,
    pin1_point: Vector3<f64>,
    pin2_point: Vector3<f64>,
}

impl TwoPinBase {
    /// Validates the base features: both pin axes must cross the face, at distinct points.
    pub fn new(face: Plane, pin1: Pin, pin2: Pin) -> Result<Self, GeometryError> {
        let pin1_point = pin1.axis.intersect_plane(&face, "pin 1 axis")?;
        let pin2_point = pin2.axis.intersect_plane(&face, "pin 2 axis")?;
        if pin1_point == pin2_point {
            return Err(GeometryError::Collinear {
                what: "pin 1 and pin 2 piercing points (coincident)",
                ratio: 0.0,
                limit: 0.0,
            });
        }
        Ok(Self {
            face,
            pin1,
            pin2,
            pin1_point,
            pin2_point,
        })
    }

    /// The contact face (world frame).
    pub fn face(&self) -> &Plane {
        &self.face
    }

    /// Pin 1, engaging the round hole.
    pub fn pin1(&self) -> &Pin {
        &self.pin1
    }

    /// Pin 2, engaging the slot.
    pub fn pin2(&self) -> &Pin {
        &self.pin2
    }

    /// Where pin 1 pierces the face (m).
    pub fn pin1_point(&self) -> &Vector3<f64> {
        &self.pin1_point
    }

    /// Where pin 2 pierces the face (m).
    pub fn pin2_point(&self) -> &Vector3<f64> {
        &self.pin2_point
    }
}

/// Sampled floats of a two-pin placement.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TwoPinFloat {
    /// Hole float (m): offset of the hole from pin 1 along (u, v), u from pin 1 towards pin 2
    /// in the base face, v = base face normal (as oriented like the part's) x u.
    pub hole: Vector2<f64>,
    /// Slot float (m): offset of the slot centreline from pin 2 along the part's
    /// `face_normal x slot_length_dir`.
    pub slot: f64,
}

/// Pose of a part located by face + hole on pin 1 + slot on pin 2, with the given floats.
///
/// `nominal` is the design pose: it chooses which way the faces mate (the part normal is mapped
/// to whichever sign of the base normal is nearer to its nominal image) and, of the two
/// rotations that put pin 2 at the slot offset, the one nearer to it. Exact for any deviation;
/// zero floats on an undeviated base return `nominal` to rounding. `Err` on interference, floats
/// beyond their clearances, or a slot that cannot reach pin 2.
pub fn locate_two_pin(
    part: &TwoPinPart,
    base: &TwoPinBase,
    float: &TwoPinFloat,
    nominal: &Pose,
) -> Result<Pose, GeometryError> {
    check_float(
        float.hole.norm(),
        radial_clearance(&part.hole, &base.pin1)?,
        "hole",
    )?;
    check_float(
        float.slot.abs(),
        lateral_clearance(&part.slot, &base.pin2)?,
        "slot",
    )?;
    // 1. Minimal exact rotation taking the part face normal onto the base face normal.
    let n0 = nominal.transform_vector(part.face.normal());
    let m = base.face.normal().into_inner();
    let m = if m.dot(&n0) >= 0.0 { m } else { -m };
    let r1 = align(&n0, &m) * nominal.rot();
    // 2. Part features rotated (not yet translated).
    let h = r1 * part.hole_point;
    let d = r1 * part.slot_point - h;
    let w0 = m.cross(&(r1 * part.slot_dir.into_inner()));
    let c0 = w0.dot(&d);
    // 3. Hole position: pin 1 plus the hole float in the face basis (u towards pin 2).
    let u = (base.pin2_point - base.pin1_point).normalize();
    let v = m.cross(&u);
    let a = base.pin1_point + u * float.hole.x + v * float.hole.y;
    // 4. Turn about m by theta so that pin 2 is at lateral offset `slot` from the slot line:
    //    R(theta) w0 . g = c0 - slot, g = P2 - A. With (s, c) the sine and cosine of the angle
    //    from g to w0 times |g|, theta = sign(s) (atan2(c, |s|) - asin(rho)), the nearer root,
    //    written without cancelling two angles near pi/2.
    let g = base.pin2_point - a;
    let gn = g.norm();
    let rho = (c0 - float.slot) / gn;
    if rho.is_nan() || rho.abs() > 1.0 {
        return Err(GeometryError::SlotUnreachable { ratio: rho.abs() });
    }
    let s = g.cross(&w0).dot(&m);
    let c = g.dot(&w0);
    let sigma = if s >= 0.0 { 1.0 } else { -1.0 };
    let theta = sigma * (c.atan2(s.abs()) - rho.asin());
    let rot = exp_so3(&(m * theta)) * r1;
    // A product of rotations is a rotation: no orthonormality check needed.
    Ok(Pose::from_matrix_unchecked(rot, a - rot * part.hole_point))
}

/// The minimal rotation taking unit `a` onto unit `b` (`a . b >= 0`): `I + K + K^2 / (1 + c)`
/// with `K = [a x b]x`, `c = a . b` (exact, no trigonometry).
fn align(a: &Vector3<f64>, b: &Vector3<f64>) -> Matrix3<f64> {
    let k = a.cross(b);
    let c = a.dot(b);
    let kx = k.cross_matrix();
    Matrix3::identity() + kx + kx * kx / (1.0 + c)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    const D_HOLE: f64 = 10.1e-3;
    const D_PIN: f64 = 10.0e-3;
    const W_SLOT: f64 = 10.3e-3;

    /// Part: face z = 0 (normal +z), hole at the origin, slot at (1, 0, 0) along x.
    fn part() -> TwoPinPart {
        let face = Plane::new(Vector3::zeros(), Vector3::z()).unwrap();
        let hole = Hole::new(Line::new(Vector3::zeros(), Vector3::z()).unwrap(), D_HOLE).unwrap();
        let slot = Slot::new(
            Line::new(Vector3::new(1.0, 0.0, 0.0), Vector3::z()).unwrap(),
            Vector3::x(),
            W_SLOT,
        )
        .unwrap();
        TwoPinPart::new(face, hole, slot).unwrap()
    }

    /// Base placed at `frame`: face z = 0 (normal -z, facing the part), pins 1 m apart.
    fn base(frame: &Pose) -> TwoPinBase {
        let face = Plane::new(Vector3::zeros(), -Vector3::z())
            .unwrap()
            .transformed(frame);
        let pin = |x: f64| {
            Pin::new(
                Line::new(Vector3::new(x, 0.0, 0.0), Vector3::z())
                    .unwrap()
                    .transformed(frame),
                D_PIN,
            )
            .unwrap()
        };
        TwoPinBase::new(face, pin(0.0), pin(1.0)).unwrap()
    }

    #[test]
    fn zero_float_returns_nominal_pose() {
        let x0 = Pose::from_deviation(0.2, -0.4, 1.1, 3.0, -2.0, 0.7);
        let x = locate_two_pin(&part(), &base(&x0), &TwoPinFloat::default(), &x0).unwrap();
        assert!((x.rot() - x0.rot()).amax() < 1e-15);
        assert!((x.trans() - x0.trans()).amax() < 1e-15);
    }

    // Slot float f with the pins 1 m apart: pin 2 is 1 m from the pivot (pin 1) and at lateral
    // distance f from the slot centreline through the pivot, so the part turns about the face
    // normal by exactly asin(f / 1 m) (right triangle with hypotenuse 1 m). Note atan(f / 1 m)
    // would be the answer if 1 m were measured along the slot; they differ by f^3/2 = 5e-13 rad.
    #[test]
    fn slot_float_rotates_by_asin_of_float_over_pin_spacing() {
        let f = 0.1e-3;
        let x = locate_two_pin(
            &part(),
            &base(&Pose::identity()),
            &TwoPinFloat {
                hole: Vector2::zeros(),
                slot: f,
            },
            &Pose::identity(),
        )
        .unwrap();
        let expect = f.asin();
        let w = x.rotation_vector();
        assert!((w.z - expect).abs() < 1e-19, "{} vs {}", w.z, expect);
        assert!(w.x.abs() < 1e-19 && w.y.abs() < 1e-19);
        assert!(x.trans().amax() < 1e-19);
        assert!((w.z - f.atan() - f.powi(3) / 2.0).abs() < 1e-19);
        // Independent check: pin 2's distance from the placed slot centreline is f.
        let w = Vector3::z().cross(&x.transform_vector(&Vector3::x()));
        let slot_centre = x.transform_point(&Vector3::new(1.0, 0.0, 0.0));
        let lateral = w.dot(&(slot_centre - Vector3::new(1.0, 0.0, 0.0)));
        assert!((lateral - f).abs() < 1e-19);
    }

    // Hole float (fx, fy), slot float 0: the hole sits at (fx, fy) and the slot centreline passes
    // through pin 2 at (1, 0), so the rotation is atan2(-fy, 1 - fx) (hand computation).
    #[test]
    fn hole_float_translates_and_turns_towards_pin_two() {
        let (fx, fy) = (30e-6, -40e-6);
        let x = locate_two_pin(
            &part(),
            &base(&Pose::identity()),
            &TwoPinFloat {
                hole: Vector2::new(fx, fy),
                slot: 0.0,
            },
            &Pose::identity(),
        )
        .unwrap();
        assert!((x.trans() - Vector3::new(fx, fy, 0.0)).amax() < 1e-19);
        let expect = (-fy).atan2(1.0 - fx);
        assert!((x.rotation_vector().z - expect).abs() < 1e-19);
        assert!(x.rotation_vector().xy().amax() < 1e-19);
    }

    // A tilted, shifted base face and moved pins: the part face lies exactly in the base face,
    // the hole sits at pin 1 + float, pin 2 sits at the slot float from the slot centreline.
    #[test]
    fn deviated_base_constraints_hold_exactly() {
        let x0 = Pose::from_deviation(0.0, 0.0, 0.4, 1.0, 2.0, 0.0);
        let b0 = base(&x0);
        let dev = Pose::from_deviation(1e-3, -2e-3, 0.0, 0.0, 0.0, 2e-5);
        let face = b0.face().transformed(&dev);
        let p1 = Pin::new(
            Line::new(
                b0.pin1().axis().point() + Vector3::new(2e-5, -1e-5, 0.0),
                x0.rot() * Vector3::new(1e-3, 0.0, 1.0),
            )
            .unwrap(),
            D_PIN,
        )
        .unwrap();
        let p2 = Pin::new(
            Line::new(
                b0.pin2().axis().point() + Vector3::new(-3e-5, 4e-5, 0.0),
                x0.rot() * Vector3::z(),
            )
            .unwrap(),
            D_PIN - 1e-5,
        )
        .unwrap();
        let b = TwoPinBase::new(face, p1, p2).unwrap();
        let fl = TwoPinFloat {
            hole: Vector2::new(20e-6, 25e-6),
            slot: -0.1e-3,
        };
        let pt = part();
        let x = locate_two_pin(&pt, &b, &fl, &x0).unwrap();
        // Face contact: three part face points lie on the base face.
        for q in [Vector3::zeros(), Vector3::x(), Vector3::y()] {
            assert!(b.face().signed_distance(&x.transform_point(&q)).abs() < 1e-15);
        }
        // Hole at pin 1 plus the float in the (u, v) basis.
        let m = -b.face().normal().into_inner();
        let u = (b.pin2_point() - b.pin1_point()).normalize();
        let v = m.cross(&u);
        let target = b.pin1_point() + u * fl.hole.x + v * fl.hole.y;
        assert!((x.transform_point(pt.hole_point()) - target).amax() < 1e-15);
        // Pin 2 lateral offset in the slot.
        let w = x.transform_vector(&pt.face().normal().cross(pt.slot_dir()));
        let lateral = w.dot(&(x.transform_point(pt.slot_point()) - b.pin2_point()));
        assert!((lateral - fl.slot).abs() < 1e-15);
    }

    // Property (seeded): random floats inside both clearances on a randomly deviated base always
    // give a pose meeting the three constraints (face contact, hole position, slot offset).
    #[test]
    fn random_floats_meet_all_constraints() {
        let mut rng = rand_chacha_rng(2);
        let pt = part();
        let x0 = Pose::from_deviation(0.1, 0.2, -0.3, 1.0, 2.0, 3.0);
        let b0 = base(&x0);
        for _ in 0..300 {
            let dev = Pose::from_deviation(
                rng.random_range(-2e-3..2e-3),
                rng.random_range(-2e-3..2e-3),
                rng.random_range(-2e-3..2e-3),
                rng.random_range(-1e-4..1e-4),
                rng.random_range(-1e-4..1e-4),
                rng.random_range(-1e-4..1e-4),
            );
            let pin = |p: &Pin, rng: &mut rand::rngs::ChaCha8Rng| {
                let shift = Vector3::from_fn(|_, _| rng.random_range(-5e-5..5e-5));
                Pin::new(
                    Line::new(p.axis().point() + shift, p.axis().dir().into_inner()).unwrap(),
                    D_PIN,
                )
                .unwrap()
            };
            let b = TwoPinBase::new(
                b0.face().transformed(&dev),
                pin(b0.pin1(), &mut rng),
                pin(b0.pin2(), &mut rng),
            )
            .unwrap();
            let fl = TwoPinFloat {
                hole: uniform_in_disc(0.05e-3, rng.random(), rng.random()),
                slot: rng.random_range(-0.15e-3..0.15e-3),
            };
            let x = locate_two_pin(&pt, &b, &fl, &x0).unwrap();
            for q in [Vector3::zeros(), Vector3::x(), Vector3::y()] {
                assert!(b.face().signed_distance(&x.transform_point(&q)).abs() < 1e-14);
            }
            let m = -b.face().normal().into_inner();
            let u = (b.pin2_point() - b.pin1_point()).normalize();
            let target = b.pin1_point() + u * fl.hole.x + m.cross(&u) * fl.hole.y;
            assert!((x.transform_point(pt.hole_point()) - target).amax() < 1e-14);
            let w = x.transform_vector(&pt.face().normal().cross(pt.slot_dir()));
            let lateral = w.dot(&(x.transform_point(pt.slot_point()) - b.pin2_point()));
            assert!((lateral - fl.slot).abs() < 1e-14);
        }
    }

    #[test]
    fn interference_and_excess_float_are_errors() {
        let pt = part();
        let b0 = base(&Pose::identity());
        let fat = Pin::new(*b0.pin1().axis(), D_HOLE + 1e-6).unwrap();
        let b = TwoPinBase::new(*b0.face(), fat, *b0.pin2()).unwrap();
        assert!(matches!(
            locate_two_pin(&pt, &b, &TwoPinFloat::default(), &Pose::identity()),
            Err(GeometryError::Interference {
                feature: "hole",
                ..
            })
        ));
        let too_far = TwoPinFloat {
            hole: Vector2::new(0.06e-3, 0.0),
            slot: 0.0,
        };
        assert!(matches!(
            locate_two_pin(&pt, &b0, &too_far, &Pose::identity()),
            Err(GeometryError::FloatOutsideClearance {
                feature: "hole",
                ..
            })
        ));
        let slot_far = TwoPinFloat {
            hole: Vector2::zeros(),
            slot: 0.16e-3,
        };
        assert!(matches!(
            locate_two_pin(&pt, &b0, &slot_far, &Pose::identity()),
            Err(GeometryError::FloatOutsideClearance {
                feature: "slot",
                ..
            })
        ));
        assert!(matches!(
            clearance(9.9e-3, 10e-3, "hole"),
            Err(GeometryError::Interference { .. })
        ));
        assert_eq!(
            clearance(10.1e-3, 10e-3, "hole").unwrap(),
            0.5 * (10.1e-3 - 10e-3)
        );
    }

    // Single hole on pin: a part lying on z = 0 is moved in-plane so its hole is at the pin plus
    // the float, with the basis u = x (reference), v = n x u.
    #[test]
    fn hole_on_pin_translates_in_the_face() {
        let face = Plane::new(Vector3::zeros(), Vector3::z()).unwrap();
        let hole = Hole::new(
            Line::new(Vector3::new(0.1, 0.2, 0.0), Vector3::z()).unwrap(),
            D_HOLE,
        )
        .unwrap();
        let pin = Pin::new(
            Line::new(Vector3::new(0.5, 0.5, -1.0), Vector3::z()).unwrap(),
            D_PIN,
        )
        .unwrap();
        let pose = Pose::from_deviation(0.0, 0.0, 0.3, 0.0, 0.0, 0.0);
        let f = Vector2::new(10e-6, -20e-6);
        let x = hole_on_pin(&pose, &hole, &pin, &face, &Vector3::x(), &f).unwrap();
        assert_eq!(x.rot(), pose.rot());
        let h = x.transform_point(hole.axis().point());
        assert!((h - Vector3::new(0.5 + 10e-6, 0.5 - 20e-6, 0.0)).amax() < 1e-16);
        let fat = Pin::new(*pin.axis(), 10.2e-3).unwrap();
        assert!(matches!(
            hole_on_pin(&pose, &hole, &fat, &face, &Vector3::x(), &f),
            Err(GeometryError::Interference { .. })
        ));
    }

    // Deterministic: area fraction u1 maps to radius sqrt(u1) R. Statistical (seeded): for a
    // uniform disc E|X|^2 = R^2/2 and E|X| = 2R/3 (integrate r dr over the disc).
    #[test]
    fn uniform_in_disc_is_uniform() {
        let r = 2.0;
        assert!((uniform_in_disc(r, 0.25, 0.25) - Vector2::new(0.0, 1.0)).amax() < 1e-15);
        assert!((uniform_in_disc(r, 1.0, 0.5) - Vector2::new(-2.0, 0.0)).amax() < 1e-15);
        let mut rng = rand_chacha_rng(7);
        let n = 200_000;
        let (mut s1, mut s2, mut sx) = (0.0, 0.0, 0.0);
        for _ in 0..n {
            let p = uniform_in_disc(r, rng.random::<f64>(), rng.random::<f64>());
            assert!(p.norm() <= r);
            s1 += p.norm();
            s2 += p.norm_squared();
            sx += p.x;
        }
        let nf = n as f64;
        // Standard errors: sd|X| = R sqrt(1/2 - 4/9) = 0.236 R, sd|X|^2 = R^2/sqrt(12) = 0.289 R^2.
        assert!((s1 / nf - 2.0 * r / 3.0).abs() < 5.0 * 0.236 * r / nf.sqrt());
        assert!((s2 / nf - r * r / 2.0).abs() < 5.0 * 0.289 * r * r / nf.sqrt());
        assert!((sx / nf).abs() < 5.0 * 0.5 * r / nf.sqrt());
    }

    fn rand_chacha_rng(seed: u64) -> rand::rngs::ChaCha8Rng {
        rand::rngs::ChaCha8Rng::seed_from_u64(seed)
    }

    #[test]
    fn bad_feature_geometry_is_rejected() {
        assert!(matches!(
            Hole::new(Line::new(Vector3::zeros(), Vector3::z()).unwrap(), -1.0),
            Err(GeometryError::NonPositive { .. })
        ));
        // Slot pointing across the hole-to-slot line does not fix rotation.
        let face = Plane::new(Vector3::zeros(), Vector3::z()).unwrap();
        let hole = Hole::new(Line::new(Vector3::zeros(), Vector3::z()).unwrap(), D_HOLE).unwrap();
        let slot = Slot::new(
            Line::new(Vector3::new(1.0, 0.0, 0.0), Vector3::z()).unwrap(),
            Vector3::y(),
            W_SLOT,
        )
        .unwrap();
        assert!(matches!(
            TwoPinPart::new(face, hole, slot),
            Err(GeometryError::Collinear { .. })
        ));
        // A pin lying in the face plane never pierces it.
        let flat = Pin::new(Line::new(Vector3::zeros(), Vector3::x()).unwrap(), D_PIN).unwrap();
        let ok = Pin::new(Line::new(Vector3::x(), Vector3::z()).unwrap(), D_PIN).unwrap();
        assert!(matches!(
            TwoPinBase::new(face, flat, ok),
            Err(GeometryError::ParallelToPlane { .. })
        ));
    }
}
