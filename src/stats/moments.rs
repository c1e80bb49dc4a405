//! Streaming central moments (count, mean, M2, M3, M4, min, max) and the pooled within-subgroup
//! standard deviation.
//!
//! Every Monte Carlo batch pushes its samples into its own [`Moments`]; batch partials are then
//! merged in batch order with Pébay's pairwise formulas, so memory is constant and the result does
//! not depend on the number of threads. [`PooledWithin`] pools the batch variances into the
//! within-subgroup sigma used by Cp/Cpk.
//!
//! References:
//! - P. Pébay, "Formulas for robust, one-pass parallel computation of covariances and
//!   arbitrary-order statistical moments", Sandia report SAND2008-6212 (2008), eq. 2.1-2.3 (merge)
//!   and the single-sample update derived from them (also in T. Terriberry, "Computing higher-order
//!   moments online", 2008).
//! - D. N. Joanes, C. A. Gill, "Comparing measures of sample skewness and kurtosis", The
//!   Statistician 47 (1998) 183-189: definitions of g1 and g2.

use serde::{Deserialize, Serialize};

use super::exact;

/// Streaming count, mean, central moment sums M2..M4, min and max of finite samples.
///
/// Non-finite samples are counted in [`Moments::non_finite`] and otherwise ignored. Getters for
/// undefined quantities return documented neutral values rather than NaN: mean 0 when empty,
/// variance 0 for n < 2, skewness and excess kurtosis 0 when the variance is zero or n < 2;
/// [`Moments::min`] / [`Moments::max`] return `None` when empty.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Moments {
    /// Number of finite samples.
    n: u64,
    /// Number of non-finite samples seen (and ignored).
    non_finite: u64,
    /// Shift subtracted from every sample: the first sample pushed. Working on x - shift keeps
    /// the deviations' relative precision when the values sit far from zero (0.1234 m ± 10 µm).
    #[serde(with = "exact")]
    shift: f64,
    /// Running mean of x - shift.
    #[serde(with = "exact")]
    mean: f64,
    /// Sum of squared deviations from the mean.
    #[serde(with = "exact")]
    m2: f64,
    /// Sum of cubed deviations from the mean.
    #[serde(with = "exact")]
    m3: f64,
    /// Sum of fourth powers of deviations from the mean.
    #[serde(with = "exact")]
    m4: f64,
    /// Smallest finite sample; `f64::MAX` when empty.
    #[serde(with = "exact")]
    min: f64,
    /// Largest finite sample; `f64::MIN` when empty.
    #[serde(with = "exact")]
    max: f64,
}

impl Default for Moments {
    fn default() -> Self {
        Self::new()
    }
}

impl Moments {
    /// An empty accumulator.
    pub fn new() -> Self {
        Self {
            n: 0,
            non_finite: 0,
            shift: 0.0,
            mean: 0.0,
            m2: 0.0,
            m3: 0.0,
            m4: 0.0,
            min: f64::MAX,
            max: f64::MIN,
        }
    }

    /// Adds one sample (one division, no allocation); a non-finite `x` is only counted.
    #[inline]
    pub fn push(&mut self, x: f64) {
        if !x.is_finite() {
            self.non_finite += 1;
            return;
        }
        if self.n == 0 {
            self.shift = x;
        }
        let n1 = self.n as f64;
        self.n += 1;
        let n = self.n as f64;
        let delta = (x - self.shift) - self.mean;
        let delta_n = delta / n;
        let delta_n2 = delta_n * delta_n;
        let term1 = delta * delta_n * n1;
        self.mean += delta_n;
        self.m4 += term1 * delta_n2 * (n * n - 3.0 * n + 3.0) + 6.0 * delta_n2 * self.m2
            - 4.0 * delta_n * self.m3;
        self.m3 += term1 * delta_n * (n - 2.0) - 3.0 * delta_n * self.m2;
        self.m2 += term1;
        // Strict comparisons keep the first of equal values (±0), so merging in batch order
        // reproduces a single run's bits.
        if x < self.min {
            self.min = x;
        }
        if x > self.max {
            self.max = x;
        }
    }

    /// The moments of a block of samples in two passes (the Monte Carlo runner's batch path):
    /// the mean of `x - shift` first, then the central sums about it, each pass in four
    /// interleaved accumulators (fixed order, so the bits depend only on `xs`), with the
    /// first-pass mean corrected by the second pass's residual sum. No division per sample.
    /// Non-finite samples are counted and skipped; min/max keep the first of equal values.
    pub fn from_slice(xs: &[f64]) -> Moments {
        Self::from_slice_with_limits(xs, f64::NEG_INFINITY, f64::INFINITY).0
    }

