//! The validated assembly compiled into a flat evaluation plan, and its per-sample evaluation.
//!
//! Everything is resolved to indices at load time: features, inputs, steps and measures refer to
//! each other by position in flat vectors, so a sample is a few passes over arrays with no map
//! look-up and no allocation (the [`Scratch`] is allocated once per batch).
//!
//! Conventions (stated in the report):
//! - All feature coordinates are written in assembly (aircraft) coordinates at nominal, so every
//!   part's nominal pose is the identity; the loader checks that each mating reproduces it.
//! - A feature has a local frame: origin, z = plane normal or axis direction, x = the slot length
//!   or track direction (else any perpendicular). Tolerance deviations are applied in that frame,
//!   exactly (rotation vectors through Rodrigues' formula, not linearised).
//! - Plane datums mate face to face (normals opposed); axes mate coaxially, same direction.
//! - A drilled feature takes its whole frame from the tool feature it was drilled through; its
//!   own position, orientation and profile tolerances no longer apply (the loader warns).

use nalgebra::{Matrix3, Vector3};
use rand::rngs::ChaCha8Rng;

use super::distribution::Dist;
use crate::geometry::{Pose, best_fit};

/// Kind of a feature.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FeatureKind {
    /// A plane (z = outward normal).
    Plane,
    /// A round hole (z = axis, size = diameter).
    Hole,
    /// A round pin (z = axis, size = diameter).
    Pin,
    /// A slot (z = axis, x = slot length, size = width).
    Slot,
    /// A roller track: origin = roller position retracted, x = along-track (deployment),
    /// z = track normal (panel normal side), size = slot width.
    Track,
    /// A roller on its fitting axis (z = axis, size = roller diameter).
    Roller,
    /// A point.
    Point,
}

impl FeatureKind {
    /// Whether the feature is a plane for datum purposes.
    pub fn is_plane(self) -> bool {
        matches!(self, FeatureKind::Plane)
    }

    /// Whether the feature has an axis (hole, pin, slot, roller) for datum purposes.
    pub fn is_axis(self) -> bool {
        matches!(
            self,
            FeatureKind::Hole | FeatureKind::Pin | FeatureKind::Slot | FeatureKind::Roller
        )
    }
}

/// A part (or tool).
#[derive(Debug, Clone, serde::Serialize)]
pub struct Part {
    /// Name.
    pub name: String,
    /// Tooling (false flap, false wing): placed, used, then removed; never measured.
    pub tool: bool,
}

/// A feature of a part.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Feature {
    /// Owning part index.
    pub part: usize,
    /// `part.feature` name.
    pub name: String,
    /// Kind.
    pub kind: FeatureKind,
    /// Nominal frame in part (= assembly) coordinates.
    #[serde(skip)]
    pub frame: Pose,
    /// Nominal size (diameter or width), m; 0 if none.
    pub size: f64,
}

/// What one random input does.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case", tag = "effect")]
pub enum Effect {
    /// Translation of a feature along its local axis 0..2, m.
    Translate {
        /// Feature index.
        feature: usize,
        /// Local axis.
        axis: usize,
    },
    /// Position deviation along local axis 0..1 of a feature of size with a material-condition
    /// bonus: the sampled value is scaled by (zone + bonus) / zone.
    PositionBonus {
        /// Feature index.
        feature: usize,
        /// Local axis.
        axis: usize,
        /// Stated zone diameter, m.
        zone: f64,
        /// Size at the material condition (MMC or LMC), m.
        condition_size: f64,
        /// +1 if the bonus grows with size above `condition_size`, -1 if below.
        sign: f64,
    },
    /// Rotation of a feature about its local axis 0..2, rad.
    Rotate {
        /// Feature index.
        feature: usize,
        /// Local axis.
        axis: usize,
    },
    /// Size deviation of a feature, m.
    Size {
        /// Feature index.
        feature: usize,
    },
    /// Value of a variation source (twist rate in rad/m, or a scalar).
    Variation {
        /// Variation index.
        variation: usize,
    },
    /// A drilling process deviation, read by its drill step.
    Process,
    /// A uniform [0, 1) drive of a mating float (hole/pin or slot/pin clearance).
    Float {
        /// Float slot index.
        slot: usize,
    },
}

/// A scalar random input of the model.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Input {
    /// Human name, e.g. `wing.support1_hole position x`.
    pub name: String,
    /// The tolerance or variation this input belongs to (for contributions), by name.
    pub source: String,
    /// Its distribution (floats: uniform on [0, 1) is encoded as uniform half-width 0.5, shift 0.5).
    pub dist: Dist,
    /// What it changes.
    pub effect: Effect,
}

