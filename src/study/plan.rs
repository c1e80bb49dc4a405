//! The plan of one run of a study: the samples, the seed, the shard and the rare event, checked
//! against the study before any sample is drawn. A [`RunPlan`] cannot be invalid: its fields
//! are private and [`RunPlan::new`] is the only way to one, so a wrong event name or a
//! combination that cannot run fails at once, not after the Monte Carlo. The command line
//! parses its arguments into a [`RunRequest`]; the plan runs the study ([`RunPlan::run`]) and
//! turns the result into the study result, the rare event and its Monte Carlo cross-check
//! included ([`RunPlan::finish`]).

use super::event::{EventError, estimate_checked, event_of};
use super::rare::{EventSpec, RareMethod, RareSettings};
use super::result::{StudyResult, Timing};
use super::run::{Provenance, Study, StudyError, finish};
use crate::montecarlo::{MAX_SAMPLES, Observer, Partial, Shard, Sink};
use crate::rare::RareError;

/// What a run asks for, as parsed: every field optional but the method.
#[derive(Debug, Clone, Default)]
pub struct RunRequest<'a> {
    /// Monte Carlo samples (default: the file's).
    pub samples: Option<u64>,
    /// Seed (default: the file's).
    pub seed: Option<u64>,
    /// One shard of the run (0-based index) instead of the whole.
    pub shard: Option<Shard>,
    /// A rare-event method to estimate the event with, besides the Monte Carlo.
    pub method: Option<RareMethod>,
    /// The rare event (`NAME`, `NAME:above`, `NAME:below`; default the jam).
    pub event: Option<&'a str>,
}

/// Why a run cannot be planned; the words are those of the command line's options.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// A sample count outside 1..=MAX_SAMPLES.
    #[error(
        "--samples {0}: a run takes 1 to 10^12 = {MAX_SAMPLES} samples (about 12 days at 10^6 \
         samples/s)"
    )]
    Samples(u64),
    /// A rare-event method on a shard.
    #[error(
        "--method {0} estimates a rare event on the whole run; a --shard task cannot (drop \
         --method from the shards, or run the study whole)"
    )]
    RareOnShard(&'static str),
    /// An event without a method.
    #[error(
        "--event names the event of a rare-event estimate: give --method is or --method subset \
         with it"
    )]
    EventWithoutMethod,
    /// The event cannot be named.
    #[error(transparent)]
    Event(#[from] EventError),
}

/// Why a planned run failed.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The Monte Carlo or its summary.
    #[error(transparent)]
    Study(#[from] StudyError),
    /// The rare-event estimate.
    #[error(transparent)]
    Rare(#[from] RareError),
}

/// A rare-event estimate the run makes: the event and the method's settings.
#[derive(Debug, Clone, Copy)]
struct RarePlan {
    event: EventSpec,
    settings: RareSettings,
}

/// A valid plan of one run of `study` (see the module documentation).
#[derive(Debug, Clone)]
pub struct RunPlan {
    samples: u64,
    seed: u64,
    shard: Option<Shard>,
    rare: Option<RarePlan>,
}

impl RunPlan {
    /// The plan of `request` on `study`, the file's samples and seed where the request gives
    /// none.
    pub fn new(study: &Study, request: RunRequest) -> Result<RunPlan, PlanError> {
        let asm = study.assembly;
        let samples = request.samples.unwrap_or(asm.study.samples);
        let seed = request.seed.unwrap_or(asm.study.seed);
        if samples == 0 || samples > MAX_SAMPLES {
            return Err(PlanError::Samples(samples));
        }
        let rare = match request.method {
            Some(method) if request.shard.is_some() => {
                return Err(PlanError::RareOnShard(method.name()));
            }
            Some(method) => Some(RarePlan {
                event: event_of(study, request.event)?,
                settings: RareSettings {
                    method,
                    seed,
                    confidence: asm.study.confidence,
                },
            }),
            None if request.event.is_some() => return Err(PlanError::EventWithoutMethod),
            None => None,
        };
        Ok(RunPlan {
            samples,
            seed,
            shard: request.shard,
            rare,
        })
    }

    /// Monte Carlo samples of the whole run.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Seed of every random stream.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The shard this run is, if it is one.
    pub fn shard(&self) -> Option<Shard> {
        self.shard
    }

    /// Runs the Monte Carlo of the plan (its shard, if it is one), rows of every sample's
    /// outputs to `sink` if given.
    pub fn run(
        &self,
        study: &Study,
        sink: Option<Sink<'_>>,
        observer: &dyn Observer,
    ) -> Result<Partial, StudyError> {
        study.run(self.samples, self.seed, self.shard, sink, observer)
    }

    /// The study result of a whole run's `partial`, with the plan's rare-event estimate and its
    /// cross-check by the run's own count of the same event.
    pub fn finish(
        &self,
        study: &Study,
        partial: &Partial,
        provenance: Provenance,
        timing: Timing,
    ) -> Result<StudyResult, RunError> {
        let confidence = study.assembly.study.confidence;
        let mut result = finish(study, partial, confidence, provenance, timing)?;
        if let Some(r) = &self.rare {
            estimate_checked(study, &mut result, r.event, r.settings)?;
        }
        Ok(result)
    }
}
