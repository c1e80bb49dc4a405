//! Rendering of a trade study: `trade.csv` (one row per grid point), `trade.json` (the whole
//! [`TradeResult`]) and `trade.svg`, the chart an engineer reads the design choice from: jam
//! probability with its Clopper-Pearson interval against the first varied parameter, one curve
//! per value of the other parameters, and the jam target as a horizontal line, over a panel of
//! each point's largest roller pretension.

use crate::plot::{Axis, Chart, Colour, LegendPosition, LineStyle, Marker, PlotError, Series};
use crate::study::result::RareMethod;
use crate::study::trade::{Threshold, TradePoint, TradeResult};

/// Chart width, px.
const WIDTH_PX: f64 = 900.0;
/// Chart height, px.
const HEIGHT_PX: f64 = 540.0;
/// Height of the pretension panel under the chart, px.
const PRETENSION_HEIGHT_PX: f64 = 320.0;

/// Curve colours: Okabe-Ito black, blue, vermillion, bluish green, reddish purple, orange
/// (colour-blind safe; each curve also has its own marker and dash pattern).
const COLOURS: [Colour; 6] = [
    Colour::rgb(0x00, 0x00, 0x00),
    Colour::rgb(0x00, 0x72, 0xb2),
    Colour::rgb(0xd5, 0x5e, 0x00),
    Colour::rgb(0x00, 0x9e, 0x73),
    Colour::rgb(0xcc, 0x79, 0xa7),
    Colour::rgb(0xe6, 0x9f, 0x00),
];
/// Curve markers.
const MARKERS: [Marker; 5] = [
    Marker::Circle,
    Marker::Square,
    Marker::Diamond,
    Marker::Triangle,
    Marker::OpenCircle,
];
/// Curve dash patterns.
const STYLES: [LineStyle; 4] = [
    LineStyle::Solid,
    LineStyle::Dashed,
    LineStyle::DashDot,
    LineStyle::Dotted,
];

/// `trade.json` of a trade of the assembly file at `source` (its path from the report folder):
/// the whole result (timing in its own block), then `source_file`.
pub fn render_json(r: &TradeResult, source: &std::path::Path) -> Vec<u8> {
    super::summary::json_of(r, source)
}

/// The CSV column name of an axis: `clearance_mm`, `tooling`, `tol:flight_torsion_deg`.
fn column(name: &str, unit: &str) -> String {
    if unit.is_empty() {
        name.to_string()
    } else {
        format!("{name}_{}", unit.replace('/', "_per_"))
    }
}

/// `trade.csv`: one row per grid point (first axis fastest); axis values in their display
/// unit (tooling and flight as `on`/`off`), forces in N, probabilities with their interval,
/// the largest roller pretension in mm with its P(interference).
pub fn render_csv(r: &TradeResult) -> Vec<u8> {
    let mut w = super::csv::writer(Vec::new());
    let mut head: Vec<String> = r
        .axes
        .iter()
        .map(|a| super::csv::text(&column(&a.name, &a.unit)).into_owned())
        .collect();
    head.extend(
        "limit_N,trials,jammed,unknown,p_jam,p_jam_low,p_jam_high,max_force_mean_N,max_force_sigma_N,max_force_q99865_N,max_force_max_N"
            .split(',')
            .map(String::from),
    );
    let pretension = r.points.iter().any(|p| p.pretension.is_some());
    if pretension {
        head.extend(
            "pretension_roller,pretension_mm,p_interference,p_interference_low,p_interference_high"
                .split(',')
                .map(String::from),
        );
    }
    let rare = r.points.iter().any(|p| p.rare.is_some());
    if rare {
        head.extend(
            "rare_method,rare_p_jam,rare_p_jam_low,rare_p_jam_high,rare_cov,rare_status,rare_evaluations"
                .split(',')
                .map(String::from),
        );
    }
    let _ = w.write_record(&head);
    for p in &r.points {
        let mut row: Vec<String> = Vec::with_capacity(head.len());
        for (k, a) in r.axes.iter().enumerate() {
            if a.param.is_categorical() {
                row.push(super::csv::text(&p.labels[k]).into_owned());
            } else {
                row.push((p.values[k] * a.unit_factor).to_string());
            }
        }
        let (pv, lo, hi) = match &p.jam.probability {
            Some(e) => (
                e.value.to_string(),
                e.lower.to_string(),
                e.upper.to_string(),
            ),
            None => Default::default(),
        };
        let f = &p.max_force;
        row.extend([
            p.limit_n.to_string(),
            p.jam.trials.to_string(),
            p.jam.events.to_string(),
            p.jam.unknown.to_string(),
            pv,
            lo,
            hi,
            f.mean_n.to_string(),
            f.sigma_n.to_string(),
            f.q99865_n.to_string(),
            f.max_n.to_string(),
        ]);
        if let Some(t) = &p.pretension {
            let (pi, lo, hi) = t.interference_probability;
            row.extend([
                super::csv::text(&t.roller).into_owned(),
                (t.pretension_m * 1e3).to_string(),
                pi.to_string(),
                lo.to_string(),
                hi.to_string(),
            ]);
        } else if pretension {
            row.extend(std::iter::repeat_n(String::new(), 5));
        }
        if let Some(x) = &p.rare {
            row.extend([
                label(&x.method),
                x.probability.to_string(),
                x.ci_low.to_string(),
                x.ci_high.to_string(),
                x.cov.map(|c| c.to_string()).unwrap_or_default(),
                label(&x.status),
                x.evaluations.to_string(),
            ]);
        } else if rare {
            row.extend(std::iter::repeat_n(String::new(), 7));
        }
        let _ = w.write_record(&row);
    }
    super::csv::into_bytes(w)
}