impl Input {
    /// The input's nominal value (its distribution's mean).
    pub fn nominal_value(&self) -> f64 {
        self.dist.mean()
    }
}

/// A variation source that is not a tolerance.
#[derive(Debug, Clone, serde::Serialize)]
pub enum Variation {
    /// Twist growing along an axis, applied to every feature of a part: a feature at position p
    /// rotates by `rate * ((p - origin) . axis)` about the axis through `origin`.
    Twist {
        /// Name.
        name: String,
        /// Part index.
        part: usize,
        /// A point on the twist axis, m.
        #[serde(skip)]
        origin: Vector3<f64>,
        /// Unit twist axis (spanwise).
        #[serde(skip)]
        axis: Vector3<f64>,
        /// Nominal rate, rad/m.
        nominal: f64,
    },
    /// A plain scalar (e.g. panel stiffness scale from the modulus of elasticity, or an
    /// in-flight misalignment load case).
    Scalar {
        /// Name.
        name: String,
        /// Nominal value, SI.
        nominal: f64,
        /// Display unit as written (`deg`), empty for a pure number.
        unit: String,
        /// Dimension.
        #[serde(skip)]
        dim: crate::units::Dim,
    },
}

impl Variation {
    /// The nominal value.
    pub fn nominal(&self) -> f64 {
        match self {
            Variation::Twist { nominal, .. } | Variation::Scalar { nominal, .. } => *nominal,
        }
    }

    /// The name.
    pub fn name(&self) -> &str {
        match self {
            Variation::Twist { name, .. } | Variation::Scalar { name, .. } => name,
        }
    }
}

/// A mating float between a part feature and a target feature.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub enum FloatKind {
    /// Hole (part) on pin (target) or pin in hole: a disc of radius (D - d) / 2.
    Disc {
        /// The hole feature.
        hole: usize,
        /// The pin feature (or fastener).
        pin: usize,
        /// Fastener diameter for hole-on-hole mates, m (then `pin` is the second hole).
        fastener: Option<f64>,
    },
    /// Slot on pin: along the slot's width direction (its local y), +/- (W - d) / 2.
    Slot {
        /// The slot feature.
        slot: usize,
        /// The pin feature.
        pin: usize,
    },
}

/// Float slots of a locating move: which inputs drive them.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct FloatSlot {
    /// Geometry of the float.
    pub kind: FloatKind,
    /// Index of the first driving input (Disc uses two consecutive slots).
    pub first_slot: usize,
}

/// One assembly step, in execution order.
#[derive(Debug, Clone, serde::Serialize)]
pub enum Step {
    /// Place a part at its nominal pose (the base, e.g. the wing on its jacks).
    Fixed {
        /// Part index.
        part: usize,
    },
    /// Locate a part by its datum features (A, B, optional C) onto target features.
    Locate {
        /// Part index.
        part: usize,
        /// Part datum features A, B, C.
        datums: [Option<usize>; 3],
        /// Target features for A, B, C (on placed parts).
        targets: [Option<usize>; 3],
        /// Float at datums B and C (hole/pin, slot/pin clearances).
        floats: [Option<FloatSlot>; 2],
    },
    /// Best fit of part features onto target features (point pairs, least squares).
    BestFit {
        /// Part index.
        part: usize,
        /// (part feature, target feature) pairs.
        pairs: Vec<(usize, usize)>,
    },
    /// A feature of a placed part drilled (located) through a tool feature.
    Drill {
        /// The drilled feature.
        feature: usize,
        /// The tool feature.
        through: usize,
        /// Inputs of the drilling process position tolerance (local x, y), if any.
        process: Option<[usize; 2]>,
    },
}

