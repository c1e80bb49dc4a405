//! Checks of a validated file that `run` would otherwise meet only while sampling (errors), and
//! implausible values that are most often a slip (warnings); each names the line.

use std::path::Path;

use super::error::{InputError, InputWarning, Source};
use super::raw::RawFile;
use crate::assembly::Assembly;
use crate::mechanism::Mechanism;
use crate::study::Coupling;

/// What the reader built from a file.
pub(crate) struct Built<'a> {
    pub asm: Option<&'a Assembly>,
    pub mech: Option<&'a Mechanism>,
    pub coupling: Option<&'a Coupling>,
    pub without_tooling: Option<&'a Path>,
}

/// The file-level checks: a tolerance model with nothing to study is refused; a stiffness
/// scale that can reach zero, a negative clearance and a `without_tooling` that names a
/// missing file or this file are warned about.
pub(crate) fn check(
    path: &Path,
    src: &Source,
    raw: &RawFile,
    built: Built,
    warnings: &mut Vec<InputWarning>,
) -> Result<(), InputError> {
    let Built {
        asm,
        mech,
        coupling,
        without_tooling,
    } = built;
    if let Some(a) = asm
        && a.measures.is_empty()
        && coupling.is_none()
    {
        let span = raw
            .part
            .as_ref()
            .and_then(|p| p.first())
            .map(|p| p.span())
            .unwrap_or(0..0);
        return Err(src.error(
            &span,
            "measure",
            "the file has parts but no [[measure]]: a study needs at least one measure (e.g. a \
             distance between two features with lsl/usl)",
        ));
    }
    if let Some(a) = asm {
        geometry(src, raw, a, warnings)?;
    }
    let rm = raw.mechanism.as_ref().map(|m| m.get_ref());
    if let (Some(m), Some(rm)) = (mech, rm) {
        let c = m.spec().nominal.clearance_m;
        if let Some(k) = (0..c.len()).find(|&i| c[i] < 0.0) {
            let span = rm.clearance.as_ref().map(|v| v.span()).unwrap_or(0..0);
            warnings.push(src.warning(
                &span,
                "mechanism.clearance",
                format!(
                    "roller {} has a negative clearance ({:.4} mm): an interference, not a gap",
                    k + 1,
                    c[k] * 1e3
                ),
            ));
        }
    }
    if let (Some(a), Some(cp), Some(ri)) = (
        asm,
        coupling,
        rm.and_then(|m| m.inputs.as_ref()).map(|i| i.get_ref()),
    ) {
        if let Some((k, name)) = cp
            .map
            .clearance
            .iter()
            .zip(
                ri.clearance
                    .iter()
                    .flat_map(|n| n.get_ref().iter().map(|s| s.get_ref().as_str())),
            )
            .find_map(|(k, name)| {
                k.filter(|&k| a.measures[k].nominal < 0.0)
                    .map(|k| (k, name))
            })
        {
            let span = ri.clearance.as_ref().map(|v| v.span()).unwrap_or(0..0);
            warnings.push(src.warning(
                &span,
                "mechanism.inputs.clearance",
                format!(
                    "clearance measure `{name}` is negative at nominal ({:.4} mm): the roller is \
                     in interference in the nominal assembly",
                    a.measures[k].nominal * 1e3
                ),
            ));
        }
        if let (Some(k), Some(n)) = (cp.map.stiffness_scale, &ri.stiffness_scale) {
            let st = crate::study::contrib::stacks(a, a.measures.len(), |values, out| {
                let mut s = a.scratch();
                s.values.copy_from_slice(values);
                if a.evaluate(&mut s, out).is_err() {
                    out.iter_mut().for_each(|o| *o = f64::NAN);
                }
            });
            let (nominal, half) = (a.measures[k].nominal, st.worst_case[k]);
            if nominal - half <= 0.0 {
                warnings.push(src.warning(
                    &n.span(),
                    "mechanism.inputs.stiffness_scale",
                    format!(
                        "stiffness scale measure `{}` reaches {:.4} at its worst case ({:.4} - \
                         {:.4}): a scale <= 0 makes the panel stiffness indefinite, and those \
                         samples' force solves have no solution",
                        n.get_ref(),
                        nominal - half,
                        nominal,
                        half
                    ),
                ));
            }
        }
    }
    if let (Some(target), Some(p)) = (
        without_tooling,
        raw.study
            .as_ref()
            .and_then(|s| s.get_ref().without_tooling.as_ref()),
    ) {
        let same = match (std::fs::canonicalize(path), std::fs::canonicalize(target)) {
            (Ok(a), Ok(b)) => a == b,
            _ => false,
        };
        if !target.is_file() {
            warnings.push(src.warning(
                &p.span(),
                "study.without_tooling",
                format!(
                    "`{}` is not a file (the path is relative to this file's folder): `trade \
                     --vary tooling=on,off` will fail",
                    target.display()
                ),
            ));
        } else if same {
            warnings.push(src.warning(
                &p.span(),
                "study.without_tooling",
                "names this file itself: the no-tooling variant would be the same design",
            ));
        }
    }
    Ok(())
}