/// `trade.svg`: P(jam) against the first axis (its display unit; tooling or flight as two
/// labelled categories, points without a line between them), one curve per combination of
/// the other axes, each point with its Clopper-Pearson interval as an error bar, the jam
/// target as a dashed line; under it, when the file defines pretension, a second panel with
/// each point's largest roller pretension in mm. The y axis is log10 when the positive
/// probabilities and bounds span more than a decade (a zero estimate then has only its upper
/// bar), linear otherwise. Never fails: invalid data gives a small SVG saying why.
pub fn render_svg(r: &TradeResult) -> Vec<u8> {
    match chart(r) {
        Ok(svg) => svg.into_bytes(),
        Err(e) => fallback_svg(&r.assembly, &e.to_string()).into_bytes(),
    }
}

/// The y range and whether it is log10: (log, min, max).
fn y_range(r: &TradeResult) -> (bool, f64, f64) {
    let mut vals: Vec<f64> = r
        .points
        .iter()
        .filter_map(|p| p.jam_probability())
        .flat_map(|(v, lo, hi)| [v, lo, hi])
        .collect();
    vals.extend(r.jam_target);
    let pos: Vec<f64> = vals
        .iter()
        .copied()
        .filter(|v| v.is_finite() && *v > 0.0)
        .collect();
    let lo = pos.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = pos.iter().copied().fold(0.0, f64::max);
    if pos.len() >= 2 && hi / lo > 10.0 {
        let a = 10f64.powf(lo.log10().floor());
        let mut b = 10f64.powf(hi.log10().ceil());
        if b <= a {
            b = a * 10.0;
        }
        (true, a, b.min(1.0).max(a * 10.0))
    } else {
        let top = if hi > 0.0 { hi * 1.15 } else { 1.0 };
        (false, 0.0, top)
    }
}

/// The curves of a trade: one per combination of the axes after the first, its points in
/// first-axis order; (legend label, points).
fn curves(r: &TradeResult) -> Vec<(String, &[TradePoint])> {
    let n0 = r.axes.first().map_or(1, |a| a.values.len().max(1));
    r.points
        .chunks(n0)
        .map(|curve| {
            let label = curve
                .first()
                .map(|p| {
                    r.axes
                        .iter()
                        .zip(&p.labels)
                        .skip(1)
                        .map(|(a, l)| format!("{}={l}", a.name))
                        .collect::<Vec<_>>()
                        .join(", ")
                })
                .unwrap_or_default();
            (label, curve)
        })
        .collect()
}

