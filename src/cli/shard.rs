//! `--shard I/N` and `--shard auto`: the shard of a run or a trade task, given or read from
//! the Slurm array job's environment.

use anyhow::{Result, anyhow};

use flapstack::montecarlo::Shard;

/// `--shard I/N` or `--shard auto`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum ShardArg {
    /// Shard I of N as given.
    Fixed(Shard),
    /// From the Slurm array job's environment.
    Auto,
}

/// Parse `I/N` or `auto`.
pub(crate) fn parse_shard_arg(s: &str) -> Result<ShardArg, String> {
    if s.trim() == "auto" {
        Ok(ShardArg::Auto)
    } else {
        parse_shard(s).map(ShardArg::Fixed)
    }
}

impl ShardArg {
    /// The shard, reading the array job's environment for `auto`.
    pub(crate) fn resolve(self) -> Result<Shard> {
        match self {
            ShardArg::Fixed(s) => Ok(s),
            ShardArg::Auto => shard_from_env(&|k| std::env::var(k).ok()).map_err(|e| anyhow!(e)),
        }
    }
}

/// The shard of this array task: index SLURM_ARRAY_TASK_ID - SLURM_ARRAY_TASK_MIN of
/// SLURM_ARRAY_TASK_COUNT (or MAX - MIN + 1) tasks. The array must be a contiguous range
/// (`--array=1-4` or `0-3`); for a list or a step the shard is ambiguous and must be given.
pub(crate) fn shard_from_env(get: &dyn Fn(&str) -> Option<String>) -> Result<Shard, String> {
    let num = |k: &str| -> Result<Option<u32>, String> {
        match get(k) {
            None => Ok(None),
            Some(v) => v
                .trim()
                .parse()
                .map(Some)
                .map_err(|_| format!("--shard auto: {k}={v} is not a task number")),
        }
    };
    let id = num("SLURM_ARRAY_TASK_ID")?.ok_or_else(|| {
        "--shard auto: not inside a Slurm array job (SLURM_ARRAY_TASK_ID is not set); submit \
         the script with `sbatch --array=1-N`, or give --shard I/N"
            .to_string()
    })?;
    let min = num("SLURM_ARRAY_TASK_MIN")?;
    let max = num("SLURM_ARRAY_TASK_MAX")?;
    let step = num("SLURM_ARRAY_TASK_STEP")?.unwrap_or(1);
    let count = match (num("SLURM_ARRAY_TASK_COUNT")?, min, max) {
        (Some(c), _, _) => c,
        (None, Some(lo), Some(hi)) if hi >= lo => hi - lo + 1,
        _ => {
            return Err("--shard auto: the array's task count is unknown (neither \
                        SLURM_ARRAY_TASK_COUNT nor SLURM_ARRAY_TASK_MIN/MAX is set); give \
                        --shard I/N"
                .to_string());
        }
    };
    let min = min.ok_or("--shard auto: SLURM_ARRAY_TASK_MIN is not set; give --shard I/N")?;
    let contiguous = step == 1 && max.is_none_or(|hi| hi >= min && hi - min + 1 == count);
    if !contiguous || id < min || id - min >= count {
        return Err(format!(
            "--shard auto: the array is not one range of consecutive tasks (task {id}, min {min}, \
             max {}, step {step}, {count} tasks), so the shard is ambiguous; give \
             --shard ${{SLURM_ARRAY_TASK_ID}}/N with N the number of shards",
            max.map(|m| m.to_string()).unwrap_or_else(|| "unset".into())
        ));
    }
    Ok(Shard {
        index: id - min,
        count,
    })
}

/// `I/N`, 1-based, as the shard it names.
fn parse_shard(s: &str) -> Result<Shard, String> {
    let (i, n) = s
        .split_once('/')
        .ok_or_else(|| format!("`{s}`: write I/N, e.g. 2/3"))?;
    let i: u32 = i
        .trim()
        .parse()
        .map_err(|_| format!("`{i}` is not a shard number"))?;
    let n: u32 = n
        .trim()
        .parse()
        .map_err(|_| format!("`{n}` is not a shard count"))?;
    if n == 0 || i == 0 || i > n {
        return Err(format!("shard {i}/{n}: need 1 <= I <= N"));
    }
    Ok(Shard {
        index: i - 1,
        count: n,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    fn env(pairs: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
        let m: HashMap<String, String> = pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        move |k| m.get(k).cloned()
    }

    #[test]
    fn shard_auto_reads_the_array() {
        let s = |pairs: &[(&str, &str)]| shard_from_env(&env(pairs));
        // --array=1-4, task 3.
        let one_based = [
            ("SLURM_ARRAY_TASK_ID", "3"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
            ("SLURM_ARRAY_TASK_MAX", "4"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ];
        assert_eq!(s(&one_based), Ok(Shard { index: 2, count: 4 }));
        // --array=0-3, task 0, no COUNT (MIN/MAX give it).
        let zero = [
            ("SLURM_ARRAY_TASK_ID", "0"),
            ("SLURM_ARRAY_TASK_MIN", "0"),
            ("SLURM_ARRAY_TASK_MAX", "3"),
        ];
        assert_eq!(s(&zero), Ok(Shard { index: 0, count: 4 }));
        let e = s(&[]).unwrap_err();
        assert!(e.contains("not inside a Slurm array job"), "{e}");
        // --array=3,7: two tasks, not a range.
        let list = [
            ("SLURM_ARRAY_TASK_ID", "7"),
            ("SLURM_ARRAY_TASK_MIN", "3"),
            ("SLURM_ARRAY_TASK_MAX", "7"),
            ("SLURM_ARRAY_TASK_COUNT", "2"),
        ];
        let e = s(&list).unwrap_err();
        assert!(
            e.contains("not one range") && e.contains("SLURM_ARRAY_TASK_ID"),
            "{e}"
        );
        let e = s(&[("SLURM_ARRAY_TASK_ID", "x")]).unwrap_err();
        assert!(
            e.contains("SLURM_ARRAY_TASK_ID=x is not a task number"),
            "{e}"
        );
        assert_eq!(parse_shard_arg("auto"), Ok(ShardArg::Auto));
        assert_eq!(
            parse_shard_arg("2/4"),
            Ok(ShardArg::Fixed(Shard { index: 1, count: 4 }))
        );
    }
}
