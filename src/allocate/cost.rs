//! Cost models of a tolerance value t (in the tolerance's report unit) and the one-dimensional
//! minimisation the allocation's dual solve needs: the t in [lo, hi] that minimises
//! cost(t) + lambda t^2.

/// The cost of a tolerance value t (t in the tolerance's report unit, e.g. mm).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case", tag = "model")]
pub enum CostModel {
    /// a + b / t.
    Reciprocal {
        /// Fixed cost.
        a: f64,
        /// Coefficient, >= 0.
        b: f64,
    },
    /// a + b / t^2.
    ReciprocalSquare {
        /// Fixed cost.
        a: f64,
        /// Coefficient, >= 0.
        b: f64,
    },
    /// a + b exp(-c t).
    Exponential {
        /// Fixed cost.
        a: f64,
        /// Coefficient, >= 0.
        b: f64,
        /// Rate per unit of t, > 0.
        c: f64,
    },
    /// Piecewise linear through (t, cost) points, t increasing; constant beyond the ends.
    Table {
        /// The points.
        points: Vec<(f64, f64)>,
    },
}

impl CostModel {
    /// The model's name as the file writes it.
    pub fn name(&self) -> &'static str {
        match self {
            CostModel::Reciprocal { .. } => "reciprocal",
            CostModel::ReciprocalSquare { .. } => "reciprocal_square",
            CostModel::Exponential { .. } => "exponential",
            CostModel::Table { .. } => "table",
        }
    }

    /// The cost of value `t`.
    pub fn cost(&self, t: f64) -> f64 {
        match self {
            CostModel::Reciprocal { a, b } => a + b / t,
            CostModel::ReciprocalSquare { a, b } => a + b / (t * t),
            CostModel::Exponential { a, b, c } => a + b * (-c * t).exp(),
            CostModel::Table { points } => {
                let (first, last) = (points[0], points[points.len() - 1]);
                if t <= first.0 {
                    return first.1;
                }
                if t >= last.0 {
                    return last.1;
                }
                let k = points.partition_point(|p| p.0 <= t).max(1);
                let (p, q) = (points[k - 1], points[k]);
                p.1 + (q.1 - p.1) * (t - p.0) / (q.0 - p.0)
            }
        }
    }

    /// The t in `[lo, hi]` minimising `cost(t) + lam t^2` (`lam >= 0`): closed forms for the
    /// reciprocal models, bisection of the increasing derivative for the exponential, every
    /// segment's minimum for a table (exact also where the table is not convex).
    pub fn argmin(&self, lam: f64, lo: f64, hi: f64) -> f64 {
        let clamp = |t: f64| t.clamp(lo, hi);
        match self {
            CostModel::Reciprocal { b, .. } | CostModel::ReciprocalSquare { b, .. }
                if lam <= 0.0 =>
            {
                if *b > 0.0 {
                    hi
                } else {
                    lo
                }
            }
            // d/dt (b/t + lam t^2) = -b/t^2 + 2 lam t = 0.
            CostModel::Reciprocal { b, .. } => clamp((b / (2.0 * lam)).cbrt()),
            // d/dt (b/t^2 + lam t^2) = -2b/t^3 + 2 lam t = 0.
            CostModel::ReciprocalSquare { b, .. } => clamp((b / lam).sqrt().sqrt()),
            CostModel::Exponential { b, c, .. } => {
                let d = |t: f64| -b * c * (-c * t).exp() + 2.0 * lam * t;
                if d(lo) >= 0.0 {
                    return lo;
                }
                if d(hi) <= 0.0 {
                    return hi;
                }
                let (mut a, mut z) = (lo, hi);
                for _ in 0..200 {
                    let m = 0.5 * (a + z);
                    if m <= a || m >= z {
                        break;
                    }
                    if d(m) < 0.0 { a = m } else { z = m }
                }
                0.5 * (a + z)
            }
            CostModel::Table { points } => {
                let f = |t: f64| self.cost(t) + lam * t * t;
                let mut cands = vec![lo, hi];
                for w in points.windows(2) {
                    let (p, q) = (w[0], w[1]);
                    if q.0 > lo && p.0 < hi {
                        cands.push(clamp(p.0));
                        cands.push(clamp(q.0));
                        let s = (q.1 - p.1) / (q.0 - p.0);
                        if lam > 0.0 {
                            cands.push(clamp((-s / (2.0 * lam)).clamp(p.0, q.0)));
                        }
                    }
                }
                // The smallest objective; ties to the largest t (the cheaper tolerance to make).
                let mut best = hi;
                let mut fb = f(hi);
                for t in cands {
                    let ft = f(t);
                    if ft < fb || (ft == fb && t > best) {
                        best = t;
                        fb = ft;
                    }
                }
                best
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The brute-force minimum of cost + lam t^2 on a fine grid.
    fn brute(m: &CostModel, lam: f64, lo: f64, hi: f64) -> f64 {
        let n = 200_000;
        (0..=n)
            .map(|k| lo + (hi - lo) * k as f64 / n as f64)
            .min_by(|a, b| (m.cost(*a) + lam * a * a).total_cmp(&(m.cost(*b) + lam * b * b)))
            .unwrap()
    }

    #[test]
    fn argmin_agrees_with_a_grid_search() {
        let models = [
            CostModel::Reciprocal { a: 1.0, b: 2.0 },
            CostModel::ReciprocalSquare { a: 0.0, b: 0.3 },
            CostModel::Exponential {
                a: 0.5,
                b: 10.0,
                c: 20.0,
            },
            CostModel::Table {
                points: vec![(0.01, 50.0), (0.05, 12.0), (0.1, 8.0), (0.3, 7.5)],
            },
        ];
        for m in &models {
            for lam in [0.0, 10.0, 1e3, 1e5] {
                let (lo, hi) = (0.02, 0.25);
                let t = m.argmin(lam, lo, hi);
                let g = brute(m, lam, lo, hi);
                let f = |t: f64| m.cost(t) + lam * t * t;
                assert!(
                    f(t) <= f(g) + 1e-9 * f(g).abs().max(1.0),
                    "{m:?} lam {lam}: {t} ({}) vs grid {g} ({})",
                    f(t),
                    f(g)
                );
            }
        }
    }

    #[test]
    fn a_table_interpolates_between_its_points() {
        let m = CostModel::Table {
            points: vec![(1.0, 10.0), (2.0, 4.0), (4.0, 2.0)],
        };
        assert_eq!(m.cost(0.5), 10.0);
        assert_eq!(m.cost(1.5), 7.0);
        assert_eq!(m.cost(3.0), 3.0);
        assert_eq!(m.cost(9.0), 2.0);
    }
}
