//! Sections 1 and 2 of the report: the verdict (with what drives the actuator force) and the
//! study (provenance, assumptions, the measured inputs, the rare-event estimate's details).

use super::*;

/// Section 1.
#[derive(Serialize)]
pub(super) struct Header {
    pub(super) assembly: String,
    pub(super) description: String,
    pub(super) fingerprint: String,
    pub(super) version: String,
    pub(super) seed: String,
    pub(super) samples: String,
    pub(super) method: String,
    pub(super) confidence: String,
    pub(super) tolerance_scale: String,
    pub(super) date: String,
    pub(super) run_time: String,
    pub(super) throughput: String,
    pub(super) assumptions: Vec<String>,
    /// Inputs drawn from measured data, one row each.
    pub(super) measured: Vec<MeasuredRow>,
    /// Input warnings (to act on), shown open.
    pub(super) warnings: Vec<String>,
    /// Input notes (facts about the input), collapsed.
    pub(super) notes: Vec<String>,
    /// Samples left out of some outputs' statistics, and why.
    pub(super) left_out: Vec<String>,
}

/// An input drawn from measured data, in the data's unit.
#[derive(Serialize)]
pub(super) struct MeasuredRow {
    pub(super) input: String,
    pub(super) source: String,
    pub(super) unit: String,
    pub(super) n: String,
    pub(super) mean: String,
    pub(super) sigma: String,
    pub(super) fit: String,
    pub(super) anderson_darling: String,
}

impl MeasuredRow {
    pub(super) fn of(m: &crate::study::result::MeasuredInput) -> MeasuredRow {
        let d = &m.data;
        MeasuredRow {
            input: m.input.clone(),
            source: d.origin.clone(),
            unit: d.unit.clone(),
            n: d.n.to_string(),
            mean: fmt::sig(d.mean, 4),
            sigma: fmt::sig(d.sigma, 4),
            fit: d.model.clone(),
            anderson_darling: d
                .anderson_darling
                .map_or(fmt::DASH.to_string(), |a| fmt::fixed(a, 3)),
        }
    }
}

/// Section 2.
#[derive(Serialize)]
pub(super) struct Verdict {
    pub(super) jam: String,
    pub(super) jam_interval: String,
    pub(super) jam_counts: String,
    pub(super) jam_target: String,
    /// The jam target is not met.
    pub(super) jam_fail: bool,
    /// The max actuator force against its limit, in the verdict's words.
    pub(super) force_margin: String,
    pub(super) rare: String,
    /// One line per design point and per failed cross-check of the rare-event estimate.
    pub(super) rare_details: Vec<String>,
    pub(super) worst_cpk: String,
    pub(super) worst_interval: String,
    pub(super) worst_measure: String,
    pub(super) worst_status: String,
    pub(super) worst_fail: bool,
    pub(super) cpk_target: String,
    pub(super) failing: String,
    pub(super) failing_names: String,
    pub(super) failing_any: bool,
    pub(super) pretension: String,
    pub(super) driver: String,
    /// What drives the max actuator force (HLM through the solver), with a mechanism.
    pub(super) force: Option<ContribBlock>,
}

