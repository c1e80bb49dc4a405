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
//! the template `templates/report.html` with the small Mustache-like engine in `template`
//! below. Every number is formatted by the helpers in `fmt`, in the measure's display unit.
//! Odd data (NaN, empty histograms, no mechanism, no sweep) renders as "n/a", never a panic.
//!
//! Sections, in the order a reviewer reads them: 1 verdict (with what drives the actuator
//! force), 2 study (provenance, assumptions, the input's warnings open and its notes
//! collapsed), 3 capability table, 4 distributions, 5 contributors, 6 pretension per roller,
//! 7 mechanism (force envelope, max-force distribution, jam drivers), 8 design procedure
//! (the sweep chart of the paper's Fig. 6), 9 abbreviations (every one the page uses).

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
        method.push_str(&format!(
            ", with a {} estimate of {what}",
            serde_label(&ev.result.method)
        ));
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

/// The HLM stack of the max actuator force: which sources drive it (and so the jam), in kN.
fn force_drivers(m: &MechanismResult) -> ContribBlock {
    let f = &m.force_contributions;
    let d = Disp::new("kN", 1e-3, f.rss_sigma_n, f.nominal_n);
    let (svg, rows, shown, all, rest) =
        share_chart("Max actuator force: share of variance", &f.contributors, &d);
    let mut note = if all == 0 {
        "No source moves the max actuator force at nominal.".to_string()
    } else if all > shown {
        format!(
            "{} further sources contribute {} of the variance together.",
            all - shown,
            fmt::share(rest)
        )
    } else {
        format!("All {all} contributing sources shown.")
    };
    note.push_str(&format!(
        " Each source at its low end, median and high end, every other input at nominal, \
         through the assembly and the force solver (force at nominal {} kN; limit {}); \
         linearised stacks: worst case ±{} kN, RSS σ {} kN; Monte Carlo σ {} kN. The jam is \
         the force above the limit, so these sources drive it; the correlations in section 7 \
         and a rare-event estimate's design points (--method is) name the inputs of the jammed \
         samples themselves.",
        d.v(f.nominal_n),
        if m.own_limits() {
            format!(
                "each actuator its own, largest {} kN",
                fmt::sig(m.actuator_limit_n / 1e3, 4)
            )
        } else {
            format!("{} kN", fmt::sig(m.actuator_limit_n / 1e3, 4))
        },
        d.v(f.worst_case_half_n),
        d.v(f.rss_sigma_n),
        d.v(m.max_force.capability.sigma_overall),
    ));
    ContribBlock {
        measure: "max actuator force".to_string(),
        unit: d.unit_text(),
        svg,
        rows,
        note,
    }
}

/// Every actuator of the mechanism, in words: `one actuator`, `both actuators`, `all 3
/// actuators`.
fn every_actuator(m: &MechanismResult) -> String {
    match m.actuator_dofs.len() {
        1 => "one actuator".to_string(),
        2 => "both actuators".to_string(),
        n => format!("all {n} actuators"),
    }
}

