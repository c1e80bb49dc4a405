//! The fast kernel's stroke walks of the rigid law and the power law: the force history of one
//! sample along the stroke, as the Monte Carlo calls it. Same model and same contact-state logic
//! as the plain path's step-by-step walk (`mechanism/walk.rs`, `contact.rs`), arranged so that a
//! stroke step costs a few dozen floating-point operations. The linear law (the shipped flap's)
//! has a walk of its own in `spring.rs` (explicit 4-lane arithmetic, `quad.rs`).
//!
//! With rigid contact the roller problem of one contact state is linear. Within a
//! state, the unknowns `z` that decide whether the state still holds (positions of free rollers,
//! reactions of held ones) are an affine function of the step's three load coefficients
//! `c = (s, A, N)` (stroke, along-track and normal aerodynamic load), and the six outputs `y`
//! (roller reactions, actuator forces, rolling friction included) are affine in `z` and `c`: the
//! face loads friction sees are affine within a state too, except for a rigid roller held on
//! both faces, whose |reaction| is added step by step. Where the state may change (the first
//! step, and any step the current state's window does not hold at), the reference's active-set
//! update settles the state: each candidate is factored (LDL^t: the system is symmetric
//! positive definite) and tested with one direct solve at the step's loads, and only the state
//! that holds is kept. If a direct solve at the next step says the state holds there too, its
//! `z` map (four solves with its factors) and its output map folded through it (`y` as one
//! affine function of `c`) are built, and the steps from there are scanned with them, a few
//! vector operations a step (evaluate `z`, test the state's window, evaluate `y`, fold it into
//! the summary), until a step leaves the window; a state that holds for one step only is
//! recorded from its direct solve. One walk serves the summary and the full history, so the
//! two are the same numbers. The per-state cost is a few hundred instructions and a scanned
//! step a few dozen; a sample of the shipped flap changes state a few times.
//!
//! The power law is nonlinear: per step, Newton's method started from the previous step's
//! solution moved along the tangent (one solve with the last Jacobian). The step length comes
//! from the directional derivative of the convex contact energy along the Newton direction,
//! which is monotone and computed to absolute accuracy (the energy itself is a sum of large
//! terms that cancel, so a line search on energy differences stalls in rounding); convergence
//! is the reference's residual tolerance, or the rounding floor of the residual where that is
//! larger. The Hertz exponent 1.5 uses `p * sqrt(p)` instead of `powf`.
//!
//! Everything here is `#[inline(always)]`: the summary walk is compiled inside
//! `Kernel::summary`, once for the baseline instruction set and once for AVX2 (see there).
//!
//! Anything unusual (a factorisation that fails, an active-set iteration that does not settle, a
//! Newton iteration that does not converge) returns `None`, and the caller solves the whole
//! sample with the reference.

use super::condense::Condensed4x2;
use super::{N_ACTUATORS, N_ROLLERS};
use crate::mechanism::contact::{BOTH, ContactLaw, ContactProblem, FREE, LOWER, UPPER};
use crate::mechanism::sample::{
    SampleInputs, SolveSummary, StepLoad, StepResult, contact_problem_n, load_scale,
};

/// The roller contact problem of one sample of the paper's layout (see [`contact_problem_n`]),
/// from the condensed stiffness over (w1..w4, a1, a2).
#[inline(always)]
pub(crate) fn contact_problem(
    s: &[[f64; 6]; 6],
    x: &SampleInputs,
    law: ContactLaw,
) -> ContactProblem<4> {
    let mut sww = [[0.0; 4]; 4];
    for i in 0..4 {
        sww[i].copy_from_slice(&s[i][..4]);
    }
    contact_problem_n(sww, x, law, 0.0)
}

/// Active-set updates per step before giving up (as the reference).
pub(super) const MAX_STATE_UPDATES: u32 = 24;

/// LDL^t factors of a symmetric positive definite 4 x 4 matrix (its lower triangle is read).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Ldlt4 {
    pub(super) l10: f64,
    pub(super) l20: f64,
    pub(super) l30: f64,
    pub(super) l21: f64,
    pub(super) l31: f64,
    pub(super) l32: f64,
    pub(super) inv_d: [f64; 4],
}

impl Ldlt4 {
    /// `None` unless every pivot is positive and finite.
    #[inline(always)]
    pub(super) fn factor(m: &[[f64; 4]; 4]) -> Option<Ldlt4> {
        Ldlt4::factor_diag(m, &[m[0][0], m[1][1], m[2][2], m[3][3]])
    }

