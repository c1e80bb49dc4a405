//! The distribution of a tolerance, variation or stack contributor: a shape in its zone (with
//! the skewed shapes' parameters), or measured data (`data = { ... }`): a CSV column or the
//! characteristic actuals of a QIF results file, resampled or fitted, or the SPC summary.

use std::ops::Range;
use std::path::Path;

use toml::Spanned;

use super::error::{InputError, Source};
use super::raw::{FITS, RawData, SValue};
use crate::assembly::distribution::{
    BETA_SHAPE, Dist, DistError, LOGNORMAL_SHAPE, Measured, Shape, WEIBULL_SHAPE,
};
use crate::stats::fit::{self, Fit};
use crate::units::{Dim, parse_quantity, split_number, unit_factor};

/// The keys that give an input its distribution.
pub(crate) struct Law<'a> {
    /// `dist`.
    pub dist: &'a Option<Spanned<String>>,
    /// `sigma_level` given.
    pub sigma_level: Option<Range<usize>>,
    /// `mean_shift` given.
    pub mean_shift: Option<Range<usize>>,
    /// `shape`.
    pub shape: &'a Option<Spanned<f64>>,
    /// `alpha`.
    pub alpha: &'a Option<Spanned<f64>>,
    /// `beta`.
    pub beta: &'a Option<Spanned<f64>>,
    /// `data`.
    pub data: &'a Option<Spanned<RawData>>,
}

/// Where the input sits and what it is.
pub(crate) struct Place<'a> {
    /// The field path, e.g. `part[1].tolerance[2]`.
    pub field: &'a str,
    /// The input's dimension.
    pub dim: Dim,
    /// The unit the tolerance, variation or stack is written in (data's default unit).
    pub unit: Option<String>,
    /// Whether the input is an axis of a position zone (rayleigh applies).
    pub radial: bool,
    /// The span of the whole table, for errors without a key of their own.
    pub span: &'a Range<usize>,
    /// The input's SI value per SI value of its data: 1, or 1 / length for an orientation
    /// written as a zone over a length (its data the rise over that length).
    pub per: f64,
}

/// The unit a quantity string is written in (`"0.10 mm"` -> `mm`), if any.
pub(crate) fn unit_of(v: &SValue) -> Option<String> {
    match v.get_ref() {
        toml::Value::String(s) => split_number(s)
            .map(|(_, u)| u.trim().to_string())
            .filter(|u| !u.is_empty()),
        _ => None,
    }
}

/// The distribution of an input in the zone `shift +/- half` (SI; `shift` the zone's centre
/// plus any mean shift) with the shape `shape` at `level` sigmas, or from its measured data.
pub(crate) fn law(
    src: &Source,
    keys: &Law,
    shape: Shape,
    half: f64,
    level: f64,
    shift: f64,
    at: &Place,
) -> Result<Dist, InputError> {
    let field = at.field;
    if let Some(d) = keys.data {
        no_shape_keys(src, keys, field)?;
        if let Some(c) = &d.get_ref().columns {
            return Err(src.error(
                &c.span(),
                &format!("{field}.data.columns"),
                "`columns` gives one CSV column per input of a position or orientation \
                 tolerance; this input has one: give `column`",
            ));
        }
        return measured(src, d, half, shift, at);
    }
    zone_law(src, keys, shape, half, level, shift, at)
}

