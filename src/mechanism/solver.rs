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
//! Two implementations of that model, and this file chooses between them: the plain path for
//! any layout, in reading order the condensation (`condense.rs`), the contact problem
//! (`contact.rs`) and the stroke walk (`walk.rs`), which [`PanelSolver::solve_reference`] runs;
//! and the fast kernel of the paper's 4 x 2 layout (`fast/`, a leaf: the condensation arranged
//! for speed and the stroke walked as a piecewise-affine function of the step loads, in AVX2
//! lanes where the CPU has them), which [`PanelSolver::solve`], [`PanelSolver::solve_observed`]
//! and [`PanelSolver::history`] take where it applies. The kernel gives a sample it cannot
//! handle (non-finite inputs, actuators rigged apart, a factorisation or iteration that fails)
//! back to the plain path, and the tests below hold it to the plain path within 1e-9 of the
//! forces, and its AVX2 build to the bits of its baseline build.
//!
//! Sign conventions: `v` positive in the deployment direction, so a positive actuator force pushes
//! the flap out; `w` positive along the panel normal on the side the aerodynamic load pushes
//! towards; the along-track component of the aerodynamic load opposes deployment. The solver is
//! pure: no I/O, and no allocation in [`PanelSolver::solve`].

use super::contact::ContactLaw;
use super::dims::{MAX_ROLLERS, PerRoller};
use super::fast::Kernel;
use super::sample::ArcStep;
pub use super::sample::{SampleInputs, SolveSummary, StepLoad, StepResult, TrackShape};
use super::stiffness::PanelStiffness;

