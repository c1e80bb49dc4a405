//! Trade studies (issue 4, the paper's design alternatives of section 6): the coupled study of
//! `flapstack run` re-run over a grid of design parameters (nominal clearance, actuator force
//! limit, panel stiffness, a tolerance's value, every spread at once by a tolerance scale, the
//! in-flight load case on or off, tooling on or off), to read off which design keeps the jam
//! probability below its target; every point also carries its largest roller pretension.
//!
//! Common random numbers: every grid point runs the same [`Study`] with the same seed, so the
//! same per-batch streams and the same draws of every input. A parameter never changes the
//! number or order of draws: clearance, stiffness and the load case act on the coupling after
//! the draws, the limit only on the jam verdict, and a tolerance (or the tolerance scale) keeps
//! each distribution's shape and sigma level and only rescales it about its mean (each shape
//! maps its draws linearly through the half-width, and the truncated normal's rejection test
//! does not depend on it). So differences
//! between grid points are differences of the design, not of sampling noise. Tooling off is
//! another file: its random numbers agree only as far as its input list agrees (see
//! [`TradeResult::notes`]).
//!
//! Pure: no printing, no files. `cli/trade.rs` parses and prints, `report/trade.rs` renders.

use std::borrow::Cow;

use super::Coupling;
use super::rare::{self, RareMethod, RareSettings};
use super::result::Timing;
use super::run::{Study, StudyError};
use crate::assembly::model::{Effect, SourceKind, ToleranceKind, Variation};
use crate::assembly::{Assembly, Dist};
use crate::montecarlo::{self, EventSummary, NoObserver, Partial, Shard};
use crate::rare::EstimateStatus;
use crate::units::{Dim, UnitError, parse_quantity, unit_factor};

pub mod shard;

/// Largest number of grid points of one trade (a guard against a mistyped STEPS).
pub const MAX_POINTS: usize = 10_000;

/// Default number of grid values of a `LO..HI` range (inclusive of both ends).
pub const DEFAULT_STEPS: usize = 5;

/// The names of the built-in parameters, for messages.
const BUILT_IN: [&str; 6] = [
    "clearance",
    "limit",
    "stiffness",
    "tooling",
    "tolerance_scale",
    "flight",
];

/// Why a trade study cannot be set up or run.
#[derive(Debug, thiserror::Error)]
pub enum TradeError {
    /// A `--vary` argument that is not `NAME=...`.
    #[error(
        "--vary `{0}`: write NAME=LO..HI[:STEPS] (e.g. clearance=0.10mm..0.27mm:5) or NAME=V1,V2,... (e.g. tooling=on,off)"
    )]
    Syntax(String),
    /// No parameter to vary.
    #[error("give at least one --vary NAME=LO..HI[:STEPS]")]
    NoAxes,
    /// A parameter name that does not exist.
    #[error("unknown trade parameter `{name}`{hint}; valid: {valid}")]
    UnknownParam {
        /// The name as given.
        name: String,
        /// ` (did you mean `x`?)` or empty.
        hint: String,
        /// The valid names.
        valid: String,
    },
    /// A parameter given twice.
    #[error("--vary {0} is given twice; vary each parameter once")]
    Duplicate(String),
    /// A range or value list that cannot make a grid.
    #[error("--vary {name}: {reason}")]
    Invalid {
        /// The parameter.
        name: String,
        /// What is wrong and what would be valid.
        reason: String,
    },
    /// A value with a wrong or unknown unit.
    #[error("--vary {name}: {error} ({name} is {expected})")]
    Unit {
        /// The parameter.
        name: String,
        /// The unit error (names the text).
        error: Box<UnitError>,
        /// What the parameter expects, e.g. `a length: m, mm, um, cm, in`.
        expected: String,
    },
    /// `tooling` varied on a file that names no no-tooling variant.
    #[error(
        "--vary tooling: the file names no no-tooling variant; add `without_tooling = \"FILE.toml\"` to its [study] section"
    )]
    NoToolingVariant,
    /// `flight` varied on a file without an in-flight load case.
    #[error(
        "--vary flight: the file has no in-flight load case to switch off; name its angle measure with `flight_misalign = \"MEASURE\"` in [mechanism.inputs]"
    )]
    NoFlightCase,
    /// A tolerance missing from the no-tooling variant.
    #[error("--vary {name}: the no-tooling variant has no tolerance or variation `{source_name}`")]
    NotInVariant {
        /// The parameter.
        name: String,
        /// The tolerance's source name.
        source_name: String,
    },
    /// The grid is too large.
    #[error("the grid has {0} points; at most {MAX_POINTS} are allowed (fewer STEPS)")]
    TooLarge(usize),
    /// The run produced no jam statistics (the model is not coupled).
    #[error("the study has no coupled mechanism, so no jam probability to trade")]
    NoJam,
    /// The study failed.
    #[error(transparent)]
    Study(#[from] StudyError),
    /// The rare-event estimate failed.
    #[error("rare-event estimate: {0}")]
    Rare(#[from] crate::rare::RareError),
}

/// A `--vary` argument as written: the name and its range or list, units still as text.
#[derive(Debug, Clone, PartialEq)]
pub struct AxisSpec {
    /// `clearance`, `limit`, `stiffness`, `tooling`, `tolerance_scale`, `flight` or `tol:NAME`.
    pub name: String,
    /// The values.
    pub values: ValueSpec,
}

/// The values of a `--vary` argument, as text.
#[derive(Debug, Clone, PartialEq)]
pub enum ValueSpec {
    /// `LO..HI[:STEPS]`: STEPS equally spaced values including both ends.
    Range {
        /// Lower end, e.g. `0.10mm`.
        lo: String,
        /// Upper end, e.g. `0.27mm`.
        hi: String,
        /// Number of values (default [`DEFAULT_STEPS`]).
        steps: Option<usize>,
    },
    /// `V1,V2,...` (a single value is a list of one).
    List(Vec<String>),
}

impl AxisSpec {
    /// Parse `NAME=LO..HI[:STEPS]` or `NAME=V1,V2,...`.
    pub fn parse(text: &str) -> Result<AxisSpec, TradeError> {
        let (name, rest) = text
            .split_once('=')
            .ok_or_else(|| TradeError::Syntax(text.to_string()))?;
        let name = name.trim();
        let rest = rest.trim();
        if name.is_empty() || rest.is_empty() {
            return Err(TradeError::Syntax(text.to_string()));
        }
        let values = if let Some((lo, hi)) = rest.split_once("..") {
            let (hi, steps) = match hi.rsplit_once(':') {
                Some((h, s)) => {
                    let n: usize = s.trim().parse().map_err(|_| TradeError::Invalid {
                        name: name.to_string(),
                        reason: format!("STEPS `{s}` is not a whole number (e.g. `:5`)"),
                    })?;
                    (h, Some(n))
                }
                None => (hi, None),
            };
            ValueSpec::Range {
                lo: lo.trim().to_string(),
                hi: hi.trim().to_string(),
                steps,
            }
        } else {
            ValueSpec::List(rest.split(',').map(|v| v.trim().to_string()).collect())
        };
        Ok(AxisSpec {
            name: name.to_string(),
            values,
        })
    }
}

/// What a trade parameter changes.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Param {
    /// Nominal roller/track clearance, m: a shift added to every sampled (mapped) clearance so
    /// that the nominal equals the value (as if the slots were machined wider); unmapped
    /// rollers take the value as their clearance.
    Clearance,
    /// Actuator force limit per actuator, N.
    Limit,
    /// Nominal panel stiffness scale: every sampled scale is multiplied by value / nominal
    /// (a different modulus of elasticity); unmapped, the scale is the value.
    Stiffness,
    /// The value of a tolerance or variation source (see [`TolKind`] for its meaning); its
    /// distribution is rescaled about its mean, same shape and sigma level.
    Tolerance {
        /// The source name of its inputs (`wing.sup1_face profile`, `variation flight_torsion`).
        source: String,
        /// How the value maps to the inputs' half-width.
        tol: TolKind,
    },
    /// Tooling on (1) or off (0, the file's `without_tooling` variant).
    Tooling,
    /// Every tolerance and variation spread multiplied by the value about its mean
    /// ([`Assembly::scale_spreads`]); systematic values (nominals, mean shifts, a variation's
    /// nominal) and mating floats unchanged.
    ToleranceScale,
    /// The mechanism's in-flight load case on (1) or off (0: `CouplingMap::flight` dropped, the
    /// assembled state alone).
    Flight,
}

