//! Tick positions and number labels: "nice" 1-2-5 steps for linear axes, decades for log axes,
//! and number formatting with sensible significant digits.
//!
//! It exists because axis labels are what an engineer reads first: they must be round numbers
//! (0.05, not 0.0537), printed with one consistent number of decimals per axis, and never show
//! floating-point noise such as `0.30000000000000004`.

/// A number label as drawn: `text`, then an optional superscript exponent `sup`, then `suffix`.
/// For example 1.5e-5 is `text = "1.5×10"`, `sup = Some("-5")`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct NumLabel {
    /// Main text (mantissa and the "×10" base when an exponent follows).
    pub(crate) text: String,
    /// Superscript exponent, if any.
    pub(crate) sup: Option<String>,
    /// Plain text written after the number (for example " %").
    pub(crate) suffix: String,
}

impl NumLabel {
    /// A label without exponent.
    pub(crate) fn plain(text: impl Into<String>) -> NumLabel {
        NumLabel {
            text: text.into(),
            sup: None,
            suffix: String::new(),
        }
    }

    /// The label as one line of plain text, exponent written with `^` (for tests).
    #[cfg(test)]
    pub(crate) fn flat(&self) -> String {
        match &self.sup {
            Some(s) => format!("{}^{}{}", self.text, s, self.suffix),
            None => format!("{}{}", self.text, self.suffix),
        }
    }

    /// Estimated drawn width in px at `font_px`.
    pub(crate) fn width(&self, font_px: f64) -> f64 {
        use super::svg::text_width;
        text_width(&self.text, font_px)
            + self
                .sup
                .as_deref()
                .map_or(0.0, |s| text_width(s, 0.75 * font_px))
            + text_width(&self.suffix, font_px)
    }
}

/// One labelled tick: its value in data units and its label.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Tick {
    /// Position in data units.
    pub(crate) value: f64,
    /// Text drawn next to the tick.
    pub(crate) label: NumLabel,
}

/// A 1-2-5 step `m × 10^e`, kept as integers so tick values are computed as `k·m / 10^-e`
/// (one correctly rounded division) rather than accumulated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Step {
    m: i64,
    e: i32,
}

/// 10^e as f64 for |e| <= 300 (exact for |e| <= 22).
fn pow10(e: i32) -> f64 {
    10f64.powi(e)
}

impl Step {
    /// Tick value `k · m × 10^e`.
    fn value(self, k: i64) -> f64 {
        let n = (k * self.m) as f64;
        if self.e >= 0 {
            n * pow10(self.e)
        } else {
            n / pow10(-self.e)
        }
    }

    /// The step size in data units.
    fn size(self) -> f64 {
        self.value(1)
    }

    /// Decimals needed to print multiples of this step exactly.
    fn decimals(self) -> usize {
        if self.e >= 0 { 0 } else { (-self.e) as usize }
    }
}

/// The 1-2-5 step nearest (in Heckbert's sense) to `span / target`.
/// Thresholds 1.5, 3, 7 follow P. Heckbert, "Nice numbers for graph labels", Graphics Gems
/// (1990). `span` must be finite and positive.
fn nice_step(span: f64, target: usize) -> Step {
    let raw = span / target.max(1) as f64;
    let mut e = raw.log10().floor() as i32;
    let mut f = raw / pow10(e);
    // Guard against log10 rounding at exact powers of ten.
    if f < 1.0 {
        e -= 1;
        f *= 10.0;
    } else if f >= 10.0 {
        e += 1;
        f /= 10.0;
    }
    let (m, e) = if f < 1.5 {
        (1, e)
    } else if f < 3.0 {
        (2, e)
    } else if f < 7.0 {
        (5, e)
    } else {
        (1, e + 1)
    };
    Step { m, e }
}

/// True when `min..max` is a range the tick code can subdivide (finite, ordered, below 1e300
/// so steps cannot overflow, not so narrow relative to its magnitude that steps underflow f64
/// resolution).
fn usable(min: f64, max: f64) -> bool {
    min.abs().max(max.abs()) < 1e300
        && min.is_finite()
        && max.is_finite()
        && max > min
        && (max - min).is_finite()
        && (max - min) > 1e-12 * min.abs().max(max.abs())
        && (max - min) > 1e-290
}

