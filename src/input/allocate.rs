//! `allocate = { min, max, cost }` on tolerances, variations and stack contributors, and the
//! Cpk targets (`[study] cpk_target`, a measure's or stack's own `cpk_target`): read into an
//! [`allocate::Spec`], with the spans of the values that `flapstack allocate` writes back.

use toml::Spanned;

use super::error::{InputError, Source};
use super::raw::{COST_MODELS, RawAllocate, RawCost, RawFile, SValue};
use crate::allocate::cost::CostModel;
use crate::allocate::{Edit, Item, Spec};
use crate::assembly::Assembly;
use crate::units::{Dim, parse_quantity, unit_factor};

/// The default Cpk target.
pub(crate) const DEFAULT_CPK: f64 = 1.33;

/// The value's dimension, report unit and the factor SI -> unit.
struct Unit {
    dim: Dim,
    unit: String,
    factor: f64,
}

/// A quantity of `u`'s dimension: a string with a unit, or a plain number in `u.unit`.
fn amount(src: &Source, v: &SValue, field: &str, u: &Unit) -> Result<f64, InputError> {
    let x = match v.get_ref() {
        toml::Value::Float(x) => *x / u.factor,
        toml::Value::Integer(i) => *i as f64 / u.factor,
        toml::Value::String(s) => {
            parse_quantity(s, u.dim).map_err(|e| src.error(&v.span(), field, e.to_string()))?
        }
        other => {
            return Err(src.error(
                &v.span(),
                field,
                format!(
                    "expected a quantity such as \"0.05 {}\" (or a number in {}), found a {}",
                    u.unit,
                    u.unit,
                    other.type_str()
                ),
            ));
        }
    };
    if !x.is_finite() {
        return Err(src.error(&v.span(), field, "not a finite number"));
    }
    Ok(x)
}

/// An edit of the value token `v`: `scale * t + offset` (SI), written as `v` is written.
fn edit(v: &SValue, scale: f64, offset: f64, u: &Unit) -> Edit {
    Edit {
        span: v.span(),
        scale,
        offset,
        unit: u.unit.clone(),
        factor: u.factor,
        quoted: matches!(v.get_ref(), toml::Value::String(_)),
    }
}

