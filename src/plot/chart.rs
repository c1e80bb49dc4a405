//! The x-y chart: a builder collecting axes and layers, and the renderer that lays them out
//! and writes one self-contained SVG element.
//!
//! It exists so that every chart of the design-review report (force curves with bands,
//! feasible/jam regions, histograms with fitted pdfs and spec limits, probability heatmaps) is
//! produced by one pure function with the same look. Layers are drawn in a fixed order
//! (heatmaps, regions, histograms, bands, scatter, lines, region labels, reference lines,
//! annotations) whatever the order they were added in; the legend keeps the order of addition.

use super::axis::{Extent, Resolved, Scale};
use super::bar::truncate;
use super::clip::{Pt, Rect, centroid, clip_polygon, polyline_runs};
use super::frame::{self, Patterns, TICK_PX};
use super::layers::{
    Annotation, Band, Heatmap, Histogram, Orientation, RefLine, Region, Scatter, Series,
};
use super::legend::{self, Entry, Swatch};
use super::style::{Colour, Fill, Hatch, LineStyle, palette};
use super::svg::{Svg, Tag, finalize_ids, text_width};
use super::{Axis, PlotError};

/// Where the legend box goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LegendPosition {
    /// Inside the plot, top right corner (default).
    TopRight,
    /// Inside the plot, top left corner.
    TopLeft,
    /// Inside the plot, bottom right corner.
    BottomRight,
    /// Inside the plot, bottom left corner.
    BottomLeft,
    /// Outside the plot, right of it (and of a colour bar).
    OutsideRight,
    /// No legend.
    Hidden,
}

/// Kind and index of a layer, to keep legend entries in the order layers were added.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum LayerRef {
    Line(usize),
    Scatter(usize),
    Band(usize),
    Region(usize),
    Histogram(usize),
}

/// An x-y chart under construction; [`Chart::render`] turns it into SVG.
///
/// ```
/// use flapstack::plot::{Axis, Band, Chart, LineStyle, Series};
/// let xs = [0.0, 1.0, 2.0, 3.0];
/// let svg = Chart::new("Max actuator force vs misalignment", 720.0, 420.0)?
///     .x_axis(Axis::linear("Track misalignment", "deg"))
///     .y_axis(Axis::linear("Max actuator force", "kN"))
///     .line(Series::new("median", &xs, &[0.0, 0.04, 0.16, 0.36])?)
///     .band(Band::new("5-95 % band", &xs, &[0.0, 0.03, 0.12, 0.3], &[0.0, 0.05, 0.2, 0.42])?)
///     .line(Series::new("3 kN limit", &[0.0, 3.0], &[3.0, 3.0])?.style(LineStyle::Dashed))
///     .render();
/// assert!(svg.starts_with("<svg xmlns=\"http://www.w3.org/2000/svg\""));
/// assert!(svg.contains("Max actuator force [kN]"));
/// # Ok::<(), flapstack::plot::PlotError>(())
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Chart {
    title: String,
    subtitle: String,
    width: f64,
    height: f64,
    x: Axis,
    y: Axis,
    lines: Vec<Series>,
    scatters: Vec<Scatter>,
    bands: Vec<Band>,
    regions: Vec<Region>,
    histograms: Vec<Histogram>,
    heatmaps: Vec<Heatmap>,
    ref_lines: Vec<RefLine>,
    annotations: Vec<Annotation>,
    order: Vec<LayerRef>,
    legend: LegendPosition,
}

impl Chart {
    /// An empty chart `width_px` by `height_px` with a title (empty: none) and untitled
    /// linear axes.
    ///
    /// # Errors
    /// [`PlotError::InvalidSize`] unless both sides are finite and within 100..=20000 px.
    pub fn new(
        title: impl Into<String>,
        width_px: f64,
        height_px: f64,
    ) -> Result<Chart, PlotError> {
        frame::check_size(width_px, height_px)?;
        Ok(Chart {
            title: title.into(),
            subtitle: String::new(),
            width: width_px,
            height: height_px,
            x: Axis::linear("", ""),
            y: Axis::linear("", ""),
            lines: Vec::new(),
            scatters: Vec::new(),
            bands: Vec::new(),
            regions: Vec::new(),
            histograms: Vec::new(),
            heatmaps: Vec::new(),
            ref_lines: Vec::new(),
            annotations: Vec::new(),
            order: Vec::new(),
            legend: LegendPosition::TopRight,
        })
    }

