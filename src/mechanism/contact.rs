//! Roller/track normal contact: the clearance dead band and the contact compliance, and the small
//! nonlinear problem it makes at every stroke step.
//!
//! Each roller runs in a two-sided track (a slot). With total clearance `c` (slot width minus
//! roller diameter) the roller's normal position `w` is free inside the band
//! `[d - c/2, d + c/2]` around the track centre line `d`; outside it one face pushes back with the
//! contact law. A negative clearance (interference) makes both faces press: the roller is
//! squeezed, which stiffens the contact but adds no net force (net preload comes from a position
//! misfit `d`, see `SampleInputs::offset_m`).
//!
//! Given the condensed normal stiffness `S_ww` of the panel (N x N, positive semi-definite: only
//! the panel twist stores energy) and the load vector `b`, the roller positions minimise
//! `E(w) = 1/2 w'S w + b'w + sum_i Phi_i(w_i)` with `Phi_i` the contact energy. The track reaction
//! on the panel is `r = S w + b`. Rigid contact turns this into a box-constrained QP, solved by a
//! primal-dual active set iteration warm-started from the previous stroke step; linear contact is
//! piecewise linear and solved the same way. Where those full updates cycle, Murty's least-index
//! principal pivoting takes over from the state reached: it changes one roller face at a time and
//! is finite on both problems (see [`ContactProblem::pivot`]), so it settles every sample. The
//! exhaustive enumeration of the contact states (3 or 4 per roller) is kept only for a singular
//! contact system. The power law (Hertz-like) is solved by Newton's method with an energy line
//! search. A tiny spring `eps` to the track centre (1e-9 of the twist stiffness) makes the free
//! rigid-body modes of a floating panel well-posed without changing any force by more than
//! micro-newtons.

/// Contact compliance between a roller and a track face.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "model", rename_all = "snake_case")]
pub enum ContactLaw {
    /// No penetration: the face is a hard stop.
    Rigid,
    /// Force = stiffness * penetration.
    Linear {
        /// Contact stiffness, N/m.
        stiffness_n_per_m: f64,
    },
    /// Force = coefficient * penetration^exponent (Hertz-like, exponent 1.5 for a point contact).
    PowerLaw {
        /// Coefficient, N/m^exponent.
        coefficient: f64,
        /// Exponent, > 1.
        exponent: f64,
    },
}

impl ContactLaw {
    /// Short name for reports.
    pub fn name(&self) -> &'static str {
        match self {
            ContactLaw::Rigid => "rigid",
            ContactLaw::Linear { .. } => "linear",
            ContactLaw::PowerLaw { .. } => "hertz",
        }
    }

    /// Face force for a penetration `p >= 0`, N.
    #[inline]
    fn force(&self, p: f64) -> f64 {
        match *self {
            ContactLaw::Rigid => 0.0,
            ContactLaw::Linear { stiffness_n_per_m } => stiffness_n_per_m * p,
            ContactLaw::PowerLaw {
                coefficient,
                exponent,
            } => coefficient * p.powf(exponent),
        }
    }

    /// Face stiffness dF/dp at penetration `p >= 0`, N/m.
    #[inline]
    fn slope(&self, p: f64) -> f64 {
        match *self {
            ContactLaw::Rigid => 0.0,
            ContactLaw::Linear { stiffness_n_per_m } => stiffness_n_per_m,
            ContactLaw::PowerLaw {
                coefficient,
                exponent,
            } => coefficient * exponent * p.powf(exponent - 1.0),
        }
    }

    /// Face energy at penetration `p >= 0`, J.
    #[inline]
    fn energy(&self, p: f64) -> f64 {
        match *self {
            ContactLaw::Rigid => 0.0,
            ContactLaw::Linear { stiffness_n_per_m } => 0.5 * stiffness_n_per_m * p * p,
            ContactLaw::PowerLaw {
                coefficient,
                exponent,
            } => coefficient * p.powf(exponent + 1.0) / (exponent + 1.0),
        }
    }
}

/// A contact state's solution as an affine function of three load coefficients.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Affine<const N: usize> {
    state: [u8; N],
    w0: [f64; N],
    wb: [[f64; N]; 3],
    f0: [f64; N],
    fb: [[f64; N]; 3],
}

impl<const N: usize> Affine<N> {
    #[inline]
    fn eval_into(&self, c: [f64; 3], w: &mut [f64; N], f: &mut [f64; N]) {
        for i in 0..N {
            w[i] = self.w0[i] + c[0] * self.wb[0][i] + c[1] * self.wb[1][i] + c[2] * self.wb[2][i];
            f[i] = self.f0[i] + c[0] * self.fb[0][i] + c[1] * self.fb[1][i] + c[2] * self.fb[2][i];
        }
    }
}

/// The load of one stroke step on the roller normal DOFs.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Load<'a, const N: usize> {
    /// `sum_j c_j basis_j` for the coefficients `c`: a state's affine map in them carries over
    /// from step to step.
    Basis(&'a [[f64; N]; 3], [f64; 3]),
    /// The load itself (arc tracks: the faces and the load basis move, no map carries over).
    Direct(&'a [f64; N]),
}

impl<const N: usize> Load<'_, N> {
    /// The load vector.
    #[inline]
    fn vector(&self) -> [f64; N] {
        match *self {
            Load::Basis(basis, c) => combine(basis, c),
            Load::Direct(b) => *b,
        }
    }
}

/// `sum_j c_j basis_j`.
#[inline]
fn combine<const N: usize>(basis: &[[f64; N]; 3], c: [f64; 3]) -> [f64; N] {
    let mut b = [0.0; N];
    for j in 0..3 {
        for i in 0..N {
            b[i] += c[j] * basis[j][i];
        }
    }
    b
}

/// Per-roller contact state: free, on the lower face, on the upper face, or held (both faces /
/// zero clearance).
pub(crate) const FREE: u8 = 0;
pub(crate) const LOWER: u8 = 1;
pub(crate) const UPPER: u8 = 2;
pub(crate) const BOTH: u8 = 3;

/// State solves a least-index pivot sequence may take before the exhaustive search decides.
const PIVOT_CAP: u32 = 256;

/// LU factors of an N x N matrix with partial pivoting.
#[derive(Debug, Clone, Copy)]
struct Lu<const N: usize> {
    lu: [[f64; N]; N],
    piv: [usize; N],
}

