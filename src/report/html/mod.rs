//! `report.html`: the design-review report of a study, one self-contained HTML page.
//!
//! Why this exists: the people who review a flap mechanism read one page, often opened from a
//! mail attachment and printed in grey scale. So the page carries everything inline (CSS in a
//! `<style>` element, charts as inline SVG from [`crate::plot`]) and needs no script, font,
//! image or network access to be read. Status is carried by symbols and weight (✗, bold),
//! never by colour alone.
//!
//! How: [`render`] turns the plain-data [`StudyResult`] into a view-model (`Page`) of
//! preformatted strings and SVG charts, serialises it with serde into a JSON value and fills
//! the template `templates/report.html` (next to this file) with the small Mustache-like engine
//! of `template.rs`. Every number is formatted by the helpers of `fmt.rs`, in the measure's
//! display unit; the charts are built in `charts.rs`, the mechanism section in
//! `mechanism.rs`, the design procedure in `design.rs`; this file holds the view-model and
//! the other sections.
//! Odd data (NaN, empty histograms, no mechanism, no sweep) renders as "n/a", never a panic.
//!
//! Sections, in the order a reviewer reads them: 1 verdict (with what drives the actuator
//! force), 2 study (provenance, assumptions, the input's warnings open and its notes
//! collapsed), 3 capability table, 4 distributions, 5 contributors, 6 pretension per roller,
//! 7 mechanism (force envelope, max-force distribution, jam drivers), 8 design procedure
//! (the sweep chart of the paper's Fig. 6), 9 abbreviations (every one the page uses).

mod charts;
mod design;
mod fmt;
mod mechanism;
mod template;

use charts::*;
use design::*;
use mechanism::*;
use serde::Serialize;

use crate::mechanism::sweep::{Boundary, BoundaryStatus, SweepResult};
use crate::montecarlo::OutputSummary;
use crate::plot::{
    Axis, Band, BarChart, Chart, Colour, Fill, Histogram, LegendPosition, LineStyle, Marker,
    PlotError, RefLine, Series, merge_narrow_bins, spread_sparse_tails,
};
use crate::stats::{Capability, Estimate};
use crate::study::result::{MeasureResult, MechanismResult, StudyResult};
use crate::study::verdict::{Judgement, Status};

/// The page template (placeholders `{{name}}`, raw `{{{name}}}`, sections `{{#list}}`,
/// `{{?flag}}`, `{{^empty}}`; see `template`).
const TEMPLATE: &str = include_str!("templates/report.html");

/// Capability target: rows with Cpk below it are marked failing (the usual 4-sigma
/// requirement of automotive and aerospace quality plans, e.g. AIAG PPAP, AS9103).
pub use crate::study::verdict::CPK_TARGET;

/// Contributors drawn per Pareto chart and listed per HLM table.
const TOP_CONTRIBUTORS: usize = 10;

/// Histogram chart size, px (two per row on the page).
const HIST_W: f64 = 560.0;
/// Histogram chart height, px.
const HIST_H: f64 = 320.0;
/// Full-width chart width, px.
const WIDE_W: f64 = 1100.0;

/// `report.html` for a study, with the design-procedure sweep when given as `(sweep,
/// assembly name)`. Never fails: odd data shows as "n/a".
pub fn render(result: &StudyResult, sweep: Option<(&SweepResult, &str)>) -> Vec<u8> {
    let page = page(result, sweep);
    match fill(&page) {
        Ok(html) => html.into_bytes(),
        Err(e) => fallback_page(result, &e.to_string()).into_bytes(),
    }
}

/// The template filled with the view-model.
fn fill(page: &Page) -> Result<String, template::TemplateError> {
    let value =
        serde_json::to_value(page).map_err(|e| template::TemplateError::Model(e.to_string()))?;
    let nodes = template::parse(TEMPLATE)?;
    template::render(&nodes, &value)
}

