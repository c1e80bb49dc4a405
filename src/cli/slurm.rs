//! The Slurm side of `flapstack submit`: `sbatch`, shell quoting for the job scripts, and
//! following the array and merge jobs with `scontrol` until the merge ends.

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use anyhow::{Context, Result, anyhow};

/// Shell-quote a word (single quotes unless it is plain).
pub(crate) fn sh(s: &str) -> String {
    let plain = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "_-./=:,+@%".contains(c));
    if plain {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

/// Run sbatch; its job id.
pub(crate) fn sbatch(args: &[String]) -> Result<String> {
    let out = Command::new("sbatch")
        .args(args)
        .output()
        .context("running sbatch (is Slurm installed and on PATH?)")?;
    if !out.status.success() {
        return Err(anyhow!(
            "sbatch {} failed: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        ));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    // `--parsable` prints `id` or `id;cluster`.
    let id = text.trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        return Err(anyhow!("sbatch printed `{}`, not a job id", text.trim()));
    }
    Ok(id)
}

/// One job record of `scontrol show job -o`: the array task (or range) and its state.
#[derive(Debug, Clone, PartialEq)]
struct JobRecord {
    task: Option<String>,
    state: String,
    exit: String,
}

/// The records of job `id`; `None` once Slurm has forgotten it.
fn job_records(id: &str) -> Result<Option<Vec<JobRecord>>> {
    let out = Command::new("scontrol")
        .args(["show", "job", "-o", id])
        .output()
        .context("running scontrol")?;
    let stderr = String::from_utf8_lossy(&out.stderr);
    if !out.status.success() {
        if stderr.contains("Invalid job id") {
            return Ok(None);
        }
        return Err(anyhow!("scontrol show job {id}: {}", stderr.trim()));
    }
    Ok(Some(parse_records(&String::from_utf8_lossy(&out.stdout))))
}

fn parse_records(text: &str) -> Vec<JobRecord> {
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|line| {
            let field = |k: &str| {
                line.split_whitespace()
                    .find_map(|w| w.strip_prefix(k).and_then(|r| r.strip_prefix('=')))
                    .map(str::to_string)
            };
            JobRecord {
                task: field("ArrayTaskId"),
                state: field("JobState").unwrap_or_default(),
                exit: field("ExitCode").unwrap_or_default(),
            }
        })
        .collect()
}

/// Whether a job state is final.
fn finished(state: &str) -> bool {
    !matches!(
        state,
        "PENDING"
            | "RUNNING"
            | "CONFIGURING"
            | "COMPLETING"
            | "SUSPENDED"
            | "REQUEUED"
            | "RESIZING"
            | "SIGNALING"
            | "STAGE_OUT"
            | ""
    )
}

/// Follow the array and merge jobs until the merge ends; an error names failed tasks.
pub(crate) fn wait(
    array_id: &str,
    merge_id: &str,
    rerun: &dyn Fn(&str) -> String,
    slurm_dir: &Path,
    kind: &str,
) -> Result<()> {
    loop {
        // The tasks first: the merge is cancelled as soon as one fails, but the others are
        // left to finish (their partials serve a rerun of the failed ones).
        let tasks = job_records(array_id)?;
        if tasks
            .as_ref()
            .is_some_and(|t| !t.iter().all(|r| finished(&r.state)))
        {
            std::thread::sleep(Duration::from_millis(500));
            continue;
        }
        if let Some(tasks) = tasks {
            let failed: Vec<&JobRecord> = tasks.iter().filter(|r| r.state != "COMPLETED").collect();
            if !failed.is_empty() {
                let _ = Command::new("scancel").arg(merge_id).status();
                let ids: Vec<String> = failed.iter().filter_map(|r| r.task.clone()).collect();
                let states: Vec<String> = failed
                    .iter()
                    .map(|r| {
                        format!(
                            "task {} {} (exit {})",
                            r.task.as_deref().unwrap_or("?"),
                            r.state,
                            r.exit
                        )
                    })
                    .collect();
                return Err(anyhow!(
                    "array job {array_id}: {}; the merge job {merge_id} is cancelled; logs {}; rerun the failed tasks with `{}`",
                    states.join(", "),
                    slurm_dir
                        .join(format!("{kind}-task-{array_id}_<task>.out"))
                        .display(),
                    rerun(&ids.join(","))
                ));
            }
        }
        match job_records(merge_id)? {
            None => return Ok(()),
            Some(m) => {
                if let Some(r) = m.first()
                    && finished(&r.state)
                {
                    if r.state == "COMPLETED" && r.exit == "0:0" {
                        return Ok(());
                    }
                    return Err(anyhow!(
                        "the merge job {merge_id} ended {} (exit {}); see {}",
                        r.state,
                        r.exit,
                        slurm_dir
                            .join(format!("{kind}-merge-{merge_id}.out"))
                            .display()
                    ));
                }
            }
        }
        std::thread::sleep(Duration::from_millis(500));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scontrol_records_and_quoting() {
        let text = "JobId=5 ArrayJobId=4 ArrayTaskId=1 JobName=x JobState=COMPLETED Reason=None ExitCode=0:0 RunTime=00:00:01\n\
                    JobId=4 ArrayJobId=4 ArrayTaskId=2-4 JobName=x JobState=PENDING Reason=Resources ExitCode=0:0\n";
        let r = parse_records(text);
        assert_eq!(r.len(), 2);
        assert_eq!(r[0].task.as_deref(), Some("1"));
        assert_eq!(
            (r[0].state.as_str(), r[0].exit.as_str()),
            ("COMPLETED", "0:0")
        );
        assert_eq!(
            (r[1].task.as_deref(), r[1].state.as_str()),
            (Some("2-4"), "PENDING")
        );
        assert!(finished("FAILED") && finished("TIMEOUT") && !finished("PENDING"));
        assert_eq!(
            sh("assemblies/fowler_flap.toml"),
            "assemblies/fowler_flap.toml"
        );
        assert_eq!(sh("a b"), "'a b'");
        assert_eq!(sh("it's"), "'it'\\''s'");
        assert_eq!(sh(""), "''");
    }
}