/// Widens a degenerate range `a..a` (or one too narrow to subdivide) symmetrically:
/// by 10 % of |a|, or by 1 when a = 0.
pub(crate) fn pad_degenerate(min: f64, max: f64) -> (f64, f64) {
    if usable(min, max) {
        return (min, max);
    }
    let mid = 0.5 * (min + max);
    let pad = if mid == 0.0 || !mid.is_finite() {
        1.0
    } else {
        0.1 * mid.abs()
    };
    let mid = if mid.is_finite() { mid } else { 0.0 };
    (mid - pad, mid + pad)
}

/// Integer tick indices `k` with `k·step` inside `[min, max]` (tolerance 1e-9 step).
fn k_range(min: f64, max: f64, step: Step) -> Option<(i64, i64)> {
    let s = step.size();
    let k0 = (min / s - 1e-9).ceil();
    let k1 = (max / s + 1e-9).floor();
    // Beyond 2^53 the integers are not exact; 1e15 keeps well clear of it.
    if !(k0.abs() < 1e15 && k1.abs() < 1e15) || k1 < k0 || k1 - k0 > 1000.0 {
        return None;
    }
    Some((k0 as i64, k1 as i64))
}

/// Round tick values inside `[min, max]` with a 1-2-5 step chosen so that about `target`
/// intervals cover the range. Returns an empty vector for non-finite or empty ranges, and
/// `[min]` when `min == max`.
///
/// ```
/// let t = flapstack::plot::nice_ticks(0.0, 0.37, 7);
/// assert_eq!(t, vec![0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35]);
/// ```
pub fn nice_ticks(min: f64, max: f64, target: usize) -> Vec<f64> {
    if !(min.is_finite() && max.is_finite()) || min > max {
        return Vec::new();
    }
    if min == max {
        return vec![min];
    }
    linear_ticks(min, max, target)
        .into_iter()
        .map(|t| t.value)
        .collect()
}

/// Labelled linear ticks inside `[min, max]` with about `target` intervals.
pub(crate) fn linear_ticks(min: f64, max: f64, target: usize) -> Vec<Tick> {
    if !usable(min, max) {
        return Vec::new();
    }
    let step = nice_step(max - min, target);
    ticks_with_step(min, max, step)
}

/// Labelled ticks at multiples of `step` inside `[min, max]`.
fn ticks_with_step(min: f64, max: f64, step: Step) -> Vec<Tick> {
    let Some((k0, k1)) = k_range(min, max, step) else {
        return vec![
            Tick {
                value: min,
                label: sig_label(min, 4),
            },
            Tick {
                value: max,
                label: sig_label(max, 4),
            },
        ];
    };
    let values: Vec<f64> = (k0..=k1).map(|k| step.value(k)).collect();
    let labels = format_linear(&values, step);
    values
        .into_iter()
        .zip(labels)
        .map(|(value, label)| Tick { value, label })
        .collect()
}

/// Range `[min, max]` widened outwards to the nearest multiples of a nice step, and the ticks
/// on it. `min < max` must hold (use [`pad_degenerate`] first).
pub(crate) fn loose_linear(min: f64, max: f64, target: usize) -> (f64, f64, Vec<Tick>) {
    if !usable(min, max) {
        return (min, max, Vec::new());
    }
    let step = nice_step(max - min, target);
    let s = step.size();
    let k0 = (min / s + 1e-9).floor();
    let k1 = (max / s - 1e-9).ceil();
    if !(k0.abs() < 1e15 && k1.abs() < 1e15) {
        return (min, max, ticks_with_step(min, max, step));
    }
    let (lo, hi) = (step.value(k0 as i64), step.value(k1 as i64));
    (lo, hi, ticks_with_step(lo, hi, step))
}

/// Labels for multiples of `step`: fixed decimals when the largest magnitude is in
/// [1e-3, 1e6), otherwise a common power of ten, `m×10^E`.
fn format_linear(values: &[f64], step: Step) -> Vec<NumLabel> {
    let amax = values.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    if amax == 0.0 || (1e-3..1e6).contains(&amax) {
        let d = step.decimals();
        return values
            .iter()
            .map(|&v| NumLabel::plain(fixed(v, d)))
            .collect();
    }
    let big_e = amax.log10().floor() as i32;
    let d = (big_e - step.e).max(0) as usize;
    values
        .iter()
        .map(|&v| {
            if v == 0.0 {
                NumLabel::plain("0")
            } else {
                let mant = if big_e >= 0 {
                    v / pow10(big_e)
                } else {
                    v * pow10(-big_e)
                };
                NumLabel {
                    text: format!("{}×10", fixed(mant, d)),
                    sup: Some(big_e.to_string()),
                    suffix: String::new(),
                }
            }
        })
        .collect()
}

