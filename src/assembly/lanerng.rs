//! Random draws for the four-sample pass: four independent streams side by side, and the
//! standard normal by the ziggurat method, four lanes at a time.
//!
//! Why: drawing the ~100 inputs of a sample one by one through ChaCha8 and rand_distr's
//! ziggurat cost ~60 instructions per value, as much as the whole four-lane geometry. Here each
//! lane is a xoshiro256++ stream (Blackman and Vigna 2021: 256-bit state, passes BigCrush and
//! PractRand; the four states are filled from the batch's ChaCha8 stream, so they are as
//! independent as 1024 ChaCha8 output bits); the four generators step together in vector
//! registers, and a ziggurat draw of all four lanes is a few vector instructions when no lane is
//! rejected (about 95 % of the time; a rejected lane continues on its own stream).
//!
//! The ziggurat is Marsaglia and Tsang's (2000, J. Stat. Softw. 5(8)) with 256 layers and
//! Doornik's (2005) symmetric variant: one 64-bit draw gives the layer (low 8 bits) and a
//! uniform in [-1, 1) (top 52 bits); x = u X[i] is accepted when |x| < X[i+1] (the rectangle
//! under the curve), otherwise by comparing a uniform height with the density in the wedge, or,
//! in the base layer, drawn from the tail beyond R by Marsaglia's exponential method. Tables are
//! computed from R and V (the common area of the layers) by the usual recurrence.

use std::sync::OnceLock;

use rand::Rng;

/// Lanes per pass.
pub const LANES: usize = 4;

/// Four xoshiro256++ generators, state word-major (`s[word][lane]`).
#[derive(Debug, Clone)]
pub struct LaneRng {
    s: [[u64; LANES]; 4],
}

impl LaneRng {
    /// Four streams seeded from `rng` (16 draws). A lane whose state came out all zero (the one
    /// state xoshiro cannot leave; probability 2^-256) gets a fixed non-zero word.
    pub fn from_rng<R: Rng + ?Sized>(rng: &mut R) -> Self {
        let mut s = [[0u64; LANES]; 4];
        for lane in 0..LANES {
            for w in &mut s {
                w[lane] = rng.next_u64();
            }
            if s.iter().all(|w| w[lane] == 0) {
                s[0][lane] = 0x9e37_79b9_7f4a_7c15;
            }
        }
        Self { s }
    }

    /// The next output of every lane.
    #[inline(always)]
    pub fn next4(&mut self) -> [u64; LANES] {
        let [s0, s1, s2, s3] = &mut self.s;
        let mut out = [0u64; LANES];
        for l in 0..LANES {
            out[l] = s0[l]
                .wrapping_add(s3[l])
                .rotate_left(23)
                .wrapping_add(s0[l]);
            let t = s1[l] << 17;
            s2[l] ^= s0[l];
            s3[l] ^= s1[l];
            s1[l] ^= s2[l];
            s0[l] ^= s3[l];
            s2[l] ^= t;
            s3[l] = s3[l].rotate_left(45);
        }
        out
    }

    /// The next output of lane `l` alone.
    #[inline]
    pub fn next_lane(&mut self, l: usize) -> u64 {
        let s = &mut self.s;
        let out = s[0][l]
            .wrapping_add(s[3][l])
            .rotate_left(23)
            .wrapping_add(s[0][l]);
        let t = s[1][l] << 17;
        s[2][l] ^= s[0][l];
        s[3][l] ^= s[1][l];
        s[1][l] ^= s[2][l];
        s[0][l] ^= s[3][l];
        s[2][l] ^= t;
        s[3][l] = s[3][l].rotate_left(45);
        out
    }

    /// A uniform in [0, 1) per lane (53 bits).
    #[inline(always)]
    pub fn unit4(&mut self) -> [f64; LANES] {
        self.next4().map(unit)
    }

