//! Drawing pieces shared by both chart kinds: the root element and title, hatch pattern
//! definitions, grid, plot frame, axes with ticks and titles, markers, the heatmap colour bar,
//! backdrop labels and the "no data" note.
//!
//! It exists so that [`Chart`](super::Chart) and [`BarChart`](super::BarChart) look alike (same
//! fonts, sizes, greys) and so that layout constants live in one place.

use super::PlotError;
use super::axis::{Resolved, Scale};
use super::clip::Rect;
use super::style::{Colour, ColourRamp, Fill, Hatch, Marker};
use super::svg::{FONT_FAMILY, ID_PLACEHOLDER, Svg, Tag, num, text_width};
use super::ticks::NumLabel;

/// Chart title font size, px.
pub(crate) const TITLE_PX: f64 = 15.0;
/// Subtitle font size, px.
pub(crate) const SUBTITLE_PX: f64 = 11.0;
/// Axis title font size, px.
pub(crate) const AXIS_TITLE_PX: f64 = 12.0;
/// Tick label, legend and annotation font size, px.
pub(crate) const TICK_PX: f64 = 11.0;
/// Length of tick marks outside the frame, px.
pub(crate) const TICK_LEN: f64 = 4.0;
/// Major grid line colour (light enough not to compete with data in print).
const GRID: &str = "#d9d9d9";
/// Minor grid line colour.
const MINOR_GRID: &str = "#eeeeee";
/// Secondary text colour (subtitle, notes).
pub(crate) const MUTED: &str = "#555555";

/// Smallest accepted chart side, px.
pub(crate) const MIN_SIZE_PX: f64 = 100.0;
/// Largest accepted chart side, px.
pub(crate) const MAX_SIZE_PX: f64 = 20_000.0;

/// Checks a chart size.
pub(crate) fn check_size(width: f64, height: f64) -> Result<(), PlotError> {
    let ok = |v: f64| v.is_finite() && (MIN_SIZE_PX..=MAX_SIZE_PX).contains(&v);
    if ok(width) && ok(height) {
        Ok(())
    } else {
        Err(PlotError::InvalidSize { width, height })
    }
}

/// Opens the root `<svg>` element (namespace, size, viewBox, font) with an accessible title
/// and a white background.
pub(crate) fn open_root(svg: &mut Svg, width: f64, height: f64, title: &str, class: &str) {
    svg.open(
        Tag::new("svg")
            .raw("xmlns", "http://www.w3.org/2000/svg")
            .num("width", width)
            .num("height", height)
            .raw("viewBox", &format!("0 0 {} {}", num(width), num(height)))
            .raw("font-family", FONT_FAMILY)
            .num("font-size", TICK_PX)
            .raw("class", class),
    );
    if !title.is_empty() {
        svg.text(Tag::new("title"), title);
    }
    svg.leaf(
        Tag::new("rect")
            .num("width", width)
            .num("height", height)
            .raw("fill", "#ffffff"),
    );
}

/// Height taken by title and subtitle above the plot, px.
pub(crate) fn title_block(title: &str, subtitle: &str) -> f64 {
    let mut h = 12.0;
    if !title.is_empty() {
        h += TITLE_PX + 10.0;
    }
    if !subtitle.is_empty() {
        h += SUBTITLE_PX + 6.0;
    }
    h
}

/// Draws the centred title and subtitle.
pub(crate) fn draw_title(svg: &mut Svg, width: f64, title: &str, subtitle: &str) {
    let mut y = 8.0;
    if !title.is_empty() {
        y += TITLE_PX;
        svg.text(
            Tag::new("text")
                .num("x", width / 2.0)
                .num("y", y)
                .raw("text-anchor", "middle")
                .num("font-size", TITLE_PX)
                .raw("font-weight", "bold"),
            title,
        );
    }
    if !subtitle.is_empty() {
        y += SUBTITLE_PX + 6.0;
        svg.text(
            Tag::new("text")
                .num("x", width / 2.0)
                .num("y", y)
                .raw("text-anchor", "middle")
                .num("font-size", SUBTITLE_PX)
                .raw("fill", MUTED),
            subtitle,
        );
    }
}

