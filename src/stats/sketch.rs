//! A deterministic, exactly mergeable quantile sketch for streaming Monte Carlo samples.
//!
//! Capability indices need tail quantiles (0.135 % and 99.865 %) of millions of samples without
//! storing them, and sharded runs must merge to the same bits as a single run. The sketch is a
//! histogram of the deviation d = x - reference (the reference is the measure's nominal value, so
//! resolution is relative to the deviation, not to the absolute value) in log-linear buckets read
//! straight from the f64 bit pattern: for |d| the bucket index is `bits(|d|) >> (52 - K)`, i.e.
//! the exponent and the top K mantissa bits, so each binade [2^e, 2^(e+1)) is cut into 2^K
//! buckets of width 2^(e-K). Positive and negative deviations have their own buckets; |d| below
//! 2^-100 (about 7.9e-31) falls in a zero bucket and |d| at or above 2^100 (about 1.3e30) is
//! clamped into the top bucket. Counts are u64, so merging is integer addition: commutative,
//! associative, exact whatever the partition of the samples into batches, threads or shards.
//!
//! # Accuracy bound
//!
//! [`QuantileSketch::quantile`] uses the same rank rule as the common "type 7" sample quantile
//! (Hyndman & Fan 1996): h = p (n - 1), q = x_(⌊h⌋) + (h - ⌊h⌋)(x_(⌊h⌋+1) - x_(⌊h⌋)) over the
//! 0-based order statistics x_(j). Each order statistic is estimated inside the bucket that holds
//! it, by linear interpolation in rank, and the smallest and largest are known exactly. Any point
//! of a bucket is within 2^(e-K) of any other, and every value in it has |d| ≥ 2^e, so each
//! estimated order statistic has |x̂_(j) - x_(j)| ≤ 2^-K |d_(j)|. Hence, for every p:
//!
//! |q̂(p) - q(p)| ≤ 2^-K · max(|d_(⌊h⌋)|, |d_(⌊h⌋+1)|) + 2^-100 + (rounding of reference + d)
//!
//! which is a relative error of the deviation of at most 2^-K (0.39 % for K = 8) whenever the two
//! neighbouring order statistics lie on the same side of the reference. Deviations beyond the
//! top clamp (2^100) have no relative bound, only the final clamp to [min, max].
//!
//! # Cost
//!
//! `push` is a subtraction, a few bit operations, one bounds check and one increment; counters
//! live in one dense `Vec<u64>` per side spanning exactly the buckets touched so far (it grows
//! only when a new extreme bucket appears, about ln n times). A normal sample of 1e5 centred on
//! the reference touches about 20 binades per side: about 80 KB with K = 8. The worst case,
//! deviations from 2^-100 to 2^100 on both sides, is bounded at 2 · 200 · 2^K counters (820 KB for
//! K = 8). Serialization is sparse: runs of non-zero counters only.

use serde::{Deserialize, Serialize};

use super::{StatsError, exact};

/// Default number of mantissa bits per bucket: relative bucket width 2^-8 (0.39 %).
pub const DEFAULT_SUB_BUCKET_BITS: u32 = 8;
/// Smallest supported number of sub-bucket bits.
const MIN_SUB_BUCKET_BITS: u32 = 1;
/// Largest supported number of sub-bucket bits (memory bound 2 · 200 · 2^10 · 8 B = 3.3 MB).
const MAX_SUB_BUCKET_BITS: u32 = 10;
/// log2 of the zero-bucket floor: |d| < 2^-100 counts as zero deviation.
const FLOOR_EXP: i32 = -100;
/// Number of binades between the floor 2^-100 and the top clamp 2^100.
const BINADES: u64 = 200;
/// Bit pattern of the floor 2^-100.
const FLOOR_BITS: u64 = ((1023 + FLOOR_EXP) as u64) << 52;
/// Bit-pattern span of the bucketed range [2^-100, 2^100): |d| is bucketed directly when
/// bits(|d|) - FLOOR_BITS < SPAN_BITS (one unsigned comparison, which also sends the zero
/// bucket, the top clamp and non-finite deviations to the rare path). Since FLOOR_BITS is a
/// multiple of 2^52, (bits - FLOOR_BITS) >> (52 - K) is exactly bits >> (52 - K) minus the
/// floor's index.
const SPAN_BITS: u64 = BINADES << 52;
/// The floor 2^-100 and the top clamp 2^100 as values.
const FLOOR: f64 = f64::from_bits(FLOOR_BITS);
const TOP: f64 = f64::from_bits(FLOOR_BITS + SPAN_BITS);
/// Mask clearing the sign bit.
const ABS_MASK: u64 = !(1u64 << 63);
/// Zero counters tolerated inside one serialized run before a new run starts.
const MAX_RUN_GAP: usize = 4;

/// Dense counters for one side (positive or negative deviations) over a window of buckets that
/// covers every bucket touched so far. The window may have zero counters at its ends (a window
/// copied by [`QuantileSketch::empty_like`]); equality and serialization look
/// only at the non-zero range, so equal histories compare and serialize equal.
#[derive(Clone, Debug, Default)]
struct Side {
    /// Bucket number (0 = just above the floor) of `counts[0]`.
    lo: u32,
    /// Count per bucket from `lo` upwards.
    counts: Vec<u64>,
}

