//! The verdict of a study as one value: the jam probability against `[study] jam_target`, the
//! worst capability against the Cpk target, the roller with the largest pretension (a
//! designed-in interference judged against its own clearance band, not rated against 0) and the
//! actuator force's margin to its limit. Each part carries its status and the sentence that
//! states it; the terminal, `summary.json` and `report.html` all print that sentence, so the
//! three say the same words.
//!
//! Rules:
//! - jam: met when the interval's upper bound is at or below the target, not met when its lower
//!   bound is above it, inconclusive when the interval contains the target. The interval is the
//!   Monte Carlo count's Clopper-Pearson interval, or a converged rare-event estimate's when the
//!   run made one of the jam (its own interval, cross-checked by the Monte Carlo count).
//! - a measure is judged when it has a specification limit, or when it is the interference
//!   measure of a roller whose pretension is not designed in (rated one-sided against 0, a
//!   roller larger than its gap). It fails when its Cpk is below [`CPK_TARGET`], or, without a
//!   Cpk (zero sigma), when any sample is outside its limits. The worst measure is one outside
//!   its limits without a Cpk, else the one with the lowest Cpk.
//! - a pretension is designed in when its systematic part (the interference with every input at
//!   its mean) is positive: the assembly builds it in and no tightening removes it, so its
//!   interference measure is a fact of the design (the force solver carries it as a preload
//!   when it takes the roller's fit), not a characteristic outside a limit. It is judged by its
//!   own clearance band (`clearance_lsl`/`clearance_usl`, the `NAME.clearance` measure).

use crate::montecarlo::OutputSummary;
pub use crate::study::result::{
    CPK_TARGET, CapabilityVerdict, ForceVerdict, JamBasis, JamVerdict, Judgement,
    PretensionVerdict, Status, Verdict,
};
use crate::study::result::{MeasureResult, PretensionResult, StudyResult};

/// Status of a probability interval (low, high) against a target: met when the upper bound is
/// at or below it, not met when the lower bound is above it, else inconclusive.
pub fn against_target(lower: f64, upper: f64, target: f64) -> Status {
    if upper <= target {
        Status::Met
    } else if lower > target {
        Status::NotMet
    } else {
        Status::Inconclusive
    }
}

/// How a measure with the given rating fares (see the module rules).
pub fn judge(summary: &OutputSummary, rated: bool) -> Judgement {
    if !rated {
        return Judgement::NoLimits;
    }
    let c = &summary.capability;
    match c.cpk.as_ref().filter(|e| e.value.is_finite()) {
        Some(e) if e.value >= CPK_TARGET => Judgement::Capable,
        Some(_) => Judgement::BelowTarget,
        None if c.n == 0 => Judgement::NoSamples,
        None if summary.below_lsl + summary.above_usl > 0 => Judgement::ConstantOutside,
        None => Judgement::ConstantWithin,
    }
}

/// A probability in three significant digits (`3.85e-4`), `0` for zero.
pub fn probability_text(p: f64) -> String {
    if p == 0.0 {
        "0".to_string()
    } else {
        format!("{p:.2e}")
    }
}

/// Whether a pretension is designed in: an interference with every input at its mean.
pub fn designed_in(p: &PretensionResult) -> bool {
    p.systematic_m > 0.0
}

impl Verdict {
    /// The verdict of a study result (with its rare-event estimate, if any).
    pub fn of(r: &StudyResult) -> Verdict {
        let capability = capability(r);
        Verdict {
            jam: jam(r),
            pretension: pretension(r, &capability),
            force: force(r),
            capability,
        }
    }
}

fn percent(confidence: f64) -> String {
    format!("{:.0} %", confidence * 100.0)
}