    /// A smaller second line under the title (for example seed and sample count).
    pub fn subtitle(mut self, text: impl Into<String>) -> Chart {
        self.subtitle = text.into();
        self
    }

    /// The horizontal axis.
    pub fn x_axis(mut self, axis: Axis) -> Chart {
        self.x = axis;
        self
    }

    /// The vertical axis.
    pub fn y_axis(mut self, axis: Axis) -> Chart {
        self.y = axis;
        self
    }

    /// Adds a line series.
    pub fn line(mut self, s: Series) -> Chart {
        self.order.push(LayerRef::Line(self.lines.len()));
        self.lines.push(s);
        self
    }

    /// Adds scatter points.
    pub fn scatter(mut self, s: Scatter) -> Chart {
        self.order.push(LayerRef::Scatter(self.scatters.len()));
        self.scatters.push(s);
        self
    }

    /// Adds a filled band between two curves.
    pub fn band(mut self, b: Band) -> Chart {
        self.order.push(LayerRef::Band(self.bands.len()));
        self.bands.push(b);
        self
    }

    /// Adds a labelled filled region.
    pub fn region(mut self, r: Region) -> Chart {
        self.order.push(LayerRef::Region(self.regions.len()));
        self.regions.push(r);
        self
    }

    /// Adds histogram bars.
    pub fn histogram(mut self, h: Histogram) -> Chart {
        self.order.push(LayerRef::Histogram(self.histograms.len()));
        self.histograms.push(h);
        self
    }

    /// Adds a heatmap; the colour bar shows the first heatmap that has data.
    pub fn heatmap(mut self, h: Heatmap) -> Chart {
        self.heatmaps.push(h);
        self
    }

    /// Adds a reference line.
    pub fn ref_line(mut self, r: RefLine) -> Chart {
        self.ref_lines.push(r);
        self
    }

    /// Adds a dashed vertical reference line at `x` with a label (LSL, USL, ...).
    pub fn vline(self, x: f64, label: impl Into<String>) -> Chart {
        self.ref_line(RefLine::vertical(x, label))
    }

    /// Adds a dashed horizontal reference line at `y` with a label (force limit, ...).
    pub fn hline(self, y: f64, label: impl Into<String>) -> Chart {
        self.ref_line(RefLine::horizontal(y, label))
    }

    /// Adds a text annotation.
    pub fn annotate(mut self, a: Annotation) -> Chart {
        self.annotations.push(a);
        self
    }

    /// Adds plain text at data point `(x, y)`.
    pub fn text(self, x: f64, y: f64, text: impl Into<String>) -> Chart {
        self.annotate(Annotation::new(x, y, text))
    }

    /// Where to put the legend (default inside, top right).
    pub fn legend(mut self, pos: LegendPosition) -> Chart {
        self.legend = pos;
        self
    }

    /// Resolved colour, dash pattern of line `i`.
    fn line_style(&self, i: usize) -> (Colour, LineStyle) {
        let s = &self.lines[i];
        (
            s.colour.unwrap_or_else(|| palette(i)),
            s.style
                .unwrap_or(LineStyle::CYCLE[i % LineStyle::CYCLE.len()]),
        )
    }

    /// Resolved fill of region `i`.
    fn region_fill(&self, i: usize) -> Fill {
        self.regions[i]
            .fill
            .unwrap_or_else(|| Fill::hatch(Hatch::CYCLE[i % Hatch::CYCLE.len()]))
    }

