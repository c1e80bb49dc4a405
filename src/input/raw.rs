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
    pub mechanism: Option<Spanned<RawMechanism>>,
    pub sweep: Option<Spanned<RawSweep>>,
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
