//! Raw serde structs that mirror the assembly file exactly (stage one of reading input).
//! They never leave the `input` module: `input::mechanism` and friends turn them into
//! validated domain types.
//!
//! The same structs describe the file format for `flapstack schema`: each derives
//! `schemars::JsonSchema`, every `Spanned` field names the schema of its value with
//! `#[schemars(with = ...)]` (the marker types of `input::schema`, which state the dimension a
//! quantity string must have) and each field's doc line becomes its description. Adding a field
//! here without a schema does not compile, so the schema cannot drift from the reader.

use schemars::JsonSchema;
use serde::Deserialize;
use toml::Spanned;

use super::schema as s;

/// Spanned value of any TOML type (quantities are strings with units, plain numbers for
/// dimensionless values, or arrays of either per roller).
pub(crate) type SValue = Spanned<toml::Value>;

/// Inline matrix rows: each entry with its own span.
pub(crate) type SRows = Spanned<Vec<Spanned<Vec<Spanned<f64>>>>>;

/// Valid `kind` of a `[[part.feature]]`.
pub(crate) const FEATURE_KINDS: &[&str] =
    &["plane", "hole", "pin", "slot", "track", "roller", "point"];
/// Valid `kind` of a `[[part.tolerance]]`.
pub(crate) const TOLERANCE_KINDS: &[&str] = crate::assembly::ToleranceKind::NAMES;
/// Valid material condition `modifier` of a position tolerance.
pub(crate) const MATERIAL_CONDITIONS: &[&str] = &["rfs", "mmc", "lmc"];
/// Valid `dist` of a tolerance or variation source (parsed by `Shape::parse`).
pub(crate) const DISTRIBUTIONS: &[&str] = crate::assembly::distribution::Shape::FILE_NAMES;
/// Valid `fit` of measured `data`.
pub(crate) const FITS: &[&str] = &["empirical", "normal", "lognormal", "weibull", "best"];
/// Valid `kind` of a `[[variation]]`.
pub(crate) const VARIATION_KINDS: &[&str] = &["twist", "scalar"];
/// Valid `kind` of a `[[move]]`.
pub(crate) const MOVE_KINDS: &[&str] = &["fixed", "locate", "best_fit", "drill", "release"];
/// Valid `state` of a `[[variation]]` of kind twist.
pub(crate) const VARIATION_STATES: &[&str] = &["service", "assembly"];
/// Valid `features` of a `[[variation]]` of kind twist in the assembly state.
pub(crate) const TWIST_FEATURES: &[&str] = &["follow", "from_datums"];
/// Valid `kind` of a `[[measure]]`.
pub(crate) const MEASURE_KINDS: &[&str] = &[
    "distance",
    "angle",
    "clearance",
    "gap",
    "track_angle",
    "track_misalignment",
    "variation",
];
/// Valid `output` of a `track_misalignment` measure.
pub(crate) const MISALIGNMENT_OUTPUTS: &[&str] = &["angle", "offset"];
/// Valid `model` of an `allocate.cost`.
pub(crate) const COST_MODELS: &[&str] =
    &["reciprocal", "reciprocal_square", "exponential", "table"];
/// Valid `model` of `[mechanism.contact]`.
pub(crate) const CONTACT_MODELS: &[&str] = &["rigid", "linear", "hertz"];

/// The whole file.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(
    title = "flapstack assembly file",
    description = "A flapstack assembly: parts with features and GD&T tolerances, variation \
                   sources, assembly moves (including tooling), measures, roller pretension, \
                   the panel mechanism and its design sweep. Written as TOML or as the same \
                   document in JSON. Quantities are strings with a unit, e.g. \"0.4 m\", \
                   \"0.27 mm\", \"45 deg\", \"5 kN\", \"200000 kN/m\" (units: m, cm, mm, um, \
                   in, ft; rad, mrad, urad, deg, arcmin, arcsec; N, kN, MN, lbf; combined with \
                   / * ^); each field says which dimension it takes. Plain numbers are for \
                   dimensionless values only."
)]
pub(crate) struct RawFile {
    /// `[assembly]`: the name (it names the report folder) and a description.
    #[schemars(with = "RawHeader")]
    pub assembly: Spanned<RawHeader>,
    /// `[study]`: Monte Carlo settings (defaults: 100000 samples, seed 1, confidence 0.95).
    #[schemars(with = "Option<RawStudy>")]
    pub study: Option<Spanned<RawStudy>>,
    /// `[[part]]`: parts and tools, each with features in assembly coordinates at nominal.
    #[schemars(with = "Option<Vec<RawPart>>")]
    pub part: Option<Vec<Spanned<RawPart>>>,
    /// `[[move]]`: the assembly sequence; each move places a part or drills a feature.
    #[serde(rename = "move")]
    #[schemars(with = "Option<Vec<RawMove>>")]
    pub moves: Option<Vec<Spanned<RawMove>>>,
    /// `[[variation]]`: variation sources that are not tolerances (e.g. jig twist).
    #[schemars(with = "Option<Vec<RawVariation>>")]
    pub variation: Option<Vec<Spanned<RawVariation>>>,
    /// `[[measure]]`: the characteristics evaluated per sample, with optional limits.
    #[schemars(with = "Option<Vec<RawMeasure>>")]
    pub measure: Option<Vec<Spanned<RawMeasure>>>,
    /// `[[stack]]`: one-dimensional dimension chains: contributors summed with their signs,
    /// each a dimension with its tolerance or a measure of the 3-D assembly.
    #[schemars(with = "Option<Vec<RawStack>>")]
    pub stack: Option<Vec<Spanned<RawStack>>>,
    /// `[[correlation]]`: inputs that vary together, a pair with `rho` or a group with
    /// `matrix` (Gaussian copula).
    #[schemars(with = "Option<Vec<RawCorrelation>>")]
    pub correlation: Option<Vec<Spanned<RawCorrelation>>>,
    /// `[[pretension]]`: roller pretension (paper section 4) of a roller in its track.
    #[schemars(with = "Option<Vec<RawPretension>>")]
    pub pretension: Option<Vec<Spanned<RawPretension>>>,
    /// `[mechanism]`: the panel on its rollers (1 to 8) and actuators (1 to 4): the force solver.
    #[schemars(with = "Option<RawMechanism>")]
    pub mechanism: Option<Spanned<RawMechanism>>,
    /// `[sweep]`: the design-procedure sweep (paper Fig. 6); needs `[mechanism]`.
    #[schemars(with = "Option<RawSweep>")]
    pub sweep: Option<Spanned<RawSweep>>,
}

