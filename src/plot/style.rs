//! Visual styles: colours, line dash patterns, markers, fills and hatches, and colour ramps.
//!
//! It exists because the report is often printed in grey scale: series must stay
//! distinguishable by dash pattern and hatch, not only by hue, and heatmap ramps must be
//! ordered in lightness. All styles become SVG presentation attributes (no CSS).

/// An sRGB colour, 8 bits per channel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Colour {
    /// Red, 0..=255.
    pub r: u8,
    /// Green, 0..=255.
    pub g: u8,
    /// Blue, 0..=255.
    pub b: u8,
}

impl Colour {
    /// Black.
    pub const BLACK: Colour = Colour::rgb(0, 0, 0);
    /// White.
    pub const WHITE: Colour = Colour::rgb(255, 255, 255);

    /// A colour from its red, green and blue components.
    pub const fn rgb(r: u8, g: u8, b: u8) -> Colour {
        Colour { r, g, b }
    }

    /// A neutral grey: `level` 0 is black, 1 is white (clamped; NaN gives mid grey).
    pub fn grey(level: f64) -> Colour {
        let l = if level.is_nan() {
            0.5
        } else {
            level.clamp(0.0, 1.0)
        };
        let v = (l * 255.0).round() as u8;
        Colour::rgb(v, v, v)
    }

    /// `#rrggbb` notation.
    pub fn hex(self) -> String {
        format!("#{:02x}{:02x}{:02x}", self.r, self.g, self.b)
    }

    /// Relative luminance in 0..=1 (sRGB transfer curve of IEC 61966-2-1, Rec. 709 weights),
    /// the quantity a grey-scale print preserves.
    pub fn luminance(self) -> f64 {
        fn lin(c: u8) -> f64 {
            let c = f64::from(c) / 255.0;
            if c <= 0.040_45 {
                c / 12.92
            } else {
                ((c + 0.055) / 1.055).powf(2.4)
            }
        }
        0.2126 * lin(self.r) + 0.7152 * lin(self.g) + 0.0722 * lin(self.b)
    }

    /// Linear interpolation between two colours in sRGB, `t` in 0..=1.
    fn lerp(self, other: Colour, t: f64) -> Colour {
        let f = |a: u8, b: u8| (f64::from(a) + (f64::from(b) - f64::from(a)) * t).round() as u8;
        Colour::rgb(f(self.r, other.r), f(self.g, other.g), f(self.b, other.b))
    }
}

/// Default series colours: the Okabe-Ito colour-blind-safe set, starting with black, in an
/// order whose neighbours differ in lightness as well as hue.
pub(crate) const PALETTE: [Colour; 6] = [
    Colour::rgb(0x00, 0x00, 0x00),
    Colour::rgb(0x00, 0x72, 0xb2),
    Colour::rgb(0xd5, 0x5e, 0x00),
    Colour::rgb(0x00, 0x9e, 0x73),
    Colour::rgb(0xcc, 0x79, 0xa7),
    Colour::rgb(0x56, 0xb4, 0xe9),
];

/// Palette colour number `i` (cycling).
pub(crate) fn palette(i: usize) -> Colour {
    PALETTE[i % PALETTE.len()]
}

/// Dash pattern of a line; all five differ in grey scale.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum LineStyle {
    /// Continuous line.
    Solid,
    /// Medium dashes.
    Dashed,
    /// Dots.
    Dotted,
    /// Dash, dot, dash.
    DashDot,
    /// Long dashes.
    LongDash,
}

impl LineStyle {
    /// Order in which unstyled series receive styles.
    pub(crate) const CYCLE: [LineStyle; 5] = [
        LineStyle::Solid,
        LineStyle::Dashed,
        LineStyle::Dotted,
        LineStyle::DashDot,
        LineStyle::LongDash,
    ];

    /// `stroke-dasharray` value for a line `width` px wide (None for solid).
    pub(crate) fn dasharray(self, width: f64) -> Option<String> {
        use super::svg::num;
        let w = width.max(0.5);
        let pat: &[f64] = match self {
            LineStyle::Solid => return None,
            LineStyle::Dashed => &[4.0, 2.5],
            LineStyle::Dotted => &[1.0, 2.0],
            LineStyle::DashDot => &[6.0, 2.5, 1.0, 2.5],
            LineStyle::LongDash => &[10.0, 4.0],
        };
        Some(pat.iter().map(|p| num(p * w)).collect::<Vec<_>>().join(" "))
    }
}

/// Point marker shape drawn at data points of a line series.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Marker {
    /// No marker.
    None,
    /// Filled circle.
    Circle,
    /// Filled square.
    Square,
    /// Filled triangle pointing up.
    Triangle,
    /// Filled diamond.
    Diamond,
    /// Diagonal cross (stroked).
    Cross,
    /// Open circle (white fill, coloured outline).
    OpenCircle,
}

/// Hatch pattern of a filled region.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Hatch {
    /// Lines rising to the right (45 degrees).
    Diagonal,
    /// Lines falling to the right (-45 degrees).
    BackDiagonal,
    /// Both diagonals.
    Cross,
    /// Horizontal lines.
    Horizontal,
    /// Vertical lines.
    Vertical,
}

impl Hatch {
    /// Order in which regions without a fill receive hatches.
    pub(crate) const CYCLE: [Hatch; 5] = [
        Hatch::Diagonal,
        Hatch::BackDiagonal,
        Hatch::Cross,
        Hatch::Horizontal,
        Hatch::Vertical,
    ];
}