/// The distributions of the inputs `inputs` of one tolerance (a position's x, y[, z], an
/// orientation's rx, ry), each in the zone `shift +/- half` with the shape `shape`, or from
/// measured data: one CSV column per input, in their order, row by row the same part.
/// Resampled (the default), whole rows are drawn, which keeps the measured dependence between
/// the columns ([`Dist::empirical_rows`]); a fitted family is fitted to each column alone.
#[allow(clippy::too_many_arguments)]
pub(crate) fn laws(
    src: &Source,
    keys: &Law,
    shape: Shape,
    half: f64,
    level: f64,
    shift: f64,
    at: &Place,
    kind: &str,
    inputs: &[String],
) -> Result<Vec<Dist>, InputError> {
    let Some(d) = keys.data else {
        let dist = zone_law(src, keys, shape, half, level, shift, at)?;
        return Ok(vec![dist; inputs.len()]);
    };
    let field = format!("{}.data", at.field);
    no_shape_keys(src, keys, at.field)?;
    let raw = d.get_ref();
    let span = d.span();
    let names = inputs
        .iter()
        .map(|n| format!("`{n}`"))
        .collect::<Vec<_>>()
        .join(", ");
    let wanted = format!(
        "a {kind} tolerance has {} inputs ({names}): give `csv` with `columns = [...]`, one \
         column of deviations per input in that order",
        inputs.len()
    );
    if let Some(c) = &raw.column {
        return Err(src.error(&c.span(), &format!("{field}.column"), wanted));
    }
    let other = [
        ("qif", raw.qif.as_ref().map(|x| x.span())),
        (
            "characteristic",
            raw.characteristic.as_ref().map(|x| x.span()),
        ),
        ("mean", raw.mean.as_ref().map(|x| x.span())),
        ("sigma", raw.sigma.as_ref().map(|x| x.span())),
        ("n", raw.n.as_ref().map(|x| x.span())),
    ];
    if let Some((key, Some(sp))) = other.iter().find(|o| o.1.is_some()) {
        return Err(src.error(sp, &format!("{field}.{key}"), wanted));
    }
    let (Some(csv), Some(cols)) = (&raw.csv, &raw.columns) else {
        return Err(src.error(&span, &field, wanted));
    };
    if cols.get_ref().len() != inputs.len() {
        return Err(src.error(
            &cols.span(),
            &format!("{field}.columns"),
            format!(
                "{} column(s) for {} inputs: {wanted}",
                cols.get_ref().len(),
                inputs.len()
            ),
        ));
    }
    let (unit, f) = data_unit(src, raw, &span, &field, at, None)?;
    let path = base_dir(src).join(csv.get_ref());
    let columns: Vec<&str> = cols
        .get_ref()
        .iter()
        .map(|c| c.get_ref().as_str())
        .collect();
    let values = read_csv_columns(src, &csv.span(), &field, &path, &columns)?;
    let x: Vec<Vec<f64>> = values
        .iter()
        .map(|v| v.iter().map(|v| v * f).collect())
        .collect();
    let rows = raw
        .fit
        .as_ref()
        .is_none_or(|ft| ft.get_ref() == "empirical");
    let mut out = Vec::with_capacity(inputs.len());
    for (i, col) in columns.iter().enumerate() {
        let origin = format!("{} column {col}", csv.get_ref());
        let dist = if rows && i > 0 {
            let d = Dist::empirical_rows(half, shift, &x[0], &x[i])
                .map_err(|e| src.error(&span, &field, e.to_string()))?;
            let (mean, sd) = fit::mean_sd(&x[i]);
            let mut report = Measured::summary(
                format!("{origin}, rows drawn with {}", columns[0]),
                &unit,
                f,
                x[i].len(),
                mean,
                sd,
                "empirical",
                Vec::new(),
            );
            report.normality_p = fit::fit_normal(&x[i])
                .ok()
                .map(|ft| fit::normal_p_value(ft.anderson_darling, x[i].len()));
            d.with_report(report)
        } else {
            from_values(
                src, raw, &span, &field, origin, &unit, f, &x[i], half, shift, at,
            )?
        };
        out.push(dist);
    }
    Ok(out)
}