pub(super) fn header(r: &StudyResult) -> Header {
    let t = &r.timing;
    let threads = if t.threads == 1 { "thread" } else { "threads" };
    let mut method = match r.method.as_str() {
        "monte_carlo" => "plain Monte Carlo".to_string(),
        other => other.replace('_', " "),
    };
    if let Some(ev) = r.rare_event.as_ref() {
        let what = if ev.output == "max_actuator_force" {
            "the jam probability".to_string()
        } else {
            format!("P({} {})", ev.output, serde_label(&ev.side))
        };
        let m = serde_label(&ev.result.method);
        let article = if m.starts_with(['a', 'e', 'i', 'o', 'u']) {
            "an"
        } else {
            "a"
        };
        method.push_str(&format!(", with {article} {m} estimate of {what}"));
    }
    Header {
        assembly: r.assembly.clone(),
        description: r.description.clone(),
        fingerprint: r.file_fingerprint.clone(),
        version: r.tool_version.clone(),
        seed: r.seed.to_string(),
        samples: fmt::count(r.samples),
        method,
        confidence: fmt::percent(r.confidence),
        tolerance_scale: if r.tolerance_scale == 1.0 {
            "1 (the file's tolerances)".to_string()
        } else {
            format!(
                "{}: every tolerance spread x {0}; systematic values unchanged",
                r.tolerance_scale
            )
        },
        date: if r.timing.date.is_empty() {
            fmt::NA.to_string()
        } else {
            r.timing.date.clone()
        },
        run_time: fmt::duration(t.elapsed_s),
        throughput: if t.samples_per_s > 0.0 && t.samples_per_s.is_finite() {
            format!(
                "{} samples/s on {} {threads}",
                fmt::rate(t.samples_per_s),
                t.threads
            )
        } else {
            format!("n/a (merged from shards) · {} {threads}", t.threads)
        },
        assumptions: r.assumptions.clone(),
        measured: r.measured_inputs.iter().map(MeasuredRow::of).collect(),
        warnings: r
            .warnings
            .iter()
            .filter(|w| !w.is_note())
            .map(|w| w.to_string())
            .collect(),
        notes: r
            .warnings
            .iter()
            .filter(|w| w.is_note())
            .map(|w| w.to_string())
            .collect(),
        left_out: crate::report::summary::left_out_lines(r),
    }
}

/// A serde enum's snake_case name as words (`importance_sampling` -> `importance sampling`).
pub(super) fn serde_label<T: Serialize>(v: &T) -> String {
    match serde_json::to_value(v) {
        Ok(serde_json::Value::String(s)) => s.replace('_', " "),
        _ => fmt::NA.to_string(),
    }
}

/// The rare-event estimate's design points (beta, share, leading inputs of the direction)
/// and any cross-check that disagrees.
pub(super) fn rare_details(e: &crate::study::rare::RareEvent) -> Vec<String> {
    let mut v: Vec<String> = e
        .design_points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let dir: Vec<String> = p
                .direction
                .iter()
                .take(3)
                .map(|d| format!("{} {:+.2}", d.input, d.alpha))
                .collect();
            format!(
                "Design point {}: beta {:.2}, share {}; direction {}.",
                i + 1,
                p.beta,
                p.probability_share
                    .map_or_else(|| fmt::NA.to_string(), fmt::percent),
                dir.join(", ")
            )
        })
        .collect();
    if let Some(n) = e.tail_note() {
        v.push(format!("Note: {n}."));
    }
    for c in e.result.cross_checks.iter().filter(|c| !c.agrees) {
        v.push(format!(
            "Cross-check by {} disagrees: {}, interval {}; the estimate is not converged.",
            c.method.replace('_', " "),
            fmt::probability(c.probability),
            fmt::interval(c.ci_low, c.ci_high, fmt::probability)
        ));
    }
    v
}

