//! Reading quantities out of raw TOML values, with file positions in every error.

use super::error::{InputError, Source};
use super::raw::SValue;
use crate::units::{Dim, parse_quantity};

/// A quantity field: a string with a unit (`"0.4 m"`), or a plain number where `dim` is none.
pub(crate) fn quantity(src: &Source, v: &SValue, field: &str, dim: Dim) -> Result<f64, InputError> {
    scalar(src, v.get_ref(), &v.span(), field, dim)
}

fn scalar(
    src: &Source,
    v: &toml::Value,
    span: &std::ops::Range<usize>,
    field: &str,
    dim: Dim,
) -> Result<f64, InputError> {
    match v {
        toml::Value::String(s) => {
            parse_quantity(s, dim).map_err(|e| src.error(span, field, e.to_string()))
        }
        toml::Value::Float(x) if dim == Dim::NONE => finite(src, *x, span, field),
        toml::Value::Integer(i) if dim == Dim::NONE => Ok(*i as f64),
        toml::Value::Float(_) | toml::Value::Integer(_) => Err(src.error(
            span,
            field,
            format!(
                "a bare number has no unit; write it as a string with its unit, e.g. \"{} {}\" \
                 (this field takes {})",
                v,
                example_unit(dim),
                dim.describe()
            ),
        )),
        other => Err(src.error(
            span,
            field,
            format!(
                "expected {} written as a string such as \"1.0 {}\", found a {}",
                dim.describe(),
                example_unit(dim),
                other.type_str()
            ),
        )),
    }
}

fn finite(
    src: &Source,
    x: f64,
    span: &std::ops::Range<usize>,
    field: &str,
) -> Result<f64, InputError> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(src.error(span, field, format!("{x} is not a finite number")))
    }
}

fn example_unit(dim: Dim) -> &'static str {
    if dim == Dim::LENGTH {
        "mm"
    } else if dim == Dim::ANGLE {
        "deg"
    } else if dim == Dim::FORCE {
        "kN"
    } else if dim == Dim::STIFFNESS {
        "kN/m"
    } else if dim == Dim::ANGLE_PER_LENGTH {
        "deg/m"
    } else {
        ""
    }
}

/// A per-roller field: one quantity for all four rollers, or an array of four.
pub(crate) fn per_roller(
    src: &Source,
    v: &SValue,
    field: &str,
    dim: Dim,
    rollers: usize,
) -> Result<Vec<f64>, InputError> {
    per_item(
        src,
        v,
        field,
        dim,
        rollers,
        ("rollers", "roller", "roller_normal"),
    )
}

/// One value for all actuators or one per actuator, in the order of `actuators`.
pub(crate) fn per_actuator(
    src: &Source,
    v: &SValue,
    field: &str,
    dim: Dim,
    actuators: usize,
) -> Result<Vec<f64>, InputError> {
    per_item(
        src,
        v,
        field,
        dim,
        actuators,
        ("actuators", "actuator", "actuators"),
    )
}

/// One value for all `count` items or an array of one per item; `(items, item, list)` name
/// them in the message.
fn per_item(
    src: &Source,
    v: &SValue,
    field: &str,
    dim: Dim,
    count: usize,
    (items, item, list): (&str, &str, &str),
) -> Result<Vec<f64>, InputError> {
    match v.get_ref() {
        toml::Value::Array(values) => {
            if values.len() != count {
                return Err(src.error(
                    &v.span(),
                    field,
                    format!(
                        "give one value for all {items} or an array of exactly {count} (one per \
                         {item}, in the order of `{list}`), found {} values",
                        values.len()
                    ),
                ));
            }
            let mut out = vec![0.0; count];
            for (i, value) in values.iter().enumerate() {
                out[i] = scalar(src, value, &v.span(), &format!("{field}[{i}]"), dim)?;
            }
            Ok(out)
        }
        _ => {
            let x = quantity(src, v, field, dim)?;
            Ok(vec![x; count])
        }
    }
}