    /// [`Moments::from_slice`] plus, in the same first pass, the number of finite samples below
    /// `lsl` and above `usl` (in the samples' unit; -inf / +inf for a missing limit; NaN
    /// comparisons are false, so a NaN limit counts nothing). Returns (moments, below, above).
    ///
    /// The passes run lane by lane (lane = index mod 4) without branches, so they vectorise;
    /// the rare cases a branch-free lane cannot decide exactly (a non-finite sample among the
    /// extremes or the limit counts, a zero extreme whose sign depends on which zero came first)
    /// are redone by a plain scalar loop. The bits equal those of the one-lane definition.
    pub fn from_slice_with_limits(xs: &[f64], lsl: f64, usl: f64) -> (Moments, u64, u64) {
        let mut m = Moments::new();
        let Some(first) = xs.iter().position(|x| x.is_finite()) else {
            m.non_finite = xs.len() as u64;
            return (m, 0, 0);
        };
        let shift = xs[first];
        let p1 = if lsl == f64::NEG_INFINITY && usl == f64::INFINITY {
            FirstPass::run_fast::<false>(xs, shift, lsl, usl)
        } else {
            FirstPass::run_fast::<true>(xs, shift, lsl, usl)
        };
        // Lane counts are exact integers in f64 (each below 2^53).
        let n = p1.n.iter().map(|&c| c as u64).sum::<u64>();
        let all_finite = n == xs.len() as u64;
        let (mut lo, mut hi) = (p1.lo[0], p1.hi[0]);
        for l in 1..4 {
            lo = if p1.lo[l] < lo { p1.lo[l] } else { lo };
            hi = if p1.hi[l] > hi { p1.hi[l] } else { hi };
        }
        let count = |c: [f64; 4]| c.iter().map(|&c| c as u64).sum::<u64>();
        let (mut below, mut above) = (count(p1.below), count(p1.above));
        // The lanes compare non-finite samples too (an infinity can become an extreme or be
        // counted beyond a limit), and their extremes keep the first of equal values per lane,
        // not over the block (only ±0 are equal with different bits). Either case: redo exactly.
        if !all_finite || lo == 0.0 || hi == 0.0 {
            (lo, hi, below, above) = (f64::MAX, f64::MIN, 0, 0);
            for &x in xs.iter().filter(|x| x.is_finite()) {
                if x < lo {
                    lo = x;
                }
                if x > hi {
                    hi = x;
                }
                below += u64::from(x < lsl);
                above += u64::from(x > usl);
            }
        }
        let nf = n as f64;
        let sum = p1.sum;
        let mean0 = ((sum[0] + sum[1]) + (sum[2] + sum[3])) / nf;
        let s = if all_finite {
            second_pass_fast::<false>(xs, shift, mean0)
        } else {
            second_pass_fast::<true>(xs, shift, mean0)
        };
        let tot = |k: usize| (s[k][0] + s[k][1]) + (s[k][2] + s[k][3]);
        let (s1, s2, s3, s4) = (tot(0), tot(1), tot(2), tot(3));
        // Central sums about the corrected mean mean0 + c (c is rounding-sized).
        let c = s1 / nf;
        let m2 = s2 - s1 * c;
        let m3 = s3 - 3.0 * c * s2 + c * c * (3.0 * s1 - nf * c);
        let m4 = s4 - 4.0 * c * s3 + c * c * (6.0 * s2 - 4.0 * c * s1 + nf * c * c);
        m.n = n;
        m.non_finite = xs.len() as u64 - n;
        m.shift = shift;
        m.mean = mean0 + c;
        m.m2 = m2.max(0.0);
        m.m3 = m3;
        m.m4 = m4.max(0.0);
        m.min = lo;
        m.max = hi;
        (m, below, above)
    }

    /// Merges `other` into `self` (Pébay 2008, eq. 2.1-2.3). Floating-point results depend on the
    /// merge order; merge batch partials in batch order for reproducible bits.
    pub fn merge(&mut self, other: &Moments) {
        self.non_finite += other.non_finite;
        if other.n == 0 {
            return;
        }
        if self.n == 0 {
            let non_finite = self.non_finite;
            *self = other.clone();
            self.non_finite = non_finite;
            return;
        }
        let na = self.n as f64;
        let nb = other.n as f64;
        let n = na + nb;
        // Difference of the two means, each kept relative to its own shift.
        let delta = (other.shift - self.shift) + (other.mean - self.mean);
        let delta2 = delta * delta;
        let delta3 = delta2 * delta;
        let delta4 = delta2 * delta2;
        let nab = na * nb;

        let m2 = self.m2 + other.m2 + delta2 * nab / n;
        let m3 = self.m3
            + other.m3
            + delta3 * nab * (na - nb) / (n * n)
            + 3.0 * delta * (na * other.m2 - nb * self.m2) / n;
        let m4 = self.m4
            + other.m4
            + delta4 * nab * (na * na - nab + nb * nb) / (n * n * n)
            + 6.0 * delta2 * (na * na * other.m2 + nb * nb * self.m2) / (n * n)
            + 4.0 * delta * (na * other.m3 - nb * self.m3) / n;

        self.mean += delta * nb / n;
        self.m2 = m2;
        self.m3 = m3;
        self.m4 = m4;
        self.n += other.n;
        if other.min < self.min {
            self.min = other.min;
        }
        if other.max > self.max {
            self.max = other.max;
        }
    }

    /// Number of finite samples.
    pub fn count(&self) -> u64 {
        self.n
    }

    /// Number of non-finite samples pushed (excluded from every statistic).
    pub fn non_finite(&self) -> u64 {
        self.non_finite
    }

    /// Arithmetic mean (0 when empty), in the samples' unit.
    pub fn mean(&self) -> f64 {
        self.shift + self.mean
    }

    /// Sum of squared deviations from the mean, M2 = Σ(x - mean)², in the samples' unit squared.
    pub fn m2(&self) -> f64 {
        self.m2
    }

    /// Unbiased sample variance M2 / (n - 1); 0 for n < 2.
    pub fn variance(&self) -> f64 {
        if self.n < 2 {
            0.0
        } else {
            (self.m2 / (self.n - 1) as f64).max(0.0)
        }
    }

    /// Sample standard deviation sqrt(variance) (n - 1 denominator); 0 for n < 2.
    pub fn std_dev(&self) -> f64 {
        self.variance().sqrt()
    }

    /// Sample skewness g1 = m3 / m2^1.5 with m_k = M_k / n (Joanes & Gill 1998); 0 when n < 2 or
    /// the variance is zero.
    pub fn skewness(&self) -> f64 {
        if self.n < 2 || self.m2 <= 0.0 {
            return 0.0;
        }
        let n = self.n as f64;
        n.sqrt() * self.m3 / self.m2.powf(1.5)
    }

