//! `flapstack sweep`: the design procedure of the paper's Fig. 6.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Result, anyhow};
use clap::Args;

use super::args;
use flapstack::mechanism::sweep::{self, BoundaryStatus};

#[derive(Debug, Args)]
pub(crate) struct SweepArgs {
    /// Assembly file with a [mechanism] section.
    file: PathBuf,
    /// Largest track misalignment of the grid, e.g. `6deg`.
    #[arg(long, value_parser = args::angle)]
    misalign_max: Option<f64>,
    /// Panel stiffness scale range, e.g. `0.25..2`.
    #[arg(long, value_parser = args::range)]
    stiffness_range: Option<(f64, f64)>,
    /// Grid points per axis (paper: 11).
    #[arg(long)]
    grid: Option<usize>,
    /// Actuator force limit, e.g. `3kN` (repeatable; default: the file's).
    #[arg(long, value_parser = args::force)]
    limit: Vec<f64>,
    /// Roller whose track is misaligned: its number (1-based, in the order of
    /// `roller_normal`) or one of its DOF names.
    #[arg(long)]
    roller: Option<String>,
    /// Report folder root (default `flapstack-out`); files go to `<out>/<assembly name>/`.
    #[arg(long)]
    out: Option<PathBuf>,
}

pub(crate) fn run(a: SweepArgs) -> Result<ExitCode> {
    let file = super::common::load(&a.file)?;
    let mech = file.mechanism.as_ref().ok_or_else(|| {
        anyhow!(
            "{}: the file has no [mechanism] section to sweep",
            a.file.display()
        )
    })?;
    let mut s = file
        .sweep
        .clone()
        .unwrap_or_else(|| sweep::SweepSettings::defaults(mech));
    if let Some(v) = a.misalign_max {
        s.misalign_max_rad = v;
    }
    if let Some(v) = a.stiffness_range {
        s.stiffness_range = v;
    }
    if let Some(v) = a.grid {
        s.grid = v;
    }
    if !a.limit.is_empty() {
        s.limits_n = a.limit.clone();
    }
    if let Some(r) = &a.roller {
        s.roller = super::args::resolve_roller(mech, r).map_err(|e| anyhow!("--roller: {e}"))?;
    }
    s.validate(mech.rollers())
        .map_err(|m| anyhow!("sweep settings: {m}"))?;
    let result = sweep::run(mech, &s);
    let mut out = String::new();
    outln!(
        out,
        "{}: max actuator force over the stroke, misalignment at roller {} x stiffness scale ({} x {} grid)",
        file.name,
        s.roller + 1,
        s.grid,
        s.grid
    );
    for b in &result.boundaries {
        outln!(
            out,
            "\nlimit {:.3} kN: allowable misalignment (solved)",
            b.limit_n / 1e3
        );
        outln!(out, "  stiffness scale   max misalignment [deg]");
        for p in b.solved.iter().step_by(4) {
            let note = match p.status {
                BoundaryStatus::Solved => String::new(),
                BoundaryStatus::JamsWhenAligned => "  (jams even when aligned)".into(),
                BoundaryStatus::BeyondRange => "  (limit not reached in range)".into(),
            };
            outln!(
                out,
                "  {:>15.3}   {:>22.4}{note}",
                p.stiffness_scale,
                p.max_misalign_rad.to_degrees()
            );
        }
    }
    super::common::emit(&out)?;
    let (dir, _) = super::common::report_folder(&a.out, &a.file, &file.name)?;
    let files = vec![
        (
            dir.join("sweep.csv"),
            flapstack::report::sweep::render_csv(&result),
        ),
        (
            dir.join("sweep.svg"),
            flapstack::report::sweep::render_svg(
                &result,
                &file.name,
                Some(mech.actuator_limit_n()),
            ),
        ),
    ];
    super::common::write_files(&files)?;
    Ok(ExitCode::SUCCESS)
}