/// A mechanism prepared for fast repeated solves.
#[derive(Debug, Clone)]
pub struct PanelSolver {
    /// Rollers and actuators.
    pub(super) n: usize,
    pub(super) m: usize,
    /// The attachment matrix (extras condensed out), `2N + M` square, row-major, N/m.
    pub(super) kg: Vec<f64>,
    /// Its largest absolute entry, N/m.
    pub(super) kmax: f64,
    pub(super) steps: Vec<StepLoad>,
    pub(super) contact: ContactLaw,
    pub(super) friction: f64,
    /// Share of the aerodynamic load at each roller (sums to 1).
    pub(super) weights: PerRoller,
    /// Whether every share is the same (the fast kernel's load split).
    pub(super) uniform: bool,
    pub(super) track: TrackShape,
    /// The fast kernel, where it applies: the paper's layout (4 rollers, 2 actuators), equal
    /// load shares, straight tracks and an exactly symmetric matrix.
    pub(super) fast: Option<Kernel>,
    /// On arc tracks, each step's share of the arc geometry (empty on straight tracks).
    pub(super) arc_steps: Vec<ArcStep>,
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
        let mut solver = PanelSolver {
            n,
            m,
            kmax: kg.iter().fold(0.0f64, |a, v| a.max(v.abs())),
            kg,
            steps,
            contact,
            friction,
            weights: PerRoller::filled(n, 1.0 / n as f64),
            uniform: true,
            track: TrackShape::Straight,
            fast: None,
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

    /// The fast kernel, where it applies (see the `fast` field).
    fn update_fast(&mut self) {
        self.fast = if self.uniform && self.track == TrackShape::Straight {
            Kernel::new(&self.kg, self.n, self.m, &self.steps, self.contact)
        } else {
            None
        };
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

    /// Solve the force history of one sample, calling `observe` at every step; returns the peaks.
    /// Allocation-free.
    pub fn solve_observed(
        &self,
        x: &SampleInputs,
        mut observe: impl FnMut(&StepResult),
    ) -> SolveSummary {
        // A dry run first, so that a sample the fast path gives up on mid-stroke is observed once,
        // by the reference; the fast path is deterministic, so the second run succeeds too.
        if let Some(kernel) = &self.fast
            && kernel
                .observed(x, self.mu(x), &self.steps, &mut |_| {})
                .is_some()
            && let Some(s) = kernel.observed(x, self.mu(x), &self.steps, &mut observe)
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
        self.walk(x, Some(&mut observe))
    }

    /// The plain path's walk of `x`, every step observed by `observe` if given (with none, the
    /// steps' results are not built).
    fn walk(&self, x: &SampleInputs, observe: Option<&mut dyn FnMut(&StepResult)>) -> SolveSummary {
        debug_assert_eq!(
            x.rollers(),
            self.n,
            "sample inputs for another roller count"
        );
        fn go<const N: usize>(
            s: &PanelSolver,
            x: &SampleInputs,
            o: Option<&mut dyn FnMut(&StepResult)>,
        ) -> SolveSummary {
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU has AVX2 (checked just above), the one requirement of the
                // `target_feature` function.
                return unsafe { s.solve_general_avx2::<N>(x, o) };
            }
            s.solve_general::<N>(x, o)
        }
        by_rollers!(self.n, go, self, x, observe)
    }

    /// [`PanelSolver::walk`] in the baseline build whatever the CPU (the oracle of the AVX2
    /// build's bits).
    #[cfg(test)]
    fn walk_baseline(&self, x: &SampleInputs) -> SolveSummary {
        fn go<const N: usize>(s: &PanelSolver, x: &SampleInputs) -> SolveSummary {
            s.solve_general::<N>(x, None)
        }
        by_rollers!(self.n, go, self, x)
    }

    /// Peak figures of one sample. Allocation-free: this is the Monte Carlo's per-sample call.
    pub fn solve(&self, x: &SampleInputs) -> SolveSummary {
        if let Some(kernel) = &self.fast
            && let Some(s) = kernel.summary(x, self.mu(x), &self.steps)
        {
            return s;
        }
        self.walk(x, None)
    }

    /// The rolling friction coefficient of sample `x`.
    #[inline(always)]
    pub(super) fn mu(&self, x: &SampleInputs) -> f64 {
        x.friction.unwrap_or(self.friction)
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
    use super::super::condense::{Condensed, condense};
    use super::super::fast::{N_ACTUATORS, N_ROLLERS};
    use super::super::sample::{EPS_REL, TrackTurns};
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
                    let g: f64 = (0..4).map(|j| cd.gt[j][i] * fu[j]).sum();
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
        let cd = condense::<4>(&solver.kg, solver.m, x);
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
        let cd = condense::<4>(&solver.kg, solver.m, x);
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
                    .map(|j| cd.gt[j][r] * -solver.friction * face[j])
                    .sum();
                let (model, got) = if r < 4 {
                    (react[r] + friction, h.roller_normal_n[r])
                } else {
                    let a = r - 4;
                    let (fu, _) = turned_aero(x, load);
                    let g: f64 = (0..4).map(|j| cd.gt[j][r] * fu[j]).sum();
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
            let kernel = solver.fast.as_ref().expect("the paper layout's kernel");
            let portable = kernel.factor_tables_match(&x, k_contact, 1e-12);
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
                let kernel = solver.fast.as_ref().expect("the paper layout's kernel");
                let (mu, steps) = (solver.mu(&x), solver.steps());
                let (dispatched, body) = (
                    kernel.summary(&x, mu, steps),
                    kernel.summary_body(&x, mu, steps, false),
                );
                assert_eq!(format!("{dispatched:?}"), format!("{body:?}"), "{x:?}");
                compared += usize::from(body.is_some());
            }
        }
        assert!(compared >= 150, "{compared}");
    }

