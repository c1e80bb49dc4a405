//! `flapstack run`: the study of a file (a shard of it with `--shard`), its terminal summary
//! and its reports.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result, anyhow};
use clap::Args;

use flapstack::input::AssemblyFile;
use flapstack::study::plan::{RunPlan, RunRequest};
use flapstack::study::rare::RareMethod;
use flapstack::study::result::{StudyResult, Timing};
use flapstack::study::run::{Study, partial_source};

use super::common::{
    now_utc, peak_rss_bytes, provenance_scaled, report_folder, scaled_assembly, tolerance_scale_arg,
};
use super::progress::progress;
use super::shard::{ShardArg, parse_shard_arg};

#[derive(Debug, Args)]
pub(crate) struct RunArgs {
    /// Assembly file.
    pub(crate) file: PathBuf,
    /// Monte Carlo samples (default: the file's [study] samples; at most 10^12).
    #[arg(long, allow_negative_numbers = true, value_parser = super::args::samples_arg)]
    pub(crate) samples: Option<u64>,
    /// Random seed (default: the file's).
    #[arg(long, allow_negative_numbers = true, value_parser = super::args::seed_arg)]
    seed: Option<u64>,
    /// Worker threads (default: all cores; at most 8 per core). Results do not depend on it.
    #[arg(long, allow_negative_numbers = true, value_parser = super::args::threads_arg)]
    threads: Option<usize>,
    /// Run only shard I of N (1-based, e.g. `2/3`) and write a partial result to merge later;
    /// `auto` takes I and N from the Slurm array job (SLURM_ARRAY_TASK_ID and the array's
    /// task count).
    #[arg(long, value_parser = parse_shard_arg, value_name = "I/N|auto")]
    pub(crate) shard: Option<ShardArg>,
    /// Also write every sample's outputs to this CSV file (streamed: disk grows with samples).
    #[arg(long)]
    pub(crate) samples_out: Option<PathBuf>,
    /// Report folder root (default `flapstack-out`); files go to `<out>/<assembly name>/`.
    #[arg(long)]
    pub(crate) out: Option<PathBuf>,
    /// Also estimate a rare event: `is` (FORM + importance sampling) or `subset` (subset
    /// simulation). The event is the jam, or `--event`.
    #[arg(long, value_parser = clap::builder::PossibleValuesParser::new(RareMethod::cli_choices()), default_value = "mc")]
    pub(crate) method: String,
    /// The event for `--method`: a measure name (outside its limits, both sides when it has
    /// two; `NAME:above` or `NAME:below` for one side); default the jam: `max_actuator_force`
    /// above the actuator limit, or `max_actuator_utilisation` above 1 when the actuators have
    /// limits of their own.
    #[arg(long)]
    event: Option<String>,
    /// Multiply every tolerance and variation spread by K about its mean (K > 0; default 1,
    /// the file's tolerances): systematic values (nominals, mean shifts, a variation's nominal)
    /// and mating floats stay, so a small K shows what no tightening removes.
    #[arg(
        long,
        value_name = "K",
        default_value = "1",
        allow_negative_numbers = true,
        value_parser = tolerance_scale_arg
    )]
    pub(crate) tolerance_scale: f64,
    /// Print no progress: neither the bar on a terminal nor, when stderr is not a terminal
    /// (a log file, a Slurm task), the plain progress line every 10 s.
    #[arg(long)]
    pub(crate) quiet: bool,
}

/// The file name of shard `index` (1-based) of `count`'s partial result.
pub(crate) fn partial_name(index: u32, count: u32) -> String {
    format!("partial-{index}-of-{count}.json")
}