    /// [`Ldlt4::factor`] of `m` with its diagonal replaced by `diag`.
    #[inline(always)]
    pub(super) fn factor_diag<const C: usize>(m: &[[f64; C]], diag: &[f64; 4]) -> Option<Ldlt4> {
        let d0 = diag[0];
        let (t10, t20, t30) = (m[1][0], m[2][0], m[3][0]);
        let i0 = 1.0 / d0;
        let (l10, l20, l30) = (t10 * i0, t20 * i0, t30 * i0);
        let d1 = diag[1] - l10 * t10;
        let i1 = 1.0 / d1;
        let t21 = m[2][1] - l20 * t10;
        let t31 = m[3][1] - l30 * t10;
        let (l21, l31) = (t21 * i1, t31 * i1);
        let d2 = diag[2] - l20 * t20 - l21 * t21;
        let i2 = 1.0 / d2;
        let t32 = m[3][2] - l30 * t20 - l31 * t21;
        let l32 = t32 * i2;
        let d3 = diag[3] - l30 * t30 - l31 * t31 - l32 * t32;
        let i3 = 1.0 / d3;
        // A non-positive or non-finite pivot fails one of these (NaN fails every comparison).
        let ok = d0 > 0.0 && d1 > 0.0 && d2 > 0.0 && d3 > 0.0 && (i0 + i1 + i2 + i3).is_finite();
        ok.then_some(Ldlt4 {
            l10,
            l20,
            l30,
            l21,
            l31,
            l32,
            inv_d: [i0, i1, i2, i3],
        })
    }

    /// Solve in place for `N` right-hand sides; `r[i]` is row `i` (roller `i`) of all of them.
    #[inline(always)]
    pub(super) fn solve_rows<const N: usize>(&self, r: &mut [[f64; N]; 4]) {
        let Ldlt4 {
            l10,
            l20,
            l30,
            l21,
            l31,
            l32,
            inv_d,
        } = *self;
        let [mut r0, mut r1, mut r2, mut r3] = *r;
        for c in 0..N {
            r1[c] -= l10 * r0[c];
        }
        for c in 0..N {
            r2[c] -= l20 * r0[c] + l21 * r1[c];
        }
        for c in 0..N {
            r3[c] -= l30 * r0[c] + l31 * r1[c] + l32 * r2[c];
        }
        for c in 0..N {
            r3[c] *= inv_d[3];
            r2[c] = r2[c] * inv_d[2] - l32 * r3[c];
        }
        for c in 0..N {
            r1[c] = r1[c] * inv_d[1] - (l21 * r2[c] + l31 * r3[c]);
        }
        for c in 0..N {
            r0[c] = r0[c] * inv_d[0] - (l10 * r1[c] + l20 * r2[c] + l30 * r3[c]);
        }
        *r = [r0, r1, r2, r3];
    }

    #[inline(always)]
    pub(super) fn solve(&self, b: [f64; 4]) -> [f64; 4] {
        let mut r = b.map(|v| [v]);
        self.solve_rows(&mut r);
        r.map(|v| v[0])
    }
}

/// One sample, prepared for the walk along the stroke.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Panel {
    /// The roller normal contact problem (`S_ww`, regularising spring, bands, law).
    problem: ContactProblem<4>,
    /// Condensed stiffness, N/m.
    s: [[f64; 6]; 6],
    /// Column `j` of the load transfer `G` (rows w1..w4, a1, a2).
    gt: [[f64; 6]; N_ROLLERS],
    /// Load on the roller normal DOFs per unit stroke, along-track and normal aero load.
    basis: [[f64; 4]; 3],
    /// Per roller `j`: `S_aw[:, j]` in the actuator rows of a 6-wide output column, N/m.
    scol: [[f64; 6]; 4],
    /// `S_aa (1, 1)`: actuator forces per unit stroke of both actuators, N/m.
    sa_s: [f64; N_ACTUATORS],
    /// `-G_a cos(theta) / 4`: actuator forces per unit total along-track aero load.
    ga_q: [f64; N_ACTUATORS],
    /// `-G_a sin(theta) / 4`: actuator forces per unit total normal aero load (its part along
    /// the turned tracks).
    gn_q: [f64; N_ACTUATORS],
    /// State decision tolerances of the rigid law (position m, force N).
    tol_w: f64,
    tol_f: f64,
    /// Rolling friction coefficient.
    mu: f64,
}

/// A contact state's maps (see the module documentation).
#[derive(Debug, Clone, Copy, Default)]
struct Maps {
    st: [u8; 4],
    /// The state holds at finite `z` while `wa_i <= z_i <= wb_i` for every roller `i`: the
    /// reference's state update ([`Panel::next_state`]) as a closed window (a strict bound `<`
    /// is `<=` the next float down).
    wa: [f64; 4],
    wb: [f64; 4],
    /// The factored system and the constant part of its right-hand side per roller.
    ldlt: Ldlt4,
    r0: [f64; 4],
    /// Whether `zt` is built.
    full: bool,
    /// `z(c) = zt[0] + c0 zt[1] + c1 zt[2] + c2 zt[3]`, per roller.
    zt: [[f64; 4]; 4],
    /// Rigid rollers held on a face: their position is `pos`, their unknown the reaction.
    held: [bool; 4],
    any_held: bool,
    pos: [f64; 4],
    /// Per roller `j`: position `alpha z_j + beta` (m), track reaction `gamma z_j + delta` (N)
    /// and rolling friction load `fp z_j + fq` (N; `-mu |z_j|` for an `abs` roller).
    alpha: [f64; 4],
    beta: [f64; 4],
    gamma: [f64; 4],
    delta: [f64; 4],
    fp: [f64; 4],
    fq: [f64; 4],
    /// Rigid rollers held on both faces with friction: `-mu |z_j| G[:, j]` enters the outputs.
    abs: [bool; 4],
    any_abs: bool,
    /// `y(c) = yt[0] + c0 yt[1] + c1 yt[2] + c2 yt[3]` (+ friction of `abs` rollers): the
    /// outputs (rows w1..w4 reactions, actuator 1, 2) through the `z` map, N.
    yt: [[f64; 6]; 4],
}

