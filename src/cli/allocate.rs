//! `flapstack allocate`: the least-cost tolerance values within their `allocate` ranges that
//! meet every Cpk target and the jam target; prints the before/after table and writes
//! allocation.json, allocation.csv, allocation.svg, allocation.html and the allocated file.

use std::path::{Component, Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Result, anyhow};
use clap::Args;

use flapstack::allocate::{Settings, allocate};
use flapstack::study::rare::RareMethod;

#[derive(Debug, Args)]
#[command(
    after_long_help = "Example: the gap stack of the tutorial, allocated against Cpk 1.33:\n  \
flapstack allocate assemblies/tutorial/05_allocate.toml"
)]
pub(crate) struct AllocateArgs {
    /// Assembly file with `allocate = { min, max, cost }` on the tolerances that may change.
    pub(crate) file: PathBuf,
    /// Monte Carlo samples of every verification study (default: the file's [study] samples).
    #[arg(long, allow_negative_numbers = true, value_parser = super::args::samples_arg)]
    samples: Option<u64>,
    /// Random seed of every study (default: the file's).
    #[arg(long, allow_negative_numbers = true, value_parser = super::args::seed_arg)]
    seed: Option<u64>,
    /// Worker threads (default: all cores; at most 8 per core). Results do not depend on it.
    #[arg(long, allow_negative_numbers = true, value_parser = super::args::threads_arg)]
    threads: Option<usize>,
    /// Rare-event method for a jam probability far below 10 / samples: `is` (FORM +
    /// importance sampling) or `subset` (subset simulation).
    #[arg(long, value_parser = ["is", "subset"], default_value = "is")]
    method: String,
    /// Verification studies after the first allocation at most, each correcting the targets
    /// a study finds missed (default 6).
    #[arg(long, default_value_t = 6)]
    corrections: usize,
    /// Report folder root (default `flapstack-out`); files go to `<out>/<assembly name>/`.
    #[arg(long)]
    out: Option<PathBuf>,
}

/// `to` relative to the folder `from` (both absolute).
fn relative(from: &Path, to: &Path) -> PathBuf {
    let f: Vec<Component> = from.components().collect();
    let t: Vec<Component> = to.components().collect();
    let common = f.iter().zip(&t).take_while(|(a, b)| a == b).count();
    let mut p = PathBuf::new();
    for _ in common..f.len() {
        p.push("..");
    }
    for c in &t[common..] {
        p.push(c);
    }
    p
}

pub(crate) fn run(a: AllocateArgs) -> Result<ExitCode> {
    let file = super::common::load(&a.file)?;
    let asm = file.assembly.as_ref().ok_or_else(|| {
        anyhow!(
            "{}: the file has no parts or stacks, so nothing to allocate",
            a.file.display()
        )
    })?;
    let spec = file
        .allocation
        .as_ref()
        .ok_or_else(|| anyhow!("{}: nothing to allocate", a.file.display()))?;
    let settings = Settings {
        samples: a.samples.unwrap_or(asm.study.samples),
        seed: a.seed.unwrap_or(asm.study.seed),
        confidence: asm.study.confidence,
        jam_target: asm.study.jam_target,
        rare: if a.method == "subset" {
            RareMethod::SubsetSimulation
        } else {
            RareMethod::ImportanceSampling
        },
        max_corrections: a.corrections,
    };
    let (dir, source) = super::common::report_folder(&a.out, &a.file, &file.name)?;
    let (_, pool) = super::common::thread_pool(a.threads)?;
    let t0 = Instant::now();
    let result = pool
        .install(|| allocate(&file.name, asm, file.coupling.as_ref(), spec, &settings))
        .map_err(|e| anyhow!("{}: {e}", a.file.display()))?;
    let elapsed = t0.elapsed().as_secs_f64();
    // The allocated file: relative file names re-pointed from the report folder.
    let base = std::path::absolute(a.file.parent().unwrap_or(Path::new(".")))?;
    let out_abs = std::path::absolute(&dir)?;
    let repoint = |name: &str| -> String {
        let p = Path::new(name);
        if p.is_absolute() {
            return name.to_string();
        }
        relative(&out_abs, &base.join(p))
            .to_string_lossy()
            .into_owned()
    };
    let allocated = flapstack::report::allocate::allocated_file(spec, &result, &repoint);
    let allocated_name = format!("{}.allocated.toml", file.name);
    let files = vec![
        (
            dir.join("allocation.json"),
            flapstack::report::allocate::json(&result, &source),
        ),
        (
            dir.join("allocation.csv"),
            flapstack::report::allocate::csv(&result),
        ),
        (
            dir.join("allocation.svg"),
            flapstack::report::allocate::svg(&result).into_bytes(),
        ),
        (
            dir.join("allocation.html"),
            flapstack::report::allocate::html(&result).into_bytes(),
        ),
        (dir.join(&allocated_name), allocated.into_bytes()),
    ];
    super::common::emit(&flapstack::report::allocate::render_terminal(
        &result,
        elapsed,
        &allocated_name,
    ))?;
    super::common::write_files(&files)?;
    Ok(if result.infeasible || !result.all_met {
        ExitCode::from(2)
    } else {
        ExitCode::SUCCESS
    })
}
