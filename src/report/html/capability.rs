//! Sections 3 to 5 of the report: the capability table, the distributions and the contributors
//! of each measure.

use super::*;

/// One row of the capability table.
#[derive(Serialize)]
pub(super) struct CapRow {
    pub(super) class: &'static str,
    pub(super) name: String,
    pub(super) unit: String,
    pub(super) nominal: String,
    pub(super) lsl: String,
    pub(super) usl: String,
    pub(super) mean: String,
    pub(super) sigma: String,
    pub(super) rss: String,
    pub(super) wc: String,
    pub(super) cp: String,
    pub(super) cpk: String,
    pub(super) cpk_ci: String,
    pub(super) pp: String,
    pub(super) ppk: String,
    pub(super) ppm_obs: String,
    pub(super) ppm_obs_ci: String,
    pub(super) ppm_est: String,
    pub(super) status: String,
}

/// An inline chart with its caption.
#[derive(Serialize)]
pub(super) struct Figure {
    pub(super) svg: String,
    pub(super) caption: String,
}

/// Section 5, one measure.
#[derive(Serialize)]
pub(super) struct ContribBlock {
    pub(super) measure: String,
    pub(super) unit: String,
    pub(super) svg: String,
    pub(super) rows: Vec<HlmRow>,
    pub(super) note: String,
}

/// One HLM table row.
#[derive(Serialize)]
pub(super) struct HlmRow {
    pub(super) source: String,
    pub(super) share: String,
    pub(super) sigma: String,
    pub(super) low: String,
    pub(super) median: String,
    pub(super) high: String,
}

/// One capability row; `interference`: the measure is a roller's interference, rated
/// one-sided against 0 (USL 0, no Cp or Pp) as the study counts it; `j`: the verdict's
/// judgement of the measure.
pub(super) fn cap_row(m: &MeasureResult, interference: bool, j: Judgement) -> CapRow {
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

pub(super) fn distributions(r: &StudyResult) -> Vec<Figure> {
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
pub(super) fn histogram_caption(m: &MeasureResult) -> String {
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
pub(super) fn sources_shown(all: usize, shown: usize, rest: f64) -> String {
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

pub(super) fn contributors(m: &MeasureResult) -> ContribBlock {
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
