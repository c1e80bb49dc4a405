//! Horizontal bar chart for Pareto views of contributions (which tolerance drives the
//! variance of a measure): category labels on the left, one bar per entry in the given order
//! from top to bottom, the value written at each bar's end.
//!
//! It exists separately from [`Chart`](super::Chart) because its vertical axis holds
//! categories, not numbers.

use super::axis::{Extent, Scale, ScaleKind};
use super::clip::Rect;
use super::frame::{self, Patterns, TICK_PX};
use super::layers::RefLine;
use super::style::{Colour, Fill};
use super::svg::{Svg, Tag, finalize_ids, text_width};
use super::ticks::{NumLabel, sig_label};
use super::{Axis, PlotError};

/// A horizontal bar chart under construction; [`BarChart::render`] turns it into SVG.
///
/// ```
/// use flapstack::plot::{Axis, BarChart};
/// let svg = BarChart::new("Contributions to pretension variance", 640.0, 300.0)?
///     .value_axis(Axis::linear("Share of variance", "%"))
///     .bar("Track 4 angle", 41.5)
///     .bar("Roller 2 offset", 22.0)
///     .value_suffix(" %")
///     .render();
/// assert!(svg.contains(">Track 4 angle<") && svg.contains(">41.5 %<"));
/// # Ok::<(), flapstack::plot::PlotError>(())
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct BarChart {
    title: String,
    subtitle: String,
    width: f64,
    height: f64,
    axis: Axis,
    bars: Vec<(String, f64)>,
    digits: usize,
    suffix: String,
    fill: Fill,
    ref_lines: Vec<RefLine>,
}

impl BarChart {
    /// An empty bar chart `width_px` by `height_px` with a title (empty: none).
    ///
    /// # Errors
    /// [`PlotError::InvalidSize`] unless both sides are finite and within 100..=20000 px.
    pub fn new(
        title: impl Into<String>,
        width_px: f64,
        height_px: f64,
    ) -> Result<BarChart, PlotError> {
        frame::check_size(width_px, height_px)?;
        Ok(BarChart {
            title: title.into(),
            subtitle: String::new(),
            width: width_px,
            height: height_px,
            axis: Axis::linear("", ""),
            bars: Vec::new(),
            digits: 3,
            suffix: String::new(),
            fill: Fill::grey(0.62),
            ref_lines: Vec::new(),
        })
    }

    /// A smaller second line under the title.
    pub fn subtitle(mut self, text: impl Into<String>) -> BarChart {
        self.subtitle = text.into();
        self
    }

    /// The horizontal value axis (linear or log10, optional range).
    pub fn value_axis(mut self, axis: Axis) -> BarChart {
        self.axis = axis;
        self
    }

    /// Appends one bar; bars are drawn top to bottom in the order added. A non-finite value
    /// keeps its row with the value shown as "n/a".
    pub fn bar(mut self, label: impl Into<String>, value: f64) -> BarChart {
        self.bars.push((label.into(), value));
        self
    }

    /// Appends several bars in order.
    pub fn bars<S: Into<String>>(mut self, bars: impl IntoIterator<Item = (S, f64)>) -> BarChart {
        self.bars
            .extend(bars.into_iter().map(|(l, v)| (l.into(), v)));
        self
    }

    /// Significant digits of the value labels (clamped to 1..=10; default 3).
    pub fn value_digits(mut self, digits: usize) -> BarChart {
        self.digits = digits.clamp(1, 10);
        self
    }

    /// Text written after each value label, for example `" %"` or `" mm"`.
    pub fn value_suffix(mut self, suffix: impl Into<String>) -> BarChart {
        self.suffix = suffix.into();
        self
    }

    /// Bar fill (default mid grey).
    pub fn fill(mut self, fill: Fill) -> BarChart {
        self.fill = fill;
        self
    }

    /// Adds a vertical reference line at value `x` with a label (for example "80 %").
    pub fn vline(mut self, x: f64, label: impl Into<String>) -> BarChart {
        self.ref_lines.push(RefLine::vertical(x, label));
        self
    }