/// The largest tilt a drawing's orientation zone gives a feature, deg: beyond it the value is
/// most often a slip (a length typed as an angle, a missing `length`).
pub(crate) const MAX_TILT_DEG: f64 = 10.0;
/// The largest position or profile deviation a drawing holds a feature to, m.
pub(crate) const MAX_DEVIATION_M: f64 = 0.1;
/// The largest twist rate of a part, deg/m (a wing on its jacks twists by a tenth of it).
pub(crate) const MAX_TWIST_DEG_PER_M: f64 = 10.0;
/// The farthest a roller's centre may lie from its track's line (along the normal and across),
/// in roller diameters: a roller runs in its track.
pub(crate) const MAX_ROLLER_OFF_TRACK_DIAMETERS: f64 = 5.0;
/// The smallest angle between a pretension's normal and its track's direction, deg: the fit
/// is measured across the track, not along it.
pub(crate) const MIN_NORMAL_TO_TRACK_DEG: f64 = 45.0;

/// The smallest angle between a locating axis (datum B or C: a hole, pin, slot) and the plane
/// of datum A, deg: a pin nearly in its face's plane pierces it far away, and every tilt of it
/// moves the part by the tilt over the sine of this angle squared.
pub(crate) const MIN_AXIS_TO_PLANE_DEG: f64 = 30.0;

/// The span of part `name`'s section (the file's start when not found).
fn part_span(raw: &RawFile, name: &str) -> std::ops::Range<usize> {
    raw.part
        .iter()
        .flatten()
        .find(|p| p.get_ref().name.get_ref() == name)
        .map(|p| p.get_ref().name.span())
        .unwrap_or(0..0)
}

