//! Argument parsing (clap) and dispatch to the subcommands.

/// `writeln!` into a `String` buffer (printing happens once, in [`emit`]).
macro_rules! outln {
    ($o:expr) => {
        $o.push('\n')
    };
    ($o:expr, $($t:tt)*) => {{
        use std::fmt::Write as _;
        let _ = writeln!($o, $($t)*);
    }};
}

mod allocate;
mod args;
mod capability;
mod check;
mod common;
mod merge;
mod progress;
mod run;
mod schema;
mod shard;
mod solve;
mod submit;
mod sweep;
mod trade;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};

/// Monte Carlo tolerance stack-up and jam-risk engine for flap mechanisms.
#[derive(Debug, Parser)]
#[command(name = "flapstack", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Validate an assembly file and print a summary (parts, moves, tools, tolerances, measures).
    Check(check::CheckArgs),
    /// Run the tolerance study (Monte Carlo, coupled to the force solver when the file says
    /// so): capability table, pretension and jam probability; writes summary.json and
    /// measures.csv.
    Run(run::RunArgs),
    /// Merge partial results of `run --shard I/N` into the single-run result.
    Merge(merge::MergeArgs),
    /// Solve the panel forces for one track state: condensed forces, actuator force history
    /// along the stroke and the jam verdict.
    Solve(solve::SolveArgs),
    /// Design procedure (paper Fig. 6): max actuator force over misalignment x stiffness, with
    /// the exact feasibility boundary per actuator limit; writes sweep.svg and sweep.csv.
    Sweep(sweep::SweepArgs),
    /// Print the JSON Schema (draft 2020-12) of the assembly file format, for editors and
    /// validators.
    Schema(schema::SchemaArgs),
    /// Print a TOML assembly file as JSON (the same document; `.json` files are read like
    /// `.toml` files everywhere).
    Convert(schema::ConvertArgs),
    /// Trade study: the coupled study re-run over a grid of design parameters (clearance,
    /// actuator limit, panel stiffness, a tolerance, tooling on/off) with common random
    /// numbers; prints P(jam) per point and where it meets the jam target; writes trade.csv,
    /// trade.json and trade.svg.
    Trade(trade::TradeArgs),
    /// Capability of measured values alone (a CSV column of individual values): Cp, Cpk, Pp,
    /// Ppk with intervals, PPM, an Anderson-Darling normality test and the percentile indices
    /// of the best-fitting distribution.
    Capability(capability::CapabilityArgs),
    /// Tolerance allocation: the least-cost values within each `allocate` range that meet
    /// every Cpk target and the jam target, verified by a study; writes allocation.json,
    /// allocation.csv, allocation.svg, allocation.html and the allocated assembly file.
    Allocate(allocate::AllocateArgs),
    /// Submit a run or a trade to Slurm: an array job of N tasks (shards) and a merge job after
    /// them; writes the job scripts into the report folder, prints the job ids; `--wait` waits
    /// and fails when a task failed.
    Submit(submit::SubmitArgs),
}

/// Run the command line; the exit code is non-zero on any failure.
pub fn run() -> Result<ExitCode> {
    let cli = Cli::parse();
    match cli.command {
        Command::Check(a) => check::run(a),
        Command::Run(a) => run::run(a),
        Command::Merge(a) => merge::run(a),
        Command::Solve(a) => solve::run(a),
        Command::Sweep(a) => sweep::run(a),
        Command::Schema(a) => schema::schema(a),
        Command::Convert(a) => schema::convert(a),
        Command::Trade(a) => trade::run(a),
        Command::Allocate(a) => allocate::run(a),
        Command::Submit(a) => submit::run(a),
        Command::Capability(a) => capability::run(a),
    }
}

/// Worker threads allowed per core: more only add scheduling overhead.
const THREADS_PER_CORE: usize = 8;

fn cores() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

/// A whole number of `what`, with a message saying what is valid (clap's own would call a
/// negative value an unexpected argument).
fn whole(s: &str, what: &str, min: u64) -> Result<u64, String> {
    let t = s.trim();
    if t.starts_with('-') && t[1..].chars().all(|c| c.is_ascii_digit()) && t.len() > 1 {
        return Err(format!("{what} must be positive, got {t}"));
    }
    let v: u64 = t
        .parse()
        .map_err(|_| format!("`{t}` is not a whole number; {what} is a whole number >= {min}"))?;
    if v < min {
        return Err(format!("{what} must be at least {min}, got {v}"));
    }
    Ok(v)
}