/// What a measure computes.
#[derive(Debug, Clone, serde::Serialize)]
pub enum MeasureKind {
    /// (origin of `to` - origin of `from`) . direction.
    Distance {
        /// From feature.
        from: usize,
        /// To feature.
        to: usize,
        /// Unit direction (assembly coordinates).
        #[serde(skip)]
        direction: Vector3<f64>,
    },
    /// Signed angle from the z axis of `from` to the z axis of `to` about `about`, rad.
    Angle {
        /// From feature.
        from: usize,
        /// To feature.
        to: usize,
        /// Unit axis of the signed angle.
        #[serde(skip)]
        about: Vector3<f64>,
    },
    /// size(outer) - size(inner), m (e.g. slot width minus roller diameter).
    Clearance {
        /// Outer feature (hole, slot, track).
        outer: usize,
        /// Inner feature (pin, roller).
        inner: usize,
    },
    /// Tight-side gap: (size(outer) - size(inner)) / 2 - |(p_inner - p_outer) . direction|, m.
    Gap {
        /// Outer feature.
        outer: usize,
        /// Inner feature.
        inner: usize,
        /// Unit direction across the gap.
        #[serde(skip)]
        direction: Vector3<f64>,
    },
    /// Out-of-plane misalignment of track `which` relative to the plane of the other three,
    /// tracks followed along their x axes over `stroke`.
    TrackMisalignment {
        /// The four track features.
        tracks: [usize; 4],
        /// Index (0..3) of the track measured.
        which: usize,
        /// Stroke, m.
        stroke: f64,
        /// True: angle (rad) = atan((delta(S) - delta(0)) / S); false: offset delta(S) (m).
        angle: bool,
    },
    /// Rotation of a track's direction in the plane of its normal: asin(x . n), rad.
    TrackAngle {
        /// Track feature.
        track: usize,
        /// Unit normal direction n.
        #[serde(skip)]
        normal: Vector3<f64>,
    },
    /// The value of a variation source.
    Variation {
        /// Variation index.
        variation: usize,
    },
    /// Diameter of the roller that assembles into a track with the sampled positions:
    /// W - 2 |(p_roller - p_track) . n|, m (paper section 4).
    AssemblingDiameter {
        /// Roller feature.
        roller: usize,
        /// Track feature.
        track: usize,
        /// Unit normal n.
        #[serde(skip)]
        normal: Vector3<f64>,
    },
    /// Interference of the sampled roller in that gap: D - (W - 2 |misfit|), m (> 0: pretension).
    Interference {
        /// Roller feature.
        roller: usize,
        /// Track feature.
        track: usize,
        /// Unit normal n.
        #[serde(skip)]
        normal: Vector3<f64>,
    },
}

/// A measure with its specification limits (SI).
#[derive(Debug, Clone, serde::Serialize)]
pub struct Measure {
    /// Name.
    pub name: String,
    /// What it computes.
    pub kind: MeasureKind,
    /// Unit used in reports (`mm`, `deg`, `1`).
    pub unit: String,
    /// Factor from SI to the report unit.
    pub unit_factor: f64,
    /// Lower specification limit, SI.
    pub lsl: Option<f64>,
    /// Upper specification limit, SI.
    pub usl: Option<f64>,
    /// Nominal value (computed from the undeviated model), SI.
    pub nominal: f64,
}

/// Pretension definition of one roller (paper section 4).
#[derive(Debug, Clone, serde::Serialize)]
pub struct Pretension {
    /// Name.
    pub name: String,
    /// Index of the assembling-diameter measure.
    pub assembling_measure: usize,
    /// Index of the interference measure.
    pub interference_measure: usize,
    /// Roller minimum diameter (nominal minus its lower size tolerance), m.
    pub roller_min_diameter: f64,
}

/// Study settings.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Study {
    /// Samples.
    pub samples: u64,
    /// Seed.
    pub seed: u64,
    /// Confidence level of intervals.
    pub confidence: f64,
    /// Largest acceptable jam probability, if the study sets one.
    pub jam_target: Option<f64>,
}

/// A validated, compiled assembly.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Assembly {
    /// Parts and tools.
    pub parts: Vec<Part>,
    /// Features (flat).
    pub features: Vec<Feature>,
    /// Random inputs in sampling order (sizes first, so bonus tolerances can read them).
    pub inputs: Vec<Input>,
    /// Variation sources.
    pub variations: Vec<Variation>,
    /// Steps in execution order.
    pub steps: Vec<Step>,
    /// Number of float drive slots.
    pub float_slots: usize,
    /// Measures.
    pub measures: Vec<Measure>,
    /// Pretension definitions.
    pub pretension: Vec<Pretension>,
    /// Study settings.
    pub study: Study,
    /// Derived look-ups for the evaluation (see [`Assembly::prepare`]).
    #[serde(skip)]
    pub derived: Derived,
}

/// Look-ups derived from the plan once, so the per-sample evaluation does no searching.
#[derive(Debug, Clone, Default)]
pub struct Derived {
    /// Per twist variation: (feature, nominal station along the twist axis, m), without the
    /// features a drill step overwrites before any step reads them.
    twist_members: Vec<(usize, Vec<(usize, f64)>)>,
    /// Per input: where its value goes (input order).
    ops: Vec<Op>,
    /// Position-with-bonus inputs, applied after the sizes: (input index, its effect).
    bonus: Vec<(usize, Effect)>,
    /// Features with a deviation of their own (not drilled): (feature, any rotation input).
    deviated: Vec<(usize, bool)>,
    /// Features whose frame is reset to nominal before each sample (twisted or drilled ones
    /// without a deviation of their own).
    reset: Vec<usize>,
    /// Nominal feature sizes, m.
    sizes: Vec<f64>,
    /// Nominal variation values.
    variations: Vec<f64>,
    /// Features the measures read: their world poses are computed once per sample.
    measured: Vec<usize>,
    /// Per input: whether it changes any result (false for the location tolerances of a drilled
    /// feature, superseded by the tool): dead inputs are not drawn and stay at their mean.
    pub live: Vec<bool>,
}