    /// A standard normal per lane.
    #[inline(always)]
    pub fn normal4(&mut self) -> [f64; LANES] {
        let z = ziggurat();
        let bits = self.next4();
        let mut x = [0.0; LANES];
        let mut rejected = false;
        for l in 0..LANES {
            let (i, u) = layer(bits[l]);
            x[l] = u * z.x[i];
            rejected |= x[l].abs() >= z.x[i + 1];
        }
        if rejected {
            for l in 0..LANES {
                let (i, u) = layer(bits[l]);
                if x[l].abs() >= z.x[i + 1] {
                    x[l] = self.normal_slow(l, i, u, z);
                }
            }
        }
        x
    }

    /// A standard normal for lane `l` alone.
    pub fn normal_lane(&mut self, l: usize) -> f64 {
        let z = ziggurat();
        let (i, u) = layer(self.next_lane(l));
        let x = u * z.x[i];
        if x.abs() < z.x[i + 1] {
            x
        } else {
            self.normal_slow(l, i, u, z)
        }
    }

    /// Finishes a draw of lane `l` whose rectangle test failed at layer `i` with uniform `u`.
    #[cold]
    fn normal_slow(&mut self, l: usize, mut i: usize, mut u: f64, z: &Ziggurat) -> f64 {
        loop {
            let x = u * z.x[i];
            if x.abs() < z.x[i + 1] {
                return x;
            }
            if i == 0 {
                // The tail beyond R (Marsaglia 1964): x = -ln(U1) / R until -2 ln(U2) >= x^2.
                loop {
                    let a = -open_unit(self.next_lane(l)).ln() / ZIG_R;
                    let b = -open_unit(self.next_lane(l)).ln();
                    if 2.0 * b >= a * a {
                        return if u < 0.0 { -(ZIG_R + a) } else { ZIG_R + a };
                    }
                }
            }
            let h = unit(self.next_lane(l));
            if z.f[i + 1] + (z.f[i] - z.f[i + 1]) * h < (-0.5 * x * x).exp() {
                return x;
            }
            (i, u) = layer(self.next_lane(l));
        }
    }
}

/// The four generators held in AVX2 registers for a run of draws (the draw loop of
/// [`crate::assembly::Assembly::draw4`]): the same xoshiro256++ steps and the same ziggurat
/// rectangle test as [`LaneRng::next4`] and [`LaneRng::normal4`], so the same bits, without the
/// state's round trip through memory at every draw and with the rotations as shift pairs (AVX2
/// has no 64-bit rotate, and LLVM split them into scalar code).
#[cfg(target_arch = "x86_64")]
pub(crate) mod avx2 {
    use std::arch::x86_64::*;

    use super::{LANES, LaneRng, Ziggurat, layer, ziggurat};

    /// The state words s0..s3 (lane l of word w is `s[w][l]` of the [`LaneRng`]).
    pub(crate) struct Lanes {
        s: [__m256i; 4],
        z: &'static Ziggurat,
    }

    impl Lanes {
        /// The state of `rng`, loaded.
        #[target_feature(enable = "avx2")]
        #[inline]
        pub(crate) fn load(rng: &LaneRng) -> Lanes {
            // SAFETY: each word is [u64; 4], 32 bytes: an unaligned 256-bit load reads exactly it.
            let word = |w: usize| unsafe { _mm256_loadu_si256(rng.s[w].as_ptr().cast()) };
            Lanes {
                s: [word(0), word(1), word(2), word(3)],
                z: ziggurat(),
            }
        }

        /// Writes the state back to `rng`.
        #[target_feature(enable = "avx2")]
        #[inline]
        pub(crate) fn store(&self, rng: &mut LaneRng) {
            for (w, v) in rng.s.iter_mut().zip(self.s) {
                // SAFETY: as in `load`, 32 bytes written into a [u64; 4].
                unsafe { _mm256_storeu_si256(w.as_mut_ptr().cast(), v) };
            }
        }

        /// The next output of every lane ([`LaneRng::next4`]).
        #[target_feature(enable = "avx2")]
        #[inline]
        fn next(&mut self) -> __m256i {
            let [mut s0, mut s1, mut s2, mut s3] = self.s;
            let sum = _mm256_add_epi64(s0, s3);
            let rot = _mm256_or_si256(_mm256_slli_epi64::<23>(sum), _mm256_srli_epi64::<41>(sum));
            let out = _mm256_add_epi64(rot, s0);
            let t = _mm256_slli_epi64::<17>(s1);
            s2 = _mm256_xor_si256(s2, s0);
            s3 = _mm256_xor_si256(s3, s1);
            s1 = _mm256_xor_si256(s1, s2);
            s0 = _mm256_xor_si256(s0, s3);
            s2 = _mm256_xor_si256(s2, t);
            s3 = _mm256_or_si256(_mm256_slli_epi64::<45>(s3), _mm256_srli_epi64::<19>(s3));
            self.s = [s0, s1, s2, s3];
            out
        }

