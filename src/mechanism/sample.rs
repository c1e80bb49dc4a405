//! One sample's solve as data: what varies from sample to sample ([`SampleInputs`]), the load
//! and kinematics of each stroke step ([`StepLoad`], the track shape and the turn of each track
//! against the panel), what a step and a whole stroke give ([`StepResult`], [`SolveSummary`]),
//! and the roller contact problem every path builds from a condensed panel. The plain path
//! (`condense.rs`, `walk.rs`) and the paper layout's fast kernel (`fast/`) both read these;
//! neither is read by them.

use super::contact::{ContactLaw, ContactProblem};
use super::dims::{PerActuator, PerRoller};

/// The aerodynamic and kinematic state at one stroke step.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StepLoad {
    /// Actuator displacement from retracted, m.
    pub stroke_m: f64,
    /// Flap deflection angle, rad.
    pub deflection_rad: f64,
    /// Total aerodynamic load component along the tracks, opposing deployment, N.
    pub aero_along_n: f64,
    /// Total aerodynamic load component normal to the panel, along +w, N.
    pub aero_normal_n: f64,
}

/// The shape of the tracks along the stroke.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "shape", rename_all = "snake_case")]
pub enum TrackShape {
    /// Straight tracks: the panel translates along them.
    Straight,
    /// Circular-arc tracks about one common axis (a slat): the panel rotates about the axis,
    /// each roller follows its arc and the track normal turns with the panel, so in the
    /// panel's frame a track that is aligned stays where it is. The stroke is the arc length
    /// at the rollers. A track misaligned by `theta` (its arc rotated in its plane about the
    /// retracted roller) departs from the panel's arc by `R sin(theta) sin(s / R)` at stroke
    /// `s`, not by `s sin(theta)` as a straight track: the solver adds the difference to the
    /// track's position at every step.
    Arc {
        /// Arc radius, m.
        radius_m: f64,
    },
}

impl TrackShape {
    /// The shift of a track misaligned by `theta` (rad) at stroke `s` (m), along its normal in
    /// the rotated frame, relative to a straight track with the same misalignment, m.
    #[inline]
    pub fn arc_shift(&self, theta: f64, s: f64) -> f64 {
        match *self {
            TrackShape::Straight => 0.0,
            TrackShape::Arc { radius_m } => theta.tan() * (s - radius_m * (s / radius_m).sin()),
        }
    }

    /// The angle (rad) between a track misaligned by `theta` (rad) and the panel's along-track
    /// direction at stroke `s` (m): `theta` on a straight track; on an arc, see [`TrackTurns`].
    #[inline]
    pub fn local_turn(&self, theta: f64, s: f64) -> f64 {
        match *self {
            TrackShape::Straight => theta,
            TrackShape::Arc { radius_m } => {
                let phi = s / radius_m;
                if phi == 0.0 {
                    return theta;
                }
                let (sp, cp) = phi.sin_cos();
                let (sd, cd) = (phi - theta).sin_cos();
                (sp - sd).atan2(1.0 - cp + cd)
            }
        }
    }
}

/// The direction of each track against the panel at one stroke step, for resolving the loads
/// that act on the panel (the aerodynamic load) into each turned track's frame: `F' = T^t F`
/// with the `T` of eq. 3, so at a track turned by `psi` a normal load `N` has the part
/// `N sin(psi)` along the track, which the roller cannot react and the actuators carry. A
/// straight track keeps its misalignment `theta` along the stroke. A circular-arc track
/// misaligned by `theta` (its arc rotated in its plane about the retracted roller) meets the
/// roller, at arc angle `phi = s / R` of the panel, at the angle
/// `psi = atan2(sin phi - sin(phi - theta), 1 - cos phi + cos(phi - theta))` against the
/// panel's own arc (the angle between the two circles' radii through the roller: `theta` at
/// retracted, about `theta cos phi` for small angles, the slope of the arc's departure
/// `R sin(theta) sin(s / R)`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct TrackTurns<const N: usize> {
    /// `cos(psi_j)`, `sin(psi_j)` per roller.
    pub(crate) cos: [f64; N],
    pub(crate) sin: [f64; N],
    /// The same times each roller's load share.
    pub(crate) q_cos: [f64; N],
    pub(crate) q_sin: [f64; N],
    /// `sin(theta_j)`, `cos(theta_j)` and `1 - cos(theta_j)` of each roller's misalignment, once
    /// per sample.
    sin_theta: [f64; N],
    cos_theta: [f64; N],
    omc_theta: [f64; N],
}