/// Where one input's value goes, resolved at prepare time.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Op {
    /// Adds to the flat deviation array at `feature * 6 + k` (k 0..2 rotation, 3..5 translation).
    Dev(usize),
    /// Adds to a feature's size.
    Size(usize),
    /// Adds to a variation source's value.
    Variation(usize),
    /// Sets a float drive.
    Float(usize),
    /// Read elsewhere (position bonus, drill process) or superseded.
    None,
}

/// Per-batch working memory of the evaluation.
#[derive(Debug, Clone)]
pub struct Scratch {
    /// Input values of the current sample.
    pub values: Vec<f64>,
    dev: Vec<[f64; 6]>,
    size: Vec<f64>,
    frame: Vec<Pose>,
    part: Vec<Pose>,
    /// Whether each part pose is still the identity (skips products in drill steps).
    part_identity: Vec<bool>,
    /// World poses of the measured features, after the steps.
    world: Vec<Pose>,
    variation: Vec<f64>,
    float: Vec<f64>,
    pts_a: Vec<Vector3<f64>>,
    pts_b: Vec<Vector3<f64>>,
}

impl Scratch {
    /// Part poses of the last evaluation, in part order.
    pub fn part_poses(&self) -> &[Pose] {
        &self.part
    }
}

/// Why a sample could not be evaluated (degenerate sampled geometry).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct EvalError(pub String);

/// A datum reference frame built from a feature triple (A, B, C).
fn drf(
    a: (&Pose, FeatureKind),
    b: (&Pose, FeatureKind),
    c: Option<(&Pose, FeatureKind)>,
    flip_planes: bool,
) -> Result<Pose, EvalError> {
    let sgn = |k: FeatureKind| {
        if flip_planes && k.is_plane() {
            -1.0
        } else {
            1.0
        }
    };
    let z = a.0.rot().column(2) * sgn(a.1);
    let pa = a.0.trans();
    let proj = |v: Vector3<f64>| v - z * z.dot(&v);
    let pierce = |f: &Pose| -> Result<Vector3<f64>, EvalError> {
        let d = f.rot().column(2).into_owned();
        let cos = d.dot(&z);
        if cos.abs() < 1e-6 {
            return Err(EvalError(
                "datum axis is parallel to the primary datum plane".into(),
            ));
        }
        let t = (pa - f.trans()).dot(&z) / cos;
        Ok(f.trans() + d * t)
    };
    let (origin, x) = if b.1.is_axis() {
        let o = pierce(b.0)?;
        let c = c.ok_or_else(|| {
            EvalError("a datum axis B needs a tertiary datum C to fix rotation".into())
        })?;
        let x = if c.1.is_axis() {
            proj(pierce(c.0)? - o)
        } else {
            proj(c.0.rot().column(2) * sgn(c.1))
        };
        (o, x)
    } else {
        let nb = b.0.rot().column(2) * sgn(b.1);
        let x = proj(nb);
        let origin = match c {
            Some(c) if c.1.is_plane() => {
                let nc = c.0.rot().column(2) * sgn(c.1);
                let m = Matrix3::from_rows(&[z.transpose(), nb.transpose(), nc.transpose()]);
                let rhs = Vector3::new(z.dot(pa), nb.dot(b.0.trans()), nc.dot(c.0.trans()));
                m.lu().solve(&rhs).ok_or_else(|| {
                    EvalError("datum planes A, B, C do not meet in a point".into())
                })?
            }
            Some(c) => pierce(c.0)?,
            None => {
                // Origin: B's point moved onto plane A.
                b.0.trans() - z * z.dot(&(b.0.trans() - pa))
            }
        };
        (origin, x)
    };
    let n = x.norm();
    if n < 1e-9 {
        return Err(EvalError(
            "datum B (or C) is parallel to A: rotation about A is not fixed".into(),
        ));
    }
    let x = x / n;
    let y = z.cross(&x);
    // x, y, z are orthonormal by construction.
    let rot = Matrix3::from_columns(&[x, y, z.into_owned()]);
    Ok(Pose::from_matrix_unchecked(rot, origin))
}