impl<const N: usize> Lu<N> {
    /// Gaussian elimination with partial pivoting (the first largest pivot of each column), or
    /// `None` for a zero or non-finite pivot: [`Lu::factor_rows`] from six rows on (where its
    /// whole-row updates pay), [`Lu::factor_plain`] below; the two give the same bits.
    #[inline(always)]
    fn factor(a: [[f64; N]; N]) -> Option<Lu<N>> {
        if N >= 6 {
            Lu::factor_rows(a)
        } else {
            Lu::factor_plain(a)
        }
    }

    /// The row at or below `k` with the first largest magnitude in column `k`, or `None` if
    /// that pivot is zero or not finite.
    #[inline(always)]
    fn pivot_row(a: &[[f64; N]; N], k: usize) -> Option<usize> {
        let mut p = k;
        for i in (k + 1)..N {
            if a[i][k].abs() > a[p][k].abs() {
                p = i;
            }
        }
        (a[p][k] != 0.0 && a[p][k].is_finite()).then_some(p)
    }

    /// The plain elimination: each row's entries right of the pivot column updated, the
    /// multipliers stored in place.
    #[inline(always)]
    fn factor_plain(mut a: [[f64; N]; N]) -> Option<Lu<N>> {
        let mut piv: [usize; N] = std::array::from_fn(|i| i);
        for k in 0..N {
            let p = Lu::pivot_row(&a, k)?;
            a.swap(k, p);
            piv.swap(k, p);
            for i in (k + 1)..N {
                let f = a[i][k] / a[k][k];
                a[i][k] = f;
                for j in (k + 1)..N {
                    a[i][j] -= f * a[k][j];
                }
            }
        }
        Some(Lu { lu: a, piv })
    }

    /// The same elimination with the multipliers kept apart in `l` while the rows of `a` are
    /// updated whole: the entries right of the pivot column take exactly `a_ij - f a_kj`, and
    /// those left of it, which the elimination no longer reads, take what the whole-row update
    /// leaves (the fixed-length rows vectorise). The strictly lower triangle then takes the
    /// multipliers.
    #[inline(always)]
    fn factor_rows(mut a: [[f64; N]; N]) -> Option<Lu<N>> {
        let mut piv: [usize; N] = std::array::from_fn(|i| i);
        let mut l = [[0.0; N]; N];
        for k in 0..N {
            let p = Lu::pivot_row(&a, k)?;
            if p != k {
                a.swap(k, p);
                l.swap(k, p);
                piv.swap(k, p);
            }
            let pivot_row = a[k];
            for i in (k + 1)..N {
                let f = a[i][k] / pivot_row[k];
                l[i][k] = f;
                for j in 0..N {
                    a[i][j] -= f * pivot_row[j];
                }
            }
        }
        for i in 1..N {
            a[i][..i].copy_from_slice(&l[i][..i]);
        }
        Some(Lu { lu: a, piv })
    }

    #[inline(always)]
    fn solve(&self, b: &[f64; N]) -> [f64; N] {
        let mut y = [0.0; N];
        for i in 0..N {
            let mut s = b[self.piv[i]];
            for (j, yj) in y.iter().enumerate().take(i) {
                s -= self.lu[i][j] * yj;
            }
            y[i] = s;
        }
        let mut x = [0.0; N];
        for i in (0..N).rev() {
            let mut s = y[i];
            for j in (i + 1)..N {
                s -= self.lu[i][j] * x[j];
            }
            x[i] = s / self.lu[i][i];
        }
        x
    }
}

/// The factors of one contact state's system, kept while the state is solved: its LU factors
/// and, from its second direct solve on, its inverse. A state solved at step after step (arc
/// tracks move the faces and the loads, so no affine map carries over) then costs `N^2`
/// independent products per step instead of the back substitution's chain of divisions; a
/// state only tested once pays no inverse.
#[derive(Debug, Clone, Copy)]
struct StateFactors<const N: usize> {
    state: [u8; N],
    lu: Lu<N>,
    /// Direct solves of this state so far (saturating).
    solves: u8,
    /// The columns of `A^-1`, built at the second direct solve (`None` before, or if not
    /// finite).
    inverse: Option<[[f64; N]; N]>,
}

impl<const N: usize> StateFactors<N> {
    /// The solution of the state's system for right-hand side `r`.
    #[inline(always)]
    fn solve(&mut self, r: &[f64; N]) -> [f64; N] {
        if self.inverse.is_none() && self.solves == 1 {
            self.inverse = self.invert();
        }
        self.solves = self.solves.saturating_add(1);
        match &self.inverse {
            Some(cols) => {
                // x_i = sum_j (A^-1)_ij r_j, j in order for every row, a column at a time.
                let mut x = [0.0; N];
                for i in 0..N {
                    x[i] = cols[0][i] * r[0];
                }
                for j in 1..N {
                    for i in 0..N {
                        x[i] += cols[j][i] * r[j];
                    }
                }
                x
            }
            None => self.lu.solve(r),
        }
    }

    /// The columns of `A^-1` from the LU factors, one solve per unit vector; `None` if not
    /// finite.
    fn invert(&self) -> Option<[[f64; N]; N]> {
        let mut cols = [[0.0; N]; N];
        for (k, col) in cols.iter_mut().enumerate() {
            let mut e = [0.0; N];
            e[k] = 1.0;
            *col = self.lu.solve(&e);
            if !col.iter().all(|v| v.is_finite()) {
                return None;
            }
        }
        Some(cols)
    }
}

/// The normal-contact problem of one sample: condensed normal stiffness and the bands.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ContactProblem<const N: usize> {
    /// `S_ww`, N/m.
    pub s: [[f64; N]; N],
    /// Its columns (`st[j][i] = s[i][j]`), for products accumulated a column at a time.
    st: [[f64; N]; N],
    /// Regularising spring to the track centre, N/m.
    pub eps: f64,
    /// Lower face position per roller, m.
    pub lo: [f64; N],
    /// Upper face position per roller, m.
    pub hi: [f64; N],
    /// Track centre per roller, m.
    pub mid: [f64; N],
    /// Contact law.
    pub law: ContactLaw,
}

/// Warm-start state carried from one stroke step to the next within a sample.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ContactWarm<const N: usize> {
    state: [u8; N],
    /// Roller normal positions of the last step, m.
    pub w: [f64; N],
    /// The last state solved and its system's factors.
    cached: Option<StateFactors<N>>,
    /// Whether `w` is a converged solution of an earlier step (power-law warm start).
    started: bool,
}