/// The mechanism's actuators as a noun phrase: `the actuator`, `the two actuators`, `the 3
/// actuators`.
fn the_actuators(m: &MechanismResult) -> String {
    match m.actuator_dofs.len() {
        1 => "the actuator".to_string(),
        2 => "the two actuators".to_string(),
        n => format!("the {n} actuators"),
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

/// An SVG chart, or a short note saying why it could not be drawn.
fn chart_or_note(svg: Result<String, PlotError>) -> String {
    match svg {
        Ok(s) => s,
        Err(e) => format!(
            "<p class=\"na\">Chart not drawn: {}</p>",
            template::escape(&e.to_string())
        ),
    }
}

/// Normal probability density with mean `mu` and standard deviation `sigma` at `x`.
fn normal_pdf(x: f64, mu: f64, sigma: f64) -> f64 {
    let z = (x - mu) / sigma;
    (-0.5 * z * z).exp() / (sigma * (2.0 * std::f64::consts::PI).sqrt())
}

/// Merges every `k` neighbouring bins into one (the last group may hold fewer); `edges` has
/// one more entry than `counts`.
fn merge_bins(edges: &[f64], counts: &[f64], k: usize) -> (Vec<f64>, Vec<f64>) {
    if k <= 1 || edges.len() != counts.len() + 1 {
        return (edges.to_vec(), counts.to_vec());
    }
    let mut e: Vec<f64> = edges.iter().step_by(k).copied().collect();
    if !counts.len().is_multiple_of(k) {
        e.push(edges[counts.len()]);
    }
    let c = counts.chunks(k).map(|g| g.iter().sum()).collect();
    (e, c)
}

/// Histogram of a measure in its display unit: density bars, fitted normal, LSL/USL, the
/// 0.135 %/99.865 % quantiles and `extra` reference lines (SI value, label).
fn histogram_chart(
    m: &MeasureResult,
    title: &str,
    extra: &[(f64, String)],
) -> Result<String, PlotError> {
    let d = Disp::of(m);
    let c = &m.mc.capability;
    let f = d.factor;
    let edges: Vec<f64> = m.histogram.edges.iter().map(|e| e * f).collect();
    let counts: Vec<f64> = m.histogram.counts.iter().map(|&n| n as f64).collect();
    let (mu, sd) = (c.mean * f, c.sigma_overall * f);
    let normal = mu.is_finite() && sd.is_finite() && sd > 0.0;
    // The x range the chart will show: bars, limits, quantiles, extra lines, fitted normal.
    let (lo, hi) = edges
        .iter()
        .copied()
        .chain([m.lsl, m.usl].into_iter().flatten().map(|v| v * f))
        .chain([c.q00135 * f, c.q99865 * f])
        .chain(extra.iter().map(|e| e.0 * f))
        .chain(if normal {
            vec![mu - 3.5 * sd, mu + 3.5 * sd]
        } else {
            vec![]
        })
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    // Bars narrower than about 5 px print as solid outlines: merge neighbouring bins.
    let (edges, counts) = match (edges.first(), edges.last()) {
        (Some(&a), Some(&z)) if hi > lo && counts.len() > 1 => {
            let bar_px = (HIST_W - 100.0) * (z - a) / counts.len() as f64 / (hi - lo);
            let k = (5.0 / bar_px).ceil().clamp(1.0, counts.len() as f64) as usize;
            merge_bins(&edges, &counts, k)
        }
        _ => (edges, counts),
    };
    // The sketch's tail quantiles fall one to a bin with empty bins between: spread into one
    // bar, so no bar stands apart at the 0.135 % and 99.865 % lines.
    let (edges, counts) = spread_sparse_tails(&edges, &counts);
    // Legend on the side away from the bulk of the samples.
    let legend = if normal && hi > lo && (mu - lo) / (hi - lo) > 0.6 {
        LegendPosition::TopLeft
    } else {
        LegendPosition::TopRight
    };
    let y_unit = if d.unit.is_empty() {
        String::new()
    } else {
        format!("1/{}", d.unit)
    };
    let mut ch = Chart::new(title, HIST_W, HIST_H)?
        .subtitle(format!(
            "n = {} · mean {} · σ {} {}",
            fmt::count(c.n),
            d.v(c.mean),
            d.v(c.sigma_overall),
            d.unit
        ))
        .x_axis(Axis::linear(m.name.as_str(), d.unit.as_str()))
        .y_axis(Axis::linear("Probability density", y_unit))
        .legend(legend);
    if let Ok(h) = Histogram::density("samples", &edges, &counts) {
        ch = ch.histogram(h.fill(Fill::grey(0.82)));
    }
    if normal {
        let lo = edges.first().copied().unwrap_or(mu).min(mu - 3.5 * sd);
        let hi = edges.last().copied().unwrap_or(mu).max(mu + 3.5 * sd);
        let xs: Vec<f64> = (0..=160)
            .map(|k| lo + (hi - lo) * k as f64 / 160.0)
            .collect();
        let ys: Vec<f64> = xs.iter().map(|&x| normal_pdf(x, mu, sd)).collect();
        ch = ch.line(
            Series::new("normal fit", &xs, &ys)?
                .colour(Colour::BLACK)
                .style(LineStyle::Solid)
                .width(1.4),
        );
    }
    for (v, label) in [(m.lsl, "LSL"), (m.usl, "USL")] {
        if let Some(v) = v.filter(|v| v.is_finite()) {
            ch = ch.ref_line(
                RefLine::vertical(v * f, label)
                    .colour(Colour::BLACK)
                    .style(LineStyle::Dashed)
                    .width(1.8),
            );
        }
    }
    for (q, label) in [(c.q00135, "0.135 %"), (c.q99865, "99.865 %")] {
        if q.is_finite() {
            ch = ch.ref_line(
                RefLine::vertical(q * f, label)
                    .colour(Colour::grey(0.35))
                    .style(LineStyle::Dotted)
                    .width(1.4),
            );
        }
    }
    for (v, label) in extra {
        if v.is_finite() {
            ch = ch.ref_line(
                RefLine::vertical(v * f, label.as_str())
                    .colour(Colour::grey(0.2))
                    .style(LineStyle::DashDot)
                    .width(1.4),
            );
        }
    }
    Ok(ch.render())
}

/// Shares below this (0.01 %) are left out of the Pareto chart and the HLM table.
const NEGLIGIBLE_SHARE: f64 = 1e-4;

/// A round axis end at or above `v` (> 0): 1, 1.2, 1.5, 2, 2.5, 3, 4, 5, 6 or 8 times a
/// power of ten.
fn nice_ceiling(v: f64) -> f64 {
    if !(v.is_finite() && v > 0.0) {
        return 1.0;
    }
    let p = 10f64.powf(v.log10().floor());
    [1.0, 1.2, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0]
        .iter()
        .map(|m| m * p)
        .find(|&c| c >= v * (1.0 - 1e-12))
        .unwrap_or(10.0 * p)
}

/// The Pareto chart and HLM rows of the top sources of `contributors` in display `d`:
/// (chart, rows, sources shown, sources with a finite share, share of those not shown).
fn share_chart(
    title: &str,
    contributors: &[crate::study::result::Contributor],
    d: &Disp,
) -> (String, Vec<HlmRow>, usize, usize, f64) {
    let mut all: Vec<_> = contributors
        .iter()
        .filter(|c| c.variance_share.is_finite())
        .collect();
    all.sort_by(|a, b| b.variance_share.total_cmp(&a.variance_share));
    let top: Vec<_> = all
        .iter()
        .filter(|c| c.variance_share >= NEGLIGIBLE_SHARE)
        .take(TOP_CONTRIBUTORS)
        .collect();
    let rest: f64 = all.iter().skip(top.len()).map(|c| c.variance_share).sum();
    let largest = top.first().map_or(0.0, |c| c.variance_share * 100.0);
    let svg = chart_or_note(
        BarChart::new(title, HIST_W, 110.0 + 28.0 * top.len().max(1) as f64).and_then(|b| {
            // Room right of the longest bar for its value label.
            let axis =
                Axis::linear("Share of variance", "%").range(0.0, nice_ceiling(largest * 1.2))?;
            Ok(b.subtitle(format!(
                "linearised (HLM: high-low-median) variance share · top {} of {} sources",
                top.len(),
                all.len()
            ))
            .value_axis(axis)
            .bars(
                top.iter()
                    .map(|c| (c.source.clone(), c.variance_share * 100.0)),
            )
            .value_suffix(" %")
            .value_digits(3)
            .render())
        }),
    );
    let rows = top
        .iter()
        .map(|c| HlmRow {
            source: c.source.clone(),
            share: fmt::share(c.variance_share),
            sigma: d.v(c.sigma),
            low: d.v(c.low),
            median: d.v(c.median),
            high: d.v(c.high),
        })
        .collect();
    (svg, rows, top.len(), all.len(), rest)
}

fn contributors(m: &MeasureResult) -> ContribBlock {
    let d = Disp::of(m);
    let (svg, rows, shown, all, rest) = share_chart(
        &format!("{}: share of variance", m.name),
        &m.contributors,
        &d,
    );
    let mut note = if all > shown {
        format!(
            "{} further sources contribute {} of the variance together.",
            all - shown,
            fmt::share(rest)
        )
    } else {
        format!("All {all} contributing sources shown.")
    };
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

/// Quantiles (p, value) of a capability record in increasing p: min (p = 0), the reported
/// quantiles, the 0.135 %, 50 % and 99.865 % quantiles, max (p = 1); non-finite values and
/// repeated p dropped.
fn quantile_points(c: &Capability) -> Vec<(f64, f64)> {
    let mut pts: Vec<(f64, f64)> = vec![(0.0, c.min), (0.00135, c.q00135), (0.5, c.q50)];
    pts.extend(c.quantiles.iter().map(|q| (q.p, q.value)));
    pts.push((0.99865, c.q99865));
    pts.push((1.0, c.max));
    pts.retain(|&(p, v)| p.is_finite() && v.is_finite() && (0.0..=1.0).contains(&p));
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    pts.dedup_by(|a, b| (a.0 - b.0).abs() < 1e-12);
    pts
}

/// Variable-width density bars between consecutive quantile points (p, x): bar i spans
/// x_i..x_(i+1) with height (p_(i+1) - p_i) / (x_(i+1) - x_i), so the bar areas are the
/// probabilities between the quantiles. Points whose x does not exceed the previous kept
/// point are merged into it. Returns (edges, heights).
fn quantile_density(pts: &[(f64, f64)]) -> (Vec<f64>, Vec<f64>) {
    let mut kept: Vec<(f64, f64)> = Vec::new();
    for &(p, x) in pts {
        match kept.last_mut() {
            Some(last) if x <= last.1 => last.0 = last.0.max(p),
            _ => kept.push((p, x)),
        }
    }
    if kept.len() < 2 {
        return (Vec::new(), Vec::new());
    }
    let edges: Vec<f64> = kept.iter().map(|k| k.1).collect();
    let heights = kept
        .windows(2)
        .map(|w| (w[1].0 - w[0].0) / (w[1].1 - w[0].1))
        .collect();
    (edges, heights)
}

fn mechanism(r: &StudyResult, m: &MechanismResult) -> MechanismView {
    let limit_kn = m.actuator_limit_n / 1e3;
    let c = &m.max_force.capability;
    let jam = &m.jam;
    let conf = fmt::percent(r.confidence);
    let limit_text = if m.own_limits() {
        format!(
            "Each actuator has its own limit ({}), and an actuator above its own limit jams the \
             flap",
            (0..m.actuator_limits_n.len())
                .map(|a| format!("actuator {} {} kN", a + 1, fmt::sig(m.limit_of(a) / 1e3, 4)))
                .collect::<Vec<_>>()
                .join(", ")
        )
    } else {
        format!("Actuator limit {} kN per actuator", fmt::sig(limit_kn, 4))
    };
    let summary = format!(
        "Every sample's track angles, roller offsets and clearances and panel stiffness scale \
         go through the force solver over {} stroke steps. {limit_text}; \
         max actuator force over the stroke: mean {} kN, 99.865 % quantile {} kN, largest {} kN.",
        m.stroke_steps,
        fmt::sig(c.mean / 1e3, 4),
        fmt::sig(c.q99865 / 1e3, 4),
        fmt::sig(c.max / 1e3, 4)
    );
    let pts = quantile_points(c);
    let jam_text = match &jam.probability {
        Some(p) => format!(
            "P(jam) = {} ({} interval {})",
            fmt::probability(p.value),
            conf,
            fmt::interval(p.lower, p.upper, fmt::probability)
        ),
        None => "P(jam) n/a".to_string(),
    };
    let kn_disp = Disp::new("kN", 1e-3, c.sigma_overall, c.mean);
    let mut outputs = vec![output_row(
        &format!("max actuator force ({})", every_actuator(m)),
        &m.max_force,
        &kn_disp,
    )];
    for (i, o) in m.actuator_max.iter().enumerate() {
        let d = Disp::new("kN", 1e-3, o.capability.sigma_overall, o.capability.mean);
        let dof = m
            .actuator_dofs
            .get(i)
            .map(|n| format!(" ({n})"))
            .unwrap_or_default();
        outputs.push(output_row(
            &format!("actuator {}{dof} max force", i + 1),
            o,
            &d,
        ));
    }
    if let Some(u) = &m.utilisation {
        outputs.push(output_row(
            "utilisation: largest force over its own limit (jammed above 1)",
            u,
            &Disp::new("", 1.0, u.capability.sigma_overall, u.capability.mean),
        ));
    }
    outputs.push(output_row(
        "stroke at the peak force",
        &m.peak_stroke,
        &Disp::new(
            "mm",
            1e3,
            m.peak_stroke.capability.sigma_overall,
            m.peak_stroke.capability.mean,
        ),
    ));
    for (i, o) in m.roller_max.iter().enumerate() {
        let d = Disp::new("kN", 1e-3, o.capability.sigma_overall, o.capability.mean);
        outputs.push(output_row(
            &format!(
                "roller {}{} max normal reaction",
                i + 1,
                m.roller_dofs
                    .get(i)
                    .map(|n| format!(" ({n})"))
                    .unwrap_or_default()
            ),
            o,
            &d,
        ));
    }
    let mut drivers: Vec<(&Driver, DriverRow)> =
        m.drivers.iter().map(|dr| (dr, driver_row(r, dr))).collect();
    drivers.sort_by(|a, b| {
        let key = |c: Option<f64>| c.filter(|v| v.is_finite()).map_or(-1.0, f64::abs);
        key(b.0.3).total_cmp(&key(a.0.3))
    });
    let mut drivers_note = format!(
        "Means over all {} solved samples and over the {} jammed ones; shift = (mean jammed − \
         mean all) / σ of the input; correlation: point-biserial correlation of the input \
         with the jam indicator. Sorted by the size of the correlation.",
        fmt::count(jam.trials),
        fmt::count(jam.events)
    );
    if jam.events == 0 {
        drivers_note.push_str(
            " No sample jammed in this run, so the jammed means and the correlations are n/a; \
             the rare-event estimator (or more samples) is needed to see what drives jamming.",
        );
    }
    MechanismView {
        summary,
        envelope: chart_or_note(envelope_chart(m)),
        envelope_caption: format!(
            "Largest |force| of {} at each stroke step over the first {} \
             samples of the run: median, 5-95 % band and largest value; the dash-dot line is \
             the actuator limit.",
            the_actuators(m),
            fmt::count(m.envelope.samples as u64)
        ),
        distribution: chart_or_note(distribution_chart(m, &pts)),
        distribution_caption: format!(
            "Bars of variable width between the quantiles the run keeps (min, 0.1 %, 0.135 %, \
             1 %, 5 %, 25 %, 50 %, 75 %, 95 %, 99 %, 99.865 %, 99.9 %, max); each bar's area \
             is the probability between its quantiles. Mean {} kN, σ {} kN.",
            kn_disp.v(c.mean),
            kn_disp.v(c.sigma_overall)
        ),
        exceedance: chart_or_note(exceedance_chart(m, &pts, r.confidence)),
        exceedance_caption: format!(
            "Probability that the max actuator force exceeds a value, read from the same \
             quantiles; at the limit, the jam probability with its interval: {jam_text}."
        ),
        outputs,
        drivers: drivers.into_iter().map(|d| d.1).collect(),
        drivers_note,
    }
}

fn output_row(name: &str, o: &OutputSummary, d: &Disp) -> OutputRow {
    let c = &o.capability;
    OutputRow {
        name: name.to_string(),
        unit: d.unit_text(),
        mean: d.v(c.mean),
        sigma: d.v(c.sigma_overall),
        q00135: d.v(c.q00135),
        q50: d.v(c.q50),
        q99865: d.v(c.q99865),
        max: d.v(c.max),
    }
}

fn driver_row(r: &StudyResult, dr: &Driver) -> DriverRow {
    let (name, mean_all, mean_jam, corr) = dr;
    let meas = r.measures.iter().find(|m| &m.name == name);
    let d = meas.map_or_else(|| Disp::new("", 1.0, f64::NAN, f64::NAN), Disp::of);
    let sigma = meas.map_or(f64::NAN, |m| m.mc.capability.sigma_overall);
    let shift = match mean_jam {
        Some(j) if sigma > 0.0 && sigma.is_finite() => fmt::signed((j - mean_all) / sigma, 2),
        _ => fmt::NA.to_string(),
    };
    DriverRow {
        name: name.clone(),
        unit: d.unit_text(),
        mean_all: d.v(*mean_all),
        mean_jam: mean_jam.map_or_else(|| fmt::NA.to_string(), |v| d.v(v)),
        shift,
        correlation: corr.map_or_else(|| fmt::NA.to_string(), |v| fmt::signed(v, 3)),
    }
}

/// The force envelope along the stroke, kN over mm.
fn envelope_chart(m: &MechanismResult) -> Result<String, PlotError> {
    let e = &m.envelope;
    let n = [
        e.stroke_m.len(),
        e.p05_n.len(),
        e.p50_n.len(),
        e.p95_n.len(),
        e.max_n.len(),
    ]
    .into_iter()
    .min()
    .unwrap_or(0);
    let xs: Vec<f64> = e.stroke_m[..n].iter().map(|s| s * 1e3).collect();
    let kn = |v: &[f64]| -> Vec<f64> { v[..n].iter().map(|f| f / 1e3).collect() };
    // Headroom above the limit and the largest force, so neither sits on the frame.
    let highest = e.max_n[..n]
        .iter()
        .chain(e.p95_n[..n].iter())
        .chain(std::iter::once(&m.actuator_limit_n))
        .filter(|v| v.is_finite())
        .fold(0.0f64, |a, &b| a.max(b / 1e3));
    let top = nice_ceiling(1.1 * highest);
    let mut ch = Chart::new("Actuator force along the stroke", WIDE_W, 420.0)?
        .subtitle(format!(
            "max |force| of {} · {} samples · {} stroke steps",
            the_actuators(m),
            fmt::count(e.samples as u64),
            n
        ))
        .x_axis(Axis::linear("Stroke", "mm"))
        .y_axis(Axis::linear("Actuator force", "kN").range(0.0, top)?)
        .legend(LegendPosition::TopLeft)
        .band(
            Band::new("5-95 % band", &xs, &kn(&e.p05_n), &kn(&e.p95_n))?
                .colour(Colour::grey(0.3))
                .opacity(0.3),
        )
        .line(
            Series::new("median", &xs, &kn(&e.p50_n))?
                .colour(Colour::BLACK)
                .style(LineStyle::Solid)
                .width(2.0),
        )
        .line(
            Series::new("largest of the samples", &xs, &kn(&e.max_n))?
                .colour(Colour::grey(0.25))
                .style(LineStyle::Dashed)
                .width(1.4),
        );
    for (limit, label) in limit_lines(m) {
        ch = ch.ref_line(
            RefLine::horizontal(limit, format!("{label} {} kN", fmt::sig(limit, 4)))
                .colour(Colour::BLACK)
                .style(LineStyle::DashDot)
                .width(1.8),
        );
    }
    Ok(ch.render())
}

/// The max actuator force distribution from its quantiles, with the limit.
fn distribution_chart(m: &MechanismResult, pts: &[(f64, f64)]) -> Result<String, PlotError> {
    let kn: Vec<(f64, f64)> = pts.iter().map(|&(p, x)| (p, x / 1e3)).collect();
    let (edges, heights) = quantile_density(&kn);
    // Quantiles close together (0.1 % and 0.135 %) would stand as a spike: bins narrower than
    // 1 % of the range join their neighbours, each bar keeping its probability.
    let (edges, heights) = match (edges.first(), edges.last()) {
        (Some(&a), Some(&z)) if z > a => {
            let width = |w: &[f64]| w[1] - w[0];
            let masses: Vec<f64> = heights
                .iter()
                .zip(edges.windows(2))
                .map(|(h, w)| h * width(w))
                .collect();
            let (e, m) = merge_narrow_bins(&edges, &masses, 0.01 * (z - a));
            let h = m
                .iter()
                .zip(e.windows(2))
                .map(|(m, w)| m / width(w))
                .collect();
            (e, h)
        }
        _ => (edges, heights),
    };
    // Headroom above the tallest bar, so the legend leaves it whole.
    let tallest = heights
        .iter()
        .copied()
        .filter(|h| h.is_finite())
        .fold(0.0f64, f64::max);
    let mut y_axis = Axis::linear("Probability density", "1/kN");
    if tallest > 0.0 {
        y_axis = y_axis.range(0.0, nice_ceiling(1.25 * tallest))?;
    }
    let mut ch = Chart::new("Max actuator force over the stroke", HIST_W, 340.0)?
        .subtitle("density between the run's quantiles (variable-width bins)")
        .x_axis(Axis::linear("Max actuator force", "kN"))
        .y_axis(y_axis)
        .legend(LegendPosition::TopLeft)
        .histogram(Histogram::new("probability density", &edges, &heights)?.fill(Fill::grey(0.8)));
    for (limit, label) in limit_lines(m) {
        ch = ch.ref_line(
            RefLine::vertical(limit, label)
                .colour(Colour::BLACK)
                .style(LineStyle::DashDot)
                .width(1.8),
        );
    }
    Ok(ch.render())
}

/// The limit lines of the force charts, kN, with their labels: the common limit, or one line
/// per distinct limit of actuators with limits of their own, naming the actuators.
fn limit_lines(m: &MechanismResult) -> Vec<(f64, String)> {
    if !m.own_limits() {
        return if m.actuator_limit_n.is_finite() {
            vec![(m.actuator_limit_n / 1e3, "limit".to_string())]
        } else {
            Vec::new()
        };
    }
    let mut distinct: Vec<f64> = m.actuator_limits_n.clone();
    distinct.sort_by(f64::total_cmp);
    distinct.dedup();
    distinct
        .into_iter()
        .map(|l| {
            let who: Vec<String> = (0..m.actuator_limits_n.len())
                .filter(|&a| m.limit_of(a) == l)
                .map(|a| (a + 1).to_string())
                .collect();
            let s = if who.len() == 1 { "" } else { "s" };
            (l / 1e3, format!("limit of actuator{s} {}", who.join(", ")))
        })
        .collect()
}

/// Exceedance probability of the max actuator force on a log axis, with the jam estimate
/// and its interval at the limit.
fn exceedance_chart(
    m: &MechanismResult,
    pts: &[(f64, f64)],
    confidence: f64,
) -> Result<String, PlotError> {
    let curve: Vec<(f64, f64)> = pts
        .iter()
        .filter(|&&(p, _)| p < 1.0)
        .map(|&(p, x)| (x / 1e3, 1.0 - p))
        .collect();
    let limit = m.actuator_limit_n / 1e3;
    // Room on both sides, so the limit and the jam estimate do not sit on the frame.
    let (lo, hi) = curve
        .iter()
        .map(|p| p.0)
        .chain([limit, m.max_force.capability.max / 1e3])
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    let mut x_axis = Axis::linear("Max actuator force", "kN");
    if hi > lo {
        let pad = 0.05 * (hi - lo);
        x_axis = x_axis.range(lo - pad, hi + pad)?;
    }
    let mut ch = Chart::new("Exceedance of the max actuator force", HIST_W, 340.0)?
        .subtitle("P(max force > x) from the run's quantiles")
        .x_axis(x_axis)
        .y_axis(Axis::log10("Probability of exceeding", ""))
        .legend(LegendPosition::BottomLeft)
        .line(
            Series::from_points("quantiles of the run", curve)
                .colour(Colour::BLACK)
                .style(LineStyle::Solid)
                .width(1.4)
                .marker(Marker::Circle),
        );
    // With limits of their own, the jam is not the largest force above one value: no marker.
    if let Some(p) = m.jam.probability.as_ref().filter(|_| !m.own_limits()) {
        let conf = fmt::percent(confidence);
        if p.value > 0.0 {
            ch = ch
                .line(
                    Series::from_points(
                        format!("jam probability, {conf} interval"),
                        [(limit, p.lower), (limit, p.upper)],
                    )
                    .colour(Colour::grey(0.3))
                    .style(LineStyle::Solid)
                    .width(2.5)
                    .marker(Marker::Diamond),
                )
                .line(
                    Series::from_points("", [(limit, p.value)])
                        .colour(Colour::BLACK)
                        .marker(Marker::Square),
                );
        } else {
            ch = ch.line(
                Series::from_points(format!("no jam: {conf} upper bound"), [(limit, p.upper)])
                    .colour(Colour::BLACK)
                    .marker(Marker::Triangle),
            );
        }
    }
    for (limit, label) in limit_lines(m) {
        ch = ch.ref_line(
            RefLine::vertical(limit, label)
                .colour(Colour::BLACK)
                .style(LineStyle::DashDot)
                .width(1.8),
        );
    }
    Ok(ch.render())
}

/// The allowable misalignment of a boundary at stiffness scale `k`.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Allowable {
    /// Solved, rad (linear between the neighbouring solved points).
    Rad(f64),
    /// Even aligned tracks exceed the limit.
    JamsAligned,
    /// The limit is not reached in the swept range (rad: the range end).
    Beyond(f64),
    /// `k` is outside the swept stiffness range.
    OutOfRange,
}

/// Reads boundary `b` at stiffness scale `k`.
fn allowable_at(b: &Boundary, k: f64) -> Allowable {
    let mut pts: Vec<_> = b
        .solved
        .iter()
        .filter(|p| p.stiffness_scale.is_finite())
        .collect();
    pts.sort_by(|a, b| a.stiffness_scale.total_cmp(&b.stiffness_scale));
    let of = |p: &crate::mechanism::sweep::BoundaryPoint| match p.status {
        BoundaryStatus::Solved => Allowable::Rad(p.max_misalign_rad),
        BoundaryStatus::JamsWhenAligned => Allowable::JamsAligned,
        BoundaryStatus::BeyondRange => Allowable::Beyond(p.max_misalign_rad),
    };
    for w in pts.windows(2) {
        let (a, z) = (w[0], w[1]);
        if k < a.stiffness_scale || k > z.stiffness_scale {
            continue;
        }
        let t = if z.stiffness_scale > a.stiffness_scale {
            (k - a.stiffness_scale) / (z.stiffness_scale - a.stiffness_scale)
        } else {
            0.0
        };
        return match (of(a), of(z)) {
            (Allowable::Rad(x), Allowable::Rad(y)) => Allowable::Rad(x + (y - x) * t),
            (near, far) => {
                if t <= 0.5 {
                    near
                } else {
                    far
                }
            }
        };
    }
    match pts.as_slice() {
        [only] if only.stiffness_scale == k => of(only),
        _ => Allowable::OutOfRange,
    }
}

fn design(r: &StudyResult, s: &SweepResult, name: &str) -> DesignView {
    // The study's own samples on the chart: (stiffness scale, misalignment of the swept track),
    // when the sweep misaligns roller 1 as the coupled study's load case does.
    let overlay: Option<Vec<(f64, f64)>> = r.mechanism.as_ref().and_then(|m| {
        (s.settings.roller == 0 && !m.envelope.misalignment_samples.is_empty())
            .then(|| m.envelope.misalignment_samples.clone())
    });
    let limit = r.mechanism.as_ref().map(|m| m.actuator_limit_n);
    let bytes = crate::report::sweep::render_svg_with(s, name, limit, overlay.as_deref());
    let svg = String::from_utf8(bytes)
        .unwrap_or_else(|e| String::from_utf8_lossy(e.as_bytes()).into_owned());
    let scale = 1.0;
    let mut bounds: Vec<&Boundary> = s.boundaries.iter().collect();
    bounds.sort_by(|a, b| a.limit_n.total_cmp(&b.limit_n));
    let allowable = bounds
        .iter()
        .map(|b| AllowRow {
            limit: format!("{} kN", fmt::sig(b.limit_n / 1e3, 4)),
            value: match allowable_at(b, scale) {
                Allowable::Rad(t) => fmt::fixed(t.to_degrees(), 3),
                Allowable::JamsAligned => "0: jams even when aligned".to_string(),
                Allowable::Beyond(t) => format!("above {}", fmt::sig(t.to_degrees(), 3)),
                Allowable::OutOfRange => "n/a: outside the swept stiffness range".to_string(),
            },
        })
        .collect();
    let drivers: Vec<&str> = r
        .mechanism
        .as_ref()
        .map(|m| m.drivers.iter().map(|d| d.0.as_str()).collect())
        .unwrap_or_default();
    let study = r
        .measures
        .iter()
        .enumerate()
        .filter(|&(i, _)| !is_interference(r, i))
        .map(|(_, m)| m)
        .filter(|m| {
            m.unit == "deg"
                || ((m.unit.is_empty() || m.unit == "1") && drivers.contains(&m.name.as_str()))
        })
        .map(|m| {
            let d = Disp::of(m);
            let c = &m.mc.capability;
            QuantileRow {
                name: m.name.clone(),
                unit: d.unit_text(),
                q00135: d.v(c.q00135),
                q50: d.v(c.q50),
                q99865: d.v(c.q99865),
            }
        })
        .collect();
    DesignView {
        intro: format!(
            "The paper's design procedure (section 5, Fig. 6): the max actuator force over the \
             stroke on a grid of track misalignment at roller {} and panel stiffness scale, \
             and the exact boundary at each actuator limit (below it the flap operates, above \
             it it jams). The allowable misalignment is the specification limit the tolerance \
             study has to meet.",
            s.settings.roller + 1
        ),
        svg,
        caption: "Heatmap: max actuator force of the grid; lines: the boundaries solved by \
                  bisection, one per actuator limit, each named at its right end; markers on \
                  them: what interpolating the grid would give; hatched: above the boundary of \
                  the limit the study uses, where the flap jams."
            .to_string(),
        scale: fmt::sig(scale, 3),
        allowable,
        study,
        overlay_note: match &overlay {
            Some(v) => format!(
                "The dots are the first {} samples of the study: panel stiffness scale against the \
                 misalignment of track 1 (assembly tolerances plus the in-flight load case), the \
                 solver's own inputs. Compare with the allowable misalignment above.",
                v.len()
            ),
            None => "The study's samples are not drawn: the sweep misaligns another roller than the \
                     study's load case, or the study has no coupled mechanism. Compare the allowable \
                     misalignment with the quantiles of the study's angles above."
                .to_string(),
        },
    }
}

// ------------------------------------------------------------------------------------------

/// Number formatting for the report: significant digits, fixed decimals, probabilities,
/// PPM, percentages, counts and durations; every helper writes "n/a" for non-finite input.
mod fmt {
    use crate::plot::format_sig;

    /// Text for a value that cannot be shown.
    pub(super) const NA: &str = "n/a";
    /// Text for a value that does not apply (no limit).
    pub(super) const DASH: &str = "–";

    const SUPERSCRIPT: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];

    /// An exponent as superscript characters (`-7` -> `⁻⁷`).
    fn superscript(e: &str) -> String {
        e.chars()
            .map(|c| match c {
                '-' => '⁻',
                '+' => '⁺',
                d => d.to_digit(10).map_or(d, |k| SUPERSCRIPT[k as usize]),
            })
            .collect()
    }

    /// `1.50` -> `1.5`, `2.000` -> `2`.
    fn trim_zeros(s: &str) -> &str {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.')
        } else {
            s
        }
    }

    /// `digits` significant digits, trailing zeros removed: plain decimals for magnitudes in
    /// [1e-3, 1e6), else `2.5×10⁻⁷`.
    pub(super) fn sig(v: f64, digits: usize) -> String {
        if !v.is_finite() {
            return NA.to_string();
        }
        let s = format_sig(v, digits);
        match s.split_once('e') {
            Some((m, e)) => format!("{m}×10{}", superscript(e)),
            None => s,
        }
    }

    /// Fixed `decimals` (at most 12); never `-0.00`.
    pub(super) fn fixed(v: f64, decimals: usize) -> String {
        if !v.is_finite() {
            return NA.to_string();
        }
        let s = format!("{:.*}", decimals.min(12), v);
        match s.strip_prefix('-') {
            Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
            _ => s,
        }
    }

    /// With an explicit sign: `+0.45`, `-1.20`.
    pub(super) fn signed(v: f64, decimals: usize) -> String {
        let s = fixed(v, decimals);
        if s == NA || s.starts_with('-') || s.trim_start_matches(['0', '.']).is_empty() {
            s
        } else {
            format!("+{s}")
        }
    }

    /// Decimals that show a spread `sigma` with three significant digits (0..=9); without a
    /// spread, those that show `typical` with four (0..=6), else 4.
    pub(super) fn decimals_for(sigma: f64, typical: f64) -> usize {
        let s = sigma.abs();
        if s.is_finite() && s > 0.0 {
            return (2.0 - s.log10().floor()).clamp(0.0, 9.0) as usize;
        }
        let t = typical.abs();
        if t.is_finite() && t > 0.0 {
            return (3.0 - t.log10().floor()).clamp(0.0, 6.0) as usize;
        }
        4
    }

    /// A rate: grouped digits below a million (`20 000`), else `3.2×10⁶`.
    pub(super) fn rate(v: f64) -> String {
        if (0.0..1e6).contains(&v) {
            let r: f64 = sig(v, 3).parse().unwrap_or(v);
            count(r.round() as u64)
        } else {
            sig(v, 3)
        }
    }

    /// A share of variance 0..1: `16.4 %`, `9.0 %`, `0.25 %`, `< 0.01 %`.
    pub(super) fn share(v: f64) -> String {
        let pc = v * 100.0;
        if !pc.is_finite() {
            NA.to_string()
        } else if pc >= 1.0 {
            format!("{} %", fixed(pc, 1))
        } else if pc >= 0.01 {
            format!("{} %", fixed(pc, 2))
        } else if pc > 0.0 {
            "< 0.01 %".to_string()
        } else {
            "0 %".to_string()
        }
    }

    /// A capability index: 2 decimals below 100 in magnitude, 3 significant digits above.
    pub(super) fn index(v: f64) -> String {
        if v.is_finite() && v.abs() >= 100.0 {
            sig(v, 3)
        } else {
            fixed(v, 2)
        }
    }

    /// `[lo, hi]` with each end formatted by `f`.
    pub(super) fn interval(lo: f64, hi: f64, f: fn(f64) -> String) -> String {
        format!("[{}, {}]", f(lo), f(hi))
    }

    /// Parts per million: `0`, 3 significant digits from 1 up, 2 below, `< 0.001` below
    /// 0.001 (a probability below 10⁻⁹ says nothing a reviewer can use).
    pub(super) fn ppm(v: f64) -> String {
        if v == 0.0 {
            "0".to_string()
        } else if v.abs() < 1e-3 {
            "< 0.001".to_string()
        } else if v.abs() >= 1.0 {
            sig(v, 3)
        } else {
            sig(v, 2)
        }
    }

    /// A probability: `0` exactly, 3 significant digits, `1.23×10⁻⁴` below 0.01.
    pub(super) fn probability(p: f64) -> String {
        if !p.is_finite() {
            return NA.to_string();
        }
        if p == 0.0 {
            return "0".to_string();
        }
        if p.abs() < 0.01 {
            let s = format!("{p:.2e}");
            let (m, e) = s.split_once('e').unwrap_or((s.as_str(), "0"));
            return format!("{}×10{}", trim_zeros(m), superscript(e));
        }
        sig(p, 3)
    }

    /// A fraction as a percentage with 3 significant digits: `41.5 %`; below 0.001 %:
    /// `< 0.001 %`.
    pub(super) fn percent(share: f64) -> String {
        if !share.is_finite() {
            return NA.to_string();
        }
        let pc = share * 100.0;
        if pc != 0.0 && pc.abs() < 1e-3 {
            return "< 0.001 %".to_string();
        }
        format!("{} %", sig(pc, 3))
    }

    /// An integer with narrow no-break spaces between groups of three digits: `20 000`.
    pub(super) fn count(n: u64) -> String {
        let digits = n.to_string();
        let mut out = String::with_capacity(digits.len() + digits.len() / 3 * 3);
        for (i, ch) in digits.chars().enumerate() {
            if i > 0 && (digits.len() - i).is_multiple_of(3) {
                out.push('\u{202f}');
            }
            out.push(ch);
        }
        out
    }

    /// A duration in s: `850 ms`, `1.23 s`, `2 min 05 s`, `1 h 02 min`.
    pub(super) fn duration(s: f64) -> String {
        if !(s.is_finite() && s >= 0.0) {
            return NA.to_string();
        }
        if s < 1.0 {
            format!("{} ms", sig(s * 1e3, 3))
        } else if s < 60.0 {
            format!("{} s", sig(s, 3))
        } else if s < 3600.0 {
            let t = s.round() as u64;
            format!("{} min {:02} s", t / 60, t % 60)
        } else {
            let t = (s / 60.0).round() as u64;
            format!("{} h {:02} min", t / 60, t % 60)
        }
    }

    #[cfg(test)]
    mod tests {
        use super::*;

        // Expected strings are worked by hand from the rules in each doc line.

        #[test]
        fn significant_digits_and_superscript_exponents() {
            assert_eq!(sig(1234.567, 3), "1230");
            assert_eq!(sig(0.000_25, 2), "2.5×10⁻⁴");
            assert_eq!(sig(3.2e6, 2), "3.2×10⁶");
            assert_eq!(sig(0.1 + 0.2, 3), "0.3");
            assert_eq!(sig(f64::NAN, 3), NA);
            assert_eq!(sig(f64::INFINITY, 3), NA);
        }

        #[test]
        fn fixed_decimals_never_negative_zero() {
            assert_eq!(fixed(-0.000_04, 3), "0.000");
            assert_eq!(fixed(-0.0, 2), "0.00");
            assert_eq!(fixed(2.345_67, 2), "2.35");
            assert_eq!(fixed(-1.5, 1), "-1.5");
            assert_eq!(fixed(f64::NEG_INFINITY, 2), NA);
            assert_eq!(signed(0.45, 2), "+0.45");
            assert_eq!(signed(-1.2, 2), "-1.20");
            assert_eq!(signed(0.0, 2), "0.00");
            assert_eq!(signed(f64::NAN, 2), NA);
        }

        #[test]
        fn decimals_follow_the_spread() {
            // sigma 0.0123 -> 0.0123 (4 decimals); 1.5 -> 1.50; 123 -> 123; 0.1 -> 0.100.
            assert_eq!(decimals_for(0.0123, 1.0), 4);
            assert_eq!(decimals_for(1.5, 1.0), 2);
            assert_eq!(decimals_for(123.0, 1.0), 0);
            assert_eq!(decimals_for(0.1, 1.0), 3);
            assert_eq!(decimals_for(1e-15, 1.0), 9);
            // No spread: four significant digits of the value (400 -> 400.0, 0.25 -> 0.2500).
            assert_eq!(decimals_for(0.0, 400.0), 1);
            assert_eq!(decimals_for(0.0, 0.25), 4);
            assert_eq!(decimals_for(f64::NAN, f64::NAN), 4);
        }

        #[test]
        fn indices_ppm_probabilities_and_percentages() {
            assert_eq!(index(1.3349), "1.33");
            assert_eq!(index(-0.456), "-0.46");
            assert_eq!(index(1234.0), "1230");
            assert_eq!(index(f64::NAN), NA);
            assert_eq!(interval(1.21, 1.456, index), "[1.21, 1.46]");
            assert_eq!(ppm(0.0), "0");
            assert_eq!(ppm(1350.2), "1350");
            assert_eq!(ppm(0.0123), "0.012");
            assert_eq!(ppm(1.7e-93), "< 0.001");
            assert_eq!(probability(0.0), "0");
            assert_eq!(probability(1.5e-4), "1.5×10⁻⁴");
            assert_eq!(probability(0.001_234_5), "1.23×10⁻³");
            assert_eq!(probability(0.25), "0.25");
            assert_eq!(probability(f64::NAN), NA);
            assert_eq!(percent(0.415), "41.5 %");
            assert_eq!(percent(0.95), "95 %");
            assert_eq!(percent(1e-7), "< 0.001 %");
            assert_eq!(percent(0.0), "0 %");
        }

        #[test]
        fn counts_and_durations() {
            assert_eq!(count(0), "0");
            assert_eq!(count(999), "999");
            assert_eq!(count(20_000), "20\u{202f}000");
            assert_eq!(count(1_234_567), "1\u{202f}234\u{202f}567");
            assert_eq!(duration(0.85), "850 ms");
            assert_eq!(duration(1.234), "1.23 s");
            assert_eq!(duration(125.0), "2 min 05 s");
            assert_eq!(duration(3720.0), "1 h 02 min");
            assert_eq!(duration(f64::NAN), NA);
            assert_eq!(rate(20_000.0), "20\u{202f}000");
            assert_eq!(rate(123_456.0), "123\u{202f}000");
            assert_eq!(rate(3.2e6), "3.2×10⁶");
            assert_eq!(share(0.164), "16.4 %");
            assert_eq!(share(0.09), "9.0 %");
            assert_eq!(share(0.0025), "0.25 %");
            assert_eq!(share(1e-9), "< 0.01 %");
            assert_eq!(share(f64::NAN), NA);
        }
    }
}

