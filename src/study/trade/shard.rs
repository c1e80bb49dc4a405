//! A trade study split into tasks (Slurm array tasks, or any other way of running processes
//! side by side), and the merge of their results into exactly the one-process trade.
//!
//! The work of a trade of P grid points is P x S units: unit u is shard u mod S of point
//! u div S, where S, the shards per point, is the smallest number that gives every task at
//! least one unit (ceil(N / P) for N tasks, at most the run's groups of 65536 samples). Task i
//! of N runs the units [floor(i U / N), floor((i + 1) U / N)) of the U = P S units and returns
//! one [`TradePartial`] with a Monte Carlo [`Partial`] per unit. The merge checks that the parts
//! are the same trade (tool version, file, grid, samples, seed, split), names missing tasks,
//! merges each point's shards with `montecarlo::merge` (exact: the same group list as an
//! unsharded run) and summarizes every point with the code of the one-process trade, so the
//! merged [`TradeResult`] equals it bit for bit (timing aside, which the caller sets).
//!
//! Pure: no printing, no files.

use std::ops::Range;

use serde::{Deserialize, Serialize};

use super::{Trade, TradeAxis, TradeError, TradeResult};
use crate::montecarlo::{self, Layout, McError, Partial, RunSettings, Shard};
use crate::study::run::GROUP_BATCHES;

/// The `format` of a trade partial file.
pub const FORMAT: &str = "flapstack trade partial";

/// Why a trade cannot be split or merged.
#[derive(Debug, thiserror::Error)]
pub enum TradeShardError {
    /// The trade itself failed.
    #[error(transparent)]
    Trade(#[from] TradeError),
    /// Monte Carlo error (settings, a point's shards).
    #[error(transparent)]
    MonteCarlo(#[from] McError),
    /// A task number outside the split.
    #[error("task {index} of {count}: need 1 <= task <= tasks")]
    TaskIndex {
        /// 1-based task number.
        index: u32,
        /// Number of tasks.
        count: u32,
    },
    /// More tasks than units of work.
    #[error(
        "a trade of {points} grid points at {samples} samples each splits into at most {max} \
         tasks ({groups} shards of 65536 samples per point); {tasks} asked"
    )]
    TooManyTasks {
        /// Tasks asked.
        tasks: u32,
        /// Grid points.
        points: usize,
        /// Samples per point.
        samples: u64,
        /// Groups (the largest shard count) per point.
        groups: u64,
        /// The largest number of tasks.
        max: u64,
    },
    /// Nothing to merge.
    #[error("no trade partials to merge")]
    NoParts,
    /// A part that is not of this trade, or not of the split of the others.
    #[error("trade partial of task {task} of {tasks}: {what}")]
    Mismatch {
        /// Its 1-based task number.
        task: u32,
        /// Its task count.
        tasks: u32,
        /// What differs.
        what: String,
    },
    /// The same task twice.
    #[error("task {task} of {tasks} is given twice")]
    Duplicate {
        /// 1-based task number.
        task: u32,
        /// Number of tasks.
        tasks: u32,
    },
    /// Tasks without a part.
    #[error("{} of {tasks} {} missing", list_tasks(.missing), if .missing.len() == 1 { "is" } else { "are" })]
    Missing {
        /// 1-based task numbers, ascending.
        missing: Vec<u32>,
        /// Number of tasks.
        tasks: u32,
    },
}

fn list_tasks(tasks: &[u32]) -> String {
    let names: Vec<String> = tasks.iter().map(|t| t.to_string()).collect();
    match tasks.len() {
        1 => format!("task {}", names[0]),
        _ => format!("tasks {}", names.join(", ")),
    }
}

/// One unit of work: one shard of one grid point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TradeUnit {
    /// Grid point (0-based, first axis fastest).
    pub point: usize,
    /// Shard of the point (0-based, of [`TradePartial::point_shards`]).
    pub shard: u32,
    /// The Monte Carlo of that shard.
    pub partial: Partial,
}

