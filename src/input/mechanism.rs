//! `[mechanism]` and `[sweep]`: raw values to a validated [`Mechanism`] and [`SweepSettings`].

use std::path::Path;

use super::error::{InputError, InputWarning, Severity, Source};
use super::quantity::{per_actuator, per_roller, quantity};
use super::raw::{RawContact, RawMechanism, RawStiffness, RawSweep};
use crate::mechanism::stiffness::{Layout, MAX_DOFS_WHY, MAX_MATRIX_DOFS, StiffnessError};
use crate::mechanism::sweep::SweepSettings;
use crate::mechanism::{
    ActuatorLimits, ContactLaw, Mechanism, MechanismSpec, PanelStiffness, PerActuator, PerRoller,
    SampleInputs,
};
use crate::mechanism::{MAX_ACTUATORS, MAX_ROLLERS, TrackShape};
use crate::units::{Dim, unit_factor};
use nalgebra::DMatrix;

/// Where each matrix entry was written, to point errors at it.
struct MatrixSource {
    /// The source holding the matrix (the assembly file or the CSV file).
    src: Source,
    /// Byte span of each entry in file order (row, column).
    spans: Vec<Vec<std::ops::Range<usize>>>,
}

/// The matrix as written: DOF names in file order and values in SI (N/m).
struct FileMatrix {
    names: Vec<(String, std::ops::Range<usize>)>,
    values: Vec<Vec<f64>>,
    at: MatrixSource,
}

fn read_csv(
    src: &Source,
    csv_path: &Path,
    span: &std::ops::Range<usize>,
    factor: f64,
) -> Result<FileMatrix, InputError> {
    let text = std::fs::read_to_string(csv_path).map_err(|e| {
        src.error(
            span,
            "mechanism.stiffness.csv",
            format!("cannot read `{}`: {e}", csv_path.display()),
        )
    })?;
    let csv = Source::new(csv_path, text);
    let mut names = Vec::new();
    let mut values = Vec::new();
    let mut spans = Vec::new();
    let mut offset = 0usize;
    let mut header_seen = false;
    for (lineno, line) in csv.text.split('\n').enumerate() {
        let line_start = offset;
        offset += line.len() + 1;
        let trimmed = line.trim_end_matches('\r');
        if trimmed.trim().is_empty() || trimmed.trim_start().starts_with('#') {
            continue;
        }
        let mut cells = Vec::new();
        let mut pos = line_start;
        for cell in trimmed.split(',') {
            cells.push((cell.trim().to_string(), pos..pos + cell.len()));
            pos += cell.len() + 1;
        }
        if !header_seen {
            header_seen = true;
            // header: corner cell, then DOF names
            for (name, sp) in cells.into_iter().skip(1) {
                names.push((name, sp));
            }
            if names.len() > MAX_MATRIX_DOFS {
                return Err(csv.error(
                    &(line_start..line_start + trimmed.len()),
                    "mechanism.stiffness.csv",
                    format!(
                        "the header names {} DOFs; at most {MAX_MATRIX_DOFS} are read: \
                         {MAX_DOFS_WHY}",
                        names.len()
                    ),
                ));
            }
            continue;
        }
        let row_name = &cells[0];
        let expect = names.get(values.len()).map(|n| n.0.clone());
        if expect.as_deref() != Some(row_name.0.as_str()) {
            return Err(csv.error(
                &row_name.1,
                "mechanism.stiffness.csv",
                format!(
                    "row {} is labelled `{}` but the header's DOF {} is `{}`: rows must follow the \
                     header's DOF order",
                    values.len() + 1,
                    row_name.0,
                    values.len() + 1,
                    expect.unwrap_or_else(|| "(none: too many rows)".to_string())
                ),
            ));
        }
        if cells.len() != names.len() + 1 {
            return Err(csv.error(
                &row_name.1,
                "mechanism.stiffness.csv",
                format!(
                    "line {} has {} values, the header names {} DOFs",
                    lineno + 1,
                    cells.len() - 1,
                    names.len()
                ),
            ));
        }
        let mut row = Vec::new();
        let mut row_spans = Vec::new();
        for (cell, sp) in cells.iter().skip(1) {
            let v: f64 = cell.parse().map_err(|_| {
                csv.error(
                    sp,
                    "mechanism.stiffness.csv",
                    format!("`{cell}` is not a number"),
                )
            })?;
            row.push(v * factor);
            row_spans.push(sp.clone());
        }
        values.push(row);
        spans.push(row_spans);
    }
    if values.len() != names.len() {
        return Err(csv.error(
            &(csv.text.len()..csv.text.len()),
            "mechanism.stiffness.csv",
            format!(
                "the header names {} DOFs but there are {} rows: the matrix must be square",
                names.len(),
                values.len()
            ),
        ));
    }
    Ok(FileMatrix {
        names,
        values,
        at: MatrixSource { src: csv, spans },
    })
}

