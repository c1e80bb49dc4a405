//! The fast solve path: the force history of one sample along the stroke, as the Monte Carlo
//! calls it. Same model and same contact-state logic as the reference step-by-step solve
//! (`PanelSolver::solve_reference`, `contact.rs`), arranged so that a stroke step costs a few
//! dozen floating-point operations.
//!
//! With rigid or linear contact the roller problem of one contact state is linear. Within a
//! state, the unknowns `z` that decide whether the state still holds (positions of free rollers,
//! reactions of held ones) are an affine function of the step's three load coefficients
//! `c = (s, A, N)` (stroke, along-track and normal aerodynamic load), and the six outputs `y`
//! (roller reactions, actuator forces, rolling friction included) are affine in `z` and `c`: the
//! face loads friction sees are affine within a state too, except for a rigid roller held on
//! both faces, whose |reaction| is added step by step. A candidate state (the reference's
//! active-set update) is factored (LDL^t: the system is symmetric positive definite) and tested
//! with one direct solve at the step's loads (for the linear law without touching the stored
//! state: only the state that holds is kept, with its per-roller output coefficients, from
//! which `y` is evaluated). Most states hold for a step or two, so a state's `z` map (four
//! solves with the same factors) is built only when a run of steps is tried with it (below):
//! when a direct solve at the run's far end says the state still holds there. From then on
//! (the step the run is tried from included: its outputs are evaluated after the try, once)
//! its unknowns come from the map (one 4-term evaluation), before from direct solves; the
//! step-by-step walk makes the same tries at the same steps, so both walks take every step's
//! unknowns from the same place. The output map (a 4 x 6 product) is built for the run bounds.
//!
//! When only the summary is wanted, runs of steps are skipped. When the solver is built, the
//! steps are cut into stretches over which each load coefficient is monotone, and each
//! coefficient's second differences are bounded. Over a run of steps inside a stretch, an
//! affine function of the coefficients then lies (1) between the sums of its terms' extreme
//! values, each term being monotone, and (2) within a parabolic envelope of the chord between
//! its values at the run's ends. Entering a contact state, the walk tries the run to the end of
//! the stretch: if the state holds at the run's end, its inner steps are bisected until the
//! bounds of each part show that the state holds inside and that no output can reach the maxima
//! found so far. Otherwise, or if the state turns out to leave the run, it goes on step by step.
//! Bounds carry a rounding margin, so the summary is bit-identical to the step-by-step walk.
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
//! `PanelSolver::fast_summary`, once for the baseline instruction set and once for AVX2 (see
//! there); the run bisection is a loop, not a recursion, so that it can be inlined too.
//!
//! Anything unusual (a factorisation that fails, an active-set iteration that does not settle, a
//! Newton iteration that does not converge) returns `None`, and the caller solves the whole
//! sample with the reference.

use super::condense::Condensed;
use super::contact::{BOTH, ContactLaw, ContactProblem, FREE, LOWER, UPPER};
use super::solver::{
    SampleInputs, SolveSummary, StepLoad, StepResult, Stretches, contact_problem, load_scale,
};
use super::stiffness::{N_ACTUATORS, N_ROLLERS};

/// Active-set updates per step before giving up (as the reference).
const MAX_STATE_UPDATES: u32 = 24;

/// Rounding allowance of the run bounds, relative to the sum of the magnitudes of the terms: the
/// pointwise evaluations at the run's ends and inside it, and the bound itself, each round at
/// most a few times 2^-53 of it.
const BOUND_MARGIN: f64 = 8e-15;

/// LDL^t factors of a symmetric positive definite 4 x 4 matrix (its lower triangle is read).
#[derive(Debug, Clone, Copy, Default)]
struct Ldlt4 {
    l10: f64,
    l20: f64,
    l30: f64,
    l21: f64,
    l31: f64,
    l32: f64,
    inv_d: [f64; 4],
}

impl Ldlt4 {
    /// `None` unless every pivot is positive and finite.
    #[inline(always)]
    fn factor(m: &[[f64; 4]; 4]) -> Option<Ldlt4> {
        Ldlt4::factor_diag(m, &[m[0][0], m[1][1], m[2][2], m[3][3]])
    }

