//! Physical quantities written with explicit units, as they appear in assembly files and on the
//! command line (`"0.4 m"`, `"45deg"`, `"0.27 mm"`, `"62925.2 kN/m"`, `"2e9 N/m^1.5"`).
//!
//! Everything inside flapstack is SI (m, N, rad); this module is the one place that converts.
//! A unit expression is a product of symbols, each with an optional power (`^1.5`), separated by
//! `*` or `/`. Its dimension (powers of force, length and angle) must match what the field
//! expects, otherwise the error says what was found and lists valid units.

use std::fmt;

/// Dimension of a quantity as powers of force, length and angle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dim {
    /// Power of force (N).
    pub force: f64,
    /// Power of length (m).
    pub length: f64,
    /// Power of plane angle (rad).
    pub angle: f64,
}

impl Dim {
    /// A pure number.
    pub const NONE: Dim = Dim::new(0.0, 0.0, 0.0);
    /// Length, SI unit m.
    pub const LENGTH: Dim = Dim::new(0.0, 1.0, 0.0);
    /// Plane angle, SI unit rad.
    pub const ANGLE: Dim = Dim::new(0.0, 0.0, 1.0);
    /// Force, SI unit N.
    pub const FORCE: Dim = Dim::new(1.0, 0.0, 0.0);
    /// Linear stiffness, SI unit N/m.
    pub const STIFFNESS: Dim = Dim::new(1.0, -1.0, 0.0);
    /// Angle per length (e.g. wing twist per unit span), SI unit rad/m.
    pub const ANGLE_PER_LENGTH: Dim = Dim::new(0.0, -1.0, 1.0);

    /// A dimension from its powers of force, length and angle.
    pub const fn new(force: f64, length: f64, angle: f64) -> Dim {
        Dim {
            force,
            length,
            angle,
        }
    }

    /// Stiffness of a power-law contact `F = k * delta^n`, SI unit N/m^n.
    pub fn power_law_stiffness(n: f64) -> Dim {
        Dim::new(1.0, -n, 0.0)
    }

    fn close_to(&self, other: &Dim) -> bool {
        (self.force - other.force).abs() < 1e-9
            && (self.length - other.length).abs() < 1e-9
            && (self.angle - other.angle).abs() < 1e-9
    }

    /// A human name and a few valid unit spellings for error messages.
    pub fn describe(&self) -> String {
        let known: [(Dim, &str); 6] = [
            (Dim::NONE, "a plain number (no unit)"),
            (Dim::LENGTH, "a length: m, mm, um, cm, in"),
            (Dim::ANGLE, "an angle: rad, mrad, deg, arcmin"),
            (Dim::FORCE, "a force: N, kN, MN, lbf"),
            (Dim::STIFFNESS, "a stiffness: N/m, kN/m, N/mm"),
            (
                Dim::ANGLE_PER_LENGTH,
                "an angle per length: rad/m, deg/m, mrad/m",
            ),
        ];
        for (d, text) in known {
            if d.close_to(self) {
                return text.to_string();
            }
        }
        format!("a quantity in {}", self.si_unit())
    }

    /// The SI unit of this dimension, e.g. `N/m^1.5`.
    pub fn si_unit(&self) -> String {
        let mut num = Vec::new();
        let mut den = Vec::new();
        for (p, sym) in [(self.force, "N"), (self.length, "m"), (self.angle, "rad")] {
            if p.abs() < 1e-12 {
                continue;
            }
            let target = if p > 0.0 { &mut num } else { &mut den };
            let a = p.abs();
            if (a - 1.0).abs() < 1e-12 {
                target.push(sym.to_string());
            } else {
                target.push(format!("{sym}^{a}"));
            }
        }
        match (num.is_empty(), den.is_empty()) {
            (true, true) => "1".to_string(),
            (false, true) => num.join("*"),
            (true, false) => format!("1/{}", den.join("/")),
            (false, false) => format!("{}/{}", num.join("*"), den.join("/")),
        }
    }
}

impl fmt::Display for Dim {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.describe())
    }
}

/// Why a quantity string could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UnitError {
    /// The text does not start with a number.
    #[error("`{text}` does not start with a number; write e.g. `0.4 m` or `45 deg`")]
    NotANumber {
        /// The text as written.
        text: String,
    },
    /// The number is NaN or infinite.
    #[error("`{text}` is not a finite number")]
    NotFinite {
        /// The text as written.
        text: String,
    },
    /// A finite value too large for any mechanism.
    #[error("`{text}` is too large: at most {max}")]
    TooLarge {
        /// The text as written.
        text: String,
        /// The bound, in words.
        max: &'static str,
    },
    /// An unknown unit symbol.
    #[error("unknown unit `{symbol}` in `{text}`; expected {expected}")]
    UnknownUnit {
        /// The unknown symbol.
        symbol: String,
        /// The text as written.
        text: String,
        /// What the field expects.
        expected: String,
    },
    /// A unit of the wrong dimension, or a missing unit.
    #[error("`{text}` is {found}, but this field takes {expected}")]
    WrongDimension {
        /// The text as written.
        text: String,
        /// What was found.
        found: String,
        /// What the field expects.
        expected: String,
    },
}