/// The `dmig` source: the named matrix of a Nastran DMIG file, DOFs `GRID:COMPONENT`.
fn read_dmig_source(
    src: &Source,
    raw: &RawStiffness,
    dmig: &toml::Spanned<String>,
    base_dir: &Path,
    factor: f64,
) -> Result<FileMatrix, InputError> {
    const FIELD: &str = "mechanism.stiffness.dmig";
    if raw.csv.is_some() || raw.dofs.is_some() || raw.rows.is_some() {
        return Err(src.error(
            &dmig.span(),
            "mechanism.stiffness",
            "give exactly one matrix source: `csv`, `dmig` (with `matrix`) or inline \
             `dofs`/`rows`",
        ));
    }
    let Some(name) = &raw.matrix else {
        return Err(src.error(
            &dmig.span(),
            "mechanism.stiffness.matrix",
            "a `dmig` file needs `matrix = \"NAME\"`, the DMIG matrix to read (e.g. \"KAAX\")",
        ));
    };
    let path = base_dir.join(dmig.get_ref());
    let text = std::fs::read_to_string(&path).map_err(|e| {
        src.error(
            &dmig.span(),
            FIELD,
            format!("cannot read `{}`: {e}", path.display()),
        )
    })?;
    let file = Source::new(&path, text);
    let m = super::dmig::read_matrix(&file, name.get_ref(), FIELD).map_err(|e| match e {
        super::dmig::DmigError::Input(e) => e,
        super::dmig::DmigError::NoSuchMatrix { name: n, found } => src.error(
            &name.span(),
            "mechanism.stiffness.matrix",
            super::dmig::DmigError::missing_message(&n, &found, &path.display().to_string()),
        ),
    })?;
    Ok(FileMatrix {
        names: m.labels,
        values: m
            .values
            .into_iter()
            .map(|row| row.into_iter().map(|v| v * factor).collect())
            .collect(),
        at: MatrixSource {
            src: file,
            spans: m.spans,
        },
    })
}

/// The matrix DOFs for a message: the grids and their components when every DOF is a
/// `GRID:COMPONENT` label, the names otherwise.
fn matrix_dofs(names: &[(String, std::ops::Range<usize>)]) -> String {
    let labels = names.iter().map(|n| n.0.as_str());
    match super::dmig::grids_present(labels.clone()) {
        Some(grids) => format!("the matrix has grids (components): {grids}"),
        None => format!(
            "the matrix DOFs are: {}",
            labels.collect::<Vec<_>>().join(", ")
        ),
    }
}

fn read_inline(
    src: &Source,
    raw: &RawStiffness,
    span: &std::ops::Range<usize>,
    factor: f64,
) -> Result<FileMatrix, InputError> {
    let (Some(dofs), Some(rows)) = (&raw.dofs, &raw.rows) else {
        return Err(src.error(
            span,
            "mechanism.stiffness",
            "give `csv = \"file.csv\"`, `dmig = \"file.pch\"` with `matrix = \"NAME\"`, or both \
             `dofs = [...]` and `rows = [[...], ...]`",
        ));
    };
    let names: Vec<_> = dofs
        .get_ref()
        .iter()
        .map(|n| (n.get_ref().clone(), n.span()))
        .collect();
    if rows.get_ref().len() != names.len() {
        return Err(src.error(
            &rows.span(),
            "mechanism.stiffness.rows",
            format!(
                "{} rows for {} DOFs: the matrix must be square",
                rows.get_ref().len(),
                names.len()
            ),
        ));
    }
    let mut values = Vec::new();
    let mut spans = Vec::new();
    for (r, row) in rows.get_ref().iter().enumerate() {
        if row.get_ref().len() != names.len() {
            return Err(src.error(
                &row.span(),
                &format!("mechanism.stiffness.rows[{r}]"),
                format!(
                    "row {} (`{}`) has {} values for {} DOFs",
                    r + 1,
                    names[r].0,
                    row.get_ref().len(),
                    names.len()
                ),
            ));
        }
        values.push(row.get_ref().iter().map(|v| v.get_ref() * factor).collect());
        spans.push(row.get_ref().iter().map(|v| v.span()).collect());
    }
    Ok(FileMatrix {
        names,
        values,
        at: MatrixSource {
            src: src.clone(),
            spans,
        },
    })
}

