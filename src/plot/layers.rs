//! The things drawn inside a [`Chart`](super::Chart): line series, scatter points, bands,
//! labelled regions, histograms, heatmaps, reference lines and text annotations.
//!
//! It exists to hold validated plot data: constructors check lengths and bin edges and return
//! [`PlotError`] naming the layer and field; non-finite values are accepted and simply not drawn.

use super::PlotError;
use super::axis::ScaleKind;
use super::style::{Colour, ColourRamp, Fill, LineStyle, Marker};
use super::{Axis, style::clamp_unit};

/// Checks that `got` equals `expected` for field `field` of layer `what`.
fn check_len(
    what: &str,
    label: &str,
    field: &'static str,
    got: usize,
    expected: usize,
    reason: &'static str,
) -> Result<(), PlotError> {
    if got == expected {
        Ok(())
    } else {
        Err(PlotError::LengthMismatch {
            layer: layer_name(what, label),
            field,
            got,
            expected,
            reason,
        })
    }
}

/// `kind 'label'` or just `kind` for error messages.
fn layer_name(what: &str, label: &str) -> String {
    if label.is_empty() {
        what.to_string()
    } else {
        format!("{what} '{label}'")
    }
}

/// Checks bin edges: finite, strictly increasing, and at least two (or none at all).
fn check_edges(what: &str, label: &str, field: &'static str, e: &[f64]) -> Result<(), PlotError> {
    let bad = |index: usize, problem: String| PlotError::BadEdges {
        layer: layer_name(what, label),
        field,
        index,
        problem,
    };
    if e.len() == 1 {
        return Err(bad(
            0,
            "a single edge bounds no bin; give at least 2 edges".into(),
        ));
    }
    for (i, &v) in e.iter().enumerate() {
        if !v.is_finite() {
            return Err(bad(i, format!("edge is {v}; edges must be finite")));
        }
        if i > 0 && v <= e[i - 1] {
            return Err(bad(
                i,
                format!(
                    "edge {v} does not exceed the previous edge {}; edges must be strictly increasing",
                    e[i - 1]
                ),
            ));
        }
    }
    Ok(())
}

/// A line through data points, drawn in the given order; a non-finite point breaks the line.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    pub(crate) label: String,
    pub(crate) points: Vec<(f64, f64)>,
    pub(crate) colour: Option<Colour>,
    pub(crate) style: Option<LineStyle>,
    pub(crate) width_px: f64,
    pub(crate) marker: Marker,
    pub(crate) joined: bool,
}

impl Series {
    /// A line through `(xs[i], ys[i])`, labelled `label` in the legend (empty: no entry).
    ///
    /// # Errors
    /// [`PlotError::LengthMismatch`] if `xs` and `ys` differ in length.
    pub fn new(label: impl Into<String>, xs: &[f64], ys: &[f64]) -> Result<Series, PlotError> {
        let label = label.into();
        check_len("series", &label, "ys", ys.len(), xs.len(), "one y per x")?;
        Ok(Series::from_points(
            label,
            xs.iter().copied().zip(ys.iter().copied()),
        ))
    }

    /// A line through the given `(x, y)` points.
    pub fn from_points(
        label: impl Into<String>,
        pts: impl IntoIterator<Item = (f64, f64)>,
    ) -> Series {
        Series {
            label: label.into(),
            points: pts.into_iter().collect(),
            colour: None,
            style: None,
            width_px: 1.6,
            marker: Marker::None,
            joined: true,
        }
    }

    /// Draw the points as markers only, with no line between them (values of separate
    /// categories, which have nothing in between); the legend shows the marker alone. Without
    /// a marker of its own the series takes [`Marker::Circle`].
    pub fn points_only(mut self) -> Series {
        self.joined = false;
        if self.marker == Marker::None {
            self.marker = Marker::Circle;
        }
        self
    }

    /// Dash pattern (default: solid, dashed, dotted, ... in the order series are added).
    pub fn style(mut self, style: LineStyle) -> Series {
        self.style = Some(style);
        self
    }

    /// Line colour (default: the next palette colour, starting with black).
    pub fn colour(mut self, colour: Colour) -> Series {
        self.colour = Some(colour);
        self
    }