impl Param {
    /// Whether the parameter takes named settings (on, off) rather than numbers on a scale.
    pub fn is_categorical(&self) -> bool {
        matches!(self, Param::Tooling | Param::Flight)
    }
}

/// How a tolerance's value (as the trade takes it) maps to its inputs' half-width h.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TolKind {
    /// Size tolerance +/- value (h = value); an asymmetric one keeps its mean.
    Size,
    /// A zone width (position diameter, profile, flatness, drilling position): h = value / 2.
    Zone,
    /// Orientation, taken as the allowed tilt angle (file value / length): h = value.
    Tilt,
    /// A variation source's half-width: h = value.
    Variation,
}

impl TolKind {
    /// How a trade varies an input of this kind of source; `None` for what is not a tolerance
    /// (a mating float). Every tolerance kind has its entry here.
    fn of_source(kind: SourceKind) -> Option<TolKind> {
        match kind {
            SourceKind::Tolerance(k) => Some(match k {
                ToleranceKind::Size => TolKind::Size,
                ToleranceKind::Position | ToleranceKind::Profile | ToleranceKind::Flatness => {
                    TolKind::Zone
                }
                ToleranceKind::Orientation => TolKind::Tilt,
            }),
            SourceKind::Drill => Some(TolKind::Zone),
            SourceKind::Variation => Some(TolKind::Variation),
            SourceKind::Float => None,
        }
    }

    /// The inputs' half-width for a trade value.
    pub fn half_width(self, value: f64) -> f64 {
        match self {
            TolKind::Zone => 0.5 * value,
            _ => value,
        }
    }

    /// The trade value of an input's half-width (inverse of [`TolKind::half_width`]).
    pub fn value_of(self, half_width: f64) -> f64 {
        match self {
            TolKind::Zone => 2.0 * half_width,
            _ => half_width,
        }
    }
}

/// A tolerance or variation source that a trade can vary.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TolSource {
    /// The name to write after `tol:` (`wing.sup1_face.profile`, `flight_torsion`,
    /// `drill.wing.sup1_pin1`).
    pub key: String,
    /// The source name of its inputs.
    pub source: String,
    /// How its value maps to the half-width.
    pub kind: TolKind,
    /// Its value in the file, SI.
    pub file_value: f64,
    /// Display unit.
    pub unit: String,
    /// Dimension of the value.
    #[serde(skip)]
    pub dim: Dim,
}

/// Every tolerance and variation source of an assembly that `tol:NAME` can vary, in input
/// order (mating floats are not tolerances and are left out).
pub fn tolerance_sources(asm: &Assembly) -> Vec<TolSource> {
    let mut out: Vec<TolSource> = Vec::new();
    for input in &asm.inputs {
        if matches!(input.effect, Effect::Float { .. })
            || out.iter().any(|t| t.source == input.source)
        {
            continue;
        }
        let Some(kind) = TolKind::of_source(input.kind) else {
            continue;
        };
        let (key, dim, unit) = match kind {
            TolKind::Variation => match input.effect {
                Effect::Variation { variation } => match asm.variations.get(variation) {
                    Some(Variation::Scalar {
                        name, dim, unit, ..
                    }) => (name.clone(), *dim, unit.clone()),
                    Some(Variation::Twist { name, .. }) => {
                        (name.clone(), Dim::ANGLE_PER_LENGTH, "deg/m".to_string())
                    }
                    None => continue,
                },
                _ => continue,
            },
            TolKind::Tilt => (
                input.source.replace(' ', "."),
                Dim::ANGLE,
                "deg".to_string(),
            ),
            _ if input.kind == SourceKind::Drill => {
                let feature = input.source["drill ".len()..]
                    .split(" through ")
                    .next()
                    .unwrap_or_default();
                (format!("drill.{feature}"), Dim::LENGTH, "mm".to_string())
            }
            _ => (
                input.source.replace(' ', "."),
                Dim::LENGTH,
                "mm".to_string(),
            ),
        };
        out.push(TolSource {
            key,
            source: input.source.clone(),
            kind,
            file_value: kind.value_of(input.dist.half_width()),
            unit,
            dim,
        });
    }
    out
}

/// One assembly and its coupled mechanism (the file, or its no-tooling variant).
#[derive(Debug, Clone, Copy)]
pub struct Variant<'a> {
    /// Assembly name (the report folder).
    pub name: &'a str,
    /// File fingerprint.
    pub fingerprint: &'a str,
    /// Tolerance model.
    pub assembly: &'a Assembly,
    /// Coupled mechanism.
    pub coupling: &'a Coupling,
}

/// One varied parameter with its grid values.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TradeAxis {
    /// The name as given: `clearance`, `limit`, `stiffness`, `tooling`, `tolerance_scale`,
    /// `flight` or `tol:NAME`.
    pub name: String,
    /// What it changes.
    pub param: Param,
    /// Display unit (`mm`, `kN`, `deg`, empty for a pure number or tooling).
    pub unit: String,
    /// Factor from SI to the display unit.
    pub unit_factor: f64,
    /// The file's value, SI (none for tooling).
    pub file_value: Option<f64>,
    /// Grid values, SI, ascending (tooling and flight: 1 = on, 0 = off, in the order given).
    pub values: Vec<f64>,
    /// The values for display, e.g. `0.15 mm`, `on`.
    pub labels: Vec<String>,
}

/// Max actuator force statistics of one grid point.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ForceStats {
    /// Mean of the max |actuator force| over the stroke, N.
    pub mean_n: f64,
    /// Its standard deviation, N.
    pub sigma_n: f64,
    /// Its 99.865 % quantile, N.
    pub q99865_n: f64,
    /// Its largest sample, N.
    pub max_n: f64,
    /// Degenerate samples (no force computed).
    pub non_finite: u64,
}

/// Mean and sigma of one measure at one grid point.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MeasureStat {
    /// Measure name.
    pub name: String,
    /// Display unit.
    pub unit: String,
    /// Factor from SI to the display unit.
    pub unit_factor: f64,
    /// Mean, SI.
    pub mean: f64,
    /// Standard deviation, SI.
    pub sigma: f64,
}

/// The result of one grid point.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TradePoint {
    /// Index of the value on each axis.
    pub index: Vec<usize>,
    /// The value on each axis, SI.
    pub values: Vec<f64>,
    /// The values for display.
    pub labels: Vec<String>,
    /// Actuator force limit of the point, N.
    pub limit_n: f64,
    /// Jam count, probability and its Clopper-Pearson interval.
    pub jam: EventSummary,
    /// Max actuator force.
    pub max_force: ForceStats,
    /// Every measure's mean and sigma.
    pub measures: Vec<MeasureStat>,
    /// The pretension of the roller with the largest one at this point (none without a
    /// `[[pretension]]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pretension: Option<PointPretension>,
    /// The rare-event estimate of the jam at this point, when the trade asked for one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rare: Option<TradeRare>,
}