    /// Sample excess kurtosis g2 = m4 / m2² - 3 with m_k = M_k / n (Joanes & Gill 1998); 0 when
    /// n < 2 or the variance is zero.
    pub fn excess_kurtosis(&self) -> f64 {
        if self.n < 2 || self.m2 <= 0.0 {
            return 0.0;
        }
        let n = self.n as f64;
        n * self.m4 / (self.m2 * self.m2) - 3.0
    }

    /// Smallest finite sample, `None` when empty.
    pub fn min(&self) -> Option<f64> {
        (self.n > 0).then_some(self.min)
    }

    /// Largest finite sample, `None` when empty.
    pub fn max(&self) -> Option<f64> {
        (self.n > 0).then_some(self.max)
    }
}

/// Per-lane accumulators of the first pass of [`Moments::from_slice_with_limits`]; lane l
/// takes the samples with index = l (mod 4). Counts are kept as f64 (exact below 2^53) so that
/// every lane operation is a floating-point one, which vectorises.
struct FirstPass {
    /// Σ (x - shift) over finite x. Starts at +0 and adds +0 for a non-finite x: a sum that
    /// starts at +0 never becomes -0, so adding +0 leaves its bits unchanged.
    sum: [f64; 4],
    /// Finite samples.
    n: [f64; 4],
    /// Smallest / largest sample (non-finite included; see the caller's exact redo).
    lo: [f64; 4],
    hi: [f64; 4],
    /// Samples below the LSL / above the USL (non-finite included).
    below: [f64; 4],
    above: [f64; 4],
}

impl FirstPass {
    /// [`FirstPass::run`] in AVX2 (the four lanes in one register) where the CPU has it,
    /// else the portable loop; the same bits either way (lane-wise IEEE operations).
    fn run_fast<const LIMITS: bool>(xs: &[f64], shift: f64, lsl: f64, usl: f64) -> FirstPass {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            return unsafe { avx2::first_pass::<LIMITS>(xs, shift, lsl, usl) };
        }
        FirstPass::run::<LIMITS>(xs, shift, lsl, usl)
    }

    /// Runs the first pass over `xs`; `LIMITS` false skips the limit counts (both infinite).
    fn run<const LIMITS: bool>(xs: &[f64], shift: f64, lsl: f64, usl: f64) -> FirstPass {
        let mut sum = [0.0f64; 4];
        let mut n = [0.0f64; 4];
        let mut lo = [f64::MAX; 4];
        let mut hi = [f64::MIN; 4];
        let mut below = [0.0f64; 4];
        let mut above = [0.0f64; 4];
        let chunks = xs.chunks_exact(4);
        let tail = chunks.remainder();
        for c in chunks {
            for l in 0..4 {
                let x = c[l];
                let finite = x.abs() < f64::INFINITY;
                sum[l] += if finite { x - shift } else { 0.0 };
                n[l] += if finite { 1.0 } else { 0.0 };
                lo[l] = if x < lo[l] { x } else { lo[l] };
                hi[l] = if x > hi[l] { x } else { hi[l] };
                if LIMITS {
                    below[l] += if x < lsl { 1.0 } else { 0.0 };
                    above[l] += if x > usl { 1.0 } else { 0.0 };
                }
            }
        }
        let mut p = FirstPass {
            sum,
            n,
            lo,
            hi,
            below,
            above,
        };
        p.add_tail(tail, shift, lsl, usl);
        p
    }

    /// Adds the last `xs.len() < 4` samples, sample i to lane i (the limits are counted
    /// whatever `LIMITS`: with both infinite they count nothing).
    fn add_tail(&mut self, xs: &[f64], shift: f64, lsl: f64, usl: f64) {
        for (l, &x) in xs.iter().enumerate() {
            let finite = x.abs() < f64::INFINITY;
            self.sum[l] += if finite { x - shift } else { 0.0 };
            self.n[l] += if finite { 1.0 } else { 0.0 };
            self.lo[l] = if x < self.lo[l] { x } else { self.lo[l] };
            self.hi[l] = if x > self.hi[l] { x } else { self.hi[l] };
            self.below[l] += if x < lsl { 1.0 } else { 0.0 };
            self.above[l] += if x > usl { 1.0 } else { 0.0 };
        }
    }
}

/// Second pass of [`Moments::from_slice_with_limits`]: per lane, Σd, Σd², Σd³, Σd⁴ with
/// d = (x - shift) - mean0 over finite x, indexed [power - 1][lane]. `MASK` false when every
/// sample is finite; with it, a non-finite sample adds d = +0 (bit-neutral, as in [`FirstPass`]).
fn second_pass<const MASK: bool>(xs: &[f64], shift: f64, mean0: f64) -> [[f64; 4]; 4] {
    let mut s1 = [0.0f64; 4];
    let mut s2 = [0.0f64; 4];
    let mut s3 = [0.0f64; 4];
    let mut s4 = [0.0f64; 4];
    let chunks = xs.chunks_exact(4);
    let tail = chunks.remainder();
    for c in chunks {
        for l in 0..4 {
            let x = c[l];
            let d = (x - shift) - mean0;
            let d = if !MASK || x.abs() < f64::INFINITY {
                d
            } else {
                0.0
            };
            let d2 = d * d;
            s1[l] += d;
            s2[l] += d2;
            s3[l] += d2 * d;
            s4[l] += d2 * d2;
        }
    }
    let mut s = [s1, s2, s3, s4];
    second_pass_tail(&mut s, tail, shift, mean0);
    s
}

