//! The allocation as a separable program: minimise sum_i cost_i(x_i) over x_i in [lo_i, hi_i]
//! subject to sum_i g_mi x_i^2 <= r_m for every target m (a linearised variance limit: the
//! sigmas of the inputs are proportional to their tolerance values, so a measure's RSS
//! variance is a sum of g x^2). Solved through its Lagrange dual by coordinate ascent on the
//! multipliers: for fixed multipliers each x_i minimises cost_i(x) + (sum_m lambda_m g_mi) x^2
//! alone ([`CostModel::argmin`]); each multiplier in turn is set by bisection so its
//! constraint holds with equality (or is 0 when it holds without). With convex costs this is
//! the KKT point, the multipliers the prices of the targets (d cost / d r_m).

use super::cost::CostModel;

/// One variance limit: sum_i g[i] x_i^2 <= rhs.
#[derive(Debug, Clone, PartialEq)]
pub struct Limit {
    /// Coefficient per variable (>= 0).
    pub g: Vec<f64>,
    /// Right-hand side.
    pub rhs: f64,
}

impl Limit {
    /// sum_i g_i x_i^2.
    pub fn value(&self, x: &[f64]) -> f64 {
        self.g.iter().zip(x).map(|(g, x)| g * x * x).sum()
    }
}

/// The solution: values and the multiplier of each limit.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// The values.
    pub x: Vec<f64>,
    /// One multiplier per limit (0: not binding).
    pub lambda: Vec<f64>,
}

/// Why no values meet the limits: limit `index` is broken even with every variable at its
/// lower bound (its value there `at_min` against `rhs`).
#[derive(Debug, Clone, PartialEq)]
pub struct Infeasible {
    /// Index of the limit.
    pub index: usize,
    /// sum_i g_i lo_i^2.
    pub at_min: f64,
}

/// Minimise sum cost_i(x_i) over `[lo, hi]` under `limits`.
pub fn solve(
    costs: &[CostModel],
    lo: &[f64],
    hi: &[f64],
    limits: &[Limit],
) -> Result<Solution, Infeasible> {
    let n = costs.len();
    for (index, l) in limits.iter().enumerate() {
        let at_min = l.value(lo);
        if at_min > l.rhs {
            return Err(Infeasible { index, at_min });
        }
    }
    let mut lambda = vec![0.0; limits.len()];
    let mut big = vec![0.0; n];
    let xs = |big: &[f64]| -> Vec<f64> {
        (0..n)
            .map(|i| costs[i].argmin(big[i], lo[i], hi[i]))
            .collect()
    };
    for _sweep in 0..2000 {
        let mut change = 0.0f64;
        for m in 0..limits.len() {
            let l = &limits[m];
            // The others' share of each variable's multiplier.
            let base: Vec<f64> = (0..n).map(|i| big_without(limits, &lambda, m, i)).collect();
            let value_at = |lam: f64| -> f64 {
                (0..n)
                    .map(|i| {
                        let x = costs[i].argmin(base[i] + lam * l.g[i], lo[i], hi[i]);
                        l.g[i] * x * x
                    })
                    .sum()
            };
            let tol = 1e-12 * l.rhs.abs().max(f64::MIN_POSITIVE);
            let new = if value_at(0.0) <= l.rhs + tol {
                0.0
            } else {
                let mut up = lambda[m].max(1e-300);
                let mut guard = 0;
                while value_at(up) > l.rhs && guard < 4000 {
                    up *= 4.0;
                    guard += 1;
                }
                let mut down = 0.0;
                for _ in 0..300 {
                    let mid = if down > 0.0 {
                        (down * up).sqrt()
                    } else {
                        0.5 * up
                    };
                    if mid <= down || mid >= up {
                        break;
                    }
                    if value_at(mid) > l.rhs {
                        down = mid
                    } else {
                        up = mid
                    }
                    if up - down <= 1e-14 * up {
                        break;
                    }
                }
                // The upper end meets the limit.
                up
            };
            let old = lambda[m];
            let scale = new.abs().max(old.abs());
            if scale > 0.0 {
                change = change.max((new - old).abs() / scale);
            }
            lambda[m] = new;
        }
        if change < 1e-10 {
            break;
        }
    }
    for (i, b) in big.iter_mut().enumerate() {
        *b = limits
            .iter()
            .zip(&lambda)
            .map(|(l, lam)| lam * l.g[i])
            .sum();
    }
    Ok(Solution {
        x: xs(&big),
        lambda,
    })
}