    /// Stroke width in px (clamped to 0.2..=10; default 1.6).
    pub fn width(mut self, px: f64) -> Series {
        self.width_px = if px.is_nan() {
            1.6
        } else {
            px.clamp(0.2, 10.0)
        };
        self
    }

    /// Marker drawn at every point (default none).
    pub fn marker(mut self, marker: Marker) -> Series {
        self.marker = marker;
        self
    }
}

/// Small semi-transparent dots; the caller thins very large samples (a few thousand points
/// are fine).
#[derive(Clone, Debug, PartialEq)]
pub struct Scatter {
    pub(crate) label: String,
    pub(crate) points: Vec<(f64, f64)>,
    pub(crate) colour: Option<Colour>,
    pub(crate) radius_px: f64,
    pub(crate) opacity: f64,
}

impl Scatter {
    /// Dots at `(xs[i], ys[i])`.
    ///
    /// # Errors
    /// [`PlotError::LengthMismatch`] if `xs` and `ys` differ in length.
    pub fn new(label: impl Into<String>, xs: &[f64], ys: &[f64]) -> Result<Scatter, PlotError> {
        let label = label.into();
        check_len("scatter", &label, "ys", ys.len(), xs.len(), "one y per x")?;
        Ok(Scatter {
            label,
            points: xs.iter().copied().zip(ys.iter().copied()).collect(),
            colour: None,
            radius_px: 1.8,
            opacity: 0.35,
        })
    }

    /// Dot colour (default: the next palette colour, starting with black).
    pub fn colour(mut self, colour: Colour) -> Scatter {
        self.colour = Some(colour);
        self
    }

    /// Dot radius in px (clamped to 0.3..=10; default 1.8).
    pub fn radius(mut self, px: f64) -> Scatter {
        self.radius_px = if px.is_nan() {
            1.8
        } else {
            px.clamp(0.3, 10.0)
        };
        self
    }

    /// Dot opacity in 0..=1 (default 0.35).
    pub fn opacity(mut self, opacity: f64) -> Scatter {
        self.opacity = clamp_unit(opacity, 0.35);
        self
    }
}

/// A semi-transparent area between a lower and an upper curve sampled at the same x values
/// (for example a 5-95 % band). A non-finite x, lower or upper value breaks the band.
#[derive(Clone, Debug, PartialEq)]
pub struct Band {
    pub(crate) label: String,
    pub(crate) xs: Vec<f64>,
    pub(crate) lo: Vec<f64>,
    pub(crate) hi: Vec<f64>,
    pub(crate) colour: Option<Colour>,
    pub(crate) opacity: f64,
}

impl Band {
    /// The area between `lo[i]` and `hi[i]` at `xs[i]`.
    ///
    /// # Errors
    /// [`PlotError::LengthMismatch`] unless `xs`, `lo` and `hi` have the same length.
    pub fn new(
        label: impl Into<String>,
        xs: &[f64],
        lo: &[f64],
        hi: &[f64],
    ) -> Result<Band, PlotError> {
        let label = label.into();
        check_len(
            "band",
            &label,
            "lo",
            lo.len(),
            xs.len(),
            "one lower value per x",
        )?;
        check_len(
            "band",
            &label,
            "hi",
            hi.len(),
            xs.len(),
            "one upper value per x",
        )?;
        Ok(Band {
            label,
            xs: xs.to_vec(),
            lo: lo.to_vec(),
            hi: hi.to_vec(),
            colour: None,
            opacity: 0.22,
        })
    }

    /// Fill colour (default: the next palette colour, starting with black, i.e. grey).
    pub fn colour(mut self, colour: Colour) -> Band {
        self.colour = Some(colour);
        self
    }

    /// Fill opacity in 0..=1 (default 0.22).
    pub fn opacity(mut self, opacity: f64) -> Band {
        self.opacity = clamp_unit(opacity, 0.22);
        self
    }
}