impl Panel {
    /// Prepare a condensed sample. `scale_steps` are the steps that can set the largest load
    /// magnitude (the rigid law's force tolerance is relative to it).
    #[inline(always)]
    pub(crate) fn new(
        cd: &Condensed4x2,
        x: &SampleInputs,
        law: ContactLaw,
        mu: f64,
        scale_steps: &[StepLoad],
    ) -> Panel {
        let s = cd.s;
        let problem = contact_problem(&s, x, law);
        // The aerodynamic load resolved into each turned track's frame (see
        // `sample::TrackTurns`): with equal shares 1/4, along the track
        // -(A cos theta_j + N sin theta_j) / 4, normal to it (N cos theta_j - A sin theta_j) / 4.
        let (cs, sn) = (cd.cs, cd.sn);
        let gc = |r: usize| {
            cd.gt[0][r] * cs[0] + cd.gt[1][r] * cs[1] + cd.gt[2][r] * cs[2] + cd.gt[3][r] * cs[3]
        };
        let gs = |r: usize| {
            cd.gt[0][r] * sn[0] + cd.gt[1][r] * sn[1] + cd.gt[2][r] * sn[2] + cd.gt[3][r] * sn[3]
        };
        let ka = x.aero_scale;
        let mut basis = [[0.0; 4]; 3];
        for i in 0..4 {
            basis[0][i] = s[i][4] + s[i][5];
            basis[1][i] = ka * (0.25 * sn[i] - 0.25 * gc(i));
            basis[2][i] = -ka * (0.25 * gs(i) + 0.25 * cs[i]);
        }
        let (mut tol_w, mut tol_f) = (0.0, 0.0);
        if matches!(law, ContactLaw::Rigid) {
            (tol_w, tol_f) = problem.tolerances(load_scale(&basis, scale_steps));
        }
        Panel {
            s,
            gt: cd.gt,
            basis,
            scol: std::array::from_fn(|j| [0.0, 0.0, 0.0, 0.0, s[4][j], s[5][j]]),
            sa_s: [s[4][4] + s[4][5], s[5][4] + s[5][5]],
            ga_q: std::array::from_fn(|a| ka * (-0.25 * gc(4 + a))),
            gn_q: std::array::from_fn(|a| ka * (-0.25 * gs(4 + a))),
            tol_w,
            tol_f,
            mu,
            problem,
        }
    }

    /// The state each roller starts the stroke in: the reference's cold start (a rigid roller
    /// with no clearance is held on both faces).
    #[inline(always)]
    fn cold(&self) -> [u8; 4] {
        let p = &self.problem;
        std::array::from_fn(|i| match p.law {
            ContactLaw::Rigid if p.hi[i] <= p.lo[i] => BOTH,
            _ => FREE,
        })
    }

    /// The state implied by the unknowns `z` of state `st` (the reference's active-set update).
    #[inline(always)]
    fn next_state(&self, st: &[u8; 4], z: &[f64; 4]) -> [u8; 4] {
        let p = &self.problem;
        match p.law {
            ContactLaw::Rigid => std::array::from_fn(|i| match st[i] {
                BOTH => BOTH,
                FREE if z[i] > p.hi[i] + self.tol_w => UPPER,
                FREE if z[i] < p.lo[i] - self.tol_w => LOWER,
                LOWER if z[i] < -self.tol_f => FREE,
                UPPER if z[i] > self.tol_f => FREE,
                s => s,
            }),
            // The other laws have walks of their own.
            _ => *st,
        }
    }