/// Refuses the assumed-shape keys beside measured `data`.
fn no_shape_keys(src: &Source, keys: &Law, field: &str) -> Result<(), InputError> {
    {
        let given = [
            ("dist", keys.dist.as_ref().map(|d| d.span())),
            ("sigma_level", keys.sigma_level.clone()),
            ("mean_shift", keys.mean_shift.clone()),
            ("shape", keys.shape.as_ref().map(|d| d.span())),
            ("alpha", keys.alpha.as_ref().map(|d| d.span())),
            ("beta", keys.beta.as_ref().map(|d| d.span())),
        ];
        if let Some((what, Some(sp))) = given.iter().find(|g| g.1.is_some()) {
            return Err(src.error(
                sp,
                &format!("{field}.{what}"),
                "measured `data` gives the distribution: leave out `dist`, `sigma_level`, \
                 `mean_shift`, `shape`, `alpha` and `beta` (the zone stays the drawing's)",
            ));
        }
    }
    Ok(())
}

/// The distribution of an input in its zone with an assumed shape (no `data`).
fn zone_law(
    src: &Source,
    keys: &Law,
    shape: Shape,
    half: f64,
    level: f64,
    shift: f64,
    at: &Place,
) -> Result<Dist, InputError> {
    let field = at.field;
    if shape == Shape::Rayleigh && !at.radial {
        let sp = keys
            .dist
            .as_ref()
            .map(|d| d.span())
            .unwrap_or(at.span.clone());
        return Err(src.error(
            &sp,
            &format!("{field}.dist"),
            "rayleigh is the radial deviation of a position tolerance of an axis (a hole, pin, \
             slot or roller): use it there, or lognormal / weibull for a one-sided skew",
        ));
    }
    let param = |v: &Option<Spanned<f64>>, key: &str, applies: bool, default: f64| match v {
        Some(x) if !applies => Err(src.error(
            &x.span(),
            &format!("{field}.{key}"),
            format!(
                "`{key}` is a parameter of {}, not of a {} distribution",
                if key == "shape" {
                    "a lognormal (sigma of the log) or Weibull (k)"
                } else {
                    "a beta"
                },
                shape.name()
            ),
        )),
        Some(x) if !(*x.get_ref() > 0.0 && x.get_ref().is_finite()) => Err(src.error(
            &x.span(),
            &format!("{field}.{key}"),
            format!("`{key}` must be a number > 0, got {}", x.get_ref()),
        )),
        Some(x) => Ok(*x.get_ref()),
        None => Ok(default),
    };
    let skew = matches!(shape, Shape::Lognormal | Shape::Weibull);
    let s = param(
        keys.shape,
        "shape",
        skew,
        if shape == Shape::Weibull {
            WEIBULL_SHAPE
        } else {
            LOGNORMAL_SHAPE
        },
    )?;
    let a = param(keys.alpha, "alpha", shape == Shape::Beta, BETA_SHAPE.0)?;
    let b = param(keys.beta, "beta", shape == Shape::Beta, BETA_SHAPE.1)?;
    let args = if shape == Shape::Beta {
        [a, b]
    } else {
        [s, 0.0]
    };
    Dist::with_args(shape, half, level, shift, args).map_err(|e| {
        let sp = keys.sigma_level.clone().unwrap_or(at.span.clone());
        let field = match (&e, &keys.sigma_level) {
            (DistError::BadSigmaLevel(_), Some(_)) => format!("{field}.sigma_level"),
            _ => field.to_string(),
        };
        src.error(&sp, &field, e.to_string())
    })
}

