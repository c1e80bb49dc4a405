//! The plan of one run of a study: the samples, the seed, the shard and the rare event, checked
//! against the study (and the shard against the run's groups) before any sample is drawn. A [`RunPlan`] cannot be invalid: its fields
//! are private and [`RunPlan::new`] is the only way to one, so a wrong event name or a
//! combination that cannot run fails at once, not after the Monte Carlo. The command line
//! parses its arguments into a [`RunRequest`]; the plan runs the study ([`RunPlan::run`]) and
//! turns the result into the study result, the rare event and its Monte Carlo cross-check
//! included ([`RunPlan::finish`]).

use super::event::{EventError, estimate_checked, event_of};
use super::rare::{EventSpec, RareMethod, RareSettings};
use super::result::{StudyResult, Timing};
use super::run::{Provenance, Study, StudyError, finish};
use crate::montecarlo::{McError, Observer, Partial, Shard, Sink};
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
    /// Samples, batch layout or shard that the Monte Carlo refuses.
    #[error(transparent)]
    MonteCarlo(#[from] McError),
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
        // The Monte Carlo's own checks of the sample count and the shard, before any sample.
        study.settings(samples, seed).check(request.shard)?;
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The shipped force-only jam model (its `[study]` samples and seed).
    fn file() -> crate::input::AssemblyFile {
        let p =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assemblies/force_only_jam.toml");
        crate::input::load(&p).expect("the shipped file")
    }

    #[test]
    fn a_plan_is_refused_for_what_the_run_would_refuse() {
        let f = file();
        let asm = f.assembly.as_ref().unwrap();
        let study = Study::new(asm, f.coupling.as_ref()).unwrap();
        let plan = |r: RunRequest| RunPlan::new(&study, r);
        // The file's defaults where the request gives none.
        let p = plan(RunRequest::default()).unwrap();
        assert_eq!((p.samples(), p.seed()), (asm.study.samples, asm.study.seed));
        assert_eq!(p.shard(), None);
        let too_many = crate::montecarlo::MAX_SAMPLES + 1;
        for (r, want) in [
            (
                RunRequest {
                    samples: Some(0),
                    ..RunRequest::default()
                },
                PlanError::MonteCarlo(McError::NoSamples),
            ),
            (
                RunRequest {
                    samples: Some(too_many),
                    ..RunRequest::default()
                },
                PlanError::MonteCarlo(McError::TooManySamples(too_many)),
            ),
            // 1000 samples are one group of 65536: it makes one shard, not two.
            (
                RunRequest {
                    samples: Some(1000),
                    shard: Some(Shard { index: 0, count: 2 }),
                    ..RunRequest::default()
                },
                PlanError::MonteCarlo(McError::TooManyShards {
                    count: 2,
                    groups: 1,
                    group_samples: 65536,
                }),
            ),
            (
                RunRequest {
                    shard: Some(Shard { index: 0, count: 1 }),
                    method: Some(RareMethod::SubsetSimulation),
                    ..RunRequest::default()
                },
                PlanError::RareOnShard("subset"),
            ),
            (
                RunRequest {
                    event: Some("max_actuator_force"),
                    ..RunRequest::default()
                },
                PlanError::EventWithoutMethod,
            ),
        ] {
            assert_eq!(plan(r).unwrap_err(), want);
        }
        // An unknown event is refused with the event's own error.
        let e = plan(RunRequest {
            method: Some(RareMethod::ImportanceSampling),
            event: Some("no_such_output"),
            ..RunRequest::default()
        })
        .unwrap_err();
        assert!(
            matches!(e, PlanError::Event(EventError::NoOutput { .. })),
            "{e}"
        );
        // A shard the run makes is planned.
        let p = plan(RunRequest {
            samples: Some(200_000),
            shard: Some(Shard { index: 3, count: 4 }),
            ..RunRequest::default()
        })
        .unwrap();
        assert_eq!(p.shard(), Some(Shard { index: 3, count: 4 }));
    }
}