/// A filled polygon with a label drawn inside it, for example a "feasible" or "jam" region.
/// Non-finite vertices are dropped.
#[derive(Clone, Debug, PartialEq)]
pub struct Region {
    pub(crate) label: String,
    pub(crate) points: Vec<(f64, f64)>,
    pub(crate) fill: Option<Fill>,
    pub(crate) outline: bool,
    pub(crate) label_inside: bool,
    pub(crate) label_at: Option<(f64, f64)>,
    pub(crate) in_legend: bool,
}

impl Region {
    /// The polygon with vertices `(xs[i], ys[i])` (closed automatically).
    ///
    /// # Errors
    /// [`PlotError::LengthMismatch`] if `xs` and `ys` differ in length.
    pub fn new(label: impl Into<String>, xs: &[f64], ys: &[f64]) -> Result<Region, PlotError> {
        let label = label.into();
        check_len("region", &label, "ys", ys.len(), xs.len(), "one y per x")?;
        Ok(Region {
            label,
            points: xs.iter().copied().zip(ys.iter().copied()).collect(),
            fill: None,
            outline: true,
            label_inside: true,
            label_at: None,
            in_legend: true,
        })
    }

    /// Fill (default: a hatch, a different one for each region added).
    pub fn fill(mut self, fill: Fill) -> Region {
        self.fill = Some(fill);
        self
    }

    /// Draws a thin dark outline (default true).
    pub fn outline(mut self, on: bool) -> Region {
        self.outline = on;
        self
    }

    /// Writes the label inside the region (default true; it is in the legend either way).
    pub fn label_inside(mut self, on: bool) -> Region {
        self.label_inside = on;
        self
    }

    /// Places the inside label at data point `(x, y)` instead of the region's centroid.
    pub fn label_at(mut self, x: f64, y: f64) -> Region {
        self.label_at = Some((x, y));
        self
    }

    /// Lists the region in the legend (default true); a region labelled inside needs no entry.
    pub fn legend(mut self, on: bool) -> Region {
        self.in_legend = on;
        self
    }
}

/// Which way a reference line runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Orientation {
    /// At a fixed x, across the plot height.
    Vertical,
    /// At a fixed y, across the plot width.
    Horizontal,
}

/// A labelled straight line at a fixed value (LSL, USL, force limit, mean).
#[derive(Clone, Debug, PartialEq)]
pub struct RefLine {
    pub(crate) orientation: Orientation,
    pub(crate) value: f64,
    pub(crate) label: String,
    pub(crate) colour: Colour,
    pub(crate) style: LineStyle,
    pub(crate) width_px: f64,
}

impl RefLine {
    /// A vertical line at `x` (data units) labelled at the top of the plot.
    pub fn vertical(x: f64, label: impl Into<String>) -> RefLine {
        RefLine {
            orientation: Orientation::Vertical,
            value: x,
            label: label.into(),
            colour: Colour::grey(0.15),
            style: LineStyle::Dashed,
            width_px: 1.2,
        }
    }

    /// A horizontal line at `y` (data units) labelled at the right end.
    pub fn horizontal(y: f64, label: impl Into<String>) -> RefLine {
        RefLine {
            orientation: Orientation::Horizontal,
            ..RefLine::vertical(y, label)
        }
    }

    /// Line colour (default near-black).
    pub fn colour(mut self, colour: Colour) -> RefLine {
        self.colour = colour;
        self
    }

    /// Dash pattern (default dashed).
    pub fn style(mut self, style: LineStyle) -> RefLine {
        self.style = style;
        self
    }

    /// Stroke width in px (clamped to 0.2..=10; default 1.2).
    pub fn width(mut self, px: f64) -> RefLine {
        self.width_px = if px.is_nan() {
            1.2
        } else {
            px.clamp(0.2, 10.0)
        };
        self
    }
}

/// Where text sits relative to its anchor point.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Anchor {
    /// Text starts at the point.
    Start,
    /// Text is centred on the point.
    Middle,
    /// Text ends at the point.
    End,
}

impl Anchor {
    /// SVG `text-anchor` value.
    pub(crate) fn svg(self) -> &'static str {
        match self {
            Anchor::Start => "start",
            Anchor::Middle => "middle",
            Anchor::End => "end",
        }
    }
}