/// The largest roller pretension of a grid point (paper section 4; see
/// [`super::result::PretensionResult`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PointPretension {
    /// The roller's pretension name.
    pub roller: String,
    /// Pretension = roller minimum diameter - the diameter that always assembles, m (> 0: an
    /// interference the assembly carries as a preload).
    pub pretension_m: f64,
    /// P(interference) of that roller with its Clopper-Pearson interval (value, low, high).
    pub interference_probability: (f64, f64, f64),
}

/// A grid point's rare-event estimate of the jam (the jam targets that matter are below what
/// plain Monte Carlo reaches).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TradeRare {
    /// Method.
    pub method: RareMethod,
    /// Estimated P(jam).
    pub probability: f64,
    /// Its CoV.
    pub cov: Option<f64>,
    /// Lower end of the interval.
    pub ci_low: f64,
    /// Upper end of the interval.
    pub ci_high: f64,
    /// How the estimate ended (`not_converged` when a cross-check disagrees).
    pub status: EstimateStatus,
    /// Model evaluations.
    pub evaluations: u64,
    /// Design points found.
    pub design_points: usize,
}

impl TradePoint {
    /// P(jam) with its interval: the rare-event estimate when there is one, else the Monte
    /// Carlo count's (value, lower, upper).
    pub fn jam_probability(&self) -> Option<(f64, f64, f64)> {
        match &self.rare {
            Some(r) => Some((r.probability, r.ci_low, r.ci_high)),
            None => self
                .jam
                .probability
                .as_ref()
                .map(|e| (e.value, e.lower, e.upper)),
        }
    }
}

/// Where, along the first axis, a criterion holds (indices into the first axis' values).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Threshold {
    /// At no grid value.
    Nowhere,
    /// At every grid value.
    Everywhere,
    /// From this index to the last (the criterion is met above a crossing).
    From {
        /// First index where it holds.
        index: usize,
    },
    /// From the first index up to this one (met below a crossing).
    UpTo {
        /// Last index where it holds.
        index: usize,
    },
    /// At these indices, not one contiguous end of the axis.
    Scattered {
        /// The indices.
        indices: Vec<usize>,
    },
}

impl Threshold {
    /// Whether the criterion holds at index `i` of an axis of `n` values.
    pub fn holds_at(&self, i: usize, n: usize) -> bool {
        match self {
            Threshold::Nowhere => false,
            Threshold::Everywhere => i < n,
            Threshold::From { index } => i >= *index && i < n,
            Threshold::UpTo { index } => i <= *index,
            Threshold::Scattered { indices } => indices.contains(&i),
        }
    }

    fn of(holds: &[bool]) -> Threshold {
        let idx: Vec<usize> = (0..holds.len()).filter(|&i| holds[i]).collect();
        let n = holds.len();
        match (idx.first(), idx.last()) {
            (None, _) | (_, None) => Threshold::Nowhere,
            _ if idx.len() == n => Threshold::Everywhere,
            (Some(&a), Some(&z)) if z == n - 1 && z - a + 1 == idx.len() => {
                Threshold::From { index: a }
            }
            (Some(&0), Some(&z)) if z + 1 == idx.len() => Threshold::UpTo { index: z },
            _ => Threshold::Scattered { indices: idx },
        }
    }
}

/// Where the jam probability meets the target along the first axis, for one combination of
/// the other axes' values.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Crossing {
    /// The other axes' values, e.g. `["tooling=on"]` (empty with one axis).
    pub fixed: Vec<String>,
    /// The grid points of this curve, in first-axis order.
    pub points: Vec<usize>,
    /// Where P(jam) < target.
    pub below: Threshold,
    /// Where the upper bound of its interval < target.
    pub upper_below: Threshold,
}

/// A whole trade study.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TradeResult {
    /// flapstack version.
    pub tool_version: String,
    /// Assembly name.
    pub assembly: String,
    /// Fingerprint of the assembly file.
    pub file_fingerprint: String,
    /// Seed of every grid point.
    pub seed: u64,
    /// Samples per grid point.
    pub samples: u64,
    /// Confidence level of the intervals.
    pub confidence: f64,
    /// The file's jam target, if any.
    pub jam_target: Option<f64>,
    /// The varied parameters; grid points run with the first axis fastest.
    pub axes: Vec<TradeAxis>,
    /// One result per grid point.
    pub points: Vec<TradePoint>,
    /// Where the target is met along the first axis, one per combination of the others (empty
    /// without a target).
    pub crossings: Vec<Crossing>,
    /// What the numbers mean: common random numbers, parameter definitions.
    pub notes: Vec<String>,
    /// Timing (set by the caller; differs between runs).
    pub timing: Option<Timing>,
}

/// Progress of a trade, point by point (no-op defaults).
pub trait TradeObserver {
    /// Grid point `index` of `total` is starting.
    fn point_started(&self, _index: usize, _total: usize) {}
    /// Grid point `index` of `total` is done.
    fn point_done(&self, _index: usize, _total: usize, _point: &TradePoint) {}
}

/// An observer that ignores every report.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoTradeObserver;

impl TradeObserver for NoTradeObserver {}

/// A validated trade study: the model (and its no-tooling variant) and the axes.
#[derive(Debug, Clone)]
pub struct Trade<'a> {
    with: Variant<'a>,
    without: Option<Variant<'a>>,
    axes: Vec<TradeAxis>,
    rare: Option<RareMethod>,
}

/// Format a display value: 6 significant digits, trailing zeros trimmed.
fn label(si: f64, factor: f64, unit: &str) -> String {
    let v = crate::plot::format_sig(si * factor, 6);
    if unit.is_empty() {
        v
    } else {
        format!("{v} {unit}")
    }
}

/// Split a value into its number and unit text: `0.27mm` -> `("0.27", "mm")`.
fn unit_suffix(text: &str) -> &str {
    text.trim_start_matches(|c: char| c.is_ascii_digit() || "+-.eE ".contains(c))
}