/// A minimal page naming the study and why the report could not be filled (a template bug:
/// the unit tests render the shipped template against full and empty results).
fn fallback_page(r: &StudyResult, why: &str) -> String {
    format!(
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>{0}</title></head>\
         <body><h1>{0}</h1><p>The report template could not be filled: {1}</p>\
         <p>The study result is in summary.json next to this file.</p></body></html>",
        template::escape(&r.assembly),
        template::escape(why)
    )
}

// ------------------------------------------------------------------------------------------
// View-model: everything preformatted, in the order of the template.

/// The whole page.
#[derive(Serialize)]
struct Page {
    title: String,
    sections: Vec<NavEntry>,
    header: Header,
    verdict: Verdict,
    capability: Vec<CapRow>,
    distributions: Vec<Figure>,
    top_n: String,
    contributors: Vec<ContribBlock>,
    pretension: PretensionView,
    mechanism: Option<MechanismView>,
    design: Option<DesignView>,
    footer: String,
}

/// One link of the section index.
#[derive(Serialize)]
struct NavEntry {
    id: &'static str,
    num: &'static str,
    name: &'static str,
}

/// Section headings: (id, number, title). The template spells them out as well; a unit test
/// checks that the two agree.
const SECTIONS: [(&str, &str, &str); 9] = [
    ("verdict", "1", "Verdict"),
    ("study", "2", "Study"),
    ("capability", "3", "Capability"),
    ("distributions", "4", "Distributions"),
    ("contributors", "5", "Contributors"),
    ("pretension", "6", "Pretension per roller"),
    ("mechanism", "7", "Mechanism"),
    ("design", "8", "Design procedure"),
    ("abbreviations", "9", "Abbreviations"),
];

/// Section 1.
#[derive(Serialize)]
struct Header {
    assembly: String,
    description: String,
    fingerprint: String,
    version: String,
    seed: String,
    samples: String,
    method: String,
    confidence: String,
    tolerance_scale: String,
    date: String,
    run_time: String,
    throughput: String,
    assumptions: Vec<String>,
    /// Inputs drawn from measured data, one row each.
    measured: Vec<MeasuredRow>,
    /// Input warnings (to act on), shown open.
    warnings: Vec<String>,
    /// Input notes (facts about the input), collapsed.
    notes: Vec<String>,
    /// Samples left out of some outputs' statistics, and why.
    left_out: Vec<String>,
}

/// An input drawn from measured data, in the data's unit.
#[derive(Serialize)]
struct MeasuredRow {
    input: String,
    source: String,
    unit: String,
    n: String,
    mean: String,
    sigma: String,
    fit: String,
    anderson_darling: String,
}