    /// Factor state `st` into `maps` (with the window it holds in and its per-roller output
    /// coefficients); false if the system is not positive definite. The `z` and output maps are
    /// built later, for a state that holds over more than one step.
    #[inline(always)]
    fn factor(&self, maps: &mut Maps, st: [u8; 4]) -> bool {
        let p = &self.problem;
        let sw = &p.s;
        let mut m = *sw;
        let mut r0 = [0.0; 4];
        let mut held = [false; 4];
        let mut pos = [0.0; 4];
        let mut alpha = [1.0; 4];
        let mut beta = [0.0; 4];
        let mut gamma = [0.0; 4];
        let delta = [0.0; 4];
        let mut fp = [0.0; 4];
        let fq = [0.0; 4];
        let mut abs = [false; 4];
        let mu = self.mu;
        match p.law {
            ContactLaw::Linear { .. } => return false,
            ContactLaw::Rigid => {
                for i in 0..4 {
                    held[i] = st[i] != FREE;
                    match st[i] {
                        FREE => {}
                        LOWER => {
                            pos[i] = p.lo[i];
                            fp[i] = -mu;
                        }
                        UPPER => {
                            pos[i] = p.hi[i];
                            fp[i] = mu;
                        }
                        _ => {
                            pos[i] = p.mid[i];
                            abs[i] = mu > 0.0;
                        }
                    }
                    if held[i] {
                        (alpha[i], beta[i], gamma[i]) = (0.0, pos[i], 1.0);
                    }
                }
                for i in 0..4 {
                    if held[i] {
                        m[i] = [0.0; 4];
                        for row in m.iter_mut() {
                            row[i] = 0.0;
                        }
                        m[i][i] = 1.0;
                    } else {
                        m[i][i] += p.eps;
                        let mut c0 = p.eps * p.mid[i];
                        for j in 0..4 {
                            c0 -= sw[i][j] * pos[j];
                        }
                        r0[i] = c0;
                    }
                }
            }
            ContactLaw::PowerLaw { .. } => return false,
        }
        let Some(l) = Ldlt4::factor(&m) else {
            return false;
        };
        // Field by field: the maps themselves are left as they are (not built).
        maps.st = st;
        maps.ldlt = l;
        maps.r0 = r0;
        maps.held = held;
        maps.any_held = held.iter().any(|h| *h);
        maps.pos = pos;
        maps.alpha = alpha;
        maps.beta = beta;
        maps.gamma = gamma;
        maps.delta = delta;
        maps.fp = fp;
        maps.fq = fq;
        maps.abs = abs;
        maps.any_abs = abs.iter().any(|a| *a);
        maps.full = false;
        true
    }

    /// `r0 - (c0 b0 + c1 b1 + c2 b2)`: a state's right-hand side at coefficients `c`, N.
    #[inline(always)]
    fn rhs(&self, r0: &[f64; 4], c: [f64; 3]) -> [f64; 4] {
        let b = &self.basis;
        std::array::from_fn(|i| r0[i] - (c[0] * b[0][i] + c[1] * b[1][i] + c[2] * b[2][i]))
    }

    /// The unknowns of the factored state in `maps` at coefficients `c`, by one direct solve.
    #[inline(always)]
    fn direct(&self, maps: &Maps, c: [f64; 3]) -> [f64; 4] {
        let b = &self.basis;
        let mut rhs = self.rhs(&maps.r0, c);
        if maps.any_held {
            for i in 0..4 {
                if maps.held[i] {
                    rhs[i] = 0.0;
                }
            }
        }
        let mut z = maps.ldlt.solve(rhs);
        if maps.any_held {
            // Held rollers: the unknown is the track reaction S w + eps (w - mid) + b.
            let p = &self.problem;
            let w: [f64; 4] =
                std::array::from_fn(|j| if maps.held[j] { maps.pos[j] } else { z[j] });
            for i in 0..4 {
                if maps.held[i] {
                    let mut f = p.eps * (maps.pos[i] - p.mid[i])
                        + (c[0] * b[0][i] + c[1] * b[1][i] + c[2] * b[2][i]);
                    for j in 0..4 {
                        f += p.s[i][j] * w[j];
                    }
                    z[i] = f;
                }
            }
        }
        z
    }

    /// Build the `z` map of the factored state in `maps` (four solves with its factors); false
    /// if it is not finite.
    #[inline(always)]
    fn full(&self, maps: &mut Maps) -> bool {
        let p = &self.problem;
        let b = &self.basis;
        let mut r = [[0.0; 4]; 4];
        for i in 0..4 {
            if !maps.held[i] {
                r[i] = [maps.r0[i], -b[0][i], -b[1][i], -b[2][i]];
            }
        }
        maps.ldlt.solve_rows(&mut r);
        if maps.any_held {
            let w = r;
            for i in 0..4 {
                if maps.held[i] {
                    let mut row = [p.eps * (maps.pos[i] - p.mid[i]), b[0][i], b[1][i], b[2][i]];
                    for j in 0..4 {
                        row[0] += p.s[i][j] * maps.pos[j];
                        for c in 0..4 {
                            row[c] += p.s[i][j] * w[j][c];
                        }
                    }
                    r[i] = row;
                }
            }
        }
        // Finite iff the sum is (row sums as 4-wide adds).
        let mut acc = [0.0; 4];
        for row in &r {
            for c in 0..4 {
                acc[c] += row[c];
            }
        }
        for c in 0..4 {
            for i in 0..4 {
                maps.zt[c][i] = r[i][c];
            }
        }
        maps.full = true;
        ((acc[0] + acc[1]) + (acc[2] + acc[3])).is_finite()
    }