impl<'a> Trade<'a> {
    /// Validate the axes against the model. `without` is the no-tooling variant (needed only
    /// to vary `tooling`).
    pub fn new(
        with: Variant<'a>,
        without: Option<Variant<'a>>,
        specs: &[AxisSpec],
    ) -> Result<Trade<'a>, TradeError> {
        if specs.is_empty() {
            return Err(TradeError::NoAxes);
        }
        let tols = tolerance_sources(with.assembly);
        let mut axes: Vec<TradeAxis> = Vec::new();
        for spec in specs {
            let axis = Self::axis(&with, without.as_ref(), &tols, spec)?;
            if axes.iter().any(|a| a.param == axis.param) {
                return Err(TradeError::Duplicate(spec.name.clone()));
            }
            axes.push(axis);
        }
        let total = axes
            .iter()
            .try_fold(1usize, |n, a| n.checked_mul(a.values.len()))
            .unwrap_or(usize::MAX);
        if total > MAX_POINTS {
            return Err(TradeError::TooLarge(total));
        }
        Ok(Trade {
            with,
            without,
            axes,
            rare: None,
        })
    }

    /// Also estimate P(jam) at every grid point with a rare-event method (same seed at
    /// every point); crossings of the jam target then use that estimate.
    pub fn with_rare(mut self, method: Option<RareMethod>) -> Self {
        self.rare = method;
        self
    }

    fn axis(
        with: &Variant<'a>,
        without: Option<&Variant<'a>>,
        tols: &[TolSource],
        spec: &AxisSpec,
    ) -> Result<TradeAxis, TradeError> {
        let name = spec.name.as_str();
        let invalid = |reason: String| TradeError::Invalid {
            name: name.to_string(),
            reason,
        };
        let asm = with.assembly;
        let c = with.coupling;
        let (param, dim, unit, file_value) = match name {
            "clearance" => {
                let v: Vec<f64> = (0..c.rollers())
                    .map(|i| match c.map.clearance[i] {
                        Some(k) => asm.measures[k].nominal,
                        None => c.base.clearance_m[i],
                    })
                    .collect();
                let mean = v.iter().sum::<f64>() / v.len() as f64;
                (Param::Clearance, Dim::LENGTH, "mm".to_string(), Some(mean))
            }
            "limit" => (
                Param::Limit,
                Dim::FORCE,
                "kN".to_string(),
                Some(c.limit_n()),
            ),
            "stiffness" => {
                let nominal = match c.map.stiffness_scale {
                    Some(k) => asm.measures[k].nominal,
                    None => c.base.stiffness_scale,
                };
                (Param::Stiffness, Dim::NONE, String::new(), Some(nominal))
            }
            "tooling" | "flight" => {
                let param = if name == "tooling" {
                    if without.is_none() {
                        return Err(TradeError::NoToolingVariant);
                    }
                    Param::Tooling
                } else {
                    if c.map.flight.is_none() {
                        return Err(TradeError::NoFlightCase);
                    }
                    Param::Flight
                };
                let ValueSpec::List(list) = &spec.values else {
                    return Err(invalid(format!(
                        "{name} takes a list of on and off, e.g. {name}=on,off"
                    )));
                };
                let mut values = Vec::new();
                for v in list {
                    let x = match v.as_str() {
                        "on" => 1.0,
                        "off" => 0.0,
                        other => {
                            return Err(invalid(format!(
                                "`{other}` is not a {name} value; valid: on, off"
                            )));
                        }
                    };
                    if values.contains(&x) {
                        return Err(invalid(format!("`{v}` is given twice")));
                    }
                    values.push(x);
                }
                let labels = values
                    .iter()
                    .map(|&x| if x == 1.0 { "on" } else { "off" }.to_string())
                    .collect();
                return Ok(TradeAxis {
                    name: name.to_string(),
                    param,
                    unit: String::new(),
                    unit_factor: 1.0,
                    file_value: None,
                    values,
                    labels,
                });
            }
            "tolerance_scale" => (Param::ToleranceScale, Dim::NONE, String::new(), Some(1.0)),
            _ => {
                let key = name.strip_prefix("tol:").ok_or_else(|| {
                    let hint = crate::diagnostic::nearest(name, BUILT_IN)
                        .map(|s| format!(" (did you mean `{s}`?)"))
                        .unwrap_or_default();
                    TradeError::UnknownParam {
                        name: name.to_string(),
                        hint,
                        valid: "clearance (length), limit (force), stiffness (number), \
                                tooling (on,off), tolerance_scale (number > 0), flight (on,off), \
                                tol:NAME (a tolerance or variation source)"
                            .to_string(),
                    }
                })?;
                let t = tols
                    .iter()
                    .find(|t| t.key == key || t.source == key)
                    .ok_or_else(|| {
                        let hint =
                            crate::diagnostic::nearest(key, tols.iter().map(|t| t.key.as_str()))
                                .map(|s| format!(" (did you mean `tol:{s}`?)"))
                                .unwrap_or_default();
                        TradeError::UnknownParam {
                            name: name.to_string(),
                            hint,
                            valid: format!(
                                "tol:NAME with NAME one of {}",
                                tols.iter()
                                    .map(|t| t.key.as_str())
                                    .collect::<Vec<_>>()
                                    .join(", ")
                            ),
                        }
                    })?;
                if let Some(w) = without
                    && !w.assembly.inputs.iter().any(|i| i.source == t.source)
                {
                    return Err(TradeError::NotInVariant {
                        name: name.to_string(),
                        source_name: t.source.clone(),
                    });
                }
                (
                    Param::Tolerance {
                        source: t.source.clone(),
                        tol: t.kind,
                    },
                    t.dim,
                    t.unit.clone(),
                    Some(t.file_value),
                )
            }
        };
        // Display unit and factor (SI to display); a unit the parser does not know (a
        // variation's own spelling) falls back to SI.
        let (unit, factor) = match unit_factor(&unit, dim) {
            _ if unit.is_empty() => (unit, 1.0),
            Ok(si_per_unit) => (unit, 1.0 / si_per_unit),
            Err(_) => (dim.si_unit(), 1.0),
        };
        let parse = |text: &str| -> Result<f64, TradeError> {
            parse_quantity(text, dim).map_err(|error| TradeError::Unit {
                name: name.to_string(),
                error: Box::new(error),
                expected: dim.describe(),
            })
        };
        let mut values = match &spec.values {
            ValueSpec::Range { lo, hi, steps } => {
                // `0.10..0.27mm`: the lower end borrows the upper end's unit.
                let lo_text = if unit_suffix(lo).is_empty() && !unit_suffix(hi).is_empty() {
                    format!("{lo}{}", unit_suffix(hi))
                } else {
                    lo.clone()
                };
                let (a, b) = (parse(&lo_text)?, parse(hi)?);
                if a > b {
                    return Err(invalid(format!(
                        "LO `{lo}` is above HI `{hi}`; write LO..HI with LO <= HI"
                    )));
                }
                let n = steps.unwrap_or(DEFAULT_STEPS);
                if a == b {
                    if n != 1 && steps.is_some() {
                        return Err(invalid(format!(
                            "LO = HI gives one value, not {n}; drop :{n} or widen the range"
                        )));
                    }
                    vec![a]
                } else {
                    if n < 2 {
                        return Err(invalid(format!(
                            "STEPS must be at least 2 for a range (it includes LO and HI), got {n}"
                        )));
                    }
                    (0..n)
                        .map(|i| {
                            if i + 1 == n {
                                b
                            } else {
                                a + (b - a) * i as f64 / (n - 1) as f64
                            }
                        })
                        .collect()
                }
            }
            ValueSpec::List(list) => {
                let mut v = list
                    .iter()
                    .map(|t| parse(t))
                    .collect::<Result<Vec<f64>, _>>()?;
                v.sort_by(f64::total_cmp);
                v.dedup();
                v
            }
        };
        for &v in &values {
            let bad = match &param {
                Param::Limit if v <= 0.0 => Some("the actuator force limit must be positive"),
                Param::Stiffness if v <= 0.0 => Some("the stiffness scale must be positive"),
                Param::ToleranceScale if !(v > 0.0 && v.is_finite()) => Some(
                    "the tolerance scale must be a finite number > 0 (1: the file's tolerances)",
                ),
                Param::Stiffness if file_value.is_some_and(|n| n <= 0.0) => {
                    Some("the file's nominal stiffness scale is not positive")
                }
                Param::Tolerance { .. } if v < 0.0 => Some("a tolerance value must be >= 0"),
                Param::Tolerance { source, .. }
                    if v == 0.0
                        && asm.inputs.iter().any(|i| {
                            &i.source == source && matches!(i.effect, Effect::PositionBonus { .. })
                        }) =>
                {
                    Some("a position zone with a material-condition bonus must be > 0")
                }
                _ => None,
            };
            if let Some(reason) = bad {
                return Err(invalid(format!(
                    "{reason}, got {}",
                    label(v, factor, &unit)
                )));
            }
        }
        values.shrink_to_fit();
        let labels = values.iter().map(|&v| label(v, factor, &unit)).collect();
        Ok(TradeAxis {
            name: name.to_string(),
            param,
            unit,
            unit_factor: factor,
            file_value,
            values,
            labels,
        })
    }

    /// The axes, first axis fastest in the grid.
    pub fn axes(&self) -> &[TradeAxis] {
        &self.axes
    }

    /// Number of grid points.
    pub fn len(&self) -> usize {
        self.axes.iter().map(|a| a.values.len()).product()
    }

    /// Whether the grid is empty (never, for a validated trade).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The value index on each axis of grid point `point` (first axis fastest).
    pub fn grid_index(&self, point: usize) -> Vec<usize> {
        let mut rest = point;
        self.axes
            .iter()
            .map(|a| {
                let n = a.values.len();
                let i = rest % n;
                rest /= n;
                i
            })
            .collect()
    }

    /// The model of grid point `point`: the variant, its assembly with any tolerance rescaled
    /// and then every spread scaled by the tolerance scale, and its coupling with clearance,
    /// stiffness, limit and the in-flight load case applied.
    pub fn model_at(&self, point: usize) -> Result<(Cow<'a, Assembly>, Coupling), TradeError> {
        let idx = self.grid_index(point);
        let mut variant = self.with;
        for (a, &i) in self.axes.iter().zip(&idx) {
            if a.param == Param::Tooling && a.values[i] == 0.0 {
                variant = self.without.ok_or(TradeError::NoToolingVariant)?;
            }
        }
        let mut scale = None;
        let mut asm: Cow<'a, Assembly> = Cow::Borrowed(variant.assembly);
        let mut c = variant.coupling.clone();
        for (a, &i) in self.axes.iter().zip(&idx) {
            let v = a.values[i];
            match &a.param {
                Param::Clearance => {
                    for r in 0..c.rollers() {
                        match c.map.clearance[r] {
                            Some(k) => c.clearance_shift_m[r] = v - asm.measures[k].nominal,
                            None => c.base.clearance_m[r] = v,
                        }
                    }
                }
                Param::Limit => c.limits = c.limits.scaled_to(v),
                Param::Stiffness => match c.map.stiffness_scale {
                    Some(k) => c.stiffness_factor = v / asm.measures[k].nominal,
                    None => c.base.stiffness_scale = v,
                },
                Param::Tolerance { source, tol } => {
                    let h = tol.half_width(v);
                    let m = asm.to_mut();
                    for input in m.inputs.iter_mut().filter(|i| &i.source == source) {
                        input.dist = with_half_width(&input.dist, h).map_err(|reason| {
                            TradeError::Invalid {
                                name: a.name.clone(),
                                reason,
                            }
                        })?;
                    }
                    // A position zone with a bonus, an MMC size, a roller's minimum diameter
                    // follow the new value.
                    m.sync_tolerance_limits();
                }
                Param::Flight => {
                    if v == 0.0 {
                        c.map.flight = None;
                    }
                }
                Param::ToleranceScale => scale = Some((a, v)),
                Param::Tooling => {}
            }
        }
        // The scale multiplies the point's spreads, whatever tol:NAME set them to.
        if let Some((a, k)) = scale.filter(|&(_, k)| k != 1.0) {
            asm.to_mut()
                .scale_spreads(k)
                .map_err(|e| TradeError::Invalid {
                    name: a.name.clone(),
                    reason: e.to_string(),
                })?;
        }
        Ok((asm, c))
    }

    /// Run grid point `point` with `samples` samples and `seed` (the same for every point).
    pub fn run_point(
        &self,
        point: usize,
        samples: u64,
        seed: u64,
        confidence: f64,
    ) -> Result<TradePoint, TradeError> {
        let partial = self.point_partial(point, samples, seed, None)?;
        self.point_of(point, &partial, confidence)
    }

    /// The Monte Carlo of grid point `point` (or one shard of it): the partial result that
    /// [`Trade::point_of`] summarizes; the shards of a point merge into exactly the unsharded
    /// partial (`montecarlo::merge`).
    pub fn point_partial(
        &self,
        point: usize,
        samples: u64,
        seed: u64,
        shard: Option<Shard>,
    ) -> Result<Partial, TradeError> {
        let (asm, c) = self.model_at(point)?;
        let study = Study::new(&asm, Some(&c))?;
        Ok(study.run(samples, seed, shard, None, &NoObserver)?)
    }

    /// The result of grid point `point` from its complete partial.
    pub fn point_of(
        &self,
        point: usize,
        partial: &Partial,
        confidence: f64,
    ) -> Result<TradePoint, TradeError> {
        let (asm, c) = self.model_at(point)?;
        let s = montecarlo::summarize(partial, confidence).map_err(StudyError::from)?;
        let m = asm.measures.len();
        let jam = s.event.clone().ok_or(TradeError::NoJam)?;
        let f = &s.outputs.get(m).ok_or(TradeError::NoJam)?.capability;
        let idx = self.grid_index(point);
        let rare = match self.rare {
            Some(method) => {
                let study = Study::new(&asm, Some(&c))?;
                let seed = partial.settings.seed;
                let event = c.jam_event(m);
                let settings = RareSettings {
                    method,
                    seed,
                    confidence,
                };
                let mut ev = rare::estimate(&study, event, settings)?;
                let (lo, hi) = crate::stats::clopper_pearson(jam.events, jam.trials, confidence);
                rare::cross_check_monte_carlo(&mut ev, jam.events, jam.trials, (lo, hi));
                let r = &ev.result;
                Some(TradeRare {
                    method,
                    probability: r.probability,
                    cov: r.cov,
                    ci_low: r.ci_low,
                    ci_high: r.ci_high,
                    status: r.status,
                    evaluations: r.evaluations,
                    design_points: ev.design_points.len(),
                })
            }
            None => None,
        };
        Ok(TradePoint {
            values: self
                .axes
                .iter()
                .zip(&idx)
                .map(|(a, &i)| a.values[i])
                .collect(),
            labels: self
                .axes
                .iter()
                .zip(&idx)
                .map(|(a, &i)| a.labels[i].clone())
                .collect(),
            index: idx,
            limit_n: c.limit_n(),
            jam,
            max_force: ForceStats {
                mean_n: f.mean,
                sigma_n: f.sigma_overall,
                q99865_n: f.q99865,
                max_n: f.max,
                non_finite: f.non_finite,
            },
            measures: asm
                .measures
                .iter()
                .zip(&s.outputs)
                .map(|(meas, o)| MeasureStat {
                    name: meas.name.clone(),
                    unit: meas.unit.clone(),
                    unit_factor: meas.unit_factor,
                    mean: o.capability.mean,
                    sigma: o.capability.sigma_overall,
                })
                .collect(),
            pretension: super::run::pretension(&asm, partial, &s, confidence)
                .into_iter()
                .max_by(|a, b| a.pretension_m.total_cmp(&b.pretension_m))
                .map(|p| PointPretension {
                    roller: p.name,
                    pretension_m: p.pretension_m,
                    interference_probability: p.interference_probability,
                }),
            rare,
        })
    }

    /// Run every grid point (the same seed for all: common random numbers) and collect the
    /// result; `confidence` is the level of the intervals.
    pub fn run(
        &self,
        samples: u64,
        seed: u64,
        confidence: f64,
        observer: &dyn TradeObserver,
    ) -> Result<TradeResult, TradeError> {
        let n = self.len();
        let mut points = Vec::with_capacity(n);
        for i in 0..n {
            observer.point_started(i, n);
            let p = self.run_point(i, samples, seed, confidence)?;
            observer.point_done(i, n, &p);
            points.push(p);
        }
        Ok(self.result(points, samples, seed, confidence))
    }

    /// The whole trade from its points in grid order (target crossings and notes added).
    pub fn result(
        &self,
        points: Vec<TradePoint>,
        samples: u64,
        seed: u64,
        confidence: f64,
    ) -> TradeResult {
        let target = self.with.assembly.study.jam_target;
        let crossings = target
            .map(|t| crossings(&self.axes, &points, t))
            .unwrap_or_default();
        TradeResult {
            tool_version: env!("CARGO_PKG_VERSION").to_string(),
            assembly: self.with.name.to_string(),
            file_fingerprint: self.with.fingerprint.to_string(),
            seed,
            samples,
            confidence,
            jam_target: target,
            axes: self.axes.clone(),
            points,
            crossings,
            notes: self.notes(),
            timing: None,
        }
    }

    /// What the numbers mean, in words.
    fn notes(&self) -> Vec<String> {
        let tooling = self.axes.iter().any(|a| a.param == Param::Tooling);
        let mut notes = vec![format!(
            "common random numbers: every grid point uses the same seed, the same per-batch \
             random streams and the same draws of every input{}",
            if tooling {
                " (within one file: see the tooling note)"
            } else {
                ""
            }
        )];
        for a in &self.axes {
            let text = match &a.param {
                Param::Clearance => "clearance: the nominal roller/track clearance (the \
                     clearance measure with every tolerance at its mean); each sampled clearance \
                     is shifted by (value - that nominal), as if the slots were machined wider \
                     (unmapped rollers take the value); this is the solver's clearance: the \
                     assembled geometry, and so each point's pretension, stays the file's"
                    .to_string(),
                Param::Limit => "limit: the actuator force limit per actuator".to_string(),
                Param::Stiffness => "stiffness: the nominal panel stiffness scale; each sampled \
                     scale is multiplied by value / nominal (a different modulus)"
                    .to_string(),
                Param::Tolerance { source, tol } => format!(
                    "{}: `{source}` rescaled about its mean (same shape and sigma level, so the \
                     same draws); the value is {}",
                    a.name,
                    match tol {
                        TolKind::Size => "the +/- size tolerance (half of plus + minus)",
                        TolKind::Zone => "the zone width as written (half-width = value / 2)",
                        TolKind::Tilt =>
                            "the allowed tilt angle of the orientation zone (value / length)",
                        TolKind::Variation => "the variation's half-width as written",
                    }
                ),
                Param::Tooling => match self.without {
                    Some(w) => tooling_note(self.with.assembly, w),
                    None => String::new(),
                },
                Param::ToleranceScale => "tolerance_scale: every tolerance and variation \
                     spread multiplied by the value about its mean (same shape and sigma level, \
                     so the same draws); systematic values (nominals, mean shifts, a \
                     variation's nominal) and mating floats unchanged; applied after any tol:NAME \
                     of the point. What remains at small values is what no tightening removes"
                    .to_string(),
                Param::Flight => "flight: on keeps the mechanism's in-flight load case (the \
                     flight_misalign measure added to its track's angle); off drops it, so the \
                     jam probability is that of the assembled state alone (same draws)"
                    .to_string(),
            };
            notes.push(text);
        }
        notes
    }
}