fn jam(r: &StudyResult) -> Option<JamVerdict> {
    let m = r.mechanism.as_ref()?;
    let conf = percent(r.confidence);
    // The rare-event estimate of the jam, when the run made one.
    let (jam_output, jam_upper) = m.jam_output();
    let rare = r.rare_event.as_ref().filter(|e| {
        e.output == jam_output
            && e.lower.is_none()
            && e.upper == Some(jam_upper)
            && e.result.status == crate::rare::EstimateStatus::Converged
    });
    let (basis, probability, source) = match rare {
        Some(e) => (
            JamBasis::RareEvent,
            Some((e.result.probability, e.result.ci_low, e.result.ci_high)),
            "rare-event estimate,".to_string(),
        ),
        None => (
            JamBasis::MonteCarlo,
            m.jam
                .probability
                .as_ref()
                .map(|p| (p.value, p.lower, p.upper)),
            format!("{} of {} samples,", m.jam.events, m.jam.trials),
        ),
    };
    let target = r.jam_target;
    let Some((p, lo, hi)) = probability else {
        return Some(JamVerdict {
            status: Status::NotJudged,
            basis,
            probability,
            target,
            words: format!("not available: no sample solved ({} samples)", m.jam.trials),
        });
    };
    let estimate = format!(
        "{} ({source} {conf} interval [{}, {}])",
        probability_text(p),
        probability_text(lo),
        probability_text(hi)
    );
    let (status, judged) = match target {
        None => (
            Status::NotJudged,
            "no target set ([study] jam_target): not judged".to_string(),
        ),
        Some(t) => {
            let s = against_target(lo, hi, t);
            let words = match s {
                Status::Met => format!("target {t:e} met: the upper bound is at or below it"),
                Status::NotMet => format!("target {t:e} NOT met: the lower bound is above it"),
                _ => format!(
                    "target {t:e} inconclusive: the interval contains it; run more samples or a \
                     rare-event estimate (--method is)"
                ),
            };
            (s, words)
        }
    };
    Some(JamVerdict {
        status,
        basis,
        probability,
        target,
        words: format!("{estimate}; {judged}"),
    })
}

/// Whether measure `i` is the interference measure of a roller, and whether that roller's
/// pretension is designed in.
fn interference_of(r: &StudyResult, i: usize) -> Option<&PretensionResult> {
    r.pretension.iter().find(|p| p.interference_measure == i)
}

fn has_limits(m: &MeasureResult) -> bool {
    m.lsl.is_some() || m.usl.is_some()
}

fn capability(r: &StudyResult) -> CapabilityVerdict {
    let measures: Vec<Judgement> = r
        .measures
        .iter()
        .enumerate()
        .map(|(i, m)| match interference_of(r, i) {
            Some(p) if designed_in(p) && !has_limits(m) => Judgement::DesignedIn,
            Some(_) => judge(&m.mc, true),
            None => judge(&m.mc, has_limits(m)),
        })
        .collect();
    let failing: Vec<String> = measures
        .iter()
        .zip(&r.measures)
        .filter(|(j, _)| j.fails())
        .map(|(_, m)| m.name.clone())
        .collect();
    let judged = measures.iter().filter(|j| j.judged()).count();
    let cpk = |i: usize| {
        r.measures[i]
            .mc
            .capability
            .cpk
            .as_ref()
            .filter(|e| e.value.is_finite())
            .map(|e| (e.value, e.lower, e.upper))
    };
    let worst = measures
        .iter()
        .position(|j| *j == Judgement::ConstantOutside)
        .or_else(|| {
            (0..measures.len())
                .filter(|&i| matches!(measures[i], Judgement::Capable | Judgement::BelowTarget))
                .filter_map(|i| cpk(i).map(|c| (i, c.0)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(i, _)| i)
        })
        .or_else(|| {
            measures
                .iter()
                .position(|j| *j == Judgement::ConstantWithin)
        });
    let conf = percent(r.confidence);
    let target = CPK_TARGET;
    let status = match worst {
        None => Status::NotJudged,
        Some(_) if failing.is_empty() => Status::Met,
        Some(_) => Status::NotMet,
    };
    let verdict = match status {
        Status::Met => format!("target {target:.2} met"),
        _ => format!("target {target:.2} NOT met"),
    };
    let also = if failing.len() > 1 {
        format!(
            "; {} of {judged} judged measures below it: {}",
            failing.len(),
            failing.join(", ")
        )
    } else {
        String::new()
    };
    let words = match worst {
        None => "no measure with specification limits: not judged".to_string(),
        Some(i) => {
            let m = &r.measures[i];
            let c = &m.mc;
            match measures[i] {
                Judgement::ConstantOutside => format!(
                    "{} has zero sigma (no Cpk) and {} of {} samples outside its limits; \
                     {verdict}{also}",
                    m.name,
                    c.below_lsl + c.above_usl,
                    c.capability.n
                ),
                Judgement::ConstantWithin => format!(
                    "{} has zero sigma (no Cpk), every sample within its limits; {verdict}",
                    m.name
                ),
                _ => {
                    let (v, lo, hi) = cpk(i).unwrap_or((f64::NAN, f64::NAN, f64::NAN));
                    format!(
                        "{} Cpk {v:.2}, {conf} interval [{lo:.2}, {hi:.2}]; {verdict}{also}",
                        m.name
                    )
                }
            }
        }
    };
    CapabilityVerdict {
        status,
        target,
        worst_cpk: worst.and_then(cpk),
        worst,
        measures,
        failing,
        judged,
        words,
    }
}

fn mm(x: f64) -> String {
    let s = format!("{:.3}", x * 1e3);
    match s.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
        _ => s,
    }
}

