//! `flapstack submit`: a run or a trade as a Slurm array job of N tasks and a merge job that
//! runs after every task succeeded (`--dependency=afterok`). The two job scripts are written
//! into the report folder (`<out>/<name>/slurm/`), readable so a user can adapt and resubmit
//! them; `--wait` follows the jobs with `scontrol` and fails when a task or the merge failed or
//! the merge wrote nothing. Also `--shard auto`: the shard of a process inside an array job.

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};
use std::time::{Duration, SystemTime};

use anyhow::{Context, Result, anyhow};
use clap::{Args, Parser};

use super::slurm::{sbatch, sh, wait};
use flapstack::montecarlo::DEFAULT_BATCH_SIZE;
use flapstack::study::run::GROUP_BATCHES;
use flapstack::study::trade::shard::Split;

#[derive(Debug, Args)]
#[command(
    after_long_help = "Examples:\n  flapstack submit --shards 4 --wait run \
assemblies/fowler_flap.toml\n  flapstack submit --shards 18 --sbatch-arg=--time=1:00:00 trade \
assemblies/fowler_flap.toml --vary clearance=0.10mm..0.27mm:18\n  flapstack submit --shards 4 \
--only 3 run assemblies/fowler_flap.toml   # rerun task 3, merge again"
)]
pub(crate) struct SubmitArgs {
    /// Array tasks: shards of the run (whole groups of 65536 samples), or tasks of the trade
    /// (its grid points, each split into ceil(N / points) shards).
    #[arg(long, value_name = "N")]
    shards: u32,
    /// Wait until the merge job ends; exit non-zero when a task or the merge failed.
    #[arg(long)]
    wait: bool,
    /// An sbatch option for both jobs (partition, account, time, memory), written into the job
    /// scripts as an `#SBATCH` line; repeat for more, e.g. --sbatch-arg=--partition=short.
    #[arg(long = "sbatch-arg", value_name = "ARG", allow_hyphen_values = true)]
    sbatch_args: Vec<String>,
    /// A job script whose `#SBATCH` lines join both scripts' headers and whose other lines
    /// (module loads, environment) run before flapstack.
    #[arg(long, value_name = "FILE")]
    template: Option<PathBuf>,
    /// Submit only these tasks (1-based, e.g. 3,7), and the merge after them; the other tasks'
    /// partial files must be in the report folder.
    #[arg(long, value_delimiter = ',', value_name = "I,J,...")]
    only: Vec<u32>,
    /// The command: `run FILE [run options]` or `trade FILE --vary ... [trade options]`.
    #[arg(
        required = true,
        trailing_var_arg = true,
        allow_hyphen_values = true,
        value_name = "COMMAND"
    )]
    command: Vec<String>,
}

/// What the array tasks run, with what the script and the merge need.
struct Plan {
    /// `run` or `trade`.
    kind: &'static str,
    /// Assembly name.
    name: String,
    /// The report folder.
    dir: PathBuf,
    /// The merge's arguments after the program.
    merge: Vec<String>,
    /// The partial file of task i (1-based).
    partial: fn(u32, u32) -> String,
    /// The file the merge writes.
    result: &'static str,
}

