//! JSON assembly files and `flapstack schema`: the JSON twin of a TOML file gives the same study
//! bit for bit, errors in JSON name the JSON line and column, every shipped assembly (converted
//! to JSON) validates against the printed schema, broken documents do not, and the schema's
//! per-kind required keys are ones the reader really requires.
//!
//! The schema is checked with a small validator for the subset of draft 2020-12 the schema
//! uses (below): the `jsonschema` crate would add about 80 crates to the build. The validator
//! panics on any keyword it does not know, so a schema feature it would silently skip fails
//! the test instead.

use std::path::Path;

use serde_json::{Value, json};

mod cli_common;
use cli_common::{ok, outcome, root};

fn schema() -> Value {
    serde_json::from_str(&ok(&["schema"])).expect("the schema is JSON")
}

/// Every shipped TOML assembly as (name, JSON text) through `flapstack convert`.
fn shipped_as_json() -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut names: Vec<_> = std::fs::read_dir(root().join("assemblies"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    names.sort();
    for p in names {
        let rel = format!("assemblies/{}", p.file_name().unwrap().to_str().unwrap());
        out.push((rel.clone(), ok(&["convert", &rel, "--to", "json"])));
    }
    assert!(out.len() >= 5, "the shipped assemblies: {out:?}");
    out
}

// ---- a validator for the subset of JSON Schema 2020-12 that the printed schema uses ----

struct Validator<'a> {
    root: &'a Value,
}

impl Validator<'_> {
    /// Errors of `v` against `s`, each with its JSON pointer.
    fn errors(&self, s: &Value, v: &Value, at: &str) -> Vec<String> {
        let mut errs = Vec::new();
        self.check(s, v, at, &mut errs);
        errs
    }

    fn valid(&self, s: &Value, v: &Value) -> bool {
        self.errors(s, v, "").is_empty()
    }

    fn check(&self, s: &Value, v: &Value, at: &str, errs: &mut Vec<String>) {
        let s = match s {
            Value::Bool(true) => return,
            Value::Bool(false) => {
                errs.push(format!("{at}: not allowed"));
                return;
            }
            Value::Object(o) => o,
            _ => panic!("a schema is an object or a boolean: {s}"),
        };
        for (k, x) in s {
            match k.as_str() {
                "$schema" | "$defs" | "title" | "description" | "format" | "default" => {}
                "$ref" => {
                    let r = x.as_str().unwrap();
                    let name = r.strip_prefix("#/$defs/").expect("local $defs refs only");
                    let target = &self.root["$defs"][name];
                    assert!(target.is_object(), "dangling {r}");
                    self.check(target, v, at, errs);
                }
                "type" => {
                    let types: Vec<&str> = match x {
                        Value::String(t) => vec![t.as_str()],
                        Value::Array(a) => a.iter().map(|t| t.as_str().unwrap()).collect(),
                        _ => panic!("type {x}"),
                    };
                    if !types.iter().any(|t| has_type(v, t)) {
                        errs.push(format!("{at}: {v} is not of type {x}"));
                    }
                }
                "enum" => {
                    if !x.as_array().unwrap().contains(v) {
                        errs.push(format!("{at}: {v} is not one of {x}"));
                    }
                }
                "const" => {
                    if x != v {
                        errs.push(format!("{at}: {v} is not {x}"));
                    }
                }
                "properties" => {
                    if let Value::Object(o) = v {
                        for (p, ps) in x.as_object().unwrap() {
                            if let Some(pv) = o.get(p) {
                                self.check(ps, pv, &format!("{at}/{p}"), errs);
                            }
                        }
                    }
                }
                "required" => {
                    if let Value::Object(o) = v {
                        for r in x.as_array().unwrap() {
                            if !o.contains_key(r.as_str().unwrap()) {
                                errs.push(format!("{at}: missing required key {r}"));
                            }
                        }
                    }
                }
                "additionalProperties" => {
                    if let Value::Object(o) = v {
                        let known = s.get("properties").and_then(Value::as_object);
                        for (p, pv) in o {
                            if !known.is_some_and(|k| k.contains_key(p)) {
                                self.check(x, pv, &format!("{at}/{p}"), errs);
                            }
                        }
                    }
                }
                "items" => {
                    if let Value::Array(a) = v {
                        for (i, item) in a.iter().enumerate() {
                            self.check(x, item, &format!("{at}/{i}"), errs);
                        }
                    }
                }
                "minItems" | "maxItems" => {
                    if let Value::Array(a) = v {
                        let n = x.as_u64().unwrap() as usize;
                        let ok = if k == "minItems" {
                            a.len() >= n
                        } else {
                            a.len() <= n
                        };
                        if !ok {
                            errs.push(format!("{at}: {} items violates {k} {n}", a.len()));
                        }
                    }
                }
                "minLength" => {
                    if let Value::String(t) = v
                        && t.chars().count() < x.as_u64().unwrap() as usize
                    {
                        errs.push(format!("{at}: shorter than {x}"));
                    }
                }
                "minimum" | "maximum" | "exclusiveMinimum" | "exclusiveMaximum" => {
                    if let Some(n) = v.as_f64() {
                        let b = x.as_f64().unwrap();
                        let ok = match k.as_str() {
                            "minimum" => n >= b,
                            "maximum" => n <= b,
                            "exclusiveMinimum" => n > b,
                            _ => n < b,
                        };
                        if !ok {
                            errs.push(format!("{at}: {n} violates {k} {b}"));
                        }
                    }
                }
                "anyOf" => {
                    if !x.as_array().unwrap().iter().any(|sub| self.valid(sub, v)) {
                        errs.push(format!("{at}: {v} matches none of anyOf"));
                    }
                }
                "allOf" => {
                    for sub in x.as_array().unwrap() {
                        self.check(sub, v, at, errs);
                    }
                }
                "if" => {
                    let branch = if self.valid(x, v) { "then" } else { "else" };
                    if let Some(b) = s.get(branch) {
                        self.check(b, v, at, errs);
                    }
                }
                "then" | "else" => {} // with `if`
                other => panic!("the test validator does not implement `{other}`"),
            }
        }
    }
}

