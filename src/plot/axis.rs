//! Axes: what the caller configures ([`Axis`]: name, unit, linear or log10, optional range),
//! what the renderer derives from it and the data (a resolved range with ticks), and the
//! data-to-pixel mapping ([`Scale`]).
//!
//! It exists to keep the one place where data units meet pixels small and testable: a value
//! at the axis minimum lands exactly on the plot edge, one at the maximum on the opposite edge.

use super::PlotError;
use super::ticks::{NumLabel, Tick, log_ticks, loose_linear, loose_log_range, pad_degenerate};

/// How data values are spaced along an axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ScaleKind {
    /// Equal distances for equal differences.
    Linear,
    /// Equal distances for equal ratios; only positive values can be shown.
    Log10,
}

impl ScaleKind {
    /// The coordinate the axis is linear in, or None when `v` cannot be shown.
    pub(crate) fn transform(self, v: f64) -> Option<f64> {
        if !v.is_finite() {
            return None;
        }
        match self {
            ScaleKind::Linear => Some(v),
            ScaleKind::Log10 => (v > 0.0).then(|| v.log10()),
        }
    }
}

/// Configuration of one chart axis: title parts, scale, optional fixed range, grid.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    name: String,
    unit: String,
    kind: ScaleKind,
    range: Option<(f64, f64)>,
    grid: bool,
    tick_hint: Option<usize>,
    categories: Option<Vec<String>>,
}

impl Axis {
    /// A linear axis titled `name [unit]` (just `name` when `unit` is empty), range from data.
    pub fn linear(name: impl Into<String>, unit: impl Into<String>) -> Axis {
        Axis {
            name: name.into(),
            unit: unit.into(),
            kind: ScaleKind::Linear,
            range: None,
            grid: true,
            tick_hint: None,
            categories: None,
        }
    }

    /// An axis of named categories (on/off settings, variants): category `i` sits at data
    /// value `i`, labelled with its name, half a step of margin at each end; no numeric ticks.
    /// Data of such an axis is placed at 0, 1, ... (points, not a continuous scale).
    pub fn categories(name: impl Into<String>, labels: Vec<String>) -> Axis {
        let n = labels.len().max(1) as f64;
        Axis {
            range: Some((-0.5, n - 0.5)),
            categories: Some(labels),
            ..Axis::linear(name, "")
        }
    }

    /// A base-10 logarithmic axis with decade ticks (for probabilities spanning 1e-7..1);
    /// values <= 0 on it are skipped like non-finite ones.
    pub fn log10(name: impl Into<String>, unit: impl Into<String>) -> Axis {
        Axis {
            kind: ScaleKind::Log10,
            ..Axis::linear(name, unit)
        }
    }

    /// Fixes the shown range to `min..max` (data units) instead of deriving it from the data.
    /// Data outside is clipped at the plot edge.
    ///
    /// # Errors
    /// [`PlotError::InvalidRange`] unless both bounds are finite, `min < max`, and on a log10
    /// axis `min > 0`.
    pub fn range(mut self, min: f64, max: f64) -> Result<Axis, PlotError> {
        let log = self.kind == ScaleKind::Log10;
        if !(min.is_finite() && max.is_finite() && min < max) || (log && min <= 0.0) {
            return Err(PlotError::InvalidRange {
                axis: self.title(),
                min,
                max,
                requirement: if log {
                    "finite with 0 < min < max on a log10 axis"
                } else {
                    "finite with min < max"
                },
            });
        }
        self.range = Some((min, max));
        Ok(self)
    }

    /// Shows or hides the light grid lines at the ticks (shown by default).
    pub fn grid(mut self, on: bool) -> Axis {
        self.grid = on;
        self
    }

    /// Asks for about `n` tick intervals (clamped to 2..=20) instead of one per ~80 px.
    pub fn tick_hint(mut self, n: usize) -> Axis {
        self.tick_hint = Some(n.clamp(2, 20));
        self
    }

    /// The axis title as drawn: `"Max actuator force [kN]"`, or the name alone without unit.
    pub fn title(&self) -> String {
        match (self.name.is_empty(), self.unit.is_empty()) {
            (_, true) => self.name.clone(),
            (true, false) => format!("[{}]", self.unit),
            (false, false) => format!("{} [{}]", self.name, self.unit),
        }
    }

    /// The scale kind (linear or log10).
    pub fn kind(&self) -> ScaleKind {
        self.kind
    }

    /// Whether grid lines are drawn.
    pub(crate) fn has_grid(&self) -> bool {
        self.grid
    }

