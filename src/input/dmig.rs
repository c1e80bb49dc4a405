//! Nastran DMIG matrices: the stiffness an FE model exports (`EXTSEOUT(DMIGPCH)` punch files)
//! or a user writes by hand, read into a dense matrix over `GRID:COMPONENT` labels.
//!
//! Card formats, as Nastran reads them:
//! - small field: 8-column fields, field 1 in columns 1-8, data fields 2-9 in columns 9-72,
//!   columns 73-80 the continuation marker (ignored);
//! - large field: a card name ending in `*` (`DMIG*`), 16-column data fields (four per line,
//!   columns 9-72); a continuation line starting with `*` holds fields 6-9 of the same card;
//! - free field: fields separated by commas (a line with a comma is free field), at most 8
//!   data fields (4 when the name ends in `*`) and an optional continuation marker per line.
//!
//! A line whose field 1 is blank or starts with `+` or `*` continues the entry above it; lines
//! from `$` on are comments; tabs advance to the next multiple of 8 columns; `ENDDATA` ends
//! the file. Entries other than DMIG (and their continuations) are skipped.
//!
//! The header card `DMIG NAME 0 IFO TIN TOUT POLAR  NCOL` gives the form (IFO 6 symmetric, one
//! triangle or both, mirrored; IFO 1 square) and the type (TIN 1 real single, 2 real double;
//! complex 3 and 4 are refused). Column cards `DMIG NAME GJ CJ  G1 C1 A1 B1` continued by
//! `G2 C2 A2 B2 G3 C3 A3 B3` give the entries (row `Gi:Ci`, column `GJ:CJ`, value `Ai`; `Bi`,
//! the imaginary part, stays blank for a real matrix). Component 0 or blank is a scalar point.
//! Numbers take E or D exponents or Nastran's implicit exponent (`6.2925+7`, `-1.5-3`,
//! `.5+2`); values are read as written (a single-precision matrix is not rounded to `f32`).
//! Labels are sorted by grid, then component; an entry not given is zero.

use std::collections::HashMap;
use std::ops::Range;

use super::error::{InputError, Source};
use crate::mechanism::stiffness::{MAX_DOFS_WHY, MAX_MATRIX_DOFS};

/// A DMIG matrix read from a file: labels, dense values as written, and where each came from.
#[derive(Debug, Clone)]
pub struct DmigMatrix {
    /// The matrix name as written on its header card.
    pub name: String,
    /// The form: 6 (symmetric) or 1 (square).
    pub ifo: u8,
    /// The type: 1 (real single) or 2 (real double).
    pub tin: u8,
    /// DOF labels `GRID:COMPONENT`, sorted by grid then component, each with the span of its
    /// first mention in the file.
    pub labels: Vec<(String, Range<usize>)>,
    /// The dense matrix in label order, values as written (no unit applied).
    pub values: Vec<Vec<f64>>,
    /// The span of each entry's value field; an entry mirrored from the other triangle points
    /// at the value it was mirrored from, an entry not given at its column's card or, for an
    /// empty column, at the header.
    pub spans: Vec<Vec<Range<usize>>>,
}

/// Why a matrix could not be read.
#[derive(Debug, Clone, PartialEq)]
pub enum DmigError {
    /// Something in the file is wrong, at its location.
    Input(InputError),
    /// The file holds no DMIG matrix of that name; the names it does hold, in file order.
    NoSuchMatrix {
        /// The name asked for.
        name: String,
        /// The DMIG matrix names in the file.
        found: Vec<String>,
    },
}

impl DmigError {
    /// The message of a missing matrix (the caller places it at the reference to the matrix).
    pub fn missing_message(name: &str, found: &[String], file: &str) -> String {
        if found.is_empty() {
            format!("`{file}` has no DMIG entries, so no matrix `{name}`")
        } else {
            format!(
                "`{file}` has no DMIG matrix `{name}`; the matrices in it are: {}",
                found.join(", ")
            )
        }
    }
}

impl From<InputError> for DmigError {
    fn from(e: InputError) -> Self {
        DmigError::Input(e)
    }
}

/// One data field of a card.
#[derive(Debug, Clone)]
struct Field {
    /// The text, trimmed.
    text: String,
    /// Its span in the file (at the field's start when blank).
    span: Range<usize>,
    /// Field number on its card (2..=9).
    number: usize,
}