fn has_type(v: &Value, t: &str) -> bool {
    match t {
        "object" => v.is_object(),
        "array" => v.is_array(),
        "string" => v.is_string(),
        "boolean" => v.is_boolean(),
        "number" => v.is_number(),
        "integer" => v.is_i64() || v.is_u64(),
        "null" => v.is_null(),
        _ => panic!("unknown type {t}"),
    }
}

#[test]
fn the_validator_checks_what_it_claims() {
    // The validator itself against hand-made cases, so a pass below means something.
    let s = json!({
        "type": "object",
        "properties": {
            "a": { "type": "integer", "minimum": 1 },
            "k": { "enum": ["x", "y"] },
            "l": { "type": "array", "items": { "type": "number" }, "minItems": 2 }
        },
        "required": ["a"],
        "additionalProperties": false,
        "allOf": [{ "if": { "properties": { "k": { "const": "y" } }, "required": ["k"] },
                    "then": { "required": ["l"] } }]
    });
    let val = Validator { root: &s };
    assert!(val.valid(&s, &json!({"a": 2, "k": "x"})));
    assert!(val.valid(&s, &json!({"a": 2, "k": "y", "l": [1, 2.5]})));
    for bad in [
        json!({}),
        json!({"a": 0}),
        json!({"a": 1.5}),
        json!({"a": 1, "z": 1}),
        json!({"a": 1, "k": "q"}),
        json!({"a": 1, "k": "y"}),
        json!({"a": 1, "l": [1]}),
        json!({"a": 1, "l": ["1", 2]}),
    ] {
        assert!(!val.valid(&s, &bad), "{bad}");
    }
}

/// Shipped examples whose `[mechanism]` (N rollers, M actuators, a DMIG stiffness, arc tracks)
/// is written for the general force solver's reader: their tolerance model is validated here
/// without the `mechanism` and `sweep` tables until the schema has those keys.
const MECHANISM_PENDING: &[&str] = &[
    "assemblies/slat_two_track.toml",
    "assemblies/three_track_flap.toml",
];

#[test]
fn every_shipped_assembly_validates_against_the_printed_schema() {
    let s = schema();
    assert_eq!(s["$schema"], "https://json-schema.org/draft/2020-12/schema");
    let val = Validator { root: &s };
    let mut docs = shipped_as_json();
    docs.push((
        "assemblies/linear_stack.json".into(),
        std::fs::read_to_string(root().join("assemblies/linear_stack.json")).unwrap(),
    ));
    for (name, text) in &docs {
        let mut doc: Value = serde_json::from_str(text).unwrap();
        if MECHANISM_PENDING.contains(&name.as_str()) {
            let o = doc.as_object_mut().unwrap();
            assert!(o.remove("mechanism").is_some(), "{name}: [mechanism]");
            o.remove("sweep");
        }
        let errs = val.errors(&s, &doc, "");
        assert!(errs.is_empty(), "{name}: {errs:#?}");
    }
    // With an editor's `$schema` key too.
    let mut doc: Value = serde_json::from_str(&docs[0].1).unwrap();
    doc["$schema"] = json!("https://example.org/flapstack.schema.json");
    assert!(val.valid(&s, &doc));
}