impl PartialEq for Side {
    fn eq(&self, other: &Side) -> bool {
        self.trimmed() == other.trimmed()
    }
}

impl Side {
    /// Adds one to `bucket`, growing the window to it when outside.
    #[inline]
    fn increment(&mut self, bucket: u32) {
        let i = bucket.wrapping_sub(self.lo) as usize;
        match self.counts.get_mut(i) {
            Some(c) => *c += 1,
            None => self.add_outside(bucket),
        }
    }

    #[cold]
    #[inline(never)]
    fn add_outside(&mut self, bucket: u32) {
        self.cover(bucket, bucket);
        let i = (bucket - self.lo) as usize;
        self.counts[i] += 1;
    }

    /// The non-zero range: first bucket and its counters (`(0, [])` when empty).
    fn trimmed(&self) -> (u32, &[u64]) {
        match self.counts.iter().position(|&c| c > 0) {
            None => (0, &[]),
            Some(first) => {
                // `first` is non-zero, so a last non-zero counter exists.
                let last = self.counts.iter().rposition(|&c| c > 0).unwrap_or(first);
                (self.lo + first as u32, &self.counts[first..=last])
            }
        }
    }

    /// Grows the dense range to include buckets `lo..=hi`.
    fn cover(&mut self, lo: u32, hi: u32) {
        if self.counts.is_empty() {
            self.lo = lo;
            self.counts = vec![0; (hi - lo) as usize + 1];
            return;
        }
        let cur_hi = self.lo + self.counts.len() as u32 - 1;
        if hi > cur_hi {
            self.counts
                .resize(self.counts.len() + (hi - cur_hi) as usize, 0);
        }
        if lo < self.lo {
            let extra = (self.lo - lo) as usize;
            self.counts.splice(0..0, std::iter::repeat_n(0, extra));
            self.lo = lo;
        }
    }

    fn merge(&mut self, other: &Side) {
        let (other_lo, counts) = other.trimmed();
        if counts.is_empty() {
            return;
        }
        if self.counts.is_empty() {
            // Into an empty side: a copy (of the non-zero range only).
            self.lo = other_lo;
            self.counts = counts.to_vec();
            return;
        }
        self.cover(other_lo, other_lo + counts.len() as u32 - 1);
        let start = (other_lo - self.lo) as usize;
        for (a, b) in self.counts[start..].iter_mut().zip(counts) {
            *a += b;
        }
    }

    fn total(&self) -> u64 {
        self.counts.iter().sum()
    }

    /// Runs of non-zero counters (tolerating short zero gaps) for sparse serialization.
    fn runs(&self) -> Vec<(u32, Vec<u64>)> {
        let mut runs: Vec<(u32, Vec<u64>)> = Vec::new();
        let mut gap = usize::MAX;
        for (i, &c) in self.counts.iter().enumerate() {
            if c == 0 {
                gap = gap.saturating_add(1);
                continue;
            }
            let bucket = self.lo + i as u32;
            match runs.last_mut() {
                Some((_, run)) if gap <= MAX_RUN_GAP => {
                    run.extend(std::iter::repeat_n(0, gap));
                    run.push(c);
                }
                _ => runs.push((bucket, vec![c])),
            }
            gap = 0;
        }
        runs
    }

    /// Rebuilds a side from runs, checking order and range; trims zero ends.
    fn from_runs(runs: &[(u32, Vec<u64>)], buckets: u64) -> Result<Side, StatsError> {
        let mut side = Side::default();
        let mut next_free = 0u64;
        for (start, counts) in runs {
            let start = u64::from(*start);
            let end = start + counts.len() as u64;
            if start < next_free || end > buckets {
                return Err(StatsError::InvalidSketchData(format!(
                    "bucket run starting at {start} with {} counters overlaps the previous run or \
                     leaves the range 0..{buckets}; runs must be ascending and disjoint",
                    counts.len()
                )));
            }
            next_free = end;
            for (k, &c) in counts.iter().enumerate() {
                if c > 0 {
                    let bucket = (start + k as u64) as u32;
                    side.cover(bucket, bucket);
                    side.counts[(bucket - side.lo) as usize] += c;
                }
            }
        }
        Ok(side)
    }
}

/// Streaming, exactly mergeable histogram of x - reference in log-linear buckets (see the module
/// documentation for the layout and the accuracy bound).
///
/// Non-finite samples (and samples whose deviation overflows) are counted in
/// [`QuantileSketch::non_finite`] and otherwise ignored.
#[derive(Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "SketchRepr", into = "SketchRepr")]
pub struct QuantileSketch {
    /// Value subtracted before bucketing (the measure's nominal), in the samples' unit.
    reference: f64,
    /// K: mantissa bits per bucket index.
    bits: u32,
    /// Samples with |x - reference| < 2^-100.
    zero: u64,
    /// Non-finite samples ignored.
    non_finite: u64,
    /// Smallest sample pushed; `f64::MAX` while empty.
    min: f64,
    /// Largest sample pushed; `f64::MIN` while empty.
    max: f64,
    /// Counters for positive (index 0) and negative (index 1) deviations, by sign bit.
    sides: [Side; 2],
}

