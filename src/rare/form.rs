//! FORM: find the design points (most probable failure points) of a limit state
//! in standard normal space, the centres importance sampling needs.
//!
//! One search is the improved HL-RF iteration of Zhang & Der Kiureghian (1997):
//! the HL-RF direction
//! `d = [(∇g·u - g) / |∇g|²] ∇g - u`
//! with an Armijo backtracking line search on the merit function
//! `m(u) = ½|u|² + c|g(u)|`, `c = 2 max(|u|, |u + d|, 1) / |∇g|` (> |u|/|∇g| as the
//! method requires), so that it neither overshoots on curved surfaces nor cycles.
//! Gradients are central finite differences with a fixed step in standard-normal
//! units (`fd_step`, default 1e-4), their `2·dim` evaluations run in parallel
//! (each component independently, no reduction, so results do not depend on the
//! thread count).
//!
//! Several design points: a misalignment whose force grows with its square fails
//! at +θ and at -θ, and at u = 0 such a margin has zero gradient; a jam of either
//! of two actuators has modes in unrelated directions. [`form_from`] starts at the
//! origin, then at given points (failing samples of a pilot run, most probable
//! first: [`importance_sampling`](super::importance_sampling) passes those of a
//! small subset simulation), then at the mirror image -u* of every design point it
//! finds, and (with `axis_starts`, when dim <= `axis_starts_max_dim`) at ±r·e_i on
//! every axis (r = the first beta found, or 1). A start is skipped when it points
//! (within `distinct_angle_deg`) at a design point already known, or when a known
//! design point *explains* it: α·u >= 0.8 β, i.e. it lies beyond 80 % of the way to
//! that point's tangent plane. The second test is what makes pilot starts cheap in
//! many dimensions, where samples of the same failure mode are far apart in angle
//! but all project beyond its plane; only samples of a mode not found yet start a
//! search (at most `max_sample_starts` of them). A search stops as soon as an
//! iterate points at a known design point. Converged end points are kept when the
//! angle between them and every point kept so far exceeds `distinct_angle_deg`.
//! Cost: a search takes about 2·dim + 2 evaluations per iteration, one that rejoins
//! a known point about that in total, so axis starts cost about 4·dim² (hence the
//! dimension cap) and pilot starts 2·dim per mode.

use std::collections::VecDeque;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{LimitState, RareError, eval_margin};

/// Armijo sufficient-decrease constant of the merit line search (Zhang & Der Kiureghian use 0.5).
const ARMIJO: f64 = 0.5;
/// Line-search step halvings before giving up (step 2^-30 ≈ 1e-9).
const MAX_HALVINGS: usize = 30;

/// Options of [`form`]; every field has a documented default (`FormOptions::default()`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct FormOptions {
    /// Maximum HL-RF iterations per start. Default 100.
    pub max_iterations: usize,
    /// Central finite-difference step, in standard-normal units. Default 1e-4.
    pub fd_step: f64,
    /// Convergence on the surface: |margin(u)| <= margin_tolerance · |margin(0)|
    /// (· 1 when margin(0) is 0 or infinite). Default 1e-5.
    pub margin_tolerance: f64,
    /// Convergence in direction: 1 - |cos(u, ∇margin)| <= direction_tolerance. Default 1e-5.
    pub direction_tolerance: f64,
    /// Search more design points after the first (mirror and axis starts). Default true.
    pub multi_start: bool,
    /// With `multi_start`, also start at ±r·e_i on every axis i (2·dim more searches,
    /// each about 2·dim+1 evaluations per iteration) when dim <= `axis_starts_max_dim`.
    /// Default true.
    pub axis_starts: bool,
    /// Largest dimension for which the axis starts are tried (they cost about 4·dim²
    /// evaluations). Default 12.
    pub axis_starts_max_dim: usize,
    /// Most searches started from the given start points (pilot failure samples) that
    /// no known design point explains. Default 16.
    pub max_sample_starts: usize,
    /// Two design points are distinct when the angle between them exceeds this, in degrees. Default 10.
    pub distinct_angle_deg: f64,
    /// An iterate with |u| > beta_max counts as "no failure here" (Φ(-37.5) ≈ 5e-308,
    /// the smallest normal f64). Default 37.5.
    pub beta_max: f64,
    /// Cap on model evaluations over all starts; starts left when it is reached are
    /// skipped and a note says so. Default 20 000.
    pub max_evaluations: u64,
}

