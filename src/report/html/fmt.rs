//! Number formatting for the report: significant digits, fixed decimals, probabilities,
//! PPM, percentages, counts and durations; every helper writes "n/a" for non-finite input.

use crate::plot::format_sig;

/// Text for a value that cannot be shown.
pub(super) const NA: &str = "n/a";
/// Text for a value that does not apply (no limit).
pub(super) const DASH: &str = "–";

const SUPERSCRIPT: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];

/// An exponent as superscript characters (`-7` -> `⁻⁷`).
fn superscript(e: &str) -> String {
    e.chars()
        .map(|c| match c {
            '-' => '⁻',
            '+' => '⁺',
            d => d.to_digit(10).map_or(d, |k| SUPERSCRIPT[k as usize]),
        })
        .collect()
}

/// `1.50` -> `1.5`, `2.000` -> `2`.
fn trim_zeros(s: &str) -> &str {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.')
    } else {
        s
    }
}

/// `digits` significant digits, trailing zeros removed: plain decimals for magnitudes in
/// [1e-3, 1e6), else `2.5×10⁻⁷`.
pub(super) fn sig(v: f64, digits: usize) -> String {
    if !v.is_finite() {
        return NA.to_string();
    }
    let s = format_sig(v, digits);
    match s.split_once('e') {
        Some((m, e)) => format!("{m}×10{}", superscript(e)),
        None => s,
    }
}

/// Fixed `decimals` (at most 12); never `-0.00`.
pub(super) fn fixed(v: f64, decimals: usize) -> String {
    if !v.is_finite() {
        return NA.to_string();
    }
    let s = format!("{:.*}", decimals.min(12), v);
    match s.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
        _ => s,
    }
}

/// With an explicit sign: `+0.45`, `-1.20`.
pub(super) fn signed(v: f64, decimals: usize) -> String {
    let s = fixed(v, decimals);
    if s == NA || s.starts_with('-') || s.trim_start_matches(['0', '.']).is_empty() {
        s
    } else {
        format!("+{s}")
    }
}

/// Decimals that show a spread `sigma` with three significant digits (0..=9); without a
/// spread, those that show `typical` with four (0..=6), else 4.
pub(super) fn decimals_for(sigma: f64, typical: f64) -> usize {
    let s = sigma.abs();
    if s.is_finite() && s > 0.0 {
        return (2.0 - s.log10().floor()).clamp(0.0, 9.0) as usize;
    }
    let t = typical.abs();
    if t.is_finite() && t > 0.0 {
        return (3.0 - t.log10().floor()).clamp(0.0, 6.0) as usize;
    }
    4
}

/// A rate: grouped digits below a million (`20 000`), else `3.2×10⁶`.
pub(super) fn rate(v: f64) -> String {
    if (0.0..1e6).contains(&v) {
        let r: f64 = sig(v, 3).parse().unwrap_or(v);
        count(r.round() as u64)
    } else {
        sig(v, 3)
    }
}

/// A share of variance 0..1: `16.4 %`, `9.0 %`, `0.25 %`, `< 0.01 %`.
pub(super) fn share(v: f64) -> String {
    let pc = v * 100.0;
    if !pc.is_finite() {
        NA.to_string()
    } else if pc >= 1.0 {
        format!("{} %", fixed(pc, 1))
    } else if pc >= 0.01 {
        format!("{} %", fixed(pc, 2))
    } else if pc > 0.0 {
        "< 0.01 %".to_string()
    } else {
        "0 %".to_string()
    }
}

/// A capability index: 2 decimals below 100 in magnitude, 3 significant digits above.
pub(super) fn index(v: f64) -> String {
    if v.is_finite() && v.abs() >= 100.0 {
        sig(v, 3)
    } else {
        fixed(v, 2)
    }
}

/// `[lo, hi]` with each end formatted by `f`.
pub(super) fn interval(lo: f64, hi: f64, f: fn(f64) -> String) -> String {
    format!("[{}, {}]", f(lo), f(hi))
}

/// Parts per million: `0`, 3 significant digits from 1 up, 2 below, `< 0.001` below
/// 0.001 (a probability below 10⁻⁹ says nothing a reviewer can use).
pub(super) fn ppm(v: f64) -> String {
    if v == 0.0 {
        "0".to_string()
    } else if v.abs() < 1e-3 {
        "< 0.001".to_string()
    } else if v.abs() >= 1.0 {
        sig(v, 3)
    } else {
        sig(v, 2)
    }
}

/// A probability: `0` exactly, 3 significant digits, `1.23×10⁻⁴` below 0.01.
pub(super) fn probability(p: f64) -> String {
    if !p.is_finite() {
        return NA.to_string();
    }
    if p == 0.0 {
        return "0".to_string();
    }
    if p.abs() < 0.01 {
        let s = format!("{p:.2e}");
        let (m, e) = s.split_once('e').unwrap_or((s.as_str(), "0"));
        return format!("{}×10{}", trim_zeros(m), superscript(e));
    }
    sig(p, 3)
}

/// A fraction as a percentage with 3 significant digits: `41.5 %`; below 0.001 %:
/// `< 0.001 %`.
pub(super) fn percent(share: f64) -> String {
    if !share.is_finite() {
        return NA.to_string();
    }
    let pc = share * 100.0;
    if pc != 0.0 && pc.abs() < 1e-3 {
        return "< 0.001 %".to_string();
    }
    format!("{} %", sig(pc, 3))
}