impl QuantileSketch {
    /// A sketch around `reference` (the measure's nominal value, in its unit) with the default
    /// resolution 2^-8.
    pub fn new(reference: f64) -> Result<Self, StatsError> {
        Self::with_sub_bucket_bits(reference, DEFAULT_SUB_BUCKET_BITS)
    }

    /// A sketch with `bits` mantissa bits per bucket (1..=10): relative resolution 2^-bits,
    /// memory bound 2 · 200 · 2^bits counters of 8 bytes.
    pub fn with_sub_bucket_bits(reference: f64, bits: u32) -> Result<Self, StatsError> {
        if !reference.is_finite() {
            return Err(StatsError::NonFiniteReference(reference));
        }
        if !(MIN_SUB_BUCKET_BITS..=MAX_SUB_BUCKET_BITS).contains(&bits) {
            return Err(StatsError::SubBucketBits {
                got: bits,
                min: MIN_SUB_BUCKET_BITS,
                max: MAX_SUB_BUCKET_BITS,
            });
        }
        Ok(Self {
            reference,
            bits,
            zero: 0,
            non_finite: 0,
            min: f64::MAX,
            max: f64::MIN,
            sides: [Side::default(), Side::default()],
        })
    }

    #[inline]
    fn shift(&self) -> u32 {
        52 - self.bits
    }

    /// Absolute bucket index of the floor 2^-100.
    #[inline]
    fn floor_index(&self) -> u64 {
        FLOOR_BITS >> self.shift()
    }

    /// Buckets per side between the floor and the top clamp.
    #[inline]
    fn buckets(&self) -> u64 {
        BINADES << self.bits
    }

    /// An empty sketch with the same reference and resolution whose counter windows already
    /// span those of `self` (all zero), so that pushes into the range `self` has seen never
    /// reallocate. It compares and serializes equal to a fresh sketch of the same reference.
    pub fn empty_like(&self) -> QuantileSketch {
        let mut s = self.clone();
        s.zero = 0;
        s.non_finite = 0;
        s.min = f64::MAX;
        s.max = f64::MIN;
        for side in &mut s.sides {
            side.counts.fill(0);
        }
        s
    }

    /// Adds one sample: bit operations and one increment, no allocation once the bucket range
    /// has been touched.
    #[inline]
    pub fn push(&mut self, x: f64) {
        let d = x - self.reference;
        let bits = d.to_bits();
        let t = (bits & ABS_MASK).wrapping_sub(FLOOR_BITS);
        if t < SPAN_BITS {
            self.extend_range(x, x);
            self.sides[(bits >> 63) as usize].increment((t >> self.shift()) as u32);
        } else {
            self.push_rare(x);
        }
    }

    /// Adds every sample of `xs`, exactly as that many [`QuantileSketch::push`] calls would
    /// (same counters, same min/max bits), with the sketch's fields held in registers: one
    /// branch-free bucketing loop, then the extremes in four vectorisable lanes.
    pub fn push_slice(&mut self, xs: &[f64]) {
        let reference = self.reference;
        let shift = self.shift();
        let mut rare = false;
        for &x in xs {
            let d = x - reference;
            let a = d.abs();
            // Same test as `t < SPAN_BITS` in `push`, in floating point (NaN fails it).
            if (FLOOR..TOP).contains(&a) {
                let t = a.to_bits() - FLOOR_BITS;
                self.sides[usize::from(d.is_sign_negative())].increment((t >> shift) as u32);
            } else {
                rare = true;
            }
        }
        if rare {
            // Some deviation is zero, clamped or non-finite: the one-sample path, which skips
            // the bucket already counted above.
            for &x in xs {
                let a = (x - reference).abs();
                if (FLOOR..TOP).contains(&a) {
                    self.extend_range(x, x);
                } else {
                    self.push_rare(x);
                }
            }
            return;
        }
        // Every deviation is finite, so every x is: lane extremes, then the lanes in order.
        let mut lo = [f64::MAX; 4];
        let mut hi = [f64::MIN; 4];
        let chunks = xs.chunks_exact(4);
        let tail = chunks.remainder();
        for c in chunks {
            for l in 0..4 {
                lo[l] = if c[l] < lo[l] { c[l] } else { lo[l] };
                hi[l] = if c[l] > hi[l] { c[l] } else { hi[l] };
            }
        }
        for (l, &x) in tail.iter().enumerate() {
            lo[l] = if x < lo[l] { x } else { lo[l] };
            hi[l] = if x > hi[l] { x } else { hi[l] };
        }
        let (mut min, mut max) = (lo[0], hi[0]);
        for l in 1..4 {
            min = if lo[l] < min { lo[l] } else { min };
            max = if hi[l] > max { hi[l] } else { max };
        }
        if min == 0.0 || max == 0.0 {
            // Equal extremes with different bits (±0): the first in sample order wins, which
            // the lanes cannot tell. Redo in order.
            for &x in xs {
                self.extend_range(x, x);
            }
        } else {
            self.extend_range(min, max);
        }
    }

    /// Widens min/max to include `lo` and `hi` (strict comparisons keep the first of equal
    /// values, ±0, so merging in batch order reproduces a single run's bits).
    #[inline]
    fn extend_range(&mut self, lo: f64, hi: f64) {
        if lo < self.min {
            self.min = lo;
        }
        if hi > self.max {
            self.max = hi;
        }
    }