impl Default for FormOptions {
    fn default() -> Self {
        Self {
            max_iterations: 100,
            fd_step: 1e-4,
            margin_tolerance: 1e-5,
            direction_tolerance: 1e-5,
            multi_start: true,
            axis_starts: true,
            axis_starts_max_dim: 12,
            max_sample_starts: 16,
            distinct_angle_deg: 10.0,
            beta_max: 37.5,
            max_evaluations: 20_000,
        }
    }
}

impl FormOptions {
    /// Checks every field is in its valid range.
    pub fn validate(&self) -> Result<(), RareError> {
        let bad = |name, value: f64, valid| Err(RareError::InvalidOption { name, value, valid });
        if self.max_iterations == 0 {
            return bad("max_iterations", 0.0, "an integer >= 1, e.g. 100");
        }
        if !(self.fd_step.is_finite() && self.fd_step > 0.0) {
            return bad(
                "fd_step",
                self.fd_step,
                "a finite step > 0 in standard-normal units, e.g. 1e-4",
            );
        }
        if !(self.margin_tolerance.is_finite() && self.margin_tolerance > 0.0) {
            return bad(
                "margin_tolerance",
                self.margin_tolerance,
                "a finite relative tolerance > 0, e.g. 1e-5",
            );
        }
        if !(self.direction_tolerance.is_finite() && self.direction_tolerance > 0.0) {
            return bad(
                "direction_tolerance",
                self.direction_tolerance,
                "a finite tolerance in (0, 1), e.g. 1e-5",
            );
        }
        if !(self.distinct_angle_deg > 0.0 && self.distinct_angle_deg < 180.0) {
            return bad(
                "distinct_angle_deg",
                self.distinct_angle_deg,
                "an angle in degrees in (0, 180), e.g. 10",
            );
        }
        if !(self.beta_max.is_finite() && self.beta_max > 0.0) {
            return bad(
                "beta_max",
                self.beta_max,
                "a finite reliability index > 0, e.g. 37.5",
            );
        }
        if self.max_evaluations == 0 {
            return bad("max_evaluations", 0.0, "an integer >= 1, e.g. 20000");
        }
        Ok(())
    }
}

/// How one HL-RF search ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FormStatus {
    /// On the surface and u parallel to the gradient, within the tolerances.
    Converged,
    /// `max_iterations` reached first.
    MaxIterations,
    /// The gradient vanished (e.g. at u = 0 of a margin symmetric in u); no direction to go.
    ZeroGradient,
    /// The margin or its gradient was infinite.
    NonFinite,
    /// No step along the HL-RF direction decreased the merit function.
    LineSearchFailed,
    /// The iterate left the ball |u| <= beta_max: no failure found in that direction.
    Diverged,
    /// The evaluation budget ran out during the search.
    BudgetExhausted,
    /// An iterate came within `distinct_angle_deg` of a design point already found;
    /// the search was stopped there to save evaluations.
    JoinedKnown,
}

/// A design point: a stationary point of |u| on the surface margin(u) = 0.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DesignPoint {
    /// Standard-normal coordinates u*.
    pub u: Vec<f64>,
    /// Reliability index: |u*|, negative when the origin itself fails (margin(0) <= 0).
    pub beta: f64,
    /// Unit vector -∇margin/|∇margin| at u* (direction of decreasing margin); α_i² is
    /// the share of input i in the FORM variance.
    pub alpha: Vec<f64>,
    /// Margin at u* (≈ 0), in the model's units.
    pub margin: f64,
    /// Share of the estimated probability carried by this design point's failure
    /// region, from the importance samples (each failing sample counted with the
    /// mixture component most likely to have drawn it); `None` until sampled.
    #[serde(default)]
    pub probability_share: Option<f64>,
}

/// Record of one HL-RF search.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FormRun {
    /// Start point.
    pub start: Vec<f64>,
    /// Last iterate.
    pub end: Vec<f64>,
    /// Margin at `end`, in the model's units (`None` when the budget ran out before
    /// the start point was evaluated).
    pub margin: Option<f64>,
    /// How the search ended.
    pub status: FormStatus,
    /// HL-RF iterations taken.
    pub iterations: usize,
    /// Model evaluations used by this search.
    pub evaluations: u64,
}