/// A distribution from measured data in the zone `shift +/- half`.
fn measured(
    src: &Source,
    d: &Spanned<RawData>,
    half: f64,
    shift: f64,
    at: &Place,
) -> Result<Dist, InputError> {
    let field = format!("{}.data", at.field);
    let raw = d.get_ref();
    let span = d.span();
    let qif_values = match (&raw.qif, &raw.characteristic) {
        (Some(q), Some(ch)) if raw.csv.is_none() => {
            let path = base_dir(src).join(q.get_ref());
            Some(super::qif::read_characteristic(
                src,
                &q.span(),
                &field,
                &path,
                ch.get_ref(),
            )?)
        }
        _ => None,
    };
    let (unit, f) = data_unit(src, raw, &span, &field, at, qif_values.as_ref())?;
    let bad = |e: crate::assembly::distribution::DistError| src.error(&span, &field, e.to_string());
    // The SPC summary form: a normal of that mean and sigma.
    if raw.mean.is_some() || raw.sigma.is_some() || raw.n.is_some() {
        if let Some(k) = [("csv", raw.csv.is_some()), ("qif", raw.qif.is_some())]
            .iter()
            .find(|k| k.1)
        {
            return Err(src.error(
                &span,
                &format!("{field}.{}", k.0),
                "give either measured values (`csv` or `qif`) or the SPC summary (`mean`, \
                 `sigma`, `n`), not both",
            ));
        }
        let (Some(m), Some(s), Some(n)) = (&raw.mean, &raw.sigma, &raw.n) else {
            return Err(src.error(
                &span,
                &field,
                "the SPC summary needs all of `mean`, `sigma` (in the data's unit) and `n` (the \
                 sample size)",
            ));
        };
        if let Some(fit) = &raw.fit
            && fit.get_ref() != "normal"
        {
            return Err(src.error(
                &fit.span(),
                &format!("{field}.fit"),
                "an SPC summary (mean, sigma, n) is a normal: leave out `fit` or give normal",
            ));
        }
        let mean = number(src, m, &field, "mean", &unit, f, at)?;
        let sigma = number(src, s, &field, "sigma", &unit, f, at)?;
        if sigma.is_nan() || sigma <= 0.0 {
            return Err(src.error(&s.span(), &format!("{field}.sigma"), "sigma must be > 0"));
        }
        let count = *n.get_ref();
        if count < 2 {
            return Err(src.error(
                &n.span(),
                &format!("{field}.n"),
                format!("the sample size must be at least 2, got {count}"),
            ));
        }
        let dist = Dist::fitted(Shape::Normal, half, shift, [mean, sigma, 0.0]).map_err(bad)?;
        let report = Measured::summary(
            "SPC summary (mean, sigma, n)".into(),
            &unit,
            f,
            count as usize,
            mean,
            sigma,
            "normal",
            vec![("mean".into(), mean / f), ("sigma".into(), sigma / f)],
        );
        return Ok(dist.with_report(report));
    }
    let (origin, values) = match (&raw.csv, &raw.qif) {
        (Some(csv), None) => {
            let col = raw.column.as_ref().ok_or_else(|| {
                src.error(
                    &csv.span(),
                    &format!("{field}.column"),
                    "give the CSV `column` to read",
                )
            })?;
            let path = base_dir(src).join(csv.get_ref());
            let v = read_csv_column(src, &csv.span(), &field, &path, col.get_ref())?;
            (format!("{} column {}", csv.get_ref(), col.get_ref()), v)
        }
        (None, Some(q)) => {
            let ch = raw.characteristic.as_ref().ok_or_else(|| {
                src.error(
                    &q.span(),
                    &format!("{field}.characteristic"),
                    "give the QIF `characteristic` to read, by its name",
                )
            })?;
            let v = qif_values.map(|q| q.values).unwrap_or_default();
            (
                format!("{} characteristic {}", q.get_ref(), ch.get_ref()),
                v,
            )
        }
        (Some(c), Some(_)) => {
            return Err(src.error(
                &c.span(),
                &field,
                "give one source of values: `csv` with `column` or `qif` with `characteristic`",
            ));
        }
        (None, None) => {
            return Err(src.error(
                &span,
                &field,
                "give `csv = \"file.csv\"` with `column`, `qif = \"file.qif\"` with \
                 `characteristic`, or the SPC summary `mean`, `sigma`, `n`",
            ));
        }
    };
    let x: Vec<f64> = values.iter().map(|v| v * f).collect();
    from_values(
        src, raw, &span, &field, origin, &unit, f, &x, half, shift, at,
    )
}

