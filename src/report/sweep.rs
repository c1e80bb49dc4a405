//! Rendering of the design-procedure sweep (paper Fig. 6): CSV of the grid and boundaries, and
//! the design-review chart of allowable track misalignment against panel stiffness.
//!
//! Why this exists: the sweep is read by engineers choosing an actuator size and a panel
//! stiffness. The chart shows, as the paper's Fig. 6, the feasibility boundary for each actuator
//! force limit (above it the flap jams, below it it operates), over the grid's force field, and
//! shows beside each exact (bisection) boundary what interpolating the grid would have given.

use crate::mechanism::sweep::{Boundary, BoundaryPoint, BoundaryStatus, SweepResult};
use crate::plot::{
    Anchor, Annotation, Axis, Chart, Colour, ColourRamp, Fill, Hatch, Heatmap, LegendPosition,
    LineStyle, Marker, PlotError, Region, Scatter, Series, format_sig,
};
use std::fmt::Write;

/// `sweep.csv`: one row per grid point (`kind = grid`), then one row per solved boundary point
/// (`kind = boundary`) and per interpolated crossing (`kind = interpolated`).
pub fn render_csv(r: &SweepResult) -> Vec<u8> {
    let mut s =
        String::from("kind,limit_N,stiffness_scale,misalign_deg,max_actuator_force_N,status\n");
    for (i, k) in r.stiffness_scale.iter().enumerate() {
        for (j, t) in r.misalign_rad.iter().enumerate() {
            let _ = writeln!(s, "grid,,{k},{},{},", t.to_degrees(), r.max_force_n[i][j]);
        }
    }
    for b in &r.boundaries {
        for p in &b.solved {
            let status = match p.status {
                BoundaryStatus::Solved => "solved",
                BoundaryStatus::JamsWhenAligned => "jams_when_aligned",
                BoundaryStatus::BeyondRange => "beyond_range",
            };
            let _ = writeln!(
                s,
                "boundary,{},{},{},{},{status}",
                b.limit_n,
                p.stiffness_scale,
                p.max_misalign_rad.to_degrees(),
                b.limit_n
            );
        }
        for (k, t) in r.stiffness_scale.iter().zip(&b.interpolated_rad) {
            if let Some(t) = t {
                let _ = writeln!(
                    s,
                    "interpolated,{},{k},{},{},grid_interpolation",
                    b.limit_n,
                    t.to_degrees(),
                    b.limit_n
                );
            }
        }
    }
    s.into_bytes()
}

/// Chart width, px: room for the plot, the colour bar and a legend outside on the right.
const WIDTH_PX: f64 = 960.0;
/// Chart height, px.
const HEIGHT_PX: f64 = 580.0;
/// Most overlay points drawn; larger overlays are thinned by a fixed stride.
const MAX_OVERLAY_POINTS: usize = 4000;

/// Line colours of the limits, strictest first: Okabe-Ito black, blue, vermillion, bluish green,
/// reddish purple (colour-blind safe; each limit also has its own dash pattern and marker).
const LIMIT_COLOURS: [Colour; 5] = [
    Colour::rgb(0x00, 0x00, 0x00),
    Colour::rgb(0x00, 0x72, 0xb2),
    Colour::rgb(0xd5, 0x5e, 0x00),
    Colour::rgb(0x00, 0x9e, 0x73),
    Colour::rgb(0xcc, 0x79, 0xa7),
];
/// Dash patterns of the solved boundaries, strictest first.
const LIMIT_STYLES: [LineStyle; 5] = [
    LineStyle::Solid,
    LineStyle::Dashed,
    LineStyle::DashDot,
    LineStyle::LongDash,
    LineStyle::Dotted,
];
/// Markers of the grid-interpolated boundaries, strictest first.
const LIMIT_MARKERS: [Marker; 4] = [
    Marker::OpenCircle,
    Marker::Square,
    Marker::Diamond,
    Marker::Circle,
];

/// `sweep.svg`: the design chart of the paper's Fig. 6 (see [`render_svg_with`]), without an
/// overlay; `study_limit_n` is the actuator limit the study uses (the mechanism's).
pub fn render_svg(r: &SweepResult, name: &str, study_limit_n: Option<f64>) -> Vec<u8> {
    render_svg_with(r, name, study_limit_n, None)
}

