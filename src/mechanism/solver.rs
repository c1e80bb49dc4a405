//! The panel force solver (paper section 2, eq. 3-6), extended with what the multibody model of
//! section 3 adds: clearance, contact compliance, aerodynamic load and rolling friction.
//!
//! Per sample: rotate each track in its (v, w) plane, `K' = T^t K T` (eq. 3), applied as four
//! 2 x 2 rotations on rows and columns; scale by the panel stiffness scale (modulus of
//! elasticity); condense out the free along-track roller DOFs, `S = Kpp - Kpu Kuu^-1 Kup`
//! (eq. 5-6), with a hand-written 4 x 4 Cholesky. Per stroke step: the actuators are displaced
//! together by `s`, the aerodynamic load is applied at the rollers, the roller normal positions
//! follow from the contact problem (`contact.rs`), and the actuator forces and roller reactions
//! follow from `r_p = S a_p + G f_u - f_p`.
//!
//! Loads act on the panel, not on the tracks. The aerodynamic load at roller `j` is `-q_j A`
//! along the panel (opposing deployment) and `+q_j N` along its normal (shares `q_j`, totals
//! `A` and `N` of the step), and it is transformed with the DOFs, `F' = T^t F`, with the same
//! `T` as `K' = T^t K T` (eq. 3). At a track turned by `theta` the part along the track is
//! `f_u = -q_j (A cos theta + N sin theta)`, which the roller cannot react and which reaches
//! the actuators through `G = Kpu Kuu^-1`; the part normal to the track is
//! `f_w = q_j (N cos theta - A sin theta)`, on the roller normal DOF. So the normal load on a
//! turned track loads the actuators even when every other track is aligned, with the sign of
//! the turn: a statically determinate panel shows it by hand (tests/hand_statics.rs). On an
//! arc track the turn is the track's local direction against the panel at each step
//! ([`TrackTurns`]).
//!
//! Two implementations of that model: [`PanelSolver::solve`], [`PanelSolver::solve_observed`]
//! and [`PanelSolver::history`] take the fast path (`condense.rs`, `stroke.rs`: the condensation
//! arranged for speed, and the stroke walked as a piecewise-affine function of the step loads,
//! skipping runs of steps it can bound); [`PanelSolver::solve_reference`] is the straightforward
//! step-by-step solve (this file's `condense` and the general solvers of `contact.rs`). The fast
//! path falls back to the reference for a sample it cannot handle (a matrix that is not exactly
//! symmetric, non-finite inputs, a factorisation or iteration that fails), and the tests hold it
//! to the reference within 1e-9 of the forces. [`PanelSolver::solve`] runs an AVX2 build of
//! the fast path where the CPU has one (chosen at run time; the same bits as the baseline build).
//!
//! Sign conventions: `v` positive in the deployment direction, so a positive actuator force pushes
//! the flap out; `w` positive along the panel normal on the side the aerodynamic load pushes
//! towards; the along-track component of the aerodynamic load opposes deployment. The solver is
//! pure: no I/O, and no allocation in [`PanelSolver::solve`].

use super::condense;
use super::condense::{N_ACTUATORS, N_DOF, N_ROLLERS};
use super::contact::{ContactLaw, ContactWarm};
use super::dims::{MAX_ACTUATORS, MAX_ROLLERS, PerActuator, PerRoller};
pub(crate) use super::sample::{ArcStep, TrackTurns, contact_problem_n, load_scale};
pub use super::sample::{SampleInputs, SolveSummary, StepLoad, StepResult, TrackShape};
use super::stiffness::PanelStiffness;
use super::stroke::{self, Panel};

/// Largest number of prescribed DOFs after condensation (roller normals and actuators).
const MAX_P: usize = MAX_ROLLERS + MAX_ACTUATORS;
/// Largest number of attachment DOFs (`2N + M`).
const MAX_ATT: usize = 2 * MAX_ROLLERS + MAX_ACTUATORS;

/// The per-sample condensed panel of `N` rollers (and the solver's `M` actuators).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Condensed<const N: usize> {
    /// Condensed stiffness over (w1..wN, a1..aM) in its top-left corner, N/m.
    pub(crate) s: [[f64; MAX_P]; MAX_P],
    /// Load transfer `Kpu Kuu^-1` from along-track roller loads to the prescribed DOFs.
    pub(crate) g: [[f64; N]; MAX_P],
}

/// A mechanism prepared for fast repeated solves.
#[derive(Debug, Clone)]
pub struct PanelSolver {
    /// Rollers and actuators.
    n: usize,
    m: usize,
    /// The attachment matrix (extras condensed out), `2N + M` square, row-major, N/m.
    kg: Vec<f64>,
    /// Its largest absolute entry, N/m.
    kmax: f64,
    /// The same matrix as the 4-roller, 2-actuator fast path reads it (zero for other layouts).
    k: [[f64; N_DOF]; N_DOF],
    steps: Vec<StepLoad>,
    contact: ContactLaw,
    friction: f64,
    /// Share of the aerodynamic load at each roller (sums to 1).
    weights: PerRoller,
    /// Whether every share is the same (the fast path's load split).
    uniform: bool,
    track: TrackShape,
    /// Whether the specialised fast path applies: the paper's layout (4 rollers, 2 actuators),
    /// equal load shares, straight tracks and an exactly symmetric matrix.
    fast: bool,
    /// The steps that can set the largest load magnitude (see [`scale_steps`]).
    scale_steps: Vec<StepLoad>,
    /// On arc tracks, each step's share of the arc geometry (empty on straight tracks).
    arc_steps: Vec<ArcStep>,
}

/// The general solve's floor on the regularising spring, relative to the panel's largest
/// stiffness entry. A panel whose supports are statically determinate out of plane (three
/// rollers off one line, two per track on two tracks) has a roller block `S_ww` of rounding
/// noise only, slightly indefinite (a punch file's ten digits of entries near 1e8 N/m leave
/// about 1e-2 N/m): a spring relative to that block would not make the contact problem convex,
/// and its active set would cycle. 1e-8 of the largest entry dominates the noise and moves a
/// force by at most that stiffness times a roller's travel in its band (below a millinewton
/// for the shipped panels). The paper layout's fast path and its reference keep `EPS_REL`
/// alone (their block is a well-conditioned twist stiffness).
pub(crate) const EPS_FLOOR_REL: f64 = 1e-8;

