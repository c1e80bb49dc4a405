//! `[[stack]]`: one-dimensional dimension chains. Each contributor is a dimension with its
//! tolerance (a variation source of the chain's dimension, drawn like any other input) or a
//! measure of the 3-D assembly; the result is a measure of kind `Stack` (the signed sum), so
//! its capability, contributions, worst case, RSS and Monte Carlo come out with the others.

use toml::Spanned;

use super::error::{InputError, Source};
use super::raw::{DISTRIBUTIONS, RawContributor, RawStack, SValue};
use crate::assembly::distribution::Shape;
use crate::assembly::model::{
    Effect, Input, Measure, MeasureKind, StackSource, StackTerm, Variation,
};
use crate::units::{Dim, MAX_LENGTH_M, MAX_SI, parse_quantity, unit_factor};

/// Where the chains add their sources and results.
pub(super) struct Sinks<'a> {
    pub inputs: &'a mut Vec<Input>,
    pub variations: &'a mut Vec<Variation>,
    pub measures: &'a mut Vec<Measure>,
}

/// A value of the chain: a plain number in the chain's unit, or a string with its own unit.
fn value(
    src: &Source,
    v: &SValue,
    field: &str,
    dim: Dim,
    unit: &str,
    f: f64,
) -> Result<f64, InputError> {
    let x = match v.get_ref() {
        toml::Value::Float(x) => *x * f,
        toml::Value::Integer(i) => *i as f64 * f,
        toml::Value::String(s) => {
            parse_quantity(s, dim).map_err(|e| src.error(&v.span(), field, e.to_string()))?
        }
        other => {
            return Err(src.error(
                &v.span(),
                field,
                format!(
                    "expected a number in {unit} or a string with a unit such as \"0.1 {unit}\", \
                     found a {}",
                    other.type_str()
                ),
            ));
        }
    };
    if !x.is_finite() {
        return Err(src.error(&v.span(), field, "not a finite number"));
    }
    // The bounds `parse_quantity` holds a quantity with its unit to, for a plain number too.
    let (max, what) = if dim == Dim::LENGTH {
        (MAX_LENGTH_M, "10 km")
    } else {
        (MAX_SI, "1e15 in SI units")
    };
    if x.abs() > max {
        return Err(src.error(
            &v.span(),
            field,
            format!(
                "{} {unit} is out of range: a quantity's magnitude is at most {what}",
                x / f
            ),
        ));
    }
    Ok(x)
}

