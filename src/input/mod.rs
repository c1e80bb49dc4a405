//! Reading assembly files: TOML parsed into raw serde structs (`raw`), then validated into
//! domain types (`mechanism`, ...). Every error names the file, line, column and field, and says
//! what would be valid. This is the only module that reads input files.
//!
//! A file ending in `.json` holds the same document in JSON; `json` turns it into the
//! equivalent TOML text and maps positions back, so it is read and checked by the same code.
//! `schema` derives the JSON Schema of the format from the raw structs.

mod allocate;
mod assembly;
mod correlation;
mod data;
pub mod dmig;
pub mod error;
mod json;
mod mechanism;
mod plausible;
mod qif;
mod quantity;
mod raw;
mod schema;
mod stack;

use std::path::Path;

pub use error::{InputError, InputWarning, Location, Severity, Source};
pub use schema::schema;

use crate::mechanism::Mechanism;
use crate::mechanism::sweep::SweepSettings;
use crate::units::Dim;

/// A loaded, validated assembly file.
#[derive(Debug, Clone)]
pub struct AssemblyFile {
    /// Assembly name (used for the report folder).
    pub name: String,
    /// Free-text description.
    pub description: String,
    /// SHA-256-free content fingerprint of the file text (FNV-1a 64, hex), for reports.
    pub fingerprint: String,
    /// The tolerance model (parts, moves, measures), if the file has parts.
    pub assembly: Option<crate::assembly::Assembly>,
    /// The mechanism section, if present.
    pub mechanism: Option<Mechanism>,
    /// The mechanism coupled to the tolerance model (`[mechanism.inputs]`), if declared.
    pub coupling: Option<crate::study::Coupling>,
    /// Sweep settings (defaults filled in), present with a mechanism.
    pub sweep: Option<SweepSettings>,
    /// The file's no-tooling variant (`[study] without_tooling`, resolved against the file's
    /// folder), for `flapstack trade --vary tooling=on,off`; not read here.
    pub without_tooling: Option<std::path::PathBuf>,
    /// The other files the study reads (the panel stiffness CSV or DMIG punch), in the order
    /// read, each with the fingerprint of its text.
    pub read_files: Vec<ReadFile>,
    /// Messages about accepted inputs: warnings (to act on) and notes (facts), in file order
    /// of the checks that made them.
    pub warnings: Vec<InputWarning>,
    /// What `flapstack allocate` reads: the values with `allocate` and the Cpk targets (with
    /// a tolerance model).
    pub allocation: Option<crate::allocate::Spec>,
}

/// A file an assembly file makes the study read, with its fingerprint.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReadFile {
    /// The path as the assembly file writes it (relative to its folder).
    pub name: String,
    /// FNV-1a 64 of the file's text, hex.
    pub fingerprint: String,
}

impl AssemblyFile {
    /// The fingerprint of everything the study reads: the file text's, followed by
    /// ` read=FINGERPRINT` for each file of [`AssemblyFile::read_files`] in order. Shards and
    /// trade partials carry it, so a merge refuses those computed with another panel file.
    pub fn study_fingerprint(&self) -> String {
        let mut s = self.fingerprint.clone();
        for r in &self.read_files {
            s.push_str(" read=");
            s.push_str(&r.fingerprint);
        }
        s
    }

    /// Why a partial labelled `theirs` (a [`AssemblyFile::study_fingerprint`]) was not
    /// computed from this file and the files it reads, naming the file that differs; `None`
    /// when it was.
    pub fn fingerprint_difference(&self, theirs: &str) -> Option<String> {
        if theirs == self.study_fingerprint() {
            return None;
        }
        let mut parts = theirs.split(" read=");
        let text = parts.next().unwrap_or_default();
        if text != self.fingerprint {
            return Some(format!(
                "the assembly file differs (fingerprint {text:?}, this file's is {:?})",
                self.fingerprint
            ));
        }
        let reads: Vec<&str> = parts.collect();
        for (i, r) in self.read_files.iter().enumerate() {
            match reads.get(i) {
                Some(f) if *f == r.fingerprint => {}
                Some(f) => {
                    return Some(format!(
                        "the file it reads, `{}`, differs (fingerprint {f:?}, the file as it \
                         stands has {:?})",
                        r.name, r.fingerprint
                    ));
                }
                None => {
                    return Some(format!(
                        "it was computed without reading `{}`, which this file reads",
                        r.name
                    ));
                }
            }
        }
        Some(format!(
            "it was computed reading {} other files, this file reads {}",
            reads.len(),
            self.read_files.len()
        ))
    }

