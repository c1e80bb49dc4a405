//! `[[correlation]]`: inputs that vary together. Each table gives a pair with `rho` or a group
//! with `matrix`; tables that share an input are joined into one group (pairs not given are
//! uncorrelated), and every group's matrix must be a valid correlation matrix: symmetric, unit
//! diagonal, entries in (-1, 1), positive definite (else the pair that breaks it is named).

use std::ops::Range;

use super::error::{InputError, Source, nearest};
use super::raw::RawFile;
use crate::assembly::copula::{Correlation, CorrelationError};
use crate::assembly::model::{Effect, Input};

/// One given entry: inputs (i, j), rho, where.
struct Entry {
    i: usize,
    j: usize,
    rho: f64,
    span: Range<usize>,
    field: String,
}

/// The correlation groups of the file, over the inputs built so far.
pub(crate) fn correlations(
    src: &Source,
    raw: &RawFile,
    inputs: &[Input],
) -> Result<Vec<Correlation>, InputError> {
    let mut entries: Vec<Entry> = Vec::new();
    for (t, c) in raw.correlation.iter().flatten().enumerate() {
        let field = format!("correlation[{}]", t + 1);
        let r = c.get_ref();
        let mut idx = Vec::new();
        for n in r.inputs.get_ref() {
            let name = n.get_ref();
            let k = inputs.iter().position(|i| &i.name == name).ok_or_else(|| {
                let names = inputs
                    .iter()
                    .filter(|i| !matches!(i.effect, Effect::Float { .. }))
                    .map(|i| i.name.as_str());
                let hint = nearest(name, names)
                    .map(|s| format!(" (did you mean `{s}`?)"))
                    .unwrap_or_default();
                src.error(
                    &n.span(),
                    &format!("{field}.inputs"),
                    format!(
                        "unknown input `{name}`{hint}: name a variation, a stack contributor as \
                         `STACK.CONTRIBUTOR`, or a tolerance's input as `part.feature size` \
                         (`profile`, `flatness seat`, `position x`, `orientation rx`, ...)"
                    ),
                )
            })?;
            if matches!(inputs[k].effect, Effect::Float { .. }) {
                return Err(src.error(
                    &n.span(),
                    &format!("{field}.inputs"),
                    format!("`{name}` is the float of a mating, not a tolerance or variation"),
                ));
            }
            // Rows resampled together (the columns of one measured tolerance) already carry
            // their measured dependence, and are drawn by one uniform, not through the copula.
            if inputs[k].dist.joint() || inputs.get(k + 1).is_some_and(|i| i.dist.joint()) {
                return Err(src.error(
                    &n.span(),
                    &format!("{field}.inputs"),
                    format!(
                        "`{name}` is resampled from measured rows with the other inputs of its \
                         tolerance, which keeps their measured correlation: it takes no \
                         `[[correlation]]` (give a `fit` to draw the columns independently)"
                    ),
                ));
            }
            if idx.contains(&k) {
                return Err(src.error(
                    &n.span(),
                    &format!("{field}.inputs"),
                    format!("`{name}` is named twice"),
                ));
            }
            idx.push(k);
        }
        let m = idx.len();
        if m < 2 {
            return Err(src.error(
                &r.inputs.span(),
                &format!("{field}.inputs"),
                "a correlation needs at least two inputs",
            ));
        }
        match (&r.rho, &r.matrix) {
            (Some(rho), None) => {
                if m != 2 {
                    return Err(src.error(
                        &rho.span(),
                        &format!("{field}.rho"),
                        format!("`rho` correlates a pair; for {m} inputs give `matrix`"),
                    ));
                }
                entries.push(Entry {
                    i: idx[0],
                    j: idx[1],
                    rho: *rho.get_ref(),
                    span: rho.span(),
                    field: format!("{field}.rho"),
                });
            }
            (None, Some(mat)) => {
                let rows = mat.get_ref();
                if rows.len() != m || rows.iter().any(|row| row.get_ref().len() != m) {
                    return Err(src.error(
                        &mat.span(),
                        &format!("{field}.matrix"),
                        format!("the matrix must be {m} x {m}, one row and column per input"),
                    ));
                }
                for a in 0..m {
                    let row = rows[a].get_ref();
                    if *row[a].get_ref() != 1.0 {
                        return Err(src.error(
                            &row[a].span(),
                            &format!("{field}.matrix"),
                            format!(
                                "the diagonal of a correlation matrix is 1, got {} for `{}`",
                                row[a].get_ref(),
                                inputs[idx[a]].name
                            ),
                        ));
                    }
                    for b in 0..a {
                        let (x, y) = (*row[b].get_ref(), *rows[b].get_ref()[a].get_ref());
                        if x != y {
                            return Err(src.error(
                                &row[b].span(),
                                &format!("{field}.matrix"),
                                format!(
                                    "the matrix is not symmetric: ({}, {}) is {x} but ({}, {}) \
                                     is {y}",
                                    inputs[idx[a]].name,
                                    inputs[idx[b]].name,
                                    inputs[idx[b]].name,
                                    inputs[idx[a]].name
                                ),
                            ));
                        }
                        entries.push(Entry {
                            i: idx[b],
                            j: idx[a],
                            rho: x,
                            span: row[b].span(),
                            field: format!("{field}.matrix"),
                        });
                    }
                }
            }
            (Some(rho), Some(_)) => {
                return Err(src.error(
                    &rho.span(),
                    &field,
                    "give `rho` for a pair or `matrix` for a group, not both",
                ));
            }
            (None, None) => {
                return Err(src.error(
                    &c.span(),
                    &field,
                    "give `rho` (a pair) or `matrix` (a group)",
                ));
            }
        }
    }
    for (n, e) in entries.iter().enumerate() {
        if e.rho.is_nan() || e.rho.abs() >= 1.0 {
            return Err(src.error(
                &e.span,
                &e.field,
                format!(
                    "the correlation of `{}` and `{}` is {}: it must be in (-1, 1) (1 would make \
                     them one input)",
                    inputs[e.i].name, inputs[e.j].name, e.rho
                ),
            ));
        }
        let same = |f: &Entry| (f.i, f.j) == (e.i, e.j) || (f.i, f.j) == (e.j, e.i);
        if let Some(f) = entries[..n].iter().find(|f| same(f)) {
            return Err(src.error(
                &e.span,
                &e.field,
                format!(
                    "the pair `{}`, `{}` is already given (rho {}) in {}",
                    inputs[e.i].name, inputs[e.j].name, f.rho, f.field
                ),
            ));
        }
    }
    // Groups: connected inputs, in order of first appearance.
    let mut group: Vec<Option<usize>> = vec![None; inputs.len()];
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for e in &entries {
        match (group[e.i], group[e.j]) {
            (None, None) => {
                group[e.i] = Some(groups.len());
                group[e.j] = Some(groups.len());
                groups.push(vec![e.i, e.j]);
            }
            (Some(g), None) => {
                group[e.j] = Some(g);
                groups[g].push(e.j);
            }
            (None, Some(g)) => {
                group[e.i] = Some(g);
                groups[g].push(e.i);
            }
            (Some(g), Some(h)) if g != h => {
                let moved = std::mem::take(&mut groups[h]);
                for &k in &moved {
                    group[k] = Some(g);
                }
                groups[g].extend(moved);
            }
            _ => {}
        }
    }
    let mut out = Vec::new();
    for members in groups.into_iter().filter(|g| !g.is_empty()) {
        let m = members.len();
        let mut mat = vec![0.0; m * m];
        for a in 0..m {
            mat[a * m + a] = 1.0;
        }
        let pos = |k: usize| members.iter().position(|&x| x == k).expect("member");
        for e in entries.iter().filter(|e| members.contains(&e.i)) {
            let (a, b) = (pos(e.i), pos(e.j));
            mat[a * m + b] = e.rho;
            mat[b * m + a] = e.rho;
        }
        let names: Vec<String> = members.iter().map(|&k| inputs[k].name.clone()).collect();
        match Correlation::new(members.clone(), names, mat) {
            Ok(c) => out.push(c),
            Err(CorrelationError::NotPositiveDefinite { pair: (a, b) }) => {
                let (ka, kb) = (members[a], members[b]);
                let e = entries
                    .iter()
                    .find(|e| (e.i, e.j) == (ka, kb) || (e.i, e.j) == (kb, ka));
                let (span, field) = e
                    .map(|e| (e.span.clone(), e.field.clone()))
                    .unwrap_or((0..0, "correlation".into()));
                let rho = e.map(|e| e.rho).unwrap_or(0.0);
                return Err(src.error(
                    &span,
                    &field,
                    format!(
                        "the correlations of {} are not a valid correlation matrix (not positive \
                         definite): with the others, the pair `{}`, `{}` (rho {rho}) is \
                         impossible",
                        members
                            .iter()
                            .map(|&k| format!("`{}`", inputs[k].name))
                            .collect::<Vec<_>>()
                            .join(", "),
                        inputs[ka].name,
                        inputs[kb].name
                    ),
                ));
            }
            Err(e) => {
                return Err(src.error(
                    &(0..0),
                    "correlation",
                    format!("invalid correlation matrix: {e:?}"),
                ));
            }
        }
    }
    Ok(out)
}
