//! Input errors and warnings that point into the file: path, line, column, field.

use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};

/// A position in an input file (1-based line and column).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location {
    /// The file.
    pub file: PathBuf,
    /// Line, 1-based (0 when unknown).
    pub line: usize,
    /// Column, 1-based (0 when unknown).
    pub column: usize,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.line == 0 {
            write!(f, "{}", self.file.display())
        } else {
            write!(f, "{}:{}:{}", self.file.display(), self.line, self.column)
        }
    }
}

/// Bad input: where it is, which field, and what would be valid.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{location}: {field}: {message}")]
pub struct InputError {
    /// Where in which file.
    pub location: Location,
    /// Dotted field path, e.g. `mechanism.stroke`.
    pub field: String,
    /// What is wrong and what is valid.
    pub message: String,
}

pub use crate::diagnostic::{InputWarning, Severity};

/// One source text and its name, to turn byte spans into line and column.
///
/// Spans normally index `text` itself. A JSON file is read through a TOML text generated from
/// it (`input::json`); its source carries the map from that TOML text back to the JSON, so the
/// spans the TOML reader reports still give the JSON line and column.
#[derive(Debug, Clone)]
pub struct Source {
    /// File path as given.
    pub file: PathBuf,
    /// Its text (the file as written, JSON or TOML).
    pub text: String,
    /// Spans index this generated text instead of `text` when set.
    offsets: Option<OffsetMap>,
}

/// Byte offsets of a generated text mapped back to the text it was generated from: pairs
/// (generated offset, original offset) at the start of every key and value, in increasing
/// order of the generated offset.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub(crate) struct OffsetMap {
    pairs: Vec<(usize, usize)>,
}

impl OffsetMap {
    /// Record that generated offset `generated` corresponds to original offset `original`.
    /// Calls come in non-decreasing order of `generated`.
    pub(crate) fn push(&mut self, generated: usize, original: usize) {
        self.pairs.push((generated, original));
    }

    /// Number of recorded pairs (to roll back a skipped value).
    pub(crate) fn len(&self) -> usize {
        self.pairs.len()
    }

    /// Drop the pairs recorded after the first `n`.
    pub(crate) fn truncate(&mut self, n: usize) {
        self.pairs.truncate(n);
    }

    /// The original offset of a generated one: the nearest recorded start at or before it,
    /// plus the distance from there (exact at every key and value start).
    pub(crate) fn original(&self, generated: usize) -> usize {
        let k = self.pairs.partition_point(|p| p.0 <= generated);
        match k.checked_sub(1).map(|i| self.pairs[i]) {
            Some((g, o)) => o + (generated - g),
            None => 0,
        }
    }
}

impl Source {
    /// A source from a path and its text.
    pub fn new(file: &Path, text: String) -> Source {
        Source {
            file: file.to_path_buf(),
            text,
            offsets: None,
        }
    }

    /// A source whose spans index a text generated from `text`, mapped back by `offsets`.
    pub(crate) fn with_offsets(file: &Path, text: String, offsets: OffsetMap) -> Source {
        Source {
            file: file.to_path_buf(),
            text,
            offsets: Some(offsets),
        }
    }

    /// Location of a byte offset (of the generated text, when there is one).
    pub fn location(&self, offset: usize) -> Location {
        let offset = match &self.offsets {
            Some(m) => m.original(offset),
            None => offset,
        };
        let mut offset = offset.min(self.text.len());
        while !self.text.is_char_boundary(offset) {
            offset -= 1;
        }
        let before = &self.text[..offset];
        let line = before.matches('\n').count() + 1;
        let line_start = before.rfind('\n').map(|i| i + 1).unwrap_or(0);
        let column = before[line_start..].chars().count() + 1;
        Location {
            file: self.file.clone(),
            line,
            column,
        }
    }

    /// Location of the start of a span.
    pub fn at(&self, span: &Range<usize>) -> Location {
        self.location(span.start)
    }

    /// Location of a 1-based line (column 1).
    pub fn line(&self, line: usize) -> Location {
        Location {
            file: self.file.clone(),
            line,
            column: 1,
        }
    }

    /// An error at a span.
    pub fn error(
        &self,
        span: &Range<usize>,
        field: &str,
        message: impl Into<String>,
    ) -> InputError {
        InputError {
            location: self.at(span),
            field: field.to_string(),
            message: message.into(),
        }
    }

    /// A warning (something to act on) at a span.
    pub fn warning(
        &self,
        span: &Range<usize>,
        field: &str,
        message: impl Into<String>,
    ) -> InputWarning {
        self.message(Severity::Warning, span, field, message)
    }

    /// A note (a fact about the input, nothing to act on) at a span.
    pub fn note(
        &self,
        span: &Range<usize>,
        field: &str,
        message: impl Into<String>,
    ) -> InputWarning {
        self.message(Severity::Note, span, field, message)
    }

    /// A message of `severity` at a span.
    pub fn message(
        &self,
        severity: Severity,
        span: &Range<usize>,
        field: &str,
        message: impl Into<String>,
    ) -> InputWarning {
        InputWarning {
            severity,
            location: self.at(span).to_string(),
            field: field.to_string(),
            message: message.into(),
        }
    }
}

pub use crate::diagnostic::nearest;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_and_column() {
        let s = Source::new(Path::new("a.toml"), "ab\ncde\nf".to_string());
        assert_eq!(s.location(0).line, 1);
        assert_eq!(s.location(4).line, 2);
        assert_eq!(s.location(4).column, 2);
        assert_eq!(s.location(7).to_string(), "a.toml:3:1");
    }

    #[test]
    fn mapped_offsets_land_in_the_original_text() {
        // Generated `x = 1` (offsets 0 and 4) from original `{"x":\n 1}` (offsets 1 and 7).
        let mut m = OffsetMap::default();
        m.push(0, 1);
        m.push(4, 7);
        let s = Source::with_offsets(Path::new("a.json"), "{\"x\":\n 1}".to_string(), m);
        assert_eq!(s.location(0).to_string(), "a.json:1:2");
        assert_eq!(s.location(4).to_string(), "a.json:2:2");
        // Past the last start: the same distance further, clamped to the text.
        assert_eq!(s.location(5).to_string(), "a.json:2:3");
        assert_eq!(s.location(99).column, 4);
    }

    #[test]
    fn nearest_name() {
        assert_eq!(nearest("strok", ["stroke", "steps"]), Some("stroke"));
        assert_eq!(nearest("zzzzzz", ["stroke", "steps"]), None);
    }
}
