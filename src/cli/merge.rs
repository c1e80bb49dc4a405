//! `flapstack merge`: the partial results of `run --shard I/N` merged into the one-run
//! result, each partial checked to come from the same input, version and tolerance scale.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result, anyhow};
use clap::Args;

use flapstack::input::AssemblyFile;
use flapstack::montecarlo::Partial;
use flapstack::study::result::Timing;
use flapstack::study::run::{Study, finish, parse_partial_source};

use super::common::{
    assembly_of, now_utc, peak_rss_bytes, provenance_scaled, report_folder, scaled_assembly,
    tolerance_scale_arg,
};

#[derive(Debug, Args)]
pub(crate) struct MergeArgs {
    /// The assembly file the shards were run on.
    file: PathBuf,
    /// Partial results (`partial-I-of-N.json`) to merge.
    #[arg(required = true)]
    partials: Vec<PathBuf>,
    /// Report folder root (default `flapstack-out`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// The tolerance scale the shards were run with (`run --tolerance-scale K`); default:
    /// the partials' own, which must all agree.
    #[arg(
        long,
        value_name = "K",
        allow_negative_numbers = true,
        value_parser = tolerance_scale_arg
    )]
    tolerance_scale: Option<f64>,
}

pub(crate) fn run(a: MergeArgs) -> Result<ExitCode> {
    let file = super::common::load(&a.file)?;
    assembly_of(&file)?;
    let (dir, source) = report_folder(&a.out, &a.file, &file.name)?;
    let mut parts: Vec<Partial> = Vec::new();
    let mut names = Vec::new();
    for p in &a.partials {
        let name = p.display().to_string();
        let text = std::fs::read_to_string(p).with_context(|| format!("reading {name}"))?;
        let part: Partial = serde_json::from_str(&text)
            .with_context(|| format!("{name}: not a flapstack partial result of this version"))?;
        check_source_of(&part, &name, &file, &a.file)?;
        parts.push(part);
        names.push(name);
    }
    let k = merge_scale(&parts, &names, a.tolerance_scale)?;
    let scaled = scaled_assembly(&file, k)?;
    let study = Study::new(&scaled, file.coupling.as_ref())?;
    for (part, name) in parts.iter().zip(&names) {
        check_outputs_of(part, name, &study, &a.file)?;
    }
    let t0 = Instant::now();
    let merged = flapstack::montecarlo::merge_named(&parts, &names)?;
    let timing = Timing {
        elapsed_s: t0.elapsed().as_secs_f64(),
        samples_per_s: 0.0,
        threads: 1,
        date: now_utc(),
        peak_rss_bytes: None,
    };
    let mut result = finish(
        &study,
        &merged,
        study.assembly.study.confidence,
        provenance_scaled(&file, k),
        timing,
    )?;
    result.timing.peak_rss_bytes = peak_rss_bytes();
    super::run::report(&file, &result, &source, &dir, Vec::new())
}

/// Refuses a partial that was not computed from `file` by this version of the tool, naming it.
fn check_source_of(
    part: &Partial,
    name: &str,
    file: &AssemblyFile,
    path: &std::path::Path,
) -> Result<()> {
    let version = env!("CARGO_PKG_VERSION");
    if part.version() != version {
        return Err(anyhow!(
            "{name} was written by flapstack {}, this is {version}; rerun that shard with this \
             version",
            part.version()
        ));
    }
    let (fingerprint, k) = parse_partial_source(part.source());
    if let Some(why) = file.fingerprint_difference(fingerprint) {
        return Err(anyhow!(
            "{name} was computed from another version of the input of {}: {why}; rerun that \
             shard on the files as they stand",
            path.display(),
        ));
    }
    if k.is_none() {
        return Err(anyhow!(
            "{name}: its tolerance scale ({:?}) is not a number; rerun that shard",
            part.source()
        ));
    }
    Ok(())
}

/// The tolerance scale of the shards: every partial's must be the same, and `given`
/// (`merge --tolerance-scale`) when there is one; a disagreement names the partials.
fn merge_scale(parts: &[Partial], names: &[String], given: Option<f64>) -> Result<f64> {
    let scale = |p: &Partial| parse_partial_source(p.source()).1.unwrap_or(f64::NAN);
    let (Some(first), Some(first_name)) = (parts.first(), names.first()) else {
        return Ok(given.unwrap_or(1.0));
    };
    let k0 = scale(first);
    if let Some(k) = given
        && k != k0
    {
        return Err(anyhow!(
            "{first_name} was run with --tolerance-scale {k0}, not the --tolerance-scale {k} given \
             to merge; give {k0} (or leave --tolerance-scale out: merge takes the partials' own)"
        ));
    }
    for (p, name) in parts.iter().zip(names).skip(1) {
        let k = scale(p);
        if k != k0 {
            return Err(anyhow!(
                "{name} was run with --tolerance-scale {k}, {first_name} with --tolerance-scale \
                 {k0}: the shards of one run share one tolerance scale; rerun {name} with \
                 --tolerance-scale {k0} (or merge only the shards of one scale)"
            ));
        }
    }
    Ok(k0)
}

/// Refuses a partial whose outputs are not the study's, naming it.
fn check_outputs_of(
    part: &Partial,
    name: &str,
    study: &Study,
    path: &std::path::Path,
) -> Result<()> {
    if part.outputs().len() != study.outputs().len()
        || part
            .outputs()
            .iter()
            .zip(study.outputs())
            .any(|(a, b)| a.name != b.name)
    {
        return Err(anyhow!(
            "{name} was not produced from {} (its outputs differ)",
            path.display()
        ));
    }
    Ok(())
}