fn pretension(r: &StudyResult, cap: &CapabilityVerdict) -> Option<PretensionVerdict> {
    let (k, p) = r
        .pretension
        .iter()
        .enumerate()
        .filter(|(_, p)| p.pretension_m.is_finite())
        .max_by(|a, b| a.1.pretension_m.total_cmp(&b.1.pretension_m))?;
    let designed = designed_in(p);
    let solver = match p.solver_roller {
        Some(_) => ", carried by the force solver as a preload",
        None => "",
    };
    let judged_words = |i: usize, what: &str| -> (Status, String) {
        let m = &r.measures[i];
        let j = cap.measures.get(i).copied().unwrap_or(Judgement::NoLimits);
        let cpk = m.mc.capability.cpk.as_ref().filter(|e| e.value.is_finite());
        let status = if j.fails() {
            Status::NotMet
        } else if j.judged() {
            Status::Met
        } else {
            Status::NotJudged
        };
        let met = match status {
            Status::Met => "met",
            Status::NotMet => "NOT met",
            _ => "not judged",
        };
        let figure = match (cpk, j) {
            (Some(e), _) => format!("Cpk {:.2}", e.value),
            (None, Judgement::ConstantOutside) => "zero sigma, outside".to_string(),
            (None, Judgement::ConstantWithin) => "zero sigma, within".to_string(),
            _ => "no Cpk".to_string(),
        };
        (status, format!("{what}: {figure}, {met}"))
    };
    let (status, judged) = if designed {
        let name = format!("{}.clearance", p.name);
        match r
            .measures
            .iter()
            .position(|m| m.name == name && has_limits(m))
        {
            Some(i) => {
                let m = &r.measures[i];
                let band = match (m.lsl, m.usl) {
                    (Some(l), Some(u)) => format!("{} to {} mm", mm(l), mm(u)),
                    (Some(l), None) => format!("at least {} mm", mm(l)),
                    (None, Some(u)) => format!("at most {} mm", mm(u)),
                    (None, None) => String::new(),
                };
                judged_words(i, &format!("its clearance band {band}"))
            }
            None => (
                Status::NotJudged,
                "no clearance band set (clearance_lsl, clearance_usl): not judged".to_string(),
            ),
        }
    } else {
        judged_words(p.interference_measure, "its interference against 0")
    };
    let (pi, lo, hi) = p.interference_probability;
    let what = if designed {
        format!(
            "{} mm interference, designed in (systematic {} mm{solver})",
            mm(p.pretension_m),
            mm(p.systematic_m)
        )
    } else if p.pretension_m > 0.0 {
        format!(
            "{} mm interference from the tolerances (systematic {} mm), P(interference) {} [{}, {}]",
            mm(p.pretension_m),
            mm(p.systematic_m),
            probability_text(pi),
            probability_text(lo),
            probability_text(hi)
        )
    } else {
        format!(
            "{} mm: a clearance, the smallest roller always fits",
            mm(p.pretension_m)
        )
    };
    Some(PretensionVerdict {
        roller: k,
        pretension_m: p.pretension_m,
        systematic_m: p.systematic_m,
        designed_in: designed,
        status,
        words: format!("{} {what}; {judged}", p.name),
    })
}

