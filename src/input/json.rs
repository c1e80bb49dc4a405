//! JSON assembly files, and TOML to JSON conversion.
//!
//! A JSON assembly is the natural JSON form of the same document as the TOML (tables are
//! objects, arrays of tables are arrays of objects, quantities stay strings). It is read through
//! the TOML path so it gets exactly the same structure, validation and messages: the JSON text
//! is checked by `serde_json`, then scanned by hand into an equivalent TOML text (one line per
//! top-level key, inline tables and arrays below, numbers copied verbatim), while an
//! [`OffsetMap`] records where each generated key and value starts in the JSON. The source keeps
//! the JSON text and that map, so every span the TOML reader reports turns into the JSON line
//! and column.
//!
//! JSON has `null` and TOML does not: a `null` is an error (leave the key out). A top-level
//! `"$schema"` key (which editors use to find the schema) is skipped.
//!
//! [`toml_to_json`] goes the other way, keeping the TOML document's key order.

use super::error::{InputError, OffsetMap, Source};

/// The TOML text equivalent to the JSON `src.text`, and the map from its offsets back to the
/// JSON text. Errors point into the JSON text.
pub(crate) fn json_to_toml(src: &Source) -> Result<(String, OffsetMap), InputError> {
    let text = src.text.as_str();
    // A byte order mark is accepted, as the TOML reader accepts it.
    let bom = if text.starts_with('\u{feff}') { 3 } else { 0 };
    if let Err(e) = serde_json::from_str::<serde::de::IgnoredAny>(&text[bom..]) {
        return Err(src.error(
            &(bom + syntax_offset(&text[bom..], &e)..0),
            "(syntax)",
            syntax_message(&e),
        ));
    }
    let mut s = Scanner {
        src,
        text: text.as_bytes(),
        pos: 0,
        out: String::with_capacity(text.len() + text.len() / 4),
        map: OffsetMap::default(),
        path: Vec::new(),
    };
    s.document()?;
    Ok((s.out, s.map))
}

/// Byte offset of a `serde_json` error: its line and its (byte, 1-based, just past the
/// offending byte) column.
fn syntax_offset(text: &str, e: &serde_json::Error) -> usize {
    let start = text
        .split_inclusive('\n')
        .take(e.line().saturating_sub(1))
        .map(str::len)
        .sum::<usize>();
    (start + e.column().saturating_sub(1)).min(text.len())
}

/// The `serde_json` message without its " at line L column C" suffix (the location says it).
fn syntax_message(e: &serde_json::Error) -> String {
    let full = e.to_string();
    let msg = match full.rfind(" at line ") {
        Some(i) => &full[..i],
        None => &full,
    };
    format!("invalid JSON: {msg}")
}

struct Scanner<'a> {
    src: &'a Source,
    text: &'a [u8],
    pos: usize,
    out: String,
    map: OffsetMap,
    /// Keys and indices down to the current value, for messages.
    path: Vec<String>,
}