/// One entry: field 1 and its data fields in card order.
#[derive(Debug)]
struct Entry {
    /// Field 1, upper case, without the large-field `*`.
    card: String,
    /// Span of field 1.
    span: Range<usize>,
    /// Data fields from field 2 on; continuation cards follow at positions 8, 16, ...
    fields: Vec<Field>,
}

impl Entry {
    fn field(&self, pos: usize) -> Option<&Field> {
        self.fields.get(pos).filter(|f| !f.text.is_empty())
    }

    /// The span to blame for a missing field at `pos`: the field's place, or the card's end.
    fn place(&self, pos: usize) -> Range<usize> {
        match self.fields.get(pos) {
            Some(f) => f.span.clone(),
            None => self
                .fields
                .last()
                .map(|f| f.span.clone())
                .unwrap_or(self.span.clone()),
        }
    }
}

/// The kind of a physical line.
enum LineKind {
    Skip,
    Start { card: String, span: Range<usize> },
    Continue,
}

/// Split a line (comment removed) into field 1 and its data fields; `large` from field 1.
struct Line {
    first: (String, Range<usize>),
    data: Vec<(String, Range<usize>)>,
    large: bool,
}

/// Characters of a fixed-format line with tabs expanded, each with its byte offset.
fn columns(line: &str, start: usize) -> Vec<(char, usize)> {
    let mut out = Vec::with_capacity(line.len());
    for (i, c) in line.char_indices() {
        if c == '\t' {
            let n = 8 - out.len() % 8;
            out.extend(std::iter::repeat_n((' ', start + i), n));
        } else {
            out.push((c, start + i));
        }
    }
    out
}

/// The trimmed text of columns `a..b` (0-based) and its span.
fn slice(cols: &[(char, usize)], a: usize, b: usize, line_end: usize) -> (String, Range<usize>) {
    let part = &cols[a.min(cols.len())..b.min(cols.len())];
    let first = part.iter().position(|c| !c.0.is_whitespace());
    let last = part.iter().rposition(|c| !c.0.is_whitespace());
    match (first, last) {
        (Some(f), Some(l)) => {
            let text: String = part[f..=l].iter().map(|c| c.0).collect();
            let end = part[l].1 + part[l].0.len_utf8();
            (text, part[f].1..end)
        }
        _ => {
            let at = part.first().map(|c| c.1).unwrap_or(line_end);
            (String::new(), at..at)
        }
    }
}

fn split_line(src: &Source, line: &str, start: usize, field: &str) -> Result<Line, InputError> {
    if line.contains(',') {
        let mut parts = Vec::new();
        let mut pos = start;
        for p in line.split(',') {
            let lead = p.len() - p.trim_start().len();
            let t = p.trim();
            parts.push((t.to_string(), pos + lead..pos + lead + t.len()));
            pos += p.len() + 1;
        }
        let first = parts.remove(0);
        let large = first.0.ends_with('*');
        let per_line = if large { 4 } else { 8 };
        if parts.len() == per_line + 1 {
            parts.pop(); // the continuation marker
        } else if parts.len() > per_line + 1 {
            return Err(src.error(
                &parts[per_line + 1].1,
                field,
                format!(
                    "a free-field line holds field 1, {per_line} data fields and a continuation \
                     marker, this one has {} fields: continue the entry on a new line that \
                     starts with `,`",
                    parts.len() + 1
                ),
            ));
        }
        return Ok(Line {
            first,
            data: parts,
            large,
        });
    }
    let line_end = start + line.len();
    let cols = columns(line, start);
    if let Some(extra) = cols.iter().skip(80).find(|c| !c.0.is_whitespace()) {
        return Err(src.error(
            &(extra.1..extra.1 + 1),
            field,
            "a fixed-field card has 80 columns and this line has text beyond column 80: write \
             the entry in large field (`DMIG*`, 16-column fields) or free field (commas)",
        ));
    }
    let first = slice(&cols, 0, 8, line_end);
    let large = first.0.ends_with('*');
    let (n, w) = if large { (4, 16) } else { (8, 8) };
    let data = (0..n)
        .map(|k| slice(&cols, 8 + k * w, 8 + (k + 1) * w, line_end))
        .collect();
    Ok(Line { first, data, large })
}