/// One unit symbol: its factor to SI and its dimension.
fn symbol(sym: &str) -> Option<(f64, Dim)> {
    use std::f64::consts::PI;
    let l = Dim::LENGTH;
    let a = Dim::ANGLE;
    let f = Dim::FORCE;
    Some(match sym {
        "m" => (1.0, l),
        "mm" => (1e-3, l),
        "um" | "µm" | "micron" => (1e-6, l),
        "cm" => (1e-2, l),
        "in" => (0.0254, l),
        "ft" => (0.3048, l),
        "rad" => (1.0, a),
        "mrad" => (1e-3, a),
        "urad" | "µrad" => (1e-6, a),
        "deg" | "°" => (PI / 180.0, a),
        "arcmin" => (PI / 180.0 / 60.0, a),
        "arcsec" => (PI / 180.0 / 3600.0, a),
        "N" => (1.0, f),
        "kN" => (1e3, f),
        "MN" => (1e6, f),
        "lbf" => (4.448_221_615_260_5, f),
        _ => return None,
    })
}

/// The largest length a quantity may have, m: no mechanism is larger, and a larger value would
/// overflow the squared sums of the statistics long before it made sense.
pub const MAX_LENGTH_M: f64 = 1e4;

/// The largest magnitude of any other quantity in SI units.
pub const MAX_SI: f64 = 1e15;

/// Split `text` into its leading number and the rest (trimmed; a suffix of `text`).
pub(crate) fn split_number(text: &str) -> Option<(f64, &str)> {
    let t = text.trim();
    let bytes = t.as_bytes();
    let mut end = 0;
    let mut seen_digit = false;
    let mut seen_e = false;
    while end < bytes.len() {
        let c = bytes[end] as char;
        let ok = match c {
            '0'..='9' => {
                seen_digit = true;
                true
            }
            '+' | '-' => end == 0 || matches!(bytes[end - 1] as char, 'e' | 'E'),
            '.' => !seen_e,
            'e' | 'E' => {
                // an exponent only if a digit or sign+digit follows
                let next = bytes.get(end + 1).map(|b| *b as char);
                let next2 = bytes.get(end + 2).map(|b| *b as char);
                let follows = matches!(next, Some('0'..='9'))
                    || (matches!(next, Some('+' | '-')) && matches!(next2, Some('0'..='9')));
                if seen_digit && !seen_e && follows {
                    seen_e = true;
                    true
                } else {
                    false
                }
            }
            _ => false,
        };
        if !ok {
            break;
        }
        end += 1;
    }
    if !seen_digit {
        return None;
    }
    let value: f64 = t[..end].parse().ok()?;
    Some((value, t[end..].trim()))
}

/// Read a unit expression (`kN/m`, `N/m^1.5`, `deg`), returning its SI factor and dimension.
fn parse_unit(expr: &str, text: &str, expected: &Dim) -> Result<(f64, Dim), UnitError> {
    let mut factor = 1.0;
    let mut dim = Dim::NONE;
    if expr.is_empty() {
        return Ok((factor, dim));
    }
    let mut sign = 1.0;
    let mut rest = expr;
    loop {
        let cut = rest.find(['/', '*']).unwrap_or(rest.len());
        let token = rest[..cut].trim();
        let (sym, pow) = match token.split_once('^') {
            Some((s, p)) => {
                let p: f64 = p.trim().parse().map_err(|_| UnitError::UnknownUnit {
                    symbol: token.to_string(),
                    text: text.to_string(),
                    expected: expected.describe(),
                })?;
                (s.trim(), p)
            }
            None => (token, 1.0),
        };
        let (f, d) = symbol(sym).ok_or_else(|| UnitError::UnknownUnit {
            symbol: sym.to_string(),
            text: text.to_string(),
            expected: expected.describe(),
        })?;
        let p = sign * pow;
        factor *= f.powf(p);
        dim.force += d.force * p;
        dim.length += d.length * p;
        dim.angle += d.angle * p;
        if cut >= rest.len() {
            break;
        }
        sign = if rest.as_bytes()[cut] == b'/' {
            -1.0
        } else {
            1.0
        };
        rest = &rest[cut + 1..];
    }
    Ok((factor, dim))
}