/// How an area (region, band, bar, legend swatch) is painted.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Fill {
    /// Flat colour with an opacity in 0..=1.
    Solid {
        /// Fill colour.
        colour: Colour,
        /// Opacity, 0 transparent to 1 opaque.
        opacity: f64,
    },
    /// Hatch lines, optionally over a flat background tint.
    Hatched {
        /// Line pattern.
        hatch: Hatch,
        /// Colour of the hatch lines.
        colour: Colour,
        /// Background tint under the lines (None: transparent).
        background: Option<Colour>,
        /// Distance between hatch lines, px.
        spacing_px: f64,
    },
}

impl Fill {
    /// Opaque neutral grey (`level` 0 black, 1 white).
    pub fn grey(level: f64) -> Fill {
        Fill::Solid {
            colour: Colour::grey(level),
            opacity: 1.0,
        }
    }

    /// Flat colour; `opacity` is clamped to 0..=1 (NaN gives 1).
    pub fn solid(colour: Colour, opacity: f64) -> Fill {
        Fill::Solid {
            colour,
            opacity: clamp_unit(opacity, 1.0),
        }
    }

    /// Dark-grey hatch lines 6 px apart on a transparent background.
    pub fn hatch(hatch: Hatch) -> Fill {
        Fill::Hatched {
            hatch,
            colour: Colour::grey(0.25),
            background: None,
            spacing_px: 6.0,
        }
    }

    /// The same hatch with a background tint (no effect on solid fills).
    pub fn with_background(self, tint: Colour) -> Fill {
        match self {
            Fill::Hatched {
                hatch,
                colour,
                spacing_px,
                ..
            } => Fill::Hatched {
                hatch,
                colour,
                background: Some(tint),
                spacing_px,
            },
            other => other,
        }
    }
}

/// `v` clamped to 0..=1, or `default` when NaN.
pub(crate) fn clamp_unit(v: f64, default: f64) -> f64 {
    if v.is_nan() {
        default
    } else {
        v.clamp(0.0, 1.0)
    }
}

/// Colour ramp for heatmaps; both are monotonic in lightness, so they read in grey scale.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ColourRamp {
    /// Light grey (low) to near black (high).
    Grey,
    /// Viridis (van der Walt and Smith, matplotlib 2015): dark purple (low) to yellow (high),
    /// perceptually uniform.
    Viridis,
}

/// Viridis sampled at t = i/8 (matplotlib's 256-entry `viridis` table at entries
/// 0, 32, 64, 96, 128, 159, 191, 223, 255); linear interpolation in between.
const VIRIDIS: [Colour; 9] = [
    Colour::rgb(0x44, 0x01, 0x54),
    Colour::rgb(0x47, 0x2d, 0x7b),
    Colour::rgb(0x3b, 0x52, 0x8b),
    Colour::rgb(0x2c, 0x72, 0x8e),
    Colour::rgb(0x21, 0x91, 0x8c),
    Colour::rgb(0x28, 0xae, 0x80),
    Colour::rgb(0x5e, 0xc9, 0x62),
    Colour::rgb(0xad, 0xdc, 0x30),
    Colour::rgb(0xfd, 0xe7, 0x25),
];

impl ColourRamp {
    /// Colour at position `t` in 0..=1 (clamped; NaN gives the low end).
    pub fn at(self, t: f64) -> Colour {
        let t = clamp_unit(t, 0.0);
        match self {
            ColourRamp::Grey => Colour::grey(0.94 - 0.88 * t),
            ColourRamp::Viridis => {
                let x = t * (VIRIDIS.len() - 1) as f64;
                let i = (x.floor() as usize).min(VIRIDIS.len() - 2);
                VIRIDIS[i].lerp(VIRIDIS[i + 1], x - i as f64)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn luminance_of_reference_colours() {
        // WCAG 2.x relative luminance: white 1, black 0, pure green 0.7152, sRGB #808080 0.2159.
        assert_eq!(Colour::WHITE.luminance(), 1.0);
        assert_eq!(Colour::BLACK.luminance(), 0.0);
        assert!((Colour::rgb(0, 255, 0).luminance() - 0.7152).abs() < 1e-12);
        assert!((Colour::rgb(128, 128, 128).luminance() - 0.215_86).abs() < 1e-4);
        assert_eq!(Colour::rgb(255, 0, 16).hex(), "#ff0010");
        assert_eq!(Colour::grey(0.5), Colour::rgb(128, 128, 128));
    }

    #[test]
    fn ramps_are_monotonic_in_lightness() {
        // Grey-scale readability: luminance must rise (Viridis) or fall (Grey) strictly.
        for ramp in [ColourRamp::Grey, ColourRamp::Viridis] {
            let l: Vec<f64> = (0..=64)
                .map(|i| ramp.at(i as f64 / 64.0).luminance())
                .collect();
            let rising = l.windows(2).all(|w| w[1] > w[0]);
            let falling = l.windows(2).all(|w| w[1] < w[0]);
            assert!(rising || falling, "{ramp:?} not monotonic: {l:?}");
        }
        // End points: Viridis #440154 .. #fde725 (matplotlib).
        assert_eq!(ColourRamp::Viridis.at(0.0).hex(), "#440154");
        assert_eq!(ColourRamp::Viridis.at(1.0).hex(), "#fde725");
        assert_eq!(ColourRamp::Viridis.at(f64::NAN).hex(), "#440154");
    }

    #[test]
    fn dash_patterns_scale_with_width() {
        assert_eq!(LineStyle::Solid.dasharray(2.0), None);
        assert_eq!(LineStyle::Dashed.dasharray(2.0).as_deref(), Some("8 5"));
        assert_eq!(LineStyle::Dotted.dasharray(1.5).as_deref(), Some("1.5 3"));
        let all: std::collections::HashSet<_> =
            LineStyle::CYCLE.iter().map(|s| s.dasharray(1.0)).collect();
        assert_eq!(all.len(), 5);
    }
}