/// Adds one `[[stack]]`: its contributors' sources and the result measure.
pub(super) fn add_stack(
    src: &Source,
    raw: &Spanned<RawStack>,
    sinks: &mut Sinks,
) -> Result<(), InputError> {
    let st = raw.get_ref();
    let name = st.name.get_ref().clone();
    let field = format!("stack `{name}`");
    if name.is_empty() || name.contains('.') {
        return Err(src.error(
            &st.name.span(),
            &format!("{field}.name"),
            "a stack name is not empty and has no `.`",
        ));
    }
    if sinks.measures.iter().any(|m| m.name == name) {
        return Err(src.error(
            &st.name.span(),
            &format!("{field}.name"),
            format!("`{name}` is already a measure or stack name"),
        ));
    }
    let unit = st
        .unit
        .as_ref()
        .map(|u| u.get_ref().clone())
        .unwrap_or_else(|| "mm".to_string());
    let (dim, f) = [Dim::LENGTH, Dim::ANGLE]
        .into_iter()
        .find_map(|d| unit_factor(&unit, d).ok().map(|f| (d, f)))
        .ok_or_else(|| {
            let sp = st.unit.as_ref().map(|u| u.span()).unwrap_or(st.name.span());
            src.error(
                &sp,
                &format!("{field}.unit"),
                format!("`{unit}` is not a length or angle unit; e.g. mm, in, um, deg, arcmin"),
            )
        })?;
    let list = st.contributors.get_ref();
    if list.is_empty() {
        return Err(src.error(
            &st.contributors.span(),
            &format!("{field}.contributors"),
            "a stack needs at least one contributor",
        ));
    }
    let mut terms = Vec::with_capacity(list.len());
    let mut seen: Vec<String> = Vec::new();
    for (k, c) in list.iter().enumerate() {
        let cf = format!("{field}.contributors[{k}]");
        let term = contributor(src, c, &cf, &name, dim, &unit, f, &mut seen, sinks)?;
        terms.push(term);
    }
    let lim = |v: &Option<SValue>, what: &str| -> Result<Option<f64>, InputError> {
        v.as_ref()
            .map(|v| value(src, v, &format!("{field}.{what}"), dim, &unit, f))
            .transpose()
    };
    let (lsl, usl) = (lim(&st.lsl, "lsl")?, lim(&st.usl, "usl")?);
    if let (Some(l), Some(u)) = (lsl, usl)
        && l >= u
    {
        return Err(src.error(
            &st.lsl.as_ref().expect("lsl given").span(),
            &format!("{field}.lsl"),
            format!("LSL {} must be below USL {} (in {unit})", l / f, u / f),
        ));
    }
    sinks.measures.push(Measure {
        name,
        kind: MeasureKind::Stack { terms },
        unit,
        unit_factor: 1.0 / f,
        lsl,
        usl,
        nominal: 0.0,
        drawn: 0.0,
    });
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn contributor(
    src: &Source,
    raw: &Spanned<RawContributor>,
    cf: &str,
    stack: &str,
    dim: Dim,
    unit: &str,
    f: f64,
    seen: &mut Vec<String>,
    sinks: &mut Sinks,
) -> Result<StackTerm, InputError> {
    let c = raw.get_ref();
    let span = raw.span();
    let sign = match &c.sign {
        None => 1.0,
        Some(s) if *s.get_ref() == 1 => 1.0,
        Some(s) if *s.get_ref() == -1 => -1.0,
        Some(s) => {
            return Err(src.error(
                &s.span(),
                &format!("{cf}.sign"),
                format!("sign is +1 or -1, got {}", s.get_ref()),
            ));
        }
    };
    let cname = c
        .name
        .as_ref()
        .or(c.measure.as_ref())
        .map(|n| n.get_ref().clone())
        .ok_or_else(|| src.error(&span, cf, "a contributor needs `name` (or `measure`)"))?;
    if seen.contains(&cname) {
        let sp = c
            .name
            .as_ref()
            .or(c.measure.as_ref())
            .expect("named")
            .span();
        return Err(src.error(
            &sp,
            &format!("{cf}.name"),
            format!("contributor `{cname}` appears twice in stack `{stack}`"),
        ));
    }
    seen.push(cname.clone());
    if let Some(m) = &c.measure {
        let given = [
            ("nominal", c.nominal.is_some()),
            ("tol", c.tol.is_some()),
            ("plus", c.plus.is_some()),
            ("minus", c.minus.is_some()),
            ("sigma", c.sigma.is_some()),
            ("dist", c.dist.is_some()),
            ("sigma_level", c.sigma_level.is_some()),
            ("shape", c.shape.is_some()),
            ("alpha", c.alpha.is_some()),
            ("beta", c.beta.is_some()),
            ("data", c.data.is_some()),
        ];
        if let Some((what, _)) = given.iter().find(|g| g.1) {
            return Err(src.error(
                &span,
                &format!("{cf}.{what}"),
                "a contributor that is a measure takes its value and variation from the assembly: \
                 give only `measure`, `sign` and `name`",
            ));
        }
        let mi = sinks
            .measures
            .iter()
            .position(|x| &x.name == m.get_ref())
            .ok_or_else(|| {
                let names: Vec<&str> = sinks.measures.iter().map(|x| x.name.as_str()).collect();
                src.error(
                    &m.span(),
                    &format!("{cf}.measure"),
                    format!(
                        "unknown measure `{}`; defined before this stack: {}",
                        m.get_ref(),
                        if names.is_empty() {
                            "none".to_string()
                        } else {
                            names.join(", ")
                        }
                    ),
                )
            })?;
        let mu = &sinks.measures[mi].unit;
        if unit_factor(mu, dim).is_err() {
            return Err(src.error(
                &m.span(),
                &format!("{cf}.measure"),
                format!(
                    "measure `{}` is reported in `{mu}`, not {} like the stack (in {unit})",
                    m.get_ref(),
                    dim.describe()
                ),
            ));
        }
        return Ok(StackTerm {
            sign,
            of: StackSource::Measure(mi),
        });
    }
    let nominal = c
        .nominal
        .as_ref()
        .ok_or_else(|| src.error(&span, cf, "a contributor needs `nominal` (or `measure`)"))?;
    let nominal = value(src, nominal, &format!("{cf}.nominal"), dim, unit, f)?;
    let nonneg = |v: &SValue, what: &str| -> Result<f64, InputError> {
        let x = value(src, v, &format!("{cf}.{what}"), dim, unit, f)?;
        if x < 0.0 {
            return Err(src.error(
                &v.span(),
                &format!("{cf}.{what}"),
                format!("`{what}` is a magnitude, >= 0; got {}", x / f),
            ));
        }
        Ok(x)
    };
    let shape = match &c.dist {
        Some(d) => Shape::parse(d.get_ref()).map_err(|_| {
            src.error(
                &d.span(),
                &format!("{cf}.dist"),
                format!(
                    "unknown distribution `{}`; valid: {}",
                    d.get_ref(),
                    DISTRIBUTIONS.join(", ")
                ),
            )
        })?,
        None => Shape::Normal,
    };
    let level = c.sigma_level.as_ref().map(|s| *s.get_ref()).unwrap_or(3.0);
    // The zone as (half width, centre offset from nominal).
    let (half, shift, level) = match (&c.tol, &c.plus, &c.minus, &c.sigma) {
        (Some(t), None, None, None) => (nonneg(t, "tol")?, 0.0, level),
        (None, Some(p), Some(m), None) => {
            let hi = value(src, p, &format!("{cf}.plus"), dim, unit, f)?;
            let lo = nonneg(m, "minus")?;
            if hi + lo < 0.0 {
                return Err(src.error(
                    &p.span(),
                    &format!("{cf}.plus"),
                    format!(
                        "the zone [nominal - {}, nominal + {}] {unit} is empty: plus must be >= \
                         -minus",
                        lo / f,
                        hi / f
                    ),
                ));
            }
            (0.5 * (hi + lo), 0.5 * (hi - lo), level)
        }
        (None, None, None, Some(s)) => {
            if c.dist.is_some() && shape != Shape::Normal || c.sigma_level.is_some() {
                return Err(src.error(
                    &s.span(),
                    &format!("{cf}.sigma"),
                    "`sigma` gives a normal contributor: leave out `dist` (or give normal) and \
                     `sigma_level`",
                ));
            }
            (3.0 * nonneg(s, "sigma")?, 0.0, 3.0)
        }
        (None, None, None, None) => (0.0, 0.0, level),
        (None, Some(_), None, None) | (None, None, Some(_), None) => {
            return Err(src.error(
                &span,
                cf,
                "an asymmetric tolerance needs both `plus` and `minus`",
            ));
        }
        _ => {
            return Err(src.error(
                &span,
                cf,
                "give one tolerance: `tol` (+/-), `plus` with `minus`, or `sigma`",
            ));
        }
    };
    if let Some(d) = &c.data
        && (half == 0.0 || c.sigma.is_some())
    {
        return Err(src.error(
            &d.span(),
            &format!("{cf}.data"),
            "measured data needs the drawing's tolerance beside it (`tol`, or `plus` with \
             `minus`): the zone stays the limits for worst case",
        ));
    }
    let law = super::data::Law {
        dist: &c.dist,
        sigma_level: c.sigma_level.as_ref().map(|s| s.span()),
        mean_shift: None,
        shape: &c.shape,
        alpha: &c.alpha,
        beta: &c.beta,
        data: &c.data,
    };
    let at = super::data::Place {
        field: cf,
        dim,
        unit: Some(unit.to_string()),
        radial: false,
        span: &span,
        per: 1.0,
    };
    let dist = super::data::law(src, &law, shape, half, level, shift, &at)?;
    let full = format!("{stack}.{cname}");
    if sinks.variations.iter().any(|v| v.name() == full) {
        return Err(src.error(
            &span,
            &format!("{cf}.name"),
            format!("`{full}` is already the name of a variation source"),
        ));
    }
    let vi = sinks.variations.len();
    sinks.variations.push(Variation::Scalar {
        name: full.clone(),
        nominal,
        unit: unit.to_string(),
        dim,
    });
    if half > 0.0 || shift != 0.0 || dist.is_measured() {
        sinks.inputs.push(Input {
            name: full.clone(),
            source: full,
            kind: crate::assembly::SourceKind::Variation,
            dist,
            effect: Effect::Variation { variation: vi },
        });
    }
    Ok(StackTerm {
        sign,
        of: StackSource::Variation(vi),
    })
}