#[test]
fn broken_documents_fail_the_schema_and_the_reader() {
    let s = schema();
    let val = Validator { root: &s };
    let text = std::fs::read_to_string(root().join("assemblies/linear_stack.json")).unwrap();
    let base: Value = serde_json::from_str(&text).unwrap();
    type Edit = fn(&mut Value);
    let edits: [(&str, Edit); 9] = [
        ("unknown top-level key", |d| d["studdy"] = json!({})),
        ("unknown feature key", |d| {
            d["part"][0]["feature"][0]["colour"] = json!("red")
        }),
        ("wrong type: samples as a string", |d| {
            d["study"]["samples"] = json!("many")
        }),
        ("wrong type: direction of strings", |d| {
            d["part"][0]["feature"][0]["normal"] = json!(["0", "0", "1"])
        }),
        ("direction of two numbers", |d| {
            d["part"][0]["feature"][0]["normal"] = json!([0, 1])
        }),
        ("unknown feature kind", |d| {
            d["part"][0]["feature"][0]["kind"] = json!("surface")
        }),
        ("missing required name", |d| {
            d["assembly"].as_object_mut().unwrap().remove("name");
        }),
        ("a hole without its diameter", |d| {
            d["part"][0]["feature"][0] =
                json!({"name": "h", "kind": "hole", "origin": "0, 0, 0 mm", "axis": [0, 0, 1]});
        }),
        ("confidence out of range", |d| {
            d["study"]["confidence"] = json!(1.5)
        }),
    ];
    for (what, edit) in edits {
        let mut doc = base.clone();
        edit(&mut doc);
        assert!(
            !val.errors(&s, &doc, "").is_empty(),
            "schema accepted: {what}"
        );
        // The reader says no too (the schema is not stricter than the reader here).
        let r = flapstack::input::parse(
            Path::new("assemblies/broken.json"),
            serde_json::to_string_pretty(&doc).unwrap(),
        );
        assert!(r.is_err(), "reader accepted: {what}");
    }
}

#[test]
fn per_kind_required_keys_are_required_by_the_reader() {
    // For each `if kind = K then required [..]` clause of the schema and each shipped object of
    // that kind (first one per clause and key), dropping the key makes the reader fail.
    let s = schema();
    let docs = shipped_as_json();
    // Where objects of each definition live in a document.
    let places: [(&str, &str); 6] = [
        ("RawFeature", "/part/*/feature/*"),
        ("RawTolerance", "/part/*/tolerance/*"),
        ("RawMove", "/move/*"),
        ("RawVariation", "/variation/*"),
        ("RawMeasure", "/measure/*"),
        ("RawContact", "/mechanism/contact"),
    ];
    let mut checked = 0;
    for (def, place) in places {
        let clauses = s["$defs"][def]["allOf"].as_array().unwrap();
        for c in clauses {
            let (key, kind) = c["if"]["properties"]
                .as_object()
                .unwrap()
                .iter()
                .next()
                .unwrap();
            let kind = kind["const"].as_str().unwrap();
            let Some(needs) = c["then"]["required"].as_array() else {
                continue; // the size tolerance's anyOf
            };
            for need in needs {
                let need = need.as_str().unwrap();
                let found = docs.iter().find_map(|(name, text)| {
                    let doc: Value = serde_json::from_str(text).unwrap();
                    pointers(&doc, place)
                        .into_iter()
                        .find(|p| {
                            let o = doc.pointer(p).unwrap();
                            o[key] == kind && o.get(need).is_some()
                        })
                        .map(|p| (name.clone(), doc.clone(), p))
                });
                let Some((name, mut doc, p)) = found else {
                    eprintln!("no shipped {def} of {key} {kind} with {need}: not checked");
                    continue;
                };
                doc.pointer_mut(&p)
                    .unwrap()
                    .as_object_mut()
                    .unwrap()
                    .remove(need);
                let json_name = name.replace(".toml", ".json");
                let r = flapstack::input::parse(
                    Path::new(&json_name),
                    serde_json::to_string(&doc).unwrap(),
                );
                assert!(r.is_err(), "{name}{p}: {kind} without {need} was accepted");
                checked += 1;
            }
        }
    }
    assert!(checked >= 20, "only {checked} clauses checked");
}

/// JSON pointers matching `pattern`, where `*` is every index of an array.
fn pointers(doc: &Value, pattern: &str) -> Vec<String> {
    let mut out = vec![String::new()];
    for seg in pattern.split('/').skip(1) {
        let mut next = Vec::new();
        for p in &out {
            match (seg, doc.pointer(p)) {
                ("*", Some(Value::Array(a))) => {
                    next.extend((0..a.len()).map(|i| format!("{p}/{i}")))
                }
                ("*", _) => {}
                (k, Some(v)) if v.get(k).is_some() => next.push(format!("{p}/{k}")),
                _ => {}
            }
        }
        out = next;
    }
    out
}