/// The data's unit and the input's SI value of one of it: `unit`, else the QIF file's own,
/// else the unit the input is written in (times [`Place::per`]).
fn data_unit(
    src: &Source,
    raw: &RawData,
    span: &Range<usize>,
    field: &str,
    at: &Place,
    qif: Option<&super::qif::QifValues>,
) -> Result<(String, f64), InputError> {
    let file_unit = qif.and_then(|q| {
        let f = if at.dim == Dim::LENGTH {
            q.linear
        } else if at.dim == Dim::ANGLE {
            q.angular
        } else {
            None
        }?;
        let known = [
            ("m", 1.0),
            ("mm", 1e-3),
            ("in", 0.0254),
            ("um", 1e-6),
            ("deg", std::f64::consts::PI / 180.0),
            ("rad", 1.0),
        ];
        let name = known
            .iter()
            .find(|(n, k)| (k - f).abs() <= 1e-9 * k && unit_factor(n, at.dim).is_ok())
            .map(|(n, _)| n.to_string())
            .unwrap_or_else(|| format!("the QIF file's unit ({f} {})", at.dim.si_unit()));
        Some((name, f))
    });
    let (unit, f) = match (&raw.unit, file_unit, &at.unit) {
        (Some(u), _, _) => {
            let f = unit_factor(u.get_ref(), at.dim)
                .map_err(|e| src.error(&u.span(), &format!("{field}.unit"), e.to_string()))?;
            (u.get_ref().clone(), f)
        }
        (None, Some(uf), _) => uf,
        (None, None, Some(u)) => match unit_factor(u, at.dim) {
            Ok(f) => (u.clone(), f),
            Err(_) => {
                return Err(src.error(
                    span,
                    &format!("{field}.unit"),
                    format!("give the data's `unit`, of {}", at.dim.describe()),
                ));
            }
        },
        (None, None, None) => {
            if at.dim == Dim::NONE {
                (String::new(), 1.0)
            } else {
                return Err(src.error(
                    span,
                    &format!("{field}.unit"),
                    format!("give the data's `unit`, of {}", at.dim.describe()),
                ));
            }
        }
    };
    Ok((unit, f * at.per))
}

/// A number of the data (`key`): in its unit (`f` the input's SI value of one), or a quantity
/// with a unit of the data's dimension.
fn number(
    src: &Source,
    v: &SValue,
    field: &str,
    key: &str,
    unit: &str,
    f: f64,
    at: &Place,
) -> Result<f64, InputError> {
    match v.get_ref() {
        toml::Value::Float(x) => Ok(*x * f),
        toml::Value::Integer(i) => Ok(*i as f64 * f),
        toml::Value::String(s) => parse_quantity(s, at.dim)
            .map(|q| q * at.per)
            .map_err(|e| src.error(&v.span(), &format!("{field}.{key}"), e.to_string())),
        other => Err(src.error(
            &v.span(),
            &format!("{field}.{key}"),
            format!(
                "expected a number in {unit} or a quantity with a unit, found a {}",
                other.type_str()
            ),
        )),
    }
}

