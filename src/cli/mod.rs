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

mod args;
mod check;
mod run;
mod schema;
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
    Merge(run::MergeArgs),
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
        Command::Merge(a) => run::merge(a),
        Command::Solve(a) => solve::run(a),
        Command::Sweep(a) => sweep::run(a),
        Command::Schema(a) => schema::schema(a),
        Command::Convert(a) => schema::convert(a),
        Command::Trade(a) => trade::run(a),
        Command::Submit(a) => submit::run(a),
    }
}

/// The worker pool of `--threads` (default: every core), with its size.
pub(crate) fn thread_pool(threads: Option<usize>) -> Result<(usize, rayon::ThreadPool)> {
    let threads = threads.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    if threads == 0 {
        return Err(anyhow::anyhow!("--threads must be at least 1"));
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("starting worker threads")?;
    Ok((threads, pool))
}

/// Load and validate an assembly file, printing its warnings on stderr.
pub(crate) fn load(path: &Path) -> Result<flapstack::input::AssemblyFile> {
    let file = flapstack::input::load(path).map_err(anyhow::Error::new)?;
    for w in &file.warnings {
        eprintln!("warning: {w}");
    }
    Ok(file)
}

/// The report folder of an assembly: `<out>/<assembly name>/`.
pub(crate) fn report_dir(out: &Option<PathBuf>, name: &str) -> PathBuf {
    out.clone()
        .unwrap_or_else(|| PathBuf::from("reports"))
        .join(name)
}

/// Write rendered files atomically, reporting the paths.
pub(crate) fn write_files(files: &[(PathBuf, Vec<u8>)]) -> Result<()> {
    flapstack::report::fs::write_all_atomic(files).context("writing the report")?;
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
