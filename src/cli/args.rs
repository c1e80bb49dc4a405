//! Parsers for command-line values with units (`1=45deg`, `0.4m`, `0.25..2`).

use flapstack::units::{Dim, parse_quantity};

/// `ROLLER=QUANTITY`, roller 1..4.
pub(crate) fn roller_value(s: &str, dim: Dim) -> Result<(String, f64), String> {
    let (r, v) = s.split_once('=').ok_or_else(|| {
        format!("`{s}`: write ROLLER=VALUE, e.g. 1=45deg (a roller number or one of its DOF names)")
    })?;
    let r = r.trim();
    if r.is_empty() {
        return Err(format!("`{s}`: the roller before `=` is missing"));
    }
    let v = parse_quantity(v, dim).map_err(|e| e.to_string())?;
    Ok((r.to_string(), v))
}

/// The 0-based roller that `key` names: a 1-based roller number, or the name of the roller's
/// along-track or normal DOF.
pub(crate) fn resolve_roller(
    mech: &flapstack::mechanism::Mechanism,
    key: &str,
) -> Result<usize, String> {
    let n = mech.rollers();
    let names = mech.spec().stiffness.names();
    if let Ok(r) = key.parse::<usize>() {
        if (1..=n).contains(&r) {
            return Ok(r - 1);
        }
        return Err(format!(
            "roller {r} does not exist: the panel has rollers 1..{n} (in the order of \
             `roller_normal`: {})",
            names[n..2 * n].join(", ")
        ));
    }
    (0..n)
        .find(|&i| names[i] == key || names[n + i] == key)
        .ok_or_else(|| {
            format!(
                "`{key}` is neither a roller number (1..{n}) nor a roller DOF; the roller DOFs \
                 are {}",
                names[..2 * n].join(", ")
            )
        })
}

/// An angle with unit.
pub(crate) fn angle(s: &str) -> Result<f64, String> {
    parse_quantity(s, Dim::ANGLE).map_err(|e| e.to_string())
}

/// A length with unit.
pub(crate) fn length(s: &str) -> Result<f64, String> {
    parse_quantity(s, Dim::LENGTH).map_err(|e| e.to_string())
}

/// A force with unit.
pub(crate) fn force(s: &str) -> Result<f64, String> {
    parse_quantity(s, Dim::FORCE).map_err(|e| e.to_string())
}

/// `ROLLER=ANGLE`.
pub(crate) fn roller_angle(s: &str) -> Result<(String, f64), String> {
    roller_value(s, Dim::ANGLE)
}

/// `ROLLER=LENGTH`.
pub(crate) fn roller_length(s: &str) -> Result<(String, f64), String> {
    roller_value(s, Dim::LENGTH)
}

/// `LO..HI` of plain numbers.
pub(crate) fn range(s: &str) -> Result<(f64, f64), String> {
    let (a, b) = s
        .split_once("..")
        .ok_or_else(|| format!("`{s}`: write LOW..HIGH, e.g. 0.25..2"))?;
    let a: f64 = a
        .trim()
        .parse()
        .map_err(|_| format!("`{a}` is not a number"))?;
    let b: f64 = b
        .trim()
        .parse()
        .map_err(|_| format!("`{b}` is not a number"))?;
    if !(a.is_finite() && b.is_finite() && a < b) {
        return Err(format!("`{s}`: need LOW < HIGH"));
    }
    Ok((a, b))
}
