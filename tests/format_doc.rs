//! `docs/format.md`, the assembly format reference, is rendered here from the JSON Schema that
//! `flapstack schema` prints (itself derived from the reader's structs), with an example value of
//! each key taken from the shipped assemblies. The test fails when the committed file differs
//! from the rendering; `FLAPSTACK_REGENERATE_DOCS=1 cargo test --test format_doc` rewrites it.

use std::collections::BTreeSet;
use std::path::PathBuf;

use serde_json::Value;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The order the sections are documented in (the order of a typical file); any root key not
/// listed comes after them, so a new section is never left out.
const ROOT_ORDER: &[&str] = &[
    "assembly",
    "study",
    "part",
    "variation",
    "move",
    "measure",
    "pretension",
    "mechanism",
    "sweep",
    "$schema",
];

/// Value types shown by name in the tables and described once in their own table.
fn def_name(r: &str) -> &str {
    r.trim_start_matches("#/$defs/")
}

/// The first `$ref` in a property: directly, in its items or in any of its alternatives.
fn first_ref(v: &Value) -> Option<String> {
    if let Some(r) = v.get("$ref").and_then(Value::as_str) {
        return Some(def_name(r).to_string());
    }
    for key in ["items", "anyOf", "oneOf", "allOf"] {
        match v.get(key) {
            Some(Value::Array(a)) => {
                if let Some(r) = a.iter().find_map(first_ref) {
                    return Some(r);
                }
            }
            Some(x @ Value::Object(_)) => {
                if let Some(r) = first_ref(x) {
                    return Some(r);
                }
            }
            _ => {}
        }
    }
    None
}

fn is_object_def(defs: &Value, name: &str) -> bool {
    defs[name].get("properties").is_some()
}

/// A short type for a property: a value type's name, its choices, or the JSON type.
fn type_of(defs: &Value, p: &Value) -> String {
    let simple = |v: &Value| -> Option<String> {
        if let Some(r) = v.get("$ref").and_then(Value::as_str) {
            let n = def_name(r);
            let d = &defs[n];
            if let Some(e) = d.get("enum").and_then(Value::as_array) {
                let c: Vec<String> = e
                    .iter()
                    .filter_map(Value::as_str)
                    .map(|s| format!("`{s}`"))
                    .collect();
                return Some(format!("one of {}", c.join(", ")));
            }
            if is_object_def(defs, n) {
                return Some("table (below)".to_string());
            }
            return Some(value_type_label(n));
        }
        None
    };
    if let Some(s) = simple(p) {
        return s;
    }
    if let Some(Value::Array(alts)) = p.get("anyOf").or_else(|| p.get("oneOf")) {
        let parts: Vec<String> = alts
            .iter()
            .filter(|a| a.get("type") != Some(&Value::String("null".into())))
            .map(|a| type_of(defs, a))
            .collect();
        return parts.join(" or ");
    }
    let t = match p.get("type") {
        Some(Value::String(s)) => s.clone(),
        Some(Value::Array(a)) => a
            .iter()
            .filter_map(Value::as_str)
            .filter(|s| *s != "null")
            .collect::<Vec<_>>()
            .join(" or "),
        _ => String::new(),
    };
    if t == "array" {
        let inner = p.get("items").map(|i| type_of(defs, i)).unwrap_or_default();
        let n = match (
            p.get("minItems").and_then(Value::as_u64),
            p.get("maxItems").and_then(Value::as_u64),
        ) {
            (Some(a), Some(b)) if a == b => format!(" of {a}"),
            (Some(a), Some(b)) => format!(", {a} to {b}"),
            (Some(a), None) if a > 0 => format!(", at least {a}"),
            _ => String::new(),
        };
        return format!("list{n} of {inner}");
    }
    if let Some(e) = p.get("enum").and_then(Value::as_array) {
        let c: Vec<String> = e
            .iter()
            .filter_map(Value::as_str)
            .map(|s| format!("`{s}`"))
            .collect();
        return format!("one of {}", c.join(", "));
    }
    t
}

