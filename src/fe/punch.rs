//! A Nastran DMIG punch writer: large field, IFO 6 (symmetric), TIN 2 (real double), the
//! lower triangle in the order of the labels, as `EXTSEOUT(DMIGPCH)` punches a condensed
//! matrix. Pure: returns the text.

/// A value as a 16-column large-field real: ten significant digits and a D exponent.
pub fn real16(v: f64) -> String {
    let digits = if v != 0.0 && v.abs().log10().abs() >= 99.0 {
        8
    } else {
        9
    };
    let s = format!("{v:.digits$E}");
    let (mant, exp) = s.split_once('E').expect("exponent form");
    let e: i32 = exp.parse().expect("exponent");
    let sign = if e < 0 { '-' } else { '+' };
    format!("{:>16}", format!("{mant}D{sign}{:02}", e.abs()))
}

/// The punch text of a symmetric matrix `k` over `labels` (grid, component): comment cards
/// (`$ ` and each line), the header card, then one column card per label with the entries
/// on and below the diagonal. Entries whose magnitude is below `drop_below` times the
/// largest diagonal are not punched (round-off of exact zeros).
pub fn punch(
    name: &str,
    labels: &[(u32, u8)],
    k: &[Vec<f64>],
    comments: &[String],
    drop_below: f64,
) -> String {
    let mut out = String::new();
    for c in comments {
        out.push_str(format!("$ {c}").trim_end());
        out.push('\n');
    }
    out.push_str(&format!(
        "DMIG    {name:<8}       0       6       2       0\n"
    ));
    let diag = (0..labels.len()).fold(0.0f64, |m, i| m.max(k[i][i].abs()));
    for (j, &(gj, cj)) in labels.iter().enumerate() {
        out.push_str(&format!("DMIG*   {name:<16}{gj:>16}{cj:>16}\n"));
        for (i, &(g, c)) in labels.iter().enumerate().skip(j) {
            let v = k[i][j];
            if i != j && v.abs() < drop_below * diag {
                continue;
            }
            out.push_str(&format!("*       {g:>16}{c:>16}{}\n", real16(v)));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reals_fill_sixteen_columns_and_read_back() {
        for v in [
            62925.2,
            -2.261491337e8,
            0.0,
            1.5e-3,
            -7.0e-1,
            1e-120,
            -3.3e150,
        ] {
            let s = real16(v);
            assert_eq!(s.len(), 16, "{s}");
            let back: f64 = s.trim().replace('D', "E").parse().unwrap();
            assert!((back - v).abs() <= 1e-9 * v.abs(), "{v} -> {s}");
        }
        assert_eq!(real16(62925.2), " 6.292520000D+04");
        assert_eq!(real16(-0.0015), "-1.500000000D-03");
    }
}
