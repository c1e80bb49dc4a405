//! Settings of a run and the fixed layout they imply: samples cut into batches, batches into
//! groups, groups into shards.
//!
//! The layout, not the thread count, decides the merge tree, and so the bits of every result:
//! batch b covers samples [b·B, (b+1)·B) (the last batch may be short) and draws from its own
//! random stream; group g covers batches [g·K, (g+1)·K); shard i of n covers groups
//! [⌊i·G/n⌋, ⌊(i+1)·G/n⌋).

use std::ops::Range;

use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::McError;
use crate::stats::SpecLimits;

/// Default samples per batch (one random stream, one subgroup of the within sigma).
pub const DEFAULT_BATCH_SIZE: u32 = 4096;
/// Default batches per group (one entry of the stored per-group moments).
pub const DEFAULT_GROUP_BATCHES: u32 = 64;

fn default_batch_size() -> u32 {
    DEFAULT_BATCH_SIZE
}

fn default_group_batches() -> u32 {
    DEFAULT_GROUP_BATCHES
}

/// What to run: seed, sample count and the batch layout. Results are a function of these
/// settings (and the model) only, never of the thread count or the shard split.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSettings {
    /// Seed of every random stream of the run.
    pub seed: u64,
    /// Total number of samples of the whole run (all shards), at least 1.
    pub samples: u64,
    /// Samples per batch, at least 1; default 4096. Each batch has its own random stream and is
    /// one subgroup of the within-subgroup sigma (Cp, Cpk).
    #[serde(default = "default_batch_size")]
    pub batch_size: u32,
    /// Batches per group, at least 1; default 64. Per-group moments are stored (memory
    /// O(samples / (batch_size · group_batches))) and shards split the run at group boundaries.
    #[serde(default = "default_group_batches")]
    pub group_batches: u32,
    /// Index of an output that is 1.0 for an "event" (e.g. jammed), 0.0 otherwise and NaN when
    /// unknown; enables the event probability and the event-conditional statistics.
    #[serde(default)]
    pub event_output: Option<usize>,
}

impl RunSettings {
    /// Settings with the default batch layout and no event output.
    pub fn new(seed: u64, samples: u64) -> Self {
        Self {
            seed,
            samples,
            batch_size: DEFAULT_BATCH_SIZE,
            group_batches: DEFAULT_GROUP_BATCHES,
            event_output: None,
        }
    }

    /// Checks the sample count, the batch layout and `shard` (the whole run when `None`) as
    /// [`run`](super::run) does, so that a caller can refuse them before any work.
    pub fn check(&self, shard: Option<Shard>) -> Result<(), McError> {
        Layout::new(self)?.shard_groups(shard.unwrap_or(Shard { index: 0, count: 1 }))?;
        Ok(())
    }
}

/// Shard `index` (0-based) of `count`: the groups [⌊index·G/count⌋, ⌊(index+1)·G/count⌋) of a
/// run of G groups.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// 0-based shard index, below `count`.
    pub index: u32,
    /// Number of shards the run is split into, 1..=G.
    pub count: u32,
}

/// One output of the model: its name, nominal value and specification limits.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Name shown in reports, e.g. "track 2 misalignment".
    pub name: String,
    /// Nominal value, in the output's unit; the quantile sketch resolves deviations from it.
    pub reference: f64,
    /// Specification limits, in the output's unit.
    pub limits: SpecLimits,
}

/// The batch and group layout implied by validated [`RunSettings`].
#[derive(Clone, Copy, Debug)]
pub(crate) struct Layout {
    /// Total samples.
    pub samples: u64,
    /// Samples per batch.
    pub batch_size: u64,
    /// Batches per group.
    pub group_batches: u64,
    /// Number of batches ⌈samples / batch_size⌉.
    pub batches: u64,
    /// Number of groups ⌈batches / group_batches⌉.
    pub groups: u64,
}