/// The distinct hatch fills used in one chart, written once as `<pattern>` definitions.
pub(crate) struct Patterns {
    fills: Vec<Fill>,
}

impl Patterns {
    /// No patterns yet.
    pub(crate) fn new() -> Patterns {
        Patterns { fills: Vec::new() }
    }

    /// Records `fill` if it is a hatch not seen before.
    pub(crate) fn register(&mut self, fill: &Fill) {
        if matches!(fill, Fill::Hatched { .. }) && !self.fills.contains(fill) {
            self.fills.push(*fill);
        }
    }

    /// Element id of a registered hatch.
    fn id(&self, fill: &Fill) -> Option<String> {
        self.fills
            .iter()
            .position(|f| f == fill)
            .map(|i| format!("{ID_PLACEHOLDER}-h{i}"))
    }

    /// Writes the `<defs>` block (nothing if no hatch is used).
    pub(crate) fn write_defs(&self, svg: &mut Svg) {
        if self.fills.is_empty() {
            return;
        }
        svg.open(Tag::new("defs"));
        for f in &self.fills {
            let Fill::Hatched {
                hatch,
                colour,
                background,
                spacing_px,
            } = *f
            else {
                continue;
            };
            let s = if spacing_px.is_finite() {
                spacing_px.clamp(2.0, 40.0)
            } else {
                6.0
            };
            let angle = match hatch {
                Hatch::Diagonal | Hatch::Cross => 45.0,
                Hatch::BackDiagonal => -45.0,
                Hatch::Horizontal => 90.0,
                Hatch::Vertical => 0.0,
            };
            // Every registered fill has an id; the default is never used.
            let id = self.id(f).unwrap_or_default();
            svg.open(
                Tag::new("pattern")
                    .raw("id", &id)
                    .raw("patternUnits", "userSpaceOnUse")
                    .num("width", s)
                    .num("height", s)
                    .raw("patternTransform", &format!("rotate({})", num(angle))),
            );
            if let Some(bg) = background {
                svg.leaf(
                    Tag::new("rect")
                        .num("width", s)
                        .num("height", s)
                        .raw("fill", &bg.hex()),
                );
            }
            let line = |svg: &mut Svg, x1: f64, y1: f64, x2: f64, y2: f64| {
                svg.leaf(
                    Tag::new("line")
                        .num("x1", x1)
                        .num("y1", y1)
                        .num("x2", x2)
                        .num("y2", y2)
                        .raw("stroke", &colour.hex())
                        .num("stroke-width", 0.9),
                );
            };
            line(svg, s / 2.0, 0.0, s / 2.0, s);
            if hatch == Hatch::Cross {
                line(svg, 0.0, s / 2.0, s, s / 2.0);
            }
            svg.close();
        }
        svg.close();
    }

    /// Adds `fill` (and `fill-opacity`) attributes painting with `fill`.
    pub(crate) fn paint(&self, t: Tag, fill: &Fill) -> Tag {
        match *fill {
            Fill::Solid { colour, opacity } => {
                let t = t.raw("fill", &colour.hex());
                if opacity < 1.0 {
                    t.num("fill-opacity", (opacity * 1000.0).round() / 1000.0)
                } else {
                    t
                }
            }
            Fill::Hatched { .. } => match self.id(fill) {
                Some(id) => t.raw("fill", &format!("url(#{id})")),
                None => t.raw("fill", "none"),
            },
        }
    }
}

/// Greatest estimated width of the tick labels, px.
pub(crate) fn max_label_width(res: &Resolved, font_px: f64) -> f64 {
    res.ticks
        .iter()
        .map(|t| t.label.width(font_px))
        .fold(0.0, f64::max)
}

/// Vertical grid lines at the x ticks (minor ones lighter).
pub(crate) fn grid_x(svg: &mut Svg, r: &Rect, res: &Resolved, s: &Scale) {
    svg.open(Tag::new("g").raw("class", "grid").num("stroke-width", 0.7));
    for (vals, colour) in [
        (res.minor.clone(), MINOR_GRID),
        (res.ticks.iter().map(|t| t.value).collect(), GRID),
    ] {
        for v in vals {
            if let Some(x) = s
                .map(v)
                .filter(|x| *x >= r.left - 1e-6 && *x <= r.right + 1e-6)
            {
                svg.leaf(
                    Tag::new("line")
                        .num("x1", x)
                        .num("y1", r.top)
                        .num("x2", x)
                        .num("y2", r.bottom)
                        .raw("stroke", colour),
                );
            }
        }
    }
    svg.close();
}