/// The steps not dominated in (|s|, |A|, |N|) by another step. The rigid law's force tolerance
/// is relative to the largest load magnitude over the stroke, a maximum over steps of sums of
/// nonnegative multiples of these three; rounding is monotone, so the maximum over the
/// undominated steps is the same number. All steps if there are many undominated ones (or
/// non-finite values).
fn scale_steps(steps: &[StepLoad]) -> Vec<StepLoad> {
    let key = |l: &StepLoad| {
        [
            l.stroke_m.abs(),
            l.aero_along_n.abs(),
            l.aero_normal_n.abs(),
        ]
    };
    if !steps.iter().all(|l| key(l).iter().all(|v| v.is_finite())) {
        return steps.to_vec();
    }
    let mut order: Vec<usize> = (0..steps.len()).collect();
    // Lexicographically decreasing: any step that dominates another comes first.
    order.sort_by(|&a, &b| {
        key(&steps[b])
            .partial_cmp(&key(&steps[a]))
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    let mut kept: Vec<StepLoad> = Vec::new();
    for i in order {
        let k = key(&steps[i]);
        let dominated = kept.iter().any(|q| {
            let q = key(q);
            q[0] >= k[0] && q[1] >= k[1] && q[2] >= k[2]
        });
        if !dominated {
            kept.push(steps[i]);
            if kept.len() > 64 {
                return steps.to_vec();
            }
        }
    }
    kept
}

/// Calls `$f::<N>($args)` for the solver's roller count `N` (1..=8, checked when the
/// mechanism is read).
macro_rules! by_rollers {
    ($n:expr, $f:ident, $($args:expr),*) => {
        match $n {
            1 => $f::<1>($($args),*),
            2 => $f::<2>($($args),*),
            3 => $f::<3>($($args),*),
            4 => $f::<4>($($args),*),
            5 => $f::<5>($($args),*),
            6 => $f::<6>($($args),*),
            7 => $f::<7>($($args),*),
            8 => $f::<8>($($args),*),
            n => unreachable!("{n} rollers (the mechanism reader allows 1..={MAX_ROLLERS})"),
        }
    };
}

impl PanelSolver {
    /// A solver for a validated stiffness, the stroke steps, a contact law and a rolling
    /// friction coefficient (along-track resistance per unit normal load); the aerodynamic
    /// load is shared equally by the rollers and the tracks are straight until
    /// [`PanelSolver::with_aero_weights`] and [`PanelSolver::with_track`] say otherwise.
    pub fn new(
        stiffness: &PanelStiffness,
        steps: Vec<StepLoad>,
        contact: ContactLaw,
        friction: f64,
    ) -> PanelSolver {
        let layout = stiffness.layout();
        let (n, m) = (layout.rollers, layout.actuators);
        let r = stiffness.reduced();
        let d = layout.attached();
        let kg: Vec<f64> = (0..d * d).map(|i| r[(i / d, i % d)]).collect();
        let mut k = [[0.0; N_DOF]; N_DOF];
        let paper = layout.rollers == N_ROLLERS && layout.actuators == N_ACTUATORS;
        if paper {
            for (i, row) in k.iter_mut().enumerate() {
                for (j, x) in row.iter_mut().enumerate() {
                    *x = kg[i * d + j];
                }
            }
        }
        let mut solver = PanelSolver {
            n,
            m,
            kmax: kg.iter().fold(0.0f64, |a, v| a.max(v.abs())),
            kg,
            k,
            scale_steps: scale_steps(&steps),
            steps,
            contact,
            friction,
            weights: PerRoller::filled(n, 1.0 / n as f64),
            uniform: true,
            track: TrackShape::Straight,
            fast: false,
            arc_steps: Vec::new(),
        };
        solver.update_fast();
        solver
    }

    /// The same solver with the aerodynamic load shared by the rollers in proportion to
    /// `weights` (one per roller, >= 0, not all zero; normalised to sum to 1).
    pub fn with_aero_weights(mut self, weights: &[f64]) -> PanelSolver {
        assert_eq!(weights.len(), self.n, "one aerodynamic weight per roller");
        let total: f64 = weights.iter().sum();
        let w: Vec<f64> = weights.iter().map(|x| x / total).collect();
        self.uniform = w.iter().all(|x| *x == w[0]);
        self.weights = PerRoller::from_slice(&w);
        self.update_fast();
        self
    }

    /// The same solver with another track shape.
    pub fn with_track(mut self, track: TrackShape) -> PanelSolver {
        self.track = track;
        self.arc_steps = match track {
            TrackShape::Straight => Vec::new(),
            TrackShape::Arc { radius_m } => self
                .steps
                .iter()
                .map(|l| ArcStep::new(radius_m, l.stroke_m))
                .collect(),
        };
        self.update_fast();
        self
    }

    /// Whether the specialised fast path applies (see the `fast` field).
    fn update_fast(&mut self) {
        let d = 2 * self.n + self.m;
        self.fast = self.n == N_ROLLERS
            && self.m == N_ACTUATORS
            && self.uniform
            && self.track == TrackShape::Straight
            && (0..d).all(|i| (0..i).all(|j| self.kg[i * d + j] == self.kg[j * d + i]));
    }

    /// The stroke steps.
    pub fn steps(&self) -> &[StepLoad] {
        &self.steps
    }

    /// Number of rollers.
    pub fn rollers(&self) -> usize {
        self.n
    }

    /// Number of actuators.
    pub fn actuators(&self) -> usize {
        self.m
    }

    /// Share of the aerodynamic load at each roller.
    pub fn aero_weights(&self) -> &[f64] {
        &self.weights
    }

    /// The track shape.
    pub fn track(&self) -> TrackShape {
        self.track
    }

    /// Eq. 3 (rotation of each track) and eq. 5-6 (condensation), scaled, for `N` rollers.
    fn condense<const N: usize>(&self, x: &SampleInputs) -> Condensed<N> {
        let m = self.m;
        let d = 2 * N + m;
        let mut k = [[0.0; MAX_ATT]; MAX_ATT];
        for (r, row) in k.iter_mut().enumerate().take(d) {
            row[..d].copy_from_slice(&self.kg[r * d..(r + 1) * d]);
        }
        for i in 0..N {
            let th = x.misalign_rad[i];
            if th == 0.0 {
                continue;
            }
            let (s, c) = th.sin_cos();
            let (vi, wi) = (i, N + i);
            // K T: columns vi, wi.
            for row in k.iter_mut().take(d) {
                let kv = row[vi];
                let kw = row[wi];
                row[vi] = c * kv - s * kw;
                row[wi] = s * kv + c * kw;
            }
            // T^t (K T): rows vi, wi.
            let rv = k[vi];
            let rw = k[wi];
            for col in 0..d {
                k[vi][col] = c * rv[col] - s * rw[col];
                k[wi][col] = s * rv[col] + c * rw[col];
            }
        }
        let sc = x.stiffness_scale;
        let p = N + m;
        // Cholesky of Kuu (N x N), positive definite by validation.
        let mut l = [[0.0; N]; N];
        for i in 0..N {
            for j in 0..=i {
                let mut sum = k[i][j];
                for q in 0..j {
                    sum -= l[i][q] * l[j][q];
                }
                if i == j {
                    l[i][i] = sum.max(f64::MIN_POSITIVE).sqrt();
                } else {
                    l[i][j] = sum / l[j][j];
                }
            }
        }
        // X = Kuu^-1 Kup (N x P), column by column.
        let mut xm = [[0.0; MAX_P]; N];
        for c in 0..p {
            let mut y = [0.0; N];
            for i in 0..N {
                let mut sum = k[i][N + c];
                for q in 0..i {
                    sum -= l[i][q] * y[q];
                }
                y[i] = sum / l[i][i];
            }
            for i in (0..N).rev() {
                let mut sum = y[i];
                for q in (i + 1)..N {
                    sum -= l[q][i] * xm[q][c];
                }
                xm[i][c] = sum / l[i][i];
            }
        }
        let mut s = [[0.0; MAX_P]; MAX_P];
        let mut g = [[0.0; N]; MAX_P];
        for r in 0..p {
            for c in 0..p {
                let mut sum = k[N + r][N + c];
                for q in 0..N {
                    sum -= k[N + r][q] * xm[q][c];
                }
                s[r][c] = sum * sc;
            }
            for q in 0..N {
                // G = Kpu Kuu^-1 = X^t (Kuu symmetric); independent of the stiffness scale.
                g[r][q] = xm[q][r];
            }
        }
        Condensed { s, g }
    }

    /// `f` of the sample prepared for the fast path (`stroke.rs`): `None` if the fast path does
    /// not apply to this solver or sample. (A callback rather than a returned `Panel`, which
    /// would be copied.)
    #[inline(always)]
    fn with_fast_panel<R>(
        &self,
        x: &SampleInputs,
        f: impl FnOnce(&Panel) -> Option<R>,
    ) -> Option<R> {
        if !self.fast || !Self::fast_inputs(x) {
            return None;
        }
        let cd = condense::condense(&self.k, x)?;
        let panel = Panel::new(&cd, x, self.contact, self.mu(x), &self.scale_steps);
        f(&panel)
    }

    /// The fast path, every step observed.
    fn solve_fast(
        &self,
        x: &SampleInputs,
        observe: &mut impl FnMut(&StepResult),
    ) -> Option<SolveSummary> {
        if let ContactLaw::Linear { stiffness_n_per_m } = self.contact {
            if !self.fast || !Self::fast_inputs(x) {
                return None;
            }
            return stroke::spring::portable::solve(
                &self.k,
                x,
                stiffness_n_per_m,
                self.mu(x),
                &self.steps,
                observe,
            );
        }
        self.with_fast_panel(x, |panel| match self.contact {
            ContactLaw::PowerLaw { .. } => stroke::walk_power(panel, &self.steps, observe),
            _ => stroke::walk_linear(panel, &self.steps, observe),
        })
    }

    /// Solve the force history of one sample, calling `observe` at every step; returns the peaks.
    /// Allocation-free.
    pub fn solve_observed(
        &self,
        x: &SampleInputs,
        mut observe: impl FnMut(&StepResult),
    ) -> SolveSummary {
        // A dry run first, so that a sample the fast path gives up on mid-stroke is observed once,
        // by the reference; the fast path is deterministic, so the second run succeeds too.
        if self.fast
            && self.solve_fast(x, &mut |_| {}).is_some()
            && let Some(s) = self.solve_fast(x, &mut observe)
        {
            return s;
        }
        self.solve_reference(x, observe)
    }

    /// The reference solve, for any number of rollers and actuators: condensation, then the
    /// contact problem step by step with the general active-set and Newton solvers of
    /// `contact.rs`. The solve of every layout but the paper's; for the paper's layout slower
    /// than [`PanelSolver::solve`]'s fast path and equal to it within rounding, kept as its
    /// fallback and as the oracle of its tests. Allocation-free.
    #[doc(hidden)]
    pub fn solve_reference(
        &self,
        x: &SampleInputs,
        mut observe: impl FnMut(&StepResult),
    ) -> SolveSummary {
        debug_assert_eq!(
            x.rollers(),
            self.n,
            "sample inputs for another roller count"
        );
        fn go<const N: usize>(
            s: &PanelSolver,
            x: &SampleInputs,
            o: &mut dyn FnMut(&StepResult),
        ) -> SolveSummary {
            s.solve_general::<N>(x, o)
        }
        by_rollers!(self.n, go, self, x, &mut observe)
    }

    fn solve_general<const N: usize>(
        &self,
        x: &SampleInputs,
        observe: &mut dyn FnMut(&StepResult),
    ) -> SolveSummary {
        let (n, m) = (N, self.m);
        let cd = self.condense::<N>(x);
        let mut sww = [[0.0; N]; N];
        for i in 0..N {
            sww[i].copy_from_slice(&cd.s[i][..N]);
        }
        let floor = if self.fast {
            0.0
        } else {
            EPS_FLOOR_REL * self.kmax * x.stiffness_scale
        };
        let mut problem = contact_problem_n(sww, x, self.contact, floor);
        let mut warm: ContactWarm<N> = problem.cold();
        // The load on the roller normal DOFs at a step is b = s beta_s + A beta_a + N beta_n for
        // stroke s, total along-track aero load A and total normal aero load N: beta_s = S_wa 1
        // (every actuator moves by s). The aerodynamic load acts on the panel: at roller j,
        // -q_j A along the panel and +q_j N along its normal (shares q). At a track turned by
        // theta_j it is transformed with the DOFs, F' = T^t F (eq. 3): along the track
        // f_u,j = -q_j (A cos theta_j + N sin theta_j), normal to it
        // f_w,j = q_j (N cos theta_j - A sin theta_j). The roller loads reach the prescribed DOFs
        // as G f_u - f_w, so beta_a = -G_w (q cos) + q sin and beta_n = -G_w (q sin) - q cos.
        let mut turn = TrackTurns::<N>::new(x, self.track);
        let mut basis = [[0.0; N]; 3];
        let mut ga_q = [0.0; MAX_ACTUATORS];
        let mut gn_q = [0.0; MAX_ACTUATORS];
        let mut sa_s = [0.0; MAX_ACTUATORS];
        for a in 0..m {
            let mut v = cd.s[n + a][n];
            for b in 1..m {
                v += cd.s[n + a][n + b];
            }
            sa_s[a] = v;
        }
        // Actuators rigged apart: actuator a sits at s + d_a, so the prescribed DOFs take the
        // constant load S_pa d besides the stroke's; the step's stroke term is then
        // s beta_s + S_wa d with coefficient 1, rebuilt at every step.
        let rigged = x.rigged();
        let mut rig_w = [0.0; N];
        let mut rig_a = [0.0; MAX_ACTUATORS];
        if rigged {
            for (r, v) in rig_w.iter_mut().enumerate() {
                *v = (0..m)
                    .map(|b| cd.s[r][n + b] * x.actuator_offset_m[b])
                    .sum();
            }
            for (a, v) in rig_a.iter_mut().enumerate().take(m) {
                *v = (0..m)
                    .map(|b| cd.s[n + a][n + b] * x.actuator_offset_m[b])
                    .sum();
            }
        }
        let k_aero = x.aero_scale;
        let load_basis = |turn: &TrackTurns<N>,
                          basis: &mut [[f64; N]; 3],
                          ga_q: &mut [f64; MAX_ACTUATORS],
                          gn_q: &mut [f64; MAX_ACTUATORS]| {
            for i in 0..N {
                let mut bs = cd.s[i][n];
                for a in 1..m {
                    bs += cd.s[i][n + a];
                }
                basis[0][i] = bs;
                basis[1][i] = k_aero * (turn.q_sin[i] - self.shared_turned(&cd.g[i], &turn.cos));
                basis[2][i] = -k_aero * (self.shared_turned(&cd.g[i], &turn.sin) + turn.q_cos[i]);
            }
            for a in 0..m {
                ga_q[a] = k_aero * self.shared_turned(&cd.g[n + a], &turn.cos);
                gn_q[a] = k_aero * self.shared_turned(&cd.g[n + a], &turn.sin);
            }
        };
        turn.shares(&self.weights);
        load_basis(&turn, &mut basis, &mut ga_q, &mut gn_q);
        let tols = problem.tolerances(
            load_scale(&basis, &self.steps) + rig_w.iter().fold(0.0f64, |m, v| m.max(v.abs())),
        );
        let mu = self.mu(x);
        let stroke_basis = basis[0];
        let mut aff = None;
        let mut w = [0.0; N];
        let mut rw = [0.0; N];
        let mut summary = SolveSummary {
            max_actuator_force_n: 0.0,
            max_actuator: 0,
            max_step: 0,
            max_stroke_m: 0.0,
            per_actuator_max_n: PerActuator::zeros(m),
            per_roller_max_n: PerRoller::zeros(n),
            fallback_steps: 0,
            contact_iterations: 0,
        };
        let arc = self.track != TrackShape::Straight;
        // On arc tracks the step's geometry comes from `arc_steps` and each roller's tan(theta)
        // from here: the bits of `TrackShape::arc_shift` and `local_turn`, without their
        // per-step sines and tangents.
        let mut tan_theta = [0.0; N];
        if arc {
            for (t, th) in tan_theta.iter_mut().zip(x.misalign_rad.iter()) {
                *t = th.tan();
            }
        }
        // The affine map of a state serves the following steps only when neither the problem
        // nor the basis changes along the stroke; otherwise each step is the state's direct
        // solve, and building the map would be wasted.
        let keep_affine = !arc && !rigged;
        for (step, load) in self.steps.iter().enumerate() {
            let s = load.stroke_m;
            if arc {
                // The track positions move along the stroke, and each misaligned track's local
                // direction turns against the panel's: the state's affine map (built for other
                // face positions and loads) does not carry over.
                let a = &self.arc_steps[step];
                for i in 0..N {
                    let d = x.offset_m[i] + tan_theta[i] * a.shift;
                    problem.mid[i] = d;
                    problem.lo[i] = d - 0.5 * x.clearance_m[i];
                    problem.hi[i] = d + 0.5 * x.clearance_m[i];
                }
                turn.at_arc_step(x, a);
                turn.shares(&self.weights);
                load_basis(&turn, &mut basis, &mut ga_q, &mut gn_q);
                aff = None;
            }
            let mut c = [s, load.aero_along_n, load.aero_normal_n];
            if rigged {
                for i in 0..N {
                    basis[0][i] = stroke_basis[i] * s + rig_w[i];
                }
                c[0] = 1.0;
                aff = None;
            }
            let (fallback, iterations) = problem.step(
                &mut warm,
                &mut aff,
                &basis,
                c,
                tols,
                keep_affine,
                &mut w,
                &mut rw,
            );
            // Actuator forces: r_a = S_aw w + S_aa 1 s + G_a f_u, with f_u the turned aero load
            // above plus rolling friction below.
            let mut act = PerActuator::zeros(m);
            for a in 0..m {
                let r = n + a;
                let mut v =
                    sa_s[a] * s - ga_q[a] * load.aero_along_n - gn_q[a] * load.aero_normal_n
                        + rig_a[a];
                for i in 0..N {
                    v += cd.s[r][i] * w[i];
                }
                act[a] = v;
            }
            if mu > 0.0 {
                // Rolling friction from the frictionless face loads, one explicit pass: the extra
                // along-track load reaches the actuators through G_a and changes the normal
                // reactions through G_w (the panel's v-w coupling); its effect on the roller
                // positions is second order and neglected.
                let face = problem.face_loads(&w, &rw);
                let mut df = [0.0; N];
                for j in 0..N {
                    df[j] = -mu * face[j];
                }
                for (r, row) in cd.g.iter().enumerate().take(n + m) {
                    let mut v = 0.0;
                    for j in 0..N {
                        v += row[j] * df[j];
                    }
                    if r < n {
                        rw[r] += v;
                    } else {
                        act[r - n] += v;
                    }
                }
            }
            if fallback {
                summary.fallback_steps += 1;
            }
            summary.contact_iterations += iterations;
            for (a, f) in act.iter().enumerate() {
                let mag = f.abs();
                if mag > summary.per_actuator_max_n[a] {
                    summary.per_actuator_max_n[a] = mag;
                }
                if mag > summary.max_actuator_force_n {
                    summary.max_actuator_force_n = mag;
                    summary.max_actuator = a;
                    summary.max_step = step;
                    summary.max_stroke_m = s;
                }
            }
            for i in 0..N {
                summary.per_roller_max_n[i] = summary.per_roller_max_n[i].max(rw[i].abs());
            }
            observe(&StepResult {
                step,
                stroke_m: s,
                deflection_rad: load.deflection_rad,
                actuator_n: act,
                roller_normal_n: PerRoller::from_slice(&rw),
                roller_position_m: PerRoller::from_slice(&w),
            });
        }
        summary
    }

    /// `sum_j q_j t_j row_j` for the load shares `q` and per-roller factors `t` (with equal
    /// shares `q_0 sum_j t_j row_j`, the fast path's order of operations).
    #[inline(always)]
    fn shared_turned<const N: usize>(&self, row: &[f64], t: &[f64; N]) -> f64 {
        let q = &self.weights;
        if self.uniform {
            let mut v = t[0] * row[0];
            for j in 1..N {
                v += t[j] * row[j];
            }
            q[0] * v
        } else {
            (0..N).map(|j| (q[j] * t[j]) * row[j]).sum()
        }
    }

    /// Peak figures of one sample. Allocation-free: this is the Monte Carlo's per-sample call.
    pub fn solve(&self, x: &SampleInputs) -> SolveSummary {
        if self.fast
            && let Some(s) = self.fast_summary(x)
        {
            return s;
        }
        self.solve_reference(x, |_| {})
    }

    /// The fast path's summary (`None`: the fast path gave up), compiled for AVX2 where the CPU
    /// has it. The same IEEE operations in the same order either way (AVX2 without FMA gives
    /// the compiler 3-operand and 4-wide instructions, not other arithmetic), so the results are
    /// bit-identical on every machine; a test holds the two builds to that.
    #[inline]
    fn fast_summary(&self, x: &SampleInputs) -> Option<SolveSummary> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above), the one requirement of the
            // `target_feature` function.
            return unsafe { self.fast_summary_avx2(x) };
        }
        self.fast_summary_body(x, false)
    }

    /// [`PanelSolver::fast_summary_body`] compiled for AVX2 (the whole fast path is inlined).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn fast_summary_avx2(&self, x: &SampleInputs) -> Option<SolveSummary> {
        self.fast_summary_body(x, true)
    }

    /// The fast path's summary, for any instruction set. (Written out rather than through
    /// [`PanelSolver::with_fast_panel`]'s closure, which LLVM kept out of line, so that the
    /// whole walk is compiled into the AVX2 build.)
    /// The power law keeps the closure (inlining its Newton walk made it slower).
    #[inline(always)]
    fn fast_summary_body(&self, x: &SampleInputs, avx2: bool) -> Option<SolveSummary> {
        if let ContactLaw::PowerLaw { .. } = self.contact {
            return self.with_fast_panel(x, |panel| {
                stroke::walk_power(panel, &self.steps, &mut |_| {})
            });
        }
        if !self.fast || !Self::fast_inputs(x) {
            return None;
        }
        if let ContactLaw::Linear { stiffness_n_per_m } = self.contact {
            let (k, mu, steps) = (&self.k, self.mu(x), &self.steps[..]);
            #[cfg(target_arch = "x86_64")]
            if avx2 {
                // SAFETY: `avx2` is only set by the AVX2 build, which runs after the CPU was
                // checked for AVX2.
                return unsafe {
                    stroke::spring::avx2::solve(k, x, stiffness_n_per_m, mu, steps, &mut |_| {})
                };
            }
            return stroke::spring::portable::solve(
                k,
                x,
                stiffness_n_per_m,
                mu,
                steps,
                &mut |_| {},
            );
        }
        let cd = condense::condense(&self.k, x)?;
        let panel = Panel::new(&cd, x, self.contact, self.mu(x), &self.scale_steps);
        stroke::walk_linear(&panel, &self.steps, &mut |_| {})
    }

    /// The rolling friction coefficient of sample `x`.
    #[inline(always)]
    fn mu(&self, x: &SampleInputs) -> f64 {
        x.friction.unwrap_or(self.friction)
    }

    /// Whether the fast path takes sample `x`: every input finite and the actuators rigged
    /// together (else the reference solve decides).
    #[inline(always)]
    fn fast_inputs(x: &SampleInputs) -> bool {
        Self::finite_inputs(x)
            && !x.rigged()
            && (x.aero_scale + x.friction.unwrap_or(0.0)).is_finite()
    }

    /// Whether every sampled input of the fast path's four rollers is finite (else the
    /// reference solve decides); only the paper layout's fast path asks.
    #[inline(always)]
    fn finite_inputs(x: &SampleInputs) -> bool {
        // A NaN or infinite input makes the sum non-finite; a sum that overflows with finite
        // inputs (far outside any physical sample) only sends the sample to the reference.
        let mut acc = [x.stiffness_scale, 0.0, 0.0, 0.0];
        for v in [&x.misalign_rad, &x.offset_m, &x.clearance_m] {
            for i in 0..4 {
                acc[i] += v[i];
            }
        }
        ((acc[0] + acc[1]) + (acc[2] + acc[3])).is_finite()
    }

    /// The whole force history of one sample (allocates one `Vec`).
    pub fn history(&self, x: &SampleInputs) -> (Vec<StepResult>, SolveSummary) {
        let mut v = Vec::with_capacity(self.steps.len());
        let s = self.solve_observed(x, |r| v.push(*r));
        (v, s)
    }
}