    /// Prepare the state in `maps`, whose `z` map is built, for the scan along the stroke: its
    /// window and its output map folded through the `z` map: per roller `j`, position
    /// `alpha z_j + beta`, reaction `gamma z_j + delta`, friction load `fp z_j + fq`; the
    /// actuators see the positions through `S_aw` and the loads directly, and every friction
    /// load through `G`.
    #[inline(always)]
    fn prepare_scan(&self, maps: &mut Maps) {
        let p = &self.problem;
        let st = maps.st;
        let (ninf, inf) = (f64::NEG_INFINITY, f64::INFINITY);
        for i in 0..4 {
            let (lo, hi) = (p.lo[i], p.hi[i]);
            // The rigid update leaves a state where `z` crosses a threshold.
            (maps.wa[i], maps.wb[i]) = match st[i] {
                FREE => (lo - self.tol_w, hi + self.tol_w),
                LOWER => (-self.tol_f, inf),
                UPPER => (ninf, self.tol_f),
                _ => (ninf, inf),
            };
        }
        // The outputs as an affine function of `z`: `y = b6 + sum_j acol[j] z_j` (the load
        // terms of the actuators aside; an `abs` roller has fp = fq = 0: its friction is added
        // per step). Per roller `j`: reaction `gamma z_j + delta`, position `alpha z_j + beta`
        // (to the actuators through `S_aw`), friction load `fp z_j + fq` (to all through `G`).
        let mut acol = self.scol;
        let mut b6 = [0.0; 6];
        b6[..4].copy_from_slice(&maps.delta);
        let fric = self.mu > 0.0;
        for j in 0..4 {
            if maps.any_held {
                let al = maps.alpha[j];
                for r in 0..6 {
                    acol[j][r] = self.scol[j][r] * al;
                }
                for r in 0..6 {
                    b6[r] += self.scol[j][r] * maps.beta[j];
                }
            }
            if fric {
                let (fp, fq) = (maps.fp[j], maps.fq[j]);
                for r in 0..6 {
                    acol[j][r] += self.gt[j][r] * fp;
                }
                for r in 0..6 {
                    b6[r] += self.gt[j][r] * fq;
                }
            }
            acol[j][j] += maps.gamma[j];
        }
        // Through the `z` map, per coefficient (1, c0, c1, c2).
        let mut yt = [[0.0; 6]; 4];
        for (c, row) in yt.iter_mut().enumerate() {
            let zc = &maps.zt[c];
            *row = if c == 0 { b6 } else { [0.0; 6] };
            for j in 0..4 {
                for r in 0..6 {
                    row[r] += acol[j][r] * zc[j];
                }
            }
        }
        for a in 0..N_ACTUATORS {
            yt[1][4 + a] += self.sa_s[a];
            yt[2][4 + a] += self.ga_q[a];
            yt[3][4 + a] += self.gn_q[a];
        }
        maps.yt = yt;
    }

    /// The outputs (w1..w4 reactions, actuator 1, 2; N) of the state in `maps` at unknowns `z`
    /// and coefficients `c`, from its per-roller coefficients (for a step taken by a direct
    /// solve; the scan uses the folded map).
    #[inline(always)]
    fn y_direct(&self, maps: &Maps, c: [f64; 3], z: &[f64; 4]) -> [f64; 6] {
        let mut y = [0.0; 6];
        for j in 0..4 {
            y[j] = maps.gamma[j] * z[j] + maps.delta[j];
        }
        let w: [f64; 4] = std::array::from_fn(|j| maps.alpha[j] * z[j] + maps.beta[j]);
        for a in 0..N_ACTUATORS {
            let r = &self.s[4 + a];
            y[4 + a] = (self.sa_s[a] * c[0] + self.ga_q[a] * c[1] + self.gn_q[a] * c[2])
                + (r[0] * w[0] + r[1] * w[1] + r[2] * w[2] + r[3] * w[3]);
        }
        if self.mu > 0.0 {
            for j in 0..4 {
                let f = if maps.abs[j] {
                    -self.mu * z[j].abs()
                } else {
                    maps.fp[j] * z[j] + maps.fq[j]
                };
                for r in 0..6 {
                    y[r] += f * self.gt[j][r];
                }
            }
        }
        y
    }

    /// The outputs of the state in `maps` (prepared for the scan) at coefficients `c`, whose
    /// unknowns from its `z` map are `z`: its folded output map.
    #[inline(always)]
    fn y_mapped(&self, maps: &Maps, c: [f64; 3], z: &[f64; 4]) -> [f64; 6] {
        let t = &maps.yt;
        let mut y = t[0];
        for j in 0..3 {
            for r in 0..6 {
                y[r] += c[j] * t[j + 1][r];
            }
        }
        if maps.any_abs {
            for j in 0..4 {
                if maps.abs[j] {
                    let f = -self.mu * z[j].abs();
                    for r in 0..6 {
                        y[r] += f * self.gt[j][r];
                    }
                }
            }
        }
        y
    }

    /// Settle a step with load coefficients `c`: update the contact state from the one in `maps`,
    /// whose unknowns there are `z`, until it holds (the reference's active-set iteration),
    /// count the updates, and return the state's unknowns; `None` if a state cannot be factored
    /// or the iteration does not settle. Each candidate is tried with one direct solve.
    #[inline(always)]
    fn settle(
        &self,
        maps: &mut Maps,
        c: [f64; 3],
        mut z: [f64; 4],
        updates: &mut u32,
    ) -> Option<[f64; 4]> {
        let mut it = 0;
        loop {
            let next = self.next_state(&maps.st, &z);
            if next == maps.st {
                break;
            }
            it += 1;
            if it >= MAX_STATE_UPDATES || !self.factor(maps, next) {
                return None;
            }
            z = self.direct(maps, c);
        }
        *updates += it;
        Some(z)
    }
}

