//! Four f64 lanes for the linear-law walk (`spring.rs`): the same element-wise IEEE operations
//! written once portably ([`P4`]) and once with AVX intrinsics ([`X4`]), with the same method
//! names, so the walk is one text compiled twice with the same bits (no fused multiply-add in
//! either). The AVX2 build of the solver uses [`X4`]: LLVM's vectoriser split the array form
//! of this code into scalar operations. Every [`X4`] method is compiled for AVX2 (a method
//! without the feature keeps its intrinsics out of line), so it is only called from the walk's
//! AVX2 build, after the CPU was checked.

/// The portable lanes.
#[derive(Debug, Clone, Copy)]
#[repr(align(32))]
pub(crate) struct P4([f64; 4]);

impl P4 {
    #[inline(always)]
    pub(crate) fn from_array(a: [f64; 4]) -> Self {
        P4(a)
    }
    #[inline(always)]
    pub(crate) fn to_array(self) -> [f64; 4] {
        self.0
    }
    #[inline(always)]
    pub(crate) fn splat(x: f64) -> Self {
        P4([x; 4])
    }
    #[inline(always)]
    pub(crate) fn zero() -> Self {
        P4([0.0; 4])
    }
    #[inline(always)]
    pub(crate) fn add(self, o: Self) -> Self {
        let mut r = self.0;
        for i in 0..4 {
            r[i] += o.0[i];
        }
        P4(r)
    }
    #[inline(always)]
    pub(crate) fn sub(self, o: Self) -> Self {
        let mut r = self.0;
        for i in 0..4 {
            r[i] -= o.0[i];
        }
        P4(r)
    }
    #[inline(always)]
    pub(crate) fn mul(self, o: Self) -> Self {
        let mut r = self.0;
        for i in 0..4 {
            r[i] *= o.0[i];
        }
        P4(r)
    }
    #[inline(always)]
    pub(crate) fn div(self, o: Self) -> Self {
        let mut r = self.0;
        for i in 0..4 {
            r[i] /= o.0[i];
        }
        P4(r)
    }
    #[inline(always)]
    pub(crate) fn abs(self) -> Self {
        P4(self.0.map(f64::abs))
    }
    /// Lane `J` in every lane.
    #[inline(always)]
    pub(crate) fn lane<const J: usize>(self) -> Self {
        P4([self.0[J]; 4])
    }
    #[inline(always)]
    pub(crate) fn max_of(self, o: Self) -> Self {
        P4(std::array::from_fn(|i| {
            if self.0[i] > o.0[i] {
                self.0[i]
            } else {
                o.0[i]
            }
        }))
    }
    #[inline(always)]
    pub(crate) fn lt_mask(self, o: Self) -> u8 {
        let mut m = 0;
        for i in 0..4 {
            m |= u8::from(self.0[i] < o.0[i]) << i;
        }
        m
    }
    #[inline(always)]
    pub(crate) fn lt_select(self, o: Self, a: Self, b: Self) -> Self {
        P4(std::array::from_fn(|i| {
            if self.0[i] < o.0[i] { a.0[i] } else { b.0[i] }
        }))
    }
    /// `x` where `self < o`, +0 elsewhere.
    #[inline(always)]
    pub(crate) fn lt_and(self, o: Self, x: Self) -> Self {
        P4(std::array::from_fn(|i| {
            if self.0[i] < o.0[i] { x.0[i] } else { 0.0 }
        }))
    }
    #[inline(always)]
    pub(crate) fn all_finite(self) -> bool {
        self.0.iter().all(|v| v.is_finite())
    }
    #[inline(always)]
    pub(crate) fn transpose(r: [Self; 4]) -> [Self; 4] {
        std::array::from_fn(|c| P4(std::array::from_fn(|i| r[i].0[c])))
    }
}

#[cfg(target_arch = "x86_64")]
pub(crate) use avx::X4;

#[cfg(target_arch = "x86_64")]
mod avx {
    use std::arch::x86_64::*;

    /// The AVX lanes. Every method is compiled for AVX2 and inlined into the AVX2 build of the
    /// walk (a method without the feature would keep its intrinsics out of line).
    #[derive(Debug, Clone, Copy)]
    pub(crate) struct X4(__m256d);