impl<const N: usize> TrackTurns<N> {
    /// The turns at the retracted position (an aligned track is the identity exactly).
    pub(crate) fn new(x: &SampleInputs, track: TrackShape) -> TrackTurns<N> {
        let mut t = TrackTurns {
            cos: [1.0; N],
            sin: [0.0; N],
            q_cos: [0.0; N],
            q_sin: [0.0; N],
            sin_theta: [0.0; N],
            cos_theta: [1.0; N],
            omc_theta: [0.0; N],
        };
        for i in 0..N {
            let th = x.misalign_rad[i];
            if th != 0.0 {
                (t.sin_theta[i], t.cos_theta[i]) = th.sin_cos();
                t.omc_theta[i] = 1.0 - t.cos_theta[i];
            }
        }
        t.at_stroke(x, track, 0.0);
        t
    }

    /// The turns on arc tracks at the step `a` ([`ArcStep`]), without a sine, cosine or arc
    /// tangent of the step: with `sin(phi - theta)` and `cos(phi - theta)` expanded,
    /// `tan psi = Y / X` with `Y = sin(phi) (1 - cos theta) + cos(phi) sin(theta)` and
    /// `X = 1 - cos(phi) + cos(phi) cos(theta) + sin(phi) sin(theta)` (as accurate as the
    /// arc tangent's form: `Y` has no cancellation), so `sin psi = Y / r`, `cos psi = X / r`,
    /// `r = sqrt(X^2 + Y^2)`. An aligned track is the identity exactly, and at `phi = 0` the
    /// turn is the misalignment itself. Every roller is computed alike, in lanes (the rollers
    /// of one track, whose misalignments are equal, get equal turns), and an aligned one is
    /// then set to the identity.
    #[inline(always)]
    pub(crate) fn at_arc_step(&mut self, x: &SampleInputs, a: &ArcStep) {
        let (mut sin, mut cos) = ([0.0; N], [0.0; N]);
        self.arc_turns(x, a, &mut sin, &mut cos);
        (self.sin, self.cos) = (sin, cos);
    }

    /// [`TrackTurns::at_arc_step`]'s turns written to `sin` and `cos` (`self` unchanged): the
    /// turns of several steps computed together overlap their roots and quotients.
    #[inline(always)]
    pub(crate) fn arc_turns(
        &self,
        x: &SampleInputs,
        a: &ArcStep,
        sin: &mut [f64; N],
        cos: &mut [f64; N],
    ) {
        if a.phi == 0.0 {
            // `sin_theta`, `cos_theta` are (0, 1) on an aligned track.
            *sin = self.sin_theta;
            *cos = self.cos_theta;
            return;
        }
        // An array at a time, so that the rollers' sums, roots and quotients go in lanes.
        let (st, ct) = (&self.sin_theta, &self.cos_theta);
        let mut y = [0.0; N];
        for i in 0..N {
            y[i] = a.sin_phi * self.omc_theta[i] + a.cos_phi * st[i];
        }
        let mut xx = [0.0; N];
        for i in 0..N {
            xx[i] = a.one_minus_cos_phi + (a.cos_phi * ct[i] + a.sin_phi * st[i]);
        }
        let mut r = [0.0; N];
        for i in 0..N {
            r[i] = (xx[i] * xx[i] + y[i] * y[i]).sqrt();
        }
        for i in 0..N {
            sin[i] = y[i] / r[i];
            cos[i] = xx[i] / r[i];
        }
        for i in 0..N {
            if x.misalign_rad[i] == 0.0 {
                (sin[i], cos[i]) = (0.0, 1.0);
            }
        }
    }