/// Result of [`form`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FormResult {
    /// Distinct converged design points with |beta| <= beta_max, sorted by beta ascending.
    pub design_points: Vec<DesignPoint>,
    /// Every search, in the order run.
    pub runs: Vec<FormRun>,
    /// Model evaluations used in total (origin, gradients, line searches).
    pub evaluations: u64,
    /// Margin at u = 0, in the model's units.
    pub margin_at_origin: f64,
    /// Remarks (skipped starts, budget).
    pub notes: Vec<String>,
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

/// Angle between two vectors in degrees (180 when either is zero, so it never looks "the same").
fn angle_deg(a: &[f64], b: &[f64]) -> f64 {
    let (na, nb) = (norm(a), norm(b));
    if na == 0.0 || nb == 0.0 {
        return 180.0;
    }
    (dot(a, b) / (na * nb)).clamp(-1.0, 1.0).acos().to_degrees()
}

/// Central-difference gradient, components evaluated in parallel; the first error in
/// component order is returned, so errors too are thread-count independent.
fn gradient<L: LimitState + ?Sized>(ls: &L, u: &[f64], h: f64) -> Result<Vec<f64>, RareError> {
    let parts: Vec<Result<f64, RareError>> = (0..u.len())
        .into_par_iter()
        .map(|i| {
            let mut x = u.to_vec();
            x[i] = u[i] + h;
            let gp = eval_margin(ls, &x)?;
            x[i] = u[i] - h;
            let gm = eval_margin(ls, &x)?;
            Ok((gp - gm) / (2.0 * h))
        })
        .collect();
    parts.into_iter().collect()
}

/// Fixed context of the searches of one [`form`] call.
struct Search<'a, L: ?Sized> {
    ls: &'a L,
    opts: &'a FormOptions,
    /// Scale of the margin, |margin(0)| (or 1).
    g_ref: f64,
    /// margin(0) > 0: betas are positive.
    origin_safe: bool,
}

