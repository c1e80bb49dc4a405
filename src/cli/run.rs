//! `flapstack run` and `flapstack merge`: the study, its terminal summary and its reports.

use std::borrow::Cow;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result, anyhow};
use clap::Args;

use flapstack::assembly::Assembly;
use flapstack::input::AssemblyFile;
use flapstack::montecarlo::{Observer, Partial, Shard};
use flapstack::study::assumptions::assumptions;
use flapstack::study::rare::{
    EventSpec, RareEvent, RareMethod, RareSettings, cross_check_monte_carlo, estimate,
};
use flapstack::study::result::{StudyResult, Timing};
use flapstack::study::run::{Provenance, Study, finish, parse_partial_source, partial_source};

#[derive(Debug, Args)]
pub(crate) struct RunArgs {
    /// Assembly file.
    pub(crate) file: PathBuf,
    /// Monte Carlo samples (default: the file's [study] samples; at most 10^12).
    #[arg(long, allow_negative_numbers = true, value_parser = super::samples_arg)]
    pub(crate) samples: Option<u64>,
    /// Random seed (default: the file's).
    #[arg(long, allow_negative_numbers = true, value_parser = super::seed_arg)]
    seed: Option<u64>,
    /// Worker threads (default: all cores; at most 8 per core). Results do not depend on it.
    #[arg(long, allow_negative_numbers = true, value_parser = super::threads_arg)]
    threads: Option<usize>,
    /// Run only shard I of N (1-based, e.g. `2/3`) and write a partial result to merge later;
    /// `auto` takes I and N from the Slurm array job (SLURM_ARRAY_TASK_ID and the array's
    /// task count).
    #[arg(long, value_parser = super::submit::parse_shard_arg, value_name = "I/N|auto")]
    pub(crate) shard: Option<super::submit::ShardArg>,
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
    /// two; `NAME:above` or `NAME:below` for one side) or `max_actuator_force` (above the
    /// actuator limit, the jam).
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

/// `--tolerance-scale`: a finite number above zero.
pub(crate) fn tolerance_scale_arg(s: &str) -> Result<f64, String> {
    let k: f64 = s.trim().parse().map_err(|_| {
        format!("`{s}` is not a number; the tolerance scale K multiplies every tolerance spread (e.g. 0.5)")
    })?;
    if !(k > 0.0 && k.is_finite()) {
        return Err(format!(
            "{s}: the tolerance scale must be a finite number > 0 (1 keeps the file's tolerances, 0.5 halves every spread)"
        ));
    }
    Ok(k)
}

pub(crate) fn parse_shard(s: &str) -> Result<Shard, String> {
    let (i, n) = s
        .split_once('/')
        .ok_or_else(|| format!("`{s}`: write I/N, e.g. 2/3"))?;
    let i: u32 = i
        .trim()
        .parse()
        .map_err(|_| format!("`{i}` is not a shard number"))?;
    let n: u32 = n
        .trim()
        .parse()
        .map_err(|_| format!("`{n}` is not a shard count"))?;
    if n == 0 || i == 0 || i > n {
        return Err(format!("shard {i}/{n}: need 1 <= I <= N"));
    }
    Ok(Shard {
        index: i - 1,
        count: n,
    })
}

/// A run's progress on stderr: a bar on a terminal, plain lines elsewhere (a log file, where
/// a Slurm task writes), none with `--quiet`.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    lines: Option<Lines>,
}

/// Plain progress lines, one per `every` at most: elapsed time, samples done, rate.
struct Lines {
    start: Instant,
    every: std::time::Duration,
    /// Elapsed time of the next line.
    next: std::sync::Mutex<std::time::Duration>,
}

impl Observer for Progress {
    fn progress(&self, done: u64, total: u64) {
        if let Some(pb) = &self.bar {
            pb.set_length(total);
            pb.set_position(done);
        }
        if let Some(l) = &self.lines {
            let elapsed = l.start.elapsed();
            let mut next = l.next.lock().unwrap_or_else(|e| e.into_inner());
            if elapsed < *next || done == 0 {
                return;
            }
            *next = elapsed + l.every;
            eprintln!("{}", progress_line(elapsed.as_secs_f64(), done, total));
        }
    }
}