/// A list of names with their spans.
pub(crate) type SNames = Spanned<Vec<Spanned<String>>>;

/// A plain-number vector (a direction).
pub(crate) type SDir = Spanned<Vec<f64>>;

/// `[study]`.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawStudy {
    /// Monte Carlo sample count, at least 1 (default 100000; `--samples` overrides it).
    #[schemars(with = "Option<i64>", range(min = 1))]
    pub samples: Option<Spanned<i64>>,
    /// Random seed, a non-negative integer (default 1; `--seed` overrides it).
    #[schemars(with = "Option<i64>", range(min = 0))]
    pub seed: Option<Spanned<i64>>,
    /// Confidence level of the intervals, in (0.5, 1) (default 0.95).
    #[schemars(with = "Option<f64>", extend("exclusiveMinimum" = 0.5, "exclusiveMaximum" = 1.0))]
    pub confidence: Option<Spanned<f64>>,
    /// Target jam probability for the verdict, in (0, 1), e.g. 1e-5 (default: none).
    #[schemars(with = "Option<f64>", extend("exclusiveMinimum" = 0.0, "exclusiveMaximum" = 1.0))]
    pub jam_target: Option<Spanned<f64>>,
    /// Smallest acceptable Cpk of every measure and stack with limits, for `flapstack
    /// allocate`, > 0 (default 1.33; a measure's or stack's own `cpk_target` overrides it).
    #[schemars(with = "Option<f64>", extend("exclusiveMinimum" = 0.0))]
    pub cpk_target: Option<Spanned<f64>>,
    /// The same assembly without tooling (path relative to this file), for
    /// `flapstack trade --vary tooling=on,off`.
    #[schemars(with = "Option<String>")]
    pub without_tooling: Option<Spanned<String>>,
}

/// `[[part]]`.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawPart {
    /// Part name, unique, without `.` (features are referred to as `part.feature`).
    #[schemars(with = "String")]
    pub name: Spanned<String>,
    /// True for a tool (e.g. a false flap): placed, used to locate or drill, then removed
    /// (default false).
    pub tool: Option<bool>,
    /// Datum reference frame: 2 or 3 feature names of this part, in order A, B[, C].
    #[schemars(with = "Option<Vec<String>>", length(min = 2, max = 3))]
    pub datums: Option<SNames>,
    /// `[[part.feature]]`: the part's features.
    #[schemars(with = "Option<Vec<RawFeature>>")]
    pub feature: Option<Vec<Spanned<RawFeature>>>,
    /// `[[part.tolerance]]`: tolerances on the part's features.
    #[schemars(with = "Option<Vec<RawTolerance>>")]
    pub tolerance: Option<Vec<Spanned<RawTolerance>>>,
}

/// `[[part.feature]]`.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawFeature {
    /// Feature name, unique within the part.
    #[schemars(with = "String")]
    pub name: Spanned<String>,
    /// Feature kind. Needs: plane `normal`; hole, pin, roller `axis` and `diameter`; slot
    /// `axis`, `direction` and `width`; track `normal`, `direction` and `width`; point nothing
    /// more (optional `normal`).
    #[schemars(with = "s::FeatureKind")]
    pub kind: Spanned<String>,
    /// Nominal position in assembly coordinates: a point (length).
    #[schemars(with = "s::Point")]
    pub origin: SValue,
    /// Outward normal of a plane or track (a direction).
    #[schemars(with = "Option<s::Direction>")]
    pub normal: Option<SDir>,
    /// Axis of a hole, pin, slot or roller (a direction).
    #[schemars(with = "Option<s::Direction>")]
    pub axis: Option<SDir>,
    /// Along the slot length, or along a track with deployment positive (a direction
    /// perpendicular to the normal or axis).
    #[schemars(with = "Option<s::Direction>")]
    pub direction: Option<SDir>,
    /// Diameter of a hole, pin or roller (length, positive).
    #[schemars(with = "Option<s::Length>")]
    pub diameter: Option<SValue>,
    /// Width of a slot or track (length, positive).
    #[schemars(with = "Option<s::Length>")]
    pub width: Option<SValue>,
}