impl Maps {
    /// Before the first state is factored: no roller held, positions the unknowns.
    #[inline(always)]
    fn new() -> Maps {
        Maps {
            alpha: [1.0; 4],
            ..Maps::default()
        }
    }

    #[inline(always)]
    fn z(&self, c: [f64; 3]) -> [f64; 4] {
        let t = &self.zt;
        let mut z = t[0];
        for j in 0..3 {
            for i in 0..4 {
                z[i] += c[j] * t[j + 1][i];
            }
        }
        z
    }

    /// Roller positions for the unknowns `z`, m.
    #[inline(always)]
    fn positions(&self, z: &[f64; 4]) -> [f64; 4] {
        std::array::from_fn(|i| if self.held[i] { self.pos[i] } else { z[i] })
    }

    /// Whether the state holds at unknowns `z` (its window must be prepared).
    #[inline(always)]
    fn holds(&self, z: &[f64; 4]) -> bool {
        let mut ok = true;
        for i in 0..4 {
            ok &= (self.wa[i] <= z[i]) & (z[i] <= self.wb[i]);
        }
        ok
    }
}

#[inline(always)]
pub(super) fn empty_summary() -> SolveSummary {
    SolveSummary {
        max_actuator_force_n: 0.0,
        max_actuator: 0,
        max_step: 0,
        max_stroke_m: 0.0,
        per_actuator_max_n: [0.0; N_ACTUATORS].into(),
        per_roller_max_n: [0.0; N_ROLLERS].into(),
        fallback_steps: 0,
        contact_iterations: 0,
    }
}

/// Fold one step's outputs (w1..w4 reactions, actuator 1, 2) into the summary. Steps come in
/// order: the peak goes to the first (step, actuator) that attains it, as in the reference.
#[inline(always)]
fn record(sum: &mut SolveSummary, step: usize, stroke_m: f64, y: &[f64; 6]) {
    for a in 0..N_ACTUATORS {
        let m = y[4 + a].abs();
        if m > sum.per_actuator_max_n[a] {
            sum.per_actuator_max_n[a] = m;
        }
        if m > sum.max_actuator_force_n {
            sum.max_actuator_force_n = m;
            sum.max_actuator = a;
            sum.max_step = step;
            sum.max_stroke_m = stroke_m;
        }
    }
    for i in 0..N_ROLLERS {
        sum.per_roller_max_n[i] = sum.per_roller_max_n[i].max(y[i].abs());
    }
}

#[inline(always)]
pub(super) fn coefficients(l: &StepLoad) -> [f64; 3] {
    [l.stroke_m, l.aero_along_n, l.aero_normal_n]
}

/// Walk the stroke with rigid contact; `observe` sees every step (the summary-only
/// call passes a no-op, which compiles away). Where the contact state may change (the first
/// step, and the first step the current state does not hold at), the reference's active-set
/// iteration settles the state that holds. A state that holds at the next step too gets its
/// maps, and the steps from there are scanned with them ([`scan`]); one that does not (many
/// states hold for a single step) is recorded from its direct solve.
#[inline(always)]
pub(crate) fn walk_linear(
    panel: &Panel,
    steps: &[StepLoad],
    observe: &mut impl FnMut(&StepResult),
) -> Option<SolveSummary> {
    let n = steps.len();
    let mut sum = empty_summary();
    let mut maps = Maps::new();
    if n == 0 {
        return Some(sum);
    }
    if !panel.factor(&mut maps, panel.cold()) {
        return None;
    }
    let mut k = 0;
    let mut z = panel.direct(&maps, coefficients(&steps[0]));
    while k < n {
        let c = coefficients(&steps[k]);
        z = panel.settle(&mut maps, c, z, &mut sum.contact_iterations)?;
        if !maps.full {
            // Try the next step with a direct solve before building the state's maps.
            let next = (k + 1 < n).then(|| panel.direct(&maps, coefficients(&steps[k + 1])));
            if let Some(z1) = next
                && panel.next_state(&maps.st, &z1) == maps.st
            {
                if !panel.full(&mut maps) {
                    return None;
                }
                panel.prepare_scan(&mut maps);
            } else {
                let y = panel.y_direct(&maps, c, &z);
                record(&mut sum, k, steps[k].stroke_m, &y);
                observe(&step_result(&steps[k], k, &y, maps.positions(&z)));
                k += 1;
                if let Some(z1) = next {
                    z = z1;
                }
                continue;
            }
        }
        (k, z) = scan(panel, &maps, steps, k, &mut sum, observe);
    }
    Some(sum)
}