pub(crate) fn run(a: SubmitArgs) -> Result<ExitCode> {
    let n = a.shards;
    if n == 0 {
        return Err(anyhow!("--shards must be at least 1"));
    }
    let plan = plan(&a)?;
    let mut only = a.only.clone();
    only.sort_unstable();
    only.dedup();
    if let Some(bad) = only.iter().find(|&&i| i == 0 || i > n) {
        return Err(anyhow!("--only {bad}: tasks are 1..{n} (--shards {n})"));
    }
    for i in (1..=n).filter(|i| !only.is_empty() && !only.contains(i)) {
        let p = plan.dir.join((plan.partial)(i, n));
        if !p.is_file() {
            return Err(anyhow!(
                "--only: task {i} is not rerun but its partial {} does not exist; add {i} to --only",
                p.display()
            ));
        }
    }
    let array = if only.is_empty() {
        format!("1-{n}")
    } else {
        only.iter()
            .map(|i| i.to_string())
            .collect::<Vec<_>>()
            .join(",")
    };

    let cwd = std::env::current_dir().context("reading the current folder")?;
    let exe = std::env::current_exe().context("finding the flapstack executable")?;
    let slurm_dir = cwd.join(&plan.dir).join("slurm");
    let (tpl_head, tpl_body) = match &a.template {
        Some(t) => template(t)?,
        None => (Vec::new(), Vec::new()),
    };
    let mut head: Vec<String> = Vec::new();
    for arg in &a.sbatch_args {
        if !arg.starts_with('-') || arg.contains('\n') {
            return Err(anyhow!(
                "--sbatch-arg `{arg}`: give one sbatch option, e.g. --sbatch-arg=--partition=short"
            ));
        }
        head.push(format!("#SBATCH {arg}"));
    }
    head.extend(tpl_head);
    let command_text = a.command.join(" ");
    let mut task_cmd: Vec<String> = vec![sh(&exe.to_string_lossy())];
    task_cmd.extend(a.command.iter().map(|s| sh(s)));
    task_cmd.push("--shard".into());
    task_cmd.push(format!("\"${{SLURM_ARRAY_TASK_ID}}/{n}\""));
    let tasks_script = script(
        &[
            format!("flapstack array task: task ${{SLURM_ARRAY_TASK_ID}} of {n} of"),
            format!("  flapstack {command_text}"),
            format!(
                "submitted as `sbatch --array=1-{n} {}`; the array index is the 1-based task,",
                slurm_dir
                    .join(format!("{}-tasks.sbatch", plan.kind))
                    .display()
            ),
            "so `--array=3,7` reruns tasks 3 and 7 (or `flapstack submit --only 3,7 ...`).".into(),
        ],
        &format!("flapstack-{}-{}", plan.kind, plan.name),
        &slurm_dir.join(format!("{}-task-%A_%a.out", plan.kind)),
        &head,
        &tpl_body,
        &cwd,
        &task_cmd.join(" "),
    );
    let mut merge_cmd: Vec<String> = vec![sh(&exe.to_string_lossy())];
    merge_cmd.extend(plan.merge.iter().map(|s| sh(s)));
    merge_cmd.extend((1..=n).map(|i| sh(&plan.dir.join((plan.partial)(i, n)).to_string_lossy())));
    let merge_script = script(
        &[
            format!("flapstack merge job: the {n} tasks' partials into the result of"),
            format!("  flapstack {command_text}"),
            "submitted with `--dependency=afterok:<array job id>`.".into(),
        ],
        &format!("flapstack-{}-{}-merge", plan.kind, plan.name),
        &slurm_dir.join(format!("{}-merge-%j.out", plan.kind)),
        &head,
        &tpl_body,
        &cwd,
        &merge_cmd.join(" "),
    );
    let tasks_path = slurm_dir.join(format!("{}-tasks.sbatch", plan.kind));
    let merge_path = slurm_dir.join(format!("{}-merge.sbatch", plan.kind));
    super::common::write_files(&[
        (tasks_path.clone(), tasks_script.into_bytes()),
        (merge_path.clone(), merge_script.into_bytes()),
    ])?;

    // Modification times are compared with this to tell a fresh result from an old one.
    let submitted = SystemTime::now() - Duration::from_secs(2);
    let array_id = sbatch(&[
        "--parsable".into(),
        format!("--array={array}"),
        tasks_path.to_string_lossy().into_owned(),
    ])?;
    let merge_id = match sbatch(&[
        "--parsable".into(),
        format!("--dependency=afterok:{array_id}"),
        "--kill-on-invalid-dep=yes".into(),
        merge_path.to_string_lossy().into_owned(),
    ]) {
        Ok(id) => id,
        Err(e) => {
            let _ = Command::new("scancel").arg(&array_id).status();
            return Err(e.context(format!("the array job {array_id} was cancelled")));
        }
    };
    let result = plan.dir.join(plan.result);
    let mut out = String::new();
    outln!(
        out,
        "submitted array job {array_id} ({} of {n} tasks: --array={array}) and merge job {merge_id} (runs after every task succeeded)",
        if only.is_empty() {
            n as usize
        } else {
            only.len()
        }
    );
    outln!(
        out,
        "job scripts: {} and {}; logs in {}",
        tasks_path.display(),
        merge_path.display(),
        slurm_dir.display()
    );
    outln!(
        out,
        "result: {} when job {merge_id} completes{}",
        result.display(),
        if a.wait { "" } else { " (follow with squeue)" }
    );
    super::common::emit(&out)?;
    if !a.wait {
        return Ok(ExitCode::SUCCESS);
    }
    let rerun = |tasks: &str| {
        let mut w = vec![format!(
            "flapstack submit --shards {n} --wait --only {tasks}"
        )];
        w.extend(
            a.sbatch_args
                .iter()
                .map(|s| format!("--sbatch-arg={}", sh(s))),
        );
        w.extend(
            a.template
                .iter()
                .map(|t| format!("--template {}", sh(&t.to_string_lossy()))),
        );
        w.extend(a.command.iter().map(|s| sh(s)));
        w.join(" ")
    };
    wait(&array_id, &merge_id, &rerun, &slurm_dir, plan.kind)?;
    let fresh = std::fs::metadata(&result)
        .and_then(|m| m.modified())
        .is_ok_and(|t| t >= submitted);
    if !fresh {
        return Err(anyhow!(
            "the merge job {merge_id} ended but {} was not written: the jobs ran nothing (on a \
             cluster without cgroups, Slurm needs ProctrackType=proctrack/linuxproc); see {}",
            result.display(),
            slurm_dir.display()
        ));
    }
    super::common::emit(&format!("done: {}\n", result.display()))?;
    Ok(ExitCode::SUCCESS)
}