/// Read a quantity such as `"0.4 m"` and return its value in SI units of `expected`.
///
/// A plain number without unit is accepted only where `expected` is [`Dim::NONE`].
pub fn parse_quantity(text: &str, expected: Dim) -> Result<f64, UnitError> {
    let (value, unit) = split_number(text).ok_or_else(|| UnitError::NotANumber {
        text: text.to_string(),
    })?;
    if !value.is_finite() {
        return Err(UnitError::NotFinite {
            text: text.to_string(),
        });
    }
    let (factor, dim) = parse_unit(unit, text, &expected)?;
    if !dim.close_to(&expected) {
        let found = if unit.is_empty() {
            "a plain number without unit".to_string()
        } else {
            dim.describe()
        };
        return Err(UnitError::WrongDimension {
            text: text.to_string(),
            found,
            expected: expected.describe(),
        });
    }
    let si = value * factor;
    if !si.is_finite() {
        return Err(UnitError::NotFinite {
            text: text.to_string(),
        });
    }
    let (max, what) = if expected == Dim::LENGTH {
        (MAX_LENGTH_M, "10 km")
    } else {
        (MAX_SI, "1e15 in SI units")
    };
    if si.abs() > max {
        return Err(UnitError::TooLarge {
            text: text.to_string(),
            max: what,
        });
    }
    Ok(si)
}

/// The SI factor of a unit expression of the given dimension (e.g. `"kN/m"` gives 1000).
pub fn unit_factor(unit: &str, expected: Dim) -> Result<f64, UnitError> {
    parse_quantity(&format!("1 {unit}"), expected)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn reads_the_spellings_of_the_brief() {
        assert_eq!(parse_quantity("0.4 m", Dim::LENGTH).unwrap(), 0.4);
        assert_eq!(parse_quantity("0.4m", Dim::LENGTH).unwrap(), 0.4);
        assert!((parse_quantity("0.27mm", Dim::LENGTH).unwrap() - 0.27e-3).abs() < 1e-18);
        assert!((parse_quantity("45deg", Dim::ANGLE).unwrap() - PI / 4.0).abs() < 1e-15);
        assert!((parse_quantity("-3 deg", Dim::ANGLE).unwrap() + PI / 60.0).abs() < 1e-15);
        assert_eq!(parse_quantity("20 kN", Dim::FORCE).unwrap(), 20e3);
        assert_eq!(
            parse_quantity("62925.2 kN/m", Dim::STIFFNESS).unwrap(),
            62925.2e3
        );
        assert_eq!(parse_quantity("1.5 N/mm", Dim::STIFFNESS).unwrap(), 1500.0);
        assert_eq!(parse_quantity("1e-3 rad", Dim::ANGLE).unwrap(), 1e-3);
        assert_eq!(parse_quantity("2", Dim::NONE).unwrap(), 2.0);
    }

    #[test]
    fn power_law_units() {
        // 1 N/mm^1.5 = 1 N / (1e-3 m)^1.5 = 1e4.5 N/m^1.5
        let v = parse_quantity("1 N/mm^1.5", Dim::power_law_stiffness(1.5)).unwrap();
        assert!((v - 10f64.powf(4.5)).abs() / v < 1e-14);
        let v = parse_quantity("0.01 deg/m", Dim::ANGLE_PER_LENGTH).unwrap();
        assert!((v - 0.01 * PI / 180.0).abs() < 1e-18);
    }

    #[test]
    fn errors_say_what_is_valid() {
        let e = parse_quantity("0.4", Dim::LENGTH).unwrap_err();
        assert!(e.to_string().contains("plain number"), "{e}");
        assert!(e.to_string().contains("mm"), "{e}");
        let e = parse_quantity("0.4 furlong", Dim::LENGTH).unwrap_err();
        assert!(matches!(e, UnitError::UnknownUnit { .. }), "{e}");
        let e = parse_quantity("3 kN", Dim::ANGLE).unwrap_err();
        assert!(e.to_string().contains("a force"), "{e}");
        assert!(parse_quantity("m", Dim::LENGTH).is_err());
        assert!(parse_quantity("NaN m", Dim::LENGTH).is_err());
        assert!(parse_quantity("1e999 m", Dim::LENGTH).is_err());
    }

    #[test]
    fn si_unit_names() {
        assert_eq!(Dim::power_law_stiffness(1.5).si_unit(), "N/m^1.5");
        assert_eq!(Dim::STIFFNESS.si_unit(), "N/m");
        assert_eq!(unit_factor("kN/m", Dim::STIFFNESS).unwrap(), 1000.0);
    }
}