/// The name a value type is shown by (lower case words: `Length` -> `length`).
fn value_type_label(n: &str) -> String {
    let mut out = String::new();
    for (i, c) in n.chars().enumerate() {
        if c.is_uppercase() && i > 0 {
            out.push(' ');
        }
        out.extend(c.to_lowercase());
    }
    out
}

/// The default a description states: `(default X)`, `(..., default X)` or `; default X`.
fn default_of(desc: &str) -> String {
    let lower = desc.to_lowercase();
    let Some(i) = ["(default", ", default", "; default", "(defaults"]
        .iter()
        .filter_map(|p| lower.find(p).map(|i| i + p.len()))
        .min()
    else {
        return "-".to_string();
    };
    let rest = desc[i..].trim_start_matches([':', 's']).trim_start();
    let end = rest.find([')', ';']).unwrap_or(rest.len());
    let d = rest[..end].trim().trim_end_matches('.');
    if d.is_empty() {
        "-".to_string()
    } else {
        d.to_string()
    }
}

/// Keys required for some kinds only (`allOf` of `if kind = K then required`).
fn required_for_kinds(def: &Value) -> Vec<(String, Vec<String>)> {
    let mut out: Vec<(String, Vec<String>)> = Vec::new();
    for c in def
        .get("allOf")
        .and_then(Value::as_array)
        .into_iter()
        .flatten()
    {
        let kind = c["if"]["properties"]["kind"]["const"].as_str();
        let req = c["then"]["required"].as_array();
        if let (Some(kind), Some(req)) = (kind, req) {
            for k in req.iter().filter_map(Value::as_str) {
                match out.iter_mut().find(|(key, _)| key == k) {
                    Some((_, kinds)) => kinds.push(kind.to_string()),
                    None => out.push((k.to_string(), vec![kind.to_string()])),
                }
            }
        }
    }
    out
}

fn cell(s: &str) -> String {
    s.replace('|', "\\|").replace('\n', " ")
}

/// Example values: the first value of each dotted key path in the shipped assemblies, with
/// the file it comes from.
struct Examples {
    files: Vec<(String, toml::Value)>,
}

impl Examples {
    fn load() -> Self {
        let mut names: Vec<PathBuf> = Vec::new();
        for dir in ["assemblies", "assemblies/tutorial"] {
            for e in std::fs::read_dir(root().join(dir)).unwrap() {
                let p = e.unwrap().path();
                if p.extension().and_then(|x| x.to_str()) == Some("toml") {
                    names.push(p);
                }
            }
        }
        names.sort();
        let files = names
            .iter()
            .map(|p| {
                let text = std::fs::read_to_string(p).unwrap();
                let rel = p
                    .strip_prefix(root().join("assemblies"))
                    .unwrap()
                    .to_string_lossy()
                    .into_owned();
                (
                    rel,
                    toml::Value::Table(text.parse::<toml::Table>().unwrap()),
                )
            })
            .collect();
        Examples { files }
    }

    /// Every value at `path` (tables entered, arrays of tables searched element by element).
    fn find(&self, path: &[&str]) -> Option<(String, String)> {
        fn walk<'a>(v: &'a toml::Value, path: &[&str], out: &mut Vec<&'a toml::Value>) {
            match (path.split_first(), v) {
                (None, _) => out.push(v),
                (Some((k, rest)), toml::Value::Table(t)) => {
                    if let Some(x) = t.get(*k) {
                        walk(x, rest, out);
                    }
                }
                (Some(_), toml::Value::Array(a)) => {
                    for x in a {
                        if x.is_table() {
                            walk(x, path, out);
                        }
                    }
                }
                _ => {}
            }
        }
        for (name, t) in &self.files {
            let mut found = Vec::new();
            walk(t, path, &mut found);
            if let Some(v) = found.into_iter().find(|v| !v.is_table()) {
                let mut s = v.to_string();
                if s.chars().count() > 60 {
                    s = s.chars().take(57).collect::<String>() + "...";
                }
                return Some((s, name.clone()));
            }
        }
        None
    }
}