/// The result of step `k` with outputs `y` and roller positions `w`.
#[inline(always)]
pub(super) fn step_result(load: &StepLoad, k: usize, y: &[f64; 6], w: [f64; 4]) -> StepResult {
    StepResult {
        step: k,
        stroke_m: load.stroke_m,
        deflection_rad: load.deflection_rad,
        actuator_n: [y[4], y[5]].into(),
        roller_normal_n: [y[0], y[1], y[2], y[3]].into(),
        roller_position_m: w.into(),
    }
}

/// Record the steps from `k0` on in the state of `maps` (its maps built and prepared) while it
/// holds; step `k0` is settled in this state and recorded whatever its window says. Returns the
/// first step the state does not hold at (`n` if none) with the unknowns there ([`Maps::z`]'s,
/// so that step is settled from the same values).
#[inline(always)]
fn scan(
    panel: &Panel,
    maps: &Maps,
    steps: &[StepLoad],
    k0: usize,
    sum: &mut SolveSummary,
    observe: &mut impl FnMut(&StepResult),
) -> (usize, [f64; 4]) {
    let n = steps.len();
    let mut k = k0;
    let mut c = coefficients(&steps[k]);
    let mut z = maps.z(c);
    loop {
        let y = panel.y_mapped(maps, c, &z);
        record(sum, k, steps[k].stroke_m, &y);
        observe(&step_result(&steps[k], k, &y, maps.positions(&z)));
        k += 1;
        if k == n {
            return (k, z);
        }
        c = coefficients(&steps[k]);
        z = maps.z(c);
        if !maps.holds(&z) {
            return (k, z);
        }
    }
}

/// A power contact law with a fast form for the Hertz exponent 1.5.
#[derive(Debug, Clone, Copy)]
struct Power {
    c: f64,
    e: f64,
    hertz: bool,
}

impl Power {
    /// Face force and stiffness at penetration `p > 0`: (N, N/m).
    #[inline(always)]
    fn force_slope(&self, p: f64) -> (f64, f64) {
        if self.hertz {
            let r = p.sqrt();
            (self.c * (p * r), self.c * self.e * r)
        } else {
            let q = p.powf(self.e - 1.0);
            (self.c * (q * p), self.c * self.e * q)
        }
    }
}

/// `S w + eps (w - mid) + b`, the track reaction the panel needs (as the reference).
#[inline(always)]
fn panel_force(pr: &ContactProblem<4>, w: &[f64; 4], b: &[f64; 4]) -> [f64; 4] {
    std::array::from_fn(|i| {
        let mut s = b[i] + pr.eps * (w[i] - pr.mid[i]);
        for j in 0..4 {
            s += pr.s[i][j] * w[j];
        }
        s
    })
}

/// Residual of the power-law contact problem at `w` (panel reaction minus face forces, N), the
/// face loads (N), the face stiffnesses (N/m) and the rounding floor of each residual (N: a few
/// units in the last place of the terms it sums and of the position; below it, no iterate can
/// be told from the solution).
#[inline(always)]
fn residual(
    pr: &ContactProblem<4>,
    pw: &Power,
    w: &[f64; 4],
    b: &[f64; 4],
) -> ([f64; 4], [f64; 4], [f64; 4], [f64; 4]) {
    let mut g = [0.0; 4];
    let mut face = [0.0; 4];
    let mut k = [0.0; 4];
    let mut floor = [0.0; 4];
    for i in 0..4 {
        let e = pr.eps * (w[i] - pr.mid[i]);
        let mut s = b[i] + e;
        let mut mag = b[i].abs() + e.abs();
        for j in 0..4 {
            let t = pr.s[i][j] * w[j];
            s += t;
            mag += t.abs();
        }
        let (a, c) = (pr.lo[i] - w[i], w[i] - pr.hi[i]);
        if a > 0.0 {
            let (f, st) = pw.force_slope(a);
            s -= f;
            face[i] += f;
            k[i] += st;
        }
        if c > 0.0 {
            let (f, st) = pw.force_slope(c);
            s += f;
            face[i] += f;
            k[i] += st;
        }
        g[i] = s;
        // The terms' rounding, and the face force's change over one rounding of the position
        // (a stiff face turns the last bit of `w` into a visible force).
        floor[i] = 16.0
            * f64::EPSILON
            * (mag + face[i] + k[i] * (w[i].abs() + pr.lo[i].abs().max(pr.hi[i].abs())));
    }
    (g, face, k, floor)
}

