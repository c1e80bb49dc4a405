//! Reading assembly files: TOML parsed into raw serde structs (`raw`), then validated into
//! domain types (`mechanism`, ...). Every error names the file, line, column and field, and says
//! what would be valid. This is the only module that reads input files.

mod assembly;
pub mod error;
mod mechanism;
mod quantity;
mod raw;

use std::path::Path;

pub use error::{InputError, InputWarning, Location, Source};

use crate::mechanism::Mechanism;
use crate::mechanism::sweep::SweepSettings;

/// A loaded, validated assembly file.
#[derive(Debug, Clone)]
pub struct AssemblyFile {
    /// Assembly name (used for the report folder).
    pub name: String,
    /// Free-text description.
    pub description: String,
    /// SHA-256-free content fingerprint of the file text (FNV-1a 64, hex), for reports.
    pub fingerprint: String,
    /// The tolerance model (parts, moves, measures), if the file has parts.
    pub assembly: Option<crate::assembly::Assembly>,
    /// The mechanism section, if present.
    pub mechanism: Option<Mechanism>,
    /// Sweep settings (defaults filled in), present with a mechanism.
    pub sweep: Option<SweepSettings>,
    /// Suspicious but accepted inputs.
    pub warnings: Vec<InputWarning>,
}

fn fnv1a(text: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// Read and validate an assembly file.
pub fn load(path: &Path) -> Result<AssemblyFile, InputError> {
    let text = std::fs::read_to_string(path).map_err(|e| InputError {
        location: Location {
            file: path.to_path_buf(),
            line: 0,
            column: 0,
        },
        field: "(file)".to_string(),
        message: format!("cannot read the assembly file: {e}"),
    })?;
    parse(path, text)
}

/// Validate an assembly given as text; `path` names it in messages and anchors relative paths.
pub fn parse(path: &Path, text: String) -> Result<AssemblyFile, InputError> {
    let src = Source::new(path, text);
    let raw: raw::RawFile = toml::from_str(&src.text).map_err(|e| {
        let span = e.span().unwrap_or(0..0);
        src.error(&span, "(syntax)", e.message().trim().to_string())
    })?;
    let base_dir = path.parent().unwrap_or(Path::new("."));
    let mut warnings = Vec::new();
    let header = raw.assembly.get_ref();
    let name = header.name.get_ref().clone();
    if name.is_empty()
        || !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    {
        return Err(src.error(
            &header.name.span(),
            "assembly.name",
            format!(
                "`{name}` is not a valid assembly name: use letters, digits, `_` and `-` (it names \
                 the report folder)"
            ),
        ));
    }
    let asm = assembly::assembly(&src, &raw, &mut warnings)?;
    let (mech, sweep) = match &raw.mechanism {
        Some(m) => {
            let mech = mechanism::mechanism(&src, m, base_dir, &mut warnings)?;
            let sweep = mechanism::sweep(&src, raw.sweep.as_ref(), &mech)?;
            (Some(mech), Some(sweep))
        }
        None => {
            if let Some(s) = &raw.sweep {
                return Err(src.error(
                    &s.span(),
                    "sweep",
                    "a [sweep] needs a [mechanism] section to sweep",
                ));
            }
            (None, None)
        }
    };
    Ok(AssemblyFile {
        name,
        description: header.description.clone().unwrap_or_default(),
        fingerprint: fnv1a(&src.text),
        assembly: asm,
        mechanism: mech,
        sweep,
        warnings,
    })
}
