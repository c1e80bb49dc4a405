//! The legend box: one row per labelled series or area, each with a swatch drawn exactly like
//! the data (dash pattern and marker for lines, fill or hatch for areas, a dot for scatter).
//!
//! It exists so a grey-scale print can still be decoded: the swatch repeats the dash pattern or
//! hatch, not only the colour.

use super::frame::{Patterns, TICK_PX, marker};
use super::style::{Colour, Fill, LineStyle, Marker};
use super::svg::{Svg, Tag, text_width};

/// What a legend row shows left of its label.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Swatch {
    /// A line sample with optional marker.
    Line {
        /// Stroke colour.
        colour: Colour,
        /// Dash pattern.
        style: LineStyle,
        /// Stroke width, px.
        width_px: f64,
        /// Marker at the sample's centre.
        marker: Marker,
        /// Whether the data is a line (false: markers only, the swatch shows no line).
        joined: bool,
    },
    /// A filled rectangle.
    Area {
        /// Fill.
        fill: Fill,
        /// Outline colour, if the data has one.
        outline: Option<Colour>,
    },
    /// A dot.
    Dot {
        /// Dot colour.
        colour: Colour,
    },
}

/// One legend row.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Entry {
    /// Text of the row.
    pub(crate) label: String,
    /// Sample drawn before the text.
    pub(crate) swatch: Swatch,
}

const ROW_PX: f64 = 16.0;
const SWATCH_PX: f64 = 26.0;
const PAD_PX: f64 = 7.0;

/// Width and height of the legend box for `entries`, px.
pub(crate) fn size(entries: &[Entry]) -> (f64, f64) {
    let text = entries
        .iter()
        .map(|e| text_width(&e.label, TICK_PX))
        .fold(0.0, f64::max);
    (
        2.0 * PAD_PX + SWATCH_PX + 6.0 + text,
        2.0 * PAD_PX + ROW_PX * entries.len() as f64 - 4.0,
    )
}

/// Draws the legend box with its top-left corner at `(x, y)`.
pub(crate) fn draw(svg: &mut Svg, x: f64, y: f64, entries: &[Entry], patterns: &Patterns) {
    if entries.is_empty() {
        return;
    }
    let (w, h) = size(entries);
    svg.open(Tag::new("g").raw("class", "legend"));
    svg.leaf(
        Tag::new("rect")
            .num("x", x)
            .num("y", y)
            .num("width", w)
            .num("height", h)
            .raw("fill", "#ffffff")
            .num("fill-opacity", 0.9)
            .raw("stroke", "#999999")
            .num("stroke-width", 0.7),
    );
    for (i, e) in entries.iter().enumerate() {
        let cy = y + PAD_PX + 6.0 + ROW_PX * i as f64;
        let sx = x + PAD_PX;
        match &e.swatch {
            Swatch::Line {
                colour,
                style,
                width_px,
                marker: m,
                joined,
            } => {
                if *joined {
                    let mut t = Tag::new("line")
                        .num("x1", sx)
                        .num("y1", cy)
                        .num("x2", sx + SWATCH_PX)
                        .num("y2", cy)
                        .raw("stroke", &colour.hex())
                        .num("stroke-width", *width_px);
                    if let Some(d) = style.dasharray(*width_px) {
                        t = t.raw("stroke-dasharray", &d);
                    }
                    svg.leaf(t);
                }
                marker(svg, *m, sx + SWATCH_PX / 2.0, cy, 3.0, *colour);
            }
            Swatch::Area { fill, outline } => {
                let mut t = Tag::new("rect")
                    .num("x", sx)
                    .num("y", cy - 5.0)
                    .num("width", SWATCH_PX)
                    .num("height", 10.0);
                t = patterns.paint(t, fill);
                if let Some(c) = outline {
                    t = t.raw("stroke", &c.hex()).num("stroke-width", 0.7);
                }
                svg.leaf(t);
            }
            Swatch::Dot { colour } => {
                svg.leaf(
                    Tag::new("circle")
                        .num("cx", sx + SWATCH_PX / 2.0)
                        .num("cy", cy)
                        .num("r", 2.5)
                        .raw("fill", &colour.hex())
                        .num("fill-opacity", 0.7),
                );
            }
        }
        svg.text(
            Tag::new("text")
                .num("x", sx + SWATCH_PX + 6.0)
                .num("y", cy + 0.35 * TICK_PX),
            &e.label,
        );
    }
    svg.close();
}
