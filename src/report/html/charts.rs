//! The report's SVG charts: the histograms of the measures with their normal fit and limits,
//! the contributors' shares, and the mechanism's force envelope, max-force distribution and
//! exceedance, each drawn with [`crate::plot`] from the result's data.

use super::*;

/// An SVG chart, or a short note saying why it could not be drawn.
pub(super) fn chart_or_note(svg: Result<String, PlotError>) -> String {
    match svg {
        Ok(s) => s,
        Err(e) => format!(
            "<p class=\"na\">Chart not drawn: {}</p>",
            template::escape(&e.to_string())
        ),
    }
}

/// Normal probability density with mean `mu` and standard deviation `sigma` at `x`.
pub(super) fn normal_pdf(x: f64, mu: f64, sigma: f64) -> f64 {
    let z = (x - mu) / sigma;
    (-0.5 * z * z).exp() / (sigma * (2.0 * std::f64::consts::PI).sqrt())
}

/// Merges every `k` neighbouring bins into one (the last group may hold fewer); `edges` has
/// one more entry than `counts`.
pub(super) fn merge_bins(edges: &[f64], counts: &[f64], k: usize) -> (Vec<f64>, Vec<f64>) {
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
pub(super) fn histogram_chart(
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
pub(super) const NEGLIGIBLE_SHARE: f64 = 1e-4;

/// A round axis end at or above `v` (> 0): 1, 1.2, 1.5, 2, 2.5, 3, 4, 5, 6 or 8 times a
/// power of ten.
pub(super) fn nice_ceiling(v: f64) -> f64 {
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
pub(super) fn share_chart(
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

/// Quantiles (p, value) of a capability record in increasing p: min (p = 0), the reported
/// quantiles, the 0.135 %, 50 % and 99.865 % quantiles, max (p = 1); non-finite values and
/// repeated p dropped.
pub(super) fn quantile_points(c: &Capability) -> Vec<(f64, f64)> {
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
pub(super) fn quantile_density(pts: &[(f64, f64)]) -> (Vec<f64>, Vec<f64>) {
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

/// The force envelope along the stroke, kN over mm.
pub(super) fn envelope_chart(m: &MechanismResult) -> Result<String, PlotError> {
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
    let ch = Chart::new("Actuator force along the stroke", WIDE_W, 420.0)?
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
    Ok(limit_lines(m, false)
        .into_iter()
        .fold(ch, Chart::ref_line)
        .render())
}

/// The max actuator force distribution from its quantiles, with the limit.
pub(super) fn distribution_chart(
    m: &MechanismResult,
    pts: &[(f64, f64)],
) -> Result<String, PlotError> {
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
    let ch = Chart::new("Max actuator force over the stroke", HIST_W, 340.0)?
        .subtitle("density between the run's quantiles (variable-width bins)")
        .x_axis(Axis::linear("Max actuator force", "kN"))
        .y_axis(y_axis)
        .legend(LegendPosition::TopLeft)
        .histogram(Histogram::new("probability density", &edges, &heights)?.fill(Fill::grey(0.8)));
    Ok(limit_lines(m, true)
        .into_iter()
        .fold(ch, Chart::ref_line)
        .render())
}

/// The limit lines of the force charts (kN), dash-dot: the common limit, or one line per
/// distinct limit of actuators with limits of their own, naming the actuators. `vertical`: on
/// a force x axis, labelled by name; otherwise horizontal on a force y axis, labelled with the
/// value too.
pub(super) fn limit_lines(m: &MechanismResult, vertical: bool) -> Vec<RefLine> {
    let lines: Vec<(f64, String)> = if !m.own_limits() {
        if m.actuator_limit_n.is_finite() {
            vec![(m.actuator_limit_n / 1e3, "limit".to_string())]
        } else {
            Vec::new()
        }
    } else {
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
    };
    lines
        .into_iter()
        .map(|(limit, label)| {
            let line = if vertical {
                RefLine::vertical(limit, label)
            } else {
                RefLine::horizontal(limit, format!("{label} {} kN", fmt::sig(limit, 4)))
            };
            line.colour(Colour::BLACK)
                .style(LineStyle::DashDot)
                .width(1.8)
        })
        .collect()
}

/// Exceedance probability of the max actuator force on a log axis, with the jam estimate
/// and its interval at the limit.
pub(super) fn exceedance_chart(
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
    Ok(limit_lines(m, true)
        .into_iter()
        .fold(ch, Chart::ref_line)
        .render())
}
