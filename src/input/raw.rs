//! Raw serde structs that mirror the assembly file exactly (stage one of reading input).
//! They never leave the `input` module: `input::mechanism` and friends turn them into
//! validated domain types.

use serde::Deserialize;
use toml::Spanned;

/// Spanned value of any TOML type (quantities are strings with units, plain numbers for
/// dimensionless values, or arrays of either per roller).
pub(crate) type SValue = Spanned<toml::Value>;

/// Inline matrix rows: each entry with its own span.
pub(crate) type SRows = Spanned<Vec<Spanned<Vec<Spanned<f64>>>>>;

/// The whole file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawFile {
    pub assembly: Spanned<RawHeader>,
    pub study: Option<Spanned<RawStudy>>,
    pub part: Option<Vec<Spanned<RawPart>>>,
    #[serde(rename = "move")]
    pub moves: Option<Vec<Spanned<RawMove>>>,
    pub variation: Option<Vec<Spanned<RawVariation>>>,
    pub measure: Option<Vec<Spanned<RawMeasure>>>,
    pub pretension: Option<Vec<Spanned<RawPretension>>>,
    pub mechanism: Option<Spanned<RawMechanism>>,
    pub sweep: Option<Spanned<RawSweep>>,
}

/// A list of names with their spans.
pub(crate) type SNames = Spanned<Vec<Spanned<String>>>;

/// A plain-number vector (a direction).
pub(crate) type SDir = Spanned<Vec<f64>>;

/// `[study]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawStudy {
    pub samples: Option<Spanned<i64>>,
    pub seed: Option<Spanned<i64>>,
    pub confidence: Option<Spanned<f64>>,
    pub jam_target: Option<Spanned<f64>>,
    pub without_tooling: Option<Spanned<String>>,
}

/// `[[part]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawPart {
    pub name: Spanned<String>,
    pub tool: Option<bool>,
    pub datums: Option<SNames>,
    pub feature: Option<Vec<Spanned<RawFeature>>>,
    pub tolerance: Option<Vec<Spanned<RawTolerance>>>,
}

/// `[[part.feature]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawFeature {
    pub name: Spanned<String>,
    pub kind: Spanned<String>,
    pub origin: SValue,
    pub normal: Option<SDir>,
    pub axis: Option<SDir>,
    pub direction: Option<SDir>,
    pub diameter: Option<SValue>,
    pub width: Option<SValue>,
}

/// `[[part.tolerance]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawTolerance {
    pub feature: Spanned<String>,
    pub kind: Spanned<String>,
    pub value: Option<SValue>,
    pub plus: Option<SValue>,
    pub minus: Option<SValue>,
    pub length: Option<SValue>,
    pub modifier: Option<Spanned<String>>,
    pub datums: Option<Spanned<String>>,
    pub dist: Option<Spanned<String>>,
    pub sigma_level: Option<Spanned<f64>>,
    pub mean_shift: Option<SValue>,
}

/// `[[move]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawMove {
    pub kind: Spanned<String>,
    pub part: Option<Spanned<String>>,
    pub datums: Option<SNames>,
    pub onto: Option<SNames>,
    pub fastener: Option<SValue>,
    pub jig: Option<bool>,
    pub pairs: Option<Spanned<Vec<SNames>>>,
    pub feature: Option<Spanned<String>>,
    pub through: Option<Spanned<String>>,
    pub position: Option<SValue>,
}

/// `[[variation]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawVariation {
    pub name: Spanned<String>,
    pub kind: Spanned<String>,
    pub part: Option<Spanned<String>>,
    pub origin: Option<SValue>,
    pub axis: Option<SDir>,
    pub nominal: Option<SValue>,
    pub unit: Option<Spanned<String>>,
    pub value: SValue,
    pub dist: Option<Spanned<String>>,
    pub sigma_level: Option<Spanned<f64>>,
    pub mean_shift: Option<SValue>,
}

/// `[[measure]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawMeasure {
    pub name: Spanned<String>,
    pub kind: Spanned<String>,
    pub from: Option<Spanned<String>>,
    pub to: Option<Spanned<String>>,
    pub direction: Option<SDir>,
    pub about: Option<SDir>,
    pub outer: Option<Spanned<String>>,
    pub inner: Option<Spanned<String>>,
    pub tracks: Option<SNames>,
    pub which: Option<Spanned<i64>>,
    pub stroke: Option<SValue>,
    pub output: Option<Spanned<String>>,
    pub track: Option<Spanned<String>>,
    pub normal: Option<SDir>,
    pub variation: Option<Spanned<String>>,
    pub lsl: Option<SValue>,
    pub usl: Option<SValue>,
    pub unit: Option<Spanned<String>>,
}

/// `[[pretension]]`: the paper's roller pretension of one roller in its track.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawPretension {
    pub name: Spanned<String>,
    pub roller: Spanned<String>,
    pub track: Spanned<String>,
    pub normal: SDir,
}

/// `[assembly]`: name and description.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawHeader {
    pub name: Spanned<String>,
    pub description: Option<String>,
}

/// `[mechanism]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawMechanism {
    pub stiffness: Spanned<RawStiffness>,
    pub roller_along: Option<Spanned<Vec<Spanned<String>>>>,
    pub roller_normal: Option<Spanned<Vec<Spanned<String>>>>,
    pub actuators: Option<Spanned<Vec<Spanned<String>>>>,
    pub stroke: SValue,
    pub steps: Spanned<i64>,
    pub deflection_at_full_stroke: Option<SValue>,
    pub aero_load: Option<SValue>,
    pub contact: Option<Spanned<RawContact>>,
    pub clearance: Option<SValue>,
    pub friction: Option<SValue>,
    pub stiffness_scale: Option<SValue>,
    pub actuator_limit: SValue,
    pub misalign: Option<SValue>,
    pub offset: Option<SValue>,
    pub inputs: Option<Spanned<RawCoupling>>,
}

/// `[mechanism.inputs]`: which measures feed the force solver, per roller 1..4.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawCoupling {
    pub misalign: Option<SNames>,
    pub offset: Option<SNames>,
    pub clearance: Option<SNames>,
    pub stiffness_scale: Option<Spanned<String>>,
    pub flight_misalign: Option<Spanned<String>>,
    pub flight_roller: Option<Spanned<i64>>,
}

/// `[mechanism.stiffness]`: a CSV file, or inline DOF names and rows.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawStiffness {
    pub unit: Spanned<String>,
    pub csv: Option<Spanned<String>>,
    pub dofs: Option<Spanned<Vec<Spanned<String>>>>,
    pub rows: Option<SRows>,
}

/// `[mechanism.contact]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawContact {
    pub model: Spanned<String>,
    pub stiffness: Option<SValue>,
    pub coefficient: Option<SValue>,
    pub exponent: Option<Spanned<f64>>,
}

/// `[sweep]`: the design-procedure sweep (paper Fig. 6).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawSweep {
    pub roller: Option<Spanned<i64>>,
    pub misalign_max: Option<SValue>,
    pub stiffness_range: Option<Spanned<Vec<Spanned<f64>>>>,
    pub grid: Option<Spanned<i64>>,
    pub limits: Option<Spanned<Vec<SValue>>>,
}