/// The x axis of the first trade parameter and each grid value's position on it: a numeric
/// parameter on its scale (display unit), a categorical one (tooling, flight) as labelled
/// positions 0, 1, ...
fn x_axis(r: &TradeResult) -> Result<(Axis, Vec<f64>), PlotError> {
    let first = &r.axes[0];
    if first.param.is_categorical() {
        let xs = (0..first.values.len()).map(|i| i as f64).collect();
        return Ok((Axis::categories(&first.name, first.labels.clone()), xs));
    }
    let xs: Vec<f64> = first.values.iter().map(|v| v * first.unit_factor).collect();
    let mut axis = Axis::linear(&first.name, first.unit.clone());
    if let (Some(a), Some(b)) = (xs.first(), xs.last())
        && b > a
    {
        let pad = 0.04 * (b - a);
        axis = axis.range(a - pad, b + pad)?;
    }
    Ok((axis, xs))
}

/// Horizontal offset of curve `ci` of `n` so that their error bars and markers sit side by
/// side: a small fraction of the span on a numeric axis, a tenth of a category apart on a
/// categorical one.
fn offset(ci: usize, n: usize, span: f64, categorical: bool) -> f64 {
    if n <= 1 {
        return 0.0;
    }
    let step = if categorical { 0.1 } else { 0.008 * span };
    step * (ci as f64 - 0.5 * (n - 1) as f64)
}

/// A curve's line through its points, or markers alone between categories.
fn curve_series(label: String, pts: Vec<(f64, f64)>, ci: usize, categorical: bool) -> Series {
    let s = Series::from_points(label, pts)
        .colour(COLOURS[ci % COLOURS.len()])
        .style(STYLES[ci % STYLES.len()])
        .width(1.6)
        .marker(MARKERS[ci % MARKERS.len()]);
    if categorical { s.points_only() } else { s }
}

fn chart(r: &TradeResult) -> Result<String, PlotError> {
    let Some(first) = r.axes.first() else {
        return Ok(fallback_svg(&r.assembly, "the trade has no axes"));
    };
    let categorical = first.param.is_categorical();
    let (x_axis, xs) = x_axis(r)?;
    let span = match (xs.first(), xs.last()) {
        (Some(a), Some(b)) if b > a => b - a,
        _ => 1.0,
    };
    let (log, ymin, ymax) = y_range(r);
    let y_axis = if log {
        Axis::log10("Jam probability", "")
    } else {
        Axis::linear("Jam probability", "")
    }
    .range(ymin, ymax)?;
    let conf = format!("{} %", crate::plot::format_sig(r.confidence * 100.0, 3));
    let mut c = Chart::new(
        format!("{}: jam probability vs {}", r.assembly, first.name),
        WIDTH_PX,
        HEIGHT_PX,
    )?
    .subtitle(format!(
        "{} samples per point, seed {}, common random numbers · bars: {conf} Clopper-Pearson interval",
        r.samples, r.seed
    ))
    .x_axis(x_axis.clone())
    .y_axis(y_axis)
    .legend(LegendPosition::OutsideRight);
    let curves = curves(r);
    let n = curves.len();
    for (ci, (label, curve)) in curves.iter().enumerate() {
        let colour = COLOURS[ci % COLOURS.len()];
        let dx = offset(ci, n, span, categorical);
        let mut pts = Vec::new();
        let mut bars = Vec::new();
        for (p, x) in curve.iter().zip(&xs) {
            let x = x + dx;
            match p.jam_probability() {
                Some((value, lower, upper)) => {
                    pts.push((x, value));
                    let lo = if log && lower <= 0.0 { ymin } else { lower };
                    bars.extend([(x, lo), (x, upper), (f64::NAN, f64::NAN)]);
                }
                None => pts.push((f64::NAN, f64::NAN)),
            }
        }
        let label = if label.is_empty() {
            "P(jam)".to_string()
        } else {
            label.clone()
        };
        c = c.line(curve_series(label, pts, ci, categorical));
        let bar_label = if ci == 0 {
            format!("{conf} interval")
        } else {
            String::new()
        };
        c = c.line(
            Series::from_points(bar_label, bars)
                .colour(colour)
                .style(LineStyle::Solid)
                .width(1.0),
        );
    }
    if let Some(t) = r.jam_target {
        c = c.ref_line(
            crate::plot::RefLine::horizontal(
                t,
                format!("jam target {}", crate::plot::format_sig(t, 3)),
            )
            .colour(Colour::rgb(0xd5, 0x5e, 0x00))
            .style(LineStyle::Dashed)
            .width(1.4),
        );
    }
    if !r.points.iter().any(|p| p.pretension.is_some()) {
        return Ok(c.render());
    }
    // Second panel: the largest roller pretension of each point, in mm.
    let mut pc = Chart::new(
        format!(
            "{}: largest roller pretension vs {}",
            r.assembly, first.name
        ),
        WIDTH_PX,
        PRETENSION_HEIGHT_PX,
    )?
    .subtitle(
        "roller minimum diameter - the diameter that always assembles (paper section 4); \
         > 0: interference, the assembly preloads the panel; < 0: clearance",
    )
    .x_axis(x_axis)
    .y_axis(Axis::linear("Pretension", "mm"))
    .legend(LegendPosition::OutsideRight);
    for (ci, (label, curve)) in curves.iter().enumerate() {
        let dx = offset(ci, n, span, categorical);
        let pts = curve
            .iter()
            .zip(&xs)
            .map(|(p, x)| match &p.pretension {
                Some(t) => (x + dx, t.pretension_m * 1e3),
                None => (f64::NAN, f64::NAN),
            })
            .collect();
        let label = if label.is_empty() {
            "pretension".to_string()
        } else {
            label.clone()
        };
        pc = pc.line(curve_series(label, pts, ci, categorical));
    }
    pc = pc.ref_line(
        crate::plot::RefLine::horizontal(0.0, "0: no interference")
            .colour(Colour::rgb(0x55, 0x55, 0x55))
            .style(LineStyle::Dotted)
            .width(1.0),
    );
    Ok(crate::plot::stack(&[c, pc]))
}