    /// The range and ticks to draw, given the data extent (None: no data) and a default number
    /// of tick intervals for the available length.
    pub(crate) fn resolve(&self, extent: Option<(f64, f64)>, default_target: usize) -> Resolved {
        if let Some(labels) = &self.categories {
            let (min, max) = self.range.unwrap_or((-0.5, labels.len() as f64 - 0.5));
            return Resolved {
                kind: ScaleKind::Linear,
                min,
                max,
                ticks: labels
                    .iter()
                    .enumerate()
                    .map(|(i, l)| Tick {
                        value: i as f64,
                        label: NumLabel::plain(l.clone()),
                    })
                    .collect(),
                minor: Vec::new(),
            };
        }
        let target = self.tick_hint.unwrap_or(default_target).max(2);
        match self.kind {
            ScaleKind::Linear => {
                let (min, max, ticks) = match self.range {
                    Some((a, b)) => (a, b, super::ticks::linear_ticks(a, b, target)),
                    None => {
                        let (a, b) = extent.unwrap_or((0.0, 1.0));
                        let (a, b) = pad_degenerate(a, b);
                        loose_linear(a, b, target)
                    }
                };
                Resolved {
                    kind: self.kind,
                    min,
                    max,
                    ticks,
                    minor: Vec::new(),
                }
            }
            ScaleKind::Log10 => {
                let (min, max) = match self.range {
                    Some(r) => r,
                    None => match extent {
                        Some((a, b)) => loose_log_range(a, b),
                        None => (1.0, 10.0),
                    },
                };
                let (ticks, minor) = log_ticks(min, max, target);
                Resolved {
                    kind: self.kind,
                    min,
                    max,
                    ticks,
                    minor,
                }
            }
        }
    }
}

/// Smallest and largest value an axis can show among those offered.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Extent {
    kind: ScaleKind,
    lo: f64,
    hi: f64,
}

impl Extent {
    /// An empty extent for values on an axis of `kind`.
    pub(crate) fn new(kind: ScaleKind) -> Extent {
        Extent {
            kind,
            lo: f64::INFINITY,
            hi: f64::NEG_INFINITY,
        }
    }

    /// Whether `v` can be shown on this axis (finite, and positive on log axes).
    pub(crate) fn accepts(&self, v: f64) -> bool {
        self.kind.transform(v).is_some()
    }

    /// Includes `v` if it can be shown.
    pub(crate) fn add(&mut self, v: f64) {
        if self.accepts(v) {
            self.lo = self.lo.min(v);
            self.hi = self.hi.max(v);
        }
    }

    /// `(min, max)` of the accepted values, None if there were none.
    pub(crate) fn get(&self) -> Option<(f64, f64)> {
        (self.lo <= self.hi).then_some((self.lo, self.hi))
    }
}

/// An axis after layout: the shown range in data units and its ticks.
#[derive(Clone, Debug)]
pub(crate) struct Resolved {
    /// Scale kind.
    pub(crate) kind: ScaleKind,
    /// Data value at the start of the axis.
    pub(crate) min: f64,
    /// Data value at the end of the axis.
    pub(crate) max: f64,
    /// Labelled ticks.
    pub(crate) ticks: Vec<Tick>,
    /// Unlabelled minor tick values (log axes).
    pub(crate) minor: Vec<f64>,
}

/// Maps data values to pixel coordinates along one direction.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Scale {
    kind: ScaleKind,
    t0: f64,
    t1: f64,
    p0: f64,
    p1: f64,
}

/// Mapped coordinates beyond this many px from the plot are treated as missing, so that clip
/// arithmetic can never overflow.
const FAR_PX: f64 = 1e15;

impl Scale {
    /// Maps `axis.min` to pixel `p0` and `axis.max` to `p1` (p0 > p1 for an upward y axis).
    pub(crate) fn new(axis: &Resolved, p0: f64, p1: f64) -> Scale {
        // Resolved ranges are finite, ordered, and positive on log axes (checked in
        // `Axis::range` and produced so by the tick code); fall back to 0..1 regardless.
        let t0 = axis.kind.transform(axis.min).unwrap_or(0.0);
        let t1 = axis.kind.transform(axis.max).unwrap_or(t0 + 1.0);
        let t1 = if t1 > t0 { t1 } else { t0 + 1.0 };
        Scale {
            kind: axis.kind,
            t0,
            t1,
            p0,
            p1,
        }
    }