/// The result of one task of a split trade (the file `trade-partial-I-of-N.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TradePartial {
    /// [`FORMAT`].
    pub format: String,
    /// flapstack version that ran it.
    pub version: String,
    /// Assembly name.
    pub assembly: String,
    /// Fingerprint of the assembly file.
    pub file_fingerprint: String,
    /// The grid.
    pub axes: Vec<TradeAxis>,
    /// Samples per grid point.
    pub samples: u64,
    /// Seed of every grid point.
    pub seed: u64,
    /// This task (0-based index) of the split.
    pub task: Shard,
    /// Shards per grid point.
    pub point_shards: u32,
    /// The units of this task, in unit order.
    pub units: Vec<TradeUnit>,
}

/// How a trade splits into tasks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Split {
    /// Grid points.
    pub points: usize,
    /// Shards per point.
    pub point_shards: u32,
    /// Tasks.
    pub tasks: u32,
}

impl Split {
    /// The split of a trade of `points` grid points at `samples` samples into `tasks` tasks.
    pub fn new(points: usize, samples: u64, tasks: u32) -> Result<Split, TradeShardError> {
        let mut settings = RunSettings::new(0, samples);
        settings.group_batches = GROUP_BATCHES;
        let groups = Layout::new(&settings)?.groups;
        let p = points.max(1) as u64;
        let shards = u64::from(tasks.max(1)).div_ceil(p);
        if tasks == 0 || shards > groups {
            return Err(TradeShardError::TooManyTasks {
                tasks,
                points,
                samples,
                groups,
                max: p.saturating_mul(groups),
            });
        }
        Ok(Split {
            points,
            point_shards: shards as u32,
            tasks,
        })
    }

    /// Number of units (points x shards per point).
    pub fn units(&self) -> usize {
        self.points * self.point_shards as usize
    }

    /// The units of task `index` (0-based).
    pub fn task_units(&self, index: u32) -> Range<usize> {
        let u = self.units() as u128;
        let at = |i: u32| (u128::from(i) * u / u128::from(self.tasks)) as usize;
        at(index)..at(index + 1)
    }

    /// The point and its shard of unit `unit`.
    pub fn unit(&self, unit: usize) -> (usize, u32) {
        let s = self.point_shards as usize;
        (unit / s, (unit % s) as u32)
    }

    fn shard(&self, shard: u32) -> Option<Shard> {
        (self.point_shards > 1).then_some(Shard {
            index: shard,
            count: self.point_shards,
        })
    }
}

