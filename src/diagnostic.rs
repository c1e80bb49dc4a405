//! Messages about an input that do not stop it: warnings and notes, and the nearest valid name
//! for a misspelt one. Plain data, produced by the reader (`input/`) and carried by the study's
//! result, so the layers below the reader need nothing of it.

use std::fmt;

/// How much an input message asks of the user.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Severity {
    /// A fact about the input, nothing to act on (features passed from tools, a published
    /// table's rounding within its size, a free rotation kept at nominal): shown by `check`
    /// and in the report's input section, not before every command's output.
    Note,
    /// Something the user should act on (most often a slip in the file).
    Warning,
}

impl Severity {
    /// `note` or `warning`, as the terminal prefixes the message.
    pub fn label(self) -> &'static str {
        match self {
            Severity::Note => "note",
            Severity::Warning => "warning",
        }
    }
}

/// A usable input worth a message: a suspicious value with the figure that makes it
/// suspicious (a [`Severity::Warning`]), or a fact about the input (a [`Severity::Note`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct InputWarning {
    /// Note or warning.
    pub severity: Severity,
    /// Where (file:line:col).
    pub location: String,
    /// Dotted field path.
    pub field: String,
    /// What is suspicious (or the fact), with the figure.
    pub message: String,
}

impl InputWarning {
    /// Whether this is a note (a fact about the input, nothing to act on).
    pub fn is_note(&self) -> bool {
        self.severity == Severity::Note
    }
}

impl fmt::Display for InputWarning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}: {}", self.location, self.field, self.message)
    }
}

/// The closest of `candidates` to `name` by edit distance, if reasonably close.
pub fn nearest<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    let mut best: Option<(&str, usize)> = None;
    for c in candidates {
        let d = edit_distance(name, c);
        if best.is_none_or(|(_, bd)| d < bd) {
            best = Some((c, d));
        }
    }
    best.filter(|(c, d)| *d <= (c.len().max(name.len()) / 2).max(2))
        .map(|(c, _)| c)
}

fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for i in 1..=a.len() {
        let mut cur = vec![i; b.len() + 1];
        for j in 1..=b.len() {
            let cost = usize::from(a[i - 1] != b[j - 1]);
            cur[j] = (prev[j] + 1).min(cur[j - 1] + 1).min(prev[j - 1] + cost);
        }
        prev = cur;
    }
    prev[b.len()]
}