/// Adds the last `xs.len() < 4` samples of the second pass, sample i to lane i.
fn second_pass_tail(s: &mut [[f64; 4]; 4], xs: &[f64], shift: f64, mean0: f64) {
    for (l, &x) in xs.iter().enumerate() {
        let d = (x - shift) - mean0;
        let d = if x.abs() < f64::INFINITY { d } else { 0.0 };
        let d2 = d * d;
        s[0][l] += d;
        s[1][l] += d2;
        s[2][l] += d2 * d;
        s[3][l] += d2 * d2;
    }
}

/// [`second_pass`] in AVX2 where the CPU has it, else the portable loop (same bits).
fn second_pass_fast<const MASK: bool>(xs: &[f64], shift: f64, mean0: f64) -> [[f64; 4]; 4] {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        return unsafe { avx2::second_pass::<MASK>(xs, shift, mean0) };
    }
    second_pass::<MASK>(xs, shift, mean0)
}

/// The two passes with AVX2: lanes 0-3 of the portable loops in one register, the same
/// operation per lane (`vminpd`/`vmaxpd` are exactly `if x < lo { x } else { lo }` and its
/// mirror, and a mask AND gives the +0 of the portable selects), so the bits are the portable
/// loops' bits (`avx2_passes_give_the_portable_bits`).
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use std::arch::x86_64::{
        __m256d, _CMP_GT_OQ, _CMP_LT_OQ, _mm256_add_pd, _mm256_and_pd, _mm256_cmp_pd,
        _mm256_loadu_pd, _mm256_max_pd, _mm256_min_pd, _mm256_mul_pd, _mm256_set1_pd,
        _mm256_storeu_pd, _mm256_sub_pd,
    };

    use super::FirstPass;

    /// The four lanes of `v` in order.
    #[target_feature(enable = "avx2")]
    fn four(v: __m256d) -> [f64; 4] {
        let mut out = [0.0; 4];
        // SAFETY: a 32-byte store into [f64; 4].
        unsafe { _mm256_storeu_pd(out.as_mut_ptr(), v) };
        out
    }

    /// Four samples as one register.
    #[target_feature(enable = "avx2")]
    fn load(c: &[f64]) -> __m256d {
        assert!(c.len() >= 4);
        // SAFETY: a 32-byte load of the four samples just checked to be there.
        unsafe { _mm256_loadu_pd(c.as_ptr()) }
    }

    /// All-ones where the lane is finite (|x| < inf; NaN compares false).
    #[target_feature(enable = "avx2")]
    fn finite(x: __m256d) -> __m256d {
        let abs = _mm256_and_pd(x, _mm256_set1_pd(f64::from_bits(!(1u64 << 63))));
        _mm256_cmp_pd::<_CMP_LT_OQ>(abs, _mm256_set1_pd(f64::INFINITY))
    }

    #[target_feature(enable = "avx2")]
    pub(super) fn first_pass<const LIMITS: bool>(
        xs: &[f64],
        shift: f64,
        lsl: f64,
        usl: f64,
    ) -> FirstPass {
        let (vshift, vlsl, vusl, one) = (
            _mm256_set1_pd(shift),
            _mm256_set1_pd(lsl),
            _mm256_set1_pd(usl),
            _mm256_set1_pd(1.0),
        );
        let zero = _mm256_set1_pd(0.0);
        let (mut sum, mut n, mut below, mut above) = (zero, zero, zero, zero);
        let mut lo = _mm256_set1_pd(f64::MAX);
        let mut hi = _mm256_set1_pd(f64::MIN);
        let chunks = xs.chunks_exact(4);
        let tail = chunks.remainder();
        for c in chunks {
            let x = load(c);
            let m = finite(x);
            sum = _mm256_add_pd(sum, _mm256_and_pd(m, _mm256_sub_pd(x, vshift)));
            n = _mm256_add_pd(n, _mm256_and_pd(m, one));
            lo = _mm256_min_pd(x, lo);
            hi = _mm256_max_pd(x, hi);
            if LIMITS {
                let lt = _mm256_cmp_pd::<_CMP_LT_OQ>(x, vlsl);
                let gt = _mm256_cmp_pd::<_CMP_GT_OQ>(x, vusl);
                below = _mm256_add_pd(below, _mm256_and_pd(lt, one));
                above = _mm256_add_pd(above, _mm256_and_pd(gt, one));
            }
        }
        let mut p = FirstPass {
            sum: four(sum),
            n: four(n),
            lo: four(lo),
            hi: four(hi),
            below: four(below),
            above: four(above),
        };
        p.add_tail(tail, shift, lsl, usl);
        p
    }

    #[target_feature(enable = "avx2")]
    pub(super) fn second_pass<const MASK: bool>(
        xs: &[f64],
        shift: f64,
        mean0: f64,
    ) -> [[f64; 4]; 4] {
        let (vshift, vmean) = (_mm256_set1_pd(shift), _mm256_set1_pd(mean0));
        let mut s = [_mm256_set1_pd(0.0); 4];
        let chunks = xs.chunks_exact(4);
        let tail = chunks.remainder();
        for c in chunks {
            let x = load(c);
            let d = _mm256_sub_pd(_mm256_sub_pd(x, vshift), vmean);
            let d = if MASK { _mm256_and_pd(d, finite(x)) } else { d };
            let d2 = _mm256_mul_pd(d, d);
            s[0] = _mm256_add_pd(s[0], d);
            s[1] = _mm256_add_pd(s[1], d2);
            s[2] = _mm256_add_pd(s[2], _mm256_mul_pd(d2, d));
            s[3] = _mm256_add_pd(s[3], _mm256_mul_pd(d2, d2));
        }
        let mut out = s.map(|v| four(v));
        super::second_pass_tail(&mut out, tail, shift, mean0);
        out
    }
}