fn role_list(
    src: &Source,
    list: &Option<toml::Spanned<Vec<toml::Spanned<String>>>>,
    field: &str,
    default: &[&str],
    span: &std::ops::Range<usize>,
    max: usize,
) -> Result<Vec<(String, std::ops::Range<usize>)>, InputError> {
    let out: Vec<_> = match list {
        Some(l) => l
            .get_ref()
            .iter()
            .map(|n| (n.get_ref().clone(), n.span()))
            .collect(),
        None => default
            .iter()
            .map(|s| (s.to_string(), span.clone()))
            .collect(),
    };
    if !(1..=max).contains(&out.len()) {
        let sp = list.as_ref().map(|l| l.span()).unwrap_or(span.clone());
        return Err(src.error(
            &sp,
            field,
            format!("`{field}` must name 1 to {max} DOFs, found {}", out.len()),
        ));
    }
    Ok(out)
}

/// The rounding of a number as written, in its own unit: half a unit of its last digit after
/// the decimal point (`62925.2` 0.05, `6.292520000D+04` 5e-6, `-1.5-3` 5e-5). A number
/// written without a decimal point (`200000`, `2e5`) is taken as exact, as is text that is not
/// a number (an entry not given in the file is an exact zero).
pub(crate) fn written_rounding(text: &str) -> f64 {
    let t: String = text
        .trim()
        .chars()
        .filter(|c| *c != '_')
        .collect::<String>()
        .to_ascii_uppercase();
    let t = t.trim_start_matches(['+', '-']);
    let Some(dot) = t.find('.') else {
        return 0.0;
    };
    let after = &t[dot + 1..];
    let decimals = after.chars().take_while(|c| c.is_ascii_digit()).count();
    let rest = &after[decimals..];
    if !t[..dot].chars().all(|c| c.is_ascii_digit()) {
        return 0.0;
    }
    let exp_text = rest.trim_start_matches(['E', 'D']);
    let exponent: i32 = if rest.is_empty() {
        0
    } else {
        match exp_text.parse() {
            Ok(e) => e,
            Err(_) => return 0.0,
        }
    };
    0.5 * 10f64.powi(exponent - decimals as i32)
}