/// The distribution of the measured values `x` (the input's SI values): resampled or the
/// fitted family (`fit`), with its report.
#[allow(clippy::too_many_arguments)]
fn from_values(
    src: &Source,
    raw: &RawData,
    span: &Range<usize>,
    field: &str,
    origin: String,
    unit: &str,
    f: f64,
    x: &[f64],
    half: f64,
    shift: f64,
    at: &Place,
) -> Result<Dist, InputError> {
    let bad = |e: crate::assembly::distribution::DistError| src.error(span, field, e.to_string());
    let fit_name = raw.fit.as_ref().map(|x| x.get_ref().as_str());
    let threshold = match &raw.threshold {
        Some(t) => number(src, t, field, "threshold", unit, f, at)?,
        None => shift - half,
    };
    let (mean, sd) = fit::mean_sd(x);
    let normality = fit::fit_normal(x).ok().map(|ft| ft.anderson_darling);
    let param_list = |ft: &Fit| -> Vec<(String, f64)> {
        match ft.family {
            fit::Family::Normal => vec![
                ("mean".into(), ft.params[0] / f),
                ("sigma".into(), ft.params[1] / f),
            ],
            fit::Family::Lognormal => vec![
                ("sigma_log".into(), ft.params[0]),
                ("scale".into(), ft.params[1] / f),
                ("threshold".into(), ft.params[2] / f),
            ],
            fit::Family::Weibull => vec![
                ("k".into(), ft.params[0]),
                ("lambda".into(), ft.params[1] / f),
                ("threshold".into(), ft.params[2] / f),
            ],
        }
    };
    let fit_err = |e: fit::FitError| {
        let sp = raw.fit.as_ref().map(|x| x.span()).unwrap_or(span.clone());
        src.error(&sp, &format!("{field}.fit"), format!("{origin}: {e}"))
    };
    let (dist, model, params, ad, candidates) = match fit_name.unwrap_or("empirical") {
        "empirical" => {
            let d = Dist::empirical(half, shift, x).map_err(bad)?;
            (d, "empirical", Vec::new(), None, Vec::new())
        }
        name @ ("normal" | "lognormal" | "weibull" | "best") => {
            let fits = match name {
                "normal" => vec![fit::fit_normal(x).map_err(fit_err)?],
                "lognormal" => vec![fit::fit_lognormal(x, threshold).map_err(fit_err)?],
                "weibull" => vec![fit::fit_weibull(x, threshold).map_err(fit_err)?],
                _ => fit::fit_best(x, threshold).map_err(fit_err)?,
            };
            let best = fits[0];
            let shape = match best.family {
                fit::Family::Normal => Shape::Normal,
                fit::Family::Lognormal => Shape::Lognormal,
                fit::Family::Weibull => Shape::Weibull,
            };
            let d = Dist::fitted(shape, half, shift, best.params).map_err(bad)?;
            let candidates = if name == "best" {
                fits.iter()
                    .map(|ft| (ft.family.name().to_string(), ft.anderson_darling))
                    .collect()
            } else {
                Vec::new()
            };
            (
                d,
                best.family.name(),
                param_list(&best),
                Some(best.anderson_darling),
                candidates,
            )
        }
        other => {
            let sp = raw.fit.as_ref().map(|x| x.span()).unwrap_or(span.clone());
            return Err(src.error(
                &sp,
                &format!("{field}.fit"),
                format!("unknown fit `{other}`; valid: {}", FITS.join(", ")),
            ));
        }
    };
    let mut report = Measured::summary(origin, unit, f, x.len(), mean, sd, model, params);
    report.anderson_darling = ad;
    report.normality_p = normality.map(|a| fit::normal_p_value(a, x.len()));
    report.candidates = candidates;
    Ok(dist.with_report(report))
}

/// The folder of the assembly file, which data paths are relative to.
fn base_dir(src: &Source) -> &Path {
    src.file.parent().unwrap_or(Path::new("."))
}

/// The values of column `column` of a CSV file with a header row: every non-blank cell a
/// finite number; at least two. Errors name the CSV file, line and column.
pub(crate) fn read_csv_column(
    src: &Source,
    at: &Range<usize>,
    field: &str,
    path: &Path,
    column: &str,
) -> Result<Vec<f64>, InputError> {
    Ok(read_csv_columns(src, at, field, path, &[column])?.remove(0))
}