// ------------------------------------------------------------------------------------------

/// A small Mustache-like template engine over a `serde_json::Value`.
///
/// Tags: `{{name}}` the value HTML-escaped (strings, numbers, booleans; null shows "n/a");
/// `{{{name}}}` the value unescaped (trusted SVG from the plot module); `{{#name}}…{{/name}}`
/// repeats the body for each element of a list, or renders it once with the value as context
/// when it is a non-empty object or string or `true`; `{{?name}}…{{/name}}` renders the body
/// once, without changing the context, when the value is truthy (non-empty list, `true`,
/// non-empty string, number, object); `{{^name}}…{{/name}}` renders it when the value is
/// falsy; `{{! comment }}`. Names are dotted paths looked up from the innermost context out;
/// `.` is the current context. A name missing from the model is an error, so the template and
/// the view-model cannot drift apart silently.
mod template {
    use serde_json::Value;

    /// Why a template could not be filled.
    #[derive(Debug, Clone, PartialEq, thiserror::Error)]
    pub(super) enum TemplateError {
        /// Malformed template.
        #[error("template byte {at}: {message}")]
        Syntax {
            /// Byte offset of the offending tag.
            at: usize,
            /// What is wrong.
            message: String,
        },
        /// A name the model does not have.
        #[error("template names `{0}`, which the report model does not have")]
        Missing(String),
        /// A list or object where text is expected.
        #[error("template writes `{0}` as text, but it is a list or object")]
        NotText(String),
        /// The model could not be serialised.
        #[error("the report model could not be serialised: {0}")]
        Model(String),
    }