/// `[[part.tolerance]]`.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawTolerance {
    /// The toleranced feature of this part (its name without the part).
    #[schemars(with = "String")]
    pub feature: Spanned<String>,
    /// Tolerance kind: size (+/-) of a feature of size, position (diametral zone) of an axis
    /// or point, profile of a plane, track or point, orientation (zone over `length`) of a
    /// plane or axis, flatness of a plane.
    #[schemars(with = "s::ToleranceKind")]
    pub kind: Spanned<String>,
    /// Tolerance value (length, positive): the +/- of a symmetric size, the total zone
    /// width of position, profile, orientation and flatness (or `plus` and `minus` for a size
    /// or profile; `angle` for an orientation).
    #[schemars(with = "Option<s::Length>")]
    pub value: Option<SValue>,
    /// Upper deviation of an asymmetric size or profile tolerance (length; with `minus`): the
    /// zone is nominal - minus .. nominal + plus, plus + minus > 0; a profile's deviation is
    /// along the outward normal. Either may pass the nominal (a zone wholly to one side).
    #[schemars(with = "Option<s::Length>")]
    pub plus: Option<SValue>,
    /// Lower deviation of an asymmetric size or profile tolerance, as a magnitude (length;
    /// with `plus`).
    #[schemars(with = "Option<s::Length>")]
    pub minus: Option<SValue>,
    /// Orientation: the tilt allowed as +/- an angle (e.g. "0.25 deg"), instead of `value`
    /// over `length`.
    #[schemars(with = "Option<s::Angle>")]
    pub angle: Option<SValue>,
    /// Extent over which an orientation zone applies (length, positive): tilt = value /
    /// length.
    #[schemars(with = "Option<s::Length>")]
    pub length: Option<SValue>,
    /// Material condition of a position tolerance (default rfs); mmc and lmc give the bonus
    /// from the feature's sampled size.
    #[schemars(with = "Option<s::MaterialCondition>")]
    pub modifier: Option<Spanned<String>>,
    /// Datum letters of the part's datums the tolerance refers to, joined by `|`, e.g. "A"
    /// or "A|B|C".
    #[schemars(with = "Option<String>")]
    pub datums: Option<Spanned<String>>,
    /// Distribution of the deviation within the zone (default normal).
    #[schemars(with = "Option<s::Distribution>")]
    pub dist: Option<Spanned<String>>,
    /// How many sigmas the half zone is for a normal or truncated normal (0.5 to 10, default 3).
    #[schemars(with = "Option<f64>", extend("exclusiveMinimum" = 0.0))]
    pub sigma_level: Option<Spanned<f64>>,
    /// Mean shift of the deviation (length; default 0).
    #[schemars(with = "Option<s::Length>")]
    pub mean_shift: Option<SValue>,
    /// Lognormal: the standard deviation of the log (default 0.5); Weibull: the shape k
    /// (default 2). Dimensionless, > 0.
    #[schemars(with = "Option<f64>", extend("exclusiveMinimum" = 0.0))]
    pub shape: Option<Spanned<f64>>,
    /// Beta: the first shape parameter alpha over the zone (default 2), > 0.
    #[schemars(with = "Option<f64>", extend("exclusiveMinimum" = 0.0))]
    pub alpha: Option<Spanned<f64>>,
    /// Beta: the second shape parameter beta over the zone (default 2), > 0.
    #[schemars(with = "Option<f64>", extend("exclusiveMinimum" = 0.0))]
    pub beta: Option<Spanned<f64>>,
    /// Measured data instead of an assumed distribution: a CSV column or a QIF results file of
    /// deviations from nominal, or the SPC summary (mean, sigma, n); a position or orientation
    /// tolerance takes CSV `columns`, one per input; the zone stays the drawing's, for worst
    /// case and limits.
    #[schemars(with = "Option<RawData>")]
    pub data: Option<Spanned<RawData>>,
    /// The range and cost of this value for `flapstack allocate` (default: not allocated, it
    /// stays as written).
    #[schemars(with = "Option<RawAllocate>")]
    pub allocate: Option<Spanned<RawAllocate>>,
}

/// `[[move]]`.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawMove {
    /// Move kind: fixed (`part`), locate (`part` onto `onto` by its datums), best_fit
    /// (`part` by `pairs`), drill (`feature` passed `through` a tool feature), release (the
    /// assembly-state deformation `variation` is taken away: the deformed part returns to its
    /// free shape, every feature on it moves with it, and the parts placed on it follow).
    #[schemars(with = "s::MoveKind")]
    pub kind: Spanned<String>,
    /// The part placed (fixed, locate, best_fit).
    #[schemars(with = "Option<String>")]
    pub part: Option<Spanned<String>>,
    /// Locate: the part's datum features A, B[, C] (names within the part; default the
    /// part's `datums`).
    #[schemars(with = "Option<Vec<String>>")]
    pub datums: Option<SNames>,
    /// Locate: one target `part.feature` per datum, on parts already placed.
    #[schemars(with = "Option<Vec<String>>", length(min = 2, max = 3))]
    pub onto: Option<SNames>,
    /// Locate: fastener diameter through a hole-on-hole mate (length).
    #[schemars(with = "Option<s::Length>")]
    pub fastener: Option<SValue>,
    /// Locate: the targets' part is still in its jig, so its drawn position is used
    /// (default false).
    pub jig: Option<bool>,
    /// Best fit: at least 2 pairs [my feature, "part.feature"] of points to fit (points on one
    /// line, or two, leave the rotation about their line at nominal).
    #[schemars(with = "Option<Vec<s::NamePair>>", length(min = 2))]
    pub pairs: Option<Spanned<Vec<SNames>>>,
    /// Drill: the feature made through the tool, `part.feature`.
    #[schemars(with = "Option<String>")]
    pub feature: Option<Spanned<String>>,
    /// Drill: the tool feature it is passed from, `tool.feature`.
    #[schemars(with = "Option<String>")]
    pub through: Option<Spanned<String>>,
    /// Drill: position zone of the drilling process (length, positive; default none).
    #[schemars(with = "Option<s::Length>")]
    pub position: Option<SValue>,
    /// Release: the `[[variation]]` (a twist with `state = "assembly"`) taken away.
    #[schemars(with = "Option<String>")]
    pub variation: Option<Spanned<String>>,
}