/// Features whose world pose a measure reads.
fn measure_reads(kind: &MeasureKind) -> Vec<usize> {
    match kind {
        MeasureKind::Distance { from, to, .. } | MeasureKind::Angle { from, to, .. } => {
            vec![*from, *to]
        }
        MeasureKind::Gap { outer, inner, .. } => vec![*outer, *inner],
        MeasureKind::TrackMisalignment { tracks, .. } => tracks.to_vec(),
        MeasureKind::TrackAngle { track, .. } => vec![*track],
        MeasureKind::AssemblingDiameter { roller, track, .. }
        | MeasureKind::Interference { roller, track, .. } => vec![*roller, *track],
        MeasureKind::Clearance { .. } | MeasureKind::Variation { .. } => vec![],
    }
}

impl Assembly {
    /// Compute the derived look-ups; call once after building or changing the plan.
    pub fn prepare(&mut self) {
        let nf = self.features.len();
        let mut drilled_at = vec![None; nf];
        for (k, st) in self.steps.iter().enumerate() {
            if let Step::Drill { feature, .. } = st {
                drilled_at[*feature] = Some(k);
            }
        }
        // A drilled feature's earlier frame matters only if a step before its drill reads it.
        let read_before_drill: Vec<bool> = (0..nf)
            .map(|i| match drilled_at[i] {
                None => true,
                Some(k) => self.steps[..k]
                    .iter()
                    .any(|st| self.step_reads(st).contains(&i)),
            })
            .collect();
        let drilled: Vec<bool> = drilled_at.iter().map(Option::is_some).collect();
        let mut twist = Vec::new();
        for (vi, v) in self.variations.iter().enumerate() {
            if let Variation::Twist {
                part, origin, axis, ..
            } = v
            {
                let members = self
                    .features
                    .iter()
                    .enumerate()
                    .filter(|(i, f)| f.part == *part && read_before_drill[*i])
                    .map(|(i, f)| (i, (f.frame.trans() - origin).dot(axis)))
                    .collect();
                twist.push((vi, members));
            }
        }
        let mut ops = Vec::with_capacity(self.inputs.len());
        let mut bonus = Vec::new();
        let mut live = Vec::with_capacity(self.inputs.len());
        let mut has_dev = vec![false; nf];
        let mut rotates = vec![false; nf];
        for (k, input) in self.inputs.iter().enumerate() {
            let (op, alive) = match input.effect {
                Effect::Translate { feature, .. } | Effect::Rotate { feature, .. }
                    if drilled[feature] =>
                {
                    (Op::None, false)
                }
                Effect::PositionBonus { feature, .. } if drilled[feature] => (Op::None, false),
                Effect::Translate { feature, axis } => {
                    has_dev[feature] = true;
                    (Op::Dev(feature * 6 + 3 + axis), true)
                }
                Effect::Rotate { feature, axis } => {
                    has_dev[feature] = true;
                    rotates[feature] = true;
                    (Op::Dev(feature * 6 + axis), true)
                }
                Effect::PositionBonus { feature, .. } => {
                    has_dev[feature] = true;
                    bonus.push((k, input.effect));
                    (Op::None, true)
                }
                Effect::Size { feature } => (Op::Size(feature), true),
                Effect::Variation { variation } => (Op::Variation(variation), true),
                Effect::Float { slot } => (Op::Float(slot), true),
                Effect::Process => (Op::None, true),
            };
            ops.push(op);
            live.push(alive);
        }
        let deviated: Vec<(usize, bool)> = (0..nf)
            .filter(|&i| has_dev[i])
            .map(|i| (i, rotates[i]))
            .collect();
        let twisted: Vec<bool> = {
            let mut t = vec![false; nf];
            for (_, members) in &twist {
                for &(i, _) in members {
                    t[i] = true;
                }
            }
            t
        };
        let reset = (0..nf)
            .filter(|&i| !has_dev[i] && (twisted[i] || drilled[i]))
            .collect();
        let mut measured = Vec::new();
        for m in &self.measures {
            for i in measure_reads(&m.kind) {
                if !measured.contains(&i) {
                    measured.push(i);
                }
            }
        }
        self.derived = Derived {
            twist_members: twist,
            ops,
            bonus,
            deviated,
            reset,
            sizes: self.features.iter().map(|f| f.size).collect(),
            variations: self.variations.iter().map(Variation::nominal).collect(),
            measured,
            live,
        };
    }