/// Pools subgroup variances into the within-subgroup standard deviation
/// sigma_within = sqrt(Σ(n_b - 1) s_b² / Σ(n_b - 1)) = sqrt(Σ M2_b / Σ(n_b - 1)).
///
/// In the Monte Carlo engine each batch is one subgroup: push each batch's [`Moments`] once.
/// Merging two accumulators adds their sums, so shards pool exactly like batches.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PooledWithin {
    /// Σ M2_b over subgroups, in the samples' unit squared.
    #[serde(with = "exact")]
    sum_m2: f64,
    /// Σ (n_b - 1) over non-empty subgroups: the degrees of freedom of sigma_within.
    dof: u64,
    /// Number of non-empty subgroups pooled.
    subgroups: u64,
}

impl PooledWithin {
    /// An empty accumulator.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one subgroup; an empty subgroup is ignored.
    pub fn push_subgroup(&mut self, subgroup: &Moments) {
        if subgroup.count() == 0 {
            return;
        }
        self.sum_m2 += subgroup.m2();
        self.dof += subgroup.count() - 1;
        self.subgroups += 1;
    }

    /// Adds the subgroups pooled in `other`.
    pub fn merge(&mut self, other: &PooledWithin) {
        self.sum_m2 += other.sum_m2;
        self.dof += other.dof;
        self.subgroups += other.subgroups;
    }

    /// Degrees of freedom Σ(n_b - 1).
    pub fn dof(&self) -> u64 {
        self.dof
    }

    /// Number of non-empty subgroups pooled.
    pub fn subgroups(&self) -> u64 {
        self.subgroups
    }