/// `[[variation]]`.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawVariation {
    /// Variation name, unique (measures of kind variation refer to it).
    #[schemars(with = "String")]
    pub name: Spanned<String>,
    /// twist: a rotation of `part` about `axis` through `origin`, proportional to the
    /// distance along the axis (needs `part`, `origin`, `axis`); scalar: a number with
    /// `unit`.
    #[schemars(with = "s::VariationKind")]
    pub kind: Spanned<String>,
    /// Twist: the twisted part.
    #[schemars(with = "Option<String>")]
    pub part: Option<Spanned<String>>,
    /// Twist: a point on the twist axis (a point, length).
    #[schemars(with = "Option<s::Point>")]
    pub origin: Option<SValue>,
    /// Twist: the spanwise twist axis (a direction).
    #[schemars(with = "Option<s::Direction>")]
    pub axis: Option<SDir>,
    /// Nominal value (twist: angle per length, e.g. "0 deg/m"; scalar: in its `unit`,
    /// a plain number when it has none; default 0).
    #[schemars(with = "Option<s::AnyQuantity>")]
    pub nominal: Option<SValue>,
    /// Scalar: the unit, which sets the dimension, e.g. "deg", "mm", "kN", "kN/m" (default
    /// dimensionless).
    #[schemars(with = "Option<String>")]
    pub unit: Option<Spanned<String>>,
    /// Half-width of the variation, >= 0 (twist: angle per length, e.g. "0.01 deg/m";
    /// scalar: in its unit, a plain number when it has none).
    #[schemars(with = "s::AnyQuantity")]
    pub value: SValue,
    /// Distribution within +/- value (default normal).
    #[schemars(with = "Option<s::Distribution>")]
    pub dist: Option<Spanned<String>>,
    /// How many sigmas the half-width is for a normal (0.5 to 10, default 3).
    #[schemars(with = "Option<f64>", extend("exclusiveMinimum" = 0.0))]
    pub sigma_level: Option<Spanned<f64>>,
    /// Mean shift, in the dimension of `value` (default 0).
    #[schemars(with = "Option<s::AnyQuantity>")]
    pub mean_shift: Option<SValue>,
    /// Lognormal: the standard deviation of the log (default 0.5); Weibull: the shape k
    /// (default 2). Dimensionless, > 0.
    #[schemars(with = "Option<f64>", extend("exclusiveMinimum" = 0.0))]
    pub shape: Option<Spanned<f64>>,
    /// Beta: the first shape parameter alpha over the zone (default 2), > 0.
    #[schemars(with = "Option<f64>", extend("exclusiveMinimum" = 0.0))]
    pub alpha: Option<Spanned<f64>>,
    /// Beta: the second shape parameter beta over the zone (default 2), > 0.
    #[schemars(with = "Option<f64>", extend("exclusiveMinimum" = 0.0))]
    pub beta: Option<Spanned<f64>>,
    /// Measured data instead of an assumed distribution: a CSV column or a QIF results file of
    /// deviations from nominal, or the SPC summary (mean, sigma, n); the zone stays the
    /// drawing's, for worst case and limits.
    #[schemars(with = "Option<RawData>")]
    pub data: Option<Spanned<RawData>>,
    /// Twist: `service` (default: the part stays deformed, e.g. a load case) or `assembly`
    /// (the part is deformed only while it is assembled, e.g. a wing twisted by its jacks,
    /// and a `release` move takes the deformation away; its `nominal` is then a systematic
    /// value that no tightening of tolerances removes).
    #[schemars(with = "Option<s::VariationState>")]
    pub state: Option<Spanned<String>>,
    /// Twist in the assembly state: `follow` (default: the part's features were made before
    /// it was deformed and move with it) or `from_datums` (the features other than the part's
    /// datums are made while it is deformed, located from its datum reference frame, as a
    /// machine or a jig referencing those datums would; so they do not follow the deformation
    /// where they sit, and the release moves them off their drawn positions).
    #[schemars(with = "Option<s::TwistFeatures>")]
    pub features: Option<Spanned<String>>,
    /// The range and cost of this value for `flapstack allocate` (default: not allocated, it
    /// stays as written).
    #[schemars(with = "Option<RawAllocate>")]
    pub allocate: Option<Spanned<RawAllocate>>,
}

/// `[[measure]]`.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawMeasure {
    /// Measure name, unique.
    #[schemars(with = "String")]
    pub name: Spanned<String>,
    /// Measure kind: distance (`from`, `to`, `direction`), angle (`from`, `to`, `about`),
    /// clearance (`outer`, `inner`), gap (`outer`, `inner`, `direction`), track_angle
    /// (`track`, `normal`), track_misalignment (`tracks`, `which`, `stroke`, `output`),
    /// variation (`variation`).
    #[schemars(with = "s::MeasureKind")]
    pub kind: Spanned<String>,
    /// Distance, angle: the first feature, `part.feature`.
    #[schemars(with = "Option<String>")]
    pub from: Option<Spanned<String>>,
    /// Distance, angle: the second feature, `part.feature`.
    #[schemars(with = "Option<String>")]
    pub to: Option<Spanned<String>>,
    /// Distance, gap: the direction measured along (a direction).
    #[schemars(with = "Option<s::Direction>")]
    pub direction: Option<SDir>,
    /// Angle: the axis the angle is measured about (a direction).
    #[schemars(with = "Option<s::Direction>")]
    pub about: Option<SDir>,
    /// Clearance, gap: the outer (internal) feature, e.g. a hole or track, `part.feature`.
    #[schemars(with = "Option<String>")]
    pub outer: Option<Spanned<String>>,
    /// Clearance, gap: the inner feature, e.g. a pin or roller, `part.feature`.
    #[schemars(with = "Option<String>")]
    pub inner: Option<Spanned<String>>,
    /// Track misalignment: the track features (3 or more) in roller order.
    #[schemars(with = "Option<Vec<String>>", length(min = 3))]
    pub tracks: Option<SNames>,
    /// Track misalignment: the position in `tracks` (1..N) of the track measured against the
    /// others (the plane through three others, the best-fit plane of more, or the line of two
    /// others or of others on one line).
    #[schemars(with = "Option<i64>", range(min = 1))]
    pub which: Option<Spanned<i64>>,
    /// Track misalignment: the stroke at which the offset is evaluated (length, positive).
    #[schemars(with = "Option<s::Length>")]
    pub stroke: Option<SValue>,
    /// Track misalignment: report the angle (default) or the offset at full stroke.
    #[schemars(with = "Option<s::MisalignmentOutput>")]
    pub output: Option<Spanned<String>>,
    /// Track angle: the track feature, `part.feature`.
    #[schemars(with = "Option<String>")]
    pub track: Option<Spanned<String>>,
    /// Track angle: the reference normal (a direction).
    #[schemars(with = "Option<s::Direction>")]
    pub normal: Option<SDir>,
    /// Variation: the name of the `[[variation]]` reported.
    #[schemars(with = "Option<String>")]
    pub variation: Option<Spanned<String>>,
    /// Lower specification limit, in the measure's dimension: length for distance,
    /// clearance, gap and offset; angle for angle, track_angle and misalignment angle; the
    /// variation's dimension (a plain number when dimensionless).
    #[schemars(with = "Option<s::AnyQuantity>")]
    pub lsl: Option<SValue>,
    /// Upper specification limit, in the measure's dimension (as `lsl`); LSL < USL.
    #[schemars(with = "Option<s::AnyQuantity>")]
    pub usl: Option<SValue>,
    /// Display unit of the measure in reports, of its dimension (default mm, deg or deg/m).
    #[schemars(with = "Option<String>")]
    pub unit: Option<Spanned<String>>,
    /// Smallest acceptable Cpk for `flapstack allocate`, > 0 (default: `[study] cpk_target`).
    #[schemars(with = "Option<f64>", extend("exclusiveMinimum" = 0.0))]
    pub cpk_target: Option<Spanned<f64>>,
}