/// `v` with `d` decimals, never `-0.00`.
fn fixed(v: f64, d: usize) -> String {
    let s = format!("{v:.d$}");
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_string()
    } else {
        s
    }
}

/// Decade exponent range helper: floor/ceil of log10 with a 1e-9 tolerance.
fn log_floor(v: f64) -> i32 {
    (v.log10() + 1e-9).floor() as i32
}
fn log_ceil(v: f64) -> i32 {
    (v.log10() - 1e-9).ceil() as i32
}

/// Positive range widened outwards to whole decades (at least one decade).
/// `min` and `max` must be finite and positive.
pub(crate) fn loose_log_range(min: f64, max: f64) -> (f64, f64) {
    let lo = log_floor(min).clamp(-300, 300);
    let mut hi = log_ceil(max).clamp(-300, 300);
    if hi <= lo {
        hi = lo + 1;
    }
    (decade(lo), decade(hi))
}

/// 10^k, correctly rounded for |k| <= 22.
fn decade(k: i32) -> f64 {
    if k >= 0 { pow10(k) } else { 1.0 / pow10(-k) }
}

/// Label for `m × 10^k` on a log axis: plain when `plain`, else `10^k` or `m×10^k`.
fn log_label(m: i64, k: i32, plain: bool) -> NumLabel {
    if plain {
        return sig_label(m as f64 * decade(k), 3);
    }
    NumLabel {
        text: if m == 1 {
            "10".to_string()
        } else {
            format!("{m}×10")
        },
        sup: Some(k.to_string()),
        suffix: String::new(),
    }
}

/// Ticks for a log10 axis on `[min, max]` (both positive): labelled decades (every n-th decade
/// when there are more than `target`), or 1-2-5 multiples when fewer than two decades fall in
/// the range, or plain linear ticks for very narrow ranges. Also returns unlabelled minor tick
/// values (2..9 × 10^k when at most 6 decades are shown, skipped decades otherwise).
pub(crate) fn log_ticks(min: f64, max: f64, target: usize) -> (Vec<Tick>, Vec<f64>) {
    if !(min > 0.0 && usable(min, max)) {
        return (Vec::new(), Vec::new());
    }
    let inside = |v: f64| v >= min * (1.0 - 1e-9) && v <= max * (1.0 + 1e-9);
    let d0 = log_ceil(min).clamp(-300, 300);
    let d1 = log_floor(max).clamp(-300, 300);
    let span = max.log10() - min.log10();
    let plain_ok = |lo: f64, hi: f64| lo >= 1e-3 && hi < 1e5;
    let mut minor = Vec::new();
    let minors_2_to_9 = |minor: &mut Vec<f64>| {
        for k in (min.log10().floor() as i32)..=(max.log10().ceil() as i32) {
            for m in 2..=9 {
                let v = m as f64 * decade(k);
                if inside(v) {
                    minor.push(v);
                }
            }
        }
    };
    if d1 - d0 >= 1 {
        let n = (d1 - d0 + 1) as usize;
        let stride = n.div_ceil(target.max(2)) as i32;
        let plain = plain_ok(decade(d0), decade(d1));
        let mut ticks = Vec::new();
        for k in d0..=d1 {
            if k.rem_euclid(stride) == 0 {
                ticks.push(Tick {
                    value: decade(k),
                    label: log_label(1, k, plain),
                });
            } else {
                minor.push(decade(k));
            }
        }
        if span <= 6.0 {
            minors_2_to_9(&mut minor);
        }
        return (ticks, minor);
    }
    // Fewer than two decades: use 1, 2, 5 multiples.
    let mut cands = Vec::new();
    for k in (log_floor(min) - 1)..=(log_ceil(max) + 1) {
        for m in [1, 2, 5] {
            let v = m as f64 * decade(k);
            if inside(v) {
                cands.push((m, k, v));
            }
        }
    }
    if cands.len() >= 2 {
        let plain = plain_ok(cands[0].2, cands[cands.len() - 1].2);
        let ticks = cands
            .iter()
            .map(|&(m, k, v)| Tick {
                value: v,
                label: log_label(m, k, plain),
            })
            .collect::<Vec<_>>();
        minors_2_to_9(&mut minor);
        minor.retain(|v| !cands.iter().any(|c| (c.2 - v).abs() <= 1e-9 * v));
        return (ticks, minor);
    }
    (linear_ticks(min, max, target.min(5)), minor)
}

