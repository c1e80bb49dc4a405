//! The parallel, reproducible Monte Carlo runner, generic over a [`SampleModel`].
//!
//! [`run`] samples a model and returns a [`Partial`]: mergeable statistics of every output
//! (moments, quantile sketch, exact out-of-specification counts and, with an event output such as
//! "jammed", the event probability and the event-conditional statistics). [`merge`] combines the
//! partials of shards run on different machines; [`summarize`] turns a complete partial into a
//! [`RunSummary`] of plain data for the reports.
//!
//! # The merge tree
//!
//! Results are a function of the [`RunSettings`] only, never of the thread count or of the shard
//! split:
//!
//! - samples are cut into batches of `batch_size`; batch b (0-based) draws from
//!   `ChaCha8Rng::seed_from_u64(seed)` on stream b ([`batch_rng`]) and its samples are pushed in
//!   order into per-batch [`Moments`](crate::stats::Moments);
//! - batches form groups of `group_batches` consecutive batches; within a group the batch
//!   moments are merged in batch order (and each batch is one subgroup of the pooled within
//!   sigma); the partial stores one entry per group;
//! - totals are the group entries folded in group order, formed only by [`summarize`];
//! - shard i of n runs the groups [⌊i·G/n⌋, ⌊(i+1)·G/n⌋) of the G groups, so [`merge`] only
//!   concatenates the group lists;
//! - the quantile sketches and all counts merge by integer addition, exact in any order.
//!
//! Rayon runs the batches of a wave (16 batches per thread, 4 when a sink takes the rows) in
//! parallel; their results are merged on the calling thread in batch order, and nothing is kept
//! per batch beyond the wave. Each rayon worker fills its own quantile sketches and limit
//! counts for the whole run; they are summed into the partial at the end.
//!
//! Never here: printing, files, panics on bad input.
//!
//! ```
//! use flapstack::montecarlo::{NoObserver, OutputSpec, RunSettings, SampleModel, run, summarize};
//! use flapstack::stats::SpecLimits;
//! use rand::RngExt;
//! use rand::rngs::ChaCha8Rng;
//!
//! /// One uniform deviate on [0, 1).
//! struct Uniform;
//! impl SampleModel for Uniform {
//!     type Scratch = ();
//!     fn outputs(&self) -> usize { 1 }
//!     fn scratch(&self) {}
//!     fn sample(&self, rng: &mut ChaCha8Rng, _: &mut (), out: &mut [f64]) {
//!         out[0] = rng.random::<f64>();
//!     }
//! }
//! let spec = OutputSpec { name: "u".into(), reference: 0.5, limits: SpecLimits::none() };
//! let partial = run(&Uniform, &[spec], &RunSettings::new(1, 20_000), None, None, &NoObserver)
//!     .unwrap();
//! let summary = summarize(&partial, 0.95).unwrap();
//! let c = &summary.outputs[0].capability;
//! // Mean 1/2 and sigma sqrt(1/12) = 0.288675, within 4 Monte Carlo standard errors.
//! assert!((c.mean - 0.5).abs() < 4.0 * c.se_mean);
//! assert!((c.sigma_overall - 0.288675).abs() < 4.0 * c.se_sigma);
//! ```

mod comoment;
mod error;
mod partial;
mod runner;
mod settings;
mod summary;
#[cfg(test)]
mod tests;

pub use comoment::CoMoment;
pub use error::McError;
pub use partial::{Partial, merge, merge_named};
pub use runner::{CHUNK, NoObserver, Observer, SampleModel, Sink, run};
pub use settings::{
    DEFAULT_BATCH_SIZE, DEFAULT_GROUP_BATCHES, MAX_SAMPLES, OutputSpec, RunSettings, Shard,
    batch_rng,
};
pub use summary::{EventRelation, EventSummary, OutputSummary, RunSummary, summarize};

pub(crate) use settings::Layout;