struct Renderer<'a> {
    defs: &'a Value,
    examples: Examples,
    out: String,
    seen: BTreeSet<String>,
}

impl Renderer<'_> {
    /// One table section: its heading, description, key table, then its sub-tables.
    fn section(&mut self, path: &[&str], array: bool, prop_desc: &str, def: &str) {
        self.seen.insert(def.to_string());
        let d = &self.defs[def];
        let dotted = path.join(".");
        let heading = if array {
            format!("[[{dotted}]]")
        } else {
            format!("[{dotted}]")
        };
        self.out.push_str(&format!("\n## `{heading}`\n\n"));
        let desc = if prop_desc.is_empty() {
            d.get("description").and_then(Value::as_str).unwrap_or("")
        } else {
            prop_desc
        };
        if !desc.is_empty() {
            self.out.push_str(&format!("{desc}\n\n"));
        }
        let required: Vec<&str> = d
            .get("required")
            .and_then(Value::as_array)
            .into_iter()
            .flatten()
            .filter_map(Value::as_str)
            .collect();
        let per_kind = required_for_kinds(d);
        self.out
            .push_str("| key | type / unit | required | default | meaning | example |\n");
        self.out.push_str("|---|---|---|---|---|---|\n");
        let props = d["properties"].as_object().unwrap();
        let mut subs: Vec<(String, bool, String, String)> = Vec::new();
        for (key, p) in props {
            let meaning = p.get("description").and_then(Value::as_str).unwrap_or("");
            let req = if required.contains(&key.as_str()) {
                "yes".to_string()
            } else if let Some((_, kinds)) = per_kind.iter().find(|(k, _)| k == key) {
                format!("for kind {}", kinds.join(", "))
            } else {
                "no".to_string()
            };
            let sub = first_ref(p).filter(|r| is_object_def(self.defs, r));
            let mut key_path: Vec<&str> = path.to_vec();
            key_path.push(key);
            let example = match &sub {
                Some(_) => "(below)".to_string(),
                None => self
                    .examples
                    .find(&key_path)
                    .map(|(v, f)| format!("`{}` ({f})", v.replace('`', "'")))
                    .unwrap_or_else(|| "-".to_string()),
            };
            self.out.push_str(&format!(
                "| `{key}` | {} | {req} | {} | {} | {} |\n",
                cell(&type_of(self.defs, p)),
                cell(&default_of(meaning)),
                cell(meaning),
                cell(&example)
            ));
            if let Some(r) = sub {
                let is_array = p.get("type").and_then(Value::as_str) == Some("array");
                subs.push((key.clone(), is_array, meaning.to_string(), r));
            }
        }
        for (key, is_array, meaning, r) in subs {
            let mut p: Vec<&str> = path.to_vec();
            p.push(&key);
            self.section(&p, is_array, &meaning, &r);
        }
    }
}

