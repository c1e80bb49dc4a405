//! Bins of histograms drawn from a run's summaries rather than from every sample, reshaped for
//! the eye with every bar's area kept: sparse tails spread into one bar
//! ([`spread_sparse_tails`]) and bins too narrow to see merged with their neighbours
//! ([`merge_narrow_bins`]).

/// Spreads the sparse tails of a histogram whose counts come in whole quanta, as one drawn
/// from a quantile sketch is (each quantile carries the same share of the samples).
///
/// A tail is the run of bins at either end holding at most two quanta each (the smallest count
/// above zero is the quantum). Where a tail has an empty bin, the bins from the end through
/// its innermost empty one become one bar of their total count, so no bar of a quantum or two
/// stands apart from the body with a gap beside it; a tail without an empty bin stays as it is.
/// `edges` has one more entry than `counts`; anything else is returned unchanged. Returns
/// (edges, counts); the total count is kept.
pub fn spread_sparse_tails(edges: &[f64], counts: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let n = counts.len();
    let unchanged = || (edges.to_vec(), counts.to_vec());
    if edges.len() != n + 1 || n < 3 || counts.iter().any(|c| !c.is_finite() || *c < 0.0) {
        return unchanged();
    }
    let quantum = counts
        .iter()
        .copied()
        .filter(|&c| c > 0.0)
        .fold(f64::INFINITY, f64::min);
    if !quantum.is_finite() {
        return unchanged();
    }
    // Two quanta, with room for counts rounded from fractional quanta.
    let sparse = |c: f64| c <= 2.5 * quantum;
    let (Some(first_body), Some(last_body)) = (
        counts.iter().position(|&c| !sparse(c)),
        counts.iter().rposition(|&c| !sparse(c)),
    ) else {
        return unchanged();
    };
    // Bins [0, lo) and [hi, n) become one bar each.
    let lo = counts[..first_body]
        .iter()
        .rposition(|&c| c == 0.0)
        .map_or(0, |i| i + 1);
    let hi = counts[last_body + 1..]
        .iter()
        .position(|&c| c == 0.0)
        .map_or(n, |i| last_body + 1 + i);
    let mut e = vec![edges[0]];
    let mut c = Vec::with_capacity(n);
    if lo > 0 {
        e.push(edges[lo]);
        c.push(counts[..lo].iter().sum());
    }
    for i in lo..hi {
        e.push(edges[i + 1]);
        c.push(counts[i]);
    }
    if hi < n {
        e.push(edges[n]);
        c.push(counts[hi..].iter().sum());
    }
    (e, c)
}

/// Merges bins narrower than `min_width` with their neighbours: from the left, each bar takes
/// bins until it is at least `min_width` wide; a last bar left narrower joins the one before.
/// `masses` are the bins' contents (counts or probabilities, summed when merged); `edges` has
/// one more entry than `masses`, and anything else is returned unchanged. Returns (edges,
/// masses).
pub fn merge_narrow_bins(edges: &[f64], masses: &[f64], min_width: f64) -> (Vec<f64>, Vec<f64>) {
    if edges.len() != masses.len() + 1
        || masses.is_empty()
        || min_width.is_nan()
        || min_width <= 0.0
    {
        return (edges.to_vec(), masses.to_vec());
    }
    let mut e = vec![edges[0]];
    let mut m: Vec<f64> = Vec::new();
    let mut acc = 0.0;
    for (i, &v) in masses.iter().enumerate() {
        acc += v;
        if edges[i + 1] - e[e.len() - 1] >= min_width {
            e.push(edges[i + 1]);
            m.push(acc);
            acc = 0.0;
        }
    }
    let end = edges[masses.len()];
    if e[e.len() - 1] < end {
        // The last bins are narrower together than `min_width`: they join the bar before.
        match m.last_mut() {
            Some(last) => {
                *last += acc;
                if let Some(x) = e.last_mut() {
                    *x = end;
                }
            }
            None => {
                e.push(end);
                m.push(acc);
            }
        }
    }
    (e, m)
}
