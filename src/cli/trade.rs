//! `flapstack trade`: the coupled study over a grid of design parameters with common random
//! numbers; prints the table and where the jam target is met, writes trade.csv/json/svg.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result, anyhow};
use clap::Args;

use flapstack::study::rare::RareMethod;
use flapstack::study::result::Timing;
use flapstack::study::trade::shard::{TradePartial, TradeShardError};
use flapstack::study::trade::{AxisSpec, Trade, TradeObserver, TradePoint, TradeResult, Variant};

#[derive(Debug, Args)]
#[command(
    after_long_help = "Example: the smallest clearance in the paper's 0.10-0.27 mm band \
that keeps P(jam) below the file's jam_target:\n  flapstack trade assemblies/fowler_flap.toml \
--vary clearance=0.10mm..0.27mm:18"
)]
pub(crate) struct TradeArgs {
    /// Assembly file with a coupled mechanism ([mechanism.inputs]).
    pub(crate) file: PathBuf,
    /// A parameter and its grid: NAME=LO..HI[:STEPS] (STEPS values including LO and HI,
    /// default 5) or NAME=V1,V2,...; repeat for a cartesian grid.
    ///
    /// Parameters (values carry units, e.g. 0.10mm, 4kN):
    ///   clearance  nominal roller/track clearance (length): the clearance measure with every
    ///              tolerance at its mean. Each sampled clearance is shifted by (value - that
    ///              nominal), as if the slots were machined wider; rollers whose clearance is not
    ///              mapped to a measure take the value.
    ///   limit      actuator force limit per actuator (force).
    ///   stiffness  nominal panel stiffness scale (number): every sampled scale is multiplied by
    ///              value / nominal (a different modulus of elasticity).
    ///   tol:NAME   a tolerance or variation source, rescaled about its mean (same shape and
    ///              sigma level, so the same random draws). NAME is `part.feature.kind`
    ///              (e.g. tol:wing.sup1_face.profile), a variation's name (tol:flight_torsion)
    ///              or drill.part.feature for a drilling process. The value is the tolerance as
    ///              written (zone width for position/profile/flatness, +/- for size, the
    ///              variation's half-width), except orientation: the allowed tilt angle.
    ///   tooling    on,off: off runs the file's `[study] without_tooling` variant. The two files
    ///              share random numbers only if their input lists are the same (the output
    ///              says whether they are).
    ///   tolerance_scale  every tolerance and variation spread multiplied by the value (number
    ///              > 0, e.g. 1,0.5,0.1 or 0.1..1:4) about its mean; nominals, mean shifts and
    ///              mating floats stay: what remains at small values no tightening removes.
    ///   flight     on,off: off drops the mechanism's in-flight load case (flight_misalign),
    ///              leaving the assembled state alone.
    #[arg(
        long = "vary",
        value_name = "NAME=LO..HI[:STEPS]",
        required = true,
        verbatim_doc_comment
    )]
    vary: Vec<String>,
    /// Monte Carlo samples per grid point (default: the file's [study] samples; at most 10^12).
    #[arg(long, allow_negative_numbers = true, value_parser = super::args::samples_arg)]
    pub(crate) samples: Option<u64>,
    /// Random seed of every grid point (default: the file's).
    #[arg(long, allow_negative_numbers = true, value_parser = super::args::seed_arg)]
    seed: Option<u64>,
    /// Worker threads (default: all cores; at most 8 per core). Results do not depend on it.
    #[arg(long, allow_negative_numbers = true, value_parser = super::args::threads_arg)]
    threads: Option<usize>,
    /// Report folder root (default `flapstack-out`); files go to `<out>/<assembly name>/`.
    #[arg(long)]
    pub(crate) out: Option<PathBuf>,
    /// Run only task I of N of the trade (1-based, e.g. `2/4`; `auto` in a Slurm array job)
    /// and write `trade-partial-I-of-N.json` to merge later with `--merge`. The N tasks share
    /// the grid points, each point split into ceil(N / points) shards.
    #[arg(long, value_parser = super::shard::parse_shard_arg, value_name = "I/N|auto")]
    pub(crate) shard: Option<super::shard::ShardArg>,
    /// Merge the trade partials of every task (`trade-partial-I-of-N.json`) into trade.csv,
    /// trade.json and trade.svg: the same files as the one-process trade.
    #[arg(long, num_args = 1.., value_name = "PARTIAL", conflicts_with = "shard")]
    pub(crate) merge: Vec<PathBuf>,
    /// Also estimate P(jam) at every grid point with a rare-event method: `is` (FORM +
    /// importance sampling) or `subset` (subset simulation); the target crossings then use it.
    #[arg(long, value_parser = clap::builder::PossibleValuesParser::new(RareMethod::cli_choices()), default_value = "mc")]
    pub(crate) method: String,
}

