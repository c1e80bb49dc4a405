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
//! primal-dual active set iteration warm-started from the previous stroke step, with exhaustive
//! enumeration of the contact states (3 or 4 per roller) as a fallback; linear contact is piecewise linear and
//! solved the same way; the power law (Hertz-like) is solved by Newton's method with an energy line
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

/// LU factors of an N x N matrix with partial pivoting.
#[derive(Debug, Clone, Copy)]
struct Lu<const N: usize> {
    lu: [[f64; N]; N],
    piv: [usize; N],
}

impl<const N: usize> Lu<N> {
    fn factor(mut a: [[f64; N]; N]) -> Option<Lu<N>> {
        let mut piv: [usize; N] = std::array::from_fn(|i| i);
        for k in 0..N {
            let mut p = k;
            for i in (k + 1)..N {
                if a[i][k].abs() > a[p][k].abs() {
                    p = i;
                }
            }
            if a[p][k] == 0.0 || !a[p][k].is_finite() {
                return None;
            }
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

/// The normal-contact problem of one sample: condensed normal stiffness and the bands.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ContactProblem<const N: usize> {
    /// `S_ww`, N/m.
    pub s: [[f64; N]; N],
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
    cached: Option<([u8; N], Lu<N>)>,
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
    /// True if the iteration needed the exhaustive fallback.
    pub fallback: bool,
    /// Linear solves (active-set iterations or Newton steps) used.
    pub iterations: u32,
}

impl<const N: usize> ContactProblem<N> {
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
    #[inline]
    fn panel_force(&self, w: &[f64; N], b: &[f64; N]) -> [f64; N] {
        let mut f = [0.0; N];
        for i in 0..N {
            let mut s = b[i] + self.eps * (w[i] - self.mid[i]);
            for j in 0..N {
                s += self.s[i][j] * w[j];
            }
            f[i] = s;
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

    fn rhs(&self, state: &[u8; N], b: &[f64; N]) -> [f64; N] {
        let mut r = [0.0; N];
        for i in 0..N {
            r[i] = -b[i] + self.eps * self.mid[i];
            match self.law {
                ContactLaw::Rigid => match state[i] {
                    LOWER => r[i] = self.lo[i],
                    UPPER => r[i] = self.hi[i],
                    BOTH => r[i] = self.mid[i],
                    _ => {}
                },
                ContactLaw::Linear {
                    stiffness_n_per_m: k,
                } => {
                    if state[i] & LOWER != 0 {
                        r[i] += k * self.lo[i];
                    }
                    if state[i] & UPPER != 0 {
                        r[i] += k * self.hi[i];
                    }
                }
                ContactLaw::PowerLaw { .. } => {}
            }
        }
        r
    }

    fn solve_state(
        &self,
        warm: &mut ContactWarm<N>,
        state: [u8; N],
        b: &[f64; N],
    ) -> Option<[f64; N]> {
        let lu = match warm.cached {
            Some((s, lu)) if s == state => lu,
            _ => {
                let lu = Lu::factor(self.system(&state))?;
                warm.cached = Some((state, lu));
                lu
            }
        };
        Some(lu.solve(&self.rhs(&state, b)))
    }

    /// The state implied by positions `w` and panel forces `f` (one active-set update).
    #[inline]
    fn next_state(
        &self,
        state: &[u8; N],
        w: &[f64; N],
        f: &[f64; N],
        tol_w: f64,
        tol_f: f64,
    ) -> [u8; N] {
        let mut next = *state;
        for i in 0..N {
            match self.law {
                ContactLaw::Rigid => {
                    next[i] = match state[i] {
                        BOTH => BOTH,
                        FREE if w[i] > self.hi[i] + tol_w => UPPER,
                        FREE if w[i] < self.lo[i] - tol_w => LOWER,
                        LOWER if f[i] < -tol_f => FREE,
                        UPPER if f[i] > tol_f => FREE,
                        s => s,
                    }
                }
                _ => {
                    let mut s = FREE;
                    if w[i] < self.lo[i] {
                        s |= LOWER;
                    }
                    if w[i] > self.hi[i] {
                        s |= UPPER;
                    }
                    next[i] = s;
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
    #[inline]
    pub fn face_loads(&self, w: &[f64; N], f: &[f64; N]) -> [f64; N] {
        let mut out = [0.0; N];
        for i in 0..N {
            out[i] = match self.law {
                ContactLaw::Rigid => f[i].abs(),
                law => {
                    law.force((self.lo[i] - w[i]).max(0.0))
                        + law.force((w[i] - self.hi[i]).max(0.0))
                }
            };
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
        for it in 0..24 {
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
        // The linear law's energy is convex and piecewise quadratic: where the full active-set
        // steps cycle, Newton's method with an energy line search (the power law's solver)
        // comes close to the minimum; the state its positions imply is then solved exactly and
        // kept if it is consistent (at the exhaustive search's tolerances).
        if let ContactLaw::Linear { .. } = self.law {
            let (w0, _) = self.newton(warm.w, b, tol_f);
            let f0 = self.panel_force(&w0, b);
            let st = self.next_state(&warm.state, &w0, &f0, tol_w, tol_f);
            warm.cached = None;
            if let Some(w) = self.solve_state(warm, st, b) {
                let f = self.panel_force(&w, b);
                if self.consistent(&st, &w, &f, tol_w * 1e3, tol_f * 1e3) {
                    warm.state = st;
                    warm.w = w;
                    return self.finish(w, b, true);
                }
            }
        }
        // Exhaustive fallback over all contact states (3 per roller that can move).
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
    pub fn affine(
        &self,
        warm: &mut ContactWarm<N>,
        state: [u8; N],
        basis: &[[f64; N]; 3],
    ) -> Option<Affine<N>> {
        let lu = match warm.cached {
            Some((s, lu)) if s == state => lu,
            _ => {
                let lu = Lu::factor(self.system(&state))?;
                warm.cached = Some((state, lu));
                lu
            }
        };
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

    /// One stroke step with load coefficients `c` (see [`ContactProblem::affine`]), updating
    /// the contact state as needed; writes the roller positions and track reactions into `w`
    /// and `f`. Falls back to the general solve if the state iteration does not settle. Returns
    /// (used the exhaustive fallback, state iterations).
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn step(
        &self,
        warm: &mut ContactWarm<N>,
        aff: &mut Option<Affine<N>>,
        basis: &[[f64; N]; 3],
        c: [f64; 3],
        (tol_w, tol_f): (f64, f64),
        w: &mut [f64; N],
        f: &mut [f64; N],
    ) -> (bool, u32) {
        if let ContactLaw::PowerLaw { .. } = self.law {
            let sol = self.solve(warm, &combine(basis, c));
            *w = sol.w;
            *f = sol.r;
            return (sol.fallback, sol.iterations);
        }
        let mut state = aff.as_ref().map(|a| a.state).unwrap_or(warm.state);
        // The states visited: an update back to one of them is a cycle, which more updates
        // would only repeat (the general solve below takes over at once).
        let mut seen = [[0u8; N]; 24];
        for it in 0..24u32 {
            match aff.as_ref() {
                Some(a) if a.state == state => a.eval_into(c, w, f),
                _ => {
                    // A candidate state: one direct solve to test it; the affine basis is built
                    // only for a state that holds, and then serves the following steps.
                    let b = combine(basis, c);
                    let Some(x) = self.solve_state(warm, state, &b) else {
                        break;
                    };
                    *w = x;
                    *f = self.panel_force(w, &b);
                }
            }
            let next = self.next_state(&state, w, f, tol_w, tol_f);
            if next == state {
                if aff.as_ref().is_none_or(|a| a.state != state) {
                    *aff = self.affine(warm, state, basis);
                }
                warm.state = state;
                return (false, it);
            }
            seen[it as usize] = state;
            if seen[..=it as usize].contains(&next) {
                break;
            }
            state = next;
        }
        *aff = None;
        let sol = self.solve(warm, &combine(basis, c));
        *w = sol.w;
        *f = sol.r;
        (true, sol.iterations)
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