    /// The messages that ask for action (severity warning), in order.
    pub fn warnings_to_act_on(&self) -> impl Iterator<Item = &InputWarning> {
        self.warnings.iter().filter(|w| !w.is_note())
    }

    /// The notes (facts about the input), in order.
    pub fn notes(&self) -> impl Iterator<Item = &InputWarning> {
        self.warnings.iter().filter(|w| w.is_note())
    }
}

fn fnv1a(text: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

fn read(path: &Path) -> Result<String, InputError> {
    let bytes = std::fs::read(path).map_err(|e| InputError {
        location: Location {
            file: path.to_path_buf(),
            line: 0,
            column: 0,
        },
        field: "(file)".to_string(),
        message: format!("cannot read the assembly file: {e}"),
    })?;
    String::from_utf8(bytes).map_err(|e| {
        // Line and column of the first byte that is not UTF-8 (the text before it is).
        let at = e.utf8_error().valid_up_to();
        let good = std::str::from_utf8(&e.as_bytes()[..at]).unwrap_or_default();
        let line = good.matches('\n').count() + 1;
        let column = good.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        InputError {
            location: Location {
                file: path.to_path_buf(),
                line,
                column,
            },
            field: "(file)".to_string(),
            message: format!(
                "byte 0x{:02x} is not UTF-8: an assembly file is UTF-8 text",
                e.as_bytes()[at]
            ),
        }
    })
}

/// Read and validate an assembly file (JSON when its name ends in `.json`, TOML otherwise).
pub fn load(path: &Path) -> Result<AssemblyFile, InputError> {
    parse(path, read(path)?)
}

/// The measured values of a CSV file with a header row: column `column`, or the only column
/// when the file has one; blank cells are no measurement. Returns the column's name and its
/// values (plain numbers as the file writes them).
pub fn read_measured_csv(
    path: &Path,
    column: Option<&str>,
) -> Result<(String, Vec<f64>), InputError> {
    let text = read(path)?;
    let src = Source::new(path, text);
    let header: Vec<String> = src
        .text
        .lines()
        .find(|l| !l.trim().is_empty())
        .map(|l| {
            l.split(',')
                .map(|c| c.trim().trim_matches('"').to_string())
                .collect()
        })
        .unwrap_or_default();
    let name = match column {
        Some(c) => c.to_string(),
        None if header.len() == 1 => header[0].clone(),
        None => {
            return Err(src.error(
                &(0..0),
                "header",
                format!(
                    "the file has {} columns: name one with --column ({})",
                    header.len(),
                    header.join(", ")
                ),
            ));
        }
    };
    let values = data::read_csv_column(&src, &(0..0), "data", path, &name)?;
    Ok((name, values))
}

/// Whether `path` names a JSON assembly file (it ends in `.json`, any case).
pub fn is_json(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"))
}

/// Read a TOML assembly file and give the same document as JSON text (keys in document
/// order, pretty-printed), which a `.json` file reads back to. Only TOML syntax is checked
/// here; [`load`] validates.
pub fn to_json(path: &Path) -> Result<String, InputError> {
    json::toml_to_json(&Source::new(path, read(path)?))
}

/// Validate an assembly given as text; `path` names it in messages, anchors relative paths and
/// says the format (JSON when it ends in `.json`, TOML otherwise).
pub fn parse(path: &Path, text: String) -> Result<AssemblyFile, InputError> {
    if is_json(path) {
        let (toml_text, offsets) = json::json_to_toml(&Source::new(path, text.clone()))?;
        let src = Source::with_offsets(path, text, offsets);
        parse_source(path, &src, &toml_text)
    } else {
        let src = Source::new(path, text);
        parse_source(path, &src, &src.text)
    }
}

/// Validate the TOML text `toml_text`, whose spans `src` turns into file positions.
fn parse_source(path: &Path, src: &Source, toml_text: &str) -> Result<AssemblyFile, InputError> {
    let raw: raw::RawFile = toml::from_str(toml_text).map_err(|e| {
        let span = e.span().unwrap_or(0..0);
        let mut message = e.message().trim().to_string();
        if message == "duplicate key"
            && let Some(key) = toml_text.get(span.clone())
        {
            let key = key.trim().trim_matches(['"', '\'']);
            message = format!("duplicate key `{key}`: give each key once");
        }
        src.error(&span, "(syntax)", message)
    })?;
    let base_dir = path.parent().unwrap_or(Path::new("."));
    let mut warnings = Vec::new();
    let mut read_files = Vec::new();
    let header = raw.assembly.get_ref();
    let name = header.name.get_ref().clone();
    if name.is_empty()
        || !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    {
        return Err(src.error(
            &header.name.span(),
            "assembly.name",
            format!(
                "`{name}` is not a valid assembly name: use letters, digits, `_` and `-` (it names \
                 the report folder)"
            ),
        ));
    }
    let asm = assembly::assembly(src, &raw, &mut warnings)?;
    let (mech, sweep) = match &raw.mechanism {
        Some(m) => {
            let mech = mechanism::mechanism(src, m, base_dir, &mut warnings, &mut read_files)?;
            let sweep = mechanism::sweep(src, raw.sweep.as_ref(), &mech)?;
            (Some(mech), Some(sweep))
        }
        None => {
            if let Some(s) = &raw.sweep {
                return Err(src.error(
                    &s.span(),
                    "sweep",
                    "a [sweep] needs a [mechanism] section to sweep",
                ));
            }
            (None, None)
        }
    };
    let coupling = match (&raw.mechanism, &asm, &mech) {
        (Some(rm), a, Some(m)) => match &rm.get_ref().inputs {
            Some(ri) => {
                let Some(a) = a else {
                    return Err(src.error(&ri.span(), "mechanism.inputs", "coupling needs a tolerance model: add [[part]], [[move]] and [[measure]] sections"));
                };
                Some(coupling(src, ri, a, m)?)
            }
            None => None,
        },
        _ => None,
    };
    let without_tooling = match raw.study.as_ref().map(|s| &s.get_ref().without_tooling) {
        Some(Some(p)) if p.get_ref().trim().is_empty() => {
            return Err(src.error(
                &p.span(),
                "study.without_tooling",
                "name the no-tooling variant file, e.g. \"fowler_flap_no_tooling.toml\"",
            ));
        }
        Some(Some(p)) => Some(base_dir.join(p.get_ref())),
        _ => None,
    };
    plausible::check(
        path,
        src,
        &raw,
        plausible::Built {
            asm: asm.as_ref(),
            mech: mech.as_ref(),
            coupling: coupling.as_ref(),
            without_tooling: without_tooling.as_deref(),
        },
        &mut warnings,
    )?;
    let allocation = asm
        .as_ref()
        .map(|a| allocate::spec(src, &raw, a, toml_text))
        .transpose()?;
    Ok(AssemblyFile {
        allocation,
        coupling,
        without_tooling,
        name,
        description: header.description.clone().unwrap_or_default(),
        fingerprint: fnv1a(&src.text),
        assembly: asm,
        mechanism: mech,
        sweep,
        read_files,
        warnings,
    })
}

/// The dimension of a measure's report unit (`1` or empty: a pure number), `None` when it is
/// none of the coupling's.
fn measure_dim(unit: &str) -> Option<Dim> {
    if unit.is_empty() || unit == "1" {
        return Some(Dim::NONE);
    }
    [Dim::LENGTH, Dim::ANGLE, Dim::FORCE, Dim::STIFFNESS]
        .into_iter()
        .find(|d| crate::units::unit_factor(unit, *d).is_ok())
}

/// Refuses a `[mechanism.inputs]` measure of another dimension than its input takes.
fn check_measure_dim(
    src: &Source,
    name: &toml::Spanned<String>,
    field: &str,
    unit: &str,
    need: Dim,
) -> Result<(), InputError> {
    if measure_dim(unit) == Some(need) {
        return Ok(());
    }
    let (what, example) = if need == Dim::ANGLE {
        (
            "an angle measure",
            "a misalignment in deg, rad, mrad or arcmin",
        )
    } else if need == Dim::LENGTH {
        (
            "a length measure",
            "an offset or clearance in mm, um, m or in",
        )
    } else if need == Dim::FORCE {
        (
            "a force measure",
            "a scalar variation with unit = \"kN\" and a measure in kN, the aerodynamic load",
        )
    } else {
        (
            "a pure-number measure",
            "a scalar variation with unit = \"1\": the factor on the panel stiffness (nominal \
             1.0) or a friction coefficient",
        )
    };
    let found = if unit.is_empty() || unit == "1" {
        "a pure number".to_string()
    } else {
        format!("in {unit}")
    };
    Err(src.error(
        &name.span(),
        field,
        format!(
            "measure `{}` is {found}; `{field}` needs {what} ({example})",
            name.get_ref()
        ),
    ))
}

fn coupling(
    src: &Source,
    raw: &toml::Spanned<raw::RawCoupling>,
    asm: &crate::assembly::Assembly,
    mech: &Mechanism,
) -> Result<crate::study::Coupling, InputError> {
    let r = raw.get_ref();
    let find = |n: &toml::Spanned<String>, field: &str| -> Result<usize, InputError> {
        asm.measures
            .iter()
            .position(|m| &m.name == n.get_ref())
            .ok_or_else(|| {
                let hint =
                    error::nearest(n.get_ref(), asm.measures.iter().map(|m| m.name.as_str()))
                        .map(|s| format!(" (did you mean `{s}`?)"))
                        .unwrap_or_default();
                src.error(
                    &n.span(),
                    field,
                    format!("unknown measure `{}`{hint}", n.get_ref()),
                )
            })
    };
    let rollers = mech.rollers();
    let track_of = mech.track_of();
    let tracks = mech.track_count();
    // A list of one entry per roller, or (where tracks hold several rollers) one per track: the
    // roller each entry is given to, per entry.
    let per_roller_or_track =
        |list: &toml::Spanned<Vec<toml::Spanned<String>>>, field: &str, what: &str| {
            let len = list.get_ref().len();
            if len == rollers {
                Ok((0..rollers).map(|i| vec![i]).collect::<Vec<Vec<usize>>>())
            } else if len == tracks {
                Ok((0..tracks)
                    .map(|t| (0..rollers).filter(|&i| track_of[i] == t).collect())
                    .collect())
            } else {
                let per_track = if tracks == rollers {
                    String::new()
                } else {
                    format!(" or one per track ({tracks}, the `tracks` list)")
                };
                Err(src.error(
                    &list.span(),
                    field,
                    format!(
                        "`{field}` names {len} {what}; the panel has {rollers} rollers (the \
                         `roller_normal` list): name one per roller, in that order{per_track}"
                    ),
                ))
            }
        };
    let four = |v: &Option<raw::SNames>,
                field: &str,
                dim: Dim|
     -> Result<Vec<Option<usize>>, InputError> {
        let mut out = vec![None; rollers];
        if let Some(list) = v {
            let targets = per_roller_or_track(list, field, "measures")?;
            for (e, n) in list.get_ref().iter().enumerate() {
                let k = find(n, field)?;
                check_measure_dim(src, n, field, &asm.measures[k].unit, dim)?;
                for &i in &targets[e] {
                    out[i] = Some(k);
                }
            }
        }
        Ok(out)
    };
    let (mut offset, mut clearance) = (
        four(&r.offset, "mechanism.inputs.offset", Dim::LENGTH)?,
        four(&r.clearance, "mechanism.inputs.clearance", Dim::LENGTH)?,
    );
    let mut fit = vec![None; rollers];
    if let Some(list) = &r.fit {
        let field = "mechanism.inputs.fit";
        if let Some(other) = r.offset.as_ref().or(r.clearance.as_ref()) {
            return Err(src.error(&other.span(), field, "`fit` gives each roller's offset and clearance from its [[pretension]]: give `fit`, or `offset` and `clearance`, not both"));
        }
        let targets = per_roller_or_track(list, field, "pretensions")?;
        for (e, n) in list.get_ref().iter().enumerate() {
            let Some(k) = asm.pretension.iter().position(|p| &p.name == n.get_ref()) else {
                let hint =
                    error::nearest(n.get_ref(), asm.pretension.iter().map(|p| p.name.as_str()))
                        .map(|s| format!(" (did you mean `{s}`?)"))
                        .unwrap_or_default();
                return Err(src.error(
                    &n.span(),
                    field,
                    format!("unknown [[pretension]] `{}`{hint}", n.get_ref()),
                ));
            };
            let i = targets[e][0];
            if let Some(j) = fit
                .iter()
                .position(|f| *f == Some(k))
                .filter(|&j| track_of[j] != track_of[i])
            {
                return Err(src.error(
                    &n.span(),
                    field,
                    format!("pretension `{}` is named for rollers {} and {}, which run in different tracks: a pretension is the fit of one track's rollers (rollers of one track may share it, see `tracks`)", n.get_ref(), j + 1, i + 1),
                ));
            }
            let p = &asm.pretension[k];
            for &i in &targets[e] {
                fit[i] = Some(k);
                offset[i] = Some(p.misfit_measure);
                clearance[i] = Some(p.clearance_measure);
            }
        }
    }
    let map = crate::study::CouplingMap {
        misalign: four(&r.misalign, "mechanism.inputs.misalign", Dim::ANGLE)?,
        offset,
        clearance,
        fit,
        stiffness_scale: r
            .stiffness_scale
            .as_ref()
            .map(|n| {
                let field = "mechanism.inputs.stiffness_scale";
                let k = find(n, field)?;
                check_measure_dim(src, n, field, &asm.measures[k].unit, Dim::NONE)?;
                Ok(k)
            })
            .transpose()?,
        flight: None,
        actuator_offset: Vec::new(),
        aero_load: None,
        friction: None,
    };
    if let Some(k) = map.stiffness_scale
        && asm.measures[k].nominal.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
    {
        return Err(src.error(&r.stiffness_scale.as_ref().unwrap().span(), "mechanism.inputs.stiffness_scale", "the stiffness scale measure must be positive at nominal (e.g. a scalar variation with nominal = 1.0)"));
    }
    if map
        .clearance
        .iter()
        .flatten()
        .any(|k| asm.measures[*k].nominal < 0.0)
        && matches!(mech.spec().contact, crate::mechanism::ContactLaw::Rigid)
    {
        return Err(src.error(&raw.span(), "mechanism.inputs.clearance", "a clearance measure is negative at nominal, which a rigid contact cannot take up; use contact model linear or hertz"));
    }
    let flight = match (&r.flight_misalign, &r.flight_roller) {
        (None, None) => None,
        (Some(n), roller) => {
            let k = find(n, "mechanism.inputs.flight_misalign")?;
            check_measure_dim(
                src,
                n,
                "mechanism.inputs.flight_misalign",
                &asm.measures[k].unit,
                Dim::ANGLE,
            )?;
            let roller = match roller {
                Some(v) if (1..=rollers as i64).contains(v.get_ref()) => {
                    (*v.get_ref() - 1) as usize
                }
                Some(v) => {
                    return Err(src.error(
                        &v.span(),
                        "mechanism.inputs.flight_roller",
                        format!("roller must be 1..{rollers} (the panel has {rollers} rollers)"),
                    ));
                }
                None => 0,
            };
            // The in-flight misalignment turns the roller's whole track.
            Some((mech.track_rollers(roller), k))
        }
        (None, Some(v)) => {
            return Err(src.error(
                &v.span(),
                "mechanism.inputs.flight_roller",
                "flight_roller needs flight_misalign",
            ));
        }
    };
    // A measure of the dimension `dim`, named in `field`.
    let of_dim = |n: &toml::Spanned<String>, field: &str, dim: Dim| -> Result<usize, InputError> {
        let k = find(n, field)?;
        check_measure_dim(src, n, field, &asm.measures[k].unit, dim)?;
        Ok(k)
    };
    let actuators = mech.actuators();
    let mut actuator_offset = Vec::new();
    if let Some(list) = &r.actuator_offset {
        let field = "mechanism.inputs.actuator_offset";
        if list.get_ref().len() != actuators {
            return Err(src.error(
                &list.span(),
                field,
                format!(
                    "`actuator_offset` names {} measures; the panel has {actuators} actuators \
                     (the `actuators` list): name one length measure per actuator, in that order",
                    list.get_ref().len()
                ),
            ));
        }
        for n in list.get_ref() {
            actuator_offset.push(Some(of_dim(n, field, Dim::LENGTH)?));
        }
    }
    let aero_load = match &r.aero_load {
        None => None,
        Some(n) => {
            let field = "mechanism.inputs.aero_load";
            if mech.spec().aero_load_n <= 0.0 {
                return Err(src.error(
                    &n.span(),
                    field,
                    "a sampled aerodynamic load scales the mechanism's `aero_load`, which is 0 \
                     here: give [mechanism] aero_load the nominal load",
                ));
            }
            Some(of_dim(n, field, Dim::FORCE)?)
        }
    };
    let friction = match &r.friction {
        None => None,
        Some(n) => {
            let field = "mechanism.inputs.friction";
            let k = of_dim(n, field, Dim::NONE)?;
            let nominal = asm.measures[k].nominal;
            if !(0.0..1.0).contains(&nominal) {
                return Err(src.error(
                    &n.span(),
                    field,
                    format!(
                        "the friction measure is {nominal} at nominal; a rolling friction \
                         coefficient is in [0, 1)"
                    ),
                ));
            }
            Some(k)
        }
    };
    let map = crate::study::CouplingMap {
        flight,
        actuator_offset,
        aero_load,
        friction,
        ..map
    };
    let names = mech.spec().stiffness.names();
    Ok(crate::study::Coupling {
        map,
        solver: mech.solver(),
        base: mech.nominal(),
        limits: *mech.actuator_limits(),
        clearance_shift_m: crate::mechanism::PerRoller::zeros(rollers),
        roller_dofs: names[rollers..2 * rollers].to_vec(),
        actuator_dofs: names[2 * rollers..2 * rollers + mech.actuators()].to_vec(),
        stiffness_factor: 1.0,
        aero_load_n: mech.spec().aero_load_n,
    })
}