impl<L: LimitState + ?Sized> Search<'_, L> {
    /// One improved HL-RF search from `start` (margin there `g_start` if known), using
    /// at most `budget` evaluations; it stops early once an iterate points (within
    /// `distinct_angle_deg`) at one of the `known` design points. Returns the record
    /// and, if converged, the design point.
    fn run(
        &self,
        start: Vec<f64>,
        g_start: Option<f64>,
        budget: u64,
        known: &[DesignPoint],
    ) -> Result<(FormRun, Option<DesignPoint>), RareError> {
        let d = start.len() as u64;
        let opts = self.opts;
        let mut evals = 0u64;
        let mut u = start.clone();
        let finish = |u: Vec<f64>, g: Option<f64>, status, iterations, evaluations| FormRun {
            start: start.clone(),
            end: u,
            margin: g,
            status,
            iterations,
            evaluations,
        };
        let mut g = match g_start {
            Some(g) => g,
            None => {
                if budget < 1 {
                    return Ok((finish(u, None, FormStatus::BudgetExhausted, 0, 0), None));
                }
                evals += 1;
                eval_margin(self.ls, &u)?
            }
        };
        if evals + 2 * d > budget {
            return Ok((
                finish(u, Some(g), FormStatus::BudgetExhausted, 0, evals),
                None,
            ));
        }
        let mut grad = gradient(self.ls, &u, opts.fd_step)?;
        evals += 2 * d;
        let mut status = FormStatus::MaxIterations;
        let mut iterations = 0;
        for it in 0..=opts.max_iterations {
            let gn = norm(&grad);
            if !(gn.is_finite() && g.is_finite()) {
                status = FormStatus::NonFinite;
                break;
            }
            if gn <= 1e-10 * self.g_ref {
                status = FormStatus::ZeroGradient;
                break;
            }
            let un = norm(&u);
            let aligned =
                un <= 1e-12 || 1.0 - (dot(&u, &grad) / (un * gn)).abs() <= opts.direction_tolerance;
            if g.abs() <= opts.margin_tolerance * self.g_ref && aligned {
                status = FormStatus::Converged;
                break;
            }
            if it == opts.max_iterations {
                break;
            }
            iterations += 1;
            // HL-RF target point and direction.
            let scale = (dot(&grad, &u) - g) / (gn * gn);
            let dir: Vec<f64> = grad
                .iter()
                .zip(&u)
                .map(|(gi, ui)| scale * gi - ui)
                .collect();
            let c = 2.0 * un.max(scale.abs() * gn).max(1.0) / gn;
            let merit = |x: &[f64], gx: f64| 0.5 * dot(x, x) + c * gx.abs();
            let m0 = merit(&u, g);
            let slope = (dot(&u, &dir) + c * g.signum() * dot(&grad, &dir)).min(0.0);
            let mut lambda = 1.0;
            let mut accepted = None;
            for _ in 0..MAX_HALVINGS {
                if evals + 1 > budget {
                    break;
                }
                let trial: Vec<f64> = u
                    .iter()
                    .zip(&dir)
                    .map(|(ui, di)| ui + lambda * di)
                    .collect();
                let gt = eval_margin(self.ls, &trial)?;
                evals += 1;
                if merit(&trial, gt) <= m0 + ARMIJO * lambda * slope {
                    accepted = Some((trial, gt));
                    break;
                }
                lambda *= 0.5;
            }
            let Some((trial, gt)) = accepted else {
                status = if evals + 1 > budget {
                    FormStatus::BudgetExhausted
                } else {
                    FormStatus::LineSearchFailed
                };
                break;
            };
            u = trial;
            g = gt;
            if norm(&u) > opts.beta_max {
                status = FormStatus::Diverged;
                break;
            }
            if known
                .iter()
                .any(|p| angle_deg(&p.u, &u) < opts.distinct_angle_deg)
            {
                status = FormStatus::JoinedKnown;
                break;
            }
            if evals + 2 * d > budget {
                status = FormStatus::BudgetExhausted;
                break;
            }
            grad = gradient(self.ls, &u, opts.fd_step)?;
            evals += 2 * d;
        }
        let point = (status == FormStatus::Converged).then(|| {
            let gn = norm(&grad);
            let beta = if self.origin_safe {
                norm(&u)
            } else {
                -norm(&u)
            };
            DesignPoint {
                u: u.clone(),
                beta,
                alpha: grad.iter().map(|x| -x / gn).collect(),
                margin: g,
                probability_share: None,
            }
        });
        Ok((finish(u, Some(g), status, iterations, evals), point))
    }
}

/// A known design point explains `u` when u lies beyond this fraction of the way to its
/// tangent plane along its direction: α·u >= EXPLAINED · β.
pub(crate) const EXPLAINED: f64 = 0.8;

/// True when one of `points` explains `u` (see [`EXPLAINED`]).
pub(crate) fn explained(points: &[DesignPoint], u: &[f64]) -> bool {
    points
        .iter()
        .any(|p| p.beta > 0.0 && dot(&p.alpha, u) >= EXPLAINED * p.beta)
}

/// Runs FORM (improved HL-RF, multi-start as set in `opts`) on `ls`, starting at the
/// origin, its mirrors and (in few dimensions) the axes.
///
/// Errors: invalid options, a zero-dimensional limit state, or a NaN margin.
pub fn form<L: LimitState + ?Sized>(ls: &L, opts: &FormOptions) -> Result<FormResult, RareError> {
    form_from(ls, opts, &[])
}