    /// Legend rows in the order layers were added (unlabelled layers have none).
    fn legend_entries(&self) -> Vec<Entry> {
        let mut out = Vec::new();
        for r in &self.order {
            let (label, swatch) = match *r {
                LayerRef::Line(i) => {
                    let (colour, style) = self.line_style(i);
                    let s = &self.lines[i];
                    (
                        &s.label,
                        Swatch::Line {
                            colour,
                            style,
                            width_px: s.width_px,
                            marker: s.marker,
                            joined: s.joined,
                        },
                    )
                }
                LayerRef::Scatter(i) => (
                    &self.scatters[i].label,
                    Swatch::Dot {
                        colour: self.scatters[i].colour.unwrap_or_else(|| palette(i)),
                    },
                ),
                LayerRef::Band(i) => {
                    let b = &self.bands[i];
                    (
                        &b.label,
                        Swatch::Area {
                            fill: Fill::solid(b.colour.unwrap_or_else(|| palette(i)), b.opacity),
                            outline: None,
                        },
                    )
                }
                LayerRef::Region(i) => (
                    &self.regions[i].label,
                    Swatch::Area {
                        fill: self.region_fill(i),
                        outline: self.regions[i].outline.then_some(Colour::grey(0.25)),
                    },
                ),
                LayerRef::Histogram(i) => (
                    &self.histograms[i].label,
                    Swatch::Area {
                        fill: self.histograms[i].fill,
                        outline: Some(Colour::grey(0.25)),
                    },
                ),
            };
            let listed = match *r {
                LayerRef::Region(i) => self.regions[i].in_legend,
                _ => true,
            };
            if listed && !label.is_empty() {
                out.push(Entry {
                    label: label.clone(),
                    swatch,
                });
            }
        }
        out
    }

    /// Data extents on both axes; the flag says whether any data layer has a showable point.
    fn extents(&self) -> (Extent, Extent, bool) {
        let mut xe = Extent::new(self.x.kind());
        let mut ye = Extent::new(self.y.kind());
        let mut any = false;
        let mut add = |xe: &mut Extent, ye: &mut Extent, x: f64, y: f64| {
            if xe.accepts(x) && ye.accepts(y) {
                xe.add(x);
                ye.add(y);
                any = true;
            }
        };
        for s in &self.lines {
            for &(x, y) in &s.points {
                add(&mut xe, &mut ye, x, y);
            }
        }
        for s in &self.scatters {
            for &(x, y) in &s.points {
                add(&mut xe, &mut ye, x, y);
            }
        }
        for b in &self.bands {
            for i in 0..b.xs.len() {
                if ye.accepts(b.lo[i]) && ye.accepts(b.hi[i]) {
                    add(&mut xe, &mut ye, b.xs[i], b.lo[i]);
                    add(&mut xe, &mut ye, b.xs[i], b.hi[i]);
                }
            }
        }
        for r in &self.regions {
            for &(x, y) in &r.points {
                add(&mut xe, &mut ye, x, y);
            }
        }
        let linear_y = ye.accepts(0.0);
        for h in &self.histograms {
            for (i, &v) in h.heights.iter().enumerate() {
                if ye.accepts(v) && xe.accepts(h.edges[i]) && xe.accepts(h.edges[i + 1]) {
                    add(&mut xe, &mut ye, h.edges[i], v);
                    add(&mut xe, &mut ye, h.edges[i + 1], v);
                    if linear_y {
                        ye.add(0.0);
                    }
                }
            }
        }
        for h in &self.heatmaps {
            let nx = h.nx();
            for (k, &v) in h.values.iter().enumerate() {
                if h.shows(v) {
                    let (i, j) = (k % nx, k / nx);
                    add(&mut xe, &mut ye, h.x_edges[i], h.y_edges[j]);
                    add(&mut xe, &mut ye, h.x_edges[i + 1], h.y_edges[j + 1]);
                }
            }
        }
        for r in &self.ref_lines {
            match r.orientation {
                Orientation::Vertical => xe.add(r.value),
                Orientation::Horizontal => ye.add(r.value),
            }
        }
        (xe, ye, any)
    }

    /// The SVG document: one `<svg>` element with inline presentation attributes only.
    /// Non-finite data is skipped; a chart without data shows its axes and a "no data" note.
    pub fn render(&self) -> String {
        self.render_aligned(0.0, 0.0).0
    }