/// A minimal valid SVG stating why the chart could not be drawn.
fn fallback_svg(name: &str, message: &str) -> String {
    let esc = |s: &str| {
        s.chars()
            .map(|ch| match ch {
                '&' => "&amp;".to_string(),
                '<' => "&lt;".to_string(),
                '>' => "&gt;".to_string(),
                '"' => "&quot;".to_string(),
                c if c.is_control() => " ".to_string(),
                c => c.to_string(),
            })
            .collect::<String>()
    };
    format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{WIDTH_PX}\" height=\"120\" \
         viewBox=\"0 0 {WIDTH_PX} 120\" font-family=\"sans-serif\" font-size=\"12\" \
         class=\"flapstack-chart\"><rect width=\"{WIDTH_PX}\" height=\"120\" fill=\"#ffffff\"/>\
         <text x=\"12\" y=\"30\" font-weight=\"bold\">{}: trade chart not drawn</text>\
         <text x=\"12\" y=\"56\">{}</text></svg>",
        esc(name),
        esc(message)
    )
}

/// The snake-case serde form of an enum value, for the CSV.
fn label<T: serde::Serialize>(v: &T) -> String {
    match serde_json::to_value(v) {
        Ok(serde_json::Value::String(s)) => s,
        _ => String::new(),
    }
}