/// Runs FORM as [`form`] does, with `starts` (e.g. failing samples of a pilot run, most
/// probable first) tried after the origin: each start that no design point found so far
/// explains (see the module documentation) begins a search, at most
/// `opts.max_sample_starts` of them.
///
/// Errors: invalid options, a zero-dimensional limit state, a start of the wrong
/// dimension, or a NaN margin.
pub fn form_from<L: LimitState + ?Sized>(
    ls: &L,
    opts: &FormOptions,
    starts: &[Vec<f64>],
) -> Result<FormResult, RareError> {
    opts.validate()?;
    let d = ls.dim();
    if d == 0 {
        return Err(RareError::ZeroDimension);
    }
    if let Some((index, s)) = starts.iter().enumerate().find(|(_, s)| s.len() != d) {
        return Err(RareError::DimensionMismatch {
            index,
            got: s.len(),
            expected: d,
        });
    }
    let origin = vec![0.0; d];
    let g0 = eval_margin(ls, &origin)?;
    let mut evals = 1u64;
    let search = Search {
        ls,
        opts,
        g_ref: if g0.is_finite() && g0 != 0.0 {
            g0.abs()
        } else {
            1.0
        },
        origin_safe: g0 > 0.0,
    };
    let mut runs = Vec::new();
    let mut points: Vec<DesignPoint> = Vec::new();
    let mut notes = Vec::new();
    // Mirror starts go first, then the given starts, then the axes.
    let mut mirrors: VecDeque<Vec<f64>> = VecDeque::new();
    let mut given = starts[..if opts.multi_start { starts.len() } else { 0 }].iter();
    let mut axes: VecDeque<Vec<f64>> = VecDeque::new();
    let mut first = true;
    let mut skipped = 0usize;
    let mut sample_searches = 0usize;
    let mut sample_cap_hit = false;
    loop {
        let (start, g_start, from_sample) = if first {
            (origin.clone(), Some(g0), false)
        } else if let Some(s) = mirrors.pop_front() {
            (s, None, false)
        } else if let Some(s) = given.next() {
            if explained(&points, s) {
                continue;
            }
            if sample_searches >= opts.max_sample_starts {
                sample_cap_hit = true;
                continue;
            }
            (s.clone(), None, true)
        } else if let Some(s) = axes.pop_front() {
            (s, None, false)
        } else {
            break;
        };
        if !first
            && (points
                .iter()
                .any(|p| angle_deg(&p.u, &start) < opts.distinct_angle_deg)
                || explained(&points, &start))
        {
            skipped += 1;
            continue;
        }
        if evals >= opts.max_evaluations {
            notes.push(format!(
                "FORM evaluation budget ({}) reached; {} start(s) not tried",
                opts.max_evaluations,
                mirrors.len() + given.len() + axes.len() + 1
            ));
            break;
        }
        sample_searches += usize::from(from_sample);
        let (run, point) = search.run(start, g_start, opts.max_evaluations - evals, &points)?;
        evals += run.evaluations;
        runs.push(run);
        if let Some(p) = point {
            let new = points
                .iter()
                .all(|q| angle_deg(&q.u, &p.u) > opts.distinct_angle_deg);
            if new && p.beta.abs() <= opts.beta_max {
                if opts.multi_start && norm(&p.u) > 1e-12 {
                    mirrors.push_back(p.u.iter().map(|x| -x).collect());
                }
                points.push(p);
            }
        }
        if first && opts.multi_start && opts.axis_starts && d <= opts.axis_starts_max_dim {
            let r = points
                .first()
                .map(|p| p.beta.abs())
                .filter(|b| *b > 1e-6)
                .unwrap_or(1.0);
            for i in 0..d {
                for sign in [1.0, -1.0] {
                    let mut s = vec![0.0; d];
                    s[i] = sign * r;
                    axes.push_back(s);
                }
            }
        }
        first = false;
    }
    if sample_cap_hit {
        notes.push(format!(
            "{} searches from pilot failure samples (max_sample_starts); some unexplained samples were not tried",
            opts.max_sample_starts
        ));
    }
    if skipped > 0 {
        notes.push(format!(
            "{skipped} start(s) skipped: a design point already found points at or explains them"
        ));
    }
    points.sort_by(|a, b| a.beta.total_cmp(&b.beta));
    Ok(FormResult {
        design_points: points,
        runs,
        evaluations: evals,
        margin_at_origin: g0,
        notes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rare::FnLimitState;
    use approx::assert_relative_eq;

    #[test]
    fn linear_limit_state_design_point_is_beta_a() {
        // margin = beta - a·u: design point beta·a exactly (Hasofer & Lind 1974).
        let a = [0.5, -0.5, 0.5, 0.5];
        let ls = FnLimitState::new(4, |u: &[f64]| 3.0 - dot(&a, u));
        let r = form(
            &ls,
            &FormOptions {
                multi_start: false,
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(r.design_points.len(), 1);
        let p = &r.design_points[0];
        assert_relative_eq!(p.beta, 3.0, max_relative = 1e-9);
        for ((ui, al), ai) in p.u.iter().zip(&p.alpha).zip(&a) {
            assert_relative_eq!(*ui, 3.0 * ai, epsilon = 1e-8);
            assert_relative_eq!(*al, *ai, epsilon = 1e-8);
        }
        // One HL-RF step on a plane: origin (1) + gradient (8) + step (1) + gradient (8).
        assert_eq!(r.evaluations, 18);
        assert_eq!(r.runs[0].status, FormStatus::Converged);
    }

    #[test]
    fn curved_surface_with_two_true_design_points_and_a_saddle() {
        // margin = 4 - v - 0.2 w², v = (u0+u1)/√2, w = (u0-u1)/√2. Minimising v² + w²
        // on v = 4 - 0.2 w² gives w² = 7.5, beta² = 16 - 0.6·7.5 + 0.04·7.5² = 13.75;
        // the point w = 0, v = 4 (beta 4) is a saddle where plain HL-RF from u = 0 stops.
        let ls = FnLimitState::new(2, |u: &[f64]| {
            let v = (u[0] + u[1]) / 2f64.sqrt();
            let w = (u[0] - u[1]) / 2f64.sqrt();
            4.0 - v - 0.2 * w * w
        });
        let r = form(&ls, &FormOptions::default()).unwrap();
        let betas: Vec<f64> = r.design_points.iter().map(|p| p.beta).collect();
        assert!(betas.len() >= 2, "betas {betas:?}");
        // Tolerance: direction_tolerance 1e-5 leaves ~1e-6 relative in beta on this curvature.
        assert_relative_eq!(betas[0], 13.75f64.sqrt(), max_relative = 1e-5);
        assert_relative_eq!(betas[1], 13.75f64.sqrt(), max_relative = 1e-5);
        // The two minima are mirror images in w: u0 - u1 = ±√2·√7.5.
        let w0 = (r.design_points[0].u[0] - r.design_points[0].u[1]) / 2f64.sqrt();
        let w1 = (r.design_points[1].u[0] - r.design_points[1].u[1]) / 2f64.sqrt();
        // The position is only first-order accurate where beta is second-order (beta is
        // stationary there): 1e-5 in 1 - cos allows ~4e-3 rad, i.e. ~1e-3 in w here.
        assert_relative_eq!(w0.abs(), 7.5f64.sqrt(), max_relative = 5e-3);
        assert_relative_eq!(w0, -w1, max_relative = 5e-3);
    }

    #[test]
    fn symmetric_abs_margin_needs_axis_starts() {
        // margin = 3 - |u0|: zero gradient at the origin, design points ±3 e0.
        let ls = FnLimitState::new(3, |u: &[f64]| 3.0 - u[0].abs());
        let r = form(&ls, &FormOptions::default()).unwrap();
        assert_eq!(r.runs[0].status, FormStatus::ZeroGradient);
        assert_eq!(r.design_points.len(), 2);
        for p in &r.design_points {
            assert_relative_eq!(p.beta, 3.0, max_relative = 1e-9);
            assert_relative_eq!(p.u[0].abs(), 3.0, max_relative = 1e-9);
        }
        assert!(r.design_points[0].u[0] * r.design_points[1].u[0] < 0.0);
    }

    #[test]
    fn never_failing_model_gives_no_design_point() {
        let ls = FnLimitState::new(2, |u: &[f64]| 1.0 + u[0] * u[0]);
        let r = form(&ls, &FormOptions::default()).unwrap();
        assert!(r.design_points.is_empty());
        assert!(r.runs.iter().all(|run| run.status != FormStatus::Converged));
    }

    #[test]
    fn bad_options_are_rejected() {
        let ls = FnLimitState::new(2, |u: &[f64]| 1.0 - u[0]);
        let e = form(
            &ls,
            &FormOptions {
                fd_step: 0.0,
                ..Default::default()
            },
        )
        .unwrap_err();
        assert!(matches!(
            e,
            RareError::InvalidOption {
                name: "fd_step",
                ..
            }
        ));
        let z = FnLimitState::new(0, |_u: &[f64]| 1.0);
        assert_eq!(
            form(&z, &FormOptions::default()).unwrap_err(),
            RareError::ZeroDimension
        );
    }
}
