//! Parts, features, tolerances, variation sources, moves, measures and pretension: raw file
//! values to a compiled, validated [`Assembly`].
//!
//! Checks, each with file, line, column, field and the valid choices: duplicate names, unknown
//! references (with the nearest name suggested), feature kinds and their required fields,
//! tolerance kinds applicable to the feature, negative or zero tolerances, LSL >= USL, units,
//! parts placed twice (over-constrained), unsupported datum schemes (under-constrained), parts
//! used before they can be placed, cycles in the assembly graph, and mating that does not
//! reproduce the nominal geometry.

use std::collections::HashMap;
use std::ops::Range;

use nalgebra::{Matrix3, Vector3};
use toml::Spanned;

use super::error::{InputError, InputWarning, Source, nearest};
use super::quantity::quantity;
use super::raw::{
    FEATURE_KINDS, MATERIAL_CONDITIONS, MEASURE_KINDS, MISALIGNMENT_OUTPUTS, MOVE_KINDS,
    RawFeature, RawMeasure, RawMove, RawPart, RawPretension, RawStudy, RawTolerance, RawVariation,
    SDir, SValue, TOLERANCE_KINDS, TWIST_FEATURES, VARIATION_KINDS, VARIATION_STATES,
};
use crate::assembly::distribution::{Dist, Shape};
use crate::assembly::model::{
    Assembly, Effect, Feature, FeatureKind, FloatKind, FloatSlot, Input, Measure, MeasureKind,
    Part, Pretension, SourceKind, Step, Study, ToleranceKind, TrackReference, Variation,
};
use crate::geometry::Pose;
use crate::units::{Dim, parse_quantity};

type Span = Range<usize>;

/// Default Monte Carlo sample count.
pub const DEFAULT_SAMPLES: u64 = 100_000;

struct Ctx<'a> {
    src: &'a Source,
    parts: Vec<Part>,
    part_spans: Vec<Span>,
    part_datums: Vec<Vec<usize>>,
    features: Vec<Feature>,
    feature_spans: Vec<Span>,
    by_name: HashMap<String, usize>,
    inputs: Vec<Input>,
    variations: Vec<Variation>,
    float_slots: usize,
    warnings: Vec<InputWarning>,
}

/// Read a vector quantity such as `"1200, -350, 40 mm"`.
fn vector(src: &Source, v: &SValue, field: &str, dim: Dim) -> Result<Vector3<f64>, InputError> {
    let toml::Value::String(text) = v.get_ref() else {
        return Err(src.error(
            &v.span(),
            field,
            "write a point as a string of three numbers and a unit, e.g. \"1200, -350, 40 mm\"",
        ));
    };
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        return Err(src.error(
            &v.span(),
            field,
            format!(
                "`{text}` has {} components; write x, y, z and a unit, e.g. \"1200, -350, 40 mm\"",
                parts.len()
            ),
        ));
    }
    // The unit follows the last number and applies to all three.
    let last = parts[2];
    let split = crate::units::split_number(last)
        .map(|(_, unit)| last.len() - unit.len())
        .filter(|&at| at < last.len())
        .ok_or_else(|| {
            src.error(
                &v.span(),
                field,
                format!("`{text}` has no unit; write e.g. \"{text} mm\""),
            )
        })?;
    let unit = last[split..].trim();
    let mut out = [0.0; 3];
    for (k, p) in parts.iter().enumerate() {
        let num = if k == 2 { last[..split].trim() } else { p };
        out[k] = parse_quantity(&format!("{num} {unit}"), dim)
            .map_err(|e| src.error(&v.span(), field, e.to_string()))?;
    }
    Ok(Vector3::new(out[0], out[1], out[2]))
}

fn direction(src: &Source, v: &SDir, field: &str) -> Result<Vector3<f64>, InputError> {
    let d = v.get_ref();
    if d.len() != 3 || d.iter().any(|x| !x.is_finite()) {
        return Err(src.error(
            &v.span(),
            field,
            "a direction is three finite numbers, e.g. [0, 0, 1]",
        ));
    }
    let d = Vector3::new(d[0], d[1], d[2]);
    let n = d.norm();
    if n < 1e-12 {
        return Err(src.error(&v.span(), field, "a direction cannot be zero"));
    }
    Ok(d / n)
}

/// A frame with z along `z` and x along `x_hint` made perpendicular (or any perpendicular).
fn frame(origin: Vector3<f64>, z: Vector3<f64>, x_hint: Option<Vector3<f64>>) -> Option<Pose> {
    let x = match x_hint {
        Some(h) => h - z * z.dot(&h),
        None => {
            let e = if z.x.abs() < 0.9 {
                Vector3::x()
            } else {
                Vector3::y()
            };
            e - z * z.dot(&e)
        }
    };
    let n = x.norm();
    if n < 1e-9 {
        return None;
    }
    let x = x / n;
    let y = z.cross(&x);
    Pose::try_from_matrix(Matrix3::from_columns(&[x, y, z]), origin).ok()
}

/// The distribution keys of a tolerance.
fn tol_law(tr: &RawTolerance) -> super::data::Law<'_> {
    super::data::Law {
        dist: &tr.dist,
        sigma_level: tr.sigma_level.as_ref().map(|s| s.span()),
        mean_shift: tr.mean_shift.as_ref().map(|s| s.span()),
        shape: &tr.shape,
        alpha: &tr.alpha,
        beta: &tr.beta,
        data: &tr.data,
    }
}

#[allow(clippy::too_many_arguments)]
fn dist_of(
    src: &Source,
    law: &super::data::Law,
    sigma: &Option<Spanned<f64>>,
    shift: &Option<SValue>,
    half: f64,
    centre: Option<f64>,
    field: &str,
    dim: Dim,
    span: &Span,
    unit: Option<String>,
    radial: bool,
) -> Result<Dist, InputError> {
    dists_of(
        src, law, sigma, shift, half, centre, field, dim, span, unit, radial, None,
    )
    .map(|mut d| d.remove(0))
}

/// The inputs of one tolerance, as [`dist_of`]; `many` the tolerance kind and its inputs'
/// names (measured data then gives one column per input, converted by `per`: see
/// [`super::data::Place::per`]), `None` for a single input.
#[allow(clippy::too_many_arguments)]
fn dists_of(
    src: &Source,
    law: &super::data::Law,
    sigma: &Option<Spanned<f64>>,
    shift: &Option<SValue>,
    half: f64,
    centre: Option<f64>,
    field: &str,
    dim: Dim,
    span: &Span,
    unit: Option<String>,
    radial: bool,
    many: Option<(&str, &[String], f64)>,
) -> Result<Vec<Dist>, InputError> {
    let shape = match law.dist {
        Some(d) => Shape::parse(d.get_ref())
            .map_err(|m| src.error(&d.span(), &format!("{field}.dist"), m))?,
        None => Shape::Normal,
    };
    let level = sigma.as_ref().map(|s| *s.get_ref()).unwrap_or(3.0);
    let shift = match shift {
        Some(v) if law.data.is_none() => quantity(src, v, &format!("{field}.mean_shift"), dim)?,
        _ => 0.0,
    };
    let shift = match centre {
        Some(c) => shift + c,
        None => shift,
    };
    let mut at = super::data::Place {
        field,
        dim,
        unit,
        radial,
        span,
        per: 1.0,
    };
    match many {
        None => super::data::law(src, law, shape, half, level, shift, &at).map(|d| vec![d]),
        Some((kind, inputs, per)) => {
            at.per = per;
            super::data::laws(src, law, shape, half, level, shift, &at, kind, inputs)
        }
    }
}

impl<'a> Ctx<'a> {
    fn feature_ref(&self, name: &Spanned<String>, field: &str) -> Result<usize, InputError> {
        let n = name.get_ref();
        self.by_name.get(n).copied().ok_or_else(|| {
            let hint = nearest(n, self.by_name.keys().map(String::as_str))
                .map(|s| format!(" (did you mean `{s}`?)"))
                .unwrap_or_default();
            let msg = if n.contains('.') {
                format!("unknown feature `{n}`{hint}; features are named `part.feature`")
            } else {
                format!("`{n}` is not a feature name: write `part.feature`{hint}")
            };
            self.src.error(&name.span(), field, msg)
        })
    }

