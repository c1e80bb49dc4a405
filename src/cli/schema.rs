//! `flapstack schema` (the JSON Schema of the assembly format) and `flapstack convert` (an
//! assembly file in the other format).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Result, anyhow};
use clap::Args;

#[derive(Debug, Args)]
pub(crate) struct SchemaArgs {}

#[derive(Debug, Args)]
pub(crate) struct ConvertArgs {
    /// Assembly file in TOML.
    file: PathBuf,
    /// Output format (printed on stdout).
    #[arg(long, value_parser = ["json"], default_value = "json")]
    to: String,
}

pub(crate) fn schema(_: SchemaArgs) -> Result<ExitCode> {
    let mut text = serde_json::to_string_pretty(&flapstack::input::schema())?;
    text.push('\n');
    super::common::emit(&text)?;
    Ok(ExitCode::SUCCESS)
}

pub(crate) fn convert(a: ConvertArgs) -> Result<ExitCode> {
    if flapstack::input::is_json(&a.file) {
        return Err(anyhow!(
            "{}: already JSON; `convert` reads a TOML assembly file",
            a.file.display()
        ));
    }
    let json = flapstack::input::to_json(&a.file)?;
    super::common::emit(&json)?;
    Ok(ExitCode::SUCCESS)
}
