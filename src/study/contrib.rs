//! Contributions of each tolerance (and variation source, and mating float) to each measure:
//! the HLM runs (every input of a source at its low, median and high value, the others nominal),
//! and from them the linearised sensitivities, the worst-case and RSS stacks and each source's
//! share of the variance. For a linear stack these are exact; the Monte Carlo beside them shows
//! where the model is not linear.

use crate::assembly::Assembly;
use crate::assembly::model::{Effect, Step};

/// One source's effect on every measure.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SourceEffect {
    /// Source name (tolerance, variation or float).
    pub source: String,
    /// Measure values with the source at its low end, per measure (SI).
    pub low: Vec<f64>,
    /// ... at its median (the nominal).
    pub median: Vec<f64>,
    /// ... at its high end.
    pub high: Vec<f64>,
    /// Linearised standard deviation contribution |s| sigma per measure (SI).
    pub sigma: Vec<f64>,
    /// Linearised worst-case half-range |high - low| / 2 per measure (SI).
    pub half_range: Vec<f64>,
}

/// Stacks per measure from the source effects.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Stacks {
    /// Per source, per measure.
    pub sources: Vec<SourceEffect>,
    /// Worst-case half-width per measure: sum of half ranges (SI).
    pub worst_case: Vec<f64>,
    /// RSS sigma per measure: root sum of squared sigma contributions, with the covariance
    /// of every correlated pair (`2 rho_v (a_i s_i) (a_j s_j)`, see
    /// [`crate::assembly::copula::value_correlation`]) (SI).
    pub rss_sigma: Vec<f64>,
}

impl Stacks {
    /// Share of measure `m`'s linearised variance per source, descending: (source index, share).
    pub fn shares(&self, m: usize) -> Vec<(usize, f64)> {
        let total: f64 = self.sources.iter().map(|s| s.sigma[m] * s.sigma[m]).sum();
        let mut v: Vec<(usize, f64)> = self
            .sources
            .iter()
            .enumerate()
            .map(|(i, s)| {
                (
                    i,
                    if total > 0.0 {
                        s.sigma[m] * s.sigma[m] / total
                    } else {
                        0.0
                    },
                )
            })
            .collect();
        v.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        v
    }
}

/// Low / high values and the sigma of one input, for the HLM runs.
fn ends(asm: &Assembly, i: usize) -> (f64, f64, f64) {
    let d = &asm.inputs[i].dist;
    match asm.inputs[i].effect {
        // A float drive is uniform on [0, 1): low and high are its ends.
        Effect::Float { .. } => (0.0, 1.0, d.sigma()),
        _ => {
            let (lo, hi) = d.worst_case();
            (lo, hi, d.sigma())
        }
    }
}

/// How a member's low and high runs turn into its linearised half-range.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Linearise {
    /// `|high - low| / 2`: the secant through both ends (the measures' stacks).
    Secant,
    /// The secant where the output is monotone across the member's range (low and high on
    /// either side of the value at nominal); where it turns back (both on one side: a minimum
    /// or a kink at nominal, as the largest |force| of the actuators has with aligned tracks)
    /// the larger departure `max(|high - median|, |low - median|)`, which the secant would
    /// call zero.
    SecantOrDeparture,
}

/// Run the HLM evaluations of every source. `f(values, out)` evaluates the measures for a full
/// set of input values (the assembly's own evaluation, or a coupled one).
pub fn stacks(asm: &Assembly, outputs: usize, f: impl FnMut(&[f64], &mut [f64])) -> Stacks {
    stacks_with(asm, outputs, Linearise::Secant, f)
}