/// `[[stack]]`: a dimension chain, result = sum of sign x contributor.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawStack {
    /// Stack name, unique among measures and stacks (it is reported as a measure).
    #[schemars(with = "String")]
    pub name: Spanned<String>,
    /// Unit of the chain's nominals, tolerances and limits, a length or an angle, e.g. "mm",
    /// "in", "deg" (default mm); values may also be written with their own units.
    #[schemars(with = "Option<String>")]
    pub unit: Option<Spanned<String>>,
    /// Lower specification limit of the result (in `unit`, or a quantity with a unit).
    #[schemars(with = "Option<s::AnyQuantity>")]
    pub lsl: Option<SValue>,
    /// Upper specification limit of the result (as `lsl`); LSL < USL.
    #[schemars(with = "Option<s::AnyQuantity>")]
    pub usl: Option<SValue>,
    /// The contributors, in chain order (at least one).
    #[schemars(with = "Vec<RawContributor>", length(min = 1))]
    pub contributors: Spanned<Vec<Spanned<RawContributor>>>,
    /// Smallest acceptable Cpk for `flapstack allocate`, > 0 (default: `[study] cpk_target`).
    #[schemars(with = "Option<f64>", extend("exclusiveMinimum" = 0.0))]
    pub cpk_target: Option<Spanned<f64>>,
}

/// One contributor of a `[[stack]]`: a dimension (`nominal` with `tol`, `plus`/`minus` or
/// `sigma`) or a `measure` of the assembly.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawContributor {
    /// Contributor name, unique within the stack (default: the measure's name).
    #[schemars(with = "Option<String>")]
    pub name: Option<Spanned<String>>,
    /// A `[[measure]]` (or earlier `[[stack]]`) of this file used as the contributor, instead
    /// of a nominal and tolerance.
    #[schemars(with = "Option<String>")]
    pub measure: Option<Spanned<String>>,
    /// Nominal dimension (in the stack's unit, or a quantity with a unit).
    #[schemars(with = "Option<s::AnyQuantity>")]
    pub nominal: Option<SValue>,
    /// Symmetric tolerance +/- tol (>= 0).
    #[schemars(with = "Option<s::AnyQuantity>")]
    pub tol: Option<SValue>,
    /// Upper deviation of an asymmetric tolerance (signed: +0.15, or -0.02 for a zone wholly
    /// below nominal; with `minus`).
    #[schemars(with = "Option<s::AnyQuantity>")]
    pub plus: Option<SValue>,
    /// Lower deviation of an asymmetric tolerance, as a magnitude (0.10 for -0.10; with `plus`).
    #[schemars(with = "Option<s::AnyQuantity>")]
    pub minus: Option<SValue>,
    /// Standard deviation of a normal contributor (instead of a tolerance).
    #[schemars(with = "Option<s::AnyQuantity>")]
    pub sigma: Option<SValue>,
    /// Distribution within the tolerance zone (default normal).
    #[schemars(with = "Option<s::Distribution>")]
    pub dist: Option<Spanned<String>>,
    /// How many sigmas the half zone is for a normal or truncated normal (0.5 to 10, default 3).
    #[schemars(with = "Option<f64>", extend("exclusiveMinimum" = 0.0))]
    pub sigma_level: Option<Spanned<f64>>,
    /// Sign in the chain: +1 (adds to the result, default) or -1 (subtracts).
    #[schemars(with = "Option<i64>")]
    pub sign: Option<Spanned<i64>>,
    /// Lognormal: the standard deviation of the log (default 0.5); Weibull: the shape k
    /// (default 2). Dimensionless, > 0.
    #[schemars(with = "Option<f64>", extend("exclusiveMinimum" = 0.0))]
    pub shape: Option<Spanned<f64>>,
    /// Beta: the first shape parameter alpha over the zone (default 2), > 0.
    #[schemars(with = "Option<f64>", extend("exclusiveMinimum" = 0.0))]
    pub alpha: Option<Spanned<f64>>,
    /// Beta: the second shape parameter beta over the zone (default 2), > 0.
    #[schemars(with = "Option<f64>", extend("exclusiveMinimum" = 0.0))]
    pub beta: Option<Spanned<f64>>,
    /// Measured data instead of an assumed distribution: a CSV column or a QIF results file of
    /// deviations from nominal, or the SPC summary (mean, sigma, n); the zone stays the
    /// drawing's, for worst case and limits.
    #[schemars(with = "Option<RawData>")]
    pub data: Option<Spanned<RawData>>,
    /// The range and cost of this value for `flapstack allocate` (default: not allocated, it
    /// stays as written).
    #[schemars(with = "Option<RawAllocate>")]
    pub allocate: Option<Spanned<RawAllocate>>,
}