/// Newton's method on the power-law contact problem from `w`, to `|residual| <= tol_f` (or its
/// rounding floor) on every roller: the positions, their face loads and the last Jacobian's
/// factors (`jac` if the start had converged already); `None` if it does not converge.
///
/// The step length comes from the directional derivative of the (convex) contact energy along
/// the Newton direction, `phi'(t) = -dx . g(w - t dx)`, which is nondecreasing in `t` and, unlike
/// the energy itself, computed to absolute accuracy. The full step is taken when it does not
/// overshoot much and at least halves the residual; otherwise bisection finds a step on the
/// descending side of the minimum along the line (the face force law has no stiffness at first
/// contact, so a Newton step can run a free roller far into its face).
#[inline(always)]
fn newton(
    pr: &ContactProblem<4>,
    pw: &Power,
    mut w: [f64; 4],
    b: &[f64; 4],
    tol_f: f64,
    mut jac: Option<Ldlt4>,
) -> Option<([f64; 4], [f64; 4], Option<Ldlt4>)> {
    let norm = |g: &[f64; 4]| g.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let (mut g, mut face, mut k, mut floor) = residual(pr, pw, &w, b);
    for _ in 0..60 {
        if (0..4).all(|i| g[i].abs() <= tol_f + floor[i]) {
            return Some((w, face, jac));
        }
        let mut j = pr.s;
        for i in 0..4 {
            j[i][i] += pr.eps + k[i];
        }
        let l = Ldlt4::factor(&j)?;
        jac = Some(l);
        let dx = l.solve(g);
        let slope = |g: &[f64; 4]| -(dx[0] * g[0] + dx[1] * g[1] + dx[2] * g[2] + dx[3] * g[3]);
        let d0 = slope(&g);
        // A descent direction (J is positive definite), unless rounding or NaN says otherwise.
        if d0.is_nan() || d0 >= 0.0 {
            return None;
        }
        let at = |t: f64| {
            let trial: [f64; 4] = std::array::from_fn(|i| w[i] - t * dx[i]);
            let r = residual(pr, pw, &trial, b);
            (trial, r)
        };
        let (trial, r) = at(1.0);
        let d1 = slope(&r.0);
        let next = if d1 <= 0.0 || (d1 <= -0.5 * d0 && norm(&r.0) <= 0.5 * norm(&g)) {
            Some((trial, r))
        } else {
            // Bisection for phi'(t) in [d0 / 2, 0].
            let (mut lo, mut hi) = (0.0, 1.0);
            let mut found = None;
            for _ in 0..80 {
                let t = 0.5 * (lo + hi);
                let (trial, r) = at(t);
                let d = slope(&r.0);
                if d > 0.0 {
                    hi = t;
                } else if d < 0.5 * d0 {
                    lo = t;
                } else {
                    found = Some((trial, r));
                    break;
                }
            }
            found
        };
        let (trial, r) = next?;
        w = trial;
        (g, face, k, floor) = r;
    }
    None
}

/// Walk the stroke with the power contact law; `observe` sees every step.
#[inline(always)]
pub(crate) fn walk_power(
    panel: &Panel,
    steps: &[StepLoad],
    observe: &mut impl FnMut(&StepResult),
) -> Option<SolveSummary> {
    let pr = &panel.problem;
    let ContactLaw::PowerLaw {
        coefficient,
        exponent,
    } = pr.law
    else {
        return None;
    };
    let pw = Power {
        c: coefficient,
        e: exponent,
        hertz: exponent == 1.5,
    };
    let mut sum = empty_summary();
    let mut w = pr.mid;
    let mut last_b = [0.0; 4];
    let mut jac: Option<Ldlt4> = None;
    for (k, load) in steps.iter().enumerate() {
        let c = coefficients(load);
        let mut b = [0.0; 4];
        for (j, basis) in panel.basis.iter().enumerate() {
            for i in 0..4 {
                b[i] += c[j] * basis[i];
            }
        }
        let tol_f = 1e-9 * b.iter().fold(1.0f64, |m, x| m.max(x.abs()));
        let start = match jac {
            // Tangent predictor from the last solution: J dw = -db.
            Some(l) => {
                let dw = l.solve(std::array::from_fn(|i| b[i] - last_b[i]));
                std::array::from_fn(|i| w[i] - dw[i])
            }
            None => w,
        };
        let (wn, face, jn) = match newton(pr, &pw, start, &b, tol_f, jac) {
            Some(r) => r,
            None => newton(pr, &pw, pr.rigid_start(&b), &b, tol_f, jac)?,
        };
        (w, jac, last_b) = (wn, jn, b);
        let mut rw = panel_force(pr, &w, &b);
        let mut act = [0.0; N_ACTUATORS];
        for (a, f) in act.iter_mut().enumerate() {
            let mut v = panel.sa_s[a] * load.stroke_m
                + panel.ga_q[a] * load.aero_along_n
                + panel.gn_q[a] * load.aero_normal_n;
            for i in 0..4 {
                v += panel.s[4 + a][i] * w[i];
            }
            *f = v;
        }
        if panel.mu > 0.0 {
            // Rolling friction from the face loads, as the reference (one explicit pass).
            for j in 0..4 {
                let df = -panel.mu * face[j];
                for i in 0..4 {
                    rw[i] += panel.gt[j][i] * df;
                }
                for a in 0..N_ACTUATORS {
                    act[a] += panel.gt[j][4 + a] * df;
                }
            }
        }
        let y = [rw[0], rw[1], rw[2], rw[3], act[0], act[1]];
        record(&mut sum, k, load.stroke_m, &y);
        observe(&StepResult {
            step: k,
            stroke_m: load.stroke_m,
            deflection_rad: load.deflection_rad,
            actuator_n: act.into(),
            roller_normal_n: rw.into(),
            roller_position_m: w.into(),
        });
    }
    Some(sum)
}
