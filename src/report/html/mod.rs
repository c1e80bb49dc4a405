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

mod capability;
mod charts;
mod design;
mod fmt;
mod mechanism;
mod pretension;
mod summary;
mod template;

use capability::*;
use charts::*;
use design::*;
use mechanism::*;
use pretension::*;
use serde::Serialize;
use summary::*;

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