/// Every DMIG entry of the text, with its fields in card order.
fn entries(src: &Source, field: &str) -> Result<Vec<Entry>, InputError> {
    let mut out: Vec<Entry> = Vec::new();
    // Whether the entry being continued is a DMIG one (continuations of others are skipped).
    let mut in_dmig = false;
    let mut any_entry = false;
    let mut offset = 0usize;
    for raw_line in src.text.split('\n') {
        let start = offset;
        offset += raw_line.len() + 1;
        let line = raw_line.trim_end_matches('\r');
        let line = match line.find('$') {
            Some(i) => &line[..i],
            None => line,
        };
        if line.trim().is_empty() {
            continue;
        }
        let l = split_line(src, line, start, field)?;
        let name = l.first.0.to_ascii_uppercase();
        let kind = if name.is_empty() || name.starts_with('+') || name.starts_with('*') {
            LineKind::Continue
        } else if name == "ENDDATA" {
            break;
        } else if name.starts_with("DMIG") && name.contains(char::is_whitespace) {
            return Err(src.error(
                &l.first.1,
                field,
                format!(
                    "`{}` in columns 1-8: fixed-field cards have 8-column fields (16 after \
                     `DMIG*`); align the fields to their columns or separate them with commas",
                    l.first.0
                ),
            ));
        } else if name.trim_end_matches('*') != "DMIG" {
            // Another bulk entry (or a case-control or executive line before the bulk data).
            any_entry = true;
            in_dmig = false;
            LineKind::Skip
        } else {
            LineKind::Start {
                card: name.trim_end_matches('*').to_string(),
                span: l.first.1.clone(),
            }
        };
        match kind {
            LineKind::Skip => {}
            LineKind::Start { card, span } => {
                any_entry = true;
                in_dmig = card == "DMIG";
                if in_dmig {
                    out.push(Entry {
                        card,
                        span,
                        fields: Vec::new(),
                    });
                    push_fields(out.last_mut().unwrap(), l);
                }
            }
            LineKind::Continue => {
                if !any_entry {
                    return Err(src.error(
                        &l.first.1,
                        field,
                        "a continuation line (field 1 blank or starting with `+` or `*`) with \
                         no entry before it",
                    ));
                }
                if in_dmig {
                    push_fields(out.last_mut().unwrap(), l);
                }
            }
        }
    }
    Ok(out)
}

fn push_fields(e: &mut Entry, l: Line) {
    // A small-field line starts a new card; a large-field line fills half of one.
    let align = if l.large { 4 } else { 8 };
    let per_line = align;
    let fill_to = |e: &mut Entry, n: usize, at: &Range<usize>| {
        while !e.fields.len().is_multiple_of(n) {
            let number = e.fields.len() % 8 + 2;
            e.fields.push(Field {
                text: String::new(),
                span: at.start..at.start,
                number,
            });
        }
    };
    fill_to(e, align, &l.first.1);
    let base = e.fields.len();
    let mut last = l.first.1.end..l.first.1.end;
    for k in 0..per_line {
        let (text, span) = l
            .data
            .get(k)
            .cloned()
            .unwrap_or((String::new(), last.clone()));
        last = span.end..span.end;
        e.fields.push(Field {
            text,
            span,
            number: (base + k) % 8 + 2,
        });
    }
}

/// Parse a Nastran real: `1.5`, `1.`, `.5`, `-2`, `1.5E+3`, `1.5D3`, `6.2925+7`, `-1.5-3`.
fn parse_real(text: &str) -> Option<f64> {
    let t = text.to_ascii_uppercase();
    let b = t.as_bytes();
    let mut i = 0;
    let mut norm = String::with_capacity(t.len() + 1);
    if i < b.len() && (b[i] == b'+' || b[i] == b'-') {
        norm.push(b[i] as char);
        i += 1;
    }
    let mut digits = 0;
    while i < b.len() && b[i].is_ascii_digit() {
        norm.push(b[i] as char);
        i += 1;
        digits += 1;
    }
    if i < b.len() && b[i] == b'.' {
        norm.push('.');
        i += 1;
        while i < b.len() && b[i].is_ascii_digit() {
            norm.push(b[i] as char);
            i += 1;
            digits += 1;
        }
    }
    if digits == 0 {
        return None;
    }
    if i < b.len() {
        norm.push('E');
        if b[i] == b'E' || b[i] == b'D' {
            i += 1;
            if i < b.len() && (b[i] == b'+' || b[i] == b'-') {
                norm.push(b[i] as char);
                i += 1;
            }
        } else if b[i] == b'+' || b[i] == b'-' {
            norm.push(b[i] as char);
            i += 1;
        } else {
            return None;
        }
        let exp_start = i;
        while i < b.len() && b[i].is_ascii_digit() {
            norm.push(b[i] as char);
            i += 1;
        }
        if i == exp_start || i != b.len() {
            return None;
        }
    }
    let norm = if norm.starts_with('.') || norm.starts_with("-.") || norm.starts_with("+.") {
        norm.replacen('.', "0.", 1)
    } else {
        norm
    };
    norm.parse().ok()
}