    #[test]
    fn plain_walk_gives_the_same_bits_with_and_without_avx2() {
        // `solve` takes the plain walk's AVX2 build where the CPU has it; `walk_baseline` the
        // baseline build. Arc tracks (the slat), straight tracks of three rollers on two
        // actuators and six on three (an FE panel), every contact law, friction, actuators
        // rigged apart.
        use crate::fe::shipped::{benchmark_solver, four_track_six_rollers};
        use rand::{RngExt, SeedableRng};
        let shipped = |file: &str| {
            let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("assemblies")
                .join(file);
            let mech = crate::input::load(&path)
                .expect("shipped assembly")
                .mechanism
                .expect("a mechanism");
            mech.solver()
        };
        let six = benchmark_solver(
            &four_track_six_rollers(&[
                [0.25, 0.75, -0.15],
                [0.25, 1.8, -0.15],
                [0.25, 2.85, -0.15],
            ]),
            6,
            3,
        );
        let laws = [
            None,
            Some(ContactLaw::Rigid),
            Some(ContactLaw::PowerLaw {
                coefficient: 1e13,
                exponent: 1.5,
            }),
        ];
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(11);
        let mut compared = 0;
        for base in [
            shipped("slat_two_track.toml"),
            shipped("three_track_flap.toml"),
            six,
        ] {
            assert!(base.fast.is_none(), "the plain walk's layouts");
            for law in laws {
                let mut solver = base.clone();
                if let Some(law) = law {
                    solver.contact = law;
                }
                for case in 0..12 {
                    let mut x = SampleInputs::aligned(solver.n);
                    for i in 0..solver.n {
                        x.misalign_rad[i] = rng.random_range(-2.0f64..2.0).to_radians();
                        x.offset_m[i] = rng.random_range(-0.3e-3..0.3e-3);
                        x.clearance_m[i] = rng.random_range(0.0..0.4e-3);
                    }
                    x.stiffness_scale = rng.random_range(0.8..1.2);
                    if case % 3 == 2 {
                        let d: Vec<f64> = (0..solver.m)
                            .map(|_| rng.random_range(-0.2e-3..0.2e-3))
                            .collect();
                        x.actuator_offset_m = super::super::dims::PerActuator::from_slice(&d);
                    }
                    let (dispatched, baseline) = (solver.solve(&x), solver.walk_baseline(&x));
                    assert_eq!(
                        format!("{dispatched:?}"),
                        format!("{baseline:?}"),
                        "{law:?} {x:?}"
                    );
                    compared += 1;
                }
            }
        }
        assert_eq!(compared, 108);
    }

    #[test]
    fn arc_steps_give_the_arc_shift_bits_and_the_local_turn_to_rounding() {
        // The step's turns come without a sine or arc tangent of the step (the expanded form of
        // `TrackTurns::at_arc_step`); they are held to the angle of `TrackShape::local_turn`
        // (an arc tangent of the closed form) within two units in the last place of 1 (4.5e-16)
        // absolute, and the shifts to the bits
        // of `TrackShape::arc_shift`.
        let track = TrackShape::Arc { radius_m: 1.2 };
        let mut x = SampleInputs::aligned(4);
        // Two tracks of two rollers (equal misalignments), an aligned roller and tiny, large
        // and negative turns.
        let cases = [
            [3e-4, 3e-4, -2e-3, -2e-3],
            [0.0, 1e-9, 0.05, -0.05],
            [-0.3, 0.2, 0.0, 0.2],
        ];
        let mut worst = 0.0f64;
        for th in cases {
            x.misalign_rad = PerRoller::from_slice(&th);
            for s in [0.0, 1e-6, 0.01, 0.125, 0.25, 2.0] {
                let a = ArcStep::new(1.2, s);
                let mut via_stroke = TrackTurns::<4>::new(&x, track);
                via_stroke.at_stroke(&x, track, s);
                let mut got = TrackTurns::<4>::new(&x, track);
                got.at_arc_step(&x, &a);
                for i in 0..4 {
                    let (sw, cw) = track.local_turn(th[i], s).sin_cos();
                    let err = (got.sin[i] - sw).abs().max((got.cos[i] - cw).abs());
                    worst = worst.max(err);
                    assert!(err <= 4.5e-16, "{th:?} {s} {i}: {err:e}");
                    assert_eq!(
                        (got.sin[i].to_bits(), got.cos[i].to_bits()),
                        (via_stroke.sin[i].to_bits(), via_stroke.cos[i].to_bits())
                    );
                    if th[i] == 0.0 || s == 0.0 {
                        assert_eq!((got.sin[i], got.cos[i]), th[i].sin_cos(), "{th:?} {s}");
                    }
                    let shift = th[i].tan() * a.shift;
                    assert_eq!(shift.to_bits(), track.arc_shift(th[i], s).to_bits());
                }
            }
        }
        assert!(worst > 0.0, "the two forms are different arithmetic");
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