/// One plain progress line.
fn progress_line(elapsed_s: f64, done: u64, total: u64) -> String {
    let rate = if elapsed_s > 0.0 {
        done as f64 / elapsed_s
    } else {
        0.0
    };
    let left = if rate > 0.0 {
        format!(
            ", about {:.0} s left",
            total.saturating_sub(done) as f64 / rate
        )
    } else {
        String::new()
    };
    format!(
        "progress: {elapsed_s:.1} s elapsed, {done} of {total} samples ({:.1} %), {rate:.0} \
         samples/s{left}",
        100.0 * done as f64 / total.max(1) as f64
    )
}

/// Seconds between two plain progress lines: 10, or `FLAPSTACK_PROGRESS_EVERY_S` (a number of
/// seconds >= 0, for tests and for logs that want more or fewer lines).
fn progress_every() -> std::time::Duration {
    std::env::var("FLAPSTACK_PROGRESS_EVERY_S")
        .ok()
        .and_then(|v| v.trim().parse::<f64>().ok())
        .filter(|s| s.is_finite() && *s >= 0.0)
        .map_or(std::time::Duration::from_secs(10), |s| {
            std::time::Duration::from_secs_f64(s.min(1e9))
        })
}

fn progress(samples: u64, quiet: bool) -> Progress {
    if quiet {
        return Progress {
            bar: None,
            lines: None,
        };
    }
    if !std::io::stderr().is_terminal() {
        let every = progress_every();
        return Progress {
            bar: None,
            lines: Some(Lines {
                start: Instant::now(),
                every,
                next: std::sync::Mutex::new(every),
            }),
        };
    }
    if samples < 200_000 {
        return Progress {
            bar: None,
            lines: None,
        };
    }
    let pb = indicatif::ProgressBar::new(samples);
    pb.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} {bar:40} {pos}/{len} samples ({per_sec}, eta {eta})",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    Progress {
        bar: Some(pb),
        lines: None,
    }
}

pub(crate) fn study_of(file: &AssemblyFile) -> Result<Study<'_>> {
    Ok(Study::new(assembly_of(file)?, file.coupling.as_ref())?)
}

fn assembly_of(file: &AssemblyFile) -> Result<&Assembly> {
    file.assembly.as_ref().ok_or_else(|| anyhow!("{}: the file has no parts and measures to study; `flapstack sweep` or `solve` work on a mechanism alone", file.name))
}

/// The file's tolerance model with every spread multiplied by `k` (borrowed when k = 1).
pub(crate) fn scaled_assembly(file: &AssemblyFile, k: f64) -> Result<Cow<'_, Assembly>> {
    let asm = assembly_of(file)?;
    if k == 1.0 {
        return Ok(Cow::Borrowed(asm));
    }
    let mut scaled = asm.clone();
    scaled
        .scale_spreads(k)
        .with_context(|| format!("--tolerance-scale {k}"))?;
    Ok(Cow::Owned(scaled))
}

pub(crate) fn provenance(file: &AssemblyFile) -> Provenance<'_> {
    provenance_scaled(file, 1.0)
}

fn provenance_scaled(file: &AssemblyFile, tolerance_scale: f64) -> Provenance<'_> {
    Provenance {
        name: &file.name,
        description: &file.description,
        fingerprint: &file.fingerprint,
        warnings: file.warnings.clone(),
        assumptions: assumptions(file.mechanism.as_ref()),
        tolerance_scale,
    }
}

/// Peak resident set size of this process so far, bytes: `VmHWM` of `/proc/self/status`
/// (Linux; `None` elsewhere or when it cannot be read).
pub(crate) fn peak_rss_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line
        .trim_start_matches("VmHWM:")
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()?;
    Some(kb * 1024)
}

pub(crate) fn now_utc() -> String {
    // Seconds since the epoch as a civil UTC date (proleptic Gregorian), no dependency.
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let days = (secs / 86_400) as i64;
    let (h, mi, s) = ((secs % 86_400) / 3600, (secs % 3600) / 60, secs % 60);
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02}T{h:02}:{mi:02}:{s:02}Z")
}

