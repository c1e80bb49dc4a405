//! Streaming statistics of the Monte Carlo engine.
//!
//! Samples arrive in fixed-size batches that run in parallel. Each batch fills partial statistics
//! ([`Moments`], [`QuantileSketch`], [`PooledWithin`]); the partials are merged in batch order and,
//! for runs split into shards, written to JSON and merged later. Memory never grows with the
//! number of samples, and every partial round-trips exactly through `serde_json`, so a sharded run
//! merges to the same bits as a single run: always for the sketch, whose merge is integer
//! addition; for the moments (floating-point merge, not associative) when both runs use the same
//! merge tree, e.g. batches merged in order into fixed groups, then groups in order.
//!
//! [`capability`] turns the merged partials and the specification limits into a [`Capability`]
//! report: Cp/Cpk/Pp/Ppk with confidence intervals, ISO 22514-2 percentile indices, observed and
//! normal-fit PPM, and the sampling error of the Monte Carlo itself. [`clopper_pearson`] is the
//! exact binomial interval used for observed fractions (PPM, jam probability).
//!
//! Non-finite samples (a solver that failed and returned NaN) are never mixed into the
//! statistics: every accumulator counts them apart and ignores them otherwise.

mod binomial;
mod capability;
mod exact;
pub mod fit;
mod moments;
mod sketch;

pub use binomial::clopper_pearson;
pub use capability::{
    Capability, CapabilityInput, Estimate, QuantileValue, REPORTED_QUANTILES, SpecLimits,
    capability,
};
pub use moments::{Moments, PooledWithin};
pub use sketch::{DEFAULT_SUB_BUCKET_BITS, QuantileSketch};

/// What can go wrong when building or combining statistics.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StatsError {
    /// A sketch reference (nominal value) that is NaN or infinite.
    #[error("quantile sketch reference must be a finite number, got {0}")]
    NonFiniteReference(f64),
    /// A sketch resolution outside the supported range.
    #[error(
        "quantile sketch sub-bucket bits must be between {min} and {max} \
         (relative resolution 2^-bits), got {got}"
    )]
    SubBucketBits {
        /// The value asked for.
        got: u32,
        /// Smallest supported value.
        min: u32,
        /// Largest supported value.
        max: u32,
    },
    /// Two sketches with different references or resolutions cannot be merged.
    #[error(
        "cannot merge quantile sketches built differently: reference {a_ref} with {a_bits} \
         sub-bucket bits versus reference {b_ref} with {b_bits}; build every batch's sketch with \
         the same reference and resolution"
    )]
    SketchMismatch {
        /// Reference of the receiving sketch.
        a_ref: f64,
        /// Sub-bucket bits of the receiving sketch.
        a_bits: u32,
        /// Reference of the sketch merged in.
        b_ref: f64,
        /// Sub-bucket bits of the sketch merged in.
        b_bits: u32,
    },
    /// Serialized sketch data that does not describe a valid sketch.
    #[error("invalid serialized quantile sketch: {0}")]
    InvalidSketchData(String),
    /// A specification limit that is NaN or infinite.
    #[error("specification limit {name} must be a finite number, got {value}")]
    NonFiniteLimit {
        /// "LSL" or "USL".
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// Lower limit not below the upper limit.
    #[error("specification limits must satisfy LSL < USL, got LSL = {lsl}, USL = {usl}")]
    LimitOrder {
        /// Lower specification limit given.
        lsl: f64,
        /// Upper specification limit given.
        usl: f64,
    },
    /// Confidence level outside the open interval (0, 1).
    #[error("confidence level must lie strictly between 0 and 1 (e.g. 0.95), got {0}")]
    Confidence(f64),
    /// No finite sample to compute a capability from.
    #[error("capability needs at least one finite sample, got none")]
    NoSamples,
    /// The moments and the sketch did not see the same samples.
    #[error(
        "the moments saw {moments} finite samples but the quantile sketch saw {sketch}; push \
         every sample into both"
    )]
    CountMismatch {
        /// Finite samples in the moments.
        moments: u64,
        /// Finite samples in the sketch.
        sketch: u64,
    },
    /// Out-of-specification counts larger than the sample.
    #[error(
        "{below} samples below LSL plus {above} above USL exceed the {n} samples seen; count \
         each finite sample at most once"
    )]
    OutOfSpecCounts {
        /// Samples counted below LSL.
        below: u64,
        /// Samples counted above USL.
        above: u64,
        /// Finite samples in the moments.
        n: u64,
    },
    /// An out-of-specification count given for a limit that is absent.
    #[error("{count} samples counted beyond the {name}, but no {name} was given")]
    CountWithoutLimit {
        /// "LSL" or "USL".
        name: &'static str,
        /// The count given.
        count: u64,
    },
}
