//! The fast kernel of the paper's layout (4 rollers, 2 actuators, equal load shares, straight
//! tracks, an exactly symmetric matrix): the same model as the plain path (`condense.rs`,
//! `contact.rs`, `walk.rs`), arranged so that a stroke step costs a few dozen floating-point
//! operations. A leaf: nothing outside this folder names the layout's sizes, and the plain path
//! is the oracle its tests hold it to (`solver.rs`: within 1e-9 of the forces, the same bits in
//! the AVX2 and baseline builds).
//!
//! - `condense.rs`: the condensation (eq. 3-6) arranged for the 4 x 2 layout, for the rigid and
//!   power laws;
//! - `walk.rs`: the stroke walked as a piecewise-affine function of the step loads (rigid law)
//!   and by Newton steps (power law);
//! - `spring.rs`, `quad.rs`: the linear law's walk in explicit 4-wide lanes, portable and AVX2.
//!
//! [`Kernel`] is the whole interface: built once per solver (`None` where the layout is not the
//! paper's), it answers a sample or gives up (`None`) and the caller solves that sample with the
//! plain path. The instruction set is chosen once, when the kernel is built.

pub(crate) mod condense;
mod quad;
pub(crate) mod spring;
mod walk;

use super::contact::ContactLaw;
use super::sample::{SampleInputs, SolveSummary, StepLoad, StepResult};
use walk::Panel;

/// Number of rollers of the paper's panel, the layout of this kernel.
pub const N_ROLLERS: usize = 4;
/// Number of actuators of the paper's panel.
pub const N_ACTUATORS: usize = 2;
/// Number of attachment DOFs of the paper's panel.
pub const N_DOF: usize = 2 * N_ROLLERS + N_ACTUATORS;

/// A panel of the paper's layout prepared for the fast kernel.
#[derive(Debug, Clone)]
pub(crate) struct Kernel {
    /// The attachment matrix, N/m.
    k: [[f64; N_DOF]; N_DOF],
    contact: ContactLaw,
    /// The steps that can set the largest load magnitude (see [`scale_steps`]).
    scale_steps: Vec<StepLoad>,
    /// Whether the CPU has AVX2 (then the summary runs the AVX2 build).
    avx2: bool,
}

impl Kernel {
    /// The kernel of an attachment matrix `kg` (`2N + M` square, row-major, N/m) with `rollers`
    /// and `actuators`, for the stroke `steps` and the contact law; `None` unless the layout is
    /// the paper's and `kg` exactly symmetric. (Equal load shares and straight tracks are the
    /// caller's to check.)
    pub(crate) fn new(
        kg: &[f64],
        rollers: usize,
        actuators: usize,
        steps: &[StepLoad],
        contact: ContactLaw,
    ) -> Option<Kernel> {
        if rollers != N_ROLLERS || actuators != N_ACTUATORS || kg.len() != N_DOF * N_DOF {
            return None;
        }
        let symmetric = (0..N_DOF).all(|i| (0..i).all(|j| kg[i * N_DOF + j] == kg[j * N_DOF + i]));
        if !symmetric {
            return None;
        }
        let k = std::array::from_fn(|i| std::array::from_fn(|j| kg[i * N_DOF + j]));
        #[cfg(target_arch = "x86_64")]
        let avx2 = std::arch::is_x86_feature_detected!("avx2");
        #[cfg(not(target_arch = "x86_64"))]
        let avx2 = false;
        Some(Kernel {
            k,
            contact,
            scale_steps: scale_steps(steps),
            avx2,
        })
    }

    /// `f` of the sample prepared for the rigid and power laws' walks: `None` if the kernel
    /// does not take the sample. (A callback rather than a returned `Panel`, which would be
    /// copied.)
    #[inline(always)]
    fn with_panel<R>(
        &self,
        x: &SampleInputs,
        mu: f64,
        f: impl FnOnce(&Panel) -> Option<R>,
    ) -> Option<R> {
        if !takes(x) {
            return None;
        }
        let cd = condense::condense(&self.k, x)?;
        let panel = Panel::new(&cd, x, self.contact, mu, &self.scale_steps);
        f(&panel)
    }

    /// The force history of sample `x` with rolling friction `mu` along `steps`, every step
    /// observed; `None`: the kernel gave up (possibly after observing some steps).
    pub(crate) fn observed(
        &self,
        x: &SampleInputs,
        mu: f64,
        steps: &[StepLoad],
        observe: &mut impl FnMut(&StepResult),
    ) -> Option<SolveSummary> {
        if let ContactLaw::Linear { stiffness_n_per_m } = self.contact {
            if !takes(x) {
                return None;
            }
            return spring::portable::solve(&self.k, x, stiffness_n_per_m, mu, steps, observe);
        }
        self.with_panel(x, mu, |panel| match self.contact {
            ContactLaw::PowerLaw { .. } => walk::walk_power(panel, steps, observe),
            _ => walk::walk_linear(panel, steps, observe),
        })
    }