/// `sweep.svg` with an optional overlay of study samples, each `(stiffness scale,
/// misalignment in rad)` of the swept roller, drawn as semi-transparent dots.
///
/// The chart: x panel stiffness scale, y track misalignment in deg; the grid's max actuator
/// force as a grey heatmap with a colour bar in kN; per limit the solved boundary (a line, one
/// dash pattern per limit, labelled at its right end) and the grid-interpolated one (markers,
/// not in the legend: the subtitle says what they are). The regions are labelled by the limit
/// the study uses (`study_limit_n`, when it is one of the swept limits): below its boundary
/// "operates", above it "jams", hatched; without it, below the strictest boundary and above
/// the most lenient one. Where a boundary is not solved (the flap jams even aligned, or the
/// limit is not reached in the swept range) the line stops and markers in the limit's colour
/// on the bottom or top edge show where. The legend has one entry per limit, one key per kind
/// of edge marker drawn and one for the overlay, whose points outside the chart it counts;
/// more than 4000 are thinned by a fixed stride. Never fails: malformed data gives a small SVG
/// stating what is wrong.
pub fn render_svg_with(
    r: &SweepResult,
    name: &str,
    study_limit_n: Option<f64>,
    overlay: Option<&[(f64, f64)]>,
) -> Vec<u8> {
    match chart(r, name, study_limit_n, overlay) {
        Ok(svg) => svg.into_bytes(),
        Err(e) => fallback_svg(name, &e.to_string()).into_bytes(),
    }
}

/// A force limit in kN for labels: `4.5 kN`.
fn kn(limit_n: f64) -> String {
    format!("{} kN", format_sig(limit_n / 1e3, 4))
}

/// Heatmap cell edges for cells centred on the grid values, clamped to the grid's ends:
/// `[v0, (v0+v1)/2, ..., v_last]`.
fn cell_edges(v: &[f64]) -> Vec<f64> {
    let mut e = Vec::with_capacity(v.len() + 1);
    if let (Some(first), Some(last)) = (v.first(), v.last()) {
        e.push(*first);
        e.extend(v.windows(2).map(|w| 0.5 * (w[0] + w[1])));
        e.push(*last);
    }
    e
}

/// Largest |interpolated - solved| misalignment over the grid rows where both exist, rad
/// (None when no row has both).
fn interpolation_error_rad(r: &SweepResult) -> Option<f64> {
    let mut worst: Option<f64> = None;
    for b in &r.boundaries {
        for (k, t) in r.stiffness_scale.iter().zip(&b.interpolated_rad) {
            let Some(t) = t else { continue };
            let tol = 1e-9 * k.abs().max(1.0);
            let solved = b.solved.iter().find(|p| {
                (p.stiffness_scale - k).abs() <= tol && p.status == BoundaryStatus::Solved
            });
            if let Some(p) = solved {
                let d = (t - p.max_misalign_rad).abs();
                if d.is_finite() {
                    worst = Some(worst.map_or(d, |w: f64| w.max(d)));
                }
            }
        }
    }
    worst
}

/// Runs of consecutive boundary points with the same unsolved status: (status, first stiffness,
/// last stiffness).
fn unsolved_runs(points: &[BoundaryPoint]) -> Vec<(BoundaryStatus, f64, f64)> {
    let mut runs = Vec::new();
    let mut i = 0;
    while i < points.len() {
        let s = points[i].status;
        let mut j = i;
        while j + 1 < points.len() && points[j + 1].status == s {
            j += 1;
        }
        if s != BoundaryStatus::Solved {
            runs.push((s, points[i].stiffness_scale, points[j].stiffness_scale));
        }
        i = j + 1;
    }
    runs
}

/// The region between boundary `b` and the horizontal chart edge at `edge_deg` (0: the bottom,
/// the operating side; `top_deg`: the top, the jamming side), with its label placed where the
/// region is tall, or only in the legend when it is a sliver. None when the region is empty.
fn region(
    b: &Boundary,
    (klo, khi): (f64, f64),
    edge_deg: f64,
    top_deg: f64,
    label: String,
    fill: Fill,
) -> Result<Option<Region>, PlotError> {
    let ys_b: Vec<f64> = b
        .solved
        .iter()
        .map(|p| p.max_misalign_rad.to_degrees().clamp(0.0, top_deg))
        .collect();
    let room: Vec<f64> = ys_b.iter().map(|y| (y - edge_deg).abs()).collect();
    if !room.iter().any(|h| *h > 0.0) {
        return Ok(None);
    }
    let xs: Vec<f64> = std::iter::once(klo)
        .chain(b.solved.iter().map(|p| p.stiffness_scale))
        .chain(std::iter::once(khi))
        .collect();
    let ys: Vec<f64> = std::iter::once(edge_deg)
        .chain(ys_b.iter().copied())
        .chain(std::iter::once(edge_deg))
        .collect();
    let spot = label_spot(b, &room, (klo, khi), top_deg, &label);
    let mut reg = Region::new(label, &xs, &ys)?.fill(fill).outline(false);
    match spot {
        Some((x, h)) => {
            let y = if edge_deg > 0.0 {
                edge_deg - 0.5 * h
            } else {
                edge_deg + 0.5 * h
            };
            reg = reg.label_at(x, y);
        }
        None => reg = reg.label_inside(false),
    }
    Ok(Some(reg))
}