/// Horizontal grid lines at the y ticks (minor ones lighter).
pub(crate) fn grid_y(svg: &mut Svg, r: &Rect, res: &Resolved, s: &Scale) {
    svg.open(Tag::new("g").raw("class", "grid").num("stroke-width", 0.7));
    for (vals, colour) in [
        (res.minor.clone(), MINOR_GRID),
        (res.ticks.iter().map(|t| t.value).collect(), GRID),
    ] {
        for v in vals {
            if let Some(y) = s
                .map(v)
                .filter(|y| *y >= r.top - 1e-6 && *y <= r.bottom + 1e-6)
            {
                svg.leaf(
                    Tag::new("line")
                        .num("x1", r.left)
                        .num("y1", y)
                        .num("x2", r.right)
                        .num("y2", y)
                        .raw("stroke", colour),
                );
            }
        }
    }
    svg.close();
}

/// The plot frame.
pub(crate) fn frame(svg: &mut Svg, r: &Rect) {
    svg.leaf(
        Tag::new("rect")
            .num("x", r.left)
            .num("y", r.top)
            .num("width", r.width())
            .num("height", r.height())
            .raw("fill", "none")
            .raw("stroke", "#000000")
            .num("stroke-width", 0.8),
    );
}

/// Bottom axis: tick marks, labels and the centred title below.
pub(crate) fn axis_x(svg: &mut Svg, r: &Rect, res: &Resolved, s: &Scale, title: &str) {
    svg.open(Tag::new("g").raw("class", "x-axis"));
    let inside = |x: f64| x >= r.left - 1e-6 && x <= r.right + 1e-6;
    for v in &res.minor {
        if let Some(x) = s.map(*v).filter(|x| inside(*x)) {
            tick_mark(svg, x, r.bottom, x, r.bottom + TICK_LEN / 2.0);
        }
    }
    for t in &res.ticks {
        if let Some(x) = s.map(t.value).filter(|x| inside(*x)) {
            tick_mark(svg, x, r.bottom, x, r.bottom + TICK_LEN);
            svg.label(
                Tag::new("text")
                    .num("x", x)
                    .num("y", r.bottom + TICK_LEN + 3.0 + 0.8 * TICK_PX)
                    .raw("text-anchor", "middle"),
                &t.label,
                TICK_PX,
            );
        }
    }
    if !title.is_empty() {
        svg.text(
            Tag::new("text")
                .num("x", (r.left + r.right) / 2.0)
                .num(
                    "y",
                    r.bottom + TICK_LEN + 3.0 + TICK_PX + 6.0 + 0.85 * AXIS_TITLE_PX,
                )
                .raw("text-anchor", "middle")
                .num("font-size", AXIS_TITLE_PX),
            title,
        );
    }
    svg.close();
}

/// Height below the plot needed by [`axis_x`], px.
pub(crate) fn axis_x_height(title: &str) -> f64 {
    TICK_LEN
        + 3.0
        + TICK_PX
        + if title.is_empty() {
            0.0
        } else {
            6.0 + AXIS_TITLE_PX
        }
        + 8.0
}

/// Left axis: tick marks, right-aligned labels and the title rotated along the left edge
/// (its glyphs start at `title_left` px).
pub(crate) fn axis_y(
    svg: &mut Svg,
    r: &Rect,
    res: &Resolved,
    s: &Scale,
    title: &str,
    title_left: f64,
) {
    svg.open(Tag::new("g").raw("class", "y-axis"));
    let inside = |y: f64| y >= r.top - 1e-6 && y <= r.bottom + 1e-6;
    for v in &res.minor {
        if let Some(y) = s.map(*v).filter(|y| inside(*y)) {
            tick_mark(svg, r.left - TICK_LEN / 2.0, y, r.left, y);
        }
    }
    for t in &res.ticks {
        if let Some(y) = s.map(t.value).filter(|y| inside(*y)) {
            tick_mark(svg, r.left - TICK_LEN, y, r.left, y);
            svg.label(
                Tag::new("text")
                    .num("x", r.left - TICK_LEN - 3.0)
                    .num("y", y + 0.35 * TICK_PX)
                    .raw("text-anchor", "end"),
                &t.label,
                TICK_PX,
            );
        }
    }
    if !title.is_empty() {
        rotated_title(
            svg,
            title_left + 0.8 * AXIS_TITLE_PX,
            (r.top + r.bottom) / 2.0,
            title,
        );
    }
    svg.close();
}