/// Free text at a data point, optionally with a small dot marking the point.
#[derive(Clone, Debug, PartialEq)]
pub struct Annotation {
    pub(crate) x: f64,
    pub(crate) y: f64,
    pub(crate) text: String,
    pub(crate) anchor: Anchor,
    pub(crate) offset_px: (f64, f64),
    pub(crate) dot: bool,
    pub(crate) colour: Colour,
    pub(crate) backdrop: bool,
}

impl Annotation {
    /// `text` at data point `(x, y)`, starting 4 px right of it, vertically centred.
    pub fn new(x: f64, y: f64, text: impl Into<String>) -> Annotation {
        Annotation {
            x,
            y,
            text: text.into(),
            anchor: Anchor::Start,
            offset_px: (4.0, 0.0),
            dot: false,
            colour: Colour::BLACK,
            backdrop: false,
        }
    }

    /// Horizontal alignment relative to the point.
    pub fn anchor(mut self, anchor: Anchor) -> Annotation {
        self.anchor = anchor;
        self
    }

    /// Shift of the text from the point in px (right, down); non-finite parts count as 0.
    pub fn offset(mut self, dx_px: f64, dy_px: f64) -> Annotation {
        let f = |v: f64| if v.is_finite() { v } else { 0.0 };
        self.offset_px = (f(dx_px), f(dy_px));
        self
    }

    /// Marks the point with a small dot (default false).
    pub fn dot(mut self, on: bool) -> Annotation {
        self.dot = on;
        self
    }

    /// Text colour (default black).
    pub fn colour(mut self, colour: Colour) -> Annotation {
        self.colour = colour;
        self
    }

    /// Writes the text on a white, slightly transparent box, readable over fills and hatches
    /// (default false).
    pub fn backdrop(mut self, on: bool) -> Annotation {
        self.backdrop = on;
        self
    }
}

/// Histogram bars between consecutive bin edges, with heights given as counts or densities.
#[derive(Clone, Debug, PartialEq)]
pub struct Histogram {
    pub(crate) label: String,
    pub(crate) edges: Vec<f64>,
    pub(crate) heights: Vec<f64>,
    pub(crate) fill: Fill,
}

impl Histogram {
    /// Bars of height `heights[i]` over `edges[i]..edges[i + 1]` (counts or densities as
    /// given). Empty `edges` and `heights` give an empty histogram.
    ///
    /// # Errors
    /// [`PlotError::BadEdges`] unless edges are finite and strictly increasing;
    /// [`PlotError::LengthMismatch`] unless there is one height per bin.
    pub fn new(
        label: impl Into<String>,
        edges: &[f64],
        heights: &[f64],
    ) -> Result<Histogram, PlotError> {
        let label = label.into();
        check_edges("histogram", &label, "edges", edges)?;
        check_len(
            "histogram",
            &label,
            "heights",
            heights.len(),
            edges.len().saturating_sub(1),
            "one height per bin, i.e. edges.len() - 1",
        )?;
        Ok(Histogram {
            label,
            edges: edges.to_vec(),
            heights: heights.to_vec(),
            fill: Fill::grey(0.82),
        })
    }

    /// Bars of probability density `counts[i] / (total · width_i)` so that the bar areas sum
    /// to 1 and a fitted pdf can be overlaid. Non-finite counts are left out of the total.
    ///
    /// # Errors
    /// As [`Histogram::new`].
    pub fn density(
        label: impl Into<String>,
        edges: &[f64],
        counts: &[f64],
    ) -> Result<Histogram, PlotError> {
        let mut h = Histogram::new(label, edges, counts)?;
        let total: f64 = counts.iter().filter(|c| c.is_finite()).sum();
        if total != 0.0 && total.is_finite() {
            for (i, v) in h.heights.iter_mut().enumerate() {
                *v /= total * (h.edges[i + 1] - h.edges[i]);
            }
        }
        Ok(h)
    }

    /// Bar fill (default light grey).
    pub fn fill(mut self, fill: Fill) -> Histogram {
        self.fill = fill;
        self
    }
}