/// Where a region label fits: `(stiffness scale, height in deg)` of a stretch as wide as the
/// label over which the region is at least `height` tall everywhere. Prefers two thirds along
/// the axis when the region is tall there, else the tallest stretch; None if every stretch is
/// under 12 % of the chart height. The label width is estimated from its length against the
/// plot width the layout leaves (about 60 % of the chart width).
fn label_spot(
    b: &Boundary,
    room: &[f64],
    (klo, khi): (f64, f64),
    top_deg: f64,
    label: &str,
) -> Option<(f64, f64)> {
    let half_w = 0.5 * (label.chars().count() as f64 * 7.0 + 12.0) / (0.6 * WIDTH_PX) * (khi - klo);
    let ks: Vec<f64> = b.solved.iter().map(|p| p.stiffness_scale).collect();
    let stretch = |x: f64| {
        let (a, z) = (x - half_w, x + half_w);
        if a < klo || z > khi {
            return None;
        }
        ks.iter()
            .zip(room)
            .filter(|(k, _)| **k >= a && **k <= z)
            .map(|(_, h)| *h)
            .reduce(f64::min)
    };
    let preferred = klo + (khi - klo) * 2.0 / 3.0;
    if let Some(h) = stretch(preferred).filter(|h| *h >= 0.3 * top_deg) {
        return Some((preferred, h));
    }
    (0..=48)
        .map(|i| klo + (khi - klo) * f64::from(i) / 48.0)
        .filter_map(|x| stretch(x).map(|h| (x, h)))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .filter(|(_, h)| *h >= 0.12 * top_deg)
}