/// The cost model of `raw` (t in `unit`), checked against the range [lo, hi] (in `unit`).
fn cost(
    src: &Source,
    raw: &Spanned<RawCost>,
    field: &str,
    lo: f64,
    hi: f64,
    unit: &str,
) -> Result<CostModel, InputError> {
    let c = raw.get_ref();
    let f = format!("{field}.cost");
    let num =
        |v: &Option<Spanned<f64>>, what: &str, dflt: Option<f64>| -> Result<f64, InputError> {
            match v {
                Some(x) if x.get_ref().is_finite() => Ok(*x.get_ref()),
                Some(x) => Err(src.error(&x.span(), &format!("{f}.{what}"), "not a finite number")),
                None => dflt.ok_or_else(|| {
                    src.error(
                        &raw.span(),
                        &f,
                        format!("the {} cost model needs `{what}`", c.model.get_ref()),
                    )
                }),
            }
        };
    let nonneg = |x: f64, v: &Option<Spanned<f64>>, what: &str| -> Result<f64, InputError> {
        if x < 0.0 {
            let sp = v.as_ref().map(|v| v.span()).unwrap_or(raw.span());
            return Err(src.error(
                &sp,
                &format!("{f}.{what}"),
                format!("`{what}` is >= 0 (a cost that falls as the tolerance opens), got {x}"),
            ));
        }
        Ok(x)
    };
    let only = |allowed: &[&str]| -> Result<(), InputError> {
        let given = [
            ("a", c.a.is_some()),
            ("b", c.b.is_some()),
            ("c", c.c.is_some()),
            ("points", c.points.is_some()),
        ];
        if let Some((k, _)) = given.iter().find(|(k, g)| *g && !allowed.contains(k)) {
            return Err(src.error(
                &raw.span(),
                &format!("{f}.{k}"),
                format!(
                    "the {} cost model takes {}, not `{k}`",
                    c.model.get_ref(),
                    allowed
                        .iter()
                        .map(|a| format!("`{a}`"))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            ));
        }
        Ok(())
    };
    let a = num(&c.a, "a", Some(0.0))?;
    match c.model.get_ref().as_str() {
        "reciprocal" => {
            only(&["a", "b"])?;
            let b = nonneg(num(&c.b, "b", None)?, &c.b, "b")?;
            Ok(CostModel::Reciprocal { a, b })
        }
        "reciprocal_square" => {
            only(&["a", "b"])?;
            let b = nonneg(num(&c.b, "b", None)?, &c.b, "b")?;
            Ok(CostModel::ReciprocalSquare { a, b })
        }
        "exponential" => {
            only(&["a", "b", "c"])?;
            let b = nonneg(num(&c.b, "b", None)?, &c.b, "b")?;
            let r = num(&c.c, "c", None)?;
            if r <= 0.0 {
                let sp = c.c.as_ref().map(|v| v.span()).unwrap_or(raw.span());
                return Err(src.error(
                    &sp,
                    &format!("{f}.c"),
                    format!("the rate c is > 0 (per {unit}), got {r}"),
                ));
            }
            Ok(CostModel::Exponential { a, b, c: r })
        }
        "table" => {
            only(&["points"])?;
            let pts = c.points.as_ref().ok_or_else(|| {
                src.error(
                    &raw.span(),
                    &f,
                    format!("the table cost model needs `points = [[t, cost], ...]` (t in {unit})"),
                )
            })?;
            let mut points: Vec<(f64, f64)> = Vec::new();
            for (k, row) in pts.get_ref().iter().enumerate() {
                let r = row.get_ref();
                let pf = format!("{f}.points[{k}]");
                if r.len() != 2 {
                    return Err(src.error(
                        &row.span(),
                        &pf,
                        format!(
                            "a point is [t, cost] (t in {unit}), got {} numbers",
                            r.len()
                        ),
                    ));
                }
                let (t, v) = (*r[0].get_ref(), *r[1].get_ref());
                if !(t.is_finite() && v.is_finite()) {
                    return Err(src.error(&row.span(), &pf, "not finite numbers"));
                }
                if let Some(p) = points.last()
                    && t <= p.0
                {
                    return Err(src.error(
                        &row.span(),
                        &pf,
                        format!("the points' t increase: {t} follows {}", p.0),
                    ));
                }
                points.push((t, v));
            }
            if points.len() < 2 {
                return Err(src.error(
                    &pts.span(),
                    &format!("{f}.points"),
                    "give at least two points",
                ));
            }
            let (first, last) = (points[0].0, points[points.len() - 1].0);
            if first > lo * (1.0 + 1e-12) || last < hi * (1.0 - 1e-12) {
                return Err(src.error(
                    &pts.span(),
                    &format!("{f}.points"),
                    format!(
                        "the table covers t = {first}..{last} {unit}; it must cover the range \
                         min..max = {lo}..{hi} {unit}"
                    ),
                ));
            }
            Ok(CostModel::Table { points })
        }
        other => Err(src.error(
            &c.model.span(),
            &format!("{f}.model"),
            format!(
                "unknown cost model `{other}`; valid: {}",
                COST_MODELS.join(", ")
            ),
        )),
    }
}

/// The common part of an item: range and cost.
#[allow(clippy::too_many_arguments)]
fn item(
    src: &Source,
    raw: &Spanned<RawAllocate>,
    field: &str,
    name: String,
    source: String,
    h_per_t: f64,
    u: &Unit,
    asm: &Assembly,
    edits: Vec<Edit>,
) -> Result<Item, InputError> {
    let al = raw.get_ref();
    let f = format!("{field}.allocate");
    let min = amount(src, &al.min, &format!("{f}.min"), u)?;
    let max = amount(src, &al.max, &format!("{f}.max"), u)?;
    if min <= 0.0 {
        return Err(src.error(
            &al.min.span(),
            &format!("{f}.min"),
            format!(
                "the smallest value is > 0, got {} {}",
                min * u.factor,
                u.unit
            ),
        ));
    }
    if max < min {
        return Err(src.error(
            &al.max.span(),
            &format!("{f}.max"),
            format!(
                "max {} {} is below min {} {}",
                max * u.factor,
                u.unit,
                min * u.factor,
                u.unit
            ),
        ));
    }
    let Some(input) = asm.inputs.iter().find(|i| i.source == source) else {
        return Err(src.error(
            &raw.span(),
            &f,
            format!(
                "`{name}` has no random inputs in the model (a zero tolerance, or one a drilling \
                 supersedes): give it a value > 0 to allocate it"
            ),
        ));
    };
    let file_value = input.dist.half_width() / h_per_t;
    let cost = cost(src, &al.cost, &f, min * u.factor, max * u.factor, &u.unit)?;
    Ok(Item {
        name,
        source,
        h_per_t,
        unit: u.unit.clone(),
        unit_factor: u.factor,
        min,
        max,
        file_value,
        cost,
        edits,
        line: src.at(&raw.span()).line,
    })
}

/// Refuses `allocate` beside measured `data`: the measured spread is the process's, not a
/// value to choose.
fn not_measured(
    src: &Source,
    al: &Spanned<RawAllocate>,
    data: bool,
    field: &str,
) -> Result<(), InputError> {
    if data {
        return Err(src.error(
            &al.span(),
            &format!("{field}.allocate"),
            "measured `data` gives this input's spread: a measured input is not allocated \
             (leave out `allocate`, or `data` to allocate the drawn tolerance)",
        ));
    }
    Ok(())
}

fn length_unit() -> Unit {
    Unit {
        dim: Dim::LENGTH,
        unit: "mm".into(),
        factor: 1e3,
    }
}

/// Read the allocation keys and targets of `raw` over the compiled `asm`.
pub(crate) fn spec(
    src: &Source,
    raw: &RawFile,
    asm: &Assembly,
    text: &str,
) -> Result<Spec, InputError> {
    let mut items: Vec<Item> = Vec::new();
    for p in raw.part.iter().flatten() {
        let pname = p.get_ref().name.get_ref();
        for t in p.get_ref().tolerance.iter().flatten() {
            let tr = t.get_ref();
            let Some(al) = &tr.allocate else { continue };
            let kind = tr.kind.get_ref().as_str();
            let feature = format!("{pname}.{}", tr.feature.get_ref());
            let field = format!("part `{pname}`.tolerance on `{}`", tr.feature.get_ref());
            not_measured(src, al, tr.data.is_some(), &field)?;
            let source = format!("{feature} {kind}");
            let name = format!("{feature}.{kind}");
            let len = length_unit();
            // The value's half zone per unit, and how it is written back.
            let (h, unit, edits) = match kind {
                "size" | "profile" => {
                    let h = if kind == "size" { 1.0 } else { 0.5 };
                    match (&tr.value, &tr.plus, &tr.minus) {
                        (Some(v), ..) => (h, length_unit(), vec![edit(v, 1.0, 0.0, &len)]),
                        (None, Some(p), Some(m)) => {
                            let pv = amount(src, p, &format!("{field}.plus"), &len)?;
                            let mv = amount(src, m, &format!("{field}.minus"), &len)?;
                            let c = 0.5 * (pv - mv);
                            // As `plus`/`minus` the value is the whole zone (size: its half).
                            let hh = if kind == "size" { 1.0 } else { 0.5 };
                            (
                                hh,
                                length_unit(),
                                vec![edit(p, hh, c, &len), edit(m, hh, -c, &len)],
                            )
                        }
                        _ => continue,
                    }
                }
                "position" | "flatness" => match &tr.value {
                    Some(v) => (0.5, length_unit(), vec![edit(v, 1.0, 0.0, &len)]),
                    None => continue,
                },
                "orientation" => {
                    let ang = Unit {
                        dim: Dim::ANGLE,
                        unit: "deg".into(),
                        factor: 180.0 / std::f64::consts::PI,
                    };
                    match (&tr.angle, &tr.value, &tr.length) {
                        (Some(a), ..) => (1.0, ang, vec![edit(a, 1.0, 0.0, &ang_unit())]),
                        (None, Some(v), Some(l)) => {
                            let lv = amount(src, l, &format!("{field}.length"), &len)?;
                            (1.0, ang, vec![edit(v, lv, 0.0, &len)])
                        }
                        _ => continue,
                    }
                }
                _ => continue,
            };
            items.push(item(src, al, &field, name, source, h, &unit, asm, edits)?);
        }
    }
    for v in raw.variation.iter().flatten() {
        let rv = v.get_ref();
        let Some(al) = &rv.allocate else { continue };
        let name = rv.name.get_ref().clone();
        let field = format!("variation `{name}`");
        not_measured(src, al, rv.data.is_some(), &field)?;
        let unit = match asm.variations.iter().find(|x| x.name() == name) {
            Some(crate::assembly::model::Variation::Scalar { unit, dim, .. }) => {
                let u = if unit.is_empty() {
                    "1".to_string()
                } else {
                    unit.clone()
                };
                let factor = if unit.is_empty() {
                    1.0
                } else {
                    unit_factor(unit, *dim).unwrap_or(1.0)
                };
                Unit {
                    dim: *dim,
                    unit: u,
                    factor,
                }
            }
            _ => Unit {
                dim: Dim::ANGLE_PER_LENGTH,
                unit: "deg/m".into(),
                factor: 180.0 / std::f64::consts::PI,
            },
        };
        let edits = vec![edit(&rv.value, 1.0, 0.0, &unit)];
        let source = format!("variation {name}");
        items.push(item(src, al, &field, name, source, 1.0, &unit, asm, edits)?);
    }
    for st in raw.stack.iter().flatten() {
        let sr = st.get_ref();
        let sname = sr.name.get_ref();
        let su = sr
            .unit
            .as_ref()
            .map(|u| u.get_ref().clone())
            .unwrap_or_else(|| "mm".into());
        let (dim, factor) = [Dim::LENGTH, Dim::ANGLE]
            .into_iter()
            .find_map(|d| unit_factor(&su, d).ok().map(|f| (d, 1.0 / f)))
            .unwrap_or((Dim::LENGTH, 1e3));
        let unit = Unit {
            dim,
            unit: su.clone(),
            factor,
        };
        for (k, c) in sr.contributors.get_ref().iter().enumerate() {
            let cr = c.get_ref();
            let Some(al) = &cr.allocate else { continue };
            let field = format!("stack `{sname}`.contributors[{k}]");
            not_measured(src, al, cr.data.is_some(), &field)?;
            if cr.measure.is_some() {
                return Err(src.error(
                    &al.span(),
                    &format!("{field}.allocate"),
                    "a contributor that is a measure has no tolerance of its own: allocate the \
                     tolerances of the parts it measures",
                ));
            }
            let cname = cr
                .name
                .as_ref()
                .map(|n| n.get_ref().clone())
                .unwrap_or_default();
            let name = format!("{sname}.{cname}");
            let (h, edits) = match (&cr.tol, &cr.plus, &cr.minus, &cr.sigma) {
                (Some(t), ..) => (1.0, vec![edit(t, 1.0, 0.0, &unit)]),
                (None, Some(p), Some(m), None) => {
                    let pv = amount(src, p, &format!("{field}.plus"), &unit)?;
                    let mv = amount(src, m, &format!("{field}.minus"), &unit)?;
                    let c = 0.5 * (pv - mv);
                    (1.0, vec![edit(p, 1.0, c, &unit), edit(m, 1.0, -c, &unit)])
                }
                (None, None, None, Some(s)) => (3.0, vec![edit(s, 1.0, 0.0, &unit)]),
                _ => {
                    return Err(src.error(
                        &al.span(),
                        &format!("{field}.allocate"),
                        "give the contributor a tolerance (`tol`, `plus`/`minus` or `sigma`) to \
                         allocate",
                    ));
                }
            };
            items.push(item(
                src,
                al,
                &field,
                name.clone(),
                name,
                h,
                &unit,
                asm,
                edits,
            )?);
        }
    }
    // Cpk targets.
    let default = match raw
        .study
        .as_ref()
        .and_then(|s| s.get_ref().cpk_target.as_ref())
    {
        Some(c) => positive(src, c, "study.cpk_target")?,
        None => DEFAULT_CPK,
    };
    // Every measure with limits, and each pretension's interference (held below 0, as the
    // study counts it).
    let mut cpk: Vec<Option<f64>> = asm
        .measures
        .iter()
        .enumerate()
        .map(|(k, m)| {
            let fit = asm.pretension.iter().any(|p| p.interference_measure == k);
            (fit || m.lsl.is_some() || m.usl.is_some()).then_some(default)
        })
        .collect();
    let own = raw
        .measure
        .iter()
        .flatten()
        .map(|m| {
            (
                m.get_ref().name.get_ref(),
                &m.get_ref().cpk_target,
                "measure",
            )
        })
        .chain(
            raw.stack
                .iter()
                .flatten()
                .map(|s| (s.get_ref().name.get_ref(), &s.get_ref().cpk_target, "stack")),
        );
    for (name, c, what) in own {
        let Some(c) = c else { continue };
        let field = format!("{what} `{name}`.cpk_target");
        let v = positive(src, c, &field)?;
        let Some(k) = asm.measures.iter().position(|m| &m.name == name) else {
            continue;
        };
        if cpk[k].is_none() {
            return Err(src.error(
                &c.span(),
                &field,
                "a Cpk target needs limits: give the measure `lsl`, `usl` or both",
            ));
        }
        cpk[k] = Some(v);
    }
    let mut paths = Vec::new();
    let stiff = raw.mechanism.as_ref().map(|m| &m.get_ref().stiffness);
    for p in [
        stiff.and_then(|s| s.get_ref().csv.as_ref()),
        stiff.and_then(|s| s.get_ref().dmig.as_ref()),
        raw.study
            .as_ref()
            .and_then(|s| s.get_ref().without_tooling.as_ref()),
    ]
    .into_iter()
    .flatten()
    {
        paths.push((p.span(), p.get_ref().clone()));
    }
    let name = &raw.assembly.get_ref().name;
    Ok(Spec {
        items,
        cpk,
        text: text.to_string(),
        paths,
        name: (name.span(), name.get_ref().clone()),
    })
}

fn ang_unit() -> Unit {
    Unit {
        dim: Dim::ANGLE,
        unit: "deg".into(),
        factor: 180.0 / std::f64::consts::PI,
    }
}

fn positive(src: &Source, c: &Spanned<f64>, field: &str) -> Result<f64, InputError> {
    let v = *c.get_ref();
    if !(v.is_finite() && v > 0.0) {
        return Err(src.error(
            &c.span(),
            field,
            format!("a Cpk target is a number > 0, e.g. 1.33, got {v}"),
        ));
    }
    Ok(v)
}