impl MeasuredRow {
    fn of(m: &crate::study::result::MeasuredInput) -> MeasuredRow {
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
struct Verdict {
    jam: String,
    jam_interval: String,
    jam_counts: String,
    jam_target: String,
    /// The jam target is not met.
    jam_fail: bool,
    /// The max actuator force against its limit, in the verdict's words.
    force_margin: String,
    rare: String,
    /// One line per design point and per failed cross-check of the rare-event estimate.
    rare_details: Vec<String>,
    worst_cpk: String,
    worst_interval: String,
    worst_measure: String,
    worst_status: String,
    worst_fail: bool,
    cpk_target: String,
    failing: String,
    failing_names: String,
    failing_any: bool,
    pretension: String,
    driver: String,
    /// What drives the max actuator force (HLM through the solver), with a mechanism.
    force: Option<ContribBlock>,
}

/// One row of the capability table.
#[derive(Serialize)]
struct CapRow {
    class: &'static str,
    name: String,
    unit: String,
    nominal: String,
    lsl: String,
    usl: String,
    mean: String,
    sigma: String,
    rss: String,
    wc: String,
    cp: String,
    cpk: String,
    cpk_ci: String,
    pp: String,
    ppk: String,
    ppm_obs: String,
    ppm_obs_ci: String,
    ppm_est: String,
    status: String,
}

/// An inline chart with its caption.
#[derive(Serialize)]
struct Figure {
    svg: String,
    caption: String,
}

/// Section 5, one measure.
#[derive(Serialize)]
struct ContribBlock {
    measure: String,
    unit: String,
    svg: String,
    rows: Vec<HlmRow>,
    note: String,
}

/// One HLM table row.
#[derive(Serialize)]
struct HlmRow {
    source: String,
    share: String,
    sigma: String,
    low: String,
    median: String,
    high: String,
}

/// Section 6.
#[derive(Serialize)]
struct PretensionView {
    definition: String,
    rows: Vec<PretensionRow>,
    figures: Vec<Figure>,
}

/// One roller.
#[derive(Serialize)]
struct PretensionRow {
    class: &'static str,
    name: String,
    min_diameter: String,
    always: String,
    smallest: String,
    pretension: String,
    /// The interference with every input at its mean (what no tightening removes).
    systematic: String,
    fit: String,
    /// The roller whose force-solver fit this is.
    solver: String,
    probability: String,
    interval: String,
    /// Cpk of the interference measure against its limit 0 (as the terminal shows it).
    cpk: String,
    cpk_ci: String,
}

/// Section 7.
#[derive(Serialize)]
struct MechanismView {
    summary: String,
    envelope: String,
    envelope_caption: String,
    distribution: String,
    distribution_caption: String,
    exceedance: String,
    exceedance_caption: String,
    outputs: Vec<OutputRow>,
    drivers: Vec<DriverRow>,
    drivers_note: String,
}

/// One solver output.
#[derive(Serialize)]
struct OutputRow {
    name: String,
    unit: String,
    mean: String,
    sigma: String,
    q00135: String,
    q50: String,
    q99865: String,
    max: String,
}

/// One jam driver.
#[derive(Serialize)]
struct DriverRow {
    name: String,
    unit: String,
    mean_all: String,
    mean_jam: String,
    shift: String,
    correlation: String,
}

/// Section 8.
#[derive(Serialize)]
struct DesignView {
    intro: String,
    svg: String,
    caption: String,
    scale: String,
    allowable: Vec<AllowRow>,
    study: Vec<QuantileRow>,
    overlay_note: String,
}

/// Allowable misalignment for one limit.
#[derive(Serialize)]
struct AllowRow {
    limit: String,
    value: String,
}

/// Quantiles of one measure.
#[derive(Serialize)]
struct QuantileRow {
    name: String,
    unit: String,
    q00135: String,
    q50: String,
    q99865: String,
}

// ------------------------------------------------------------------------------------------
// Building the view-model.

/// How a measure is shown: its display unit, SI-to-display factor and decimals.
#[derive(Clone, Debug)]
struct Disp {
    unit: String,
    factor: f64,
    decimals: usize,
}

impl Disp {
    /// The display of measure `m`: its unit and factor, decimals from its sigma.
    fn of(m: &MeasureResult) -> Disp {
        let factor = if m.unit_factor.is_finite() && m.unit_factor > 0.0 {
            m.unit_factor
        } else {
            1.0
        };
        let c = &m.mc.capability;
        Disp::new(&m.unit, factor, c.sigma_overall, c.mean)
    }

    /// Display in `unit` (SI times `factor`), decimals from the spread `sigma_si`, or from
    /// the magnitude of `typical_si` when there is no spread.
    fn new(unit: &str, factor: f64, sigma_si: f64, typical_si: f64) -> Disp {
        Disp {
            unit: unit.to_string(),
            factor,
            decimals: fmt::decimals_for(sigma_si * factor, typical_si * factor),
        }
    }

    /// An SI value in the display unit.
    fn v(&self, si: f64) -> String {
        fmt::fixed(si * self.factor, self.decimals)
    }

    /// An optional SI value; `–` when absent.
    fn opt(&self, si: Option<f64>) -> String {
        si.map_or_else(|| fmt::DASH.to_string(), |v| self.v(v))
    }

    /// The unit for table headers: `–` when dimensionless.
    fn unit_text(&self) -> String {
        if self.unit.is_empty() {
            fmt::DASH.to_string()
        } else {
            self.unit.clone()
        }
    }
}

/// A jam driver as `MechanismResult` holds it: (measure name, mean over all samples, mean over
/// jammed samples, correlation with the jam indicator), SI.
type Driver = (String, f64, Option<f64>, Option<f64>);

/// Whether the file gave the measure specification limits.
fn has_limits(m: &MeasureResult) -> bool {
    m.lsl.is_some() || m.usl.is_some()
}

/// Value of an optional estimate (NaN when absent).
fn est(e: &Option<Estimate>) -> f64 {
    e.as_ref().map_or(f64::NAN, |e| e.value)
}

/// Whether measure `i` is the interference measure of a roller (shown in section 6).
fn is_interference(r: &StudyResult, i: usize) -> bool {
    r.pretension.iter().any(|p| p.interference_measure == i)
}

fn page(r: &StudyResult, sweep: Option<(&SweepResult, &str)>) -> Page {
    let confidence = fmt::percent(r.confidence);
    Page {
        title: format!("{}: tolerance and jam-risk study", r.assembly),
        sections: SECTIONS
            .iter()
            .map(|&(id, num, name)| NavEntry { id, num, name })
            .collect(),
        header: header(r),
        verdict: verdict(r),
        capability: r
            .measures
            .iter()
            .enumerate()
            .map(|(i, m)| {
                let j = r
                    .verdict
                    .capability
                    .measures
                    .get(i)
                    .copied()
                    .unwrap_or(Judgement::NoLimits);
                cap_row(m, is_interference(r, i), j)
            })
            .collect(),
        distributions: distributions(r),
        top_n: TOP_CONTRIBUTORS.to_string(),
        contributors: r
            .measures
            .iter()
            .filter(|m| has_limits(m))
            .map(contributors)
            .collect(),
        pretension: pretension(r),
        mechanism: r.mechanism.as_ref().map(|m| mechanism(r, m)),
        design: sweep.map(|(s, name)| design(r, s, name)),
        footer: format!(
            "flapstack {} · {} · file fingerprint {} · seed {} · {} samples · every interval \
             at {} confidence · rendered from the study result (summary.json holds the same \
             numbers unrounded).",
            r.tool_version,
            r.assembly,
            r.file_fingerprint,
            r.seed,
            fmt::count(r.samples),
            confidence
        ),
    }
}

fn header(r: &StudyResult) -> Header {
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
        left_out: super::summary::left_out_lines(r),
    }
}

/// A serde enum's snake_case name as words (`importance_sampling` -> `importance sampling`).
fn serde_label<T: Serialize>(v: &T) -> String {
    match serde_json::to_value(v) {
        Ok(serde_json::Value::String(s)) => s.replace('_', " "),
        _ => fmt::NA.to_string(),
    }
}

/// The rare-event estimate's design points (beta, share, leading inputs of the direction)
/// and any cross-check that disagrees.
fn rare_details(e: &crate::study::rare::RareEvent) -> Vec<String> {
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

fn verdict(r: &StudyResult) -> Verdict {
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
fn strongest_driver(r: &StudyResult) -> String {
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

/// One capability row; `interference`: the measure is a roller's interference, rated
/// one-sided against 0 (USL 0, no Cp or Pp) as the study counts it; `j`: the verdict's
/// judgement of the measure.
fn cap_row(m: &MeasureResult, interference: bool, j: Judgement) -> CapRow {
    let d = Disp::of(m);
    let c = &m.mc.capability;
    let one_sided_zero = interference && !has_limits(m);
    let limits = has_limits(m) || one_sided_zero;
    let idx = |e: &Option<Estimate>| {
        if one_sided_zero && e.is_none() {
            fmt::DASH.to_string()
        } else if limits {
            fmt::index(est(e))
        } else {
            fmt::DASH.to_string()
        }
    };
    let target = fmt::fixed(CPK_TARGET, 2);
    let (status, class) = match j {
        Judgement::NoLimits => ("no limits".to_string(), ""),
        Judgement::DesignedIn => (
            "designed-in pretension: judged by its clearance band (section 6)".to_string(),
            "",
        ),
        Judgement::ConstantOutside => ("✗ out of limits, zero sigma".to_string(), "fail"),
        Judgement::ConstantWithin => ("✓ zero sigma, within limits".to_string(), ""),
        Judgement::NoSamples => (fmt::NA.to_string(), ""),
        Judgement::BelowTarget => (format!("✗ Cpk < {target}"), "fail"),
        Judgement::Capable if one_sided_zero => ("✓ capable (interference ≤ 0)".to_string(), ""),
        Judgement::Capable => ("✓ capable".to_string(), ""),
    };
    let ci = |e: &Option<Estimate>, f: fn(f64) -> String| match e {
        Some(e) if limits => fmt::interval(e.lower, e.upper, f),
        _ => String::new(),
    };
    CapRow {
        class,
        name: m.name.clone(),
        unit: d.unit_text(),
        nominal: d.v(m.nominal),
        lsl: d.opt(m.lsl),
        usl: if one_sided_zero {
            d.v(0.0)
        } else {
            d.opt(m.usl)
        },
        mean: d.v(c.mean),
        sigma: d.v(c.sigma_overall),
        rss: d.v(m.rss_sigma),
        wc: d.v(m.worst_case_half),
        cp: idx(&c.cp),
        cpk: idx(&c.cpk),
        cpk_ci: ci(&c.cpk, fmt::index),
        pp: idx(&c.pp),
        ppk: idx(&c.ppk),
        ppm_obs: if limits {
            fmt::ppm(est(&c.ppm_total_observed))
        } else {
            fmt::DASH.to_string()
        },
        ppm_obs_ci: ci(&c.ppm_total_observed, fmt::ppm),
        ppm_est: if limits {
            c.ppm_total_normal
                .map_or_else(|| fmt::NA.to_string(), fmt::ppm)
        } else {
            fmt::DASH.to_string()
        },
        status,
    }
}

fn distributions(r: &StudyResult) -> Vec<Figure> {
    r.measures
        .iter()
        .enumerate()
        .filter(|&(i, _)| !is_interference(r, i))
        .map(|(i, m)| {
            // The assembling diameter of a roller is read against its minimum diameter.
            let extra: Vec<(f64, String)> = r
                .pretension
                .iter()
                .filter(|p| p.assembling_measure == i)
                .map(|p| (p.roller_min_diameter_m, "roller min Ø".to_string()))
                .collect();
            Figure {
                svg: chart_or_note(histogram_chart(m, &m.name, &extra)),
                caption: histogram_caption(m),
            }
        })
        .collect()
}

/// Caption under a histogram: the natural tolerance range and out-of-spec counts.
fn histogram_caption(m: &MeasureResult) -> String {
    let d = Disp::of(m);
    let c = &m.mc.capability;
    let mut s = format!(
        "0.135 % to 99.865 %: {} to {} {}; min {}, max {}",
        d.v(c.q00135),
        d.v(c.q99865),
        d.unit,
        d.v(c.min),
        d.v(c.max)
    );
    if has_limits(m) {
        s.push_str(&format!(
            "; outside the limits: {} below, {} above",
            fmt::count(m.mc.below_lsl),
            fmt::count(m.mc.above_usl)
        ));
    }
    if c.non_finite > 0 {
        s.push_str(&format!(
            "; {} samples without a value",
            fmt::count(c.non_finite)
        ));
    }
    s.push('.');
    s
}

/// How many of a share chart's `all` sources it shows (`shown`), and the variance share `rest`
/// of the others.
fn sources_shown(all: usize, shown: usize, rest: f64) -> String {
    if all > shown {
        format!(
            "{} further sources contribute {} of the variance together.",
            all - shown,
            fmt::share(rest)
        )
    } else {
        format!("All {all} contributing sources shown.")
    }
}

fn contributors(m: &MeasureResult) -> ContribBlock {
    let d = Disp::of(m);
    let (svg, rows, shown, all, rest) = share_chart(
        &format!("{}: share of variance", m.name),
        &m.contributors,
        &d,
    );
    let mut note = sources_shown(all, shown, rest);
    note.push_str(&format!(
        " Linearised stacks: worst case ±{} {u}, RSS σ {} {u}; Monte Carlo σ {} {u}.",
        d.v(m.worst_case_half),
        d.v(m.rss_sigma),
        d.v(m.mc.capability.sigma_overall),
        u = d.unit
    ));
    ContribBlock {
        measure: m.name.clone(),
        unit: d.unit_text(),
        svg,
        rows,
        note,
    }
}

fn pretension(r: &StudyResult) -> PretensionView {
    let conf = fmt::percent(r.confidence);
    let rows = r
        .pretension
        .iter()
        .map(|p| {
            let (pr, lo, hi) = p.interference_probability;
            let interference = p.pretension_m > 0.0;
            PretensionRow {
                class: if interference { "fail" } else { "" },
                name: p.name.clone(),
                min_diameter: fmt::fixed(p.roller_min_diameter_m * 1e3, 4),
                always: fmt::fixed(p.always_assembling_diameter_m * 1e3, 4),
                smallest: fmt::fixed(p.min_assembling_diameter_m * 1e3, 4),
                pretension: fmt::signed(p.pretension_m * 1e3, 4),
                systematic: fmt::signed(p.systematic_m * 1e3, 4),
                solver: match p.solver_roller {
                    Some(k) => format!("roller {k}"),
                    None => "not coupled".to_string(),
                },
                fit: if !p.pretension_m.is_finite() {
                    fmt::NA.to_string()
                } else if crate::study::verdict::designed_in(p) {
                    "▲ interference (preload), designed in".to_string()
                } else if interference {
                    "▲ interference (preload)".to_string()
                } else {
                    "clearance".to_string()
                },
                probability: fmt::probability(pr),
                interval: format!("{conf}: {}", fmt::interval(lo, hi, fmt::probability)),
                cpk: r
                    .measures
                    .get(p.interference_measure)
                    .and_then(|m| m.mc.capability.cpk.as_ref())
                    .filter(|e| e.value.is_finite())
                    .map_or_else(|| fmt::NA.to_string(), |e| fmt::index(e.value)),
                cpk_ci: r
                    .measures
                    .get(p.interference_measure)
                    .and_then(|m| m.mc.capability.cpk.as_ref())
                    .filter(|e| e.value.is_finite())
                    .map(|e| fmt::interval(e.lower, e.upper, fmt::index))
                    .unwrap_or_default(),
            }
        })
        .collect();
    let figures = r
        .pretension
        .iter()
        .map(|p| match r.measures.get(p.interference_measure) {
            Some(m) => Figure {
                svg: chart_or_note(histogram_chart(
                    m,
                    &format!("{}: interference (roller larger than its gap)", p.name),
                    &[(0.0, "0: contact".to_string())],
                )),
                caption: format!(
                    "{} {} Positive values: the roller does not fit and the panel carries \
                     the difference as a preload.",
                    m.name,
                    histogram_caption(m)
                ),
            },
            None => Figure {
                svg: "<p class=\"na\">n/a: the interference measure is missing.</p>".into(),
                caption: p.name.clone(),
            },
        })
        .collect();
    PretensionView {
        definition: "Paper section 4: the roller diameter that always assembles is the \
                     diameter that fits the gap left by the sampled track positions, with the \
                     rigid panel best-fitted on its rollers, in 99.865 % of assemblies \
                     (the 0.135 % quantile of the assembling diameter). Pretension = roller \
                     minimum diameter − that diameter. When it is positive the roller is \
                     larger than its gap: the interference is carried by the system as a \
                     preload spring, for or against the flap motion. Rows marked ▲ in bold \
                     build in an interference."
            .to_string(),
        rows,
        figures,
    }
}

// ------------------------------------------------------------------------------------------

// ------------------------------------------------------------------------------------------

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mechanism::sweep::BoundaryPoint;

    #[test]
    fn normal_pdf_matches_the_closed_form() {
        // phi(0) = 1/sqrt(2 pi) = 0.398942280401433; phi(1) = 0.241970724519143 (Abramowitz &
        // Stegun table 26.1); scaling: f(x; mu, s) = phi((x - mu)/s)/s.
        assert!((normal_pdf(0.0, 0.0, 1.0) - 0.398_942_280_401_433).abs() < 1e-15);
        assert!((normal_pdf(3.0, 1.0, 2.0) - 0.241_970_724_519_143 / 2.0).abs() < 1e-15);
    }

    #[test]
    fn quantile_density_of_a_uniform_is_flat_with_unit_area() {
        // Quantiles of U(0, 2): x_p = 2p, so every bar has density 1/2 and the areas sum to 1.
        let pts: Vec<(f64, f64)> = [0.0, 0.001, 0.05, 0.5, 0.95, 1.0]
            .iter()
            .map(|&p| (p, 2.0 * p))
            .collect();
        let (edges, heights) = quantile_density(&pts);
        assert_eq!(edges.len(), 6);
        for h in &heights {
            assert!((h - 0.5).abs() < 1e-12, "{heights:?}");
        }
        let area: f64 = heights
            .iter()
            .zip(edges.windows(2))
            .map(|(h, e)| h * (e[1] - e[0]))
            .sum();
        assert!((area - 1.0).abs() < 1e-12);
        // Tied values merge: an atom at 1 (p 0.2..0.8) leaves two bars of mass 0.2 each side.
        let tied = [(0.0, 0.0), (0.2, 1.0), (0.5, 1.0), (0.8, 1.0), (1.0, 2.0)];
        let (e, h) = quantile_density(&tied);
        assert_eq!(e, vec![0.0, 1.0, 2.0]);
        assert!(
            (h[0] - 0.8).abs() < 1e-12 && (h[1] - 0.2).abs() < 1e-12,
            "{h:?}"
        );
        assert_eq!(quantile_density(&[(0.5, 1.0)]), (vec![], vec![]));
    }

    #[test]
    fn merged_bins_keep_every_count() {
        let edges = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0];
        let counts = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(
            merge_bins(&edges, &counts, 2),
            (vec![0.0, 2.0, 4.0, 5.0], vec![3.0, 7.0, 5.0])
        );
        assert_eq!(merge_bins(&edges, &counts, 5), (vec![0.0, 5.0], vec![15.0]));
        assert_eq!(
            merge_bins(&edges, &counts, 1),
            (edges.to_vec(), counts.to_vec())
        );
        assert_eq!(nice_ceiling(5.5), 6.0);
        assert_eq!(nice_ceiling(19.7), 20.0);
        assert_eq!(nice_ceiling(96.0), 100.0);
        assert_eq!(nice_ceiling(0.013), 0.015);
    }

    #[test]
    fn quantile_points_are_sorted_and_finite() {
        let c: Capability = serde_json::from_value(serde_json::json!({
            "n": 10, "non_finite": 0, "confidence": 0.95, "lsl": null, "usl": null,
            "mean": 0.0, "sigma_overall": 1.0, "sigma_within": null, "dof_within": 0,
            "skewness": 0.0, "excess_kurtosis": 0.0, "min": -3.0, "max": 3.0,
            "q00135": -2.9, "q50": 0.0, "q99865": 2.9,
            "quantiles": [{"p": 0.5, "value": 0.0}, {"p": 0.05, "value": -1.6}],
            "cp": null, "cpk": null, "cpu": null, "cpl": null, "pp": null, "ppk": null,
            "ppu": null, "ppl": null, "cp_q": null, "cpk_q": null, "cpu_q": null,
            "cpl_q": null, "ppm_below_observed": null, "ppm_above_observed": null,
            "ppm_total_observed": null, "ppm_below_normal": null, "ppm_above_normal": null,
            "ppm_total_normal": null, "se_mean": 0.0, "se_sigma": 0.0, "se_ppm_observed": null
        }))
        .expect("a complete capability record");
        let pts = quantile_points(&c);
        let ps: Vec<f64> = pts.iter().map(|p| p.0).collect();
        assert_eq!(ps, vec![0.0, 0.00135, 0.05, 0.5, 0.99865, 1.0]);
    }

    #[test]
    fn allowable_misalignment_is_read_off_the_boundary() {
        let p = |k: f64, deg: f64, status| BoundaryPoint {
            stiffness_scale: k,
            max_misalign_rad: f64::to_radians(deg),
            status,
        };
        let b = Boundary {
            limit_n: 5e3,
            solved: vec![
                p(0.5, 0.0, BoundaryStatus::JamsWhenAligned),
                p(0.75, 1.0, BoundaryStatus::Solved),
                p(1.25, 2.0, BoundaryStatus::Solved),
                p(2.0, 10.0, BoundaryStatus::BeyondRange),
            ],
            interpolated_rad: vec![],
        };
        // Linear between (0.75, 1 deg) and (1.25, 2 deg): 1.5 deg at 1.0.
        match allowable_at(&b, 1.0) {
            Allowable::Rad(t) => assert!((t.to_degrees() - 1.5).abs() < 1e-12),
            other => panic!("{other:?}"),
        }
        assert_eq!(allowable_at(&b, 0.55), Allowable::JamsAligned);
        assert_eq!(allowable_at(&b, 1.9), Allowable::Beyond(10f64.to_radians()));
        assert_eq!(allowable_at(&b, 3.0), Allowable::OutOfRange);
        assert_eq!(allowable_at(&b, 0.75), Allowable::Rad(1f64.to_radians()));
    }

    #[test]
    fn an_empty_study_fills_the_template_with_not_available() {
        let r = StudyResult {
            tool_version: "0.1.0".into(),
            assembly: "empty <x>".into(),
            description: String::new(),
            file_fingerprint: "0".into(),
            seed: 1,
            samples: 0,
            method: "monte_carlo".into(),
            confidence: f64::NAN,
            jam_target: None,
            tolerance_scale: 1.0,
            assumptions: vec![],
            warnings: vec![],
            measures: vec![],
            pretension: vec![],
            mechanism: None,
            rare_event: None,
            left_out: None,
            verdict: Default::default(),
            timing: crate::study::result::Timing {
                elapsed_s: f64::INFINITY,
                samples_per_s: f64::NAN,
                threads: 0,
                date: String::new(),
                peak_rss_bytes: None,
            },
            measured_inputs: vec![],
            correlations: vec![],
        };
        let html = fill(&page(&r, None)).expect("the shipped template fits the model");
        assert!(html.contains("<h1>empty &lt;x&gt;: tolerance and jam-risk study</h1>"));
        for na in [
            "n/a: the result states no assumptions.",
            "n/a: the study has no measures.",
            "n/a: no measure has specification limits.",
            "n/a: the study declares no roller pretension.",
            "n/a: the file couples no mechanism",
            "n/a: no design-procedure sweep",
        ] {
            assert!(html.contains(na), "{na}");
        }
        assert!(!html.contains("NaN") && !html.contains("inf"));
    }

    #[test]
    fn template_headings_match_the_section_list() {
        for (id, num, name) in SECTIONS {
            let heading =
                format!("<section id=\"{id}\">\n<h2><span class=\"num\">{num}</span>{name}</h2>");
            assert!(TEMPLATE.contains(&heading), "template lacks {heading}");
        }
        assert!(
            !TEMPLATE.contains("<script"),
            "the page must not need JavaScript"
        );
        assert!(!TEMPLATE.contains("http://") && !TEMPLATE.contains("https://"));
    }
}