    /// [`Chart::render`] with at least `min_left` px left of the plot and `min_right` px right
    /// of it (so stacked panels share their plot's left and right edges); returns the SVG and
    /// the two margins used.
    fn render_aligned(&self, min_left: f64, min_right: f64) -> (String, f64, f64) {
        let (xe, ye, has_data) = self.extents();
        let (w, h) = (self.width, self.height);
        let x_title = self.x.title();
        let y_title = self.y.title();

        // Vertical layout and y ticks.
        let top = frame::title_block(&self.title, &self.subtitle);
        let bottom_margin = frame::axis_x_height(&x_title);
        let plot_h = (h - top - bottom_margin).max(20.0);
        let yr = self
            .y
            .resolve(ye.get(), ((plot_h / 45.0).round() as usize).clamp(2, 10));
        let left = frame::axis_y_width(&yr, &y_title).max(min_left);

        // Colour bar of the first heatmap with data.
        let heat = self.heatmaps.iter().find(|m| m.value_extent().is_some());
        let cb_target = ((plot_h / 40.0).round() as usize).clamp(2, 10);
        let colour_res: Option<(&Heatmap, Resolved, String)> = heat.map(|m| {
            (
                m,
                m.colour_axis.resolve(m.value_extent(), cb_target),
                m.colour_axis.title(),
            )
        });
        let cb_width = colour_res
            .as_ref()
            .map_or(0.0, |(_, r, t)| frame::colour_bar_width(r, t));

        // Legend.
        let entries = if self.legend == LegendPosition::Hidden {
            Vec::new()
        } else {
            self.legend_entries()
        };
        let (lw, lh) = legend::size(&entries);
        let outside = self.legend == LegendPosition::OutsideRight && !entries.is_empty();

        // Horizontal layout and x ticks: fewer ticks while labels would collide.
        let right_fixed = cb_width + if outside { lw + 14.0 } else { 0.0 };
        let mut target = (((w - left - right_fixed - 16.0) / 85.0).round() as usize).clamp(2, 10);
        let (xr, right_margin) = loop {
            let xr = self.x.resolve(xe.get(), target);
            let last_half = xr
                .ticks
                .last()
                .map_or(0.0, |t| t.label.width(TICK_PX) / 2.0);
            let right_margin = (right_fixed + (last_half + 10.0).max(16.0)).max(min_right);
            let plot_w = (w - left - right_margin).max(20.0);
            let s = Scale::new(&xr, 0.0, plot_w);
            let crowded = xr.ticks.windows(2).any(|p| {
                let gap = match (s.map(p[0].value), s.map(p[1].value)) {
                    (Some(a), Some(b)) => (b - a).abs(),
                    _ => f64::INFINITY,
                };
                gap < 0.5 * (p[0].label.width(TICK_PX) + p[1].label.width(TICK_PX)) + 8.0
            });
            if !crowded || target <= 2 {
                break (xr, right_margin);
            }
            target -= 1;
        };

        let rect = Rect {
            left,
            top,
            right: (w - right_margin).max(left + 20.0),
            bottom: (h - bottom_margin).max(top + 20.0),
        };
        let sx = Scale::new(&xr, rect.left, rect.right);
        let sy = Scale::new(&yr, rect.bottom, rect.top);
        let map = |x: f64, y: f64| Some((sx.map(x)?, sy.map(y)?));

        // Legend box (x, y, w, h); reference-line labels keep clear of it.
        let legend_box = (!entries.is_empty()).then(|| {
            let inset = 8.0;
            let (lx, ly) = match self.legend {
                LegendPosition::TopLeft => (rect.left + inset, rect.top + inset),
                LegendPosition::BottomRight => (rect.right - inset - lw, rect.bottom - inset - lh),
                LegendPosition::BottomLeft => (rect.left + inset, rect.bottom - inset - lh),
                LegendPosition::OutsideRight => (rect.right + cb_width + 14.0, rect.top),
                LegendPosition::TopRight | LegendPosition::Hidden => {
                    (rect.right - inset - lw, rect.top + inset)
                }
            };
            (lx, ly, lw, lh)
        });

        // Hatch patterns used anywhere (regions, histogram bars, legend swatches).
        let mut patterns = Patterns::new();
        for i in 0..self.regions.len() {
            patterns.register(&self.region_fill(i));
        }
        for hg in &self.histograms {
            patterns.register(&hg.fill);
        }

        let mut svg = Svg::new();
        frame::open_root(&mut svg, w, h, &self.title, "flapstack-chart");
        patterns.write_defs(&mut svg);
        frame::draw_title(&mut svg, w, &self.title, &self.subtitle);
        if self.x.has_grid() {
            frame::grid_x(&mut svg, &rect, &xr, &sx);
        }
        if self.y.has_grid() {
            frame::grid_y(&mut svg, &rect, &yr, &sy);
        }

        // Heatmaps.
        for m in &self.heatmaps {
            let cres = match &colour_res {
                Some((first, r, _)) if std::ptr::eq(*first, m) => r.clone(),
                _ => m.colour_axis.resolve(m.value_extent(), cb_target),
            };
            let cs = Scale::new(&cres, 0.0, 1.0);
            let nx = m.nx();
            svg.open(
                Tag::new("g")
                    .raw("class", "heatmap")
                    .num("stroke-width", 0.5),
            );
            for (k, &v) in m.values.iter().enumerate() {
                if !m.shows(v) {
                    continue;
                }
                let (i, j) = (k % nx, k / nx);
                let (Some(a), Some(b)) = (
                    map(m.x_edges[i], m.y_edges[j]),
                    map(m.x_edges[i + 1], m.y_edges[j + 1]),
                ) else {
                    continue;
                };
                let Some(c) = rect.clip_rect(a, b) else {
                    continue;
                };
                let colour = m.ramp.at(cs.fraction(v).unwrap_or(0.0)).hex();
                svg.leaf(
                    Tag::new("rect")
                        .num("x", c.left)
                        .num("y", c.top)
                        .num("width", c.width())
                        .num("height", c.height())
                        .raw("fill", &colour)
                        .raw("stroke", &colour),
                );
            }
            svg.close();
        }

        // Regions (labels later, above the data).
        let mut region_labels = Vec::new();
        for (i, r) in self.regions.iter().enumerate() {
            let poly: Vec<_> = r.points.iter().filter_map(|&(x, y)| map(x, y)).collect();
            let clipped = clip_polygon(&poly, &rect);
            if clipped.len() < 3 {
                continue;
            }
            let fill = self.region_fill(i);
            svg.open(Tag::new("g").raw("class", "region"));
            let mut t = patterns.paint(Tag::new("polygon").points(&clipped), &fill);
            if r.outline {
                t = t
                    .raw("stroke", &Colour::grey(0.25).hex())
                    .num("stroke-width", 0.9);
            }
            svg.leaf(t);
            svg.close();
            if r.label_inside && !r.label.is_empty() {
                let at = match r.label_at {
                    Some((x, y)) => map(x, y),
                    None => centroid(&clipped),
                };
                if let Some(p) = at.filter(|p| rect.contains(*p)) {
                    region_labels.push((p, r.label.clone()));
                }
            }
        }

        // Histograms.
        for hg in &self.histograms {
            svg.open(
                patterns
                    .paint(Tag::new("g").raw("class", "histogram"), &hg.fill)
                    .raw("stroke", &Colour::grey(0.25).hex())
                    .num("stroke-width", 0.7),
            );
            let base = if yr.kind == super::axis::ScaleKind::Linear {
                sy.map(0.0)
            } else {
                Some(rect.bottom)
            };
            for (i, &v) in hg.heights.iter().enumerate() {
                let (Some(x0), Some(x1), Some(y1), Some(y0)) = (
                    sx.map(hg.edges[i]),
                    sx.map(hg.edges[i + 1]),
                    sy.map(v),
                    base,
                ) else {
                    continue;
                };
                if let Some(c) = rect.clip_rect((x0, y0), (x1, y1)) {
                    svg.leaf(
                        Tag::new("rect")
                            .num("x", c.left)
                            .num("y", c.top)
                            .num("width", c.width())
                            .num("height", c.height()),
                    );
                }
            }
            svg.close();
        }

        // Bands: one polygon per run of finite samples.
        for (bi, b) in self.bands.iter().enumerate() {
            let colour = b.colour.unwrap_or_else(|| palette(bi));
            svg.open(
                Tag::new("g")
                    .raw("class", "band")
                    .raw("fill", &colour.hex())
                    .num("fill-opacity", b.opacity)
                    .raw("stroke", "none"),
            );
            let mut run: Vec<(Pt, Pt)> = Vec::new();
            let emit = |run: &mut Vec<(Pt, Pt)>, svg: &mut Svg| {
                if run.len() >= 2 {
                    let mut poly: Vec<_> = run.iter().map(|p| p.0).collect();
                    poly.extend(run.iter().rev().map(|p| p.1));
                    let c = clip_polygon(&poly, &rect);
                    if c.len() >= 3 {
                        svg.leaf(Tag::new("polygon").points(&c));
                    }
                }
                run.clear();
            };
            for i in 0..b.xs.len() {
                match (map(b.xs[i], b.lo[i]), map(b.xs[i], b.hi[i])) {
                    (Some(lo), Some(hi)) => run.push((lo, hi)),
                    _ => emit(&mut run, &mut svg),
                }
            }
            emit(&mut run, &mut svg);
            svg.close();
        }

        // Scatter.
        for (si, s) in self.scatters.iter().enumerate() {
            let colour = s.colour.unwrap_or_else(|| palette(si));
            svg.open(
                Tag::new("g")
                    .raw("class", "scatter")
                    .raw("fill", &colour.hex())
                    .num("fill-opacity", s.opacity),
            );
            for &(x, y) in &s.points {
                if let Some(p) = map(x, y).filter(|p| rect.contains(*p)) {
                    svg.leaf(
                        Tag::new("circle")
                            .num("cx", p.0)
                            .num("cy", p.1)
                            .num("r", s.radius_px),
                    );
                }
            }
            svg.close();
        }

        // Lines with optional markers.
        for (i, s) in self.lines.iter().enumerate() {
            let (colour, style) = self.line_style(i);
            let mut g = Tag::new("g")
                .raw("class", "line")
                .raw("fill", "none")
                .raw("stroke", &colour.hex())
                .num("stroke-width", s.width_px)
                .raw("stroke-linejoin", "round");
            if let Some(d) = style.dasharray(s.width_px) {
                g = g.raw("stroke-dasharray", &d);
            }
            svg.open(g);
            let pts: Vec<_> = s.points.iter().map(|&(x, y)| map(x, y)).collect();
            if s.joined {
                for run in polyline_runs(&pts, &rect) {
                    svg.leaf(Tag::new("polyline").points(&run));
                }
            }
            svg.close();
            if s.marker != super::style::Marker::None {
                svg.open(Tag::new("g").raw("class", "markers"));
                for p in pts.iter().flatten().filter(|p| rect.contains(**p)) {
                    frame::marker(&mut svg, s.marker, p.0, p.1, 2.2 + 0.6 * s.width_px, colour);
                }
                svg.close();
            }
        }

        // Region labels.
        for (p, label) in &region_labels {
            frame::backdrop_label(
                &mut svg,
                p.0,
                p.1 + 0.35 * 12.0,
                "middle",
                label,
                12.0,
                Colour::BLACK,
            );
        }

        // Reference lines; vertical labels are stacked when they would overlap.
        let mut obstacles: Vec<(f64, f64, f64, f64)> = legend_box
            .iter()
            .map(|&(x, y, w, h)| (x, y, x + w, y + h))
            .collect();
        for r in &self.ref_lines {
            let mut t = Tag::new("line")
                .raw("stroke", &r.colour.hex())
                .num("stroke-width", r.width_px);
            if let Some(d) = r.style.dasharray(r.width_px) {
                t = t.raw("stroke-dasharray", &d);
            }
            // A label longer than the plot is wide is cut to fit, with an ellipsis.
            let label = truncate(&r.label, TICK_PX, rect.right - rect.left - 8.0);
            let lw = text_width(&label, TICK_PX);
            match r.orientation {
                Orientation::Vertical => {
                    let Some(x) = sx
                        .map(r.value)
                        .filter(|x| *x >= rect.left - 1e-6 && *x <= rect.right + 1e-6)
                    else {
                        continue;
                    };
                    svg.open(Tag::new("g").raw("class", "refline"));
                    svg.leaf(
                        t.num("x1", x)
                            .num("y1", rect.top)
                            .num("x2", x)
                            .num("y2", rect.bottom),
                    );
                    if !label.is_empty() {
                        // Right of the line, else left of it, else as far right as stays
                        // inside the plot.
                        let (lx, anchor, x0) = if x + 4.0 + lw <= rect.right - 2.0 {
                            (x + 4.0, "start", x + 4.0)
                        } else if x - 4.0 - lw >= rect.left + 2.0 {
                            (x - 4.0, "end", x - 4.0 - lw)
                        } else {
                            let x0 = (rect.right - 2.0 - lw).max(rect.left + 2.0);
                            (x0, "start", x0)
                        };
                        // Lowest free row: clear of earlier labels and of the legend box.
                        let mut row = 0.0;
                        let boxed = |row: f64| {
                            let y = rect.top + 13.0 + 14.0 * row;
                            (x0 - 2.0, y - TICK_PX, x0 + lw + 2.0, y + 3.0)
                        };
                        while row < 40.0 && obstacles.iter().any(|o| overlaps(*o, boxed(row))) {
                            row += 1.0;
                        }
                        obstacles.push(boxed(row));
                        frame::backdrop_label(
                            &mut svg,
                            lx,
                            rect.top + 13.0 + 14.0 * row,
                            anchor,
                            &label,
                            TICK_PX,
                            r.colour,
                        );
                    }
                    svg.close();
                }
                Orientation::Horizontal => {
                    let Some(y) = sy
                        .map(r.value)
                        .filter(|y| *y >= rect.top - 1e-6 && *y <= rect.bottom + 1e-6)
                    else {
                        continue;
                    };
                    svg.open(Tag::new("g").raw("class", "refline"));
                    svg.leaf(
                        t.num("x1", rect.left)
                            .num("y1", y)
                            .num("x2", rect.right)
                            .num("y2", y),
                    );
                    if !label.is_empty() {
                        // Above the line at the right end; below it when at the top edge; at
                        // the left end when the legend is in the way.
                        let ly = if y - 4.0 - TICK_PX >= rect.top {
                            y - 4.0
                        } else {
                            y + 13.0
                        };
                        let right = (
                            rect.right - 6.0 - lw,
                            ly - TICK_PX,
                            rect.right - 2.0,
                            ly + 3.0,
                        );
                        let (lx, anchor, b) = if obstacles.iter().any(|o| overlaps(*o, right)) {
                            (
                                rect.left + 4.0,
                                "start",
                                (
                                    rect.left + 2.0,
                                    ly - TICK_PX,
                                    rect.left + 6.0 + lw,
                                    ly + 3.0,
                                ),
                            )
                        } else {
                            (rect.right - 4.0, "end", right)
                        };
                        obstacles.push(b);
                        frame::backdrop_label(&mut svg, lx, ly, anchor, &label, TICK_PX, r.colour);
                    }
                    svg.close();
                }
            }
        }

        // Annotations.
        for a in &self.annotations {
            let Some(p) = map(a.x, a.y).filter(|p| rect.contains(*p)) else {
                continue;
            };
            svg.open(Tag::new("g").raw("class", "annotation"));
            if a.dot {
                svg.leaf(
                    Tag::new("circle")
                        .num("cx", p.0)
                        .num("cy", p.1)
                        .num("r", 2.5)
                        .raw("fill", &a.colour.hex()),
                );
            }
            let (x, y) = (p.0 + a.offset_px.0, p.1 + a.offset_px.1 + 0.35 * TICK_PX);
            if a.backdrop {
                frame::backdrop_label(&mut svg, x, y, a.anchor.svg(), &a.text, TICK_PX, a.colour);
            } else {
                svg.text(
                    Tag::new("text")
                        .num("x", x)
                        .num("y", y)
                        .raw("text-anchor", a.anchor.svg())
                        .raw("fill", &a.colour.hex()),
                    &a.text,
                );
            }
            svg.close();
        }

        frame::frame(&mut svg, &rect);
        frame::axis_x(&mut svg, &rect, &xr, &sx, &x_title);
        frame::axis_y(&mut svg, &rect, &yr, &sy, &y_title, 8.0);

        if let Some((m, cres, title)) = &colour_res {
            frame::colour_bar(&mut svg, &rect, cres, m.ramp, title);
        }

        if let Some((lx, ly, _, _)) = legend_box {
            legend::draw(&mut svg, lx, ly, &entries, &patterns);
        }

        if !has_data {
            frame::no_data(&mut svg, &rect);
        }
        (finalize_ids(svg.finish()), left, right_margin)
    }
}