    /// [`Ldlt4::factor`] of `m` with its diagonal replaced by `diag`.
    #[inline(always)]
    fn factor_diag(m: &[[f64; 4]; 4], diag: &[f64; 4]) -> Option<Ldlt4> {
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
    fn solve_rows<const N: usize>(&self, r: &mut [[f64; N]; 4]) {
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
    fn solve(&self, b: [f64; 4]) -> [f64; 4] {
        let mut r = b.map(|v| [v]);
        self.solve_rows(&mut r);
        r.map(|v| v[0])
    }
}

/// One sample, prepared for the walk along the stroke.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Panel {
    /// The roller normal contact problem (`S_ww`, regularising spring, bands, law).
    problem: ContactProblem,
    /// Condensed stiffness, N/m.
    s: [[f64; 6]; 6],
    /// Column `j` of the load transfer `G` (rows w1..w4, a1, a2).
    gt: [[f64; 6]; N_ROLLERS],
    /// Load on the roller normal DOFs per unit stroke, along-track and normal aero load.
    basis: [[f64; 4]; 3],
    /// `S_aa (1, 1)`: actuator forces per unit stroke of both actuators, N/m.
    sa_s: [f64; N_ACTUATORS],
    /// `G_a 1`: actuator share of a unit along-track load at every roller.
    ga_1: [f64; N_ACTUATORS],
    /// `-G_a 1 / 4`: actuator forces per unit total along-track aero load.
    ga_q: [f64; N_ACTUATORS],
    /// State decision tolerances of the rigid law (position m, force N).
    tol_w: f64,
    tol_f: f64,
    /// Rolling friction coefficient.
    mu: f64,
    /// Linear law: `S_ii + eps` (N/m), `eps mid_i` (N), `k lo_i`, `k hi_i` (N), per roller.
    sd: [f64; 4],
    emid: [f64; 4],
    klo: [f64; 4],
    khi: [f64; 4],
}

/// A contact state's maps (see the module documentation).
#[derive(Debug, Clone, Copy, Default)]
struct Maps {
    st: [u8; 4],
    /// The state holds while every `z` stays inside (wlo, whi).
    wlo: [f64; 4],
    whi: [f64; 4],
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
    /// Whether `oc`, `ot` are built.
    outputs: bool,
    /// `y(z, c) = ot[0] + c0 ot[1] + c1 ot[2] + sum_j z_j oc[j]` (+ friction of `abs` rollers);
    /// rows w1..w4 reactions, actuator 1, 2.
    ot: [[f64; 6]; 3],
    oc: [[f64; 6]; 4],
    /// Whether `yt` is built.
    folded: bool,
    /// `y(c)` folded into one affine map, for the run bounds.
    yt: [[f64; 6]; 4],
}

impl Panel {
    /// Prepare a condensed sample. `scale_steps` are the steps that can set the largest load
    /// magnitude (the rigid law's force tolerance is relative to it).
    #[inline(always)]
    pub(crate) fn new(
        cd: &Condensed,
        x: &SampleInputs,
        law: ContactLaw,
        mu: f64,
        scale_steps: &[StepLoad],
    ) -> Panel {
        let s = cd.s;
        let problem = contact_problem(&s, x, law);
        let mut basis = [[0.0; 4]; 3];
        for i in 0..4 {
            basis[0][i] = s[i][4] + s[i][5];
            basis[1][i] = -0.25 * (cd.gt[0][i] + cd.gt[1][i] + cd.gt[2][i] + cd.gt[3][i]);
            basis[2][i] = -0.25;
        }
        let (mut tol_w, mut tol_f) = (0.0, 0.0);
        if matches!(law, ContactLaw::Rigid) {
            (tol_w, tol_f) = problem.tolerances(load_scale(&basis, scale_steps));
        }
        Panel {
            s,
            gt: cd.gt,
            basis,
            sa_s: [s[4][4] + s[4][5], s[5][4] + s[5][5]],
            ga_1: std::array::from_fn(|a| {
                cd.gt[0][4 + a] + cd.gt[1][4 + a] + cd.gt[2][4 + a] + cd.gt[3][4 + a]
            }),
            ga_q: std::array::from_fn(|a| {
                -0.25 * (cd.gt[0][4 + a] + cd.gt[1][4 + a] + cd.gt[2][4 + a] + cd.gt[3][4 + a])
            }),
            tol_w,
            tol_f,
            mu,
            sd: std::array::from_fn(|i| problem.s[i][i] + problem.eps),
            emid: problem.mid.map(|m| problem.eps * m),
            klo: problem.lo.map(|v| linear_k(law) * v),
            khi: problem.hi.map(|v| linear_k(law) * v),
            problem,
        }
    }

