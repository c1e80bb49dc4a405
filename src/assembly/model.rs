//! The validated assembly compiled into a flat evaluation plan, its scratch memory, its random
//! draws, and the entry points of its evaluation (the kernel itself is `eval.rs`).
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

use nalgebra::Vector3;
use rand::rngs::ChaCha8Rng;
use rand_distr::{Distribution as _, StandardNormal};

use super::distribution::{Dist, Shape};
use super::eval::Work;
#[cfg(target_arch = "x86_64")]
use super::lanerng::avx2::{Lanes, finish_normal};
use super::lanerng::{LANES, LaneRng};
use super::lanes::{Cols, L, Pose64};
use crate::geometry::Pose;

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

crate::choices::choices! {
    /// The kind of a `[[part.tolerance]]` (its `kind` in a file).
    #[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
    #[serde(rename_all = "snake_case")]
    pub enum ToleranceKind {
        /// Size +/- (holes, pins, slots, tracks, rollers).
        Size = "size",
        /// Position zone (diametral), with an optional material condition.
        Position = "position",
        /// Profile zone along the feature normal.
        Profile = "profile",
        /// Orientation: the tilt a zone over a length (or an angle) allows.
        Orientation = "orientation",
        /// Flatness: the plane seats anywhere in its zone.
        Flatness = "flatness",
    }
}

/// What kind of source an input belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SourceKind {
    /// A tolerance of a feature.
    Tolerance(ToleranceKind),
    /// The position tolerance of a drilling step.
    Drill,
    /// A variation source (`[[variation]]` or a chain contributor's).
    Variation,
    /// A mating float's drive (not a tolerance).
    Float,
}

