//! Rare-event estimation on the study model: the jam event of the coupled model, or a measure
//! outside its specification (either side, or one), as a limit state in standard normal space
//! (each input driven through its inverse CDF, `Assembly::set_from_standard_normal`).
//!
//! Both methods are cross-checked: importance sampling against its pilot subset simulation,
//! subset simulation against importance sampling around the design points FORM finds from its
//! failing samples ([`crate::rare::subset_simulation_checked`]); [`cross_check_monte_carlo`]
//! adds the study's own Monte Carlo count. Every design point is reported with its beta, its
//! share of the probability and its direction in the named inputs.

use super::run::Study;
use crate::rare::{
    CrossCheck, ImportanceOptions, LimitState, RareError, SubsetOptions, importance_sampling,
    subset_simulation_checked,
};

pub use super::result::{
    EventSide, EventSpec, InputDirection, MONTE_CARLO_ONLY, NamedDesignPoint, RareEvent, RareMethod,
};

struct EventLimitState<'s, 'a> {
    study: &'s Study<'a>,
    event: EventSpec,
    scale: f64,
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
        let v = out[self.event.output];
        if !v.is_finite() {
            // A degenerate sample cannot be assembled: count it as failed.
            return -1.0;
        }
        let up = self.event.upper.map_or(f64::INFINITY, |t| t - v);
        let lo = self.event.lower.map_or(f64::INFINITY, |t| v - t);
        up.min(lo) / self.scale
    }
}

/// Settings of a rare-event estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RareSettings {
    /// Method.
    pub method: RareMethod,
    /// Seed of every stream.
    pub seed: u64,
    /// Two-sided confidence level of the intervals.
    pub confidence: f64,
}

/// Estimate P(event) with a rare-event method (cross-checked, see the module documentation).
///
/// Errors: an event without limits, or what the estimators return ([`RareError`]).
pub fn estimate(
    study: &Study,
    event: EventSpec,
    settings: RareSettings,
) -> Result<RareEvent, RareError> {
    let side = event.side().ok_or(RareError::InvalidOption {
        name: "event",
        value: f64::NAN,
        valid: "an event with a lower limit, an upper limit or both",
    })?;
    // Margins in units of the half-width of the specification (two-sided) or of the limit
    // (one-sided; 1 when it is 0), so that they are O(1).
    let scale = match (event.lower, event.upper) {
        (Some(l), Some(u)) if u > l => 0.5 * (u - l),
        (Some(t), None) | (None, Some(t)) if t != 0.0 => t.abs(),
        _ => 1.0,
    };
    let ls = EventLimitState {
        study,
        event,
        scale,
    };
    let is_opts = ImportanceOptions {
        seed: settings.seed,
        confidence: settings.confidence,
        ..ImportanceOptions::default()
    };
    let result = match settings.method {
        RareMethod::ImportanceSampling => importance_sampling(&ls, &is_opts)?,
        RareMethod::SubsetSimulation => {
            let o = SubsetOptions {
                seed: settings.seed,
                confidence: settings.confidence,
                ..SubsetOptions::default()
            };
            // The cross-check's importance sampling needs fewer samples than a main estimate.
            let check = ImportanceOptions {
                samples: 4_000,
                ..is_opts
            };
            subset_simulation_checked(&ls, &o, &check)?
        }
    };
    let names: Vec<&str> = study
        .assembly
        .inputs
        .iter()
        .map(|i| i.name.as_str())
        .collect();
    let mut design_points: Vec<NamedDesignPoint> = result
        .design_points
        .iter()
        .map(|p| {
            let mut direction: Vec<InputDirection> = p
                .alpha
                .iter()
                .zip(&p.u)
                .enumerate()
                .filter(|(_, (a, _))| **a * **a >= 1e-3)
                .map(|(i, (a, u))| InputDirection {
                    input: names[i].to_string(),
                    alpha: *a,
                    u: *u,
                })
                .collect();
            direction.sort_by(|a, b| b.alpha.abs().total_cmp(&a.alpha.abs()));
            NamedDesignPoint {
                beta: p.beta,
                form_probability: crate::rare::normal_cdf(-p.beta),
                probability_share: p.probability_share,
                direction,
            }
        })
        .collect();
    // Most probable first: by share when sampled, else by beta.
    design_points.sort_by(|a, b| {
        b.probability_share
            .unwrap_or(0.0)
            .total_cmp(&a.probability_share.unwrap_or(0.0))
            .then(a.beta.total_cmp(&b.beta))
    });
    Ok(RareEvent {
        output: study.outputs()[event.output].name.clone(),
        side,
        lower: event.lower,
        upper: event.upper,
        method: settings.method,
        design_points,
        result,
    })
}

/// Cross-checks `ev` against the plain Monte Carlo count of the same event: `events` of
/// `trials` samples, Clopper-Pearson interval `[lo, hi]` at the estimate's confidence. When
/// the intervals do not overlap the status becomes `not_converged` (see
/// [`RareEventResult::add_cross_check`]).
pub fn cross_check_monte_carlo(ev: &mut RareEvent, events: u64, trials: u64, (lo, hi): (f64, f64)) {
    if trials == 0 {
        return;
    }
    let p = events as f64 / trials as f64;
    let check = CrossCheck::new("monte_carlo", p, (lo, hi), None, trials, &ev.result);
    ev.result.add_cross_check(check);
}