/// Width left of the plot needed by [`axis_y`] for the given ticks and title, px.
pub(crate) fn axis_y_width(res: &Resolved, title: &str) -> f64 {
    8.0 + if title.is_empty() {
        0.0
    } else {
        AXIS_TITLE_PX + 8.0
    } + max_label_width(res, TICK_PX)
        + TICK_LEN
        + 4.0
}

/// Text rotated to read bottom-to-top, centred on `(x, y)` (x is the baseline).
fn rotated_title(svg: &mut Svg, x: f64, y: f64, title: &str) {
    svg.text(
        Tag::new("text")
            .num("x", x)
            .num("y", y)
            .raw("text-anchor", "middle")
            .num("font-size", AXIS_TITLE_PX)
            .raw("transform", &format!("rotate(-90 {} {})", num(x), num(y))),
        title,
    );
}

/// A short black tick line.
fn tick_mark(svg: &mut Svg, x1: f64, y1: f64, x2: f64, y2: f64) {
    svg.leaf(
        Tag::new("line")
            .num("x1", x1)
            .num("y1", y1)
            .num("x2", x2)
            .num("y2", y2)
            .raw("stroke", "#000000")
            .num("stroke-width", 0.8),
    );
}

/// Width of the bar of a colour bar, px.
const COLOUR_BAR_PX: f64 = 14.0;
/// Gap between plot and colour bar, px.
const COLOUR_BAR_GAP: f64 = 14.0;

/// Width to the right of the plot taken by a colour bar with these ticks and title, px.
pub(crate) fn colour_bar_width(res: &Resolved, title: &str) -> f64 {
    COLOUR_BAR_GAP
        + COLOUR_BAR_PX
        + TICK_LEN
        + 3.0
        + max_label_width(res, TICK_PX)
        + if title.is_empty() {
            0.0
        } else {
            8.0 + AXIS_TITLE_PX
        }
}

/// A vertical colour bar right of the plot: 64 slices of the ramp, frame, ticks, labels and
/// the rotated title.
pub(crate) fn colour_bar(svg: &mut Svg, r: &Rect, res: &Resolved, ramp: ColourRamp, title: &str) {
    let x0 = r.right + COLOUR_BAR_GAP;
    let (top, bottom) = (r.top, r.bottom);
    let s = Scale::new(res, bottom, top);
    svg.open(Tag::new("g").raw("class", "colour-bar"));
    const N: usize = 64;
    let h = (bottom - top) / N as f64;
    for i in 0..N {
        let c = ramp.at((i as f64 + 0.5) / N as f64);
        let y = bottom - (i as f64 + 1.0) * h;
        svg.leaf(
            Tag::new("rect")
                .num("x", x0)
                .num("y", y)
                .num("width", COLOUR_BAR_PX)
                // Overlap slices slightly so no hairline seams show between them.
                .num("height", h + if i + 1 < N { 0.6 } else { 0.0 })
                .raw("fill", &c.hex()),
        );
    }
    frame(
        svg,
        &Rect {
            left: x0,
            top,
            right: x0 + COLOUR_BAR_PX,
            bottom,
        },
    );
    let xr = x0 + COLOUR_BAR_PX;
    for t in &res.ticks {
        if let Some(y) = s
            .map(t.value)
            .filter(|y| *y >= top - 1e-6 && *y <= bottom + 1e-6)
        {
            tick_mark(svg, xr, y, xr + TICK_LEN, y);
            svg.label(
                Tag::new("text")
                    .num("x", xr + TICK_LEN + 3.0)
                    .num("y", y + 0.35 * TICK_PX)
                    .raw("text-anchor", "start"),
                &t.label,
                TICK_PX,
            );
        }
    }
    if !title.is_empty() {
        let x = xr + TICK_LEN + 3.0 + max_label_width(res, TICK_PX) + 8.0 + 0.8 * AXIS_TITLE_PX;
        rotated_title(svg, x, (top + bottom) / 2.0, title);
    }
    svg.close();
}