    /// The SVG document: one `<svg>` element with inline presentation attributes only.
    pub fn render(&self) -> String {
        let (w, h) = (self.width, self.height);
        let kind = self.axis.kind();
        let mut ext = Extent::new(kind);
        for &(_, v) in &self.bars {
            ext.add(v);
        }
        let has_data = ext.get().is_some();
        if kind == ScaleKind::Linear && has_data {
            ext.add(0.0);
        }
        for r in &self.ref_lines {
            ext.add(r.value);
        }
        let x_title = self.axis.title();
        let top = frame::title_block(&self.title, &self.subtitle);
        let bottom_margin = frame::axis_x_height(&x_title);
        let n = self.bars.len().max(1);
        let plot_h = (h - top - bottom_margin).max(20.0);
        let row = plot_h / n as f64;
        let font = (0.8 * row).clamp(6.0, TICK_PX);

        let values: Vec<NumLabel> = self
            .bars
            .iter()
            .map(|&(_, v)| frame::with_suffix(sig_label(v, self.digits), &self.suffix))
            .map(|l| {
                if l.text == "n/a" {
                    NumLabel::plain("n/a")
                } else {
                    l
                }
            })
            .collect();
        let max_label = (0.4 * w).max(40.0);
        let labels: Vec<String> = self
            .bars
            .iter()
            .map(|(l, _)| truncate(l, font, max_label))
            .collect();
        let label_w = labels
            .iter()
            .map(|l| text_width(l, font))
            .fold(0.0, f64::max);
        let value_w = values.iter().map(|l| l.width(font)).fold(0.0, f64::max);
        let left = 10.0 + label_w + 8.0;
        let right_margin = (value_w + 10.0).max(16.0);
        let plot_w = (w - left - right_margin).max(20.0);
        let target = ((plot_w / 85.0).round() as usize).clamp(2, 10);
        let xr = self.axis.resolve(ext.get(), target);
        let rect = Rect {
            left,
            top,
            right: left + plot_w,
            bottom: top + plot_h,
        };
        let sx = Scale::new(&xr, rect.left, rect.right);

        let mut patterns = Patterns::new();
        patterns.register(&self.fill);
        let mut svg = Svg::new();
        frame::open_root(&mut svg, w, h, &self.title, "flapstack-bar-chart");
        patterns.write_defs(&mut svg);
        frame::draw_title(&mut svg, w, &self.title, &self.subtitle);
        if self.axis.has_grid() {
            frame::grid_x(&mut svg, &rect, &xr, &sx);
        }

        let base = match kind {
            ScaleKind::Linear => sx.map(0.0),
            ScaleKind::Log10 => Some(rect.left),
        };
        svg.open(
            patterns
                .paint(Tag::new("g").raw("class", "bars"), &self.fill)
                .raw("stroke", &Colour::grey(0.2).hex())
                .num("stroke-width", 0.7),
        );
        let thick = 0.68 * row;
        let mut value_pos = Vec::with_capacity(self.bars.len());
        for (i, &(_, v)) in self.bars.iter().enumerate() {
            let cy = rect.top + (i as f64 + 0.5) * row;
            let (Some(x0), Some(x1)) = (base, sx.map(v)) else {
                value_pos.push(None);
                continue;
            };
            if let Some(c) = rect.clip_rect((x0, cy - thick / 2.0), (x1, cy + thick / 2.0)) {
                svg.leaf(
                    Tag::new("rect")
                        .num("x", c.left)
                        .num("y", c.top)
                        .num("width", c.width())
                        .num("height", c.height()),
                );
            }
            value_pos.push(Some((x0, x1.clamp(rect.left, rect.right))));
        }
        svg.close();

        // Zero line for signed values.
        if let Some(x0) = base.filter(|x| *x > rect.left + 0.5 && *x < rect.right - 0.5) {
            svg.leaf(
                Tag::new("line")
                    .num("x1", x0)
                    .num("y1", rect.top)
                    .num("x2", x0)
                    .num("y2", rect.bottom)
                    .raw("stroke", "#000000")
                    .num("stroke-width", 0.8),
            );
        }

        for r in &self.ref_lines {
            let Some(x) = sx
                .map(r.value)
                .filter(|x| *x >= rect.left - 1e-6 && *x <= rect.right + 1e-6)
            else {
                continue;
            };
            let mut t = Tag::new("line")
                .raw("stroke", &r.colour.hex())
                .num("stroke-width", r.width_px)
                .num("x1", x)
                .num("y1", rect.top)
                .num("x2", x)
                .num("y2", rect.bottom);
            if let Some(d) = r.style.dasharray(r.width_px) {
                t = t.raw("stroke-dasharray", &d);
            }
            svg.open(Tag::new("g").raw("class", "refline"));
            svg.leaf(t);
            if !r.label.is_empty() {
                frame::backdrop_label(
                    &mut svg,
                    x + 3.0,
                    rect.top - 3.0,
                    "start",
                    &r.label,
                    TICK_PX,
                    r.colour,
                );
            }
            svg.close();
        }

        // Category and value labels.
        svg.open(
            Tag::new("g")
                .raw("class", "bar-labels")
                .num("font-size", font),
        );
        for (i, label) in labels.iter().enumerate() {
            let y = rect.top + (i as f64 + 0.5) * row + 0.35 * font;
            svg.text(
                Tag::new("text")
                    .num("x", rect.left - 6.0)
                    .num("y", y)
                    .raw("text-anchor", "end"),
                label,
            );
            let vw = values[i].width(font);
            let (x, anchor) = match value_pos[i] {
                Some((x0, x1)) if x1 >= x0 => (x1 + 4.0, "start"),
                Some((_, x1)) if x1 - 4.0 - vw >= rect.left => (x1 - 4.0, "end"),
                // Negative bar reaching the left edge: write the value inside the bar.
                Some((_, x1)) => (x1 + 4.0, "start"),
                None => (base.unwrap_or(rect.left) + 4.0, "start"),
            };
            svg.label(
                Tag::new("text")
                    .num("x", x)
                    .num("y", y)
                    .raw("text-anchor", anchor)
                    .raw("class", "value"),
                &values[i],
                font,
            );
        }
        svg.close();

        frame::frame(&mut svg, &rect);
        frame::axis_x(&mut svg, &rect, &xr, &sx, &x_title);
        if !has_data {
            frame::no_data(&mut svg, &rect);
        }
        finalize_ids(svg.finish())
    }
}

/// `s` shortened with an ellipsis to fit `max_px` at `font_px`.
pub(crate) fn truncate(s: &str, font_px: f64, max_px: f64) -> String {
    if text_width(s, font_px) <= max_px {
        return s.to_string();
    }
    let mut out = String::new();
    for c in s.chars() {
        out.push(c);
        if text_width(&out, font_px) + text_width("…", font_px) > max_px {
            out.pop();
            break;
        }
    }
    out.push('…');
    out
}