        /// A uniform in [0, 1) per lane ([`LaneRng::unit4`], the same bits): the top 53 bits
        /// as an integer, converted exactly (AVX2 has no 64-bit integer conversion: the top 52
        /// bits through the 2^52 exponent trick, doubled, plus the 53rd bit), times 2^-53.
        #[target_feature(enable = "avx2")]
        #[inline]
        pub(crate) fn unit(&mut self) -> __m256d {
            let bits = self.next();
            let two52 = _mm256_set1_pd(4_503_599_627_370_496.0);
            let as_f64 = |w: __m256i| {
                _mm256_sub_pd(
                    _mm256_castsi256_pd(_mm256_or_si256(w, _mm256_castpd_si256(two52))),
                    two52,
                )
            };
            let hi = as_f64(_mm256_srli_epi64::<12>(bits));
            let low = as_f64(_mm256_and_si256(
                _mm256_srli_epi64::<11>(bits),
                _mm256_set1_epi64x(1),
            ));
            let int = _mm256_add_pd(_mm256_add_pd(hi, hi), low);
            _mm256_mul_pd(int, _mm256_set1_pd(1.0 / (1u64 << 53) as f64))
        }

        /// A standard normal per lane by the rectangle test of all four lanes at once
        /// ([`LaneRng::normal4`] without its rejections): `Ok` with the variates when every
        /// lane is accepted (94 % of the flap's four-lane draws), else `Err` with what
        /// [`finish_normal`] needs to finish the rejected lanes. No call, so a loop of these
        /// keeps the state in registers.
        #[target_feature(enable = "avx2")]
        #[inline]
        pub(crate) fn try_normal(&mut self) -> Result<__m256d, Rejected> {
            let bits = self.next();
            let i = _mm256_and_si256(bits, _mm256_set1_epi64x(0xff));
            let m = _mm256_or_si256(
                _mm256_srli_epi64::<12>(bits),
                _mm256_set1_epi64x(0x3ff0_0000_0000_0000),
            );
            let u = _mm256_sub_pd(
                _mm256_mul_pd(_mm256_set1_pd(2.0), _mm256_castsi256_pd(m)),
                _mm256_set1_pd(3.0),
            );
            let xs = self.z.x.as_ptr();
            // SAFETY: every index is at most 255 (8 bits), and `x` has 257 entries, so both
            // x[i] and x[i + 1] are in bounds.
            let (xi, xi1) = unsafe {
                (
                    _mm256_i64gather_pd::<8>(xs, i),
                    _mm256_i64gather_pd::<8>(xs.add(1), i),
                )
            };
            let x = _mm256_mul_pd(u, xi);
            let abs = _mm256_and_pd(x, _mm256_castsi256_pd(_mm256_set1_epi64x(i64::MAX)));
            let mask = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_GE_OQ>(abs, xi1));
            if mask == 0 {
                Ok(x)
            } else {
                Err(Rejected { bits, x, mask })
            }
        }
    }

    /// A four-lane normal draw with rejected lanes: the draw's bits, its rectangle values and
    /// the mask of the rejected lanes.
    pub(crate) struct Rejected {
        bits: __m256i,
        x: __m256d,
        mask: i32,
    }

    /// Finishes the rejected lanes of a [`Lanes::try_normal`] draw, one by one on their own
    /// streams of `rng` (which must hold the state after that draw): the rest of
    /// [`LaneRng::normal4`].
    #[target_feature(enable = "avx2")]
    #[cold]
    #[inline(never)]
    pub(crate) fn finish_normal(rng: &mut LaneRng, r: &Rejected) -> __m256d {
        let z = ziggurat();
        let mut b = [0u64; LANES];
        let mut out = [0.0f64; LANES];
        // SAFETY: 32-byte stores into [u64; 4] and [f64; 4].
        unsafe {
            _mm256_storeu_si256(b.as_mut_ptr().cast(), r.bits);
            _mm256_storeu_pd(out.as_mut_ptr(), r.x);
        }
        for l in 0..LANES {
            if r.mask & (1 << l) != 0 {
                let (i, u) = layer(b[l]);
                out[l] = rng.normal_slow(l, i, u, z);
            }
        }
        // SAFETY: a 32-byte load from [f64; 4].
        unsafe { _mm256_loadu_pd(out.as_ptr()) }
    }
}