    /// [`QuantileSketch::push`] of a sample outside the common range: a non-finite deviation,
    /// one in the zero bucket (|d| < 2^-100) or one clamped into the top bucket (|d| ≥ 2^100).
    #[cold]
    #[inline(never)]
    fn push_rare(&mut self, x: f64) {
        let d = x - self.reference;
        if !d.is_finite() {
            self.non_finite += 1;
            return;
        }
        self.extend_range(x, x);
        let bits = d.to_bits();
        if bits & ABS_MASK < FLOOR_BITS {
            self.zero += 1;
            return;
        }
        // The top bucket: < 200 · 2^10, so it fits in u32.
        self.sides[(bits >> 63) as usize].increment((self.buckets() - 1) as u32);
    }

    /// Adds the counts of `other` (exact integer addition). Both sketches must share the same
    /// reference and resolution.
    pub fn merge(&mut self, other: &QuantileSketch) -> Result<(), StatsError> {
        if self.reference != other.reference || self.bits != other.bits {
            return Err(StatsError::SketchMismatch {
                a_ref: self.reference,
                a_bits: self.bits,
                b_ref: other.reference,
                b_bits: other.bits,
            });
        }
        self.zero += other.zero;
        self.non_finite += other.non_finite;
        if other.min < self.min {
            self.min = other.min;
        }
        if other.max > self.max {
            self.max = other.max;
        }
        for (a, b) in self.sides.iter_mut().zip(&other.sides) {
            a.merge(b);
        }
        Ok(())
    }

    /// The reference (nominal) value subtracted before bucketing, in the samples' unit.
    pub fn reference(&self) -> f64 {
        self.reference
    }

    /// K, the mantissa bits per bucket.
    pub fn sub_bucket_bits(&self) -> u32 {
        self.bits
    }

    /// Relative resolution 2^-K of the deviation (the accuracy bound of the quantiles).
    pub fn relative_resolution(&self) -> f64 {
        (-(self.bits as f64)).exp2()
    }

    /// Number of finite samples pushed.
    pub fn count(&self) -> u64 {
        self.zero + self.sides[0].total() + self.sides[1].total()
    }

    /// Number of non-finite samples pushed (ignored otherwise).
    pub fn non_finite(&self) -> u64 {
        self.non_finite
    }

    /// Exact smallest sample, `None` when empty.
    pub fn min(&self) -> Option<f64> {
        (self.min <= self.max).then_some(self.min)
    }

    /// Exact largest sample, `None` when empty.
    pub fn max(&self) -> Option<f64> {
        (self.min <= self.max).then_some(self.max)
    }

    /// Number of u64 counters held in memory (8 bytes each).
    pub fn counters(&self) -> usize {
        self.sides[0].counts.len() + self.sides[1].counts.len()
    }

    /// Lower and upper |d| edges of side bucket `bucket`.
    fn edges(&self, bucket: u64) -> (f64, f64) {
        let idx = bucket + self.floor_index();
        (
            f64::from_bits(idx << self.shift()),
            f64::from_bits((idx + 1) << self.shift()),
        )
    }

    /// Quantile at probability `p` in [0, 1], in the samples' unit (reference added back), with
    /// the accuracy bound of the module documentation; `None` when empty or `p` is outside [0, 1].
    /// p = 0 and p = 1 give the exact min and max.
    pub fn quantile(&self, p: f64) -> Option<f64> {
        self.quantiles(&[p])[0]
    }

    /// [`QuantileSketch::quantile`] at every probability of `ps` (any order), in one sweep of
    /// the counters (a histogram asks for hundreds).
    pub fn quantiles(&self, ps: &[f64]) -> Vec<Option<f64>> {
        let n = self.count();
        // Per probability: the order statistics it reads and its interpolation fraction.
        let plan: Vec<Option<(u64, Option<u64>, f64)>> = ps
            .iter()
            .map(|&p| {
                if n == 0 || !(0.0..=1.0).contains(&p) {
                    return None;
                }
                let h = p * (n - 1) as f64;
                let j0 = (h.floor() as u64).min(n - 1);
                let frac = h - j0 as f64;
                let j1 = (frac > 0.0 && j0 + 1 < n).then_some(j0 + 1);
                Some((j0, j1, frac))
            })
            .collect();
        let mut js: Vec<u64> = plan
            .iter()
            .flatten()
            .flat_map(|&(j0, j1, _)| std::iter::once(j0).chain(j1))
            .collect();
        js.sort_unstable();
        js.dedup();
        let values = self.order_statistics(&js, n);
        let at = |j: u64| values[js.binary_search(&j).expect("a planned order statistic")];
        plan.iter()
            .map(|q| {
                q.map(|(j0, j1, frac)| {
                    let x0 = at(j0);
                    let q = match j1 {
                        Some(j1) => x0 + frac * (at(j1) - x0),
                        None => x0,
                    };
                    // n > 0 here, so min <= max (also checked on deserialization): clamp
                    // cannot panic.
                    q.clamp(self.min, self.max)
                })
            })
            .collect()
    }

