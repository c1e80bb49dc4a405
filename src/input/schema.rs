//! The JSON Schema (draft 2020-12) of the assembly format, for `flapstack schema` and editors.
//!
//! The schema is derived from the raw serde structs of `input::raw` (schemars), so every
//! section and key the reader accepts is in it, with `additionalProperties: false` where the
//! reader denies unknown fields (everywhere). This file holds the schema-only marker types that
//! raw fields name for their values (quantity strings of a stated dimension, directions, the
//! enums of valid choices, which are the same lists the reader's messages give) and the
//! finishing touches: no `null` (TOML has none), and per-kind required keys as `if`/`then`.

use std::borrow::Cow;

use schemars::{JsonSchema, Schema, SchemaGenerator, json_schema};
use serde_json::{Map, Value, json};

use super::raw;

/// A string schema of one quantity dimension.
macro_rules! quantity {
    ($name:ident, $desc:expr) => {
        #[doc = $desc]
        pub(crate) struct $name;
        impl JsonSchema for $name {
            fn schema_name() -> Cow<'static, str> {
                stringify!($name).into()
            }
            fn json_schema(_: &mut SchemaGenerator) -> Schema {
                json_schema!({ "type": "string", "description": $desc })
            }
        }
    };
}

/// A string schema with an enum of valid choices.
macro_rules! choice {
    ($name:ident, $list:expr, $desc:expr) => {
        #[doc = $desc]
        pub(crate) struct $name;
        impl JsonSchema for $name {
            fn schema_name() -> Cow<'static, str> {
                stringify!($name).into()
            }
            fn json_schema(_: &mut SchemaGenerator) -> Schema {
                json_schema!({ "type": "string", "enum": $list, "description": $desc })
            }
        }
    };
}

quantity!(
    Length,
    "A length: a number and a length unit, e.g. \"0.27 mm\" or \"0.4 m\" (m, cm, mm, um, in, ft)."
);
quantity!(
    Point,
    "A point: three comma-separated numbers and one length unit for all, e.g. \"1200, -350, 40 mm\"."
);
quantity!(
    Angle,
    "An angle: a number and an angle unit, e.g. \"45 deg\" or \"0.25 deg\" (rad, mrad, urad, deg, arcmin, arcsec)."
);
quantity!(
    Force,
    "A force: a number and a force unit, e.g. \"5 kN\" (N, kN, MN, lbf)."
);
quantity!(
    Stiffness,
    "A stiffness, force per length: e.g. \"200000 kN/m\" or \"2e8 N/m\"."
);

/// A dimensionless value: a plain number (or a number in a string without a unit).
pub(crate) struct Dimensionless;
impl JsonSchema for Dimensionless {
    fn schema_name() -> Cow<'static, str> {
        "Dimensionless".into()
    }
    fn json_schema(_: &mut SchemaGenerator) -> Schema {
        json_schema!({
            "type": ["number", "string"],
            "description": "A dimensionless value: a plain number, e.g. 0.005."
        })
    }
}

/// A quantity whose dimension depends on other keys (a measure's kind, a variation's unit).
pub(crate) struct AnyQuantity;
impl JsonSchema for AnyQuantity {
    fn schema_name() -> Cow<'static, str> {
        "Quantity".into()
    }
    fn json_schema(_: &mut SchemaGenerator) -> Schema {
        json_schema!({
            "type": ["string", "number"],
            "description": "A quantity: a string with a unit of the dimension the key states, \
                            e.g. \"0.6 mm\", \"0.25 deg\", \"0.01 deg/m\"; a plain number only \
                            where that dimension is none."
        })
    }
}

/// A direction: three plain numbers (normalised by the reader).
pub(crate) struct Direction;
impl JsonSchema for Direction {
    fn schema_name() -> Cow<'static, str> {
        "Direction".into()
    }
    fn json_schema(_: &mut SchemaGenerator) -> Schema {
        json_schema!({
            "type": "array",
            "items": { "type": "number" },
            "minItems": 3,
            "maxItems": 3,
            "description": "A direction in assembly coordinates: three plain numbers, e.g. \
                            [0, 0, 1] (normalised; not zero)."
        })
    }
}