/// The values of the columns `columns` of a CSV file with a header row, one vector per column,
/// row by row: every non-blank cell a finite number, a row with every column or none (a blank
/// row, or blank cells only, is no measurement); at least two rows. Errors name the CSV file,
/// line and column.
pub(crate) fn read_csv_columns(
    src: &Source,
    at: &Range<usize>,
    field: &str,
    path: &Path,
    columns: &[&str],
) -> Result<Vec<Vec<f64>>, InputError> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        src.error(
            at,
            &format!("{field}.csv"),
            format!("cannot read `{}`: {e}", path.display()),
        )
    })?;
    let csv = Source::new(path, text);
    let text = csv.text.as_str();
    let mut lines = text.split('\n').scan(0usize, |start, line| {
        let s = *start;
        *start += line.len() + 1;
        Some((s, line.strip_suffix('\r').unwrap_or(line)))
    });
    let header = lines
        .by_ref()
        .find(|(_, l)| !l.trim().is_empty())
        .ok_or_else(|| {
            csv.error(
                &(0..0),
                "header",
                "the file is empty: give a header row of column names",
            )
        })?;
    let names: Vec<&str> = header
        .1
        .split(',')
        .map(|c| c.trim().trim_matches('"'))
        .collect();
    let mut ks = Vec::with_capacity(columns.len());
    for column in columns {
        let Some(k) = names.iter().position(|n| n == column) else {
            let hint = super::error::nearest(column, names.iter().copied())
                .map(|s| format!(" (did you mean `{s}`?)"))
                .unwrap_or_default();
            return Err(csv.error(
                &(header.0..header.0),
                "header",
                format!("no column `{column}`{hint}; columns: {}", names.join(", ")),
            ));
        };
        if let Some(j) = ks.iter().position(|&j| j == k) {
            return Err(csv.error(
                &(header.0..header.0),
                "header",
                format!(
                    "column `{column}` is named twice for inputs {} and {}: each input reads \
                     its own column",
                    j + 1,
                    ks.len() + 1
                ),
            ));
        }
        ks.push(k);
    }
    let mut values = vec![Vec::new(); columns.len()];
    let mut row: Vec<Option<f64>> = vec![None; columns.len()];
    for (start, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        row.iter_mut().for_each(|r| *r = None);
        let mut off = 0;
        let mut first = None;
        for (i, cell) in line.split(',').enumerate() {
            let here = off;
            off += cell.len() + 1;
            let Some(c) = ks.iter().position(|&k| k == i) else {
                continue;
            };
            let t = cell.trim().trim_matches('"');
            if t.is_empty() {
                continue;
            }
            let sp = start + here..start + here + cell.len();
            first.get_or_insert((c, sp.clone()));
            let column = columns[c];
            match t.parse::<f64>() {
                Ok(v) if v.is_finite() => row[c] = Some(v),
                Ok(v) => {
                    return Err(csv.error(
                        &sp,
                        column,
                        format!("`{t}` ({v}) is not a finite number: a measured value is finite"),
                    ));
                }
                Err(_) => {
                    return Err(csv.error(
                        &sp,
                        column,
                        format!(
                            "`{t}` is not a number: give the deviation from nominal as a plain \
                             number"
                        ),
                    ));
                }
            }
        }
        let Some((c, sp)) = first else { continue };
        if let Some(m) = row.iter().position(Option::is_none) {
            return Err(csv.error(
                &sp,
                columns[c],
                format!(
                    "the row gives `{}` but not `{}`: the columns of one tolerance are measured \
                     on one part, so a row gives every one of them ({}) or none",
                    columns[c],
                    columns[m],
                    columns.join(", ")
                ),
            ));
        }
        for (v, r) in values.iter_mut().zip(&row) {
            v.extend(*r);
        }
    }
    if values[0].len() < 2 {
        let (what, them) = if columns.len() == 1 {
            (format!("column `{}` has", columns[0]), "value(s)")
        } else {
            (
                format!("columns `{}` have", columns.join("`, `")),
                "complete row(s)",
            )
        };
        return Err(csv.error(
            &(header.0..header.0),
            columns[0],
            format!(
                "{what} {} {them}: measured data needs at least two",
                values[0].len()
            ),
        ));
    }
    Ok(values)
}