/// The file name of task `index` (1-based) of `count`'s trade partial.
pub(crate) fn partial_name(index: u32, count: u32) -> String {
    format!("trade-partial-{index}-of-{count}.json")
}

/// One line per finished grid point on stderr, when it is a terminal.
struct Progress {
    on: bool,
}

impl TradeObserver for Progress {
    fn point_done(&self, index: usize, total: usize, p: &TradePoint) {
        if self.on {
            let prob = p
                .jam
                .probability
                .as_ref()
                .map(|e| format!("{:.3e}", e.value))
                .unwrap_or_else(|| "n/a".into());
            eprintln!(
                "[{}/{}] {}: P(jam) {prob}",
                index + 1,
                total,
                p.labels.join(", ")
            );
        }
    }
}

/// A validated trade of the arguments, with its file, samples and seed.
pub(crate) struct Setup<'a> {
    pub(crate) file: &'a flapstack::input::AssemblyFile,
    /// The no-tooling variant, when the trade varies tooling.
    pub(crate) other: Option<&'a flapstack::input::AssemblyFile>,
    pub(crate) trade: &'a Trade<'a>,
    pub(crate) samples: u64,
    pub(crate) seed: u64,
}

/// The fingerprint a trade's partials carry: [`AssemblyFile::study_fingerprint`] of the file,
/// followed by ` tooling=` and the no-tooling variant's when the trade reads it.
///
/// [`AssemblyFile::study_fingerprint`]: flapstack::input::AssemblyFile::study_fingerprint
fn trade_fingerprint(
    file: &flapstack::input::AssemblyFile,
    other: Option<&flapstack::input::AssemblyFile>,
) -> String {
    match other {
        Some(o) => format!(
            "{} tooling={}",
            file.study_fingerprint(),
            o.study_fingerprint()
        ),
        None => file.study_fingerprint(),
    }
}

/// Why a trade partial labelled `theirs` was not computed from the files of `s`, naming the
/// file that differs; `None` when it was.
fn trade_fingerprint_difference(s: &Setup, theirs: &str) -> Option<String> {
    let (with, without) = match theirs.split_once(" tooling=") {
        Some((a, b)) => (a, Some(b)),
        None => (theirs, None),
    };
    if let Some(why) = s.file.fingerprint_difference(with) {
        return Some(format!("{}: {why}", s.file.name));
    }
    match (s.other, without) {
        (Some(o), Some(b)) => o
            .fingerprint_difference(b)
            .map(|why| format!("the no-tooling variant {}: {why}", o.name)),
        (Some(o), None) => Some(format!(
            "it was computed without the no-tooling variant {}, which this trade reads",
            o.name
        )),
        (None, Some(_)) => {
            Some("it was computed with a no-tooling variant, which this trade does not read".into())
        }
        (None, None) => None,
    }
}