/// Parse a Nastran integer (digits with an optional sign).
fn parse_int(text: &str) -> Option<i64> {
    let digits = text.strip_prefix('+').unwrap_or(text);
    let digits_only = digits.strip_prefix('-').unwrap_or(digits);
    if digits_only.is_empty() || !digits_only.bytes().all(|c| c.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}

const REAL_FORMS: &str = "a real number such as 1.5, -2.E4, 1.0D-3 or 6.2925+7";

/// The reader of one matrix's cards.
struct Reader<'a> {
    src: &'a Source,
    field: &'a str,
    name: &'a str,
}

impl Reader<'_> {
    fn err(&self, f: &Field, what: &str, msg: String) -> InputError {
        self.src.error(
            &f.span,
            self.field,
            format!("DMIG `{}`, field {} ({what}): {msg}", self.name, f.number),
        )
    }

    fn required<'e>(&self, e: &'e Entry, pos: usize, what: &str) -> Result<&'e Field, InputError> {
        e.field(pos).ok_or_else(|| {
            self.src.error(
                &e.place(pos),
                self.field,
                format!(
                    "DMIG `{}`, field {} ({what}) is blank; it is required",
                    self.name,
                    pos % 8 + 2
                ),
            )
        })
    }

    fn int_in(
        &self,
        e: &Entry,
        pos: usize,
        what: &str,
        valid: &str,
        ok: impl Fn(i64) -> bool,
    ) -> Result<i64, InputError> {
        let f = self.required(e, pos, what)?;
        match parse_int(&f.text) {
            Some(v) if ok(v) => Ok(v),
            _ => Err(self.err(
                f,
                what,
                format!("`{}` is not valid; valid: {valid}", f.text),
            )),
        }
    }

    fn grid(&self, e: &Entry, pos: usize, what: &str) -> Result<u32, InputError> {
        self.int_in(
            e,
            pos,
            what,
            "a grid or scalar point id, 1 to 99999999",
            |v| (1..=99_999_999).contains(&v),
        )
        .map(|v| v as u32)
    }

    fn component(&self, e: &Entry, pos: usize, what: &str) -> Result<u8, InputError> {
        match e.field(pos) {
            None => Ok(0),
            Some(f) => match parse_int(&f.text) {
                Some(v @ 0..=6) => Ok(v as u8),
                _ => Err(self.err(
                    f,
                    what,
                    format!(
                        "`{}` is not a component; valid: 1 to 6 for a grid point, 0 or blank \
                         for a scalar point",
                        f.text
                    ),
                )),
            },
        }
    }
}

/// A value given in the file: row, column, value, span of the value field.
struct Given {
    row: (u32, u8),
    col: (u32, u8),
    value: f64,
    span: Range<usize>,
}

