//! SVG charts for flapstack's engineering reports.
//!
//! Why this exists: the design-review report is one self-contained HTML page that engineers
//! print, often in grey scale. Its charts are therefore plain SVG strings built here from
//! data: no fonts, CSS files or scripts to fetch, presentation attributes only, dash patterns
//! and hatches that survive a grey-scale print. Everything is a pure function (data in,
//! `String` out); nothing here does I/O.
//!
//! Two chart kinds:
//! - [`Chart`]: an x-y chart holding any mix of line [`Series`], [`Scatter`] points, [`Band`]s
//!   between two curves, labelled [`Region`]s, [`Histogram`] bars, a [`Heatmap`] with a colour
//!   bar, [`RefLine`]s (LSL, USL, limits) and [`Annotation`]s, with a legend and linear or
//!   log10 [`Axis`] scales.
//! - [`BarChart`]: horizontal bars for a Pareto of contributions.
//!
//! Data rules: non-finite values (and values <= 0 on a log axis) are skipped, never written;
//! a chart without data renders its frame and a "no data" note. Element ids (hatch patterns)
//! carry a hash of the document, so several charts can be inlined into one HTML page.
//!
//! Code map: `svg.rs` writes escaped XML; `ticks.rs` chooses and formats tick values; `axis.rs`
//! maps data to pixels; `bins.rs` reshapes histogram bins drawn from summaries; `clip.rs` cuts
//! geometry at the plot edge; `style.rs` holds colours, dashes, hatches and ramps; `layers.rs`
//! the validated plot data; `frame.rs` and `legend.rs` the shared drawing; `chart.rs` and
//! `bar.rs` the two renderers.
//!
//! ```
//! use flapstack::plot::{Axis, Chart, Histogram, Series};
//! let edges: Vec<f64> = (0..=10).map(|i| i as f64 * 0.1).collect();
//! let counts = [1.0, 4.0, 9.0, 15.0, 20.0, 20.0, 15.0, 9.0, 4.0, 1.0];
//! let svg = Chart::new("Roller gap", 600.0, 360.0)?
//!     .x_axis(Axis::linear("Gap", "mm"))
//!     .y_axis(Axis::linear("Count", ""))
//!     .histogram(Histogram::new("samples", &edges, &counts)?)
//!     .vline(0.1, "LSL")
//!     .vline(0.9, "USL")
//!     .render();
//! // Ten bins, ten bars.
//! let bars = svg.split("class=\"histogram\"").nth(1).unwrap().split("</g>").next().unwrap();
//! assert_eq!(bars.matches("<rect").count(), 10);
//! # Ok::<(), flapstack::plot::PlotError>(())
//! ```

mod axis;
mod bar;
mod bins;
mod chart;
mod clip;
mod frame;
mod layers;
mod legend;
mod style;
mod svg;
mod ticks;

#[cfg(test)]
mod tests;

pub use axis::{Axis, ScaleKind};
pub use bar::BarChart;
pub use bins::{merge_narrow_bins, spread_sparse_tails};
pub use chart::{Chart, LegendPosition, stack};
pub use layers::{
    Anchor, Annotation, Band, Heatmap, Histogram, Orientation, RefLine, Region, Scatter, Series,
};
pub use style::{Colour, ColourRamp, Fill, Hatch, LineStyle, Marker};
pub use ticks::{format_sig, nice_ticks};

/// What is wrong with chart input, and what would be valid.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlotError {
    /// Chart width or height outside the accepted range.
    #[error(
        "chart size {width} x {height} px is invalid: width and height must be finite and between 100 and 20000 px"
    )]
    InvalidSize {
        /// Requested width, px.
        width: f64,
        /// Requested height, px.
        height: f64,
    },
    /// Two data arrays of one layer differ in length.
    #[error("{layer}: {field} has {got} values but {expected} are needed ({reason})")]
    LengthMismatch {
        /// Layer kind and label, e.g. `series 'median'`.
        layer: String,
        /// Offending argument name.
        field: &'static str,
        /// Its length.
        got: usize,
        /// The length it must have.
        expected: usize,
        /// Why that length.
        reason: &'static str,
    },
    /// Bin edges that are not finite and strictly increasing.
    #[error("{layer}: {field}[{index}] is invalid: {problem}")]
    BadEdges {
        /// Layer kind and label.
        layer: String,
        /// Offending argument name.
        field: &'static str,
        /// Index of the offending edge.
        index: usize,
        /// What is wrong and what is valid.
        problem: String,
    },
    /// An explicit axis range that cannot be drawn.
    #[error("axis '{axis}': range {min} .. {max} is invalid: bounds must be {requirement}")]
    InvalidRange {
        /// Axis title.
        axis: String,
        /// Requested minimum.
        min: f64,
        /// Requested maximum.
        max: f64,
        /// The rule that was broken.
        requirement: &'static str,
    },
}