    /// Features whose frame a step reads (before it writes anything).
    fn step_reads(&self, step: &Step) -> Vec<usize> {
        match step {
            Step::Fixed { .. } => vec![],
            Step::Locate {
                datums,
                targets,
                floats,
                ..
            } => {
                let mut v: Vec<usize> = datums.iter().chain(targets).flatten().copied().collect();
                for fl in floats.iter().flatten() {
                    if let FloatKind::Slot { slot, .. } = fl.kind {
                        v.push(slot);
                    }
                }
                v
            }
            Step::BestFit { pairs, .. } => pairs.iter().flat_map(|&(a, b)| [a, b]).collect(),
            Step::Drill { through, .. } => vec![*through],
        }
    }

    /// Working memory for one batch.
    pub fn scratch(&self) -> Scratch {
        let nf = self.features.len();
        Scratch {
            values: vec![0.0; self.inputs.len()],
            dev: vec![[0.0; 6]; nf],
            size: vec![0.0; nf],
            frame: self.features.iter().map(|f| f.frame).collect(),
            part: vec![Pose::identity(); self.parts.len()],
            part_identity: vec![true; self.parts.len()],
            world: self.features.iter().map(|f| f.frame).collect(),
            variation: self.variations.iter().map(|v| v.nominal()).collect(),
            float: vec![0.5; self.float_slots],
            pts_a: Vec::with_capacity(8),
            pts_b: Vec::with_capacity(8),
        }
    }

    /// Draw the input values of one sample into `scratch.values`.
    #[inline]
    pub fn draw(&self, rng: &mut ChaCha8Rng, scratch: &mut Scratch) {
        let live = &self.derived.live;
        for ((v, input), &alive) in scratch.values.iter_mut().zip(&self.inputs).zip(live) {
            // Superseded inputs (tolerances of drilled features) change no result: not drawn.
            *v = if alive {
                input.dist.sample(rng)
            } else {
                input.dist.mean()
            };
        }
    }

    /// Set the input values from standard normal variates (rare-event estimators).
    pub fn set_from_standard_normal(&self, u: &[f64], scratch: &mut Scratch) {
        for ((v, input), u) in scratch.values.iter_mut().zip(&self.inputs).zip(u) {
            *v = input.dist.from_standard_normal(*u);
        }
    }

    /// Set every input to its nominal value: tolerances at their mean, floats centred (a hole
    /// on its pin, a slot centred on its pin).
    pub fn set_nominal(&self, scratch: &mut Scratch) {
        for (v, input) in scratch.values.iter_mut().zip(&self.inputs) {
            *v = input.nominal_value();
        }
        for step in &self.steps {
            if let Step::Locate { floats, .. } = step {
                for fl in floats.iter().flatten() {
                    if let FloatKind::Disc { .. } = fl.kind
                        && let Some(i) = self.float_input(fl.first_slot)
                    {
                        scratch.values[i] = 0.0;
                    }
                }
            }
        }
    }

    /// The input driving a float slot.
    pub fn float_input(&self, slot: usize) -> Option<usize> {
        self.inputs
            .iter()
            .position(|i| i.effect == Effect::Float { slot })
    }