    /// The turns at stroke `s` (m): [`TrackTurns::at_arc_step`] on an arc, the misalignment on
    /// a straight track.
    pub(crate) fn at_stroke(&mut self, x: &SampleInputs, track: TrackShape, s: f64) {
        match track {
            TrackShape::Straight => {
                for i in 0..N {
                    (self.sin[i], self.cos[i]) = (self.sin_theta[i], self.cos_theta[i]);
                }
            }
            TrackShape::Arc { radius_m } => self.at_arc_step(x, &ArcStep::new(radius_m, s)),
        }
    }

    /// `q_cos`, `q_sin` for the load shares `q`.
    pub(crate) fn shares(&mut self, q: &[f64]) {
        for i in 0..N {
            self.q_cos[i] = q[i] * self.cos[i];
            self.q_sin[i] = q[i] * self.sin[i];
        }
    }
}

/// What an arc track's geometry at one stroke step takes from the step alone, computed once per
/// mechanism: the factor of [`TrackShape::arc_shift`] (`s - R sin(s / R)`, times
/// `tan(theta)`, with that function's operations, so a sample's shifts have its bits) and the
/// arc angle `phi = s / R` with its sine, cosine and `1 - cos(phi)` for the turns
/// ([`TrackTurns::at_arc_step`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ArcStep {
    /// `s - R sin(s / R)`, m.
    pub(crate) shift: f64,
    /// `s / R`, rad.
    phi: f64,
    sin_phi: f64,
    cos_phi: f64,
    one_minus_cos_phi: f64,
}

impl ArcStep {
    /// The step at stroke `s` (m) of an arc of radius `radius_m`.
    pub(crate) fn new(radius_m: f64, s: f64) -> ArcStep {
        let phi = s / radius_m;
        let (sin_phi, cos_phi) = phi.sin_cos();
        ArcStep {
            shift: s - radius_m * (s / radius_m).sin(),
            phi,
            sin_phi,
            cos_phi,
            one_minus_cos_phi: 1.0 - cos_phi,
        }
    }
}

/// The largest along-track load magnitude any roller sees over `steps`, N: per roller, the sum
/// of the magnitudes of the step's three load terms through `basis` (rows: stroke, along-track
/// and normal aerodynamic load), the scale of the rigid-contact tolerances.
#[inline]
pub(crate) fn load_scale<const N: usize>(basis: &[[f64; N]; 3], steps: &[StepLoad]) -> f64 {
    // Per roller the largest sum over the steps, then the largest roller: the same maximum in
    // any order (every sum is at least +0, and `max` passes over a NaN either way), with the
    // rollers in lanes.
    let mut per_roller = [0.0f64; N];
    for l in steps {
        for i in 0..N {
            let v = (basis[0][i] * l.stroke_m).abs()
                + (basis[1][i] * l.aero_along_n).abs()
                + (basis[2][i] * l.aero_normal_n).abs();
            per_roller[i] = per_roller[i].max(v);
        }
    }
    per_roller.iter().fold(0.0f64, |m, v| m.max(*v))
}

/// What varies from one Monte Carlo sample to the next: one value per roller (track) for the
/// track state, in roller order.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SampleInputs {
    /// Rotation of each track in its (v, w) plane, rad.
    pub misalign_rad: PerRoller,
    /// Normal position of each track centre line relative to the roller's nominal position, m.
    /// A twist pattern in these offsets is a position misfit that the panel must be forced into:
    /// the assembly pretension of the paper's section 4.
    pub offset_m: PerRoller,
    /// Total roller/track clearance (slot width minus roller diameter) per roller, m; negative is
    /// an interference (the roller is squeezed by both faces).
    pub clearance_m: PerRoller,
    /// Multiplier on the panel stiffness matrix (ratio of moduli of elasticity), > 0.
    pub stiffness_scale: f64,
    /// Each actuator's rigging offset, m: its displacement is the stroke plus this, so
    /// redundant actuators rigged apart fight each other through the panel. Empty (the
    /// default) or one per actuator; all zero is the common rigging of the fast path.
    pub actuator_offset_m: PerActuator,
    /// Multiplier on the aerodynamic load of every step (1 = the file's load).
    pub aero_scale: f64,
    /// The rolling friction coefficient of this sample; `None`: the solver's.
    pub friction: Option<f64>,
}

