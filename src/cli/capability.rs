//! `flapstack capability`: process capability of measured values alone (a CSV column of
//! individual values, e.g. a CMM export).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Result, bail};
use clap::Args;
use flapstack::stats::Estimate;
use flapstack::stats::fit::{ValuesCapability, values_capability};

#[derive(Debug, Args)]
pub(crate) struct CapabilityArgs {
    /// CSV file of measured values with a header row (blank cells are no measurement).
    file: PathBuf,
    /// The column to read (default: the only column).
    #[arg(long)]
    column: Option<String>,
    /// Lower specification limit, in the values' unit.
    #[arg(long, allow_hyphen_values = true)]
    lsl: Option<f64>,
    /// Upper specification limit, in the values' unit.
    #[arg(long, allow_hyphen_values = true)]
    usl: Option<f64>,
    /// The values' unit, for the printout only (e.g. mm).
    #[arg(long, default_value = "")]
    unit: String,
    /// Two-sided confidence level of the intervals, in (0.5, 1).
    #[arg(long, default_value_t = 0.95)]
    confidence: f64,
    /// Print the result as JSON instead of a table.
    #[arg(long)]
    json: bool,
}

fn est(e: &Option<Estimate>) -> String {
    match e {
        Some(e) => format!("{:.3}  [{:.3}, {:.3}]", e.value, e.lower, e.upper),
        None => "n/a (needs both limits)".into(),
    }
}

fn table(c: &ValuesCapability, a: &CapabilityArgs, column: &str) -> String {
    let u = &a.unit;
    let mut o = String::new();
    let pct = (c.confidence * 100.0).round();
    outln!(o, "{}: column {column}, n = {}", a.file.display(), c.n);
    outln!(
        o,
        "mean {:.6} {u}, sigma overall {:.6} {u} (n - 1), sigma within {:.6} {u} (moving range / 1.128), min {:.6}, max {:.6}",
        c.mean,
        c.sigma_overall,
        c.sigma_within,
        c.min,
        c.max
    );
    let lim = |l: Option<f64>| {
        l.map(|v| format!("{v} {u}"))
            .unwrap_or_else(|| "none".into())
    };
    outln!(o, "limits: LSL {}, USL {}", lim(c.lsl), lim(c.usl));
    outln!(o, "index  value  [{pct} % interval]");
    outln!(o, "Cp     {}", est(&c.cp));
    outln!(o, "Cpk    {}", est(&c.cpk));
    outln!(o, "Pp     {}", est(&c.pp));
    outln!(o, "Ppk    {}", est(&c.ppk));
    if let Some(p) = &c.ppm_observed {
        outln!(
            o,
            "PPM out of limits: observed {:.0} [{:.0}, {:.0}] (Clopper-Pearson), normal fit {:.1}, best fit {:.1}",
            p.value,
            p.lower,
            p.upper,
            c.ppm_normal.unwrap_or(f64::NAN),
            c.ppm_best_fit.unwrap_or(f64::NAN)
        );
    }
    outln!(
        o,
        "normality (Anderson-Darling): A^2 = {:.3}, p = {:.3}{}",
        c.normality_a2,
        c.normality_p,
        if c.normality_p < 0.05 {
            " (not normal at 5 %: read the percentile indices)"
        } else {
            ""
        }
    );
    let fits: Vec<String> = c
        .fits
        .iter()
        .map(|(f, a2)| format!("{f} A^2 {a2:.3}"))
        .collect();
    outln!(o, "fits, best first: {}", fits.join(", "));
    outln!(
        o,
        "best fit 0.135 / 50 / 99.865 % points: {:.6} / {:.6} / {:.6} {u}",
        c.percentiles[0],
        c.percentiles[1],
        c.percentiles[2]
    );
    let opt = |x: Option<f64>| x.map(|v| format!("{v:.3}")).unwrap_or_else(|| "n/a".into());
    outln!(
        o,
        "percentile indices (ISO 22514-2, best fit): Cp {}, Cpk {}",
        opt(c.cp_percentile),
        opt(c.cpk_percentile)
    );
    o
}

pub(crate) fn run(a: CapabilityArgs) -> Result<ExitCode> {
    if !(a.confidence > 0.5 && a.confidence < 1.0) {
        bail!("--confidence must be in (0.5, 1), got {}", a.confidence);
    }
    if a.lsl.is_none() && a.usl.is_none() {
        bail!("give --lsl, --usl or both: capability is measured against specification limits");
    }
    for (what, v) in [("--lsl", a.lsl), ("--usl", a.usl)] {
        if let Some(v) = v
            && !v.is_finite()
        {
            bail!("{what} must be a finite number, got {v}");
        }
    }
    if let (Some(l), Some(u)) = (a.lsl, a.usl)
        && l >= u
    {
        bail!("--lsl ({l}) must be below --usl ({u})");
    }
    let (column, values) = flapstack::input::read_measured_csv(&a.file, a.column.as_deref())?;
    let c = values_capability(&values, a.lsl, a.usl, a.confidence)
        .map_err(|e| anyhow::anyhow!("{}: column {column}: {e}", a.file.display()))?;
    if a.json {
        super::common::emit(&(serde_json::to_string_pretty(&c)? + "\n"))?;
    } else {
        super::common::emit(&table(&c, &a, &column))?;
    }
    Ok(ExitCode::SUCCESS)
}