/// Read and validate the panel stiffness with its DOF roles.
fn stiffness(
    src: &Source,
    raw: &RawMechanism,
    base_dir: &Path,
    warnings: &mut Vec<InputWarning>,
    reads: &mut Vec<super::ReadFile>,
) -> Result<PanelStiffness, InputError> {
    let rs = raw.stiffness.get_ref();
    let sspan = raw.stiffness.span();
    let factor = unit_factor(rs.unit.get_ref(), Dim::STIFFNESS)
        .map_err(|e| src.error(&rs.unit.span(), "mechanism.stiffness.unit", e.to_string()))?;
    if let (Some(m), None) = (&rs.matrix, &rs.dmig) {
        return Err(src.error(
            &m.span(),
            "mechanism.stiffness.matrix",
            "`matrix` names the matrix of a DMIG file: give it with `dmig = \"file.pch\"`",
        ));
    }
    let fm = match (&rs.csv, &rs.dmig) {
        (Some(csv), None) => {
            if rs.dofs.is_some() || rs.rows.is_some() {
                return Err(src.error(
                    &csv.span(),
                    "mechanism.stiffness",
                    "give either `csv` or inline `dofs`/`rows`, not both",
                ));
            }
            read_csv(src, &base_dir.join(csv.get_ref()), &csv.span(), factor)?
        }
        (_, Some(dmig)) => read_dmig_source(src, rs, dmig, base_dir, factor)?,
        (None, None) => read_inline(src, rs, &sspan, factor)?,
    };
    if let Some(named) = rs.csv.as_ref().or(rs.dmig.as_ref()) {
        reads.push(super::ReadFile {
            name: named.get_ref().clone(),
            fingerprint: super::fnv1a(&fm.at.src.text),
        });
    }
    // Names unique.
    for (i, (n, sp)) in fm.names.iter().enumerate() {
        if let Some(j) = fm.names[..i].iter().position(|(m, _)| m == n) {
            return Err(fm.at.src.error(
                sp,
                "mechanism.stiffness.dofs",
                format!(
                    "DOF `{n}` is named twice (positions {} and {})",
                    j + 1,
                    i + 1
                ),
            ));
        }
    }
    let mspan = raw.stiffness.span();
    let along = role_list(
        src,
        &raw.roller_along,
        "mechanism.roller_along",
        &["v1", "v2", "v3", "v4"],
        &mspan,
        MAX_ROLLERS,
    )?;
    let normal = role_list(
        src,
        &raw.roller_normal,
        "mechanism.roller_normal",
        &["w1", "w2", "w3", "w4"],
        &mspan,
        MAX_ROLLERS,
    )?;
    let act = role_list(
        src,
        &raw.actuators,
        "mechanism.actuators",
        &["v7", "v8"],
        &mspan,
        MAX_ACTUATORS,
    )?;
    if along.len() != normal.len() {
        let sp = raw
            .roller_normal
            .as_ref()
            .map(|l| l.span())
            .unwrap_or(mspan.clone());
        return Err(src.error(
            &sp,
            "mechanism.roller_normal",
            format!(
                "`roller_along` names {} rollers and `roller_normal` {}: each roller has one \
                 along-track and one normal DOF, in the same order",
                along.len(),
                normal.len()
            ),
        ));
    }
    let mut order = Vec::with_capacity(fm.names.len());
    for (list, field) in [
        (&along, "mechanism.roller_along"),
        (&normal, "mechanism.roller_normal"),
        (&act, "mechanism.actuators"),
    ] {
        for (name, sp) in list {
            let Some(idx) = fm.names.iter().position(|(n, _)| n == name) else {
                let suggestion = super::error::nearest(name, fm.names.iter().map(|n| n.0.as_str()))
                    .map(|s| format!(" (did you mean `{s}`?)"))
                    .unwrap_or_default();
                return Err(src.error(
                    sp,
                    field,
                    format!(
                        "unknown DOF `{name}`{suggestion}; {}",
                        matrix_dofs(&fm.names)
                    ),
                ));
            };
            if order.contains(&idx) {
                return Err(src.error(
                    sp,
                    field,
                    format!("DOF `{name}` is given two roles; each DOF has exactly one"),
                ));
            }
            order.push(idx);
        }
    }
    // Every other DOF of the matrix is free (a fitting or attachment point without a role).
    let extras: Vec<usize> = (0..fm.names.len()).filter(|i| !order.contains(i)).collect();
    order.extend(&extras);
    let layout = Layout {
        rollers: along.len(),
        actuators: act.len(),
        extras: extras.len(),
    };
    let nd = order.len();
    let k = DMatrix::from_fn(nd, nd, |r, c| fm.values[order[r]][order[c]]);
    let names: Vec<String> = order.iter().map(|&i| fm.names[i].0.clone()).collect();
    let entry_err = |r: usize, c: usize, msg: String| {
        let (fr, fc) = (order[r], order[c]);
        fm.at.src.error(
            &fm.at.spans[fr][fc],
            "mechanism.stiffness",
            format!("entry ({}, {}): {msg}", fm.names[fr].0, fm.names[fc].0),
        )
    };
    // Each entry's rounding as written (half a unit of its last digit), N/m.
    let rounding = DMatrix::from_fn(nd, nd, |r, c| {
        let sp = &fm.at.spans[order[r]][order[c]];
        let text = fm.at.src.text.get(sp.clone()).unwrap_or("");
        written_rounding(text) * factor.abs()
    });
    // A DOF's own diagonal entry, or where it would be: for a DMIG file the column card of the
    // DOF or, for a column not in the file, the matrix header; for a CSV its row.
    let dof_err = |i: usize, msg: String| {
        let fi = order[i];
        let sp = &fm.at.spans[fi][fi];
        let text = fm.at.src.text.get(sp.clone()).unwrap_or("").trim();
        let place = if text.eq_ignore_ascii_case("DMIG") || text.eq_ignore_ascii_case("DMIG*") {
            format!(
                "; the file has no column card for {} (this is the matrix header)",
                fm.names[fi].0
            )
        } else if !text.is_empty() && text.bytes().all(|b| b.is_ascii_digit()) {
            format!(
                "; the file gives no diagonal entry for {} (this is its column card)",
                fm.names[fi].0
            )
        } else {
            String::new()
        };
        fm.at
            .src
            .error(sp, "mechanism.stiffness", format!("{msg}{place}"))
    };
    let (stiff, warns) =
        PanelStiffness::with_rounding(k, names, layout, Some(&rounding)).map_err(|e| match &e {
            StiffnessError::NotFinite { row, col }
            | StiffnessError::NotSymmetric { row, col, .. }
            | StiffnessError::Implausible { row, col, .. } => entry_err(*row, *col, e.to_string()),
            StiffnessError::NoStiffness { dof, .. } | StiffnessError::BadDiagonal { dof, .. } => {
                dof_err(*dof, e.to_string())
            }
            _ => src.error(&sspan, "mechanism.stiffness", e.to_string()),
        })?;
    for w in warns {
        let severity = if w.rounding {
            Severity::Note
        } else {
            Severity::Warning
        };
        warnings.push(src.message(severity, &sspan, "mechanism.stiffness", w.message));
    }
    Ok(stiff)
}