    /// Estimates of the 0-based order statistics `js` (ascending, each < `n`), in the samples'
    /// unit, in one sweep: the negative side from its most negative bucket, the zero bucket,
    /// then the positive side upwards. Each is interpolated in rank inside the bucket that
    /// holds it; the smallest and largest are the exact min and max.
    fn order_statistics(&self, js: &[u64], n: u64) -> Vec<f64> {
        let negatives = self.sides[1].total();
        let (neg, pos) = (&self.sides[1], &self.sides[0]);
        let mut neg_walk = Walk::new(neg.counts.iter().copied().enumerate().rev());
        let mut pos_walk = Walk::new(pos.counts.iter().copied().enumerate());
        let mut out = Vec::with_capacity(js.len());
        for &j in js {
            let x = if j == 0 {
                self.min
            } else if j + 1 == n {
                self.max
            } else if j < negatives {
                match neg_walk.find(j) {
                    Some((i, c, below)) => {
                        let t = ((j - below) as f64 + 0.5) / c as f64;
                        let (lo, hi) = self.edges(u64::from(neg.lo) + i as u64);
                        self.reference - (hi - t * (hi - lo))
                    }
                    None => self.max,
                }
            } else if j - negatives < self.zero {
                self.reference
            } else {
                let j = j - negatives - self.zero;
                match pos_walk.find(j) {
                    Some((i, c, below)) => {
                        let t = ((j - below) as f64 + 0.5) / c as f64;
                        let (lo, hi) = self.edges(u64::from(pos.lo) + i as u64);
                        self.reference + (lo + t * (hi - lo))
                    }
                    None => self.max,
                }
            };
            out.push(x);
        }
        out
    }
}

/// A walk over one side's buckets in one order, for ranks asked in ascending order.
struct Walk<I> {
    buckets: I,
    /// The current bucket (index, count).
    at: Option<(usize, u64)>,
    /// Samples in the buckets before the current one.
    below: u64,
}

impl<I: Iterator<Item = (usize, u64)>> Walk<I> {
    fn new(buckets: I) -> Self {
        Walk {
            buckets,
            at: None,
            below: 0,
        }
    }

    /// The bucket holding rank `j` (at least every rank asked before): its index, its count
    /// and the rank of its first sample; `None` past the last bucket.
    fn find(&mut self, j: u64) -> Option<(usize, u64, u64)> {
        loop {
            if let Some((i, c)) = self.at {
                if j < self.below + c {
                    return Some((i, c, self.below));
                }
                self.below += c;
                self.at = None;
            }
            self.at = Some(self.buckets.next()?);
        }
    }
}

impl std::fmt::Debug for QuantileSketch {
    /// A summary: the counters themselves would fill a screen.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let side = |s: &Side| (s.lo, s.counts.len(), s.total());
        f.debug_struct("QuantileSketch")
            .field("reference", &self.reference)
            .field("bits", &self.bits)
            .field("count", &self.count())
            .field("zero", &self.zero)
            .field("non_finite", &self.non_finite)
            .field("min", &self.min)
            .field("max", &self.max)
            .field("positive (lo, len, total)", &side(&self.sides[0]))
            .field("negative (lo, len, total)", &side(&self.sides[1]))
            .finish()
    }
}

/// Serialized form of [`QuantileSketch`]: sparse runs of non-zero counters.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SketchRepr {
    /// Reference value subtracted before bucketing.
    #[serde(with = "exact")]
    reference: f64,
    /// Mantissa bits per bucket.
    sub_bucket_bits: u32,
    /// Exact minimum, absent when empty.
    #[serde(with = "exact::option")]
    min: Option<f64>,
    /// Exact maximum, absent when empty.
    #[serde(with = "exact::option")]
    max: Option<f64>,
    /// Samples in the zero bucket.
    zero: u64,
    /// Non-finite samples ignored.
    non_finite: u64,
    /// Runs `[first bucket, [counts...]]` of positive deviations.
    positive: Vec<(u32, Vec<u64>)>,
    /// Runs `[first bucket, [counts...]]` of negative deviations (bucket grows with |d|).
    negative: Vec<(u32, Vec<u64>)>,
}

impl From<QuantileSketch> for SketchRepr {
    fn from(s: QuantileSketch) -> Self {
        SketchRepr {
            reference: s.reference,
            sub_bucket_bits: s.bits,
            min: s.min(),
            max: s.max(),
            zero: s.zero,
            non_finite: s.non_finite,
            positive: s.sides[0].runs(),
            negative: s.sides[1].runs(),
        }
    }
}

impl TryFrom<SketchRepr> for QuantileSketch {
    type Error = StatsError;

