//! Bit-exact JSON encoding of the f64 state of partial statistics.
//!
//! Shard partials are written to JSON and merged later, and the merge must reproduce a single
//! run's bits. serde_json writes the shortest round-trip decimal, but without its
//! `float_roundtrip` feature its parser may land one ulp off (observed for the moments of 1000
//! normal samples). So partial state is written as a JSON string holding Rust's shortest
//! round-trip decimal, and read back with `str::parse::<f64>`, which rounds correctly. Plain JSON
//! numbers are still accepted on input (exact only to serde_json's parsing).
//!
//! Use as `#[serde(with = "exact")]` on `f64` fields and `#[serde(with = "exact::option")]` on
//! `Option<f64>` fields.

use serde::de::{self, Visitor};
use serde::{Deserializer, Serializer};
use std::fmt;

/// Shortest decimal that parses back to the same bits: positional for moderate magnitudes,
/// scientific otherwise ("NaN", "inf", "-inf" for non-finite values).
fn format_exact(x: f64) -> String {
    let a = x.abs();
    if a == 0.0 || (1e-5..1e16).contains(&a) || !x.is_finite() {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// Writes `x` as an exact decimal string.
pub(crate) fn serialize<S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(&format_exact(*x))
}

/// Reads an exact decimal string (or a plain number).
pub(crate) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    d.deserialize_any(ExactVisitor)
}

struct ExactVisitor;

impl Visitor<'_> for ExactVisitor {
    type Value = f64;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a number or a string holding a decimal number such as \"0.1234\"")
    }

    fn visit_str<E: de::Error>(self, v: &str) -> Result<f64, E> {
        v.parse::<f64>()
            .map_err(|_| E::invalid_value(de::Unexpected::Str(v), &self))
    }

    fn visit_f64<E: de::Error>(self, v: f64) -> Result<f64, E> {
        Ok(v)
    }

    fn visit_u64<E: de::Error>(self, v: u64) -> Result<f64, E> {
        Ok(v as f64)
    }

    fn visit_i64<E: de::Error>(self, v: i64) -> Result<f64, E> {
        Ok(v as f64)
    }
}

/// The same encoding for `Option<f64>` (`null` for `None`).
pub(crate) mod option {
    use super::*;

    /// Writes `Some(x)` as an exact decimal string and `None` as null.
    pub(crate) fn serialize<S: Serializer>(x: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
        match x {
            Some(x) => s.serialize_some(&format_exact(*x)),
            None => s.serialize_none(),
        }
    }

    /// Reads null, an exact decimal string or a plain number.
    pub(crate) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
        d.deserialize_option(OptionVisitor)
    }

    struct OptionVisitor;

    impl<'de> Visitor<'de> for OptionVisitor {
        type Value = Option<f64>;

        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("null or a decimal number")
        }

        fn visit_none<E: de::Error>(self) -> Result<Option<f64>, E> {
            Ok(None)
        }

        fn visit_unit<E: de::Error>(self) -> Result<Option<f64>, E> {
            Ok(None)
        }

        fn visit_some<D: Deserializer<'de>>(self, d: D) -> Result<Option<f64>, D::Error> {
            super::deserialize(d).map(Some)
        }
    }
}

#[cfg(test)]
mod tests {
    use serde::{Deserialize, Serialize};

    #[derive(Serialize, Deserialize, PartialEq, Debug)]
    struct Probe {
        #[serde(with = "super")]
        x: f64,
        #[serde(with = "super::option")]
        y: Option<f64>,
    }

    #[test]
    fn round_trips_every_bit() {
        // 0.12339991645625885 is a value that serde_json's default parser reads back one ulp
        // off (found in the moments serde test); the string encoding keeps it.
        let hard = 0.12339991645625885f64;
        let values = [
            hard,
            0.1234,
            -0.0,
            5e-324,
            f64::MAX,
            f64::MIN_POSITIVE,
            1e-300,
            -123456.789e10,
            std::f64::consts::PI,
            f64::INFINITY,
        ];
        for x in values {
            let p = Probe { x, y: Some(-x) };
            let json = serde_json::to_string(&p).unwrap();
            let back: Probe = serde_json::from_str(&json).unwrap();
            assert_eq!(back.x.to_bits(), x.to_bits(), "{json}");
            assert_eq!(back.y.map(f64::to_bits), Some((-x).to_bits()), "{json}");
        }
        let nan: Probe = serde_json::from_str(r#"{"x":"NaN","y":null}"#).unwrap();
        assert!(nan.x.is_nan() && nan.y.is_none());
        // Plain numbers are accepted; junk is refused.
        let plain: Probe = serde_json::from_str(r#"{"x":2.5,"y":3}"#).unwrap();
        assert_eq!(
            plain,
            Probe {
                x: 2.5,
                y: Some(3.0)
            }
        );
        assert!(serde_json::from_str::<Probe>(r#"{"x":"abc","y":null}"#).is_err());
        // Readable for ordinary magnitudes.
        let json = serde_json::to_string(&Probe { x: 0.1234, y: None }).unwrap();
        assert_eq!(json, r#"{"x":"0.1234","y":null}"#);
    }
}