/// Charts drawn one above the other in one SVG document: the panels of one figure (for
/// example two quantities against the same x), each at its own height, their plots sharing
/// the left and right edges (the widest margins of any panel); the document is as wide as the
/// widest panel and titled like the first. Each panel keeps its own element ids, so hatches
/// of one never paint another.
///
/// ```
/// use flapstack::plot::{Axis, Chart, Series, stack};
/// let top = Chart::new("P(jam)", 600.0, 300.0)?
///     .y_axis(Axis::linear("P(jam)", ""))
///     .line(Series::new("", &[0.0, 1.0], &[0.1, 0.01])?);
/// let bottom = Chart::new("", 600.0, 200.0)?
///     .y_axis(Axis::linear("Pretension", "mm"))
///     .line(Series::new("", &[0.0, 1.0], &[0.3, -0.2])?);
/// let svg = stack(&[top, bottom]);
/// assert!(svg.contains("height=\"500\"") && svg.contains("translate(0 300)"));
/// # Ok::<(), flapstack::plot::PlotError>(())
/// ```
pub fn stack(charts: &[Chart]) -> String {
    let w = charts.iter().map(|c| c.width).fold(100.0, f64::max);
    let h = charts.iter().map(|c| c.height).sum::<f64>().max(100.0);
    let title = charts.first().map_or("", |c| c.title.as_str());
    let mut svg = Svg::new();
    frame::open_root(&mut svg, w, h, title, "flapstack-chart");
    let (left, right) = charts
        .iter()
        .map(|c| {
            // Margins in the document: a narrower panel leaves its width's difference free on
            // the right.
            let (_, l, r) = c.render_aligned(0.0, 0.0);
            (l, r + (w - c.width))
        })
        .fold((0.0f64, 0.0f64), |(a, b), (l, r)| (a.max(l), b.max(r)));
    let mut y = 0.0;
    for c in charts {
        svg.open(
            Tag::new("g")
                .raw("class", "panel")
                .raw("transform", &format!("translate(0 {})", super::svg::num(y))),
        );
        let (panel, _, _) = c.render_aligned(left, right - (w - c.width));
        // The namespace is the document's; a nested <svg> inherits it.
        let ns = "<svg xmlns=\"http://www.w3.org/2000/svg\"";
        match panel.strip_prefix(ns) {
            Some(rest) => {
                svg.markup("<svg");
                svg.markup(rest);
            }
            None => svg.markup(&panel),
        }
        svg.close();
        y += c.height;
    }
    svg.finish()
}

/// Whether two boxes `(x0, y0, x1, y1)` intersect.
fn overlaps(a: (f64, f64, f64, f64), b: (f64, f64, f64, f64)) -> bool {
    a.0 < b.2 && b.0 < a.2 && a.1 < b.3 && b.1 < a.3
}
