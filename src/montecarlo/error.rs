//! What can go wrong when running, merging or summarizing a Monte Carlo study.
//!
//! One enum for the whole module, so the CLI can report a bad shard file or a bad setting with a
//! message that names the value, the valid range and the samples concerned.

use crate::stats::StatsError;

/// Errors of [`run`](super::run), [`merge`](super::merge) and [`summarize`](super::summarize).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum McError {
    /// `samples` is zero.
    #[error("a Monte Carlo run needs at least 1 sample, got samples = 0")]
    NoSamples,
    /// More samples than [`MAX_SAMPLES`](super::MAX_SAMPLES).
    #[error(
        "{0} samples is more than one run takes (at most 10^12 = 1000000000000, about 12 days at \
         10^6 samples/s)"
    )]
    TooManySamples(u64),
    /// `batch_size` is zero.
    #[error("batch size must be at least 1 sample (default 4096), got 0")]
    BatchSize,
    /// `group_batches` is zero.
    #[error("group size must be at least 1 batch (default 64), got 0")]
    GroupBatches,
    /// The model produces no output.
    #[error("the model has no outputs; a model must produce at least one value per sample")]
    NoOutputs,
    /// Not one output specification per model output.
    #[error(
        "{specs} output specifications given for a model with {model} outputs; give exactly one \
         per output"
    )]
    OutputCount {
        /// Specifications given.
        specs: usize,
        /// Outputs of the model.
        model: usize,
    },
    /// `event_output` does not name an output.
    #[error(
        "event output index {index} is out of range: the model has {outputs} outputs (valid \
         indices 0..{outputs})"
    )]
    EventOutput {
        /// Index given.
        index: usize,
        /// Number of outputs.
        outputs: usize,
    },
    /// A statistic of one output could not be built (bad reference, no finite sample, ...).
    #[error("output {name:?}: {source}")]
    Output {
        /// Output name.
        name: String,
        /// What the statistics module refused.
        #[source]
        source: StatsError,
    },
    /// Shard count zero.
    #[error("shard count must be at least 1, got 0")]
    ShardCount,
    /// Shard index not below the shard count.
    #[error("shard index {index} is out of range for {count} shards (valid 0..{count})")]
    ShardIndex {
        /// Index given (0-based).
        index: u32,
        /// Shard count given.
        count: u32,
    },
    /// More shards than groups: shards split the run at group boundaries.
    #[error(
        "cannot split a run of {groups} groups ({group_samples} samples each) into {count} \
         shards: at most {groups} shards; lower the shard count, or the batch size or group size"
    )]
    TooManyShards {
        /// Shard count asked for.
        count: u32,
        /// Groups in the run (the largest valid shard count).
        groups: u64,
        /// Samples per full group (batch_size · group_batches).
        group_samples: u64,
    },
    /// The event output gave something other than 0, 1 or NaN.
    #[error(
        "event output {name:?} must be 0 (no event), 1 (event) or NaN (unknown), but sample \
         {sample} gave {value}"
    )]
    EventValue {
        /// Name of the event output.
        name: String,
        /// 0-based index of the offending sample in the run.
        sample: u64,
        /// The value given.
        value: f64,
    },
    /// Confidence level outside (0, 1).
    #[error("confidence level must lie strictly between 0 and 1 (e.g. 0.95), got {0}")]
    Confidence(f64),
    /// `merge` called with no partial.
    #[error("nothing to merge: no partial results given")]
    NoParts,
    /// Partials from different tool versions.
    #[error(
        "partials come from different flapstack versions {a} and {b}; run every shard with the \
         same version"
    )]
    VersionMismatch {
        /// Version of the first partial.
        a: String,
        /// Version of the other partial.
        b: String,
    },
    /// Partials computed from different inputs (file fingerprints).
    #[error(
        "partials come from different input files (fingerprints {a:?} and {b:?}); run every \
         shard on the same file"
    )]
    SourceMismatch {
        /// Fingerprint of the first partial.
        a: String,
        /// Fingerprint of the other partial.
        b: String,
    },
    /// A named partial that does not belong to the run of the first one.
    #[error("{part} does not belong to the run of {first}: {source}")]
    Differs {
        /// The partial that differs.
        part: String,
        /// The first partial, the one compared with.
        first: String,
        /// How it differs.
        #[source]
        source: Box<McError>,
    },
    /// An error about one named partial.
    #[error("{part}: {source}")]
    InPart {
        /// The partial concerned.
        part: String,
        /// What is wrong with it.
        #[source]
        source: Box<McError>,
    },
    /// Partials from different seeds.
    #[error("partials come from different seeds {a} and {b}")]
    SeedMismatch {
        /// Seed of the first partial.
        a: u64,
        /// Seed of the other partial.
        b: u64,
    },
    /// Partials from different run settings.
    #[error("partials come from different settings: {field} is {a} in one and {b} in another")]
    SettingsMismatch {
        /// The setting that differs.
        field: &'static str,
        /// Its value in the first partial.
        a: String,
        /// Its value in the other partial.
        b: String,
    },
    /// Partials describe different outputs.
    #[error("partials describe different outputs: {0}")]
    SpecMismatch(String),
    /// Two partials cover the same samples.
    #[error(
        "partials overlap: samples {start}..{end} (groups {first_group}..{end_group}) are covered \
         more than once; give each shard once"
    )]
    Overlap {
        /// First sample covered twice.
        start: u64,
        /// End (exclusive) of the samples covered twice.
        end: u64,
        /// First group covered twice.
        first_group: u64,
        /// End (exclusive) of the groups covered twice.
        end_group: u64,
    },
    /// Samples that no partial covers (a gap between parts, or an incomplete run summarized).
    #[error("{what}: samples {start}..{end} (groups {first_group}..{end_group}) not covered")]
    Missing {
        /// Which shards are missing, when that is known, e.g. "shard 1 of 3 is missing".
        what: String,
        /// First sample not covered.
        start: u64,
        /// End (exclusive) of the samples not covered.
        end: u64,
        /// First group not covered.
        first_group: u64,
        /// End (exclusive) of the groups not covered.
        end_group: u64,
    },
    /// A partial whose contents are inconsistent (edited or corrupted file).
    #[error("invalid partial result: {0}")]
    InvalidPartial(String),
}