    /// Evaluate every measure for the input values in `scratch.values`, writing `out`
    /// (len = measures).
    pub fn evaluate(&self, scratch: &mut Scratch, out: &mut [f64]) -> Result<(), EvalError> {
        let s = scratch;
        let d = &self.derived;
        s.size.copy_from_slice(&d.sizes);
        s.variation.copy_from_slice(&d.variations);
        // A part not yet placed sits at its drawn position (its jig).
        for (p, id) in s.part.iter_mut().zip(s.part_identity.iter_mut()) {
            *p = Pose::identity();
            *id = true;
        }
        for &(i, _) in &d.deviated {
            s.dev[i] = [0.0; 6];
        }
        for &i in &d.reset {
            s.frame[i] = self.features[i].frame;
        }
        {
            let dev = s.dev.as_flattened_mut();
            for (op, &x) in d.ops.iter().zip(&s.values) {
                match *op {
                    Op::Dev(k) => dev[k] += x,
                    Op::Size(f) => s.size[f] += x,
                    Op::Variation(v) => s.variation[v] += x,
                    Op::Float(slot) => s.float[slot] = x,
                    Op::None => {}
                }
            }
        }
        // Position bonus reads the sampled sizes.
        for &(k, effect) in &d.bonus {
            if let Effect::PositionBonus {
                feature,
                axis,
                zone,
                condition_size,
                sign,
            } = effect
            {
                let bonus = (sign * (s.size[feature] - condition_size)).max(0.0);
                s.dev[feature][3 + axis] += s.values[k] * (zone + bonus) / zone;
            }
        }
        for &(i, rotates) in &d.deviated {
            let f = &self.features[i].frame;
            let dv = &s.dev[i];
            let t = Vector3::new(dv[3], dv[4], dv[5]);
            s.frame[i] = if rotates {
                *f * Pose::from_rotation_vector(&Vector3::new(dv[0], dv[1], dv[2]), t)
            } else {
                // A pure translation in the feature frame: f * (I, t) = (R, R t + p).
                Pose::from_matrix_unchecked(*f.rot(), f.rot() * t + f.trans())
            };
        }
        // Twist: a feature at nominal station y along the axis turns by rate * y about the axis.
        for (vi, members) in &self.derived.twist_members {
            let Variation::Twist { origin, axis, .. } = &self.variations[*vi] else {
                continue;
            };
            let rate = s.variation[*vi];
            if rate == 0.0 {
                continue;
            }
            for &(i, station) in members {
                let r = crate::geometry::exp_so3(&(axis * (rate * station)));
                let f = &s.frame[i];
                let trans = origin + r * (f.trans() - origin);
                s.frame[i] = Pose::from_matrix_unchecked(r * f.rot(), trans);
            }
        }
        for step in &self.steps {
            match step {
                Step::Fixed { part } => {
                    s.part[*part] = Pose::identity();
                    s.part_identity[*part] = true;
                }
                Step::Locate {
                    part,
                    datums,
                    targets,
                    floats,
                } => {
                    let fk = |i: usize| self.features[i].kind;
                    let [Some(da), Some(db)] = [datums[0], datums[1]] else {
                        return Err(EvalError("locate needs datums A and B".into()));
                    };
                    let [Some(ta), Some(tb)] = [targets[0], targets[1]] else {
                        return Err(EvalError("locate needs targets A and B".into()));
                    };
                    let mut tbw = self.world(s, tb);
                    let mut tcw = targets[2].map(|t| self.world(s, t));
                    // Floats move the target axes within the clearance (equivalent to moving
                    // the part's datum the other way).
                    for (k, fl) in floats.iter().enumerate() {
                        let Some(fl) = fl else { continue };
                        let target_pose = if k == 0 {
                            &mut tbw
                        } else {
                            tcw.as_mut().unwrap_or(&mut tbw)
                        };
                        let shift = self.float_offset(s, fl, target_pose.rot());
                        *target_pose = Pose::from_matrix_unchecked(
                            *target_pose.rot(),
                            target_pose.trans() + shift,
                        );
                    }
                    let taw = self.world(s, ta);
                    let target = drf(
                        (&taw, fk(ta)),
                        (&tbw, fk(tb)),
                        targets[2].zip(tcw.as_ref()).map(|(t, p)| (p, fk(t))),
                        false,
                    )?;
                    let mine = drf(
                        (&s.frame[da], fk(da)),
                        (&s.frame[db], fk(db)),
                        datums[2].map(|d| (&s.frame[d], fk(d))),
                        true,
                    )?;
                    s.part[*part] = target * mine.inverse();
                    s.part_identity[*part] = false;
                }
                Step::BestFit { part, pairs } => {
                    s.pts_a.clear();
                    s.pts_b.clear();
                    for &(pf, tf) in pairs {
                        s.pts_a.push(*s.frame[pf].trans());
                        let w = s.part[self.features[tf].part] * s.frame[tf];
                        s.pts_b.push(*w.trans());
                    }
                    s.part[*part] =
                        best_fit(&s.pts_a, &s.pts_b, None).map_err(|e| EvalError(e.to_string()))?;
                    s.part_identity[*part] = false;
                }
                Step::Drill {
                    feature,
                    through,
                    process,
                } => {
                    let tool_world = self.world(s, *through);
                    let host = self.features[*feature].part;
                    let mut local = if s.part_identity[host] {
                        tool_world
                    } else {
                        s.part[host].inverse() * tool_world
                    };
                    if let Some([ix, iy]) = process {
                        let shift = Vector3::new(s.values[*ix], s.values[*iy], 0.0);
                        local = Pose::from_matrix_unchecked(
                            *local.rot(),
                            local.rot() * shift + local.trans(),
                        );
                    }
                    s.frame[*feature] = local;
                }
            }
        }
        for &i in &self.derived.measured {
            s.world[i] = self.world(s, i);
        }
        for (m, o) in self.measures.iter().zip(out.iter_mut()) {
            *o = self.measure(s, &m.kind)?;
        }
        Ok(())
    }