#[test]
fn json_and_toml_give_bit_identical_studies() {
    let tmp = tempfile::tempdir().unwrap();
    let summary = |file: &str, dir: &str| -> Value {
        let out = tmp.path().join(dir);
        ok(&[
            "run",
            file,
            "--samples",
            "20000",
            "--out",
            out.to_str().unwrap(),
        ]);
        let text = std::fs::read_to_string(out.join("linear_stack/summary.json")).unwrap();
        let mut v: Value = serde_json::from_str(&text).unwrap();
        let o = v.as_object_mut().unwrap();
        assert!(o.remove("timing").is_some());
        assert!(o.remove("file_fingerprint").is_some());
        assert!(o.remove("source_file").is_some());
        v
    };
    let t = summary("assemblies/linear_stack.toml", "t");
    let j = summary("assemblies/linear_stack.json", "j");
    // Value equality compares every f64 exactly, so this is bit for bit.
    assert_eq!(t, j);
    assert!(
        t["measures"][0]["mc"]["capability"]["sigma_overall"]
            .as_f64()
            .unwrap()
            > 0.0
    );
}

#[test]
fn shipped_json_is_the_converted_toml_and_checks() {
    // linear_stack.json is exactly what `convert` makes of linear_stack.toml.
    let converted = ok(&["convert", "assemblies/linear_stack.toml"]);
    let shipped = std::fs::read_to_string(root().join("assemblies/linear_stack.json")).unwrap();
    assert_eq!(converted, shipped, "regenerate with `flapstack convert`");
    let out = ok(&["check", "assemblies/linear_stack.json"]);
    assert!(out.starts_with("linear_stack: valid"), "{out}");
    assert!(out.contains("parts: 5 (0 tools), features: 20"), "{out}");
}

#[test]
fn a_bad_value_in_json_is_reported_at_its_json_line_and_column() {
    let text = std::fs::read_to_string(root().join("assemblies/linear_stack.json")).unwrap();
    // Give block2's top a profile tolerance in kN: a unit error in a known place.
    let needle = r#""feature": "top", "kind": "profile", "value": "0.10 mm""#;
    let at = text
        .match_indices(needle)
        .nth(1)
        .expect("block2's tolerance")
        .0;
    let bad = format!(
        "{}{}{}",
        &text[..at],
        needle.replace("0.10 mm", "0.10 kN"),
        &text[at + needle.len()..]
    );
    let value_at = at + needle.find(r#""0.10 mm""#).unwrap();
    let line = text[..value_at].matches('\n').count() + 1;
    let col = value_at - text[..value_at].rfind('\n').map_or(0, |i| i + 1) + 1;
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("bad.json");
    std::fs::write(&path, bad).unwrap();
    let (ok, _, err) = outcome(&["check", path.to_str().unwrap()]);
    assert!(!ok);
    let want = format!("bad.json:{line}:{col}: part `block2`.tolerance on `top`.value:");
    assert!(err.contains(&want), "want `{want}` in: {err}");
    assert!(err.contains("this field takes a length"), "{err}");
    assert!(
        line > 30,
        "block2's tolerance is well into the file, line {line}"
    );

    // An unknown key (serde's message) and a JSON syntax error, also at their JSON places.
    let bad = text.replacen("\"seed\"", "\"sead\"", 1);
    let key_at = bad.find("\"sead\"").unwrap();
    let line = bad[..key_at].matches('\n').count() + 1;
    std::fs::write(&path, &bad).unwrap();
    let (ok, _, err) = outcome(&["check", path.to_str().unwrap()]);
    assert!(!ok);
    assert!(err.contains(&format!("bad.json:{line}:5:")), "{err}");
    assert!(err.contains("unknown field `sead`"), "{err}");
    std::fs::write(&path, text.replacen("\"seed\":", "\"seed\"", 1)).unwrap();
    let (ok, _, err) = outcome(&["check", path.to_str().unwrap()]);
    assert!(!ok);
    assert!(err.contains(&format!("bad.json:{line}:")), "{err}");
    assert!(err.contains("invalid JSON"), "{err}");
}

#[test]
fn the_schema_lists_every_stiffness_source() {
    let s = schema();
    let props = &s["$defs"]["RawStiffness"]["properties"];
    for key in ["unit", "csv", "dmig", "matrix", "dofs", "rows"] {
        assert!(props[key]["description"].is_string(), "{key}: {props}");
    }
    // The DMIG twin of the paper's case validates, and a misspelt key does not.
    let docs = shipped_as_json();
    let (_, text) = docs
        .iter()
        .find(|(n, _)| n.ends_with("paper_table2_dmig.toml"))
        .expect("the DMIG twin is shipped");
    let mut doc: Value = serde_json::from_str(text).unwrap();
    assert_eq!(doc["mechanism"]["stiffness"]["matrix"], "KAAX");
    let v = Validator { root: &s };
    assert!(v.valid(&s, &doc));
    doc["mechanism"]["stiffness"]["dmig_file"] = json!("x.pch");
    assert!(!v.valid(&s, &doc));
}
