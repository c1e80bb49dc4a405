//! The validated mechanism of an assembly: everything the force solver needs, in SI units.
//!
//! Built by the input layer from the file's `[mechanism]` section; its constructor is the one
//! place where mechanism values are checked, and each error names the field it is about so the
//! input layer can point at the file position.

use super::contact::ContactLaw;
use super::limits::ActuatorLimits;
use super::solver::{PanelSolver, SampleInputs, TrackShape, stroke_steps};
use super::stiffness::PanelStiffness;

/// Everything about the mechanism, as written in the file but in SI units, before checks.
#[derive(Debug, Clone)]
pub struct MechanismSpec {
    /// Validated panel stiffness (canonical order, N/m).
    pub stiffness: PanelStiffness,
    /// Actuator stroke at full deployment, m.
    pub stroke_m: f64,
    /// Number of stroke steps from retracted to full stroke, both included.
    pub steps: usize,
    /// Flap deflection at full stroke, rad.
    pub deflection_full_rad: f64,
    /// Total aerodynamic load at full deflection, N, normal to the panel.
    pub aero_load_n: f64,
    /// Share of the aerodynamic load at each roller (one per roller, >= 0, not all zero;
    /// normalised by the solver); equal shares when `None`.
    pub aero_weights: Option<Vec<f64>>,
    /// Straight or circular-arc tracks.
    pub track: TrackShape,
    /// The track each roller runs in (0-based, one entry per roller; tracks numbered from 0
    /// with none skipped); `None`: every roller in a track of its own. A track is the unit of
    /// the track inputs: its misalignment turns, and its offset moves, every roller in it.
    pub tracks: Option<Vec<usize>>,
    /// Roller/track contact law.
    pub contact: ContactLaw,
    /// Rolling friction coefficient (along-track resistance per unit normal load).
    pub friction: f64,
    /// Force limit of each actuator, N (one common limit, or one per actuator).
    pub actuator_limits: ActuatorLimits,
    /// Nominal track state, clearances and stiffness scale.
    pub nominal: SampleInputs,
}

/// A mechanism field that fails its check.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct FieldError {
    /// Field name within `[mechanism]` (e.g. `stroke`, `clearance`, `contact.stiffness`).
    pub field: &'static str,
    /// Index within an array field (roller, 0-based), if any.
    pub index: Option<usize>,
    /// What is wrong and what is valid.
    pub message: String,
}

fn err(field: &'static str, index: Option<usize>, message: String) -> FieldError {
    FieldError {
        field,
        index,
        message,
    }
}

/// A validated mechanism.
#[derive(Debug, Clone)]
pub struct Mechanism {
    spec: MechanismSpec,
}