/// An integer with narrow no-break spaces between groups of three digits: `20 000`.
pub(super) fn count(n: u64) -> String {
    let digits = n.to_string();
    let mut out = String::with_capacity(digits.len() + digits.len() / 3 * 3);
    for (i, ch) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            out.push('\u{202f}');
        }
        out.push(ch);
    }
    out
}

/// A duration in s: `850 ms`, `1.23 s`, `2 min 05 s`, `1 h 02 min`.
pub(super) fn duration(s: f64) -> String {
    if !(s.is_finite() && s >= 0.0) {
        return NA.to_string();
    }
    if s < 1.0 {
        format!("{} ms", sig(s * 1e3, 3))
    } else if s < 60.0 {
        format!("{} s", sig(s, 3))
    } else if s < 3600.0 {
        let t = s.round() as u64;
        format!("{} min {:02} s", t / 60, t % 60)
    } else {
        let t = (s / 60.0).round() as u64;
        format!("{} h {:02} min", t / 60, t % 60)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Expected strings are worked by hand from the rules in each doc line.

    #[test]
    fn significant_digits_and_superscript_exponents() {
        assert_eq!(sig(1234.567, 3), "1230");
        assert_eq!(sig(0.000_25, 2), "2.5×10⁻⁴");
        assert_eq!(sig(3.2e6, 2), "3.2×10⁶");
        assert_eq!(sig(0.1 + 0.2, 3), "0.3");
        assert_eq!(sig(f64::NAN, 3), NA);
        assert_eq!(sig(f64::INFINITY, 3), NA);
    }

    #[test]
    fn fixed_decimals_never_negative_zero() {
        assert_eq!(fixed(-0.000_04, 3), "0.000");
        assert_eq!(fixed(-0.0, 2), "0.00");
        assert_eq!(fixed(2.345_67, 2), "2.35");
        assert_eq!(fixed(-1.5, 1), "-1.5");
        assert_eq!(fixed(f64::NEG_INFINITY, 2), NA);
        assert_eq!(signed(0.45, 2), "+0.45");
        assert_eq!(signed(-1.2, 2), "-1.20");
        assert_eq!(signed(0.0, 2), "0.00");
        assert_eq!(signed(f64::NAN, 2), NA);
    }

    #[test]
    fn decimals_follow_the_spread() {
        // sigma 0.0123 -> 0.0123 (4 decimals); 1.5 -> 1.50; 123 -> 123; 0.1 -> 0.100.
        assert_eq!(decimals_for(0.0123, 1.0), 4);
        assert_eq!(decimals_for(1.5, 1.0), 2);
        assert_eq!(decimals_for(123.0, 1.0), 0);
        assert_eq!(decimals_for(0.1, 1.0), 3);
        assert_eq!(decimals_for(1e-15, 1.0), 9);
        // No spread: four significant digits of the value (400 -> 400.0, 0.25 -> 0.2500).
        assert_eq!(decimals_for(0.0, 400.0), 1);
        assert_eq!(decimals_for(0.0, 0.25), 4);
        assert_eq!(decimals_for(f64::NAN, f64::NAN), 4);
    }

    #[test]
    fn indices_ppm_probabilities_and_percentages() {
        assert_eq!(index(1.3349), "1.33");
        assert_eq!(index(-0.456), "-0.46");
        assert_eq!(index(1234.0), "1230");
        assert_eq!(index(f64::NAN), NA);
        assert_eq!(interval(1.21, 1.456, index), "[1.21, 1.46]");
        assert_eq!(ppm(0.0), "0");
        assert_eq!(ppm(1350.2), "1350");
        assert_eq!(ppm(0.0123), "0.012");
        assert_eq!(ppm(1.7e-93), "< 0.001");
        assert_eq!(probability(0.0), "0");
        assert_eq!(probability(1.5e-4), "1.5×10⁻⁴");
        assert_eq!(probability(0.001_234_5), "1.23×10⁻³");
        assert_eq!(probability(0.25), "0.25");
        assert_eq!(probability(f64::NAN), NA);
        assert_eq!(percent(0.415), "41.5 %");
        assert_eq!(percent(0.95), "95 %");
        assert_eq!(percent(1e-7), "< 0.001 %");
        assert_eq!(percent(0.0), "0 %");
    }

    #[test]
    fn counts_and_durations() {
        assert_eq!(count(0), "0");
        assert_eq!(count(999), "999");
        assert_eq!(count(20_000), "20\u{202f}000");
        assert_eq!(count(1_234_567), "1\u{202f}234\u{202f}567");
        assert_eq!(duration(0.85), "850 ms");
        assert_eq!(duration(1.234), "1.23 s");
        assert_eq!(duration(125.0), "2 min 05 s");
        assert_eq!(duration(3720.0), "1 h 02 min");
        assert_eq!(duration(f64::NAN), NA);
        assert_eq!(rate(20_000.0), "20\u{202f}000");
        assert_eq!(rate(123_456.0), "123\u{202f}000");
        assert_eq!(rate(3.2e6), "3.2×10⁶");
        assert_eq!(share(0.164), "16.4 %");
        assert_eq!(share(0.09), "9.0 %");
        assert_eq!(share(0.0025), "0.25 %");
        assert_eq!(share(1e-9), "< 0.01 %");
        assert_eq!(share(f64::NAN), NA);
    }
}
