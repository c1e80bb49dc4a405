//! Section 6 of the report: the pretension per roller (the designed-in interference judged
//! against its own band).

use super::*;

/// Section 6.
#[derive(Serialize)]
pub(super) struct PretensionView {
    pub(super) definition: String,
    pub(super) rows: Vec<PretensionRow>,
    pub(super) figures: Vec<Figure>,
}

/// One roller.
#[derive(Serialize)]
pub(super) struct PretensionRow {
    pub(super) class: &'static str,
    pub(super) name: String,
    pub(super) min_diameter: String,
    pub(super) always: String,
    pub(super) smallest: String,
    pub(super) pretension: String,
    /// The interference with every input at its mean (what no tightening removes).
    pub(super) systematic: String,
    pub(super) fit: String,
    /// The roller whose force-solver fit this is.
    pub(super) solver: String,
    pub(super) probability: String,
    pub(super) interval: String,
    /// Cpk of the interference measure against its limit 0 (as the terminal shows it).
    pub(super) cpk: String,
    pub(super) cpk_ci: String,
}

/// Whether measure `i` is the interference measure of a roller (shown in section 6).
pub(super) fn is_interference(r: &StudyResult, i: usize) -> bool {
    r.pretension.iter().any(|p| p.interference_measure == i)
}

pub(super) fn pretension(r: &StudyResult) -> PretensionView {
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