/// The largest sample count of one run: 10^12 samples, about 12 days at 10^6 samples/s (split
/// a larger study into independent runs of other seeds).
pub const MAX_SAMPLES: u64 = 1_000_000_000_000;

impl Layout {
    /// Validates the sample count and batch layout.
    pub fn new(s: &RunSettings) -> Result<Self, McError> {
        if s.samples == 0 {
            return Err(McError::NoSamples);
        }
        if s.samples > MAX_SAMPLES {
            return Err(McError::TooManySamples(s.samples));
        }
        if s.batch_size == 0 {
            return Err(McError::BatchSize);
        }
        if s.group_batches == 0 {
            return Err(McError::GroupBatches);
        }
        let batch_size = u64::from(s.batch_size);
        let group_batches = u64::from(s.group_batches);
        let batches = s.samples.div_ceil(batch_size);
        Ok(Self {
            samples: s.samples,
            batch_size,
            group_batches,
            batches,
            groups: batches.div_ceil(group_batches),
        })
    }

    /// Samples of batch `b`.
    pub fn batch_samples(&self, b: u64) -> Range<u64> {
        let start = b.saturating_mul(self.batch_size).min(self.samples);
        start..start.saturating_add(self.batch_size).min(self.samples)
    }

    /// Batches of the groups `groups`.
    pub fn group_batches(&self, groups: Range<u64>) -> Range<u64> {
        let b = |g: u64| g.saturating_mul(self.group_batches).min(self.batches);
        b(groups.start)..b(groups.end)
    }

    /// Samples of the groups `groups`.
    pub fn group_samples(&self, groups: Range<u64>) -> Range<u64> {
        let b = self.group_batches(groups);
        self.batch_samples(b.start).start..self.batch_samples(b.end).start
    }

    /// Group of batch `b`.
    pub fn group_of_batch(&self, b: u64) -> u64 {
        b / self.group_batches
    }

    /// Groups of shard `index` of `count` (count >= 1 and index < count checked by the caller).
    fn shard_range(&self, index: u32, count: u32) -> Range<u64> {
        let at = |i: u32| (u128::from(i) * u128::from(self.groups) / u128::from(count)) as u64;
        at(index)..at(index + 1)
    }

    /// Validates `shard` against this layout and returns its groups.
    pub fn shard_groups(&self, shard: Shard) -> Result<Range<u64>, McError> {
        if shard.count == 0 {
            return Err(McError::ShardCount);
        }
        if shard.index >= shard.count {
            return Err(McError::ShardIndex {
                index: shard.index,
                count: shard.count,
            });
        }
        if u64::from(shard.count) > self.groups {
            return Err(McError::TooManyShards {
                count: shard.count,
                groups: self.groups,
                group_samples: self.batch_size * self.group_batches,
            });
        }
        Ok(self.shard_range(shard.index, shard.count))
    }

    /// The shards `first..last` of a split into `count` whose union is exactly `groups`, if any.
    pub fn shards_covering(&self, groups: &Range<u64>, count: u32) -> Option<Range<u32>> {
        if count == 0 || u64::from(count) > self.groups {
            return None;
        }
        let first = (0..count).find(|&i| self.shard_range(i, count).start == groups.start)?;
        let last = (first..count).find(|&i| self.shard_range(i, count).end == groups.end)?;
        Some(first..last + 1)
    }

    /// An error naming the groups (and, with a known split into `count` shards, the shards)
    /// not covered.
    pub fn missing(&self, groups: Range<u64>, count: u32) -> McError {
        let what = match self.shards_covering(&groups, count) {
            Some(s) if s.len() == 1 => format!(
                "shard {}/{count} is missing (run it with --shard {}/{count})",
                s.start + 1,
                s.start + 1
            ),
            Some(s) => format!(
                "shards {}/{count} to {}/{count} are missing",
                s.start + 1,
                s.end
            ),
            None => "part of the run is missing".to_string(),
        };
        let samples = self.group_samples(groups.clone());
        McError::Missing {
            what,
            start: samples.start,
            end: samples.end,
            first_group: groups.start,
            end_group: groups.end,
        }
    }
}