/// Text on a semi-opaque white box so it stays legible over hatches and grid lines.
/// `(x, y)` is the anchor point on the text baseline.
pub(crate) fn backdrop_label(
    svg: &mut Svg,
    x: f64,
    y: f64,
    anchor: &str,
    text: &str,
    font_px: f64,
    colour: Colour,
) {
    let w = text_width(text, font_px);
    let x0 = match anchor {
        "end" => x - w,
        "middle" => x - w / 2.0,
        _ => x,
    };
    svg.leaf(
        Tag::new("rect")
            .num("x", x0 - 2.0)
            .num("y", y - 0.85 * font_px)
            .num("width", w + 4.0)
            .num("height", 1.15 * font_px)
            .raw("fill", "#ffffff")
            .num("fill-opacity", 0.8),
    );
    svg.text(
        Tag::new("text")
            .num("x", x)
            .num("y", y)
            .raw("text-anchor", anchor)
            .num("font-size", font_px)
            .raw("fill", &colour.hex()),
        text,
    );
}

/// The "no data" note centred in the plot.
pub(crate) fn no_data(svg: &mut Svg, r: &Rect) {
    svg.text(
        Tag::new("text")
            .num("x", (r.left + r.right) / 2.0)
            .num("y", (r.top + r.bottom) / 2.0)
            .raw("text-anchor", "middle")
            .num("font-size", AXIS_TITLE_PX)
            .raw("font-style", "italic")
            .raw("fill", MUTED)
            .raw("class", "no-data"),
        "no data",
    );
}

/// Draws `marker` of half-size `size` px centred on `(x, y)`.
pub(crate) fn marker(svg: &mut Svg, m: Marker, x: f64, y: f64, size: f64, colour: Colour) {
    let c = colour.hex();
    let poly = |svg: &mut Svg, pts: &[(f64, f64)]| {
        svg.leaf(Tag::new("polygon").points(pts).raw("fill", &c));
    };
    match m {
        Marker::None => {}
        Marker::Circle => svg.leaf(
            Tag::new("circle")
                .num("cx", x)
                .num("cy", y)
                .num("r", size)
                .raw("fill", &c),
        ),
        Marker::OpenCircle => svg.leaf(
            Tag::new("circle")
                .num("cx", x)
                .num("cy", y)
                .num("r", size)
                .raw("fill", "#ffffff")
                .raw("stroke", &c)
                .num("stroke-width", 1.1),
        ),
        Marker::Square => {
            let a = size * 0.9;
            svg.leaf(
                Tag::new("rect")
                    .num("x", x - a)
                    .num("y", y - a)
                    .num("width", 2.0 * a)
                    .num("height", 2.0 * a)
                    .raw("fill", &c),
            );
        }
        Marker::Triangle => {
            let a = size * 1.15;
            poly(
                svg,
                &[
                    (x, y - a),
                    (x + a * 0.87, y + a * 0.5),
                    (x - a * 0.87, y + a * 0.5),
                ],
            );
        }
        Marker::Diamond => {
            let a = size * 1.2;
            poly(svg, &[(x, y - a), (x + a, y), (x, y + a), (x - a, y)]);
        }
        Marker::Cross => {
            let a = size * 0.9;
            let d = format!(
                "M{} {}L{} {}M{} {}L{} {}",
                num(x - a),
                num(y - a),
                num(x + a),
                num(y + a),
                num(x - a),
                num(y + a),
                num(x + a),
                num(y - a)
            );
            svg.leaf(
                Tag::new("path")
                    .raw("d", &d)
                    .raw("stroke", &c)
                    .num("stroke-width", 1.3)
                    .raw("fill", "none"),
            );
        }
    }
}

/// A [`NumLabel`] for a value label with a unit suffix.
pub(crate) fn with_suffix(mut l: NumLabel, suffix: &str) -> NumLabel {
    l.suffix = suffix.to_string();
    l
}