impl Mechanism {
    /// Check every value; the first failure is returned with its field.
    pub fn new(spec: MechanismSpec) -> Result<Mechanism, FieldError> {
        let s = &spec;
        if !(s.stroke_m > 0.0 && s.stroke_m.is_finite()) {
            return Err(err(
                "stroke",
                None,
                format!("stroke must be a positive length, got {} m", s.stroke_m),
            ));
        }
        if !(2..=100_000).contains(&s.steps) {
            return Err(err(
                "steps",
                None,
                format!(
                    "steps must be between 2 and 100000 (retracted and full stroke included), got {}",
                    s.steps
                ),
            ));
        }
        if !(0.0..std::f64::consts::FRAC_PI_2).contains(&s.deflection_full_rad) {
            return Err(err(
                "deflection_at_full_stroke",
                None,
                format!(
                    "deflection must be at least 0 deg and below 90 deg, got {:.4} deg",
                    s.deflection_full_rad.to_degrees()
                ),
            ));
        }
        if !(s.aero_load_n >= 0.0 && s.aero_load_n.is_finite()) {
            return Err(err(
                "aero_load",
                None,
                format!("aero_load must be a force >= 0, got {} N", s.aero_load_n),
            ));
        }
        if !(0.0..1.0).contains(&s.friction) {
            return Err(err(
                "friction",
                None,
                format!(
                    "friction is a rolling friction coefficient in [0, 1), got {}",
                    s.friction
                ),
            ));
        }
        for (a, &l) in s.actuator_limits.as_slice().iter().enumerate() {
            if !(l > 0.0 && l.is_finite()) {
                return Err(err(
                    "actuator_limit",
                    Some(a),
                    format!("actuator_limit must be a positive force, got {l} N"),
                ));
            }
        }
        if !(s.nominal.stiffness_scale > 0.0 && s.nominal.stiffness_scale.is_finite()) {
            return Err(err(
                "stiffness_scale",
                None,
                format!(
                    "stiffness_scale multiplies the panel stiffness and must be > 0, got {}",
                    s.nominal.stiffness_scale
                ),
            ));
        }
        match s.contact {
            ContactLaw::Rigid => {}
            ContactLaw::Linear { stiffness_n_per_m } => {
                if !(stiffness_n_per_m > 0.0 && stiffness_n_per_m.is_finite()) {
                    return Err(err(
                        "contact.stiffness",
                        None,
                        format!("contact stiffness must be > 0, got {stiffness_n_per_m} N/m"),
                    ));
                }
            }
            ContactLaw::PowerLaw {
                coefficient,
                exponent,
            } => {
                if !(coefficient > 0.0 && coefficient.is_finite()) {
                    return Err(err(
                        "contact.coefficient",
                        None,
                        format!("contact coefficient must be > 0, got {coefficient}"),
                    ));
                }
                if !(exponent > 1.0 && exponent <= 3.0) {
                    return Err(err(
                        "contact.exponent",
                        None,
                        format!(
                            "contact exponent must be in (1, 3] (1.5 for Hertz point contact; use \
                             model = \"linear\" for 1), got {exponent}"
                        ),
                    ));
                }
            }
        }
        let n = s.stiffness.layout().rollers;
        for (field, len) in [
            ("misalign", s.nominal.misalign_rad.len()),
            ("offset", s.nominal.offset_m.len()),
            ("clearance", s.nominal.clearance_m.len()),
        ] {
            if len != n {
                return Err(err(
                    field,
                    None,
                    format!("`{field}` has {len} values; the panel has {n} rollers, one each"),
                ));
            }
        }
        if let Some(w) = &s.aero_weights {
            if w.len() != n {
                return Err(err(
                    "aero_weights",
                    None,
                    format!(
                        "`aero_weights` has {} values; the panel has {n} rollers, one each",
                        w.len()
                    ),
                ));
            }
            if let Some(i) = w.iter().position(|x| !(x.is_finite() && *x >= 0.0)) {
                return Err(err(
                    "aero_weights",
                    Some(i),
                    format!(
                        "an aerodynamic load share must be finite and >= 0, got {}",
                        w[i]
                    ),
                ));
            }
            if w.iter().sum::<f64>() <= 0.0 {
                return Err(err(
                    "aero_weights",
                    None,
                    "the aerodynamic load shares are all zero; give at least one positive share"
                        .to_string(),
                ));
            }
        }
        let m = s.stiffness.layout().actuators;
        if s.actuator_limits.len() != m {
            return Err(err(
                "actuator_limit",
                None,
                format!(
                    "`actuator_limit` has {} values; the panel has {m} actuators: give one \
                     limit for all or one per actuator",
                    s.actuator_limits.len()
                ),
            ));
        }
        let rig = &s.nominal.actuator_offset_m;
        if !rig.is_empty() && rig.len() != m {
            return Err(err(
                "actuator_offset",
                None,
                format!(
                    "`actuator_offset` has {} values; the panel has {m} actuators, one each",
                    rig.len()
                ),
            ));
        }
        if let Some(i) = rig.iter().position(|d| !d.is_finite()) {
            return Err(err(
                "actuator_offset",
                Some(i),
                "an actuator's rigging offset must be finite".to_string(),
            ));
        }
        if let Some(t) = &s.tracks {
            if t.len() != n {
                return Err(err(
                    "tracks",
                    None,
                    format!(
                        "`tracks` has {} values; the panel has {n} rollers: give the track (1, \
                         2, ...) each roller runs in, in roller order",
                        t.len()
                    ),
                ));
            }
            let count = t.iter().max().map_or(0, |m| m + 1);
            if let Some(k) = (0..count).find(|k| !t.contains(k)) {
                return Err(err(
                    "tracks",
                    None,
                    format!(
                        "`tracks` names tracks up to {count} but no roller runs in track {}: \
                         number the tracks 1, 2, ... with none skipped",
                        k + 1
                    ),
                ));
            }
            for i in 0..n {
                for j in 0..i {
                    if t[i] == t[j] {
                        let (a, b) = (s.nominal.misalign_rad[i], s.nominal.misalign_rad[j]);
                        if a != b {
                            return Err(err(
                                "misalign",
                                Some(i),
                                format!(
                                    "rollers {} and {} run in track {} but are given different \
                                     misalignments ({:.4} and {:.4} deg): a track turns all its \
                                     rollers; give one value per track",
                                    j + 1,
                                    i + 1,
                                    t[i] + 1,
                                    b.to_degrees(),
                                    a.to_degrees()
                                ),
                            ));
                        }
                    }
                }
            }
        }
        if let TrackShape::Arc { radius_m } = s.track {
            if !(radius_m > 0.0 && radius_m.is_finite()) {
                return Err(err(
                    "track.radius",
                    None,
                    format!("an arc track's radius must be a positive length, got {radius_m} m"),
                ));
            }
            if s.stroke_m > std::f64::consts::PI * radius_m {
                return Err(err(
                    "stroke",
                    None,
                    format!(
                        "the stroke ({} m) is more than half the circle of the arc track (radius \
                         {radius_m} m)",
                        s.stroke_m
                    ),
                ));
            }
        }
        for i in 0..n {
            let th = s.nominal.misalign_rad[i];
            if !(th.is_finite() && th.abs() < std::f64::consts::FRAC_PI_2) {
                return Err(err(
                    "misalign",
                    Some(i),
                    format!("track misalignment must be finite and within +/-90 deg, got {th} rad"),
                ));
            }
            if !s.nominal.offset_m[i].is_finite() {
                return Err(err(
                    "offset",
                    Some(i),
                    "track offset must be finite".to_string(),
                ));
            }
            let c = s.nominal.clearance_m[i];
            if !c.is_finite() {
                return Err(err(
                    "clearance",
                    Some(i),
                    "clearance must be finite".to_string(),
                ));
            }
            if c < 0.0 && matches!(s.contact, ContactLaw::Rigid) {
                return Err(err(
                    "clearance",
                    Some(i),
                    format!(
                        "a negative clearance ({:.4} mm) is an interference, which a rigid contact \
                         cannot take up; use contact model \"linear\" or \"hertz\", or model the \
                         misfit as a track offset",
                        c * 1e3
                    ),
                ));
            }
        }
        Ok(Mechanism { spec })
    }