    /// Pooled within-subgroup standard deviation, `None` with zero degrees of freedom.
    pub fn sigma(&self) -> Option<f64> {
        (self.dof > 0).then(|| (self.sum_m2 / self.dof as f64).max(0.0).sqrt())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::ChaCha8Rng;
    use rand::{RngExt, SeedableRng};
    use rand_distr::{Exp1, StandardNormal};

    /// Two-pass central moments: an independent reference for the streaming update.
    fn two_pass(xs: &[f64]) -> (f64, f64, f64, f64) {
        let n = xs.len() as f64;
        let mean = xs.iter().sum::<f64>() / n;
        let m = |k: i32| xs.iter().map(|x| (x - mean).powi(k)).sum::<f64>() / n;
        let (m2, m3, m4) = (m(2), m(3), m(4));
        (
            mean,
            m2 * n / (n - 1.0),
            m3 / m2.powf(1.5),
            m4 / (m2 * m2) - 3.0,
        )
    }

    /// The AVX2 passes against the portable loops, bit for bit: every length up to 37, normal
    /// data with NaN, infinities, signed zeros and samples beyond either limit mixed in.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_passes_give_the_portable_bits() {
        if !std::is_x86_feature_detected!("avx2") {
            return;
        }
        let bits =
            |p: &FirstPass| [p.sum, p.n, p.lo, p.hi, p.below, p.above].map(|l| l.map(f64::to_bits));
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let specials = [
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            0.0,
            -0.0,
            9.0,
            -9.0,
        ];
        for trial in 0..400 {
            let len = trial % 38;
            let mut xs: Vec<f64> = (0..len)
                .map(|_| rng.sample::<f64, _>(StandardNormal))
                .collect();
            for _ in 0..(trial % 5).min(len) {
                let i = rng.random_range(0..len);
                xs[i] = specials[rng.random_range(0..specials.len())];
            }
            let (shift, lsl, usl) = (0.25, -2.0, 2.5);
            // SAFETY: the CPU has AVX2 (checked above).
            let (fast, fast_open) = unsafe {
                (
                    avx2::first_pass::<true>(&xs, shift, lsl, usl),
                    avx2::first_pass::<false>(&xs, shift, f64::NEG_INFINITY, f64::INFINITY),
                )
            };
            let plain = FirstPass::run::<true>(&xs, shift, lsl, usl);
            let open = FirstPass::run::<false>(&xs, shift, f64::NEG_INFINITY, f64::INFINITY);
            assert_eq!(bits(&fast), bits(&plain), "trial {trial}: first pass");
            assert_eq!(
                bits(&fast_open),
                bits(&open),
                "trial {trial}: first pass, no limits"
            );
            // MASK false is for blocks of finite samples only.
            let finite = xs.iter().all(|x| x.is_finite());
            for mean0 in [0.0, -0.3] {
                let b = |s: &[[f64; 4]; 4]| s.map(|l| l.map(f64::to_bits));
                // SAFETY: as above.
                let got = unsafe { avx2::second_pass::<true>(&xs, shift, mean0) };
                let want = second_pass::<true>(&xs, shift, mean0);
                assert_eq!(b(&got), b(&want), "trial {trial}: second pass");
                if finite {
                    // SAFETY: as above.
                    let got = unsafe { avx2::second_pass::<false>(&xs, shift, mean0) };
                    let want = second_pass::<false>(&xs, shift, mean0);
                    assert_eq!(b(&got), b(&want), "trial {trial}: second pass, finite");
                }
            }
        }
    }

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs().max(1e-300)
    }

    /// Plug-in standard errors of g1 and g2 from their influence functions (delta method):
    /// IF_g1 = [(d³ - μ3 - 3μ2 d)]/μ2^1.5 - 1.5 μ3 (d² - μ2)/μ2^2.5,
    /// IF_b2 = [d⁴ - μ4 - 4μ3 d]/μ2² - 2μ4 (d² - μ2)/μ2³, with d = x - mean.
    fn shape_standard_errors(xs: &[f64]) -> (f64, f64) {
        let n = xs.len() as f64;
        let mean = xs.iter().sum::<f64>() / n;
        let m = |k: i32| xs.iter().map(|x| (x - mean).powi(k)).sum::<f64>() / n;
        let (m2, m3, m4) = (m(2), m(3), m(4));
        let (mut v1, mut v2) = (0.0, 0.0);
        for x in xs {
            let d = x - mean;
            let if1 = (d.powi(3) - m3 - 3.0 * m2 * d) / m2.powf(1.5)
                - 1.5 * m3 * (d * d - m2) / m2.powf(2.5);
            let if2 =
                (d.powi(4) - m4 - 4.0 * m3 * d) / (m2 * m2) - 2.0 * m4 * (d * d - m2) / m2.powi(3);
            v1 += if1 * if1;
            v2 += if2 * if2;
        }
        ((v1 / n / n).sqrt(), (v2 / n / n).sqrt())
    }

    // The two-pass block path against the streaming update and the textbook two-pass
    // definitions, on a skewed sample far from zero with non-finite values mixed in.
    #[test]
    fn block_two_pass_matches_streaming() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut xs: Vec<f64> = (0..1001)
            .map(|_| 0.1234 + 1e-5 * rng.sample::<f64, _>(Exp1))
            .collect();
        xs[7] = f64::NAN;
        xs[500] = f64::INFINITY;
        let block = Moments::from_slice(&xs);
        let mut stream = Moments::new();
        xs.iter().for_each(|&x| stream.push(x));
        assert_eq!(block.count(), 999);
        assert_eq!(block.non_finite(), 2);
        assert_eq!(block.min(), stream.min());
        assert_eq!(block.max(), stream.max());
        let finite: Vec<f64> = xs.iter().copied().filter(|x| x.is_finite()).collect();
        let (mean, var, g1, g2) = two_pass(&finite);
        assert!(rel(block.mean(), mean) < 1e-15);
        assert!(rel(block.variance(), var) < 1e-12);
        assert!(rel(block.variance(), stream.variance()) < 1e-12);
        // Exponential: skewness 2, excess kurtosis 6 in the population; here the sample's own.
        assert!(rel(block.skewness(), g1) < 1e-10);
        assert!(rel(block.excess_kurtosis(), g2) < 1e-10);
        // Merging blocks equals the block of the whole (up to rounding).
        let mut merged = Moments::from_slice(&xs[..300]);
        merged.merge(&Moments::from_slice(&xs[300..]));
        assert_eq!(merged.count(), 999);
        assert!(rel(merged.variance(), var) < 1e-12);
        assert!(rel(merged.skewness(), g1) < 1e-10);
        // Empty and all-non-finite blocks.
        assert_eq!(Moments::from_slice(&[]).count(), 0);
        let nan = Moments::from_slice(&[f64::NAN, f64::NAN]);
        assert_eq!((nan.count(), nan.non_finite()), (0, 2));
    }

    /// The one-lane definition the block path replaced (kept verbatim as the oracle of its
    /// bits): a branch per sample, lane i & 3, extremes and limit counts over finite samples.
    fn one_lane(xs: &[f64], lsl: f64, usl: f64) -> (Moments, u64, u64) {
        let mut m = Moments::new();
        let Some(first) = xs.iter().position(|x| x.is_finite()) else {
            m.non_finite = xs.len() as u64;
            return (m, 0, 0);
        };
        let shift = xs[first];
        let (mut n, mut below, mut above) = (0u64, 0u64, 0u64);
        let mut sum = [0.0f64; 4];
        let (mut lo, mut hi) = (f64::MAX, f64::MIN);
        for (i, &x) in xs.iter().enumerate() {
            if x.is_finite() {
                n += 1;
                sum[i & 3] += x - shift;
                if x < lo {
                    lo = x;
                }
                if x > hi {
                    hi = x;
                }
                below += u64::from(x < lsl);
                above += u64::from(x > usl);
            }
        }
        let nf = n as f64;
        let mean0 = ((sum[0] + sum[1]) + (sum[2] + sum[3])) / nf;
        let mut s = [[0.0f64; 4]; 4];
        for (i, &x) in xs.iter().enumerate() {
            if x.is_finite() {
                let d = (x - shift) - mean0;
                let d2 = d * d;
                let l = &mut s[i & 3];
                l[0] += d;
                l[1] += d2;
                l[2] += d2 * d;
                l[3] += d2 * d2;
            }
        }
        let tot = |k: usize| (s[0][k] + s[1][k]) + (s[2][k] + s[3][k]);
        let (s1, s2, s3, s4) = (tot(0), tot(1), tot(2), tot(3));
        let c = s1 / nf;
        m.n = n;
        m.non_finite = xs.len() as u64 - n;
        m.shift = shift;
        m.mean = mean0 + c;
        m.m2 = (s2 - s1 * c).max(0.0);
        m.m3 = s3 - 3.0 * c * s2 + c * c * (3.0 * s1 - nf * c);
        m.m4 = (s4 - 4.0 * c * s3 + c * c * (6.0 * s2 - 4.0 * c * s1 + nf * c * c)).max(0.0);
        m.min = lo;
        m.max = hi;
        (m, below, above)
    }

    /// Every field's bits, so that +0 and -0 (equal under ==) are told apart.
    fn bits(m: &Moments) -> [u64; 9] {
        [
            m.n,
            m.non_finite,
            m.shift.to_bits(),
            m.mean.to_bits(),
            m.m2.to_bits(),
            m.m3.to_bits(),
            m.m4.to_bits(),
            m.min.to_bits(),
            m.max.to_bits(),
        ]
    }

    // The vectorisable lanes give the bits of the one-lane definition, including the cases
    // they redo exactly: non-finite samples (NaN, ±inf) anywhere, zero extremes of either sign
    // in either order, lengths that are not multiples of 4, and limits hit by infinities.
    #[test]
    fn block_lanes_match_the_one_lane_bits() {
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        let specials = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 0.0, -0.0];
        let limits = [
            (f64::NEG_INFINITY, f64::INFINITY),
            (-0.5, 0.5),
            (0.0, f64::INFINITY),
            (f64::NEG_INFINITY, 0.0),
        ];
        for trial in 0..400 {
            let len = [0, 1, 3, 4, 5, 7, 8, 63, 256, 257][trial % 10];
            let mut xs: Vec<f64> = (0..len)
                .map(|_| 0.1234 + 1e-5 * rng.sample::<f64, _>(StandardNormal))
                .collect();
            // Near zero: values straddle 0 (so zero extremes occur after replacement).
            if trial % 3 == 0 {
                xs.iter_mut().for_each(|x| *x -= 0.1234);
            }
            let replacements = trial % 7;
            for _ in 0..replacements.min(len) {
                let i = rng.random_range(0..len);
                xs[i] = specials[rng.random_range(0..specials.len())];
            }
            if trial % 11 == 0 {
                // Only zeros of random sign (and the non-finite values): every extreme is a tie.
                for x in xs.iter_mut().filter(|x| x.is_finite()) {
                    *x = if x.to_bits() & 1 == 0 { 0.0 } else { -0.0 };
                }
            }
            for (lsl, usl) in limits {
                let (want, wb, wa) = one_lane(&xs, lsl, usl);
                let (got, gb, ga) = Moments::from_slice_with_limits(&xs, lsl, usl);
                assert_eq!(bits(&got), bits(&want), "trial {trial} {xs:?}");
                assert_eq!((gb, ga), (wb, wa), "trial {trial} limits {lsl} {usl}");
            }
            assert_eq!(
                bits(&Moments::from_slice(&xs)),
                bits(&one_lane(&xs, 0.0, 0.0).0)
            );
        }
        // Hand-checked: of 1, -inf, 2, 3, NaN, -0.0 with
        // LSL 1.5 and USL 2.5, the finite values below 1.5 are 1 and -0.0, above 2.5 only 3;
        // min is -0.0 (the only zero), max 3, mean (1 + 2 + 3 + 0) / 4 = 1.5.
        let xs = [1.0, f64::NEG_INFINITY, 2.0, 3.0, f64::NAN, -0.0];
        let (m, b, a) = Moments::from_slice_with_limits(&xs, 1.5, 2.5);
        assert_eq!((b, a, m.count(), m.non_finite()), (2, 1, 4, 2));
        assert_eq!(
            (m.min().map(f64::to_bits), m.max()),
            (Some((-0.0f64).to_bits()), Some(3.0))
        );
        assert!(rel(m.mean(), 1.5) < 1e-15);
    }

    #[test]
    fn small_known_sample() {
        // Textbook data set 2,4,4,4,5,5,7,9: mean 5, population variance 4, so the n-1 variance is
        // 32/7. Skewness and kurtosis against the two-pass definitions.
        let xs = [2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0];
        let mut m = Moments::new();
        xs.iter().for_each(|&x| m.push(x));
        let (_, _, g1, g2) = two_pass(&xs);
        assert_eq!(m.count(), 8);
        assert_eq!(m.mean(), 5.0);
        assert!(rel(m.variance(), 32.0 / 7.0) < 1e-15);
        // m3 = 42/8 and m2 = 4: g1 = 5.25 / 8 = 0.65625 (hand computation).
        assert!(rel(m.skewness(), 0.65625) < 1e-14);
        assert!(rel(m.skewness(), g1) < 1e-14);
        // M4 = 81+1+1+1+0+0+16+256 = 356, m4 = 44.5: g2 = 44.5 / 16 - 3 = -0.21875.
        assert!(rel(m.excess_kurtosis(), -0.21875) < 1e-14);
        assert!(rel(m.excess_kurtosis(), g2) < 1e-14);
        assert_eq!(m.min(), Some(2.0));
        assert_eq!(m.max(), Some(9.0));
    }

    #[test]
    fn degenerate_cases_are_nan_free() {
        let empty = Moments::new();
        assert_eq!(
            (
                empty.count(),
                empty.mean(),
                empty.variance(),
                empty.skewness()
            ),
            (0, 0.0, 0.0, 0.0)
        );
        assert_eq!(
            (empty.excess_kurtosis(), empty.min(), empty.max()),
            (0.0, None, None)
        );

        let mut one = Moments::new();
        one.push(0.1234);
        assert_eq!(
            (one.mean(), one.variance(), one.std_dev()),
            (0.1234, 0.0, 0.0)
        );
        assert_eq!((one.skewness(), one.excess_kurtosis()), (0.0, 0.0));
        assert_eq!((one.min(), one.max()), (Some(0.1234), Some(0.1234)));

        let mut constant = Moments::new();
        (0..10).for_each(|_| constant.push(3.5));
        assert_eq!((constant.variance(), constant.skewness()), (0.0, 0.0));
        assert_eq!(constant.excess_kurtosis(), 0.0);

        let mut with_nan = Moments::new();
        [1.0, f64::NAN, 3.0, f64::INFINITY]
            .iter()
            .for_each(|&x| with_nan.push(x));
        assert_eq!((with_nan.count(), with_nan.non_finite()), (2, 2));
        assert_eq!((with_nan.mean(), with_nan.variance()), (2.0, 2.0));

        // Merging empties changes nothing but the non-finite count.
        let mut a = one.clone();
        a.merge(&Moments::new());
        assert_eq!(a, one);
        let mut b = Moments::new();
        b.merge(&with_nan);
        assert_eq!(b, with_nan);
    }

    #[test]
    fn merged_batches_equal_the_whole() {
        // Reference far from zero with a small spread, like a track position in metres.
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let xs: Vec<f64> = (0..100_000)
            .map(|_| 0.1234 + 1e-5 * rng.sample::<f64, _>(Exp1))
            .collect();
        let mut whole = Moments::new();
        xs.iter().for_each(|&x| whole.push(x));

        for batch in [1usize, 7, 1000, 4096, 33_333] {
            let mut merged = Moments::new();
            for chunk in xs.chunks(batch) {
                let mut part = Moments::new();
                chunk.iter().for_each(|&x| part.push(x));
                merged.merge(&part);
            }
            assert_eq!(merged.count(), whole.count());
            assert!(rel(merged.mean(), whole.mean()) < 1e-12);
            assert!(
                rel(merged.variance(), whole.variance()) < 1e-12,
                "batch {batch}"
            );
            assert!(
                rel(merged.skewness(), whole.skewness()) < 1e-12,
                "batch {batch}"
            );
            assert!(rel(merged.excess_kurtosis(), whole.excess_kurtosis()) < 1e-12);
            assert_eq!((merged.min(), merged.max()), (whole.min(), whole.max()));
        }

        // And both agree with the two-pass definitions.
        let (mean, var, g1, g2) = two_pass(&xs);
        assert!(rel(whole.mean(), mean) < 1e-14);
        assert!(rel(whole.variance(), var) < 1e-10);
        assert!(rel(whole.skewness(), g1) < 1e-9);
        assert!(rel(whole.excess_kurtosis(), g2) < 1e-9);
    }

    #[test]
    fn shape_of_uniform_and_exponential() {
        // Uniform: skewness 0, excess kurtosis -6/5. Exponential: skewness 2, excess kurtosis 6
        // (e.g. Johnson, Kotz & Balakrishnan, Continuous Univariate Distributions vol. 1, ch. 19
        // and 26). Tolerance: 4 plug-in standard errors.
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let n = 200_000;
        let uni: Vec<f64> = (0..n).map(|_| 5.0 + rng.random::<f64>()).collect();
        let exp: Vec<f64> = (0..n).map(|_| rng.sample::<f64, _>(Exp1)).collect();
        for (xs, g1_true, g2_true) in [(uni, 0.0, -1.2), (exp, 2.0, 6.0)] {
            let mut m = Moments::new();
            xs.iter().for_each(|&x| m.push(x));
            let (se1, se2) = shape_standard_errors(&xs);
            assert!(
                (m.skewness() - g1_true).abs() < 4.0 * se1,
                "g1 {} vs {g1_true} (se {se1})",
                m.skewness()
            );
            assert!(
                (m.excess_kurtosis() - g2_true).abs() < 4.0 * se2,
                "g2 {} vs {g2_true} (se {se2})",
                m.excess_kurtosis()
            );
            // The MC error is small enough for the test to mean something.
            assert!(se1 < 0.03 && se2 < 0.3, "se {se1} {se2}");
        }
    }

    #[test]
    fn pooled_within_matches_definition() {
        // Three subgroups with known variances: {1,2,3} s²=1, {10,14} s²=8, {5} (no dof),
        // pooled s² = (2·1 + 1·8) / 3 = 10/3.
        let groups: [&[f64]; 3] = [&[1.0, 2.0, 3.0], &[10.0, 14.0], &[5.0]];
        let mut pooled = PooledWithin::new();
        for g in groups {
            let mut m = Moments::new();
            g.iter().for_each(|&x| m.push(x));
            pooled.push_subgroup(&m);
        }
        pooled.push_subgroup(&Moments::new());
        assert_eq!((pooled.dof(), pooled.subgroups()), (3, 3));
        assert!(rel(pooled.sigma().unwrap(), (10.0f64 / 3.0).sqrt()) < 1e-15);
        assert_eq!(PooledWithin::new().sigma(), None);

        let mut a = PooledWithin::new();
        let mut b = PooledWithin::new();
        let mut m = Moments::new();
        [1.0, 2.0, 3.0].iter().for_each(|&x| m.push(x));
        a.push_subgroup(&m);
        b.push_subgroup(&m);
        a.merge(&b);
        assert_eq!(a.dof(), 4);
        assert!(rel(a.sigma().unwrap(), 1.0) < 1e-15);
    }

    #[test]
    fn serde_round_trip_is_exact() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut m = Moments::new();
        for _ in 0..1000 {
            m.push(0.1234 + 1e-5 * rng.sample::<f64, _>(StandardNormal));
        }
        m.push(f64::NAN);
        let mut p = PooledWithin::new();
        p.push_subgroup(&m);
        for (m, p) in [(m, p), (Moments::new(), PooledWithin::new())] {
            let back: Moments = serde_json::from_str(&serde_json::to_string(&m).unwrap()).unwrap();
            assert_eq!(back, m);
            // Field-by-field bit equality, not only ==.
            assert_eq!(back.mean().to_bits(), m.mean().to_bits());
            assert_eq!(back.m2().to_bits(), m.m2().to_bits());
            assert_eq!(back.skewness().to_bits(), m.skewness().to_bits());
            assert_eq!(
                back.excess_kurtosis().to_bits(),
                m.excess_kurtosis().to_bits()
            );
            let back: PooledWithin =
                serde_json::from_str(&serde_json::to_string(&p).unwrap()).unwrap();
            assert_eq!(back, p);
        }
    }
}