/// The terminal table of a trade and its target crossings.
pub fn render_terminal(r: &TradeResult) -> String {
    let mut out = String::new();
    let t = r.timing.as_ref();
    outln!(
        out,
        "{}: trade over {} grid points, {} samples each, seed {} (common random numbers){}",
        r.assembly,
        r.points.len(),
        r.samples,
        r.seed,
        t.map(|t| format!(
            "; {:.1} s, {:.3e} samples/s on {} threads",
            t.elapsed_s, t.samples_per_s, t.threads
        ))
        .unwrap_or_default()
    );
    let conf = format!("{:.0} % interval", r.confidence * 100.0);
    let widths: Vec<usize> = r
        .axes
        .iter()
        .enumerate()
        .map(|(k, a)| {
            r.points
                .iter()
                .map(|p| p.labels[k].chars().count())
                .chain(std::iter::once(a.name.chars().count()))
                .max()
                .unwrap_or(8)
        })
        .collect();
    let mut head = String::new();
    for (a, w) in r.axes.iter().zip(&widths) {
        head.push_str(&format!("{:>w$}  ", a.name, w = *w));
    }
    outln!(
        out,
        "\n{head}{:>10}  {:>23}  {:>15}  {:>14}  {:>14}  {:>15}{}",
        "P(jam)",
        conf,
        "jammed",
        "max F mean kN",
        "max F 99.865%",
        "pretension mm",
        match r.points.first().and_then(|p| p.rare.as_ref()) {
            Some(x) => format!(
                "  {:>10}  {:>23}",
                match x.method {
                    RareMethod::ImportanceSampling => "P(jam) IS",
                    RareMethod::SubsetSimulation => "P(jam) SuS",
                },
                conf
            ),
            None => String::new(),
        }
    );
    for p in &r.points {
        let mut row = String::new();
        for (l, w) in p.labels.iter().zip(&widths) {
            row.push_str(&format!("{l:>w$}  ", w = *w));
        }
        let (pv, ci) = match &p.jam.probability {
            Some(e) => (
                format!("{:.3e}", e.value),
                format!("[{:.3e}, {:.3e}]", e.lower, e.upper),
            ),
            None => ("n/a".into(), "-".into()),
        };
        let rare = p
            .rare
            .as_ref()
            .map(|x| {
                format!(
                    "  {:>10}  {:>23}  {}",
                    format!("{:.3e}", x.probability),
                    format!("[{:.3e}, {:.3e}]", x.ci_low, x.ci_high),
                    if x.status == crate::rare::EstimateStatus::Converged {
                        String::new()
                    } else {
                        format!(
                            "({})",
                            serde_json::to_value(x.status)
                                .ok()
                                .and_then(|v| v.as_str().map(|s| s.replace('_', " ")))
                                .unwrap_or_default()
                        )
                    }
                )
            })
            .unwrap_or_default();
        let pre = p
            .pretension
            .as_ref()
            .map(|x| format!("{:.4}", x.pretension_m * 1e3))
            .unwrap_or_else(|| "-".into());
        outln!(
            out,
            "{row}{pv:>10}  {ci:>23}  {:>15}  {:>14.4}  {:>14.4}  {pre:>15}{rare}",
            format!("{}/{}", p.jam.events, p.jam.trials),
            p.max_force.mean_n / 1e3,
            p.max_force.q99865_n / 1e3
        );
    }
    if r.points.iter().any(|p| p.pretension.is_some()) {
        outln!(
            out,
            "  pretension: of the roller with the largest (paper section 4: roller minimum \
             diameter - the diameter that always assembles; > 0 is an interference, < 0 a \
             clearance)"
        );
    }
    if let (Some(target), Some(first)) = (r.jam_target, r.axes.first()) {
        outln!(out, "\njam target {target:e} ([study] jam_target):");
        for c in &r.crossings {
            let pre = if c.fixed.is_empty() {
                String::new()
            } else {
                format!("[{}] ", c.fixed.join(", "))
            };
            let value = |i: usize| first.labels.get(i).cloned().unwrap_or_default();
            if first.param.is_categorical() {
                // On and off have no order: say with which settings the target is met.
                for (what, th) in [
                    ("P(jam) < target", &c.below),
                    (
                        &*format!("{:.0} % upper bound < target", r.confidence * 100.0),
                        &c.upper_below,
                    ),
                ] {
                    let met: Vec<String> = (0..first.values.len())
                        .filter(|&i| th.holds_at(i, first.values.len()))
                        .map(value)
                        .collect();
                    let met = if met.is_empty() {
                        "neither".to_string()
                    } else {
                        met.join(" and ")
                    };
                    outln!(out, "  {pre}{what} with {}: {met}", first.name);
                }
                continue;
            }
            for (what, th) in [
                ("P(jam) < target", &c.below),
                (
                    &*format!("{:.0} % upper bound < target", r.confidence * 100.0),
                    &c.upper_below,
                ),
            ] {
                let line = match th {
                    Threshold::Nowhere => {
                        format!("no {} in the grid has {what}", first.name)
                    }
                    Threshold::Everywhere => format!(
                        "every {} in the grid has {what} (smallest {}, largest {})",
                        first.name,
                        value(0),
                        value(first.values.len().saturating_sub(1))
                    ),
                    Threshold::From { index } => {
                        let below = if *index > 0 {
                            format!(" (next below: {})", value(index - 1))
                        } else {
                            String::new()
                        };
                        format!(
                            "smallest {} with {what}: {}{below}",
                            first.name,
                            value(*index)
                        )
                    }
                    Threshold::UpTo { index } => {
                        let above = if index + 1 < first.values.len() {
                            format!(" (next above: {})", value(index + 1))
                        } else {
                            String::new()
                        };
                        format!(
                            "largest {} with {what}: {}{above}",
                            first.name,
                            value(*index)
                        )
                    }
                    Threshold::Scattered { indices } => format!(
                        "{what} at {} only (not one side of a crossing)",
                        indices
                            .iter()
                            .map(|&i| value(i))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                };
                outln!(out, "  {pre}{line}");
            }
        }
    }
    outln!(out);
    for n in &r.notes {
        outln!(out, "note: {n}");
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::montecarlo::EventSummary;
    use crate::stats::{Estimate, clopper_pearson};
    use crate::study::trade::{ForceStats, Param, PointPretension, TradeAxis, TradePoint};

    /// Two limits x two tooling settings with jam counts 0, 3, 40 and 400 of 10 000.
    fn synthetic() -> TradeResult {
        let counts = [400u64, 40, 3, 0];
        let points = counts
            .iter()
            .enumerate()
            .map(|(i, &k)| {
                let (lo, hi) = clopper_pearson(k, 10_000, 0.95);
                TradePoint {
                    index: vec![i % 2, i / 2],
                    values: vec![[4500.0, 5000.0][i % 2], [1.0, 0.0][i / 2]],
                    labels: vec![
                        ["4.5 kN", "5 kN"][i % 2].to_string(),
                        ["on", "off"][i / 2].to_string(),
                    ],
                    limit_n: [4500.0, 5000.0][i % 2],
                    rare: None,
                    jam: EventSummary {
                        output: 9,
                        name: "jam".into(),
                        trials: 10_000,
                        events: k,
                        unknown: 0,
                        probability: Some(Estimate {
                            value: k as f64 / 1e4,
                            lower: lo,
                            upper: hi,
                        }),
                        se_probability: None,
                        bounds_with_unknown: None,
                    },
                    max_force: ForceStats {
                        mean_n: 4000.0,
                        sigma_n: 200.0,
                        q99865_n: 4600.0,
                        max_n: 5100.0,
                        non_finite: 0,
                    },
                    measures: vec![],
                    pretension: None,
                }
            })
            .collect();
        let axis =
            |name: &str, param, unit: &str, f, values: Vec<f64>, labels: [&str; 2]| TradeAxis {
                name: name.into(),
                param,
                unit: unit.into(),
                unit_factor: f,
                file_value: None,
                values,
                labels: labels.iter().map(|s| s.to_string()).collect(),
            };
        TradeResult {
            tool_version: "0".into(),
            assembly: "synthetic".into(),
            file_fingerprint: "0".into(),
            seed: 1,
            samples: 10_000,
            confidence: 0.95,
            jam_target: Some(1e-3),
            axes: vec![
                axis(
                    "limit",
                    Param::Limit,
                    "kN",
                    1e-3,
                    vec![4500.0, 5000.0],
                    ["4.5 kN", "5 kN"],
                ),
                axis(
                    "tooling",
                    Param::Tooling,
                    "",
                    1.0,
                    vec![1.0, 0.0],
                    ["on", "off"],
                ),
            ],
            points,
            crossings: vec![],
            notes: vec![],
            timing: None,
        }
    }

    #[test]
    fn log_axis_when_the_probabilities_span_decades() {
        let r = synthetic();
        // Positive values from the Clopper-Pearson lower bound of 3/10 000 (6.2e-5) up to the
        // upper bound of 400/10 000 (0.044): decades 1e-5 .. 1e-1.
        let (log, lo, hi) = y_range(&r);
        assert!(log);
        assert_eq!((lo, hi), (1e-5, 0.1));
        let svg = String::from_utf8(render_svg(&r)).unwrap();
        assert!(svg.contains("synthetic: jam probability vs limit"));
        assert!(svg.contains(">tooling=on<") && svg.contains(">tooling=off<"));
        assert!(svg.contains(">jam target 0.001<"));
        assert!(!svg.contains("NaN"));
        // One curve and one error-bar series per tooling value.
        assert_eq!(svg.matches("<g class=\"line\"").count(), 4, "{svg}");
        // Within a decade the axis is linear from 0.
        let mut r = synthetic();
        r.points.truncate(2);
        // 400/10 000 [0.036, 0.044] and a made-up 0.03 [0.02, 0.04]: a ratio of 2.2.
        r.points[1].jam.probability = Some(Estimate {
            value: 0.03,
            lower: 0.02,
            upper: 0.04,
        });
        r.jam_target = Some(0.03);
        let (log, lo, _) = y_range(&r);
        assert!(!log && lo == 0.0);
    }

    /// The synthetic trade with tooling as the first axis and a pretension per point.
    fn tooling_first() -> TradeResult {
        let mut r = synthetic();
        r.axes.swap(0, 1);
        for (i, p) in r.points.iter_mut().enumerate() {
            p.index.swap(0, 1);
            p.values.swap(0, 1);
            p.labels.swap(0, 1);
            p.pretension = Some(PointPretension {
                roller: "roller4".into(),
                pretension_m: [-0.22e-3, 0.34e-3][i / 2],
                interference_probability: (0.01, 0.008, 0.012),
            });
        }
        // Grid order, first axis fastest: (on, 4.5), (off, 4.5), (on, 5), (off, 5).
        let p = std::mem::take(&mut r.points);
        r.points = vec![p[0].clone(), p[2].clone(), p[1].clone(), p[3].clone()];
        r
    }

    #[test]
    fn a_categorical_axis_is_drawn_as_labelled_points() {
        let r = tooling_first();
        let svg = String::from_utf8(render_svg(&r)).unwrap();
        // Two panels in one document.
        assert!(svg.contains("synthetic: jam probability vs tooling"));
        assert!(svg.contains("synthetic: largest roller pretension vs tooling"));
        assert_eq!(svg.matches("class=\"panel\"").count(), 2);
        assert!(svg.contains(">Pretension [mm]<"), "the panel's unit");
        assert!(svg.contains(">0: no interference<"));
        // The x axis names its two categories, with no 0..1 number scale.
        assert!(svg.contains(">on<") && svg.contains(">off<"));
        assert!(!svg.contains(">0.5<") && !svg.contains("0 = on"), "{svg}");
        // P(jam) curves: markers, no line from on to off; only the error bars are drawn
        // as polylines (two curves x two categories).
        let lines: Vec<&str> = svg.split("<g class=\"line\"").skip(1).collect();
        let polylines: usize = lines
            .iter()
            .map(|g| g.split("</g>").next().unwrap().matches("<polyline").count())
            .sum();
        assert_eq!(polylines, 4, "{svg}");
        assert!(!svg.contains("NaN"));
        // A numeric first axis still joins its points.
        let svg = String::from_utf8(render_svg(&synthetic())).unwrap();
        assert!(!svg.contains("class=\"panel\""), "no pretension: one chart");
        let joined = svg
            .split("<g class=\"line\"")
            .nth(1)
            .unwrap()
            .split("</g>")
            .next()
            .unwrap()
            .matches("<polyline")
            .count();
        assert_eq!(joined, 1);
    }

    #[test]
    fn csv_carries_the_pretension_in_mm() {
        let csv = String::from_utf8(render_csv(&tooling_first())).unwrap();
        let rows: Vec<&str> = csv.lines().collect();
        assert!(
            rows[0].ends_with(
                ",pretension_roller,pretension_mm,p_interference,p_interference_low,p_interference_high"
            ),
            "{}",
            rows[0]
        );
        assert!(rows[1].starts_with("on,4.5,"), "{}", rows[1]);
        assert!(
            rows[1].ends_with(",roller4,-0.22,0.01,0.008,0.012"),
            "{}",
            rows[1]
        );
        assert!(rows[2].starts_with("off,4.5,"), "{}", rows[2]);
        assert!(
            rows[2].ends_with(",roller4,0.34,0.01,0.008,0.012"),
            "{}",
            rows[2]
        );
    }

    #[test]
    fn csv_has_one_row_per_point_in_display_units() {
        let csv = String::from_utf8(render_csv(&synthetic())).unwrap();
        let rows: Vec<&str> = csv.lines().collect();
        assert_eq!(rows.len(), 5);
        assert!(rows[0].starts_with("limit_kN,tooling,limit_N,trials,jammed,unknown,p_jam,"));
        assert!(
            rows[1].starts_with("4.5,on,4500,10000,400,0,0.04,"),
            "{}",
            rows[1]
        );
        assert!(
            rows[4].starts_with("5,off,5000,10000,0,0,0,0,"),
            "{}",
            rows[4]
        );
    }
}