/// Layer index (low 8 bits) and uniform in [-1, 1) (top 52 bits) of one draw.
#[inline(always)]
fn layer(bits: u64) -> (usize, f64) {
    let i = (bits & 0xff) as usize;
    let u = 2.0 * f64::from_bits((bits >> 12) | 0x3ff0_0000_0000_0000) - 3.0;
    (i, u)
}

/// A uniform in [0, 1) from the top 53 bits.
#[inline(always)]
fn unit(bits: u64) -> f64 {
    (bits >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// A uniform in (0, 1] (for logarithms).
#[inline(always)]
fn open_unit(bits: u64) -> f64 {
    ((bits >> 11) + 1) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Start of the tail of the 256-layer normal ziggurat (Marsaglia and Tsang 2000), as published.
#[allow(clippy::excessive_precision)]
const ZIG_R: f64 = 3.654_152_885_361_008_8;
/// Area of each layer (and of the base strip with its tail), same source.
const ZIG_V: f64 = 0.004_928_673_233_99;

/// Layer edges `x[0..=256]` (x[0] = V / f(R) is the base strip's pseudo-width, x[1] = R,
/// x[256] = 0) and the density at them, `f[i] = exp(-x[i]^2 / 2)`.
#[derive(Debug)]
struct Ziggurat {
    x: [f64; 257],
    f: [f64; 257],
}

fn ziggurat() -> &'static Ziggurat {
    static TABLES: OnceLock<Ziggurat> = OnceLock::new();
    TABLES.get_or_init(|| {
        let pdf = |x: f64| (-0.5 * x * x).exp();
        let mut x = [0.0; 257];
        x[0] = ZIG_V / pdf(ZIG_R);
        x[1] = ZIG_R;
        for i in 1..256 {
            // Layer i spans [x[i+1], x[i]] in x and [f(x[i]), f(x[i+1])] in height, area V.
            let h = ZIG_V / x[i] + pdf(x[i]);
            x[i + 1] = if i == 255 || h >= 1.0 {
                0.0
            } else {
                (-2.0 * h.ln()).sqrt()
            };
        }
        let f = x.map(pdf);
        Ziggurat { x, f }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand::rngs::ChaCha8Rng;
    use statrs::distribution::{ContinuousCDF, Normal};

    #[test]
    fn xoshiro_matches_the_reference_sequence() {
        // Reference: xoshiro256plusplus.c (Blackman and Vigna), state {1, 2, 3, 4}; the first
        // outputs are 41943041, 58720359, 3588806011781223, 3591011842654386.
        let mut g = LaneRng {
            s: [[1; LANES], [2; LANES], [3; LANES], [4; LANES]],
        };
        let want = [41943041u64, 58720359, 3588806011781223, 3591011842654386];
        for w in want {
            assert_eq!(g.next4(), [w; LANES]);
        }
        let mut h = LaneRng {
            s: [[1; LANES], [2; LANES], [3; LANES], [4; LANES]],
        };
        for w in want {
            assert_eq!(h.next_lane(2), w);
        }
    }

    #[test]
    fn tables_close_the_ziggurat() {
        let z = ziggurat();
        // Every layer has area V: x[i] (f[i+1] - f[i]) = V for the layers above the base.
        for i in 1..255 {
            let area = z.x[i] * (z.f[i + 1] - z.f[i]);
            assert!((area - ZIG_V).abs() < 1e-12, "layer {i}: area {area}");
        }
        // The top layer ends at the mode (the recurrence lands within rounding of 0).
        let top = ZIG_V / z.x[255] + z.f[255];
        assert!((top - 1.0).abs() < 1e-9, "top {top}");
        // Base strip plus tail: R f(R) + integral_R^inf f = V (Phi(-R) sqrt(2 pi) for the tail).
        let n = Normal::standard();
        let base = ZIG_R * z.f[1] + n.cdf(-ZIG_R) * (2.0 * std::f64::consts::PI).sqrt();
        assert!((base - ZIG_V).abs() < 1e-12, "base {base}");
    }

    #[test]
    fn normal_draws_follow_the_standard_normal() {
        let mut g = LaneRng::from_rng(&mut ChaCha8Rng::seed_from_u64(4));
        let n = 1 << 20;
        let mut v = Vec::with_capacity(n * LANES);
        for k in 0..n {
            if k % 7 == 0 {
                // The one-lane path draws from the same distribution.
                for l in 0..LANES {
                    v.push(g.normal_lane(l));
                }
            } else {
                v.extend(g.normal4());
            }
        }
        let m = v.len() as f64;
        let mean = v.iter().sum::<f64>() / m;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / m;
        let kurt = v.iter().map(|x| (x - mean).powi(4)).sum::<f64>() / m / (var * var);
        // Standard errors: 1/sqrt(m) for the mean, sqrt(2/m) for the variance, sqrt(24/m) for
        // the kurtosis; 5 of them.
        assert!(mean.abs() < 5.0 / m.sqrt(), "mean {mean}");
        assert!((var - 1.0).abs() < 5.0 * (2.0 / m).sqrt(), "variance {var}");
        assert!(
            (kurt - 3.0).abs() < 5.0 * (24.0 / m).sqrt(),
            "kurtosis {kurt}"
        );
        // Kolmogorov-Smirnov against Phi: the 0.1 % critical value is 1.95 / sqrt(m).
        v.sort_by(f64::total_cmp);
        let phi = Normal::standard();
        let d = v
            .iter()
            .enumerate()
            .map(|(k, &x)| {
                let c = phi.cdf(x);
                (c - k as f64 / m).abs().max(((k + 1) as f64 / m - c).abs())
            })
            .fold(0.0, f64::max);
        assert!(d < 1.95 / m.sqrt(), "KS distance {d}");
        // Tails (the wedge and tail code paths): P(|z| > 3) and P(|z| > R) within 5 binomial
        // standard errors.
        for t in [3.0, ZIG_R] {
            let p = 2.0 * phi.cdf(-t);
            let count = v.iter().filter(|x| x.abs() > t).count() as f64;
            let se = (m * p * (1.0 - p)).sqrt();
            assert!(
                (count - m * p).abs() < 5.0 * se,
                "beyond {t}: {count} vs {}",
                m * p
            );
        }
    }

    #[test]
    fn lanes_are_uncorrelated_and_uniforms_are_uniform() {
        let mut g = LaneRng::from_rng(&mut ChaCha8Rng::seed_from_u64(5));
        let n = 1 << 18;
        let (mut s, mut s2, mut c01, mut c23) = (0.0, 0.0, 0.0, 0.0);
        for _ in 0..n {
            let u = g.unit4();
            assert!(u.iter().all(|&x| (0.0..1.0).contains(&x)));
            s += u[0];
            s2 += u[0] * u[0];
            let z = g.normal4();
            c01 += z[0] * z[1];
            c23 += z[2] * z[3];
        }
        let m = n as f64;
        // Uniform: mean 1/2 (se sqrt(1/12 m)), second moment 1/3; lane products: mean 0, se 1/sqrt(m).
        assert!((s / m - 0.5).abs() < 5.0 * (1.0 / (12.0 * m)).sqrt());
        assert!((s2 / m - 1.0 / 3.0).abs() < 5.0 * (4.0 / (45.0 * m)).sqrt());
        assert!(
            (c01 / m).abs() < 5.0 / m.sqrt(),
            "lanes 0, 1 correlate: {}",
            c01 / m
        );
        assert!(
            (c23 / m).abs() < 5.0 / m.sqrt(),
            "lanes 2, 3 correlate: {}",
            c23 / m
        );
    }
}
