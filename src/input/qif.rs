//! QIF 3.0 measurement results (ISO 23952): the measured values of one characteristic, one
//! per measured part.
//!
//! A characteristic is found by the `Name` of its `*CharacteristicItem` (under
//! `Characteristics/CharacteristicItems`); each `MeasurementResults` (one measured part) gives
//! the `Value` of the first characteristic measurement (`*CharacteristicMeasurement`, or
//! `*CharacteristicActual` as earlier drafts call it) whose `CharacteristicItemId` is that
//! item's id. The file's `FileUnits/PrimaryUnits` linear and angular conversion factors (to
//! metre and radian) come with the values, so the values keep the unit the file writes.

use std::ops::Range;
use std::path::Path;

use quick_xml::events::Event;
use quick_xml::reader::Reader;

use super::error::{InputError, Source};

/// The values of one characteristic and the file's unit factors to SI.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct QifValues {
    /// One value per measured part that has the characteristic, in file order.
    pub values: Vec<f64>,
    /// `LinearUnit` factor to metres, if the file gives one.
    pub linear: Option<f64>,
    /// `AngularUnit` factor to radians, if the file gives one.
    pub angular: Option<f64>,
}

/// Read characteristic `name` from the QIF file at `path`.
pub(crate) fn read_characteristic(
    src: &Source,
    at: &Range<usize>,
    field: &str,
    path: &Path,
    name: &str,
) -> Result<QifValues, InputError> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        src.error(
            at,
            &format!("{field}.qif"),
            format!("cannot read `{}`: {e}", path.display()),
        )
    })?;
    let qif = Source::new(path, text);
    parse(&qif, name)
}

/// One element being read, with the text it holds so far.
struct Open {
    name: String,
    id: Option<String>,
    text: String,
}