    fn try_from(r: SketchRepr) -> Result<Self, StatsError> {
        let mut s = QuantileSketch::with_sub_bucket_bits(r.reference, r.sub_bucket_bits)?;
        let buckets = s.buckets();
        s.sides = [
            Side::from_runs(&r.positive, buckets)?,
            Side::from_runs(&r.negative, buckets)?,
        ];
        s.zero = r.zero;
        s.non_finite = r.non_finite;
        let n = s.count();
        match (r.min, r.max) {
            (Some(min), Some(max)) if n > 0 && min.is_finite() && max.is_finite() && min <= max => {
                s.min = min;
                s.max = max;
            }
            (None, None) if n == 0 => {}
            _ => {
                return Err(StatsError::InvalidSketchData(format!(
                    "min {:?} and max {:?} must both be finite with min <= max when the sketch \
                     holds samples ({n} here), and both absent when it holds none",
                    r.min, r.max
                )));
            }
        }
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::ChaCha8Rng;
    use rand::{RngExt, SeedableRng};
    use rand_distr::StandardNormal;

    const PS: [f64; 15] = [
        0.0, 0.00135, 0.001, 0.01, 0.05, 0.25, 0.4, 0.5, 0.6, 0.75, 0.95, 0.99, 0.999, 0.99865, 1.0,
    ];

    fn sketch_of(xs: &[f64], reference: f64, bits: u32) -> QuantileSketch {
        let mut s = QuantileSketch::with_sub_bucket_bits(reference, bits).unwrap();
        xs.iter().for_each(|&x| s.push(x));
        s
    }

    /// Checks the documented bound against exact type-7 quantiles of the sorted sample
    /// (Hyndman & Fan 1996, definition 7). Returns the largest error relative to the deviation.
    fn check_bound(xs: &[f64], reference: f64, bits: u32) -> f64 {
        let s = sketch_of(xs, reference, bits);
        let mut sorted = xs.to_vec();
        sorted.sort_by(f64::total_cmp);
        let n = sorted.len();
        let res = (-(bits as f64)).exp2();
        let mut worst: f64 = 0.0;
        for p in PS {
            let h = p * (n - 1) as f64;
            let j0 = h.floor() as usize;
            let j1 = (j0 + 1).min(n - 1);
            let exact = sorted[j0] + (h - j0 as f64) * (sorted[j1] - sorted[j0]);
            let dev = (sorted[j0] - reference)
                .abs()
                .max((sorted[j1] - reference).abs());
            let rounding = 4.0 * f64::EPSILON * exact.abs().max(reference.abs());
            let got = s.quantile(p).unwrap();
            let err = (got - exact).abs();
            assert!(
                err <= res * dev + 2f64.powi(FLOOR_EXP) + rounding,
                "p {p}: sketch {got} exact {exact} err {err} bound {}",
                res * dev
            );
            if dev > 0.0 {
                worst = worst.max(err / dev);
            }
        }
        assert_eq!(s.quantile(0.0), Some(sorted[0]));
        assert_eq!(s.quantile(1.0), Some(sorted[n - 1]));
        worst
    }

    #[test]
    fn quantiles_within_documented_bound() {
        let mut rng = ChaCha8Rng::seed_from_u64(42);
        let n = 100_000;
        let r = 0.1234; // metres, a realistic nominal far from zero
        let sigma = 1e-5;
        let mut normal = |mu: f64, sd: f64| -> Vec<f64> {
            (0..n)
                .map(|_| mu + sd * rng.sample::<f64, _>(StandardNormal))
                .collect()
        };
        let mixed = normal(r, sigma);
        let positive = normal(r + 1e-4, sigma); // 10 sigma above the reference: all d > 0
        let negative = normal(r - 1e-4, sigma);
        let unit = normal(0.0, 1.0);
        let mut uniform = |a: f64, b: f64| -> Vec<f64> {
            (0..n).map(|_| a + (b - a) * rng.random::<f64>()).collect()
        };
        let uni_mixed = uniform(r - 1e-5, r + 2e-5);
        let uni_positive = uniform(r + 1e-5, r + 3e-5);
        let uni_negative = uniform(r - 3e-5, r - 1e-5);
        for (xs, reference) in [
            (&mixed, r),
            (&positive, r),
            (&negative, r),
            (&unit, 0.0),
            (&uni_mixed, r),
            (&uni_positive, r),
            (&uni_negative, r),
        ] {
            let worst = check_bound(xs, reference, DEFAULT_SUB_BUCKET_BITS);
            assert!(worst <= 2f64.powi(-8), "worst relative error {worst}");
            let coarse = check_bound(xs, reference, 4);
            assert!(coarse <= 2f64.powi(-4), "worst relative error {coarse}");
        }
        // The headline numbers: for the mixed normal sample the 0.135 % quantile sits near
        // r - 3 sigma, and the sketch places it to within 2^-8 of its 3-sigma deviation.
        let s = sketch_of(&mixed, r, 8);
        let q = s.quantile(0.00135).unwrap();
        assert!((q - (r - 3.0 * sigma)).abs() < 0.1 * sigma, "q00135 {q}");
    }

    #[test]
    fn merge_is_exact_for_any_partition() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let xs: Vec<f64> = (0..50_000)
            .map(|_| 0.1234 + 1e-5 * rng.sample::<f64, _>(StandardNormal))
            .collect();
        let whole = sketch_of(&xs, 0.1234, 8);
        for batch in [1usize, 13, 1000, 4096, 25_000] {
            let parts: Vec<QuantileSketch> =
                xs.chunks(batch).map(|c| sketch_of(c, 0.1234, 8)).collect();
            let mut forward = QuantileSketch::new(0.1234).unwrap();
            parts.iter().for_each(|p| forward.merge(p).unwrap());
            assert_eq!(forward, whole, "batch {batch}");
            // Counts are integers: merging in any order gives the same histogram.
            let mut backward = QuantileSketch::new(0.1234).unwrap();
            parts.iter().rev().for_each(|p| backward.merge(p).unwrap());
            assert_eq!(backward, whole);
        }
        // A ∪ B == merge(A, B), with shards passed through JSON.
        let (a, b) = xs.split_at(17_001);
        let mut sa = sketch_of(a, 0.1234, 8);
        let sb: QuantileSketch =
            serde_json::from_str(&serde_json::to_string(&sketch_of(b, 0.1234, 8)).unwrap())
                .unwrap();
        sa.merge(&sb).unwrap();
        assert_eq!(sa, whole);
        for p in PS {
            assert_eq!(
                sa.quantile(p).unwrap().to_bits(),
                whole.quantile(p).unwrap().to_bits()
            );
        }
        // Different references or resolutions are refused.
        let mut other = QuantileSketch::new(0.0).unwrap();
        assert!(matches!(
            other.merge(&whole),
            Err(StatsError::SketchMismatch { .. })
        ));
        let mut other = QuantileSketch::with_sub_bucket_bits(0.1234, 6).unwrap();
        assert!(other.merge(&whole).is_err());
    }