/// Builds the chart; any invalid input surfaces as a [`PlotError`].
fn chart(
    r: &SweepResult,
    name: &str,
    study_limit_n: Option<f64>,
    overlay: Option<&[(f64, f64)]>,
) -> Result<String, PlotError> {
    let (klo, khi) = r.settings.stiffness_range;
    let top_deg = r.settings.misalign_max_rad.to_degrees();
    let n_k = r.stiffness_scale.len();
    let n_t = r.misalign_rad.len();

    let title = if name.is_empty() {
        "Allowable track misalignment vs panel stiffness".to_string()
    } else {
        format!("{name}: allowable track misalignment vs panel stiffness")
    };
    let fine = r.boundaries.first().map_or(0, |b| b.solved.len());
    let mut subtitle = format!(
        "Misaligned track: roller {} · {n_k} × {n_t} grid · boundaries solved by bisection at \
         {fine} stiffness scales",
        r.settings.roller + 1
    );
    match interpolation_error_rad(r) {
        Some(e) => {
            let _ = write!(
                subtitle,
                " · markers: grid interpolation, within {} deg",
                format_sig(e.to_degrees(), 2)
            );
        }
        None => subtitle.push_str(" · markers: grid interpolation"),
    }

    let mut c = Chart::new(title, WIDTH_PX, HEIGHT_PX)?
        .subtitle(subtitle)
        .x_axis(Axis::linear("Panel stiffness scale", "-").range(klo, khi)?)
        .y_axis(Axis::linear("Track misalignment", "deg").range(0.0, top_deg)?)
        .legend(LegendPosition::OutsideRight);

    // The grid as a heatmap: one cell per grid point, centred on it, values in kN.
    if n_k >= 2 && n_t >= 2 {
        let mut values = Vec::with_capacity(n_k * n_t);
        for j in 0..n_t {
            for i in 0..n_k {
                let v = r
                    .max_force_n
                    .get(i)
                    .and_then(|row| row.get(j))
                    .copied()
                    .unwrap_or(f64::NAN);
                values.push(v / 1e3);
            }
        }
        let t_deg: Vec<f64> = r.misalign_rad.iter().map(|t| t.to_degrees()).collect();
        c = c.heatmap(
            Heatmap::new(
                &cell_edges(&r.stiffness_scale),
                &cell_edges(&t_deg),
                &values,
            )?
            .ramp(ColourRamp::Grey)
            .colour_axis(Axis::linear("Max actuator force over the stroke", "kN")),
        );
    }

    // Limits, strictest (smallest force) first.
    let mut order: Vec<usize> = (0..r.boundaries.len()).collect();
    order.sort_by(|&a, &b| r.boundaries[a].limit_n.total_cmp(&r.boundaries[b].limit_n));

    // Regions, labelled by the limit the study uses: below its boundary the flap operates,
    // above it it jams. Without it (not among the swept limits), below the strictest boundary
    // the max force is within every limit, above the most lenient one it exceeds every limit.
    // Unsolved points sit at 0 (jams aligned) or at the range end (beyond range), which is
    // where the region edge really is within the chart.
    let study = study_limit_n.and_then(|l| {
        order
            .iter()
            .position(|&i| (r.boundaries[i].limit_n - l).abs() <= 1e-9 * l.abs())
    });
    let regions = match (study, order.first(), order.last()) {
        (Some(rank), _, _) => {
            let b = &r.boundaries[order[rank]];
            Some((
                b,
                b,
                format!("operates: force within the {} limit", kn(b.limit_n)),
                format!("jams: force above the {} limit", kn(b.limit_n)),
            ))
        }
        (None, Some(&lo), Some(&hi)) => {
            let (bl, bh) = (&r.boundaries[lo], &r.boundaries[hi]);
            Some((
                bl,
                bh,
                format!("operates with every limit (force ≤ {})", kn(bl.limit_n)),
                format!("jams with every limit (force > {})", kn(bh.limit_n)),
            ))
        }
        _ => None,
    };
    if let Some((bl, bh, below, above)) = regions {
        // The operating side only labelled, so the heatmap shows through; the jamming side
        // hatched.
        let fill = Fill::solid(Colour::WHITE, 0.0);
        // A region too thin for its label keeps it in the legend.
        if let Some(reg) = region(bl, (klo, khi), 0.0, top_deg, below, fill)? {
            let listed = !reg.label_inside;
            c = c.region(reg.legend(listed));
        }
        let fill = Fill::Hatched {
            hatch: Hatch::Diagonal,
            colour: Colour::grey(0.35),
            background: None,
            spacing_px: 8.0,
        };
        if let Some(reg) = region(bh, (klo, khi), top_deg, top_deg, above, fill)? {
            let listed = !reg.label_inside;
            c = c.region(reg.legend(listed));
        }
    }

    // Boundaries: the solved line (broken where unsolved) and the grid interpolation.
    let status_of = |rank: usize, k: f64| {
        let tol = 1e-9 * k.abs().max(1.0);
        r.boundaries[order[rank]]
            .solved
            .iter()
            .find(|p| (p.stiffness_scale - k).abs() <= tol)
            .map(|p| p.status)
    };
    // Whether any boundary leaves the chart at the top (limit not reached) or the bottom
    // (jams when aligned): one legend key each for the edge markers.
    let mut edge_marks = (false, false);
    for (rank, &bi) in order.iter().enumerate() {
        let b = &r.boundaries[bi];
        let colour = LIMIT_COLOURS[rank % LIMIT_COLOURS.len()];
        let is_study = study == Some(rank);
        let solved = |i: usize| {
            b.solved
                .get(i)
                .is_some_and(|p| p.status == BoundaryStatus::Solved)
        };
        let xs: Vec<f64> = b.solved.iter().map(|p| p.stiffness_scale).collect();
        let ys: Vec<f64> = b
            .solved
            .iter()
            .enumerate()
            .map(|(i, p)| {
                if solved(i) {
                    p.max_misalign_rad.to_degrees()
                } else {
                    f64::NAN
                }
            })
            .collect();
        let mut label = format!("{} limit", kn(b.limit_n));
        if is_study {
            label.push_str(", used by the study");
        }
        for (status, ..) in unsolved_runs(&b.solved) {
            match status {
                BoundaryStatus::BeyondRange => edge_marks.0 = true,
                _ => edge_marks.1 = true,
            }
        }
        c = c.line(
            Series::new(label, &xs, &ys)?
                .colour(colour)
                .style(LIMIT_STYLES[rank % LIMIT_STYLES.len()])
                .width(if is_study { 2.6 } else { 2.0 }),
        );
        // The limit written at the right end of its line, above it.
        if let Some((k, t)) = (0..b.solved.len())
            .rev()
            .find(|&i| solved(i))
            .map(|i| (xs[i], ys[i]))
        {
            let text = if is_study {
                format!("{} (study)", kn(b.limit_n))
            } else {
                kn(b.limit_n)
            };
            c = c.annotate(
                Annotation::new(k, t, text)
                    .anchor(Anchor::End)
                    .offset(-4.0, -9.0)
                    .colour(colour)
                    .backdrop(true),
            );
        }
        // A solved point between two unsolved ones makes no line: mark it with a dot.
        let isolated: Vec<(f64, f64)> = b
            .solved
            .iter()
            .enumerate()
            .filter(|&(i, _)| solved(i) && !(i > 0 && solved(i - 1)) && !solved(i + 1))
            .flat_map(|(_, p)| {
                [
                    (p.stiffness_scale, p.max_misalign_rad.to_degrees()),
                    (f64::NAN, f64::NAN),
                ]
            })
            .collect();
        if !isolated.is_empty() {
            c = c.line(
                Series::from_points("", isolated)
                    .colour(colour)
                    .style(LineStyle::Solid)
                    .width(1.5)
                    .marker(Marker::Circle),
            );
        }
        let ys_grid: Vec<f64> = b
            .interpolated_rad
            .iter()
            .map(|t| t.map_or(f64::NAN, f64::to_degrees))
            .collect();
        let n = ys_grid.len().min(r.stiffness_scale.len());
        c = c.line(
            Series::new("", &r.stiffness_scale[..n], &ys_grid[..n])?
                .colour(colour)
                .style(LineStyle::Dotted)
                .width(0.5)
                .marker(LIMIT_MARKERS[rank % LIMIT_MARKERS.len()]),
        );
        // Unsolved stretches: markers on the chart edge where the boundary leaves it (the
        // limit's legend entry says why). A limit beyond the range at some scale implies every larger
        // limit is too, and jamming aligned implies every smaller limit jams aligned: each edge
        // position gets one marker, of the limit closest to the chart.
        for (status, a, z) in unsolved_runs(&b.solved) {
            // Just inside the edge (1.5 % of the height), clear of the frame line.
            let (y, marker) = match status {
                BoundaryStatus::BeyondRange => (0.985 * top_deg, Marker::Triangle),
                _ => (0.015 * top_deg, Marker::Cross),
            };
            let covered = |k: f64| match status {
                BoundaryStatus::BeyondRange => (0..rank).any(|j| status_of(j, k) == Some(status)),
                _ => (rank + 1..order.len()).any(|j| status_of(j, k) == Some(status)),
            };
            let pts = b
                .solved
                .iter()
                .filter(|p| p.status == status && p.stiffness_scale >= a && p.stiffness_scale <= z)
                .filter(|p| !covered(p.stiffness_scale))
                .flat_map(|p| [(p.stiffness_scale, y), (f64::NAN, f64::NAN)]);
            c = c.line(
                Series::from_points("", pts)
                    .colour(colour)
                    .style(LineStyle::Solid)
                    .width(0.2)
                    .marker(marker),
            );
        }
    }

    // One key per kind of edge marker, in neutral grey (each limit's markers have its colour).
    if edge_marks.0 {
        c = c.line(
            Series::from_points(
                format!(
                    "limit not reached below {} deg (top edge)",
                    format_sig(top_deg, 3)
                ),
                [],
            )
            .colour(Colour::grey(0.3))
            .width(0.2)
            .marker(Marker::Triangle),
        );
    }
    if edge_marks.1 {
        c = c.line(
            Series::from_points("jams even with aligned tracks (bottom edge)", [])
                .colour(Colour::grey(0.3))
                .width(0.2)
                .marker(Marker::Cross),
        );
    }

    // Study samples.
    if let Some(pts) = overlay {
        let stride = pts.len().div_ceil(MAX_OVERLAY_POINTS).max(1);
        let shown: Vec<(f64, f64)> = pts.iter().step_by(stride).copied().collect();
        let outside = pts
            .iter()
            .filter(|&&(k, t)| {
                let d = t.to_degrees();
                !(k >= klo && k <= khi && d >= 0.0 && d <= top_deg)
            })
            .count();
        let mut label = format!("study samples (n = {}", pts.len());
        if stride > 1 {
            let _ = write!(label, ", 1 in {stride} shown");
        }
        if outside > 0 {
            let _ = write!(label, ", {outside} outside");
        }
        label.push(')');
        let xs: Vec<f64> = shown.iter().map(|p| p.0).collect();
        let ys: Vec<f64> = shown.iter().map(|p| p.1.to_degrees()).collect();
        c = c.scatter(
            Scatter::new(label, &xs, &ys)?
                .colour(Colour::rgb(0xcc, 0x79, 0xa7))
                .radius(2.2)
                .opacity(0.55),
        );
    }

    Ok(c.render())
}

