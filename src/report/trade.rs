//! Rendering of a trade study: `trade.csv` (one row per grid point), `trade.json` (the whole
//! [`TradeResult`]) and `trade.svg`, the chart an engineer reads the design choice from: jam
//! probability with its Clopper-Pearson interval against the first varied parameter, one curve
//! per value of the other parameters, and the jam target as a horizontal line.

use crate::plot::{Axis, Chart, Colour, LegendPosition, LineStyle, Marker, PlotError, Series};
use crate::study::trade::{Param, TradeResult};

/// Chart width, px.
const WIDTH_PX: f64 = 900.0;
/// Chart height, px.
const HEIGHT_PX: f64 = 540.0;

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

/// `trade.json`: the whole result (timing in its own block).
pub fn render_json(r: &TradeResult) -> Vec<u8> {
    let mut s =
        serde_json::to_string_pretty(r).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"));
    s.push('\n');
    s.into_bytes()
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
/// unit (tooling as `on`/`off`), forces in N, probabilities with their interval.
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
            if a.param == Param::Tooling {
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

/// `trade.svg`: P(jam) against the first axis (its display unit; tooling as positions 0, 1),
/// one curve per combination of the other axes, each point with its Clopper-Pearson interval
/// as an error bar, the jam target as a dashed line. The y axis is log10 when the positive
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

fn chart(r: &TradeResult) -> Result<String, PlotError> {
    let Some(first) = r.axes.first() else {
        return Ok(fallback_svg(&r.assembly, "the trade has no axes"));
    };
    let n0 = first.values.len().max(1);
    let tooling_x = first.param == Param::Tooling;
    let xs: Vec<f64> = if tooling_x {
        (0..first.values.len()).map(|i| i as f64).collect()
    } else {
        first.values.iter().map(|v| v * first.unit_factor).collect()
    };
    let x_name = if tooling_x {
        format!(
            "tooling ({})",
            first
                .labels
                .iter()
                .enumerate()
                .map(|(i, l)| format!("{i} = {l}"))
                .collect::<Vec<_>>()
                .join(", ")
        )
    } else {
        first.name.clone()
    };
    let (log, ymin, ymax) = y_range(r);
    let y_axis = if log {
        Axis::log10("Jam probability", "")
    } else {
        Axis::linear("Jam probability", "")
    }
    .range(ymin, ymax)?;
    let mut x_axis = Axis::linear(x_name, first.unit.clone());
    if let (Some(a), Some(b)) = (xs.first(), xs.last())
        && b > a
    {
        let pad = 0.04 * (b - a);
        x_axis = x_axis.range(a - pad, b + pad)?;
    }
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
    .x_axis(x_axis)
    .y_axis(y_axis)
    .legend(LegendPosition::OutsideRight);
    let curves = r.points.len().div_ceil(n0);
    let span = match (xs.first(), xs.last()) {
        (Some(a), Some(b)) if b > a => b - a,
        _ => 1.0,
    };
    for (ci, curve) in r.points.chunks(n0).enumerate() {
        let colour = COLOURS[ci % COLOURS.len()];
        // Side by side error bars when several curves share the x values.
        let dx = if curves > 1 {
            0.008 * span * (ci as f64 - 0.5 * (curves - 1) as f64)
        } else {
            0.0
        };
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
            .filter(|l| !l.is_empty())
            .unwrap_or_else(|| "P(jam)".to_string());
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
        c = c.line(
            Series::from_points(label, pts)
                .colour(colour)
                .style(STYLES[ci % STYLES.len()])
                .width(1.6)
                .marker(MARKERS[ci % MARKERS.len()]),
        );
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
    Ok(c.render())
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::montecarlo::EventSummary;
    use crate::stats::{Estimate, clopper_pearson};
    use crate::study::trade::{ForceStats, TradeAxis, TradePoint};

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