/// A pair of feature names for a best fit.
pub(crate) struct NamePair;
impl JsonSchema for NamePair {
    fn schema_name() -> Cow<'static, str> {
        "NamePair".into()
    }
    fn json_schema(_: &mut SchemaGenerator) -> Schema {
        json_schema!({
            "type": "array",
            "items": { "type": "string" },
            "minItems": 2,
            "maxItems": 2,
            "description": "[\"my_feature\", \"part.feature\"]: a point of the part being \
                            placed and its target on a placed part."
        })
    }
}

/// One value for all four rollers or an array of four (rollers 1..4).
fn per_roller(generator: &mut SchemaGenerator, one: Schema, what: &str) -> Schema {
    let _ = generator;
    json_schema!({
        "anyOf": [
            one.clone(),
            { "type": "array", "items": one, "minItems": 1, "maxItems": crate::mechanism::MAX_ROLLERS }
        ],
        "description": format!("{what}: one value for all rollers, or an array with one value \
                                per roller, in the order of `roller_normal` (or, with `tracks`, \
                                one per track).")
    })
}

/// A length per actuator.
pub(crate) struct PerActuatorLength;
impl JsonSchema for PerActuatorLength {
    fn schema_name() -> Cow<'static, str> {
        "PerActuatorLength".into()
    }
    fn json_schema(generator: &mut SchemaGenerator) -> Schema {
        let one = generator.subschema_for::<Length>();
        json_schema!({
            "anyOf": [
                one.clone(),
                { "type": "array", "items": one, "minItems": 1, "maxItems": crate::mechanism::MAX_ACTUATORS }
            ],
            "description": "A length: one value for all actuators, or an array with one value \
                            per actuator, in the order of `actuators`."
        })
    }
}

/// A force per actuator.
pub(crate) struct PerActuatorForce;
impl JsonSchema for PerActuatorForce {
    fn schema_name() -> Cow<'static, str> {
        "PerActuatorForce".into()
    }
    fn json_schema(generator: &mut SchemaGenerator) -> Schema {
        let one = generator.subschema_for::<Force>();
        json_schema!({
            "anyOf": [
                one.clone(),
                { "type": "array", "items": one, "minItems": 1, "maxItems": crate::mechanism::MAX_ACTUATORS }
            ],
            "description": "A force: one value for all actuators, or an array with one value \
                            per actuator, in the order of `actuators`."
        })
    }
}

/// A length per roller.
pub(crate) struct PerRollerLength;
impl JsonSchema for PerRollerLength {
    fn schema_name() -> Cow<'static, str> {
        "PerRollerLength".into()
    }
    fn json_schema(generator: &mut SchemaGenerator) -> Schema {
        let one = generator.subschema_for::<Length>();
        per_roller(generator, one, "A length")
    }
}

/// An angle per roller.
pub(crate) struct PerRollerAngle;
impl JsonSchema for PerRollerAngle {
    fn schema_name() -> Cow<'static, str> {
        "PerRollerAngle".into()
    }
    fn json_schema(generator: &mut SchemaGenerator) -> Schema {
        let one = generator.subschema_for::<Angle>();
        per_roller(generator, one, "An angle")
    }
}

choice!(FeatureKind, raw::FEATURE_KINDS, "Feature kind.");
choice!(ToleranceKind, raw::TOLERANCE_KINDS, "Tolerance kind.");
choice!(
    MaterialCondition,
    raw::MATERIAL_CONDITIONS,
    "Material condition: rfs (regardless of feature size), mmc, lmc."
);
choice!(
    Distribution,
    raw::DISTRIBUTIONS,
    "Distribution within the zone: normal at `sigma_level` sigmas per half zone, uniform, \
     triangular, normal truncated at the zone; lognormal or Weibull with the normal's mean and \
     sigma and the skew of `shape`; rayleigh (the radius of a position deviation: each axis \
     normal, the same fraction outside the zone as the normal outside +/- half zone); beta \
     over the zone with `alpha` and `beta`."
);
choice!(
    Fit,
    raw::FITS,
    "Use of measured data: empirical (resampled), a family fitted, or the best fit."
);
choice!(
    VariationKind,
    raw::VARIATION_KINDS,
    "Variation source kind."
);
choice!(MoveKind, raw::MOVE_KINDS, "Assembly move kind.");
choice!(
    CostModel,
    raw::COST_MODELS,
    "Cost model of an allocated tolerance value."
);
choice!(
    VariationState,
    raw::VARIATION_STATES,
    "The state a twist acts in: service (stays) or assembly (taken away by a release move)."
);
choice!(
    TwistFeatures,
    raw::TWIST_FEATURES,
    "How an assembly-state twist reaches the part's features: follow, or from_datums."
);
choice!(MeasureKind, raw::MEASURE_KINDS, "Measure kind.");
choice!(
    MisalignmentOutput,
    raw::MISALIGNMENT_OUTPUTS,
    "Track misalignment output: the out-of-plane angle, or the offset at `stroke`."
);
choice!(
    ContactModel,
    raw::CONTACT_MODELS,
    "Roller-track contact law."
);
choice!(
    TrackShape,
    raw::TRACK_SHAPES,
    "Track shape along the stroke."
);

