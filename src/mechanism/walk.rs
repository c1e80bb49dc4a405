//! The stroke walk of the plain path, for any layout: per sample the condensation
//! (`condense.rs`), then per stroke step the roller contact problem (`contact.rs`) and the
//! actuator forces and roller reactions from `r_p = S a_p + G f_u - f_p`.
//!
//! The load on the roller normal DOFs at a step is `b = s beta_s + A beta_a + N beta_n` for
//! stroke `s`, total along-track aerodynamic load `A` and total normal load `N` (the load basis,
//! see `solve_general`); on straight tracks it is built once per sample and the contact
//! problem's affine map of a contact state carries over from step to step; on arc tracks the
//! track positions and each track's local turn move along the stroke, and each step's load is
//! computed from that step's turns (the basis rows regrouped, see `solve_general`) and solved
//! directly.

use super::condense::condense;
use super::contact::{ContactWarm, Load};
use super::dims::{MAX_ACTUATORS, PerActuator, PerRoller};
use super::sample::{SampleInputs, SolveSummary, StepResult, TrackShape, TrackTurns};
use super::sample::{contact_problem_n, load_scale};
use super::solver::{EPS_FLOOR_REL, PanelSolver};

/// Arc-track steps whose turns are computed together.
const ARC_TURN_BATCH: usize = 8;