fn parse(qif: &Source, name: &str) -> Result<QifValues, InputError> {
    let mut reader = Reader::from_str(&qif.text);
    let mut stack: Vec<Open> = Vec::new();
    // Items: (item id, name).
    let mut items: Vec<(String, String)> = Vec::new();
    // Measurements: (part index, item id, value text, offset).
    let mut measured: Vec<(usize, String, String, usize)> = Vec::new();
    let mut parts = 0usize;
    let (mut linear, mut angular) = (None, None);
    // The item id and value of the measurement being read.
    let mut cur_item: Option<String> = None;
    let mut cur_value: Option<(String, usize)> = None;
    let bad = |pos: u64, e: String| {
        let p = (pos as usize).min(qif.text.len());
        qif.error(
            &(p..p),
            "QIF",
            format!("not a readable QIF (XML) document: {e}"),
        )
    };
    loop {
        let pos = reader.buffer_position() as usize;
        let ev = reader
            .read_event()
            .map_err(|e| bad(reader.error_position(), e.to_string()))?;
        match ev {
            Event::Start(e) => {
                let n = e.local_name().as_ref().to_owned();
                let id = e
                    .try_get_attribute("id")
                    .ok()
                    .flatten()
                    .map(|a| a.value.to_string());
                if n == "MeasurementResults" {
                    parts += 1;
                }
                stack.push(Open {
                    name: n,
                    id,
                    text: String::new(),
                });
            }
            Event::Text(t) => {
                if let Some(top) = stack.last_mut() {
                    top.text.push_str(&t.xml10_content());
                }
            }
            Event::End(_) => {
                let Some(el) = stack.pop() else { continue };
                let parent = stack.last().map(|p| p.name.as_str()).unwrap_or("");
                let text = el.text.trim().to_string();
                let is_char = |n: &str| {
                    n.ends_with("CharacteristicMeasurement") || n.ends_with("CharacteristicActual")
                };
                match el.name.as_str() {
                    "Name" if parent.ends_with("CharacteristicItem") => {
                        if let Some(id) = stack.last().and_then(|p| p.id.clone()) {
                            items.push((id, text));
                        }
                    }
                    "CharacteristicItemId" if is_char(parent) => cur_item = Some(text),
                    "Value" if is_char(parent) => cur_value = Some((text, pos)),
                    "Factor" => {
                        let unit = stack.iter().rev().nth(1).map(|p| p.name.as_str());
                        let f = text.parse::<f64>().ok();
                        match unit {
                            Some("LinearUnit") if linear.is_none() => linear = f,
                            Some("AngularUnit") if angular.is_none() => angular = f,
                            _ => {}
                        }
                    }
                    n if is_char(n) => {
                        if let (Some(item), Some((v, p))) = (cur_item.take(), cur_value.take())
                            && parts > 0
                        {
                            measured.push((parts - 1, item, v, p));
                        }
                        cur_item = None;
                        cur_value = None;
                    }
                    _ => {}
                }
            }
            Event::Eof => break,
            _ => {}
        }
    }
    let Some((id, _)) = items.iter().find(|(_, n)| n == name) else {
        let names: Vec<&str> = items.iter().map(|(_, n)| n.as_str()).collect();
        let hint = super::error::nearest(name, names.iter().copied())
            .map(|s| format!(" (did you mean `{s}`?)"))
            .unwrap_or_default();
        return Err(qif.error(
            &(0..0),
            "CharacteristicItems",
            format!(
                "no characteristic item named `{name}`{hint}; the file has {}",
                if names.is_empty() {
                    "none".to_string()
                } else {
                    names.join(", ")
                }
            ),
        ));
    };
    let mut values = Vec::new();
    let mut last_part = None;
    for (part, item, v, p) in &measured {
        if item != id || last_part == Some(*part) {
            continue;
        }
        last_part = Some(*part);
        match v.parse::<f64>() {
            Ok(x) if x.is_finite() => values.push(x),
            _ => {
                return Err(qif.error(
                    &(*p..*p),
                    "Value",
                    format!("`{v}` is not a finite number (characteristic `{name}`)"),
                ));
            }
        }
    }
    if values.len() < 2 {
        return Err(qif.error(
            &(0..0),
            "MeasurementResults",
            format!(
                "characteristic `{name}` has {} measured value(s) in {parts} MeasurementResults: \
                 measured data needs at least two parts",
                values.len()
            ),
        ));
    }
    Ok(QifValues {
        values,
        linear,
        angular,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The public QIF 3.0 sample results of six stamped sheet-metal parts (the QIF community's
    /// samples, permissive licence): position characteristic W1RXXMRA19P and point profile
    /// W1RFTMRA02V, each measured once per part.
    fn sample() -> Source {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/data/qif/SheetMetal_QIF_Results_6_samples.QIF");
        Source::new(&path, std::fs::read_to_string(&path).unwrap())
    }

    #[test]
    fn reads_a_characteristic_of_each_part_of_a_real_document() {
        let q = sample();
        let v = parse(&q, "W1RFTMRA02V").unwrap();
        assert_eq!(v.values.len(), 6);
        // The first part's first measurement of item 15, as the file writes it.
        assert_eq!(v.values[0], -0.014288276431175);
        assert_eq!(v.linear, Some(0.001));
        assert_eq!(v.angular, Some(0.017453292519943));
        // Every value of the file for that item, one per MeasurementResults, counted
        // independently of the reader: the text between the tags in the raw document.
        let firsts = first_values_per_part(&q.text, "15");
        assert_eq!(v.values, firsts);
    }

    /// Independent scan: the first `<Value>` after each `<CharacteristicItemId>15<` within
    /// each `<MeasurementResults ` block.
    fn first_values_per_part(text: &str, item: &str) -> Vec<f64> {
        let tag = format!("<CharacteristicItemId>{item}</CharacteristicItemId>");
        text.split("<MeasurementResults ")
            .skip(1)
            .filter_map(|block| {
                let at = block.find(&tag)?;
                let rest = &block[at..];
                let v = rest.find("<Value>")? + "<Value>".len();
                let end = rest[v..].find("</Value>")?;
                rest[v..v + end].trim().parse().ok()
            })
            .collect()
    }

    #[test]
    fn unknown_characteristics_and_broken_documents_are_refused() {
        let q = sample();
        let e = parse(&q, "W1RFTMRA02").unwrap_err();
        assert!(e.message.contains("did you mean `W1RFTMRA02V`"), "{e}");
        let broken = Source::new(Path::new("x.qif"), "<QIFDocument><a></b>".into());
        let e = parse(&broken, "x").unwrap_err();
        assert!(e.message.contains("not a readable QIF"), "{e}");
    }
}