impl Scanner<'_> {
    fn field(&self) -> String {
        let mut f = String::new();
        for p in &self.path {
            if p.starts_with('[') || f.is_empty() {
                f.push_str(p);
            } else {
                f.push('.');
                f.push_str(p);
            }
        }
        if f.is_empty() { "(document)".into() } else { f }
    }

    fn err(&self, at: usize, msg: impl Into<String>) -> InputError {
        self.src.error(&(at..at), &self.field(), msg)
    }

    fn ws(&mut self) {
        while self
            .text
            .get(self.pos)
            .is_some_and(|b| matches!(b, b' ' | b'\t' | b'\n' | b'\r'))
        {
            self.pos += 1;
        }
    }

    fn peek(&self) -> Option<u8> {
        self.text.get(self.pos).copied()
    }

    fn expect(&mut self, b: u8) -> Result<(), InputError> {
        self.ws();
        if self.peek() == Some(b) {
            self.pos += 1;
            Ok(())
        } else {
            Err(self.err(self.pos, format!("expected `{}`", b as char)))
        }
    }

    fn document(&mut self) -> Result<(), InputError> {
        // A byte order mark is accepted, as the TOML reader accepts it.
        if self.pos == 0 && self.text.starts_with("\u{feff}".as_bytes()) {
            self.pos = 3;
        }
        self.ws();
        if self.peek() != Some(b'{') {
            return Err(self.err(
                self.pos,
                "an assembly file in JSON is one object, `{\"assembly\": {...}, ...}`",
            ));
        }
        self.pos += 1;
        self.members(b'}', |s, key, top_key_at| {
            if key == "$schema" {
                // Editors' schema association: not part of the document.
                let (out_len, map_len) = (s.out.len(), s.map.len());
                s.value()?;
                s.out.truncate(out_len);
                s.map.truncate(map_len);
                return Ok(());
            }
            s.map.push(s.out.len(), top_key_at);
            s.out.push_str(&toml_string(key));
            s.out.push_str(" = ");
            s.value()?;
            s.out.push('\n');
            Ok(())
        })
    }

    /// The members of an object up to `close`, each handed to `member` with its key and the
    /// key's offset; the scanner stands on the value when `member` is called.
    fn members(
        &mut self,
        close: u8,
        mut member: impl FnMut(&mut Self, &str, usize) -> Result<(), InputError>,
    ) -> Result<(), InputError> {
        self.ws();
        if self.peek() == Some(close) {
            self.pos += 1;
            return Ok(());
        }
        loop {
            self.ws();
            let key_at = self.pos;
            let key = self.string_token()?;
            self.expect(b':')?;
            self.path.push(key.clone());
            member(self, &key, key_at)?;
            self.path.pop();
            self.ws();
            match self.peek() {
                Some(b',') => self.pos += 1,
                Some(c) if c == close => {
                    self.pos += 1;
                    return Ok(());
                }
                _ => return Err(self.err(self.pos, "expected `,` or `}`")),
            }
        }
    }

    fn value(&mut self) -> Result<(), InputError> {
        self.ws();
        let at = self.pos;
        if self.path.len() > MAX_DEPTH {
            return Err(self.err(
                at,
                format!(
                    "nested deeper than {MAX_DEPTH} levels; an assembly file nests a few levels \
                     (tables, arrays of tables, inline tables)"
                ),
            ));
        }
        self.map.push(self.out.len(), at);
        match self.peek() {
            Some(b'{') => {
                self.pos += 1;
                self.out.push('{');
                let mut first = true;
                self.members(b'}', |s, key, key_at| {
                    if !first {
                        s.out.push_str(", ");
                    }
                    first = false;
                    s.map.push(s.out.len(), key_at);
                    s.out.push_str(&toml_string(key));
                    s.out.push_str(" = ");
                    s.value()
                })?;
                self.out.push('}');
            }
            Some(b'[') => {
                self.pos += 1;
                self.out.push('[');
                self.ws();
                if self.peek() == Some(b']') {
                    self.pos += 1;
                } else {
                    let mut i = 0;
                    loop {
                        if i > 0 {
                            self.out.push_str(", ");
                        }
                        self.path.push(format!("[{i}]"));
                        self.value()?;
                        self.path.pop();
                        i += 1;
                        self.ws();
                        match self.peek() {
                            Some(b',') => self.pos += 1,
                            Some(b']') => {
                                self.pos += 1;
                                break;
                            }
                            _ => return Err(self.err(self.pos, "expected `,` or `]`")),
                        }
                    }
                }
                self.out.push(']');
            }
            Some(b'"') => {
                let s = self.string_token()?;
                self.out.push_str(&toml_string(&s));
            }
            Some(b't') if self.text[at..].starts_with(b"true") => {
                self.pos += 4;
                self.out.push_str("true");
            }
            Some(b'f') if self.text[at..].starts_with(b"false") => {
                self.pos += 5;
                self.out.push_str("false");
            }
            Some(b'n') => {
                return Err(self.err(
                    at,
                    "null has no TOML equivalent and no meaning here: leave the key out",
                ));
            }
            Some(b'-' | b'0'..=b'9') => {
                while self
                    .peek()
                    .is_some_and(|b| matches!(b, b'0'..=b'9' | b'-' | b'+' | b'.' | b'e' | b'E'))
                {
                    self.pos += 1;
                }
                // JSON numbers are TOML numbers as written: integers stay integers, and
                // `1.5`, `1e-3`, `2.5E+4` are TOML floats.
                let token = std::str::from_utf8(&self.text[at..self.pos])
                    .map_err(|_| self.err(at, "malformed number"))?;
                self.out.push_str(token);
            }
            _ => return Err(self.err(at, "expected a value")),
        }
        Ok(())
    }

    /// A JSON string token at the cursor, decoded.
    fn string_token(&mut self) -> Result<String, InputError> {
        let at = self.pos;
        if self.peek() != Some(b'"') {
            return Err(self.err(at, "expected a string"));
        }
        let mut i = at + 1;
        while i < self.text.len() && self.text[i] != b'"' {
            i += if self.text[i] == b'\\' { 2 } else { 1 };
        }
        if i >= self.text.len() {
            return Err(self.err(at, "unterminated string"));
        }
        self.pos = i + 1;
        let token = std::str::from_utf8(&self.text[at..self.pos])
            .map_err(|_| self.err(at, "a string is not valid UTF-8"))?;
        serde_json::from_str::<String>(token).map_err(|e| self.err(at, syntax_message(&e)))
    }
}