    /// The validated values.
    pub fn spec(&self) -> &MechanismSpec {
        &self.spec
    }

    /// The nominal sample inputs (tracks, clearances, stiffness scale from the file).
    pub fn nominal(&self) -> SampleInputs {
        self.spec.nominal
    }

    /// Number of rollers.
    pub fn rollers(&self) -> usize {
        self.spec.stiffness.layout().rollers
    }

    /// Number of actuators.
    pub fn actuators(&self) -> usize {
        self.spec.stiffness.layout().actuators
    }

    /// The track each roller runs in (0-based), in roller order.
    pub fn track_of(&self) -> Vec<usize> {
        match &self.spec.tracks {
            Some(t) => t.clone(),
            None => (0..self.rollers()).collect(),
        }
    }

    /// Number of tracks.
    pub fn track_count(&self) -> usize {
        self.track_of().iter().max().map_or(0, |m| m + 1)
    }

    /// The rollers (0-based) that run in the track of roller `roller`, in roller order.
    pub fn track_rollers(&self, roller: usize) -> Vec<usize> {
        let t = self.track_of();
        (0..t.len()).filter(|&i| t[i] == t[roller]).collect()
    }

    /// The largest actuator force limit, N (the common limit when all are equal).
    pub fn actuator_limit_n(&self) -> f64 {
        self.spec.actuator_limits.largest()
    }

    /// Each actuator's force limit.
    pub fn actuator_limits(&self) -> &ActuatorLimits {
        &self.spec.actuator_limits
    }

    /// A copy with another full stroke (the deflection and aero load still reach their full
    /// values at the new full stroke).
    pub fn with_stroke(&self, stroke_m: f64) -> Result<Mechanism, FieldError> {
        let mut spec = self.spec.clone();
        spec.stroke_m = stroke_m;
        Mechanism::new(spec)
    }

    /// A solver prepared for this mechanism.
    pub fn solver(&self) -> PanelSolver {
        let s = &self.spec;
        let solver = PanelSolver::new(
            &s.stiffness,
            stroke_steps(s.stroke_m, s.steps, s.deflection_full_rad, s.aero_load_n),
            s.contact,
            s.friction,
        )
        .with_track(s.track);
        match &s.aero_weights {
            Some(w) => solver.with_aero_weights(w),
            None => solver,
        }
    }
}