/// `data`: measured values of a tolerance, variation or contributor, as deviations from
/// nominal: `csv` with `column` (`columns`, one per input, for a position or orientation
/// tolerance), `qif` with `characteristic`, or the SPC summary `mean`, `sigma` and `n`.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawData {
    /// CSV file of measured values (relative to this file), a header row of column names.
    #[schemars(with = "Option<String>")]
    pub csv: Option<Spanned<String>>,
    /// The CSV column of this input's values (blank cells are no measurement).
    #[schemars(with = "Option<String>")]
    pub column: Option<Spanned<String>>,
    /// A position or orientation tolerance: one CSV column per input of the tolerance, in its
    /// order (position x, y, and z for a point; orientation rx, ry), one row per measured part
    /// (a row gives every column or none); resampled, whole rows are drawn.
    #[schemars(with = "Option<Vec<String>>", length(min = 2, max = 3))]
    pub columns: Option<SNames>,
    /// QIF 3.0 file (relative to this file): the characteristic actuals of its
    /// `MeasurementResults`, one value per measured part.
    #[schemars(with = "Option<String>")]
    pub qif: Option<Spanned<String>>,
    /// The QIF characteristic whose actual deviations are read, by its item or definition
    /// `Name`.
    #[schemars(with = "Option<String>")]
    pub characteristic: Option<Spanned<String>>,
    /// Unit of the values, of the input's dimension (default: the unit the tolerance value,
    /// variation value or stack is written in).
    #[schemars(with = "Option<String>")]
    pub unit: Option<Spanned<String>>,
    /// How the values are used (default empirical: resampled); normal, lognormal, weibull:
    /// that family fitted; best: the family with the smallest Anderson-Darling statistic.
    #[schemars(with = "Option<s::Fit>")]
    pub fit: Option<Spanned<String>>,
    /// Lognormal and Weibull fits: the lower bound the family starts at (in `unit`; default
    /// the zone's lower limit).
    #[schemars(with = "Option<s::AnyQuantity>")]
    pub threshold: Option<SValue>,
    /// SPC summary: the process mean deviation (in `unit`, or a quantity with a unit).
    #[schemars(with = "Option<s::AnyQuantity>")]
    pub mean: Option<SValue>,
    /// SPC summary: the process standard deviation (as `mean`), > 0.
    #[schemars(with = "Option<s::AnyQuantity>")]
    pub sigma: Option<SValue>,
    /// SPC summary: the sample size the mean and sigma come from, at least 2.
    #[schemars(with = "Option<i64>", range(min = 2))]
    pub n: Option<Spanned<i64>>,
}

/// `[[correlation]]`: inputs that vary together (a Gaussian copula: each keeps its own
/// distribution).
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawCorrelation {
    /// The inputs by name: a variation's name, `STACK.CONTRIBUTOR` for a stack contributor,
    /// `part.feature size` (`profile`, `flatness seat`, `position x`, ...) for a tolerance.
    #[schemars(with = "Vec<String>", length(min = 2))]
    pub inputs: SNames,
    /// The correlation of a pair (two inputs), in (-1, 1).
    #[schemars(with = "Option<f64>", extend("exclusiveMinimum" = -1.0, "exclusiveMaximum" = 1.0))]
    pub rho: Option<Spanned<f64>>,
    /// The correlation matrix of the group, one row per input: symmetric, unit diagonal,
    /// positive definite.
    #[schemars(with = "Option<Vec<Vec<f64>>>")]
    pub matrix: Option<SRows>,
}

/// `allocate = { min, max, cost }` of a tolerance, variation or stack contributor: the range
/// `flapstack allocate` may choose its value from and what the value costs. The value is the
/// tolerance as written: the +/- of a size (its half zone when given as `plus`/`minus`), the
/// zone width of a position, profile or flatness, the tilt angle of an orientation, a
/// variation's half-width, a contributor's `tol` (its half zone with `plus`/`minus`) or `sigma`.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawAllocate {
    /// Smallest value allowed (a quantity of the tolerance's dimension, e.g. "0.02 mm"; a
    /// plain number is in the tolerance's report unit: mm, deg, the variation's or the stack's
    /// unit); > 0.
    #[schemars(with = "s::AnyQuantity")]
    pub min: SValue,
    /// Largest value allowed (as `min`); >= min.
    #[schemars(with = "s::AnyQuantity")]
    pub max: SValue,
    /// The cost model of the value t, with t in the tolerance's report unit (mm, deg, the
    /// variation's or the stack's unit).
    #[schemars(with = "RawCost")]
    pub cost: Spanned<RawCost>,
}

/// `cost = { model = ..., ... }`: the cost of a tolerance value t (in its report unit).
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawCost {
    /// `reciprocal` (a + b / t), `reciprocal_square` (a + b / t^2), `exponential`
    /// (a + b exp(-c t)) or `table` (piecewise linear through `points`).
    #[schemars(with = "s::CostModel")]
    pub model: Spanned<String>,
    /// Fixed cost a (default 0).
    #[schemars(with = "Option<f64>")]
    pub a: Option<Spanned<f64>>,
    /// Coefficient b, >= 0 (required but for `table`).
    #[schemars(with = "Option<f64>", range(min = 0.0))]
    pub b: Option<Spanned<f64>>,
    /// Exponential: the rate c per unit of t, > 0.
    #[schemars(with = "Option<f64>", extend("exclusiveMinimum" = 0.0))]
    pub c: Option<Spanned<f64>>,
    /// Table: [t, cost] pairs with t increasing, covering `min`..`max` (at least two).
    #[schemars(with = "Option<Vec<Vec<f64>>>")]
    pub points: Option<SRows>,
}

/// `[[pretension]]`: the paper's roller pretension of one roller in its track.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawPretension {
    /// Pretension name; it prefixes the four measures it adds: `NAME.assembling_diameter`
    /// (slot width - 2 |misfit|), `NAME.interference` (the fit: roller diameter minus that;
    /// positive an interference, negative a clearance), `NAME.misfit` (track centre minus roller centre
    /// along `normal`) and `NAME.clearance` (slot width minus roller diameter).
    #[schemars(with = "String")]
    pub name: Spanned<String>,
    /// The roller feature, `part.feature`.
    #[schemars(with = "String")]
    pub roller: Spanned<String>,
    /// The track feature it runs in, `part.feature`.
    #[schemars(with = "String")]
    pub track: Spanned<String>,
    /// The track normal the pretension is measured along (a direction).
    #[schemars(with = "s::Direction")]
    pub normal: SDir,
    /// Lower limit of the design clearance, slot width minus roller diameter as drawn (length;
    /// the limit of the `NAME.clearance` measure; default none).
    #[schemars(with = "Option<s::Length>")]
    pub clearance_lsl: Option<SValue>,
    /// Upper limit of the design clearance (length; default none).
    #[schemars(with = "Option<s::Length>")]
    pub clearance_usl: Option<SValue>,
}