pub(super) fn verdict(r: &StudyResult) -> Verdict {
    let conf = fmt::percent(r.confidence);
    let (jam, jam_interval, jam_counts) = match &r.mechanism {
        None => (
            fmt::NA.to_string(),
            "no mechanism is coupled to the study".to_string(),
            String::new(),
        ),
        Some(m) => {
            let j = &m.jam;
            let mut counts = format!(
                "{} jammed of {} samples",
                fmt::count(j.events),
                fmt::count(j.trials)
            );
            if j.unknown > 0 {
                counts.push_str(&format!(
                    " ({} samples with no force solution, e.g. a sampled stiffness scale at or \
                     below zero, are left out of the probability; counted as not jamming and as \
                     jamming they would give {})",
                    fmt::count(j.unknown),
                    j.bounds_with_unknown
                        .map(|[a, b]| fmt::interval(a, b, fmt::probability))
                        .unwrap_or_default()
                ));
            }
            match &j.probability {
                Some(p) => (
                    fmt::probability(p.value),
                    format!(
                        "{conf} interval {} (Clopper-Pearson)",
                        fmt::interval(p.lower, p.upper, fmt::probability)
                    ),
                    counts,
                ),
                None => (fmt::NA.to_string(), "no sample solved".to_string(), counts),
            }
        }
    };
    let rare_details = r.rare_event.as_ref().map(rare_details).unwrap_or_default();
    let rare = r
        .rare_event
        .as_ref()
        .map(|e| &e.result)
        .map(|e| {
            format!(
                "Rare-event estimate ({}): {}, coefficient of variation {}, {} interval {}; {}.",
                serde_label(&e.method),
                fmt::probability(e.probability),
                e.cov.map_or_else(|| fmt::NA.to_string(), fmt::percent),
                fmt::percent(e.confidence),
                fmt::interval(e.ci_low, e.ci_high, fmt::probability),
                serde_label(&e.status)
            )
        })
        .unwrap_or_default();
    // The study's verdict, in its words.
    let v = &r.verdict;
    let c = &v.capability;
    let target = fmt::fixed(CPK_TARGET, 2);
    let worst = c.worst.and_then(|i| r.measures.get(i));
    let (worst_cpk, worst_interval) = match c.worst_cpk {
        Some((x, lo, hi)) => (
            fmt::index(x),
            format!("{conf} interval {}", fmt::interval(lo, hi, fmt::index)),
        ),
        None => (
            fmt::NA.to_string(),
            match worst {
                Some(m) => format!(
                    "zero sigma, {} of {} samples outside the limits",
                    fmt::count(m.mc.below_lsl + m.mc.above_usl),
                    fmt::count(m.mc.capability.n)
                ),
                None => "no measure has specification limits and a finite Cpk".to_string(),
            },
        ),
    };
    let worst_fail = c.status == Status::NotMet;
    let worst_measure = worst.map(|m| m.name.clone()).unwrap_or_default();
    let worst_status = c.words.clone();
    let failing = &c.failing;
    let judged = c.judged;
    let pretension = v
        .pretension
        .as_ref()
        .map_or_else(|| fmt::NA.to_string(), |p| p.words.clone());
    let (jam_target, jam_fail) = match &v.jam {
        Some(j) => (j.words.clone(), j.status == Status::NotMet),
        None => (
            "n/a: no mechanism is coupled to the study".to_string(),
            false,
        ),
    };
    let force_margin = v
        .force
        .as_ref()
        .map(|f| f.words.clone())
        .unwrap_or_default();
    Verdict {
        jam,
        jam_interval,
        jam_counts,
        jam_target,
        jam_fail,
        force_margin,
        rare,
        rare_details,
        worst_cpk,
        worst_interval,
        worst_measure,
        worst_status,
        worst_fail,
        cpk_target: target,
        failing: format!("{} of {}", failing.len(), judged),
        failing_names: if failing.is_empty() {
            "none".to_string()
        } else {
            failing.join(", ")
        },
        failing_any: !failing.is_empty(),
        pretension,
        driver: strongest_driver(r),
        force: r.mechanism.as_ref().map(force_drivers),
    }
}

/// The jam driver with the largest |correlation|, in words (empty without one).
pub(super) fn strongest_driver(r: &StudyResult) -> String {
    let Some(m) = &r.mechanism else {
        return String::new();
    };
    m.drivers
        .iter()
        .filter_map(|d| d.3.filter(|c| c.is_finite()).map(|c| (d, c)))
        .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
        .map(|(d, c)| {
            let row = driver_row(r, d);
            format!(
                "Strongest driver: {} (correlation {}, shift {} σ in jammed samples)",
                d.0,
                fmt::signed(c, 3),
                row.shift
            )
        })
        .unwrap_or_default()
}