pub(crate) fn run(a: RunArgs) -> Result<ExitCode> {
    let shard = a.shard.map(|s| s.resolve()).transpose()?;
    let file = super::common::load(&a.file)?;
    let k = a.tolerance_scale;
    let scaled = scaled_assembly(&file, k)?;
    let study = Study::new(&scaled, file.coupling.as_ref())?;
    // Every option is checked against the study before any sample is drawn.
    let plan = RunPlan::new(
        &study,
        RunRequest {
            samples: a.samples,
            seed: a.seed,
            shard,
            method: RareMethod::from_name(&a.method),
            event: a.event.as_deref(),
        },
    )?;
    let samples = plan.samples();
    let (threads, pool) = super::common::thread_pool(a.threads)?;
    let (dir, source) = report_folder(&a.out, &a.file, &file.name)?;
    let obs = progress(samples, a.quiet);
    let width = study.outputs().len();
    let mut csv = match &a.samples_out {
        Some(p) => {
            let f = flapstack::report::fs::StreamFile::create(p)
                .with_context(|| format!("--samples-out {}: cannot be written", p.display()))?;
            let mut w = flapstack::report::csv::writer(f);
            let head = flapstack::report::samples::samples_header(&study);
            w.write_record(&head)
                .with_context(|| format!("writing {}", p.display()))?;
            Some(w)
        }
        None => None,
    };
    let mut csv_error: Option<csv::Error> = None;
    let t0 = Instant::now();
    let partial = pool.install(|| {
        let mut write_rows = |first: u64, rows: &[f64]| {
            let Some(w) = csv.as_mut() else { return };
            if csv_error.is_some() {
                return;
            }
            let mut cells: Vec<String> = Vec::with_capacity(width + 1);
            for (k, row) in rows.chunks(width).enumerate() {
                cells.clear();
                cells.push((first + k as u64).to_string());
                cells.extend(row.iter().map(|v| v.to_string()));
                if let Err(e) = w.write_record(&cells) {
                    csv_error = Some(e);
                    return;
                }
            }
        };
        let sink: Option<flapstack::montecarlo::Sink> = if a.samples_out.is_some() {
            Some(&mut write_rows)
        } else {
            None
        };
        plan.run(&study, sink, &obs)
    })?;
    let elapsed = t0.elapsed().as_secs_f64();
    obs.finish();
    if let (Some(p), Some(w)) = (&a.samples_out, csv) {
        let written = || format!("writing {}", p.display());
        if let Some(e) = csv_error {
            return Err(anyhow::Error::new(e).context(written()));
        }
        w.into_inner()
            .map_err(|e| anyhow!("{}", e.error()))
            .and_then(|f| f.finish().map_err(anyhow::Error::new))
            .with_context(written)?;
        eprintln!("wrote {}", p.display());
    }
    let mut files = Vec::new();
    if let Some(sh) = plan.shard() {
        let path = dir.join(partial_name(sh.index + 1, sh.count));
        let partial = partial.with_source(&partial_source(&file.study_fingerprint(), k));
        let mut bytes = serde_json::to_vec(&partial)?;
        bytes.push(b'\n');
        files.push((path, bytes));
        super::common::write_files(&files)?;
        eprintln!(
            "shard {}/{}: {} samples in {:.2} s; merge all shards with `flapstack merge {}{} <partials>`",
            sh.index + 1,
            sh.count,
            partial.samples().end - partial.samples().start,
            elapsed,
            a.file.display(),
            if k == 1.0 {
                String::new()
            } else {
                format!(" --tolerance-scale {k}")
            }
        );
        return Ok(ExitCode::SUCCESS);
    }
    let timing = Timing {
        elapsed_s: elapsed,
        samples_per_s: samples as f64 / elapsed.max(1e-9),
        threads,
        date: now_utc(),
        peak_rss_bytes: None,
    };
    let mut result = plan.finish(&study, &partial, provenance_scaled(&file, k), timing)?;
    result.timing.peak_rss_bytes = peak_rss_bytes();
    report(&file, &result, &source, &dir, files)
}

/// Prints the terminal summary of `r` and writes its reports (report.html, summary.json naming
/// the assembly file at `source`, measures.csv) into `dir`, with `files` in the same set.
pub(crate) fn report(
    file: &AssemblyFile,
    r: &StudyResult,
    source: &Path,
    dir: &Path,
    mut files: Vec<(PathBuf, Vec<u8>)>,
) -> Result<ExitCode> {
    super::common::emit(&flapstack::report::terminal::render(r))?;
    // The design-procedure chart of the mechanism, drawn in the report (paper Fig. 6).
    let sweep = match (&file.mechanism, &file.sweep) {
        (Some(m), Some(s)) => Some(flapstack::mechanism::sweep::run(m, s)),
        _ => None,
    };
    let html = flapstack::report::html::render(r, sweep.as_ref().map(|s| (s, file.name.as_str())));
    files.push((dir.join("report.html"), html));
    files.push((
        dir.join("summary.json"),
        flapstack::report::summary::render_json_of(r, source),
    ));
    files.push((
        dir.join("measures.csv"),
        flapstack::report::summary::render_measures_csv(r),
    ));
    super::common::write_files(&files)?;
    Ok(ExitCode::SUCCESS)
}