/// Result of one contact solve.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ContactSolution<const N: usize> {
    /// Roller normal positions, m.
    pub w: [f64; N],
    /// Net track reaction on the panel per roller, N (positive along +w).
    pub r: [f64; N],
    /// True if the solve needed the exhaustive search (a singular contact system) or, for the
    /// power law, Newton's method missed its tolerance.
    pub fallback: bool,
    /// Linear solves (active-set iterations or Newton steps) used.
    pub iterations: u32,
}

impl<const N: usize> ContactProblem<N> {
    /// The problem of normal stiffness `s` (N/m), regularising spring `eps` (N/m), faces `lo`
    /// and `hi` and track centres `mid` (m) under contact law `law`.
    #[inline]
    pub fn new(
        s: [[f64; N]; N],
        eps: f64,
        lo: [f64; N],
        hi: [f64; N],
        mid: [f64; N],
        law: ContactLaw,
    ) -> ContactProblem<N> {
        let mut st = [[0.0; N]; N];
        for i in 0..N {
            for j in 0..N {
                st[j][i] = s[i][j];
            }
        }
        ContactProblem {
            s,
            st,
            eps,
            lo,
            hi,
            mid,
            law,
        }
    }

    /// A warm start with every roller centred in its band.
    pub fn cold(&self) -> ContactWarm<N> {
        let mut state = [FREE; N];
        for i in 0..N {
            if self.fixed(i) {
                state[i] = BOTH;
            }
        }
        ContactWarm {
            state,
            w: self.mid,
            cached: None,
            started: false,
        }
    }

    #[inline]
    fn fixed(&self, i: usize) -> bool {
        self.hi[i] <= self.lo[i] && matches!(self.law, ContactLaw::Rigid)
    }

    /// `S w + eps (w - mid) + b`: the track reaction the panel needs at positions `w`.
    #[inline(always)]
    fn panel_force(&self, w: &[f64; N], b: &[f64; N]) -> [f64; N] {
        // Row i's sum b_i + eps (w_i - mid_i) + sum_j S_ij w_j, in that order for every row,
        // accumulated a column at a time (the rows' sums are independent).
        let mut f = [0.0; N];
        for i in 0..N {
            f[i] = b[i] + self.eps * (w[i] - self.mid[i]);
        }
        for j in 0..N {
            for i in 0..N {
                f[i] += self.st[j][i] * w[j];
            }
        }
        f
    }

    /// Matrix of the linear system for a contact state (rigid: held rows are identity rows;
    /// compliant: the face stiffness is added on the diagonal).
    fn system(&self, state: &[u8; N]) -> [[f64; N]; N] {
        let mut m = self.s;
        for i in 0..N {
            m[i][i] += self.eps;
        }
        match self.law {
            ContactLaw::Rigid => {
                for i in 0..N {
                    if state[i] != FREE {
                        m[i] = [0.0; N];
                        m[i][i] = 1.0;
                    }
                }
            }
            ContactLaw::Linear { stiffness_n_per_m } => {
                for i in 0..N {
                    let n = (state[i] & LOWER) + ((state[i] & UPPER) >> 1);
                    m[i][i] += stiffness_n_per_m * f64::from(n);
                }
            }
            ContactLaw::PowerLaw { .. } => {}
        }
        m
    }

    /// The right-hand side of a contact state's system for load `b` (the law is matched once,
    /// outside the per-roller loops).
    #[inline(always)]
    fn rhs(&self, state: &[u8; N], b: &[f64; N]) -> [f64; N] {
        let mut r = [0.0; N];
        for i in 0..N {
            r[i] = -b[i] + self.eps * self.mid[i];
        }
        match self.law {
            ContactLaw::Rigid => {
                for i in 0..N {
                    match state[i] {
                        LOWER => r[i] = self.lo[i],
                        UPPER => r[i] = self.hi[i],
                        BOTH => r[i] = self.mid[i],
                        _ => {}
                    }
                }
            }
            ContactLaw::Linear {
                stiffness_n_per_m: k,
            } => {
                for i in 0..N {
                    if state[i] & LOWER != 0 {
                        r[i] += k * self.lo[i];
                    }
                    if state[i] & UPPER != 0 {
                        r[i] += k * self.hi[i];
                    }
                }
            }
            ContactLaw::PowerLaw { .. } => {}
        }
        r
    }