/// `--samples`: 1 to [`MAX_SAMPLES`](flapstack::montecarlo::MAX_SAMPLES).
pub(crate) fn samples_arg(s: &str) -> Result<u64, String> {
    let v = whole(s, "the sample count", 1)?;
    let max = flapstack::montecarlo::MAX_SAMPLES;
    if v > max {
        return Err(format!(
            "{v} samples: at most 10^12 = {max} in one run (about 12 days at 10^6 samples/s)"
        ));
    }
    Ok(v)
}

/// `--seed`: any non-negative whole number below 2^64.
pub(crate) fn seed_arg(s: &str) -> Result<u64, String> {
    whole(s, "the seed", 0)
}

/// `--threads`: 1 to 8 per core.
pub(crate) fn threads_arg(s: &str) -> Result<usize, String> {
    let v = whole(s, "the thread count", 1)?;
    let max = (THREADS_PER_CORE * cores()) as u64;
    if v > max {
        return Err(format!(
            "{v} threads: at most {max} ({THREADS_PER_CORE} per core on this machine's {} \
             cores); results do not depend on the thread count",
            cores()
        ));
    }
    Ok(v as usize)
}

/// The worker pool of `--threads` (default: every core), with its size.
pub(crate) fn thread_pool(threads: Option<usize>) -> Result<(usize, rayon::ThreadPool)> {
    let threads = threads.unwrap_or_else(cores);
    if threads == 0 {
        return Err(anyhow::anyhow!("--threads must be at least 1"));
    }
    if threads > THREADS_PER_CORE * cores() {
        return Err(anyhow::anyhow!(
            "--threads {threads}: at most {} ({THREADS_PER_CORE} per core)",
            THREADS_PER_CORE * cores()
        ));
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("starting worker threads")?;
    Ok((threads, pool))
}

/// Load and validate an assembly file, printing on stderr its warnings (what to act on) and,
/// when it has notes (facts about the input), one line saying how many and where to read them.
pub(crate) fn load(path: &Path) -> Result<flapstack::input::AssemblyFile> {
    let file = load_quiet(path)?;
    for w in file.warnings_to_act_on() {
        eprintln!("warning: {w}");
    }
    if let Some(line) = notes_line(&file, path) {
        eprintln!("{line}");
    }
    Ok(file)
}

/// Load and validate an assembly file without printing anything.
pub(crate) fn load_quiet(path: &Path) -> Result<flapstack::input::AssemblyFile> {
    flapstack::input::load(path).map_err(anyhow::Error::new)
}

/// The line ``N notes about the input: see `flapstack check FILE` `` when the file has notes.
fn notes_line(file: &flapstack::input::AssemblyFile, path: &Path) -> Option<String> {
    match file.notes().count() {
        0 => None,
        n => Some(format!(
            "{n} {} about the input: see `flapstack check {}`",
            if n == 1 { "note" } else { "notes" },
            path.display()
        )),
    }
}

/// The default report folder root: in the working directory, apart from the repository's
/// shipped example reports (`reports/`, which `reports/regenerate.sh` writes with `--out`).
pub(crate) const DEFAULT_OUT: &str = "flapstack-out";

/// The report folder of an assembly: `<out>/<assembly name>/`.
pub(crate) fn report_dir(out: &Option<PathBuf>, name: &str) -> PathBuf {
    out.clone()
        .unwrap_or_else(|| PathBuf::from(DEFAULT_OUT))
        .join(name)
}

/// Checks before the work that the report folder can be written (naming it when not).
pub(crate) fn check_out(dir: &Path) -> Result<()> {
    flapstack::report::fs::check_output_dir(dir).map_err(anyhow::Error::new)
}

/// Write rendered files, each folder's as one set, reporting the paths.
pub(crate) fn write_files(files: &[(PathBuf, Vec<u8>)]) -> Result<()> {
    flapstack::report::fs::write_sets(files, &|lock| {
        eprintln!(
            "another flapstack command is writing this report folder; waiting for its lock {}",
            lock.display()
        )
    })
    .context("writing the report")?;
    for (p, _) in files {
        eprintln!("wrote {}", p.display());
    }
    Ok(())
}

/// Print a buffer on stdout; a closed pipe (`flapstack ... | head`) is not an error.
pub(crate) fn emit(text: &str) -> Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => r.context("writing to stdout"),
    }
}
