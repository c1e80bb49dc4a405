//! Minimal SVG writer: text escaping, coordinate formatting, element building and a text-width
//! estimate for layout.
//!
//! It exists so that every chart builds its markup through one place that guarantees well-formed
//! XML: every user string goes through [`escape_into`], every number through [`num`] (which never
//! writes `NaN` or `inf`), and every opened element is closed by [`Svg::finish`].

use std::fmt::Write as _;

use super::ticks::NumLabel;

/// Font stack written once on the root element; generic fallback so nothing is fetched.
pub(crate) const FONT_FAMILY: &str = "Helvetica, Arial, sans-serif";

/// Placeholder written inside element ids while rendering; replaced by a content hash at the end
/// so that several charts inlined into one HTML page never share ids. `escape_into` turns this
/// character into U+FFFD in user text, so it can only come from the renderer.
pub(crate) const ID_PLACEHOLDER: char = '\u{1}';

/// True for characters allowed in XML 1.0 documents (the `Char` production).
fn is_xml_char(c: char) -> bool {
    matches!(c as u32, 0x20..=0xD7FF | 0xE000..=0xFFFD | 0x10000..=0x10_FFFF)
}

/// Appends `s` to `out` escaped for use in XML text or a double-quoted attribute value.
/// Tabs and line breaks become spaces; characters XML 1.0 forbids become U+FFFD.
pub(crate) fn escape_into(out: &mut String, s: &str) {
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\t' | '\n' | '\r' => out.push(' '),
            c if is_xml_char(c) => out.push(c),
            _ => out.push('\u{FFFD}'),
        }
    }
}

/// Escapes `s` for XML text or attribute values (see [`escape_into`]).
#[cfg(test)]
pub(crate) fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    escape_into(&mut out, s);
    out
}

/// Appends a pixel coordinate rounded to 0.01 px with trailing zeros removed.
/// Non-finite input (which callers filter out beforehand) is written as `0`, never `NaN`/`inf`.
pub(crate) fn push_num(out: &mut String, v: f64) {
    if !v.is_finite() {
        out.push('0');
        return;
    }
    let r = (v * 100.0).round() / 100.0;
    let start = out.len();
    // Writing to a String cannot fail.
    let _ = write!(out, "{r:.2}");
    while out.ends_with('0') {
        out.pop();
    }
    if out.ends_with('.') {
        out.pop();
    }
    if &out[start..] == "-0" {
        out.truncate(start);
        out.push('0');
    }
}

/// A pixel coordinate formatted like [`push_num`].
pub(crate) fn num(v: f64) -> String {
    let mut s = String::new();
    push_num(&mut s, v);
    s
}

/// Rough width in px of `s` at `font_px`, from DejaVu Sans advance widths (digits 0.64 em,
/// capitals about 0.72 em), the widest of the fonts the stack falls back to; Helvetica and
/// Arial are narrower, so boxes sized with this never clip text. Used for margins and legends.
pub(crate) fn text_width(s: &str, font_px: f64) -> f64 {
    let em: f64 = s
        .chars()
        .map(|c| match c {
            'i' | 'j' | 'l' | '.' | ',' | ':' | ';' | '\'' | '|' | '!' | 'I' => 0.3,
            ' ' => 0.32,
            'f' | 't' | 'r' | '(' | ')' | '[' | ']' | '-' | '/' => 0.4,
            'm' | 'M' | 'W' | '%' => 0.95,
            'w' => 0.82,
            '×' | '…' => 0.84,
            'A'..='Z' => 0.72,
            '0'..='9' => 0.64,
            _ => 0.6,
        })
        .sum();
    em * font_px
}

/// One element start tag being built: `<name key="value" ...`.
pub(crate) struct Tag {
    name: &'static str,
    buf: String,
}

impl Tag {
    /// Starts a tag named `name` (a fixed SVG element name).
    pub(crate) fn new(name: &'static str) -> Tag {
        let mut buf = String::with_capacity(64);
        buf.push('<');
        buf.push_str(name);
        Tag { name, buf }
    }

    /// Adds an attribute holding a renderer-made value that may contain [`ID_PLACEHOLDER`]
    /// (ids and `url(#...)` references). Never pass user text here.
    pub(crate) fn raw(mut self, key: &str, value: &str) -> Tag {
        self.buf.push(' ');
        self.buf.push_str(key);
        self.buf.push_str("=\"");
        self.buf.push_str(value);
        self.buf.push('"');
        self
    }

    /// Adds a numeric attribute formatted by [`push_num`].
    pub(crate) fn num(mut self, key: &str, v: f64) -> Tag {
        self.buf.push(' ');
        self.buf.push_str(key);
        self.buf.push_str("=\"");
        push_num(&mut self.buf, v);
        self.buf.push('"');
        self
    }

    /// Adds a `points` attribute (`x,y x,y ...`) for polylines and polygons.
    pub(crate) fn points(mut self, pts: &[(f64, f64)]) -> Tag {
        self.buf.push_str(" points=\"");
        for (i, &(x, y)) in pts.iter().enumerate() {
            if i > 0 {
                self.buf.push(' ');
            }
            push_num(&mut self.buf, x);
            self.buf.push(',');
            push_num(&mut self.buf, y);
        }
        self.buf.push('"');
        self
    }
}

