//! What the commands share: loading a file (its notes on stderr), the study of a file (its
//! tolerances scaled), the provenance of its result, `--tolerance-scale`, the thread pool, the
//! report folder and its files, the terminal output, and the clock and memory of the timing.

use std::borrow::Cow;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow};

use super::args::{THREADS_PER_CORE, cores};
use flapstack::assembly::Assembly;
use flapstack::input::AssemblyFile;
use flapstack::study::assumptions::assumptions;
use flapstack::study::run::{Provenance, Study};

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

pub(crate) fn study_of(file: &AssemblyFile) -> Result<Study<'_>> {
    Ok(Study::new(assembly_of(file)?, file.coupling.as_ref())?)
}

pub(crate) fn assembly_of(file: &AssemblyFile) -> Result<&Assembly> {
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

pub(crate) fn provenance_scaled(file: &AssemblyFile, tolerance_scale: f64) -> Provenance<'_> {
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

/// The report folder of the assembly file `file` (its `[assembly] name` `name`) under `out`:
/// checked writable ([`check_out`]) and claimed for the file ([`claim_report_dir`]);
/// the folder and the file's path from it.
pub(crate) fn report_folder(
    out: &Option<PathBuf>,
    file: &Path,
    name: &str,
) -> Result<(PathBuf, PathBuf)> {
    let dir = report_dir(out, name);
    check_out(&dir)?;
    let source = claim_report_dir(&dir, file, name)?;
    Ok((dir, source))
}

/// The path of the assembly file at `file` from the report folder `dir` (what its
/// `summary.json`, `trade.json` and `allocation.json` record), after refusing a folder that
/// holds the results of another file: two
/// files with the same `[assembly] name` share a folder, and one would replace the other's
/// results. A folder with the results of the same file, or with none, is written as before.
fn claim_report_dir(dir: &Path, file: &Path, name: &str) -> Result<PathBuf> {
    let source = std::fs::canonicalize(file)
        .with_context(|| format!("resolving the path of {}", file.display()))?;
    let folder = canonical_folder(dir)?;
    for record in flapstack::report::summary::SOURCE_RECORDS {
        let Ok(text) = std::fs::read(dir.join(record)) else {
            continue;
        };
        let Some(theirs) = flapstack::report::summary::source_of(&text) else {
            continue;
        };
        let joined = folder.join(&theirs);
        let theirs = std::fs::canonicalize(&joined).unwrap_or_else(|_| normalized(&joined));
        if theirs != source {
            return Err(anyhow!(
                "the report folder {} holds the results of {}, not of {}: both files are \
                 named `{name}` ([assembly] name) and would replace each other's results; give \
                 --out another report root, or rename one of the two assemblies",
                dir.display(),
                theirs.display(),
                source.display()
            ));
        }
    }
    Ok(relative(&folder, &source))
}

/// The absolute path of the folder `dir` without symbolic links, where it is not yet too (its
/// parent exists: [`check_out`] made it).
fn canonical_folder(dir: &Path) -> Result<PathBuf> {
    let resolve = |p: &Path| {
        std::fs::canonicalize(p).with_context(|| format!("resolving the path of {}", p.display()))
    };
    if dir.exists() {
        return resolve(dir);
    }
    let parent = dir.parent().filter(|p| !p.as_os_str().is_empty());
    match (parent, dir.file_name()) {
        (Some(p), Some(n)) => Ok(resolve(p)?.join(n)),
        (None, Some(n)) => Ok(resolve(Path::new("."))?.join(n)),
        _ => resolve(dir),
    }
}

/// `to` from the folder `from` (both absolute): up to their common ancestor, then down.
fn relative(from: &Path, to: &Path) -> PathBuf {
    let (f, t): (Vec<_>, Vec<_>) = (from.components().collect(), to.components().collect());
    let common = f.iter().zip(&t).take_while(|(a, b)| a == b).count();
    let mut p: PathBuf = f[common..].iter().map(|_| "..").collect();
    p.extend(&t[common..]);
    p
}

/// `p` with its `.` and `..` components resolved in the text (for a file that no longer exists).
fn normalized(p: &Path) -> PathBuf {
    use std::path::Component;
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                out.pop();
            }
            c => out.push(c),
        }
    }
    out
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_paths_go_up_to_the_common_folder_and_down() {
        let r = |a: &str, b: &str| relative(Path::new(a), Path::new(b));
        assert_eq!(
            r("/w/reports/flap", "/w/assemblies/flap.toml"),
            Path::new("../../assemblies/flap.toml")
        );
        assert_eq!(r("/w/out", "/w/out/a.toml"), Path::new("a.toml"));
        assert_eq!(r("/tmp/o/x", "/w/a.toml"), Path::new("../../../w/a.toml"));
        assert_eq!(
            normalized(Path::new("/w/reports/flap/../../assemblies/./flap.toml")),
            Path::new("/w/assemblies/flap.toml")
        );
    }
}