/// A minimal valid SVG stating why the chart could not be drawn.
fn fallback_svg(name: &str, message: &str) -> String {
    fn esc(s: &str) -> String {
        let mut o = String::with_capacity(s.len());
        for ch in s.chars() {
            match ch {
                '&' => o.push_str("&amp;"),
                '<' => o.push_str("&lt;"),
                '>' => o.push_str("&gt;"),
                '"' => o.push_str("&quot;"),
                '\'' => o.push_str("&apos;"),
                c if c.is_control() => o.push(' '),
                c => o.push(c),
            }
        }
        o
    }
    format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{WIDTH_PX}\" height=\"120\" \
         viewBox=\"0 0 {WIDTH_PX} 120\" font-family=\"sans-serif\" font-size=\"12\" \
         class=\"flapstack-chart\"><rect width=\"{WIDTH_PX}\" height=\"120\" fill=\"#ffffff\"/>\
         <text x=\"12\" y=\"30\" font-weight=\"bold\">{}: sweep chart not drawn</text>\
         <text x=\"12\" y=\"56\">{}</text></svg>",
        esc(name),
        esc(message)
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mechanism::sweep::{self, SweepSettings};
    use std::path::Path;

    /// The shipped fowler_flap assembly swept on a 5 x 5 grid (17 boundary stiffness values).
    fn small_sweep() -> SweepResult {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assemblies/fowler_flap.toml");
        let file = crate::input::load(&path).expect("the shipped assembly is valid");
        let mech = file
            .mechanism
            .as_ref()
            .expect("fowler_flap has a [mechanism]");
        let mut s = file
            .sweep
            .clone()
            .expect("a mechanism always has sweep settings");
        s.grid = 5;
        sweep::run(mech, &s)
    }

    fn text(r: &SweepResult, overlay: Option<&[(f64, f64)]>) -> String {
        String::from_utf8(render_svg_with(r, "fowler_flap", Some(5000.0), overlay))
            .expect("SVG is UTF-8")
    }

    /// Contents of every `<g ...>` whose start tag contains `tag_part`, up to its `</g>`
    /// (the groups searched here have no nested groups).
    fn groups<'a>(svg: &'a str, tag_part: &str) -> Vec<&'a str> {
        let mut out = Vec::new();
        let mut rest = svg;
        while let Some(i) = rest.find("<g ") {
            let tail = &rest[i..];
            let head_end = tail.find('>').unwrap_or(tail.len());
            let body_end = tail.find("</g>").unwrap_or(tail.len());
            if tail[..head_end].contains(tag_part) {
                out.push(&tail[head_end.min(body_end)..body_end]);
            }
            rest = &tail[head_end.max(1)..];
        }
        out
    }

    /// Number of points in the polylines of a group.
    fn polyline_points(body: &str) -> usize {
        body.split("points=\"")
            .skip(1)
            .map(|p| p.split('"').next().unwrap_or("").split_whitespace().count())
            .sum()
    }

    #[test]
    fn small_sweep_chart_has_every_layer() {
        let r = small_sweep();
        assert_eq!(r.boundaries.len(), 3, "fowler_flap sweeps 4.5, 5 and 6 kN");
        let svg = text(&r, None);
        assert!(svg.starts_with("<svg xmlns=\"http://www.w3.org/2000/svg\""));
        assert!(svg.trim_end().ends_with("</svg>"));
        assert!(
            !svg.contains("NaN") && !svg.contains("inf"),
            "non-finite number written"
        );
        assert!(svg.contains("fowler_flap: allowable track misalignment vs panel stiffness"));
        // Settings: roller index 0 is roller 1; 5 x 5 grid; 4 (n - 1) + 1 = 17 solved points.
        assert!(
            svg.contains("Misaligned track: roller 1 · 5 × 5 grid"),
            "subtitle"
        );
        assert!(svg.contains("bisection at 17 stiffness scales"), "subtitle");
        assert!(svg.contains("Panel stiffness scale [-]"));
        assert!(svg.contains("Track misalignment [deg]"));
        assert!(svg.contains("Max actuator force over the stroke [kN]"));
        // One heatmap cell per grid point.
        let heat = groups(&svg, "class=\"heatmap\"");
        assert_eq!(heat.len(), 1);
        assert_eq!(heat[0].matches("<rect").count(), 25);
        // One solved boundary line (2 px, the study's 2.6 px) per limit, each with its own
        // dash pattern, each named once in the legend and once at its right end.
        let solved: Vec<&str> = groups(&svg, "class=\"line\"")
            .into_iter()
            .zip(svg.split("<g class=\"line\"").skip(1))
            .filter(|(_, head)| {
                let head = head.split('>').next().unwrap_or("");
                head.contains("stroke-width=\"2\"") || head.contains("stroke-width=\"2.6\"")
            })
            .map(|(g, _)| g)
            .collect();
        assert_eq!(solved.len(), 3);
        let dashes: std::collections::HashSet<_> = svg
            .split("<g class=\"line\"")
            .skip(1)
            .filter_map(|t| t.split('>').next())
            .filter(|t| t.contains("stroke-width=\"2\"") || t.contains("stroke-width=\"2.6\""))
            .map(|t| {
                t.split("stroke-dasharray=")
                    .nth(1)
                    .unwrap_or("solid")
                    .to_string()
            })
            .collect();
        assert_eq!(dashes.len(), 3, "{dashes:?}");
        for ((legend, end), b) in [
            ("4.5 kN limit", "4.5 kN"),
            ("5 kN limit, used by the study", "5 kN (study)"),
            ("6 kN limit", "6 kN"),
        ]
        .iter()
        .zip(&r.boundaries)
        {
            assert_eq!(svg.matches(&format!(">{legend}<")).count(), 1, "{legend}");
            assert_eq!(svg.matches(&format!(">{end}<")).count(), 1, "{end}");
            // Every solved point of the boundary is drawn on the line.
            let n_solved = b
                .solved
                .iter()
                .filter(|p| p.status == BoundaryStatus::Solved)
                .count();
            assert!(n_solved >= 2);
        }
        let drawn: Vec<usize> = solved.iter().map(|g| polyline_points(g)).collect();
        let expected: Vec<usize> = r
            .boundaries
            .iter()
            .map(|b| {
                b.solved
                    .iter()
                    .filter(|p| p.status == BoundaryStatus::Solved)
                    .count()
            })
            .collect();
        assert_eq!(
            drawn, expected,
            "one polyline vertex per solved point, limits ascending"
        );
        // Region labels by the study's limit, inside the regions only; the grid interpolation
        // is named by the subtitle, not the legend.
        assert_eq!(
            svg.matches(">operates: force within the 5 kN limit<")
                .count(),
            1
        );
        assert_eq!(svg.matches(">jams: force above the 5 kN limit<").count(), 1);
        assert_eq!(groups(&svg, "class=\"region\"").len(), 2);
        assert!(svg.contains("markers: grid interpolation, within"));
        assert!(!svg.contains("(grid interpolation)") && !svg.contains("(solved)"));
        // Without the study's limit among the swept ones: the strictest and the most lenient.
        let other = String::from_utf8(render_svg(&r, "fowler_flap", Some(3000.0))).unwrap();
        assert_eq!(
            other
                .matches(">operates with every limit (force ≤ 4.5 kN)<")
                .count(),
            1
        );
        assert_eq!(
            other
                .matches(">jams with every limit (force &gt; 6 kN)<")
                .count(),
            1
        );
        assert!(!other.contains("used by the study"));
        assert!(!svg.contains("study samples"));
    }

    #[test]
    fn subtitle_states_the_interpolation_error() {
        // Independent route: the fine stiffness list has 4 points per grid interval, so grid
        // row i sits at fine index 4 i (mechanism::sweep::run).
        let r = small_sweep();
        let mut worst: f64 = 0.0;
        for b in &r.boundaries {
            for (i, t) in b.interpolated_rad.iter().enumerate() {
                let p = b.solved[4 * i];
                assert!((p.stiffness_scale - r.stiffness_scale[i]).abs() < 1e-12);
                if let (Some(t), BoundaryStatus::Solved) = (t, p.status) {
                    worst = worst.max((t - p.max_misalign_rad).abs());
                }
            }
        }
        assert!(worst > 0.0);
        let want = format!(
            "markers: grid interpolation, within {} deg",
            format_sig(worst.to_degrees(), 2)
        );
        assert!(text(&r, None).contains(&want), "missing {want}");
    }

    #[test]
    fn helpers() {
        // Cells centred on grid values 0, 1, 3: edges at the ends and the midpoints 0.5, 2.
        assert_eq!(cell_edges(&[0.0, 1.0, 3.0]), vec![0.0, 0.5, 2.0, 3.0]);
        assert!(cell_edges(&[]).is_empty());
        assert_eq!(kn(4500.0), "4.5 kN");
        assert_eq!(kn(5000.0), "5 kN");
        assert_eq!(kn(3805.0), "3.805 kN");
    }

    /// A hand-made result exercising every boundary status; 0..10 deg, stiffness 0.5..2.
    fn synthetic() -> SweepResult {
        let deg = |d: f64| d.to_radians();
        let pt = |k: f64, d: f64, status| BoundaryPoint {
            stiffness_scale: k,
            max_misalign_rad: deg(d),
            status,
        };
        use BoundaryStatus::{BeyondRange as B, JamsWhenAligned as J, Solved as S};
        let ks = [0.5, 1.0, 1.5, 2.0];
        let boundary = |limit_n: f64, pts: [(f64, BoundaryStatus); 4]| Boundary {
            limit_n,
            solved: ks.iter().zip(pts).map(|(&k, (d, s))| pt(k, d, s)).collect(),
            interpolated_rad: vec![None, Some(deg(4.0))],
        };
        SweepResult {
            settings: SweepSettings {
                roller: 2,
                misalign_max_rad: deg(10.0),
                stiffness_range: (0.5, 2.0),
                grid: 2,
                limits_n: vec![6000.0, 4000.0, 5000.0],
            },
            misalign_rad: vec![0.0, deg(10.0)],
            stiffness_scale: vec![0.5, 2.0],
            max_force_n: vec![vec![3000.0, 6000.0], vec![4500.0, 9000.0]],
            // Deliberately not in ascending limit order.
            boundaries: vec![
                boundary(6000.0, [(10.0, B), (10.0, B), (8.0, S), (10.0, B)]),
                boundary(4000.0, [(10.0, B), (4.0, S), (3.0, S), (0.0, J)]),
                boundary(5000.0, [(10.0, B), (10.0, B), (6.0, S), (5.0, S)]),
            ],
        }
    }

    #[test]
    fn unsolved_points_are_clipped_and_explained() {
        let r = synthetic();
        let svg = String::from_utf8(render_svg(&r, "synthetic", None)).expect("UTF-8");
        assert!(!svg.contains("NaN") && !svg.contains("inf"));
        assert!(svg.contains("Misaligned track: roller 3 · 2 × 2 grid"));
        // One legend key per kind of edge marker, beside one entry per limit.
        for row in [
            ">limit not reached below 10 deg (top edge)<",
            ">jams even with aligned tracks (bottom edge)<",
            ">4 kN limit<",
            ">5 kN limit<",
            ">6 kN limit<",
        ] {
            assert_eq!(svg.matches(row).count(), 1, "{row}");
        }
        // Solved lines stop at unsolved points: 4 kN (black) keeps 1.0 and 1.5, 5 kN (blue)
        // keeps 1.5 and 2.0, 6 kN's lone solved point is a dot instead of a line.
        let solved = groups(&svg, "stroke-width=\"2\"");
        let drawn: Vec<usize> = solved.iter().map(|g| polyline_points(g)).collect();
        assert_eq!(drawn, vec![2, 2, 0]);
        // Edge markers, one per edge position, of the limit nearest the chart: at 0.5 the
        // 4 kN triangle (5 and 6 kN are implied), at 1.0 the 5 kN one (6 kN implied), at 2.0
        // the 6 kN one; the 4 kN cross at 2.0 on the bottom edge.
        let markers: String = groups(&svg, "class=\"markers\"").concat();
        let triangles: Vec<&str> = markers
            .split("<polygon points=\"")
            .skip(1)
            .filter_map(|p| p.split("/>").next())
            .filter(|p| p.split('"').next().unwrap_or("").split_whitespace().count() == 3)
            .collect();
        assert_eq!(triangles.len(), 3, "{markers}");
        for colour in ["#000000", "#0072b2", "#d55e00"] {
            let n = triangles.iter().filter(|p| p.contains(colour)).count();
            assert_eq!(n, 1, "one triangle in {colour}");
        }
        assert_eq!(markers.matches("<path").count(), 1, "one cross");
        // Circles: the 4 kN grid-interpolation marker (open) and the 6 kN isolated dot.
        assert_eq!(markers.matches("<circle").count(), 2);
        assert!(markers.contains("r=\"3.1\" fill=\"#d55e00\""), "6 kN dot");
    }

    #[test]
    fn overlay_is_drawn_and_counted() {
        let r = synthetic();
        let pts = [
            (1.0, 2f64.to_radians()),
            (0.6, 1f64.to_radians()),
            (1.9, 9f64.to_radians()),
            (3.0, 1f64.to_radians()),
            (1.0, -0.5f64.to_radians()),
        ];
        let svg =
            String::from_utf8(render_svg_with(&r, "synthetic", None, Some(&pts))).expect("UTF-8");
        assert!(svg.contains(">study samples (n = 5, 2 outside)<"));
        let scatter = groups(&svg, "class=\"scatter\"");
        assert_eq!(scatter.len(), 1);
        assert_eq!(scatter[0].matches("<circle").count(), 3);
        assert!(svg.contains("fill-opacity=\"0.55\""));
        // 10 000 samples: every 3rd (10 000 / 4000 rounded up) is drawn, 3334 dots.
        let many: Vec<(f64, f64)> = (0..10_000)
            .map(|i| (0.5 + 1.5 * f64::from(i) / 10_000.0, 0.05))
            .collect();
        let svg =
            String::from_utf8(render_svg_with(&r, "synthetic", None, Some(&many))).expect("UTF-8");
        assert!(svg.contains(">study samples (n = 10000, 1 in 3 shown)<"));
        let scatter = groups(&svg, "class=\"scatter\"");
        assert_eq!(scatter[0].matches("<circle").count(), 3334);
    }

    #[test]
    fn malformed_results_give_a_message_not_a_panic() {
        // Reversed stiffness range: the axis cannot be drawn.
        let mut r = synthetic();
        r.settings.stiffness_range = (2.0, 0.5);
        let svg = String::from_utf8(render_svg(&r, "bad<name>", None)).expect("UTF-8");
        assert!(svg.starts_with("<svg xmlns=\"http://www.w3.org/2000/svg\""));
        assert!(svg.ends_with("</svg>"));
        assert!(svg.contains("bad&lt;name&gt;: sweep chart not drawn"));
        assert!(svg.contains("range 2 .. 0.5 is invalid"), "{svg}");
        // Ragged grid rows, NaN forces and boundaries, no boundaries at all: still a chart.
        let mut r = synthetic();
        r.max_force_n = vec![vec![f64::NAN], vec![]];
        r.boundaries[0].solved[2].max_misalign_rad = f64::NAN;
        r.boundaries[1].interpolated_rad.clear();
        let svg = String::from_utf8(render_svg(&r, "ragged", None)).expect("UTF-8");
        assert!(svg.contains("class=\"flapstack-chart\"") && !svg.contains("NaN"));
        r.boundaries.clear();
        r.stiffness_scale.clear();
        let svg = String::from_utf8(render_svg(&r, "", None)).expect("UTF-8");
        assert!(svg.contains("Allowable track misalignment vs panel stiffness"));
        assert!(!svg.contains("NaN"));
    }
}