impl Trade<'_> {
    /// Run task `task` (0-based index of `task.count`) of the trade at `samples` samples and
    /// `seed` per point; `unit_done(point, shard, shards)` is called after each unit.
    pub fn run_task(
        &self,
        samples: u64,
        seed: u64,
        task: Shard,
        unit_done: &dyn Fn(usize, u32, u32),
    ) -> Result<TradePartial, TradeShardError> {
        let split = Split::new(self.len(), samples, task.count)?;
        if task.index >= task.count {
            return Err(TradeShardError::TaskIndex {
                index: task.index + 1,
                count: task.count,
            });
        }
        let mut units = Vec::new();
        for u in split.task_units(task.index) {
            let (point, shard) = split.unit(u);
            let partial = self.point_partial(point, samples, seed, split.shard(shard))?;
            unit_done(point, shard, split.point_shards);
            units.push(TradeUnit {
                point,
                shard,
                partial,
            });
        }
        Ok(TradePartial {
            format: FORMAT.to_string(),
            version: env!("CARGO_PKG_VERSION").to_string(),
            assembly: self.with.name.to_string(),
            file_fingerprint: self.with.fingerprint.to_string(),
            axes: self.axes.clone(),
            samples,
            seed,
            task,
            point_shards: split.point_shards,
            units,
        })
    }

    /// Merge the partials of every task into the trade: the same [`TradeResult`] as
    /// [`Trade::run`] with the parts' samples and seed (timing left unset).
    pub fn merge_tasks(
        &self,
        parts: &[TradePartial],
        confidence: f64,
    ) -> Result<TradeResult, TradeShardError> {
        let first = parts.first().ok_or(TradeShardError::NoParts)?;
        let tasks = first.task.count;
        let split = Split::new(self.len(), first.samples, tasks)?;
        let mut by_task: Vec<Option<&TradePartial>> = vec![None; tasks as usize];
        for p in parts {
            let mismatch = |what: String| TradeShardError::Mismatch {
                task: p.task.index + 1,
                tasks: p.task.count,
                what,
            };
            let differ = |field: &str, theirs: String, ours: String| {
                mismatch(format!("{field} is {theirs}, the trade's is {ours}"))
            };
            if p.format != FORMAT {
                return Err(mismatch(format!(
                    "not a trade partial (format `{}`)",
                    p.format
                )));
            }
            if p.version != env!("CARGO_PKG_VERSION") {
                return Err(differ(
                    "the flapstack version",
                    p.version.clone(),
                    env!("CARGO_PKG_VERSION").into(),
                ));
            }
            if p.assembly != self.with.name || p.file_fingerprint != self.with.fingerprint {
                return Err(differ(
                    "the assembly file",
                    format!("{} ({})", p.assembly, p.file_fingerprint),
                    format!("{} ({})", self.with.name, self.with.fingerprint),
                ));
            }
            if p.axes != self.axes {
                let grid = |axes: &[TradeAxis]| {
                    axes.iter()
                        .map(|a| format!("{}={}", a.name, a.labels.join(",")))
                        .collect::<Vec<_>>()
                        .join(" ")
                };
                return Err(differ("the grid", grid(&p.axes), grid(&self.axes)));
            }
            if p.samples != first.samples {
                return Err(differ(
                    "samples",
                    p.samples.to_string(),
                    first.samples.to_string(),
                ));
            }
            if p.seed != first.seed {
                return Err(differ("seed", p.seed.to_string(), first.seed.to_string()));
            }
            if p.task.count != tasks {
                return Err(differ(
                    "the task count",
                    p.task.count.to_string(),
                    tasks.to_string(),
                ));
            }
            if p.task.index >= tasks {
                return Err(TradeShardError::TaskIndex {
                    index: p.task.index + 1,
                    count: tasks,
                });
            }
            let expected: Vec<(usize, u32)> = split
                .task_units(p.task.index)
                .map(|u| split.unit(u))
                .collect();
            let got: Vec<(usize, u32)> = p.units.iter().map(|u| (u.point, u.shard)).collect();
            if p.point_shards != split.point_shards || got != expected {
                return Err(mismatch(format!(
                    "holds the units (point, shard) {got:?} of {} shards per point; the split \
                     gives {expected:?} of {}",
                    p.point_shards, split.point_shards
                )));
            }
            let slot = &mut by_task[p.task.index as usize];
            if slot.is_some() {
                return Err(TradeShardError::Duplicate {
                    task: p.task.index + 1,
                    tasks,
                });
            }
            *slot = Some(p);
        }
        let missing: Vec<u32> = (0..tasks)
            .filter(|&t| by_task[t as usize].is_none())
            .map(|t| t + 1)
            .collect();
        if !missing.is_empty() {
            return Err(TradeShardError::Missing { missing, tasks });
        }
        // Units in unit order: every point's shards consecutive, in shard order.
        let units: Vec<&TradeUnit> = by_task.iter().flatten().flat_map(|p| &p.units).collect();
        let s = split.point_shards as usize;
        let mut points = Vec::with_capacity(split.points);
        for (point, shards) in units.chunks(s).enumerate() {
            let parts: Vec<Partial> = shards.iter().map(|u| u.partial.clone()).collect();
            let merged = montecarlo::merge(&parts)?;
            points.push(self.point_of(point, &merged, confidence)?);
        }
        Ok(self.result(points, first.samples, first.seed, confidence))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::input::AssemblyFile;
    use crate::study::trade::{AxisSpec, NoTradeObserver, Variant};
    use std::path::Path;

    fn flap() -> AssemblyFile {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("assemblies/fowler_flap.toml");
        crate::input::load(&p).expect("the shipped assembly is valid")
    }

    fn variant(f: &AssemblyFile) -> Variant<'_> {
        Variant {
            name: &f.name,
            fingerprint: &f.fingerprint,
            assembly: f.assembly.as_ref().expect("a tolerance model"),
            coupling: f.coupling.as_ref().expect("coupled"),
        }
    }

    #[test]
    fn tasks_tile_the_units() {
        // 3 points, 70 000 samples (2 groups): 4 tasks take 2 shards per point, 6 units
        // cut at floor(i * 6 / 4) = 0, 1, 3, 4, 6.
        let s = Split::new(3, 70_000, 4).unwrap();
        assert_eq!((s.point_shards, s.units()), (2, 6));
        let cuts: Vec<Range<usize>> = (0..4).map(|i| s.task_units(i)).collect();
        assert_eq!(cuts, [0..1, 1..3, 3..4, 4..6]);
        assert_eq!((s.unit(3), s.unit(4)), ((1, 1), (2, 0)));
        // Fewer tasks than points: one shard per point, several points per task.
        let s = Split::new(18, 1000, 4).unwrap();
        assert_eq!(s.point_shards, 1);
        assert_eq!(s.task_units(3), 13..18);
        // 3 points of one group each hold at most 3 tasks.
        let e = Split::new(3, 1000, 4).unwrap_err().to_string();
        assert!(
            e.contains("at most 3 tasks") && e.contains("4 asked"),
            "{e}"
        );
        assert!(Split::new(3, 1000, 0).is_err());
    }

    /// Every task run separately and merged, in any order, gives the one-process trade bit for
    /// bit; a missing, repeated or foreign part is refused with the task named.
    #[test]
    fn merged_tasks_are_the_one_process_trade() {
        let f = flap();
        let specs: Vec<AxisSpec> = ["limit=4.6kN..5kN:3"]
            .iter()
            .map(|a| AxisSpec::parse(a).unwrap())
            .collect();
        let trade = Trade::new(variant(&f), None, &specs).unwrap();
        // 2 groups per point (65 536 + 4 464 samples): 4 tasks shard every point in two.
        let (samples, seed) = (70_000, 11);
        let whole = trade.run(samples, seed, 0.95, &NoTradeObserver).unwrap();
        let mut parts: Vec<TradePartial> = (0..4)
            .map(|i| {
                trade
                    .run_task(samples, seed, Shard { index: i, count: 4 }, &|_, _, _| {})
                    .unwrap()
            })
            .collect();
        assert_eq!(parts[1].units.len(), 2);
        // Through JSON, as the files go.
        parts = parts
            .iter()
            .rev()
            .map(|p| serde_json::from_str(&serde_json::to_string(p).unwrap()).unwrap())
            .collect();
        let merged = trade.merge_tasks(&parts, 0.95).unwrap();
        assert_eq!(merged, whole);
        // The jam counts are not all zero, so the comparison has something to compare.
        assert!(whole.points[0].jam.events > 0, "{:?}", whole.points[0].jam);

        let e = trade
            .merge_tasks(&parts[..2], 0.95)
            .unwrap_err()
            .to_string();
        assert_eq!(e, "tasks 1, 2 of 4 are missing");
        let mut twice = parts.clone();
        twice.push(parts[0].clone());
        let e = trade.merge_tasks(&twice, 0.95).unwrap_err().to_string();
        assert_eq!(e, "task 4 of 4 is given twice");
        let mut other = parts.clone();
        other[2].seed = 12;
        let e = trade.merge_tasks(&other, 0.95).unwrap_err().to_string();
        assert!(e.contains("task 2 of 4: seed is 12"), "{e}");
        let specs: Vec<AxisSpec> = vec![AxisSpec::parse("limit=4.6kN..5kN:2").unwrap()];
        let smaller = Trade::new(variant(&f), None, &specs).unwrap();
        let e = smaller.merge_tasks(&parts, 0.95).unwrap_err().to_string();
        assert!(e.contains("the grid is limit="), "{e}");
    }
}