/// Load and validate the trade of `a` and call `f` with it.
pub(crate) fn with_trade<R>(a: &TradeArgs, f: impl FnOnce(Setup) -> Result<R>) -> Result<R> {
    let specs = a
        .vary
        .iter()
        .map(|v| AxisSpec::parse(v))
        .collect::<Result<Vec<_>, _>>()?;
    let file = super::common::load(&a.file)?;
    let asm = file.assembly.as_ref().ok_or_else(|| {
        anyhow!(
            "{}: the file has no parts and measures to study",
            a.file.display()
        )
    })?;
    let coupling = file.coupling.as_ref().ok_or_else(|| {
        anyhow!(
            "{}: the file couples no mechanism ([mechanism.inputs]), so it has no jam probability to trade",
            a.file.display()
        )
    })?;
    let samples = a.samples.unwrap_or(asm.study.samples);
    let seed = a.seed.unwrap_or(asm.study.seed);
    if samples == 0 {
        return Err(anyhow!("--samples must be at least 1"));
    }
    // The no-tooling variant is loaded only when tooling is varied.
    let wants_tooling = specs.iter().any(|s| s.name == "tooling");
    let other = match (&file.without_tooling, wants_tooling) {
        (Some(p), true) => Some(super::common::load(p).with_context(|| {
            format!(
                "loading the no-tooling variant named by {} ([study] without_tooling)",
                a.file.display()
            )
        })?),
        _ => None,
    };
    let without = match &other {
        Some(f) => Some(Variant {
            name: &f.name,
            fingerprint: &f.fingerprint,
            assembly: f.assembly.as_ref().ok_or_else(|| {
                anyhow!("{}: the no-tooling variant has no tolerance model", f.name)
            })?,
            coupling: f.coupling.as_ref().ok_or_else(|| {
                anyhow!("{}: the no-tooling variant couples no mechanism", f.name)
            })?,
        }),
        None => None,
    };
    // The trade's fingerprint covers every file it reads: the file and the files it reads,
    // and the no-tooling variant's when tooling is varied.
    let fingerprint = trade_fingerprint(&file, other.as_ref());
    let with = Variant {
        name: &file.name,
        fingerprint: &fingerprint,
        assembly: asm,
        coupling,
    };
    let rare = RareMethod::from_name(&a.method);
    if rare.is_some() && (a.shard.is_some() || !a.merge.is_empty()) {
        return Err(anyhow!(
            "--method {} runs a rare-event estimate per grid point in one process; it cannot \
             be split into --shard tasks or merged (drop --method, or run the trade whole)",
            a.method
        ));
    }
    let trade = Trade::new(with, without, &specs)?.with_rare(rare);
    f(Setup {
        file: &file,
        other: other.as_ref(),
        trade: &trade,
        samples,
        seed,
    })
}

pub(crate) fn run(a: TradeArgs) -> Result<ExitCode> {
    let shard = a.shard.map(|s| s.resolve()).transpose()?;
    with_trade(&a, |s| {
        // Every form writes into the file's report folder: claimed once, before any work.
        let (dir, source) = super::common::report_folder(&a.out, &a.file, &s.file.name)?;
        match shard {
            Some(task) => run_task(&a, s, task, &dir),
            None if !a.merge.is_empty() => merge(&a, s, (&dir, &source)),
            None => run_all(&a, s, (&dir, &source)),
        }
    })
}

