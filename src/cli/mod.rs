//! Argument parsing (clap) and dispatch to the subcommands.

/// `writeln!` into a `String` buffer (printing happens once, in `common::emit`).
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
mod slurm;
mod solve;
mod submit;
mod sweep;
mod trade;

use std::process::ExitCode;

use anyhow::Result;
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