/// The keys one kind needs: (kind, required keys).
type Needs = (&'static str, &'static [&'static str]);

/// Keys each kind needs beyond the always-required ones, per schema definition: (definition,
/// the discriminating key, [(kind, required keys)]). The reader rejects an object of that kind
/// without them; the `if`/`then` clauses built from this table say so to editors.
pub(crate) const KIND_NEEDS: &[(&str, &str, &[Needs])] = &[
    (
        "RawFeature",
        "kind",
        &[
            ("plane", &["normal"]),
            ("hole", &["axis", "diameter"]),
            ("pin", &["axis", "diameter"]),
            ("roller", &["axis", "diameter"]),
            ("slot", &["axis", "direction", "width"]),
            ("track", &["normal", "direction", "width"]),
            ("point", &[]),
        ],
    ),
    (
        "RawTolerance",
        "kind",
        &[
            ("size", &[]),
            ("position", &["value"]),
            ("profile", &[]),
            ("orientation", &[]),
            ("flatness", &["value"]),
        ],
    ),
    (
        "RawMove",
        "kind",
        &[
            ("fixed", &["part"]),
            ("locate", &["part", "onto"]),
            ("best_fit", &["part", "pairs"]),
            ("drill", &["feature", "through"]),
            ("release", &["variation"]),
        ],
    ),
    (
        "RawVariation",
        "kind",
        &[("twist", &["part", "origin", "axis"]), ("scalar", &[])],
    ),
    (
        "RawMeasure",
        "kind",
        &[
            ("distance", &["from", "to", "direction"]),
            ("angle", &["from", "to", "about"]),
            ("clearance", &["outer", "inner"]),
            ("gap", &["outer", "inner", "direction"]),
            ("track_angle", &["track", "normal"]),
            ("track_misalignment", &["tracks", "which", "stroke"]),
            ("variation", &["variation"]),
        ],
    ),
    (
        "RawContact",
        "model",
        &[
            ("rigid", &[]),
            ("linear", &["stiffness"]),
            ("hertz", &["coefficient"]),
        ],
    ),
];

/// The JSON Schema (draft 2020-12) of an assembly file.
pub fn schema() -> Value {
    let generator = schemars::generate::SchemaSettings::draft2020_12().into_generator();
    let mut v = generator.into_root_schema_for::<raw::RawFile>().to_value();
    strip_null(&mut v);
    if let Some(defs) = v.get_mut("$defs").and_then(Value::as_object_mut) {
        for (def, key, kinds) in KIND_NEEDS {
            let Some(obj) = defs.get_mut(*def).and_then(Value::as_object_mut) else {
                continue;
            };
            let mut all = Vec::new();
            for (kind, needs) in kinds.iter() {
                if needs.is_empty() {
                    continue;
                }
                all.push(json!({
                    "if": { "properties": { *key: { "const": kind } }, "required": [key] },
                    "then": { "required": needs }
                }));
            }
            if *def == "RawTolerance" {
                for kind in ["size", "profile"] {
                    all.push(json!({
                        "if": { "properties": { "kind": { "const": kind } }, "required": ["kind"] },
                        "then": { "anyOf": [{ "required": ["value"] }, { "required": ["plus", "minus"] }] }
                    }));
                }
                all.push(json!({
                    "if": { "properties": { "kind": { "const": "orientation" } }, "required": ["kind"] },
                    "then": { "anyOf": [{ "required": ["value", "length"] }, { "required": ["angle"] }] }
                }));
            }
            obj.insert("allOf".into(), Value::Array(all));
        }
    }
    if let Some(props) = v.get_mut("properties").and_then(Value::as_object_mut) {
        props.insert(
            "$schema".into(),
            json!({
                "type": "string",
                "description": "JSON files only: the URI or path of this schema, for editors; \
                                the reader ignores it."
            }),
        );
    }
    v
}

/// Remove `null` from every schema (`Option` fields are absent when not given, never null),
/// and join the lines of doc-comment descriptions.
fn strip_null(v: &mut Value) {
    match v {
        Value::Object(obj) => {
            if let Some(Value::String(d)) = obj.get_mut("description") {
                *d = d.replace('\n', " ");
            }
            if let Some(Value::Array(types)) = obj.get_mut("type") {
                types.retain(|t| t != "null");
                if types.len() == 1 {
                    let t = types.remove(0);
                    obj.insert("type".into(), t);
                }
            }
            let is_null = |s: &Value| s.get("type").is_some_and(|t| t == "null");
            if let Some(Value::Array(any)) = obj.get_mut("anyOf")
                && any.iter().any(is_null)
            {
                any.retain(|s| !is_null(s));
                if any.len() == 1 {
                    let only = any.remove(0);
                    obj.remove("anyOf");
                    if let Value::Object(inner) = only {
                        merge(obj, inner);
                    }
                }
            }
            for x in obj.values_mut() {
                strip_null(x);
            }
        }
        Value::Array(items) => items.iter_mut().for_each(strip_null),
        _ => {}
    }
}

/// Merge `inner` into `outer`, keeping the outer keys (its description) on conflict.
fn merge(outer: &mut Map<String, Value>, inner: Map<String, Value>) {
    for (k, x) in inner {
        outer.entry(k).or_insert(x);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_section_and_choice_is_in_the_schema() {
        let s = schema();
        assert_eq!(s["$schema"], "https://json-schema.org/draft/2020-12/schema");
        assert_eq!(s["required"], json!(["assembly"]));
        assert_eq!(s["additionalProperties"], json!(false));
        for key in [
            "assembly",
            "study",
            "part",
            "move",
            "variation",
            "measure",
            "pretension",
            "mechanism",
            "sweep",
        ] {
            assert!(s["properties"][key].is_object(), "{key}");
        }
        let defs = &s["$defs"];
        assert_eq!(defs["FeatureKind"]["enum"], json!(raw::FEATURE_KINDS));
        assert_eq!(
            defs["ContactModel"]["enum"],
            json!(["rigid", "linear", "hertz"])
        );
        // Required keys of a struct, and no null anywhere.
        assert_eq!(
            defs["RawFeature"]["required"],
            json!(["name", "kind", "origin"])
        );
        assert!(!s.to_string().contains("\"null\""));
        assert!(
            !s.to_string().contains("\\n"),
            "descriptions are one line each"
        );
        // Every struct denies unknown keys, like the reader.
        for (name, d) in defs.as_object().unwrap() {
            if name.starts_with("Raw") {
                assert_eq!(d["additionalProperties"], json!(false), "{name}");
            }
        }
        // Each quantity states its dimension.
        let stroke = &defs["RawMechanism"]["properties"]["stroke"];
        assert_eq!(stroke["$ref"], "#/$defs/Length");
        assert!(stroke["description"].as_str().unwrap().contains("length"));
    }

    #[test]
    fn kind_tables_cover_exactly_the_valid_kinds() {
        let lists: [(&str, &[&str]); 6] = [
            ("RawFeature", raw::FEATURE_KINDS),
            ("RawTolerance", raw::TOLERANCE_KINDS),
            ("RawMove", raw::MOVE_KINDS),
            ("RawVariation", raw::VARIATION_KINDS),
            ("RawMeasure", raw::MEASURE_KINDS),
            ("RawContact", raw::CONTACT_MODELS),
        ];
        for (def, valid) in lists {
            let (_, _, kinds) = KIND_NEEDS.iter().find(|k| k.0 == def).unwrap();
            let names: Vec<&str> = kinds.iter().map(|k| k.0).collect();
            let mut a = names.clone();
            let mut b = valid.to_vec();
            a.sort_unstable();
            b.sort_unstable();
            assert_eq!(a, b, "{def}");
            // Every needed key is a property of the definition.
            let s = schema();
            for (_, needs) in kinds.iter() {
                for n in needs.iter() {
                    assert!(s["$defs"][def]["properties"][n].is_object(), "{def}.{n}");
                }
            }
        }
    }

    /// The reader's message for `text` (a file in `assemblies/`), or "" when it loads.
    fn reader_says(text: String) -> String {
        let path = std::path::Path::new("assemblies/sync_test.toml");
        match crate::input::parse(path, text) {
            Ok(_) => String::new(),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn every_listed_choice_is_accepted_by_the_reader() {
        // Each choice the schema lists reaches the reader's code for it and is not called
        // unknown (whatever else the minimal document lacks), while a choice outside the list
        // at the same place is: the lists and the reader agree.
        let read = |name: &str| std::fs::read_to_string(format!("assemblies/{name}")).unwrap();
        let (stack, flap, table2) = (
            read("linear_stack.toml"),
            read("fowler_flap.toml"),
            read("paper_table2.toml"),
        );
        let lid = r#"{ feature = "lid", kind = "profile", value = "0.10 mm", datums = "A" }"#;
        let check = |list: &[&str], unknown: &str, make: &dyn Fn(&str) -> String| {
            for v in list {
                let said = reader_says(make(v));
                assert!(!said.contains(unknown), "`{v}`: {said}");
            }
            let said = reader_says(make("zzz"));
            assert!(said.contains(unknown), "`zzz` should be unknown: {said}");
        };
        check(raw::FEATURE_KINDS, "unknown feature kind", &|k| {
            format!(
                "{stack}\n[[part]]\nname = \"extra\"\nfeature = [{{ name = \"f\", kind = \"{k}\", origin = \"0, 0, 0 mm\" }}]\n"
            )
        });
        check(raw::TOLERANCE_KINDS, "unknown tolerance kind", &|k| {
            stack.replace(lid, &lid.replace("\"profile\"", &format!("\"{k}\"")))
        });
        check(raw::DISTRIBUTIONS, "unknown distribution", &|d| {
            stack.replace(
                lid,
                &lid.replace("datums", &format!("dist = \"{d}\", datums")),
            )
        });
        check(raw::VARIATION_KINDS, "unknown variation kind", &|k| {
            format!("{stack}\n[[variation]]\nname = \"v\"\nkind = \"{k}\"\nvalue = 0\n")
        });
        check(raw::MOVE_KINDS, "unknown move kind", &|k| {
            format!("{stack}\n[[move]]\nkind = \"{k}\"\n")
        });
        check(raw::MEASURE_KINDS, "unknown measure kind", &|k| {
            format!("{stack}\n[[measure]]\nname = \"m2\"\nkind = \"{k}\"\n")
        });
        check(
            raw::MATERIAL_CONDITIONS,
            "unknown material condition",
            &|m| {
                flap.replacen(
                    "kind = \"position\"",
                    &format!("kind = \"position\", modifier = \"{m}\""),
                    1,
                )
            },
        );
        check(raw::MISALIGNMENT_OUTPUTS, "unknown output", &|o| {
            flap.replacen("output = \"offset\"", &format!("output = \"{o}\""), 1)
        });
        check(raw::CONTACT_MODELS, "unknown contact model", &|m| {
            table2.replace("model = \"rigid\"", &format!("model = \"{m}\""))
        });
    }

    #[test]
    fn distributions_are_those_the_reader_parses() {
        use crate::assembly::distribution::Shape;
        for d in raw::DISTRIBUTIONS {
            assert!(Shape::parse(d).is_ok(), "{d}");
        }
        let msg = Shape::parse("gamma").unwrap_err();
        assert!(
            msg.ends_with(&format!("valid: {}", raw::DISTRIBUTIONS.join(", "))),
            "{msg}"
        );
        // `empirical` is measured data's shape, the last of the list, never a `dist`.
        assert_eq!(Shape::ALL.last(), Some(&Shape::Empirical));
        assert_eq!(raw::DISTRIBUTIONS, &Shape::NAMES[..Shape::NAMES.len() - 1]);
        assert!(Shape::parse("empirical").is_err());
    }
}