/// The random stream of batch `b`: ChaCha8 seeded with `seed_from_u64(seed)`, on stream `b`.
///
/// `crate::rare` tags its streams with a purpose in the top byte (1 and 2), so the streams of
/// the two modules never coincide below 2^56 batches.
pub fn batch_rng(seed: u64, batch: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(batch);
    rng
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layout(samples: u64, batch: u32, group: u32) -> Layout {
        let mut s = RunSettings::new(1, samples);
        s.batch_size = batch;
        s.group_batches = group;
        Layout::new(&s).unwrap()
    }

    #[test]
    fn batches_groups_and_shards_tile_the_run() {
        // 99_877 samples in batches of 1000: 99 full batches and one of 877; groups of 7
        // batches: 14 full groups and one of 2 batches.
        let l = layout(99_877, 1000, 7);
        assert_eq!((l.batches, l.groups), (100, 15));
        assert_eq!(l.batch_samples(99), 99_000..99_877);
        assert_eq!(l.group_batches(14..15), 98..100);
        assert_eq!(l.group_samples(14..15), 98_000..99_877);
        assert_eq!(l.group_samples(0..15), 0..99_877);
        // Shards i of 4 start at floor(i·15/4) = 0, 3, 7, 11.
        let starts: Vec<u64> = (0..4)
            .map(|i| l.shard_groups(Shard { index: i, count: 4 }).unwrap().start)
            .collect();
        assert_eq!(starts, [0, 3, 7, 11]);
        assert_eq!(
            l.shard_groups(Shard { index: 3, count: 4 }).unwrap(),
            11..15
        );
        assert_eq!(l.shards_covering(&(3..11), 4), Some(1..3));
        assert_eq!(l.shards_covering(&(3..10), 4), None);
    }

    #[test]
    fn bad_settings_and_shards_are_refused() {
        let mut s = RunSettings::new(1, 0);
        assert_eq!(Layout::new(&s).unwrap_err(), McError::NoSamples);
        s.samples = 10;
        s.batch_size = 0;
        assert_eq!(Layout::new(&s).unwrap_err(), McError::BatchSize);
        s.batch_size = 2;
        s.group_batches = 0;
        assert_eq!(Layout::new(&s).unwrap_err(), McError::GroupBatches);
        // 10 samples, batches of 2, groups of 2 batches: 5 batches, 3 groups.
        s.group_batches = 2;
        let l = Layout::new(&s).unwrap();
        assert_eq!(l.groups, 3);
        let err = l.shard_groups(Shard { index: 0, count: 4 }).unwrap_err();
        assert!(err.to_string().contains("at most 3 shards"), "{err}");
        assert_eq!(
            l.shard_groups(Shard { index: 3, count: 3 }).unwrap_err(),
            McError::ShardIndex { index: 3, count: 3 }
        );
        assert_eq!(
            l.shard_groups(Shard { index: 0, count: 0 }).unwrap_err(),
            McError::ShardCount
        );
        let msg = l.missing(1..2, 3).to_string();
        assert_eq!(
            msg,
            "shard 2/3 is missing (run it with --shard 2/3): samples 4..8 (groups 1..2) not \
             covered"
        );
        s.samples = MAX_SAMPLES + 1;
        assert_eq!(
            Layout::new(&s).unwrap_err(),
            McError::TooManySamples(MAX_SAMPLES + 1)
        );
        s.samples = MAX_SAMPLES;
        assert!(Layout::new(&s).is_ok());
    }

    #[test]
    fn settings_defaults_in_json() {
        let s: RunSettings = serde_json::from_str(r#"{"seed":7,"samples":100}"#).unwrap();
        assert_eq!(s, RunSettings::new(7, 100));
        assert_eq!((s.batch_size, s.group_batches), (4096, 64));
        assert!(serde_json::from_str::<RunSettings>(r#"{"seed":7,"samples":1,"x":1}"#).is_err());
    }
}