/// [`stacks`] with the half-range rule `rule` (see [`Linearise`]).
pub fn stacks_with(
    asm: &Assembly,
    outputs: usize,
    rule: Linearise,
    mut f: impl FnMut(&[f64], &mut [f64]),
) -> Stacks {
    let mut scratch = asm.scratch();
    asm.set_nominal(&mut scratch);
    let nominal_values = scratch.values.clone();
    let mut median = vec![0.0; outputs];
    f(&nominal_values, &mut median);
    // Sources in first-appearance order.
    let mut names: Vec<String> = Vec::new();
    for inp in &asm.inputs {
        if !names.contains(&inp.source) {
            names.push(inp.source.clone());
        }
    }
    // Float drives of a disc: the radius drive's low end is the centre; keep the angle drive
    // at its nominal so low/high move along one diameter.
    let angle_drives: Vec<usize> = asm
        .steps
        .iter()
        .filter_map(|s| match s {
            Step::Locate { floats, .. } => Some(floats.iter().flatten().filter_map(|fl| {
                matches!(fl.kind, crate::assembly::model::FloatKind::Disc { .. })
                    .then(|| asm.float_input(fl.first_slot + 1))
                    .flatten()
            })),
            _ => None,
        })
        .flatten()
        .collect();
    let mut sources = Vec::with_capacity(names.len());
    let mut values = nominal_values.clone();
    // The signed linearised contribution a_i s_i of each correlated input, per measure.
    let joint = |i: usize| asm.inputs[i].dist.joint();
    let correlated: Vec<usize> = asm
        .correlations
        .iter()
        .flat_map(|c| c.inputs.iter().copied())
        .chain(
            (0..asm.inputs.len())
                .filter(|&i| joint(i) || (i + 1 < asm.inputs.len() && joint(i + 1))),
        )
        .collect();
    let mut signed: Vec<Vec<f64>> = vec![Vec::new(); asm.inputs.len()];
    for name in names {
        let members: Vec<usize> = (0..asm.inputs.len())
            .filter(|&i| asm.inputs[i].source == name && !angle_drives.contains(&i))
            .collect();
        // HLM table: every member of the source at its low, then its high end.
        let mut low = vec![0.0; outputs];
        let mut high = vec![0.0; outputs];
        for (side, out) in [(0, &mut low), (1, &mut high)] {
            values.copy_from_slice(&nominal_values);
            for &i in &members {
                let (lo, hi, _) = ends(asm, i);
                values[i] = if side == 0 { lo } else { hi };
            }
            f(&values, out);
        }
        // Linearised stacks: each member alone (a position zone's x and y add in quadrature).
        let mut half_range = vec![0.0; outputs];
        let mut var = vec![0.0; outputs];
        let mut lo_out = vec![0.0; outputs];
        let mut hi_out = vec![0.0; outputs];
        for &i in &members {
            let (lo, hi, sd) = ends(asm, i);
            if hi <= lo {
                continue;
            }
            values.copy_from_slice(&nominal_values);
            values[i] = lo;
            f(&values, &mut lo_out);
            values[i] = hi;
            f(&values, &mut hi_out);
            let ratio = sd / (0.5 * (hi - lo));
            for m in 0..outputs {
                let (up, down) = (hi_out[m] - median[m], lo_out[m] - median[m]);
                let h = match rule {
                    Linearise::SecantOrDeparture if up * down > 0.0 => up.abs().max(down.abs()),
                    _ => 0.5 * (hi_out[m] - lo_out[m]).abs(),
                };
                half_range[m] += h;
                var[m] += (h * ratio) * (h * ratio);
            }
            if correlated.contains(&i) {
                signed[i] = (0..outputs)
                    .map(|m| {
                        let h = match rule {
                            Linearise::SecantOrDeparture
                                if (hi_out[m] - median[m]) * (lo_out[m] - median[m]) > 0.0 =>
                            {
                                // No slope at a turn: no covariance to carry.
                                0.0
                            }
                            _ => 0.5 * (hi_out[m] - lo_out[m]),
                        };
                        h * ratio
                    })
                    .collect();
            }
        }
        let sigma: Vec<f64> = var.iter().map(|v| v.sqrt()).collect();
        sources.push(SourceEffect {
            source: name,
            low,
            median: median.clone(),
            high,
            sigma,
            half_range,
        });
    }
    let worst_case = (0..outputs)
        .map(|m| {
            sources
                .iter()
                .map(|s| s.half_range[m])
                .filter(|v| v.is_finite())
                .sum()
        })
        .collect();
    // Correlated pairs add their covariance: 2 rho_v (a_i s_i) (a_j s_j), rho_v the value
    // correlation the Gaussian copula gives the pair (rho itself for normal marginals).
    let mut cross = vec![0.0; outputs];
    for c in &asm.correlations {
        let k = c.inputs.len();
        for i in 0..k {
            for j in i + 1..k {
                let (a, b) = (c.inputs[i], c.inputs[j]);
                let rho = c.matrix[i * k + j];
                if rho == 0.0 || signed[a].is_empty() || signed[b].is_empty() {
                    continue;
                }
                let r = crate::assembly::copula::value_correlation(
                    &asm.inputs[a].dist,
                    &asm.inputs[b].dist,
                    rho,
                );
                for (m, x) in cross.iter_mut().enumerate() {
                    let t = 2.0 * r * signed[a][m] * signed[b][m];
                    if t.is_finite() {
                        *x += t;
                    }
                }
            }
        }
    }
    // Columns of one tolerance resampled by rows: the data's own correlation (the rows of a
    // joint input's values are aligned with those of the inputs before it in its tolerance).
    let mut rows = false;
    for k in 0..asm.inputs.len() {
        let mut j = k;
        while joint(j) && j > 0 && !signed[k].is_empty() {
            j -= 1;
            rows = true;
            let (Some(a), Some(b)) = (asm.inputs[j].dist.data(), asm.inputs[k].dist.data()) else {
                continue;
            };
            let r = pearson(a, b);
            if signed[j].is_empty() {
                continue;
            }
            for (m, x) in cross.iter_mut().enumerate() {
                let t = 2.0 * r * signed[j][m] * signed[k][m];
                if t.is_finite() {
                    *x += t;
                }
            }
        }
    }
    let rss_sigma = (0..outputs)
        .map(|m| {
            let var = sources
                .iter()
                .map(|s| s.sigma[m] * s.sigma[m])
                .filter(|v| v.is_finite())
                .sum::<f64>();
            if asm.correlations.is_empty() && !rows {
                var.sqrt()
            } else {
                (var + cross[m]).max(0.0).sqrt()
            }
        })
        .collect();
    Stacks {
        sources,
        worst_case,
        rss_sigma,
    }
}

/// The Pearson correlation of two equally long columns (0 when either is constant).
fn pearson(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len()) as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    if saa > 0.0 && sbb > 0.0 {
        sab / (saa * sbb).sqrt()
    } else {
        0.0
    }
}