    fn part_ref(&self, name: &Spanned<String>, field: &str) -> Result<usize, InputError> {
        let n = name.get_ref();
        self.parts.iter().position(|p| &p.name == n).ok_or_else(|| {
            let hint = nearest(n, self.parts.iter().map(|p| p.name.as_str()))
                .map(|s| format!(" (did you mean `{s}`?)"))
                .unwrap_or_default();
            self.src.error(
                &name.span(),
                field,
                format!(
                    "unknown part `{n}`{hint}; parts: {}",
                    self.parts
                        .iter()
                        .map(|p| p.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            )
        })
    }

    fn add_part(&mut self, raw: &Spanned<RawPart>) -> Result<(), InputError> {
        let p = raw.get_ref();
        let name = p.name.get_ref().clone();
        if name.is_empty() || name.contains('.') {
            return Err(self.src.error(
                &p.name.span(),
                "part.name",
                format!("`{name}` is not a valid part name (non-empty, no `.`)"),
            ));
        }
        if let Some(i) = self.parts.iter().position(|q| q.name == name) {
            let first = self.src.at(&self.part_spans[i]);
            return Err(self.src.error(
                &p.name.span(),
                "part.name",
                format!(
                    "part `{name}` is defined twice (first at line {})",
                    first.line
                ),
            ));
        }
        let pi = self.parts.len();
        self.parts.push(Part {
            name: name.clone(),
            tool: p.tool.unwrap_or(false),
        });
        self.part_spans.push(p.name.span());
        for f in p.feature.iter().flatten() {
            self.add_feature(pi, &name, f)?;
        }
        let mut datums = Vec::new();
        if let Some(d) = &p.datums {
            if !(2..=3).contains(&d.get_ref().len()) {
                return Err(self.src.error(
                    &d.span(),
                    &format!("part `{name}`.datums"),
                    "give 2 or 3 datum features: [A, B] or [A, B, C]",
                ));
            }
            for n in d.get_ref() {
                let full = Spanned::new(n.span(), format!("{name}.{}", n.get_ref()));
                let fi = self.feature_ref(&full, &format!("part `{name}`.datums"))?;
                datums.push(fi);
            }
        }
        self.part_datums.push(datums);
        Ok(())
    }

    fn add_feature(
        &mut self,
        part: usize,
        pname: &str,
        raw: &Spanned<RawFeature>,
    ) -> Result<(), InputError> {
        let f = raw.get_ref();
        let field = format!("part `{pname}`.feature `{}`", f.name.get_ref());
        let kind = match f.kind.get_ref().as_str() {
            "plane" => FeatureKind::Plane,
            "hole" => FeatureKind::Hole,
            "pin" => FeatureKind::Pin,
            "slot" => FeatureKind::Slot,
            "track" => FeatureKind::Track,
            "roller" => FeatureKind::Roller,
            "point" => FeatureKind::Point,
            other => {
                let hint = nearest(other, FEATURE_KINDS.iter().copied())
                    .map(|s| format!(" (did you mean `{s}`?)"))
                    .unwrap_or_default();
                return Err(self.src.error(
                    &f.kind.span(),
                    &format!("{field}.kind"),
                    format!(
                        "unknown feature kind `{other}`{hint}; valid: {}",
                        FEATURE_KINDS.join(", ")
                    ),
                ));
            }
        };
        let full = format!("{pname}.{}", f.name.get_ref());
        if self.by_name.contains_key(&full) {
            return Err(self.src.error(
                &f.name.span(),
                &field,
                format!("feature `{full}` is defined twice"),
            ));
        }
        let origin = vector(self.src, &f.origin, &format!("{field}.origin"), Dim::LENGTH)?;
        let z_raw = match kind {
            FeatureKind::Plane => f.normal.as_ref().map(|v| (v, "normal")),
            FeatureKind::Track => f.normal.as_ref().map(|v| (v, "normal")),
            FeatureKind::Point => f.normal.as_ref().or(f.axis.as_ref()).map(|v| (v, "normal")),
            _ => f.axis.as_ref().map(|v| (v, "axis")),
        };
        let z = match (z_raw, kind) {
            (Some((v, name)), _) => direction(self.src, v, &format!("{field}.{name}"))?,
            (None, FeatureKind::Point) => Vector3::z(),
            (None, k) => {
                let need = if matches!(k, FeatureKind::Plane | FeatureKind::Track) {
                    "normal"
                } else {
                    "axis"
                };
                return Err(self.src.error(
                    &raw.span(),
                    &field,
                    format!("a {} needs `{need} = [x, y, z]`", f.kind.get_ref()),
                ));
            }
        };
        let x_hint = match kind {
            FeatureKind::Slot | FeatureKind::Track => {
                let d = f.direction.as_ref().ok_or_else(|| {
                    self.src.error(
                        &raw.span(),
                        &field,
                        format!(
                            "a {} needs `direction = [x, y, z]` ({})",
                            f.kind.get_ref(),
                            if kind == FeatureKind::Track {
                                "along the track, deployment positive"
                            } else {
                                "along the slot length"
                            }
                        ),
                    )
                })?;
                Some(direction(self.src, d, &format!("{field}.direction"))?)
            }
            _ => None,
        };
        let fr = frame(origin, z, x_hint).ok_or_else(|| {
            self.src.error(
                &raw.span(),
                &format!("{field}.direction"),
                "direction is parallel to the normal/axis; it must be perpendicular",
            )
        })?;
        let size_field = match kind {
            FeatureKind::Hole | FeatureKind::Pin | FeatureKind::Roller => {
                Some(("diameter", &f.diameter))
            }
            FeatureKind::Slot | FeatureKind::Track => Some(("width", &f.width)),
            _ => None,
        };
        let size = match size_field {
            Some((name, Some(v))) => {
                let s = quantity(self.src, v, &format!("{field}.{name}"), Dim::LENGTH)?;
                if s <= 0.0 {
                    return Err(self.src.error(
                        &v.span(),
                        &format!("{field}.{name}"),
                        format!("{name} must be positive, got {s} m"),
                    ));
                }
                s
            }
            Some((name, None)) => {
                return Err(self.src.error(
                    &raw.span(),
                    &field,
                    format!("a {} needs `{name}`", f.kind.get_ref()),
                ));
            }
            None => 0.0,
        };
        let fi = self.features.len();
        self.features.push(Feature {
            part,
            name: full.clone(),
            kind,
            frame: fr,
            size,
        });
        self.feature_spans.push(f.name.span());
        self.by_name.insert(full, fi);
        Ok(())
    }

    fn tol_value(&self, tr: &RawTolerance, span: &Span, field: &str) -> Result<f64, InputError> {
        let v = tr
            .value
            .as_ref()
            .ok_or_else(|| self.src.error(span, field, "this tolerance needs `value`"))?;
        let x = quantity(self.src, v, &format!("{field}.value"), Dim::LENGTH)?;
        if x <= 0.0 {
            return Err(self.src.error(
                &v.span(),
                &format!("{field}.value"),
                format!("a tolerance must be positive, got {:.6} mm", x * 1e3),
            ));
        }
        Ok(x)
    }

    /// The distribution of a size or profile tolerance: `value` (a size's +/- value, or a
    /// profile's total zone: `scale` times the value is the half-width), or the zone limits
    /// `plus` / `minus` about the drawn nominal (nominal + plus .. nominal - minus; either may
    /// pass the nominal, e.g. plus 0.2, minus -0.1 for a zone wholly above it). The
    /// distribution is centred in the zone, plus any `mean_shift`.
    fn zone_dist(
        &self,
        tr: &RawTolerance,
        span: &Span,
        field: &str,
        scale: f64,
    ) -> Result<Dist, InputError> {
        let (plus, minus) = match (&tr.value, &tr.plus, &tr.minus) {
            (Some(_), None, None) => {
                let v = scale * self.tol_value(tr, span, field)?;
                (v, v)
            }
            (None, Some(p), Some(m)) => {
                let p = quantity(self.src, p, &format!("{field}.plus"), Dim::LENGTH)?;
                let m = quantity(self.src, m, &format!("{field}.minus"), Dim::LENGTH)?;
                if p + m <= 0.0 {
                    return Err(self.src.error(
                        span,
                        field,
                        format!(
                            "the zone nominal - {:.6} mm .. nominal + {:.6} mm is empty: `plus` \
                             is the upper deviation, `minus` the lower one as a magnitude (e.g. \
                             plus = \"0.15 mm\", minus = \"0.10 mm\"), and plus + minus > 0",
                            m * 1e3,
                            p * 1e3
                        ),
                    ));
                }
                (p, m)
            }
            _ => {
                return Err(self.src.error(
                    span,
                    field,
                    "give either `value` (symmetric) or both `plus` and `minus` (the zone's \
                     limits about the nominal)",
                ));
            }
        };
        let half = 0.5 * (plus + minus);
        let unit = tr
            .value
            .as_ref()
            .or(tr.plus.as_ref())
            .and_then(super::data::unit_of);
        dist_of(
            self.src,
            &tol_law(tr),
            &tr.sigma_level,
            &tr.mean_shift,
            half,
            Some(0.5 * (plus - minus)),
            field,
            Dim::LENGTH,
            span,
            unit,
            false,
        )
    }

    fn push_input(
        &mut self,
        name: String,
        (source, kind): (String, SourceKind),
        dist: Dist,
        effect: Effect,
    ) -> usize {
        self.inputs.push(Input {
            name,
            source,
            kind,
            dist,
            effect,
        });
        self.inputs.len() - 1
    }

    fn add_tolerance(
        &mut self,
        fi: usize,
        fk: FeatureKind,
        tr: &RawTolerance,
        span: Span,
        field: &str,
    ) -> Result<(), InputError> {
        let kind = tr.kind.get_ref().as_str();
        let Some(tk) = ToleranceKind::from_name(kind) else {
            let hint = nearest(kind, TOLERANCE_KINDS.iter().copied())
                .map(|s| format!(" (did you mean `{s}`?)"))
                .unwrap_or_default();
            return Err(self.src.error(
                &tr.kind.span(),
                &format!("{field}.kind"),
                format!(
                    "unknown tolerance kind `{kind}`{hint}; valid: {}",
                    TOLERANCE_KINDS.join(", ")
                ),
            ));
        };
        let fname = self.features[fi].name.clone();
        let source = (format!("{fname} {kind}"), SourceKind::Tolerance(tk));
        let bad_kind = |what: &str| {
            self.src.error(
                &tr.kind.span(),
                &format!("{field}.kind"),
                format!(
                    "a {kind} tolerance does not apply to a {:?} feature; {what}",
                    fk
                )
                .to_lowercase(),
            )
        };
        if !matches!(tk, ToleranceKind::Size | ToleranceKind::Profile)
            && let Some(p) = tr.plus.as_ref().or(tr.minus.as_ref())
        {
            return Err(self.src.error(
                &p.span(),
                field,
                format!("`plus` and `minus` give the limits of a size or profile tolerance, not of a {kind} (give `value`)"),
            ));
        }
        if tk != ToleranceKind::Orientation
            && let Some(a) = &tr.angle
        {
            return Err(self.src.error(
                &a.span(),
                &format!("{field}.angle"),
                format!("`angle` is the tilt of an orientation tolerance, not of a {kind}"),
            ));
        }
        let unit = tr.value.as_ref().and_then(super::data::unit_of);
        let radial = kind == "position" && fk != FeatureKind::Point;
        let dist = |me: &Self, half: f64| {
            dist_of(
                me.src,
                &tol_law(tr),
                &tr.sigma_level,
                &tr.mean_shift,
                half,
                None,
                field,
                Dim::LENGTH,
                &span,
                unit.clone(),
                radial,
            )
        };
        match tk {
            ToleranceKind::Size => {
                if self.features[fi].size == 0.0 {
                    return Err(bad_kind(
                        "size applies to holes, pins, slots, tracks and rollers",
                    ));
                }
                let d = self.zone_dist(tr, &span, field, 1.0)?;
                self.push_input(
                    format!("{fname} size"),
                    source,
                    d,
                    Effect::Size { feature: fi },
                );
            }
            ToleranceKind::Position => {
                let zone = self.tol_value(tr, &span, field)?;
                let modifier = tr
                    .modifier
                    .as_ref()
                    .map(|m| m.get_ref().as_str())
                    .unwrap_or("rfs");
                let axes: &[usize] = match fk {
                    FeatureKind::Point => &[0, 1, 2],
                    FeatureKind::Plane => return Err(bad_kind("use profile for a plane")),
                    _ => &[0, 1],
                };
                if let Some(m) = &tr.modifier
                    && tr.data.is_some()
                    && matches!(modifier, "mmc" | "lmc")
                {
                    return Err(self.src.error(
                        &m.span(),
                        &format!("{field}.modifier"),
                        format!(
                            "measured positions are the parts' actual locations: a {modifier} \
                             bonus stretches an assumed deviation with the feature's size, not \
                             a measured one; give the data to a position without `modifier` \
                             (rfs), or leave out `data`"
                        ),
                    ));
                }
                let names: Vec<String> = axes
                    .iter()
                    .map(|&ax| format!("{fname} position {}", ["x", "y", "z"][ax]))
                    .collect();
                let dists = dists_of(
                    self.src,
                    &tol_law(tr),
                    &tr.sigma_level,
                    &tr.mean_shift,
                    0.5 * zone,
                    None,
                    field,
                    Dim::LENGTH,
                    &span,
                    unit.clone(),
                    radial,
                    Some((kind, &names, 1.0)),
                )?;
                for ((&ax, name), d) in axes.iter().zip(names).zip(dists) {
                    let effect = match modifier {
                        "rfs" => Effect::Translate {
                            feature: fi,
                            axis: ax,
                        },
                        "mmc" | "lmc" => {
                            let size = self.features[fi].size;
                            if size == 0.0 {
                                let sp = tr.modifier.as_ref().unwrap().span();
                                return Err(self.src.error(
                                    &sp,
                                    &format!("{field}.modifier"),
                                    "MMC/LMC needs a feature of size (hole, pin, slot, roller)",
                                ));
                            }
                            // The size tolerance of this feature gives the MMC/LMC size.
                            let (plus, minus) = self.size_limits(fi);
                            let internal = matches!(
                                fk,
                                FeatureKind::Hole | FeatureKind::Slot | FeatureKind::Track
                            );
                            let (cond, sign) = match (modifier, internal) {
                                ("mmc", true) => (size - minus, 1.0),
                                ("mmc", false) => (size + plus, -1.0),
                                ("lmc", true) => (size + plus, -1.0),
                                _ => (size - minus, 1.0),
                            };
                            Effect::PositionBonus {
                                feature: fi,
                                axis: ax,
                                zone,
                                condition_size: cond,
                                sign,
                            }
                        }
                        other => {
                            let sp = tr.modifier.as_ref().unwrap().span();
                            return Err(self.src.error(
                                &sp,
                                &format!("{field}.modifier"),
                                format!(
                                    "unknown material condition `{other}`; valid: {}",
                                    MATERIAL_CONDITIONS.join(", ")
                                ),
                            ));
                        }
                    };
                    self.push_input(name, source.clone(), d, effect);
                }
            }
            ToleranceKind::Profile => {
                if !matches!(
                    fk,
                    FeatureKind::Plane | FeatureKind::Track | FeatureKind::Point
                ) {
                    return Err(bad_kind("profile applies to planes, tracks and points"));
                }
                let d = self.zone_dist(tr, &span, field, 0.5)?;
                self.push_input(
                    format!("{fname} profile"),
                    source,
                    d,
                    Effect::Translate {
                        feature: fi,
                        axis: 2,
                    },
                );
            }
            ToleranceKind::Orientation => {
                if fk == FeatureKind::Point {
                    return Err(bad_kind("a point has no orientation"));
                }
                // The tilt's half zone, and its data's unit and SI tilt per SI value: an
                // angle's, or with `value` over `length` the rise over that length.
                let (half, data_dim, data_unit, per) = match (&tr.angle, &tr.value, &tr.length) {
                    (Some(a), None, None) => {
                        let x = quantity(self.src, a, &format!("{field}.angle"), Dim::ANGLE)?;
                        if x <= 0.0 {
                            return Err(self.src.error(
                                &a.span(),
                                &format!("{field}.angle"),
                                "the angle (the tilt allowed, +/-) must be positive",
                            ));
                        }
                        (x, Dim::ANGLE, super::data::unit_of(a), 1.0)
                    }
                    (Some(a), ..) => {
                        return Err(self.src.error(
                            &a.span(),
                            &format!("{field}.angle"),
                            "give either `angle` (+/- tilt) or `value` with `length`, not both",
                        ));
                    }
                    (None, ..) => {
                        let v = self.tol_value(tr, &span, field)?;
                        let l = tr.length.as_ref().ok_or_else(|| self.src.error(&span, field, "orientation needs `length`, the extent over which the zone applies (tilt = value / length), or `angle`, the tilt allowed"))?;
                        let len = quantity(self.src, l, &format!("{field}.length"), Dim::LENGTH)?;
                        if len <= 0.0 {
                            return Err(self.src.error(
                                &l.span(),
                                &format!("{field}.length"),
                                "length must be positive",
                            ));
                        }
                        // A zone of width t over length L allows a tilt of +/- t / L.
                        (v / len, Dim::LENGTH, unit.clone(), 1.0 / len)
                    }
                };
                let names: Vec<String> = ["x", "y"]
                    .iter()
                    .map(|ax| format!("{fname} orientation r{ax}"))
                    .collect();
                let dists = dists_of(
                    self.src,
                    &tol_law(tr),
                    &tr.sigma_level,
                    &None,
                    half,
                    None,
                    field,
                    data_dim,
                    &span,
                    data_unit,
                    false,
                    Some((kind, &names, per)),
                )?;
                for (ax, (name, d)) in names.into_iter().zip(dists).enumerate() {
                    self.push_input(
                        name,
                        source.clone(),
                        d,
                        Effect::Rotate {
                            feature: fi,
                            axis: ax,
                        },
                    );
                }
            }
            ToleranceKind::Flatness => {
                if fk != FeatureKind::Plane {
                    return Err(bad_kind("flatness applies to planes"));
                }
                // Rigid-body model: a plane of flatness t seats on its high points, anywhere in
                // [-t/2, t/2] along its normal.
                let v = self.tol_value(tr, &span, field)?;
                let d = dist(self, 0.5 * v)?;
                self.push_input(
                    format!("{fname} flatness seat"),
                    source,
                    d,
                    Effect::Translate {
                        feature: fi,
                        axis: 2,
                    },
                );
            }
        }
        Ok(())
    }

    /// (plus, minus) of a feature's size tolerance, from the inputs added so far (0 if none).
    fn size_limits(&self, fi: usize) -> (f64, f64) {
        self.inputs
            .iter()
            .find(|i| i.effect == Effect::Size { feature: fi })
            .map(|i| {
                let (lo, hi) = i.dist.worst_case();
                (hi, -lo)
            })
            .unwrap_or((0.0, 0.0))
    }

    fn add_variation(&mut self, raw: &Spanned<RawVariation>) -> Result<(), InputError> {
        let v = raw.get_ref();
        let name = v.name.get_ref().clone();
        let field = format!("variation `{name}`");
        if self.variations.iter().any(|w| w.name() == name) {
            return Err(self.src.error(
                &v.name.span(),
                &field,
                format!("variation `{name}` is defined twice"),
            ));
        }
        let vi = self.variations.len();
        let (dim, var) = match v.kind.get_ref().as_str() {
            "twist" => {
                let part_name = v
                    .part
                    .as_ref()
                    .ok_or_else(|| self.src.error(&raw.span(), &field, "a twist needs `part`"))?;
                let part = self.part_ref(part_name, &format!("{field}.part"))?;
                let origin = vector(
                    self.src,
                    v.origin.as_ref().ok_or_else(|| {
                        self.src.error(
                            &raw.span(),
                            &field,
                            "a twist needs `origin`, a point on the twist axis",
                        )
                    })?,
                    &format!("{field}.origin"),
                    Dim::LENGTH,
                )?;
                let axis = direction(
                    self.src,
                    v.axis.as_ref().ok_or_else(|| {
                        self.src.error(
                            &raw.span(),
                            &field,
                            "a twist needs `axis` (spanwise direction)",
                        )
                    })?,
                    &format!("{field}.axis"),
                )?;
                let nominal = match &v.nominal {
                    Some(n) => quantity(
                        self.src,
                        n,
                        &format!("{field}.nominal"),
                        Dim::ANGLE_PER_LENGTH,
                    )?,
                    None => 0.0,
                };
                let assembly = match v.state.as_ref().map(|x| (x, x.get_ref().as_str())) {
                    None | Some((_, "service")) => false,
                    Some((_, "assembly")) => true,
                    Some((x, other)) => {
                        return Err(self.src.error(
                            &x.span(),
                            &format!("{field}.state"),
                            format!(
                                "unknown state `{other}`; valid: {}",
                                VARIATION_STATES.join(", ")
                            ),
                        ));
                    }
                };
                let from_datums = match v.features.as_ref().map(|x| (x, x.get_ref().as_str())) {
                    None | Some((_, "follow")) => None,
                    Some((x, "from_datums")) => {
                        let f = format!("{field}.features");
                        if !assembly {
                            return Err(self.src.error(&x.span(), &f, "`features = \"from_datums\"` says how the part's features are made while it is deformed for assembly: it needs `state = \"assembly\"`"));
                        }
                        let d = &self.part_datums[part];
                        if d.len() < 2 {
                            return Err(self.src.error(&x.span(), &f, format!("part `{}` has {} datum(s): features made from its datum frame need `datums` A, B[, C] on the part", self.parts[part].name, d.len())));
                        }
                        let datums = [Some(d[0]), Some(d[1]), d.get(2).copied()];
                        Some(datums)
                    }
                    Some((x, other)) => {
                        return Err(self.src.error(
                            &x.span(),
                            &format!("{field}.features"),
                            format!(
                                "unknown value `{other}`; valid: {}",
                                TWIST_FEATURES.join(", ")
                            ),
                        ));
                    }
                };
                (
                    Dim::ANGLE_PER_LENGTH,
                    Variation::Twist {
                        name: name.clone(),
                        part,
                        origin,
                        axis,
                        nominal,
                        assembly,
                        from_datums,
                    },
                )
            }
            "scalar" => {
                for (key, x) in [("state", &v.state), ("features", &v.features)] {
                    if let Some(x) = x {
                        return Err(self.src.error(
                            &x.span(),
                            &format!("{field}.{key}"),
                            format!("`{key}` belongs to a twist (a deformation of a part); a scalar variation has none"),
                        ));
                    }
                }
                let (unit, dim) = match &v.unit {
                    None => (String::new(), Dim::NONE),
                    Some(u) => {
                        let dims = [
                            Dim::ANGLE,
                            Dim::LENGTH,
                            Dim::FORCE,
                            Dim::STIFFNESS,
                            Dim::ANGLE_PER_LENGTH,
                        ];
                        let d = dims
                            .into_iter()
                            .find(|d| crate::units::unit_factor(u.get_ref(), *d).is_ok())
                            .ok_or_else(|| {
                                self.src.error(
                                    &u.span(),
                                    &format!("{field}.unit"),
                                    format!(
                                        "unknown unit `{}`; e.g. deg, mm, kN, kN/m",
                                        u.get_ref()
                                    ),
                                )
                            })?;
                        (u.get_ref().clone(), d)
                    }
                };
                let nominal = match &v.nominal {
                    Some(n) => quantity(self.src, n, &format!("{field}.nominal"), dim)?,
                    None => 0.0,
                };
                (
                    dim,
                    Variation::Scalar {
                        name: name.clone(),
                        nominal,
                        unit,
                        dim,
                    },
                )
            }
            other => {
                return Err(self.src.error(
                    &v.kind.span(),
                    &format!("{field}.kind"),
                    format!(
                        "unknown variation kind `{other}`; valid: {}",
                        VARIATION_KINDS.join(", ")
                    ),
                ));
            }
        };
        let half = quantity(self.src, &v.value, &format!("{field}.value"), dim)?;
        if half < 0.0 {
            return Err(self.src.error(
                &v.value.span(),
                &format!("{field}.value"),
                "the variation half-width must be >= 0",
            ));
        }
        let law = super::data::Law {
            dist: &v.dist,
            sigma_level: v.sigma_level.as_ref().map(|s| s.span()),
            mean_shift: v.mean_shift.as_ref().map(|s| s.span()),
            shape: &v.shape,
            alpha: &v.alpha,
            beta: &v.beta,
            data: &v.data,
        };
        let unit = v
            .unit
            .as_ref()
            .map(|u| u.get_ref().clone())
            .or_else(|| super::data::unit_of(&v.value));
        let d = dist_of(
            self.src,
            &law,
            &v.sigma_level,
            &v.mean_shift,
            half,
            None,
            &field,
            dim,
            &raw.span(),
            unit,
            false,
        )?;
        self.variations.push(var);
        if half > 0.0 || d.mean_shift() != 0.0 || d.is_measured() {
            self.push_input(
                name.clone(),
                (format!("variation {name}"), SourceKind::Variation),
                d,
                Effect::Variation { variation: vi },
            );
        }
        Ok(())
    }

    fn float_input(&mut self, name: String, source: String) -> usize {
        let slot = self.float_slots;
        self.float_slots += 1;
        let d = Dist::new(Shape::Uniform, 0.5, 3.0, 0.5).expect("valid constant distribution");
        self.push_input(name, (source, SourceKind::Float), d, Effect::Float { slot });
        slot
    }
}

/// Dependencies of a step: parts that must be placed and features that must be drilled first.
struct StepInfo {
    step: Step,
    span: Span,
    places: Option<usize>,
    drills: Option<usize>,
    needs_parts: Vec<usize>,
    needs_features: Vec<usize>,
}

fn build_move(ctx: &mut Ctx, raw: &Spanned<RawMove>) -> Result<StepInfo, InputError> {
    let m = raw.get_ref();
    let span = raw.span();
    let kind = m.kind.get_ref().as_str();
    let field = format!("move ({kind})");
    let part_of = |ctx: &Ctx| -> Result<usize, InputError> {
        let p = m.part.as_ref().ok_or_else(|| {
            ctx.src
                .error(&span, &field, format!("a `{kind}` move needs `part`"))
        })?;
        ctx.part_ref(p, &format!("{field}.part"))
    };
    match kind {
        "fixed" => {
            let part = part_of(ctx)?;
            Ok(StepInfo {
                step: Step::Fixed { part },
                span,
                places: Some(part),
                drills: None,
                needs_parts: vec![],
                needs_features: vec![],
            })
        }
        "locate" => {
            let part = part_of(ctx)?;
            let pname = ctx.parts[part].name.clone();
            let datums: Vec<usize> = match &m.datums {
                Some(d) => d
                    .get_ref()
                    .iter()
                    .map(|n| {
                        ctx.feature_ref(
                            &Spanned::new(n.span(), format!("{pname}.{}", n.get_ref())),
                            &format!("{field}.datums"),
                        )
                    })
                    .collect::<Result<_, _>>()?,
                None => ctx.part_datums[part].clone(),
            };
            let onto = m.onto.as_ref().ok_or_else(|| {
                ctx.src.error(
                    &span,
                    &field,
                    "a locate move needs `onto = [\"part.feature\", ...]`, one target per datum",
                )
            })?;
            let targets: Vec<usize> = onto
                .get_ref()
                .iter()
                .map(|n| ctx.feature_ref(n, &format!("{field}.onto")))
                .collect::<Result<_, _>>()?;
            if !(2..=3).contains(&datums.len()) {
                return Err(ctx.src.error(&span, &format!("{field}.datums"), format!("locating needs 2 or 3 datums (A, B[, C]), found {}: give `datums` or declare them on part `{pname}`", datums.len())));
            }
            if targets.len() != datums.len() {
                return Err(ctx.src.error(
                    &onto.span(),
                    &format!("{field}.onto"),
                    format!(
                        "{} datums but {} targets: one target per datum",
                        datums.len(),
                        targets.len()
                    ),
                ));
            }
            for &t in &targets {
                if ctx.features[t].part == part {
                    return Err(ctx.src.error(
                        &onto.span(),
                        &format!("{field}.onto"),
                        format!(
                            "`{}` belongs to the part being placed; targets must be on other parts",
                            ctx.features[t].name
                        ),
                    ));
                }
            }
            let kinds: Vec<FeatureKind> = datums.iter().map(|&d| ctx.features[d].kind).collect();
            let tkinds: Vec<FeatureKind> = targets.iter().map(|&d| ctx.features[d].kind).collect();
            for (k, (a, b)) in kinds.iter().zip(&tkinds).enumerate() {
                let ok = (a.is_plane() && b.is_plane()) || (a.is_axis() && b.is_axis());
                if !ok {
                    return Err(ctx.src.error(&onto.span(), &format!("{field}.onto[{k}]"), format!("datum {} is a {:?} but its target is a {:?}: planes mate with planes, axes (hole, pin, slot, roller) with axes", ["A", "B", "C"][k], a, b).to_lowercase()));
                }
            }
            // A datum axis B without C leaves the rotation about the axis free: allowed when the
            // part is axisymmetric about it (every feature on the axis line, coaxial or square
            // to it), so the rotation changes no measure; it is then kept at nominal.
            let mut spin_hint = None;
            if kinds[1].is_axis() && kinds.len() < 3 {
                let axis = ctx.features[datums[1]].frame;
                let (z, p0) = (axis.rot().column(2).into_owned(), *axis.trans());
                let off = ctx.features.iter().find(|f| {
                    if f.part != part {
                        return false;
                    }
                    let fz = f.frame.rot().column(2).into_owned();
                    let d = f.frame.trans() - p0;
                    let on_axis = (d - z * d.dot(&z)).norm() < 1e-9;
                    let parallel = fz.cross(&z).norm() < 1e-9;
                    match f.kind {
                        FeatureKind::Plane => !parallel,
                        FeatureKind::Hole | FeatureKind::Pin | FeatureKind::Roller => {
                            !(parallel && on_axis)
                        }
                        FeatureKind::Point => !on_axis,
                        FeatureKind::Slot | FeatureKind::Track => true,
                    }
                });
                if let Some(f) = off {
                    return Err(ctx.src.error(&span, &format!("{field}.datums"), format!("under-constrained: a datum axis B leaves rotation about it free, and `{}` is not symmetric about that axis (so the rotation would move it); add a tertiary datum C (a slot on a pin, or a plane)", f.name)));
                }
                ctx.warnings.push(ctx.src.note(&span, &format!("{field}.datums"), format!("part `{}` is located on a plane and an axis without a third datum: it is symmetric about the axis, so the free rotation changes no measure and is kept at nominal", ctx.parts[part].name)));
                spin_hint = Some([axis.rot()[(0, 0)], axis.rot()[(1, 0)], axis.rot()[(2, 0)]]);
            }
            if kinds[1].is_plane() && kinds.len() == 3 && !kinds[2].is_plane() {
                return Err(ctx.src.error(&span, &format!("{field}.datums"), "unsupported datum scheme: after a plane B the tertiary C must be a plane (3-2-1 box)"));
            }
            let mut floats = [None, None];
            for k in 1..datums.len() {
                let (pd, td) = (datums[k], targets[k]);
                let pk = ctx.features[pd].kind;
                if !pk.is_axis() {
                    continue;
                }
                let fastener = match &m.fastener {
                    Some(v) => Some(quantity(
                        ctx.src,
                        v,
                        &format!("{field}.fastener"),
                        Dim::LENGTH,
                    )?),
                    None => None,
                };
                let internal = |k: FeatureKind| matches!(k, FeatureKind::Hole | FeatureKind::Slot);
                let (hole, pin) = if internal(pk) { (pd, td) } else { (td, pd) };
                let fk = match (ctx.features[hole].kind, ctx.features[pin].kind) {
                    (FeatureKind::Slot, FeatureKind::Pin)
                    | (FeatureKind::Slot, FeatureKind::Roller) => {
                        if k != 2 {
                            return Err(ctx.src.error(&span, &format!("{field}.datums"), "a slot locates rotation: use it as the tertiary datum C, with a round hole as B"));
                        }
                        FloatKind::Slot { slot: hole, pin }
                    }
                    (FeatureKind::Hole, FeatureKind::Pin)
                    | (FeatureKind::Hole, FeatureKind::Roller) => {
                        if k == 2 {
                            return Err(ctx.src.error(&span, &format!("{field}.datums"), "over-constrained: two round holes on two pins fight each other; make the tertiary datum C a slot"));
                        }
                        FloatKind::Disc {
                            hole,
                            pin,
                            fastener: None,
                        }
                    }
                    (FeatureKind::Hole, FeatureKind::Hole) => {
                        let Some(d) = fastener else {
                            return Err(ctx.src.error(&span, &format!("{field}.fastener"), "a hole-on-hole mate needs `fastener`, the bolt or pin diameter through both"));
                        };
                        if k == 2 {
                            return Err(ctx.src.error(&span, &format!("{field}.datums"), "over-constrained: two round holes fight each other; make the tertiary datum C a slot"));
                        }
                        FloatKind::Disc {
                            hole,
                            pin,
                            fastener: Some(d),
                        }
                    }
                    (a, b) => {
                        return Err(ctx.src.error(&span, &format!("{field}.datums"), format!("cannot mate a {a:?} with a {b:?}: valid axis mates are hole/pin, slot/pin and hole/hole with a fastener").to_lowercase()));
                    }
                };
                // Nominal clearance check.
                let clear = match fk {
                    FloatKind::Disc {
                        hole,
                        pin,
                        fastener: Some(d),
                    } => ctx.features[hole].size.min(ctx.features[pin].size) - d,
                    FloatKind::Disc { hole, pin, .. } | FloatKind::Slot { slot: hole, pin } => {
                        ctx.features[hole].size - ctx.features[pin].size
                    }
                };
                if clear < 0.0 {
                    return Err(ctx.src.error(&span, &field, format!("nominal interference of {:.4} mm between `{}` and `{}`: the hole must be at least as large as the pin", -clear * 1e3, ctx.features[hole].name, ctx.features[pin].name)));
                }
                let name = format!(
                    "float {} on {}",
                    ctx.features[pd].name, ctx.features[td].name
                );
                let first = ctx.float_input(format!("{name} u1"), name.clone());
                if matches!(fk, FloatKind::Disc { .. }) {
                    ctx.float_input(format!("{name} u2"), name.clone());
                }
                floats[k - 1] = Some(FloatSlot {
                    kind: fk,
                    first_slot: first,
                });
            }
            // `jig = true`: the targets' part is still in its jig (a sub-assembly, e.g. the
            // false wing on the panel before the panel is hung on the wing), so its drawn
            // position is used and its later placement is not waited for.
            let needs_parts: Vec<usize> = if m.jig.unwrap_or(false) {
                Vec::new()
            } else {
                targets.iter().map(|&t| ctx.features[t].part).collect()
            };
            let mut needs_features = targets.clone();
            needs_features.extend(datums.iter().copied());
            let mut d3 = [None; 3];
            let mut t3 = [None; 3];
            for k in 0..datums.len() {
                d3[k] = Some(datums[k]);
                t3[k] = Some(targets[k]);
            }
            Ok(StepInfo {
                step: Step::Locate {
                    part,
                    datums: d3,
                    targets: t3,
                    floats,
                    spin_hint,
                },
                span,
                places: Some(part),
                drills: None,
                needs_parts,
                needs_features,
            })
        }
        "best_fit" => {
            let part = part_of(ctx)?;
            let pname = ctx.parts[part].name.clone();
            let pairs_raw = m.pairs.as_ref().ok_or_else(|| {
                ctx.src.error(
                    &span,
                    &field,
                    "a best_fit move needs `pairs = [[\"my_feature\", \"part.feature\"], ...]`",
                )
            })?;
            let mut pairs = Vec::new();
            for p in pairs_raw.get_ref() {
                let v = p.get_ref();
                if v.len() != 2 {
                    return Err(ctx.src.error(
                        &p.span(),
                        &format!("{field}.pairs"),
                        "each pair is [\"my_feature\", \"part.feature\"]",
                    ));
                }
                let mine = ctx.feature_ref(
                    &Spanned::new(v[0].span(), format!("{pname}.{}", v[0].get_ref())),
                    &format!("{field}.pairs"),
                )?;
                let target = ctx.feature_ref(&v[1], &format!("{field}.pairs"))?;
                if ctx.features[target].part == part {
                    return Err(ctx.src.error(
                        &v[1].span(),
                        &format!("{field}.pairs"),
                        "the target of a pair must be on another part",
                    ));
                }
                pairs.push((mine, target));
            }
            if pairs.len() < 2 {
                return Err(ctx.src.error(
                    &pairs_raw.span(),
                    &format!("{field}.pairs"),
                    format!(
                        "under-constrained: a best fit needs at least 2 point pairs (3 not \
                         on one line fix all six degrees of freedom), found {}",
                        pairs.len()
                    ),
                ));
            }
            let pts: Vec<Vector3<f64>> = pairs
                .iter()
                .map(|(a, _)| *ctx.features[*a].frame.trans())
                .collect();
            // Points on one line (or two): the rotation about the line is kept at nominal.
            let line = pairs.len() < 3 || crate::geometry::best_fit(&pts, &pts, None).is_err();
            if line {
                if crate::geometry::best_fit_line(&pts, &pts, None).is_err() {
                    return Err(ctx.src.error(
                        &pairs_raw.span(),
                        &format!("{field}.pairs"),
                        "under-constrained: the best-fit points coincide",
                    ));
                }
                let w = ctx.src.note(
                    &pairs_raw.span(),
                    &format!("{field}.pairs"),
                    format!(
                        "the {} best-fit points of `{pname}` lie on one line, so they do not fix \
                         its rotation about that line: it is kept at nominal (the smallest \
                         rotation that aligns the line with its targets), and the other five \
                         degrees of freedom are fitted",
                        pairs.len()
                    ),
                );
                ctx.warnings.push(w);
            }
            let needs_parts = pairs.iter().map(|(_, t)| ctx.features[*t].part).collect();
            let needs_features = pairs.iter().flat_map(|(a, t)| [*a, *t]).collect();
            Ok(StepInfo {
                step: Step::BestFit { part, pairs, line },
                span,
                places: Some(part),
                drills: None,
                needs_parts,
                needs_features,
            })
        }
        "drill" => {
            let f = m.feature.as_ref().ok_or_else(|| ctx.src.error(&span, &field, "a drill move needs `feature = \"part.feature\"` (the feature made through the tool)"))?;
            let t = m.through.as_ref().ok_or_else(|| {
                ctx.src.error(
                    &span,
                    &field,
                    "a drill move needs `through = \"tool.feature\"`",
                )
            })?;
            let feature = ctx.feature_ref(f, &format!("{field}.feature"))?;
            let through = ctx.feature_ref(t, &format!("{field}.through"))?;
            if !ctx.parts[ctx.features[through].part].tool {
                return Err(ctx.src.error(&t.span(), &format!("{field}.through"), format!("`{}` is not on a tool: features are passed from a tool (a part with `tool = true`)", ctx.features[through].name)));
            }
            if ctx.parts[ctx.features[feature].part].tool {
                return Err(ctx.src.error(
                    &f.span(),
                    &format!("{field}.feature"),
                    "the drilled feature must be on a part, not on a tool",
                ));
            }
            let (fk, tk) = (ctx.features[feature].kind, ctx.features[through].kind);
            if fk.is_axis() != tk.is_axis() || fk.is_plane() != tk.is_plane() {
                return Err(ctx.src.error(&t.span(), &format!("{field}.through"), format!("cannot pass a {tk:?} to a {fk:?}: the tool feature must be of the same class (axis or plane)").to_lowercase()));
            }
            let d = ctx.features[feature].frame.trans() - ctx.features[through].frame.trans();
            if d.norm() > 1e-9 {
                return Err(ctx.src.error(&t.span(), &format!("{field}.through"), format!("`{}` and `{}` are {:.4} mm apart at nominal; a feature drilled through a tool is where the tool feature is", ctx.features[feature].name, ctx.features[through].name, d.norm() * 1e3)));
            }
            let process = match &m.position {
                Some(v) => {
                    let zone = quantity(ctx.src, v, &format!("{field}.position"), Dim::LENGTH)?;
                    if zone <= 0.0 {
                        return Err(ctx.src.error(
                            &v.span(),
                            &format!("{field}.position"),
                            "a tolerance must be positive",
                        ));
                    }
                    let dd = Dist::new(Shape::Normal, 0.5 * zone, 3.0, 0.0).expect("valid");
                    let name = format!(
                        "drill {} through {}",
                        ctx.features[feature].name, ctx.features[through].name
                    );
                    // Process inputs are read by index; they have no Effect of their own.
                    let a = ctx.push_input(
                        format!("{name} x"),
                        (name.clone(), SourceKind::Drill),
                        dd.clone(),
                        Effect::Process,
                    );
                    let b = ctx.push_input(
                        format!("{name} y"),
                        (name, SourceKind::Drill),
                        dd,
                        Effect::Process,
                    );
                    Some([a, b])
                }
                None => None,
            };
            Ok(StepInfo {
                step: Step::Drill {
                    feature,
                    through,
                    process,
                },
                span,
                places: None,
                drills: Some(feature),
                needs_parts: vec![ctx.features[through].part],
                needs_features: vec![],
            })
        }
        "release" => {
            let v = m.variation.as_ref().ok_or_else(|| ctx.src.error(&span, &field, "a release move needs `variation = \"NAME\"`, the assembly-state twist it takes away"))?;
            let f = format!("{field}.variation");
            let Some(vi) = ctx.variations.iter().position(|x| x.name() == v.get_ref()) else {
                let hint = nearest(v.get_ref(), ctx.variations.iter().map(|x| x.name()))
                    .map(|s| format!(" (did you mean `{s}`?)"))
                    .unwrap_or_default();
                return Err(ctx.src.error(
                    &v.span(),
                    &f,
                    format!("unknown variation `{}`{hint}", v.get_ref()),
                ));
            };
            let Variation::Twist { part, assembly, .. } = ctx.variations[vi] else {
                return Err(ctx.src.error(&v.span(), &f, format!("`{}` is a scalar; a release takes away a twist with `state = \"assembly\"`", v.get_ref())));
            };
            if !assembly {
                return Err(ctx.src.error(&v.span(), &f, format!("twist `{}` acts in the service state: give it `state = \"assembly\"` to release it (a deformation that stays, like a load case, is not released)", v.get_ref())));
            }
            Ok(StepInfo {
                step: Step::Release {
                    variation: vi,
                    replay: vec![],
                },
                span,
                places: None,
                drills: None,
                needs_parts: vec![part],
                needs_features: vec![],
            })
        }
        other => {
            let hint = nearest(other, MOVE_KINDS.iter().copied())
                .map(|s| format!(" (did you mean `{s}`?)"))
                .unwrap_or_default();
            Err(ctx.src.error(
                &m.kind.span(),
                &format!("{field}.kind"),
                format!(
                    "unknown move kind `{other}`{hint}; valid: {}",
                    MOVE_KINDS.join(", ")
                ),
            ))
        }
    }
}

/// Order the steps: a step runs once every part it needs is placed and every feature it uses is
/// drilled; ties keep file order. Reports cycles and parts that are never placed.
fn order_steps(ctx: &Ctx, infos: Vec<StepInfo>) -> Result<Vec<Step>, InputError> {
    // Who places each part, who drills each feature.
    let mut placer: HashMap<usize, usize> = HashMap::new();
    let mut driller: HashMap<usize, usize> = HashMap::new();
    let mut releaser: HashMap<usize, usize> = HashMap::new();
    for (i, s) in infos.iter().enumerate() {
        if let Step::Release { variation, .. } = s.step {
            if let Some(&j) = releaser.get(&variation) {
                let first = ctx.src.at(&infos[j].span);
                return Err(ctx.src.error(&s.span, "move (release)", format!("twist `{}` is released twice (already at line {}); a deformation is taken away once", ctx.variations[variation].name(), first.line)));
            }
            releaser.insert(variation, i);
        }
        if let Some(p) = s.places {
            if let Some(&j) = placer.get(&p) {
                let first = ctx.src.at(&infos[j].span);
                return Err(ctx.src.error(&s.span, "move.part", format!("over-constrained: part `{}` is already placed by the move at line {}; a part is placed once", ctx.parts[p].name, first.line)));
            }
            placer.insert(p, i);
        }
        if let Some(f) = s.drills {
            if let Some(&j) = driller.get(&f) {
                let first = ctx.src.at(&infos[j].span);
                return Err(ctx.src.error(
                    &s.span,
                    "move.feature",
                    format!(
                        "feature `{}` is already drilled at line {}",
                        ctx.features[f].name, first.line
                    ),
                ));
            }
            driller.insert(f, i);
        }
    }
    let mut deps: Vec<Vec<usize>> = vec![Vec::new(); infos.len()];
    for (i, s) in infos.iter().enumerate() {
        for &p in &s.needs_parts {
            match placer.get(&p) {
                Some(&j) if j != i => deps[i].push(j),
                Some(_) => {}
                None => {
                    return Err(ctx.src.error(
                        &s.span,
                        "move",
                        format!(
                            "part `{}` is used here but never placed: add a move that places it",
                            ctx.parts[p].name
                        ),
                    ));
                }
            }
        }
        for &f in &s.needs_features {
            if let Some(&j) = driller.get(&f) {
                deps[i].push(j);
            }
        }
    }
    // A release ends the assembly state: the moves written before it come before it, the
    // moves written after it come after it.
    for (r, s) in infos.iter().enumerate() {
        if matches!(s.step, Step::Release { .. }) {
            for (i, d) in deps.iter_mut().enumerate() {
                if i < r {
                    d.retain(|&j| j != r);
                } else if i > r && !d.contains(&r) {
                    d.push(r);
                }
            }
            deps[r] = (0..r).collect();
        }
    }
    // Kahn's algorithm, lowest file index first.
    let n = infos.len();
    let mut indeg: Vec<usize> = deps.iter().map(|d| d.len()).collect();
    let mut done = vec![false; n];
    let mut order = Vec::with_capacity(n);
    while let Some(next) = (0..n).find(|&i| !done[i] && indeg[i] == 0) {
        done[next] = true;
        order.push(next);
        for (i, d) in deps.iter().enumerate() {
            if !done[i] {
                indeg[i] -= d.iter().filter(|&&j| j == next).count();
            }
        }
    }
    if order.len() < n {
        // Find a cycle to report: follow unfinished dependencies.
        let start = (0..n).find(|&i| !done[i]).expect("some step is unfinished");
        let mut path = vec![start];
        let mut cur = start;
        loop {
            let nxt = *deps[cur]
                .iter()
                .find(|&&j| !done[j])
                .expect("an unfinished step has an unfinished dependency");
            if let Some(pos) = path.iter().position(|&p| p == nxt) {
                let names: Vec<String> = path[pos..]
                    .iter()
                    .chain(std::iter::once(&nxt))
                    .map(|&k| match (&infos[k].step, infos[k].places) {
                        (Step::Release { variation, .. }, _) => {
                            format!(
                                "release {} (line {})",
                                ctx.variations[*variation].name(),
                                ctx.src.at(&infos[k].span).line
                            )
                        }
                        (_, Some(p)) => ctx.parts[p].name.clone(),
                        (_, None) => {
                            format!("drill {}", ctx.features[infos[k].drills.unwrap_or(0)].name)
                        }
                    })
                    .collect();
                return Err(ctx.src.error(&infos[start].span, "move", format!("cycle in the assembly graph: {} (each is located on the next); break it with a fixed part or a tool", names.join(" -> "))));
            }
            path.push(nxt);
            cur = nxt;
        }
    }
    let mut infos: Vec<Option<StepInfo>> = infos.into_iter().map(Some).collect();
    Ok(order
        .into_iter()
        .map(|i| infos[i].take().expect("each step once").step)
        .collect())
}

/// Fills each release's replay list and checks that every assembly-state twist is released
/// (once: [`order_steps`] refuses a second release).
fn releases(ctx: &Ctx, steps: &mut [Step], raw: &super::raw::RawFile) -> Result<(), InputError> {
    let tool = |p: usize| ctx.parts[p].tool;
    let mut seen: Vec<usize> = Vec::new();
    for r in 0..steps.len() {
        let Step::Release { variation, .. } = steps[r] else {
            continue;
        };
        seen.push(variation);
        let Variation::Twist { part, .. } = ctx.variations[variation] else {
            continue;
        };
        // Parts placed on the released part, directly or through each other, follow it; so
        // does the part itself if it was located by its (deformed) datums.
        let mut moves_with = vec![false; ctx.parts.len()];
        moves_with[part] = true;
        let mut replay = Vec::new();
        for (j, st) in steps[..r].iter().enumerate() {
            let (placed, on): (usize, Vec<usize>) = match st {
                Step::Locate { part, targets, .. } => (
                    *part,
                    targets
                        .iter()
                        .flatten()
                        .map(|&t| ctx.features[t].part)
                        .collect(),
                ),
                Step::BestFit { part, pairs, .. } => (
                    *part,
                    pairs.iter().map(|&(_, t)| ctx.features[t].part).collect(),
                ),
                _ => continue,
            };
            if tool(placed) {
                continue;
            }
            if placed == part || on.iter().any(|&p| moves_with[p]) {
                moves_with[placed] = true;
                replay.push(j);
            }
        }
        if let Step::Release { replay: rp, .. } = &mut steps[r] {
            *rp = replay;
        }
    }
    for (vi, v) in ctx.variations.iter().enumerate() {
        if let Variation::Twist {
            assembly: true,
            name,
            ..
        } = v
            && !seen.contains(&vi)
        {
            let span = raw
                .variation
                .iter()
                .flatten()
                .find(|x| x.get_ref().name.get_ref() == name)
                .map(|x| x.span())
                .unwrap_or_else(|| raw.assembly.span());
            return Err(ctx.src.error(&span, &format!("variation `{name}`.state"), format!("twist `{name}` acts in the assembly state but no move releases it: add `[[move]] kind = \"release\"`, `variation = \"{name}\"` after the moves made in that state")));
        }
    }
    Ok(())
}

fn measure_dim(kind: &str, output: Option<&str>) -> Dim {
    match kind {
        "angle" | "track_angle" => Dim::ANGLE,
        "track_misalignment" if output == Some("angle") => Dim::ANGLE,
        "variation" => Dim::NONE,
        _ => Dim::LENGTH,
    }
}

/// The reference a track misalignment measures against, from the nominal track paths at
/// stations 0 and `stroke` (see `geometry/measure.rs`): the line of the others when there are two
/// or when they lie on one line at either station (spread ratio at most
/// [`crate::geometry::LINE_SPREAD_LIMIT`]), else the plane through three or the best-fit plane of
/// more. `Err` (the message) when the first track's normal lies along the reference line.
fn misalignment_reference(
    ctx: &Ctx,
    tracks: &[usize],
    which: usize,
    stroke: f64,
) -> Result<TrackReference, String> {
    let at = |k: usize, st: f64| {
        let f = &ctx.features[tracks[k]].frame;
        f.trans() + f.rot().column(0) * st
    };
    let others: Vec<usize> = (0..tracks.len()).filter(|&k| k != which).collect();
    let mut line = others.len() == 2;
    for st in [0.0, stroke] {
        let pts: Vec<Vector3<f64>> = others.iter().map(|&k| at(k, st)).collect();
        let (_, scatter) = crate::geometry::centroid_scatter(&pts);
        let ratio = crate::geometry::spread_ratio(&scatter).map_err(|e| e.to_string())?;
        line |= ratio <= crate::geometry::LINE_SPREAD_LIMIT;
    }
    let up = ctx.features[tracks[0]].frame.rot().column(2).into_owned();
    for st in [0.0, stroke] {
        let pts: Vec<Vector3<f64>> = others.iter().map(|&k| at(k, st)).collect();
        crate::geometry::misalignment_offset(&pts, &at(which, st), &up, line).map_err(|e| {
            format!(
                "the other tracks do not define a reference for track {} at station {st} m: {e}",
                which + 1
            )
        })?;
    }
    Ok(if line {
        TrackReference::Line
    } else if others.len() == 3 {
        TrackReference::Plane3
    } else {
        TrackReference::FittedPlane
    })
}

fn build_measure(
    ctx: &Ctx,
    raw: &Spanned<RawMeasure>,
    names: &mut Vec<String>,
) -> Result<Measure, InputError> {
    let m = raw.get_ref();
    let span = raw.span();
    let name = m.name.get_ref().clone();
    let field = format!("measure `{name}`");
    if names.contains(&name) {
        return Err(ctx.src.error(
            &m.name.span(),
            &field,
            format!("measure `{name}` is defined twice"),
        ));
    }
    names.push(name.clone());
    let feat = |v: &Option<Spanned<String>>, what: &str| -> Result<usize, InputError> {
        let v = v.as_ref().ok_or_else(|| {
            ctx.src.error(
                &span,
                &field,
                format!("a {} measure needs `{what}`", m.kind.get_ref()),
            )
        })?;
        let f = ctx.feature_ref(v, &format!("{field}.{what}"))?;
        if ctx.parts[ctx.features[f].part].tool {
            return Err(ctx.src.error(
                &v.span(),
                &format!("{field}.{what}"),
                "tools are removed before the assembly is measured; measure part features",
            ));
        }
        Ok(f)
    };
    let dir = |v: &Option<SDir>, what: &str| -> Result<Vector3<f64>, InputError> {
        let v = v.as_ref().ok_or_else(|| {
            ctx.src.error(
                &span,
                &field,
                format!("a {} measure needs `{what} = [x, y, z]`", m.kind.get_ref()),
            )
        })?;
        direction(ctx.src, v, &format!("{field}.{what}"))
    };
    let output = m.output.as_ref().map(|o| o.get_ref().as_str());
    let kind = match m.kind.get_ref().as_str() {
        "distance" => MeasureKind::Distance {
            from: feat(&m.from, "from")?,
            to: feat(&m.to, "to")?,
            direction: dir(&m.direction, "direction")?,
        },
        "angle" => MeasureKind::Angle {
            from: feat(&m.from, "from")?,
            to: feat(&m.to, "to")?,
            about: dir(&m.about, "about")?,
        },
        "clearance" => MeasureKind::Clearance {
            outer: feat(&m.outer, "outer")?,
            inner: feat(&m.inner, "inner")?,
        },
        "gap" => MeasureKind::Gap {
            outer: feat(&m.outer, "outer")?,
            inner: feat(&m.inner, "inner")?,
            direction: dir(&m.direction, "direction")?,
        },
        "track_angle" => {
            let t = feat(&m.track, "track")?;
            if ctx.features[t].kind != FeatureKind::Track {
                return Err(ctx.src.error(
                    &span,
                    &format!("{field}.track"),
                    "track_angle needs a track feature",
                ));
            }
            MeasureKind::TrackAngle {
                track: t,
                normal: dir(&m.normal, "normal")?,
            }
        }
        "track_misalignment" => {
            let tr = m.tracks.as_ref().ok_or_else(|| {
                ctx.src.error(
                    &span,
                    &field,
                    "track_misalignment needs `tracks = [3 or more track features]` in roller order",
                )
            })?;
            let n = tr.get_ref().len();
            if n < 3 {
                return Err(ctx.src.error(
                    &tr.span(),
                    &format!("{field}.tracks"),
                    format!(
                        "a track misalignment needs at least 3 tracks (the one measured and 2 or \
                         more that define its reference line or plane), found {n}"
                    ),
                ));
            }
            let mut tracks = Vec::with_capacity(n);
            for t in tr.get_ref() {
                let f = ctx.feature_ref(t, &format!("{field}.tracks"))?;
                if ctx.features[f].kind != FeatureKind::Track {
                    return Err(ctx.src.error(
                        &t.span(),
                        &format!("{field}.tracks"),
                        format!("`{}` is not a track", t.get_ref()),
                    ));
                }
                if tracks.contains(&f) {
                    return Err(ctx.src.error(
                        &t.span(),
                        &format!("{field}.tracks"),
                        format!("track `{}` is listed twice", t.get_ref()),
                    ));
                }
                tracks.push(f);
            }
            let which = m.which.as_ref().ok_or_else(|| {
                ctx.src.error(
                    &span,
                    &field,
                    format!(
                        "track_misalignment needs `which` (1..{n}), the position in `tracks` of \
                         the track measured against the others"
                    ),
                )
            })?;
            let w = *which.get_ref();
            if !(1..=n as i64).contains(&w) {
                return Err(ctx.src.error(
                    &which.span(),
                    &format!("{field}.which"),
                    format!(
                        "unknown track {w}: which is the position in `tracks` of the track \
                         measured, 1..{n} ({})",
                        tr.get_ref()
                            .iter()
                            .enumerate()
                            .map(|(k, t)| format!("{} = {}", k + 1, t.get_ref()))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                ));
            }
            let which_ix = (w - 1) as usize;
            let stroke = quantity(
                ctx.src,
                m.stroke.as_ref().ok_or_else(|| {
                    ctx.src
                        .error(&span, &field, "track_misalignment needs `stroke`")
                })?,
                &format!("{field}.stroke"),
                Dim::LENGTH,
            )?;
            if stroke <= 0.0 {
                return Err(ctx.src.error(
                    &span,
                    &format!("{field}.stroke"),
                    "stroke must be positive",
                ));
            }
            let angle = match output {
                Some("angle") | None => true,
                Some("offset") => false,
                Some(o) => {
                    return Err(ctx.src.error(
                        &m.output.as_ref().unwrap().span(),
                        &format!("{field}.output"),
                        format!(
                            "unknown output `{o}`; valid: {}",
                            MISALIGNMENT_OUTPUTS.join(", ")
                        ),
                    ));
                }
            };
            let reference = misalignment_reference(ctx, &tracks, which_ix, stroke)
                .map_err(|e| ctx.src.error(&tr.span(), &format!("{field}.tracks"), e))?;
            MeasureKind::TrackMisalignment {
                tracks,
                which: which_ix,
                reference,
                stroke,
                angle,
            }
        }
        "variation" => {
            let v = m.variation.as_ref().ok_or_else(|| {
                ctx.src
                    .error(&span, &field, "a variation measure needs `variation`")
            })?;
            let vi = ctx
                .variations
                .iter()
                .position(|x| x.name() == v.get_ref())
                .ok_or_else(|| {
                    ctx.src.error(
                        &v.span(),
                        &format!("{field}.variation"),
                        format!(
                            "unknown variation `{}`; defined: {}",
                            v.get_ref(),
                            ctx.variations
                                .iter()
                                .map(|x| x.name())
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    )
                })?;
            MeasureKind::Variation { variation: vi }
        }
        other => {
            let valid = MEASURE_KINDS;
            let hint = nearest(other, valid.iter().copied())
                .map(|s| format!(" (did you mean `{s}`?)"))
                .unwrap_or_default();
            return Err(ctx.src.error(
                &m.kind.span(),
                &format!("{field}.kind"),
                format!(
                    "unknown measure kind `{other}`{hint}; valid: {}",
                    valid.join(", ")
                ),
            ));
        }
    };
    let mut dim = measure_dim(m.kind.get_ref(), output.or(Some("angle")));
    if let MeasureKind::Variation { variation } = kind {
        dim = match &ctx.variations[variation] {
            Variation::Twist { .. } => Dim::ANGLE_PER_LENGTH,
            Variation::Scalar { dim, .. } => *dim,
        };
    }
    let (unit, factor) = report_unit(ctx, m, dim, &field)?;
    let lim = |v: &Option<SValue>, what: &str| -> Result<Option<f64>, InputError> {
        v.as_ref()
            .map(|v| quantity(ctx.src, v, &format!("{field}.{what}"), dim))
            .transpose()
    };
    let lsl = lim(&m.lsl, "lsl")?;
    let usl = lim(&m.usl, "usl")?;
    if let (Some(l), Some(u)) = (lsl, usl)
        && l >= u
    {
        return Err(ctx.src.error(
            &m.lsl.as_ref().unwrap().span(),
            &format!("{field}.lsl"),
            format!(
                "LSL {} must be below USL {} (in {unit})",
                l * factor,
                u * factor
            ),
        ));
    }
    Ok(Measure {
        name,
        kind,
        unit,
        unit_factor: factor,
        lsl,
        usl,
        nominal: 0.0,
        drawn: 0.0,
    })
}

fn report_unit(
    ctx: &Ctx,
    m: &RawMeasure,
    dim: Dim,
    field: &str,
) -> Result<(String, f64), InputError> {
    let default = if dim == Dim::LENGTH {
        "mm"
    } else if dim == Dim::ANGLE {
        "deg"
    } else if dim == Dim::ANGLE_PER_LENGTH {
        "deg/m"
    } else {
        ""
    };
    let unit = m
        .unit
        .as_ref()
        .map(|u| u.get_ref().clone())
        .unwrap_or_else(|| default.to_string());
    if unit.is_empty() {
        return Ok(("1".to_string(), 1.0));
    }
    let f = crate::units::unit_factor(&unit, dim).map_err(|e| {
        let sp = m.unit.as_ref().map(|u| u.span()).unwrap_or(m.name.span());
        ctx.src.error(&sp, &format!("{field}.unit"), e.to_string())
    })?;
    Ok((unit, 1.0 / f))
}

fn build_pretension(
    ctx: &Ctx,
    raw: &Spanned<RawPretension>,
    measures: &mut Vec<Measure>,
) -> Result<Pretension, InputError> {
    let p = raw.get_ref();
    let name = p.name.get_ref().clone();
    let field = format!("pretension `{name}`");
    let roller = ctx.feature_ref(&p.roller, &format!("{field}.roller"))?;
    let track = ctx.feature_ref(&p.track, &format!("{field}.track"))?;
    if ctx.features[roller].kind != FeatureKind::Roller {
        return Err(ctx.src.error(
            &p.roller.span(),
            &format!("{field}.roller"),
            format!("`{}` is not a roller feature", p.roller.get_ref()),
        ));
    }
    if ctx.features[track].kind != FeatureKind::Track {
        return Err(ctx.src.error(
            &p.track.span(),
            &format!("{field}.track"),
            format!("`{}` is not a track feature", p.track.get_ref()),
        ));
    }
    let normal = direction(ctx.src, &p.normal, &format!("{field}.normal"))?;
    let (_, minus) = ctx.size_limits(roller);
    let roller_min = ctx.features[roller].size - minus;
    let limit = |v: &Option<SValue>, key: &str| -> Result<Option<f64>, InputError> {
        v.as_ref()
            .map(|v| quantity(ctx.src, v, &format!("{field}.{key}"), Dim::LENGTH))
            .transpose()
    };
    let (lsl, usl) = (
        limit(&p.clearance_lsl, "clearance_lsl")?,
        limit(&p.clearance_usl, "clearance_usl")?,
    );
    if let (Some(l), Some(u)) = (lsl, usl)
        && l >= u
    {
        return Err(ctx.src.error(
            &p.clearance_lsl.as_ref().expect("given").span(),
            &format!("{field}.clearance_lsl"),
            format!(
                "clearance_lsl {:.4} mm is not below clearance_usl {:.4} mm",
                l * 1e3,
                u * 1e3
            ),
        ));
    }
    // The four measures a pretension adds, in mm.
    let mm = |suffix: &str, kind: MeasureKind, lsl: Option<f64>, usl: Option<f64>| Measure {
        name: format!("{name}.{suffix}"),
        kind,
        unit: "mm".into(),
        unit_factor: 1e3,
        lsl,
        usl,
        nominal: 0.0,
        drawn: 0.0,
    };
    let a = measures.len();
    measures.push(mm(
        "assembling_diameter",
        MeasureKind::AssemblingDiameter {
            roller,
            track,
            normal,
        },
        None,
        None,
    ));
    measures.push(mm(
        "interference",
        MeasureKind::Interference {
            roller,
            track,
            normal,
        },
        None,
        None,
    ));
    measures.push(mm(
        "misfit",
        MeasureKind::Distance {
            from: roller,
            to: track,
            direction: normal,
        },
        None,
        None,
    ));
    measures.push(mm(
        "clearance",
        MeasureKind::Clearance {
            outer: track,
            inner: roller,
        },
        lsl,
        usl,
    ));
    Ok(Pretension {
        name,
        assembling_measure: a,
        interference_measure: a + 1,
        misfit_measure: a + 2,
        clearance_measure: a + 3,
        roller_min_diameter: roller_min,
    })
}

fn study(src: &Source, raw: Option<&Spanned<RawStudy>>) -> Result<Study, InputError> {
    let mut s = Study {
        samples: DEFAULT_SAMPLES,
        seed: 1,
        confidence: 0.95,
        jam_target: None,
    };
    let Some(r) = raw else { return Ok(s) };
    let r = r.get_ref();
    if let Some(n) = &r.samples {
        let v = *n.get_ref();
        if v < 1 {
            return Err(src.error(
                &n.span(),
                "study.samples",
                format!("samples must be at least 1, got {v}"),
            ));
        }
        if v as u64 > crate::montecarlo::MAX_SAMPLES {
            return Err(src.error(
                &n.span(),
                "study.samples",
                format!(
                    "samples must be at most 10^12 = {} (about 12 days at 10^6 samples/s), got {v}",
                    crate::montecarlo::MAX_SAMPLES
                ),
            ));
        }
        s.samples = v as u64;
    }
    if let Some(n) = &r.seed {
        let v = *n.get_ref();
        if v < 0 {
            return Err(src.error(
                &n.span(),
                "study.seed",
                "seed must be a non-negative integer",
            ));
        }
        s.seed = v as u64;
    }
    if let Some(c) = &r.confidence {
        let v = *c.get_ref();
        if !(v > 0.5 && v < 1.0) {
            return Err(src.error(
                &c.span(),
                "study.confidence",
                format!("confidence must be in (0.5, 1), e.g. 0.95, got {v}"),
            ));
        }
        s.confidence = v;
    }
    if let Some(t) = &r.jam_target {
        let v = *t.get_ref();
        if !(v > 0.0 && v < 1.0) {
            return Err(src.error(
                &t.span(),
                "study.jam_target",
                format!("jam_target is a probability in (0, 1), e.g. 1e-5, got {v}"),
            ));
        }
        s.jam_target = Some(v);
    }
    Ok(s)
}

/// Build the tolerance model of a file; `None` if it has no parts.
pub(crate) fn assembly(
    src: &Source,
    raw: &super::raw::RawFile,
    warnings: &mut Vec<InputWarning>,
) -> Result<Option<Assembly>, InputError> {
    // A file of only variation sources and measures (no parts) is a tolerance model too:
    // its measures read the variations directly. With no parts and no measures there is
    // nothing to study (a mechanism-only file).
    let parts: &[Spanned<RawPart>] = raw.part.as_deref().unwrap_or(&[]);
    if parts.is_empty() {
        if let Some(m) = raw.moves.as_ref().and_then(|m| m.first()) {
            return Err(src.error(&m.span(), "move", "moves need parts: add [[part]] sections"));
        }
        if raw.measure.as_ref().is_none_or(|m| m.is_empty())
            && raw.stack.as_ref().is_none_or(|s| s.is_empty())
        {
            return Ok(None);
        }
    }
    let mut ctx = Ctx {
        src,
        parts: Vec::new(),
        part_spans: Vec::new(),
        part_datums: Vec::new(),
        features: Vec::new(),
        feature_spans: Vec::new(),
        by_name: HashMap::new(),
        inputs: Vec::new(),
        variations: Vec::new(),
        float_slots: 0,
        warnings: Vec::new(),
    };
    for p in parts {
        ctx.add_part(p)?;
    }
    // Size tolerances first (position bonuses read the size limits), then the others.
    for (pi, p) in parts.iter().enumerate() {
        let (sizes, others): (Vec<_>, Vec<_>) = p
            .get_ref()
            .tolerance
            .iter()
            .flatten()
            .partition(|t| t.get_ref().kind.get_ref() == "size");
        let _ = others;
        let mut tmp = RawPartTolerances { pi, list: sizes };
        tmp.apply(&mut ctx, p)?;
    }
    for (pi, p) in parts.iter().enumerate() {
        let others: Vec<_> = p
            .get_ref()
            .tolerance
            .iter()
            .flatten()
            .filter(|t| t.get_ref().kind.get_ref() != "size")
            .collect();
        let mut tmp = RawPartTolerances { pi, list: others };
        tmp.apply(&mut ctx, p)?;
    }
    for v in raw.variation.iter().flatten() {
        ctx.add_variation(v)?;
    }
    let no_moves: Vec<Spanned<RawMove>> = Vec::new();
    let moves = match raw.moves.as_ref().filter(|m| !m.is_empty()) {
        Some(m) => m,
        None if parts.is_empty() => &no_moves,
        None => return Err(src.error(
            &parts[0].span(),
            "move",
            "the assembly has parts but no [[move]]: place at least one part with kind = \"fixed\"",
        )),
    };
    let mut infos = Vec::new();
    for m in moves {
        infos.push(build_move(&mut ctx, m)?);
    }
    if !parts.is_empty() && !infos.iter().any(|i| matches!(i.step, Step::Fixed { .. })) {
        return Err(src.error(&moves[0].span(), "move", "no part is fixed: one part (the base, e.g. the wing on its jacks) needs kind = \"fixed\""));
    }
    // Drilled features: their own location tolerances no longer apply (one note for all).
    let mut superseded_notes = Vec::new();
    for i in &infos {
        if let Step::Drill {
            feature, through, ..
        } = i.step
        {
            let n = ctx
                .inputs
                .iter()
                .filter(|inp| matches!(inp.effect, Effect::Translate { feature: f, .. } | Effect::Rotate { feature: f, .. } | Effect::PositionBonus { feature: f, .. } if f == feature))
                .count();
            if n > 0 {
                superseded_notes.push(format!(
                    "{} (from {})",
                    ctx.features[feature].name, ctx.features[through].name
                ));
            }
        }
    }
    if !superseded_notes.is_empty() {
        warnings.push(src.note(&moves[0].span(), "move (drill)", format!("{} features are passed from tools, so their own position, orientation and profile tolerances no longer apply: {}", superseded_notes.len(), superseded_notes.join(", "))));
    }
    let mut steps = order_steps(&ctx, infos)?;
    releases(&ctx, &mut steps, raw)?;
    let mut names = Vec::new();
    let mut measures = Vec::new();
    for m in raw.measure.iter().flatten() {
        measures.push(build_measure(&ctx, m, &mut names)?);
    }
    let mut pretension = Vec::new();
    for p in raw.pretension.iter().flatten() {
        pretension.push(build_pretension(&ctx, p, &mut measures)?);
    }
    // Dimension chains last: their contributors may read any measure above.
    for st in raw.stack.iter().flatten() {
        let mut sinks = super::stack::Sinks {
            inputs: &mut ctx.inputs,
            variations: &mut ctx.variations,
            measures: &mut measures,
        };
        super::stack::add_stack(src, st, &mut sinks)?;
    }
    // Every part a measure uses must be placed.
    let placed: Vec<usize> = steps
        .iter()
        .filter_map(|s| match s {
            Step::Fixed { part } | Step::Locate { part, .. } | Step::BestFit { part, .. } => {
                Some(*part)
            }
            Step::Drill { .. } | Step::Release { .. } => None,
        })
        .collect();
    for (pi, p) in ctx.parts.iter().enumerate() {
        if !placed.contains(&pi) && !p.tool {
            warnings.push(src.warning(
                &ctx.part_spans[pi],
                "part",
                format!(
                    "part `{}` is never placed; its features are at their nominal positions",
                    p.name
                ),
            ));
        }
    }
    ctx.warnings.append(warnings);
    let study = study(src, raw.study.as_ref())?;
    let correlations = super::correlation::correlations(src, raw, &ctx.inputs)?;
    let mut asm = Assembly {
        parts: ctx.parts,
        features: ctx.features,
        inputs: ctx.inputs,
        variations: ctx.variations,
        steps,
        float_slots: ctx.float_slots,
        measures,
        pretension,
        study,
        correlations,
        derived: Default::default(),
    };
    asm.prepare();
    warnings.append(&mut ctx.warnings);
    // Nominal evaluation: every mating must reproduce the nominal geometry (identity poses).
    // The drawn geometry is every deviation at zero (a zone off its nominal, or a mean shift,
    // moves the mean, not the drawing); the measures' nominals are at the inputs' means.
    // The drawn geometry has no twist: a systematic (assembly-state) or service twist is a
    // deformation of the process or of a load case, not part of the drawing.
    let drawn = asm.drawn_variant();
    let drawn_asm = drawn.as_ref().unwrap_or(&asm);
    let mut scratch = drawn_asm.scratch();
    drawn_asm.set_drawn(&mut scratch);
    let mut out = vec![0.0; asm.measures.len()];
    drawn_asm.evaluate(&mut scratch, &mut out).map_err(|e| {
        let msg = format!("the nominal assembly cannot be built: {e}");
        match (moves.first(), raw.measure.as_ref().and_then(|m| m.first())) {
            (Some(m), _) => src.error(&m.span(), "move", msg),
            (None, Some(m)) => src.error(&m.span(), "measure", msg),
            (None, None) => src.error(&raw.assembly.span(), "assembly", msg),
        }
    })?;
    let nominal_poses = scratch.part_poses();
    for (pi, pose) in nominal_poses.iter().enumerate() {
        let dt = pose.trans().norm();
        let dr = pose.angle();
        if dt > 1e-9 || dr > 1e-9 {
            let span = moves
                .iter()
                .find(|m| {
                    m.get_ref()
                        .part
                        .as_ref()
                        .map(|p| p.get_ref() == &asm.parts[pi].name)
                        .unwrap_or(false)
                })
                .map(|m| m.span())
                .unwrap_or(ctx.part_spans[pi].clone());
            return Err(src.error(&span, "move", format!("at nominal, this mating puts part `{}` {:.6} mm and {:.6} deg away from where its features are drawn: features are given in assembly coordinates, so mating features must coincide at nominal (plane datums face to face, axes coaxial)", asm.parts[pi].name, dt * 1e3, dr.to_degrees())));
        }
    }
    for (m, v) in asm.measures.iter_mut().zip(&out) {
        m.drawn = *v;
    }
    let mut scratch = asm.scratch();
    asm.set_nominal(&mut scratch);
    asm.evaluate(&mut scratch, &mut out).map_err(|e| {
        src.error(
            &raw.assembly.span(),
            "assembly",
            format!("the assembly with every tolerance at its mean cannot be built: {e}"),
        )
    })?;
    for (m, v) in asm.measures.iter_mut().zip(&out) {
        m.nominal = *v;
    }
    Ok(Some(asm))
}

/// The tolerances of one part in a chosen order.
struct RawPartTolerances<'r> {
    pi: usize,
    list: Vec<&'r Spanned<RawTolerance>>,
}

impl RawPartTolerances<'_> {
    fn apply(&mut self, ctx: &mut Ctx, part: &Spanned<RawPart>) -> Result<(), InputError> {
        let _ = part;
        let pname = ctx.parts[self.pi].name.clone();
        let ndatums = ctx.part_datums[self.pi].len();
        for t in &self.list {
            let tr = t.get_ref();
            let field = format!("part `{pname}`.tolerance on `{}`", tr.feature.get_ref());
            let full = Spanned::new(
                tr.feature.span(),
                format!("{pname}.{}", tr.feature.get_ref()),
            );
            let fi = ctx.feature_ref(&full, &format!("{field}.feature"))?;
            let fk = ctx.features[fi].kind;
            if let Some(d) = &tr.datums {
                for l in d.get_ref().split('|').map(str::trim) {
                    let idx = match l {
                        "A" => 0,
                        "B" => 1,
                        "C" => 2,
                        _ => 99,
                    };
                    if idx >= ndatums {
                        let have = if ndatums == 0 {
                            "none".to_string()
                        } else {
                            ["A", "B", "C"][..ndatums].join("|")
                        };
                        return Err(ctx.src.error(&d.span(), &format!("{field}.datums"), format!("datum `{l}` is not defined on part `{pname}` (its datums: {have}); declare `datums = [\"A-feature\", \"B-feature\", \"C-feature\"]` on the part")));
                    }
                }
            }
            ctx.add_tolerance(fi, fk, tr, t.span(), &field)?;
            tolerance_versus_part(ctx, self.pi, &pname, tr, &field);
        }
        Ok(())
    }
}

/// Warns when a length tolerance is larger than its part (the largest distance between the
/// part's feature origins, or its largest feature size): most often a wrong unit.
fn tolerance_versus_part(ctx: &mut Ctx, pi: usize, pname: &str, tr: &RawTolerance, field: &str) {
    let Some(v) = &tr.value else { return };
    let Ok(value) = quantity(ctx.src, v, field, Dim::LENGTH) else {
        return;
    };
    let origins: Vec<Vector3<f64>> = ctx
        .features
        .iter()
        .filter(|f| f.part == pi)
        .map(|f| *f.frame.trans())
        .collect();
    let mut extent = ctx
        .features
        .iter()
        .filter(|f| f.part == pi && f.size.is_finite())
        .map(|f| f.size)
        .fold(0.0, f64::max);
    for (i, a) in origins.iter().enumerate() {
        for b in &origins[i + 1..] {
            extent = extent.max((a - b).norm());
        }
    }
    if extent > 0.0 && value.abs() > extent {
        let w = ctx.src.warning(
            &v.span(),
            &format!("{field}.value"),
            format!(
                "the tolerance {:.6} mm is larger than part `{pname}` itself ({:.6} mm across \
                 its features); check the value and its unit",
                value * 1e3,
                extent * 1e3
            ),
        );
        ctx.warnings.push(w);
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn shipped_textbook_assemblies_load() {
        let a = crate::input::load(std::path::Path::new("assemblies/linear_stack.toml"))
            .unwrap_or_else(|e| panic!("{e}"));
        let asm = a.assembly.unwrap();
        // 100 - (20 + 25 + 30 + 24.5) = 0.5 mm nominal gap; 5 tolerance inputs; 5 moves.
        assert!((asm.measures[0].nominal - 0.5e-3).abs() < 1e-15);
        assert_eq!(asm.inputs.len(), 5);
        assert_eq!(asm.steps.len(), 5);
        let b = crate::input::load(std::path::Path::new("assemblies/pin_hole_float.toml"))
            .unwrap_or_else(|e| panic!("{e}"));
        // Two float drives for the hole (disc) and one for the slot.
        assert_eq!(b.assembly.unwrap().inputs.len(), 3);
    }
}