/// How far the random numbers of the tooling variants agree.
fn tooling_note(with: &Assembly, w: Variant) -> String {
    let a = &with.inputs;
    let b = &w.assembly.inputs;
    let shared = a
        .iter()
        .zip(b)
        .take_while(|(x, y)| x.name == y.name && x.dist == y.dist)
        .count();
    if shared == a.len() && shared == b.len() {
        format!(
            "tooling off is `{}`; its {} inputs are the same list as with tooling, so common \
             random numbers hold across tooling on and off",
            w.name,
            b.len()
        )
    } else {
        format!(
            "tooling off is `{}`: {} inputs against {} with tooling, the first {} alike; each \
             sample draws all its inputs in order from its batch's one stream, so the two files \
             share draws only for those first inputs of each batch's first sample: tooling on \
             and off are in effect independent samples (no common random numbers between them)",
            w.name,
            b.len(),
            a.len(),
            shared
        )
    }
}

/// `d` with half-width `h`, keeping shape, sigma level and mean shift.
fn with_half_width(d: &Dist, h: f64) -> Result<Dist, String> {
    d.with_half_width(h).map_err(|e| e.to_string())
}

/// Where P(jam) (and its upper bound) is below `target` along the first axis, per curve.
pub fn crossings(axes: &[TradeAxis], points: &[TradePoint], target: f64) -> Vec<Crossing> {
    let n0 = axes.first().map_or(0, |a| a.values.len());
    if n0 == 0 {
        return Vec::new();
    }
    points
        .chunks(n0)
        .enumerate()
        .map(|(c, curve)| {
            let below: Vec<bool> = curve
                .iter()
                .map(|p| p.jam_probability().is_some_and(|e| e.0 < target))
                .collect();
            let upper: Vec<bool> = curve
                .iter()
                .map(|p| p.jam_probability().is_some_and(|e| e.2 < target))
                .collect();
            let fixed = curve
                .first()
                .map(|p| {
                    axes.iter()
                        .zip(&p.labels)
                        .skip(1)
                        .map(|(a, l)| format!("{}={l}", a.name))
                        .collect()
                })
                .unwrap_or_default();
            Crossing {
                fixed,
                points: (c * n0..c * n0 + curve.len()).collect(),
                below: Threshold::of(&below),
                upper_below: Threshold::of(&upper),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::assembly::Shape;
    use crate::input::AssemblyFile;
    use rand::SeedableRng;
    use rand::rngs::ChaCha8Rng;
    use std::path::Path;

    fn path() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("assemblies/fowler_flap.toml")
    }

    fn flap() -> AssemblyFile {
        crate::input::load(&path()).expect("the shipped assembly is valid")
    }

    fn flap_text(text: String) -> AssemblyFile {
        crate::input::parse(&path(), text).expect("a valid variant")
    }

    fn variant(f: &AssemblyFile) -> Variant<'_> {
        Variant {
            name: &f.name,
            fingerprint: &f.fingerprint,
            assembly: f
                .assembly
                .as_ref()
                .expect("fowler_flap has a tolerance model"),
            coupling: f.coupling.as_ref().expect("fowler_flap is coupled"),
        }
    }

    fn specs(args: &[&str]) -> Vec<AxisSpec> {
        args.iter()
            .map(|a| AxisSpec::parse(a).expect("valid syntax"))
            .collect()
    }

    #[test]
    fn ranges_are_inclusive_and_equally_spaced() {
        let f = flap();
        let t = Trade::new(variant(&f), None, &specs(&["clearance=0.10..0.27mm:18"])).unwrap();
        let v = &t.axes()[0].values;
        // 18 values 0.10, 0.11, ..., 0.27 mm: step (0.27 - 0.10) / 17 = 0.01 mm, ends exact.
        assert_eq!(v.len(), 18);
        assert_eq!(v[0], 0.10e-3);
        assert_eq!(v[17], 0.27e-3);
        for (i, x) in v.iter().enumerate() {
            assert!(
                (x - (0.10e-3 + 0.01e-3 * i as f64)).abs() < 1e-18,
                "{i}: {x}"
            );
        }
        assert_eq!(t.axes()[0].labels[5], "0.15 mm");
        // The file's nominal clearance, the measure at the tolerances' means: slot 30.20 mm
        // minus roller 30 +0/-0.02 mm centred at 29.99 mm = 0.21 mm.
        assert!((t.axes()[0].file_value.unwrap() - 0.21e-3).abs() < 1e-15);
        // Default 5 steps; a grid of 5 x 3 runs the first axis fastest.
        let t = Trade::new(
            variant(&f),
            None,
            &specs(&["limit=4kN..6kN", "stiffness=0.8,1.2,1"]),
        )
        .unwrap();
        assert_eq!(
            t.axes()[0].values,
            vec![4000.0, 4500.0, 5000.0, 5500.0, 6000.0]
        );
        assert_eq!(t.axes()[1].values, vec![0.8, 1.0, 1.2], "lists are sorted");
        assert_eq!(t.len(), 15);
        assert_eq!(t.grid_index(0), vec![0, 0]);
        assert_eq!(t.grid_index(6), vec![1, 1]);
        assert_eq!(t.grid_index(14), vec![4, 2]);
    }

    #[test]
    fn bad_inputs_say_what_is_wrong() {
        let f = flap();
        let err = |a: &str| {
            let s =
                AxisSpec::parse(a).and_then(|s| Trade::new(variant(&f), None, &[s]).map(|_| ()));
            s.expect_err(a).to_string()
        };
        let e = err("clearence=0.1mm..0.2mm");
        assert!(
            e.contains("`clearence`") && e.contains("did you mean `clearance`"),
            "{e}"
        );
        assert!(e.contains("limit (force)") && e.contains("tol:NAME"), "{e}");
        let e = err("tol:wing.sup1_face.profil=0.3mm..0.6mm");
        assert!(
            e.contains("did you mean `tol:wing.sup1_face.profile`"),
            "{e}"
        );
        assert!(e.contains("flight_torsion"), "lists the valid names: {e}");
        let e = err("clearance=0.3mm..0.1mm");
        assert!(e.contains("LO `0.3mm` is above HI `0.1mm`"), "{e}");
        let e = err("clearance=0.1mm..0.3mm:1");
        assert!(e.contains("STEPS must be at least 2"), "{e}");
        let e = err("limit=4mm..5mm");
        assert!(e.contains("--vary limit") && e.contains("a force"), "{e}");
        let e = err("clearance=0.1..0.3");
        assert!(e.contains("a length"), "{e}");
        let e = err("tooling=on,off");
        assert!(e.contains("without_tooling"), "{e}");
        let e = err("limit=-1kN..5kN");
        assert!(e.contains("must be positive"), "{e}");
        let e = err("clearance0.1mm");
        assert!(e.contains("NAME=LO..HI"), "{e}");
        let s = specs(&["limit=4kN..5kN", "limit=6kN"]);
        let e = Trade::new(variant(&f), None, &s).unwrap_err().to_string();
        assert!(e.contains("given twice"), "{e}");
    }

    #[test]
    fn tolerance_names_and_values_follow_the_file() {
        let f = flap();
        let tols = tolerance_sources(f.assembly.as_ref().unwrap());
        let get = |k: &str| {
            tols.iter()
                .find(|t| t.key == k)
                .unwrap_or_else(|| panic!("{k}"))
        };
        // fowler_flap.toml: wing support face profile 0.6 mm (a zone), roller size +0/-0.02 mm
        // (+/-0.01 mm about its mean), flight torsion +/-2.4 deg, drilled dowel position
        // 0.02 mm, support face tilt 0.3 mm over 100 mm = 3 mrad.
        assert!((get("wing.sup1_face.profile").file_value - 0.6e-3).abs() < 1e-15);
        assert!((get("panel.roller1.size").file_value - 0.01e-3).abs() < 1e-15);
        assert!((get("flight_torsion").file_value - 2.4f64.to_radians()).abs() < 1e-15);
        assert!((get("drill.wing.sup1_pin1").file_value - 0.02e-3).abs() < 1e-15);
        let tilt = get("wing.sup1_face.orientation");
        assert_eq!(tilt.kind, TolKind::Tilt);
        assert!((tilt.file_value - 3e-3).abs() < 1e-15);
        assert_eq!(get("flight_torsion").unit, "deg");
        // Mating floats are not tolerances: none of the listed sources drives a float.
        let asm = f.assembly.as_ref().unwrap();
        let floats = asm
            .inputs
            .iter()
            .filter(|i| matches!(i.effect, Effect::Float { .. }))
            .count();
        assert!(
            floats > 0,
            "fowler_flap locates parts on pins with clearance"
        );
        assert!(tols.iter().all(|t| {
            asm.inputs
                .iter()
                .filter(|i| i.source == t.source)
                .all(|i| !matches!(i.effect, Effect::Float { .. }))
        }));
    }

    #[test]
    fn rescaling_keeps_the_draws() {
        // Common random numbers: each shape maps its draws linearly through the half-width, so
        // the same stream gives v2 - mean = (v1 - mean) h2 / h1 and leaves the stream at the
        // same position (same number of draws).
        for shape in [
            Shape::Normal,
            Shape::Uniform,
            Shape::Triangular,
            Shape::TruncatedNormal,
        ] {
            let d1 = Dist::new(shape, 0.3e-3, 2.5, 0.01e-3).unwrap();
            let d2 = with_half_width(&d1, 0.45e-3).unwrap();
            // Bit-identical to the distribution the loader builds for 0.45 mm.
            assert_eq!(d2, Dist::new(shape, 0.45e-3, 2.5, 0.01e-3).unwrap());
            let (mut r1, mut r2) = (ChaCha8Rng::seed_from_u64(3), ChaCha8Rng::seed_from_u64(3));
            for _ in 0..2000 {
                let a = d1.sample(&mut r1) - 0.01e-3;
                let b = d2.sample(&mut r2) - 0.01e-3;
                assert!((b - a * 1.5).abs() < 1e-15, "{shape:?}: {a} {b}");
            }
            use rand::Rng;
            assert_eq!(
                r1.next_u64(),
                r2.next_u64(),
                "{shape:?}: same number of draws"
            );
        }
    }

    #[test]
    fn parameters_reach_the_solver_inputs() {
        let f = flap();
        let s = specs(&["clearance=0.12mm", "stiffness=1.3", "limit=4.5kN"]);
        let t = Trade::new(variant(&f), None, &s).unwrap();
        let (asm, c) = t.model_at(0).unwrap();
        let nominal: Vec<f64> = asm.measures.iter().map(|m| m.nominal).collect();
        let x = c.inputs(&nominal, &nominal);
        // At the nominal sample every roller sees the asked clearance, the panel the asked
        // stiffness scale (file nominal 1.0), the limit is 4.5 kN.
        for r in 0..4 {
            assert!(
                (x.clearance_m[r] - 0.12e-3).abs() < 1e-18,
                "{r}: {}",
                x.clearance_m[r]
            );
        }
        assert!((x.stiffness_scale - 1.3).abs() < 1e-15);
        assert_eq!(c.limit_n(), 4500.0);
        // A sampled clearance keeps its deviation from nominal: 0.30 mm sampled -> 0.15 mm.
        let mut m = nominal.clone();
        let k = c.map.clearance[2].unwrap();
        m[k] = nominal[k] + 0.03e-3;
        assert!((c.inputs(&m, &nominal).clearance_m[2] - 0.15e-3).abs() < 1e-18);
        // The file's own coupling is unchanged: shifts 0, factor 1.
        let base = f.coupling.as_ref().unwrap();
        assert_eq!(&*base.clearance_shift_m, &[0.0; 4]);
        assert_eq!(base.stiffness_factor, 1.0);
    }

    #[test]
    fn a_tolerance_point_equals_the_run_of_the_edited_file_bit_for_bit() {
        // Common random numbers: the trade point tol:flight_torsion = 2.0 deg is the same
        // Monte Carlo, draw for draw, as `run` on the file with `value = "2.0 deg"`.
        let (n, seed) = (4096, 7);
        let f = flap();
        let s = specs(&["tol:flight_torsion=2.0deg..3.0deg:2"]);
        let t = Trade::new(variant(&f), None, &s).unwrap();
        let p = t.run_point(0, n, seed, 0.95).unwrap();
        let edited = std::fs::read_to_string(path())
            .unwrap()
            .replace("value = \"2.4 deg\"", "value = \"2.0 deg\"");
        let g = flap_text(edited);
        let study = Study::new(g.assembly.as_ref().unwrap(), g.coupling.as_ref()).unwrap();
        let partial = study.run(n, seed, None, None, &NoObserver).unwrap();
        let sum = montecarlo::summarize(&partial, 0.95).unwrap();
        let m = g.assembly.as_ref().unwrap().measures.len();
        assert_eq!(Some(&p.jam), sum.event.as_ref());
        assert_eq!(p.max_force.mean_n, sum.outputs[m].capability.mean);
        assert_eq!(p.max_force.q99865_n, sum.outputs[m].capability.q99865);
        // ... and the in-flight misalignment's sigma is 2.0 deg / 3 (normal, 3 sigma).
        let mis = p
            .measures
            .iter()
            .find(|s| s.name == "in_flight_misalignment")
            .unwrap();
        let want = 2f64.to_radians() / 3.0;
        assert!(
            (mis.sigma / want - 1.0).abs() < 0.05,
            "{} vs {want}",
            mis.sigma
        );
    }

    /// The flap without its in-flight load case ([mechanism.inputs] flight_misalign).
    fn without_flight_text() -> String {
        let text = std::fs::read_to_string(path()).unwrap();
        let cut = text
            .replace(
                "flight_misalign = \"in_flight_misalignment\"   # load case added to track 1's angle\n",
                "",
            )
            .replace("flight_roller = 1\n", "");
        assert_ne!(cut, text, "the flap names its load case");
        cut
    }

    #[test]
    fn tolerance_scale_and_flight_axes() {
        let f = flap();
        let t = Trade::new(
            variant(&f),
            None,
            &specs(&["tolerance_scale=0.1..1:4", "flight=on,off"]),
        )
        .unwrap();
        let (k, fl) = (&t.axes()[0], &t.axes()[1]);
        assert_eq!(k.param, Param::ToleranceScale);
        assert_eq!(k.values.len(), 4);
        for (v, want) in k.values.iter().zip([0.1, 0.4, 0.7, 1.0]) {
            assert!((v - want).abs() < 1e-15, "{v}");
        }
        assert_eq!(k.labels, ["0.1", "0.4", "0.7", "1"]);
        assert_eq!(k.file_value, Some(1.0));
        assert_eq!(fl.param, Param::Flight);
        assert!(fl.param.is_categorical() && !k.param.is_categorical());
        assert_eq!(
            (fl.values.clone(), fl.labels.clone()),
            (vec![1.0, 0.0], vec!["on".to_string(), "off".to_string()])
        );
        // Point (0.1, off): every non-float spread x 0.1 about its mean, the load case dropped.
        let (asm, c) = t.model_at(4).unwrap();
        let base = f.assembly.as_ref().unwrap();
        for (a, b) in base.inputs.iter().zip(&asm.inputs) {
            if matches!(a.effect, Effect::Float { .. }) {
                assert_eq!(a.dist, b.dist);
            } else {
                assert_eq!(
                    b.dist,
                    a.dist.with_half_width(a.dist.half_width() * 0.1).unwrap()
                );
            }
        }
        assert_eq!(c.map.flight, None);
        // Point (1, on) is the file itself.
        let (asm, c) = t.model_at(3).unwrap();
        assert!(matches!(asm, Cow::Borrowed(_)));
        assert_eq!(c.map.flight, f.coupling.as_ref().unwrap().map.flight);
        assert!(c.map.flight.is_some());
        // With tol:NAME the scale applies to the point's value: 2 deg x 0.5 = 1 deg.
        let t = Trade::new(
            variant(&f),
            None,
            &specs(&["tolerance_scale=0.5", "tol:flight_torsion=2deg"]),
        )
        .unwrap();
        let (asm, _) = t.model_at(0).unwrap();
        let h = asm
            .inputs
            .iter()
            .find(|i| i.source == "variation flight_torsion")
            .unwrap()
            .dist
            .half_width();
        assert!((h - 1f64.to_radians()).abs() < 1e-15, "{h}");
    }

    #[test]
    fn a_roller_size_point_moves_that_roller_s_minimum_diameter() {
        // fowler_flap: rollers 30 +0/-0.02 mm (mean 29.99 mm, minimum 29.98 mm). At
        // tol:panel.roller1.size = 0.005 mm (+/-, about the mean) roller 1's minimum is
        // 29.985 mm, the pretension's too; the other rollers keep 29.98 mm.
        let f = flap();
        let t = Trade::new(
            variant(&f),
            None,
            &specs(&["tol:panel.roller1.size=0.005mm"]),
        )
        .unwrap();
        let (asm, _) = t.model_at(0).unwrap();
        let min: Vec<f64> = asm
            .pretension
            .iter()
            .map(|p| p.roller_min_diameter)
            .collect();
        assert_eq!(min.len(), 4);
        assert!((min[0] - 29.985e-3).abs() < 1e-15, "{min:?}");
        for m in &min[1..] {
            assert!((m - 29.98e-3).abs() < 1e-15, "{min:?}");
        }
    }

    #[test]
    fn bad_scales_and_flight_settings_say_what_is_valid() {
        let f = flap();
        let err = |a: &str| {
            let s =
                AxisSpec::parse(a).and_then(|s| Trade::new(variant(&f), None, &[s]).map(|_| ()));
            s.expect_err(a).to_string()
        };
        for bad in [
            "tolerance_scale=0,1",
            "tolerance_scale=-0.5",
            "tolerance_scale=0..1:3",
        ] {
            let e = err(bad);
            assert!(e.contains("finite number > 0"), "{bad}: {e}");
        }
        let e = err("tolerance_scale=0.5mm");
        assert!(e.contains("--vary tolerance_scale"), "{e}");
        let e = err("flight=on,maybe");
        assert!(
            e.contains("`maybe` is not a flight value; valid: on, off"),
            "{e}"
        );
        let e = err("flight=0..1");
        assert!(e.contains("flight=on,off"), "{e}");
        let e = err("tolerance_scal=1,0.5");
        assert!(e.contains("did you mean `tolerance_scale`"), "{e}");
        // A file without the in-flight load case has nothing to switch off.
        let g = flap_text(without_flight_text());
        let s = specs(&["flight=on,off"]);
        let e = Trade::new(variant(&g), None, &s).unwrap_err().to_string();
        assert!(
            e.contains("no in-flight load case") && e.contains("flight_misalign"),
            "{e}"
        );
    }

    #[test]
    fn thresholds_and_crossings() {
        let t = |v: &[bool]| Threshold::of(v);
        assert_eq!(t(&[false, false]), Threshold::Nowhere);
        assert_eq!(t(&[true, true]), Threshold::Everywhere);
        assert_eq!(t(&[false, true, true]), Threshold::From { index: 1 });
        assert_eq!(t(&[true, true, false]), Threshold::UpTo { index: 1 });
        assert_eq!(
            t(&[false, true, false]),
            Threshold::Scattered { indices: vec![1] }
        );
        let s = t(&[true, false, true]);
        assert_eq!(
            s,
            Threshold::Scattered {
                indices: vec![0, 2]
            }
        );
        let held: Vec<bool> = (0..3).map(|i| s.holds_at(i, 3)).collect();
        assert_eq!(held, vec![true, false, true]);
        let f = Threshold::From { index: 1 };
        assert_eq!(
            (0..3).map(|i| f.holds_at(i, 3)).collect::<Vec<_>>(),
            [false, true, true]
        );
    }
}