fn contact(
    src: &Source,
    raw: &Option<toml::Spanned<RawContact>>,
) -> Result<ContactLaw, InputError> {
    let Some(c) = raw else {
        return Ok(ContactLaw::Rigid);
    };
    let rc = c.get_ref();
    let model = rc.model.get_ref().as_str();
    fn need_in<'a>(
        src: &Source,
        c: &toml::Spanned<RawContact>,
        v: &'a Option<super::raw::SValue>,
        model: &str,
        name: &str,
    ) -> Result<&'a super::raw::SValue, InputError> {
        v.as_ref().ok_or_else(|| {
            src.error(
                &c.span(),
                &format!("mechanism.contact.{name}"),
                format!("contact model `{model}` needs `{name}`"),
            )
        })
    }
    let need = |v, name| need_in(src, c, v, model, name);
    match model {
        "rigid" => Ok(ContactLaw::Rigid),
        "linear" => Ok(ContactLaw::Linear {
            stiffness_n_per_m: quantity(
                src,
                need(&rc.stiffness, "stiffness")?,
                "mechanism.contact.stiffness",
                Dim::STIFFNESS,
            )?,
        }),
        "hertz" => {
            let exponent = rc.exponent.as_ref().map(|e| *e.get_ref()).unwrap_or(1.5);
            Ok(ContactLaw::PowerLaw {
                coefficient: quantity(
                    src,
                    need(&rc.coefficient, "coefficient")?,
                    "mechanism.contact.coefficient",
                    Dim::power_law_stiffness(exponent),
                )?,
                exponent,
            })
        }
        other => {
            let valid = super::raw::CONTACT_MODELS;
            let hint = super::error::nearest(other, valid.iter().copied())
                .map(|s| format!(" (did you mean `{s}`?)"))
                .unwrap_or_default();
            Err(src.error(
                &rc.model.span(),
                "mechanism.contact.model",
                format!(
                    "unknown contact model `{other}`{hint}; valid: {}",
                    valid.join(", ")
                ),
            ))
        }
    }
}