    impl X4 {
        #[target_feature(enable = "avx2")]
        #[inline]
        pub(crate) fn from_array(a: [f64; 4]) -> Self {
            // SAFETY: the load reads the 32 bytes of `a`.
            X4(unsafe { _mm256_loadu_pd(a.as_ptr()) })
        }
        #[target_feature(enable = "avx2")]
        #[inline]
        pub(crate) fn to_array(self) -> [f64; 4] {
            let mut a = [0.0; 4];
            // SAFETY: the store writes the 32 bytes of `a`.
            unsafe { _mm256_storeu_pd(a.as_mut_ptr(), self.0) };
            a
        }
        #[target_feature(enable = "avx2")]
        #[inline]
        pub(crate) fn splat(x: f64) -> Self {
            X4(_mm256_set1_pd(x))
        }
        #[target_feature(enable = "avx2")]
        #[inline]
        pub(crate) fn zero() -> Self {
            X4(_mm256_setzero_pd())
        }
        #[target_feature(enable = "avx2")]
        #[inline]
        pub(crate) fn add(self, o: Self) -> Self {
            X4(_mm256_add_pd(self.0, o.0))
        }
        #[target_feature(enable = "avx2")]
        #[inline]
        pub(crate) fn sub(self, o: Self) -> Self {
            X4(_mm256_sub_pd(self.0, o.0))
        }
        #[target_feature(enable = "avx2")]
        #[inline]
        pub(crate) fn mul(self, o: Self) -> Self {
            X4(_mm256_mul_pd(self.0, o.0))
        }
        #[target_feature(enable = "avx2")]
        #[inline]
        pub(crate) fn div(self, o: Self) -> Self {
            X4(_mm256_div_pd(self.0, o.0))
        }
        #[target_feature(enable = "avx2")]
        #[inline]
        pub(crate) fn lane<const J: usize>(self) -> Self {
            X4(match J {
                0 => _mm256_permute4x64_pd::<0x00>(self.0),
                1 => _mm256_permute4x64_pd::<0x55>(self.0),
                2 => _mm256_permute4x64_pd::<0xaa>(self.0),
                _ => _mm256_permute4x64_pd::<0xff>(self.0),
            })
        }
        /// Clearing the sign bit is `f64::abs`.
        #[target_feature(enable = "avx2")]
        #[inline]
        pub(crate) fn abs(self) -> Self {
            X4(_mm256_andnot_pd(_mm256_set1_pd(-0.0), self.0))
        }
        /// `vmaxpd a, b` is `a > b ? a : b` per lane.
        #[target_feature(enable = "avx2")]
        #[inline]
        pub(crate) fn max_of(self, o: Self) -> Self {
            X4(_mm256_max_pd(self.0, o.0))
        }
        /// Ordered and quiet: false for NaN, as `<`.
        #[target_feature(enable = "avx2")]
        #[inline]
        pub(crate) fn lt_mask(self, o: Self) -> u8 {
            // The mask has four bits.
            _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(self.0, o.0)) as u8
        }
        /// The blend takes `a` where the comparison holds.
        #[target_feature(enable = "avx2")]
        #[inline]
        pub(crate) fn lt_select(self, o: Self, a: Self, b: Self) -> Self {
            X4(_mm256_blendv_pd(
                b.0,
                a.0,
                _mm256_cmp_pd::<_CMP_LT_OQ>(self.0, o.0),
            ))
        }
        /// The comparison's lanes are all ones where it holds, all zeros elsewhere.
        #[target_feature(enable = "avx2")]
        #[inline]
        pub(crate) fn lt_and(self, o: Self, x: Self) -> Self {
            X4(_mm256_and_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(self.0, o.0), x.0))
        }
        /// `x - x` is 0 for finite x, NaN otherwise.
        #[target_feature(enable = "avx2")]
        #[inline]
        pub(crate) fn all_finite(self) -> bool {
            let d = _mm256_sub_pd(self.0, self.0);
            _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_ORD_Q>(d, d)) == 0xf
        }
        #[target_feature(enable = "avx2")]
        #[inline]
        pub(crate) fn transpose(r: [Self; 4]) -> [Self; 4] {
            let t0 = _mm256_unpacklo_pd(r[0].0, r[1].0);
            let t1 = _mm256_unpackhi_pd(r[0].0, r[1].0);
            let t2 = _mm256_unpacklo_pd(r[2].0, r[3].0);
            let t3 = _mm256_unpackhi_pd(r[2].0, r[3].0);
            [
                X4(_mm256_permute2f128_pd::<0x20>(t0, t2)),
                X4(_mm256_permute2f128_pd::<0x20>(t1, t3)),
                X4(_mm256_permute2f128_pd::<0x31>(t0, t2)),
                X4(_mm256_permute2f128_pd::<0x31>(t1, t3)),
            ]
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn avx_lanes_match_the_portable_lanes() {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            unsafe { compare() }
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn compare() {
        {
            let a = [1.5, -0.0, f64::NAN, -3.25e-9];
            let b = [1.5, 2.0, 1.0, f64::INFINITY];
            let rows = [a, b, [4.0, 5.0, 6.0, 7.0], [-1.0, -2.0, -3.0, -4.0]];
            let bits = |v: [f64; 4]| v.map(f64::to_bits);
            let (pa, pb, xa, xb) = (P4(a), P4(b), X4::from_array(a), X4::from_array(b));
            assert_eq!(bits(pa.add(pb).0), bits(xa.add(xb).to_array()));
            assert_eq!(bits(pa.sub(pb).0), bits(xa.sub(xb).to_array()));
            assert_eq!(bits(pa.mul(pb).0), bits(xa.mul(xb).to_array()));
            assert_eq!(bits(pa.div(pb).0), bits(xa.div(xb).to_array()));
            assert_eq!(bits(pb.div(pa).0), bits(xb.div(xa).to_array()));
            assert_eq!(bits(pa.abs().0), bits(xa.abs().to_array()));
            let pc = P4(rows[2]);
            let xc = X4::from_array(rows[2]);
            assert_eq!(pc.lane::<0>().0, [4.0; 4]);
            assert_eq!(pc.lane::<1>().0, xc.lane::<1>().to_array());
            assert_eq!(pc.lane::<2>().0, xc.lane::<2>().to_array());
            assert_eq!(pc.lane::<3>().0, xc.lane::<3>().to_array());
            assert_eq!([4.0; 4], xc.lane::<0>().to_array());
            assert_eq!(bits(pa.max_of(pb).0), bits(xa.max_of(xb).to_array()));
            assert_eq!(bits(pb.max_of(pa).0), bits(xb.max_of(xa).to_array()));
            assert_eq!(pa.lt_mask(pb), xa.lt_mask(xb));
            assert_eq!(pa.lt_mask(pb), 0b1010);
            assert_eq!(
                bits(pa.lt_select(pb, pc, pb).0),
                bits(xa.lt_select(xb, xc, xb).to_array())
            );
            assert_eq!(bits(pa.lt_select(pb, pc, pb).0), bits([1.5, 5.0, 1.0, 7.0]));
            assert_eq!(
                bits(pa.lt_and(pb, pc).0),
                bits(xa.lt_and(xb, xc).to_array())
            );
            assert_eq!(bits(pa.lt_and(pb, pc).0), bits([0.0, 5.0, 0.0, 7.0]));
            assert_eq!((pa.all_finite(), pb.all_finite()), (false, false));
            assert!(X4::splat(2.0).all_finite() && !xb.all_finite() && !xa.all_finite());
            let pt = P4::transpose(rows.map(P4));
            let xt = X4::transpose([
                X4::from_array(rows[0]),
                X4::from_array(rows[1]),
                X4::from_array(rows[2]),
                X4::from_array(rows[3]),
            ]);
            for c in 0..4 {
                assert_eq!(bits(pt[c].0), bits(xt[c].to_array()));
                assert_eq!(bits(pt[c].0), bits(std::array::from_fn(|i| rows[i][c])));
            }
        }
    }
}