    /// The state each roller starts the stroke in (the reference's cold start).
    #[inline(always)]
    fn cold(&self) -> [u8; 4] {
        let p = &self.problem;
        std::array::from_fn(|i| {
            if p.hi[i] <= p.lo[i] && matches!(p.law, ContactLaw::Rigid) {
                BOTH
            } else {
                FREE
            }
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
            _ => {
                std::array::from_fn(|i| u8::from(z[i] < p.lo[i]) | (u8::from(z[i] > p.hi[i]) << 1))
            }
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
        let mut wlo = [f64::NEG_INFINITY; 4];
        let mut whi = [f64::INFINITY; 4];
        let mut alpha = [1.0; 4];
        let mut beta = [0.0; 4];
        let mut gamma = [0.0; 4];
        let delta = [0.0; 4];
        let mut fp = [0.0; 4];
        let fq = [0.0; 4];
        let mut abs = [false; 4];
        let mu = self.mu;
        match p.law {
            ContactLaw::Linear {
                stiffness_n_per_m: k,
            } => return self.factor_linear(maps, st, k),
            ContactLaw::Rigid => {
                for i in 0..4 {
                    held[i] = st[i] != FREE;
                    match st[i] {
                        FREE => {
                            wlo[i] = p.lo[i] - self.tol_w;
                            whi[i] = p.hi[i] + self.tol_w;
                        }
                        LOWER => {
                            pos[i] = p.lo[i];
                            wlo[i] = -self.tol_f;
                            fp[i] = -mu;
                        }
                        UPPER => {
                            pos[i] = p.hi[i];
                            whi[i] = self.tol_f;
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
        maps.wlo = wlo;
        maps.whi = whi;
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
        maps.outputs = false;
        maps.folded = false;
        true
    }

    /// [`Panel::factor`] for the linear law (the positions are the unknowns: no roller is held,
    /// the fields `Maps::new` sets stay as they are).
    #[inline(always)]
    fn factor_linear(&self, maps: &mut Maps, st: [u8; 4], k: f64) -> bool {
        let (diag, r0) = self.linear_system(st, k);
        let Some(l) = Ldlt4::factor_diag(&self.problem.s, &diag) else {
            return false;
        };
        self.commit_linear(maps, st, k, l, r0);
        true
    }

    /// The linear law's system of state `st`: its diagonal (N/m) and the constant part of its
    /// right-hand side (N), per roller.
    #[inline(always)]
    fn linear_system(&self, st: [u8; 4], k: f64) -> ([f64; 4], [f64; 4]) {
        let mut diag = [0.0; 4];
        let mut r0 = [0.0; 4];
        for i in 0..4 {
            let (lf, uf) = (f64::from(st[i] & LOWER), f64::from((st[i] & UPPER) >> 1));
            diag[i] = self.sd[i] + k * (lf + uf);
            r0[i] = self.emid[i] + (lf * self.klo[i] + uf * self.khi[i]);
        }
        (diag, r0)
    }

    /// Store the factored linear-law state `st` in `maps`, with its window and per-roller output
    /// coefficients.
    #[inline(always)]
    fn commit_linear(&self, maps: &mut Maps, st: [u8; 4], k: f64, l: Ldlt4, r0: [f64; 4]) {
        let p = &self.problem;
        for i in 0..4 {
            // 1.0 where the roller presses the face.
            let (lf, uf) = (f64::from(st[i] & LOWER), f64::from((st[i] & UPPER) >> 1));
            // Face forces at zero penetration; reaction -k n z + delta, face load
            // k (u - l) z + (l k lo - u k hi).
            maps.delta[i] = lf * self.klo[i] + uf * self.khi[i];
            maps.gamma[i] = -(k * (lf + uf));
            maps.fp[i] = -self.mu * (k * (uf - lf));
            maps.fq[i] = -self.mu * (lf * self.klo[i] - uf * self.khi[i]);
        }
        for i in 0..4 {
            let (l, u) = (st[i] & LOWER != 0, st[i] & UPPER != 0);
            // Free of a face: that face bounds the window; pressing it: the window lies
            // beyond it.
            let lo_u = if u { p.hi[i] } else { f64::NEG_INFINITY };
            let hi_u = if u { f64::INFINITY } else { p.hi[i] };
            maps.wlo[i] = max2(if l { f64::NEG_INFINITY } else { p.lo[i] }, lo_u);
            maps.whi[i] = min2(if l { p.lo[i] } else { f64::INFINITY }, hi_u);
        }
        maps.st = st;
        maps.ldlt = l;
        maps.r0 = r0;
        maps.full = false;
        maps.outputs = false;
        maps.folded = false;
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
        let mut sum = 0.0;
        for c in 0..4 {
            for i in 0..4 {
                maps.zt[c][i] = r[i][c];
                sum += r[i][c];
            }
        }
        maps.full = true;
        sum.is_finite()
    }

    /// The outputs (w1..w4 reactions, actuator 1, 2; N) of the state in `maps` at unknowns `z`
    /// and coefficients `c`, from its per-roller coefficients.
    #[inline(always)]
    fn y(&self, maps: &Maps, c: [f64; 3], z: &[f64; 4]) -> [f64; 6] {
        let mut y = [0.0; 6];
        for j in 0..4 {
            y[j] = maps.gamma[j] * z[j] + maps.delta[j];
        }
        let w: [f64; 4] = std::array::from_fn(|j| maps.alpha[j] * z[j] + maps.beta[j]);
        for a in 0..N_ACTUATORS {
            let r = &self.s[4 + a];
            y[4 + a] = (self.sa_s[a] * c[0] + self.ga_q[a] * c[1])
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

    /// Build the output map of the state in `maps` (for the run bounds; the same affine map as
    /// [`Panel::y`]).
    #[inline(always)]
    fn outputs(&self, maps: &mut Maps) {
        let mut ot = [[0.0; 6]; 3];
        let mut oc = [[0.0; 6]; 4];
        for j in 0..4 {
            oc[j][j] = maps.gamma[j];
            ot[0][j] += maps.delta[j];
            for a in 0..N_ACTUATORS {
                oc[j][4 + a] = self.s[4 + a][j] * maps.alpha[j];
                ot[0][4 + a] += self.s[4 + a][j] * maps.beta[j];
            }
            if self.mu > 0.0 && !maps.abs[j] {
                for r in 0..6 {
                    oc[j][r] += maps.fp[j] * self.gt[j][r];
                    ot[0][r] += maps.fq[j] * self.gt[j][r];
                }
            }
        }
        for a in 0..N_ACTUATORS {
            ot[1][4 + a] = self.sa_s[a];
            ot[2][4 + a] = self.ga_q[a];
        }
        maps.ot = ot;
        maps.oc = oc;
        maps.outputs = true;
    }

    /// Settle a step with load coefficients `c`: update the contact state from the one in `maps`
    /// until it holds (the reference's active-set iteration), count the updates, and return the
    /// state's unknowns; `None` if a state cannot be factored or the iteration does not settle.
    /// A state is tried with one direct solve; its unknowns come from direct solves until its
    /// maps are built (see [`Panel::try_run`]), from its `z` map after.
    #[inline(always)]
    fn settle(&self, maps: &mut Maps, c: [f64; 3], updates: &mut u32) -> Option<[f64; 4]> {
        let mut it = 0;
        let mut z = if maps.full {
            maps.z(c)
        } else {
            self.direct(maps, c)
        };
        if let ContactLaw::Linear {
            stiffness_n_per_m: k,
        } = self.problem.law
        {
            // The candidates are factored and solved on their own; only the state that holds
            // goes into `maps`.
            let (mut st, mut cand) = (maps.st, None);
            loop {
                let next = self.next_state(&st, &z);
                if next == st {
                    break;
                }
                it += 1;
                if it >= MAX_STATE_UPDATES {
                    return None;
                }
                let (diag, r0) = self.linear_system(next, k);
                let l = Ldlt4::factor_diag(&self.problem.s, &diag)?;
                z = l.solve(self.rhs(&r0, c));
                (st, cand) = (next, Some((l, r0)));
            }
            if let Some((l, r0)) = cand {
                self.commit_linear(maps, st, k, l, r0);
            }
            *updates += it;
            return Some(z);
        }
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

    /// A run try to step `end` at coefficients `c` (both walks make the same tries, at the same
    /// steps): whether the state of `maps` holds there by its maps, and its unknowns there. A
    /// state without maps yet is checked with a direct solve first, and its maps are built only
    /// if that says it holds (most states that start to hold leave again before the stretch
    /// ends); from then on its unknowns come from its maps. `None` if the maps are not finite.
    #[inline(always)]
    fn try_run(&self, maps: &mut Maps, c: [f64; 3]) -> Option<(bool, [f64; 4])> {
        let st = maps.st;
        let holds = |z: &[f64; 4]| self.next_state(&st, z) == st;
        if !maps.full {
            let z = self.direct(maps, c);
            if !holds(&z) {
                return Some((false, z));
            }
            if !self.full(maps) {
                return None;
            }
        }
        let z = maps.z(c);
        Some((holds(&z), z))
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

    /// Fold the output map into `yt` (for [`run_holds`]; the output map must be built).
    #[inline(always)]
    fn fold(&mut self) {
        let mut yt = [self.ot[0], self.ot[1], self.ot[2], [0.0; 6]];
        for (c, row) in yt.iter_mut().enumerate() {
            for j in 0..4 {
                let zc = self.zt[c][j];
                for r in 0..6 {
                    row[r] += zc * self.oc[j][r];
                }
            }
        }
        self.yt = yt;
        self.folded = true;
    }
}

/// The stiffness of the linear law, N/m (0 for the others).
#[inline(always)]
fn linear_k(law: ContactLaw) -> f64 {
    match law {
        ContactLaw::Linear { stiffness_n_per_m } => stiffness_n_per_m,
        _ => 0.0,
    }
}

/// `min(a, b)` for finite values (one instruction, unlike `f64::min` with its NaN rule).
#[inline(always)]
fn min2(a: f64, b: f64) -> f64 {
    if a < b { a } else { b }
}

/// `max(a, b)` for finite values.
#[inline(always)]
fn max2(a: f64, b: f64) -> f64 {
    if a > b { a } else { b }
}

/// One end of a run of steps: its index, coefficients, unknowns and outputs.
#[derive(Debug, Clone, Copy, Default)]
struct End {
    k: usize,
    c: [f64; 3],
    z: [f64; 4],
    y: [f64; 6],
    /// Whether `z` and `y` are the maps' values (not a direct solve's).
    mapped: bool,
    /// Whether `y` is evaluated and recorded in the summary.
    recorded: bool,
}

/// Bounds over the inner steps of a run, strictly between ends `l` and `r` (`n` steps apart, in
/// one monotone stretch with second-difference bounds `curv`), of the rows of the affine map
/// `t[0] + c0 t[1] + c1 t[2] + c2 t[3]` whose values at the ends are `vl`, `vr`: the intersection
/// of two bounds, each valid on its own. (1) Every term `t[j+1] c_j` is monotone over the
/// stretch, so it lies between its values at the first and last inner steps `cp`, `cq`. (2) The
/// deviation of each coefficient from its chord between the ends is at most
/// `curv_j u (n - u) / 2` at `u` steps from `l` (discrete maximum principle), so a row lies
/// within `e u (n - u)` of its chord `vl + (vr - vl) u / n`, `e = sum_j |t[j+1]| curv_j / 2`;
/// the extremes of that envelope over `1 <= u <= n - 1` are at its vertices or ends. Returns
/// (lower, upper, magnitude of the terms at coefficients up to `cmax`).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn run_bounds<const R: usize>(
    t: &[[f64; R]; 4],
    vl: &[f64; R],
    vr: &[f64; R],
    cp: [f64; 3],
    cq: [f64; 3],
    cmax: [f64; 3],
    curv: [f64; 3],
    n: f64,
) -> ([f64; R], [f64; R], [f64; R]) {
    let mut lo = t[0];
    let mut hi = t[0];
    let mut mag = [0.0; R];
    let mut e = [0.0; R];
    for r in 0..R {
        mag[r] = t[0][r].abs();
    }
    for j in 0..3 {
        for r in 0..R {
            let a = t[j + 1][r] * cp[j];
            let b = t[j + 1][r] * cq[j];
            lo[r] += min2(a, b);
            hi[r] += max2(a, b);
            let ta = t[j + 1][r].abs();
            mag[r] += ta * cmax[j];
            e[r] += ta * curv[j];
        }
    }
    let inv_n = 1.0 / n;
    let (u_lo, u_hi) = (1.0, n - 1.0);
    for r in 0..R {
        let sigma = (vr[r] - vl[r]) * inv_n;
        let half = 0.5 * e[r] + f64::MIN_POSITIVE;
        let shift = sigma / (2.0 * half);
        let uu = min2(max2(0.5 * n + shift, u_lo), u_hi);
        let ud = min2(max2(0.5 * n - shift, u_lo), u_hi);
        let up = vl[r] + sigma * uu + half * uu * (n - uu);
        let dn = vl[r] + sigma * ud - half * ud * (n - ud);
        lo[r] = max2(lo[r], dn);
        hi[r] = min2(hi[r], up);
    }
    (lo, hi, mag)
}

#[inline(always)]
fn empty_summary() -> SolveSummary {
    SolveSummary {
        max_actuator_force_n: 0.0,
        max_actuator: 0,
        max_step: 0,
        max_stroke_m: 0.0,
        per_actuator_max_n: [0.0; N_ACTUATORS],
        per_roller_max_n: [0.0; N_ROLLERS],
        fallback_steps: 0,
        contact_iterations: 0,
    }
}

/// Fold one step's outputs (w1..w4 reactions, actuator 1, 2) into the summary. Steps may come
/// in any order: the peak goes to the first (step, actuator) that attains it, as in the
/// reference's sequential pass.
#[inline(always)]
fn record(sum: &mut SolveSummary, step: usize, stroke_m: f64, y: &[f64; 6]) {
    for a in 0..N_ACTUATORS {
        let m = y[4 + a].abs();
        if m > sum.per_actuator_max_n[a] {
            sum.per_actuator_max_n[a] = m;
        }
        if m > sum.max_actuator_force_n
            || (m == sum.max_actuator_force_n && (step, a) < (sum.max_step, sum.max_actuator))
        {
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
fn coefficients(l: &StepLoad) -> [f64; 3] {
    [l.stroke_m, l.aero_along_n, l.aero_normal_n]
}

/// Walk the stroke with rigid or linear contact, step by step; `observe` sees every step.
#[inline(always)]
pub(crate) fn walk_linear(
    panel: &Panel,
    steps: &[StepLoad],
    stretches: &Stretches,
    observe: &mut impl FnMut(&StepResult),
) -> Option<SolveSummary> {
    let n = steps.len();
    let ends = &stretches.ends;
    let runs = n > 0 && ends.last() == Some(&(n - 1));
    let mut sum = empty_summary();
    let mut maps = Maps::new();
    if !panel.factor(&mut maps, panel.cold()) {
        return None;
    }
    // The run tries of `walk_linear_summary`, at the same steps (they decide which states get
    // their maps, and so where the unknowns come from).
    let (mut seg, mut tried) = (0, false);
    for (k, load) in steps.iter().enumerate() {
        let c = coefficients(load);
        let st = maps.st;
        let mut z = panel.settle(&mut maps, c, &mut sum.contact_iterations)?;
        tried &= maps.st == st;
        // The run try due at this step comes before its outputs: if the run holds, the step's
        // unknowns are the maps' values (as in the summary walk).
        if runs && k + 1 < n {
            while ends[seg] <= k {
                seg += 1;
                tried = false;
            }
            let end = ends[seg];
            if !tried && end >= k + 2 {
                tried = true;
                if panel.try_run(&mut maps, coefficients(&steps[end]))?.0 {
                    z = maps.z(c);
                }
            }
        }
        let y = panel.y(&maps, c, &z);
        record(&mut sum, k, load.stroke_m, &y);
        observe(&StepResult {
            step: k,
            stroke_m: load.stroke_m,
            deflection_rad: load.deflection_rad,
            actuator_n: [y[4], y[5]],
            roller_normal_n: [y[0], y[1], y[2], y[3]],
            roller_position_m: maps.positions(&z),
        });
    }
    Some(sum)
}

/// The summary of [`walk_linear`], bit-identical, skipping runs of steps over the monotone
/// `stretches` (see the module documentation).
#[inline(always)]
pub(crate) fn walk_linear_summary(
    panel: &Panel,
    steps: &[StepLoad],
    stretches: &Stretches,
) -> Option<SolveSummary> {
    let n = steps.len();
    let ends = &stretches.ends;
    if n == 0 || ends.last() != Some(&(n - 1)) {
        return walk_linear(panel, steps, stretches, &mut |_| {});
    }
    let mut sum = empty_summary();
    let mut maps = Maps::new();
    if !panel.factor(&mut maps, panel.cold()) {
        return None;
    }
    // Settle step k (the step-by-step walk's step); it is recorded once the run try due there
    // (if any) is made, so that a state whose run holds gives the step its maps' values (the
    // run bounds need them at the ends) without evaluating its outputs twice.
    // (A function rather than a closure: closures are not inlined reliably.)
    #[inline(always)]
    fn settle_at(
        panel: &Panel,
        steps: &[StepLoad],
        k: usize,
        maps: &mut Maps,
        sum: &mut SolveSummary,
    ) -> Option<End> {
        let c = coefficients(&steps[k]);
        let z = panel.settle(maps, c, &mut sum.contact_iterations)?;
        Some(End {
            k,
            c,
            z,
            y: [0.0; 6],
            mapped: maps.full,
            recorded: false,
        })
    }
    let step =
        |k: usize, maps: &mut Maps, sum: &mut SolveSummary| settle_at(panel, steps, k, maps, sum);
    #[inline(always)]
    fn finish_at(
        panel: &Panel,
        steps: &[StepLoad],
        a: &mut End,
        maps: &Maps,
        sum: &mut SolveSummary,
    ) {
        if !a.recorded {
            a.y = panel.y(maps, a.c, &a.z);
            record(sum, a.k, steps[a.k].stroke_m, &a.y);
            a.recorded = true;
        }
    }
    let finish =
        |a: &mut End, maps: &Maps, sum: &mut SolveSummary| finish_at(panel, steps, a, maps, sum);
    let mut a = step(0, &mut maps, &mut sum)?;
    // `a` is the last settled step; `tried` whether the current state's run to the end of the
    // stretch was tried.
    let (mut seg, mut tried) = (0, false);
    while a.k + 1 < n {
        while ends[seg] <= a.k {
            seg += 1;
            tried = false;
        }
        let end = ends[seg];
        if !tried && end >= a.k + 2 {
            tried = true;
            let c = coefficients(&steps[end]);
            let (holds, z) = panel.try_run(&mut maps, c)?;
            if holds {
                if !a.mapped {
                    // Not recorded yet: a state that starts to hold at `a` is recorded with its
                    // maps' values from here on (as the step-by-step walk does).
                    a.z = maps.z(a.c);
                    a.mapped = true;
                }
                finish(&mut a, &maps, &mut sum);
                let y = panel.y(&maps, c, &z);
                let before = sum;
                record(&mut sum, end, steps[end].stroke_m, &y);
                let b = End {
                    k: end,
                    c,
                    z,
                    y,
                    mapped: true,
                    recorded: true,
                };
                if inner_steps(
                    panel,
                    &mut maps,
                    steps,
                    stretches.curvature[seg],
                    a,
                    b,
                    &mut sum,
                ) {
                    a = b;
                    continue;
                }
                // The state leaves the run somewhere inside: forget the run, go step by step.
                sum = before;
            }
        }
        finish(&mut a, &maps, &mut sum);
        let st = maps.st;
        a = step(a.k + 1, &mut maps, &mut sum)?;
        tried &= maps.st == st;
    }
    finish(&mut a, &maps, &mut sum);
    Some(sum)
}

/// Record the steps strictly between ends `l` and `r` of a run in the state of `maps` (both
/// ends are recorded): bisect the run until the bounds of each part show that the state holds
/// inside it and no output can reach the maxima found so far. False if the state does not hold
/// at a step inside. Depth first, left part first, without recursion: the pending right ends
/// are kept as step indices and evaluated again (the same values) when they become current.
#[inline(always)]
fn inner_steps(
    panel: &Panel,
    maps: &mut Maps,
    steps: &[StepLoad],
    curv: [f64; 3],
    l: End,
    r: End,
    sum: &mut SolveSummary,
) -> bool {
    let visit = |k: usize, maps: &Maps, sum: &mut SolveSummary| -> Option<End> {
        let c = coefficients(&steps[k]);
        let z = maps.z(c);
        if panel.next_state(&maps.st, &z) != maps.st {
            return None;
        }
        let y = panel.y(maps, c, &z);
        record(sum, k, steps[k].stroke_m, &y);
        Some(End {
            k,
            c,
            z,
            y,
            mapped: true,
            recorded: true,
        })
    };
    // Every split halves a part: 64 levels cover any run length.
    let mut pending = [0usize; 64];
    let mut top = 0;
    let (mut l, mut cur) = (l, r);
    loop {
        let n = cur.k - l.k;
        let done = if n < 2 {
            true
        } else if n == 2 || maps.any_abs {
            if !(l.k + 1..cur.k).all(|k| visit(k, maps, sum).is_some()) {
                return false;
            }
            true
        } else if run_holds(panel, maps, steps, curv, &l, &cur, sum) {
            true
        } else {
            let Some(m) = visit(l.k + n / 2, maps, sum) else {
                return false;
            };
            pending[top] = cur.k;
            top += 1;
            cur = m;
            false
        };
        if done {
            if top == 0 {
                return true;
            }
            top -= 1;
            l = cur;
            cur = if pending[top] == r.k {
                r
            } else {
                // Visited before, when it was a midpoint: it holds, with the same values.
                let Some(e) = visit(pending[top], maps, sum) else {
                    return false;
                };
                e
            };
        }
    }
}

/// Whether, at every step strictly between ends `l` and `r`, the state of `maps` certainly
/// holds and no output can reach the maxima in `sum` (bounds of [`run_bounds`] with a rounding
/// margin).
#[inline(always)]
fn run_holds(
    panel: &Panel,
    maps: &mut Maps,
    steps: &[StepLoad],
    curv: [f64; 3],
    l: &End,
    r: &End,
    sum: &SolveSummary,
) -> bool {
    let n = (r.k - l.k) as f64;
    let cp = coefficients(&steps[l.k + 1]);
    let cq = coefficients(&steps[r.k - 1]);
    let mut cmax = [0.0; 3];
    for j in 0..3 {
        cmax[j] = max2(l.c[j].abs(), r.c[j].abs());
    }
    let (zl, zh, zmag) = run_bounds(&maps.zt, &l.z, &r.z, cp, cq, cmax, curv, n);
    // The maps and coefficients are finite; finite magnitudes rule out an overflow that the
    // comparisons below (and `min2`, `max2`) would not see.
    let mut ok = (zmag[0] + zmag[1] + zmag[2] + zmag[3]).is_finite();
    for i in 0..4 {
        let m = BOUND_MARGIN * zmag[i];
        ok &= zl[i] - m > maps.wlo[i] && zh[i] + m < maps.whi[i];
    }
    if !ok {
        return false;
    }
    if !maps.outputs {
        panel.outputs(maps);
    }
    if !maps.folded {
        maps.fold();
    }
    let (yl, yh, ymag) = run_bounds(&maps.yt, &l.y, &r.y, cp, cq, cmax, curv, n);
    // The pointwise outputs go through z: their rounding is bounded by the magnitudes of the
    // terms of z and of the output map.
    let mut m = ymag;
    for row in 0..6 {
        m[row] += maps.ot[0][row].abs()
            + cmax[0] * maps.ot[1][row].abs()
            + cmax[1] * maps.ot[2][row].abs();
    }
    for j in 0..4 {
        for row in 0..6 {
            m[row] += maps.oc[j][row].abs() * zmag[j];
        }
    }
    let cur = [
        sum.per_roller_max_n[0],
        sum.per_roller_max_n[1],
        sum.per_roller_max_n[2],
        sum.per_roller_max_n[3],
        sum.per_actuator_max_n[0],
        sum.per_actuator_max_n[1],
    ];
    let mut below = m.iter().sum::<f64>().is_finite();
    for row in 0..6 {
        below &= max2(yl[row].abs(), yh[row].abs()) + BOUND_MARGIN * m[row] < cur[row];
    }
    below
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
fn panel_force(pr: &ContactProblem, w: &[f64; 4], b: &[f64; 4]) -> [f64; 4] {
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
    pr: &ContactProblem,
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
    pr: &ContactProblem,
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
            let mut v = panel.sa_s[a] * load.stroke_m - 0.25 * panel.ga_1[a] * load.aero_along_n;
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
            actuator_n: act,
            roller_normal_n: rw,
            roller_position_m: w,
        });
    }
    Some(sum)
}