/// Geometry no drawing would hold, warned about with the threshold used: an orientation
/// tilt beyond [`MAX_TILT_DEG`], a position or profile deviation beyond [`MAX_DEVIATION_M`],
/// a twist rate beyond [`MAX_TWIST_DEG_PER_M`], a roller far off its pretension's track or a
/// pretension normal along the track; refused: a roller size tolerance that leaves no
/// positive minimum diameter.
fn geometry(
    src: &Source,
    raw: &RawFile,
    a: &Assembly,
    warnings: &mut Vec<InputWarning>,
) -> Result<(), InputError> {
    use crate::assembly::model::{Effect, MeasureKind, Variation};
    let reach = |i: &crate::assembly::model::Input| {
        let (lo, hi) = i.dist.worst_case();
        lo.abs().max(hi.abs())
    };
    // One warning per tolerance (its inputs share a source name).
    let mut warned: Vec<&str> = Vec::new();
    for i in &a.inputs {
        if warned.contains(&i.source.as_str()) {
            continue;
        }
        let (feature, msg) = match i.effect {
            Effect::Rotate { feature, .. } if reach(i).to_degrees() > MAX_TILT_DEG => (
                feature,
                format!(
                    "`{}` tilts the feature by up to {:.4} deg, more than the {MAX_TILT_DEG} deg \
                     an orientation zone plausibly allows: check the angle or the zone's length",
                    i.source,
                    reach(i).to_degrees()
                ),
            ),
            Effect::Translate { feature, .. } | Effect::PositionBonus { feature, .. }
                if reach(i) > MAX_DEVIATION_M =>
            {
                (
                    feature,
                    format!(
                        "`{}` moves the feature by up to {:.1} mm, more than the {} mm a drawing \
                         plausibly allows (a pin far off its datum plane, or a slip in a value)",
                        i.source,
                        reach(i) * 1e3,
                        MAX_DEVIATION_M * 1e3
                    ),
                )
            }
            _ => continue,
        };
        let part = &a.parts[a.features[feature].part].name;
        warned.push(&i.source);
        warnings.push(src.warning(
            &part_span(raw, part),
            &format!("part `{part}`.tolerance"),
            msg,
        ));
    }
    // Locating axes nearly in the plane of their datum A, on the part and on its targets.
    for step in &a.steps {
        let crate::assembly::model::Step::Locate {
            part,
            datums,
            targets,
            ..
        } = step
        else {
            continue;
        };
        for (side, feats) in [("datum", datums), ("target", targets)] {
            let Some(plane) = feats[0].filter(|&f| a.features[f].kind.is_plane()) else {
                continue;
            };
            let n = a.features[plane].frame.rot().column(2).into_owned();
            for (letter, axis) in [("B", feats[1]), ("C", feats[2])] {
                let Some(axis) = axis.filter(|&f| a.features[f].kind.is_axis()) else {
                    continue;
                };
                let z = a.features[axis].frame.rot().column(2).into_owned();
                let sine = n.dot(&z).abs().min(1.0);
                let angle = sine.asin().to_degrees();
                if angle < MIN_AXIS_TO_PLANE_DEG {
                    let name = &a.parts[*part].name;
                    let amplification = if sine > 0.0 {
                        format!("{:.3e}", 1.0 / sine)
                    } else {
                        "an unbounded factor".to_string()
                    };
                    warnings.push(src.warning(
                        &part_span(raw, name),
                        &format!("part `{name}`.datums"),
                        format!(
                            "{side} {letter} `{}` meets the plane of {side} A `{}` at {angle:.4} \
                             deg, less than {MIN_AXIS_TO_PLANE_DEG} deg: its axis pierces the \
                             plane far from the feature, and its deviations move the part by \
                             {amplification} times their size; a locating pin or hole stands \
                             across its face (check the axis direction)",
                            a.features[axis].name, a.features[plane].name
                        ),
                    ));
                }
            }
        }
    }
    for (vi, v) in a.variations.iter().enumerate() {
        let Variation::Twist { name, nominal, .. } = v else {
            continue;
        };
        let spread = a
            .inputs
            .iter()
            .filter(|i| i.effect == Effect::Variation { variation: vi })
            .map(|i| {
                let (lo, hi) = i.dist.worst_case();
                (lo - i.dist.mean()).abs().max((hi - i.dist.mean()).abs())
            })
            .fold(0.0, f64::max);
        let rate = (nominal.abs() + spread).to_degrees();
        if rate > MAX_TWIST_DEG_PER_M {
            let span = raw
                .variation
                .iter()
                .flatten()
                .find(|r| r.get_ref().name.get_ref() == name)
                .map(|r| r.span())
                .unwrap_or(0..0);
            warnings.push(src.warning(
                &span,
                &format!("variation `{name}`"),
                format!(
                    "the twist reaches {rate:.4} deg/m, more than the {MAX_TWIST_DEG_PER_M} \
                     deg/m a part plausibly twists: check the unit (deg/m) and the value"
                ),
            ));
        }
    }
    for (pi, p) in a.pretension.iter().enumerate() {
        let span = raw
            .pretension
            .as_ref()
            .and_then(|r| r.get(pi))
            .map(|r| r.get_ref().name.span())
            .unwrap_or(0..0);
        let field = format!("pretension `{}`", p.name);
        if p.roller_min_diameter.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return Err(src.error(
                &span,
                &format!("{field}.roller"),
                format!(
                    "the roller's size tolerance leaves a minimum diameter of {:.4} mm: a \
                     roller's diameter minus its lower size tolerance must be > 0",
                    p.roller_min_diameter * 1e3
                ),
            ));
        }
        let MeasureKind::Interference {
            roller,
            track,
            normal,
        } = a.measures[p.interference_measure].kind
        else {
            continue;
        };
        let (r, t) = (&a.features[roller], &a.features[track]);
        let along = t.frame.rot().column(0).into_owned();
        let d = r.frame.trans() - t.frame.trans();
        let off = (d - along * d.dot(&along)).norm();
        let limit = MAX_ROLLER_OFF_TRACK_DIAMETERS * r.size;
        if off > limit {
            warnings.push(src.warning(
                &span,
                &format!("{field}.track"),
                format!(
                    "roller `{}` lies {:.1} mm off the line of track `{}`, more than \
                     {MAX_ROLLER_OFF_TRACK_DIAMETERS} roller diameters ({:.1} mm): a roller \
                     runs in its own track; check the pairing",
                    r.name,
                    off * 1e3,
                    t.name,
                    limit * 1e3
                ),
            ));
        }
        let angle = normal.dot(&along).abs().clamp(0.0, 1.0).acos().to_degrees();
        if angle < MIN_NORMAL_TO_TRACK_DEG {
            warnings.push(src.warning(
                &span,
                &format!("{field}.normal"),
                format!(
                    "the normal is {angle:.1} deg from the direction of track `{}`, less than \
                     {MIN_NORMAL_TO_TRACK_DEG} deg: the fit is measured across the track (its \
                     normal), not along it",
                    t.name
                ),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use crate::input::{AssemblyFile, InputError, parse};

    fn shipped(name: &str) -> (std::path::PathBuf, String) {
        let p = Path::new("assemblies").join(name);
        let text = std::fs::read_to_string(&p).unwrap();
        (p, text)
    }

    /// `name` with `from` replaced by `to` (which must occur), read as if it were the file.
    fn edited(name: &str, from: &str, to: &str) -> Result<AssemblyFile, InputError> {
        let (p, text) = shipped(name);
        assert!(text.contains(from), "{from:?} not in {name}");
        parse(&p, text.replacen(from, to, 1))
    }

    /// The messages of severity warning (every check here asks the user to act).
    fn warnings(f: &AssemblyFile) -> Vec<String> {
        f.warnings_to_act_on().map(|w| w.to_string()).collect()
    }

    /// 1-based line of the first occurrence of `needle` in `name` after the edit.
    fn line_of(text: &str, needle: &str) -> usize {
        text[..text.find(needle).unwrap()].matches('\n').count() + 1
    }

    #[test]
    fn huge_finite_values_are_refused_at_their_line() {
        let e = edited(
            "linear_stack.toml",
            "value = \"0.06 mm\"",
            "value = \"1e308 mm\"",
        )
        .unwrap_err();
        assert!(e.message.contains("too large: at most 10 km"), "{e}");
        let (_, text) = shipped("linear_stack.toml");
        assert_eq!(e.location.line, line_of(&text, "0.06 mm"));
        let e = edited(
            "linear_stack.toml",
            "origin = \"10, 10, 100 mm\"",
            "origin = \"10, 10, 1e24 mm\"",
        )
        .unwrap_err();
        assert!(e.message.contains("`1e24 mm` is too large"), "{e}");
        assert!(e.field.ends_with("origin"), "{e}");
        // An exponent in a point is a number, not the start of its unit.
        let f = edited(
            "linear_stack.toml",
            "origin = \"10, 10, 100 mm\"",
            "origin = \"10, 10, 1e2 mm\"",
        )
        .unwrap();
        assert!((f.assembly.unwrap().measures[0].nominal - 0.5e-3).abs() < 1e-12);
    }

    #[test]
    fn a_sample_count_past_the_maximum_is_refused_at_its_line() {
        let e = edited(
            "linear_stack.toml",
            "samples = 200000",
            "samples = 9200000000000000000",
        )
        .unwrap_err();
        assert!(e.message.contains("at most 10^12"), "{e}");
        assert_eq!(e.field, "study.samples");
        let (_, text) = shipped("linear_stack.toml");
        assert_eq!(e.location.line, line_of(&text, "samples = 200000"));
    }

    #[test]
    fn a_file_with_parts_and_no_measure_is_refused() {
        let (p, text) = shipped("linear_stack.toml");
        let cut = &text[..text.find("[[measure]]").unwrap()];
        let e = parse(&p, cut.to_string()).unwrap_err();
        assert!(e.message.contains("no [[measure]]"), "{e}");
        assert_eq!(e.location.line, line_of(&text, "[[part]]"));
    }

    #[test]
    fn a_locating_pin_nearly_in_its_face_plane_is_warned_about() {
        // The master tool pin turned to lie 0.0006 deg off the tool plane (atan 1e-5): its axis
        // pierces the plane far away, and a 0.4 mm position zone becomes metres of spread.
        let from =
            "{ name = \"tool_pin1\", kind = \"pin\", origin = \"250, 0, 0 mm\", axis = [0, 0, 1]";
        let to = "{ name = \"tool_pin1\", kind = \"pin\", origin = \"250, 0, 0 mm\", axis = [1, 0, 0.00001]";
        let (_, text) = shipped("fowler_flap.toml");
        let before = warnings(&parse(Path::new("assemblies/fowler_flap.toml"), text).unwrap());
        let f = edited("fowler_flap.toml", from, to).unwrap();
        let w: Vec<String> = warnings(&f)
            .into_iter()
            .filter(|w| !before.contains(w))
            .collect();
        let pin: Vec<&String> = w.iter().filter(|w| w.contains("tool_pin1")).collect();
        assert!(!pin.is_empty(), "{w:?}");
        assert!(
            pin[0].contains("0.0006 deg, less than 30 deg") && pin[0].contains("1.000e5 times"),
            "{}",
            pin[0]
        );
        assert!(pin[0].contains(".datums"), "{}", pin[0]);
        // At 45 deg the pin stands plausibly: no warning.
        let f = edited(
            "fowler_flap.toml",
            from,
            &to.replace("[1, 0, 0.00001]", "[1, 0, 1]"),
        )
        .unwrap();
        assert!(
            !warnings(&f).iter().any(|w| w.contains("meets the plane")),
            "{:?}",
            warnings(&f)
        );
    }

    #[test]
    fn a_tolerance_larger_than_its_part_is_warned_about() {
        // 60 mm of profile on a block 24.5 mm high: a unit slip (cm for mm).
        let f = edited(
            "linear_stack.toml",
            "value = \"0.06 mm\"",
            "value = \"6 cm\"",
        )
        .unwrap();
        let w = warnings(&f);
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(w[0].contains("larger than part `block4`"), "{}", w[0]);
        let (_, text) = shipped("linear_stack.toml");
        assert!(
            w[0].contains(&format!(":{}:", line_of(&text, "0.06 mm"))),
            "{}",
            w[0]
        );
        assert!(
            warnings(&parse(Path::new("assemblies/linear_stack.toml"), text).unwrap()).is_empty()
        );
    }

    #[test]
    fn a_stiffness_scale_that_can_reach_zero_is_warned_about() {
        let f = edited(
            "fowler_flap.toml",
            "nominal = 1.0\nvalue = 0.06",
            "nominal = 1.0\nvalue = 1.5",
        )
        .unwrap();
        let w = warnings(&f);
        let hit: Vec<&String> = w.iter().filter(|w| w.contains("stiffness scale")).collect();
        assert_eq!(hit.len(), 1, "{w:?}");
        // 1.0 - 1.5 = -0.5 at the worst case.
        assert!(hit[0].contains("reaches -0.5000"), "{}", hit[0]);
        let (_, text) = shipped("fowler_flap.toml");
        let line = line_of(&text, "stiffness_scale = \"panel_stiffness_scale\"");
        assert!(hit[0].contains(&format!(":{line}:")), "{}", hit[0]);
        // The shipped +/-6 % is not warned about.
        let f = crate::input::load(Path::new("assemblies/fowler_flap.toml")).unwrap();
        assert!(!warnings(&f).iter().any(|w| w.contains("stiffness scale")));
    }

    #[test]
    fn a_negative_clearance_is_warned_about() {
        let f = edited(
            "fowler_flap.toml",
            "clearance = \"0.21 mm\"",
            "clearance = \"-0.05 mm\"",
        )
        .unwrap();
        let w = warnings(&f);
        assert!(
            w.iter()
                .any(|w| w.contains("roller 1 has a negative clearance (-0.0500 mm)")),
            "{w:?}"
        );
    }

    #[test]
    fn without_tooling_naming_a_missing_file_or_the_file_itself_is_warned_about() {
        let from = "without_tooling = \"fowler_flap_no_tooling.toml\"";
        let f = edited("fowler_flap.toml", from, "without_tooling = \"nope.toml\"").unwrap();
        assert!(
            warnings(&f)
                .iter()
                .any(|w| w.contains("study.without_tooling") && w.contains("is not a file")),
            "{:?}",
            warnings(&f)
        );
        let f = edited(
            "fowler_flap.toml",
            from,
            "without_tooling = \"fowler_flap.toml\"",
        )
        .unwrap();
        assert!(
            warnings(&f)
                .iter()
                .any(|w| w.contains("names this file itself")),
            "{:?}",
            warnings(&f)
        );
    }

    #[test]
    fn deep_json_bom_bad_utf8_and_duplicate_keys_get_located_messages() {
        let p = Path::new("assemblies/deep.json");
        let deep = format!(
            "{{\"assembly\": {}1{}}}",
            "{\"a\": ".repeat(30_000),
            "}".repeat(30_000)
        );
        let e = parse(p, deep).unwrap_err();
        assert!(
            e.message.contains("nested deeper than 64 levels"),
            "{}",
            e.message
        );
        assert_eq!(e.location.line, 1);
        // A byte order mark is read past in JSON as in TOML.
        let (_, json) = shipped("linear_stack.json");
        let f = parse(
            Path::new("assemblies/linear_stack.json"),
            format!("\u{feff}{json}"),
        );
        assert!(f.is_ok(), "{:?}", f.err());
        let (tp, toml) = shipped("linear_stack.toml");
        assert!(parse(&tp, format!("\u{feff}{toml}")).is_ok());
        let e = parse(
            &tp,
            toml.replacen("seed = 20261213", "seed = 1\nseed = 2", 1),
        )
        .unwrap_err();
        assert!(e.message.contains("duplicate key `seed`"), "{e}");
        let e = parse(
            Path::new("assemblies/linear_stack.json"),
            json.replacen("\"seed\": 20261213", "\"seed\": 1, \"seed\": 2", 1),
        )
        .unwrap_err();
        assert!(e.message.contains("duplicate key `seed`"), "{e}");
        // Invalid UTF-8: the line and column of the first bad byte.
        let dir = tempfile::tempdir().unwrap();
        let bad = dir.path().join("bad.toml");
        std::fs::write(&bad, b"[assembly]\nname = \"a\xff\"\n").unwrap();
        let e = crate::input::load(&bad).unwrap_err();
        assert_eq!((e.location.line, e.location.column), (2, 10), "{e}");
        assert!(e.message.contains("0xff is not UTF-8"), "{e}");
    }
}