    /// The peaks of sample `x` (`None`: the kernel gave up), compiled for AVX2 where the CPU
    /// has it. The same IEEE operations in the same order either way (AVX2 without FMA gives
    /// the compiler 3-operand and 4-wide instructions, not other arithmetic), so the results are
    /// bit-identical on every machine; a test holds the two builds to that.
    #[inline]
    pub(crate) fn summary(
        &self,
        x: &SampleInputs,
        mu: f64,
        steps: &[StepLoad],
    ) -> Option<SolveSummary> {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: `avx2` is set only where the CPU was found to support AVX2 (`new`), the
            // one requirement of the `target_feature` function.
            return unsafe { self.summary_avx2(x, mu, steps) };
        }
        self.summary_body(x, mu, steps, false)
    }

    /// [`Kernel::summary_body`] compiled for AVX2 (the whole kernel is inlined).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn summary_avx2(&self, x: &SampleInputs, mu: f64, steps: &[StepLoad]) -> Option<SolveSummary> {
        self.summary_body(x, mu, steps, true)
    }

    /// The peaks, for either instruction set. (Written out rather than through
    /// [`Kernel::with_panel`]'s closure, which LLVM kept out of line, so that the whole walk is
    /// compiled into the AVX2 build. The power law keeps the closure: inlining its Newton walk
    /// made it slower.)
    #[inline(always)]
    pub(crate) fn summary_body(
        &self,
        x: &SampleInputs,
        mu: f64,
        steps: &[StepLoad],
        avx2: bool,
    ) -> Option<SolveSummary> {
        if let ContactLaw::PowerLaw { .. } = self.contact {
            return self.with_panel(x, mu, |panel| walk::walk_power(panel, steps, &mut |_| {}));
        }
        if !takes(x) {
            return None;
        }
        if let ContactLaw::Linear { stiffness_n_per_m } = self.contact {
            let k = &self.k;
            #[cfg(target_arch = "x86_64")]
            if avx2 {
                // SAFETY: `avx2` is true only in the AVX2 build, which `summary` calls only
                // where the CPU supports AVX2.
                return unsafe {
                    spring::avx2::solve(k, x, stiffness_n_per_m, mu, steps, &mut |_| {})
                };
            }
            let _ = avx2;
            return spring::portable::solve(k, x, stiffness_n_per_m, mu, steps, &mut |_| {});
        }
        let cd = condense::condense(&self.k, x)?;
        let panel = Panel::new(&cd, x, self.contact, mu, &self.scale_steps);
        walk::walk_linear(&panel, steps, &mut |_| {})
    }

    /// Whether the linear law's factor table holds each contact state's own factors for sample
    /// `x` within `tol` (`None`: the sample does not condense), asserting that the AVX2 build,
    /// where the CPU has it, says the same as the portable one (a test's view into `spring.rs`).
    #[cfg(test)]
    pub(crate) fn factor_tables_match(
        &self,
        x: &SampleInputs,
        k_contact: f64,
        tol: f64,
    ) -> Option<bool> {
        let portable = spring::portable::factor_table_matches(&self.k, x, k_contact, tol);
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: `avx2` is set only where the CPU supports AVX2.
            let wide = unsafe { spring::avx2::factor_table_matches(&self.k, x, k_contact, tol) };
            assert_eq!(wide, portable, "{x:?}");
        }
        portable
    }
}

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

/// Whether the kernel takes sample `x`: every input finite and the actuators rigged together
/// (else the plain path decides).
#[inline(always)]
fn takes(x: &SampleInputs) -> bool {
    finite_inputs(x) && !x.rigged() && (x.aero_scale + x.friction.unwrap_or(0.0)).is_finite()
}

/// Whether every sampled input of the four rollers is finite.
#[inline(always)]
fn finite_inputs(x: &SampleInputs) -> bool {
    // A NaN or infinite input makes the sum non-finite; a sum that overflows with finite
    // inputs (far outside any physical sample) only sends the sample to the plain path.
    let mut acc = [x.stiffness_scale, 0.0, 0.0, 0.0];
    for v in [&x.misalign_rad, &x.offset_m, &x.clearance_m] {
        for i in 0..N_ROLLERS {
            acc[i] += v[i];
        }
    }
    ((acc[0] + acc[1]) + (acc[2] + acc[3])).is_finite()
}