/// An SVG document under construction; tracks open elements so the output is balanced.
pub(crate) struct Svg {
    out: String,
    open: Vec<&'static str>,
}

impl Svg {
    /// Starts an empty document (the caller opens the root `<svg>` element first).
    pub(crate) fn new() -> Svg {
        Svg {
            out: String::with_capacity(16 * 1024),
            open: Vec::new(),
        }
    }

    /// Writes `<tag .../>`.
    pub(crate) fn leaf(&mut self, t: Tag) {
        self.out.push_str(&t.buf);
        self.out.push_str("/>");
    }

    /// Writes `<tag ...>` and remembers to close it.
    pub(crate) fn open(&mut self, t: Tag) {
        self.out.push_str(&t.buf);
        self.out.push('>');
        self.open.push(t.name);
    }

    /// Closes the innermost open element (no-op if none is open).
    pub(crate) fn close(&mut self) {
        if let Some(name) = self.open.pop() {
            self.out.push_str("</");
            self.out.push_str(name);
            self.out.push('>');
        }
    }

    /// Writes `<tag ...>escaped text</tag>`.
    pub(crate) fn text(&mut self, t: Tag, content: &str) {
        self.out.push_str(&t.buf);
        self.out.push('>');
        escape_into(&mut self.out, content);
        self.out.push_str("</");
        self.out.push_str(t.name);
        self.out.push('>');
    }

    /// Writes a `<text>` element holding a number label: its text, an optional superscript
    /// exponent (a `tspan` raised by 0.45 em at 75 % size) and an optional plain suffix.
    pub(crate) fn label(&mut self, t: Tag, label: &NumLabel, font_px: f64) {
        self.out.push_str(&t.buf);
        self.out.push('>');
        escape_into(&mut self.out, &label.text);
        if let Some(sup) = &label.sup {
            let small = num(font_px * 0.75);
            let rise = num(font_px * 0.45);
            let _ = write!(self.out, "<tspan dy=\"-{rise}\" font-size=\"{small}\">");
            escape_into(&mut self.out, sup);
            self.out.push_str("</tspan>");
            if !label.suffix.is_empty() {
                let _ = write!(self.out, "<tspan dy=\"{rise}\">");
                escape_into(&mut self.out, &label.suffix);
                self.out.push_str("</tspan>");
            }
        } else {
            escape_into(&mut self.out, &label.suffix);
        }
        self.out.push_str("</text>");
    }

    /// Writes trusted, balanced markup as it is (a whole chart rendered by this module).
    pub(crate) fn markup(&mut self, s: &str) {
        self.out.push_str(s);
    }

    /// Closes every open element and returns the markup.
    pub(crate) fn finish(mut self) -> String {
        while !self.open.is_empty() {
            self.close();
        }
        self.out
    }
}

/// 64-bit FNV-1a hash (Fowler, Noll, Vo), used to derive deterministic element ids.
pub(crate) fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Replaces the id placeholder with a prefix derived from the document's own hash.
pub(crate) fn finalize_ids(doc: String) -> String {
    if !doc.contains(ID_PLACEHOLDER) {
        return doc;
    }
    let prefix = format!("fs{:012x}", fnv1a(doc.as_bytes()) >> 16);
    doc.replace(ID_PLACEHOLDER, &prefix)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_markup_and_forbidden_characters() {
        // XML 1.0 section 2.4 (character data) and 2.2 (Char production).
        assert_eq!(
            escape("a<b & \"c\" 'd' >"),
            "a&lt;b &amp; &quot;c&quot; &apos;d&apos; &gt;"
        );
        assert_eq!(escape("x\u{0}y\u{1}z\nw"), "x\u{FFFD}y\u{FFFD}z w");
        assert_eq!(escape("5-95 % µm ±"), "5-95 % µm ±");
    }

    #[test]
    fn numbers_are_rounded_and_never_non_finite() {
        assert_eq!(num(1.0), "1");
        assert_eq!(num(0.1 + 0.2), "0.3");
        assert_eq!(num(12.345_6), "12.35");
        assert_eq!(num(-0.001), "0");
        assert_eq!(num(-2.5), "-2.5");
        assert_eq!(num(f64::NAN), "0");
        assert_eq!(num(f64::INFINITY), "0");
    }

    #[test]
    fn fnv1a_matches_reference_vectors() {
        // Reference values from the FNV specification test suite (draft-eastlake-fnv).
        assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a(b"foobar"), 0x8594_4171_f739_67e8);
    }

    #[test]
    fn writer_balances_elements() {
        let mut s = Svg::new();
        s.open(Tag::new("svg").raw("a", "b"));
        s.open(Tag::new("g"));
        s.leaf(Tag::new("rect").num("x", 1.5));
        s.text(Tag::new("text"), "a&b");
        assert_eq!(
            s.finish(),
            "<svg a=\"b\"><g><rect x=\"1.5\"/><text>a&amp;b</text></g></svg>"
        );
    }
}