/// Check the command and work out its report folder, partials and merge.
fn plan(a: &SubmitArgs) -> Result<Plan> {
    let argv = std::iter::once("flapstack".to_string()).chain(a.command.iter().cloned());
    let cli = super::Cli::try_parse_from(argv).map_err(|e| {
        anyhow!(
            "submit: `{}` is not a valid flapstack command:\n{}",
            a.command.join(" "),
            e.render()
        )
    })?;
    let n = a.shards;
    match cli.command {
        super::Command::Run(r) => {
            if r.shard.is_some() {
                return Err(anyhow!(
                    "submit: leave --shard out of the command; the array tasks are the shards"
                ));
            }
            if r.samples_out.is_some() {
                return Err(anyhow!(
                    "submit: --samples-out writes every sample from one process; run it without submit"
                ));
            }
            if r.method != flapstack::study::rare::MONTE_CARLO_ONLY {
                return Err(anyhow!(
                    "submit: --method {} runs in one process; run it without submit",
                    r.method
                ));
            }
            let file = super::common::load(&r.file)?;
            let asm = file.assembly.as_ref().ok_or_else(|| {
                anyhow!("{}: the file has no parts and measures to study", file.name)
            })?;
            let samples = r.samples.unwrap_or(asm.study.samples);
            let groups = samples
                .div_ceil(u64::from(DEFAULT_BATCH_SIZE))
                .div_ceil(u64::from(GROUP_BATCHES));
            if u64::from(n) > groups {
                return Err(anyhow!(
                    "--shards {n}: {samples} samples make {groups} groups of 65536 samples, so at most {groups} shards"
                ));
            }
            let mut merge = vec!["merge".to_string(), r.file.to_string_lossy().into_owned()];
            if let Some(o) = &r.out {
                merge.extend(["--out".to_string(), o.to_string_lossy().into_owned()]);
            }
            // The tasks run the command as given (its --tolerance-scale included); the merge
            // checks every partial has that scale.
            if r.tolerance_scale != 1.0 {
                merge.extend([
                    "--tolerance-scale".to_string(),
                    r.tolerance_scale.to_string(),
                ]);
            }
            Ok(Plan {
                kind: "run",
                dir: super::common::report_dir(&r.out, &file.name),
                name: file.name.clone(),
                merge,
                partial: super::run::partial_name,
                result: "summary.json",
            })
        }
        super::Command::Trade(t) => {
            if t.shard.is_some() || !t.merge.is_empty() {
                return Err(anyhow!(
                    "submit: leave --shard and --merge out of the command; submit adds them"
                ));
            }
            let (name, points, samples) = super::trade::with_trade(&t, |s| {
                Ok((s.file.name.clone(), s.trade.len(), s.samples))
            })?;
            Split::new(points, samples, n).map_err(|e| anyhow!("--shards {n}: {e}"))?;
            let mut merge = a.command.clone();
            merge.push("--merge".into());
            Ok(Plan {
                kind: "trade",
                dir: super::common::report_dir(&t.out, &name),
                name,
                merge,
                partial: super::trade::partial_name,
                result: "trade.json",
            })
        }
        _ => Err(anyhow!(
            "submit takes `run FILE ...` or `trade FILE --vary ...`, not `{}`",
            a.command.first().map(String::as_str).unwrap_or("")
        )),
    }
}

/// The `#SBATCH` lines and the other lines of a template (its `#!` line dropped).
fn template(path: &Path) -> Result<(Vec<String>, Vec<String>)> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading the job script template {}", path.display()))?;
    let (mut head, mut body) = (Vec::new(), Vec::new());
    for (i, line) in text.lines().enumerate() {
        if i == 0 && line.starts_with("#!") {
            continue;
        }
        if line.trim_start().starts_with("#SBATCH") {
            head.push(line.trim().to_string());
        } else {
            body.push(line.to_string());
        }
    }
    Ok((head, body))
}

/// A job script: comment, `#SBATCH` header, template lines, then the command.
fn script(
    comment: &[String],
    job_name: &str,
    log: &Path,
    head: &[String],
    body: &[String],
    cwd: &Path,
    command: &str,
) -> String {
    let mut s = String::from("#!/bin/bash\n");
    for c in comment {
        s.push_str(&format!("# {c}\n"));
    }
    s.push_str("# Written by `flapstack submit`; edit and resubmit with sbatch as you need.\n");
    s.push_str(&format!("#SBATCH --job-name={}\n", sh(job_name)));
    s.push_str(&format!(
        "#SBATCH --output={}\n",
        sh(&log.to_string_lossy())
    ));
    for h in head {
        s.push_str(h);
        s.push('\n');
    }
    s.push_str("set -euo pipefail\n");
    for b in body {
        s.push_str(b);
        s.push('\n');
    }
    s.push_str(&format!("cd {}\n", sh(&cwd.to_string_lossy())));
    s.push_str(&format!("exec {command}\n"));
    s
}
