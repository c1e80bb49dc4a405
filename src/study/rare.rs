//! Rare-event estimation on the study model: the jam event of the coupled model, or a measure
//! beyond a specification limit, as a limit state in standard normal space (each input driven
//! through its inverse CDF, `Assembly::set_from_standard_normal`).

use super::run::Study;
use crate::rare::{
    ImportanceOptions, LimitState, RareError, RareEventResult, SubsetOptions, importance_sampling,
    subset_simulation,
};

/// A rare-event method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RareMethod {
    /// FORM design point(s), then importance sampling around them.
    ImportanceSampling,
    /// Subset simulation (Au & Beck).
    SubsetSimulation,
}

/// An event "output above (or below) a threshold" of the study model.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RareEvent {
    /// Output name (a measure, or `max_actuator_force` for the jam).
    pub output: String,
    /// Threshold, SI.
    pub threshold: f64,
    /// True: the event is output > threshold; false: output < threshold.
    pub above: bool,
    /// Method.
    pub method: RareMethod,
    /// The estimate with its CoV and interval.
    pub result: RareEventResult,
}

struct EventLimitState<'s, 'a> {
    study: &'s Study<'a>,
    output: usize,
    threshold: f64,
    above: bool,
}

impl LimitState for EventLimitState<'_, '_> {
    fn dim(&self) -> usize {
        self.study.assembly.inputs.len()
    }

    fn margin(&self, u: &[f64]) -> f64 {
        let model = self.study.model();
        let mut scratch = self.study.assembly.scratch();
        self.study
            .assembly
            .set_from_standard_normal(u, &mut scratch);
        let mut out = vec![0.0; model.output_count()];
        model.evaluate(&mut scratch, &mut out);
        let v = out[self.output];
        if !v.is_finite() {
            // A degenerate sample cannot be assembled: count it as failed.
            return -1.0;
        }
        // Scaled so the margin is O(1) for FORM's tolerances.
        let scale = self.threshold.abs().max(1e-300);
        if self.above {
            (self.threshold - v) / scale
        } else {
            (v - self.threshold) / scale
        }
    }
}

/// Estimate P(output beyond threshold) with a rare-event method.
pub fn estimate(
    study: &Study,
    output: usize,
    threshold: f64,
    above: bool,
    method: RareMethod,
    seed: u64,
    confidence: f64,
) -> Result<RareEvent, RareError> {
    let ls = EventLimitState {
        study,
        output,
        threshold,
        above,
    };
    let result = match method {
        RareMethod::ImportanceSampling => {
            let mut o = ImportanceOptions {
                seed,
                confidence,
                ..ImportanceOptions::default()
            };
            // Mirror design points are searched from -u*; the axis starts cost 4 d^2
            // evaluations, too many for a model with hundreds of inputs.
            o.form.axis_starts = false;
            importance_sampling(&ls, &o)?
        }
        RareMethod::SubsetSimulation => {
            let o = SubsetOptions {
                seed,
                confidence,
                ..SubsetOptions::default()
            };
            subset_simulation(&ls, &o)?
        }
    };
    Ok(RareEvent {
        output: study.outputs()[output].name.clone(),
        threshold,
        above,
        method,
        result,
    })
}