/// The file name of shard `index` (1-based) of `count`'s partial result.
pub(crate) fn partial_name(index: u32, count: u32) -> String {
    format!("partial-{index}-of-{count}.json")
}

pub(crate) fn run(a: RunArgs) -> Result<ExitCode> {
    let shard = a.shard.map(|s| s.resolve()).transpose()?;
    let file = super::load(&a.file)?;
    let k = a.tolerance_scale;
    let scaled = scaled_assembly(&file, k)?;
    let study = Study::new(&scaled, file.coupling.as_ref())?;
    let asm = study.assembly;
    let samples = a.samples.unwrap_or(asm.study.samples);
    let seed = a.seed.unwrap_or(asm.study.seed);
    if samples == 0 {
        return Err(anyhow!("--samples must be at least 1"));
    }
    if samples > flapstack::montecarlo::MAX_SAMPLES {
        return Err(anyhow!(
            "--samples {samples}: at most 10^12 = {} samples in one run",
            flapstack::montecarlo::MAX_SAMPLES
        ));
    }
    let (threads, pool) = super::thread_pool(a.threads)?;
    let dir = super::report_dir(&a.out, &file.name);
    super::check_out(&dir)?;
    let obs = progress(samples, a.quiet);
    let width = study.outputs().len();
    let mut csv = match &a.samples_out {
        Some(p) => {
            let f = flapstack::report::fs::StreamFile::create(p)
                .with_context(|| format!("--samples-out {}: cannot be written", p.display()))?;
            let mut w = flapstack::report::csv::writer(f);
            let mut head = vec!["sample".to_string()];
            head.extend(
                study
                    .outputs()
                    .iter()
                    .zip(output_si_units(asm, file.coupling.as_ref()))
                    .map(|(o, u)| {
                        flapstack::report::csv::text(&format!("{} [{u}]", o.name)).into_owned()
                    }),
            );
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
        study.run(samples, seed, shard, sink, &obs)
    })?;
    let elapsed = t0.elapsed().as_secs_f64();
    if let Some(pb) = &obs.bar {
        pb.finish_and_clear();
    }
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
    if let Some(sh) = shard {
        let path = dir.join(partial_name(sh.index + 1, sh.count));
        let partial = partial.with_source(&partial_source(&file.study_fingerprint(), k));
        let mut bytes = serde_json::to_vec(&partial)?;
        bytes.push(b'\n');
        files.push((path, bytes));
        super::write_files(&files)?;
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
    let mut result = finish(
        &study,
        &partial,
        asm.study.confidence,
        provenance_scaled(&file, k),
        timing,
    )?;
    if let Some(method) = RareMethod::from_name(&a.method) {
        let event = rare_event_of(&study, a.event.as_deref())?;
        let settings = RareSettings {
            method,
            seed,
            confidence: asm.study.confidence,
        };
        let mut ev = estimate(&study, event, settings)?;
        monte_carlo_check(&result, &mut ev);
        result.set_rare_event(ev);
    }
    result.timing.peak_rss_bytes = peak_rss_bytes();
    report(&file, &result, &dir, files)
}

/// The rare event asked for: `NAME` (both limits the output has), `NAME:above` or
/// `NAME:below`; without a name the jam, or the first measure with a limit.
pub(crate) fn rare_event_of(study: &Study, name: Option<&str>) -> Result<EventSpec> {
    let outs = study.outputs();
    let (name, side) = match name {
        Some(n) => match n.rsplit_once(':') {
            Some((base, s @ ("above" | "below"))) => (base.to_string(), Some(s)),
            Some((_, s)) => {
                return Err(anyhow!(
                    "--event {n}: unknown side `{s}`; valid: NAME, NAME:above, NAME:below"
                ));
            }
            None => (n.to_string(), None),
        },
        None if let Some(c) = study.coupling => {
            let ev = c.jam_event(study.assembly.measures.len());
            (outs[ev.output].name.clone(), Some("above"))
        }
        None => (
            outs.iter()
                .find(|o| o.limits.usl().is_some() || o.limits.lsl().is_some())
                .map(|o| o.name.clone())
                .ok_or_else(|| anyhow!("no measure has a limit: give --event NAME"))?,
            None,
        ),
    };
    let k = outs.iter().position(|o| o.name == name).ok_or_else(|| {
        anyhow!(
            "--event: no output `{name}`; outputs: {}",
            outs.iter()
                .map(|o| o.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        )
    })?;
    let l = &outs[k].limits;
    let (lower, upper) = match side {
        None => (l.lsl(), l.usl()),
        Some("above") => (
            None,
            Some(l.usl().ok_or_else(|| {
                anyhow!("--event {name}:above: the output has no upper limit (USL)")
            })?),
        ),
        _ => (
            Some(l.lsl().ok_or_else(|| {
                anyhow!("--event {name}:below: the output has no lower limit (LSL)")
            })?),
            None,
        ),
    };
    if lower.is_none() && upper.is_none() {
        return Err(anyhow!(
            "--event {name}: the output has no specification limit to exceed"
        ));
    }
    Ok(EventSpec {
        output: k,
        lower,
        upper,
    })
}

/// Adds the study's own Monte Carlo count of the same event as a cross-check of `ev`.
fn monte_carlo_check(r: &StudyResult, ev: &mut RareEvent) {
    use flapstack::study::rare::EventSide;
    let summary = r
        .measures
        .iter()
        .find(|m| m.name == ev.output)
        .map(|m| &m.mc)
        .or_else(|| {
            r.mechanism
                .as_ref()
                .filter(|_| ev.output == "max_actuator_force")
                .map(|m| &m.max_force)
        });
    let Some(c) = summary.map(|s| &s.capability) else {
        return;
    };
    let ppm = match ev.side {
        EventSide::Above => &c.ppm_above_observed,
        EventSide::Below => &c.ppm_below_observed,
        EventSide::Outside => &c.ppm_total_observed,
    };
    if let Some(e) = ppm {
        let events = (e.value * 1e-6 * r.samples as f64).round() as u64;
        cross_check_monte_carlo(ev, events, r.samples, (e.lower * 1e-6, e.upper * 1e-6));
    }
}

pub(crate) fn merge(a: MergeArgs) -> Result<ExitCode> {
    let file = super::load(&a.file)?;
    assembly_of(&file)?;
    let dir = super::report_dir(&a.out, &file.name);
    super::check_out(&dir)?;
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
    report(&file, &result, &dir, Vec::new())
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

fn report(
    file: &AssemblyFile,
    r: &StudyResult,
    dir: &std::path::Path,
    mut files: Vec<(PathBuf, Vec<u8>)>,
) -> Result<ExitCode> {
    super::emit(&terminal(r))?;
    // The design-procedure chart of the mechanism, drawn in the report (paper Fig. 6).
    let sweep = match (&file.mechanism, &file.sweep) {
        (Some(m), Some(s)) => Some(flapstack::mechanism::sweep::run(m, s)),
        _ => None,
    };
    let html = flapstack::report::html::render(r, sweep.as_ref().map(|s| (s, file.name.as_str())));
    files.push((dir.join("report.html"), html));
    files.push((
        dir.join("summary.json"),
        flapstack::report::summary::render_json(r),
    ));
    files.push((
        dir.join("measures.csv"),
        flapstack::report::summary::render_measures_csv(r),
    ));
    super::write_files(&files)?;
    Ok(ExitCode::SUCCESS)
}

/// The SI unit of every study output, in output order: each measure's from its display unit,
/// then the coupled mechanism's outputs.
fn output_si_units(
    asm: &flapstack::assembly::Assembly,
    coupling: Option<&flapstack::study::Coupling>,
) -> Vec<String> {
    use flapstack::units::{Dim, unit_factor};
    let mut v: Vec<String> = asm
        .measures
        .iter()
        .map(|m| {
            [Dim::LENGTH, Dim::ANGLE, Dim::ANGLE_PER_LENGTH, Dim::FORCE]
                .into_iter()
                .find(|d| unit_factor(&m.unit, *d).is_ok())
                .map(|d| d.si_unit())
                .unwrap_or_else(|| "1".to_string())
        })
        .collect();
    if let Some(c) = coupling {
        v.extend(c.output_names().into_iter().map(|(_, u)| u.to_string()));
    }
    v
}

/// A fixed-point number without a negative zero (`-0.0000` prints as `0.0000`).
fn fixed(x: f64, prec: usize) -> String {
    let s = format!("{x:.prec$}");
    match s.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
        _ => s,
    }
}

/// A probability in three significant digits (`3.85e-4`), `0` for zero.
fn prob(p: f64) -> String {
    if p == 0.0 {
        "0".to_string()
    } else {
        format!("{p:.2e}")
    }
}

/// The verdict lines: the study's verdict, each part in its words (those of the report and
/// summary.json).
fn verdict(out: &mut String, r: &StudyResult) {
    let v = &r.verdict;
    outln!(out, "\nverdict:");
    if let Some(j) = &v.jam {
        outln!(out, "  jam probability   {}", j.words);
    }
    if let Some(f) = &v.force {
        outln!(out, "  actuator force    {}", f.words);
    }
    outln!(out, "  worst capability  {}", v.capability.words);
    for l in flapstack::report::summary::left_out_lines(r) {
        outln!(out, "  left out          {l}");
    }
    if let Some(p) = &v.pretension {
        outln!(out, "  pretension        {}", p.words);
    }
}

/// The terminal summary: the verdict first, then the capability table, pretension, the
/// mechanism and a rare-event estimate, each with its abbreviations defined.
fn terminal(r: &StudyResult) -> String {
    let mut out = String::new();
    let rss = r
        .timing
        .peak_rss_bytes
        .map(|b| format!(", peak RSS {:.1} MiB", b as f64 / 1_048_576.0))
        .unwrap_or_default();
    outln!(
        out,
        "{}: {} samples, seed {} ({:.2} s, {:.3e} samples/s on {} threads{rss})",
        r.assembly,
        r.samples,
        r.seed,
        r.timing.elapsed_s,
        r.timing.samples_per_s,
        r.timing.threads
    );
    if r.tolerance_scale != 1.0 {
        outln!(
            out,
            "tolerance scale {}: every tolerance spread x {0}; systematic values unchanged \
             (nominals, mean shifts, variation nominals, mating floats)",
            r.tolerance_scale
        );
    }
    verdict(&mut out, r);
    outln!(
        out,
        "\n{:<28} {:>6} {:>10} {:>10} {:>10} {:>13} {:>7} {:>7} {:>9} {:>9} {:>10} {:>10}",
        "measure",
        "unit",
        "nominal",
        "mean",
        "sigma",
        "LSL/USL",
        "Cp",
        "Cpk",
        "PPM obs",
        "PPM norm",
        "WC half",
        "RSS sigma"
    );
    for (i, m) in r.measures.iter().enumerate() {
        let c = &m.mc.capability;
        let f = m.unit_factor;
        // A roller's interference is rated one-sided against 0, as the study counts it.
        let interference = r.pretension.iter().any(|p| p.interference_measure == i);
        let lim = match (m.lsl, m.usl) {
            (None, None) if interference => format!("-/{}", fixed(0.0, 3)),
            (Some(l), Some(u)) => format!("{}/{}", fixed(l * f, 3), fixed(u * f, 3)),
            (Some(l), None) => format!("{}/-", fixed(l * f, 3)),
            (None, Some(u)) => format!("-/{}", fixed(u * f, 3)),
            _ => "-".to_string(),
        };
        let e = |x: &Option<flapstack::stats::Estimate>| {
            x.as_ref()
                .map(|e| format!("{:.2}", e.value))
                .unwrap_or_else(|| "-".into())
        };
        let ppm = |x: Option<f64>| {
            x.map(|v| {
                if v > 0.0 && v < 1.0 {
                    "<1".to_string()
                } else {
                    format!("{v:.0}")
                }
            })
            .unwrap_or_else(|| "-".into())
        };
        outln!(
            out,
            "{:<28} {:>6} {:>10} {:>10} {:>10} {:>13} {:>7} {:>7} {:>9} {:>9} {:>10} {:>10}",
            m.name,
            m.unit,
            fixed(m.nominal * f, 4),
            fixed(c.mean * f, 4),
            fixed(c.sigma_overall * f, 4),
            lim,
            e(&c.cp),
            e(&c.cpk),
            ppm(c.ppm_total_observed.as_ref().map(|e| e.value)),
            ppm(c.ppm_total_normal),
            fixed(m.worst_case_half * f, 4),
            fixed(m.rss_sigma * f, 4)
        );
    }
    if !r.measures.is_empty() {
        outln!(
            out,
            "  LSL/USL: lower/upper specification limit. Cp = (USL - LSL) / 6 sigma, Cpk = distance from the mean\n  \
             to the nearer limit / 3 sigma. PPM: parts per million outside the limits, obs counted, norm from a\n  \
             normal fit. WC half: worst-case half-width, RSS sigma: root-sum-square stack, both linearised from\n  \
             the high-low-median (HLM) runs of each source."
        );
        if !r.pretension.is_empty() {
            outln!(
                out,
                "  A roller's interference is rated one-sided against USL 0 (above it the roller is larger than\n  \
                 its gap)."
            );
        }
    }
    if !r.pretension.is_empty() {
        outln!(
            out,
            "\npretension (paper section 4: roller minimum diameter - diameter that always assembles; < 0 is a clearance):"
        );
        for p in &r.pretension {
            let (pi, lo, hi) = p.interference_probability;
            outln!(
                out,
                "  {:<10} min diameter {} mm, always assembles {} mm -> pretension {} mm (systematic {} mm); P(interference) {} [{}, {}]{}",
                p.name,
                fixed(p.roller_min_diameter_m * 1e3, 4),
                fixed(p.always_assembling_diameter_m * 1e3, 4),
                fixed(p.pretension_m * 1e3, 4),
                fixed(p.systematic_m * 1e3, 4),
                prob(pi),
                prob(lo),
                prob(hi),
                match p.solver_roller {
                    Some(k) => format!("; the force solver's fit of roller {k}"),
                    None => String::new(),
                }
            );
        }
        outln!(
            out,
            "  systematic: the interference with every input at its mean, what the pretension tends to as every spread goes to zero."
        );
    }
    if let Some(mech) = &r.mechanism {
        let c = &mech.max_force.capability;
        outln!(
            out,
            "\nmax actuator force over the stroke: mean {:.3} kN, sigma {:.3} kN, 99.865 % {:.3} kN, max {:.3} kN; limit {}",
            c.mean / 1e3,
            c.sigma_overall / 1e3,
            c.q99865 / 1e3,
            c.max / 1e3,
            mech.limits_words()
        );
        if let Some(u) = &mech.utilisation {
            let c = &u.capability;
            outln!(
                out,
                "actuator utilisation (largest force over its own limit): mean {:.4}, sigma {:.4}, 99.865 % {:.4}, max {:.4}; jammed above 1",
                c.mean,
                c.sigma_overall,
                c.q99865,
                c.max
            );
        }
        let j = &mech.jam;
        match &j.probability {
            Some(p) => outln!(
                out,
                "jam probability: {} ({} of {} samples), {} % interval [{}, {}]",
                prob(p.value),
                j.events,
                j.trials,
                fixed(r.confidence * 100.0, 0),
                prob(p.lower),
                prob(p.upper)
            ),
            None => outln!(out, "jam probability: not available ({} samples)", j.trials),
        }
        force_drivers(&mut out, mech);
        if let Some([a, b]) = j.bounds_with_unknown {
            outln!(
                out,
                "warning: {} samples have no force solution (a sampled stiffness scale at or \
                 below zero, or non-finite solver inputs) and are left out of the jam \
                 probability; counted as not jamming and as jamming they give [{}, {}]",
                j.unknown,
                prob(a),
                prob(b)
            );
        }
    }
    if let Some(ev) = &r.rare_event {
        rare_terminal(&mut out, r, ev);
    }
    out
}

/// Sources shown on the terminal's line of what drives the max actuator force.
const FORCE_DRIVERS_SHOWN: usize = 3;

/// The line of what drives the max actuator force (and so the jam): the largest variance
/// shares of its HLM stack through the solver, and the linearised stacks.
fn force_drivers(out: &mut String, mech: &flapstack::study::result::MechanismResult) {
    let f = &mech.force_contributions;
    if f.contributors.is_empty() {
        return;
    }
    let share = |v: f64| {
        if v >= 0.01 {
            format!("{:.1} %", v * 100.0)
        } else if v >= 1e-4 {
            format!("{:.2} %", v * 100.0)
        } else {
            "< 0.01 %".to_string()
        }
    };
    let top: Vec<String> = f
        .contributors
        .iter()
        .take(FORCE_DRIVERS_SHOWN)
        .map(|c| format!("{} {}", c.source, share(c.variance_share)))
        .collect();
    let more = f.contributors.len().saturating_sub(FORCE_DRIVERS_SHOWN);
    outln!(
        out,
        "what drives the max actuator force (share of its HLM variance): {}{}; WC half {:.3} kN, RSS sigma {:.3} kN",
        top.join(", "),
        if more > 0 {
            format!(" and {more} more")
        } else {
            String::new()
        },
        f.worst_case_half_n / 1e3,
        f.rss_sigma_n / 1e3
    );
}

/// The rare-event lines of the terminal summary: the estimate, its design points and checks,
/// the event's limits in the units of the rest of the output.
fn rare_terminal(out: &mut String, r: &StudyResult, ev: &RareEvent) {
    let x = &ev.result;
    let (unit, factor) = if ev.output == "max_actuator_force" {
        ("kN".to_string(), 1e-3)
    } else {
        r.measures
            .iter()
            .find(|m| m.name == ev.output)
            .map(|m| (m.unit.clone(), m.unit_factor))
            .unwrap_or_else(|| (String::new(), 1.0))
    };
    let q = |v: f64| {
        format!("{} {unit}", fixed(v * factor, 4))
            .trim_end()
            .to_string()
    };
    let event = match (ev.lower, ev.upper) {
        (Some(l), Some(u)) => format!("{} outside [{}, {}]", ev.output, q(l), q(u)),
        (None, Some(u)) => format!("{} > {}", ev.output, q(u)),
        (Some(l), None) => format!("{} < {}", ev.output, q(l)),
        (None, None) => ev.output.clone(),
    };
    let method = ev.method.label();
    outln!(
        out,
        "\nrare event {event}, by {method}: P = {}, CoV {}, {} % interval [{}, {}], {} model evaluations, status {}",
        prob(x.probability),
        x.cov
            .map(|c| format!("{} %", fixed(c * 100.0, 1)))
            .unwrap_or_else(|| "n/a".into()),
        fixed(x.confidence * 100.0, 0),
        prob(x.ci_low),
        prob(x.ci_high),
        x.evaluations,
        serde_json::to_value(x.status)
            .ok()
            .and_then(|v| v.as_str().map(|s| s.replace('_', " ")))
            .unwrap_or_default()
    );
    for (i, p) in ev.design_points.iter().enumerate() {
        let dir: Vec<String> = p
            .direction
            .iter()
            .take(4)
            .map(|d| format!("{} {:+.3}", d.input, d.alpha))
            .collect();
        outln!(
            out,
            "  design point {}: beta {:.3}, FORM P {}, share {}; direction {}",
            i + 1,
            p.beta,
            prob(p.form_probability),
            p.probability_share
                .map(|s| format!("{:.1} %", 100.0 * s))
                .unwrap_or_else(|| "n/a".into()),
            dir.join(", ")
        );
    }
    for c in &x.cross_checks {
        outln!(
            out,
            "  cross-check {}: {} [{}, {}] {}",
            c.method.replace('_', " "),
            prob(c.probability),
            prob(c.ci_low),
            prob(c.ci_high),
            if c.agrees { "agrees" } else { "DISAGREES" }
        );
    }
    outln!(
        out,
        "  CoV: coefficient of variation (standard error / estimate). beta: reliability index, the distance of a\n  \
         design point (the most likely failing input) from the origin in standard normal space; FORM P = Phi(-beta),\n  \
         the first-order reliability estimate; direction: the unit vector's largest components per input."
    );
    if x.cross_checks.iter().any(|c| !c.agrees) {
        outln!(
            out,
            "  WARNING: the estimates disagree beyond their intervals; the probability is not to be trusted (status not converged)"
        );
    }
}