fn render() -> (String, BTreeSet<String>, Vec<String>) {
    let schema = flapstack::input::schema();
    let defs = &schema["$defs"];
    let mut r = Renderer {
        defs,
        examples: Examples::load(),
        out: String::new(),
        seen: BTreeSet::new(),
    };
    r.out.push_str(
        "# Assembly file format\n\n\
         Every key of an assembly file (TOML, or the same document as JSON), section by section.\n\
         This page is generated from the JSON Schema that `flapstack schema` prints, which is\n\
         derived from the reader's own structs, so it lists exactly the keys the reader accepts;\n\
         `cargo test --test format_doc` fails when it is out of date and\n\
         `FLAPSTACK_REGENERATE_DOCS=1 cargo test --test format_doc` rewrites it. Examples are the\n\
         first use of the key in the shipped files under `assemblies/`. Unknown keys are refused.\n\n\
         Quantities are strings with a unit (`\"0.27 mm\"`, `\"45 deg\"`, `\"5 kN\"`), converted to SI\n\
         when read. \"required: for kind X\" means the key is needed when `kind` is X (and is\n\
         refused or ignored for other kinds as its meaning says). See the README's Tutorial for a\n\
         walk through a file.\n",
    );
    let root_props = schema["properties"].as_object().unwrap();
    let mut order: Vec<&str> = ROOT_ORDER
        .iter()
        .copied()
        .filter(|k| root_props.contains_key(*k))
        .collect();
    for k in root_props.keys() {
        if !order.contains(&k.as_str()) {
            order.push(k);
        }
    }
    let mut plain: Vec<(String, String)> = Vec::new();
    for key in order {
        let p = &root_props[key];
        let desc = p.get("description").and_then(Value::as_str).unwrap_or("");
        match first_ref(p).filter(|d| is_object_def(defs, d)) {
            Some(d) => {
                let is_array = p.get("type").and_then(Value::as_str) == Some("array");
                r.section(&[key], is_array, desc, &d);
            }
            None => plain.push((key.to_string(), desc.to_string())),
        }
    }
    if !plain.is_empty() {
        r.out
            .push_str("\n## Other top-level keys\n\n| key | meaning |\n|---|---|\n");
        for (k, d) in &plain {
            r.out.push_str(&format!("| `{k}` | {} |\n", cell(d)));
        }
    }
    r.out
        .push_str("\n## Value types\n\n| type | written as |\n|---|---|\n");
    let mut value_types = Vec::new();
    for (name, d) in defs.as_object().unwrap() {
        if is_object_def(defs, name) || d.get("enum").is_some() {
            continue;
        }
        value_types.push(name.clone());
        let desc = d.get("description").and_then(Value::as_str).unwrap_or("");
        r.out.push_str(&format!(
            "| {} | {} |\n",
            value_type_label(name),
            cell(desc)
        ));
    }
    r.out.push_str(
        "\nChoices (`one of ...` above) are the only values accepted; a misspelt one is refused \
         with the valid list and the nearest name.\n",
    );
    (r.out, r.seen, value_types)
}

#[test]
fn format_doc_is_rendered_from_the_schema() {
    let (text, _, _) = render();
    let path = root().join("docs/format.md");
    if std::env::var_os("FLAPSTACK_REGENERATE_DOCS").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, &text).unwrap();
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        committed == text,
        "docs/format.md is out of date with the schema: run \
         FLAPSTACK_REGENERATE_DOCS=1 cargo test --test format_doc"
    );
}

#[test]
fn format_doc_covers_every_key_of_the_schema() {
    let schema = flapstack::input::schema();
    let defs = schema["$defs"].as_object().unwrap();
    let (text, seen, _) = render();
    for (name, d) in defs {
        let Some(props) = d.get("properties").and_then(Value::as_object) else {
            continue;
        };
        assert!(seen.contains(name), "{name} has no section");
        for key in props.keys() {
            assert!(
                text.contains(&format!("| `{key}` |")),
                "{name}.{key} missing"
            );
        }
    }
    for key in schema["properties"].as_object().unwrap().keys() {
        let shown = [
            format!("`[{key}]`"),
            format!("`[[{key}]]`"),
            format!("| `{key}` |"),
        ];
        assert!(
            shown.iter().any(|s| text.contains(s.as_str())),
            "top-level {key} missing"
        );
    }
    // Every choice of every `kind` is listed.
    for (name, d) in defs {
        for c in d
            .get("enum")
            .and_then(Value::as_array)
            .into_iter()
            .flatten()
        {
            let c = c.as_str().unwrap();
            assert!(
                text.contains(&format!("`{c}`")),
                "{name} choice {c} missing"
            );
        }
    }
}

#[test]
fn defaults_are_read_from_the_descriptions() {
    assert_eq!(
        default_of("Random seed (default 1; `--seed` overrides it)."),
        "1"
    );
    assert_eq!(default_of("Contact law (default rigid)."), "rigid");
    assert_eq!(default_of("Target (default: none)."), "none");
    assert_eq!(default_of("No default stated here"), "-");
    assert_eq!(default_of("A name."), "-");
}