/// `[assembly]`: name and description.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawHeader {
    /// Assembly name: letters, digits, `_` and `-` (it names the report folder).
    #[schemars(with = "String", length(min = 1))]
    pub name: Spanned<String>,
    /// Free-text description.
    pub description: Option<String>,
}

/// `[mechanism]`.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawMechanism {
    /// The panel stiffness matrix: a CSV file or inline DOF names and rows.
    #[schemars(with = "RawStiffness")]
    pub stiffness: Spanned<RawStiffness>,
    /// The roller along-track DOF names, one per roller (1 to 8 rollers; default v1..v4, the
    /// paper's Table 1). The roller order of every per-roller list follows this one.
    #[schemars(with = "Option<Vec<String>>", length(min = 1, max = 8))]
    pub roller_along: Option<Spanned<Vec<Spanned<String>>>>,
    /// The roller normal DOF names, in the same roller order (default w1..w4).
    #[schemars(with = "Option<Vec<String>>", length(min = 1, max = 8))]
    pub roller_normal: Option<Spanned<Vec<Spanned<String>>>>,
    /// The track each roller runs in, one entry per roller in roller order, tracks numbered
    /// 1, 2, ... (default: every roller in a track of its own). A track is the unit of the
    /// track inputs: its misalignment (in `misalign`, `[mechanism.inputs]`, the in-flight
    /// load case and the sweep) turns every roller in it and its offset moves them all, e.g.
    /// `[1, 1, 2, 2]` for two carriages of two rollers each.
    #[schemars(with = "Option<Vec<i64>>", length(min = 1, max = 8))]
    pub tracks: Option<Spanned<Vec<Spanned<i64>>>>,
    /// The actuator DOF names, 1 to 4 actuators (default v7, v8). Matrix DOFs named in none
    /// of the three lists are free (hinge fittings, extra attachment points) and condensed out.
    #[schemars(with = "Option<Vec<String>>", length(min = 1, max = 4))]
    pub actuators: Option<Spanned<Vec<Spanned<String>>>>,
    /// Actuator stroke (length, positive).
    #[schemars(with = "s::Length")]
    pub stroke: SValue,
    /// Stroke steps of the force history, retracted and full stroke included (2..100000).
    #[schemars(with = "i64", range(min = 2, max = 100_000))]
    pub steps: Spanned<i64>,
    /// Flap deflection at full stroke (angle; default 0).
    #[schemars(with = "Option<s::Angle>")]
    pub deflection_at_full_stroke: Option<SValue>,
    /// Total aerodynamic load at full deployment (force; default 0).
    #[schemars(with = "Option<s::Force>")]
    pub aero_load: Option<SValue>,
    /// Share of the aerodynamic load taken at each roller: dimensionless numbers >= 0, one per
    /// roller, normalised to sum to 1 (default: equal shares).
    #[schemars(with = "Option<Vec<f64>>")]
    pub aero_weights: Option<Spanned<Vec<Spanned<f64>>>>,
    /// Track shape: `{ shape = "straight" }` (default) or `{ shape = "arc", radius = "1.2 m" }`
    /// (circular-arc tracks about one common spanwise axis, e.g. a slat; the stroke is then
    /// the arc length at the rollers).
    #[schemars(with = "Option<RawTrack>")]
    pub track: Option<Spanned<RawTrack>>,
    /// Roller-track contact law (default rigid).
    #[schemars(with = "Option<RawContact>")]
    pub contact: Option<Spanned<RawContact>>,
    /// Roller clearance in its track (length; negative is an interference): one for all
    /// rollers or one value per roller (default 0).
    #[schemars(with = "Option<s::PerRollerLength>")]
    pub clearance: Option<SValue>,
    /// Rolling friction coefficient (dimensionless number; default 0).
    #[schemars(with = "Option<s::Dimensionless>")]
    pub friction: Option<SValue>,
    /// Scale factor on the stiffness matrix (dimensionless number, positive; default 1).
    #[schemars(with = "Option<s::Dimensionless>")]
    pub stiffness_scale: Option<SValue>,
    /// Actuator force limit (force, positive): one for all actuators or one per actuator in
    /// the order of `actuators`. An actuator whose force exceeds its own limit stalls, and the
    /// flap jams.
    #[schemars(with = "s::PerActuatorForce")]
    pub actuator_limit: SValue,
    /// Each actuator's rigging offset (length): its position at retracted against the common
    /// stroke, one for all actuators or one per actuator in the order of `actuators`
    /// (default 0). Redundant actuators rigged apart fight each other through the panel.
    #[schemars(with = "Option<s::PerActuatorLength>")]
    pub actuator_offset: Option<SValue>,
    /// Nominal track misalignment (angle): one for all rollers, one per roller or one per
    /// track (default 0).
    #[schemars(with = "Option<s::PerRollerAngle>")]
    pub misalign: Option<SValue>,
    /// Nominal track normal offset (length): one for all rollers, one per roller or one per
    /// track (default 0).
    #[schemars(with = "Option<s::PerRollerLength>")]
    pub offset: Option<SValue>,
    /// `[mechanism.inputs]`: measures that feed the force solver per sample.
    #[schemars(with = "Option<RawCoupling>")]
    pub inputs: Option<Spanned<RawCoupling>>,
}

/// `[mechanism.track]`.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawTrack {
    /// `straight` or `arc`.
    #[schemars(with = "s::TrackShape")]
    pub shape: Spanned<String>,
    /// Arc radius (length, positive; with `shape = "arc"`).
    #[schemars(with = "Option<s::Length>")]
    pub radius: Option<SValue>,
}