impl PanelSolver {
    /// [`PanelSolver::solve_general`] compiled for AVX2 (the walk and its contact steps are
    /// inlined). No FMA and no reassociation, so the same IEEE operations in the same order:
    /// the baseline build's bits, which a test holds it to.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    pub(super) fn solve_general_avx2<const N: usize>(
        &self,
        x: &SampleInputs,
        observe: Option<&mut dyn FnMut(&StepResult)>,
    ) -> SolveSummary {
        self.solve_general::<N>(x, observe)
    }

    /// The plain path's force history of one sample of `N` rollers, every step observed by
    /// `observe` if given.
    #[inline(always)]
    pub(super) fn solve_general<const N: usize>(
        &self,
        x: &SampleInputs,
        mut observe: Option<&mut dyn FnMut(&StepResult)>,
    ) -> SolveSummary {
        let (n, m) = (N, self.m);
        let cd = condense::<N>(&self.kg, self.m, x);
        let mut sww = [[0.0; N]; N];
        for i in 0..N {
            sww[i].copy_from_slice(&cd.s[i][..N]);
        }
        let floor = if self.fast.is_some() {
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
        for i in 0..N {
            let mut bs = cd.s[i][n];
            for a in 1..m {
                bs += cd.s[i][n + a];
            }
            basis[0][i] = bs;
        }
        // The aerodynamic rows of the basis, which turn with the tracks.
        let k_aero = x.aero_scale;
        let load_basis = |turn: &TrackTurns<N>,
                          basis: &mut [[f64; N]; 3],
                          ga_q: &mut [f64; MAX_ACTUATORS],
                          gn_q: &mut [f64; MAX_ACTUATORS]| {
            for i in 0..N {
                basis[1][i] =
                    k_aero * (turn.q_sin[i] - self.shared_turned(&cd.g_row(i), &turn.cos));
                basis[2][i] =
                    -k_aero * (self.shared_turned(&cd.g_row(i), &turn.sin) + turn.q_cos[i]);
            }
            for a in 0..m {
                ga_q[a] = k_aero * self.shared_turned(&cd.g_row(n + a), &turn.cos);
                gn_q[a] = k_aero * self.shared_turned(&cd.g_row(n + a), &turn.sin);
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
        // On arc tracks the step's load and the actuators' share of the aerodynamic load.
        let mut arc_load = [0.0; N];
        let mut aero_act = [0.0; MAX_ACTUATORS];
        let mut batch_sin = [[0.0; N]; ARC_TURN_BATCH];
        let mut batch_cos = [[0.0; N]; ARC_TURN_BATCH];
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
                // The turns of the next few steps at once (independent of the contact state,
                // so their roots and quotients overlap), then this step's.
                let slot = step % ARC_TURN_BATCH;
                if slot == 0 {
                    for (k, a) in self.arc_steps[step..]
                        .iter()
                        .take(ARC_TURN_BATCH)
                        .enumerate()
                    {
                        turn.arc_turns(x, a, &mut batch_sin[k], &mut batch_cos[k]);
                    }
                }
                (turn.sin, turn.cos) = (batch_sin[slot], batch_cos[slot]);
                // The step's load straight from the turns, without the basis: with
                // u_j = q_j (A cos_j + N sin_j), the roller load is
                // b_i = s beta_s,i + S_wa,i d + k (q_i (A sin_i - N cos_i) - G_i u) and the
                // actuators take -k G_a u (the basis rows times A and N, regrouped).
                let (along, normal) = (load.aero_along_n, load.aero_normal_n);
                let mut u = [0.0; N];
                for j in 0..N {
                    u[j] = self.weights[j] * (along * turn.cos[j] + normal * turn.sin[j]);
                }
                // gu_r = sum_j G_rj u_j, j in order: for the roller rows a column at a time,
                // for the actuators row by row.
                let mut gu = [0.0; N];
                for r in 0..N {
                    gu[r] = cd.gt[0][r] * u[0];
                }
                for j in 1..N {
                    for r in 0..N {
                        gu[r] += cd.gt[j][r] * u[j];
                    }
                }
                for r in 0..N {
                    let v = self.weights[r] * (along * turn.sin[r] - normal * turn.cos[r]);
                    arc_load[r] = stroke_basis[r] * s + rig_w[r] + k_aero * (v - gu[r]);
                }
                for a in 0..m {
                    let row = cd.g_row(n + a);
                    let mut gu = row[0] * u[0];
                    for j in 1..N {
                        gu += row[j] * u[j];
                    }
                    aero_act[a] = -k_aero * gu;
                }
                aff = None;
            }
            let mut c = [s, load.aero_along_n, load.aero_normal_n];
            if rigged && !arc {
                for i in 0..N {
                    basis[0][i] = stroke_basis[i] * s + rig_w[i];
                }
                c[0] = 1.0;
                aff = None;
            }
            let (fallback, iterations) = problem.step(
                &mut warm,
                &mut aff,
                if arc {
                    Load::Direct(&arc_load)
                } else {
                    Load::Basis(&basis, c)
                },
                tols,
                keep_affine,
                &mut w,
                &mut rw,
            );
            // Actuator forces: r_a = S_aw w + S_aa 1 s + G_a f_u, with f_u the turned aero load
            // above plus rolling friction below.
            let mut act = [0.0; MAX_ACTUATORS];
            for a in 0..m {
                let r = n + a;
                let mut v = if arc {
                    sa_s[a] * s + aero_act[a] + rig_a[a]
                } else {
                    sa_s[a] * s - ga_q[a] * load.aero_along_n - gn_q[a] * load.aero_normal_n
                        + rig_a[a]
                };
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
                // (G df)_r = 0 + sum_j G_rj df_j, j in order: for the roller rows a column at
                // a time, for the actuators row by row.
                let mut g_df = [0.0; N];
                for j in 0..N {
                    for r in 0..N {
                        g_df[r] += cd.gt[j][r] * df[j];
                    }
                }
                for r in 0..N {
                    rw[r] += g_df[r];
                }
                for a in 0..m {
                    let row = cd.g_row(n + a);
                    let mut v = 0.0;
                    for j in 0..N {
                        v += row[j] * df[j];
                    }
                    act[a] += v;
                }
            }
            if fallback {
                summary.fallback_steps += 1;
            }
            summary.contact_iterations += iterations;
            for (a, f) in act[..m].iter().enumerate() {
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
            if let Some(observe) = observe.as_mut() {
                observe(&StepResult {
                    step,
                    stroke_m: s,
                    deflection_rad: load.deflection_rad,
                    actuator_n: PerActuator::from_slice(&act[..m]),
                    roller_normal_n: PerRoller::from_slice(&rw),
                    roller_position_m: PerRoller::from_slice(&w),
                });
            }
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
}
