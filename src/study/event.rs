//! The rare event of a run and its estimate: the event a name asks for (`NAME`, `NAME:above`,
//! `NAME:below`, or by default the jam, else the first measure with a limit), estimated by a
//! rare-event method and cross-checked by the study's own Monte Carlo count of that event.

use super::rare::{
    EventSide, EventSpec, RareEvent, RareSettings, cross_check_monte_carlo, estimate,
};
use super::result::StudyResult;
use super::run::Study;
use crate::rare::RareError;

/// A rare event that cannot be named; the words are those of the `--event` option.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum EventError {
    /// `NAME:SIDE` with a side other than `above` or `below`.
    #[error("--event {given}: unknown side `{side}`; valid: NAME, NAME:above, NAME:below")]
    UnknownSide {
        /// The event as given.
        given: String,
        /// The side after the last `:`.
        side: String,
    },
    /// No name given, no coupled mechanism and no measure with a limit.
    #[error("no measure has a limit: give --event NAME")]
    NoDefault,
    /// No output of that name.
    #[error("--event: no output `{name}`; outputs: {outputs}")]
    NoOutput {
        /// The name asked for.
        name: String,
        /// Every output name, comma separated.
        outputs: String,
    },
    /// `NAME:above` of an output without an upper limit.
    #[error("--event {0}:above: the output has no upper limit (USL)")]
    NoUpper(String),
    /// `NAME:below` of an output without a lower limit.
    #[error("--event {0}:below: the output has no lower limit (LSL)")]
    NoLower(String),
    /// An output without any limit.
    #[error("--event {0}: the output has no specification limit to exceed")]
    NoLimit(String),
}

/// The rare event asked for: `NAME` (both limits the output has), `NAME:above` or
/// `NAME:below`; without a name the jam, or the first measure with a limit.
pub fn event_of(study: &Study, name: Option<&str>) -> Result<EventSpec, EventError> {
    let outs = study.outputs();
    let (name, side) = match name {
        Some(n) => match n.rsplit_once(':') {
            Some((base, s @ ("above" | "below"))) => (base.to_string(), Some(s)),
            Some((_, s)) => {
                return Err(EventError::UnknownSide {
                    given: n.to_string(),
                    side: s.to_string(),
                });
            }
            None => (n.to_string(), None),
        },
        None if let Some(c) = study.coupling => {
            let ev = c.jam_event(study.assembly.measures.len());
            (outs[ev.output].name.clone(), Some("above"))
        }
        None => (
            outs.iter()
                .find(|o| o.limits.usl().is_some() || o.limits.lsl().is_some())
                .map(|o| o.name.clone())
                .ok_or(EventError::NoDefault)?,
            None,
        ),
    };
    let Some(k) = outs.iter().position(|o| o.name == name) else {
        return Err(EventError::NoOutput {
            outputs: outs
                .iter()
                .map(|o| o.name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
            name,
        });
    };
    let l = &outs[k].limits;
    let (lower, upper) = match side {
        None => (l.lsl(), l.usl()),
        Some("above") => (
            None,
            Some(l.usl().ok_or_else(|| EventError::NoUpper(name.clone()))?),
        ),
        _ => (
            Some(l.lsl().ok_or_else(|| EventError::NoLower(name.clone()))?),
            None,
        ),
    };
    if lower.is_none() && upper.is_none() {
        return Err(EventError::NoLimit(name));
    }
    Ok(EventSpec {
        output: k,
        lower,
        upper,
    })
}

/// Estimates `event` with `settings`' method, cross-checks the estimate by the study's own
/// Monte Carlo count of the same event in `result`, and adds it to `result` (whose verdict is
/// judged again).
///
/// Errors: what [`estimate`] returns.
pub fn estimate_checked(
    study: &Study,
    result: &mut StudyResult,
    event: EventSpec,
    settings: RareSettings,
) -> Result<(), RareError> {
    let mut ev = estimate(study, event, settings)?;
    monte_carlo_check(result, &mut ev);
    result.set_rare_event(ev);
    Ok(())
}

/// Adds the study's own Monte Carlo count of the same event as a cross-check of `ev`.
fn monte_carlo_check(r: &StudyResult, ev: &mut RareEvent) {
    let summary = r
        .measures
        .iter()
        .find(|m| m.name == ev.output)
        .map(|m| &m.mc)
        .or_else(|| {
            let m = r.mechanism.as_ref()?;
            match ev.output.as_str() {
                "max_actuator_force" => Some(&m.max_force),
                crate::study::UTILISATION_OUTPUT => m.utilisation.as_ref(),
                _ => None,
            }
        });
    let Some(c) = summary.map(|s| &s.capability) else {
        return;
    };
    let ppm = match ev.side {
        EventSide::Above => &c.ppm_above_observed,
        EventSide::Below => &c.ppm_below_observed,
        EventSide::Outside => &c.ppm_total_observed,
    };
    if let Some(e) = ppm {
        let events = (e.value * 1e-6 * r.samples as f64).round() as u64;
        cross_check_monte_carlo(ev, events, r.samples, (e.lower * 1e-6, e.upper * 1e-6));
    }
}