    /// The float of a float slot as a shift of the target feature, assembly coordinates, m.
    /// A hole/pin float lies in the plane normal to the target axis; a slot float lies across the
    /// slot, whose direction is taken from the part's own (nominally identity) frame: the error
    /// of that is the float times the part's orientation error, below 1e-7 m for 0.1 mm of float
    /// and 1 mrad.
    fn float_offset(&self, s: &Scratch, fl: &FloatSlot, target_rot: &Matrix3<f64>) -> Vector3<f64> {
        match fl.kind {
            FloatKind::Disc {
                hole,
                pin,
                fastener,
            } => {
                let r = match fastener {
                    Some(d) => 0.5 * ((s.size[hole] - d) + (s.size[pin] - d)),
                    None => 0.5 * (s.size[hole] - s.size[pin]),
                }
                .max(0.0);
                let u1 = s.float[fl.first_slot];
                let u2 = s.float[fl.first_slot + 1];
                let rad = r * u1.sqrt();
                let (sn, cs) = (std::f64::consts::TAU * u2).sin_cos();
                target_rot * Vector3::new(rad * cs, rad * sn, 0.0)
            }
            FloatKind::Slot { slot, pin } => {
                let half = (0.5 * (s.size[slot] - s.size[pin])).max(0.0);
                let u = s.float[fl.first_slot];
                s.frame[slot].rot() * Vector3::new(0.0, half * (2.0 * u - 1.0), 0.0)
            }
        }
    }

    /// Roller-to-track misfit along `normal`, m (the pretension's position term).
    fn misfit(&self, s: &Scratch, roller: usize, track: usize, normal: &Vector3<f64>) -> f64 {
        (s.world[roller].trans() - s.world[track].trans()).dot(normal)
    }

    /// World pose of feature `i` with the current part poses.
    #[inline]
    fn world(&self, s: &Scratch, i: usize) -> Pose {
        let p = self.features[i].part;
        if s.part_identity[p] {
            s.frame[i]
        } else {
            s.part[p] * s.frame[i]
        }
    }

    fn measure(&self, s: &Scratch, kind: &MeasureKind) -> Result<f64, EvalError> {
        Ok(match kind {
            MeasureKind::Distance {
                from,
                to,
                direction,
            } => (s.world[*to].trans() - s.world[*from].trans()).dot(direction),
            MeasureKind::Angle { from, to, about } => {
                let a = s.world[*from].rot().column(2).into_owned();
                let b = s.world[*to].rot().column(2).into_owned();
                a.cross(&b).dot(about).atan2(a.dot(&b))
            }
            MeasureKind::Clearance { outer, inner } => s.size[*outer] - s.size[*inner],
            MeasureKind::Gap {
                outer,
                inner,
                direction,
            } => {
                let d = (s.world[*inner].trans() - s.world[*outer].trans()).dot(direction);
                0.5 * (s.size[*outer] - s.size[*inner]) - d.abs()
            }
            MeasureKind::TrackMisalignment {
                tracks,
                which,
                stroke,
                angle,
            } => {
                let delta = |st: f64| -> Result<f64, EvalError> {
                    let mut pts = [Vector3::zeros(); 4];
                    for (k, &t) in tracks.iter().enumerate() {
                        let w = s.world[t];
                        pts[k] = w.trans() + w.rot().column(0) * st;
                    }
                    let others = match which {
                        0 => [1, 2, 3],
                        1 => [0, 2, 3],
                        2 => [0, 1, 3],
                        _ => [0, 1, 2],
                    };
                    let plane = crate::geometry::Plane::through_points(
                        &pts[others[0]],
                        &pts[others[1]],
                        &pts[others[2]],
                    )
                    .map_err(|e| EvalError(e.to_string()))?;
                    // Orient the plane normal with the first track's normal.
                    let nz = s.world[tracks[0]].rot().column(2).into_owned();
                    let sign = if plane.normal().dot(&nz) < 0.0 {
                        -1.0
                    } else {
                        1.0
                    };
                    Ok(sign * plane.signed_distance(&pts[*which]))
                };
                let d1 = delta(*stroke)?;
                if *angle {
                    ((d1 - delta(0.0)?) / stroke).atan()
                } else {
                    d1
                }
            }
            MeasureKind::TrackAngle { track, normal } => {
                let x = s.world[*track].rot().column(0).into_owned();
                x.dot(normal).clamp(-1.0, 1.0).asin()
            }
            MeasureKind::Variation { variation } => s.variation[*variation],
            MeasureKind::AssemblingDiameter {
                roller,
                track,
                normal,
            } => s.size[*track] - 2.0 * self.misfit(s, *roller, *track, normal).abs(),
            MeasureKind::Interference {
                roller,
                track,
                normal,
            } => {
                s.size[*roller]
                    - (s.size[*track] - 2.0 * self.misfit(s, *roller, *track, normal).abs())
            }
        })
    }
}