/// Formats `v` with `sig` significant digits (1..=17), trailing zeros removed: plain decimals
/// for magnitudes in [1e-3, 1e6), otherwise `1.23e-7` style. Non-finite input gives `"n/a"`.
///
/// ```
/// assert_eq!(flapstack::plot::format_sig(0.1 + 0.2, 3), "0.3");
/// assert_eq!(flapstack::plot::format_sig(1234.567, 3), "1230");
/// assert_eq!(flapstack::plot::format_sig(2.5e-7, 3), "2.5e-7");
/// ```
pub fn format_sig(v: f64, sig: usize) -> String {
    let l = sig_label(v, sig);
    match l.sup {
        Some(e) => format!("{}e{}", l.text.trim_end_matches("×10"), e),
        None => l.text,
    }
}

/// Like [`format_sig`] but with the exponent as a superscript (`2.5×10^-7`).
pub(crate) fn sig_label(v: f64, sig: usize) -> NumLabel {
    if !v.is_finite() {
        return NumLabel::plain("n/a");
    }
    if v == 0.0 {
        return NumLabel::plain("0");
    }
    let sig = sig.clamp(1, 17);
    // Rust's `{:e}` formatting rounds correctly; read the decimal exponent from it.
    let e_form = format!("{:.*e}", sig - 1, v);
    let (mant, exp) = e_form.split_once('e').unwrap_or((&e_form, "0"));
    let exp: i32 = exp.parse().unwrap_or(0);
    if (-3..6).contains(&exp) {
        let d = (sig as i32 - 1 - exp).max(0) as usize;
        // The rounded value, so that 1234.567 at 3 digits prints as 1230.
        let rounded: f64 = e_form.parse().unwrap_or(v);
        NumLabel::plain(trim_zeros(&fixed(rounded, d)))
    } else {
        NumLabel {
            text: format!("{}×10", trim_zeros(mant)),
            sup: Some(exp.to_string()),
            suffix: String::new(),
        }
    }
}