impl SampleInputs {
    /// `rollers` aligned tracks, no offset, no clearance, nominal stiffness.
    pub fn aligned(rollers: usize) -> SampleInputs {
        SampleInputs {
            misalign_rad: PerRoller::zeros(rollers),
            offset_m: PerRoller::zeros(rollers),
            clearance_m: PerRoller::zeros(rollers),
            stiffness_scale: 1.0,
            actuator_offset_m: PerActuator::zeros(0),
            aero_scale: 1.0,
            friction: None,
        }
    }

    /// Whether any actuator is rigged off the common stroke.
    #[inline]
    pub fn rigged(&self) -> bool {
        self.actuator_offset_m.iter().any(|d| *d != 0.0)
    }

    /// The number of rollers.
    pub fn rollers(&self) -> usize {
        self.misalign_rad.len()
    }
}

/// Forces at one stroke step.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StepResult {
    /// Step index, 0 = retracted.
    pub step: usize,
    /// Actuator displacement, m.
    pub stroke_m: f64,
    /// Flap deflection angle, rad.
    pub deflection_rad: f64,
    /// Force each actuator applies to the panel, N (positive pushes towards deployment).
    pub actuator_n: PerActuator,
    /// Net normal reaction of each track on its roller's panel attachment, N.
    pub roller_normal_n: PerRoller,
    /// Normal position of each roller (panel attachment), m.
    pub roller_position_m: PerRoller,
}

/// Peak figures of one sample over the stroke.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SolveSummary {
    /// Largest |actuator force| over the stroke and all actuators, N.
    pub max_actuator_force_n: f64,
    /// Actuator (0-based) where it occurs.
    pub max_actuator: usize,
    /// Stroke step where it occurs.
    pub max_step: usize,
    /// Stroke position where it occurs, m.
    pub max_stroke_m: f64,
    /// Largest |force| per actuator over the stroke, N.
    pub per_actuator_max_n: PerActuator,
    /// Largest |normal reaction| per roller over the stroke, N.
    pub per_roller_max_n: PerRoller,
    /// Number of steps whose contact solve needed the exhaustive fallback (the reference
    /// solve's count; 0 when the fast path solved the sample).
    pub fallback_steps: u32,
    /// Contact iterations (active-set updates) over the stroke; the fast path counts the
    /// active-set updates of the rigid and linear laws, and none for the power law.
    pub contact_iterations: u32,
}

impl SolveSummary {
    /// Whether the flap jams for an actuator force limit (N): max |force| above the limit.
    pub fn jams(&self, limit_n: f64) -> bool {
        self.max_actuator_force_n > limit_n
    }
}

/// The roller contact problem of one sample: the roller block `S_ww` of the condensed
/// stiffness (N/m) with its regularising spring (`EPS_REL` of the block's mean diagonal, at
/// least `eps_floor`), and each roller's two-sided slot (offset +/- half the clearance, m).
/// Used by the reference and the fast solve alike.
#[inline(always)]
pub(crate) fn contact_problem_n<const N: usize>(
    sww: [[f64; N]; N],
    x: &SampleInputs,
    law: ContactLaw,
    eps_floor: f64,
) -> ContactProblem<N> {
    let trace = (0..N).map(|i| sww[i][i].abs()).sum::<f64>();
    let mut lo = [0.0; N];
    let mut hi = [0.0; N];
    let mut mid = [0.0; N];
    for i in 0..N {
        lo[i] = x.offset_m[i] - 0.5 * x.clearance_m[i];
        hi[i] = x.offset_m[i] + 0.5 * x.clearance_m[i];
        mid[i] = x.offset_m[i];
    }
    ContactProblem::new(
        sww,
        (EPS_REL * trace.max(1e-300) / N as f64).max(eps_floor),
        lo,
        hi,
        mid,
        law,
    )
}

/// Relative size of the regularising spring (of the twist stiffness).
pub(crate) const EPS_REL: f64 = 1e-9;