/// Build the validated mechanism of `[mechanism]`.
pub(crate) fn mechanism(
    src: &Source,
    raw: &toml::Spanned<RawMechanism>,
    base_dir: &Path,
    warnings: &mut Vec<InputWarning>,
    reads: &mut Vec<super::ReadFile>,
) -> Result<Mechanism, InputError> {
    let m = raw.get_ref();
    let stiffness = stiffness(src, m, base_dir, warnings, reads)?;
    let opt = |v: &Option<super::raw::SValue>,
               field: &str,
               dim: Dim,
               default: f64|
     -> Result<f64, InputError> {
        match v {
            Some(v) => quantity(src, v, field, dim),
            None => Ok(default),
        }
    };
    let n = stiffness.layout().rollers;
    let tracks = match &m.tracks {
        None => None,
        Some(t) => {
            let mut out = Vec::with_capacity(t.get_ref().len());
            for (i, v) in t.get_ref().iter().enumerate() {
                let k = *v.get_ref();
                if !(1..=n as i64).contains(&k) {
                    return Err(src.error(
                        &v.span(),
                        &format!("mechanism.tracks[{i}]"),
                        format!(
                            "a track number is 1..{n} (the panel has {n} rollers, so at most \
                             {n} tracks), got {k}"
                        ),
                    ));
                }
                out.push((k - 1) as usize);
            }
            Some(out)
        }
    };
    let track_count = tracks
        .as_ref()
        .and_then(|t| t.iter().max().map(|m| m + 1))
        .unwrap_or(n);
    // One value for all, one per roller, or (when the tracks hold several rollers) one per
    // track, given to every roller in it.
    let opt4 =
        |v: &Option<super::raw::SValue>, field: &str, dim: Dim| -> Result<PerRoller, InputError> {
            match (v, &tracks) {
                (Some(v), Some(t))
                    if track_count != n
                        && matches!(v.get_ref(), toml::Value::Array(a) if a.len() == track_count) =>
                {
                    let per_track = per_roller(src, v, field, dim, track_count)?;
                    Ok(PerRoller::from_slice(
                        &t.iter().map(|&k| per_track[k]).collect::<Vec<f64>>(),
                    ))
                }
                (Some(v), _) => Ok(PerRoller::from_slice(&per_roller(src, v, field, dim, n)?)),
                (None, _) => Ok(PerRoller::zeros(n)),
            }
        };
    let aero_weights = m.aero_weights.as_ref().map(|w| {
        w.get_ref()
            .iter()
            .map(|x| *x.get_ref())
            .collect::<Vec<f64>>()
    });
    let track = match &m.track {
        None => TrackShape::Straight,
        Some(t) => {
            let rt = t.get_ref();
            match rt.shape.get_ref().as_str() {
                "straight" => {
                    if let Some(r) = &rt.radius {
                        return Err(src.error(
                            &r.span(),
                            "mechanism.track.radius",
                            "a straight track has no radius; give `shape = \"arc\"` for a \
                             circular track",
                        ));
                    }
                    TrackShape::Straight
                }
                "arc" => {
                    let Some(r) = &rt.radius else {
                        return Err(src.error(
                            &t.span(),
                            "mechanism.track.radius",
                            "an arc track needs `radius` (a length, e.g. \"1.2 m\")",
                        ));
                    };
                    TrackShape::Arc {
                        radius_m: quantity(src, r, "mechanism.track.radius", Dim::LENGTH)?,
                    }
                }
                other => {
                    return Err(src.error(
                        &rt.shape.span(),
                        "mechanism.track.shape",
                        format!(
                            "unknown track shape `{other}`; valid: {}",
                            super::raw::TRACK_SHAPES.join(", ")
                        ),
                    ));
                }
            }
        }
    };
    let steps = *m.steps.get_ref();
    let actuators = stiffness.layout().actuators;
    let spec = MechanismSpec {
        stiffness,
        stroke_m: quantity(src, &m.stroke, "mechanism.stroke", Dim::LENGTH)?,
        steps: usize::try_from(steps).unwrap_or(0),
        deflection_full_rad: opt(
            &m.deflection_at_full_stroke,
            "mechanism.deflection_at_full_stroke",
            Dim::ANGLE,
            0.0,
        )?,
        aero_load_n: opt(&m.aero_load, "mechanism.aero_load", Dim::FORCE, 0.0)?,
        aero_weights,
        track,
        tracks: tracks.clone(),
        contact: contact(src, &m.contact)?,
        friction: opt(&m.friction, "mechanism.friction", Dim::NONE, 0.0)?,
        actuator_limits: match m.actuator_limit.get_ref() {
            toml::Value::Array(_) => ActuatorLimits::per_actuator(&per_actuator(
                src,
                &m.actuator_limit,
                "mechanism.actuator_limit",
                Dim::FORCE,
                actuators,
            )?),
            _ => ActuatorLimits::uniform(
                actuators,
                quantity(
                    src,
                    &m.actuator_limit,
                    "mechanism.actuator_limit",
                    Dim::FORCE,
                )?,
            ),
        },
        nominal: SampleInputs {
            misalign_rad: opt4(&m.misalign, "mechanism.misalign", Dim::ANGLE)?,
            offset_m: opt4(&m.offset, "mechanism.offset", Dim::LENGTH)?,
            clearance_m: opt4(&m.clearance, "mechanism.clearance", Dim::LENGTH)?,
            stiffness_scale: opt(
                &m.stiffness_scale,
                "mechanism.stiffness_scale",
                Dim::NONE,
                1.0,
            )?,
            actuator_offset_m: match &m.actuator_offset {
                Some(v) => PerActuator::from_slice(&per_actuator(
                    src,
                    v,
                    "mechanism.actuator_offset",
                    Dim::LENGTH,
                    actuators,
                )?),
                None => PerActuator::zeros(0),
            },
            ..SampleInputs::aligned(n)
        },
    };
    Mechanism::new(spec).map_err(|e| {
        let span = match e.field {
            "stroke" => m.stroke.span(),
            "steps" => m.steps.span(),
            "deflection_at_full_stroke" => m
                .deflection_at_full_stroke
                .as_ref()
                .map(|v| v.span())
                .unwrap_or(raw.span()),
            "aero_load" => m.aero_load.as_ref().map(|v| v.span()).unwrap_or(raw.span()),
            "friction" => m.friction.as_ref().map(|v| v.span()).unwrap_or(raw.span()),
            "actuator_limit" => m.actuator_limit.span(),
            "stiffness_scale" => m
                .stiffness_scale
                .as_ref()
                .map(|v| v.span())
                .unwrap_or(raw.span()),
            "misalign" => m.misalign.as_ref().map(|v| v.span()).unwrap_or(raw.span()),
            "offset" => m.offset.as_ref().map(|v| v.span()).unwrap_or(raw.span()),
            "clearance" => m.clearance.as_ref().map(|v| v.span()).unwrap_or(raw.span()),
            "tracks" => m.tracks.as_ref().map(|v| v.span()).unwrap_or(raw.span()),
            "actuator_offset" => m
                .actuator_offset
                .as_ref()
                .map(|v| v.span())
                .unwrap_or(raw.span()),
            "aero_weights" => match (&m.aero_weights, e.index) {
                (Some(w), Some(i)) => w.get_ref()[i].span(),
                (Some(w), None) => w.span(),
                (None, _) => raw.span(),
            },
            f if f.starts_with("track") => m.track.as_ref().map(|v| v.span()).unwrap_or(raw.span()),
            f if f.starts_with("contact") => {
                m.contact.as_ref().map(|v| v.span()).unwrap_or(raw.span())
            }
            _ => raw.span(),
        };
        let field = match e.index {
            Some(i) => format!("mechanism.{}[{i}]", e.field),
            None => format!("mechanism.{}", e.field),
        };
        src.error(&span, &field, e.message)
    })
}