/// Read the DMIG matrix `name` (case-insensitive) from `src`; `field` names the input field in
/// messages (e.g. `mechanism.stiffness.dmig`).
pub fn read_matrix(src: &Source, name: &str, field: &str) -> Result<DmigMatrix, DmigError> {
    let all = entries(src, field)?;
    let mut found: Vec<String> = Vec::new();
    for e in &all {
        if let Some(n) = e.field(0)
            && !found.iter().any(|f| f.eq_ignore_ascii_case(&n.text))
        {
            found.push(n.text.clone());
        }
    }
    let mine: Vec<&Entry> = all
        .iter()
        .filter(|e| {
            e.field(0)
                .is_some_and(|n| n.text.eq_ignore_ascii_case(name))
        })
        .collect();
    if mine.is_empty() {
        return Err(DmigError::NoSuchMatrix {
            name: name.to_string(),
            found,
        });
    }
    let title = mine[0].field(0).map(|f| f.text.clone()).unwrap_or_default();
    let rd = Reader {
        src,
        field,
        name: &title,
    };
    debug_assert!(mine.iter().all(|e| e.card == "DMIG"));
    let is_header = |e: &Entry| e.field(1).is_some_and(|f| parse_int(&f.text) == Some(0));
    let headers: Vec<&&Entry> = mine.iter().filter(|e| is_header(e)).collect();
    let Some(header) = headers.first() else {
        return Err(src
            .error(
                &mine[0].span,
                field,
                format!(
                    "DMIG `{title}` has no header card (`DMIG {title} 0 IFO TIN TOUT POLAR  \
                     NCOL`, field 3 zero): it gives the form and type of the matrix"
                ),
            )
            .into());
    };
    if let Some(second) = headers.get(1) {
        let first_line = src.at(&header.span).line;
        return Err(src
            .error(
                &second.span,
                field,
                format!(
                    "DMIG `{title}` has a second header card (the first is on line {first_line})"
                ),
            )
            .into());
    }
    let ifo = rd.int_in(
        header,
        2,
        "IFO, the form",
        "6 (symmetric) or 1 (square)",
        |v| [1, 2, 6, 9].contains(&v),
    )?;
    if ifo == 2 || ifo == 9 {
        let f = header.field(2).unwrap();
        return Err(rd
            .err(
                f,
                "IFO, the form",
                format!(
                    "form {ifo} is a rectangular matrix; a stiffness is square: IFO 6 \
                     (symmetric) or 1 (square)"
                ),
            )
            .into());
    }
    let tin = rd.int_in(
        header,
        3,
        "TIN, the type",
        "1 (real single) or 2 (real double)",
        |v| (1..=4).contains(&v),
    )?;
    if tin > 2 {
        let f = header.field(3).unwrap();
        return Err(rd
            .err(
                f,
                "TIN, the type",
                format!(
                    "type {tin} is a complex matrix; a stiffness is real: TIN 1 (real single) \
                     or 2 (real double)"
                ),
            )
            .into());
    }
    if header.field(4).is_some() {
        rd.int_in(header, 4, "TOUT, the output type", "blank or 0 to 4", |v| {
            (0..=4).contains(&v)
        })?;
    }
    if header.field(5).is_some() {
        rd.int_in(header, 5, "POLAR", "blank, 0 or 1", |v| {
            (0..=1).contains(&v)
        })?;
    }
    if header.field(7).is_some() {
        rd.int_in(header, 7, "NCOL", "blank or a column count", |v| v >= 0)?;
    }

    let mut given: Vec<Given> = Vec::new();
    let mut first_seen: HashMap<(u32, u8), Range<usize>> = HashMap::new();
    let mut col_card: HashMap<(u32, u8), Range<usize>> = HashMap::new();
    let mut see = |dof: (u32, u8), span: &Range<usize>| {
        first_seen.entry(dof).or_insert_with(|| span.clone());
    };
    for e in mine.iter().filter(|e| !is_header(e)) {
        let gj = rd.grid(e, 1, "GJ, the column's grid")?;
        let cj = rd.component(e, 2, "CJ, the column's component")?;
        see((gj, cj), &e.fields[1].span);
        col_card.entry((gj, cj)).or_insert(e.fields[1].span.clone());
        if let Some(f) = e.field(3) {
            return Err(rd
                .err(
                    f,
                    "blank",
                    format!(
                        "`{}`: field 5 of a DMIG column card is blank; the entries start in \
                         field 6 (G1 C1 A1 B1)",
                        f.text
                    ),
                )
                .into());
        }
        let mut pos = 4;
        while pos < e.fields.len() {
            if (pos..pos + 4).all(|p| e.field(p).is_none()) {
                pos += 4;
                continue;
            }
            let g = rd.grid(e, pos, "G, the row's grid")?;
            let c = rd.component(e, pos + 1, "C, the row's component")?;
            let a = rd.required(e, pos + 2, "A, the value")?;
            let value = parse_real(&a.text).ok_or_else(|| {
                rd.err(
                    a,
                    "A, the value",
                    format!("`{}` is not a number; valid: {REAL_FORMS}", a.text),
                )
            })?;
            if !value.is_finite() {
                return Err(rd
                    .err(
                        a,
                        "A, the value",
                        format!("`{}` is beyond the range of a double", a.text),
                    )
                    .into());
            }
            if let Some(b) = e.field(pos + 3) {
                return Err(rd
                    .err(
                        b,
                        "B, the imaginary part",
                        format!(
                            "`{}`: the matrix is real (TIN {tin}), so B stays blank",
                            b.text
                        ),
                    )
                    .into());
            }
            see((g, c), &e.fields[pos].span);
            given.push(Given {
                row: (g, c),
                col: (gj, cj),
                value,
                span: a.span.clone(),
            });
            pos += 4;
        }
    }

    let mut dofs: Vec<(u32, u8)> = first_seen.keys().copied().collect();
    dofs.sort();
    let index: HashMap<(u32, u8), usize> = dofs.iter().enumerate().map(|(i, d)| (*d, i)).collect();
    let label = |d: (u32, u8)| format!("{}:{}", d.0, d.1);
    let n = dofs.len();
    if n > MAX_MATRIX_DOFS {
        return Err(src
            .error(
                &header.span,
                field,
                format!(
                    "DMIG `{title}` has {n} DOFs; at most {MAX_MATRIX_DOFS} are read: \
                     {MAX_DOFS_WHY}"
                ),
            )
            .into());
    }
    let mut values = vec![vec![0.0; n]; n];
    let mut spans = vec![vec![header.span.clone(); n]; n];
    for (c, d) in dofs.iter().enumerate() {
        if let Some(sp) = col_card.get(d) {
            for row in spans.iter_mut() {
                row[c] = sp.clone();
            }
        }
    }
    // Which given value set each entry: (index into `given`, mirrored?).
    let mut set: Vec<Vec<Option<(usize, bool)>>> = vec![vec![None; n]; n];
    let line_of = |sp: &Range<usize>| src.at(sp).line;
    for (k, g) in given.iter().enumerate() {
        let (r, c) = (index[&g.row], index[&g.col]);
        let mut targets = vec![(r, c, false)];
        if ifo == 6 && r != c {
            targets.push((c, r, true));
        }
        for (i, j, mirrored) in targets {
            if let Some((prev, prev_mirrored)) = set[i][j] {
                let p = &given[prev];
                if p.value.to_bits() != g.value.to_bits() {
                    let msg = if mirrored || prev_mirrored {
                        format!(
                            "symmetric (IFO 6) matrix: entry (row {}, column {}) is {} here but \
                             entry (row {}, column {}) is {} on line {}; a symmetric DMIG gives \
                             one triangle, or both equal (use IFO 1 for a matrix that is not \
                             exactly symmetric)",
                            label(g.row),
                            label(g.col),
                            g.value,
                            label(p.row),
                            label(p.col),
                            p.value,
                            line_of(&p.span)
                        )
                    } else {
                        format!(
                            "entry (row {}, column {}) is given twice: {} on line {} and {} here",
                            label(g.row),
                            label(g.col),
                            p.value,
                            line_of(&p.span),
                            g.value
                        )
                    };
                    return Err(src
                        .error(&g.span, field, format!("DMIG `{title}`: {msg}"))
                        .into());
                }
                if !prev_mirrored {
                    continue;
                }
            }
            set[i][j] = Some((k, mirrored));
            values[i][j] = g.value;
            spans[i][j] = g.span.clone();
        }
    }
    // An IFO 1 entry not given: point at its transpose when that one is given.
    for i in 0..n {
        for j in 0..n {
            if set[i][j].is_none()
                && let Some((k, _)) = set[j][i]
            {
                spans[i][j] = given[k].span.clone();
            }
        }
    }
    let labels = dofs
        .iter()
        .map(|d| (label(*d), first_seen[d].clone()))
        .collect();
    Ok(DmigMatrix {
        name: title,
        ifo: ifo as u8,
        tin: tin as u8,
        labels,
        values,
        spans,
    })
}

/// A readable list of the grids of `labels` (`GRID:COMPONENT`) with their components, e.g.
/// `101 (1, 3), 102 (1, 3), 201 (1)`; `None` when some label is not of that form.
pub fn grids_present<'a>(labels: impl IntoIterator<Item = &'a str>) -> Option<String> {
    let mut grids: Vec<(u32, Vec<u8>)> = Vec::new();
    for l in labels {
        let (g, c) = l.split_once(':')?;
        let (g, c): (u32, u8) = (g.parse().ok()?, c.parse().ok()?);
        match grids.iter_mut().find(|x| x.0 == g) {
            Some(x) => x.1.push(c),
            None => grids.push((g, vec![c])),
        }
    }
    grids.sort();
    Some(
        grids
            .iter()
            .map(|(g, cs)| {
                let mut cs = cs.clone();
                cs.sort();
                let cs: Vec<String> = cs.iter().map(|c| c.to_string()).collect();
                format!("{g} ({})", cs.join(", "))
            })
            .collect::<Vec<_>>()
            .join(", "),
    )
}

#[cfg(test)]
mod tests;