/// Removes trailing zeros after a decimal point ("0.300" -> "0.3", "2.0" -> "2").
fn trim_zeros(s: &str) -> String {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn labels(ticks: &[Tick]) -> Vec<String> {
        ticks.iter().map(|t| t.label.flat()).collect()
    }

    fn values(ticks: &[Tick]) -> Vec<f64> {
        ticks.iter().map(|t| t.value).collect()
    }

    // Expected steps below follow Heckbert's nice-number rule (Graphics Gems, 1990):
    // raw = span / target, mantissa < 1.5 -> 1, < 3 -> 2, < 7 -> 5, else 10.

    #[test]
    fn unit_range_into_tenths_or_fifths() {
        // span 1, target 5: raw 0.2 -> step 0.2.
        assert_eq!(nice_ticks(0.0, 1.0, 5), vec![0.0, 0.2, 0.4, 0.6, 0.8, 1.0]);
        // target 10: raw 0.1 -> step 0.1, and 0.3 is printed as 0.3, not 0.30000000000000004.
        let t = linear_ticks(0.0, 1.0, 10);
        assert_eq!(t.len(), 11);
        assert_eq!(t[3].value, 0.3);
        assert_eq!(t[3].label.flat(), "0.3");
        assert_eq!(t[7].label.flat(), "0.7");
    }

    #[test]
    fn range_to_0_37_uses_0_05_steps() {
        // raw = 0.37 / 7 = 0.0529 -> mantissa 5.29 -> 5 -> step 0.05.
        let t = linear_ticks(0.0, 0.37, 7);
        assert_eq!(
            labels(&t),
            [
                "0.00", "0.05", "0.10", "0.15", "0.20", "0.25", "0.30", "0.35"
            ]
        );
        let (lo, hi, t) = loose_linear(0.0, 0.37, 7);
        assert_eq!((lo, hi), (0.0, 0.4));
        assert_eq!(t.len(), 9);
        assert_eq!(t[8].label.flat(), "0.40");
    }

    #[test]
    fn tiny_range_uses_common_exponent() {
        // 1e-5..3e-5, target 4: raw 5e-6 -> step 5e-6; magnitudes < 1e-3 -> ×10^-5 labels.
        let t = linear_ticks(1e-5, 3e-5, 4);
        assert_eq!(t.len(), 5);
        assert!((t[1].value - 1.5e-5).abs() < 1e-20);
        assert_eq!(
            labels(&t),
            [
                "1.0×10^-5",
                "1.5×10^-5",
                "2.0×10^-5",
                "2.5×10^-5",
                "3.0×10^-5"
            ]
        );
    }

    #[test]
    fn negative_range() {
        // span 3.5, target 4: raw 0.875 -> mantissa 8.75 -> 10^0 -> step 1: -3, -2, -1 inside.
        let t = linear_ticks(-3.7, -0.2, 4);
        assert_eq!(values(&t), vec![-3.0, -2.0, -1.0]);
        assert_eq!(labels(&t), ["-3", "-2", "-1"]);
        let (lo, hi, _) = loose_linear(-3.7, -0.2, 4);
        assert_eq!((lo, hi), (-4.0, 0.0));
        // Symmetric range: -0.0 must not appear as "-0.0".
        let t = linear_ticks(-0.5, 0.5, 5);
        assert_eq!(labels(&t), ["-0.4", "-0.2", "0.0", "0.2", "0.4"]);
    }

    #[test]
    fn large_values_use_common_exponent() {
        // 0..3e6, target 3: raw 1e6 -> step 1e6; amax 3e6 >= 1e6 -> ×10^6.
        let t = linear_ticks(0.0, 3e6, 3);
        assert_eq!(labels(&t), ["0", "1×10^6", "2×10^6", "3×10^6"]);
        // Offsets far from zero keep full precision: 1000.0..1000.5.
        let t = linear_ticks(1000.0, 1000.5, 5);
        assert_eq!(
            labels(&t),
            ["1000.0", "1000.1", "1000.2", "1000.3", "1000.4", "1000.5"]
        );
    }

    #[test]
    fn degenerate_and_invalid_ranges() {
        assert_eq!(pad_degenerate(2.0, 2.0), (1.8, 2.2));
        assert_eq!(pad_degenerate(0.0, 0.0), (-1.0, 1.0));
        assert!(nice_ticks(f64::NAN, 1.0, 5).is_empty());
        assert!(nice_ticks(2.0, 1.0, 5).is_empty());
        assert_eq!(nice_ticks(3.0, 3.0, 5), vec![3.0]);
    }

    #[test]
    fn log_decades_for_jam_probabilities() {
        // 1e-7..1: 8 decades, target 8 -> every decade labelled as a power of ten.
        let (t, minor) = log_ticks(1e-7, 1.0, 8);
        assert_eq!(t.len(), 8);
        assert_eq!(t[0].value, 1e-7);
        assert_eq!(t[7].value, 1.0);
        assert_eq!(t[0].label.flat(), "10^-7");
        assert_eq!(t[7].label.flat(), "10^0");
        // More than 6 decades: no 2..9 minors, and no skipped decades either.
        assert!(minor.is_empty());
        // target 4 -> stride 2: even exponents labelled, odd ones become minor ticks.
        let (t, minor) = log_ticks(1e-7, 1.0, 4);
        assert_eq!(labels(&t), ["10^-6", "10^-4", "10^-2", "10^0"]);
        assert_eq!(minor.len(), 4);
        // 1..1000 is printed plainly, with 2..9 minors in each of 3 decades (24 values).
        let (t, minor) = log_ticks(1.0, 1000.0, 8);
        assert_eq!(labels(&t), ["1", "10", "100", "1000"]);
        assert_eq!(minor.len(), 24);
    }

    #[test]
    fn log_sub_decade_ranges() {
        // 2..50 holds 2, 5, 10, 20, 50.
        let (t, _) = log_ticks(2.0, 50.0, 8);
        assert_eq!(labels(&t), ["2", "5", "10", "20", "50"]);
        // 2..4 holds only 2 of the 1-2-5 values: fall back to linear ticks (step 0.5).
        let (t, _) = log_ticks(2.0, 4.0, 8);
        assert_eq!(values(&t), vec![2.0, 2.5, 3.0, 3.5, 4.0]);
        assert_eq!(loose_log_range(3e-7, 0.02), (1e-7, 0.1));
        assert_eq!(loose_log_range(2.0, 8.0), (1.0, 10.0));
    }

    #[test]
    fn significant_digit_formatting() {
        assert_eq!(format_sig(0.1 + 0.2, 3), "0.3");
        assert_eq!(format_sig(1234.567, 3), "1230");
        assert_eq!(format_sig(1234.567, 6), "1234.57");
        assert_eq!(format_sig(-0.012_345, 2), "-0.012");
        assert_eq!(format_sig(2.5e-7, 3), "2.5e-7");
        assert_eq!(format_sig(3.0e9, 2), "3e9");
        assert_eq!(format_sig(0.0, 3), "0");
        assert_eq!(format_sig(999.96, 3), "1000");
        assert_eq!(format_sig(f64::NAN, 3), "n/a");
        assert_eq!(sig_label(2.5e-7, 3).flat(), "2.5×10^-7");
    }
}