/// A scalar random input of the model.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Input {
    /// Human name, e.g. `wing.support1_hole position x`.
    pub name: String,
    /// The tolerance or variation this input belongs to (for contributions), by name.
    pub source: String,
    /// The kind of that source.
    pub kind: SourceKind,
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
        /// Deformed only in the assembly state: a [`Step::Release`] takes it away, and the drawn
        /// geometry has no part of it (its nominal is a systematic value, not a drawing's).
        assembly: bool,
        /// In the assembly state, the part's datum features A, B[, C] when its other features
        /// are made from their datum reference frame while the part is deformed (`None`: they
        /// were made before and follow the deformation).
        from_datums: Option<[Option<usize>; 3]>,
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
        /// A datum axis B without C (a part symmetric about it): the direction (assembly
        /// coordinates, across the axis) whose projection fixes the free rotation about the
        /// axis in both datum frames, so the rotation stays at nominal.
        spin_hint: Option<[f64; 3]>,
    },
    /// Best fit of part features onto target features (point pairs, least squares).
    BestFit {
        /// Part index.
        part: usize,
        /// (part feature, target feature) pairs.
        pairs: Vec<(usize, usize)>,
        /// The part features lie on one line (nominal geometry): the rotation about it is kept
        /// at nominal ([`crate::geometry::best_fit_line`]).
        line: bool,
    },
    /// The assembly-state deformation `variation` (a twist) is taken away: every feature of its
    /// part turns back by the twist at its station, and the placement steps `replay` (earlier
    /// steps placing non-tool parts on that part, directly or through each other, and the
    /// part's own placement) run again with the same inputs, so those parts follow it.
    Release {
        /// Variation index.
        variation: usize,
        /// Indices of the steps run again, in step order.
        replay: Vec<usize>,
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

/// The reference a track misalignment measures against, fixed by the nominal geometry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum TrackReference {
    /// The plane through exactly three other tracks' points.
    Plane3,
    /// The best-fit plane of four or more other tracks' points.
    FittedPlane,
    /// The line through two other tracks' points, or the best-fit line of more that lie on one
    /// line; the offset is taken along the first track's normal made perpendicular to it.
    Line,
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
    /// Misalignment of track `which` relative to the reference of the others (the plane through
    /// three, the best-fit plane of more, or the line of two or of collinear ones: see
    /// `geometry/measure.rs`), tracks followed along their x axes over `stroke`; offsets are
    /// oriented with the first track's normal.
    TrackMisalignment {
        /// The track features (at least 3), in roller order.
        tracks: Vec<usize>,
        /// Index into `tracks` of the track measured.
        which: usize,
        /// The reference the other tracks define (decided once, on the nominal geometry).
        reference: TrackReference,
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
    /// A dimension chain: the sum of its terms, each a sign times a variation source's value or
    /// an earlier measure's value, in term order.
    Stack {
        /// The terms.
        terms: Vec<StackTerm>,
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

/// One term of a [`MeasureKind::Stack`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct StackTerm {
    /// +1 or -1.
    pub sign: f64,
    /// What the term reads.
    pub of: StackSource,
}

/// What a stack term reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StackSource {
    /// The value of a variation source (a contributor's dimension).
    Variation(usize),
    /// The value of a measure evaluated before the stack.
    Measure(usize),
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
    /// Nominal value: the value with every input at its mean (a mean shift, a zone off the
    /// drawn nominal and a systematic assembly-state deformation move it), SI.
    pub nominal: f64,
    /// Drawn value: every deviation at zero and no twist (in the assembly or the service
    /// state), SI. The force solver's misalignments and offsets are deviations from it.
    pub drawn: f64,
}

/// Pretension definition of one roller (paper section 4).
#[derive(Debug, Clone, serde::Serialize)]
pub struct Pretension {
    /// Name.
    pub name: String,
    /// Index of the assembling-diameter measure.
    pub assembling_measure: usize,
    /// Index of the interference measure (the fit).
    pub interference_measure: usize,
    /// Index of the misfit measure: track centre minus roller centre along the normal, m.
    pub misfit_measure: usize,
    /// Index of the clearance measure: slot width minus roller diameter, m.
    pub clearance_measure: usize,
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
    /// Groups of correlated inputs (a Gaussian copula each), disjoint.
    pub correlations: Vec<super::copula::Correlation>,
    /// Derived look-ups for the evaluation (see [`Assembly::prepare`]).
    #[serde(skip)]
    pub derived: Derived,
}

/// Look-ups derived from the plan once, so the per-sample evaluation does no searching.
#[derive(Debug, Clone, Default)]
pub struct Derived {
    /// Per twist variation: (feature, nominal station along the twist axis, m), without the
    /// features a drill step overwrites before any step reads them.
    pub(crate) twist_members: Vec<(usize, Vec<(usize, f64)>)>,
    /// Parts whose features are made from their datum frame while twisted (see
    /// [`Variation::Twist`]'s `from_datums`), applied after the twists.
    pub(crate) from_datums: Vec<FromDatums>,
    /// Per step: for a release, every feature of its part with its station along the twist
    /// axis; empty for the other steps.
    pub(crate) release_members: Vec<Vec<(usize, f64)>>,
    /// Where each live input's value goes, by kind: (target, input index), in input order
    /// within each kind (so every target sums its inputs in input order).
    pub(crate) ops: Ops,
    /// Position-with-bonus inputs, applied after the sizes: (input index, its effect).
    pub(crate) bonus: Vec<(usize, Effect)>,
    /// Features with a deviation of their own (not drilled): (feature, any rotation input, the
    /// rotation columns the deviation writes). Those are the columns read (`frame_cols`) if the
    /// frame rotates (by its own inputs or a twist), else none: the rotation stays the nominal
    /// one the kernel's memory starts with.
    pub(crate) deviated: Vec<(usize, bool, Cols)>,
    /// Features whose frame is reset to nominal before each sample (their translation and the
    /// rotation columns read): those without a deviation of their own that are twisted, or
    /// drilled but read by a step before the drill.
    pub(crate) reset: Vec<(usize, Cols)>,
    /// Per feature: the columns of its frame's rotation that are ever read, by a step or a
    /// measure, of the frame itself or of the world pose built from it (column `j` of a world
    /// rotation is the part's rotation times column `j` of the frame), or of a frame drilled
    /// through it. Wherever the kernel writes a frame it computes only these columns; the others
    /// hold stale values that nothing reads.
    pub(crate) frame_cols: Vec<Cols>,
    /// Per measure: for a track misalignment, the kernel's slot for its offset at full stroke
    /// and whether this measure computes it (false: an earlier measure of the same tracks,
    /// measured track and stroke did; the flap measures one misalignment as an angle and as an
    /// offset). `None` for the other measures.
    pub(crate) delta_slot: Vec<Option<(usize, bool)>>,
    /// Number of those slots.
    pub(crate) delta_slots: usize,
    /// Nominal feature sizes, m.
    pub(crate) sizes: Vec<f64>,
    /// Features with a size input (the others keep their nominal size), in order.
    pub(crate) sized: Vec<usize>,
    /// Variation sources with an input (the others keep their nominal value), in order.
    pub(crate) varied: Vec<usize>,
    /// Nominal variation values.
    pub(crate) variations: Vec<f64>,
    /// Features the measures read, with the columns of their world rotation read: their world
    /// poses (translation and those columns) are computed once per sample.
    pub(crate) measured: Vec<(usize, Cols)>,
    /// Per input: whether it changes any result (false for the location tolerances of a drilled
    /// feature, superseded by the tool): dead inputs are not drawn and stay at their mean.
    pub live: Vec<bool>,
    /// Nominal feature frames as constants for the kernel.
    pub(crate) frames: Vec<Pose64>,
    /// The live inputs in input order (what a sample draws; their distributions are read from
    /// `inputs`, which a trade study may edit without preparing again).
    pub(super) drawn: Vec<usize>,
    /// The dead inputs.
    pub(super) fixed: Vec<usize>,
    /// Whether the plan is a dimension chain alone: no step, no input on a feature and every
    /// measure a sum of variation sources and earlier measures (`[[stack]]` files), evaluated
    /// by [`Assembly::chain_rows`].
    pub(crate) chain: bool,
    /// A chain plan's measures in order: each a sum over its run of `chain_terms` or a
    /// variation source's value.
    pub(crate) chain_measures: Vec<super::chain::ChainMeasure>,
    /// The terms of the sums: subtracted or added, and what they read.
    pub(crate) chain_terms: Vec<(bool, StackSource)>,
    /// A chain plan whose sums take each drawn input once, in draw order: the sums as the
    /// draws come (`chain.rs`).
    pub(crate) chain_stream: Option<super::chain::ChainStream>,
}

/// The features of a twisted part made from its datum reference frame: each sample they move by
/// `G = DRF(datums as they are) DRF(datums as drawn)^-1`, the rigid motion of that frame.
#[derive(Debug, Clone)]
pub(crate) struct FromDatums {
    /// The datum features A, B[, C].
    pub datums: [Option<usize>; 3],
    /// The inverse of the drawn datum reference frame.
    pub drawn_inverse: Pose64,
    /// The features made from it (the part's others, without those drilled before any read).
    pub features: Vec<usize>,
}

/// Where one input's value goes, resolved at prepare time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Op {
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

/// The live inputs' [`Op`]s split by kind, each list in input order: (target, input index).
/// The kernel runs four tight loops instead of a dispatch per input.
#[derive(Debug, Clone, Default)]
pub(crate) struct Ops {
    /// Index into the flat deviation array (`Op::Dev`).
    pub dev: Vec<(usize, usize)>,
    /// Feature whose size the input adds to.
    pub size: Vec<(usize, usize)>,
    /// Variation source the input adds to.
    pub variation: Vec<(usize, usize)>,
    /// Float slot the input sets.
    pub float: Vec<(usize, usize)>,
}

impl Ops {
    fn from_ops(ops: &[Op]) -> Ops {
        let mut o = Ops::default();
        for (k, op) in ops.iter().enumerate() {
            match *op {
                Op::Dev(t) => o.dev.push((t, k)),
                Op::Size(t) => o.size.push((t, k)),
                Op::Variation(t) => o.variation.push((t, k)),
                Op::Float(t) => o.float.push((t, k)),
                Op::None => {}
            }
        }
        o
    }
}

/// Per-batch working memory of the evaluation.
#[derive(Debug, Clone)]
pub struct Scratch {
    /// Input values of the current sample.
    pub values: Vec<f64>,
    /// One-sample kernel memory.
    one: Work<1>,
    /// Four-sample kernel memory (the Monte Carlo's pass).
    pub(super) four: Work<4>,
}

impl Scratch {
    /// Part poses of the last one-sample evaluation, in part order.
    pub fn part_poses(&self) -> Vec<Pose> {
        self.one.part.iter().map(|p| p.lane(0)).collect()
    }

    /// Stores the current `values` as lane `lane` (0..4) of the four-sample pass.
    #[inline]
    pub fn stash_lane(&mut self, lane: usize) {
        for (l, &v) in self.four.values.iter_mut().zip(&self.values) {
            l.0[lane] = v;
        }
    }

    /// Sets `values` back to lane `lane` of the four-sample pass.
    pub fn restore_lane(&mut self, lane: usize) {
        for (v, l) in self.values.iter_mut().zip(&self.four.values) {
            *v = l.0[lane];
        }
    }

    /// Input `k` of the four lanes of the last four-sample draw.
    pub fn lane_input(&self, k: usize) -> [f64; 4] {
        self.four.values[k].0
    }

    /// Measure `k` of lane `lane` of the last four-sample pass.
    #[inline]
    pub fn lane_output(&self, k: usize, lane: usize) -> f64 {
        self.four.out[k].0[lane]
    }
}

/// Why a sample could not be evaluated (degenerate sampled geometry).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct EvalError(pub String);

/// Features whose world pose a measure reads, with the columns of the world rotation it reads
/// (the translation is always read).
fn measure_reads(kind: &MeasureKind) -> Vec<(usize, Cols)> {
    match kind {
        MeasureKind::Distance { from, to, .. } => vec![(*from, Cols::NONE), (*to, Cols::NONE)],
        MeasureKind::Angle { from, to, .. } => vec![(*from, Cols::Z), (*to, Cols::Z)],
        MeasureKind::Gap { outer, inner, .. } => vec![(*outer, Cols::NONE), (*inner, Cols::NONE)],
        // The tracks followed along their x axes; the plane oriented by the first's normal.
        MeasureKind::TrackMisalignment { tracks, .. } => tracks
            .iter()
            .enumerate()
            .map(|(k, &t)| (t, if k == 0 { Cols::X | Cols::Z } else { Cols::X }))
            .collect(),
        MeasureKind::TrackAngle { track, .. } => vec![(*track, Cols::X)],
        MeasureKind::AssemblingDiameter { roller, track, .. }
        | MeasureKind::Interference { roller, track, .. } => {
            vec![(*roller, Cols::NONE), (*track, Cols::NONE)]
        }
        MeasureKind::Clearance { .. }
        | MeasureKind::Variation { .. }
        | MeasureKind::Stack { .. } => vec![],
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
        let station = |i: usize, origin: &Vector3<f64>, axis: &Vector3<f64>| {
            (self.features[i].frame.trans() - origin).dot(axis)
        };
        let mut twist = Vec::new();
        let mut from_datums = Vec::new();
        // Features a step moves in place (twist, frame of datums, release): their frames are
        // restored or rewritten before each sample.
        let mut moved = vec![false; nf];
        for (vi, v) in self.variations.iter().enumerate() {
            if let Variation::Twist {
                part,
                origin,
                axis,
                from_datums: fd,
                ..
            } = v
            {
                let datums: Vec<usize> = fd.iter().flatten().flatten().copied().collect();
                let (mut members, mut made) = (Vec::new(), Vec::new());
                for (i, f) in self.features.iter().enumerate() {
                    if f.part != *part || !read_before_drill[i] {
                        continue;
                    }
                    moved[i] = true;
                    if fd.is_none() || datums.contains(&i) {
                        members.push((i, station(i, origin, axis)));
                    } else {
                        made.push(i);
                    }
                }
                twist.push((vi, members));
                if let Some(d) = fd {
                    let drawn_inverse = self
                        .drawn_datum_frame(*d)
                        .map(|p| Pose64::from_pose(&p.inverse()))
                        .unwrap_or(Pose64::from_pose(&Pose::identity()));
                    from_datums.push(FromDatums {
                        datums: *d,
                        drawn_inverse,
                        features: made,
                    });
                }
            }
        }
        // A release turns back every feature of its part; one drilled before the release is
        // rewritten by its drill each sample, the others are restored.
        let mut release_members = vec![Vec::new(); self.steps.len()];
        for (k, st) in self.steps.iter().enumerate() {
            if let Step::Release { variation, .. } = st
                && let Variation::Twist {
                    part, origin, axis, ..
                } = &self.variations[*variation]
            {
                for (i, f) in self.features.iter().enumerate() {
                    if f.part == *part {
                        release_members[k].push((i, station(i, origin, axis)));
                        if drilled_at[i].is_none_or(|d| d > k) {
                            moved[i] = true;
                        }
                    }
                }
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
        let twisted = moved;
        let mut measured: Vec<(usize, Cols)> = Vec::new();
        for m in &self.measures {
            for (i, cols) in measure_reads(&m.kind) {
                match measured.iter_mut().find(|(f, _)| *f == i) {
                    Some((_, c)) => *c |= cols,
                    None => measured.push((i, cols)),
                }
            }
        }
        let frame_cols = self.frame_columns(&measured);
        let (delta_slot, delta_slots) = self.delta_slots();
        let ops = Ops::from_ops(&ops);
        let targets = |list: &[(usize, usize)]| {
            let mut t: Vec<usize> = list.iter().map(|&(t, _)| t).collect();
            t.sort_unstable();
            t.dedup();
            t
        };
        let (sized, varied) = (targets(&ops.size), targets(&ops.variation));
        let deviated = (0..nf)
            .filter(|&i| has_dev[i])
            .map(|i| {
                let writes = if rotates[i] || twisted[i] {
                    frame_cols[i]
                } else {
                    Cols::NONE
                };
                (i, rotates[i], writes)
            })
            .collect();
        // A drilled feature that no step reads before its drill is overwritten before any read,
        // so only twisted ones and drilled ones read earlier need their nominal frame back.
        let reset = (0..nf)
            .filter(|&i| !has_dev[i] && (twisted[i] || (drilled[i] && read_before_drill[i])))
            .map(|i| (i, frame_cols[i]))
            .collect();
        self.derived = Derived {
            twist_members: twist,
            from_datums,
            release_members,
            ops,
            bonus,
            deviated,
            reset,
            frame_cols,
            delta_slot,
            delta_slots,
            sizes: self.features.iter().map(|f| f.size).collect(),
            sized,
            varied,
            variations: self.variations.iter().map(Variation::nominal).collect(),
            measured,
            frames: self
                .features
                .iter()
                .map(|f| Pose64::from_pose(&f.frame))
                .collect(),
            drawn: (0..self.inputs.len())
                .filter(|&k| live[k] && !self.correlations.iter().any(|c| c.inputs.contains(&k)))
                .collect(),
            fixed: (0..self.inputs.len()).filter(|&k| !live[k]).collect(),
            live,
            chain: false,
            chain_measures: Vec::new(),
            chain_terms: Vec::new(),
            chain_stream: None,
        };
        self.chain_plan();
    }

    /// Per measure, its track misalignment offset slot (see [`Derived::delta_slot`]), and the
    /// number of slots.
    fn delta_slots(&self) -> (Vec<Option<(usize, bool)>>, usize) {
        let mut keys: Vec<(&[usize], usize, u64)> = Vec::new();
        let slots = self
            .measures
            .iter()
            .map(|m| {
                let MeasureKind::TrackMisalignment {
                    ref tracks,
                    which,
                    stroke,
                    ..
                } = m.kind
                else {
                    return None;
                };
                let key = (tracks.as_slice(), which, stroke.to_bits());
                Some(match keys.iter().position(|k| *k == key) {
                    Some(slot) => (slot, false),
                    None => {
                        keys.push(key);
                        (keys.len() - 1, true)
                    }
                })
            })
            .collect();
        (slots, keys.len())
    }

    /// Per feature, the columns of its frame's rotation that anything reads (see
    /// [`Derived::frame_cols`]), given the world columns the measures read.
    fn frame_columns(&self, measured: &[(usize, Cols)]) -> Vec<Cols> {
        let mut need = vec![Cols::NONE; self.features.len()];
        // Column j of a world rotation reads column j of the frame.
        for &(i, cols) in measured {
            need[i] |= cols;
        }
        for step in &self.steps {
            match step {
                Step::Locate {
                    datums,
                    targets,
                    floats,
                    ..
                } => {
                    // The datum reference frames read the z axes (and origins).
                    for &i in datums.iter().chain(targets).flatten() {
                        need[i] |= Cols::Z;
                    }
                    for (k, fl) in floats.iter().enumerate() {
                        let Some(fl) = fl else { continue };
                        match fl.kind {
                            // A disc float turns with the whole target rotation (C's float goes
                            // to B when there is no C, as in the kernel).
                            FloatKind::Disc { .. } => {
                                let target = if k == 1 { targets[2] } else { None };
                                if let Some(t) = target.or(targets[1]) {
                                    need[t] = Cols::ALL;
                                }
                            }
                            // A slot float lies along the slot's own frame.
                            FloatKind::Slot { slot, .. } => need[slot] = Cols::ALL,
                        }
                    }
                }
                // A process deviation moves the drilled frame by its whole rotation.
                Step::Drill {
                    feature,
                    process: Some(_),
                    ..
                } => need[*feature] = Cols::ALL,
                // Best fits read origins only; a release writes only what is read.
                Step::Fixed { .. }
                | Step::BestFit { .. }
                | Step::Drill { .. }
                | Step::Release { .. } => {}
            }
        }
        // A datum frame built from a twisted part's own datums reads their z axes.
        for v in &self.variations {
            if let Variation::Twist {
                from_datums: Some(d),
                ..
            } = v
            {
                for &i in d.iter().flatten() {
                    need[i] |= Cols::Z;
                }
            }
        }
        // A drilled frame's column j is computed from the tool's column j: the tool needs what
        // the drilled feature needs, through chains of drills (until nothing changes).
        loop {
            let mut changed = false;
            for step in &self.steps {
                if let Step::Drill {
                    feature, through, ..
                } = step
                    && !need[*through].contains(need[*feature])
                {
                    let add = need[*feature];
                    need[*through] |= add;
                    changed = true;
                }
            }
            if !changed {
                return need;
            }
        }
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
            // The steps a release runs again are earlier steps, counted there.
            Step::Release { .. } => vec![],
        }
    }

    /// Working memory for one batch.
    pub fn scratch(&self) -> Scratch {
        let mut s = Scratch {
            values: vec![0.0; self.inputs.len()],
            one: self.work(),
            four: self.work(),
        };
        // Superseded inputs start at their mean. No step reads them, so the four-sample draw
        // does not write them.
        for &k in &self.derived.fixed {
            let mean = self.inputs[k].dist.mean();
            s.values[k] = mean;
            s.four.values[k] = L::splat(mean);
        }
        s
    }

    /// Draw the input values of one sample into `scratch.values`.
    #[inline]
    pub fn draw(&self, rng: &mut ChaCha8Rng, scratch: &mut Scratch) {
        let v = &mut scratch.values;
        // The row of the last resampled input, which the inputs resampled with it take.
        let mut row = 0.0;
        for &k in &self.derived.drawn {
            v[k] = self.inputs[k].dist.sample_row(rng, &mut row);
        }
        // Correlated inputs after the independent ones: z standard normal, y = L z, each
        // through its own inverse CDF (rows from the last up, so each reads unchanged z).
        for c in &self.correlations {
            for &k in &c.inputs {
                v[k] = StandardNormal.sample(rng);
            }
            let m = c.inputs.len();
            for i in (0..m).rev() {
                let mut y = 0.0;
                for j in 0..=i {
                    y += c.chol[i * m + j] * v[c.inputs[j]];
                }
                let k = c.inputs[i];
                v[k] = self.inputs[k].dist.from_standard_normal(y);
            }
        }
        // Superseded inputs (tolerances of drilled features) change no result: not drawn.
        for &k in &self.derived.fixed {
            v[k] = self.inputs[k].dist.mean();
        }
    }

    /// Draw the input values of the four samples of a pass, lane `i` from stream `i` of `rng`,
    /// into the four-lane kernel's inputs (evaluate with [`Assembly::evaluate4`]). Superseded
    /// inputs are not written (no step reads them; [`Assembly::scratch`] sets them to their
    /// mean).
    pub fn draw4(&self, rng: &mut LaneRng, scratch: &mut Scratch) {
        self.draw4_independent(rng, scratch);
        self.draw4_correlated(rng, &mut scratch.four.values);
    }

    /// The correlated inputs of [`Assembly::draw4`], after the independent ones, as
    /// [`Assembly::draw`] draws them, per lane.
    #[inline]
    pub(super) fn draw4_correlated(&self, rng: &mut LaneRng, v: &mut [L<4>]) {
        for c in &self.correlations {
            for &k in &c.inputs {
                v[k] = L(rng.normal4());
            }
            let m = c.inputs.len();
            for i in (0..m).rev() {
                let k = c.inputs[i];
                for lane in 0..LANES {
                    let mut y = 0.0;
                    for j in 0..=i {
                        y += c.chol[i * m + j] * v[c.inputs[j]].0[lane];
                    }
                    v[k].0[lane] = self.inputs[k].dist.from_standard_normal(y);
                }
            }
        }
    }

    /// The independent inputs of [`Assembly::draw4`].
    fn draw4_independent(&self, rng: &mut LaneRng, scratch: &mut Scratch) {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            return unsafe { self.draw4_avx2(rng, &mut scratch.four.values) };
        }
        self.draw4_lanes(rng, &mut scratch.four.values)
    }

    /// [`Assembly::draw4`] compiled for AVX2 (integer and float lanes in vector registers; the
    /// same operations, so the same bits).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn draw4_avx2(&self, rng: &mut LaneRng, values: &mut [L<4>]) {
        let mut g = Lanes::load(rng);
        self.draw4_avx2_with::<false>(&mut g, rng, values);
        g.store(rng);
    }

    /// The independent inputs of one pass drawn from the generators `g`, loaded from `rng`
    /// and left in `g` (`rng` is current only while a draw is finished through it): a run of
    /// passes keeps the state in registers ([`Assembly::chain_rows`]). `CHAIN` changes nothing
    /// but makes the chain's copy a function of its own, called once, which the compiler
    /// inlines into the chain's loop (one function called from both, it did not).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) fn draw4_avx2_with<const CHAIN: bool>(
        &self,
        g: &mut Lanes,
        rng: &mut LaneRng,
        values: &mut [L<4>],
    ) {
        use std::arch::x86_64::_mm256_storeu_pd;
        self.draw4_avx2_each(g, rng, |_, k, v| {
            // SAFETY: a 32-byte store into [f64; 4].
            unsafe { _mm256_storeu_pd(values[k].0.as_mut_ptr(), v) }
        });
    }

    /// The draws of [`Assembly::draw4_avx2_with`], each handed to `sink` with its position
    /// `n` in the draw order and its input `k` instead of stored: the lean pass of a chain sums
    /// them as they come ([`Assembly::chain_rows`]).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) fn draw4_avx2_each<F>(&self, g: &mut Lanes, rng: &mut LaneRng, mut sink: F)
    where
        F: FnMut(usize, usize, std::arch::x86_64::__m256d),
    {
        use std::arch::x86_64::{
            _mm256_add_pd, _mm256_loadu_pd, _mm256_mul_pd, _mm256_set1_pd, _mm256_sub_pd,
        };
        // The inner loop draws normal and uniform inputs (every input of the shipped files,
        // floats included) with the generators in registers; it stops at a rejected normal lane
        // or another shape, which the outer loop finishes through `rng` as the portable loop
        // does. Same draws in the same order, so the same bits. (A third arm for triangular
        // inputs cost 140 instructions per sample of the flap, which has none.)
        let scaled = |d: &Dist, z| {
            _mm256_add_pd(
                _mm256_mul_pd(z, _mm256_set1_pd(d.normal_scale())),
                _mm256_set1_pd(d.loc()),
            )
        };
        let drawn = &self.derived.drawn;
        let mut next = 0;
        // The rows of the last resampled input (the inner loop draws none).
        let mut row = [0.0; 4];
        while next < drawn.len() {
            let mut stop = None;
            for (n, &k) in drawn.iter().enumerate().skip(next) {
                let d = &self.inputs[k].dist;
                let v = match d.shape() {
                    Shape::Normal => match g.try_normal() {
                        Ok(z) => scaled(d, z),
                        Err(r) => {
                            stop = Some((n, Some(r)));
                            break;
                        }
                    },
                    Shape::Uniform => {
                        // h (2 u - 1) + shift, as `Dist::sample4`.
                        let u = g.unit();
                        let two_u = _mm256_mul_pd(_mm256_set1_pd(2.0), u);
                        let centred = _mm256_sub_pd(two_u, _mm256_set1_pd(1.0));
                        _mm256_add_pd(
                            _mm256_mul_pd(_mm256_set1_pd(d.half_width()), centred),
                            _mm256_set1_pd(d.mean_shift()),
                        )
                    }
                    _ => {
                        stop = Some((n, None));
                        break;
                    }
                };
                sink(n, k, v);
            }
            let Some((n, rejected)) = stop else { break };
            g.store(rng);
            let k = drawn[n];
            let d = &self.inputs[k].dist;
            let v = match rejected {
                Some(r) => scaled(d, finish_normal(rng, &r)),
                None => {
                    let lanes = d.sample4_row(rng, &mut row);
                    // SAFETY: a 32-byte load of [f64; 4].
                    unsafe { _mm256_loadu_pd(lanes.as_ptr()) }
                }
            };
            *g = Lanes::load(rng);
            sink(n, k, v);
            next = n + 1;
        }
    }

    #[inline(always)]
    fn draw4_lanes(&self, rng: &mut LaneRng, v: &mut [L<4>]) {
        let mut row = [0.0; LANES];
        for &k in &self.derived.drawn {
            v[k] = L(self.inputs[k].dist.sample4_row(rng, &mut row));
        }
    }

    /// Set the input values from standard normal variates (rare-event estimators).
    pub fn set_from_standard_normal(&self, u: &[f64], scratch: &mut Scratch) {
        // An input resampled by rows with the one before it takes that one's variate.
        let mut lead = 0.0;
        for ((v, input), &u) in scratch.values.iter_mut().zip(&self.inputs).zip(u) {
            if !input.dist.joint() {
                lead = u;
            }
            *v = input.dist.from_standard_normal(lead);
        }
        // The Gaussian copula is a linear map on u: y = L u over each group.
        for c in &self.correlations {
            c.apply(u, |i, y| {
                let k = c.inputs[i];
                scratch.values[k] = self.inputs[k].dist.from_standard_normal(y);
            });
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

    /// Set every input to the drawn geometry: deviations and variation sources at zero
    /// (variation sources at their nominal), floats centred as in [`Assembly::set_nominal`].
    pub fn set_drawn(&self, scratch: &mut Scratch) {
        self.set_nominal(scratch);
        for (v, input) in scratch.values.iter_mut().zip(&self.inputs) {
            if !matches!(input.effect, Effect::Float { .. }) {
                *v = 0.0;
            }
        }
    }

    /// The assembly without the nominal of its twists (the drawn geometry's model: a twist is
    /// a deformation, in the assembly or the service state, not part of the drawing), or
    /// `None` when it has none to take away.
    pub fn drawn_variant(&self) -> Option<Assembly> {
        let twisted =
            |v: &Variation| matches!(v, Variation::Twist { nominal, .. } if *nominal != 0.0);
        if !self.variations.iter().any(twisted) {
            return None;
        }
        let mut a = self.clone();
        for v in &mut a.variations {
            if let Variation::Twist { nominal, .. } = v {
                *nominal = 0.0;
            }
        }
        a.prepare();
        Some(a)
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
        for (l, &v) in scratch.one.values.iter_mut().zip(&scratch.values) {
            *l = L([v]);
        }
        self.eval_lanes(&mut scratch.one)?;
        for (o, l) in out.iter_mut().zip(&scratch.one.out) {
            *o = l.0[0];
        }
        Ok(())
    }

    /// Evaluate the four samples drawn with [`Assembly::draw4`] (or stashed with
    /// [`Scratch::stash_lane`]); read the results with
    /// [`Scratch::lane_output`]. Lane `i` gets exactly the bits [`Assembly::evaluate`] gives
    /// sample `i`. An error means some lane failed: evaluate those samples one by one.
    pub fn evaluate4(&self, scratch: &mut Scratch) -> Result<(), EvalError> {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            return unsafe { self.evaluate4_avx2(&mut scratch.four) };
        }
        self.eval_lanes(&mut scratch.four)
    }

    /// The four-lane kernel compiled for AVX2 (four f64 per vector instruction). Same operations
    /// in the same order as the portable build (no fused multiply-add), so the same bits.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn evaluate4_avx2(&self, work: &mut Work<4>) -> Result<(), EvalError> {
        self.eval_lanes(work)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// The shipped flap with its drawn inputs cycled through all four shapes (normal, uniform,
    /// triangular, truncated normal at 1.5 sigma, so its rejections are frequent).
    fn flap_with_every_shape() -> Assembly {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assemblies/fowler_flap.toml");
        let file = crate::input::load(&path).expect("shipped assembly");
        let mut asm = file.assembly.expect("tolerance model");
        let shapes = [
            Shape::Normal,
            Shape::Uniform,
            Shape::Triangular,
            Shape::TruncatedNormal,
            Shape::Normal,
        ];
        for (i, input) in asm.inputs.iter_mut().enumerate() {
            let d = &input.dist;
            let level = if shapes[i % 5] == Shape::TruncatedNormal {
                1.5
            } else {
                3.0
            };
            input.dist =
                Dist::new(shapes[i % 5], d.half_width(), level, d.mean_shift()).expect("valid");
        }
        asm
    }

    /// The shipped flap as loaded.
    fn flap() -> Assembly {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assemblies/fowler_flap.toml");
        crate::input::load(&path)
            .expect("shipped assembly")
            .assembly
            .expect("tolerance model")
    }

    #[test]
    fn the_flap_plan_computes_the_columns_its_steps_and_measures_read() {
        // Expected columns worked out by hand from assemblies/fowler_flap.toml: the datum frames
        // read z axes; a hole-on-pin float turns with the whole target pin frame, a slot float
        // with the whole slot frame; a drill with a process tolerance moves by the whole drilled
        // frame, and a drilled frame needs of its tool what it needs itself; the misalignment
        // follows the tracks' x axes with track 1's normal, the track angles read x, and the
        // rollers are read for their positions only (best fit, misfits, distances).
        let asm = flap();
        let d = &asm.derived;
        let cols = |name: &str| {
            let i = asm
                .features
                .iter()
                .position(|f| f.name == name)
                .unwrap_or_else(|| panic!("{name} is a flap feature"));
            d.frame_cols[i]
        };
        let (x, z, all, none) = (Cols::X, Cols::Z, Cols::ALL, Cols::NONE);
        for (name, want) in [
            ("wing.tool_plane", z),
            ("wing.tool_pin1", all),
            ("wing.tool_pin2", z),
            ("false_flap.plane", z),
            ("false_flap.hole1", z),
            ("false_flap.slot2", all),
            ("false_flap.pad1", z),
            ("false_flap.bush1_1", all),
            ("false_flap.bush1_2", all),
            ("wing.sup1_face", z),
            ("wing.sup1_pin1", all),
            ("wing.sup1_pin2", all),
            ("track1.base", z),
            ("track1.hole", z),
            ("track1.slot", all),
            ("track1.path", x | z),
            ("track2.path", x),
            ("track4.path", x),
            ("panel.ref_plane", z),
            ("panel.ref_pin1", all),
            ("panel.ref_pin2", z),
            ("false_wing.locator1", none),
            ("panel.roller1", none),
            ("panel.roller4", none),
        ] {
            assert_eq!(cols(name), want, "{name}");
        }
        // The deviations write the read columns of rotating frames only: a track path's
        // profile and orientation rotate it; a bush's position only moves it.
        let dev = |name: &str| {
            let i = asm.features.iter().position(|f| f.name == name).unwrap();
            d.deviated.iter().find(|e| e.0 == i).map(|e| (e.1, e.2))
        };
        assert_eq!(dev("track2.path"), Some((true, x)));
        assert_eq!(dev("false_flap.pad1"), Some((true, z)));
        assert_eq!(dev("false_flap.bush1_1"), Some((false, none)));
        assert_eq!(
            dev("panel.roller1"),
            None,
            "drilled: no deviation of its own"
        );
        // The measured world poses: translations, plus the misalignment's and angles' axes.
        let world = |name: &str| {
            let i = asm.features.iter().position(|f| f.name == name).unwrap();
            d.measured.iter().find(|e| e.0 == i).map(|e| e.1)
        };
        assert_eq!(world("track1.path"), Some(x | z));
        assert_eq!(world("track3.path"), Some(x));
        assert_eq!(world("panel.roller2"), Some(none));
    }

    #[test]
    fn misalignment_angle_and_offset_of_the_same_tracks_share_one_offset() {
        // The flap measures track 4 against tracks 1-3 over 400 mm as an angle (measure 0) and
        // as an offset (measure 1): one offset at full stroke, computed by the first.
        let mut asm = flap();
        assert_eq!(asm.derived.delta_slot[0], Some((0, true)));
        assert_eq!(asm.derived.delta_slot[1], Some((0, false)));
        assert_eq!(asm.derived.delta_slots, 1);
        assert!(asm.derived.delta_slot[2..].iter().all(Option::is_none));
        // A different stroke is a different offset.
        if let MeasureKind::TrackMisalignment { stroke, .. } = &mut asm.measures[1].kind {
            *stroke = 0.3;
        }
        asm.prepare();
        assert_eq!(asm.derived.delta_slot[1], Some((1, true)));
        assert_eq!(asm.derived.delta_slots, 2);
    }

    #[test]
    fn a_tool_needs_the_columns_of_the_frames_drilled_through_it() {
        // A chain of drills: wing.sup1_face (datum A of track 1: z) drilled through
        // panel.roller1 instead of false_flap.pad1, the roller drilled through
        // false_wing.locator1 just before. The z need goes back up the chain to the locator
        // (read for its translation only in the shipped plan), and the pad needs nothing.
        let mut asm = flap();
        let id =
            |asm: &Assembly, name: &str| asm.features.iter().position(|f| f.name == name).unwrap();
        let (pad, face) = (id(&asm, "false_flap.pad1"), id(&asm, "wing.sup1_face"));
        let roller = id(&asm, "panel.roller1");
        let locator = id(&asm, "false_wing.locator1");
        let k = asm
            .steps
            .iter()
            .position(|s| matches!(s, Step::Drill { feature, .. } if *feature == face))
            .unwrap();
        asm.steps[k] = Step::Drill {
            feature: face,
            through: roller,
            process: None,
        };
        asm.steps.insert(
            k,
            Step::Drill {
                feature: roller,
                through: locator,
                process: None,
            },
        );
        asm.prepare();
        assert_eq!(asm.derived.frame_cols[face], Cols::Z);
        assert_eq!(asm.derived.frame_cols[roller], Cols::Z);
        assert_eq!(asm.derived.frame_cols[locator], Cols::Z);
        // The pad no longer feeds anything.
        assert_eq!(asm.derived.frame_cols[pad], Cols::NONE);
    }

    #[test]
    fn avx2_draws_give_the_bits_of_the_portable_draws() {
        // The dispatching draw (AVX2 on this machine) against the portable loop, from the same
        // generator state: every value and the generators' final state bit for bit, over
        // enough passes that the ziggurat's rejected lanes (about 5 % of normal draws), its
        // tail and the truncated normal's redraws all occur many times.
        for asm in [flap_with_every_shape(), {
            let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("assemblies/fowler_flap.toml");
            crate::input::load(&path).unwrap().assembly.unwrap()
        }] {
            let mut fast = LaneRng::from_rng(&mut ChaCha8Rng::seed_from_u64(3));
            let mut portable = fast.clone();
            let mut s = asm.scratch();
            let mut reference = asm.scratch().four.values;
            for pass in 0..3000 {
                asm.draw4(&mut fast, &mut s);
                asm.draw4_lanes(&mut portable, &mut reference);
                for (k, (a, b)) in s.four.values.iter().zip(&reference).enumerate() {
                    assert_eq!(
                        a.0.map(f64::to_bits),
                        b.0.map(f64::to_bits),
                        "pass {pass} input {k} ({:?})",
                        asm.inputs[k].dist.shape()
                    );
                }
            }
            assert_eq!(format!("{fast:?}"), format!("{portable:?}"));
        }
    }
}