/// A TOML basic string (also a quoted key) holding `s`.
fn toml_string(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if (c as u32) < 0x20 || c as u32 == 0x7f => {
                out.push_str(&format!("\\u{:04X}", c as u32));
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// A JSON value in document order (for writing).
enum Json {
    Str(String),
    Int(i64),
    Float(f64),
    Bool(bool),
    Arr(Vec<Json>),
    Obj(Vec<(String, Json)>),
}

/// The JSON form of a TOML assembly text, keys in the order the TOML document gives them,
/// pretty-printed (short objects and arrays on one line). Errors point into the TOML text.
pub(crate) fn toml_to_json(src: &Source) -> Result<String, InputError> {
    let doc = toml::de::DeTable::parse(&src.text).map_err(|e| {
        let span = e.span().unwrap_or(0..0);
        src.error(&span, "(syntax)", e.message().trim().to_string())
    })?;
    let root = table(src, doc.get_ref(), "")?;
    let mut out = String::new();
    write(&root, 0, &mut out);
    out.push('\n');
    Ok(out)
}

fn table(src: &Source, t: &toml::de::DeTable<'_>, path: &str) -> Result<Json, InputError> {
    let mut entries: Vec<_> = t.iter().collect();
    entries.sort_by_key(|(k, _)| k.span().start);
    let mut out = Vec::with_capacity(entries.len());
    for (k, v) in entries {
        let key = k.get_ref().to_string();
        let p = if path.is_empty() {
            key.clone()
        } else {
            format!("{path}.{key}")
        };
        out.push((key, value(src, v, &p)?));
    }
    Ok(Json::Obj(out))
}

/// The deepest nesting of objects and arrays read (the recursion of the reader is bounded, so a
/// hostile file gets a message, not a stack overflow).
const MAX_DEPTH: usize = 64;

fn value(
    src: &Source,
    v: &toml::Spanned<toml::de::DeValue<'_>>,
    path: &str,
) -> Result<Json, InputError> {
    use toml::de::DeValue;
    let bad = |msg: &str| src.error(&v.span(), path, msg.to_string());
    Ok(match v.get_ref() {
        DeValue::String(s) => Json::Str(s.to_string()),
        DeValue::Integer(i) => Json::Int(
            i64::from_str_radix(i.as_str(), i.radix())
                .map_err(|_| bad("integer out of the 64-bit range"))?,
        ),
        DeValue::Float(f) => {
            let x: f64 = f.as_str().parse().map_err(|_| bad("malformed float"))?;
            if !x.is_finite() {
                return Err(bad("JSON has no inf or nan"));
            }
            Json::Float(x)
        }
        DeValue::Boolean(b) => Json::Bool(*b),
        DeValue::Datetime(_) => return Err(bad("an assembly file has no dates")),
        DeValue::Array(a) => Json::Arr(
            a.iter()
                .enumerate()
                .map(|(i, x)| value(src, x, &format!("{path}[{i}]")))
                .collect::<Result<_, _>>()?,
        ),
        DeValue::Table(t) => table(src, t, path)?,
    })
}

/// Widest line written on one line, in characters including the indent.
const WIDTH: usize = 100;

fn compact(v: &Json, out: &mut String) {
    match v {
        Json::Str(s) => out.push_str(&serde_json::Value::from(s.as_str()).to_string()),
        Json::Int(i) => out.push_str(&i.to_string()),
        // serde_json writes the shortest text that reads back to the same f64, and always
        // with a `.` or an exponent, so a float stays a float.
        Json::Float(x) => out.push_str(&serde_json::Value::from(*x).to_string()),
        Json::Bool(b) => out.push_str(if *b { "true" } else { "false" }),
        Json::Arr(items) => {
            out.push('[');
            for (i, x) in items.iter().enumerate() {
                if i > 0 {
                    out.push_str(", ");
                }
                compact(x, out);
            }
            out.push(']');
        }
        Json::Obj(m) => {
            out.push('{');
            for (i, (k, x)) in m.iter().enumerate() {
                if i > 0 {
                    out.push_str(", ");
                }
                compact(&Json::Str(k.clone()), out);
                out.push_str(": ");
                compact(x, out);
            }
            out.push('}');
        }
    }
}

/// Pretty JSON: the document and its sections expanded, anything deeper on one line when it
/// fits in [`WIDTH`].
fn write(v: &Json, depth: usize, out: &mut String) {
    let mut one = String::new();
    compact(v, &mut one);
    let fits = depth >= 2 && 2 * depth + one.chars().count() <= WIDTH;
    let pad = |d: usize| "  ".repeat(d);
    match v {
        Json::Arr(items) if !fits && !items.is_empty() => {
            out.push_str("[\n");
            for (i, x) in items.iter().enumerate() {
                out.push_str(&pad(depth + 1));
                write(x, depth + 1, out);
                out.push_str(if i + 1 < items.len() { ",\n" } else { "\n" });
            }
            out.push_str(&pad(depth));
            out.push(']');
        }
        Json::Obj(m) if !fits && !m.is_empty() => {
            out.push_str("{\n");
            for (i, (k, x)) in m.iter().enumerate() {
                out.push_str(&pad(depth + 1));
                compact(&Json::Str(k.clone()), out);
                out.push_str(": ");
                write(x, depth + 1, out);
                out.push_str(if i + 1 < m.len() { ",\n" } else { "\n" });
            }
            out.push_str(&pad(depth));
            out.push('}');
        }
        _ => out.push_str(&one),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn toml_of(json: &str) -> Result<(String, OffsetMap), InputError> {
        json_to_toml(&Source::new(Path::new("t.json"), json.to_string()))
    }

    #[test]
    fn json_becomes_the_same_toml_document() {
        let json = r#"{"$schema": "x", "a": {"n": "s\"\u00e9\n", "i": -3, "f": 1.5e-3, "b": true},
            "l": [{"k": [1, 2.0]}, {}], "e": []}"#;
        let (t, _) = toml_of(json).unwrap();
        let got: toml::Table = toml::from_str(&t).unwrap();
        let want: toml::Table = toml::from_str(
            "e = []\nl = [{ k = [1, 2.0] }, {}]\n[a]\nn = \"s\\\"\u{e9}\\n\"\ni = -3\nf = 1.5e-3\nb = true\n",
        )
        .unwrap();
        assert_eq!(got, want);
        // Integers stay integers and floats floats.
        assert!(got["a"]["i"].is_integer() && got["a"]["f"].is_float());
        assert!(got["l"][0]["k"][0].is_integer() && got["l"][0]["k"][1].is_float());
    }

    #[test]
    fn spans_map_back_to_json_lines() {
        let json = "{\n  \"a\": {\n    \"n\": 5,\n    \"m\": \"x\"\n  }\n}\n";
        let (t, map) = toml_of(json).unwrap();
        // The generated text puts `5` and `"x"` somewhere on its first line; both map back.
        let five = t.find('5').unwrap();
        let x = t.find("\"x\"").unwrap();
        let src = Source::with_offsets(Path::new("t.json"), json.to_string(), map);
        assert_eq!(src.location(five).to_string(), "t.json:3:10");
        assert_eq!(src.location(x).to_string(), "t.json:4:10");
    }

    #[test]
    fn null_and_syntax_errors_point_into_the_json() {
        let e = toml_of("{\n \"a\": {\"b\": null}}").unwrap_err();
        assert_eq!((e.location.line, e.location.column), (2, 13));
        assert_eq!(e.field, "a.b");
        let e = toml_of("{\n \"a\": 1,\n \"b\" 2}").unwrap_err();
        assert_eq!((e.location.line, e.location.column), (3, 6));
        assert!(
            e.message.starts_with("invalid JSON: expected `:`"),
            "{}",
            e.message
        );
        let e = toml_of("[1]").unwrap_err();
        assert_eq!(e.location.line, 1);
    }

    #[test]
    fn toml_to_json_keeps_document_order_and_reads_back_equal() {
        let text = "[z]\nname = \"n\"\nb = 1_000\nf = 0.1\n\n[[p]]\nk = \"x\"\n[[p]]\nk = \"y\"\n";
        let src = Source::new(Path::new("t.toml"), text.to_string());
        let j = toml_to_json(&src).unwrap();
        assert!(j.find("\"z\"").unwrap() < j.find("\"p\"").unwrap(), "{j}");
        assert!(
            j.find("\"name\"").unwrap() < j.find("\"b\"").unwrap(),
            "{j}"
        );
        let back = json_to_toml(&Source::new(Path::new("t.json"), j))
            .unwrap()
            .0;
        let a: toml::Table = toml::from_str(text).unwrap();
        let b: toml::Table = toml::from_str(&back).unwrap();
        assert_eq!(a, b);
    }
}