    /// The factors of `state`'s system, from the cache or built (and cached); `None` if the
    /// system is singular.
    #[inline(always)]
    fn state_factors<'w>(
        &self,
        warm: &'w mut ContactWarm<N>,
        state: [u8; N],
    ) -> Option<&'w mut StateFactors<N>> {
        match &mut warm.cached {
            Some(c) if c.state == state => {}
            // Another state's factors: overwritten field by field (the inverse's storage is
            // left as it is, marked unused), not moved in whole.
            Some(c) => {
                let Some(lu) = Lu::factor(self.system(&state)) else {
                    warm.cached = None;
                    return None;
                };
                c.state = state;
                c.lu = lu;
                c.solves = 0;
                c.inverse = None;
            }
            None => {
                warm.cached = Some(StateFactors {
                    state,
                    lu: Lu::factor(self.system(&state))?,
                    solves: 0,
                    inverse: None,
                });
            }
        }
        warm.cached.as_mut()
    }

    #[inline(always)]
    fn solve_state(
        &self,
        warm: &mut ContactWarm<N>,
        state: [u8; N],
        b: &[f64; N],
    ) -> Option<[f64; N]> {
        let r = self.rhs(&state, b);
        Some(self.state_factors(warm, state)?.solve(&r))
    }

    /// The state implied by positions `w` and panel forces `f` (one active-set update).
    #[inline(always)]
    fn next_state(
        &self,
        state: &[u8; N],
        w: &[f64; N],
        f: &[f64; N],
        tol_w: f64,
        tol_f: f64,
    ) -> [u8; N] {
        let mut next = *state;
        match self.law {
            ContactLaw::Rigid => {
                for i in 0..N {
                    next[i] = match state[i] {
                        BOTH => BOTH,
                        FREE if w[i] > self.hi[i] + tol_w => UPPER,
                        FREE if w[i] < self.lo[i] - tol_w => LOWER,
                        LOWER if f[i] < -tol_f => FREE,
                        UPPER if f[i] > tol_f => FREE,
                        s => s,
                    }
                }
            }
            _ => {
                for i in 0..N {
                    next[i] = (u8::from(w[i] < self.lo[i]) * LOWER)
                        | (u8::from(w[i] > self.hi[i]) * UPPER);
                }
            }
        }
        next
    }

    /// Whether positions `w` with panel forces `f` satisfy the contact conditions of `state`.
    fn consistent(
        &self,
        state: &[u8; N],
        w: &[f64; N],
        f: &[f64; N],
        tol_w: f64,
        tol_f: f64,
    ) -> bool {
        (0..N).all(|i| match self.law {
            ContactLaw::Rigid => match state[i] {
                FREE => w[i] >= self.lo[i] - tol_w && w[i] <= self.hi[i] + tol_w,
                LOWER => f[i] >= -tol_f,
                UPPER => f[i] <= tol_f,
                _ => true,
            },
            _ => {
                let lo_ok = if state[i] & LOWER != 0 {
                    w[i] <= self.lo[i] + tol_w
                } else {
                    w[i] >= self.lo[i] - tol_w
                };
                let hi_ok = if state[i] & UPPER != 0 {
                    w[i] >= self.hi[i] - tol_w
                } else {
                    w[i] <= self.hi[i] + tol_w
                };
                lo_ok && hi_ok
            }
        })
    }

    fn finish(&self, w: [f64; N], b: &[f64; N], fallback: bool) -> ContactSolution<N> {
        let f = self.panel_force(&w, b);
        ContactSolution {
            w,
            r: f,
            fallback,
            iterations: 0,
        }
    }

    /// Sum of the face force magnitudes per roller (what rolling friction sees), N.
    #[inline(always)]
    pub fn face_loads(&self, w: &[f64; N], f: &[f64; N]) -> [f64; N] {
        let mut out = [0.0; N];
        match self.law {
            ContactLaw::Rigid => {
                for i in 0..N {
                    out[i] = f[i].abs();
                }
            }
            law => {
                for i in 0..N {
                    out[i] = law.force((self.lo[i] - w[i]).max(0.0))
                        + law.force((w[i] - self.hi[i]).max(0.0));
                }
            }
        }
        out
    }

    /// Solve for the roller positions under panel load `b`, warm-started.
    pub fn solve(&self, warm: &mut ContactWarm<N>, b: &[f64; N]) -> ContactSolution<N> {
        let scale_b = b.iter().fold(1.0f64, |m, x| m.max(x.abs()));
        let tol_f = 1e-9 * scale_b;
        let band = (0..N).fold(1e-6f64, |m, i| m.max((self.hi[i] - self.lo[i]).abs()));
        let tol_w = 1e-12 * band.max(self.mid.iter().fold(0.0f64, |m, x| m.max(x.abs())));
        if let ContactLaw::PowerLaw { .. } = self.law {
            let mut fallback = false;
            let start = if warm.started {
                warm.w
            } else {
                self.rigid_start(b)
            };
            let (mut w, mut ok) = self.newton(start, b, tol_f);
            if !ok && warm.started {
                (w, ok) = self.newton(self.rigid_start(b), b, tol_f);
                fallback = true;
            }
            warm.w = w;
            warm.started = ok;
            return self.finish(w, b, fallback || !ok);
        }
        if warm.state.iter().all(|s| *s == BOTH) {
            warm.w = self.mid;
            return self.finish(self.mid, b, false);
        }
        let mut state = warm.state;
        let mut seen = [[0u8; N]; 24];
        let mut used = 0;
        for it in 0..24 {
            used = it + 1;
            let Some(w) = self.solve_state(warm, state, b) else {
                break;
            };
            let f = self.panel_force(&w, b);
            // `next_state` applies exactly the contact conditions, so an unchanged state is a
            // consistent one.
            let next = self.next_state(&state, &w, &f, tol_w, tol_f);
            if next == state {
                warm.state = state;
                warm.w = w;
                let mut sol = self.finish(w, b, false);
                sol.iterations = it + 1;
                return sol;
            }
            seen[it as usize] = state;
            if seen[..=it as usize].contains(&next) {
                break;
            }
            state = next;
        }
        // Where the full active-set updates cycle, single least-index pivots settle the state
        // (see `pivot`); the exhaustive search is left for a singular contact system.
        if let Some((st, w, its)) = self.pivot(warm, state, b, tol_w, tol_f) {
            warm.state = st;
            warm.w = w;
            let mut sol = self.finish(w, b, false);
            sol.iterations = used + its;
            return sol;
        }
        let sol = self.exhaustive(warm, b, tol_w, tol_f);
        ContactSolution {
            iterations: used + PIVOT_CAP,
            ..sol
        }
    }

    /// The contact conditions of roller `i` at positions `w` and panel forces `f`: the state
    /// the roller should take in a least-index pivot, or `None` if its state holds (at
    /// tolerances `tol_w`, m, and `tol_f`, N). Rigid contact: a free roller past a face takes
    /// that face, a roller on a face pulling away is freed. Compliant contact: each face's
    /// complementary pair (face force, gap) flips alone, the lower face first.
    #[inline]
    fn violation(
        &self,
        i: usize,
        state: u8,
        w: &[f64; N],
        f: &[f64; N],
        tol_w: f64,
        tol_f: f64,
    ) -> Option<u8> {
        match self.law {
            ContactLaw::Rigid => match state {
                FREE if w[i] > self.hi[i] + tol_w => Some(UPPER),
                FREE if w[i] < self.lo[i] - tol_w => Some(LOWER),
                LOWER if f[i] < -tol_f => Some(FREE),
                UPPER if f[i] > tol_f => Some(FREE),
                _ => None,
            },
            _ => {
                let lower = state & LOWER != 0;
                if (lower && w[i] > self.lo[i] + tol_w) || (!lower && w[i] < self.lo[i] - tol_w) {
                    return Some(state ^ LOWER);
                }
                let upper = state & UPPER != 0;
                if (upper && w[i] < self.hi[i] - tol_w) || (!upper && w[i] > self.hi[i] + tol_w) {
                    return Some(state ^ UPPER);
                }
                None
            }
        }
    }

    /// Murty's least-index principal pivoting from contact state `state`: solve the state,
    /// change only the first roller (and face) whose contact condition fails, repeat. For the
    /// linear law the problem is the linear complementarity problem of the face forces
    /// `l = (l_lo, l_hi) >= 0` with `M = B'(S + eps)^-1 B + I/k` (`B = [I, -I]`), symmetric
    /// positive definite, and each state solve is one of its principal pivots; for rigid
    /// contact it is the box-constrained problem of the positive definite `S + eps` in the
    /// positions. Least-index pivoting is finite on both (it cannot cycle, whatever the start),
    /// and every state it visits is solved exactly, so the state it stops at is the unique
    /// solution's. Returns (state, positions, state solves), or `None` if a state's system is
    /// singular or the pivots did not settle within `PIVOT_CAP` solves (rounding at a
    /// degenerate vertex).
    pub(crate) fn pivot(
        &self,
        warm: &mut ContactWarm<N>,
        mut state: [u8; N],
        b: &[f64; N],
        tol_w: f64,
        tol_f: f64,
    ) -> Option<([u8; N], [f64; N], u32)> {
        for it in 0..PIVOT_CAP {
            let w = self.solve_state(warm, state, b)?;
            let f = self.panel_force(&w, b);
            match (0..N).find_map(|i| {
                self.violation(i, state[i], &w, &f, tol_w, tol_f)
                    .map(|s| (i, s))
            }) {
                None => return Some((state, w, it + 1)),
                Some((i, s)) => state[i] = s,
            }
        }
        None
    }

    /// The first contact state in lexicographic order (roller 0 slowest) whose solution meets
    /// its contact conditions at 1e3 times the tolerances: the last resort of [`Self::solve`]
    /// and an independent check of [`Self::pivot`] in tests (`4^N` state solves at most).
    pub(crate) fn exhaustive(
        &self,
        warm: &mut ContactWarm<N>,
        b: &[f64; N],
        tol_w: f64,
        tol_f: f64,
    ) -> ContactSolution<N> {
        let mut best: Option<([u8; N], [f64; N])> = None;
        let options = |i: usize| -> &'static [u8] {
            if self.fixed(i) {
                &[BOTH]
            } else if matches!(self.law, ContactLaw::Rigid) {
                &[FREE, LOWER, UPPER]
            } else {
                &[FREE, LOWER, UPPER, BOTH]
            }
        };
        // Every combination in lexicographic order (roller 0 slowest), as an odometer.
        let mut idx = [0usize; N];
        loop {
            let st: [u8; N] = std::array::from_fn(|i| options(i)[idx[i]]);
            warm.cached = None;
            if let Some(w) = self.solve_state(warm, st, b) {
                let f = self.panel_force(&w, b);
                if self.consistent(&st, &w, &f, tol_w * 1e3, tol_f * 1e3) {
                    best = Some((st, w));
                    break;
                }
            }
            let mut i = N;
            loop {
                if i == 0 {
                    break;
                }
                i -= 1;
                idx[i] += 1;
                if idx[i] < options(i).len() {
                    break;
                }
                idx[i] = 0;
            }
            if idx.iter().all(|&k| k == 0) {
                break;
            }
        }
        let (st, w) = best.unwrap_or((warm.state, warm.w));
        warm.state = st;
        warm.w = w;
        self.finish(w, b, true)
    }

    /// The solution of a contact state as an affine function of the load coefficients:
    /// with `b = sum_j c_j basis_j`, `w = w0 + sum_j c_j w_j` and `f = f0 + sum_j c_j f_j`.
    /// Within one state (rigid or linear contact) the problem is linear, so one factorisation
    /// serves every stroke step until the state changes.
    #[inline(always)]
    pub fn affine(
        &self,
        warm: &mut ContactWarm<N>,
        state: [u8; N],
        basis: &[[f64; N]; 3],
    ) -> Option<Affine<N>> {
        let lu = self.state_factors(warm, state)?.lu;
        let zero = [0.0; N];
        let r0 = self.rhs(&state, &zero);
        let w0 = lu.solve(&r0);
        // f = (S + eps) w - eps mid + b
        let f0 = self.panel_force(&w0, &zero);
        let mut wb = [[0.0; N]; 3];
        let mut fb = [[0.0; N]; 3];
        for j in 0..3 {
            let rj = self.rhs(&state, &basis[j]);
            let mut lin = [0.0; N];
            for i in 0..N {
                lin[i] = rj[i] - r0[i];
            }
            wb[j] = lu.solve(&lin);
            for i in 0..N {
                let mut v = basis[j][i] + self.eps * wb[j][i];
                for k in 0..N {
                    v += self.s[i][k] * wb[j][k];
                }
                fb[j][i] = v;
            }
        }
        if !w0.iter().chain(f0.iter()).all(|v| v.is_finite()) {
            return None;
        }
        Some(Affine {
            state,
            w0,
            wb,
            f0,
            fb,
        })
    }

    /// Tolerances for state decisions given the largest load magnitude, (position m, force N).
    pub fn tolerances(&self, load_scale: f64) -> (f64, f64) {
        let tol_f = 1e-9 * load_scale.max(1.0);
        let band = (0..N).fold(1e-6f64, |m, i| m.max((self.hi[i] - self.lo[i]).abs()));
        let tol_w = 1e-12 * band.max(self.mid.iter().fold(0.0f64, |m, x| m.max(x.abs())));
        (tol_w, tol_f)
    }

    /// One stroke step under `load` (with a basis, see [`ContactProblem::affine`]), updating
    /// the contact state as needed; writes the roller positions and track reactions into `w`
    /// and `f`. Where the full state updates cycle, least-index pivots from the state reached
    /// settle it (see [`ContactProblem::pivot`]). `keep_affine`: build the affine map of the
    /// state that holds for the following steps (a basis load only); a caller whose next step
    /// changes the problem or the basis (arc tracks, actuators rigged apart) passes false,
    /// which changes no result (this step's positions and forces come from the state's direct
    /// solve either way). Returns (used the exhaustive fallback, state iterations).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub fn step(
        &self,
        warm: &mut ContactWarm<N>,
        aff: &mut Option<Affine<N>>,
        load: Load<'_, N>,
        (tol_w, tol_f): (f64, f64),
        keep_affine: bool,
        w: &mut [f64; N],
        f: &mut [f64; N],
    ) -> (bool, u32) {
        let basis = match load {
            Load::Basis(basis, _) if keep_affine => Some(basis),
            _ => None,
        };
        if let ContactLaw::PowerLaw { .. } = self.law {
            let sol = self.solve(warm, &load.vector());
            *w = sol.w;
            *f = sol.r;
            return (sol.fallback, sol.iterations);
        }
        if basis.is_none() {
            *aff = None;
        }
        // A direct load never has an affine map to evaluate: its instance of the loop has none.
        if matches!(load, Load::Direct(_)) {
            self.settle::<true>(warm, aff, load, basis, (tol_w, tol_f), w, f)
        } else {
            self.settle::<false>(warm, aff, load, basis, (tol_w, tol_f), w, f)
        }
    }

    /// The state updates of [`ContactProblem::step`] from the state of the last step (or of
    /// its affine map), then the least-index pivots where they cycle; `DIRECT`: the load is
    /// [`Load::Direct`] (no affine map).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn settle<const DIRECT: bool>(
        &self,
        warm: &mut ContactWarm<N>,
        aff: &mut Option<Affine<N>>,
        load: Load<'_, N>,
        basis: Option<&[[f64; N]; 3]>,
        (tol_w, tol_f): (f64, f64),
        w: &mut [f64; N],
        f: &mut [f64; N],
    ) -> (bool, u32) {
        let mut state = aff.as_ref().map(|a| a.state).unwrap_or(warm.state);
        // The states visited: an update back to one of them is a cycle, which more updates
        // would only repeat (the general solve below takes over at once). Filled from the
        // first state that does not hold (most steps keep their state and never need it).
        let mut seen: Option<[[u8; N]; 24]> = None;
        let mut used = 0;
        for it in 0..24u32 {
            used = it + 1;
            match (aff.as_ref(), load) {
                (Some(a), Load::Basis(_, c)) if !DIRECT && a.state == state => a.eval_into(c, w, f),
                _ => {
                    // A candidate state: one direct solve to test it; the affine basis is built
                    // only for a state that holds, and then serves the following steps.
                    let b = load.vector();
                    let Some(x) = self.solve_state(warm, state, &b) else {
                        break;
                    };
                    *w = x;
                    *f = self.panel_force(w, &b);
                }
            }
            let next = self.next_state(&state, w, f, tol_w, tol_f);
            if next == state {
                if let Some(basis) = basis
                    && aff.as_ref().is_none_or(|a| a.state != state)
                {
                    *aff = self.affine(warm, state, basis);
                }
                warm.state = state;
                return (false, it);
            }
            let seen = seen.get_or_insert([[0u8; N]; 24]);
            seen[it as usize] = state;
            if seen[..=it as usize].contains(&next) {
                break;
            }
            state = next;
        }
        // A cycle of full updates: least-index pivots from the state reached (see `pivot`).
        let b = load.vector();
        if let Some((st, x, its)) = self.pivot(warm, state, &b, tol_w, tol_f) {
            *w = x;
            *f = self.panel_force(w, &b);
            *aff = basis.and_then(|basis| self.affine(warm, st, basis));
            warm.state = st;
            warm.w = x;
            return (false, used + its);
        }
        *aff = None;
        let sol = self.exhaustive(warm, &b, tol_w, tol_f);
        *w = sol.w;
        *f = sol.r;
        (true, used + PIVOT_CAP)
    }

    fn energy(&self, w: &[f64; N], b: &[f64; N]) -> f64 {
        let mut e = 0.0;
        for i in 0..N {
            let mut sw = 0.0;
            for j in 0..N {
                sw += self.s[i][j] * w[j];
            }
            let dm = w[i] - self.mid[i];
            e += 0.5 * w[i] * sw + 0.5 * self.eps * dm * dm + b[i] * w[i];
            e += self.law.energy((self.lo[i] - w[i]).max(0.0));
            e += self.law.energy((w[i] - self.hi[i]).max(0.0));
        }
        e
    }

    fn residual(&self, w: &[f64; N], b: &[f64; N]) -> [f64; N] {
        let mut f = self.panel_force(w, b);
        for i in 0..N {
            f[i] -= self.law.force((self.lo[i] - w[i]).max(0.0));
            f[i] += self.law.force((w[i] - self.hi[i]).max(0.0));
        }
        f
    }

    /// A starting point for Newton: the rigid-contact solution, with each contacting roller
    /// pushed into its face by the penetration its rigid reaction would need.
    pub(crate) fn rigid_start(&self, b: &[f64; N]) -> [f64; N] {
        let rigid = ContactProblem {
            law: ContactLaw::Rigid,
            ..*self
        };
        let mut warm = rigid.cold();
        let sol = rigid.solve(&mut warm, b);
        let mut w = sol.w;
        for i in 0..N {
            let r = sol.r[i];
            if r == 0.0 || rigid.fixed(i) {
                continue;
            }
            let p = match self.law {
                ContactLaw::PowerLaw {
                    coefficient,
                    exponent,
                } => (r.abs() / coefficient).powf(1.0 / exponent),
                _ => 0.0,
            };
            if r > 0.0 && w[i] <= self.lo[i] {
                w[i] -= p;
            } else if r < 0.0 && w[i] >= self.hi[i] {
                w[i] += p;
            }
        }
        w
    }

    /// Damped Newton on the convex contact energy (power-law contact); returns the positions
    /// and whether the residual met the tolerance.
    fn newton(&self, mut w: [f64; N], b: &[f64; N], tol_f: f64) -> ([f64; N], bool) {
        let mut e = self.energy(&w, b);
        for _ in 0..60 {
            let g = self.residual(&w, b);
            if g.iter().all(|x| x.abs() <= tol_f) {
                return (w, true);
            }
            let mut j = self.s;
            for i in 0..N {
                j[i][i] += self.eps
                    + self.law.slope((self.lo[i] - w[i]).max(0.0))
                    + self.law.slope((w[i] - self.hi[i]).max(0.0));
            }
            let Some(lu) = Lu::factor(j) else { break };
            let dx = lu.solve(&g);
            let slope: f64 = (0..N).map(|i| -g[i] * dx[i]).sum();
            let mut t = 1.0;
            let mut accepted = false;
            for _ in 0..40 {
                let trial: [f64; N] = std::array::from_fn(|i| w[i] - t * dx[i]);
                let et = self.energy(&trial, b);
                if et <= e + 1e-4 * t * slope || t < 1e-12 {
                    w = trial;
                    e = et;
                    accepted = true;
                    break;
                }
                t *= 0.5;
            }
            if !accepted || dx.iter().all(|d| d.abs() < 1e-18) {
                break;
            }
        }
        let g = self.residual(&w, b);
        (w, g.iter().all(|x| x.abs() <= tol_f * 1e3))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::ChaCha8Rng;
    use rand::{RngExt, SeedableRng};

    /// A random contact problem over `N` rollers: `S = G G'` of rank `rank` (a panel's twist
    /// block is rank-deficient) scaled to `k_panel` N/m, bands of -0.1..0.5 mm around offsets of
    /// +-0.3 mm (negative: interference), and a load of the size that pushes rollers through
    /// their bands.
    fn problem<const N: usize>(
        rng: &mut ChaCha8Rng,
        rank: usize,
        k_panel: f64,
        law: ContactLaw,
    ) -> (ContactProblem<N>, [f64; N]) {
        let g: Vec<[f64; N]> = (0..rank)
            .map(|_| std::array::from_fn(|_| rng.random_range(-1.0..1.0)))
            .collect();
        let mut s = [[0.0; N]; N];
        for i in 0..N {
            for j in 0..N {
                s[i][j] = k_panel * g.iter().map(|r| r[i] * r[j]).sum::<f64>();
            }
        }
        let mut lo = [0.0; N];
        let mut hi = [0.0; N];
        let mut mid = [0.0; N];
        for i in 0..N {
            mid[i] = rng.random_range(-0.3e-3..0.3e-3);
            let c = if matches!(law, ContactLaw::Rigid) {
                rng.random_range(0.0..0.5e-3)
            } else {
                rng.random_range(-0.1e-3..0.5e-3)
            };
            lo[i] = mid[i] - 0.5 * c;
            hi[i] = mid[i] + 0.5 * c;
        }
        let b = std::array::from_fn(|_| rng.random_range(-1.0..1.0) * k_panel * 1e-3);
        let trace: f64 = (0..N).map(|i| s[i][i]).sum();
        let p = ContactProblem::new(s, (1e-8 * trace / N as f64).max(1e-3), lo, hi, mid, law);
        (p, b)
    }

    /// The tolerances `solve` uses for load `b`.
    fn tols<const N: usize>(p: &ContactProblem<N>, b: &[f64; N]) -> (f64, f64) {
        p.tolerances(b.iter().fold(1.0f64, |m, x| m.max(x.abs())))
    }

    /// The optimality conditions of the contact energy at `w`, checked directly: for compliant
    /// contact the residual `S w + eps (w - mid) + b - face forces` vanishes; for rigid contact
    /// `w` is in its band, the reaction `r` is zero inside it and pushes away from the face it
    /// touches. Returns the largest violation relative to the tolerances.
    fn kkt<const N: usize>(p: &ContactProblem<N>, w: &[f64; N], b: &[f64; N]) -> f64 {
        let (tol_w, tol_f) = tols(p, b);
        let r = p.panel_force(w, b);
        let mut worst = 0.0f64;
        for i in 0..N {
            match p.law {
                ContactLaw::Rigid => {
                    if p.fixed(i) {
                        worst = worst.max((w[i] - p.mid[i]).abs() / tol_w);
                        continue;
                    }
                    let below = (p.lo[i] - w[i]).max(0.0) / tol_w;
                    let above = (w[i] - p.hi[i]).max(0.0) / tol_w;
                    worst = worst.max(below).max(above);
                    let at_lo = w[i] - p.lo[i] <= 1e3 * tol_w;
                    let at_hi = p.hi[i] - w[i] <= 1e3 * tol_w;
                    // A reaction the position cannot carry: pushing +w away from the lower
                    // face only, -w away from the upper face only.
                    let bad = if r[i] > 0.0 && !at_lo {
                        r[i]
                    } else if r[i] < 0.0 && !at_hi {
                        -r[i]
                    } else {
                        0.0
                    };
                    worst = worst.max(bad / tol_f);
                }
                law => {
                    let face =
                        law.force((p.lo[i] - w[i]).max(0.0)) - law.force((w[i] - p.hi[i]).max(0.0));
                    worst = worst.max((r[i] - face).abs() / tol_f);
                }
            }
        }
        worst
    }

    /// The whole-row elimination gives the plain one's factors and pivots bit for bit, on
    /// random matrices of every size (with rows scaled apart so that the pivots move, and with
    /// a repeated row, which is singular: both refuse it).
    #[test]
    fn whole_row_elimination_gives_the_plain_bits() {
        fn check<const N: usize>(seed: u64) {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            for case in 0..200 {
                let mut a = [[0.0; N]; N];
                for row in a.iter_mut() {
                    let scale = 10f64.powi(rng.random_range(-3..4));
                    for v in row.iter_mut() {
                        *v = scale * rng.random_range(-1.0..1.0);
                    }
                }
                if case % 10 == 9 && N > 1 {
                    a[N - 1] = a[0];
                }
                let (plain, rows) = (Lu::factor_plain(a), Lu::factor_rows(a));
                match (plain, rows) {
                    (None, None) => assert!(case % 10 == 9, "N = {N}, case {case}"),
                    (Some(p), Some(r)) => {
                        assert_eq!(p.piv, r.piv, "N = {N}, case {case}");
                        for i in 0..N {
                            for j in 0..N {
                                assert_eq!(
                                    p.lu[i][j].to_bits(),
                                    r.lu[i][j].to_bits(),
                                    "N = {N}, case {case}, ({i}, {j})"
                                );
                            }
                        }
                    }
                    _ => panic!("N = {N}, case {case}: one elimination refused the matrix"),
                }
            }
        }
        check::<1>(1);
        check::<2>(2);
        check::<3>(3);
        check::<4>(4);
        check::<5>(5);
        check::<6>(6);
        check::<7>(7);
        check::<8>(8);
    }

    /// A state solved again through its inverse gives the LU solve's positions to rounding
    /// (within 1e-11 of the largest position; 4.3e-13 at worst on these random rigid and
    /// linear-law states of panels from rank 1 to full rank), and its residual `A x - r` stays
    /// at rounding (within 1e-12 of the system's size plus four times the LU solve's own
    /// residual; 1.5e-15 of the size at worst).
    #[test]
    fn a_state_solved_again_through_its_inverse_matches_its_lu_solve() {
        fn check<const N: usize>(seed: u64) {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            for case in 0..200 {
                let law = if case % 2 == 0 {
                    ContactLaw::Rigid
                } else {
                    ContactLaw::Linear {
                        stiffness_n_per_m: 2e8,
                    }
                };
                let rank = rng.random_range(1..=N);
                let k_panel = 10f64.powf(rng.random_range(4.0..8.0));
                let (p, b) = problem::<N>(&mut rng, rank, k_panel, law);
                let state: [u8; N] = std::array::from_fn(|_| match law {
                    ContactLaw::Rigid => [FREE, LOWER, UPPER][rng.random_range(0..3)],
                    _ => [FREE, LOWER, UPPER, BOTH][rng.random_range(0..4)],
                });
                let mut warm = p.cold();
                let Some(first) = p.solve_state(&mut warm, state, &b) else {
                    continue;
                };
                assert!(warm.cached.as_ref().is_some_and(|c| c.inverse.is_none()));
                let again = p.solve_state(&mut warm, state, &b).expect("a solved state");
                assert!(warm.cached.as_ref().is_some_and(|c| c.inverse.is_some()));
                let scale = first.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                let a = p.system(&state);
                let r = p.rhs(&state, &b);
                let residual = |x: &[f64; N]| {
                    (0..N).fold(0.0f64, |m, i| {
                        let ax: f64 = (0..N).map(|j| a[i][j] * x[j]).sum();
                        m.max((ax - r[i]).abs())
                    })
                };
                let size = (0..N).fold(0.0f64, |m, i| {
                    m.max(r[i].abs())
                        .max((0..N).map(|j| (a[i][j] * scale).abs()).sum())
                });
                for i in 0..N {
                    assert!(
                        (again[i] - first[i]).abs() <= 1e-11 * scale,
                        "case {case}, roller {i}: {} against {}",
                        again[i],
                        first[i]
                    );
                }
                assert!(
                    residual(&again)
                        <= 1e-12 * size.max(f64::MIN_POSITIVE) + residual(&first) * 4.0
                );
            }
        }
        check::<2>(1);
        check::<4>(2);
        check::<8>(3);
    }

    /// Every law's solve on random problems: no exhaustive search, the optimality conditions
    /// hold, and the positions are the exhaustive search's (for rigid and linear contact) or
    /// meet the residual (power law). For the linear law, also from random starting states
    /// (the least-index pivots alone, whatever state they start from).
    fn check_random<const N: usize>(seed: u64, cases: usize) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut pivoted = 0;
        for case in 0..cases {
            let law = match case % 3 {
                0 => ContactLaw::Rigid,
                1 => ContactLaw::Linear {
                    stiffness_n_per_m: 2e8,
                },
                _ => ContactLaw::PowerLaw {
                    coefficient: 1e13,
                    exponent: 1.5,
                },
            };
            let rank = rng.random_range(1..=N);
            let k_panel = 10f64.powf(rng.random_range(4.0..8.0));
            let (p, b) = problem::<N>(&mut rng, rank, k_panel, law);
            let mut warm = p.cold();
            let sol = p.solve(&mut warm, &b);
            assert!(!sol.fallback, "case {case}: fallback on {p:?} {b:?}");
            let v = kkt(&p, &sol.w, &b);
            assert!(v <= 1e3, "case {case}: optimality off by {v} x tol, {p:?}");
            if matches!(law, ContactLaw::PowerLaw { .. }) {
                continue;
            }
            let (tol_w, tol_f) = tols(&p, &b);
            let mut ew = p.cold();
            let ex = p.exhaustive(&mut ew, &b, tol_w, tol_f);
            assert!(kkt(&p, &ex.w, &b) <= 1e3, "exhaustive search off");
            let band = (0..N).fold(1e-6f64, |m, i| m.max((p.hi[i] - p.lo[i]).abs()));
            for i in 0..N {
                assert!(
                    (sol.w[i] - ex.w[i]).abs() <= 1e-6 * band,
                    "case {case} roller {i}: {} vs exhaustive {}",
                    sol.w[i],
                    ex.w[i]
                );
                assert!(
                    (sol.r[i] - ex.r[i]).abs() <= 1e-5 * tol_f / 1e-9,
                    "case {case} roller {i}: reaction {} vs exhaustive {}",
                    sol.r[i],
                    ex.r[i]
                );
            }
            // The pivots alone from a random state reach the same solution.
            let start: [u8; N] = std::array::from_fn(|i| {
                if p.fixed(i) {
                    BOTH
                } else if matches!(law, ContactLaw::Rigid) {
                    [FREE, LOWER, UPPER][rng.random_range(0..3)]
                } else {
                    rng.random_range(0..4u8)
                }
            });
            let mut pw = p.cold();
            let (_, w, its) = p
                .pivot(&mut pw, start, &b, tol_w, tol_f)
                .unwrap_or_else(|| panic!("case {case}: pivots did not settle on {p:?}"));
            if its > 1 {
                pivoted += 1;
            }
            for i in 0..N {
                assert!(
                    (w[i] - ex.w[i]).abs() <= 1e-6 * band,
                    "case {case} roller {i}: pivots {} vs exhaustive {}",
                    w[i],
                    ex.w[i]
                );
            }
        }
        assert!(pivoted > cases / 4, "the pivots were exercised: {pivoted}");
    }

    #[test]
    fn random_problems_match_the_exhaustive_search_2_rollers() {
        check_random::<2>(1, 600);
    }

    #[test]
    fn random_problems_match_the_exhaustive_search_4_rollers() {
        check_random::<4>(2, 600);
    }

    #[test]
    fn random_problems_match_the_exhaustive_search_6_rollers() {
        check_random::<6>(3, 150);
    }

    #[test]
    fn random_problems_match_the_exhaustive_search_8_rollers() {
        check_random::<8>(4, 30);
    }

    /// A 2-roller problem with a known answer by hand: two rollers on a beam of stiffness `k`
    /// coupling them (S = k [[1, -1], [-1, 1]]), roller 0 pushed down by 100 N against its
    /// rigid lower face at 0, roller 1 free in a band of +-1 mm around 0. The coupling spring
    /// pulls roller 1 toward roller 0 until the energy is at its minimum: both at 0 with no
    /// force in the beam, roller 0's face carrying the 100 N.
    #[test]
    fn two_rollers_by_hand() {
        let k = 1e6;
        let p = ContactProblem::<2>::new(
            [[k, -k], [-k, k]],
            1e-3,
            [0.0, -1e-3],
            [1e-3, 1e-3],
            [0.5e-3, 0.0],
            ContactLaw::Rigid,
        );
        let b = [100.0, 0.0];
        let mut warm = p.cold();
        let sol = p.solve(&mut warm, &b);
        assert!(!sol.fallback);
        // eps pulls roller 0 toward 0.5 mm and roller 1 toward 0, both by micro-newtons.
        assert!(sol.w[0].abs() < 1e-12, "{:?}", sol.w);
        assert!(sol.w[1].abs() < 1e-9, "{:?}", sol.w);
        assert!((sol.r[0] - 100.0).abs() < 1e-6, "{:?}", sol.r);
        assert!(sol.r[1].abs() < 1e-6, "{:?}", sol.r);
        // Linear contact of stiffness kc: roller 0 sinks by 100 N / kc.
        let kc = 2e8;
        let lin = ContactProblem {
            law: ContactLaw::Linear {
                stiffness_n_per_m: kc,
            },
            ..p
        };
        let mut warm = lin.cold();
        let sol = lin.solve(&mut warm, &b);
        assert!(!sol.fallback);
        assert!((sol.w[0] + 100.0 / kc).abs() < 1e-12, "{:?}", sol.w);
        assert!((sol.w[1] + 100.0 / kc).abs() < 1e-9, "{:?}", sol.w);
    }
}