/// sum over limits k != m of lambda_k g_ki.
fn big_without(limits: &[Limit], lambda: &[f64], m: usize, i: usize) -> f64 {
    limits
        .iter()
        .zip(lambda)
        .enumerate()
        .filter(|(k, _)| *k != m)
        .map(|(_, (l, lam))| lam * l.g[i])
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn recip(b: f64) -> CostModel {
        CostModel::Reciprocal { a: 0.0, b }
    }

    #[test]
    fn one_rss_limit_with_reciprocal_costs_is_the_closed_form() {
        // min sum b_i / t_i s.t. sum a_i^2 t_i^2 = T^2: t_i = k (b_i / a_i^2)^(1/3) with k from
        // the constraint.
        let b: [f64; 4] = [1.0, 2.0, 0.5, 4.0];
        let a: [f64; 4] = [1.0, 1.0, 2.0, 0.5];
        let t_rss = 0.3;
        let shape: Vec<f64> = (0..4).map(|i| (b[i] / (a[i] * a[i])).cbrt()).collect();
        let s: f64 = (0..4).map(|i| a[i] * a[i] * shape[i] * shape[i]).sum();
        let k = t_rss / s.sqrt();
        let costs: Vec<CostModel> = b.iter().map(|&b| recip(b)).collect();
        let limits = [Limit {
            g: a.iter().map(|a| a * a).collect(),
            rhs: t_rss * t_rss,
        }];
        let sol = solve(&costs, &[1e-6; 4], &[10.0; 4], &limits).unwrap();
        for i in 0..4 {
            let want = k * shape[i];
            assert!(
                (sol.x[i] - want).abs() < 1e-9 * want,
                "{i}: {} vs {want}",
                sol.x[i]
            );
        }
        // The multiplier is the price: d cost / d rhs, by a finite difference of the optimum.
        let cost = |x: &[f64]| -> f64 { x.iter().zip(&b).map(|(x, b)| b / x).sum() };
        let h = 1e-6;
        let mut l2 = limits.clone();
        l2[0].rhs += h;
        let s2 = solve(&costs, &[1e-6; 4], &[10.0; 4], &l2).unwrap();
        let dcost = (cost(&sol.x) - cost(&s2.x)) / h;
        assert!(
            (dcost - sol.lambda[0]).abs() < 1e-4 * dcost,
            "{dcost} vs {}",
            sol.lambda[0]
        );
    }

    #[test]
    fn bounds_bind_and_the_rest_share_what_is_left() {
        // Variable 0 would take 0.2 alone but its upper bound is 0.05; the others then share
        // the rest of the variance by the closed form over them.
        let costs = [recip(1.0), recip(1.0), recip(1.0)];
        let limits = [Limit {
            g: vec![1.0, 1.0, 1.0],
            rhs: 0.09,
        }];
        let sol = solve(&costs, &[0.001; 3], &[0.05, 1.0, 1.0], &limits).unwrap();
        assert_eq!(sol.x[0], 0.05);
        let rest = ((0.09 - 0.05f64 * 0.05) / 2.0).sqrt();
        assert!((sol.x[1] - rest).abs() < 1e-9 && (sol.x[2] - rest).abs() < 1e-9);
        // A variable in no limit takes its upper bound (the cheapest).
        let limits = [Limit {
            g: vec![1.0, 0.0, 1.0],
            rhs: 0.02,
        }];
        let sol = solve(&costs, &[0.001; 3], &[1.0; 3], &limits).unwrap();
        assert_eq!(sol.x[1], 1.0);
        assert!((sol.x[0] - 0.1).abs() < 1e-9);
    }

    #[test]
    fn two_limits_meet_at_their_kkt_point() {
        // Limit 0 on x0, x1; limit 1 on x1, x2. Checked against the stationarity conditions.
        let costs = [recip(1.0), recip(3.0), recip(2.0)];
        let limits = [
            Limit {
                g: vec![1.0, 1.0, 0.0],
                rhs: 0.01,
            },
            Limit {
                g: vec![0.0, 4.0, 1.0],
                rhs: 0.02,
            },
        ];
        let s = solve(&costs, &[1e-4; 3], &[1.0; 3], &limits).unwrap();
        for (l, lam) in limits.iter().zip(&s.lambda) {
            assert!(*lam > 0.0);
            assert!((l.value(&s.x) - l.rhs).abs() < 1e-9 * l.rhs);
        }
        let b = [1.0, 3.0, 2.0];
        for i in 0..3 {
            let big: f64 = limits.iter().zip(&s.lambda).map(|(l, m)| m * l.g[i]).sum();
            // -b/x^2 + 2 big x = 0.
            let r = -b[i] / (s.x[i] * s.x[i]) + 2.0 * big * s.x[i];
            assert!(r.abs() < 1e-6 * b[i] / (s.x[i] * s.x[i]), "{i}: {r}");
        }
    }

    #[test]
    fn a_limit_broken_at_the_lower_bounds_is_infeasible() {
        let costs = [recip(1.0), recip(1.0)];
        let limits = [Limit {
            g: vec![1.0, 1.0],
            rhs: 0.01,
        }];
        let e = solve(&costs, &[0.1, 0.1], &[1.0, 1.0], &limits).unwrap_err();
        assert_eq!(e.index, 0);
        assert!((e.at_min - 0.02).abs() < 1e-15);
    }
}
