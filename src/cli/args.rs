//! Parsers for command-line values with units (`1=45deg`, `0.4m`, `0.25..2`).

use flapstack::units::{Dim, parse_quantity};

/// `ROLLER=QUANTITY`, roller 1..4.
pub(crate) fn roller_value(s: &str, dim: Dim) -> Result<(usize, f64), String> {
    let (r, v) = s
        .split_once('=')
        .ok_or_else(|| format!("`{s}`: write ROLLER=VALUE, e.g. 1=45deg"))?;
    let r: usize = r
        .trim()
        .parse()
        .map_err(|_| format!("`{r}` is not a roller number (1..4)"))?;
    if !(1..=4).contains(&r) {
        return Err(format!(
            "roller {r} does not exist: rollers are 1 left-front, 2 right-front, 3 right-aft, 4 left-aft"
        ));
    }
    let v = parse_quantity(v, dim).map_err(|e| e.to_string())?;
    Ok((r - 1, v))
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
pub(crate) fn roller_angle(s: &str) -> Result<(usize, f64), String> {
    roller_value(s, Dim::ANGLE)
}

/// `ROLLER=LENGTH`.
pub(crate) fn roller_length(s: &str) -> Result<(usize, f64), String> {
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