    /// Pixel coordinate of `v`, None if `v` cannot be shown (non-finite, <= 0 on log axes, or
    /// absurdly far outside the range).
    pub(crate) fn map(&self, v: f64) -> Option<f64> {
        let t = self.kind.transform(v)?;
        let f = (t - self.t0) / (self.t1 - self.t0);
        let p = self.p0 + f * (self.p1 - self.p0);
        (p.is_finite() && p.abs() < FAR_PX).then_some(p)
    }

    /// Position of `v` as a fraction of the axis (0 at min, 1 at max), unclamped.
    pub(crate) fn fraction(&self, v: f64) -> Option<f64> {
        let t = self.kind.transform(v)?;
        let f = (t - self.t0) / (self.t1 - self.t0);
        f.is_finite().then_some(f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn titles_with_and_without_unit() {
        assert_eq!(
            Axis::linear("Max actuator force", "kN").title(),
            "Max actuator force [kN]"
        );
        assert_eq!(Axis::linear("Samples", "").title(), "Samples");
    }

    #[test]
    fn ranges_are_validated() {
        assert!(Axis::linear("x", "m").range(0.0, 1.0).is_ok());
        assert!(Axis::linear("x", "m").range(1.0, 1.0).is_err());
        assert!(Axis::linear("x", "m").range(0.0, f64::NAN).is_err());
        assert!(Axis::log10("p", "").range(0.0, 1.0).is_err());
        assert!(Axis::log10("p", "").range(1e-7, 1.0).is_ok());
        let e = Axis::log10("p", "").range(-1.0, 1.0).unwrap_err();
        assert!(e.to_string().contains("0 < min < max"), "{e}");
    }

    #[test]
    fn linear_mapping_hits_the_ends_exactly() {
        // Axis 0..0.37 data is widened to 0..0.4 (nice range); plot from x = 60 to x = 660 px.
        let ax = Axis::linear("x", "");
        let r = ax.resolve(Some((0.0, 0.37)), 7);
        assert_eq!((r.min, r.max), (0.0, 0.4));
        let s = Scale::new(&r, 60.0, 660.0);
        assert_eq!(s.map(0.0), Some(60.0));
        assert!((s.map(0.4).unwrap() - 660.0).abs() < 1e-9);
        // Midpoint 0.2 at (60 + 660) / 2 = 360.
        assert!((s.map(0.2).unwrap() - 360.0).abs() < 1e-9);
        // Upward y axis: min at the bottom pixel.
        let s = Scale::new(&r, 380.0, 40.0);
        assert_eq!(s.map(0.0), Some(380.0));
        assert!((s.map(0.4).unwrap() - 40.0).abs() < 1e-9);
        assert_eq!(s.map(f64::NAN), None);
        assert_eq!(s.map(f64::INFINITY), None);
    }

    #[test]
    fn log_mapping_puts_decades_evenly() {
        // 1e-7..1 over 0..700 px: each decade is 100 px; 1e-4 sits at 300 px.
        let ax = Axis::log10("p", "").range(1e-7, 1.0).unwrap();
        let r = ax.resolve(None, 8);
        let s = Scale::new(&r, 0.0, 700.0);
        assert!(s.map(1e-7).unwrap().abs() < 1e-9);
        assert!((s.map(1e-4).unwrap() - 300.0).abs() < 1e-9);
        assert!((s.map(1.0).unwrap() - 700.0).abs() < 1e-9);
        assert_eq!(s.map(0.0), None);
        assert_eq!(s.map(-1.0), None);
    }

    #[test]
    fn categories_sit_at_whole_numbers_with_their_names() {
        let ax = Axis::categories("tooling", vec!["on".into(), "off".into()]);
        assert_eq!(ax.title(), "tooling");
        let r = ax.resolve(Some((0.0, 1.0)), 7);
        assert_eq!((r.min, r.max), (-0.5, 1.5));
        let ticks: Vec<(f64, &str)> = r
            .ticks
            .iter()
            .map(|t| (t.value, t.label.text.as_str()))
            .collect();
        assert_eq!(ticks, [(0.0, "on"), (1.0, "off")]);
        // Category 0 a quarter of the way along, category 1 three quarters.
        let s = Scale::new(&r, 0.0, 400.0);
        assert_eq!(s.map(0.0), Some(100.0));
        assert_eq!(s.map(1.0), Some(300.0));
    }

    #[test]
    fn extent_skips_what_the_axis_cannot_show() {
        let mut e = Extent::new(ScaleKind::Log10);
        for v in [f64::NAN, -1.0, 0.0, 1e-6, 0.5, f64::INFINITY] {
            e.add(v);
        }
        assert_eq!(e.get(), Some((1e-6, 0.5)));
        assert_eq!(Extent::new(ScaleKind::Linear).get(), None);
    }
}