fn force(r: &StudyResult) -> Option<ForceVerdict> {
    let m = r.mechanism.as_ref()?;
    if m.own_limits() {
        return Some(own_limits_force(m));
    }
    let q = m.max_force.capability.q99865;
    let margin = m.actuator_limit_n - q;
    let driver = m
        .force_contributions
        .contributors
        .first()
        .map(|c| (c.source.clone(), c.variance_share));
    let driven = driver
        .as_ref()
        .map(|(s, v)| format!("; driven by {s} ({:.1} % of its HLM variance)", v * 100.0))
        .unwrap_or_default();
    let side = if margin >= 0.0 { "below" } else { "above" };
    Some(ForceVerdict {
        limit_n: m.actuator_limit_n,
        q99865_n: q,
        margin_n: margin,
        driver,
        words: format!(
            "99.865 % quantile {:.3} kN, {:.3} kN {side} the limit {:.3} kN{driven}",
            q / 1e3,
            margin.abs() / 1e3,
            m.actuator_limit_n / 1e3
        ),
    })
}

/// Actuators with limits of their own: the actuator with the smallest margin between its limit
/// and the 99.865 % quantile of its own largest force.
fn own_limits_force(m: &crate::study::result::MechanismResult) -> ForceVerdict {
    let (a, q, margin) = m
        .actuator_max
        .iter()
        .enumerate()
        .map(|(a, o)| {
            let q = o.capability.q99865;
            (a, q, m.limit_of(a) - q)
        })
        .min_by(|x, y| x.2.total_cmp(&y.2))
        .unwrap_or((0, f64::NAN, f64::NAN));
    let limit = m.limit_of(a);
    let side = if margin >= 0.0 { "below" } else { "above" };
    let name = m.actuator_dofs.get(a).map_or_else(
        || format!("actuator {}", a + 1),
        |d| format!("actuator {} ({d})", a + 1),
    );
    let utilisation = m
        .utilisation
        .as_ref()
        .map(|u| format!("; utilisation at 99.865 % {:.3}", u.capability.q99865))
        .unwrap_or_default();
    ForceVerdict {
        limit_n: limit,
        q99865_n: q,
        margin_n: margin,
        driver: None,
        words: format!(
            "smallest margin on {name}: 99.865 % quantile {:.3} kN, {:.3} kN {side} its own limit {:.3} kN{utilisation}",
            q / 1e3,
            margin.abs() / 1e3,
            limit / 1e3
        ),
    }
}

impl StudyResult {
    /// Adds a rare-event estimate and judges the verdict again (a converged estimate of the
    /// jam is what the jam verdict is judged on).
    pub fn set_rare_event(&mut self, ev: crate::study::result::RareEvent) {
        self.rare_event = Some(ev);
        self.verdict = Verdict::of(self);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stats::clopper_pearson;

    #[test]
    fn a_jam_interval_is_judged_by_its_bounds() {
        // Clopper-Pearson 95 % of 7 in 6000 is about [4.69e-4, 2.40e-3] (the beta quantiles):
        // it contains 1e-3, so neither met nor failed.
        let (lo, hi) = clopper_pearson(7, 6000, 0.95);
        assert!((lo - 4.69e-4).abs() < 1e-6 && (hi - 2.40e-3).abs() < 1e-5);
        assert_eq!(against_target(lo, hi, 1e-3), Status::Inconclusive);
        // 0 of 6000: the upper bound is 1 - 0.025^(1/6000) = 6.15e-4 < 1e-3.
        let (lo, hi) = clopper_pearson(0, 6000, 0.95);
        assert!((hi - (1.0 - 0.025f64.powf(1.0 / 6000.0))).abs() < 1e-9);
        assert_eq!(against_target(lo, hi, 1e-3), Status::Met);
        // 30 of 6000 = 5e-3: the lower bound (about 3.4e-3) is above 1e-3.
        let (lo, hi) = clopper_pearson(30, 6000, 0.95);
        assert!(lo > 3e-3);
        assert_eq!(against_target(lo, hi, 1e-3), Status::NotMet);
        // On the bound: met.
        assert_eq!(against_target(0.0, 1e-3, 1e-3), Status::Met);
    }
}