/// The valid track shapes.
pub(crate) const TRACK_SHAPES: &[&str] = &["straight", "arc"];

/// `[mechanism.inputs]`: which measures feed the force solver, one per roller in roller order.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawCoupling {
    /// Angle measures giving the track misalignments, one per roller.
    #[schemars(with = "Option<Vec<String>>", length(min = 1, max = 8))]
    pub misalign: Option<SNames>,
    /// Length measures giving the track normal offsets, one per roller.
    #[schemars(with = "Option<Vec<String>>", length(min = 1, max = 8))]
    pub offset: Option<SNames>,
    /// Length measures giving the roller clearances, one per roller.
    #[schemars(with = "Option<Vec<String>>", length(min = 1, max = 8))]
    pub clearance: Option<SNames>,
    /// `[[pretension]]` names, one per roller: each roller's offset (the pretension's misfit)
    /// and clearance (slot width minus roller diameter) come from it, so what the force solver
    /// takes as a roller's clearance or preload is the sampled fit the pretension is computed
    /// from. Instead of `offset` and `clearance`.
    #[schemars(with = "Option<Vec<String>>", length(min = 1, max = 8))]
    pub fit: Option<SNames>,
    /// A dimensionless measure (positive at nominal) scaling the stiffness matrix.
    #[schemars(with = "Option<String>")]
    pub stiffness_scale: Option<Spanned<String>>,
    /// An angle measure: the in-flight misalignment load case added to one track.
    #[schemars(with = "Option<String>")]
    pub flight_misalign: Option<Spanned<String>>,
    /// Length measures giving each actuator's rigging offset (its position at retracted
    /// against the common stroke; deviation from drawn), one per actuator, in the order of
    /// `actuators`: actuators rigged apart fight each other through the panel.
    #[schemars(with = "Option<Vec<String>>", length(min = 1, max = 4))]
    pub actuator_offset: Option<SNames>,
    /// A force measure giving the total aerodynamic load at full deployment of each sample
    /// (absolute; it scales the mechanism's `aero_load`, which must then be positive).
    #[schemars(with = "Option<String>")]
    pub aero_load: Option<Spanned<String>>,
    /// A dimensionless measure giving the rolling friction coefficient of each sample
    /// (absolute, in [0, 1)).
    #[schemars(with = "Option<String>")]
    pub friction: Option<Spanned<String>>,
    /// The roller (1-based, in roller order) whose track takes `flight_misalign` (default 1):
    /// the in-flight misalignment turns that roller's whole track (every roller in it).
    #[schemars(with = "Option<i64>", range(min = 1, max = 8))]
    pub flight_roller: Option<Spanned<i64>>,
}

/// `[mechanism.stiffness]`: a CSV file, a Nastran DMIG file and matrix name, or inline DOF
/// names and rows (exactly one of them).
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawStiffness {
    /// Unit of the matrix entries, a stiffness (force per length), e.g. "kN/m".
    #[schemars(with = "String")]
    pub unit: Spanned<String>,
    /// CSV file of the matrix with a header row of DOF names, relative to the assembly file.
    #[schemars(with = "Option<String>")]
    pub csv: Option<Spanned<String>>,
    /// Nastran DMIG file (a punch file, small, large or free field), relative to the assembly
    /// file; DOFs are named `GRID:COMPONENT` (with `matrix`).
    #[schemars(with = "Option<String>")]
    pub dmig: Option<Spanned<String>>,
    /// Name of the DMIG matrix in the `dmig` file, e.g. "KAAX" (required with `dmig`).
    #[schemars(with = "Option<String>")]
    pub matrix: Option<Spanned<String>>,
    /// Inline matrix: the DOF names, one per row and column (with `rows`).
    #[schemars(with = "Option<Vec<String>>")]
    pub dofs: Option<Spanned<Vec<Spanned<String>>>>,
    /// Inline matrix: the symmetric rows, plain numbers in `unit` (with `dofs`).
    #[schemars(with = "Option<Vec<Vec<f64>>>")]
    pub rows: Option<SRows>,
}

/// `[mechanism.contact]`.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawContact {
    /// Contact law: rigid, linear (needs `stiffness`) or hertz (power law, needs
    /// `coefficient`).
    #[schemars(with = "s::ContactModel")]
    pub model: Spanned<String>,
    /// Linear contact stiffness (force per length, e.g. "200000 kN/m").
    #[schemars(with = "Option<s::Stiffness>")]
    pub stiffness: Option<SValue>,
    /// Hertz coefficient k in F = k d^n (force per length^n, e.g. "1e9 N/m^1.5").
    #[schemars(with = "Option<String>")]
    pub coefficient: Option<SValue>,
    /// Hertz exponent n (default 1.5).
    #[schemars(with = "Option<f64>")]
    pub exponent: Option<Spanned<f64>>,
}

/// `[sweep]`: the design-procedure sweep (paper Fig. 6).
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawSweep {
    /// The misaligned roller, 1-based in roller order (for the paper's panel: 1 left-front,
    /// 2 right-front, 3 right-aft, 4 left-aft).
    #[schemars(with = "Option<i64>", range(min = 1, max = 8))]
    pub roller: Option<Spanned<i64>>,
    /// Largest misalignment swept (angle).
    #[schemars(with = "Option<s::Angle>")]
    pub misalign_max: Option<SValue>,
    /// [low, high] stiffness scale factors swept (dimensionless numbers).
    #[schemars(with = "Option<Vec<f64>>", length(min = 2, max = 2))]
    pub stiffness_range: Option<Spanned<Vec<Spanned<f64>>>>,
    /// Grid points per axis (2..1001).
    #[schemars(with = "Option<i64>", range(min = 2, max = 1001))]
    pub grid: Option<Spanned<i64>>,
    /// Actuator force limits drawn as feasibility boundaries (one or more positive forces).
    #[schemars(with = "Option<Vec<s::Force>>", length(min = 1))]
    pub limits: Option<Spanned<Vec<SValue>>>,
}