/// Stroke steps from retracted to full stroke: deflection proportional to stroke, aerodynamic
/// load proportional to deflection (paper section 3.2: "proportional to the flap deployment angle,
/// maximum at maximum deployment"), normal to the panel, resolved along and normal to the tracks
/// as on an inclined plane at the deflection angle (paper section 5).
pub fn stroke_steps(
    stroke_m: f64,
    steps: usize,
    deflection_full_rad: f64,
    aero_total_full_n: f64,
) -> Vec<StepLoad> {
    let n = steps.max(1);
    (0..n)
        .map(|k| {
            let frac = if n == 1 {
                1.0
            } else {
                k as f64 / (n - 1) as f64
            };
            let d = deflection_full_rad * frac;
            let load = aero_total_full_n * frac;
            StepLoad {
                stroke_m: stroke_m * frac,
                deflection_rad: d,
                aero_along_n: load * d.sin(),
                aero_normal_n: load * d.cos(),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::super::sample::EPS_REL;
    use super::super::stiffness::tests::table1_stiffness;
    use super::*;

    fn rigid_solver(stroke: f64, steps: usize) -> PanelSolver {
        PanelSolver::new(
            &table1_stiffness(),
            stroke_steps(stroke, steps, 0.0, 0.0),
            ContactLaw::Rigid,
            0.0,
        )
    }

    fn at_roller1(theta: f64) -> SampleInputs {
        let mut x = SampleInputs::aligned(4);
        x.misalign_rad[0] = theta;
        x
    }

    #[test]
    fn table2_is_reproduced() {
        // Paper Table 2: theta = 45 deg at roller 1, a_p = (0,0,0,0,0.4,0.4) m.
        let solver = rigid_solver(0.4, 2);
        let (h, sum) = solver.history(&at_roller1(std::f64::consts::FRAC_PI_4));
        let last = h.last().unwrap();
        let expect_w = [-166.5e3, 117.7e3, -117.7e3, 117.7e3];
        for i in 0..4 {
            assert!(
                (last.roller_normal_n[i] - expect_w[i]).abs() < 50.0,
                "w{}: {}",
                i + 1,
                last.roller_normal_n[i]
            );
        }
        assert!((last.actuator_n[0] - 147.8e3).abs() < 50.0, "{:?}", last);
        assert!((last.actuator_n[1] + 30.1e3).abs() < 50.0, "{:?}", last);
        assert!((sum.max_actuator_force_n - 147.8e3).abs() < 50.0);
        assert_eq!(sum.max_actuator, 0);
    }

    /// The shipped flap's mechanism: paper Table 1, 0.4 m stroke, 22 deg, 20 kN aero load.
    fn flap_solver(contact: ContactLaw, friction: f64) -> PanelSolver {
        PanelSolver::new(
            &table1_stiffness(),
            stroke_steps(0.4, 21, 22f64.to_radians(), 20e3),
            contact,
            friction,
        )
    }

    fn with(theta_deg: f64, clearance: f64) -> SampleInputs {
        let mut x = at_roller1(theta_deg.to_radians());
        x.clearance_m = [clearance; 4].into();
        x
    }

    #[test]
    fn general_case_matches_an_independent_numpy_condensation() {
        // numpy: T per eq. 3 for all four tracks, S = Kpp - Kpu Kuu^-1 Kup, times 1.3, times
        // a_p = (0, 0, 0, 0, 0.25, 0.25) m.
        let expect_kn = [
            -1.85433552,
            1.85482999,
            -1.85383843,
            1.85641663,
            -0.12888275,
            0.13191148,
        ];
        let solver = rigid_solver(0.25, 2);
        let mut x = SampleInputs::aligned(4);
        x.misalign_rad = [1.5f64, -2.0, 0.7, 3.1].map(f64::to_radians).into();
        x.stiffness_scale = 1.3;
        let (h, _) = solver.history(&x);
        let last = h.last().unwrap();
        for i in 0..4 {
            assert!((last.roller_normal_n[i] - expect_kn[i] * 1e3).abs() < 1e-4);
        }
        assert!((last.actuator_n[0] - expect_kn[4] * 1e3).abs() < 1e-4);
        assert!((last.actuator_n[1] - expect_kn[5] * 1e3).abs() < 1e-4);
    }

    #[test]
    fn force_grows_with_the_square_of_misalignment_and_linearly_with_stiffness() {
        let solver = rigid_solver(0.4, 21);
        let f = |deg: f64, k: f64| {
            let mut x = at_roller1(deg.to_radians());
            x.stiffness_scale = k;
            solver.solve(&x).max_actuator_force_n
        };
        // DESIGN.md: about 0.36 kN at 3 deg and 0.4 m (numpy condensation: 354.76 N).
        assert!((f(3.0, 1.0) - 354.76).abs() < 0.05, "{}", f(3.0, 1.0));
        // Quadratic in small misalignment: the even part of the signed left-actuator force
        // (Table 1's small v-w coupling adds an odd part, its rounding an aligned residual)
        // quadruples when theta doubles: sin^2(2 deg) / sin^2(1 deg) = 3.9988.
        let v7 = |deg: f64| {
            solver
                .history(&at_roller1(deg.to_radians()))
                .0
                .last()
                .unwrap()
                .actuator_n[0]
        };
        let even = |deg: f64| 0.5 * (v7(deg) + v7(-deg)) - v7(0.0);
        let r = even(2.0) / even(1.0);
        assert!((r - 3.9988).abs() < 0.005, "{r}");
        let mut last = v7(0.0);
        for d in [0.5, 1.0, 2.0, 3.0, 4.0, 5.0] {
            let v = v7(d);
            assert!(v > last, "not increasing at {d} deg");
            last = v;
        }
        // Exactly linear in the stiffness scale (rigid contact, no clearance, no aero load).
        for k in [0.25, 0.5, 2.0, 3.7] {
            let ratio = f(3.0, k) / f(3.0, 1.0);
            assert!((ratio - k).abs() < 1e-12 * k, "{k}: {ratio}");
        }
    }

    #[test]
    fn aligned_tracks_clearance_does_not_change_the_force() {
        // Paper section 3.3, Fig. 4: with aligned tracks the clearance does not affect the force.
        let solver = flap_solver(
            ContactLaw::Linear {
                stiffness_n_per_m: 2e8,
            },
            0.0,
        );
        let f0 = solver.solve(&with(0.0, 0.0));
        let fc = solver.solve(&with(0.0, 0.27e-3));
        assert!(
            (f0.max_actuator_force_n - fc.max_actuator_force_n).abs()
                < 1e-4 * f0.max_actuator_force_n,
            "{} vs {}",
            f0.max_actuator_force_n,
            fc.max_actuator_force_n
        );
        // And the actuators carry the along-track part of the aero load: 20 kN sin 22 deg =
        // 7492.1 N in total, less the Table 1 rounding residual (about 50 N at 0.4 m).
        let (h, _) = solver.history(&with(0.0, 0.27e-3));
        let last = h.last().unwrap();
        let total = last.actuator_n[0] + last.actuator_n[1];
        assert!(
            (total - 20e3 * 22f64.to_radians().sin()).abs() < 60.0,
            "{total}"
        );
    }

    #[test]
    fn misaligned_tracks_clearance_acts_as_a_smaller_misalignment() {
        // Paper section 3.3, Fig. 5: at 3 deg, a 0.27 mm clearance lowers the force, like a
        // smaller misalignment. Independent estimate: the four rollers can each take up c/2 of
        // the twist pattern w1 - w2 + w3 - w4, so the twist the panel must carry at full stroke
        // shrinks from s sin(theta) to s sin(theta) - 2c.
        let mut drops = Vec::new();
        for aero in [0.0, 20e3] {
            let solver = PanelSolver::new(
                &table1_stiffness(),
                stroke_steps(0.4, 21, 22f64.to_radians(), aero),
                ContactLaw::Rigid,
                0.0,
            );
            let c = 0.27e-3;
            let f0 = solver.solve(&with(3.0, 0.0)).max_actuator_force_n;
            let fc = solver.solve(&with(3.0, c)).max_actuator_force_n;
            assert!(fc < f0, "aero {aero}: {fc} !< {f0}");
            // Solve the equivalent misalignment with zero clearance.
            let f = |t: f64| solver.solve(&with(t, 0.0)).max_actuator_force_n;
            let (mut a, mut b) = (0.0, 3.0);
            for _ in 0..80 {
                let m = 0.5 * (a + b);
                if f(m) < fc { a = m } else { b = m }
            }
            let theta_eq = 0.5 * (a + b);
            assert!((f(theta_eq) - fc).abs() < 1e-6 * fc);
            assert!(theta_eq < 3.0);
            drops.push(f0 - fc);
            if aero == 0.0 {
                // The twist reaction is proportional to s sin(theta) - 2c and reaches the
                // actuator through the track angle, F ~ sin(theta) (s sin(theta) - 2c), so the
                // equivalent misalignment has sin^2(theta_eq) = sin(theta) (sin(theta) - 2c/s).
                let st = 3f64.to_radians().sin();
                let predicted = (st * (st - 2.0 * c / 0.4)).sqrt().asin().to_degrees();
                assert!(
                    (theta_eq - predicted).abs() < 0.002,
                    "equivalent {theta_eq} deg, predicted {predicted} deg"
                );
            }
        }
        // The clearance relieves the twist, which does not depend on the aerodynamic load.
        assert!((drops[0] - drops[1]).abs() < 0.05 * drops[0], "{drops:?}");
    }

    #[test]
    fn preload_raises_or_lowers_the_force_with_its_sign() {
        // A position misfit of roller 1 (track offset d, no clearance) twists the panel before it
        // moves: the preload adds to or subtracts from the misalignment's own twist.
        let solver = rigid_solver(0.4, 21);
        let f = |deg: f64, d: f64| {
            let mut x = at_roller1(deg.to_radians());
            x.offset_m[0] = d;
            solver.solve(&x).max_actuator_force_n
        };
        let base = f(3.0, 0.0);
        let d = 2e-3;
        let (plus, minus) = (f(3.0, d), f(3.0, -d));
        // Which sign helps depends on the misalignment's sign: mirror it. (Mirroring is exact
        // but for Table 1's small v-w coupling terms, hence 5 %.)
        let base_m = f(-3.0, 0.0);
        let (plus_m, minus_m) = (f(-3.0, d), f(-3.0, -d));
        assert!(
            (plus - base) * (minus - base) < 0.0,
            "{plus} {base} {minus}"
        );
        assert!(plus < base, "{plus} {base}");
        assert!(((plus - base) - (minus_m - base_m)).abs() < 0.05 * (plus - base).abs());
        assert!(((minus - base) - (plus_m - base_m)).abs() < 0.05 * (minus - base).abs());
        // Linear in the misfit: +d and -d move the force by the same amount.
        assert!(((plus - base) + (minus - base)).abs() < 1e-6 * base);
        assert!((plus - base).abs() > 0.05 * base);
    }

    #[test]
    fn stiff_compliant_contact_converges_to_rigid() {
        let rigid = flap_solver(ContactLaw::Rigid, 0.0)
            .solve(&with(3.0, 0.27e-3))
            .max_actuator_force_n;
        let mut last_err = f64::INFINITY;
        for k in [1e7, 1e8, 1e9, 1e10, 1e11] {
            let lin = flap_solver(
                ContactLaw::Linear {
                    stiffness_n_per_m: k,
                },
                0.0,
            )
            .solve(&with(3.0, 0.27e-3))
            .max_actuator_force_n;
            let err = (lin - rigid).abs() / rigid;
            assert!(err < last_err, "k = {k}: {err} not below {last_err}");
            last_err = err;
        }
        assert!(last_err < 1e-5, "{last_err}");
        let hertz = flap_solver(
            ContactLaw::PowerLaw {
                coefficient: 1e14,
                exponent: 1.5,
            },
            0.0,
        )
        .solve(&with(3.0, 0.27e-3))
        .max_actuator_force_n;
        assert!((hertz - rigid).abs() / rigid < 1e-3, "{hertz} vs {rigid}");
    }

    /// A Monte Carlo-like sample over the brief's ranges: misalignment +/-6 deg, offsets
    /// +/-0.5 mm, clearances -0.1..0.4 mm, stiffness scale 0.7..1.3.
    fn random_sample(rng: &mut rand::rngs::ChaCha8Rng) -> SampleInputs {
        use rand::RngExt;
        let mut x = SampleInputs::aligned(4);
        for i in 0..4 {
            x.misalign_rad[i] = rng.random_range(-6.0f64..6.0).to_radians();
            x.offset_m[i] = rng.random_range(-0.5e-3..0.5e-3);
            x.clearance_m[i] = rng.random_range(-0.1e-3..0.4e-3);
        }
        x.stiffness_scale = rng.random_range(0.7..1.3);
        x
    }

    /// The loads on the roller normal DOFs at each step from the reference condensation: b for
    /// every step, N.
    fn loads(solver: &PanelSolver, cd: &Condensed<4>, x: &SampleInputs) -> Vec<[f64; 4]> {
        solver
            .steps()
            .iter()
            .map(|load| {
                let (fu, fw) = turned_aero(x, load);
                std::array::from_fn(|i| {
                    let g: f64 = (0..4).map(|j| cd.g[i][j] * fu[j]).sum();
                    (cd.s[i][4] + cd.s[i][5]) * load.stroke_m + g - fw[i]
                })
            })
            .collect()
    }

    /// The aerodynamic load of a step on the panel (along: -A/4 at each roller, normal: +N/4)
    /// in each turned track's frame, `T^t F` written out: (along-track, normal) per roller, N.
    fn turned_aero(x: &SampleInputs, load: &StepLoad) -> ([f64; 4], [f64; 4]) {
        let (fv, fw) = (-0.25 * load.aero_along_n, 0.25 * load.aero_normal_n);
        let mut u = [0.0; 4];
        let mut w = [0.0; 4];
        for i in 0..4 {
            let (s, c) = x.misalign_rad[i].sin_cos();
            u[i] = c * fv - s * fw;
            w[i] = s * fv + c * fw;
        }
        (u, w)
    }

    /// The largest load on a roller normal DOF over the stroke, N.
    fn load_scale(solver: &PanelSolver, x: &SampleInputs) -> f64 {
        let cd = solver.condense::<4>(x);
        loads(solver, &cd, x)
            .iter()
            .flatten()
            .fold(0.0f64, |m, v| m.max(v.abs()))
    }

    /// Check a power-law history against the model directly, from its roller positions and the
    /// reference condensation: each step's contact residual (panel reaction minus face forces)
    /// within the solvers' tolerance (1e-9 of the step's largest load, or the rounding floor of
    /// the terms it sums), and the reactions and actuator forces as the model gives them for
    /// those positions (rolling friction from the face loads) within `tol` N.
    fn equilibrium(
        solver: &PanelSolver,
        x: &SampleInputs,
        hist: &[StepResult],
        tol: f64,
    ) -> Result<(), String> {
        let ContactLaw::PowerLaw {
            coefficient,
            exponent,
        } = solver.contact
        else {
            panic!("equilibrium check is for the power law");
        };
        let cd = solver.condense::<4>(x);
        let trace: f64 = (0..4).map(|i| cd.s[i][i].abs()).sum();
        let eps = EPS_REL * trace / 4.0;
        let force = |p: f64| {
            if p > 0.0 {
                coefficient * p.powf(exponent)
            } else {
                0.0
            }
        };
        let stiffness = |p: f64| {
            if p > 0.0 {
                coefficient * exponent * p.powf(exponent - 1.0)
            } else {
                0.0
            }
        };
        let bs = loads(solver, &cd, x);
        for ((h, load), b) in hist.iter().zip(solver.steps()).zip(&bs) {
            let w = h.roller_position_m;
            let mut face = [0.0; 4];
            let mut react = [0.0; 4];
            let tol_f = 1e-9 * b.iter().fold(1.0f64, |m, v| m.max(v.abs()));
            for i in 0..4 {
                let lo = x.offset_m[i] - 0.5 * x.clearance_m[i];
                let hi = x.offset_m[i] + 0.5 * x.clearance_m[i];
                let (fl, fh) = (force(lo - w[i]), force(w[i] - hi));
                face[i] = fl + fh;
                let terms: Vec<f64> = (0..4)
                    .map(|j| cd.s[i][j] * w[j])
                    .chain([b[i], eps * (w[i] - x.offset_m[i])])
                    .collect();
                react[i] = terms.iter().sum();
                // The terms' rounding, and the face force's change over one rounding of the
                // position (the last bit of w times a face stiffness of up to 1e11 N/m).
                let k = stiffness(lo - w[i]) + stiffness(w[i] - hi);
                let magnitude: f64 = terms.iter().map(|t| t.abs()).sum::<f64>()
                    + fl
                    + fh
                    + k * (w[i].abs() + lo.abs().max(hi.abs()));
                let residual = react[i] - fl + fh;
                if residual.abs() > tol_f + 1e-14 * magnitude {
                    return Err(format!(
                        "step {} roller {i}: residual {residual} N, tolerance {tol_f} N, {x:?}",
                        h.step
                    ));
                }
            }
            for r in 0..6 {
                let friction: f64 = (0..4)
                    .map(|j| cd.g[r][j] * -solver.friction * face[j])
                    .sum();
                let (model, got) = if r < 4 {
                    (react[r] + friction, h.roller_normal_n[r])
                } else {
                    let a = r - 4;
                    let (fu, _) = turned_aero(x, load);
                    let g: f64 = (0..4).map(|j| cd.g[r][j] * fu[j]).sum();
                    let v = (cd.s[r][4] + cd.s[r][5]) * load.stroke_m
                        + g
                        + (0..4).map(|i| cd.s[r][i] * w[i]).sum::<f64>();
                    (v + friction, h.actuator_n[a])
                };
                if (model - got).abs() > tol {
                    return Err(format!(
                        "step {} output {r}: {got} vs {model}, {x:?}",
                        h.step
                    ));
                }
            }
        }
        Ok(())
    }

    /// Compare the fast path with the reference step-by-step solve: the summary-only walk
    /// bit-identical to the observed one and never falling back; the summary's forces within
    /// 1e-9 of the sample's largest force, with the same peak step, actuator and jam verdict;
    /// every step's forces within the same 1e-9. The reference's power-law Newton iteration
    /// often stops short of its tolerance (it flags some of those steps in `fallback_steps`
    /// and accepts others at up to 1e3 times its tolerance): where it flags one, the summary is
    /// not compared, and where its history fails the model's equilibrium, the history is not;
    /// the fast history is then checked against the model directly. Returns whether the
    /// (summary, history) were compared.
    fn assert_fast_equals_reference(
        solver: &PanelSolver,
        x: &SampleInputs,
        limit_n: f64,
    ) -> (bool, bool) {
        let fast = solver.solve(x);
        let (hist, observed) = solver.history(x);
        let mut ref_hist = Vec::new();
        let reference = solver.solve_reference(x, |r| ref_hist.push(*r));
        assert_eq!(fast, observed, "{x:?}");
        assert_eq!(fast.fallback_steps, 0, "the fast path gave up: {x:?}");
        let power = matches!(solver.contact, ContactLaw::PowerLaw { .. });
        // The power-law iterations stop at 1e-9 of the step's largest load (as the reference):
        // no two solvers agree better than that, which matters when the forces are much smaller
        // than the loads (a panel floating between its faces).
        let scale = reference
            .per_roller_max_n
            .iter()
            .fold(reference.max_actuator_force_n.max(1.0), |m, v| m.max(*v))
            .max(if power { load_scale(solver, x) } else { 0.0 });
        let tol = 1e-9 * scale;
        let close = |a: f64, b: f64| (a - b).abs() <= tol;
        let summary = !power || reference.fallback_steps == 0;
        if summary {
            assert!(
                close(fast.max_actuator_force_n, reference.max_actuator_force_n),
                "{x:?}\n{fast:?}\n{reference:?}"
            );
            for a in 0..N_ACTUATORS {
                assert!(close(
                    fast.per_actuator_max_n[a],
                    reference.per_actuator_max_n[a]
                ));
            }
            for i in 0..N_ROLLERS {
                assert!(
                    close(fast.per_roller_max_n[i], reference.per_roller_max_n[i]),
                    "roller {i}: {x:?}\n{fast:?}\n{reference:?}"
                );
            }
            assert_eq!(
                fast.max_step, reference.max_step,
                "{x:?}\n{fast:?}\n{reference:?}"
            );
            assert_eq!(fast.max_actuator, reference.max_actuator, "{x:?}");
            assert_eq!(fast.max_stroke_m, reference.max_stroke_m);
            assert_eq!(fast.jams(limit_n), reference.jams(limit_n), "{x:?}");
        }
        let history = summary && (!power || equilibrium(solver, x, &ref_hist, tol).is_ok());
        if !history {
            if let Err(e) = equilibrium(solver, x, &hist, tol) {
                panic!("fast path: {e}");
            }
            return (summary, false);
        }
        assert_eq!(hist.len(), ref_hist.len());
        for (h, r) in hist.iter().zip(&ref_hist) {
            assert_eq!(
                (h.step, h.stroke_m, h.deflection_rad),
                (r.step, r.stroke_m, r.deflection_rad)
            );
            for a in 0..N_ACTUATORS {
                assert!(
                    close(h.actuator_n[a], r.actuator_n[a]),
                    "{x:?}\n{h:?}\n{r:?}"
                );
            }
            for i in 0..N_ROLLERS {
                assert!(
                    close(h.roller_normal_n[i], r.roller_normal_n[i]),
                    "{x:?}\n{h:?}\n{r:?}"
                );
            }
        }
        (true, true)
    }

    #[test]
    fn fast_path_equals_the_reference_step_by_step_solve() {
        use rand::SeedableRng;
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(20261213);
        let laws = [
            (
                ContactLaw::Linear {
                    stiffness_n_per_m: 2e8,
                },
                1000,
            ),
            (ContactLaw::Rigid, 1000),
            (
                ContactLaw::PowerLaw {
                    coefficient: 1e13,
                    exponent: 1.5,
                },
                150,
            ),
            (
                ContactLaw::PowerLaw {
                    coefficient: 1e12,
                    exponent: 2.0,
                },
                50,
            ),
        ];
        for (law, n) in laws {
            let (mut summaries, mut histories) = (0, 0);
            for mu in [0.0, 0.005] {
                // The shipped flap (aero load), the paper's case (no aero load) and a steep flap
                // whose normal aero load falls again near full deflection.
                let solvers = [
                    flap_solver(law, mu),
                    PanelSolver::new(
                        &table1_stiffness(),
                        stroke_steps(0.4, 21, 0.0, 0.0),
                        law,
                        mu,
                    ),
                    PanelSolver::new(
                        &table1_stiffness(),
                        stroke_steps(0.4, 33, 80f64.to_radians(), 20e3),
                        law,
                        mu,
                    ),
                ];
                for _ in 0..n {
                    let mut x = random_sample(&mut rng);
                    if matches!(law, ContactLaw::Rigid) {
                        // Rigid contact takes no interference: a negative draw is a roller held
                        // on both faces (the reference treats any hi <= lo so).
                        x.clearance_m = x.clearance_m.map(|c| c.max(0.0));
                    }
                    for solver in &solvers {
                        let (s, h) = assert_fast_equals_reference(solver, &x, 5e3);
                        summaries += usize::from(s);
                        histories += usize::from(h);
                    }
                }
            }
            let total = 2 * 3 * n;
            match law {
                ContactLaw::PowerLaw { .. } => {
                    assert!(summaries >= total / 3 && histories >= total / 20, "{law:?}")
                }
                _ => assert_eq!((summaries, histories), (total, total), "{law:?}"),
            }
        }
    }

    #[test]
    fn linear_law_factor_table_holds_each_states_own_factors() {
        // Every one of the 16 contact systems of a sample, interference rollers included (a
        // fifth of the random clearances are negative), takes from the walk's factor table
        // the bits of its own factorisation, and the table's inverse triangles invert.
        use rand::SeedableRng;
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(11);
        let k_contact = 2e8;
        let solver = flap_solver(
            ContactLaw::Linear {
                stiffness_n_per_m: k_contact,
            },
            0.0,
        );
        let (mut checked, mut interference) = (0, 0);
        for _ in 0..400 {
            let x = random_sample(&mut rng);
            let portable = super::super::stroke::spring::portable::factor_table_matches(
                &solver.k, &x, k_contact, 1e-12,
            );
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU has AVX2 (checked just above).
                let avx2 = unsafe {
                    super::super::stroke::spring::avx2::factor_table_matches(
                        &solver.k, &x, k_contact, 1e-12,
                    )
                };
                assert_eq!(avx2, portable, "{x:?}");
            }
            if let Some(ok) = portable {
                assert!(ok, "{x:?}");
                checked += 1;
                interference += usize::from(x.clearance_m.iter().any(|&c| c < 0.0));
            }
        }
        assert!(
            checked > 350 && interference > 150,
            "{checked} {interference}"
        );
    }

    #[test]
    fn fast_path_equals_the_reference_on_the_benchmark_sample() {
        // The criterion sample of benches/solver.rs: the shipped flap with all four tracks
        // slightly misaligned and offset, its 0.27 mm clearance, under the shipped (linear),
        // rigid and Hertz contact laws and its own friction. Its linear-law history changes
        // contact state three times; the fast path must find the same states.
        use super::super::model::Mechanism;
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assemblies/fowler_flap.toml");
        let file = crate::input::load(&path).expect("shipped assembly");
        let mech = file.mechanism.expect("mechanism section");
        let mut x = mech.nominal();
        x.misalign_rad = [0.8f64, -0.3, 0.5, -1.1].map(f64::to_radians).into();
        x.offset_m = [0.05e-3, -0.12e-3, 0.02e-3, 0.2e-3].into();
        x.clearance_m = [0.27e-3; 4].into();
        let shipped = mech.spec().contact;
        assert!(matches!(shipped, ContactLaw::Linear { .. }), "{shipped:?}");
        let hertz = ContactLaw::PowerLaw {
            coefficient: 1e13,
            exponent: 1.5,
        };
        for law in [shipped, ContactLaw::Rigid, hertz] {
            let mut spec = mech.spec().clone();
            spec.contact = law;
            let m = Mechanism::new(spec).expect("valid law");
            let (summary, history) =
                assert_fast_equals_reference(&m.solver(), &x, m.actuator_limit_n());
            assert!(summary, "{law:?}");
            assert!(
                history || matches!(law, ContactLaw::PowerLaw { .. }),
                "{law:?}"
            );
        }
    }

    #[test]
    fn fast_path_gives_the_same_bits_with_and_without_avx2() {
        // `solve` takes the AVX2 build where the CPU has it; the body called here directly is
        // the baseline build. No FMA either way, so IEEE arithmetic makes them bit-identical
        // (the Debug form of an f64 round-trips, so equal strings are equal bits).
        use rand::SeedableRng;
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(7);
        let laws = [
            ContactLaw::Linear {
                stiffness_n_per_m: 2e8,
            },
            ContactLaw::Rigid,
            ContactLaw::PowerLaw {
                coefficient: 1e13,
                exponent: 1.5,
            },
        ];
        let mut compared = 0;
        for law in laws {
            let solver = flap_solver(law, 0.005);
            for _ in 0..60 {
                let mut x = random_sample(&mut rng);
                x.clearance_m = x.clearance_m.map(|c| c.max(0.0));
                let (dispatched, body) =
                    (solver.fast_summary(&x), solver.fast_summary_body(&x, false));
                assert_eq!(format!("{dispatched:?}"), format!("{body:?}"), "{x:?}");
                compared += usize::from(body.is_some());
            }
        }
        assert!(compared >= 150, "{compared}");
    }

    #[test]
    fn arc_steps_give_the_bits_of_the_arc_shift_and_the_local_turn() {
        let track = TrackShape::Arc { radius_m: 1.2 };
        let mut x = SampleInputs::aligned(4);
        // Two tracks of two rollers (equal misalignments), an aligned roller and tiny, large
        // and negative turns.
        let cases = [
            [3e-4, 3e-4, -2e-3, -2e-3],
            [0.0, 1e-9, 0.05, -0.05],
            [-0.3, 0.2, 0.0, 0.2],
        ];
        for th in cases {
            x.misalign_rad = PerRoller::from_slice(&th);
            for s in [0.0, 1e-6, 0.01, 0.125, 0.25, 2.0] {
                let a = ArcStep::new(1.2, s);
                let mut want = TrackTurns::<4>::new(&x, track);
                want.at_stroke(&x, track, s);
                let mut got = TrackTurns::<4>::new(&x, track);
                got.at_arc_step(&x, &a);
                for i in 0..4 {
                    assert_eq!(
                        got.sin[i].to_bits(),
                        want.sin[i].to_bits(),
                        "{th:?} {s} {i}"
                    );
                    assert_eq!(
                        got.cos[i].to_bits(),
                        want.cos[i].to_bits(),
                        "{th:?} {s} {i}"
                    );
                    let shift = th[i].tan() * a.shift;
                    assert_eq!(shift.to_bits(), track.arc_shift(th[i], s).to_bits());
                }
            }
        }
    }

    #[test]
    fn rolling_friction_adds_resistance() {
        let no = flap_solver(ContactLaw::Rigid, 0.0)
            .solve(&with(3.0, 0.27e-3))
            .max_actuator_force_n;
        let mu = 0.01;
        let yes = flap_solver(ContactLaw::Rigid, mu)
            .solve(&with(3.0, 0.27e-3))
            .max_actuator_force_n;
        assert!(yes > no);
        // The added resistance is at most mu times the sum of normal reactions at full stroke.
        let (h, _) = flap_solver(ContactLaw::Rigid, 0.0).history(&with(3.0, 0.27e-3));
        let normal: f64 = h
            .last()
            .unwrap()
            .roller_normal_n
            .iter()
            .map(|r| r.abs())
            .sum();
        assert!(
            yes - no <= mu * normal * 1.01,
            "{} vs {}",
            yes - no,
            mu * normal
        );
    }
}
