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

/// Worker threads allowed per core: more only add scheduling overhead.
pub(crate) const THREADS_PER_CORE: usize = 8;

pub(crate) fn cores() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

/// A whole number of `what`, with a message saying what is valid (clap's own would call a
/// negative value an unexpected argument).
fn whole(s: &str, what: &str, min: u64) -> Result<u64, String> {
    let t = s.trim();
    if t.starts_with('-') && t[1..].chars().all(|c| c.is_ascii_digit()) && t.len() > 1 {
        return Err(format!("{what} must be positive, got {t}"));
    }
    let v: u64 = t
        .parse()
        .map_err(|_| format!("`{t}` is not a whole number; {what} is a whole number >= {min}"))?;
    if v < min {
        return Err(format!("{what} must be at least {min}, got {v}"));
    }
    Ok(v)
}

/// `--samples`: 1 to [`MAX_SAMPLES`](flapstack::montecarlo::MAX_SAMPLES).
pub(crate) fn samples_arg(s: &str) -> Result<u64, String> {
    let v = whole(s, "the sample count", 1)?;
    let max = flapstack::montecarlo::MAX_SAMPLES;
    if v > max {
        return Err(format!(
            "{v} samples: at most 10^12 = {max} in one run (about 12 days at 10^6 samples/s)"
        ));
    }
    Ok(v)
}

/// `--seed`: any non-negative whole number below 2^64.
pub(crate) fn seed_arg(s: &str) -> Result<u64, String> {
    whole(s, "the seed", 0)
}

/// `--threads`: 1 to 8 per core.
pub(crate) fn threads_arg(s: &str) -> Result<usize, String> {
    let v = whole(s, "the thread count", 1)?;
    let max = (THREADS_PER_CORE * cores()) as u64;
    if v > max {
        return Err(format!(
            "{v} threads: at most {max} ({THREADS_PER_CORE} per core on this machine's {} \
             cores); results do not depend on the thread count",
            cores()
        ));
    }
    Ok(v as usize)
}
