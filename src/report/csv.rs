//! CSV through a real CSV writer (RFC 4180 quoting of commas, quotes and line breaks), with
//! text cells that a spreadsheet would read as a formula neutralised.

use std::borrow::Cow;
use std::io::Write;

/// A CSV writer into `w`: quotes exactly the fields that need it, `\n` line ends.
pub fn writer<W: Write>(w: W) -> csv::Writer<W> {
    csv::WriterBuilder::new()
        .terminator(csv::Terminator::Any(b'\n'))
        .from_writer(w)
}

/// A text cell: one starting with `=`, `+`, `-`, `@`, a tab or a carriage return (what a
/// spreadsheet evaluates as a formula) gets a leading `'`, which spreadsheets show as text.
/// Numbers are written as they are, never through this.
pub fn text(s: &str) -> Cow<'_, str> {
    match s.as_bytes().first() {
        Some(b'=' | b'+' | b'-' | b'@' | b'\t' | b'\r') => Cow::Owned(format!("'{s}")),
        _ => Cow::Borrowed(s),
    }
}

/// The bytes of a finished in-memory writer (writing into a `Vec` cannot fail).
pub fn into_bytes(w: csv::Writer<Vec<u8>>) -> Vec<u8> {
    w.into_inner()
        .unwrap_or_else(|e| e.into_inner().get_ref().clone())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hostile_text_stays_in_its_cell() {
        let mut w = writer(Vec::new());
        w.write_record(["a,b", "say \"hi\"", "two\nlines", &text("=1+1"), "-3.5"])
            .unwrap();
        w.write_record([text("@SUM(A1)").as_ref(), "x", "y", "z", "w"])
            .unwrap();
        let bytes = into_bytes(w);
        assert_eq!(
            String::from_utf8(bytes.clone()).unwrap(),
            "\"a,b\",\"say \"\"hi\"\"\",\"two\nlines\",'=1+1,-3.5\n'@SUM(A1),x,y,z,w\n"
        );
        // Read back by an independent reader: five cells per row, the text unchanged.
        let mut r = csv::ReaderBuilder::new()
            .has_headers(false)
            .from_reader(&bytes[..]);
        let rows: Vec<csv::StringRecord> = r.records().map(|r| r.unwrap()).collect();
        assert_eq!(rows.len(), 2);
        assert!(rows.iter().all(|r| r.len() == 5));
        assert_eq!(&rows[0][2], "two\nlines");
        assert_eq!(&rows[0][1], "say \"hi\"");
    }
}