    /// Kind of section.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub(super) enum Kind {
        /// `#`: iterate or enter.
        Each,
        /// `?`: render once when truthy.
        If,
        /// `^`: render once when falsy.
        Not,
    }

    /// A parsed template element.
    #[derive(Debug, PartialEq)]
    pub(super) enum Node<'t> {
        /// Literal text.
        Text(&'t str),
        /// A value, escaped unless `raw`.
        Var { name: &'t str, raw: bool },
        /// A section with its body.
        Section {
            name: &'t str,
            kind: Kind,
            body: Vec<Node<'t>>,
        },
    }

    /// Parses `src` into nodes.
    pub(super) fn parse(src: &str) -> Result<Vec<Node<'_>>, TemplateError> {
        let syntax = |at: usize, message: String| TemplateError::Syntax { at, message };
        // Open sections: (name, kind, the nodes before it, offset).
        let mut open: Vec<(&str, Kind, Vec<Node>, usize)> = Vec::new();
        let mut cur: Vec<Node> = Vec::new();
        let mut pos = 0;
        while let Some(i) = src[pos..].find("{{") {
            let at = pos + i;
            if i > 0 {
                cur.push(Node::Text(&src[pos..at]));
            }
            let raw = src[at + 2..].starts_with('{');
            let (start, close) = if raw { (at + 3, "}}}") } else { (at + 2, "}}") };
            let end = src[start..]
                .find(close)
                .map(|e| start + e)
                .ok_or_else(|| syntax(at, format!("`{{{{` without a closing `{close}`")))?;
            let tag = src[start..end].trim();
            pos = end + close.len();
            if tag.is_empty() {
                return Err(syntax(at, "empty tag".into()));
            }
            if raw {
                cur.push(Node::Var {
                    name: tag,
                    raw: true,
                });
                continue;
            }
            let (sigil, rest) = tag.split_at(1);
            let kind = match sigil {
                "#" => Some(Kind::Each),
                "?" => Some(Kind::If),
                "^" => Some(Kind::Not),
                _ => None,
            };
            if let Some(kind) = kind {
                open.push((rest.trim(), kind, std::mem::take(&mut cur), at));
            } else if sigil == "/" {
                let name = rest.trim();
                let Some((open_name, kind, before, _)) = open.pop() else {
                    return Err(syntax(
                        at,
                        format!("`{{{{/{name}}}}}` closes no open section"),
                    ));
                };
                if open_name != name {
                    return Err(syntax(
                        at,
                        format!("`{{{{/{name}}}}}` closes section `{open_name}`"),
                    ));
                }
                let body = std::mem::replace(&mut cur, before);
                cur.push(Node::Section {
                    name: open_name,
                    kind,
                    body,
                });
            } else if sigil != "!" {
                cur.push(Node::Var {
                    name: tag,
                    raw: false,
                });
            }
        }
        if pos < src.len() {
            cur.push(Node::Text(&src[pos..]));
        }
        if let Some((name, _, _, at)) = open.last() {
            return Err(syntax(*at, format!("section `{name}` is never closed")));
        }
        Ok(cur)
    }

    /// Appends `s` escaped for HTML text and double- or single-quoted attributes.
    pub(super) fn escape_into(out: &mut String, s: &str) {
        for c in s.chars() {
            match c {
                '&' => out.push_str("&amp;"),
                '<' => out.push_str("&lt;"),
                '>' => out.push_str("&gt;"),
                '"' => out.push_str("&quot;"),
                '\'' => out.push_str("&#39;"),
                c => out.push(c),
            }
        }
    }

    /// `s` escaped for HTML.
    pub(super) fn escape(s: &str) -> String {
        let mut out = String::with_capacity(s.len());
        escape_into(&mut out, s);
        out
    }

    /// Fills `nodes` from `model`.
    pub(super) fn render(nodes: &[Node], model: &Value) -> Result<String, TemplateError> {
        let mut out = String::new();
        let mut stack = vec![model];
        render_into(nodes, &mut stack, &mut out)?;
        Ok(out)
    }

    /// Looks a dotted name up from the innermost context out.
    fn lookup<'v>(stack: &[&'v Value], name: &str) -> Option<&'v Value> {
        if name == "." {
            return stack.last().copied();
        }
        let mut parts = name.split('.');
        let first = parts.next()?;
        let mut v = stack.iter().rev().find_map(|ctx| ctx.get(first))?;
        for p in parts {
            v = v.get(p)?;
        }
        Some(v)
    }

    /// Mustache truthiness.
    fn truthy(v: &Value) -> bool {
        match v {
            Value::Null => false,
            Value::Bool(b) => *b,
            Value::Array(a) => !a.is_empty(),
            Value::String(s) => !s.is_empty(),
            Value::Number(_) | Value::Object(_) => true,
        }
    }

    fn render_into(
        nodes: &[Node],
        stack: &mut Vec<&Value>,
        out: &mut String,
    ) -> Result<(), TemplateError> {
        for n in nodes {
            match n {
                Node::Text(t) => out.push_str(t),
                Node::Var { name, raw } => {
                    let v = lookup(stack, name)
                        .ok_or_else(|| TemplateError::Missing(name.to_string()))?;
                    let text = match v {
                        Value::String(s) => s.clone(),
                        Value::Number(x) => x.to_string(),
                        Value::Bool(b) => b.to_string(),
                        Value::Null => super::fmt::NA.to_string(),
                        _ => return Err(TemplateError::NotText(name.to_string())),
                    };
                    if *raw {
                        out.push_str(&text);
                    } else {
                        escape_into(out, &text);
                    }
                }
                Node::Section { name, kind, body } => {
                    let v = lookup(stack, name)
                        .ok_or_else(|| TemplateError::Missing(name.to_string()))?;
                    match (kind, v) {
                        (Kind::Not, v) if !truthy(v) => render_into(body, stack, out)?,
                        (Kind::If, v) if truthy(v) => render_into(body, stack, out)?,
                        (Kind::Each, Value::Array(items)) => {
                            for item in items {
                                stack.push(item);
                                let r = render_into(body, stack, out);
                                stack.pop();
                                r?;
                            }
                        }
                        (Kind::Each, v) if truthy(v) => {
                            stack.push(v);
                            let r = render_into(body, stack, out);
                            stack.pop();
                            r?;
                        }
                        _ => {}
                    }
                }
            }
        }
        Ok(())
    }

    #[cfg(test)]
    mod tests {
        use super::*;
        use serde_json::json;

        fn fill(t: &str, model: &Value) -> Result<String, TemplateError> {
            render(&parse(t)?, model)
        }

        #[test]
        fn values_are_escaped_unless_triple() {
            let m = json!({"a": "<b>&'\"", "svg": "<svg/>", "n": 3, "t": true, "z": null});
            assert_eq!(
                fill("{{a}}|{{{svg}}}|{{n}}|{{t}}|{{z}}", &m).unwrap(),
                "&lt;b&gt;&amp;&#39;&quot;|<svg/>|3|true|n/a"
            );
        }

        #[test]
        fn sections_iterate_enter_test_and_invert() {
            let m = json!({
                "rows": [{"x": "1"}, {"x": "2"}],
                "none": [],
                "obj": {"y": "in"},
                "top": "outer",
                "list": ["p", "q"],
                "off": false
            });
            let t = "{{?rows}}<t>{{#rows}}[{{x}}{{top}}]{{/rows}}</t>{{/rows}}\
                     {{?none}}never{{/none}}{{^none}}empty{{/none}}\
                     {{#obj}}{{y}}/{{top}}{{/obj}}{{#list}}{{.}},{{/list}}\
                     {{#off}}no{{/off}}{{^off}}yes{{/off}}{{! a comment }}{{obj.y}}";
            assert_eq!(
                fill(t, &m).unwrap(),
                "<t>[1outer][2outer]</t>emptyin/outerp,q,yesin"
            );
        }

        #[test]
        fn nested_sections_of_the_same_name_match_inner_first() {
            let m = json!({"r": ["a", "b"]});
            assert_eq!(fill("{{?r}}({{#r}}{{.}}{{/r}}){{/r}}", &m).unwrap(), "(ab)");
        }

        #[test]
        fn errors_name_the_problem() {
            let m = json!({"a": "x", "l": [1]});
            assert_eq!(fill("{{b}}", &m), Err(TemplateError::Missing("b".into())));
            assert_eq!(fill("{{l}}", &m), Err(TemplateError::NotText("l".into())));
            assert!(matches!(
                parse("x {{a"),
                Err(TemplateError::Syntax { at: 2, .. })
            ));
            assert!(matches!(
                parse("{{#a}}{{/b}}"),
                Err(TemplateError::Syntax { at: 6, .. })
            ));
            assert!(matches!(
                parse("{{#a}}x"),
                Err(TemplateError::Syntax { at: 0, .. })
            ));
            assert!(matches!(parse("{{/a}}"), Err(TemplateError::Syntax { .. })));
        }
    }
}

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