    /// One sweep for many probabilities gives each the bits of a sweep for it alone
    /// (`quantile`), in any order, with repeats and out-of-range probabilities, on sketches with
    /// both sides, the zero bucket, a single sample and none.
    #[test]
    fn quantiles_in_one_sweep_equal_quantile_bit_for_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut ps: Vec<f64> = (0..400).map(|k| (k as f64 + 0.5) / 400.0).collect();
        ps.extend([
            0.0,
            1.0,
            0.00135,
            0.5,
            0.99865,
            0.5,
            -0.1,
            1.5,
            f64::NAN,
            0.999,
            0.001,
        ]);
        ps.reverse();
        let mut cases = Vec::new();
        for (centre, spread) in [(0.1234, 1e-5), (0.0, 1.0), (5.0, 0.0)] {
            let xs: Vec<f64> = (0..20_000)
                .map(|_| centre + spread * rng.sample::<f64, _>(StandardNormal))
                .collect();
            cases.push(sketch_of(&xs, centre, 8));
        }
        // One side only, with a run of samples at the reference.
        let mut one_sided: Vec<f64> = (0..5000).map(|_| 2.0 + rng.random::<f64>()).collect();
        one_sided.extend(std::iter::repeat_n(2.0, 300));
        cases.push(sketch_of(&one_sided, 2.0, 6));
        cases.push(sketch_of(&[3.0], 1.0, 8));
        cases.push(QuantileSketch::new(1.0).unwrap());
        for (k, s) in cases.iter().enumerate() {
            let batch = s.quantiles(&ps);
            assert_eq!(batch.len(), ps.len());
            for (&p, got) in ps.iter().zip(&batch) {
                assert_eq!(
                    got.map(f64::to_bits),
                    s.quantile(p).map(f64::to_bits),
                    "case {k}, p {p}"
                );
            }
        }
    }

    #[test]
    fn serde_is_exact_and_compact() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let xs: Vec<f64> = (0..100_000)
            .map(|_| 0.1234 + 1e-5 * rng.sample::<f64, _>(StandardNormal))
            .collect();
        let mut s = sketch_of(&xs, 0.1234, 8);
        s.push(f64::NAN);
        s.push(0.1234); // zero bucket
        let json = serde_json::to_string(&s).unwrap();
        let back: QuantileSketch = serde_json::from_str(&json).unwrap();
        assert_eq!(back, s);
        assert_eq!(serde_json::to_string(&back).unwrap(), json);
        assert_eq!(back.min().unwrap().to_bits(), s.min().unwrap().to_bits());
        assert_eq!((back.count(), back.non_finite()), (100_001, 1));
        // Dense memory for 1e5 normal samples centred on the reference: about 20 binades a side.
        assert!(s.counters() * 8 < 100_000, "{} counters", s.counters());
        // Sparse JSON: well under the dense size and far from 1e5 samples' 2 MB of text.
        assert!(json.len() < 60_000, "json {} bytes", json.len());

        let empty = QuantileSketch::new(-2.5).unwrap();
        let json = serde_json::to_string(&empty).unwrap();
        assert_eq!(
            serde_json::from_str::<QuantileSketch>(&json).unwrap(),
            empty
        );
    }

    #[test]
    fn invalid_input_is_reported() {
        assert!(matches!(
            QuantileSketch::new(f64::NAN),
            Err(StatsError::NonFiniteReference(_))
        ));
        assert!(matches!(
            QuantileSketch::with_sub_bucket_bits(0.0, 11),
            Err(StatsError::SubBucketBits { got: 11, .. })
        ));
        assert!(QuantileSketch::with_sub_bucket_bits(0.0, 0).is_err());
        let bad = [
            // overlapping runs
            r#"{"reference":0.0,"sub_bucket_bits":8,"min":1.0,"max":2.0,"zero":0,"non_finite":0,
                "positive":[[10,[1,1]],[11,[1]]],"negative":[]}"#,
            // run beyond the top bucket
            r#"{"reference":0.0,"sub_bucket_bits":8,"min":1.0,"max":2.0,"zero":0,"non_finite":0,
                "positive":[[51199,[1,1]]],"negative":[]}"#,
            // samples but no min
            r#"{"reference":0.0,"sub_bucket_bits":8,"min":null,"max":2.0,"zero":3,"non_finite":0,
                "positive":[],"negative":[]}"#,
            // resolution out of range
            r#"{"reference":0.0,"sub_bucket_bits":30,"min":null,"max":null,"zero":0,
                "non_finite":0,"positive":[],"negative":[]}"#,
        ];
        for json in bad {
            assert!(
                serde_json::from_str::<QuantileSketch>(json).is_err(),
                "{json}"
            );
        }
        let empty = QuantileSketch::new(1.0).unwrap();
        assert_eq!(empty.quantile(0.5), None);
        assert_eq!((empty.min(), empty.max(), empty.count()), (None, None, 0));
        let one = sketch_of(&[3.0], 1.0, 8);
        assert_eq!(one.quantile(0.5), Some(3.0));
        assert_eq!(one.quantile(f64::NAN), None);
        assert_eq!(one.quantile(1.5), None);
    }

    /// Counters and extremes, with the extremes' bits (±0 compare equal under ==).
    fn state(s: &QuantileSketch) -> (String, Option<u64>, Option<u64>) {
        (
            serde_json::to_string(s).unwrap(),
            s.min().map(f64::to_bits),
            s.max().map(f64::to_bits),
        )
    }

    // push_slice against one push per sample (the definition), on data that exercises every
    // path: normal values on both sides, the zero bucket, the top clamp, non-finite samples and
    // zero extremes of both signs in either order; and empty_like windows against fresh ones.
    #[test]
    fn push_slice_equals_single_pushes() {
        let mut rng = ChaCha8Rng::seed_from_u64(31);
        let specials = [f64::NAN, f64::INFINITY, -0.0, 0.0, 1e200, -1e200, 1e-200];
        for trial in 0..200 {
            let reference = if trial % 2 == 0 { 0.0 } else { 0.1234 };
            let len = [0, 1, 3, 4, 5, 255, 256][trial % 7];
            let mut xs: Vec<f64> = (0..len)
                .map(|_| reference + 1e-5 * rng.sample::<f64, _>(StandardNormal))
                .collect();
            for _ in 0..(trial % 4).min(len) {
                let i = rng.random_range(0..len);
                xs[i] = specials[rng.random_range(0..specials.len())];
            }
            if trial % 9 == 0 {
                // Only zeros of random sign: every extreme is a tie between ±0.
                for x in xs.iter_mut() {
                    *x = if rng.random::<bool>() { 0.0 } else { -0.0 };
                }
            }
            let mut one = QuantileSketch::new(reference).unwrap();
            // Start from a non-empty sketch half the time, so the extremes merge with old ones.
            if trial % 4 < 2 {
                one.push(reference - 0.0);
                one.push(reference + 3e-5);
            }
            let mut slice = one.clone();
            xs.iter().for_each(|&x| one.push(x));
            slice.push_slice(&xs);
            assert_eq!(state(&slice), state(&one), "trial {trial}");
            assert_eq!(slice, one);
            // An empty sketch with the same windows: equal to a fresh one, and pushing into it
            // gives the same sketch as pushing into a fresh one.
            let like = one.empty_like();
            assert_eq!(like, QuantileSketch::new(reference).unwrap());
            assert_eq!(like.count(), 0);
            let (mut a, mut b) = (like, QuantileSketch::new(reference).unwrap());
            a.push_slice(&xs);
            b.push_slice(&xs);
            assert_eq!(state(&a), state(&b));
            assert_eq!(a, b);
        }
    }

    #[test]
    fn extreme_values_stay_bounded() {
        let xs = [
            0.0,
            -0.0,
            1e-300,
            -1e-300,
            1e-20,
            -3e-25,
            1e300,
            -1e300,
            f64::MAX,
            f64::MIN,
        ];
        let mut s = sketch_of(&xs, 0.0, 8);
        s.push(f64::NAN);
        s.push(f64::INFINITY);
        assert_eq!((s.count(), s.non_finite()), (10, 2));
        assert_eq!((s.min(), s.max()), (Some(f64::MIN), Some(f64::MAX)));
        // Bounded by 2 sides · 200 binades · 2^8 buckets, whatever the data.
        assert!(s.counters() <= 2 * 200 * 256);
        // Tiny deviations fall in the zero bucket (reported as the reference), huge ones are
        // clamped into the top bucket; the extremes stay exact.
        assert_eq!(s.quantile(0.0), Some(f64::MIN));
        assert_eq!(s.quantile(1.0), Some(f64::MAX));
        assert_eq!(s.quantile(0.5), Some(0.0));
        // Order statistic 2 of 10 (h = 9p = 2): -3e-25, a negative deviation above the floor.
        let p_small = 2.0 / 9.0;
        let q = s.quantile(p_small).unwrap();
        assert!((q + 3e-25).abs() <= 3e-25 * 2f64.powi(-8), "{q}");
        // The sketch survives a JSON round trip of extreme values.
        let back: QuantileSketch =
            serde_json::from_str(&serde_json::to_string(&s).unwrap()).unwrap();
        assert_eq!(back, s);
    }
}