/// Build the sweep settings of `[sweep]`, with defaults taken from the mechanism.
pub(crate) fn sweep(
    src: &Source,
    raw: Option<&toml::Spanned<RawSweep>>,
    mech: &Mechanism,
) -> Result<SweepSettings, InputError> {
    let mut s = SweepSettings::defaults(mech);
    let Some(raw) = raw else { return Ok(s) };
    let r = raw.get_ref();
    if let Some(roller) = &r.roller {
        let v = *roller.get_ref();
        let n = mech.rollers() as i64;
        if !(1..=n).contains(&v) {
            return Err(src.error(
                &roller.span(),
                "sweep.roller",
                format!(
                    "roller must be 1..{n} (the panel's rollers in the order of `roller_normal`), \
                     got {v}"
                ),
            ));
        }
        s.roller = (v - 1) as usize;
    }
    if let Some(v) = &r.misalign_max {
        s.misalign_max_rad = quantity(src, v, "sweep.misalign_max", Dim::ANGLE)?;
    }
    if let Some(v) = &r.stiffness_range {
        let vals = v.get_ref();
        if vals.len() != 2 {
            return Err(src.error(
                &v.span(),
                "sweep.stiffness_range",
                "give [low, high] stiffness scale factors",
            ));
        }
        s.stiffness_range = (*vals[0].get_ref(), *vals[1].get_ref());
    }
    if let Some(v) = &r.grid {
        s.grid = usize::try_from(*v.get_ref()).unwrap_or(0);
    }
    if let Some(v) = &r.limits {
        s.limits_n = v
            .get_ref()
            .iter()
            .map(|l| quantity(src, l, "sweep.limits", Dim::FORCE))
            .collect::<Result<_, _>>()?;
    }
    s.validate(mech.rollers())
        .map_err(|msg| src.error(&raw.span(), "sweep", msg))?;
    Ok(s)
}