/// One task of a split trade: its units, written as a trade partial.
fn run_task(
    a: &TradeArgs,
    s: Setup,
    task: flapstack::montecarlo::Shard,
    dir: &Path,
) -> Result<ExitCode> {
    let (_, pool) = super::common::thread_pool(a.threads)?;
    let t0 = Instant::now();
    let verbose = std::io::stderr().is_terminal();
    let partial = pool.install(|| {
        s.trade
            .run_task(s.samples, s.seed, task, &|point, shard, shards| {
                if verbose {
                    eprintln!("point {} shard {}/{} done", point + 1, shard + 1, shards);
                }
            })
    })?;
    let path = dir.join(partial_name(task.index + 1, task.count));
    let mut bytes = serde_json::to_vec(&partial)?;
    bytes.push(b'\n');
    super::common::write_files(&[(path, bytes)])?;
    eprintln!(
        "task {}/{}: {} units of {} points x {} shards in {:.2} s; merge every task with `flapstack trade {} --vary ... --merge <partials>`",
        task.index + 1,
        task.count,
        partial.units.len(),
        s.trade.len(),
        partial.point_shards,
        t0.elapsed().as_secs_f64(),
        a.file.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// The trade from the partials of every task.
fn merge(a: &TradeArgs, s: Setup, folder: (&Path, &Path)) -> Result<ExitCode> {
    let t0 = Instant::now();
    let mut parts: Vec<TradePartial> = Vec::new();
    for p in &a.merge {
        let text =
            std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
        let part: TradePartial = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a flapstack trade partial", p.display()))?;
        if part.assembly == s.file.name
            && let Some(why) = trade_fingerprint_difference(&s, &part.file_fingerprint)
        {
            return Err(anyhow!(
                "merging the trade of {}: {} was computed from other input files: {why}; rerun \
                 that task on the files as they stand",
                a.file.display(),
                p.display()
            ));
        }
        parts.push(part);
    }
    let confidence = s.trade_confidence();
    let mut result = s.trade.merge_tasks(&parts, confidence).map_err(|e| {
        let hint = match &e {
            TradeShardError::Missing { missing, tasks } => format!(
                " ({}); rerun them with `flapstack submit --shards {tasks} --only {} trade ...`",
                missing
                    .iter()
                    .map(|&i| partial_name(i, *tasks))
                    .collect::<Vec<_>>()
                    .join(", "),
                missing
                    .iter()
                    .map(|i| i.to_string())
                    .collect::<Vec<_>>()
                    .join(",")
            ),
            _ => String::new(),
        };
        anyhow!("merging the trade of {}: {e}{hint}", a.file.display())
    })?;
    for (what, given, got) in [
        ("--samples", a.samples, result.samples),
        ("--seed", a.seed, result.seed),
    ] {
        if given.is_some_and(|g| g != got) {
            return Err(anyhow!(
                "{what} {} differs from the partials' {got}; drop it or give {got}",
                given.unwrap_or_default()
            ));
        }
    }
    let elapsed = t0.elapsed().as_secs_f64();
    result.timing = Some(Timing {
        elapsed_s: elapsed,
        samples_per_s: 0.0,
        threads: 1,
        date: super::common::now_utc(),
        peak_rss_bytes: super::common::peak_rss_bytes(),
    });
    report(&result, folder)
}

impl Setup<'_> {
    fn trade_confidence(&self) -> f64 {
        self.file
            .assembly
            .as_ref()
            .map_or(0.95, |asm| asm.study.confidence)
    }
}

/// The whole trade in this process.
fn run_all(a: &TradeArgs, s: Setup, folder: (&Path, &Path)) -> Result<ExitCode> {
    let (samples, seed, trade) = (s.samples, s.seed, s.trade);
    let confidence = s.trade_confidence();
    let (threads, pool) = super::common::thread_pool(a.threads)?;
    let progress = Progress {
        on: std::io::stderr().is_terminal(),
    };
    let t0 = Instant::now();
    let mut result = pool.install(|| trade.run(samples, seed, confidence, &progress))?;
    let elapsed = t0.elapsed().as_secs_f64();
    result.timing = Some(Timing {
        elapsed_s: elapsed,
        samples_per_s: (samples as f64 * result.points.len() as f64) / elapsed.max(1e-9),
        threads,
        date: super::common::now_utc(),
        peak_rss_bytes: super::common::peak_rss_bytes(),
    });
    report(&result, folder)
}

/// Print the table and write trade.csv, trade.json (naming the assembly file at `source`) and
/// trade.svg into `dir`.
fn report(result: &TradeResult, (dir, source): (&Path, &Path)) -> Result<ExitCode> {
    super::common::emit(&flapstack::report::trade::render_terminal(result))?;
    let files = vec![
        (
            dir.join("trade.csv"),
            flapstack::report::trade::render_csv(result),
        ),
        (
            dir.join("trade.json"),
            flapstack::report::trade::render_json(result, source),
        ),
        (
            dir.join("trade.svg"),
            flapstack::report::trade::render_svg(result),
        ),
    ];
    super::common::write_files(&files)?;
    Ok(ExitCode::SUCCESS)
}