/// Values on a rectangular grid drawn as coloured cells, with a colour bar legend.
#[derive(Clone, Debug, PartialEq)]
pub struct Heatmap {
    pub(crate) x_edges: Vec<f64>,
    pub(crate) y_edges: Vec<f64>,
    pub(crate) values: Vec<f64>,
    pub(crate) ramp: ColourRamp,
    pub(crate) colour_axis: Axis,
}

impl Heatmap {
    /// Cells `x_edges[i]..x_edges[i+1]` by `y_edges[j]..y_edges[j+1]` coloured by
    /// `values[j * nx + i]` (row-major, one row per y bin, `nx = x_edges.len() - 1`).
    /// Non-finite values leave their cell empty.
    ///
    /// # Errors
    /// [`PlotError::BadEdges`] unless both edge lists are finite and strictly increasing;
    /// [`PlotError::LengthMismatch`] unless `values.len() == nx * ny`.
    pub fn new(x_edges: &[f64], y_edges: &[f64], values: &[f64]) -> Result<Heatmap, PlotError> {
        check_edges("heatmap", "", "x_edges", x_edges)?;
        check_edges("heatmap", "", "y_edges", y_edges)?;
        let nx = x_edges.len().saturating_sub(1);
        let ny = y_edges.len().saturating_sub(1);
        check_len(
            "heatmap",
            "",
            "values",
            values.len(),
            nx * ny,
            "one value per cell, (x_edges.len() - 1) * (y_edges.len() - 1)",
        )?;
        Ok(Heatmap {
            x_edges: x_edges.to_vec(),
            y_edges: y_edges.to_vec(),
            values: values.to_vec(),
            ramp: ColourRamp::Viridis,
            colour_axis: Axis::linear("", ""),
        })
    }

    /// Colour ramp (default Viridis).
    pub fn ramp(mut self, ramp: ColourRamp) -> Heatmap {
        self.ramp = ramp;
        self
    }

    /// Title, unit, scale (linear or log10) and optional range of the colour bar; values
    /// outside the range get the end colours.
    pub fn colour_axis(mut self, axis: Axis) -> Heatmap {
        self.colour_axis = axis;
        self
    }

    /// Number of cells along x.
    pub(crate) fn nx(&self) -> usize {
        self.x_edges.len().saturating_sub(1)
    }

    /// Extent of the values the colour axis can show.
    pub(crate) fn value_extent(&self) -> Option<(f64, f64)> {
        let mut e = super::axis::Extent::new(self.colour_axis.kind());
        for &v in &self.values {
            e.add(v);
        }
        e.get()
    }

    /// Whether a value can be coloured on the colour axis.
    pub(crate) fn shows(&self, v: f64) -> bool {
        match self.colour_axis.kind() {
            ScaleKind::Linear => v.is_finite(),
            ScaleKind::Log10 => v.is_finite() && v > 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn length_mismatch_names_layer_and_field() {
        let e = Series::new("force", &[1.0, 2.0], &[1.0]).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("series 'force'") && msg.contains("ys"),
            "{msg}"
        );
        assert!(Band::new("b", &[1.0], &[1.0], &[]).is_err());
        assert!(Heatmap::new(&[0.0, 1.0, 2.0], &[0.0, 1.0], &[1.0]).is_err());
    }

    #[test]
    fn edges_must_increase() {
        let e = Histogram::new("h", &[0.0, 1.0, 1.0], &[1.0, 2.0]).unwrap_err();
        assert!(e.to_string().contains("strictly increasing"), "{e}");
        assert!(Histogram::new("h", &[0.0, f64::NAN], &[1.0]).is_err());
        assert!(Histogram::new("h", &[0.0], &[]).is_err());
        assert!(Histogram::new("h", &[], &[]).is_ok());
    }

    #[test]
    fn density_integrates_to_one() {
        // Counts 1, 3 over bins of width 0.5 and 2: densities 1/(4*0.5) = 0.5, 3/(4*2) = 0.375,
        // and 0.5*0.5 + 0.375*2 = 1.
        let h = Histogram::density("d", &[0.0, 0.5, 2.5], &[1.0, 3.0]).unwrap();
        assert_eq!(h.heights, vec![0.5, 0.375]);
    }
}
